"""The MuJoCo engine behind the engine interface (:class:`MujocoEngine`).

MuJoCo integrates the stance flow (RK4, the legs held by tendon equalities, see
:mod:`mjbridge.mujoco.build`); this module is the hybrid layer around it, in three pieces:

* **guards**, evaluated on MuJoCo's state after every step by the compiled scanner
  (:mod:`mjbridge.mujoco.kernels`, which also writes the legs' bias-compensated targets): mid-stance
  (the body's centre of mass passes over the stance foot), the step end (the hip comes within
  l0 of the planned foot, or the options' fixed duration / forward position), falls (centre of
  mass below ``FALL_HEIGHT_LEVEL``, a leg pulling, a stance longer than ``STALL_STEPS`` steps)
  and, for Poincare maps, the section; each with its time derivative;
* **event location inside the MuJoCo step** (:meth:`Crowd.locate`): the full physics state at the
  step start is saved with ``mj_getState(mjSTATE_FULLPHYSICS)``; the crossing is predicted from
  the guard's cubic Hermite interpolant between the step ends, MuJoCo re-steps that fraction of
  the step from the saved state, and Newton steps on the re-stepped guard and rate land within
  1e-12 time units after the crossing (bisection inside the bracket as a safeguard, an Illinois
  search for the leg-tension guard, which has no rate). A last correction of at most
  ``FINISH_SPAN`` is a second-order Taylor step of the re-stepped state (:meth:`Crowd.taylor`)
  rather than another re-step, so an event typically costs one re-step. The run then continues
  from the event state, so every discrete change happens on a MuJoCo state;
* **jumps** (:mod:`mjbridge.mujoco.jumps`): at mid-stance the shared controller plans the step;
  at heel strike the push-off is an impulse along the old leg tendon, the foot site moves to the
  planned foot, the held leg length becomes the new leg's length, and the heel strike is the
  projection ``dqdot = -M^-1 J^T (J M^-1 J^T)^-1 J qdot`` over all active legs, from MuJoCo's
  mass matrix and tendon Jacobians, solved per walker and through the deck's dofs (a Schur
  complement: every walker is a kinematic tree of its own, so M couples the legs only through
  the deck), at a cost linear in the crowd.

**Compiled path.** Where MuJoCo's shared library can be bound (:mod:`mjbridge.mujoco.native`),
the quiet steps between events run in one compiled call (:func:`.native.quiet_steps`: state save,
``mj_step``, kinematics and the scanner, until a step needs this layer or a sample / stop time is
reached), and so do the event search (:func:`.native.locate`), the Taylor finish, the re-steps,
the step starts (:func:`.native.start_step`), the leg projections, the heel strike of a crowd
without body-model hooks (:func:`.jumps.heel_feet`, :func:`.jumps.heel_records`) and the
samples (:func:`.jumps.sample`); the event dispatch and the shared controller stay in Python.
They make the same MuJoCo calls, in the same order, as the Python code they replace, which runs
where the library cannot be bound (:func:`.native.bind` then warns once, with the reason;
``mjbridge info`` shows it) or ``USE_NATIVE`` is False: both give the same trajectory to the
last bit (``tests/test_mujoco_native.py``, which fails where the compiled path
is inactive). Per-step hooks: a callable set as
``Crowd.before_step`` (e.g. by a richer body model) runs before every step of the run loop; while
one is set the run loop is the Python loop, which calls it (events keep their compiled search,
whose re-steps never called it). A substituted ``Crowd.scan`` is honoured the same way: the
compiled probes run only on the crowd's own scanner.

**Body models** (``run.body``, :mod:`mjbridge.mujoco.bodies`). The crowd keeps a body runtime's
hook only where the model overrides the no-op default of
:class:`~mjbridge.mujoco.bodies.BodyRuntime`, and each hook kept takes the matching piece off its
compiled path and only that one:

* ``before_step`` (e.g. the ``legs`` model's swing servos): the run loop is the Python loop, as
  for any per-step hook; events, re-steps and Taylor finishes stay compiled;
* ``extra_rows`` (further active constraints, e.g. a pinned leg link): every projection (settling
  the legs, the heel strike, the samples' body state) stacks the rows under the legs' and zeroes
  all their rates in one projection (``Jumps.project(tendons, extra)``, compiled solve by
  blocks, rows read in Python); the samples' body state is the Python one (the compiled
  ``Jumps.body_state`` projects onto the legs alone);
* ``leg_force``: every leg-force reading (step-start checks, exact force checks, tension guard)
  goes through it; the scanner's compiled screen on the tendon force only decides when to read;
* ``heel_strike``, ``load``: called at the heel strike (after the feet move, before the
  projection) and when a state is loaded;
* ``active``: a context around every run of the loop (``Runner.advance``), e.g. the ``pelvis``
  model's trunk servo, whose forces MuJoCo's passive-force callback sets at every RK4 stage,
  including the compiled re-steps';
* a body declaring a ``reach`` site has its geometric heel-strike guard taken there (the
  swing-side hip) instead of at the stance hip; a swaying body (``step_width``) plans through the
  controller with the lateral nominal of its orbit, mirrored by the runtime's ``side()``, and
  states carry its internal state (``CrowdState.body``).

The point-mass biped overrides none, so its crowd runs fully compiled
(``tests/test_mujoco_bodies.py`` checks both paths).

**Public surface.** :data:`MUJOCO` is the engine (:class:`mjbridge.core.Engine`: whole runs,
and runs advanced piece by piece, to a time or a number of mid-stance sections, as Poincare maps
and shooting do); below it, :func:`open_crowd` gives a loaded
:class:`Crowd` (its MuJoCo ``m`` / ``d``, compiled model ``cmj``, scanner ``scan``, jumps
``jumps``, ``counts``, :meth:`~Crowd.snapshot`, :meth:`~Crowd.midstance`, :meth:`~Crowd.project`,
:meth:`~Crowd.leg_force`) and a :class:`Runner` advances it (:meth:`Runner.advance`).

Individual walkers (``scenario.walkers``: arrivals, departures, falls of one walker) run in
:mod:`mjbridge.mujoco.individual`, which rebuilds the crowd of the walkers on the deck; from
:data:`.deferred.DEFERRED_FROM` walkers on a deck its events are deferred (``Crowd.deferred``,
:mod:`mjbridge.mujoco.deferred`: the run loop hands a step's candidates to it, which handles
them on one-walker runs and corrects the deck at the step's end, or leaves the step to the
exact handling here).

States enter and leave in the engines' shared layout (:class:`~mjbridge.core.CrowdState`), so
both engines start from the same initial conditions and their results compare directly. Bodies
are read generally: a biped's position and velocity are those of its subtree's centre of mass,
the leg runs from its foot site to its hip site.
"""

from __future__ import annotations

import math
import time
from functools import lru_cache

import mujoco
import numpy as np

from mjbridge import core
from mjbridge.controller import Controller, Sensed
from mjbridge.core import (
    GK_DURATION,
    GK_FORWARD,
    GK_GEOM,
    GK_HEIGHT,
    GK_MID,
    GK_SECTION,
    GK_TENSION,
    CrowdModel,
    CrowdState,
    Engine,
    EngineRun,
    Recorder,
    build_result,
)
from mjbridge.crowd import setup
from mjbridge.errors import MjbridgeError
from mjbridge.mujoco import bodies as _bodies
from mjbridge.mujoco import jumps, native
from mjbridge.mujoco import kernels as kn
from mjbridge.mujoco import shooting as _shooting
from mjbridge.mujoco.build import (
    LEG_DAMPRATIO,
    LEG_IMPEDANCE,
    CrowdMj,
    build,
    leg_bias_scale,
    leg_solref,
)
from mjbridge.mujoco.kernels import DIRECTION
from mjbridge.params import Scenario
from mjbridge.result import Fall, Result
from mjbridge.surfaces import span as span_surface

FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS
# A checkpoint's MuJoCo state: everything mj_step integrates from (the physics, controls,
# applied forces, equality switches, the solver's warm start, plugin and history state).
INTEGRATION = mujoco.mjtState.mjSTATE_INTEGRATION
# The model arrays the engine and the body models write during a run (feet, leg targets, hip
# sites, a span's tie coefficients, servo gains); a checkpoint keeps them with the data.
_MODEL_ARRAYS = ("site_pos", "eq_data", "wrap_prm", "actuator_gainprm", "actuator_biasprm")
# A paused run (Runner.advance(pause=True)) returns at the first sample after this much wall
# time [s], so that signals and checkpoints are seen within about that.
PAUSE_S = 0.05

# Each guard kind's event kind (core.EV_*: lower wins a tie); the kinds are core.GK_*, their
# directions and the crossing rule the kernels' (kn.DIRECTION, kn.crossed).
_EVENT_OF = {GK_MID: core.EV_MID, GK_GEOM: core.EV_HEEL, GK_FORWARD: core.EV_HEEL,
             GK_DURATION: core.EV_HEEL, GK_HEIGHT: core.EV_FALL_HEIGHT,
             GK_TENSION: core.EV_FALL_TENSION, GK_SECTION: core.EV_SECTION}
_END_GUARD = {core.END_LEG_LENGTH: GK_GEOM, core.END_DURATION: GK_DURATION,
              core.END_FORWARD: GK_FORWARD}

# Event times are bracketed to this width [time units] (core.SIMULTANEOUS groups events).
EVENT_TIME_TOL = 1e-12
MAX_LOCATE_ITERATIONS = 80
# A Newton correction of at most this [time units] is taken by a second-order Taylor step of the
# re-stepped state (from its mj_forward accelerations) instead of another RK4 re-step: its error,
# dt^3 |d3q/dt3| / 6 < 1e-18 l0, is far below RK4's own (~1e-10 per step at h = 0.01). The
# predicted heel strikes are ~1e-7 time units off (the soft leg), mid-stance ~3e-11.
FINISH_SPAN = 1e-6
# Candidate events predicted (cubic Hermite, error ~1e-10) later than the earliest by more than
# this [time units] are not located: the steps after the earliest event find them again.
PREDICT_MARGIN = 1e-6
# The leg force is computed exactly (an extra mj_forward) only when the value left by the last RK4
# stage, per unit body weight, falls below this; nominal gaits keep it above ~0.8.
TENSION_SCREEN = 0.1
# A foot farther than l0 + this from the hip at a non-geometric step end is out of reach [l0]. The
# analytic engine uses 1e-9; MuJoCo's soft legs sit up to ~1e-7 off l0 (build.py), so a nominal
# step, whose new leg is exactly l0, must not count as out of reach.
REACH_TOLERANCE = 1e-6
# Run the quiet steps between events in the compiled loop of :mod:`mjbridge.mujoco.native` where
# MuJoCo's library can be bound (else, or if False, the Python loop of Runner.advance: the same
# calls, the same trajectory to the last bit).
USE_NATIVE = True


def _hook(runtime: _bodies.BodyRuntime, name: str):
    """The body runtime's bound method ``name``, or None where the model keeps the no-op
    default of :class:`~mjbridge.mujoco.bodies.BodyRuntime` (so the engine need not call it)."""
    method = getattr(runtime, name)
    return None if _bodies.is_default(method, name) else method


class Crowd:
    """A compiled crowd, its MuJoCo data and the hybrid (discrete) state of the bipeds.

    Made by :func:`open_crowd`; advanced by a :class:`Runner`.
    """

    def __init__(self, scenario: Scenario, crowd: CrowdModel, cmj: CrowdMj):
        self.scenario = scenario
        self.crowd = crowd
        self.cmj = cmj
        self.m = cmj.model
        self.d = mujoco.MjData(self.m)
        self.p = crowd.groups
        self.h = scenario.run.timestep
        # a body's own lateral position gain (bodies.GAIN_RULE)
        self.controller = Controller(_bodies.get(scenario.run.body).gains(scenario.gains),
                                     scenario.controller)
        self.measure_mid = scenario.controller.measure_at == "midstance"
        self.end_guard = _END_GUARD[int(crowd.ctrl[core.C_STEPEND])]
        _shooting.apply_nominal(scenario, crowd)  # a body model's own nominal gait
        self.gait = crowd.gait
        self.step_time = crowd.gait[:, core.G_TIME].copy()
        self.weight = cmj.mass * float(-self.m.opt.gravity[2])  # body weights [m_h g]
        self.state0 = np.empty(mujoco.mj_stateSize(self.m, FULL))
        self.nstate = self.state0.size
        self.foot = np.zeros((self.p, 2))
        # A span's modes and feet (mjbridge.mujoco.span): its ties join every projection.
        self.deck = cmj.deck
        self.ties = np.zeros(0, dtype=np.int64) if self.deck is None else self.deck.ties
        self.surf = crowd.surf
        self.scan = kn.Scanner(self.m, self.d, cmj.com_weight, cmj.hip_site, cmj.foot_site,
                               cmj.leg_eq, cmj.surface.qpos, cmj.surface.dof, cmj.reach_site,
                               None if self.deck is None
                               else (self.deck.mode_qpos, self.deck.mode_dof))
        table = self.scan.biped
        # Views into the scanner's table (always written in place).
        self.plan = table[:, kn.B_PLAN_X:kn.B_PLAN_PUSH + 1]
        self.t_hs = table[:, kn.B_T_HS]
        self.held = table[:, kn.B_HELD]  # held length minus tendon_length0 of each leg [l0]
        table[:, kn.B_STEP_TIME] = self.step_time
        table[:, kn.B_WEIGHT] = self.weight
        self.armed = np.zeros(self.p, dtype=np.int64)
        self.extra_work = np.zeros((self.p, 2))
        self.all_legs = cmj.leg_tendon.astype(np.int64)
        self.counts = {"mj_steps": 0, "event_resteps": 0, "events": 0, "midstance_events": 0,
                       "exact_force_checks": 0}
        self.biped_of_tendon = {int(t): j for j, t in enumerate(cmj.leg_tendon)}
        self.all_owners = [self.biped_of_tendon[int(t)] for t in cmj.leg_tendon]
        self.biped_of_eq = np.full(self.m.neq, -1, dtype=np.int64)
        self.biped_of_eq[cmj.leg_eq] = np.arange(self.p)
        self.force = np.zeros(self.p)
        self.due = np.zeros(self.p, dtype=np.int64)
        self.qvel_save = np.empty(self.m.nv)
        lib = native.bind() if USE_NATIVE else None
        # The deck's dofs, the only ones the walkers' rows share: the projections are solved
        # through them (jumps: every walker its own kinematic tree, M block-diagonal).
        shared = [cmj.surface.dof] if cmj.surface.dof >= 0 else []
        if self.deck is not None:
            shared += [int(x) for x in self.deck.mode_dof]
        self.jumps = jumps.Jumps(self.m, self.d, lib, shared, body=scenario.run.body)
        self.cand_rows = np.empty((2 * self.p + 1, 6))
        self.eq_active = self.d.eq_active  # (a view: MjData's buffers are fixed)
        self._subtree_com, self._subtree_linvel = self.d.subtree_com, self.d.subtree_linvel
        self._root_body = np.asarray(cmj.root_body, dtype=np.int64)
        self.leg_tendon = cmj.leg_tendon.astype(np.int64)
        self.leg_eq = np.asarray(cmj.leg_eq)
        tau = leg_solref(self.h)[0]
        # MuJoCo's constraint stiffness and impedance of the leg rows (efc_KBIP[:, :3]).
        self.leg_k = 1.0 / (LEG_IMPEDANCE**2 * tau**2 * LEG_DAMPRATIO**2)
        self.leg_imp = LEG_IMPEDANCE
        fp = self.scan.fp
        fp[kn.FP_HEIGHT_LEVEL] = core.FALL_HEIGHT_LEVEL
        fp[kn.FP_TENSION_SCREEN] = TENSION_SCREEN
        fp[kn.FP_STALL] = core.STALL_STEPS
        fp[kn.FP_EQ_SCALE] = leg_bias_scale(self.h)
        self.native = (None if lib is None else native.Loop(
            lib, self.m, self.d, self.scan, self.state0, int(FULL), cmj.surface))
        # The body model's hooks (mjbridge.mujoco.bodies), each kept only where the model
        # overrides it (else None; see the module docstring, "Body models"). The per-step hook
        # ``before_step`` (a callable run before every MuJoCo step of the run loop; tests may set
        # one too): while one is set the run loop is the Python loop, which calls it.
        # (a crowd of no bipeds, the deck alone between individual walkers, has no body hooks)
        runtime = _bodies.get(scenario.run.body).runtime if self.p else _bodies.BodyRuntime
        rt = self.body_runtime = runtime(self)
        self.before_step = _hook(rt, "before_step")
        self.extra_rows = _hook(rt, "extra_rows")
        self.body_leg_force = _hook(rt, "leg_force")
        self.body_heel_strike = _hook(rt, "heel_strike")
        # Only a body model's hooks may switch equalities: without any, every leg stays active.
        self._legs_fixed = not any(_hook(rt, name) for name in (
            "load", "before_step", "heel_strike", "extra_rows", "leg_force"))
        # The heel strike compiled after its settling where the jumps are and no hook acts.
        self._compiled_heel = self.jumps.native and self._legs_fixed and self.deck is None
        self._owners = np.asarray(self.all_owners, dtype=np.int64)
        # A swaying nominal gait (hip width): (P, 3) mid-stance lateral position relative to the
        # stance foot, lateral velocity and lateral step for a right-hip stance (mirrored by the
        # runtime's side()); None for planar nominal gaits.
        self.lateral = getattr(crowd, "lateral", None)
        self.loaded_internal = None
        # The body model's joints besides the root's slides, whose states the samples keep.
        self.joints = _bodies.joint_layout(self.m, self.p)
        # The deferred events of individual walkers (:class:`.deferred.Deferred`, set by
        # :mod:`.individual` where its rule takes them), else None: every event exact.
        self.deferred = None

    # ------------------------------------------------------------------ state in / out
    def load(self, state: CrowdState) -> None:
        """Set MuJoCo's state (and the feet, plans, held leg lengths) from an analytic state."""
        m, d, c = self.m, self.d, self.cmj
        mujoco.mj_resetData(m, d)
        d.time = state.t
        y = state.y
        c.surface.set(d, float(y[0]), float(y[1]))
        c.surface.enforce(d)
        for j in range(self.p):
            b = 2 + core.NB * j
            d.qpos[c.root_qpos[j]] = y[b:b + 3] - c.com_at_zero[j]
            d.qvel[c.root_dof[j]] = y[b + 3:b + 6]
            m.site_pos[c.foot_site[j]] = (state.foot[j, 0], state.foot[j, 1], 0.0)
        self.foot[:] = state.foot
        self.plan[:] = state.plan
        self.armed[:] = state.armed
        if self.deck is not None:
            self._load_deck(y)
        self.loaded_internal = state.body
        self.body_runtime.load()
        mujoco.mj_forward(m, d)
        # Hold each leg at its present length (l0 on the analytic layouts' own states).
        self.held[:] = d.ten_length[c.leg_tendon] - m.tendon_length0[c.leg_tendon]
        self.foot[:] = state.foot
        self.plan[:] = state.plan
        self.armed[:] = state.armed
        self.t_hs[:] = state.t_hs
        self.extra_work[:] = state.extra_work
        self.compensate(fresh=True)
        mujoco.mj_forward(m, d)

    def keep(self, j: int) -> dict:
        """Biped ``j``'s whole state now beyond its :meth:`snapshot` row: its MuJoCo joints
        (root slides and the body model's joints, positions and rates), its held leg length,
        the leg bias its leg equality's target was last set with (``leg_mid``, see
        :func:`.kernels.commit`) and its body runtime's own (:meth:`.bodies.BodyRuntime.keep`),
        for :meth:`resume` after a rebuild (individual walkers), so that a walker carried into
        a rebuilt crowd goes on from exactly where it was."""
        d, c, lay = self.d, self.cmj, self.joints
        # target = held - mid * scale (kernels._targets), so mid to rounding
        mid = (self.held[j] - self.m.eq_data[self.leg_eq[j], 0]) / self.scan.fp[kn.FP_EQ_SCALE]
        return {"root_qpos": d.qpos[c.root_qpos[j]].copy(),
                "root_qvel": d.qvel[c.root_dof[j]].copy(),
                "qpos": d.qpos[lay.qpos[j]].copy(), "qvel": d.qvel[lay.dof[j]].copy(),
                "held": float(self.held[j]), "leg_mid": float(mid),
                "runtime": self.body_runtime.keep(j)}

    def resume(self, kept: dict[int, dict]) -> None:
        """After :meth:`load`: bipeds ``kept`` (new index -> :meth:`keep` of the old crowd) go
        on from their kept state; the others stay as loaded."""
        if not kept:
            return
        m, d, c, lay = self.m, self.d, self.cmj, self.joints
        for j, k in kept.items():
            self.body_runtime.resume(j, k["runtime"])
            d.qpos[c.root_qpos[j]] = k["root_qpos"]
            d.qvel[c.root_dof[j]] = k["root_qvel"]
            d.qpos[lay.qpos[j]] = k["qpos"]
            d.qvel[lay.dof[j]] = k["qvel"]
        mujoco.mj_forward(m, d)
        for j, k in kept.items():
            self.held[j] = k["held"]
        self.body_runtime.before_step()  # controls for the state resumed (as load does)
        self.compensate(fresh=True)
        # The next step start (Runner._immediate's compensate) extrapolates each leg's bias to
        # the step's middle from its value now and ``leg_c0``; the fresh crowd's ``leg_c0`` is
        # the bias now, so a carried walker's leg would get the target of a step after a jump,
        # not the one it had (a legs walker departed by 2e-7 sqrt(g l0) in a step): its
        # ``leg_c0`` is set so that the extrapolation gives back that bias, 1.5 c - 0.5 c0 = mid.
        for j, k in kept.items():
            self.scan.leg_c0[j] = 3.0 * self.scan.legc[j] - 2.0 * k["leg_mid"]
        mujoco.mj_forward(m, d)

    _OWN = ("foot", "armed", "extra_work")
    _SCANNED = ("biped", "fp", "gv", "legc", "leg_c0", "deck_coef", "deck", "com", "comv",
                "hipv", "cacc", "kinds")

    def checkpoint(self) -> dict[str, np.ndarray]:
        """The crowd's whole state at a pause point (:meth:`Runner.advance`): MuJoCo's
        integration state, the model arrays a run writes, the controller's and the scanner's
        tables and the body runtime's own state (:func:`.bodies.checkpointed`)."""
        m, d = self.m, self.d
        state = np.empty(mujoco.mj_stateSize(m, INTEGRATION))
        mujoco.mj_getState(m, d, state, INTEGRATION)
        out = {"mj_state": state, "mj_timestep": np.array(float(m.opt.timestep)),
               "counts": np.array([self.counts[k] for k in sorted(self.counts)],
                                  dtype=np.int64)}
        out.update({f"mj_{a}": getattr(m, a) for a in _MODEL_ARRAYS})
        out.update({f"crowd_{a}": getattr(self, a) for a in self._OWN})
        out.update({f"scan_{a}": getattr(self.scan, a) for a in self._SCANNED})
        if self.deck is not None:
            out["deck_coef"] = self.deck.coef
        rt = self.body_runtime
        names = _bodies.checkpointed(type(rt))
        if names is None:
            raise MjbridgeError(f"the {self.scenario.run.body} body model's state cannot be "
                                "checkpointed")
        out.update({f"body_{a}": np.asarray(getattr(rt, a)) for a in names})
        return out

    def restore(self, loaded) -> None:
        """Continue from :meth:`checkpoint`'s arrays (read by :func:`mjbridge.checkpoint.load`,
        each checked against this crowd's); the data is then as the paused run left it once
        the sample taken there is taken again (:meth:`Runner.restore`), so that the next step
        starts from the same data."""
        m, d = self.m, self.d
        for a in _MODEL_ARRAYS:
            cur = getattr(m, a)
            cur[...] = loaded.array(f"mj_{a}", cur.shape, cur.dtype)
        m.opt.timestep = float(loaded.array("mj_timestep", ()))
        state = loaded.array("mj_state", (mujoco.mj_stateSize(m, INTEGRATION),),
                             infinite=True)
        mujoco.mj_setState(m, d, state, INTEGRATION)
        counts = loaded.array("counts", (len(self.counts),), np.int64)
        for k, v in zip(sorted(self.counts), counts.tolist(), strict=True):
            self.counts[k] = v
        for owner, prefix, names in ((self, "crowd", self._OWN),
                                     (self.scan, "scan", self._SCANNED)):
            for a in names:
                cur = getattr(owner, a)
                cur[...] = loaded.array(f"{prefix}_{a}", cur.shape, cur.dtype, infinite=True)
        if self.deck is not None:
            self.deck.coef[...] = loaded.array("deck_coef", self.deck.coef.shape, infinite=True)
        self.restore_body(loaded)
        if abs(float(d.time) - loaded.t) > 0.0:
            raise MjbridgeError(f"{loaded.path}: damaged checkpoint (times disagree)")

    def restore_body(self, loaded) -> None:
        """The body runtime's part of :meth:`restore`."""
        rt = self.body_runtime
        for a in _bodies.checkpointed(type(rt)) or ():
            cur = getattr(rt, a)
            if isinstance(cur, np.ndarray):
                cur[...] = loaded.array(f"body_{a}", cur.shape, cur.dtype, infinite=True)
            else:  # a scalar figure (e.g. a servo's largest error so far)
                value = loaded.array(f"body_{a}", (), np.asarray(cur).dtype, infinite=True)
                setattr(rt, a, type(cur)(value))

    def _load_deck(self, y: np.ndarray) -> None:
        """A span's modes from the state ``y`` and every foot (and plan) at its span
        position."""
        modes = span_surface.modes_of(y, self.surf, self.p)
        self.deck.set_modes(self.d, modes[:, 0], modes[:, 1])
        tmds = span_surface.tmds_of(y, self.surf, self.p)
        self.deck.set_tmds(self.d, tmds[:, 0], tmds[:, 1])
        for j in range(self.p):
            self.deck.place(self.m, self.d, j, self._phis(j, self.foot[j, 1]))
            self.scan.deck_coef[j] = self._phis(j, self.plan[j, 1])

    def _phis(self, j: int, foot_y: float) -> np.ndarray:
        """(K,) phi_k at the span position of biped ``j``'s foot at forward ``foot_y``."""
        surf = self.surf
        return span_surface.phis(surf, span_surface.span_position(surf, j, self.p, foot_y))

    def body_state(self, restore: bool = True) -> np.ndarray:
        """(2 + 6P,) ``[X, Xdot, (com, com velocity) per biped]`` now.

        Runs MuJoCo's position stage (``mj_fwdPosition``: positions, tendon Jacobians, mass
        matrix) and, if ``restore``, leaves the velocity kinematics (``cvel``,
        ``subtree_linvel``) those of the unchanged state (else those of the projected
        velocities: for a caller whose next MuJoCo call is ``mj_step`` or ``mj_forward``, which
        recompute them); the constraint forces are not recomputed.
        """
        m, d, c = self.m, self.d, self.cmj
        if (not restore and self.jumps.native and self.extra_rows is None
                and self.deck is None):  # the same, compiled
            y = np.empty(2 + core.NB * self.p)
            if self.jumps.body_state(self.active_legs(), self.qvel_save, self._root_body,
                                     c.surface.qpos, c.surface.dof, y):
                return y
        mujoco.mj_fwdPosition(m, d)
        # Report velocities without the legs' residual length rates (see settle_legs); the
        # state itself is left untouched. The body velocities come from cvel, so the velocity
        # kinematics must be rerun on the projected qvel before mj_subtreeVel.
        qvel, d_qvel = self.qvel_save, self.jumps.qvel  # (d.qvel: a view of MjData's buffer)
        qvel[:] = d_qvel
        self.project(self.active_legs())
        mujoco.mj_comVel(m, d)
        mujoco.mj_subtreeVel(m, d)
        end = 2 + core.NB * self.p
        y = np.empty(end + (0 if self.deck is None else span_surface.span_extra(self.surf)))
        y[0], y[1] = c.surface.state(d)
        if self.deck is not None:  # modes 2..K, then the TMDs (surfaces.span's layout)
            y[end:] = np.concatenate([self.deck.modes(d)[1:].ravel(),
                                      self.deck.tmds(d).ravel()])
        body = y[2:end].reshape(self.p, core.NB)
        body[:, :3] = self._subtree_com[c.root_body]
        body[:, 3:] = self._subtree_linvel[c.root_body]
        d_qvel[:] = qvel
        if restore:
            mujoco.mj_comVel(m, d)
            mujoco.mj_subtreeVel(m, d)
        return y

    def project(self, tendons: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Heel-strike projection over the active legs ``tendons`` and the body model's active
        extra constraints (:meth:`.jumps.Jumps.project`; positions computed). Returns the legs'
        ``(impulse, rate_before)``. A span's ties are projected with them."""
        k = tendons.size
        rows = self._with_ties(tendons)
        if self.extra_rows is None:
            impulse, rate = self.jumps.project(rows)
        else:
            impulse, rate = self.jumps.project(rows, self.extra_rows())
        return impulse[:k], rate[:k]

    def _with_ties(self, tendons: np.ndarray) -> np.ndarray:
        """``tendons`` and a span's ties (the rows of every projection)."""
        return tendons if self.deck is None else np.concatenate([tendons, self.ties])

    def active_legs(self) -> np.ndarray:
        """(k,) tendon ids of the legs whose equality is active."""
        if self._legs_fixed:
            return self.all_legs
        on = self.eq_active[self.leg_eq]
        return self.all_legs if on.all() else self.all_legs[on != 0]

    def snapshot(self) -> CrowdState:
        """The current state in the analytic layout."""
        return CrowdState(float(self.d.time), self.body_state(), self.foot.copy(),
                          self.plan.copy(), self.armed.copy(), self.t_hs.copy(),
                          self.extra_work.copy(), self.body_runtime.internal_state())

    def leg_force(self) -> np.ndarray:
        """(P,) leg forces, compression positive [m_h g], now (needs a prior mj_forward)."""
        d = self.d
        kn.leg_forces(d.efc_type, d.efc_id, d.efc_force, self.biped_of_eq, self.force)
        if self.body_leg_force is not None:  # the body model's reading (e.g. tendon + pin)
            return self.body_leg_force(self.force.copy())
        return self.force.copy()

    def sync(self) -> None:
        """Copy the discrete state (guard kinds, stance feet, step-end targets) to the scanner."""
        kn.sync(self.armed, self.foot, self.measure_mid, self.end_guard, self.scan.kinds,
                self.scan.biped)
        if self.end_guard == GK_FORWARD:
            self.scan.biped[:, kn.B_FWD_TARGET] = self._forward_target()

    def compensate(self, fresh: bool = False) -> None:
        """Start a step here: guards and rates now, and each leg equality's target moved by
        ``-c / (d K)`` (see :mod:`.constraint`, :mod:`.kernels`).

        c is taken at the middle of the coming step, extrapolated from its value now and at the
        last step start (unless ``fresh``: after a jump), so the leg settles at its held length
        through the step.
        """
        self.sync()
        if fresh:
            self.scan.fp[kn.FP_HAS_PREV] = 0.0
        self.scan_now(kn.MODE_PREPARE)

    def scan_now(self, mode: int) -> int:
        """The scanner with its kinematics at the current state (``Scanner.__call__``, or the
        same calls compiled); ``HIT_*`` bits."""
        if self.native is not None and self.scan is self.native.scan:
            return self.native.scan_now(mode)
        return self.scan(mode)

    # ------------------------------------------------------------------ guards
    def _forward_target(self) -> np.ndarray:
        if self.measure_mid:
            return 0.5 * (self.plan[:, 1] - self.foot[:, 1])
        return self.gait[:, core.G_END_TARGET]

    def tension(self, j: int) -> float:
        """Biped ``j``'s leg force per unit body weight now (``mj_forward`` run here): the
        leg-tension guard, the one guard without a known rate."""
        mujoco.mj_forward(self.m, self.d)
        return float(self.leg_force()[j] / self.weight[j])

    # ------------------------------------------------------------------ stepping
    def step_from(self, state0: np.ndarray, t0: float, dt: float) -> None:
        """Restore ``state0`` (at ``t0``) and take one MuJoCo step of ``dt``."""
        if self.native is not None and state0 is self.state0:  # the same calls, compiled
            self.native.step_from(t0, dt)
            return
        m, d = self.m, self.d
        mujoco.mj_setState(m, d, state0, FULL)
        m.opt.timestep = dt
        mujoco.mj_step(m, d)
        d.time = t0 + dt
        self.cmj.surface.enforce(d)

    def predict(self, kind: int, hs: float, g0: float, r0: float, g1: float, r1: float) -> float:
        """Predicted fraction s in [0, 1] of the step at which a guard crosses zero.

        The root of the guard's cubic Hermite interpolant between the step ends (values and
        rates), error O(hs^4) (~1e-10 time units at h = 0.01); :func:`.kernels.predict_crossing`.
        0 where no rates are known (a leg-tension fall: it is always located).
        """
        sign = 0.0 if kind == GK_DURATION else DIRECTION[kind]
        return kn.predict_crossing(sign, hs, g0, r0, g1, r1)

    def probe(self, kind: int, j: int) -> tuple[float, float]:
        """Guard ``kind`` of biped ``j`` and its rate [1/time unit] at MuJoCo's current state."""
        self.scan_now(kn.MODE_PROBE)
        slot = (kn.S_HEIGHT1 if kind == GK_HEIGHT
                else kn.S_SEC1 if kind == GK_SECTION else kn.S_STEP1)
        g, rate = self.scan.gv[slot, j].tolist()
        return g, rate

    def locate(self, kind: int, j: int, t0: float, hs: float, g0: float, g1: float,
               s_pred: float) -> float:
        """Time of one biped's event inside the step ``[t0, t0 + hs]`` (saved in ``state0``).

        Re-steps MuJoCo from the saved state over fractions s of the step: first to the predicted
        crossing (:meth:`predict`) plus half the tolerance, then Newton steps on the guard value
        and rate of the re-stepped state, inside the bracket of the states tried (bisection where
        a Newton step leaves it). It stops on a state where the guard has crossed, at most
        ``EVENT_TIME_TOL`` after the crossing (by the guard's value and rate there, or by the
        bracket): typically one or two re-steps. Leg-tension falls (no rate known) use the
        Illinois search of :meth:`locate_bracket`. Leaves MuJoCo's data at the event, on the
        side of the crossing where the guard has crossed (so it never fires twice).

        Returns:
            The fraction s in (0, 1] of the step at which the event happens.
        """
        if kind == GK_DURATION:
            s = min(max((self.t_hs[j] + self.step_time[j] - t0) / hs, 0.0), 1.0)
            self.step_from(self.state0, t0, s * hs)
            self.counts["event_resteps"] += 1
            return s
        if kind == GK_TENSION:
            return self.locate_bracket(j, t0, hs, g0, g1)
        sign = DIRECTION[kind]
        if self.native is not None and not self.m.na and self.scan is self.native.scan:
            # the same search, compiled (native.locate)
            slot = (kn.S_HEIGHT1 if kind == GK_HEIGHT
                    else kn.S_SEC1 if kind == GK_SECTION else kn.S_STEP1)
            s, resteps = self.native.locate(kind, slot, j, t0, hs, s_pred, EVENT_TIME_TOL,
                                            MAX_LOCATE_ITERATIONS, FINISH_SPAN)
            self.counts["event_resteps"] += resteps
            return s
        tol, aim, s = kn.locate_start(s_pred, EVENT_TIME_TOL, hs)
        a, b = 0.0, 1.0  # not crossed at a, crossed at b
        at = 1.0
        for _ in range(MAX_LOCATE_ITERATIONS):
            self.step_from(self.state0, t0, s * hs)
            self.counts["event_resteps"] += 1
            at = s
            g, rate = self.probe(kind, j)
            code, a, b, s_new = kn.locate_update(sign * g, sign * rate * hs, s, a, b, tol, aim,
                                                 hs, FINISH_SPAN, kind)
            if code == kn.LOC_DONE:
                break
            if code == kn.LOC_FINISH:
                self.taylor(t0 + s_new * hs)
                g, rate = self.probe(kind, j)
                if kn.finish_accepted(sign * g, sign * rate * hs, tol):
                    return s_new
                at = math.nan  # not landed: re-step as before (the data is off the grid of s)
            s = s_new
        if at != b:
            self.step_from(self.state0, t0, b * hs)
            self.counts["event_resteps"] += 1
        return b

    def taylor(self, t: float) -> None:
        """Move MuJoCo's state from ``d.time`` to the nearby time ``t`` by a Taylor step.

        ``qpos`` follows ``qvel + qacc dt / 2`` over dt (``mj_integratePos``, so any joint type
        works), ``qvel`` and ``act`` their rates, with ``qacc`` from an ``mj_forward`` here: the
        error is O(dt^3), for |dt| <= ``FINISH_SPAN`` far below the integrator's.
        """
        m, d = self.m, self.d
        dt = t - d.time
        if self.native is not None and not m.na:  # the same arithmetic, compiled
            self.native.taylor(dt)
        else:
            mujoco.mj_forward(m, d)
            qacc = d.qacc
            mujoco.mj_integratePos(m, d.qpos, d.qvel + 0.5 * dt * qacc, dt)
            d.qvel += dt * qacc
            if m.na:
                d.act += dt * d.act_dot
        d.time = t
        self.cmj.surface.enforce(d)

    def locate_bracket(self, j: int, t0: float, hs: float, g0: float, g1: float) -> float:
        """:meth:`locate` for biped ``j``'s leg-tension guard (:meth:`tension`, no rate known), by
        an Illinois (modified regula falsi) search on its values, bracketed to
        ``EVENT_TIME_TOL``."""
        sign = DIRECTION[GK_TENSION]
        a, fa = 0.0, sign * g0  # fa < 0: not crossed
        b, fb = 1.0, sign * g1  # fb >= 0: crossed
        at = 1.0
        side = 0
        for _ in range(MAX_LOCATE_ITERATIONS):
            if (b - a) * hs <= EVENT_TIME_TOL:
                break
            s = (a * fb - b * fa) / (fb - fa)
            if not (a < s < b):
                s = 0.5 * (a + b)
            self.step_from(self.state0, t0, s * hs)
            self.counts["event_resteps"] += 1
            at = s
            fs = sign * self.tension(j)
            if kn.past(GK_TENSION, fs):
                b, fb = s, fs
                if side == 1:
                    fa *= 0.5
                side = 1
                if fs <= 1e-15:
                    break
            else:
                a, fa = s, fs
                if side == -1:
                    fb *= 0.5
                side = -1
        if at != b:
            self.step_from(self.state0, t0, b * hs)
            self.counts["event_resteps"] += 1
        return b

    # ------------------------------------------------------------------ events
    def settle_legs(self) -> None:
        """Remove the legs' residual length rates (the soft constraint's velocity error).

        RK4 on the stiff constraint mode leaves each leg a length rate of ~3e-4 h (e.g. 3e-6 at
        h = 0.01) while the length itself stays within 1e-8; the analytic legs have none. Before
        sensing and before the step's impulses the velocities are projected onto the legs'
        tangent space (the heel-strike map itself), so that events see a consistent state.
        """
        m, d = self.m, self.d
        # The projection needs the position stage only (tendon Jacobians, mass matrix); after
        # it the velocity kinematics (cvel) are brought up to date. Constraint forces are left
        # to the immediate-event check (Runner._immediate), which runs mj_forward.
        if self.extra_rows is None:
            self.jumps.settle(self._with_ties(self.active_legs()))
        else:
            mujoco.mj_fwdPosition(m, d)
            self.project(self.active_legs())
        self.cmj.surface.enforce(d)
        mujoco.mj_comVel(m, d)

    def midstance(self, j: int) -> None:
        """Run the shared controller for biped ``j`` on the current MuJoCo state."""
        m, d, c = self.m, self.d, self.cmj
        self.settle_legs()
        mujoco.mj_subtreeVel(m, d)
        self._plan(j, d.subtree_com[c.root_body[j]], d.subtree_linvel[c.root_body[j]])
        self.armed[j] = 1
        self.counts["midstance_events"] += 1

    def surface_now(self, j: int) -> tuple[float, float]:
        """The deck under biped ``j``'s stance foot now: displacement and velocity (what its
        controller senses)."""
        if self.deck is None:
            return self.cmj.surface.state(self.d)
        return self.deck.deck(self.d, self.deck.coef[j])

    def _plan(self, j: int, pos: np.ndarray, vel: np.ndarray) -> None:
        xs, xsd = self.surface_now(j)
        g = self.gait[j].tolist()
        (x, y), (xd, yd) = pos[:2].tolist(), vel[:2].tolist()
        fx, fy = self.foot[j].tolist()
        sensed = Sensed(x, y, xd, yd, fx, fy, float(self.crowd.line_x[j]), xs, xsd)
        if self.lateral is None:
            plan = self.controller.step(sensed, g[core.G_STEP], g[core.G_PUSH], g[core.G_YD_MEAS],
                                        g[core.G_YREL_MEAS])
        else:  # errors from the swaying nominal orbit, mirrored to the stance side
            side = float(self.body_runtime.side()[j])
            x_rel, xd, step = (side * self.lateral[j]).tolist()
            plan = self.controller.step(sensed, g[core.G_STEP], g[core.G_PUSH], g[core.G_YD_MEAS],
                                        g[core.G_YREL_MEAS], x_rel, xd, step)
        self.plan[j] = (plan.foot_x, plan.foot_y, plan.push_off)
        if self.deck is not None:  # the heel-strike guard's deck: where the planned foot lands
            self.scan.deck_coef[j] = self._phis(j, plan.foot_y)

    def _leg_direction_x(self, j: int) -> float:
        """Lateral component of biped ``j``'s unit leg vector, foot site to hip site [1].

        The leg is a straight tendon between the two sites, so an impulse p along it pushes the
        surface at the foot by ``-p u_x`` whatever the body model.
        """
        c, xpos = self.cmj, self.d.site_xpos
        hx, hy_, hz = xpos[c.hip_site[j]].tolist()
        fx, fy, fz = xpos[c.foot_site[j]].tolist()
        dx, dy, dz = hx - fx, hy_ - fy, hz - fz
        return dx / math.sqrt(dx * dx + dy * dy + dz * dz)

    def heel_strike(self, group: list[int]) -> tuple[np.ndarray, float]:
        """Push-off, foot relocation and all-legs projection for the stepping ``group``.

        Returns:
            ``(records, longest)``: (len(group), NFOOT) footstep rows and the longest new leg [l0].
        """
        m, d, c = self.m, self.d, self.cmj
        self.settle_legs()
        if not self.measure_mid:
            mujoco.mj_subtreeVel(m, d)
            for j in group:
                self._plan(j, d.subtree_com[c.root_body[j]], d.subtree_linvel[c.root_body[j]])
        records = np.zeros((len(group), core.NFOOT))
        t = float(d.time)
        gi = np.array(group, dtype=np.int64)
        if self._compiled_heel:  # the same steps, compiled
            return self._heel_compiled(gi, t, records)
        # a. push-off along the old legs (one after another, in the group's order)
        push = self.plan[gi, 2]
        mass = c.mass[gi]
        if self.deck is None:
            before, after = self.jumps.push(self.leg_tendon[gi], mass * push)
        else:
            before, after = self._push_on_span(gi, mass * push)
        records[:, core.F_TIME] = t
        records[:, core.F_BIPED] = group
        records[:, core.F_PUSH] = push
        records[:, core.F_PUSH_WORK] = push * 0.5 * (before + after)
        extra = self.extra_work
        for g, j in enumerate(group):
            records[g, core.F_PUSH_LATERAL] = -float(mass[g]) * push[g] * self._leg_direction_x(j)
            records[g, core.F_EXTRA_POS], records[g, core.F_EXTRA_NEG] = extra[j].tolist()
            extra[j] = 0.0
        # b. the planned feet become the stance feet; each new leg is held at its length
        site_pos, foot_site = m.site_pos, c.foot_site
        for g, j in enumerate(group):
            fx, fy = self.plan[j, :2].tolist()
            self.foot[j] = fx, fy
            site_pos[foot_site[j]] = (fx, fy, 0.0)
            if self.deck is not None:  # the foot body to the deck at the new span position
                self.deck.place(m, d, j, self._phis(j, fy))
            records[g, core.F_FOOT_X], records[g, core.F_FOOT_Y] = fx, fy
        if self.body_heel_strike is not None:  # swap stance legs, move sites, switch pins
            self.body_heel_strike(group)
        mujoco.mj_fwdPosition(m, d)  # the moved sites: tendon lengths, Jacobians
        legs = c.leg_tendon[gi]
        lengths = d.ten_length[legs]
        self.held[gi] = lengths - m.tendon_length0[legs]
        # c. heel strike: zero the length rate of every active leg
        active = self.active_legs()
        owner = (self.all_owners if active is self.all_legs
                 else [self.biped_of_tendon[int(t)] for t in active])
        impulse, rate = self.project(active)
        per_mass = impulse / c.mass[owner]
        work = (0.5 * per_mass * rate).tolist()
        per_mass, impulse = per_mass.tolist(), impulse.tolist()
        for i, j in enumerate(owner):
            if j in group:
                g = group.index(j)
                records[g, core.F_HEEL] = per_mass[i]
                records[g, core.F_HEEL_WORK] = work[i]
                records[g, core.F_HEEL_LATERAL] = -impulse[i] * self._leg_direction_x(j)
            elif work[i] > 0.0:
                extra[j, 0] += work[i]
            else:
                extra[j, 1] += work[i]
        c.surface.enforce(d)
        for j in group:
            self.armed[j] = 0
            self.t_hs[j] = t
        # A fresh step starts here: Runner._immediate prepares it (guards, leg targets) and
        # runs mj_forward.
        self.scan.fp[kn.FP_HAS_PREV] = 0.0
        return records, float(lengths.max())


    def _push_on_span(self, gi: np.ndarray, impulses: np.ndarray) -> tuple[np.ndarray,
                                                                            np.ndarray]:
        """:meth:`.jumps.Jumps.push` on a span: each push-off, then the projection onto the
        ties (:meth:`.span.SpanDeck.transmit`), so that the modes take the reaction at the old
        foot; ``(before, after)``: each leg's length rate before its push and after both."""
        before, after = np.empty(gi.size), np.empty(gi.size)
        zero = np.zeros(1)
        for g, j in enumerate(gi.tolist()):
            leg = self.leg_tendon[j:j + 1]
            before[g] = self.jumps.push(leg, impulses[g:g + 1])[0][0]
            self.deck.transmit(self.jumps)
            after[g] = self.jumps.push(leg, zero)[0][0]  # (no impulse: the rate now)
        return before, after

    def _heel_compiled(self, gi: np.ndarray, t: float,
                       records: np.ndarray) -> tuple[np.ndarray, float]:
        """:meth:`heel_strike` after the settling (and planning), compiled
        (:func:`.jumps.heel_feet`, :meth:`project`, :func:`.jumps.heel_records`)."""
        m, d, c, jp = self.m, self.d, self.cmj, self.jumps
        longest = jumps.heel_feet(
            jp.fns, jp.ptrs, jp.ten_j, jp.rownnz, jp.rowadr, jp.colind, jp.qvel, jp.jac,
            jp.minv_jt, gi, self.leg_tendon, self.plan, c.mass, self.extra_work, self.foot,
            m.site_pos, c.foot_site, c.hip_site, d.site_xpos, d.ten_length, m.tendon_length0,
            self.held, t, records)
        impulse, rate = self.project(self.all_legs)
        jumps.heel_records(gi, self._owners, impulse, rate, c.mass, c.hip_site, c.foot_site,
                           d.site_xpos, self.extra_work, records, self.armed, self.t_hs, t)
        c.surface.enforce(d)
        self.scan.fp[kn.FP_HAS_PREV] = 0.0
        return records, float(longest)


class Runner:
    """Advances a :class:`Crowd` to a stop time, a fall or a number of section crossings."""

    def __init__(self, crowd: Crowd, rec: Recorder | None):
        self.c = crowd
        self.rec = rec
        self.fall: Fall | None = None
        self.sections = 0
        # Paused at a sample (advance(pause=True)): the next advance goes on from the data as
        # it is, without starting a step (which would restart the legs' compensation).
        self.paused = False
        # A paused run also pauses right after recording this sample or a later one (an onset
        # watch's next possible stop, mjbridge.onset), wall time or not; None: only by it.
        self.pause_sample: int | None = None
        # The samples recorded by one compiled call where the body state is the compiled one.
        self._sample = None
        c = crowd
        if rec is not None and not c.joints.empty and rec.joint_pos is None:
            rec.add_joints(c.p, c.joints.names)
        if (rec is not None and c.jumps.native and c.extra_rows is None and c._legs_fixed
                and c.deck is None and c.joints.empty):
            self._sample = c.jumps.sampler(
                c.all_legs, c.qvel_save, c._root_body, c.cmj.surface.qpos, c.cmj.surface.dof,
                rec, core.CT_SAMPLE, c.foot, c.scan.biped, kn.B_PLAN_X, c.armed)

    def record_sample(self) -> None:
        """Record the sample ``rec.ctr[CT_SAMPLE]`` (its time ``k * sample_dt``) at the state now
        (the run loop does at every sample time; a caller that changed the crowd at one, too)."""
        if self._sample is not None and self._sample():
            return
        rec = self.rec
        k = int(rec.ctr[core.CT_SAMPLE])
        if k >= rec.t.shape[0]:
            return
        c = self.c
        rec.t[k] = k * rec.sample_dt
        # (the run loop's next MuJoCo call is a step, or mj_forward after a prepared step)
        rec.y[k] = c.body_state(restore=False)
        if rec.joint_pos is not None:  # MuJoCo's joint state at the sample
            rec.joint_pos[k] = c.d.qpos[c.joints.qpos]
            rec.joint_vel[k] = c.d.qvel[c.joints.dof]
            rec.joint_force[k] = _bodies.joint_forces(c)
        rec.foot[k] = c.foot
        rec.plan[k] = c.plan[:, :2]
        rec.armed[k] = c.armed
        rec.ctr[core.CT_SAMPLE] = k + 1

    def restore(self, loaded) -> None:
        """After :meth:`Crowd.restore` at a pause point: take its sample again (the last one
        recorded), which leaves MuJoCo's data as the paused run's sample left it, and check
        that it recurs bit for bit."""
        rec = self.rec
        k = int(rec.ctr[core.CT_SAMPLE]) - 1
        if k < 0 or abs(k * rec.sample_dt - float(self.c.d.time)) > 1e-9:
            raise MjbridgeError(f"{loaded.path}: damaged checkpoint (not at a sample)")
        names = ("y", "foot", "plan", "armed", *(() if rec.joint_pos is None
                                                 else rec.JOINT_ARRAYS))
        saved = {a: getattr(rec, a)[k].copy() for a in names}
        rec.ctr[core.CT_SAMPLE] = k
        with self.c.body_runtime.active():  # (as in the run loop)
            self.record_sample()
        self.c.restore_body(loaded)  # (what a body's callbacks counted there, counted once)
        if any(not np.array_equal(saved[a], getattr(rec, a)[k]) for a in names):
            raise MjbridgeError(f"{loaded.path}: damaged checkpoint (its last sample does not "
                                "recur from its state)")
        self.paused = True

    def _next_sample_time(self) -> float:
        if self.rec is None:
            return math.inf
        return float(self.rec.ctr[core.CT_SAMPLE]) * self.rec.sample_dt

    def _log(self, records: np.ndarray) -> None:
        if self.rec is None:
            return
        rec = self.rec
        while rec.ctr[core.CT_STEPS] + records.shape[0] > rec.steps.shape[0]:
            rec.grow_steps()
        n = int(rec.ctr[core.CT_STEPS])
        rec.steps[n:n + records.shape[0]] = records
        rec.ctr[core.CT_STEPS] = n + records.shape[0]

    def _immediate(self) -> bool:
        """Start a step at the current state (after a jump, at the start): prepare it
        (:meth:`Crowd.compensate`: guards and leg targets), run ``mj_forward`` and handle the
        events already due; True if the run ends."""
        c = self.c
        d = c.d
        due = c.due
        # (the same calls compiled where the crowd's own scanner and leg forces are used)
        native = (c.native if c.native is not None and c.scan is c.native.scan
                  and c.body_leg_force is None else None)
        for _ in range(4 * c.p + 4):
            if native is not None:
                c.sync()
                code, n = native.start_step(c.biped_of_eq, c.force, c.weight, due)
            else:
                c.compensate()
                mujoco.mj_forward(c.m, d)
                code, n = kn.immediate_check(c.scan.gv, c.scan.kinds, c.leg_force(), c.weight,
                                             due)
            if code == 1:
                self.fall = Fall(n, float(d.time), core.FALL_REASONS[core.FALL_HEIGHT])
                return True
            if code == 2:
                self.fall = Fall(n, float(d.time), core.FALL_REASONS[core.FALL_TENSION])
                return True
            if not n:
                return False
            if self._heel(due[:n].tolist()):
                return True
        return False

    def _heel(self, group: list[int]) -> bool:
        c = self.c
        records, longest = c.heel_strike(group)
        self._log(records)
        if c.end_guard != GK_GEOM and longest > 1.0 + REACH_TOLERANCE:
            self.fall = Fall(group[0], float(c.d.time), core.FALL_REASONS[core.FALL_REACH])
            return True
        return False

    def advance(self, t_stop: float, section_target: int = 0, pause: bool = False) -> int:
        """Run to ``t_stop``; returns ``core.ST_DONE``, ``ST_FELL`` or ``ST_SECTION``, or (if
        ``pause``) ``ST_PAUSED`` at the first sample after ``PAUSE_S`` of wall time.

        A pause comes after the sample's stall check, where the loop's next MuJoCo call is the
        next step's ``mj_step``: the next call goes on from there, so pausing changes nothing
        (tests/test_mujoco_checkpoints.py), and a checkpoint taken there resumes bit for bit.
        """
        with self.c.body_runtime.active():
            return self._advance(t_stop, section_target, pause)

    def _advance(self, t_stop: float, section_target: int, pause: bool = False) -> int:
        c = self.c
        m, d = c.m, c.d
        h = c.h
        deadline = time.perf_counter() + PAUSE_S if pause else math.inf
        if self.paused:
            self.paused = False
        else:
            if self.rec is not None and self.rec.ctr[core.CT_SAMPLE] == 0 and d.time <= 1e-12:
                self.record_sample()
            c.scan.fp[kn.FP_SECTION] = 1.0 if section_target > 0 else 0.0
            if self._immediate():
                return core.ST_FELL
        scan, state0, before = c.scan, c.state0, c.before_step
        loop = c.native if before is None else None
        enforce = c.cmj.surface.enforce if c.cmj.surface.prescribed else None
        next_sample = self._next_sample_time()
        quiet = (0, kn.HIT_STALL)
        steps = 0
        # The loop body is the engine's per-step cost: MuJoCo's functions, the scanner's kernel
        # and its arguments are bound to locals; the timestep is written only when it changes.
        # The compiled loop (native.quiet_steps) makes the same calls until a step needs this
        # layer; the Python loop runs where it is not bound or a per-step hook is set.
        opt = m.opt
        get_state, mj_step = mujoco.mj_getState, mujoco.mj_step
        kinematics, com_pos, com_vel = mujoco.mj_kinematics, mujoco.mj_comPos, mujoco.mj_comVel
        scan_addressed, addr, dims, topo = kn.scan_addressed, scan.addr, scan.dims, scan.topo
        mode_step = kn.MODE_STEP
        timestep = math.nan
        try:
            while True:
                if loop is not None:
                    code = loop(t_stop, next_sample, h)
                    out = loop.out
                    steps += int(out[native.O_STEPS])
                    if code == native.Q_DONE:
                        return core.ST_DONE
                    t0, hs, t1 = float(out[native.O_T0]), float(out[native.O_HS]), float(
                        out[native.O_T1])
                    hits = int(out[native.O_HITS])
                else:
                    t0 = d.time
                    if t0 >= t_stop - 1e-12:
                        return core.ST_DONE
                    # next stop: the timestep grid, a sample time or the stop time
                    n = math.floor(t0 / h + 1e-9) + 1
                    t1 = min(n * h, next_sample, t_stop)
                    if t1 - t0 <= 1e-12:
                        t1 = min((n + 1) * h, t_stop)
                    hs = t1 - t0
                    if before is not None:
                        before()
                    get_state(m, d, state0, FULL)
                    if hs != timestep:
                        opt.timestep = timestep = hs
                    mj_step(m, d)
                    d.time = t1
                    if enforce is not None:
                        enforce(d)
                    steps += 1
                    kinematics(m, d)  # (what Scanner.__call__ does)
                    com_pos(m, d)
                    com_vel(m, d)
                    hits = scan_addressed(mode_step, t1, addr, dims, topo, d.efc_force)
                if hits not in quiet:
                    cands = self._candidates(hits, section_target)
                    if cands and c.deferred is not None and c.deferred.take(self, cands, t0,
                                                                              hs):
                        # the step's events, each on its walker alone, applied at t1: the
                        # step goes on to its sample and stall checks from the new step start
                        if self._immediate():
                            return core.ST_FELL
                    elif cands:
                        timestep = math.nan  # (re-steps change it)
                        status = self._events(cands, t0, hs, section_target)
                        if status != core.ST_RUNNING:
                            return status
                        if self._immediate():
                            return core.ST_FELL
                        continue
                    else:
                        scan.commit()
                    hits = kn.HIT_STALL  # check the stances (the kernel stopped before)
                sampled = abs(t1 - next_sample) <= 1e-9
                if sampled:
                    self.record_sample()
                    next_sample = self._next_sample_time()
                if hits:
                    stalled = np.flatnonzero(t1 - c.t_hs > core.STALL_STEPS * c.step_time)
                    if stalled.size:
                        self.fall = Fall(int(stalled[0]), t1, core.FALL_REASONS[core.FALL_STALLED])
                        return core.ST_FELL
                if sampled and t1 < t_stop - 1e-12 and (
                        time.perf_counter() >= deadline
                        or (self.pause_sample is not None
                            and self.rec.ctr[core.CT_SAMPLE] > self.pause_sample)):
                    self.paused = True
                    return core.ST_PAUSED
        finally:
            c.counts["mj_steps"] += steps

    def _candidates(self, hits: int, section_target: int) -> list[tuple]:
        """The events that may have happened in the last step, from the scanner's ``hits``.

        Returns:
            ``(kind, j, g0, r0, g1, r1)`` per candidate: guard values and rates [1/time unit]
            at the step's ends (NaN rates where none are known).
        """
        c = self.c
        cands: list[tuple] = []
        if hits & kn.HIT_GUARD:
            out = c.cand_rows
            n = kn.guard_candidates(c.scan.gv, c.scan.kinds, section_target > 0, out)
            for row in out[:n].tolist():
                cands.append((int(row[0]), int(row[1]), *row[2:]))
        if hits & kn.HIT_LOW_FORCE:
            c.counts["exact_force_checks"] += 1
            mujoco.mj_forward(c.m, c.d)
            force = c.leg_force() / c.weight
            for j in np.flatnonzero(force < 0.0):
                # F at the step start was >= 0 (checked then); it crossed inside the step.
                cands.append((GK_TENSION, int(j), 1.0, math.nan, float(force[j]), math.nan))
        return cands

    def _events(self, cands, t0: float, hs: float, section_target: int) -> int:
        """Locate the step's earliest events, land on the earliest and handle it.

        Each candidate's time is first predicted from the cubic Hermite interpolant of its guard
        (no MuJoCo work); only those predicted within ``PREDICT_MARGIN`` of the earliest are
        located on re-stepped states. The others happen later (or not at all once the earliest
        event has changed the state) and are found again by the steps after it.
        """
        c = self.c
        preds = [c.predict(kind, hs, g0, r0, g1, r1) for kind, _, g0, r0, g1, r1 in cands]
        first = min(preds)
        located = []
        landed = math.nan
        for pred, (kind, j, g0, _, g1, _) in zip(preds, cands, strict=True):
            if (pred - first) * hs > PREDICT_MARGIN:
                continue
            landed = c.locate(kind, j, t0, hs, g0, g1, pred)
            located.append((landed, _EVENT_OF[kind], kind, j))
        located.sort()
        s_best = located[0][0]
        if landed != s_best:  # the data holds the last located event: land on the earliest
            c.step_from(c.state0, t0, s_best * hs)
            c.counts["event_resteps"] += 1
        now = [e for e in located if (e[0] - s_best) * hs <= core.SIMULTANEOUS]
        c.counts["events"] += 1
        t = float(c.d.time)
        heel = [j for _, ev, _, j in now if ev == core.EV_HEEL]
        for _, ev, _kind, j in now:
            if ev == core.EV_SECTION:
                self.sections += 1
                if self.sections >= section_target:
                    return core.ST_SECTION
            elif ev in (core.EV_FALL_HEIGHT, core.EV_FALL_TENSION):
                reason = core.FALL_HEIGHT if ev == core.EV_FALL_HEIGHT else core.FALL_TENSION
                self.fall = Fall(j, t, core.FALL_REASONS[reason])
                return core.ST_FELL
            elif ev == core.EV_HEEL:
                if heel:
                    if self._heel(sorted(heel)):
                        return core.ST_FELL
                    heel = []
            else:
                c.midstance(j)
        return core.ST_RUNNING


@lru_cache(maxsize=8)
def _compiled(scenario_json: str, mass: bytes, line_x: bytes, groups: int) -> CrowdMj:
    scenario = Scenario.from_json(scenario_json)
    model, _ = setup(scenario)
    if model.mass.tobytes() != mass or model.line_x.tobytes() != line_x:
        model.mass = np.frombuffer(mass).copy()
        model.line_x = np.frombuffer(line_x).copy()
    return build(scenario, model)


def compiled_crowd(scenario: Scenario, model: CrowdModel) -> CrowdMj:
    """The compiled MuJoCo crowd of ``scenario`` with ``model``'s masses and walking lines.

    Cached (the last few): Poincare maps call the engine many times with the same model.
    """
    return _compiled(scenario.to_json(), model.mass.tobytes(), model.line_x.tobytes(),
                     model.groups)


def open_crowd(scenario: Scenario, model: CrowdModel | None = None,
               state: CrowdState | None = None) -> Crowd:
    """A compiled :class:`Crowd` of ``scenario``, loaded at ``state`` (if given).

    The way to drive the engine piece by piece (shooting, benchmarks, tests): advance it with a
    :class:`Runner`, read it with :meth:`Crowd.snapshot`. ``model`` and ``state`` default to the
    scenario's crowd setup (:func:`mjbridge.crowd.setup`).
    """
    if model is None:
        model, start = setup(scenario)
        state = start if state is None else state
    crowd = Crowd(scenario, model, compiled_crowd(scenario, model))
    if state is not None:
        crowd.load(state)
    return crowd


class MujocoRun(EngineRun):
    """A run on the MuJoCo engine: a compiled :class:`Crowd` driven by a :class:`Runner`.

    ``crowd`` and ``runner`` are the engine's own pieces, for the MuJoCo-specific parts of a
    caller (a body model's internal state, planning at a section). It pauses at samples
    (:meth:`Runner.advance`), where it checkpoints (:meth:`checkpoint`).
    """

    pauses = True

    def __init__(self, scenario: Scenario, model: CrowdModel, state: CrowdState, record: bool):
        self.scenario = scenario
        self.model = model
        self.crowd = open_crowd(scenario, model, state)
        self.rec = Recorder(scenario, model.groups) if record else None
        self.runner = Runner(self.crowd, self.rec)

    @property
    def fall(self) -> Fall | None:
        return self.runner.fall

    @property
    def t(self) -> float:
        return float(self.crowd.d.time)

    def plan_first(self) -> None:
        """Biped 0, exactly at mid-stance and not armed, plans its step now through the engine's
        controller (a body model with a swaying nominal gait starts its section map so)."""
        self.crowd.midstance(0)

    def advance(self, t_stop: float, sections: int = 0, pause: bool = False) -> int:
        return self.runner.advance(t_stop, section_target=sections, pause=pause)

    def checkpoint(self) -> dict[str, np.ndarray]:
        """The run's arrays at a pause point, or at its end: the crowd's state
        (:meth:`Crowd.checkpoint`) and what is recorded so far."""
        done = self.t >= self.scenario.run.duration - 1e-12
        if not (self.runner.paused or done) or self.runner.sections:
            raise MjbridgeError("a MuJoCo run checkpoints only where it paused or ended")
        return {**self.crowd.checkpoint(), **self.rec.checkpoint()}

    def restore(self, loaded) -> None:
        """Continue from a checkpoint (:meth:`checkpoint`) at its pause point."""
        self.rec.restore(loaded)
        self.crowd.restore(loaded)
        if self.t < self.scenario.run.duration - 1e-12:  # (else it ended: no step follows)
            self.runner.restore(loaded)

    def state(self) -> CrowdState:
        return self.crowd.snapshot()

    def result(self, falls: list[Fall], wall: float) -> Result:
        crowd = self.crowd
        rec = self.rec
        k = int(rec.ctr[core.CT_SAMPLE])
        if (rec.joint_pos is not None and not falls and k < rec.t.shape[0]
                and k * rec.sample_dt <= crowd.d.time + 1e-9):
            self.runner.record_sample()  # the end time's sample, joints with it
        final = crowd.snapshot()
        stats = dict(crowd.counts, footsteps=int(self.rec.ctr[core.CT_STEPS]),
                     timestep=self.scenario.run.timestep, **crowd.body_runtime.stats())
        return build_result(self.scenario, self.model, final, self.rec, falls, "mujoco", wall,
                            stats)


class MujocoEngine(Engine):
    """The MuJoCo engine (``run.timestep`` is MuJoCo's timestep); individual walkers on it too
    (:mod:`mjbridge.mujoco.individual`)."""

    name = "mujoco"

    def start(self, scenario: Scenario, model: CrowdModel | None = None,
              state: CrowdState | None = None, *, record: bool = True) -> MujocoRun:
        """As :meth:`Engine.start`; by default a body model with a swaying nominal gait starts on
        its own orbit (:func:`.shooting.initial_state`)."""
        if model is None:
            model, start = setup(scenario)
            if _bodies.get(scenario.run.body).sways:
                _shooting.apply_nominal(scenario, model)
                start = _shooting.initial_state(scenario, model, start)
            state = start if state is None else state
        if state is None:
            raise MjbridgeError("a MuJoCo run from a given crowd model needs its state")
        return MujocoRun(scenario, model, state, record)

    def simulate_individual(self, scenario: Scenario, *, progress: bool = False) -> Result:
        return INDIVIDUAL(scenario, progress=progress)

    def checkpoint_refusal(self, scenario: Scenario) -> str | None:
        """A body model whose runtime does not declare its own state
        (:func:`.bodies.checkpointed`) cannot checkpoint."""
        body = _bodies.get(scenario.run.body)
        if _bodies.checkpointed(body.runtime) is None:
            return (f"the {body.name} body model on the mujoco engine (its runtime's state "
                    "between steps is not declared for checkpoints)")
        return None

    def section_body(self, scenario: Scenario, model: CrowdModel) -> core.SectionBody | None:
        """A body model other than the point mass: its nominal gait set in ``model``
        (:func:`.shooting.apply_nominal`), its internal coordinates, and its own step's orbit
        where it sways (:func:`.shooting.body_gait`)."""
        if scenario.run.body == _bodies.POINT_MASS.name:
            return None
        _shooting.apply_nominal(scenario, model)  # the body model's own nominal gait
        body = _bodies.get(scenario.run.body)
        gait = None
        if body.sways:
            g = model.gaits[0]
            gait = _shooting.body_gait(body.name, float(g.step_frequency), float(g.speed),
                                       scenario.run.timestep)
        return core.SectionBody(body.sways, tuple(body.runtime.internal_names),
                                np.asarray(body.runtime.internal_mirror, dtype=float), gait)


MUJOCO = MujocoEngine()
# mjbridge.mujoco.individual.simulate_individual, which drives this engine's crowds, set by the
# package (mjbridge/mujoco/__init__.py).
INDIVIDUAL = None


def simulate(scenario: Scenario, progress: bool = False) -> Result:
    """Run ``scenario`` on the MuJoCo engine (:class:`MujocoEngine`).

    Returns:
        The same :class:`~mjbridge.result.Result` as the analytic engine, ``engine="mujoco"``.
    """
    return MUJOCO.simulate(scenario, progress=progress)

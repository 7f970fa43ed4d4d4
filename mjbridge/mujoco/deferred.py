"""Deferred events of individual walkers on the MuJoCo engine: an event costs O(1) in the crowd.

The exact handling (:meth:`.engine.Runner._events`) locates every mid-stance and heel strike on
re-steps of the whole model from the step start and goes on from the event with a remainder step
of the whole model, so a crowd of N walkers takes about ``1 + 2 x 1.2 N h`` whole-crowd steps per
grid step (1.2 events per walker per time unit) and its cost per walker grows with N. Here, as in
the analytic engine's individual walkers (:mod:`mjbridge.analytic.individual`), the whole crowd
takes its grid step ``[t0, t1]`` once, and each walker whose guard crossed in it is handled alone:

* **the event's walker is re-integrated alone**, on a one-walker MuJoCo model (the same body,
  leg softness and compensation, on rigid ground) in the deck's frame: it starts from its own
  state at ``t0`` (the step-start state the whole model saved), and the deck's motion over the
  step is prescribed as constant acceleration ``A = (Xdot1 - Xdot0) / hs`` (the frame's
  velocity is the deck's at both ends), felt as the force ``-m A``. The engine's own exact
  machinery runs on it (:class:`.engine.Runner`: Hermite prediction, Newton on re-steps of the
  one walker, the heel strike's push-off and projection, the controller at mid-stance sensing
  the earth-frame body and deck), so the footstep is located and applied as the exact handling
  does, at O(1) cost;
* **the deck and the other legs are corrected once per step**, whatever the number of events:
  the deck takes the change of the walkers' lateral momentum (legs are internal forces between
  deck and walkers: ``M dXdot = -sum_j m_j dxdot_j``, ``M dX = -sum_j m_j dx_j``, both starting
  at ``t0``), then one projection of every leg's length rate (the heel-strike map, solved by
  blocks through the deck, :mod:`.jumps`) takes the deck's velocity change to every stance leg,
  its work counted as the exact projection's (each leg's extra work).

**The point-mass biped** (:class:`Alone`): one one-walker model per run, patched at every event
with the walker's mass, inertia and the inverse weights of its slides and leg; the frame's
force ``-m A`` on its lateral slide. A mid-stance keeps the whole model's state (the old leg's
flow, which the whole step already integrated, does not depend on the plan) and takes the
plan; a heel strike writes the walker's state at ``t1`` (its new leg, the foot moved, the held
length) back into the whole model.

**Body models** (``legs``, ``pelvis``, ``jointed``; :class:`BodyAlone`, :class:`BodyAlones`):
each walker has a one-walker model of its own, compiled once per run from its drawn mass,
walking line and nominal gait (the body runtime's gains follow from the compiled masses; about
5 ms per walker) when its deck's crowd is made. The walker moves in and out of it with the
state :meth:`.engine.Crowd.keep` names (root slides, the body's joints, held leg length, the
body runtime's own through :meth:`.bodies.BodyRuntime.keep` / ``resume``; and its controls and
equality switches), written directly: the whole crowd is touched O(1) times per step, not per
event, and the other walkers' leg compensation is left as it is. The frame's acceleration acts
on every body i of the walker as ``-m_i A`` at its centre of mass (the lateral component of
the one-walker model's gravity), so that it also turns a trunk's roll, not only the root; the
softness of the rows that touch the deck (MuJoCo's R from the inverse weights at qpos0: the
leg tendon's and, in a pin, the deck body's) is the whole model's. Both a mid-stance and a
heel strike write the walker's state at ``t1`` back (a body's flow depends on the plan from the
mid-stance on: its swing leg heads for the planned foot); the deck takes the change of each
such walker's lateral momentum (its root's subtree) and of its lateral centre of mass less the
jumps its landings made (a body that places its landing leg on the foot by its joints moves its
centre of mass without a force, which the exact handling's deck does not follow), and the one
projection zeroes every leg's length rate together with the body's extra constraint rows (its
stance pins: the projection the exact heel strike uses).

**Error against the exact handling.** Per heel strike: the deck's velocity jump ``I_x / M`` (the
lateral impulses of push-off and heel strike, and a body's pins') is missing from the walker's
frame and from the other legs for at most one step, ``|dX| <= h sum_e |I_e| / M`` (the analytic
engine's bound, ``tests/test_individual.py``); the walker's own projection sees a rigid deck
(its effective mass along the leg off by the relative ``m u_x^2 / M``); the prescribed frame
differs from the deck's path by ``hs^3 |X'''| / 12`` in position. ``tests/test_mujoco_deferred.py``
measures the whole runs against the exact handling within the first bound, with the same
footstep sequences, for the point mass and every body (a body's I_e its change of lateral
momentum across its heel strike), and that every deferred step keeps the lateral momentum of
deck and walkers to rounding. (The ``legs`` body's swing servos hold their controls over each
MuJoCo step, so in its exact handling, which starts a step at every walker's event, every
walker's servos change their controls at every other walker's event; in the deferred run they
change on the grid and at the walker's own events.)

**Where it runs** (:func:`chosen`, the rule of :data:`DEFERRED_FROM`): individual walkers on
the bridge, ``controller.measure_at = midstance``, the compiled event search bound (for the
point mass, the compiled loop) and no per-step hook but the body model's own, from
``DEFERRED_FROM`` walkers on the deck on (``coupling="auto"``), or always (``"deferred"``);
below it, and for every other case, each event is exact. A step in which a guard other than a
mid-stance or step end crossed (a fall, a low leg force), or in which a walker's own run met
anything but its mid-stance or step end, takes the exact handling as a whole (the step start
is still saved), so falls are located exactly as before; so does a step whose crossing the
walker alone does not meet (a guard within rounding of the step's end).

**State.** Nothing persists between steps: every event loads its walker into its one-walker
model afresh from the whole model's step-start state and tables (the one-walker runtime's
running figures, e.g. the ``legs`` landing error, are folded into the crowd's,
:meth:`.bodies.BodyRuntime.take_figures`). A checkpoint of a run needs only the whole crowd's
(:meth:`.engine.Crowd.checkpoint`) and the choice of coupling, which follows from the scenario
and the deck's size; the one-walker models are compiled again on resuming.
"""

from __future__ import annotations

import mujoco
import numpy as np

from mjbridge import core
from mjbridge.core import GK_DURATION, GK_FORWARD, GK_GEOM, GK_MID, CrowdModel
from mjbridge.crowd import surface_vector
from mjbridge.errors import MjbridgeError
from mjbridge.mujoco import bodies as _bodies
from mjbridge.mujoco import engine as eng
from mjbridge.mujoco import kernels as kn
from mjbridge.mujoco.build import build
from mjbridge.mujoco.surface import SURFACE_BODY

# From this many walkers on the deck on, individual walkers' events are deferred (``auto``),
# for every body. Below it the exact handling (1 + 2.4 N h whole-crowd steps per grid step)
# costs about as much per walker as a deferred event's one-walker run (the point mass at
# N = 20: 1572-2076 us per walker per time unit exact, 1664-1916 deferred; at N = 32 deferred
# is cheaper; the bodies at N = 20 about even, benchmarks/README.md) and it stays the
# reference of every test.
DEFERRED_FROM = 20
COUPLINGS = ("auto", "exact", "deferred")
# The guards a deferred step may hold: mid-stance and the step ends.
_KINDS = (GK_MID, GK_GEOM, GK_FORWARD, GK_DURATION)


def unfit(crowd: eng.Crowd) -> str:
    """Why ``crowd``'s events cannot be deferred (empty if they can)."""
    sc = crowd.scenario
    if sc.surface.kind != "bridge":
        return f"the {sc.surface.kind} is not the bridge"
    if sc.run.body != _bodies.POINT_MASS.name:
        return _body_unfit(crowd)
    if not crowd.measure_mid:
        return "controller.measure_at is not midstance"
    if crowd.native is None or not crowd._compiled_heel or crowd.before_step is not None:
        return "the compiled step loop is not active"
    return ""


def _body_unfit(crowd: eng.Crowd) -> str:
    """:func:`unfit` for a body model other than the point mass (:class:`BodyAlone`)."""
    sc, rt = crowd.scenario, crowd.body_runtime
    if not crowd.measure_mid:
        return "controller.measure_at is not midstance"
    if crowd.native is None or crowd.scan is not crowd.native.scan:
        return "the compiled event search is not active"
    if crowd.before_step is not None and crowd.before_step != rt.before_step:
        return "a per-step hook other than the body model's is set"
    if crowd.m.na or crowd.m.nmocap:
        return (f"the {sc.run.body} body has actuator or mocap states, which a walker's "
                "one-walker model is not given")
    if _bodies.checkpointed(type(rt)) is None:
        return (f"the {sc.run.body} body's runtime does not declare its state between steps, "
                "which a walker carries into its one-walker model")
    return ""


def chosen(crowd: eng.Crowd, choice: str = "auto") -> bool:
    """Whether ``crowd`` (a deck of individual walkers) takes deferred events: ``choice`` unless
    ``auto`` (from :data:`DEFERRED_FROM` walkers on where :func:`unfit` finds nothing).

    Raises:
        MjbridgeError: an unknown ``choice``, or ``deferred`` for a crowd that cannot take it.
    """
    if choice not in COUPLINGS:
        raise MjbridgeError(f"unknown coupling {choice!r}; choose from {', '.join(COUPLINGS)}")
    if choice == "exact" or crowd.p == 0:
        return False
    why = unfit(crowd)
    if choice == "deferred" and why:
        raise MjbridgeError(f"deferred events need individual walkers on the bridge with the "
                            f"compiled loop: {why}")
    return not why and (choice == "deferred" or crowd.p >= DEFERRED_FROM)


class _AloneCrowd(eng.Crowd):
    """The one-walker crowd of :class:`Alone`: rigid ground as the deck's frame, whose motion
    (``frame``: t0, X0, Xdot0, A) its controller senses with the body in the earth frame."""

    frame = (0.0, 0.0, 0.0, 0.0)

    def surface_now(self, j: int) -> tuple[float, float]:
        t0, x0, v0, a = self.frame
        tau = float(self.d.time) - t0
        return x0 + v0 * tau + 0.5 * a * tau * tau, v0 + a * tau

    def _plan(self, j: int, pos: np.ndarray, vel: np.ndarray) -> None:
        xs, xsd = self.surface_now(j)
        pos, vel = pos.copy(), vel.copy()
        pos[0] += xs
        vel[0] += xsd
        super()._plan(j, pos, vel)


class _AloneRunner(eng.Runner):
    """A :class:`.engine.Runner` of the one-walker crowd that keeps its footstep records."""

    def __init__(self, crowd: eng.Crowd):
        super().__init__(crowd, None)
        self.records: list[np.ndarray] = []

    def _log(self, records: np.ndarray) -> None:
        self.records.append(records.copy())


class _BodyAloneRunner(_AloneRunner):
    """:class:`_AloneRunner` of a body model's walker, which also sums the lateral jumps of
    its centre of mass at its heel strikes (``jump``): a body that places its landing leg on
    the foot by its joints (:meth:`.bodies.BodyRuntime.heel_strike`) moves its links, and so
    its centre of mass, without a force, which the deck must not take as the walker's motion
    (:meth:`Deferred.take`'s correction of the deck's position)."""

    def __init__(self, crowd: eng.Crowd):
        super().__init__(crowd)
        self.jump = 0.0
        self.root = int(crowd.cmj.root_body[0])

    def _com_x(self) -> float:
        m, d = self.c.m, self.c.d
        mujoco.mj_kinematics(m, d)  # (a function of the positions alone: nothing else moves)
        mujoco.mj_comPos(m, d)
        return float(d.subtree_com[self.root, 0])

    def _heel(self, group: list[int]) -> bool:
        before = self._com_x()
        fell = super()._heel(group)
        self.jump += self._com_x() - before
        return fell


class Alone:
    """One walker of a crowd re-integrated alone over a grid step (module docstring).

    Built once per run (one compilation) from the run's scenario on rigid ground; each event
    writes its walker's constants (mass, gait, walking line, its leg's softness weight) and
    state into it.
    """

    def __init__(self, scenario, model: CrowdModel):
        # the walker alone on rigid ground: the run's own stop rule has no deck there
        sc = scenario.with_updates({"surface.kind": "ground", "walkers.stop_at_onset": False})
        one = CrowdModel(mass=model.mass[:1].copy(), line_x=model.line_x[:1].copy(),
                         gait=model.gait[:1].copy(), surf=surface_vector(sc), ctrl=model.ctrl,
                         gaits=[model.gaits[0]])
        self.crowd = _AloneCrowd(sc, one, build(sc, one))
        self.runner = _AloneRunner(self.crowd)
        a, m = self.crowd, self.crowd.m
        if (m.nq, m.nv, m.na, m.nu, m.nmocap) != (3, 3, 0, 0, 0):
            raise MjbridgeError("a deferred event's walker is the point-mass biped alone (its "
                                "three slides)")
        self.root = int(a.cmj.root_body[0])
        self.dofs = a.cmj.root_dof[0]
        self.qadr = a.cmj.root_qpos[0]
        self.leg = int(a.cmj.leg_tendon[0])
        self.length0 = float(m.tendon_length0[self.leg])
        self.unit_inertia = m.body_inertia[self.root] / m.body_mass[self.root]
        self.steps = 0  # MuJoCo steps of the one walker (its grid steps and re-steps)

    def run(self, c: eng.Crowd, j: int, t0: float, t1: float, qpos0: np.ndarray,
            qvel0: np.ndarray, frame: tuple[float, float, float, float]):
        """Walker ``j`` of crowd ``c`` from its state at ``t0`` (``qpos0``, ``qvel0``: the whole
        model's) to ``t1`` in the deck frame ``frame`` (t0, X0, Xdot0, A).

        Returns:
            ``(status, records, events)``: the one-walker run's ``core.ST_*``, its footstep
            rows and its number of events.
        """
        a, cm = self.crowd, c.cmj
        m, d = a.m, a.d
        mass = float(cm.mass[j])
        # the walker's constants
        m.body_mass[self.root] = mass
        m.body_subtreemass[self.root] = mass
        m.body_subtreemass[0] = mass
        m.body_inertia[self.root] = mass * self.unit_inertia
        wl = int(cm.leg_tendon[j])
        m.tendon_invweight0[self.leg] = c.m.tendon_invweight0[wl]
        m.dof_invweight0[self.dofs] = c.m.dof_invweight0[cm.root_dof[j]]
        m.dof_M0[self.dofs] = c.m.dof_M0[cm.root_dof[j]]
        m.body_invweight0[self.root] = c.m.body_invweight0[cm.root_body[j]]
        a.cmj.mass[0] = mass
        a.weight[0] = c.weight[j]
        a.scan.biped[0, kn.B_WEIGHT] = c.weight[j]
        a.gait[0] = c.gait[j]
        a.step_time[0] = c.step_time[j]
        a.scan.biped[0, kn.B_STEP_TIME] = c.step_time[j]
        a.crowd.line_x[0] = c.crowd.line_x[j]
        # its state at t0 in the deck's frame
        _, x0, v0, acc = frame
        # (what mj_step reads of the data, all written: the walker's slides are its only
        # joints; the solver's warm start is zeroed so that a run depends on its state alone)
        d.time = t0
        d.qacc_warmstart[:] = 0.0
        com = qpos0[cm.root_qpos[j]] + cm.com_at_zero[j]
        com[0] -= x0
        d.qpos[self.qadr] = com - a.cmj.com_at_zero[0]
        vel = qvel0[cm.root_dof[j]].copy()
        vel[0] -= v0
        d.qvel[self.dofs] = vel
        d.qfrc_applied[self.dofs[0]] = -mass * acc
        fx, fy = c.foot[j].tolist()
        a.foot[0] = fx, fy
        m.site_pos[a.cmj.foot_site[0]] = (fx, fy, 0.0)
        a.plan[0] = c.plan[j]
        a.armed[0] = c.armed[j]
        a.t_hs[0] = c.t_hs[j]
        a.extra_work[0] = c.extra_work[j]
        a.held[0] = c.held[j] + float(c.m.tendon_length0[wl]) - self.length0
        a.frame = frame
        a.scan.fp[kn.FP_HAS_PREV] = 0.0
        before = a.counts["mj_steps"] + a.counts["event_resteps"]
        events = a.counts["events"]
        r = self.runner
        r.records = []
        r.fall = None
        status = r.advance(t1)
        self.steps += a.counts["mj_steps"] + a.counts["event_resteps"] - before
        rows = np.concatenate(r.records) if r.records else np.zeros((0, core.NFOOT))
        if abs(float(d.time) - t1) > 1e-12:
            status = core.ST_FELL  # (it stopped early: the exact handling takes the step)
        return status, rows, a.counts["events"] - events


def alone_for(scenario, model: CrowdModel):
    """The one-walker models of a run's deferred events: :class:`Alone` (one, patched per
    walker) for the point-mass biped, else :class:`BodyAlones` (one per walker)."""
    if scenario.run.body == _bodies.POINT_MASS.name:
        return Alone(scenario, model)
    return BodyAlones(scenario)


class _WalkerMap:
    """Where walker ``j`` of a crowd keeps what its one-walker model is given and gives back:
    its root slides and joints (:func:`.bodies.joint_layout`), its equalities (the leg's and
    the body's pins), actuators and leg tendon, each as ``(crowd's, one-walker model's)``
    index arrays."""

    def __init__(self, c: eng.Crowd, j: int, a: eng.Crowd):
        if c.joints.names != a.joints.names:
            raise MjbridgeError("a walker and its one-walker model have different joints")
        self.root_qpos = c.cmj.root_qpos[j], a.cmj.root_qpos[0]
        self.root_dof = c.cmj.root_dof[j], a.cmj.root_dof[0]
        self.qpos = c.joints.qpos[j], a.joints.qpos[0]
        self.dof = c.joints.dof[j], a.joints.dof[0]
        o = mujoco.mjtObj
        pairs = {}
        for obj, count in ((o.mjOBJ_EQUALITY, a.m.neq), (o.mjOBJ_ACTUATOR, a.m.nu),
                           (o.mjOBJ_TENDON, a.m.ntendon)):
            mine, theirs = [], []
            for i in range(count):
                name = mujoco.mj_id2name(a.m, obj, i) or ""
                if not name.startswith("biped0/"):
                    raise MjbridgeError(f"a one-walker model's element {name!r} is not its "
                                        "walker's")
                k = mujoco.mj_name2id(c.m, obj, f"biped{j}/{name[len('biped0/'):]}")
                if k < 0:
                    raise MjbridgeError(f"walker {j} has no {name[len('biped0/'):]!r}")
                theirs.append(k)
                mine.append(i)
            pairs[obj] = (np.array(theirs, dtype=np.int64), np.array(mine, dtype=np.int64))
        self.eq = pairs[o.mjOBJ_EQUALITY]
        self.act = pairs[o.mjOBJ_ACTUATOR]
        self.tendon = pairs[o.mjOBJ_TENDON]


class BodyAlone:
    """One walker of a body model re-integrated alone over a grid step (module docstring):
    its own one-walker model on rigid ground (its drawn mass, walking line and nominal gait,
    compiled once), in the deck's frame.

    The frame's acceleration A acts on every body i of the walker as the force -m_i A at its
    centre of mass: a uniform field, written as the lateral component -A of the model's
    gravity (MuJoCo applies gravity to every body at its centre of mass), so that it turns the
    body's internal joints too (a trunk's roll), not only its root. The constraint softness
    that depends on the deck (MuJoCo's R ~ the inverse weight at qpos0: the leg tendon's,
    whose foot is on the deck, and the deck body's in a pin's) is the crowd's, written at
    every event.
    """

    def __init__(self, scenario, c: eng.Crowd, j: int, owner: BodyAlones):
        self.owner = owner  # (which counts the steps)
        sc = scenario.with_updates({"surface.kind": "ground", "walkers.stop_at_onset": False})
        src = c.crowd
        one = CrowdModel(mass=src.mass[j:j + 1].copy(), line_x=src.line_x[j:j + 1].copy(),
                         gait=src.gait[j:j + 1].copy(), surf=surface_vector(sc), ctrl=src.ctrl,
                         gaits=[src.gaits[j]])
        if getattr(src, "body_gait_applied", False):  # (its nominal gait is not shot again)
            one.body_gait_applied = True
            if getattr(src, "lateral", None) is not None:
                one.lateral = src.lateral[j:j + 1].copy()
        self.crowd = _AloneCrowd(sc, one, build(sc, one))
        self.runner = _BodyAloneRunner(self.crowd)
        a = self.crowd
        if a.m.na or a.m.nmocap:
            raise MjbridgeError("a deferred event's walker has no actuator or mocap states")
        self.surface = mujoco.mj_name2id(a.m, mujoco.mjtObj.mjOBJ_BODY, SURFACE_BODY)
        self.leg = int(a.cmj.leg_tendon[0])
        self.length0 = float(a.m.tendon_length0[self.leg])
        self.root = int(a.cmj.root_body[0])

    def run(self, c: eng.Crowd, j: int, walker: _WalkerMap, deck_body: int, t0: float,
            t1: float, qpos0: np.ndarray, qvel0: np.ndarray,
            frame: tuple[float, float, float, float]):
        """Walker ``j`` of crowd ``c`` (its indices ``walker``; ``deck_body`` the crowd's deck)
        from its state at ``t0`` (``qpos0``, ``qvel0``: the crowd's) to ``t1`` in the deck
        frame ``frame`` (t0, X0, Xdot0, A), as :meth:`Alone.run`."""
        a = self.crowd
        m, d = a.m, a.d
        _, x0, v0, acc = frame
        # the deck's frame and the softness of the rows that touch the deck
        m.opt.gravity[0] = -acc
        m.tendon_invweight0[walker.tendon[1]] = c.m.tendon_invweight0[walker.tendon[0]]
        m.body_invweight0[self.surface] = c.m.body_invweight0[deck_body]
        # its state at t0 in the deck's frame (everything mj_step reads of the data, written:
        # the walker's joints, controls, equality switches; no applied forces and a zero warm
        # start, so that a run depends on its state alone)
        d.time = t0
        d.qacc_warmstart[:] = 0.0
        d.qfrc_applied[:] = 0.0
        d.xfrc_applied[:] = 0.0
        (wq, aq), (wv, av) = walker.root_qpos, walker.root_dof
        d.qpos[aq] = qpos0[wq]
        d.qpos[aq[0]] -= x0
        d.qvel[av] = qvel0[wv]
        d.qvel[av[0]] -= v0
        d.qpos[walker.qpos[1]] = qpos0[walker.qpos[0]]
        d.qvel[walker.dof[1]] = qvel0[walker.dof[0]]
        d.ctrl[walker.act[1]] = c.d.ctrl[walker.act[0]]
        d.eq_active[walker.eq[1]] = c.d.eq_active[walker.eq[0]]
        fx, fy = c.foot[j].tolist()
        a.foot[0] = fx, fy
        m.site_pos[a.cmj.foot_site[0]] = (fx, fy, 0.0)
        a.plan[0] = c.plan[j]
        a.armed[0] = c.armed[j]
        a.t_hs[0] = c.t_hs[j]
        a.extra_work[0] = c.extra_work[j]
        a.held[0] = c.held[j] + float(c.m.tendon_length0[c.cmj.leg_tendon[j]]) - self.length0
        a.body_runtime.resume(0, c.body_runtime.keep(j))
        a.frame = frame
        a.scan.fp[kn.FP_HAS_PREV] = 0.0
        before = a.counts["mj_steps"] + a.counts["event_resteps"]
        events = a.counts["events"]
        r = self.runner
        r.records = []
        r.fall = None
        r.jump = 0.0
        status = r.advance(t1)
        self.owner.steps += a.counts["mj_steps"] + a.counts["event_resteps"] - before
        rows = np.concatenate(r.records) if r.records else np.zeros((0, core.NFOOT))
        if abs(float(d.time) - t1) > 1e-12:
            status = core.ST_FELL  # (it stopped early: the exact handling takes the step)
        return status, rows, a.counts["events"] - events

    def give_back(self, c: eng.Crowd, j: int, walker: _WalkerMap, x1: float,
                  v1: float) -> tuple[float, float]:
        """After :meth:`run`: walker ``j`` of ``c`` goes on from the one walker's state at
        ``t1`` (the deck at ``x1``, ``v1``): its joints, its discrete state and its body
        runtime's. Returns its lateral centre of mass there less the jumps of its landings
        (:class:`_BodyAloneRunner`) and its lateral centre-of-mass velocity, earth frame.

        A mid-stance is written back too, not only a heel strike: a body's flow depends on the
        plan from the mid-stance on (its swing leg heads for the planned foot)."""
        a = self.crowd
        c.plan[j] = a.plan[0]
        c.armed[j] = a.armed[0]
        c.body_runtime.resume(j, a.body_runtime.keep(0))
        c.body_runtime.take_figures(a.body_runtime)
        m, d, cd = a.m, a.d, c.d
        (wq, aq), (wv, av) = walker.root_qpos, walker.root_dof
        cd.qpos[wq] = d.qpos[aq]
        cd.qpos[wq[0]] += x1
        cd.qvel[wv] = d.qvel[av]
        cd.qvel[wv[0]] += v1
        cd.qpos[walker.qpos[0]] = d.qpos[walker.qpos[1]]
        cd.qvel[walker.dof[0]] = d.qvel[walker.dof[1]]
        cd.ctrl[walker.act[0]] = d.ctrl[walker.act[1]]
        cd.eq_active[walker.eq[0]] = d.eq_active[walker.eq[1]]
        foot = a.foot[0]
        c.foot[j] = foot
        c.m.site_pos[c.cmj.foot_site[j]] = (float(foot[0]), float(foot[1]), 0.0)
        c.held[j] = (float(a.held[0]) + self.length0
                     - float(c.m.tendon_length0[c.cmj.leg_tendon[j]]))
        c.t_hs[j] = a.t_hs[0]
        c.extra_work[j] = a.extra_work[0]
        # its centre of mass and momentum per unit mass (the subtree of its root)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_comVel(m, d)
        mujoco.mj_subtreeVel(m, d)
        return (float(d.subtree_com[self.root, 0]) - self.runner.jump + x1,
                float(d.subtree_linvel[self.root, 0]) + v1)


class BodyAlones:
    """The one-walker models (:class:`BodyAlone`) of a run's walkers of a body model, one per
    walker, kept for the run: made for every walker of a deck when its crowd is (outside the
    run loop, where a body's MuJoCo callback may be installed, which compiling must not meet),
    keyed by what it is compiled from (mass, walking line, nominal gait)."""

    def __init__(self, scenario):
        self.scenario = scenario
        self.models: dict[bytes, BodyAlone] = {}
        self.steps = 0  # MuJoCo steps of the walkers alone (grid steps and re-steps)

    @staticmethod
    def key(c: eng.Crowd, j: int) -> bytes:
        src = c.crowd
        lateral = getattr(src, "lateral", None)
        return b"".join((np.asarray(src.mass[j]).tobytes(), np.asarray(src.line_x[j]).tobytes(),
                         np.asarray(src.gait[j]).tobytes(),
                         b"" if lateral is None else np.asarray(lateral[j]).tobytes(),
                         repr(src.gaits[j]).encode()))

    def prepare(self, c: eng.Crowd) -> list[BodyAlone]:
        """Each walker's one-walker model, in ``c``'s order (compiled where not yet)."""
        out = []
        for j in range(c.p):
            key = self.key(c, j)
            if key not in self.models:
                self.models[key] = BodyAlone(self.scenario, c, j, self)
            out.append(self.models[key])
        return out


class Deferred:
    """The deferred events of one crowd of individual walkers (module docstring).

    Args:
        crowd: the crowd (its scenario's walkers on the bridge, :func:`chosen`).
        alone: the run's :class:`Alone` (one per run: its model is compiled once).
    """

    def __init__(self, crowd: eng.Crowd, alone: Alone | BodyAlones):
        self.c = crowd
        self.alone = alone
        # a body model's walkers: each its own one-walker model, and where it keeps them
        self.walkers = alone.prepare(crowd) if isinstance(alone, BodyAlones) else None
        self.maps: dict[int, _WalkerMap] = {}
        self.deck_body = int(crowd.m.dof_bodyid[crowd.cmj.surface.dof])
        m, d = crowd.m, crowd.d
        self.xq, self.xv = int(crowd.cmj.surface.qpos), int(crowd.cmj.surface.dof)
        # the step-start buffer's layout (mjSTATE_FULLPHYSICS: time, qpos, qvel, ...), checked
        probe = np.arange(1.0, m.nq + m.nv + 1.0)
        keep = d.qpos.copy(), d.qvel.copy(), float(d.time)
        d.qpos[:], d.qvel[:], d.time = probe[:m.nq], probe[m.nq:], -1.0
        buf = np.empty(crowd.nstate)
        mujoco.mj_getState(m, d, buf, eng.FULL)
        d.qpos[:], d.qvel[:], d.time = keep
        if buf[0] != -1.0 or not np.array_equal(buf[1:1 + m.nq + m.nv], probe):
            raise MjbridgeError("MuJoCo's full physics state is not laid out as time, qpos, "
                                "qvel")
        self.nq, self.nv = m.nq, m.nv
        # the deck's generalized mass, its diagonal of M (constant: the walkers are trees of
        # their own, no body hangs from the deck's slide)
        self.deck_mass = float(m.dof_M0[self.xv])
        self.counts = {"deferred_steps": 0, "deferred_events": 0, "exact_steps": 0}

    def take(self, runner: eng.Runner, cands, t0: float, hs: float) -> bool:
        """The events of the step ``[t0, t0 + hs]`` (its scanner candidates ``cands``, MuJoCo's
        data at its end): each walker alone, then the deck and the legs once (module
        docstring). False (nothing changed) where the step takes the exact handling."""
        c = self.c
        if any(kind not in _KINDS for kind, *_ in cands):
            self.counts["exact_steps"] += 1
            return False
        if self.walkers is not None:
            return self._take_bodies(runner, cands, t0, hs)
        m, d = c.m, c.d
        qpos0, qvel0, x1, v1, t1, frame = self._step_frame(t0, hs)
        a = self.alone.crowd
        done = []
        n_events = 0
        for j in sorted({j for _, j, *_ in cands}):
            status, rows, events = self.alone.run(c, j, t0, t1, qpos0, qvel0, frame)
            if status != core.ST_DONE or not events:
                # (a fall, or a crossing the walker alone did not meet within the step: the
                # whole crowd's re-steps decide)
                self.counts["exact_steps"] += 1
                return False
            n_events += events
            done.append((j, rows, a.plan[0].copy(), int(a.armed[0]), float(a.t_hs[0]),
                         a.extra_work[0].copy(), float(a.held[0]), a.foot[0].copy(),
                         (a.d.qpos[self.alone.qadr].copy(), a.d.qvel[self.alone.dofs].copy())))
        cm = c.cmj
        dp = dx = 0.0
        heel = []
        for j, rows, plan, armed, t_hs, extra, held, foot, (qrel, vrel) in done:
            c.plan[j] = plan
            c.armed[j] = armed
            if not rows.size:  # a mid-stance: the whole model's flow, the plan
                continue
            heel.append(j)
            com = qrel + self.alone.crowd.cmj.com_at_zero[0]
            com[0] += x1
            vel = vrel.copy()
            vel[0] += v1
            qa, va = cm.root_qpos[j], cm.root_dof[j]
            new_q = com - cm.com_at_zero[j]
            mass = float(cm.mass[j])
            dx -= mass * (new_q[0] - d.qpos[qa[0]])
            dp -= mass * (vel[0] - d.qvel[va[0]])
            d.qpos[qa] = new_q
            d.qvel[va] = vel
            c.foot[j] = foot
            m.site_pos[cm.foot_site[j]] = (float(foot[0]), float(foot[1]), 0.0)
            wl = int(cm.leg_tendon[j])
            c.held[j] = held + self.alone.length0 - float(m.tendon_length0[wl])
            c.t_hs[j] = t_hs
            c.extra_work[j] = extra
            rows = rows.copy()
            rows[:, core.F_BIPED] = j
            runner._log(rows)
        self._count(n_events)
        if heel:
            # every leg's length rate (the deck's change, the moved walkers') projected once
            self._correct_deck(dx, dp, c.all_legs, c._owners)
        return True

    def _take_bodies(self, runner: eng.Runner, cands, t0: float, hs: float) -> bool:
        """:meth:`take` for a body model: each walker on its own one-walker model
        (:class:`BodyAlone`); the deck takes the change of each heel-striking walker's lateral
        momentum and centre of mass (its root's subtree), then one projection of every leg
        together with the body's extra rows (its pins: :meth:`.engine.Crowd.project`, the exact
        heel strike's)."""
        c = self.c
        m, d = c.m, c.d
        qpos0, qvel0, x1, v1, t1, frame = self._step_frame(t0, hs)
        done = []
        n_events = 0
        for j in sorted({j for _, j, *_ in cands}):
            walker = self.maps.get(j)
            alone = self.walkers[j]
            if walker is None:
                walker = self.maps[j] = _WalkerMap(c, j, alone.crowd)
            status, rows, events = alone.run(c, j, walker, self.deck_body, t0, t1, qpos0,
                                             qvel0, frame)
            if status != core.ST_DONE or not events:
                self.counts["exact_steps"] += 1
                return False
            n_events += events
            done.append((j, walker, alone, rows))
        # the heel-striking walkers' lateral centres of mass and momenta by the crowd's step
        # (its kinematics and centre-of-mass velocities are the step end's)
        mujoco.mj_subtreeVel(m, d)
        root = c.cmj.root_body
        old = {j: (float(d.subtree_com[root[j], 0]), float(d.subtree_linvel[root[j], 0]))
               for j, _, _, _ in done}
        dp = dx = 0.0
        for j, walker, alone, rows in done:
            com, vel = alone.give_back(c, j, walker, x1, v1)
            mass = float(c.cmj.mass[j])
            dx -= mass * (com - old[j][0])
            dp -= mass * (vel - old[j][1])
            if not rows.size:
                continue
            rows = rows.copy()
            rows[:, core.F_BIPED] = j
            runner._log(rows)
        self._count(n_events)
        # every leg's length rate and the body's pins projected once (the heel strike's map)
        active = c.active_legs()
        owner = (c._owners if active is c.all_legs
                 else np.array([c.biped_of_tendon[int(t)] for t in active], dtype=np.int64))
        self._correct_deck(dx, dp, active, owner)
        return True

    def _step_frame(self, t0: float, hs: float):
        """The step start's qpos and qvel (views into the saved state), the deck's position
        and velocity at the step's end, its end time, and the deck frame ``(t0, X0, Xdot0, A)``
        of constant acceleration over the step."""
        d, s0 = self.c.d, self.c.state0
        qpos0 = s0[1:1 + self.nq]
        qvel0 = s0[1 + self.nq:1 + self.nq + self.nv]
        x0, v0 = float(qpos0[self.xq]), float(qvel0[self.xv])
        x1, v1 = float(d.qpos[self.xq]), float(d.qvel[self.xv])
        return qpos0, qvel0, x1, v1, float(d.time), (t0, x0, v0, (v1 - v0) / hs)

    def _count(self, n_events: int) -> None:
        self.counts["deferred_steps"] += 1
        self.counts["deferred_events"] += n_events
        self.c.counts["events"] += n_events

    def _correct_deck(self, dx: float, dp: float, legs: np.ndarray, owner: np.ndarray) -> None:
        """The deck takes the walkers' lateral first-moment and momentum changes ``dx``,
        ``dp`` (legs are internal forces), then one projection of ``legs`` (their owners
        ``owner``) with the body's extra rows; each leg's work is counted as the exact
        projection's."""
        c = self.c
        m, d = c.m, c.d
        d.qpos[self.xq] += dx / self.deck_mass
        d.qvel[self.xv] += dp / self.deck_mass
        mujoco.mj_fwdPosition(m, d)
        impulse, rate = c.project(legs)
        work = 0.5 * impulse / c.cmj.mass[owner] * rate
        pos = work > 0.0
        c.extra_work[owner[pos], 0] += work[pos]
        c.extra_work[owner[~pos], 1] += work[~pos]
        c.scan.fp[kn.FP_HAS_PREV] = 0.0

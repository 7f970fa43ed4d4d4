"""The engines' shared vocabulary and recording: what every engine reads, writes and returns.

Both engines (the analytic engine, :mod:`mjbridge.analytic`, and the MuJoCo engine,
:mod:`mjbridge.mujoco`) import this module, never each other, for:

* the array layout of a crowd's state and constant tables (``NB``, ``G_*``, ``C_*``; the
  surface vector's is :mod:`mjbridge.surfaces`');
* the codes of guards, events, run status and counters (``GK_*``, ``EV_*``, ``ST_*``, ``CT_*``);
* fall reasons and thresholds (``FALL_*``, ``STALL_STEPS``), footstep-log columns (``F_*``);
* the crowd's constant arrays and state (:class:`CrowdModel`, :class:`CrowdState`);
* the recording of a run (:class:`Recorder`) and its :class:`~mjbridge.result.Result`
  (:func:`build_result`, :func:`fall_from`);
* the engine interface (:class:`Engine`, :class:`EngineRun`).

The integer constants are read by numba-compiled code as compile-time globals, so this file is
one of the compiled sources hashed for numba's cache (``mjbridge.analytic._SOURCES``).
"""

from __future__ import annotations

import contextlib
import math
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from tqdm import tqdm

from mjbridge import checkpoint, runcontrol, surfaces
from mjbridge.errors import MjbridgeError, ScenarioError
from mjbridge.gait import NominalGait
from mjbridge.params import Scenario
from mjbridge.result import Fall, Result

# --------------------------------------------------------------------------- state layout
# y: (2 + NB P,) = [X, Xdot, (x, y, z, xdot, ydot, zdot) of biped 0, ...]; body positions and
# velocities in the earth frame, non-dimensional (g = l0 = m_h = 1).
NB = 6  # state entries per biped

# Per-biped nominal-gait table columns.
G_STEP, G_VMID, G_PUSH, G_TIME, G_YD_MEAS, G_YREL_MEAS, G_END_TARGET = range(7)
NGAIT = 7

# Controller parameter vector.
C_K1, C_K2, C_K3, C_K4, C_W, C_XREF, C_FOOTREF, C_MEASURE, C_STEPEND = range(9)
NCTRL = 9
MEASURE_MIDSTANCE, MEASURE_STEP_END = 0, 1
END_LEG_LENGTH, END_DURATION, END_FORWARD = 0, 1, 2

# --------------------------------------------------------------------------- falls
FALL_NONE, FALL_HEIGHT, FALL_TENSION, FALL_STALLED, FALL_REACH = range(5)
FALL_REASONS = ("none", "body too low", "leg force negative", "no step taken", "foot out of reach")
# Fall thresholds (MODEL.md, Falls): body below half a leg length is a fall.
FALL_HEIGHT_LEVEL = 0.5
# A stance lasting this many nominal step times is a stall (the body rocks back; no step).
STALL_STEPS = 4.0

# --------------------------------------------------------------------------- footstep log
F_TIME, F_BIPED, F_FOOT_X, F_FOOT_Y, F_PUSH, F_HEEL, F_PUSH_WORK, F_HEEL_WORK = range(8)
F_PUSH_LATERAL, F_HEEL_LATERAL, F_EXTRA_POS, F_EXTRA_NEG = range(8, 12)
NFOOT = 12

# --------------------------------------------------------------------------- events
# Guard kinds: mid-stance, heel strike on the step's geometry, forward position, stance
# duration, body height, leg tension, Poincare section.
GK_MID, GK_GEOM, GK_FORWARD, GK_DURATION, GK_HEIGHT, GK_TENSION, GK_SECTION = range(7)
# Event kinds, in order of priority when two fall on the same instant.
EV_NONE, EV_SECTION, EV_FALL_HEIGHT, EV_FALL_TENSION, EV_HEEL, EV_MID = range(6)
# Two events closer than this [time units] are one simultaneous event (identical walkers).
SIMULTANEOUS = 1e-12

# Run status (what ended an advance). ST_PAUSED: a compiled loop spent its work budget
# (mjbridge.runcontrol) and returned where a later call resumes it exactly.
ST_RUNNING, ST_DONE, ST_FELL, ST_SECTION, ST_CAPACITY, ST_PAUSED = range(6)
# Counter slots of a recorder.
CT_SAMPLE, CT_STEPS, CT_SECTIONS, CT_STATUS, CT_FALL_BIPED, CT_FALL_REASON = range(6)
CT_MIDSTANCES, CT_RK4, CT_SUBSTEPS, CT_MERGED = 6, 7, 8, 9
NCTR = 10


# --------------------------------------------------------------------------- crowd
@dataclass
class CrowdModel:
    """Constant arrays of one run.

    Attributes:
        mass: (P,) biped masses [m_h].
        line_x: (P,) lateral position of each walking line, surface frame [l0].
        gait: (P, NGAIT) per-biped nominal-gait table (columns ``G_*``).
        surf: (NSURF,) surface vector (:func:`mjbridge.surfaces.vector`).
        ctrl: (NCTRL,) gains and option codes (``C_*``).
        gaits: the P nominal gaits.
    """

    mass: np.ndarray
    line_x: np.ndarray
    gait: np.ndarray
    surf: np.ndarray
    ctrl: np.ndarray
    gaits: list[NominalGait]

    @property
    def groups(self) -> int:
        """Number of simulated bipeds P."""
        return self.mass.shape[0]

    @property
    def step_frequencies(self) -> np.ndarray:
        """(P,) nominal step frequencies [1/time unit]."""
        return np.array([g.step_frequency for g in self.gaits])

    @property
    def step_lengths(self) -> np.ndarray:
        """(P,) nominal step lengths [l0]."""
        return np.array([g.step_length for g in self.gaits])


@dataclass
class CrowdState:
    """Mutable state of the hybrid system.

    Attributes:
        t: time [sqrt(l0/g)].
        y: (2 + 6P,) continuous state ``[X, Xdot, (x, y, z, xdot, ydot, zdot) per biped]``.
        foot: (P, 2) stance feet, surface frame [l0].
        plan: (P, 3) planned next foot (surface frame) and push-off per unit mass.
        armed: (P,) 1 once the biped has planned its next step this stance.
        t_hs: (P,) time of each biped's last heel strike.
        extra_work: (P, 2) positive / negative work per unit mass by heel-strike projection
            impulses on legs that were not stepping.
        body: (P, k) internal state of a MuJoCo body model beyond its centre of mass (e.g. the
            trunk's orientation and angular velocity, ``BodyRuntime.internal_names``), or None:
            the body model builds its own (the analytic engine has none).
    """

    t: float
    y: np.ndarray
    foot: np.ndarray
    plan: np.ndarray
    armed: np.ndarray
    t_hs: np.ndarray
    extra_work: np.ndarray = field(default=None)
    body: np.ndarray | None = None

    def __post_init__(self):
        if self.extra_work is None:
            self.extra_work = np.zeros((self.foot.shape[0], 2))

    def copy(self) -> CrowdState:
        """A deep copy."""
        return CrowdState(self.t, self.y.copy(), self.foot.copy(), self.plan.copy(),
                          self.armed.copy(), self.t_hs.copy(), self.extra_work.copy(),
                          None if self.body is None else self.body.copy())


# --------------------------------------------------------------------------- recording
class Recorder:
    """Preallocated sample arrays and the footstep log of one run."""

    def __init__(self, scenario: Scenario, p: int, t_start: float = 0.0):
        dt = scenario.run.sample_interval
        n_samples = int(math.floor((scenario.run.duration - t_start) / dt + 1e-9)) + 1
        n = 2 + NB * p + surfaces.get(scenario.surface.kind).extra_states(scenario)
        self.sample_dt = dt
        self.t = np.zeros(n_samples)
        self.y = np.zeros((n_samples, n))
        self.foot = np.zeros((n_samples, p, 2))
        self.plan = np.zeros((n_samples, p, 2))
        self.armed = np.zeros((n_samples, p), dtype=np.int64)
        f_max = scenario.biped.step_frequency + 6.0 * scenario.crowd.frequency_sd
        self.steps = np.zeros((int(p * (scenario.run.duration * f_max * 1.5 + 8)), NFOOT))
        self.ctr = np.zeros(NCTR, dtype=np.int64)
        self.joint_pos = self.joint_vel = self.joint_force = self.joint_names = None

    def add_joints(self, p: int, names: tuple[tuple[str, ...], tuple[str, ...]]) -> None:
        """Keep a body model's joint states too: (samples, P, Q) positions, (samples, P, V)
        rates and actuator forces, columns ``names`` (:class:`mjbridge.result.Result`'s
        ``joint_*``)."""
        n = self.t.shape[0]
        self.joint_names = names
        self.joint_pos = np.zeros((n, p, len(names[0])))
        self.joint_vel = np.zeros((n, p, len(names[1])))
        self.joint_force = np.zeros((n, p, len(names[1])))

    _SAMPLED = ("t", "y", "foot", "plan", "armed")
    JOINT_ARRAYS = ("joint_pos", "joint_vel", "joint_force")

    def checkpoint(self) -> dict[str, np.ndarray]:
        """What is recorded so far, as a checkpoint's ``rec_*`` arrays."""
        k, n = int(self.ctr[CT_SAMPLE]), int(self.ctr[CT_STEPS])
        out = {f"rec_{a}": getattr(self, a)[:k] for a in self._SAMPLED}
        if self.joint_pos is not None:
            for a in self.JOINT_ARRAYS:
                out[f"rec_{a}"] = getattr(self, a)[:k]
        out["rec_steps"] = self.steps[:n]
        out["rec_ctr"] = self.ctr
        return out

    def restore(self, loaded) -> None:
        """Put :meth:`checkpoint`'s arrays back, each checked against this recorder's."""
        ctr = loaded.array("rec_ctr", self.ctr.shape, self.ctr.dtype)
        k, n = int(ctr[CT_SAMPLE]), int(ctr[CT_STEPS])
        if not (0 <= k <= self.t.shape[0] and 0 <= n):
            raise MjbridgeError(f"{loaded.path}: damaged checkpoint (counters {k}, {n})")
        names = self._SAMPLED + (() if self.joint_pos is None else self.JOINT_ARRAYS)
        for a in names:
            cur = getattr(self, a)
            cur[:k] = loaded.array(f"rec_{a}", (k, *cur.shape[1:]), cur.dtype)
        while self.steps.shape[0] < n:
            self.grow_steps()
        self.steps[:n] = loaded.array("rec_steps", (n, NFOOT))
        self.ctr[:] = ctr

    @classmethod
    def minimal(cls, p: int, steps: int = 64) -> Recorder:
        """A recorder that keeps one sample and a short footstep log (for Poincare maps)."""
        rec = cls.__new__(cls)
        n = 2 + NB * p
        rec.sample_dt = 1e300
        rec.t = np.zeros(1)
        rec.y = np.zeros((1, n))
        rec.foot = np.zeros((1, p, 2))
        rec.plan = np.zeros((1, p, 2))
        rec.armed = np.zeros((1, p), dtype=np.int64)
        rec.steps = np.zeros((steps, NFOOT))
        rec.ctr = np.zeros(NCTR, dtype=np.int64)
        rec.ctr[CT_SAMPLE] = 1
        rec.joint_pos = rec.joint_vel = rec.joint_force = rec.joint_names = None
        return rec

    def grow_steps(self) -> None:
        """Double the footstep log (when a run takes more steps than foreseen)."""
        self.steps = np.concatenate([self.steps, np.zeros_like(self.steps)])


def fall_from(rec: Recorder) -> Fall:
    """The fall recorded in ``rec``'s counters (by the analytic engine's compiled core)."""
    return Fall(int(rec.ctr[CT_FALL_BIPED]), float(rec.fall_time),
                FALL_REASONS[int(rec.ctr[CT_FALL_REASON])])


def build_result(scenario: Scenario, model: CrowdModel, state: CrowdState, rec: Recorder,
                 falls: list[Fall], engine: str, wall: float, stats: dict) -> Result:
    """Assemble a :class:`Result` from the recorder (samples up to the end of the run)."""
    k = int(rec.ctr[CT_SAMPLE])
    # The last sample sits exactly on the end time of an uninterrupted run.
    if k < rec.t.shape[0] and not falls and k * rec.sample_dt <= state.t + 1e-9:
        rec.t[k] = k * rec.sample_dt
        rec.y[k] = state.y
        rec.foot[k] = state.foot
        rec.plan[k] = state.plan[:, :2]
        rec.armed[k] = state.armed
        k += 1
    p = model.groups
    y = rec.y[:k]
    surface = surfaces.of(model.surf)
    modes = surface.modes(y, model.surf, p)
    deck = (y[:, 0], y[:, 1]) if modes is None else surface.reference_deck(modes, model.surf)
    return Result(
        scenario=scenario,
        engine=engine,
        t=rec.t[:k].copy(),
        bridge_x=deck[0].copy(),
        bridge_v=deck[1].copy(),
        body=y[:, 2:2 + NB * p].reshape(k, p, NB).copy(),
        foot=rec.foot[:k].copy(),
        next_foot=rec.plan[:k].copy(),
        planned=rec.armed[:k].astype(bool),
        footsteps=rec.steps[: int(rec.ctr[CT_STEPS])].copy(),
        step_frequencies=model.step_frequencies,
        step_lengths=model.step_lengths,
        masses=model.mass.copy(),
        line_x=model.line_x.copy(),
        extra_leg_work=state.extra_work.copy(),
        falls=falls,
        end_time=float(state.t),
        final_state=state.y.copy(),
        wall_seconds=wall,
        stats=stats,
        modes=modes,
        joint_pos=None if rec.joint_pos is None else rec.joint_pos[:k].copy(),
        joint_vel=None if rec.joint_vel is None else rec.joint_vel[:k].copy(),
        joint_force=None if rec.joint_force is None else rec.joint_force[:k].copy(),
        joint_names=rec.joint_names,
    )


# --------------------------------------------------------------------------- engine interface
class EngineRun(ABC):
    """One engine's run of one crowd from one state: advance it, read its state, make its result.

    Attributes:
        scenario, model: what runs (the crowd's constant arrays).
        fall: the fall that ended the last :meth:`advance` (``ST_FELL``), else None.
    """

    scenario: Scenario
    model: CrowdModel
    fall: Fall | None = None
    pauses = False  # advance(t_stop, pause=True) returns ST_PAUSED at pause points

    @property
    @abstractmethod
    def t(self) -> float:
        """Simulated time now [sqrt(l0/g)]."""

    @abstractmethod
    def advance(self, t_stop: float, sections: int = 0) -> int:
        """Run to ``t_stop``, a fall, or (``sections`` > 0) that many crossings of biped 0's
        mid-stance section (its body passing over its stance foot).

        Returns:
            ``ST_DONE``, ``ST_FELL`` (then :attr:`fall`) or ``ST_SECTION``; the run goes on from
            where it stopped at the next call.
        """

    @abstractmethod
    def state(self) -> CrowdState:
        """The crowd's state now, in the layout of :class:`CrowdState`."""

    def plan_first(self) -> None:
        """Biped 0, exactly at mid-stance and not armed, plans its step now through the engine's
        own controller (a MuJoCo body model with a swaying gait starts its section map so)."""
        raise MjbridgeError(f"the {self.scenario.run.engine} engine plans steps only at its own "
                            "mid-stance events")

    @abstractmethod
    def result(self, falls: list[Fall], wall: float) -> Result:
        """The :class:`~mjbridge.result.Result` of the run so far (needs ``record=True``)."""


class StateRun(EngineRun):
    """A run whose crowd state is a :class:`CrowdState` held here (the analytic engine's paths),
    recorded into a :class:`Recorder` (a minimal one when ``record`` is false)."""

    def __init__(self, scenario: Scenario, model: CrowdModel, state: CrowdState, record: bool):
        self.scenario = scenario
        self.model = model
        self._state = state.copy()
        self.rec = Recorder(scenario, model.groups) if record else Recorder.minimal(model.groups)
        self.fall = None
        self.grid = np.full(1, math.nan)  # a paused run's grid step end (NaN: not paused)

    @property
    def t(self) -> float:
        return self._state.t

    def state(self) -> CrowdState:
        return self._state

    _STATE = ("y", "foot", "plan", "armed", "t_hs", "extra_work")

    def checkpoint(self) -> dict[str, np.ndarray]:
        """The run's arrays at a pause point: the state and what is recorded so far."""
        st = self._state
        out = {f"state_{a}": getattr(st, a) for a in self._STATE}
        out.update(self.rec.checkpoint())
        out["state_t"] = np.array(st.t)
        out["grid"] = self.grid
        return out

    def restore(self, loaded) -> None:
        """Continue from a checkpoint (:meth:`checkpoint`, read by
        :func:`mjbridge.checkpoint.load`), every array checked against this run's."""
        st = self._state
        for a in self._STATE:
            cur = getattr(st, a)
            cur[...] = loaded.array(f"state_{a}", cur.shape, cur.dtype)
        self.rec.restore(loaded)
        st.t = float(loaded.array("state_t", ()))
        self.grid[:] = loaded.array("grid", (1,))
        if abs(st.t - loaded.t) > 0.0:
            raise MjbridgeError(f"{loaded.path}: damaged checkpoint (times disagree)")


@dataclass(frozen=True)
class SectionBody:
    """A body model's part of a section map (:meth:`Engine.section_body`).

    Attributes:
        sways: the body sways (its map mirrors to a right-hip stance each step).
        internal: names of its internal coordinates, after the point mass's.
        mirror: (len(internal),) signs that mirror them to the other stance.
        gait: its own nominal gait (the shooting's :class:`~mjbridge.mujoco.shooting.BodyGait`)
            where it sways, else None.
    """

    sways: bool
    internal: tuple[str, ...]
    mirror: np.ndarray
    gait: Any = None


class Engine(ABC):
    """An engine: runs a crowd of bipeds (:class:`EngineRun`), whole or piece by piece.

    Registered by name in :data:`mjbridge.engines.ENGINES`.

    Attributes:
        name: the engine's name (``run.engine``).
        chunked: a run may be cut into chunks of time for a progress bar (on the fast path the
            chunks change only the rounding, 2e-17 l0 in tests/test_engine_interface.py; on the
            MuJoCo engine about 3e-12 l0 over 6 time units); False where every stop restarts
            the integrator's step sequence (solve_ivp).
    """

    name: str
    chunked: bool = True

    def section_body(self, scenario: Scenario, model: CrowdModel) -> SectionBody | None:
        """What a body with internal coordinates adds to a Poincare section map of its one
        biped (``model``, whose nominal gait it may set), or None (the point mass)."""
        return None

    # The point-mass biped's compiled laws evaluated outside a run: a Poincare section's
    # coordinates (mjbridge.analysis.floquet) and the leg forces at saved samples
    # (mjbridge.analysis.forces). The analytic engine, which compiles them into its flow,
    # evaluates them; the others refuse.
    def section_deck(self, t: float, y: np.ndarray, surf: np.ndarray,
                     foot_y: float) -> tuple[float, float]:
        """The deck's lateral displacement and velocity under the stance foot (at forward
        position ``foot_y``) of the one biped of the hybrid state ``y`` at time ``t``."""
        raise MjbridgeError(f"the {self.name} engine does not evaluate the biped's laws outside "
                            "a run (the analytic engine does)")

    def section_plan(self, model: CrowdModel, y: np.ndarray, xs: float, xsd: float,
                     foot: np.ndarray, plan: np.ndarray) -> None:
        """The controller's mid-stance measurement and plan of the next step (into ``plan``)
        for the one biped of ``model`` in the hybrid state ``y`` (deck under its foot ``xs``,
        ``xsd``; its stance foot ``foot``)."""
        raise MjbridgeError(f"the {self.name} engine does not evaluate the biped's laws outside "
                            "a run (the analytic engine does)")

    def leg_force_rates(self, result: Result) -> np.ndarray:
        """(S, P) leg force per unit mass per unit leg length, lambda [g / l0], at each saved
        sample of ``result`` (the force law at the saved states; nothing is integrated)."""
        raise MjbridgeError(f"the {self.name} engine does not evaluate the biped's laws outside "
                            "a run (the analytic engine does)")

    def checkpoint_refusal(self, scenario: Scenario) -> str | None:
        """Why this engine's run of ``scenario``'s crowd cannot checkpoint (words for
        :func:`mjbridge.checkpoint.unsupported`), or None where it can."""
        return None

    @abstractmethod
    def start(self, scenario: Scenario, model: CrowdModel | None = None,
              state: CrowdState | None = None, *, record: bool = True) -> EngineRun:
        """A run of ``scenario`` from ``state`` (default: the scenario's own initial state).

        Args:
            scenario: what to run.
            model, state: the crowd's constant arrays and start (default: the scenario's,
                :func:`mjbridge.crowd.setup`); ``state`` is not modified.
            record: keep samples and the footstep log for :meth:`EngineRun.result` (False: a
                Poincare map's evaluations, which read only the state).
        """

    def simulate(self, scenario: Scenario, *, progress: bool = False) -> Result:
        """Run ``scenario``: its crowd (:meth:`simulate_crowd`), or its individual walkers
        (:meth:`simulate_individual`) if it has them."""
        if scenario.walkers.enabled:
            return self.simulate_individual(scenario, progress=progress)
        return self.simulate_crowd(scenario, progress=progress)

    def simulate_crowd(self, scenario: Scenario, *, progress: bool = False,
                       model: CrowdModel | None = None,
                       state: CrowdState | None = None) -> Result:
        """Run the crowd of ``scenario`` to its duration or a fall; ``model``, ``state`` as in
        :meth:`start`.

        A run that pauses (:attr:`EngineRun.pauses`) returns here after every work budget
        (:mod:`mjbridge.runcontrol`): the progress bar moves and checkpoints are saved there
        (:mod:`mjbridge.checkpoint`), and the result is the same with or without either. Other
        runs advance in chunks of simulated time for the progress bar.
        """
        run = self.start(scenario, model, state)
        duration = scenario.run.duration
        session = checkpoint.session_for(scenario) if model is None and state is None else None
        bar = None
        if progress and (self.chunked or run.pauses):
            bar = tqdm(total=round(duration), unit="t", desc=f"simulate ({self.name})",
                       leave=False, disable=None)
        falls: list[Fall] = []
        start = time.perf_counter()
        try:
            if run.pauses:
                wall0 = self._paused_loop(run, duration, bar, falls, session, start)
            elif session is not None:
                raise checkpoint.unsupported(f"the {self.name} engine's crowd")
            else:
                wall0 = 0.0
                chunk = max(duration / 50.0, 20.0) if bar is not None else duration
                while run.t < duration - 1e-12:
                    status = run.advance(min(duration, run.t + chunk))
                    if bar is not None:
                        bar.n = round(run.t)
                        bar.refresh()
                    if status == ST_FELL:
                        falls.append(run.fall)
                        break
        finally:
            if bar is not None:
                bar.close()
        wall = wall0 + time.perf_counter() - start
        return run.result(falls, wall)

    def _paused_loop(self, run: EngineRun, duration: float, bar, falls: list[Fall], session,
                     start: float) -> float:
        """:meth:`simulate_crowd`'s loop over pause points; returns the wall time of earlier
        sessions of a resumed run."""
        kind = f"{self.name}-crowd"
        wall0 = 0.0
        if session is not None and session.resume is not None:
            loaded = session.loaded(kind)
            run.restore(loaded)
            wall0 = loaded.wall_seconds

        with (runcontrol.deferred() if session is not None and session.path is not None
              else contextlib.nullcontext()) as held:
            while run.t < duration - 1e-12:
                status = run.advance(duration, pause=True)
                if bar is not None and round(run.t) != bar.n:
                    bar.n = round(run.t)
                    bar.refresh()
                if status == ST_FELL:
                    falls.append(run.fall)
                    break
                if held is not None:
                    session.pause_point(held, kind, run.t, wall0 + time.perf_counter() - start,
                                        run.checkpoint)
        return wall0

    def simulate_individual(self, scenario: Scenario, *, progress: bool = False) -> Result:
        """Run a crowd of individual walkers (``scenario.walkers``)."""
        raise ScenarioError(f"individual walkers run on the analytic engine's fast path or on "
                            f"the mujoco engine, not on {self.name!r}")

    def to_section(self, scenario: Scenario, model: CrowdModel, state: CrowdState,
                   sections: int, *, plan_first: bool = False) -> CrowdState:
        """The state at biped 0's ``sections``-th mid-stance section crossing from ``state``
        (a Poincare map's evaluation; ``plan_first``: :meth:`EngineRun.plan_first` at the start).

        Raises:
            MjbridgeError: if a biped falls, or the section is not reached within the stall
                limit (:func:`section_time_limit`).
        """
        if sections < 1:
            raise MjbridgeError(f"section crossings must be at least 1, got {sections}")
        run = self.start(scenario, model, state, record=False)
        if plan_first:
            run.plan_first()
        status = run.advance(section_time_limit(model, state, sections), sections=sections)
        if status == ST_FELL:
            why = f" ({run.fall.reason})" if run.fall else ""
            raise MjbridgeError(f"the biped fell{why} before reaching its mid-stance section: "
                                "the orbit is far from stable here")
        if status != ST_SECTION:
            raise MjbridgeError("the biped did not return to mid-stance within the time limit")
        return run.state()


def section_time_limit(model: CrowdModel, state: CrowdState, sections: int) -> float:
    """Latest time by which biped 0 must have crossed its section ``sections`` times (else it
    has stalled): one stall limit (``STALL_STEPS`` step times) per crossing, plus one."""
    return state.t + (sections + 1) * STALL_STEPS * float(model.gait[0, G_TIME])

"""From a :class:`~mjbridge.params.Scenario` to a crowd: its constant arrays and initial state.

Shared by every engine (the analytic engine's fast and accurate paths, the MuJoCo engine), so each
starts a scenario from the same bipeds, step frequencies and phases (layouts: :mod:`mjbridge.core`).
"""

from __future__ import annotations

import math

import numpy as np

from mjbridge import core, surfaces
from mjbridge.controller import option_codes
from mjbridge.core import CrowdModel, CrowdState
from mjbridge.errors import GaitError, ScenarioError
from mjbridge.gait import NominalGait, nominal_gait
from mjbridge.limits import check_run
from mjbridge.onset import OnsetWatch, bridge_omega
from mjbridge.params import Scenario
from mjbridge.surfaces import span as _span

_STEP_END_CODES = {"leg_length": core.END_LEG_LENGTH, "duration": core.END_DURATION,
                   "forward_position": core.END_FORWARD}


def surface_vector(scenario: Scenario) -> np.ndarray:
    """(NSURF,) surface parameters of ``scenario`` (:func:`mjbridge.surfaces.vector`)."""
    return surfaces.vector(scenario.surface)


def controller_vector(scenario: Scenario) -> np.ndarray:
    """(NCTRL,) gains and option codes of ``scenario``."""
    opts = scenario.controller
    x_ref, foot_ref = option_codes(opts)
    ctrl = np.zeros(core.NCTRL)
    ctrl[[core.C_K1, core.C_K2, core.C_K3, core.C_K4]] = scenario.gains.as_tuple()
    ctrl[core.C_W] = opts.velocity_weight
    ctrl[core.C_XREF] = x_ref
    ctrl[core.C_FOOTREF] = foot_ref
    midstance = opts.measure_at == "midstance"
    ctrl[core.C_MEASURE] = core.MEASURE_MIDSTANCE if midstance else core.MEASURE_STEP_END
    ctrl[core.C_STEPEND] = _STEP_END_CODES[opts.step_end]
    return ctrl


def gait_row(g: NominalGait, measure_at: str) -> np.ndarray:
    """(NGAIT,) row of the nominal-gait table for gait ``g``."""
    row = np.zeros(core.NGAIT)
    row[core.G_STEP] = g.step_length
    row[core.G_VMID] = g.midstance_speed
    row[core.G_PUSH] = g.push_off
    row[core.G_TIME] = g.step_time
    if measure_at == "midstance":
        row[core.G_YD_MEAS] = g.midstance_speed
        row[core.G_YREL_MEAS] = 0.0
    else:  # just before the step ends: on the arc at theta0, moving at V perpendicular to the leg
        row[core.G_YD_MEAS] = g.end_speed * np.cos(g.half_angle)
        row[core.G_YREL_MEAS] = 0.5 * g.step_length
    row[core.G_END_TARGET] = 0.5 * g.step_length
    return row


def draw_step_frequencies(scenario: Scenario, rng: np.random.Generator) -> np.ndarray:
    """(P,) nominal step frequencies: the scenario's, or normal draws of s.d. frequency_sd."""
    p = scenario.crowd.groups
    f = scenario.biped.step_frequency
    sd = scenario.crowd.frequency_sd
    if sd == 0.0:
        return np.full(p, f)
    return f + sd * rng.standard_normal(p)


def build_model(scenario: Scenario, rng: np.random.Generator | None = None) -> CrowdModel:
    """Constant arrays of ``scenario``; draws the step frequencies (first use of ``rng``).

    Raises:
        GaitError: if some biped's (drawn) step frequency admits no gait.
    """
    rng = scenario.rng() if rng is None else rng
    p = scenario.crowd.groups
    freqs = draw_step_frequencies(scenario, rng)
    gaits = []
    for j, f in enumerate(freqs):
        if f <= 0.0:
            raise GaitError(f"biped {j} drew a non-positive step frequency {f:.4g}; lower "
                            "crowd.frequency_sd")
        try:
            gaits.append(nominal_gait(scenario.biped.speed, float(f)))
        except GaitError as exc:
            if scenario.crowd.frequency_sd == 0.0:
                raise
            raise GaitError(f"biped {j} (drawn step frequency {f:.4g}): {exc}") from None
    gait = np.stack([gait_row(g, scenario.controller.measure_at) for g in gaits])
    lanes = (np.arange(p) - 0.5 * (p - 1)) * scenario.crowd.lane_spacing
    return CrowdModel(
        mass=np.full(p, scenario.biped_mass),
        line_x=lanes.astype(float),
        gait=gait,
        surf=surface_vector(scenario),
        ctrl=controller_vector(scenario),
        gaits=gaits,
    )


def state_from_phases(scenario: Scenario, model: CrowdModel, phases: np.ndarray) -> CrowdState:
    """Each biped on its nominal arc at ``phases`` (fractions of a step in [0, 1)).

    Phase 0 is the start of the step (heel strike), 1/2 mid-stance; the body's forward position
    is ``y_rel = d (phase - 1/2)``, matching the order parameter's phase 2 pi y_rel / d.
    Feet are on the walking lines; bipeds past mid-stance already hold their nominal plan.
    """
    phases = np.asarray(phases, dtype=float)
    p = model.groups
    if phases.shape != (p,):
        raise ScenarioError(f"need {p} phases, got shape {phases.shape}")
    kind = surfaces.get(scenario.surface.kind)
    y = np.zeros(2 + core.NB * p + kind.extra_states(scenario))
    foot = np.zeros((p, 2))
    plan = np.zeros((p, 3))
    armed = np.zeros(p, dtype=np.int64)
    t_hs = np.zeros(p)
    y[0], y[1] = kind.initial(scenario, model.surf)
    y[2 + core.NB * p:] = kind.initial_extra(scenario)
    measure_mid = scenario.controller.measure_at == "midstance"
    for j, g in enumerate(model.gaits):
        y_rel = g.step_length * (phases[j] - 0.5)
        _, z, yd, zd = g.arc_state(y_rel)
        foot[j] = (model.line_x[j], 0.0)
        xs = kind.under_foot(y, model.surf, j, p, 0.0)
        b = 2 + core.NB * j
        y[b:b + 6] = (model.line_x[j] + xs, y_rel, z, 0.0, yd, zd)
        t_hs[j] = -(0.5 * g.step_time + g.time_from_midstance(y_rel))
        if measure_mid and y_rel > 0.0:
            plan[j] = (model.line_x[j], g.step_length, g.push_off)
            armed[j] = 1
    return CrowdState(0.0, y, foot, plan, armed, t_hs)


def initial_state(scenario: Scenario, model: CrowdModel,
                  rng: np.random.Generator | None = None) -> CrowdState:
    """Uniformly random phases (drawn from ``rng`` after the step frequencies)."""
    rng = scenario.rng() if rng is None else rng
    return state_from_phases(scenario, model, rng.random(model.groups))


def setup(scenario: Scenario) -> tuple[CrowdModel, CrowdState]:
    """Model and initial state of ``scenario``, both from its one seeded generator."""
    rng = scenario.rng()
    model = build_model(scenario, rng)
    return model, initial_state(scenario, model, rng)


# --------------------------------------------------------------------------- individual walkers
# Walking lines of individual walkers wrap over this many lanes (a lateral offset does not change
# the dynamics; it only spreads the crowd for viewing).
LANES = 16


def lane_lines(count: int, spacing: float) -> np.ndarray:
    """(count,) walking lines of ``count`` walkers in turn across ``LANES`` lanes, centred [l0]."""
    return ((np.arange(count) % LANES - 0.5 * (min(count, LANES) - 1)) * spacing).astype(float)


def draw_walkers(scenario: Scenario, rng: np.random.Generator) -> tuple[CrowdModel, np.ndarray]:
    """The individual walkers of ``scenario``: their model arrays and arrival times.

    Draws, in this order from ``rng``: step frequencies, masses, speeds (normal, the spreads of
    :class:`~mjbridge.params.WalkerParams`), then (in :func:`simulate_individual`) the phases.

    Raises:
        GaitError: if a walker's drawn frequency and speed admit no gait.
        ScenarioError: if a drawn mass is not positive.
    """
    wp = scenario.walkers
    arrivals = wp.arrival_times(scenario.run.duration, scenario.crowd.pedestrians)
    n = arrivals.size
    if n == 0:
        raise ScenarioError("the walker schedule brings nobody onto the deck")
    freqs = scenario.biped.step_frequency + wp.frequency_sd * rng.standard_normal(n)
    masses = scenario.biped.pedestrian_mass + wp.mass_sd * rng.standard_normal(n)
    speeds = scenario.biped.speed + wp.speed_sd * rng.standard_normal(n)
    if np.any(masses <= 0.0):
        raise ScenarioError("a walker drew a non-positive mass; lower walkers.mass_sd")
    gaits = []
    for k in range(n):
        try:
            gaits.append(nominal_gait(float(speeds[k]), float(freqs[k])))
        except GaitError as exc:
            raise GaitError(f"walker {k} (step frequency {freqs[k]:.4g}, speed "
                            f"{speeds[k]:.4g}: biped.step_frequency and biped.speed drawn "
                            f"with walkers.frequency_sd and walkers.speed_sd): {exc}") from None
    gait = np.stack([gait_row(g, scenario.controller.measure_at) for g in gaits])
    lanes = lane_lines(n, scenario.crowd.lane_spacing)
    model = CrowdModel(mass=masses, line_x=lanes, gait=gait,
                       surf=surface_vector(scenario), ctrl=controller_vector(scenario),
                       gaits=gaits)
    return model, arrivals


def onset_watch(scenario: Scenario) -> OnsetWatch | None:
    """The stop at the onset of a run of ``scenario`` (``walkers.stop_at_onset``: an
    :class:`~mjbridge.onset.OnsetWatch` of its point-mass deck), or None."""
    if not scenario.walkers.stop_at_onset:
        return None
    b = scenario.surface.bridge
    return OnsetWatch(scenario.run.sample_interval, bridge_omega(b.stiffness, b.mass))


def onset_stop_time(watch: OnsetWatch, dt: float, h: float) -> float:
    """The grid time a run may advance to before it feeds ``watch`` again: one grid step past
    the first sample that could confirm the onset (so that sample is recorded, and no later
    one)."""
    return grid_time(watch.next_stop() * dt + h, h)


def grid_time(t: float, h: float) -> float:
    """The first grid time at or after ``t``."""
    return math.ceil(t / h - 1e-9) * h


def arrival_state(model: CrowdModel, template: CrowdState, k: int, t: float,
                  bridge_x: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, float]:
    """Walker ``k``'s state as it steps onto the deck at ``t``, the deck displaced by ``bridge_x``.

    It arrives at its drawn phase (``template``, times from its arrival) on its walking line,
    from solid ground: at rest laterally in the earth frame, above its foot (its leg vertical in
    the lateral plane, so its arrival adds neither lateral force nor inertia to the deck then).

    Returns:
        ``(body, foot, plan, armed, t_hs)``: (6,) position and velocity, (2,) stance foot
        (surface frame), (3,) plan, armed flag and last heel-strike time.
    """
    bk = 2 + core.NB * k
    body = template.y[bk:bk + core.NB].copy()
    body[0] = model.line_x[k] + bridge_x  # above its foot, wherever the deck is
    body[3] = 0.0
    return (body, template.foot[k].copy(), template.plan[k].copy(), int(template.armed[k]),
            float(template.t_hs[k]) + t)


def check_individual(scenario: Scenario) -> None:
    """Refuse a scenario that individual walkers cannot run (any engine).

    Raises:
        ScenarioError: samples off the time grid, or the treadmill.
        LimitError: the run would not fit in memory (:func:`mjbridge.limits.check_run`).
    """
    check_run(scenario)
    h = scenario.run.timestep
    dt = scenario.run.sample_interval
    if abs(dt / h - round(dt / h)) > 1e-6:
        raise ScenarioError(f"individual walkers are sampled on the time grid: run.sample_interval "
                            f"({dt:g}) must be a whole multiple of run.timestep ({h:g})")
    if surfaces.get(scenario.surface.kind).prescribed:  # the compiled core: bridge or ground
        raise ScenarioError("individual walkers run on the bridge or on rigid ground, not on "
                            f"the {scenario.surface.kind}")


class Schedule:
    """Who comes onto the deck and who leaves it, when (one rule for every engine).

    Arrivals and departures happen at the first grid time at or after theirs
    (:func:`grid_time`); walkers arrive in the order of their times (ties by number) and the
    k-th departure takes off the walker on the deck longest (first in, first out), after the
    same instant's arrivals.
    """

    def __init__(self, arrivals: np.ndarray, departures, h: float):
        self.h = h
        self.arrive_at = np.array([grid_time(a, h) for a in arrivals], dtype=float)
        self.order = np.argsort(self.arrive_at, kind="stable")
        self.departures = [grid_time(d, h) for d in departures]
        self.next_arrival = 0
        self.next_departure = 0
        self.queue: list[int] = []  # walkers on the deck, in the order they came
        self.departed: list[list[float]] = []  # [walker, time] by the departure schedule

    def due(self, t: float) -> tuple[list[int], list[int]]:
        """The walkers arriving at ``t`` and those leaving then (in that order)."""
        eps = 1e-9 * self.h
        came: list[int] = []
        while (self.next_arrival < self.arrive_at.size
               and self.arrive_at[self.order[self.next_arrival]] <= t + eps):
            k = int(self.order[self.next_arrival])
            came.append(k)
            self.queue.append(k)
            self.next_arrival += 1
        gone: list[int] = []
        while (self.next_departure < len(self.departures)
               and self.departures[self.next_departure] <= t + eps):
            self.next_departure += 1
            if self.queue:
                k = self.queue.pop(0)
                self.departed.append([k, t])
                gone.append(k)
        return came, gone

    def fell(self, k: int) -> None:
        """Walker ``k`` fell and left the deck."""
        self.queue.remove(k)

    def next_stop(self, t_end: float) -> float:
        """The next arrival or departure time, or ``t_end`` if none comes before."""
        t = t_end
        if self.next_arrival < self.arrive_at.size:
            t = min(t, self.arrive_at[self.order[self.next_arrival]])
        if self.next_departure < len(self.departures):
            t = min(t, self.departures[self.next_departure])
        return t


# Individual walkers crossing a span (both engines: mjbridge.analytic.crossing and
# mjbridge.mujoco.individual).
CHECK = 2.0  # time units between checks for walkers past the span's far end (about a step)


def crossing_surface(surf: np.ndarray) -> np.ndarray:
    """The span's surface vector with every walker's foot at u = its forward position."""
    out = surf.copy()
    out[_span.S_PLACE] = _span.PLACE_FIXED
    out[_span.S_BASE] = 0.0
    out[_span.S_ADVANCE] = 1.0
    return out

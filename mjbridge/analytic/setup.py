"""From a :class:`~mjbridge.params.Scenario` to the arrays the analytic engine integrates.

Shared by the fast and the accurate path (and by the MuJoCo engine for its initial conditions),
so every engine starts a scenario from the same bipeds, step frequencies and phases.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mjbridge.analytic import hybrid as hy
from mjbridge.controller import option_codes
from mjbridge.errors import GaitError, ScenarioError
from mjbridge.gait import NominalGait, nominal_gait
from mjbridge.params import Scenario

_STEP_END_CODES = {"leg_length": hy.END_LEG_LENGTH, "duration": hy.END_DURATION,
                   "forward_position": hy.END_FORWARD}
_SURFACE_CODES = {"ground": hy.GROUND, "bridge": hy.BRIDGE, "treadmill": hy.TREADMILL}


@dataclass
class CrowdModel:
    """Constant arrays of one run.

    Attributes:
        mass: (P,) biped masses [m_h].
        line_x: (P,) lateral position of each walking line, surface frame [l0].
        gait: (P, NGAIT) per-biped nominal-gait table (columns ``hybrid.G_*``).
        surf: (NSURF,) surface parameters (``hybrid.S_*``).
        ctrl: (NCTRL,) gains and option codes (``hybrid.C_*``).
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


def surface_vector(scenario: Scenario) -> np.ndarray:
    """(NSURF,) surface parameters of ``scenario``."""
    s = scenario.surface
    surf = np.zeros(hy.NSURF)
    surf[hy.SURF_KIND] = _SURFACE_CODES[s.kind]
    surf[hy.S_MASS] = s.bridge.mass
    surf[hy.S_DAMP] = s.bridge.damping
    surf[hy.S_STIFF] = s.bridge.stiffness
    surf[hy.S_AMP] = s.treadmill.amplitude
    surf[hy.S_OMEGA] = s.treadmill.angular_frequency
    surf[hy.S_PHASE] = s.treadmill.phase
    return surf


def controller_vector(scenario: Scenario) -> np.ndarray:
    """(NCTRL,) gains and option codes of ``scenario``."""
    opts = scenario.controller
    x_ref, foot_ref = option_codes(opts)
    ctrl = np.zeros(hy.NCTRL)
    ctrl[[hy.C_K1, hy.C_K2, hy.C_K3, hy.C_K4]] = scenario.gains.as_tuple()
    ctrl[hy.C_W] = opts.velocity_weight
    ctrl[hy.C_XREF] = x_ref
    ctrl[hy.C_FOOTREF] = foot_ref
    midstance = opts.measure_at == "midstance"
    ctrl[hy.C_MEASURE] = hy.MEASURE_MIDSTANCE if midstance else hy.MEASURE_STEP_END
    ctrl[hy.C_STEPEND] = _STEP_END_CODES[opts.step_end]
    return ctrl


def gait_row(g: NominalGait, measure_at: str) -> np.ndarray:
    """(NGAIT,) row of the nominal-gait table for gait ``g``."""
    row = np.zeros(hy.NGAIT)
    row[hy.G_STEP] = g.step_length
    row[hy.G_VMID] = g.midstance_speed
    row[hy.G_PUSH] = g.push_off
    row[hy.G_TIME] = g.step_time
    if measure_at == "midstance":
        row[hy.G_YD_MEAS] = g.midstance_speed
        row[hy.G_YREL_MEAS] = 0.0
    else:  # just before the step ends: on the arc at theta0, moving at V perpendicular to the leg
        row[hy.G_YD_MEAS] = g.end_speed * np.cos(g.half_angle)
        row[hy.G_YREL_MEAS] = 0.5 * g.step_length
    row[hy.G_END_TARGET] = 0.5 * g.step_length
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
    y = np.zeros(2 + hy.NB * p)
    foot = np.zeros((p, 2))
    plan = np.zeros((p, 3))
    armed = np.zeros(p, dtype=np.int64)
    t_hs = np.zeros(p)
    kind = scenario.surface.kind
    if kind == "bridge":
        y[0] = scenario.surface.bridge.initial_displacement
        y[1] = scenario.surface.bridge.initial_velocity
    elif kind == "treadmill":
        y[0], y[1] = hy.surface_state(0.0, y, model.surf)
    xs = y[0]
    measure_mid = scenario.controller.measure_at == "midstance"
    for j, g in enumerate(model.gaits):
        y_rel = g.step_length * (phases[j] - 0.5)
        _, z, yd, zd = g.arc_state(y_rel)
        foot[j] = (model.line_x[j], 0.0)
        b = 2 + hy.NB * j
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

"""Floquet multipliers of the step-to-step (or stride-to-stride) Poincare map.

The section is mid-stance of biped 0 (its body passes over its stance foot, y = yf). One biped
(P = 1) is analysed; on the bridge it carries N pedestrians walking in synchrony. Coordinates
on the section, relative to the stance foot (the absolute foot position is a symmetry):

* ``x_rel``: lateral body position relative to the stance foot's earth position [l0];
* ``xdot``, ``ydot``: body velocity, earth frame [sqrt(g l0)];
* bridge: ``X``, ``Xdot`` [l0, sqrt(g l0)];
* span: every mode's ``q1``, ``qdot1``, ``q2``, ... [l0, sqrt(g l0)], the biped walking in place
  at its span position (``placement`` midspan or start; not ``advance``, whose walkers walk off
  the span, nor walkers crossing it: neither is periodic), where the deck under its foot is
  sum_k phi_k q_k;
* treadmill: its phase ``psi = (omega t + phase) mod 2 pi`` at the crossing [rad];
* step ends other than the geometric one: the stance leg length [l0]; ``duration`` also the
  time since heel strike [time units].

``z`` and ``zdot`` follow from the leg length and zero leg-length rate.

Body models of the MuJoCo engine (``run.body``, :mod:`mjbridge.mujoco.bodies`): the coordinates
are those of the biped's centre of mass (all links), and the Newton search starts at the body's
own nominal gait (``ydot`` = its shooting mid-stance speed). The map is a **reduced** one: each
evaluation loads the section state through the body model, which rebuilds every internal state
(for ``legs``: the stance link pinned at the foot, the swing leg on its prescribed motion and
rates) from the centre-of-mass state, so the internal states' own dynamics (e.g. the swing
servo's tracking error) are not among the map's coordinates and have no multipliers here.
A body model with an internal state (``BodyRuntime.internal_names``, e.g. ``pelvis``: the trunk's
rotation vector and angular velocity) adds it to the coordinates, so its multipliers are those of
the full map. A swaying body (hip width, stepping to alternate sides) starts each map on a
right-hip stance; its step map ends on the left and is mirrored (x -> -x: ``x_rel``, ``xdot``,
``X``, ``Xdot`` and the internal state by ``BodyRuntime.internal_mirror``), so that both the step
map and the stride map have the nominal gait as a fixed point; the controller plans at the
section through the engine (``MujocoRun.plan_first``).

The map's Jacobian at its fixed point is taken by central differences and its eigenvalues are
the multipliers; |mu| < 1 for all means the gait is asymptotically stable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mjbridge import core, surfaces
from mjbridge.core import CrowdModel, CrowdState
from mjbridge.crowd import build_model
from mjbridge.engines import get_engine
from mjbridge.errors import MjbridgeError, NoOrbit
from mjbridge.params import CrowdParams, Scenario
from mjbridge.solvers import damped_step

MAPS = ("step", "stride")


@dataclass(frozen=True)
class FloquetResult:
    """Multipliers of a Poincare map at its fixed point.

    Attributes:
        multipliers: (n,) complex eigenvalues, largest modulus first.
        fixed_point: (n,) section coordinates of the periodic orbit.
        coordinates: names of the section coordinates.
        jacobian: (n, n) map Jacobian.
        residual: max |map(fixed_point) - fixed_point|.
        map: ``step`` or ``stride``.
        surface, engine: what was analysed.
    """

    multipliers: np.ndarray
    fixed_point: np.ndarray
    coordinates: tuple[str, ...]
    jacobian: np.ndarray
    residual: float
    map: str
    surface: str
    engine: str

    @property
    def max_abs(self) -> float:
        """Largest multiplier modulus."""
        return float(np.abs(self.multipliers).max())

    def to_dict(self) -> dict:
        """JSON-ready dict (multipliers as ``[re, im]`` pairs)."""
        return {
            "surface": self.surface,
            "engine": self.engine,
            "map": self.map,
            "multipliers": [[float(m.real), float(m.imag)] for m in self.multipliers],
            "abs": [float(abs(m)) for m in self.multipliers],
            "max_abs": self.max_abs,
            "coordinates": list(self.coordinates),
            "fixed_point": [float(v) for v in self.fixed_point],
            "residual": self.residual,
        }


class SectionMap:
    """The Poincare map of one biped (P = 1) on the scenario's surface.

    Args:
        scenario: the scenario; its crowd is replaced by one biped carrying N pedestrians.
        crossings: section crossings per map application (1 = step map, 2 = stride map).
        engine: ``analytic`` (fast path), ``accurate`` or ``mujoco``.
    """

    def __init__(self, scenario: Scenario, crossings: int = 1, engine: str | None = None):
        crowd = scenario.crowd
        one = CrowdParams(pedestrians=crowd.pedestrians, groups=1, frequency_sd=0.0,
                          seed=crowd.seed, lane_spacing=0.0)
        self.scenario = scenario.replace(crowd=one)
        self.crossings = crossings
        self.engine = engine or scenario.run.engine
        self.model: CrowdModel = build_model(self.scenario)
        self.sways = False
        self.internal: tuple[str, ...] = ()
        self._mirror = np.zeros(0)
        self.body_gait = None
        body = get_engine(self.engine).section_body(self.scenario, self.model)
        if body is not None:  # a body with internal coordinates (its engine's, e.g. MuJoCo's)
            self.sways = body.sways
            self.internal = body.internal
            self._mirror = body.mirror
            self.body_gait = body.gait
        self.gait = self.model.gaits[0]
        self.kind = scenario.surface.kind
        self.surface = surfaces.get(self.kind)
        opts = scenario.controller
        self.surface_names = self.surface.section_coordinate_names(self.scenario)
        names = ["x_rel", "xdot", "ydot", *self.surface_names]
        self.has_length = opts.step_end != "leg_length"
        self.has_clock = opts.step_end == "duration"
        if self.has_length:
            names += ["leg_length"]
        if self.has_clock:
            names += ["stance_time"]
        names += list(self.internal)
        self.names = tuple(names)
        self._engine = None
        # the section's coordinates are the point-mass biped's (deck under its foot, its
        # controller's plan): the analytic engine's laws, whichever engine runs the map
        self._laws = get_engine("analytic")

    # ------------------------------------------------------------------ coordinates
    def nominal(self) -> np.ndarray:
        """Section coordinates of the nominal planar gait (bridge at rest)."""
        s = {"x_rel": 0.0, "xdot": 0.0, "ydot": float(self.model.gait[0, core.G_VMID]),
             "leg_length": 1.0, "stance_time": 0.5 * self.gait.step_time}
        s.update({n: 0.0 for n in self.surface_names})
        s.update({n: 0.0 for n in self.internal})
        if self.body_gait is not None:
            bg = self.body_gait
            s.update(x_rel=bg.midstance_x, xdot=bg.midstance_xd)
            s.update(dict(zip(bg.internal_names, bg.internal, strict=True)))
        return np.array([s[n] for n in self.names])

    def to_state(self, s: np.ndarray) -> CrowdState:
        """The hybrid state on the section for coordinates ``s`` (biped 0 armed with its plan)."""
        c = dict(zip(self.names, s, strict=True))
        surf = self.model.surf
        t = self.surface.section_time(c, surf)
        y = np.zeros(2 + core.NB + self.surface.extra_states(self.scenario))
        y[0], y[1] = self.surface.section_state(c)
        y[2 + core.NB:] = self.surface.section_extra(c)
        y[0], y[1] = surfaces.motion(t, y, surf)
        xs, xsd = self._laws.section_deck(t, y, surf, 0.0)  # under the stance foot at (0, 0)
        length = c.get("leg_length", 1.0)
        x_rel = c["x_rel"]
        internal = (np.array([[c[n] for n in self.internal]]) if self.internal else None)
        if self.sways:  # the body model puts its hip on the leg (z, zdot from the leg)
            y[2:8] = (x_rel + xs, 0.0, 1.0, c["xdot"], c["ydot"], 0.0)
            t_hs = np.array([t - (self.gait.step_time - self.body_gait.heel_strike_time)])
            return CrowdState(t, y, np.zeros((1, 2)), np.zeros((1, 3)),
                              np.zeros(1, dtype=np.int64), t_hs, body=internal)
        if abs(x_rel) >= length:
            raise MjbridgeError("section state off the leg: |x_rel| >= leg length")
        z = math.sqrt(length**2 - x_rel**2)
        zd = -x_rel * (c["xdot"] - xsd) / z
        y[2:8] = (x_rel + xs, 0.0, z, c["xdot"], c["ydot"], zd)
        foot = np.zeros((1, 2))
        plan = np.zeros((1, 3))
        armed = np.zeros(1, dtype=np.int64)
        t_hs = np.array([t - c.get("stance_time", 0.5 * self.gait.step_time)])
        if self.scenario.controller.measure_at == "midstance":
            self._laws.section_plan(self.model, y, xs, xsd, foot, plan)
            armed[0] = 1
        return CrowdState(t, y, foot, plan, armed, t_hs, body=internal)

    def from_state(self, state: CrowdState, mirrored: bool = False) -> np.ndarray:
        """Section coordinates of a state on the section (``mirrored``: of its mirror image,
        x -> -x, for a swaying body that ended on a left-hip stance)."""
        y = state.y
        xs, _ = self._laws.section_deck(state.t, y, self.model.surf, state.foot[0, 1])
        rx = y[2] - state.foot[0, 0] - xs
        ry = y[3] - state.foot[0, 1]
        vals = {"x_rel": rx, "xdot": y[5], "ydot": y[6], "X": y[0], "Xdot": y[1],
                "leg_length": math.sqrt(rx * rx + ry * ry + y[4] ** 2),
                "stance_time": state.t - state.t_hs[0]}
        vals.update(self.surface.section_coordinates(state, self.model.surf))
        if self.internal:
            internal = state.body[0] * (self._mirror if mirrored else 1.0)
            vals.update(zip(self.internal, internal.tolist(), strict=True))
        if mirrored:
            deck = self.surface_names if self.surface.coupled else ()  # X -> -X, q -> -q
            for n in ("x_rel", "xdot", *deck):
                vals[n] = -vals[n]
        return np.array([vals[n] for n in self.names])

    def difference(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """``a - b`` with the treadmill phase wrapped to (-pi, pi]."""
        d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
        if "psi" in self.names:
            i = self.names.index("psi")
            d[i] = (d[i] + math.pi) % (2.0 * math.pi) - math.pi
        return d

    # ------------------------------------------------------------------ the map
    def run(self, state: CrowdState, crossings: int) -> CrowdState:
        """Advance ``state`` through ``crossings`` section crossings (a new state is returned)."""
        if self._engine is None:
            self._engine = get_engine(self.engine)
        return self._engine.to_section(self.scenario, self.model, state, crossings,
                                       plan_first=self.sways)

    def __call__(self, s: np.ndarray) -> np.ndarray:
        """Apply the map to section coordinates ``s``."""
        mirrored = self.sways and self.crossings % 2 == 1
        return self.from_state(self.run(self.to_state(s), self.crossings), mirrored)

    def jacobian(self, s: np.ndarray, eps: float = 1e-6) -> np.ndarray:
        """Central-difference Jacobian of the map at ``s``."""
        n = s.size
        jac = np.zeros((n, n))
        for i in range(n):
            ds = np.zeros(n)
            ds[i] = eps
            jac[:, i] = self.difference(self(s + ds), self(s - ds)) / (2.0 * eps)
        return jac


def _locked_guess(smap: SectionMap, settle_maps: int, tol: float) -> np.ndarray:
    """Iterate the map from the nominal gait until it settles (treadmill entrainment)."""
    s = smap.nominal()
    for _ in range(settle_maps):
        nxt = smap(s)
        if np.abs(smap.difference(nxt, s)).max() < tol:
            return nxt
        s = nxt
    raise MjbridgeError(
        f"no locked periodic orbit found: after {settle_maps} {smap.crossings}-step maps the "
        "biped is still drifting against the treadmill (not entrained at this amplitude and "
        "frequency)"
    )


def fixed_point(smap: SectionMap, tol: float = 1e-11, max_newton: int = 8,
                start: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """Fixed point of the map by Newton iteration from ``start`` (default: the nominal gait,
    or the entrained state on a periodic surface); returns ``(s*, residual)``."""
    if start is not None:
        s = np.asarray(start, dtype=float).copy()
    elif smap.surface.periodic:
        s = _locked_guess(smap, settle_maps=400, tol=1e-6)
    else:
        s = smap.nominal()
    res = smap.difference(smap(s), s)
    for _ in range(max_newton):
        if np.abs(res).max() <= tol:
            break
        jac = smap.jacobian(s)
        try:
            ds = np.linalg.solve(jac - np.eye(s.size), -res)
        except np.linalg.LinAlgError:
            break
        # From a start far from the fixed point (the nominal gait on a rigid deck, where a
        # heavy crowd in step holds the deck far from rest) a full step can land on a section
        # state the map cannot be taken from: the step is then shortened.
        s, res = damped_step(lambda trial: smap.difference(smap(trial), trial), s, ds)
    return s, float(np.abs(res).max())


def floquet(scenario: Scenario, map: str | None = None, engine: str | None = None,
            eps: float = 1e-6) -> FloquetResult:
    """Floquet multipliers of the scenario's biped on its surface.

    Args:
        scenario: gait, gains, options and surface (bridge: ``crowd.pedestrians`` walk as one).
        map: ``step`` (one step to the next) or ``stride`` (two steps); default ``step``, and
            ``stride`` on a periodically moving surface (a treadmill), whose locked orbit
            repeats every two steps.
        engine: ``analytic`` (default: the scenario's), ``accurate`` or ``mujoco``.
        eps: finite-difference step of the Jacobian.

    Raises:
        MjbridgeError: unknown map, a step map on a treadmill, no locked orbit, or a fall.
    """
    kind = scenario.surface.kind
    if not surfaces.get(kind).section_map:
        raise MjbridgeError(f"Floquet multipliers on a {kind} surface are not implemented")
    surfaces.get(kind).check_section(scenario)
    periodic = surfaces.get(kind).periodic
    map = map or ("stride" if periodic else "step")
    if map not in MAPS:
        raise MjbridgeError(f"map must be one of {', '.join(MAPS)}; got {map!r}")
    if periodic and map == "step":
        raise MjbridgeError(f"on a {kind} the locked orbit repeats every stride (two steps, "
                            f"one {kind} period): use the stride map")
    crossings = 1 if map == "step" else 2
    smap = SectionMap(scenario, crossings=crossings, engine=engine)
    s, residual = _crowd_fixed_point(smap, lambda sc: SectionMap(sc, crossings, engine))
    jac = smap.jacobian(s, eps)
    mult = np.linalg.eigvals(jac)
    mult = mult[np.argsort(-np.abs(mult), kind="stable")]
    return FloquetResult(mult, s, smap.names, jac, residual, map, kind, smap.engine)


# A fixed point is taken as found when the map returns it to within this [state units]; the
# Newton search's own target is 1e-11, and a converged search ends at 1e-15-1e-13.
FOUND = 1e-9
# The continuation in the crowd size (below): its first step [fraction of the crowd], the
# smallest step it halves to [walkers] and the Newton iterations of a step.
CONTINUATION_STEP = 0.125
CONTINUATION_RESOLUTION = 1.0
CONTINUATION_NEWTON = 5


def _crowd_fixed_point(smap: SectionMap, make_map) -> tuple[np.ndarray, float]:
    """The fixed point of ``smap``, continued in the crowd size where Newton from the nominal
    gait does not find it.

    On a coupled deck the nominal start has the deck at rest, while a heavy crowd in step holds
    it well away (the pelvis body at N = 512: mid-stance ``x_rel`` -0.34 against the rigid
    gait's -0.08). Newton from there can stall or leave the states the biped can walk from.
    The orbit is then followed from half the crowd (found the same way) to the whole, each
    Newton search starting at the previous orbit, in steps of ``CONTINUATION_STEP`` of the crowd
    halved where a step loses the orbit, down to ``CONTINUATION_RESOLUTION`` walkers.

    Raises:
        NoOrbit: the orbit is found neither way: the nominal start's failure, and where the
            continuation lost the orbit (between two crowd sizes one resolution apart).
    """
    try:
        s, residual = fixed_point(smap)
        failure = None if residual <= FOUND else (
            f"no periodic orbit found: Newton's search from the nominal gait stopped at a "
            f"residual of {residual:.2g}")
    except MjbridgeError as exc:
        failure = str(exc)
    if failure is None:
        return s, residual
    n = float(smap.scenario.crowd.pedestrians)
    if not smap.surface.coupled or n < 2.0:
        raise NoOrbit(failure)

    def at(nk):
        return smap.scenario.with_updates({"crowd.pedestrians": nk})

    s, residual = _crowd_fixed_point(make_map(at(0.5 * n)), make_map)
    done, step = 0.5 * n, CONTINUATION_STEP * n
    while done < n:
        nk = min(n, done + step)
        try:
            trial, res = fixed_point(smap if nk == n else make_map(at(nk)),
                                     max_newton=CONTINUATION_NEWTON, start=s)
            why = "" if res <= FOUND else f"Newton stopped at a residual of {res:.2g}"
        except MjbridgeError as exc:
            why = str(exc)
        if not why:
            s, residual, done = trial, res, nk
            continue
        if step <= CONTINUATION_RESOLUTION:
            raise NoOrbit(f"{failure}; continued from N = {0.5 * n:g}, the orbit is lost "
                          f"between N = {done:g} and {nk:g}: {why}")
        step = max(0.5 * step, CONTINUATION_RESOLUTION)
    return s, residual

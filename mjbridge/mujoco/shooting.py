"""Nominal periodic gait of a body model, found by shooting on the MuJoCo engine.

For a body model declared with ``gait="shooting"`` the point-mass gait of :mod:`mjbridge.gait`
is only the initial guess. The nominal gait keeps the scenario's step length d = v/f and step
time T = 1/f and is the periodic orbit of the **open-loop** step map on rigid ground (gains
zero: every foot lands d ahead of the last, every push-off is the same I), from mid-stance (the
centre of mass over the stance foot, y = yf) to the next mid-stance.

* **Planar bodies** (legs meeting at one hip): two unknowns, the mid-stance forward speed V_mid
  and the push-off I, solve ``ydot(next mid-stance) - V_mid = 0`` and
  ``(time to the next mid-stance) - T = 0``, starting with the centre of mass over the foot.
* **Swaying bodies** (``BodyModel.step_width`` > 0, hip width): each foot also lands
  ``step_width`` to the side of the last, alternately, and the orbit repeats after one step up
  to the mirror x -> -x. The unknowns add the mid-stance lateral position of the centre of mass
  relative to the stance foot, its lateral velocity and the body model's internal state
  (``BodyRuntime.internal_names``, e.g. the trunk's orientation and rates); the equations add
  ``mirror(state at the next mid-stance) - state = 0`` for each. The orbit is sampled through one
  step (:attr:`BodyGait.orbit`) to start crowds at random phases on it (:func:`initial_state`).

Newton uses a central finite-difference Jacobian (:func:`body_gait`). **Many walkers**
(individual walkers, groups of different gaits; :func:`body_gaits`) are solved by continuation
in (f, v): the middle one by Newton, each next one from its neighbour's gait and Jacobian,
updated by Broyden's rule (one step map an iteration instead of 2n + 1 for n unknowns), to the
same tolerance; Newton alone where that does not converge.

The controller then uses V_mid (its ``ydot`` reference), I (its nominal push-off) and, for a
swaying body, the lateral nominal (its errors are taken from the orbit's mid-stance lateral
state, and its nominal foot is ``step_width`` to the side;
:meth:`mjbridge.controller.Controller.step`) instead of the point-mass values
(:func:`apply_nominal`), so the controlled gait's fixed point has zero errors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from mjbridge import core
from mjbridge.core import CrowdModel, CrowdState
from mjbridge.crowd import setup
from mjbridge.errors import MjbridgeError
from mjbridge.mujoco import bodies
from mjbridge.params import BipedParams, CrowdParams, Gains, RunParams, Scenario, SurfaceParams
from mjbridge.solvers import damped_step

# The MuJoCo engine (mjbridge.mujoco.engine.MUJOCO) that the shooting runs, set by the package
# (mjbridge/mujoco/__init__.py): the engine finds a body's nominal gait here before its runs
# start, so this module cannot import it.
ENGINE = None
SHOOTING_TOL = 1e-9  # residual [sqrt(g l0), time units, l0]
SHOOTING_EPS = 1e-6  # finite-difference step of the unknowns
MAX_NEWTON = 12
ACCEPT_TOL = 1e-6  # largest residual accepted as converged
MAX_BROYDEN = 8  # quasi-Newton iterations of a walker from its neighbour before Newton

# Columns of the sampled orbit (BodyGait.orbit), right-hip stance throughout (the second half
# of the step, on the next foot, mirrored): time from mid-stance [time units], position and
# velocity of the centre of mass relative to the stance foot [l0, sqrt(g l0)], then the internal
# state (mirrored likewise).
O_T, O_X, O_Y, O_Z, O_XD, O_YD, O_ZD = range(7)
O_INTERNAL = 7


@dataclass(frozen=True)
class BodyGait:
    """Nominal gait of a body model.

    Attributes:
        body: body model name.
        step_frequency, speed, step_length: the gait's f [1/time unit], v [sqrt(g l0)], d [l0].
        midstance_speed: forward centre-of-mass speed at mid-stance V_mid [sqrt(g l0)].
        push_off: push-off impulse per unit mass I [sqrt(g l0)].
        point_mass_midstance_speed, point_mass_push_off: the point-mass values (the guess).
        residual: max |residual| of the shooting equations.
        iterations: Newton iterations.
        step_width: lateral distance between successive feet [l0] (0: planar gait).
        midstance_x: mid-stance lateral position of the centre of mass relative to the stance
            foot, right-hip stance [l0] (mirrored on the left).
        midstance_xd: mid-stance lateral velocity, right-hip stance [sqrt(g l0)].
        internal: mid-stance internal state of the body model, right-hip stance.
        internal_names: its coordinates' names.
        orbit: (n, 7 + k) the orbit sampled through one step (``O_*`` columns), swaying bodies
            only (None for planar ones).
        heel_strike_time: time from mid-stance to the heel strike [time units] (swaying).
    """

    body: str
    step_frequency: float
    speed: float
    step_length: float
    midstance_speed: float
    push_off: float
    point_mass_midstance_speed: float
    point_mass_push_off: float
    residual: float
    iterations: int
    step_width: float = 0.0
    midstance_x: float = 0.0
    midstance_xd: float = 0.0
    internal: tuple[float, ...] = ()
    internal_names: tuple[str, ...] = ()
    orbit: np.ndarray | None = field(default=None, compare=False, repr=False)
    heel_strike_time: float = math.nan

    def to_dict(self) -> dict:
        """JSON-ready dict (without the sampled orbit)."""
        out = {k: v for k, v in self.__dict__.items() if k != "orbit"}
        out["internal"] = list(self.internal)
        out["internal_names"] = list(self.internal_names)
        if math.isnan(self.heel_strike_time):
            out.pop("heel_strike_time")
        return out


def _open_loop(body: str, f: float, v: float, h: float) -> tuple[Scenario, CrowdModel]:
    sc = Scenario(biped=BipedParams(step_frequency=f, speed=v),
                  gains=Gains(k1=0.0, k2=0.0, k3=0.0, k4=0.0),
                  surface=SurfaceParams(kind="ground"),
                  crowd=CrowdParams(pedestrians=1.0, groups=1, frequency_sd=0.0, lane_spacing=0.0),
                  run=RunParams(duration=10.0, timestep=h, engine="mujoco", body=body))
    model, _ = setup(sc)
    model.body_gait_applied = True  # the table is set by hand below
    return sc, model


def _start(body: str, f: float, model: CrowdModel, z: np.ndarray) -> CrowdState:
    """Mid-stance start of the open-loop step for unknowns ``z`` (right-hip stance)."""
    spec = bodies.get(body)
    vmid, push = float(z[0]), float(z[1])
    model.gait[0, core.G_VMID] = vmid
    model.gait[0, core.G_YD_MEAS] = vmid
    model.gait[0, core.G_PUSH] = push
    d = float(model.gait[0, core.G_STEP])
    y = np.zeros(2 + core.NB)
    if not spec.sways:
        y[2:8] = (0.0, 0.0, 1.0, 0.0, vmid, 0.0)
        return CrowdState(0.0, y, np.zeros((1, 2)), np.array([[0.0, d, push]]),
                          np.array([1]), np.array([-0.5 / f]))
    model.lateral = np.array([[0.0, 0.0, -spec.step_width]])  # (gains 0: the step only)
    y[2:8] = (float(z[2]), 0.0, 1.0, float(z[3]), vmid, 0.0)
    return CrowdState(0.0, y, np.zeros((1, 2)), np.zeros((1, 3)), np.array([0]),
                      np.array([-0.5 / f]), body=np.asarray(z[4:], dtype=float)[None, :])


def _mirror(body: str) -> np.ndarray:
    return np.asarray(bodies.get(body).runtime.internal_mirror, dtype=float)


def step_map(body: str, f: float, v: float, h: float, z: np.ndarray) -> tuple[np.ndarray, float]:
    """Open-loop step from mid-stance to the next.

    Args:
        body: body model name.
        f, v, h: step frequency, speed, timestep.
        z: unknowns ``(V_mid, I)``, for a swaying body followed by ``(x, xd, internal...)``.

    Returns:
        ``(z_next, time)``: the same coordinates at the next mid-stance (mirrored to a right-hip
        stance for a swaying body; the push-off is copied) and the time taken.
    """
    sc, model = _open_loop(body, f, v, h)
    z = np.asarray(z, dtype=float)
    state = _start(body, f, model, z)
    sways = bodies.get(body).sways
    out = ENGINE.to_section(sc, model, state, 1, plan_first=sways)
    nxt = z.copy()
    nxt[0] = out.y[6]
    if sways:
        nxt[2] = -(out.y[2] - out.foot[0, 0])
        nxt[3] = -out.y[5]
        nxt[4:] = _mirror(body) * out.body[0]
    return nxt, float(out.t)


def _orbit(body: str, f: float, v: float, h: float, z: np.ndarray) -> tuple[np.ndarray, float]:
    """Sample the converged open-loop step every timestep (right-hip stance throughout)."""
    sc, model = _open_loop(body, f, v, h)
    state = _start(body, f, model, z)
    run = ENGINE.start(sc, model, state, record=False)
    run.plan_first()
    mirror = _mirror(body)
    rows, t_heel = [], math.nan
    period = 1.0 / f
    n = int(math.ceil(period / h))
    for k in range(n + 1):
        t = min(k * h, period)
        if k:
            run.advance(t)
            if run.fall is not None:
                raise MjbridgeError(f"body {body!r}: the nominal orbit fell ({run.fall.reason})")
        snap = run.state()
        b = snap.y[2:8].copy()
        b[0] -= snap.foot[0, 0]
        b[1] -= snap.foot[0, 1]
        internal = snap.body[0].copy()
        if run.crowd.body_runtime.side()[0] < 0:  # on the next foot: mirror to a right stance
            if math.isnan(t_heel):
                t_heel = float(snap.t_hs[0])
            b[0], b[3] = -b[0], -b[3]
            internal = mirror * internal
        rows.append(np.concatenate([[snap.t], b, internal]))
    return np.array(rows), t_heel


def _residual(body: str, f: float, v: float, h: float):
    """The shooting equations of ``body`` at ``(f, v, h)``: ``z -> r``, zero on the gait."""
    period = 1.0 / f

    def residual(z):
        nxt, t = step_map(body, f, v, h, z)
        r = nxt - z
        r[1] = t - period  # (the push-off is an unknown, not a state)
        return r

    return residual


def _newton(body: str, f: float, v: float, h: float, start: np.ndarray | None = None
            ) -> tuple[np.ndarray, np.ndarray, int, np.ndarray | None]:
    """Damped Newton with a central finite-difference Jacobian from the point-mass gait (or
    from the unknowns ``start``, a neighbouring walker's gait).

    Returns:
        ``(x, r, iterations, jacobian)``: the unknowns, their residual, the iterations and
        the last Jacobian (None if the guess already solved the equations).

    Raises:
        MjbridgeError: if Newton does not converge (no periodic open-loop gait nearby).
    """
    spec = bodies.get(body)
    _, model = _open_loop(body, f, v, h)
    g = model.gaits[0]
    names = tuple(spec.runtime.internal_names) if spec.sways else ()
    x = np.zeros(2 + (2 + len(names) if spec.sways else 0))
    x[0], x[1] = g.midstance_speed, g.push_off
    if start is not None:
        x = np.array(start, dtype=float)
    residual = _residual(body, f, v, h)
    r = residual(x)
    it = 0
    jac = None
    while np.abs(r).max() > SHOOTING_TOL and it < MAX_NEWTON:
        jac = np.zeros((x.size, x.size))
        for i in range(x.size):
            dz = np.zeros(x.size)
            dz[i] = SHOOTING_EPS
            jac[:, i] = (residual(x + dz) - residual(x - dz)) / (2.0 * SHOOTING_EPS)
        try:
            step = np.linalg.solve(jac, r)
        except np.linalg.LinAlgError:
            raise MjbridgeError(f"no periodic gait of body {body!r} found at f = {f:g}, "
                                f"v = {v:g} (singular shooting Jacobian at residual "
                                f"{np.abs(r).max():.2e})") from None
        # damped: from a guess far from an unstable open-loop orbit a full step can start a
        # step the biped falls in (no residual)
        x, r = damped_step(residual, x, -step)
        it += 1
    if not np.abs(r).max() <= ACCEPT_TOL:
        raise MjbridgeError(f"no periodic gait of body {body!r} found at f = {f:g}, v = {v:g} "
                            f"(shooting residual {np.abs(r).max():.2e})")
    return x, r, it, jac


def _broyden(body: str, f: float, v: float, h: float, guesses: list[np.ndarray],
             jac: np.ndarray) -> tuple[np.ndarray, np.ndarray, int, np.ndarray] | None:
    """Damped quasi-Newton from a neighbouring walker's gait: the first of ``guesses`` the
    biped walks from, ``jac`` (the neighbour's Jacobian) updated by Broyden's rule after each
    step, no finite differences.

    Returns:
        ``(x, r, iterations, jacobian)`` once ``max |r| <= SHOOTING_TOL``, or None where it
        does not get there (a guess or a step falls, the residual does not fall, or
        ``MAX_BROYDEN`` iterations pass): the walker is then solved by :func:`_newton`.
    """
    residual = _residual(body, f, v, h)
    for x in guesses:
        try:
            r = residual(x)
            break
        except MjbridgeError:
            continue
    else:
        return None
    jac = jac.copy()
    it = 0
    while np.abs(r).max() > SHOOTING_TOL:
        if it == MAX_BROYDEN:
            return None
        try:
            x_new, r_new = damped_step(residual, x, -np.linalg.solve(jac, r))
        except (MjbridgeError, np.linalg.LinAlgError):
            return None
        if not np.abs(r_new).max() < np.abs(r).max():
            return None
        dx, dr = x_new - x, r_new - r
        jac += np.outer(dr - jac @ dx, dx) / float(dx @ dx)
        x, r = x_new, r_new
        it += 1
    return x, r, it, jac


def _gait(body: str, f: float, v: float, h: float, x: np.ndarray, r: np.ndarray,
          it: int) -> BodyGait:
    """The :class:`BodyGait` of the solved unknowns ``x`` (residual ``r``, ``it`` iterations)."""
    spec = bodies.get(body)
    _, model = _open_loop(body, f, v, h)
    g = model.gaits[0]
    extra = {}
    if spec.sways:
        orbit, t_heel = _orbit(body, f, v, h, x)
        extra = dict(step_width=spec.step_width, midstance_x=float(x[2]),
                     midstance_xd=float(x[3]), internal=tuple(float(a) for a in x[4:]),
                     internal_names=tuple(spec.runtime.internal_names), orbit=orbit,
                     heel_strike_time=t_heel)
    return BodyGait(body, f, v, g.step_length, float(x[0]), float(x[1]), g.midstance_speed,
                    g.push_off, float(np.abs(r).max()), it, **extra)


@lru_cache(maxsize=256)
def body_gait(body: str, f: float, v: float, h: float) -> BodyGait:
    """The nominal gait of ``body`` at step frequency ``f``, speed ``v``, timestep ``h``
    (damped Newton from the point-mass gait).

    Raises:
        MjbridgeError: if Newton does not converge (no periodic open-loop gait nearby).
    """
    x, r, it, _ = _newton(body, f, v, h)
    return _gait(body, f, v, h, x, r, it)


def _guesses(solved: list[tuple[np.ndarray, np.ndarray]], p: np.ndarray) -> list[np.ndarray]:
    """First guesses of the unknowns at scaled ``(f, v)`` ``p`` from ``solved`` ((p, x) in the
    order solved): the straight line through the last solved gait and the latest one before
    it at least as far from it as ``p`` is (a closer pair's slope is mostly the gaits' own
    roughness in f), then the last solved gait itself."""
    p1, x1 = solved[-1]
    gap = float(np.abs(p - p1).max())
    for p0, x0 in reversed(solved[:-1]):
        dp = p1 - p0
        if float(np.abs(dp).max()) >= gap or p0 is solved[0][0]:
            s = float((p - p1) @ dp / (dp @ dp))
            return [x1 + s * (x1 - x0), x1]
    return [x1]


@lru_cache(maxsize=8)
def body_gaits(body: str, walkers: tuple[tuple[float, float], ...], h: float
               ) -> tuple[BodyGait, ...]:
    """The nominal gaits of many walkers of ``body``, ``walkers`` their ``(f, v)``, by
    continuation.

    The distinct ``(f, v)`` are sorted; the middle one is solved by :func:`body_gait`'s damped
    Newton and the others in turn outwards from it, up and down, each by :func:`_broyden` from
    the last solved walker's Jacobian, its first guess the straight line through the last two
    solved gaits (else the last one's). Each gait meets the same tolerance as Newton's,
    ``max |r| <= SHOOTING_TOL``; a walker Broyden does not solve is solved by Newton from the
    point-mass gait as alone, and one that Newton does not solve from there either (a guess it
    falls from) by Newton from the nearest solved walker's gait. The result depends only on
    ``walkers`` (one run's walkers always get the same gaits).

    Raises:
        MjbridgeError: the error :func:`body_gait` raises for the first walker in ``walkers``
            that has no gait (the others are still tried, so that it is the first one's).
    """
    distinct = sorted(set(walkers))
    if len(distinct) == 1:
        return (body_gait(body, *distinct[0], h),) * len(walkers)
    mid = len(distinct) // 2
    scale = 1.0 / np.abs(np.array(distinct[mid]))  # (f, v) relative to the middle walker's
    found: dict[tuple[float, float], BodyGait] = {}
    errors: dict[tuple[float, float], MjbridgeError] = {}

    def sweep(order, solved, jac):
        """Solve ``order`` in turn after ``solved`` ((f, v) scaled, x) with ``jac``."""
        first = None
        for key in order:
            out = None
            if jac is not None and solved:
                out = _broyden(body, *key, h, _guesses(solved, np.array(key) * scale), jac)
            if out is None:
                try:
                    out = _newton(body, *key, h)
                except MjbridgeError as exc:
                    errors[key] = exc
                    continue
            x, r, it, j = out
            jac = j if j is not None else jac
            first = jac if first is None else first
            solved.append((np.array(key) * scale, x))
            found[key] = _gait(body, *key, h, x, r, it)
        return solved, first

    up, jac = sweep(distinct[mid:], [], None)
    # down from the middle: its Jacobian, the line through the first two gaits above
    sweep(distinct[mid - 1::-1], up[:2][::-1], jac)
    # A walker Newton could not solve from the point-mass gait (it may be the middle one,
    # which starts the continuation): Newton again from the nearest solved walker's gait,
    # the nearest first, until a pass solves none.
    retried = True
    while retried and errors and found:
        retried = False
        for key in sorted(errors, key=lambda k: min(_gap(k, s, scale) for s in found)):
            near = min(found, key=lambda s: _gap(key, s, scale))
            try:
                x, r, it, _ = _newton(body, *key, h, start=_unknowns_of(found[near]))
            except MjbridgeError:
                continue
            found[key] = _gait(body, *key, h, x, r, it)
            del errors[key]
            retried = True
    for key in walkers:
        if key in errors:
            raise errors[key]
    return tuple(found[key] for key in walkers)


def _gap(a: tuple[float, float], b: tuple[float, float], scale: np.ndarray) -> float:
    """The scaled distance between walkers ``a`` and ``b`` (their ``(f, v)``)."""
    return float(np.abs((np.array(a) - b) * scale).max())


def _unknowns_of(g: BodyGait) -> np.ndarray:
    """The shooting unknowns of a solved gait (V_mid, I, and a swaying body's lateral and
    internal mid-stance state)."""
    if not g.internal_names:
        return np.array([g.midstance_speed, g.push_off])
    return np.array([g.midstance_speed, g.push_off, g.midstance_x, g.midstance_xd,
                     *g.internal])


def _gaits_of(scenario: Scenario, model: CrowdModel) -> tuple[BodyGait, ...]:
    """The body model's nominal gait of each of ``model``'s bipeds (:func:`body_gaits`)."""
    walkers = tuple((float(g.step_frequency), float(g.speed)) for g in model.gaits)
    return body_gaits(scenario.run.body, walkers, scenario.run.timestep)


def apply_nominal(scenario: Scenario, model: CrowdModel) -> None:
    """Write the body model's nominal gait into ``model``'s gait table (idempotent).

    Point-mass and ``gait="analytic"`` bodies keep the analytic table. Only the mid-stance
    measurement (``controller.measure_at = "midstance"``) is supported for shooting bodies, and
    for swaying bodies only the stance-foot lateral reference.
    """
    body = bodies.get(scenario.run.body)
    if body.gait != "shooting" or getattr(model, "body_gait_applied", False):
        return
    if scenario.controller.measure_at != "midstance":
        raise MjbridgeError(f"body {body.name!r}: only controller.measure_at = 'midstance' is "
                            "supported (its nominal gait is found at mid-stance)")
    if body.sways and (scenario.controller.x_error_reference != "stance_foot"
                       or scenario.controller.foot_reference != "stance_foot"):
        raise MjbridgeError(f"body {body.name!r}: its swaying nominal gait is defined relative "
                            "to the stance foot; use x_error_reference = foot_reference = "
                            "'stance_foot'")
    lateral = np.zeros((model.groups, 3))
    for j, bg in enumerate(_gaits_of(scenario, model)):
        model.gait[j, core.G_VMID] = bg.midstance_speed
        model.gait[j, core.G_YD_MEAS] = bg.midstance_speed
        model.gait[j, core.G_PUSH] = bg.push_off
        lateral[j] = bg.midstance_x, bg.midstance_xd, -bg.step_width
    if body.sways:
        model.lateral = lateral
    model.body_gait_applied = True


def initial_state(scenario: Scenario, model: CrowdModel, state: CrowdState) -> CrowdState:
    """Each biped of a swaying body on its nominal orbit at the phase of ``state``.

    ``state`` is the crowd setup's start (random phases on the point-mass arc, feet on the
    walking lines); its forward positions relative to the feet give the phases. Each biped is put
    on its body's sampled orbit (:attr:`BodyGait.orbit`) at the same forward position relative to
    its stance foot, in a right-hip stance (the orbit's second half mirrored), its stance foot
    half a step width to the right of its walking line; bipeds past mid-stance hold their nominal
    plan. ``apply_nominal`` must have run on ``model``.
    """
    body = bodies.get(scenario.run.body)
    out = state.copy()
    k = len(body.runtime.internal_names)
    out.body = np.zeros((model.groups, k))
    xs = float(state.y[0])
    for j, (g, bg) in enumerate(zip(model.gaits, _gaits_of(scenario, model), strict=True)):
        orbit = bg.orbit
        b = 2 + core.NB * j
        y_rel = float(state.y[b + 1] - state.foot[j, 1])
        before = orbit[:, O_T] < bg.heel_strike_time  # first half: on the mid-stance foot
        part = orbit[before] if y_rel >= 0.0 else orbit[~before]
        y_rel = min(max(y_rel, part[0, O_Y]), part[-1, O_Y])
        row = np.array([np.interp(y_rel, part[:, O_Y], part[:, c])
                        for c in range(orbit.shape[1])])
        foot_x = float(model.line_x[j]) + 0.5 * bg.step_width
        out.foot[j] = foot_x, state.foot[j, 1]
        out.y[b:b + 6] = (foot_x + xs + row[O_X], state.foot[j, 1] + row[O_Y], row[O_Z],
                          row[O_XD], row[O_YD], row[O_ZD])
        out.body[j] = row[O_INTERNAL:]
        # time since the last heel strike: the orbit's heel strike onto the mid-stance foot was
        # one step before the one at heel_strike_time
        period = 1.0 / float(g.step_frequency)
        tau = float(row[O_T])
        since = tau + period - bg.heel_strike_time if y_rel >= 0.0 else tau - bg.heel_strike_time
        out.t_hs[j] = state.t - since
        if y_rel > 0.0:
            out.plan[j] = foot_x - bg.step_width, state.foot[j, 1] + g.step_length, bg.push_off
            out.armed[j] = 1
        else:
            out.plan[j] = 0.0
            out.armed[j] = 0
    return out

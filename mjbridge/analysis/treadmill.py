"""Walker-surface interaction on a moving surface: phase locking, work, equivalent damping.

From saved runs only. The force of the walkers on the surface is the continuous leg force
(:func:`mjbridge.analysis.forces.surface_force`) plus the lateral impulses of every push-off and
heel strike (footstep table columns ``push_lateral`` and ``heel_lateral``). A body model's
force is its momentum's rate instead (:func:`momentum_coefficients`).
"""

from __future__ import annotations

import math

import numpy as np

from mjbridge import units
from mjbridge.analysis.forces import lateral_grf, surface_force
from mjbridge.errors import ResultError
from mjbridge.result import Result

# A walker is locked 1:1 (one treadmill cycle per stride) when the treadmill phase at its
# same-foot heel strikes stays put: circular resultant length over the final window above this
# (circular s.d. sqrt(-2 ln R) below 8 degrees).
LOCK_RESULTANT = 0.99
STEADY_WINDOW = 200.0


def _window(result: Result, window: float) -> np.ndarray:
    return result.t >= result.end_time - window - 1e-9


def _surface_motion(result: Result, t: np.ndarray):
    """The treadmill's velocity and acceleration at ``t`` (refused for any other surface)."""
    if result.scenario.surface.kind != "treadmill":
        raise ResultError(f"a treadmill measure asked of a run on a "
                          f"{result.scenario.surface.kind}")
    tm = result.scenario.surface.treadmill
    w = tm.angular_frequency
    ph = w * t + tm.phase
    return tm.amplitude * w * np.cos(ph), -tm.amplitude * w * w * np.sin(ph)


def treadmill_phase_at_steps(result: Result, biped: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Times and treadmill phases (omega t + phase mod 2 pi) of one biped's heel strikes."""
    tm = result.scenario.surface.treadmill
    steps = result.steps_of(biped)
    t = steps[:, 0]
    return t, np.mod(tm.angular_frequency * t + tm.phase, 2 * math.pi)


def lock_state(result: Result, window: float = STEADY_WINDOW) -> dict:
    """``{"state": locked | unlocked | fell, "resultant": R}`` for biped 0 on a treadmill."""
    if result.falls:
        return {"state": "fell", "resultant": float("nan")}
    t, psi = treadmill_phase_at_steps(result)
    sel = t >= result.end_time - window
    best = 0.0
    for parity in (0, 1):  # same-foot strikes: every other step
        idx = np.flatnonzero(sel)
        idx = idx[(idx % 2) == parity]
        if idx.size >= 4:
            best = max(best, float(np.abs(np.exp(1j * psi[idx]).mean())))
    return {"state": "locked" if best >= LOCK_RESULTANT else "unlocked", "resultant": best}


def midstance_times(result: Result, biped: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Mid-stance times (body over the stance foot) and the side of that foot.

    Returns:
        ``(times, right)``: times interpolated between samples [time units], and whether the
        stance foot is to the +x side of the previous footprint.
    """
    y_rel = result.body[:, biped, 1] - result.foot[:, biped, 1]
    foot_x = result.foot[:, biped, 0]
    up = np.flatnonzero((y_rel[:-1] < 0.0) & (y_rel[1:] >= 0.0)
                        & (foot_x[:-1] == foot_x[1:]))
    t0, t1 = result.t[up], result.t[up + 1]
    times = t0 + (t1 - t0) * (-y_rel[up]) / (y_rel[up + 1] - y_rel[up])
    steps = result.steps_of(biped)
    prev = np.concatenate([[result.line_x[biped]], steps[:, 2]])
    # the footprint in use at each mid-stance and the one before it
    k = np.searchsorted(steps[:, 0], times)  # steps taken before this mid-stance
    right = prev[k] > np.where(k > 0, prev[np.maximum(k - 1, 0)], prev[0] - 1.0)
    return times, right


def stride_phase(result: Result, window: float = STEADY_WINDOW) -> float:
    """Treadmill phase at the start of the biped's stride [deg, 0-360).

    The paper writes the treadmill motion as ``A sin(omega t + phi)`` with phi "the phase
    difference between the biped stride and the platform oscillation" (SI eq. 6), and measures
    gait phase from mid-stance (SI eq. 12: phase 2 pi y / y_foot, zero over the stance foot).
    Here the stride starts at mid-stance on a foot placed to the +x side of the previous one,
    and phi is the circular mean of the treadmill phase ``omega t + phase`` there.
    """
    tm = result.scenario.surface.treadmill
    times, right = midstance_times(result)
    sel = right & (times >= result.end_time - window)
    if not sel.any():
        return float("nan")
    psi = tm.angular_frequency * times[sel] + tm.phase
    return float(np.degrees(np.angle(np.exp(1j * psi).mean())) % 360.0)


def phase_difference(result: Result, window: float = STEADY_WINDOW) -> float:
    """Phase of the treadmill displacement ahead of the body's lateral motion [deg, 0-360).

    Both signals' Fourier components at the treadmill frequency over the final window; the
    result is arg(X) - arg(x_body).
    """
    sel = _window(result, window)
    tm = result.scenario.surface.treadmill
    e = np.exp(-1j * tm.angular_frequency * result.t[sel])
    xs = np.sum(result.bridge_x[sel] * e)
    xb = np.sum((result.body[sel, 0, 0] - result.body[sel, 0, 0].mean()) * e)
    return float(np.degrees(np.angle(xs / xb)) % 360.0)


def surface_work(result: Result, window: float = STEADY_WINDOW) -> dict:
    """Work done by the walkers on the surface over the final ``window`` [m_h g l0].

    A body model's force is its momentum's rate (:func:`momentum_coefficients`, treadmill
    only); its ``continuous`` part then holds its own impulses (e.g. the ``legs`` pins').

    Returns:
        ``{"work", "power", "continuous", "impulsive"}``: total, mean power [per time unit],
        and the parts done by the continuous leg forces and by the recorded step impulses.
    """
    sel = _window(result, window)
    t = result.t[sel]
    steps = result.footsteps[result.footsteps[:, 0] >= t[0]]
    imp = steps[:, 8] + steps[:, 9]
    if result.scenario.surface.kind == "treadmill":
        vel, _ = _surface_motion(result, steps[:, 0])
    else:
        vel = np.interp(steps[:, 0], result.t, result.bridge_v)
    impulsive = float(np.sum(imp * vel))
    if _law_holds(result):
        force = surface_force(result)[sel]
        cont = float(np.trapezoid(force * result.bridge_v[sel], t))
        total = cont + impulsive
    else:
        if result.scenario.surface.kind != "treadmill":
            raise ResultError(
                f"the work of body {result.scenario.run.body!r} on a surface is measured from "
                "its momentum on a treadmill, whose acceleration is known; this result's "
                f"surface is a {result.scenario.surface.kind}")
        total = _momentum_projections(result, sel)[0]
        cont = total - impulsive
    span = t[-1] - t[0] if t.size > 1 else 1.0
    return {"work": total, "power": total / span, "continuous": cont, "impulsive": impulsive}


def project_force(t: np.ndarray, force: np.ndarray, vel: np.ndarray, acc: np.ndarray,
                  impulses: np.ndarray | None = None, impulse_vel: np.ndarray | None = None,
                  impulse_acc: np.ndarray | None = None) -> tuple[float, float]:
    """Damping and mass equivalent to a force on a moving surface (every walker model's).

    ``F = -c Xdot - m_eq Xddot + (other frequencies)``: ``c = -<F Xdot> / <Xdot^2>`` and
    ``m_eq = -<F Xddot> / <Xddot^2>``, integrals by the trapezoid rule over the samples ``t``,
    impulses (delta functions) added at their surface velocity and acceleration.

    Args:
        t: (S,) sample times; force, vel, acc: (S,) total force on the surface and its velocity
            and acceleration there.
        impulses: (K,) impulses on the surface, with the surface's ``impulse_vel`` and
            ``impulse_acc`` at their instants (or None).

    Returns:
        ``(c, m_eq)`` for the whole force (NaN when the surface does not move).
    """
    fv = np.trapezoid(force * vel, t)
    fa = np.trapezoid(force * acc, t)
    if impulses is not None:
        fv += np.sum(impulses * impulse_vel)
        fa += np.sum(impulses * impulse_acc)
    vv = np.trapezoid(vel * vel, t)
    aa = np.trapezoid(acc * acc, t)
    c = -fv / vv if vv > 0 else float("nan")
    m = -fa / aa if aa > 0 else float("nan")
    return float(c), float(m)


def equivalent_coefficients(result: Result, window: float = STEADY_WINDOW) -> dict:
    """Equivalent lateral damping and mass of one pedestrian on a sinusoidal treadmill.

    The walkers' force on the surface is projected on the surface velocity and acceleration
    (:func:`project_force`), as laboratory studies do for real pedestrians (e.g. Ingolfsson et
    al. 2011), with the step impulses as delta functions. Divided by the number of pedestrians.
    Negative ``c`` means the walker feeds energy into the surface.

    A body model's result takes :func:`momentum_coefficients`: the point mass's force law at its
    centre of mass is not its force.

    Returns:
        ``{"damping", "mass", "damping_si", "mass_si"}``: non-dimensional [m_h / time unit,
        m_h] and SI [N s/m, kg] per pedestrian.
    """
    if not _law_holds(result):
        return momentum_coefficients(result, window)
    sel = _window(result, window)
    t = result.t[sel]
    force = surface_force(result)[sel]
    vel, acc = _surface_motion(result, t)
    steps = result.footsteps[result.footsteps[:, 0] >= t[0]]
    imp = steps[:, 8] + steps[:, 9]
    v_k, a_k = _surface_motion(result, steps[:, 0])
    c, m = project_force(t, force, vel, acc, imp, v_k, a_k)
    n = result.scenario.crowd.pedestrians
    c, m = c / n, m / n
    return {"damping": float(c), "mass": float(m), "damping_si": float(units.to_si(c, "damping")),
            "mass_si": float(units.to_si(m, "mass"))}


def grf_series(result: Result) -> np.ndarray:
    """(S,) lateral ground reaction force on biped 0 per unit mass [g] (continuous part)."""
    return lateral_grf(result)[:, 0] / result.masses[0]


def momentum_coefficients(result: Result, window: float = STEADY_WINDOW) -> dict:
    """:func:`equivalent_coefficients` from the walkers' momentum, for any body.

    On a treadmill the surface is the only thing that pushes a walker sideways, so the force
    the walkers put on it is ``F = -dP/dt``, ``P = sum_i m_i xdot_i`` (each walker's centre of
    mass: its whole body's lateral momentum), step impulses included. Then, exactly,
    ``int F Xdot dt = -[P Xdot] + int P Xddot dt`` and ``int F Xddot dt = -[P Xddot] + int P
    Xdddot dt`` over the window, which need no force law: the point mass's
    (:func:`~mjbridge.analysis.forces.surface_force`) evaluated at a richer body's centre of
    mass is not that body's force (its legs end at its hips, and a trunk's hip torque pushes the
    foot across). The recorded step impulses (``push_lateral``, ``heel_lateral``) are taken out
    of P before the trapezoid rule and their part integrated exactly, so the rule sees a
    smooth P (a body model's own impulses, e.g. the ``legs`` pins', stay in it, where the rule
    errs by ~ their size times a sample interval).

    Returns:
        As :func:`equivalent_coefficients`.
    """
    fv, fa = _momentum_projections(result, _window(result, window))
    t = result.t[_window(result, window)]
    vel, acc = _surface_motion(result, t)
    vv = np.trapezoid(vel * vel, t)
    aa = np.trapezoid(acc * acc, t)
    n = result.scenario.crowd.pedestrians
    c, m = -fv / vv / n, -fa / aa / n
    return {"damping": float(c), "mass": float(m), "damping_si": float(units.to_si(c, "damping")),
            "mass_si": float(units.to_si(m, "mass"))}


def _law_holds(result: Result) -> bool:
    """Whether the walkers' force on the surface is the point mass's leg-force law."""
    return result.scenario.run.body == "point-mass"


def _momentum_projections(result: Result, sel: np.ndarray) -> tuple[float, float]:
    """``(int F Xdot dt, int F Xddot dt)`` over the samples ``sel`` on a treadmill, with ``F =
    -dP/dt`` (:func:`momentum_coefficients`)."""
    t = result.t[sel]
    p_walk = result.body[sel, :, 3] @ result.masses
    tm = result.scenario.surface.treadmill
    w = tm.angular_frequency
    vel, acc = _surface_motion(result, t)
    jerk = -tm.amplitude * w**3 * np.cos(w * t + tm.phase)
    steps = result.footsteps
    steps = steps[(steps[:, 0] > t[0]) & (steps[:, 0] <= t[-1])]
    imp = steps[:, 8] + steps[:, 9]  # on the surface: the walkers' momentum falls by it
    order = np.argsort(steps[:, 0], kind="stable")
    t_k, imp = steps[order, 0], imp[order]
    done = np.searchsorted(t_k, t, side="right")  # impulses at or before each sample
    smooth = p_walk + np.concatenate([[0.0], np.cumsum(imp)])[done]
    v_k, a_k = _surface_motion(result, t_k)
    fv = (-(p_walk[-1] * vel[-1] - p_walk[0] * vel[0]) + np.trapezoid(smooth * acc, t)
          - np.sum(imp * (vel[-1] - v_k)))
    fa = (-(p_walk[-1] * acc[-1] - p_walk[0] * acc[0]) + np.trapezoid(smooth * jerk, t)
          - np.sum(imp * (acc[-1] - a_k)))
    return float(fv), float(fa)

"""Damping and Floquet multipliers of the walker models, by running them on their engines.

The one entry point for both: :func:`damping` (per walker on a deck moving as
``A sin(2 pi f t)``, ``simulation`` or ``closed-form``) and :func:`multipliers`. A closed form
is the model's declaration's own (:meth:`~mjbridge.walkers.base.WalkerModel.closed_form_damping`,
:meth:`~mjbridge.walkers.base.WalkerModel.map_multipliers`); a simulation runs the model through
the engine interface (:func:`mjbridge.engines.simulate`, or the analytic engine's module that
runs the model, :func:`mjbridge.engines.runner`), one function per model in
:data:`SIMULATED_DAMPING`, and the biped's multipliers are its section map's
(:func:`mjbridge.analysis.floquet.floquet`).
"""

from __future__ import annotations

import math

import numpy as np

from mjbridge.analysis.floquet import floquet
from mjbridge.analysis.treadmill import (
    STEADY_WINDOW,
    equivalent_coefficients,
    project_force,
)
from mjbridge.engines import runner, simulate
from mjbridge.errors import ScenarioError
from mjbridge.params import CrowdParams, SurfaceParams
from mjbridge.walkers.base import METHODS_DAMPING, Damping, WalkerModel
from mjbridge.walkers.hof import check_deck_motion, gait_harmonics, half_width, response
from mjbridge.walkers.phase import check_deck_motion as check_phase_motion
from mjbridge.walkers.phase import relative_phase_means

SETTLE = 20  # hof: steps left out of a damping run (the start-up transient decays as e^{-omega t})


def damping(model: WalkerModel, scenario, frequency: float, amplitude: float, *,
            method: str = "simulation") -> Damping:
    """Damping and added mass per walker of ``model`` on a deck moving as ``A sin(2 pi f t)``.

    Args:
        model: the walker model (:func:`mjbridge.walkers.get`).
        scenario: supplies the walker settings (``scenario.walker``), the seed and the run
            length (``run.duration``, ``run.timestep``).
        frequency: deck frequency f [cycles per time unit].
        amplitude: deck amplitude A [l0].
        method: ``simulation`` (the model's runs, :data:`SIMULATED_DAMPING`) or
            ``closed-form`` (where the model has one).
    """
    if method not in METHODS_DAMPING:
        raise ScenarioError(f"method must be one of {', '.join(METHODS_DAMPING)}")
    if method == "closed-form":
        return model.closed_form_damping(scenario, frequency, amplitude)
    if model.name not in SIMULATED_DAMPING:
        raise ScenarioError(f"walker model {model.name!r} has no damping by simulation")
    return SIMULATED_DAMPING[model.name](model, scenario, frequency, amplitude)


def multipliers(model: WalkerModel, scenario, bridge, n: float, phases: str) -> np.ndarray:
    """Floquet multipliers of ``n`` identical walkers of ``model`` coupled to ``bridge``,
    largest modulus first: the biped's section map (run on its engine), else the model's own
    map (:meth:`~mjbridge.walkers.base.WalkerModel.map_multipliers`).

    Args:
        phases: ``splay`` (footfalls evenly spread over the step period) or ``in-step``.
    """
    if model.name == "biped":
        return _biped_multipliers(scenario, bridge, n, phases)
    return model.map_multipliers(scenario, bridge, n, phases)


# --------------------------------------------------------------------------- the biped
def _biped_damping(model, scenario, frequency, amplitude) -> Damping:
    """The biped on a treadmill moving as ``A sin(2 pi f t)``, its force projected on the
    treadmill's velocity and acceleration over the final ``STEADY_WINDOW`` of the run.

    Error: the change of c when the window is halved, ``|c(W) - c(W/2)|`` (a steady, long
    enough run gives the same c over both; a transient or a window cut mid-period does not).
    """
    sc = scenario.with_updates({"surface.kind": "treadmill",
                                "surface.treadmill.amplitude": float(amplitude),
                                "surface.treadmill.frequency": float(frequency)})
    r = simulate(sc)
    if r.fell:
        return Damping(math.nan, math.nan, math.nan, "simulation",
                       {"fell": True, "fall_time": r.falls[0].time})
    c = equivalent_coefficients(r)  # a body model's: its momentum's rate
    half = equivalent_coefficients(r, window=0.5 * STEADY_WINDOW)
    return Damping(c["damping"], c["mass"], abs(c["damping"] - half["damping"]),
                   "simulation", {"fell": False, "duration": sc.run.duration,
                                  "window": STEADY_WINDOW})


def _biped_multipliers(scenario, bridge, n, phases) -> np.ndarray:
    """In step: the P = 1 step map on the bridge with all ``n`` pedestrians in one biped."""
    if phases != "in-step":
        raise ScenarioError("the biped's Floquet map is the P = 1 map (all walkers in "
                            "step): use --phases in-step")
    sc = scenario.replace(surface=SurfaceParams(kind="bridge", bridge=bridge),
                          crowd=CrowdParams(pedestrians=float(n), groups=1))
    mult = floquet(sc).multipliers
    return mult[np.argsort(-np.abs(mult), kind="stable")]


# --------------------------------------------------------------------------- hof, hof-timing
def _hof_damping(model, scenario, frequency, amplitude) -> Damping:
    """Damping and added mass per walker on a deck moving as ``A sin(2 pi f t)``, simulated.

    The crowd (``crowd.pedestrians`` walkers, random phases) on a treadmill for
    ``run.duration`` (the analytic engine's deck run), the total force projected
    (:func:`mjbridge.analysis.treadmill.project_force`) and divided by N, the first
    ``SETTLE`` steps left out. Its error estimate: the force's components at other
    frequencies nu (the gait's odd harmonics of f_p, of amplitude G_j per walker, and the
    deck-driven sidebands W + 2 pi k / tau) add to ``<F Xdot>`` over a window T at most
    ``|F_nu| A W (1/|nu - W| + 1/(nu + W))``; over ``<Xdot^2> = A^2 W^2 T / 2`` that is
    ``2 |F_nu| (1/|nu - W| + 1/(nu + W)) / (A W T)`` per walker, and N walkers with
    independent phases reduce their mean by sqrt(N). The sum over the first 8 harmonics,
    plus the trapezoid rule's error across the force jumps at footfalls, is ``error``. It
    is derived for the linear model (``hof``); for ``hof-timing`` it is the same estimate
    of the same terms (its timing law makes c depend on A as well).
    """
    check_deck_motion(frequency, amplitude)
    p = scenario.walker.params
    tau = 0.5 / p.lateral_frequency
    w = 2.0 * math.pi * frequency
    n = max(1, int(round(scenario.crowd.pedestrians)))
    sc = scenario.with_updates({"surface.kind": "treadmill",
                                "surface.treadmill.amplitude": float(amplitude),
                                "surface.treadmill.frequency": float(frequency),
                                "surface.treadmill.phase": 0.0,
                                "crowd.pedestrians": float(n), "crowd.groups": n,
                                "walker.phases": "random"})
    h = sc.run.timestep
    run, crowd, _ = runner(model, "analytic").deck_run(model, sc, store_states=False,
                                                       sample_interval=h)
    t0 = min(SETTLE * tau, 0.5 * sc.run.duration)
    sel = run.t >= t0
    t = run.t[sel]
    vel = amplitude * w * np.cos(w * t)
    acc = -amplitude * w * w * np.sin(w * t)
    c, m_add = project_force(t, run.force[sel], vel, acc)
    span = t[-1] - t[0]
    err = _hof_error(crowd, tau, w, amplitude, span, p.velocity == "absolute", h)
    return Damping(c / n, m_add / n, err, "simulation",
                   {"walkers": n, "window": float(span), "velocity": p.velocity,
                    "footsteps": int(run.footsteps.shape[0])})


def _hof_error(crowd, tau, w, amplitude, span, absolute, h) -> float:
    """The error bound of the simulated damping per walker (see :func:`_hof_damping`)."""
    m = float(crowd.mass.mean())
    omega = math.sqrt(1.0 / float(crowd.length.mean()))
    b = float(crowd.margin.mean())
    total = 0.0
    harm = 8
    for j, g in enumerate(gait_harmonics(omega, tau, b, harm)):
        nu = math.pi * (2 * j + 1) / tau
        total += m * g * (1.0 / max(abs(nu - w), 1e-300) + 1.0 / (nu + w))
    side = response(omega, tau, w / (2.0 * math.pi), absolute, harmonics=harm)
    for k, f in zip(range(-harm, harm + 1), side, strict=True):
        if k == 0:
            continue
        nu = abs(w + 2.0 * math.pi * k / tau)
        total += m * abs(f) * amplitude * (1.0 / max(abs(nu - w), 1e-300) + 1.0 / (nu + w))
    # the trapezoid rule across each footfall's force jump 2 m omega^2 p (one per tau,
    # random signs): at most |jump| A W h / 2 each, sqrt(T / tau) of them per walker
    jump = 2.0 * m * omega * omega * half_width(omega, tau, b)
    total += 0.5 * jump * h * math.sqrt(span / tau)
    return 2.0 * total / (amplitude * w * span) / math.sqrt(crowd.mass.size)


# --------------------------------------------------------------------------- phase
def _phase_damping(model, scenario, frequency, amplitude) -> Damping:
    """Damping and added mass per walker on a deck moving as ``A sin(2 pi f t)``, simulated.

    ``damping_walkers`` walkers drawn from the scenario's generator on the treadmill for
    ``run.duration`` (the analytic engine's deck run); their total force is projected
    (:func:`mjbridge.analysis.treadmill.project_force`) over the whole deck periods of the
    second half of the run (the first half lets the walkers lock). ``error`` estimates the
    run-length error from the phase equation: over a window T_w a drifting walker's mean of
    cos psi misses its long-run mean 0 by at most ln((|nu| + kappa) / (|nu| - kappa)) /
    (kappa T_w) (cos psi dt = -d ln|nu - kappa sin psi| / kappa), its mean of sin psi by at
    most 2 pi / (kappa T_w) (psi leads or lags its mean drift by less than a turn); a locking
    walker's transient |phi - phi*| <= pi exp(-lambda t) (lambda = sqrt(kappa^2 - nu^2))
    adds at most pi exp(-lambda t_s) / (lambda T_w) after the settling time t_s; each is
    capped at 2 (|sin| <= 1). The walkers' random initial phases add them in quadrature:
    error = G / (A omega N) sqrt(sum e_i^2), with e_i weighted by |sin alpha| and |cos
    alpha| for the cos psi and sin psi parts. ``details`` also hold the closed form at the
    drawn walkers' frequencies (``closed_form_drawn``, the same walkers without the
    run-length error) and the sampling error of the drawn population about the population
    mean (``sampling_error``).
    """
    params = scenario.walker.params
    omega, amplitude = check_phase_motion(frequency, amplitude)
    sc = scenario.with_updates({"surface.kind": "treadmill",
                                "surface.treadmill.amplitude": amplitude,
                                "surface.treadmill.frequency": float(frequency),
                                "surface.treadmill.phase": 0.0})
    n = params.damping_walkers
    run, omega_i, _ = runner(model, "analytic").deck_run(sc, params, n, 1.0, store_states=False)
    period = 1.0 / float(frequency)
    t_end = run.t[-1]
    cycles = math.floor(0.5 * t_end / period)
    if cycles < 1:
        raise ScenarioError(f"run.duration {sc.run.duration:g} is shorter than two deck "
                            f"periods ({2 * period:g}): no window to project the force on")
    t_w = cycles * period
    t_s = t_end - t_w
    sel = run.t >= t_s - 1e-9
    t = run.t[sel]
    vel = amplitude * omega * np.cos(omega * t)
    acc = -amplitude * omega**2 * np.sin(omega * t)
    c, m = project_force(t, run.force[sel], vel, acc)
    c, m = c / n, m / n
    # run-length error estimate (docstring)
    kappa = params.coupling * amplitude
    nu = omega_i - omega
    gap = np.sqrt(np.abs(nu * nu - kappa * kappa))
    drifting = np.abs(nu) > kappa
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        # ln((|nu| + kappa) / (|nu| - kappa)) = 2 ln((|nu| + kappa) / gap)
        e_cos = 2.0 * np.log((np.abs(nu) + kappa) / gap) / (kappa * t_w)
        e_drift = (abs(math.sin(params.alpha)) * e_cos
                   + abs(math.cos(params.alpha)) * 2.0 * math.pi / (kappa * t_w))
        e_lock = math.pi * np.exp(-gap * t_s) / (gap * t_w)
    e = np.minimum(np.where(drifting, e_drift, e_lock), 2.0)
    e = np.where(np.isfinite(e), e, 2.0)
    g = params.force
    error = g / (amplitude * omega * n) * float(np.sqrt(np.sum(e * e)))
    sp, cp = relative_phase_means(nu, kappa, params.alpha)
    c_i = -g * sp / (amplitude * omega)
    return Damping(float(c), float(m), error, "simulation", {
        "amplitude": amplitude, "frequency": float(frequency), "walkers": n,
        "window": float(t_w), "settle": float(t_s),
        "closed_form_drawn": float(c_i.mean()),
        "added_mass_closed_form_drawn": float((g * cp / (amplitude * omega**2)).mean()),
        "sampling_error": float(c_i.std(ddof=1) / math.sqrt(n)) if n > 1 else math.nan})


# one damping by simulation per walker model (its runs on its engines)
SIMULATED_DAMPING = {"biped": _biped_damping, "hof": _hof_damping, "hof-timing": _hof_damping,
                     "phase": _phase_damping}

"""Phase oscillators of Strogatz, Abrams, McRobie, Eckhardt & Ott (2005) as a walker model.

Source: S. H. Strogatz, D. M. Abrams, A. McRobie, B. Eckhardt & E. Ott, "Crowd synchrony on the
Millennium Bridge", Nature 438 (2005) 43-44, and its Supplementary Information (SI).

Model (SI units in the source; mjbridge's units inside, see :class:`PhaseParams`):

    M Xddot + B Xdot + K X = G sum_i w_i sin Theta_i                        (deck)
    Thetadot_i = Omega_i + C A sin(Psi - Theta_i + alpha)                   (walker i)

with the deck's amplitude A and phase Psi defined by X = A sin Psi, Xdot = A Omega cos Psi,
Omega = sqrt(K/M), so that ``A sin(Psi - Theta + alpha) = X cos(alpha - Theta) + (Xdot/Omega)
sin(alpha - Theta)`` (smooth; no arctangent is taken). Theta_i is walker i's *lateral* phase: one
cycle per stride (two footfalls), Omega_i ~ 2 pi x 1 Hz. ``w_i`` is the number of pedestrians
an oscillator stands for (N/P for the scenario's P groups, the source's P = N; 1 for individual
walkers, who join and leave the deck by the scenario's schedule). A walker
is not a mechanical body: it has no balance, cannot fall and adds no mass to the deck. On a
treadmill (prescribed X = a sin(omega t + phase)) A = a, Psi = omega t + phase and Omega in the
definition of A is the treadmill's omega; on the ground A = 0 and every walker keeps Omega_i.
On a span A and Psi are the deck's sway at the walker's place, X(y_i) and its sway rate
sum_k phi_k(y_i) qdot_k: the convective part of the rate along a crossing walker's path
(:mod:`mjbridge.analytic.deck`, C = v sum_k phi_k' q_k) is the sway's amplitude changing along
the shape, not the deck's oscillation, so the phase the walker locks to leaves it out.

Averaged theory (derived here; the source states the result). With the deck lightly damped
(B/M << Omega) and weakly forced, write X = A sin Psi, Xdot = A Omega cos Psi, Psi = Omega t + p
and average over the fast phase (variation of constants):

    Adot = -(B / 2M) A + (G / (2 M Omega)) sum_i w_i sin(Theta_i - Psi).

A walker's phase relative to the deck, phi = Theta - Psi, obeys phidot = nu + C A sin(alpha -
phi) with detuning nu = Omega_i - Omega. With psi = phi - alpha, psidot = nu - kappa sin psi
(kappa = C A): a walker with |nu| <= kappa locks at sin psi = nu / kappa, cos psi = +sqrt(1 -
nu^2/kappa^2) (the stable root); one with |nu| > kappa drifts with mean rate sgn(nu) sqrt(nu^2 -
kappa^2), and over its drift <cos psi> = 0, <sin psi> = (nu - sgn(nu) sqrt(nu^2 - kappa^2)) /
kappa. Then <sin phi> = <sin psi> cos alpha + <cos psi> sin alpha. For alpha = pi/2 the drifting
walkers add nothing to Adot and the locked ones add sqrt(1 - nu^2/kappa^2) each. For N walkers
with frequency density P (per rad/s) and kappa small against its width,

    sum_i sin(Theta_i - Psi) = N int_{-kappa}^{kappa} P(Omega + nu) sqrt(1 - nu^2/kappa^2) dnu
                             = N P(Omega) kappa pi/2 + O(kappa^3),

so Adot = A [-(B/2M) + pi G C N P(Omega) / (4 M Omega)] and the incoherent state loses
stability at

    N_c = 2 B Omega / (pi G C P(Omega))    (= 4 zeta K / (pi G C P(Omega)), zeta = B/(2 M Omega)).

Dimensions: [B Omega] = kg s^-2; [G C P] = N m^-1 s^-1 s = kg s^-2; N_c is a pure number.
Written without the factor Omega (N_c = 2B / (pi G C P), as it is often transcribed) it has the
unit of a time: with the Millennium values that form gives 23, the consistent one 149.
For any alpha and any deck frequency, the same average gives the small-amplitude damping per walker
``c0 = -(G C / Omega) [sin(alpha) (pi/2) P(Omega) + cos(alpha) (1/2) PV int P(Omega + nu)/nu
dnu]`` and N_c = B / (-c0) (:func:`critical_crowd`); the principal value vanishes when P is
symmetric about the deck frequency.

Damping per walker (the interface's c and m_add): on a deck moving as X = A sin(omega t), a walker
at relative phase phi exerts G sin(omega t + phi), so ``c = -G <sin phi> / (A omega)`` and
``m_add = G <cos phi> / (A omega^2)`` with <cos phi> = <cos psi> cos alpha - <sin psi> sin alpha;
the population mean integrates these over the normal distribution of Omega_i
(:func:`damping_closed_form`). At small amplitude c tends to c0 above (independent of A); it falls
like 1/A once the locking band C A is wide against the frequency spread.

Steady state above onset (the source's amplitude and order parameter against N): harmonic
balance of the deck under the walkers' mean force, ``B + N c(A, omega) = 0`` and ``omega^2 = K /
(M + N m_add(A, omega))`` (:func:`steady_state`); the order parameter of the lateral phases is
then R = |E<exp(i phi)>| = (A omega / G) sqrt(c^2 + m_add^2 omega^2) = B omega A / (G N) when
m_add = 0 (alpha = pi/2, frequencies symmetric about the deck's).

Ambiguities of the source and the choices made here:

* The mean of the walkers' frequency distribution: the source draws Omega_i from a normal
  distribution centred on the Millennium Bridge's sqrt(K/M) and evaluates P at the deck's
  frequency in N_c, i.e. the crowd's distribution is a property of the walkers and the deck's
  frequency moves relative to it. Here the mean is *fixed* at the Millennium value 6.47 rad/s
  (``frequency_mean``; change it to centre the crowd elsewhere); it does not follow the deck of a
  scenario, so a damping curve against deck frequency has its resonance where the walkers are.
* Which walkers: the SI's Omega_i are non-identical (s.d. 0.63 rad/s); ``frequency_sd = 0`` gives
  identical walkers (every Omega_i = ``frequency_mean``); their N_c is 0 when the deck is tuned to
  them (every walker locks at any amplitude) and set by the drift term otherwise (none for
  alpha = pi/2: no small-amplitude instability, N_c infinite).
* Initial phases: uniformly random (the incoherent state), drawn after the frequencies from the
  scenario's generator.
* The source's printed form of N_c and its numerical prediction were not available to check
  against; N_c above is derived from the equations and values as stated. The source compares
  its prediction with Arup's crowd test (stable at 156 walkers, large motion with about 10 more,
  ~160); the values above give N_c = 149.1
  (:func:`mjbridge.analysis.phase_onset.reproduce_source` sets the numbers side by side).
  The Omega-free form gives 23 with them, far from any observation, which supports the factor
  Omega.

Floquet multipliers (:meth:`Phase.map_multipliers`): neither arrangement gives a critical crowd,
so the interface's error is raised and N_c comes from the damping (averaged theory) or from
simulation. In step (identical walkers at one phase, tuned to the deck) their coherent force
drives the deck at resonance for any N: the deck at rest is no orbit, and the synchronous orbit
(phi = pi/2, A = N G / (B Omega)) exists for every N, so its multipliers mark no threshold. In
splay the incoherent state has no amplitude or phase to linearise about (A = 0 leaves Psi
undefined), and a phase oscillator has no footfall map to take a section of.

How a run (:mod:`mjbridge.analytic.phase`) maps onto the common Result (the lateral models'
layout, :mod:`mjbridge.analytic.deck`):
each oscillator is one walker column. A walker advances one stride (two steps) per lateral cycle,
so its forward position is body y = d Theta / pi (d: the scenario's step length, biped.speed /
biped.step_frequency; Theta unwrapped) and ydot = d Thetadot / pi, with its stance foot at y = 0
on its walking line (no footfalls are recorded: the model has none). Then
:func:`mjbridge.analysis.measures.phases` (2 pi (y - yf) / d) is the step phase 2 Theta and
:func:`~mjbridge.analysis.measures.order_parameter` the step-phase |<exp(2 i Theta)>|, while
:func:`~mjbridge.analysis.measures.lateral_phases` is Theta itself and
:func:`~mjbridge.analysis.measures.lateral_order_parameter` (summary key
``lateral_order_parameter``) the source's R = |<exp(i Theta)>|. Body x = X + line_x (a walker
rides the deck; it has no sway of its own), step_frequencies = Omega_i / pi, masses = N/P
pedestrian masses (they add nothing to the deck's M).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from scipy import integrate, optimize, special

from mjbridge import units
from mjbridge.checks import finite as _finite
from mjbridge.checks import integer as _integer
from mjbridge.checks import non_negative as _non_negative
from mjbridge.checks import positive as _positive
from mjbridge.checks import set_field as _set
from mjbridge.errors import ScenarioError
from mjbridge.walkers.base import (
    EVENT_SIG,
    FORCE_SIG,
    RATES_SIG,
    SHIFT_SIG,
    Damping,
    Kernels,
    Parameter,
    WalkerModel,
)

SOURCE = ("S. H. Strogatz, D. M. Abrams, A. McRobie, B. Eckhardt & E. Ott, Crowd synchrony on the "
          "Millennium Bridge, Nature 438 (2005) 43-44, and its Supplementary Information")
_SI = "Strogatz et al. 2005, SI"

# The source's values (SI), converted below.
FORCE_N = 30.0  # G, lateral force amplitude of one walker [N] (Strogatz et al. 2005, SI)
COUPLING_PER_M_S = 16.0  # C, sensitivity of a walker's phase to the deck [m^-1 s^-1] (SI)
ALPHA_RAD = math.pi / 2.0  # alpha, phase lag of the response [rad] (SI)
FREQUENCY_SD_RAD_S = 0.63  # s.d. of the walkers' lateral frequencies Omega_i [rad/s] (SI)
# Mean of Omega_i: the Millennium Bridge's sqrt(K/M) (SI: "centred on the bridge frequency"),
# 6.470 rad/s = 1.03 Hz, from the deck values in mjbridge.units (the source's).
FREQUENCY_MEAN_RAD_S = math.sqrt(units.BRIDGE_STIFFNESS_N_M / units.BRIDGE_MASS_KG)
# The source's crowd test anchor (Dallard et al. 2001, quoted by Strogatz et al. 2005): the deck
# stayed still with 156 walkers and swayed with about 10 more.
ARUP_ONSET = 160.0


def _coupling_to_si(c: float) -> float:
    """C [1/(l0 time unit)] -> [1/(m s)]: C A is an angular frequency."""
    return units.to_si(c, "angular_frequency") / units.unit("length")


def _coupling_from_si(c_si: float) -> float:
    return units.from_si(c_si * units.unit("length"), "angular_frequency")


@dataclass(frozen=True)
class PhaseParams:
    """Settings of the phase-oscillator walkers (scenario ``[walker]`` with ``model = "phase"``).

    Attributes:
        force: G, amplitude of one walker's lateral force [m_h g]; 30 N -> 0.0437 (SI).
        coupling: C, the deck's pull on a walker's phase per unit deck amplitude
            [1/(l0 time unit)]; 16 m^-1 s^-1 -> 5.11 (SI).
        alpha: phase lag of the walkers' response [rad]; pi/2 (SI).
        frequency_mean: mean of the lateral frequencies Omega_i [rad per time unit]; fixed at the
            Millennium Bridge's sqrt(K/M) = 6.470 rad/s -> 2.066 (SI); it does not follow the
            scenario's deck.
        frequency_sd: s.d. of Omega_i [rad per time unit]; 0.63 rad/s -> 0.201 (SI); 0 gives
            identical walkers.
        damping_walkers: walkers drawn (seeded) for a damping estimate by simulation [count].
    """

    force: float = units.from_si(FORCE_N, "force")
    coupling: float = _coupling_from_si(COUPLING_PER_M_S)
    alpha: float = ALPHA_RAD
    frequency_mean: float = units.from_si(FREQUENCY_MEAN_RAD_S, "angular_frequency")
    frequency_sd: float = units.from_si(FREQUENCY_SD_RAD_S, "angular_frequency")
    damping_walkers: int = 1000

    def __post_init__(self):
        _set(self, "force", _non_negative("walker.force", self.force))
        _set(self, "coupling", _non_negative("walker.coupling", self.coupling))
        _set(self, "alpha", _finite("walker.alpha", self.alpha))
        _set(self, "frequency_mean", _positive("walker.frequency_mean", self.frequency_mean))
        _set(self, "frequency_sd", _non_negative("walker.frequency_sd", self.frequency_sd))
        _set(self, "damping_walkers", _integer("walker.damping_walkers", self.damping_walkers, 1))
        if self.damping_walkers > 10**6:
            raise ScenarioError(f"walker.damping_walkers {self.damping_walkers} is more than 1e6 "
                                "(the crowd limit)")


def draw_walkers(params: PhaseParams, n: int, rng: np.random.Generator):
    """``(omega, theta0)``: n lateral frequencies [rad/time unit] and initial phases [rad].

    Frequencies first (normal, ``frequency_mean`` and ``frequency_sd``; all equal when the s.d. is
    0), then phases uniform on [0, 2 pi), both from ``rng`` (the scenario's generator).
    """
    if params.frequency_sd > 0.0:
        omega = rng.normal(params.frequency_mean, params.frequency_sd, n)
    else:
        omega = np.full(n, params.frequency_mean)
    theta = rng.uniform(0.0, 2.0 * math.pi, n)
    return omega, theta


# --------------------------------------------------------------------------- averaged theory
def relative_phase_means(nu, kappa: float, alpha: float):
    """Time means ``(<sin phi>, <cos phi>)`` of walkers' phases relative to a deck at amplitude
    A, kappa = C A, detunings nu = Omega_i - omega (arrays), in the steady state (locked or
    drifting; see the module docstring)."""
    nu = np.asarray(nu, dtype=float)
    if kappa <= 0.0:
        sin_psi = np.zeros_like(nu)
        cos_psi = np.zeros_like(nu)
    else:
        r = nu / kappa
        locked = np.abs(r) <= 1.0
        root = np.sqrt(np.abs(1.0 - r * r))
        sin_psi = np.where(locked, r, r - np.sign(r) * root)
        cos_psi = np.where(locked, root, 0.0)
    ca, sa = math.cos(alpha), math.sin(alpha)
    return sin_psi * ca + cos_psi * sa, cos_psi * ca - sin_psi * sa


def mean_relative_phase(params: PhaseParams, omega: float, kappa: float) -> tuple[float, float]:
    """Population means ``(E<sin phi>, E<cos phi>)`` over Omega_i ~ N(frequency_mean,
    frequency_sd) at deck frequency omega and locking half-width kappa = C A > 0.

    Quadrature in variables that make the integrands smooth: nu = kappa sin t over the locked
    band (sin psi = sin t, cos psi = cos t) and nu = +-kappa cosh u outside it (<sin psi> =
    +-exp(-u), <cos psi> = 0), so neither the square-root edges nor the 1/nu tail of nearly
    unlocked walkers at small kappa reach the integrator.
    """
    m, s = params.frequency_mean - omega, params.frequency_sd
    if s == 0.0:
        sp, cp = relative_phase_means(np.array([m]), kappa, params.alpha)
        return float(sp[0]), float(cp[0])
    norm = 1.0 / (s * math.sqrt(2.0 * math.pi))

    def p(nu):
        return norm * math.exp(-0.5 * ((nu - m) / s) ** 2)

    opts = {"epsabs": 1e-14, "epsrel": 1e-11, "limit": 400}
    h = 0.5 * math.pi
    sin_psi = integrate.quad(lambda t: p(kappa * math.sin(t)) * math.sin(t) * kappa
                             * math.cos(t), -h, h, **opts)[0]
    cos_psi = integrate.quad(lambda t: p(kappa * math.sin(t)) * kappa * math.cos(t) ** 2,
                             -h, h, **opts)[0]
    far = (abs(m) + 12.0 * s) / kappa
    if far > 1.0:
        top = math.acosh(far)
        cuts = [0.0, top]
        if abs(m) > kappa:
            cuts.insert(1, math.acosh(abs(m) / kappa))
        for a, b in zip(cuts[:-1], cuts[1:], strict=True):
            sin_psi += integrate.quad(
                lambda u: (p(kappa * math.cosh(u)) - p(-kappa * math.cosh(u)))
                * math.exp(-u) * kappa * math.sinh(u), a, b, **opts)[0]
    ca, sa = math.cos(params.alpha), math.sin(params.alpha)
    return sin_psi * ca + cos_psi * sa, cos_psi * ca - sin_psi * sa


def mean_force_coefficients(params: PhaseParams, omega: float, amplitude: float):
    """Population-mean damping and added mass per walker on a deck X = A sin(omega t).

    Returns:
        ``(c, m_add)`` [m_h / time unit, m_h] from the averaged theory (module docstring).
    """
    if amplitude <= 0.0:
        raise ValueError("the damping of the phase model needs a deck amplitude > 0")
    s, c = mean_relative_phase(params, omega, params.coupling * amplitude)
    return -params.force * s / (amplitude * omega), params.force * c / (amplitude * omega**2)


def small_amplitude_damping(params: PhaseParams, omega: float) -> float:
    """c0 = lim_{A->0} c [m_h / time unit] per walker at deck frequency omega (module docstring).

    -inf for identical walkers tuned to the deck (each locks at any amplitude).
    """
    g, cc, a = params.force, params.coupling, params.alpha
    m, s = params.frequency_mean - omega, params.frequency_sd
    if s == 0.0:
        if abs(m) <= 1e-12 * omega:  # tuned (to rounding: the default mean is the deck's)
            return -math.inf if math.sin(a) > 0 else math.inf
        drift = math.cos(a) if abs(math.cos(a)) > 1e-12 else 0.0  # cos(pi/2) is 6e-17
        return -g * cc * drift / (2.0 * omega * m)  # drifting: <sin psi> -> kappa/(2 nu)
    density = math.exp(-0.5 * (m / s) ** 2) / (s * math.sqrt(2.0 * math.pi))
    hilbert = math.sqrt(2.0) / s * special.dawsn(m / (s * math.sqrt(2.0)))  # PV int p(nu)/nu
    return -(g * cc / omega) * (math.sin(a) * 0.5 * math.pi * density
                                + math.cos(a) * 0.5 * hilbert)


def critical_crowd(params: PhaseParams, bridge) -> float:
    """N_c = B / (-c0(Omega)) on ``bridge`` (Omega = sqrt(K/M)); inf if the walkers damp it.

    For alpha = pi/2 and frequencies centred on the deck this is 2 B Omega / (pi G C P(Omega)).
    """
    c0 = small_amplitude_damping(params, math.sqrt(bridge.stiffness / bridge.mass))
    if c0 >= 0.0:
        return math.inf
    return float(bridge.damping / -c0)


def steady_state(params: PhaseParams, bridge, n: float, *, frequencies=None,
                 iterations: int = 50) -> dict:
    """Steady amplitude, frequency and order parameter of ``n`` walkers on ``bridge`` (averaged
    theory, harmonic balance; module docstring).

    Args:
        frequencies: None for the population (Omega_i ~ the normal distribution of
            ``params``), or the drawn walkers' Omega_i (each standing for n / len(frequencies)
            walkers): the same balance summed over them, without the sampling error.

    Returns:
        ``{"amplitude", "omega", "order_parameter", "locked_fraction"}`` [l0, rad/time unit, 1,
        1]; the largest stable root of the balance, amplitude 0 (and the incoherent R = 0)
        when there is none.
    """
    omega = math.sqrt(bridge.stiffness / bridge.mass)
    g = params.force
    rest = {"amplitude": 0.0, "omega": omega, "order_parameter": 0.0, "locked_fraction": 0.0}

    def coefficients(w, a):
        if frequencies is None:
            return mean_force_coefficients(params, w, a)
        sp, cp = relative_phase_means(np.asarray(frequencies) - w, params.coupling * a,
                                      params.alpha)
        return -g * float(sp.mean()) / (a * w), g * float(cp.mean()) / (a * w * w)

    if frequencies is None and n <= critical_crowd(params, bridge):
        return rest
    amp = 0.0
    for _ in range(iterations):
        # all walkers locked bound the force: n G >= B A omega, so every root lies below a_hi
        a_hi = 1.01 * n * g / (bridge.damping * omega) if bridge.damping > 0 else 1e3

        def balance(a, w=omega):
            return bridge.damping + n * coefficients(w, a)[0]

        grid = a_hi * np.geomspace(1.0, 1e-9, 400)
        below = [k for k, a in enumerate(grid) if balance(a) < 0.0]
        if not below:
            return rest
        k = below[0]  # the largest amplitude where the walkers out-feed the deck's damping
        amp = optimize.brentq(balance, grid[k], grid[k - 1], xtol=1e-14, rtol=1e-12)
        m_add = coefficients(omega, amp)[1]
        new = math.sqrt(bridge.stiffness / (bridge.mass + n * m_add))
        if abs(new - omega) < 1e-13 * omega:
            omega = new
            break
        omega = new
    c, m_add = coefficients(omega, amp)
    r = amp * omega / g * math.hypot(c, m_add * omega)
    kappa = params.coupling * amp
    m, s = params.frequency_mean - omega, params.frequency_sd
    if frequencies is not None:
        locked = float(np.mean(np.abs(np.asarray(frequencies) - omega) <= kappa))
    elif s > 0.0:
        locked = 0.5 * (special.erf((kappa - m) / (s * math.sqrt(2.0)))
                        - special.erf((-kappa - m) / (s * math.sqrt(2.0))))
    else:
        locked = float(abs(m) <= kappa)
    return {"amplitude": float(amp), "omega": float(omega), "order_parameter": float(r),
            "locked_fraction": float(locked)}


def incoherent_rms(params: PhaseParams, bridge, n: float) -> float:
    """RMS deck displacement below onset driven by the walkers' incoherent force [l0].

    Random phases make G sum sin Theta_i a noise of two-sided spectral density
    n G^2 P(omega) / 4 (per rad/time unit); through a lightly damped deck (B/M << frequency
    spread) whose effective damping the entraining walkers reduce to B (1 - n/N_c), the variance
    is pi n G^2 P(Omega) / (4 K B (1 - n/N_c)). inf at or above N_c.
    """
    n_c = critical_crowd(params, bridge)
    if n >= n_c or params.frequency_sd == 0.0:
        return math.inf
    omega = math.sqrt(bridge.stiffness / bridge.mass)
    m, s = params.frequency_mean - omega, params.frequency_sd
    density = math.exp(-0.5 * (m / s) ** 2) / (s * math.sqrt(2.0 * math.pi))
    var = (math.pi * n * params.force**2 * density
           / (4.0 * bridge.stiffness * bridge.damping * (1.0 - n / n_c)))
    return math.sqrt(var)


# --------------------------------------------------------------------------- state and laws
# Walker state row: (Theta, on deck 0/1). Parameter row: (Omega_i, C, alpha, G w_i, Omega_deck,
# arrival, departure, freeze), where Omega_deck defines the deck's amplitude and phase
# (sqrt(K/M), the treadmill's omega, or 1 on the ground where X = Xdot = 0). A walker off the
# deck neither forces it nor feels it (its phase runs at Omega_i); arrival and departure are its
# two scheduled events. With freeze (a span's crossers) a walker off the deck is not simulated:
# it starts at its arrival at the phase Theta_0 + Omega_i t it has reached then (exact: the rate
# is constant off the deck) and stops at its departure.
S_THETA, S_ON = range(2)
P_OMEGA, P_COUPLING, P_ALPHA, P_FORCE, P_DECK, P_ARRIVE, P_DEPART, P_FREEZE = range(8)
N_PARAMS = 8


@numba.njit(FORCE_SIG, cache=True)
def _force(w, p):
    return p[P_FORCE] * w[S_ON] * math.sin(w[S_THETA])


@numba.njit(RATES_SIG, cache=True)
def _rates(w, p, d, dw):
    lag = p[P_ALPHA] - w[S_THETA]  # C A sin(Psi - Theta + alpha): X = A sin Psi, Xdot/W = A cos Psi
    live = 0.0 if p[P_FREEZE] != 0.0 and w[S_ON] == 0.0 else 1.0
    dw[S_THETA] = live * (p[P_OMEGA] + w[S_ON] * p[P_COUPLING] * (
        d[1] * math.cos(lag) + d[2] / p[P_DECK] * math.sin(lag)))
    dw[S_ON] = 0.0


@numba.njit(EVENT_SIG, cache=True)
def _event(w, p, d, rec):
    """Arrival (steps on, next event its departure) or departure (steps off); no footfalls."""
    if w[S_ON] == 0.0 and d[0] < p[P_DEPART]:
        w[S_ON] = 1.0
        return p[P_DEPART]
    w[S_ON] = 0.0
    return math.inf


@numba.njit(SHIFT_SIG, cache=True)
def _shift(w, p, dx, dv):
    """The deck moved more than the integration saw: the phase is absolute (the deck enters
    only its rate), so nothing changes."""


KERNELS = Kernels(force=_force, rates=_rates, event=_event, shift=_shift)


def deck_frequency(scenario) -> float:
    """Omega in X = A sin Psi, Xdot = A Omega cos Psi [rad per time unit] for the surface."""
    s = scenario.surface
    if s.kind == "bridge":
        return math.sqrt(s.bridge.stiffness / s.bridge.mass) if s.bridge.stiffness > 0 else 1.0
    if s.kind == "treadmill":
        return s.treadmill.angular_frequency
    if s.kind == "span":  # the walkers' phase against the lowest mode's
        return s.span.span().modes[0].omega
    return 1.0


def _check(scenario) -> None:
    if scenario.surface.kind == "bridge" and scenario.surface.bridge.stiffness <= 0.0:
        raise ScenarioError("the phase model needs a bridge with stiffness > 0 (its amplitude "
                            "and phase are defined by the deck's natural frequency)")


def phase_rates(run, p: np.ndarray) -> np.ndarray:
    """(S, N) Thetadot at the samples of ``run`` (the rates of :func:`_rates`)."""
    theta, on = run.states[:, :, S_THETA], run.states[:, :, S_ON]
    lag = p[None, :, P_ALPHA] - theta
    a = (run.x[:, None] * np.cos(lag) + run.v[:, None] / p[None, :, P_DECK] * np.sin(lag))
    return p[None, :, P_OMEGA] + on * p[None, :, P_COUPLING] * a


def quantile_frequencies(params: PhaseParams, n: int) -> np.ndarray:
    """(n,) Omega_i at the mid-quantiles (k + 1/2)/n of the normal distribution: a crowd that
    samples P(Omega) without sampling error (the continuum limit as n grows)."""
    q = (np.arange(n) + 0.5) / n
    return params.frequency_mean + params.frequency_sd * math.sqrt(2.0) * special.erfinv(
        2.0 * q - 1.0)


class Phase(WalkerModel):
    name = "phase"
    title = "phase oscillators entrained by the deck's motion (Kuramoto-type crowd synchrony)"
    source = SOURCE
    runs = {"analytic": "mjbridge.analytic.phase"}  # the deck integrator
    phases = ()
    closed_form = True
    falls = "a phase oscillator has no balance: it cannot fall (module docstring)"
    Params = PhaseParams

    def parameters(self, params) -> list[Parameter]:
        p = params if isinstance(params, PhaseParams) else PhaseParams()
        rad_s = units.unit("angular_frequency")
        return [
            Parameter("force", p.force, "m_h g", f"{units.to_si(p.force, 'force'):.4g} N",
                      "-", _SI + " (G)"),
            Parameter("coupling", p.coupling, "1/(l0 time unit)",
                      f"{_coupling_to_si(p.coupling):.4g} 1/(m s)", "-", _SI + " (C)"),
            Parameter("alpha", p.alpha, "rad", f"{p.alpha:.4g} rad", "-", _SI),
            Parameter("frequency_mean", p.frequency_mean, "rad/time unit",
                      f"{p.frequency_mean * rad_s:.4g} rad/s", "-",
                      _SI + ": the Millennium Bridge's sqrt(K/M), fixed (not the deck's)"),
            Parameter("frequency_sd", p.frequency_sd, "rad/time unit",
                      f"{p.frequency_sd * rad_s:.4g} rad/s", "normal, mean frequency_mean",
                      _SI + " (Omega_i spread; 0: identical walkers)"),
            Parameter("damping_walkers", p.damping_walkers, "1", "-", "-",
                      "mjbridge: walkers drawn for a simulated damping estimate"),
        ]
    def closed_form_damping(self, scenario, frequency, amplitude):
        """The averaged theory's population mean (:func:`mean_force_coefficients`); by
        simulation: :func:`mjbridge.analysis.damping.damping`."""
        omega, amplitude = check_deck_motion(frequency, amplitude)
        c, m = mean_force_coefficients(scenario.walker.params, omega, amplitude)
        return Damping(c, m, 0.0, "closed-form", {"amplitude": amplitude,
                                                  "frequency": float(frequency)})

    def map_multipliers(self, scenario, bridge, n, phases):
        """No footfall map: see the module docstring (neither splay nor in-step is defined)."""
        return super().map_multipliers(scenario, bridge, n, phases)


def check_deck_motion(frequency: float, amplitude: float) -> tuple[float, float]:
    """``(omega, A)`` of a deck moving as ``A sin(2 pi f t)``; refuses f or A not > 0."""
    omega = 2.0 * math.pi * float(frequency)
    amplitude = float(amplitude)
    if not (omega > 0.0 and amplitude > 0.0 and math.isfinite(omega)
            and math.isfinite(amplitude)):
        raise ScenarioError("the phase model's damping needs a deck frequency and amplitude "
                            "> 0")
    return omega, amplitude


MODEL = Phase()

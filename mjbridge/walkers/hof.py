"""Inverted pendulum with Hof's foot placement (Macdonald 2009; Belykh et al. 2021 "Model 1").

Each walker is a linearised inverted pendulum in the lateral plane, its foot fixed on the deck
during a step (:mod:`mjbridge.analytic.deck` integrates it with the deck). In mjbridge's units
(g = 1, lengths in l0 = 1 m, time in sqrt(l0/g)), walker i with pendulum length L_i,
omega_i^2 = 1 / L_i:

- between footfalls ``yddot = omega^2 (y - u) - Xddot`` (y: lateral centre of mass relative to
  the deck, u: the stance foot, surface frame); its force on the deck
  ``F = m omega^2 (u - y)`` (m: its mass times the pedestrians it stands for). On a span y and
  u count from the deck under the walker, X(y_i(t), t), whose rates along a crossing walker's
  path carry the convective parts C, Cacc (:mod:`mjbridge.analytic.deck`): ``yddot = omega^2 (y
  - u) - Xddot - Cacc`` and, the foot planted on the deck moving with its sway Xdot,
  ``udot = -C``;
- footfalls every ``tau = 1 / (2 f_p)`` (f_p: the lateral gait frequency, half the step
  frequency); the new foot goes to Hof's extrapolated centre of mass plus a margin, on
  alternating sides: ``u = y + v / omega +- b_min`` with ``v`` the centre of mass velocity
  relative to the deck (``velocity = "relative"``, the source's choice: Macdonald's code and the
  Belykh et al. supplement place the foot from the velocity relative to the deck) or the
  absolute one, ``ydot + Xdot`` (``velocity = "absolute"``); on a span, relative to the stance
  foot ``ydot + C`` and absolute ``ydot + Xdot + C``.

A walker falls (a recorded outcome that ends the run, as for the biped) when a footfall would
put its foot further from the centre of mass than its pendulum length L: the linearised
pendulum is meaningless there (the sources' walkers never fall; they are linear and follow any
deck amplitude).

On still ground the gait is the symmetric orbit with feet at +-p, ``p = b_min / (1 -
tanh(omega tau / 2))`` (about 4.7 cm), the centre of mass crossing the midline at each footfall
with speed ``omega p tanh(omega tau / 2)``; walkers start on it at the phase given by
``phases``.

Damping (closed form, :func:`response`): the walker is linear and its timing fixed, so under
``X = A e^{i W t}`` its steady response obeys z(t + tau) = e^{i W tau} z(t) (a Floquet steady
state); within a step q = y - u solves ``q'' - omega^2 q = A W^2 e^{i W t}`` exactly (cosh, sinh
and a particular part), the footfall resets ``q = -(ydot + kappa Xdot) / omega`` (kappa = 0
relative, 1 absolute), which fixes the state at step start; the force's component at W is
``F_W = -m omega^2 <q e^{-i W t}>`` over a step, and ``F_W / A = m_add W^2 - i c W``. The gait's
own force (the +-b_min part) is at the harmonics of f_p and averages out against the deck's
velocity (except when W equals one of them), so c and m_add do not depend on b_min or A. The
sources give this long-term average in closed form too (McRobie, J. Sound Vib. 332 (2013) 2846,
for Macdonald's model; Belykh et al. 2021 SI eqs. 36-37); their text was not at hand to compare
term by term, so it is derived here afresh and checked against the simulation
(tests/test_walker_hof.py).

Floquet (:meth:`Hof.map_multipliers`): deck plus n identical walkers is linear between footfalls
(constant matrix) with a linear reset at each footfall at a fixed time, so the monodromy matrix
over one step period tau is a product of matrix exponentials and resets in the reduced state
(X, Xdot, q_i, ydot_i) (the walker's lateral drift y, u together is neutral and dropped). The
map over the gait period 2 tau is its square. ``in-step``: all footfalls together (one walker
of mass n m); ``splay``: footfalls evenly spread over tau (walker k at k tau / n; by symmetry
the map over tau / n followed by a relabelling, whose n-th power is the monodromy matrix).

Sources and their ambiguities (the choices made here):
- Belykh et al. 2021 integrate with g = 9.8 in the pendulum and 9.81 in the foot placement; one
  g (mjbridge's) here.
- Their code initialises the walker's foot at ``b_min (1 - tanh(omega tau / 2))`` where the
  symmetric orbit has ``b_min / (1 - tanh(omega tau / 2))`` (Macdonald's code uses the orbit's
  value, 4.6 cm): walkers start on the orbit here (a start off it only adds a transient).
- Their f_p has no spread (s.d. 0 in the code); the spread of m, L and b_min is theirs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from scipy.linalg import expm

from mjbridge import units
from mjbridge.errors import ScenarioError
from mjbridge.walkers.base import (
    EVENT_SIG,
    FORCE_SIG,
    PHASES,
    RATES_SIG,
    SHIFT_SIG,
    Damping,
    Kernels,
    Parameter,
    WalkerModel,
    schedule,
)

BELYKH = "Belykh et al., Nat. Commun. 12 (2021) 7223, Methods and code supplement"
MACDONALD = "Macdonald, Proc. R. Soc. A 465 (2009) 1055"
VELOCITIES = ("relative", "absolute")
ARRANGEMENTS = ("random", "in-step", "splay")

# parameter row of a walker (deck kernels); P_ARRIVE, P_DEPART: when it steps onto the deck
# and off it (0 and inf for a walker on it throughout); P_FREEZE: 1 where the walker off the
# deck is not simulated (a span's crossers: its state at arrival is its still-ground orbit's
# there, in closed form, and after departure it is gone)
(P_MASS, P_OMEGA, P_MARGIN, P_TAU, P_ABSOLUTE, P_TIMING, P_WIDTH, P_FLOOR, P_ARRIVE,
 P_DEPART, P_FREEZE) = range(11)
N_PARAMS = 11
# state row: lateral centre of mass y and its rate (relative to the surface under it), stance
# foot u, side of the next foot (+1 / -1), on the deck (1) or on still ground (0), time of its
# next footfall
W_Y, W_YDOT, W_U, W_SIDE, W_ON, W_NEXT = range(6)
N_STATE = 6


@dataclass(frozen=True)
class HofParams:
    """Settings of the ``hof`` walker (scenario ``[walker]``), mjbridge's units.

    Attributes:
        mass: mean body mass [m_h]; 76.9 kg (Belykh et al. 2021, Methods: m ~ N(76.9, 10) kg).
        mass_sd: its s.d. [m_h]; 10 kg (ibid.).
        length: mean effective pendulum length L [l0]; 1.17 m (ibid.: L ~ N(1.17, 0.092) m;
            Macdonald 2009 after Hof et al. 2007: 1.34 x leg length).
        length_sd: its s.d. [l0]; 0.092 m (ibid.).
        margin: mean margin b_min of the foot beyond the extrapolated centre of mass [l0];
            0.0157 m (ibid.: b_min ~ N(0.0157, 0.002) m; Macdonald 2009).
        margin_sd: its s.d. [l0]; 0.002 m (ibid.).
        lateral_frequency: lateral gait frequency f_p (half the step frequency) [1/time unit];
            0.9 Hz (Belykh et al. 2021; 1.04 Hz in their supplementary runs); no spread.
        velocity: ``relative`` (to the deck; the sources' choice) or ``absolute``: which
            centre of mass velocity the foot placement uses.
        identical: all walkers the mean walker (True) or each drawn from the distributions
            above with the scenario's seeded generator (False, the source's crowd).
        phases: how the walkers' first footfalls are arranged: ``random`` (uniform over the
            step, random side; seeded), ``in-step`` (all together) or ``splay`` (evenly spread
            over the step period, alternating sides).
    """

    mass: float = units.from_si(76.9, "mass")  # Belykh et al. 2021, Methods
    mass_sd: float = units.from_si(10.0, "mass")  # ibid.
    length: float = units.from_si(1.17, "length")  # ibid.; Macdonald 2009
    length_sd: float = units.from_si(0.092, "length")  # ibid.
    margin: float = units.from_si(0.0157, "length")  # ibid.; Macdonald 2009
    margin_sd: float = units.from_si(0.002, "length")  # ibid.
    lateral_frequency: float = units.from_si(0.9, "frequency")  # ibid. (1.04 Hz: supplement)
    velocity: str = "relative"
    identical: bool = False
    phases: str = "random"

    def __post_init__(self):
        _check_common(self)


def _check_common(p) -> None:
    for name in ("mass", "length", "margin", "lateral_frequency"):
        v = getattr(p, name)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                or v <= 0:
            raise ScenarioError(f"walker.{name} must be a positive number, got {v!r}")
        object.__setattr__(p, name, float(v))
    for name in ("mass_sd", "length_sd", "margin_sd"):
        v = getattr(p, name)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                or v < 0:
            raise ScenarioError(f"walker.{name} must be a non-negative number, got {v!r}")
        object.__setattr__(p, name, float(v))
    if p.velocity not in VELOCITIES:
        raise ScenarioError(f"walker.velocity must be one of {', '.join(VELOCITIES)}, "
                            f"got {p.velocity!r}")
    if not isinstance(p.identical, bool):
        raise ScenarioError(f"walker.identical must be true or false, got {p.identical!r}")
    if p.phases not in ARRANGEMENTS:
        raise ScenarioError(f"walker.phases must be one of {', '.join(ARRANGEMENTS)}, "
                            f"got {p.phases!r}")
    # a draw more than 5 s.d. below the mean must stay positive
    for name in ("mass", "length", "margin"):
        if getattr(p, name) - 5.0 * getattr(p, name + "_sd") <= 0:
            raise ScenarioError(f"walker.{name}_sd is too large for walker.{name}: draws "
                                "would reach zero")


# --------------------------------------------------------------------------- compiled kernels
@numba.njit(FORCE_SIG, cache=True)
def _force(w, p):
    om = p[P_OMEGA]
    return w[W_ON] * p[P_MASS] * om * om * (w[W_U] - w[W_Y])


@numba.njit(RATES_SIG, cache=True)
def _rates(w, p, d, dw):
    """y, u count from the deck under the walker, X(y_i(t), t): y's frame accelerates at the
    path's Xddot + Cacc, and the planted foot moves with the deck's sway Xdot, so in that
    frame it drifts at -C (0 but on a span under a walker crossing it)."""
    om = p[P_OMEGA]
    live = 0.0 if p[P_FREEZE] != 0.0 and w[W_ON] == 0.0 else 1.0
    dw[W_Y] = live * w[W_YDOT]
    dw[W_YDOT] = live * (om * om * (w[W_Y] - w[W_U]) - w[W_ON] * (d[3] + d[5]))
    dw[W_U] = -w[W_ON] * d[4]
    dw[W_SIDE] = 0.0
    dw[W_ON] = 0.0
    dw[W_NEXT] = 0.0


@numba.njit(cache=True)
def _footfall(w, p, d, rec):
    """Hof's placement ``u = y + v / omega + side b_min``; the next footfall after tau, or
    (step timing, ``P_TIMING`` > 0) after ``tau (1 + max(floor, (p^2 - (u - y)^2) / (4 l^2)))``
    with p the orbit's half step width and l the timing length (Belykh et al. 2021 Model 2).
    Off the deck (``W_ON`` = 0) the walker is on still ground: v is relative to it. On the
    deck v is ydot + C relative to the stance foot (which moves with the deck's sway) or ydot +
    Xdot + C absolute (``deck`` module: the rates along the walker's path)."""
    om = p[P_OMEGA]
    v = w[W_YDOT] + w[W_ON] * (d[4] + p[P_ABSOLUTE] * d[2])
    u = w[W_Y] + v / om + w[W_SIDE] * p[P_MARGIN]
    w[W_U] = u
    w[W_SIDE] = -w[W_SIDE]
    rec[0] = u
    rec[1] = 1.0
    r = u - w[W_Y]
    if abs(r) > 1.0 / (om * om):  # the foot further out than the leg is long: a fall
        return math.nan
    step = p[P_TAU]
    ell = p[P_TIMING]
    if ell > 0.0:
        adapt = (p[P_WIDTH] * p[P_WIDTH] - r * r) / (4.0 * ell * ell)
        if adapt < p[P_FLOOR]:
            adapt = p[P_FLOOR]
        step = step * (1.0 + adapt)
    return d[0] + step


@numba.njit(EVENT_SIG, cache=True)
def _event(w, p, d, rec):
    """The walker's events at ``d[0]``: stepping onto the deck (``P_ARRIVE``) or off it
    (``P_DEPART``), and its footfall (:func:`_footfall`) when one is due; returns the next."""
    t = d[0]
    if w[W_ON] == 0.0 and p[P_ARRIVE] <= t < p[P_DEPART]:
        w[W_ON] = 1.0
    elif w[W_ON] == 1.0 and t >= p[P_DEPART]:
        w[W_ON] = 0.0
    if p[P_FREEZE] != 0.0 and w[W_ON] == 0.0:  # not simulated off the deck
        return p[P_ARRIVE] if t < p[P_ARRIVE] else math.inf
    if t >= w[W_NEXT]:
        w[W_NEXT] = _footfall(w, p, d, rec)
    if w[W_ON] == 0.0 and t < p[P_ARRIVE]:
        toggle = p[P_ARRIVE]
    elif w[W_ON] == 1.0:
        toggle = p[P_DEPART]
    else:
        toggle = math.inf
    return w[W_NEXT] if not w[W_NEXT] > toggle else toggle  # NaN (a fall) passes


@numba.njit(SHIFT_SIG, cache=True)
def _shift(w, p, dx, dv):
    """The deck under the walker moved by ``dx`` (sway rate ``dv``) more than its integration
    saw: y and ydot count from the deck, so they move by ``-dx``, ``-dv`` (the body's absolute
    motion, driven by ``omega^2 (y - u)``, does not change at once); the planted foot u rides
    with the deck. A walker on still ground (``W_ON`` = 0) does not feel the deck."""
    w[W_Y] -= w[W_ON] * dx
    w[W_YDOT] -= w[W_ON] * dv


KERNELS = Kernels(_force, _rates, _event, _shift)


# --------------------------------------------------------------------------- closed forms
def half_width(omega: float, tau: float, margin: float) -> float:
    """Foot offset p from the midline on the symmetric still-ground orbit [l0]."""
    return margin / (1.0 - math.tanh(0.5 * omega * tau))


def orbit_state(omega: float, tau: float, margin: float, phase: float, side: float):
    """``(y, ydot, u)`` on the still-ground orbit a fraction ``phase`` of a step after a
    footfall that put the foot on ``side`` (+1: +x)."""
    p = half_width(omega, tau, margin)
    th = math.tanh(0.5 * omega * tau)
    s = omega * phase * tau
    y = side * (p - p * math.cosh(s) + p * th * math.sinh(s))
    v = side * omega * p * (th * math.cosh(s) - math.sinh(s))
    return y, v, side * p


def response(omega: float, tau: float, frequency: float, absolute: bool,
             harmonics: int = 0) -> np.ndarray:
    """A walker's steady response to the deck ``X = e^{i W t}``, W = 2 pi ``frequency``.

    Returns:
        (2 harmonics + 1,) complex force per unit walker mass per unit deck amplitude at the
        frequencies ``W + 2 pi k / tau``, k = -harmonics..harmonics (index ``harmonics`` is
        k = 0: ``F_W / A = m_add W^2 - i c W`` per unit mass), for a walker whose footfalls are
        at t = 0, tau, 2 tau, ... (a footfall phase t0 multiplies harmonic k by
        ``e^{-2 pi i k t0 / tau}``).
    """
    w = 2.0 * math.pi * frequency
    kappa = 1.0 if absolute else 0.0
    ch, sh = math.cosh(omega * tau), math.sinh(omega * tau)
    e = complex(math.cos(w * tau), math.sin(w * tau))
    alpha = -w * w / (w * w + omega * omega)  # particular part q_p = alpha e^{i W t}
    # state at step start (times e^{i W t_k}): q0 = -(v0 + i kappa W) / omega, and
    # v0 e = omega (q0 - alpha) sh + (v0 - i W alpha) ch + i W alpha e
    num = -1j * kappa * w * sh - alpha * (omega * sh + 1j * w * ch - 1j * w * e)
    v0 = num / (e + sh - ch)
    q0 = -(v0 + 1j * kappa * w) / omega
    c1, c2 = q0 - alpha, v0 - 1j * w * alpha
    out = np.empty(2 * harmonics + 1, dtype=complex)
    for j, k in enumerate(range(-harmonics, harmonics + 1)):
        nu = 1j * (w + 2.0 * math.pi * k / tau)

        jp, jm = _ramp(omega - nu, tau), _ramp(-omega - nu, tau)
        q = (c1 * 0.5 * (jp + jm) + c2 / omega * 0.5 * (jp - jm)) / tau
        if k == 0:
            q += alpha
        out[j] = -omega * omega * q
    return out


def _ramp(z: complex, tau: float) -> complex:
    """int_0^tau e^{z s} ds."""
    return (np.exp(z * tau) - 1.0) / z


def gait_harmonics(omega: float, tau: float, margin: float, count: int) -> np.ndarray:
    """Amplitudes of the still-ground gait force per unit mass at ``(2j + 1) f_p``, j < count
    (the force alternates sign each step, so it has only odd harmonics of f_p)."""
    p = half_width(omega, tau, margin)
    a = p / math.cosh(0.5 * omega * tau)  # q(s) = -a cosh(omega (s - tau / 2)) in a step
    out = np.empty(count)
    for j in range(count):
        nu = math.pi * (2 * j + 1) / tau
        # F = m omega^2 a cosh(omega (s - tau/2)) on [0, tau), minus it on [tau, 2 tau): the
        # cos amplitude 2 |(1 / 2 tau) int_0^{2 tau} F e^{-i nu t}| = (2 / tau) |int_0^tau ...|
        z = np.array([omega - 1j * nu, -omega - 1j * nu])
        ints = (np.exp(z * tau) - 1.0) / z * np.exp(np.array([-1.0, 1.0]) * 0.5 * omega * tau)
        out[j] = 2.0 / tau * abs(omega * omega * a * 0.5 * ints.sum())
    return out


# --------------------------------------------------------------------------- the model
@dataclass(frozen=True)
class Crowd:
    """Walkers drawn for one run: per-walker arrays [mjbridge's units]."""

    mass: np.ndarray  # body mass of one pedestrian
    length: np.ndarray
    margin: np.ndarray
    weight: float  # pedestrians each simulated walker stands for


class Hof(WalkerModel):
    name = "hof"
    title = "inverted pendulum with Hof's foot placement (Macdonald 2009; Belykh et al. 2021 " \
            "Model 1)"
    source = ("J. H. G. Macdonald, Lateral excitation of bridges by balancing pedestrians, "
              "Proc. R. Soc. A 465 (2009) 1055-1073; I. Belykh et al., Emergence of the London "
              "Millennium Bridge instability without synchronisation, Nat. Commun. 12 (2021) "
              "7223 (Model 1)")
    # the analytic engine's deck integrator and the MuJoCo engine's nonlinear pendulum
    runs = {"analytic": "mjbridge.analytic.hof", "mujoco": "mjbridge.mujoco.lateral"}
    phases = ("splay", "in-step")
    closed_form = True
    Params = HofParams
    timing = False  # step timing adaptation (hof-timing)
    # The rows' layout and the kernels, read from the model by the engines that run it
    # (mjbridge.analytic.hof, mjbridge.mujoco.lateral: each is handed the model).
    KERNELS, P_MASS, P_OMEGA, P_FREEZE = KERNELS, P_MASS, P_OMEGA, P_FREEZE
    P_ARRIVE, P_DEPART = P_ARRIVE, P_DEPART
    W_Y, W_YDOT, W_U = W_Y, W_YDOT, W_U

    # ------------------------------------------------------------------ parameters
    def parameters(self, params) -> list[Parameter]:
        p = params if params is not None else self.Params()
        u = units
        rows = [
            Parameter("mass", p.mass, "m_h", f"{u.to_si(p.mass, 'mass'):.4g} kg",
                      f"normal, sd {u.to_si(p.mass_sd, 'mass'):.3g} kg", BELYKH),
            Parameter("length", p.length, "l0", f"{u.to_si(p.length, 'length'):.4g} m",
                      f"normal, sd {u.to_si(p.length_sd, 'length'):.3g} m", BELYKH),
            Parameter("margin", p.margin, "l0", f"{u.to_si(p.margin, 'length'):.4g} m",
                      f"normal, sd {u.to_si(p.margin_sd, 'length'):.3g} m",
                      f"{BELYKH}; {MACDONALD}"),
            Parameter("lateral_frequency", p.lateral_frequency, "1/time unit",
                      f"{u.to_si(p.lateral_frequency, 'frequency'):.4g} Hz", "-",
                      f"{BELYKH} (0.9 Hz; 1.04 Hz in the supplement)"),
            Parameter("velocity", p.velocity, "-", "-", "-",
                      "relative: Macdonald 2009 and Belykh et al. 2021 code; absolute: option"),
            Parameter("identical", p.identical, "-", "-", "-", "mjbridge"),
            Parameter("phases", p.phases, "-", "-", "-", "mjbridge"),
        ]
        return rows

    # ------------------------------------------------------------------ walkers
    def _crowd(self, scenario) -> tuple[Crowd, int]:
        """The walkers to simulate and how many: ``crowd.groups`` = 1 (one walker standing for
        all N pedestrians, in step) or N (each pedestrian simulated); individual walkers by the
        ``[walkers]`` schedule (:func:`mjbridge.walkers.base.schedule`: each walks on still
        ground until it steps onto the deck; on a span where it passes y = 0,
        :func:`mjbridge.lateral.span_walkers`)."""
        c = scenario.crowd
        if scenario.walkers.enabled:
            n = schedule(scenario)[0].size
            return self._draw(scenario, n, 1.0), n
        if c.groups != 1 and c.groups != c.pedestrians:
            raise ScenarioError(f"walker model {self.name!r} simulates every pedestrian "
                                f"(crowd.groups = crowd.pedestrians = {c.pedestrians:g}) or "
                                f"one walker for all of them (crowd.groups = 1), not "
                                f"crowd.groups = {c.groups}")
        return self._draw(scenario, c.groups, c.pedestrians / c.groups), c.groups

    def _draw(self, scenario, n: int, weight: float) -> Crowd:
        """``n`` walkers' bodies (seeded), each standing for ``weight`` pedestrians."""
        p = scenario.walker.params
        if p.identical:
            draw = (np.full(n, p.mass), np.full(n, p.length), np.full(n, p.margin))
        else:
            rng = scenario.rng()
            draw = (rng.normal(p.mass, p.mass_sd, n), rng.normal(p.length, p.length_sd, n),
                    rng.normal(p.margin, p.margin_sd, n))
        for v, name in zip(draw, ("mass", "length", "margin"), strict=True):
            if np.any(v <= 0):
                raise ScenarioError(f"a drawn walker {name} is not positive: smaller "
                                    f"walker.{name}_sd")
        return Crowd(*draw, weight=weight)

    def _timing(self, params) -> float:
        return 0.0

    def _rows(self, scenario, crowd: Crowd, arrive=None, depart=None, *, freeze=False
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(N, 11) parameters, (N, 6) initial states and (N,) first event times.

        Every walker starts on its still-ground orbit at the phase ``walker.phases`` gives; with
        ``arrive`` / ``depart`` (N,) it is on still ground (feels no deck, forces none) before
        its arrival and after its departure, so it steps on with its gait at the phase it has
        reached, in the deck's frame (its y, ydot, u then count from the deck). With
        ``freeze`` it is not simulated off the deck: it starts at its arrival in the state its
        still-ground orbit has reached then (footfalls every tau from its phase, the orbit's
        closed form :func:`orbit_state`; the step timing of hof-timing keeps tau on that
        orbit, where |u - y| = p at every footfall), and stops at its departure.
        """
        p = scenario.walker.params
        n = crowd.mass.size
        omega = np.sqrt(1.0 / crowd.length)  # g = 1
        tau = 0.5 / p.lateral_frequency
        rows = np.zeros((n, N_PARAMS))
        rows[:, P_MASS] = crowd.mass * crowd.weight
        rows[:, P_OMEGA] = omega
        rows[:, P_MARGIN] = crowd.margin
        rows[:, P_TAU] = tau
        rows[:, P_ABSOLUTE] = 1.0 if p.velocity == "absolute" else 0.0
        rows[:, P_TIMING] = self._timing(p)
        rows[:, P_WIDTH] = [half_width(o, tau, b) for o, b in zip(omega, crowd.margin,
                                                                  strict=True)]
        rows[:, P_FLOOR] = -0.5
        if p.phases == "random":
            rng = np.random.default_rng([scenario.crowd.seed, 1])  # apart from the body draw
            phase = rng.uniform(0.0, 1.0, n)
            side = np.where(rng.uniform(0.0, 1.0, n) < 0.5, 1.0, -1.0)
        elif p.phases == "in-step":
            phase, side = np.zeros(n), np.ones(n)
        else:
            phase = np.arange(n) / n
            side = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
        states = np.zeros((n, N_STATE))
        for i in range(n):
            y, v, u = orbit_state(omega[i], tau, crowd.margin[i], phase[i], side[i])
            states[i, :W_ON] = (y, v, u, -side[i])
        states[:, W_NEXT] = (1.0 - phase) * tau  # phase 0: the footfall was at t = 0
        rows[:, P_ARRIVE] = 0.0 if arrive is None else arrive
        rows[:, P_DEPART] = math.inf if depart is None else depart
        rows[:, P_FREEZE] = 1.0 if freeze else 0.0
        if freeze:  # each walker's orbit state at its arrival
            for i in np.flatnonzero(rows[:, P_ARRIVE] > 0.0):
                steps = phase[i] + rows[i, P_ARRIVE] / tau  # in steps since the last footfall
                done = math.floor(steps)
                now = side[i] * (-1.0) ** done  # the stance foot's side then
                y, v, u = orbit_state(omega[i], tau, crowd.margin[i], steps - done, now)
                states[i, :W_ON] = (y, v, u, -now)
                states[i, W_NEXT] = rows[i, P_ARRIVE] + (1.0 - (steps - done)) * tau
        states[:, W_ON] = rows[:, P_ARRIVE] <= 0.0
        toggle = np.where(states[:, W_ON] == 1.0, rows[:, P_DEPART], rows[:, P_ARRIVE])
        first = np.minimum(states[:, W_NEXT], toggle)
        return rows, states, first

    def _max_steps(self, params, duration: float) -> float:
        return duration * 2.0 * params.lateral_frequency + 2.0

    # ------------------------------------------------------------------ damping
    def closed_form_damping(self, scenario, frequency, amplitude):
        """:func:`response` for each walker of the crowd (the mean walker when ``identical``),
        averaged (by simulation: :func:`mjbridge.analysis.damping.damping`)."""
        check_deck_motion(frequency, amplitude)
        p = scenario.walker.params
        tau = 0.5 / p.lateral_frequency
        w = 2.0 * math.pi * frequency
        if self.timing:
            raise ScenarioError(f"walker model {self.name!r} has no closed form for its "
                                "damping (its step timing depends on the balance state); "
                                "use --method simulation")
        crowd = self._crowd_for_damping(scenario)
        f = np.array([response(math.sqrt(1.0 / L), tau, frequency,
                               p.velocity == "absolute")[0] * m
                      for m, L in zip(crowd.mass, crowd.length, strict=True)]).mean()
        return Damping(float(-f.imag / w), float(f.real / (w * w)), 0.0, "closed-form",
                       {"walkers": int(crowd.mass.size), "velocity": p.velocity})

    def _crowd_for_damping(self, scenario) -> Crowd:
        n = max(1, int(round(scenario.crowd.pedestrians)))
        sc = scenario.with_updates({"crowd.pedestrians": float(n), "crowd.groups": n})
        crowd, _ = self._crowd(sc)
        return Crowd(crowd.mass, crowd.length, crowd.margin, 1.0)

    # ------------------------------------------------------------------ Floquet
    def map_multipliers(self, scenario, bridge, n, phases):
        """Multipliers over one step period tau of ``n`` identical (mean) walkers on
        ``bridge`` (the gait period's are their squares), largest modulus first."""
        if self.timing:
            if phases != "in-step":
                return super().map_multipliers(scenario, bridge, n, phases)
            _, jac = self.in_step_orbit(scenario, bridge, n)
            lam = -np.linalg.eigvals(jac)
            return lam[np.argsort(-np.abs(lam), kind="stable")]
        g = self.floquet_generator(scenario, bridge, n, phases)
        lam = np.linalg.eigvals(g)
        if phases == "splay":
            lam = lam ** int(n)
        return lam[np.argsort(-np.abs(lam), kind="stable")]

    def floquet_generator(self, scenario, bridge, n, phases) -> np.ndarray:
        """The linear map of the reduced state (X, Xdot, q_i, ydot_i) over tau (``in-step``)
        or over tau / n followed by the relabelling (``splay``; its n-th power is the
        monodromy matrix over tau)."""
        if phases not in PHASES:
            raise ScenarioError(f"phases must be one of {', '.join(PHASES)}")
        p = scenario.walker.params
        if not (n >= 1 and math.isfinite(n)):
            raise ScenarioError("the number of walkers must be at least 1")
        if phases == "splay" and n != int(n):
            raise ScenarioError("splay phases need a whole number of walkers")
        omega = math.sqrt(1.0 / p.length)
        tau = 0.5 / p.lateral_frequency
        kappa = 1.0 if p.velocity == "absolute" else 0.0
        k_walkers, weight, dt = (1, float(n), tau) if phases == "in-step" \
            else (int(n), 1.0, tau / int(n))
        dim = 2 + 2 * k_walkers
        a = np.zeros((dim, dim))
        mm, bb, kk = bridge.mass, bridge.damping, bridge.stiffness
        # deck acceleration row: (sum_i -m w^2 q_i - B V - K X) / M
        acc = np.zeros(dim)
        acc[0], acc[1] = -kk / mm, -bb / mm
        acc[2::2] = -p.mass * weight * omega * omega / mm
        a[0, 1] = 1.0
        a[1] = acc
        for i in range(k_walkers):
            qi, vi = 2 + 2 * i, 3 + 2 * i
            a[qi, vi] = 1.0
            a[vi] = -acc
            a[vi, qi] += omega * omega
        e = expm(a * dt)
        jump = np.eye(dim)
        for i in range(k_walkers if phases == "in-step" else 1):
            qi, vi = 2 + 2 * i, 3 + 2 * i
            jump[qi] = 0.0
            jump[qi, vi] = -1.0 / omega
            jump[qi, 1] = -kappa / omega
        g = jump @ e
        if phases == "splay" and k_walkers > 1:
            order = np.concatenate([[0, 1], 2 + (np.arange(2 * k_walkers) + 2) % (2 * k_walkers)])
            g = g[order]
        return g

    def in_step_orbit(self, scenario, bridge, n) -> tuple[np.ndarray, np.ndarray]:
        """The periodic in-step gait of ``n`` identical walkers on ``bridge`` and its Jacobian.

        The state just after a footfall on the +x side, ``zeta = (X, Xdot, q, ydot, T)`` with T
        the duration of the step that begins, maps to the state after the next footfall (on the
        -x side) mirrored (``z -> -z``, T kept): ``G(zeta)``. Between footfalls the flow is
        linear (the matrix of :meth:`floquet_generator`), so G is exact with one matrix
        exponential; the step timing law makes it nonlinear. By the mirror symmetry the gait
        period's map is G^2, so the multipliers over one step are those of DG (their signs
        fixed to match the fixed-timing model: -eig DG, which equals eig of its step map when
        the timing is fixed). The fixed point is found by Newton's method from the still-ground
        orbit; DG by central differences.

        Returns:
            ``(zeta, DG)`` at the fixed point.
        """
        p = scenario.walker.params
        omega = math.sqrt(1.0 / p.length)
        tau = 0.5 / p.lateral_frequency
        kappa = 1.0 if p.velocity == "absolute" else 0.0
        ell = self._timing(p)
        width = half_width(omega, tau, p.margin)
        mm, bb, kk = bridge.mass, bridge.damping, bridge.stiffness
        flow = np.zeros((4, 4))
        flow[0, 1] = 1.0
        flow[1] = (-kk / mm, -bb / mm, -p.mass * n * omega * omega / mm, 0.0)
        flow[2, 3] = 1.0
        flow[3] = -flow[1]
        flow[3, 2] += omega * omega

        def step(zeta):
            z = expm(flow * zeta[4]) @ zeta[:4]
            q = -(z[3] + kappa * z[1]) / omega + p.margin  # next foot on the -x side
            t_next = tau
            if ell > 0.0:
                t_next = tau * (1.0 + max(-0.5, (width * width - q * q) / (4.0 * ell * ell)))
            return np.array([-z[0], -z[1], -q, -z[3], t_next])

        def jacobian(zeta):
            jac = np.empty((5, 5))
            for j in range(5):
                d = 1e-7 * max(1.0, abs(zeta[j])) if j == 4 else 1e-7 * width
                e = np.zeros(5)
                e[j] = d
                jac[:, j] = (step(zeta + e) - step(zeta - e)) / (2.0 * d)
            return jac

        def newton(zeta):
            for _ in range(30):
                r = step(zeta) - zeta
                if not np.all(np.isfinite(r)):
                    return None
                if np.max(np.abs(r)) < 1e-13 * width:
                    return zeta
                zeta = zeta - np.linalg.solve(jacobian(zeta) - np.eye(5), r)
            return None

        th = math.tanh(0.5 * omega * tau)
        start = np.array([0.0, 0.0, -width, omega * width * th, tau])
        found = newton(start)
        if found is None:  # continuation in the crowd's mass, from a light crowd up
            found, frac = start, 0.0
            for frac in np.linspace(0.05, 1.0, 20):
                flow[1, 2] = flow[3, 2] = 0.0
                flow[1, 2] = -p.mass * n * frac * omega * omega / mm
                flow[3, 2] = -flow[1, 2] + omega * omega
                found = newton(found)
                if found is None:
                    break
        if found is None:
            raise ScenarioError(f"no periodic in-step gait of {n:g} walkers found on this deck "
                                "(Newton's method with continuation in N did not converge)")
        return found, jacobian(found)


def check_deck_motion(frequency: float, amplitude: float) -> None:
    """Refuse a deck motion ``A sin(2 pi f t)`` without a positive frequency and amplitude."""
    if not (frequency > 0 and math.isfinite(frequency)):
        raise ScenarioError("the deck frequency must be a positive number")
    if not (amplitude > 0 and math.isfinite(amplitude)):
        raise ScenarioError("the deck amplitude must be a positive number")


MODEL = Hof()

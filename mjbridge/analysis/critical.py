"""The critical crowd: how many walkers of a model make a deck sway (any registered model).

Three methods, each through the walker-model interface only (:mod:`mjbridge.walkers.base`):

``damping``
    The deck ``M Xddot + B Xdot + K X = sum F`` with every walker's mean force
    ``F = -c Xdot - m_add Xddot`` at the deck frequency becomes
    ``(M + N m_add) Xddot + (B + N c) Xdot + K X = 0``: it loses its damping at
    ``N_crit = B / (-c)`` (no N when ``c >= 0``). The added mass lowers the loaded deck's
    frequency to ``f_N = f sqrt(M / (M + N m_add))``, and c is a function of frequency, so the
    damping is measured again at ``f_N`` of the current estimate (fixed-point iteration, at most
    ``MASS_ITERATIONS`` evaluations, stopped when N changes by less than its error): ``n_crit`` is
    the corrected value, ``details`` hold the uncorrected one (c at the unloaded frequency) and the
    loaded frequency. Error: the damping's own error carried to N (``N err_c / |c|``) plus the last
    iteration's change when the iteration did not settle.
``floquet``
    The smallest integer n at which the model's Floquet multipliers of n identical walkers on the
    deck (``multipliers(scenario, bridge, n, phases)``) have a modulus above ``1 + UNIT_TOL``:
    doubling from n = 1 until unstable, then bisection to one walker (error 1: the threshold lies
    in ``(n_crit - 1, n_crit]``). It assumes the smallest crossing lies in the last doubling
    bracket (multipliers that go unstable and stable again below it are not seen). Where the
    walking orbit itself ends (no periodic orbit is found at n, even continued in the crowd
    size: a fold, or the orbit meeting a fall), n counts as unstable too: the in-step crowd
    walks stably below it and not at it; ``details["ends"]`` says which of the two it was.
``simulation``
    The smallest N at which a small deck perturbation of the walkers' coupled run grows, by
    bracketing and bisection on N. Two runs of the same walkers (scenario, crowd seed,
    timestep, engine, duration): one with the deck at rest, one with it released from
    ``X(0) = SEED_DISPLACEMENT``; nothing else differs. Their difference
    ``D(t) = sqrt(dX^2 + (dXdot/omega)^2)`` (``dX``, ``dXdot``: seeded minus rest) is what is
    fitted. For a linear deck and walkers it is exactly the deck's free response, whatever the
    walkers' own forcing (step forces, a swaying body, finite-crowd fluctuations) does to the
    run from rest; for nonlinear walkers it is the evolution of a perturbation of the driven
    motion, the simulation's counterpart of the Floquet multiplier. The fit is least squares of
    ``ln D = a + sigma t`` over the samples after ``SETTLE_PERIODS`` deck periods (the walkers'
    transient response to the seed) up to where D first leaves
    ``DIFFERENCE_FLOOR s < D < LINEAR_CAP``: below, the difference would approach its round-off
    (double precision of states of order 1, MuJoCo's event times located to 1e-12), six decades
    under the seed; above, the perturbation is no longer small. The run grows when
    ``sigma > 0`` (a difference beyond ``LINEAR_CAP`` when the fit would start counts as
    growth); a walker's fall in either run counts as growth and is recorded. The forced
    response, the largest envelope ``sqrt(X^2 + (Xdot/omega)^2)`` of the run from rest after
    the settling time, is kept beside the growth (``level``) with the fit's window and the
    difference at its ends, so both can be read. The seed need not stand above the forced
    response (the difference removes it); it stays small against the driven motion's own
    scale, as the linearisation needs. A crowd that walks on an autonomous gait (the biped and
    its bodies: steps on guards, not on a clock) has a neutral direction, a shift of its gait
    in time, which neither grows nor decays: where the driven response is large and the rest
    of the perturbation decays fast, D levels off near the seed's projection on it instead of
    falling to round-off (400 `pelvis` walkers in step: D settles at 1.0e-4 from a 1e-4
    seed; the fit from the settling time gives sigma = -5.6e-4, from D's fall to that level,
    and the second half alone +8e-6). Near such a plateau sigma's sign is weak evidence; the
    Floquet map, whose section removes the time shift, is the sharper test there.
    Resolution: the final bracket ``n_crit - n_below`` (``resolution``, default 1 walker); the
    stated error is the larger of it and the scatter of sigma about a straight line in N (the
    runs within a factor 1.5 of ``n_crit``; the fits' standard errors where larger) carried to
    N through that line's slope (its root is ``n_linear``).

SI at the edges (:func:`deck_from_si`, :meth:`Critical.to_dict`), mjbridge units inside.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mjbridge import units
from mjbridge.analysis.damping import damping, multipliers
from mjbridge.engines import simulate
from mjbridge.errors import NoOrbit, ScenarioError
from mjbridge.params import BridgeParams, Scenario, SurfaceParams
from mjbridge.walkers import WalkerModel

METHODS = ("damping", "floquet", "simulation")
# Deck amplitude of the damping method: small enough for the linear response (the damping
# experiment's smallest, 2.5 mm).
DAMPING_AMPLITUDE = 0.0025
MASS_ITERATIONS = 3
UNIT_TOL = 1e-6  # |mu| above 1 + UNIT_TOL is unstable (a neutral multiplier stays below)
SEED_DISPLACEMENT = 1e-4  # the simulation method's deck seed [l0] (0.1 mm, MODEL.md)
# the fit keeps the difference above this fraction of the seed: six decades above round-off
DIFFERENCE_FLOOR = 1e-6
SETTLE_PERIODS = 10.0  # deck periods before the fit starts (the walkers' transient)
LINEAR_CAP = 1e-2  # above it a perturbation is no longer linear [l0] (1 cm; regimes saturate)
MAX_WALKERS = 100_000  # bracketing stops here: no such crowd fits a footbridge mode


def millennium_deck() -> BridgeParams:
    """The Millennium Bridge north span's lateral mode (``units.millennium_bridge``)."""
    m, b, k = units.millennium_bridge()
    return BridgeParams(mass=m, damping=b, stiffness=k)


def deck_from_si(mass_kg: float, frequency_hz: float, damping_ratio: float) -> BridgeParams:
    """A deck mode from its modal mass [kg], natural frequency [Hz] and damping ratio [1].

    ``K = M omega^2``, ``B = 2 zeta M omega`` with ``omega = 2 pi f``, in mjbridge units.

    Raises:
        ScenarioError: a value that is not a positive finite number (the ratio may be 0).
    """
    for name, v, lo in (("--bridge-mass-kg", mass_kg, 0.0),
                        ("--bridge-frequency-hz", frequency_hz, 0.0)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > lo):
            raise ScenarioError(f"{name} must be a positive number, got {v!r}")
    if not (isinstance(damping_ratio, (int, float)) and math.isfinite(damping_ratio)
            and 0.0 <= damping_ratio < 1.0):
        raise ScenarioError(f"--bridge-damping-ratio must be in [0, 1), got {damping_ratio!r}")
    m = units.from_si(float(mass_kg), "mass")
    w = 2.0 * math.pi * units.from_si(float(frequency_hz), "frequency")
    return BridgeParams(mass=m, damping=2.0 * damping_ratio * m * w, stiffness=m * w * w)


def deck_dict(deck: BridgeParams) -> dict:
    """The deck in SI and in mjbridge units (what a comparison holds fixed)."""
    f = deck.natural_frequency
    return {"mass_kg": units.to_si(deck.mass, "mass"),
            "frequency_hz": units.to_si(f, "frequency"),
            "damping_ratio": deck.damping_ratio,
            "damping_ns_per_m": units.to_si(deck.damping, "damping"),
            "stiffness_n_per_m": units.to_si(deck.stiffness, "stiffness"),
            "mass": deck.mass, "frequency": f, "damping": deck.damping,
            "stiffness": deck.stiffness}


@dataclass(frozen=True)
class Critical:
    """A critical crowd size and how it was found.

    Attributes:
        n_crit: walkers [count] (None: none up to ``MAX_WALKERS``, or the walkers damp the deck).
        error: its error or resolution [walkers] (see the module docstring per method).
        method: ``damping``, ``floquet`` or ``simulation``.
        walker: the model's name.
        deck: the deck mode.
        phases: the Floquet arrangement (``floquet`` only).
        details: the method's numbers (evaluations, brackets, damping, ...).
    """

    n_crit: float | None
    error: float | None
    method: str
    walker: str
    deck: BridgeParams
    phases: str | None = None
    details: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-able: ``n_crit``, ``error``, ``method``, ``walker``, ``phases``, ``deck``, ..."""
        return {"n_crit": self.n_crit, "error": self.error, "method": self.method,
                "walker": self.walker, "phases": self.phases, "deck": deck_dict(self.deck),
                "details": self.details}


def _finite(x) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


# --------------------------------------------------------------------------- damping
def by_damping(model: WalkerModel, scenario: Scenario, deck: BridgeParams, *,
               amplitude: float = DAMPING_AMPLITUDE, method: str = "simulation",
               correct_mass: bool = True) -> Critical:
    """``N_crit = B / (-c)`` from the model's damping per walker (module docstring).

    Args:
        scenario: the walker settings, seed and run length of the damping measurement.
        amplitude: deck amplitude of the measurement [l0].
        method: the damping's method (``simulation`` or ``closed-form``).
        correct_mass: measure c again at the frequency the added mass gives the loaded deck.
    """
    f0 = deck.natural_frequency
    evals = []

    def measure(f):
        d = damping(model, scenario, f, amplitude, method=method)
        evals.append({"frequency": f, "frequency_hz": units.to_si(f, "frequency"),
                      "damping": _finite(d.damping), "added_mass": _finite(d.added_mass),
                      "error": _finite(d.error), "details": d.details})
        return d

    def n_of(d):
        if not math.isfinite(d.damping) or d.damping >= 0.0:
            return None
        return deck.damping / -d.damping

    d = measure(f0)
    n = n_uncorrected = n_of(d)
    change = 0.0
    while (correct_mass and n is not None and math.isfinite(d.added_mass)
           and len(evals) < MASS_ITERATIONS):
        f = f0 * math.sqrt(deck.mass / max(deck.mass + n * d.added_mass, 1e-300))
        d = measure(f)
        n_new = n_of(d)
        change = abs(n_new - n) if n_new is not None else math.inf
        n = n_new
        if n is None or change <= n * _rel_error(d):
            change = 0.0
            break
    details = {"amplitude": amplitude, "amplitude_m": units.to_si(amplitude, "length"),
               "damping_method": method, "mass_corrected": correct_mass,
               "n_uncorrected": n_uncorrected, "evaluations": evals,
               "duration": scenario.run.duration, "seed": scenario.crowd.seed}
    if n is not None and math.isfinite(d.added_mass):
        f_n = f0 * math.sqrt(deck.mass / (deck.mass + n * d.added_mass))
        details["loaded_frequency"] = f_n
        details["loaded_frequency_hz"] = units.to_si(f_n, "frequency")
    err = None
    if n is not None:
        rel = _rel_error(d)
        err = _finite(n * rel + change) if math.isfinite(rel) else None
    return Critical(_finite(n) if n is not None else None, err, "damping", model.name, deck,
                    details=details)


def _rel_error(d) -> float:
    if not math.isfinite(d.error) or d.damping == 0.0:
        return math.nan
    return abs(d.error / d.damping)


# --------------------------------------------------------------------------- floquet
def max_multiplier(model: WalkerModel, scenario: Scenario, deck: BridgeParams, n: int,
                   phases: str) -> float:
    """Largest Floquet multiplier modulus of ``n`` identical walkers on ``deck``."""
    mult = np.asarray(multipliers(model, scenario, deck, n, phases))
    return float(np.max(np.abs(mult))) if mult.size else math.nan


def by_floquet(model: WalkerModel, scenario: Scenario, deck: BridgeParams,
               phases: str) -> Critical:
    """The smallest n with a multiplier above 1 (module docstring).

    Raises:
        ScenarioError: the model has no Floquet map for ``phases``.
    """
    if phases not in model.phases:
        if model.phases:
            raise ScenarioError(f"walker model {model.name!r} has no Floquet map with {phases} "
                                f"phases (it has: {', '.join(model.phases)}); use --phases "
                                f"{model.phases[0]} or --method damping|simulation")
        raise ScenarioError(f"walker model {model.name!r} has no Floquet map; use --method "
                            "damping or simulation")
    seen: dict[int, float] = {}
    lost: dict[int, str] = {}

    def unstable(n: int) -> bool:
        if n not in seen:
            try:
                seen[n] = max_multiplier(model, scenario, deck, n, phases)
            except NoOrbit as exc:  # the walking orbit has ended: its stability with it
                seen[n], lost[n] = math.nan, str(exc)
        return n in lost or seen[n] > 1.0 + UNIT_TOL

    def found():
        return {"max_abs": {str(k): _finite(v) for k, v in sorted(seen.items())},
                **({"no_orbit": {str(k): v for k, v in sorted(lost.items())}} if lost else {})}

    lo, hi = 0, 1
    while not unstable(hi):
        lo, hi = hi, 2 * hi
        if hi > MAX_WALKERS:
            return Critical(None, None, "floquet", model.name, deck, phases,
                            {**found(), "searched_to": lo})
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if unstable(mid):
            hi = mid
        else:
            lo = mid
    return Critical(float(hi), 1.0, "floquet", model.name, deck, phases,
                    {**found(), "stable_below": lo, "unit_tolerance": UNIT_TOL,
                     "ends": "no orbit" if hi in lost else "unstable"})


# --------------------------------------------------------------------------- simulation
@dataclass(frozen=True)
class Growth:
    """The fitted exponential rate of a deck perturbation (module docstring, ``simulation``).

    Attributes:
        rate: sigma of the difference's envelope [1/time unit] (+inf when a walker fell in
            either run, or the difference left the linear range before the fit began).
        stderr: its least-squares standard error [1/time unit].
        samples: samples in the fit.
        fell: whether a walker fell in either run.
        seed: the seeded run's X(0) [l0].
        level: the forced response: the largest envelope of the run from rest after
            ``SETTLE_PERIODS`` deck periods [l0] (0 where the walkers' forcing cancels at rest).
        fit: the fit's first and last sample times [time units].
        difference: the difference's envelope at those two times [l0].
    """

    rate: float
    stderr: float
    samples: int
    fell: bool
    seed: float = math.nan
    level: float = math.nan
    fit: tuple[float, float] | None = None
    difference: tuple[float, float] | None = None

    @property
    def grows(self) -> bool:
        """Whether the perturbation grows (a fall counts as growth)."""
        return self.fell or self.rate > 0.0


def growth_rate(model: WalkerModel, scenario: Scenario, deck: BridgeParams, n: int, *,
                per_walker: bool = False) -> Growth:
    """sigma of ``n`` walkers of ``scenario`` on ``deck``: the growth of the difference between
    the run seeded with ``X(0) = SEED_DISPLACEMENT`` and the same run from rest (module
    docstring, ``simulation``); ``per_walker``: each walker its own group
    (``crowd.groups = n``), else the scenario's P.

    Raises:
        ScenarioError: the runs are too short to fit, or their samples differ.
    """
    def run(x0):
        bridge = BridgeParams(mass=deck.mass, damping=deck.damping, stiffness=deck.stiffness,
                              initial_displacement=x0, initial_velocity=0.0)
        sc = scenario.replace(surface=SurfaceParams(kind="bridge", bridge=bridge))
        crowd = {"crowd.pedestrians": float(n)}
        if per_walker:
            crowd["crowd.groups"] = n
        return simulate(sc.with_updates(crowd))

    omega = 2.0 * math.pi * deck.natural_frequency
    settle = SETTLE_PERIODS / deck.natural_frequency
    seed = SEED_DISPLACEMENT
    rest = run(0.0)
    if rest.fell:
        return Growth(math.inf, 0.0, 0, True, seed)
    t = rest.t
    forced = np.sqrt(rest.bridge_x ** 2 + (rest.bridge_v / omega) ** 2)
    after = forced[t >= settle]
    level = float(after.max()) if after.size else 0.0
    seeded = run(seed)
    if seeded.fell:
        return Growth(math.inf, 0.0, 0, True, seed, level)
    if seeded.t.shape != t.shape or not np.array_equal(seeded.t, t):
        raise ScenarioError("the seeded run and the run from rest have different samples: "
                            "the difference of the two cannot be formed")
    d = np.sqrt((seeded.bridge_x - rest.bridge_x) ** 2
                + ((seeded.bridge_v - rest.bridge_v) / omega) ** 2)
    start = int(np.searchsorted(t, settle))
    if start < t.size and d[start] >= LINEAR_CAP:  # beyond the linear range already: it grew
        return Growth(math.inf, 0.0, 0, False, seed, level)
    inside = (d > DIFFERENCE_FLOOR * seed) & (d < LINEAR_CAP)
    leave = np.flatnonzero(~inside[start:])
    stop = start + (int(leave[0]) if leave.size else t.size - start)
    tt, y = t[start:stop], np.log(d[start:stop])
    if tt.size < 3:
        raise ScenarioError(f"the run is too short to fit the deck's growth ({tt.size} samples "
                            "in the fit): give a longer run.duration")
    tm = tt - tt.mean()
    sxx = float(np.dot(tm, tm))
    rate = float(np.dot(tm, y - y.mean()) / sxx)
    resid = y - y.mean() - rate * tm
    stderr = float(math.sqrt(np.dot(resid, resid) / max(tt.size - 2, 1) / sxx))
    return Growth(rate, stderr, int(tt.size), False, seed, level,
                  (float(tt[0]), float(tt[-1])), (float(d[start]), float(d[stop - 1])))


def by_simulation(model: WalkerModel, scenario: Scenario, deck: BridgeParams, *,
                  guess: float | None = None, resolution: int = 1,
                  n_min: int | None = None, per_walker: bool = False) -> Critical:
    """The smallest N whose coupled run grows (module docstring).

    Args:
        scenario: the walkers (model settings, crowd groups, seed) and the run (duration,
            timestep, engine); its surface is replaced by ``deck``.
        guess: where the bracketing starts (e.g. the damping method's N); 64 when None.
        resolution: bisection stops when the bracket is this many walkers wide.
        n_min: the smallest crowd tried (default the scenario's crowd groups: N >= P; 1 with
            ``per_walker``).
        per_walker: every walker its own group (``crowd.groups = N``: non-identical walkers
            each drawn from the model's spreads), else the scenario's P groups.
    """
    if not isinstance(resolution, int) or resolution < 1:
        raise ScenarioError(f"resolution must be a whole number of walkers >= 1, got "
                            f"{resolution!r}")
    groups = 1 if per_walker else scenario.crowd.groups
    lowest = max(int(n_min if n_min is not None else groups), 1)
    seen: dict[int, Growth] = {}

    def grows(n: int) -> bool:
        if n not in seen:
            seen[n] = growth_rate(model, scenario, deck, n, per_walker=per_walker)
        return seen[n].grows

    def details(**extra):
        return {"growth": {str(n): {"rate": _finite(g.rate), "stderr": _finite(g.stderr),
                                    "fell": g.fell, "seed": _finite(g.seed),
                                    "level": _finite(g.level), "samples": g.samples,
                                    "fit": None if g.fit is None else list(g.fit),
                                    "difference": None if g.difference is None
                                    else list(g.difference)}
                           for n, g in sorted(seen.items())},
                "fitted": "the envelope of the seeded run minus the run from rest",
                "seed_displacement": SEED_DISPLACEMENT, "difference_floor": DIFFERENCE_FLOOR,
                "settle_periods": SETTLE_PERIODS,
                "linear_cap": LINEAR_CAP, "resolution": resolution,
                "duration": scenario.run.duration, "seed": scenario.crowd.seed,
                "groups": "N" if per_walker else scenario.crowd.groups, **extra}

    start = max(int(round(guess)) if guess is not None and math.isfinite(guess) else 64, lowest)
    if grows(start):
        hi, lo = start, None
        while lo is None:
            below = max(int(hi / 1.5), lowest)
            if below == hi:  # grows already at the smallest crowd
                return Critical(float(hi), 0.0, "simulation", model.name, deck,
                                details=details(stable_below=None))
            if grows(below):
                hi = below
            else:
                lo = below
    else:
        lo, hi = start, None
        while hi is None:
            above = max(int(math.ceil(lo * 1.5)), lo + 1)
            if above > MAX_WALKERS:
                return Critical(None, None, "simulation", model.name, deck,
                                details=details(searched_to=lo))
            if grows(above):
                hi = above
            else:
                lo = above
    while hi - lo > resolution:
        mid = (lo + hi) // 2
        if grows(mid):
            hi = mid
        else:
            lo = mid
    err, linear = float(hi - lo), None
    ns = np.array([k for k, g in seen.items() if math.isfinite(g.rate) and not g.fell
                   and hi / 1.5 <= k <= hi * 1.5], float)
    if ns.size >= 3 and np.ptp(ns) > 0:
        rates = np.array([seen[int(k)].rate for k in ns])
        slope, icpt = np.polyfit(ns, rates, 1)
        if slope > 0:
            scatter = float(np.sqrt(np.sum((rates - slope * ns - icpt) ** 2) / (ns.size - 2)))
            worst = max(seen[lo].stderr, seen[hi].stderr)
            err = max(err, max(scatter, worst) / slope)
            linear = float(-icpt / slope)
    return Critical(float(hi), err, "simulation", model.name, deck,
                    details=details(stable_below=lo, n_linear=linear))


def critical(model: WalkerModel, scenario: Scenario, deck: BridgeParams, method: str, *,
             phases: str | None = None, amplitude: float = DAMPING_AMPLITUDE,
             damping_method: str = "simulation", guess: float | None = None,
             resolution: int = 1, per_walker: bool = False) -> Critical:
    """N_crit of ``model`` on ``deck`` by ``method`` (one of :data:`METHODS`)."""
    if method == "damping":
        return by_damping(model, scenario, deck, amplitude=amplitude, method=damping_method)
    if method == "floquet":
        return by_floquet(model, scenario, deck, phases or (model.phases or ("splay",))[0])
    if method == "simulation":
        return by_simulation(model, scenario, deck, guess=guess, resolution=resolution,
                             per_walker=per_walker)
    raise ScenarioError(f"unknown method {method!r}; known: {', '.join(METHODS)}")

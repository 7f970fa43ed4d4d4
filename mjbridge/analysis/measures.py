"""Measures of a saved run: synchrony, bridge amplitude, regimes, step width, spectrum.

All functions take a :class:`~mjbridge.result.Result` (or its arrays) and never simulate.
Windows are in non-dimensional time; the paper's "last 20 s" is 62.6 time units.
"""

from __future__ import annotations

import math

import numpy as np

from mjbridge import onset as onset_rule
from mjbridge import surfaces, units
from mjbridge.crowd import surface_vector
from mjbridge.errors import ResultError
from mjbridge.result import Result
from mjbridge.surfaces import span as sp

STEADY_WINDOW = 200.0  # final stretch for the steady-state RMS [time units] (issue 2)
ORBIT_WINDOW = 20.0 / units.TIME_UNIT_S  # paper Fig. S1: peaks over the last 20 s = 62.6 units

# Regime thresholds (non-dimensional), chosen from the paper's description (Fig. 2b, S1):
# "rest" -- the bridge comes to rest: steady RMS below 1e-3 l0 (1 mm; the run starts from 1e-4
#   and a growing oscillation saturates at 1e-2 and more), or the oscillation still decays
#   (RMS over the second half of the window at most half of that over the first half).
# "periodic" -- 1:1 entrained two-step periodic motion: every positive peak of X over the orbit
#   window equal within PERIODIC_SPREAD of their mean (the orbit diagram shows one point).
# "multi-frequency" -- otherwise (several distinct peaks: quasi-periodic or long-period motion).
REST_RMS = onset_rule.REST_RMS
ONSET_LEVEL = onset_rule.ONSET_LEVEL  # envelope of a sinusoid of RMS REST_RMS [l0]
DECAY_RATIO = 0.5
PERIODIC_SPREAD = 0.02
# A run that ended in a fall has no steady state: its regime is "fell".
REGIMES = ("rest", "multi-frequency", "periodic", "fell")


def _window(result: Result, window: float) -> np.ndarray:
    t = result.t
    if t.size == 0:
        raise ResultError("the result has no samples")
    return t >= t[-1] - window - 1e-9


# Onset of sustained growth (crowds that grow during the run; any run): the rule and its
# constants are mjbridge.onset's (one implementation, shared with the engines' stop at the onset).
ONSET_SMOOTH = onset_rule.ONSET_SMOOTH
ONSET_SUSTAIN = onset_rule.ONSET_SUSTAIN
ONSET_KICK = onset_rule.ONSET_KICK


SPAN_PLACES = 97  # a span's deck is read at this many even places, its ends and mid-span included


def deck_place(result: Result) -> tuple[float, int] | None:
    """On a span (a result with modes): the place u* [l0] among ``SPAN_PLACES`` even places
    where the deck, sum_k phi_k(u) q_k, moves most (RMS over the final ``STEADY_WINDOW``), and
    the mode moving it most there (0-based); None on a surface without modes. Mid-span for a
    first sine mode; never the node of a second one, where ``bridge_x`` (mid-span) stays still.
    """
    if result.modes is None:
        return None

    surf = surface_vector(result.scenario)
    places = np.linspace(0.0, float(surf[sp.S_LENGTH]), SPAN_PLACES)
    places[SPAN_PLACES // 2] = 0.5 * surf[sp.S_LENGTH]  # mid-span exactly as bridge_x reads it
    q = result.modes[_window(result, STEADY_WINDOW), :, 0]
    phi = np.array([[sp.span_phi(surf, k, float(u)) for u in places]
                    for k in range(q.shape[1])])
    rms = np.sqrt(np.mean((q @ phi) ** 2, axis=0))
    i = int(np.argmax(rms))
    k = int(np.argmax(np.sqrt(np.mean(q ** 2, axis=0)) * np.abs(phi[:, i])))
    return float(places[i]), k


def deck_signal(result: Result) -> tuple[np.ndarray, np.ndarray, float]:
    """(S,) displacement and velocity of the deck the regime, orbit, spectrum and onset read, and
    its angular frequency [l0, sqrt(g l0), rad per time unit]: X of a bridge; on a span the deck
    at :func:`deck_place`'s u*, with the frequency of the mode moving it most there."""
    where = deck_place(result)
    if where is None:
        b = result.scenario.surface.bridge
        return result.bridge_x, result.bridge_v, onset_rule.bridge_omega(b.stiffness, b.mass)

    u, k = where
    surf = surface_vector(result.scenario)
    phi = np.array([sp.span_phi(surf, j, u) for j in range(result.modes.shape[1])])
    omega = result.scenario.surface.span.span().modes[k].omega
    return result.modes[:, :, 0] @ phi, result.modes[:, :, 1] @ phi, omega


def envelope(result: Result) -> np.ndarray:
    """(S,) amplitude of the deck's oscillation, sqrt(X^2 + (Xdot/omega)^2) [l0]
    (:func:`deck_signal`)."""
    x, v, omega = deck_signal(result)
    return onset_rule.envelope(x, v, omega)


def crowd_size(result: Result) -> np.ndarray:
    """(S,) pedestrians on the deck at each sample: N for P groups; walkers on it otherwise."""
    if not result.scenario.walkers.enabled:
        return np.full(result.t.shape, float(result.scenario.crowd.pedestrians))
    return np.sum(np.isfinite(result.body[:, :, 0]), axis=1).astype(float)


def onset(result: Result) -> dict:
    """Start of the sustained growth of the bridge amplitude that set it in motion
    (:mod:`mjbridge.onset`'s rule; a crossing still above the level at the run's end counts).

    Returns:
        ``{"onset_time", "onset_pedestrians"}`` (None when there is no onset), the time [time
        units] and the crowd size on the deck then [pedestrians].
    """
    none = {"onset_time": None, "onset_pedestrians": None}
    if not surfaces.get(result.scenario.surface.kind).coupled or result.t.size < 3:
        return none
    start = onset_rule.onset_index(result.t, envelope(result), result.scenario.run.sample_interval,
                                   [f.time for f in result.falls])
    if start is None:
        return none
    return {"onset_time": float(result.t[start]),
            "onset_pedestrians": float(crowd_size(result)[start])}


def phases(result: Result) -> np.ndarray:
    """(S, P) step phase of each biped, 2 pi (y - yf) / d [rad] (paper SI S6, eq. 12)."""
    y_rel = result.body[:, :, 1] - result.foot[:, :, 1]
    return 2.0 * np.pi * y_rel / result.step_lengths[None, :]


def lateral_phases(result: Result) -> np.ndarray:
    """(S, P) lateral (sway) phase of each walker [rad]: one cycle per stride, two steps.

    Half the step phase plus pi while the stance foot is on the -x side of the walking line:
    pi (y - yf) / d + pi [foot x < line x]; 0 at mid-stance on a foot to the +x side. Walkers
    on the same foot at the same point of their step share it, walkers in step on opposite feet
    differ by pi (the step phase cannot tell them apart). For the phase oscillators
    (:mod:`mjbridge.walkers.phase`) it is their Theta.
    """
    y_rel = result.body[:, :, 1] - result.foot[:, :, 1]
    left = result.foot[:, :, 0] < result.line_x[None, :]
    return np.pi * y_rel / result.step_lengths[None, :] + np.pi * left


def order_parameter(result: Result) -> np.ndarray:
    """(S,) Kuramoto order parameter r(t) = |mean_j exp(i phi_j)| (paper SI S6, eq. 13)."""
    return _resultant(result, phases(result))


def lateral_order_parameter(result: Result) -> np.ndarray:
    """(S,) order parameter of the lateral phases, r(t) = |mean_j exp(i theta_j)|
    (:func:`lateral_phases`; Strogatz et al. 2005's R)."""
    return _resultant(result, lateral_phases(result))


def _resultant(result: Result, phi: np.ndarray) -> np.ndarray:
    """(S,) |mean over the walkers on the deck of exp(i phi)|."""
    z = np.exp(1j * phi)
    if not result.scenario.walkers.enabled:
        return np.abs(z.mean(axis=1))
    on = np.isfinite(z)  # individual walkers: those on the deck
    count = on.sum(axis=1)
    total = np.where(on, z, 0.0).sum(axis=1)
    return np.abs(np.divide(total, count, out=np.full(total.shape, np.nan, complex),
                            where=count > 0))


def steady_rms(result: Result, window: float = STEADY_WINDOW) -> float:
    """RMS of the bridge displacement over the final ``window`` time units [l0]."""
    x = result.bridge_x[_window(result, window)]
    return float(np.sqrt(np.mean(x**2)))


def orbit_peaks(result: Result, window: float = ORBIT_WINDOW) -> np.ndarray:
    """Positive local maxima of X (:func:`deck_signal`) over the final ``window`` (paper Fig. S1
    orbit diagram) [l0].

    Each peak is refined by a parabola through the sample and its neighbours.
    """
    x = deck_signal(result)[0][_window(result, window)]
    if x.size < 3:
        return np.zeros(0)
    i = np.flatnonzero((x[1:-1] > x[:-2]) & (x[1:-1] >= x[2:]) & (x[1:-1] > 0.0)) + 1
    a, b, c = x[i - 1], x[i], x[i + 1]
    den = a - 2.0 * b + c
    with np.errstate(divide="ignore", invalid="ignore"):
        off = np.where(den != 0.0, 0.5 * (a - c) / den, 0.0)
    return b - 0.25 * (a - c) * off


def classify_regime(result: Result) -> str:
    """``rest``, ``multi-frequency``, ``periodic`` (thresholds above) or ``fell``, read from the
    deck of :func:`deck_signal` (on a span: where it moves most)."""
    if result.falls and not result.scenario.walkers.enabled:  # a walker stepping off ends nothing
        return "fell"
    if not surfaces.get(result.scenario.surface.kind).coupled:
        return "rest" if steady_rms(result) < REST_RMS else "multi-frequency"
    sel = _window(result, STEADY_WINDOW)
    x = deck_signal(result)[0][sel]
    rms = float(np.sqrt(np.mean(x**2)))
    half = x.size // 2
    first = float(np.sqrt(np.mean(x[:half] ** 2))) if half else rms
    second = float(np.sqrt(np.mean(x[half:] ** 2))) if half else rms
    if rms < REST_RMS or second <= DECAY_RATIO * first:
        return "rest"
    peaks = orbit_peaks(result)
    if peaks.size >= 2 and (peaks.max() - peaks.min()) <= PERIODIC_SPREAD * peaks.mean():
        return "periodic"
    return "multi-frequency"


def dominant_frequency(result: Result, window: float = STEADY_WINDOW) -> float:
    """Frequency of the largest peak of the deck's spectrum (:func:`deck_signal`) over the final
    window [1/time unit]."""
    return peak_frequency(deck_signal(result)[0][_window(result, window)],
                          result.scenario.run.sample_interval)


def peak_frequency(x: np.ndarray, dt: float) -> float:
    """Frequency of the largest peak of the spectrum of samples ``x`` spaced ``dt`` (0 for fewer
    than 8 samples or a constant) [1/time unit]."""
    x = x - x.mean()
    if x.size < 8 or not np.any(x):
        return 0.0
    n = 8 * x.size  # zero padding interpolates the spectrum
    spec = np.abs(np.fft.rfft(x * np.hanning(x.size), n))
    freq = np.fft.rfftfreq(n, dt)
    return float(freq[1:][np.argmax(spec[1:])])


def spectrum(result: Result, window: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """One-sided amplitude spectrum of X (:func:`deck_signal`) over the final window:
    ``(frequency, amplitude)``."""
    sel = _window(result, result.t[-1] if window is None else window)
    x = deck_signal(result)[0][sel]
    x = x - x.mean()
    dt = result.scenario.run.sample_interval
    amp = 2.0 * np.abs(np.fft.rfft(x)) / max(x.size, 1)
    return np.fft.rfftfreq(x.size, dt), amp


def step_widths(result: Result) -> tuple[np.ndarray, np.ndarray]:
    """Step width of every step: ``(time, width)`` [time units, l0].

    The width of a step is the lateral distance between the new footprint and the previous one
    of the same biped (surface frame). The first step of each biped has no predecessor in the
    table and uses its initial stance foot (the first sample's; on its walking line for the
    paper's biped).
    """
    times, widths = [], []
    for j in range(result.groups):
        rows = result.steps_of(j)
        if rows.size == 0:
            continue
        first = result.foot[0, j, 0] if result.foot.shape[0] else result.line_x[j]
        if not math.isfinite(first):  # a walker who arrived later starts on its walking line
            first = result.line_x[j]
        xs = np.concatenate([[first], rows[:, 2]])
        times.append(rows[:, 0])
        widths.append(np.abs(np.diff(xs)))
    if not times:
        return np.zeros(0), np.zeros(0)
    t = np.concatenate(times)
    w = np.concatenate(widths)
    order = np.argsort(t, kind="stable")
    return t[order], w[order]


def step_width_stats(result: Result, window: float = STEADY_WINDOW) -> dict:
    """Mean, s.d. and maximum step width over the final ``window`` [l0], and the step count."""
    t, w = step_widths(result)
    sel = t >= result.end_time - window
    w = w[sel]
    if w.size == 0:
        return {"mean": 0.0, "sd": 0.0, "max": 0.0, "steps": 0}
    return {"mean": float(w.mean()), "sd": float(w.std()), "max": float(w.max()),
            "steps": int(w.size)}


def summary(result: Result) -> dict:
    """Headline numbers of a run (non-dimensional): ``order_parameter`` of the step phases,
    ``lateral_order_parameter`` of the lateral (sway) phases (the phase model's R).

    A run that fell before its first sample has no time series: its RMS, order parameters and
    dominant frequency are NaN and its regime is ``fell``.

    A run that stopped before its ``run.duration`` (a P group's fall) says so in
    ``ended_early`` (``{"time", "reason"}``, else None); its ``pedestrians_final`` is then None
    (the crowd never reached the end) and ``pedestrians_at_end_time`` the crowd when it
    stopped; its RMS and order parameters are of the time simulated, up to ``end_time``.
    """
    if result.t.size == 0:
        out = {"bridge_rms": math.nan, "order_parameter": math.nan,
               "order_parameter_mean": math.nan, "lateral_order_parameter": math.nan,
               "lateral_order_parameter_mean": math.nan,
               "regime": "fell" if result.falls else "rest",
               "dominant_frequency": math.nan, "orbit_peaks": []}
    else:
        r = order_parameter(result)
        lat = lateral_order_parameter(result)
        steady = _window(result, STEADY_WINDOW)
        out = {
            "bridge_rms": steady_rms(result),
            "order_parameter": float(r[-1]) if r.size else math.nan,
            "order_parameter_mean": float(r[steady].mean()) if r.size else math.nan,
            "lateral_order_parameter": float(lat[-1]) if lat.size else math.nan,
            "lateral_order_parameter_mean": float(lat[steady].mean()) if lat.size else math.nan,
            "regime": classify_regime(result),
            "dominant_frequency": dominant_frequency(result),
            "orbit_peaks": orbit_peaks(result).tolist(),
        }
        where = deck_place(result)
        if where is not None:  # a span: bridge_rms is mid-span's; where its deck moves most
            x = deck_signal(result)[0][steady]
            out["deck_place"] = where[0]
            out["deck_place_rms"] = float(np.sqrt(np.mean(x**2)))
    out.update({
        "step_width": step_width_stats(result),
        "fallen": [f.to_dict() for f in result.falls],
        "end_time": result.end_time,
        "footsteps": int(result.footsteps.shape[0]),
    })
    size = crowd_size(result)
    if size.size:
        at_end = float(size[-1])
    else:  # no samples: a P-group crowd is its N throughout; individual walkers unknown
        at_end = (math.nan if result.scenario.walkers.enabled
                  else float(result.scenario.crowd.pedestrians))
    early = result.ended_early
    out["ended_early"] = early
    out["pedestrians_final"] = None if early else at_end
    out["pedestrians_at_end_time"] = at_end
    out.update(onset(result))
    return out

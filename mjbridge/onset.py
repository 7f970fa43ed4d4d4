"""The onset rule: where the sustained growth of the deck's amplitude that set it in motion began.

One implementation, used on a saved run (:func:`mjbridge.analysis.measures.onset`) and during a
run by the engines' stop at the onset (``walkers.stop_at_onset``, :class:`OnsetWatch`).

On the deck's envelope A(t) = sqrt(X^2 + (Xdot / omega)^2), exact for harmonic motion at the
natural frequency omega and independent of the sampling:

* L(t) = mean of log A over the trailing ``ONSET_SMOOTH`` time units (~20 bridge periods);
* the deck is in motion once exp(L) reaches ``ONSET_LEVEL`` (the amplitude of a sinusoid of the
  "rest" RMS, ``REST_RMS``) and stays there for ``ONSET_SUSTAIN`` time units, or, in a saved run
  only, to the run's end (a crossing still above the level when the run ended counts there,
  unconfirmed);
* the onset is where the growth that got it there began: the minimum of exp(L) before that
  crossing. A walker stepping off (a fall) kicks the deck; where the kick multiplies exp(L) by
  more than ``ONSET_KICK``, the minimum is sought only from 2 ``ONSET_SMOOTH`` after the fall
  (when the kick has left both windows): what came before was that walker's own swaying.

Everything the rule reads at a sample lies at or before it, except the end-of-run case: a run
stopped at the sample where a sustained crossing is confirmed (:class:`OnsetWatch`) therefore
finds the onset of the same run continued to its end, at the same sample. A run stopped there is
truncated: its end is not a steady state (its regime and final RMS describe the growth, not where
it led).

This module sits below the engines (numpy only).
"""

from __future__ import annotations

import math

import numpy as np

from mjbridge.errors import MjbridgeError

REST_RMS = 1e-3  # "rest": steady RMS below 1 mm (mjbridge.analysis.measures' regimes) [l0]
ONSET_LEVEL = math.sqrt(2.0) * REST_RMS  # envelope of a sinusoid of RMS REST_RMS [l0]
ONSET_SMOOTH = 60.0  # [time units]
ONSET_SUSTAIN = 300.0  # [time units]
ONSET_KICK = 3.0
ONSET_FOUND = "onset found"  # the reason a run stopped at its onset ended (Result.ended_early)


def bridge_omega(stiffness: float, mass: float) -> float:
    """The point-mass deck's angular frequency [rad per time unit] (1 for a deck without a
    spring, where the envelope is then |X| and |Xdot| combined at unit frequency)."""
    return math.sqrt(stiffness / mass) if stiffness > 0.0 else 1.0


def envelope(x: np.ndarray, v: np.ndarray, omega: float) -> np.ndarray:
    """(S,) sqrt(x^2 + (v / omega)^2) [l0] (elementwise: a prefix's is the whole's prefix)."""
    return np.sqrt(x**2 + (v / omega) ** 2)


def window(dt: float) -> int:
    """Samples in the smoothing window at sample interval ``dt``."""
    return max(int(round(ONSET_SMOOTH / dt)), 1)


def sustain(dt: float) -> int:
    """Samples a crossing must stay above the level at sample interval ``dt``."""
    return int(round(ONSET_SUSTAIN / dt))


def _log(a: np.ndarray) -> np.ndarray:
    return np.log(np.maximum(a, 1e-300))


def onset_index(t: np.ndarray, a: np.ndarray, dt: float, fall_times, *,
                to_end: bool = True) -> int | None:
    """The sample index of the onset (rule above), or None.

    Args:
        t: (S,) sample times [time units]; a: (S,) the deck's envelope there [l0].
        dt: the sample interval [time units].
        fall_times: the run's falls' times [time units].
        to_end: a crossing still above the level at the last sample counts though not
            sustained (a saved run's end); False: only a sustained one (a run going on).
    """
    k = window(dt)
    n = a.size
    if n < 3 or n < 2 * k + 1:
        return None
    c = np.concatenate([[0.0], np.cumsum(_log(a))])
    smooth = np.full(n, -np.inf)
    smooth[k - 1:] = (c[k:] - c[:-k]) / k
    above = smooth >= math.log(ONSET_LEVEL)
    need = sustain(dt)
    cross = None
    i = 0
    while i < n:
        if not above[i]:
            i += 1
            continue
        j = i
        while j < n and above[j]:
            j += 1
        if j - i >= need or (to_end and j == n):
            cross = i
            break
        i = j
    if cross is None:
        return None
    first = k - 1
    for when in fall_times:
        before = int(np.searchsorted(t, when))
        after = int(np.searchsorted(t, when + 2.0 * ONSET_SMOOTH))
        if after <= cross and smooth[after] - smooth[max(before - 1, 0)] > math.log(ONSET_KICK):
            first = max(first, after)
    return first + int(np.argmin(smooth[first:cross + 1]))


class OnsetWatch:
    """The onset rule during a run, sample by sample: says at which sample a sustained crossing
    is confirmed, where the run may stop (its onset then that of the whole run).

    Each sample costs O(1): its envelope, the running sum of log A and the count of samples
    above the level in a row. When that count reaches the sustain, the rule
    (:func:`onset_index`, sustained crossings only) is applied once to the samples so far,
    which decides; were it ever to disagree (the running sum is the same sequential sum as the
    rule's, so it does not), the next try is a sustain later.

    Attributes:
        n: samples fed so far.
        stop: the sample at which the onset was confirmed, or None.
        onset: the onset's sample index, or None.
    """

    def __init__(self, dt: float, omega: float, capacity: int = 1024):
        self.dt = dt
        self.omega = omega
        self.k = window(dt)
        self.need = sustain(dt)
        self.level = math.log(ONSET_LEVEL)
        self.n = 0
        self.run = 0
        self.retry = 0
        self.stop: int | None = None
        self.onset: int | None = None
        self._t = np.zeros(capacity)
        self._a = np.zeros(capacity)
        self._c = np.zeros(capacity + 1)  # c[i] = sum of log A over samples < i

    def next_stop(self) -> int:
        """The first sample at which a sustained crossing could be confirmed (the run must
        not go past it without feeding it)."""
        if self.run >= self.need:
            return max(self.n, self.retry)
        return self.n - 1 + max(self.need - self.run, 1)

    def _grow(self, m: int) -> None:
        size = self._t.size
        if self.n + m <= size:
            return
        new = max(2 * size, self.n + m)
        for name in ("_t", "_a"):
            old = getattr(self, name)
            arr = np.zeros(new)
            arr[:self.n] = old[:self.n]
            setattr(self, name, arr)
        c = np.zeros(new + 1)
        c[:self.n + 1] = self._c[:self.n + 1]
        self._c = c

    def feed(self, t: np.ndarray, x: np.ndarray, v: np.ndarray, fall_times) -> bool:
        """Take the samples after the last fed (times ``t``, deck ``x``, ``v``) and the run's
        falls so far; True once the onset is confirmed (at :attr:`stop`, which is then the
        last sample fed: the engine stops there)."""
        if self.stop is not None:
            raise MjbridgeError("the onset watch was fed after the onset was confirmed")
        m = t.size
        if m == 0:
            return False
        self._grow(m)
        n0 = self.n
        a = envelope(x, v, self.omega)
        self._t[n0:n0 + m] = t
        self._a[n0:n0 + m] = a
        acc = np.cumsum(np.concatenate([[self._c[n0]], _log(a)]))  # the rule's sequential sum
        self._c[n0 + 1:n0 + m + 1] = acc[1:]
        self.n = n0 + m
        k, c = self.k, self._c
        for i in range(n0, n0 + m):
            if i >= k - 1 and (c[i + 1] - c[i + 1 - k]) / k >= self.level:
                self.run += 1
            else:
                self.run = 0
            if self.run >= self.need and i >= self.retry:
                at = onset_index(self._t[:i + 1], self._a[:i + 1], self.dt, fall_times,
                                 to_end=False)
                if at is None:
                    self.retry = i + self.need
                    continue
                if i != self.n - 1:
                    raise MjbridgeError(f"the onset was confirmed at sample {i}, before the last "
                                     f"fed ({self.n - 1}): the run went past its stop")
                self.stop, self.onset = i, at
                return True
        return False

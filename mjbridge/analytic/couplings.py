"""Which coupling of a heel strike to the rest of the crowd a run takes on the analytic engine
(:mod:`mjbridge.analytic.engine`): one rule for P-group crowds on the bridge or a span and for
individual walkers crossing a span. The lateral models' deck integrator
(:mod:`mjbridge.analytic.deck`) takes its footfalls' deferred coupling from the same
:data:`DEFERRED_FROM` walkers on."""

from __future__ import annotations

import math

from mjbridge.errors import MjbridgeError
from mjbridge.params import Scenario

# From this many groups (or walkers crossing a span) on, a recorded run on the bridge or a span
# takes the deferred coupling (mjbridge.analytic.engine's docstring). Below it the exact handling
# costs about as much per biped (32 us per biped per time unit at P = 16, benchmarks/README.md)
# and stays the reference of every test.
DEFERRED_FROM = 32
COUPLINGS = ("auto", "exact", "deferred")
DECKS = ("bridge", "span")  # the surfaces that move with the crowd


def on_grid(x: float, h: float) -> bool:
    """Whether ``x`` is a whole number of steps ``h`` (False for a count beyond any run's)."""
    n = x / h
    return math.isfinite(n) and n < 1e15 and abs(n - round(n)) <= 1e-6


def coupling(scenario: Scenario, groups: int, record: bool, choice: str = "auto") -> str:
    """The coupling a run of ``groups`` bipeds takes: ``choice`` unless ``auto`` (module
    docstring).

    Raises:
        MjbridgeError: ``deferred`` asked for a run it cannot take (not the bridge, not
            the bridge or a span, not recorded, or samples or duration off the time grid).
    """
    if choice not in COUPLINGS:
        raise MjbridgeError(f"unknown coupling {choice!r}; choose from {', '.join(COUPLINGS)}")
    h = scenario.run.timestep
    fits = (scenario.surface.kind in DECKS and record
            and on_grid(scenario.run.sample_interval, h) and on_grid(scenario.run.duration, h))
    if choice == "deferred" and not fits:
        raise MjbridgeError("the deferred coupling runs recorded crowds on the bridge or a "
                            "span whose run.sample_interval and run.duration are whole "
                            "multiples of run.timestep")
    if choice == "auto":
        return "deferred" if fits and groups >= DEFERRED_FROM else "exact"
    return choice

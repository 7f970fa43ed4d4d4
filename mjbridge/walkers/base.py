"""The walker-model interface: what every pedestrian model on the deck declares.

A walker model's declaration is one module holding its parameters (with their sources and
distributions), its state layout, its laws (the compiled kernels of a lateral model, closed
forms) and the names of the engine modules that run it; it subclasses :class:`WalkerModel` and
is declared once in :data:`mjbridge.walkers.WALKERS`. It runs nothing: the engines run it
(:func:`mjbridge.engines.simulate` hands a run to the module :attr:`WalkerModel.runs` names),
and the analyses drive the engines (damping and Floquet multipliers by simulation,
:mod:`mjbridge.analysis.damping`). Everything that compares models (``mjbridge walkers``,
``damping``, ``critical``, ``reproduce models``) goes through this interface and those two.

The lateral (1-D) models' kernels have the signatures below (:data:`FORCE_SIG`,
:data:`RATES_SIG`, :data:`EVENT_SIG`, :data:`SHIFT_SIG`; documented in
:mod:`mjbridge.analytic.deck`, whose integrator runs them), and individual walkers walk on
and off by :func:`schedule`.

Units are mjbridge's non-dimensional ones (:mod:`mjbridge.units`: m_h = 70 kg, l0 = 1 m, g);
the sources' SI values are converted where the parameters are defined and shown in SI by
:meth:`WalkerModel.parameters`.
"""

from __future__ import annotations

import dataclasses
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numba import types

from mjbridge.errors import ScenarioError

if TYPE_CHECKING:  # pragma: no cover
    from mjbridge.params import BridgeParams, Scenario

PHASES = ("splay", "in-step")  # Floquet arrangements of identical walkers' footfalls
METHODS_DAMPING = ("simulation", "closed-form")

# The lateral models' compiled kernels: force(w, p) -> F, rates(w, p, deck, dw),
# event(w, p, deck, rec) -> t_next, shift(w, p, dx, dv) (mjbridge.analytic.deck documents them)
_vec = types.float64[::1]
_mat = types.float64[:, ::1]
FORCE_SIG = types.float64(_vec, _vec)
RATES_SIG = types.void(_vec, _vec, _vec, _vec)
EVENT_SIG = types.float64(_vec, _vec, _vec, _vec)
SHIFT_SIG = types.void(_vec, _vec, types.float64, types.float64)
DECK_SIZE = 6  # entries of the deck vector the kernels read (t, X, Xdot, Xddot, C, Cacc)


@dataclass(frozen=True)
class Kernels:
    """A lateral model's compiled kernels (signatures :data:`FORCE_SIG`, :data:`RATES_SIG`,
    :data:`EVENT_SIG`, :data:`SHIFT_SIG`)."""

    force: object
    rates: object
    event: object
    shift: object


def schedule(scenario) -> tuple[np.ndarray, np.ndarray]:
    """(arrival, departure) times of the scenario's individual walkers (``[walkers]``), in
    arrival order [time units]; departure inf for a walker who stays.

    The k-th departure takes off the k-th walker to have come (a lateral walker does not fall
    off the deck); a departure at or before its walker's arrival is refused.
    """
    span_refusals(scenario)
    wp = scenario.walkers
    arrive = wp.arrival_times(scenario.run.duration, scenario.crowd.pedestrians)
    depart = np.full(arrive.size, math.inf)
    gone = np.asarray(wp.departures, dtype=float)
    depart[:gone.size] = gone
    early = np.flatnonzero(depart <= arrive)
    if early.size:
        k = int(early[0])
        raise ScenarioError(f"walkers.departures[{k}] = {depart[k]:g} is not after the arrival "
                            f"of walker {k} ({arrive[k]:g}), whom it would take off the deck")
    return arrive, depart


def span_refusals(scenario) -> None:
    """What a span does not take under the lateral models: set departures (walkers leave it at
    y = L) and TMDs (their engines carry none; the biped's do)."""
    if scenario.surface.kind == "span" and scenario.surface.span.tmd_list():
        raise ScenarioError(f"TMDs on a span are simulated with the biped walkers only, not "
                            f"with the {scenario.walker.model} model")
    if scenario.surface.kind == "span" and scenario.walkers.enabled \
            and scenario.walkers.departures:
        raise ScenarioError("walkers.departures: on a span the walkers leave where they pass "
                            "its far end (y = L, L / biped.speed after arrival); remove them")


@dataclass(frozen=True)
class Parameter:
    """One parameter of a walker model, as ``mjbridge walkers`` lists it.

    Attributes:
        name: the setting's name in the scenario's ``[walker]`` table.
        value: its value in mjbridge's units.
        unit: its unit in mjbridge's units (e.g. ``l0``, ``1/time unit``, ``1``).
        si: the value in SI (or the source's unit), as text with its unit.
        spread: how non-identical walkers draw it (e.g. ``normal, sd 0.092 m``) or ``-``.
        source: where the value comes from.
    """

    name: str
    value: Any
    unit: str
    si: str
    spread: str
    source: str


@dataclass(frozen=True)
class Damping:
    """Mean lateral force of one walker on a deck moving as X = A sin(2 pi f t).

    ``F = -c Xdot - m_add Xddot + (other frequencies)``: ``c = -<F Xdot>/<Xdot^2>``,
    ``m_add = -<F Xddot>/<Xddot^2>`` per walker (negative c feeds energy into the deck).

    Attributes:
        damping: c [m_h / time unit] per walker.
        added_mass: m_add [m_h] per walker.
        error: an estimate of the statistical / truncation error of ``damping`` [m_h / time
            unit] (0 for a closed form).
        method: ``simulation`` or ``closed-form``.
        details: model-specific numbers (run length, walkers averaged, ...).
    """

    damping: float
    added_mass: float
    error: float
    method: str
    details: dict = dataclasses.field(default_factory=dict)


class WalkerModel(ABC):
    """A pedestrian model that walks on mjbridge's surfaces (its declaration).

    Class attributes:
        name: registry name (``--walker NAME``).
        title: one line naming the model and its source.
        source: full citation(s).
        runs: the engines that simulate it, each with the module that runs it there (a module
            of that engine's package with ``simulate(model, scenario, *, progress)``; the
            analytic one also ``deck_run``), or None where the engine's own crowd is the model
            (the biped: :meth:`mjbridge.core.Engine.simulate`). Imported by name on first use
            (:func:`mjbridge.engines.runner`).
        engines: the engines that simulate it (``analytic``, ``accurate``, ``mujoco``): the
            names in :attr:`runs`, in order (set from it).
        phases: the Floquet arrangements it supports (subset of :data:`PHASES`).
        closed_form: whether the source gives a closed form for the damping.
        falls: why the model's walkers cannot fall, or None where they can (a fall of a P
            group ends the run; an individual walker who falls leaves the deck).
        Params: frozen dataclass of its settings (scenario ``[walker]`` table), defaults from
            the source, in mjbridge's units.
    """

    name: ClassVar[str]
    title: ClassVar[str]
    source: ClassVar[str]
    runs: ClassVar[dict[str, str | None]]
    engines: ClassVar[tuple[str, ...]]
    phases: ClassVar[tuple[str, ...]] = ()
    closed_form: ClassVar[bool] = False
    falls: ClassVar[str | None] = None
    Params: ClassVar[type]

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "runs" in cls.__dict__:  # one source: the engines are the ones that run it
            cls.engines = tuple(cls.runs)

    @abstractmethod
    def parameters(self, params) -> list[Parameter]:
        """The model's parameters with units, SI values, spreads and sources."""

    def closed_form_damping(self, scenario: Scenario, frequency: float,
                            amplitude: float) -> Damping:
        """Damping and added mass per walker on a deck moving as ``A sin(2 pi f t)`` from the
        model's closed form (where :attr:`closed_form`; no engine runs). By simulation:
        :func:`mjbridge.analysis.damping.damping`.

        Args:
            scenario: supplies the walker settings (``scenario.walker``) and the seed.
            frequency: deck frequency f [cycles per time unit].
            amplitude: deck amplitude A [l0].
        """
        raise ScenarioError(f"walker model {self.name!r} has no closed form for its damping "
                            "(use --method simulation)")

    def map_multipliers(self, scenario: Scenario, bridge: BridgeParams, n: int,
                        phases: str) -> np.ndarray:
        """Floquet multipliers of ``n`` identical walkers coupled to ``bridge`` from the model's
        own step map (no engine runs); a model whose map is its engine's section map (the
        biped) has them from :func:`mjbridge.analysis.damping.multipliers`.

        Args:
            phases: ``splay`` (footfalls evenly spread over the step period) or ``in-step``.

        Returns:
            The multipliers, largest modulus first.
        """
        raise ScenarioError(f"walker model {self.name!r} has no Floquet map "
                            f"({phases} phases); use --method damping or simulation")

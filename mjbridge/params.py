"""Parameters and scenarios: frozen dataclasses, every field non-dimensional with its unit.

Units (see :mod:`mjbridge.units`): mass in human masses ``m_h`` (70 kg), length in leg lengths
``l0`` (1 m), time in ``sqrt(l0/g)`` (0.3193 s), speed in ``sqrt(g l0)`` (3.13 m/s).

A :class:`Scenario` is everything a run needs. It validates itself on construction (a
:class:`~mjbridge.errors.ScenarioError` with a clear message, never a NaN later), converts to and
from plain dicts, and is written to / read from TOML or JSON files. Its random numbers come only
from :meth:`Scenario.rng`, a generator seeded by ``crowd.seed``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from mjbridge import units
from mjbridge.checks import choice as _choice
from mjbridge.checks import finite as _finite
from mjbridge.checks import integer as _integer
from mjbridge.checks import non_negative as _non_negative
from mjbridge.checks import positive as _positive
from mjbridge.checks import set_field as _set
from mjbridge.checks import shown as _shown
from mjbridge.engine_table import ENGINES
from mjbridge.errors import ScenarioError
from mjbridge.files import read_table, write_text
from mjbridge.surfaces import SURFACES
from mjbridge.surfaces.bridge import BridgeParams  # noqa: F401  (mjbridge.BridgeParams)
from mjbridge.surfaces.treadmill import TreadmillParams  # noqa: F401  (mjbridge.TreadmillParams)
from mjbridge.walkers import WALKERS, get

# the biped's settings ([biped], [gains]) are its walker model's declaration
from mjbridge.walkers.biped import (  # noqa: F401  (mjbridge.BipedParams, mjbridge.Gains)
    SPEED_RELATIONS,
    BipedParams,
    Gains,
    SpeedRelation,
)

MEASURE_AT = ("midstance", "step_end")
X_ERROR_REFERENCES = ("stance_foot", "walking_line")
FOOT_REFERENCES = ("stance_foot", "body")
STEP_ENDS = ("leg_length", "duration", "forward_position")
# Largest crowd: a footbridge mode carries thousands of pedestrians (the Millennium Bridge about
# 2000 on its opening day, paper SI S7); a million is 400 times the paper's largest crowd and the
# crowd then outweighs the bridge mode ~600 times, beyond which the coupled equations lose their
# precision (the MuJoCo engine's mass matrix becomes singular at 1e30).
MAX_PEDESTRIANS = 1e6
MAX_SAMPLES = 5e7  # saved samples of one run (memory is checked separately, mjbridge.limits)
# Integration steps of one run: 1e9 steps of one biped take about an hour on the fast path; a
# smaller timestep would never finish (1e-308 asks for 4e310 steps).
MAX_STEPS = 1e9


@dataclass(frozen=True)
class ControllerOptions:
    """Formulation choices the paper leaves open (MODEL.md, every **option**).

    Attributes:
        measure_at: ``midstance`` (when the body passes over the stance foot, default) or
            ``step_end`` (just before the step ends; needs a ``step_end`` other than
            ``leg_length``, since the geometric guard depends on the planned foot).
        x_error_reference: lateral position error relative to the ``stance_foot`` (default) or to
            the biped's ``walking_line`` (its initial lane), both in the surface frame.
        velocity_weight: w in ``xdot_err = xdot - w * Xdot`` [1]; 0.5 is the mean of the
            velocity relative to earth and to the surface (paper, Methods).
        foot_reference: the next foot is planned relative to the ``stance_foot`` (default) or to
            the ``body``'s position in the surface frame.
        step_end: the step ends when the body comes within one ``leg_length`` of the planned foot
            (geometric heel strike, default), after a fixed ``duration`` (the nominal step time)
            or at a ``forward_position`` (half the planned step past the stance foot).
    """

    measure_at: str = "midstance"
    x_error_reference: str = "stance_foot"
    velocity_weight: float = 0.5
    foot_reference: str = "stance_foot"
    step_end: str = "leg_length"

    def __post_init__(self):
        _choice("controller.measure_at", self.measure_at, MEASURE_AT)
        _choice("controller.x_error_reference", self.x_error_reference, X_ERROR_REFERENCES)
        _set(self, "velocity_weight", _finite("controller.velocity_weight", self.velocity_weight))
        _choice("controller.foot_reference", self.foot_reference, FOOT_REFERENCES)
        _choice("controller.step_end", self.step_end, STEP_ENDS)
        if self.measure_at == "step_end" and self.step_end == "leg_length":
            raise ScenarioError(
                "controller.measure_at = 'step_end' needs controller.step_end = 'duration' or "
                "'forward_position': the leg-length guard depends on the foot being planned"
            )


def _surface_post_init(self) -> None:
    _choice("surface.kind", self.kind, tuple(SURFACES))


# What the bipeds walk on: ``kind`` and one settings section per surface kind that has settings
# (``surface.bridge``, ``surface.treadmill``, ...), from the surface registry.
SurfaceParams = dataclasses.make_dataclass(
    "SurfaceParams",
    [("kind", str, field(default="bridge"))]
    + [(name, s.params, field(default_factory=s.params))
       for name, s in SURFACES.items() if s.params is not None],
    frozen=True,
    namespace={"__post_init__": _surface_post_init, "__module__": __name__},
)
SurfaceParams.__doc__ = (
    "What the bipeds walk on.\n\nAttributes:\n    kind: "
    + "; ".join(f"``{n}`` ({s.description})" for n, s in SURFACES.items())
    + ".\n    <kind>: that kind's settings (used when ``kind`` is it).\n")


@dataclass(frozen=True)
class CrowdParams:
    """The crowd: N effective pedestrians simulated as P bipeds of N/P pedestrians each.

    Attributes:
        pedestrians: N, effective number of pedestrians [count].
        groups: P, number of simulated bipeds [count]; 1 <= P <= N.
        frequency_sd: standard deviation of each biped's nominal step frequency about
            ``biped.step_frequency`` [1/sqrt(l0/g)]; 0 = identical walkers, 0.02 in the paper.
        seed: seed of the scenario's random generator (phases, step frequencies).
        lane_spacing: lateral distance between the bipeds' walking lines [l0]; it only spreads
            the crowd out for viewing (a lateral offset does not change the dynamics).
    """

    pedestrians: float = 1.0
    groups: int = 1
    frequency_sd: float = 0.0
    seed: int = 0
    lane_spacing: float = 0.8

    def __post_init__(self):
        _set(self, "pedestrians", _positive("crowd.pedestrians", self.pedestrians))
        if self.pedestrians > MAX_PEDESTRIANS:
            raise ScenarioError(
                f"crowd.pedestrians {self.pedestrians:g} is more than {MAX_PEDESTRIANS:g}: no "
                "footbridge carries such a crowd (the Millennium Bridge about 2000), and the "
                "coupled equations lose their precision beyond it")
        _set(self, "groups", _integer("crowd.groups", self.groups, 1))
        if self.groups > self.pedestrians:
            raise ScenarioError(
                f"crowd.groups ({self.groups:.6g}) cannot exceed crowd.pedestrians "
                f"({self.pedestrians:g}): each simulated biped carries N/P >= 1 pedestrians"
            )
        _set(self, "frequency_sd", _non_negative("crowd.frequency_sd", self.frequency_sd))
        _set(self, "seed", _integer("crowd.seed", self.seed, 0))
        _set(self, "lane_spacing", _non_negative("crowd.lane_spacing", self.lane_spacing))

    @property
    def group_mass_factor(self) -> float:
        """Pedestrians per simulated biped, N/P [count]."""
        return self.pedestrians / self.groups


# Individual walkers' parameter spreads (sources; non-dimensional as everywhere here).
# Body mass: normal, s.d. 10 kg (Belykh et al., Nat. Commun. 12 (2021) 7223, Methods: m ~ N(76.9,
# 10) kg). The mean stays the scenario's pedestrian mass (70 kg, the paper's m_h) so that a crowd
# of individual walkers is the paper's crowd with spread: 10 kg -> 10/70 m_h.
WALKER_MASS_SD = 10.0 / units.HUMAN_MASS_KG
# Step frequency: normal, s.d. 0.02 per time unit (the paper, Methods: "a normal distribution with
# a standard deviation of 0.02 (non-dimensional) about the mean frequency"). Strogatz et al. 2005
# (SI) use 0.63 rad/s for the lateral frequency, i.e. 0.2 Hz = 0.064 per time unit for the step
# frequency: set walkers.frequency_sd to use theirs.
WALKER_FREQUENCY_SD = 0.02
# Walking speed: no spread by default. No source found for the spread of walking speed at the
# paper's gait (0.94 m/s) that is consistent with the biped's fixed controller gains.
WALKER_SPEED_SD = 0.0


def _numbers(name: str, values: Any) -> tuple[float, ...]:
    if isinstance(values, (str, bytes, dict)) or not hasattr(values, "__iter__"):
        raise ScenarioError(f"{name} must be a list of numbers, got {_shown(values)}")
    if hasattr(values, "__len__") and len(values) > MAX_PEDESTRIANS:
        raise ScenarioError(f"{name} has {len(values)} entries, more than {MAX_PEDESTRIANS:g} (one "
                            "per walker; the crowd limit)")
    return tuple(_non_negative(f"{name}[{i}]", v) for i, v in enumerate(values))


def _times(name: str, values: Any) -> tuple[float, ...]:
    out = _numbers(name, values)
    if any(b < a for a, b in zip(out, out[1:], strict=False)):
        raise ScenarioError(f"{name} must be in increasing order")
    return out


@dataclass(frozen=True)
class WalkerParams:
    """Individual walkers: every pedestrian simulated (P = N), joining the deck during the run.

    Off by default: the paper's crowd of P identical-mass groups (``[crowd]``). With
    ``individual`` (or a ``ramp`` or ``arrivals``), each walker is one biped of one pedestrian's
    mass with its own mass, step frequency and speed drawn from the spreads below (seeded by
    ``crowd.seed``), arriving at a uniformly random phase of its own gait. ``crowd.groups`` and
    ``crowd.frequency_sd`` are then not used; ``crowd.pedestrians`` is the crowd size when no
    schedule is given.

    Attributes:
        individual: simulate every walker on its own.
        ramp: ``(start, add, every)``: ``start`` walkers at t = 0 and ``add`` more at every
            multiple of ``every`` [time units] before the end of the run (Arup's crowd test).
        arrivals: explicit arrival times, one per walker [time units] (instead of a ramp).
        departures: departure times [time units]: the k-th departure takes off the deck the
            walker who arrived k-th and is still on it (walkers leave in the order they came).
        mass_sd: s.d. of the walkers' masses about ``biped.pedestrian_mass`` [m_h]
            (source: ``WALKER_MASS_SD``).
        frequency_sd: s.d. of the nominal step frequencies about ``biped.step_frequency``
            [1/time unit] (source: ``WALKER_FREQUENCY_SD``).
        speed_sd: s.d. of the walking speeds about ``biped.speed`` [sqrt(g l0)]
            (``WALKER_SPEED_SD``: no source, 0).
        stop_at_onset: end the run at the sample where the onset rule (:mod:`mjbridge.onset`)
            confirms a sustained crossing of the deck's envelope, as Arup's test stopped adding
            people once the deck moved (a ``ramp`` or ``arrivals`` on the point-mass deck,
            ``surface.kind = "bridge"``; the biped on the analytic or mujoco engine). Its onset
            is the whole run's; the result says why it ended (``Result.ended_early``).
    """

    individual: bool = False
    ramp: tuple[float, ...] = ()
    arrivals: tuple[float, ...] = ()
    departures: tuple[float, ...] = ()
    mass_sd: float = WALKER_MASS_SD
    frequency_sd: float = WALKER_FREQUENCY_SD
    speed_sd: float = WALKER_SPEED_SD
    stop_at_onset: bool = False

    def __post_init__(self):
        if not isinstance(self.stop_at_onset, bool):
            raise ScenarioError(f"walkers.stop_at_onset must be true or false, got "
                                f"{_shown(self.stop_at_onset)}")
        if not isinstance(self.individual, bool):
            raise ScenarioError(f"walkers.individual must be true or false, got "
                                f"{self.individual!r}")
        ramp = _numbers("walkers.ramp", self.ramp)
        if ramp:
            if len(ramp) != 3:
                raise ScenarioError("walkers.ramp must be three numbers start, add, every")
            start, add, every = ramp
            for name, v in (("start", start), ("add", add)):
                if int(v) != v:
                    raise ScenarioError(f"walkers.ramp {name} must be a whole number, got {v:g}")
            if every <= 0.0:
                raise ScenarioError(f"walkers.ramp every must be positive, got {every:g}")
            if start + add < 1:
                raise ScenarioError("walkers.ramp brings no walkers (start and add are 0)")
        object.__setattr__(self, "ramp", ramp)
        object.__setattr__(self, "arrivals", _times("walkers.arrivals", self.arrivals))
        object.__setattr__(self, "departures", _times("walkers.departures", self.departures))
        if ramp and self.arrivals:
            raise ScenarioError("give walkers.ramp or walkers.arrivals, not both")
        if self.stop_at_onset and not (ramp or self.arrivals):
            raise ScenarioError("walkers.stop_at_onset needs a crowd that grows (walkers.ramp or "
                                "walkers.arrivals): a constant crowd has no onset to stop at")
        _set(self, "mass_sd", _non_negative("walkers.mass_sd", self.mass_sd))
        _set(self, "frequency_sd", _non_negative("walkers.frequency_sd", self.frequency_sd))
        _set(self, "speed_sd", _non_negative("walkers.speed_sd", self.speed_sd))

    @property
    def enabled(self) -> bool:
        """Whether the crowd is simulated walker by walker."""
        return self.individual or bool(self.ramp) or bool(self.arrivals)

    def count(self, duration: float, pedestrians: float) -> int:
        """Number of walkers the schedule brings during ``duration``, computed without arrays.

        Raises:
            ScenarioError: without a schedule, if ``pedestrians`` is not a whole number; if the
                schedule brings nobody, more than ``MAX_PEDESTRIANS`` walkers (the crowd limit,
                checked before any array of them is allocated), or fewer walkers than
                departures.
        """
        if self.arrivals:
            n, setting = float(len(self.arrivals)), "walkers.arrivals"
        elif self.ramp:
            start, add, every = self.ramp
            ratio = duration / every - 1e-9
            later = math.ceil(ratio) - 1 if math.isfinite(ratio) else math.inf
            n = start + (add * max(later, 0) if add else 0.0)
            setting = (f"walkers.ramp = {start:g},{add:g},{every:g} over run.duration "
                       f"{duration:g}")
        else:
            if int(pedestrians) != pedestrians:
                raise ScenarioError(f"individual walkers need a whole number of pedestrians, got "
                                    f"{pedestrians:g}")
            n, setting = float(pedestrians), "crowd.pedestrians"
        if n > MAX_PEDESTRIANS:
            raise ScenarioError(
                f"{setting} brings {n:.4g} individual walkers, more than {MAX_PEDESTRIANS:g} (the "
                "crowd limit: no footbridge carries such a crowd)")
        if n < 1:
            raise ScenarioError(f"the walker schedule ({setting}) brings nobody onto the deck")
        if len(self.departures) > n:
            raise ScenarioError(f"walkers.departures has {len(self.departures)} times but the "
                                f"schedule ({setting}) brings only {int(n)} walkers")
        return int(n)

    def arrival_times(self, duration: float, pedestrians: float) -> np.ndarray:
        """(N,) arrival time of every walker, in order [time units].

        Raises:
            ScenarioError: as :meth:`count` (checked first).
        """
        self.count(duration, pedestrians)
        if self.arrivals:
            return np.array(self.arrivals, dtype=float)
        if self.ramp:
            start, add, every = self.ramp
            k = np.arange(1, int(math.ceil(duration / every - 1e-9)))
            times = np.repeat(k * every, int(add))
            return np.concatenate([np.zeros(int(start)), times])
        return np.zeros(int(pedestrians))


@dataclass(frozen=True)
class RunParams:
    """How long and how finely to simulate.

    Attributes:
        duration: simulated time [sqrt(l0/g)].
        sample_interval: spacing of the saved samples [sqrt(l0/g)].
        timestep: fixed integration step of the ``analytic`` and ``mujoco`` engines
            [sqrt(l0/g)]; events are located inside the step, far below it.
        engine: ``analytic`` (fast compiled fixed-step RK4), ``accurate`` (scipy DOP853 with
            tight tolerances) or ``mujoco``.
        body: body model of the ``mujoco`` engine (``mjbridge bodies`` lists them; the other
            engines simulate only ``point-mass``).
        checkpoint: file (.npz) where ``mjbridge simulate`` saves the run's state now and then
            (:mod:`mjbridge.checkpoint`); empty: none. Not a physical setting: a checkpoint or
            a result compares scenarios without it.
        checkpoint_every: wall time between checkpoints [s].
    """

    duration: float = 400.0
    sample_interval: float = 0.1
    timestep: float = 0.01
    engine: str = "analytic"
    body: str = "point-mass"
    checkpoint: str = ""
    checkpoint_every: float = 60.0

    def __post_init__(self):
        _set(self, "duration", _positive("run.duration", self.duration))
        _set(self, "sample_interval", _positive("run.sample_interval", self.sample_interval))
        _set(self, "timestep", _positive("run.timestep", self.timestep))
        _choice("run.engine", self.engine, ENGINES)
        if not isinstance(self.body, str) or not self.body.strip() or len(self.body) > 100:
            raise ScenarioError("run.body must be the name of a body model (mjbridge bodies)")
        if not isinstance(self.checkpoint, str) or len(self.checkpoint) > 4096:
            raise ScenarioError("run.checkpoint must be a file name (.npz), or empty")
        if self.checkpoint and not self.checkpoint.endswith(".npz"):
            raise ScenarioError(f"run.checkpoint {self.checkpoint!r}: checkpoints are .npz files")
        _set(self, "checkpoint_every", _positive("run.checkpoint_every", self.checkpoint_every))
        if self.body != "point-mass" and self.engine != "mujoco":
            raise ScenarioError(f"run.body {self.body!r} needs run.engine 'mujoco' (the "
                                f"{self.engine} engine simulates only the point-mass biped)")
        if self.timestep > 0.1:
            raise ScenarioError(
                f"run.timestep {self.timestep:g} is too coarse: a step lasts about 1.7 time "
                "units and the integrator needs at least ~20 steps per stance (timestep <= 0.1)"
            )
        if self.duration / self.sample_interval > MAX_SAMPLES:
            raise ScenarioError(f"run.sample_interval {self.sample_interval:g} is too small for "
                                f"run.duration {self.duration:g} (more than {MAX_SAMPLES:g} "
                                "samples)")
        if self.duration / self.timestep > MAX_STEPS:
            raise ScenarioError(f"run.timestep {self.timestep:g} is too small for run.duration "
                                f"{self.duration:g}: more than {MAX_STEPS:g} integration steps")


@dataclass(frozen=True)
class WalkerSpec:
    """Which walker model walks, and its settings (``mjbridge walkers`` lists the models).

    In a scenario file: ``[walker]`` with ``model = "hof"`` and the model's own settings beside
    it (``mjbridge walkers`` lists them with units and sources); the biped's settings are the
    ``[biped]``, ``[gains]`` and ``[controller]`` sections.

    Attributes:
        model: registered name of the walker model (:data:`mjbridge.walkers.WALKERS`).
        params: the model's settings, an instance of its ``Params`` dataclass (defaults from its
            source when not given).
    """

    model: str = "biped"
    params: Any = None

    def __post_init__(self):
        if not isinstance(self.model, str) or self.model not in WALKERS:
            raise ScenarioError(f"walker.model must be one of {', '.join(WALKERS)} (mjbridge "
                                f"walkers lists them), got {_shown(self.model)}")
        cls = get(self.model).Params
        if self.params is None:
            _set(self, "params", cls())
        elif not isinstance(self.params, cls):
            raise ScenarioError(f"walker.params must be {cls.__name__} for model {self.model!r}")

    def to_dict(self) -> dict[str, Any]:
        """``{"model": name, setting: value, ...}`` (lists, not tuples)."""
        data = {"model": self.model}
        for k, v in dataclasses.asdict(self.params).items():
            data[k] = list(v) if isinstance(v, tuple) else v
        return data

    @classmethod
    def from_dict(cls, data: Any) -> WalkerSpec:
        """Build from a ``[walker]`` table: ``model`` and that model's settings."""
        if not isinstance(data, dict):
            raise ScenarioError(f"[walker] must be a table of settings, got "
                                f"{type(data).__name__}")
        data = dict(data)
        model = data.pop("model", "biped")
        cls(model=model)  # the name checked before its settings
        params = _build(get(model).Params, data, "walker")
        return cls(model=model, params=params)


_SECTIONS = {
    "biped": BipedParams,
    "gains": Gains,
    "controller": ControllerOptions,
    "surface": SurfaceParams,
    "crowd": CrowdParams,
    "run": RunParams,
    "walkers": WalkerParams,
    "walker": WalkerSpec,
}
_SURFACE_SUB = {name: s.params for name, s in SURFACES.items() if s.params is not None}


def _build(cls, data: Any, where: str):
    if not isinstance(data, dict):
        raise ScenarioError(f"[{where}] must be a table of settings, got {type(data).__name__}")
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ScenarioError(
            f"unknown setting(s) in [{where}]: {', '.join(unknown)}; "
            f"known: {', '.join(sorted(names))}"
        )
    return cls(**data)


def _check_stop_at_onset(sc: Scenario) -> None:
    """The runs that stop at their onset (``walkers.stop_at_onset``); one line for the others."""
    if sc.surface.kind != "bridge":
        why = ("its deck place is chosen from the run's end (measures.deck_place)"
               if sc.surface.kind == "span" else "it has no deck to set in motion")
        raise ScenarioError(f"walkers.stop_at_onset runs on the point-mass deck (surface.kind "
                            f"'bridge'), not on {sc.surface.kind!r}: {why}")
    if sc.walker.model != "biped":
        raise ScenarioError(f"walkers.stop_at_onset is not available for walker model "
                            f"{sc.walker.model!r} (its deck integrator does not stop at the "
                            "onset); the biped's runs do")
    if sc.run.engine not in ("analytic", "mujoco"):
        raise ScenarioError(f"walkers.stop_at_onset runs on the analytic or mujoco engine (their "
                            f"individual walkers), not {sc.run.engine!r}")


@dataclass(frozen=True)
class Scenario:
    """A complete, validated description of one simulation.

    Attributes:
        biped: nominal gait and body of each pedestrian.
        gains: controller gains.
        controller: controller formulation options.
        surface: what the bipeds walk on (a kind of :data:`mjbridge.surfaces.SURFACES`).
        crowd: N, P, step-frequency spread and seed.
        run: duration, sampling, timestep and engine.
        walkers: individual walkers and their arrival schedule (off: the paper's P groups).
        walker: the walker model and its settings (default: the paper's biped).
        name: free label (a preset name, a sweep point).
    """

    biped: BipedParams = field(default_factory=BipedParams)
    gains: Gains = field(default_factory=Gains)
    controller: ControllerOptions = field(default_factory=ControllerOptions)
    surface: SurfaceParams = field(default_factory=SurfaceParams)
    crowd: CrowdParams = field(default_factory=CrowdParams)
    run: RunParams = field(default_factory=RunParams)
    walkers: WalkerParams = field(default_factory=WalkerParams)
    walker: WalkerSpec = field(default_factory=WalkerSpec)
    name: str = ""

    def __post_init__(self):
        for key, cls in _SECTIONS.items():
            if not isinstance(getattr(self, key), cls):
                raise ScenarioError(f"scenario.{key} must be a {cls.__name__}")
        if not isinstance(self.name, str):
            raise ScenarioError("scenario.name must be a string")
        if self.walkers.enabled:  # the schedule's size and departures, before any run
            self.walkers.count(self.run.duration, self.crowd.pedestrians)
        if self.walkers.stop_at_onset:
            _check_stop_at_onset(self)

    # ------------------------------------------------------------------ derived
    @property
    def biped_mass(self) -> float:
        """Mass of each simulated biped, N/P pedestrians [m_h]."""
        return self.crowd.group_mass_factor * self.biped.pedestrian_mass

    def rng(self) -> np.random.Generator:
        """A fresh generator seeded by ``crowd.seed``: same scenario, same numbers."""
        return np.random.default_rng(self.crowd.seed)

    def replace(self, **changes) -> Scenario:
        """A copy with whole sections replaced, e.g. ``replace(run=RunParams(duration=10))``."""
        return dataclasses.replace(self, **changes)

    def with_updates(self, updates: dict[str, Any]) -> Scenario:
        """A copy with dotted settings changed, e.g. ``{"crowd.pedestrians": 200}``.

        A new ``biped.speed`` without a ``biped.step_frequency`` moves the step frequency by the
        biped's ``speed_relation`` (the one in ``updates`` if given) from the current gait.

        ``walker.model`` is applied first: a new model starts from its own default settings
        (other ``walker.*`` updates then set them); the old model's settings that differ from its
        defaults are refused unless the same update sets them, rather than dropped unseen.
        """
        data = self.to_dict(complete=True)
        new_model = updates.get("walker.model", self.walker.model)
        if new_model != self.walker.model:
            old = self.walker.to_dict()
            default = WalkerSpec(model=self.walker.model).to_dict()
            kept = [k for k in old if k != "model" and old[k] != default[k]
                    and f"walker.{k}" not in updates]
            if kept:
                raise ScenarioError(f"walker.model {_shown(new_model)} replaces "
                                    f"{self.walker.model!r}, whose settings "
                                    f"{', '.join('walker.' + k for k in kept)} it would drop")
            data["walker"] = WalkerSpec(model=new_model).to_dict()
        if "biped.speed" in updates and "biped.step_frequency" not in updates:
            biped = BipedParams(**{**data["biped"], "speed_relation": updates.get(
                "biped.speed_relation", self.biped.speed_relation)})
            data["biped"] = dataclasses.asdict(biped.at_speed(updates["biped.speed"]))
        for dotted, value in updates.items():
            if dotted == "walker.model":
                continue
            parts = dotted.split(".")
            node = data
            for part in parts[:-1]:
                if part not in node or not isinstance(node[part], dict):
                    raise ScenarioError(f"unknown setting {dotted!r}")
                node = node[part]
            if parts[-1] not in node:
                raise ScenarioError(f"unknown setting {dotted!r}")
            node[parts[-1]] = value
        return Scenario.from_dict(data)

    # ------------------------------------------------------------------ files
    def to_dict(self, *, complete: bool = False) -> dict[str, Any]:
        """Plain nested dict of every setting (JSON and TOML serialisable; lists, not tuples);
        the checkpoint settings only where set (or ``complete``)."""
        data = dataclasses.asdict(self)
        data["walkers"] = {k: list(v) if isinstance(v, tuple) else v
                           for k, v in data["walkers"].items()}
        data["walker"] = self.walker.to_dict()
        # unset checkpoint settings and stop are left out: every other scenario's file stays
        # as it was
        for key, default in (("checkpoint", ""), ("checkpoint_every", 60.0)):
            if not complete and data["run"][key] == default:
                del data["run"][key]
        if not complete and not data["walkers"]["stop_at_onset"]:
            del data["walkers"]["stop_at_onset"]
        return data

    @classmethod
    def from_dict(cls, data: Any) -> Scenario:
        """Build from a nested dict; missing settings take defaults, unknown ones are errors."""
        if not isinstance(data, dict):
            raise ScenarioError("a scenario must be a table of sections")
        allowed = set(_SECTIONS) | {"name"}
        unknown = sorted(set(data) - allowed)
        if unknown:
            raise ScenarioError(
                f"unknown scenario section(s): {', '.join(unknown)}; "
                f"known: {', '.join(sorted(allowed))}"
            )
        kwargs: dict[str, Any] = {}
        for key, sub in _SECTIONS.items():
            if key not in data:
                continue
            section = data[key]
            if key == "surface" and isinstance(section, dict):
                section = dict(section)
                for sub_key, sub_cls in _SURFACE_SUB.items():
                    if sub_key in section:
                        section[sub_key] = _build(sub_cls, section[sub_key], f"surface.{sub_key}")
            if key == "walker":
                kwargs[key] = WalkerSpec.from_dict(section)
                continue
            kwargs[key] = _build(sub, section, key)
        if "name" in data:
            kwargs["name"] = data["name"]
        try:
            return cls(**kwargs)
        except TypeError as exc:  # pragma: no cover - guarded by _build
            raise ScenarioError(str(exc)) from None

    def to_json(self) -> str:
        """The scenario as a JSON string."""
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> Scenario:
        """Parse a scenario from a JSON string."""
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ScenarioError(f"malformed scenario JSON: {exc}") from None
        return cls.from_dict(data)

    def save(self, path: str | Path) -> Path:
        """Write to ``path``; ``.toml`` or ``.json`` chooses the format."""
        path = Path(path)
        if path.suffix == ".toml":
            write_text(path, tomli_w.dumps(self.to_dict()))
        elif path.suffix == ".json":
            write_text(path, json.dumps(self.to_dict(), indent=2, sort_keys=True) + "\n")
        else:
            raise ScenarioError(f"scenario files end in .toml or .json, not {path.suffix!r}")
        return path

    @classmethod
    def load(cls, path: str | Path) -> Scenario:
        """Read a ``.toml`` or ``.json`` scenario file (unset settings take defaults)."""
        data = read_table(path, "scenario file")
        try:
            return cls.from_dict(data)
        except ScenarioError as exc:
            raise ScenarioError(f"scenario file {path}: {exc}") from None

"""The result of a run: sampled trajectories, the footstep table and outcomes; saved as ``.npz``.

Every engine returns a :class:`Result`. Figures, videos and measures are made from it (or from
its file), never by simulating again. Files hold only plain arrays and JSON text and are read
with ``allow_pickle=False``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mjbridge.errors import ResultError, ScenarioError
from mjbridge.params import Scenario

FOOTSTEP_COLUMNS = ("time", "biped", "foot_x", "foot_y", "push_off", "heel_strike",
                    "push_work", "heel_work", "push_lateral", "heel_lateral", "extra_pos_work",
                    "extra_neg_work")
FORMAT_VERSION = 1


@dataclass(frozen=True)
class Fall:
    """A fall: which biped, when [time units] and why."""

    biped: int
    time: float
    reason: str

    def to_dict(self) -> dict:
        """``{"biped", "time", "reason"}``."""
        return {"biped": int(self.biped), "time": float(self.time), "reason": self.reason}


@dataclass
class Result:
    """Sampled output of one simulation (non-dimensional units throughout).

    Attributes:
        scenario: the scenario that was run.
        engine: engine name (``analytic``, ``accurate``, ``mujoco``).
        t: (S,) sample times [sqrt(l0/g)].
        bridge_x: (S,) surface displacement X [l0] (0 on rigid ground).
        bridge_v: (S,) surface velocity [sqrt(g l0)].
        body: (S, P, 6) body ``(x, y, z, xdot, ydot, zdot)``, earth frame [l0, sqrt(g l0)].
        foot: (S, P, 2) stance foot ``(x, y)``, surface frame [l0].
        next_foot: (S, P, 2) planned next foot, surface frame [l0] (valid where ``planned``).
        planned: (S, P) whether the next foot had been planned at that sample.
        footsteps: (F, 12) one row per step, columns ``FOOTSTEP_COLUMNS``: heel-strike time,
            biped, new foot x and y (surface frame), push-off and heel-strike impulse per unit
            mass [sqrt(g l0)], the leg work per unit mass they did [g l0], the lateral impulse
            each applied to the surface [m_h sqrt(g l0)], and the positive / negative work per
            unit mass that other bipeds' heel strikes did on this biped's leg during the stance
            that just ended [g l0].
        step_frequencies: (P,) each biped's nominal step frequency [1/time unit].
        step_lengths: (P,) nominal step lengths [l0].
        masses: (P,) biped masses [m_h].
        line_x: (P,) walking lines, surface frame [l0].
        extra_leg_work: (P, 2) positive / negative work per unit mass of other bipeds'
            heel-strike impulses on each biped's current stance leg, not yet in a footstep row.
        falls: the falls (the run stops at the first).
        end_time: time the run stopped [sqrt(l0/g)].
        final_state: (2 + 6P,) state at ``end_time``.
        wall_seconds: wall-clock time of the simulation [s].
        stats: engine counters (steps, events, ...).
        arrival_times: (P,) for a crowd of individual walkers, the time each walker stepped
            onto the deck (a grid time) [sqrt(l0/g)]; None for a P-group crowd. Optional key
            ``arrival_times`` of the file.
        departure_times: (P,) for a crowd of individual walkers, the time each walker left the
            deck by the departure schedule, NaN for one that did not [sqrt(l0/g)]; a fallen
            walker's time is its ``falls`` record. None for a P-group crowd. Optional key
            ``departure_times`` of the file.
    """

    scenario: Scenario
    engine: str
    t: np.ndarray
    bridge_x: np.ndarray
    bridge_v: np.ndarray
    body: np.ndarray
    foot: np.ndarray
    next_foot: np.ndarray
    planned: np.ndarray
    footsteps: np.ndarray
    step_frequencies: np.ndarray
    step_lengths: np.ndarray
    masses: np.ndarray
    line_x: np.ndarray
    extra_leg_work: np.ndarray
    falls: list[Fall] = field(default_factory=list)
    end_time: float = 0.0
    final_state: np.ndarray | None = None
    wall_seconds: float = 0.0
    stats: dict = field(default_factory=dict)
    arrival_times: np.ndarray | None = None
    departure_times: np.ndarray | None = None

    # ------------------------------------------------------------------ views
    @property
    def groups(self) -> int:
        """Number of simulated bipeds P."""
        return self.body.shape[1]

    @property
    def fell(self) -> bool:
        """Whether some biped fell."""
        return bool(self.falls)

    def footstep(self, column: str) -> np.ndarray:
        """One column of the footstep table by name (see ``FOOTSTEP_COLUMNS``)."""
        try:
            return self.footsteps[:, FOOTSTEP_COLUMNS.index(column)]
        except ValueError:
            raise ResultError(f"no footstep column {column!r}; have {FOOTSTEP_COLUMNS}") from None

    def steps_of(self, biped: int) -> np.ndarray:
        """Footstep rows of one biped, in time order."""
        return self.footsteps[self.footsteps[:, 1] == biped]

    def summary(self) -> dict:
        """Headline numbers (see :func:`mjbridge.analysis.measures.summary`)."""
        from mjbridge.analysis.measures import summary

        return summary(self)

    # ------------------------------------------------------------------ files
    _ARRAYS = ("t", "bridge_x", "bridge_v", "body", "foot", "next_foot", "planned", "footsteps",
               "step_frequencies", "step_lengths", "masses", "line_x", "extra_leg_work",
               "final_state")
    _OPTIONAL = ("arrival_times", "departure_times")  # (P,) each, individual walkers only

    def save(self, path: str | Path) -> Path:
        """Write the result to an ``.npz`` file (arrays plus JSON metadata)."""
        path = Path(path)
        if path.suffix != ".npz":
            raise ResultError(f"results are saved as .npz files, not {path.suffix or path.name!r}")
        meta = {
            "format_version": FORMAT_VERSION,
            "engine": self.engine,
            "falls": [f.to_dict() for f in self.falls],
            "end_time": float(self.end_time),
            "wall_seconds": float(self.wall_seconds),
            "stats": self.stats,
            "footstep_columns": list(FOOTSTEP_COLUMNS),
        }
        arrays = {name: np.asarray(getattr(self, name)) for name in self._ARRAYS}
        arrays.update({name: np.asarray(getattr(self, name), dtype=float)
                       for name in self._OPTIONAL if getattr(self, name) is not None})
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, scenario=np.array(self.scenario.to_json()),
                            meta=np.array(json.dumps(meta)), **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> Result:
        """Read a result written by :meth:`save` (``allow_pickle=False``)."""
        path = Path(path)
        if not path.is_file():
            raise ResultError(f"result file not found: {path}")
        try:
            with np.load(path, allow_pickle=False) as data:
                contents = {k: data[k] for k in data.files}
        except (OSError, ValueError) as exc:
            raise ResultError(f"cannot read result file {path}: {exc}") from None
        missing = [k for k in ("scenario", "meta", *cls._ARRAYS) if k not in contents]
        if missing:
            raise ResultError(f"{path} is not an mjbridge result (missing {', '.join(missing)})")
        try:
            scenario = Scenario.from_json(str(contents.pop("scenario")))
            meta = json.loads(str(contents.pop("meta")))
        except (ScenarioError, json.JSONDecodeError) as exc:
            raise ResultError(f"{path}: malformed metadata: {exc}") from None
        optional = {}
        groups = contents["body"].shape[1] if contents["body"].ndim == 3 else -1
        for name in cls._OPTIONAL:
            if name in contents:
                arr = contents.pop(name)
                if arr.shape != (groups,) or arr.dtype.kind != "f":
                    raise ResultError(f"{path}: {name} must be {groups} floats, one per biped, "
                                      f"got shape {arr.shape} of {arr.dtype}")
                optional[name] = arr
        if "arrival_times" in optional and not np.all(np.isfinite(optional["arrival_times"])):
            raise ResultError(f"{path}: arrival_times must be finite")
        falls = [Fall(int(f["biped"]), float(f["time"]), str(f["reason"]))
                 for f in meta.get("falls", [])]
        return cls(
            scenario=scenario,
            engine=meta["engine"],
            falls=falls,
            end_time=float(meta["end_time"]),
            wall_seconds=float(meta["wall_seconds"]),
            stats=dict(meta.get("stats", {})),
            **{k: contents[k] for k in cls._ARRAYS},
            **optional,
        )


def load_result(path: str | Path) -> Result:
    """Read a saved :class:`Result` (see :meth:`Result.load`)."""
    return Result.load(path)

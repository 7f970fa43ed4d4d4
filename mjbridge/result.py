"""The result of a run: sampled trajectories, the footstep table and outcomes; saved as ``.npz``.

Every engine returns a :class:`Result`. Figures, videos and measures are made from it (or from
its file), never by simulating again. Files hold only plain arrays and JSON text; they are written
atomically and read with ``allow_pickle=False`` after every member's array header has been
checked (dtype, shape, size against the memory limit), then validated as a whole: the keys, the
shapes against each other and against the stored scenario, finite values.
"""

from __future__ import annotations

import json
import math
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.lib import format as npy

from mjbridge import layout
from mjbridge.engine_table import ENGINES
from mjbridge.errors import ResultError, ScenarioError
from mjbridge.files import atomic_open
from mjbridge.layout import FOOTSTEP_COLUMNS, FORMAT_VERSION
from mjbridge.limits import LimitError, check_memory
from mjbridge.onset import ONSET_FOUND
from mjbridge.params import Scenario

__all__ = ["FOOTSTEP_COLUMNS", "FORMAT_VERSION", "Fall", "Result", "load_result"]
# Result.summary's function (mjbridge.analysis.measures.summary), set by the package's top.
SUMMARY = None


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
        bridge_x: (S,) surface displacement X [l0] (0 on rigid ground; on a span, the deck
            at mid-span).
        bridge_v: (S,) surface velocity [sqrt(g l0)] (likewise).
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
        falls: the falls, in time order (a P group's ends the run; an individual walker's
            takes it off the deck and the run goes on).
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
        modes: (S, K, 2) on a span of K lateral modes, each mode's coordinate q_k [l0] and
            rate [sqrt(g l0)] at each sample (``bridge_x``, ``bridge_v`` are then the deck at
            mid-span); None on the other surfaces. Optional key ``modes`` of the file.
        joint_pos: (S, P, Q) for a body model other than the point mass (``run.body``), its
            joints' positions at each sample (MuJoCo ``qpos`` of every joint but the root's
            slides: hinges [rad], slides [l0], a ball joint's quaternion); NaN rows as ``body``.
            None for the point mass.
        joint_vel: (S, P, V) their rates (MuJoCo ``qvel``); None for the point mass.
        joint_force: (S, P, V) the body's actuators' generalized forces on those coordinates,
            per pedestrian (MuJoCo ``qfrc_actuator`` / the walker's mass: hinge torques
            [m_h g l0 / m_h]; 0 where no actuator drives; ``joint_force * joint_vel`` is each
            joint's mechanical power per unit mass); None for the point mass and for a file
            of format version 3, which did not save it.
        joint_names: ``(positions, velocities)``: the names of ``joint_pos``' and
            ``joint_vel``'s columns (``joint`` for a one-coordinate joint, ``joint:k`` for
            coordinate k of a ball joint); None for the point mass. Metadata ``joints``.
        stop_reason: why the engine ended the run before ``run.duration`` other than a fall:
            :data:`mjbridge.onset.ONSET_FOUND` for a run that stopped at its onset
            (``walkers.stop_at_onset``; its last sample is where the onset was confirmed);
            None otherwise. Metadata ``stop_reason`` (optional).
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
    modes: np.ndarray | None = None
    joint_pos: np.ndarray | None = None
    joint_vel: np.ndarray | None = None
    joint_force: np.ndarray | None = None
    joint_names: tuple[tuple[str, ...], tuple[str, ...]] | None = None
    stop_reason: str | None = None

    # ------------------------------------------------------------------ views
    @property
    def groups(self) -> int:
        """Number of simulated bipeds P."""
        return self.body.shape[1]

    @property
    def fell(self) -> bool:
        """Whether some biped fell."""
        return bool(self.falls)

    @property
    def ended_early(self) -> dict | None:
        """``{"time", "reason"}`` when the run stopped before its scenario's ``run.duration``
        (its last grid time), else None."""
        run = self.scenario.run
        if self.end_time >= round(run.duration / run.timestep) * run.timestep - 0.5 * run.timestep:
            return None
        if self.stop_reason is not None:
            return {"time": float(self.end_time), "reason": self.stop_reason}
        last = [f for f in self.falls if f.time >= self.end_time - run.timestep]
        if last:
            f = last[-1]
            who = "walker" if self.scenario.walkers.enabled else "group"
            why = f"{who} {f.biped} fell ({f.reason})"
        else:
            why = "stopped by its engine with no fall recorded"
        return {"time": float(self.end_time), "reason": why}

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
        """Headline numbers (see :func:`mjbridge.analysis.measures.summary`).

        The analysis layer sits above results: the package's top (``mjbridge/__init__.py``,
        run by any ``import mjbridge...``) sets :data:`SUMMARY` to that function.
        """
        if SUMMARY is None:
            raise ResultError("Result.summary is set by the mjbridge package (import mjbridge)")
        return SUMMARY(self)

    # ------------------------------------------------------------------ files
    @classmethod
    def member_names(cls) -> tuple[str, ...]:
        """Every array a result may save (:data:`mjbridge.layout.MEMBERS`)."""
        return tuple(m.name for m in layout.MEMBERS)

    def save(self, path: str | Path) -> Path:
        """Write the result to an ``.npz`` file (arrays plus JSON metadata), atomically.

        The members are :data:`mjbridge.layout.MEMBERS` for this crowd; the result is checked
        as :meth:`load` checks a file (layout, then its consistency) before anything is
        written, so every file written reads back. The file appears whole or not at all
        (:func:`mjbridge.files.atomic_open`): an interrupted save leaves an earlier file at
        ``path`` as it was.

        Raises:
            ResultError: not an ``.npz`` path, or a result that breaks the layout (the
                engine's fault, named in one line; nothing is written).
        """
        path = Path(path)
        if path.suffix != ".npz":
            raise ResultError(f"results are saved as .npz files, not {path.suffix or path.name!r}")
        arrays, text = self._contents()
        try:
            _validate(path, dict(arrays), self.scenario, json.loads(text["meta"]))
        except ResultError as exc:
            raise ResultError(f"refusing to save a result that breaks the layout: "
                              f"{str(exc).removeprefix(f'{path}: ')}") from None
        return self._write(path, arrays, text)

    def _contents(self) -> tuple[dict[str, np.ndarray], dict[str, str]]:
        """The members :meth:`save` writes: the layout's arrays, the scenario and metadata."""
        meta = {
            "format_version": FORMAT_VERSION,
            "engine": self.engine,
            "falls": [f.to_dict() for f in self.falls],
            "end_time": float(self.end_time),
            "wall_seconds": float(self.wall_seconds),
            "stats": self.stats,
            "footstep_columns": list(FOOTSTEP_COLUMNS),
        }
        if self.stop_reason is not None:
            meta["stop_reason"] = self.stop_reason
        if self.joint_names is not None:
            meta["joints"] = {"positions": list(self.joint_names[0]),
                              "velocities": list(self.joint_names[1])}
        individual = self.scenario.walkers.enabled
        span = self.scenario.surface.kind == "span"
        arrays = {}
        for m in layout.members_for(individual, span, _jointed(self.scenario)):
            value = getattr(self, m.name)
            if value is not None:
                arrays[m.name] = np.asarray(value, dtype=m.dtype)
        for m in layout.MEMBERS:
            if m.name not in arrays and getattr(self, m.name) is not None:
                raise ResultError(f"refusing to save a result that breaks the layout: {m.name} "
                                  f"is set for a crowd that does not carry it ({m.carried} "
                                  "only)")
        return arrays, {"scenario": self.scenario.to_json(), "meta": json.dumps(meta)}

    def _write(self, path: Path, arrays: dict | None = None, text: dict | None = None) -> Path:
        """Write the members to ``path`` atomically, unchecked (:meth:`save` checks first;
        the tests forge damaged files with this)."""
        if arrays is None or text is None:
            arrays, text = self._contents()
        with atomic_open(path, "wb") as fh:
            np.savez_compressed(fh, scenario=np.array(text["scenario"]),
                                meta=np.array(text["meta"]), **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> Result:
        """Read and validate a result written by :meth:`save` (never unpickled).

        Raises:
            ResultError: the file is missing, not an mjbridge result, damaged (truncated,
                altered), of a format version this mjbridge does not read (named),
                inconsistent (members, dtypes, shapes against each other and against its
                scenario, NaN rules: :mod:`mjbridge.layout`) or larger than the memory limit.
        """
        return _read(cls, Path(path))


def load_result(path: str | Path) -> Result:
    """Read a saved :class:`Result` (see :meth:`Result.load`)."""
    return Result.load(path)


# --------------------------------------------------------------------------- reading and checking
_STRINGS = ("scenario", "meta")
_MAX_TEXT = 16 * 2**20  # bytes of the JSON members


def _bad(path: Path, what: str) -> ResultError:
    return ResultError(f"{path}: {what}".replace("\n", " "))


def _members(path: Path) -> dict[str, np.ndarray]:
    """The arrays of a result file, each checked from its header before it is read."""
    expected = {*_STRINGS, *(m.name for m in layout.MEMBERS
                             if m.carried == layout.ALWAYS and m.need == layout.REQUIRED)}
    allowed = {*_STRINGS, *layout.BY_NAME}
    out: dict[str, np.ndarray] = {}
    with zipfile.ZipFile(path) as zf:
        infos = zf.infolist()
        names = [i.filename for i in infos]
        extra = sorted({n for n in names if n[:-4] not in allowed or not n.endswith(".npy")})
        if extra:
            raise _bad(path, f"not an mjbridge result (unexpected member(s) {', '.join(extra)})")
        if len(set(names)) != len(names):
            raise _bad(path, "not an mjbridge result (a member appears twice)")
        missing = sorted(expected - {n[:-4] for n in names})
        if missing:
            raise _bad(path, f"not an mjbridge result (missing {', '.join(missing)})")
        headers = {}
        for info in infos:
            key = info.filename[:-4]
            with zf.open(info) as fh:
                version = npy.read_magic(fh)
                if version == (1, 0):
                    shape, fortran, dtype = npy.read_array_header_1_0(fh)
                elif version == (2, 0):
                    shape, fortran, dtype = npy.read_array_header_2_0(fh)
                else:
                    raise _bad(path, f"{key}: unsupported array format version {version}")
            if dtype.hasobject or dtype.fields is not None:
                raise _bad(path, f"{key}: array of Python objects or records ({dtype})")
            want = _member_kind(key)
            if want == "text":
                ok = dtype.kind == "U" and shape == ()
            else:
                ok = dtype == np.dtype(want)
            if not ok:
                raise _bad(path, f"{key}: dtype {dtype} shape {shape}, expected "
                                 f"{'a text scalar' if want == 'text' else np.dtype(want)}")
            nbytes = math.prod(shape) * dtype.itemsize
            if nbytes > info.file_size:
                raise _bad(path, f"{key}: its header claims {nbytes} bytes of data but the "
                                 f"member holds {info.file_size}")
            if want == "text" and nbytes > 4 * _MAX_TEXT:
                raise _bad(path, f"{key}: {nbytes} bytes of text, more than allowed")
            headers[key] = nbytes
        try:
            check_memory(sum(headers.values()), "reading the result", f"file {path}")
        except LimitError as exc:
            raise _bad(path, str(exc)) from None
        for info in infos:
            with zf.open(info) as fh:
                out[info.filename[:-4]] = npy.read_array(fh, allow_pickle=False)
    return out


def _member_kind(key: str) -> str:
    return "text" if key in _STRINGS else layout.BY_NAME[key].dtype


def _read(cls, path: Path) -> Result:
    if not path.exists():
        raise ResultError(f"result file not found: {path}")
    if not path.is_file():
        raise ResultError(f"{path} is not a regular file")
    try:
        if path.stat().st_size == 0:
            raise _bad(path, "empty file, not an mjbridge result")
        contents = _members(path)
    except ResultError:
        raise
    except zipfile.BadZipFile as exc:
        raise ResultError(f"cannot read result file {path}: damaged or not a .npz ({exc})") \
            from None
    except Exception as exc:  # noqa: BLE001 - zlib, EOF, CRC, header errors: all damage
        raise ResultError(f"cannot read result file {path}: damaged "
                          f"({type(exc).__name__}: {exc})".replace("\n", " ")) from None
    try:
        meta = json.loads(str(contents.pop("meta")))
    except (ValueError, RecursionError) as exc:
        raise _bad(path, f"bad metadata JSON: {exc}") from None
    if isinstance(meta, dict) and "format_version" in meta:
        try:  # first: a file of another version may differ in everything else
            layout.check_version(meta["format_version"])
        except ResultError as exc:
            raise _bad(path, str(exc)) from None
    try:
        scenario = Scenario.from_json(str(contents.pop("scenario")))
    except (ScenarioError, RecursionError) as exc:
        raise _bad(path, f"bad scenario in the file: {exc}") from None
    fields = _validate(path, contents, scenario, meta)
    return cls(scenario=scenario, **fields, **contents)


def _jointed(scenario: Scenario) -> bool:
    """Whether a result of ``scenario`` carries joint states: a body model other than the
    point mass (only the MuJoCo engine runs one)."""
    return scenario.run.body != "point-mass"


def _validate(path: Path, a: dict[str, np.ndarray], scenario: Scenario, meta) -> dict:
    """Check a result's arrays and metadata, as read from a file or about to be written.

    First the layout (:func:`mjbridge.layout.check`: members, dtypes, shapes, NaN rules), then
    what the arrays say against each other, the metadata and the scenario.

    Returns:
        the Result's fields from the metadata (engine, falls, end_time, wall_seconds, stats).
    """
    individual = scenario.walkers.enabled
    span = scenario.surface.kind == "span"
    p = _walkers(path, scenario)
    fields = _check_meta(path, meta, scenario, p)
    s = a["t"].shape[0] if "t" in a and a["t"].ndim == 1 else -1
    f = a["footsteps"].shape[0] if "footsteps" in a and a["footsteps"].ndim == 2 else -1
    k = scenario.surface.span.span().n_modes if span else 1
    j = len(scenario.surface.span.tmd_list()) if span else 0
    jointed = _jointed(scenario)
    q = v = 0
    if jointed:
        if meta["format_version"] < layout.JOINTS_SINCE:
            raise _bad(path, f"a result of body {scenario.run.body!r} in format version "
                             f"{meta['format_version']}, which saved no joint states; simulate "
                             "it again")
        if "joints" not in meta:
            raise _bad(path, f"a result of body {scenario.run.body!r} without metadata joints")
        try:
            names = layout.check_joint_names(meta["joints"])
        except ResultError as exc:
            raise _bad(path, str(exc)) from None
        q, v = len(names[0]), len(names[1])
        fields["joint_names"] = names
    elif "joints" in meta:
        raise _bad(path, "metadata joints in a result of the point mass (it has no joints)")
    try:
        layout.check(a, layout.Sizes(S=s, F=f, P=p, K=k, J=j, Q=q, V=v), individual, span,
                     jointed, meta["format_version"])
    except ResultError as exc:
        raise _bad(path, str(exc)) from None
    _check_arrays(path, a, scenario, fields, p)
    return fields


def _walkers(path: Path, scenario: Scenario) -> int:
    """The number of simulated walkers P the arrays must hold: a P-group crowd's
    ``crowd.groups``, or one per walker of the individual walkers' schedule."""
    if not scenario.walkers.enabled:
        return scenario.crowd.groups
    try:
        return scenario.walkers.count(scenario.run.duration, scenario.crowd.pedestrians)
    except ScenarioError as exc:
        raise _bad(path, f"bad walker schedule in the file's scenario: {exc}") from None


def _number(path: Path, key: str, value, *, minimum: float = 0.0) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or value < minimum:
        raise _bad(path, f"metadata {key} must be a finite number >= {minimum:g}, "
                         f"got {value!r}"[:200])
    return float(value)


def _check_meta(path: Path, meta, scenario: Scenario, p: int) -> dict:
    if not isinstance(meta, dict):
        raise _bad(path, f"metadata must be a JSON object, got {type(meta).__name__}")
    for key in ("format_version", "engine", "falls", "end_time", "wall_seconds"):
        if key not in meta:
            raise _bad(path, f"metadata lacks {key!r}")
    try:
        layout.check_version(meta["format_version"])
    except ResultError as exc:
        raise _bad(path, str(exc)) from None
    if meta["engine"] not in ENGINES:
        raise _bad(path, f"metadata engine must be one of {', '.join(ENGINES)}")
    if meta.get("footstep_columns", list(FOOTSTEP_COLUMNS)) != list(FOOTSTEP_COLUMNS):
        raise _bad(path, "metadata footstep_columns differ from this mjbridge's")
    end_time = _number(path, "end_time", meta["end_time"])
    if end_time > scenario.run.duration * (1 + 1e-9) + scenario.run.timestep:
        raise _bad(path, f"end_time {end_time:g} is past the scenario's run.duration "
                         f"{scenario.run.duration:g}")
    stats = meta.get("stats", {})
    if not isinstance(stats, dict):
        raise _bad(path, "metadata stats must be a JSON object")
    falls = meta["falls"]
    if not isinstance(falls, list):
        raise _bad(path, "metadata falls must be a list")
    out = []
    for k, f in enumerate(falls):
        if not (isinstance(f, dict) and isinstance(f.get("biped"), int)
                and not isinstance(f.get("biped"), bool) and 0 <= f["biped"] < p
                and isinstance(f.get("reason"), str)):
            raise _bad(path, f"metadata falls[{k}] must be {{biped: 0..{p - 1}, time, reason}}")
        t = _number(path, f"falls[{k}].time", f.get("time"))
        if t > end_time + 1e-9:
            raise _bad(path, f"falls[{k}].time {t:g} is after end_time {end_time:g}")
        out.append(Fall(f["biped"], t, f["reason"]))
    if len({f.biped for f in out}) != len(out):
        raise _bad(path, "metadata falls: a walker falls once")
    fields = {}
    if "stop_reason" in meta:
        run = scenario.run
        if meta["stop_reason"] != ONSET_FOUND:
            raise _bad(path, f"metadata stop_reason must be {ONSET_FOUND!r}, got "
                             f"{meta['stop_reason']!r}"[:200])
        if not scenario.walkers.stop_at_onset:
            raise _bad(path, f"metadata stop_reason {ONSET_FOUND!r} in a run without "
                             "walkers.stop_at_onset")
        if end_time >= round(run.duration / run.timestep) * run.timestep - 0.5 * run.timestep:
            raise _bad(path, f"metadata stop_reason {ONSET_FOUND!r} but the run reached its "
                             "run.duration")
        fields["stop_reason"] = ONSET_FOUND
    return {**fields, "engine": meta["engine"], "falls": out, "end_time": end_time,
            "wall_seconds": _number(path, "wall_seconds", meta["wall_seconds"]),
            "stats": dict(stats)}


def _check_arrays(path: Path, a: dict[str, np.ndarray], scenario: Scenario, meta: dict,
                  p: int) -> None:
    """What the layout cannot say: times in order and within the run, footsteps' walkers,
    positive sizes, and (individual walkers) the schedule; a P group's final row NaN only if
    it fell."""
    s = a["t"].shape[0]
    f = a["footsteps"].shape[0]
    t = a["t"]
    if s and (t[0] < 0 or np.any(np.diff(t) <= 0)):
        raise _bad(path, "sample times t must start at or after 0 and increase")
    limit = math.floor(scenario.run.duration / scenario.run.sample_interval) + 2
    if s > limit:
        raise _bad(path, f"{s} samples, more than run.duration / run.sample_interval allows")
    end = meta["end_time"]
    if s and t[-1] > end + 1e-6:
        raise _bad(path, f"last sample time {t[-1]:g} is after end_time {end:g}")
    steps = a["footsteps"]
    if f and (np.any(steps[:, 0] < 0) or np.any(steps[:, 0] > end + 1e-6)):
        raise _bad(path, "footstep times lie outside the run")
    if f and (np.any(steps[:, 1] != np.round(steps[:, 1]))
              or np.any(steps[:, 1] < 0) or np.any(steps[:, 1] >= p)):
        raise _bad(path, f"footstep biped numbers must be whole numbers 0 to {p - 1}")
    for key in ("step_frequencies", "step_lengths", "masses"):
        if np.any(a[key] <= 0):
            raise _bad(path, f"{key} must be positive")
    final_nan = np.isnan(layout.walker_rows("final_state", a["final_state"], p)).all(axis=-1)
    if scenario.walkers.enabled:
        _check_deck(path, a, scenario, meta, p, final_nan)
        return
    for key in ("body", "foot", "next_foot", "joint_pos", "joint_vel", "joint_force"):
        if key in a and np.isnan(a[key]).any():
            raise _bad(path, f"{key} holds NaN (a P group is on the deck throughout its run)")
    fallen = np.zeros(p, dtype=bool)
    fallen[[fl.biped for fl in meta["falls"]]] = True
    if np.any(final_nan & ~fallen):
        raise _bad(path, "final_state: a P group's row is NaN only if it fell")


def _check_deck(path: Path, a: dict[str, np.ndarray], scenario: Scenario, meta: dict,
                p: int, final_nan: np.ndarray) -> None:
    """Individual walkers: the saved arrival and departure times are the scenario's schedule on
    the time grid, and each walker's samples (and final state) are NaN exactly while it is off
    the deck (before it arrived, after it departed or fell), within one timestep of those
    instants."""
    h = scenario.run.timestep
    tol = 2.0 * h + 1e-9 * scenario.run.duration
    arrive = a["arrival_times"]
    if np.any(arrive < 0) or np.any(np.diff(arrive) < 0):
        raise _bad(path, "arrival_times must be non-negative and in arrival order")
    plan = scenario.walkers.arrival_times(scenario.run.duration, scenario.crowd.pedestrians)
    if np.any(arrive < plan - tol) or np.any(arrive > plan + tol):
        raise _bad(path, "arrival_times differ from its scenario's walker schedule")
    end = meta["end_time"]
    gone = a.get("departure_times", np.full(p, np.nan)).copy()
    left = np.isfinite(gone)
    if np.any(gone[left] < arrive[left] - tol) or np.any(gone[left] > end + tol):
        raise _bad(path, "departure_times must lie between each walker's arrival and end_time "
                         "(NaN: never departed)")
    crossing = scenario.surface.kind == "span"  # walkers also leave at the span's far end
    if not crossing and int(left.sum()) > len(scenario.walkers.departures):
        raise _bad(path, "departure_times record more departures than its scenario's schedule")
    # a walker off the deck walks on still ground (the lateral models' walkers, to keep their
    # gait's phase) and may fall there too: then it never steps on, or is already gone
    for fl in meta["falls"]:
        gone[fl.biped] = min(gone[fl.biped], fl.time) if left[fl.biped] else fl.time
    t = a["t"][:, None]
    on = (t >= arrive + tol) & ~(t >= gone - tol)
    off = (t < arrive - tol) | (t > gone + tol)
    nan = np.isnan(a["body"]).all(axis=-1)
    if np.any(nan & on) or np.any(~nan & off):
        raise _bad(path, "body: a walker's samples must be NaN exactly while it is off the deck "
                         "(before arrival_times, after departure_times or its fall)")
    for key in ("foot", "next_foot", "joint_pos", "joint_vel", "joint_force"):
        if key in a and a[key].shape[-1] and not np.array_equal(np.isnan(a[key]).all(axis=-1),
                                                                nan):
            raise _bad(path, f"{key}: NaN exactly where body is (a walker off the deck)")
    on_end = (end >= arrive + tol) & ~(end >= gone - tol)
    off_end = (end < arrive - tol) | (end > gone + tol)
    if np.any(final_nan & on_end) or np.any(~final_nan & off_end):
        raise _bad(path, "final_state: a walker's row must be NaN exactly if it is off the deck "
                         "at end_time")

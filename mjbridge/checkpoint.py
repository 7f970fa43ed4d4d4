"""Checkpoints: a long run's state saved now and then, so that it can be resumed bit for bit.

``mjbridge simulate --checkpoint FILE`` (or ``[run] checkpoint = "FILE"``) opens a
:class:`Session` around the run; the engine path that runs it (see :func:`session_for`) saves
its state at its pause points (:mod:`mjbridge.runcontrol`) with :meth:`Session.maybe_save`:

* the first pause point after ``run.checkpoint_every`` seconds of wall time since the start or
  the last save, but never sooner after a save than 10 times that save's own duration (so
  saving costs at most about a tenth of the run);
* on SIGINT or SIGTERM, at the pause point where the run stops, if the last save took under
  :data:`EXIT_SAVE_S` (otherwise the last checkpoint stays, so that the run still stops within
  about a second).

``--resume FILE`` continues from a checkpoint: the resumed run's saved result equals the
uninterrupted run's, array for array (tests/test_interrupts.py).

A checkpoint is an ``.npz`` file written atomically (:mod:`mjbridge.files`): a JSON header
(``kind``, ``format_version``, the engine ``path`` that wrote it, the scenario, the simulated
time and wall time so far) and the run's arrays. It is read without unpickling, each member's
header checked before it is read; the path that resumes checks every array's shape against its
own. A checkpoint of another scenario, path or format version is refused in one line.
"""

from __future__ import annotations

import contextlib
import json
import math
import time
import zipfile
from collections.abc import Callable, Iterator
from contextvars import ContextVar
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.lib import format as npy

from mjbridge.errors import MjbridgeError
from mjbridge.files import atomic_open
from mjbridge.limits import LimitError, check_memory
from mjbridge.params import Scenario

KIND = "mjbridge checkpoint"
FORMAT_VERSION = 1
SUFFIXES = (".npz",)
EXIT_SAVE_S = 0.5  # a save on the way out only if the last one took less [s]
_MAX_HEADER = 16 * 2**20  # bytes of the JSON header
_KINDS = "biufc"  # numeric array dtypes a checkpoint may hold


class CheckpointError(MjbridgeError):
    """A checkpoint cannot be read, or is not one of this run."""


def scenario_key(scenario: Scenario) -> str:
    """The scenario as a checkpoint compares it: every setting but where checkpoints go."""
    data = scenario.to_dict()
    for key in ("checkpoint", "checkpoint_every"):
        data["run"].pop(key, None)
    return json.dumps(data, sort_keys=True)


def save(path: str | Path, kind: str, scenario: Scenario, t: float, wall: float,
         arrays: dict[str, np.ndarray]) -> Path:
    """Write a checkpoint of engine path ``kind`` atomically (uncompressed: saves stay fast)."""
    header = {"kind": KIND, "format_version": FORMAT_VERSION, "path": kind,
              "scenario": scenario_key(scenario), "t": float(t), "wall_seconds": float(wall)}
    with atomic_open(path, "wb") as fh:
        np.savez(fh, header=np.array(json.dumps(header)), **arrays)
    return Path(path)


@dataclass
class Loaded:
    """A checkpoint read back: the simulated time, wall time so far and the arrays."""

    t: float
    wall_seconds: float
    arrays: dict[str, np.ndarray]

    def array(self, name: str, shape: tuple | None = None, dtype=np.float64, *,
              infinite: bool = False) -> np.ndarray:
        """Member ``name``, checked to have ``dtype`` and (where given; -1: any) ``shape``, and
        to hold no infinite value unless ``infinite`` (e.g. a time that never comes)."""
        if name not in self.arrays:
            raise CheckpointError(f"{self.path}: not a checkpoint of this run (no {name!r})")
        a = self.arrays[name]
        ok = a.dtype == np.dtype(dtype) and (
            shape is None or (len(shape) == a.ndim
                              and all(s in (-1, n) for s, n in zip(shape, a.shape, strict=True))))
        if not ok:
            raise CheckpointError(f"{self.path}: {name} is {a.dtype} {a.shape}, this run needs "
                                  f"{np.dtype(dtype)} {shape}")
        if a.dtype.kind == "f" and not infinite and not np.all(np.isfinite(a) | np.isnan(a)):
            raise CheckpointError(f"{self.path}: {name} holds infinite values")
        return a

    path: Path = field(default=Path())


def load(path: str | Path, kind: str, scenario: Scenario) -> Loaded:
    """Read and check a checkpoint of engine path ``kind`` for ``scenario``.

    Raises:
        CheckpointError: missing, not a checkpoint, damaged, of another format version, engine
            path or scenario.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint not found: {path}" if not path.exists() else
                              f"checkpoint {path} is not a regular file")
    arrays: dict[str, np.ndarray] = {}
    try:
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
            names = [i.filename for i in infos]
            if len(set(names)) != len(names) or not all(n.endswith(".npy") for n in names):
                raise CheckpointError(f"{path}: not an mjbridge checkpoint")
            if "header.npy" not in names:
                raise CheckpointError(f"{path}: not an mjbridge checkpoint (no header)")
            total = 0
            for info in infos:
                with zf.open(info) as fh:
                    version = npy.read_magic(fh)
                    if version not in ((1, 0), (2, 0)):
                        raise CheckpointError(f"{path}: unsupported array format {version}")
                    shape, _, dtype = (npy.read_array_header_1_0(fh) if version == (1, 0)
                                       else npy.read_array_header_2_0(fh))
                key = info.filename[:-4]
                text = key == "header"
                ok = (dtype.kind == "U" and shape == ()) if text else (
                    dtype.kind in _KINDS and not dtype.hasobject and dtype.fields is None)
                if not ok:
                    raise CheckpointError(f"{path}: {key}: unexpected dtype {dtype} {shape}")
                nbytes = math.prod(shape) * dtype.itemsize
                if nbytes > info.file_size or (text and nbytes > 4 * _MAX_HEADER):
                    raise CheckpointError(f"{path}: {key}: damaged (its header claims {nbytes} "
                                          f"bytes, the member holds {info.file_size})")
                total += nbytes
            try:
                check_memory(total, "reading the checkpoint", f"file {path}")
            except LimitError as exc:
                raise CheckpointError(f"{path}: {exc}") from None
            for info in infos:
                with zf.open(info) as fh:
                    arrays[info.filename[:-4]] = npy.read_array(fh, allow_pickle=False)
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        raise CheckpointError(f"{path}: not a readable mjbridge checkpoint ({exc})") from None
    try:
        header = json.loads(str(arrays.pop("header")))
    except json.JSONDecodeError:
        header = None
    if not isinstance(header, dict) or header.get("kind") != KIND:
        raise CheckpointError(f"{path}: not an mjbridge checkpoint")
    if header.get("format_version") != FORMAT_VERSION:
        raise CheckpointError(f"{path}: checkpoint format version "
                              f"{header.get('format_version')!r}; this mjbridge reads "
                              f"{FORMAT_VERSION}")
    if header.get("path") != kind:
        raise CheckpointError(f"{path}: a checkpoint of the {header.get('path')!r} path, not of "
                              f"this run's ({kind!r})")
    if header.get("scenario") != scenario_key(scenario):
        raise CheckpointError(f"{path}: a checkpoint of another scenario (resume with the "
                              "options and scenario file of the run that wrote it)")
    t, wall = header.get("t"), header.get("wall_seconds")
    if not all(isinstance(v, (int, float)) and math.isfinite(v) and v >= 0 for v in (t, wall)):
        raise CheckpointError(f"{path}: damaged header (time {t!r}, wall {wall!r})")
    return Loaded(float(t), float(wall), arrays, path=path)


@dataclass
class Session:
    """Checkpoints of one ``simulate`` run: where they go, how often, where to resume from.

    Attributes:
        scenario: the run's scenario (an engine path checkpoints only this one).
        path: where checkpoints are written (None: none are).
        every: the cadence [s of wall time] (module docstring).
        resume: the checkpoint to start from, or None.
        saves: how many were written; last_save_s: how long the last one took [s].
    """

    scenario: Scenario
    path: Path | None
    every: float
    resume: Path | None = None
    saves: int = 0
    last_save_s: float = 0.0
    _since: float = field(default_factory=time.perf_counter)

    def loaded(self, kind: str) -> Loaded | None:
        """The checkpoint to resume from, read and checked for engine path ``kind``."""
        return None if self.resume is None else load(self.resume, kind, self.scenario)

    def due(self) -> bool:
        """Whether the cadence asks for a save now."""
        if self.path is None:
            return False
        waited = time.perf_counter() - self._since
        return waited >= max(self.every, 10.0 * self.last_save_s)

    def save(self, kind: str, t: float, wall: float, arrays: dict[str, np.ndarray]) -> None:
        """Write a checkpoint now."""
        start = time.perf_counter()
        save(self.path, kind, self.scenario, t, wall, arrays)
        self._since = time.perf_counter()
        self.last_save_s = self._since - start
        self.saves += 1

    def on_exit_ok(self) -> bool:
        """Whether a save on the way out (after a stop signal) is quick enough to make."""
        return self.path is not None and self.last_save_s < EXIT_SAVE_S

    def pause_point(self, held, kind: str, t: float, wall: float,
                    arrays: Callable[[], dict[str, np.ndarray]]) -> None:
        """A run's pause point under :func:`mjbridge.runcontrol.deferred` (``held``): save
        ``arrays()`` if the cadence asks, or after a stop signal if the save is quick enough,
        then deliver the noted signal (which ends the run)."""
        stopping = held.pending is not None
        if self.on_exit_ok() if stopping else self.due():
            self.save(kind, t, wall, arrays())
        held.check()


_SESSION: ContextVar[Session | None] = ContextVar("mjbridge_checkpoint_session", default=None)


@contextlib.contextmanager
def session(scenario: Scenario, path: str | Path | None, every: float,
            resume: str | Path | None) -> Iterator[Session | None]:
    """Checkpoint (``path``) and/or resume (``resume``) the run of ``scenario`` in this block."""
    if path is None and resume is None:
        yield None
        return
    s = Session(scenario, None if path is None else Path(path), every,
                None if resume is None else Path(resume))
    token = _SESSION.set(s)
    try:
        yield s
    finally:
        _SESSION.reset(token)


def session_for(scenario: Scenario) -> Session | None:
    """The open session if it is ``scenario``'s (runs inside an analysis have none)."""
    s = _SESSION.get()
    if s is None or scenario_key(s.scenario) != scenario_key(scenario):
        return None
    return s


def unsupported(where: str) -> CheckpointError:
    """The error for a path that cannot checkpoint (no silent run without them)."""
    return CheckpointError(f"--checkpoint and --resume are not available for {where}")

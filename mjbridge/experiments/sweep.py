"""The sweep runner: independent points in parallel, each finished point stored on disk.

A sweep is a list of points, each a JSON-able dict handed to a module-level worker function
that returns a JSON-able dict. Each finished point is written at once (atomically: a temporary
file renamed over the final name) to ``cache_dir/<sweep name>/<key>.json``, where the key hashes
the point, the worker and the physics sources, so a rerun (or a resumed, killed run) skips
finished points and a change of the dynamics code recomputes them. A point file is either absent
or complete, and it is used only if it validates (a JSON object holding this very point and a
result the sweep's ``check`` accepts); otherwise the point is computed again and the reason is
recorded in ``SweepStats.invalid``. While a sweep computes a point it holds ``<key>.claim``
(created with ``O_CREAT | O_EXCL``, holding its process id and host): a second sweep on the same
store waits for a claimed point instead of computing it too, and takes over a claim whose process
has ended (same host) or that is older than ``CLAIM_STALE_S`` (another host).

Points run in this process (``jobs=1``), on a local process pool (``jobs > 1``, the default
backend) or on a Dask cluster (``scheduler="tcp://HOST:PORT"`` for a running scheduler, or
``scheduler="local:N"`` for a ``LocalCluster`` of N single-threaded worker processes). A point
whose worker process dies is resubmitted (``retries`` times; on Dask the scheduler also moves
the tasks of a lost worker). A point whose worker raises is recorded as failed in
``<key>.error.json`` with its error and traceback; with ``on_error="record"`` the sweep goes on
and the point's result is ``None``; with ``"raise"`` (the default) the worker's exception is
raised once the record is written. Failed points are computed again on a later run only with
``retry_failed=True``.

Results come back in the order of the points, identical whatever the backend and the number of
workers (each point is deterministic: its randomness is its scenario's seed).
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import json
import multiprocessing
import os
import signal
import socket
import sys
import threading
import time
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from mjbridge.errors import MjbridgeError
from mjbridge.files import write_text
from mjbridge.limits import check_jobs


class SweepError(MjbridgeError):
    """A sweep file, a scheduler address or a sweep's points are malformed or failed."""


@functools.lru_cache(maxsize=1)
def physics_digest() -> str:
    """Hash of every source a sweep point's result depends on.

    The engines (analytic and MuJoCo), the walker models, the model files, the controller, gait,
    parameters, measures (and the onset rule) and the point workers: a change to any of them
    recomputes cached points.
    """
    root = Path(__file__).resolve().parent.parent
    files = sorted([*root.glob("analytic/*.py"), *root.glob("mujoco/*.py"),
                    *root.glob("analysis/*.py"), *root.glob("walkers/*.py"),
                    root / "controller.py", root / "gait.py", root / "onset.py",
                    root / "params.py", root / "units.py", root / "experiments" / "workers.py"])
    models = sorted(root.parent.glob("models/*.xml")) or sorted(root.glob("models/*.xml"))
    digest = hashlib.sha256()
    for f in [*files, *models]:
        digest.update(f.name.encode())
        digest.update(f.read_bytes())
    return digest.hexdigest()[:16]


def point_key(worker: Callable, point: dict) -> str:
    """Cache key of one point: hash of worker name, point and physics sources."""
    blob = json.dumps({"worker": f"{worker.__module__}.{worker.__qualname__}", "point": point,
                       "physics": physics_digest()}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:24]


CLAIM_STALE_S = 24 * 3600.0  # age after which a claim of another host is taken over [s]
WAIT_POLL_S = 0.5  # how often a sweep looks at points another sweep is computing [s]
MAX_POINT_FILE = 64 * 2**20  # bytes of one point file read from the store


def _write_atomic(path: Path, data: dict) -> None:
    write_text(path, json.dumps(data))


def _read(path: Path) -> tuple[object | None, str | None]:
    """``(parsed JSON, None)``, ``(None, None)`` if absent, ``(None, why)`` if unreadable."""
    try:
        if path.stat().st_size > MAX_POINT_FILE:
            return None, f"{path.name} is larger than {MAX_POINT_FILE} bytes"
        return json.loads(path.read_bytes().decode("utf-8")), None
    except FileNotFoundError:
        return None, None
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
        return None, f"{path.name} is not readable JSON ({type(exc).__name__})"


def stored_result(path: Path, point: dict, check: Callable[[dict], str | None] | None = None
                  ) -> tuple[dict | None, str | None]:
    """The stored result of ``point`` at ``path`` if it validates.

    Returns:
        ``(result, None)``; ``(None, None)`` if there is no file; ``(None, why)`` if the file
        does not validate (not JSON, not an object, another point, no result object, or a result
        ``check`` refuses).
    """
    data, why = _read(path)
    if data is None and why is None:
        return None, None if not path.exists() else f"{path.name} holds JSON null"
    if why is not None:
        return None, why
    if not isinstance(data, dict):
        return None, f"{path.name} holds a JSON {type(data).__name__}, not an object"
    if data.get("point") != point:
        return None, f"{path.name} holds another point"
    result = data.get("result")
    if not isinstance(result, dict):
        return None, f"{path.name}: result is {type(result).__name__}, not an object"
    if check is not None:
        problem = check(result)
        if problem:
            return None, f"{path.name}: {problem}"
    return result, None


def stored_failure(path: Path, point: dict) -> str | None:
    """The error message of a valid failure record of ``point`` at ``path`` (else ``None``)."""
    data, _ = _read(path)
    if (isinstance(data, dict) and data.get("point") == point
            and isinstance(data.get("error"), str)):
        return data["error"]
    return None


def claim_path(path: Path) -> Path:
    """The claim file of the point stored at ``path``."""
    return path.with_name(path.name[: -len(".json")] + ".claim")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _stale(claim: Path) -> bool:
    try:
        age = time.time() - claim.stat().st_mtime
    except FileNotFoundError:
        return True
    data, _ = _read(claim)
    if not (isinstance(data, dict) and isinstance(data.get("pid"), int)
            and isinstance(data.get("host"), str)):
        return age > 60.0  # a claim being written, or garbage left behind
    if data["host"] == socket.gethostname():
        return data["pid"] == os.getpid() or not _alive(data["pid"])
    return age > CLAIM_STALE_S


def take_claim(path: Path) -> bool:
    """Claim the point stored at ``path`` for this process; ``False`` if another one holds it."""
    claim = claim_path(path)
    claim.parent.mkdir(parents=True, exist_ok=True)
    for _ in range(2):
        try:
            fd = os.open(claim, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            if _stale(claim):
                claim.unlink(missing_ok=True)
                continue
            return False
        with os.fdopen(fd, "w") as fh:
            json.dump({"pid": os.getpid(), "host": socket.gethostname(), "time": time.time()},
                      fh)
        return True
    return False


def error_path(path: Path) -> Path:
    """Where the failure record of the point stored at ``path`` goes."""
    return path.with_name(path.name[: -len(".json")] + ".error.json")


@dataclass
class SweepStats:
    """What a sweep did.

    Attributes:
        computed: points computed by this call.
        cached: points taken from the store.
        failed: points whose worker raised (now or, kept, on an earlier run).
        resubmitted: submissions repeated because a worker process died.
        errors: ``{point index: error message}`` of the failed points.
        invalid: ``{point index: why}`` of stored files that did not validate (recomputed).
        waited: points another sweep on the same store was computing, taken from it.
    """

    computed: int = 0
    cached: int = 0
    failed: int = 0
    resubmitted: int = 0
    errors: dict[int, str] = field(default_factory=dict)
    invalid: dict[int, str] = field(default_factory=dict)
    waited: int = 0


def _describe(exc: BaseException) -> dict:
    """Failure record of a point: one-line error and the full traceback (remote part too)."""
    return {"error": f"{type(exc).__name__}: {exc}",
            "traceback": "".join(traceback.format_exception(exc))}


def parse_scheduler(scheduler: str | None) -> tuple[str, int | str | None]:
    """``None`` / ``"processes"`` -> local pool, ``"local:N"`` -> LocalCluster, ``tcp://...``."""
    if scheduler is None or scheduler in ("", "processes", "pool"):
        return "pool", None
    if scheduler == "local" or scheduler.startswith("local:"):
        text = scheduler.partition(":")[2] or str(os.cpu_count() or 1)
        try:
            n = int(text)
        except ValueError:
            raise SweepError(f"scheduler {scheduler!r}: expected local:N with N workers") from None
        if n < 1:
            raise SweepError(f"scheduler {scheduler!r}: need at least one worker")
        check_jobs(n, f"scheduler {scheduler!r}: N")
        return "local", n
    if "://" in scheduler:
        return "address", scheduler
    raise SweepError(f"unknown scheduler {scheduler!r}: use local:N or tcp://HOST:PORT")


def run_sweep(name: str, worker: Callable[[dict], dict], points: Sequence[dict], *,
              jobs: int = 1, cache_dir: str | Path | None = None, progress: bool = False,
              stats: SweepStats | None = None, scheduler: str | None = None,
              retries: int = 2, on_error: str = "raise",
              retry_failed: bool = False,
              check: Callable[[dict], str | None] | None = None) -> list[dict | None]:
    """Evaluate ``worker(point)`` for every point, in parallel, with an on-disk store.

    Args:
        name: sweep name (the store sub-folder).
        worker: module-level function of one JSON-able dict returning a JSON-able dict.
        points: the points.
        jobs: local worker processes (1 = in this process); ignored with a Dask scheduler.
        cache_dir: store folder; ``None`` stores nothing (and cannot resume).
        progress: show a progress bar on stderr.
        stats: filled with what was computed, taken from the store or failed.
        scheduler: ``None`` for the local pool, ``"local:N"`` for a Dask ``LocalCluster`` of N
            workers, ``"tcp://HOST:PORT"`` for a running Dask scheduler.
        retries: resubmissions of a point whose worker process died.
        on_error: ``"raise"`` (after recording the failure) or ``"record"`` (result ``None``,
            the sweep goes on).
        retry_failed: compute points that failed on an earlier run again.
        check: validates a stored result (``None`` if good, else why not); a stored point it
            refuses is computed again.

    Returns:
        The results, in the order of ``points`` (``None`` for failed points).

    Raises:
        Exception: the worker's own exception, if a point raised and ``on_error="raise"``.
        SweepError: a point's worker died more than ``retries`` times, or a bad scheduler.
    """
    if on_error not in ("raise", "record"):
        raise SweepError(f"on_error must be 'raise' or 'record', not {on_error!r}")
    check_jobs(jobs, "jobs")
    backend, arg = parse_scheduler(scheduler)
    stats = stats if stats is not None else SweepStats()
    results: list[dict | None] = [None] * len(points)
    paths: list[Path | None] = [None] * len(points)
    todo = []
    for i, point in enumerate(points):
        if cache_dir is not None:
            paths[i] = Path(cache_dir) / name / f"{point_key(worker, point)}.json"
            hit, why = stored_result(paths[i], point, check)
            if hit is not None:
                results[i] = hit
                stats.cached += 1
                continue
            if why is not None:
                stats.invalid[i] = why
            if not retry_failed and on_error == "record":
                failed = stored_failure(error_path(paths[i]), point)
                if failed is not None:
                    stats.failed += 1
                    stats.errors[i] = failed
                    continue
        todo.append(i)
    bar = None
    if progress and todo:
        bar = tqdm(total=len(todo), desc=name, unit="pt", leave=False, disable=None)

    held: set[int] = set()

    def release(i: int) -> None:
        if i in held:
            held.discard(i)
            claim_path(paths[i]).unlink(missing_ok=True)

    def finish(i: int, value: dict) -> None:
        results[i] = value
        stats.computed += 1
        if paths[i] is not None:
            _write_atomic(paths[i], {"point": points[i], "result": value})
            error_path(paths[i]).unlink(missing_ok=True)
            release(i)
        if bar is not None:
            bar.update(1)

    def fail(i: int, exc: BaseException) -> None:
        record = _describe(exc)
        stats.failed += 1
        stats.errors[i] = record["error"]
        if paths[i] is not None:
            _write_atomic(error_path(paths[i]), {"point": points[i], **record})
            release(i)
        if bar is not None:
            bar.update(1)
        if on_error == "raise":
            raise exc

    def compute(indices: list[int]) -> None:
        if backend == "pool" and (jobs <= 1 or len(indices) <= 1):
            for i in indices:
                try:
                    value = worker(points[i])
                except Exception as exc:  # noqa: BLE001 - every failure of a point is recorded
                    fail(i, exc)
                    continue
                finish(i, value)
        elif backend == "pool":
            _run_pool(worker, points, indices, jobs, retries, finish, fail, stats)
        else:
            _run_dask(worker, points, indices, backend, arg, retries, finish, fail)

    # One process computing in turn claims each point just before computing it, so sweeps on
    # one store share the points; a pool or cluster claims what it submits.
    one_by_one = backend == "pool" and jobs <= 1
    pending = todo
    try:
        while pending:
            mine, busy = [], []
            for i in pending:
                if paths[i] is None:
                    mine.append(i)
                    continue
                if not take_claim(paths[i]):
                    busy.append(i)
                    continue
                held.add(i)
                # Another sweep may have stored it since this one looked: take it from there.
                hit, _ = stored_result(paths[i], points[i], check)
                if hit is not None:
                    release(i)
                    results[i] = hit
                    stats.waited += 1
                    if bar is not None:
                        bar.update(1)
                elif one_by_one:
                    compute([i])
                else:
                    mine.append(i)
            if mine:
                compute(mine)
            if busy and len(busy) == len(pending):
                time.sleep(WAIT_POLL_S)  # every point left is being computed elsewhere
            pending = busy
    finally:
        for i in list(held):
            release(i)
        if bar is not None:
            bar.close()
    return results


def _run_pool(worker, points, todo, jobs, retries, finish, fail, stats) -> None:
    """Local process pool; a pool broken by a dying worker is rebuilt and its points resubmitted."""
    ctx = multiprocessing.get_context("spawn")
    tries = dict.fromkeys(todo, 0)
    pending = list(todo)
    while pending:
        pool = ProcessPoolExecutor(max_workers=min(jobs, len(pending)), mp_context=ctx,
                                   initializer=_worker_init, initargs=(os.getpid(),))
        broken = False
        try:
            futures = {pool.submit(worker, points[i]): i for i in pending}
            pending = []
            waiting = set(futures)
            while waiting:
                done, waiting = wait(waiting, return_when=FIRST_COMPLETED)
                for fut in done:
                    i = futures[fut]
                    try:
                        value = fut.result()
                    except BrokenProcessPool:
                        broken = True
                        pending.append(i)
                        continue
                    except Exception as exc:  # noqa: BLE001 - the point's own failure
                        fail(i, exc)
                        continue
                    finish(i, value)
        except BaseException:
            # Interrupted (Ctrl-C, SIGTERM) or a point raised: end the workers now rather than
            # wait for the points they are computing.
            _end_workers(pool)
            raise
        finally:
            pool.shutdown(wait=not broken, cancel_futures=True)
        for i in pending:
            tries[i] += 1
            stats.resubmitted += 1
            if tries[i] > retries:
                raise SweepError(f"point {i}: its worker process died {tries[i]} times")


def _end_workers(pool: ProcessPoolExecutor) -> None:
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        if proc.is_alive():
            proc.kill()
    pool.shutdown(wait=False, cancel_futures=True)


PR_SET_PDEATHSIG = 1  # prctl option (linux/prctl.h): signal sent when the parent ends


def _worker_init(parent: int) -> None:
    """Initialiser of a local pool worker: the worker ends when the sweep process ends.

    On Linux the kernel sends SIGKILL to the worker when its parent dies (``PR_SET_PDEATHSIG``);
    everywhere a daemon thread also checks twice a second that the parent is still the one that
    started it (a dead parent's children are re-parented), and ends the worker if not.
    """
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            if libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) != 0:
                print(f"mjbridge: warning: prctl(PR_SET_PDEATHSIG) failed (errno "
                      f"{ctypes.get_errno()}); the parent watchdog alone ends this worker",
                      file=sys.stderr)
        except (OSError, AttributeError) as exc:
            print(f"mjbridge: warning: no prctl ({exc}); the parent watchdog alone ends this "
                  "worker", file=sys.stderr)
    if os.getppid() != parent:
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True,
                     name="mjbridge-parent-watchdog").start()


def _watch_parent(parent: int) -> None:
    while True:
        time.sleep(0.5)
        if os.getppid() != parent:
            os._exit(1)


PARENT_ENV = "MJBRIDGE_SWEEP_PARENT"  # the sweep process's pid, for its LocalCluster's workers


def dask_setup(worker) -> None:
    """Dask's preload hook (``LocalCluster(preload=[this module])``): :func:`_worker_init` in
    every worker of our LocalCluster as it starts, before it takes a task, so that a sweep killed
    while its cluster is still starting leaves no worker behind."""
    parent = os.environ.get(PARENT_ENV)
    if parent is not None:
        _worker_init(int(parent))


def _run_dask(worker, points, todo, backend, arg, retries, finish, fail) -> None:
    """Dask backend: a LocalCluster of ``arg`` workers or the scheduler at address ``arg``.

    The scheduler moves the tasks of a worker that dies to another one; a task whose workers
    died more than ``retries`` times ends as ``KilledWorker`` (a sweep error). A point's own
    exception is not retried (the simulation is deterministic): it is recorded as failed.
    """
    try:  # the optional extra [sweep] (dask.distributed: ~1.7 s to import)
        import dask
        from distributed import Client, KilledWorker, LocalCluster, as_completed
    except ImportError as exc:  # pragma: no cover - distributed is a declared dependency
        raise SweepError(f"the Dask backend needs dask.distributed: {exc}") from None
    cluster = None
    with dask.config.set({"distributed.scheduler.allowed-failures": retries}):
        try:
            if backend == "local":
                # Our workers end with this process (dask_setup, preloaded as they start).
                cluster = LocalCluster(n_workers=arg, threads_per_worker=1, processes=True,
                                       dashboard_address=None, preload=[__name__],
                                       env={PARENT_ENV: str(os.getpid())})
                client = Client(cluster)
            else:
                try:
                    client = Client(arg, timeout="20s")
                except OSError as exc:
                    raise SweepError(f"cannot reach the Dask scheduler at {arg}: {exc}") from None
            with client:
                # pure=False: one computation per submission (the store deduplicates points).
                futures = {client.submit(worker, points[i], pure=False, retries=0): i
                           for i in todo}
                for fut in as_completed(futures):
                    i = futures[fut]
                    try:
                        value = fut.result()
                    except KilledWorker as exc:
                        raise SweepError(f"point {i}: its workers died: {exc}") from None
                    except Exception as exc:  # noqa: BLE001 - the point's own failure
                        fail(i, exc)
                        continue
                    finish(i, value)
        finally:
            if cluster is not None:
                cluster.close()


def store_status(name: str, worker: Callable, points: Sequence[dict],
                 cache_dir: str | Path,
                 check: Callable[[dict], str | None] | None = None) -> list[str]:
    """``"done"``, ``"failed"`` or ``"pending"`` for each point, from the store alone."""
    out = []
    for point in points:
        path = Path(cache_dir) / name / f"{point_key(worker, point)}.json"
        hit, _ = stored_result(path, point, check)
        if hit is not None:
            out.append("done")
            continue
        failed = stored_failure(error_path(path), point)
        out.append("failed" if failed is not None else "pending")
    return out

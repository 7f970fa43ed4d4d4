"""Reliability of sweeps: stored points validated (bad ones recomputed), one claim per point,
and pool workers that end with their parent."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from mjbridge.cli import main
from mjbridge.experiments.declarative import load_spec, load_table, measure_point, status
from mjbridge.experiments.sweep import SweepStats, claim_path, point_key, run_sweep

SWEEP = """
[sweep]
name = "s"
measures = ["bridge_rms", "regime", "footsteps", "fallen", "step_width.mean"]
seeds = [1, 2, 3]
store = "store"

[set]
"run.duration" = {duration}
"run.sample_interval" = {interval}
"crowd.groups" = 2
"crowd.pedestrians" = 100
"""


def _sweep(tmp_path: Path, duration: float = 5.0, interval: float = 0.1) -> Path:
    path = tmp_path / "sw.toml"
    path.write_text(SWEEP.format(duration=duration, interval=interval))
    return path


def _files(path: Path) -> list[Path]:
    spec = load_spec(path)
    return [spec.store / spec.name / f"{point_key(measure_point, p)}.json"
            for p in spec.points()]


def _corruptions(point: dict, good: dict, rng) -> list[bytes]:
    res = good["result"]
    bad_results = [None, [], "x", 5, {**res, "regime": 5}, {**res, "bridge_rms": "big"},
                   {**res, "footsteps": -1}, {**res, "footsteps": 1.5},
                   {**res, "fallen": [{"biped": "a"}]}, {**res, "fallen": 3},
                   {k: v for k, v in res.items() if k != "regime"}, {**res, "extra": 1},
                   {**res, "step_width.mean": [1]}, {**res, "bridge_rms": True}]
    out = [rng.integers(0, 256, n, dtype=np.uint8).tobytes() for n in (0, 1, 50, 500)]
    out += [json.dumps(v).encode() for v in ([1, 2], "text", None, 3.5, {"point": point})]
    out += [json.dumps({"point": point, "result": r}).encode() for r in bad_results]
    out += [json.dumps({"point": {**point, "settings": {}}, "result": res}).encode(),
            b"[" * 100000, b"\xff\xfe" + b"{}"]
    return out


def test_invalid_point_files_are_recomputed_never_used(tmp_path, capsys):
    path = _sweep(tmp_path)
    assert main(["sweep", str(path), "--no-progress"]) == 0
    capsys.readouterr()
    files = _files(path)
    goods = [json.loads(f.read_text()) for f in files]
    rng = np.random.default_rng(3)
    variants = _corruptions(goods[0]["point"], goods[0], rng)
    for k, blob in enumerate(variants):
        target = files[k % len(files)]
        target.write_bytes(blob)
        assert status(path)["done"] == len(files) - 1
        table = load_table(path)
        assert (table["status"] == "pending").sum() == 1
        assert main(["sweep-status", str(path), "--json"]) == 0
        assert json.loads(capsys.readouterr().out)["pending"] == 1
        assert main(["sweep", str(path), "--no-progress"]) == 0
        out = capsys.readouterr().out
        assert "computed 1," in out and "not valid" in out and "computed again" in out, out
        assert json.loads(target.read_text()) == goods[k % len(files)]


def test_a_claimed_point_is_waited_for_not_computed(tmp_path):
    path = _sweep(tmp_path)
    spec = load_spec(path)
    points = spec.points()
    files = _files(path)
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        files[0].parent.mkdir(parents=True)
        claim_path(files[0]).write_text(json.dumps(
            {"pid": holder.pid, "host": os.uname().nodename, "time": time.time()}))
        done = {"point": points[0], "result": measure_point(points[0])}

        def other_sweep_finishes():
            time.sleep(1.0)
            files[0].write_text(json.dumps(done))
            claim_path(files[0]).unlink()

        t = threading.Thread(target=other_sweep_finishes)
        t.start()
        stats = SweepStats()
        results = run_sweep(spec.name, measure_point, points, cache_dir=spec.store,
                            stats=stats, on_error="record")
        t.join()
    finally:
        holder.kill()
        holder.wait()
    assert stats.waited == 1 and stats.computed == len(points) - 1
    assert results[0] == done["result"]
    assert not any(claim_path(f).exists() for f in files)


@pytest.mark.parametrize("content", ["dead", "garbage-old", "other-host-old"])
def test_stale_claims_are_taken_over(tmp_path, content):
    path = _sweep(tmp_path)
    spec = load_spec(path)
    files = _files(path)
    files[0].parent.mkdir(parents=True)
    claim = claim_path(files[0])
    if content == "dead":
        gone = subprocess.Popen([sys.executable, "-c", "pass"])
        gone.wait()
        claim.write_text(json.dumps({"pid": gone.pid, "host": os.uname().nodename, "time": 0}))
    elif content == "garbage-old":
        claim.write_bytes(b"\x00garbage")
    else:
        claim.write_text(json.dumps({"pid": 1, "host": "elsewhere", "time": 0}))
    old = time.time() - 2 * 24 * 3600
    os.utime(claim, (old, old))
    stats = SweepStats()
    run_sweep(spec.name, measure_point, spec.points(), cache_dir=spec.store, stats=stats)
    assert stats.computed == len(files) and not claim.exists()


def test_two_sweeps_on_one_store_share_the_points(tmp_path):
    path = _sweep(tmp_path, duration=60.0)
    cmd = [sys.executable, "-m", "mjbridge.cli", "sweep", str(path), "--no-progress"]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    computed = [int(o.split("computed ")[1].split(",")[0]) for o, _ in outs]
    assert sum(computed) == len(_files(path)), outs
    assert status(path)["done"] == len(_files(path))


# ------------------------------------------------------------------------- orphans
def _children(pid: int) -> list[int]:
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            fields = stat.rsplit(")", 1)[1].split()
            if int(fields[1]) == pid and fields[0] != "Z":
                out.append(int(entry.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads the process table from /proc")
def still_alive(pids: list[int], timeout: float = 10.0) -> list[int]:
    """Those of ``pids`` still running after up to ``timeout`` seconds of waiting for them."""
    deadline = time.time() + timeout
    while time.time() < deadline and any(_alive(p) for p in pids):
        time.sleep(0.2)
    return [p for p in pids if _alive(p)]


def pool_workers(pid: int, count: int, timeout: float = 60.0) -> list[int]:
    """The multiprocessing workers among the descendants of ``pid``, once ``count`` have started
    (or when ``timeout`` seconds have passed)."""
    workers: list[int] = []
    deadline = time.time() + timeout
    while time.time() < deadline and len(workers) < count:
        time.sleep(0.2)
        workers = [c for c in _children(pid)
                   if b"multiprocessing" in Path(f"/proc/{c}/cmdline").read_bytes()
                   and b"resource_tracker" not in Path(f"/proc/{c}/cmdline").read_bytes()]
    return workers


@pytest.mark.parametrize("backend,sig", [("--jobs=2", signal.SIGKILL),
                                         ("--jobs=2", signal.SIGTERM),
                                         ("--scheduler=local:2", signal.SIGKILL)])
def test_killed_sweep_leaves_no_workers(tmp_path, backend, sig):
    path = _sweep(tmp_path, duration=2e6, interval=10.0)  # points of minutes each
    proc = subprocess.Popen([sys.executable, "-m", "mjbridge.cli", "sweep", str(path),
                             backend, "--no-progress"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        workers = pool_workers(proc.pid, 2)
        assert len(workers) == 2, "the sweep did not start two workers"
        time.sleep(1.0)  # the workers are computing
        everyone = _children(proc.pid)  # workers, Dask's or multiprocessing's helpers
        proc.send_signal(sig)
        proc.wait(timeout=30)
        assert not still_alive(workers)
        assert not still_alive(everyone)
    finally:
        proc.kill()
        proc.wait()
    if sig == signal.SIGTERM:
        assert proc.returncode == 143
        store = load_spec(path).store / "s"
        assert not list(store.glob("*.claim"))  # the claims are released on the way out

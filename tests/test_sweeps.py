"""Declarative sweeps: Dask equals serial, kill and resume, failed points, dead workers."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mjbridge.cli import main
from mjbridge.experiments.declarative import load_spec, load_table, measure_point, run_file, status
from mjbridge.experiments.sweep import SweepError, SweepStats, point_key, run_sweep

SWEEP = """
[sweep]
name = "{name}"
measures = ["bridge_rms", "order_parameter", "footsteps", "step_width.mean"]
seeds = [1, 2]
store = "{store}"

[set]
"run.duration" = {duration}
"crowd.groups" = 2

[grid]
"crowd.pedestrians" = [100, 400]
{extra}
"""


def _write(tmp_path, name="s", store="store", duration=40.0, extra="", file="sweep.toml"):
    path = tmp_path / file
    path.write_text(SWEEP.format(name=name, store=store, duration=duration, extra=extra))
    return path


def test_spec_points_grid_random_and_seeds(tmp_path):
    path = tmp_path / "r.toml"
    path.write_text("""
[sweep]
seeds = {start = 3, count = 2}
[set]
"crowd.pedestrians" = 200
"crowd.groups" = 2
[grid]
"biped.step_frequency" = {start = 0.55, stop = 0.65, num = 3}
[random]
count = 2
seed = 5
"gains.k2" = {uniform = [1.5, 2.5]}
""")
    spec = load_spec(path)
    a = spec.assignments()
    assert len(a) == 3 * 2 * 2
    assert spec.settings == ("biped.step_frequency", "gains.k2", "crowd.seed")
    assert [x["biped.step_frequency"] for x in a[::4]] == pytest.approx([0.55, 0.6, 0.65])
    assert {x["crowd.seed"] for x in a} == {3, 4}
    assert a == load_spec(path).assignments()  # draws come from the file's own seed
    assert all(1.5 <= x["gains.k2"] <= 2.5 for x in a)
    sc = spec.points()[0]["scenario"]
    assert sc["crowd"]["pedestrians"] == 200 and sc["crowd"]["seed"] == 3


@pytest.mark.parametrize("text, match", [
    ("[grid]\n\"crowd.nope\" = [1]\n", "unknown setting"),
    ("[sweep]\nmeasures = [\"nope\"]\n", "unknown measure"),
    ("[nope]\n", "unknown table"),
    ("[grid]\n\"crowd.seed\" = 3\n", "must be a list"),
    ("[random]\ncount = 2\n\"gains.k1\" = {beta = [1, 2]}\n", "unknown distribution"),
    ("[grid\n", "malformed"),
])
def test_bad_sweep_files_are_one_line_errors(tmp_path, capsys, text, match):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(SweepError, match=match):
        load_spec(path)
    assert main(["sweep-status", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and match in err


def test_bad_scheduler(tmp_path):
    path = _write(tmp_path)
    with pytest.raises(SweepError, match="unknown scheduler"):
        run_file(path, scheduler="carrier-pigeon")


def test_two_worker_local_cluster_equals_serial(tmp_path):
    serial = _write(tmp_path, store="serial", file="a.toml")
    dask = _write(tmp_path, store="dask", file="b.toml")
    a = run_file(serial)
    stats = SweepStats()
    b = run_file(dask, scheduler="local:2", stats=stats)
    assert stats.computed == 4 and stats.failed == 0
    assert a == b  # bit-identical measures, same order
    ta, tb = load_table(serial), load_table(dask)
    assert ta.equals(tb)
    assert list(ta.columns[:4]) == ["point", "crowd.pedestrians", "crowd.seed", "status"]
    assert (ta["status"] == "done").all() and ta["bridge_rms"].notna().all()
    # a rerun takes everything from the store
    again = SweepStats()
    assert run_file(dask, scheduler="local:2", stats=again) == a
    assert again.cached == 4 and again.computed == 0


def test_failed_point_is_recorded_and_the_sweep_goes_on(tmp_path, capsys):
    # speed 2.0 at f = 0.6 is a step longer than two legs: GaitError when it is simulated
    path = _write(tmp_path, extra='"biped.speed" = [0.3, 2.0]')
    assert main(["sweep", str(path), "--jobs", "2", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "failed 4" in out and "GaitError" in out
    assert status(path) == {"done": 4, "pending": 0, "failed": 4, "total": 8}
    table = load_table(path)
    bad = table[table["status"] == "failed"]
    assert (bad["biped.speed"] == 2.0).all() and bad["error"].str.contains("GaitError").all()
    assert table.loc[table["status"] == "done", "footsteps"].gt(0).all()
    errors = list((tmp_path / "store" / "s").glob("*.error.json"))
    assert len(errors) == 4
    record = json.loads(errors[0].read_text())
    assert "Traceback" in record["traceback"] and record["point"]["settings"]["biped.speed"] == 2.0
    # a rerun keeps failed points failed without recomputing them
    stats = SweepStats()
    run_file(path, stats=stats)
    assert (stats.cached, stats.failed, stats.computed) == (4, 4, 0)
    assert main(["sweep-status", str(path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["failed"] == 4


def _stored(store):
    """The point files of a store (not the hidden partial file of a write cut short)."""
    return [p for p in store.glob("*.json") if not p.name.startswith(".")]


def test_kill_midway_and_resume_loses_and_recomputes_nothing(tmp_path):
    # 8 points of ~0.4 s each on 2 local processes; the sweep process group is killed with
    # SIGKILL once some points are stored.
    extra = '"biped.step_frequency" = [0.59, 0.6]'
    path = _write(tmp_path, duration=1200.0, extra=extra)
    store = tmp_path / "store" / "s"
    proc = subprocess.Popen([sys.executable, "-m", "mjbridge", "sweep", str(path), "--jobs", "2",
                             "--no-progress"], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if len(_stored(store)) >= 2:
                break
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    before = {p.name: (p.stat().st_mtime_ns, p.read_text()) for p in _stored(store)}
    assert 2 <= len(before) < 8, "kill the sweep while it runs"
    assert not list(store.glob("*.error.json"))
    assert status(path)["done"] == len(before)
    stats = SweepStats()
    resumed = run_file(path, jobs=2, stats=stats)
    assert stats.cached == len(before) and stats.computed == 8 - len(before)
    for name, (mtime, text) in before.items():  # finished points untouched
        assert (store / name).stat().st_mtime_ns == mtime and (store / name).read_text() == text
    fresh = run_file(_write(tmp_path, store="fresh", duration=1200.0, extra=extra,
                            file="fresh.toml"))
    assert resumed == fresh
    assert status(path) == {"done": 8, "pending": 0, "failed": 0, "total": 8}


_CRASH_DIR = "MJBRIDGE_TEST_CRASH_DIR"


def crash_once(point: dict) -> dict:
    """Sweep worker whose process dies the first time it sees each point."""
    marker = Path(os.environ[_CRASH_DIR]) / f"{point['i']}.seen"
    if not marker.exists():
        marker.write_text("")
        os._exit(13)
    return {"square": point["i"] ** 2}


def test_points_of_a_dead_worker_are_retried(tmp_path, monkeypatch):
    monkeypatch.setenv(_CRASH_DIR, str(tmp_path))
    points = [{"i": i} for i in range(3)]
    stats = SweepStats()
    out = run_sweep("crash", crash_once, points, jobs=2, cache_dir=tmp_path / "c", stats=stats,
                    retries=3)
    assert out == [{"square": i * i} for i in range(3)]
    assert stats.resubmitted >= 1 and stats.computed == 3
    for m in tmp_path.glob("*.seen"):
        m.unlink()
    with pytest.raises(SweepError, match="died"):
        run_sweep("crash0", crash_once, points, jobs=2, retries=0)


def test_run_sweep_default_behaviour_is_unchanged(tmp_path):
    # serial, cached, raising: as the reproduction code expects
    path = _write(tmp_path)
    pts = load_spec(path).points()[:2]
    stats = SweepStats()
    first = run_sweep("plain", measure_point, pts, cache_dir=tmp_path / "c", stats=stats)
    assert stats.computed == 2
    assert (tmp_path / "c" / "plain" / f"{point_key(measure_point, pts[0])}.json").is_file()
    bad = dict(pts[0], scenario={**pts[0]["scenario"],
                                 "biped": {**pts[0]["scenario"]["biped"], "speed": 2.0}})
    with pytest.raises(Exception, match="longer than two legs"):
        run_sweep("plain", measure_point, [bad], cache_dir=tmp_path / "c")
    assert run_sweep("plain", measure_point, pts, cache_dir=tmp_path / "c") == first

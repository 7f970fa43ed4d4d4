"""A ramp that ends where its onset is found (``walkers.stop_at_onset``, :mod:`mjbridge.onset`).

The onset rule reads, at each sample, only samples at or before it (except a saved run's
end-of-run case), so a run stopped at the sample where a sustained crossing is confirmed is the
whole run's prefix, array for array, and its onset (time and crowd size) is the whole run's. The
stop sample is where the smoothed log envelope, computed here independently (a moving average
by convolution), has stayed above the level for ONSET_SUSTAIN time units; a crossing that is not
sustained by the end does not stop the run (the saved run's end-of-run onset is then the whole
run's too). The deck in these cases is light (20-30 walkers' worth of the paper's deck per
hundred), so that a few walkers set it in motion within a few hundred time units.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mjbridge import Scenario
from mjbridge import onset as rule
from mjbridge.analysis import measures
from mjbridge.cli import main
from mjbridge.engines import simulate
from mjbridge.errors import ResultError, ScenarioError
from mjbridge.result import Result


def light(mass: float, ramp, duration: float, **updates) -> Scenario:
    """The paper's deck scaled to ``mass`` (its frequency and damping ratio kept), a ramp of
    individual walkers, sampled every 0.5 time units."""
    b = Scenario().surface.bridge
    s = mass / b.mass
    return Scenario().with_updates({
        "surface.bridge.mass": mass, "surface.bridge.damping": b.damping * s,
        "surface.bridge.stiffness": b.stiffness * s, "walkers.ramp": list(ramp),
        "run.duration": duration, "run.sample_interval": 0.5, "crowd.seed": 1, **updates})


def sustained_at(result: Result) -> int | None:
    """First sample where the smoothed log envelope has been at or above ONSET_LEVEL for the
    sustain (computed by convolution, not by mjbridge.onset)."""
    dt = result.scenario.run.sample_interval
    k, need = rule.window(dt), rule.sustain(dt)
    log_a = np.log(np.maximum(measures.envelope(result), 1e-300))
    smooth = np.full(log_a.size, -np.inf)
    smooth[k - 1:] = np.convolve(log_a, np.ones(k) / k, mode="valid")
    run = 0
    for i, up in enumerate(smooth >= math.log(rule.ONSET_LEVEL) - 1e-12):
        run = run + 1 if up else 0
        if run >= need:
            return i
    return None


def assert_prefix(stopped: Result, whole: Result) -> None:
    k = stopped.t.size
    for name in ("t", "bridge_x", "bridge_v", "body", "foot", "next_foot", "planned"):
        np.testing.assert_array_equal(getattr(stopped, name), getattr(whole, name)[:k],
                                      err_msg=name)
    assert stopped.falls == [f for f in whole.falls if f.time <= stopped.end_time]


def test_a_ramp_stopped_at_its_onset_has_the_whole_runs_onset():
    """Analytic engine, point mass: the stopped run is the whole run's prefix up to the sample
    where the crossing is sustained, says why it ended, and its onset is the whole run's."""
    sc = light(20.0, (3, 1, 200.0), 500.0)
    whole = simulate(sc)
    stopped = simulate(sc.with_updates({"walkers.stop_at_onset": True}))
    at = sustained_at(whole)
    assert at is not None and at < whole.t.size - 1
    assert stopped.t.size == at + 1  # ends at the confirming sample (one grid step after it)
    assert stopped.end_time == pytest.approx(whole.t[at] + sc.run.timestep, abs=1e-9)
    assert stopped.ended_early == {"time": stopped.end_time, "reason": rule.ONSET_FOUND}
    assert stopped.stop_reason == rule.ONSET_FOUND
    assert_prefix(stopped, whole)
    found = measures.onset(whole)
    assert found["onset_time"] is not None
    assert measures.onset(stopped) == found
    assert whole.ended_early is None and whole.stop_reason is None


def test_a_crossing_not_sustained_by_the_end_runs_to_the_end():
    """The end-of-run case: the whole run's onset comes from a crossing still above the level
    at its end but not sustained; the stop does not fire, the run ends at its duration with the
    same onset and no stop reason."""
    sc = light(30.0, (2, 1, 100.0), 600.0)
    whole = simulate(sc)
    assert sustained_at(whole) is None
    assert measures.onset(whole)["onset_time"] is not None  # (counted at the end)
    stopped = simulate(sc.with_updates({"walkers.stop_at_onset": True}))
    assert stopped.end_time == whole.end_time == sc.run.duration
    assert stopped.ended_early is None and stopped.stop_reason is None
    assert measures.onset(stopped) == measures.onset(whole)


def test_a_ramp_without_onset_runs_to_its_end():
    """The paper's deck with a few walkers stays at rest: no onset, no stop."""
    sc = Scenario().with_updates({"walkers.ramp": [4, 4, 20.0], "run.duration": 100.0,
                                  "walkers.stop_at_onset": True})
    r = simulate(sc)
    assert r.end_time == sc.run.duration and r.ended_early is None
    assert measures.onset(r)["onset_time"] is None


def test_the_stop_reason_round_trips_and_is_checked_on_load(tmp_path):
    sc = light(20.0, (3, 1, 200.0), 500.0, **{"walkers.stop_at_onset": True})
    r = simulate(sc)
    path = r.save(tmp_path / "r.npz")
    back = Result.load(path)
    assert back.stop_reason == rule.ONSET_FOUND
    assert back.ended_early == r.ended_early
    assert measures.onset(back) == measures.onset(r)
    # a file claiming the stop in a run that could not make it is refused in one line
    r.scenario = sc.with_updates({"walkers.stop_at_onset": False})
    r._write(tmp_path / "bad.npz")
    with pytest.raises(ResultError, match="without walkers.stop_at_onset"):
        Result.load(tmp_path / "bad.npz")
    r.scenario, r.stop_reason = sc, "tired"
    r._write(tmp_path / "bad2.npz")
    with pytest.raises(ResultError, match="stop_reason must be"):
        Result.load(tmp_path / "bad2.npz")


def test_a_stop_at_onset_run_resumes_bit_for_bit(tmp_path, monkeypatch):
    """Stopped (at t >= 300, before the onset is confirmed at 450.5) with a checkpoint, then
    resumed: the same result as the uninterrupted run, array for array, stopped at the same
    sample for the same reason."""
    from mjbridge import checkpoint
    from tests.test_interrupts import assert_same, pause_once_past

    sc = light(20.0, (3, 1, 200.0), 500.0, **{"walkers.stop_at_onset": True})
    ck = tmp_path / "c.npz"
    pause_once_past(monkeypatch, 300.0)
    with checkpoint.session(sc, ck, math.inf, None), pytest.raises(KeyboardInterrupt):
        simulate(sc)
    monkeypatch.undo()
    assert 300.0 <= checkpoint.load(ck, "analytic-individual", sc).t <= 400.0
    with checkpoint.session(sc, None, math.inf, ck):
        resumed = simulate(sc)
    whole = simulate(sc)
    assert_same(resumed, whole)
    assert resumed.stop_reason == whole.stop_reason == rule.ONSET_FOUND


@pytest.mark.parametrize("coupling", ["exact", "deferred"])
def test_mujoco_ramp_stopped_at_its_onset_has_the_whole_runs_onset(coupling):
    """MuJoCo engine, point-mass walkers rebuilt at each arrival and fall, each deck's events
    exact or deferred (a walker re-integrated alone on rigid ground, where the run's stop rule
    has no deck): the stopped run pauses at the confirming sample and ends there; prefix and
    onset are the whole run's."""
    from mjbridge.mujoco.individual import simulate_individual

    sc = light(20.0, (3, 1, 200.0), 460.0, **{"run.engine": "mujoco"})
    whole = simulate_individual(sc, coupling=coupling)
    stopped = simulate_individual(sc.with_updates({"walkers.stop_at_onset": True}),
                                  coupling=coupling)
    at = sustained_at(whole)
    assert at is not None and stopped.t.size == at + 1
    assert stopped.end_time == pytest.approx(whole.t[at], abs=1e-9)
    assert stopped.ended_early["reason"] == rule.ONSET_FOUND
    assert_prefix(stopped, whole)
    assert measures.onset(stopped) == measures.onset(whole)
    assert measures.onset(whole)["onset_time"] is not None


def test_the_watch_fed_in_pieces_finds_the_rules_onset():
    """A synthetic envelope (rest, a fall's kick decaying, growth, saturation) fed to the watch in
    random pieces: it confirms at the first sample where the sustained crossing is complete,
    and its onset is the rule's on the whole series."""
    dt, omega = 0.5, 2.0
    t = np.arange(0.0, 900.0, dt)
    rng = np.random.default_rng(3)
    kick = np.where(t >= 100.0, 1e-3 * np.exp(-(t - 100.0) / 400.0), 0.0)  # a fall at 100
    amp = np.minimum(1e-4 + kick + 1e-4 * np.exp((t - 250.0) / 40.0), 1e-2)
    amp *= 1.0 + 0.1 * rng.standard_normal(t.size) ** 2
    x, v = amp * np.cos(omega * t), -amp * omega * np.sin(omega * t)
    a = rule.envelope(x, v, omega)
    falls = [100.0]
    whole = rule.onset_index(t, a, dt, falls)
    assert whole is not None and t[whole] >= 100.0 + 2 * rule.ONSET_SMOOTH  # after the kick
    assert t[rule.onset_index(t, a, dt, [])] < 100.0  # (without the fall: before it)
    watch = rule.OnsetWatch(dt, omega, capacity=8)
    i = 0
    while True:
        j = min(watch.next_stop() + 1, i + int(rng.integers(1, 400)), t.size)
        if watch.feed(t[i:j], x[i:j], v[i:j], falls):
            break
        i = j
        assert i < t.size
    assert watch.onset == whole
    assert rule.onset_index(t[:watch.stop + 1], a[:watch.stop + 1], dt, falls,
                            to_end=False) == whole
    assert rule.onset_index(t[:watch.stop], a[:watch.stop], dt, falls, to_end=False) is None


@pytest.mark.parametrize("args, words", [
    (["--ramp", "2,2,5", "--duration", "10", "--surface", "span"], "not on 'span'"),
    (["--ramp", "2,2,5", "--duration", "10", "--surface", "treadmill"], "no deck"),
    (["--ramp", "2,2,5", "--duration", "10", "--walker", "hof"], "walker model 'hof'"),
    (["--ramp", "2,2,5", "--duration", "10", "--engine", "accurate"], "not 'accurate'"),
    (["--duration", "10", "--pedestrians", "4", "--individual"], "a crowd that grows"),
    (["--duration", "10"], "a crowd that grows"),
])
def test_stop_at_onset_refuses_meaningless_runs_in_one_line(args, words, capsys):
    assert main(["simulate", "--stop-at-onset", *args]) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and words in lines[0] and "Traceback" not in err


def test_stop_at_onset_must_be_a_boolean_and_is_left_out_when_off():
    with pytest.raises(ScenarioError, match="true or false"):
        Scenario.from_dict({"walkers": {"ramp": [2, 2, 5], "stop_at_onset": "yes"}})
    assert "stop_at_onset" not in Scenario().to_dict()["walkers"]
    on = Scenario.from_dict({"walkers": {"ramp": [2, 2, 5], "stop_at_onset": True}})
    assert json.loads(on.to_json())["walkers"]["stop_at_onset"] is True


def test_a_sweep_point_with_a_checkpoint_resumes_from_it(tmp_path, monkeypatch):
    """The bodies table's ramp points (``simulate_point`` with ``checkpoint``): a point stopped
    by a signal leaves its checkpoint, the next call resumes from it (not from the start) and
    returns the uninterrupted point's numbers; the checkpoint is then removed."""
    from mjbridge import checkpoint
    from mjbridge.experiments.workers import simulate_point
    from tests.test_interrupts import pause_once_past

    sc = light(20.0, (3, 1, 200.0), 500.0, **{"walkers.stop_at_onset": True})
    ck = tmp_path / "store" / "ramp.npz"
    point = {"scenario": sc.to_dict(), "series": ["envelope", "crowd_size"], "series_step": 1.0}
    whole = simulate_point(point)
    saves = []
    pause_once_past(monkeypatch, 300.0, saves)
    with pytest.raises(KeyboardInterrupt):
        simulate_point({**point, "checkpoint": str(ck)})
    monkeypatch.undo()
    assert ck.is_file() and saves
    resumed_from = []
    real = checkpoint.Session.loaded

    def loaded(self, kind):
        got = real(self, kind)
        resumed_from.append(got.t)
        return got

    monkeypatch.setattr(checkpoint.Session, "loaded", loaded)
    again = simulate_point({**point, "checkpoint": str(ck)})
    assert resumed_from == saves[:1]
    assert not ck.exists()
    for key in ("onset_time", "onset_pedestrians", "end_time", "stop_reason", "series",
                "fallen", "bridge_rms"):
        assert again[key] == whole[key], key
    assert whole["stop_reason"] == rule.ONSET_FOUND

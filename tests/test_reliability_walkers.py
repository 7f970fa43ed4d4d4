"""Reliability of individual walkers: ramps, schedules and walker settings of the command line and
of scenario files refused cleanly (exit 2, one line naming the setting) before anything of the
crowd is allocated; the walkers' own frequency spread is the one ``--frequency-sd`` sets."""

from __future__ import annotations

import json
import math

import pytest

from mjbridge import Scenario
from mjbridge.cli import build_parser, main, scenario_from_args
from mjbridge.errors import ScenarioError
from mjbridge.params import MAX_PEDESTRIANS, WalkerParams
from tests.test_reliability_files import assert_clean


def _no_allocation(monkeypatch):
    """Fail the test if the crowd's arrival times are built or a run starts."""
    def refuse(*a, **k):
        raise AssertionError("allocated the crowd or started the run")

    monkeypatch.setattr(WalkerParams, "arrival_times", refuse)
    monkeypatch.setattr("mjbridge.engines.simulate", refuse)


@pytest.mark.parametrize("ramp,named", [
    ("1e9,1e9,1", "walkers.ramp"),          # 2e9 walkers: over the crowd limit
    ("100000000,0,1", "walkers.ramp"),      # 1e8 at t = 0
    ("1,1,1e-300", "walkers.ramp"),         # a walker every 1e-300 time units
    ("0,1e300,1", "walkers.ramp"),
    ("1,1,5e-324", "walkers.ramp"),         # duration / every overflows to infinity
    ("0,1,1000", "brings nobody"),           # the first addition is after the run
    ("nan,1,1", "walkers.ramp[0]"), ("1,inf,1", "walkers.ramp[1]"),
    ("1,1,-inf", "walkers.ramp[2]"), ("-1,1,1", "walkers.ramp[0]"),
    ("1,1,0", "every"), ("0,0,1", "no walkers"), ("1.5,1,1", "start"), ("1,0.5,1", "add"),
])
def test_bad_ramps_refused_before_allocating(ramp, named, monkeypatch, capsys):
    _no_allocation(monkeypatch)
    rc = main(["simulate", f"--ramp={ramp}", "--duration", "2", "--no-progress"])
    assert_clean(rc, capsys.readouterr().err, named)


@pytest.mark.parametrize("args,named", [
    (["--ramp", "2,1,1", "--groups", "1"], "--groups"),
    (["--individual", "--pedestrians", "3", "--groups", "3"], "--groups"),
    (["--individual", "--pedestrians", "2.5"], "whole number"),
    (["--individual", "--pedestrians", "0"], "crowd.pedestrians"),
    (["--individual", "--pedestrians", "2e6"], "crowd.pedestrians"),
    (["--individual", "--pedestrians", "1e6"], "memory"),
    (["--ramp", "2,1,1", "--engine", "accurate"], "accurate"),
    (["--ramp", "2,1,1", "--surface", "treadmill"], "treadmill"),
    (["--ramp", "2,1,1", "--engine", "mujoco", "--body", "pelvis"], "run.body"),
])
def test_bad_walker_options_refused(args, named, monkeypatch, capsys):
    monkeypatch.setenv("MJBRIDGE_MAX_MEMORY", str(2 * 2**30))
    rc = main(["simulate", *args, "--duration", "1", "--no-progress"])
    assert_clean(rc, capsys.readouterr().err, named)


def test_frequency_sd_sets_the_walkers_spread():
    """``--frequency-sd`` with individual walkers is their spread (not the unused P-group one)."""
    args = build_parser().parse_args(["simulate", "--individual", "--pedestrians", "4",
                                      "--frequency-sd", "0.05"])
    sc = scenario_from_args(args)
    assert sc.walkers.frequency_sd == 0.05
    assert sc.crowd.frequency_sd == Scenario().crowd.frequency_sd


def test_walker_count_is_the_schedule_without_arrays():
    """count() is the size of arrival_times() for every kind of schedule."""
    for wp, duration, n in [(WalkerParams(ramp=(5, 3, 10.0)), 100.0, None),
                            (WalkerParams(ramp=(5, 3, 10.0)), 100.5, None),
                            (WalkerParams(ramp=(1, 2, 7.0)), 7.0, None),
                            (WalkerParams(arrivals=(0.0, 1.0, 1.0)), 5.0, None),
                            (WalkerParams(individual=True), 5.0, 12.0)]:
        assert wp.count(duration, n or 1.0) == wp.arrival_times(duration, n or 1.0).size
    # 5 at t = 0 and 3 at each of t = 10, 20, ..., 90 (not at the end, t = 100): 5 + 9 * 3
    assert WalkerParams(ramp=(5, 3, 10.0)).count(100.0, 1.0) == 32


def _walkers_file(tmp_path, walkers: dict, **run) -> object:
    data = {"walkers": walkers, "run": {"duration": 10.0, **run}}
    path = tmp_path / "w.json"
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize("walkers,named", [
    ({"arrivals": [3.0, 1.0]}, "increasing"),
    ({"arrivals": [0.0, math.nan]}, "walkers.arrivals[1]"),
    ({"arrivals": [[0.0], [1.0]]}, "walkers.arrivals[0]"),
    ({"arrivals": [0.0] * (int(MAX_PEDESTRIANS) + 1)}, "walkers.arrivals"),
    ({"arrivals": "0,1"}, "walkers.arrivals"),
    ({"arrivals": [0.0, 1.0], "departures": [2.0, 3.0, 4.0]}, "walkers.departures"),
    ({"ramp": [1, 0, 1.0], "departures": [2.0, 3.0]}, "walkers.departures"),
    ({"individual": True, "mass_sd": -0.1}, "walkers.mass_sd"),
    ({"individual": True, "speed_sd": math.inf}, "walkers.speed_sd"),
    ({"individual": True, "frequency_sd": "abc"}, "walkers.frequency_sd"),
    ({"individual": "yes"}, "walkers.individual"),
    ({"ramp": [1, 1]}, "walkers.ramp"),
    ({"ramp": [1, 1, 1], "arrivals": [0.0]}, "not both"),
    ({"ramp": [1e7, 0, 1.0]}, "walkers.ramp"),
    ({"walkers_extra": 1}, "walkers_extra"),
])
def test_bad_walker_sections_refused_with_file_and_key(walkers, named, tmp_path, monkeypatch,
                                                       capsys):
    path = _walkers_file(tmp_path, walkers)
    with pytest.raises(ScenarioError) as info:
        Scenario.load(path)
    assert str(path) in str(info.value) and named in str(info.value)
    _no_allocation(monkeypatch)
    rc = main(["simulate", "--scenario", str(path), "--no-progress"])
    assert_clean(rc, capsys.readouterr().err, path, named)


@pytest.mark.parametrize("walkers,named", [
    ({"individual": True, "mass_sd": 5.0}, "walkers.mass_sd"),        # masses drawn negative
    ({"individual": True, "frequency_sd": 5.0}, "walkers.frequency_sd"),  # no gait exists
])
def test_spreads_that_draw_impossible_walkers_refused(walkers, named, tmp_path, capsys):
    path = _walkers_file(tmp_path, walkers)
    out = tmp_path / "r.npz"
    rc = main(["simulate", "--scenario", str(path), "--pedestrians", "20", "--out", str(out),
               "--no-progress"])
    assert_clean(rc, capsys.readouterr().err, named)
    assert not out.exists()

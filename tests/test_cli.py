"""The command line, as others script it."""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from mjbridge import Result, Scenario
from mjbridge.cli import main


def _run(*args):
    return subprocess.run([sys.executable, "-m", "mjbridge.cli", *args], capture_output=True,
                          text=True)


def test_simulate_json_fields(tmp_path, capsys):
    out = tmp_path / "run.npz"
    rc = main(["simulate", "--surface", "bridge", "--pedestrians", "400", "--groups", "4",
               "--duration", "60", "--seed", "1", "--step-frequency", "0.6", "--speed", "0.3",
               "--gains", "1,2,2,-0.5", "--frequency-sd", "0.0", "--engine", "analytic",
               "--out", str(out), "--json"])
    assert rc == 0
    rep = json.loads(capsys.readouterr().out)
    for key in ("engine", "surface", "pedestrians", "groups", "duration", "seed",
                "step_frequency", "bridge_rms", "order_parameter", "regime", "fallen",
                "wall_seconds"):
        assert key in rep
    assert rep["groups"] == 4 and rep["fallen"] == []
    r = Result.load(out)
    assert r.summary()["bridge_rms"] == pytest.approx(rep["bridge_rms"])


def test_scenario_file_with_overrides(tmp_path, capsys):
    path = Scenario().with_updates({"crowd.pedestrians": 200, "crowd.groups": 2,
                                    "run.duration": 30.0}).save(tmp_path / "s.toml")
    assert main(["simulate", "--scenario", str(path), "--groups", "4", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["pedestrians"] == 200 and rep["groups"] == 4 and rep["duration"] == 30.0


def test_treadmill_and_ground_and_human_summary(capsys):
    assert main(["simulate", "--surface", "treadmill", "--amplitude", "0.03", "--frequency",
                 "0.3", "--duration", "20"]) == 0
    text = capsys.readouterr().out
    assert "treadmill" in text and "bridge RMS" in text
    assert main(["simulate", "--surface", "ground", "--duration", "10", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["bridge_rms"] == 0.0


def test_floquet_and_presets(capsys):
    # the rigid-ground multiplier at f = 0.6 of scripts/make_golden.py (tests/golden.json)
    golden = json.loads((Path(__file__).parent / "golden.json").read_text())
    mu = max(math.hypot(*z) for z in golden["floquet_ground"]["0.6"])
    assert main(["floquet", "--surface", "ground", "--step-frequency", "0.6", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert len(rep["multipliers"]) == 3 and rep["max_abs"] == pytest.approx(mu, abs=1e-5)
    assert main(["floquet", "--surface", "ground", "--step-frequency", "0.6", "--map", "stride",
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["max_abs"] == pytest.approx(mu**2, abs=1e-5)
    # the default preset `paper` is where the stride map gives the paper's 0.4634
    assert main(["floquet", "--surface", "ground", "--map", "stride", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["max_abs"] == pytest.approx(0.4634, abs=1e-4)
    assert main(["floquet", "--surface", "bridge", "--pedestrians", "400", "--json"]) == 0
    assert len(json.loads(capsys.readouterr().out)["multipliers"]) == 5
    assert main(["floquet", "--preset", "floquet", "--surface", "ground", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["max_abs"] == pytest.approx(0.4634, abs=1e-4)
    assert main(["presets"]) == 0
    listing = capsys.readouterr().out
    assert "paper (default)" in listing and "crowd" in listing and "floquet" in listing


@pytest.mark.parametrize("args", [
    ["simulate", "--pedestrians", "-3", "--duration", "5"],
    ["simulate", "--pedestrians", "0", "--duration", "5"],
    ["simulate", "--pedestrians", "3", "--groups", "5", "--duration", "5"],
    ["simulate", "--surface", "moon", "--duration", "5"],
    ["simulate", "--step-frequency", "0.05", "--duration", "5"],
    ["simulate", "--speed", "0.9", "--step-frequency", "0.9", "--duration", "5"],
    ["simulate", "--gains", "1,2", "--duration", "5"],
    ["simulate", "--preset", "nope"],
    ["simulate", "--scenario", "/nonexistent.toml"],
    ["floquet", "--surface", "treadmill", "--map", "step"],
    ["floquet", "--surface", "lava"],
    ["bogus"],
])
def test_invalid_input_one_line_exit_2(args):
    p = _run(*args)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mjbridge: error:"), p.stderr
    assert "Traceback" not in p.stderr


def test_malformed_scenario_file_exit_2(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[crowd\n")
    p = _run("simulate", "--scenario", str(bad))
    assert p.returncode == 2 and "malformed" in p.stderr and "Traceback" not in p.stderr

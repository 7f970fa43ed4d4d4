"""The bodies' comparison table (``mjbridge reproduce bodies``, ``paper.body_table``): the physics
its quick setting must show.

* **Engines agree.** The point mass is the same model on the MuJoCo engine (a registered body)
  and on the analytic engine, so its damping per walker at the deck frequency is one number: the
  two runs' values differ by far less than the stated error (the change of c when the measured
  window is halved, which bounds how well a 200-time-unit window measures c).
* **Massless reduction.** ``pelvis/massless`` (hips at the centre of mass, trunk weightless) is
  the point mass in the pelvis's machinery: the same trajectory to round-off. Its damping takes
  the momentum route of every body (``analysis.treadmill.momentum_coefficients``), the point
  mass's the force law's, and those two routes differ by the force law's trapezoid error over
  its stance forces at the default sampling, ~1.4 % (``tests/test_body_massless.py``: within
  2 %); so the two rows agree within 2 %.
* **N_crit by damping is the deck's damping over the walkers'.** The deck loses its damping at
  ``N = B / -c`` with ``B = 2 zeta omega M``; the table's first evaluation is the same run as
  its damping curve's point at the deck frequency (same scenario, frequency, amplitude), so the
  uncorrected N equals ``2 zeta omega M / -c`` with that c to round-off; each later evaluation
  measures c at the loaded deck's frequency ``f0 sqrt(M / (M + N m_add))`` of the one before,
  and the reported N is ``B / -c`` of the last.
"""

from __future__ import annotations

import json
import math

import pytest

from mjbridge.analysis import critical as cr
from mjbridge.experiments.paper import BODY_COLUMNS, Context, body_table
from mjbridge.experiments.report import (
    BODIES_SECTION,
    bodies_table_lines,
    bodies_table_row,
    update_bodies,
)
from mjbridge.mujoco import bodies

QUICK = Context(quick=True)
FORCE_LAW_ROUTE = 0.02  # relative: the force law's trapezoid error against the momentum route


@pytest.fixture(scope="module")
def point_mass():
    return body_table(QUICK, ("point-mass",), columns=("damping", "critical damping"))


def test_point_mass_damping_is_the_analytic_engines(point_mass):
    mj = point_mass["rows"]["point-mass"]["damping"]
    assert [r["frequency_hz"] for r in mj] == [round(point_mass["fixed"]["deck"]["frequency_hz"],
                                                     6)]
    mj, an = mj[0], point_mass["point_mass_analytic"]
    assert mj["damping"] < 0.0 and not mj["fell"]  # the point mass feeds the deck
    assert abs(mj["damping"] - an["damping"]) <= min(mj["damping_error"], an["damping_error"])


def test_critical_crowd_by_damping_is_the_decks_damping_over_the_walkers(point_mass):
    row = point_mass["rows"]["point-mass"]
    deck = cr.millennium_deck()
    m, f0, zeta = deck.mass, deck.natural_frequency, deck.damping_ratio
    b = 2.0 * zeta * (2.0 * math.pi * f0) * m
    crit = row["critical"]["damping"]
    evals = crit["details"]["evaluations"]
    c0 = row["damping"][0]["damping"]
    assert evals[0]["damping"] == c0  # the same run as the curve's point
    assert crit["details"]["n_uncorrected"] == pytest.approx(b / -c0, rel=1e-12)
    n = b / -evals[0]["damping"]
    for prev, e in zip(evals, evals[1:], strict=False):
        want = f0 * math.sqrt(m / (m + n * prev["added_mass"]))
        assert e["frequency"] == pytest.approx(want, rel=1e-12)
        n = b / -e["damping"]
    assert crit["n_crit"] == pytest.approx(n, rel=1e-12)
    assert not crit["fell"]


def test_massless_pelvis_row_is_the_point_mass_row(point_mass):
    name = bodies.get("pelvis").massless().name
    t = body_table(QUICK, (name,), columns=("damping",))
    got, want = t["rows"][name]["damping"][0], point_mass["rows"]["point-mass"]["damping"][0]
    assert t["rows"][name]["body"] == name and not got["fell"]
    for k in ("damping", "added_mass_kg"):
        assert abs(got[k] - want[k]) < FORCE_LAW_ROUTE * abs(want[k])


def test_unknown_column_is_refused():
    with pytest.raises(Exception, match="unknown columns"):
        body_table(QUICK, ("point-mass",), columns=("damping", "colour"))
    assert "ramp" in BODY_COLUMNS


def _row(body, c, fell=False, crit=None, onsets=(None, None)):
    point = {"frequency_hz": 1.029702, "damping_ns_per_m": None if fell else c,
             "added_mass_kg": None if fell else 40.0, "error_ns_per_m": None if fell else 1.0,
             "fell": fell, "error": None}
    return {"engine": "mujoco", "walker": "biped", "body": body, "damping_method": "simulation",
            "damping": [point], "critical": crit, "rms_N": 400, "rms_m": 0.05, "rms_fell": fell,
            "cost_groups_s": 0.002, "cost_individual_s": None,
            "ramp": {"onset_N_by_seed": list(onsets), "seeds": [1, 2],
                     "pedestrians_final": [12.0, 12.0], "end_time": [60.0, 31.5],
                     "falls_by_seed": [0, 3 if fell else 0]}}


def _table(err, onsets=(160.0, 168.0)):
    walks = {"damping": {"n_crit": 150.0, "error": err, "method": "damping"},
             "simulation": {"n_crit": 157.0, "error": err - 2 if err > 2 else err,
                            "method": "simulation"}}
    falls = {"damping": {"n_crit": None, "error": None, "method": "damping", "fell": True},
             "floquet (in-step)": {"n_crit": 1.0, "error": 1.0, "method": "floquet"},
             "simulation": {"n_crit": 4.0, "error": 0.0, "method": "simulation",
                            "fell": True, "falls_at_N": [4]}}
    rows = {"point-mass": _row("point-mass", -62.0, crit=walks, onsets=onsets),
            "jointed": _row("jointed", None, fell=True, crit=falls)}
    fixed = {"deck": {"mass_kg": 113000.0, "frequency_hz": 1.0297018, "damping_ratio": 0.0075},
             "frequencies_hz": [1.029702], "damping_amplitude_m": 0.0025,
             "damping_duration": 1000.0, "critical_duration": 800.0, "critical_groups": 4,
             "critical_resolution": 8, "rms_N": 400, "seed": 0, "walker": "hof",
             "ramp": {"start": 4, "add": 4, "every": 20, "duration": 60, "seeds": [1, 2]},
             "cost": "wall seconds"}
    anchors = {"arup_stable_N": 156, "arup_onset_N": 166, "arup_source": "Dallard",
               "damping_ns_per_m": -300.0, "damping_source": "Dallard",
               "damping_range_hz": [0.5, 1.0]}
    return {"comparison": {"fixed": fixed, "anchors": anchors, "rows": rows,
                           "point_mass_analytic": None}, "groups": 4, "duration": 800.0}


def test_report_shows_falls_as_outcomes_and_checks_the_walking_bodies():
    """A body that falls has its falls in its cells and takes no part in the verdict; a walking
    body's N_crit by damping and by simulation must agree within their errors (150 +- 10 and
    157 +- 8 do, 150 +- 1 and 157 +- 1 do not) and its ramp must find an onset on every
    seed."""
    lines = bodies_table_lines(_table(10.0))
    jointed = next(ln for ln in lines if ln.startswith("| `jointed`"))
    assert "falls (no damping measured)" in jointed and "falls at N = 4" in jointed
    assert "(a biped fell)" in jointed and "walkers fell: 0, 3 (by seed)" in jointed
    assert jointed.split(" | ")[2] == "falls"
    assert bodies_table_row(_table(10.0))[5] == "reproduced"
    assert bodies_table_row(_table(1.0))[5] == "partly"
    assert bodies_table_row(_table(10.0, onsets=(160.0, None)))[5] == "partly"


def test_reproduce_bodies_report_updates_its_rows_and_section_in_place(tmp_path):
    """The bodies' rows, notes and section are replaced (added the first time); every other line
    of the report stays as it was."""
    bd = _table(10.0)
    bd.update({"N": [100, 400], "headline": {}, "models": {}})
    (tmp_path / "bodies.json").write_text(json.dumps(bd))
    report = tmp_path / "R.md"
    keep = ["# R", "", "| claim | paper | mjbridge | command | figure | verdict |",
            "|---|---|---|---|---|---|", "| other | 1 | 1 | `x` | [a.png](d/a.png) | **partly** |",
            "", "## Notes on each verdict", "", "- **other** (partly): kept", "",
            "## First onsets on the real spans", "", "kept too"]
    report.write_text("\n".join(keep))
    update_bodies(tmp_path, report)
    once = report.read_text().split("\n")
    assert [ln for ln in once if ln and ln in keep] == [ln for ln in keep if ln]
    assert once.index(BODIES_SECTION) < once.index("## First onsets on the real spans")
    rows = [ln for ln in once if "| `mjbridge reproduce bodies` |" in ln]
    assert len(rows) == 2 and all("](d/" not in r for r in rows)
    update_bodies(tmp_path, report)  # a second time: replaced, not added again
    assert report.read_text().split("\n") == once


@pytest.mark.slow
@pytest.mark.parametrize("name", [b for b in bodies.names() if "/" not in b] + ["hof"])
def test_every_method_runs_for_every_body(name):
    """Every column of the quick table for every registered body and hof: each N_crit method
    gives a number or an outcome (a fall, none), never an error message, and a fall is a bool."""
    t = body_table(QUICK, (name,))
    row = t["rows"][name]
    assert set(row["critical"]) == {"damping", "floquet (in-step)", "simulation"}
    for c in row["critical"].values():
        assert not isinstance(c.get("error"), str), (name, c)
        assert isinstance(c["fell"], bool)
    assert isinstance(row["damping"][0]["fell"], bool)
    assert len(row["ramp"]["onset_N_by_seed"]) == len(t["fixed"]["ramp"]["seeds"])


@pytest.mark.slow
def test_massless_pelvis_critical_crowds_are_the_point_masss():
    """The massless pelvis is the point mass to round-off, so its in-step Floquet threshold (an
    integer: the first n with a multiplier above 1 + 1e-6) is the point mass's; its N_crit by
    damping is B / -c with a c within FORCE_LAW_ROUTE of the point mass's (the two damping
    routes, module docstring), so the two N agree within that relative tolerance (to first
    order)."""
    name = bodies.get("pelvis").massless().name
    t = body_table(QUICK, ("point-mass", name), columns=("critical damping", "critical floquet"))
    pm, ml = t["rows"]["point-mass"]["critical"], t["rows"][name]["critical"]
    assert ml["floquet (in-step)"]["n_crit"] == pm["floquet (in-step)"]["n_crit"]
    a, b = pm["damping"]["details"]["n_uncorrected"], ml["damping"]["details"]["n_uncorrected"]
    assert abs(a - b) < FORCE_LAW_ROUTE * a


def test_a_ramp_stopped_at_its_onset_says_so_and_has_no_final_crowd():
    """A ramp that stops at its onset (walkers.stop_at_onset) has no final crowd
    (pedestrians_final None: it did not run to the ramp's end); its cell gives the onsets and
    where each run stopped, and the settings say that a body stops at its onset."""
    bd = _table(10.0, onsets=(146.0, 143.0))
    ramp = bd["comparison"]["rows"]["point-mass"]["ramp"]
    ramp.update({"pedestrians_final": [None, None], "end_time": [4665.0, 4760.0],
                 "stop_reason": ["onset found", "onset found"]})
    bd["comparison"]["fixed"]["ramp"]["stop_at_onset"] = True
    lines = bodies_table_lines(bd)
    row = next(ln for ln in lines if ln.startswith("| `point-mass`"))
    assert "146, 143 (seeds 1, 2; stopped at the onset's confirmation, t = 4665, 4760)" in row
    assert any("(a body stops at its onset)" in ln for ln in lines)
    # with its sampled crowd, the crowd on the deck when the level was crossed: the stop comes
    # ONSET_SUSTAIN (300) after that crossing, at t = 4365 and 4460
    t = [float(k) for k in range(4800)]
    ramp["series"] = [{"t": t, "envelope": [0.0] * len(t),
                       "crowd_size": [50.0 + 10 * (x // 297) for x in t]} for _ in range(2)]
    row = next(ln for ln in bodies_table_lines(bd) if ln.startswith("| `point-mass`"))
    assert "; the level crossed with N = 190, 200 on the deck)" in row
    ramp["onset_N_by_seed"] = [None, None]  # no onset: the ramp's reach from the runs that ended
    ramp.update({"pedestrians_final": [260.0, None], "stop_reason": [None, "onset found"]})
    row = next(ln for ln in bodies_table_lines(bd) if ln.startswith("| `point-mass`"))
    assert "the ramp reached N = 260" in row


def test_a_ramp_on_another_schedule_is_not_shown_as_this_tables_onsets():
    """A row's ramp that ran on another schedule than the table's (its own recorded schedule
    differs; or, recording none, a run ended before the table's duration with no reason: a ramp
    runs to its duration unless its onset or its engine stopped it) says so, not 'none'."""
    bd = _table(10.0, onsets=(None, None))
    ramp = bd["comparison"]["rows"]["point-mass"]["ramp"]
    ramp.update({"pedestrians_final": [6.0, 6.0], "end_time": [50.0, 50.0]})
    ramp.pop("schedule", None)
    ramp.pop("stop_reason", None)

    def cell():
        row = next(ln for ln in bodies_table_lines(bd) if ln.startswith("| `point-mass`"))
        return row.split(" | ")[7]

    assert cell() == "not run on this schedule yet (a shorter ramp, to N = 6)"
    ramp["end_time"] = [60.0, 60.0]  # the table's duration: its onsets (none) are shown
    assert cell().startswith("none, none (seeds 1, 2")
    ramp["schedule"] = {"start": 4, "add": 4, "every": 10, "duration": 60}
    assert cell().startswith("not run on this schedule yet")
    ramp["schedule"]["every"] = 20
    assert cell().startswith("none, none (seeds 1, 2")


def test_body_rows_puts_its_rows_into_the_table_as_saved_when_it_ends(tmp_path, monkeypatch):
    """Two runs of scripts/body_rows.py for different rows at once (each takes hours) keep each
    other's rows: a run puts its recomputed columns into the table as saved when it ends, not
    into the copy it read at its start."""
    import importlib.util
    import json
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scripts" / "body_rows.py"
    spec = importlib.util.spec_from_file_location("body_rows", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    table = tmp_path / "bodies.json"
    rows = {"legs": {"engine": "mujoco", "ramp": "old legs"},
            "jointed": {"engine": "mujoco", "ramp": "old jointed"}}
    table.write_text(json.dumps({"headline": {}, "models": {}, "gaits": {},
                                 "comparison": {"rows": rows}, "meta": {"quick": True}}))

    def other_run_ends_meanwhile(ctx, names, columns):
        saved = json.loads(table.read_text())
        saved["comparison"]["rows"]["jointed"]["ramp"] = "new jointed"
        table.write_text(json.dumps(saved))
        return {"rows": {n: {"engine": "mujoco", "ramp": f"new {n}"} for n in names}}

    monkeypatch.setattr(mod, "body_table", other_run_ends_meanwhile)
    monkeypatch.setattr(mod, "update_bodies", lambda out, report: None)
    monkeypatch.setitem(mod.figures.PLOTTERS, "bodies", lambda data, png: None)
    assert mod.main(["legs", "--columns", "ramp", "--quick", "--out", str(tmp_path)]) == 0
    saved = json.loads(table.read_text())["comparison"]["rows"]
    assert saved["legs"]["ramp"] == "new legs" and saved["jointed"]["ramp"] == "new jointed"

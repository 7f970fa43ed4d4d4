"""Round trip for everything: each cell of walker model x surface x engine x crowd kind x falls
(tests/roundtrip_cells.py) is simulated briefly, saved, loaded, summarised, plotted, drawn as a
frame and put through a one-point sweep. The loaded result equals the saved one array for array
(:data:`mjbridge.layout.MEMBERS`); an individual walker's fall takes it off the deck and the run
goes on; a P group's fall ends the run, which says so (``ended_early``).

Refused cells are listed in :data:`REFUSED` with the one line the code refuses them with;
:func:`test_refused_cells_are_refused_with_their_reason` checks that the code refuses exactly
these (and runs the others). Fast cells run by default; the rest with ``-m slow``.
"""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from mjbridge import layout, walkers  # noqa: E402
from mjbridge.analysis.measures import summary  # noqa: E402
from mjbridge.cli import main  # noqa: E402
from mjbridge.engines import simulate  # noqa: E402
from mjbridge.errors import MjbridgeError  # noqa: E402
from mjbridge.mujoco.bodies import names as body_names  # noqa: E402
from mjbridge.result import load_result  # noqa: E402
from tests.roundtrip_cells import (  # noqa: E402
    CROWDS,
    ENGINE_NAMES,
    MODELS,
    SURFACES,
    Cell,
    cannot_fall,
    cells,
    scenario,
)

BODIES = tuple(b for b in body_names() if b != "point-mass")
SCHEDULED = ("individual", "ramp")  # crowds of individual walkers (a schedule of arrivals)

# (rule, the one line the code refuses with); a rule is a dict of the cell's fields it fixes
# (a tuple: any of these); the first rule a cell matches is the one its refusal must name.
REFUSED: tuple[tuple[dict, str], ...] = (
    ({"model": "phase", "falls": True}, "cannot fall"),  # the model's declaration (falls)
    ({"model": "phase", "engine": "mujoco"}, "runs on the analytic engine"),
    ({"model": "phase", "engine": "accurate"}, "runs on the analytic engine"),
    ({"model": "hof", "engine": "accurate"}, "engine, not 'accurate'"),
    ({"model": "hof-timing", "engine": "accurate"}, "engine, not 'accurate'"),
    ({"model": "biped", "engine": "accurate", "surface": ("ground", "bridge", "treadmill"),
      "crowd": SCHEDULED},
     "individual walkers run on the analytic engine's fast path or on the mujoco engine, "
     "not on 'accurate'"),
    ({"model": "biped", "surface": "treadmill", "crowd": SCHEDULED},
     "individual walkers run on the bridge or on rigid ground, not on the treadmill"),
)


def refused_by_rule(cell: Cell) -> str | None:
    for rule, reason in REFUSED:
        if all(getattr(cell, k) in (v if isinstance(v, tuple) else (v,))
               for k, v in rule.items()):
            return reason
    return None


def refusal(cell: Cell) -> str | None:
    """The code's one line refusing the cell, or None: the model's declaration that it cannot
    fall, then the scenario's settings, then the engine's checks (before any work)."""
    model = walkers.get(cell.model)
    if cell.falls and model.falls:
        return model.falls
    try:
        sc = scenario(cell)
        simulate(sc.with_updates({"run.duration": 2 * sc.run.timestep}))
    except MjbridgeError as exc:
        return str(exc)
    return None


ALL = cells()
RUN = [c for c in ALL if refused_by_rule(c) is None]
# The default cells: every engine, surface, crowd kind and walker model at least once, both
# kinds of fall (an individual's, a P group's); the rest run with -m slow.
FAST_NAMES = ("biped-bridge-analytic-groups-steady",
              "biped-treadmill-accurate-groups-falls", "biped-span-mujoco-crossing-steady",
              "hof-ground-mujoco-ramp-falls", "hof-timing-bridge-analytic-individual-falls",
              "phase-ground-analytic-groups-steady")
FAST = [c for c in RUN if c.name in FAST_NAMES]


def test_the_default_cells_cover_every_engine_surface_crowd_and_model():
    assert len(FAST) == len(FAST_NAMES)
    for field, values in (("engine", ENGINE_NAMES), ("surface", SURFACES), ("crowd", CROWDS),
                          ("model", MODELS), ("falls", (False, True))):
        assert {getattr(c, field) for c in FAST} == set(values), field
    falls = {c.crowd in SCHEDULED for c in FAST if c.falls}
    assert falls == {True, False}  # an individual's fall and a P group's


def test_refused_cells_are_refused_with_their_reason():
    for cell in ALL:
        want = refused_by_rule(cell)
        if want is None:
            continue
        got = refusal(cell)
        assert got is not None and want in got, (cell.name, got)


def _same(a, b) -> bool:
    if a is None or b is None:
        return a is None and b is None
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(
        a, b, equal_nan=a.dtype.kind == "f")


def _json(x):
    return json.loads(json.dumps(x, default=float).replace("NaN", "null"))


def round_trip(cell: Cell, tmp_path):
    sc = scenario(cell)
    result = simulate(sc)
    individual = sc.walkers.enabled
    # falls: an individual's fall leaves the run going, a P group's ends it and says so
    if cell.falls:
        assert result.falls, cell.name
    else:
        assert not result.falls, cell.name
    full = round(sc.run.duration / sc.run.timestep) * sc.run.timestep
    if individual or not result.falls:
        assert result.end_time == pytest.approx(full, abs=1e-9)
        assert result.ended_early is None
        gone = [f for f in result.falls]
        after = result.t[:, None] > np.array([f.time for f in gone]) + 2 * sc.run.timestep
        who = [f.biped for f in gone]
        assert np.isnan(result.body[:, who, 0][after]).all()  # off the deck after its fall
    else:
        early = result.ended_early
        assert early is not None and early["time"] == result.end_time < full
        assert "fell" in early["reason"]
        s = summary(result)
        assert s["ended_early"] == early and s["pedestrians_final"] is None
    # saved, loaded: equal array for array, and the metadata too
    path = result.save(tmp_path / f"{cell.name}.npz")
    back = load_result(path)
    assert back.scenario == result.scenario
    for m in layout.MEMBERS:
        assert _same(getattr(back, m.name), getattr(result, m.name)), (cell.name, m.name)
    assert (back.engine, back.falls, back.end_time) == (result.engine, result.falls,
                                                         result.end_time)
    assert _json(summary(back)) == _json(summary(result))
    # viewed from the file
    assert main(["plot", str(path), "--out", str(tmp_path / "p.png")]) == 0
    t = 0.5 * back.end_time
    assert main(["render-frame", str(path), "--time", f"{t:g}", "--width", "96", "--height", "64",
                 "--out", str(tmp_path / "f.png")]) == 0
    assert (tmp_path / "p.png").stat().st_size > 0 and (tmp_path / "f.png").stat().st_size > 0
    # a one-point sweep of the same scenario gives the same measures (runs are deterministic)
    from mjbridge.experiments.declarative import run_file

    sc.save(tmp_path / "cell.toml")
    (tmp_path / "one.toml").write_text(
        '[sweep]\nname = "one"\nscenario = "cell.toml"\n'
        'measures = ["bridge_rms", "end_time", "footsteps", "fallen"]\n'
        f'seeds = [{sc.crowd.seed}]\n')
    [point] = run_file(tmp_path / "one.toml")
    s = summary(result)
    assert point["end_time"] == s["end_time"] and point["footsteps"] == s["footsteps"]
    assert _json(point["fallen"]) == _json(s["fallen"])
    assert (point["bridge_rms"] == s["bridge_rms"]
            or (math.isnan(point["bridge_rms"]) and math.isnan(s["bridge_rms"])))


@pytest.mark.parametrize("cell", FAST, ids=lambda c: c.name)
def test_round_trip_fast(cell, tmp_path):
    round_trip(cell, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("cell", [c for c in RUN if c not in FAST], ids=lambda c: c.name)
def test_round_trip_slow(cell, tmp_path):
    round_trip(cell, tmp_path)


# ------------------------------------------------------------- cells that do not exist
STILL = [Cell("biped", "ground", e, c, True, b) for e, c, b in
         (("analytic", "groups", "point-mass"), ("analytic", "individual", "point-mass"),
          ("accurate", "groups", "point-mass"), ("mujoco", "groups", "point-mass"),
          ("mujoco", "ramp", "point-mass"), ("mujoco", "groups", "legs"))]


@pytest.mark.parametrize("cell", [pytest.param(c, marks=() if c.engine == "analytic" else
                                               pytest.mark.slow) for c in STILL],
                         ids=lambda c: c.name)
def test_a_biped_without_step_width_cannot_fall_on_still_ground(cell):
    """Why the matrix has no falling cell of such a biped on the ground (roundtrip_cells'
    cannot_fall): under the falling settings (k2 reversed) its lateral state stays at its lane
    with zero velocity throughout (to MuJoCo's rounding over the run's ~1000 RK4 steps,
    ~1e-12), so nothing grows and it walks to the end."""
    assert cannot_fall(cell) and cell not in ALL
    sc = scenario(cell)
    r = simulate(sc)
    assert not r.falls and r.ended_early is None
    x, v = r.body[:, :, 0], r.body[:, :, 3]
    assert np.isfinite(x).any(axis=0).all()  # every walker walked
    assert np.nanmax(np.abs(v)) < 1e-9
    assert (np.nanmax(x, axis=0) - np.nanmin(x, axis=0)).max() < 1e-9


def test_a_lateral_walker_no_leg_reaches_falls_as_it_steps_on(tmp_path):
    """On the MuJoCo engine a hof walker whose mass is a leg length or more from the foot it
    arrives with cannot be put on its pendulum: it falls there (the model's rule for a foot
    out of reach). A P group's run ends at t = 0 with its one sample, which is drawn; the
    individuals' version leaves the others walking (the round-trip cells)."""
    sc = scenario(Cell("hof", "bridge", "mujoco", "groups", True))
    r = simulate(sc)
    # the analytic engine's rows at t = 0 are the same draws: each walker's pendulum length
    # L (its height there) and its mass's offset from its foot
    a = simulate(sc.with_updates({"run.engine": "analytic"}))
    reach = np.abs(a.body[0, :, 0] - a.foot[0, :, 0]) < a.body[0, :, 2]
    assert not reach.all() and reach.any()
    assert [f.biped for f in r.falls] == [int(np.flatnonzero(~reach)[0])]
    assert r.falls[0].time == r.end_time == 0.0 and r.t.size == 1
    assert r.ended_early == {"time": 0.0, "reason": f"group {r.falls[0].biped} fell "
                             f"({r.falls[0].reason})"}
    path = r.save(tmp_path / "r.npz")
    assert main(["render-frame", str(path), "--time", "0", "--width", "96", "--height", "64",
                 "--out", str(tmp_path / "f.png")]) == 0
    assert main(["plot", str(path), "--out", str(tmp_path / "p.png")]) == 0


# ------------------------------------------------------------------------- format versions
def _with_meta(src, dst, **changes):
    import zipfile

    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "meta.npy":
                import io

                meta = json.loads(str(np.load(io.BytesIO(data), allow_pickle=False)))
                meta.update(changes)
                buf = io.BytesIO()
                np.save(buf, np.array(json.dumps(meta)))
                data = buf.getvalue()
            zout.writestr(info, data)
    return dst


@pytest.fixture(scope="module")
def saved_hof(tmp_path_factory):
    """An individual hof crowd with falls, saved by this mjbridge."""
    cell = Cell("hof", "bridge", "analytic", "ramp", True)
    return simulate(scenario(cell)).save(tmp_path_factory.mktemp("v") / "hof.npz")


@pytest.mark.parametrize("version", [1, 2, 3])
def test_a_file_of_the_previous_format_version_is_read(saved_hof, tmp_path, version):
    """Format versions 1 to 3 had version 4's members and rules for the point mass
    (mjbridge.layout's docstring: versions 3 and 4 added a body model's joint states and joint
    forces): such a file reads as the same result."""
    old = _with_meta(saved_hof, tmp_path / f"v{version}.npz", format_version=version)
    a, b = load_result(saved_hof), load_result(old)
    assert layout.FORMAT_VERSION == 4 and version in layout.READABLE_VERSIONS
    for m in layout.MEMBERS:
        assert _same(getattr(a, m.name), getattr(b, m.name)), m.name


@pytest.mark.parametrize("version, words", [(5, "format version 5 (written by a newer mjbridge)"),
                                            (0, "format version 0;"),
                                            ("2", "format version '2' is not")])
def test_other_format_versions_are_refused_by_name(saved_hof, tmp_path, capsys, version,
                                                   words):
    bad = _with_meta(saved_hof, tmp_path / "other.npz", format_version=version)
    with pytest.raises(MjbridgeError, match=None) as exc:
        load_result(bad)
    assert words in str(exc.value) and "\n" not in str(exc.value)
    assert main(["plot", str(bad), "--out", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1


def test_save_refuses_a_result_that_breaks_the_layout(saved_hof, tmp_path):
    """The writer guarantees what the reader checks: a partly NaN walker row (what a fallen
    walker's state was before its row was taken off the deck) is refused before writing."""
    r = load_result(saved_hof)
    row = r.final_state[2:8]
    row[5] = np.nan if np.isfinite(row[0]) else 1.0  # one entry apart from the rest
    with pytest.raises(MjbridgeError, match="refusing to save.*all numbers"):
        r.save(tmp_path / "broken.npz")
    assert not (tmp_path / "broken.npz").exists()


def test_simulate_says_when_a_run_ended_early(tmp_path, capsys):
    """A P group's fall ends the run: one line on stderr, ended_early in the JSON, no final
    crowd."""
    sc = scenario(Cell("hof", "bridge", "analytic", "groups", True))
    sc.save(tmp_path / "s.toml")
    assert main(["simulate", "--scenario", str(tmp_path / "s.toml"), "--json"]) == 0
    out, err = capsys.readouterr()
    rep = json.loads(out)
    assert rep["ended_early"]["time"] == rep["end_time"] < sc.run.duration
    assert "fell" in rep["ended_early"]["reason"] and rep["pedestrians_final"] is None
    assert err.count("\n") == 1 and "ended early" in err

"""The compiled step loop (libmujoco called from numba) against the engine's Python loop.

Both make the same MuJoCo calls in the same order on the same data, so the trajectories must be
identical to the last bit (no tolerance), on every surface, through falls and Poincare sections;
where a per-step hook is set, the Python loop runs. The compiled path is a declared feature on
every supported MuJoCo: these tests fail (they do not skip) where it cannot be bound.
"""

from __future__ import annotations

import ctypes
import json

import mujoco
import numpy as np
import pytest

from mjbridge.analysis.floquet import SectionMap
from mjbridge.crowd import setup
from mjbridge.mujoco import engine as eng
from mjbridge.mujoco import native
from mjbridge.params import ControllerOptions, CrowdParams, RunParams, Scenario, SurfaceParams


def test_compiled_loop_is_active_on_this_mujoco():
    st = native.status()
    assert st.active, f"compiled step loop inactive on MuJoCo {mujoco.__version__}: {st.reason}"

_FIELDS = ("t", "bridge_x", "bridge_v", "body", "foot", "planned", "footsteps", "end_time")


def _run(sc, monkeypatch, compiled: bool):
    monkeypatch.setattr(eng, "USE_NATIVE", compiled)
    return eng.simulate(sc)


def _assert_identical(a, b):
    for name in _FIELDS:
        np.testing.assert_array_equal(np.asarray(getattr(a, name)), np.asarray(getattr(b, name)),
                                      err_msg=name)
    assert a.stats == b.stats
    assert [(f.biped, f.time, f.reason) for f in a.falls] == [
        (f.biped, f.time, f.reason) for f in b.falls]


@pytest.mark.parametrize("kind", ["bridge", "treadmill", "ground"])
def test_compiled_and_python_loops_give_the_same_trajectory(kind, monkeypatch):
    sc = Scenario(surface=SurfaceParams(kind=kind), crowd=CrowdParams(pedestrians=400, groups=4),
                  run=RunParams(duration=12.0, timestep=0.01))
    a, b = _run(sc, monkeypatch, True), _run(sc, monkeypatch, False)
    assert a.stats["events"] > 20
    _assert_identical(a, b)


@pytest.mark.parametrize("options", [ControllerOptions(step_end="duration"),
                                     ControllerOptions(measure_at="step_end",
                                                       step_end="forward_position")])
def test_compiled_and_python_loops_agree_for_controller_options(options, monkeypatch):
    sc = Scenario(controller=options, surface=SurfaceParams(kind="bridge"),
                  crowd=CrowdParams(pedestrians=100, groups=2, seed=4),
                  run=RunParams(duration=10.0, timestep=0.01))
    _assert_identical(_run(sc, monkeypatch, True), _run(sc, monkeypatch, False))


def test_compiled_and_python_loops_fall_alike(monkeypatch):
    sc = Scenario(gains=Scenario().gains.scaled(-1.0), surface=SurfaceParams(kind="bridge"),
                  crowd=CrowdParams(pedestrians=100, groups=2, seed=1),
                  run=RunParams(duration=60.0, timestep=0.01))
    a, b = _run(sc, monkeypatch, True), _run(sc, monkeypatch, False)
    assert a.falls
    _assert_identical(a, b)


def test_compiled_and_python_loops_reach_the_same_section(monkeypatch):
    sc = Scenario(surface=SurfaceParams(kind="bridge"), crowd=CrowdParams(pedestrians=200),
                  run=RunParams(timestep=0.01))
    smap = SectionMap(sc, crossings=1, engine="analytic")
    state = smap.to_state(smap.nominal() + np.array([0.01, 0.02, -0.01, 1e-3, 0.0]))
    out = []
    for compiled in (True, False):
        monkeypatch.setattr(eng, "USE_NATIVE", compiled)
        out.append(eng.MUJOCO.to_section(smap.scenario, smap.model, state.copy(), 2))
    np.testing.assert_array_equal(out[0].y, out[1].y)
    assert out[0].t == out[1].t


def _counter(calls, crowd):
    def hook():
        calls.append(crowd.d.time)

    return hook


def test_a_per_step_hook_runs_the_python_loop_every_step(monkeypatch):
    sc = Scenario(surface=SurfaceParams(kind="bridge"),
                  crowd=CrowdParams(pedestrians=400, groups=2),
                  run=RunParams(duration=6.0, timestep=0.01))
    results = []
    for hooked in (False, True):
        model, state = setup(sc)
        crowd = eng.Crowd(sc, model, eng.compiled_crowd(sc, model))
        assert crowd.native is not None
        calls = []
        if hooked:
            crowd.before_step = _counter(calls, crowd)
        crowd.load(state)
        eng.Runner(crowd, None).advance(sc.run.duration)
        if hooked:
            assert len(calls) == crowd.counts["mj_steps"] > 500
        results.append(crowd.snapshot())
    np.testing.assert_array_equal(results[0].y, results[1].y)


def test_struct_offsets_address_the_bindings_fields():
    lib = native.bind()
    sc = Scenario(surface=SurfaceParams(kind="bridge"),
                  crowd=CrowdParams(pedestrians=100, groups=2))
    model, state = setup(sc)
    crowd = eng.open_crowd(sc, model, state)
    m, d = crowd.m, crowd.d
    d.time, m.opt.timestep = 3.25, 0.0078125
    assert ctypes.c_double.from_address(d._address + lib.off_time).value == 3.25
    assert ctypes.c_double.from_address(m._address + lib.off_timestep).value == 0.0078125
    mujoco.mj_forward(m, d)
    assert d.nefc > 0
    ptr = ctypes.c_void_p.from_address(d._address + lib.off_efc_force).value
    assert ptr == d.efc_force.ctypes.data


def test_unbound_library_warns_and_falls_back_to_the_python_loop(monkeypatch):
    monkeypatch.setattr(native, "_BOUND", [])
    monkeypatch.setattr(native, "_library_path", lambda: None)
    with pytest.warns(RuntimeWarning, match=f"MuJoCo {mujoco.__version__}.*library was not found"):
        assert native.bind() is None
    assert not native.status().active
    sc = Scenario(surface=SurfaceParams(kind="bridge"),
                  crowd=CrowdParams(pedestrians=100, groups=2),
                  run=RunParams(duration=4.0, timestep=0.01))
    model, _ = setup(sc)
    crowd = eng.Crowd(sc, model, eng.compiled_crowd(sc, model))
    assert crowd.native is None and not crowd.jumps.native
    fallback = eng.simulate(sc)
    monkeypatch.undo()
    _assert_identical(eng.simulate(sc), fallback)


def test_info_reports_the_versions_and_the_active_paths(capsys):
    import numba

    from mjbridge.cli import main

    assert main(["info", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["versions"]["mujoco"] == mujoco.__version__
    assert out["versions"]["numba"] == numba.__version__
    assert out["versions"]["numpy"] == np.__version__
    assert out["paths"]["MuJoCo engine step loop, event search and jumps"] == "active"
    assert out["libmujoco"] == native.bind().path

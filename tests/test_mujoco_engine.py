"""The MuJoCo engine against the analytic engine (same scenario, same initial state).

Where the two engines differ, and by how much (h = 0.01, RK4 in both):

* Both integrate the stance flow with RK4 at h, so each carries a truncation error
  ~ h^4 |y^(5)| / 120 per unit time ~ 1e-9; the analytic legs are exact, MuJoCo's are soft.
* The soft leg equality (impedance d = 0.9999, tau = 2h = 0.02, velocity bias compensated) holds
  the leg to delta <= 1e-4 tau^2 + |dc/dt| h tau^2 / 8 ~ 5e-8 l0 (measured 3e-8). A heel strike
  happens when the hip is l0 from the planned foot; a leg off by delta moves it by
  ~2 delta / |d(dist^2)/dt| ~ 2 * 5e-8 / 0.15 ~ 7e-7 time units.
* RK4 on the stiff constraint mode leaves each leg a length rate ~3e-4 h = 3e-6 (positions stay
  within delta); the engine projects it away before every event, the samples report velocities
  without it.
* Events are bracketed to 1e-12 time units in both engines.

Per step the states then differ by ~1e-6 (velocity-level error ~3e-6 x the <1 gain of the
controlled step map); over 20 steps the stable gait does not amplify it: 1e-4 is a bound with
a factor >= 10 of margin (measured 7e-6). The bridge (P = 4, N = 400) starts at X = 1e-4 and
grows to ~1e-2 in 100 time units, an amplification of ~100 of the per-step 1e-7 lateral
differences: 1e-4 (measured 2.4e-6). The Floquet multipliers come from central differences with
eps = 1e-6 of maps that agree to ~1e-7 in their Jacobian entries' numerators: 1e-4 (measured
1.1e-5, the target was 1e-3).
"""

from __future__ import annotations

import numpy as np
import pytest

from mjbridge.analysis.floquet import SectionMap, floquet
from mjbridge.analytic.engine import simulate_fast
from mjbridge.mujoco.engine import MUJOCO, simulate
from mjbridge.params import (
    BipedParams,
    ControllerOptions,
    CrowdParams,
    RunParams,
    Scenario,
    SurfaceParams,
    TreadmillParams,
)


def _both(sc):
    a, m = simulate_fast(sc), simulate(sc)
    assert m.engine == "mujoco"
    assert not a.falls and not m.falls
    assert a.t.shape == m.t.shape
    return a, m


def test_one_biped_on_ground_20_steps_matches_analytic():
    sc = Scenario(surface=SurfaceParams(kind="ground"), crowd=CrowdParams(seed=1),
                  run=RunParams(duration=34.0, timestep=0.01))
    a, m = _both(sc)
    assert len(m.footsteps) == len(a.footsteps) == 20
    assert np.abs(a.body - m.body).max() < 1e-4
    assert np.abs(a.footsteps[:, 0] - m.footsteps[:, 0]).max() < 1e-5
    np.testing.assert_array_equal(m.bridge_x, 0.0)


def test_bridge_crowd_first_100_time_units_match_analytic():
    # f = 0.6 (preset `crowd`): the bridge grows ~100-fold in 100 time units, as derived above
    sc = Scenario(biped=BipedParams(step_frequency=0.6), surface=SurfaceParams(kind="bridge"),
                  crowd=CrowdParams(pedestrians=400, groups=4, seed=0),
                  run=RunParams(duration=100.0, timestep=0.01))
    a, m = _both(sc)
    assert np.abs(a.bridge_x).max() > 5e-3  # the bridge does start to shake
    assert np.abs(a.bridge_x - m.bridge_x).max() < 1e-4
    # The footstep tables agree column by column. Times, feet, impulses and their work differ
    # like the states (~1e-6 relative, bound 1e-4). The lateral reactions on the bridge and the
    # projection work on other legs scale with the lateral motion, which grows like X: their
    # differences relative to their largest value are bounded like X's (1e-4 / 1e-2 = 1e-2).
    assert a.footsteps.shape == m.footsteps.shape
    scale = np.maximum(np.abs(a.footsteps).max(axis=0), 1e-12)
    diff = np.abs(a.footsteps - m.footsteps).max(axis=0) / scale
    assert diff[:8].max() < 1e-4, diff
    assert diff[8:].max() < 1e-2, diff


def test_treadmill_is_prescribed_and_walker_matches_analytic():
    """The treadmill is reset to its sinusoid every step: X is exact to round-off (1e-15)."""
    tm = TreadmillParams(amplitude=0.02, frequency=0.3, phase=0.4)
    sc = Scenario(surface=SurfaceParams(kind="treadmill", treadmill=tm),
                  crowd=CrowdParams(pedestrians=3, groups=3, seed=2),
                  run=RunParams(duration=30.0, timestep=0.01))
    a, m = _both(sc)
    exact = tm.amplitude * np.sin(tm.angular_frequency * m.t + tm.phase)
    assert np.abs(m.bridge_x - exact).max() < 1e-14
    assert np.abs(a.body - m.body).max() < 1e-4


def test_ground_floquet_multipliers_match_analytic():
    sc = Scenario(surface=SurfaceParams(kind="ground"), run=RunParams(timestep=0.01))
    fa = floquet(sc, map="step", engine="analytic")
    fm = floquet(sc, map="step", engine="mujoco")
    assert fm.max_abs < 1.0
    np.testing.assert_allclose(np.sort(np.abs(fm.multipliers)), np.sort(np.abs(fa.multipliers)),
                               atol=1e-4)


def test_mujoco_section_map_matches_fast_advance():
    sc = Scenario(surface=SurfaceParams(kind="bridge"), crowd=CrowdParams(pedestrians=200),
                  run=RunParams(timestep=0.01))
    smap = SectionMap(sc, crossings=1, engine="analytic")
    s0 = smap.nominal() + np.array([0.01, 0.02, -0.01, 1e-3, 0.0])
    state = smap.to_state(s0)
    ref = smap.run(state, 2)
    got = MUJOCO.to_section(smap.scenario, smap.model, state.copy(), 2)
    assert got.y[3] - got.foot[0, 1] == pytest.approx(0.0, abs=1e-10)  # on the section
    assert got.armed[0] == 0  # before planning
    np.testing.assert_allclose(smap.from_state(got), smap.from_state(ref), atol=1e-5)
    assert got.t == pytest.approx(ref.t, abs=1e-5)


@pytest.mark.parametrize("options", [
    ControllerOptions(step_end="duration"),
    ControllerOptions(step_end="forward_position"),
    ControllerOptions(measure_at="step_end", step_end="duration"),
    ControllerOptions(x_error_reference="walking_line", foot_reference="body",
                      velocity_weight=0.0),
])
def test_controller_options_match_analytic(options):
    """Trajectories and footsteps agree up to the first fall of either engine.

    With a non-geometric step end a step whose new leg is longer than l0 is a fall ("foot out of
    reach"); nominal steps land exactly at l0, where the analytic engine's 1e-9 threshold and
    MuJoCo's soft legs (~1e-7 off l0, REACH_TOLERANCE 1e-6) decide differently. So which fall
    comes first is not compared for these options; stalls are detected on the timestep grid
    (time within h).
    """
    sc = Scenario(controller=options, surface=SurfaceParams(kind="bridge"),
                  crowd=CrowdParams(pedestrians=100, groups=2, seed=4),
                  run=RunParams(duration=15.0, timestep=0.01))
    a, m = simulate_fast(sc), simulate(sc)
    t_end = min(a.end_time, m.end_time)
    n = int(np.searchsorted(a.t, t_end - 1e-9))
    n = min(n, len(m.t))
    assert n >= 5
    assert np.abs(a.body[:n] - m.body[:n]).max() < 1e-4
    fa = a.footsteps[a.footsteps[:, 0] < t_end - 1e-6]
    fm = m.footsteps[m.footsteps[:, 0] < t_end - 1e-6]
    assert len(fa) == len(fm) >= 1
    assert np.abs(fa - fm).max() < 1e-4
    if options.step_end == "leg_length":
        assert [(f.biped, f.reason) for f in a.falls] == [(f.biped, f.reason) for f in m.falls]


def test_reversed_gains_fall_like_analytic():
    sc = Scenario(gains=Scenario().gains.scaled(-1.0), surface=SurfaceParams(kind="bridge"),
                  crowd=CrowdParams(pedestrians=100, groups=2, seed=1),
                  run=RunParams(duration=60.0, timestep=0.01))
    a, m = simulate_fast(sc), simulate(sc)
    assert a.falls and m.falls
    assert (m.falls[0].biped, m.falls[0].reason) == (a.falls[0].biped, a.falls[0].reason)
    assert m.falls[0].time == pytest.approx(a.falls[0].time, abs=sc.run.timestep)


@pytest.mark.slow
def test_bridge_steady_rms_matches_analytic():
    """Steady RMS over 500-1000 time units (the entrained orbit): within 1 % (measured 3e-5)."""
    sc = Scenario(surface=SurfaceParams(kind="bridge"),
                  crowd=CrowdParams(pedestrians=400, groups=4, seed=0),
                  run=RunParams(duration=1000.0, timestep=0.01))
    a, m = _both(sc)
    tail = a.t >= 500.0
    rms_a = np.sqrt(np.mean(a.bridge_x[tail] ** 2))
    rms_m = np.sqrt(np.mean(m.bridge_x[tail] ** 2))
    assert abs(rms_m - rms_a) < 0.01 * rms_a


# ---------------------------------------------------------------- the projection by blocks
# The heel strike's Gram system is solved by blocks (mjbridge.mujoco.jumps: per walker, then a
# Schur complement on the deck's dofs). It is the full Gram solve's map in exact arithmetic, so
# the two differ by rounding only: both solve the same SPD system G lam = J qdot by Cholesky
# factorizations (of G, or of its blocks and the deck's Schur complement), whose forward error
# in lam, measured in the scale of G's diagonal, is <~ kappa_s eps (eps = 2.2e-16), kappa_s the
# condition number of G scaled to a unit diagonal (van der Sluis: Cholesky is insensitive to
# the rows' scaling; a span's ties, on feet of 1e-6 m_h, make kappa(G) itself 4e7 but
# kappa_s ~ 1). The velocity change M^-1 J^T lam inherits it. The tests check kappa_s <= 1e3
# and hold the velocities to 1e-12 of their scale (>= 4 kappa_s eps; measured <= 1.3e-16).


def _blocks_scenario(surface: str, p: int, body: str | None = None, **run) -> Scenario:
    values = {"surface.kind": surface, "crowd.groups": p, "crowd.pedestrians": 40.0 * p,
              "run.engine": "mujoco", "run.timestep": 0.01}
    if body is not None:
        values["run.body"] = body
    values.update({f"run.{k}": v for k, v in run.items()})
    return Scenario().with_updates(values)


def _tree_blocks_hold(m, d, roots: np.ndarray, deck_dof: int) -> None:
    """MuJoCo's mass matrix couples no two of the kinematic trees the blocks are built on, and
    every walker is a tree of its own (the deck's apart)."""
    import mujoco

    from mjbridge.mujoco.jumps import _tree_roots

    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    tree = _tree_roots(m)[m.dof_bodyid]
    assert np.all(full[tree[:, None] != tree[None, :]] == 0.0)
    walkers = _tree_roots(m)[roots]
    assert np.unique(walkers).size == roots.size and np.all(walkers >= 0)
    if deck_dof >= 0:
        assert tree[deck_dof] not in walkers


@pytest.mark.parametrize("surface", ["bridge", "span", "treadmill", "ground"])
@pytest.mark.parametrize("p", [2, 5, 11])
def test_block_projection_is_the_full_gram_solve(surface, p):
    """Random velocities (leg rates ~0.1): the engine's projection by blocks gives the full Gram
    solve's velocities, impulses and rates to rounding, and zeroes every leg's (and tie's)
    rate."""
    import mujoco

    from mjbridge.mujoco.engine import open_crowd
    from tests.mujoco_reference import gram_projection

    crowd = open_crowd(_blocks_scenario(surface, p))
    m, d = crowd.m, crowd.d
    d.qvel[:] += np.random.default_rng(p).normal(scale=0.1, size=m.nv)
    mujoco.mj_forward(m, d)
    _tree_blocks_hold(m, d, crowd.cmj.root_body, crowd.cmj.surface.dof)
    rows = crowd._with_ties(crowd.active_legs())
    qvel0 = d.qvel.copy()
    impulse_ref, rate_ref = gram_projection(crowd.jumps, rows)
    qvel_ref = d.qvel.copy()
    d.qvel[:] = qvel0
    impulse, rate = crowd.jumps.project(rows)
    jac = np.zeros((rows.size, m.nv))
    for i, t in enumerate(rows):
        a, n = int(m.ten_J_rowadr[t]), int(m.ten_J_rownnz[t])
        jac[i, m.ten_J_colind[a:a + n]] = d.ten_J[a:a + n]
    minv_jt = np.empty_like(jac)
    mujoco.mj_solveM(m, d, minv_jt, jac)
    gram = jac @ minv_jt.T
    unit = 1.0 / np.sqrt(np.diag(gram))
    assert np.linalg.cond(gram * unit[:, None] * unit[None, :]) <= 1e3
    scale = np.abs(qvel0).max()
    np.testing.assert_allclose(d.qvel, qvel_ref, rtol=0.0, atol=1e-12 * scale)
    np.testing.assert_allclose(rate, rate_ref, rtol=0.0, atol=1e-15 * scale)
    np.testing.assert_allclose(impulse, impulse_ref, rtol=0.0,
                               atol=1e-12 * np.abs(impulse_ref).max())
    np.testing.assert_allclose(jac @ d.qvel, 0.0, atol=1e-12 * scale)
    assert np.abs(rate_ref).max() > 1e-2  # (a projection that changes the velocities)


@pytest.mark.parametrize("body", ["legs", pytest.param("jointed", marks=pytest.mark.slow)])
def test_block_projection_keeps_a_bodys_extra_rows(body):
    """A body model's extra rows (pinned leg links) join their walker's block: the same map as
    the full Gram solve over legs and pins, every row's rate zeroed."""
    import mujoco

    from mjbridge.mujoco.engine import open_crowd
    from tests.mujoco_reference import gram_projection

    crowd = open_crowd(_blocks_scenario("bridge", 3, body))
    m, d = crowd.m, crowd.d
    d.qvel[:] += np.random.default_rng(7).normal(scale=0.05, size=m.nv)
    mujoco.mj_forward(m, d)
    _tree_blocks_hold(m, d, crowd.cmj.root_body, crowd.cmj.surface.dof)
    extra = crowd.extra_rows()
    assert extra.shape[0] >= crowd.p  # (the pins' rows)
    legs = crowd.active_legs()
    qvel0 = d.qvel.copy()
    impulse_ref, rate_ref = gram_projection(crowd.jumps, legs, extra)
    qvel_ref = d.qvel.copy()
    d.qvel[:] = qvel0
    impulse, rate = crowd.jumps.project(legs, extra)
    scale = np.abs(qvel0).max()
    np.testing.assert_allclose(d.qvel, qvel_ref, rtol=0.0, atol=1e-12 * scale)
    np.testing.assert_allclose(impulse, impulse_ref, rtol=0.0,
                               atol=1e-12 * np.abs(impulse_ref).max())
    np.testing.assert_allclose(rate, rate_ref, rtol=0.0, atol=1e-15 * scale)
    np.testing.assert_allclose(extra @ d.qvel, 0.0, atol=1e-12 * scale)


def test_a_singular_projection_names_its_body_time_and_dependent_rows():
    """A projection whose Gram matrix is exactly singular (an extra row of zeros: no impulse
    along it can zero a rate, and the compiled block solve finds a zero pivot) fails with one
    line naming the body, the time and the dependent row, not numpy's bare error."""
    import mujoco

    from mjbridge.errors import MjbridgeError
    from mjbridge.mujoco.engine import open_crowd

    crowd = open_crowd(_blocks_scenario("bridge", 2))
    mujoco.mj_forward(crowd.m, crowd.d)
    legs = crowd.active_legs()
    qvel = crowd.d.qvel.copy()
    with pytest.raises(MjbridgeError) as err:
        crowd.jumps.project(legs, np.zeros((1, crowd.m.nv)))
    msg = str(err.value)
    assert msg == (f"the point-mass body on the mujoco engine at t = {crowd.d.time:.6g}: the "
                   f"heel-strike projection's matrix J M^-1 J^T over {legs.size + 1} constraint "
                   "rows is singular (numpy: Singular matrix); linearly dependent rows: extra "
                   "row 0 (a zero row)")
    np.testing.assert_array_equal(crowd.d.qvel, qvel)  # (nothing was changed)


def test_a_singular_toe_jacobian_names_the_walker_and_its_joints():
    """The pinned toe's rates solved over joints that include one not moving that toe (the
    other leg's hip, a zero column): one line naming the body, the biped, the toe site and
    the joints."""
    import mujoco

    from mjbridge.errors import MjbridgeError
    from mjbridge.mujoco.bodies import pin_toe_rates
    from mjbridge.mujoco.engine import open_crowd

    crowd = open_crowd(_blocks_scenario("bridge", 2, "legs"))
    rt = crowd.body_runtime
    dofs = np.array([rt.dadr[1, 0, 0], rt.dadr[1, 0, 1], rt.dadr[1, 1, 0]])
    with pytest.raises(MjbridgeError) as err:
        pin_toe_rates(crowd, 1, int(rt.toe[1, 0]), dofs)
    m = crowd.m
    joints = ", ".join(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, int(m.dof_jntid[i]))
                       for i in dofs)
    assert str(err.value) == (
        f"the legs body on the mujoco engine at t = {crowd.d.time:.6g}: biped 1's toe site "
        f"biped1/leg_a_toe's Jacobian over its stance leg's joints ({joints}) is singular "
        "(numpy: Singular matrix), so the rates that pin the toe to its foot have no unique "
        "solution")


def _same_run(a, b, x_tol: float) -> None:
    """Identical footstep sequences (who stepped, in order), times and feet to rounding's
    drift, the bridge to ``x_tol``."""
    fa, fb = a.footsteps, b.footsteps
    assert fa.shape == fb.shape and fa.shape[0] > 0
    np.testing.assert_array_equal(fa[:, 1], fb[:, 1])  # core.F_BIPED
    np.testing.assert_allclose(fa, fb, rtol=0.0, atol=x_tol)
    assert [f.biped for f in a.falls] == [f.biped for f in b.falls]
    np.testing.assert_allclose(a.bridge_x, b.bridge_x, rtol=0.0, atol=x_tol)
    np.testing.assert_allclose(a.body, b.body, rtol=0.0, atol=x_tol, equal_nan=True)


def _runs(monkeypatch, sc, run):
    from tests.mujoco_reference import use_gram_projection

    blocks = run(sc)
    with monkeypatch.context() as patch:
        use_gram_projection(patch)
        gram = run(sc)
    return blocks, gram


# Over a run the two projections' rounding (~1e-16 of a velocity per projection, above) is
# carried by a stable gait (its step map contracts: the tests above) and a bridge below the
# onset: a few hundred events give ~1e-16 x 1e3 ~ 1e-13 in the state (measured: footstep
# columns, times up to 45 and positions up to 50, within 1.8e-13; X within 6e-16; bodies within
# 8.5e-14; a span's P = 5 within 1.2e-14), and the footsteps are the same ones. 1e-9 bounds it
# with margin and is far below any physical difference between the engines (1e-6).
def test_block_projection_runs_the_full_gram_solves_groups(monkeypatch):
    """P = 5 groups on the bridge (started at X = 0.01), 20 time units, both projections."""
    sc = _blocks_scenario("bridge", 5, duration=20.0).with_updates(
        {"surface.bridge.initial_displacement": 0.01})
    blocks, gram = _runs(monkeypatch, sc, simulate)
    _same_run(blocks, gram, 1e-9)


def test_block_projection_runs_the_full_gram_solves_individuals(monkeypatch):
    """Individual walkers (3, 2 more every 10 time units: 11 on the deck), 45 time units."""
    from mjbridge.mujoco.individual import simulate_individual

    sc = Scenario().with_updates({"walkers.ramp": [3, 2, 10.0], "run.duration": 45.0,
                                  "run.engine": "mujoco",
                                  "surface.bridge.initial_displacement": 0.01})
    blocks, gram = _runs(monkeypatch, sc, simulate_individual)
    assert blocks.groups == 11
    _same_run(blocks, gram, 1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("surface,body,p", [("span", None, 5), ("span", None, 11),
                                            ("bridge", "legs", 2), ("bridge", "pelvis", 2),
                                            ("bridge", "jointed", 2)])
def test_block_projection_runs_the_full_gram_solves_span_and_bodies(monkeypatch, surface,
                                                                    body, p):
    """A span's crowd (ties and modes in every projection) and body models (extra rows), 10
    time units, both projections."""
    sc = _blocks_scenario(surface, p, body, duration=10.0)
    blocks, gram = _runs(monkeypatch, sc, simulate)
    _same_run(blocks, gram, 1e-9)

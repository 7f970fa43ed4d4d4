"""Every body model of the MuJoCo engine under the point-mass biped's invariant checks."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from mjbridge.crowd import setup
from mjbridge.mujoco import bodies
from mjbridge.mujoco.engine import Runner, open_crowd, simulate
from mjbridge.mujoco.jumps import Rows
from mjbridge.mujoco.shooting import O_INTERNAL, O_X, body_gait
from mjbridge.params import CrowdParams, RunParams, Scenario, SurfaceParams

BODIES = bodies.names()


def _scenario(body, kind="bridge", n=30.0, p=2, duration=6.0):
    return Scenario(surface=SurfaceParams(kind=kind), crowd=CrowdParams(pedestrians=n, groups=p),
                    run=RunParams(duration=duration, timestep=0.01, engine="mujoco", body=body))


def test_registry_lists_the_models():
    assert {"point-mass", "legs"} <= set(BODIES)
    with pytest.raises(Exception, match="unknown body model"):
        bodies.get("no-such-body")


@pytest.mark.parametrize("body", BODIES)
def test_impulses_conserve_lateral_momentum(body):
    """Push-off and heel strike are internal impulses between bodies and the bridge."""
    sc = _scenario(body)
    model, state = setup(sc)
    crowd = open_crowd(sc, model, state)
    m, d, c = crowd.m, crowd.d, crowd.cmj
    rng = np.random.default_rng(3)
    d.qvel[:] += 0.05 * rng.standard_normal(m.nv)
    mujoco.mj_forward(m, d)

    def momentum():
        mujoco.mj_subtreeVel(m, d)
        return float(m.body_subtreemass[0] * d.subtree_linvel[0, 0])

    p0 = momentum()
    crowd.jumps.push(c.leg_tendon[1:2].astype(np.int64), np.array([0.3]))
    assert momentum() == pytest.approx(p0, abs=1e-12)
    extra = crowd.body_runtime.extra_rows()

    def kinetic():
        mv = np.zeros(m.nv)
        mujoco.mj_mulM(m, d, mv, d.qvel)
        return 0.5 * float(d.qvel @ mv)

    e0 = kinetic()
    crowd.jumps.project(c.leg_tendon.astype(np.int64), extra)
    assert momentum() == pytest.approx(p0, abs=1e-12)
    # a plastic impact: the projection never adds kinetic energy
    assert kinetic() <= e0 * (1 + 1e-12)
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.ten_velocity[c.leg_tendon], 0.0, atol=1e-12)
    if extra is not None:
        np.testing.assert_allclose(extra @ d.qvel, 0.0, atol=1e-12)


def _site_jacobian(m, d, site):
    jac = np.zeros((3, m.nv))
    mujoco.mj_jacSite(m, d, jac, None, site)
    return jac


@pytest.mark.parametrize("body", BODIES)
def test_chain_site_rows_are_mujocos_site_jacobians(body):
    """The sparse pin rows (:func:`bodies.pin_rows`, each site's Jacobian over its own chain's
    dofs) of every walker's hip and toe sites minus its foot site on the deck, in a crowd of four
    walkers at a perturbed pose: mj_jacSite's to rounding in its nonzero columns, exactly zero
    in every other, and each row only on its walker's tree and the deck's dof."""
    sc = _scenario(body, p=4)
    model, state = setup(sc)
    crowd = open_crowd(sc, model, state)
    m, d, c = crowd.m, crowd.d, crowd.cmj
    d.qpos[:] += 0.05 * np.random.default_rng(11).standard_normal(m.nq)
    mujoco.mj_forward(m, d)
    rt = crowd.body_runtime
    toes = np.asarray(getattr(rt, "toe", np.zeros((crowd.p, 0), dtype=np.int64)))
    tops = np.concatenate([c.hip_site, toes.ravel()])
    bottoms = np.concatenate([c.foot_site, np.repeat(c.foot_site, toes.shape[1])])
    rows = bodies.pin_rows(m, d, tops, bottoms)
    dense = np.vstack([_site_jacobian(m, d, t) - _site_jacobian(m, d, b)
                       for t, b in zip(tops, bottoms, strict=True)])
    got = rows.dense()
    assert rows.shape == dense.shape
    assert np.all(got[dense == 0.0] == 0.0) and np.all(dense[got == 0.0] == 0.0)
    np.testing.assert_allclose(got, dense, rtol=1e-14, atol=0.0)
    deck = c.surface.dof
    tree = m.body_rootid[m.dof_bodyid]
    for i, top in enumerate(tops):
        cols = rows.cols[rows.ptr[3 * i]:rows.ptr[3 * i + 3]]
        own = (tree[cols] == m.body_rootid[m.site_bodyid[top]]) | (cols == deck)
        assert own.all()
    assert np.any(rows.cols == deck)  # (the feet move with the deck)
    # the sparse table's product and a dense table's round trip
    np.testing.assert_allclose(rows @ d.qvel, dense @ d.qvel, rtol=1e-13, atol=1e-15)
    again = Rows.of(dense, m.nv)
    np.testing.assert_array_equal(again.dense(), dense)
    np.testing.assert_array_equal(again.cols, rows.cols)


@pytest.mark.parametrize("body", BODIES)
def test_legs_hold_their_length_while_walking(body):
    """Every sample of 8 time units on rigid ground: the stance leg tendon at its held length
    within 1e-6 l0 (the soft leg constraint's error; the jointed body's largest is 1.9e-7 with
    its stable gains, 1.6e-6 it was with the former k2 = 1.2, k3 = 2, whose gait drifted)."""
    sc = _scenario(body, kind="ground", n=1.0, p=1, duration=8.0)
    model, state = setup(sc)
    crowd = open_crowd(sc, model, state)
    runner = Runner(crowd, None)
    errors = []
    for k in range(80):
        runner.advance(0.1 * (k + 1))
        mujoco.mj_forward(crowd.m, crowd.d)
        leg = crowd.cmj.leg_tendon
        errors.append(np.abs(crowd.d.ten_length[leg] - crowd.m.tendon_length0[leg]
                             - crowd.held).max())
    assert runner.fall is None
    assert int(crowd.d.warning.number.sum()) == 0
    assert max(errors) < 1e-6


@pytest.mark.parametrize("body", BODIES)
def test_same_scenario_same_trajectory(body):
    sc = _scenario(body, duration=5.0)
    a, b = simulate(sc), simulate(sc)
    np.testing.assert_array_equal(a.body, b.body)
    np.testing.assert_array_equal(a.bridge_x, b.bridge_x)
    np.testing.assert_array_equal(a.footsteps, b.footsteps)


def test_shooting_finds_the_point_mass_gait():
    g = body_gait("point-mass", 0.6, 0.3, 0.01)
    assert g.midstance_speed == pytest.approx(g.point_mass_midstance_speed, abs=1e-7)
    assert g.push_off == pytest.approx(g.point_mass_push_off, abs=1e-6)


@pytest.mark.parametrize("body", BODIES)
def test_walks_on_rigid_ground_with_the_paper_controller(body):
    """100 time units (~60 steps) on rigid ground with the paper's gains: no fall."""
    res = simulate(_scenario(body, kind="ground", n=1.0, p=1, duration=100.0))
    assert not res.falls
    assert res.footsteps.shape[0] >= 45


def test_legs_leg_force_is_the_total_normal_reaction():
    """The legs model's fall test sees tendon + pin force along the leg, not the tendon alone."""
    sc = _scenario("legs", kind="ground", n=1.0, p=1)
    model, state = setup(sc)
    crowd = open_crowd(sc, model, state)
    mujoco.mj_forward(crowd.m, crowd.d)
    d = crowd.d
    rows = np.flatnonzero(d.efc_type[:d.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY)
    tendon = d.efc_force[rows[d.efc_id[rows] == crowd.cmj.leg_eq[0]]]
    total = crowd.leg_force()
    assert total[0] > tendon[0] > 0.0
    # quasi-static at the start: the normal reaction is about one body weight (legs included)
    assert 0.7 < total[0] / crowd.weight[0] < 1.1


def test_legs_floquet_starts_at_its_shooting_gait():
    """The reduced step map's fixed point is the shooting gait; paper gains: stable (the value,
    0.696 against the point mass's 0.681, is reported by ``mjbridge reproduce bodies``)."""
    from mjbridge.analysis.floquet import floquet

    sc = Scenario(surface=SurfaceParams(kind="ground"),
                  run=RunParams(timestep=0.01, engine="mujoco", body="legs"))
    res = floquet(sc)
    g = body_gait("legs", sc.biped.step_frequency, sc.biped.speed, 0.01)
    assert res.residual < 1e-10
    assert res.fixed_point[2] == pytest.approx(g.midstance_speed, abs=1e-9)
    assert res.max_abs < 1.0


# ---------------------------------------------------------------------- pelvis (hip width)
def _pelvis_gait():
    sc = Scenario()
    return body_gait("pelvis", sc.biped.step_frequency, sc.biped.speed, 0.01)


def test_pelvis_nominal_gait_is_a_mirrored_periodic_orbit():
    """Shooting: one open-loop step maps the mid-stance state onto its mirror image, and with the
    feet under the hips the centre of mass passes inside the stance foot, between it and the
    midline (a symmetric sway between feet one step width apart)."""
    from mjbridge.mujoco.body_pelvis import HIP_WIDTH
    from mjbridge.mujoco.shooting import step_map

    g = _pelvis_gait()
    assert g.residual < 1e-9
    assert g.step_width == pytest.approx(HIP_WIDTH)
    assert -0.5 * HIP_WIDTH < g.midstance_x < 0.0
    z = np.array([g.midstance_speed, g.push_off, g.midstance_x, g.midstance_xd, *g.internal])
    nxt, t = step_map("pelvis", g.step_frequency, g.speed, 0.01, z)
    np.testing.assert_allclose(nxt, z, atol=1e-8)
    assert t == pytest.approx(1.0 / g.step_frequency, abs=1e-8)


def test_pelvis_walks_with_a_step_width_and_a_lateral_sway():
    """On rigid ground with the paper's gains the biped stays on its nominal orbit: feet one step
    width apart, centre of mass swaying as on the orbit, trunk near upright."""
    g = _pelvis_gait()
    res = simulate(_scenario("pelvis", kind="ground", n=1.0, p=1, duration=60.0))
    assert not res.falls
    feet = res.footsteps[:, 2]
    np.testing.assert_allclose(np.abs(np.diff(feet)), g.step_width, atol=1e-4)
    x = res.body[res.t > 20.0, 0, 0]
    orbit_x = g.orbit[:, O_X] + 0.5 * g.step_width  # relative to the line between the feet
    np.testing.assert_allclose(0.5 * (x.max() - x.min()), np.abs(orbit_x).max(), rtol=0.05)
    # the trunk's largest tilt is the orbit's, both read once a timestep: they differ by at
    # most the angle's change over one step, max |omega| h
    tilt = np.linalg.norm(g.orbit[:, O_INTERNAL:O_INTERNAL + 3], axis=1)
    omega = np.linalg.norm(g.orbit[:, O_INTERNAL + 3:O_INTERNAL + 6], axis=1)
    assert res.stats["trunk_angle_max"] == pytest.approx(tilt.max(), abs=omega.max() * 0.01)


def test_pelvis_hip_torque_reaction_keeps_total_momentum():
    """The trunk servo's torque is reacted by the ground at the stance foot: over quiet steps the
    total lateral momentum of bridge and crowd changes only by the bridge's spring and damper."""
    sc = _scenario("pelvis", n=200.0, p=2)
    model, state = setup(sc)
    crowd = open_crowd(sc, model, state)
    m, d = crowd.m, crowd.d
    rng = np.random.default_rng(5)
    d.qvel[:] += 0.02 * rng.standard_normal(m.nv)  # trunk rates: a sizeable servo torque
    surf = crowd.cmj.surface
    k = float(m.jnt_stiffness[m.dof_jntid[surf.dof]])
    c = float(m.dof_damping[surf.dof])

    def momentum_and_force():
        mujoco.mj_forward(m, d)
        mujoco.mj_subtreeVel(m, d)
        x, xd = surf.state(d)
        return float(m.body_subtreemass[0] * d.subtree_linvel[0, 0]), -k * x - c * xd

    h = 1e-3
    m.opt.timestep = h
    surface = crowd.body_runtime.surface
    spring = reaction = 0.0  # impulses of the spring and damper, and of the servo's reaction
    with crowd.body_runtime.active():  # (what the engine's run loop does)
        p0, f0 = momentum_and_force()
        r0 = float(d.xfrc_applied[surface, 0])
        for _ in range(100):
            mujoco.mj_step(m, d)
            p1, f1 = momentum_and_force()
            r1 = float(d.xfrc_applied[surface, 0])
            spring += 0.5 * (f0 + f1) * h
            reaction += 0.5 * (r0 + r1) * h
            f0, r0 = f1, r1
    # The trapezoid sums are good to O(h^2) (~1e-7 here); the servo's reaction on the surface
    # is an impulse of order 1, which the balance would miss by that much without it.
    assert abs(reaction) > 0.1
    assert p1 - p0 == pytest.approx(spring, abs=1e-6 * abs(reaction))


def test_pelvis_stride_multipliers_are_the_step_maps_squared():
    """The mirrored step map applied twice is the stride map, so the stride map's multipliers are
    the squares of the step map's; paper gains: stable.

    Tolerances (``python scripts/check_bodies.py restart``): a map restarted at the section (the
    body model rebuilds z, zdot and the soft leg constraint's state from the section coordinates)
    differs from the continuing run by 3.9e-7 at h = 0.01 (4.6e-8 for the point mass), and that
    difference varies with the state, so the stride map's finite-difference Jacobian differs
    from the step map's squared by up to 9.4e-4 in one entry; the multipliers move by about that
    much (1e-3). The leading one, which sets the decay, agrees to ~1e-5 (bound 1e-4, relative).
    Taken with the paper's k2 = 2 (scenario k2 = 2 / k2_factor), where the leading multipliers
    are well apart: at the gain rule's k2 = 1.7 the lateral pair is near its collision (the
    most stable k2 is where it turns complex), where a Jacobian error of 1e-3 moves them by
    its square root.
    """
    from mjbridge.analysis.floquet import floquet
    from mjbridge.params import Gains

    sc = Scenario(surface=SurfaceParams(kind="ground"),
                  run=RunParams(timestep=0.01, engine="mujoco", body="pelvis"),
                  gains=Gains(k2=2.0 / bodies.get("pelvis").k2_factor))
    step, stride = floquet(sc, map="step"), floquet(sc, map="stride")
    g = _pelvis_gait()
    assert step.residual < 1e-10
    assert step.fixed_point[0] == pytest.approx(g.midstance_x, abs=1e-9)
    assert len(step.multipliers) == 3 + 6  # x_rel, xdot, ydot and the trunk's six
    top = np.sort(np.abs(step.multipliers))[::-1][:3]
    top2 = np.sort(np.abs(stride.multipliers))[::-1][:3]
    assert top2[0] == pytest.approx(top[0] ** 2, rel=1e-4)
    np.testing.assert_allclose(top2, top**2, atol=1e-3)
    assert step.max_abs < 1.0


# ---------------------------------------------------------------------- the gain rule
@pytest.mark.parametrize("body", BODIES)
def test_each_body_plans_with_the_gain_rule_s_gains(body):
    """The engine's controller takes the scenario's gains with the body's k2 and k3 factors (the
    gain rule, bodies.GAIN_RULE): the paper's k2 = k3 = 2 for the point mass and legs, k2 = 1.7
    for the pelvis, k2 = 1.7 and k3 = 2.1 for the jointed body; k1, k4 are the scenario's."""
    sc = _scenario(body)
    model, state = setup(sc)
    crowd = open_crowd(sc, model, state)
    g = crowd.controller.gains
    assert (g.k1, g.k4) == (sc.gains.k1, sc.gains.k4)
    assert g.k2 == pytest.approx(sc.gains.k2 * bodies.get(body).k2_factor, rel=1e-15)
    assert g.k3 == pytest.approx(sc.gains.k3 * bodies.get(body).k3_factor, rel=1e-15)
    assert bodies.get("point-mass").k2_factor == bodies.get("point-mass").k3_factor == 1.0
    assert bodies.get("pelvis").k3_factor == 1.0


@pytest.mark.slow
def test_gain_rule_gives_the_pelvis_its_most_stable_lateral_gain():
    """bodies.GAIN_RULE on the rigid-ground step map (scripts/body_gains.py): with the paper's
    k2 = 2 the pelvis's largest multiplier is more than 0.02 above the point mass's, the legs'
    within it; the pelvis's k2 = 1.7 is at its map's most stable value (smaller largest
    multiplier than 0.1 to either side) and more stable than the point mass with paper gains."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scripts" / "body_gains.py"
    spec = importlib.util.spec_from_file_location("body_gains", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    ref = mod.largest("point-mass", 2.0)
    assert ref == pytest.approx(0.681, abs=5e-4)
    assert mod.largest("legs", 2.0) <= ref + 0.02
    assert mod.largest("pelvis", 2.0) > ref + 0.02
    k2 = 2.0 * bodies.get("pelvis").k2_factor
    best = mod.largest("pelvis", k2)
    assert best < ref
    assert best < mod.largest("pelvis", k2 - 0.1)
    assert best < mod.largest("pelvis", k2 + 0.1)


@pytest.mark.slow
def test_gain_rule_gives_the_jointed_body_its_lateral_gains():
    """bodies.GAIN_RULE for the jointed body (scripts/body_gains.py --lateral): with the paper's
    k3 = 2 no k2 gives its rigid-ground step map the margin (1.2, the best of the former k2
    grid, and the paper's 2 both above 1), so k3 is raised by the least 0.1 step that, with its most
    stable k2, gives the point mass's margin within 0.03: k3 = 2.1, k2 = 1.7 (0.695, smaller
    than 0.05 to either side of k2)."""
    import importlib.util
    from pathlib import Path

    from mjbridge.params import Gains

    path = Path(__file__).resolve().parents[1] / "scripts" / "body_gains.py"
    spec = importlib.util.spec_from_file_location("body_gains", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.largest("jointed", 1.2, 2.0) > 1.0
    assert mod.largest("jointed", 2.0, 2.0) > 1.0
    g = bodies.get("jointed").gains(Gains())
    assert (g.k2, g.k3) == (pytest.approx(1.7, rel=1e-12), pytest.approx(2.1, rel=1e-12))
    best = mod.largest("jointed", g.k2, g.k3)
    assert best < 0.681 + 0.03
    assert best < mod.largest("jointed", g.k2 - 0.05, g.k3)
    assert best < mod.largest("jointed", g.k2 + 0.05, g.k3)


@pytest.mark.slow
def test_a_heavy_in_step_crowd_s_orbit_is_found_by_continuation_in_the_crowd():
    """512 pelvis walkers in step: Newton from the nominal gait (deck at rest) cannot find the
    orbit, whose deck the crowd holds far from rest; continued from 256 walkers it is a fixed
    point of the 512-walker map to rounding, with the deck displaced the way the lighter
    crowds' orbits grow, and unstable (the in-step N_crit lies below 512)."""
    from mjbridge.analysis import floquet as fq
    from mjbridge.errors import MjbridgeError

    def smap(n):
        sc = Scenario(surface=SurfaceParams(kind="bridge"),
                      crowd=CrowdParams(pedestrians=n, groups=1),
                      run=RunParams(engine="mujoco", body="pelvis"))
        return fq.SectionMap(sc, crossings=1, engine="mujoco")

    heavy = smap(512.0)
    try:
        _, direct = fq.fixed_point(heavy)
    except MjbridgeError:
        direct = np.inf
    assert direct > fq.FOUND
    s, residual = fq._crowd_fixed_point(heavy, lambda sc: fq.SectionMap(sc, 1, "mujoco"))
    assert residual < 1e-12
    assert np.abs(heavy.difference(heavy(s), s)).max() < 1e-12
    half, _ = fq.fixed_point(smap(256.0))
    i_x, i_big_x = heavy.names.index("x_rel"), heavy.names.index("X")
    # (the deck's mid-stance displacement and the body's offset grow with the crowd)
    assert abs(s[i_big_x]) > abs(half[i_big_x]) > 0.0
    assert s[i_x] < half[i_x] < 0.0
    mult = np.linalg.eigvals(heavy.jacobian(s))
    assert np.abs(mult).max() > 1.0

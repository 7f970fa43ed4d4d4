"""The ``jointed`` body (thighs, shanks, knees, trunk on joint torques): physics checks."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from mjbridge.crowd import setup
from mjbridge.mujoco.body_jointed import STEP_WIDTH, leg_ik
from mjbridge.mujoco.engine import open_crowd, simulate
from mjbridge.params import CrowdParams, RunParams, Scenario, SurfaceParams


def _scenario(kind="ground", n=1.0, p=1, duration=6.0):
    return Scenario(surface=SurfaceParams(kind=kind), crowd=CrowdParams(pedestrians=n, groups=p),
                    run=RunParams(duration=duration, timestep=0.01, engine="mujoco",
                                  body="jointed"))


def test_leg_inverse_kinematics_puts_the_foot_on_the_target():
    """The analytic inverse kinematics, run forward through the MJCF's chain (abduction about y,
    flexion about x, knee about x), lands the point foot on the target to round-off."""
    from mjbridge.mujoco.body_jointed import SHANK, THIGH

    def forward(abd, flex, knee):
        def rx(a):
            return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])

        def ry(a):
            return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
        r = ry(abd) @ rx(flex)
        return r @ (np.array([0, 0, -THIGH]) + rx(knee) @ np.array([0, 0, -SHANK]))

    rng = np.random.default_rng(3)
    for _ in range(50):
        v = rng.normal(size=3) * (0.2, 0.3, 0.05) + (0.0, 0.0, -0.9)
        v *= rng.uniform(0.7, 1.0) / np.linalg.norm(v)  # within reach (THIGH + SHANK > 1)
        q = leg_ik(*v, THIGH, SHANK)
        assert q[2] <= 0.0  # the knee flexes backwards
        np.testing.assert_allclose(forward(*q), v, atol=1e-12)


def test_walks_on_rigid_ground_on_its_nominal_feet():
    """Thirty time units (18 steps) on rigid ground with the body's gains: no fall, the feet
    alternate sides about one step width apart and one step length ahead, and the step width
    holds still.

    The bounds: the shooting orbit's feet are 0.17 l0 apart to within 0.001 (its heel strikes
    land the toe 0.16922 apart, measured over 300 time units: sd 6.0e-6), so 0.01 bounds width
    and length. The start is off the closed-loop orbit (the first widths swing by 0.0015 about
    it), and the stable step map (largest multiplier 0.695) shrinks that: its Jacobian takes a
    unit lateral velocity error to 0.215 in 8 steps (0.695^8 = 0.055 times the transient of
    the non-normal map), so the widths of the last 8 steps spread by less than 0.25 of the
    spread of the 8 before (measured 0.067); with the former k2 = 1.2, k3 = 2 (multiplier
    1.016) they drifted by 0.004 over these steps."""
    sc = _scenario(duration=30.0)
    res = simulate(sc)
    assert not res.falls
    feet = res.footsteps[:, 2:4]
    assert len(feet) >= 17
    width = np.abs(np.diff(feet[:, 0]))
    np.testing.assert_allclose(width, STEP_WIDTH, atol=0.01)
    assert np.ptp(width[-8:]) < 0.25 * np.ptp(width[-16:-8])
    assert np.all(np.sign(np.diff(feet[:, 0]))[1:] == -np.sign(np.diff(feet[:, 0]))[:-1])
    np.testing.assert_allclose(np.diff(feet[:, 1]), sc.biped.speed / sc.biped.step_frequency,
                               atol=0.01)


def test_same_scenario_same_trajectory():
    a = simulate(_scenario(kind="bridge", n=40.0, p=2))
    b = simulate(_scenario(kind="bridge", n=40.0, p=2))
    np.testing.assert_array_equal(a.body, b.body)
    np.testing.assert_array_equal(a.footsteps, b.footsteps)


def _stepped(sc, h, steps, each):
    """Run MuJoCo's own steps of a loaded jointed crowd at timestep h inside the runtime's
    active context (the engine's run loop); ``each(m, d, rt)`` after the load and every step."""
    model, state = setup(sc)
    crowd = open_crowd(sc, model, state)
    m, d, rt = crowd.m, crowd.d, crowd.body_runtime
    m.opt.timestep = h
    out = []
    with rt.active():
        out.append(each(m, d, rt, crowd))
        for _ in range(steps):
            mujoco.mj_step(m, d)
            out.append(each(m, d, rt, crowd))
    return np.array(out)


def test_joint_torques_work_balances_the_energy():
    """Over 0.2 time units of stance on rigid ground the change of kinetic + potential energy is
    the work of the motors, of the stance foot's friction moment and of the (soft) constraints,
    by the trapezoid rule. The trapezoid's error is O(h^2): Richardson's estimate of it at h is
    (W(2h) - W(h)) / 3, so |mismatch(h)| <= |W(2h) - W(h)| holds with a factor 3 to spare
    (measured: mismatch 1.1e-7, 4.4e-7 at 2h, the work 1.1e-3)."""
    def each(m, d, rt, crowd):
        mujoco.mj_forward(m, d)
        p_motor = float(d.qfrc_actuator @ d.qvel)
        p_moment = sum(float(d.xfrc_applied[b, 3:] @ d.cvel[b, :3]) for b in rt.shank[0])
        p_constraint = float(d.qfrc_constraint @ d.qvel)
        return float(d.energy.sum()), p_motor, p_moment + p_constraint

    sc = _scenario()
    results = {}
    for h in (1e-3, 2e-3):
        def each_on(m, d, rt, crowd, _each=each):
            m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
            return _each(m, d, rt, crowd)
        rows = _stepped(sc, h, int(round(0.2 / h)), each_on)
        e, p_motor, p_rest = rows.T
        w_motor = float(np.sum(0.5 * (p_motor[1:] + p_motor[:-1]) * h))
        w_rest = float(np.sum(0.5 * (p_rest[1:] + p_rest[:-1]) * h))
        results[h] = (e[-1] - e[0], w_motor + w_rest, w_motor)
    de, w, w_motor = results[1e-3]
    mismatch = abs(de - w)
    assert abs(w_motor) > 1000.0 * mismatch  # the motors' work is what is balanced
    assert mismatch <= abs(results[2e-3][1] - w)


def test_momentum_exchanged_with_the_deck_balances():
    """On the bridge the total lateral momentum of bridge and crowd changes over quiet steps only
    by the bridge's spring and damper: the stance hip and knee torques' reaction reaches the deck
    through the pinned foot, the friction moment is a pure couple. Tolerance as the pelvis
    model's test: the trapezoid sum of the spring and damper impulse is good to O(h^2), ~1e-7
    at h = 1e-3, against a spring impulse of order 1e-2."""
    sc = _scenario(kind="bridge", n=200.0, p=2)
    model, state = setup(sc)
    crowd = open_crowd(sc, model, state)
    m, d = crowd.m, crowd.d
    rng = np.random.default_rng(5)
    d.qvel[:] += 0.02 * rng.standard_normal(m.nv)  # a sizeable servo torque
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
    spring = 0.0
    torque = 0.0
    with crowd.body_runtime.active():
        p0, f0 = momentum_and_force()
        for _ in range(100):
            mujoco.mj_step(m, d)
            torque = max(torque, float(np.abs(d.actuator_force).max()))
            p1, f1 = momentum_and_force()
            spring += 0.5 * (f0 + f1) * h
            f0 = f1
    assert torque > 0.01  # the joints are working
    assert p1 - p0 == pytest.approx(spring, abs=1e-6)


def test_saved_joint_torques_are_per_pedestrian_and_within_the_motor_limits():
    """On rigid ground a biped carrying N pedestrians is the same body scaled by N (masses,
    inertias, the servo gains taken from them and the motors' limits all scale), so its saved
    per-pedestrian joint torques must not depend on N: 1 and 3 pedestrians agree to round-off
    (measured: states 2e-13 apart, torques 3e-11; 1e-9 leaves a factor 30, while a wrong
    normalisation would be off by the torques' own size, ~0.3). Every motor stays within its
    limit and the unactuated trunk joint carries none."""
    from mjbridge.mujoco.body_jointed import TORQUE_LIMIT

    one = simulate(_scenario(n=1.0, duration=4.0))
    three = simulate(_scenario(n=3.0, duration=4.0))
    np.testing.assert_allclose(three.joint_force, one.joint_force, rtol=0, atol=1e-9)
    names = one.joint_names[1]
    motors = [i for i, n in enumerate(names) if not n.startswith("trunk")]
    assert len(motors) == 6
    tau = one.joint_force[:, :, motors]
    assert np.abs(tau).max() <= TORQUE_LIMIT * (1 + 1e-12)
    assert np.abs(tau).max() > 0.1 * TORQUE_LIMIT  # they act
    assert not one.joint_force[:, :, [i for i in range(len(names)) if i not in motors]].any()


def test_with_nearly_massless_legs_on_the_pelvis_body_it_walks_as_the_pelvis():
    """The reduction to a known body: every thigh and shank at a fraction eps of its mass (the
    rest lumped at the hips) on the ``pelvis`` model's rigid body (its mass, centre of mass
    and inertia). The joint-level layer then delivers exactly what the pelvis model applies
    directly (the trunk torque's part normal to the leg as a ground force by the stance joints'
    Jacobian transpose, its part along the leg as the foot's friction moment carried across
    the hinges), and the legs' own inertia forces are linear in eps: the distance to the
    pelvis's run (centre of mass, 6 time units) must fall as eps (ratio 10/3 for eps 1e-3 ->
    3e-4; measured 3.33) and stay below S eps with S = 0.5 l0 per unit mass fraction (measured
    0.20). Locking the knees is not needed: the stance knee follows from the pinned foot and
    the held leg length, and the swing knee moves nearly no mass. A mismatch of the layer
    (measured before the friction moment was carried across the hinges: 9.5e-4 at both eps)
    would not fall with eps."""
    from mjbridge.mujoco.body_jointed import light_legs

    def run(body):
        return simulate(Scenario(surface=SurfaceParams(kind="ground"),
                                 crowd=CrowdParams(pedestrians=1.0, groups=1),
                                 run=RunParams(duration=6.0, engine="mujoco", body=body)))

    pelvis = run("pelvis")
    off = []
    for eps in (1e-3, 3e-4):
        r = run(light_legs(eps, pelvis_body=True).name)
        assert not r.falls and r.footsteps.shape == pelvis.footsteps.shape
        off.append(max(float(np.abs(r.body - pelvis.body).max()),
                       float(np.abs(r.footsteps[:, :4] - pelvis.footsteps[:, :4]).max())))
    assert off[0] < 0.5 * 1e-3
    assert 2.5 < off[0] / off[1] < 4.5


def test_joint_work_cost_charges_each_joints_work_with_margarias_efficiencies():
    """The joint-work metabolic estimate (analysis.metabolic.joint_work_cost): each joint's
    positive and negative work is its power split by sign (a power sin(t) over whole periods
    gives +2 and -2 per period, to the trapezoid's O(dt^2)), charged at 1/0.25 and 1/1.2
    (Margaria 1968), plus the resting rate and the impulses; the pelvis model, whose trunk
    torque is a body wrench and not a joint's, has no joint work at all."""
    from mjbridge.analysis import metabolic

    res = simulate(_scenario(duration=12.0))
    cost = metabolic.joint_work_cost(res, window=8.0)
    assert cost["distance"] > 2.0
    w = metabolic.joint_work(res, res.end_time - 8.0, res.end_time)
    assert (w["positive"] >= 0).all() and (w["negative"] <= 0).all()
    charged = (w["positive"][0] / metabolic.ETA_POSITIVE
               - w["negative"][0] / metabolic.ETA_NEGATIVE).sum() / cost["distance"]
    np.testing.assert_allclose(cost["joints"], charged, rtol=1e-12)
    np.testing.assert_allclose(cost["total"], cost["rest"] + cost["joints"] + cost["impulses"],
                               rtol=1e-12)
    assert cost["joints"] > 0.1 * cost["total"]

    periods = 3
    res.t = np.linspace(0.0, 2 * np.pi * periods, 3001)
    res.joint_force = np.sin(res.t)[:, None, None] * np.ones((1, 1, 2))
    res.joint_vel = np.ones_like(res.joint_force)
    w = metabolic.joint_work(res)
    np.testing.assert_allclose(w["positive"], 2.0 * periods, rtol=1e-5)
    np.testing.assert_allclose(w["negative"], -2.0 * periods, rtol=1e-5)

    pelvis = simulate(Scenario(surface=SurfaceParams(kind="ground"),
                               crowd=CrowdParams(pedestrians=1.0, groups=1),
                               run=RunParams(duration=6.0, engine="mujoco", body="pelvis")))
    c = metabolic.joint_work_cost(pelvis, window=4.0)
    assert c["joints"] == 0.0 and c["total"] == c["rest"] + c["impulses"]


def test_a_lateral_velocity_error_dies_out_at_the_step_maps_rate():
    """The body walks stably on rigid ground: a lateral velocity error of 0.01 at mid-stance
    (the step map's ``xdot``) has shrunk to below 0.44 of itself, in every coordinate, eight
    steps later.

    The bound: the map's Jacobian at its fixed point with the body's gains (k2 = 1.7, k3 = 2.1;
    largest multiplier 0.695, measured: ``python scripts/body_gains.py --lateral``) takes a unit
    ``xdot`` error to 0.215 in 8 steps (its largest coordinate; 0.695^8 = 0.055 times the
    transient of the non-normal map); 0.44 is twice that, for the error's quadratic terms
    (relative size O(0.01)). With the former k2 = 1.2 and the paper's k3 = 2 (multiplier
    1.017) the error does not shrink and this fails. Both runs start on the shooting
    orbit, so their difference is the error alone."""
    from mjbridge.analysis.floquet import SectionMap

    smap = SectionMap(_scenario())
    s = smap.nominal()
    e = np.zeros(s.size)
    e[smap.names.index("xdot")] = 0.01
    a, b = s.copy(), s + e
    for _ in range(8):
        a, b = smap(a), smap(b)
    ratio = np.abs(smap.difference(b, a)).max() / 0.01
    assert ratio < 0.44, ratio


def test_a_slow_walkers_gait_is_found_and_periodic():
    """The fifth walker the default scenario draws for ``--ramp 2,2,20`` steps at f = 0.5865,
    v = 0.3. A full Newton step from the point-mass guess there starts a step the open-loop
    jointed body falls in (leg force negative), which lost the whole run; the damped Newton
    (mjbridge.mujoco.shooting) halves it. The gait it finds is periodic: one step of the
    engine's step map from its mid-stance state returns to it (to the shooting tolerance, 1e-9)
    in one step period 1 / f."""
    from mjbridge.mujoco.shooting import SHOOTING_TOL, body_gait, step_map
    f, v, h = 0.5865, 0.3, 0.01
    g = body_gait("jointed", f, v, h)
    z = np.array([g.midstance_speed, g.push_off, g.midstance_x, g.midstance_xd, *g.internal])
    nxt, t = step_map("jointed", f, v, h, z)
    back = np.delete(nxt - z, 1)  # the push-off is an unknown of the map, not a state
    assert np.abs(back).max() <= 2 * SHOOTING_TOL and abs(t - 1.0 / f) <= 2 * SHOOTING_TOL

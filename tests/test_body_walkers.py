"""Every body model as individual walkers on the MuJoCo engine: arrivals, departures, rebuilds.

Short runs (three walkers, a few time units) on the bridge, started displaced so that the deck
and the walkers exchange momentum. Physics asserted from the saved result: the lateral momentum
balance of deck and walkers, every stance leg at l0 from its saved joints, determinism, and the
exact continuation of the walkers carried across a rebuild.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from mjbridge.mujoco import bodies
from mjbridge.mujoco.assets import load_spec
from mjbridge.mujoco.individual import simulate_individual
from mjbridge.params import (
    BridgeParams,
    CrowdParams,
    RunParams,
    Scenario,
    SurfaceParams,
    WalkerParams,
)

BODIES = bodies.names()


def _scenario(body: str, duration: float = 6.0) -> Scenario:
    # one gait for all (no spreads of frequency or speed: one shooting per body), masses spread
    return Scenario(
        surface=SurfaceParams(kind="bridge", bridge=BridgeParams(initial_displacement=0.01)),
        crowd=CrowdParams(pedestrians=3.0),
        walkers=WalkerParams(arrivals=(0.0, 0.0, 2.0), departures=(4.0,), frequency_sd=0.0,
                             speed_sd=0.0),
        run=RunParams(duration=duration, engine="mujoco", body=body, sample_interval=0.02))


@pytest.fixture(scope="module", params=BODIES)
def run(request):
    sc = _scenario(request.param)
    return sc, simulate_individual(sc)


def test_walkers_arrive_and_depart_without_falling(run):
    sc, r = run
    assert not r.falls and r.end_time == pytest.approx(sc.run.duration)
    on = np.isfinite(r.body[:, :, 0])
    t = r.t
    assert on[t < 1.9].sum(axis=1).max() == 2 and on[(t > 2.1) & (t < 3.9)].all()
    assert on[t > 4.1].sum(axis=1).max() == 2  # the first to come left at t = 4
    assert r.stats["rebuilds"] == 3
    if sc.run.body != bodies.POINT_MASS.name:
        assert np.array_equal(np.isnan(r.joint_pos).all(axis=-1), ~on)


def test_lateral_momentum_of_deck_and_walkers_balances(run):
    """Between samples, the lateral momentum of the deck and the walkers on it at both ends,
    M Xdot + sum m_i xdot_i (each walker's centre-of-mass velocity: its whole body's momentum),
    changes only by the deck's spring and damper, -K int X dt - B (X1 - X0); every other lateral
    force (legs, pins, the pelvis's hip-torque reaction at the foot) acts between the deck and a
    walker. int X dt is the cubic Hermite quadrature of the saved X and Xdot, whose error
    K h^5 omega^4 |X| / 720 is (omega h)^5 / 720 = 2e-10 of the deck's momentum M omega |X|
    (omega = sqrt(K / M) = 2.07, samples h = 0.02 apart; at the default 0.1 it would be 5e-7);
    RK4 at 0.01 leaves (omega 0.01)^5 / 120 = 3e-11 per step, the soft legs less. The bound is
    1e-7 of M |Xdot|. A walker is left out of the interval it arrives at the end of (its
    arrival state is set at a sample), and the interval of a departure (the walker pushed on
    the deck until it left, at a sample where it is already off) is skipped."""
    sc, r = run
    b = sc.surface.bridge
    big_m, k, damp = b.mass, b.stiffness, b.damping
    x, v = r.bridge_x, r.bridge_v
    h = np.diff(r.t)
    on = np.isfinite(r.body[:, :, 3])
    both = on[:-1] & on[1:]
    dv = np.where(both, r.body[1:, :, 3] - r.body[:-1, :, 3], 0.0)
    dp = big_m * np.diff(v) + dv @ r.masses
    integral = 0.5 * h * (x[:-1] + x[1:]) + h * h / 12.0 * (v[:-1] - v[1:])
    expected = -k * integral - damp * np.diff(x)
    steady = ~(on[:-1] & ~on[1:]).any(axis=1)  # no walker left at the interval's end
    assert (~steady).sum() == 1  # the one departure
    scale = big_m * np.abs(v).max()
    assert scale > 1.0  # the deck moves: momentum is exchanged
    assert np.abs(dp - expected)[steady].max() < 1e-7 * scale
    # the walkers take part: their momentum changes 100 times the bound, so a walker's share
    # missing from the balance (e.g. lost in a rebuild) would fail it
    assert np.abs(dv @ r.masses).max() > 1e-5 * scale


def _leg_lengths(r) -> np.ndarray:
    """Each walker's stance leg length at every sample from the saved state alone: one biped
    of its body's MJCF posed at the saved joints with its centre of mass at the saved one, the
    leg from the saved stance foot (on the deck, displaced by X) to its hip site (for a body
    with hip width, the hip on the stance foot's side; the jointed body's virtual leg ends at
    its hip joint). NaN off the deck."""
    body = bodies.get(r.scenario.run.body)
    spec = load_spec(body.mjcf)
    m = spec.compile()
    d = mujoco.MjData(m)
    lay = bodies.joint_layout(m, 1, prefixes=[""]).qpos[0]
    root = m.body(body.root).id
    hip = m.site(body.hip).id
    if body.name == "jointed":  # its virtual legs: from each hip joint (thigh origin)
        thighs = [m.body(f"thigh_{leg}").id for leg in ("r", "l")]

        def hips(d, side):
            return d.xpos[thighs[side]]
    elif body.sways:
        sites = [m.site(f"hip_{leg}").id for leg in ("right", "left")]

        def hips(d, side):
            return d.site_xpos[sites[side]]
    s, p = r.t.size, r.groups
    out = np.full((s, p), np.nan)
    for i in range(s):
        for j in range(p):
            if not np.isfinite(r.body[i, j, 0]):
                continue
            if lay.size:
                d.qpos[lay] = r.joint_pos[i, j]
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            foot = np.array([r.foot[i, j, 0] + r.bridge_x[i], r.foot[i, j, 1], 0.0])
            shift = r.body[i, j, :3] - d.subtree_com[root]
            if body.sways:  # the stance hip is the one on the stance foot's side
                tops = [hips(d, side) + shift for side in (0, 1)]
                out[i, j] = min(np.linalg.norm(tp - foot) for tp in tops)
            else:
                out[i, j] = np.linalg.norm(d.site_xpos[hip] + shift - foot)
    return out


def test_every_stance_leg_is_held_at_l0(run):
    """The engine's leg equality holds each stance leg at its heel-strike length l0 (to the soft
    leg's ~1e-7, mjbridge.mujoco.build); recomputed here from the saved centre of mass and joint
    states, so it also shows the saved joints are the body's."""
    _, r = run
    lengths = _leg_lengths(r)
    on = np.isfinite(lengths)
    assert on.sum() > 100
    np.testing.assert_allclose(lengths[on], 1.0, atol=1e-6)


def test_individual_body_runs_are_deterministic(run):
    sc, r = run
    again = simulate_individual(sc)
    for name in ("body", "bridge_x", "footsteps", "joint_pos", "joint_vel"):
        a, b = getattr(r, name), getattr(again, name)
        assert (a is None and b is None) or np.array_equal(a, b, equal_nan=True), name


@pytest.mark.parametrize("body", BODIES)
def test_a_group_at_midspan_of_a_one_mode_span_walks_as_on_the_bridge(body):
    """The Millennium north span's one mode has the bridge's M, K and B and phi = 1 at
    mid-span, where a P-group crowd is placed: its run is the bridge's, though each foot is a
    body of its own tied to the mode (mjbridge.mujoco.span) rather than a site on the deck. The
    ties are held to ~1e-8 (their softness, scripts/span_tie.py), so a heavy group (50
    pedestrians) leaning its legs across (the pelvis's hips are 0.085 l0 beside its centre)
    must still match to ~1e-8, not by the leg softness a nearly massless foot body would give
    it (measured 0.06 l0 apart after 2 time units before the legs' weights were taken without
    the feet), nor by the pin softness of a toe pinned to that body (the jointed body's toe
    drifted off its foot and it fell at t = 0.6 before the feet weighed as the deck,
    mjbridge.mujoco.build)."""
    base = Scenario().with_updates({"crowd.pedestrians": 50.0, "crowd.groups": 1,
                                    "run.duration": 2.0, "run.engine": "mujoco",
                                    "run.body": body})
    bridge = base.with_updates({"surface.kind": "bridge"})
    span = base.with_updates({"surface.kind": "span",
                              "surface.span.preset": "millennium-north"})
    from mjbridge.engines import simulate

    a, b = simulate(span), simulate(bridge)
    assert not a.falls and not b.falls
    np.testing.assert_allclose(a.body, b.body, rtol=0, atol=1e-7)
    np.testing.assert_allclose(a.bridge_x, b.bridge_x, rtol=0, atol=1e-9)
    assert np.ptp(b.bridge_x) > 1e-4  # the deck moves
    if a.joint_pos is not None:
        np.testing.assert_allclose(a.joint_pos, b.joint_pos, rtol=0, atol=1e-7)


# Walker 0's departure across the rebuild until walker 1's first heel strike: the state is
# carried whole, its leg bias rebuilt to rounding (Crowd.keep, leg_mid): measured 1.8e-13 (legs),
# 2.2e-16 (pelvis), 2.1e-13 (jointed) [l0, sqrt(g l0)]; the bias reset as for a new walker gave
# 2.4e-7 (legs), 7.0e-8 (pelvis) and 1.3e-7 (jointed). Three orders from either.
CARRIED_EXACT = 1e-10
# After it: every heel strike projects every active leg and pin of the crowd (the all-legs
# projection), so walker 1's zero walker 0's constraint drift rates, which the run without it
# keeps: measured up to 1.5e-4 sqrt(g l0) in the legs' vertical velocity (its soft pin), decaying
# with the pin's time constant; in positions 1.8e-6 l0 (legs), 1.3e-8 (pelvis), 1.7e-8
# (jointed), and in the footsteps 3.5e-6 (legs) at most.
CARRIED_AFTER = 1e-5


@pytest.mark.parametrize("body", ["legs", "pelvis", "jointed"])
def test_a_walker_carried_across_a_rebuild_goes_on_as_without_it(body):
    """On rigid ground walkers do not interact, so a walker on the deck when another arrives
    (the crowd rebuilt around it, :meth:`mjbridge.mujoco.engine.Crowd.keep` / ``resume``) must
    walk on as in the same run without that arrival (its arrival after the end; the same
    draws). The rebuild must carry the runtime's own state (the jointed body's stance side,
    pins, hip sites, lift-off foot, nominal foothold and plan time: reset to a fresh right
    stance, the walker fell at the arrival, t = 2.0, leg force negative) and the bias its leg
    equality was set with: until the newcomer's first heel strike the carried walker is the
    one without it to rounding (``CARRIED_EXACT``); from then on the newcomer's heel strikes
    project the carried walker's constraint rates too (``CARRIED_AFTER``), and it steps after
    the rebuild at the same times and places."""
    base = Scenario(
        surface=SurfaceParams(kind="ground"),
        crowd=CrowdParams(pedestrians=2.0),
        walkers=WalkerParams(arrivals=(0.0, 2.0), frequency_sd=0.0, speed_sd=0.0),
        run=RunParams(duration=4.0, engine="mujoco", body=body, sample_interval=0.02))
    alone = base.with_updates({"walkers.arrivals": (0.0, 10.0)})
    r, a = simulate_individual(base), simulate_individual(alone)
    assert not r.falls and not a.falls and r.stats["rebuilds"] == 2
    assert np.isfinite(a.body[:, 0, 0]).all()
    first = r.steps_of(1)[0, 0]  # the newcomer's first heel strike
    before = r.t < first
    assert (r.t[before] > 2.3).any()  # a window after the rebuild
    np.testing.assert_allclose(r.body[before, 0], a.body[before, 0], rtol=0, atol=CARRIED_EXACT)
    np.testing.assert_allclose(r.body[:, 0, :3], a.body[:, 0, :3], rtol=0, atol=CARRIED_AFTER)
    steps = a.steps_of(0)
    assert (steps[:, 0] > 2.0).any()  # it stepped after the rebuild, on its carried side
    np.testing.assert_allclose(r.steps_of(0), steps, rtol=0, atol=CARRIED_AFTER)

"""Deferred events of individual walkers on the MuJoCo engine against its exact event handling.

The same six walkers, all on a light bridge from t = 0 (M = 50 m_h as in
``tests/test_mujoco_individual.py``, so that each walker's lateral impulses move the deck
measurably: m/M = 0.02), run with every event exact (re-steps of the whole crowd) and deferred
(:mod:`mjbridge.mujoco.deferred`: each event's walker alone on its one-walker model, the deck and
the legs corrected once per grid step).

Bound (the analytic engine's, ``tests/test_individual.py``): a deferred heel strike holds the
deck's velocity jump I_e / M (its lateral impulses of push-off and heel strike) wrong for at most
one step h, so the deck's displacement differs by at most |dX| <= h sum_e |I_e| / M over the
run's footsteps. The other differences are smaller by the same reasoning: the walker's own
projection on a rigid deck (its effective mass off by m u_x^2 / M relative, ~2e-4 here, on a
push of ~5e-3) and the prescribed frame of the step (hs^3 |X'''| / 12 ~ 1e-9). The footstep
sequences (walker by walker, in time order) must be the same.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from mjbridge import core
from mjbridge.engines import simulate
from mjbridge.errors import MjbridgeError
from mjbridge.mujoco import bodies, deferred
from mjbridge.mujoco import engine as eng
from mjbridge.mujoco.individual import simulate_individual
from mjbridge.params import Scenario
from mjbridge.result import FOOTSTEP_COLUMNS

LATERAL = [FOOTSTEP_COLUMNS.index("push_lateral"), FOOTSTEP_COLUMNS.index("heel_lateral")]
M_BRIDGE = 50.0
DECK = Scenario().surface.bridge


def _crowd(n: int, **updates) -> Scenario:
    values = {"walkers.individual": True, "crowd.pedestrians": n, "run.duration": 10.0,
              "surface.bridge.mass": M_BRIDGE,  # the default deck scaled: same frequency, zeta
              "surface.bridge.stiffness": DECK.stiffness * M_BRIDGE / DECK.mass,
              "surface.bridge.damping": DECK.damping * M_BRIDGE / DECK.mass,
              "surface.bridge.initial_displacement": 0.01}
    values.update(updates)
    return Scenario().with_updates(values)


def test_deferred_events_match_the_exact_handling():
    sc = _crowd(6)
    exact = simulate_individual(sc, coupling="exact")
    late = simulate_individual(sc, coupling="deferred")
    assert not exact.falls and not late.falls
    # the same footsteps, walker by walker in time order
    assert late.footsteps.shape == exact.footsteps.shape and exact.footsteps.shape[0] > 30
    np.testing.assert_array_equal(late.footsteps[:, core.F_BIPED],
                                  exact.footsteps[:, core.F_BIPED])
    assert np.abs(exact.bridge_x).max() > 0.009  # the deck moves (from 1 cm)
    bound = (sc.run.timestep * np.abs(late.footsteps[:, LATERAL].sum(axis=1)).sum()
             / M_BRIDGE)
    assert np.abs(late.bridge_x - exact.bridge_x).max() <= bound
    # every event of the exact run, each handled on its walker alone: the whole crowd takes
    # one MuJoCo step per grid step and no re-step
    st = late.stats
    assert st["deferred_events"] == st["events"] == exact.stats["events"]
    assert st["event_resteps"] == 0 and st["exact_steps"] == 0
    assert st["mj_steps"] == round(sc.run.duration / sc.run.timestep)
    assert st["alone_steps"] >= 2 * st["deferred_events"]  # its own step and its re-step(s)
    # deterministic (the crowds' compiled models are cached between runs, the one-walker
    # model is written whole at every event)
    again = simulate_individual(sc, coupling="deferred")
    for name in ("bridge_x", "body", "footsteps", "final_state"):
        np.testing.assert_array_equal(getattr(again, name), getattr(late, name), err_msg=name)


def _deck(n: int, **updates) -> eng.Crowd:
    """A compiled deck of ``n`` bipeds (the crowd the rule is asked about)."""
    return eng.open_crowd(_crowd(n, **{"walkers.individual": False, "crowd.groups": n,
                                       **updates}))


def test_auto_rule_and_refusals():
    small = _deck(2)
    assert not deferred.chosen(small) and deferred.chosen(small, "deferred")
    assert not deferred.chosen(small, "exact")
    assert deferred.chosen(_deck(deferred.DEFERRED_FROM))
    assert not deferred.chosen(_deck(deferred.DEFERRED_FROM - 1))
    ground = _deck(2, **{"surface.kind": "ground"})
    assert not deferred.chosen(ground, "auto")
    with pytest.raises(MjbridgeError, match="not the bridge"):
        deferred.chosen(ground, "deferred")
    with pytest.raises(MjbridgeError, match="unknown coupling"):
        deferred.chosen(small, "later")


# ------------------------------------------------------------------------------ body models
BODIES = [b for b in bodies.names() if b != bodies.POINT_MASS.name and "/" not in b]


def _body_crowd(body: str, n: int = 4, duration: float = 5.0, **updates) -> Scenario:
    """``n`` walkers of ``body`` on the light deck, one nominal gait (no spreads of frequency
    or speed: one shooting per body, shared with the other tests), masses drawn."""
    return _crowd(n, **{"run.body": body, "run.duration": duration, "run.engine": "mujoco",
                        "walkers.frequency_sd": 0.0, "walkers.speed_sd": 0.0, **updates})


def _deck_and_walkers(c: eng.Crowd) -> tuple[float, float, float]:
    """Now: the lateral momentum of the deck and the walkers on it, M Xdot + sum m_j xdot_j
    (each walker's whole body: its root's subtree), the sum of their magnitudes, and their
    lateral first moment of mass, M X + sum m_j x_j."""
    m, d = c.m, c.d
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    mujoco.mj_comVel(m, d)
    mujoco.mj_subtreeVel(m, d)
    xq, xv = int(c.cmj.surface.qpos), int(c.cmj.surface.dof)
    big_m, mass, root = float(m.dof_M0[xv]), c.cmj.mass, c.cmj.root_body
    parts = np.concatenate([[big_m * float(d.qvel[xv])], mass * d.subtree_linvel[root, 0]])
    moment = big_m * float(d.qpos[xq]) + float(mass @ d.subtree_com[root, 0])
    return float(parts.sum()), float(np.abs(parts).sum()), moment


@pytest.mark.parametrize("body", BODIES)
def test_deferred_body_events_match_the_exact_handling(monkeypatch, body):
    """Each body's walkers exact and deferred: the same footsteps, the deck within
    h sum_e |I_e| / M of the exact run. I_e is the lateral impulse the deck exchanges with the
    walker at its heel strike: the change of the walker's lateral momentum across it (push-off,
    landing, projection: its leg's and its pins' impulses; a body's records hold the leg's
    alone), measured on the one-walker runs. The deferred deck takes it at the step's end, at
    most h late. Across every deferred step the lateral momentum of deck and walkers is kept
    to rounding (legs and pins are internal forces; the landing's placement is no force), and
    their lateral first moment of mass M X + sum m_j x_j moves by the landings' placements
    alone (the placement of a landing leg by its joints moves a walker's centre of mass
    without a force; the deck takes the rest of the walker's change of position, as the
    exact handling's continuous deck does)."""
    sc = _body_crowd(body)
    exact = simulate_individual(sc, coupling="exact")
    impulses: list[float] = []
    jumps: list[float] = []  # m_j times the landing's lateral jump of the centre of mass
    heel = deferred._BodyAloneRunner._heel

    def measured_heel(self, group):
        c = self.c
        mass = float(c.cmj.mass[0])
        before = mass * bodies.com_velocity(c, 0)[0], mass * float(c.d.subtree_com[self.root, 0])
        fell = heel(self, group)
        after = mass * bodies.com_velocity(c, 0)[0], mass * float(c.d.subtree_com[self.root, 0])
        impulses.append(abs(after[0] - before[0]))
        jumps.append(after[1] - before[1])
        return fell

    balance: list[tuple[float, float, float]] = []
    take = deferred.Deferred._take_bodies

    def balanced_take(self, runner, cands, t0, hs):
        p0, _, c0 = _deck_and_walkers(self.c)
        n = len(jumps)
        taken = take(self, runner, cands, t0, hs)
        p1, size, c1 = _deck_and_walkers(self.c)
        if taken:
            balance.append((p1 - p0, size, c1 - c0 - sum(jumps[n:])))
        return taken

    with monkeypatch.context() as mp:
        mp.setattr(deferred._BodyAloneRunner, "_heel", measured_heel)
        mp.setattr(deferred.Deferred, "_take_bodies", balanced_take)
        late = simulate_individual(sc, coupling="deferred")
    assert not exact.falls and not late.falls
    assert late.footsteps.shape == exact.footsteps.shape and exact.footsteps.shape[0] >= 12
    np.testing.assert_array_equal(late.footsteps[:, core.F_BIPED],
                                  exact.footsteps[:, core.F_BIPED])
    assert len(impulses) == late.footsteps.shape[0]
    bound = sc.run.timestep * sum(impulses) / M_BRIDGE
    assert np.abs(late.bridge_x - exact.bridge_x).max() <= bound
    st = late.stats
    assert st["deferred_events"] == st["events"] == exact.stats["events"]
    assert st["event_resteps"] == 0 and st["exact_steps"] == 0
    assert st["mj_steps"] == round(sc.run.duration / sc.run.timestep)
    assert len(balance) == st["deferred_steps"] > 0
    assert all(abs(dp) <= 1e-14 * size for dp, size, _ in balance)
    # the first moment moves by the landings' jumps alone (the deck's position takes the
    # walkers' late motion, not the placement of a landing leg)
    moment = M_BRIDGE * np.abs(exact.bridge_x).max() + np.abs(late.masses).sum()
    assert all(abs(dc) <= 1e-13 * moment for _, _, dc in balance)
    # deterministic (each walker's one-walker model written whole at every event), and the
    # measurements above changed nothing
    again = simulate_individual(sc, coupling="deferred")
    for name in ("bridge_x", "body", "footsteps", "final_state", "joint_pos"):
        np.testing.assert_array_equal(getattr(again, name), getattr(late, name), err_msg=name)


@pytest.mark.parametrize("body", BODIES)
def test_deferred_body_run_resumes_bit_for_bit(monkeypatch, tmp_path, body):
    """A body's run with deferred events (the rule's threshold lowered to its three walkers)
    stopped at a checkpoint and resumed: the uninterrupted result, array for array, and the
    same deferred counts (its one-walker models, rebuilt on resuming, keep no state between
    events)."""
    from tests.test_interrupts import assert_same, resumed_from, stopped_at

    monkeypatch.setattr(deferred, "DEFERRED_FROM", 3)
    monkeypatch.setattr(eng, "PAUSE_S", 0.0)
    sc = _body_crowd(body, 3, 3.0)
    never = simulate(sc)
    assert never.stats["deferred_events"] == never.stats["events"] > 0
    ck = tmp_path / "c.npz"
    saved = stopped_at(monkeypatch, sc, ck, "mujoco-individual", 1.5)
    assert saved.t == pytest.approx(1.5)
    resumed = resumed_from(sc, ck)
    assert_same(resumed, never)
    counts = ("deferred_events", "deferred_steps", "exact_steps", "alone_steps", "events",
              "landing_error", "trunk_angle_max")
    assert [resumed.stats.get(k) for k in counts] == [never.stats.get(k) for k in counts]


def test_auto_rule_takes_bodies_and_refuses_a_foreign_hook():
    deck = _deck(deferred.DEFERRED_FROM, **{"run.body": "legs", "run.engine": "mujoco",
                                            "walkers.frequency_sd": 0.0,
                                            "walkers.speed_sd": 0.0})
    assert deferred.chosen(deck)
    deck.before_step = lambda: None
    assert deferred.unfit(deck) == "a per-step hook other than the body model's is set"
    with pytest.raises(MjbridgeError, match="per-step hook"):
        deferred.chosen(deck, "deferred")


def _footstep_gap(body: str, timestep: float) -> tuple[float, float]:
    """Exact against deferred events for ``body``'s four walkers on the light deck at
    ``timestep``: the largest difference of a footstep's time and of the deck's displacement."""
    sc = _body_crowd(body, **{"run.timestep": timestep, "run.sample_interval": 0.1})
    exact = simulate_individual(sc, coupling="exact")
    late = simulate_individual(sc, coupling="deferred")
    assert not exact.falls and not late.falls
    np.testing.assert_array_equal(late.footsteps[:, core.F_BIPED],
                                  exact.footsteps[:, core.F_BIPED])
    return (float(np.abs(late.footsteps[:, core.F_TIME] - exact.footsteps[:, core.F_TIME]).max()),
            float(np.abs(late.bridge_x - exact.bridge_x).max()))


@pytest.mark.parametrize("body", [pytest.param("legs"),
                                  *(pytest.param(b, marks=pytest.mark.slow)
                                    for b in BODIES if b != "legs")])
def test_exact_and_deferred_events_converge_together_with_the_timestep(body):
    """Both handlings discretize the same hybrid flow: the exact one re-steps the whole crowd
    at each event (a body's controls sampled at those re-steps), the deferred one takes each
    event's walker alone and gives the deck its impulses at most one step late (error
    O(h) per event, the bound above). Their difference is therefore at least first order in
    h: halving the timestep at least halves the largest difference of a footstep's time and
    of the deck's displacement (measured: about second order; `legs`, whose swing servos hold
    their controls over a step, has the largest footstep difference of the bodies)."""
    h = Scenario().run.timestep
    (t1, x1), (t2, x2) = _footstep_gap(body, h), _footstep_gap(body, h / 2)
    assert 0.0 < t2 <= 0.5 * t1 and 0.0 < x2 <= 0.5 * x1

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

import numpy as np
import pytest

from mjbridge import core
from mjbridge.errors import MjbridgeError
from mjbridge.mujoco import deferred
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

"""Individual walkers on the MuJoCo engine against the analytic engine's individual walkers.

Both engines run the same drawn walkers (``draw_walkers``: masses, frequencies, phases) arriving
at the same grid times in the same arrival state. The bridge is light (M = 50 m_h, the
Millennium Bridge's frequency and damping ratio kept) and starts at X = 0.01, so that a few
walkers move it measurably (m/M = 0.02 each) and X grows to ~0.02 in 100 time units.

Where the two differ, and by how much (h = 0.01):

* the MuJoCo engine against the analytic engine's exact event handling, per step: ~1e-7 in the
  lateral state (``tests/test_mujoco_engine.py``; the same 3 walkers as P = 3 groups agree to
  2.5e-8 in X and 1.3e-5 in heel-strike times over 100 time units);
* the individual engine's deferred coupling against the exact event handling: ~(m/M) x an
  event's velocity jump x h ~ 1e-9 per event (``tests/test_individual.py``);
* a rebuild (each arrival) carries the state through the analytic layout, which projects out the
  legs' residual length rates (~3e-6, as before every event): a velocity-level change of the
  same size as one event's, five times in the run.

Over ~420 steps of a stable gait whose bridge grows ~2-fold, X then differs by ~1e-7 x 420 x 2
~ 1e-4 at worst if every step's error added up; they do not (measured 6.7e-7), so 1e-4 bounds it
with margin, and the heel-strike times (drifting like the P-group run's 1.3e-5) are bounded by
1e-4 too (measured 2.1e-5).
"""

from __future__ import annotations

import numpy as np
import pytest

from mjbridge import core
from mjbridge.analytic.individual import simulate_individual as analytic
from mjbridge.cli import main
from mjbridge.mujoco import engine as eng
from mjbridge.mujoco.individual import simulate_individual as mujoco_run
from mjbridge.params import Scenario

M_BRIDGE = 50.0
DECK = Scenario().surface.bridge


def _ramp(**updates) -> Scenario:
    """3 walkers, 2 more every 20 time units, on a light bridge started at X = 0.01."""
    values = {"walkers.ramp": [3, 2, 20.0], "run.duration": 100.0,
              "surface.bridge.mass": M_BRIDGE,  # the default deck scaled: same frequency, zeta
              "surface.bridge.stiffness": DECK.stiffness * M_BRIDGE / DECK.mass,
              "surface.bridge.damping": DECK.damping * M_BRIDGE / DECK.mass,
              "surface.bridge.initial_displacement": 0.01}
    values.update(updates)
    return Scenario().with_updates(values)


@pytest.fixture(scope="module")
def ramp_runs():
    sc = _ramp()
    return analytic(sc), mujoco_run(sc)


def test_small_ramp_matches_the_analytic_engine(ramp_runs):
    a, m = ramp_runs
    assert m.engine == "mujoco" and not a.falls and not m.falls
    assert m.groups == a.groups == 11 and m.stats["rebuilds"] == 5
    np.testing.assert_array_equal(m.arrival_times, a.arrival_times)
    assert a.t.shape == m.t.shape and np.array_equal(a.t, m.t)
    # the same walkers on the deck at every sample (NaN columns while off it)
    np.testing.assert_array_equal(np.isnan(m.body), np.isnan(a.body))
    assert np.abs(a.bridge_x).max() > 0.015  # the walkers do move the bridge
    assert np.abs(a.bridge_x - m.bridge_x).max() < 1e-4
    # the same footstep sequence (walker by walker, in time order), times as derived above
    assert m.footsteps.shape == a.footsteps.shape
    np.testing.assert_array_equal(m.footsteps[:, core.F_BIPED], a.footsteps[:, core.F_BIPED])
    assert np.abs(m.footsteps[:, core.F_TIME] - a.footsteps[:, core.F_TIME]).max() < 1e-4
    sa, sm = a.summary(), m.summary()
    assert sm["pedestrians_final"] == sa["pedestrians_final"] == 11
    assert sm["onset_pedestrians"] == sa["onset_pedestrians"]


def test_individual_mujoco_runs_are_deterministic(ramp_runs):
    _, m = ramp_runs
    again = mujoco_run(_ramp())
    for name in ("t", "bridge_x", "bridge_v", "body", "foot", "footsteps", "final_state"):
        np.testing.assert_array_equal(getattr(again, name), getattr(m, name), err_msg=name)


def test_individual_crowds_run_on_the_compiled_loop(monkeypatch):
    """Every rebuilt crowd keeps the compiled loop (no per-step hook) and its walkers' own
    masses, and the compiled loop gives the Python loop's trajectory to the last bit, rebuilds
    included."""
    crowds = []
    opened = eng.open_crowd

    def spy(*args, **kw):
        crowds.append(opened(*args, **kw))
        return crowds[-1]

    monkeypatch.setattr(eng, "open_crowd", spy)
    sc = _ramp(**{"run.duration": 45.0})
    compiled = mujoco_run(sc)
    assert len(crowds) == 3
    assert all(c.native is not None and c.before_step is None for c in crowds)
    # each biped of the MjSpec model weighs what its walker drew (walkers 0..6 on the deck)
    np.testing.assert_allclose(crowds[-1].cmj.mass, compiled.masses[:7], rtol=1e-12)
    assert np.ptp(compiled.masses) > 0.1
    monkeypatch.setattr(eng, "USE_NATIVE", False)
    python = mujoco_run(sc)
    assert crowds[-1].native is None
    for name in ("bridge_x", "body", "footsteps"):
        np.testing.assert_array_equal(getattr(python, name), getattr(compiled, name))


def test_departures_and_the_bridge_alone_match_the_analytic_engine():
    # both walkers leave at t = 10; the bridge then rings down alone (a crowd of no bipeds)
    sc = _ramp(**{"walkers.ramp": [2, 0, 20.0], "walkers.departures": [10.0, 10.0],
                  "run.duration": 40.0})
    a, m = analytic(sc), mujoco_run(sc)
    assert m.stats["departed"] == a.stats["departed"] == [[0, 10.0], [1, 10.0]]
    np.testing.assert_array_equal(m.departure_times, a.departure_times)
    assert np.all(np.isnan(m.body[m.t >= 10.0]))
    np.testing.assert_array_equal(np.isnan(m.body), np.isnan(a.body))
    assert m.summary()["pedestrians_final"] == 0
    assert np.abs(a.bridge_x[a.t > 15.0]).max() > 5e-3
    assert np.abs(a.bridge_x - m.bridge_x).max() < 1e-4


def test_falls_of_individuals_match_the_analytic_engine():
    """On a lighter bridge (M = 20) the growing sway throws walkers off, one after another. The
    first two are leg-tension falls: the leg force touches zero at a shallow angle, so the fall
    time is far more sensitive than the states (X still within 3e-5 at t = 60); both engines find
    them within one grid step h (each takes the walker off within that step). After them the
    runs part (each fall changes the bridge's load at a slightly different time)."""
    m_bridge = 20.0
    sc = _ramp(**{"surface.bridge.mass": m_bridge,
                  "surface.bridge.stiffness": 6888.0 * m_bridge / 1614.0,
                  "surface.bridge.damping": 50.2 * m_bridge / 1614.0})
    a, m = analytic(sc), mujoco_run(sc)
    assert [f.biped for f in m.falls[:2]] == [f.biped for f in a.falls[:2]] == [6, 8]
    assert [f.reason for f in m.falls[:2]] == [f.reason for f in a.falls[:2]]
    for fa, fm in zip(a.falls[:2], m.falls[:2], strict=True):
        assert abs(fa.time - fm.time) <= sc.run.timestep
    early = a.t <= 60.0
    assert np.abs(a.bridge_x[early] - m.bridge_x[early]).max() < 1e-4
    # the run went on to the end; every fallen walker is off the deck after its fall
    assert m.end_time == 100.0
    for fm in m.falls:
        assert np.all(np.isnan(m.body[m.t > fm.time + sc.run.timestep, fm.biped]))
    assert m.summary()["pedestrians_final"] == 11 - len(m.falls)


def test_cli_runs_a_mujoco_ramp(capsys):
    assert main(["simulate", "--engine", "mujoco", "--ramp", "3,2,20", "--duration", "45",
                 "--json"]) == 0
    out = capsys.readouterr().out
    assert '"engine": "mujoco"' in out and '"pedestrians_final": 7' in out

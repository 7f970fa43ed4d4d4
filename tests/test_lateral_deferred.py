"""The lateral models' deferred coupling (:mod:`mjbridge.analytic.deck`, from
:data:`~mjbridge.analytic.couplings.DEFERRED_FROM` walkers on) against the exact handling, where
every event ends the whole crowd's RK4 step.

The deferred coupling applies each footfall's force jump dF_e to the deck only at the end of
the grid step it falls in, restoring the deck's velocity and position there by the jump's
impulse and moment. Without that correction each jump would be held wrong for less than a step,
an impulse error below h |dF_e| and so a deck velocity error below h |dF_e| / M per footfall;
with it, that velocity error lasts less than one step, a displacement error below
h^2 |dF_e| / M per footfall: ``|dX| <= h^2 sum_e |dF_e| / M`` (on a span, mode k:
``|dq_k| <= h^2 sum_e |dF_e| |phi_k(y_e)| / M_k``). The hof walker's jump is ``m omega^2 du``
(its force m omega^2 (u - y), the foot u moved by du), read from the footstep log.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mjbridge import Scenario, walkers
from mjbridge.analytic import deck
from mjbridge.analytic import hof as analytic_hof
from mjbridge.surfaces.span import span_phi
from mjbridge.walkers.hof import P_MASS, P_OMEGA, W_U

N = 40  # walkers: above DEFERRED_FROM, so ``auto`` takes the deferred coupling
NL1 = {"frequency": 1.03, "damping_ratio": 0.0075, "modal_mass": 1.13e5}
MODE2 = {"frequency": 2.1, "damping_ratio": 0.01, "modal_mass": 1.0e5, "shape": 2}


def _bridge(model: str, h: float) -> Scenario:
    return Scenario().with_updates({"walker.model": model, "crowd.pedestrians": N,
                                    "crowd.groups": N, "run.duration": 60.0,
                                    "run.timestep": h})


def _span(model: str, h: float) -> Scenario:
    data = _bridge(model, h).with_updates({"surface.kind": "span"}).to_dict()
    data["surface"]["span"] = {"length": 144.0, "modes": [dict(NL1, shape=1), MODE2],
                               "placement": "spread", "initial_displacement": 1e-4,
                               "initial_modes": {"L2": [1e-4, 0.0]}}
    return Scenario.from_dict(data)


def _runs(scenario: Scenario, model: str):
    out = {c: analytic_hof.deck_run(walkers.get(model), scenario, coupling=c)
           for c in ("exact", "deferred")}
    assert analytic_hof.deck_run(walkers.get(model), scenario)[0].coupling == "deferred"
    return out


def _jumps(run, rows) -> tuple[np.ndarray, np.ndarray]:
    """(|dF_e|, walker) of every footfall of a run of walkers standing still."""
    steps = run.footsteps
    who = steps[:, 1].astype(int)
    u_prev = run.states[0, :, W_U].copy()
    du = np.empty(who.size)
    for e, (i, u) in enumerate(zip(who, steps[:, 2], strict=True)):
        du[e] = u - u_prev[i]
        u_prev[i] = u
    return rows[who, P_MASS] * rows[who, P_OMEGA] ** 2 * np.abs(du), who


@pytest.mark.parametrize("model", ["hof", "hof-timing"])
def test_deferred_coupling_follows_the_exact_handling_on_the_bridge(model):
    """40 walkers, 60 time units, h = 0.01 and 0.005: the same footfalls by the same walkers in
    the same order (hof: at the same times, its timing is fixed; hof-timing's times converge
    with h), the bridge within the bound of the module docstring and converging with h, and
    the energy balance E - E0 = W - D closing as h shrinks."""
    err, dt, resid = {}, {}, {}
    for h in (0.01, 0.005):
        sc = _bridge(model, h)
        b = sc.surface.bridge
        runs = _runs(sc, model)
        (ex, _, _), (de, _, rows) = runs["exact"], runs["deferred"]
        assert ex.coupling == "exact" and de.coupling == "deferred"
        assert ex.footsteps.shape == de.footsteps.shape
        assert np.array_equal(ex.footsteps[:, 1], de.footsteps[:, 1])
        dt[h] = np.max(np.abs(ex.footsteps[:, 0] - de.footsteps[:, 0]))
        if model == "hof":
            assert dt[h] == 0.0
        jumps, _ = _jumps(ex, rows)
        bound = h * h * jumps.sum() / b.mass
        err[h] = np.max(np.abs(ex.x - de.x))
        assert err[h] <= bound, (h, err[h], bound)
        energy = 0.5 * (b.mass * de.v ** 2 + b.stiffness * de.x ** 2)
        resid[h] = np.max(np.abs(energy - energy[0] - (de.work - de.loss)))
    assert err[0.005] <= 0.5 * err[0.01]
    assert resid[0.005] <= 0.5 * resid[0.01]
    if model == "hof-timing":
        assert dt[0.005] <= 0.5 * dt[0.01]


def test_deferred_coupling_follows_the_exact_handling_on_a_span():
    """hof walkers spread along a span of two sine modes (both excited), 60 time units: the same
    footfalls, and every mode within its bound (module docstring), converging with h."""
    err = {}
    for h in (0.01, 0.005):
        sc = _span("hof", h)
        surf = deck.surface_vector(sc)[1]
        modes = sc.surface.span.span().modes
        runs = _runs(sc, "hof")
        (ex, _, _), (de, _, rows) = runs["exact"], runs["deferred"]
        assert np.array_equal(ex.footsteps[:, :2], de.footsteps[:, :2])
        jumps, who = _jumps(ex, rows)
        y = ex.positions[who, 0]
        err[h] = []
        for k, mode in enumerate(modes):
            phi = np.array([abs(span_phi(surf, k, v)) for v in y])
            bound = h * h * np.sum(jumps * phi) / mode.mass
            e = np.max(np.abs(ex.modes[:, k, 0] - de.modes[:, k, 0]))
            assert e <= bound, (h, k, e, bound)
            err[h].append(e)
    assert all(a <= 0.5 * b for a, b in zip(err[0.005], err[0.01], strict=True))
    assert math.isfinite(sum(err[0.01]))

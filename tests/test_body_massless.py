"""Cross-checks: each body model with its extra parts massless and rigid is the point mass.

``BodyModel.massless()`` keeps the model's machinery (its MJCF, runtime hooks, constraints, the
Python run loop) and only removes what makes it more than the point mass:

* ``pelvis``: the hips meet at the centre of mass, so every leg force passes through it and
  the trunk, starting upright and still, is never turned: the run is the point mass's to
  round-off (the same equations through other code: ~1e-13 over a run, the bound 1e-10);
* ``legs``: the leg links weigh eps = ``body_legs.MASSLESS_FRACTION`` of the pedestrian; their
  effect on the trajectory is linear in eps (the servo and pin forces scale with the links'
  inertia), so the distance to the point mass must fall tenfold when eps does, and stay below
  S eps with S = 10 l0 per unit mass fraction: the measured sensitivity over 20 time units is
  ~2 (1.8e-7 at eps = 1e-7), so S leaves a factor of 5.

The damping per walker and added mass (a treadmill run of 250 time units, the force projected
on the deck's velocity and acceleration) must follow: the pelvis's to round-off, the legs'
linearly in eps, below 1e3 eps relative (measured ~1e2 eps: a longer run and a measure that is
a small difference of large work terms are more sensitive than the trajectory).
"""

from __future__ import annotations

import numpy as np
import pytest

from mjbridge import units
from mjbridge.analysis import forces
from mjbridge.analysis import treadmill as tr
from mjbridge.analysis.treadmill import equivalent_coefficients, momentum_coefficients
from mjbridge.errors import MjbridgeError
from mjbridge.mujoco import bodies, body_legs
from mjbridge.mujoco import engine as eng
from mjbridge.params import BridgeParams, CrowdParams, RunParams, Scenario, SurfaceParams

# the bodies that declare a massless reduction (BodyModel.massless_edit; "jointed" has none yet)
REDUCIBLE = [b for b in bodies.names()
             if "/" not in b and bodies.get(b).massless_edit is not None]
SENSITIVITY = 10.0  # l0 (or relative damping) per unit leg mass fraction (module docstring)
ROUND_OFF = 1e-10
DAMPING_SENSITIVITY = 1e3  # relative damping per unit leg mass fraction (module docstring)


def _bridge(body: str, duration: float = 20.0) -> Scenario:
    return Scenario(
        surface=SurfaceParams(kind="bridge", bridge=BridgeParams(initial_displacement=0.01)),
        crowd=CrowdParams(pedestrians=100.0, groups=2),
        run=RunParams(duration=duration, engine="mujoco", body=body))


@pytest.fixture(scope="module")
def point_mass():
    return eng.simulate(_bridge(bodies.POINT_MASS.name))


def _distance(a, b) -> float:
    assert a.t.shape == b.t.shape and a.footsteps.shape == b.footsteps.shape
    return max(float(np.abs(a.body - b.body).max()), float(np.abs(a.bridge_x - b.bridge_x).max()),
               float(np.abs(a.footsteps[:, 0] - b.footsteps[:, 0]).max()))


def _with_leg_mass(eps: float, monkeypatch) -> None:
    monkeypatch.setattr(body_legs, "MASSLESS_FRACTION", eps)
    eng._compiled.cache_clear()  # the compiled crowd holds the links' masses


def test_every_body_but_the_point_mass_has_a_massless_reduction():
    assert REDUCIBLE
    for name in REDUCIBLE:
        v = bodies.get(name).massless()
        assert v.gait == "analytic" and v.k2_factor == 1.0 and not v.sways
        assert bodies.get(v.name) == v
    with pytest.raises(MjbridgeError, match="no massless reduction"):
        bodies.POINT_MASS.massless()


@pytest.mark.parametrize("body", REDUCIBLE)
def test_massless_body_walks_as_the_point_mass(body, point_mass, monkeypatch):
    v = bodies.get(body).massless()
    moved = np.abs(point_mass.bridge_x).max()
    assert moved > 5e-3 and not point_mass.falls  # the deck moves: the bridge is coupled
    if body == "legs":
        eps = 1e-7
        _with_leg_mass(eps, monkeypatch)
        near = _distance(eng.simulate(_bridge(v.name)), point_mass)
        _with_leg_mass(eps / 10.0, monkeypatch)
        nearer = _distance(eng.simulate(_bridge(v.name)), point_mass)
        eng._compiled.cache_clear()
        assert near < SENSITIVITY * eps
        assert 4.0 < near / nearer < 25.0  # linear in the links' mass: to the point mass
    else:
        r = eng.simulate(_bridge(v.name))
        assert _distance(r, point_mass) < ROUND_OFF
        # the trunk stayed upright and still: never turned
        assert r.stats["trunk_angle_max"] < ROUND_OFF


def _treadmill(body: str):
    f, a = units.from_si(1.03, "frequency"), units.from_si(0.02, "length")
    sc = Scenario().with_updates({
        "run.engine": "mujoco", "run.duration": 250.0, "run.body": body,
        "crowd.pedestrians": 1.0, "crowd.groups": 1, "surface.kind": "treadmill",
        "surface.treadmill.amplitude": a, "surface.treadmill.frequency": f})
    return eng.simulate(sc)


@pytest.mark.parametrize("body", REDUCIBLE)
def test_massless_body_damps_the_deck_as_the_point_mass(body, monkeypatch):
    """The damping per walker and added mass on a treadmill at 1.03 Hz, 2 cm (a short run: 250
    time units, the last 200 measured; both runs see the same transient), by the momentum route
    every body's damping takes (analysis.treadmill.momentum_coefficients, which
    ``equivalent_coefficients`` hands a body model's result to)."""
    pm = _treadmill(bodies.POINT_MASS.name)
    v = bodies.get(body).massless()
    want = momentum_coefficients(pm)
    assert np.isfinite(want["damping"]) and abs(want["damping"]) > 0

    def off(eps=None):
        if eps is not None:
            _with_leg_mass(eps, monkeypatch)
        r = _treadmill(v.name)
        got = momentum_coefficients(r)
        assert equivalent_coefficients(r) == got  # a body's result takes the momentum route
        return np.array([abs(got[k] - want[k]) / abs(want[k]) for k in ("damping", "mass")])

    if body == "legs":
        eps = 1e-7
        near, nearer = off(eps), off(eps / 10.0)
        eng._compiled.cache_clear()
        assert (near < DAMPING_SENSITIVITY * eps).all()
        assert (4.0 < near / nearer).all() and (near / nearer < 25.0).all()  # linear in eps
    else:
        assert off().max() < ROUND_OFF


def test_the_momentum_route_agrees_with_the_point_mass_force_law():
    """For the point mass both routes measure the same force: sampled every 0.1 (the default)
    the force law's trapezoid rule over its stance forces errs by ~1.4 % (it differs from its
    own value at samples every 0.01 by that much), the momentum route, which integrates the
    smooth momentum instead, by ~0.04 %; they agree within 0.5 %."""
    r = _treadmill(bodies.POINT_MASS.name)
    law, mom = equivalent_coefficients(r), momentum_coefficients(r)
    for k in ("damping", "mass"):
        assert abs(mom[k] - law[k]) < 0.02 * abs(law[k])
    sc = r.scenario.with_updates({"run.sample_interval": 0.01})
    fine = eng.simulate(sc)
    law_f, mom_f = equivalent_coefficients(fine), momentum_coefficients(fine)
    for k in ("damping", "mass"):
        assert abs(mom_f[k] - law_f[k]) < 5e-3 * abs(law_f[k])
        assert abs(mom[k] - mom_f[k]) < 1e-3 * abs(mom_f[k])  # converged at the default


def test_the_momentum_route_measures_the_point_mass_work_on_the_treadmill():
    """The work on the treadmill over the final window, int F Xdot dt, by the force law and by
    the momentum route (the one a body's work takes): the same integral as the damping's, so the
    same 2 % (the force law's trapezoid rule at samples every 0.1, see the test above)."""
    r = _treadmill(bodies.POINT_MASS.name)
    law = tr.surface_work(r)["work"]
    mom = tr._momentum_projections(r, r.t >= r.end_time - tr.STEADY_WINDOW - 1e-9)[0]
    assert law != 0.0 and abs(mom - law) < 0.02 * abs(law)


@pytest.mark.parametrize("body", ["legs", "pelvis"])
def test_a_body_result_refuses_the_point_mass_force_law(body):
    """A body's legs and trunk push the surface their own way, so the point mass's leg-force law
    at its centre of mass is refused (one line), and its work on a bridge (whose acceleration
    the result does not hold) too; on a treadmill its work and coefficients take its momentum."""
    r = eng.simulate(_bridge(body, duration=5.0))
    with pytest.raises(MjbridgeError, match="point mass's law"):
        forces.leg_force_rates(r)
    with pytest.raises(MjbridgeError, match="momentum on a treadmill"):
        tr.surface_work(r)

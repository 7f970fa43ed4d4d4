"""Many walkers' nominal gaits by continuation (mjbridge.mujoco.shooting.body_gaits).

Each gait found from a neighbouring walker's (Broyden's rule on its Jacobian) must be the gait
that damped Newton finds alone from the point-mass gait (body_gait), to within what the shooting
tolerance allows, and a walker with no gait must fail with Newton's own one-line error.

The bound. Both solutions x_o (Newton) and x_n (continuation) of the shooting equations
r(x) = 0 at one walker's (f, v) stop with max |r| at most SHOOTING_TOL. To first order
r(x_n) - r(x_o) = J (x_n - x_o), J the equations' Jacobian at x_o, so

    max |x_n - x_o| <= ||J^-1||_inf (max |r(x_n)| + max |r(x_o)|) <= 2 SHOOTING_TOL ||J^-1||_inf,

the neglected second-order term being |r''| |x_n - x_o|^2 / 2, about 1e3 * 1e-20 here (the
largest second derivative measured, legs' mid-stance speed, is about 1e3), far below the
residuals themselves. J is the central finite difference of the engine's step map at x_o.
"""

from __future__ import annotations

import numpy as np
import pytest

from mjbridge.cli import build_parser, scenario_from_args
from mjbridge.crowd import draw_walkers
from mjbridge.errors import MjbridgeError
from mjbridge.mujoco import shooting
from mjbridge.mujoco.shooting import SHOOTING_EPS, SHOOTING_TOL, body_gait, body_gaits


def _ramp_walkers(body: str, n: int) -> tuple[list[tuple[float, float]], float]:
    """The first ``n`` walkers drawn for Arup's ramp of issue 21 (``(f, v)`` each) and the
    timestep."""
    args = build_parser().parse_args(["simulate", "--engine", "mujoco", "--body", body,
                                      "--ramp", "20,10,150", "--duration", "1500"])
    sc = scenario_from_args(args)
    model, _ = draw_walkers(sc, sc.rng())
    walkers = [(float(g.step_frequency), float(g.speed)) for g in model.gaits[:n]]
    return walkers, sc.run.timestep


def _unknowns(g) -> np.ndarray:
    """The shooting unknowns of a gait: V_mid, I, and a swaying body's lateral and internal
    mid-stance state."""
    if not g.internal_names:
        return np.array([g.midstance_speed, g.push_off])
    return np.array([g.midstance_speed, g.push_off, g.midstance_x, g.midstance_xd,
                     *g.internal])


def _jacobian(body: str, f: float, v: float, h: float, x: np.ndarray) -> np.ndarray:
    residual = shooting._residual(body, f, v, h)
    jac = np.zeros((x.size, x.size))
    for i in range(x.size):
        dz = np.zeros(x.size)
        dz[i] = SHOOTING_EPS
        jac[:, i] = (residual(x + dz) - residual(x - dz)) / (2.0 * SHOOTING_EPS)
    return jac


def _check_against_newton(body: str, n: int) -> None:
    walkers, h = _ramp_walkers(body, n)
    found = body_gaits(body, tuple(walkers), h)
    for (f, v), new in zip(walkers, found, strict=True):
        old = body_gait(body, f, v, h)
        assert new.residual <= SHOOTING_TOL and old.residual <= SHOOTING_TOL
        x_o, x_n = _unknowns(old), _unknowns(new)
        # the continuation's gait is periodic: the step map from it returns to it
        r_n = shooting._residual(body, f, v, h)(x_n)
        assert np.abs(r_n).max() == pytest.approx(new.residual, rel=1e-6, abs=1e-14)
        inv = np.abs(np.linalg.inv(_jacobian(body, f, v, h, x_o))).sum(axis=1).max()
        bound = inv * (old.residual + new.residual)
        assert np.abs(x_n - x_o).max() <= bound, (f, np.abs(x_n - x_o).max(), bound)
        assert bound <= 2.0 * SHOOTING_TOL * inv
        # the same step, speed and point-mass guess; the orbit starts at the same state
        assert (new.step_length, new.point_mass_push_off) == (old.step_length,
                                                              old.point_mass_push_off)
        if old.orbit is not None:
            assert new.orbit.shape == old.orbit.shape


def test_pelvis_walkers_gaits_are_newtons_to_within_the_shooting_tolerance():
    _check_against_newton("pelvis", 4)


@pytest.mark.slow
@pytest.mark.parametrize("body", ["legs", "jointed"])
def test_each_bodys_walkers_gaits_are_newtons_to_within_the_shooting_tolerance(body):
    _check_against_newton(body, 8)


def test_a_walker_without_a_gait_fails_with_newtons_error_first_in_walker_order():
    """A legs walker at v = 0.69 (f = 0.6) falls in its open-loop step from every guess
    (Newton's error: the fall), also continued from its neighbour at v = 0.3; one at v = 0.698
    has no point-mass gait to start from. The walkers' first failing one (in their order, not
    the order they are solved in) gives the error, the one body_gait gives for it alone."""
    h = 0.01
    errors = {}
    for v in (0.69, 0.698):
        with pytest.raises(MjbridgeError) as alone:
            body_gait("legs", 0.6, v, h)
        errors[v] = str(alone.value)
        assert "\n" not in errors[v]
    with pytest.raises(MjbridgeError) as batch:
        body_gaits("legs", ((0.59, 0.3), (0.6, 0.69), (0.6, 0.3)), h)
    assert str(batch.value) == errors[0.69]
    for order in ((0.69, 0.698), (0.698, 0.69)):
        with pytest.raises(MjbridgeError) as batch:
            body_gaits("legs", tuple((0.6, v) for v in order), h)
        assert str(batch.value) == errors[order[0]]


@pytest.mark.slow
def test_a_jointed_walker_newton_cannot_start_is_continued_from_its_neighbours():
    """Walker 12 of the issue's ramp (f = 0.5507, the slowest of the first 20): Newton from the
    point-mass gait overshoots to where the push-off moves nothing (a zero Jacobian column)
    and stops with the one-line no-gait error; continued from the walkers drawn with it, the
    same equations are solved to the shooting tolerance, and the orbit is periodic."""
    walkers, h = _ramp_walkers("jointed", 20)
    f, v = walkers[12]
    with pytest.raises(MjbridgeError, match="singular shooting Jacobian"):
        body_gait("jointed", f, v, h)
    g = body_gaits("jointed", tuple(walkers), h)[12]
    assert g.residual <= SHOOTING_TOL
    r = shooting._residual("jointed", f, v, h)(_unknowns(g))
    assert np.abs(r).max() <= SHOOTING_TOL


@pytest.mark.slow
def test_a_middle_walker_newton_falls_from_is_solved_from_its_solved_neighbour():
    """The middle walker starts the continuation. At f = 0.59942 (the middle of the 40 jointed
    walkers of seed 1, drawn for Arup's ramp) Newton from the point-mass gait takes a step the
    biped falls in, so nothing is continued from it. It is then solved by Newton from its
    nearest solved neighbour's gait, to the shooting tolerance and periodic; so are the
    others."""
    h, f = 0.01, 0.5994202817564309
    with pytest.raises(MjbridgeError, match="fell"):
        body_gait("jointed", f, 0.3, h)
    walkers = ((0.59, 0.3), (f, 0.3), (0.605, 0.3))
    for (fw, v), g in zip(walkers, body_gaits("jointed", walkers, h), strict=True):
        assert g.residual <= SHOOTING_TOL
        r = shooting._residual("jointed", fw, v, h)(_unknowns(g))
        assert np.abs(r).max() <= SHOOTING_TOL

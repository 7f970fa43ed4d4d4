"""The damped Newton step (mjbridge.solvers.damped_step) that shooting and Floquet share.

Its function is evaluated at ``x + 2^-k dx`` for k = 0, 1, ... until it can be: the full step
first, each shortening exactly half the last, the function's own error at the shortest.
"""

import numpy as np
import pytest

from mjbridge.errors import MjbridgeError
from mjbridge.solvers import HALVINGS, damped_step


class Log:
    """``log x`` (a 1-vector), defined only for ``x > 0``; records where it was asked."""

    def __init__(self):
        self.asked = []

    def __call__(self, x):
        self.asked.append(float(x[0]))
        if not x[0] > 0.0:
            raise MjbridgeError(f"log of {x[0]:g}")
        return np.log(x)


def test_a_full_step_inside_the_domain_is_newtons_own():
    f = Log()
    x, r = damped_step(f, np.array([2.0]), np.array([-0.5]))
    assert f.asked == [1.5]
    assert x[0] == 1.5 and r[0] == np.log(1.5)


def test_a_step_leaving_the_domain_is_halved_until_it_stays_in():
    # from x = 1 the step -3 lands on -2, -1/2 on -0.5, -3/4 on 0.25 (the first x > 0)
    f = Log()
    x, r = damped_step(f, np.array([1.0]), np.array([-3.0]))
    assert f.asked == [-2.0, -0.5, 0.25]
    assert x[0] == 0.25 and r[0] == np.log(0.25)


def test_the_shortest_step_failing_raises_the_functions_own_error():
    # 2^-6 of -100 is -1.5625: from 1 every trial is at or below 0
    f = Log()
    with pytest.raises(MjbridgeError, match=r"log of -0\.5625"):
        damped_step(f, np.array([1.0]), np.array([-100.0]))
    assert f.asked == [1.0 - 100.0 * 0.5**k for k in range(HALVINGS + 1)]


def test_damped_newton_finds_the_root_plain_newton_steps_out_of_the_domain_from():
    """``log x = 0`` from x = 3: Newton's step ``x log x`` (3.30) lands at -0.30, outside the
    domain; halved once it lands at 1.35, and Newton converges quadratically to 1 from there."""
    f = Log()
    x = np.array([3.0])
    r = f(x)
    assert not x[0] - x[0] * r[0] > 0.0  # the plain step leaves the domain
    for _ in range(8):
        x, r = damped_step(f, x, -x * r)  # dx = -f / f' = -x log x
    assert x[0] == pytest.approx(1.0, abs=1e-15)
    assert f.asked[1:3] == [3.0 - 3.0 * np.log(3.0), 3.0 - 1.5 * np.log(3.0)]

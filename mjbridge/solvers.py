"""Numerical steps shared by the engines and the analyses (one implementation each).

:func:`damped_step` is the damped Newton step of both fixed-point searches of mjbridge: a body
model's nominal gait by shooting (:mod:`mjbridge.mujoco.shooting`) and a section map's fixed
point (:mod:`mjbridge.analysis.floquet`). It sits below the engines so that both may use it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from mjbridge.errors import MjbridgeError

HALVINGS = 6  # a damped Newton step is halved at most this often: the shortest is 1/64 of it


def damped_step(func: Callable[[np.ndarray], np.ndarray], x: np.ndarray, dx: np.ndarray,
                halvings: int = HALVINGS) -> tuple[np.ndarray, np.ndarray]:
    """``x + lam dx`` and ``func`` there, for the largest ``lam = 2^-k``, ``k = 0 .. halvings``,
    at which ``func`` can be evaluated.

    ``func`` raises :class:`~mjbridge.errors.MjbridgeError` where it cannot be evaluated: from
    a guess far from the solution a full Newton step can land on a state the biped cannot be
    put in or walk from (a fall within the step, a stance hip beyond its leg's reach). The step
    is then shortened along the same direction. The full step is tried first, so a search that
    never meets such a state is plain Newton. (Halving is exact in floating point: the step
    tried after ``k`` halvings is ``2^-k dx`` to the bit.)

    Returns:
        ``(x + lam dx, func(x + lam dx))``.

    Raises:
        MjbridgeError: ``func``'s own error at the shortest step, ``2^-halvings dx``.
    """
    for _ in range(halvings):
        trial = x + dx
        try:
            return trial, func(trial)
        except MjbridgeError:
            dx = 0.5 * dx
    trial = x + dx
    return trial, func(trial)

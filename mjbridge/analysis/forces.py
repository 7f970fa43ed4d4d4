"""Leg forces and the lateral force on the surface, evaluated on saved samples.

These evaluate the point-mass biped's force law at the saved states through the engine
interface (:meth:`mjbridge.core.Engine.leg_force_rates`: the analytic engine's compiled flow,
:func:`mjbridge.analytic.hybrid.flow`); nothing is integrated again.
"""

from __future__ import annotations

import numpy as np

from mjbridge.engines import get_engine
from mjbridge.errors import ResultError
from mjbridge.result import Result


def _no_span(result: Result) -> None:
    if result.modes is not None:
        raise ResultError("leg forces on a span's saved samples are not implemented (the deck "
                          "moves differently under each foot)")


def _point_mass(result: Result) -> None:
    body = result.scenario.run.body
    if body != "point-mass":
        raise ResultError(
            f"leg forces by the point mass's law do not apply to body {body!r}, whose legs and "
            "trunk push the surface their own way (its force on a treadmill: "
            "analysis.treadmill.momentum_coefficients; its joints' work: "
            "analysis.metabolic.joint_work)")


def leg_force_rates(result: Result) -> np.ndarray:
    """(S, P) leg force per unit mass per unit leg length, lambda [g / l0] at each sample (the
    point-mass biped's law; a body model's result is refused)."""
    _no_span(result)
    _point_mass(result)
    return get_engine("analytic").leg_force_rates(result)  # whichever engine ran it


def leg_vectors(result: Result) -> np.ndarray:
    """(S, P, 3) stance-leg vectors from foot (earth position) to body [l0]."""
    _no_span(result)
    rho = result.body[:, :, :3].copy()
    rho[:, :, 0] -= result.foot[:, :, 0] + result.bridge_x[:, None]
    rho[:, :, 1] -= result.foot[:, :, 1]
    return rho


def lateral_grf(result: Result) -> np.ndarray:
    """(S, P) lateral ground reaction force on each biped, m lambda rho_x [m_h g] (stance only;
    the step impulses are in the footstep table)."""
    return result.masses[None, :] * leg_force_rates(result) * leg_vectors(result)[:, :, 0]


def surface_force(result: Result) -> np.ndarray:
    """(S,) continuous lateral force of all legs on the surface, -sum m lambda rho_x [m_h g]."""
    return -lateral_grf(result).sum(axis=1)

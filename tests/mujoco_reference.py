"""Closed-form references for the MuJoCo engine's jumps, written on dense matrices.

The heel-strike map of :meth:`mjbridge.mujoco.jumps.Jumps.project` is the plastic impact
``dqdot = -M^-1 J^T (J M^-1 J^T)^-1 J qdot``; here J is each leg's length gradient taken from the
sites' own Jacobians (``mj_jacSite``: ``dL/dq = u . (J_hip - J_foot)``, u the unit vector foot to
hip), not from MuJoCo's tendon Jacobian, and M the dense mass matrix (columns ``mj_mulM e_i``).
"""

from __future__ import annotations

import mujoco
import numpy as np


def leg_rows(m: mujoco.MjModel, d: mujoco.MjData, cmj) -> np.ndarray:
    """(P, nv) length gradients of the legs of ``cmj`` (positions computed)."""
    rows = np.empty((cmj.hip_site.size, m.nv))
    jh, jf = np.empty((3, m.nv)), np.empty((3, m.nv))
    for j, (hip, foot) in enumerate(zip(cmj.hip_site, cmj.foot_site, strict=True)):
        mujoco.mj_jacSite(m, d, jh, None, int(hip))
        mujoco.mj_jacSite(m, d, jf, None, int(foot))
        u = d.site_xpos[hip] - d.site_xpos[foot]
        rows[j] = (u / np.linalg.norm(u)) @ (jh - jf)
    return rows


def projection(m: mujoco.MjModel, d: mujoco.MjData, cmj,
               extra: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The heel strike over all legs of ``cmj`` (and ``extra`` rows) from ``d``'s state.

    Returns:
        ``(qvel_after, impulse, rate_before)`` as :meth:`Jumps.project` gives them.
    """
    jac = leg_rows(m, d, cmj)
    k = jac.shape[0]
    if extra is not None:
        jac = np.vstack([jac, extra])
    mass = np.empty((m.nv, m.nv))
    for i, e in enumerate(np.eye(m.nv)):
        mujoco.mj_mulM(m, d, mass[i], e)  # (M is symmetric: column i is row i)
    minv_jt = np.linalg.solve(mass, jac.T)
    rate = jac @ d.qvel
    lam = np.linalg.solve(jac @ minv_jt, rate)
    return d.qvel - minv_jt @ lam, -lam[:k], rate[:k]

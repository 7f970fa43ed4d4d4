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


def gram_projection(jumps, tendons: np.ndarray,
                    extra: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The heel strike as one Gram solve over all rows (the engine's map before it was solved by
    blocks): the tendons' dense rows from MuJoCo's sparse Jacobian (``extra`` stacked under
    them), ``M^-1 J^T`` by ``mj_solveM``, ``(J M^-1 J^T) lam = J qdot`` by numpy, and
    ``qvel -= M^-1 J^T lam`` in place on ``jumps.qvel``. Returns ``(impulse, rate_before)`` of
    the tendons' rows, as :meth:`Jumps.project`."""
    m, d = jumps.model, jumps.data
    k = tendons.size
    jac = np.zeros((k, m.nv))
    for i, t in enumerate(tendons):
        a, n = int(m.ten_J_rowadr[t]), int(m.ten_J_rownnz[t])
        jac[i, m.ten_J_colind[a:a + n]] = d.ten_J[a:a + n]
    if extra is not None:
        jac = np.vstack([jac, extra])
    minv_jt = np.empty_like(jac)
    mujoco.mj_solveM(m, d, minv_jt, jac)
    rate = jac @ d.qvel
    lam = np.linalg.solve(jac @ minv_jt.T, rate)
    d.qvel[:] -= minv_jt.T @ lam
    return -lam[:k], rate[:k]


def use_gram_projection(monkeypatch) -> None:
    """Every projection of the MuJoCo engine (heel strikes, settling, samples, a span's ties)
    by :func:`gram_projection`: the compiled body state and samples off, so that they take the
    Python path, which projects through :meth:`Jumps.project`."""
    from mjbridge.mujoco import jumps

    def project(self, tendons, extra=None):
        return gram_projection(self, tendons, extra)

    def settle(self, tendons):
        mujoco.mj_fwdPosition(self.model, self.data)
        return gram_projection(self, tendons)

    def sampler(self, *args, **kwargs):
        return lambda: False

    monkeypatch.setattr(jumps.Jumps, "project", project)
    monkeypatch.setattr(jumps.Jumps, "settle", settle)
    monkeypatch.setattr(jumps.Jumps, "body_state", lambda self, *args: False)
    monkeypatch.setattr(jumps.Jumps, "sampler", sampler)

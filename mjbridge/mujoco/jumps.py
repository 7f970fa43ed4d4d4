"""Impulsive jumps of the MuJoCo engine, written on MuJoCo's own mass matrix and Jacobians.

Nothing here knows that a biped is a point mass: an impulse along a leg is a generalized impulse
``J^T p`` through the leg tendon's Jacobian ``J`` (the leg's length rate is ``J qdot``), and the
heel strike is the projection of the velocities onto the tangent space of the active leg
constraints in the metric of the mass matrix M:

    dqdot = -M^-1 J^T (J M^-1 J^T)^-1 J qdot,

which makes every active leg's length rate zero while changing the kinetic energy as little as
possible (the plastic-impact map). For point-mass bipeds on a bridge it is the map of MODEL.md,
Step cycle 2c; a richer body (more joints, an extended torso) uses the same code.

The Jacobian rows are read from MuJoCo's sparse tendon Jacobian (``ten_J`` with the model's
``ten_J_rownnz`` / ``ten_J_rowadr`` / ``ten_J_colind``), only for the tendons asked for. The
heel strike's Gram system is solved by blocks (:func:`_gather`, :func:`_solve_blocks`): M is
block-diagonal over MuJoCo's kinematic trees, every walker is a tree of its own and the rows of
different walkers meet only on the deck's dofs, so the solve is one small system per walker and
one of the deck's size (a Schur complement on the deck), linear in the number of legs where the
full Gram solve is cubic, and the same map (it differs from the full solve by rounding,
``tests/test_mujoco_engine.py``). ``M^-1 J^T`` comes from ``mj_solveM``; the push-offs' rows are
dense (:func:`_rows`, :func:`_push`: a few legs at a time). Each map has this one
implementation, in :class:`Jumps`; where MuJoCo's library is bound (:mod:`.native`) the
whole map is one compiled call, ``mj_solveM`` called by address.

A body model's further constraints (e.g. a leg link pinned at its foot,
:meth:`mjbridge.mujoco.bodies.BodyRuntime.extra_rows`) enter the same projection as extra
Jacobian rows (``extra`` of :meth:`Jumps.project`): they join their walker's block and their
rates are zeroed with the legs'.

Each function needs the position stage (``mj_fwdPosition``, or ``mj_forward``) to have run at the
current positions, so that the tendon Jacobians and the factorized mass matrix are current.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numba
import numpy as np

from mjbridge import core
from mjbridge.errors import MjbridgeError
from mjbridge.mujoco import kernels as kn
from mjbridge.mujoco import native

_jit = numba.njit(cache=True, fastmath=False)


@_jit
def _rows(ten_j, rownnz, rowadr, colind, tendons, out):
    """Dense rows (k, nv) of the tendons' Jacobian from MuJoCo's sparse storage."""
    out[:] = 0.0
    for i in range(tendons.shape[0]):
        t = tendons[i]
        for a in range(rowadr[t], rowadr[t] + rownnz[t]):
            out[i, colind[a]] = ten_j[a]


@_jit
def _push(jac, minv_jt, qvel, impulse, before, after):
    """Impulses ``J_i^T impulse_i`` applied one after another (in row order), qvel in place.

    ``before[i]`` / ``after[i]``: row i's length rate just before / after its own impulse.
    """
    k, nv = jac.shape
    for i in range(k):
        acc = 0.0
        for c in range(nv):
            acc += jac[i, c] * qvel[c]
        before[i] = acc
        for c in range(nv):
            qvel[c] += impulse[i] * minv_jt[i, c]
        acc = 0.0
        for c in range(nv):
            acc += jac[i, c] * qvel[c]
        after[i] = acc


# ---------------------------------------------------------------- the projection by blocks
# MuJoCo's mass matrix couples two dofs only inside one kinematic tree (a moving body welded to
# the world through bodies without dofs, and its descendants: :func:`_tree_roots`, MuJoCo's
# dof_treeid): M is block-diagonal over the trees. A crowd's trees are the deck's (the
# bridge's slide, a span's modes) and each walker's own (its root's slides and joints; a span's
# foot body on its slide), since the crowd's bodies hang under a static body of the world, not
# under the deck. A leg (or tie, or a body model's pin) row touches its walker's trees and the
# deck's. Rows that share a non-deck tree form one block b (a walker's rows); with J_b = [A_b,
# B_b] (its columns on the walker's and on the deck's dofs), M_b the walker's and M_s the deck's
# blocks of M:
#
#     J M^-1 J^T = D + B M_s^-1 B^T,   D = blockdiag_b(A_b M_b^-1 A_b^T),
#
# and the Gram solve G lam = r (r = J qdot) by the Woodbury identity is, on the deck's few dofs,
#
#     (M_s + B^T D^-1 B) mu = B^T D^-1 r,   lam = D^-1 (r - B mu),
#
# then dqdot = -M^-1 J^T lam blockwise (the walkers' dofs from M_b^-1 A_b^T, the deck's
# -M_s^-1 B^T lam). It is the same map as the full Gram solve (exact algebra; the two differ by
# rounding), at a cost linear in the rows (small solves per walker, one of the deck's size),
# where the full one is cubic. M^-1 A_b^T of every block is one mj_solveM call per row slot:
# rows of different blocks live on disjoint trees, so slot s carries row s of every block at
# once (and the deck's unit vectors, for M_s^-1).

# Layout of a structure table (Jumps.struct): nv, ntree, n_s, slots of the deck's unit
# vectors, then tree of each dof (nv), index of each dof among the deck's dofs or -1 (nv), the
# deck's dofs (n_s) and each one's slot (n_s).
ST_NV, ST_NTREE, ST_NS, ST_NSLOT = range(4)
ST_HEAD = 4


def structure(model: mujoco.MjModel, shared) -> np.ndarray:
    """The structure table of ``model`` whose dofs ``shared`` (the deck's) are the ones rows of
    different walkers have in common: the deck is every dof of their trees."""
    nv = model.nv
    roots, tree = np.unique(_tree_roots(model)[model.dof_bodyid], return_inverse=True)
    tree = tree.astype(np.int64).reshape(nv)
    shared = np.asarray(shared, dtype=np.int64).reshape(-1)
    deck_trees = np.unique(tree[shared]) if shared.size else np.zeros(0, dtype=np.int64)
    sdof = np.flatnonzero(np.isin(tree, deck_trees)).astype(np.int64)
    sidx = np.full(nv, -1, dtype=np.int64)
    sidx[sdof] = np.arange(sdof.size)
    sslot = np.zeros(sdof.size, dtype=np.int64)
    for t in deck_trees:  # each deck tree's unit vectors in slots 0, 1, ...
        members = np.flatnonzero(tree[sdof] == t)
        sslot[members] = np.arange(members.size)
    head = [nv, roots.size, sdof.size, int(sslot.max()) + 1 if sdof.size else 0]
    return np.concatenate([np.array(head, dtype=np.int64), tree, sidx, sdof, sslot])


def _tree_roots(model: mujoco.MjModel) -> np.ndarray:
    """(nbody,) each body's kinematic tree: its outermost ancestor that moves (the first body
    with dofs below a chain of bodies welded to the world); -1 for bodies welded to the world.
    M couples two dofs only if they are in one tree."""
    out = np.full(model.nbody, -1, dtype=np.int64)
    for b in range(1, model.nbody):  # (parents come before their children)
        parent = model.body_parentid[b]
        if out[parent] >= 0:
            out[b] = out[parent]
        elif model.body_dofnum[b] > 0:
            out[b] = b
    return out


@_jit
def _find(parent, i):
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


@_jit
def _gather(ten_j, rownnz, rowadr, colind, tendons, eptr, ecols, evals, st):
    """The rows (tendons' from MuJoCo's sparse Jacobian, then the extra rows ``eptr``,
    ``ecols``, ``evals``: :class:`Rows`) in one sparse table, their blocks and slots, and the
    right-hand sides X (slots, nv) of the one mj_solveM call: row s of every block on its own
    dofs, the deck's unit vectors."""
    nv, ntree, ns, nslot_s = st[ST_NV], st[ST_NTREE], st[ST_NS], st[ST_NSLOT]
    tree = st[ST_HEAD:ST_HEAD + nv]
    sidx = st[ST_HEAD + nv:ST_HEAD + 2 * nv]
    sdof = st[ST_HEAD + 2 * nv:ST_HEAD + 2 * nv + ns]
    sslot = st[ST_HEAD + 2 * nv + ns:ST_HEAD + 2 * nv + 2 * ns]
    k, e = tendons.shape[0], eptr.shape[0] - 1
    n = k + e
    ptr = np.empty(n + 1, dtype=np.int64)
    ptr[0] = 0
    for i in range(k):
        ptr[i + 1] = ptr[i] + rownnz[tendons[i]]
    for i in range(e):
        ptr[k + i + 1] = ptr[k + i] + eptr[i + 1] - eptr[i]
    cols = np.empty(ptr[n], dtype=np.int64)
    vals = np.empty(ptr[n])
    for i in range(k):
        t = tendons[i]
        a0 = rowadr[t]
        for a in range(rownnz[t]):
            cols[ptr[i] + a] = colind[a0 + a]
            vals[ptr[i] + a] = ten_j[a0 + a]
    for i in range(e):
        a = ptr[k + i]
        for q in range(eptr[i], eptr[i + 1]):
            cols[a] = ecols[q]
            vals[a] = evals[q]
            a += 1
    # blocks: rows joined through the walkers' (non-deck) trees they touch
    parent = np.arange(n)
    owner = np.full(ntree, -1, dtype=np.int64)
    for i in range(n):
        for a in range(ptr[i], ptr[i + 1]):
            c = cols[a]
            if sidx[c] >= 0:
                continue
            t = tree[c]
            if owner[t] < 0:
                owner[t] = i
            else:
                ra, rb = _find(parent, i), _find(parent, owner[t])
                if ra != rb:
                    parent[max(ra, rb)] = min(ra, rb)
    blk = np.full(n, -1, dtype=np.int64)
    slot = np.empty(n, dtype=np.int64)
    size = np.zeros(n, dtype=np.int64)
    nblk = 0
    for i in range(n):
        r = _find(parent, i)
        if blk[r] < 0:
            blk[r] = nblk
            nblk += 1
        b = blk[r]
        blk[i] = b
        slot[i] = size[b]
        size[b] += 1
    block_of_tree = np.full(ntree, -1, dtype=np.int64)
    for t in range(ntree):
        if owner[t] >= 0:
            block_of_tree[t] = blk[owner[t]]
    nslot = nslot_s
    for b in range(nblk):
        nslot = max(nslot, size[b])
    x = np.zeros((nslot, nv))
    for i in range(n):
        for a in range(ptr[i], ptr[i + 1]):
            c = cols[a]
            if sidx[c] < 0:
                x[slot[i], c] = vals[a]
    for s in range(ns):
        x[sslot[s], sdof[s]] = 1.0
    return ptr, cols, vals, blk, slot, size[:nblk].copy(), block_of_tree, x


@_jit
def _cholesky_solve(a, b, k, r, low, tmp, x):
    """``x[:k, :r] = a[:k, :k]^-1 b[:k, :r]`` for a small SPD ``a`` by Cholesky (its lower
    triangle read; ``low`` (>= k, >= k) and ``tmp`` (>= k) scratch). A non-positive pivot
    gives NaNs, which the caller checks."""
    for i in range(k):
        for j in range(i + 1):
            acc = a[i, j]
            for m in range(j):
                acc -= low[i, m] * low[j, m]
            if i == j:
                low[i, i] = np.sqrt(acc) if acc > 0.0 else np.nan
            else:
                low[i, j] = acc / low[j, j]
    for q in range(r):
        for i in range(k):
            acc = b[i, q]
            for m in range(i):
                acc -= low[i, m] * tmp[m]
            tmp[i] = acc / low[i, i]
        for i in range(k - 1, -1, -1):
            acc = tmp[i]
            for m in range(i + 1, k):
                acc -= low[m, i] * x[m, q]
            x[i, q] = acc / low[i, i]


@_jit
def _solve_blocks(ptr, cols, vals, blk, slot, size, block_of_tree, y, st, qvel, lam_out,
                  rate_out):
    """The projection by blocks (see above) from ``y`` = M^-1 X of :func:`_gather`: ``qvel``
    in place, ``lam_out`` = G^-1 J qvel and ``rate_out`` = J qvel (rows in :func:`_gather`'s
    order). False (qvel untouched) where a block's or the deck's system is not SPD."""
    nv, ns = st[ST_NV], st[ST_NS]
    tree = st[ST_HEAD:ST_HEAD + nv]
    sidx = st[ST_HEAD + nv:ST_HEAD + 2 * nv]
    sdof = st[ST_HEAD + 2 * nv:ST_HEAD + 2 * nv + ns]
    sslot = st[ST_HEAD + 2 * nv + ns:ST_HEAD + 2 * nv + 2 * ns]
    n = blk.shape[0]
    nblk = size.shape[0]
    rate = np.empty(n)
    bmat = np.zeros((n, ns))
    for i in range(n):
        acc = 0.0
        for a in range(ptr[i], ptr[i + 1]):
            c = cols[a]
            acc += vals[a] * qvel[c]
            if sidx[c] >= 0:
                bmat[i, sidx[c]] += vals[a]
        rate[i] = acc
    # rows by block (counting sort)
    start = np.zeros(nblk + 1, dtype=np.int64)
    for b in range(nblk):
        start[b + 1] = start[b] + size[b]
    rows = np.empty(n, dtype=np.int64)
    for i in range(n):
        rows[start[blk[i]] + slot[i]] = i
    z = np.empty((n, 1 + ns))
    smat = np.zeros((ns, ns))
    svec = np.zeros(ns)
    kmax = 0
    for b in range(nblk):
        kmax = max(kmax, size[b])
    kdim = max(kmax, ns)  # (scratch of the blocks' and the deck's solves)
    dmat, low, tmp = np.empty((kdim, kdim)), np.empty((kdim, kdim)), np.empty(kdim)
    rhs, zb = np.empty((kdim, max(1 + ns, kdim))), np.empty((kdim, max(1 + ns, kdim)))
    for b in range(nblk):
        kb = size[b]
        for p in range(kb):
            i = rows[start[b] + p]
            for q in range(kb):
                sq = slot[rows[start[b] + q]]
                acc = 0.0
                for a in range(ptr[i], ptr[i + 1]):
                    c = cols[a]
                    if sidx[c] < 0:
                        acc += vals[a] * y[sq, c]
                dmat[p, q] = acc
            rhs[p, 0] = rate[i]
            for s in range(ns):
                rhs[p, 1 + s] = bmat[i, s]
        _cholesky_solve(dmat, rhs, kb, 1 + ns, low, tmp, zb)
        for p in range(kb):
            i = rows[start[b] + p]
            for q in range(1 + ns):
                if not np.isfinite(zb[p, q]):
                    return False
                z[i, q] = zb[p, q]
            for s1 in range(ns):
                svec[s1] += bmat[i, s1] * zb[p, 0]
                for s2 in range(ns):
                    smat[s1, s2] += bmat[i, s1] * zb[p, 1 + s2]
    mu = np.zeros(ns)
    w = np.zeros((ns, ns))  # M_s^-1, from the deck's unit vectors
    if ns > 0:
        for s1 in range(ns):
            for s2 in range(ns):
                if tree[sdof[s1]] == tree[sdof[s2]]:
                    w[s1, s2] = y[sslot[s2], sdof[s1]]
        _cholesky_solve(w, np.eye(ns), ns, ns, low, tmp, zb)  # M_s = W^-1
        for s1 in range(ns):
            for s2 in range(ns):
                smat[s1, s2] += zb[s1, s2]
        _cholesky_solve(smat, svec.reshape(ns, 1), ns, 1, low, tmp, zb)
        for s in range(ns):
            if not np.isfinite(zb[s, 0]):
                return False
            mu[s] = zb[s, 0]
    lam = np.empty(n)
    for i in range(n):
        acc = z[i, 0]
        for s in range(ns):
            acc -= z[i, 1 + s] * mu[s]
        lam[i] = acc
    # dqdot = -M^-1 J^T lam: each walker's dofs from its block's slots, the deck's -W B^T lam
    for c in range(nv):
        if sidx[c] >= 0:
            continue
        b = block_of_tree[tree[c]]
        if b < 0:
            continue
        acc = 0.0
        for p in range(size[b]):
            i = rows[start[b] + p]
            acc += lam[i] * y[slot[i], c]
        qvel[c] -= acc
    if ns > 0:
        btl = np.zeros(ns)
        for i in range(n):
            for s in range(ns):
                btl[s] += bmat[i, s] * lam[i]
        for s1 in range(ns):
            acc = 0.0
            for s2 in range(ns):
                acc += w[s1, s2] * btl[s2]
            qvel[sdof[s1]] -= acc
    for i in range(n):
        lam_out[i] = lam[i]
        rate_out[i] = rate[i]
    return True


@_jit
def _native_block_project(fns, ptrs, ten_j, rownnz, rowadr, colind, tendons, eptr, ecols,
                          evals, st, qvel, lam, rate):
    """The projection by blocks over ``tendons`` and the extra rows (:class:`Rows`' arrays),
    ``mj_solveM`` called by address (one compiled call)."""
    ptr, cols, vals, blk, slot, size, block_of_tree, x = _gather(ten_j, rownnz, rowadr, colind,
                                                                tendons, eptr, ecols, evals, st)
    y = np.empty_like(x)
    if x.shape[0] > 0:
        native.call_solvem(fns[native.F_SOLVEM], ptrs[native.P_MODEL], ptrs[native.P_DATA],
                           y.ctypes.data, x.ctypes.data, x.shape[0])
    return _solve_blocks(ptr, cols, vals, blk, slot, size, block_of_tree, y, st, qvel, lam,
                         rate)


@_jit
def _native_rows(fns, ptrs, ten_j, rownnz, rowadr, colind, tendons, jac, minv_jt):
    """The tendons' dense Jacobian rows and ``M^-1 J^T`` (``mj_solveM`` called by address)."""
    _rows(ten_j, rownnz, rowadr, colind, tendons, jac)
    native.call_solvem(fns[native.F_SOLVEM], ptrs[native.P_MODEL], ptrs[native.P_DATA],
                       minv_jt.ctypes.data, jac.ctypes.data, jac.shape[0])


@_jit
def _native_settle(fns, ptrs, ten_j, rownnz, rowadr, colind, tendons, st, qvel, lam, rate):
    """``mj_fwdPosition``, then :func:`_native_block_project` on the legs alone (one compiled
    call)."""
    native.call_md(fns[native.F_FWDPOSITION], ptrs[native.P_MODEL], ptrs[native.P_DATA])
    return _native_block_project(fns, ptrs, ten_j, rownnz, rowadr, colind, tendons,
                                 np.zeros(1, dtype=np.int64), np.empty(0, dtype=np.int64),
                                 np.empty(0), st, qvel, lam, rate)


@_jit
def _native_push(fns, ptrs, ten_j, rownnz, rowadr, colind, tendons, qvel, jac, minv_jt,
                 impulse, before, after):
    """:func:`_push` on the rows of :func:`_native_rows` (one compiled call)."""
    k = tendons.shape[0]
    _native_rows(fns, ptrs, ten_j, rownnz, rowadr, colind, tendons, jac[:k], minv_jt[:k])
    _push(jac[:k], minv_jt[:k], qvel, impulse, before, after)


@_jit
def _native_body_state(fns, ptrs, ten_j, rownnz, rowadr, colind, tendons, qvel, st, lam, rate,
                       qvel_save, subtree_com, subtree_linvel, root_body, qpos, surf_qpos,
                       surf_dof, y):
    """:meth:`mjbridge.mujoco.engine.Crowd.body_state` (``restore=False``), compiled.

    ``mj_fwdPosition``, the velocities projected onto the legs (:func:`_native_block_project`),
    the velocity kinematics on them, each root's subtree centre of mass and its velocity into
    ``y`` ``(2 + 6P,)``, and ``qvel`` restored. False (qvel restored, y incomplete) where a
    block's system is not SPD: the caller then takes the Python path.
    """
    m, d = ptrs[native.P_MODEL], ptrs[native.P_DATA]
    native.call_md(fns[native.F_FWDPOSITION], m, d)
    for i in range(qvel.shape[0]):
        qvel_save[i] = qvel[i]
    if not _native_block_project(fns, ptrs, ten_j, rownnz, rowadr, colind, tendons,
                                 np.zeros(1, dtype=np.int64), np.empty(0, dtype=np.int64),
                                 np.empty(0), st, qvel, lam, rate):
        return False
    native.call_md(fns[native.F_COMVEL], m, d)
    native.call_md(fns[native.F_SUBTREEVEL], m, d)
    if surf_qpos >= 0:
        y[0], y[1] = qpos[surf_qpos], qvel[surf_dof]
    else:
        y[0], y[1] = 0.0, 0.0
    for j in range(root_body.shape[0]):
        b = root_body[j]
        for c in range(3):
            y[2 + 6 * j + c] = subtree_com[b, c]
            y[5 + 6 * j + c] = subtree_linvel[b, c]
    for i in range(qvel.shape[0]):
        qvel[i] = qvel_save[i]
    return True


@_jit
def _leg_direction_x(site_xpos, hip, foot):
    """Lateral component of the unit leg vector from the site ``foot`` to the site ``hip``."""
    dx = site_xpos[hip, 0] - site_xpos[foot, 0]
    dy = site_xpos[hip, 1] - site_xpos[foot, 1]
    dz = site_xpos[hip, 2] - site_xpos[foot, 2]
    return dx / np.sqrt(dx * dx + dy * dy + dz * dz)


@_jit
def heel_feet(fns, ptrs, ten_j, rownnz, rowadr, colind, qvel, jac, minv_jt, group, leg_tendon,
              plan, mass, extra, foot, site_pos, foot_site, hip_site, site_xpos, ten_length,
              tendon_length0, held, t, records):
    """Parts a and b of :meth:`mjbridge.mujoco.engine.Crowd.heel_strike`, compiled, for a
    crowd without body-model hooks: the push-offs along the old legs (one after another, as
    :meth:`Jumps.push`), their footstep columns, the planned feet made the stance feet (foot
    sites moved), ``mj_fwdPosition`` and each new leg held at its length. Returns the longest
    new leg [l0]."""
    k = group.shape[0]
    legs = np.empty(k, dtype=np.int64)
    push = np.empty(k)
    impulse = np.empty(k)
    before, after = np.empty(k), np.empty(k)
    for g in range(k):
        j = group[g]
        legs[g] = leg_tendon[j]
        push[g] = plan[j, 2]
        impulse[g] = mass[j] * push[g]
    _native_push(fns, ptrs, ten_j, rownnz, rowadr, colind, legs, qvel, jac, minv_jt, impulse,
                 before, after)
    for g in range(k):
        j = group[g]
        records[g, core.F_TIME] = t
        records[g, core.F_BIPED] = j
        records[g, core.F_PUSH] = push[g]
        records[g, core.F_PUSH_WORK] = push[g] * 0.5 * (before[g] + after[g])
        records[g, core.F_PUSH_LATERAL] = -mass[j] * push[g] * _leg_direction_x(
            site_xpos, hip_site[j], foot_site[j])
        records[g, core.F_EXTRA_POS], records[g, core.F_EXTRA_NEG] = extra[j, 0], extra[j, 1]
        extra[j, 0], extra[j, 1] = 0.0, 0.0
    for g in range(k):
        j = group[g]
        fx, fy = plan[j, 0], plan[j, 1]
        foot[j, 0], foot[j, 1] = fx, fy
        s = foot_site[j]
        site_pos[s, 0], site_pos[s, 1], site_pos[s, 2] = fx, fy, 0.0
        records[g, core.F_FOOT_X], records[g, core.F_FOOT_Y] = fx, fy
    native.call_md(fns[native.F_FWDPOSITION], ptrs[native.P_MODEL], ptrs[native.P_DATA])
    longest = -np.inf
    for g in range(k):
        length = ten_length[legs[g]]
        held[group[g]] = length - tendon_length0[legs[g]]
        longest = max(longest, length)
    return longest


@_jit
def heel_records(group, owner, impulse, rate, mass, hip_site, foot_site, site_xpos, extra,
                 records, armed, t_hs, t):
    """Part c's bookkeeping of :meth:`mjbridge.mujoco.engine.Crowd.heel_strike`, compiled: each
    leg's projection impulse per unit mass and work (``impulse`` and ``rate`` of the legs of
    ``owner``), into the stepping bipeds' footstep columns or the others' extra work; the
    stepping bipeds' step starts."""
    for i in range(owner.shape[0]):
        j = owner[i]
        per_mass = impulse[i] / mass[j]
        work = 0.5 * per_mass * rate[i]
        g = -1
        for q in range(group.shape[0]):
            if group[q] == j:
                g = q
                break
        if g >= 0:
            records[g, core.F_HEEL] = per_mass
            records[g, core.F_HEEL_WORK] = work
            records[g, core.F_HEEL_LATERAL] = -impulse[i] * _leg_direction_x(
                site_xpos, hip_site[j], foot_site[j])
        elif work > 0.0:
            extra[j, 0] += work
        else:
            extra[j, 1] += work
    for q in range(group.shape[0]):
        armed[group[q]] = 0
        t_hs[group[q]] = t


# Slots of a Sampler's address table: the arrays of _native_body_state, then the recorder's
# sample arrays and counters, then the crowd's feet, scanner table (plans) and armed flags.
(SA_FNS, SA_PTRS, SA_TEN_J, SA_ROWNNZ, SA_ROWADR, SA_COLIND, SA_TENDONS, SA_QVEL, SA_STRUCT,
 SA_LAM, SA_RATE, SA_QVEL_SAVE, SA_SUBTREE_COM, SA_SUBTREE_LINVEL, SA_ROOT, SA_QPOS, SA_REC_T,
 SA_REC_Y, SA_REC_FOOT, SA_REC_PLAN, SA_REC_ARMED, SA_CTR, SA_FOOT, SA_BIPED,
 SA_ARMED) = range(25)
# Slots of its sizes table.
(SZ_NV, SZ_NQ, SZ_NBODY, SZ_NTENDON, SZ_NTEN_J, SZ_NCOLIND, SZ_K, SZ_P, SZ_NSAMPLE, SZ_NY,
 SZ_NCTR, SZ_NB_COLS, SZ_PLAN_COL, SZ_CT_SAMPLE, SZ_SURF_QPOS, SZ_SURF_DOF,
 SZ_NSTRUCT) = range(17)


@_jit
def _f(tab, i, n, m):
    return numba.carray(kn._as_pointer(tab[i]), (n, m))


@_jit
def _i(tab, i, n):
    return numba.carray(native.as_i64_pointer(tab[i]), (n,))


@_jit
def sample(tab, sz, dt):
    """One sample of the run's recorder (``Runner.record_sample``), compiled: the time, the
    body state (:func:`_native_body_state`), feet, plans and armed flags. False where not done
    (the recorder is full, or a block's system is not SPD: the caller takes the Python path)."""
    ctr = _i(tab, SA_CTR, sz[SZ_NCTR])
    k = ctr[sz[SZ_CT_SAMPLE]]
    if k >= sz[SZ_NSAMPLE]:
        return False
    nv, nb, nt, p = sz[SZ_NV], sz[SZ_NBODY], sz[SZ_NTENDON], sz[SZ_P]
    y = _f(tab, SA_REC_Y, sz[SZ_NSAMPLE], sz[SZ_NY])[k]
    if not _native_body_state(
            _i(tab, SA_FNS, native.NFNS), _i(tab, SA_PTRS, native.NPTRS),
            _f(tab, SA_TEN_J, sz[SZ_NTEN_J], 1)[:, 0], _i(tab, SA_ROWNNZ, nt),
            _i(tab, SA_ROWADR, nt), _i(tab, SA_COLIND, sz[SZ_NCOLIND]),
            _i(tab, SA_TENDONS, sz[SZ_K]), _f(tab, SA_QVEL, nv, 1)[:, 0],
            _i(tab, SA_STRUCT, sz[SZ_NSTRUCT]), _f(tab, SA_LAM, sz[SZ_K], 1)[:, 0],
            _f(tab, SA_RATE, sz[SZ_K], 1)[:, 0],
            _f(tab, SA_QVEL_SAVE, nv, 1)[:, 0], _f(tab, SA_SUBTREE_COM, nb, 3),
            _f(tab, SA_SUBTREE_LINVEL, nb, 3), _i(tab, SA_ROOT, p),
            _f(tab, SA_QPOS, sz[SZ_NQ], 1)[:, 0], sz[SZ_SURF_QPOS], sz[SZ_SURF_DOF], y):
        return False
    _f(tab, SA_REC_T, sz[SZ_NSAMPLE], 1)[k, 0] = k * dt
    foot = _f(tab, SA_FOOT, p, 2)
    biped = _f(tab, SA_BIPED, p, sz[SZ_NB_COLS])
    armed = _i(tab, SA_ARMED, p)
    rec_foot = _f(tab, SA_REC_FOOT, sz[SZ_NSAMPLE] * p, 2)
    rec_plan = _f(tab, SA_REC_PLAN, sz[SZ_NSAMPLE] * p, 2)
    rec_armed = _i(tab, SA_REC_ARMED, sz[SZ_NSAMPLE] * p)
    col = sz[SZ_PLAN_COL]
    for j in range(p):
        rec_foot[k * p + j, 0], rec_foot[k * p + j, 1] = foot[j, 0], foot[j, 1]
        rec_plan[k * p + j, 0], rec_plan[k * p + j, 1] = biped[j, col], biped[j, col + 1]
        rec_armed[k * p + j] = armed[j]
    ctr[sz[SZ_CT_SAMPLE]] = k + 1
    return True


@dataclass(frozen=True)
class Rows:
    """Sparse constraint rows (e, nv), row by row: row i's nonzero columns
    ``cols[ptr[i]:ptr[i + 1]]`` (ascending) and values ``vals[...]``; exact zeros are not
    stored, so the projection reads the same table as from the dense rows. A body model's
    extra rows (:meth:`mjbridge.mujoco.bodies.BodyRuntime.extra_rows`) come so: each row has
    O(1) entries, where a dense one has nv."""

    ptr: np.ndarray  # (e + 1,) int64
    cols: np.ndarray  # (nnz,) int64
    vals: np.ndarray  # (nnz,) float64
    nv: int

    @classmethod
    def empty(cls, nv: int) -> Rows:
        return cls(np.zeros(1, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0), nv)

    @classmethod
    def of(cls, rows, nv: int) -> Rows:
        """``rows`` as :class:`Rows` (a dense (e, nv) array's nonzeros, row by row)."""
        if isinstance(rows, Rows):
            return rows
        dense = np.asarray(rows, dtype=float).reshape(-1, nv)
        r, c = np.nonzero(dense)
        ptr = np.zeros(dense.shape[0] + 1, dtype=np.int64)
        np.cumsum(np.bincount(r, minlength=dense.shape[0]), out=ptr[1:])
        return cls(ptr, c.astype(np.int64), np.ascontiguousarray(dense[r, c]), nv)

    @property
    def shape(self) -> tuple[int, int]:
        return (self.ptr.size - 1, self.nv)

    def dense(self) -> np.ndarray:
        out = np.zeros(self.shape)
        out[np.repeat(np.arange(self.shape[0]), np.diff(self.ptr)), self.cols] = self.vals
        return out

    def __array__(self, dtype=None, copy=None):
        return self.dense() if dtype is None else self.dense().astype(dtype)

    def __matmul__(self, x: np.ndarray) -> np.ndarray:
        """The rows times a vector ``x`` (nv,): (e,)."""
        e = self.shape[0]
        row = np.repeat(np.arange(e), np.diff(self.ptr))
        return np.bincount(row, weights=self.vals * np.asarray(x)[self.cols], minlength=e)


class Jumps:
    """The push-off and heel-strike maps on one MjModel / MjData.

    The Jacobian's sparse structure (fixed by the model) and the data's arrays (fixed for the
    data's lifetime) are looked up once: the engine calls these several times per event.

    Args:
        model, data: the compiled crowd and its data.
        lib: the bound library (:func:`.native.bind`; None: ``mj_solveM`` through the bindings).
        shared: the dofs that rows of different walkers have in common (the deck's: a bridge's
            slide, a span's modes); every projection is solved through them
            (:func:`_solve_blocks`). Any set is exact; the cost is linear in the rows where
            it holds the deck's trees and nothing else.
        body: the body model's name (:mod:`.bodies`), which a singular projection's error
            names.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData,
                 lib: native.Library | None = None, shared=(), *, body: str):
        self.model, self.data = model, data
        self.body = body  # the body model's name, for errors
        self.nv = model.nv
        self.qvel = data.qvel
        self.ten_j = data.ten_J
        self.rownnz = model.ten_J_rownnz.astype(np.int64)
        self.rowadr = model.ten_J_rowadr.astype(np.int64)
        self.colind = model.ten_J_colind.astype(np.int64)
        self.jac = np.zeros((model.ntendon, self.nv))
        self.minv_jt = np.zeros((model.ntendon, self.nv))
        self.struct = structure(model, shared)
        self._no_extra = Rows.empty(self.nv)
        self.native = lib is not None
        self.ptrs = np.zeros(native.NPTRS, dtype=np.int64)
        self.ptrs[native.P_MODEL], self.ptrs[native.P_DATA] = model._address, data._address
        self.fns = lib.fns if lib is not None else np.zeros(native.NFNS, dtype=np.int64)
        self._subtree_com, self._subtree_linvel = data.subtree_com, data.subtree_linvel
        self._qpos = data.qpos

    def _rows(self, tendons: np.ndarray,
              extra: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(J, M^-1 J^T)``: the tendons' rows (and ``extra`` stacked under them)."""
        k = tendons.size
        if extra is None:
            jac = self.jac[:k]
            _rows(self.ten_j, self.rownnz, self.rowadr, self.colind, tendons, jac)
        else:
            jac = np.empty((k + extra.shape[0], self.nv))
            _rows(self.ten_j, self.rownnz, self.rowadr, self.colind, tendons, jac[:k])
            jac[k:] = extra
        minv_jt = np.empty_like(jac)
        mujoco.mj_solveM(self.model, self.data, minv_jt, jac)
        return jac, minv_jt

    def push(self, tendons: np.ndarray, impulses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Generalized impulses ``J_i^T impulse_i`` along leg tendons, one after another.

        The leg pushes its two ends apart: the body gets the impulse along the leg and the
        surface the reaction (a bridge moves, a treadmill or the ground does not).

        Args:
            tendons: (k,) int64 tendon ids; impulses: (k,) magnitudes [m_h sqrt(g l0)],
                positive lengthening. ``data.qvel`` is updated in place.

        Returns:
            ``(before, after)``: (k,) each leg's length rate just before and after its own
            impulse [sqrt(g l0)].
        """
        before, after = np.empty(tendons.size), np.empty(tendons.size)
        impulses = np.ascontiguousarray(impulses, dtype=np.float64)
        if self.native:
            _native_push(self.fns, self.ptrs, self.ten_j, self.rownnz, self.rowadr, self.colind,
                         tendons, self.qvel, self.jac, self.minv_jt, impulses, before, after)
        else:
            jac, minv_jt = self._rows(tendons)
            _push(jac, minv_jt, self.qvel, impulses, before, after)
        return before, after

    def body_state(self, tendons: np.ndarray, qvel_save: np.ndarray, root_body: np.ndarray,
                   surf_qpos: int, surf_dof: int, y: np.ndarray) -> bool:
        """:func:`_native_body_state` (only where ``self.native``): False where not done."""
        k = tendons.size
        return _native_body_state(self.fns, self.ptrs, self.ten_j, self.rownnz, self.rowadr,
                                  self.colind, tendons, self.qvel, self.struct,
                                  np.empty(k), np.empty(k), qvel_save, self._subtree_com,
                                  self._subtree_linvel, root_body, self._qpos, surf_qpos,
                                  surf_dof, y)

    def sampler(self, tendons: np.ndarray, qvel_save: np.ndarray, root_body: np.ndarray,
                surf_qpos: int, surf_dof: int, rec, ct_sample: int, foot: np.ndarray,
                biped: np.ndarray, plan_col: int, armed: np.ndarray):
        """A compiled :func:`sample` of the recorder ``rec`` (``core.Recorder``) for a
        crowd whose active legs are always ``tendons`` (only where ``self.native``): a callable
        returning False where the caller must record the sample itself."""
        arrays = [self.fns, self.ptrs, self.ten_j, self.rownnz, self.rowadr, self.colind,
                  np.ascontiguousarray(tendons, dtype=np.int64), self.qvel, self.struct,
                  np.empty(tendons.size), np.empty(tendons.size), qvel_save,
                  self._subtree_com, self._subtree_linvel,
                  np.ascontiguousarray(root_body, dtype=np.int64), self._qpos, rec.t, rec.y,
                  rec.foot, rec.plan, rec.armed, rec.ctr, foot, biped, armed]
        for a in arrays:
            if a.dtype not in (np.float64, np.int64) or not a.flags.c_contiguous:
                raise TypeError("sampler arrays must be contiguous float64 / int64")
        tab = np.array([a.ctypes.data for a in arrays], dtype=np.int64)
        sz = np.array([self.nv, self._qpos.size, self._subtree_com.shape[0], self.rownnz.size,
                       self.ten_j.size, self.colind.size, tendons.size, foot.shape[0],
                       rec.t.shape[0], rec.y.shape[1], rec.ctr.size, biped.shape[1], plan_col,
                       ct_sample, surf_qpos, surf_dof, self.struct.size], dtype=np.int64)
        dt = float(rec.sample_dt)

        def call() -> bool:
            return sample(tab, sz, dt)

        call.keep = arrays  # (the addressed arrays stay alive with it)
        return call

    def project(self, tendons: np.ndarray,
                extra: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Heel strike: zero every given leg's length rate by impulses along the legs.

        ``dqdot = -M^-1 J^T (J M^-1 J^T)^-1 J qdot`` over the rows of ``tendons`` and ``extra``
        (positions computed; ``data.qvel`` is updated in place), solved by blocks through the
        deck's dofs (:func:`_solve_blocks`).

        Args:
            tendons: (k,) int64 tendon ids of the active legs.
            extra: optional (e, nv) Jacobian rows of a body model's further active constraints
                (e.g. a leg link pinned at its foot), whose rates are zeroed too: sparse
                (:class:`Rows`, what the body models give) or a dense array.

        Returns:
            ``(impulse, rate_before)``: (k,) impulse along each leg [m_h sqrt(g l0)] (positive
            pushes) and (k,) each leg's length rate before the jump [sqrt(g l0)].
        """
        k = tendons.size
        extra = self._no_extra if extra is None else Rows.of(extra, self.nv)
        n = k + extra.shape[0]
        lam, rate = np.empty(n), np.empty(n)
        if self.native:
            done = _native_block_project(self.fns, self.ptrs, self.ten_j, self.rownnz,
                                         self.rowadr, self.colind, tendons, extra.ptr,
                                         extra.cols, extra.vals, self.struct, self.qvel, lam,
                                         rate)
        else:
            ptr, cols, vals, blk, slot, size, block_of_tree, x = _gather(
                self.ten_j, self.rownnz, self.rowadr, self.colind, tendons, extra.ptr,
                extra.cols, extra.vals, self.struct)
            y = np.empty_like(x)
            if x.shape[0]:
                mujoco.mj_solveM(self.model, self.data, y, x)
            done = _solve_blocks(ptr, cols, vals, blk, slot, size, block_of_tree, y,
                                 self.struct, self.qvel, lam, rate)
        if done:
            return -lam[:k], rate[:k]
        return self._dependent(tendons, extra.dense(), k)

    def settle(self, tendons: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``mj_fwdPosition``, then :meth:`project` onto the legs ``tendons`` (one compiled call
        where the library is bound)."""
        if not self.native:
            mujoco.mj_fwdPosition(self.model, self.data)
            return self.project(tendons)
        k = tendons.size
        lam, rate = np.empty(k), np.empty(k)
        if _native_settle(self.fns, self.ptrs, self.ten_j, self.rownnz, self.rowadr, self.colind,
                          tendons, self.struct, self.qvel, lam, rate):
            return -lam, rate
        return self._dependent(tendons, self._no_extra.dense(), k)

    def _dependent(self, tendons: np.ndarray, extra: np.ndarray,
                   k: int) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`project` where a block's system is not SPD (dependent rows): the whole Gram
        matrix by numpy's solve, which raises on a singular one."""
        jac, minv_jt = self._rows(tendons, extra if extra.shape[0] else None)
        rate = jac @ self.qvel
        gram = jac @ minv_jt.T
        try:
            lam = np.linalg.solve(gram, rate)
        except np.linalg.LinAlgError as exc:
            raise MjbridgeError(self._singular(tendons, jac, gram, exc)) from None
        self.qvel -= minv_jt.T @ lam
        return -lam[:k], rate[:k]

    def _singular(self, tendons: np.ndarray, jac: np.ndarray, gram: np.ndarray,
                  exc: np.linalg.LinAlgError) -> str:
        """The error of a projection whose Gram matrix ``gram`` numpy found singular: the body,
        the time, and the rows a null vector of ``gram`` combines (the rows that are
        linearly dependent), each a leg tendon by name or an extra row by the kinematic trees
        it moves (their root bodies' names)."""
        m = self.model
        null = np.abs(np.linalg.eigh(gram)[1][:, 0])  # eigenvector of the smallest eigenvalue
        names = []
        for i in np.flatnonzero(null > 1e-6 * null.max()):
            if i < tendons.size:
                names.append(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_TENDON, int(tendons[i])))
                continue
            roots = np.unique(m.body_rootid[m.dof_bodyid[np.flatnonzero(jac[i])]])
            trees = ", ".join(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(b))
                              for b in roots)
            names.append(f"extra row {i - tendons.size} "
                         f"({'moving ' + trees if trees else 'a zero row'})")
        return (f"the {self.body} body on the mujoco engine at t = {self.data.time:.6g}: the "
                f"heel-strike projection's matrix J M^-1 J^T over {gram.shape[0]} constraint "
                f"rows is singular (numpy: {exc}); linearly dependent rows: "
                f"{'; '.join(names)}")

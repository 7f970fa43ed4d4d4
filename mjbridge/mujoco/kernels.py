"""Compiled per-step work of the MuJoCo engine: body motion, leg bias, guards and their rates.

After every MuJoCo step the engine runs ``mj_kinematics``, ``mj_comPos`` and ``mj_comVel`` (a
few microseconds: no mass matrix, no constraints) and hands MuJoCo's arrays to :func:`scan`,
which computes, with nothing assumed about the bodies beyond MuJoCo's kinematic tree,

* each biped's centre of mass (``com_weight @ xipos``) and its velocity (the mass-weighted
  velocities of the subtree's body centres of mass, from ``cvel``);
* the velocity and the velocity-product ("bias") acceleration of every leg end site, from ``cvel``
  and ``cdof_dot``: a point p on body b moves with ``v = v_b + w_b x r`` and, at ``qacc = 0``,
  accelerates with ``a = a_b + alpha_b x r + w_b x v`` (r = p - the com-based origin, ``(alpha_b,
  a_b)`` the sum of ``cdof_dot qvel`` down the tree; MuJoCo's ``mj_objectAcceleration``);
* each leg's velocity-product term ``c = qdot^T (dJ/dq) qdot`` of its length (a straight tendon
  between two sites: ``c = u . (a_hip - a_foot) + |v_rel|^2 - (u . v_rel)^2) / L``), which
  :mod:`mjbridge.mujoco.constraint` describes and the engine compensates;
* the deck where each planned foot lands (:func:`deck_at_plans`: the surface joint, or on a
  span sum_k phi_k(u) q_k at the plan's span position u), from which the geometric step guard
  measures the planned foot;
* every biped's step guard (by kind), height guard and biped 0's section guard, with their time
  derivatives, so that an event is located from a cubic Hermite interpolant of the guard between
  the step ends and Newton steps on re-stepped states;
* whether any guard crossed during the step, a leg force fell below the screen or a stance
  stalled; on a quiet step it also writes the leg equalities' compensated targets for the next
  step, so that such a step costs one Python call here.
"""

from __future__ import annotations

import mujoco
import numba
import numpy as np
from numba import types
from numba.extending import intrinsic

from mjbridge.core import GK_FORWARD, GK_GEOM, GK_HEIGHT, GK_MID, GK_SECTION

_jit = numba.njit(cache=True, fastmath=False)

# Guard kinds (what an event's guard measures): mid-stance, the step ends (geometric, duration,
# forward position), falls (height, leg tension) and the Poincare section.
# Each kind's direction: +1 where its event is the guard rising through zero, -1 falling.
DIRECTION = np.array([1.0, -1.0, 1.0, 1.0, -1.0, -1.0, 1.0])
CNSTR_EQUALITY = int(mujoco.mjtConstraint.mjCNSTR_EQUALITY)

# scan modes
MODE_STEP = 0  # after a step: crossings against the step start, commit when quiet
MODE_PREPARE = 1  # at a (new) step start: values become the step-start values, targets written
MODE_PROBE = 2  # at a re-stepped state: values and rates only

# scan result bits
HIT_GUARD = 1  # a step, height or section guard crossed
HIT_LOW_FORCE = 2  # a leg force below the screen (exact check needed)
HIT_STALL = 4  # a stance longer than the stall limit

# Slots of the per-biped guard table ``gv`` (value, rate) at the step start (0) and now (1).
S_STEP0, S_STEP1, S_HEIGHT0, S_HEIGHT1, S_SEC0, S_SEC1 = range(6)
# Slots of the float parameter vector ``fp``.
FP_TIME, FP_HEIGHT_LEVEL, FP_TENSION_SCREEN, FP_STALL, FP_EQ_SCALE = range(5)
FP_HAS_PREV, FP_SECTION = 5, 6
NFP = 7


@_jit
def past(kind, f):
    """Whether a guard of ``kind``, signed by its direction (``f = DIRECTION[kind] * g``), is past
    its crossing: ``f >= 0``, except a mid-stance guard at exactly 0, which has not crossed."""
    return f > 0.0 if kind == GK_MID else f >= 0.0


@_jit
def crossed(kind, g0, g1):
    """Whether the guard of ``kind`` fires over a step on which it went from g0 to g1.

    The one crossing rule of the engine: the guard is past its crossing at the step's end
    (:func:`past`) and, for the guards that fire on a crossing (mid-stance, the section), was not
    at its start; the step-end and fall guards fire whenever they are past.
    """
    sign = DIRECTION[kind]
    if not past(kind, sign * g1):
        return False
    if kind == GK_MID or kind == GK_SECTION:
        return not past(kind, sign * g0)
    return True


@_jit
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@_jit
def _point(b, p, cvel, cacc, subtree_com, rootid, out_v, out_a):
    """Velocity and velocity-product acceleration of the point p (3,) fixed on body b."""
    o = subtree_com[rootid[b]]
    r0, r1, r2 = p[0] - o[0], p[1] - o[1], p[2] - o[2]
    w0, w1, w2 = cvel[b, 0], cvel[b, 1], cvel[b, 2]
    c0, c1, c2 = _cross(w0, w1, w2, r0, r1, r2)
    v0, v1, v2 = cvel[b, 3] + c0, cvel[b, 4] + c1, cvel[b, 5] + c2
    e0, e1, e2 = _cross(cacc[b, 0], cacc[b, 1], cacc[b, 2], r0, r1, r2)
    f0, f1, f2 = _cross(w0, w1, w2, v0, v1, v2)
    out_v[0], out_v[1], out_v[2] = v0, v1, v2
    out_a[0] = cacc[b, 3] + e0 + f0
    out_a[1] = cacc[b, 4] + e1 + f1
    out_a[2] = cacc[b, 5] + e2 + f2


@_jit
def body_motion(qvel, cvel, cdof_dot, xipos, site_xpos, subtree_com, parent, rootid, dofadr,
                dofnum, site_body, com_weight, hip, foot, cacc, com, comv, hipv, legc):
    """Centres of mass, their velocities, hip velocities and leg bias terms of all bipeds.

    Args:
        qvel, cvel, cdof_dot, xipos, site_xpos, subtree_com: MjData arrays after
            ``mj_kinematics``, ``mj_comPos`` and ``mj_comVel``.
        parent, rootid, dofadr, dofnum, site_body: MjModel ``body_parentid``, ``body_rootid``,
            ``body_dofadr``, ``body_dofnum``, ``site_bodyid``.
        com_weight: (P, nbody) mass fractions of each biped's subtree.
        hip, foot: (P,) site ids of the legs' ends.
        cacc: (nbody, 6) scratch: com-based bias accelerations (rot, lin).
        com, comv, hipv: (P, 3) outputs: centre of mass [l0], its velocity and the hip site's
            velocity [sqrt(g l0)].
        legc: (P,) output: each leg's velocity-product term of its length acceleration [g].
    """
    nbody = parent.shape[0]
    for k in range(6):
        cacc[0, k] = 0.0
    for b in range(1, nbody):
        pb = parent[b]
        for k in range(6):
            cacc[b, k] = cacc[pb, k]
        for i in range(dofadr[b], dofadr[b] + dofnum[b]):
            for k in range(6):
                cacc[b, k] += cdof_dot[i, k] * qvel[i]
    vh = np.empty(3)
    ah = np.empty(3)
    vf = np.empty(3)
    af = np.empty(3)
    for j in range(hip.shape[0]):
        for k in range(3):
            com[j, k] = 0.0
            comv[j, k] = 0.0
        for b in range(1, nbody):
            w = com_weight[j, b]
            if w != 0.0:
                _point(b, xipos[b], cvel, cacc, subtree_com, rootid, vh, ah)
                for k in range(3):
                    com[j, k] += w * xipos[b, k]
                    comv[j, k] += w * vh[k]
        ph = site_xpos[hip[j]]
        pf = site_xpos[foot[j]]
        _point(site_body[hip[j]], ph, cvel, cacc, subtree_com, rootid, vh, ah)
        _point(site_body[foot[j]], pf, cvel, cacc, subtree_com, rootid, vf, af)
        d0, d1, d2 = ph[0] - pf[0], ph[1] - pf[1], ph[2] - pf[2]
        length = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        u0, u1, u2 = d0 / length, d1 / length, d2 / length
        r0, r1, r2 = vh[0] - vf[0], vh[1] - vf[1], vh[2] - vf[2]
        ud = u0 * r0 + u1 * r1 + u2 * r2
        legc[j] = (u0 * (ah[0] - af[0]) + u1 * (ah[1] - af[1]) + u2 * (ah[2] - af[2])
                   + (r0 * r0 + r1 * r1 + r2 * r2 - ud * ud) / length)
        for k in range(3):
            hipv[j, k] = vh[k]


@_jit
def _scan(mode, qvel, cvel, cdof_dot, xipos, site_xpos, subtree_com, efc_force, eq_data,
         parent, rootid, dofadr, dofnum, site_body, com_weight, hip, foot, leg_eq, reach,
         kinds, foot_y, plan, fwd_target, t_hs, step_time, weight, held, deck,
         fp, cacc, com, comv, hipv, legc, leg_c0, gv):
    """Guards, rates and the leg targets at MuJoCo's current state (see the module docstring).

    Args:
        mode: ``MODE_STEP``, ``MODE_PREPARE`` or ``MODE_PROBE``.
        qvel ... subtree_com: MjData arrays (kinematics, comPos, comVel run).
        efc_force: MjData ``efc_force`` (from the step's last stage); eq_data: MjModel
            ``eq_data``, written (leg targets) when committing.
        parent ... site_body: MjModel arrays (see :func:`body_motion`).
        com_weight, hip, foot: see :func:`body_motion`; leg_eq: (P,) equality ids of the legs;
            reach: (P,) site ids at the upper end of each biped's next leg (the geometric step
            end's guard ``|reach - planned foot| = l0``; the hip site for bipeds whose legs
            meet at one hip).
        kinds: (P,) step guard kinds; foot_y: (P,) stance foot y [l0]; plan: (P, 3) planned
            foot and push-off; fwd_target: (P,) forward step-end targets [l0]; t_hs: (P,) last
            heel strikes; step_time: (P,) nominal step times (the duration step end) [time
            units]; weight: (P,) body weights; held: (P,) held leg targets.
        deck: (P, 2) displacement and velocity of the deck where each biped's planned foot
            lands (:func:`deck_at_plans`).
        fp: (NFP,) time, fall height level, tension screen, stall
            steps, ``1 / (d K)`` of the legs, whether ``leg_c0`` holds the step start's bias, and
            whether section crossings are watched.
        cacc, com, comv, hipv, legc: scratch and outputs of :func:`body_motion`.
        leg_c0: (P,) leg bias at the step start (read and written).
        gv: (6, P, 2) guard values and rates (slots ``S_*``).

    Returns:
        ``HIT_*`` bits (MODE_STEP), else 0.
    """
    body_motion(qvel, cvel, cdof_dot, xipos, site_xpos, subtree_com, parent, rootid, dofadr,
                dofnum, site_body, com_weight, hip, foot, cacc, com, comv, hipv, legc)
    p = hip.shape[0]
    t = fp[FP_TIME]
    vr = np.empty(3)
    ar = np.empty(3)
    now_step = S_STEP0 if mode == MODE_PREPARE else S_STEP1
    now_h = S_HEIGHT0 if mode == MODE_PREPARE else S_HEIGHT1
    now_s = S_SEC0 if mode == MODE_PREPARE else S_SEC1
    for j in range(p):
        rel = com[j, 1] - foot_y[j]
        kind = kinds[j]
        if kind == GK_MID:
            g, r = rel, comv[j, 1]
        elif kind == GK_GEOM:
            s = reach[j]
            xs, xsd = deck[j, 0], deck[j, 1]
            dx = site_xpos[s, 0] - plan[j, 0] - xs
            dy = site_xpos[s, 1] - plan[j, 1]
            hz = site_xpos[s, 2]
            g = dx * dx + dy * dy + hz * hz - 1.0
            if s == hip[j]:
                r = 2.0 * (dx * (hipv[j, 0] - xsd) + dy * hipv[j, 1] + hz * hipv[j, 2])
            else:
                _point(site_body[s], site_xpos[s], cvel, cacc, subtree_com, rootid, vr, ar)
                r = 2.0 * (dx * (vr[0] - xsd) + dy * vr[1] + hz * vr[2])
        elif kind == GK_FORWARD:
            g, r = rel - fwd_target[j], comv[j, 1]
        else:
            g, r = t - (t_hs[j] + step_time[j]), 1.0
        gv[now_step, j, 0], gv[now_step, j, 1] = g, r
        gv[now_h, j, 0] = com[j, 2] - fp[FP_HEIGHT_LEVEL]
        gv[now_h, j, 1] = comv[j, 2]
        gv[now_s, j, 0], gv[now_s, j, 1] = rel, comv[j, 1]
    if mode == MODE_PROBE:
        return 0
    hits = 0
    if mode == MODE_STEP:
        for j in range(p):
            if (crossed(kinds[j], gv[S_STEP0, j, 0], gv[S_STEP1, j, 0])
                    or crossed(GK_HEIGHT, gv[S_HEIGHT0, j, 0], gv[S_HEIGHT1, j, 0])):
                hits |= HIT_GUARD
            if efc_force[leg_eq[j]] < fp[FP_TENSION_SCREEN] * weight[j]:
                hits |= HIT_LOW_FORCE
        if fp[FP_SECTION] != 0.0 and crossed(GK_SECTION, gv[S_SEC0, 0, 0], gv[S_SEC1, 0, 0]):
            hits |= HIT_GUARD
        if hits != 0:
            return hits
        for j in range(p):
            if t - t_hs[j] > fp[FP_STALL] * step_time[j]:
                hits |= HIT_STALL
        commit(gv, legc, leg_c0, eq_data, leg_eq, held, fp)
    else:
        _targets(legc, leg_c0, eq_data, leg_eq, held, fp)
    return hits


@_jit
def sync(armed, foot, measure_mid, end_guard, kinds, biped):
    """Each biped's step guard kind (mid-stance until its step is planned when the controller
    measures at mid-stance, else the step end ``end_guard``) and stance foot into the scanner's
    tables ``kinds`` and ``biped`` (``B_FOOT_Y``)."""
    for j in range(kinds.shape[0]):
        kinds[j] = end_guard if (not measure_mid or armed[j] == 1) else GK_MID
        biped[j, B_FOOT_Y] = foot[j, 1]


@_jit
def commit(gv, legc, leg_c0, eq_data, leg_eq, held, fp):
    """The state now starts the next step: its guards become the step-start guards, and each leg
    equality's target is moved by ``-c_mid / (d K)``, with c at the middle of the coming step
    extrapolated from its value now and at the last step start (if ``fp[FP_HAS_PREV]``)."""
    for j in range(legc.shape[0]):
        gv[S_STEP0, j, 0], gv[S_STEP0, j, 1] = gv[S_STEP1, j, 0], gv[S_STEP1, j, 1]
        gv[S_HEIGHT0, j, 0], gv[S_HEIGHT0, j, 1] = gv[S_HEIGHT1, j, 0], gv[S_HEIGHT1, j, 1]
        gv[S_SEC0, j, 0], gv[S_SEC0, j, 1] = gv[S_SEC1, j, 0], gv[S_SEC1, j, 1]
    _targets(legc, leg_c0, eq_data, leg_eq, held, fp)


@_jit
def _targets(legc, leg_c0, eq_data, leg_eq, held, fp):
    has_prev = fp[FP_HAS_PREV] != 0.0
    for j in range(legc.shape[0]):
        c = legc[j]
        mid = 1.5 * c - 0.5 * leg_c0[j] if has_prev else c
        leg_c0[j] = c
        eq_data[leg_eq[j], 0] = held[j] - mid * fp[FP_EQ_SCALE]
    fp[FP_HAS_PREV] = 1.0


# The event search's iteration outcomes (locate_update).
LOC_DONE, LOC_NEXT, LOC_FINISH = 0, 1, 2


@_jit
def locate_start(s_pred, time_tol, hs):
    """Start of the event search inside a step of ``hs``: ``(tol, aim, s)``, the tolerance and
    the aim past the crossing as fractions of the step, and the first fraction to re-step to
    (the predicted crossing plus the aim)."""
    tol = time_tol / hs
    aim = 0.5 * tol
    return tol, aim, min(max(s_pred + aim, aim), 1.0)


@_jit
def locate_update(f, fd, s, a, b, tol, aim, hs, finish_span, kind):
    """One iteration of the event search on the state re-stepped to the fraction ``s``.

    The one search of both run loops (``engine.Crowd.locate`` in Python, ``native.locate``
    compiled). ``f``, ``fd``: the guard of ``kind`` signed by its direction (:func:`past`) and
    its rate per step fraction; ``[a, b]``: not crossed at a, crossed at b.

    Returns:
        ``(code, a, b, s_next)``: ``LOC_DONE`` (the event is at b, within the tolerance),
        ``LOC_NEXT`` (re-step to ``s_next``: a Newton step inside the bracket, else its middle)
        or ``LOC_FINISH`` (the Newton step is within ``finish_span``: finish by a Taylor step to
        ``s_next`` and accept it if :func:`finish_accepted`).
    """
    if past(kind, f):
        b = s
        if f <= 1e-15 or (fd > 0.0 and f <= fd * tol):
            return LOC_DONE, a, b, s
    else:
        a = s
    if b - a <= tol:
        return LOC_DONE, a, b, s
    s_new = s - f / fd + aim if fd > 0.0 else np.nan
    if not (a < s_new < b):
        return LOC_NEXT, a, b, 0.5 * (a + b)
    if abs(s_new - s) * hs <= finish_span:
        return LOC_FINISH, a, b, s_new
    return LOC_NEXT, a, b, s_new


@_jit
def finish_accepted(f, fd, tol):
    """Whether a Taylor-finished state (signed guard ``f``, rate ``fd``) is past the crossing by
    at most the tolerance."""
    return f > 0.0 and (f <= 1e-15 or f <= fd * tol)


def pointer_cast(dtype):
    """A compiled cast of an int64 address to a ``dtype*`` (for :func:`numba.carray`)."""
    pointer = types.CPointer(dtype)

    @intrinsic
    def cast(typingctx, address):
        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], context.get_value_type(pointer))

        return pointer(types.int64), codegen

    return cast


_as_pointer = pointer_cast(types.float64)  # address -> float64*


# Slots of the address table: MjData / MjModel arrays, then this module's own buffers.
(A_QVEL, A_CVEL, A_CDOF_DOT, A_XIPOS, A_SITE_XPOS, A_SUBTREE_COM, A_EQ_DATA, A_COM_WEIGHT,
 A_BIPED, A_FP, A_CACC, A_COM, A_COMV, A_HIPV, A_LEGC, A_LEGC0, A_GV, A_QPOS, A_DECK_COEF,
 A_DECK) = range(20)
NADDR = 20
# Dimensions table; D_NMODES: the deck's joints (0 on rigid ground, 1 on a one-mode surface, K
# on a span of K modes).
D_NV, D_NBODY, D_NSITE, D_NEQ, D_EQCOLS, D_P, D_NQ, D_NMODES = range(8)
# Columns of the per-biped float table ``biped``.
B_FOOT_Y, B_PLAN_X, B_PLAN_Y, B_PLAN_PUSH, B_FWD_TARGET, B_T_HS, B_STEP_TIME = range(7)
B_WEIGHT, B_HELD = 7, 8
NB_COLS = 9
# Rows of the int table ``topo``: parent, rootid, dofadr, dofnum (nbody each), site_body (nsite),
# hip, foot, leg_eq, reach (P each), the deck joints' qpos and dof addresses (D_NMODES each),
# kinds (P), laid out one after another.


@_jit
def deck_at_plans(qpos, qvel, mode_qpos, mode_dof, coef, deck):
    """The deck where each planned foot lands, ``sum_k coef[j, k] (q_k, qdot_k)``, into
    ``deck`` (P, 2): ``coef`` (P, K) holds phi_k at each plan's span position (1 on a one-mode
    surface; K = 0 on rigid ground)."""
    for j in range(deck.shape[0]):
        x = 0.0
        v = 0.0
        for k in range(mode_qpos.shape[0]):
            x += coef[j, k] * qpos[mode_qpos[k]]
            v += coef[j, k] * qvel[mode_dof[k]]
        deck[j, 0] = x
        deck[j, 1] = v


@_jit
def _view(addr, k, n, m):
    return numba.carray(_as_pointer(addr[k]), (n, m))


@_jit
def scan_addressed(mode, t, addr, dims, topo, efc_force):
    """:func:`_scan` at time ``t`` on arrays given by address (~1.5 us a call instead of ~8)."""
    nv, nbody, nsite, neq, eqc, p = dims[0], dims[1], dims[2], dims[3], dims[4], dims[5]
    qvel = _view(addr, A_QVEL, nv, 1)[:, 0]
    qpos = _view(addr, A_QPOS, dims[D_NQ], 1)[:, 0]
    cvel = _view(addr, A_CVEL, nbody, 6)
    cdof_dot = _view(addr, A_CDOF_DOT, nv, 6)
    xipos = _view(addr, A_XIPOS, nbody, 3)
    site_xpos = _view(addr, A_SITE_XPOS, nsite, 3)
    subtree_com = _view(addr, A_SUBTREE_COM, nbody, 3)
    eq_data = _view(addr, A_EQ_DATA, neq, eqc)
    com_weight = _view(addr, A_COM_WEIGHT, p, nbody)
    bp = _view(addr, A_BIPED, p, NB_COLS)
    fp = _view(addr, A_FP, NFP, 1)[:, 0]
    fp[FP_TIME] = t
    nm = dims[D_NMODES]
    cacc = _view(addr, A_CACC, nbody, 6)
    com = _view(addr, A_COM, p, 3)
    comv = _view(addr, A_COMV, p, 3)
    hipv = _view(addr, A_HIPV, p, 3)
    legc = _view(addr, A_LEGC, p, 1)[:, 0]
    leg_c0 = _view(addr, A_LEGC0, p, 1)[:, 0]
    gv = numba.carray(_as_pointer(addr[A_GV]), (6, p, 2))
    o = 0
    parent = topo[o:o + nbody]
    rootid = topo[o + nbody:o + 2 * nbody]
    dofadr = topo[o + 2 * nbody:o + 3 * nbody]
    dofnum = topo[o + 3 * nbody:o + 4 * nbody]
    o = 4 * nbody
    site_body = topo[o:o + nsite]
    o += nsite
    hip = topo[o:o + p]
    foot = topo[o + p:o + 2 * p]
    leg_eq = topo[o + 2 * p:o + 3 * p]
    reach = topo[o + 3 * p:o + 4 * p]
    mode_qpos = topo[o + 4 * p:o + 4 * p + nm]
    mode_dof = topo[o + 4 * p + nm:o + 4 * p + 2 * nm]
    kinds = topo[o + 4 * p + 2 * nm:o + 5 * p + 2 * nm]
    deck = _view(addr, A_DECK, p, 2)
    deck_at_plans(qpos, qvel, mode_qpos, mode_dof, _view(addr, A_DECK_COEF, p, max(nm, 1)), deck)
    return _scan(mode, qvel, cvel, cdof_dot, xipos, site_xpos, subtree_com, efc_force, eq_data,
                 parent, rootid, dofadr, dofnum, site_body, com_weight, hip, foot, leg_eq,
                 reach, kinds, bp[:, B_FOOT_Y], bp[:, B_PLAN_X:B_PLAN_PUSH + 1],
                 bp[:, B_FWD_TARGET], bp[:, B_T_HS], bp[:, B_STEP_TIME], bp[:, B_WEIGHT],
                 bp[:, B_HELD], deck, fp, cacc, com, comv, hipv, legc, leg_c0, gv)


class Scanner:
    """The engine's handle on :func:`scan_addressed` for one MjModel / MjData pair.

    Holds the address table of MuJoCo's arrays (fixed for the data's lifetime) and of its own
    buffers, which are only ever written in place.

    Args:
        model, data: the compiled crowd and its data (kept alive here).
        com_weight: (P, nbody) mass fractions of each biped's subtree.
        hip, foot, leg_eq: (P,) hip site, foot site and leg equality ids.
        surface_qpos, surface_dof: the surface joint's addresses (-1: none).
        reach: (P,) site ids of the next legs' upper ends (default: ``hip``).
        modes: ``(qpos, dof)`` (K,) addresses of a span's mode joints (the deck where a planned
            foot lands is then ``sum_k deck_coef[j, k] q_k``, the caller writing ``deck_coef``);
            default: the surface joint alone, coefficient 1.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, com_weight: np.ndarray,
                 hip: np.ndarray, foot: np.ndarray, leg_eq: np.ndarray, surface_qpos: int,
                 surface_dof: int, reach: np.ndarray | None = None,
                 modes: tuple[np.ndarray, np.ndarray] | None = None):
        p = hip.shape[0]
        if modes is None:
            modes = ((np.array([surface_qpos]), np.array([surface_dof])) if surface_qpos >= 0
                     else (np.zeros(0), np.zeros(0)))
        nm = len(modes[0])
        self.deck_coef = np.ones((p, max(nm, 1)))
        self.deck = np.zeros((p, 2))
        self.model, self.data = model, data
        self.com_weight = np.ascontiguousarray(com_weight, dtype=np.float64)
        self.biped = np.zeros((p, NB_COLS))
        self.fp = np.zeros(NFP)
        self.cacc = np.zeros((model.nbody, 6))
        self.com = np.zeros((p, 3))
        self.comv = np.zeros((p, 3))
        self.hipv = np.zeros((p, 3))
        self.legc = np.zeros(p)
        self.leg_c0 = np.zeros(p)
        self.gv = np.zeros((6, p, 2))
        self.topo = np.concatenate([model.body_parentid, model.body_rootid, model.body_dofadr,
                                    model.body_dofnum, model.site_bodyid, hip, foot, leg_eq,
                                    hip if reach is None else reach, modes[0], modes[1],
                                    np.zeros(p)]).astype(np.int64)
        self.kinds = self.topo[self.topo.size - p:]
        self.dims = np.array([model.nv, model.nbody, model.nsite, model.neq,
                              model.eq_data.shape[1], p, model.nq, nm], dtype=np.int64)
        arrays = [data.qvel, data.cvel, data.cdof_dot, data.xipos, data.site_xpos,
                  data.subtree_com, model.eq_data, self.com_weight, self.biped, self.fp,
                  self.cacc, self.com, self.comv, self.hipv, self.legc, self.leg_c0, self.gv,
                  data.qpos, self.deck_coef, self.deck]
        for a in arrays:
            if a.dtype != np.float64 or not a.flags.c_contiguous:
                raise TypeError("scan arrays must be contiguous float64")
        self._arrays = arrays  # keep the views alive
        self.addr = np.array([a.ctypes.data for a in arrays], dtype=np.int64)

    def __call__(self, mode: int) -> int:
        """Run MuJoCo's position and velocity kinematics, then :func:`_scan` (``HIT_*`` bits)."""
        m, d = self.model, self.data
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_comVel(m, d)
        return scan_addressed(mode, d.time, self.addr, self.dims, self.topo, d.efc_force)

    def commit(self) -> None:
        """:func:`commit` after a step whose hits turned out to be no events."""
        commit(self.gv, self.legc, self.leg_c0, self.model.eq_data, self.topo[
            4 * self.model.nbody + self.model.nsite + 2 * self.legc.size:][:self.legc.size],
            self.biped[:, B_HELD], self.fp)


@_jit
def leg_forces(efc_type, efc_id, efc_force, biped_of_eq, out):
    """Each leg's equality force (compression positive) from MuJoCo's constraint rows.

    Args:
        efc_type, efc_id, efc_force: MjData constraint rows (after ``mj_forward``).
        biped_of_eq: (neq,) biped index of each leg equality, -1 for other equalities.
        out: (P,) output [m_h g]; 0 for a leg with no active row.
    """
    out[:] = 0.0
    for r in range(efc_type.shape[0]):
        if efc_type[r] == CNSTR_EQUALITY:
            j = biped_of_eq[efc_id[r]]
            if j >= 0:
                out[j] = efc_force[r]


@_jit
def predict_crossing(kind_sign, hs, g0, r0, g1, r1):
    """Fraction s in [0, 1] of a step at which a guard's cubic Hermite interpolant crosses zero.

    Args:
        kind_sign: +1 for a guard rising through zero, -1 falling; 0 for the duration guard
            (linear in time: the secant root).
        hs: the step [time units]; g0, r0, g1, r1: values and rates [1/time unit] at its ends.

    Returns:
        The root (Newton inside the bracket, bisection as a safeguard); 0 where a rate is NaN or
        the guard has already crossed at the step start.
    """
    if kind_sign == 0.0:
        if g1 != g0:
            return min(max(-g0 / (g1 - g0), 0.0), 1.0)
        return 1.0
    if np.isnan(r0) or np.isnan(r1):
        return 0.0
    f0, f1 = kind_sign * g0, kind_sign * g1
    d0, d1 = kind_sign * r0 * hs, kind_sign * r1 * hs
    if f0 >= 0.0:
        return 0.0
    a, b = 0.0, 1.0
    s = f0 / (f0 - f1)
    for _ in range(40):
        s2 = s * s
        s3 = s2 * s
        p = ((2.0 * s3 - 3.0 * s2 + 1.0) * f0 + (s3 - 2.0 * s2 + s) * d0
             + (3.0 * s2 - 2.0 * s3) * f1 + (s3 - s2) * d1)
        dp = ((6.0 * s2 - 6.0 * s) * f0 + (3.0 * s2 - 4.0 * s + 1.0) * d0
              + (6.0 * s - 6.0 * s2) * f1 + (3.0 * s2 - 2.0 * s) * d1)
        if p < 0.0:
            a = s
        else:
            b = s
        s_new = s - p / dp if dp > 0.0 else np.nan
        if not (a < s_new < b):
            s_new = 0.5 * (a + b)
        if abs(s_new - s) <= 1e-16 or b - a <= 1e-16:
            return min(max(s_new, 0.0), 1.0)
        s = s_new
    return s


@_jit
def guard_candidates(gv, kinds, section, out):
    """The guards that crossed during the last step (after a ``MODE_STEP`` scan with HIT_GUARD).

    Args:
        gv: (6, P, 2) guard table; kinds: (P,) step guard kinds; section: whether biped 0's
            section guard is watched.
        out: (2P + 1, 6) output rows ``(kind, j, g0, r0, g1, r1)``: a biped's step guard that
            crossed, its height guard below the level, the section crossing.

    Returns:
        The number of rows written.
    """
    n = 0
    for j in range(kinds.shape[0]):
        kind = kinds[j]
        g0, g1 = gv[S_STEP0, j, 0], gv[S_STEP1, j, 0]
        if crossed(kind, g0, g1):
            out[n, 0], out[n, 1], out[n, 2], out[n, 3] = kind, j, g0, gv[S_STEP0, j, 1]
            out[n, 4], out[n, 5] = g1, gv[S_STEP1, j, 1]
            n += 1
        if crossed(GK_HEIGHT, gv[S_HEIGHT0, j, 0], gv[S_HEIGHT1, j, 0]):
            out[n, 0], out[n, 1], out[n, 2], out[n, 3] = GK_HEIGHT, j, gv[S_HEIGHT0, j, 0], \
                gv[S_HEIGHT0, j, 1]
            out[n, 4], out[n, 5] = gv[S_HEIGHT1, j, 0], gv[S_HEIGHT1, j, 1]
            n += 1
    if section and crossed(GK_SECTION, gv[S_SEC0, 0, 0], gv[S_SEC1, 0, 0]):
        out[n, 0], out[n, 1], out[n, 2], out[n, 3] = GK_SECTION, 0, gv[S_SEC0, 0, 0], \
            gv[S_SEC0, 0, 1]
        out[n, 4], out[n, 5] = gv[S_SEC1, 0, 0], gv[S_SEC1, 0, 1]
        n += 1
    return n


@_jit
def immediate_check(gv, kinds, force, weight, due):
    """The checks at a step start (after ``MODE_PREPARE`` and ``mj_forward``): falls, due steps.

    Args:
        gv: (6, P, 2) guard table (step-start slots written); kinds: (P,) step guard kinds.
        force: (P,) leg forces (compression positive) [m_h g]; weight: (P,) body weights.
        due: (P,) output: the bipeds whose step end is due, in order.

    Returns:
        ``(code, n)``: code 1 with n the first biped below the fall height, 2 with n the first
        biped whose leg pulls, else 0 with n the number of due bipeds written to ``due``.
    """
    p = kinds.shape[0]
    for j in range(p):
        if past(GK_HEIGHT, DIRECTION[GK_HEIGHT] * gv[S_HEIGHT0, j, 0]):
            return 1, j
    for j in range(p):
        if force[j] / weight[j] < 0.0:
            return 2, j
    n = 0
    for j in range(p):
        kind = kinds[j]
        if kind != GK_MID and past(kind, DIRECTION[kind] * gv[S_STEP0, j, 0]):
            due[n] = j
            n += 1
    return 0, n

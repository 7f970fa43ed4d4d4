"""The hybrid dynamics of P bipeds on a surface: flow, guards and jumps (MODEL.md).

Three separate pieces, as in torchdiffeq's bouncing-ball example:

* **flow** (:func:`flow`): single-stance equations of every biped and the surface;
* **guards** (:func:`midstance_guard`, :func:`step_end_guard`, ...): scalar functions of one
  biped's state whose zero crossings are the step events;
* **jumps** (:func:`step_jump`): push-off, foot relocation and the all-legs heel-strike
  projection.

All are compiled with numba and written on plain arrays, so that the fast fixed-step integrator
(:mod:`mjbridge.analytic.fast`) and the high-accuracy scipy path
(:mod:`mjbridge.analytic.accurate`) share them: the physics is written once.

Array layout (non-dimensional; g = l0 = m_h = 1):

* ``y``: shape ``(2 + 6P,)`` = ``[X, Xdot, (x, y, z, xdot, ydot, zdot) of biped 0, ...]``; body
  positions and velocities in the earth frame.
* ``foot``: ``(P, 2)`` stance foot ``(x, y)`` in the surface frame (earth ``x`` = foot x + X).
* ``plan``: ``(P, 3)`` planned next foot ``(x, y)`` (surface frame) and push-off per unit mass.
* ``mass``: ``(P,)`` biped masses (N/P pedestrians each).
* ``surf``: ``(NSURF,)`` surface vector (:mod:`mjbridge.surfaces`: kind code and slots).

Layouts, codes and fall reasons are the engines' shared vocabulary, :mod:`mjbridge.core`.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from mjbridge import controller as _controller
from mjbridge import surfaces
from mjbridge.core import (
    C_FOOTREF,
    C_K1,
    C_K2,
    C_K3,
    C_K4,
    C_MEASURE,
    C_W,
    C_XREF,
    F_BIPED,
    F_EXTRA_NEG,
    F_EXTRA_POS,
    F_FOOT_X,
    F_FOOT_Y,
    F_HEEL,
    F_HEEL_LATERAL,
    F_HEEL_WORK,
    F_PUSH,
    F_PUSH_LATERAL,
    F_PUSH_WORK,
    F_TIME,
    FALL_HEIGHT_LEVEL,
    G_END_TARGET,
    G_PUSH,
    G_STEP,
    G_YD_MEAS,
    G_YREL_MEAS,
    MEASURE_MIDSTANCE,
    NB,
)
from mjbridge.surfaces import SURF_KIND
from mjbridge.surfaces.bridge import S_DAMP, S_MASS, S_STIFF
from mjbridge.surfaces.span import (
    M_DAMP,
    M_MASS,
    M_STIFF,
    MODE_FIELDS,
    S_NMODES,
    S_TAIL,
    mode_slot,
    span_deck,
    span_phi,
    span_position,
    tmd_flow,
)
from mjbridge.surfaces.treadmill import prescribed_surface

# Kind codes of the surface vector (``surf[SURF_KIND]``), from the surface registry.
GROUND, BRIDGE, TREADMILL, SPAN = (surfaces.code(n)
                                   for n in ("ground", "bridge", "treadmill", "span"))

_jit = numba.njit(cache=True, fastmath=False)
_jit_inline = numba.njit(cache=True, fastmath=False, inline="always")
sense = _jit(_controller.sense)
plan_step = _jit(_controller.plan)
nominal_base = _jit(_controller.nominal_base)


# --------------------------------------------------------------------------- flow
@_jit_inline
def _leg_coupling(y, b, fx, fy, xs, xsd):
    """The leg's terms in the deck's equation for the biped at ``y[b]`` on a deck at ``xs``
    moving at ``xsd`` under its foot: ``(rho_x, |rho|^2, rho_z - |rhodot|^2)``."""
    rx = y[b] - fx - xs
    ry = y[b + 1] - fy
    rz = y[b + 2]
    vx = y[b + 3] - xsd
    vy = y[b + 4]
    vz = y[b + 5]
    return rx, rx * rx + ry * ry + rz * rz, rz - (vx * vx + vy * vy + vz * vz)


@_jit
def flow(t, y, foot, mass, surf, dydt, lam, shapes=None):
    """Single-stance equations of motion (MODEL.md, Stance).

    For each biped the leg vector is ``rho = r - foot_earth`` and its rate
    ``rhodot = v - Xdot xhat``; the leg force per unit mass per unit length is
    ``lam = (rho_z + Xddot rho_x - |rhodot|^2) / |rho|^2`` and ``rddot = lam rho - zhat``. The
    bridge obeys ``(M + sum m rho_x^2/|rho|^2) Xddot = -B Xdot - K X
    - sum m rho_x (rho_z - |rhodot|^2)/|rho|^2``.

    Args:
        t: time [sqrt(l0/g)].
        y: state, shape (2 + 6P,).
        foot: stance feet, shape (P, 2), surface frame.
        mass: biped masses, shape (P,).
        surf: surface parameters, shape (NSURF,).
        dydt: output, shape (2 + 6P,).
        lam: output, leg force per unit mass per unit length, shape (P,); < 0 means tension.
        shapes: on a span, phi_k at the stance feet (:func:`span_shapes`) if the caller keeps
            them; else computed here.
    """
    p = mass.shape[0]
    kind = surf[SURF_KIND]
    if kind == SPAN:
        if shapes is None:
            span_flow(y, foot, mass, surf, dydt, lam)
        else:
            span_flow_at(y, foot, mass, surf, shapes, dydt, lam)
        return
    if kind == TREADMILL:
        xs, xsd, xsdd = prescribed_surface(t, surf)
    elif kind == BRIDGE:
        xs = y[0]
        xsd = y[1]
        xsdd = 0.0
    else:
        xs = 0.0
        xsd = 0.0
        xsdd = 0.0
    if kind == BRIDGE:
        inertia = surf[S_MASS]
        force = -surf[S_DAMP] * xsd - surf[S_STIFF] * xs
        for j in range(p):
            rx, r2, q = _leg_coupling(y, 2 + NB * j, foot[j, 0], foot[j, 1], xs, xsd)
            inertia += mass[j] * rx * rx / r2
            force -= mass[j] * rx * q / r2
        xsdd = force / inertia
    dydt[0] = xsd
    dydt[1] = xsdd
    for j in range(p):
        lam[j] = walker_rates(y, 2 + NB * j, foot[j, 0], foot[j, 1], xs, xsd, xsdd, dydt)


@_jit
def solve_spd(a, b, x):
    """x = a^-1 b for a small symmetric positive definite ``a`` (Gaussian elimination without
    pivoting; ``a`` and ``b`` are overwritten). For one mode, x = b / a exactly."""
    n = b.shape[0]
    for i in range(n):
        for r in range(i + 1, n):
            f = a[r, i] / a[i, i]
            for c in range(i, n):
                a[r, c] -= f * a[i, c]
            b[r] -= f * b[i]
    for i in range(n - 1, -1, -1):
        acc = b[i]
        for c in range(i + 1, n):
            acc -= a[i, c] * x[c]
        x[i] = acc / a[i, i]


@_jit
def span_shapes(surf, foot, phi):
    """phi_k(u_i) of every mode at every biped's stance foot into ``phi`` (P, K)."""
    p = foot.shape[0]
    for j in range(p):
        u = span_position(surf, j, p, foot[j, 1])
        for k in range(phi.shape[1]):
            phi[j, k] = span_phi(surf, k, u)


@_jit
def span_flow(y, foot, mass, surf, dydt, lam):
    """Single-stance equations on a span of K modes (:mod:`mjbridge.surfaces.span`).

    Biped i's foot is at span position u_i, where the deck moves as X_i = sum_k phi_ki q_k
    (phi_ki = phi_k(u_i)); its leg pushes the deck laterally with F_i = -m_i lam_i rho_ix, which
    enters mode k as phi_ki F_i. With lam_i = (rho_iz + Xddot_i rho_ix - |rhodot_i|^2)/|rho_i|^2
    and Xddot_i = sum_l phi_li qddot_l, the modes obey (the implicit coupling through the legs)

        sum_l (M_k delta_kl + sum_i m_i phi_ki phi_li rho_ix^2/|rho_i|^2) qddot_l
            = -B_k qdot_k - K_k q_k - sum_i m_i phi_ki rho_ix (rho_iz - |rhodot_i|^2)/|rho_i|^2,

    solved at every evaluation, the TMDs' forces on the right (:func:`mjbridge.surfaces.span.
    tmd_flow`). One mode of shape 1 is :func:`flow`'s bridge, operation for operation. Arguments
    as for :func:`flow`.
    """
    phi = np.empty((mass.shape[0], int(surf[S_NMODES])))
    span_shapes(surf, foot, phi)
    span_flow_at(y, foot, mass, surf, phi, dydt, lam)


@_jit
def span_flow_at(y, foot, mass, surf, phi, dydt, lam):
    """:func:`span_flow` with the shapes at the stance feet given (:func:`span_shapes`: they
    change only where a foot does)."""
    p = mass.shape[0]
    nm = int(surf[S_NMODES])
    end = 2 + NB * p
    tail = int(surf[S_TAIL])
    xs = np.empty(p)
    xsd = np.empty(p)
    a = np.zeros((nm, nm))
    rhs = np.empty(nm)
    qdd = np.empty(nm)
    for k in range(nm):
        i = mode_slot(k, end)
        m = tail + MODE_FIELDS * k
        a[k, k] = surf[m + M_MASS]
        rhs[k] = -surf[m + M_DAMP] * y[i + 1] - surf[m + M_STIFF] * y[i]
    for j in range(p):
        x = 0.0
        xd = 0.0
        for k in range(nm):
            f = phi[j, k]
            i = mode_slot(k, end)
            x += f * y[i]
            xd += f * y[i + 1]
        xs[j] = x
        xsd[j] = xd
        rx, r2, q = _leg_coupling(y, 2 + NB * j, foot[j, 0], foot[j, 1], x, xd)
        for k in range(nm):
            for c in range(nm):
                a[k, c] += mass[j] * phi[j, k] * phi[j, c] * rx * rx / r2
            rhs[k] -= mass[j] * phi[j, k] * rx * q / r2
    tmd_flow(surf, y, end, rhs, dydt)  # the TMDs' forces on the modes, and their rates
    solve_spd(a, rhs, qdd)
    for k in range(nm):
        i = mode_slot(k, end)
        dydt[i] = y[i + 1]
        dydt[i + 1] = qdd[k]
    for j in range(p):
        xdd = 0.0
        for k in range(nm):
            xdd += phi[j, k] * qdd[k]
        lam[j] = walker_rates(y, 2 + NB * j, foot[j, 0], foot[j, 1], xs[j], xsd[j], xdd, dydt)


@_jit_inline
def walker_rates(y, b, fx, fy, xs, xsd, xsdd, dydt):
    """Stance equations of the biped whose state starts at ``y[b]``, given the surface motion.

    Writes ``d/dt y[b:b+6]`` to ``dydt[b:b+6]`` and returns the leg force per unit mass per unit
    length ``lam = (rho_z + Xddot rho_x - |rhodot|^2) / |rho|^2`` (< 0: tension).

    Args:
        y: state array holding the biped's ``(x, y, z, xdot, ydot, zdot)`` at ``b``.
        b: offset of the biped in ``y`` and ``dydt``.
        fx, fy: stance foot, surface frame [l0].
        xs, xsd, xsdd: surface displacement, velocity and acceleration.
        dydt: output.
    """
    rx = y[b] - fx - xs
    ry = y[b + 1] - fy
    rz = y[b + 2]
    vx = y[b + 3] - xsd
    vy = y[b + 4]
    vz = y[b + 5]
    r2 = rx * rx + ry * ry + rz * rz
    lj = (rz + xsdd * rx - (vx * vx + vy * vy + vz * vz)) / r2
    dydt[b] = y[b + 3]
    dydt[b + 1] = y[b + 4]
    dydt[b + 2] = y[b + 5]
    dydt[b + 3] = lj * rx
    dydt[b + 4] = lj * ry
    dydt[b + 5] = lj * rz - 1.0
    return lj


@_jit
def deck_under(t, y, surf, j, p, foot_y):
    """Surface displacement and velocity under biped ``j`` of ``p`` with its foot at forward
    ``foot_y``, for state ``y`` at ``t``: a span's deck at the foot's place
    (:func:`mjbridge.surfaces.span.span_deck`), the one surface motion on the other kinds."""
    kind = surf[SURF_KIND]
    if kind == SPAN:
        return span_deck(surf, y, span_position(surf, j, p, foot_y), 2 + NB * p)
    if kind == TREADMILL:
        xs, xsd, _ = prescribed_surface(t, surf)
        return xs, xsd
    if kind == BRIDGE:
        return y[0], y[1]
    return 0.0, 0.0


# --------------------------------------------------------------------------- guards
@_jit
def midstance_guard(body_y, foot_y):
    """Mid-stance: zero when the body passes over the stance foot, rising [l0]."""
    return body_y - foot_y


@_jit
def heel_strike_guard(bx, by, bz, xs, target_x, target_y):
    """Geometric heel strike: squared distance to the planned foot minus l0^2, falling [l0^2]."""
    dx = bx - target_x - xs
    dy = by - target_y
    return dx * dx + dy * dy + bz * bz - 1.0


@_jit
def height_guard(bz):
    """Fall: body height above ``FALL_HEIGHT_LEVEL`` [l0]; a fall when it crosses zero."""
    return bz - FALL_HEIGHT_LEVEL


@_jit
def step_end_target(j, foot, plan, gait, ctrl):
    """Forward position (relative to the stance foot) that ends the step [l0].

    Used by the ``forward_position`` step end: half the planned step when the plan is made at
    mid-stance, half the nominal step when measuring at the step end.
    """
    if ctrl[C_MEASURE] == MEASURE_MIDSTANCE:
        return 0.5 * (plan[j, 1] - foot[j, 1])
    return gait[j, G_END_TARGET]


# --------------------------------------------------------------------------- controller call
@_jit
def measure_and_plan(j, bx, by, bxd, byd, xs, xsd, foot, line_x, gait, ctrl, plan):
    """Run the shared controller for biped ``j`` at its measurement event; fills ``plan[j]``."""
    x_err, xd_err, yd_err = sense(
        bx, bxd, byd, foot[j, 0], line_x[j], xs, xsd, gait[j, G_YD_MEAS], ctrl[C_W],
        int(ctrl[C_XREF]),
    )
    base_x, base_y = nominal_base(
        foot[j, 0], foot[j, 1], bx - xs, by, gait[j, G_STEP], gait[j, G_YREL_MEAS],
        int(ctrl[C_FOOTREF]),
    )
    fx, fy, push = plan_step(
        x_err, xd_err, yd_err, base_x, base_y, gait[j, G_PUSH],
        ctrl[C_K1], ctrl[C_K2], ctrl[C_K3], ctrl[C_K4],
    )
    plan[j, 0] = fx
    plan[j, 1] = fy
    plan[j, 2] = push


# --------------------------------------------------------------------------- jump
@_jit
def _unit_leg(y, j, foot, xs):
    b = 2 + NB * j
    rx = y[b] - foot[j, 0] - xs
    ry = y[b + 1] - foot[j, 1]
    rz = y[b + 2]
    n = math.sqrt(rx * rx + ry * ry + rz * rz)
    return rx / n, ry / n, rz / n, n


@_jit
def _leg_rate(y, j, ux, uy, uz, xsd):
    b = 2 + NB * j
    return ux * (y[b + 3] - xsd) + uy * y[b + 4] + uz * y[b + 5]


@_jit_inline
def _record_push(records, g, t, j, push, c_before, c_after, mass_j, ux, extra_work):
    """Footstep row ``g`` of biped ``j``'s push-off (its work, lateral impulse on the surface and
    the other bipeds' work on its stance leg since its last step, which restarts at zero)."""
    records[g, F_TIME] = t
    records[g, F_BIPED] = j
    records[g, F_PUSH] = push
    records[g, F_PUSH_WORK] = push * 0.5 * (c_before + c_after)
    records[g, F_PUSH_LATERAL] = -mass_j * push * ux
    records[g, F_EXTRA_POS] = extra_work[j, 0]
    records[g, F_EXTRA_NEG] = extra_work[j, 1]
    extra_work[j, 0] = 0.0
    extra_work[j, 1] = 0.0


@_jit_inline
def _place_foot(records, g, j, foot, plan):
    """Biped ``j``'s planned foot becomes its stance foot (footstep row ``g``)."""
    foot[j, 0] = plan[j, 0]
    foot[j, 1] = plan[j, 1]
    records[g, F_FOOT_X] = plan[j, 0]
    records[g, F_FOOT_Y] = plan[j, 1]


@_jit_inline
def _heel_impulse(y, i, dv, ux, uy, uz, c, mass_i, group, ngroup, records, extra_work):
    """Impulse ``dv`` per unit mass along biped ``i``'s leg ``u`` (leg rate ``c`` before, 0
    after); its work goes to its footstep row if it is stepping, else to ``extra_work``."""
    b = 2 + NB * i
    y[b + 3] += dv * ux
    y[b + 4] += dv * uy
    y[b + 5] += dv * uz
    work = 0.5 * dv * c  # impulse times the mean leg rate (c before, 0 after)
    stepping = False
    for g in range(ngroup):
        if group[g] == i:
            stepping = True
            records[g, F_HEEL] = dv
            records[g, F_HEEL_WORK] = work
            records[g, F_HEEL_LATERAL] = -mass_i * dv * ux
    if not stepping:
        if work > 0.0:
            extra_work[i, 0] += work
        else:
            extra_work[i, 1] += work


@_jit
def step_jump(t, y, group, ngroup, foot, plan, mass, surf, records, extra_work):
    """Push-off, foot relocation and heel strike of the bipeds in ``group`` at time ``t``.

    a. Push-off along each stepping biped's old leg: ``v += I u``; the bridge takes the
       reaction ``M dXdot = -m I u_x`` (treadmill and ground do not move).
    b. Each stepping biped's stance foot becomes its planned foot.
    c. Heel strike: impulses along the legs so that afterwards every stance leg's length rate is
       zero. On the bridge that is every biped's leg: with ``c_i = u_i . (v_i - Xdot xhat)``,
       ``dXdot = sum m_i u_ix c_i / (M + sum m_i u_ix^2)`` and leg i takes
       ``m_i (dXdot u_ix - c_i)`` along ``u_i`` -- the projection
       ``dqdot = -M^-1 J^T (J M^-1 J^T)^-1 J qdot`` onto the leg constraints. On treadmill and
       ground only the new legs need one.

    Args:
        t: event time.
        y: state, updated in place.
        group: indices of the stepping bipeds (first ``ngroup`` entries used).
        foot: stance feet, updated in place.
        plan: planned feet and push-offs.
        mass, surf: as for :func:`flow`.
        records: output, shape (ngroup, NFOOT): one footstep row per stepping biped (see
            ``mjbridge.result.FOOTSTEP_COLUMNS``).
        extra_work: (P, 2) positive / negative leg work per unit mass done on each biped's
            current stance leg by projection impulses of other bipeds' steps; a stepping biped's
            entry goes into its footstep row and restarts at zero.

    Returns:
        The largest new leg length of the stepping bipeds [l0] (1 for the geometric guard).
    """
    p = mass.shape[0]
    kind = surf[SURF_KIND]
    if kind == SPAN:
        return span_jump(t, y, group, ngroup, foot, plan, mass, surf, records, extra_work)
    if kind == TREADMILL:
        xs, xsd, _ = prescribed_surface(t, surf)
    elif kind == BRIDGE:
        xs = y[0]
        xsd = y[1]
    else:
        xs = 0.0
        xsd = 0.0
    # a. push-off along the old legs
    for g in range(ngroup):
        j = group[g]
        ux, uy, uz, _ = _unit_leg(y, j, foot, xs)
        c_before = _leg_rate(y, j, ux, uy, uz, xsd)
        push = plan[j, 2]
        b = 2 + NB * j
        y[b + 3] += push * ux
        y[b + 4] += push * uy
        y[b + 5] += push * uz
        if kind == BRIDGE:
            xsd -= mass[j] * push * ux / surf[S_MASS]
        c_after = _leg_rate(y, j, ux, uy, uz, xsd)
        _record_push(records, g, t, j, push, c_before, c_after, mass[j], ux, extra_work)
    # b. the planned feet become the stance feet
    longest = 0.0
    for g in range(ngroup):
        j = group[g]
        _place_foot(records, g, j, foot, plan)
        _, _, _, n = _unit_leg(y, j, foot, xs)
        longest = max(longest, n)
    # c. heel strike: zero every constrained leg-length rate
    if kind == BRIDGE:
        num = 0.0
        den = surf[S_MASS]
        for i in range(p):
            ux, uy, uz, _ = _unit_leg(y, i, foot, xs)
            c = _leg_rate(y, i, ux, uy, uz, xsd)
            num += mass[i] * ux * c
            den += mass[i] * ux * ux
        dxsd = num / den
        for i in range(p):
            ux, uy, uz, _ = _unit_leg(y, i, foot, xs)
            c = _leg_rate(y, i, ux, uy, uz, xsd)
            _heel_impulse(y, i, dxsd * ux - c, ux, uy, uz, c, mass[i], group, ngroup, records,
                          extra_work)
        xsd += dxsd
        y[1] = xsd
    else:
        for g in range(ngroup):
            j = group[g]
            ux, uy, uz, _ = _unit_leg(y, j, foot, xs)
            c = _leg_rate(y, j, ux, uy, uz, xsd)
            b = 2 + NB * j
            y[b + 3] -= c * ux
            y[b + 4] -= c * uy
            y[b + 5] -= c * uz
            records[g, F_HEEL] = -c
            records[g, F_HEEL_WORK] = -0.5 * c * c
            records[g, F_HEEL_LATERAL] = mass[j] * c * ux
    return longest


@_jit
def span_jump(t, y, group, ngroup, foot, plan, mass, surf, records, extra_work):
    """:func:`step_jump` on a span of K modes.

    a. Push-off along each stepping biped's old leg, ``v += I u``; the deck takes the lateral
       reaction ``-m I u_x`` at the old foot: ``M_k dqdot_k = -m I u_x phi_k(u_old)``.
    b. The planned feet become the stance feet (new span positions).
    c. Heel strike, the projection onto every stance leg's constraint ``u_i . (v_i - Xdot_i
       xhat) = 0`` with the modal mass matrix: leg i takes ``m_i (dXdot_i u_ix - c_i)`` along
       ``u_i`` (dXdot_i = sum_k phi_ki dqdot_k, its rate zero afterwards) and each mode the
       legs' reactions, ``M_k dqdot_k = -sum_i phi_ki m_i u_ix (dXdot_i u_ix - c_i)``:

           sum_l (M_k delta_kl + sum_i m_i phi_ki phi_li u_ix^2) dqdot_l
               = sum_i m_i phi_ki u_ix c_i.

    For one mode of shape 1 it is :func:`step_jump`'s bridge, operation for operation.
    """
    p = mass.shape[0]
    nm = int(surf[S_NMODES])
    end = 2 + NB * p
    tail = int(surf[S_TAIL])
    # a. push-off along the old legs
    for g in range(ngroup):
        j = group[g]
        u = span_position(surf, j, p, foot[j, 1])
        xs, xsd = span_deck(surf, y, u, end)
        ux, uy, uz, _ = _unit_leg(y, j, foot, xs)
        c_before = _leg_rate(y, j, ux, uy, uz, xsd)
        push = plan[j, 2]
        b = 2 + NB * j
        y[b + 3] += push * ux
        y[b + 4] += push * uy
        y[b + 5] += push * uz
        for k in range(nm):
            i = mode_slot(k, end)
            y[i + 1] -= mass[j] * push * ux * span_phi(surf, k, u) / surf[tail + MODE_FIELDS * k
                                                                          + M_MASS]
        _, xsd = span_deck(surf, y, u, end)
        c_after = _leg_rate(y, j, ux, uy, uz, xsd)
        _record_push(records, g, t, j, push, c_before, c_after, mass[j], ux, extra_work)
    # b. the planned feet become the stance feet
    longest = 0.0
    for g in range(ngroup):
        j = group[g]
        _place_foot(records, g, j, foot, plan)
        xs, _ = span_deck(surf, y, span_position(surf, j, p, foot[j, 1]), end)
        _, _, _, n = _unit_leg(y, j, foot, xs)
        longest = max(longest, n)
    # c. heel strike: zero every leg-length rate, with the modal mass matrix
    phi = np.empty((p, nm))
    unit = np.empty((p, 4))  # u_x, u_y, u_z, c
    a = np.zeros((nm, nm))
    rhs = np.zeros(nm)
    dq = np.empty(nm)
    for k in range(nm):
        a[k, k] = surf[tail + MODE_FIELDS * k + M_MASS]
    for i in range(p):
        u = span_position(surf, i, p, foot[i, 1])
        for k in range(nm):
            phi[i, k] = span_phi(surf, k, u)
        xs, xsd = span_deck(surf, y, u, end)
        ux, uy, uz, _ = _unit_leg(y, i, foot, xs)
        c = _leg_rate(y, i, ux, uy, uz, xsd)
        unit[i, 0] = ux
        unit[i, 1] = uy
        unit[i, 2] = uz
        unit[i, 3] = c
        for k in range(nm):
            rhs[k] += mass[i] * phi[i, k] * ux * c
            for m2 in range(nm):
                a[k, m2] += mass[i] * phi[i, k] * phi[i, m2] * ux * ux
    solve_spd(a, rhs, dq)
    for i in range(p):
        ux = unit[i, 0]
        c = unit[i, 3]
        dx = 0.0
        for k in range(nm):
            dx += phi[i, k] * dq[k]
        _heel_impulse(y, i, dx * ux - c, ux, unit[i, 1], unit[i, 2], c, mass[i], group, ngroup,
                      records, extra_work)
    for k in range(nm):
        y[mode_slot(k, end) + 1] += dq[k]
    return longest

"""Individual walkers: every pedestrian one biped (P = N), arriving, falling and leaving one by one.

The crowd on the deck is integrated as in :mod:`mjbridge.analytic.fast` (one RK4 step of the
coupled bridge and walkers on the time grid ``t0 + k h``, quintic dense output, the same flow,
guards and controller), but a heel strike costs O(1) instead of O(P):

* **the event is one walker's**: walker j's push-off, foot change and heel strike are applied to
  j alone at the event time. The projection onto every stance leg's constraint needs the other
  walkers only through one aggregate, the added inertia ``A = sum_i m_i u_ix^2`` (taken at the
  start of the grid step): after the push-off every other stance leg's rate is
  ``-dXdot_push u_ix``, so ``dXdot = (m_j u_jx c_j - dXdot_push A') / (M + A' + m_j u_jx^2)``
  with ``A'`` the others' share -- the exact projection of :func:`hybrid.step_jump` to first
  order in the constraint drift;
* **walker j alone is re-integrated** from the event to the end of the grid step (one RK4 step
  of one walker) against the bridge trajectory of the step's dense output plus its own jump;
* **the bridge and every other walker take the event's effect at the end of the step**, in one
  O(P) pass per grid step whatever the number of events: the bridge velocity jump ``D`` at
  ``te`` moves the bridge by ``D (t1 - te)`` and ``D`` at ``t1``; a stance leg that keeps its
  length needs ``D u_ix`` along its unit leg ``u_i``, so each other walker takes
  ``(S_x u_ix u_i, S_v u_ix u_i)`` with ``S_x, S_v`` the step's summed position and velocity
  corrections. The change of walker j's own leg force on the deck over the rest of the step
  (new foot) enters ``S_x, S_v`` likewise, integrated with the trapezoid rule over the
  effective inertia ``M + A``;
* **mid-stance plans come after the step's heel strikes**: the controller senses the bridge
  velocity directly, so a walker planning at ``te`` sees the bridge (and its own body) with the
  jumps of the heel strikes earlier in the same step applied.

On a span of K modes (:mod:`mjbridge.surfaces.span`) the modes play the bridge's part through
the modal mass matrix: the deck under walker i is ``X_i = phi_i . q`` (``phi_i`` the shapes at
its stance foot, kept per walker and changed at its heel strikes), the added inertia is the
K x K matrix ``A = sum_i m_i u_ix^2 phi_i phi_i^T``, the push-off's reaction enters mode k as
``-m_j I u_jx phi_k(u_old) / M_k`` at the old foot, the projection solves
``(diag(M) + A' + m_j u_jx^2 phi_new phi_new^T) dq = m_j u_jx c_j phi_new - A' dq_push`` (the
exact :func:`hybrid.span_jump` to first order in the constraint drift), and the step's
corrections ``S_x, S_v`` are K-vectors that walker i takes as ``phi_i . S``. The bridge is
K = 1 with phi = 1, operation for operation.

The errors this makes against the exact event handling are of order ``(m/M)`` times an event's
velocity jump times ``h`` per event (the drift of the aggregates and the legs' directions over
one step); ``tests/test_individual.py`` measures them against :func:`fast.advance` (on a span:
``tests/test_span_biped.py``).

A walker who falls steps off the deck at the end of the grid step in which it fell (it is
recorded with its fall time and reason; the run goes on). Arrivals and departures happen on the
time grid (:func:`simulate_individual` resumes the compiled core after each).
"""

from __future__ import annotations

import contextlib
import math
import time
from functools import partial

import numba
import numpy as np
from tqdm import tqdm

from mjbridge import checkpoint, core, runcontrol
from mjbridge.analytic.fast import _candidate, _dacc, _dpos, _dvel, _jit_inline, rk4
from mjbridge.analytic.hybrid import (
    BRIDGE,
    SPAN,
    flow,
    measure_and_plan,
    solve_spd,
    walker_rates,
)
from mjbridge.core import (
    C_MEASURE,
    C_STEPEND,
    CT_FALL_BIPED,
    CT_FALL_REASON,
    CT_MIDSTANCES,
    CT_RK4,
    CT_SAMPLE,
    CT_STATUS,
    CT_STEPS,
    END_LEG_LENGTH,
    EV_FALL_HEIGHT,
    EV_FALL_TENSION,
    EV_MID,
    EV_NONE,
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
    FALL_HEIGHT,
    FALL_HEIGHT_LEVEL,
    FALL_REACH,
    FALL_STALLED,
    FALL_TENSION,
    G_TIME,
    MEASURE_MIDSTANCE,
    MEASURE_STEP_END,
    NB,
    NCTR,
    NFOOT,
    ST_CAPACITY,
    ST_DONE,
    ST_FELL,
    ST_RUNNING,
    STALL_STEPS,
    CrowdModel,
    CrowdState,
)
from mjbridge.crowd import (
    Schedule,
    arrival_state,
    check_individual,
    draw_walkers,
    grid_time,
    initial_state,
    onset_stop_time,
    onset_watch,
)
from mjbridge.onset import ONSET_FOUND
from mjbridge.params import Scenario
from mjbridge.result import Fall, Result
from mjbridge.surfaces import SURF_KIND
from mjbridge.surfaces.bridge import S_MASS
from mjbridge.surfaces.span import (
    M_MASS,
    MODE_FIELDS,
    S_NMODES,
    S_TAIL,
    mode_slot,
    span_extra,
    span_phi,
    span_position,
)

_jit = numba.njit(cache=True, fastmath=False)
FS_T = 0  # slot of the time in ``fstate``


@_jit
def _leg(w, fx, fy, xs):
    """Unit leg ``u`` and length of a walker state ``w`` (6,) with foot (fx, fy)."""
    rx = w[0] - fx - xs
    ry = w[1] - fy
    rz = w[2]
    n = math.sqrt(rx * rx + ry * ry + rz * rz)
    return rx / n, ry / n, rz / n, n


@_jit
def _shape_row(surf, span, j, p, foot_y, out):
    """The deck's coordinates' weights at walker ``j``'s foot at forward ``foot_y`` into ``out``
    (K,): phi_k(u_j) on a span, 1 (the bridge's one coordinate) on the bridge."""
    if span:
        u = span_position(surf, j, p, foot_y)
        for k in range(out.shape[0]):
            out[k] = span_phi(surf, k, u)
    else:
        out[0] = 1.0


@_jit_inline
def _deck_x(Y, hs, s, ph, slot):
    """The deck under a foot of weights ``ph`` on the step's dense output at fraction ``s``:
    ``sum_k ph_k q_k`` (``slot``: each coordinate's index in the state)."""
    x = 0.0
    for k in range(ph.shape[0]):
        x += ph[k] * _dpos(Y, hs, s, slot[k], slot[k] + 1)
    return x


@_jit_inline
def _deck_v(Y, hs, s, ph, slot):
    """The rate of :func:`_deck_x`."""
    v = 0.0
    for k in range(ph.shape[0]):
        v += ph[k] * _dvel(Y, hs, s, slot[k], slot[k] + 1)
    return v


@_jit_inline
def _deck_a(Y, hs, s, ph, slot):
    """The acceleration of :func:`_deck_x`."""
    a = 0.0
    for k in range(ph.shape[0]):
        a += ph[k] * _dacc(Y, hs, s, slot[k], slot[k] + 1)
    return a


@_jit_inline
def _deck_at(Y, row, ph, slot):
    """``sum_k ph_k q_k`` at a step end, ``row`` 0 (start) or 2 (end), without interpolation."""
    x = 0.0
    for k in range(ph.shape[0]):
        x += ph[k] * Y[row, slot[k]]
    return x


@_jit_inline
def _dot(a, b):
    x = 0.0
    for k in range(a.shape[0]):
        x += a[k] * b[k]
    return x


@_jit
def _solve(inertia, b, a_work, b_work, x):
    """x = inertia^-1 b (K x K, symmetric positive definite; ``inertia`` and ``b`` kept)."""
    a_work[:, :] = inertia
    b_work[:] = b
    solve_spd(a_work, b_work, x)


@_jit
def _walker_rk4(w, fx, fy, te, dt, t0, hs, Y, out, k1, k2, k3, k4, tmp, xs_shift, xsd_shift,
                ph, slot):
    """One RK4 step of one walker from ``te`` to ``te + dt`` on the step's deck trajectory.

    The deck under its foot (weights ``ph``, :func:`_deck_x`) moves as the step's dense output
    plus ``xs_shift + xsd_shift (t - te)``. Returns the leg force factor lam at the end.
    """
    for i in range(6):
        tmp[i] = w[i]
    nodes = (0.0, 0.5, 0.5, 1.0)
    for st in range(4):
        tc = te + nodes[st] * dt
        s = (tc - t0) / hs
        xs = _deck_x(Y, hs, s, ph, slot) + xs_shift + xsd_shift * (tc - te)
        xsd = _deck_v(Y, hs, s, ph, slot) + xsd_shift
        xsdd = _deck_a(Y, hs, s, ph, slot)
        if st == 0:
            walker_rates(tmp, 0, fx, fy, xs, xsd, xsdd, k1)
            for i in range(6):
                tmp[i] = w[i] + 0.5 * dt * k1[i]
        elif st == 1:
            walker_rates(tmp, 0, fx, fy, xs, xsd, xsdd, k2)
            for i in range(6):
                tmp[i] = w[i] + 0.5 * dt * k2[i]
        elif st == 2:
            walker_rates(tmp, 0, fx, fy, xs, xsd, xsdd, k3)
            for i in range(6):
                tmp[i] = w[i] + dt * k3[i]
        else:
            walker_rates(tmp, 0, fx, fy, xs, xsd, xsdd, k4)
    for i in range(6):
        out[i] = w[i] + (dt / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    t1 = te + dt
    s = (t1 - t0) / hs
    xs = _deck_x(Y, hs, s, ph, slot) + xs_shift + xsd_shift * dt
    xsd = _deck_v(Y, hs, s, ph, slot) + xsd_shift
    xsdd = _deck_a(Y, hs, s, ph, slot)
    return walker_rates(out, 0, fx, fy, xs, xsd, xsdd, k1), xs


@_jit
def advance(fstate, y, foot, plan, armed, t_hs, ids, mass, line_x, gait, surf, ctrl, h, t_stop,
            sample_dt, samp_t, samp_y, samp_foot, samp_plan, samp_armed, steps, ctr, falls,
            fall_reason, fall_time, extra_work):
    """Integrate the walkers on the deck from ``fstate[0]`` to ``t_stop``, a fall or a full log.

    Arrays as in :func:`mjbridge.analytic.fast.advance`, for the P walkers on the deck only
    (compact); ``ids`` maps them to walker numbers, which the samples (columns of the whole
    crowd, a span's modes 2..K and TMDs after them) and the footstep log use. ``fstate[0]`` and
    ``t_stop`` lie on the time grid of ``h`` and ``sample_dt`` is a whole number of grid steps.

    Args:
        falls: (P,) int64 output: 1 for each walker (compact index) that fell in the last step.
        fall_reason: (P,) int64 output: its ``core.FALL_*`` reason.
        fall_time: (P,) output: its fall time.
        extra_work: (P, 2) positive / negative work per unit mass done on each walker's stance
            leg by the other walkers' heel strikes (as in :func:`hybrid.step_jump`: an event's
            push-off ``d_push`` and deck jump ``D`` do ``-(phi_i . D) (phi_i . d_push)
            u_ix^2 / 2`` on leg i), taken with the legs at the end of the step; split by sign
            per event where the deck has one coordinate (bridge, one-mode span), per step
            (the step's sum on the leg) on a span of several modes. A stepping walker's entry
            goes into its footstep row and restarts at zero.

    Returns:
        The status (``ST_DONE``, ``ST_FELL`` after the step in which someone fell, or
        ``ST_CAPACITY``).
    """
    n = y.shape[0]
    p = mass.shape[0]
    kind = surf[SURF_KIND]
    span = kind == SPAN
    coupled = kind == BRIDGE or span  # a deck that moves with the walkers
    Y = np.empty((5, n))
    y0 = Y[0]
    f0 = Y[1]
    y1 = Y[2]
    f1 = Y[3]
    dy = Y[4]
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    tmp = np.empty(n)
    lam0 = np.empty(p)
    lam1 = np.empty(p)
    lamw = np.empty(p)
    # the deck's coordinates: the bridge's X, or a span's K modes (M_k the modal masses)
    nm = int(surf[S_NMODES]) if span else 1
    wend = n - span_extra(surf) if span else n  # 2 + 6P, where a span's modes 2..K begin
    slot = np.zeros(nm, dtype=np.int64)
    m_deck = np.empty(nm)
    for k in range(nm):
        if span:
            slot[k] = mode_slot(k, wend)
            m_deck[k] = surf[int(surf[S_TAIL]) + MODE_FIELDS * k + M_MASS]
        else:
            m_deck[k] = surf[S_MASS]
    phi = np.empty((p, nm))  # each walker's weights at its stance foot, and at its planned one
    phi_plan = np.empty((p, nm))
    for j in range(p):
        _shape_row(surf, span, j, p, foot[j, 1], phi[j])
        _shape_row(surf, span, j, p, plan[j, 1], phi_plan[j])
    ph_new = np.empty(nm)
    added = np.zeros((nm, nm))  # the walkers' added inertia on the deck's coordinates
    inertia = np.empty((nm, nm))
    amat = np.empty((nm, nm))
    a_work = np.empty((nm, nm))
    b_work = np.empty(nm)
    rhs = np.empty(nm)
    sol = np.empty(nm)
    q_push = np.empty(nm)
    q_jump = np.empty(nm)
    df0 = np.empty(nm)
    df1 = np.empty(nm)
    s_v = np.zeros(nm)
    s_x = np.zeros(nm)
    own_v = np.zeros((p, nm))
    own_x = np.zeros((p, nm))
    own_pos = np.zeros(p)  # the work of a walker's own events in the step (not on its own leg)
    own_neg = np.zeros(p)
    several = nm > 1  # the other legs' work of a step as a K x K form (extra_work)
    ev_form = np.zeros((nm, nm))
    own_form = np.zeros((p, nm, nm)) if several else np.zeros((1, nm, nm))
    stepped = np.zeros(p, dtype=np.int64)
    mid_j = np.zeros(p, dtype=np.int64)  # the step's mid-stance events: walker, fraction
    mid_s = np.zeros(p)
    hs_t = np.zeros(p)  # the step's heel strikes: time, deck jump, rate of its force change
    hs_jump = np.zeros((p, nm))
    hs_rate = np.zeros((p, nm))
    w = np.empty(6)
    wout = np.empty(6)
    a1 = np.empty(6)
    a2 = np.empty(6)
    a3 = np.empty(6)
    a4 = np.empty(6)
    atmp = np.empty(6)
    # time on the grid by an integer count, so that samples and stops never drift off it
    gi = int(round(fstate[FS_T] / h))
    gi_stop = int(round(t_stop / h))
    every = max(int(round(sample_dt / h)), 1)
    t0 = gi * h
    y0[:] = y
    measure = ctrl[C_MEASURE]
    ctr[CT_STATUS] = ST_RUNNING
    quick_scan = measure == MEASURE_MIDSTANCE and ctrl[C_STEPEND] == END_LEG_LENGTH
    samp_extra = 2 + NB * samp_foot.shape[1]  # a span's modes 2..K and TMDs in the samples
    while True:
        if gi >= gi_stop:
            ctr[CT_STATUS] = ST_DONE
            break
        if ctr[CT_STEPS] + p > steps.shape[0]:
            ctr[CT_STATUS] = ST_CAPACITY
            break
        # samples on the grid: the state at the start of the step
        k = ctr[CT_SAMPLE]
        if k < samp_t.shape[0] and k * every <= gi:
            samp_t[k] = k * sample_dt
            samp_y[k, 0] = y0[0]
            samp_y[k, 1] = y0[1]
            for i in range(wend, n):
                samp_y[k, samp_extra + i - wend] = y0[i]
            for j in range(p):
                b = 2 + NB * j
                c = 2 + NB * ids[j]
                for q in range(NB):
                    samp_y[k, c + q] = y0[b + q]
                samp_foot[k, ids[j], 0] = foot[j, 0]
                samp_foot[k, ids[j], 1] = foot[j, 1]
                samp_plan[k, ids[j], 0] = plan[j, 0]
                samp_plan[k, ids[j], 1] = plan[j, 1]
                samp_armed[k, ids[j]] = armed[j]
            ctr[CT_SAMPLE] = k + 1
        hs = h
        t1 = (gi + 1) * h
        flow(t0, y0, foot, mass, surf, f0, lam0, phi)
        rk4(t0, y0, f0, hs, foot, mass, surf, y1, dy, k2, k3, k4, tmp, lamw, phi)
        flow(t1, y1, foot, mass, surf, f1, lam1, phi)
        ctr[CT_RK4] += 1
        # the walkers' added inertia, at the start of the step
        if coupled:
            for r in range(nm):
                for c in range(nm):
                    added[r, c] = 0.0
            for j in range(p):
                b = 2 + NB * j
                rx = y0[b] - foot[j, 0] - _deck_at(Y, 0, phi[j], slot)
                ry = y0[b + 1] - foot[j, 1]
                rz = y0[b + 2]
                wj = mass[j] * rx * rx / (rx * rx + ry * ry + rz * rz)
                for r in range(nm):
                    for c in range(nm):
                        added[r, c] += wj * phi[j, r] * phi[j, c]
            for r in range(nm):
                for c in range(nm):
                    inertia[r, c] = added[r, c]
                inertia[r, r] = m_deck[r] + added[r, r]
        for r in range(nm):
            s_v[r] = 0.0
            s_x[r] = 0.0
        if several:
            for r in range(nm):
                for c in range(nm):
                    ev_form[r, c] = 0.0
        ev_pos = 0.0  # the step's events' work on the other legs, per unit (phi u_ix)^2
        ev_neg = 0.0
        nfell = 0
        nmid = 0
        nheel = 0
        for j in range(p):
            s_lo = 0.0
            b = 2 + NB * j
            if quick_scan:
                # The guards' values at both ends of the step, as _candidate tests them: no
                # sign there, no event this step (a call per walker and step would cost more
                # than the step's integration).
                maybe = (Y[0, b + 2] <= FALL_HEIGHT_LEVEL or Y[2, b + 2] <= FALL_HEIGHT_LEVEL
                         or lam0[j] < 0.0 or lam1[j] < 0.0)
                if not maybe and armed[j] == 0:
                    maybe = Y[0, b + 1] - foot[j, 1] <= 0.0 < Y[2, b + 1] - foot[j, 1]
                elif not maybe:  # hybrid.heel_strike_guard, written out (no call)
                    xa = _deck_at(Y, 0, phi_plan[j], slot) if coupled else 0.0
                    xb = _deck_at(Y, 2, phi_plan[j], slot) if coupled else 0.0
                    ga = ((Y[0, b] - plan[j, 0] - xa) ** 2 + (Y[0, b + 1] - plan[j, 1]) ** 2
                          + Y[0, b + 2] ** 2 - 1.0)
                    gb = ((Y[2, b] - plan[j, 0] - xb) ** 2 + (Y[2, b + 1] - plan[j, 1]) ** 2
                          + Y[2, b + 2] ** 2 - 1.0)
                    maybe = ga <= 0.0 or gb <= 0.0
                if not maybe:
                    continue
            while True:
                s, ev = _candidate(j, s_lo, t0, hs, Y, lam0, lam1, foot, plan, armed, t_hs,
                                   gait, surf, ctrl)
                if ev == EV_NONE or s > 1.0:
                    break
                te = t0 + s * hs
                xs = _deck_x(Y, hs, s, phi[j], slot) if coupled else 0.0
                xsd = _deck_v(Y, hs, s, phi[j], slot) if coupled else 0.0
                if ev == EV_MID:  # planned below, once the step's heel strikes are known
                    mid_j[nmid] = j
                    mid_s[nmid] = s
                    nmid += 1
                    break
                if ev == EV_FALL_HEIGHT or ev == EV_FALL_TENSION:
                    fall_time[j] = te
                    falls[j] = 1
                    fall_reason[j] = FALL_HEIGHT if ev == EV_FALL_HEIGHT else FALL_TENSION
                    nfell += 1
                    break
                # EV_HEEL: walker j steps at te
                for q in range(3):
                    w[q] = _dpos(Y, hs, s, b + q, b + q + 3)
                    w[q + 3] = _dvel(Y, hs, s, b + q, b + q + 3)
                if measure == MEASURE_STEP_END:
                    measure_and_plan(j, w[0], w[1], w[3], w[4], xs, xsd, foot, line_x, gait,
                                     ctrl, plan)
                    _shape_row(surf, span, j, p, plan[j, 1], phi_plan[j])
                fx0 = foot[j, 0]
                fy0 = foot[j, 1]
                xsdd = _deck_a(Y, hs, s, phi[j], slot) if coupled else 0.0
                lam_old = walker_rates(w, 0, fx0, fy0, xs, xsd, xsdd, a1)
                f_old_te = -mass[j] * lam_old * (w[0] - fx0 - xs)
                # a. push-off along the old leg; the deck takes its reaction at the old foot
                ux, uy, uz, _ = _leg(w, fx0, fy0, xs)
                c_before = ux * (w[3] - xsd) + uy * w[4] + uz * w[5]
                push = plan[j, 2]
                w[3] += push * ux
                w[4] += push * uy
                w[5] += push * uz
                for r in range(nm):
                    q_push[r] = -mass[j] * push * ux * phi[j, r] / m_deck[r] if coupled else 0.0
                d_push = _dot(phi[j], q_push)
                c_after = ux * (w[3] - xsd - d_push) + uy * w[4] + uz * w[5]
                row = ctr[CT_STEPS]
                steps[row, F_TIME] = te
                steps[row, F_BIPED] = ids[j]
                steps[row, F_PUSH] = push
                steps[row, F_PUSH_WORK] = push * 0.5 * (c_before + c_after)
                steps[row, F_PUSH_LATERAL] = -mass[j] * push * ux
                steps[row, F_EXTRA_POS] = extra_work[j, 0]
                steps[row, F_EXTRA_NEG] = extra_work[j, 1]
                extra_work[j, 0] = 0.0
                extra_work[j, 1] = 0.0
                # b. the planned foot becomes the stance foot
                foot[j, 0] = plan[j, 0]
                foot[j, 1] = plan[j, 1]
                steps[row, F_FOOT_X] = plan[j, 0]
                steps[row, F_FOOT_Y] = plan[j, 1]
                for r in range(nm):
                    ph_new[r] = phi_plan[j, r]
                xs_n = xs
                xsd_n = xsd
                xsdd_n = xsdd
                if span:  # the deck under the new foot
                    xs_n = _deck_x(Y, hs, s, ph_new, slot)
                    xsd_n = _deck_v(Y, hs, s, ph_new, slot)
                    xsdd_n = _deck_a(Y, hs, s, ph_new, slot)
                # c. heel strike: the new leg's rate and every other stance leg's rate zero,
                # the others' through their added inertia (module docstring)
                ux, uy, uz, longest = _leg(w, foot[j, 0], foot[j, 1], xs_n)
                d_push_n = _dot(ph_new, q_push) if span else d_push
                c = ux * (w[3] - xsd_n - d_push_n) + uy * w[4] + uz * w[5]
                jump_n = 0.0
                if coupled:
                    rxo = y0[b] - fx0 - _deck_at(Y, 0, phi[j], slot)
                    wj = mass[j] * rxo ** 2 / (rxo ** 2 + (y0[b + 1] - fy0) ** 2 + y0[b + 2] ** 2)
                    mj = mass[j] * ux * c
                    mu = mass[j] * ux * ux
                    for r in range(nm):
                        acc = 0.0
                        for cc in range(nm):
                            others = added[r, cc] - wj * phi[j, r] * phi[j, cc]
                            amat[r, cc] = others + mu * ph_new[r] * ph_new[cc]
                            acc += q_push[cc] * others
                        amat[r, r] = m_deck[r] + (added[r, r] - wj * phi[j, r] * phi[j, r]) \
                            + mu * ph_new[r] * ph_new[r]
                        rhs[r] = mj * ph_new[r] - acc
                    solve_spd(amat, rhs, sol)
                    d_proj = _dot(ph_new, sol)
                    for r in range(nm):
                        q_jump[r] = q_push[r] + sol[r]
                    jump_n = _dot(ph_new, q_jump)
                    dv = d_proj * ux - c
                else:
                    dv = -c
                w[3] += dv * ux
                w[4] += dv * uy
                w[5] += dv * uz
                steps[row, F_HEEL] = dv
                steps[row, F_HEEL_WORK] = 0.5 * dv * c
                steps[row, F_HEEL_LATERAL] = -mass[j] * dv * ux
                ctr[CT_STEPS] += 1
                armed[j] = 0
                t_hs[j] = te
                if ctrl[C_STEPEND] != END_LEG_LENGTH and longest > 1.0 + 1e-9:
                    fall_time[j] = te
                    falls[j] = 1
                    fall_reason[j] = FALL_REACH
                    nfell += 1
                # walker j alone from te to the end of the step, with its own jump of the deck
                dt = t1 - te
                f_new_te = 0.0
                if coupled:
                    lam_new = walker_rates(w, 0, foot[j, 0], foot[j, 1], xs_n, xsd_n + jump_n,
                                           xsdd_n, a1)
                    f_new_te = -mass[j] * lam_new * (w[0] - foot[j, 0] - xs_n)
                if dt > 0.0:
                    lam_end, xs1 = _walker_rk4(w, foot[j, 0], foot[j, 1], te, dt, t0, hs, Y, wout,
                                               a1, a2, a3, a4, atmp, 0.0, jump_n, ph_new, slot)
                else:
                    for q in range(6):
                        wout[q] = w[q]
                    lam_end = lam_new if coupled else 0.0
                    xs1 = xs_n
                for q in range(6):
                    y1[b + q] = wout[q]
                if coupled:
                    # j's leg force on the deck over the rest of the step: new foot minus old,
                    # each mode weighted at the foot, over the deck's effective inertia
                    f_new_t1 = -mass[j] * lam_end * (wout[0] - foot[j, 0] - xs1)
                    f_old_t1 = -mass[j] * lam1[j] * (Y[2, b] - fx0 - _deck_at(Y, 2, phi[j], slot))
                    for r in range(nm):
                        df0[r] = ph_new[r] * f_new_te - phi[j, r] * f_old_te
                        df1[r] = ph_new[r] * f_new_t1 - phi[j, r] * f_old_t1
                    for r in range(nm):
                        rhs[r] = 0.5 * dt * (df0[r] + df1[r])
                    _solve(inertia, rhs, a_work, b_work, sol)
                    for r in range(nm):
                        s_v[r] += q_jump[r] + sol[r]
                        own_v[j, r] = q_jump[r]
                        own_x[j, r] = q_jump[r] * dt
                    for r in range(nm):
                        rhs[r] = dt * dt * (df0[r] / 3.0 + df1[r] / 6.0)
                    _solve(inertia, rhs, a_work, b_work, sol)
                    for r in range(nm):
                        s_x[r] += q_jump[r] * dt + sol[r]
                    _solve(inertia, df0, a_work, b_work, sol)
                    for r in range(nm):
                        hs_jump[nheel, r] = q_jump[r]
                        hs_rate[nheel, r] = sol[r]
                    if several:  # -(phi.D)(phi.d_push)/2 as a symmetric form
                        for r in range(nm):
                            for cc in range(nm):
                                f = -0.25 * (q_jump[r] * q_push[cc] + q_push[r] * q_jump[cc])
                                ev_form[r, cc] += f
                                own_form[j, r, cc] = f
                    else:
                        work = -0.5 * q_jump[0] * q_push[0]
                        if work > 0.0:
                            ev_pos += work
                            own_pos[j] += work
                        else:
                            ev_neg += work
                            own_neg[j] += work
                    stepped[j] = 1
                    hs_t[nheel] = te
                    nheel += 1
                    for r in range(nm):
                        phi[j, r] = ph_new[r]
                break
        # Mid-stance plans: the controller senses the deck and its own body with the heel
        # strikes earlier in the step applied (the deck velocity enters the plan directly).
        for m in range(nmid):
            j = mid_j[m]
            s = mid_s[m]
            b = 2 + NB * j
            te = t0 + s * hs
            xs = _deck_x(Y, hs, s, phi[j], slot) if coupled else 0.0
            xsd = _deck_v(Y, hs, s, phi[j], slot) if coupled else 0.0
            bx = _dpos(Y, hs, s, b, b + 3)
            by = _dpos(Y, hs, s, b + 1, b + 4)
            bxd = _dvel(Y, hs, s, b, b + 3)
            byd = _dvel(Y, hs, s, b + 1, b + 4)
            dv = 0.0
            dx = 0.0
            for e in range(nheel):
                if hs_t[e] < te:
                    lag = te - hs_t[e]
                    for r in range(nm):
                        dv += phi[j, r] * (hs_jump[e, r] + hs_rate[e, r] * lag)
                        dx += phi[j, r] * (hs_jump[e, r] * lag + 0.5 * hs_rate[e, r] * lag * lag)
            if dv != 0.0 or dx != 0.0:
                rx = bx - foot[j, 0] - xs
                ry = by - foot[j, 1]
                rz = _dpos(Y, hs, s, b + 2, b + 5)
                fx_ = rx / (rx * rx + ry * ry + rz * rz)
                bx += dx * fx_ * rx
                by += dx * fx_ * ry
                bxd += dv * fx_ * rx
                byd += dv * fx_ * ry
                xs += dx
                xsd += dv
            measure_and_plan(j, bx, by, bxd, byd, xs, xsd, foot, line_x, gait, ctrl, plan)
            _shape_row(surf, span, j, p, plan[j, 1], phi_plan[j])
            armed[j] = 1
            ctr[CT_MIDSTANCES] += 1
            # The rest of the step for this walker: a fall is taken here; a heel strike this
            # soon after mid-stance (the step lasts some 170 grid steps) at the next step's start.
            s2, ev = _candidate(j, s, t0, hs, Y, lam0, lam1, foot, plan, armed, t_hs, gait,
                                surf, ctrl)
            if s2 <= 1.0 and (ev == EV_FALL_HEIGHT or ev == EV_FALL_TENSION):
                fall_time[j] = t0 + s2 * hs
                falls[j] = 1
                fall_reason[j] = FALL_HEIGHT if ev == EV_FALL_HEIGHT else FALL_TENSION
                nfell += 1
        # the deck and every stance leg take the step's corrections
        if coupled and nheel > 0:
            for j in range(p):
                b = 2 + NB * j
                cv = 0.0
                cx = 0.0
                for r in range(nm):
                    if stepped[j] == 1:
                        cv += phi[j, r] * (s_v[r] - own_v[j, r])
                        cx += phi[j, r] * (s_x[r] - own_x[j, r])
                    else:
                        cv += phi[j, r] * s_v[r]
                        cx += phi[j, r] * s_x[r]
                rx = y1[b] - foot[j, 0] - _deck_at(Y, 2, phi[j], slot)
                ry = y1[b + 1] - foot[j, 1]
                rz = y1[b + 2]
                r2 = rx * rx + ry * ry + rz * rz
                fx_ = rx / r2
                if several:
                    wq = 0.0
                    for r in range(nm):
                        for cc in range(nm):
                            f = ev_form[r, cc]
                            if stepped[j] == 1:
                                f -= own_form[j, r, cc]
                            wq += phi[j, r] * f * phi[j, cc]
                    if wq > 0.0:
                        extra_work[j, 0] += wq * fx_ * rx
                    else:
                        extra_work[j, 1] += wq * fx_ * rx
                else:
                    wp = ev_pos
                    wn = ev_neg
                    if stepped[j] == 1:
                        wp -= own_pos[j]
                        wn -= own_neg[j]
                    extra_work[j, 0] += wp * phi[j, 0] * phi[j, 0] * fx_ * rx
                    extra_work[j, 1] += wn * phi[j, 0] * phi[j, 0] * fx_ * rx
                own_pos[j] = 0.0
                own_neg[j] = 0.0
                stepped[j] = 0
                y1[b] += cx * fx_ * rx
                y1[b + 1] += cx * fx_ * ry
                y1[b + 2] += cx * fx_ * rz
                y1[b + 3] += cv * fx_ * rx
                y1[b + 4] += cv * fx_ * ry
                y1[b + 5] += cv * fx_ * rz
            for r in range(nm):
                y1[slot[r]] += s_x[r]
                y1[slot[r] + 1] += s_v[r]
        gi += 1
        t0 = t1
        y0[:] = y1
        for j in range(p):
            if t0 - t_hs[j] > STALL_STEPS * gait[j, G_TIME] and falls[j] == 0:
                fall_time[j] = t0
                falls[j] = 1
                fall_reason[j] = FALL_STALLED
                nfell += 1
        if nfell > 0:
            ctr[CT_STATUS] = ST_FELL
            ctr[CT_FALL_BIPED] = nfell  # here: how many fell in the step (``falls`` says who)
            ctr[CT_FALL_REASON] = 0
            break
    fstate[FS_T] = t0
    y[:] = y0
    return ctr[CT_STATUS]


class _Deck:
    """The walkers on the deck, compact (capacity P), and the bookkeeping of who is where."""

    def __init__(self, model: CrowdModel, template: CrowdState):
        p = model.groups
        self.model = model
        self.template = template
        self.n = 0
        self.y = np.zeros(2 + NB * p)
        self.y[:2] = template.y[:2]
        self.foot = np.zeros((p, 2))
        self.plan = np.zeros((p, 3))
        self.armed = np.zeros(p, dtype=np.int64)
        self.t_hs = np.zeros(p)
        self.extra_work = np.zeros((p, 2))
        self.left_work = np.zeros((p, 2))  # by walker number: the account of those who left
        self.ids = np.zeros(p, dtype=np.int64)
        self.mass = np.zeros(p)
        self.line_x = np.zeros(p)
        self.gait = np.zeros((p, core.NGAIT))

    def add(self, k: int, t: float) -> None:
        """Walker ``k`` steps onto the deck at ``t`` (:func:`arrival_state`)."""
        i = self.n
        b = 2 + NB * i
        (self.y[b:b + NB], self.foot[i], self.plan[i], self.armed[i],
         self.t_hs[i]) = arrival_state(self.model, self.template, k, t, float(self.y[0]))
        self.ids[i] = k
        self.extra_work[i] = 0.0
        self.mass[i] = self.model.mass[k]
        self.line_x[i] = self.model.line_x[k]
        self.gait[i] = self.model.gait[k]
        self.n += 1

    def remove(self, keep: np.ndarray) -> None:
        """Keep only the compact walkers where ``keep`` (first ``n`` entries) is true."""
        n = self.n
        idx = np.flatnonzero(keep[:n])
        gone = np.flatnonzero(~keep[:n].astype(bool))
        self.left_work[self.ids[gone]] = self.extra_work[gone]
        m = idx.size
        body = self.y[2:2 + NB * n].reshape(n, NB)[idx].ravel()
        self.y[2:2 + NB * m] = body
        for name in ("foot", "plan", "armed", "t_hs", "ids", "mass", "line_x", "gait",
                     "extra_work"):
            arr = getattr(self, name)
            arr[:m] = arr[:n][idx]
        self.n = m

    def views(self):
        n = self.n
        return (self.y[:2 + NB * n], self.foot[:n], self.plan[:n], self.armed[:n],
                self.t_hs[:n], self.ids[:n], self.mass[:n], self.line_x[:n], self.gait[:n])


def simulate_individual(scenario: Scenario, *, progress: bool = False,
                        model: CrowdModel | None = None, state: CrowdState | None = None,
                        arrivals: np.ndarray | None = None) -> Result:
    """Run a crowd of individual walkers (``scenario.walkers``) on the analytic engine.

    Args:
        scenario: what to run.
        progress: a progress bar on stderr.
        model, state, arrivals: walkers, their state at their arrival (time measured from it;
            the bridge's from t = 0) and arrival times, instead of the scenario's draws (e.g. a
            P-group model, to compare with the exact event handling of :mod:`fast`).
    """
    h = scenario.run.timestep
    duration = scenario.run.duration
    dt = scenario.run.sample_interval
    check_individual(scenario)
    rng = scenario.rng()
    own = model is None  # the scenario's own walkers (only such a run checkpoints)
    if model is None:
        model, arrivals = draw_walkers(scenario, rng)
        state = initial_state(scenario, model, rng)
    p = model.groups
    n_samples = int(math.floor(duration / dt + 1e-9)) + 1
    on_deck = np.clip(duration - arrivals, 0.0, None)
    f_max = model.gait[:, core.G_TIME]
    capacity = int(np.sum(on_deck / f_max) * 1.1) + 8 * p + 64
    samp_t = np.zeros(n_samples)
    samp_y = np.full((n_samples, 2 + NB * p), np.nan)
    samp_foot = np.full((n_samples, p, 2), np.nan)
    samp_plan = np.full((n_samples, p, 2), np.nan)
    samp_armed = np.zeros((n_samples, p), dtype=np.int64)
    steps = np.zeros((capacity, NFOOT))
    ctr = np.zeros(NCTR, dtype=np.int64)
    deck = _Deck(model, state)
    schedule = Schedule(arrivals, scenario.walkers.departures, h)
    falls: list[Fall] = []
    fell = np.zeros(p, dtype=np.int64)
    reason = np.zeros(p, dtype=np.int64)
    fall_t = np.zeros(p)
    fstate = np.zeros(2)
    session = checkpoint.session_for(scenario) if own else None
    t = 0.0
    wall0 = 0.0
    if session is not None and session.resume is not None:
        t, wall0, steps = _restore(session.loaded(CHECKPOINT_KIND), deck, schedule, falls,
                                   samp_t, samp_y, samp_foot, samp_plan, samp_armed, steps, ctr)
    watch = onset_watch(scenario)  # walkers.stop_at_onset (a resumed run's samples fed again)
    stopped = watch is not None and _feed(watch, samp_t, samp_y, ctr, falls)
    bar = None
    if progress:
        bar = tqdm(total=round(duration), unit="t", desc="simulate", leave=False, disable=None)
    start = time.perf_counter()
    saving = session is not None and session.path is not None
    try:
        with runcontrol.deferred() if saving else contextlib.nullcontext() as held:
            while not stopped:
                came, gone = schedule.due(t)
                for k in came:
                    deck.add(k, t)
                for k in gone:
                    deck.remove(deck.ids[:deck.n] != k)
                if t >= duration - 1e-9 * h:
                    break
                # a call of about one work budget (runcontrol), on the grid: the same result
                t_stop = min(schedule.next_stop(duration),
                             grid_time(t + runcontrol.steps_per_call(deck.n) * h, h))
                if watch is not None:  # not past the next sample that may confirm the onset
                    t_stop = min(t_stop, onset_stop_time(watch, dt, h))
                fstate[0] = t
                status = advance(fstate, *deck.views()[:6], deck.mass[:deck.n],
                                 deck.line_x[:deck.n], deck.gait[:deck.n], model.surf,
                                 model.ctrl, h, t_stop, dt, samp_t, samp_y, samp_foot, samp_plan,
                                 samp_armed, steps, ctr, fell[:deck.n], reason[:deck.n],
                                 fall_t[:deck.n], deck.extra_work[:deck.n])
                t = float(fstate[0])
                if status == ST_CAPACITY:
                    steps = np.concatenate([steps, np.zeros_like(steps)])
                    continue
                if status == ST_FELL:
                    gone = np.flatnonzero(fell[:deck.n])
                    for i in gone:
                        k = int(deck.ids[i])
                        falls.append(Fall(k, float(fall_t[i]),
                                          core.FALL_REASONS[int(reason[i])]))
                        schedule.fell(k)
                    deck.remove(fell[:deck.n] == 0)
                    fell[:] = 0
                if watch is not None and _feed(watch, samp_t, samp_y, ctr, falls):
                    stopped = True  # the onset is confirmed at the last sample: the run ends
                    break
                if bar is not None and round(t) != bar.n:
                    bar.n = round(t)
                    bar.refresh()
                if held is not None:
                    session.pause_point(
                        held, CHECKPOINT_KIND, t, wall0 + time.perf_counter() - start,
                        partial(_checkpoint, t, deck, schedule, falls, samp_t, samp_y, samp_foot,
                                samp_plan, samp_armed, steps, ctr))
    finally:
        if bar is not None:
            bar.close()
    wall = wall0 + time.perf_counter() - start
    k = int(ctr[CT_SAMPLE])
    y_full = np.full(2 + NB * p, np.nan)
    y_full[:2] = deck.y[:2]
    for i in range(deck.n):
        c = 2 + NB * int(deck.ids[i])
        y_full[c:c + NB] = deck.y[2 + NB * i:2 + NB * (i + 1)]
    if k < n_samples and k * dt <= t + 1e-9:
        samp_t[k] = k * dt
        samp_y[k] = y_full
        ids = deck.ids[:deck.n]
        samp_foot[k, ids] = deck.foot[:deck.n]
        samp_plan[k, ids] = deck.plan[:deck.n, :2]
        samp_armed[k, ids] = deck.armed[:deck.n]
        k += 1
    falls.sort(key=lambda f: (f.time, f.biped))
    extra = deck.left_work.copy()
    extra[deck.ids[:deck.n]] = deck.extra_work[:deck.n]
    gone_at = np.full(p, np.nan)
    for walker, td in schedule.departed:
        gone_at[walker] = td
    footsteps = steps[:int(ctr[CT_STEPS])]  # in time order (a grid step logs walker by walker)
    stats = {"rk4_steps": int(ctr[CT_RK4]), "midstance_events": int(ctr[CT_MIDSTANCES]),
             "footsteps": int(ctr[CT_STEPS]), "timestep": h, "walkers": p,
             "departed": schedule.departed, "coupling": "individual"}
    return Result(
        scenario=scenario, engine="analytic", t=samp_t[:k].copy(), bridge_x=samp_y[:k, 0].copy(),
        bridge_v=samp_y[:k, 1].copy(), body=samp_y[:k, 2:].reshape(k, p, NB),
        foot=samp_foot[:k], next_foot=samp_plan[:k], planned=samp_armed[:k].astype(bool),
        footsteps=footsteps[np.argsort(footsteps[:, core.F_TIME], kind="stable")],
        step_frequencies=model.step_frequencies, step_lengths=model.step_lengths,
        masses=model.mass.copy(), line_x=model.line_x.copy(), extra_leg_work=extra,
        falls=falls, end_time=t, final_state=y_full, wall_seconds=wall, stats=stats,
        arrival_times=schedule.arrive_at.copy(), departure_times=gone_at,
        stop_reason=ONSET_FOUND if stopped else None)


def _feed(watch, samp_t, samp_y, ctr, falls: list[Fall]) -> bool:
    """Feed the onset watch the samples recorded since it was last fed; True once the onset
    is confirmed (at the last of them)."""
    n, k = watch.n, int(ctr[CT_SAMPLE])
    return watch.feed(samp_t[n:k], samp_y[n:k, 0], samp_y[n:k, 1], [f.time for f in falls])


CHECKPOINT_KIND = "analytic-individual"
_DECK = ("y", "foot", "plan", "armed", "t_hs", "ids", "mass", "line_x", "gait", "extra_work",
         "left_work")
_SAMPLES = ("t", "y", "foot", "plan", "armed")


def _checkpoint(t, deck, schedule, falls, samp_t, samp_y, samp_foot, samp_plan, samp_armed,
                steps, ctr) -> dict[str, np.ndarray]:
    """The arrays of an individual-walker run between two calls of :func:`advance`."""
    k, n = int(ctr[CT_SAMPLE]), int(ctr[CT_STEPS])
    out = {f"deck_{a}": getattr(deck, a) for a in _DECK}
    samples = dict(zip(_SAMPLES, (samp_t, samp_y, samp_foot, samp_plan, samp_armed),
                       strict=True))
    out.update({f"samp_{a}": v[:k] for a, v in samples.items()})
    out.update(
        t=np.array(t), deck_n=np.array(deck.n), steps=steps[:n], ctr=ctr,
        schedule=np.array([schedule.next_arrival, schedule.next_departure]),
        queue=np.array(schedule.queue, dtype=np.int64),
        departed=np.array(schedule.departed, dtype=float).reshape(-1, 2),
        **falls_arrays(falls))
    return out


def falls_arrays(falls: list[Fall]) -> dict[str, np.ndarray]:
    """A checkpoint's members for a run's falls so far (read back by :func:`falls_from`)."""
    return {"fall_biped": np.array([f.biped for f in falls], dtype=np.int64),
            "fall_time": np.array([f.time for f in falls], dtype=float),
            "fall_reason": np.array([core.FALL_REASONS.index(f.reason) for f in falls],
                                    dtype=np.int64)}


def falls_from(loaded, p: int) -> list[Fall]:
    """The falls of a checkpoint (:func:`falls_arrays`) of ``p`` walkers, each checked."""
    fb = loaded.array("fall_biped", (-1,), np.int64)
    ft = loaded.array("fall_time", fb.shape)
    fr = loaded.array("fall_reason", fb.shape, np.int64)
    if np.any((fr < 0) | (fr >= len(core.FALL_REASONS))) or np.any((fb < 0) | (fb >= p)):
        raise checkpoint.CheckpointError(f"{loaded.path}: damaged checkpoint (falls)")
    return [Fall(int(b), float(tf), core.FALL_REASONS[int(r)])
            for b, tf, r in zip(fb, ft, fr, strict=True)]


def _restore(loaded, deck, schedule, falls, samp_t, samp_y, samp_foot, samp_plan, samp_armed,
             steps, ctr):
    """Put a checkpoint (:func:`_checkpoint`) back; returns the time, the wall time so far and
    the footstep log."""
    for a in _DECK:
        cur = getattr(deck, a)
        cur[...] = loaded.array(f"deck_{a}", cur.shape, cur.dtype)
    p = deck.mass.shape[0]
    deck.n = int(loaded.array("deck_n", (), np.int64))
    c = loaded.array("ctr", ctr.shape, ctr.dtype)
    k, n = int(c[CT_SAMPLE]), int(c[CT_STEPS])
    if not (0 <= deck.n <= p and 0 <= k <= samp_t.shape[0] and n >= 0):
        raise checkpoint.CheckpointError(f"{loaded.path}: damaged checkpoint (counters)")
    for a, cur in zip(_SAMPLES, (samp_t, samp_y, samp_foot, samp_plan, samp_armed),
                      strict=True):
        cur[:k] = loaded.array(f"samp_{a}", (k, *cur.shape[1:]), cur.dtype)
    while steps.shape[0] < n:
        steps = np.concatenate([steps, np.zeros_like(steps)])
    steps[:n] = loaded.array("steps", (n, NFOOT))
    ctr[:] = c
    nxt = loaded.array("schedule", (2,), np.int64)
    schedule.next_arrival, schedule.next_departure = int(nxt[0]), int(nxt[1])
    schedule.queue = [int(q) for q in loaded.array("queue", (-1,), np.int64)]
    schedule.departed = [[int(w), float(td)] for w, td in loaded.array("departed", (-1, 2))]
    falls.extend(falls_from(loaded, p))
    t = float(loaded.array("t", ()))
    if t != loaded.t:
        raise checkpoint.CheckpointError(f"{loaded.path}: damaged checkpoint (times disagree)")
    return t, loaded.wall_seconds, steps

"""Fast path: compiled fixed-step RK4 with events located inside the step.

Each step integrates the whole crowd with classical RK4 (step ``h``). The step's quintic Hermite
interpolant serves as dense output: every position component is interpolated from its value,
velocity and acceleration (the flow) at both ends of the step (interpolation error O(h^6)), and
every velocity component is the derivative of that polynomial (O(h^5)), so the dense output is
as accurate as the RK4 step itself (local error O(h^5)).

* guards are evaluated on it per biped, so locating an event costs O(1) (a bracketed Illinois
  root search on a polynomial), never a re-integration of the crowd;
* a mid-stance event changes no state, so the controller is run on the interpolated state and
  the step goes on;
* a heel strike takes the crowd's state at the event from the dense output (O(1) per state
  component, no sub-step), applies the jump there and goes on from the event to the time grid
  ``t0 + k h``: the part of the step after the event joins the next grid step when it is
  shorter than ``MERGE * h``, so steps stay between ``(1 - MERGE) h`` and ``(1 + MERGE) h``
  and events do not add RK4 steps of the whole crowd (the grid is kept, events only move the
  step boundaries);
* a fall or a requested Poincare section ends the call: one RK4 sub-step of the crowd from the
  step start lands exactly on it (once per call).

Everything here is compiled with numba; :func:`advance` runs until a stop time, a fall, a
requested number of Poincare-section crossings or a full footstep log, and can be resumed, so the
Python wrapper can run long simulations in chunks (for a progress bar).
"""

from __future__ import annotations

import numba
import numpy as np

from mjbridge.analytic.hybrid import (
    BRIDGE,
    GROUND,
    SPAN,
    TREADMILL,
    flow,
    heel_strike_guard,
    height_guard,
    measure_and_plan,
    midstance_guard,
    step_end_target,
    step_jump,
)
from mjbridge.core import (
    C_MEASURE,
    C_STEPEND,
    CT_FALL_BIPED,
    CT_FALL_REASON,
    CT_MERGED,
    CT_MIDSTANCES,
    CT_RK4,
    CT_SAMPLE,
    CT_SECTIONS,
    CT_STATUS,
    CT_STEPS,
    CT_SUBSTEPS,
    END_DURATION,
    END_LEG_LENGTH,
    EV_FALL_HEIGHT,
    EV_FALL_TENSION,
    EV_HEEL,
    EV_MID,
    EV_NONE,
    EV_SECTION,
    F_BIPED,
    FALL_HEIGHT,
    FALL_REACH,
    FALL_STALLED,
    FALL_TENSION,
    G_TIME,
    GK_FORWARD,
    GK_GEOM,
    GK_HEIGHT,
    GK_MID,
    MEASURE_MIDSTANCE,
    MEASURE_STEP_END,
    NB,
    NFOOT,
    SIMULTANEOUS,
    ST_CAPACITY,
    ST_DONE,
    ST_FELL,
    ST_PAUSED,
    ST_RUNNING,
    ST_SECTION,
    STALL_STEPS,
)
from mjbridge.surfaces import SURF_KIND
from mjbridge.surfaces.span import S_NMODES, mode_slot, span_extra, span_phi, span_position
from mjbridge.surfaces.treadmill import prescribed_surface

_jit = numba.njit(cache=True, fastmath=False)
# Small helpers called in the innermost loops: inlined at numba's level.
_jit_inline = numba.njit(cache=True, fastmath=False, inline="always")

# After a heel strike, a rest of the step shorter than MERGE * h joins the next grid step.
MERGE = 0.4


@_jit
def _herm(Y, h, s, k):
    """Component ``k`` at fraction ``s`` of the step's cubic Hermite interpolant (the samples).

    The cubic from the state and its rate at both ends (error O(h^4)); kept for the output
    samples, whose convergence the tests pin down. Events use the quintic :func:`_dpos`.
    """
    s2 = s * s
    s3 = s2 * s
    return ((2.0 * s3 - 3.0 * s2 + 1.0) * Y[0, k] + (s3 - 2.0 * s2 + s) * h * Y[1, k]
            + (3.0 * s2 - 2.0 * s3) * Y[2, k] + (s3 - s2) * h * Y[3, k])


@_jit_inline
def _dpos(Y, h, s, kp, kv):
    """Position component ``kp`` (velocity ``kv``) of the step's dense output at fraction ``s``.

    The quintic Hermite polynomial that matches the position, its velocity and its acceleration
    (the flow) at both ends of the step. The increment is the one the RK4 step computed (before
    rounding), so that large positions (the forward coordinate grows like v t) lose no digits.

    Args:
        Y: the step, shape (5, 2 + 6P): state and flow at its start, state and flow at its end,
            and the RK4 increment (end state minus start state).
        h: step length [time units].
        s: fraction of the step in [0, 1].
        kp, kv: indices of the position and of its velocity in the state.
    """
    s2 = s * s
    s3 = s2 * s
    s4 = s3 * s
    s5 = s4 * s
    w3 = 10.0 * s3 - 15.0 * s4 + 6.0 * s5
    w1 = s - 6.0 * s3 + 8.0 * s4 - 3.0 * s5
    w4 = -4.0 * s3 + 7.0 * s4 - 3.0 * s5
    w2 = 0.5 * (s2 - 3.0 * s3 + 3.0 * s4 - s5)
    w5 = 0.5 * (s3 - 2.0 * s4 + s5)
    return (Y[0, kp] + w3 * Y[4, kp] + h * (w1 * Y[0, kv] + w4 * Y[2, kv])
            + h * h * (w2 * Y[1, kv] + w5 * Y[3, kv]))


@_jit_inline
def _dvel(Y, h, s, kp, kv):
    """Velocity component ``kv`` of the dense output: the derivative of :func:`_dpos`."""
    s2 = s * s
    s3 = s2 * s
    s4 = s3 * s
    d3 = 30.0 * (s2 - 2.0 * s3 + s4)
    d1 = 1.0 - 18.0 * s2 + 32.0 * s3 - 15.0 * s4
    d4 = -12.0 * s2 + 28.0 * s3 - 15.0 * s4
    d2 = 0.5 * (2.0 * s - 9.0 * s2 + 12.0 * s3 - 5.0 * s4)
    d5 = 0.5 * (3.0 * s2 - 8.0 * s3 + 5.0 * s4)
    return d3 * Y[4, kp] / h + d1 * Y[0, kv] + d4 * Y[2, kv] + h * (d2 * Y[1, kv] + d5 * Y[3, kv])


@_jit_inline
def _dacc(Y, h, s, kp, kv):
    """Acceleration of component ``kp`` on the dense output: the derivative of :func:`_dvel`."""
    s2 = s * s
    s3 = s2 * s
    e3 = 60.0 * (s - 3.0 * s2 + 2.0 * s3)
    e1 = -36.0 * s + 96.0 * s2 - 60.0 * s3
    e4 = -24.0 * s + 84.0 * s2 - 60.0 * s3
    e2 = 1.0 - 9.0 * s + 18.0 * s2 - 10.0 * s3
    e5 = 3.0 * s - 12.0 * s2 + 10.0 * s3
    return ((e3 * Y[4, kp] / h + e1 * Y[0, kv] + e4 * Y[2, kv]) / h
            + e2 * Y[1, kv] + e5 * Y[3, kv])


@_jit
def dense_state(t0, h, s, Y, surf, out):
    """The whole state at ``t0 + s h`` from the step's dense output, into ``out``."""
    out[0] = _dpos(Y, h, s, 0, 1)
    out[1] = _dvel(Y, h, s, 0, 1)
    kind = surf[SURF_KIND]
    end = Y.shape[1]
    if kind == SPAN:  # modes 2..K after the walkers
        end -= span_extra(surf)
        for i in range(end, Y.shape[1], 2):
            out[i] = _dpos(Y, h, s, i, i + 1)
            out[i + 1] = _dvel(Y, h, s, i, i + 1)
    for b in range(2, end, NB):
        for c in range(3):
            out[b + c] = _dpos(Y, h, s, b + c, b + c + 3)
            out[b + c + 3] = _dvel(Y, h, s, b + c, b + c + 3)
    if kind == TREADMILL:
        xs, xsd, _ = prescribed_surface(t0 + s * h, surf)
        out[0] = xs
        out[1] = xsd
    elif kind == GROUND:
        out[0] = 0.0
        out[1] = 0.0


@_jit_inline
def _span_deck(u, s, Y, h, surf):
    """Deck displacement and velocity at span position ``u`` on the step's dense output (the
    step's end points exactly at s = 0 and 1)."""
    end = Y.shape[1] - span_extra(surf)
    xs = 0.0
    xsd = 0.0
    for k in range(int(surf[S_NMODES])):
        f = span_phi(surf, k, u)
        i = mode_slot(k, end)
        if s == 1.0:
            xs += f * Y[2, i]
            xsd += f * Y[2, i + 1]
        elif s == 0.0:
            xs += f * Y[0, i]
            xsd += f * Y[0, i + 1]
        else:
            xs += f * _dpos(Y, h, s, i, i + 1)
            xsd += f * _dvel(Y, h, s, i, i + 1)
    return xs, xsd


@_jit
def _deck_at(j, foot_y, t, s, Y, h, foot, surf):
    """Surface displacement and velocity under biped ``j``'s foot at forward ``foot_y`` (a
    span's deck there; the one surface motion on the other kinds), at fraction ``s``."""
    if surf[SURF_KIND] == SPAN:
        return _span_deck(span_position(surf, j, foot.shape[0], foot_y), s, Y, h, surf)
    return _surface_at(t, s, Y, h, surf)


@_jit
def _surface_at(t, s, Y, h, surf):
    kind = surf[SURF_KIND]
    if kind == BRIDGE:
        return _dpos(Y, h, s, 0, 1), _dvel(Y, h, s, 0, 1)
    if kind == TREADMILL:
        xs, xsd, _ = prescribed_surface(t, surf)
        return xs, xsd
    return 0.0, 0.0


@_jit_inline
def _surface_x(t, s, Y, h, surf):
    kind = surf[SURF_KIND]
    if kind == BRIDGE:
        if s == 1.0:
            return Y[2, 0]
        if s == 0.0:
            return Y[0, 0]
        return _dpos(Y, h, s, 0, 1)
    if kind == TREADMILL:
        xs, _, _ = prescribed_surface(t, surf)
        return xs
    return 0.0


@_jit
def rk4(t, y, f0, h, foot, mass, surf, out, dy, k2, k3, k4, tmp, lam, shapes=None):
    """One classical RK4 step of size ``h`` from ``(t, y)`` with ``f0 = flow(t, y)``.

    Writes the new state to ``out`` and the increment ``out - y`` (before rounding) to ``dy``;
    ``shapes`` as for :func:`mjbridge.analytic.hybrid.flow`.
    """
    n = y.shape[0]
    hh = 0.5 * h
    for i in range(n):
        tmp[i] = y[i] + hh * f0[i]
    flow(t + hh, tmp, foot, mass, surf, k2, lam, shapes)
    for i in range(n):
        tmp[i] = y[i] + hh * k2[i]
    flow(t + hh, tmp, foot, mass, surf, k3, lam, shapes)
    for i in range(n):
        tmp[i] = y[i] + h * k3[i]
    flow(t + h, tmp, foot, mass, surf, k4, lam, shapes)
    for i in range(n):
        dy[i] = (h / 6.0) * (f0[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        out[i] = y[i] + dy[i]
    if surf[SURF_KIND] == TREADMILL:
        xs, xsd, _ = prescribed_surface(t + h, surf)
        out[0] = xs
        out[1] = xsd


@_jit_inline
def _guard(gk, j, s, t0, h, Y, foot, plan, gait, surf, ctrl):
    b = 2 + NB * j
    if gk == GK_MID:
        return midstance_guard(_dpos(Y, h, s, b + 1, b + 4), foot[j, 1])
    if gk == GK_HEIGHT:
        return height_guard(_dpos(Y, h, s, b + 2, b + 5))
    if gk == GK_FORWARD:
        by = _dpos(Y, h, s, b + 1, b + 4)
        return by - foot[j, 1] - step_end_target(j, foot, plan, gait, ctrl)
    if surf[SURF_KIND] == SPAN:  # the deck where the planned foot lands
        xs, _ = _span_deck(span_position(surf, j, foot.shape[0], plan[j, 1]), s, Y, h, surf)
    else:
        xs = _surface_x(t0 + s * h, s, Y, h, surf)
    if s == 1.0:  # the step ends: no interpolation
        return heel_strike_guard(Y[2, b], Y[2, b + 1], Y[2, b + 2], xs, plan[j, 0], plan[j, 1])
    if s == 0.0:
        return heel_strike_guard(Y[0, b], Y[0, b + 1], Y[0, b + 2], xs, plan[j, 0], plan[j, 1])
    return heel_strike_guard(
        _dpos(Y, h, s, b, b + 3), _dpos(Y, h, s, b + 1, b + 4),
        _dpos(Y, h, s, b + 2, b + 5), xs, plan[j, 0], plan[j, 1],
    )


@_jit
def _root(gk, j, a, b, ga, gb, t0, h, Y, foot, plan, gait, surf, ctrl):
    """Illinois (modified regula falsi) root of a guard on the interpolant, s in [a, b]."""
    side = 0
    for _ in range(100):
        if b - a <= 1e-15:
            break
        c = (a * gb - b * ga) / (gb - ga)
        if not (a < c < b):
            c = 0.5 * (a + b)
        gc = _guard(gk, j, c, t0, h, Y, foot, plan, gait, surf, ctrl)
        if gc == 0.0:
            return c
        if (gc > 0.0) == (gb > 0.0):
            b = c
            gb = gc
            if side == -1:
                ga *= 0.5
            side = -1
        else:
            a = c
            ga = gc
            if side == 1:
                gb *= 0.5
            side = 1
    return a if abs(ga) < abs(gb) else b


@_jit_inline
def _candidate(j, s_lo, t0, h, Y, lam0, lam1, foot, plan, armed, t_hs, gait,
               surf, ctrl):
    """Earliest event of biped ``j`` in [s_lo, 1] of the step: ``(s, kind)``; s = 2 if none."""
    b = 2 + NB * j
    best = 2.0
    kind = EV_NONE
    # Falls: height on the interpolant, leg tension linearly between the step ends.
    g0 = height_guard(Y[0, b + 2])
    g1 = height_guard(Y[2, b + 2])
    if g0 <= 0.0:
        best = 0.0
        kind = EV_FALL_HEIGHT
    elif g1 <= 0.0:
        best = _root(np.int64(GK_HEIGHT), j, 0.0, 1.0, g0, g1, t0, h, Y, foot, plan, gait,
                     surf, ctrl)
        kind = EV_FALL_HEIGHT
    if lam0[j] < 0.0:
        s = 0.0
    elif lam1[j] < 0.0:
        s = lam0[j] / (lam0[j] - lam1[j])
    else:
        s = 2.0
    if s < best:
        best = s
        kind = EV_FALL_TENSION
    measure = ctrl[C_MEASURE]
    if measure == MEASURE_MIDSTANCE and armed[j] == 0:
        g0 = midstance_guard(Y[0, b + 1], foot[j, 1])
        g1 = midstance_guard(Y[2, b + 1], foot[j, 1])
        if g0 <= 0.0 < g1:
            s = 0.0 if g0 == 0.0 else _root(np.int64(GK_MID), j, 0.0, 1.0, g0, g1, t0, h, Y,
                                            foot, plan, gait, surf, ctrl)
            if s < best:
                best = s
                kind = EV_MID
    elif measure == MEASURE_STEP_END or armed[j] == 1:
        end = ctrl[C_STEPEND]
        s = 2.0
        if end == END_LEG_LENGTH:
            ga = _guard(GK_GEOM, j, s_lo, t0, h, Y, foot, plan, gait, surf, ctrl)
            gb = _guard(GK_GEOM, j, 1.0, t0, h, Y, foot, plan, gait, surf, ctrl)
            if ga <= 0.0:
                s = s_lo
            elif gb <= 0.0:
                s = _root(np.int64(GK_GEOM), j, s_lo, 1.0, ga, gb, t0, h, Y, foot, plan,
                          gait, surf, ctrl)
        elif end == END_DURATION:
            t_end = t_hs[j] + gait[j, G_TIME]
            if t_end <= t0 + s_lo * h:
                s = s_lo
            elif t_end <= t0 + h:
                s = (t_end - t0) / h
        else:
            ga = _guard(GK_FORWARD, j, s_lo, t0, h, Y, foot, plan, gait, surf,
                        ctrl)
            gb = _guard(GK_FORWARD, j, 1.0, t0, h, Y, foot, plan, gait, surf,
                        ctrl)
            if ga >= 0.0:
                s = s_lo
            elif gb >= 0.0:
                s = _root(np.int64(GK_FORWARD), j, s_lo, 1.0, ga, gb, t0, h, Y, foot, plan,
                          gait, surf, ctrl)
        if s < best:
            best = s
            kind = EV_HEEL
    return best, kind


@_jit
def _emit(t0, h, t_limit, Y, foot, plan, armed, surf, sample_dt, samp_t, samp_y,
          samp_foot, samp_plan, samp_armed, ctr):
    """Write the samples with times in [t0, t_limit) from the step's cubic Hermite interpolant."""
    k = ctr[CT_SAMPLE]
    n = Y.shape[1]
    p = foot.shape[0]
    while k < samp_t.shape[0]:
        ts = k * sample_dt
        if ts >= t_limit:
            break
        s = (ts - t0) / h
        for i in range(n):
            samp_y[k, i] = _herm(Y, h, s, i)
        if surf[SURF_KIND] == TREADMILL:
            xs, xsd, _ = prescribed_surface(ts, surf)
            samp_y[k, 0] = xs
            samp_y[k, 1] = xsd
        for j in range(p):
            samp_foot[k, j, 0] = foot[j, 0]
            samp_foot[k, j, 1] = foot[j, 1]
            samp_plan[k, j, 0] = plan[j, 0]
            samp_plan[k, j, 1] = plan[j, 1]
            samp_armed[k, j] = armed[j]
        samp_t[k] = ts
        k += 1
    ctr[CT_SAMPLE] = k


@_jit
def advance(tstate, y, foot, plan, armed, t_hs, mass, line_x, gait, surf, ctrl, h, t_stop,
            sample_dt, samp_t, samp_y, samp_foot, samp_plan, samp_armed, steps, extra_work,
            ctr, section_target, budget=0):
    """Integrate from ``tstate[0]`` to ``t_stop`` (or a fall / section / full log / budget).

    All arrays are updated in place so that a later call resumes exactly where this one stopped.

    Args:
        tstate: ``[t, fall_time]``.
        y, foot, plan: state arrays (see :mod:`mjbridge.analytic.hybrid`).
        armed: (P,) int64, 1 when the biped has planned its next step.
        t_hs: (P,) time of each biped's last heel strike.
        mass, line_x, gait, surf, ctrl: model arrays.
        h: timestep.
        t_stop: stop time.
        sample_dt: output sampling interval; ``samp_*`` are the preallocated sample arrays.
        steps: (capacity, NFOOT) footstep log; ``extra_work``: (P, 2).
        ctr: (NCTR,) int64 counters; ``ctr[CT_STATUS]`` tells why it returned.
        section_target: stop at this many upward crossings of biped 0 over its stance foot
            (a Poincare section; 0 = never).
        budget: return ``ST_PAUSED`` once this much work is done (bipeds times RK4 steps,
            guard scans and heel strikes; 0 = never), at the next step start after an event or
            on the grid reached without rounding. There the next call rebuilds this call's
            locals bit for bit (the flow at the step start from ``y``; the end of the grid step
            from ``tstate[2]``, which a pause sets and a call clears), so the result does not
            depend on where the run paused.
    """
    n = y.shape[0]
    p = mass.shape[0]
    Y = np.empty((5, n))  # the current step: state, flow at both ends, increment
    y0 = Y[0]
    f0 = Y[1]
    y1 = Y[2]
    f1 = Y[3]
    dy = Y[4]
    ye = np.empty(n)
    dye = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    tmp = np.empty(n)
    lam0 = np.empty(p)
    lam1 = np.empty(p)
    lamw = np.empty(p)
    cand_s = np.empty(p)
    cand_k = np.zeros(p, dtype=np.int64)
    s_lo = np.zeros(p)
    group = np.empty(p, dtype=np.int64)
    records = np.empty((p, NFOOT))
    t0 = tstate[0]
    y0[:] = y
    flow(t0, y0, foot, mass, surf, f0, lam0, None)
    ctr[CT_STATUS] = ST_RUNNING
    measure = ctrl[C_MEASURE]
    t_grid = t0 + h  # end of the current grid step
    if tstate.shape[0] > 2 and tstate[2] == tstate[2]:  # resuming a pause
        t_grid = tstate[2]
        tstate[2] = np.nan
    work = 0
    clean = False  # the last step ended as a fresh call would begin (see ``budget``)
    while ctr[CT_STATUS] == ST_RUNNING:
        if t0 >= t_stop - 1e-12:
            ctr[CT_STATUS] = ST_DONE
            break
        if clean and budget > 0 and work >= budget and tstate.shape[0] > 2:
            ctr[CT_STATUS] = ST_PAUSED
            tstate[2] = t_grid
            break
        clean = False
        if ctr[CT_STEPS] + p > steps.shape[0]:
            ctr[CT_STATUS] = ST_CAPACITY
            break
        hs = min(t_grid, t_stop) - t0
        rk4(t0, y0, f0, hs, foot, mass, surf, y1, dy, k2, k3, k4, tmp, lamw)
        flow(t0 + hs, y1, foot, mass, surf, f1, lam1, None)
        ctr[CT_RK4] += 1
        work += 2 * p  # the crowd's step and the scan of its guards
        for j in range(p):
            s_lo[j] = 0.0
            cand_s[j], cand_k[j] = _candidate(j, 0.0, t0, hs, Y, lam0, lam1,
                                              foot, plan, armed, t_hs, gait, surf, ctrl)
        sec_s = 2.0
        if section_target > 0:
            g0 = midstance_guard(y0[3], foot[0, 1])
            g1 = midstance_guard(y1[3], foot[0, 1])
            if g0 < 0.0 <= g1:
                sec_s = _root(np.int64(GK_MID), np.int64(0), 0.0, 1.0, g0, g1, t0, hs, Y, foot,
                              plan, gait, surf, ctrl)
        restarted = False
        while True:
            # earliest pending event of the step
            best = sec_s
            kind = EV_SECTION if sec_s <= 1.0 else EV_NONE
            who = np.int64(0)  # (not a literal: one specialization of the calls below)
            for j in range(p):
                if cand_s[j] < best or (cand_s[j] == best and cand_k[j] < kind):
                    best = cand_s[j]
                    kind = cand_k[j]
                    who = j
            if kind == EV_NONE or best > 1.0:
                break
            if kind == EV_MID:
                b = 2 + NB * who
                te = t0 + best * hs
                xs, xsd = _deck_at(who, foot[who, 1], te, best, Y, hs, foot, surf)
                measure_and_plan(
                    who, _dpos(Y, hs, best, b, b + 3),
                    _dpos(Y, hs, best, b + 1, b + 4),
                    _dvel(Y, hs, best, b, b + 3),
                    _dvel(Y, hs, best, b + 1, b + 4),
                    xs, xsd, foot, line_x, gait, ctrl, plan,
                )
                armed[who] = 1
                s_lo[who] = best
                ctr[CT_MIDSTANCES] += 1
                cand_s[who], cand_k[who] = _candidate(who, best, t0, hs, Y,
                                                      lam0, lam1, foot, plan, armed, t_hs, gait,
                                                      surf, ctrl)
                continue
            if kind == EV_SECTION and ctr[CT_SECTIONS] + 1 < section_target:
                ctr[CT_SECTIONS] += 1
                sec_s = 2.0
                continue
            te = t0 + best * hs
            _emit(t0, hs, te, Y, foot, plan, armed, surf, sample_dt, samp_t,
                  samp_y, samp_foot, samp_plan, samp_armed, ctr)
            if kind == EV_HEEL:
                # The crowd's state at the event from the dense output: no re-integration.
                dense_state(t0, hs, best, Y, surf, ye)
            elif best > 0.0:
                # A final event (fall, section): land on it with one RK4 sub-step.
                rk4(t0, y0, f0, best * hs, foot, mass, surf, ye, dye, k2, k3, k4, tmp, lamw)
                ctr[CT_SUBSTEPS] += 1
            else:
                ye[:] = y0
            if kind == EV_SECTION:
                ctr[CT_SECTIONS] += 1
                ctr[CT_STATUS] = ST_SECTION
            elif kind == EV_FALL_HEIGHT or kind == EV_FALL_TENSION:
                ctr[CT_STATUS] = ST_FELL
                ctr[CT_FALL_BIPED] = who
                ctr[CT_FALL_REASON] = FALL_HEIGHT if kind == EV_FALL_HEIGHT else FALL_TENSION
                tstate[1] = te
            else:
                ng = np.int64(0)
                for j in range(p):
                    if cand_k[j] == EV_HEEL and abs(cand_s[j] - best) * hs <= SIMULTANEOUS:
                        group[ng] = j
                        ng += 1
                if measure == MEASURE_STEP_END:
                    xs, xsd = 0.0, 0.0
                    if surf[SURF_KIND] == BRIDGE:
                        xs, xsd = ye[0], ye[1]
                    elif surf[SURF_KIND] == TREADMILL:
                        xs, xsd, _ = prescribed_surface(te, surf)
                    for g in range(ng):
                        j = group[g]
                        b = 2 + NB * j
                        if surf[SURF_KIND] == SPAN:
                            xs, xsd = _deck_at(j, foot[j, 1], te, best, Y, hs, foot, surf)
                        measure_and_plan(j, ye[b], ye[b + 1], ye[b + 3], ye[b + 4], xs, xsd,
                                         foot, line_x, gait, ctrl, plan)
                longest = step_jump(te, ye, group, ng, foot, plan, mass, surf, records,
                                    extra_work)
                work += p
                for g in range(ng):
                    j = group[g]
                    armed[j] = 0
                    t_hs[j] = te
                    row = ctr[CT_STEPS]
                    for c in range(NFOOT):
                        steps[row, c] = records[g, c]
                    ctr[CT_STEPS] += 1
                if ctrl[C_STEPEND] != END_LEG_LENGTH and longest > 1.0 + 1e-9:
                    ctr[CT_STATUS] = ST_FELL
                    ctr[CT_FALL_BIPED] = int(records[0, F_BIPED])
                    ctr[CT_FALL_REASON] = FALL_REACH
                    tstate[1] = te
                # Go on to the grid: a short rest of the step joins the next grid step.
                if t_grid - te < MERGE * h:
                    t_grid += h
                    ctr[CT_MERGED] += 1
            t0 = te
            y0[:] = ye
            if ctr[CT_STATUS] == ST_RUNNING:
                flow(t0, y0, foot, mass, surf, f0, lam0, None)
            restarted = True
            clean = True  # a fresh call from (t0, y) computes this same flow
            break
        if restarted:
            continue
        _emit(t0, hs, t0 + hs, Y, foot, plan, armed, surf, sample_dt, samp_t,
              samp_y, samp_foot, samp_plan, samp_armed, ctr)
        t0 += hs
        if t0 >= t_grid - 1e-12 * h:
            clean = t0 == t_grid
            t0 = t_grid  # exactly on the grid (no drift of the step boundaries)
            t_grid += h
        y0[:] = y1
        f0[:] = f1
        lam0[:] = lam1
        for j in range(p):
            if t0 - t_hs[j] > STALL_STEPS * gait[j, G_TIME]:
                ctr[CT_STATUS] = ST_FELL
                ctr[CT_FALL_BIPED] = j
                ctr[CT_FALL_REASON] = FALL_STALLED
                tstate[1] = t0
                break
    tstate[0] = t0
    y[:] = y0
    return ctr[CT_STATUS]

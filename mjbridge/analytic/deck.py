"""The deck under the lateral (1-D) walker models and their shared compiled integrator (the
analytic engine of ``hof``, ``hof-timing`` and ``phase``); the Result they share is built by
:mod:`mjbridge.lateral`.

The lateral models (``hof``, ``hof-timing``, ``phase``) move in x only. Each supplies three
compiled kernels of the signatures below; this module integrates the deck and all walkers with
one fixed-step RK4 (:func:`integrate`) and builds the common :class:`~mjbridge.result.Result`
(:func:`assemble`).

Deck (``scenario.surface``), in mjbridge's units:
- ``bridge``: ``M Xddot + B Xdot + K X = sum_i F_i`` with ``surface.bridge`` (M, B, K), X, Xdot
  integrated with the walkers (two-way coupling);
- ``span``: K lateral modes (:mod:`mjbridge.surfaces.span`), ``M_k qddot_k + B_k qdot_k +
  K_k q_k = sum_i phi_k(y_i) F_i``, walker i at span position ``y_i(t) = y0_i + v_i t``
  (:func:`span_walkers`: fixed where ``span.placement`` puts it, or crossing from y = 0 to L),
  feeling the deck at its place, ``X(y_i) = sum_k phi_k(y_i) q_k`` (and its sway rate and
  acceleration there, sum_k phi_k(y_i) qdot_k and qddot_k), and the convective parts of the
  rates of X(y_i(t), t) along the walker's path (:func:`deck_at`; of order v k pi / (L
  omega_k), 2 % for the Millennium north span's mode 1). The bridge is the same code with K = 1
  and phi = 1 (the sums are the single-mode equation's, operation for operation; the
  convective parts are 0). A foot off the span (y < 0 or y > L) is on the ground, phi = 0;
- ``treadmill``: prescribed ``X = A sin(2 pi f t + phase)`` (``surface.treadmill``);
- ``ground``: X = 0.

Kernels (compiled with ``numba.njit(SIGNATURE, cache=True)``; passed as first-class functions,
so this integrator is compiled once, cached, and shared by every model):
- ``force(w, p) -> F``: the walker's lateral force on the deck [m_h g] (its whole force: mass,
  pedestrians it stands for), from its state row ``w`` and parameter row ``p``;
- ``rates(w, p, deck, dw)``: writes ``dw/dt``; ``deck = (t, X, Xdot, Xddot, C, Cacc)``
  (``DECK_SIZE``) at that instant: the deck's displacement, sway velocity and acceleration (on
  a span: at the walker's place y_i) and the convective parts of the rate and acceleration of
  the displacement under a walker moving along the span, d/dt X(y_i(t), t) = Xdot + C and
  d^2/dt^2 X(y_i(t), t) = Xddot + Cacc, with ``C = v_i sum_k phi_k'(y_i) q_k`` and ``Cacc =
  v_i sum_k (2 phi_k'(y_i) qdot_k + v_i phi_k''(y_i) q_k)`` (0 off a span and for a walker
  standing still). A model whose state is relative to the deck under the walker takes the
  path's rates; one that reads the deck's sway at its place takes Xdot;
- ``event(w, p, deck, rec) -> t_next``: the walker's scheduled event (a footfall) at
  ``deck[0]``; it changes ``w`` in place, writes the new foot's lateral position (surface frame)
  to ``rec[0]`` and ``rec[1] = 1`` to record a footstep (0: none), and returns its next event
  time (``inf``: none; NaN: the walker fell). A fall of a walker of a P-group crowd ends the run
  there, as the biped's groups' falls do; an individual walker who falls (``leave_on_fall``)
  leaves the deck at its fall and the run goes on without it (as the biped's individual
  walkers: :mod:`mjbridge.analytic.individual`);
- ``shift(w, p, dx, dv)``: the walker's state after the deck under it moved by ``dx`` and its
  sway rate by ``dv`` more than its integration saw (the deferred coupling's correction, below):
  a state relative to the deck moves by ``-dx``, ``-dv``, an absolute one not at all.
A walker's state and parameters may have any width (the same for all walkers of one run).
Events are scheduled, not searched for. Two couplings of an event to the rest of the crowd
(``integrate(coupling=...)``; ``auto``: ``deferred`` from
:data:`~mjbridge.analytic.couplings.DEFERRED_FROM` walkers on, as the biped's crowds):

- ``exact``: the integrator ends the whole crowd's RK4 step exactly at the earliest event,
  applies every event due then, and goes on: O(N) work per event, so a crowd of N walkers costs
  O(N^2) per time unit once its footfalls come more often than the grid steps;
- ``deferred``: the crowd's steps end only on the time grid (and at a span's breaks, below, and
  the events of walkers not simulated in the step); a walker whose event falls inside a step is
  re-integrated alone from the step's start through its event to the step's end against the
  step's deck (:func:`_dense_deck`: the cubic Hermite interpolant of the modes, their
  accelerations from the RK4 stages), O(1) per event. Its force jump dF (and the drift of its
  force change to the step's end, linear) reaches the deck at the step's end, as the impulse and
  moment it would have given it since the event: ``dqdot_k += phi_k dF d / M_k``, ``dq_k +=
  phi_k dF d^2 / (2 M_k)`` (d: from the event to the step's end; damping and stiffness over d
  left out, relative O(omega_k d)); every walker then takes the deck's correction under it
  (``shift``) once per step, and W and D their share of it (the trapezoid of dF Xdot, and the
  forces' work and the damping on the correction). The error against ``exact``: each event's
  deck velocity change wrong for less than a step, ``|dq_k| <= h^2 sum_e |dF_e| |phi_k| / M_k``
  (``tests/test_lateral_deferred.py`` measures it, well within, shrinking with h; the footfall
  sequences are the same). A walker of a P-group crowd who falls ends the run at the end of
  the step it fell in.

On a span the crowd's steps also end where a walker steps on or off it (phi_k(y_i(t)) has a
kink there).

Energy: the integrator also integrates ``W = int sum_i F_i Xdot(y_i) dt`` (the walkers' work on
the deck; = int sum_k Q_k qdot_k dt) and ``D = int sum_k B_k qdot_k^2 dt`` (the deck's damping
loss) with the same RK4, so that a run can be checked against ``E(t) - E(0) = W - D`` with
``E = sum_k (M_k qdot_k^2 + K_k q_k^2) / 2``.

Result layout of a lateral walker (documented here once; every lateral model uses it):
- ``body[:, i]`` = ``(X + line_x_i + y_i, progress_i, height_i, Xdot + C + ydot_i, speed_i, 0)``:
  lateral centre of mass in the earth frame (deck X (on a span: under the walker) plus the
  walker's lane offset plus its lateral position on the deck y), forward progress at its walking
  speed (on a span: its position y_i along it), its pendulum height; individual walkers are in
  turn across the lanes (:func:`mjbridge.crowd.lane_lines`) and NaN off the deck
  (:func:`mark_off_deck`);
- ``foot[:, i]`` = ``(line_x_i + u_i, forward position of that footfall)``: the stance foot,
  surface frame; ``next_foot`` 0 and ``planned`` False (no planned foot);
- ``footsteps`` rows ``(time, walker, line_x + u, forward position, 0, ...)``: every footfall;
  the impulse and work columns are 0 (a lateral model's force has no impulses);
- ``final_state`` = ``(X, Xdot, w_0 padded to 6, w_1 padded to 6, ...)``, NaN for a walker off
  the deck at the end (:mod:`mjbridge.layout`; a P group that fell, which ended the run: its
  model's next footfall is undefined there); ``extra_leg_work`` 0;
- on a span, the span's layout (:mod:`mjbridge.surfaces.span`): ``modes`` (S, K, 2),
  ``bridge_x``/``bridge_v`` the deck at mid-span, ``final_state`` with ``(q_1, qdot_1)`` first
  and ``(q_k, qdot_k)``, k >= 2, after the walkers.
"""

from __future__ import annotations

import contextlib
import math
import time
from functools import partial

import numba
import numpy as np
from numba import types

from mjbridge import checkpoint, runcontrol
from mjbridge.analytic.couplings import COUPLINGS, DEFERRED_FROM
from mjbridge.errors import ScenarioError
from mjbridge.lateral import (  # noqa: F401  (the shared vocabulary, re-exported for the engine)
    _EVENT_T,
    _FORCE_T,
    _RATES_T,
    _SHIFT_T,
    _SURF_CODES,
    DECK_SIZE,
    EVENT_SIG,
    FORCE_SIG,
    RATES_SIG,
    SHIFT_SIG,
    STATE_SLOTS,
    SURF_BRIDGE,
    SURF_GROUND,
    SURF_SPAN,
    SURF_TREADMILL,
    DeckRun,
    Kernels,
    SpanWalkers,
    _mat,
    _vec,
    assemble,
    deck_at,
    deck_energy,
    initial_deck,
    lanes,
    mark_off_deck,
    mark_schedule,
    n_modes,
    pass_departure,
    schedule,
    span_refusals,
    span_walkers,
    surface_vector,
)
from mjbridge.limits import check_memory
from mjbridge.surfaces.span import (
    M_DAMP,
    M_MASS,
    M_STIFF,
    MODE_FIELDS,
    S_LENGTH,
    S_TAIL,
    span_phi,
    span_slopes,
)

# status codes of the compiled loop
ST_DONE, ST_EVENTS_FULL, ST_BAD_EVENT, ST_FELL = 0, 1, 2, 3


@numba.njit(cache=True)
def _modal(kind, surf, k):
    """(M_k, B_k, K_k) of mode k (the bridge: its one mode)."""
    if kind == SURF_SPAN:
        m = int(surf[S_TAIL]) + MODE_FIELDS * k
        return surf[m + M_MASS], surf[m + M_DAMP], surf[m + M_STIFF]
    return surf[0], surf[1], surf[2]


@numba.njit(cache=True)
def _phi(kind, surf, k, y):
    """phi_k at span position y (the bridge: 1 under every walker)."""
    if kind == SURF_SPAN:
        return span_phi(surf, k, y)
    return 1.0


@numba.njit(cache=True)
def _prescribed(kind, surf, t, out):
    """Deck (X, Xdot, Xddot) of a prescribed surface at time t into out[1:4]."""
    if kind == SURF_TREADMILL:
        a, w, ph = surf[0], surf[1], surf[2]
        s, c = math.sin(w * t + ph), math.cos(w * t + ph)
        out[1] = a * s
        out[2] = a * w * c
        out[3] = -a * w * w * s
    else:
        out[1] = 0.0
        out[2] = 0.0
        out[3] = 0.0


@numba.njit(cache=True)
def _active(skip, surf, pos, t, idx, fallen):
    """Walkers simulated at time t into ``idx``; returns their number: every walker that has
    not fallen (``fallen[i]`` is its fall time, NaN while it walks), or with ``skip`` (the
    model freezes walkers off the span) those of them standing still or on the span at t
    (0 <= y_i(t) <= L), in index order."""
    n = pos.shape[0]
    length = surf[S_LENGTH] if skip else 0.0
    na = 0
    for i in range(n):
        if not math.isnan(fallen[i]):
            continue
        if skip:
            y = pos[i, 0] + pos[i, 1] * t
            if not (pos[i, 1] == 0.0 or (0.0 <= y <= length)):
                continue
        idx[na] = i
        na += 1
    return na


@numba.njit(cache=True)
def _flow(force, rates, kind, surf, t, xd, w, p, pos, dxd, dw, deck, fw, phis, qdd, idx, na):
    """Rates of the deck state ``xd = (q_1, qdot_1, ..., q_K, qdot_K, W, D)`` and of the
    walkers ``idx[:na]`` at time t; ``fw`` (N,), ``phis`` (N, K), ``qdd`` (K,) are scratch.

    A coupled deck (bridge: K = 1, phi = 1; span) is one path: the walkers' forces F_i enter
    mode k as sum_i phi_k(y_i) F_i (y_i = pos[i, 0] + pos[i, 1] t), and walker i feels the deck
    at its place, X(y_i) = sum_k phi_k(y_i) q_k (and its rate and acceleration). The bridge's
    sums are those of the single-mode equation operation for operation (adding to 0 and
    multiplying by 1 are exact).

    Returns the walkers' total force on the deck.
    """
    nm = qdd.shape[0]
    total = 0.0
    for a in range(na):
        i = idx[a]
        fw[i] = force(w[i], p[i])
        total += fw[i]
    deck[0] = t
    if kind == SURF_BRIDGE or kind == SURF_SPAN:
        power = 0.0
        loss = 0.0
        for k in range(nm):
            q = 0.0
            for a in range(na):
                i = idx[a]
                ph = _phi(kind, surf, k, pos[i, 0] + pos[i, 1] * t)
                phis[i, k] = ph
                q += ph * fw[i]
            m, b, kk = _modal(kind, surf, k)
            qdd[k] = (q - b * xd[2 * k + 1] - kk * xd[2 * k]) / m
            dxd[2 * k] = xd[2 * k + 1]
            dxd[2 * k + 1] = qdd[k]
            power += q * xd[2 * k + 1]
            loss += b * xd[2 * k + 1] * xd[2 * k + 1]
        dxd[2 * nm] = power
        dxd[2 * nm + 1] = loss
        for a in range(na):
            i = idx[a]
            deck_at(kind, surf, pos, phis, i, xd, qdd, nm, deck)
            rates(w[i], p[i], deck, dw[i])
    else:
        _prescribed(kind, surf, t, deck)
        dxd[0] = 0.0
        dxd[1] = 0.0
        dxd[2] = total * deck[2]
        dxd[3] = 0.0
        for a in range(na):
            i = idx[a]
            rates(w[i], p[i], deck, dw[i])
    return total


@numba.njit(cache=True)
def _rk4(force, rates, kind, surf, t, h, xd, w, p, pos, k, kw, xs, ws, deck, fw, phis, qdd,
         skip, idx, fallen):
    """One classical RK4 step of length h from t; ``xd`` and the walkers simulated in it
    (:func:`_active` at mid-step: no walker steps on or off the span inside a step) are
    advanced in place.

    ``k`` (4, 2K + 2) and ``kw`` (4, N, W) are the stage rates, ``xs``/``ws`` stage states.
    """
    na = _active(skip, surf, pos, t + 0.5 * h, idx, fallen)
    _rk4_set(force, rates, kind, surf, t, h, xd, w, p, pos, k, kw, xs, ws, deck, fw, phis, qdd,
             idx, na)


@numba.njit(cache=True)
def _rk4_set(force, rates, kind, surf, t, h, xd, w, p, pos, k, kw, xs, ws, deck, fw, phis, qdd,
             idx, na):
    """:func:`_rk4` of the walkers ``idx[:na]`` (the step's simulated ones, :func:`_active`);
    ``xs`` holds the last stage's deck state after it, ``phis`` the shapes at t + h."""
    nd = xd.shape[0]
    _flow(force, rates, kind, surf, t, xd, w, p, pos, k[0], kw[0], deck, fw, phis, qdd, idx,
          na)
    for s in range(1, 4):
        c = 0.5 * h if s < 3 else h
        for j in range(nd):
            xs[j] = xd[j] + c * k[s - 1, j]
        for a in range(na):
            i = idx[a]
            for j in range(w.shape[1]):
                ws[i, j] = w[i, j] + c * kw[s - 1, i, j]
        _flow(force, rates, kind, surf, t + c, xs, ws, p, pos, k[s], kw[s], deck, fw, phis,
              qdd, idx, na)
    for j in range(nd):
        xd[j] += h / 6.0 * (k[0, j] + 2.0 * k[1, j] + 2.0 * k[2, j] + k[3, j])
    for a in range(na):
        i = idx[a]
        for j in range(w.shape[1]):
            w[i, j] += h / 6.0 * (kw[0, i, j] + 2.0 * kw[1, i, j] + 2.0 * kw[2, i, j]
                                  + kw[3, i, j])


@numba.njit(cache=True)
def _dense_deck(kind, surf, pos, i, s, t0, d, xd0, xd1, kst, deck):
    """The deck at walker ``i``'s place at time s inside the crowd's RK4 step from t0 to
    t0 + d (modal states ``xd0``, ``xd1`` at its ends, stage rates ``kst``) into ``deck`` (as
    :func:`deck_at`): q_k and qdot_k from the cubic Hermite interpolant of the step's ends
    (error O(d^4) and O(d^3)), qddot_k the quadratic through the stage accelerations at t0,
    the middle (the mean of stages 2 and 3) and the end. A prescribed deck is its own."""
    deck[0] = s
    if not (kind == SURF_BRIDGE or kind == SURF_SPAN):
        _prescribed(kind, surf, s, deck)
        return
    th = (s - t0) / d
    u = 1.0 - th
    h00 = (1.0 + 2.0 * th) * u * u
    h10 = th * u * u
    h01 = th * th * (3.0 - 2.0 * th)
    h11 = -th * th * u
    g00 = -6.0 * th * u  # d/dth of the above
    g10 = u * (1.0 - 3.0 * th)
    g01 = 6.0 * th * u
    g11 = th * (3.0 * th - 2.0)
    l0 = u * (1.0 - 2.0 * th)
    lm = 4.0 * th * u
    l1 = th * (2.0 * th - 1.0)
    y = pos[i, 0] + pos[i, 1] * s
    speed = pos[i, 1]
    moving = kind == SURF_SPAN and speed != 0.0
    x = 0.0
    v = 0.0
    a = 0.0
    c = 0.0
    ca = 0.0
    for k in range(xd0.shape[0] // 2 - 1):
        q0, v0 = xd0[2 * k], xd0[2 * k + 1]
        q1, v1 = xd1[2 * k], xd1[2 * k + 1]
        q = h00 * q0 + h10 * d * v0 + h01 * q1 + h11 * d * v1
        qd = (g00 * q0 + g01 * q1) / d + g10 * v0 + g11 * v1
        qa = (l0 * kst[0, 2 * k + 1] + lm * 0.5 * (kst[1, 2 * k + 1] + kst[2, 2 * k + 1])
              + l1 * kst[3, 2 * k + 1])
        ph = _phi(kind, surf, k, y)
        x += ph * q
        v += ph * qd
        a += ph * qa
        if moving:
            d1, d2 = span_slopes(surf, k, y)
            c += d1 * q
            ca += 2.0 * d1 * qd + speed * d2 * q
    deck[1] = x
    deck[2] = v
    deck[3] = a
    deck[4] = c * speed if moving else 0.0
    deck[5] = ca * speed if moving else 0.0


@numba.njit(cache=True)
def _walker_rk4(rates, kind, surf, pos, i, s0, s1, t0, d, xd0, xd1, kst, wi, pi, kw1, ws1,
                dk):
    """One RK4 step of walker ``i`` alone (state row ``wi``) from s0 to s1 against the deck of
    the crowd's step (:func:`_dense_deck`); ``kw1`` (4, W), ``ws1`` (W,), ``dk`` scratch."""
    hh = s1 - s0
    nw = wi.shape[0]
    _dense_deck(kind, surf, pos, i, s0, t0, d, xd0, xd1, kst, dk)
    rates(wi, pi, dk, kw1[0])
    for st in range(1, 4):
        c = 0.5 * hh if st < 3 else hh
        for m in range(nw):
            ws1[m] = wi[m] + c * kw1[st - 1, m]
        if st != 2:
            _dense_deck(kind, surf, pos, i, s0 + c, t0, d, xd0, xd1, kst, dk)
        rates(ws1, pi, dk, kw1[st])
    for m in range(nw):
        wi[m] += hh / 6.0 * (kw1[0, m] + 2.0 * kw1[1, m] + 2.0 * kw1[2, m] + kw1[3, m])


@numba.njit(cache=True)
def _record_sample(s, t, total, coupled, xd, deck, w, ts, xs_out, fs_out, ws_out):
    """Sample ``s`` of a run at time ``t``: the time, the walkers' total force on the deck
    ``total`` (:func:`_flow`'s, which also set ``deck``), the deck state (a coupled deck's
    modes ``xd``, else the prescribed deck's X and Xdot from ``deck``; then W and D) and, where
    ``ws_out`` has room for it, every walker's state ``w``."""
    nd = xs_out.shape[1]
    ts[s] = t
    fs_out[s] = total
    if coupled:
        for m in range(nd - 2):
            xs_out[s, m] = xd[m]
    else:
        xs_out[s, 0] = deck[1]
        xs_out[s, 1] = deck[2]
    xs_out[s, nd - 2] = xd[nd - 2]
    xs_out[s, nd - 1] = xd[nd - 1]
    if s < ws_out.shape[0]:
        ws_out[s] = w


@numba.njit(cache=True)
def _integrate_deferred(force, rates, event, shift, kind, surf, w, p, pos, breaks, t_next, h,
                        t_end, stride, n_samples, ts, xs_out, fs_out, ws_out, steps, xd_info,
                        skip, fallen, leave, depart_col, j_first, j_pause):
    """:func:`_integrate` with the deferred coupling (module docstring): the crowd's RK4 steps
    end only at the grid, the span's breaks and the events of walkers outside the step's
    simulated set; an event inside a step is its walker's alone, which is re-integrated from the
    step's start through its event to the step's end against the step's deck (O(1) per event),
    and the deck and every walker take the event's force change once, at the step's end."""
    n, nw = w.shape[0], w.shape[1]
    nd = xs_out.shape[1]
    nm = (nd - 2) // 2
    xd = xd_info[:nd]
    info = xd_info[nd:]
    coupled = kind == SURF_BRIDGE or kind == SURF_SPAN
    k = np.empty((4, nd))
    kw = np.empty((4, n, nw))
    xs = np.empty(nd)
    ws = np.empty((n, nw))
    deck = np.zeros(DECK_SIZE)
    dk = np.zeros(DECK_SIZE)
    dxd = np.empty(nd)
    dw = np.empty((n, nw))
    fw = np.empty(n)
    phis = np.empty((n, nm))
    qdd = np.empty(nm)
    idx = np.empty(n, dtype=np.int64)  # the simulated set of the present stretch
    now = np.empty(n, dtype=np.int64)  # the set at an instant (events at it, samples)
    inset = np.zeros(n, dtype=np.bool_)
    w0 = np.empty((n, nw))
    xd0 = np.empty(nd)
    due = np.empty(n, dtype=np.int64)  # the step's event walkers, in the order first due
    slot = np.full(n, -1, dtype=np.int64)
    tw = np.empty(n)  # the time each of them is integrated to
    f_old = np.empty(n)  # its force at the step's end as the crowd's step left it
    jumps = np.empty(n)  # the sum of its force jumps
    t_first = np.empty(n)  # its first event's time
    gone = np.zeros(n, dtype=np.bool_)  # it fell in the step (individuals: it left)
    kw1 = np.empty((4, nw))
    ws1 = np.empty(nw)
    dq = np.zeros(nm)
    dqd = np.zeros(nm)
    dqf = np.zeros(nm)  # the step's force jumps on each mode
    rec = np.zeros(2)
    n_steps = int(round(t_end / h))
    cap = steps.shape[0]
    nb = breaks.shape[0]
    c = 0
    n_fs = int(info[2])
    s = int(info[1])
    status = ST_DONE
    na = 0
    set_c = -1  # the break count and fall count the set was built at (-1: to build)
    set_f = -1
    n_fall = 0
    for i in range(n):
        if not math.isnan(fallen[i]):
            n_fall += 1
    t = j_first * h
    for j in range(j_first, n_steps + 1):
        if j == j_pause and j < n_steps:
            break
        if j % stride == 0 and s < n_samples:
            total = _flow(force, rates, kind, surf, t, xd, w, p, pos, dxd, dw, deck, fw, phis,
                          qdd, now, _active(skip, surf, pos, t, now, fallen))
            _record_sample(s, t, total, coupled, xd, deck, w, ts, xs_out, fs_out, ws_out)
            s += 1
        if j == n_steps:
            break
        t_grid = (j + 1) * h
        while True:
            # events due now (at the start, a break, a step's end): applied as _integrate does
            due_now = False
            for i in range(n):
                if t_next[i] <= t:
                    due_now = True
            if due_now:
                _flow(force, rates, kind, surf, t, xd, w, p, pos, dxd, dw, deck, fw, phis, qdd,
                      now, _active(skip, surf, pos, t, now, fallen))
                for i in range(n):
                    if t_next[i] <= t:
                        if coupled:
                            for m in range(nm):
                                phis[i, m] = _phi(kind, surf, m, pos[i, 0] + pos[i, 1] * t)
                            deck_at(kind, surf, pos, phis, i, xd, qdd, nm, deck)
                        rec[0] = 0.0
                        rec[1] = 0.0
                        t_next[i] = event(w[i], p[i], deck, rec)
                        if math.isnan(t_next[i]):
                            fallen[i] = t
                            n_fall += 1
                            if leave:
                                t_next[i] = math.inf
                                if depart_col >= 0:
                                    pass_departure(p, t_next, fallen, depart_col, i, t)
                            else:
                                status = ST_FELL
                                info[8] = i
                        elif not t_next[i] > t:
                            status = ST_BAD_EVENT
                        if rec[1] != 0.0:
                            if n_fs >= cap:
                                status = ST_EVENTS_FULL
                            else:
                                steps[n_fs, 0] = t
                                steps[n_fs, 1] = i
                                steps[n_fs, 2] = rec[0]
                                n_fs += 1
            if status != ST_DONE or t >= t_grid:
                break
            # the stretch: to the grid or the next break; its simulated set
            while c < nb and breaks[c] <= t:
                c += 1
            te = t_grid
            if c < nb and breaks[c] < te:
                te = breaks[c]
            if set_c != c or set_f != n_fall:
                for a in range(na):
                    inset[idx[a]] = False
                na = _active(skip, surf, pos, t + 0.5 * (te - t), idx, fallen)
                for a in range(na):
                    inset[idx[a]] = True
                set_c = c
                set_f = n_fall
            for i in range(n):  # a walker outside the set ends the step at its event
                if not inset[i] and t_next[i] < te:
                    te = t_next[i]
            nd_ = 0
            for a in range(na):
                i = idx[a]
                if t_next[i] < te:
                    due[nd_] = i
                    slot[i] = nd_
                    nd_ += 1
            if nd_ > 0:
                for m in range(nd):
                    xd0[m] = xd[m]
                for a in range(na):
                    i = idx[a]
                    for m in range(nw):
                        w0[i, m] = w[i, m]
            d = te - t
            _rk4_set(force, rates, kind, surf, t, d, xd, w, p, pos, k, kw, xs, ws, deck, fw,
                     phis, qdd, idx, na)
            if nd_ > 0:
                for b in range(nd_):
                    i = due[b]
                    f_old[b] = force(w[i], p[i])
                    for m in range(nw):
                        w[i, m] = w0[i, m]
                    tw[b] = t
                    jumps[b] = 0.0
                    t_first[b] = t_next[i]
                    gone[b] = False
                for m in range(nm):
                    dq[m] = 0.0
                    dqd[m] = 0.0
                    dqf[m] = 0.0
                dwork = 0.0
                while status == ST_DONE:  # the step's events in time order
                    b = -1
                    tev = te
                    for bb in range(nd_):
                        if not gone[bb] and t_next[due[bb]] < tev:
                            tev = t_next[due[bb]]
                            b = bb
                    if b < 0:
                        break
                    i = due[b]
                    if tev > tw[b]:
                        _walker_rk4(rates, kind, surf, pos, i, tw[b], tev, t, d, xd0, xd, k,
                                    w[i], p[i], kw1, ws1, dk)
                    tw[b] = tev
                    _dense_deck(kind, surf, pos, i, tev, t, d, xd0, xd, k, dk)
                    fa = force(w[i], p[i])
                    rec[0] = 0.0
                    rec[1] = 0.0
                    t_next[i] = event(w[i], p[i], dk, rec)
                    fb = force(w[i], p[i])
                    if math.isnan(t_next[i]):
                        fallen[i] = tev
                        n_fall += 1
                        fb = 0.0
                        gone[b] = True
                        if leave:
                            t_next[i] = math.inf
                            if depart_col >= 0:
                                pass_departure(p, t_next, fallen, depart_col, i, tev)
                                for a in range(na):  # departures brought into this step
                                    m2 = idx[a]
                                    if (slot[m2] < 0 and math.isnan(fallen[m2])
                                            and t_next[m2] < te):
                                        due[nd_] = m2
                                        slot[m2] = nd_
                                        f_old[nd_] = force(w[m2], p[m2])
                                        for m in range(nw):
                                            w[m2, m] = w0[m2, m]
                                        tw[nd_] = t
                                        jumps[nd_] = 0.0
                                        t_first[nd_] = t_next[m2]
                                        gone[nd_] = False
                                        nd_ += 1
                        else:
                            status = ST_FELL
                            info[8] = i
                    elif not t_next[i] > tev:
                        status = ST_BAD_EVENT
                    if rec[1] != 0.0:
                        if n_fs >= cap:
                            status = ST_EVENTS_FULL
                        else:
                            steps[n_fs, 0] = tev
                            steps[n_fs, 1] = i
                            steps[n_fs, 2] = rec[0]
                            n_fs += 1
                    # the jump held from tev to te: the deck's impulse and its moment
                    jump = fb - fa
                    jumps[b] += jump
                    de = te - tev
                    vi = dk[2]  # the deck's sway rate under it at tev and (below) at te
                    if coupled:
                        y = pos[i, 0] + pos[i, 1] * tev
                        for m in range(nm):
                            mm, _, _ = _modal(kind, surf, m)
                            ph = _phi(kind, surf, m, y)
                            dqd[m] += ph * jump * de / mm
                            dq[m] += ph * jump * 0.5 * de * de / mm
                            dqf[m] += ph * jump
                            vi += phis[i, m] * xd[2 * m + 1]
                    else:
                        _prescribed(kind, surf, te, dk)
                        vi += dk[2]
                    dwork += jump * de * 0.5 * vi  # the trapezoid of int jump Xdot
                for b in range(nd_):  # the rest of each one's step, and its force's drift
                    i = due[b]
                    if gone[b]:  # it stays as it fell
                        f_new = 0.0
                    else:
                        if te > tw[b]:
                            _walker_rk4(rates, kind, surf, pos, i, tw[b], te, t, d, xd0, xd, k,
                                        w[i], p[i], kw1, ws1, dk)
                        f_new = force(w[i], p[i])
                    slot[i] = -1
                    drift = f_new - f_old[b] - jumps[b]
                    df = te - t_first[b]
                    if not df > 0.0:
                        continue
                    vi = 0.0
                    if coupled:
                        for m in range(nm):
                            mm, _, _ = _modal(kind, surf, m)
                            dqd[m] += phis[i, m] * drift * 0.5 * df / mm
                            dq[m] += phis[i, m] * drift * df * df / (6.0 * mm)
                            vi += phis[i, m] * xd[2 * m + 1]
                    else:
                        _prescribed(kind, surf, te, dk)
                        vi = dk[2]
                    dwork += drift * 0.5 * df * vi
                if coupled:  # the correction; the forces' work on it and its damping loss
                    for m in range(nm):
                        mm, bb_, kk = _modal(kind, surf, m)
                        qf = (mm * k[3, 2 * m + 1] + bb_ * xd[2 * m + 1] + kk * xd[2 * m]
                              + dqf[m])
                        dwork += qf * dq[m]
                        xd[nd - 1] += 2.0 * bb_ * xd[2 * m + 1] * dq[m]
                        xd[2 * m] += dq[m]
                        xd[2 * m + 1] += dqd[m]
                    for a in range(na):
                        i = idx[a]
                        if not math.isnan(fallen[i]):
                            continue
                        dx = 0.0
                        dv = 0.0
                        for m in range(nm):
                            dx += phis[i, m] * dq[m]
                            dv += phis[i, m] * dqd[m]
                        shift(w[i], p[i], dx, dv)
                xd[nd - 2] += dwork
            t = te
            if status != ST_DONE:
                break
        if status != ST_DONE:
            break
        t = t_grid
    info[0] = status
    info[1] = s
    info[2] = n_fs
    info[3] = t
    if coupled:
        info[4], info[5] = xd[0], xd[1]
    else:
        _prescribed(kind, surf, t, deck)
        info[4], info[5] = deck[1], deck[2]
    info[6], info[7] = xd[nd - 2], xd[nd - 1]


@numba.njit((_FORCE_T, _RATES_T, _EVENT_T, _SHIFT_T, types.int64, _vec, _mat, _mat, _mat, _vec,
             _vec, types.float64, types.float64, types.int64, types.int64, _vec, _mat, _vec,
             types.float64[:, :, ::1], _mat, _vec, types.boolean, _vec, types.boolean,
             types.int64, types.int64, types.int64, types.boolean), cache=True)
def _integrate(force, rates, event, shift, kind, surf, w, p, pos, breaks, t_next, h, t_end,
               stride, n_samples, ts, xs_out, fs_out, ws_out, steps, xd_info, skip, fallen,
               leave, depart_col, j_first, j_pause, deferred):
    """Fixed-step RK4 of deck and walkers from grid step ``j_first`` to ``t_end``, events at
    their times, pausing before grid step ``j_pause`` (so that Python sees signals; the next
    call, from ``j_first = j_pause``, goes on bit for bit: every local is rebuilt from the
    arguments, ``fallen``, ``p`` and ``t_next`` included).

    ``xd_info`` = (deck state xd (2K + 2: modes, W, D), info (9)): xd in at its initial value,
    out at the end. Steps also end at the times ``breaks`` (sorted: walkers stepping on or off
    the span, where phi_k(y_i(t)) has a kink or a jump). Samples every ``stride`` grid steps into
    ``ts`` / ``xs_out`` (S, 2K + 2: (q_k, qdot_k) or the prescribed deck's X, Xdot; W, D) /
    ``fs_out`` (total force) / ``ws_out`` (S, N, W); footsteps into ``steps`` (E, 3: time,
    walker, foot x). info gets (status, samples, footsteps, t_end reached, X, V, W, D, walker
    that fell), X and V: mode 1's or the prescribed deck's. ``skip``: the model freezes a
    walker off the span (its rates and force 0 there), so those walkers are not evaluated
    (:func:`_active`). ``fallen`` (N,): each walker's fall time (NaN in: none yet); with
    ``leave`` a walker who falls leaves the deck there (its force and rates no longer
    evaluated, no further events) and the run goes on, its departure passing on
    (:func:`pass_departure`, where ``depart_col`` >= 0 names the parameter row's departure
    column); without, the first fall ends the run (``ST_FELL``). ``deferred``: the deferred
    coupling (:func:`_integrate_deferred`, ``shift`` its kernel), else every event ends the
    crowd's step.
    """
    if deferred:
        _integrate_deferred(force, rates, event, shift, kind, surf, w, p, pos, breaks, t_next,
                            h, t_end, stride, n_samples, ts, xs_out, fs_out, ws_out, steps,
                            xd_info, skip, fallen, leave, depart_col, j_first, j_pause)
        return
    n, nw = w.shape[0], w.shape[1]
    nd = xs_out.shape[1]
    nm = (nd - 2) // 2
    xd = xd_info[:nd]
    info = xd_info[nd:]
    coupled = kind == SURF_BRIDGE or kind == SURF_SPAN
    k = np.empty((4, nd))
    kw = np.empty((4, n, nw))
    xs = np.empty(nd)
    ws = np.empty((n, nw))
    deck = np.zeros(DECK_SIZE)
    dxd = np.empty(nd)
    dw = np.empty((n, nw))
    fw = np.empty(n)
    phis = np.empty((n, nm))
    qdd = np.empty(nm)
    idx = np.empty(n, dtype=np.int64)
    rec = np.zeros(2)
    n_steps = int(round(t_end / h))
    cap = steps.shape[0]
    nb = breaks.shape[0]
    c = 0
    n_fs = int(info[2])
    s = int(info[1])
    status = ST_DONE
    t = j_first * h
    for j in range(j_first, n_steps + 1):
        if j == j_pause and j < n_steps:
            break
        if j % stride == 0 and s < n_samples:
            total = _flow(force, rates, kind, surf, t, xd, w, p, pos, dxd, dw, deck, fw, phis,
                          qdd, idx, _active(skip, surf, pos, t, idx, fallen))
            _record_sample(s, t, total, coupled, xd, deck, w, ts, xs_out, fs_out, ws_out)
            s += 1
        if j == n_steps:
            break
        t_grid = (j + 1) * h
        while True:  # events inside this step: integrate to each, apply, go on
            te = t_grid
            for i in range(n):
                if t_next[i] < te:
                    te = t_next[i]
            while c < nb and breaks[c] <= t:
                c += 1
            if c < nb and breaks[c] < te:
                te = breaks[c]
            if te > t:
                _rk4(force, rates, kind, surf, t, te - t, xd, w, p, pos, k, kw, xs, ws, deck,
                     fw, phis, qdd, skip, idx, fallen)
                t = te
            due = False
            for i in range(n):
                if t_next[i] <= t:
                    due = True
            if due:
                _flow(force, rates, kind, surf, t, xd, w, p, pos, dxd, dw, deck, fw, phis, qdd,
                      idx, _active(skip, surf, pos, t, idx, fallen))
                for i in range(n):
                    if t_next[i] <= t:
                        if coupled:  # the deck at this walker's place (it may be arriving)
                            for m in range(nm):
                                phis[i, m] = _phi(kind, surf, m, pos[i, 0] + pos[i, 1] * t)
                            deck_at(kind, surf, pos, phis, i, xd, qdd, nm, deck)
                        rec[0] = 0.0
                        rec[1] = 0.0
                        t_next[i] = event(w[i], p[i], deck, rec)
                        if math.isnan(t_next[i]):
                            fallen[i] = t
                            if leave:
                                t_next[i] = math.inf
                                if depart_col >= 0:
                                    pass_departure(p, t_next, fallen, depart_col, i, t)
                            else:
                                status = ST_FELL
                                info[8] = i
                        elif not t_next[i] > t:
                            status = ST_BAD_EVENT
                        if rec[1] != 0.0:
                            if n_fs >= cap:
                                status = ST_EVENTS_FULL
                            else:
                                steps[n_fs, 0] = t
                                steps[n_fs, 1] = i
                                steps[n_fs, 2] = rec[0]
                                n_fs += 1
            if status != ST_DONE or t >= t_grid:
                break
        if status != ST_DONE:
            break
        t = t_grid
    info[0] = status
    info[1] = s
    info[2] = n_fs
    info[3] = t
    if coupled:
        info[4], info[5] = xd[0], xd[1]
    else:
        _prescribed(kind, surf, t, deck)
        info[4], info[5] = deck[1], deck[2]
    info[6], info[7] = xd[nd - 2], xd[nd - 1]


def integrate(kernels: Kernels, surface: tuple[int, np.ndarray], states: np.ndarray,
              params: np.ndarray, next_events: np.ndarray, duration: float, timestep: float,
              sample_interval: float, max_events_per_walker: float, *,
              store_states: bool = True, positions: np.ndarray | None = None,
              initial: np.ndarray | None = None, frozen_off_span: bool = False,
              leave_on_fall: bool = False, depart_column: int = -1,
              session: checkpoint.Session | None = None, coupling: str = "auto") -> DeckRun:
    """Integrate the deck and the walkers from t = 0 to ``duration``.

    Args:
        kernels: the model's compiled kernels.
        surface: :func:`surface_vector` of the scenario (or any ``(kind, values)``).
        states: (N, W) initial walker states; params: (N, Q) walker parameters.
        next_events: (N,) each walker's first event time.
        duration, timestep: run length and fixed RK4 step [time units].
        sample_interval: spacing of the saved samples, rounded to whole timesteps.
        max_events_per_walker: an upper bound on footsteps per walker (sizes the table).
        store_states: keep the walkers' sampled states (False: only the deck and the force;
            ``states`` is then (S, N, 0)).
        positions: (N, 2) span positions ``y_i(t) = positions[i, 0] + positions[i, 1] t``
            [l0] (:func:`span_walkers`); required on a span, unused elsewhere.
        initial: (2K,) the deck's initial ``(q_k, qdot_k)`` (:func:`initial_deck`); required
            on a span; a bridge's default is its own ``(X0, V0)``.
        frozen_off_span: the model leaves a walker's state unchanged while it is off the span
            (its rates and force 0 there): those walkers are not evaluated, so a run costs as
            the crowd on the span, not all who cross it (a span only).
        leave_on_fall: the walkers are individuals: one who falls leaves the deck and the run
            goes on (``fall_times``); otherwise (P groups) the first fall ends the run.
        depart_column: the parameter row's column of a walker's scheduled departure, which
            passes on to the next walker when its walker falls first (-1: departures do not
            pass on, e.g. a span's crossers leave at its far end).
        session: the scenario's checkpoints (:mod:`mjbridge.checkpoint`; kind
            :data:`CHECKPOINT_KIND`): the run resumes from one and saves them at its pause
            points, where it also stops on SIGINT or SIGTERM.
        coupling: ``exact`` (every event ends the crowd's step), ``deferred`` (module
            docstring) or ``auto``: deferred from :data:`DEFERRED_FROM` walkers on.
    """
    if coupling not in COUPLINGS:
        raise ScenarioError(f"unknown coupling {coupling!r}; choose from "
                            f"{', '.join(COUPLINGS)}")
    kind, values = surface
    values = np.ascontiguousarray(values, dtype=np.float64)
    nm = n_modes((kind, values))
    if coupling == "auto":
        coupling = "deferred" if states.shape[0] >= DEFERRED_FROM else "exact"
    deferred = coupling == "deferred"
    states = np.ascontiguousarray(states, dtype=np.float64).copy()
    params = np.array(params, dtype=np.float64, order="C")  # a copy: departures may pass on
    t_next = np.ascontiguousarray(next_events, dtype=np.float64).copy()
    n, nw = states.shape
    if params.shape[0] != n or t_next.shape != (n,):
        raise ScenarioError("walker states, parameters and event times differ in length")
    if kind == SURF_SPAN and (positions is None or initial is None):
        raise ScenarioError("a span needs the walkers' positions and the modes' initial state")
    pos = (np.zeros((n, 2)) if positions is None
           else np.ascontiguousarray(positions, dtype=np.float64))
    if pos.shape != (n, 2):
        raise ScenarioError(f"walker positions have shape {pos.shape}, expected ({n}, 2)")
    xd_info = np.zeros(2 * nm + 2 + 9)
    xd_info[2 * nm + 2 + 8] = -1.0
    if initial is not None:
        xd_info[:2 * nm] = np.asarray(initial, dtype=np.float64).reshape(2 * nm)
    elif kind == SURF_BRIDGE:
        xd_info[:2] = values[3], values[4]
    breaks = (span_breaks(values, pos, duration) if kind == SURF_SPAN else np.zeros(0))
    stride = max(1, int(round(sample_interval / timestep)))
    n_steps = int(round(duration / timestep))
    n_samples = n_steps // stride + 1
    cap = int(math.ceil(max_events_per_walker)) * n + 1
    kept = n_samples if store_states else 1
    need = 8.0 * ((4 + 2 * nm) * n_samples + kept * n * nw + 3 * cap + 13 * n * nw
                  + n * (nm + 10))
    check_memory(need, "the run", f"{n} walkers, run.duration = {duration:g}, "
                 f"run.sample_interval = {sample_interval:g}: {n_samples} samples")
    ts = np.zeros(n_samples)
    xs = np.zeros((n_samples, 2 * nm + 2))
    fs = np.zeros(n_samples)
    ws = np.zeros((kept, n, nw))
    steps = np.zeros((cap, 3))
    fallen = np.full(n, np.nan)
    info = xd_info[2 * nm + 2:]
    run_arrays = {"states": states, "params": params, "t_next": t_next, "fallen": fallen,
                  "deck": xd_info}
    samples = {"ts": ts, "xs": xs, "fs": fs, "ws": ws}
    wall0 = 0.0
    if session is not None and session.resume is not None:
        wall0 = _restore(session.loaded(CHECKPOINT_KIND), run_arrays, samples, steps,
                         store_states)
    start = time.perf_counter()
    per_call = runcontrol.steps_per_call(n)  # a work budget per call: Python sees signals
    j = int(round(info[3] / timestep))  # 0, or where a resumed run paused
    saving = session is not None and session.path is not None
    with runcontrol.deferred() if saving else contextlib.nullcontext() as held:
        while True:
            _integrate(kernels.force, kernels.rates, kernels.event, kernels.shift, int(kind),
                       values, states, params, pos, breaks, t_next, float(timestep),
                       float(n_steps * timestep), stride, n_samples, ts, xs, fs, ws, steps,
                       xd_info, bool(frozen_off_span and kind == SURF_SPAN), fallen,
                       bool(leave_on_fall), int(depart_column), j,
                       min(j + per_call, n_steps), deferred)
            j = int(round(info[3] / timestep))
            if int(info[0]) != ST_DONE or j >= n_steps:
                break
            if held is not None:
                session.pause_point(held, CHECKPOINT_KIND, float(info[3]),
                                    wall0 + time.perf_counter() - start,
                                    partial(_checkpoint, run_arrays, samples, steps,
                                            store_states))
    wall = wall0 + time.perf_counter() - start
    if int(info[0]) == ST_EVENTS_FULL:
        raise RuntimeError(f"footstep table full ({cap} rows): max_events_per_walker "
                           f"{max_events_per_walker:g} is too small for this model")
    if int(info[0]) == ST_BAD_EVENT:
        raise RuntimeError("a walker's event kernel scheduled its next event at or before the "
                           "present one")
    s, e = int(info[1]), int(info[2])
    kept_states = ws[:s] if store_states else ws[:s, :, :0]
    return DeckRun(t=ts[:s], x=xs[:s, 0], v=xs[:s, 1], force=fs[:s], work=xs[:s, -2],
                   loss=xs[:s, -1], states=kept_states,
                   modes=xs[:s, :2 * nm].reshape(s, nm, 2), footsteps=steps[:e],
                   end_time=float(info[3]),
                   final_x=float(info[4]), final_v=float(info[5]), final_work=float(info[6]),
                   final_loss=float(info[7]), final_modes=xd_info[:2 * nm].reshape(nm, 2).copy(),
                   final_states=states, next_events=t_next, positions=pos,
                   wall_seconds=wall, fell=int(info[8]) if int(info[0]) == ST_FELL else None,
                   fall_times=fallen if leave_on_fall else None, params=params,
                   coupling=coupling)


CHECKPOINT_KIND = "analytic-deck"


def _checkpoint(run_arrays: dict, samples: dict, steps: np.ndarray,
                store_states: bool) -> dict[str, np.ndarray]:
    """The arrays of a deck run between two calls of :func:`_integrate` (every local of the
    compiled loop is rebuilt from them): the state, the samples and footsteps so far."""
    info = run_arrays["deck"][-9:]
    s, e = int(info[1]), int(info[2])
    out = dict(run_arrays)
    out.update({k: (v if k == "ws" and not store_states else v[:s]) for k, v in samples.items()})
    out["steps"] = steps[:e]
    return out


def _restore(loaded, run_arrays: dict, samples: dict, steps: np.ndarray,
             store_states: bool) -> float:
    """Put a checkpoint (:func:`_checkpoint`) back into this run's arrays, each checked
    against its own shape; returns the wall time of the earlier sessions."""
    for name, cur in run_arrays.items():  # event and departure times may be infinite
        cur[...] = loaded.array(name, cur.shape, cur.dtype,
                                infinite=name in ("params", "t_next"))
    info = run_arrays["deck"][-9:]
    s, e = int(info[1]), int(info[2])
    if not (0 <= s <= samples["ts"].shape[0] and 0 <= e <= steps.shape[0]
            and int(info[0]) == ST_DONE):
        raise checkpoint.CheckpointError(f"{loaded.path}: damaged checkpoint (counters)")
    for name, cur in samples.items():
        if name == "ws" and not store_states:
            cur[...] = loaded.array(name, cur.shape, cur.dtype)
        else:
            cur[:s] = loaded.array(name, (s, *cur.shape[1:]), cur.dtype)
    steps[:e] = loaded.array("steps", (e, steps.shape[1]), steps.dtype)
    if float(info[3]) != loaded.t:
        raise checkpoint.CheckpointError(f"{loaded.path}: damaged checkpoint (times disagree)")
    return loaded.wall_seconds


def span_breaks(surf: np.ndarray, positions: np.ndarray, duration: float) -> np.ndarray:
    """Sorted times in (0, duration) at which a walker moving along the span reaches y = 0 or
    y = L (where phi_k(y_i(t)) has a kink or a jump: the integrator ends its steps there)."""
    y0, v = positions[:, 0], positions[:, 1]
    moving = v != 0.0
    ends = np.array([0.0, surf[S_LENGTH]])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (ends[None, :] - y0[moving, None]) / v[moving, None]
    t = t.ravel()
    return np.unique(t[(t > 0.0) & (t < duration)])


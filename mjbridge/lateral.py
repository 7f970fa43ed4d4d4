"""The lateral (1-D) walker models' shared vocabulary, for both engines that run them.

The kernels' signatures and the deck vector they read, the deck's surface vector and its
state at a walker's place (:func:`deck_at`), where the walkers are on a span and when they
walk on and off, their lanes, and the common :class:`~mjbridge.result.Result` (:func:`assemble`).
The analytic engine's integrator (:mod:`mjbridge.analytic.deck`, whose docstring documents the
kernels and the Result layout) and the MuJoCo engine's lateral walkers
(:mod:`mjbridge.mujoco.lateral`) both build on it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from numba import types

from mjbridge.crowd import lane_lines
from mjbridge.crowd import surface_vector as registry_vector
from mjbridge.errors import ScenarioError
from mjbridge.result import Fall, Result
from mjbridge.surfaces import span as span_surface
from mjbridge.surfaces.span import (
    S_NMODES,
    path_rate,
    span_position,
    span_slopes,
)
from mjbridge.walkers.base import (  # noqa: F401  (the kernels' vocabulary, re-exported)
    DECK_SIZE,
    EVENT_SIG,
    FORCE_SIG,
    RATES_SIG,
    SHIFT_SIG,
    Kernels,
    _mat,
    _vec,
    schedule,
    span_refusals,
)

SURF_GROUND, SURF_TREADMILL, SURF_BRIDGE, SURF_SPAN = 0, 1, 2, 3
_SURF_CODES = {"ground": SURF_GROUND, "treadmill": SURF_TREADMILL, "bridge": SURF_BRIDGE,
               "span": SURF_SPAN}
STATE_SLOTS = 6  # per-walker slots of Result.final_state

_FORCE_T = types.FunctionType(FORCE_SIG)
_RATES_T = types.FunctionType(RATES_SIG)
_EVENT_T = types.FunctionType(EVENT_SIG)
_SHIFT_T = types.FunctionType(SHIFT_SIG)


def surface_vector(scenario) -> tuple[int, np.ndarray]:
    """The deck as the integrator reads it: ``(kind, values)``.

    ``values`` = ``(M, B, K, X0, V0, 0)`` for a bridge, ``(A, omega, phase, 0, 0, 0)`` for a
    treadmill, zeros for ground, the registry's surface vector with its tail for a span
    (:mod:`mjbridge.surfaces.span`: its modes and shapes).
    """
    s = scenario.surface
    kind = _SURF_CODES[s.kind]
    if kind == SURF_SPAN:
        return kind, registry_vector(scenario)
    v = np.zeros(6)
    if kind == SURF_BRIDGE:
        b = s.bridge
        v[:5] = (b.mass, b.damping, b.stiffness, b.initial_displacement, b.initial_velocity)
    elif kind == SURF_TREADMILL:
        tm = s.treadmill
        v[:3] = (tm.amplitude, tm.angular_frequency, tm.phase)
    return kind, v


def n_modes(surface: tuple[int, np.ndarray]) -> int:
    """Modes K the integrator carries: the span's, else 1 (the bridge's X, or the prescribed
    deck's sampled X)."""
    kind, values = surface
    return int(values[S_NMODES]) if kind == SURF_SPAN else 1


def initial_deck(scenario, surface: tuple[int, np.ndarray]) -> np.ndarray:
    """(2K,) initial ``(q_1, qdot_1, ..., q_K, qdot_K)`` of the deck."""
    kind, values = surface
    if kind == SURF_SPAN:
        q, qd = scenario.surface.span.initial()
        return np.stack([q, qd], axis=1).ravel()
    if kind == SURF_BRIDGE:
        return np.array([values[3], values[4]])
    return np.zeros(2)


@numba.njit(cache=True, inline="always")
def deck_at(kind, surf, pos, phis, i, xd, qdd, nm, deck):
    """The deck at walker ``i``'s place at time ``deck[0]`` into ``deck[1:6]``: ``sum_k phi_k
    q_k``, its sway rate and acceleration (modal state ``xd``, accelerations ``qdd``) and, on
    a span under a walker moving at v = ``pos[i, 1]``, the convective parts C and Cacc of the
    rates of X(y_i(t), t) along its path (module docstring; shape slopes from
    :func:`mjbridge.surfaces.span.span_slopes`)."""
    x = 0.0
    v = 0.0
    a = 0.0
    for k in range(nm):
        x += phis[i, k] * xd[2 * k]
        v += phis[i, k] * xd[2 * k + 1]
        a += phis[i, k] * qdd[k]
    deck[1] = x
    deck[2] = v
    deck[3] = a
    c = 0.0
    ca = 0.0
    speed = pos[i, 1]
    if kind == SURF_SPAN and speed != 0.0:
        y = pos[i, 0] + speed * deck[0]
        for k in range(nm):
            d1, d2 = span_slopes(surf, k, y)
            c += d1 * xd[2 * k]
            ca += 2.0 * d1 * xd[2 * k + 1] + speed * d2 * xd[2 * k]
        c *= speed
        ca *= speed
    deck[4] = c
    deck[5] = ca


@dataclass
class DeckRun:
    """What :func:`integrate` returns (mjbridge's units).

    Attributes:
        t: (S,) sample times; x, v: (S,) deck displacement and velocity (mode 1's q_1, qdot_1
            on a span); force: (S,) the walkers' total force on the deck [m_h g]; work, loss:
            (S,) ``int sum_i F_i Xdot(y_i) dt`` and ``int sum_k B_k qdot_k^2 dt`` from 0
            [m_h g l0]; states: (S, N, W) walker states.
        footsteps: (E, 3) time, walker, foot lateral position (surface frame).
        end_time, final_x, final_v, final_work, final_loss: where the run stopped.
        final_states: (N, W); next_events: (N,) each walker's next event.
        modes: (S, K, 2) each mode's q_k, qdot_k (K = 1: x, v); final_modes: (K, 2); None
            from an integrator of one mode (x, v are its).
        positions: (N, 2) each walker's span position ``y_i(t) = positions[i, 0] +
            positions[i, 1] t`` [l0] (zeros off a span).
        fell: the walker that fell and ended the run at ``end_time`` (P groups), or None.
        wall_seconds: time of the compiled loop [s].
        fall_times: (N,) when each walker fell, NaN for one that did not (an individual
            walker's fall takes it off the deck; the run goes on).
        params: (N, Q) the walkers' parameter rows at the end (an individual walker's
            departure passes on from a walker who fell before it); None: the rows given.
        coupling: how an event reached the rest of the crowd (``exact``: every event ended
            the crowd's step; ``deferred``: :mod:`mjbridge.analytic.deck`).
    """

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    force: np.ndarray
    work: np.ndarray
    loss: np.ndarray
    states: np.ndarray
    footsteps: np.ndarray
    end_time: float
    final_x: float
    final_v: float
    final_work: float
    final_loss: float
    final_states: np.ndarray
    next_events: np.ndarray
    wall_seconds: float
    fell: int | None = None
    modes: np.ndarray | None = None
    final_modes: np.ndarray | None = None
    positions: np.ndarray | None = None
    fall_times: np.ndarray | None = None
    params: np.ndarray | None = None
    coupling: str = "exact"


@dataclass(frozen=True)
class SpanWalkers:
    """Where the lateral walkers are on a span.

    Attributes:
        positions: (N, 2): ``y_i(t) = positions[i, 0] + positions[i, 1] t`` [l0].
        arrive, depart: (N,) when each walker steps onto the span (y = 0) and off it (y = L)
            [time units]; 0 and inf for walkers that stay on it.
        crossing: the walkers cross the span (individual walkers, or ``span.advance``).
    """

    positions: np.ndarray
    arrive: np.ndarray
    depart: np.ndarray
    crossing: bool


def span_walkers(scenario, n: int, arrive: np.ndarray | None = None) -> SpanWalkers:
    """The span positions of ``n`` lateral walkers of ``scenario``.

    Individual walkers (``arrive`` given: the ``[walkers]`` schedule) enter at y = 0 at their
    arrival and walk along the span at their own speed, ``biped.speed`` + ``walkers.speed_sd``
    x N(0, 1) (the biped crossers' speeds; no spread by default, no source gives one; drawn
    from the scenario's seed apart from the model's own draws) until they pass y = L, L / speed
    later. A fixed crowd stands
    where ``span.placement`` puts it (mid-span, ``span.start``, or walker i at (i + 1/2) L / n)
    and, with ``span.advance``, walks from there at ``biped.speed`` and steps off at L.
    """
    span_refusals(scenario)
    sp = scenario.surface.span
    length = sp.span().length_nd
    speed = scenario.biped.speed
    pos = np.zeros((n, 2))
    if arrive is not None:
        arrive = np.asarray(arrive, dtype=float)
        rng = np.random.default_rng([scenario.crowd.seed, 2])
        speeds = speed + scenario.walkers.speed_sd * rng.standard_normal(n)
        if np.any(speeds <= 0.0):
            raise ScenarioError("a walker drew a walking speed at or below 0: lower "
                                "walkers.speed_sd")
        pos[:, 0] = -speeds * arrive
        pos[:, 1] = speeds
        return SpanWalkers(pos, arrive.copy(), arrive + length / speeds, True)
    surf = surface_vector(scenario)[1]
    pos[:, 0] = [span_position(surf, i, n, 0.0) for i in range(n)]  # the bipeds' placement
    depart = np.full(n, math.inf)
    if sp.advance:
        pos[:, 1] = speed
        depart = (length - pos[:, 0]) / speed
    return SpanWalkers(pos, np.zeros(n), depart, bool(sp.advance))


def lanes(n: int, spacing: float) -> np.ndarray:
    """(n,) walking-line offsets centred on the deck's axis [l0] (for viewing only)."""
    return (np.arange(n) - 0.5 * (n - 1)) * spacing


def assemble(scenario, run: DeckRun, *, engine: str, lateral: np.ndarray,
             lateral_velocity: np.ndarray, foot: np.ndarray, height: np.ndarray,
             speed: np.ndarray, step_frequencies: np.ndarray, masses: np.ndarray,
             stats: dict | None = None, fall_reason: str = "fell"):
    """The common :class:`~mjbridge.result.Result` of a lateral model's run.

    Args:
        scenario: the scenario run.
        run: what :func:`integrate` returned.
        engine: the engine's name.
        lateral, lateral_velocity, foot: (S, N) each walker's lateral centre of mass y and its
            rate relative to the deck, and its stance foot u, surface frame [l0, sqrt(g l0)].
        height: (N,) pendulum height [l0]; speed: (N,) walking speed [sqrt(g l0)].
        step_frequencies: (N,) nominal step frequencies [1/time unit]; masses: (N,) [m_h].
        stats: engine counters.
        fall_reason: the reason recorded when a walker fell.
    """
    n = run.states.shape[1]
    if scenario.walkers.enabled:  # individual walkers in turn across the lanes, as the biped's
        line = lane_lines(n, scenario.crowd.lane_spacing)
    else:
        line = lanes(n, scenario.crowd.lane_spacing)
    t = run.t
    s = t.size
    on_span = scenario.surface.kind == "span"
    if on_span:  # each walker on the deck at its own place y_i(t)
        along = run.positions[None, :, 0] + run.positions[None, :, 1] * t[:, None]
        speed = run.positions[:, 1] if scenario.walkers.enabled else speed
        phi = scenario.surface.span.span().phi(along)  # (K, S, N)
        deck_x = np.einsum("ksn,sk->sn", phi, run.modes[:, :, 0])
        # the rate of the deck under each walker along its path: sway plus convective part
        deck_v = np.einsum("ksn,sk->sn", phi, run.modes[:, :, 1]) + path_rate(
            surface_vector(scenario)[1], np.ascontiguousarray(run.modes[:, :, 0]),
            np.ascontiguousarray(along), np.ascontiguousarray(run.positions[:, 1]))
    else:
        along = t[:, None] * speed[None, :]
        deck_x, deck_v = run.x[:, None], run.v[:, None]
    body = np.zeros((s, n, 6))
    body[:, :, 0] = deck_x + line[None, :] + lateral
    body[:, :, 1] = along
    body[:, :, 2] = height[None, :]
    body[:, :, 3] = deck_v + lateral_velocity
    body[:, :, 4] = speed[None, :]
    fp = np.zeros((s, n, 2))
    fp[:, :, 0] = line[None, :] + foot
    steps = np.zeros((run.footsteps.shape[0], 12))
    if steps.shape[0]:
        who = run.footsteps[:, 1].astype(np.int64)
        steps[:, 0] = run.footsteps[:, 0]
        steps[:, 1] = who
        steps[:, 2] = line[who] + run.footsteps[:, 2]
        steps[:, 3] = (run.positions[who, 0] + run.positions[who, 1] * run.footsteps[:, 0]
                       if on_span else run.footsteps[:, 0] * speed[who])
    # the forward position of the stance foot: that of its footfall
    for i in range(n):
        mine = steps[steps[:, 1] == i]
        if mine.shape[0]:
            k = np.searchsorted(mine[:, 0], t, side="right") - 1
            fp[:, i, 1] = np.where(k >= 0, mine[np.maximum(k, 0), 3], 0.0)
    # the span's layout (mjbridge.surfaces.span): mode 1 first, modes 2..K after the walkers
    nm = 1 if run.modes is None else run.modes.shape[1]
    final = np.zeros(2 + STATE_SLOTS * n + 2 * (nm - 1))
    final[0], final[1] = run.final_x, run.final_v
    width = min(STATE_SLOTS, run.final_states.shape[1])
    final[2:2 + STATE_SLOTS * n].reshape(n, STATE_SLOTS)[:, :width] = \
        run.final_states[:, :width]
    if nm > 1:
        final[2 + STATE_SLOTS * n:] = run.final_modes[1:].ravel()
    if run.fell is not None:  # the group that fell: its state at the fall is not a gait's
        final[2 + STATE_SLOTS * run.fell:2 + STATE_SLOTS * (run.fell + 1)] = np.nan
    if on_span:  # bridge_x, bridge_v: the deck at mid-span
        bridge_x, bridge_v = span_surface.SURFACE.reference_deck(run.modes,
                                                                 surface_vector(scenario)[1])
        modes = run.modes.copy()
    else:
        bridge_x, bridge_v, modes = run.x.copy(), run.v.copy(), None
    info = {"integration_steps": int(round(run.end_time / scenario.run.timestep)),
            "footsteps": int(steps.shape[0]), "deck_work": run.final_work,
            "deck_damping_loss": run.final_loss, "coupling": run.coupling}
    info.update(stats or {})
    return Result(scenario=scenario, engine=engine, t=t, bridge_x=bridge_x,
                  bridge_v=bridge_v, modes=modes, body=body, foot=fp, next_foot=np.zeros((s, n, 2)),
                  planned=np.zeros((s, n), dtype=bool), footsteps=steps,
                  step_frequencies=np.asarray(step_frequencies, dtype=np.float64),
                  step_lengths=np.asarray(speed / step_frequencies, dtype=np.float64),
                  masses=np.asarray(masses, dtype=np.float64), line_x=line,
                  extra_leg_work=np.zeros((n, 2)),
                  falls=falls_of(run, fall_reason),
                  end_time=run.end_time,
                  final_state=final, wall_seconds=run.wall_seconds, stats=info)


def deck_energy(scenario, x, v):
    """Mechanical energy of the bridge mode ``(M Xdot^2 + K X^2) / 2`` [m_h g l0]."""
    b = scenario.surface.bridge
    return 0.5 * (b.mass * np.asarray(v) ** 2 + b.stiffness * np.asarray(x) ** 2)


@numba.njit(cache=True)
def pass_departure(p, t_next, fallen, col, i, t):
    """Walker ``i`` fell at t: the departures not yet made by it and the walkers after it (in
    arrival order, which is index order) pass on, each to the next walker still walking, as
    the biped's individual walkers' departures take the first walker on the deck
    (:class:`mjbridge.crowd.Schedule`); the last such departure goes to nobody. ``col``: the
    parameter row's departure column. A walker whose departure came earlier has its next event
    brought forward to it."""
    n = p.shape[0]
    carry = p[i, col]
    p[i, col] = math.inf
    for m in range(i + 1, n):
        if not (carry > t) or math.isinf(carry):  # no departure left to pass on
            break
        if not math.isnan(fallen[m]) or p[m, col] <= t:  # fallen, or departed already
            continue
        mine = p[m, col]
        p[m, col] = carry
        if carry < t_next[m]:
            t_next[m] = carry
        carry = mine


def falls_of(run: DeckRun, reason: str) -> list[Fall]:
    """The run's falls, in time order: every walker of ``run.fall_times``, or the one that
    ended the run (``run.fell``)."""
    if run.fall_times is None:
        return [] if run.fell is None else [Fall(run.fell, run.end_time, reason)]
    who = np.flatnonzero(np.isfinite(run.fall_times))
    out = [Fall(int(i), float(run.fall_times[i]), reason) for i in who]
    return sorted(out, key=lambda f: (f.time, f.biped))


def mark_off_deck(result, off: np.ndarray, gone: np.ndarray, arrive: np.ndarray,
                  depart: np.ndarray) -> None:
    """Individual walkers off the deck in ``result`` (in place): their samples NaN where
    ``off`` (S, N), their final state NaN where ``gone`` (N,); ``arrival_times`` = ``arrive``,
    ``departure_times`` = ``depart`` where the run reached it (else NaN)."""
    n = off.shape[1]
    for a in (result.body, result.foot, result.next_foot):
        a[off] = np.nan
    result.final_state[2:2 + STATE_SLOTS * n].reshape(n, STATE_SLOTS)[gone] = np.nan
    result.arrival_times = np.asarray(arrive, dtype=float)
    result.departure_times = np.where(depart <= result.end_time, depart, np.nan)


def mark_schedule(scenario, result, rows: np.ndarray, arrive_col: int, depart_col: int) -> None:
    """Individual walkers of a footfall model (in place, either engine): NaN off the deck
    (before arrival, from departure or fall), their arrival and departure times, only the
    footfalls on the deck (span: from y = 0 to y = L; a fallen walker's last is the one it fell
    at). ``rows``: the run's parameter rows at its end (departures passed on from walkers who
    fell), their arrival and departure in columns ``arrive_col``, ``depart_col``."""
    if not scenario.walkers.enabled:
        return
    if scenario.surface.kind == "span":
        where = span_walkers(scenario, rows.shape[0],
                             scenario.walkers.arrival_times(scenario.run.duration,
                                                            scenario.crowd.pedestrians))
        arrive, depart = where.arrive, where.depart.copy()
    else:
        arrive, depart = rows[:, arrive_col], rows[:, depart_col].copy()
    fell = np.full(arrive.shape, np.inf)
    for f in result.falls:
        fell[f.biped] = f.time
        depart[f.biped] = np.inf  # it left by its fall, not by a departure
    t = result.t[:, None]
    off = (t < arrive[None, :]) | (t >= depart[None, :]) | (t >= fell[None, :])
    gone = ((result.end_time < arrive) | (result.end_time >= depart)
            | (result.end_time >= fell))
    mark_off_deck(result, off, gone, arrive, depart)
    steps = result.footsteps
    who = steps[:, 1].astype(np.int64)
    on = ((steps[:, 0] >= arrive[who]) & (steps[:, 0] < depart[who])
          & (steps[:, 0] <= fell[who]))
    result.footsteps = steps[on]  # the footfalls on the deck
    result.stats["footsteps"] = int(on.sum())

"""Individual walkers crossing a span (:mod:`mjbridge.surfaces.span`) on the analytic engine.

Every pedestrian is one biped of its own (the walkers' draws and arrival schedule of
:func:`mjbridge.crowd.draw_walkers` and :class:`mjbridge.crowd.Schedule`). A walker steps on at
the span's end u = 0 on its walking line (the lanes across the width, :func:`lane_lines`), walks
along it with its stance foot at u = its forward foot position, and leaves when its stance foot
has passed the far end u = L: beyond L every mode shape is 0, so from its first heel strike there
it neither moves with the deck nor forces it, and taking it off at the next check (every
``CHECK`` time units, on the time grid) changes nothing in the deck's motion. The schedule's own
departures (first in, first out) and falls take walkers off as on the bridge.

Between arrivals, departures and checks the walkers on the deck are integrated with one of the
couplings of :mod:`mjbridge.analytic.engine`, by the rule of
:func:`mjbridge.analytic.couplings.coupling` with the run's N walkers in place of P:

* ``exact``: the fast path (:func:`mjbridge.analytic.fast.advance`) or the accurate path
  (:func:`mjbridge.analytic.accurate.advance_accurate`, to bound the fast path's error), both
  exact in the events (every heel strike projects every stance leg with the modal mass matrix),
  so the cost per event grows with the crowd on the deck;
* ``deferred`` (from :data:`~mjbridge.analytic.couplings.DEFERRED_FROM` walkers on): the
  individual engine's core (:func:`mjbridge.analytic.individual.advance`), a heel strike
  applied to its own walker, the modes and the other legs corrected once per grid step, O(1)
  per event; a walker who falls steps off at the end of that grid step.

The loop's pause points (:mod:`mjbridge.runcontrol`, :mod:`mjbridge.checkpoint`) are the ends
of these stretches: each stretch starts afresh from the walkers, the modes and the schedule, so
a run saved there and resumed goes on bit for bit. The accurate path also pauses inside a
stretch, at its first event after :data:`mjbridge.analytic.accurate.PAUSE_S` of wall time
(every segment between two events is its own ``solve_ivp`` call to the stretch's end): the
walkers are put back as at a stretch's end, and the stretch then goes on from them to the
same end, their heel-strike work on the other legs carried over, so where it paused does not
change the result.
"""

from __future__ import annotations

import contextlib
import math
import time
from functools import partial
from typing import TYPE_CHECKING

import numpy as np
from tqdm import tqdm

from mjbridge import checkpoint, core, runcontrol
from mjbridge.analytic import fast, individual
from mjbridge.analytic.couplings import coupling
from mjbridge.core import NB, NCTR, NFOOT, CrowdModel, CrowdState, Recorder
from mjbridge.crowd import (
    CHECK,
    Schedule,
    arrival_state,
    check_individual,
    crossing_surface,
    draw_walkers,
    grid_time,
    initial_state,
)
from mjbridge.params import Scenario
from mjbridge.result import Fall, Result
from mjbridge.surfaces import span as span_surface

if TYPE_CHECKING:
    from mjbridge.analytic.accurate import AccurateEngine

class _Log:
    """The run's sample arrays and footstep log as the paths write them (a
    :class:`~mjbridge.core.Recorder`'s fields: walkers come and go, the samples go on)."""

    def __init__(self, n_samples, dt, steps):
        self.sample_dt = dt
        self.t = np.zeros(n_samples)
        self.steps = steps
        self.ctr = np.zeros(NCTR, dtype=np.int64)
        self.fall_time = math.nan

    def on_deck(self, n, size):
        """Fresh sample arrays for ``n`` walkers on the deck, state size ``size``."""
        s = self.t.shape[0]
        self.y = np.zeros((s, size))
        self.foot = np.zeros((s, n, 2))
        self.plan = np.zeros((s, n, 2))
        self.armed = np.zeros((s, n), dtype=np.int64)

    grow_steps = Recorder.grow_steps


def _advance_fast(model, state, t_stop, h, log):
    """The fast path from ``state`` to ``t_stop`` or a fall: ``(status, falls)``, the falls'
    walkers indices into ``model``."""
    tstate = np.array([state.t, math.nan, math.nan])  # (the third: a pause's grid)
    while True:
        status = fast.advance(
            tstate, state.y, state.foot, state.plan, state.armed, state.t_hs, model.mass,
            model.line_x, model.gait, model.surf, model.ctrl, h, t_stop, log.sample_dt, log.t,
            log.y, log.foot, log.plan, log.armed, log.steps, state.extra_work, log.ctr, 0,
            runcontrol.WORK_BUDGET)
        if status == core.ST_PAUSED:  # back in Python once a budget (a signal is seen here)
            continue
        if status != core.ST_CAPACITY:
            break
        log.grow_steps()
    state.t = float(tstate[0])
    falls = []
    if status == core.ST_FELL:
        log.fall_time = tstate[1]
        falls.append(core.fall_from(log))
    return status, falls


def _advance_deferred(model, state, t_stop, h, log):
    """The deferred coupling from ``state`` to ``t_stop`` or the end of the grid step in which
    some walkers fell: ``(status, falls)``, the falls' walkers indices into ``model``."""
    n = model.groups
    ids = np.arange(n, dtype=np.int64)
    fell = np.zeros(n, dtype=np.int64)
    reason = np.zeros(n, dtype=np.int64)
    fall_t = np.zeros(n)
    fstate = np.array([state.t, 0.0])
    gi_stop = round(t_stop / h)
    per_call = runcontrol.steps_per_call(n)
    while True:  # calls of about one work budget (runcontrol), on the grid: the same result
        gi = round(fstate[0] / h)
        chunk = gi_stop if gi_stop - gi <= per_call else gi + per_call
        status = individual.advance(
            fstate, state.y, state.foot, state.plan, state.armed, state.t_hs, ids, model.mass,
            model.line_x, model.gait, model.surf, model.ctrl, h, chunk * h, log.sample_dt,
            log.t, log.y, log.foot, log.plan, log.armed, log.steps, log.ctr, fell, reason,
            fall_t, state.extra_work)
        if status == core.ST_CAPACITY:
            log.grow_steps()
            continue
        if status == core.ST_DONE and chunk < gi_stop:
            continue
        break
    state.t = float(fstate[0])
    falls = [Fall(int(i), float(fall_t[i]), core.FALL_REASONS[int(reason[i])])
             for i in np.flatnonzero(fell)]
    return status, falls


def simulate_crossing(scenario: Scenario, *, progress: bool = False,
                      accurate: AccurateEngine | None = None, choice: str = "auto") -> Result:
    """Run the individual walkers of ``scenario`` crossing its span (module docstring) on the
    analytic engine's fast path with the coupling ``choice`` (``auto``, ``exact`` or
    ``deferred``), or on its accurate path at ``accurate``'s tolerances (exact)."""
    h = scenario.run.timestep
    duration = scenario.run.duration
    dt = scenario.run.sample_interval
    check_individual(scenario)
    rng = scenario.rng()
    model, arrivals = draw_walkers(scenario, rng)
    if accurate is not None:
        engine, mode = accurate.name, "exact"

        def advance(model, state, t_stop, h, log):
            status, fall = accurate.advance_to(model, state, t_stop, log, pause=True)
            return status, [] if fall is None else [fall]
    else:
        engine = "analytic"
        mode = coupling(scenario, model.groups, True, choice)
        advance = _advance_deferred if mode == "deferred" else _advance_fast
    template = initial_state(scenario, model, rng)
    surf = crossing_surface(model.surf)
    length = float(surf[span_surface.S_LENGTH])
    n_modes = int(surf[span_surface.S_NMODES])
    p = model.groups
    n_samples = int(math.floor(duration / dt + 1e-9)) + 1
    body_s = np.full((n_samples, p, NB), np.nan)
    foot_s = np.full((n_samples, p, 2), np.nan)
    plan_s = np.full((n_samples, p, 2), np.nan)
    armed_s = np.zeros((n_samples, p), dtype=np.int64)
    modes_s = np.zeros((n_samples, n_modes, 2))
    on_deck = np.clip(duration - arrivals, 0.0, None)
    log = _Log(n_samples, dt, np.zeros((int(np.sum(on_deck / model.gait[:, core.G_TIME]) * 1.1)
                                        + 8 * p + 64, NFOOT)))
    ctr = log.ctr
    # (q_1, qdot_1, q_2, ..., then the TMDs' x_1, xdot_1, ...)
    q = np.concatenate([template.y[:2], template.y[2 + NB * p:]])
    ids = np.zeros(0, dtype=np.int64)
    body = np.zeros((0, NB))
    foot = np.zeros((0, 2))
    plan = np.zeros((0, 3))
    armed = np.zeros(0, dtype=np.int64)
    t_hs = np.zeros(0)
    schedule = Schedule(arrivals, scenario.walkers.departures, h)
    falls: list[Fall] = []
    departed: list[list[float]] = []
    samples = (log.t, body_s, foot_s, plan_s, armed_s, modes_s)
    session = checkpoint.session_for(scenario)
    kind = CHECKPOINT_KIND if accurate is None else ACCURATE_KIND
    t = 0.0
    wall0 = 0.0
    # A stretch paused before its end (the accurate path): its end (else NaN), and the walkers'
    # work of the other legs' heel strikes since their own (CrowdState.extra_work) then.
    stretch = np.full(1, math.nan)
    extra = np.zeros((0, 2))
    if session is not None and session.resume is not None:
        t, wall0, q, walkers = _restore(session.loaded(kind), q, schedule, falls, departed,
                                        samples, log, stretch)
        ids, body, foot, plan, armed, t_hs, extra = walkers
    saving = session is not None and session.path is not None
    bar = None
    if progress:
        bar = tqdm(total=round(duration), unit="t", desc="simulate", leave=False, disable=None)
    start = time.perf_counter()

    def keep(mask):
        nonlocal ids, body, foot, plan, armed, t_hs
        ids, body, foot, plan, armed, t_hs = (a[mask] for a in (ids, body, foot, plan, armed,
                                                                 t_hs))

    try:
        with runcontrol.deferred() if saving else contextlib.nullcontext() as held:
            while True:
                if math.isnan(stretch[0]):
                    came, gone = schedule.due(t)
                    for k in came:
                        y_now = np.concatenate([q[:2], np.zeros(NB * (ids.size + 1)), q[2:]])
                        x_deck, _ = span_surface.span_deck(
                            surf, y_now, float(template.foot[k, 1]), 2 + NB * (ids.size + 1))
                        b, f, pl, a, th = arrival_state(model, template, k, t, float(x_deck))
                        ids = np.append(ids, k)
                        body = np.vstack([body, b])
                        foot = np.vstack([foot, f])
                        plan = np.vstack([plan, pl])
                        armed = np.append(armed, a)
                        t_hs = np.append(t_hs, th)
                    for k in gone:
                        keep(ids != k)
                    past = foot[:, 1] > length
                    for k in ids[past]:  # across: off the span at its far end
                        schedule.fell(int(k))
                        departed.append([int(k), t])
                    keep(~past)
                    if t >= duration - 1e-9 * h:
                        break
                    t_stop = min(schedule.next_stop(duration), grid_time(t + CHECK, h))
                else:  # a paused stretch goes on to its end
                    t_stop = float(stretch[0])
                n = ids.size
                end = 2 + NB * n
                sub = CrowdModel(model.mass[ids], model.line_x[ids], model.gait[ids], surf,
                                 model.ctrl, [model.gaits[i] for i in ids])
                state = CrowdState(t, np.concatenate([q[:2], body.ravel(), q[2:]]), foot, plan,
                                   armed, t_hs, None if math.isnan(stretch[0]) else extra)
                log.on_deck(n, state.y.size)
                k0, r0 = int(ctr[core.CT_SAMPLE]), int(ctr[core.CT_STEPS])
                status, fell = advance(sub, state, t_stop, h, log)
                t, y, foot, plan, armed, t_hs = (state.t, state.y, state.foot, state.plan,
                                                 state.armed, state.t_hs)
                paused = status == core.ST_PAUSED
                stretch[0] = t_stop if paused else math.nan
                extra = state.extra_work if paused else np.zeros((0, 2))
                k1, r1 = int(ctr[core.CT_SAMPLE]), int(ctr[core.CT_STEPS])
                body_s[k0:k1, ids] = log.y[k0:k1, 2:end].reshape(k1 - k0, n, NB)
                foot_s[k0:k1, ids] = log.foot[k0:k1]
                plan_s[k0:k1, ids] = log.plan[k0:k1]
                armed_s[k0:k1, ids] = log.armed[k0:k1]
                modes_s[k0:k1] = span_surface.modes_of(log.y[k0:k1], surf, n)
                steps = log.steps
                steps[r0:r1, core.F_BIPED] = ids[steps[r0:r1, core.F_BIPED].astype(np.int64)]
                body = y[2:end].reshape(n, NB).copy()
                q = np.concatenate([y[:2], y[end:]])
                if status == core.ST_FELL:
                    for fall in fell:
                        k = int(ids[fall.biped])
                        falls.append(Fall(k, fall.time, fall.reason))
                        schedule.fell(k)
                    # it steps off; the others go on from the fall's instant (exact) or the end
                    # of its grid step (deferred)
                    keep(~np.isin(np.arange(n), [f.biped for f in fell]))
                if bar is not None:
                    bar.n = round(t)
                    bar.refresh()
                if held is not None:
                    session.pause_point(
                        held, kind, t, wall0 + time.perf_counter() - start,
                        partial(_checkpoint, t, q, (ids, body, foot, plan, armed, t_hs, extra),
                                schedule, falls, departed, samples, log, stretch))
    finally:
        if bar is not None:
            bar.close()
    wall = wall0 + time.perf_counter() - start
    k = int(ctr[core.CT_SAMPLE])
    samp_t, steps = log.t, log.steps
    y_full = np.full(2 + NB * p + span_surface.span_extra(surf), np.nan)
    y_full[:2] = q[:2]
    y_full[2 + NB * p:] = q[2:]
    for i, walker in enumerate(ids):
        y_full[2 + NB * walker:2 + NB * (walker + 1)] = body[i]
    if k < n_samples and k * dt <= t + 1e-9:
        samp_t[k] = k * dt
        body_s[k, ids] = body
        foot_s[k, ids] = foot
        plan_s[k, ids] = plan[:, :2]
        armed_s[k, ids] = armed
        modes_s[k] = q[:2 * n_modes].reshape(n_modes, 2)
        k += 1
    falls.sort(key=lambda f: (f.time, f.biped))
    gone_at = np.full(p, np.nan)
    for walker, td in schedule.departed + departed:
        gone_at[walker] = td
    footsteps = steps[:int(ctr[core.CT_STEPS])]
    modes = modes_s[:k]
    deck_x, deck_v = span_surface.SURFACE.reference_deck(modes, surf)
    stats = {"midstance_events": int(ctr[core.CT_MIDSTANCES]),
             "footsteps": int(ctr[core.CT_STEPS]), "walkers": p,
             "departed": schedule.departed, "crossed": departed, "coupling": mode}
    if engine == "analytic":
        stats.update(rk4_steps=int(ctr[core.CT_RK4]), timestep=h)
    else:
        stats.update(rtol=accurate.rtol, atol=accurate.atol)
    return Result(
        scenario=scenario, engine=engine, t=samp_t[:k].copy(), bridge_x=deck_x,
        bridge_v=deck_v, body=body_s[:k], foot=foot_s[:k], next_foot=plan_s[:k],
        planned=armed_s[:k].astype(bool),
        footsteps=footsteps[np.argsort(footsteps[:, core.F_TIME], kind="stable")],
        step_frequencies=model.step_frequencies, step_lengths=model.step_lengths,
        masses=model.mass.copy(), line_x=model.line_x.copy(), extra_leg_work=np.zeros((p, 2)),
        falls=falls, end_time=t, final_state=y_full, wall_seconds=wall, stats=stats,
        arrival_times=schedule.arrive_at.copy(), departure_times=gone_at, modes=modes)


CHECKPOINT_KIND = "analytic-crossing"
ACCURATE_KIND = "accurate-crossing"
_WALKERS = (("ids", 0, np.int64), ("body", NB, np.float64), ("foot", 2, np.float64),
            ("plan", 3, np.float64), ("armed", 0, np.int64), ("t_hs", 0, np.float64),
            ("extra_work", 2, np.float64))
_SAMPLES = ("t", "body", "foot", "plan", "armed", "modes")


def _checkpoint(t, q, walkers, schedule, falls, departed, samples, log,
                stretch) -> dict[str, np.ndarray]:
    """The arrays of a crossing run between two stretches, or in a paused one (``stretch``: its
    end, else NaN; the walkers' extra work then, else none): the modes (and dampers) ``q``,
    the walkers on the deck, the schedule, the falls and crossings so far, the samples and the
    footstep log."""
    k, n = int(log.ctr[core.CT_SAMPLE]), int(log.ctr[core.CT_STEPS])
    out = {f"deck_{name}": a for (name, _, _), a in zip(_WALKERS, walkers, strict=True)}
    out.update({f"samp_{name}": a[:k] for name, a in zip(_SAMPLES, samples, strict=True)})
    out.update(
        t=np.array(t), q=q, steps=log.steps[:n], ctr=log.ctr, stretch=stretch,
        schedule=np.array([schedule.next_arrival, schedule.next_departure]),
        queue=np.array(schedule.queue, dtype=np.int64),
        departed=np.array(schedule.departed, dtype=float).reshape(-1, 2),
        crossed=np.array(departed, dtype=float).reshape(-1, 2),
        **individual.falls_arrays(falls))
    return out


def _walker_list(loaded, name, p):
    """A checkpoint's list of ``[walker, time]`` pairs, checked."""
    pairs = loaded.array(name, (-1, 2))
    w = pairs[:, 0]
    if np.any((w < 0) | (w >= p) | (w != np.round(w))):
        raise checkpoint.CheckpointError(f"{loaded.path}: damaged checkpoint ({name})")
    return [[int(a), float(b)] for a, b in pairs]


def _restore(loaded, q, schedule, falls, departed, samples, log, stretch):
    """Put a checkpoint (:func:`_checkpoint`) back into the run's schedule, falls, crossings,
    samples, log and paused stretch; returns the time, the wall time so far, the modes and the
    walkers on the deck."""
    p = schedule.arrive_at.size
    c = loaded.array("ctr", log.ctr.shape, log.ctr.dtype)
    k, n = int(c[core.CT_SAMPLE]), int(c[core.CT_STEPS])
    if not (0 <= k <= log.t.shape[0] and n >= 0):
        raise checkpoint.CheckpointError(f"{loaded.path}: damaged checkpoint (counters)")
    ids = loaded.array("deck_ids", (-1,), np.int64)
    m = ids.size
    if m > p or np.any((ids < 0) | (ids >= p)) or np.unique(ids).size != m:
        raise checkpoint.CheckpointError(f"{loaded.path}: damaged checkpoint (walkers)")
    stretch[:] = loaded.array("stretch", (1,))
    within = not math.isnan(stretch[0])  # (the extra work is kept only within a stretch)
    walkers = [ids] + [loaded.array(f"deck_{name}", (m if within or name != "extra_work" else 0,
                                                     size) if size else (m,), dtype,
                                    infinite=name == "t_hs")
                       for name, size, dtype in _WALKERS[1:]]
    for name, cur in zip(_SAMPLES, samples, strict=True):
        cur[:k] = loaded.array(f"samp_{name}", (k, *cur.shape[1:]), cur.dtype)
    while log.steps.shape[0] < n:
        log.grow_steps()
    log.steps[:n] = loaded.array("steps", (n, NFOOT))
    log.ctr[:] = c
    q = loaded.array("q", q.shape).copy()
    nxt = loaded.array("schedule", (2,), np.int64)
    if not (0 <= nxt[0] <= p and 0 <= nxt[1] <= len(schedule.departures)):
        raise checkpoint.CheckpointError(f"{loaded.path}: damaged checkpoint (schedule)")
    schedule.next_arrival, schedule.next_departure = int(nxt[0]), int(nxt[1])
    schedule.queue = [int(w) for w in loaded.array("queue", (-1,), np.int64)]
    if sorted(schedule.queue) != sorted(int(w) for w in ids):
        raise checkpoint.CheckpointError(f"{loaded.path}: damaged checkpoint (queue)")
    schedule.departed = _walker_list(loaded, "departed", p)
    departed.extend(_walker_list(loaded, "crossed", p))
    falls.extend(individual.falls_from(loaded, p))
    t = float(loaded.array("t", ()))
    if t != loaded.t:
        raise checkpoint.CheckpointError(f"{loaded.path}: damaged checkpoint (times disagree)")
    return t, loaded.wall_seconds, q, [w.copy() for w in walkers]

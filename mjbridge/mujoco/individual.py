"""Individual walkers on the MuJoCo engine: arrivals, departures and falls by rebuilding the crowd.

The walkers are those of the analytic engine (:func:`mjbridge.crowd.draw_walkers`:
each its own mass, step frequency, speed and nominal gait; the same seeded draws, so both engines
run the same people), and each arrives at the analytic engine's arrival state
(:func:`~mjbridge.crowd.arrival_state`) at the same grid time.

**Rebuild, not parking.** The compiled MuJoCo model holds exactly the walkers on the deck: it is
built with :class:`mujoco.MjSpec` (:mod:`mjbridge.mujoco.build`, one biped per walker with its
own mass) from the deck's sub-model. At each arrival, departure or fall the run stops there, the
state is read out in the analytic layout (:meth:`.engine.Crowd.snapshot`), the walker is added or
dropped (:class:`~mjbridge.crowd.Schedule`, the analytic engine's rule), and
the new deck's model is compiled and loaded (:meth:`.engine.Crowd.load`); the run
goes on on the compiled loop. Parking every walker in one model from the start (leg equalities
inactive until arrival) was measured against it (``benchmarks/bench_mujoco_individual.py``,
tables in ``benchmarks/README.md``): parked bipeds are still integrated by MuJoCo's RK4, so a
model of 10 walkers on the deck and 40 parked steps 2.6 times slower than the 10 alone, while a
rebuild costs 5-30 ms (5-50 walkers), 1.5-7 % of a ramp run's time; parking would also
need every guard, projection and sample to skip the parked walkers (a second set of masks through
the compiled scanner and jumps).

**Events.** Each deck's mid-stances and heel strikes are handled exactly (re-steps of the whole
deck's model, :meth:`.engine.Runner.advance`) below :data:`.deferred.DEFERRED_FROM` walkers on
it, and deferred from there on (``coupling="auto"``; ``"exact"`` or ``"deferred"`` ask for one),
for every body model: each event's walker re-integrated alone over its grid step on a
one-walker model (one per run for the point mass; one per walker of a body model, compiled
when its first deck is made and kept for the run), the deck and the legs (and a body's pins)
corrected once per step (:mod:`mjbridge.mujoco.deferred`), so that an event costs the same
whatever the crowd; ``stats`` then has ``deferred_events`` and ``alone_steps``.

The state carried across a rebuild is the snapshot's: bodies' centres of mass and velocities
(the legs' residual length rates projected out, as at every event), stance feet, plans, armed
flags, last heel strikes and extra leg work; each leg is then held at its length at the rebuild.

**Meaning, as the analytic engine's.** A departure (``walkers.departures``) takes the walker on
the deck longest off at its grid time; a walker that falls is recorded (walker, time, reason) and
leaves the deck at its fall time, located exactly (the analytic engine drops it at the end of
that grid step, h later at most); the run goes on, with nobody on the deck if all have left
(a crowd of no bipeds: the bridge alone). The result has the analytic engine's layout (samples
of every walker, NaN while off the deck; footsteps by walker number; ``arrival_times``,
``departure_times``; ``stats["departed"]``).

**Crossing a span** (``--surface span``): as :mod:`mjbridge.analytic.crossing`, each walker
steps on at u = 0 with its stance foot at u = its forward position (its foot body's tie written
at every heel strike, :mod:`mjbridge.mujoco.span`) and leaves at the first check (every
``CHECK`` time units) after its stance foot has passed the far end, a rebuild like a departure
(``stats["crossed"]``); the modes 2..K ride after the walkers in every state carried across a
rebuild, and the result holds ``modes`` with ``bridge_x`` at mid-span.

**Checkpoints** (:mod:`mjbridge.checkpoint`): a run of the scenario's own walkers that saves them
pauses inside its stretches between rebuilds at samples (:meth:`.engine.Runner.advance`), where
it saves the deck's crowd as a P-group run does (:meth:`.engine.Crowd.checkpoint`), the state it
was opened with, the samples and footsteps so far, the schedule, the falls and the stretch's
stop (:func:`_checkpoint`); resumed, the deck is opened again from that state and the crowd's
checkpoint put back (:func:`_restore`), and the stretch goes on to its stop.
"""

from __future__ import annotations

import contextlib
import json
import math
import time
from dataclasses import replace

import numpy as np
from tqdm import tqdm

from mjbridge import checkpoint, core, runcontrol, surfaces
from mjbridge.core import CrowdModel, CrowdState, Recorder
from mjbridge.crowd import (
    CHECK,
    Schedule,
    arrival_state,
    check_individual,
    crossing_surface,
    draw_walkers,
    grid_time,
    initial_state,
    onset_watch,
)
from mjbridge.errors import MjbridgeError
from mjbridge.mujoco import bodies as _bodies
from mjbridge.mujoco import deferred as _deferred
from mjbridge.mujoco import engine as eng
from mjbridge.mujoco import shooting as _shooting
from mjbridge.onset import ONSET_FOUND
from mjbridge.params import Scenario
from mjbridge.result import Fall, Result
from mjbridge.surfaces import span as span_surface

NB = core.NB
ST_ONSET = -1  # :func:`_advance`: paused at the sample where the onset was confirmed


def sub_model(model: CrowdModel, ids: list[int]) -> CrowdModel:
    """The walkers ``ids`` of ``model``, in that order (a body model's nominal gaits with
    them: :func:`.shooting.apply_nominal` is not repeated)."""
    out = CrowdModel(mass=model.mass[ids].copy(), line_x=model.line_x[ids].copy(),
                     gait=model.gait[ids].copy(), surf=model.surf, ctrl=model.ctrl,
                     gaits=[model.gaits[i] for i in ids])
    if getattr(model, "body_gait_applied", False):
        out.body_gait_applied = True
        if getattr(model, "lateral", None) is not None:
            out.lateral = model.lateral[ids].copy()
    return out


def _empty_state(t: float, deck: np.ndarray) -> CrowdState:
    """No walkers, the deck at ``deck`` (X, Xdot, and a span's modes 2..K after them)."""
    return CrowdState(t, deck.copy(), np.zeros((0, 2)), np.zeros((0, 3)),
                      np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros((0, 2)), None)


class _Samples:
    """The run's samples and footsteps in the whole crowd's layout (NaN off the deck)."""

    def __init__(self, scenario: Scenario, p: int, extra: int):
        dt = scenario.run.sample_interval
        duration = scenario.run.duration
        n = int(math.floor(duration / dt + 1e-9)) + 1
        self.dt = dt
        self.k = 0
        self.end = 2 + NB * p  # a span's modes 2..K after the walkers (``extra`` entries)
        self.t = np.zeros(n)
        self.y = np.full((n, self.end + extra), np.nan)
        self.y[:, self.end:] = 0.0
        self.foot = np.full((n, p, 2), np.nan)
        self.plan = np.full((n, p, 2), np.nan)
        self.armed = np.zeros((n, p), dtype=np.int64)
        self.steps: list[np.ndarray] = []
        self.joint_pos = self.joint_vel = self.joint_force = self.joint_names = None

    def add_joints(self, p: int, names) -> None:
        """A body model's joint states too (NaN off the deck)."""
        n = self.t.shape[0]
        self.joint_names = names
        self.joint_pos = np.full((n, p, len(names[0])), np.nan)
        self.joint_vel = np.full((n, p, len(names[1])), np.nan)
        self.joint_force = np.full((n, p, len(names[1])), np.nan)

    def first_from(self, t: float) -> int:
        """Index of the first sample at or after ``t``."""
        return min(math.ceil(t / self.dt - 1e-9), self.t.shape[0])

    def take(self, rec: Recorder, ids: np.ndarray, k0: int) -> None:
        """Copy a deck's samples ``k0 ..`` and footsteps, its bipeds being walkers ``ids``."""
        k1 = int(rec.ctr[core.CT_SAMPLE])
        # (a sample at the deck's first instant replaces the last deck's one: walkers who left
        # then are off the deck in it)
        self.y[k0:k1, 2:self.end] = np.nan
        self.foot[k0:k1] = np.nan
        self.plan[k0:k1] = np.nan
        self.armed[k0:k1] = 0
        self.t[k0:k1] = rec.t[k0:k1]
        self.y[k0:k1, :2] = rec.y[k0:k1, :2]
        end = 2 + NB * ids.size
        self.y[k0:k1, self.end:] = rec.y[k0:k1, end:]
        cols = (2 + NB * ids[:, None] + np.arange(NB)).ravel()
        self.y[k0:k1, cols] = rec.y[k0:k1, 2:end]
        self.foot[k0:k1, ids] = rec.foot[k0:k1]
        self.plan[k0:k1, ids] = rec.plan[k0:k1]
        self.armed[k0:k1, ids] = rec.armed[k0:k1]
        if self.joint_pos is not None:
            self.joint_pos[k0:k1] = np.nan
            self.joint_vel[k0:k1] = np.nan
            self.joint_force[k0:k1] = np.nan
            if rec.joint_pos is not None:
                self.joint_pos[k0:k1, ids] = rec.joint_pos[k0:k1]
                self.joint_vel[k0:k1, ids] = rec.joint_vel[k0:k1]
                self.joint_force[k0:k1, ids] = rec.joint_force[k0:k1]
        self.k = max(self.k, k1)
        steps = rec.steps[:int(rec.ctr[core.CT_STEPS])].copy()
        steps[:, core.F_BIPED] = ids[steps[:, core.F_BIPED].astype(np.int64)]
        self.steps.append(steps)


def simulate_individual(scenario: Scenario, *, progress: bool = False,
                        model: CrowdModel | None = None, state: CrowdState | None = None,
                        arrivals: np.ndarray | None = None, coupling: str = "auto") -> Result:
    """Run a crowd of individual walkers (``scenario.walkers``) on the MuJoCo engine.

    Args:
        scenario: what to run (any body model, ``run.body``).
        progress: a progress bar on stderr.
        model, state, arrivals: walkers, their state at their arrival (times from it; the
            bridge's from t = 0) and arrival times, instead of the scenario's draws (such a run
            does not checkpoint).
        coupling: each deck's events exact, deferred (:mod:`.deferred`: one walker alone, the
            deck corrected once per step) or ``auto`` (:func:`.deferred.chosen`'s rule).

    Returns:
        The analytic engine's :class:`~mjbridge.result.Result` layout, ``engine="mujoco"``.
    """
    session = checkpoint.session_for(scenario) if model is None else None
    saving = session is not None and session.path is not None
    with runcontrol.deferred() if saving else contextlib.nullcontext() as held:
        return _run(scenario, progress, model, state, arrivals, coupling, session, held)


def _run(scenario: Scenario, progress: bool, model: CrowdModel | None,
         state: CrowdState | None, arrivals: np.ndarray | None, coupling: str, session,
         held) -> Result:
    """:func:`simulate_individual` with its checkpoint ``session`` (or None) and ``held``, the
    signals held back to its pause points while it saves (else None)."""
    check_individual(scenario)
    h = scenario.run.timestep
    duration = scenario.run.duration
    if model is None:
        rng = scenario.rng()
        model, arrivals = draw_walkers(scenario, rng)
        state = initial_state(scenario, model, rng)
    body = _bodies.get(scenario.run.body)
    # a body model's own nominal gait for each walker (shooting: one per walker's f and v)
    _shooting.apply_nominal(scenario, model)
    if body.sways and state.body is None:  # each walker on its orbit at its drawn phase
        state = _shooting.initial_state(scenario, model, state)
    p = model.groups
    crossing = scenario.surface.kind == "span"
    length = math.inf  # walkers leave past it: a span's far end
    if crossing:  # every stance foot at u = its forward position (the analytic crossing's)
        model = replace(model, surf=crossing_surface(model.surf))
        length = float(model.surf[span_surface.S_LENGTH])
    extra = state.y.size - (2 + NB * p)
    out = _Samples(scenario, p, extra)
    schedule = Schedule(arrivals, scenario.walkers.departures, h)
    ids: list[int] = []  # walkers on the deck, in the order they came (= the crowd's bipeds)
    falls: list[Fall] = []
    crossed: list[list[float]] = []
    counts: dict[str, int] = {}
    rebuilds = 0
    stats_of: list[dict] = []  # each deck's body-model figures
    if coupling not in _deferred.COUPLINGS:
        raise MjbridgeError(f"unknown coupling {coupling!r}; choose from "
                            f"{', '.join(_deferred.COUPLINGS)}")
    alone = None  # the one-walker models of deferred events (made at the first such deck)
    deck = _empty_state(0.0, np.concatenate([state.y[:2], state.y[2 + NB * p:]]))
    crowd = runner = rec = None
    k0 = 0
    bar = None
    if progress:
        bar = tqdm(total=round(duration), unit="t", desc="simulate (mujoco)", leave=False,
                   disable=None)
    start = time.perf_counter()
    t = 0.0

    def pause_at(t_stop):  # a pause in a stretch (at a sample): progress, checkpoints, signals
        if bar is not None:
            bar.n = round(float(crowd.d.time))
            bar.refresh()
        if held is not None:
            session.pause_point(held, CHECKPOINT_KIND, float(crowd.d.time),
                                wall0 + time.perf_counter() - start,
                                lambda: _checkpoint(crowd, rec, deck, out, schedule, ids, falls,
                                                    crossed, counts, rebuilds, stats_of, k0,
                                                    t_stop, alone))


    watch = onset_watch(scenario)  # walkers.stop_at_onset

    def onset() -> bool:  # feed the watch the samples so far; True: confirmed at the last
        n, k1 = watch.n, int(rec.ctr[core.CT_SAMPLE])
        if n < k0:
            if watch.feed(out.t[n:k0], out.y[n:k0, 0], out.y[n:k0, 1], fall_times()):
                return True
            n = k0
        return watch.feed(rec.t[n:k1], rec.y[n:k1, 0], rec.y[n:k1, 1], fall_times())

    def fall_times():
        return [f.time for f in falls]

    stopped = False
    wall0 = 0.0
    if session is not None and session.resume is not None:
        (crowd, rec, runner, deck, ids, rebuilds, k0, t_stop, alone, wall0) = _restore(
            session.loaded(CHECKPOINT_KIND), scenario, model, out, schedule, falls, crossed,
            counts, stats_of, coupling)
        if watch is not None:
            onset()  # the samples so far again (they did not confirm the onset)
        # the stretch goes on to its stop
        status = _advance(runner, t_stop, pause_at, watch, onset)
        t = float(crowd.d.time)
        stopped = status == ST_ONSET
        if status != core.ST_FELL:
            runner.fall = None
    while not stopped:
        off: set[int] = set()
        if runner is not None and runner.fall is not None:
            fall = runner.fall
            k = ids[fall.biped]
            falls.append(Fall(k, fall.time, fall.reason))
            schedule.fell(k)
            off.add(k)
        came, gone = schedule.due(t)
        off.update(gone)
        if crowd is not None and crossing:  # across: off the span at its far end
            for i, k in enumerate(ids):
                if k not in off and crowd.foot[i, 1] > length:
                    schedule.fell(k)
                    crossed.append([k, t])
                    off.add(k)
        keep = [i for i, k in enumerate(ids) if k not in off]
        came = [k for k in came if k not in off]
        if came or len(keep) != len(ids) or crowd is None:
            kept = {}
            if crowd is not None:
                out.take(rec, np.array(ids, dtype=np.int64), k0)
                _add_counts(counts, _counts_of(crowd))
                deck = crowd.snapshot()
                if body.name != _bodies.POINT_MASS.name:
                    kept = {new: crowd.keep(old) for new, old in enumerate(keep)}
                stats_of.append(crowd.body_runtime.stats())
            deck = _rebuilt(model, state, deck, keep, came, t, body.sways)
            ids = [ids[i] for i in keep] + came
            crowd = eng.open_crowd(scenario, sub_model(model, ids), deck)
            crowd.resume(kept)  # the walkers who stay go on from their whole state
            if _deferred.chosen(crowd, coupling):
                if alone is None:
                    alone = _deferred.alone_for(scenario, model)
                crowd.deferred = _deferred.Deferred(crowd, alone)
            rebuilds += 1
            rec = Recorder(scenario, len(ids))
            if out.joint_pos is None and not crowd.joints.empty:
                out.add_joints(p, crowd.joints.names)
            k0 = out.first_from(t)
            rec.ctr[core.CT_SAMPLE] = k0
            runner = eng.Runner(crowd, rec)
            if abs(k0 * out.dt - t) <= 1e-9 * h + 1e-12:
                runner.record_sample()  # the sample now, with the deck as it is from now on
        if watch is not None and onset():
            stopped = True  # the onset is confirmed at the sample now: the run ends
            break
        if t >= duration - 1e-9 * h:
            break
        t_stop = schedule.next_stop(duration)
        if crossing:
            t_stop = min(t_stop, grid_time(t + CHECK, h))
        status = _advance(runner, t_stop, pause_at, watch, onset)
        t = float(crowd.d.time)
        if status == ST_ONSET:
            stopped = True
            break
        if status != core.ST_FELL:
            runner.fall = None
        if bar is not None:
            bar.n = round(t)
            bar.refresh()
    wall = wall0 + time.perf_counter() - start
    if bar is not None:
        bar.close()
    ids_arr = np.array(ids, dtype=np.int64)
    final = crowd.snapshot()
    out.take(rec, ids_arr, k0)
    _add_counts(counts, _counts_of(crowd))
    if alone is not None:
        counts["alone_steps"] = alone.steps
    y_full = np.full(2 + NB * p + extra, np.nan)
    y_full[:2] = final.y[:2]
    y_full[2 + NB * p:] = final.y[2 + NB * len(ids):]
    extra_work = np.zeros((p, 2))
    if ids:
        cols = (2 + NB * ids_arr[:, None] + np.arange(NB)).ravel()
        y_full[cols] = final.y[2:2 + NB * len(ids)]
        extra_work[ids_arr] = final.extra_work
    k = out.k
    if k < out.t.shape[0] and k * out.dt <= t + 1e-9:  # the end time, if a sample falls there
        out.t[k] = k * out.dt
        out.y[k] = y_full
        if ids:
            out.foot[k, ids_arr] = final.foot
            out.plan[k, ids_arr] = final.plan[:, :2]
            out.armed[k, ids_arr] = final.armed
            if out.joint_pos is not None:
                out.joint_pos[k, ids_arr] = crowd.d.qpos[crowd.joints.qpos]
                out.joint_vel[k, ids_arr] = crowd.d.qvel[crowd.joints.dof]
                out.joint_force[k, ids_arr] = _bodies.joint_forces(crowd)
        k += 1
    falls.sort(key=lambda f: (f.time, f.biped))
    gone_at = np.full(p, np.nan)
    for walker, td in schedule.departed + crossed:
        gone_at[walker] = td
    footsteps = np.concatenate(out.steps) if out.steps else np.zeros((0, core.NFOOT))
    stats = dict(counts, footsteps=int(footsteps.shape[0]), timestep=h, walkers=p,
                 departed=schedule.departed, coupling="individual", rebuilds=rebuilds,
                 **_body_stats(stats_of + [crowd.body_runtime.stats()]))
    modes = None
    deck_x, deck_v = out.y[:k, 0].copy(), out.y[:k, 1].copy()
    if crossing:
        stats["crossed"] = crossed
        modes = span_surface.modes_of(out.y[:k], model.surf, p)
        deck_x, deck_v = span_surface.SURFACE.reference_deck(modes, model.surf)
    return Result(
        scenario=scenario, engine="mujoco", t=out.t[:k].copy(), bridge_x=deck_x,
        bridge_v=deck_v, body=out.y[:k, 2:2 + NB * p].reshape(k, p, NB),
        foot=out.foot[:k], next_foot=out.plan[:k], planned=out.armed[:k].astype(bool),
        footsteps=footsteps[np.argsort(footsteps[:, core.F_TIME], kind="stable")],
        step_frequencies=model.step_frequencies, step_lengths=model.step_lengths,
        masses=model.mass.copy(), line_x=model.line_x.copy(), extra_leg_work=extra_work,
        falls=falls, end_time=t, final_state=y_full, wall_seconds=wall, stats=stats,
        arrival_times=schedule.arrive_at.copy(), departure_times=gone_at, modes=modes,
        joint_pos=None if out.joint_pos is None else out.joint_pos[:k].copy(),
        joint_vel=None if out.joint_vel is None else out.joint_vel[:k].copy(),
        joint_force=None if out.joint_force is None else out.joint_force[:k].copy(),
        joint_names=out.joint_names, stop_reason=ONSET_FOUND if stopped else None)


def _body_stats(decks: list[dict]) -> dict:
    """A body model's figures over the decks of a run: the largest of each (its runtime's
    figures are maxima of errors and angles, ``BodyRuntime.stats``); an RMS is not combined
    across decks and is left out."""
    out: dict[str, float] = {}
    for figures in decks:
        for name, value in figures.items():
            if name.endswith("_rms"):
                continue
            out[name] = max(out.get(name, -math.inf), float(value))
    return out


def _counts_of(crowd: eng.Crowd) -> dict[str, int]:
    """A deck's counts (its deferred events' too, where it defers them)."""
    if crowd.deferred is None:
        return crowd.counts
    return {**crowd.counts, **crowd.deferred.counts}


def _add_counts(total: dict[str, int], counts: dict[str, int]) -> None:
    for name, value in counts.items():
        total[name] = total.get(name, 0) + value


def _rebuilt(model: CrowdModel, template: CrowdState, deck: CrowdState, keep: list[int],
             came: list[int], t: float, sways: bool = False) -> CrowdState:
    """The deck's state at ``t`` with its bipeds ``keep`` (in order) and then walkers ``came``
    arriving (:func:`~mjbridge.crowd.arrival_state` from ``template``), a body model's
    internal state (``CrowdState.body``) with them. A swaying body (``sways``) arrives on its
    orbit: its centre of mass where the template has it across from its stance foot, with the
    orbit's lateral velocity (from solid ground, earth frame)."""
    n = len(keep) + len(came)
    n_old = deck.foot.shape[0]
    modes = deck.y[2 + NB * n_old:]  # a span's modes 2..K
    y = np.empty(2 + NB * n + modes.size)
    y[:2] = deck.y[:2]
    y[2 + NB * n:] = modes
    body = y[2:2 + NB * n].reshape(n, NB)
    old = deck.y[2:2 + NB * n_old].reshape(-1, NB)
    kind = surfaces.of(model.surf)
    foot, plan = np.empty((n, 2)), np.empty((n, 3))
    armed, t_hs = np.empty(n, dtype=np.int64), np.empty(n)
    extra = np.zeros((n, 2))
    for i, j in enumerate(keep):
        body[i], foot[i], plan[i] = old[j], deck.foot[j], deck.plan[j]
        armed[i], t_hs[i], extra[i] = deck.armed[j], deck.t_hs[j], deck.extra_work[j]
    for i, k in enumerate(came, start=len(keep)):
        # the deck under its arriving foot (a span's at u = the foot's forward position)
        x = kind.under_foot(deck.y, model.surf, 0, n_old, float(template.foot[k, 1]))
        body[i], foot[i], plan[i], armed[i], t_hs[i] = arrival_state(model, template, k, t, x)
        if sways:
            bk = 2 + NB * k
            body[i, 0] = (x + foot[i, 0] + template.y[bk] - template.y[0]
                          - template.foot[k, 0])
            body[i, 3] = template.y[bk + 3]
    internal = None
    if template.body is not None:
        width = template.body.shape[1]
        internal = np.zeros((n, width))
        for i, j in enumerate(keep):
            internal[i] = deck.body[j]
        for i, k in enumerate(came, start=len(keep)):
            internal[i] = template.body[k]
    return CrowdState(t, y, foot, plan, armed, t_hs, extra, internal)


# ------------------------------------------------------------------------------ checkpoints
CHECKPOINT_KIND = "mujoco-individual"
_DECK = ("y", "foot", "plan", "armed", "t_hs", "extra_work")
_OUT = ("t", "y", "foot", "plan", "armed", "joint_pos", "joint_vel", "joint_force")


def _advance(runner: eng.Runner, t_stop: float, pause_at, watch=None, onset=None) -> int:
    """``runner.advance(t_stop)``, pausing at samples after :data:`.engine.PAUSE_S` (which
    changes nothing, :meth:`.engine.Runner.advance`) for ``pause_at(t_stop)``: the progress
    bar, checkpoints, and signals held back while a body's callback runs
    (:func:`.body_pelvis._servo_active`). With an onset ``watch``, also at its next possible
    stop, where ``onset()`` feeds it: ``ST_ONSET`` when it confirms the onset there."""
    if watch is not None:
        runner.pause_sample = watch.next_stop()
    status = runner.advance(t_stop, pause=True)
    while status == core.ST_PAUSED:
        if watch is not None:
            if onset():
                return ST_ONSET
            runner.pause_sample = watch.next_stop()
        pause_at(t_stop)
        status = runner.advance(t_stop, pause=True)
    return status


def _checkpoint(crowd, rec, deck, out, schedule, ids, falls, crossed, counts, rebuilds,
                stats_of, k0, t_stop, alone) -> dict[str, np.ndarray]:
    """The arrays of a run paused in a stretch: the deck's crowd and recorder
    (:meth:`.engine.Crowd.checkpoint`), the state ``deck`` it was opened with, the whole
    crowd's samples and footsteps so far (``out``), and as JSON text the walkers on the deck,
    the schedule, the falls, crossings, counts and body figures of earlier decks, the
    stretch's stop and the deferred events' counts (:mod:`.deferred`, which keeps no other
    state between steps)."""
    k = out.k
    arrays = {**crowd.checkpoint(), **rec.checkpoint()}
    arrays.update({f"deck_{a}": getattr(deck, a) for a in _DECK})
    arrays["deck_t"] = np.array(deck.t)
    if deck.body is not None:
        arrays["deck_body"] = deck.body
    arrays.update({f"out_{a}": getattr(out, a)[:k] for a in _OUT
                   if getattr(out, a) is not None})
    arrays["out_steps"] = (np.concatenate(out.steps) if out.steps
                           else np.zeros((0, core.NFOOT)))
    text = {"ids": ids, "rebuilds": rebuilds, "k0": k0, "k": k, "t_stop": t_stop,
            "step_blocks": [int(b.shape[0]) for b in out.steps],
            "joint_names": out.joint_names,
            "falls": [[f.biped, f.time, f.reason] for f in falls], "crossed": crossed,
            "counts": counts, "stats_of": stats_of,
            "next": [schedule.next_arrival, schedule.next_departure], "queue": schedule.queue,
            "departed": schedule.departed,
            "deferred": None if crowd.deferred is None else crowd.deferred.counts,
            "alone_steps": None if alone is None else alone.steps}
    arrays["walkers_json"] = np.frombuffer(json.dumps(text).encode(), dtype=np.uint8)
    return arrays


def _restore(loaded, scenario, model, out, schedule, falls, crossed, counts, stats_of,
             coupling):
    """Put a checkpoint (:func:`_checkpoint`) back: ``out``, ``schedule`` and the lists and
    counts given are filled, the deck's crowd opened again from its state (its events deferred
    as the rebuild chose, ``coupling``) and its checkpoint put back (as
    :meth:`.engine.MujocoRun.restore`). Returns ``(crowd, recorder, runner, deck state,
    walkers on the deck, rebuilds, k0, the stretch's stop, the deferred events' one-walker
    models (:func:`.deferred.alone_for`, compiled again) or None, wall time so far)``."""
    def damaged():
        return checkpoint.CheckpointError(f"{loaded.path}: damaged checkpoint (its walkers)")

    p = model.groups
    try:
        text = json.loads(loaded.array("walkers_json", (-1,), np.uint8).tobytes().decode())
        ids = [int(i) for i in text["ids"]]
        queue = [int(i) for i in text["queue"]]
        k, k0 = int(text["k"]), int(text["k0"])
        t_stop = float(text["t_stop"])
        blocks = [int(b) for b in text["step_blocks"]]
        nxt = [int(i) for i in text["next"]]
        fell = [Fall(int(b), float(tf), str(r)) for b, tf, r in text["falls"]]
        across = [[int(w), float(tc)] for w, tc in text["crossed"]]
        departed = [[int(w), float(td)] for w, td in text["departed"]]
        total = {str(a): int(v) for a, v in text["counts"].items()}
        figures = [{str(a): float(v) for a, v in f.items()} for f in text["stats_of"]]
        names = text["joint_names"]
        names = None if names is None else (tuple(map(str, names[0])), tuple(map(str, names[1])))
        rebuilds = int(text["rebuilds"])
        deferred = text["deferred"]
        deferred = None if deferred is None else {str(a): int(v) for a, v in deferred.items()}
        alone_steps = text["alone_steps"]
        alone_steps = None if alone_steps is None else int(alone_steps)
    except (ValueError, TypeError, KeyError, IndexError, AttributeError, UnicodeDecodeError):
        raise damaged() from None
    if (len(set(ids)) != len(ids) or any(not 0 <= i < p for i in ids)
            or sorted(queue) != sorted(ids) or not 0 <= k0 <= k <= out.t.shape[0]
            or len(nxt) != 2 or not 0 <= nxt[0] <= p
            or not 0 <= nxt[1] <= len(schedule.departures) or any(b < 0 for b in blocks)
            or any(f.reason not in core.FALL_REASONS or not 0 <= f.biped < p for f in fell)
            or any(not 0 <= w < p for w, _ in across + departed) or not math.isfinite(t_stop)):
        raise damaged()
    falls.extend(fell)
    crossed.extend(across)
    counts.update(total)
    stats_of.extend(figures)
    schedule.next_arrival, schedule.next_departure = nxt
    schedule.queue, schedule.departed = queue, departed
    n = len(ids)
    extra = out.y.shape[1] - out.end
    body = "deck_body" in loaded.arrays
    deck = CrowdState(
        float(loaded.array("deck_t", ())), loaded.array("deck_y", (2 + NB * n + extra,)).copy(),
        loaded.array("deck_foot", (n, 2)).copy(), loaded.array("deck_plan", (n, 3)).copy(),
        loaded.array("deck_armed", (n,), np.int64).copy(),
        loaded.array("deck_t_hs", (n,), infinite=True).copy(),
        loaded.array("deck_extra_work", (n, 2)).copy(),
        loaded.array("deck_body", (n, -1)).copy() if body else None)
    if names is not None:
        out.add_joints(p, names)
    for a in _OUT:
        cur = getattr(out, a)
        if cur is not None:
            cur[:k] = loaded.array(f"out_{a}", (k, *cur.shape[1:]), cur.dtype)
    out.k = k
    steps = loaded.array("out_steps", (sum(blocks), core.NFOOT))
    out.steps = list(np.split(steps, np.cumsum(blocks)[:-1])) if blocks else []
    crowd = eng.open_crowd(scenario, sub_model(model, ids), deck)
    alone = None if alone_steps is None else _deferred.alone_for(scenario, model)
    if alone is not None:
        alone.steps = alone_steps
    if _deferred.chosen(crowd, coupling) != (deferred is not None) or (
            deferred is not None and alone is None):
        raise damaged()
    if deferred is not None:
        crowd.deferred = _deferred.Deferred(crowd, alone)
        crowd.deferred.counts.update(deferred)
    rec = Recorder(scenario, n)
    runner = eng.Runner(crowd, rec)
    rec.restore(loaded)
    crowd.restore(loaded)
    runner.restore(loaded)
    return crowd, rec, runner, deck, ids, rebuilds, k0, t_stop, alone, loaded.wall_seconds

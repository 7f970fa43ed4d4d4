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
it, and deferred from there on (``coupling="auto"``; ``"exact"`` or ``"deferred"`` ask for one):
each event's walker re-integrated alone over its grid step on a one-walker model, the deck and
the legs corrected once per step (:mod:`mjbridge.mujoco.deferred`), so that an event costs the
same whatever the crowd; ``stats`` then has ``deferred_events`` and ``alone_steps``.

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
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np
from tqdm import tqdm

from mjbridge import core, surfaces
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
)
from mjbridge.errors import MjbridgeError
from mjbridge.mujoco import bodies as _bodies
from mjbridge.mujoco import deferred as _deferred
from mjbridge.mujoco import engine as eng
from mjbridge.mujoco import shooting as _shooting
from mjbridge.params import Scenario
from mjbridge.result import Fall, Result
from mjbridge.surfaces import span as span_surface

NB = core.NB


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
        scenario: what to run (``run.body`` the point-mass biped).
        progress: a progress bar on stderr.
        model, state, arrivals: walkers, their state at their arrival (times from it; the
            bridge's from t = 0) and arrival times, instead of the scenario's draws.
        coupling: each deck's events exact, deferred (:mod:`.deferred`: one walker alone, the
            deck corrected once per step) or ``auto`` (:func:`.deferred.chosen`'s rule).

    Returns:
        The analytic engine's :class:`~mjbridge.result.Result` layout, ``engine="mujoco"``.
    """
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
    alone = None  # the one-walker model of deferred events (compiled at the first such deck)
    deck = _empty_state(0.0, np.concatenate([state.y[:2], state.y[2 + NB * p:]]))
    crowd = runner = rec = None
    k0 = 0
    bar = None
    if progress:
        bar = tqdm(total=round(duration), unit="t", desc="simulate (mujoco)", leave=False,
                   disable=None)
    start = time.perf_counter()
    t = 0.0
    while True:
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
                    alone = _deferred.Alone(scenario, model)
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
        if t >= duration - 1e-9 * h:
            break
        t_stop = schedule.next_stop(duration)
        if crossing:
            t_stop = min(t_stop, grid_time(t + CHECK, h))
        if progress:
            t_stop = min(t_stop, grid_time(t + max(duration / 50.0, 20.0), h))
        status = runner.advance(t_stop)
        t = float(crowd.d.time)
        if status != core.ST_FELL:
            runner.fall = None
        if bar is not None:
            bar.n = round(t)
            bar.refresh()
    wall = time.perf_counter() - start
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
        joint_names=out.joint_names)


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

"""Accurate path: scipy ``solve_ivp`` (DOP853, tight tolerances) with scipy's event location.

An independent integrator and event locator for the same flow, guards and jumps as the fast
path (:mod:`mjbridge.analytic.hybrid`). It is slow (Python-level right-hand side) and is used to
bound the fast integrator's error in tests and cross-checks, not for sweeps.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.integrate import solve_ivp

from mjbridge import core, surfaces
from mjbridge.analytic import hybrid as hy
from mjbridge.analytic.crossing import simulate_crossing
from mjbridge.core import CrowdModel, CrowdState, Engine, Recorder, StateRun, build_result
from mjbridge.crowd import setup
from mjbridge.params import Scenario
from mjbridge.result import Fall, Result

RTOL = 1e-12
ATOL = 1e-12
PAUSE_S = 0.2  # wall time between a paused run's returns [s]


def _event(fun, direction):
    fun.terminal = True
    fun.direction = direction
    return fun


def _events(model: CrowdModel, state: CrowdState, section: bool):
    """Guards of the current discrete state, as solve_ivp event functions with labels."""
    p = model.groups
    foot, plan, gait, ctrl, surf = state.foot, state.plan, model.gait, model.ctrl, model.surf
    measure = ctrl[core.C_MEASURE]
    end = ctrl[core.C_STEPEND]
    dydt = np.empty_like(state.y)
    lam = np.empty(p)
    events, labels = [], []
    for j in range(p):
        b = 2 + core.NB * j
        events.append(_event(lambda t, y, b=b: hy.height_guard(y[b + 2]), -1))
        labels.append((core.EV_FALL_HEIGHT, j))

        def tension(t, y, j=j):
            hy.flow(t, y, foot, model.mass, surf, dydt, lam)
            return lam[j]

        events.append(_event(tension, -1))
        labels.append((core.EV_FALL_TENSION, j))
        stall_at = state.t_hs[j] + core.STALL_STEPS * gait[j, core.G_TIME]
        events.append(_event(lambda t, y, s=stall_at: t - s, 1))
        labels.append((-1, j))
        if measure == core.MEASURE_MIDSTANCE and state.armed[j] == 0:
            events.append(_event(lambda t, y, b=b, j=j: hy.midstance_guard(y[b + 1], foot[j, 1]),
                                 1))
            labels.append((core.EV_MID, j))
        elif measure == core.MEASURE_STEP_END or state.armed[j] == 1:
            if end == core.END_LEG_LENGTH:
                def guard(t, y, b=b, j=j):
                    xs, _ = hy.deck_under(t, y, surf, j, p, plan[j, 1])  # where it lands
                    return hy.heel_strike_guard(y[b], y[b + 1], y[b + 2], xs, plan[j, 0],
                                                plan[j, 1])
                events.append(_event(guard, -1))
            elif end == core.END_DURATION:
                t_end = state.t_hs[j] + gait[j, core.G_TIME]
                events.append(_event(lambda t, y, s=t_end: t - s, 1))
            else:
                target = hy.step_end_target(j, foot, plan, gait, ctrl)
                events.append(_event(
                    lambda t, y, b=b, j=j, c=target: y[b + 1] - foot[j, 1] - c, 1))
            labels.append((core.EV_HEEL, j))
    if section and not (measure == core.MEASURE_MIDSTANCE and state.armed[0] == 0):
        # (else biped 0's mid-stance event is the section: the same guard, whose tie with a
        # second event solve_ivp would report only once)
        events.append(_event(lambda t, y: hy.midstance_guard(y[3], foot[0, 1]), 1))
        labels.append((core.EV_SECTION, 0))
    return events, labels


def _sample(rec: Recorder, sol, t_from: float, t_to: float, state: CrowdState, surf) -> None:
    k = int(rec.ctr[core.CT_SAMPLE])
    while k < rec.t.shape[0]:
        ts = k * rec.sample_dt
        if ts >= t_to:
            break
        if ts >= t_from - 1e-12:
            rec.y[k] = sol(ts)
            if surfaces.of(surf).prescribed:
                rec.y[k, 0], rec.y[k, 1] = surfaces.motion(ts, rec.y[k], surf)
            rec.t[k] = ts
            rec.foot[k] = state.foot
            rec.plan[k] = state.plan[:, :2]
            rec.armed[k] = state.armed
        k += 1
    rec.ctr[core.CT_SAMPLE] = k


def advance_accurate(model: CrowdModel, state: CrowdState, t_stop: float, rec: Recorder,
                     section_target: int = 0, rtol: float = RTOL, atol: float = ATOL,
                     pause_after: float | None = None):
    """Integrate ``state`` (in place) to ``t_stop``, a fall or ``section_target`` crossings.

    ``pause_after`` [s of wall time]: return ``ST_PAUSED`` at the first event after that long
    (not on a section map). Every segment between two events is its own ``solve_ivp`` call
    from the event's state to ``t_stop``, so a run paused at an event and continued with the
    same ``t_stop`` takes the same steps: the result does not depend on where it paused.

    Returns:
        ``(status, fall)``: a ``core.ST_*`` code and the :class:`Fall` (or ``None``).
    """
    deadline = (math.inf if pause_after is None or section_target > 0
                else time.perf_counter() + pause_after)
    surf = model.surf

    def rhs(t, y):
        dydt = np.empty_like(y)
        hy.flow(t, y, state.foot, model.mass, surf, dydt, np.empty(model.groups))
        return dydt

    sections = 0
    last_section = state.t  # a map that starts on the section does not count its start
    group = np.zeros(model.groups, dtype=np.int64)
    records = np.zeros((model.groups, core.NFOOT))
    t_start = state.t
    while state.t < t_stop - 1e-12:
        if state.t > t_start and time.perf_counter() >= deadline:
            return core.ST_PAUSED, None
        # A segment that starts on the section (the map's start, or a counted crossing) must
        # not count that crossing again; the next one comes after a heel strike.
        section = section_target > 0 and state.t > last_section + 1e-12
        events, labels = _events(model, state, section)
        sol = solve_ivp(rhs, (state.t, t_stop), state.y, method="DOP853", rtol=rtol, atol=atol,
                        events=events, dense_output=True)
        if sol.status == -1:
            raise RuntimeError(f"accurate integrator failed: {sol.message}")
        if sol.status == 0:
            _sample(rec, sol.sol, state.t, t_stop, state, surf)
            state.t = float(sol.t[-1])
            state.y = sol.y[:, -1].copy()
            break
        hits = [(float(sol.t_events[i][0]), labels[i]) for i in range(len(events))
                if sol.t_events[i].size]
        idx = {labels[i]: i for i in range(len(events))}
        te, (kind, who) = min(hits, key=lambda h: (h[0], h[1][0]))
        _sample(rec, sol.sol, state.t, te, state, surf)
        ye = sol.y_events[idx[(kind, who)]][0].copy()
        if surfaces.of(surf).prescribed:
            ye[0], ye[1] = surfaces.motion(te, ye, surf)
        state.t, state.y = te, ye
        if kind == core.EV_SECTION:
            sections += 1
            last_section = te
            if sections >= section_target:
                return core.ST_SECTION, None
            continue
        if kind in (core.EV_FALL_HEIGHT, core.EV_FALL_TENSION):
            reason = core.FALL_HEIGHT if kind == core.EV_FALL_HEIGHT else core.FALL_TENSION
            return core.ST_FELL, Fall(who, te, core.FALL_REASONS[reason])
        if kind == -1:
            return core.ST_FELL, Fall(who, te, core.FALL_REASONS[core.FALL_STALLED])
        b = 2 + core.NB * who
        if kind == core.EV_MID and who == 0 and section:  # the section, as on the fast path
            sections += 1
            last_section = te
            if sections >= section_target:
                return core.ST_SECTION, None  # before biped 0 plans
        if kind == core.EV_MID:
            xs, xsd = hy.deck_under(te, ye, surf, who, model.groups, state.foot[who, 1])
            hy.measure_and_plan(who, ye[b], ye[b + 1], ye[b + 3], ye[b + 4], xs, xsd, state.foot,
                                model.line_x, model.gait, model.ctrl, state.plan)
            state.armed[who] = 1
            rec.ctr[core.CT_MIDSTANCES] += 1
            continue
        # heel strike (with any other heel strike at the same instant)
        same = [w for (t_hit, (k, w)) in hits
                if k == core.EV_HEEL and abs(t_hit - te) <= core.SIMULTANEOUS]
        for g, j in enumerate(same):
            group[g] = j
            if model.ctrl[core.C_MEASURE] == core.MEASURE_STEP_END:
                bj = 2 + core.NB * j
                xs, xsd = hy.deck_under(te, ye, surf, j, model.groups, state.foot[j, 1])
                hy.measure_and_plan(j, ye[bj], ye[bj + 1], ye[bj + 3], ye[bj + 4], xs, xsd,
                                    state.foot, model.line_x, model.gait, model.ctrl, state.plan)
        longest = hy.step_jump(te, state.y, group, len(same), state.foot, state.plan, model.mass,
                               surf, records, state.extra_work)
        for g, j in enumerate(same):
            state.armed[j] = 0
            state.t_hs[j] = te
            if rec.ctr[core.CT_STEPS] >= rec.steps.shape[0]:
                rec.grow_steps()
            rec.steps[rec.ctr[core.CT_STEPS]] = records[g]
            rec.ctr[core.CT_STEPS] += 1
        if model.ctrl[core.C_STEPEND] != core.END_LEG_LENGTH and longest > 1.0 + 1e-9:
            return core.ST_FELL, Fall(int(records[0, core.F_BIPED]), te,
                                      core.FALL_REASONS[core.FALL_REACH])
    return core.ST_DONE, None


class AccurateRun(StateRun):
    """A run on the accurate path (:func:`advance_accurate`); it pauses at the first event
    after :data:`PAUSE_S` of wall time (progress, checkpoints, signals)."""

    pauses = True

    def __init__(self, engine: AccurateEngine, scenario: Scenario, model: CrowdModel,
                 state: CrowdState, record: bool):
        super().__init__(scenario, model, state, record)
        self.engine = engine

    def advance(self, t_stop: float, sections: int = 0, *, pause: bool = False) -> int:
        status, self.fall = advance_accurate(self.model, self._state, t_stop, self.rec,
                                             section_target=sections, rtol=self.engine.rtol,
                                             atol=self.engine.atol,
                                             pause_after=PAUSE_S if pause else None)
        return status

    def result(self, falls: list[Fall], wall: float) -> Result:
        rec = self.rec
        stats = {"footsteps": int(rec.ctr[core.CT_STEPS]),
                 "midstance_events": int(rec.ctr[core.CT_MIDSTANCES]), "rtol": self.engine.rtol,
                 "atol": self.engine.atol}
        return build_result(self.scenario, self.model, self._state, rec, falls, "accurate", wall,
                            stats)


class AccurateEngine(Engine):
    """The analytic engine's accurate path at tolerances ``rtol``, ``atol``.

    Not chunked: solve_ivp's steps depend on where an integration stops, so a run is never cut
    at a time; it pauses at events instead (:func:`advance_accurate`).
    """

    name = "accurate"
    chunked = False

    def __init__(self, rtol: float = RTOL, atol: float = ATOL):
        self.rtol = rtol
        self.atol = atol

    def start(self, scenario: Scenario, model: CrowdModel | None = None,
              state: CrowdState | None = None, *, record: bool = True) -> AccurateRun:
        if model is None or state is None:
            model, state = setup(scenario)
        return AccurateRun(self, scenario, model, state, record)

    def simulate_individual(self, scenario: Scenario, *, progress: bool = False) -> Result:
        """Individual walkers crossing a span (:mod:`mjbridge.analytic.crossing`); elsewhere
        they run on the fast path only."""
        if scenario.surface.kind != "span":
            return super().simulate_individual(scenario, progress=progress)
        return simulate_crossing(scenario, progress=progress, accurate=self)

    def advance_to(self, model: CrowdModel, state: CrowdState, t_stop: float, rec: Recorder,
                   *, pause: bool = False):
        """:func:`advance_accurate` at this engine's tolerances (the crossing's accurate path);
        ``pause``: returning ``ST_PAUSED`` at the first event after :data:`PAUSE_S`."""
        return advance_accurate(model, state, t_stop, rec, rtol=self.rtol, atol=self.atol,
                                pause_after=PAUSE_S if pause else None)


ACCURATE = AccurateEngine()


def simulate_accurate(scenario: Scenario, *, progress: bool = False,
                      model: CrowdModel | None = None, state: CrowdState | None = None,
                      rtol: float = RTOL, atol: float = ATOL):
    """Run ``scenario`` with DOP853 and scipy's event location (same :class:`Result` type)."""
    return AccurateEngine(rtol, atol).simulate_crowd(scenario, progress=progress, model=model,
                                                     state=state)

"""The analytic engine's fast path behind the engine interface (:class:`mjbridge.core.Engine`).

A P-group crowd on the bridge or a span runs with one of two couplings of a heel strike to the
rest of the crowd:

* ``exact`` (:func:`mjbridge.analytic.fast.advance`): every heel strike projects every stance
  leg (on a span with the modal mass matrix) and the crowd's step goes on from the event, O(P)
  work per event;
* ``deferred`` (:func:`mjbridge.analytic.individual.advance`, the groups as identical walkers
  all on the deck from the start): the event's own biped is re-integrated, the deck (the
  bridge, or a span's modes) and the other legs take its effect once per grid step, O(1) per
  event. Its error against the exact handling is at most each event's deck velocity jump held
  wrong for one step, ``|dX| <= h sum_e |I_e| / M`` over the footsteps' lateral impulses (on a
  span, mode k: ``|dq_k| <= h sum_e |I_e| |phi_k(u_e)| / M_k``), and the footstep sequence is
  the same below the onset (``tests/test_deferred_coupling.py``, ``tests/test_span_walkers.py``).

``auto`` (the default) takes the deferred coupling from :data:`DEFERRED_FROM` groups on, where it
is several times cheaper (benchmarks/README.md), for a recorded run whose sample interval and
duration lie on the time grid; every other run (fewer groups, Poincare maps, other surfaces)
takes the exact one, which stays the reference (the golden numbers are P = 4). Individual
walkers crossing a span follow the same rule with their number N in place of P
(:mod:`mjbridge.analytic.crossing`). The result's ``stats["coupling"]`` says which ran.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from mjbridge import core, runcontrol
from mjbridge.analytic import fast, individual
from mjbridge.analytic import hybrid as hy
from mjbridge.analytic.couplings import (  # noqa: F401 (DECKS, DEFERRED_FROM: the rule's)
    COUPLINGS,
    DECKS,
    DEFERRED_FROM,
    coupling,
)
from mjbridge.analytic.crossing import simulate_crossing
from mjbridge.analytic.individual import simulate_individual
from mjbridge.core import (
    CrowdModel,
    CrowdState,
    Engine,
    Recorder,
    StateRun,
    build_result,
    fall_from,
)
from mjbridge.crowd import setup, surface_vector
from mjbridge.errors import MjbridgeError
from mjbridge.params import Scenario
from mjbridge.result import Fall, Result


def advance(model: CrowdModel, state: CrowdState, t_stop: float, h: float, rec: Recorder,
            section_target: int = 0, *, pause: bool = False,
            grid: np.ndarray | None = None) -> int:
    """Run the compiled core from ``state`` (updated in place) to ``t_stop``; returns its status.

    The core returns to Python after each work budget (:data:`mjbridge.runcontrol.WORK_BUDGET`),
    so that a signal is noticed; with ``pause`` that return (``ST_PAUSED``) ends this call too,
    and the paused run's grid is kept in ``grid`` ((1,), NaN: none): a later call with it goes
    on bit for bit, with the section count where it stopped.
    """
    resume = grid is not None and not math.isnan(grid[0])
    tstate = np.array([state.t, math.nan, grid[0] if resume else math.nan])
    if not resume:
        rec.ctr[core.CT_SECTIONS] = 0
    while True:
        status = fast.advance(
            tstate, state.y, state.foot, state.plan, state.armed, state.t_hs, model.mass,
            model.line_x, model.gait, model.surf, model.ctrl, h, t_stop, rec.sample_dt, rec.t,
            rec.y, rec.foot, rec.plan, rec.armed, rec.steps, state.extra_work, rec.ctr,
            section_target, runcontrol.WORK_BUDGET,
        )
        state.t = float(tstate[0])
        if status == core.ST_PAUSED:
            if pause:
                break
            continue  # (tstate holds the grid)
        if status != core.ST_CAPACITY:
            break
        rec.grow_steps()
    rec.fall_time = tstate[1]
    if grid is not None:
        grid[0] = tstate[2] if status == core.ST_PAUSED else math.nan
    return int(status)


class FastRun(StateRun):
    """A run on the fast path (compiled fixed-step RK4, :func:`advance`)."""

    pauses = True

    def advance(self, t_stop: float, sections: int = 0, *, pause: bool = False) -> int:
        status = advance(self.model, self._state, t_stop, self.scenario.run.timestep, self.rec,
                         section_target=sections, pause=pause, grid=self.grid)
        self.fall = fall_from(self.rec) if status == core.ST_FELL else None
        return status

    def result(self, falls: list[Fall], wall: float) -> Result:
        rec = self.rec
        stats = {
            "rk4_steps": int(rec.ctr[core.CT_RK4]),
            "event_substeps": int(rec.ctr[core.CT_SUBSTEPS]),
            "midstance_events": int(rec.ctr[core.CT_MIDSTANCES]),
            "footsteps": int(rec.ctr[core.CT_STEPS]),
            "timestep": self.scenario.run.timestep,
            "coupling": "exact",
        }
        return build_result(self.scenario, self.model, self._state, rec, falls, "analytic", wall,
                            stats)


class DeferredRun(StateRun):
    """A P-group run with the deferred coupling (module docstring): the groups as walkers of
    :func:`mjbridge.analytic.individual.advance`, all on the deck (the bridge or a span); the
    first fall ends the run (at the end of the grid step in which it happened) as on the exact
    path."""

    def __init__(self, scenario: Scenario, model: CrowdModel, state: CrowdState):
        super().__init__(scenario, model, state, True)
        p = model.groups
        self.ids = np.arange(p, dtype=np.int64)
        self.fell = np.zeros(p, dtype=np.int64)
        self.reason = np.zeros(p, dtype=np.int64)
        self.fall_t = np.zeros(p)
        self.fstate = np.zeros(2)

    pauses = True

    def advance(self, t_stop: float, sections: int = 0, *, pause: bool = False) -> int:
        if sections:
            raise MjbridgeError("Poincare sections run with the exact coupling")
        h = self.scenario.run.timestep
        st, rec, m = self._state, self.rec, self.model
        # the deferred coupling lives on the time grid (an integer count of steps): it stops at
        # a grid time, and it returns to Python after about one work budget (runcontrol) of
        # grid steps, which gives the same result bit for bit (tests/test_interrupts.py)
        gi_stop = round(min(t_stop, self.scenario.run.duration) / h)
        per_call = runcontrol.steps_per_call(m.groups)
        while True:
            gi = round(st.t / h)
            self.fstate[0] = gi * h
            chunk = gi_stop if gi_stop - gi <= per_call else gi + per_call
            status = individual.advance(
                self.fstate, st.y, st.foot, st.plan, st.armed, st.t_hs, self.ids, m.mass,
                m.line_x, m.gait, m.surf, m.ctrl, h, chunk * h, rec.sample_dt, rec.t, rec.y,
                rec.foot, rec.plan, rec.armed, rec.steps, rec.ctr, self.fell, self.reason,
                self.fall_t, st.extra_work)
            st.t = float(self.fstate[0])
            if status == core.ST_CAPACITY:
                rec.grow_steps()
                continue
            if status == core.ST_DONE and chunk < gi_stop:
                if pause:
                    status = core.ST_PAUSED
                    break
                continue
            break
        self.fall = None
        if status == core.ST_FELL:
            who = np.flatnonzero(self.fell)
            j = int(who[np.argmin(self.fall_t[who])])
            self.fall = Fall(j, float(self.fall_t[j]), core.FALL_REASONS[int(self.reason[j])])
        return int(status)

    def result(self, falls: list[Fall], wall: float) -> Result:
        rec = self.rec
        stats = {
            "rk4_steps": int(rec.ctr[core.CT_RK4]),
            "midstance_events": int(rec.ctr[core.CT_MIDSTANCES]),
            "footsteps": int(rec.ctr[core.CT_STEPS]),
            "timestep": self.scenario.run.timestep,
            "coupling": "deferred",
        }
        result = build_result(self.scenario, self.model, self._state, rec, falls, "analytic",
                              wall, stats)
        # a grid step logs its heel strikes biped by biped: in time order as on the exact path
        order = np.argsort(result.footsteps[:, core.F_TIME], kind="stable")
        return dataclasses.replace(result, footsteps=result.footsteps[order])


class FastEngine(Engine):
    """The analytic engine's fast path; individual walkers on it too
    (:mod:`mjbridge.analytic.individual`).

    Args:
        choice: the coupling of P-group runs (:func:`coupling`): ``auto``, ``exact`` or
            ``deferred``.
    """

    name = "analytic"

    def __init__(self, choice: str = "auto"):
        if choice not in COUPLINGS:
            raise MjbridgeError(f"unknown coupling {choice!r}; choose from "
                                f"{', '.join(COUPLINGS)}")
        self.choice = choice

    def start(self, scenario: Scenario, model: CrowdModel | None = None,
              state: CrowdState | None = None, *, record: bool = True) -> FastRun | DeferredRun:
        if model is None or state is None:
            model, state = setup(scenario)
        if coupling(scenario, model.groups, record, self.choice) == "deferred":
            return DeferredRun(scenario, model, state)
        return FastRun(scenario, model, state, record)

    def simulate_individual(self, scenario: Scenario, *, progress: bool = False) -> Result:
        if scenario.surface.kind == "span":  # walkers crossing it
            return simulate_crossing(scenario, progress=progress, choice=self.choice)
        return simulate_individual(scenario, progress=progress)

    # ------------------------------------------------------------------ the biped's laws
    def section_deck(self, t, y, surf, foot_y):
        return hy.deck_under(t, y, surf, 0, 1, foot_y)

    def section_plan(self, model, y, xs, xsd, foot, plan):
        hy.measure_and_plan(0, y[2], y[3], y[5], y[6], xs, xsd, foot, model.line_x,
                            model.gait, model.ctrl, plan)

    def leg_force_rates(self, result):
        surf = surface_vector(result.scenario)
        p = result.groups
        y = np.empty(2 + core.NB * p)
        dydt = np.empty_like(y)
        lam = np.empty(p)
        out = np.empty((result.t.size, p))
        for k in range(result.t.size):
            y[0] = result.bridge_x[k]
            y[1] = result.bridge_v[k]
            y[2:] = result.body[k].ravel()
            hy.flow(result.t[k], y, np.ascontiguousarray(result.foot[k]), result.masses, surf,
                    dydt, lam)
            out[k] = lam
        return out


FAST = FastEngine()
_BY_CHOICE = {"auto": FAST, "exact": FastEngine("exact"), "deferred": FastEngine("deferred")}


def simulate_fast(scenario: Scenario, *, progress: bool = False,
                  model: CrowdModel | None = None, state: CrowdState | None = None,
                  coupling: str = "auto") -> Result:
    """Run ``scenario`` with the compiled fixed-step RK4 path.

    Args:
        scenario: what to run.
        progress: show a progress bar on stderr (in chunks of simulated time).
        model, state: start from these instead of the scenario's own initial conditions.
        coupling: ``auto``, ``exact`` or ``deferred`` (module docstring).
    """
    if coupling not in _BY_CHOICE:
        raise MjbridgeError(f"unknown coupling {coupling!r}; choose from {', '.join(COUPLINGS)}")
    return _BY_CHOICE[coupling].simulate_crowd(scenario, progress=progress, model=model,
                                               state=state)

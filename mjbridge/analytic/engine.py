"""The analytic engine: ``simulate(scenario) -> Result`` on the fast or the accurate path."""

from __future__ import annotations

import math
import time

import numpy as np

from mjbridge.analytic import fast
from mjbridge.analytic import hybrid as hy
from mjbridge.analytic.setup import CrowdModel, CrowdState, setup
from mjbridge.errors import ScenarioError
from mjbridge.params import Scenario
from mjbridge.result import Fall, Result


class Recorder:
    """Preallocated sample arrays and the footstep log of one run."""

    def __init__(self, scenario: Scenario, p: int, t_start: float = 0.0):
        dt = scenario.run.sample_interval
        n_samples = int(math.floor((scenario.run.duration - t_start) / dt + 1e-9)) + 1
        n = 2 + hy.NB * p
        self.sample_dt = dt
        self.t = np.zeros(n_samples)
        self.y = np.zeros((n_samples, n))
        self.foot = np.zeros((n_samples, p, 2))
        self.plan = np.zeros((n_samples, p, 2))
        self.armed = np.zeros((n_samples, p), dtype=np.int64)
        f_max = scenario.biped.step_frequency + 6.0 * scenario.crowd.frequency_sd
        self.steps = np.zeros((int(p * (scenario.run.duration * f_max * 1.5 + 8)), hy.NFOOT))
        self.ctr = np.zeros(fast.NCTR, dtype=np.int64)

    @classmethod
    def minimal(cls, p: int, steps: int = 64) -> Recorder:
        """A recorder that keeps one sample and a short footstep log (for Poincare maps)."""
        rec = cls.__new__(cls)
        n = 2 + hy.NB * p
        rec.sample_dt = 1e300
        rec.t = np.zeros(1)
        rec.y = np.zeros((1, n))
        rec.foot = np.zeros((1, p, 2))
        rec.plan = np.zeros((1, p, 2))
        rec.armed = np.zeros((1, p), dtype=np.int64)
        rec.steps = np.zeros((steps, hy.NFOOT))
        rec.ctr = np.zeros(fast.NCTR, dtype=np.int64)
        rec.ctr[fast.CT_SAMPLE] = 1
        return rec

    def grow_steps(self) -> None:
        """Double the footstep log (when a run takes more steps than foreseen)."""
        self.steps = np.concatenate([self.steps, np.zeros_like(self.steps)])


def fall_from(rec: Recorder) -> Fall:
    """The fall that stopped the last :func:`advance` call."""
    return Fall(int(rec.ctr[fast.CT_FALL_BIPED]), float(rec.fall_time),
                hy.FALL_REASONS[int(rec.ctr[fast.CT_FALL_REASON])])


def advance(model: CrowdModel, state: CrowdState, t_stop: float, h: float, rec: Recorder,
            section_target: int = 0) -> int:
    """Run the compiled core from ``state`` (updated in place) to ``t_stop``; returns its status."""
    tstate = np.array([state.t, math.nan])
    rec.ctr[fast.CT_SECTIONS] = 0
    while True:
        status = fast.advance(
            tstate, state.y, state.foot, state.plan, state.armed, state.t_hs, model.mass,
            model.line_x, model.gait, model.surf, model.ctrl, h, t_stop, rec.sample_dt, rec.t,
            rec.y, rec.foot, rec.plan, rec.armed, rec.steps, state.extra_work, rec.ctr,
            section_target,
        )
        state.t = float(tstate[0])
        if status != fast.ST_CAPACITY:
            break
        rec.grow_steps()
    rec.fall_time = tstate[1]
    return int(status)


def build_result(scenario: Scenario, model: CrowdModel, state: CrowdState, rec: Recorder,
                 falls: list[Fall], engine: str, wall: float, stats: dict) -> Result:
    """Assemble a :class:`Result` from the recorder (samples up to the end of the run)."""
    k = int(rec.ctr[fast.CT_SAMPLE])
    # The last sample sits exactly on the end time of an uninterrupted run.
    if k < rec.t.shape[0] and not falls and k * rec.sample_dt <= state.t + 1e-9:
        rec.t[k] = k * rec.sample_dt
        rec.y[k] = state.y
        rec.foot[k] = state.foot
        rec.plan[k] = state.plan[:, :2]
        rec.armed[k] = state.armed
        k += 1
    p = model.groups
    y = rec.y[:k]
    return Result(
        scenario=scenario,
        engine=engine,
        t=rec.t[:k].copy(),
        bridge_x=y[:, 0].copy(),
        bridge_v=y[:, 1].copy(),
        body=y[:, 2:].reshape(k, p, hy.NB).copy(),
        foot=rec.foot[:k].copy(),
        next_foot=rec.plan[:k].copy(),
        planned=rec.armed[:k].astype(bool),
        footsteps=rec.steps[: int(rec.ctr[fast.CT_STEPS])].copy(),
        step_frequencies=model.step_frequencies,
        step_lengths=model.step_lengths,
        masses=model.mass.copy(),
        line_x=model.line_x.copy(),
        extra_leg_work=state.extra_work.copy(),
        falls=falls,
        end_time=float(state.t),
        final_state=state.y.copy(),
        wall_seconds=wall,
        stats=stats,
    )


def simulate_fast(scenario: Scenario, *, progress: bool = False,
                  model: CrowdModel | None = None, state: CrowdState | None = None) -> Result:
    """Run ``scenario`` with the compiled fixed-step RK4 path.

    Args:
        scenario: what to run.
        progress: show a progress bar on stderr (in chunks of simulated time).
        model, state: start from these instead of the scenario's own initial conditions.
    """
    if model is None or state is None:
        model, state = setup(scenario)
    state = state.copy()
    rec = Recorder(scenario, model.groups)
    duration = scenario.run.duration
    h = scenario.run.timestep
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=round(duration), unit="t", desc="simulate", leave=False, disable=None)
    falls: list[Fall] = []
    start = time.perf_counter()
    chunk = max(duration / 50.0, 20.0) if progress else duration
    while state.t < duration - 1e-12:
        t_stop = min(duration, state.t + chunk)
        status = advance(model, state, t_stop, h, rec)
        if bar is not None:
            bar.n = round(state.t)
            bar.refresh()
        if status == fast.ST_FELL:
            falls.append(fall_from(rec))
            break
    wall = time.perf_counter() - start
    if bar is not None:
        bar.close()
    stats = {
        "rk4_steps": int(rec.ctr[fast.CT_RK4]),
        "event_substeps": int(rec.ctr[fast.CT_SUBSTEPS]),
        "midstance_events": int(rec.ctr[fast.CT_MIDSTANCES]),
        "footsteps": int(rec.ctr[fast.CT_STEPS]),
        "timestep": h,
    }
    return build_result(scenario, model, state, rec, falls, "analytic", wall, stats)


def simulate(scenario: Scenario, *, progress: bool = False) -> Result:
    """Run ``scenario`` on the analytic engine (fast path, or the accurate path if asked)."""
    if scenario.walkers.enabled:
        if scenario.run.engine != "analytic":
            raise ScenarioError(f"individual walkers run on the analytic engine's fast path "
                                f"or on the mujoco engine, not on {scenario.run.engine!r}")
        from mjbridge.analytic.individual import simulate_individual

        return simulate_individual(scenario, progress=progress)
    if scenario.run.engine == "accurate":
        from mjbridge.analytic.accurate import simulate_accurate

        return simulate_accurate(scenario, progress=progress)
    return simulate_fast(scenario, progress=progress)

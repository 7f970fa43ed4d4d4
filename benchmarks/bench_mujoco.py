"""Cost of the MuJoCo engine: raw mj_step, the full engine, and the analytic engine, one run.

    python benchmarks/bench_mujoco.py [--groups 8] [--pedestrians 400] [--duration 100]
                                      [--repeats 5]

The raw figures step the same compiled crowd model (from the same initial state, at the same
timestep) as many times as the engine took MuJoCo steps, with nothing around them: first the
engine's full steps (the timestep grid plus the remainder step after each event), then those plus
its event re-steps (the final sub-``FINISH_SPAN`` Newton corrections are Taylor steps, not
re-steps). The engine's overhead is measured against the first: re-stepping to locate
events is part of the controller layer. Raw stepping and the engine run alternately, ``repeats``
times, and the best time of each is reported (the machine's noise only ever adds time). Times are
this process's CPU time (``time.process_time``), so that other work on a shared machine, which
deschedules this process, does not count. Where MuJoCo's library can be called from compiled code
(:mod:`mjbridge.mujoco.native`) the engine is also timed with its Python step loop, for comparison.
"""

from __future__ import annotations

import argparse
import time

import mujoco

from mjbridge.analytic.engine import simulate_fast
from mjbridge.analytic.setup import setup
from mjbridge.mujoco import engine as mj_engine
from mjbridge.mujoco import native
from mjbridge.mujoco.engine import open_crowd, simulate
from mjbridge.params import CrowdParams, RunParams, Scenario, SurfaceParams


def raw_step_seconds(sc: Scenario, steps: int, clock=time.process_time) -> float:
    """Seconds (by ``clock``) for ``steps`` plain ``mj_step`` calls of the scenario's crowd."""
    model, state = setup(sc)
    crowd = open_crowd(sc, model, state)
    m, d = crowd.m, crowd.d
    m.opt.timestep = sc.run.timestep
    t = clock()
    for _ in range(steps):
        mujoco.mj_step(m, d)
    return clock() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--groups", type=int, default=8)
    ap.add_argument("--pedestrians", type=float, default=400.0)
    ap.add_argument("--duration", type=float, default=100.0)
    ap.add_argument("--timestep", type=float, default=0.01)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    sc = Scenario(surface=SurfaceParams(kind="bridge"),
                  crowd=CrowdParams(pedestrians=args.pedestrians, groups=args.groups),
                  run=RunParams(duration=args.duration, timestep=args.timestep))
    simulate_fast(sc)  # compile numba
    t = time.process_time()
    a = simulate_fast(sc)
    t_analytic = time.process_time() - t
    simulate(sc.replace(run=RunParams(duration=2.0, timestep=args.timestep)))  # warm caches
    compiled = native.bind() is not None
    t_engine = t_python = t_raw = t_all = float("inf")
    for _ in range(args.repeats):
        t = time.process_time()
        res = simulate(sc)
        t_engine = min(t_engine, time.process_time() - t)
        if compiled:
            mj_engine.USE_NATIVE = False
            t = time.process_time()
            simulate(sc)
            t_python = min(t_python, time.process_time() - t)
            mj_engine.USE_NATIVE = True
        n_full = res.stats["mj_steps"]
        n_all = n_full + res.stats["event_resteps"]
        t_raw = min(t_raw, raw_step_seconds(sc, n_full))
        t_all = min(t_all, raw_step_seconds(sc, n_all))
    st = res.stats
    print(f"bridge, P = {args.groups}, N = {args.pedestrians:g}, {args.duration:g} time units, "
          f"h = {args.timestep:g}, RK4; {len(res.footsteps)} footsteps "
          f"({len(a.footsteps)} analytic), {st['events']} events, "
          f"{st['event_resteps'] / max(st['events'], 1):.2f} re-steps per event; "
          f"best of {args.repeats}")
    print(f"{'':40s} {'CPU s':>9s} {'us/step':>9s} {'vs raw':>8s}")

    def row(name: str, seconds: float) -> None:
        print(f"{name:40s} {seconds:9.3f} {1e6 * seconds / n_full:9.1f} {seconds / t_raw:8.2f}")

    row(f"raw mj_step ({n_full} steps)", t_raw)
    row(f"raw mj_step incl. re-steps ({n_all} steps)", t_all)
    row("full MuJoCo engine" + ("" if compiled else " (Python step loop)"), t_engine)
    if compiled:
        row("full MuJoCo engine, Python step loop", t_python)
    row("analytic engine (numba RK4)", t_analytic)
    print(f"controller layer adds {100 * (t_engine / t_raw - 1):.0f}% on top of raw stepping "
          f"(target <= 50%)")


if __name__ == "__main__":
    main()

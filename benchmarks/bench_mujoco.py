"""Cost of the MuJoCo engine: raw mj_step, the full engine, and the analytic engine, one run.

    python benchmarks/bench_mujoco.py [--groups 1 8 16] [--pedestrians 400] [--duration 100]
                                      [--repeats 3]

The raw figures step the same compiled crowd model (from the same initial state, at the same
timestep) as many times as the engine took MuJoCo steps, with nothing around them: first the
engine's full steps (the timestep grid plus the remainder step after each event), then those plus
its event re-steps (the final sub-``FINISH_SPAN`` Newton corrections are Taylor steps, not
re-steps). The engine's overhead is measured against the first: re-stepping to locate
events is part of the controller layer. Raw stepping and the engine run alternately, ``repeats``
times, and the best time of each is reported (the machine's noise only ever adds time). Times are
this process's CPU time (``time.process_time``), so that other work on a shared machine, which
deschedules this process, does not count. The engine is also timed with its Python step loop
(``USE_NATIVE = False``), for comparison. Prints a markdown table (benchmarks/README.md).
"""

from __future__ import annotations

import argparse
import platform
import time
import warnings

import mujoco
import numba
import numpy as np

from mjbridge.analytic.engine import simulate_fast
from mjbridge.mujoco import engine as mj_engine
from mjbridge.mujoco import native
from mjbridge.mujoco.engine import open_crowd, simulate
from mjbridge.params import CrowdParams, RunParams, Scenario, SurfaceParams


def raw_step_seconds(sc: Scenario, steps: int, clock=time.process_time) -> float:
    """Seconds (by ``clock``) for ``steps`` plain ``mj_step`` calls of the scenario's crowd."""
    crowd = open_crowd(sc)
    m, d = crowd.m, crowd.d
    m.opt.timestep = sc.run.timestep
    t = clock()
    for _ in range(steps):
        mujoco.mj_step(m, d)
    return clock() - t


def _cpu(sc: Scenario, compiled: bool = True) -> tuple[float, object]:
    mj_engine.USE_NATIVE = compiled
    try:
        t = time.process_time()
        res = simulate(sc)
        return time.process_time() - t, res
    finally:
        mj_engine.USE_NATIVE = True


def measure(groups: int, pedestrians: float, duration: float, timestep: float,
            repeats: int) -> dict:
    """Best-of-``repeats`` CPU seconds of each variant for one crowd (see the module doc)."""
    sc = Scenario(surface=SurfaceParams(kind="bridge"),
                  crowd=CrowdParams(pedestrians=pedestrians, groups=groups),
                  run=RunParams(duration=duration, timestep=timestep))
    simulate_fast(sc)  # compile numba
    t = time.process_time()
    a = simulate_fast(sc)
    t_analytic = time.process_time() - t
    simulate(sc.replace(run=RunParams(duration=2.0, timestep=timestep)))  # warm caches
    best = dict(engine=np.inf, python=np.inf, raw=np.inf, raw_all=np.inf)
    for _ in range(repeats):
        t_engine, res = _cpu(sc)
        best["engine"] = min(best["engine"], t_engine)
        best["python"] = min(best["python"], _cpu(sc, compiled=False)[0])
        n_full = res.stats["mj_steps"]
        n_all = n_full + res.stats["event_resteps"]
        best["raw"] = min(best["raw"], raw_step_seconds(sc, n_full))
        best["raw_all"] = min(best["raw_all"], raw_step_seconds(sc, n_all))
    st = res.stats
    return dict(best, P=groups, analytic=t_analytic, footsteps=len(res.footsteps),
                analytic_footsteps=len(a.footsteps), events=st["events"],
                resteps=st["event_resteps"] / max(st["events"], 1), steps=n_full)


def _cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            names = [ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")]
        return f"{len(names)} CPUs ({names[0]})"
    except (OSError, IndexError):
        return platform.machine()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--groups", type=int, nargs="+", default=[1, 8, 16])
    ap.add_argument("--pedestrians", type=float, default=400.0)
    ap.add_argument("--duration", type=float, default=100.0)
    ap.add_argument("--timestep", type=float, default=0.01)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # (reported below)
        st = native.status()
    print(f"{_cpu_name()}; Python {platform.python_version()}, "
          f"numpy {np.__version__}, numba {numba.__version__}, mujoco {mujoco.__version__}; "
          f"compiled step loop {'active' if st.active else 'INACTIVE: ' + st.reason}")
    print(f"\nbridge, N = {args.pedestrians:g}, {args.duration:g} time units, "
          f"h = {args.timestep:g}, RK4; CPU seconds, best of {args.repeats}\n")
    print("| P | footsteps | events | re-steps / event | raw mj_step [s] | raw incl. re-steps [s] "
          "| MuJoCo engine [s] | Python step loop [s] | analytic [s] | controller layer |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    rows = []
    for p in args.groups:
        r = measure(p, args.pedestrians, args.duration, args.timestep, args.repeats)
        rows.append(r)
        print(f"| {p} | {r['footsteps']} | {r['events']} | {r['resteps']:.2f} | {r['raw']:.3f} "
              f"| {r['raw_all']:.3f} | {r['engine']:.3f} | {r['python']:.3f} "
              f"| {r['analytic']:.3f} | +{100 * (r['engine'] / r['raw'] - 1):.0f}% |", flush=True)
    print()
    for r in rows:
        print(f"P = {r['P']}: controller layer adds {100 * (r['engine'] / r['raw'] - 1):.0f}% on "
              f"top of raw stepping (target <= 50%); Python step loop "
              f"+{100 * (r['python'] / r['raw'] - 1):.0f}%")


if __name__ == "__main__":
    main()

"""Individual walkers on the MuJoCo engine: rebuilding the deck's crowd against parking walkers.

Prints four tables:

1. the cost of one rebuild (``engine.open_crowd``: MjSpec build, compile, load) by deck size;
2. MuJoCo's step cost (``mj_step``, RK4) of a model of ``on`` active bipeds plus ``parked``
   bipeds whose leg equalities are inactive (falling freely here: only the step cost is timed),
   against the model of the active ones alone: what parking every walker from the start would
   cost per step;
3. whole ramp runs (``walkers.ramp``) on the MuJoCo engine: wall time, the part spent
   rebuilding, the cost per walker per time unit on the deck, and beside it the analytic engine;
4. the cost per walker per time unit of N walkers on the deck from t = 0 (the crowd of
   ``bench_crowd.py``: the deck scaled with N), N = 10 .. 400, CPU seconds, with the events the
   engine's rule picks (``mjbridge.mujoco.deferred``: exact below ``DEFERRED_FROM`` walkers,
   deferred from it on) and the part spent building the crowd, against bare ``mj_step`` calls
   of the same compiled crowd, as many as the run took (its grid steps, the remainder steps
   after events and the events' re-steps): how much of the cost is MuJoCo's stepping and how
   much this engine's layer; and beside it the same run with every event exact;
5. ``--only bodies``: for each body model (``--bodies``), the cost per walker per time unit of
   N walkers on the deck from t = 0 (the same crowd, with one nominal gait: no spreads of
   frequency or speed, so that its shooting is done once and cached), CPU seconds, every event
   exact against every event deferred (:mod:`mjbridge.mujoco.deferred`), building and loading
   the crowd left out, and the deferred run's one-walker models (compiled once per walker
   for the run) shown apart, not in its cost.

Usage: ``python benchmarks/bench_mujoco_individual.py [--repeat N] [--only sizes|bodies]
[--sizes 10 20 ...] [--duration T] [--bodies legs pelvis jointed]``.
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

from mjbridge import core
from mjbridge.analytic.individual import simulate_individual
from mjbridge.crowd import draw_walkers, initial_state
from mjbridge.mujoco import engine as eng
from mjbridge.mujoco import individual as ind
from mjbridge.mujoco.build import build
from mjbridge.params import Scenario


def _scenario(ramp: tuple[float, float, float], duration: float) -> Scenario:
    return Scenario().with_updates({"walkers.ramp": list(ramp), "run.duration": duration})


def rebuild_table(sizes: list[int], repeat: int) -> None:
    print("| deck size P | rebuild [ms] |")
    print("|---:|---:|")
    for p in sizes:
        sc = Scenario().with_updates({"walkers.individual": True, "crowd.pedestrians": p + 1})
        rng = sc.rng()
        model, _ = draw_walkers(sc, rng)
        state = initial_state(sc, model, rng)
        best = np.inf
        for r in range(repeat):
            ids = [i for i in range(p + 1) if i != r % (p + 1)]  # a new deck each time (no cache)
            deck = ind._rebuilt(model, state, ind._empty_state(0.0, state.y[:2]), [], ids, 0.0)
            t0 = time.perf_counter()
            eng.open_crowd(sc, ind.sub_model(model, ids), deck)
            best = min(best, time.perf_counter() - t0)
        print(f"| {p} | {best * 1e3:.1f} |")


def _step_cost(sc: Scenario, model, on: int, parked: int, steps: int) -> float:
    cmj = build(sc, ind.sub_model(model, list(range(on + parked))))
    m = cmj.model
    d = mujoco.MjData(m)
    d.eq_active[cmj.leg_eq[on:]] = 0  # parked: leg equality off (no constraint row)
    mujoco.mj_forward(m, d)
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(m, d)
    return (time.perf_counter() - t0) / steps


def parking_table(cases: list[tuple[int, int]], steps: int) -> None:
    print("| active | parked | mj_step [µs] | active alone [µs] | ratio |")
    print("|---:|---:|---:|---:|---:|")
    sc = Scenario().with_updates({"walkers.individual": True, "crowd.pedestrians": 200})
    model, _ = draw_walkers(sc, sc.rng())
    for on, parked in cases:
        both = _step_cost(sc, model, on, parked, steps)
        alone = _step_cost(sc, model, on, 0, steps)
        print(f"| {on} | {parked} | {both * 1e6:.1f} | {alone * 1e6:.1f} | {both / alone:.2f} |")


def _timed_run(sc: Scenario, clock=time.perf_counter, **kw):
    """The MuJoCo run of ``sc`` and the seconds (of ``clock``) it spent opening (rebuilding)
    crowds."""
    spent = [0.0]
    opened = eng.open_crowd

    def timed(*args, **kw):
        t0 = clock()
        try:
            return opened(*args, **kw)
        finally:
            spent[0] += clock() - t0

    eng.open_crowd = timed
    try:
        return ind.simulate_individual(sc, **kw), spent[0]
    finally:
        eng.open_crowd = opened


def ramp_table(ramps: list[tuple[float, float, float]], duration: float) -> None:
    print("| ramp START,ADD,EVERY | final walkers | rebuilds | MuJoCo wall [s] | rebuilding [s] "
          "| µs per walker per time unit | analytic [s] |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for ramp in ramps:
        sc = _scenario(ramp, duration)
        res, spent = _timed_run(sc.with_updates({"run.engine": "mujoco"}))
        on_deck = float(np.sum(duration - res.arrival_times))  # walker time units on the deck
        ana = simulate_individual(sc)
        print(f"| {','.join(f'{v:g}' for v in ramp)} | {res.groups} | {res.stats['rebuilds']} "
              f"| {res.wall_seconds:.2f} | {spent:.2f} | {res.wall_seconds / on_deck * 1e6:.0f} "
              f"| {ana.wall_seconds:.2f} |")


def size_table(sizes: list[int], duration: float) -> None:
    """Table 4 (see the module docstring)."""
    from bench_crowd import crowd

    print(f"N individual walkers on the bridge from t = 0 (deck scaled with N), {duration:g} "
          "time units, h = 0.01; CPU seconds")
    print()
    print("| N | events | footsteps | events per walker per time unit "
          "| whole-crowd steps per grid step | MuJoCo engine [s] | of it building the crowd [s] "
          "| µs / walker / time unit | raw mj_step, same steps [s] "
          "| raw µs / walker / time unit | layer over raw "
          "| exact events: whole-crowd steps per grid step "
          "| exact events: µs / walker / time unit |")
    print("|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    costs, exact_costs = [], []
    grid = round(duration / 0.01)
    for n in sizes:
        sc = crowd(n, duration).with_updates({"run.engine": "mujoco"})
        t0 = time.process_time()
        res, built = _timed_run(sc, time.process_time)
        cpu = time.process_time() - t0
        st = res.stats
        steps = int(st["mj_steps"]) + int(st["event_resteps"])
        t0 = time.process_time()
        ref = ind.simulate_individual(sc, coupling="exact")
        cpu_exact = time.process_time() - t0
        ref_steps = int(ref.stats["mj_steps"]) + int(ref.stats["event_resteps"])
        model, arrivals = draw_walkers(sc, sc.rng())
        state = initial_state(sc, model, sc.rng())
        ids = list(range(n))
        deck = ind._rebuilt(model, state, ind._empty_state(0.0, state.y[:2]), [], ids, 0.0)
        c = eng.open_crowd(sc, ind.sub_model(model, ids), deck)
        t0 = time.process_time()
        for _ in range(steps):
            mujoco.mj_step(c.m, c.d)
        raw = time.process_time() - t0
        per = cpu / n / duration * 1e6
        per_exact = cpu_exact / n / duration * 1e6
        costs.append(per)
        exact_costs.append(per_exact)
        how = "deferred" if "deferred_events" in st else "exact"
        print(f"| {n} | {how} | {res.footsteps.shape[0]} | {st['events'] / n / duration:.2f} "
              f"| {steps / grid:.2f} | {cpu:.2f} | {built:.2f} | {per:.0f} | {raw:.2f} "
              f"| {raw / n / duration * 1e6:.0f} | {cpu / raw - 1.0:+.0%} "
              f"| {ref_steps / grid:.2f} | {per_exact:.0f} |", flush=True)
    print(f"\nmax / min cost per walker per time unit: {max(costs) / min(costs):.2f} "
          f"(every event exact: {max(exact_costs) / min(exact_costs):.2f})")


def _footstep_shift(a: np.ndarray, b: np.ndarray) -> float | None:
    """The largest time difference between the same walker's footsteps in two runs (their
    rows in time order), or None where some walker has different numbers of them (two
    walkers' heel strikes a rounding apart may come in either order in the whole list)."""
    worst = 0.0
    for k in np.union1d(a[:, core.F_BIPED], b[:, core.F_BIPED]):
        ta = a[a[:, core.F_BIPED] == k, core.F_TIME]
        tb = b[b[:, core.F_BIPED] == k, core.F_TIME]
        if ta.shape != tb.shape:
            return None
        worst = max(worst, float(np.abs(ta - tb).max(initial=0.0)))
    return worst


def body_table(body_names: list[str], sizes: list[int], duration: float) -> None:
    """Table 5 (see the module docstring)."""
    from bench_crowd import crowd

    from mjbridge.mujoco import deferred

    print(f"N individual walkers of each body on the bridge from t = 0 (deck scaled with N), "
          f"{duration:g} time units, h = 0.01; CPU ms per walker per time unit, building and "
          "loading the crowd left out")
    print()
    print("| body | N | footsteps | events per walker per time unit | exact [ms] "
          "| deferred [ms] | exact / deferred | one-walker models [ms] "
          "| each walker's footsteps: max abs(t deferred - t exact) "
          "| max abs(X deferred - X exact) [l0] |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---|---:|")
    prepare = deferred.BodyAlones.prepare
    for body in body_names:
        for n in sizes:
            sc = crowd(n, duration).with_updates({
                "run.engine": "mujoco", "run.body": body, "walkers.frequency_sd": 0.0,
                "walkers.speed_sd": 0.0})
            spent = [0.0]

            def timed_prepare(self, c, spent=spent):
                t0 = time.process_time()
                try:
                    return prepare(self, c)
                finally:
                    spent[0] += time.process_time() - t0

            out = {}
            for coupling in ("exact", "deferred"):
                spent[0] = 0.0
                deferred.BodyAlones.prepare = timed_prepare
                try:
                    t0 = time.process_time()
                    res, built = _timed_run(sc, time.process_time, coupling=coupling)
                    cpu = time.process_time() - t0 - built - spent[0]
                finally:
                    deferred.BodyAlones.prepare = prepare
                if res.falls:
                    raise SystemExit(f"{body}, N = {n}: a walker fell")
                out[coupling] = res, cpu
            (ex, cpu_ex), (de, cpu_de) = out["exact"], out["deferred"]
            per = 1e3 / n / duration
            dt = _footstep_shift(ex.footsteps, de.footsteps)
            print(f"| `{body}` | {n} | {de.footsteps.shape[0]} "
                  f"| {de.stats['events'] / n / duration:.2f} | {cpu_ex * per:.2f} "
                  f"| {cpu_de * per:.2f} | {cpu_ex / cpu_de:.1f} | {spent[0] * per:.2f} "
                  f"| {'no' if dt is None else f'{dt:.1e}'} "
                  f"| {np.abs(de.bridge_x - ex.bridge_x).max():.1e} |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--only", choices=["sizes", "bodies"], default=None)
    ap.add_argument("--bodies", nargs="+", default=["legs", "pelvis", "jointed"])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 20, 50, 100, 200, 400])
    ap.add_argument("--duration", type=float, default=5.0)
    args = ap.parse_args()
    if args.only == "bodies":
        for body in args.bodies:  # warm: numba, the library binding, the nominal gait
            ind.simulate_individual(Scenario().with_updates({
                "walkers.individual": True, "crowd.pedestrians": 2, "run.duration": 1.0,
                "run.engine": "mujoco", "run.body": body, "walkers.frequency_sd": 0.0,
                "walkers.speed_sd": 0.0}), coupling="deferred")
        body_table(args.bodies, args.sizes, args.duration)
        return
    if args.only == "sizes":
        ind.simulate_individual(_scenario((2, 1, 5), 10.0).with_updates({"run.engine": "mujoco"}))
        size_table(args.sizes, args.duration)
        return
    # warm the compiled kernels (numba caches, the library binding) before timing
    ind.simulate_individual(_scenario((2, 1, 5), 10.0).with_updates({"run.engine": "mujoco"}))
    simulate_individual(_scenario((2, 1, 5), 10.0))
    rebuild_table([5, 10, 20, 50], args.repeat)
    print()
    parking_table([(5, 6), (10, 10), (25, 25), (10, 40)], 2000)
    print()
    ramp_table([(3, 2, 20.0), (10, 10, 20.0), (20, 10, 10.0)], 100.0)
    print()
    size_table(args.sizes, args.duration)


if __name__ == "__main__":
    main()

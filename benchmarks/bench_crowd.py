"""Cost of individual walkers (P = N) on the bridge and of crowds on a span: tables for
benchmarks/README.md.

    python benchmarks/bench_crowd.py            # the tables and the 2000-walker target runs
    python benchmarks/bench_crowd.py --quick    # shorter runs
    python benchmarks/bench_crowd.py --only span    # the span's table and target only
    python benchmarks/bench_crowd.py --only lateral # the lateral walker models' table

1. Cost per walker per time unit against P, all walkers on the deck from t = 0: the individual
   engine (:func:`mjbridge.analytic.individual.simulate_individual`, O(1) work per heel strike)
   and the exact event handling of the P-group engine on the same walkers
   (:func:`mjbridge.analytic.engine.simulate_fast` with P = N groups: each heel strike projects
   every leg and the crowd's step is re-integrated from the event).
   Also the P-group crowd of N = P groups on the same deck (the paper's identical groups with
   its frequency spread) as ``simulate`` runs it: from ``engine.DEFERRED_FROM`` groups on with
   the deferred coupling (O(1) per heel strike, :mod:`mjbridge.analytic.engine`).
2. The target runs: N = P = 2000 individual walkers, and N = P = 2000 groups, 1500 time units,
   their wall time and peak memory (tracemalloc: numpy's arrays; the samples dominate).
3. ``span``: crowds on the Millennium north span (``millennium-north``, its modal mass scaled
   with the crowd as the bridge's deck above): N = P groups spread along it walking in place,
   and N individual walkers crossing it (held at about N on the span: one steps on every
   crossing time / N, each replaced as it leaves), as ``simulate`` runs them (the deferred
   coupling from ``engine.DEFERRED_FROM`` on), beside the exact event handling of the same
   groups; and the target run of N = P = 2000 groups over 1500 time units.

4. ``lateral``: the lateral walker models (``hof``, ``hof-timing``, ``phase``; the analytic
   engine's deck integrator, :mod:`mjbridge.analytic.deck`) as N = P groups on the bridge's
   deck of :func:`crowd`, as ``simulate`` runs them (the deferred coupling from
   ``DEFERRED_FROM`` walkers on: O(1) per footfall), beside the exact handling (every footfall
   ends the whole crowd's RK4 step) of the same walkers, and ``hof`` walkers crossing the north
   span of :func:`north` as :func:`crossers` has them.

Wall times are ``time.perf_counter`` and CPU times ``time.process_time`` of one run after a
warm-up (numba compiled). The machine may be shared: CPU times and the ratios within one table
are what to compare.
"""

from __future__ import annotations

import argparse
import time
import tracemalloc

import numpy as np

from mjbridge import Scenario
from mjbridge.analytic.engine import FastEngine, simulate_fast
from mjbridge.analytic.individual import simulate_individual
from mjbridge.crowd import draw_walkers, initial_state
from mjbridge.engines import simulate
from mjbridge.spans import span

# The deck's modal mass, damping and stiffness scale with the crowd as if N / DECK_SCALE walkers
# walked on the paper's deck: the same frequency and damping ratio, the crowd coupled to it but
# below the onset (2000 walkers on the paper's deck of 1614 walker masses shake it to 0.27 l0
# and every one of them falls within 30 time units).
DECK_SCALE = 100.0


def crowd(n: int, duration: float, sample_interval: float = 1.0) -> Scenario:
    """N individual walkers on the bridge from t = 0, h = 0.01, deck scaled with N."""
    b = Scenario().surface.bridge
    s = n / DECK_SCALE
    return Scenario().with_updates({"walkers.individual": True, "crowd.pedestrians": n,
                                    "run.duration": duration,
                                    "run.sample_interval": sample_interval,
                                    "surface.bridge.mass": b.mass * s,
                                    "surface.bridge.damping": b.damping * s,
                                    "surface.bridge.stiffness": b.stiffness * s})


def groups(n: int, duration: float, sample_interval: float = 1.0) -> Scenario:
    """N = P groups on the deck of :func:`crowd` (the P-group crowd of ``simulate``)."""
    return crowd(n, duration, sample_interval).with_updates({"walkers.individual": False,
                                                             "crowd.groups": n})


def grouped(sc: Scenario):
    """``(result, wall seconds, cpu seconds)`` of the P-group crowd as ``simulate`` runs it."""
    w, c = time.perf_counter(), time.process_time()
    run = simulate_fast(sc)
    return run, time.perf_counter() - w, time.process_time() - c


def exact(sc: Scenario) -> float:
    """CPU seconds of the same walkers through the P-group engine's exact event handling."""
    rng = sc.rng()
    model, _ = draw_walkers(sc, rng)
    state = initial_state(sc, model, rng)
    groups = sc.with_updates({"walkers.individual": False, "crowd.groups": model.groups})
    start = time.process_time()
    simulate_fast(groups, model=model, state=state, coupling="exact")
    return time.process_time() - start


def individual(sc: Scenario):
    """``(result, wall seconds, cpu seconds)`` of the individual engine."""
    w, c = time.perf_counter(), time.process_time()
    run = simulate_individual(sc)
    return run, time.perf_counter() - w, time.process_time() - c


def table(ps, duration, exact_duration, exact_max_p) -> None:
    print(f"\n### Cost per walker per time unit: N = P individual walkers on the bridge, h = 0.01"
          f"\n\nindividual engine over {duration:g} time units; exact event handling over "
          f"{exact_duration:g}\n")
    print("| P | individual wall [s] | individual cpu [s] | cpu µs / walker / time unit "
          "| footsteps | falls | exact event handling: cpu µs / walker / time unit "
          "| exact / individual | P groups: coupling | P groups: cpu µs / walker / time unit "
          "| P groups: footsteps |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|")
    simulate_individual(crowd(8, 2.0))
    simulate_fast(Scenario().with_updates({"crowd.pedestrians": 8, "crowd.groups": 8,
                                           "run.duration": 2.0}), coupling="exact")
    simulate_fast(groups(40, 2.0))
    costs = []
    group_costs = []
    for p in ps:
        sc = crowd(p, duration)
        run, wall, cpu = individual(sc)
        us = cpu / p / duration * 1e6
        costs.append(us)
        grun, _, gcpu = grouped(groups(p, duration))
        g_us = gcpu / p / duration * 1e6
        group_costs.append(g_us)
        ex = "—"
        ratio = "—"
        if p <= exact_max_p:
            ex_us = exact(crowd(p, exact_duration)) / p / exact_duration * 1e6
            ex = f"{ex_us:.1f}"
            ratio = f"{ex_us / us:.1f}×"
        print(f"| {p} | {wall:.2f} | {cpu:.2f} | {us:.2f} | {len(run.footsteps)} "
              f"| {len(run.falls)} | {ex} | {ratio} | {grun.stats['coupling']} | {g_us:.2f} "
              f"| {len(grun.footsteps)} |")
    print(f"\nmax / min cost per walker per time unit: individual {max(costs) / min(costs):.2f}, "
          f"P groups {max(group_costs) / min(group_costs):.2f}")


def target(n: int, duration: float, sample_interval: float) -> None:
    print(f"\n### Targets: N = P = {n}, {duration:g} time units, samples every "
          f"{sample_interval:g}\n")
    print("| crowd | time units | wall [s] | cpu [s] | cpu µs / walker / time unit "
          "| footsteps | falls | peak memory [MiB] | result arrays [MiB] "
          "| bridge RMS, final 200 [l0] |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for name, fn, sc in ((f"{n} individual walkers", individual,
                          crowd(n, duration, sample_interval)),
                         (f"{n} groups", grouped, groups(n, duration, sample_interval))):
        tracemalloc.start()
        run, wall, cpu = fn(sc)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        arrays = sum(a.nbytes for a in (run.t, run.bridge_x, run.bridge_v, run.body, run.foot,
                                        run.next_foot, run.planned, run.footsteps))
        rms = float(np.sqrt(np.mean(run.bridge_x[run.t >= duration - 200.0] ** 2)))
        print(f"| {name} | {duration:g} | {wall:.1f} | {cpu:.1f} "
              f"| {cpu / n / duration * 1e6:.2f} | {len(run.footsteps)} | {len(run.falls)} "
              f"| {peak / 2**20:.0f} | {arrays / 2**20:.0f} | {rms:.4g} |")


SPAN = "millennium-north"


def north(n: int, duration: float, sample_interval: float = 1.0) -> Scenario:
    """N = P groups spread along the north span, walking in place, h = 0.01; the span's modal
    mass (so its damping and stiffness) scaled with N as the bridge's deck in :func:`crowd`."""
    mode = span(SPAN).modes[0]
    return Scenario().with_updates({
        "crowd.pedestrians": n, "crowd.groups": n, "run.duration": duration,
        "run.sample_interval": sample_interval, "surface.kind": "span",
        "surface.span.preset": SPAN, "surface.span.placement": "spread",
        "surface.span.modes": {mode.name: {"modal_mass": mode.modal_mass.value * n
                                           / DECK_SCALE}}})


def crossers(n: int, duration: float, sample_interval: float = 1.0) -> Scenario:
    """N individual walkers crossing the span of :func:`north` at the biped's speed: one steps
    on every crossing time / N from t = 0, each replaced by a new walker as it leaves."""
    sc = north(n, duration, sample_interval)
    crossing = span(SPAN).length_nd / sc.biped.speed
    arrivals = sorted(a for i in range(n) for m in range(int(duration / crossing) + 1)
                      if (a := (i + 0.5) * crossing / n + m * crossing) < duration)
    return sc.with_updates({"walkers.arrivals": arrivals, "walkers.speed_sd": 0.0,
                            "crowd.groups": 1})


def _on_deck(run) -> float:
    """Walker-time on the span [time units]: each walker from its arrival to its departure,
    fall or the run's end."""
    end = np.full(run.arrival_times.shape, run.end_time)
    gone = np.isfinite(run.departure_times)
    end[gone] = run.departure_times[gone]
    for f in run.falls:
        end[f.biped] = min(end[f.biped], f.time)
    return float(np.clip(end - run.arrival_times, 0.0, None).sum())


def timed(fn, *args):
    """``(result, wall seconds, cpu seconds)`` of ``fn(*args)``."""
    w, c = time.perf_counter(), time.process_time()
    run = fn(*args)
    return run, time.perf_counter() - w, time.process_time() - c


def table_span(ns, duration, exact_duration, exact_max_n) -> None:
    print(f"\n### Cost per walker per time unit: crowds on the north span ({SPAN}, modal "
          f"mass scaled with N), h = 0.01\n\nN = P groups spread along it over {duration:g} "
          f"time units (exact event handling over {exact_duration:g}); N walkers crossing it "
          f"over {duration:g}, per walker-time on the span\n")
    print("| N | groups: coupling | groups cpu [s] | groups: cpu µs / walker / time unit "
          "| groups: footsteps | exact event handling: cpu µs / walker / time unit "
          "| crossing: coupling | crossing cpu [s] | walker-time on the span "
          "| crossing: cpu µs / walker / time unit | crossing: footsteps | crossing: falls |")
    print("|---:|---|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|")
    simulate_fast(north(40, 2.0))
    simulate_fast(north(8, 2.0))
    simulate(crossers(8, 20.0))  # (exact)
    FastEngine("deferred").simulate_individual(crossers(8, 20.0))
    g_costs, c_costs = [], []
    for n in ns:
        grun, _, gcpu = timed(simulate_fast, north(n, duration))
        g_us = gcpu / n / duration * 1e6
        g_costs.append(g_us)
        ex = "—"
        if n <= exact_max_n:
            _, _, ecpu = timed(lambda sc: simulate_fast(sc, coupling="exact"),
                               north(n, exact_duration))
            ex = f"{ecpu / n / exact_duration * 1e6:.1f}"
        crun, _, ccpu = timed(simulate, crossers(n, duration))
        walker_time = _on_deck(crun)
        c_us = ccpu / walker_time * 1e6
        c_costs.append(c_us)
        print(f"| {n} | {grun.stats['coupling']} | {gcpu:.2f} | {g_us:.2f} "
              f"| {len(grun.footsteps)} | {ex} | {crun.stats['coupling']} | {ccpu:.2f} "
              f"| {walker_time:.0f} | {c_us:.2f} | {len(crun.footsteps)} | {len(crun.falls)} |")
    print(f"\nmax / min cost per walker per time unit: groups {max(g_costs) / min(g_costs):.2f}, "
          f"crossing {max(c_costs) / min(c_costs):.2f}")


def target_span(n: int, duration: float, sample_interval: float) -> None:
    print(f"\n### Target: N = P = {n} groups on the north span, {duration:g} time units, "
          f"samples every {sample_interval:g}\n")
    print("| crowd | time units | coupling | wall [s] | cpu [s] | cpu µs / walker / time unit "
          "| footsteps | falls | mode 1 RMS, final 200 [l0] |")
    print("|---|---:|---|---:|---:|---:|---:|---:|---:|")
    run, wall, cpu = timed(simulate_fast, north(n, duration, sample_interval))
    q = run.modes[run.t >= duration - 200.0, 0, 0]
    print(f"| {n} groups | {duration:g} | {run.stats['coupling']} | {wall:.1f} | {cpu:.1f} "
          f"| {cpu / n / duration * 1e6:.2f} | {len(run.footsteps)} | {len(run.falls)} "
          f"| {float(np.sqrt(np.mean(q ** 2))):.4g} |")


LATERAL = ("hof", "hof-timing", "phase")


def lateral(sc: Scenario, model: str, coupling: str):
    """``(result, wall seconds, cpu seconds)`` of a lateral model's run with ``coupling``."""
    from mjbridge.analytic import deck

    orig = deck.integrate

    def chosen(*args, **kw):
        kw["coupling"] = coupling
        return orig(*args, **kw)

    deck.integrate = chosen
    try:
        return timed(simulate, sc.with_updates({"walker.model": model}))
    finally:
        deck.integrate = orig


def table_lateral(ns, duration, exact_duration, exact_max_n, crossing_duration,
                  crossing_max_n) -> None:
    print(f"\n### Cost per walker per time unit: lateral walker models, N = P groups on the "
          f"bridge (deck scaled with N), h = 0.01\n\nas `simulate` runs them over {duration:g} "
          f"time units; exact handling over {exact_duration:g}; hof crossing the north span "
          f"(modal mass scaled with N, about N on it after one crossing) over "
          f"{crossing_duration:g}, per walker-time on the span\n")
    head = "| N |"
    rule = "|---:|"
    for m in LATERAL:
        head += (f" {m}: coupling | {m}: cpu µs / walker / time unit | {m}: footsteps "
                 f"| {m}: exact, cpu µs / walker / time unit |")
        rule += "---|---:|---:|---:|"
    head += " hof crossing: coupling | hof crossing: cpu µs / walker / time unit |"
    rule += "---|---:|"
    print(head)
    print(rule)
    for m in LATERAL:  # compile
        for c in ("exact", "deferred"):
            lateral(groups(40, 2.0), m, c)
    lateral(crossers(40, 20.0), "hof", "auto")
    costs = {m: [] for m in (*LATERAL, "crossing")}
    for n in ns:
        line = f"| {n} |"
        for m in LATERAL:
            run, _, cpu = lateral(groups(n, duration), m, "auto")
            us = cpu / n / duration * 1e6
            costs[m].append(us)
            ex = "—"
            if n <= exact_max_n:
                _, _, ecpu = lateral(groups(n, exact_duration), m, "exact")
                ex = f"{ecpu / n / exact_duration * 1e6:.2f}"
            line += (f" {run.stats['coupling']} | {us:.2f} | {run.stats['footsteps']} "
                     f"| {ex} |")
        if n <= crossing_max_n:
            crun, _, ccpu = lateral(crossers(n, crossing_duration), "hof", "auto")
            on = np.isfinite(crun.body[:, :, 0])  # a crosser is NaN off the span
            walker_time = float(on.sum()) * crossing_duration / max(crun.t.size - 1, 1)
            c_us = ccpu / walker_time * 1e6
            costs["crossing"].append(c_us)
            line += f" {crun.stats['coupling']} | {c_us:.2f} |"
        else:
            line += " — | — |"
        print(line, flush=True)
    print("\nmax / min cost per walker per time unit: " + ", ".join(
        f"{m} {max(v) / min(v):.2f}" for m, v in costs.items()))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter runs")
    ap.add_argument("--only", default="bridge,span",
                    help="comma-separated: bridge (individual walkers and groups on the "
                         "bridge), span (crowds on the north span), lateral (the lateral "
                         "walker models)")
    args = ap.parse_args()
    only = set(args.only.split(","))
    if "bridge" in only:
        if args.quick:
            table([40, 400, 2000], 25.0, 10.0, 400)
            target(2000, 100.0, 1.0)
        else:
            table([40, 100, 200, 400, 1000, 2000], 100.0, 25.0, 2000)
            target(2000, 1500.0, 1.0)
    if "span" in only:
        if args.quick:
            table_span([40, 400, 2000], 25.0, 10.0, 400)
            target_span(2000, 100.0, 1.0)
        else:
            table_span([40, 100, 200, 400, 1000, 2000], 300.0, 25.0, 400)
            target_span(2000, 1500.0, 1.0)
    if "lateral" in only:
        if args.quick:
            table_lateral([40, 400, 2000], 10.0, 2.0, 2000, 100.0, 400)
        else:
            table_lateral([40, 100, 200, 400, 1000, 2000], 50.0, 5.0, 2000, 400.0, 1000)


if __name__ == "__main__":
    main()

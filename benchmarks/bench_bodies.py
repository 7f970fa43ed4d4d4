"""Cost of every body model against the point mass on the MuJoCo engine, per walker per time unit.

    python benchmarks/bench_bodies.py [--bodies point-mass legs pelvis jointed]
                                      [--groups 1 8 32] [--duration 20] [--walkers 20]
                                      [--repeats 2]

P groups: each run is P groups on the Millennium deck (N = 4 P pedestrians, so the deck stays
nearly still and no biped falls), h = 0.01, the engine's own loop (compiled where no per-step
hook is set), warm (one short run of each body first, for numba's and MuJoCo's start-up).

Individual walkers: ``--walkers`` walkers on the deck from t = 0 (``walkers.individual``, with
no spread of frequency or speed, so that the run's start finds one nominal gait, not one per
walker by shooting), each its own biped; the cost of the walking alone,
without building and loading the crowd: the time of a run of ``duration + 2`` time units less
that of a run of 2, over the walkers and ``duration``.

The time is this process's CPU time (``time.process_time``, so other work on a shared machine
does not count), the best of ``repeats`` runs. Prints two markdown tables (benchmarks/README.md):
milliseconds per walker per time unit, and each body's ratio to the point mass in the same run.
"""

from __future__ import annotations

import argparse
import time

from mjbridge.mujoco.engine import simulate
from mjbridge.mujoco.individual import simulate_individual
from mjbridge.params import CrowdParams, RunParams, Scenario, SurfaceParams, WalkerParams

SHORT = 2.0  # the individual run whose time is taken off (start-up) [time units]


def scenario(body: str, groups: int, duration: float) -> Scenario:
    return Scenario(surface=SurfaceParams(kind="bridge"),
                    crowd=CrowdParams(pedestrians=4.0 * groups, groups=groups),
                    run=RunParams(duration=duration, timestep=0.01, engine="mujoco", body=body))


def walkers(body: str, n: int, duration: float) -> Scenario:
    return Scenario(surface=SurfaceParams(kind="bridge"),
                    crowd=CrowdParams(pedestrians=float(n)),
                    walkers=WalkerParams(individual=True, frequency_sd=0.0, speed_sd=0.0),
                    run=RunParams(duration=duration, timestep=0.01, engine="mujoco", body=body))


def seconds(run, sc: Scenario, repeats: int) -> float:
    """Best CPU seconds of ``repeats`` runs of ``sc`` by ``run`` (raises if a biped falls)."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.process_time()
        res = run(sc)
        best = min(best, time.process_time() - t0)
        if res.falls:
            raise SystemExit(f"{sc.run.body}, {sc.crowd}: a biped fell")
    return best


def _row(label: str, ms: list[float]) -> str:
    cells = [f"{ms[0]:.2f}"] + [f"{v:.2f} ({v / ms[0]:.1f}×)" for v in ms[1:]]
    return f"| {label} | " + " | ".join(cells) + " |"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bodies", nargs="+", default=["point-mass", "legs", "pelvis", "jointed"])
    ap.add_argument("--groups", type=int, nargs="*", default=[1, 8, 32])
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--walkers", type=int, default=20, help="individual walkers (0: none)")
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()
    bodies = args.bodies
    for body in bodies:  # warm-up
        simulate(scenario(body, 1, 2.0))
        if args.walkers:
            simulate_individual(walkers(body, 2, 1.0))
    head = "| " + " | ".join(f"`{b}` [ms]" for b in bodies) + " |"
    rule = "|---:|" + "---:|" * len(bodies)
    if args.groups:
        print("| P " + head)
        print(rule)
        for p in args.groups:
            ms = [1e3 * seconds(simulate, scenario(b, p, args.duration), args.repeats)
                  / (p * args.duration) for b in bodies]
            print(_row(str(p), ms), flush=True)
    if args.walkers:
        n, dur = args.walkers, args.duration
        print()
        print("| individual walkers " + head)
        print(rule)
        ms = []
        for b in bodies:
            long = seconds(simulate_individual, walkers(b, n, dur + SHORT), args.repeats)
            short = seconds(simulate_individual, walkers(b, n, SHORT), args.repeats)
            ms.append(1e3 * (long - short) / (n * dur))
        print(_row(str(n), ms), flush=True)


if __name__ == "__main__":
    main()

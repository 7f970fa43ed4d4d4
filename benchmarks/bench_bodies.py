"""Cost of a body model against the point mass on the MuJoCo engine, per walker per time unit.

    python benchmarks/bench_bodies.py [--body jointed] [--groups 1 8 32] [--duration 20]
                                      [--repeats 2]

Each run is P groups on the Millennium deck (N = 4 P pedestrians, so the deck stays nearly
still and no biped falls), h = 0.01, the engine's compiled loop, warm (one short run of each
body first, for numba's and MuJoCo's start-up). The time is this process's CPU time
(``time.process_time``, so other work on a shared machine does not count), the best of
``repeats`` runs, divided by P and the duration. Prints a markdown table (benchmarks/README.md).
"""

from __future__ import annotations

import argparse
import time

from mjbridge.mujoco.engine import simulate
from mjbridge.params import CrowdParams, RunParams, Scenario, SurfaceParams


def scenario(body: str, groups: int, duration: float) -> Scenario:
    return Scenario(surface=SurfaceParams(kind="bridge"),
                    crowd=CrowdParams(pedestrians=4.0 * groups, groups=groups),
                    run=RunParams(duration=duration, timestep=0.01, engine="mujoco", body=body))


def seconds(sc: Scenario, repeats: int) -> float:
    """Best CPU seconds of ``repeats`` runs of ``sc`` (raises if a biped falls)."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.process_time()
        res = simulate(sc)
        best = min(best, time.process_time() - t0)
        if res.falls:
            raise SystemExit(f"{sc.run.body}, P = {sc.crowd.groups}: a biped fell")
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--body", default="jointed")
    ap.add_argument("--groups", type=int, nargs="+", default=[1, 8, 32])
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()
    bodies = ("point-mass", args.body)
    for body in bodies:  # warm-up
        simulate(scenario(body, 1, 2.0))
    print(f"| P | `point-mass` [ms] | `{args.body}` [ms] | ratio |")
    print("|---:|---:|---:|---:|")
    for p in args.groups:
        ms = [1e3 * seconds(scenario(b, p, args.duration), args.repeats) / (p * args.duration)
              for b in bodies]
        print(f"| {p} | {ms[0]:.2f} | {ms[1]:.2f} | {ms[1] / ms[0]:.1f} |", flush=True)


if __name__ == "__main__":
    main()

"""The jointed body's joint-work metabolic cost on rigid ground (the table in models/README.md).

    python scripts/jointed_cost.py [--duration 30] [--window 20] [--sample 0.01]

One walker of the ``jointed`` body on rigid ground (paper preset, its own gains, h = 0.01, the
MuJoCo engine) for ``duration`` time units, sampled every ``sample``; over the last ``window``:
:func:`mjbridge.analysis.metabolic.joint_work_cost` (each joint's positive and negative work
charged with Margaria's efficiencies, the resting rate, the push-off and heel-strike impulses)
beside the paper's model (:func:`mjbridge.analysis.metabolic.mean_cost`, whose leg-force law is
the point mass's, so it is taken on the point mass's run of the same scenario), and each
joint's positive and negative work per unit distance. Prints markdown tables.
"""

from __future__ import annotations

import argparse

from mjbridge.analysis import metabolic
from mjbridge.engines import simulate
from mjbridge.params import CrowdParams, RunParams, Scenario, SurfaceParams


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--window", type=float, default=20.0)
    ap.add_argument("--sample", type=float, default=0.01)
    args = ap.parse_args()
    sc = Scenario(surface=SurfaceParams(kind="ground"), crowd=CrowdParams(pedestrians=1.0),
                  run=RunParams(duration=args.duration, timestep=0.01, engine="mujoco",
                                body="jointed", sample_interval=args.sample))
    res = simulate(sc)
    point = simulate(sc.with_updates({"run.body": "point-mass"}))
    if res.falls or point.falls:
        raise SystemExit(f"a walker fell: {res.falls or point.falls}")
    cost = metabolic.joint_work_cost(res, window=args.window)
    paper = metabolic.mean_cost(point, window=args.window)
    print("| cost per unit distance (m g l0 per l0) | `jointed` |")
    print("|---|---:|")
    print(f"| joint work (hip abduction, hip flexion, knee of both legs) | {cost['joints']:.3f} |")
    print(f"| resting rate | {cost['rest']:.3f} |")
    print(f"| push-off and heel-strike impulses | {cost['impulses']:.3f} |")
    print(f"| total, joint-work estimate | {cost['total']:.3f} |")
    print(f"| the paper's model (`metabolic.mean_cost`), the point mass's same run | {paper:.3f} |")
    print()
    print("| joint | positive work per unit distance | negative |")
    print("|---|---:|---:|")
    for name, pos, neg in zip(cost["names"], cost["positive"], cost["negative"], strict=True):
        if pos or neg:
            print(f"| {name} | {pos:.4f} | {neg:.4f} |")


if __name__ == "__main__":
    main()

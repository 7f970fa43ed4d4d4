"""Checks of the MuJoCo body models behind figures quoted in models/README.md and the tests.

Usage::

    python scripts/check_bodies.py restart   # restarted vs continued section maps against h
    python scripts/check_bodies.py falls [--trunk-omega W]   # the pelvis at N = 350, 400
    python scripts/check_bodies.py speed     # CPU time of 400 time units on rigid ground

``restart``: the stride map (two steps, run on) against the step map applied twice (restarted at
the intermediate section, where the state is rebuilt from the section coordinates), at the
nominal gait's fixed point, for the point mass and the pelvis at h = 0.01, 0.005, 0.0025; how
much that difference changes per unit of the state (in a random direction), and the largest
entry of the stride map's Jacobian minus the step map's squared (central differences).
``falls``: the pelvis crowd (P = 4, seeds 1-3, 300 time units) at N = 350 and 400: fall time,
the fallen biped's last step widths and its drift off its walking line, the trunk's largest
tilt. ``speed``: best of 3 CPU times per body model (P = 1, paper preset).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from mjbridge.analysis.floquet import SectionMap, fixed_point
from mjbridge.engines import simulate
from mjbridge.mujoco import bodies
from mjbridge.params import CrowdParams, RunParams, Scenario, SurfaceParams


def restart() -> None:
    print("| body | h | max abs(stride - step o step) at s* | its change per unit of s "
          "| max abs(J_stride - J_step^2) |")
    print("|---|---:|---:|---:|---:|")
    rng = np.random.default_rng(0)
    for body in ("point-mass", "pelvis"):
        for h in (0.01, 0.005, 0.0025):
            sc = Scenario(surface=SurfaceParams(kind="ground"),
                          run=RunParams(timestep=h, engine="mujoco", body=body))
            step, stride = SectionMap(sc, 1), SectionMap(sc, 2)
            s, _ = fixed_point(step)
            gap0 = stride(s) - step(step(s))
            ds = 1e-3 * rng.standard_normal(s.size)
            gap1 = stride(s + ds) - step(step(s + ds))
            slope = np.abs(gap1 - gap0).max() / np.abs(ds).max()
            js, jt = step.jacobian(s), stride.jacobian(s)
            print(f"| {body} | {h:g} | {np.abs(gap0).max():.2e} | {slope:.1e} "
                  f"| {np.abs(jt - js @ js).max():.1e} |")


def falls(trunk_omega: float | None) -> None:
    if trunk_omega is not None:
        from mjbridge.mujoco import body_pelvis

        body_pelvis.TRUNK_OMEGA = trunk_omega  # read when a crowd is built
    print("| N | seed | fall | last step widths [l0] | drift off the line [l0] "
          "| trunk max [rad] |")
    print("|---:|---:|---|---|---:|---:|")
    for n in (350.0, 400.0):
        for seed in (1, 2, 3):
            sc = Scenario(surface=SurfaceParams(kind="bridge"),
                          crowd=CrowdParams(pedestrians=n, groups=4, seed=seed),
                          run=RunParams(duration=300.0, engine="mujoco", body="pelvis"))
            r = simulate(sc)
            j = r.falls[0].biped if r.falls else 0
            rows = r.steps_of(j)
            widths = np.abs(np.diff(rows[-5:, 2]))
            drift = np.abs(rows[-2:, 2] - r.line_x[j]).max()
            fall = f"t = {r.falls[0].time:.1f}, {r.falls[0].reason}" if r.falls else "none"
            print(f"| {n:g} | {seed} | {fall} | {', '.join(f'{w:.2f}' for w in widths)} | "
                  f"{drift:.2f} | {r.stats['trunk_angle_max']:.3f} |")


def speed() -> None:
    print("| body | CPU of 400 time units, rigid ground, P = 1 [s] | footsteps |")
    print("|---|---:|---:|")
    for body in bodies.names():
        sc = Scenario(surface=SurfaceParams(kind="ground"),
                      crowd=CrowdParams(pedestrians=1.0, groups=1, seed=1),
                      run=RunParams(duration=400.0, engine="mujoco", body=body))
        simulate(sc.with_updates({"run.duration": 5.0}))  # compile, find the gait
        best = np.inf
        for _ in range(3):
            t = time.process_time()
            r = simulate(sc)
            best = min(best, time.process_time() - t)
        print(f"| {body} | {best:.2f} | {r.footsteps.shape[0]} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("check", choices=("restart", "falls", "speed"))
    ap.add_argument("--trunk-omega", type=float, help="pelvis trunk servo frequency (falls)")
    args = ap.parse_args()
    if args.check == "restart":
        restart()
    elif args.check == "falls":
        falls(args.trunk_omega)
    else:
        speed()


if __name__ == "__main__":
    main()

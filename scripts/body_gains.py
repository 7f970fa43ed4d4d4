"""The body gain rule's measurements (``mjbridge.mujoco.bodies.GAIN_RULE``).

Usage::

    python scripts/body_gains.py [--body B ...] [--k2 K ...] [--k3 K3]
    python scripts/body_gains.py --lateral [--body jointed] [--k3 2.0 2.1 ...]

For each body model: the largest Floquet multiplier of its rigid-ground step map (paper preset,
h = 0.01, MuJoCo engine, ``floquet(..., map="step")``) against the lateral position gain k2, the
velocity gain k3 the paper's 2 (or ``--k3``), the fore-aft gains the paper's. The gains are
given to the map as the scenario's, with the body's own ``k2_factor`` and ``k3_factor`` divided
out, so each row is the map at that k2 and k3 exactly. The rule keeps the paper's gains where
their largest multiplier is at most the point mass's + 0.02, else moves k2 to the row with the
smallest largest multiplier, and where no k2 gives the margin raises k3 as well (below); the
body declares the ratios (``k2_factor``, ``k3_factor``).

``--lateral`` searches k2 and k3 together. The step map's Jacobian at its fixed point is affine
in the lateral gains to first order (the plan ``base + k2 x_err + k3 xd_err`` is linear in the
errors, which vanish on the orbit; the fixed point itself moves with the gains by 1e-3 l0 here,
so the model is checked against direct maps), so three maps (at the body's gains, k2 + 0.5,
k3 + 0.5) give J(k2, k3) on a grid: for each k3 the k2 (0.05 grid) with the smallest largest
multiplier, and the direct map at each such pair with k3 up to the first that reaches the point
mass's margin.

Measured (2026-12, the default rows):

| k2 | point-mass | legs | pelvis |
|---:|---:|---:|---:|
| 1.50 | 0.894 | | 0.726 |
| 1.65 | | | 0.572 |
| 1.75 | 0.667 | | 0.593 |
| 1.80 | | | 0.661 |
| 1.875 | | | 0.715 |
| 2.00 | 0.681 | 0.696 | 0.769 |
| 2.25 | 0.792 | | |
| 2.50 | 0.841 | | |

``jointed`` (``--lateral``): no k2 with k3 = 2 gives the margin (1.0171 at k2 = 1.2, 1.0647 at
1.7, 1.0767 at 2); the most stable k2 per k3 (affine model; direct map in brackets):

| k3 | most stable k2 (0.05 grid) | largest abs(mu), affine model | direct map |
|---:|---:|---:|---:|
| 2.0 | 1.3 | 0.948 | |
| 2.05 | 1.55 | 0.777 | |
| 2.1 | 1.7 | 0.706 | 0.7062 |
| 2.15 | 1.8 | 0.590 | |
| 2.2 | 1.9 | 0.567 | |
| 2.35 | 2.1 | 0.382 (the grid's minimum) | |
| 2.5 | 2.2 | 0.386 | 0.3865 |
"""

from __future__ import annotations

import argparse

import numpy as np

from mjbridge.analysis.floquet import floquet
from mjbridge.mujoco import bodies
from mjbridge.params import Gains, RunParams, Scenario, SurfaceParams

PAPER_K3 = 2.0  # the paper's lateral velocity gain (Gains().k3)
MARGIN = 0.681 + 0.02  # the point mass's largest multiplier and the rule's tolerance


def step_map(body: str, k2: float, k3: float = PAPER_K3):
    """The rigid-ground step map's Floquet result of ``body`` walking with lateral gains
    ``k2``, ``k3`` exactly (the body's factors divided out)."""
    b = bodies.get(body)
    sc = Scenario(surface=SurfaceParams(kind="ground"), run=RunParams(engine="mujoco", body=body),
                  gains=Gains(k2=k2 / b.k2_factor, k3=k3 / b.k3_factor))
    return floquet(sc, map="step")


def largest(body: str, k2: float, k3: float = PAPER_K3) -> float:
    """Largest |mu| of ``body``'s rigid-ground step map walking with gains ``k2``, ``k3``."""
    return step_map(body, k2, k3).max_abs


def lateral(body: str, k3s: list[float]) -> None:
    """The (k2, k3) search of the rule (see the module docstring)."""
    g = bodies.get(body).gains(Gains())
    k2_0, k3_0 = g.k2, g.k3
    j0 = step_map(body, k2_0, k3_0).jacobian
    m2 = (step_map(body, k2_0 + 0.5, k3_0).jacobian - j0) / 0.5
    m3 = (step_map(body, k2_0, k3_0 + 0.5).jacobian - j0) / 0.5

    def model(k2, k3):
        return float(np.abs(np.linalg.eigvals(j0 + (k2 - k2_0) * m2
                                              + (k3 - k3_0) * m3)).max())

    print("| k3 | most stable k2 (0.05 grid) | largest abs(mu), affine model | direct map |")
    print("|---:|---:|---:|---:|")
    for k3 in k3s:
        mu, k2 = min((model(k2, k3), round(k2, 2)) for k2 in np.arange(0.5, 4.0, 0.05))
        direct = largest(body, k2, k3)
        print(f"| {k3:g} | {k2:g} | {mu:.4f} | {direct:.4f} |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--body", nargs="+", default=None)
    ap.add_argument("--k2", type=float, nargs="+", default=[1.5, 1.65, 1.75, 1.8, 2.0, 2.25])
    ap.add_argument("--k3", type=float, nargs="+", default=None)
    ap.add_argument("--lateral", action="store_true", help="search k2 and k3 together")
    args = ap.parse_args()
    if args.lateral:
        for body in args.body or ["jointed"]:
            lateral(body, args.k3 or [2.0, 2.05, 2.1, 2.15, 2.2])
        return
    k3 = (args.k3 or [PAPER_K3])[0]
    print("| body | k2 | k3 | largest abs(mu), rigid-ground step map |")
    print("|---|---:|---:|---:|")
    for body in args.body or list(bodies.names()):
        for k2 in args.k2:
            print(f"| {body} | {k2:g} | {k3:g} | {largest(body, k2, k3):.4f} |", flush=True)


if __name__ == "__main__":
    main()

"""Where the ``jointed`` body's unstable step-map multiplier lives, and what causes it.

Usage::

    python scripts/jointed_unstable_mode.py [--k2 1.2] [--k3 2] [--fractions 1 0.5 0.1] [--quick]

Rigid ground, paper preset, h = 0.01, MuJoCo engine, ``floquet(..., map="step")`` with the
lateral gains k2 and k3 given exactly (the body's ``k2_factor`` and ``k3_factor`` divided out,
as ``scripts/body_gains.py``; the defaults are the former k2 = 1.2 with the paper's k3 = 2,
where the map is unstable). It prints

1. the eigenvector of the largest multiplier over the map's 15 coordinates (lateral centre of
   mass ``x_rel``, ``xdot``; forward ``ydot``; trunk rotation vector and angular velocity; the
   swing leg's servo errors), scaled to 1 at its largest entry;
2. the multipliers of the map's lateral block alone (``x_rel``, ``xdot``, every other
   coordinate held), which say whether the template's lateral mode carries the instability;
3. the map's ``xdot`` column in the lateral block (what a unit lateral velocity error at
   mid-stance leaves at the next mid-stance, world frame) for the jointed body, the ``pelvis``
   model and the point mass at the same k2;
4. the largest multiplier with every thigh and shank at a fraction of its mass, the mass
   removed lumped at its hip (``body_jointed.light_legs``), at k2 and at the pelvis's 1.7.

The step map of a swaying body is mirrored (x -> -x each step), so its lateral entries are
shown with the mirror's sign undone (world frame).
"""

from __future__ import annotations

import argparse

import numpy as np

from mjbridge.analysis.floquet import floquet
from mjbridge.errors import MjbridgeError
from mjbridge.mujoco import bodies, body_jointed
from mjbridge.params import Gains, RunParams, Scenario, SurfaceParams


def step_map(body: str, k2: float, k3: float = 2.0):
    """The rigid-ground step map's Floquet result of ``body`` walking with lateral gains ``k2``
    and ``k3``."""
    b = bodies.get(body)
    sc = Scenario(surface=SurfaceParams(kind="ground"), run=RunParams(engine="mujoco", body=body),
                  gains=Gains(k2=k2 / b.k2_factor, k3=k3 / b.k3_factor))
    return floquet(sc, map="step")


def world_lateral(body: str, jac: np.ndarray) -> np.ndarray:
    """The lateral block (x_rel, xdot) of a step map's Jacobian in the world frame."""
    return (-1.0 if bodies.get(body).sways else 1.0) * jac[:2, :2]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--k2", type=float, default=1.2)
    ap.add_argument("--k3", type=float, default=2.0)
    ap.add_argument("--fractions", type=float, nargs="+", default=[1.0, 0.5, 0.1])
    ap.add_argument("--quick", action="store_true", help="items 1-3 only")
    args = ap.parse_args()

    r = step_map("jointed", args.k2, args.k3)
    w, v = np.linalg.eig(r.jacobian)
    i = int(np.argmax(np.abs(w)))
    vec = v[:, i] / v[np.argmax(np.abs(v[:, i])), i]
    print(f"jointed, k2 = {args.k2:g}: largest multiplier {w[i]:.4f} (|mu| = {abs(w[i]):.4f}), "
          f"residual {r.residual:.1e}\n")
    print("| coordinate | eigenvector (re, im) |\n|---|---|")
    for name, c in zip(r.coordinates, vec, strict=True):
        print(f"| {name} | {c.real:+.4f} {c.imag:+.4f} |")
    lat = np.linalg.eigvals(r.jacobian[:2, :2])
    print(f"\nlateral block alone: multipliers {', '.join(f'{m:.4f}' for m in lat)} "
          f"(|mu| = {np.abs(lat).max():.4f}); the full map's {r.max_abs:.4f}\n")
    print("| body | xdot column of the lateral block (x_rel', xdot' per unit xdot) |")
    print("|---|---|")
    print(f"| jointed | {world_lateral('jointed', r.jacobian)[0, 1]:+.4f}, "
          f"{world_lateral('jointed', r.jacobian)[1, 1]:+.4f} |")
    for body in ("pelvis", "point-mass"):
        rb = step_map(body, args.k2, args.k3)
        col = world_lateral(body, rb.jacobian)[:, 1]
        print(f"| {body} (largest abs(mu) {rb.max_abs:.4f}) | {col[0]:+.4f}, {col[1]:+.4f} |")
    if args.quick:
        return
    print("\n| legs' mass fraction | largest abs(mu), k2 = "
          f"{args.k2:g} | largest abs(mu), k2 = 1.7 |\n|---:|---:|---:|")
    for frac in args.fractions:
        name = "jointed" if frac == 1.0 else body_jointed.light_legs(frac).name
        row = []
        for k2 in (args.k2, 1.7):
            try:
                row.append(f"{step_map(name, k2, args.k3).max_abs:.4f}")
            except MjbridgeError as exc:  # a fall or no fixed point: say which
                row.append(f"({exc})")
        print(f"| {frac:g} | {row[0]} | {row[1]} |", flush=True)


if __name__ == "__main__":
    main()

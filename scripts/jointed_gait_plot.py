"""The ``jointed`` body's gait: joint angles, torques and power over one stride.

Usage::

    python scripts/jointed_gait_plot.py [--out docs/images/jointed_gait.png] [--no-deck]

Simulates the body (MuJoCo engine, paper preset, h = 0.01, samples every 0.01) on rigid ground
for 20 time units, one biped, and on the Millennium deck with N = 400 in P = 4 groups, and
draws the right leg's hip abduction, hip flexion and knee angle, their torques (the result's
``joint_force``, per unit mass) and mechanical power over one stride, heel strike to heel
strike of the right foot, against the fraction of the stride. Rigid ground: the stride from the
third right heel strike. The deck: the last whole stride of group 0 before the run ended (a
fall or its 300 time units), labelled with its time; the plot says how the run ended. Every
number comes from the saved result's arrays.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib
import numpy as np

from mjbridge.mujoco.engine import simulate
from mjbridge.params import CrowdParams, RunParams, Scenario, SurfaceParams

JOINTS = ("hip_r_abd", "hip_r_flex", "knee_r")
TITLES = ("hip abduction", "hip flexion", "knee")


def run(kind: str, n: float, groups: int, duration: float):
    return simulate(Scenario(surface=SurfaceParams(kind=kind),
                             crowd=CrowdParams(pedestrians=n, groups=groups),
                             run=RunParams(duration=duration, timestep=0.01, sample_interval=0.01,
                                           engine="mujoco", body="jointed")))


def right_strikes(res, biped: int = 0) -> np.ndarray:
    """Times of biped's right-foot heel strikes (the foot on the +x side of its line)."""
    steps = res.steps_of(biped)
    right = steps[:, 2] > np.median(steps[:, 2])
    return steps[right, 0]


def stride(res, t0: float, t1: float, biped: int = 0) -> dict:
    """The right leg's angles [deg], torques and power over (t0, t1) against the fraction."""
    sel = (res.t >= t0) & (res.t <= t1)
    pos, vel = res.joint_names
    out = {"phase": (res.t[sel] - t0) / (t1 - t0)}
    for j in JOINTS:
        q = res.joint_pos[sel, biped, pos.index(j)]
        f = res.joint_force[sel, biped, vel.index(j)]
        w = res.joint_vel[sel, biped, vel.index(j)]
        out[j] = (np.degrees(q), f, f * w)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("docs/images/jointed_gait.png"))
    ap.add_argument("--no-deck", action="store_true", help="rigid ground only")
    args = ap.parse_args()
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ground = run("ground", 1.0, 1, 20.0)
    hs = right_strikes(ground)
    curves = [("rigid ground", stride(ground, hs[2], hs[3]), "k", "-")]
    deck_note = ""
    if not args.no_deck:
        deck = run("bridge", 400.0, 4, 300.0)
        hs = right_strikes(deck)
        end = deck.falls[0].time if deck.falls else deck.end_time
        whole = hs[hs < end]
        if len(whole) >= 2:
            t0, t1 = whole[-2], whole[-1]
            curves.append((f"Millennium deck, N = 400, t = {t0:.1f}-{t1:.1f}",
                           stride(deck, t0, t1), "tab:red", "--"))
        deck_note = (f"deck run: group {deck.falls[0].biped} fell at t = {end:.1f}"
                     if deck.falls else "deck run: no fall in 300 time units")
    fig, axes = plt.subplots(3, 3, figsize=(10.5, 7.5), dpi=100, sharex=True)
    for col, (joint, title) in enumerate(zip(JOINTS, TITLES, strict=True)):
        for label, c, color, style in curves:
            angle, torque, power = c[joint]
            axes[0, col].plot(c["phase"], angle, style, color=color, label=label)
            axes[1, col].plot(c["phase"], torque, style, color=color)
            axes[2, col].plot(c["phase"], power, style, color=color)
        axes[0, col].set_title(f"right {title}")
        axes[2, col].set_xlabel("fraction of the stride")
    axes[0, 0].set_ylabel("angle [deg]")
    axes[1, 0].set_ylabel("torque [m g l0 / m]")
    axes[2, 0].set_ylabel("power [g l0 / time unit]")
    axes[0, 0].legend(fontsize=8, loc="best")
    fig.suptitle("jointed body, right leg from its heel strike to the next (stance, then swing)"
                 + (f"; {deck_note}" if deck_note else ""), fontsize=10)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

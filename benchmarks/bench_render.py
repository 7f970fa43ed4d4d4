"""Cost of a rendered frame of a crowd: a table for benchmarks/README.md.

    MUJOCO_GL=egl python benchmarks/bench_render.py            # 640x360 and 1280x720
    MUJOCO_GL=egl python benchmarks/bench_render.py --quick    # 640x360, fewer frames

Each row is one saved run drawn offscreen (:class:`mjbridge.render.Scene`, no shadows): N
individual walkers on the bridge from t = 0 (the crowd of ``bench_crowd.py``, 20 time units,
samples every 0.1), and a P-group crowd of N = 400 in P = 8 drawn as its 8 bipeds and as its 400
members in lanes (``members``). Times are ``time.perf_counter`` per frame, the mean over the
frames after one warm-up frame, split into the figures' geoms (Python: ``Scene._draw_figures``)
and the rest (posing, OpenGL drawing and reading the pixels back, the text overlay). The machine
may be shared: compare rows of one run.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_crowd import crowd  # noqa: E402

import mjbridge  # noqa: E402
from mjbridge.render import Scene  # noqa: E402


def frame_cost(result, width: int, height: int, frames: int, members: bool = False) -> dict:
    """Mean wall time per frame [ms] and the figures' share, over ``frames`` frames."""
    with Scene(result, width, height, members=members) as scene:
        spent = [0.0]
        if scene.drawn_figures:
            draw = scene._draw_figures

            def timed(pose):
                t0 = time.perf_counter()
                draw(pose)
                spent[0] += time.perf_counter() - t0

            scene._draw_figures = timed
        times = np.linspace(scene.replay.start + 1.0, scene.replay.end - 1.0, frames + 1)
        scene.render(float(times[0]))
        spent[0] = 0.0
        start = time.perf_counter()
        for t in times[1:]:
            scene.render(float(t))
        wall = (time.perf_counter() - start) / frames
        drawn = scene.figures(scene.replay.pose(float(times[-1]))).biped.size \
            if scene.drawn_figures else result.groups
    return {"drawn": drawn, "frame_ms": 1e3 * wall, "figures_ms": 1e3 * spent[0] / frames}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="640x360 only, 5 frames a row")
    args = ap.parse_args()
    frames = 5 if args.quick else 20
    sizes = [(640, 360)] if args.quick else [(640, 360), (1280, 720)]
    runs = [(f"{n} individual walkers", mjbridge.simulate(crowd(n, 20.0, 0.1)), False)
            for n in (40, 400, 2000)]
    groups = mjbridge.simulate(mjbridge.Scenario().with_updates(
        {"crowd.pedestrians": 400, "crowd.groups": 8, "run.duration": 20.0}))
    runs += [("N = 400 as P = 8 bipeds", groups, False),
             ("N = 400 as P = 8, --members", groups, True)]
    print("| crowd | drawn | size | ms per frame | of which figures' geoms [ms] |")
    print("|---|---:|---|---:|---:|")
    for width, height in sizes:
        for label, result, members in runs:
            c = frame_cost(result, width, height, frames, members)
            print(f"| {label} | {c['drawn']} | {width}x{height} | {c['frame_ms']:.0f} | "
                  f"{c['figures_ms']:.0f} |", flush=True)


if __name__ == "__main__":
    main()

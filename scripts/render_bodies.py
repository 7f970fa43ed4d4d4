"""Videos of every MuJoCo body model walking on the bridge (``docs/bodies/``).

Each model is simulated once (N = 300 pedestrians as P = 4 bipeds, 200 time units, paper preset,
seed 1), the run is saved as ``<body>.npz`` and the video is made from the saved run: the stretch
180-190 time units, bridge motion exaggerated 5x, 640 x 360 at 30 frames per second (10 s of
video, 3.2 s of walking). ``--still PATH`` also draws one frame of a single body's saved run at
the stretch's middle (960 x 540, the same exaggeration), as the docs show for ``jointed``.

Usage::

    python scripts/render_bodies.py [--out docs/bodies] [--bodies point-mass legs pelvis]
    python scripts/render_bodies.py --bodies jointed --still docs/images/jointed_deck.png
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from mjbridge.engines import simulate  # noqa: E402
from mjbridge.mujoco import bodies  # noqa: E402
from mjbridge.params import CrowdParams, RunParams, Scenario, SurfaceParams  # noqa: E402
from mjbridge.render import render_frame, render_video  # noqa: E402
from mjbridge.result import Result  # noqa: E402

PEDESTRIANS = 300.0
GROUPS = 4
DURATION = 200.0  # [time units]
WINDOW = (180.0, 190.0)  # rendered stretch [time units]
EXAGGERATE = 5.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/bodies", help="output folder")
    ap.add_argument("--bodies", nargs="*", default=list(bodies.names()))
    ap.add_argument("--still", type=Path, help="also a still of the one body's run (PNG)")
    args = ap.parse_args()
    if args.still is not None and len(args.bodies) != 1:
        ap.error("--still draws one body's run: name one with --bodies")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for body in args.bodies:
        sc = Scenario(surface=SurfaceParams(kind="bridge"),
                      crowd=CrowdParams(pedestrians=PEDESTRIANS, groups=GROUPS, seed=1),
                      run=RunParams(duration=DURATION, engine="mujoco", body=body))
        data = out / f"{body}.npz"
        t0 = time.perf_counter()
        simulate(sc).save(data)
        t1 = time.perf_counter()
        video = render_video(Result.load(data), out / f"{body}.mp4", width=640, height=360,
                             start=WINDOW[0], end=WINDOW[1], exaggerate=EXAGGERATE,
                             progress=False)
        t2 = time.perf_counter()
        print(f"{body}: simulated {DURATION:g} time units in {t1 - t0:.1f} s, rendered "
              f"{video.frames} frames in {t2 - t1:.1f} s -> {out / (body + '.mp4')}")
        if args.still is not None:
            render_frame(Result.load(data), 0.5 * (WINDOW[0] + WINDOW[1]), args.still,
                         width=960, height=540, exaggerate=EXAGGERATE)
            print(f"{body}: still at t = {0.5 * (WINDOW[0] + WINDOW[1]):g} -> {args.still}")


if __name__ == "__main__":
    main()

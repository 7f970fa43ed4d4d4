"""Recompute some bodies' rows of a saved ``mjbridge reproduce bodies`` table, after a body changed.

    python scripts/body_rows.py jointed [--out docs/reproduction] [--report REPRODUCTION.md]
                                        [--jobs N] [--quick]

Runs :func:`mjbridge.experiments.paper.bodies` for the named bodies alone (their nominal gait,
rigid-ground multipliers, bridge runs and comparison row, with the settings of the saved table)
and puts them in place of those bodies' entries in ``OUT/bodies.json``, which is written whole;
every other row, the anchors and the walker model's row stay as they were. The figures are drawn
again from the saved file and the report's bodies rows and section rewritten from it
(:func:`mjbridge.experiments.report.update_bodies`). ``meta.rows_updated`` records which rows
were recomputed and how long each took.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from mjbridge.errors import MjbridgeError
from mjbridge.experiments import figures
from mjbridge.experiments.paper import Context, bodies
from mjbridge.experiments.report import update_bodies
from mjbridge.files import write_text

KEYS = ("headline", "models", "gaits", "comparison", "meta")


def _saved(path: Path, quick: bool) -> dict:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise MjbridgeError(f"{path}: not a saved bodies table ({exc})") from None
    if not isinstance(data, dict) or any(k not in data for k in KEYS) \
            or not isinstance(data["comparison"].get("rows"), dict):
        raise MjbridgeError(f"{path}: not a saved bodies table (wants {', '.join(KEYS)})")
    if bool(data["meta"].get("quick")) != quick:
        raise MjbridgeError(f"{path} was made {'with' if data['meta'].get('quick') else 'without'}"
                            " --quick: recompute its rows the same way")
    return data


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("names", nargs="+", help="body models to recompute")
    ap.add_argument("--out", type=Path, default=Path("docs/reproduction"))
    ap.add_argument("--report", type=Path, default=Path("REPRODUCTION.md"))
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    try:
        path = args.out / "bodies.json"
        data = _saved(path, args.quick)
        preset = data["meta"].get("preset", "paper")
        ctx = Context(quick=args.quick, jobs=args.jobs, cache_dir=None,
                      preset=preset)
        start = time.perf_counter()
        new = bodies(ctx, tuple(args.names))
        wall = time.perf_counter() - start
        for name in args.names:
            for key in ("headline", "models", "gaits"):
                data[key][name] = new[key][name]
            data["comparison"]["rows"][name] = new["comparison"]["rows"][name]
        data["meta"].setdefault("rows_updated", {}).update(
            {name: {"wall_seconds": wall, "with": list(args.names)} for name in args.names})
        write_text(path, json.dumps(data, indent=1))
        saved = json.loads(path.read_text(encoding="utf-8"))
        figures.PLOTTERS["bodies"](saved, args.out / "bodies.png")
        update_bodies(args.out, args.report)
    except MjbridgeError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps({name: data["comparison"]["rows"][name] for name in args.names},
                     indent=1, default=str)[:4000])
    return 0


if __name__ == "__main__":
    sys.exit(main())

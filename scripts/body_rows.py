"""Recompute some bodies' rows of a saved ``mjbridge reproduce bodies`` table, after a body changed.

    python scripts/body_rows.py jointed [--out docs/reproduction] [--report REPRODUCTION.md]
                                        [--jobs N] [--quick] [--columns C ...] [--store DIR]

Runs :func:`mjbridge.experiments.paper.bodies` for the named bodies alone (their nominal gait,
rigid-ground multipliers, bridge runs and comparison row, with the settings of the saved table)
and puts them in place of those bodies' entries in ``OUT/bodies.json``, which is written whole;
every other row, the anchors and the walker model's row stay as they were. The rows go into the
table as saved when the run ends (under a lock of ``OUT/bodies.json.lock``), so runs for other
rows at once keep each other's rows. The figures are drawn
again from the saved file and the report's bodies rows and section rewritten from it
(:func:`mjbridge.experiments.report.update_bodies`). ``meta.rows_updated`` records which rows
were recomputed and how long each took.

``--columns``: only those columns of the comparison table (``paper.BODY_COLUMNS``: damping,
"critical damping", "critical floquet", "critical simulation", ramp) are recomputed
(:func:`mjbridge.experiments.paper.body_table`) and put into the saved rows; the gait, the
bridge runs and the other columns stay as saved.

``--store``: the sweep store (default ``OUT/cache``, as ``mjbridge reproduce``'s): every finished
point is kept there, and a ramp point of the full table (Arup's schedule, hours for a body's
seed) saves its run's checkpoints in ``STORE/bodies-ramp/checkpoints/`` (every
``run.checkpoint_every`` s and when stopped by SIGINT/SIGTERM): rerun the same command after an
interruption and finished points are read back, an interrupted ramp resumed from its checkpoint.
"""

from __future__ import annotations

import argparse
import contextlib
import fcntl
import json
import sys
import time
from pathlib import Path

from mjbridge.errors import MjbridgeError
from mjbridge.experiments import figures
from mjbridge.experiments.paper import BODY_COLUMNS, Context, bodies, body_table
from mjbridge.experiments.report import update_bodies
from mjbridge.files import write_text

KEYS = ("headline", "models", "gaits", "comparison", "meta")
# A row's entries that say what it is, not what a column measured.
ROW_IDENTITY = ("engine", "walker", "body", "damping_method")


def _has_rows(data: dict, names: list[str]) -> None:
    missing = [n for n in names if n not in data["comparison"]["rows"]]
    if missing:
        raise MjbridgeError(f"no saved row for {', '.join(missing)}: recompute whole rows")


def _put_columns(data: dict, names: list[str], new: dict) -> None:
    """Put the recomputed columns ``new`` (rows by name) of ``names`` into the saved table."""
    _has_rows(data, names)
    rows = data["comparison"]["rows"]
    for name in names:
        for key, value in new[name].items():
            if key == "critical":
                rows[name].setdefault("critical", {}).update(value)
            elif key not in ROW_IDENTITY:
                rows[name][key] = value


def _put_rows(data: dict, names: list[str], new: dict) -> None:
    """Put whole recomputed rows (``bodies``' result ``new``) of ``names`` into the table."""
    for name in names:
        for key in ("headline", "models", "gaits"):
            data[key][name] = new[key][name]
        data["comparison"]["rows"][name] = new["comparison"]["rows"][name]


@contextlib.contextmanager
def _locked(path: Path):
    """An exclusive lock of ``path``'s lock file (POSIX flock): runs for other rows at once
    (each takes hours) put their rows into the table one after the other."""
    with open(path.with_name(path.name + ".lock"), "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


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
    ap.add_argument("--columns", nargs="+", choices=BODY_COLUMNS,
                    help="recompute only these columns of the rows")
    ap.add_argument("--store", type=Path, default=None,
                    help="sweep store (default OUT/cache): finished points and ramp checkpoints")
    args = ap.parse_args(argv)
    try:
        path = args.out / "bodies.json"
        data = _saved(path, args.quick)
        preset = data["meta"].get("preset", "paper")
        store = args.store if args.store is not None else args.out / "cache"
        ctx = Context(quick=args.quick, jobs=args.jobs, cache_dir=store, preset=preset)
        start = time.perf_counter()
        if args.columns:
            _has_rows(data, args.names)
            new = body_table(ctx, tuple(args.names), columns=tuple(args.columns))["rows"]
        else:
            new = bodies(ctx, tuple(args.names))
        wall = time.perf_counter() - start
        with _locked(path):
            # the table as saved now, not as read at the start: another run may have put its
            # rows in meanwhile
            data = _saved(path, args.quick)
            (_put_columns if args.columns else _put_rows)(data, args.names, new)
            data["meta"].setdefault("rows_updated", {}).update(
                {name: {"wall_seconds": wall, "with": list(args.names),
                        "columns": list(args.columns or BODY_COLUMNS)} for name in args.names})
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

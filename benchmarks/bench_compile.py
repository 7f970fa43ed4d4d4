"""Numba's compile time on a fresh install: what the first run of each path costs.

Every ``@numba.njit`` kernel of mjbridge is cached on disk (``cache=True``), so only the first
run after an install (or after a kernel's source changes) compiles. This script runs each
command below in a fresh process with an empty ``NUMBA_CACHE_DIR`` and prints, per command, the
CPU seconds of the whole process (imports included: some kernels compile at import, for their
declared signatures), the part numba spent compiling (each kernel's own time, its callees'
compiles excluded) and the kernels that took longest, with how many signatures each was
compiled for (a kernel compiled for several signatures is usually called with a literal
constant somewhere: numba then specialises it per value).

Usage: ``python benchmarks/bench_compile.py [--top K] [--only NAME ...]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

COMMANDS = {
    "analytic, P groups": ["simulate", "--duration", "5", "--json"],
    "analytic, individual walkers": ["simulate", "--individual", "--pedestrians", "40",
                                     "--duration", "5", "--json"],
    "mujoco, P groups": ["simulate", "--engine", "mujoco", "--pedestrians", "40", "--groups",
                         "4", "--duration", "5", "--json"],
}

# Run in the child: time numba's compile events (exclusive of nested compiles), run the CLI.
_CHILD = r"""
import collections, contextlib, io, json, sys, time
from numba.core import event as ev
own = collections.defaultdict(float)
count = collections.Counter()
stack = []
class Timer(ev.Listener):
    def on_start(self, event):
        stack.append([time.process_time(), 0.0])
    def on_end(self, event):
        t0, inner = stack.pop()
        dt = time.process_time() - t0
        if stack:
            stack[-1][1] += dt
        f = getattr(event.data.get("dispatcher"), "py_func", None)
        key = f"{f.__module__}.{f.__qualname__}" if f else "?"
        own[key] += dt - inner
        count[key] += 1
ev.register("numba:compile", Timer())
from mjbridge.cli import main
with contextlib.redirect_stdout(io.StringIO()):
    rc = main(sys.argv[1:])
print(json.dumps({"rc": rc, "cpu": time.process_time(), "own": own, "count": count}))
"""


def measure(args: list[str]) -> dict:
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        out = subprocess.run([sys.executable, "-c", _CHILD, *args], env=env, check=True,
                             capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--top", type=int, default=6, help="kernels listed per command")
    ap.add_argument("--only", nargs="*", choices=list(COMMANDS), help="commands to run")
    args = ap.parse_args()
    print("| command | first run, CPU [s] | of it compiling [s] | kernels compiled "
          "| longest kernels: own compile [s] (signatures) |")
    print("|---|---:|---:|---:|---|")
    for name in args.only or COMMANDS:
        r = measure(COMMANDS[name])
        if r["rc"] != 0:
            raise SystemExit(f"{name}: the command failed (exit {r['rc']})")
        top = sorted(r["own"].items(), key=lambda kv: -kv[1])[:args.top]
        cells = "; ".join(f"`{k.removeprefix('mjbridge.')}` {v:.1f} ({r['count'][k]})"
                          for k, v in top)
        print(f"| `mjbridge {' '.join(COMMANDS[name])}` | {r['cpu']:.1f} | "
              f"{sum(r['own'].values()):.1f} | {len(r['own'])} | {cells} |")


if __name__ == "__main__":
    main()

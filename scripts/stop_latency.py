"""How long each engine, path and command takes to stop after SIGINT or SIGTERM.

    python scripts/stop_latency.py                 # every case, both signals, with and
                                                   # without the progress bar
    python scripts/stop_latency.py --only groups   # the cases whose name holds "groups"
    python scripts/stop_latency.py --checkpoint    # simulate saving checkpoints: signals wait
                                                   # for the run's next pause point

Each case is started as ``python -m mjbridge.cli ...`` (a long run: minutes of work), given
``--wait`` seconds to import and start computing, then sent the signal; the table gives the
exit code and the wall time from the signal to the process's end (interpreter teardown
included), and whether a result or a partial file was left (with ``--checkpoint``, the
checkpoint is expected to be left). The progress bar is drawn only on a terminal, so "bar" runs
are started under a pseudo-terminal.
"""

from __future__ import annotations

import argparse
import os
import pty
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ["--scenario", str(ROOT / "examples" / "heavy_deck.toml")]

CASES = {
    "simulate: analytic, P = 2000 groups, N = 2000": [
        "simulate", *HEAVY, "--pedestrians", "2000", "--groups", "2000", "--duration", "1500"],
    "simulate: analytic, P = 40 groups on a span": [
        "simulate", "--span", "millennium-north", "--pedestrians", "40", "--groups", "40",
        "--duration", "20000"],
    "simulate: analytic, 2000 individual walkers": [
        "simulate", *HEAVY, "--individual", "--pedestrians", "2000", "--duration", "20000"],
    "simulate: analytic, walkers crossing a span": [
        "simulate", "--span", "millennium-north", "--ramp", "20,2,20", "--duration", "2000"],
    "simulate: accurate, walkers crossing a span": [
        "simulate", "--engine", "accurate", "--span", "millennium-north", "--ramp", "4,1,20",
        "--duration", "400"],
    "simulate: lateral model hof, N = 4000": [
        "simulate", *HEAVY, "--walker", "hof", "--pedestrians", "4000", "--duration", "100000"],
    "simulate: lateral model hof-timing, N = 4000": [
        "simulate", *HEAVY, "--walker", "hof-timing", "--pedestrians", "4000",
        "--duration", "100000"],
    "simulate: lateral model phase, N = 4000": [
        "simulate", *HEAVY, "--walker", "phase", "--pedestrians", "4000",
        "--duration", "100000"],
    "simulate: mujoco, P = 8 groups": [
        "simulate", "--engine", "mujoco", "--pedestrians", "40", "--groups", "8",
        "--duration", "2000"],
    "simulate: mujoco, individual walkers (ramp)": [
        "simulate", "--engine", "mujoco", "--ramp", "4,1,20", "--duration", "400"],
    "simulate: mujoco body pelvis, P = 2": [
        "simulate", "--engine", "mujoco", "--body", "pelvis", "--pedestrians", "8",
        "--groups", "2", "--duration", "2000"],
    "simulate: mujoco body jointed, P = 2": [
        "simulate", "--engine", "mujoco", "--body", "jointed", "--pedestrians", "8",
        "--groups", "2", "--duration", "2000"],
    "simulate: mujoco, lateral model hof": [
        "simulate", "--engine", "mujoco", "--walker", "hof", "--pedestrians", "20",
        "--duration", "20000"],
    "floquet: biped on a heavy deck, N = 400": ["floquet", *HEAVY, "--pedestrians", "400"],
    "damping: hof": ["damping", "--walker", "hof"],
    "critical: hof": ["critical", "--walker", "hof"],
    "sweep: 2 local processes": ["sweep", "{sweep}", "--jobs", "2"],
    "sweep: Dask local:2": ["sweep", "{sweep}", "--scheduler", "local:2"],
    "reproduce fig3 --jobs 2": ["reproduce", "fig3", "--jobs", "2", "--out", "{tmp}/rep"],
}

SWEEP = """[sweep]
name = "s"
store = "store"
measures = ["bridge_rms"]
seeds = [1, 2, 3, 4]

[set]
"run.duration" = 2000000.0
"run.sample_interval" = 10.0
"crowd.pedestrians" = 40
"crowd.groups" = 4
"""


def stop(args: list[str], sig: int, wait: float, bar: bool, tmp: Path, ck: bool = False):
    out = tmp / "r.npz"
    if args[0] == "simulate":
        args = [*args, "--out", str(out)]
        if ck:
            args = [*args, "--checkpoint", str(tmp / "ck.npz"), "--checkpoint-every", "2"]
    if not bar and args[0] in ("simulate", "reproduce", "sweep"):
        args = [*args, "--no-progress"]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    master = None
    if bar:
        master, slave = pty.openpty()
        stderr = slave
    else:
        stderr = subprocess.DEVNULL
    proc = subprocess.Popen([sys.executable, "-m", "mjbridge.cli", *args], env=env, cwd=tmp,
                            stdout=subprocess.DEVNULL, stderr=stderr,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    if bar:
        os.close(slave)
    try:
        end = time.monotonic() + wait
        while time.monotonic() < end:
            if master is not None:  # keep the terminal drained
                import select

                if select.select([master], [], [], 0.05)[0]:
                    try:
                        os.read(master, 65536)
                    except OSError:
                        pass
            else:
                time.sleep(0.05)
            if proc.poll() is not None:
                return proc.returncode, None, "ended before the signal"
        sent = time.monotonic()
        proc.send_signal(sig)
        while proc.poll() is None:
            if master is not None:
                import select

                if select.select([master], [], [], 0.01)[0]:
                    try:
                        os.read(master, 65536)
                    except OSError:
                        pass
            else:
                time.sleep(0.005)
            if time.monotonic() - sent > 120:
                proc.kill()
                proc.wait()
                return None, None, "killed after 120 s"
        latency = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        if master is not None:
            os.close(master)
    left = [p.name for p in tmp.rglob("*") if p.is_file()
            and (p == out or ".part" in p.name or p.name.endswith(".claim")
                 or p.name == "ck.npz")]
    return proc.returncode, latency, ", ".join(left) or "none"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", help="run the cases whose name holds this text")
    ap.add_argument("--wait", type=float, default=12.0,
                    help="seconds between the start and the signal (imports, compiled code)")
    ap.add_argument("--signals", default="INT,TERM")
    ap.add_argument("--bar", default="no,yes", help="without and/or with the progress bar")
    ap.add_argument("--checkpoint", action="store_true",
                    help="the simulate cases only, each saving checkpoints every 2 s")
    args = ap.parse_args()
    sigs = [getattr(signal, f"SIG{s}") for s in args.signals.split(",")]
    bars = [b == "yes" for b in args.bar.split(",")]
    print("| case | signal | progress bar | exit code | stop latency [s] | files left |")
    print("|---|---|---|---:|---:|---|")
    for name, case in CASES.items():
        if (args.only and args.only not in name) or (args.checkpoint and case[0] != "simulate"):
            continue
        for bar in bars:
            for sig in sigs:
                with tempfile.TemporaryDirectory() as d:
                    tmp = Path(d)
                    (tmp / "sweep.toml").write_text(SWEEP)
                    cmd = [a.replace("{sweep}", str(tmp / "sweep.toml"))
                           .replace("{tmp}", str(tmp)) for a in case]
                    code, latency, left = stop(cmd, sig, args.wait, bar, tmp, args.checkpoint)
                shown = "—" if latency is None else f"{latency:.2f}"
                print(f"| {name} | {signal.Signals(sig).name} | {'yes' if bar else 'no'} | "
                      f"{code} | {shown} | {left} |", flush=True)


if __name__ == "__main__":
    main()

"""The ``mjbridge`` command line.

Subcommands: ``simulate``, ``floquet``, ``presets``, ``reproduce`` here; ``render``,
``render-frame``, ``plot``, ``bodies``, ``sweep``, ``sweep-status``, ``walkers``, ``damping`` and
``critical`` from their modules. Bad
input ends with one line on stderr and exit code 2, never a traceback; output paths and sizes are
checked before anything is computed. An unexpected internal error prints one line and the file
its traceback was written to (exit code 1), or the traceback itself with ``--debug`` (or
``MJBRIDGE_DEBUG=1``). SIGTERM ends a command like Ctrl-C: files being written are removed, earlier
files are kept (exit code 143).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import sys
import tempfile
import threading
import time
import traceback
from pathlib import Path

import numpy as np

from mjbridge import (
    assess_cli,
    body_cli,
    checkpoint,
    experiments,
    info,
    plots,
    render,
    span_cli,
    surfaces,
    walker_cli,
)
from mjbridge.analysis.damping import multipliers
from mjbridge.analysis.floquet import floquet
from mjbridge.analysis.measures import summary
from mjbridge.analysis.modes import mode_summary
from mjbridge.engines import ENGINES, check_checkpoints, simulate
from mjbridge.errors import MjbridgeError, ScenarioError
from mjbridge.experiments.declarative import add_parsers as add_sweep_parsers
from mjbridge.experiments.report import UPDATES, write
from mjbridge.files import check_folder, check_output
from mjbridge.files import json_safe as _json_safe
from mjbridge.limits import bipeds, check_jobs, check_run
from mjbridge.params import Scenario
from mjbridge.presets import DEFAULT_PRESET, PRESETS, describe, preset
from mjbridge.surfaces import SURFACES
from mjbridge.walkers import get
from mjbridge.walkers.base import PHASES

EXIT_USAGE = 2
EXIT_INTERNAL = 1
EXIT_TERMINATED = 128 + signal.SIGTERM


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2
        self.exit(EXIT_USAGE, f"mjbridge: error: {message}\n")


def _gains(text: str) -> tuple[float, float, float, float]:
    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"gains must be four numbers k1,k2,k3,k4; got {text!r}") from None
    if len(values) != 4:
        raise argparse.ArgumentTypeError(f"gains must be four numbers k1,k2,k3,k4; got {text!r}")
    return values


def _ramp(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 3:
        raise argparse.ArgumentTypeError(
            f"ramp must be three numbers START,ADD,EVERY; got {text!r}")
    return values


def _add_model_options(p: argparse.ArgumentParser, *, crowd: bool) -> None:
    g = p.add_argument_group("scenario")
    g.add_argument("--scenario", type=Path, help="scenario file (.toml or .json)")
    g.add_argument("--preset", help="named parameter set (see `mjbridge presets`)")
    g.add_argument("--surface", help=", ".join(SURFACES))
    g.add_argument("--pedestrians", type=float, help="N, effective number of pedestrians")
    g.add_argument("--step-frequency", type=float, help="nominal steps per time unit")
    g.add_argument("--speed", type=float, help="walking speed [sqrt(g l0)]; without "
                   "--step-frequency the step frequency follows --speed-relation")
    g.add_argument("--speed-relation", help="how the step frequency follows the speed: "
                   "fixed-frequency (default), fixed-length, grieve-gear, walk-ratio, alexander "
                   "(REPRODUCTION.md)")
    g.add_argument("--gains", type=_gains, help="k1,k2,k3,k4")
    g.add_argument("--amplitude", type=float, help="treadmill amplitude [l0]")
    g.add_argument("--frequency", type=float, help="treadmill frequency [cycles per time unit]")
    g.add_argument("--phase", type=float, help="treadmill phase at t = 0 [rad]")
    g.add_argument("--walker", help="walker model (see `mjbridge walkers`; default biped)")
    g.add_argument("--engine", help=f"{', '.join(ENGINES)} (default analytic)")
    g.add_argument("--timestep", type=float, help="integration step [time units]")
    g.add_argument("--body", help="body model of the mujoco engine (see `mjbridge bodies`)")
    g.add_argument("--span", help="span preset of --surface span (implies it; see "
                                  "`mjbridge spans`)")
    o = p.add_argument_group("controller options (MODEL.md)")
    o.add_argument("--measure-at", help="midstance or step_end")
    o.add_argument("--x-error-reference", help="stance_foot or walking_line")
    o.add_argument("--velocity-weight", type=float, help="w in xdot_err = xdot - w Xdot")
    o.add_argument("--foot-reference", help="stance_foot or body")
    o.add_argument("--step-end", help="leg_length, duration or forward_position")
    if crowd:
        g.add_argument("--groups", type=int, help="P, simulated bipeds")
        g.add_argument("--duration", type=float, help="simulated time [time units]")
        g.add_argument("--seed", type=int, help="random seed")
        g.add_argument("--frequency-sd", type=float,
                       help="s.d. of step frequencies (walkers.frequency_sd for individual "
                            "walkers)")
        g.add_argument("--sample-interval", type=float, help="output sampling [time units]")
        g.add_argument("--initial-displacement", type=float, help="bridge X(0) [l0]")
        g.add_argument("--ramp", type=_ramp, metavar="START,ADD,EVERY",
                       help="individual walkers arriving: START at t = 0, ADD more every EVERY "
                            "time units")
        g.add_argument("--individual", action="store_true", default=None,
                       help="simulate every pedestrian as its own walker (P = N)")
        g.add_argument("--stop-at-onset", action="store_true", default=None,
                       help="end a ramp or arrivals run where its onset is confirmed "
                            "(walkers.stop_at_onset)")


_OPTION_MAP = {
    "surface": "surface.kind",
    "pedestrians": "crowd.pedestrians",
    "groups": "crowd.groups",
    "duration": "run.duration",
    "seed": "crowd.seed",
    "step_frequency": "biped.step_frequency",
    "speed": "biped.speed",
    "speed_relation": "biped.speed_relation",
    "frequency_sd": "crowd.frequency_sd",
    "amplitude": "surface.treadmill.amplitude",
    "frequency": "surface.treadmill.frequency",
    "phase": "surface.treadmill.phase",
    "walker": "walker.model",
    "engine": "run.engine",
    "timestep": "run.timestep",
    "body": "run.body",
    "sample_interval": "run.sample_interval",
    "initial_displacement": "surface.bridge.initial_displacement",
    "measure_at": "controller.measure_at",
    "x_error_reference": "controller.x_error_reference",
    "velocity_weight": "controller.velocity_weight",
    "foot_reference": "controller.foot_reference",
    "step_end": "controller.step_end",
    "ramp": "walkers.ramp",
    "individual": "walkers.individual",
    "stop_at_onset": "walkers.stop_at_onset",
    "checkpoint": "run.checkpoint",
    "checkpoint_every": "run.checkpoint_every",
}


def scenario_from_args(args: argparse.Namespace):
    """Scenario file or preset, then every option given on the command line on top."""
    if args.scenario is not None:
        base = Scenario.load(args.scenario)
        if args.preset:
            base = preset(args.preset, base)
    else:
        base = preset(args.preset or DEFAULT_PRESET)
    updates = {}
    for opt, dotted in _OPTION_MAP.items():
        value = getattr(args, opt, None)
        if value is not None:
            updates[dotted] = value
    if getattr(args, "span", None) is not None:
        updates["surface.span.preset"] = args.span
        updates.setdefault("surface.kind", "span")
    if args.gains is not None:
        for k, v in zip(("k1", "k2", "k3", "k4"), args.gains, strict=True):
            updates[f"gains.{k}"] = v
    individual = (base.walkers.enabled or getattr(args, "ramp", None) is not None
                  or bool(getattr(args, "individual", None)))
    if individual:  # every walker is its own biped, with the walkers' own frequency spread
        if getattr(args, "groups", None) is not None:
            raise ScenarioError("--groups has no meaning for individual walkers (--ramp, "
                                "--individual or a [walkers] schedule): each walker is a biped")
        scheduled = (bool(base.walkers.ramp or base.walkers.arrivals)
                     or getattr(args, "ramp", None) is not None)
        if scheduled and "crowd.pedestrians" in updates:
            raise ScenarioError("--pedestrians has no meaning with a walker schedule (--ramp, "
                                "walkers.ramp or walkers.arrivals): the schedule gives the crowd")
        if "crowd.frequency_sd" in updates:
            updates["walkers.frequency_sd"] = updates.pop("crowd.frequency_sd")
    n = updates.get("crowd.pedestrians")
    if getattr(args, "groups", None) is None and n is not None and n > 0 and not individual:
        if base.crowd.groups > n:
            raise ScenarioError(
                f"--pedestrians {updates['crowd.pedestrians']:g} is fewer than the scenario's "
                f"{base.crowd.groups} groups: give --groups too"
            )
    return base.with_updates(updates)


def _cmd_simulate(args) -> int:
    if args.out is not None:
        check_output(args.out, (".npz",), "result")
    scenario = scenario_from_args(args)
    check_run(scenario)
    ck = scenario.run.checkpoint or None
    if ck is not None:
        check_output(ck, checkpoint.SUFFIXES, "checkpoint", option="--checkpoint")
        if args.out is not None and Path(ck).resolve() == args.out.resolve():
            raise MjbridgeError("--checkpoint and --out name the same file")
    if ck is not None or args.resume is not None:
        check_checkpoints(scenario)
    if args.resume is not None:  # refuse a checkpoint of another run before anything runs
        checkpoint.load(args.resume, check_checkpoints(scenario), scenario)
    long_run = (scenario.run.duration * bipeds(scenario) >= 4000
                or scenario.run.engine != "analytic")
    start = time.perf_counter()
    with checkpoint.session(scenario, ck, scenario.run.checkpoint_every, args.resume):
        result = simulate(scenario, progress=long_run and not args.no_progress)
    wall = time.perf_counter() - start
    if args.out is not None:
        result.save(args.out)
    s = summary(result)
    biped = scenario.walker.model == "biped"
    report = {
        "engine": result.engine,
        "walker": scenario.walker.model,
        "surface": scenario.surface.kind,
        "pedestrians": (result.groups if scenario.walkers.enabled
                        else scenario.crowd.pedestrians),
        "groups": result.groups,
        "duration": scenario.run.duration,
        "seed": scenario.crowd.seed,
        # the biped's gait settings; another walker model's are its [walker] settings
        "step_frequency": scenario.biped.step_frequency if biped else None,
        "speed": scenario.biped.speed if biped else None,
        "gains": list(scenario.gains.as_tuple()) if biped else None,
        "walker_settings": scenario.walker.to_dict(),
        "bridge_rms": s["bridge_rms"],
        "order_parameter": s["order_parameter"],
        "order_parameter_mean": s["order_parameter_mean"],
        "lateral_order_parameter": s.get("lateral_order_parameter"),
        "lateral_order_parameter_mean": s.get("lateral_order_parameter_mean"),
        "regime": s["regime"],
        "dominant_frequency": s["dominant_frequency"],
        "step_width": s["step_width"],
        "fallen": s["fallen"],
        "end_time": s["end_time"],
        "footsteps": s["footsteps"],
        "pedestrians_final": s["pedestrians_final"],
        "pedestrians_at_end_time": s["pedestrians_at_end_time"],
        "ended_early": s["ended_early"],
        "onset_pedestrians": s["onset_pedestrians"],
        "onset_time": s["onset_time"],
        "wall_seconds": wall,
        "out": str(args.out) if args.out is not None else None,
    }
    if result.modes is not None:  # a span: bridge_rms is the deck at mid-span's

        report["modes"] = mode_summary(result)
        for key in ("deck_place", "deck_place_rms"):  # where the deck moves most, and how much
            if key in s:
                report[key] = s[key]
    if s["ended_early"]:
        early = s["ended_early"]
        print(f"mjbridge: the run ended early, at t = {early['time']:g} of "
              f"{scenario.run.duration:g}: {early['reason']}", file=sys.stderr)
    if args.json:
        print(json.dumps(_json_safe(report)))
        return 0
    crowd = (f"{result.groups} individual walkers" if scenario.walkers.enabled
             else f"N = {scenario.crowd.pedestrians:g} pedestrians in "
                  f"P = {scenario.crowd.groups} groups")
    gait = (f"f = {scenario.biped.step_frequency:g}, v = {scenario.biped.speed:g}" if biped
            else f"walker model {scenario.walker.model}")
    print(f"{report['engine']} engine, {scenario.surface.kind}: {crowd}, {gait}, "
          f"seed {scenario.crowd.seed}")
    print(f"simulated {result.end_time:g} of {scenario.run.duration:g} time units in {wall:.2f} s "
          f"({report['footsteps']} steps)")
    if result.falls:
        who = "walker" if scenario.walkers.enabled else "biped"
        for f in result.falls:
            print(f"{who} {f.biped} fell at t = {f.time:.3f} ({f.reason})")
    if scenario.walkers.enabled:
        onset = ("no onset" if report["onset_time"] is None else
                 f"onset of sustained growth at t = {report['onset_time']:g} with "
                 f"{report['onset_pedestrians']:g} pedestrians on the deck")
        when = "at the end" if not s["ended_early"] else f"when it stopped at t = {s['end_time']:g}"
        print(f"individual walkers: {report['pedestrians_at_end_time']:g} on the deck {when}; "
              f"{onset}")
    deck = "deck at mid-span" if result.modes is not None else "bridge"
    window = "final 200" if not s["ended_early"] else "200 before it stopped"
    print(f"{deck} RMS ({window}) = {report['bridge_rms']:.5g} l0, regime: {report['regime']}, "
          f"dominant frequency {report['dominant_frequency']:.4f} per time unit")
    if "deck_place" in report:
        print(f"deck where it moves most, u = {report['deck_place']:.4g} l0: RMS (final 200) = "
              f"{report['deck_place_rms']:.5g} l0 (the regime and frequency above are read there)")
    for m in report.get("modes", []):
        print(f"mode {m['mode']}: RMS (final 200) = {m['rms']:.5g} l0, dominant frequency "
              f"{m['dominant_frequency']:.4f} per time unit")
    print(f"order parameter: final {report['order_parameter']:.3f}, "
          f"mean over final 200 {report['order_parameter_mean']:.3f}")
    sw = report["step_width"]
    print(f"step width (final 200): mean {sw['mean']:.4g}, sd {sw['sd']:.4g}, "
          f"max {sw['max']:.4g} l0")
    if args.out is not None:
        print(f"saved {args.out}")
    return 0


def _cmd_walker_floquet(args, scenario) -> int:
    """Floquet multipliers of a walker model's map: N identical walkers on the bridge."""

    model = get(scenario.walker.model)
    if scenario.surface.kind != "bridge":
        raise ScenarioError(f"the Floquet map of walker model {model.name!r} is on the bridge: "
                            "give --surface bridge")
    if args.map is not None:
        raise ScenarioError("--map selects the biped's step or stride map; walker maps take "
                            "--phases")
    phases = args.phases or (model.phases[0] if model.phases else "splay")
    if phases not in model.phases:
        raise ScenarioError(f"walker model {model.name!r} has no Floquet map with {phases} "
                            f"phases (it has: {', '.join(model.phases) or 'none'})")
    n = scenario.crowd.pedestrians
    mult = np.asarray(multipliers(model, scenario, scenario.surface.bridge, n, phases))
    out = {"walker": model.name, "phases": phases, "pedestrians": n,
           "multipliers": [[float(m.real), float(m.imag)] for m in mult],
           "abs": [float(abs(m)) for m in mult],
           "max_abs": float(np.max(np.abs(mult))) if mult.size else None}
    if args.json:
        print(json.dumps(_json_safe(out)))
        return 0
    print(f"{model.name}: {n:g} identical walkers on the bridge, {phases} phases")
    for m in mult:
        print(f"  multiplier {m.real: .6f} {m.imag:+.6f}i   |mu| = {abs(m):.6f}")
    if mult.size:
        print(f"max |mu| = {out['max_abs']:.6f} "
              f"({'stable' if out['max_abs'] < 1 else 'unstable'})")
    return 0


def _cmd_floquet(args) -> int:
    scenario = scenario_from_args(args)
    # The biped's own analysis (step or stride map on every surface, with its fixed point) unless
    # --phases asks for the walker-model map; every other model has only the latter.
    if args.phases is not None or scenario.walker.model != "biped":
        return _cmd_walker_floquet(args, scenario)
    res = floquet(scenario, map=args.map)
    out = res.to_dict()
    out["step_frequency"] = scenario.biped.step_frequency
    out["speed"] = scenario.biped.speed
    coupled = surfaces.get(scenario.surface.kind).coupled  # N walk as one on a coupled deck
    out["pedestrians"] = scenario.crowd.pedestrians if coupled else 1
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"{res.map} map of one biped on {res.surface} ({res.engine} engine), "
          f"f = {scenario.biped.step_frequency:g}, v = {scenario.biped.speed:g}"
          + (f", N = {scenario.crowd.pedestrians:g}" if coupled else ""))
    for name, v in zip(res.coordinates, res.fixed_point, strict=True):
        print(f"  fixed point {name:>12s} = {v: .6f}")
    for m in res.multipliers:
        print(f"  multiplier {m.real: .6f} {m.imag:+.6f}i   |mu| = {abs(m):.6f}")
    print(f"max |mu| = {res.max_abs:.6f} ({'stable' if res.max_abs < 1 else 'unstable'})")
    return 0


def _cmd_presets(args) -> int:
    if args.json:
        print(json.dumps({name: describe(name) for name in PRESETS}))
        return 0
    for name in PRESETS:
        mark = " (default)" if name == DEFAULT_PRESET else ""
        print(f"{name}{mark}: {describe(name)}")
    return 0


def _cmd_reproduce(args) -> int:
    check_jobs(args.jobs)
    check_folder(args.out, what="--out")
    if args.report is not None:
        check_output(args.report, (".md",), "report", option="--report")
        in_place = len(args.names) == 1 and args.names[0] in UPDATES
        if in_place and not args.report.is_file():
            raise MjbridgeError(f"--report {args.report}: no report to update (`mjbridge "
                                "reproduce all --report` writes one)")
        if not in_place and args.names != ["all"]:
            raise MjbridgeError("--report needs `mjbridge reproduce all` (it reads every result) "
                                f"or one of {', '.join(sorted(UPDATES))} (it updates its rows)")
    if args.list or not args.names:
        for name in experiments.names():
            print(f"{name:10s} {experiments.describe(name)}")
        return 0
    todo = experiments.names() if args.names == ["all"] else args.names
    for name in todo:
        experiments.describe(name)  # unknown names fail before anything runs
    report = {}
    for name in todo:
        head = experiments.reproduce(name, out=args.out, quick=args.quick, jobs=args.jobs,
                                     progress=not args.no_progress, preset=args.preset)
        report[name] = head
        if not args.json:
            print(f"{name}: {json.dumps(head)}")
    if args.report is not None and args.names != ["all"]:  # its rows (and section) in place
        UPDATES[args.names[0]](args.out, args.report)
        if not args.json:
            print(f"updated the {args.names[0]} rows of {args.report}")
    elif args.report is not None:
        figures = Path(args.out)
        try:
            figures = figures.resolve().relative_to(args.report.resolve().parent)
        except ValueError:
            figures = figures.resolve()
        write(args.out, args.report, figure_dir=str(figures))
        if not args.json:
            print(f"wrote {args.report}")
    if args.json:
        print(json.dumps(report))
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``mjbridge``."""
    parser = _Parser(prog="mjbridge", description="Walking crowds on a shaky surface.")
    parser.add_argument("--debug", action="store_true",
                        help="show the full traceback of an unexpected internal error")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser, required=True)

    sim = sub.add_parser("simulate", help="run a simulation")
    _add_model_options(sim, crowd=True)
    sim.add_argument("--out", type=Path, help="save the result (.npz)")
    sim.add_argument("--json", action="store_true", help="print one JSON object")
    sim.add_argument("--no-progress", action="store_true", help="no progress bar")
    sim.add_argument("--checkpoint", help="save the run's state to this file (.npz) now and "
                                          "then, and when stopped by SIGINT or SIGTERM")
    sim.add_argument("--checkpoint-every", type=float, metavar="SECONDS",
                     help="wall time between checkpoints (default 60)")
    sim.add_argument("--resume", type=Path, metavar="FILE",
                     help="continue the run saved in this checkpoint (same options otherwise)")
    sim.set_defaults(func=_cmd_simulate)

    flo = sub.add_parser("floquet", help="Floquet multipliers of the step or stride map")
    _add_model_options(flo, crowd=False)
    flo.add_argument("--map", choices=("step", "stride"),
                     help="step (default; stride on a treadmill) or stride")
    flo.add_argument("--phases", choices=PHASES,
                     help="a walker model's map (N identical walkers on the bridge): splay or "
                          "in-step (see `mjbridge walkers`)")
    flo.add_argument("--json", action="store_true", help="print one JSON object")
    flo.set_defaults(func=_cmd_floquet)

    rep = sub.add_parser("reproduce", help="reproduce the paper's results (data + figure)")
    rep.add_argument("names", nargs="*", help="experiment names, or all (see --list)")
    rep.add_argument("--list", action="store_true", help="list the experiments")
    rep.add_argument("--quick", action="store_true", help="coarse grids and short runs")
    rep.add_argument("--out", type=Path, default=Path("reproduction"), help="output folder")
    rep.add_argument("--jobs", type=int, default=1, help="parallel worker processes")
    rep.add_argument("--json", action="store_true", help="print one JSON object")
    rep.add_argument("--no-progress", action="store_true", help="no progress bars")
    rep.add_argument("--report", type=Path, help="write the reproduction report (with `all`), "
                     "or update one experiment's rows in it (bodies, models)")
    rep.add_argument("--preset", default="paper", help="base parameter set (default paper)")
    rep.set_defaults(func=_cmd_reproduce)

    pre = sub.add_parser("presets", help="list the named parameter sets")
    pre.add_argument("--json", action="store_true")
    pre.set_defaults(func=_cmd_presets)


    walker_cli.add_parsers(sub)  # walkers, damping, critical
    render.add_parsers(sub)  # render, render-frame

    body_cli.add_parser(sub)  # bodies

    info.add_parser(sub)  # info
    plots.add_parser(sub)  # plot

    span_cli.add_parser(sub)  # spans
    assess_cli.add_parser(sub)  # assess


    add_sweep_parsers(sub)  # sweep, sweep-status
    return parser


class Terminated(BaseException):
    """SIGTERM arrived: unwinds like Ctrl-C, so files being written are removed."""


@contextlib.contextmanager
def _sigterm_unwinds():
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise Terminated()

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _internal_error(exc: BaseException) -> str:
    """Write the traceback to a file in the temporary folder; returns its path."""
    fd, path = tempfile.mkstemp(prefix="mjbridge-traceback-", suffix=".txt")
    with os.fdopen(fd, "w") as fh:
        fh.write(f"mjbridge {' '.join(sys.argv[1:])}\n")
        fh.write("".join(traceback.format_exception(exc)))
    return path


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    debug = args.debug or os.environ.get("MJBRIDGE_DEBUG", "") not in ("", "0")
    try:
        with _sigterm_unwinds():
            return args.func(args)
    except MjbridgeError as exc:
        print(f"mjbridge: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except MemoryError:
        print("mjbridge: error: out of memory (the request is larger than this machine allows; "
              "see README, Errors and limits)", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("mjbridge: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print("mjbridge: terminated", file=sys.stderr)
        return EXIT_TERMINATED
    except Exception as exc:  # noqa: BLE001 - anything else is a bug: one line and a file
        if debug:
            raise
        where = _internal_error(exc)
        print(f"mjbridge: internal error: {type(exc).__name__}: {_one_line(exc)} (traceback "
              f"written to {where}; --debug shows it)", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())

"""``mjbridge walkers``, ``damping`` and ``critical``: what every walker model gets, the same way.

Everything here goes through the walker-model interface (:mod:`mjbridge.walkers`) and
:mod:`mjbridge.analysis.critical`, so a newly registered model has these commands at once. SI at
the edges (Hz, m, kg, N s/m), mjbridge units inside; ``--duration`` is in time units like every
other command's (0.319 s each).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from pathlib import Path

from mjbridge import lateral as deck
from mjbridge import units, walkers
from mjbridge.analysis import critical as cr
from mjbridge.analysis.critical import METHODS
from mjbridge.analysis.damping import damping
from mjbridge.analysis.modes import critical_crowds
from mjbridge.errors import ScenarioError
from mjbridge.files import json_safe
from mjbridge.params import Scenario
from mjbridge.presets import DEFAULT_PRESET, preset
from mjbridge.walkers import get
from mjbridge.walkers.base import METHODS_DAMPING, PHASES

# Deck frequencies the commands accept [Hz]: footbridge lateral modes are near 1 Hz; at 0.05 Hz
# the damping's 200-time-unit window still holds three periods, at 5 Hz a period holds 60
# integration steps of the default 0.01.
MIN_FREQUENCY_HZ = 0.05
MAX_FREQUENCY_HZ = 5.0
# Deck amplitudes of the damping measurement [m]: below a micrometre the projection loses its
# precision; above a leg length no walker keeps its feet.
MIN_AMPLITUDE_M = 1e-6
MAX_AMPLITUDE_M = units.LEG_LENGTH_M
# Modal masses [kg]: from one walker's mass to 1e9 kg (a million tonnes, beyond any span's mode).
MIN_DECK_MASS_KG = units.HUMAN_MASS_KG
MAX_DECK_MASS_KG = 1e9
DAMPING_DURATION = 1000.0  # default damping run [time units]: 800 of transient, 200 measured
CRITICAL_DURATION = 800.0  # default simulation-method run [time units]


def _number(name: str, text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{name} must be finite, got {text!r}")
    return v


def _in_range(name: str, lo: float, hi: float, unit: str):
    def parse(text: str) -> float:
        v = _number(name, text)
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"{name} must be between {lo:g} and {hi:g} {unit}, "
                                             f"got {text!r}")
        return v
    return parse


def _ratio(text: str) -> float:
    v = _number("--bridge-damping-ratio", text)
    if not 0.0 <= v < 1.0:
        raise argparse.ArgumentTypeError(f"--bridge-damping-ratio must be in [0, 1), got {text!r}")
    return v


def _whole(name: str, minimum: int):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a whole number, got {text!r}") \
                from None
        if v < minimum:
            raise argparse.ArgumentTypeError(f"{name} must be at least {minimum}, got {text!r}")
        return v
    return parse


def _groups(text: str):
    return "each" if text == "each" else _whole("--groups", 1)(text)


def _walker_scenario(args, duration: float):
    """The scenario file or preset, with ``--walker`` and the run options on top; the run lasts
    ``--duration``, else the scenario file's, else ``duration``."""
    if args.scenario is not None:
        base = Scenario.load(args.scenario)
        if args.preset:
            base = preset(args.preset, base)
    else:
        base = preset(args.preset or DEFAULT_PRESET)
    updates = {}
    if args.walker is not None:
        updates["walker.model"] = args.walker
    if args.engine is not None:
        updates["run.engine"] = args.engine
    if args.body is not None:  # a body model is the MuJoCo engine's: --body implies it
        updates["run.body"] = args.body
        if args.engine is None:
            updates["run.engine"] = "mujoco"
    if args.duration is not None:
        updates["run.duration"] = args.duration
    elif args.scenario is None:
        updates["run.duration"] = duration
    if args.seed is not None:
        updates["crowd.seed"] = args.seed
    if getattr(args, "groups", None) not in (None, "each"):
        updates["crowd.groups"] = args.groups
        updates["crowd.pedestrians"] = float(max(args.groups, base.crowd.pedestrians))
    return base.with_updates(updates)


def _check_body(scenario, model) -> None:
    """A body model (``run.body``) is the biped's: refuse it for another walker model."""
    if scenario.run.body != "point-mass" and model.name != "biped":
        raise ScenarioError(f"--body {scenario.run.body} is a body of the biped walker; "
                            f"{model.name} is a walker model of its own (drop --body)")


def _check_run_frequency(f: float, scenario, what: str) -> None:
    """At least 20 integration steps per period of the deck (``f`` in cycles per time unit)."""
    if f * scenario.run.timestep > 0.05:
        raise ScenarioError(f"{what} {units.to_si(f, 'frequency'):g} Hz is too fast for "
                            f"run.timestep {scenario.run.timestep:g}: a period needs 20 steps")


def _print_json(obj) -> None:
    print(json.dumps(json_safe(obj)))


# --------------------------------------------------------------------------- walkers
def _walker_rows() -> list[dict]:
    rows = []
    for name in walkers.names():
        m = walkers.get(name)
        params = m.parameters(m.Params())
        rows.append({"name": m.name, "title": m.title, "source": m.source,
                     "engines": list(m.engines), "floquet_phases": list(m.phases),
                     "closed_form": bool(m.closed_form),
                     "parameters": [dataclasses.asdict(p) for p in params]})
    return rows


def _cmd_walkers(args) -> int:
    rows = _walker_rows()
    if args.json:
        _print_json(rows)
        return 0
    for r in rows:
        phases = ", ".join(r["floquet_phases"]) or "none"
        print(f"{r['name']}: {r['title']}")
        print(f"    engines: {', '.join(r['engines'])}; Floquet phases: {phases}; closed-form "
              f"damping: {'yes' if r['closed_form'] else 'no'}")
        print(f"    source: {r['source']}")
        for p in r["parameters"]:
            value = p["value"] if not isinstance(p["value"], float) else f"{p['value']:.6g}"
            print(f"    {p['name']:<28s} {str(value):>12s} {p['unit']:<12s} {p['si']:<14s} "
                  f"spread: {p['spread']}; {p['source']}")
    return 0


# --------------------------------------------------------------------------- damping
def _cmd_damping(args) -> int:
    scenario = _walker_scenario(args, DAMPING_DURATION)
    model = get(scenario.walker.model)
    _check_body(scenario, model)
    f = units.from_si(args.bridge_frequency_hz, "frequency")
    a = units.from_si(args.amplitude_m, "length")
    _check_run_frequency(f, scenario, "--bridge-frequency-hz")
    d = damping(model, scenario, f, a, method=args.method)
    out = {
        "walker": model.name, "method": d.method,
        "damping_ns_per_m": units.to_si(d.damping, "damping"),
        "added_mass_kg": units.to_si(d.added_mass, "mass"),
        "damping_error_ns_per_m": units.to_si(d.error, "damping"),
        "bridge_frequency_hz": args.bridge_frequency_hz, "amplitude_m": args.amplitude_m,
        "duration": scenario.run.duration,
        "duration_s": units.to_si(scenario.run.duration, "time"),
        "timestep": scenario.run.timestep, "engine": scenario.run.engine,
        "seed": scenario.crowd.seed, "walker_settings": scenario.walker.to_dict(),
        "damping": d.damping, "added_mass": d.added_mass, "error": d.error,
        "frequency": f, "amplitude": a, "details": d.details,
    }
    if args.json:
        _print_json(out)
        return 0
    print(f"{model.name} on a deck moving as A sin(2 pi f t), f = {args.bridge_frequency_hz:g} "
          f"Hz, A = {args.amplitude_m:g} m ({d.method}, {scenario.run.duration:g} time units = "
          f"{out['duration_s']:.4g} s, seed {scenario.crowd.seed})")
    err = "" if not math.isfinite(d.error) else f" +- {out['damping_error_ns_per_m']:.3g}"
    print(f"damping per walker c = {out['damping_ns_per_m']:.4g}{err} N s/m "
          f"({'feeds energy into' if d.damping < 0 else 'takes energy from'} the deck)")
    print(f"added mass per walker = {out['added_mass_kg']:.4g} kg")
    return 0


# --------------------------------------------------------------------------- critical
def _cmd_critical(args) -> int:
    if args.span is not None:
        return _critical_span(args)
    if args.crowd is not None:
        raise ScenarioError("--crowd applies to --span only")
    scenario = _walker_scenario(args, CRITICAL_DURATION)
    model = get(scenario.walker.model)
    _check_body(scenario, model)
    m0, f0, z0 = _default_deck()
    deck = cr.deck_from_si(m0 if args.bridge_mass_kg is None else args.bridge_mass_kg,
                           f0 if args.bridge_frequency_hz is None else args.bridge_frequency_hz,
                           z0 if args.bridge_damping_ratio is None else args.bridge_damping_ratio)
    if args.phases is not None and args.method != "floquet":
        raise ScenarioError("--phases applies to --method floquet only")
    if args.method != "floquet":
        _check_run_frequency(deck.natural_frequency, scenario, "--bridge-frequency-hz")
    if args.method == "floquet":
        phases = args.phases or (model.phases[0] if model.phases else "splay")
        res = cr.by_floquet(model, scenario, deck, phases)
    elif args.method == "damping":
        res = cr.by_damping(model, scenario, deck,
                            amplitude=units.from_si(args.amplitude_m, "length"),
                            method=args.damping_method)
    else:
        res = cr.by_simulation(model, scenario, deck, resolution=args.resolution,
                               per_walker=args.groups == "each")
    out = res.to_dict()
    out.update({"duration": scenario.run.duration, "seed": scenario.crowd.seed,
                "groups": scenario.crowd.groups, "walker_settings": scenario.walker.to_dict()})
    if args.json:
        _print_json(out)
        return 0
    dd = out["deck"]
    print(f"{model.name} on a deck of modal mass {dd['mass_kg']:.4g} kg, "
          f"{dd['frequency_hz']:.4g} Hz, damping ratio {100 * dd['damping_ratio']:.3g} % "
          f"(B = {dd['damping_ns_per_m']:.4g} N s/m)")
    how = {"damping": "from the damping per walker", "simulation": "by simulation",
           "floquet": f"from the Floquet multipliers ({res.phases} phases)"}[res.method]
    if res.n_crit is None:
        if res.method == "damping":
            why = "the walkers damp the deck"
        else:
            why = f"stable up to {cr.MAX_WALKERS} walkers"
        print(f"no critical crowd {how}: {why}")
        return 0
    err = "" if res.error is None else f" +- {res.error:.3g}"
    print(f"critical crowd N = {res.n_crit:.4g}{err} walkers {how}")
    det = res.details
    if res.method == "damping" and det.get("loaded_frequency_hz") is not None:
        print(f"    (added mass lowers the loaded deck to {det['loaded_frequency_hz']:.4g} Hz; "
              f"at the unloaded frequency N = {det['n_uncorrected']:.4g})")
    return 0


# Where the walkers are on a span for its per-mode critical crowds (``--crowd``).
SPAN_CROWDS = ("crossing", "midspan", "spread")


def _default_deck() -> tuple[float, float, float]:
    """The Millennium Bridge north span's mode of :mod:`mjbridge.units`: mass [kg], frequency
    [Hz], damping ratio [1]."""
    m0, b0, k0 = units.BRIDGE_MASS_KG, units.BRIDGE_DAMPING_N_S_M, units.BRIDGE_STIFFNESS_N_M
    return m0, math.sqrt(k0 / m0) / (2.0 * math.pi), b0 / (2.0 * math.sqrt(k0 * m0))


def _critical_span(args) -> int:
    """Per-mode critical crowds of a span preset (:func:`mjbridge.analysis.modes.critical_crowds`):
    the walkers' damping at each mode's frequency weighted by <phi_k^2> of where they are."""
    given = [opt for opt, v in (("--bridge-mass-kg", args.bridge_mass_kg),
                                ("--bridge-frequency-hz", args.bridge_frequency_hz),
                                ("--bridge-damping-ratio", args.bridge_damping_ratio),
                                ("--phases", args.phases), ("--groups", args.groups))
             if v is not None]
    if given:
        raise ScenarioError(f"{', '.join(given)}: the span preset gives the deck's modes; drop "
                            "them with --span")
    if args.method != "damping":
        raise ScenarioError("--span: per-mode critical crowds are found by --method damping "
                            "(the walkers' damping weighted by each mode's shape)")
    crowd = args.crowd or "crossing"
    scenario = _walker_scenario(args, CRITICAL_DURATION)
    updates = {"surface.kind": "span", "surface.span.preset": args.span,
               "walkers.individual": False, "walkers.ramp": [], "walkers.arrivals": [],
               "walkers.departures": [],
               "surface.span.advance": crowd == "crossing",
               "surface.span.placement": "start" if crowd == "crossing" else crowd,
               "surface.span.start": 0.0}
    scenario = scenario.with_updates(updates)
    span = scenario.surface.span.span().require_complete()
    model = get(scenario.walker.model)
    _check_body(scenario, model)
    for m in span.modes:
        _check_run_frequency(m.frequency_nd, scenario, f"mode {m.name}'s frequency")
    amplitude = units.from_si(args.amplitude_m, "length")
    n = critical_crowds(scenario, amplitude=amplitude, method=args.damping_method)
    weight = (span.mean_square_uniform() if crowd == "crossing" else
              span.mean_square(_standing_positions(scenario)))
    modes = []
    for k, m in enumerate(span.modes):
        nk = float(n[k])
        modes.append({
            "mode": m.name, "n_crit": nk if math.isfinite(nk) else None,
            "frequency_hz": m.frequency.value, "damping_ratio": m.damping_ratio.value,
            "modal_mass_kg": m.modal_mass.value, "mean_square_shape": float(weight[k]),
            "sources": {"frequency": m.frequency.to_dict(),
                        "damping_ratio": m.damping_ratio.to_dict(),
                        "modal_mass": m.modal_mass.to_dict(),
                        "shape": {"form": m.shape.describe(), "basis": m.shape_basis,
                                  "source": m.shape_source}}})
    out = {"walker": model.name, "span": span.name, "method": "damping",
           "damping_method": args.damping_method, "crowd": crowd,
           "amplitude_m": args.amplitude_m, "modes": modes,
           "duration": scenario.run.duration, "seed": scenario.crowd.seed,
           "walker_settings": scenario.walker.to_dict()}
    if args.json:
        _print_json(out)
        return 0
    where = {"crossing": "crossing the whole span (<phi_k^2> its average along the span)",
             "midspan": "standing at mid-span", "spread": "standing spread evenly along it"}
    print(f"{model.name} on {span.title}: walkers {where[crowd]}; damping per walker "
          f"({args.damping_method}) at each mode's frequency, deck amplitude "
          f"{args.amplitude_m:g} m")
    for r in modes:
        nk = "none (the walkers damp it)" if r["n_crit"] is None else f"{r['n_crit']:.4g}"
        print(f"    {r['mode']}: {r['frequency_hz']:.4g} Hz, damping ratio "
              f"{100 * r['damping_ratio']:.3g} %, modal mass {r['modal_mass_kg']:.4g} kg, "
              f"<phi^2> = {r['mean_square_shape']:.3g}: critical crowd N = {nk}")
    return 0


def _standing_positions(scenario):
    return deck.span_walkers(scenario, scenario.crowd.groups).positions[:, 0]


def _add_walker_options(p: argparse.ArgumentParser, duration: float) -> None:
    p.add_argument("--walker", help="walker model (see `mjbridge walkers`; default the "
                                    "scenario's, biped)")
    p.add_argument("--scenario", type=Path, help="scenario file giving the walker's settings")
    p.add_argument("--preset", help="named parameter set (see `mjbridge presets`)")
    p.add_argument("--duration", type=float,
                   help=f"simulated time [time units of 0.319 s] (default the scenario file's, "
                        f"else {duration:g})")
    p.add_argument("--seed", type=int, help="random seed (walkers drawn from their spreads)")
    p.add_argument("--engine", help="engine of the walker's runs (default the scenario's; "
                                    "`mjbridge walkers` lists each model's)")
    p.add_argument("--body", help="body model of the biped on the mujoco engine (see `mjbridge "
                                  "bodies`; implies --engine mujoco)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Add ``walkers``, ``damping`` and ``critical`` to ``mjbridge``'s subparsers."""
    w = sub.add_parser("walkers", help="list the walker models, their parameters and engines")
    w.add_argument("--json", action="store_true", help="print JSON")
    w.set_defaults(func=_cmd_walkers)

    amp = _in_range("--amplitude-m", MIN_AMPLITUDE_M, MAX_AMPLITUDE_M, "m")
    freq = _in_range("--bridge-frequency-hz", MIN_FREQUENCY_HZ, MAX_FREQUENCY_HZ, "Hz")
    d = sub.add_parser("damping", help="damping and added mass per walker on a moving deck")
    d.add_argument("--bridge-frequency-hz", type=freq, required=True,
                   help="deck frequency [Hz]")
    d.add_argument("--amplitude-m", type=amp, default=0.0025,
                   help="deck amplitude [m] (default 0.0025)")
    d.add_argument("--method", choices=METHODS_DAMPING, default="simulation",
                   help="simulation (default) or closed-form (where the model's source has one)")
    _add_walker_options(d, DAMPING_DURATION)
    d.set_defaults(func=_cmd_damping)

    m0, f0, z0 = _default_deck()
    c = sub.add_parser("critical", help="critical number of walkers that makes a deck sway")
    c.add_argument("--bridge-mass-kg", type=_in_range("--bridge-mass-kg", MIN_DECK_MASS_KG,
                                                      MAX_DECK_MASS_KG, "kg"),
                   help=f"modal mass [kg] (default {m0:g}, Millennium Bridge north span)")
    c.add_argument("--bridge-frequency-hz", type=freq,
                   help=f"natural frequency [Hz] (default {f0:.4g})")
    c.add_argument("--bridge-damping-ratio", type=_ratio,
                   help=f"damping ratio [1] (default {z0:.4g})")
    c.add_argument("--method", choices=METHODS, default="damping",
                   help="damping (default): N = B / -c; floquet: multipliers of identical "
                        "walkers; simulation: smallest growing crowd")
    c.add_argument("--phases", choices=PHASES,
                   help="floquet: splay (footfalls spread over the step) or in-step (default "
                        "the model's first; `mjbridge walkers` lists each model's)")
    c.add_argument("--amplitude-m", type=amp, default=0.0025,
                   help="damping: deck amplitude of the measurement [m] (default 0.0025)")
    c.add_argument("--damping-method", choices=METHODS_DAMPING, default="simulation",
                   help="damping: the damping's own method (simulation or closed-form)")
    c.add_argument("--groups", type=_groups,
                   help="simulation: the crowd as P groups of N/P identical walkers, or `each` "
                        "(every walker its own, drawn from the model's spreads; default the "
                        "scenario's P)")
    c.add_argument("--resolution", type=_whole("--resolution", 1), default=1,
                   help="simulation: bisection stops at this many walkers (default 1)")
    c.add_argument("--span", help="span preset (see `mjbridge spans`): each mode's critical "
                                  "crowd, the damping per walker at its frequency weighted by "
                                  "<phi_k^2> (--method damping; the preset gives the deck)")
    c.add_argument("--crowd", choices=SPAN_CROWDS,
                   help="--span: walkers crossing the whole span (default; <phi_k^2> averaged "
                        "along it), or standing at mid-span or spread evenly (P groups)")
    _add_walker_options(c, CRITICAL_DURATION)
    c.set_defaults(func=_cmd_critical)

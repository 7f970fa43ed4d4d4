"""One experiment per result of Joshi & Srinivasan (2018), all on the one sweep runner.

Each experiment builds its sweep points, runs them (in parallel, cached), reduces them to the
data of its figure and a few headline numbers, and returns that as a JSON-able dict; the caller
saves it and draws the figure from the saved data (:mod:`mjbridge.experiments.figures`).
``quick`` runs use coarse grids and short runs so that the whole set takes minutes.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from mjbridge import guidelines, units, walkers
from mjbridge.analysis import critical as cr
from mjbridge.analysis.critical import DAMPING_AMPLITUDE
from mjbridge.analysis.floquet import floquet
from mjbridge.errors import MjbridgeError
from mjbridge.experiments import stander
from mjbridge.experiments.sweep import point_key, run_sweep
from mjbridge.experiments.workers import (
    critical_point,
    damping_point,
    floquet_point,
    simulate_point,
)
from mjbridge.limits import check_run
from mjbridge.onset import REST_RMS
from mjbridge.params import SPEED_RELATIONS, Gains, Scenario, SurfaceParams
from mjbridge.presets import preset


@dataclass(frozen=True)
class Context:
    """How to run: quick or full, parallel jobs, cache folder, progress bars, base preset."""

    quick: bool = False
    preset: str = "paper"
    jobs: int = 1
    cache_dir: Path | None = None
    progress: bool = False


def _base(ctx: Context, **updates) -> Scenario:
    return preset(ctx.preset).with_updates(updates)


def _sweep(ctx: Context, name: str, worker, points, on_error: str = "raise"):
    return run_sweep(name, worker, points, jobs=ctx.jobs, cache_dir=ctx.cache_dir,
                     progress=ctx.progress, on_error=on_error)


def _pt(scenario: Scenario, **extra) -> dict:
    return {"scenario": scenario.to_dict(), **extra}


def _onset(ns, regimes):
    """First N that is not at rest, and the periodic threshold (:func:`_periodic_threshold`)."""
    t = _periodic_threshold(ns, regimes)
    return t["onset_N"], t["periodic_from_N"]


# --------------------------------------------------------------------------- bridge
def fig2a(ctx: Context) -> dict:
    """Steady state independent of the number of simulated groups P."""
    duration = 600.0 if ctx.quick else 1500.0
    ns, ps = (80, 240, 400), (2, 4, 6, 80)
    pts = [_pt(_base(ctx, **{"crowd.pedestrians": n, "crowd.groups": p, "run.duration": duration}),
               series=["bridge_x"], series_step=0.5, series_until=180.0)
           for n in ns for p in ps]
    res = _sweep(ctx, "fig2a", simulate_point, pts)
    table = {}
    for i, (n, p) in enumerate((n, p) for n in ns for p in ps):
        table.setdefault(str(n), {})[str(p)] = res[i]
    head = {}
    for n in ns:
        rms = [table[str(n)][str(p)]["bridge_rms"] for p in ps]
        head[f"N{n}_rms_by_P"] = dict(zip(map(str, ps), rms, strict=True))
        head[f"N{n}_rms_spread"] = (max(rms) - min(rms)) / max(np.mean(rms), 1e-12)
        head[f"N{n}_regimes"] = [table[str(n)][str(p)]["regime"] for p in ps]
    return {"headline": head, "runs": table, "duration": duration}


def fig2b(ctx: Context) -> dict:
    """Steady-state bridge RMS against N with the three regimes."""
    duration = 800.0 if ctx.quick else 1500.0
    ns = list(range(50, 401, 50)) if ctx.quick else list(range(10, 401, 10))
    pts = [_pt(_base(ctx, **{"crowd.pedestrians": n, "crowd.groups": 4, "run.duration": duration}))
           for n in ns]
    res = _sweep(ctx, "fig2b", simulate_point, pts)
    regimes = [r["regime"] for r in res]
    onset, periodic_from = _onset(ns, regimes)
    head = {"onset_N": onset, "periodic_from_N": periodic_from,
            "rms_N400": res[-1]["bridge_rms"], "max_rms": max(r["bridge_rms"] for r in res),
            "regime_counts": {k: regimes.count(k) for k in sorted(set(regimes))}}
    return {"headline": head, "N": ns, "rms": [r["bridge_rms"] for r in res],
            "regime": regimes, "duration": duration}


def fig2cd(ctx: Context) -> dict:
    """Bridge motion and order parameter: identical vs non-identical walkers (P = 8)."""
    duration = 400.0
    ns = (80, 240, 400)
    cases = [(n, sd) for sd in (0.0, 0.02) for n in ns]
    pts = [_pt(_base(ctx, **{"crowd.pedestrians": n, "crowd.groups": 8, "crowd.frequency_sd": sd,
                        "run.duration": duration}),
               series=["bridge_x", "order_parameter"], series_step=0.5) for n, sd in cases]
    res = _sweep(ctx, "fig2cd", simulate_point, pts)
    runs, head = {}, {}
    for (n, sd), r in zip(cases, res, strict=True):
        key = f"{'identical' if sd == 0 else 'nonidentical'}_N{n}"
        runs[key] = r
        head[key] = {"rms": r["bridge_rms"], "order_mean": r["order_parameter_mean"],
                     "regime": r["regime"], "fallen": r["fallen"]}
        series = r["series"]
        r_t = np.asarray(series["order_parameter"])
        synced = np.flatnonzero(r_t > 0.95)
        head[key]["time_to_order_0.95"] = float(series["t"][synced[0]]) if synced.size else None
    # longer runs: does N = 240 synchronise at all, and how often do non-identical groups fall?
    long = [_pt(_base(ctx, **{"crowd.pedestrians": 240, "crowd.groups": 8,
                              "run.duration": 1500.0}))]
    long += [_pt(_base(ctx, **{"crowd.pedestrians": 400, "crowd.groups": 8,
                               "crowd.frequency_sd": 0.02, "crowd.seed": s,
                               "run.duration": duration})) for s in range(5)]
    extra = _sweep(ctx, "fig2cd", simulate_point, long)
    head["identical_N240_1500"] = {"order_mean": extra[0]["order_parameter_mean"],
                                   "rms": extra[0]["bridge_rms"], "regime": extra[0]["regime"]}
    head["nonidentical_N400_seeds"] = [{"seed": s, "fell": bool(r["fallen"]),
                                        "rms": r["bridge_rms"],
                                        "order_mean": r["order_parameter_mean"]}
                                       for s, r in zip(range(5), extra[1:], strict=True)]
    return {"headline": head, "runs": runs, "duration": duration}


def fig2e(ctx: Context) -> dict:
    """Metabolic cost per unit distance, step by step, N = 80, 240, 400 (P = 8)."""
    duration = 400.0
    ns = (80, 240, 400)
    pts = [_pt(_base(ctx, **{"crowd.pedestrians": n, "crowd.groups": 8, "run.duration": duration}),
               extras=["metabolic"]) for n in ns]
    pts.append(_pt(_base(ctx, **{"surface.kind": "ground", "run.duration": duration}),
                   extras=["metabolic"]))
    res = _sweep(ctx, "fig2e", simulate_point, pts)
    runs = {str(n): r["metabolic"] for n, r in zip(ns, res[:3], strict=True)}
    runs["ground"] = res[-1]["metabolic"]
    head = {}
    for key, m in runs.items():
        tail = m["cost"][-50:]
        head[f"cost_{key}"] = float(np.mean(tail)) if tail else None
    if head.get("cost_400") and head.get("cost_80"):
        head["increase_400_vs_80"] = head["cost_400"] / head["cost_80"] - 1.0
    head["parts_400"] = {k: runs["400"][k] for k in ("rest", "work", "swing", "force")}
    head["parts_80"] = {k: runs["80"][k] for k in ("rest", "work", "swing", "force")}
    head["step_width_80"] = res[0]["step_width"]["mean"]
    head["step_width_400"] = res[2]["step_width"]["mean"]
    return {"headline": head, "runs": runs}


def figS1(ctx: Context) -> dict:
    """Orbit diagram: bridge peaks over the last 20 s against N, identical and non-identical."""
    duration = 800.0 if ctx.quick else 1500.0
    ns = list(range(50, 401, 50)) if ctx.quick else list(range(10, 401, 10))
    cases = [(n, sd) for sd in (0.0, 0.02) for n in ns]
    pts = [_pt(_base(ctx, **{"crowd.pedestrians": n, "crowd.groups": 8, "crowd.frequency_sd": sd,
                        "run.duration": duration})) for n, sd in cases]
    res = _sweep(ctx, "figS1", simulate_point, pts)
    out = {"identical": {}, "nonidentical": {}}
    for (n, sd), r in zip(cases, res, strict=True):
        out["identical" if sd == 0 else "nonidentical"][str(n)] = {
            "peaks": r["orbit_peaks"], "regime": r["regime"], "rms": r["bridge_rms"]}
    head = {}
    for key in out:
        regimes = [out[key][str(n)]["regime"] for n in ns]
        onset, periodic_from = _onset(ns, regimes)
        head[key] = {"onset_N": onset, "periodic_from_N": periodic_from}
    return {"headline": head, "N": ns, "orbits": out, "duration": duration}


def figS2(ctx: Context) -> dict:
    """Falls with zero and with sign-reversed gains (N = 400, P = 1, bridge 1e-4)."""
    pts = []
    for scale in (0.0, -1.0):
        sc = _base(ctx, **{"crowd.pedestrians": 400, "crowd.groups": 1, "run.duration": 100.0,
                      "run.sample_interval": 0.05})
        sc = sc.replace(gains=Gains().scaled(scale))
        pts.append(_pt(sc, series=["body_x", "body_y", "body_z"], series_step=0.05,
                       extras=["steps"]))
    res = _sweep(ctx, "figS2", simulate_point, pts)
    runs = {"zero": res[0], "reversed": res[1]}
    head = {k: {"steps_to_fall": r["footsteps"],
                "fall": r["fallen"][0] if r["fallen"] else None} for k, r in runs.items()}
    head["reversed_sooner"] = (bool(res[0]["fallen"]) and bool(res[1]["fallen"])
                               and res[1]["footsteps"] < res[0]["footsteps"])
    return {"headline": head, "runs": runs}


def figS3(ctx: Context) -> dict:
    """Steady state independent of the initial bridge perturbation and of biped phases."""
    duration = 600.0 if ctx.quick else 1500.0
    cases = [(p, x0, seed) for p in (1, 4) for x0 in (1e-2, 1e-4, 1e-9) for seed in (1,)]
    cases += [(4, 1e-4, seed) for seed in (2, 3)]
    pts = [_pt(_base(ctx, **{"crowd.pedestrians": 400, "crowd.groups": p, "crowd.seed": seed,
                        "surface.bridge.initial_displacement": x0, "run.duration": duration}),
               series=["bridge_x", "order_parameter"], series_step=0.5, series_until=350.0)
           for p, x0, seed in cases]
    res = _sweep(ctx, "figS3", simulate_point, pts)
    runs = {f"P{p}_x{x0:g}_seed{seed}": r for (p, x0, seed), r in zip(cases, res, strict=True)}
    rms = [r["bridge_rms"] for r in res]
    head = {"rms": {k: r["bridge_rms"] for k, r in runs.items()},
            "rms_spread": (max(rms) - min(rms)) / np.mean(rms),
            "order_final": {k: r["order_parameter_final"] for k, r in runs.items()}}
    for key, r in runs.items():
        series = np.abs(np.asarray(r["series"]["bridge_x"]))
        t = np.asarray(r["series"]["t"])
        above = np.flatnonzero(series > 0.5 * r["bridge_rms"] * math.sqrt(2))
        head.setdefault("onset_time", {})[key] = float(t[above[0]]) if above.size else None
    return {"headline": head, "runs": runs}


def _periodic_threshold(ns, regimes):
    """The paper's S4/S5 quantity on a grid of N: the smallest N from which the steady motion is
    two-step periodic (the orbit-diagram rule of :func:`mjbridge.analysis.measures.
    classify_regime`): every larger N up to the first fall periodic. Also the first N in motion
    and the first N at which a biped fell (a fall ends the grid: no steady state above it), and
    the first periodic N below that fall (shown beside the threshold, not used by a verdict)."""
    fell = next((n for n, r in zip(ns, regimes, strict=True) if r == "fell"), None)
    walked = [(n, r) for n, r in zip(ns, regimes, strict=True) if fell is None or n < fell]
    onset = next((n for n, r in walked if r != "rest"), None)
    periodic_from = None
    for n, r in reversed(walked):
        if r != "periodic":
            break
        periodic_from = n
    first = next((n for n, r in walked if r == "periodic"), None)
    return {"periodic_from_N": periodic_from, "onset_N": onset, "fell_from_N": fell,
            "first_periodic_N": first}


def _threshold_grid(paper_n: float, quick: bool) -> list[float]:
    """N at 10 % steps of the paper's N from half of it to 1.5 times it, with 0.2, 0.3 and 0.4
    of it below for the onset of motion (quick: 25 % steps)."""
    fractions = ((0.25, 0.5, 0.75, 1.0, 1.25, 1.5) if quick else
                 (0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5))
    return [round(paper_n * q, 6) for q in fractions]


def _thresholds(ctx: Context, name: str, settings: dict[str, tuple[Scenario, float]],
                duration: float) -> dict:
    """Periodic threshold, onset and regimes along N of each setting (label -> (scenario, the
    paper's N)), P = 4, on :func:`_threshold_grid`."""
    out = {}
    for label, (sc, paper_n) in settings.items():
        grid = _threshold_grid(paper_n, ctx.quick)
        res = _sweep(ctx, name, simulate_point,
                     [_pt(sc.with_updates({"crowd.pedestrians": n, "crowd.groups": 4,
                                           "run.duration": duration})) for n in grid])
        regimes = [r["regime"] for r in res]
        out[label] = {"paper_N": paper_n, "N": grid, "regime": regimes,
                      "rms": [r["bridge_rms"] for r in res],
                      "peaks": [r["orbit_peaks"] for r in res],
                      "regime_at_paper_N": regimes[grid.index(paper_n)],
                      **_periodic_threshold(grid, regimes)}
    return out


# Fig. S4a: k2 and the N of its periodic panel.
S4_K2 = {"k2=1.9": (1.9, 450.0), "nominal": (2.0, 400.0), "k2=2.1": (2.1, 360.0)}


def figS4(ctx: Context) -> dict:
    """Gain sensitivity: each gain varied as in paper Fig. S4; for k2 the periodic threshold."""
    duration = 600.0 if ctx.quick else 1500.0
    base = Gains()
    cases = [("nominal", base, 400), ("k2=1.9", Gains(1, 1.9, 2, -0.5), 450),
             ("k2=2.1", Gains(1, 2.1, 2, -0.5), 360), ("k3=1.9", Gains(1, 2, 1.9, -0.5), 400),
             ("k3=2.1", Gains(1, 2, 2.1, -0.5), 400), ("k1=0.9", Gains(0.9, 2, 2, -0.5), 400),
             ("k1=1.1", Gains(1.1, 2, 2, -0.5), 400), ("k4=-0.4", Gains(1, 2, 2, -0.4), 400),
             ("k4=-0.6", Gains(1, 2, 2, -0.6), 400)]
    pts = [_pt(_base(ctx, **{"crowd.pedestrians": n, "crowd.groups": 4, "run.duration": duration})
               .replace(gains=g), series=["bridge_x"], series_step=0.5, series_until=350.0)
           for _, g, n in cases]
    res = _sweep(ctx, "figS4", simulate_point, pts)
    fl = _sweep(ctx, "figS4-floquet", floquet_point,
                [_pt(_base(ctx, **{"surface.kind": "ground"}).replace(gains=g))
                 for _, g, _ in cases])
    runs = {name: {**r, "N": n, "ground_max_abs": f.get("max_abs")}
            for (name, _, n), r, f in zip(cases, res, fl, strict=True)}
    head = {name: {"N": r["N"], "rms": r["bridge_rms"], "regime": r["regime"],
                   "ground_max_abs": r["ground_max_abs"]} for name, r in runs.items()}
    # the paper's quantity: the N from which the bridge settles into two-step periodic motion
    thr = _thresholds(ctx, "figS4-threshold", {
        label: (_base(ctx).replace(gains=Gains(1, k2, 2, -0.5)), n)
        for label, (k2, n) in S4_K2.items()}, duration)
    head["thresholds"] = {k: {key: v[key] for key in ("paper_N", "periodic_from_N", "onset_N",
                                                      "fell_from_N", "regime_at_paper_N",
                                                      "first_periodic_N")}
                          for k, v in thr.items()}
    return {"headline": head, "runs": runs, "thresholds": thr}


# Fig. S5: speed and the N of its panel; the lowest stable speed (S5d); the candidate relations
# between speed and step frequency scanned on rigid ground.
S5_SPEEDS = {"0.28": 600.0, "0.29": 500.0, "0.30": 400.0, "0.31": 300.0, "0.32": 250.0,
             "0.36": 80.0}
PAPER_LOWEST_STABLE_SPEED = 0.28
RELATION_SPEEDS = (0.20, 0.40, 0.01)  # rigid-ground scan: first, last, step [sqrt(g l0)]
RELATION_BISECTIONS = 4  # halvings of the grid step at the edge of stability (0.01 / 16)
# Beside the chosen relation, the S5 thresholds also under the geometric candidate whose lowest
# stable speed (0.2825) just misses the paper's: how much the choice matters.
S5_COMPARE = ("fixed-length",)


def _relation_scan(ctx: Context) -> dict:
    """Largest rigid-ground step multiplier against speed under every speed relation, and its
    lowest stable speed: the lower edge of the run of stable grid speeds that holds v = 0.3,
    refined by bisection (None: stable down to the scan's first speed)."""
    lo, hi, step = RELATION_SPEEDS
    speeds = np.round(np.arange(lo, hi + step / 2, step), 4).tolist()
    ground = _base(ctx, **{"surface.kind": "ground"})

    def at(relation, vs):
        sc = ground.with_updates({"biped.speed_relation": relation})
        pts = [_pt(sc.with_updates({"biped.speed": v})) for v in vs]
        return [(f.get("max_abs"), p["scenario"]["biped"]["step_frequency"])
                for f, p in zip(_sweep(ctx, "figS5-relations", floquet_point, pts), pts,
                                strict=True)]

    def stable(m):
        return m is not None and m < 1.0

    out = {}
    for name, rel in SPEED_RELATIONS.items():
        rows = at(name, speeds)
        i0 = speeds.index(0.3)
        i = i0
        while i > 0 and stable(rows[i - 1][0]):
            i -= 1
        lowest = None
        if i > 0 and stable(rows[i0][0]):
            a, b = speeds[i - 1], speeds[i]  # unstable, stable
            for _ in range(RELATION_BISECTIONS):
                mid = round(0.5 * (a + b), 8)
                if stable(at(name, [mid])[0][0]):
                    b = mid
                else:
                    a = mid
            lowest = b
        out[name] = {"length_exponent": rel.length_exponent, "source": rel.source,
                     "speeds": speeds, "max_abs": [m for m, _ in rows],
                     "step_frequency": [f for _, f in rows], "lowest_stable_speed": lowest,
                     "resolution": step / 2**RELATION_BISECTIONS}
    return out


def pick_relation(scan: dict) -> tuple[str, bool]:
    """The speed relation of the S5 runs, by the rule stated in REPRODUCTION.md before the runs:
    a relation passes when its lowest stable speed v* lies in (0.27, 0.28] (paper S5d: stable
    "for speeds as low as 0.28", its speeds given to 0.01); of several, or if none passes, the
    one whose v* is nearest 0.28. Returns the name and whether it passed."""
    def miss(name):
        v = scan[name]["lowest_stable_speed"]
        return math.inf if v is None else abs(v - PAPER_LOWEST_STABLE_SPEED)

    def passes(name):
        v = scan[name]["lowest_stable_speed"]
        return v is not None and PAPER_LOWEST_STABLE_SPEED - 0.01 < v <= PAPER_LOWEST_STABLE_SPEED

    passing = [name for name in scan if passes(name)]
    best = min(passing or scan, key=miss)
    return best, bool(passing)


def figS5(ctx: Context) -> dict:
    """Speed sensitivity: the speed relation that makes the biped stable only down to 0.28, then
    the periodic threshold at each of the paper's speeds under it."""
    duration = 600.0 if ctx.quick else 1500.0
    scan = _relation_scan(ctx)
    relation, passed = pick_relation(scan)
    walker = _base(ctx, **{"biped.speed_relation": relation})

    def speeds_under(rel):
        w = _base(ctx, **{"biped.speed_relation": rel})
        return _thresholds(ctx, "figS5-threshold",
                           {v: (w.with_updates({"biped.speed": float(v)}), n)
                            for v, n in S5_SPEEDS.items()}, duration)

    thr = speeds_under(relation)
    compare = {rel: speeds_under(rel) for rel in S5_COMPARE if rel != relation}
    gait = {v: walker.with_updates({"biped.speed": float(v)}).biped.step_frequency
            for v in S5_SPEEDS}
    # the paper's panels b-d: bridge motion at each (speed, N) pair
    pts = [_pt(walker.with_updates({"biped.speed": float(v), "crowd.pedestrians": n,
                                    "crowd.groups": 4, "run.duration": duration}),
               series=["bridge_x"], series_step=0.5, series_until=400.0)
           for v, n in S5_SPEEDS.items()]
    res = _sweep(ctx, "figS5", simulate_point, pts)
    runs = {f"v{v}_N{n:g}": r for (v, n), r in zip(S5_SPEEDS.items(), res, strict=True)}
    head = {"relation": relation, "relation_passed": passed,
            "lowest_stable_speed": {k: r["lowest_stable_speed"] for k, r in scan.items()},
            "step_frequency": gait,
            "thresholds": {k: {key: v[key] for key in ("paper_N", "periodic_from_N", "onset_N",
                                                       "fell_from_N", "regime_at_paper_N",
                                                       "first_periodic_N")}
                           for k, v in thr.items()},
            "runs": {k: {"rms": r["bridge_rms"], "regime": r["regime"],
                         "fallen": bool(r["fallen"])} for k, r in runs.items()},
            "compare": {rel: {k: {key: v[key] for key in ("paper_N", "periodic_from_N",
                                                          "onset_N", "fell_from_N",
                                                          "regime_at_paper_N",
                                                          "first_periodic_N")}
                              for k, v in t.items()} for rel, t in compare.items()}}
    return {"headline": head, "runs": runs, "relations": scan, "thresholds": thr,
            "compare": compare}


# --------------------------------------------------------------------------- treadmill
def _circular_range(deg):
    """Smallest arc [start, end] (degrees, end may exceed 360) containing all angles."""
    if not deg:
        return None
    a = np.sort(np.mod(deg, 360.0))
    gaps = np.diff(np.concatenate([a, [a[0] + 360.0]]))
    i = int(np.argmax(gaps))
    start = a[(i + 1) % a.size]
    end = a[i]
    if end < start:
        end += 360.0
    return [float(start), float(end)]


def _treadmill(ctx, a, w, duration, speed=0.3):
    return _base(ctx, **{"surface.kind": "treadmill", "surface.treadmill.amplitude": a,
                    "surface.treadmill.frequency": w, "biped.speed": speed,
                    "run.duration": duration})


def _tm_summary(r):
    return {k: r.get(k) for k in ("lock", "stride_phase", "phase_difference", "lock_resultant")} | {
        "net_work": (r.get("work") or {}).get("work"), "fell": bool(r["fallen"]),
        "damping": (r.get("coefficients") or {}).get("damping"),
        "mass": (r.get("coefficients") or {}).get("mass")}


def fig2fg(ctx: Context) -> dict:
    """Shaken treadmill: phase difference against amplitude and frequency; the full map."""
    duration = 500.0 if ctx.quick else 800.0
    amps = np.round(np.arange(0.005, 0.0801, 0.01 if ctx.quick else 0.005), 4).tolist()
    freqs = np.round(np.arange(0.26, 0.3401, 0.01 if ctx.quick else 0.005), 4).tolist()
    # The amplitude sweep is detuned from the walkers' own stride frequency f/2 = 0.3: at
    # exactly 0.3 any stable walker keeps a fixed phase to the treadmill without entraining.
    # 0.29 is the centre of the paper's frequency axis (Fig. 2g: 0.27-0.31).
    w0, a0 = 0.29, 0.04
    by_amp = [_tm_summary(r) for r in _sweep(
        ctx, "fig2fg", simulate_point,
        [_pt(_treadmill(ctx, a, w0, duration), extras=["treadmill"]) for a in amps])]
    by_freq = [_tm_summary(r) for r in _sweep(
        ctx, "fig2fg", simulate_point,
        [_pt(_treadmill(ctx, a0, w, duration), extras=["treadmill"]) for w in freqs])]
    map_amps = amps[::2] if ctx.quick else amps[::2]
    map_freqs = freqs[::2] if ctx.quick else freqs
    grid = _sweep(ctx, "fig2fg", simulate_point,
                  [_pt(_treadmill(ctx, a, w, duration), extras=["treadmill"])
                   for a in map_amps for w in map_freqs])
    grid = [_tm_summary(r) for r in grid]

    def window(xs, rows):
        locked = [x for x, r in zip(xs, rows, strict=True) if r["lock"] == "locked"]
        return [min(locked), max(locked)] if locked else None

    locked_rows = [r for r in by_amp + by_freq + grid if r["lock"] == "locked"]
    panel_locked = [r for r in by_amp + by_freq if r["lock"] == "locked"]
    phases = _circular_range([r["stride_phase"] for r in panel_locked
                              if r["stride_phase"] is not None])
    works = [r["net_work"] for r in locked_rows if r["net_work"] is not None]
    fell_amp = [a for a, r in zip(amps, by_amp, strict=True) if r["fell"]]
    head = {"lock_amplitudes_at_W0": window(amps, by_amp),
            "lock_frequencies_at_A0": window(freqs, by_freq),
            "fall_amplitude_at_W0": min(fell_amp) if fell_amp else None,
            "W0": w0, "A0": a0,
            "locked_phase_range_deg": phases,
            "locked_points": len(locked_rows),
            "locked_with_positive_net_work": sum(1 for w in works if w > 0),
            "max_net_work_locked": max(works) if works else None}
    return {"headline": head, "amplitudes": amps, "frequencies": freqs, "by_amplitude": by_amp,
            "by_frequency": by_freq, "map_amplitudes": map_amps, "map_frequencies": map_freqs,
            "map": grid, "W0": w0, "A0": a0, "duration": duration}


def _grf_peaks(r):
    t = np.asarray(r["series"]["t"])
    grf = np.asarray(r["series"]["grf"])
    sel = t >= 100.0
    x = grf[sel] - grf[sel].mean()
    n = 16 * x.size
    spec = np.abs(np.fft.rfft(x * np.hanning(x.size), n))
    freq = np.fft.rfftfreq(n, float(t[1] - t[0]))
    band = np.flatnonzero((freq > 0.05) & (freq < 0.6))
    peaks = [i for i in band[1:-1] if spec[i] > spec[i - 1] and spec[i] >= spec[i + 1]]
    peaks = sorted(peaks, key=lambda i: -spec[i])[:2]
    return {"lock": r.get("lock"), "fell": bool(r["fallen"]),
            "grf_peak_frequencies": [float(freq[i]) for i in peaks],
            "second_to_first_peak": float(spec[peaks[1]] / spec[peaks[0]]) if len(peaks) > 1
            else 0.0}


def figS6(ctx: Context) -> dict:
    """Lateral ground reaction force on a shaken treadmill (v = 0.5, A = 0.01, W = 0.3).

    At the crowd preset's f = 0.6 the walker's stride frequency is exactly the treadmill's, so
    a second case with f = 0.66 (stride 0.33, off the treadmill frequency) is run beside it.
    """
    cases = {"f0.6": 0.6, "f0.66": 0.66}
    pts = [_pt(_treadmill(ctx, 0.01, 0.3, 400.0, speed=0.5).with_updates(
        {"run.sample_interval": 0.05, "biped.step_frequency": f}),
        series=["grf", "bridge_x"], series_step=0.05, extras=["treadmill"])
        for f in cases.values()]
    res = _sweep(ctx, "figS6", simulate_point, pts)
    head = {k: _grf_peaks(r) for k, r in zip(cases, res, strict=True)}
    return {"headline": head, "runs": dict(zip(cases, res, strict=True))}


# --------------------------------------------------------------------------- stander
def figS7(ctx: Context) -> dict:
    """The impulsively stabilised inverted-pendulum stander on the bridge."""
    st = stander.Stander()
    thr = stander.threshold(st)
    sims = {str(n): stander.simulate(n, periods=90) for n in (200, 300)}
    ns = np.arange(10, 501, 10).tolist()
    head = {"threshold_N": thr, "gains": list(st.gains()),
            "max_multiplier_200": stander.max_multiplier(200, st),
            "max_multiplier_300": stander.max_multiplier(300, st)}
    return {"headline": head, "sims": sims, "N": ns,
            "max_multiplier": [stander.max_multiplier(n, st) for n in ns]}


# --------------------------------------------------------------------------- beyond
def damping(ctx: Context) -> dict:
    """Equivalent lateral damping and mass of one walker; predicted critical crowd size."""
    duration = 500.0 if ctx.quick else 1000.0
    freqs = np.round(np.arange(0.24, 0.4001, 0.02 if ctx.quick else 0.01), 4).tolist()
    amps = [0.005, 0.01, 0.02, 0.04] if ctx.quick else [0.0025, 0.005, 0.01, 0.02, 0.03, 0.04]
    rows = _sweep(ctx, "damping", simulate_point,
                  [_pt(_treadmill(ctx, a, w, duration), extras=["treadmill"])
                   for a in amps for w in freqs])
    table = [_tm_summary(r) | {"A": a, "W": w}
             for (a, w), r in zip(((a, w) for a in amps for w in freqs), rows, strict=True)]
    b = _base(ctx).surface.bridge
    f_n = b.natural_frequency
    small = [r for r in table if r["A"] == min(amps) and r["damping"] is not None]
    ws = np.array([r["W"] for r in small])
    cs = np.array([r["damping"] for r in small])
    c_at_fn = float(np.interp(f_n, ws, cs)) if ws.size else float("nan")
    n_crit = -b.damping / c_at_fn if c_at_fn < 0 else None
    head = {"bridge_frequency": f_n, "damping_at_bridge_frequency": c_at_fn,
            "damping_at_bridge_frequency_si": units.to_si(c_at_fn, "damping"),
            "predicted_critical_N": n_crit, "amplitude_used": min(amps),
            "bridge_damping": b.damping}
    return {"headline": head, "table": table, "frequencies": freqs, "amplitudes": amps}


# --------------------------------------------------------------------------- Arup's crowd test
# Arup's crowd test on the Millennium Bridge's north span, December 2000 (Dallard et al., "The
# London Millennium Footbridge", The Structural Engineer 79(22), 2001; Arup's account of the test,
# arup.com/MillenniumBridge/challenge/results.html): "starts with around 50 walkers, further
# walkers are added to the span in groups of around 10 people"; the test ran from about 300 s to
# about 1400 s; "stable with 156 people but with just 10 more people the movements increase
# suddenly".
ARUP_START = 50
ARUP_GROUP = 10
ARUP_STABLE_N = 156
ARUP_ONSET_N = ARUP_STABLE_N + 10
# The interval between groups is not stated. From the account: (1400 s - 300 s) for the
# (166 - 50) / 10 = 11.6 additions, i.e. 95 s (298 time units).
ARUP_INTERVAL_S = (1400.0 - 300.0) / ((ARUP_ONSET_N - ARUP_START) / ARUP_GROUP)
# Amplitude of the equivalent-damping measurement behind the linear prediction (the damping
# experiment's smallest, A = 2.5 mm) and its run length.
LINEAR_AMPLITUDE = DAMPING_AMPLITUDE
LINEAR_DURATION = 1000.0


def arup_schedule(final: int) -> tuple[float, int, float]:
    """Arup's ramp to ``final`` walkers: the interval between groups [time units], the groups
    added after the first ``ARUP_START`` and the run's duration, half an interval past the last
    group [time units]."""
    every = ARUP_INTERVAL_S / units.TIME_UNIT_S
    additions = (final - ARUP_START) // ARUP_GROUP
    return every, additions, round((additions + 0.5) * every, 1)


def linear_critical_n(ctx: Context) -> dict:
    """The linear prediction N = -B / c from the walkers' damping c at the bridge frequency.

    The two treadmill frequencies of the damping experiment's grid (step 0.01) around the
    bridge's natural frequency, at its smallest amplitude; the same points as that experiment's.
    """
    b = _base(ctx).surface.bridge
    f_n = b.natural_frequency
    below = math.floor(f_n / 0.01) * 0.01
    freqs = [round(below, 4), round(below + 0.01, 4)]
    rows = _sweep(ctx, "damping", simulate_point,
                  [_pt(_treadmill(ctx, LINEAR_AMPLITUDE, w, LINEAR_DURATION),
                       extras=["treadmill"]) for w in freqs])
    cs = [_tm_summary(r)["damping"] for r in rows]
    if any(c is None for c in cs):
        return {"critical_N": None, "damping": None, "frequencies": freqs}
    c = float(np.interp(f_n, freqs, cs))
    return {"critical_N": -b.damping / c if c < 0 else None, "damping": c, "frequencies": freqs}


def _onsets(res: list[dict]) -> dict:
    """Onset N of ramp runs, by seed and summarised."""
    onsets = [r["onset_pedestrians"] for r in res]
    found = [n for n in onsets if n is not None]
    return {"onset_N_by_seed": onsets,
            "onset_N_mean": float(np.mean(found)) if found else None,
            "onset_N_sd": float(np.std(found, ddof=1)) if len(found) > 1 else None,
            "onset_N_min": min(found) if found else None,
            "onset_N_max": max(found) if found else None,
            "onset_time_by_seed": [r["onset_time"] for r in res],
            "falls_by_seed": [len(r["fallen"]) for r in res]}


def arup(ctx: Context) -> dict:
    """Arup's crowd test: individual walkers added in groups until the bridge starts to sway.

    The paper's biped (``headline``'s top level, its linear prediction from the damping
    experiment's treadmill points) and every other registered walker model on the same ramp,
    deck and seeds (``headline["models"]``), each beside its linear prediction N = B / (-c)
    (:func:`mjbridge.analysis.critical.by_damping` at the deck frequency, with the added-mass
    correction; the closed-form damping where the model has one, else by simulation).
    """
    final = 230 if ctx.quick else 260
    every, additions, duration = arup_schedule(final)
    seeds = list(range(2 if ctx.quick else 5))
    dt = 1.0 if ctx.quick else 0.5

    def ramp(model: str) -> list[dict]:
        pts = [_pt(_base(ctx, **{"walker.model": model,
                                 "walkers.ramp": [ARUP_START, ARUP_GROUP, every],
                                 "run.duration": duration, "run.sample_interval": dt,
                                 "crowd.seed": s}),
                   series=["envelope", "crowd_size"], series_step=2.0) for s in seeds]
        return _sweep(ctx, "arup", simulate_point, pts)

    res = ramp("biped")
    lin = linear_critical_n(ctx)
    head = {**_onsets(res), "seeds": len(seeds), "linear_critical_N": lin["critical_N"],
            "arup_stable_N": ARUP_STABLE_N, "arup_onset_N": ARUP_ONSET_N,
            "start": ARUP_START, "group": ARUP_GROUP, "interval_s": ARUP_INTERVAL_S,
            "interval_time_units": every, "final_N": ARUP_START + additions * ARUP_GROUP}
    b = _base(ctx).surface.bridge
    deck = {"mass": b.mass, "damping": b.damping, "stiffness": b.stiffness}
    rivals, runs = {}, {"biped": res}
    for name in walkers.names():
        if name == "biped":
            continue
        model = walkers.get(name)
        runs[name] = ramp(name)
        method = "closed-form" if model.closed_form else "simulation"
        crit = _sweep(ctx, "arup-linear", critical_point, [{
            "scenario": _base(ctx, **{"walker.model": name, "run.duration": LINEAR_DURATION})
            .to_dict(), "deck": deck, "method": "damping", "damping_method": method}])[0]
        found, n_lin = _onsets(runs[name]), crit.get("n_crit")
        rivals[name] = {**found, "linear_critical_N": n_lin,
                        "linear_critical_N_error": crit.get("error"),
                        "linear_damping_method": method,
                        "onset_over_linear": (found["onset_N_mean"] / n_lin if n_lin and
                                              found["onset_N_mean"] is not None else None),
                        "run_seconds_by_seed": [r.get("wall_seconds") for r in runs[name]]}
    head["models"] = rivals
    return {"headline": head, "runs": res, "model_runs": runs, "linear": lin,
            "duration": duration}


PAPER_MULTIPLIER = 0.4634  # paper, Results: rigid-ground max |Floquet multiplier| at v = 0.3


def _stride_match(ctx: Context) -> float:
    """Step frequency at which the stride map's max |multiplier| is the paper's 0.4634."""

    def gap(f):
        sc = _base(ctx, **{"surface.kind": "ground", "biped.step_frequency": f})
        return floquet(sc, map="stride").max_abs - PAPER_MULTIPLIER

    return float(brentq(gap, 0.58, 0.62, xtol=1e-7))


def stepfreq(ctx: Context) -> dict:
    """The step-frequency question: which setting reproduces which claim."""
    duration = 800.0 if ctx.quick else 1500.0
    fs = np.round(np.arange(0.58, 0.6801, 0.02 if ctx.quick else 0.01), 4).tolist()
    f_stride = _stride_match(ctx)
    fs = sorted(set(fs) | {2.0 / 3.0, f_stride})  # the one-step and the stride-map matches
    fl = _sweep(ctx, "stepfreq-floquet", floquet_point,
                [_pt(_base(ctx, **{"surface.kind": "ground", "biped.step_frequency": f}))
                 for f in fs])
    ns = (100, 200, 400)
    runs = _sweep(ctx, "stepfreq", simulate_point,
                  [_pt(_base(ctx, **{"biped.step_frequency": f, "crowd.pedestrians": n,
                                "crowd.groups": 4, "run.duration": duration}))
                   for f in fs for n in ns])
    rows = []
    for i, f in enumerate(fs):
        crowd = {str(n): runs[i * len(ns) + k] for k, n in enumerate(ns)}
        m = fl[i].get("abs", [])
        rows.append({"f": f, "step_max_abs": fl[i].get("max_abs"),
                     "stride_max_abs": max(m) ** 2 if m else None,
                     **{f"regime_N{n}": crowd[str(n)]["regime"] for n in ns},
                     **{f"rms_N{n}": crowd[str(n)]["bridge_rms"] for n in ns}})
    # options at f = 0.6
    opts = [("default", {}), ("w=0", {"controller.velocity_weight": 0.0}),
            ("w=1", {"controller.velocity_weight": 1.0}),
            ("walking_line", {"controller.x_error_reference": "walking_line"}),
            ("foot_from_body", {"controller.foot_reference": "body"}),
            ("step_end=duration", {"controller.step_end": "duration"}),
            ("measure_at_step_end", {"controller.measure_at": "step_end",
                                     "controller.step_end": "duration"})]
    ofl = _sweep(ctx, "stepfreq-floquet", floquet_point,
                 [_pt(_base(ctx, **{"surface.kind": "ground", **o})) for _, o in opts])
    oruns = _sweep(ctx, "stepfreq", simulate_point,
                   [_pt(_base(ctx, **{"crowd.pedestrians": n, "crowd.groups": 4,
                                 "run.duration": duration, **o})) for _, o in opts for n in ns])
    options = []
    for i, (name, _) in enumerate(opts):
        crowd = {str(n): oruns[i * len(ns) + k] for k, n in enumerate(ns)}
        options.append({"option": name, "step_max_abs": ofl[i].get("max_abs"),
                        **{f"regime_N{n}": crowd[str(n)]["regime"] for n in ns},
                        **{f"rms_N{n}": crowd[str(n)]["bridge_rms"] for n in ns}})

    def closest(key, target):
        ok = [r for r in rows if r[key] is not None]
        return min(ok, key=lambda r: abs(r[key] - target))["f"] if ok else None

    crowd_ok = [r["f"] for r in rows if r["regime_N100"] == "rest"
                and r["regime_N200"] != "rest" and r["regime_N400"] == "periodic"]
    head = {"f_stride_root": f_stride,
            "f_matching_step_multiplier": closest("step_max_abs", 0.4634),
            "f_matching_stride_multiplier": closest("stride_max_abs", 0.4634),
            "f_with_crowd_regimes": crowd_ok}
    return {"headline": head, "rows": rows, "options": options}


def engines(ctx: Context) -> dict:
    """Key scenarios in both engines side by side (analytic and MuJoCo)."""
    cases = {
        "ground_1biped_20steps": _base(ctx, **{"surface.kind": "ground", "crowd.seed": 1,
                                          "run.duration": 34.0}),
        "bridge_P4_N400_100": _base(ctx, **{"crowd.pedestrians": 400, "crowd.groups": 4,
                                       "run.duration": 100.0}),
        "treadmill_A0.02_W0.3_60": _treadmill(ctx, 0.02, 0.3, 60.0),
    }
    if not ctx.quick:
        cases["bridge_P4_N400_1000"] = _base(ctx, **{"crowd.pedestrians": 400, "crowd.groups": 4,
                                                "run.duration": 1000.0})
    pts = [_pt(sc.with_updates({"run.engine": eng}), series=["bridge_x", "body_x", "body_y"],
               series_step=0.1)
           for sc in cases.values() for eng in ("analytic", "mujoco")]
    res = _sweep(ctx, "engines", simulate_point, pts)
    table = {}
    for k, name in enumerate(cases):
        a, m = res[2 * k], res[2 * k + 1]
        n = min(len(a["series"]["t"]), len(m["series"]["t"]))
        dx = max(abs(u - v) for u, v in zip(a["series"]["bridge_x"][:n],
                                            m["series"]["bridge_x"][:n], strict=True))
        db = max(max(abs(u - v) for u, v in zip(a["series"][c][:n], m["series"][c][:n],
                                                strict=True)) for c in ("body_x", "body_y"))
        table[name] = {"max_bridge_x_diff": dx, "max_body_diff": db,
                       "rms_analytic": a["bridge_rms"], "rms_mujoco": m["bridge_rms"],
                       "footsteps": [a["footsteps"], m["footsteps"]],
                       "wall_analytic": a["wall_seconds"], "wall_mujoco": m["wall_seconds"],
                       "regimes": [a["regime"], m["regime"]]}
    fl = _sweep(ctx, "engines-floquet", floquet_point,
                [_pt(_base(ctx, **{"surface.kind": "ground"}), engine=e) for e in ("analytic",
                                                                             "mujoco")])
    head = {"cases": table,
            "ground_floquet_max_abs": [f.get("max_abs") for f in fl],
            "ground_floquet_diff": abs(fl[0]["max_abs"] - fl[1]["max_abs"])
            if "max_abs" in fl[0] and "max_abs" in fl[1] else None}
    return {"headline": head, "runs": {name: [res[2 * k], res[2 * k + 1]]
                                       for k, name in enumerate(cases)}}


def bodies(ctx: Context, models: tuple[str, ...] | None = None) -> dict:
    """Body models of the MuJoCo engine against the point-mass biped: nominal gait, rigid-ground
    multipliers, bridge onset and steady RMS against N (P = 4, each body's gains), and the
    comparison table on the Millennium deck (:func:`body_table`).

    ``models``: those bodies alone, without the walker model's row (``scripts/body_rows.py``
    puts them into a saved table); default every registered body and ``BODY_TABLE_WALKER``.

    MuJoCo runs cost ~50x the analytic engine's, so the bridge runs are shorter than fig2b's
    (600 time units quick, 800 full) at N = 100 and 400 only (the table's steady RMS is read at
    400): an onset is only placed between the two. On rigid
    ground (200 time units, one biped) each model's step width, lateral sway and, for the pelvis,
    trunk angles are measured; on the bridge also the mean order parameter and the dominant
    frequency of X(t) (a swaying body forces the bridge at its stride frequency at every N).
    A biped that falls is an outcome of its run (``fallen``), never an error.
    """
    from mjbridge.mujoco import bodies as body_models  # on use: the MuJoCo engine
    from mjbridge.mujoco.shooting import body_gait

    rows_of = (*models,) if models is not None else None
    models = tuple(b for b in body_models.names() if "/" not in b) if models is None else models
    for b in models:
        body_models.get(b)  # an unknown name fails before anything runs
    duration = 600.0 if ctx.quick else 800.0
    ns = [100, 400]
    base = _base(ctx, **{"run.engine": "mujoco"})
    h = base.run.timestep
    gaits = {}
    for b in models:
        try:
            gaits[b] = body_gait(b, base.biped.step_frequency, base.biped.speed, h).to_dict()
        except MjbridgeError as exc:  # no periodic gait is an outcome of that body
            gaits[b] = {"error": str(exc)}
    fl = _sweep(ctx, "bodies-floquet", floquet_point,
                [_pt(base.with_updates({"surface.kind": "ground", "run.body": b}))
                 for b in models])
    pts = [_pt(base.with_updates({"crowd.pedestrians": n, "crowd.groups": 4,
                                  "run.duration": duration, "run.body": b}))
           for b in models for n in ns]
    res = _sweep(ctx, "bodies", simulate_point, pts)
    walk = _sweep(ctx, "bodies-ground", simulate_point,
                  [{**_pt(base.with_updates({"surface.kind": "ground", "crowd.pedestrians": 1.0,
                                             "crowd.groups": 1, "run.duration": 200.0,
                                             "run.body": b})), "extras": ["sway"]}
                   for b in models])
    table = {}
    for k, b in enumerate(models):
        rows = res[k * len(ns):(k + 1) * len(ns)]
        regimes = [r["regime"] for r in rows]
        onset, periodic_from = _onset(ns, regimes)
        table[b] = {"midstance_speed": gaits[b].get("midstance_speed"),
                    "push_off": gaits[b].get("push_off"),
                    "ground_max_abs": fl[k].get("max_abs"),
                    "ground_multipliers_abs": fl[k].get("abs"),
                    "ground_step_width": walk[k].get("step_width"),
                    "ground_sway": walk[k].get("sway"),
                    "ground_fallen": walk[k].get("fallen"),
                    **walk[k].get("body_stats", {}),
                    "onset_N": onset, "periodic_from_N": periodic_from,
                    "rms": [r["bridge_rms"] for r in rows], "regime": regimes,
                    "order_parameter": [r["order_parameter_mean"] for r in rows],
                    "frequency": [r["dominant_frequency"] for r in rows],
                    "fallen": [r["fallen"] for r in rows],
                    "end_time": [r["end_time"] for r in rows],
                    "wall_seconds": sum(r["wall_seconds"] for r in rows),
                    "walker_time": sum(4 * r["end_time"] for r in rows)}
    head = {b: {k: v for k, v in t.items()
                if k not in ("rms", "regime", "fallen", "order_parameter", "frequency",
                             "end_time")}
            for b, t in table.items()}
    comparison = body_table(ctx, rows_of or (*models, BODY_TABLE_WALKER), sweep=(ns, table))
    return {"headline": head, "N": ns, "models": table, "gaits": gaits, "duration": duration,
            "groups": 4, "comparison": comparison}


# --------------------------------------------------------------------------- the bodies' table
# Deck frequencies of the damping curves [Hz] (the Millennium deck's 1.03 Hz is added). Quick:
# the deck's frequency alone.
BODY_DAMPING_HZ = (0.5, 0.8, 1.2)
# Damping runs: the damping command's 1000 time units (the last STEADY_WINDOW measured); quick
# 250 (a shorter transient, the same window).
BODY_DAMPING_DURATION = (250.0, 1000.0)
BODY_CRITICAL_DURATION = (300.0, 400.0)  # simulation method's runs [time units] (quick, full)
BODY_CRITICAL_GROUPS = 4  # simulation method: P identical groups (individual bodies cost more)
BODY_CRITICAL_RESOLUTION = (64, 16)  # simulation method's final bracket [walkers] (quick, full)
# The ramp of the bodies' individual walkers on MuJoCo: (start, add, every [time units],
# duration [time units]), seeds, sample interval [time units] and whether the run stops at its
# onset (walkers.stop_at_onset). Full: Arup's schedule as `arup`'s (50 + 10 every 298 time units
# to 260), each run ended where its onset is confirmed (300 time units after the crossing) and
# saving checkpoints into the sweep store (body_table: a row's seed takes hours; a walker model
# beside the bodies, whose deck integrator does not stop, runs the whole ramp); sampled every
# time unit (the onset's smoothing window is 60), which keeps its samples in memory. Quick: 2
# walkers and 2 more every 5 time units to 6, which measures the cost but stays below any onset.
BODY_RAMP = ((2.0, 2.0, 5.0, 12.0),
             (float(ARUP_START), float(ARUP_GROUP), *arup_schedule(260)[::2]))
BODY_RAMP_SEEDS = ((1,), (1, 2))
BODY_RAMP_SAMPLE = (0.1, 1.0)
BODY_RAMP_STOP = (False, True)
BODY_RMS_N = 400  # the steady RMS is read at this N of the bridge sweep
# the walker model beside the bodies (analytic engine)
BODY_TABLE_WALKER = "hof"
BODY_COLUMNS = ("damping", "critical damping", "critical floquet", "critical simulation", "ramp")


def _damping_row(r: dict, f_hz: float) -> dict:
    return {"frequency_hz": f_hz, "damping_ns_per_m": _si(r.get("damping"), "damping"),
            "added_mass_kg": _si(r.get("added_mass"), "mass"),
            "error_ns_per_m": _si(r.get("damping_error"), "damping"),
            "fell": r.get("fell"), "error": r.get("error"),
            "damping": r.get("damping"), "damping_error": r.get("damping_error")}


def _first_evaluation(c: dict | None) -> dict | None:
    """The damping method's first measurement (at the deck frequency) as a damping point."""
    evals = ((c or {}).get("details") or {}).get("evaluations") or []
    if not evals:
        return None
    e = evals[0]
    return {"damping": e["damping"], "added_mass": e["added_mass"], "damping_error": e["error"],
            "fell": bool((e.get("details") or {}).get("fell", False))}


def _critical_outcome(c: dict) -> dict:
    """A critical point's result with its falls counted (a fall is an outcome)."""
    det = c.get("details") or {}
    evals = det.get("evaluations") or []
    growth = det.get("growth") or {}
    return {**c, "fell": any((e.get("details") or {}).get("fell") for e in evals)
            or any(g.get("fell") for g in growth.values()),
            "falls_at_N": [int(n) for n, g in growth.items() if g.get("fell")]}


def ramp_checkpoint(store: Path, point: dict) -> Path:
    """Where a ramp point of the bodies' table keeps its run's checkpoints: the sweep store's
    ``bodies-ramp/checkpoints/<key>.npz``, the key that of the point without it (its
    scenario, series and the physics sources: a changed engine never resumes an old run)."""
    return Path(store) / "bodies-ramp" / "checkpoints" / f"{point_key(simulate_point, point)}.npz"


def body_table(ctx: Context, names, *, sweep=None, columns=BODY_COLUMNS) -> dict:
    """The comparison table on the Millennium deck (issue 21): one row per name in ``names``, a
    body model (the biped on the MuJoCo engine) or a walker model (its own engine, e.g.
    ``BODY_TABLE_WALKER``), beside the measured anchors. Columns (``columns``, a subset of
    ``BODY_COLUMNS``; the others are left out of the rows):

    - ``damping``: damping and added mass per walker against deck frequency
      (``BODY_DAMPING_HZ`` and the deck's, A = 2.5 mm; error: the change when the measured
      window is halved; a walker model's closed form where it has one), and the point mass on
      the analytic engine at the deck frequency (the two engines' point mass agree);
    - ``critical damping``, ``critical floquet``, ``critical simulation``: N_crit by damping
      (corrected for the added mass), by the in-step Floquet map and by simulation (a body:
      ``BODY_CRITICAL_GROUPS`` identical groups; a walker model: each walker its own), each with
      its stated error;
    - ``ramp``: the onset N of a ramp of individual walkers (``BODY_RAMP``, seeds
      ``BODY_RAMP_SEEDS``) and their cost per walker per time unit;
    - from ``sweep`` = ``(ns, rows)`` of :func:`bodies`' bridge sweep where given: the steady RMS
      at N = ``BODY_RMS_N`` and the cost per simulated biped per time unit of P groups.

    A fall is a recorded outcome in every column (``fell``), never an error.
    """
    unknown = set(columns) - set(BODY_COLUMNS)
    if unknown:
        raise MjbridgeError(f"unknown columns {sorted(unknown)}; known: {', '.join(BODY_COLUMNS)}")
    q = 0 if ctx.quick else 1
    deck = cr.millennium_deck()
    deck_table = {"mass": deck.mass, "damping": deck.damping, "stiffness": deck.stiffness}
    deck_hz = round(units.to_si(deck.natural_frequency, "frequency"), 6)
    freqs_hz = [deck_hz] if ctx.quick else sorted({*BODY_DAMPING_HZ, deck_hz})
    base = _base(ctx, **{"run.engine": "mujoco", "crowd.seed": 0})
    start, add, every, ramp_duration = BODY_RAMP[q]
    seeds = BODY_RAMP_SEEDS[q]

    def freq(f_hz):  # the deck's own frequency exactly (the damping method measures there)
        return deck.natural_frequency if f_hz == deck_hz else units.from_si(f_hz, "frequency")

    def is_walker(name):
        return name in walkers.names()

    def scenarios(name):
        if is_walker(name):
            return _base(ctx, **{"walker.model": name, "crowd.seed": 0})
        return base.with_updates({"run.body": name})

    everyone = list(names)
    scs = {name: scenarios(name) for name in everyone}
    methods = {name: "closed-form" if is_walker(name) and walkers.get(name).closed_form
               else "simulation" for name in everyone}
    dscs = {name: sc.with_updates({"run.duration": BODY_DAMPING_DURATION[q]})
            for name, sc in scs.items()}
    rows = {name: {"engine": sc.run.engine, "walker": sc.walker.model,
                   "body": None if is_walker(name) else sc.run.body,
                   "damping_method": methods[name], "critical": {}}
            for name, sc in scs.items()}
    # one sweep per kind of point, every row's points together (they run in parallel)
    found = {}
    for column, label, point in (
            ("critical damping", "damping", lambda name: {
                "scenario": dscs[name].to_dict(), "deck": deck_table, "method": "damping",
                "damping_method": methods[name]}),
            ("critical floquet", "floquet (in-step)", lambda name: {
                "scenario": scs[name].to_dict(), "deck": deck_table, "method": "floquet",
                "phases": "in-step"})):
        if column in columns:
            for name, c in zip(everyone, _sweep(ctx, "bodies-critical", critical_point,
                                                [point(name) for name in everyone]),
                               strict=True):
                rows[name]["critical"][label] = _critical_outcome(c)
                if c.get("n_crit") is not None:
                    found.setdefault(name, c["n_crit"])
    if "damping" in columns:
        # the damping method's first evaluation is the curve's point at the deck frequency (the
        # same measurement: scenario, frequency, amplitude, method), so it is not run twice
        first = {name: _first_evaluation(rows[name]["critical"].get("damping"))
                 for name in everyone}
        todo = [(name, f) for name in everyone for f in freqs_hz
                if not (f == deck_hz and first[name] is not None)]
        res = _sweep(ctx, "bodies-damping", damping_point, [
            {"scenario": dscs[name].to_dict(), "frequency": freq(f),
             "amplitude": DAMPING_AMPLITUDE, "method": methods[name]} for name, f in todo])
        got = {key: r for key, r in zip(todo, res, strict=True)}
        for name in everyone:
            rows[name]["damping"] = [_damping_row(got.get((name, f)) or first[name], f)
                                     for f in freqs_hz]
    if "critical simulation" in columns:
        sims = _sweep(ctx, "bodies-critical", critical_point, [
            {"scenario": scs[name].with_updates({"run.duration": BODY_CRITICAL_DURATION[q]} | (
                {} if is_walker(name) else
                {"crowd.pedestrians": float(BODY_CRITICAL_GROUPS),
                 "crowd.groups": BODY_CRITICAL_GROUPS})).to_dict(),
             "deck": deck_table, "method": "simulation", "guess": found.get(name),
             "resolution": BODY_CRITICAL_RESOLUTION[q], "per_walker": is_walker(name)}
            for name in everyone])
        for name, c in zip(everyone, sims, strict=True):
            rows[name]["critical"]["simulation"] = _critical_outcome(c)
    if "ramp" in columns:
        ramp_points = [
            _pt(scs[name].replace(surface=SurfaceParams(kind="bridge", bridge=deck))
                .with_updates({"walkers.ramp": [start, add, every],
                               "run.duration": ramp_duration, "crowd.seed": s,
                               "run.sample_interval": BODY_RAMP_SAMPLE[q]}
                              | ({"walkers.stop_at_onset": True}
                                 if BODY_RAMP_STOP[q] and not is_walker(name) else {})),
                series=["envelope", "crowd_size"], series_step=1.0)
            for name in everyone for s in seeds]
        for pt in ramp_points:  # a run over the limits is refused here, not recorded as failed
            check_run(Scenario.from_dict(pt["scenario"]))
        if ctx.cache_dir is not None and not ctx.quick:  # each run resumable from its own
            for pt in ramp_points:
                pt["checkpoint"] = str(ramp_checkpoint(ctx.cache_dir, pt))
        ramps = _sweep(ctx, "bodies-ramp", simulate_point, ramp_points, on_error="record")
        for k, name in enumerate(everyone):
            # a run the engine stopped (its error is in the sweep's record) is an outcome here
            stopped = [s for s, r in zip(seeds, ramps[k * len(seeds):(k + 1) * len(seeds)],
                                         strict=True) if r is None]
            ramp = [r for r in ramps[k * len(seeds):(k + 1) * len(seeds)] if r is not None]
            walker_time = [_walker_time(r["series"]) for r in ramp]
            cost = [r["wall_seconds"] / w for r, w in zip(ramp, walker_time, strict=True) if w]
            rows[name]["ramp"] = {**_onsets(ramp), "seeds": [s for s in seeds
                                                             if s not in stopped],
                                  "engine_stopped_seeds": stopped,
                                  "pedestrians_final": [r["pedestrians_final"] for r in ramp],
                                  "end_time": [r["end_time"] for r in ramp],
                                  "stop_reason": [r.get("stop_reason") for r in ramp],
                                  "wall_seconds": [r["wall_seconds"] for r in ramp],
                                  "walker_time": walker_time,
                                  "schedule": {"start": start, "add": add, "every": every,
                                               "duration": ramp_duration},
                                  "series": [r["series"] for r in ramp]}
            rows[name]["cost_individual_s"] = float(np.mean(cost)) if cost else None
    for name in everyone:
        if sweep is not None and name in sweep[1]:
            ns, t = sweep
            at = ns.index(BODY_RMS_N) if BODY_RMS_N in ns else None
            rows[name]["rms_N"] = BODY_RMS_N if at is not None else None
            rows[name]["rms"] = t[name]["rms"][at] if at is not None else None
            rows[name]["rms_m"] = _si(rows[name]["rms"], "length")
            rows[name]["rms_fell"] = bool(t[name]["fallen"][at]) if at is not None else None
            rows[name]["cost_groups_s"] = (t[name]["wall_seconds"] / t[name]["walker_time"]
                                           if t[name]["walker_time"] else None)
    # the point mass on the analytic engine, at the deck frequency (the engines' agreement)
    analytic = None
    if "damping" in columns:
        ref = _base(ctx, **{"crowd.seed": 0, "run.duration": BODY_DAMPING_DURATION[q]})
        analytic = _damping_row(_sweep(ctx, "bodies-damping", damping_point, [
            {"scenario": ref.to_dict(), "frequency": deck.natural_frequency,
             "amplitude": DAMPING_AMPLITUDE, "method": "simulation"}])[0], deck_hz)
    anchors = {"arup_stable_N": ARUP_STABLE_N, "arup_onset_N": ARUP_ONSET_N,
               "arup_source": "Dallard et al. 2001 (Arup's crowd test on the north span)",
               "damping_ns_per_m": -guidelines.ARUP_K.value,
               "damping_source": guidelines.ARUP_K.source,
               "damping_range_hz": [0.5, 1.0]}
    fixed = {"deck": cr.deck_dict(deck), "frequencies_hz": freqs_hz,
             "damping_amplitude_m": _si(DAMPING_AMPLITUDE, "length"),
             "damping_duration": BODY_DAMPING_DURATION[q],
             "critical_duration": BODY_CRITICAL_DURATION[q],
             "critical_groups": BODY_CRITICAL_GROUPS,
             "critical_resolution": BODY_CRITICAL_RESOLUTION[q],
             "ramp": {"start": start, "add": add, "every": every, "duration": ramp_duration,
                      "seeds": list(seeds), "sample_interval": BODY_RAMP_SAMPLE[q],
                      "stop_at_onset": BODY_RAMP_STOP[q]},
             "rms_N": BODY_RMS_N, "seed": 0, "walker": BODY_TABLE_WALKER,
             "cost": "wall seconds per simulated walker per time unit, shared machine"}
    return {"fixed": fixed, "anchors": anchors, "rows": rows,
            "point_mass_analytic": analytic, "columns": list(columns)}


def _walker_time(series: dict) -> float:
    """Walker time units on the deck of a ramp run: the integral of its crowd size."""
    t, n = np.asarray(series["t"]), np.asarray(series["crowd_size"])
    return float(np.sum(0.5 * (n[1:] + n[:-1]) * np.diff(t))) if t.size > 1 else 0.0


# --------------------------------------------------------------------------- walker models
def _si(x, kind):
    return None if x is None else float(units.to_si(x, kind))


def _first_fall(summary: dict) -> dict | None:
    """A crowd run's first fall (``{"time", "walker", "reason"}``), None if nobody fell."""
    if not summary.get("fallen"):
        return None
    f = min(summary["fallen"], key=lambda f: f["time"])
    return {"time": f["time"], "walker": f["biped"], "reason": f["reason"]}


def _crowd_onset(ns, crowd) -> int | None:
    """The first N of a crowd sweep whose deck moved. A run that stopped at a walker's fall
    (a P-group run ends at its first fall, a group of one walker included) has no steady
    regime; its deck moved if its RMS before the fall (``bridge_rms``, the window before it
    stopped) reached ``REST_RMS``. Unlike :func:`_onset`, a fall does not end the search: it is
    an outcome of that N, and a crowd that falls because its deck moved is in motion."""
    for n, r in zip(ns, crowd, strict=True):
        moved = (r["bridge_rms"] >= REST_RMS if r["regime"] == "fell"
                 else r["regime"] != "rest")
        if moved:
            return n
    return None


def models(ctx: Context) -> dict:
    """Every registered walker model on one deck, with the same measures (issue 13).

    Held fixed for every model: the deck (the Millennium Bridge north span's mode: modal mass,
    frequency, damping ratio), the damping measurement (amplitude, run length, seed, frequency
    grid), the crowd (sizes N, each walker its own group drawn from the model's spreads with
    seed ``SEED``, run length), and the critical-crowd settings. Each model's own parameters are
    its source's defaults (``mjbridge walkers``). Damping by simulation at every frequency; for a
    model with a closed form, which draws the curve, at every other frequency (quick: only at the
    deck frequency). N_crit by every method the model supports: damping with each damping method
    it has (quick: the closed form alone where there is one), Floquet for each phase arrangement
    it has, and simulation.
    """
    seed = 0
    deck = cr.millennium_deck()
    f_deck = deck.natural_frequency
    step_hz = 0.1 if ctx.quick else 0.05
    deck_hz = round(units.to_si(f_deck, "frequency"), 6)
    freqs_hz = sorted({*np.round(np.arange(0.6, 1.4001, step_hz), 4).tolist(), deck_hz})
    freqs = [units.from_si(f, "frequency") for f in freqs_hz]
    damp_duration = 500.0 if ctx.quick else 1000.0
    ns = [50, 100, 150, 200, 300] if ctx.quick else list(range(25, 401, 25))
    crowd_duration = 600.0 if ctx.quick else 1500.0
    crit_duration = 600.0 if ctx.quick else 800.0
    resolution = 8 if ctx.quick else 1
    deck_table = {"mass": deck.mass, "damping": deck.damping, "stiffness": deck.stiffness}
    out_models, table = {}, []
    for name in walkers.names():
        model = walkers.get(name)
        base = _base(ctx, **{"walker.model": name, "crowd.seed": seed})
        dsc = base.with_updates({"run.duration": damp_duration})
        methods = ["simulation"] + (["closed-form"] if model.closed_form else [])
        pts, keys = [], []
        for i, (f, fh) in enumerate(zip(freqs, freqs_hz, strict=True)):
            for m in methods:
                at_deck = fh == deck_hz
                if (m == "simulation" and model.closed_form and not at_deck
                        and (ctx.quick or i % 2)):
                    continue
                pts.append({"scenario": dsc.to_dict(), "frequency": f,
                            "amplitude": DAMPING_AMPLITUDE, "method": m})
                keys.append((m, fh))
        res = _sweep(ctx, "models-damping", damping_point, pts)
        curves = {m: [] for m in methods}
        for (m, fh), r in zip(keys, res, strict=True):
            curves[m].append({"frequency_hz": fh, "damping_ns_per_m": _si(r.get("damping"),
                                                                          "damping"),
                              "added_mass_kg": _si(r.get("added_mass"), "mass"),
                              "error_ns_per_m": _si(r.get("damping_error"), "damping"),
                              "error": r.get("error")})
        csc = base.with_updates({"run.duration": crit_duration})
        crit_methods = ["closed-form"] if ctx.quick and model.closed_form else methods
        cpts = [{"scenario": dsc.to_dict(), "deck": deck_table, "method": "damping",
                 "damping_method": m} for m in crit_methods]
        cpts += [{"scenario": csc.to_dict(), "deck": deck_table, "method": "floquet",
                  "phases": ph} for ph in model.phases]
        crit = _sweep(ctx, "models-critical", critical_point, cpts)
        guess = next((c["n_crit"] for c in crit if c.get("n_crit") is not None), None)
        crit += _sweep(ctx, "models-critical", critical_point,
                       [{"scenario": csc.to_dict(), "deck": deck_table, "method": "simulation",
                         "per_walker": True, "guess": guess, "resolution": resolution}])
        labels = [f"damping ({m})" for m in crit_methods]
        labels += [f"floquet ({ph})" for ph in model.phases]
        labels.append("simulation")
        crowd = _sweep(ctx, "models-crowd", simulate_point, [
            _pt(base.replace(surface=SurfaceParams(kind="bridge", bridge=deck))
                .with_updates({"crowd.pedestrians": n, "crowd.groups": n,
                               "run.duration": crowd_duration}))
            for n in ns])
        at = {m: next((r for r in curves[m] if r["frequency_hz"] == deck_hz), None)
              for m in methods}
        regimes = [r["regime"] for r in crowd]
        falls = [_first_fall(r) for r in crowd]
        out_models[name] = {
            "title": model.title, "engines": list(model.engines), "phases": list(model.phases),
            "closed_form": model.closed_form, "damping": curves,
            "critical": {lab: c for lab, c in zip(labels, crit, strict=True)},
            "N": ns, "rms": [r["bridge_rms"] for r in crowd],
            "rms_m": [_si(r["bridge_rms"], "length") for r in crowd],
            "order_parameter": [r["lateral_order_parameter_mean"] for r in crowd],
            "regime": regimes, "fallen": [len(r["fallen"]) for r in crowd],
            "first_fall": falls, "end_time": [r["end_time"] for r in crowd],
            "onset_N": _crowd_onset(ns, crowd),
            "fell_from_N": next((n for n, f in zip(ns, falls, strict=True) if f), None)}
        row = {"model": name,
               **{f"damping_ns_per_m ({m})": (at[m] or {}).get("damping_ns_per_m")
                  for m in methods},
               **{f"damping_error_ns_per_m ({m})": (at[m] or {}).get("error_ns_per_m")
                  for m in methods},
               **{f"added_mass_kg ({m})": (at[m] or {}).get("added_mass_kg") for m in methods},
               **{f"n_crit {lab}": c.get("n_crit") for lab, c in zip(labels, crit, strict=True)},
               **{f"n_crit_error {lab}": c.get("error")
                  for lab, c in zip(labels, crit, strict=True)},
               "onset_N (crowd runs)": out_models[name]["onset_N"],
               "fell_from_N (crowd runs)": out_models[name]["fell_from_N"],
               "rms_m at largest N": out_models[name]["rms_m"][-1]}
        table.append(row)
    fixed = {"deck": cr.deck_dict(deck), "damping_amplitude_m": _si(DAMPING_AMPLITUDE, "length"),
             "damping_duration": damp_duration,
             "damping_duration_s": _si(damp_duration, "time"),
             "frequencies_hz": freqs_hz, "crowd_sizes": ns, "crowd": "each walker its own group "
             "(crowd.groups = N), drawn from the model's spreads", "crowd_duration": crowd_duration,
             "crowd_duration_s": _si(crowd_duration, "time"), "critical_duration": crit_duration,
             "simulation_resolution": resolution, "seed": seed,
             "model_parameters": "each source's defaults (mjbridge walkers)"}
    head = {"fixed": fixed, "table": table}
    return {"headline": head, "models": out_models, "fixed": fixed}


@dataclass(frozen=True)
class Experiment:
    """A registered experiment: what it reproduces and the function that runs it."""

    name: str
    claim: str
    run: Callable[[Context], dict]


EXPERIMENTS = {e.name: e for e in [
    Experiment("fig2a", "steady state independent of P (P = 2, 4, 6, 80; N = 80, 240, 400)", fig2a),
    Experiment("fig2b", "bridge RMS against N with three regimes", fig2b),
    Experiment("fig2cd", "bridge motion and order parameter, identical vs non-identical", fig2cd),
    Experiment("fig2e", "metabolic cost per unit distance per step, N = 80, 240, 400", fig2e),
    Experiment("fig2fg", "treadmill phase difference vs amplitude and frequency; map; work",
               fig2fg),
    Experiment("figS1", "orbit diagrams against N, identical and non-identical", figS1),
    Experiment("figS2", "falls with zero and reversed gains", figS2),
    Experiment("figS3", "independence from initial perturbation and phases", figS3),
    Experiment("figS4", "gain sensitivity", figS4),
    Experiment("figS5", "speed sensitivity and the lowest stable speed", figS5),
    Experiment("figS6", "lateral ground reaction force on a shaken treadmill", figS6),
    Experiment("figS7", "impulsively stabilised inverted-pendulum stander", figS7),
    Experiment("damping", "equivalent damping and mass of a walker; predicted critical N",
               damping),
    Experiment("stepfreq", "which step frequency and options reproduce which claims", stepfreq),
    Experiment("engines", "key scenarios in the analytic and the MuJoCo engine", engines),
    Experiment("arup", "Arup's crowd test: individual walkers added in groups of 10 from 50; "
               "onset N against the linear prediction and the 166 measured", arup),
    Experiment("bodies", "MuJoCo body models (point mass, legs with mass, pelvis with hip width): "
               "gait, multipliers, bridge onset and RMS against N", bodies),
    Experiment("models", "every walker model on the Millennium deck: damping and added mass "
               "against frequency, N_crit by each method, bridge RMS and lateral order against N",
               models),
]}

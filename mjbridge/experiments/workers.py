"""Sweep-point workers: module-level functions of one JSON-able dict returning a JSON-able dict.

Each runs one simulation (or one Floquet analysis) of a scenario given as a dict and returns the
measures the experiments need, plus down-sampled time series when asked. They are the only
place where the experiments simulate; figures are drawn afterwards from what they return.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from mjbridge import checkpoint
from mjbridge.analysis import critical as cr
from mjbridge.analysis import measures
from mjbridge.analysis import treadmill as tr
from mjbridge.analysis.damping import damping
from mjbridge.analysis.floquet import floquet
from mjbridge.analysis.measures import crowd_size, envelope, order_parameter
from mjbridge.analysis.metabolic import step_costs
from mjbridge.analysis.treadmill import grf_series
from mjbridge.engines import simulate
from mjbridge.errors import MjbridgeError
from mjbridge.params import BridgeParams, Scenario
from mjbridge.walkers import get


def _finite(x):
    """JSON-safe float (NaN and inf become None)."""
    x = float(x)
    return x if math.isfinite(x) else None


def _series(result, names, step, t_max):
    dt = result.scenario.run.sample_interval
    stride = max(int(round(step / dt)), 1)
    sel = slice(None, None, stride)
    keep = result.t[sel] <= (t_max if t_max is not None else np.inf)
    out = {"t": result.t[sel][keep].tolist()}
    for name in names:
        if name == "bridge_x":
            v = result.bridge_x
        elif name == "order_parameter":
            v = order_parameter(result)
        elif name == "body_x":
            v = result.body[:, 0, 0]
        elif name == "body_y":
            v = result.body[:, 0, 1]
        elif name == "body_z":
            v = result.body[:, 0, 2]
        elif name == "envelope":
            v = envelope(result)
        elif name == "crowd_size":
            v = crowd_size(result)
        elif name == "grf":
            v = grf_series(result)
        else:
            raise MjbridgeError(f"unknown series {name!r}")
        out[name] = [float(a) for a in v[sel][keep]]
    return out


def _resumable(scenario: Scenario, path: Path):
    """Simulate ``scenario`` saving checkpoints to ``path`` (every ``run.checkpoint_every`` s of
    wall time and on SIGINT/SIGTERM, :mod:`mjbridge.checkpoint`), resumed from ``path`` if a
    checkpoint is there; the checkpoint is removed once the run has finished."""
    path.parent.mkdir(parents=True, exist_ok=True)
    resume = path if path.is_file() else None
    with checkpoint.session(scenario, path, scenario.run.checkpoint_every, resume):
        result = simulate(scenario)
    path.unlink(missing_ok=True)
    return result


def simulate_point(point: dict) -> dict:
    """Simulate ``point["scenario"]`` and measure it.

    Point keys: ``scenario`` (dict), optional ``checkpoint`` (a file: the run saves checkpoints
    there and resumes from one it finds, :func:`_resumable`), ``series`` (names),
    ``series_step`` [time units], ``series_until`` [time units], ``extras`` (``metabolic``,
    ``treadmill``, ``steps``,
    ``sway``: half the peak-to-peak lateral excursion of biped 0's centre of mass over the second
    half of the run [l0]). A body model's own figures (``result.stats``, e.g. ``trunk_angle_max``)
    are copied under ``body_stats``.
    """
    scenario = Scenario.from_dict(point["scenario"])
    if point.get("checkpoint"):
        result = _resumable(scenario, Path(point["checkpoint"]))
    else:
        result = simulate(scenario)
    s = measures.summary(result)
    out = {
        "bridge_rms": s["bridge_rms"],
        "regime": s["regime"],
        "order_parameter_final": _finite(s["order_parameter"]),
        "order_parameter_mean": _finite(s["order_parameter_mean"]),
        "lateral_order_parameter_mean": _finite(s["lateral_order_parameter_mean"]),
        "dominant_frequency": s["dominant_frequency"],
        "orbit_peaks": s["orbit_peaks"],
        "step_width": s["step_width"],
        "fallen": s["fallen"],
        "end_time": s["end_time"],
        "footsteps": s["footsteps"],
        "wall_seconds": result.wall_seconds,
        "pedestrians_final": s["pedestrians_final"],
        "onset_time": s["onset_time"],
        "onset_pedestrians": s["onset_pedestrians"],
        "stop_reason": result.stop_reason,
    }
    body_stats = {k: _finite(v) for k, v in result.stats.items() if k.startswith("trunk_")}
    if body_stats:
        out["body_stats"] = body_stats
    if point.get("series"):
        out["series"] = _series(result, point["series"], point.get("series_step", 0.5),
                                point.get("series_until"))
    extras = point.get("extras", [])
    if "metabolic" in extras:
        c = step_costs(result)
        first = c["biped"] == 0
        out["metabolic"] = {"step": c["step"][first].tolist(), "cost": c["total"][first].tolist(),
                            "mean_all": _finite(np.mean(c["total"])) if c["total"].size else None}
        for part in ("rest", "work", "swing", "force"):
            out["metabolic"][part] = _finite(np.mean(c[part][-50:])) if c[part].size else None
    if "treadmill" in extras and scenario.surface.kind == "treadmill":
        lock = tr.lock_state(result)
        out["lock"] = lock["state"]
        out["lock_resultant"] = _finite(lock["resultant"])
        if not result.falls:
            out["stride_phase"] = _finite(tr.stride_phase(result))
            out["phase_difference"] = _finite(tr.phase_difference(result))
            out["work"] = tr.surface_work(result)
            out["coefficients"] = tr.equivalent_coefficients(result)
    if "sway" in extras:
        half = result.t >= 0.5 * result.t[-1]
        x = result.body[half, 0, 0]
        out["sway"] = _finite(0.5 * (x.max() - x.min())) if x.size else None
    if "steps" in extras:
        out["step_times"] = result.footstep("time").tolist()
    return out


def damping_point(point: dict) -> dict:
    """Damping and added mass per walker of ``point["scenario"]``'s walker model on a deck moving
    as ``amplitude sin(2 pi frequency t)`` (point keys ``frequency`` [1/time unit],
    ``amplitude`` [l0], ``method``); a refused method is data (``error`` key)."""
    scenario = Scenario.from_dict(point["scenario"])
    model = get(scenario.walker.model)
    try:
        d = damping(model, scenario, point["frequency"], point["amplitude"],
                    method=point.get("method", "simulation"))
    except MjbridgeError as exc:
        return {"error": str(exc)}
    return {"damping": _finite(d.damping), "added_mass": _finite(d.added_mass),
            "damping_error": _finite(d.error), "method": d.method,
            "fell": bool(d.details.get("fell", False))}


def critical_point(point: dict) -> dict:
    """N_crit of ``point["scenario"]``'s walker model on the deck ``point["deck"]`` (a bridge
    table) by ``point["method"]`` (:func:`mjbridge.analysis.critical.critical`; keys ``phases``,
    ``damping_method``, ``per_walker``, ``guess``, ``resolution`` optional); a refused method is
    data."""
    scenario = Scenario.from_dict(point["scenario"])
    deck = BridgeParams(**point["deck"])
    try:
        res = cr.critical(get(scenario.walker.model), scenario, deck, point["method"],
                          phases=point.get("phases"),
                          damping_method=point.get("damping_method", "simulation"),
                          guess=point.get("guess"), resolution=point.get("resolution", 1),
                          per_walker=point.get("per_walker", False))
    except MjbridgeError as exc:
        return {"error": str(exc)}
    return res.to_dict()


def floquet_point(point: dict) -> dict:
    """Floquet multipliers of ``point["scenario"]`` (``map`` optional); errors are data."""
    scenario = Scenario.from_dict(point["scenario"])
    try:
        res = floquet(scenario, map=point.get("map"), engine=point.get("engine"))
    except MjbridgeError as exc:
        return {"error": str(exc)}
    return res.to_dict()

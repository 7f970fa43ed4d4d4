"""Metabolic cost of walking per unit distance, step by step (paper SI S8).

Four terms, as in the paper (after Joshi & Srinivasan 2015):

1. resting rate 1.4 W/kg (SI S8, its ref. 23), charged over each step's duration;
2. stance work: positive leg work / 0.25 + |negative leg work| / 1.2 (SI S8 efficiencies),
   done only by impulses: the step's push-off and heel strike, and the projection impulses that
   other bipeds' steps put on this stance leg;
3. swing-leg cost ``SWING_COST * (swing foot travel / step time)^2`` per unit mass: the swing
   foot goes from the footprint two steps back to the new one during one step;
4. stance force cost ``FORCE_COST * integral of the leg force per unit mass over the stance``.

The paper gives neither the swing nor the force coefficient. They are calibrated here so that
the nominal gait (v = 0.3, f = 0.6) costs 0.365 per unit distance, the paper's Fig. 2e value
without shaking, with the part not explained by terms 1-2 split 2:1 between force and swing
(``scripts/calibrate_metabolic.py`` derives the two numbers). The absolute level is thus set by
the paper; the change when the bridge shakes is this model's prediction.

All costs are non-dimensional: energy per (m g l0) per unit distance, i.e. a cost of transport.

Beside it, for a body model with actuated joints (a result with ``joint_force``),
:func:`joint_work_cost` estimates the cost from the joints' own work instead of terms 3-4: each
joint's positive and negative mechanical work (its power ``joint_force * joint_vel`` split by
sign, per joint: no transfer between joints, no elastic storage), charged with Margaria's
(1968) muscle efficiencies, the same as the paper's SI S8 (0.25 positive, -1.2 negative), plus
the resting rate and the push-off and heel-strike impulses' work as term 2 (in the MuJoCo
bodies these act along the virtual leg, not through the joints). It has no fitted
coefficient: it is not calibrated to the paper's 0.365, it predicts a level; the stance foot's
friction moment (a moment of the ground, not a joint's) and the soft constraints' work are not
in it.
"""

from __future__ import annotations

import numpy as np

from mjbridge import units
from mjbridge.analysis.forces import leg_force_rates
from mjbridge.errors import MjbridgeError
from mjbridge.result import Result

RESTING_W_PER_KG = 1.4  # paper SI S8
ETA_POSITIVE = 0.25  # paper SI S8: positive work efficiency
ETA_NEGATIVE = 1.2  # paper SI S8: negative work efficiency
RESTING_RATE = RESTING_W_PER_KG / units.unit("power_per_mass")  # 0.0456 per time unit
# Calibrated by scripts/calibrate_metabolic.py (see the module docstring).
FORCE_COST = 0.0377
SWING_COST = 0.0782


def _stance_integral(t: np.ndarray, f: np.ndarray, t0: float, t1: float) -> float:
    """Integral of a sampled stance quantity over (t0, t1), extrapolated to the ends.

    The quantity jumps at the heel strikes that bound the stance, so the samples inside are
    extended linearly to t0 and t1 (error O(dt^2) of the sampling interval).
    """
    sel = np.flatnonzero((t > t0) & (t < t1))
    if sel.size < 2:
        return 0.0
    ts, fs = t[sel], f[sel]
    f0 = fs[0] + (fs[1] - fs[0]) * (t0 - ts[0]) / (ts[1] - ts[0])
    f1 = fs[-1] + (fs[-1] - fs[-2]) * (t1 - ts[-1]) / (ts[-1] - ts[-2])
    return float(np.trapezoid(np.concatenate([[f0], fs, [f1]]),
                              np.concatenate([[t0], ts, [t1]])))


def step_costs(result: Result) -> dict[str, np.ndarray]:
    """Cost per unit distance of every step after each biped's second one.

    Returns:
        dict of arrays, one entry per step: ``time`` [time units], ``biped``, ``step`` (index of
        the step for that biped), ``distance`` [l0] and the cost per unit distance ``total``,
        ``rest``, ``work``, ``swing``, ``force``.
    """
    lam = leg_force_rates(result)
    t = result.t
    rows = {k: [] for k in ("time", "biped", "step", "distance", "rest", "work", "swing",
                            "force")}
    cols = {name: i for i, name in enumerate(
        ("time", "biped", "foot_x", "foot_y", "push_off", "heel_strike", "push_work",
         "heel_work", "push_lateral", "heel_lateral", "extra_pos_work", "extra_neg_work"))}
    for j in range(result.groups):
        steps = result.steps_of(j)
        if steps.shape[0] < 3:
            continue
        lam_j = lam[:, j]
        for k in range(2, steps.shape[0]):
            t0, t1 = steps[k - 1, 0], steps[k, 0]
            dist = steps[k, cols["foot_y"]] - steps[k - 1, cols["foot_y"]]
            if dist <= 0.0:
                continue
            pos = neg = 0.0
            for w in (steps[k, cols["push_work"]], steps[k, cols["heel_work"]]):
                pos += max(w, 0.0)
                neg += min(w, 0.0)
            pos += steps[k, cols["extra_pos_work"]]
            neg += steps[k, cols["extra_neg_work"]]
            work = pos / ETA_POSITIVE - neg / ETA_NEGATIVE
            travel = np.hypot(steps[k, 2] - steps[k - 2, 2], steps[k, 3] - steps[k - 2, 3])
            swing = SWING_COST * (travel / (t1 - t0)) ** 2
            force = FORCE_COST * _stance_integral(t, lam_j, t0, t1)
            rows["time"].append(t1)
            rows["biped"].append(j)
            rows["step"].append(k)
            rows["distance"].append(dist)
            rows["rest"].append(RESTING_RATE * (t1 - t0) / dist)
            rows["work"].append(work / dist)
            rows["swing"].append(swing / dist)
            rows["force"].append(force / dist)
    out = {k: np.asarray(v, dtype=float) for k, v in rows.items()}
    out["total"] = out["rest"] + out["work"] + out["swing"] + out["force"]
    order = np.argsort(out["time"], kind="stable")
    return {k: v[order] for k, v in out.items()}


def mean_cost(result: Result, window: float = 200.0) -> float:
    """Mean cost per unit distance over the steps of the final ``window`` time units."""
    c = step_costs(result)
    sel = c["time"] >= result.end_time - window
    if not sel.any():
        return float("nan")
    return float(np.sum(c["total"][sel] * c["distance"][sel]) / np.sum(c["distance"][sel]))


def joint_work(result: Result, t0: float | None = None, t1: float | None = None) -> dict:
    """Each biped's joint work per unit mass over (t0, t1) (default the whole run).

    The power of joint column i, ``p_i = joint_force_i * joint_vel_i`` [m_h g l0 per m_h per
    time unit], is split into its positive and negative parts at the samples and each
    integrated by the trapezoid rule (an error of O(sample interval) where p_i changes sign).

    Returns:
        ``names`` (the columns, ``result.joint_names[1]``), ``positive`` and ``negative``:
        (P, V) work [g l0] (negative <= 0), ``power``: (S, P, V) [g l0 per time unit].

    Raises:
        MjbridgeError: a result without joint forces (the point mass, or a format 3 file).
    """
    if result.joint_force is None:
        raise MjbridgeError("this result has no joint forces (the point mass, or a result saved "
                         "before format version 4)")
    t = result.t
    lo = -np.inf if t0 is None else t0
    hi = np.inf if t1 is None else t1
    sel = (t >= lo) & (t <= hi)
    power = result.joint_force * result.joint_vel
    p, ts = power[sel], t[sel]
    pos = np.trapezoid(np.where(p > 0.0, p, 0.0), ts, axis=0)
    neg = np.trapezoid(np.where(p < 0.0, p, 0.0), ts, axis=0)
    return {"names": result.joint_names[1], "positive": pos, "negative": neg,
            "power": power}


def joint_work_cost(result: Result, window: float = 200.0) -> dict:
    """Cost per unit distance from joint work (module docstring) over the final ``window``
    time units, averaged over the bipeds that walked it.

    Returns:
        ``total`` and its parts ``rest``, ``joints`` (the joints' work charged with the
        efficiencies), ``impulses`` (push-off and heel strike, as term 2 of
        :func:`step_costs`); ``positive``, ``negative``: (V,) each joint column's work per unit
        distance, the bipeds' mean [per m_h g l0 per l0]; ``names``; ``distance`` [l0].
    """
    t_end = result.end_time
    t0 = max(float(result.t[0]), t_end - window)
    work = joint_work(result, t0, t_end)
    cols = {name: i for i, name in enumerate(("time", "biped", "foot_x", "foot_y", "push_off",
                                              "heel_strike", "push_work", "heel_work"))}
    sel = (result.t >= t0) & (result.t <= t_end)
    ts = result.t[sel]
    y = result.body[sel, :, 1]
    rows = []
    for j in range(result.groups):
        dist = float(y[-1, j] - y[0, j])
        if not dist > 0.0:
            continue
        steps = result.steps_of(j)
        steps = steps[(steps[:, 0] > t0) & (steps[:, 0] <= t_end)]
        impulses = 0.0
        for k in ("push_work", "heel_work"):
            w = steps[:, cols[k]]
            impulses += (np.sum(np.maximum(w, 0.0)) / ETA_POSITIVE
                         - np.sum(np.minimum(w, 0.0)) / ETA_NEGATIVE)
        joints = (work["positive"][j] / ETA_POSITIVE - work["negative"][j] / ETA_NEGATIVE)
        rows.append((dist, RESTING_RATE * (ts[-1] - ts[0]), float(joints.sum()), impulses,
                     work["positive"][j], work["negative"][j]))
    if not rows:
        nan = float("nan")
        return {"total": nan, "rest": nan, "joints": nan, "impulses": nan,
                "positive": None, "negative": None, "names": work["names"], "distance": 0.0}
    dist = np.array([r[0] for r in rows])
    out = {k: float(sum(r[i] for r in rows) / dist.sum())
           for i, k in ((1, "rest"), (2, "joints"), (3, "impulses"))}
    out["total"] = out["rest"] + out["joints"] + out["impulses"]
    out["positive"] = sum(r[4] for r in rows) / dist.sum()
    out["negative"] = sum(r[5] for r in rows) / dist.sum()
    out["names"] = work["names"]
    out["distance"] = float(dist.mean())
    return out

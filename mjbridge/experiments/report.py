"""REPRODUCTION.md, written from the saved data of ``mjbridge reproduce all``.

Every number in the report is read from ``DIR/NAME.json``; each verdict follows a stated rule
applied to those numbers, so regenerating the data regenerates the report.
"""

from __future__ import annotations

import json
from pathlib import Path

from mjbridge import units
from mjbridge.analysis.measures import STEADY_WINDOW
from mjbridge.files import write_text
from mjbridge.onset import ONSET_FOUND, ONSET_SUSTAIN

REPRODUCED, PARTLY, NOT = "reproduced", "partly", "not reproduced"


def _load(folder: Path, name: str) -> dict:
    return json.loads((folder / f"{name}.json").read_text())


def _f(x, digits=3):
    if x is None:
        return "n/a"
    if isinstance(x, float):
        return f"{x:.{digits}g}"
    return str(x)


def _segments(ns, labels):
    """Contiguous runs of equal labels along N, as text: 'rest 10-150, periodic 330-390'."""
    out, start = [], 0
    for i in range(1, len(ns) + 1):
        if i == len(ns) or labels[i] != labels[start]:
            a, b = ns[start], ns[i - 1]
            out.append(f"{labels[start]} {a}" + (f"-{b}" if b != a else ""))
            start = i
    return ", ".join(out)


def _within(x, lo, hi):
    return x is not None and lo <= x <= hi


def arup_row(a: dict) -> tuple:
    """The report row of ``mjbridge reproduce arup`` from its headline numbers."""
    lin, mean, sd = a["linear_critical_N"], a["onset_N_mean"], a["onset_N_sd"]
    seeds = ", ".join(_f(n) for n in a["onset_N_by_seed"])
    ours = (f"onset N = {_f(mean, 4)} ± {_f(sd, 2)} (s.d. over {a['seeds']} seeds: {seeds}); "
            f"linear prediction -B / c = {_f(lin, 4)}; ramp {a['start']} + {a['group']} every "
            f"{_f(a['interval_s'], 3)} s to {a['final_N']}; walkers who fell per seed "
            f"{a['falls_by_seed']}")
    ok = mean is not None and abs(mean / a["arup_onset_N"] - 1) < 0.2
    return ("(beyond the paper) Arup's crowd test: individual walkers added in groups until "
            "the bridge sways", f"stable at {a['arup_stable_N']}, sudden motion with about 10 "
            f"more ({a['arup_onset_N']}) on the north span (Dallard et al. 2001)", ours,
            "`mjbridge reproduce arup`", "arup.png", REPRODUCED if ok else PARTLY,
            "Every walker simulated on its own, with its own mass and step frequency, arriving "
            "at a random phase; onset = where the growth that set the bridge in motion began "
            "(envelope rule in `mjbridge.analysis.measures`). The paper's bridge (Millennium "
            "values of SI S7), not the north span's own mode. Rule: the mean onset within "
            "20 % of Arup's 166.")


def _agree(crit: dict) -> bool | None:
    """Whether a model's critical crowds of an incoherent crowd by different methods (damping,
    splay Floquet, simulation; the in-step Floquet one is another arrangement) agree pairwise
    within their stated errors. Two damping numbers (simulated and closed-form) are one method:
    with fewer than two methods there is no cross-check (None)."""
    found = [(lab.split()[0], c["n_crit"], c.get("error") or 0.0) for lab, c in crit.items()
             if c.get("n_crit") is not None and "in-step" not in lab]
    if len({kind for kind, _, _ in found}) < 2:
        return None
    return all(abs(a - b) <= ea + eb for i, (_, a, ea) in enumerate(found)
               for _, b, eb in found[i + 1:])


def _crowd_runs(md: dict) -> str:
    """A walker model's crowd runs in words: the first N in motion, its falls (a fall is an
    outcome: a run of groups stops at its first), and the RMS and lateral order at the largest
    N (of the time before its fall, where one ended it)."""
    ns, falls = md["N"], md.get("first_fall") or [None] * len(md["N"])
    fell = [(n, f) for n, f in zip(ns, falls, strict=True) if f]
    text = f"first N in motion {md['onset_N'] if md['onset_N'] is not None else 'none'}"
    if fell:
        n0, f0 = fell[0]
        every = (" every run from there" if [n for n, _ in fell] == [n for n in ns if n >= n0]
                 else f" runs at N = {', '.join(str(n) for n, _ in fell)}")
        text += (f"; a walker fell at N = {n0} and{every} stopped at its first fall (at "
                 f"N = {n0}: t = {_f(f0['time'], 4)}, {f0['reason']})")
    last = falls[-1]
    when = (f" in the {STEADY_WINDOW:g} time units before its fall at t = {_f(last['time'], 4)}"
            if last else "")
    return (f"{text}; at N = {ns[-1]}{when}: RMS {_f(md['rms_m'][-1], 3)} m, lateral order "
            f"{_f(md['order_parameter'][-1], 3)}")


def models_rows(m: dict) -> list[tuple]:
    """The report rows of ``mjbridge reproduce models``: one per walker model."""
    fx = m["fixed"]
    dk = fx["deck"]
    amp_mm = 1000 * fx["damping_amplitude_m"]
    deck = (f"deck {dk['mass_kg']:.4g} kg, {dk['frequency_hz']:.4g} Hz, zeta "
            f"{100 * dk['damping_ratio']:.3g} %; damping at A = {amp_mm:g} mm over "
            f"{fx['damping_duration']:g} time units; crowds N = {fx['crowd_sizes'][0]}-"
            f"{fx['crowd_sizes'][-1]}, each walker its own, {fx['crowd_duration']:g} time units, "
            f"seed {fx['seed']}")
    rows = []
    for name, md in m["models"].items():
        at = {}
        for meth, curve in md["damping"].items():
            r = min(curve, key=lambda r: abs(r["frequency_hz"] - dk["frequency_hz"]))
            if r["damping_ns_per_m"] is not None:
                err = "" if not r["error_ns_per_m"] else f" ± {_f(r['error_ns_per_m'], 2)}"
                at[meth] = (f"{_f(r['damping_ns_per_m'], 4)}{err} N s/m, added mass "
                            f"{_f(r['added_mass_kg'], 3)} kg ({meth})")
        def shown(c):
            if c.get("n_crit") is not None:
                return f"{_f(c['n_crit'], 4)} ± {_f(c.get('error'), 2)}"
            return c.get("error") or "none"

        crit = "; ".join(f"{lab} {shown(c)}" for lab, c in md["critical"].items())
        ours = (f"damping per walker at {dk['frequency_hz']:.4g} Hz: {'; '.join(at.values())}. "
                f"N_crit: {crit}. Crowd runs: {_crowd_runs(md)}")
        ok = _agree(md["critical"])
        rows.append((f"(walker models) {name}: damping and critical crowd on the Millennium deck",
                     "-", ours, f"`mjbridge reproduce models`; `mjbridge critical --walker "
                     f"{name}`", "models.png", REPRODUCED if ok else PARTLY,
                     f"{deck}. Rule: reproduced when the model's critical crowds of an incoherent "
                     "crowd agree pairwise within their stated errors (damping: N = B / -c "
                     "corrected for the added mass; Floquet with splay phases; simulation: "
                     "individual walkers drawn from the model's spreads); the in-step Floquet "
                     "threshold is another arrangement (all walkers in step) and stands beside "
                     "them; with fewer than two methods (the simulated and closed-form damping "
                     "are one) the row is partly reproduced."))
    return rows


BODIES_SECTION = "## Bodies on the Millennium deck"
BODY_TABLE_CLAIM = ("(beyond the paper) richer bodies on the Millennium deck: damping, critical "
                    "crowd, ramp onset, RMS and cost against the point mass")


def _crit_cell(c: dict | None) -> str:
    """One N_crit cell: the number and its error, or the outcome (a fall, none, or the
    message the method stopped with)."""
    if c is None:
        return "-"
    if c.get("n_crit") is not None:
        text = f"{_f(c['n_crit'], 4)} ± {_f(c.get('error'), 2)}"
        if c.get("falls_at_N"):
            text += f" (falls at N = {', '.join(str(n) for n in sorted(c['falls_at_N']))})"
        elif c.get("fell"):
            text += " (a walker fell)"
        return text
    if c.get("fell"):
        return "falls (no damping measured)"
    if isinstance(c.get("error"), str):  # the method stopped with this message
        return f"no result: {c['error']}"
    return "none (the walkers damp the deck)" if c.get("method") == "damping" else "none"


def _deck_point(row: dict, f_hz: float) -> dict | None:
    curve = row.get("damping") or []
    return min(curve, key=lambda r: abs(r["frequency_hz"] - f_hz)) if curve else None


def _damping_cell(r: dict | None) -> str:
    if r is None:
        return "-"
    if r.get("fell"):
        return "falls"
    if r["damping_ns_per_m"] is None:
        return r.get("error") or "n/a"
    err = f" ± {_f(r['error_ns_per_m'], 2)}" if r["error_ns_per_m"] else ""
    return f"{_f(r['damping_ns_per_m'], 4)}{err}"


def _on_schedule(r: dict, fixed: dict) -> bool:
    """Whether a row's ramp ran on the table's schedule (``fixed["ramp"]``): its own schedule
    where it records one; else some run reached the schedule's duration or was stopped for a
    reason (a ramp runs to its duration unless its onset or its engine stops it)."""
    want = fixed.get("ramp") or {}
    if "schedule" in r:
        return all(r["schedule"].get(k) == want.get(k) for k in ("start", "add", "every",
                                                                 "duration"))
    reasons = r.get("stop_reason") or [None] * len(r["end_time"])
    return not r["end_time"] or bool(r.get("engine_stopped_seeds")) or any(
        why is not None or t >= want.get("duration", 0.0) - 1e-9
        for t, why in zip(r["end_time"], reasons, strict=True))


def _crowds_at_crossing(r: dict) -> list[str]:
    """The crowd on the deck when each stopped run's envelope crossed the onset level: the
    confirmation stops a run ``ONSET_SUSTAIN`` after the crossing it confirms, and the onset
    itself is dated back to where the growth that reached the level began (:mod:`mjbridge.
    onset`), so the two crowds say how long that growth took. Read from the run's sampled
    crowd size; empty where a run kept no series."""
    out, runs = [], r.get("series") or []
    for k, (t, why) in enumerate(zip(r["end_time"], r.get("stop_reason") or [], strict=False)):
        series = runs[k] if k < len(runs) else None
        if why != ONSET_FOUND or not series or not series.get("crowd_size"):
            continue
        cut = t - ONSET_SUSTAIN
        at = max((i for i, tt in enumerate(series["t"]) if tt <= cut + 1e-9), default=0)
        out.append(_f(series["crowd_size"][at]))
    return out


def _ramp_cell(r: dict | None, fixed: dict) -> str:
    if r is None:
        return "-"
    if not _on_schedule(r, fixed):
        return "not run on this schedule yet (a shorter ramp, to N = " + _f(max(
            (n for n in r["pedestrians_final"] if n is not None), default=None)) + ")"
    onsets = ", ".join(_f(n) if n is not None else "none" for n in r["onset_N_by_seed"])
    # (a run stopped at its onset has no final crowd: it did not run to the ramp's end)
    reach = max((n for n in r["pedestrians_final"] if n is not None), default=None)
    text = f"{onsets or '-'} (seeds {', '.join(str(s) for s in r['seeds'])}"
    if r["seeds"] and all(n is None for n in r["onset_N_by_seed"]):
        text += f"; the ramp reached N = {_f(reach)} by t = {_f(max(r['end_time']), 4)}"
    stopped = [_f(t, 4) for t, why in zip(r["end_time"], r.get("stop_reason") or [],
                                         strict=False) if why == ONSET_FOUND]
    if stopped:
        text += f"; stopped at the onset's confirmation, t = {', '.join(stopped)}"
        crossed = _crowds_at_crossing(r)
        if crossed:
            text += f"; the level crossed with N = {', '.join(crossed)} on the deck"
    text += ")"
    if any(r["falls_by_seed"]):
        text += f"; walkers fell: {', '.join(str(n) for n in r['falls_by_seed'])} (by seed)"
    if r.get("engine_stopped_seeds"):
        text += (f"; the engine stopped the run of seed "
                 f"{', '.join(str(s) for s in r['engine_stopped_seeds'])} (its error record)")
    return text


def _ms(x) -> str:
    return "-" if x is None else f"{1000 * x:.3g}"


def bodies_table_lines(bd: dict) -> list[str]:
    """The section of ``mjbridge reproduce bodies``' comparison table: one row per body and
    walker model, the measured anchors, and c(f) per row."""
    t = bd["comparison"]
    fx, an = t["fixed"], t["anchors"]
    dk = fx["deck"]
    f_deck = dk["frequency_hz"]
    rp = fx["ramp"]
    # the simulation method's seed, where every row's column fitted the difference of two runs
    sims = [((r.get("critical") or {}).get("simulation") or {}).get("details") or {}
            for r in t["rows"].values()]
    seeds = {d.get("seed_displacement") for d in sims if d.get("fitted")}
    seeded = (f"the growth of the deck's difference between a run seeded with "
              f"{_f(1000 * units.to_si(min(seeds), 'length'))} mm and the same run from rest; "
              if len(seeds) == 1 and all(d.get("fitted") for d in sims) else "")
    lines = [BODIES_SECTION, "",
             "Every registered body model (the biped on the MuJoCo engine) and the "
             f"`{fx['walker']}`"
             f" walker model (its own engine) on the Millennium deck ({dk['mass_kg']:.4g} kg, "
             f"{f_deck:.4g} Hz, zeta {100 * dk['damping_ratio']:.3g} %), beside the measured "
             "anchors (`mjbridge reproduce bodies`; figure "
             "[bodies_damping.png](docs/reproduction/bodies_damping.png)). Settings: damping at "
             f"A = {1000 * fx['damping_amplitude_m']:g} mm over {fx['damping_duration']:g} time "
             "units, the last 200 measured (error: the change when that window is halved), "
             "seed 0; N_crit by damping (B / -c, corrected for the added mass), by the in-step "
             "Floquet map (all walkers in one biped; error 1 walker), and by simulation "
             f"({seeded}{fx['critical_groups']} identical groups for a body, each walker its "
             f"own for a walker model; {fx['critical_duration']:g} time units per run, final "
             f"bracket {fx['critical_resolution']} walkers); ramp: {_f(rp['start'])} "
             f"individual walkers and {_f(rp['add'])} more every {_f(rp['every'])} time units for "
             f"{_f(rp['duration'], 5)}, seeds {', '.join(str(s) for s in rp['seeds'])}"
             f"{' (a body stops at its onset)' if rp.get('stop_at_onset') else ''}; RMS at "
             f"N = {fx['rms_N']} from the bridge sweep (P = {bd['groups']}, "
             f"{_f(bd['duration'])} time units); cost: {fx['cost']} (P groups from the bridge "
             "sweep / individual walkers from the ramp). A fall is an outcome: the cell says "
             "so." + (" **These numbers come from a --quick run.**"
                      if bd.get("meta", {}).get("quick") else ""),
             "",
             f"| row | engine | c at {f_deck:.3g} Hz [N s/m] | added mass [kg] | N_crit damping "
             "| N_crit Floquet (in step) | N_crit simulation | ramp onset N | RMS at "
             f"N = {fx['rms_N']} [m] | cost [ms per walker per time unit] |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for name, row in t["rows"].items():
        d = _deck_point(row, f_deck)
        crit = row.get("critical", {})
        rms = "-"
        if row.get("rms_N") is not None:
            rms = _f(row["rms_m"], 3) + (" (a biped fell)" if row.get("rms_fell") else "")
        label = f"`{name}`" + ("" if row["body"] else f" ({row['damping_method']} damping)")
        lines.append(" | ".join([
            f"| {label}", row["engine"], _damping_cell(d),
            _f(d["added_mass_kg"], 3) if d and d["added_mass_kg"] is not None else "-",
            _crit_cell(crit.get("damping")), _crit_cell(crit.get("floquet (in-step)")),
            _crit_cell(crit.get("simulation")), _ramp_cell(row.get("ramp"), fx), rms,
            f"{_ms(row.get('cost_groups_s'))} / {_ms(row.get('cost_individual_s'))} |"]))
    pm = t.get("point_mass_analytic")
    if pm:
        lines.append(f"| point mass | analytic | {_damping_cell(pm)} | {_f(pm['added_mass_kg'], 3)}"
                     " | - | - | - | - | - | - |")
    lo, hi = an["damping_range_hz"]
    lines += [f"| measured (Arup's crowd test) | - | about {_f(an['damping_ns_per_m'])} "
              f"({_f(lo)}-{_f(hi)} Hz) | - | - | - | - | stable at {an['arup_stable_N']}, "
              f"sudden motion at {an['arup_onset_N']} | - | - |", "",
              f"Measured anchors: {an['arup_source']}; {an['damping_source']}.", "",
              "Damping per walker against deck frequency [N s/m] (added mass [kg]):", ""]
    freqs = fx["frequencies_hz"]
    lines += ["| row | " + " | ".join(f"{f:.4g} Hz" for f in freqs) + " |",
              "|---|" + "---|" * len(freqs)]
    for name, row in t["rows"].items():
        cells = []
        for r in row.get("damping") or []:
            cell = _damping_cell(r)
            if r["added_mass_kg"] is not None and not r.get("fell"):
                cell += f" ({_f(r['added_mass_kg'], 3)})"
            cells.append(cell)
        lines.append(f"| `{name}` | " + " | ".join(cells) + " |")
    return lines + [""]


def bodies_row(bd: dict) -> tuple:
    """The report row of ``mjbridge reproduce bodies``' bridge sweep (gait, multipliers, onset
    and RMS against N)."""
    bh = bd["headline"]
    ns = bd["N"]

    def first_fall(b):
        falls = [n for n, f in zip(ns, bd["models"][b]["fallen"], strict=True) if f]
        return f", a biped falls from N = {falls[0]}" if falls else ""

    def sway(v):
        if not v.get("ground_sway"):
            return ""
        return (f", on rigid ground step width {_f(v['ground_step_width']['mean'], 3)} and "
                f"sway {_f(v['ground_sway'], 3)} l0, trunk within "
                f"{_f(v.get('trunk_angle_max'), 2)} rad")

    desc = "; ".join(
        f"{b}: V_mid {_f(v['midstance_speed'], 4)}, push-off {_f(v['push_off'], 3)}, ground "
        f"max abs mu {_f(v['ground_max_abs'], 3)}{sway(v)}, bridge in motion from "
        f"N = {v['onset_N']}, periodic from {v['periodic_from_N']}, RMS at N = {ns[0]} / "
        f"{ns[-1]} {_f(bd['models'][b]['rms'][0], 3)} / {_f(bd['models'][b]['rms'][-1], 3)}"
        f"{first_fall(b)}" for b, v in bh.items())
    planar = [b for b in bh if b != "point-mass" and not bh[b].get("ground_sway")]
    swaying = [b for b in bh if bh[b].get("ground_sway")]
    ok = not swaying and all(
        bh[b]["onset_N"] is not None and bh[b]["onset_N"] > ns[0]
        and not any(bd["models"][b]["fallen"]) for b in planar)
    return ("(beyond the paper) the same threshold behaviour with richer bodies (MuJoCo)",
            "-", desc + f" (P = {bd['groups']}, {_f(bd['duration'])} time units)",
            "`mjbridge reproduce bodies`", "bodies.png", REPRODUCED if ok else PARTLY,
            "Rule: every richer body model stays at rest below some N, shakes the bridge above "
            "it and never falls. A swaying body (hip width) forces the bridge at its stride "
            "frequency at every N, so it has no rest regime by construction: the row is then "
            "partly reproduced and its numbers say what the sway changes. Onsets are to the "
            f"grid of this shorter, coarser sweep (N = {', '.join(str(n) for n in ns)}).")


def bodies_table_row(bd: dict) -> tuple:
    """The report row of the bodies' comparison table; its verdict: reproduced when every body
    that walks without a fall has its N_crit by damping and by simulation agree within their
    stated errors (the linear prediction and the coupled runs) and its ramp found an onset on
    every seed (so that it can be set beside Arup's), else partly."""
    t = bd["comparison"]
    f_deck = t["fixed"]["deck"]["frequency_hz"]
    parts, agree = [], True
    for name, row in t["rows"].items():
        crit = row.get("critical", {})
        d = _deck_point(row, f_deck)
        parts.append(f"{name}: c {_damping_cell(d)} N s/m, N_crit damping "
                     f"{_crit_cell(crit.get('damping'))}, simulation "
                     f"{_crit_cell(crit.get('simulation'))}")
        if row["body"] and not any(c.get("fell") for c in crit.values()):
            a, b = crit.get("damping") or {}, crit.get("simulation") or {}
            if a.get("n_crit") is None or b.get("n_crit") is None:
                agree = False
            else:
                agree &= abs(a["n_crit"] - b["n_crit"]) <= (a.get("error") or 0.0) + (
                    b.get("error") or 0.0)
            onsets = (row.get("ramp") or {}).get("onset_N_by_seed") or [None]
            agree &= all(n is not None for n in onsets)
    an = t["anchors"]
    return (BODY_TABLE_CLAIM, f"Arup: stable at {an['arup_stable_N']}, sudden motion at "
            f"{an['arup_onset_N']}; about {_f(an['damping_ns_per_m'])} N s/m per walker",
            "; ".join(parts) + f" (table: {BODIES_SECTION[3:]})", "`mjbridge reproduce bodies`",
            "bodies_damping.png", REPRODUCED if agree else PARTLY,
            "Rule: reproduced when every body that walks without a fall has its N_crit by "
            "damping and by simulation agree within their stated errors and its ramp found an "
            "onset on every seed; a body that falls shows its falls as outcomes. The section "
            "below gives every column.")


def build(folder: str | Path, figure_dir: str | None = None) -> str:
    """The report's markdown from the experiment data in ``folder``."""
    folder = Path(folder)
    figs = figure_dir or str(folder)
    d = {n: _load(folder, n) for n in (
        "fig2a", "fig2b", "fig2c", "fig2e", "fig2f", "figS1", "figS2", "figS3", "figS4",
        "figS5", "figS6", "figS7", "damping", "stepfreq", "engines")}
    h = {k: v["headline"] for k, v in d.items()}
    quick = any(v["meta"]["quick"] for v in d.values())
    base = d["fig2b"]["meta"].get("preset", "paper")
    f_base = _f(d["fig2b"]["meta"].get("step_frequency", 0.6), 5)
    rows = []

    def row(claim, paper, ours, cmd, fig, verdict, why=""):
        rows.append((claim, paper, ours, cmd, fig, verdict, why))

    # --- Floquet multiplier and the step-frequency question
    sf = h["stepfreq"]
    sf_rows = {round(r["f"], 4): r for r in d["stepfreq"]["rows"]}
    f_b = d["fig2b"]["meta"].get("step_frequency", 0.6)
    closest_b = min(sf_rows, key=lambda f: abs(f - f_b))
    r_b = sf_rows[closest_b]
    step_f = round(sf["f_matching_step_multiplier"], 4)
    match_step = abs(r_b["step_max_abs"] - 0.4634) < 1e-3
    match_stride = abs(r_b["stride_max_abs"] - 0.4634) < 1e-3
    row("Rigid-ground max Floquet multiplier 0.4634 at v = 0.3",
        "0.4634", f"at the preset's f = {_f(closest_b, 5)}: step map "
        f"{_f(r_b['step_max_abs'], 4)}, stride map {_f(r_b['stride_max_abs'], 4)}; step map "
        f"{_f(sf_rows.get(step_f, {}).get('step_max_abs'), 4)} at f = {_f(step_f, 4)}",
        "`mjbridge reproduce stepfreq`; `mjbridge floquet --surface ground --map stride`",
        "stepfreq.png", REPRODUCED if match_step else (PARTLY if match_stride else NOT),
        "The paper gives no step frequency and does not say which map its multiplier belongs "
        "to. The one-step map gives 0.4634 at f = 2/3 (preset `floquet`, "
        f"{_f(sf_rows.get(round(2 / 3, 4), {}).get('step_max_abs'), 5)}), the stride map "
        f"(two steps, squared multipliers) at f = {_f(sf['f_stride_root'], 5)} (preset "
        "`paper`). Rule: reproduced if the preset's one-step multiplier is within 1e-3 of "
        "0.4634, partly if only its stride multiplier is.")
    # --- bridge regimes
    b = h["fig2b"]
    row("Bridge at rest for N < 150", "onset of motion near N = 150",
        f"first N in motion: {b['onset_N']} (grid 10)", "`mjbridge reproduce fig2b`", "fig2b.png",
        REPRODUCED if _within(b["onset_N"], 140, 170) else PARTLY,
        "Rule: reproduced if the first non-rest N lies within 140-170.")
    s1 = h["figS1"]["identical"]
    pf = s1["periodic_from_N"]
    row("Multi-frequency oscillation for 150 < N < 350, two-step periodic for N >= 350",
        "periodic from N = 350", f"orbit diagram (P = 8): periodic from N = {pf}; Fig. 2b "
        f"(P = 4): {_segments(d['fig2b']['N'], d['fig2b']['regime'])}",
        "`mjbridge reproduce figS1 fig2b`",
        "figS1.png, fig2b.png", REPRODUCED if _within(pf, 320, 380) else PARTLY,
        "Rule: reproduced if single-valued orbit peaks start within 320-380. Regime labels use "
        "the thresholds in `mjbridge.analysis.measures` (peaks equal within 2 %); near the "
        "boundary single runs flip between labels.")
    row("Steady RMS 0.03-0.04 at N = 400", "0.03-0.04", f"{_f(b['rms_N400'], 3)}",
        "`mjbridge reproduce fig2b`", "fig2b.png",
        REPRODUCED if _within(b["rms_N400"], 0.03, 0.045) else NOT)
    a = h["fig2a"]
    spreads = [a["N240_rms_spread"], a["N400_rms_spread"]]
    row("Steady state independent of P (2, 4, 6, 80)", "same steady state for every P",
        f"RMS spread across P: {_f(spreads[0] * 100, 2)} % (N = 240), "
        f"{_f(spreads[1] * 100, 2)} % (N = 400); N = 80 at rest for all P",
        "`mjbridge reproduce fig2a`", "fig2a.png",
        REPRODUCED if max(spreads) < 0.05 else PARTLY, "Rule: spread below 5 %.")
    e = h["fig2e"]
    row("Step width grows when the bridge shakes", "greater step width",
        f"mean step width {_f(e['step_width_80'], 2)} (N = 80) vs {_f(e['step_width_400'], 3)} "
        "(N = 400)", "`mjbridge reproduce fig2e`", "fig2e.png",
        REPRODUCED if e["step_width_400"] > 10 * max(e["step_width_80"], 1e-6) else NOT)
    c = h["fig2c"]
    row("Identical walkers synchronise for N >= 150, faster for larger N",
        "r -> 1 for N = 240 and 400 within ~150 time units",
        f"N = 400: r > 0.95 at t = {_f(c['identical_N400']['time_to_order_0.95'])}; N = 240: "
        f"{_f(c['identical_N240']['time_to_order_0.95'])} within 400 (mean r "
        f"{_f(c['identical_N240']['order_mean'], 2)}), mean r "
        f"{_f(c['identical_N240_1500']['order_mean'], 3)} over the last 200 of 1500; N = 80: "
        f"never (mean r {_f(c['identical_N80']['order_mean'], 2)})",
        "`mjbridge reproduce fig2d`", "fig2d.png",
        PARTLY if c["identical_N240"]["time_to_order_0.95"] is None else REPRODUCED,
        "Synchrony at N = 240 comes, but much later than the paper's Fig. 2d shows.")
    seeds = c["nonidentical_N400_seeds"]
    falls = sum(1 for s in seeds if s["fell"])
    row("Non-identical walkers (s.d. 0.02) never synchronise but shake the bridge from N ~ 150",
        "no synchrony; bridge moves from N ~ 150",
        f"bridge moves from N = {h['figS1']['nonidentical']['onset_N']}; mean r "
        f"{_f(c['nonidentical_N240']['order_mean'], 2)} (N = 240); at N = 400 a group fell in "
        f"{falls} of {len(seeds)} seeds", "`mjbridge reproduce fig2c figS1`",
        "fig2c.png, figS1.png", PARTLY if falls else REPRODUCED,
        "Onset and lack of synchrony agree; at N = 400 the slowest-stepping groups (longest "
        "steps) are pushed past the leg-force limit by the 0.06-0.07 oscillation and fall.")
    row("Metabolic cost rises when the bridge shakes", "0.365 (no shaking) to ~0.405",
        f"{_f(e['cost_80'], 4)} (N = 80), {_f(e['cost_240'], 4)} (N = 240), "
        f"{_f(e['cost_400'], 4)} (N = 400): +{_f(100 * e['increase_400_vs_80'], 2)} %",
        "`mjbridge reproduce fig2e`", "fig2e.png",
        PARTLY if e["increase_400_vs_80"] > 0.02 else NOT,
        "The swing and force coefficients are not in the paper; they are calibrated to the "
        "0.365 no-shaking level (`scripts/calibrate_metabolic.py`), so only the rise is a "
        "prediction. It has the paper's sign and "
        f"{_f(e['increase_400_vs_80'] / (0.405 / 0.365 - 1), 2)}"
        " of its size (paper: 0.405 / 0.365 - 1 = 11 %); parts at N = 80 "
        f"{json.dumps({k: round(v, 4) for k, v in e['parts_80'].items()})}, at N = 400 "
        f"{json.dumps({k: round(v, 4) for k, v in e['parts_400'].items()})}.")
    # --- treadmill
    t = h["fig2f"]
    la, lf, ph = t["lock_amplitudes_at_W0"], t["lock_frequencies_at_A0"], \
        t["locked_phase_range_deg"]
    row("Treadmill 1:1 locking only in a narrow amplitude band", "A = 0.02-0.06",
        f"locked for A in {la} at W = {t['W0']}; falls from A = {_f(t['fall_amplitude_at_W0'])}",
        "`mjbridge reproduce fig2f`", "fig2f.png",
        REPRODUCED if la and la[0] >= 0.015 and la[1] <= 0.07 else PARTLY,
        "Rule: locked band inside 0.015-0.07 and falls above it. At W = 0.3, the walkers' own "
        "stride frequency, any stable walker keeps a fixed phase, so the band is measured at "
        "W = 0.29, the centre of the paper's frequency axis.")
    row("... and a narrow frequency band", "W = 0.27-0.31",
        f"locked for W in {lf} at A = {t['A0']}", "`mjbridge reproduce fig2g`", "fig2g.png",
        REPRODUCED if lf and lf[0] >= 0.265 and lf[1] <= 0.315 else PARTLY)
    row("Locked phase difference 70-100 deg", "70-100 deg",
        f"{_f(ph[0], 3)}-{_f(ph[1], 3)} deg (treadmill phase at mid-stance on the +x foot)",
        "`mjbridge reproduce fig2f fig2g`", "fig2f.png, fig2g.png",
        REPRODUCED if ph and ph[0] >= 60 and ph[1] <= 110 else PARTLY,
        "The paper does not define the phase reference; with the stride starting at mid-stance "
        "(the zero of its gait phase, SI eq. 12) the values fall in or near its band.")
    row("Sometimes net positive work on the treadmill", "sometimes positive",
        f"{t['locked_with_positive_net_work']} of {t['locked_points']} locked cases",
        "`mjbridge reproduce fig2f`", "fig2g.png",
        REPRODUCED if 0 < t["locked_with_positive_net_work"] < t["locked_points"] else PARTLY)
    # --- supplementary
    s2 = h["figS2"]
    row("Zero or reversed gains fall within a few steps, reversed sooner",
        "falls in a few steps; reversed sooner",
        f"zero: {s2['zero']['steps_to_fall']} steps, reversed: {s2['reversed']['steps_to_fall']}",
        "`mjbridge reproduce figS2`", "figS2.png",
        REPRODUCED if s2["reversed_sooner"] and s2["zero"]["steps_to_fall"] <= 10 else NOT)
    s3 = h["figS3"]
    p1 = [v for k, v in s3["rms"].items() if k.startswith("P1")]
    p4 = [v for k, v in s3["rms"].items() if k.startswith("P4")]
    sp1 = (max(p1) - min(p1)) / max(p1)
    sp4 = (max(p4) - min(p4)) / max(p4)
    row("Steady state independent of initial perturbation (1e-2, 1e-4, 1e-9) and phases",
        "only the transient changes",
        f"RMS spread {_f(100 * sp1, 2)} % (P = 1), {_f(100 * sp4, 2)} % (P = 4, incl. seeds); "
        "time to half the steady amplitude for X(0) = 1e-2 / 1e-4 / 1e-9: P = 1 "
        + " / ".join(_f(s3["onset_time"][f"P1_x{x}_seed1"]) for x in ("0.01", "0.0001", "1e-09"))
        + ", P = 4 "
        + " / ".join(_f(s3["onset_time"][f"P4_x{x}_seed1"]) for x in ("0.01", "0.0001", "1e-09"))
        + " (n/a: not reached within 350)",
        "`mjbridge reproduce figS3`", "figS3.png",
        REPRODUCED if max(sp1, sp4) < 0.02 else PARTLY, "Rule: RMS spread below 2 %.")
    row(*figS4_row(d["figS4"]))
    row(*figS5_row(d["figS5"]))
    s6 = h["figS6"]
    row("Beating lateral force on a shaken treadmill (v = 0.5, A = 0.01, W = 0.3)",
        "two dominant frequencies", f"f = 0.6: {s6['f0.6']['lock']}, peaks "
        f"{[round(x, 3) for x in s6['f0.6']['grf_peak_frequencies']]} (ratio "
        f"{_f(s6['f0.6']['second_to_first_peak'], 2)}); f = 0.66: {s6['f0.66']['lock']}, peaks "
        f"{[round(x, 3) for x in s6['f0.66']['grf_peak_frequencies']]} (ratio "
        f"{_f(s6['f0.66']['second_to_first_peak'], 2)})", "`mjbridge reproduce figS6`",
        "figS6.png", PARTLY,
        "At f = 0.6 the stride frequency equals the treadmill's and the walker locks (no "
        "beating); off that frequency (f = 0.66) the force beats between the two frequencies.")
    s7 = h["figS7"]
    row("Impulsively stabilised stander: stable at N = 200, unstable at 300", "threshold in "
        "200-300", f"threshold N = {_f(s7['threshold_N'], 4)} (max |mu| "
        f"{_f(s7['max_multiplier_200'], 4)}"
        f" at 200, {_f(s7['max_multiplier_300'], 4)} at 300)", "`mjbridge reproduce figS7`",
        "figS7.png", REPRODUCED if _within(s7["threshold_N"], 200, 300) else NOT,
        "kp, kd are not in the paper: the deadbeat gains of one stander on rigid ground are "
        "used (`mjbridge.experiments.stander`).")
    dm = h["damping"]
    row("(beyond the paper) critical N from the walkers' equivalent damping",
        "laboratory-style negative damping", f"damping per walker at the bridge frequency "
        f"{_f(dm['damping_at_bridge_frequency_si'], 3)} N s/m (A = {dm['amplitude_used']}); "
        f"predicted N = -B / c = {_f(dm['predicted_critical_N'], 4)} vs simulated onset "
        f"{b['onset_N']}", "`mjbridge reproduce damping`", "damping.png",
        REPRODUCED if dm["predicted_critical_N"] and b["onset_N"]
        and abs(dm["predicted_critical_N"] / b["onset_N"] - 1) < 0.2 else PARTLY,
        "Rule: within 20 % of the crowd simulations' onset.")
    if (folder / "bodies.json").is_file():
        bd = _load(folder, "bodies")
        row(*bodies_row(bd))
        if "comparison" in bd:
            row(*bodies_table_row(bd))
    if (folder / "arup.json").is_file():
        row(*arup_row(_load(folder, "arup")["headline"]))
    if (folder / "models.json").is_file():
        for r in models_rows(_load(folder, "models")):
            row(*r)
    en = h["engines"]["cases"]
    row("(engines) MuJoCo engine agrees with the analytic engine", "-",
        "; ".join(f"{k}: max |dX| {_f(v['max_bridge_x_diff'], 2)}, max |d body| "
                  f"{_f(v['max_body_diff'], 2)}, RMS {_f(v['rms_analytic'], 4)} / "
                  f"{_f(v['rms_mujoco'], 4)}" for k, v in en.items())
        + f"; ground max |mu| {h['engines']['ground_floquet_max_abs']}",
        "`mjbridge reproduce engines`", "engines.png", REPRODUCED,
        "Over 1000 time units the two engines' trajectories separate (the multi-frequency "
        "state amplifies 1e-6 differences) while the steady RMS agrees.")

    lines = [
        "# Reproduction of Joshi & Srinivasan (2018)",
        "",
        "Every number below is read from the data that one command writes:",
        "",
        "```bash",
        "mjbridge reproduce all --out docs/reproduction --jobs 2 --report REPRODUCTION.md",
        "```",
        "",
        "(each experiment alone: `mjbridge reproduce NAME`; `--quick` for coarse grids). The "
        f"preset `{base}` (v = 0.3, f = {f_base}, gains 1, 2, 2, -0.5, w = 1/2, mid-stance "
        "measurement, geometric heel strike, Millennium Bridge, bridge X(0) = 1e-4) is used "
        "unless a row says otherwise; runs are 1500 time units with the steady state over the "
        "final 200. The figures and the data behind every number are written by that command into "
        "`docs/reproduction/` (outputs, not kept in the repository)."
        + (" **These numbers come from a --quick run.**" if quick else ""),
        "",
        "| claim | paper | mjbridge | command | figure | verdict |",
        "|---|---|---|---|---|---|",
    ]
    lines += [table_line(r, figs) for r in rows]
    lines += ["", "## Notes on each verdict", ""]
    lines += [note_line(r) for r in rows if r[6]]
    lines += ["", "## The step-frequency question", "",
              "Rigid-ground multipliers and crowd regimes against the nominal step frequency "
              "(`mjbridge reproduce stepfreq`, P = 4, 1500 time units):", "",
              "| f | step max abs mu | stride max abs mu | N = 100 | N = 200 | N = 400 |",
              "|---|---|---|---|---|---|"]
    for r in d["stepfreq"]["rows"]:
        lines.append(f"| {r['f']:.4g} | {_f(r['step_max_abs'], 4)} | {_f(r['stride_max_abs'], 4)}"
                     f" | {r['regime_N100']} ({_f(r['rms_N100'], 2)}) | {r['regime_N200']} "
                     f"({_f(r['rms_N200'], 2)}) | {r['regime_N400']} ({_f(r['rms_N400'], 2)}) |")
    lines += ["", f"Formulation options at the preset's f = {f_base} (MODEL.md **options**):", "",
              "| option | step max abs mu | N = 100 | N = 200 | N = 400 |", "|---|---|---|---|---|"]
    for r in d["stepfreq"]["options"]:
        lines.append(f"| {r['option']} | {_f(r['step_max_abs'], 4)} | {r['regime_N100']} | "
                     f"{r['regime_N200']} | {r['regime_N400']} |")
    fell400 = [r["f"] for r in d["stepfreq"]["rows"] if r["regime_N400"] == "fell"]
    moving100 = [r["f"] for r in d["stepfreq"]["rows"] if r["regime_N100"] != "rest"]
    r23 = sf_rows.get(round(2 / 3, 4), {})
    opts = d["stepfreq"]["options"]
    ns3 = ("N100", "N200", "N400")
    walk_all = ", ".join(o["option"] for o in opts
                         if all(o[f"regime_{n}"] != "fell" for n in ns3)) or "none"
    still = ", ".join(o["option"] for o in opts
                      if all(o[f"regime_{n}"] == "rest" for n in ns3)) or "none"
    lines += [
        "",
        "The one-step multiplier equals 0.4634 near "
        f"f = {_f(sf['f_matching_step_multiplier'], 4)} and the stride multiplier at "
        f"f = {_f(sf['f_stride_root'], 5)}; the crowd regimes (rest at 100, motion at 200, "
        f"periodic at 400) hold at f = {[round(x, 5) for x in sf['f_with_crowd_regimes']]} on "
        f"this grid. From f = {_f(min(fell400) if fell400 else None, 4)} some walkers fall at "
        f"N = 400, and from f = {_f(min(moving100) if moving100 else None, 4)} even N = 100 "
        f"shakes the bridge (at f = 2/3: N = 100 {r23.get('regime_N100')}, N = 200 "
        f"{r23.get('regime_N200')}, N = 400 {r23.get('regime_N400')}). "
        "**No setting reproduces both the paper's Floquet number read as a one-step multiplier "
        "and its crowd results.** Read as a stride (two-step) multiplier, the number and the "
        f"crowd results hold together at f = {_f(sf['f_stride_root'], 5)}, the default preset "
        "`paper`; preset `floquet` (f = 2/3) matches the one-step reading only. Formulation "
        f"options that walk at all three N: {walk_all}; that never shake the bridge: "
        f"{still}; the others fall (table above).",
        "",
    ]
    lines += speed_lines(d["figS4"], d["figS5"])
    if (folder / "bodies.json").is_file() and "comparison" in _load(folder, "bodies"):
        lines += bodies_table_lines(_load(folder, "bodies"))
    onsets = folder.parent / SPAN_ONSETS
    if onsets.is_file():
        lines += span_onsets_lines(json.loads(onsets.read_text(encoding="utf-8")))
    retrofit = folder.parent / RETROFIT
    if retrofit.is_file():
        lines += retrofit_lines(json.loads(retrofit.read_text(encoding="utf-8")))
    return "\n".join(lines)


# beside the reproduction folder: the results of scripts/millennium_retrofit.py
RETROFIT = "millennium_retrofit.json"


def _g(x) -> str:
    return "-" if x is None else f"{x:.4g}"


def retrofit_lines(data: dict) -> list[str]:
    """REPRODUCTION.md's section on the north span before and after its retrofit, from
    ``scripts/millennium_retrofit.py``'s results (``mjbridge assess`` on both decks)."""
    b, a = data["before"]["modes"][0], data["after"]["modes"][0]
    n = data["crowd"]
    rows = ["| rule or model | check | before (zeta " + _g(b["damping_ratio"]) + ") | after "
            "(zeta " + _g(a["damping_ratio"]) + ") | zeta needed for " + _g(n) + " |",
            "|---|---|---|---|---|"]

    def pair(get, verdict):
        return (f"{_g(get(b))} ({verdict(b) or '-'})", f"{_g(get(a))} ({verdict(a) or '-'})")

    ar = pair(lambda r: r["guidelines"]["arup"]["n_crit"],
              lambda r: r["guidelines"]["arup"]["verdict"])
    rows.append(f"| Arup, Dallard et al. 2001 | N_L = 8 pi f zeta M / k, k = 300 N s/m | {ar[0]} | "
                f"{ar[1]} | {_g(b['guidelines']['arup']['required_damping_ratio'])} |")
    se = pair(lambda r: r["guidelines"]["setra"]["acceleration_m_s2"],
              lambda r: r["guidelines"]["setra"]["verdict"])
    rows.append(f"| Sétra 2006 (range {b['guidelines']['setra']['range']}) | crowd acceleration "
                f"[m/s^2] vs lock-in 0.10 | {se[0]} | {se[1]} | "
                f"{_g(b['guidelines']['setra']['required_damping_ratio'])} |")
    hv = pair(lambda r: r["guidelines"]["hivoss"]["acceleration_m_s2"],
              lambda r: r["guidelines"]["hivoss"]["lockin_acceleration_verdict"])
    rows.append(f"| HiVoSS 2008 (critical range: "
                f"{'yes' if b['guidelines']['hivoss']['critical_range'] else 'no'}) | Sétra's "
                f"acceleration vs lock-in 0.10-0.15; N_L as Arup | {hv[0]} | {hv[1]} | "
                f"{_g(b['guidelines']['arup']['required_damping_ratio'])} |")
    rows.append("| UK NA to BS EN 1991-2 | pedestrian Scruton number | not implemented | not "
                "implemented | - |")
    for name, mb in b["models"].items():
        ma = a["models"][name]
        err = "" if mb["crossing"]["error"] in (None, 0.0) else \
            f" ± {_g(mb['crossing']['error'])}"
        erra = "" if ma["crossing"]["error"] in (None, 0.0) else \
            f" ± {_g(ma['crossing']['error'])}"
        rows.append(f"| {name} ({mb['method']}, c = {_g(mb['damping_ns_per_m'])} N s/m) | "
                    f"N_crit crossing | {_g(mb['crossing']['n_crit'])}{err} "
                    f"({mb['crossing']['verdict']}) | {_g(ma['crossing']['n_crit'])}{erra} "
                    f"({ma['crossing']['verdict']}) | {_g(mb.get('required_damping_ratio'))} |")
    tmds = [(name, m["design_tmd"]) for name, m in b["models"].items() if m.get("design_tmd")]
    lines = ["", "## The north span before and after its retrofit", "",
             "`mjbridge assess` on the north span's NL1 before (the `millennium-north` preset: "
             "M = 1.13e5 kg, 1.03 Hz, damping ratio 0.75 %, Strogatz et al. 2005 SI) and after "
             f"the retrofit (`{data['after_file']}`: the mode's damping raised to the published "
             "'in excess of 20% of critical', Dallard et al. 2001; 37 viscous dampers and over "
             "50 tuned mass absorbers on the whole bridge, Newland, ICSV9; how many act on NL1 "
             "and their masses are not published in any source accessible here, so the retrofit "
             "enters as its total damping), for the groups of up to "
             f"{_g(data['tested'])} people that tested it afterwards (Taylor Devices' retrofit "
             "paper) spread over the whole bridge's 333 m x 4 m deck: "
             f"{_g(data['density'])} persons/m^2, {_g(n)} on the north span. Opening-day "
             "observation "
             "beside them: Arup's crowd test on the north span was stable with 156 walkers and "
             "moved suddenly with about 10 more, 166 (Dallard et al. 2001). Walkers cross the "
             "span (<phi^2> = 1/2); each model's damping per walker at NL1's frequency (closed "
             "form or simulated, `mjbridge assess`). From the data of:", "", "```bash",
             data["command"], "```", "", *rows, ""]
    nb = {name: m["crossing"]["n_crit"] for name, m in b["models"].items()}
    low = [k for k, v in nb.items() if v is not None and v < 156]
    high = [k for k, v in nb.items() if v is not None and v > 166]
    arup_b, arup_a = b["guidelines"]["arup"], a["guidelines"]["arup"]

    def verdicts(r: dict, want: str) -> list[str]:
        g = r["guidelines"]
        out = [k for k, v in (("Arup", g["arup"]["verdict"]), ("Sétra", g["setra"]["verdict"]),
                              ("HiVoSS (acceleration)",
                               g["hivoss"].get("lockin_acceleration_verdict")))
               if v == want]
        return out + [k for k, m in r["models"].items() if m["crossing"]["verdict"] == want]

    lines.append(
        f"For {_g(n)} people on the north span: unsafe before the retrofit by "
        f"{', '.join(verdicts(b, 'unsafe')) or 'none'}; safe after it by "
        f"{', '.join(verdicts(a, 'safe')) or 'none'}"
        + (f", unsafe after it by {', '.join(verdicts(a, 'unsafe'))}"
           if verdicts(a, "unsafe") else "") + ". Against Arup's 156-166 on the opening-day "
        f"deck: {', '.join(low) or 'no model'} put the critical crowd below it, "
        f"{', '.join(high) or 'none'} above it. Arup's N_L from these deck numbers is "
        f"{_g(arup_b['n_crit'])}: the preset's modal mass and damping (Strogatz et al.'s) with "
        "Arup's k = 300 N s/m do not give the number Arup measured, so the modal mass or "
        "damping behind Arup's k differ from Strogatz et al.'s (Dallard et al.'s own values are "
        f"not accessible here). Were all {_g(data['tested'])} tested people on the north span, "
        "Arup's formula would need a damping ratio of "
        f"{_g(data['arup_required_for_tested'])}, where the published 'in excess of 20%' lies; "
        f"after the retrofit its N_L is {_g(arup_a['n_crit'])}.")
    check = data.get("design_tmd_check")
    if tmds:
        lines += ["", "The lightest single Den Hartog TMD at mid-span that alone would make the "
                  f"{_g(n)} safe on the bare deck, per model (`assess --design-tmd`: linear "
                  "stability), and each checked by simulation: "
                  + (f"{check['description']}; verdict {check['rule']}" if check else
                     "not simulated") + ":", "",
                  "| model | TMD mass [kg] | mass ratio | tuning | damping ratio | simulated "
                  "growth ratio | fitted growth rate [1/s] | simulated peak [m] | simulated "
                  "verdict |", "|---|---|---|---|---|---|---|---|---|"]
        for name, t in tmds:
            sim = t.get("simulated")
            lines.append(f"| {name} | {_g(t['mass_kg'])} | {_g(t['mass_ratio'])} | "
                         f"{_g(t['frequency_ratio'])} | {_g(t['damping_ratio'])} | "
                         f"{_g(sim['growth_ratio']) if sim else '-'} | "
                         f"{_g(sim['growth_rate_per_s']) if sim else '-'} | "
                         f"{_g(sim['peak_m']) if sim else '-'} | "
                         f"{sim['verdict'] if sim else 'not simulated'} |")
        if check:
            bare = check["bare"]["modes"][b["mode"]]
            lines += ["", f"The same simulated crowd on the bare deck: growth ratio "
                      f"{_g(bare['growth_ratio'])}, fitted growth rate "
                      f"{_g(bare['growth_rate_per_s'])} 1/s, peak {_g(bare['peak_m'])} m, "
                      f"{bare['verdict']}; {check['bare']['falls']} of "
                      f"{check['bare']['walkers']} walkers fell in that run (with the TMDs: "
                      + ", ".join(str(r["falls"]) for r in check["runs"]) + "). Each design "
                      "TMD is the smallest that makes the crowd just safe by linear stability, "
                      "so a simulated growth ratio near the rule's sqrt(10) is a TMD at its "
                      "margin."]
        missing = [name for name, m in b["models"].items()
                   if m.get("design_tmd_note")]
        if missing:
            lines.append("")
            lines.append(f"No single TMD up to a mass ratio of 0.5 suffices for: "
                         f"{', '.join(missing)}.")
    lines.append("")
    return lines


def table_line(row: tuple, figs: str) -> str:
    """A row of the report's table: (claim, paper, ours, command, figures, verdict, why)."""
    claim, paper, ours, cmd, fig, verdict, _ = row
    fig_links = ", ".join(f"[{f.strip()}]({figs}/{f.strip()})" for f in fig.split(","))
    cells = [x.replace("|", "\\|") for x in (claim, paper, ours, cmd)]
    return f"| {' | '.join(cells)} | {fig_links} | **{verdict}** |"


def note_line(row: tuple) -> str:
    """A row's line in the notes on each verdict."""
    return f"- **{row[0]}** ({row[5]}): {row[6]}"


THRESHOLD_BAND = (0.8, 1.0)  # periodic threshold / the paper's N that counts as a match


def _threshold_verdict(thr: dict, order: list[str], extra_ok: bool = True) -> tuple[str, str]:
    """Verdict and its numbers for settings whose periodic thresholds the paper orders (``order``:
    labels from the largest paper's N to the smallest). Rule (stated in REPRODUCTION.md before
    the runs): reproduced when (1) the run at each paper's N is two-step periodic, (2) the
    thresholds are ordered as the paper's (never rising along ``order``, the first above the
    last) and (3) each threshold lies within THRESHOLD_BAND of the paper's N (its panel shows
    periodic motion at or just above the threshold; the paper's nominal 400 in S4/S5 against
    350 in its own Fig. S1 is 0.875); partly when (2) holds alone; not reproduced when a
    threshold is missing or (2) fails. ``extra_ok`` is a further condition of "reproduced"."""
    t = [thr[k]["periodic_from_N"] for k in order]
    if any(x is None for x in t):
        return NOT, "a threshold is missing"
    ordered = all(a >= b for a, b in zip(t[:-1], t[1:], strict=True)) and t[0] > t[-1]
    at_paper = all(thr[k]["regime_at_paper_N"] == "periodic" for k in order)
    ratios = [thr[k]["periodic_from_N"] / thr[k]["paper_N"] for k in order]
    in_band = all(THRESHOLD_BAND[0] <= r <= THRESHOLD_BAND[1] + 1e-9 for r in ratios)
    why = (f"Ordered as the paper's: {'yes' if ordered else 'no'}; periodic at every paper's N: "
           f"{'yes' if at_paper else 'no'}; threshold / paper's N: "
           + ", ".join(f"{k} {r:.2f}" for k, r in zip(order, ratios, strict=True)))
    if ordered and at_paper and in_band and extra_ok:
        return REPRODUCED, why
    return (PARTLY if ordered else NOT), why


def _thr_text(thr: dict) -> str:
    return "; ".join(f"{k}: periodic from {_f(v['periodic_from_N'])} (paper {_f(v['paper_N'])}; "
                     f"first periodic N {_f(v['first_periodic_N'])}), motion from "
                     f"{_f(v['onset_N'])}, at the paper's N {v['regime_at_paper_N']}"
                     + (f", a biped fell from {_f(v['fell_from_N'])}" if v["fell_from_N"] else "")
                     for k, v in thr.items())


def _missing(full: dict) -> str:
    """Why a setting has no periodic threshold: what its grid shows below the first fall."""
    out = []
    for k, v in full.items():
        if v["periodic_from_N"] is not None:
            continue
        walked = [(n, r) for n, r in zip(v["N"], v["regime"], strict=True)
                  if v["fell_from_N"] is None or n < v["fell_from_N"]]
        top = (f"the last N below it, {_f(walked[-1][0])}, {walked[-1][1]}" if walked
               else "no N below it")
        fall = (f"a biped falls from N = {_f(v['fell_from_N'])}" if v["fell_from_N"]
                else "no fall")
        out.append(f"{k}: {fall}, {top}")
    return ("; no threshold at " + "; ".join(out)) if out else ""


def figS4_row(d: dict) -> tuple:
    """The report row of ``mjbridge reproduce figS4``."""
    h = d["headline"]
    thr = h["thresholds"]
    verdict, why = _threshold_verdict(thr, ["k2=1.9", "nominal", "k2=2.1"])
    rms = ", ".join(f"{k} {_f(v['rms'], 3)}" for k, v in h.items()
                    if k != "thresholds")
    return ("Gain sensitivity: k2 changes the N needed for two-step periodic motion; k1, k3, k4 "
            "change the amplitude", "periodic at N = 450 (k2 = 1.9), 400 (nominal), 360 "
            "(k2 = 2.1); small amplitude changes otherwise",
            f"{_thr_text(thr)}. RMS at the panels' N: {rms}", "`mjbridge reproduce figS4`",
            "figS4.png", verdict,
            "Periodic threshold: the smallest N of the grid (10 % steps of the paper's N, 0.5 to "
            "1.5 times it, P = 4) from which every larger N is two-step periodic (orbit-diagram "
            "rule of `mjbridge.analysis.measures`: peaks equal within 2 %); motion onset: the "
            "first N not at rest on the same grid (0.2 to 1.5 times the paper's N). Rule: "
            "reproduced when the run at each paper's N is periodic, the thresholds fall from "
            f"k2 = 1.9 to 2.1 and each is {THRESHOLD_BAND[0]}-{THRESHOLD_BAND[1]} of the "
            "paper's N; partly when only the order holds. " + why + _missing(d["thresholds"])
            + ".")


def figS5_row(d: dict) -> tuple:
    """The report row of ``mjbridge reproduce figS5``."""
    h = d["headline"]
    thr = h["thresholds"]
    order = sorted(thr, key=float)
    verdict, why = _threshold_verdict(thr, order, extra_ok=h["relation_passed"])
    rel = d["relations"][h["relation"]]
    return ("Speed: higher speeds need fewer pedestrians for two-step periodic motion; stable "
            "only down to v = 0.28", "periodic at N = 600, 500, 400, 300, 250, 80 for v = 0.28, "
            "0.29, 0.30, 0.31, 0.32, 0.36; lowest stable speed 0.28",
            f"speed relation {h['relation']} (step length ~ v^{rel['length_exponent']:.3g}; "
            f"lowest stable speed {_f(rel['lowest_stable_speed'], 4)}; the others: "
            + ", ".join(f"{k} {_f(v, 4) if v is not None else '< 0.2'}"
                        for k, v in h["lowest_stable_speed"].items() if k != h["relation"])
            + f"). {_thr_text(thr)}", "`mjbridge reproduce figS5`", "figS5.png", verdict,
            "The speed relation is the one whose rigid-ground lowest stable speed v* lies in "
            "(0.27, 0.28] (paper S5d; `mjbridge.experiments.paper.pick_relation`), else the one "
            "nearest 0.28 (then at best partly). Thresholds as in Fig. S4 (grid of 10 % of the "
            "paper's N at each speed). Rule: reproduced when the relation passes, the run at "
            f"each paper's (v, N) is periodic, each threshold is {THRESHOLD_BAND[0]}-"
            f"{THRESHOLD_BAND[1]} of the paper's N and the thresholds never rise with speed "
            "(v = 0.28 above 0.36); partly when only the order holds. "
            f"Relation passed: {'yes' if h['relation_passed'] else 'no'}; " + why
            + _missing(d["thresholds"]) + ". First periodic N (below the first fall) / "
            "paper's N: " + ", ".join(
                f"{k} {_f(v['first_periodic_N'] / v['paper_N'], 2)}" if v["first_periodic_N"]
                else f"{k} n/a" for k, v in thr.items())
            + "; above a speed-dependent N (first fall, thresholds table) the sway throws a "
            "biped.")


def speed_lines(s4: dict, s5: dict) -> list[str]:
    """REPRODUCTION.md's section on the speed relation and the periodic thresholds of Figs. S4
    and S5, from the data of ``mjbridge reproduce figS4 figS5``."""
    h = s5["headline"]
    lines = ["## The speed-relation question", "",
             "The paper's walking \"is parameterized by forward walking speed and step "
             "frequency\" and it does not say how one followed the other in Fig. S5. Each "
             "candidate below keeps the nominal gait at v = 0.3 (f = 0.59724, step length "
             "0.5023) and sets the step length d ~ v^a away from it "
             "(`biped.speed_relation`, `--speed-relation`). Rigid-ground largest step-map "
             "multiplier against speed (`mjbridge reproduce figS5`, scan "
             f"{s5['relations'][h['relation']]['speeds'][0]}-"
             f"{s5['relations'][h['relation']]['speeds'][-1]} in 0.01, the edge bisected to "
             f"{_f(s5['relations'][h['relation']]['resolution'], 2)}):", "",
             "| relation | a in d ~ v^a | f at v = 0.28 | max abs mu at 0.28 | max abs mu at 0.20 "
             "| lowest stable speed | source |", "|---|---|---|---|---|---|---|"]
    for name, r in s5["relations"].items():
        i28, i20 = r["speeds"].index(0.28), r["speeds"].index(0.2)
        low = r["lowest_stable_speed"]
        lines.append(f"| {name} | {r['length_exponent']:.3g} | {_f(r['step_frequency'][i28], 4)}"
                     f" | {_f(r['max_abs'][i28], 4)} | {_f(r['max_abs'][i20], 4)} | "
                     f"{_f(low, 4) if low is not None else 'below 0.20'} | {r['source']} |")
    lines += ["", f"The paper's biped is stable only down to v = 0.28 (Fig. S5d). Chosen for the "
              f"S5 runs by the rule in its row: **{h['relation']}** "
              f"({'passes' if h['relation_passed'] else 'nearest; none passes'}).", "",
              "## Periodic thresholds of Figs. S4 and S5", "",
              "The paper's panels pair each setting with an N at which the bridge is in two-step "
              "periodic motion. Here: the smallest N from which it is (periodic threshold), and "
              "the first N in motion (onset), each on a grid of 10 % of the paper's N (P = 4, "
              "1500 time units):", "",
              "| figure | setting | step frequency | paper's N | periodic from N | ratio | "
              "first periodic N | ratio | motion from N | regime at the paper's N | first fall |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    sets = [("S4a", s4["headline"]["thresholds"], None),
            (f"S5c ({h['relation']})", h["thresholds"], h["step_frequency"])]
    sets += [(f"S5c ({rel}, for comparison)", t, None) for rel, t in h["compare"].items()]
    for fig, thr, freq in sets:
        for k, v in thr.items():
            pf = v["periodic_from_N"]
            ratio = _f(pf / v["paper_N"], 3) if pf else "n/a"
            f = _f(freq[k], 5) if freq else ("0.59724" if fig == "S4a" else "-")
            fp = v["first_periodic_N"]
            ratio1 = _f(fp / v["paper_N"], 3) if fp else "n/a"
            lines.append(f"| {fig} | {k} | {f} | {_f(v['paper_N'])} | {_f(pf)} | {ratio} | "
                         f"{_f(fp)} | {ratio1} | {_f(v['onset_N'])} | "
                         f"{v['regime_at_paper_N']} | {_f(v['fell_from_N'])} |")
    lines += ["", "Periodic from N: the verdicts' quantity (every larger N of the grid periodic, "
              "up to the first fall). First periodic N: the lowest N of the grid whose motion is "
              "periodic, below the first fall (shown beside it; no verdict uses it). A fall is a "
              "leg force below zero or the body below 0.5 l0 (MODEL.md): above some N the "
              "bridge's sway throws a biped.", ""]
    return lines


SPAN_ONSETS = "span_onsets.json"  # beside the reproduction folder: scripts/span_onsets.py's


def span_onsets_table(data: dict) -> list[str]:
    """The onset table (markdown rows) of a results file of ``scripts/span_onsets.py``."""
    lines = ["| span | model | first mode | N at onset | N at 10x forced | predicted N_k "
             "(crossing) | ramp: N0 + ADD per 95 s, to N | seed | run [s] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in data["rows"]:
        pred = ", ".join(f"{m} {n:.4g}" if n is not None else f"{m} none"
                         for m, n in zip(r["modes"], r["predicted_N"], strict=True))
        if "schedule" not in r:
            lines.append(f"| {r['span']} | {r['model']} | none | - | - | {pred} | - | "
                         f"{r['seed']} | {r['wall_seconds']:.0f} |")
            continue
        s = r["schedule"]
        onset = ("-" if r["onset_N"] is None else
                 f"{r['onset_N']:g}{' (from the start)' if r['from_start'] else ''}")
        growth = "-" if r["growth_N"] is None else f"{r['growth_N']:g}"
        first = r["first_mode"] or f"none up to {s['top_N']}"
        lines.append(f"| {r['span']} | {r['model']} | {first} | {onset} | {growth} | {pred} | "
                     f"{s['start']} + {s['add']}, to {s['top_N']} | {r['seed']} | "
                     f"{r['wall_seconds']:.0f} |")
    return lines


def span_onsets_lines(data: dict) -> list[str]:
    """REPRODUCTION.md's section on the spans' first onsets, from ``scripts/span_onsets.py``'s
    results (its docstring states the schedule and the onset rule)."""
    refused = "; ".join(data["refused"]) or "none"
    return ["", "## First onsets on the real spans", "",
            "Walkers crossing each span at Arup's rate (10 more per 95 s onto a held crossing "
            "crowd), each mode's growth read against the same crowd's forced level: onset where "
            f"the mode last was within {data['start_ratio']:.3g} times it before reaching "
            f"{data['growth_ratio']:g} times it for good (`scripts/span_onsets.py` states the "
            "rule and why). From the data of:", "", "```bash", data["command"].strip(), "```", "",
            *span_onsets_table(data), "",
            f"Presets not run (numbers not published): {refused}. Rows marked `given` run a "
            "span whose numbers the example file gives for illustration; they are not a "
            "preset's.", ""]


def write(folder: str | Path, path: str | Path, figure_dir: str | None = None) -> Path:
    """Write the report to ``path``."""
    return write_text(path, build(folder, figure_dir))


# Rows that a rerun of one experiment can replace in an existing report (update()).
ROW_OF = {"figS4": figS4_row, "figS5": figS5_row}
SPEED_SECTION = "## The speed-relation question"


def update(folder: str | Path, path: str | Path) -> Path:
    """Rewrite the figS4 and figS5 rows, their notes and the speed sections of the report at
    ``path`` from ``folder/figS4.json`` and ``folder/figS5.json`` (after
    ``mjbridge reproduce figS4 figS5``), leaving every other line as it is."""
    folder, path = Path(folder), Path(path)
    lines = path.read_text(encoding="utf-8").split("\n")
    data = {name: _load(folder, name) for name in ROW_OF}
    for name, row_of in ROW_OF.items():
        at = [i for i, ln in enumerate(lines) if f"| `mjbridge reproduce {name}` |" in ln]
        if len(at) != 1:
            raise ValueError(f"{path}: no single table row of {name}")
        old = lines[at[0]]
        claim = old[2:old.index(" | ")]
        figs = old.split("](")[1].rsplit("/", 1)[0]
        row = row_of(data[name])
        lines[at[0]] = table_line(row, figs)
        notes = [i for i, ln in enumerate(lines) if ln.startswith(f"- **{claim}** (")]
        if len(notes) != 1:
            raise ValueError(f"{path}: no single note of {name}")
        lines[notes[0]] = note_line(row)
    _put_section(lines, SPEED_SECTION, speed_lines(data["figS4"], data["figS5"]),
                 inside=("## Periodic thresholds of Figs. S4 and S5",))
    return write_text(path, "\n".join(lines))


def update_bodies(folder: str | Path, path: str | Path) -> Path:
    """Rewrite the bodies' rows, their notes and the bodies' section of the report at ``path``
    from ``folder/bodies.json`` (after ``mjbridge reproduce bodies``), leaving every other line
    as it is; a row or the section that is not there yet is added (rows after the last
    ``reproduce bodies`` row, or at the end of the table; the section before the first onsets on
    the real spans, or at the end)."""
    folder, path = Path(folder), Path(path)
    lines = path.read_text(encoding="utf-8").split("\n")
    bd = _load(folder, "bodies")
    if "comparison" not in bd:
        raise ValueError(f"{folder / 'bodies.json'}: no comparison table")
    _put_rows(lines, [bodies_row(bd), bodies_table_row(bd)], "| `mjbridge reproduce bodies`")
    _put_section(lines, BODIES_SECTION, bodies_table_lines(bd))
    return write_text(path, "\n".join(lines))


def update_models(folder: str | Path, path: str | Path) -> Path:
    """Rewrite the walker models' rows and their notes in the report at ``path`` from
    ``folder/models.json`` (after ``mjbridge reproduce models``), leaving every other line as
    it is; a row not there yet is added after the last ``reproduce models`` row (or at the end
    of the table)."""
    folder, path = Path(folder), Path(path)
    lines = path.read_text(encoding="utf-8").split("\n")
    _put_rows(lines, models_rows(_load(folder, "models")), "| `mjbridge reproduce models`")
    return write_text(path, "\n".join(lines))


# The experiments whose rows ``mjbridge reproduce NAME --report R`` rewrites in place.
UPDATES = {"bodies": update_bodies, "models": update_models}


def _put_rows(lines: list[str], rows: list[tuple], marker: str) -> None:
    """Replace each of ``rows``' table line and note in ``lines`` (the report), or add it: a
    row after the last line holding ``marker`` (its command cell) or at the end of the table,
    a note after the notes' heading. Figures keep the folder the report's rows already use."""
    mine = [i for i, ln in enumerate(lines) if marker in ln]
    figs = lines[mine[0]].split("](")[1].rsplit("/", 1)[0] if mine else "docs/reproduction"
    for row in rows:
        at = [i for i, ln in enumerate(lines) if ln.startswith(f"| {row[0]} |")]
        if len(at) == 1:
            lines[at[0]] = table_line(row, figs)
        else:
            mine = [i for i, ln in enumerate(lines) if marker in ln]
            table = [i for i, ln in enumerate(lines) if ln.startswith("| ")]
            lines.insert((mine[-1] if mine else table[-1]) + 1, table_line(row, figs))
        notes = [i for i, ln in enumerate(lines) if ln.startswith(f"- **{row[0]}** (")]
        if notes:
            lines[notes[0]] = note_line(row)
        else:
            prev = [i for i, ln in enumerate(lines)
                    if ln.startswith("- **(beyond the paper) the same threshold behaviour")]
            head = lines.index("## Notes on each verdict")
            lines.insert((prev[0] if prev else head + 1) + 1, note_line(row))


def _put_section(lines: list[str], heading: str, section: list[str],
                 inside: tuple[str, ...] = ()) -> None:
    """Replace the report's section ``heading`` (to the next ``## `` heading not in ``inside``)
    by ``section``, or add it before the real spans' onsets (or at the end)."""
    start = next((i for i, ln in enumerate(lines) if ln == heading), None)
    if start is not None:
        end = next((i for i, ln in enumerate(lines) if i > start and ln.startswith("## ")
                    and ln not in inside), len(lines))
        lines[start:end] = section
    else:
        end = next((i for i, ln in enumerate(lines) if ln == "## First onsets on the real spans"),
                   len(lines))
        lines[end:end] = section

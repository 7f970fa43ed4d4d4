"""Figures of the reproduction experiments, drawn from their saved JSON data only."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mjbridge.experiments.panels import PANELS
from mjbridge.files import atomic_open


def _plt():
    # on use: matplotlib takes ~0.5 s to import (python -X importtime), a cost the commands
    # that draw nothing do not pay; the Agg backend is chosen before pyplot loads
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    try:
        with atomic_open(path, "wb") as fh:
            fig.savefig(fh, dpi=110, format=Path(path).suffix.lstrip(".") or "png")
    finally:
        _plt().close(fig)
    return path


def fig2a(d, path):
    plt = _plt()
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for ax, (n, runs) in zip(axes, d["runs"].items(), strict=True):
        for p, r in runs.items():
            ax.plot(r["series"]["t"], r["series"]["bridge_x"], lw=0.8, label=f"P = {p}")
        ax.set_title(f"N = {n}: steady RMS by P " + ", ".join(
            f"{p}: {r['bridge_rms']:.4f}" for p, r in runs.items()), fontsize=9)
        ax.set_ylabel("bridge X [l0]")
    axes[0].legend(fontsize=8, ncol=4)
    axes[-1].set_xlabel("time [sqrt(l0/g)]")
    return _save(fig, path)


def fig2b(d, path):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    colors = {"rest": "tab:blue", "multi-frequency": "tab:orange", "periodic": "tab:green",
              "fell": "tab:red"}
    n, rms, reg = np.array(d["N"]), np.array(d["rms"]), np.array(d["regime"])
    ax.plot(n, rms, color="0.7", lw=0.8)
    for k, c in colors.items():
        sel = reg == k
        if sel.any():
            ax.scatter(n[sel], rms[sel], color=c, s=18, label=k, zorder=3)
    ax.set_xlabel("number of pedestrians N")
    ax.set_ylabel("steady bridge RMS [l0]")
    ax.legend()
    return _save(fig, path)


def _cd(d, path, key, ylabel):
    plt = _plt()
    fig, axes = plt.subplots(3, 2, figsize=(10, 7), sharex=True)
    for col, kind in enumerate(("identical", "nonidentical")):
        for row, n in enumerate((80, 240, 400)):
            r = d["runs"][f"{kind}_N{n}"]
            axes[row, col].plot(r["series"]["t"], r["series"][key], lw=0.7)
            axes[row, col].set_title(f"{kind} walkers, N = {n}", fontsize=9)
            axes[row, col].set_ylabel(ylabel)
    for ax in axes[-1]:
        ax.set_xlabel("time [sqrt(l0/g)]")
    return _save(fig, path)


def fig2c(d, path):
    return _cd(d, path, "bridge_x", "bridge X [l0]")


def fig2d(d, path):
    return _cd(d, path, "order_parameter", "order parameter")


def fig2e(d, path):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    for key, m in d["runs"].items():
        label = "rigid ground" if key == "ground" else f"N = {key}"
        ax.plot(m["step"], m["cost"], lw=0.8, label=label)
    ax.set_xlabel("step number")
    ax.set_ylabel("metabolic cost per unit distance [m g]")
    ax.legend()
    return _save(fig, path)


def _tm_panel(ax, xs, rows, xlabel):
    colors = {"locked": "tab:green", "unlocked": "tab:gray", "fell": "tab:red"}
    for x, r in zip(xs, rows, strict=True):
        state = "fell" if r["fell"] else r["lock"]
        y = r["stride_phase"] if state == "locked" else None
        if y is None:
            ax.scatter([x], [0], marker="x" if state == "fell" else "o", color=colors[state],
                       s=20)
        else:
            ax.scatter([x], [y], color=colors[state], s=20)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("steady phase difference [deg]\n(0 = unlocked, x = fell)")


def fig2f(d, path):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    _tm_panel(ax, d["amplitudes"], d["by_amplitude"], f"treadmill amplitude [l0] (W = {d['W0']})")
    return _save(fig, path)


def fig2g(d, path):
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    _tm_panel(axes[0], d["frequencies"], d["by_frequency"],
              f"treadmill frequency [1/time unit] (A = {d['A0']})")
    amps, freqs = d["map_amplitudes"], d["map_frequencies"]
    code = {"locked": 2, "unlocked": 1, "fell": 0}
    grid = np.array([code["fell" if r["fell"] else r["lock"]] for r in d["map"]]).reshape(
        len(amps), len(freqs))
    axes[1].imshow(grid, origin="lower", aspect="auto", cmap="RdYlGn", vmin=0, vmax=2,
                   extent=[freqs[0], freqs[-1], amps[0], amps[-1]])
    axes[1].set_xlabel("frequency [1/time unit]")
    axes[1].set_ylabel("amplitude [l0]")
    axes[1].set_title("green locked, yellow unlocked, red fell", fontsize=9)
    return _save(fig, path)


def figS1(d, path):
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for ax, key in zip(axes, ("identical", "nonidentical"), strict=True):
        for n, o in d["orbits"][key].items():
            ax.scatter([float(n)] * len(o["peaks"]), o["peaks"], s=4, color="k")
        ax.set_title(f"{key} bipeds", fontsize=10)
        ax.set_xlabel("number of pedestrians N")
    axes[0].set_ylabel("bridge peaks, last 20 s [l0]")
    return _save(fig, path)


def figS2(d, path):
    plt = _plt()
    fig = plt.figure(figsize=(10, 4))
    for i, (key, r) in enumerate(d["runs"].items()):
        ax = fig.add_subplot(1, 2, i + 1, projection="3d")
        s = r["series"]
        ax.plot(s["body_x"], s["body_y"], s["body_z"], lw=1)
        fall = r["fallen"][0] if r["fallen"] else None
        ax.set_title(f"{key} gains: fell after {r['footsteps']} steps"
                     + (f" (t = {fall['time']:.1f})" if fall else ""), fontsize=9)
        ax.set_xlabel("x")
        ax.set_ylabel("y")
        ax.set_zlabel("z")
    return _save(fig, path)


def figS3(d, path):
    plt = _plt()
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for key, r in d["runs"].items():
        if key.startswith("P1_"):
            axes[0].plot(r["series"]["t"], r["series"]["bridge_x"], lw=0.7, label=key)
        else:
            axes[1].plot(r["series"]["t"], r["series"]["bridge_x"], lw=0.7, label=key)
            axes[2].plot(r["series"]["t"], r["series"]["order_parameter"], lw=0.7, label=key)
    for ax, lab in zip(axes, ("bridge X (P = 1)", "bridge X (P = 4)", "order parameter"),
                       strict=True):
        ax.set_ylabel(lab)
        ax.legend(fontsize=6)
    axes[-1].set_xlabel("time [sqrt(l0/g)]")
    return _save(fig, path)


def _threshold_axes(axes, thresholds):
    """One orbit diagram per setting (bridge peaks over the last 20 s against N; a run that fell
    is an x at zero), its periodic threshold dashed and the paper's N solid."""
    for ax, (label, o) in zip(axes, thresholds.items(), strict=True):
        for n, peaks, r in zip(o["N"], o["peaks"], o["regime"], strict=True):
            if r == "fell":
                ax.plot([n], [0.0], "x", color="tab:red", ms=4)
            else:
                ax.scatter([n] * len(peaks), peaks, s=4,
                           color="tab:green" if r == "periodic" else "k")
        if o["periodic_from_N"]:
            ax.axvline(o["periodic_from_N"], color="tab:green", ls="--", lw=0.8)
        ax.axvline(o["paper_N"], color="tab:blue", lw=0.8)
        ax.set_title(f"{label}: periodic from {_num(o['periodic_from_N'])} (paper "
                     f"{o['paper_N']:g})", fontsize=8)
        ax.set_xlabel("N", fontsize=8)
        ax.tick_params(labelsize=7)
    axes[0].set_ylabel("bridge peaks [l0]", fontsize=8)


def _num(x):
    return "n/a" if x is None else f"{x:g}"


def figS4(d, path):
    plt = _plt()
    fig = plt.figure(figsize=(10, 12))
    grid = fig.add_gridspec(5, 3)
    _threshold_axes([fig.add_subplot(grid[0, i]) for i in range(3)], d["thresholds"])
    groups = {g: fig.add_subplot(grid[i + 1, :]) for i, g in enumerate(("k2", "k3", "k1",
                                                                      "k4"))}
    for name, r in d["runs"].items():
        for g, ax in groups.items():
            if name.startswith(g) or name == "nominal":
                ax.plot(r["series"]["t"], r["series"]["bridge_x"], lw=0.7,
                        label=f"{name}, N = {r['N']}")
    for g, ax in groups.items():
        ax.set_ylabel(f"bridge X ({g})")
        ax.legend(fontsize=7)
    groups["k4"].set_xlabel("time [sqrt(l0/g)]")
    fig.tight_layout()
    return _save(fig, path)


def figS5(d, path):
    plt = _plt()
    h = d["headline"]
    fig = plt.figure(figsize=(11, 13))
    grid = fig.add_gridspec(4, 3)
    _threshold_axes([fig.add_subplot(grid[i // 3, i % 3]) for i in range(6)], d["thresholds"])
    ax = fig.add_subplot(grid[2, :])
    for key, r in d["runs"].items():
        ax.plot(r["series"]["t"], r["series"]["bridge_x"], lw=0.6, label=key)
    ax.set_xlabel("time [sqrt(l0/g)]")
    ax.set_ylabel(f"bridge X [l0] ({h['relation']})")
    ax.legend(fontsize=7, ncol=3)
    ax = fig.add_subplot(grid[3, :])
    for name, r in d["relations"].items():
        m = [np.nan if x is None else x for x in r["max_abs"]]
        ax.plot(r["speeds"], m, "o-", ms=3,
                label=f"{name}: lowest stable "
                      + (_num(r["lowest_stable_speed"]) if r["lowest_stable_speed"] is not None
                         else f"below {r['speeds'][0]:g}"))
    ax.axhline(1.0, color="r", lw=0.8)
    ax.axvline(0.28, color="k", ls=":", lw=0.8)
    ax.set_xlabel("speed [sqrt(g l0)]")
    ax.set_ylabel("rigid-ground max |mu|")
    ax.legend(fontsize=7)
    fig.suptitle(f"Fig. S5 under the {h['relation']} speed relation", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def figS6(d, path):
    plt = _plt()
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for ax, (key, r) in zip(axes[:2], d["runs"].items(), strict=True):
        s = r["series"]
        t = np.array(s["t"])
        sel = (t >= 100) & (t <= 220)
        ax.plot(t[sel], np.array(s["grf"])[sel], lw=0.7)
        ax.set_ylabel(f"lateral GRF [m g]\n({key})")
        s0 = s
    t = np.array(s0["t"])
    sel = (t >= 100) & (t <= 220)
    axes[2].plot(t[sel], np.array(s0["bridge_x"])[sel], lw=0.7)
    axes[2].set_ylabel("treadmill X [l0]")
    axes[2].set_xlabel("time [sqrt(l0/g)]")
    return _save(fig, path)


def figS7(d, path):
    plt = _plt()
    fig, axes = plt.subplots(3, 1, figsize=(8, 7))
    for ax, (n, s) in zip(axes[:2], d["sims"].items(), strict=True):
        ax.plot(s["t"], s["platform"], lw=0.8)
        ax.set_title(f"N = {n}", fontsize=9)
        ax.set_ylabel("platform X [l0]")
    axes[1].set_xlabel("time [sqrt(l0/g)]")
    axes[2].plot(d["N"], d["max_multiplier"])
    axes[2].axhline(1.0, color="r", lw=0.8)
    axes[2].set_xlabel("N")
    axes[2].set_ylabel("max |multiplier|")
    return _save(fig, path)


def damping(d, path):
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for a in d["amplitudes"]:
        rows = [r for r in d["table"] if r["A"] == a and r["damping"] is not None]
        axes[0].plot([r["W"] for r in rows], [r["damping"] for r in rows], "o-", ms=3,
                     label=f"A = {a}")
        axes[1].plot([r["W"] for r in rows], [r["mass"] for r in rows], "o-", ms=3,
                     label=f"A = {a}")
    for ax, lab in zip(axes, ("equivalent damping per pedestrian [m_h/time]",
                              "equivalent mass per pedestrian [m_h]"), strict=True):
        ax.set_xlabel("treadmill frequency [1/time unit]")
        ax.set_ylabel(lab)
        ax.axvline(d["headline"]["bridge_frequency"], color="k", lw=0.6, ls="--")
        ax.legend(fontsize=7)
    axes[0].axhline(0.0, color="k", lw=0.6)
    return _save(fig, path)


def stepfreq(d, path):
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    f = [r["f"] for r in d["rows"]]
    axes[0].plot(f, [r["step_max_abs"] for r in d["rows"]], "o-", label="step map")
    axes[0].plot(f, [r["stride_max_abs"] for r in d["rows"]], "s-", label="stride map")
    axes[0].axhline(0.4634, color="r", lw=0.8, label="paper 0.4634")
    axes[0].set_xlabel("step frequency")
    axes[0].set_ylabel("rigid-ground max |multiplier|")
    axes[0].legend()
    for n in (100, 200, 400):
        axes[1].plot(f, [r[f"rms_N{n}"] for r in d["rows"]], "o-", label=f"N = {n}")
    axes[1].set_xlabel("step frequency")
    axes[1].set_ylabel("steady bridge RMS [l0]")
    axes[1].legend()
    return _save(fig, path)


def engines(d, path):
    plt = _plt()
    runs = d["runs"]
    fig, axes = plt.subplots(len(runs), 1, figsize=(8, 2.4 * len(runs)))
    for ax, (name, (a, m)) in zip(np.atleast_1d(axes), runs.items(), strict=True):
        key = "bridge_x" if name.startswith(("bridge", "treadmill")) else "body_x"
        ax.plot(a["series"]["t"], a["series"][key], lw=1.4, label="analytic")
        ax.plot(m["series"]["t"], m["series"][key], lw=0.7, ls="--", label="mujoco")
        ax.set_title(name, fontsize=9)
        ax.set_ylabel(key)
        ax.legend(fontsize=7)
    np.atleast_1d(axes)[-1].set_xlabel("time [sqrt(l0/g)]")
    return _save(fig, path)


def bodies(d, path):
    plt = _plt()
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    n = np.array(d["N"])
    for name, t in d["models"].items():
        mu = t.get("ground_max_abs")
        label = f"{name} (ground max |mu| {mu:.3f})" if mu is not None else name
        line, = ax.plot(n, t["rms"], marker="o", ms=4, label=label)
        moving = np.array([r != "rest" for r in t["regime"]])
        if moving.any():
            ax.scatter(n[moving], np.array(t["rms"])[moving], s=40, facecolors="none",
                       edgecolors=line.get_color(), zorder=3)
        fell = np.array([bool(f) for f in t.get("fallen", [[]] * n.size)])
        if fell.any():
            ax.scatter(n[fell], np.array(t["rms"])[fell], s=70, marker="x",
                       color=line.get_color(), zorder=4)
        if "order_parameter" in t:
            r = np.array([np.nan if v is None else v for v in t["order_parameter"]], float)
            ax2.plot(n, r, marker="o", ms=4, color=line.get_color(), label=name)
            if fell.any():
                ax2.scatter(n[fell], r[fell], s=70, marker="x", color=line.get_color(), zorder=4)
    ax.set_xlabel("number of pedestrians N")
    ax.set_ylabel("steady bridge RMS [l0]")
    ax.set_title(f"MuJoCo body models, P = {d['groups']}, {d['duration']:g} time units "
                 "(open: bridge in motion; x: a biped fell)", fontsize=9)
    ax.legend(fontsize=8)
    ax2.set_xlabel("number of pedestrians N")
    ax2.set_ylabel("mean order parameter (steady window)")
    ax2.set_ylim(0.0, 1.05)
    ax2.set_title("synchrony of the bipeds' steps", fontsize=9)
    ax2.legend(fontsize=8)
    fig.tight_layout()
    if "comparison" in d:
        body_damping(d["comparison"], Path(path).with_name(BODY_DAMPING_FIGURE))
    return _save(fig, path)


# the c(f) figure of the bodies' comparison table, beside bodies.png
BODY_DAMPING_FIGURE = "bodies_damping.png"


def body_damping(t, path):
    """Damping and added mass per walker against deck frequency for each row of the bodies'
    comparison table (error bars: the stated errors; a fall marked at c = 0), the point mass on
    the analytic engine at the deck frequency, and Arup's measured -300 N s/m near 1 Hz."""
    plt = _plt()
    fx, an = t["fixed"], t["anchors"]
    f_deck = fx["deck"]["frequency_hz"]
    fig, (ac, am) = plt.subplots(1, 2, figsize=(11, 4.2))
    for k, (name, row) in enumerate(t["rows"].items()):
        curve = row.get("damping") or []
        ok = [r for r in curve if r["damping_ns_per_m"] is not None]
        fell = [r for r in curve if r.get("fell")]
        label = name if row["body"] else f"{name} ({row['walker']} walker model, "
        label += "" if row["body"] else f"{row['engine']} engine, {row['damping_method']})"
        if ok:
            f = [r["frequency_hz"] for r in ok]
            ac.errorbar(f, [r["damping_ns_per_m"] for r in ok],
                        yerr=[r["error_ns_per_m"] or 0.0 for r in ok], fmt="o-", ms=4,
                        capsize=3, color=f"C{k}", label=label)
            am.plot(f, [r["added_mass_kg"] for r in ok], "o-", ms=4, color=f"C{k}", label=label)
        if fell:
            ac.scatter([r["frequency_hz"] for r in fell], [0.0] * len(fell), marker="x", s=60,
                       color=f"C{k}", label=f"{name}: fell (no damping)", zorder=4)
    pm = t.get("point_mass_analytic")
    if pm and pm["damping_ns_per_m"] is not None:
        ac.errorbar([pm["frequency_hz"]], [pm["damping_ns_per_m"]],
                    yerr=[pm["error_ns_per_m"] or 0.0], fmt="s", mfc="none", color="k",
                    capsize=3, label="point mass, analytic engine")
    lo, hi = an["damping_range_hz"]
    ac.plot([lo, hi], [an["damping_ns_per_m"]] * 2, "-", color="tab:red", lw=2,
            label=f"measured: about {an['damping_ns_per_m']:g} N s/m per walker "
                  "(Dallard et al. 2001)")
    for ax in (ac, am):
        ax.axvline(f_deck, color="k", lw=0.6, ls="--")
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_xlabel("deck frequency [Hz]")
    ac.set_ylabel("damping per walker c [N s/m]")
    am.set_ylabel("added mass per walker [kg]")
    ac.set_title(f"deck moving {1000 * fx['damping_amplitude_m']:g} mm, "
                 f"{fx['damping_duration']:g} time units, the last 200 measured "
                 "(bars: change when that window is halved)", fontsize=8)
    am.set_title(f"Millennium deck {f_deck:.4g} Hz (dashed)", fontsize=8)
    ac.legend(fontsize=7)
    am.legend(fontsize=7)
    return _save(fig, path)


def arup(d, path):
    plt = _plt()
    h = d["headline"]
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for i, r in enumerate(d["runs"]):
        c = f"C{i}"
        ax1.semilogy(r["series"]["t"], r["series"]["envelope"], color=c, lw=0.8,
                     label=f"seed {i}: onset N = {r['onset_pedestrians']}")
        ax2.plot(r["series"]["t"], r["series"]["crowd_size"], color=c, lw=0.8)
        if r["onset_time"] is not None:
            ax1.axvline(r["onset_time"], color=c, ls=":", lw=0.8)
            ax2.plot([r["onset_time"]], [r["onset_pedestrians"]], "o", color=c, ms=4)
    if h["linear_critical_N"] is not None:
        ax2.axhline(h["linear_critical_N"], color="k", ls="--", lw=0.8,
                    label=f"linear prediction N = {h['linear_critical_N']:.0f}")
    ax2.axhline(h["arup_onset_N"], color="tab:red", ls="-.", lw=0.8,
                label=f"Arup measured N = {h['arup_onset_N']}")
    ax1.set_ylabel("bridge amplitude [l0]")
    ax1.legend(fontsize=7)
    ax2.set_ylabel("walkers on the deck")
    ax2.set_xlabel("time [sqrt(l0/g)]")
    ax2.legend(fontsize=7)
    return _save(fig, path)


def models(d, path):
    plt = _plt()
    fx = d["fixed"]
    dk = fx["deck"]
    fig, axes = plt.subplots(2, 3, figsize=(15, 9.5))
    (ad, am, ac), (ar, ao, at) = axes
    for k, (name, m) in enumerate(d["models"].items()):
        color = f"C{k}"
        for meth, rows in m["damping"].items():
            rows = [r for r in rows if r["damping_ns_per_m"] is not None]
            style = "o-" if meth == "simulation" else "--"
            f = [r["frequency_hz"] for r in rows]
            ad.plot(f, [r["damping_ns_per_m"] for r in rows], style, color=color, ms=3,
                    label=f"{name} ({meth})")
            am.plot(f, [r["added_mass_kg"] for r in rows], style, color=color, ms=3,
                    label=f"{name} ({meth})")
        crit = [(lab, c) for lab, c in m["critical"].items() if c.get("n_crit") is not None]
        for j, (lab, c) in enumerate(crit):
            y = k + 0.8 * (j + 0.5) / max(len(crit), 1) - 0.4
            ac.errorbar([c["n_crit"]], [y], xerr=[c["error"] or 0.0], fmt="o", color=color,
                        capsize=3)
            ac.annotate(f"{name}: {lab}", (c["n_crit"], y), xytext=(5, 2),
                        textcoords="offset points", fontsize=7)
        n = np.array(m["N"])
        ar.plot(n, m["rms_m"], "o-", color=color, ms=4, label=name)
        order = [np.nan if v is None else v for v in m["order_parameter"]]
        ao.plot(n, order, "o-", color=color, ms=4, label=name)
    for ax in (ad, am):
        ax.axvline(dk["frequency_hz"], color="k", lw=0.6, ls="--")
        ax.set_xlabel("deck frequency [Hz]")
        ax.legend(fontsize=7)
    ad.axhline(0.0, color="k", lw=0.6)
    ad.set_ylabel("damping per walker c [N s/m]")
    am.set_ylabel("added mass per walker [kg]")
    ad.set_title(f"deck moving {1000 * fx['damping_amplitude_m']:g} mm, "
                 f"{fx['damping_duration_s']:.0f} s runs", fontsize=9)
    ac.set_yticks(range(len(d["models"])), list(d["models"]))
    ac.set_xlabel("critical crowd N_crit (error bars: stated error)")
    ac.set_title("N_crit by each method the model supports", fontsize=9)
    for ax in (ar, ao):
        ax.set_xlabel("walkers N (each its own)")
        ax.legend(fontsize=7)
    ar.set_ylabel("steady deck RMS [m]")
    ar.set_yscale("log")
    ar.set_title(f"{fx['crowd_duration_s']:.0f} s runs, seed {fx['seed']}", fontsize=9)
    ao.set_ylabel("lateral order parameter (steady mean)")
    ao.set_ylim(0.0, 1.05)
    at.axis("off")
    lines = [f"deck: M = {dk['mass_kg']:.4g} kg, f = {dk['frequency_hz']:.4g} Hz, "
             f"zeta = {100 * dk['damping_ratio']:.3g} %"]
    for row in d["headline"]["table"]:
        lines.append("")
        lines.append(row["model"])
        for key, v in row.items():
            if key == "model" or "error" in key:
                continue
            if v is None:
                lines.append(f"  {key}: not found")
                continue
            err = row.get(key.replace("n_crit ", "n_crit_error ").replace(
                "damping_ns_per_m", "damping_error_ns_per_m"))
            text = f"{v:.4g}" if isinstance(v, float) else str(v)
            if err is not None and err is not v and ("n_crit" in key or "damping_ns" in key):
                text += f" +- {err:.2g}"
            lines.append(f"  {key}: {text}")
    at.text(0.0, 1.0, "\n".join(lines), va="top", family="monospace", fontsize=6,
            transform=at.transAxes)
    return _save(fig, path)


# One figure per reproducible name (the registry mjbridge.experiments.PANELS), the function of
# that name above: a name without its figure fails here, at import.
PLOTTERS = {name: globals()[name] for name in PANELS}

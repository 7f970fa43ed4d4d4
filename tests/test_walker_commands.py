"""The commands every walker model gets: walkers, damping, critical, --walker, sweep keys.

Physics checks: the critical crowd from the damping per walker agrees with the one found by
simulation within their stated errors; the Floquet threshold of walkers all in step agrees with
simulation of a crowd all in step; N_crit scales with the deck damping as N = B / (-c) says; the
simulation method fits the perturbation of the driven motion (the seeded run minus the run from
rest), so a crowd that drives the deck to a large steady response on a stable orbit is not
called growth, and its rate is the Floquet map's.
"""

import json
import math

import numpy as np
import pytest

from mjbridge import units, walkers
from mjbridge.analysis import critical as cr
from mjbridge.cli import main
from mjbridge.engines import simulate
from mjbridge.errors import ScenarioError
from mjbridge.experiments.declarative import load_spec, run_file
from mjbridge.params import ENGINES, BridgeParams, Scenario, SurfaceParams
from mjbridge.presets import preset
from mjbridge.walkers.base import PHASES


def _json(capsys, argv):
    assert main(argv) == 0, capsys.readouterr().err
    return json.loads(capsys.readouterr().out)


def _refused(capsys, argv, *words):
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse
        rc = exc.code
    assert rc == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("mjbridge: error: "), err
    for w in words:
        assert w in err, err


# --------------------------------------------------------------------------- registry listing
def test_walkers_lists_every_registered_model(capsys):
    rows = _json(capsys, ["walkers", "--json"])
    assert [r["name"] for r in rows] == list(walkers.names())
    for r in rows:
        model = walkers.get(r["name"])
        assert set(r["engines"]) <= set(ENGINES) and r["engines"]
        assert set(r["floquet_phases"]) <= set(PHASES)
        assert r["floquet_phases"] == list(model.phases)
        assert r["closed_form"] is model.closed_form
        assert r["source"] and r["title"]
        assert r["parameters"], r["name"]
        for p in r["parameters"]:
            assert set(p) == {"name", "value", "unit", "si", "spread", "source"}
            assert p["unit"] and p["source"]
    assert main(["walkers"]) == 0
    text = capsys.readouterr().out
    assert all(name in text for name in walkers.names())


# --------------------------------------------------------------------------- damping command
def test_damping_json_carries_the_settings_and_si_values(capsys):
    out = _json(capsys, ["damping", "--walker", "biped", "--bridge-frequency-hz", "1.03",
                         "--amplitude-m", "0.005", "--duration", "400", "--seed", "3",
                         "--json"])
    assert out["walker"] == "biped" and out["method"] == "simulation"
    assert out["bridge_frequency_hz"] == 1.03 and out["amplitude_m"] == 0.005
    assert out["duration"] == 400 and out["seed"] == 3
    assert out["duration_s"] == pytest.approx(400 * units.TIME_UNIT_S)
    assert out["frequency"] == pytest.approx(units.from_si(1.03, "frequency"))
    assert out["amplitude"] == pytest.approx(0.005)
    # the SI keys are the non-dimensional values converted, nothing else
    assert out["damping_ns_per_m"] == pytest.approx(units.to_si(out["damping"], "damping"))
    assert out["added_mass_kg"] == pytest.approx(units.to_si(out["added_mass"], "mass"))
    assert out["damping_error_ns_per_m"] == pytest.approx(units.to_si(out["error"], "damping"))
    assert out["damping_ns_per_m"] < 0  # the biped feeds energy into a deck near 1 Hz


def test_damping_refusals_are_one_line(capsys):
    _refused(capsys, ["damping", "--bridge-frequency-hz", "1.03", "--method", "closed-form"],
             "closed form")
    _refused(capsys, ["damping", "--bridge-frequency-hz", "50"], "--bridge-frequency-hz")
    _refused(capsys, ["damping", "--bridge-frequency-hz", "1", "--walker", "nobody"],
             "nobody")


# --------------------------------------------------------------------------- critical command
def test_critical_json_keys_and_deck_round_trip(capsys):
    out = _json(capsys, ["critical", "--method", "floquet", "--bridge-mass-kg", "2e5",
                         "--bridge-frequency-hz", "0.95", "--bridge-damping-ratio", "0.01",
                         "--json"])
    assert {"n_crit", "error", "method", "walker", "phases", "deck", "details"} <= set(out)
    assert out["method"] == "floquet" and out["phases"] == "in-step" and out["error"] == 1.0
    d = out["deck"]
    assert d["mass_kg"] == pytest.approx(2e5)
    assert d["frequency_hz"] == pytest.approx(0.95)
    assert d["damping_ratio"] == pytest.approx(0.01)
    # the deck's damping is B = 2 zeta sqrt(K M)
    assert d["damping_ns_per_m"] == pytest.approx(
        2 * 0.01 * math.sqrt(d["stiffness_n_per_m"] * d["mass_kg"]))
    # bisection: stable at n_crit - 1, unstable at n_crit
    mu = out["details"]["max_abs"]
    n = int(out["n_crit"])
    assert mu[str(n)] > 1.0 + cr.UNIT_TOL >= mu[str(n - 1)]


def test_critical_defaults_are_the_millennium_north_span(capsys):
    out = _json(capsys, ["critical", "--method", "floquet", "--json"])
    d = out["deck"]
    assert d["mass_kg"] == pytest.approx(units.BRIDGE_MASS_KG)
    assert d["damping_ns_per_m"] == pytest.approx(units.BRIDGE_DAMPING_N_S_M)
    assert d["stiffness_n_per_m"] == pytest.approx(units.BRIDGE_STIFFNESS_N_M)


def test_floquet_phases_refused_where_the_model_has_no_map(capsys):
    for name in walkers.names():
        model = walkers.get(name)
        for ph in PHASES:
            if ph not in model.phases:
                _refused(capsys, ["critical", "--walker", name, "--method", "floquet",
                                  "--phases", ph], name)
    _refused(capsys, ["critical", "--phases", "in-step"], "--method floquet")


def test_critical_scales_with_the_deck_damping_as_the_formula_says():
    """N = B / (-c): doubling the deck's damping (same mass and frequency) doubles N_crit, and
    c is measured at the same frequency, so the ratio is exact (uncorrected for added mass)."""
    model = walkers.get("biped")
    sc = preset("paper").with_updates({"run.duration": 400.0})
    one = cr.deck_from_si(1.13e5, 1.03, 0.0075)
    two = cr.deck_from_si(1.13e5, 1.03, 0.015)
    a = cr.by_damping(model, sc, one, correct_mass=False)
    b = cr.by_damping(model, sc, two, correct_mass=False)
    assert two.damping == pytest.approx(2 * one.damping)
    assert b.n_crit == pytest.approx(2 * a.n_crit, rel=1e-12)
    assert b.error == pytest.approx(2 * a.error, rel=1e-12)


def test_by_damping_and_by_simulation_agree_for_the_biped():
    """The damping per walker (corrected for the loaded deck's frequency) against the smallest
    growing crowd of P = 8 groups with random phases (the damping's incoherent crowd)."""
    model = walkers.get("biped")
    deck = cr.millennium_deck()
    d = cr.by_damping(model, preset("paper").with_updates({"run.duration": 1000.0}), deck)
    s = cr.by_simulation(model, preset("paper").with_updates(
        {"crowd.pedestrians": 8.0, "crowd.groups": 8, "run.duration": 800.0}), deck,
        guess=d.n_crit)
    assert d.n_crit is not None and s.n_crit is not None
    assert abs(d.n_crit - s.n_crit) <= d.error + s.error, (d, s)
    # the added mass lowers the loaded deck's frequency; the correction moves N toward the runs
    assert d.details["loaded_frequency"] < deck.natural_frequency
    assert abs(d.n_crit - s.n_crit) < abs(d.details["n_uncorrected"] - s.n_crit)


def test_floquet_in_step_agrees_with_simulation_in_step_for_the_biped():
    """All walkers in one group are the in-step crowd the P = 1 map linearises."""
    model = walkers.get("biped")
    deck = cr.millennium_deck()
    sc = preset("paper").with_updates({"run.duration": 800.0})
    f = cr.by_floquet(model, sc, deck, "in-step")
    s = cr.by_simulation(model, sc, deck, guess=f.n_crit)
    assert abs(f.n_crit - s.n_crit) <= f.error + s.error, (f, s)


def test_growth_rate_is_linear_in_the_crowd_near_threshold():
    """sigma = -(B + N c) / 2 (M + N m_add) for a linear deck: equal steps in N give equal steps
    in sigma (the fit measures the decay or growth rate of the mode, not noise). Between N = 120
    and 160 the loaded mass changes by 40 m_add / M = 1.4 % and the loaded frequency by 0.7 %
    (0.0024 cycles per time unit), over which the biped's c changes by about 6 % (its damping
    curve: -0.285 at 0.3288, -0.360 at 0.3188): the two steps agree within 10 %."""
    model = walkers.get("biped")
    deck = cr.millennium_deck()
    sc = preset("paper").with_updates({"crowd.pedestrians": 8.0, "crowd.groups": 8,
                                       "run.duration": 600.0})
    r = [cr.growth_rate(model, sc, deck, n).rate for n in (120, 140, 160)]
    assert r[0] < 0.0 < r[2]
    assert (r[2] - r[1]) == pytest.approx(r[1] - r[0], rel=0.1)


# The phase oscillators' simulation N_crit (116 +- 11, each walker its own, 800 time units) lies
# below their damping N_crit (154.2 +- 12.5): their growth rates are not monotone in N (-0.0012 at
# 115, +0.0018 at 116, +0.00027 at 121), each N drawing a new crowd whose perturbation along the
# common phase is neutral. Other seeds move the crossing but do not close the gap: at N = 116 the
# rate is +1.8e-3, +3.3e-3, -4.6e-4, -1.7e-3, +1.4e-3 (seeds 0-4, errors ~3e-5), at 140 it is
# +1.4e-3, +3.2e-4, +1.7e-5 +- 2.2e-5, +1.5e-3 (seeds 1-4), so each seed's crossing lies between
# about 100 and 140, below 149 (closed form) and 154 (simulated damping). Nested crowds (walker k
# the same in every N: its own stream for its frequency and phase) make the rates monotone in N
# (seed 0: -1.4e-3, -9.7e-4, -1.4e-4, +8.4e-5 at 100, 116, 130, 154) but keep the seeds apart
# (seeds 1 and 2 already grow at 130: +4.4e-4, +1.2e-3). What sets a drawn crowd's threshold is
# (most likely) its sampled density of frequencies at the deck's, which ~130 draws sample with a
# large error; at the quantile frequencies (no sampling error) the simulated threshold is the
# closed form's within 3 % (test_walker_phase's test_critical_crowd_by_simulation_matches_the_
# closed_form). The simulation's stated error (its bracket and fit) leaves that sampling
# spread out, so this stays a measured disagreement until the error includes it.
PHASE_SIMULATION = pytest.mark.xfail(
    strict=True, raises=AssertionError,
    reason="phase: simulation 116 +- 11 against damping 154.2 +- 12.5 (non-monotone rates in N)")


@pytest.mark.slow
@pytest.mark.parametrize("name", [pytest.param(n, marks=PHASE_SIMULATION) if n == "phase" else n
                                  for n in walkers.names() if n != "biped"])
def test_by_damping_and_by_simulation_agree_for_every_rival_model(name):
    """Both from finite crowds drawn from the model's spreads: the simulated damping (its
    run-length error) against the smallest crowd of individual walkers whose deck perturbation
    grows (their own forcing, e.g. phase oscillators driving the deck to millimetres, is in
    both runs and cancels in the difference fitted)."""
    model = walkers.get(name)
    deck = cr.millennium_deck()
    sc = preset("paper").with_updates({"walker.model": name, "run.duration": 1000.0})
    d = cr.by_damping(model, sc, deck, method="simulation")
    s = cr.by_simulation(model, sc.with_updates({"run.duration": 800.0}), deck, guess=d.n_crit,
                         per_walker=True)
    assert d.n_crit is not None and s.n_crit is not None, (d, s)
    assert abs(d.n_crit - s.n_crit) <= d.error + s.error, (d, s)


# Hof's walkers with their lateral gait at the deck's own frequency, all in one group in step,
# the mean walker: their gait force (the +-b_min foot margin) is at the deck's resonance, so
# from rest they drive it to millimetres (N = 10: 5.0 mm, 50 times the seed) and beyond the
# linear cap (N = 30: 4.4 cm), while the deck with its walkers is linear with the footfalls on a
# clock: the Floquet map over a step (tau = 1 / (2 f_p)) is exact (matrix exponentials), its
# largest multiplier 0.9837 at N = 10 and 0.9977 at 30 (stable; it crosses 1 at N = 34).
def _resonant_hof():
    deck = cr.millennium_deck()
    sc = preset("paper").with_updates({
        "walker.model": "hof", "walker.lateral_frequency": deck.natural_frequency,
        "walker.phases": "in-step", "walker.identical": True, "run.duration": 400.0})
    return walkers.get("hof"), sc, deck


def _fit_of_the_run_from_rest(sc, deck, n):
    """What the method fitted before it took the difference: where the walkers alone drove the
    deck past LINEAR_CAP / 10 (the seed standing 10 times above their level would leave the
    linear range), the run from rest itself, ln of its envelope over its second half (after
    the settling time) below the cap; a band left empty was growth. Returns sigma (+inf for
    the empty band) and the level."""
    bridge = BridgeParams(mass=deck.mass, damping=deck.damping, stiffness=deck.stiffness,
                          initial_displacement=0.0, initial_velocity=0.0)
    r = simulate(sc.replace(surface=SurfaceParams(kind="bridge", bridge=bridge)).with_updates(
        {"crowd.pedestrians": float(n)}))
    omega = 2.0 * math.pi * deck.natural_frequency
    a = np.hypot(r.bridge_x, r.bridge_v / omega)
    settle = cr.SETTLE_PERIODS / deck.natural_frequency
    level = float(a[r.t >= settle].max())
    assert 10.0 * level >= cr.LINEAR_CAP  # the old method's branch that fitted this run
    band = (r.t >= max(settle, 0.5 * r.t[-1])) & (a < cr.LINEAR_CAP)
    if np.count_nonzero(band) < 3:
        return math.inf, level
    return float(np.polyfit(r.t[band], np.log(a[band]), 1)[0]), level


def test_a_driven_deck_on_a_stable_orbit_is_not_called_growth():
    """The resonant Hof crowd (above) from rest climbs to its driven level: fitting that run,
    as the method did, calls it growth (N = 10: +4.4e-4 per time unit; N = 30: beyond the cap).
    The seeded run minus the run from rest is the deck's free response (the system is linear):
    it decays at the Floquet rate ln|mu| / tau. Tolerance 10 %: the fitted envelope of the free
    response and the map's multiplier agree to 4 % at N = 10 (the loaded deck's ellipse in
    (X, Xdot/omega) and the walkers' own modes in the first settling periods); at N = 30 the
    rate is a tenth as large and only its sign is asserted."""
    model, sc, deck = _resonant_hof()
    tau = 0.5 / sc.walker.params.lateral_frequency
    for n in (10, 30):
        old, level = _fit_of_the_run_from_rest(sc, deck, n)
        assert old > 0.0, (n, old)  # the driven climb, read as growth
        g = cr.growth_rate(model, sc, deck, n)
        assert g.level == pytest.approx(level, rel=1e-12)  # the forced response, kept
        mu = cr.max_multiplier(model, sc, deck, n, "in-step")
        assert mu < 1.0 and not g.grows, (n, g, mu)
        if n == 10:
            assert g.rate == pytest.approx(math.log(mu) / tau, rel=0.1), (g, mu)
            assert g.level > 10.0 * g.seed  # driven far above the seed, which is not needed


def test_simulation_threshold_of_the_resonant_crowd_is_the_floquet_one():
    """The same crowd's smallest growing N agrees with the map's threshold (34) within the
    stated errors, where the run from rest alone climbs at N = 5 already (its fit: +2.8e-4
    per time unit at N = 5, +4.4e-4 at 10, beyond the cap at 30)."""
    model, sc, deck = _resonant_hof()
    f = cr.by_floquet(model, sc, deck, "in-step")
    s = cr.by_simulation(model, sc, deck, guess=f.n_crit)
    assert abs(f.n_crit - s.n_crit) <= f.error + s.error, (f, s)
    g = s.details["growth"][str(int(s.n_crit))]
    assert g["level"] > cr.LINEAR_CAP and g["difference"][1] < cr.LINEAR_CAP
    assert s.details["fitted"].startswith("the envelope of the seeded run minus")


def test_growth_rate_is_deterministic():
    """The same walkers (each its own, drawn from the spreads at random phases), seed and deck
    give the same perturbation, bit for bit."""
    model, sc, deck = _resonant_hof()
    sc = sc.with_updates({"walker.identical": False, "walker.phases": "random",
                          "crowd.seed": 3})
    a, b = (cr.growth_rate(model, sc, deck, 20, per_walker=True) for _ in range(2))
    assert a == b and math.isfinite(a.rate)


# --------------------------------------------------------------------------- --walker elsewhere
def test_walker_option_on_simulate_and_floquet(capsys):
    out = _json(capsys, ["simulate", "--walker", "biped", "--duration", "2", "--json"])
    assert out["walker"] == "biped"
    out = _json(capsys, ["floquet", "--walker", "biped", "--surface", "bridge",
                         "--pedestrians", "200", "--phases", "in-step", "--json"])
    assert out["walker"] == "biped" and out["phases"] == "in-step"
    assert out["max_abs"] == pytest.approx(cr.max_multiplier(
        walkers.get("biped"), preset("paper"), preset("paper").surface.bridge, 200, "in-step"))
    _refused(capsys, ["simulate", "--walker", "nobody", "--duration", "2"], "nobody")
    for name in walkers.names():
        if not walkers.get(name).phases:
            _refused(capsys, ["floquet", "--walker", name, "--surface", "bridge"], name)


def test_walker_model_update_applies_first_and_keeps_no_stale_settings():
    other = next((n for n in walkers.names()
                  if n != "biped" and walkers.get(n).parameters(walkers.get(n).Params())), None)
    if other is None:
        pytest.skip("only the biped is registered: no model settings to carry")
    params = walkers.get(other).Params()
    field = next(k for k, v in vars(params).items() if isinstance(v, float) and v > 0)
    value = 1.5 * getattr(params, field)
    # order of the keys does not matter: the model is set before its settings
    sc = Scenario().with_updates({f"walker.{field}": value, "walker.model": other})
    assert sc.walker.model == other and getattr(sc.walker.params, field) == value
    # back to the biped: the other model's changed setting would be dropped, so it is refused
    with pytest.raises(ScenarioError, match=field):
        sc.with_updates({"walker.model": "biped"})
    assert Scenario().with_updates({"walker.model": other}).with_updates(
        {"walker.model": "biped"}).walker.model == "biped"


def test_sweep_file_takes_walker_model_and_its_settings(tmp_path):
    names = list(walkers.names())
    path = tmp_path / "models.toml"
    path.write_text(
        '[sweep]\nname = "models"\nmeasures = ["bridge_rms"]\nstore = "store"\n'
        '[set]\n"run.duration" = 20.0\n"crowd.pedestrians" = 4\n"crowd.groups" = 4\n'
        f'[grid]\n"walker.model" = {json.dumps(names)}\n')
    spec = load_spec(path)
    models = [Scenario.from_dict(p["scenario"]).walker.model for p in spec.points()]
    assert models == names
    rows = run_file(path)
    assert len(rows) == len(names)
    for name in names:
        model = walkers.get(name)
        params = model.Params()
        floats = [k for k, v in vars(params).items() if isinstance(v, float) and v > 0]
        if not floats:
            continue
        f = tmp_path / f"{name}.toml"
        f.write_text('[sweep]\nname = "one"\nmeasures = ["bridge_rms"]\nstore = "store2"\n'
                     f'[set]\n"walker.model" = "{name}"\n"run.duration" = 20.0\n'
                     '"crowd.pedestrians" = 4\n"crowd.groups" = 4\n'
                     f'[grid]\n"walker.{floats[0]}" = [{getattr(params, floats[0])}, '
                     f'{2 * getattr(params, floats[0])}]\n')
        pts = load_spec(f).points()
        got = [getattr(Scenario.from_dict(p["scenario"]).walker.params, floats[0]) for p in pts]
        assert got == [getattr(params, floats[0]), 2 * getattr(params, floats[0])]


def test_models_report_verdict_compares_the_incoherent_crowds_only():
    """The in-step Floquet threshold is another arrangement: it does not enter the verdict."""
    from mjbridge.experiments.report import _agree

    crit = {"damping (simulation)": {"n_crit": 140.0, "error": 16.0},
            "floquet (in-step)": {"n_crit": 166.0, "error": 1.0},
            "simulation": {"n_crit": 148.0, "error": 4.0}}
    assert _agree(crit) is True
    assert _agree({**crit, "floquet (splay)": {"n_crit": 200.0, "error": 1.0}}) is False
    assert _agree({"simulation": {"n_crit": 148.0, "error": 4.0}}) is None


def test_models_report_verdict_needs_two_methods_not_two_damping_numbers():
    """Simulated and closed-form damping are one method: together they are no cross-check."""
    from mjbridge.experiments.report import _agree

    both = {"damping (simulation)": {"n_crit": 154.0, "error": 12.0},
            "damping (closed-form)": {"n_crit": 149.1, "error": 0.0}}
    assert _agree(both) is None
    assert _agree({**both, "simulation": {"n_crit": 150.0, "error": 2.0}}) is True


def _models_json(n_sim: float) -> dict:
    """A reproduce-models result of one model whose simulation N_crit is ``n_sim``."""
    fixed = {"deck": {"mass_kg": 1.13e5, "frequency_hz": 1.03, "damping_ratio": 0.00752},
             "damping_amplitude_m": 0.0025, "damping_duration": 1000.0,
             "crowd_sizes": [25, 400], "crowd_duration": 1500.0, "seed": 0}
    model = {"damping": {"simulation": [{"frequency_hz": 1.03, "damping_ns_per_m": -77.0,
                                         "error_ns_per_m": 5.5, "added_mass_kg": 2.1}]},
             "critical": {"damping (simulation)": {"n_crit": 154.2, "error": 12.5},
                          "simulation": {"n_crit": n_sim, "error": 11.0}},
             "onset_N": 100, "N": [25, 400], "rms_m": [0.0, 0.116],
             "order_parameter": [0.1, 0.969]}
    return {"fixed": fixed, "models": {"phase": model}, "headline": {}}


def test_reproduce_models_report_updates_its_rows_in_place(tmp_path):
    """`reproduce models --report R` rewrites the models' rows and notes of R from models.json
    (the verdict with them) and leaves every other line as it was."""
    from mjbridge.experiments.report import update_models

    claim = "(walker models) phase: damping and critical crowd on the Millennium deck"
    keep = ["# R", "", "| claim | paper | mjbridge | command | figure | verdict |",
            "|---|---|---|---|---|---|", "| other | 1 | 1 | `x` | [a.png](d/a.png) | **partly** |",
            f"| {claim} | - | stale | `mjbridge reproduce models` | [models.png](d/models.png) "
            "| **partly** |", "", "## Notes on each verdict", "", "- **other** (partly): kept",
            f"- **{claim}** (partly): stale", ""]
    report = tmp_path / "R.md"
    report.write_text("\n".join(keep))
    for n_sim, verdict in ((116.0, "**partly**"), (150.0, "**reproduced**")):
        (tmp_path / "models.json").write_text(json.dumps(_models_json(n_sim)))
        update_models(tmp_path, report)
        lines = report.read_text().split("\n")
        assert len(lines) == len(keep)
        assert [ln for ln in lines if ln and ln in keep and "stale" not in ln] == [
            ln for ln in keep if ln and "stale" not in ln]
        row = next(ln for ln in lines if ln.startswith(f"| {claim} |"))
        assert f"simulation {n_sim:g} ± 11" in row and row.endswith(f"| {verdict} |")
        assert "](d/models.png)" in row  # the figures' folder the report already used
        assert any(ln.startswith(f"- **{claim}** ({verdict.strip('*')}):") for ln in lines)


def test_models_crowd_onset_counts_a_fall_from_a_moving_deck_as_motion():
    """A P-group run stops at its first fall: a fall on a deck that moved (RMS before it at
    least the rest level) is an N in motion, a fall on a deck at rest is not, and a fall never
    ends the search for the first N in motion. The row says where the falls begin."""
    from mjbridge.experiments.paper import _crowd_onset, _first_fall
    from mjbridge.experiments.report import _crowd_runs
    from mjbridge.onset import REST_RMS

    def run(regime, rms, falls=()):
        return {"regime": regime, "bridge_rms": rms,
                "fallen": [{"biped": b, "time": t, "reason": "r"} for b, t in falls]}

    ns = [25, 50, 75, 100]
    crowd = [run("rest", 0.1 * REST_RMS), run("fell", 0.5 * REST_RMS, [(3, 40.0)]),
             run("fell", 70 * REST_RMS, [(9, 900.0), (2, 800.0)]), run("periodic", 0.05)]
    assert _crowd_onset(ns, crowd) == 75  # not 50 (a fall at rest), nor None (falls below 75)
    assert _crowd_onset(ns[:2], crowd[:2]) is None
    assert _first_fall(crowd[2]) == {"time": 800.0, "walker": 2, "reason": "r"}
    md = {"N": ns, "onset_N": 75, "first_fall": [_first_fall(r) for r in crowd],
          "rms_m": [0.0, 0.0, 0.07, 0.05], "order_parameter": [0.1, 0.2, 0.6, 0.9]}
    text = _crowd_runs(md)
    assert text.startswith("first N in motion 75; a walker fell at N = 50 and runs at N = 50, 75")
    assert text.endswith("at N = 100: RMS 0.05 m, lateral order 0.9")


# --------------------------------------------------------------------------- critical per mode
def test_critical_per_mode_of_a_span_is_the_damping_weighted_by_the_mode_shape(capsys):
    """hof's closed-form damping c at NL1's frequency: walkers standing at mid-span see
    phi_1 = 1, so N_crit = B_1 / (-c) (the single-mode deck's number without the added-mass
    correction, as `critical --method damping` on the same mode gives it); crossing walkers see
    <phi_1^2> = 1/2 along the sine mode, twice that crowd."""
    argv = ["critical", "--walker", "hof", "--span", "millennium-north", "--damping-method",
            "closed-form", "--json"]
    crossing = _json(capsys, argv)
    standing = _json(capsys, [*argv, "--crowd", "midspan"])
    assert crossing["crowd"] == "crossing" and standing["crowd"] == "midspan"
    (cm,), (sm,) = crossing["modes"], standing["modes"]
    assert cm["mode"] == "NL1" and cm["frequency_hz"] == pytest.approx(1.0297, abs=1e-4)
    assert cm["modal_mass_kg"] == units.BRIDGE_MASS_KG
    assert set(cm["sources"]) == {"frequency", "damping_ratio", "modal_mass", "shape"}
    assert all(v["source"] for v in cm["sources"].values())
    assert cm["mean_square_shape"] == pytest.approx(0.5, rel=1e-12)
    assert sm["mean_square_shape"] == pytest.approx(1.0, rel=1e-12)
    model = walkers.get("hof")
    scenario = preset().with_updates({"walker.model": "hof"})
    deck = cr.deck_from_si(units.BRIDGE_MASS_KG, cm["frequency_hz"], cm["damping_ratio"])
    single = cr.by_damping(model, scenario, deck, amplitude=units.from_si(0.0025, "length"),
                           method="closed-form", correct_mass=False)
    assert sm["n_crit"] == pytest.approx(single.n_crit, rel=1e-9)
    assert cm["n_crit"] == pytest.approx(2.0 * sm["n_crit"], rel=1e-12)


def test_critical_per_mode_refuses_spans_without_published_numbers(capsys):
    _refused(capsys, ["critical", "--walker", "hof", "--span", "millennium-central"],
             "millennium-central", "CL-opening.damping_ratio", "CL-opening.modal_mass")
    _refused(capsys, ["critical", "--span", "millennium-north", "--bridge-mass-kg", "2e5"],
             "--bridge-mass-kg")
    _refused(capsys, ["critical", "--span", "millennium-north", "--method", "floquet"],
             "--method damping")
    _refused(capsys, ["critical", "--crowd", "midspan", "--method", "floquet"], "--span")


def test_floquet_search_counts_the_end_of_the_walking_orbit_as_its_onset(monkeypatch):
    """A crowd whose in-step orbit is stable (|mu| 0.9) up to n = 300 and has none from 301
    on: the search's N_crit is 301, ``ends`` says the orbit ended, and each n searched past the
    end keeps the reason; an orbit that loses stability at 200 first gives 200, ``unstable``."""
    from mjbridge.errors import NoOrbit

    def fake(end, unstable_from):
        def max_multiplier(model, scenario, deck, n, phases):
            if n > end:
                raise NoOrbit(f"no orbit at {n}")
            return 1.1 if n >= unstable_from else 0.9
        return max_multiplier

    model, sc, deck = walkers.get("biped"), Scenario(), cr.millennium_deck()
    monkeypatch.setattr(cr, "max_multiplier", fake(300, math.inf))
    c = cr.by_floquet(model, sc, deck, "in-step")
    assert c.n_crit == 301.0 and c.details["ends"] == "no orbit"
    assert c.details["stable_below"] == 300
    assert set(c.details["no_orbit"]) == {"301", "302", "304", "320", "384", "512"}
    assert c.details["max_abs"]["512"] is None and c.details["max_abs"]["300"] == 0.9
    monkeypatch.setattr(cr, "max_multiplier", fake(300, 200))
    c = cr.by_floquet(model, sc, deck, "in-step")
    assert c.n_crit == 200.0 and c.details["ends"] == "unstable" and "no_orbit" not in c.details

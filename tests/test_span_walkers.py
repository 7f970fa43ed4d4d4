"""The lateral walker models (hof, hof-timing, phase) on a span of lateral modes
(:mod:`mjbridge.analytic.deck`): the one-mode reduction to the bridge, modal orthogonality of
the walkers' forces, the modes' energy balance, walkers crossing the span, determinism and the
per-mode critical crowd."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from scipy import integrate

from mjbridge import Result, Scenario, units
from mjbridge.analysis import modes as mode_measures
from mjbridge.analysis.damping import damping
from mjbridge.analysis.measures import ONSET_SMOOTH
from mjbridge.analytic import deck
from mjbridge.engines import simulate
from mjbridge.errors import ScenarioError
from mjbridge.walkers import get
from mjbridge.walkers.hof import KERNELS as HOF_KERNELS
from tests.test_span_biped import _free_decay, _rk4_phase_bound

LENGTH = 81.0  # [m] = [l0]
NL1 = {"frequency": 1.03, "damping_ratio": 0.0075, "modal_mass": 1.13e5}
MODE2 = {"frequency": 2.1, "damping_ratio": 0.01, "modal_mass": 1.0e5, "shape": 2}


def _scenario(model, modes, *, length=LENGTH, duration=60.0, pedestrians=20.0, groups=None,
              updates=None, **span):
    groups = groups if groups is not None else (int(pedestrians) if model != "phase" else 4)
    data = Scenario().with_updates({"walker.model": model, "crowd.pedestrians": pedestrians,
                                    "crowd.groups": groups, "run.duration": duration,
                                    "surface.kind": "span", **(updates or {})}).to_dict()
    data["surface"]["span"] = {"length": length, "modes": modes, **span}
    return Scenario.from_dict(data)


def _two_modes(model, **kw):
    return _scenario(model, [dict(NL1, shape=1), MODE2], initial_displacement=1e-4,
                     initial_modes={"L2": [1e-4, 0.0]}, **kw)


# -- the one-mode reduction -------------------------------------------------------------------


@pytest.mark.parametrize("model", ["hof", "phase"])
def test_one_uniform_mode_is_the_bridge_to_round_off(model):
    """One mode of shape 1 with the bridge's M, B, K: the integrator's modal path multiplies
    every force and the deck under every walker by phi = 1 and adds to 0 (exact), so the span
    and the bridge runs agree to round-off, through every footfall."""
    span = _scenario(model, [dict(NL1, shape="uniform")])
    mode = span.surface.span.span().modes[0]
    bridge = span.with_updates({"surface.kind": "bridge", "surface.bridge.mass": mode.mass,
                                "surface.bridge.damping": mode.damping,
                                "surface.bridge.stiffness": mode.stiffness})
    a, b = simulate(span), simulate(bridge)
    assert a.modes.shape == (a.t.size, 1, 2) and b.modes is None
    scale = np.max(np.abs(b.bridge_x))
    assert scale > 5e-5  # the deck moves
    assert np.max(np.abs(a.bridge_x - b.bridge_x)) <= 1e-12 * scale
    assert np.max(np.abs(a.modes[:, 0, 0] - b.bridge_x)) <= 1e-12 * scale
    assert np.max(np.abs(a.body[:, :, [0, 2, 3]] - b.body[:, :, [0, 2, 3]])) <= 1e-12
    assert a.footsteps.shape == b.footsteps.shape
    assert np.max(np.abs(a.footsteps[:, :3] - b.footsteps[:, :3]), initial=0.0) <= 1e-12


# -- modal orthogonality ----------------------------------------------------------------------


@pytest.mark.parametrize("model", ["hof", "phase"])
def test_walkers_at_mid_span_leave_the_second_sine_mode_in_free_decay(model):
    """phi_2(L/2) = sin(pi) (1.2e-16): walkers at mid-span neither drive mode 2 nor feel it, so
    q_2 is the damped free oscillation from q_2(0) to the RK4 bound; at a quarter span
    (phi_2 = 1) the same walkers drive it far off it."""
    s = _two_modes(model, duration=60.0)
    mode = s.surface.span.span().modes[1]
    r = simulate(s)
    exact = _free_decay(mode, r.t, 1e-4)
    bound = _rk4_phase_bound(mode, s, 1e-4)
    assert bound < 1e-8
    assert np.max(np.abs(r.modes[:, 1, 0] - exact)) <= bound
    quarter = simulate(s.with_updates({"surface.span.placement": "start",
                                       "surface.span.start": LENGTH / 4}))
    assert np.max(np.abs(quarter.modes[:, 1, 0] - exact)) > 100.0 * bound


# -- energy balance ---------------------------------------------------------------------------


def _energy_residual(result):
    span = result.scenario.surface.span.span()
    e = np.array([span.energy(q[:, 0], q[:, 1]).sum() for q in result.modes])
    work = result.stats["deck_work"]
    loss = result.stats["deck_damping_loss"]
    return abs(e[-1] - e[0] - (work - loss)), max(abs(work), abs(loss))


@pytest.mark.parametrize("model", ["hof", "phase"])
def test_modal_energy_balance_to_the_integrators_order(model):
    """sum_k E_k(T) - E_k(0) = int sum_i F_i Xdot(y_i) dt - int sum_k B_k qdot_k^2 dt (virtual
    work: sum_k Q_k qdot_k = sum_i F_i Xdot(y_i)), walkers crossing two sine modes. The
    integrator carries both integrals in its RK4 step and steps end at every footfall and every
    walker's entry and exit (phi_k(y_i(t)) kinks there), so the residual is RK4's global O(h^4):
    halving h divides it by 16 or more (asserted: by more than 8; O(h^3) would give 8)."""
    upd = {"walkers.arrivals": [0.0, 2.0, 4.0, 6.0, 8.0, 10.0], "crowd.groups": 1,
           "crowd.pedestrians": 6.0}
    s = _two_modes(model, length=9.0, duration=40.0, updates=upd)
    coarse = s.with_updates({"run.timestep": 0.04})
    fine = s.with_updates({"run.timestep": 0.02})
    rc, scale = _energy_residual(simulate(coarse))
    rf, _ = _energy_residual(simulate(fine))
    assert scale > 1e-6  # energy flowed in and out
    assert rc / rf > 8.0


# -- walkers crossing -------------------------------------------------------------------------


@pytest.mark.parametrize("model", ["hof", "hof-timing", "phase"])
def test_crossing_walkers_enter_at_the_schedule_and_leave_at_the_far_end(model):
    """Walkers enter at y = 0 at their arrivals and walk at their own speed (biped.speed with
    the walkers.speed_sd spread); each leaves at arrival + L / speed; its samples are NaN
    exactly off the span, its footfalls lie on it; the deck is in free decay until the first
    walker steps on."""
    length = 6.0
    arrivals = [3.0, 3.0, 7.5, 12.0]
    s = _scenario(model, [dict(NL1, shape=1), MODE2], length=length, duration=45.0,
                  initial_displacement=1e-4,
                  updates={"walkers.arrivals": arrivals, "crowd.pedestrians": 4.0,
                           "crowd.groups": 1, "walkers.speed_sd": 0.02})
    r = simulate(s)
    speed = np.nanmax(r.body[:, :, 4], axis=0)  # each walker's own
    assert np.ptp(speed) > 0.005 and np.all(np.abs(speed - s.biped.speed) < 0.1)
    arrive = np.array(arrivals)
    depart = arrive + length / speed  # 20 time units on the span
    np.testing.assert_allclose(r.arrival_times, arrive)
    np.testing.assert_allclose(r.departure_times, np.where(depart <= 45.0, depart, np.nan))
    t = r.t[:, None]
    nan = np.isnan(r.body).all(axis=-1)
    h = s.run.timestep
    inside = (t > arrive + h) & (t < depart - h)
    outside = (t < arrive - h) | (t > depart + h)
    assert not np.any(nan & inside) and np.all(nan[outside])
    y = r.body[:, :, 1]
    on = ~nan
    assert np.all((y[on] >= -1e-9) & (y[on] <= length + 1e-9))
    np.testing.assert_allclose(y[on], (speed * (t - arrive))[on], atol=1e-12)
    if model != "phase":
        who = r.footsteps[:, 1].astype(int)
        assert r.footsteps.shape[0] > 20
        assert np.all((r.footsteps[:, 0] >= arrive[who]) & (r.footsteps[:, 0] < depart[who]))
        assert np.all((r.footsteps[:, 3] >= 0.0) & (r.footsteps[:, 3] <= length))
    before = r.t < arrive[0]
    mode = s.surface.span.span().modes[0]
    exact = _free_decay(mode, r.t[before], 1e-4)
    assert np.max(np.abs(r.modes[before, 0, 0] - exact)) <= _rk4_phase_bound(mode, s, 1e-4)
    assert np.max(np.abs(r.modes[~before, 0, 0] - _free_decay(mode, r.t[~before], 1e-4))) \
        > 1e-7  # the walkers on the span drive it
    rms = mode_measures.mode_rms(r, window=10.0)
    assert rms.shape == (2,) and np.all(np.isfinite(rms))


def test_crossing_result_saves_and_reads_back(tmp_path):
    s = _scenario("hof", [dict(NL1, shape=1), MODE2], length=6.0, duration=30.0,
                  updates={"walkers.arrivals": [0.0, 4.0], "crowd.pedestrians": 2.0,
                           "crowd.groups": 1})
    r = simulate(s)
    path = tmp_path / "run.npz"
    r.save(path)
    back = Result.load(path)
    np.testing.assert_array_equal(back.modes, r.modes)
    np.testing.assert_array_equal(back.departure_times, r.departure_times)


def test_span_refuses_set_departures():
    s = _scenario("hof", [dict(NL1, shape=1)], length=6.0,
                  updates={"walkers.arrivals": [0.0, 4.0], "walkers.departures": [10.0],
                           "crowd.pedestrians": 2.0, "crowd.groups": 1})
    with pytest.raises(ScenarioError, match="far end"):
        simulate(s)


# -- determinism ------------------------------------------------------------------------------


@pytest.mark.parametrize("model", ["hof", "phase"])
def test_span_runs_are_deterministic(model):
    s = _two_modes(model, duration=20.0, updates={"walkers.arrivals": [0.0, 1.0, 5.0],
                                                   "crowd.pedestrians": 3.0,
                                                   "crowd.groups": 1})
    a, b = simulate(s), simulate(s)
    np.testing.assert_array_equal(a.modes, b.modes)
    np.testing.assert_array_equal(a.body, b.body)
    np.testing.assert_array_equal(a.footsteps, b.footsteps)


# -- per-mode critical crowd ------------------------------------------------------------------


def test_per_mode_critical_crowd_weights_the_walkers_damping_by_the_mean_square_shape():
    """hof's closed-form damping c_k at each mode's frequency: walkers crossing a sine mode
    see <phi_k^2> = 1/2 along the span, so N_crit,k = 2 B_k / (-c_k); walkers fixed at mid-span
    see phi_1 = 1 (the single-mode B_1 / (-c_1)) and phi_2 = sin(pi) ~ 1e-16 (practically no
    onset of mode 2)."""
    model = get("hof")
    s = _two_modes("hof", updates={"walkers.arrivals": [0.0], "crowd.pedestrians": 1.0,
                                   "crowd.groups": 1})
    crit = mode_measures.critical_crowds(s, amplitude=0.01, method="closed-form")
    span = s.surface.span.span()
    for k, mode in enumerate(span.modes):
        c = damping(model, s, mode.frequency_nd, 0.01, method="closed-form").damping
        want = mode.damping / (-c) * 2.0 if c < 0 else math.inf
        assert crit[k] == pytest.approx(want, rel=1e-12)
    standing = s.with_updates({"walkers.arrivals": [], "crowd.pedestrians": 10.0,
                               "crowd.groups": 10})
    fixed = mode_measures.critical_crowds(standing, amplitude=0.01, method="closed-form")
    c1 = damping(model, standing, span.modes[0].frequency_nd, 0.01,
                       method="closed-form").damping
    assert fixed[0] == pytest.approx(span.modes[0].damping / (-c1), rel=1e-12)
    assert fixed[1] > 1e12 * crit[1] or math.isinf(fixed[1])


# -- the deck along a crossing walker's path --------------------------------------------------

@numba.njit(deck.FORCE_SIG, cache=True)
def _probe_force(w, p):
    return 0.0


@numba.njit(deck.RATES_SIG, cache=True)
def _probe_rates(w, p, d, dw):
    """w0' = d/dt X(y(t), t) = Xdot + C; w1' = w2, w2' = d^2/dt^2 X(y(t), t) = Xddot + Cacc."""
    dw[0] = d[2] + d[4]
    dw[1] = w[2]
    dw[2] = d[3] + d[5]


@numba.njit(deck.EVENT_SIG, cache=True)
def _probe_event(w, p, d, rec):
    return math.inf


@numba.njit(deck.SHIFT_SIG, cache=True)
def _probe_shift(w, p, dx, dv):  # the probes' integrals are absolute
    pass


def test_a_walker_crossing_a_deck_in_free_oscillation_feels_its_path_rates():
    """Force-free probes crossing two sine modes in free decay integrate the deck's rates
    along their paths: w0(t) = X(y(t), t) - X(y(0), 0) and w2(t) = the path's rate minus its
    value at t = 0, X = sum_k sin(k pi y / L) q_k(t) with q_k the damped free oscillation (0 off
    the span; one probe walks off it at L). The modes are RK4's free oscillation, w0 and w2 RK4
    quadratures of smooth rates of them (steps end at the exit), so both are exact to the modes'
    RK4 phase error (the bound of test_span_biped, per mode, through |phi| <= 1 and, for w2,
    times omega_k + v k pi / L); without the convective parts w0 would be off by
    int v phi' q dt, of order q0 v k pi / (L omega_k), over 100 times the bound."""
    s = _scenario("hof", [dict(NL1, shape=1), MODE2], duration=100.0, initial_displacement=1e-3,
                  initial_modes={"L2": [1e-3, 0.0]}, updates={"run.timestep": 0.01})
    span = s.surface.span.span()
    length = span.length_nd
    y0 = np.array([0.05, 0.4, 0.7]) * length
    v = np.full(3, units.from_si(1.3, "speed"))
    pos = np.stack([y0, v], axis=1)
    surface = deck.surface_vector(s)
    probes = deck.Kernels(_probe_force, _probe_rates, _probe_event, _probe_shift)
    run = deck.integrate(probes, surface,
                         np.zeros((3, 3)), np.zeros((3, 1)), np.full(3, math.inf),
                         s.run.duration, s.run.timestep, 0.1, 1.0, positions=pos,
                         initial=deck.initial_deck(s, surface))
    t = run.t
    y = y0[None, :] + v[None, :] * t[:, None]
    on = (y >= 0.0) & (y <= length)
    q, qd = [], []
    for m in span.modes:  # free decay and its rate
        wn, z = m.omega, m.zeta
        wd = wn * math.sqrt(1.0 - z * z)
        e = np.exp(-z * wn * t)
        q.append(1e-3 * e * (np.cos(wd * t) + z * wn / wd * np.sin(wd * t)))
        qd.append(-1e-3 * e * (wn * wn / wd) * np.sin(wd * t))
    x = np.zeros_like(y)
    rate = np.zeros_like(y)
    convective = np.zeros_like(y)
    bound_x = bound_rate = 0.0
    for k, m in enumerate(span.modes):
        kk = k + 1
        w = kk * math.pi / length
        phi = np.where(on, np.sin(w * y), 0.0)
        dphi = np.where(on, w * np.cos(w * y), 0.0)
        x += phi * q[k][:, None]
        rate += phi * qd[k][:, None] + v[None, :] * dphi * q[k][:, None]
        convective += v[None, :] * dphi * q[k][:, None]
        # the phase error b of q_k, carried into q_k's rate (omega_k b) and along the path
        # (v w b over the run's T)
        b = _rk4_phase_bound(m, s, 1e-3) * (1.0 + s.run.duration * v[0] * w)
        bound_x += b
        bound_rate += b * (m.omega + v[0] * w)
    assert np.all(on[0]) and not on[-1, 2]  # all start on the span; the third walks off
    assert np.max(np.abs(run.states[:, :, 0] - (x - x[0]))) <= bound_x
    assert np.max(np.abs(run.states[:, :, 2] - (rate - rate[0]))) <= bound_rate
    left_out = integrate.cumulative_trapezoid(convective, t, axis=0, initial=0.0)
    assert np.max(np.abs(left_out)) > 100.0 * bound_x


def test_shape_slopes_are_the_shapes_derivatives(tmp_path):
    """span_slopes against each shape's derivative: a sine mode's k pi / L cos(k pi y / L) and
    -(k pi / L)^2 sin(k pi y / L), a table's segment slope (the segment after a breakpoint)
    and 0 curvature, a uniform shape's 0, and 0 off the span (y < 0, y > L)."""
    from mjbridge.surfaces.span import span_slopes

    table = tmp_path / "shape.toml"
    table.write_text("positions = [0.0, 20.0, 50.0, 81.0]\nvalues = [0.0, 0.8, 1.0, 0.0]\n")
    s = _scenario("hof", [dict(NL1, shape=str(table)), MODE2, dict(NL1, shape="uniform")])
    surf = deck.surface_vector(s)[1]
    length = s.surface.span.span().length_nd
    scale = length / LENGTH  # table positions [m] to l0
    y = np.array([-1.0, 0.0, 10.0, 20.0, 35.0, 50.0, 70.0, 81.0, 82.0]) * scale
    got = np.array([[span_slopes(surf, k, float(u)) for u in y] for k in range(3)])
    on = (y >= 0.0) & (y <= length)
    pos, val = np.array([0.0, 20.0, 50.0, 81.0]) * scale, np.array([0.0, 0.8, 1.0, 0.0])
    seg = np.clip(np.searchsorted(pos, y, side="right") - 1, 0, pos.size - 2)
    slope = np.diff(val) / np.diff(pos)
    np.testing.assert_allclose(got[0, :, 0], np.where(on, slope[seg], 0.0), rtol=1e-14)
    np.testing.assert_array_equal(got[0, :, 1], 0.0)
    w = 2.0 * math.pi / length
    np.testing.assert_allclose(got[1, :, 0], np.where(on, w * np.cos(w * y), 0.0), rtol=1e-14,
                               atol=1e-16)
    np.testing.assert_allclose(got[1, :, 1], np.where(on, -w * w * np.sin(w * y), 0.0),
                               rtol=1e-12, atol=1e-18)
    np.testing.assert_array_equal(got[2], 0.0)


@pytest.mark.parametrize("model", ["hof", "hof-timing"])
def test_crossers_start_at_their_still_ground_orbit_as_if_they_had_walked_to_it(model):
    """A hof crosser is simulated from its arrival at y = 0, starting in the state its
    still-ground orbit has reached then (closed form); walking that orbit from t = 0 on the
    ground (phi = 0 before y = 0) reaches the same state up to RK4's error of the orbit, so the
    two runs' modes differ by RK4's O(h^4): halving h divides the difference by 16 (asserted:
    by more than 8)."""
    upd = {"walkers.arrivals": [0.0, 5.3, 11.7, 20.2], "crowd.groups": 1,
           "crowd.pedestrians": 4.0}
    s = _two_modes(model, length=9.0, duration=40.0, updates=upd)
    m = get(model)
    diffs = []
    for h in (0.04, 0.02):
        sc = s.with_updates({"run.timestep": h})
        crowd, n = m._crowd(sc)
        where = deck.span_walkers(sc, n, sc.walkers.arrival_times(40.0, 4.0))
        surface = deck.surface_vector(sc)
        runs = []
        for rows in (m._rows(sc, crowd, where.arrive, where.depart, freeze=True),
                     m._rows(sc, crowd)):
            runs.append(deck.integrate(HOF_KERNELS, surface, rows[1], rows[0], rows[2], 40.0,
                                       h, 0.1, m._max_steps(sc.walker.params, 40.0),
                                       positions=where.positions,
                                       initial=deck.initial_deck(sc, surface)))
        scale = np.max(np.abs(runs[0].modes))
        assert scale > 1e-5  # the crossers drive the modes
        diffs.append(np.max(np.abs(runs[0].modes - runs[1].modes)))
    assert diffs[0] / diffs[1] > 8.0


# -- growth beyond the walkers' forced level --------------------------------------------------


def _standing(n, mass, duration, factor=1.0):
    mode = dict(NL1, modal_mass=mass * factor, shape=1)
    return _scenario("hof", [mode], duration=duration, pedestrians=float(n), groups=n,
                     initial_displacement=1e-4 / factor, updates={"run.sample_interval": 1.0})


def test_growth_onset_reads_growth_above_the_critical_crowd_and_none_below():
    """Hof's walkers standing at mid-span (phi = 1) on one mode whose critical crowd N_k is
    about 8 (its modal mass set so: N_k = B / (-c), the closed-form damping). Below it (N = 4 =
    N_k / 2) the mode settles at 1 / sqrt(1 - N / N_k) = 1.4 times the walkers' forced level
    (the same walkers on a deck 1000 times as heavy): no growth. Above it (N = 16 = 2 N_k) it
    grows as exp(sigma t), sigma = zeta omega (N / N_k - 1), from the forced level at the first
    resolvable instant (the trailing window) to 10 times it ln(10) / sigma later (asserted:
    within 1.5 times that), and beyond to the end of the run."""
    mass = 1.13e5 * 8.0 / 53.86  # N_k at mid-span of the north span's mode is 53.86
    nk = mode_measures.critical_crowds(_standing(4, mass, 800.0),
                                       amplitude=units.from_si(0.0025, "length"),
                                       method="closed-form")[0]
    assert 7.5 < nk < 8.5
    rows = {}
    for n in (4, 16):
        forced_run = simulate(_standing(n, mass, 600.0, 1000.0))
        forced = mode_measures.forced_rms(forced_run, 300.0, 1000.0)
        r = simulate(_standing(n, mass, 400.0))
        rows[n] = mode_measures.growth_onsets(r, forced, float(n), sustain=100.0)[0]
    assert rows[4]["growth_time"] is None
    assert rows[4]["max_ratio"] < mode_measures.GROWTH_RATIO
    grown = rows[16]
    mode = _standing(16, mass, 400.0).surface.span.span().modes[0]
    sigma = mode.zeta * mode.omega * (16.0 / nk - 1.0)
    assert grown["growth_time"] is not None
    assert grown["growth_time"] < ONSET_SMOOTH + 1.5 * math.log(mode_measures.GROWTH_RATIO) / sigma
    assert not grown["from_start"] and grown["onset_time"] < grown["growth_time"]
    assert grown["onset_N"] == grown["growth_N"] == 16.0

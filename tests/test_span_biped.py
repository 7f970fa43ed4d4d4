"""The biped on a span of lateral modes (analytic fast path, ``--surface span``): the one-mode
reduction to the bridge, modal orthogonality of the legs' forces, the modes' energy balance,
determinism, saved modes, per-mode measures, the refusals, and the deferred coupling (O(1)
work per heel strike) against the exact event handling."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mjbridge import Result, Scenario
from mjbridge.analysis import modes as mode_measures
from mjbridge.analytic import hybrid as hy
from mjbridge.analytic.engine import DEFERRED_FROM, FastEngine, coupling, simulate_fast
from mjbridge.cli import main
from mjbridge.core import G_PUSH, NB, NFOOT
from mjbridge.crowd import setup
from mjbridge.engines import simulate
from mjbridge.errors import ResultError
from mjbridge.result import FOOTSTEP_COLUMNS

LENGTH = 81.0  # [m] = [l0] (l0 = 1 m)
NL1 = {"frequency": 1.03, "damping_ratio": 0.0075, "modal_mass": 1.13e5}


def _span_scenario(modes, duration=100.0, groups=3, pedestrians=150.0, **span):
    data = Scenario().with_updates({"crowd.pedestrians": pedestrians, "crowd.groups": groups,
                                    "run.duration": duration, "surface.kind": "span",
                                    "crowd.frequency_sd": 0.02}).to_dict()
    data["surface"]["span"] = {"length": LENGTH, "modes": modes, **span}
    return Scenario.from_dict(data)


def _two_sine_modes(**span):
    return _span_scenario([dict(NL1, shape=1),
                           {"frequency": 2.1, "damping_ratio": 0.01, "modal_mass": 1.0e5,
                            "shape": 2}], initial_displacement=1e-4,
                          initial_modes={"L2": [1e-4, 0.0]}, **span)


# -- the one-mode reduction -------------------------------------------------------------------


def test_one_mode_of_shape_one_is_the_bridge_to_round_off():
    """One uniform mode (phi = 1 under every foot) with the bridge's M, B, K: the span's flow and
    heel-strike projection are the bridge's operation for operation (hybrid.span_flow,
    span_jump multiply by phi = 1 and add to 0 exactly), so the two runs agree to round-off --
    through every event, since an event time differing by round-off would separate them."""
    span = _span_scenario([dict(NL1, shape="uniform")], duration=60.0)
    mode = span.surface.span.span().modes[0]
    bridge = span.with_updates({"surface.kind": "bridge", "surface.bridge.mass": mode.mass,
                                "surface.bridge.damping": mode.damping,
                                "surface.bridge.stiffness": mode.stiffness})
    a, b = simulate(span), simulate(bridge)
    assert a.modes.shape == (a.t.size, 1, 2)
    assert a.footsteps.shape == b.footsteps.shape and a.footsteps.shape[0] > 50
    scale = np.max(np.abs(b.bridge_x))
    assert scale > 5e-5  # the deck moves: the comparison means something
    assert np.max(np.abs(a.bridge_x - b.bridge_x)) <= 1e-12 * scale
    assert np.max(np.abs(a.modes[:, 0, 0] - b.bridge_x)) <= 1e-12 * scale
    assert np.max(np.abs(a.body - b.body)) <= 1e-12
    assert np.max(np.abs(a.footsteps - b.footsteps)) <= 1e-12 * np.max(np.abs(b.footsteps))


# -- modal orthogonality ----------------------------------------------------------------------


def _free_decay(mode, t, q0):
    w, z = mode.omega, mode.zeta
    wd = w * math.sqrt(1.0 - z * z)
    return np.exp(-z * w * t) * q0 * (np.cos(wd * t) + z * w / wd * np.sin(wd * t))


def _rk4_phase_bound(mode, scenario, q0):
    """Bound on RK4's error of a free oscillator over the run: the phase error per step is
    (w h)^5 / 120 (the amplification factor's argument against w h), so over T / h steps
    |error| <= q0 (T / h) (w h)^5 / 120; twice that for the steps the events shorten (between
    (1 - MERGE) h and (1 + MERGE) h) and the samples' cubic interpolation (O((w h)^4 / 384))."""
    h, t = scenario.run.timestep, scenario.run.duration
    return 2.0 * q0 * (t / h) * (mode.omega * h) ** 5 / 120.0


def test_bipeds_at_mid_span_leave_the_second_sine_mode_in_free_decay():
    """phi_2(L/2) = sin(pi) = 0: the legs' forces at mid-span do not enter mode 2, and the
    coupling terms m phi_1 phi_2 rho_x^2 / |rho|^2 of the modal mass matrix vanish, so q_2 is
    the damped free oscillation from q_2(0), to the integrator's accuracy; at a quarter of the
    span (phi_2 = 1) the same walkers drive it far off that."""
    s = _two_sine_modes()
    mode = s.surface.span.span().modes[1]
    r = simulate(s)
    exact = _free_decay(mode, r.t, 1e-4)
    bound = _rk4_phase_bound(mode, s, 1e-4)
    assert bound < 1e-8
    assert np.max(np.abs(r.modes[:, 1, 0] - exact)) <= bound
    assert np.max(np.abs(r.modes[:, 0, 0])) > 5e-5  # mode 1 is driven and moving
    quarter = simulate(s.with_updates({"surface.span.placement": "start",
                                       "surface.span.start": LENGTH / 4}))
    assert np.max(np.abs(quarter.modes[:, 1, 0] - exact)) > 100.0 * bound


# -- energy balance of the modes --------------------------------------------------------------


class _Span:
    """The span's numbers and shapes from mjbridge.spans (Python, not the compiled code)."""

    def __init__(self, scenario, p):
        self.span = scenario.surface.span.span()
        self.mass = np.array([m.mass for m in self.span.modes])
        self.damping = np.array([m.damping for m in self.span.modes])
        self.p = p
        self.end = 2 + NB * p

    def q(self, y):
        return np.concatenate([y[0:1], y[self.end::2]]), np.concatenate([y[1:2],
                                                                          y[self.end + 1::2]])

    def positions(self, foot):
        # placement "spread" with the feet advancing: (i + 1/2) L / P + foot y
        return (np.arange(self.p) + 0.5) * self.span.length_nd / self.p + foot[:, 1]

    def deck(self, y, foot):
        q, qd = self.q(y)
        phi = self.span.phi(self.positions(foot))  # (K, P)
        return q @ phi, qd @ phi

    def energy(self, y):
        return float(self.span.energy(*self.q(y)).sum())

    def power(self, t, y, foot, mass, surf):
        """Input power of the legs on the deck minus the modes' damping loss [m_h g^1.5 l0^0.5]:
        sum_i F_i Xdot(u_i) - sum_k B_k qdot_k^2, F_i = -m_i lam_i rho_ix."""
        dydt = np.empty_like(y)
        lam = np.empty(self.p)
        hy.flow(t, y, foot, mass, surf, dydt, lam)
        x, xd = self.deck(y, foot)
        rho_x = y[2:self.end:NB] - foot[:, 0] - x
        _, qd = self.q(y)
        return float(np.sum(-mass * lam * rho_x * xd) - np.sum(self.damping * qd ** 2)), dydt


def _rk4_with_work(sp, t, y, foot, mass, surf, h, steps):
    """Classical RK4 of the flow with the work integral W' = power carried along (same stages),
    so that E(t) - E(0) - W(t) is the integrator's error, O(h^4)."""
    work = 0.0
    for _ in range(steps):
        p1, k1 = sp.power(t, y, foot, mass, surf)
        p2, k2 = sp.power(t + h / 2, y + h / 2 * k1, foot, mass, surf)
        p3, k3 = sp.power(t + h / 2, y + h / 2 * k2, foot, mass, surf)
        p4, k4 = sp.power(t + h, y + h * k3, foot, mass, surf)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        work += h / 6 * (p1 + 2 * p2 + 2 * p3 + p4)
        t += h
    return t, y, work


def _jump_work(sp, y0, y1, foot0, foot1, mass, stepper, push):
    """Work of the step's lateral impulses on the deck, each impulse times the mean deck velocity
    under its foot (exact for an impulse: M_k dqdot_k = sum_i phi_k(u_i) J_i gives
    dE = sum_k M_k dqdot_k (qdot_k^- + qdot_k^+) / 2 = sum_i J_i (Xdot_i^- + Xdot_i^+) / 2).
    The impulses come from the walkers' momentum: the push-off -m I u_x along the old leg at the
    old foot, then the heel-strike impulses -m_i dv_ix (less the push for the stepper)."""
    p = sp.p
    x0, xd0 = sp.deck(y0, foot0)
    b = 2 + NB * stepper
    leg = y0[b:b + 3] - np.array([foot0[stepper, 0] + x0[stepper], foot0[stepper, 1], 0.0])
    j_push = -mass[stepper] * push * leg[0] / np.linalg.norm(leg)
    u_old = sp.positions(foot0)[stepper]
    phi_old = sp.span.phi(np.array([u_old]))[:, 0]
    q, qd = sp.q(y0)
    qd_mid = qd + phi_old * j_push / sp.mass
    work = j_push * 0.5 * (phi_old @ qd + phi_old @ qd_mid)
    phi_new = sp.span.phi(sp.positions(foot1))
    _, qd_after = sp.q(y1)
    dv_x = y1[5:sp.end:NB] - y0[5:sp.end:NB]
    j_heel = -mass * dv_x
    j_heel[stepper] -= j_push
    work += float(np.sum(j_heel * 0.5 * (qd_mid @ phi_new + qd_after @ phi_new)))
    assert p == phi_new.shape[1]
    return work


def _balance(h):
    s = _span_scenario([{"frequency": 1.0, "damping_ratio": 0.02, "modal_mass": 2.0e4,
                         "shape": 1},
                        {"frequency": 1.9, "damping_ratio": 0.03, "modal_mass": 1.5e4,
                         "shape": 2}],
                       groups=3, pedestrians=60.0, placement="spread", advance=True,
                       initial_displacement=1e-3, initial_modes={"L2": [-1e-3, 5e-3]})
    model, state = setup(s)
    sp = _Span(s, model.groups)
    y, foot = state.y.copy(), state.foot.copy()
    e0 = sp.energy(y)
    t, y, w1 = _rk4_with_work(sp, 0.0, y, foot, model.mass, model.surf, h, round(0.6 / h))
    # biped 1 steps: push-off, its foot moves a step ahead along the span, all legs projected
    stepper = 1
    plan = state.plan.copy()
    plan[stepper] = (model.line_x[stepper], foot[stepper, 1] + model.step_lengths[stepper],
                     model.gait[stepper, G_PUSH])
    y_before, foot_before = y.copy(), foot.copy()
    e_before = sp.energy(y)
    records = np.zeros((model.groups, NFOOT))
    hy.step_jump(t, y, np.array([stepper]), 1, foot, plan, model.mass, model.surf, records,
                 np.zeros((model.groups, 2)))
    jump_work = _jump_work(sp, y_before, y, foot_before, foot, model.mass, stepper,
                           plan[stepper, 2])
    jump_residual = sp.energy(y) - e_before - jump_work
    # after the projection no stance leg changes length
    x, xd = sp.deck(y, foot)
    for i in range(model.groups):
        b = 2 + NB * i
        rho = y[b:b + 3] - np.array([foot[i, 0] + x[i], foot[i, 1], 0.0])
        rate = rho @ (y[b + 3:b + 6] - np.array([xd[i], 0.0, 0.0])) / np.linalg.norm(rho)
        assert abs(rate) < 1e-13
    t, y, w2 = _rk4_with_work(sp, t, y, foot, model.mass, model.surf, h, round(0.6 / h))
    total = sp.energy(y) - e0 - (w1 + w2 + jump_work)
    return total, jump_residual, abs(w1) + abs(w2) + abs(jump_work), abs(jump_work)


def test_energy_of_the_modes_balances_the_legs_work_and_the_damping():
    """E(T) - E(0) = int (sum_i F_i Xdot(u_i) - sum_k B_k qdot_k^2) dt + impulses' work, for
    two modes of their own shapes with walkers spread along the span and stepping along it.
    The jump balances to round-off (an identity of the projection, see _jump_work); the flow to
    RK4's accuracy: the residual is O(h^4), so halving h divides it by 2^4 = 16 in the
    asymptotic range (measured: orders 3.7 from h = 0.01 to 0.005, 3.9 from 0.005 to 0.0025;
    at h = 0.02 the leading terms still cancel in part)."""
    coarse, jump_c, scale, jump_scale = _balance(0.005)
    fine, jump_f, _, _ = _balance(0.0025)
    assert jump_scale > 1e-3 * scale  # the step does work on the deck
    assert abs(jump_c) <= 1e-12 * scale and abs(jump_f) <= 1e-12 * scale
    assert abs(fine) <= 1e-9 * scale
    assert 3.5 < math.log2(abs(coarse) / abs(fine)) < 4.5


# -- determinism, files, measures -------------------------------------------------------------


def test_same_scenario_same_numbers_and_the_modes_survive_a_file(tmp_path):
    s = _two_sine_modes(placement="spread", duration=60.0)
    a, b = simulate(s), simulate(s)
    assert np.array_equal(a.modes, b.modes) and np.array_equal(a.body, b.body)
    assert a.final_state.shape == (2 + NB * 3 + 2,)
    a.save(tmp_path / "r.npz")
    back = Result.load(tmp_path / "r.npz")
    assert np.array_equal(back.modes, a.modes)
    # bridge_x is the deck at mid-span: q_1 sin(pi/2) + q_2 sin(pi) = q_1
    assert np.allclose(back.bridge_x, a.modes[:, 0, 0], rtol=0, atol=1e-15)
    bad = dict(np.load(tmp_path / "r.npz"))
    bad["modes"] = bad["modes"][:, :1]
    np.savez(tmp_path / "bad.npz", **bad)
    with pytest.raises(ResultError, match="modes has shape"):
        Result.load(tmp_path / "bad.npz")
    del bad["modes"]
    np.savez(tmp_path / "none.npz", **bad)
    with pytest.raises(ResultError, match="without modes"):
        Result.load(tmp_path / "none.npz")


def test_per_mode_measures():
    s = _two_sine_modes(duration=200.0)
    r = simulate(s)
    mode2 = s.surface.span.span().modes[1]
    window = 200.0
    q2 = r.modes[r.t >= r.t[-1] - window - 1e-9, 1, 0]
    assert mode_measures.mode_rms(r, window)[1] == pytest.approx(np.sqrt(np.mean(q2 ** 2)))
    # mode 2 decays freely: its spectral peak is its damped natural frequency, within the
    # zero-padded spectrum's bin (1 / (8 T)) and the decay's broadening (zeta f)
    f2 = mode2.frequency_nd * math.sqrt(1 - mode2.zeta ** 2)
    assert mode_measures.mode_frequencies(r, window)[1] == pytest.approx(
        f2, abs=1 / (8 * window) + mode2.zeta * f2)
    # the deck at the supports is still (sine modes vanish there), at mid-span it is q_1,
    # at a quarter span q_1 sin(pi/4) + q_2
    deck = mode_measures.deck_motion(r, [0.0, LENGTH / 4, LENGTH / 2, LENGTH])
    assert np.all(deck[:, 0] == 0.0) and np.all(deck[:, 3] == pytest.approx(0.0, abs=1e-18))
    assert np.allclose(deck[:, 2], r.modes[:, 0, 0], rtol=0, atol=1e-15)
    assert np.allclose(deck[:, 1], r.modes[:, 0, 0] * math.sqrt(0.5) + r.modes[:, 1, 0],
                       rtol=0, atol=1e-15)


def test_simulate_span_preset_reports_each_mode(capsys, tmp_path):
    assert main(["simulate", "--span", "millennium-north", "--pedestrians", "100", "--groups",
                 "4", "--duration", "60", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["surface"] == "span" and [m["mode"] for m in rep["modes"]] == ["NL1"]
    assert rep["modes"][0]["rms"] == pytest.approx(rep["bridge_rms"])


# -- refusals ---------------------------------------------------------------------------------


@pytest.mark.parametrize("args, words", [
    (["--span", "millennium-central"], "CL-opening.damping_ratio, CL-opening.modal_mass"),
    (["--span", "millennium-south"], "SL1.damping_ratio, SL1.modal_mass"),
    (["--span", "millennium-north", "--engine", "mujoco", "--walker", "phase"], "analytic engine"),
    (["--span", "nowhere"], "unknown span"),
])
def test_span_runs_it_cannot_do_are_refused_in_one_line(capsys, args, words):
    assert main(["simulate", "--duration", "5", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and "\n" not in err and "Traceback" not in err


def test_preset_with_its_missing_numbers_given_runs(tmp_path):
    s = Scenario().with_updates({"surface.kind": "span", "run.duration": 20.0})
    data = s.to_dict()
    data["surface"]["span"] = {"preset": "millennium-central", "modes": {"CL-opening": {
        "damping_ratio": 0.007, "modal_mass": 1.5e5}}}
    r = simulate(Scenario.from_dict(data))
    assert r.modes.shape[1:] == (1, 2) and not r.falls


# -- individual walkers crossing the span -----------------------------------------------------


def test_individual_walkers_cross_the_span_and_leave_at_its_far_end(tmp_path):
    """Walkers arrive at u = 0 by the ramp, walk along the span and leave at the first check
    (every crossing.CHECK time units) after their stance foot passes u = L; a walker whose foot
    is beyond L is on the ground (phi = 0): it takes no step on the deck after it left."""
    from mjbridge.analytic.crossing import CHECK

    length = 20.0
    data = Scenario().with_updates({"run.duration": 120.0, "surface.kind": "span",
                                    "walkers.ramp": [2, 1, 10.0]}).to_dict()
    data["surface"]["span"] = {"length": length, "modes": [
        {"frequency": 1.03, "damping_ratio": 0.0075, "modal_mass": 5e3, "shape": 1},
        {"frequency": 2.1, "damping_ratio": 0.01, "modal_mass": 5e3, "shape": 2}]}
    s = Scenario.from_dict(data)
    r = simulate(s)
    assert not r.falls and r.modes.shape == (r.t.size, 2, 2)
    left = np.flatnonzero(np.isfinite(r.departure_times))
    assert left.size >= 5
    h = s.run.timestep
    for k in left:
        rows = r.steps_of(int(k))
        across = rows[rows[:, 3] > length]
        t_cross = across[0, 0]  # the step that took it off the span
        assert t_cross <= r.departure_times[k] <= t_cross + CHECK + h
        assert rows[-1, 0] <= r.departure_times[k]  # no step after it left
        assert np.all(rows[:, 3] >= 0.0)  # it came on at u = 0 and walked forward
        after = r.t > r.departure_times[k] + 2 * h
        assert np.isnan(r.body[after, k]).all()
    # those still on the span at the end have not reached its far end
    for k in np.flatnonzero(~np.isfinite(r.departure_times)):
        assert np.all(r.steps_of(int(k))[:, 3] <= length)
    assert np.max(np.abs(r.modes[:, 0, 0])) > 0.0
    r.save(tmp_path / "cross.npz")
    back = Result.load(tmp_path / "cross.npz")
    assert np.array_equal(back.modes, r.modes)
    assert np.array_equal(simulate(s).modes, r.modes)


def test_compiled_shapes_are_the_span_algebra_s(tmp_path):
    """The compiled shapes (sine, uniform, a tabulated file by linear interpolation) equal
    mjbridge.spans' at any position, 0 off the span."""
    from mjbridge.crowd import surface_vector
    from mjbridge.surfaces.span import span_phi

    (tmp_path / "shape.csv").write_text("position,value\n0,0\n10,0.3\n25,1\n33,0.2\n81,-0.4\n")
    s = _span_scenario([dict(NL1, shape=1), dict(NL1, shape="uniform"),
                        dict(NL1, shape=str(tmp_path / "shape.csv"))])
    span = s.surface.span.span()
    surf = surface_vector(s)
    u = np.concatenate([[-1.0, 0.0, 10.0, LENGTH, LENGTH + 1.0],
                        np.random.default_rng(3).uniform(0, LENGTH, 50)])
    compiled = np.array([[span_phi(surf, k, x) for x in u] for k in range(3)])
    assert np.allclose(compiled, span.phi(u), rtol=0, atol=1e-14)
    assert np.all(compiled[:, [0, 4]] == 0.0)
    assert compiled[2, 3] == pytest.approx(-0.4, abs=1e-15)


def test_a_span_is_read_where_its_deck_moves_not_at_a_node():
    """A second sine mode in free, almost undamped motion (zeta 1e-4) under a biped standing at
    its node (phi_2(L/2) = sin(pi) ~ 1e-16: no coupling): mid-span stays still, so the headline
    bridge_rms is ~0, but the regime, frequency and deck_place read the deck at u = L/4, where
    it swings as q_2 = q_2(0) e^(-zeta w t) cos(w_d t): its RMS over the final 200 time units is
    q_2(0) sqrt(mean(e^(-2 zeta w t)) / 2) to ~zeta (the cosine's phase), periodic at the
    mode's frequency."""
    from mjbridge import units
    from mjbridge.analysis.measures import summary

    data = Scenario().with_updates({"crowd.pedestrians": 1.0, "run.duration": 300.0,
                                    "surface.kind": "span"}).to_dict()
    data["surface"]["span"] = {"length": 144.0, "initial_displacement": 0.02, "modes": [
        {"frequency": 0.95, "damping_ratio": 1e-4, "modal_mass": 2e5, "shape": 2}]}
    sc = Scenario.from_dict(data)
    s = summary(simulate(sc))
    assert s["bridge_rms"] < 1e-12
    assert s["deck_place"] == pytest.approx(36.0, abs=1e-9)
    zw = 1e-4 * sc.surface.span.span().modes[0].omega
    t = np.linspace(100.0, 300.0, 20001)
    assert s["deck_place_rms"] == pytest.approx(0.02 * math.sqrt(np.mean(np.exp(-2 * zw * t)) / 2),
                                                rel=2e-3)
    assert s["regime"] == "periodic"
    assert s["dominant_frequency"] == pytest.approx(0.95 * units.TIME_UNIT_S, rel=1e-2)


# -- the deferred coupling on a span (O(1) work per heel strike) ------------------------------

LATERAL = [FOOTSTEP_COLUMNS.index("push_lateral"), FOOTSTEP_COLUMNS.index("heel_lateral")]


def _modal_bound(run, sc) -> np.ndarray:
    """(K,) bound on each mode's error of the deferred coupling: an event's velocity jump of
    mode k, at most |I_e phi_k(u_e)| / M_k <= |I_e| / M_k (I_e the lateral impulses of its
    push-off and heel strike on the deck, |phi_k| <= 1), held wrong for less than one step h
    moves q_k by less than h |I_e| / M_k; summed over the events, h sum_e |I_e| / M_k (as on
    the bridge, tests/test_deferred_coupling.py)."""
    lateral = np.abs(run.footsteps[:, LATERAL].sum(axis=1)).sum()
    return np.array([sc.run.timestep * lateral / m.mass
                     for m in sc.surface.span.span().modes])


def test_deferred_coupling_of_groups_on_a_span_converges_to_exact_handling():
    """N = 100 in 8 groups spread along a span of two sine modes (below the onset; both modes
    started): each heel strike projected onto every leg with the modal mass matrix (exact, at
    h / 4 as the reference) and applied to its group alone with the modes and the other legs
    corrected once per grid step (deferred). The footsteps are the same groups in the same
    order; every mode's error is within its bound and shrinks at least linearly with h."""
    sc = _two_sine_modes(placement="spread").with_updates({
        "crowd.groups": 8, "crowd.pedestrians": 100.0, "surface.span.initial_displacement": 0.01,
        "surface.span.initial_modes": {"L2": [0.005, 0.0]}})
    model, state = setup(sc)
    ref = simulate_fast(sc.with_updates({"run.timestep": 0.0025}), model=model, state=state,
                        coupling="exact")
    errors = []
    for h in (0.01, 0.005):
        s = sc.with_updates({"run.timestep": h})
        run = simulate_fast(s, model=model, state=state, coupling="deferred")
        assert run.stats["coupling"] == "deferred"
        assert np.array_equal(run.footsteps[:, 1], ref.footsteps[:, 1])
        err = np.abs(run.modes[:, :, 0] - ref.modes[:, :, 0]).max(axis=0)
        assert np.all(err <= _modal_bound(run, s))
        errors.append(err)
    assert np.all(np.abs(ref.modes[:, :, 0]).max(axis=0) > 1e-3)  # both modes move
    assert np.all(errors[1] <= 0.6 * errors[0])


def _crossers(n: int, **updates) -> Scenario:
    """``n`` walkers stepping onto a 20 m span of two sine modes one every 2 time units from
    t = 0 and crossing it (about 50 time units) within the run."""
    data = Scenario().with_updates({"run.duration": 100.0, "surface.kind": "span",
                                    "walkers.arrivals": [2.0 * i for i in range(n)],
                                    **updates}).to_dict()
    data["surface"]["span"] = {"length": 20.0, "initial_displacement": 0.005,
                               "initial_modes": {"L2": [0.002, 0.0]}, "modes": [
        {"frequency": 1.03, "damping_ratio": 0.0075, "modal_mass": 2e4, "shape": 1},
        {"frequency": 2.1, "damping_ratio": 0.01, "modal_mass": 2e4, "shape": 2}]}
    return Scenario.from_dict(data)


def test_deferred_coupling_of_walkers_crossing_a_span_converges_to_exact_handling():
    """Walkers crossing a span, arriving and leaving: the same walkers and schedule with the
    exact event handling (at h / 4) and with the deferred coupling. The same footsteps in the
    same order, the same departures, each mode within its bound (as above), the error at
    least halving with h."""
    sc = _crossers(24)
    ref = FastEngine("exact").simulate_individual(sc.with_updates({"run.timestep": 0.0025}))
    assert ref.stats["coupling"] == "exact" and len(ref.stats["crossed"]) >= 5
    errors = []
    for h in (0.01, 0.005):
        s = sc.with_updates({"run.timestep": h})
        run = FastEngine("deferred").simulate_individual(s)
        assert run.stats["coupling"] == "deferred"
        assert np.array_equal(run.footsteps[:, 1], ref.footsteps[:, 1])
        assert [k for k, _ in run.stats["crossed"]] == [k for k, _ in ref.stats["crossed"]]
        err = np.abs(run.modes[:, :, 0] - ref.modes[:, :, 0]).max(axis=0)
        assert np.all(err <= _modal_bound(run, s))
        errors.append(err)
    assert np.all(errors[1] <= 0.6 * errors[0])


def test_span_runs_take_the_deferred_coupling_from_the_threshold_on():
    """One rule (mjbridge.analytic.couplings): P-group crowds on a span and walkers crossing
    it take the deferred coupling from DEFERRED_FROM groups (walkers) on, the exact one below
    and for a Poincare map."""
    short = {"run.duration": 4.0}
    below = _crossers(DEFERRED_FROM - 1, **short)
    assert simulate(below).stats["coupling"] == "exact"
    assert simulate(_crossers(DEFERRED_FROM, **short)).stats["coupling"] == "deferred"
    sc = _two_sine_modes(placement="spread").with_updates(short)
    assert simulate_fast(sc.with_updates({"crowd.groups": DEFERRED_FROM})) \
        .stats["coupling"] == "deferred"
    assert simulate_fast(sc.with_updates({"crowd.groups": DEFERRED_FROM - 1})) \
        .stats["coupling"] == "exact"
    assert coupling(sc, 100, False) == "exact"


def test_deferred_coupling_on_a_span_above_the_onset():
    """N = 600 in 8 groups spread along one sine mode (75 pedestrians each): the mode grows
    from 0.01 l0 more than threefold in 100 time units. Heel strikes of different groups less
    than one step apart may come in the other order (a later one sees an earlier one's effect
    only at the end of the grid step); otherwise the footsteps are the same (each group the
    same number, the same order outside such pairs), and the mode stays within its bound."""
    sc = _span_scenario([dict(NL1, shape=1)], placement="spread").with_updates({
        "crowd.groups": 8, "crowd.pedestrians": 600.0,
        "surface.span.initial_displacement": 0.01})
    model, state = setup(sc)
    ref = simulate_fast(sc, model=model, state=state, coupling="exact")
    run = simulate_fast(sc, model=model, state=state, coupling="deferred")
    assert np.abs(ref.modes[:, 0, 0]).max() > 3 * sc.surface.span.initial_displacement
    assert not ref.falls and not run.falls
    assert np.array_equal(np.bincount(run.footsteps[:, 1].astype(int)),
                          np.bincount(ref.footsteps[:, 1].astype(int)))
    t = ref.footsteps[:, 0]
    for i in np.flatnonzero(run.footsteps[:, 1] != ref.footsteps[:, 1]):
        assert np.min(np.abs(np.delete(t, i) - t[i])) < sc.run.timestep
    assert np.all(np.abs(run.modes[:, :, 0] - ref.modes[:, :, 0]).max(axis=0)
                  <= _modal_bound(run, sc))

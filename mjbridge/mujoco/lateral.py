"""Lateral inverted-pendulum walkers (``hof``, ``hof-timing``) in MuJoCo: the nonlinear pendulum.

Each walker is a point mass (``models/biped.xml``'s body, its forward slide removed: it moves in
the lateral-vertical plane x-z only) on a telescoping leg of fixed length L_i, the crowd
builder's leg (:func:`mjbridge.mujoco.build.add_leg`: a foot site on the deck, a tendon to the
body's hip site, a tendon equality holding it at L_i, its target corrected for the velocity bias
as on the biped, :mod:`mjbridge.mujoco.constraint`). The deck is the surface of
``models/bridge.xml`` configured by :func:`mjbridge.mujoco.surface.configure` (bridge: the
scenario's mass, stiffness and damping on the slide joint; treadmill: prescribed; ground).

**Nonlinear vs linearised.** With the foot at u on the deck (surface frame), the lateral offset
s = y - u = L sin(theta) of the mass from its foot and its height z = L cos(theta), MuJoCo
integrates the exact pendulum

    L theta'' = g sin(theta) - X'' cos(theta),   i.e.
    s'' = (g/L) s cos(theta) - X'' cos^2(theta) - s theta'^2,

with the force on the deck per unit walker mass F = -(X'' + s'') (the lateral component of the
leg force). The analytic engine's walker is its linearisation ``s'' = (g/L) s - X''``
(Macdonald 2009; Belykh et al. 2021, Model 1; ``mjbridge.walkers.hof``); the difference is the
terms ``-(g/L) s theta^2 / 2 + X'' theta^2 - s theta'^2`` + O(theta^5), of relative order
theta^2 = (s/L)^2. The whole system (deck, pendulum, foot placement u = y + v/omega + b) is odd
under (y, u, b, X) -> -(y, u, b, X), so scaling the gait's amplitude by lambda gives
X_mujoco = lambda X_1 + lambda^3 X_3 + ...: the linear model's X is exactly lambda X_1, and the
difference relative to the amplitude falls as lambda^2 (``scripts/cross_validate_walkers.py``).

**Footfalls** (the controller layer, :func:`integrate`): at the model's footfall times the foot site
moves to the placement law's new foot; the mass keeps its lateral position and lateral
velocity, as in the linearised model (no heel-strike impulse: neither source has one), and is
put on the new leg's circle of radius L_i: height ``z = sqrt(L^2 - s^2)`` and vertical velocity
``z' = -s s' / z`` (zero leg-length rate). That relocation changes the walker's energy by
``m (g dz + dz'^2 / 2)``, to leading order ``m (g/L)(s_old^2 - s_new^2) / 2``, the linear
model's jump of its pendulum energy at a footfall. So the exact invariant is: deck plus walkers'
energy at the end minus at the start equals the relocations' work minus the deck's damping loss
(plus, with a schedule or a span, the walkers' energy as they step on less as they step off and
the feet's kinetic energy changed where a moving walker's tie follows its place,
``MujocoRun.arrival_work``, ``carry_work``), up to the soft
legs' work: each holds still at its steady length (L_i less a derived sag of
4e-8 l0 at h = 0.01, :meth:`LateralCrowd.steady_length`), where the masses are put, and does at
most ``m g`` times twice its deviation from it per stance (``MujocoRun.leg_deviation``). A new
foot farther than L_i from the mass is a fall (the model's: ``mjbridge.walkers.hof``).

**Supported** (:func:`simulate`, ``run.engine = "mujoco"`` with ``walker.model = "hof"`` or
``"hof-timing"``): bridge, span, treadmill and ground; relative or absolute velocity; identical or
drawn walkers, random / in-step / splay first footfalls; every pedestrian simulated or one
walker standing for all (``crowd.groups`` = N or 1); individual walkers by the ``[walkers]``
schedule (arrivals, a ramp, departures); the span surface (below); falls. The damping,
critical-crowd and Floquet computations of the models stay on their analytic engine.

**Arrivals and departures.** A walker not on the deck is parked: its leg's tendon equality is
switched off at runtime (``MjData.eq_active``), so it exerts exactly no force (the leg is its
only coupling to the deck: the bodies hang from the world, contacts are off, and the mass
matrix has no deck-walker terms), and its body is held at rest. One compiled model serves the
whole schedule; building the model without the absent walkers would mean recompiling (and
restarting the integrator) at every arrival. Before its arrival the walker's state row follows
the analytic model's still-ground gait (the linear pendulum in closed form, footfalls by the
model's kernel), so it steps on in the state the analytic engine gives it at the same time.

**On a span** (:mod:`mjbridge.surfaces.span`) the deck is the span's K modes and each walker's
foot site is on its own foot body tied to them (:mod:`mjbridge.mujoco.span`: a fixed tendon
``x_f - sum_k c_k q_k`` held at its constant by a tendon equality), so the leg force enters
mode k weighted by c_k. The walkers are where the analytic engine puts them
(:func:`mjbridge.lateral.span_walkers`): at fixed places (c_k = phi_k there), advancing
from them, or crossing from y = 0 at their arrival (the ``[walkers]`` schedule) at their own
speed, in their still-ground orbit's state then (the analytic rows); off the span (before
y = 0, past y = L) phi = 0 and they are parked. A moving walker follows the analytic model in
absolute terms. There y and u count from the deck under the walker along its path, X(y_i(t),
t), with ``yddot = omega^2 (y - u) - Xddot - Cacc`` and ``udot = -C``
(:mod:`mjbridge.walkers.hof`); since ``d^2/dt^2 X(y_i(t), t) = Xddot + Cacc``, the mass's
absolute position Y = X(y_i, t) + y obeys ``Yddot = omega^2 (Y - U)``, the pendulum in the
earth frame, and the absolute foot U = X(y_i, t) + u moves at ``Udot = Xdot + C - C = sum_k
phi_k(y_i(t)) qdot_k``, the deck's sway at the walker's place (not the deck under it, which
also moves by C). So the mass is left to MuJoCo, and at each step's midpoint the tie's
coefficients become phi_k(y_i(t)) with its constant taking up the change, so that the foot does
not jump and moves with the sway there (:meth:`LateralCrowd.carry`: the coefficients held over
a step are the midpoint's, O(h^2) of the place's motion); the state rows read y, y' and u from
the deck along the path (:meth:`LateralCrowd.under`) and the footfall kernel gets C and Cacc
(:meth:`LateralCrowd.path`). The two engines then differ by the pendulum's nonlinearity alone,
and the system stays odd in its lengths (the modes' start scaled with them), so the modal
coordinates' relative difference scales as theta^2 as on the bridge
(``scripts/cross_validate_walkers.py --span``); what the ties and feet add (the foot's mass
1e-6 m_h, the ties' soft offset) is below 1e-7 of the deck motion (the one-mode reduction,
``tests/test_mujoco_lateral_span.py``).
"""

from __future__ import annotations

import contextlib
import math
import time
from dataclasses import dataclass
from functools import partial

import mujoco
import numpy as np

from mjbridge import checkpoint, runcontrol, surfaces
from mjbridge import lateral as _deck
from mjbridge.crowd import lane_lines
from mjbridge.errors import MjbridgeError, ScenarioError
from mjbridge.lateral import DECK_SIZE, DeckRun, pass_departure, surface_vector
from mjbridge.limits import check_memory, check_run
from mjbridge.mujoco import surface as _surface
from mjbridge.mujoco.assets import load_spec, name_id
from mjbridge.mujoco.build import (
    LEG_IMPEDANCE,
    add_leg,
    leg_bias_scale,
    leg_solref,
    scene_spec,
)
from mjbridge.mujoco.constraint import LegBias
from mjbridge.params import Scenario
from mjbridge.surfaces.span import phis

WALKER_FILE = "biped.xml"  # the point-mass body (the biped's); its forward slide is removed
WALKER_ROOT = "body"
WALKER_HIP = "hip"
WALKER_LATERAL, WALKER_FORWARD, WALKER_VERTICAL = "x", "y", "z"
# Checkpoints (:func:`integrate`): the engine path's name, MuJoCo's state kept (everything
# mj_step integrates from: the physics, equality switches, the solver's warm start) and the
# model arrays a run writes (feet, leg targets and a span's tie constants, tie coefficients).
CHECKPOINT_KIND = "mujoco-lateral"
INTEGRATION = mujoco.mjtState.mjSTATE_INTEGRATION
_MODEL_ARRAYS = ("site_pos", "eq_data", "wrap_prm")


def prefix(i: int) -> str:
    """Name prefix of walker ``i``."""
    return f"walker{i}/"


def build_spec(scenario: Scenario, mass: np.ndarray, length: np.ndarray,
               line: np.ndarray) -> mujoco.MjSpec:
    """The uncompiled spec: the scenario's surface and one pendulum walker per entry.

    Walker i stands upright over its foot at ``x = line[i]`` on the deck (its reference
    configuration, so the leg tendon's compiled length is L_i).

    Args:
        scenario: surface and timestep.
        mass: (N,) walker masses [m_h].
        length: (N,) leg lengths L_i [l0].
        line: (N,) lateral offset of each walker's walking line, surface frame [l0] (the
            lateral models' lanes, :func:`mjbridge.lateral.lanes`: for viewing; a rigid
            offset on the deck changes no dynamics).
    """
    kind = surfaces.get(scenario.surface.kind)
    spec, surface_body, crowd_body, solref, solimp = scene_spec(scenario)
    for i in range(mass.shape[0]):
        pre = prefix(i)
        child = load_spec(WALKER_FILE)  # a fresh spec per walker: attaching moves the body out
        child.delete(child.joint(WALKER_FORWARD))
        root = child.body(WALKER_ROOT)
        root.mass = float(mass[i])  # the file's mass is one pedestrian's fraction: 1
        root.inertia = np.asarray(root.inertia) * float(mass[i])
        root.pos = [float(line[i]), 0.0, float(length[i])]
        crowd_body.add_frame().attach_body(root, pre, "")
        # the foot on the deck's body, or on a span on a foot body tied to its modes
        foot_body = _surface.model_of(kind.name).foot(spec, surface_body, pre, solref, solimp,
                                                      scenario)
        add_leg(spec, foot_body, pre, [float(line[i]), 0.0, 0.0], WALKER_HIP, solref, solimp)
    return spec


def _id(model: mujoco.MjModel, obj: mujoco.mjtObj, name: str) -> int:
    return name_id(model, obj, name, "walker")


class LateralCrowd:
    """The compiled deck and pendulum walkers, and their MuJoCo data.

    Args:
        scenario: surface, timestep.
        mass: (N,) walker masses [m_h].
        length: (N,) leg lengths [l0].
        line: (N,) lateral offsets of the walking lines [l0] (default 0; see
            :func:`build_spec`).
        positions: (N, 2) on a span, each walker's place ``y_i(t) = positions[i, 0] +
            positions[i, 1] t`` along it [l0] (:func:`mjbridge.lateral.span_walkers`);
            default: all at 0 (a span needs them).
    """

    def __init__(self, scenario: Scenario, mass, length, line=None, positions=None):
        self.mass = np.asarray(mass, dtype=float).copy()
        self.length = np.asarray(length, dtype=float).copy()
        n = self.mass.shape[0]
        self.line = np.zeros(n) if line is None else np.asarray(line, dtype=float).copy()
        if self.length.shape != (n,) or self.line.shape != (n,):
            raise MjbridgeError("walker masses, leg lengths and lines must have one entry each")
        self.positions = (np.zeros((n, 2)) if positions is None
                          else np.asarray(positions, dtype=float).copy())
        if self.positions.shape != (n, 2):
            raise MjbridgeError("walker span positions must be (N, 2)")
        self.n = n
        self.scenario = scenario
        m = self.m = build_spec(scenario, self.mass, self.length, self.line).compile()
        o = mujoco.mjtObj
        ids = lambda obj, name: np.array(  # noqa: E731
            [_id(m, obj, f"{prefix(i)}{name}") for i in range(n)], dtype=np.int64)
        self.foot_site = ids(o.mjOBJ_SITE, "foot")
        self.leg_tendon = ids(o.mjOBJ_TENDON, "leg")
        self.leg_eq = ids(o.mjOBJ_EQUALITY, "leg_length")
        self.root_body = ids(o.mjOBJ_BODY, WALKER_ROOT)
        lateral = ids(o.mjOBJ_JOINT, WALKER_LATERAL)
        vertical = ids(o.mjOBJ_JOINT, WALKER_VERTICAL)
        self.qx, self.qz = m.jnt_qposadr[lateral], m.jnt_qposadr[vertical]
        self.vx, self.vz = m.jnt_dofadr[lateral], m.jnt_dofadr[vertical]
        # Reference position of each body (its slides' qpos are offsets from it).
        self.ref = m.body_pos[self.root_body].copy()
        m.site_sameframe[self.foot_site] = 0  # the feet move at runtime (model.site_pos)
        # Physics read back from the compiled model: masses, gravity, the deck's modes (the
        # energy account uses these, not the scenario's numbers).
        self.body_mass = m.body_mass[self.root_body].copy()
        self.gravity = float(-m.opt.gravity[2])
        self.surface = _surface.Surface.from_model(m, scenario)
        # A span's modes and the walkers' feet on it (mjbridge.mujoco.span), else the surface
        # joint is the one mode and carries every foot.
        self.span = _surface.model_of(scenario.surface.kind).deck(
            m, scenario, [prefix(i) for i in range(n)])
        if self.span is not None:
            self.surf = surface_vector(scenario)[1]
            self.mode_qpos, self.mode_dof = self.span.mode_qpos, self.span.mode_dof
            self.foot_qpos, self.foot_dof = self.span.foot_qpos, self.span.foot_dof
            self.foot_mass = m.body_mass[m.dof_bodyid[self.foot_dof]].copy()
        else:
            self.surf = None
            self.mode_qpos = np.array([self.surface.qpos] if self.surface.dof >= 0 else [],
                                      dtype=np.int64)
            self.mode_dof = np.array([self.surface.dof] if self.surface.dof >= 0 else [],
                                     dtype=np.int64)
            self.foot_qpos = np.full(n, self.surface.qpos, dtype=np.int64)
            self.foot_dof = np.full(n, self.surface.dof, dtype=np.int64)
            self.foot_mass = np.zeros(n)  # the deck's body: counted as its mode
        self.mode_mass = m.body_mass[m.dof_bodyid[self.mode_dof]].copy()
        self.mode_stiffness = m.jnt_stiffness[m.dof_jntid[self.mode_dof]].copy()
        self.mode_damping = m.dof_damping[self.mode_dof].copy()
        # walkers moving along a span (advancing or crossing): their ties follow their places
        self.moving = (self.positions[:, 1] != 0.0) & (self.span is not None)
        self.crossing = bool(self.moving.any())
        if self.span is not None:  # each tie's constant with its offset 0 (SpanDeck)
            self.tie_zero = m.eq_data[self.span.tie_eq, 0].copy()
        self.held = self.length - m.tendon_length0[self.leg_tendon]
        self.bias = LegBias(m, self.leg_tendon)
        self.bias_scale = leg_bias_scale(scenario.run.timestep)
        self.bias_prev = None
        # Steady sag of a leg per unit of its unconstrained length acceleration [l0 / g]:
        # (1 - d) / (d k) = (1 - d) d (zeta tau)^2 (steady_length).
        tau, zeta = leg_solref(scenario.run.timestep)
        self.sag = (1.0 - LEG_IMPEDANCE) * LEG_IMPEDANCE * (zeta * tau)**2
        self.d = mujoco.MjData(m)
        self.foot = np.zeros(n)
        self.active = np.ones(n, dtype=bool)  # on the deck (its leg's equality on)

    # ------------------------------------------------------------------ state
    def load(self, t: float, deck, y, yd, u, active=None) -> None:
        """Set the state: the deck, ``(X, X')`` of the one mode or (K, 2) a span's modal
        ``(q_k, qdot_k)`` (a prescribed surface: its own motion at ``t``), walkers' lateral
        positions ``y`` and velocities ``yd`` relative to the deck under them [l0, sqrt(g l0)]
        and feet ``u`` (surface frame) [l0]; each mass on its leg's circle (height and vertical
        velocity from the leg). Walkers not ``active`` (N,) (default: all are) are parked
        (:meth:`park`).

        Returns:
            The walkers (indices) that could not step on (:meth:`activate`): parked."""
        m, d = self.m, self.d
        mujoco.mj_resetData(m, d)
        d.time = t
        deck = np.asarray(deck, dtype=float).reshape(-1, 2)
        if self.span is not None:
            self.span.set_modes(d, deck[:, 0], deck[:, 1])
        else:
            self.surface.set(d, float(deck[0, 0]), float(deck[0, 1]))
        self.surface.enforce(d)
        on = np.ones(self.n, dtype=bool) if active is None else np.asarray(active, dtype=bool)
        y, yd, u = (np.asarray(a, dtype=float) for a in (y, yd, u))
        self.active[:] = False
        self.park(np.flatnonzero(~on))
        return self.activate(np.flatnonzero(on), y[on], yd[on], u[on])

    def shapes(self, idx: np.ndarray, t: float) -> np.ndarray:
        """(len(idx), K) phi_k at walkers ``idx``'s span places at time ``t`` (0 off the
        span)."""
        y = self.positions[idx, 0] + self.positions[idx, 1] * t
        out = np.zeros((len(idx), self.span.n_modes))
        for j, v in enumerate(y.tolist()):
            out[j] = phis(self.surf, v)
        return out

    def activate(self, idx: np.ndarray, y, yd, u) -> np.ndarray:
        """Walkers ``idx`` step onto the deck: lateral positions ``y`` and velocities ``yd``
        relative to the deck under them, feet at ``u`` (surface frame), each mass on its leg's
        circle, its leg's equality switched on (``eq_active``); on a span each foot first put
        on the deck at the walker's place now.

        Returns:
            The walkers of ``idx`` whose mass is a leg length or more from their foot: no leg
            reaches them, so they stay parked (the integrator's fall: a foot out of reach,
            the model's rule at a footfall).
        """
        m, d = self.m, self.d
        idx = np.asarray(idx, dtype=np.int64)
        y, yd, u = (np.asarray(a, dtype=float) for a in (y, yd, u))
        s = y - u
        length = self.steady_length(idx, s)
        far = np.abs(s) >= length
        if far.any():
            keep = ~far
            out = idx[far]
            if keep.any():
                self.activate(idx[keep], y[keep], yd[keep], u[keep])
            return out
        if self.span is not None:
            for i, c in zip(idx.tolist(), self.shapes(idx, d.time), strict=True):
                self.span.place(m, d, i, c)
            m.eq_data[self.span.tie_eq[idx], 0] = self.tie_zero[idx]  # on the deck there
            self.active[idx] = True  # (the deck under it: along its path if it moves)
        x, xd = self.under()
        z = np.sqrt(length**2 - s**2)
        d.qpos[self.qx[idx]] = x[idx] + self.line[idx] + y - self.ref[idx, 0]
        d.qvel[self.vx[idx]] = xd[idx] + yd
        d.qpos[self.qz[idx]] = z - self.ref[idx, 2]
        d.qvel[self.vz[idx]] = -s * yd / z
        self._set_feet(idx, u)
        d.eq_active[self.leg_eq[idx]] = 1
        self.active[idx] = True
        self.bias_prev = None
        mujoco.mj_forward(m, d)
        return idx[:0]

    def park(self, idx: np.ndarray) -> None:
        """Walkers ``idx`` leave the dynamics: their leg's equality (their only coupling to the
        deck: the walkers' bodies hang from the world, contacts are off) switched off
        (``eq_active``), so they exert exactly no force; their bodies held still at their
        reference places (:meth:`hold`); on a span their feet's ties to the modes set to 0."""
        idx = np.asarray(idx, dtype=np.int64)
        self.d.eq_active[self.leg_eq[idx]] = 0
        self.active[idx] = False
        if self.span is not None:
            for i in idx.tolist():
                self.span.place(self.m, self.d, i, np.zeros(self.span.n_modes))
            self.m.eq_data[self.span.tie_eq[idx], 0] = self.tie_zero[idx]
        self.hold()
        self.bias_prev = None
        mujoco.mj_forward(self.m, self.d)

    def hold(self) -> None:
        """Put the parked walkers' bodies back at their reference places, at rest (gravity
        moves them during a step; nothing couples them to the deck)."""
        off = ~self.active
        if off.any():
            d = self.d
            d.qpos[self.qx[off]] = 0.0
            d.qpos[self.qz[off]] = 0.0
            d.qvel[self.vx[off]] = 0.0
            d.qvel[self.vz[off]] = 0.0

    def carry(self, t: float) -> float:
        """Walkers moving along a span: each active one's foot tie gets phi_k(y_i(t)) (``t``:
        the coming step's midpoint) with its constant taking up the change, ``x_f = sum_k
        phi_k(y_i(t)) q_k + o_i`` with ``o_i += sum_k (c_k - phi_k(y_i(t))) q_k`` at the
        present q (c_k the tie's coefficients until now), and the foot's velocity the new
        tie's: the foot does not move and its tie's residual (the soft constraint's offset) is
        kept. So the planted foot moves absolutely with the deck's sway at the walker's place,
        ``x_f' = sum_k phi_k(y_i) qdot_k`` (to O(h^2) of the place's motion in a step), and the
        mass is not touched: the analytic model's walker in absolute terms (its y, u count from
        the deck under it along its path, :mod:`mjbridge.walkers.hof`). Returns the change of
        the feet's kinetic energy [m_h g l0] (the energy account's carrying term)."""
        idx = np.flatnonzero(self.active & self.moving)
        if not idx.size:
            return 0.0
        m, d, sp = self.m, self.d, self.span
        before = d.qvel[sp.foot_dof[idx]].copy()
        q = d.qpos[self.mode_qpos]
        qd = d.qvel[self.mode_dof]
        for i, c in zip(idx.tolist(), self.shapes(idx, t), strict=True):
            dc = sp.coef[i] - c
            m.eq_data[sp.tie_eq[i], 0] += float(dc @ q)
            d.qvel[sp.foot_dof[i]] -= float(dc @ qd)
            sp.coef[i] = c
            m.wrap_prm[sp.wrap[i]] = -c
        after = d.qvel[sp.foot_dof[idx]]
        return float(0.5 * (self.foot_mass[idx] * (after * after - before * before)).sum())

    def steady_length(self, idx: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Length at which the soft leg of walkers ``idx`` holds still at lateral offset ``s``
        from its foot [l0]: L_i plus its steady sag under gravity.

        MuJoCo's soft equality obeys ``r'' = (1 - d) a0 - d (b r' + k (r - target))`` on the leg
        length r (impedance d, stiffness k = 1/(d tau)^2 at damping ratio 1), with a0 the
        length's unconstrained acceleration, -g cos(theta) (gravity along the leg). With the
        target corrected for the velocity bias, the leg holds still at
        ``L + (1 - d) a0 / (d k) = L - (1 - d) d tau^2 g cos(theta)``: 4e-8 l0 at h = 0.01.
        Masses are put there (at the start, at every footfall), so the new leg starts at its
        equilibrium and the constraint does no work settling it.
        """
        length = self.length[idx]
        cos = np.sqrt(np.maximum(length**2 - s**2, 0.0)) / length
        return length - self.sag * self.gravity * cos

    def _set_feet(self, idx: np.ndarray, u: np.ndarray) -> None:
        """Walkers ``idx``'s stance feet at ``u`` from the deck under them (:meth:`under`):
        the sites on their foot bodies there (``self.foot``: the site's place on its body)."""
        if self.crossing and self.moving[idx].any():
            x, _ = self.feet()
            r, _ = self.under()
            u = u + np.where(self.moving[idx], r[idx] - x[idx], 0.0)
        self.foot[idx] = u
        sp = self.m.site_pos
        sp[self.foot_site[idx], 0] = self.line[idx] + u
        sp[self.foot_site[idx], 1:] = 0.0

    def deck(self) -> tuple[float, float]:
        """Deck displacement and velocity (X, X') now [l0, sqrt(g l0)] (a span: mode 1's)."""
        return self.surface.state(self.d)

    def modes(self) -> np.ndarray:
        """(K, 2) each mode's ``(q_k, qdot_k)`` now (the bridge: its one; ground: none)."""
        d = self.d
        return np.stack([d.qpos[self.mode_qpos], d.qvel[self.mode_dof]], axis=1)

    def feet(self) -> tuple[np.ndarray, np.ndarray]:
        """(N,) lateral position and velocity of the deck under each walker's foot now: the
        body its foot site is on (the deck; on a span its own foot body) [l0, sqrt(g l0)]."""
        d = self.d
        if self.surface.dof < 0 and self.span is None:
            return np.zeros(self.n), np.zeros(self.n)
        return d.qpos[self.foot_qpos].copy(), d.qvel[self.foot_dof].copy()

    def path(self, i: int, t: float, out: np.ndarray) -> None:
        """``out[1:6]`` = the deck at moving walker ``i``'s place at ``t``, ``sum_k phi_k(y_i)
        (q_k, qdot_k, qddot_k)``, and the convective parts C, Cacc of the rates of the deck
        under it along its path (the analytic engine's own compiled
        :func:`mjbridge.lateral.deck_at`; accelerations need a prior ``mj_forward``)."""
        xd = np.ascontiguousarray(self.modes()).ravel()
        out[0] = t
        _deck.deck_at(_deck.SURF_SPAN, self.surf, self.positions[i:i + 1],
                       self.shapes(np.array([i]), t), 0, xd, self.mode_accelerations(),
                       self.span.n_modes, out)

    def under(self) -> tuple[np.ndarray, np.ndarray]:
        """(N,) the deck under each walker now as its state row counts from it [l0,
        sqrt(g l0)]: its foot's body (:meth:`feet`), but for a walker on the deck moving along
        a span the deck along its path, ``X(y_i(t), t)`` and its rate ``Xdot + C``
        (:meth:`path`)."""
        x, xd = self.feet()
        if self.crossing:
            out = np.zeros(6)
            for i in np.flatnonzero(self.active & self.moving).tolist():
                self.path(i, self.d.time, out)
                x[i], xd[i] = out[1], out[2] + out[4]
        return x, xd

    def lean(self) -> np.ndarray:
        """(N,) each mass's lateral offset from its stance foot s = y - u now [l0]."""
        x, _ = self.feet()
        d = self.d
        return d.qpos[self.qx] + self.ref[:, 0] - x - self.line - self.foot

    def rows_foot(self) -> np.ndarray:
        """(N,) each stance foot from the deck under its walker (:meth:`under`) now: the
        state rows' u, which drifts at -C for a walker moving along a span."""
        x, _ = self.feet()
        r, _ = self.under()
        return self.foot + x - r

    def deck_under(self, i: int, t: float, out: np.ndarray) -> None:
        """``out[1:6]`` = the deck's displacement, velocity and acceleration at walker ``i``'s
        place at ``t`` and the convective parts of their rates along its path (needs a prior
        ``mj_forward``), as the analytic engine's event kernels read it: on a span ``sum_k
        phi_k(y_i(t)) (q_k, qdot_k, qddot_k)`` (0 off it) and for a moving walker C, Cacc
        (:meth:`path`), else the surface's and 0."""
        d = self.d
        if self.crossing and self.moving[i]:
            self.path(i, t, out)
            return
        out[4:6] = 0.0
        if self.span is not None:
            c = self.shapes(np.array([i]), t)[0]
            out[1] = float(c @ d.qpos[self.mode_qpos])
            out[2] = float(c @ d.qvel[self.mode_dof])
            out[3] = float(c @ d.qacc[self.mode_dof])
        else:
            out[1], out[2] = self.deck()
            out[3] = self.deck_acceleration()

    def bodies(self) -> np.ndarray:
        """(N, 6) ``(x, y, z, x', y', z')`` of each mass, earth frame [l0, sqrt(g l0)]."""
        d = self.d
        out = np.zeros((self.n, 6))
        out[:, 0] = d.qpos[self.qx] + self.ref[:, 0]
        out[:, 2] = d.qpos[self.qz] + self.ref[:, 2]
        out[:, 3] = d.qvel[self.vx]
        out[:, 5] = d.qvel[self.vz]
        return out

    def sway(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(y, y' relative to the deck under each walker (:meth:`under`), and y' absolute) of
        each mass [l0, sqrt(g l0)]."""
        x, xd = self.under()
        d = self.d
        pos = d.qpos[self.qx] + self.ref[:, 0]
        vel = d.qvel[self.vx].copy()
        return pos - x - self.line, vel - xd, vel

    def leg_lengths(self) -> np.ndarray:
        """(N,) leg tendon lengths now [l0] (needs a prior mj_forward or step)."""
        return self.d.ten_length[self.leg_tendon].copy()

    def energy(self) -> float:
        """Mechanical energy of deck and walkers now [m_h g l0]: each mode's kinetic and spring
        energy, a span's feet's kinetic energy, the masses' kinetic and gravitational energy
        (height above the deck) of the walkers on the deck."""
        q = self.modes()
        fv = self.d.qvel[self.foot_dof] if self.span is not None else np.zeros(0)
        return float(0.5 * (self.mode_mass * q[:, 1]**2 + self.mode_stiffness * q[:, 0]**2).sum()
                     + 0.5 * (self.foot_mass[:fv.size] * fv * fv).sum()
                     + self.walker_energy()[self.active].sum())

    def walker_energy(self) -> np.ndarray:
        """(N,) each mass's kinetic and gravitational energy now [m_h g l0] (a parked
        walker's counts for nothing in :meth:`energy`)."""
        b = self.bodies()
        return self.body_mass * (0.5 * (b[:, 3]**2 + b[:, 5]**2) + self.gravity * b[:, 2])

    def deck_force(self) -> float:
        """The walkers' total lateral force on the deck now, ``-sum_i m_i x_i''`` [m_h g]: the
        legs' lateral components, the only lateral forces on the masses (needs a prior
        ``mj_forward``)."""
        on = self.active
        return float(-(self.body_mass[on] * self.d.qacc[self.vx[on]]).sum())

    def mode_forces(self) -> np.ndarray:
        """(K,) the generalised force of the constraints on each mode now (the legs' on the
        bridge's deck; a span's feet's ties) [m_h g]: what the walkers do to the modes (needs
        a prior ``mj_forward``)."""
        return self.d.qfrc_constraint[self.mode_dof].copy()

    def mode_accelerations(self) -> np.ndarray:
        """(K,) qddot_k now (needs a prior ``mj_forward``)."""
        return self.d.qacc[self.mode_dof].copy()

    def deck_acceleration(self) -> float:
        """X'' now [g], as the walkers feel it (needs a prior ``mj_forward``; 0 on ground; on a
        treadmill its heavy oscillator's, the prescribed one to ~1e-7 of it; a span: mode
        1's)."""
        if self.surface.dof < 0:
            return 0.0
        return float(self.d.qacc[self.surface.dof])

    # ------------------------------------------------------------------ stepping
    def prepare(self) -> None:
        """Start a step here: the legs' targets corrected for the velocity bias now
        (:mod:`mjbridge.mujoco.constraint`) and ``mj_forward`` (accelerations at the step
        start, what :meth:`advance` integrates from)."""
        m, d = self.m, self.d
        if self.n:
            c = self.bias(d)
            mid = c if self.bias_prev is None else 1.5 * c - 0.5 * self.bias_prev
            self.bias_prev = c
            m.eq_data[self.leg_eq, 0] = self.held - self.bias_scale * mid
        mujoco.mj_forward(m, d)

    def advance(self, t1: float) -> None:
        """One RK4 step from ``d.time`` to ``t1`` from the state :meth:`prepare` evaluated
        (``mj_forward`` then ``mj_RungeKutta``: what ``mj_step`` does, without evaluating the
        step start twice)."""
        m, d = self.m, self.d
        m.opt.timestep = t1 - d.time
        mujoco.mj_RungeKutta(m, d, 4)
        d.time = t1
        self.surface.enforce(d)
        self.hold()

    def step_to(self, t1: float) -> None:
        """:meth:`prepare` and :meth:`advance` to ``t1``."""
        self.prepare()
        self.advance(t1)

    def checkpoint(self) -> dict[str, np.ndarray]:
        """The crowd's state between two steps of :func:`integrate` (after its last
        ``mj_forward``): MuJoCo's integration state, the accelerations (to check the
        restore), the model arrays a run writes, the feet, who is on the deck, the last
        velocity bias and a span's tie coefficients."""
        m, d = self.m, self.d
        state = np.empty(mujoco.mj_stateSize(m, INTEGRATION))
        mujoco.mj_getState(m, d, state, INTEGRATION)
        out = {"mj_state": state, "mj_timestep": np.array(float(m.opt.timestep)),
               "mj_qacc": d.qacc.copy(), "crowd_foot": self.foot, "crowd_active": self.active,
               "crowd_bias_set": np.array(self.bias_prev is not None),
               "crowd_bias_prev": (np.zeros(self.n) if self.bias_prev is None
                                   else self.bias_prev)}
        out.update({f"mj_{a}": getattr(m, a) for a in _MODEL_ARRAYS})
        if self.span is not None:
            out["span_coef"] = self.span.coef
        return out

    def restore(self, loaded) -> None:
        """Continue from :meth:`checkpoint`'s arrays (each checked against this crowd's):
        MuJoCo's data then as it was, ``mj_forward`` run and checked to give the saved
        accelerations bit for bit (what the next RK4 step starts from)."""
        m, d = self.m, self.d
        for a in _MODEL_ARRAYS:
            cur = getattr(m, a)
            cur[...] = loaded.array(f"mj_{a}", cur.shape, cur.dtype)
        m.opt.timestep = float(loaded.array("mj_timestep", ()))
        state = loaded.array("mj_state", (mujoco.mj_stateSize(m, INTEGRATION),), infinite=True)
        mujoco.mj_setState(m, d, state, INTEGRATION)
        self.foot[...] = loaded.array("crowd_foot", self.foot.shape)
        self.active[...] = loaded.array("crowd_active", self.active.shape, bool)
        bias = loaded.array("crowd_bias_prev", (self.n,)).copy()
        self.bias_prev = bias if bool(loaded.array("crowd_bias_set", (), bool)) else None
        if self.span is not None:
            self.span.coef[...] = loaded.array("span_coef", self.span.coef.shape)
        mujoco.mj_forward(m, d)
        if not np.array_equal(d.qacc, loaded.array("mj_qacc", (m.nv,))):
            raise checkpoint.CheckpointError(f"{loaded.path}: damaged checkpoint (its "
                                             "accelerations do not recur from its state)")

    def relocate(self, idx: np.ndarray, u: np.ndarray) -> np.ndarray | None:
        """Footfall of walkers ``idx``: feet to ``u`` (surface frame), each mass keeping its
        lateral position and velocity and put on its new leg's circle.

        Returns:
            (len(idx),) the work done on each walker [m_h g l0], or None (nothing changed) when
            a new foot is a leg length or more from its mass.
        """
        m, d = self.m, self.d
        y, yd, _ = self.sway()
        s = y[idx] - u
        length = self.steady_length(idx, s)
        if np.any(np.abs(s) >= length):
            return None
        z_old = d.qpos[self.qz[idx]] + self.ref[idx, 2]
        zd_old = d.qvel[self.vz[idx]].copy()
        z = np.sqrt(length**2 - s**2)
        zd = -s * yd[idx] / z
        d.qpos[self.qz[idx]] = z - self.ref[idx, 2]
        d.qvel[self.vz[idx]] = zd
        self._set_feet(idx, u)
        self.bias_prev = None  # the velocities jumped: no extrapolation across
        mujoco.mj_forward(m, d)
        return self.body_mass[idx] * (self.gravity * (z - z_old) + 0.5 * (zd**2 - zd_old**2))


@dataclass(frozen=True)
class Slots:
    """Where a lateral model's walker state row keeps what MuJoCo integrates.

    Attributes:
        y, yd: the lateral position and velocity relative to the deck [l0, sqrt(g l0)]
            (written from MuJoCo's state before every event);
        u: the stance foot, surface frame [l0] (read after every event: the new foot).
    """

    y: int
    yd: int
    u: int


@dataclass
class MujocoRun:
    """:func:`integrate`'s output: the common :class:`~mjbridge.lateral.DeckRun` plus what
    only the nonlinear pendulum has.

    Attributes:
        run: the samples, footsteps and final state in the lateral models' layout.
        height, height_rate: (S, N) each mass's height and vertical velocity [l0, sqrt(g l0)].
        leg_error: largest |leg length - L_i| at any step end [l0].
        leg_deviation: largest |leg length - its steady length| (L_i less the soft leg's
            sag, :meth:`LateralCrowd.steady_length`) at any step end [l0]: what the soft
            constraint's work depends on (each stance it does at most ``m g`` times twice this).
        relocation_work: (N,) the footfall relocations' work on each walker [m_h g l0].
        arrival_work: (N,) each walker's energy when it stepped onto the deck less its energy
            when it stepped off [m_h g l0] (what arrivals and departures bring to the account
            of :meth:`LateralCrowd.energy`, which counts the walkers on the deck).
        carry_work: the change of the feet's kinetic energy where moving walkers' ties
            follow their places along a span (:meth:`LateralCrowd.carry`) [m_h g l0] (0
            elsewhere).
        energy: (S,) mechanical energy of deck and walkers (:meth:`LateralCrowd.energy`);
            final_energy: at ``run.end_time``.
        modal_energy: (S,) the modes' energy ``sum_k (M_k qdot_k^2 + K_k q_k^2) / 2``.
        counts: MuJoCo steps, footfalls.

    A fall (the model's event kernel returns NaN, or a new foot lies beyond the soft leg's
    length) ends the run there for P groups (``run.fell``) and takes an individual walker off
    the deck (``run.fall_times``), as on the analytic integrator.
    """

    run: object
    height: np.ndarray
    height_rate: np.ndarray
    leg_error: float
    leg_deviation: float
    relocation_work: np.ndarray
    arrival_work: np.ndarray
    carry_work: float
    energy: np.ndarray
    final_energy: float
    modal_energy: np.ndarray
    counts: dict


def integrate(crowd: LateralCrowd, event, slots: Slots, states: np.ndarray, params: np.ndarray,
              next_events: np.ndarray, duration: float, timestep: float,
              sample_interval: float, max_events_per_walker: float, *,
              arrive: np.ndarray | None = None, depart: np.ndarray | None = None,
              frozen: np.ndarray | None = None, leave_on_fall: bool = False,
              depart_column: int = -1, unplaced: np.ndarray | None = None,
              session: checkpoint.Session | None = None) -> MujocoRun:
    """Run the loaded ``crowd`` from t = 0 to ``duration``, footfalls by the model's ``event``.

    The controller layer around MuJoCo, on the analytic integrator's schedule
    (:func:`mjbridge.analytic.deck.integrate`): fixed steps on the grid ``k h``, cut at every
    walker's next event time and where a walker steps on or off the deck; at an event the
    walker's state row gets MuJoCo's y, y' (relative to the deck under it), the model's own
    compiled ``event(w, p, deck, rec)`` (the same kernel as the analytic engine's: one
    placement and timing law; ``deck`` the deck at the walker's place) changes the row and
    returns the next event time, and the new foot ``w[u]`` becomes the stance foot
    (:meth:`LateralCrowd.relocate`). Samples every ``sample_interval`` (whole timesteps), after
    the events at that time. Moving walkers' ties on a span follow their places at each
    step's midpoint (:meth:`LateralCrowd.carry`).

    A walker off the deck (before ``arrive``, from ``depart``) is parked in MuJoCo
    (:meth:`LateralCrowd.park`); its row follows the linear pendulum on still ground,
    ``y'' = omega^2 (y - u)``, in closed form between its events (what the analytic integrator
    integrates for it: off the deck, or off a span where phi = 0, it feels no deck), its
    footfalls by the same kernel, so it steps onto the deck at its arrival in the state the
    analytic engine gives it (its y, y', u then count from the deck:
    :meth:`LateralCrowd.activate`; a walker whose mass is then a leg length or more from its
    foot cannot step on: it falls there). At its departure it is parked again, its row walking on
    on still ground as the analytic engine's. A ``frozen`` walker's row (a span's crosser:
    hof's freeze) holds still off the deck instead, as the analytic engine's: it is its
    state at arrival, and its kernel schedules no footfall off the deck.

    Energy terms, as the analytic integrator's: ``D = int sum_k B_k qdot_k^2 dt`` by the
    end-corrected trapezoid rule per step (``h (f0 + f1) / 2 + h^2 (f0' - f1') / 12``,
    f' = 2 B qdot qddot from each step end's accelerations: O(h^5) per step) and ``W = int
    sum_k Q_k qdot_k dt`` (Q_k the constraints' generalised force on mode k: the walkers') by
    the trapezoid rule (Q's rate is not known: O(h^3) per step).

    Args:
        crowd: the compiled walkers, loaded at t = 0 (:meth:`LateralCrowd.load`).
        event: the model's event kernel.
        slots: where the state row keeps y, y', u.
        states: (N, W) initial walker state rows (their y, y', u as loaded); params: (N, Q).
        next_events: (N,) first event times.
        duration, timestep, sample_interval: as the scenario's ``run``.
        max_events_per_walker: bound on footfalls per walker (sizes the table).
        arrive, depart: (N,) when each walker steps onto the deck and off it (default 0 and
            inf: on it throughout); the loaded state's active walkers must be those on it at 0.
        frozen: (N,) walkers whose rows the model holds still off the deck (its state row at
            its arrival already, its kernel's next event then; a span's crossers), default
            none.
        leave_on_fall, depart_column: as :func:`mjbridge.analytic.deck.integrate`'s: an
            individual walker who falls is parked for good (its energy leaves the account
            as a departure's) and the run goes on, its departure passing on
            (``depart_column`` of the rows, -1: not); P groups: the first fall ends the run.
        unplaced: the walkers the load could not put on their legs (what
            :meth:`LateralCrowd.load` returned): they fall at t = 0.
        session: the scenario's checkpoints (:mod:`mjbridge.checkpoint`, kind
            :data:`CHECKPOINT_KIND`): the run resumes from one and pauses at every grid step's
            start (every local of the loop is then an array saved, or rebuilt from MuJoCo's
            state), where it saves them and stops on SIGINT or SIGTERM.
    """
    w = np.ascontiguousarray(states, dtype=np.float64).copy()
    p = np.array(params, dtype=np.float64, order="C")  # a copy: departures may pass on
    t_next = np.asarray(next_events, dtype=np.float64).copy()
    n, nw = w.shape
    arrive = np.zeros(n) if arrive is None else np.asarray(arrive, dtype=float)
    depart = (np.full(n, math.inf) if depart is None
              else np.array(depart, dtype=float))  # a copy: departures may pass on
    frozen = np.zeros(n, dtype=bool) if frozen is None else np.asarray(frozen, dtype=bool)
    h = float(timestep)
    stride = max(1, int(round(sample_interval / h)))
    n_steps = int(round(duration / h))
    n_samples = n_steps // stride + 1
    nm = crowd.mode_dof.size
    cap = int(math.ceil(max_events_per_walker)) * n + 1
    check_memory(8.0 * (n_samples * (8 + 2 * nm + n * (nw + 2)) + 4 * cap),
                 "the run", f"{n} walkers, run.duration = {duration:g}, "
                 f"run.sample_interval = {sample_interval:g}: {n_samples} samples")
    ts, xs, vs = np.zeros(n_samples), np.zeros(n_samples), np.zeros(n_samples)
    fs, works, losses, energy, modal = (np.zeros(n_samples) for _ in range(5))
    qs = np.zeros((n_samples, max(nm, 1), 2))
    ws = np.zeros((n_samples, n, nw))
    zs, zds = np.zeros((n_samples, n)), np.zeros((n_samples, n))
    steps = np.zeros((cap, 3))
    relocation = np.zeros(n)
    arrival = np.zeros(n)
    carried = 0.0
    omega = np.sqrt(crowd.gravity / crowd.length)
    t_row = np.zeros(n)  # a parked walker's row holds its state at this time
    toggles = np.unique(np.concatenate([arrive, depart]))
    toggles = toggles[(toggles > 0.0) & (toggles < duration)]
    c_tog = 0
    fell = None
    fallen = np.full(n, np.nan)  # each individual walker's fall time (NaN: none)
    down = np.zeros(n, dtype=bool)
    damping = crowd.mode_damping
    deck = np.zeros(DECK_SIZE)  # (t, X, Xdot, Xddot, C, Cacc): LateralCrowd.deck_under
    rec = np.zeros(2)
    n_fs = 0
    work = loss = 0.0
    leg_error = leg_deviation = 0.0
    everyone = np.arange(n)
    mj_steps = 0
    start = time.perf_counter()

    def sync_rows(idx, t):
        """Rows ``idx`` to time t: MuJoCo's y, y' for walkers on the deck, the closed-form
        still-ground pendulum for parked ones."""
        idx = everyone[idx]
        on = crowd.active[idx]
        y, yd, _ = crowd.sway()
        w[idx[on], slots.y] = y[idx[on]]
        w[idx[on], slots.yd] = yd[idx[on]]
        if crowd.crossing:  # a moving walker's foot from the deck under it drifts
            mv = idx[on & crowd.moving[idx]]
            w[mv, slots.u] = crowd.rows_foot()[mv]
        t_row[idx[on]] = t
        off = idx[~on & ~frozen[idx] & ~down[idx]]
        if off.size:
            om = omega[off]
            dt = t - t_row[off]
            ch, sh = np.cosh(om * dt), np.sinh(om * dt)
            q, v = w[off, slots.y] - w[off, slots.u], w[off, slots.yd].copy()
            w[off, slots.y] = w[off, slots.u] + q * ch + v / om * sh
            w[off, slots.yd] = q * om * sh + v * ch
            t_row[off] = t

    def modal_energy():
        q = crowd.modes()
        return float(0.5 * (crowd.mode_mass * q[:, 1]**2
                            + crowd.mode_stiffness * q[:, 0]**2).sum())

    def sample(k, t, work, loss):
        sync_rows(slice(None), t)
        ts[k] = t
        xs[k], vs[k] = crowd.deck()
        qs[k, :nm] = crowd.modes()
        fs[k] = crowd.deck_force()
        works[k], losses[k] = work, loss
        ws[k] = w
        body = crowd.bodies()
        zs[k], zds[k] = body[:, 2], body[:, 5]
        energy[k] = crowd.energy()
        modal[k] = modal_energy()

    def fall(idx, t):
        """Individual walkers ``idx`` fell at t: parked for good, their energy out of the
        account (as at a departure), their departures passed on."""
        idx = np.asarray(idx, dtype=np.int64)
        on = idx[crowd.active[idx]]
        if on.size:
            arrival[on] -= crowd.walker_energy()[on]
            crowd.park(on)
        for i in idx.tolist():
            fallen[i] = t
            down[i] = True
            t_next[i] = math.inf
            if depart_column >= 0:
                pass_departure(p, t_next, fallen, depart_column, i, t)
        if depart_column >= 0:
            depart[:] = p[:, depart_column]

    def ends():  # (qdot, qddot, Q) of the modes at the state now (after mj_forward)
        return crowd.modes()[:, 1], crowd.mode_accelerations(), crowd.mode_forces()

    # The loop's state at a pause point (the start of grid step j): arrays written in place,
    # and its scalars (the ints and the floats).
    arrays = {"rows": w, "params": p, "t_next": t_next, "depart": depart, "t_row": t_row,
              "fallen": fallen, "down": down, "relocation": relocation, "arrival": arrival}
    samples = {"ts": ts, "xs": xs, "vs": vs, "fs": fs, "works": works, "losses": losses,
               "energy": energy, "modal": modal, "qs": qs, "ws": ws, "zs": zs, "zds": zds}

    def saved(j, s, n_fs, c_tog, mj_steps, pending, t, work, loss, leg_error, leg_deviation,
              carried):
        return {**arrays, **crowd.checkpoint(), **{k: v[:s] for k, v in samples.items()},
                "steps": steps[:n_fs],
                "loop_ints": np.array([j, s, n_fs, c_tog, mj_steps, pending is not None],
                                      dtype=np.int64),
                "loop_floats": np.array([t, work, loss, leg_error, leg_deviation, carried])}

    j0 = 0
    wall0 = 0.0
    if session is not None and session.resume is not None:
        loaded = session.loaded(CHECKPOINT_KIND)
        for name, cur in arrays.items():  # departures and event times may be infinite
            cur[...] = loaded.array(name, cur.shape, cur.dtype, infinite=True)
        ints = loaded.array("loop_ints", (6,), np.int64).tolist()
        j0, s, n_fs, c_tog, mj_steps, pend = ints
        t, work, loss, leg_error, leg_deviation, carried = loaded.array(
            "loop_floats", (6,)).tolist()
        if not (0 < j0 <= n_steps and 0 < s <= n_samples and 0 <= n_fs <= cap
                and 0 <= c_tog <= toggles.size and t == loaded.t):
            raise checkpoint.CheckpointError(f"{loaded.path}: damaged checkpoint (counters)")
        for name, cur in samples.items():
            cur[:s] = loaded.array(name, (s, *cur.shape[1:]), cur.dtype)
        steps[:n_fs] = loaded.array("steps", (n_fs, 3))
        crowd.restore(loaded)
        v0, a0, f0 = ends()  # (the last mj_forward's, as when it paused)
        pending = True if pend else None
        wall0 = loaded.wall_seconds
    else:
        crowd.prepare()
        v0, a0, f0 = ends()
        t = 0.0
        s = 0
        if unplaced is not None and len(unplaced):  # no leg reaches them: they fall at the start
            if leave_on_fall:
                fall(unplaced, t)
            else:
                fell = int(unplaced[0])
        pending = None  # the last step's end state (v1, a1, f1) holds for the next step's start
    saving = session is not None and session.path is not None
    with runcontrol.deferred() if saving else contextlib.nullcontext() as held:
        for j in range(j0, n_steps + 1):
            if held is not None and j > j0:
                session.pause_point(held, CHECKPOINT_KIND, t, wall0 + time.perf_counter() - start,
                                    partial(saved, j, s, n_fs, c_tog, mj_steps, pending, t, work,
                                            loss, leg_error, leg_deviation, carried))
            if j % stride == 0 and s < n_samples:
                sample(s, t, work, loss)
                s += 1
            if j == n_steps or fell is not None:  # (a fall at the start: its one sample)
                break
            t_grid = (j + 1) * h
            while True:
                te = min(t_grid, float(t_next.min())) if n else t_grid
                while c_tog < toggles.size and toggles[c_tog] <= t:
                    c_tog += 1
                if c_tog < toggles.size:
                    te = min(te, float(toggles[c_tog]))
                if te > t:
                    if crowd.crossing:  # moving walkers' ties to their places at the midpoint
                        carried += crowd.carry(0.5 * (t + te))
                        pending = None
                    if pending is None:
                        crowd.prepare()
                        v0, a0, f0 = ends()
                    crowd.advance(te)
                    mj_steps += 1
                    hs, t = te - t, te
                    mujoco.mj_forward(crowd.m, crowd.d)  # the step's end, under its own targets
                    v1, a1, f1 = ends()
                    loss += float((hs * damping * (0.5 * (v0 * v0 + v1 * v1)
                                                   + hs * (v0 * a0 - v1 * a1) / 6.0)).sum())
                    work += float((0.5 * hs * (f0 * v0 + f1 * v1)).sum())
                    crowd.prepare()  # the next step's start (or the events' state)
                    v0, a0, f0 = ends()
                    pending = True
                    on = crowd.active
                    if on.any():
                        ell = crowd.leg_lengths()[on]
                        leg_error = max(leg_error, float(np.abs(ell - crowd.length[on]).max()))
                        steady = crowd.steady_length(everyone, crowd.lean())[on]
                        leg_deviation = max(leg_deviation, float(np.abs(ell - steady).max()))
                due = np.flatnonzero(t_next <= t)
                came = np.flatnonzero(~crowd.active & ~down & (arrive <= t) & (t < depart))
                left = np.flatnonzero(crowd.active & (t >= depart))
                if due.size or came.size or left.size:
                    sync_rows(np.union1d(np.union1d(due, came), left), t)
                    stepped = []
                    toppled = []
                    for i in due.tolist():
                        deck[0] = t
                        crowd.deck_under(i, t, deck)
                        rec[:] = 0.0
                        t_next[i] = event(w[i], p[i], deck, rec)
                        if math.isnan(t_next[i]):  # the model's fall (its foot out of reach)
                            if leave_on_fall:
                                toppled.append(i)
                            else:
                                fell = i if fell is None else fell
                        elif not t_next[i] > t:
                            raise RuntimeError("a walker's event kernel scheduled its next "
                                               "event at or before the present one")
                        if rec[1] != 0.0:
                            if n_fs >= cap:
                                raise RuntimeError(f"footstep table full ({cap} rows)")
                            steps[n_fs] = (t, i, rec[0])
                            n_fs += 1
                            if crowd.active[i] and t < depart[i] and i not in toppled:
                                stepped.append(i)
                    if fell is not None:
                        break
                    if toppled:
                        fall(toppled, t)
                        left = left[~down[left]]
                        came = came[~down[came]]
                        pending = None
                    if left.size:  # parked again; its row walks on on still ground
                        arrival[left] -= crowd.walker_energy()[left]
                        crowd.park(left)
                        pending = None
                    if came.size:
                        far = crowd.activate(came, w[came, slots.y], w[came, slots.yd],
                                             w[came, slots.u])
                        came = came[crowd.active[came]]
                        arrival[came] += crowd.walker_energy()[came]
                        pending = None
                        if far.size:  # no leg reaches its mass: it falls as it steps on
                            if not leave_on_fall:
                                fell = int(far[0])
                                break
                            fall(far, t)
                    moved = np.array(stepped, dtype=np.int64)
                    if moved.size:
                        done = crowd.relocate(moved, w[moved, slots.u])
                        if done is None:  # a new foot beyond the (soft) leg's length: a fall too
                            y, _, _ = crowd.sway()
                            far = np.abs(y[moved] - w[moved, slots.u]) >= crowd.steady_length(
                                moved, y[moved] - w[moved, slots.u])
                            if not leave_on_fall:
                                fell = int(moved[np.flatnonzero(far)[0]])
                                break
                            fall(moved[far], t)
                            moved = moved[~far]
                            done = (crowd.relocate(moved, w[moved, slots.u]) if moved.size
                                    else np.zeros(0))
                        relocation[moved] += done
                        pending = None  # the accelerations jumped: the next step starts afresh
                if t >= t_grid:
                    break
            if fell is not None:  # the run stops at the fall (as the analytic integrator's)
                break
            t = t_grid
    wall = wall0 + time.perf_counter() - start
    sync_rows(slice(None), t)
    x_end, v_end = crowd.deck()
    final_energy = crowd.energy()
    span = crowd.span is not None
    run = DeckRun(t=ts[:s], x=xs[:s], v=vs[:s], force=fs[:s], work=works[:s], loss=losses[:s],
                  states=ws[:s], footsteps=steps[:n_fs], end_time=float(t), final_x=x_end,
                  final_v=v_end, final_work=work, final_loss=loss, final_states=w,
                  next_events=t_next, wall_seconds=wall, fell=fell,
                  fall_times=fallen if leave_on_fall else None, params=p,
                  modes=qs[:s, :nm].copy() if span else None,
                  final_modes=crowd.modes() if span else None,
                  positions=crowd.positions.copy() if span else None)
    return MujocoRun(run=run, height=zs[:s], height_rate=zds[:s], leg_error=leg_error,
                     leg_deviation=leg_deviation, relocation_work=relocation,
                     arrival_work=arrival, carry_work=carried, energy=energy[:s],
                     final_energy=final_energy, modal_energy=modal[:s],
                     counts={"mj_steps": mj_steps, "footfalls": n_fs})


def simulate(model, scenario: Scenario, *, progress: bool = False):
    """Run ``scenario``'s ``hof`` / ``hof-timing`` crowd (``model``, a
    :class:`~mjbridge.walkers.hof.Hof`) on the MuJoCo engine.

    The walkers, their parameter and state rows, first footfalls and footfall kernel are the
    model's own (the analytic engine's: the same seeded draws, the same laws); MuJoCo replaces
    the linearised pendulum by the exact one. The Result is the lateral models' layout
    (:func:`mjbridge.lateral.assemble`) with each mass's actual height and vertical
    velocity; ``stats`` adds MuJoCo's counts, the largest leg-length error and the energy
    account (``energy_start``, ``energy_end``, ``relocation_work``, ``arrival_work``,
    ``carry_work``, ``deck_damping_loss``; the modes' own: ``modal_energy_start``,
    ``modal_energy_end``, ``deck_work``). On a span the walkers are where the analytic engine
    puts them (:func:`mjbridge.lateral.span_walkers`: fixed places, or crossing from
    y = 0 at their arrival to y = L), each foot on its own body tied to the modes
    (:mod:`mjbridge.mujoco.span`). ``progress`` is accepted for the runner interface (no bar).
    """
    _hof = model  # the rows' layout and kernels (class attributes of Hof)
    if scenario.run.body != "point-mass":
        raise ScenarioError(f"run.body {scenario.run.body!r} is a body of the biped; the "
                            f"{model.name} walkers are point masses on their pendulum legs "
                            "(run.body = 'point-mass')")
    check_run(scenario)
    crowd, n = model._crowd(scenario)
    on_span = scenario.surface.kind == "span"
    scheduled = scenario.walkers.enabled
    surface = _deck.surface_vector(scenario)
    positions = None
    if on_span:  # where each walker is along the span, when it steps on and off (deck.py's)
        arrive = (scenario.walkers.arrival_times(scenario.run.duration,
                                                 scenario.crowd.pedestrians)
                  if scheduled else None)
        where = _deck.span_walkers(scenario, n, arrive)
        positions, arrive, depart = where.positions, where.arrive, where.depart
        # crossers from y = 0 to L only, in their still-ground orbit's state at arrival (the
        # analytic engine's rows: hof's freeze)
        window = (arrive, depart) if where.crossing else ()
        rows, states, first = model._rows(scenario, crowd, *window, freeze=bool(window))
    else:
        arrive, depart = _deck.schedule(scenario) if scheduled else (np.zeros(n),
                                                                    np.full(n, math.inf))
        rows, states, first = model._rows(scenario, crowd,
                                          *((arrive, depart) if scheduled else ()))
    if scheduled:  # individual walkers, in turn across the lanes (_deck.assemble's lines)
        line = lane_lines(n, scenario.crowd.lane_spacing)
    else:
        line = _deck.lanes(n, scenario.crowd.lane_spacing)
    length = 1.0 / rows[:, _hof.P_OMEGA] ** 2  # g = 1: L = g / omega^2
    mc = LateralCrowd(scenario, rows[:, _hof.P_MASS], length, line, positions)
    # the deck's start (ground: none; a prescribed surface starts on its own motion, load)
    start = (_deck.initial_deck(scenario, surface).reshape(-1, 2)
             if scenario.surface.kind in ("bridge", "span") else np.zeros((1, 2)))
    unplaced = mc.load(0.0, start, states[:, _hof.W_Y], states[:, _hof.W_YDOT],
                       states[:, _hof.W_U], (arrive <= 0.0) & (depart > 0.0))
    out = integrate(mc, _hof.KERNELS.event, Slots(_hof.W_Y, _hof.W_YDOT, _hof.W_U),
                    states, rows, first, scenario.run.duration, scenario.run.timestep,
                    scenario.run.sample_interval,
                    model._max_steps(scenario.walker.params, scenario.run.duration),
                    arrive=arrive, depart=depart, frozen=rows[:, _hof.P_FREEZE] != 0.0,
                    leave_on_fall=scheduled,
                    depart_column=-1 if on_span else _hof.P_DEPART, unplaced=unplaced,
                    session=checkpoint.session_for(scenario))
    run = out.run
    s = run.states
    p = scenario.walker.params
    stats = dict(out.counts, walker_model=model.name, timestep=scenario.run.timestep,
                 leg_error=out.leg_error, leg_deviation=out.leg_deviation,
                 relocation_work=float(out.relocation_work.sum()),
                 arrival_work=float(out.arrival_work.sum()), carry_work=out.carry_work,
                 energy_start=float(out.energy[0]), energy_end=out.final_energy,
                 modal_energy_start=float(out.modal_energy[0]),
                 modal_energy_end=float(out.modal_energy[-1]))
    result = _deck.assemble(
        scenario, run, engine="mujoco", lateral=s[:, :, _hof.W_Y],
        lateral_velocity=s[:, :, _hof.W_YDOT], foot=s[:, :, _hof.W_U], height=length,
        speed=np.full(n, scenario.biped.speed),
        step_frequencies=np.full(n, 2.0 * p.lateral_frequency),
        masses=rows[:, _hof.P_MASS], stats=stats,
        fall_reason="foot placement beyond the pendulum length")
    result.body[:, :, 2] = out.height
    result.body[:, :, 5] = out.height_rate
    _deck.mark_schedule(scenario, result, run.params, _hof.P_ARRIVE, _hof.P_DEPART)
    return result

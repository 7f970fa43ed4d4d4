"""Body model ``legs``: telescoping leg links with mass (``models/biped_legs.xml``).

Mechanism, per biped (two legs ``a``, ``b``; one is in stance, the other swings):

* **stance leg**: its toe site is pinned to the stance foot by a site connect equality
  ``biped{j}/leg_{a,b}_pin`` (active only for the stance leg); its length is held by the builder's
  leg tendon equality (foot -> hip) at its heel-strike length. The link's slide is otherwise free,
  so the tendon carries the leg's axial load and the pin the rest of the ground reaction; the hip
  hinges are passive (no hip torque).
* **swing leg**: its three joints track a prescribed motion with stiff position + velocity
  servos (``SERVO_OMEGA``, critically damped; actuators ``biped{j}/leg_{a,b}_{joint}_{pos,vel}``).
  The prescribed toe moves from the foot it lifted off towards the next foothold along a
  smoothstep of the heel-strike guard's progress ``sigma = 1 - g / g0``
  (g = |hip - next foot|^2 - l0^2, g0 = 2 d^2 its nominal value at lift-off), with a ground
  clearance ``CLEARANCE`` at mid-swing. The next foothold is the nominal one until the
  controller plans, then the planned one blended in over ``REPLAN_BLEND`` time units by a
  smoothstep in time (servo targets and rates stay continuous at mid-stance; a jump there
  loaded the body enough to make the leg force negative). At heel strike (g = 0) the
  prescribed toe is exactly at the planned foot and the prescribed length is l0.
* **leg force** (the engine's fall test): the total normal reaction of the stance foot along the
  leg axis, tendon force plus the pin's force projected on the foot -> hip unit vector
  (:meth:`LegsRuntime.leg_force`); the pin carries the leg link's share of the ground reaction.
* **heel strike**: the swing leg becomes the stance leg: the servo's small tracking error is
  removed by placing its joints exactly on the foot (a position change of the leg link only,
  reported as ``landing_error``), its pin is activated and the old stance leg's released; the
  engine's projection then zeroes the rates of every leg tendon and every active pin.
"""

from __future__ import annotations

import math

import mujoco
import numba
import numpy as np

from mjbridge import core
from mjbridge.mujoco.assets import load_spec
from mjbridge.mujoco.bodies import (
    BodyModel,
    BodyRuntime,
    com_velocity,
    deck_under_foot,
    keep_momentum,
    pin_rows,
    pin_toe_rates,
    pinned_leg_force,
    recentre,
    register,
)
from mjbridge.mujoco.jumps import Rows

LEGS = ("a", "b")
JOINTS = ("roll", "pitch", "length")
# The leg's anthropometry is in the MJCF (Winter 2009, Table 4.1; see models/biped_legs.xml);
# read here for the parameter table only.
_LEG = load_spec("biped_legs.xml").body("leg_a")
LEG_MASS = float(_LEG.mass)  # per leg [m_h]
LEG_COM = -float(_LEG.ipos[2])  # centre of mass below the hip [l0]
LEG_GYRATION = math.sqrt(float(_LEG.inertia[0]) / LEG_MASS)  # about the leg's COM [l0]
SERVO_OMEGA = 30.0  # swing-leg servo natural frequency [1/time unit]; h omega = 0.3 at h = 0.01
CLEARANCE = 0.05  # swing-leg shortening at mid-swing, fraction of its length [1]
REPLAN_BLEND = 0.3  # time over which the swing target moves to a new plan [time units]
RATE_DELTA = 1e-4  # central-difference step for the prescribed joint rates [time units]
MATCH_ITERATIONS = 60  # loading: centre-of-mass velocity matching iterations
MATCH_TOL = 1e-13  # loading: centre-of-mass velocity tolerance [sqrt(g l0)]


def leg_angles(u: np.ndarray) -> tuple[float, float]:
    """Roll and pitch [rad] that point a leg link along the unit vector ``u`` (3,).

    The link's axis is ``R_y(roll) R_x(pitch) (0, 0, -1) = (-sin r cos p, sin p, -cos r cos p)``.
    """
    return math.atan2(-u[0], -u[2]), math.asin(max(-1.0, min(1.0, u[1])))


@numba.njit(cache=True)
def _max(a, b):
    """Python's ``max(a, b)`` (``a`` unless ``b`` is larger), so that a zero keeps its sign."""
    return b if b > a else a


@numba.njit(cache=True)
def _min(a, b):
    """Python's ``min(a, b)`` (``a`` unless ``b`` is smaller)."""
    return b if b < a else a


@numba.njit(cache=True)
def swing_target(hip0, hip1, hip2, xs, t, lift, foot, plan, armed, t_plan, step, out):
    """Prescribed roll, pitch [rad] and extension [l0] of one biped's swing leg into ``out``.

    Args:
        hip0, hip1, hip2: its hip position [l0].
        xs: the surface's lateral position under its stance foot [l0].
        t: time [time units] (the planned foot is blended in over ``REPLAN_BLEND``).
        lift, foot, plan: (2,) the foot it lifted off, its stance foot and its planned next
            foot (surface frame [l0]); armed: whether it has planned; t_plan: when.
        step: its nominal step length [l0].
        out: (3,) written.
    """
    b = 0.0
    if armed != 0:  # the plan's weight: a smoothstep over REPLAN_BLEND after planning
        s = _min(_max((t - t_plan) / REPLAN_BLEND, 0.0), 1.0)
        b = s * s * (3.0 - 2.0 * s)
    nx = foot[0] + 0.0  # the nominal next foot
    ny = foot[1] + step
    if b > 0.0:
        nx = nx + b * (plan[0] - nx)
        ny = ny + b * (plan[1] - ny)
    lx = lift[0] + xs
    nx = nx + xs
    d0, d1, d2 = hip0 - nx, hip1 - ny, hip2 - 0.0
    g = d0 * d0 + d1 * d1 + d2 * d2 - 1.0
    sigma = _min(_max(1.0 - g / (2.0 * step * step), 0.0), 1.0)
    smooth = sigma * sigma * (3.0 - 2.0 * sigma)
    v0 = lx + smooth * (nx - lx) - hip0
    v1 = lift[1] + smooth * (ny - lift[1]) - hip1
    v2 = 0.0 + smooth * (0.0 - 0.0) - hip2
    dist = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    length = dist * (1.0 - 4.0 * CLEARANCE * smooth * (1.0 - smooth))
    u0, u1, u2 = v0 / dist, v1 / dist, v2 / dist
    out[0] = math.atan2(-u0, -u2)  # leg_angles
    out[1] = math.asin(_max(-1.0, _min(1.0, u1)))
    out[2] = length - 1.0


@numba.njit(cache=True)
def _deck(j, qpos, qvel, surf_qpos, surf_dof, coef, mode_qpos, mode_dof):
    """The surface's lateral position and velocity under biped j's stance foot (as
    :func:`mjbridge.mujoco.bodies.deck_under_foot`): the surface joint's (none: 0, 0) or, on a
    span (``mode_qpos`` not empty), ``sum_k coef[j, k] (q_k, qdot_k)``."""
    if mode_qpos.shape[0] > 0:
        x = 0.0
        xd = 0.0
        for k in range(mode_qpos.shape[0]):
            x += coef[j, k] * qpos[mode_qpos[k]]
        for k in range(mode_qpos.shape[0]):
            xd += coef[j, k] * qvel[mode_dof[k]]
        return x, xd
    if surf_qpos < 0:
        return 0.0, 0.0
    return qpos[surf_qpos], qvel[surf_dof]


@numba.njit(cache=True)
def swing_motion(j, time, qpos, qvel, site_xpos, hip_site, root_dof, surf_qpos, surf_dof, coef,
                 mode_qpos, mode_dof, lift, foot, plan, armed, t_plan, gait, q, rate):
    """Biped j's prescribed swing-leg joint positions ``q`` (3,) and their rates ``rate`` (3,)
    now (central differences over ``RATE_DELTA`` along the hip's and the surface's motion).

    Args:
        j: biped; time: MjData's time.
        qpos, qvel, site_xpos: MjData arrays (kinematics computed).
        hip_site: (P,) hip sites; root_dof: (P, 3) the roots' slide dofs.
        surf_qpos, surf_dof, coef, mode_qpos, mode_dof: the surface (see :func:`_deck`).
        lift, foot: (P, 2); plan: (P, >= 2); armed, t_plan: (P,); gait: the nominal gait table.
    """
    xs, xsd = _deck(j, qpos, qvel, surf_qpos, surf_dof, coef, mode_qpos, mode_dof)
    h = site_xpos[hip_site[j]]
    v0, v1, v2 = qvel[root_dof[j, 0]], qvel[root_dof[j, 1]], qvel[root_dof[j, 2]]
    e = RATE_DELTA
    step = gait[j, core.G_STEP]
    qp = np.empty(3)
    qm = np.empty(3)
    swing_target(h[0], h[1], h[2], xs, time, lift[j], foot[j], plan[j], armed[j], t_plan[j],
                 step, q)
    swing_target(h[0] + e * v0, h[1] + e * v1, h[2] + e * v2,
                 xs + e * xsd, time + e, lift[j], foot[j], plan[j], armed[j], t_plan[j], step,
                 qp)
    swing_target(h[0] - e * v0, h[1] - e * v1, h[2] - e * v2,
                 xs - e * xsd, time - e, lift[j], foot[j], plan[j], armed[j], t_plan[j], step,
                 qm)
    for i in range(3):
        rate[i] = (qp[i] - qm[i]) / (2.0 * RATE_DELTA)


@numba.njit(cache=True)
def swing_controls(time, h, qpos, qvel, site_xpos, hip_site, root_dof, surf_qpos, surf_dof,
                   coef, mode_qpos, mode_dof, lift, foot, plan, armed, t_plan, was_armed, gait,
                   stance, act_pos, act_vel, ctrl):
    """Every biped's swing-servo controls for the step of length ``h`` from ``time`` into
    ``ctrl``: position targets half a step ahead and rates (:func:`swing_motion`); a plan first
    seen now has its time recorded in ``t_plan`` (``was_armed`` is updated).

    Args:
        stance: (P,) stance leg; act_pos, act_vel: (P, 2, 3) the servos' actuators; the rest as
            :func:`swing_motion`.
    """
    q = np.empty(3)
    rate = np.empty(3)
    half = 0.5 * h
    for j in range(stance.shape[0]):
        if armed[j] != 0 and not was_armed[j]:
            t_plan[j] = time
        was_armed[j] = armed[j] != 0
        w = 1 - stance[j]
        swing_motion(j, time, qpos, qvel, site_xpos, hip_site, root_dof, surf_qpos, surf_dof,
                     coef, mode_qpos, mode_dof, lift, foot, plan, armed, t_plan, gait, q, rate)
        for i in range(3):
            ctrl[act_pos[j, w, i]] = q[i] + half * rate[i]
            ctrl[act_vel[j, w, i]] = rate[i]


_NO_COEF = np.zeros((0, 0))  # the swing kernels' span arguments off a span
_NO_MODES = np.zeros(0, dtype=np.int64)


class LegsRuntime(BodyRuntime):
    """Hooks of the ``legs`` model (see the module docstring)."""

    # its state between steps (checkpoints; the servo gains it switches are model arrays)
    CHECKPOINTED = ("stance", "lift_foot", "t_plan", "was_armed", "landing_error")

    @classmethod
    def add_to_spec(cls, spec, pre, mass, solref, solimp):
        for k, leg in enumerate(LEGS):
            spec.add_equality(name=f"{pre}leg_{leg}_pin", type=mujoco.mjtEq.mjEQ_CONNECT,
                              objtype=mujoco.mjtObj.mjOBJ_SITE, name1=f"{pre}leg_{leg}_toe",
                              name2=f"{pre}foot", solref=solref, solimp=solimp, active=k == 0)
            for joint in JOINTS:  # gains are set per stance by the runtime (set_stance)
                name = f"{pre}leg_{leg}_{joint}"
                spec.add_actuator(name=f"{name}_pos", target=name,
                                  trntype=mujoco.mjtTrn.mjTRN_JOINT,
                                  gaintype=mujoco.mjtGain.mjGAIN_FIXED,
                                  biastype=mujoco.mjtBias.mjBIAS_AFFINE)
                spec.add_actuator(name=f"{name}_vel", target=name,
                                  trntype=mujoco.mjtTrn.mjTRN_JOINT,
                                  gaintype=mujoco.mjtGain.mjGAIN_FIXED,
                                  biastype=mujoco.mjtBias.mjBIAS_NONE)

    def __init__(self, crowd):
        super().__init__(crowd)
        m, p = crowd.m, crowd.p
        o = mujoco.mjtObj

        def ident(obj, name):
            return int(mujoco.mj_name2id(m, obj, name))

        pre = [f"biped{j}/" for j in range(p)]
        jid = np.array([[[ident(o.mjOBJ_JOINT, f"{pre[j]}leg_{leg}_{q}") for q in JOINTS]
                         for leg in LEGS] for j in range(p)])
        self.qadr = m.jnt_qposadr[jid]  # (P, 2, 3)
        self.dadr = m.jnt_dofadr[jid]
        self.act_pos = np.array([[[ident(o.mjOBJ_ACTUATOR, f"{pre[j]}leg_{leg}_{q}_pos")
                                   for q in JOINTS] for leg in LEGS] for j in range(p)])
        self.act_vel = np.array([[[ident(o.mjOBJ_ACTUATOR, f"{pre[j]}leg_{leg}_{q}_vel")
                                   for q in JOINTS] for leg in LEGS] for j in range(p)])
        self.pin = np.array([[ident(o.mjOBJ_EQUALITY, f"{pre[j]}leg_{leg}_pin") for leg in LEGS]
                             for j in range(p)])
        self.toe = np.array([[ident(o.mjOBJ_SITE, f"{pre[j]}leg_{leg}_toe") for leg in LEGS]
                             for j in range(p)])
        # Servo gains from the compiled leg links (the compiled model is shared between runs
        # and its gains are switched per stance, so they are never read back from it): the
        # roll and pitch hinges see the link's inertia about the hip (parallel axes), the
        # slide its mass.
        body = m.jnt_bodyid[jid[:, :, 0]]  # (P, 2) leg bodies
        leg_mass = m.body_mass[body]
        about_hip = m.body_inertia[body, 0] + leg_mass * m.body_ipos[body, 2] ** 2
        inert = np.stack([about_hip, about_hip, leg_mass], axis=-1)  # (P, 2, 3)
        kp, kv = inert * SERVO_OMEGA**2, 2.0 * inert * SERVO_OMEGA
        self.gain_pos = kp
        self.bias_pos = np.stack([np.zeros_like(kp), -kp, -kv], axis=-1)
        self.gain_vel = kv
        # On a span the pins weigh as on a deck body (the builder gives each foot body the
        # deck's inverse weight: mjbridge.mujoco.build._feet_weigh_as_the_deck).
        self.stance = np.zeros(p, dtype=np.int64)
        self.lift_foot = np.zeros((p, 2))  # foot the swing leg lifted off, surface frame [l0]
        self.t_plan = np.zeros(p)  # when each biped's next foot was planned [time units]
        self.was_armed = np.zeros(p, dtype=bool)
        self.landing_error = 0.0  # largest servo error removed at a landing [l0]

    # ------------------------------------------------------------------ configuration
    def set_stance(self, j: int, k: int) -> None:
        """Make leg ``k`` of biped ``j`` the stance leg (pin on, servo off; the other swings)."""
        m, d = self.crowd.m, self.crowd.d
        self.stance[j] = k
        for leg in range(2):
            on = leg != k
            m.actuator_gainprm[self.act_pos[j, leg], 0] = self.gain_pos[j, leg] * on
            m.actuator_biasprm[self.act_pos[j, leg], :3] = self.bias_pos[j, leg] * on
            m.actuator_gainprm[self.act_vel[j, leg], 0] = self.gain_vel[j, leg] * on
            d.eq_active[self.pin[j, leg]] = not on

    def _surface(self, j: int) -> tuple[float, float]:
        """The deck's lateral displacement and velocity under biped ``j``'s stance foot."""
        return deck_under_foot(self.crowd, j)

    def _foot(self, j: int) -> np.ndarray:
        """(3,) biped ``j``'s stance foot, earth frame (its site; kinematics computed)."""
        return self.crowd.d.site_xpos[self.crowd.cmj.foot_site[j]].copy()

    def _hip(self, j: int) -> tuple[np.ndarray, np.ndarray]:
        c, d = self.crowd.cmj, self.crowd.d
        return d.site_xpos[c.hip_site[j]].copy(), d.qvel[c.root_dof[j]].copy()

    def _nominal_foot(self, j: int) -> np.ndarray:
        cr = self.crowd
        return cr.foot[j] + (0.0, float(cr.gait[j, core.G_STEP]))

    def _surface_args(self) -> tuple:
        """The surface's arguments of the swing kernels (:func:`_deck`)."""
        cr = self.crowd
        s = cr.cmj.surface
        if cr.deck is None:
            return s.qpos, s.dof, _NO_COEF, _NO_MODES, _NO_MODES
        return s.qpos, s.dof, cr.deck.coef, cr.deck.mode_qpos, cr.deck.mode_dof

    def swing_target(self, j: int, hip: np.ndarray, xs: float, t: float) -> np.ndarray:
        """(3,) prescribed roll, pitch [rad] and extension [l0] of biped ``j``'s swing leg
        (:func:`swing_target`).

        Args:
            j: biped.
            hip: (3,) hip position [l0].
            xs: surface position [l0].
            t: time [time units] (the planned foot is blended in over ``REPLAN_BLEND``).
        """
        cr = self.crowd
        out = np.empty(3)
        swing_target(float(hip[0]), float(hip[1]), float(hip[2]), float(xs), float(t),
                     self.lift_foot[j], cr.foot[j], cr.plan[j], int(cr.armed[j]),
                     float(self.t_plan[j]), float(cr.gait[j, core.G_STEP]), out)
        return out

    def place_on(self, j: int, k: int, point: np.ndarray) -> float:
        """Put leg ``k``'s toe exactly on ``point`` (3,) by its joints; returns the move [l0]."""
        m, d = self.crowd.m, self.crowd.d
        mujoco.mj_kinematics(m, d)
        before = d.site_xpos[self.toe[j, k]].copy()
        hip, _ = self._hip(j)
        v = point - hip
        dist = float(np.linalg.norm(v))
        roll, pitch = leg_angles(v / dist)
        d.qpos[self.qadr[j, k]] = (roll, pitch, dist - 1.0)
        return float(np.linalg.norm(before - point))

    def _pin_velocity(self, j: int) -> None:
        """Stance-leg joint rates that keep its toe on the (moving) foot."""
        k = self.stance[j]
        pin_toe_rates(self.crowd, j, self.toe[j, k], self.dadr[j, k])

    # ------------------------------------------------------------------ hooks
    def load(self) -> None:
        cr = self.crowd
        m, d, c = cr.m, cr.d, cr.cmj
        mujoco.mj_forward(m, d)
        mujoco.mj_subtreeVel(m, d)
        com = d.subtree_com[c.root_body].copy()
        vel = d.subtree_linvel[c.root_body].copy()  # targets: the state's x, y and velocities
        self.was_armed[:] = cr.armed.astype(bool)
        self.t_plan[:] = -np.inf  # a loaded plan is already the swing target
        for j in range(cr.p):
            self.set_stance(j, 0)
            self.lift_foot[j] = cr.foot[j] - (0.0, float(cr.gait[j, core.G_STEP]))
        for _ in range(4):
            for j in range(cr.p):
                xs, _ = self._surface(j)
                foot = self._foot(j)
                hip, _ = self._hip(j)
                # the hip on the leg sphere (radius l0) around the stance foot
                rx, ry = hip[0] - foot[0], hip[1] - foot[1]
                d.qpos[c.root_qpos[j, 2]] += math.sqrt(1.0 - rx * rx - ry * ry) - hip[2]
                mujoco.mj_kinematics(m, d)
                self.place_on(j, 0, foot)
                d.qpos[self.qadr[j, 1]] = self.swing_target(j, self._hip(j)[0], xs, d.time)
                d.qvel[self.dadr[j, 1]] = 0.0
            target = com.copy()
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            target[:, 2] = d.subtree_com[c.root_body, 2]
            recentre(cr, target, vel)
            for j in range(cr.p):
                self._pin_velocity(j)
                hip = d.site_xpos[c.hip_site[j]]
                foot = self._foot(j)
                rho = hip - foot
                # zero leg-length rate: remove the hip's velocity along the leg
                dof = c.root_dof[j]
                d.qvel[dof] -= (rho @ d.qvel[dof]) / (rho @ rho) * rho
                self._pin_velocity(j)
                d.qvel[self.dadr[j, 1]] = self.swing_motion(j)[1]
        self._match_velocity(vel)
        self.before_step()

    def _match_velocity(self, vel: np.ndarray) -> None:
        """Make each centre-of-mass velocity the state's ``vel`` (P, 3) [sqrt(g l0)], as far as
        the hip's velocity tangent to the leg sphere allows, keeping the stance link pinned and
        the swing leg on its prescribed rates (a linear fixed-point iteration)."""
        cr = self.crowd
        m, d, c = cr.m, cr.d, cr.cmj
        for _ in range(MATCH_ITERATIONS):
            mujoco.mj_forward(m, d)
            mujoco.mj_subtreeVel(m, d)
            worst = 0.0
            for j in range(cr.p):
                foot = self._foot(j)
                rho = d.site_xpos[c.hip_site[j]] - foot
                err = vel[j] - d.subtree_linvel[c.root_body[j]]
                err -= (rho @ err) / (rho @ rho) * rho
                worst = max(worst, float(np.abs(err).max()))
                d.qvel[c.root_dof[j]] += err
            if worst < MATCH_TOL:
                break
            for j in range(cr.p):  # rates only: the positions computed above hold
                self._pin_velocity(j)
                d.qvel[self.dadr[j, 1 - self.stance[j]]] = self.swing_motion(j)[1]
        mujoco.mj_forward(m, d)

    def swing_motion(self, j: int) -> tuple[np.ndarray, np.ndarray]:
        """(3,) prescribed swing-leg joint positions and (3,) their rates now
        (:func:`swing_motion`)."""
        cr = self.crowd
        d = cr.d
        q, rate = np.empty(3), np.empty(3)
        swing_motion(j, float(d.time), d.qpos, d.qvel, d.site_xpos, cr.cmj.hip_site,
                     cr.cmj.root_dof, *self._surface_args(), self.lift_foot, cr.foot, cr.plan,
                     cr.armed, self.t_plan, cr.gait, q, rate)
        return q, rate

    def before_step(self) -> None:
        """Every swing servo's controls for the coming step (:func:`swing_controls`)."""
        cr = self.crowd
        d = cr.d
        swing_controls(float(d.time), float(cr.h), d.qpos, d.qvel, d.site_xpos, cr.cmj.hip_site,
                       cr.cmj.root_dof, *self._surface_args(), self.lift_foot, cr.foot, cr.plan,
                       cr.armed, self.t_plan, self.was_armed, cr.gait, self.stance, self.act_pos,
                       self.act_vel, d.ctrl)

    def heel_strike(self, group: list[int]) -> None:
        cr = self.crowd
        m, d = cr.m, cr.d
        mujoco.mj_kinematics(m, d)
        for j in group:
            old = self.stance[j]
            new = 1 - old
            foot = self._foot(j)
            before = com_velocity(cr, j)
            self.landing_error = max(self.landing_error, self.place_on(j, new, foot))
            keep_momentum(cr, j, before)  # the landing is no force
            self.lift_foot[j] = self._stance_foot_before(j)
            self.set_stance(j, new)
            cr.armed[j] = 0  # the new swing leg heads for the next, not yet planned, foot
            self.was_armed[j] = False
        mujoco.mj_kinematics(m, d)
        self.before_step()

    def _stance_foot_before(self, j: int) -> np.ndarray:
        """The old stance foot (surface frame), from its toe: the foot it was pinned to."""
        d = self.crowd.d
        xs, _ = self._surface(j)  # (the deck under the new foot: the old one is a step away)
        toe = d.site_xpos[self.toe[j, self.stance[j]]]
        return np.array([toe[0] - xs, toe[1]])

    def extra_rows(self) -> Rows | None:
        """Each active stance pin's three rows (toe minus foot), sparse (:func:`pin_rows`)."""
        cr = self.crowd
        walkers = np.arange(cr.p)
        js = np.flatnonzero(cr.d.eq_active[self.pin[walkers, self.stance]])
        if not js.size:
            return None
        return pin_rows(cr.m, cr.d, self.toe[js, self.stance[js]], cr.cmj.foot_site[js])

    def leg_force(self, tendon_force: np.ndarray) -> np.ndarray:
        """Each stance foot's normal reaction along its leg [m_h g]: the leg tendon's force plus
        the stance pin's (:func:`mjbridge.mujoco.bodies.pinned_leg_force`)."""
        return pinned_leg_force(self.crowd, tendon_force,
                                self.pin[np.arange(self.crowd.p), self.stance])

    def stats(self) -> dict:
        return {"landing_error": self.landing_error}

    def take_figures(self, other: BodyRuntime) -> None:
        self.landing_error = max(self.landing_error, other.landing_error)

    def keep(self, j: int) -> dict:
        return {"stance": int(self.stance[j]), "lift_foot": self.lift_foot[j].copy(),
                "t_plan": float(self.t_plan[j]), "was_armed": bool(self.was_armed[j])}

    def resume(self, j: int, kept: dict) -> None:
        self.set_stance(j, kept["stance"])
        self.lift_foot[j] = kept["lift_foot"]
        self.t_plan[j] = kept["t_plan"]
        self.was_armed[j] = kept["was_armed"]


MASSLESS_FRACTION = 1e-7  # the legs' mass in the massless reduction, per leg [m_h]


def _massless_legs(spec: mujoco.MjSpec) -> None:
    """The leg links at ``MASSLESS_FRACTION`` of the pedestrian each (MuJoCo needs a mass on a
    body with joints), the rest at the hip: the point mass on weightless telescoping legs."""
    for leg in LEGS:
        b = spec.body(f"leg_{leg}")
        scale = MASSLESS_FRACTION / float(b.mass)
        b.mass = MASSLESS_FRACTION
        b.inertia = np.asarray(b.inertia) * scale
    spec.body("body").mass = 1.0 - 2.0 * MASSLESS_FRACTION


LEGS_MODEL = register(BodyModel(
    name="legs",
    description="point-mass upper body on two telescoping leg links with mass (Winter 2009)",
    mjcf="biped_legs.xml",
    runtime=LegsRuntime,
    gait="shooting",
    links_drawn=True,
    massless_edit=_massless_legs,
    parameters=(
        ("upper body (HAT) mass", "0.678", "m_h", "1 - 2 x 0.161"),
        ("leg mass (each)", f"{LEG_MASS}", "m_h", "Winter 2009 Table 4.1 (thigh+leg+foot)"),
        ("leg centre of mass below hip", f"{LEG_COM}", "l0", "Winter 2009 Table 4.1"),
        ("leg radius of gyration (about its COM)", f"{LEG_GYRATION}", "l0",
         "Winter 2009 Table 4.1"),
        ("swing servo natural frequency", f"{SERVO_OMEGA}", "1/sqrt(l0/g)",
         "choice (tracking error << 1e-2 l0 at h = 0.01)"),
        ("swing clearance", f"{CLEARANCE}", "l0 fraction", "choice"),
    ),
))

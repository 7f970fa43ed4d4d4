"""Body model ``jointed``: trunk, thighs, shanks, knees, driven by joint torques
(``models/biped_jointed.xml``).

The paper's inverted pendulum is the *template*; this multibody *anchors* it (Full & Koditschek
1999). The shared controller plans every step at the level of the centre of mass exactly as for
the point mass (foot placement and push-off from the mid-stance errors, the swaying nominal of
the ``pelvis`` model, hips 0.17 l0 apart); a joint-level layer makes the body realise that plan.

Mechanism and joint-level layer, per biped (legs ``r``, ``l``; one in stance, one swinging):

* **stance leg, virtual leg**: its point foot (site ``toe_s``) is pinned to the stance foot by a
  site connect equality (``biped{j}/pin_s``, active for the stance leg only). The virtual leg
  (hip joint to foot) is the builder's leg tendon, held at the template's length by the tendon
  equality, so the stance hip moves on the template's leg sphere and the template's axial leg
  force is the equality's force: the exact limit of a stiff virtual-leg length servo (a
  holonomic virtual constraint, as in hybrid zero dynamics), chosen because the engine's hybrid
  layer (the push-off impulse along the leg, the heel-strike projection, the leg-force fall
  test, the shooting and Floquet maps) is built on that equality. With the foot pinned and the
  length held, the knee angle follows from the two. The axial load is therefore carried by the
  equality, not by a knee motor. The template's leg l0 is reached at a knee flexion of 15 degrees
  (see the MJCF), away from the straight knee's singularity.
* **stance leg, trunk**: a PD torque on the trunk's orientation from upright,
  ``T = -K theta - D omega`` (rotation vector and angular velocity; per principal axis
  ``K = I TRUNK_OMEGA^2``, ``D = 2 TRUNK_ZETA I TRUNK_OMEGA``), plus the swing hip's motor
  torques' reaction on the pelvis (so that the stance leg, not the pelvis, takes it). The stance
  leg delivers it by **Jacobian transpose**: the ground must push the pinned toe with
  ``f = (r x T) / |r|^2`` (r: toe -> hip), normal to the virtual leg, and the stance hip and
  knee motors give ``tau_i = -(e_i x (toe - p_i)) . f`` (hinge axis e_i through p_i); the leg
  then passes to the pelvis the moment ``-r x f``, T's part normal to the leg. Jacobian transpose
  rather than operational-space control because the leg's own dynamics are a small share
  (0.161 of the body) and the wanted quantity is a force at a pinned point, which J^T gives
  exactly in statics without the mass matrix. With hip torques alone the shank of a torque-free
  knee is a two-force member, and a reaction normal to the nearly straight leg made the tendon
  and the pin fight with forces of several body weights (the leg force turned negative at heel
  strike). T's part along the leg (about vertical) cannot be delivered by the leg: it is the
  stance foot's friction moment, applied to the stance shank and, opposite, to the surface
  (``xfrc_applied``); the stance hip and knee motors carry it across their hinges to the
  pelvis by the rotational Jacobian transpose, ``tau_i -= e_i . m`` (a hinge passes no moment
  about its own axis, so otherwise the pin's force would balance it, a ground force the
  template lacks: with the legs nearly massless the body then walks as the ``pelvis`` model
  within O(leg mass), ``tests/test_mujoco_jointed.py``).
* **swing leg**: joint-space PD servo (``SWING_OMEGA``, every mode critically damped: gain
  matrices from the leg's 3 x 3 joint-space inertia, :func:`swing_inertia`) on the inverse
  kinematics of a prescribed point-foot path: the direction from the hip to a point moving
  from the foot it lifted off towards the next foothold along a smoothstep s of the
  heel-strike guard's progress
  ``sigma = 1 - g / g0`` (g = |reach - next foot|^2 - l0^2, g0 = 2 d^2 + w^2 its nominal value
  at lift-off), at the length ``l0 (1 - 4 CLEARANCE s (1 - s))``: l0 at lift-off and at heel
  strike, shorter by the clearance at mid-swing (by flexing the knee), never beyond reach
  (a target at the point itself, farther than the leg reaches mid-step, straightened the knee
  through its singularity). The next foothold is the
  nominal one until the controller plans, then the planned one blended in over
  ``REPLAN_BLEND`` time units. The target rates are central differences of the target along
  the hip's, trunk's and surface's motion (``RATE_DELTA``). The inverse kinematics is analytic
  (hip abduction, flexion and knee of a two-segment leg) and the servo is a PD in joint space,
  not an operational-space law: the swing leg is light (0.161 of the body), its path is a
  prescribed smooth curve, and a joint servo tracks it within about 0.02 rad (its lag at
  mid-stance on the rigid-ground orbit at most 0.015) without the mass matrix's inverse per
  step.
* **push-off** and **heel strike**: the engine's impulses along the virtual leg (the template's
  push-off, delivered through the tendon at the hip) and its projection, which zeroes the rates
  of every leg tendon and every active pin (:meth:`JointedRuntime.extra_rows`). At heel strike
  the swing toe's small servo error is removed by placing it exactly on the foot by its joints
  (``landing_error``; ~0.01 l0), its pin is switched on and the old one off, and the hip sites
  swap. The placement moves the leg's links with their joint rates kept, which changes what
  those rates mean in the world (kept, the body's lateral momentum would jump by ~1e-4
  m_h sqrt(g l0) at each landing with nothing on the deck); the root's rate gives the body back
  its centre-of-mass velocity,
  as the ``legs`` model's landing does, so that only the projection's impulses, equal and
  opposite on the deck, change it.

Every torque is computed at every evaluation of MuJoCo's dynamics (every RK4 stage, the
engine's re-steps included) by one compiled kernel over all bipeds (:func:`joint_control`),
from MuJoCo's passive-force callback (the ``pelvis`` model's, installed only while the engine
runs), which sets the motors' controls and the friction moments. There is no ``before_step``
hook, so the quiet steps stay in the engine's compiled loop.

The internal state (``CrowdState.body``, the Floquet map's extra coordinates) is the trunk's
rotation vector and angular velocity (world frame), as for the ``pelvis`` model, and the swing
leg's servo error from its path (joint angles and rates): the servo lags its moving target by a
persistent amount, so a state loaded on the path is not on the walking orbit. The stance leg
follows from the centre of mass, the pin and the leg length.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import mujoco
import numba
import numpy as np

from mjbridge import core
from mjbridge.errors import MjbridgeError
from mjbridge.mujoco.assets import load_spec
from mjbridge.mujoco.bodies import (
    BodyModel,
    BodyRuntime,
    com_velocity,
    keep_momentum,
    pin_rows,
    pin_toe_rates,
    pinned_leg_force,
    recentre,
    register,
)
from mjbridge.mujoco.body_pelvis import (
    PELVIS_MODEL,
    _servo_active,
    quat_rotation_vector,
    quaternion,
    rotation_vector,
)
from mjbridge.mujoco.jumps import Rows
from mjbridge.mujoco.surface import SURFACE_BODY

LEGS = ("r", "l")  # right (+x), left (-x)
JOINTS = ("abd", "flex", "knee")
_SPEC = load_spec("biped_jointed.xml")
HIP_WIDTH = float(_SPEC.body("thigh_r").pos[0] - _SPEC.body("thigh_l").pos[0])  # [l0]
THIGH = -float(_SPEC.body("shank_r").pos[2])  # hip -> knee [l0]
SHANK = -float(_SPEC.site("toe_r").pos[2])  # knee -> point foot [l0]
THIGH_MASS = float(_SPEC.body("thigh_r").mass)
SHANK_MASS = float(_SPEC.body("shank_r").mass)  # shank + foot
THIGH_COM = -float(_SPEC.body("thigh_r").ipos[2])
SHANK_COM = -float(_SPEC.body("shank_r").ipos[2])
THIGH_I = tuple(float(i) for i in _SPEC.body("thigh_r").inertia)
SHANK_I = tuple(float(i) for i in _SPEC.body("shank_r").inertia)
HAT_MASS = float(_SPEC.body("body").mass)
HAT_COM = float(_SPEC.body("body").ipos[2])
HAT_I = tuple(float(i) for i in _SPEC.body("body").inertia)
del _SPEC
STEP_WIDTH = HIP_WIDTH  # nominal lateral distance between successive feet: feet under the hips
# Knee flexion at which hip-to-foot is l0 (the MJCF's lengths are scaled so that it is 15 deg).
KNEE_AT_L0 = math.acos((1.0 - THIGH**2 - SHANK**2) / (2.0 * THIGH * SHANK))
TORQUE_LIMIT = 0.3  # every motor's limit per unit of the biped's mass [m_h g l0 / m_h]
TRUNK_OMEGA = 10.0  # trunk PD natural frequency [1/time unit]
TRUNK_ZETA = 1.0  # its damping ratio [1]
SWING_OMEGA = 15.0  # swing servo natural frequency [1/time unit]
CLEARANCE = 0.05  # swing-leg shortening at mid-swing, fraction of its length [1]
REPLAN_BLEND = 0.3  # time over which the swing target moves to a new plan [time units]
RATE_DELTA = 1e-4  # central-difference step of the swing target's rates [time units]
LOAD_ITERATIONS = 14  # loading: stance toe / leg sphere / centre of mass (error x ~0.15 each)
# bodies.GAIN_RULE: with k3 the paper's 2 the rigid-ground step map's largest multiplier (15
# coordinates) is above 1 at every k2 measured (1.0172 at k2 = 1.2, 1.0755 at the paper's 2),
# so k3 is raised by the rule's least 0.1 step, 2.1, where the most stable k2 is 1.7 (0.6951;
# 0.7236 at 1.64, 0.7047 at 1.66, 0.8038 at 1.75; the map is not smooth at 1.65 itself, where
# its finite differences give 15.8): scripts/body_gains.py --lateral, --k2 K --k3 K3; why the
# velocity gain: models/README.md, Jointed.
K2_FACTOR = 0.85  # k2 = 1.7 with the paper's gains (the pelvis model's)
K3_FACTOR = 1.05  # k3 = 2.1 with the paper's gains


@numba.njit(cache=True)
def leg_ik(vx, vy, vz, a, b):
    """Abduction, flexion and knee angles [rad] that put the point foot of a leg (thigh ``a``,
    shank ``b`` [l0]) at ``(vx, vy, vz)`` from its hip, in the pelvis frame; the knee flexes
    backwards (negative angle). Out of reach, the leg points there straight."""
    dist = math.sqrt(vx * vx + vy * vy + vz * vz)
    c = (dist * dist - a * a - b * b) / (2.0 * a * b)
    c = min(1.0, max(-1.0, c))
    knee = -math.acos(c)
    beta = math.atan2(b * math.sin(knee), a + b * math.cos(knee))
    abd = math.atan2(-vx, -vz)
    psi = math.asin(min(1.0, max(-1.0, vy / dist)))
    return abd, psi - beta, knee


@numba.njit(cache=True)
def _swing_q(j, w, t, xs, hip, rot, lift, nxt_nom, plan, blend_w, step, width, clearance,
             a, b, out):
    """Swing-leg joint target (abduction, flexion, knee) of biped j's leg w into ``out`` (3,).

    hip: (3,) its hip joint (world); rot: (9,) pelvis frame, row-major; lift, nxt_nom, plan:
    (2,) surface-frame feet; blend_w: weight of the plan; step, width: nominal step [l0].
    """
    nx = nxt_nom[0] + blend_w * (plan[0] - nxt_nom[0]) + xs
    ny = nxt_nom[1] + blend_w * (plan[1] - nxt_nom[1])
    # the guard's progress, from the hip midpoint's mirror image: the reach site is this hip
    g = (hip[0] - nx) ** 2 + (hip[1] - ny) ** 2 + hip[2] ** 2 - 1.0
    g0 = 2.0 * step * step + width * width
    sigma = min(max(1.0 - g / g0, 0.0), 1.0)
    s = sigma * sigma * (3.0 - 2.0 * sigma)
    tx = lift[0] + xs + s * (nx - lift[0] - xs)
    ty = lift[1] + s * (ny - lift[1])
    wx, wy, wz = tx - hip[0], ty - hip[1], -hip[2]
    # into the pelvis frame (R^T w)
    lx = rot[0] * wx + rot[3] * wy + rot[6] * wz
    ly = rot[1] * wx + rot[4] * wy + rot[7] * wz
    lz = rot[2] * wx + rot[5] * wy + rot[8] * wz
    # along the path point's direction, at the template's length l0 less the clearance: always
    # within reach (the knee at least KNEE_AT_L0), l0 at lift-off and at heel strike
    length = (1.0 - 4.0 * clearance * s * (1.0 - s)) / math.sqrt(lx * lx + ly * ly + lz * lz)
    abd, flex, knee = leg_ik(lx * length, ly * length, lz * length, a, b)
    out[0], out[1], out[2] = abd, flex, knee


@numba.njit(cache=True)
def _smooth(t, t0, span):
    if t0 == np.inf:
        return 0.0
    s = min(max((t - t0) / span, 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s)


@numba.njit(cache=True)
def _rotate(rot, om, e, out):
    """out = (I + e [om]x) rot (row-major 3 x 3): the frame advanced by e along om, 1st order."""
    for c in range(3):
        x, y, z = rot[c], rot[3 + c], rot[6 + c]
        out[c] = x + e * (om[1] * z - om[2] * y)
        out[3 + c] = y + e * (om[2] * x - om[0] * z)
        out[6 + c] = z + e * (om[0] * y - om[1] * x)


@numba.njit(cache=True)
def swing_motion(j, w, time, xs, xsd, hip, hipv, rot, om, lift, nominal, plan, armed, t_plan,
                 step, width, consts, q, qd):
    """Biped j's swing-leg (leg w) joint target ``q`` (3,) and its rate ``qd`` (3,).

    hip, hipv: (3,) the swing hip joint's position and velocity (world); rot: (9,) the pelvis
    frame; om: (3,) its angular velocity (world); the rest as :func:`joint_control`.
    """
    clearance, blend, e, a, b = consts[0], consts[1], consts[2], consts[3], consts[4]
    bw = _smooth(time, t_plan[j], blend) if armed[j] != 0 else 0.0
    _swing_q(j, w, time, xs, hip, rot, lift[j], nominal[j], plan[j], bw, step[j], width[j],
             clearance, a, b, q)
    hp = np.empty(3)
    rp = np.empty(9)
    qp = np.empty(3)
    qm = np.empty(3)
    for sgn in (1.0, -1.0):
        de = sgn * e
        for k in range(3):
            hp[k] = hip[k] + de * hipv[k]
        _rotate(rot, om, de, rp)
        bwe = _smooth(time + de, t_plan[j], blend) if armed[j] != 0 else 0.0
        _swing_q(j, w, time + de, xs + de * xsd, hp, rp, lift[j], nominal[j], plan[j], bwe,
                 step[j], width[j], clearance, a, b, qp if sgn > 0.0 else qm)
    for k in range(3):
        qd[k] = (qp[k] - qm[k]) / (2.0 * e)


@numba.njit(cache=True)
def joint_control(qpos, qvel, xmat, xpos, xaxis, xanchor, site_xpos, toe_site, time, xs, xsd,
                  jid, p_qadr, p_dadr, act, side, trunk, quat_adr, omega_adr, root_dof, thigh,
                  shank, kp, kd, sw_kp, sw_kd,
                  lift, nominal, plan, armed, t_plan, step, width, consts, limit, surface, xfrc,
                  ctrl):
    """Every biped's motor controls and stance-foot friction moment (see the module docstring).

    Args:
        qpos, qvel, xmat, xpos, xaxis, xanchor, site_xpos: MjData arrays (kinematics
            computed); toe_site: (P, 2) toe sites; time, xs, xsd: the time and the surface's
            position and rate.
        jid, p_qadr, p_dadr, act: (P, 2, 3) joint ids, qpos / dof addresses and motor ids of
            each leg's abduction, flexion and knee.
        side: (P,) +1 right stance (leg 0), -1 left (leg 1).
        trunk, quat_adr, omega_adr, root_dof: (P,) trunk (root) body, its ball joint's
            addresses and its first slide's dof.
        thigh, shank: (P, 2) bodies.
        kp, kd: (P, 3) trunk PD per principal axis; sw_kp, sw_kd: (P, 3, 3) swing servo
            gains (joint space).
        lift, nominal, plan: (P, 2) surface-frame feet (lifted off, nominal next, planned);
            armed: (P,) 1 once planned; t_plan: (P,) time of the plan (+inf: not yet seen;
            written here the first time a plan is seen).
        step, width: (P,) nominal step length and width [l0].
        consts: (clearance, blend, rate_delta, thigh length, shank length).
        limit: (P,) the motors' torque limit [m_h g l0].
        surface: surface body id; xfrc: MjData ``xfrc_applied``; ctrl: MjData ``ctrl``.
    """
    for k in range(6):
        xfrc[surface, k] = 0.0
    q = np.empty(3)
    qd = np.empty(3)
    err = np.empty(3)
    errd = np.empty(3)
    om = np.empty(3)
    hipv = np.empty(3)
    for j in range(trunk.shape[0]):
        st = 0 if side[j] > 0.0 else 1
        w = 1 - st
        bt = trunk[j]
        e9 = xmat[bt]
        # ---- trunk PD: world torque T on the trunk
        rv0, rv1, rv2 = quat_rotation_vector(qpos, quat_adr[j])
        tq = np.zeros(3)
        oa = omega_adr[j]
        for i in range(3):
            local = e9[i] * rv0 + e9[3 + i] * rv1 + e9[6 + i] * rv2
            tl = -kp[j, i] * local - kd[j, i] * qvel[oa + i]
            for k in range(3):
                tq[k] += e9[3 * k + i] * tl
            om[i] = 0.0
        for i in range(3):  # world angular velocity R omega_body
            for k in range(3):
                om[i] += e9[3 * i + k] * qvel[oa + k]
        # ---- swing leg: joint PD on the prescribed path
        if armed[j] != 0 and t_plan[j] == np.inf:
            t_plan[j] = time
        hw = xpos[thigh[j, w]]
        o = xpos[bt]
        r0, r1, r2 = hw[0] - o[0], hw[1] - o[1], hw[2] - o[2]
        rd = root_dof[j]
        hipv[0] = qvel[rd] + om[1] * r2 - om[2] * r1
        hipv[1] = qvel[rd + 1] + om[2] * r0 - om[0] * r2
        hipv[2] = qvel[rd + 2] + om[0] * r1 - om[1] * r0
        swing_motion(j, w, time, xs, xsd, hw, hipv, e9, om, lift, nominal,
                     plan, armed, t_plan, step, width, consts, q, qd)
        for i in range(3):
            err[i] = q[i] - qpos[p_qadr[j, w, i]]
            errd[i] = qd[i] - qvel[p_dadr[j, w, i]]
        for i in range(3):
            u = 0.0
            for k in range(3):
                u += sw_kp[j, i, k] * err[k] + sw_kd[j, i, k] * errd[k]
            u = min(max(u, -limit[j]), limit[j])
            ctrl[act[j, w, i]] = u
            if i < 2:  # the swing hip's reaction on the pelvis, -u e_i: the stance leg takes it
                ax = xaxis[jid[j, w, i]]
                for k in range(3):
                    tq[k] += u * ax[k]
        # stance leg: the ground force f = (r x T) / |r|^2 at the toe (r: toe -> hip), normal
        # to the virtual leg, by the joint torques tau_i = -(e_i x (toe - p_i)) . f
        # (Jacobian transpose; the toe is pinned); the pelvis then gets -r x f = T's part
        # normal to the leg. T's part along the leg, m = (T . n) n, is the stance foot's
        # friction moment on the shank; the joints carry it to the pelvis, tau_i -= e_i . m
        # (the rotational Jacobian transpose: the hinges cannot pass a moment about their own
        # axes, so without it the pin's force, a ground force the template lacks, would)
        toe = site_xpos[toe_site[j, st]]
        hs = xpos[thigh[j, st]]
        r0, r1, r2 = hs[0] - toe[0], hs[1] - toe[1], hs[2] - toe[2]
        rr = r0 * r0 + r1 * r1 + r2 * r2
        f0 = (r1 * tq[2] - r2 * tq[1]) / rr
        f1 = (r2 * tq[0] - r0 * tq[2]) / rr
        f2 = (r0 * tq[1] - r1 * tq[0]) / rr
        rn = math.sqrt(rr)
        n0, n1, n2 = r0 / rn, r1 / rn, r2 / rn
        tn = tq[0] * n0 + tq[1] * n1 + tq[2] * n2
        for i in range(3):
            ji = jid[j, st, i]
            ax = xaxis[ji]
            pa = xanchor[ji]
            l0_, l1_, l2_ = toe[0] - pa[0], toe[1] - pa[1], toe[2] - pa[2]
            c0 = ax[1] * l2_ - ax[2] * l1_
            c1 = ax[2] * l0_ - ax[0] * l2_
            c2 = ax[0] * l1_ - ax[1] * l0_
            ctrl[act[j, st, i]] = (-(c0 * f0 + c1 * f1 + c2 * f2)
                                   - tn * (ax[0] * n0 + ax[1] * n1 + ax[2] * n2))
        bs = shank[j, st]
        xfrc[bs, 3], xfrc[bs, 4], xfrc[bs, 5] = tn * n0, tn * n1, tn * n2
        bw = shank[j, w]  # the swing foot is off the ground: no friction moment
        xfrc[bw, 3], xfrc[bw, 4], xfrc[bw, 5] = 0.0, 0.0, 0.0
        xfrc[surface, 3] -= tn * n0
        xfrc[surface, 4] -= tn * n1
        xfrc[surface, 5] -= tn * n2
    return 0


def swing_inertia(m: mujoco.MjModel, jid: np.ndarray, qadr: np.ndarray,
                  dadr: np.ndarray) -> np.ndarray:
    """(P, 3, 3) each biped's leg joint-space inertia (its block of MuJoCo's mass matrix: the
    pelvis and the other joints held) at the template's pose, hip at 0 and knee at -KNEE_AT_L0.

    The block couples flexion and knee strongly (the shank swings with both). Gains from its
    diagonal alone (the leg's inertia about the hip, the shank's about the knee) would leave
    the knee's damping acting on the much smaller inertia that remains when the hip moves too:
    a pole at -170 to -270 per time unit (measured along the rigid-ground gait, the pelvis held
    or free), -1.7 to -2.7 per step at h = 0.01, at the edge of RK4's stability (-2.79) and
    under-resolved by it, so that the lift-off transient would break the deck and walkers'
    lateral momentum balance by ~1e-5 m_h sqrt(g l0) per step (RK4's error on the body's
    momentum, which is not linear in MuJoCo's coordinates). With the whole block every mode of
    the leg, the pelvis held, is at -SWING_OMEGA at this pose (measured -11 to -24 along the
    gait; -71 to -85 with the pelvis entirely free, where the stance leg does not leave it).
    """
    d = mujoco.MjData(m)
    d.qpos[:] = m.qpos0
    d.qpos[qadr[:, 2]] = -KNEE_AT_L0
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    return np.stack([full[np.ix_(dofs, dofs)] for dofs in dadr])


class JointedRuntime(BodyRuntime):
    """Hooks of the ``jointed`` model (see the module docstring)."""

    internal_names = ("trunk_rx", "trunk_ry", "trunk_rz", "trunk_wx", "trunk_wy", "trunk_wz",
                      "swing_abd_err", "swing_flex_err", "swing_knee_err",
                      "swing_abd_rate_err", "swing_flex_rate_err", "swing_knee_rate_err")
    # the swing leg's abduction (about y) flips under x -> -x; flexion and knee (about x) do not
    internal_mirror = (1.0, -1.0, -1.0, 1.0, -1.0, -1.0, -1.0, 1.0, 1.0, -1.0, 1.0, 1.0)
    # its state between steps (checkpoints; the hip sites it moves are model arrays, its pins'
    # switches and the motors' controls MuJoCo's state)
    CHECKPOINTED = ("side_", "lift", "nominal", "t_plan", "landing_error")

    @classmethod
    def add_to_spec(cls, spec, pre, mass, solref, solimp):
        for k, leg in enumerate(LEGS):
            spec.add_equality(name=f"{pre}pin_{leg}", type=mujoco.mjtEq.mjEQ_CONNECT,
                              objtype=mujoco.mjtObj.mjOBJ_SITE, name1=f"{pre}toe_{leg}",
                              name2=f"{pre}foot", solref=solref, solimp=solimp, active=k == 0)
            for joint in JOINTS:
                name = f"{pre}{'knee_' + leg if joint == 'knee' else f'hip_{leg}_{joint}'}"
                limit = TORQUE_LIMIT * mass
                spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                                  gaintype=mujoco.mjtGain.mjGAIN_FIXED,
                                  biastype=mujoco.mjtBias.mjBIAS_NONE,
                                  ctrllimited=True, ctrlrange=[-limit, limit])

    def __init__(self, crowd):
        super().__init__(crowd)
        m, p = crowd.m, crowd.p
        o = mujoco.mjtObj

        def ident(obj, name):
            i = int(mujoco.mj_name2id(m, obj, name))
            if i < 0:
                raise MjbridgeError(f"jointed body: no {name!r} in the compiled crowd")
            return i

        def jname(j, leg, joint):
            return f"biped{j}/{'knee_' + leg if joint == 'knee' else f'hip_{leg}_{joint}'}"

        self.jid = np.array([[[ident(o.mjOBJ_JOINT, jname(j, leg, q)) for q in JOINTS]
                              for leg in LEGS] for j in range(p)], dtype=np.int64)
        self.qadr = m.jnt_qposadr[self.jid].astype(np.int64)
        self.dadr = m.jnt_dofadr[self.jid].astype(np.int64)
        self.act = np.array([[[ident(o.mjOBJ_ACTUATOR, jname(j, leg, q)) for q in JOINTS]
                              for leg in LEGS] for j in range(p)], dtype=np.int64)
        self.pin = np.array([[ident(o.mjOBJ_EQUALITY, f"biped{j}/pin_{leg}") for leg in LEGS]
                             for j in range(p)], dtype=np.int64)
        self.toe = np.array([[ident(o.mjOBJ_SITE, f"biped{j}/toe_{leg}") for leg in LEGS]
                             for j in range(p)], dtype=np.int64)
        self.thigh = np.array([[ident(o.mjOBJ_BODY, f"biped{j}/thigh_{leg}") for leg in LEGS]
                               for j in range(p)], dtype=np.int64)
        self.shank = np.array([[ident(o.mjOBJ_BODY, f"biped{j}/shank_{leg}") for leg in LEGS]
                               for j in range(p)], dtype=np.int64)
        tj = np.array([ident(o.mjOBJ_JOINT, f"biped{j}/trunk") for j in range(p)])
        self.trunk = m.jnt_bodyid[tj].astype(np.int64)
        self.quat_adr = m.jnt_qposadr[tj].astype(np.int64)
        self.omega_adr = m.jnt_dofadr[tj].astype(np.int64)
        self.root_dof = np.asarray(crowd.cmj.root_dof, dtype=np.int64)[:, 0].copy()
        self.reach = crowd.cmj.reach_site
        self.surface = int(mujoco.mj_name2id(m, o.mjOBJ_BODY, SURFACE_BODY))
        inertia = m.body_inertia[self.trunk]  # (P, 3) the trunk's principal inertia
        self.kp = inertia * TRUNK_OMEGA**2
        self.kd = inertia * 2.0 * TRUNK_ZETA * TRUNK_OMEGA
        # Swing servo gains from the compiled segments (scaled by N/P): the leg's joint-space
        # inertia B (3 x 3, abduction, flexion, knee; the pelvis held) at the template's knee
        # flexion, K = B SWING_OMEGA^2 and D = 2 B SWING_OMEGA, so that every mode of the leg
        # is critically damped at SWING_OMEGA (:func:`swing_inertia`).
        inert = swing_inertia(m, self.jid[:, 0], self.qadr[:, 0], self.dadr[:, 0])
        self.sw_kp = np.ascontiguousarray(inert * SWING_OMEGA**2)
        self.sw_kd = np.ascontiguousarray(inert * 2.0 * SWING_OMEGA)
        self.side_ = np.ones(p)
        self.lift = np.zeros((p, 2))
        self.nominal = np.zeros((p, 2))
        self.t_plan = np.full(p, np.inf)
        self.step = np.ascontiguousarray(crowd.gait[:, core.G_STEP], dtype=float)
        self.width = np.full(p, STEP_WIDTH)
        self.limit = TORQUE_LIMIT * np.asarray(crowd.cmj.mass, dtype=float)
        self.consts = np.array([CLEARANCE, REPLAN_BLEND, RATE_DELTA, THIGH, SHANK])
        self.landing_error = 0.0
        for j in range(p):
            self._place_hips(j)

    # ------------------------------------------------------------------ helpers
    def _place_hips(self, j: int) -> None:
        m, c = self.crowd.m, self.crowd.cmj
        s = float(self.side_[j])
        m.site_pos[c.hip_site[j]] = (0.5 * HIP_WIDTH * s, 0.0, 0.0)
        m.site_pos[self.reach[j]] = (-0.5 * HIP_WIDTH * s, 0.0, 0.0)

    def _stance(self, j: int) -> int:
        return 0 if self.side_[j] > 0.0 else 1

    def _stances(self) -> np.ndarray:
        """(P,) every walker's stance leg (:meth:`_stance`)."""
        return np.where(self.side_ > 0.0, 0, 1)

    def _set_pins(self, j: int) -> None:
        d = self.crowd.d
        st = self._stance(j)
        d.eq_active[self.pin[j, st]] = 1
        d.eq_active[self.pin[j, 1 - st]] = 0

    def _set_nominal(self, j: int) -> None:
        cr = self.crowd
        self.nominal[j] = cr.foot[j] + (-self.side_[j] * STEP_WIDTH, self.step[j])

    def _world_foot(self, j: int) -> np.ndarray:
        xs, _ = self.crowd.cmj.surface.state(self.crowd.d)
        f = self.crowd.foot[j]
        return np.array([f[0] + xs, f[1], 0.0])

    def place_on(self, j: int, k: int, point: np.ndarray) -> float:
        """Put leg ``k``'s toe exactly on ``point`` (3,) by its joints; returns the move [l0]
        (kinematics computed before and after)."""
        m, d = self.crowd.m, self.crowd.d
        mujoco.mj_kinematics(m, d)
        before = d.site_xpos[self.toe[j, k]].copy()
        hip = d.xpos[self.thigh[j, k]]
        rot = d.xmat[self.trunk[j]].reshape(3, 3)
        v = rot.T @ (point - hip)
        d.qpos[self.qadr[j, k]] = leg_ik(v[0], v[1], v[2], THIGH, SHANK)
        mujoco.mj_kinematics(m, d)
        return float(np.linalg.norm(before - point))

    def _pin_velocity(self, j: int) -> None:
        """Stance-leg joint rates that keep its toe on the (moving) foot."""
        k = self._stance(j)
        pin_toe_rates(self.crowd, j, self.toe[j, k], self.dadr[j, k])

    def swing(self, j: int) -> tuple[np.ndarray, np.ndarray]:
        """(3,) prescribed swing-leg joint positions and (3,) rates now (kinematics computed)."""
        cr = self.crowd
        d = cr.d
        xs, xsd = cr.cmj.surface.state(d)
        w = 1 - self._stance(j)
        rot = d.xmat[self.trunk[j]].copy()
        om = rot.reshape(3, 3) @ d.qvel[self.omega_adr[j]:self.omega_adr[j] + 3]
        hw = d.xpos[self.thigh[j, w]].copy()
        v = d.qvel[self.root_dof[j]:self.root_dof[j] + 3] + np.cross(om, hw - d.xpos[self.trunk[j]])
        q, qd = np.empty(3), np.empty(3)
        swing_motion(j, w, float(d.time), xs, xsd, hw, v, rot, om, self.lift, self.nominal,
                     np.ascontiguousarray(cr.plan[:, :2]), cr.armed, self.t_plan, self.step,
                     self.width, self.consts, q, qd)
        return q, qd

    # ------------------------------------------------------------------ hooks
    def load(self) -> None:
        """Trunk from ``crowd.loaded_internal`` (upright and still if None), right-leg stance,
        the stance toe on the foot with the hip on the leg sphere, the swing leg on its path,
        and the state's centre-of-mass position and velocity (leg-length rate zero)."""
        cr = self.crowd
        m, d, c = cr.m, cr.d, cr.cmj
        internal = cr.loaded_internal
        mujoco.mj_forward(m, d)
        mujoco.mj_subtreeVel(m, d)
        com = d.subtree_com[c.root_body].copy()
        vel = d.subtree_linvel[c.root_body].copy()
        for j in range(cr.p):
            self.side_[j] = 1.0
            self._place_hips(j)
            self._set_pins(j)
            self._set_nominal(j)
            self.lift[j] = cr.foot[j] + (-STEP_WIDTH, -self.step[j])
            self.t_plan[j] = -np.inf if cr.armed[j] else np.inf
            rot = np.zeros(3) if internal is None else np.asarray(internal[j, :3], dtype=float)
            omega = np.zeros(3) if internal is None else np.asarray(internal[j, 3:6], dtype=float)
            a = self.quat_adr[j]
            d.qpos[a:a + 4] = quaternion(rot)
            mat = np.zeros(9)
            mujoco.mju_quat2Mat(mat, d.qpos[a:a + 4])
            d.qvel[self.omega_adr[j]:self.omega_adr[j] + 3] = mat.reshape(3, 3).T @ omega
        for _ in range(LOAD_ITERATIONS):
            mujoco.mj_kinematics(m, d)
            for j in range(cr.p):
                foot = self._world_foot(j)
                hip = d.site_xpos[c.hip_site[j]]
                rx, ry = hip[0] - foot[0], hip[1] - foot[1]
                if rx * rx + ry * ry >= 1.0:
                    raise MjbridgeError(f"biped {j}: its stance hip is out of the leg's reach of "
                                        "its stance foot in the state to load")
                d.qpos[c.root_qpos[j, 2]] += math.sqrt(1.0 - rx * rx - ry * ry) - hip[2]
                self.place_on(j, 0, foot)
                d.qpos[self.qadr[j, 1]] = self.swing(j)[0] + self._swing_error(j)[:3]
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            target = com.copy()
            target[:, 2] = d.subtree_com[c.root_body, 2]
            recentre(cr, target, vel)
        self._match_velocity(vel)
        # The mid-stance section (centre of mass over the foot, com_weight @ xipos) must not
        # see the loaded centre of mass just behind the foot by round-off, or it fires at once.
        mujoco.mj_kinematics(m, d)
        for j in range(cr.p):
            short = com[j, 1] - float(c.com_weight[j] @ d.xipos[:, 1])
            if short >= 0.0:
                d.qpos[c.root_qpos[j, 1]] += short + 4e-16 * (1.0 + abs(com[j, 1]))
        mujoco.mj_forward(m, d)

    def _swing_error(self, j: int) -> np.ndarray:
        """(6,) the loaded swing leg's servo error (joints, rates) from its path (0 if none)."""
        internal = self.crowd.loaded_internal
        return np.zeros(6) if internal is None else np.asarray(internal[j, 6:12], dtype=float)

    def _match_velocity(self, vel: np.ndarray) -> None:
        """Each centre-of-mass velocity the state's ``vel`` (P, 3) as far as the hip's velocity
        tangent to the leg sphere allows, the stance toe pinned, the swing leg on its rates."""
        cr = self.crowd
        m, d, c = cr.m, cr.d, cr.cmj
        # Only rates change here: the positions computed on entry (recentre's mj_forward) and
        # by each pass's mj_forward hold for every walker's pin.
        for _ in range(60):
            for j in range(cr.p):
                self._pin_velocity(j)
                d.qvel[self.dadr[j, 1 - self._stance(j)]] = (self.swing(j)[1]
                                                             + self._swing_error(j)[3:])
            mujoco.mj_forward(m, d)
            mujoco.mj_subtreeVel(m, d)
            worst = 0.0
            for j in range(cr.p):
                rho = d.site_xpos[c.hip_site[j]] - self._world_foot(j)
                err = vel[j] - d.subtree_linvel[c.root_body[j]]
                worst = max(worst, float(np.abs(err - (rho @ err) / (rho @ rho) * rho).max()))
                dof = c.root_dof[j]
                d.qvel[dof] += err
                # zero leg-length rate: the hip's velocity along the leg removed
                hv = d.qvel[dof] + np.cross(
                    d.xmat[self.trunk[j]].reshape(3, 3)
                    @ d.qvel[self.omega_adr[j]:self.omega_adr[j] + 3],
                    d.site_xpos[c.hip_site[j]] - d.xpos[self.trunk[j]])
                _, xsd = c.surface.state(d)
                hv = hv - np.array([xsd, 0.0, 0.0])
                d.qvel[dof] -= (rho @ hv) / (rho @ rho) * rho
            if worst < 1e-13:
                break
        for j in range(cr.p):
            self._pin_velocity(j)
        mujoco.mj_forward(m, d)

    def active(self):
        return _servo_active(self)

    def servo_forces(self) -> None:
        """The motors' controls and the friction moments at the current positions and
        velocities (MuJoCo's kinematics computed; :func:`joint_control`)."""
        cr = self.crowd
        d = cr.d
        xs, xsd = cr.cmj.surface.state(d)
        joint_control(d.qpos, d.qvel, d.xmat, d.xpos, d.xaxis, d.xanchor, d.site_xpos, self.toe,
                      float(d.time), xs, xsd, self.jid,
                      self.qadr, self.dadr, self.act, self.side_, self.trunk, self.quat_adr,
                      self.omega_adr, self.root_dof, self.thigh, self.shank, self.kp, self.kd,
                      self.sw_kp, self.sw_kd, self.lift, self.nominal,
                      np.ascontiguousarray(cr.plan[:, :2]), cr.armed, self.t_plan, self.step,
                      self.width, self.consts, self.limit, self.surface, d.xfrc_applied,
                      d.ctrl)

    def set_controls(self) -> None:
        self.servo_forces()

    def heel_strike(self, group: list[int]) -> None:
        cr = self.crowd
        m, d = cr.m, cr.d
        mujoco.mj_kinematics(m, d)
        for j in group:
            old = self._stance(j)
            toe = d.site_xpos[self.toe[j, old]]
            xs, _ = cr.cmj.surface.state(d)
            self.lift[j] = (toe[0] - xs, toe[1])
            before = com_velocity(cr, j)
            self.landing_error = max(self.landing_error,
                                     self.place_on(j, 1 - old, self._world_foot(j)))
            keep_momentum(cr, j, before)  # the landing is no force
            self.side_[j] = -self.side_[j]
            self._place_hips(j)
            self._set_pins(j)
            self._set_nominal(j)
            self.t_plan[j] = np.inf
        mujoco.mj_kinematics(m, d)

    def extra_rows(self) -> Rows:
        """Every stance pin's three rows (toe minus foot), sparse (:func:`pin_rows`)."""
        cr = self.crowd
        return pin_rows(cr.m, cr.d, self.toe[np.arange(cr.p), self._stances()],
                        cr.cmj.foot_site)

    def leg_force(self, tendon_force: np.ndarray) -> np.ndarray:
        """Each stance foot's normal reaction along its leg [m_h g]: the leg tendon's force plus
        the stance pin's (:func:`mjbridge.mujoco.bodies.pinned_leg_force`)."""
        return pinned_leg_force(self.crowd, tendon_force,
                                self.pin[np.arange(self.crowd.p), self._stances()])

    def side(self) -> np.ndarray:
        return self.side_.copy()

    def internal_state(self) -> np.ndarray:
        d = self.crowd.d
        out = np.zeros((self.crowd.p, 12))
        mujoco.mj_kinematics(self.crowd.m, d)
        for j in range(self.crowd.p):
            w = 1 - self._stance(j)
            q, qd = self.swing(j)
            out[j, 6:9] = d.qpos[self.qadr[j, w]] - q
            out[j, 9:12] = d.qvel[self.dadr[j, w]] - qd
            a = self.quat_adr[j]
            out[j, :3] = rotation_vector(d.qpos[a:a + 4])
            out[j, 3:6] = (d.xmat[self.trunk[j]].reshape(3, 3)
                          @ d.qvel[self.omega_adr[j]:self.omega_adr[j] + 3])
        return out

    def keep(self, j: int) -> dict:
        """Biped ``j``'s stance side, lift-off foot, nominal next foothold and plan time: the
        controller's state between steps, which :meth:`load` would reset to a fresh right
        stance (its pins and hip sites follow from the side)."""
        return {"side": float(self.side_[j]), "lift": self.lift[j].copy(),
                "nominal": self.nominal[j].copy(), "t_plan": float(self.t_plan[j])}

    def resume(self, j: int, kept: dict) -> None:
        self.side_[j] = kept["side"]
        self._place_hips(j)
        self._set_pins(j)
        self.lift[j] = kept["lift"]
        self.nominal[j] = kept["nominal"]
        self.t_plan[j] = kept["t_plan"]

    def stats(self) -> dict:
        return {"landing_error": self.landing_error}

    def take_figures(self, other: BodyRuntime) -> None:
        self.landing_error = max(self.landing_error, other.landing_error)


JOINTED_MODEL = register(BodyModel(
    name="jointed",
    description="trunk, thighs, shanks, knee and two-hinge hips driven by joint torques "
                "(Winter 2009, de Leva 1996), anchoring the paper's template",
    mjcf="biped_jointed.xml",
    runtime=JointedRuntime,
    reach="reach",
    gait="shooting",
    step_width=STEP_WIDTH,
    k2_factor=K2_FACTOR,
    k3_factor=K3_FACTOR,
    parameters=(
        ("HAT mass (pelvis, trunk, head, arms)", f"{HAT_MASS}", "m_h", "Winter 2009 Table 4.1"),
        ("HAT centre of mass above the hips", f"{HAT_COM}", "l0", "Winter 2009 Table 4.1"),
        ("HAT principal inertia", ", ".join(f"{i:g}" for i in HAT_I), "m_h l0^2",
         "Winter 2009 (gyration 0.496 of HAT); de Leva 1996 (long axis)"),
        ("thigh mass (each)", f"{THIGH_MASS}", "m_h", "Winter 2009 Table 4.1"),
        ("thigh length (hip -> knee)", f"{THIGH:.5f}", "l0", "Winter 2009 (0.245 H), scaled"),
        ("thigh COM below the hip", f"{THIGH_COM}", "l0", "Winter 2009 (0.433 of length)"),
        ("thigh principal inertia", ", ".join(f"{i:g}" for i in THIGH_I), "m_h l0^2",
         "Winter 2009 (0.323); de Leva 1996 (long axis 0.149)"),
        ("shank + foot mass (each)", f"{SHANK_MASS}", "m_h", "Winter 2009 (0.0465 + 0.0145)"),
        ("shank length (knee -> point foot)", f"{SHANK:.5f}", "l0",
         "Winter 2009 (0.246 H + ankle height 0.039 H), scaled"),
        ("shank + foot COM below the knee", f"{SHANK_COM}", "l0", "Winter 2009 (composite)"),
        ("shank + foot principal inertia", ", ".join(f"{i:g}" for i in SHANK_I), "m_h l0^2",
         "Winter 2009 (0.302, foot 0.475); de Leva 1996 (long axis 0.103)"),
        ("hip width", f"{HIP_WIDTH}", "l0", "Winter 2009 Fig. 4.1"),
        ("knee flexion at virtual leg l0", f"{math.degrees(KNEE_AT_L0):.2f}", "deg",
         "choice (lengths scaled by 1.00858)"),
        ("motor torque limit (each, per unit mass)", f"{TORQUE_LIMIT}", "m_h g l0",
         "choice (~3 N m/kg)"),
        ("trunk PD natural frequency / damping ratio", f"{TRUNK_OMEGA} / {TRUNK_ZETA}",
         "1/sqrt(l0/g), 1", "choice"),
        ("swing servo natural frequency", f"{SWING_OMEGA}", "1/sqrt(l0/g)", "choice"),
        ("swing clearance", f"{CLEARANCE}", "l0 fraction", "choice"),
        ("lateral position gain k2 / scenario's k2", f"{K2_FACTOR}", "1",
         "bodies.GAIN_RULE"),
        ("lateral velocity gain k3 / scenario's k3", f"{K3_FACTOR}", "1",
         "bodies.GAIN_RULE"),
    ),
))


SEGMENTS = ("thigh", "shank")


def _light_legs_edit(fraction: float, pelvis_body: bool):
    """A spec edit: every thigh and shank at ``fraction`` of its mass and inertia, the mass
    removed lumped at its hip joint in the root body (mass, centre of mass and inertia combined
    exactly, parallel axes); with ``pelvis_body`` the root body then takes the ``pelvis``
    model's inertial instead (its mass, centre of mass and principal inertia), so that the
    body is that model's rigid body on nearly massless jointed legs."""
    pelvis = load_spec(PELVIS_MODEL.mjcf).body("body")

    def edit(spec: mujoco.MjSpec) -> None:
        root = spec.body("body")
        points = [(float(root.mass), np.array(root.ipos, dtype=float))]
        inertia = np.diag(np.array(root.inertia, dtype=float))
        for leg in LEGS:
            hip = np.array(spec.body(f"thigh_{leg}").pos, dtype=float)
            for seg in SEGMENTS:
                b = spec.body(f"{seg}_{leg}")
                points.append(((1.0 - fraction) * float(b.mass), hip))
                b.mass = fraction * float(b.mass)
                b.inertia = fraction * np.array(b.inertia, dtype=float)
        mass = sum(mp for mp, _ in points)
        com = sum(mp * r for mp, r in points) / mass
        for mp, r in points:
            d = r - com
            inertia = inertia + mp * (d @ d * np.eye(3) - np.outer(d, d))
        if pelvis_body:
            mass, com = float(pelvis.mass), np.array(pelvis.ipos, dtype=float)
            inertia = np.diag(np.array(pelvis.inertia, dtype=float))
        if np.abs(inertia - np.diag(np.diag(inertia))).max() > 1e-15:
            raise MjbridgeError("light legs: the lumped root inertia is not diagonal")
        root.mass, root.ipos, root.inertia = mass, com, np.diag(inertia)

    return edit


@functools.cache
def light_legs(fraction: float, pelvis_body: bool = False) -> BodyModel:
    """The ``jointed`` model with its legs at ``fraction`` of their mass (the rest lumped at
    the hips; :func:`_light_legs_edit`), registered as ``jointed/legs-{fraction}`` (or, on the
    ``pelvis`` model's rigid body, ``jointed/pelvis-{fraction}``, walking with the pelvis's
    k2 and k3): the leg-mass cross-checks of ``scripts/jointed_unstable_mode.py`` and
    ``tests/test_mujoco_jointed.py``."""
    if not 0.0 < fraction <= 1.0:
        raise MjbridgeError(f"light legs: fraction must be in (0, 1]; got {fraction}")
    kind = "pelvis" if pelvis_body else "legs"
    return register(dataclasses.replace(
        JOINTED_MODEL, name=f"jointed/{kind}-{fraction:g}",
        description=f"jointed, legs at {fraction:g} of their mass"
                    + (" on the pelvis model's rigid body" if pelvis_body else ""),
        spec_edit=_light_legs_edit(fraction, pelvis_body),
        k2_factor=PELVIS_MODEL.k2_factor if pelvis_body else JOINTED_MODEL.k2_factor,
        k3_factor=PELVIS_MODEL.k3_factor if pelvis_body else JOINTED_MODEL.k3_factor))

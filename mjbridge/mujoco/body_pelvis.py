"""Body model ``pelvis``: a rigid pelvis and trunk with hip width (``models/biped_pelvis.xml``).

Mechanism, per biped:

* **body**: one rigid body (slides ``x``, ``y``, ``z`` and a ball joint ``trunk``) carrying the
  whole pedestrian: head, arms and trunk (0.678 of the body mass, centre of mass 0.340 l0 above
  the hips) and the legs' mass lumped at the hips (the legs are massless); its centre of mass is
  ``COM_ABOVE_HIPS`` above the midpoint of the hips, which are ``HIP_WIDTH`` apart (Winter 2009,
  de Leva 1996; see the MJCF).
* **stance leg**: the builder's tendon from the stance foot to the site ``hip``, which sits on the
  stance-side hip at ``(side W/2, 0, 0)`` in the body frame (``side`` = +1: right, -1: left) and
  moves to the other hip at heel strike. The site ``reach`` sits on the swing-side hip: the
  heel-strike guard is ``|reach - planned foot| = l0``, so every new leg starts at length l0.
  The leg attaches off the centre of mass, so the body sways laterally over a foot placed under
  a hip: on rigid ground the gait already has a step width (``STEP_WIDTH``) and a lateral sway of
  the centre of mass, found with the rest of the nominal gait by shooting
  (:mod:`mjbridge.mujoco.shooting`).
* **trunk orientation**: a hip torque. The stance hip applies to the trunk a PD torque on its
  orientation error from upright, ``tau = -K theta - D omega`` (rotation vector theta and angular
  velocity omega, world frame; per principal axis ``K = I TRUNK_OMEGA^2``,
  ``D = 2 TRUNK_ZETA I TRUNK_OMEGA``). The legs are massless, so the equal and opposite torque
  on the stance leg must be balanced within the leg: a point foot takes no moment across the
  leg, so the ground pushes the foot with ``f = (r x tau) / |r|^2`` (r: foot -> hip),
  perpendicular to the leg, which the leg passes to the body at the hip (``r x f = -tau`` across
  the leg). The runtime applies ``tau`` and ``f`` at the hip to the body and ``-f`` to the surface
  at the foot (``xfrc_applied``; on a span its lateral part to each mode k weighted by phi_k at
  the foot, ``qfrc_applied``), so the surface feels the hip torque's ground reaction and the
  total momentum is kept; the part of ``tau`` along the leg (yaw about the leg axis) is the
  stance foot's friction moment.
* **impulses**: push-off and heel strike act along the legs through the hips (a massless leg
  with a torque of finite size transmits no impulsive moment); the engine's projection through
  MuJoCo's mass matrix then changes the trunk's angular velocity as well as the centre of
  mass's.

The internal state (``CrowdState.body``, the Floquet map's extra coordinates) is the trunk's
rotation vector and angular velocity, world frame. The largest and RMS trunk angle from upright
over the run are reported in the result's stats (``trunk_angle_max``, ``trunk_angle_rms`` [rad]).
"""

from __future__ import annotations

import contextlib
import math
import weakref

import mujoco
import numba
import numpy as np

from mjbridge import runcontrol
from mjbridge.errors import MjbridgeError
from mjbridge.mujoco.assets import load_spec
from mjbridge.mujoco.bodies import BodyModel, BodyRuntime, deck_under_foot, register
from mjbridge.mujoco.surface import SURFACE_BODY

# The anthropometry is in the MJCF (Winter 2009, de Leva 1996; see models/biped_pelvis.xml).
_SPEC = load_spec("biped_pelvis.xml")
HIP_WIDTH = float(_SPEC.site("hip_right").pos[0] - _SPEC.site("hip_left").pos[0])  # [l0]
COM_ABOVE_HIPS = float(_SPEC.body("body").ipos[2])  # above the hips' midpoint [l0]
_INERTIA = tuple(float(i) for i in _SPEC.body("body").inertia)  # principal [m_h l0^2]
del _SPEC
STEP_WIDTH = HIP_WIDTH  # nominal lateral distance between successive feet: feet under the hips
TRUNK_OMEGA = 10.0  # trunk orientation servo natural frequency [1/time unit]
TRUNK_ZETA = 1.0  # its damping ratio [1]
# bodies.GAIN_RULE: with the paper's k2 = 2 the rigid-ground step map's largest multiplier is
# 0.769 (point mass 0.681); it is smallest, about 0.57, at k2 = 1.65-1.75 (scripts/body_gains.py).
K2_FACTOR = 0.85  # k2 = 1.7 with the paper's gains


def rotation_vector(quat: np.ndarray) -> np.ndarray:
    """(3,) rotation vector (axis times angle [rad]) of a unit quaternion (4,) (w, x, y, z)."""
    out = np.zeros(3)
    mujoco.mju_quat2Vel(out, np.asarray(quat, dtype=float), 1.0)
    return out


def quaternion(rotvec: np.ndarray) -> np.ndarray:
    """(4,) unit quaternion (w, x, y, z) of a rotation vector (3,) [rad]."""
    q = np.array([1.0, 0.0, 0.0, 0.0])
    mujoco.mju_quatIntegrate(q, np.asarray(rotvec, dtype=float), 1.0)
    return q


@numba.njit(cache=True)
def quat_rotation_vector(qpos, a):
    """Rotation vector (axis times angle [rad], the shorter way round) of the unit quaternion
    ``qpos[a:a + 4]`` (w, x, y, z), as three numbers (compiled kernels' form of
    :func:`rotation_vector`)."""
    w, x, y, z = qpos[a], qpos[a + 1], qpos[a + 2], qpos[a + 3]
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    s = np.sqrt(x * x + y * y + z * z)
    scale = 2.0 * np.arctan2(s, w) / s if s > 1e-14 else 2.0
    return x * scale, y * scale, z * scale


@numba.njit(cache=True)
def trunk_servo(qpos, qvel, xmat, xipos, site_xpos, quat_adr, omega_adr, trunk, hip, foot, kp,
                kd, surface, xfrc, reaction):
    """The trunk servo's torque and its ground reaction of every biped into ``xfrc``.

    Args:
        qpos, qvel, xmat, xipos, site_xpos: MjData arrays (kinematics computed).
        quat_adr, omega_adr: (P,) qpos / dof addresses of the trunk ball joints.
        trunk, hip, foot: (P,) trunk body, stance-hip site and foot site ids.
        kp, kd: (P, 3) stiffness and damping per principal axis [m_h l0^2 per time unit^2, per
            time unit].
        surface: the surface body's id, which takes the feet's reactions ``-f``; -1 on a span,
            where they are left to the caller (``reaction``).
        xfrc: MjData ``xfrc_applied`` (nbody, 6), written for the trunks (and the surface).
        reaction: (P, 3) written: each stance foot's reaction ``-f`` on the deck.
    """
    if surface >= 0:
        for k in range(6):
            xfrc[surface, k] = 0.0
    for j in range(trunk.shape[0]):
        rv0, rv1, rv2 = quat_rotation_vector(qpos, quat_adr[j])
        b = trunk[j]
        e = xmat[b]  # row-major 3 x 3 body -> world
        tau = np.zeros(3)
        for i in range(3):  # torque about body axis i, PD per principal axis
            local = e[i] * rv0 + e[3 + i] * rv1 + e[6 + i] * rv2  # (R^T rv)_i
            tl = -kp[j, i] * local - kd[j, i] * qvel[omega_adr[j] + i]
            for k in range(3):
                tau[k] += e[3 * k + i] * tl
        h = site_xpos[hip[j]]
        p = site_xpos[foot[j]]
        r0, r1, r2 = h[0] - p[0], h[1] - p[1], h[2] - p[2]
        rr = r0 * r0 + r1 * r1 + r2 * r2
        f0 = (r1 * tau[2] - r2 * tau[1]) / rr
        f1 = (r2 * tau[0] - r0 * tau[2]) / rr
        f2 = (r0 * tau[1] - r1 * tau[0]) / rr
        a0, a1, a2 = h[0] - xipos[b, 0], h[1] - xipos[b, 1], h[2] - xipos[b, 2]
        xfrc[b, 0], xfrc[b, 1], xfrc[b, 2] = f0, f1, f2
        xfrc[b, 3] = tau[0] + a1 * f2 - a2 * f1
        xfrc[b, 4] = tau[1] + a2 * f0 - a0 * f2
        xfrc[b, 5] = tau[2] + a0 * f1 - a1 * f0
        reaction[j, 0], reaction[j, 1], reaction[j, 2] = -f0, -f1, -f2
        if surface >= 0:
            xfrc[surface, 0] -= f0
            xfrc[surface, 1] -= f1
            xfrc[surface, 2] -= f2


@numba.njit(cache=True)
def trunk_angle(qpos, a):
    """The angle [rad] from upright of the unit quaternion ``qpos[a:a + 4]``: the norm of its
    rotation vector as :func:`rotation_vector` gives it (MuJoCo's ``mju_quat2Vel``: the axis
    normalised, the angle ``2 atan2(|v|, w)`` wrapped to at most pi), the same arithmetic in
    the same order."""
    w, x, y, z = qpos[a], qpos[a + 1], qpos[a + 2], qpos[a + 3]
    norm = math.sqrt(x * x + y * y + z * z)
    if norm < 1e-15:  # mju_normalize3's mjMINVAL: the axis (1, 0, 0)
        x, y, z = 1.0, 0.0, 0.0
    else:
        inv = 1.0 / norm
        x, y, z = x * inv, y * inv, z * inv
    speed = 2.0 * math.atan2(norm, w)
    if speed > math.pi:
        speed -= 2.0 * math.pi
    r0, r1, r2 = x * speed, y * speed, z * speed
    return math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)


@numba.njit(cache=True)
def trunk_stats(qpos, quat_adr, angle_max, sq, n):
    """Every biped's trunk angle (:func:`trunk_angle`) added to the running statistics: returns
    the largest angle, the sum of squared angles and their count."""
    for j in range(quat_adr.shape[0]):
        angle = trunk_angle(qpos, quat_adr[j])
        if angle > angle_max:
            angle_max = angle
        sq += angle * angle
        n += 1
    return angle_max, sq, n


# MjData id -> weak reference to the PelvisRuntime whose servo forces it gets.
_SERVOS: dict[int, weakref.ref] = {}


def _passive_callback(m: mujoco.MjModel, d: mujoco.MjData) -> None:
    """MuJoCo's ``mjcb_passive``: the trunk servo's forces of a pelvis crowd's data."""
    ref = _SERVOS.get(id(d))
    rt = ref() if ref is not None else None
    if rt is not None and rt.crowd.d is d:
        rt.servo_forces()


@contextlib.contextmanager
def _servo_active(runtime: PelvisRuntime):
    """Install the passive-force callback for ``runtime``'s data while the engine runs it.

    Only around the engine's run loop: while a callback is installed MuJoCo calls it for every
    model's dynamics, including those it makes internally (e.g. when compiling), which have no
    Python wrapper. SIGINT and SIGTERM are held back meanwhile
    (:func:`mjbridge.runcontrol.deferred`) and raised when the loop returns (a paused run's at
    least at every sample after :data:`mjbridge.mujoco.engine.PAUSE_S`): raised inside the
    callback, their exception is MuJoCo's fatal error, which ends the process with exit code 1.
    """
    current = mujoco.get_mjcb_passive()
    if current is not None and current is not _passive_callback:
        raise RuntimeError("another MuJoCo passive-force callback is installed; the pelvis body "
                           "model needs mjcb_passive for its trunk servo")
    key = id(runtime.crowd.d)
    _SERVOS[key] = weakref.ref(runtime)
    mujoco.set_mjcb_passive(_passive_callback)
    try:
        with runcontrol.deferred():
            yield
    finally:
        _SERVOS.pop(key, None)
        if not _SERVOS:
            mujoco.set_mjcb_passive(None)


class PelvisRuntime(BodyRuntime):
    """Hooks of the ``pelvis`` model (see the module docstring)."""

    internal_names = ("trunk_rx", "trunk_ry", "trunk_rz", "trunk_wx", "trunk_wy", "trunk_wz")
    internal_mirror = (1.0, -1.0, -1.0, 1.0, -1.0, -1.0)
    # its state between steps (checkpoints; the hip sites it moves are model arrays)
    CHECKPOINTED = ("reaction", "side_", "_on_modes", "angle_max", "_sq", "_n")

    def __init__(self, crowd):
        super().__init__(crowd)
        m, p = crowd.m, crowd.p
        o = mujoco.mjtObj
        jid = np.array([mujoco.mj_name2id(m, o.mjOBJ_JOINT, f"biped{j}/trunk") for j in range(p)])
        self.trunk = m.jnt_bodyid[jid].astype(np.int64)
        self.quat_adr = m.jnt_qposadr[jid].astype(np.int64)
        self.omega_adr = m.jnt_dofadr[jid].astype(np.int64)
        self.reach = crowd.cmj.reach_site
        # the feet's reactions: on the surface body, or on a span onto its modes (below)
        self.surface = (-1 if crowd.deck is not None
                        else int(mujoco.mj_name2id(m, o.mjOBJ_BODY, SURFACE_BODY)))
        self.reaction = np.zeros((p, 3))
        self._on_modes = 0.0  # the reactions last put on a span's modes (qfrc_applied)
        inertia = m.body_inertia[self.trunk]  # (P, 3) principal inertia [m_h l0^2]
        # each biped's half hip width, from its compiled sites (HIP_WIDTH / 2 but in a
        # massless reduction, whose hips meet)
        right = [mujoco.mj_name2id(m, o.mjOBJ_SITE, f"biped{j}/hip_right") for j in range(p)]
        self.half_width = np.abs(m.site_pos[right, 0]).astype(float)
        self.kp = inertia * TRUNK_OMEGA**2
        self.kd = inertia * 2.0 * TRUNK_ZETA * TRUNK_OMEGA
        self.side_ = np.ones(p)
        self.angle_max = 0.0  # largest trunk angle from upright [rad]
        self._sq = 0.0
        self._n = 0
        for j in range(p):
            self._place_hips(j)
        # the servo kernel's arguments, bound once: MjData's arrays are views whose addresses
        # are fixed for its lifetime, and the runtime's are written in place
        d, c = crowd.d, crowd.cmj
        self._servo_args = (d.qpos, d.qvel, d.xmat, d.xipos, d.site_xpos, self.quat_adr,
                            self.omega_adr, self.trunk, c.hip_site, c.foot_site, self.kp,
                            self.kd, self.surface, d.xfrc_applied, self.reaction)

    def _place_hips(self, j: int) -> None:
        m, c = self.crowd.m, self.crowd.cmj
        s = float(self.side_[j]) * float(self.half_width[j])
        m.site_pos[c.hip_site[j]] = (s, 0.0, 0.0)
        m.site_pos[self.reach[j]] = (-s, 0.0, 0.0)

    def _quat(self, j: int) -> np.ndarray:
        a = self.quat_adr[j]
        return self.crowd.d.qpos[a:a + 4]

    def _omega(self, j: int) -> np.ndarray:
        a = self.omega_adr[j]
        return self.crowd.d.qvel[a:a + 3]

    # ------------------------------------------------------------------ hooks
    def load(self) -> None:
        """Trunk from ``crowd.loaded_internal`` (upright and still if None), the hip on the
        leg sphere around the stance foot, the state's centre-of-mass x, y and lateral and
        forward velocities; z and its rate follow from the leg length and zero leg rate."""
        cr = self.crowd
        m, d, c = cr.m, cr.d, cr.cmj
        internal = cr.loaded_internal
        self._on_modes = 0.0  # (the engine's load reset MuJoCo's data, qfrc_applied with it)
        deck = [deck_under_foot(cr, j) for j in range(cr.p)]  # (X, Xdot) under each foot
        # the state's centre of mass, as the engine put it (root at y - com_at_zero)
        com_t = np.array([d.qpos[c.root_qpos[j]] + c.com_at_zero[j] for j in range(cr.p)])
        vel_t = np.array([d.qvel[c.root_dof[j]] for j in range(cr.p)])
        for j in range(cr.p):
            self.side_[j] = 1.0
            self._place_hips(j)
            rot = np.zeros(3) if internal is None else np.asarray(internal[j, :3], dtype=float)
            omega = np.zeros(3) if internal is None else np.asarray(internal[j, 3:], dtype=float)
            self._quat(j)[:] = quaternion(rot)
            mat = np.zeros(9)
            mujoco.mju_quat2Mat(mat, self._quat(j))
            mat = mat.reshape(3, 3)
            self._omega(j)[:] = mat.T @ omega  # ball joint rates: body frame
        mujoco.mj_kinematics(m, d)
        for j in range(cr.p):
            b = self.trunk[j]
            d.qpos[c.root_qpos[j, :2]] += com_t[j, :2] - d.xipos[b, :2]
        mujoco.mj_kinematics(m, d)
        for j in range(cr.p):
            hip = d.site_xpos[c.hip_site[j]]
            rx, ry = hip[0] - cr.foot[j, 0] - deck[j][0], hip[1] - cr.foot[j, 1]
            if rx * rx + ry * ry >= 1.0:
                raise MjbridgeError(f"biped {j}: its stance hip is out of the leg's reach of "
                                    "its stance foot in the state to load")
            d.qpos[c.root_qpos[j, 2]] += math.sqrt(1.0 - rx * rx - ry * ry) - hip[2]
        mujoco.mj_kinematics(m, d)
        for j in range(cr.p):
            b = self.trunk[j]
            omega = d.xmat[b].reshape(3, 3) @ self._omega(j)
            origin = d.xpos[b]
            v_o = vel_t[j] - np.cross(omega, d.xipos[b] - origin)
            hip = d.site_xpos[c.hip_site[j]]
            rho = hip - np.array([cr.foot[j, 0] + deck[j][0], cr.foot[j, 1], 0.0])
            v_rel = v_o + np.cross(omega, hip - origin) - np.array([deck[j][1], 0.0, 0.0])
            v_o[2] -= float(rho @ v_rel) / rho[2]  # zero leg-length rate
            d.qvel[c.root_dof[j]] = v_o
        mujoco.mj_forward(m, d)
        self.before_step()

    def active(self):
        return _servo_active(self)

    def before_step(self) -> None:
        """Trunk angle statistics, every biped's in one call (:func:`trunk_stats`; the servo's
        forces are set at every evaluation of the dynamics by :meth:`servo_forces`)."""
        self.angle_max, self._sq, self._n = trunk_stats(
            self.crowd.d.qpos, self.quat_adr, self.angle_max, self._sq, self._n)

    def servo_forces(self) -> None:
        """The trunk servo's torque and its ground reaction into ``xfrc_applied`` at the current
        positions and velocities (MuJoCo's kinematics computed; :func:`trunk_servo`)."""
        trunk_servo(*self._servo_args)
        deck = self.crowd.deck
        if deck is not None:
            d = self.crowd.d
            # a lateral force at span position u does virtual work phi_k(u) on mode k: the
            # deck under the foot takes it directly (a foot body of its own, nearly massless,
            # would pass it on through its leg and tie constraints instead)
            # (added to what else is applied there: the change since the last evaluation)
            new = deck.coef.T @ self.reaction[:, 0]
            d.qfrc_applied[deck.mode_dof] += new - self._on_modes
            self._on_modes = new

    def heel_strike(self, group: list[int]) -> None:
        for j in group:
            self.side_[j] = -self.side_[j]
            self._place_hips(j)
        mujoco.mj_kinematics(self.crowd.m, self.crowd.d)

    def side(self) -> np.ndarray:
        return self.side_.copy()

    def internal_state(self) -> np.ndarray:
        d = self.crowd.d
        out = np.zeros((self.crowd.p, 6))
        for j in range(self.crowd.p):
            out[j, :3] = rotation_vector(self._quat(j))
            out[j, 3:] = d.xmat[self.trunk[j]].reshape(3, 3) @ self._omega(j)
        return out

    def keep(self, j: int) -> dict:
        return {"side": float(self.side_[j])}

    def resume(self, j: int, kept: dict) -> None:
        self.side_[j] = kept["side"]
        self._place_hips(j)

    def stats(self) -> dict:
        return {"trunk_angle_max": self.angle_max,
                "trunk_angle_rms": math.sqrt(self._sq / self._n) if self._n else 0.0}


def _massless_pelvis(spec: mujoco.MjSpec) -> None:
    """The hips together at the centre of mass: every leg force passes through it, so the
    trunk (starting upright and still) is never turned and its inertia never felt; the body is
    the point mass at the hip. The trunk's mass and inertia stay (the trunk rigidly upright)."""
    body = spec.body("body")
    body.ipos = [0.0, 0.0, 0.0]
    for name in ("hip", "reach", "hip_left", "hip_right"):
        spec.site(name).pos = [0.0, 0.0, 0.0]


PELVIS_MODEL = register(BodyModel(
    name="pelvis",
    description="rigid pelvis + trunk (Winter 2009 HAT) with hip width, trunk held by hip torque",
    mjcf="biped_pelvis.xml",
    runtime=PelvisRuntime,
    reach="reach",
    gait="shooting",
    step_width=STEP_WIDTH,
    k2_factor=K2_FACTOR,
    massless_edit=_massless_pelvis,
    massless_fields=(("step_width", 0.0), ("reach", None)),
    parameters=(
        ("body mass (HAT 0.678 + legs 0.322 lumped at the hips)", "1", "m_h",
         "Winter 2009 Table 4.1"),
        ("hip width (between hip joint centres)", f"{HIP_WIDTH}", "l0", "Winter 2009 Fig. 4.1"),
        ("nominal step width", f"{STEP_WIDTH}", "l0", "choice: feet under the hips"),
        ("centre of mass above the hips", f"{COM_ABOVE_HIPS}", "l0",
         "Winter 2009 (HAT COM 0.626 x 0.543 l0 above the hips)"),
        ("principal inertia (x, y, z)", ", ".join(f"{i:g}" for i in _INERTIA), "m_h l0^2",
         "Winter 2009 HAT radius of gyration 0.496; de Leva 1996 trunk long axis 0.169"),
        ("trunk servo natural frequency", f"{TRUNK_OMEGA}", "1/sqrt(l0/g)", "choice"),
        ("trunk servo damping ratio", f"{TRUNK_ZETA}", "1", "choice"),
        ("lateral position gain k2 / scenario's k2", f"{K2_FACTOR}", "1",
         "bodies.GAIN_RULE (scripts/body_gains.py)"),
    ),
))

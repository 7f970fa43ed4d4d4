"""Build the compiled MuJoCo crowd of a scenario with :class:`mujoco.MjSpec`.

The scene (``models/scene.xml``, which includes the surface of ``models/bridge.xml``) gets P
copies of ``models/biped.xml`` attached under its ``crowd`` body with the prefixes ``biped{j}/``.
For each biped the builder then adds, in the parent spec,

* a foot site ``biped{j}/foot`` on the surface body (the stance foot, surface frame),
* a spatial tendon ``biped{j}/leg`` from that foot site to the biped's ``hip`` site,
* a tendon equality ``biped{j}/leg_length`` holding the tendon at the leg length l0.

Every parameter (biped mass N/P, surface mass/stiffness/damping, timestep, constraint softness)
is written into the spec before compiling. A tendon equality holds ``length - tendon_length0 =
data[0]``, where ``tendon_length0`` is the length in the compiled reference configuration, so
``data[0]`` is set to ``l0 - tendon_length0`` after compiling.

Constraint settings and integrator, chosen by measurement (``scripts/cross_validate.py``,
``tests/test_mujoco_models.py``, ``tests/test_mujoco_engine.py``):

* **RK4** at the scenario's timestep h (the analytic engine's integrator, so both engines make
  the same O(h^4) truncation error). implicitfast is cheaper per step but first order in h; it
  was not used because the engines must agree to 1e-4 after many steps at h = 0.01.
* **solref = (2 h, 1)**: the stiffest time constant MuJoCo's ``refsafe`` allows, critically
  damped; **solimp = (0.9999, 0.9999, ...)**: the largest impedance MuJoCo accepts, constant.
  MuJoCo leaves the legs' velocity-product term c = qdot^T (dJ/dq) qdot (~v^2) out of the
  constraint, so on its own the leg settles long by c tau^2: measured 3.7e-5 l0 at h = 0.01,
  9.3e-6 at h = 0.005 (one biped, rigid ground), which moved heel strikes by ~3e-4 time units
  and the state after 20 steps by 1e-2. The engine therefore shifts each equality's target by
  -c/(d K) before every step (:mod:`mjbridge.mujoco.constraint`); the measured leg-length error
  is then at most 2.7e-8 l0 at h = 0.01 and 5.9e-9 at h = 0.005 (median 5e-9 / 1.5e-9): the
  residual 1e-4 tau^2 of the impedance plus the lag of the compensation. Its effect on the gait
  is of the same relative size (heel strikes move by ~1e-7), below the ~1e-6 velocity-level
  error RK4 leaves on the stiff constraint mode (removed before every event, see
  ``engine.Crowd.settle_legs``). Result at h = 0.01: 20 steps on rigid ground agree with the
  analytic engine to 7e-6 in the state and 2.4e-6 in heel-strike times.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from mjbridge import surfaces
from mjbridge.core import CrowdModel
from mjbridge.errors import MjbridgeError
from mjbridge.mujoco import bodies as _bodies
from mjbridge.mujoco import surface as _surface
from mjbridge.mujoco.assets import load_spec, name_id
from mjbridge.params import Scenario

LEG_LENGTH = 1.0  # l0 [l0]
# Leg constraint softness (see the module docstring for the measurement behind them).
LEG_TIMECONST_STEPS = 2.0  # solref time constant in timesteps (MuJoCo's refsafe minimum)
LEG_DAMPRATIO = 1.0  # critically damped
LEG_IMPEDANCE = 0.9999  # dmin = dmax: MuJoCo's largest impedance (mjMAXIMP)
LEG_SOLIMP_WIDTH = 0.001  # irrelevant when dmin = dmax
# Names in models/biped.xml.
BIPED_ROOT = "body"
BIPED_HIP = "hip"
BIPED_SLIDES = ("x", "y", "z")
CROWD_BODY = "crowd"


def prefix(j: int) -> str:
    """Name prefix of biped ``j``."""
    return f"biped{j}/"


def leg_solref(timestep: float) -> tuple[float, float]:
    """``solref`` (time constant, damping ratio) of the leg equality for a timestep [time units]."""
    return LEG_TIMECONST_STEPS * timestep, LEG_DAMPRATIO


def leg_bias_scale(timestep: float) -> float:
    """``1 / (d K)`` of the leg equality at ``timestep``: the shift of its target per unit of
    the leg's velocity bias c (:mod:`mjbridge.mujoco.constraint`) that makes the leg settle at
    its held length."""
    tau = leg_solref(timestep)[0]
    stiffness = 1.0 / (LEG_IMPEDANCE**2 * tau**2 * LEG_DAMPRATIO**2)
    return 1.0 / (LEG_IMPEDANCE * stiffness)


def leg_solimp() -> list[float]:
    """``solimp`` of the leg equality (constant impedance ``LEG_IMPEDANCE``)."""
    return [LEG_IMPEDANCE, LEG_IMPEDANCE, LEG_SOLIMP_WIDTH, 0.5, 2.0]


def add_leg(spec: mujoco.MjSpec, surface_body, pre: str, foot_pos, hip: str,
            solref, solimp) -> None:
    """One telescoping leg: the foot site ``{pre}foot`` on the surface body at ``foot_pos``
    (surface frame), the tendon ``{pre}leg`` from it to the site ``{pre}{hip}`` and the tendon
    equality ``{pre}leg_length`` that holds it (its target is set after compiling)."""
    surface_body.add_site(name=f"{pre}foot", pos=list(foot_pos), size=[0.03, 0.03, 0.03],
                          rgba=[0.2, 0.3, 0.9, 1.0])
    leg = spec.add_tendon(name=f"{pre}leg", width=0.015, rgba=[0.3, 0.3, 0.35, 1.0])
    leg.wrap_site(f"{pre}foot")
    leg.wrap_site(f"{pre}{hip}")
    spec.add_equality(name=f"{pre}leg_length", type=mujoco.mjtEq.mjEQ_TENDON,
                      objtype=mujoco.mjtObj.mjOBJ_TENDON, name1=f"{pre}leg",
                      solref=list(solref), solimp=list(solimp))


def scene_spec(scenario: Scenario):
    """The scene every MuJoCo crowd is built in: ``models/scene.xml`` at the run's timestep with
    RK4, the scenario's surface configured. Returns ``(spec, surface_body, crowd_body, solref,
    solimp)``: the spec, its deck and crowd bodies, and the legs' constraint softness."""
    spec = load_spec("scene.xml")
    spec.option.timestep = scenario.run.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    _surface.configure(spec, scenario)
    return (spec, spec.body(_surface.SURFACE_BODY), spec.body(CROWD_BODY),
            leg_solref(scenario.run.timestep), leg_solimp())


def build_spec(scenario: Scenario, crowd: CrowdModel) -> mujoco.MjSpec:
    """The uncompiled spec of ``scenario``'s crowd.

    Args:
        scenario: surface, timestep and masses.
        crowd: the crowd setup's model (walking lines and masses), shared by both engines.

    Returns:
        A spec with P bipeds, their feet, legs and leg equalities, and the surface configured.
    """
    body = _bodies.get(scenario.run.body)
    kind = surfaces.get(scenario.surface.kind)
    spec, surface_body, crowd_body, solref, solimp = scene_spec(scenario)
    for j in range(crowd.groups):
        pre = prefix(j)
        child = load_spec(body.mjcf)  # a fresh spec per biped: attaching moves the body out
        if body.spec_edit is not None:
            body.spec_edit(child)
        root = child.body(body.root)
        # The file's masses are fractions of one pedestrian: scale the whole biped to N/P.
        for b in child.bodies:
            if b.name != "world":
                b.mass = float(b.mass) * float(crowd.mass[j])
                b.inertia = np.asarray(b.inertia) * float(crowd.mass[j])
        root.pos = [float(crowd.line_x[j]), 0.0, LEG_LENGTH]
        frame = crowd_body.add_frame()
        frame.attach_body(root, pre, "")
        # Foot on the walking line under the body's reference position: tendon_length0 = l0;
        # on the deck's body, or on a span on a foot body tied to its modes.
        foot_body = _surface.model_of(kind.name).foot(spec, surface_body, pre, solref, solimp,
                                                      scenario)
        add_leg(spec, foot_body, pre, [float(crowd.line_x[j]), 0.0, 0.0], body.hip, solref,
                solimp)
    # Body-model elements after all leg equalities: equality j is biped j's leg (efc row order).
    for j in range(crowd.groups):
        body.runtime.add_to_spec(spec, prefix(j), float(crowd.mass[j]), list(solref), solimp)
    return spec


@dataclass(frozen=True)
class CrowdMj:
    """A compiled crowd and the indices the engine needs.

    Attributes:
        model: the compiled model.
        surface: the surface's runtime view.
        deck: a span's modes and feet (:class:`mjbridge.mujoco.span.SpanDeck`, biped j's foot
            is foot j), or None.
        mass: (P,) total mass of each biped [m_h].
        hip_site: (P,) site ids of the stance legs' upper ends.
        reach_site: (P,) site ids of the next legs' upper ends (the geometric step end's guard;
            ``hip_site`` unless the body model declares a ``reach`` site).
        foot_site: (P,) site ids of the stance feet (on the surface body).
        leg_tendon: (P,) tendon ids of the legs.
        leg_eq: (P,) equality ids holding the legs at l0.
        root_body: (P,) body id of each biped's root.
        root_qpos: (P, 3) qpos addresses of the root's x, y, z slides.
        root_dof: (P, 3) dof addresses of the root's x, y, z slides.
        com_weight: (P, nbody) mass fractions: ``com = com_weight @ data.xipos`` is each
            biped's centre of mass.
        com_at_zero: (P, 3) centre of mass with the root slides at 0 (the others at qpos0).
    """

    model: mujoco.MjModel
    surface: _surface.Surface
    deck: Any
    mass: np.ndarray
    hip_site: np.ndarray
    reach_site: np.ndarray
    foot_site: np.ndarray
    leg_tendon: np.ndarray
    leg_eq: np.ndarray
    root_body: np.ndarray
    root_qpos: np.ndarray
    root_dof: np.ndarray
    com_weight: np.ndarray
    com_at_zero: np.ndarray

    @property
    def groups(self) -> int:
        """Number of bipeds P."""
        return self.mass.shape[0]


def _id(model: mujoco.MjModel, obj: mujoco.mjtObj, name: str) -> int:
    return name_id(model, obj, name, "crowd")


def _ids(model: mujoco.MjModel, obj: mujoco.mjtObj, names: list[str]) -> np.ndarray:
    """(len(names),) int64 ids (an empty crowd gives an empty index array)."""
    return np.array([_id(model, obj, name) for name in names], dtype=np.int64)


def build(scenario: Scenario, crowd: CrowdModel) -> CrowdMj:
    """Compile ``scenario``'s crowd and collect its indices.

    Args:
        scenario: what to build.
        crowd: the crowd setup's model of the same scenario.
    """
    spec = build_spec(scenario, crowd)
    model = spec.compile()
    body = _bodies.get(scenario.run.body)
    p = crowd.groups
    o = mujoco.mjtObj
    hip = _ids(model, o.mjOBJ_SITE, [f"{prefix(j)}{body.hip}" for j in range(p)])
    reach = _ids(model, o.mjOBJ_SITE, [f"{prefix(j)}{body.reach or body.hip}" for j in range(p)])
    foot = _ids(model, o.mjOBJ_SITE, [f"{prefix(j)}foot" for j in range(p)])
    leg = _ids(model, o.mjOBJ_TENDON, [f"{prefix(j)}leg" for j in range(p)])
    eq = _ids(model, o.mjOBJ_EQUALITY, [f"{prefix(j)}leg_length" for j in range(p)])
    root = _ids(model, o.mjOBJ_BODY, [f"{prefix(j)}{body.root}" for j in range(p)])
    joints = _ids(model, o.mjOBJ_JOINT, [f"{prefix(j)}{a}" for j in range(p)
                                         for a in BIPED_SLIDES]).reshape(p, len(BIPED_SLIDES))
    for j in range(p):
        for k, jid in enumerate(joints[j]):
            axis = np.zeros(3)
            axis[k] = 1.0
            if (model.jnt_type[jid] != mujoco.mjtJoint.mjJNT_SLIDE
                    or not np.allclose(model.jnt_axis[jid], axis)
                    or model.jnt_bodyid[jid] != root[j]):
                raise MjbridgeError(f"biped {j}: its root must translate on x, y, z slides")
    # The feet move at runtime (model.site_pos): a site compiled at its body's origin is marked
    # "same frame" and its site_pos would be ignored.
    model.site_sameframe[foot] = 0
    model.site_sameframe[hip] = 0  # some bodies move their hip site at runtime
    model.site_sameframe[reach] = 0
    # Hold each leg at l0 (data[0] is relative to the compiled reference length).
    model.eq_data[eq, 0] = LEG_LENGTH - model.tendon_length0[leg]
    # Centre-of-mass weights over each biped's subtree.
    weight = np.zeros((p, model.nbody))
    biped_of = {int(b): j for j, b in enumerate(root)}
    for b in range(model.nbody):  # each body in the subtree of every biped root above it
        a = b
        while a > 0:
            if a in biped_of:
                weight[biped_of[a], b] = model.body_mass[b]
            a = int(model.body_parentid[a])
    weight /= weight.sum(axis=1, keepdims=True)
    deck = _surface.model_of(scenario.surface.kind).deck(model, scenario,
                                                         [prefix(j) for j in range(p)])
    if deck is not None and body.name != _bodies.POINT_MASS.name:
        _legs_off_the_feet(model, leg, hip, foot, deck.foot_dof)
        _feet_weigh_as_the_deck(model, foot)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    return CrowdMj(
        model=model,
        surface=_surface.Surface.from_model(model, scenario),
        deck=deck,
        mass=np.array([model.body_subtreemass[b] for b in root]),
        hip_site=hip,
        reach_site=reach,
        foot_site=foot,
        leg_tendon=leg,
        leg_eq=eq,
        root_body=root,
        root_qpos=model.jnt_qposadr[joints].astype(np.int64),
        root_dof=model.jnt_dofadr[joints].astype(np.int64),
        com_weight=weight,
        com_at_zero=weight @ data.xipos,
    )


def _legs_off_the_feet(model: mujoco.MjModel, leg: np.ndarray, hip: np.ndarray,
                       foot: np.ndarray, foot_dof: np.ndarray) -> None:
    """On a span, each leg tendon's inverse weight at qpos0 (``tendon_invweight0``, which sets
    its softness: MuJoCo's R = (1 - d) / d w) without its foot body's slide: that body is
    nearly massless (:mod:`.span`, tied to the modes), so a leg leaning across at qpos0 (a hip
    beside the root, e.g. the pelvis's) would otherwise weigh 1/FOOT_MASS and be ~1e4 times
    softer than on a bridge. The weight is J M^-1 J^T at qpos0 with the feet's columns of J
    zero (what a foot on the deck body gives)."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    for i in range(leg.size):
        jh, jf = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        mujoco.mj_jacSite(model, data, jh, None, int(hip[i]))
        mujoco.mj_jacSite(model, data, jf, None, int(foot[i]))
        u = data.site_xpos[hip[i]] - data.site_xpos[foot[i]]
        row = (u / np.linalg.norm(u)) @ (jh - jf)
        row[foot_dof] = 0.0
        out = np.zeros(model.nv)
        mujoco.mj_solveM(model, data, out.reshape(1, -1), row.reshape(1, -1))
        model.tendon_invweight0[leg[i]] = float(row @ out)


def _feet_weigh_as_the_deck(model: mujoco.MjModel, foot: np.ndarray) -> None:
    """On a span, each foot body's inverse weight at qpos0 (``body_invweight0``) the deck
    body's (the scene's surface body, mode 1). MuJoCo softens a connect equality by the inverse
    weights of its two bodies, so a toe pinned to a span's nearly massless foot body
    (:mod:`.span`, FOOT_MASS = 1e-6 m_h) would be held ~1e6 times more softly than one pinned
    to the deck on a bridge: the pin of a body whose stance leg is a jointed link then lets its
    toe drift off the foot (the ``jointed`` body's stance knee straightened and it fell at
    t = 0.6). Nothing else reads a foot body's weight (the tie and the leg are tendons)."""
    feet = model.site_bodyid[foot]
    deck = int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, _surface.SURFACE_BODY))
    model.body_invweight0[feet] = model.body_invweight0[deck]

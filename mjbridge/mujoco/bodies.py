"""Body models of the MuJoCo engine: what a biped is made of, behind one small interface.

A body model is a :class:`BodyModel` declaration (a frozen dataclass) registered under a name:

* ``mjcf``: its MJCF file in ``models/`` (one biped; the crowd builder attaches it per biped with
  the prefix ``biped{j}/`` and scales every mass and inertia in it by N/P, so the file's masses
  are fractions of one pedestrian and sum to 1);
* ``root``: the body on the three slide joints ``x``, ``y``, ``z`` (earth-frame translation); the
  biped's position and velocity are those of the centre of mass of the root's subtree;
* ``hip``: the site at the upper end of the stance leg. The stance-leg constraint is always the
  builder's spatial tendon ``biped{j}/leg`` from the foot site ``biped{j}/foot`` (on the surface)
  to this site, held at its heel-strike length by the tendon equality ``biped{j}/leg_length``;
  ``runtime`` may add constraints (e.g. a leg link pinned at the foot) and move the hip site;
* ``runtime``: a :class:`BodyRuntime` subclass, the model's hooks into the engine's event loop
  (before every step, at heel strike, extra constraint rows for the impulsive projections);
* ``gait``: how the nominal gait is found: ``"analytic"`` (the point-mass gait of
  :mod:`mjbridge.gait`) or ``"shooting"`` (Newton on the engine's open-loop step map,
  :mod:`mjbridge.mujoco.shooting`);
* ``parameters``: rows ``(name, value, unit, source)`` documenting the model;
* ``k2_factor``, ``k3_factor``: the body's lateral position and velocity gains relative to the
  scenario's k2 and k3, by the one gain rule of every body (:data:`GAIN_RULE`); the engine's
  controller plans with :meth:`BodyModel.gains`.

Adding a model is a new MJCF file plus a declaration passed to :func:`register` (see
``models/README.md``); the engine is not changed.
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numba
import numpy as np

from mjbridge.errors import MjbridgeError
from mjbridge.mujoco.jumps import Rows
from mjbridge.params import Gains

GAIT_METHODS = ("analytic", "shooting")

GAIN_RULE = (
    "A body walks with the paper's gains where they give it the point mass's rigid-ground "
    "stability margin (its step map's largest Floquet multiplier at most the point mass's 0.681 "
    "+ 0.02: paper preset, h = 0.01, MuJoCo engine); where they do not, its lateral position "
    "gain k2 is moved to the value that makes that map most stable (the smallest largest "
    "multiplier over k2, the other gains the paper's). Where no k2 gives the margin, the "
    "lateral velocity gain k3 is raised as well, by the least "
    "step of 0.1 from the paper's 2 at which the most stable k2 (0.05 grid) gives the point "
    "mass's margin within 0.03. A body declares the ratios to the scenario's k2 and k3 "
    "(BodyModel.k2_factor, k3_factor); scripts/body_gains.py measures them.")


class BodyRuntime:
    """Per-crowd hooks of a body model into the MuJoCo engine (the point-mass: no-ops).

    One instance is made per engine crowd (``engine.Crowd``) after compiling. Every hook works on
    ``crowd.m`` / ``crowd.d`` in place.

    Class attributes:
        internal_names: names of the model's internal state coordinates per biped, beyond the
            centre of mass (``CrowdState.body`` columns; the Floquet map's extra coordinates).
        internal_mirror: (len(internal_names),) sign of each under the mirror x -> -x (a step
            to the other side); polar vectors' x components and axial vectors' y, z flip.

    Args:
        crowd: the engine's crowd (model ``m``, data ``d``, compiled indices ``cmj``, feet
            ``foot`` (P, 2), plans ``plan`` (P, 3), ``armed`` (P,), nominal ``gait`` table;
            ``loaded_internal``: the ``CrowdState.body`` being loaded, or None).
    """

    internal_names: tuple[str, ...] = ()
    internal_mirror: tuple[float, ...] = ()

    def __init__(self, crowd):
        self.crowd = crowd

    @classmethod
    def add_to_spec(cls, spec: mujoco.MjSpec, pre: str, mass: float, solref: list[float],
                    solimp: list[float]) -> None:
        """Add per-biped elements to the crowd spec after attaching biped ``pre`` (its foot site
        ``{pre}foot``, leg tendon and leg equality exist already).

        Args:
            spec: the crowd spec.
            pre: the biped's name prefix, e.g. ``biped3/``.
            mass: the biped's mass N/P [m_h] (to scale gains).
            solref, solimp: the leg equality's softness (for constraints of the same kind).
        """

    def load(self) -> None:
        """After the engine has set the roots and feet from an analytic state (before
        ``mj_forward``): set the model's internal joints and re-centre the roots so that each
        biped's centre of mass keeps the state's position and velocity."""

    def before_step(self) -> None:
        """Before every MuJoCo step (controls, applied forces)."""

    def active(self):
        """Context manager around the engine's run loop (``Runner.advance``), for what the
        model needs while MuJoCo integrates it (e.g. a force callback); no-op by default."""
        return contextlib.nullcontext()

    def heel_strike(self, group: list[int]) -> None:
        """After the stepping ``group``'s feet moved to their planned positions, before the
        heel-strike projection (swap stance legs, move hip sites, activate constraints)."""

    def extra_rows(self) -> Rows | np.ndarray | None:
        """(k, nv) Jacobian rows of the model's active constraints besides the leg tendons, or
        None: the heel-strike projection zeroes their rates together with the legs'. Sparse
        (:class:`.jumps.Rows`, e.g. :func:`pin_rows`: O(1) entries per walker's row) or
        dense."""
        return None

    def leg_force(self, tendon_force: np.ndarray) -> np.ndarray:
        """(P,) total normal reaction of each stance foot along its leg axis (foot -> hip),
        compression positive [m_h g], from the leg tendons' forces (P,) [m_h g] (after an
        ``mj_forward``). The engine's leg-force fall test ("leg force < 0") uses this value.

        For the point-mass biped the tendon is the only link between foot and body, so this is
        the tendon force. A model whose other constraints also carry ground reaction (e.g. a
        pinned leg link) adds their force components along the leg axis.
        """
        return tendon_force

    def side(self) -> np.ndarray:
        """(P,) +1 where the stance leg hangs from the right (+x) hip, -1 the left: the sign of
        a swaying nominal gait's lateral terms (all +1 for legs meeting at one hip)."""
        return np.ones(self.crowd.p)

    def internal_state(self) -> np.ndarray | None:
        """(P, len(internal_names)) internal state now (None if the model has none)."""
        return None

    def stats(self) -> dict:
        """Figures the model reports in the result's stats (e.g. its servo's errors)."""
        return {}

    def set_controls(self) -> None:
        """Set the actuators' controls (``d.ctrl``) the model's law gives at the current state,
        MuJoCo's position and velocity stages computed (for :func:`joint_forces`, which may run
        outside the engine's run loop, where a passive-force callback is not installed);
        nothing for a model whose actuators take no controls set at run time."""

    def keep(self, j: int) -> dict:
        """What biped ``j``'s runtime holds besides MuJoCo's state (e.g. which leg or hip is
        in stance), for :meth:`resume` in a rebuilt crowd (individual walkers,
        :meth:`mjbridge.mujoco.engine.Crowd.keep`); nothing for the point mass."""
        return {}

    def resume(self, j: int, kept: dict) -> None:
        """Biped ``j`` of a freshly loaded crowd continues as the biped :meth:`keep` read
        (before the engine writes that biped's MuJoCo joints back)."""

    def take_figures(self, other: BodyRuntime) -> None:
        """Fold into this runtime's figures (:meth:`stats`) those ``other`` (the runtime of a
        walker's one-walker model, :mod:`mjbridge.mujoco.deferred`) counted over the events it
        handled for this crowd; nothing where the crowd's own steps count them all."""


@dataclass(frozen=True)
class BodyModel:
    """Declaration of one body model.

    Attributes:
        name: registry name (``--body NAME``).
        description: one line.
        mjcf: MJCF file name in ``models/``.
        runtime: hooks into the engine loop.
        root: root body (x, y, z slides).
        hip: site at the upper end of the stance leg tendon.
        reach: site at the upper end of the next (swing) leg, where the geometric step end's
            guard ``|site - planned foot| = l0`` is taken; None: ``hip`` (legs meeting at one
            hip). A model with hip width moves it to the swing-side hip.
        gait: ``analytic`` or ``shooting`` (see module docstring).
        parameters: ``(name, value, unit, source)`` rows for ``mjbridge bodies`` and the README.
        step_width: nominal lateral distance between successive feet [l0]. Non-zero: the
            nominal gait sways, stepping to alternate sides (a model with hip width); it is
            solved by shooting with its lateral and internal states (mirrored each step), the
            controller senses errors from it, and its Floquet map is the stride map.
        k2_factor: the body's lateral position gain relative to the scenario's k2 [1], found by
            :data:`GAIN_RULE` (``scripts/body_gains.py``); 1 for the point mass.
        k3_factor: likewise its lateral velocity gain relative to the scenario's k3 [1].
        links_drawn: the model's own geoms draw its legs (leg links with joints), so videos
            draw no leg lines for it (:mod:`mjbridge.render`).
        spec_edit: a change made to each biped's spec after its MJCF is read (None: the file
            as it is); :meth:`massless` variants use it.
        massless_edit: the spec edit that makes the model's extra parts (beyond the point
            mass at the hip) massless and rigid, so that it is the point mass; None for the
            point mass itself.
        massless_fields: the declaration's changes that go with it (e.g. no step width).
    """

    name: str
    description: str
    mjcf: str
    runtime: type[BodyRuntime] = BodyRuntime
    root: str = "body"
    hip: str = "hip"
    reach: str | None = None
    gait: str = "analytic"
    parameters: tuple[tuple[str, str, str, str], ...] = field(default_factory=tuple)
    step_width: float = 0.0
    k2_factor: float = 1.0
    k3_factor: float = 1.0
    links_drawn: bool = False
    spec_edit: Callable[[mujoco.MjSpec], None] | None = None
    massless_edit: Callable[[mujoco.MjSpec], None] | None = None
    massless_fields: tuple[tuple[str, object], ...] = ()

    def __post_init__(self):
        if self.gait not in GAIT_METHODS:
            raise MjbridgeError(f"body {self.name!r}: gait must be one of {GAIT_METHODS}")
        if self.step_width and self.gait != "shooting":
            raise MjbridgeError(f"body {self.name!r}: a swaying gait (step_width > 0) is found "
                                "by shooting")

    def gains(self, gains: Gains) -> Gains:
        """The gains this body walks with: the scenario's, its k2 times ``k2_factor`` and its k3
        times ``k3_factor``."""
        if self.k2_factor == 1.0 and self.k3_factor == 1.0:
            return gains
        return dataclasses.replace(gains, k2=gains.k2 * self.k2_factor,
                                   k3=gains.k3 * self.k3_factor)

    def massless(self) -> BodyModel:
        """This model with its extra parts massless and rigid (``massless_edit``): the point
        mass in another body's machinery, for cross-checks (registered as ``NAME/massless``;
        it walks the point mass's analytic gait with the paper's gains).

        Raises:
            MjbridgeError: the model has no such reduction (the point mass).
        """
        if self.massless_edit is None:
            raise MjbridgeError(f"body {self.name!r} has no massless reduction")
        variant = dataclasses.replace(
            self, name=f"{self.name}/massless",
            description=f"{self.name} with its extra parts massless and rigid (a cross-check)",
            spec_edit=self.massless_edit, massless_edit=None, massless_fields=(),
            gait="analytic", k2_factor=1.0, k3_factor=1.0, **dict(self.massless_fields))
        return register(variant)

    @property
    def sways(self) -> bool:
        """True if the nominal gait steps to alternate sides (``step_width`` > 0)."""
        return self.step_width > 0.0


_REGISTRY: dict[str, BodyModel] = {}


def register(body: BodyModel) -> BodyModel:
    """Add a body model to the registry (a name may be registered once)."""
    if body.name in _REGISTRY and _REGISTRY[body.name] != body:
        raise MjbridgeError(f"a body model named {body.name!r} is already registered")
    _REGISTRY[body.name] = body
    return body


def names() -> tuple[str, ...]:
    """Names of the registered body models."""
    return tuple(_REGISTRY)


def get(name: str) -> BodyModel:
    """The body model registered as ``name``.

    Raises:
        MjbridgeError: unknown name (the message lists the known ones).
    """
    try:
        return _REGISTRY[name]
    except KeyError:
        raise MjbridgeError(f"unknown body model {name!r}; have {', '.join(_REGISTRY)}") from None


def checkpointed(runtime: type[BodyRuntime]) -> tuple[str, ...] | None:
    """The attributes of a body runtime that carry its state from one step of a run to the next
    (arrays written in place, or scalars), which a checkpoint saves besides MuJoCo's state and
    model arrays (:meth:`mjbridge.mujoco.engine.Crowd.checkpoint`): none for
    :class:`BodyRuntime` itself (the point mass); for a subclass the names it declares in its
    own ``CHECKPOINTED``, or None where it declares none (its runs cannot checkpoint: an
    inherited list would miss the state it adds)."""
    if runtime is BodyRuntime:
        return ()
    return vars(runtime).get("CHECKPOINTED")


def is_default(hook, name: str) -> bool:
    """True if the bound ``hook`` is :class:`BodyRuntime`'s own no-op ``name`` (not overridden),
    so the engine may skip calling it."""
    return getattr(type(hook.__self__), name) is getattr(BodyRuntime, name)


POINT_MASS = register(BodyModel(
    name="point-mass",
    description="the paper's biped: a point mass on massless telescoping legs",
    mjcf="biped.xml",
    parameters=(("body mass", "1", "m_h", "paper (all mass at the hip)"),
                ("leg length l0", "1", "l0", "paper SI S7"),),
))


# ---------------------------------------------------------------------- helpers for runtimes
def recentre(crowd, com_target: np.ndarray, vel_target: np.ndarray) -> None:
    """Shift every root so its subtree's centre of mass has the target position and velocity.

    Args:
        crowd: the engine crowd (its data is updated in place; positions and velocities current).
        com_target: (P, 3) centre-of-mass positions [l0].
        vel_target: (P, 3) centre-of-mass velocities [sqrt(g l0)].
    """
    m, d, c = crowd.m, crowd.d, crowd.cmj
    for _ in range(2):  # the COM is linear in the root slides: one correction is exact
        mujoco.mj_forward(m, d)
        mujoco.mj_subtreeVel(m, d)
        com = d.subtree_com[c.root_body]
        vel = d.subtree_linvel[c.root_body]
        for j in range(crowd.p):
            d.qpos[c.root_qpos[j]] += com_target[j] - com[j]
            d.qvel[c.root_dof[j]] += vel_target[j] - vel[j]
    mujoco.mj_forward(m, d)
    # Round-off must not put a centre of mass that was on a section (y = foot y) just behind
    # it, or the mid-stance / section guard would fire again at once: never fall short in y.
    for j in range(crowd.p):
        short = com_target[j, 1] - d.subtree_com[c.root_body[j], 1]
        if short > 0.0:
            d.qpos[c.root_qpos[j, 1]] += short + 4e-16 * (1.0 + abs(com_target[j, 1]))
    mujoco.mj_forward(m, d)


@dataclass(frozen=True)
class JointLayout:
    """Where a compiled crowd keeps its bipeds' joints besides the root's slides (the joint
    states a result saves: :data:`mjbridge.layout.MEMBERS` ``joint_pos``, ``joint_vel``).

    Attributes:
        qpos: (P, Q) qpos addresses of each biped's joint positions, in the MJCF's joint order.
        dof: (P, V) qvel addresses of their rates.
        names: ``(positions, velocities)``: the columns' names, the joint's name without the
            biped prefix (``joint`` for a hinge or slide; ``joint:qw`` .. ``joint:qz`` and
            ``joint:wx`` .. ``joint:wz`` for a ball joint's quaternion and angular velocity).
    """

    qpos: np.ndarray
    dof: np.ndarray
    names: tuple[tuple[str, ...], tuple[str, ...]]

    @property
    def empty(self) -> bool:
        """True for a body without joints besides its root's slides (the point mass)."""
        return self.qpos.shape[1] == 0 and self.dof.shape[1] == 0


def joint_forces(crowd) -> np.ndarray:
    """(P, V) the actuators' generalized forces on each biped's saved joint rates
    (:class:`JointLayout` ``dof``; MuJoCo ``qfrc_actuator``) at the current state, per
    pedestrian (divided by each biped's mass): what a result saves as ``joint_force``.

    Runs MuJoCo's position, velocity and actuation stages and the model's control law
    (:meth:`BodyRuntime.set_controls`) on the current state; everything they write the next
    ``mj_step`` or ``mj_forward`` computes again from the same state, so a run that records
    them follows the trajectory it follows without. A model without actuators gives zeros.
    """
    m, d, dof = crowd.m, crowd.d, crowd.joints.dof
    if m.nu == 0:
        return np.zeros(dof.shape)
    mujoco.mj_fwdPosition(m, d)
    mujoco.mj_fwdVelocity(m, d)
    crowd.body_runtime.set_controls()
    mujoco.mj_fwdActuation(m, d)
    return d.qfrc_actuator[dof] / np.asarray(crowd.cmj.mass, dtype=float)[:, None]


ROOT_SLIDES = ("x", "y", "z")  # the root's joints (not saved as joint states)
_BALL_POS, _BALL_VEL = ("qw", "qx", "qy", "qz"), ("wx", "wy", "wz")


def joint_layout(m: mujoco.MjModel, p: int, prefixes: list[str] | None = None,
                 root: str = "body") -> JointLayout:
    """The :class:`JointLayout` of a compiled crowd of ``p`` bipeds (prefixes ``biped{j}/``, or
    ``prefixes``: ``[""]`` for one body model's MJCF compiled alone): the joints of each
    biped's root body ``root`` and its descendants (not, e.g., a span's foot body of the biped).

    Raises:
        MjbridgeError: a joint type other than hinge, slide and ball (a free joint has no
            place under a root on slides), or bipeds with different joints.
    """
    t = mujoco.mjtJoint
    qpos, dof, names = [], [], None
    pres = [f"biped{j}/" if prefixes is None else prefixes[j] for j in range(p)]
    every = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, i) or "" for i in range(m.njnt)]
    # each prefix's joints (a name's first "/" ends its prefix), in joint order; a prefix
    # without one ("" for a body compiled alone) is matched against every joint
    grouped: dict[str, list[int]] = {}
    for i, name in enumerate(every):
        if "/" in name:
            grouped.setdefault(name[:name.index("/") + 1], []).append(i)
    for j in range(p):
        pre = pres[j]
        top = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"{pre}{root}")
        qa, da, pos_names, vel_names = [], [], [], []
        mine = (grouped.get(pre, []) if pre.count("/") == 1 and pre.endswith("/")
                else range(m.njnt))
        for i in mine:
            name = every[i]
            if (not name.startswith(pre) or name[len(pre):] in ROOT_SLIDES
                    or not in_subtree(m, int(m.jnt_bodyid[i]), top)):
                continue
            short, kind = name[len(pre):], int(m.jnt_type[i])
            q0, d0 = int(m.jnt_qposadr[i]), int(m.jnt_dofadr[i])
            if kind in (int(t.mjJNT_HINGE), int(t.mjJNT_SLIDE)):
                qa.append(q0)
                da.append(d0)
                pos_names.append(short)
                vel_names.append(short)
            elif kind == int(t.mjJNT_BALL):
                qa += range(q0, q0 + 4)
                da += range(d0, d0 + 3)
                pos_names += [f"{short}:{c}" for c in _BALL_POS]
                vel_names += [f"{short}:{c}" for c in _BALL_VEL]
            else:
                raise MjbridgeError(f"joint {name!r}: a body model's joints are hinges, slides "
                                    "and ball joints")
        if names is None:
            names = (tuple(pos_names), tuple(vel_names))
        elif names != (tuple(pos_names), tuple(vel_names)):
            raise MjbridgeError("the bipeds of a crowd have different joints")
        qpos.append(qa)
        dof.append(da)
    if names is None:
        names = ((), ())
    return JointLayout(np.array(qpos, dtype=np.int64).reshape(p, len(names[0])),
                       np.array(dof, dtype=np.int64).reshape(p, len(names[1])), names)


def deck_under_foot(crowd, j: int) -> tuple[float, float]:
    """The surface's lateral displacement and velocity under biped ``j``'s stance foot [l0,
    sqrt(g l0)]: on a bridge or the ground the surface's X and Xdot; on a span the deck's at
    the stance foot's span position, sum_k phi_k(u) (q_k, qdot_k), where its foot body is tied
    (:mod:`mjbridge.mujoco.span`)."""
    if crowd.deck is None:
        return crowd.cmj.surface.state(crowd.d)
    x, xd = crowd.deck.deck(crowd.d, crowd.deck.coef[j])
    return float(x), float(xd)


def in_subtree(m: mujoco.MjModel, body: int, top: int) -> bool:
    """Whether ``body`` is ``top`` or one of its descendants."""
    while body > 0:
        if body == top:
            return True
        body = int(m.body_parentid[body])
    return False


def site_jacobian(m: mujoco.MjModel, d: mujoco.MjData, site: int) -> np.ndarray:
    """(3, nv) translational Jacobian of a site (positions computed)."""
    jac = np.zeros((3, m.nv))
    mujoco.mj_jacSite(m, d, jac, None, site)
    return jac


_jit = numba.njit(cache=True, fastmath=False)
# an equality's constraint rows (``efc_type``), as a plain integer: numpy compares an array with
# the binding's enum element by element in Python
_EQUALITY = int(mujoco.mjtConstraint.mjCNSTR_EQUALITY)


@_jit
def _chain(site, site_bodyid, body_dofnum, body_dofadr, body_parentid, dof_parentid, out):
    """The dofs that move ``site`` (its body's and its ancestors', MuJoCo's dof tree), last
    first, into ``out``; returns ``(body, count)``, ``body`` the site's first ancestor with
    dofs (0 where none moves it)."""
    b = site_bodyid[site]
    while b > 0 and body_dofnum[b] == 0:
        b = body_parentid[b]
    n = 0
    if b > 0:
        i = body_dofadr[b] + body_dofnum[b] - 1
        while i >= 0:
            out[n] = i
            n += 1
            i = dof_parentid[i]
    return b, n


@_jit
def _column(cdof, i, off, r):
    """Row ``r`` of a point's translational Jacobian in column ``i``: dof ``i``'s linear motion
    plus its angular motion crossed with the point's offset ``off`` from its tree's centre of
    mass (``mj_jac``'s arithmetic)."""
    if r == 0:
        return cdof[i, 3] + (cdof[i, 1] * off[2] - cdof[i, 2] * off[1])
    if r == 1:
        return cdof[i, 4] + (cdof[i, 2] * off[0] - cdof[i, 0] * off[2])
    return cdof[i, 5] + (cdof[i, 0] * off[1] - cdof[i, 1] * off[0])


@_jit
def _pin_rows(tops, bottoms, site_bodyid, body_dofnum, body_dofadr, body_parentid, body_rootid,
              dof_parentid, site_xpos, subtree_com, cdof, nv):
    """Sparse rows (:class:`.jumps.Rows`' arrays) of ``J(tops[p]) - J(bottoms[p])``, three
    per pair, each site's translational Jacobian over the dofs of its own chain only."""
    npair = tops.shape[0]
    ca = np.empty(nv, dtype=np.int64)
    cb = np.empty(nv, dtype=np.int64)
    cap = 0
    for p in range(npair):
        _, na = _chain(tops[p], site_bodyid, body_dofnum, body_dofadr, body_parentid,
                       dof_parentid, ca)
        _, nb = _chain(bottoms[p], site_bodyid, body_dofnum, body_dofadr, body_parentid,
                       dof_parentid, cb)
        cap += 3 * (na + nb)
    ptr = np.zeros(3 * npair + 1, dtype=np.int64)
    cols = np.empty(cap, dtype=np.int64)
    vals = np.empty(cap)
    offa = np.empty(3)
    offb = np.empty(3)
    a = 0
    for p in range(npair):
        ba, na = _chain(tops[p], site_bodyid, body_dofnum, body_dofadr, body_parentid,
                        dof_parentid, ca)
        bb, nb = _chain(bottoms[p], site_bodyid, body_dofnum, body_dofadr, body_parentid,
                        dof_parentid, cb)
        for x in range(3):
            offa[x] = site_xpos[tops[p], x] - subtree_com[body_rootid[ba], x]
            offb[x] = site_xpos[bottoms[p], x] - subtree_com[body_rootid[bb], x]
        for r in range(3):
            ia, ib = na - 1, nb - 1  # the chains' dofs ascending, merged
            while ia >= 0 or ib >= 0:
                if ib < 0 or (ia >= 0 and ca[ia] < cb[ib]):
                    c = ca[ia]
                    v = _column(cdof, c, offa, r) - 0.0
                    ia -= 1
                elif ia < 0 or cb[ib] < ca[ia]:
                    c = cb[ib]
                    v = 0.0 - _column(cdof, c, offb, r)
                    ib -= 1
                else:
                    c = ca[ia]
                    v = _column(cdof, c, offa, r) - _column(cdof, c, offb, r)
                    ia -= 1
                    ib -= 1
                if v != 0.0:
                    cols[a] = c
                    vals[a] = v
                    a += 1
            ptr[3 * p + r + 1] = a
    return ptr, cols[:a].copy(), vals[:a].copy()


def pin_rows(m: mujoco.MjModel, d: mujoco.MjData, tops: np.ndarray,
             bottoms: np.ndarray) -> Rows:
    """(3k, nv) sparse rows of the sites' relative translational Jacobians ``J(tops[p]) -
    J(bottoms[p])`` (positions computed): a pin's (a connect equality's) constraint rows.
    Each site's columns are those of its own kinematic chain, as MuJoCo's ``mj_jacSite``
    computes them (its other columns are zero), so a walker's rows cost O(1) in the crowd
    where a dense one costs nv."""
    ptr, cols, vals = _pin_rows(
        np.ascontiguousarray(tops, dtype=np.int64), np.ascontiguousarray(bottoms, dtype=np.int64),
        m.site_bodyid, m.body_dofnum, m.body_dofadr, m.body_parentid, m.body_rootid,
        m.dof_parentid, d.site_xpos, d.subtree_com, d.cdof, m.nv)
    return Rows(ptr, cols, vals, m.nv)


def com_velocity(crowd, j: int) -> np.ndarray:
    """(3,) biped ``j``'s centre-of-mass velocity now [sqrt(g l0)]: its whole body's momentum
    per unit mass (kinematics run here)."""
    m, d = crowd.m, crowd.d
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    mujoco.mj_comVel(m, d)
    mujoco.mj_subtreeVel(m, d)
    return d.subtree_linvel[crowd.cmj.root_body[j]].copy()


def keep_momentum(crowd, j: int, before: np.ndarray) -> None:
    """After a landing placement has moved biped ``j``'s links with their joint rates kept
    (which changes what those rates mean in the world), give it back its centre-of-mass
    velocity ``before`` (:func:`com_velocity`) by its root's rate: the placement is no force,
    so it must not change the biped's momentum (the heel strike's projection then exchanges
    momentum with the deck, equal and opposite, as the point mass's jump does)."""
    dof = crowd.cmj.root_dof[j]
    crowd.d.qvel[dof] += before - com_velocity(crowd, j)


def pin_toe_rates(crowd, j: int, toe: int, dofs: np.ndarray) -> None:
    """Set biped ``j``'s stance-leg joint rates ``dofs`` so that its toe site ``toe`` moves with
    its (moving) foot site: the pinned foot's velocity constraint, solved for that leg's joints
    with the other rates held (for a body whose stance leg is a pinned multi-joint link).

    Needs the positions computed (``mj_kinematics`` and ``mj_comPos``, as ``mj_forward`` leaves
    them) and nothing that depends on velocities, so a loop over the walkers that changes only
    rates computes them once, not once per walker."""
    m, d = crowd.m, crowd.d
    jt = site_jacobian(m, d, toe)
    jf = site_jacobian(m, d, crowd.cmj.foot_site[j])
    d.qvel[dofs] = 0.0
    rel = (jt - jf) @ d.qvel
    try:
        d.qvel[dofs] = np.linalg.solve(jt[:, dofs], -rel)
    except np.linalg.LinAlgError as exc:
        joints = ", ".join(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, int(m.dof_jntid[i]))
                           for i in dofs)
        raise MjbridgeError(
            f"the {crowd.scenario.run.body} body on the mujoco engine at t = {d.time:.6g}: "
            f"biped {j}'s toe site {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SITE, toe)}'s "
            f"Jacobian over its stance leg's joints ({joints}) is singular (numpy: {exc}), so "
            "the rates that pin the toe to its foot have no unique solution") from None


def pinned_leg_force(crowd, tendon_force: np.ndarray, pins) -> np.ndarray:
    """Total normal reaction of each stance foot along its leg [m_h g]: the leg tendon's force
    plus the stance pin's (equality ``pins[j]``) projected on the unit vector from the foot to
    the hip (needs ``mj_forward``).

    The pin (a connect equality, toe minus foot) reports its force as the world-frame force on
    the toe; the tendon's pushes the hip away from the foot along that unit vector. Their sum
    along it is the ground's normal push on the biped along its leg.
    """
    d, c = crowd.d, crowd.cmj
    total = np.array(tendon_force, dtype=float)
    pins = np.asarray(pins, dtype=np.int64)
    rows = np.flatnonzero(d.efc_type[:d.nefc] == _EQUALITY)
    ids = d.efc_id[rows]
    # each equality's rows (a connect's three are consecutive), looked up once for all pins
    neq = crowd.m.neq
    count = np.bincount(ids, minlength=neq)
    first = np.full(neq, -1, dtype=np.int64)
    first[ids[::-1]] = rows[::-1]
    js = np.flatnonzero(count[pins] == 3)
    f = d.efc_force[first[pins[js]][:, None] + np.arange(3)]
    u = d.site_xpos[c.hip_site[js]] - d.site_xpos[c.foot_site[js]]
    total[js] += ((f[:, 0] * u[:, 0] + f[:, 1] * u[:, 1] + f[:, 2] * u[:, 2])
                  / np.sqrt(u[:, 0] * u[:, 0] + u[:, 1] * u[:, 1] + u[:, 2] * u[:, 2]))
    return total

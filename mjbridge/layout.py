"""The layout of a saved result (``.npz``): one declarative description of its members.

:data:`MEMBERS` names every array a result file holds, its dtype, its shape in terms of the
run's sizes (:class:`Sizes`), its rule for NaN and which crowds carry it.
:meth:`mjbridge.result.Result.save` writes exactly these members and checks what it writes
against them before the file appears;
:meth:`mjbridge.result.Result.load` reads them and applies the same checks (:func:`check`), so
a file mjbridge writes is a file it reads, and a file it reads is one it could have written.

Sizes (``Sizes``): S samples, F footstep rows, P simulated walkers (biped groups, or one per
individual walker), K lateral modes of a span (1 on the other surfaces), Q and V a body model's
joint positions and rates per walker (its joints besides the root's slides: MuJoCo's ``qpos``
and ``qvel`` widths; 0 for the point mass). NaN rules:

- ``finite``: every value a finite number;
- ``walker rows``: each walker's row (the last axis; in ``final_state`` the walker's six slots)
  is all numbers or all NaN, never infinite; a NaN row is a walker off the deck (an individual
  walker before its arrival, after its departure or its fall; in ``final_state`` also a P
  group's walker that fell, whose state at its fall is not a walking state). Which rows may be
  NaN is checked against the crowd's schedule and falls by :mod:`mjbridge.result`;
  ``final_state``'s deck entries are finite;
- ``time or NaN``: finite non-negative times, NaN where the event did not happen;
- ``flags``: booleans (no NaN rule).

Joint states: a result of a body model other than the point mass (``run.body``) carries
``joint_pos`` and ``joint_vel``, whose columns the metadata names (``joints``: ``{"positions":
[...], "velocities": [...]}``, :func:`check_joint_names`), and from version 4 on
``joint_force``, the body's actuators' generalized forces on the same coordinates as
``joint_vel`` (so that ``joint_force * joint_vel`` is each joint's mechanical power); no other
result may.

Format versions: version 4 added ``joint_force`` (required of a body model's result from
version 4 on, absent before: a member carries the first version that holds it,
:attr:`Member.since`). Version 3 added the joint states (required of a body model's result from
version 3 on; a version 1 or 2 file of a body model, which has none, is refused by name).
Version 1 had the same members and rules as version 2 but for one: a P group's
``final_state`` rows were all numbers. Version 2 lets the row of a P group that fell be NaN (a
lateral walker's state at its fall is partly undefined: its next footfall). Both are read (a
version 1 file that holds a partly NaN row, written by the lateral models' falls then, is
refused by the row rule, as it was by version 1's reader); other versions are refused by name
(:func:`check_version`).

This module is data: it imports nothing of mjbridge but its errors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjbridge.errors import ResultError

FORMAT_VERSION = 4
READABLE_VERSIONS = (1, 2, 3, 4)
JOINTS_SINCE = 3  # the first version that saves a body model's joint states
JOINT_FORCES_SINCE = 4  # the first version that saves its actuators' joint forces

FOOTSTEP_COLUMNS = ("time", "biped", "foot_x", "foot_y", "push_off", "heel_strike",
                    "push_work", "heel_work", "push_lateral", "heel_lateral", "extra_pos_work",
                    "extra_neg_work")
STATE_SLOTS = 6  # per-walker entries of final_state

FINITE, ROWS, TIMES, FLAGS = "finite", "walker rows", "time or NaN", "flags"
ALWAYS, INDIVIDUAL, SPAN, BODY = ("every crowd", "individual walkers", "a span",
                                  "a body model with joints")
REQUIRED, OPTIONAL = "required", "optional"
TEXT = ("scenario", "meta")  # JSON text scalars: the scenario and the metadata


@dataclass(frozen=True)
class Sizes:
    """The sizes a result's shapes are written in."""

    S: int  # samples
    F: int  # footstep rows
    P: int  # simulated walkers
    K: int = 1  # lateral modes (a span's; 1 elsewhere)
    J: int = 0  # a span's tuned mass dampers
    Q: int = 0  # a body model's joint positions per walker
    V: int = 0  # its joint rates per walker

    def dim(self, token: str | int) -> int:
        """One dimension of :data:`MEMBERS`' shapes: a size, a number, ``C`` (the footstep
        table's columns) or ``X`` (``final_state``: deck ``(X, Xdot)`` or mode 1's, six slots
        per walker, then modes 2..K's ``(q_k, qdot_k)``, then the TMDs' ``(x_j, xdot_j)``)."""
        if isinstance(token, int):
            return token
        if token == "C":
            return len(FOOTSTEP_COLUMNS)
        if token == "X":
            return 2 + STATE_SLOTS * self.P + 2 * (self.K - 1) + 2 * self.J
        return int(getattr(self, token))


@dataclass(frozen=True)
class Member:
    """One array of a result file.

    Attributes:
        name: the member's name (the Result attribute of the same name).
        dtype: its numpy dtype.
        shape: its shape, in :class:`Sizes`' dimensions.
        nan: its NaN rule (module docstring).
        carried: which crowds carry it (``every crowd``, ``individual walkers``, ``a span``,
            ``a body model with joints``); no other crowd's file may.
        need: ``required`` of the crowds that carry it, or ``optional``.
        doc: what it holds, with units.
        since: the first format version that holds it (a file of an older version may not).
    """

    name: str
    dtype: str
    shape: tuple[str | int, ...]
    nan: str
    carried: str = ALWAYS
    need: str = REQUIRED
    doc: str = ""
    since: int = 1

    def shape_for(self, sizes: Sizes) -> tuple[int, ...]:
        return tuple(sizes.dim(d) for d in self.shape)


MEMBERS: tuple[Member, ...] = (
    Member("t", "<f8", ("S",), FINITE, doc="sample times [sqrt(l0/g)]"),
    Member("bridge_x", "<f8", ("S",), FINITE, doc="surface displacement [l0]"),
    Member("bridge_v", "<f8", ("S",), FINITE, doc="surface velocity [sqrt(g l0)]"),
    Member("body", "<f8", ("S", "P", 6), ROWS, doc="body (x, y, z, xdot, ydot, zdot)"),
    Member("foot", "<f8", ("S", "P", 2), ROWS, doc="stance foot (x, y), surface frame [l0]"),
    Member("next_foot", "<f8", ("S", "P", 2), ROWS, doc="planned next foot [l0]"),
    Member("planned", "|b1", ("S", "P"), FLAGS, doc="whether the next foot was planned"),
    Member("footsteps", "<f8", ("F", "C"), FINITE, doc="one row per step (FOOTSTEP_COLUMNS)"),
    Member("step_frequencies", "<f8", ("P",), FINITE, doc="[1/time unit]"),
    Member("step_lengths", "<f8", ("P",), FINITE, doc="[l0]"),
    Member("masses", "<f8", ("P",), FINITE, doc="[m_h]"),
    Member("line_x", "<f8", ("P",), FINITE, doc="walking lines, surface frame [l0]"),
    Member("extra_leg_work", "<f8", ("P", 2), FINITE, doc="[g l0]"),
    Member("final_state", "<f8", ("X",), ROWS, doc="state at end_time"),
    Member("arrival_times", "<f8", ("P",), FINITE, INDIVIDUAL,
           doc="when each walker stepped onto the deck [sqrt(l0/g)]"),
    Member("departure_times", "<f8", ("P",), TIMES, INDIVIDUAL, OPTIONAL,
           doc="when each walker left by the departure schedule, NaN: it did not"),
    Member("modes", "<f8", ("S", "K", 2), FINITE, SPAN,
           doc="each mode's coordinate [l0] and rate [sqrt(g l0)]"),
    Member("joint_pos", "<f8", ("S", "P", "Q"), ROWS, BODY,
           doc="the body model's joint positions (MuJoCo qpos: hinges [rad], slides [l0], a "
               "ball joint's unit quaternion w, x, y, z), columns meta joints.positions"),
    Member("joint_vel", "<f8", ("S", "P", "V"), ROWS, BODY,
           doc="its joint rates (MuJoCo qvel: [rad / time unit], [sqrt(g l0)], a ball joint's "
               "angular velocity in its body frame), columns meta joints.velocities"),
    Member("joint_force", "<f8", ("S", "P", "V"), ROWS, BODY, since=JOINT_FORCES_SINCE,
           doc="its actuators' generalized forces on those coordinates per pedestrian (MuJoCo "
               "qfrc_actuator / the walker's mass: hinge torques [m_h g l0 / m_h], slide "
               "forces [g]; 0 on a coordinate no actuator drives), columns meta "
               "joints.velocities"),
)
BY_NAME = {m.name: m for m in MEMBERS}


def carried(member: Member, individual: bool, span: bool, jointed: bool = False) -> bool:
    """Whether a crowd (individual walkers or P groups, on a span or not, of a body model with
    joints or not) carries ``member``."""
    return {ALWAYS: True, INDIVIDUAL: individual, SPAN: span, BODY: jointed}[member.carried]


def members_for(individual: bool, span: bool, jointed: bool = False,
                version: int = FORMAT_VERSION) -> tuple[Member, ...]:
    """The members such a crowd's file of format ``version`` may hold."""
    return tuple(m for m in MEMBERS
                 if carried(m, individual, span, jointed) and m.since <= version)


def check_joint_names(names) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The metadata's ``joints`` (``{"positions": [...], "velocities": [...]}``, the columns of
    ``joint_pos`` and ``joint_vel``) as two tuples of names.

    Raises:
        ResultError: not that shape, or names that are empty or repeated.
    """
    if not (isinstance(names, dict) and set(names) == {"positions", "velocities"}):
        raise ResultError('metadata joints must be {"positions": [...], "velocities": [...]}')
    out = []
    for key in ("positions", "velocities"):
        cols = names[key]
        if not (isinstance(cols, list) and all(isinstance(c, str) and c for c in cols)
                and len(set(cols)) == len(cols)):
            raise ResultError(f"metadata joints.{key} must be a list of distinct names")
        out.append(tuple(cols))
    return out[0], out[1]


def check_version(version) -> int:
    """The file's format version, if this mjbridge reads it.

    Raises:
        ResultError: a version it does not read, named.
    """
    if isinstance(version, bool) or not isinstance(version, int):
        raise ResultError(f"format version {version!r} is not a format version number")
    if version not in READABLE_VERSIONS:
        newer = " (written by a newer mjbridge)" if version > FORMAT_VERSION else ""
        raise ResultError(f"format version {version}{newer}; this mjbridge reads format "
                          f"versions {', '.join(map(str, READABLE_VERSIONS))}")
    return version


def walker_rows(name: str, a: np.ndarray, p: int) -> np.ndarray:
    """The per-walker rows of a ``walker rows`` member: (..., P, width)."""
    if name == "final_state":
        return a[2:2 + STATE_SLOTS * p].reshape(p, STATE_SLOTS)
    return a


def check(arrays: dict[str, np.ndarray], sizes: Sizes, individual: bool, span: bool,
          jointed: bool = False, version: int = FORMAT_VERSION) -> None:
    """Check ``arrays`` against :data:`MEMBERS`: which are there, dtypes, shapes, NaN rules
    (``jointed``: a body model's result, which carries its joint states; ``version``: the
    file's format version, which says which members it holds).

    Raises:
        ResultError: the first difference, in one line naming the member.
    """
    allowed = members_for(individual, span, jointed, version)
    names = {m.name for m in allowed}
    crowd = "individual walkers" if individual else "P groups"
    for key in arrays:
        if key not in names:
            member = BY_NAME.get(key)
            if member is not None and member.since > version:
                raise ResultError(f"{key} in a format version {version} file (it is saved "
                                  f"from version {member.since} on)")
            where = member.carried if member is not None else None
            raise ResultError(f"{key} saved for {crowd}{' off a span' if not span else ''}"
                              f"{' of the point mass' if not jointed else ''}"
                              + (f" (only {where} carry it)" if where else
                                 " (not a member of a result)"))
    for m in allowed:
        if m.name not in arrays:
            if m.need == REQUIRED:
                body = " (a body model with joints)" if m.carried == BODY else ""
                raise ResultError(f"a result of {crowd}{' on a span' if span else ''} without "
                                  f"{m.name}{body}")
            continue
        a = arrays[m.name]
        want = m.shape_for(sizes)
        if a.dtype != np.dtype(m.dtype):
            raise ResultError(f"{m.name} has dtype {a.dtype}, expected {np.dtype(m.dtype)}")
        if a.shape != want:
            raise ResultError(f"{m.name} has shape {a.shape}, expected {want} (S = {sizes.S} "
                              f"samples, F = {sizes.F} footsteps, P = {sizes.P} walkers, K = "
                              f"{sizes.K} modes, Q = {sizes.Q} and V = {sizes.V} joint "
                              "coordinates)")
        _check_nan(m, a, sizes)


def _check_nan(m: Member, a: np.ndarray, sizes: Sizes) -> None:
    if m.nan == FLAGS:
        return
    if m.nan == FINITE:
        if not np.isfinite(a).all():
            raise ResultError(f"{m.name} holds non-finite values (NaN or infinity)")
        return
    if np.isinf(a).any():
        raise ResultError(f"{m.name} holds infinite values")
    if m.nan == TIMES:
        if np.any(a[np.isfinite(a)] < 0):
            raise ResultError(f"{m.name} must be non-negative times (NaN: did not happen)")
        return
    nan = np.isnan(walker_rows(m.name, a, sizes.P))
    if nan.shape[-1] == 0:  # rows of no coordinates (a body model without joints)
        return
    if not np.array_equal(nan.any(axis=-1), nan.all(axis=-1)):
        raise ResultError(f"{m.name}: a walker's row must be all numbers (on the deck) or all "
                          "NaN (off it)")
    if m.name == "final_state":
        deck = np.concatenate([a[:2], a[2 + STATE_SLOTS * sizes.P:]])
        if not np.isfinite(deck).all():
            raise ResultError("final_state: the deck's state holds NaN")

"""MuJoCo's C library called from compiled code: the engine's quiet-step loop in one call.

Between events the engine's step is always the same: save the full physics state, set the
timestep, ``mj_step``, put the treadmill on its sinusoid, ``mj_kinematics``, ``mj_comPos``,
``mj_comVel`` and the guard scanner (:func:`mjbridge.mujoco.kernels.scan_addressed`).
:func:`quiet_steps` runs that loop compiled, calling ``libmujoco`` directly through its function
addresses, until a step needs the Python layer (a guard, a low leg force or a stall flagged by
the scanner, a sample time) or the stop time is reached; the Python loop of
:meth:`mjbridge.mujoco.engine.Runner.advance` does exactly the same, call by call, so both give
the same trajectory to the last bit.

What the loop needs from MuJoCo is taken from what MuJoCo publishes and checked (:func:`bind`):

* the shared library the bindings loaded (``libmujoco.so.*``, found in this process's memory map
  or beside the ``mujoco`` package) and its functions' addresses, through :mod:`ctypes`; each
  function's C declaration (``mujoco.introspect.functions``, generated from the headers shipped
  in the wheel) must be the one its compiled call is written for (:data:`DECLARATIONS`);
* the byte offsets of ``mjData.time``, ``mjData.efc_force`` (the constraint arrays live on
  MuJoCo's arena and move between steps) and ``mjModel.opt.timestep``, laid out by the C rules
  from the struct declarations (``mujoco.introspect.structs``, :func:`offset_of`) and checked
  through the bindings on a small model: every allocated array of ``mjData`` up to
  ``efc_force`` and every size of ``mjModel`` before ``opt`` is where the layout puts it, and
  ``time`` and ``timestep`` read back what the bindings write.

The array fields the loop reads (``qpos``, ``qvel``, ``cvel`` ...) are the bindings' numpy views,
whose addresses are fixed for an ``MjData``'s lifetime. Where anything is missing or
inconsistent, :func:`bind` returns None and warns once, naming the MuJoCo version and the reason
(:func:`status`; ``mjbridge info``); the engine then runs its Python loop, and the tests of the
compiled path fail. ``MJBRIDGE_NATIVE=0`` in the environment turns the compiled loop off.

MuJoCo errors raised inside ``mj_step`` (``mju_error``) cannot unwind through compiled code; the
engine's models do not raise them in normal operation (warnings only set ``mjData.warning``).
"""

from __future__ import annotations

import ctypes
import glob
import math
import os
import warnings
from dataclasses import dataclass

import mujoco
import numba
import numpy as np
from llvmlite import ir
from mujoco.introspect import ast_nodes, enums, functions, structs
from numba import types
from numba.extending import intrinsic

from mjbridge.mujoco import kernels as kn

_jit = numba.njit(cache=True, fastmath=False)

# Function slots of the address table ``fns``.
F_STEP, F_GETSTATE, F_KINEMATICS, F_COMPOS, F_COMVEL = range(5)
F_FORWARD, F_SOLVEM, F_INTEGRATEPOS, F_SETSTATE, F_FWDPOSITION, F_SUBTREEVEL = range(5, 11)
NFNS = 11
FUNCTIONS = ("mj_step", "mj_getState", "mj_kinematics", "mj_comPos", "mj_comVel", "mj_forward",
             "mj_solveM", "mj_integratePos", "mj_setState", "mj_fwdPosition", "mj_subtreeVel")
# Slots of the integer table ``ptrs``: struct addresses, byte offsets, state signature.
P_MODEL, P_DATA, P_OFF_TIME, P_OFF_EFC_FORCE, P_OFF_TIMESTEP, P_STATE0, P_SIG = range(7)
P_SURF_QPOS, P_SURF_DOF, P_QPOS, P_QVEL = 7, 8, 9, 10
P_OFF_NEFC, P_OFF_EFC_TYPE, P_OFF_EFC_ID = 11, 12, 13
NPTRS = 14
# Slots of the float parameters ``fpar``: treadmill (0: none) amplitude, omega, phase.
R_TREADMILL, R_AMPLITUDE, R_OMEGA, R_PHASE = range(4)
NFPAR = 4
# Slots of the output vector ``out`` of quiet_steps.
O_T0, O_HS, O_T1, O_HITS, O_STEPS = range(5)
NOUT = 5
# quiet_steps return codes.
Q_DONE, Q_STEPPED = 0, 1

_I8P = ir.IntType(8).as_pointer()


@intrinsic
def call_md(typingctx, fn, m, d):
    """``fn(m, d)`` for a C function ``void fn(const mjModel*, mjData*)`` given by address."""
    sig = types.void(types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.VoidType(), [_I8P, _I8P])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(args[1], _I8P), builder.inttoptr(args[2], _I8P)])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _call_state(typingctx, fn, m, d, state, spec):
    """``mj_getState`` or ``mj_setState(m, d, state, spec)`` given by address.

    Both have the C signature ``void (const mjModel*, mjData*, mjtNum*, int)``.
    """
    sig = types.void(types.int64, types.int64, types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        i32 = ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [_I8P, _I8P, _I8P, i32])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(args[1], _I8P), builder.inttoptr(args[2], _I8P),
                         builder.inttoptr(args[3], _I8P), builder.trunc(args[4], i32)])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def call_solvem(typingctx, fn, m, d, x, y, n):
    """``mj_solveM(m, d, x, y, n)`` given by address (x, y: addresses of (n, nv) rows)."""
    sig = types.void(types.int64, types.int64, types.int64, types.int64, types.int64,
                     types.int64)

    def codegen(context, builder, signature, args):
        i32 = ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [_I8P, _I8P, _I8P, _I8P, i32])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(a, _I8P) for a in args[1:5]]
                     + [builder.trunc(args[5], i32)])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def call_integratepos(typingctx, fn, m, qpos, qvel, dt):
    """``mj_integratePos(m, qpos, qvel, dt)`` given by address."""
    sig = types.void(types.int64, types.int64, types.int64, types.int64, types.float64)

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.VoidType(), [_I8P, _I8P, _I8P, ir.DoubleType()])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(a, _I8P) for a in args[1:4]] + [args[4]])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _load_i64(typingctx, address):
    """The int64 (a pointer) stored at ``address``."""
    sig = types.int64(types.int64)

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        return builder.load(builder.inttoptr(args[0], i64.as_pointer()))

    return sig, codegen


_as_i32_pointer = kn.pointer_cast(types.int32)  # address -> int32*
as_i64_pointer = kn.pointer_cast(types.int64)  # address -> int64*


@_jit
def _f64(address):
    return numba.carray(kn._as_pointer(address), (1,))


@_jit
def quiet_steps(t_stop, next_sample, h, fns, ptrs, fpar, addr, dims, topo, out):
    """MuJoCo steps on the time grid until one needs the engine's Python layer.

    Each step is the Python loop's (:meth:`mjbridge.mujoco.engine.Runner.advance`): the next
    stop ``t1`` is the grid point after ``t0`` (or the sample or stop time, if earlier), the full
    physics state at ``t0`` is saved to the state buffer, the timestep is set to ``t1 - t0``
    where it differs, ``mj_step`` runs, ``d.time`` becomes ``t1``, a treadmill is put on its
    sinusoid, the kinematics run and the scanner checks the guards (committing the step if
    quiet).

    Args:
        t_stop: stop time; next_sample: the next sample time (inf: none) [time units].
        h: the grid timestep [time units].
        fns: (NFNS,) int64 function addresses (``F_*``).
        ptrs: (NPTRS,) int64 struct addresses and offsets (``P_*``).
        fpar: (NFPAR,) treadmill parameters (``R_*``).
        addr, dims, topo: the scanner's tables (:class:`mjbridge.mujoco.kernels.Scanner`).
        out: (NOUT,) output: the last step's ``t0``, ``hs``, ``t1``, scanner hits, and the number
            of steps taken.

    Returns:
        ``Q_DONE`` if ``t_stop`` was reached (no step needs handling), ``Q_STEPPED`` if the last
        step (described in ``out``) needs the Python layer: scanner hits or a sample time.
    """
    m, d = ptrs[P_MODEL], ptrs[P_DATA]
    time = _f64(d + ptrs[P_OFF_TIME])
    timestep = _f64(m + ptrs[P_OFF_TIMESTEP])
    qpos = _f64(ptrs[P_QPOS])
    qvel = _f64(ptrs[P_QVEL])
    state0 = ptrs[P_STATE0]
    spec = ptrs[P_SIG]
    step, getstate = fns[F_STEP], fns[F_GETSTATE]
    kinematics, com_pos, com_vel = fns[F_KINEMATICS], fns[F_COMPOS], fns[F_COMVEL]
    treadmill = fpar[R_TREADMILL] != 0.0
    neq = dims[kn.D_NEQ]
    steps = 0
    while True:
        t0 = time[0]
        if t0 >= t_stop - 1e-12:
            out[O_STEPS] = steps
            return Q_DONE
        n = math.floor(t0 / h + 1e-9) + 1
        t1 = min(n * h, next_sample, t_stop)
        if t1 - t0 <= 1e-12:
            t1 = min((n + 1) * h, t_stop)
        hs = t1 - t0
        _call_state(getstate, m, d, state0, spec)
        if hs != timestep[0]:
            timestep[0] = hs
        call_md(step, m, d)
        time[0] = t1
        if treadmill:
            ph = fpar[R_OMEGA] * t1 + fpar[R_PHASE]
            qpos[ptrs[P_SURF_QPOS]] = fpar[R_AMPLITUDE] * math.sin(ph)
            qvel[ptrs[P_SURF_DOF]] = fpar[R_AMPLITUDE] * fpar[R_OMEGA] * math.cos(ph)
        steps += 1
        call_md(kinematics, m, d)
        call_md(com_pos, m, d)
        call_md(com_vel, m, d)
        efc_force = numba.carray(kn._as_pointer(_load_i64(d + ptrs[P_OFF_EFC_FORCE])), (neq,))
        hits = kn.scan_addressed(kn.MODE_STEP, t1, addr, dims, topo, efc_force)
        if hits != 0 or abs(t1 - next_sample) <= 1e-9:
            out[O_T0], out[O_HS], out[O_T1] = t0, hs, t1
            out[O_HITS], out[O_STEPS] = hits, steps
            return Q_STEPPED


@_jit
def taylor(fns, ptrs, qpos, qvel, qacc, scratch, dt):
    """:meth:`mjbridge.mujoco.engine.Crowd.taylor`'s arithmetic: ``mj_forward``, then ``qpos``
    along ``qvel + qacc dt / 2`` over dt (``mj_integratePos``) and ``qvel += qacc dt``.

    Args:
        fns, ptrs: see :func:`quiet_steps`; qpos, qvel, qacc: MjData's (nq,), (nv,), (nv,)
            arrays; scratch: (nv,) buffer; dt: the time step [time units].
    """
    m, d = ptrs[P_MODEL], ptrs[P_DATA]
    call_md(fns[F_FORWARD], m, d)
    half = 0.5 * dt
    for i in range(qvel.shape[0]):
        scratch[i] = qvel[i] + half * qacc[i]
    call_integratepos(fns[F_INTEGRATEPOS], m, qpos.ctypes.data, scratch.ctypes.data, dt)
    for i in range(qvel.shape[0]):
        qvel[i] += dt * qacc[i]


@_jit
def _enforce(ptrs, fpar, t):
    """A treadmill put on its sinusoid at time t (:meth:`.surface.Surface.enforce`)."""
    if fpar[R_TREADMILL] != 0.0:
        ph = fpar[R_OMEGA] * t + fpar[R_PHASE]
        _f64(ptrs[P_QPOS] + 8 * ptrs[P_SURF_QPOS])[0] = fpar[R_AMPLITUDE] * math.sin(ph)
        _f64(ptrs[P_QVEL] + 8 * ptrs[P_SURF_DOF])[0] = (fpar[R_AMPLITUDE] * fpar[R_OMEGA]
                                                       * math.cos(ph))


@_jit
def step_from(fns, ptrs, fpar, t0, dt):
    """:meth:`mjbridge.mujoco.engine.Crowd.step_from`: restore the saved state (at ``t0``) and
    take one MuJoCo step of ``dt``."""
    m, d = ptrs[P_MODEL], ptrs[P_DATA]
    _call_state(fns[F_SETSTATE], m, d, ptrs[P_STATE0], ptrs[P_SIG])
    _f64(m + ptrs[P_OFF_TIMESTEP])[0] = dt
    call_md(fns[F_STEP], m, d)
    t = t0 + dt
    _f64(d + ptrs[P_OFF_TIME])[0] = t
    _enforce(ptrs, fpar, t)


@_jit
def scan_now(fns, ptrs, mode, addr, dims, topo):
    """:meth:`mjbridge.mujoco.kernels.Scanner.__call__`: kinematics, then the scanner."""
    m, d = ptrs[P_MODEL], ptrs[P_DATA]
    call_md(fns[F_KINEMATICS], m, d)
    call_md(fns[F_COMPOS], m, d)
    call_md(fns[F_COMVEL], m, d)
    efc_force = numba.carray(kn._as_pointer(_load_i64(d + ptrs[P_OFF_EFC_FORCE])),
                             (dims[kn.D_NEQ],))
    return kn.scan_addressed(mode, _f64(d + ptrs[P_OFF_TIME])[0], addr, dims, topo, efc_force)


@_jit
def start_step(fns, ptrs, addr, dims, topo, biped_of_eq, force, weight, due):
    """The step start of :meth:`mjbridge.mujoco.engine.Runner._immediate`, compiled: the
    scanner in ``MODE_PREPARE`` (guards, leg targets), ``mj_forward``, each leg's force from
    the constraint rows (:func:`.kernels.leg_forces`, into ``force``) and
    :func:`.kernels.immediate_check`; returns its ``(code, n)``."""
    scan_now(fns, ptrs, kn.MODE_PREPARE, addr, dims, topo)
    m, d = ptrs[P_MODEL], ptrs[P_DATA]
    call_md(fns[F_FORWARD], m, d)
    nefc = numba.carray(_as_i32_pointer(d + ptrs[P_OFF_NEFC]), (1,))[0]
    efc_type = numba.carray(_as_i32_pointer(_load_i64(d + ptrs[P_OFF_EFC_TYPE])), (nefc,))
    efc_id = numba.carray(_as_i32_pointer(_load_i64(d + ptrs[P_OFF_EFC_ID])), (nefc,))
    efc_force = numba.carray(kn._as_pointer(_load_i64(d + ptrs[P_OFF_EFC_FORCE])), (nefc,))
    kn.leg_forces(efc_type, efc_id, efc_force, biped_of_eq, force)
    gv = numba.carray(kn._as_pointer(addr[kn.A_GV]), (6, dims[kn.D_P], 2))
    return kn.immediate_check(gv, topo[topo.shape[0] - dims[kn.D_P]:], force, weight, due)


@_jit
def _probe(fns, ptrs, addr, dims, topo, slot, j, out):
    scan_now(fns, ptrs, kn.MODE_PROBE, addr, dims, topo)
    gv = numba.carray(kn._as_pointer(addr[kn.A_GV]), (6, dims[kn.D_P], 2))
    out[0], out[1] = gv[slot, j, 0], gv[slot, j, 1]


@_jit
def locate(fns, ptrs, fpar, addr, dims, topo, qpos, qvel, qacc, scratch, kind, slot, j,
           t0, hs, s_pred, time_tol, max_iterations, finish_span, work):
    """:meth:`mjbridge.mujoco.engine.Crowd.locate` for a guard with a rate, compiled.

    The same search (re-steps from the saved state, Newton on the probed guard and rate inside
    the bracket, bisection as a safeguard, a Taylor finish within ``finish_span``), the same
    MuJoCo calls in the same order.

    Args:
        fns, ptrs, fpar, addr, dims, topo: see :func:`quiet_steps`.
        qpos, qvel, qacc, scratch: see :func:`taylor`.
        kind: the guard's kind (``kernels.GK_*``; its direction ``kernels.DIRECTION``).
        slot: the guard table's slot (``kn.S_*1``) of the guard; j: the biped.
        t0, hs: the step [time units]; s_pred: the predicted fraction of the step.
        time_tol: the event time tolerance; max_iterations; finish_span [time units].
        work: (3,) scratch; ``work[2]`` returns the number of re-steps.

    Returns:
        The fraction s in (0, 1] of the step at which the event happens (MuJoCo's data there).
    """
    tol, aim, s = kn.locate_start(s_pred, time_tol, hs)
    sign = kn.DIRECTION[kind]
    a, b = 0.0, 1.0
    at = 1.0
    resteps = 0
    for _ in range(max_iterations):
        step_from(fns, ptrs, fpar, t0, s * hs)
        resteps += 1
        at = s
        _probe(fns, ptrs, addr, dims, topo, slot, j, work)
        code, a, b, s_new = kn.locate_update(sign * work[0], sign * work[1] * hs, s, a, b, tol,
                                             aim, hs, finish_span, kind)
        if code == kn.LOC_DONE:
            break
        if code == kn.LOC_FINISH:
            t = t0 + s_new * hs
            time = _f64(ptrs[P_DATA] + ptrs[P_OFF_TIME])
            taylor(fns, ptrs, qpos, qvel, qacc, scratch, t - time[0])
            time[0] = t
            _enforce(ptrs, fpar, t)
            _probe(fns, ptrs, addr, dims, topo, slot, j, work)
            if kn.finish_accepted(sign * work[0], sign * work[1] * hs, tol):
                work[2] = resteps
                return s_new
            at = np.nan
        s = s_new
    if at != b:
        step_from(fns, ptrs, fpar, t0, b * hs)
        resteps += 1
    work[2] = resteps
    return b


@dataclass(frozen=True)
class Library:
    """The loaded MuJoCo library's functions and the struct offsets the loop needs.

    Attributes:
        fns: (NFNS,) function addresses.
        off_time, off_efc_force, off_timestep: byte offsets of ``mjData.time``,
            ``mjData.efc_force`` and ``mjModel.opt.timestep``.
        off_nefc, off_efc_type, off_efc_id: those of ``mjData.nefc``, ``efc_type``, ``efc_id``.
        path: the shared library.
    """

    fns: np.ndarray
    off_time: int
    off_efc_force: int
    off_timestep: int
    off_nefc: int
    off_efc_type: int
    off_efc_id: int
    path: str


@dataclass(frozen=True)
class Status:
    """Whether the compiled loop is active on the installed MuJoCo, and if not, why.

    Attributes:
        active: :func:`bind` found and checked everything the compiled calls need.
        reason: why not (empty when active).
        library: the shared library bound (empty when not active).
    """

    active: bool
    reason: str = ""
    library: str = ""


# The C declarations the compiled calls are written for (:func:`call_md`, :func:`_call_state`,
# :func:`call_solvem`, :func:`call_integratepos`), as return and parameter ABI classes; bind()
# checks them against the declarations MuJoCo publishes (``mujoco.introspect.functions``).
_MD = ("void", "ptr", "ptr")
_STATE = ("void", "ptr", "ptr", "ptr", "i32")
DECLARATIONS = {"mj_step": _MD, "mj_getState": _STATE, "mj_kinematics": _MD, "mj_comPos": _MD,
                "mj_comVel": _MD, "mj_forward": _MD,
                "mj_solveM": ("void", "ptr", "ptr", "ptr", "ptr", "i32"),
                "mj_integratePos": ("void", "ptr", "ptr", "ptr", "f64"), "mj_setState": _STATE,
                "mj_fwdPosition": _MD, "mj_subtreeVel": _MD}
assert tuple(DECLARATIONS) == FUNCTIONS

# C scalar types of MuJoCo's headers (mjtype.h) as ctypes and as ABI classes.
_SCALARS = {"mjtNum": ctypes.c_double, "double": ctypes.c_double, "float": ctypes.c_float,
            "int": ctypes.c_int, "unsigned int": ctypes.c_uint, "mjtByte": ctypes.c_ubyte,
            "mjtBool": ctypes.c_bool, "char": ctypes.c_char, "unsigned char": ctypes.c_ubyte,
            "size_t": ctypes.c_size_t, "uintptr_t": ctypes.c_size_t, "mjtSize": ctypes.c_int64,
            "int64_t": ctypes.c_int64, "uint64_t": ctypes.c_uint64}
_ABI = {"void": "void", "mjtNum": "f64", "double": "f64", "int": "i32", "unsigned int": "i32"}


def _abi(t) -> str:
    """ABI class of an introspected C type: ``ptr``, ``i32``, ``f64``, ``void`` or its name."""

    if isinstance(t, ast_nodes.PointerType):
        return "ptr"
    return _ABI.get(getattr(t, "name", ""), str(t))


def _check_declarations() -> None:
    """Each function's published declaration against the one its compiled call is written for."""

    for name, expected in DECLARATIONS.items():
        decl = functions.FUNCTIONS.get(name)
        if decl is None:
            raise LookupError(f"{name} is not declared in mujoco.introspect")
        found = (_abi(decl.return_type), *(_abi(p.type) for p in decl.parameters))
        if found != expected:
            raise LookupError(f"{name} is declared as {decl}, the compiled call expects "
                              f"{expected}")


def _ctype(t):
    """The ctypes type of an introspected C type (struct fields of MuJoCo's headers)."""

    if isinstance(t, ast_nodes.PointerType):
        return ctypes.c_void_p
    if isinstance(t, ast_nodes.ArrayType):
        c = _ctype(t.inner_type)
        for n in reversed(t.extents):
            c = c * int(n)
        return c
    if isinstance(t, ast_nodes.AnonymousStructDecl):  # (and AnonymousUnionDecl)
        base = ctypes.Union if isinstance(t, ast_nodes.AnonymousUnionDecl) else ctypes.Structure
        return _layout(t.fields, None, base)
    if isinstance(t, ast_nodes.ValueType):
        if t.name in _SCALARS:
            return _SCALARS[t.name]
        if t.name in enums.ENUMS:
            return ctypes.c_int
        if t.name in structs.STRUCTS:
            return _layout(structs.STRUCTS[t.name].fields, None, ctypes.Structure)
    raise LookupError(f"C type {t} has no known layout")


def _layout(fields, upto: str | None, base=ctypes.Structure):
    """A ctypes struct of the introspected ``fields`` (through ``upto`` only, if given)."""

    members, anonymous = [], []
    for k, f in enumerate(fields):
        if isinstance(f, ast_nodes.AnonymousStructDecl):  # an unnamed union / struct member
            name = f"_anonymous{k}"
            members.append((name, _ctype(f)))
            anonymous.append(name)
        else:
            members.append((f.name, _ctype(f.type)))
        if upto is not None and members[-1][0] == upto:
            break
    else:
        if upto is not None:
            raise LookupError(f"no field {upto}")
    return type("Layout", (base,), {"_anonymous_": anonymous, "_fields_": members})


def offset_of(struct: str, field: str) -> int:
    """Byte offset of ``field`` in MuJoCo's C struct ``struct`` (``"mjData"``), laid out from
    the declarations MuJoCo publishes (``mujoco.introspect.structs``) by the C rules (ctypes)."""

    decl = structs.STRUCTS.get(struct)
    if decl is None:
        raise LookupError(f"{struct} is not declared in mujoco.introspect")
    return getattr(_layout(decl.fields, field), field).offset


def _check_pointers(obj, struct: str, upto: str) -> int:
    """Every array field of ``struct`` through ``upto`` that the bindings expose: the pointer
    at its computed offset is the bindings' array (where it is not NULL: arrays a model does
    not use are not allocated). Returns the number of fields checked."""

    layout = _layout(structs.STRUCTS[struct].fields, upto)
    checked = 0
    for name, _ in layout._fields_:
        a = getattr(obj, name, None)
        if not isinstance(a, np.ndarray) or a.size == 0:
            continue
        field = next(f for f in structs.STRUCTS[struct].fields if getattr(f, "name", "") == name)
        if not isinstance(field.type, ast_nodes.PointerType):
            continue
        at = ctypes.c_void_p.from_address(obj._address + getattr(layout, name).offset).value
        if at is None:
            continue
        if at != a.ctypes.data:
            raise LookupError(f"{struct}.{name} is not at its declared offset")
        checked += 1
    return checked


def _check_sizes(model) -> int:
    """The integer fields of ``mjModel`` before ``opt`` (its sizes) read at their computed
    offsets against the bindings' values; returns the number of fields checked."""

    layout = _layout(structs.STRUCTS["mjModel"].fields, "opt")
    checked = 0
    for name, ctype in layout._fields_[:-1]:
        value = getattr(model, name, None)
        if isinstance(value, int) and ctype in (ctypes.c_int, ctypes.c_int64):
            at = ctype.from_address(model._address + getattr(layout, name).offset).value
            if at != value:
                raise LookupError(f"mjModel.{name} is not at its declared offset")
            checked += 1
    return checked


def _check_double(address: int, setter, probes=(1234.5678125, -9876.0390625)) -> None:
    for v in probes:
        setter(v)
        if ctypes.c_double.from_address(address).value != v:
            raise LookupError("a double field is not at its declared offset")


def _offsets() -> tuple[int, ...]:
    """Byte offsets of ``mjData.time``, ``mjData.efc_force``, ``mjModel.opt.timestep``,
    ``mjData.nefc``, ``mjData.efc_type`` and ``mjData.efc_id``,
    from the published declarations, checked on a small model through the bindings: the
    arrays' pointers (``qpos`` ... ``efc_force``) and the doubles written through them."""

    off_time = offset_of("mjData", "time")
    off_efc_force = offset_of("mjData", "efc_force")
    off_timestep = offset_of("mjModel", "opt") + offset_of("mjOption", "timestep")
    off_nefc, off_type, off_id = (offset_of("mjData", f) for f in ("nefc", "efc_type", "efc_id"))
    if structs.STRUCTS["mjOption"].fields[0].name != "timestep":
        raise LookupError("mjOption does not start with timestep")
    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><joint name='j' type='slide'/><geom size='.1' mass='1'/>"
        "</body></worldbody><equality><joint joint1='j'/></equality></mujoco>")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    if data.nefc < 1:
        raise LookupError("no constraint rows to check efc_force by")
    if _check_pointers(data, "mjData", "efc_force") < 10 or _check_sizes(model) < 10:
        raise LookupError("too few mjData arrays or mjModel sizes to check the layouts by")
    for off, a in ((off_efc_force, data.efc_force), (off_type, data.efc_type),
                   (off_id, data.efc_id)):
        if ctypes.c_void_p.from_address(data._address + off).value != a.ctypes.data:
            raise LookupError("an mjData.efc_ array is not at its declared offset")
    if ctypes.c_int.from_address(data._address + off_nefc).value != data.nefc:
        raise LookupError("mjData.nefc is not at its declared offset")
    ts0, t0 = model.opt.timestep, data.time

    def set_time(v):
        data.time = v

    def set_timestep(v):
        model.opt.timestep = v

    _check_double(data._address + off_time, set_time)
    _check_double(model._address + off_timestep, set_timestep)
    data.time, model.opt.timestep = t0, ts0
    return off_time, off_efc_force, off_timestep, off_nefc, off_type, off_id


def _library_path() -> str | None:
    """Path of the ``libmujoco`` the bindings loaded (this process's memory map first, then
    the file beside the ``mujoco`` package), so that its globals (callbacks) are theirs."""
    try:
        with open("/proc/self/maps") as f:
            for line in f:
                path = line.split()[-1] if line.strip() else ""
                if "libmujoco.so" in os.path.basename(path) and os.path.exists(path):
                    return path
    except OSError:
        pass
    here = os.path.dirname(mujoco.__file__)
    for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        found = sorted(glob.glob(os.path.join(here, pattern)))
        if found:
            return found[0]
    return None


_BOUND: list = []


def _bind() -> tuple[Library | None, str]:
    if os.environ.get("MJBRIDGE_NATIVE", "1") == "0":
        return None, "turned off by MJBRIDGE_NATIVE=0"
    try:
        path = _library_path()
        if path is None:
            return None, "the MuJoCo shared library was not found"
        _check_declarations()
        cdll = ctypes.CDLL(path)
        fns = np.array([ctypes.cast(getattr(cdll, n), ctypes.c_void_p).value for n in FUNCTIONS],
                       dtype=np.int64)
        return Library(fns, *_offsets(), path), ""
    except (ImportError, OSError, AttributeError, LookupError, TypeError, ValueError) as e:
        return None, f"{type(e).__name__}: {e}"


def bind() -> Library | None:
    """The library and offsets (cached), or None where they cannot be found and checked.

    Where they cannot, this warns once (naming the MuJoCo version and the reason): the engine
    then runs its Python step loop, with the same results, slower.
    """
    if not _BOUND:
        lib, reason = _bind()
        _BOUND.append((lib, reason))
        if lib is None and not reason.startswith("turned off"):
            warnings.warn(f"mjbridge: the MuJoCo engine's compiled step loop is inactive on "
                          f"MuJoCo {mujoco.__version__} ({reason}); running its Python step "
                          "loop (same results, slower)", RuntimeWarning, stacklevel=2)
    return _BOUND[0][0]


def status() -> Status:
    """Whether the compiled loop is active here (:func:`bind`), and why not."""
    lib = bind()
    if lib is None:
        return Status(False, _BOUND[0][1])
    return Status(True, library=lib.path)


class Loop:
    """The compiled quiet-step loop bound to one crowd's MuJoCo model, data and scanner.

    Args:
        lib: from :func:`bind`.
        model, data: the crowd's MjModel / MjData (their addresses are fixed).
        scanner: the crowd's :class:`mjbridge.mujoco.kernels.Scanner`.
        state0: the engine's step-start state buffer (``mj_getState``), written in place.
        spec: the state signature (``mjSTATE_FULLPHYSICS``).
        surface: the crowd's :class:`mjbridge.mujoco.surface.Surface`.
    """

    def __init__(self, lib: Library, model, data, scanner, state0: np.ndarray, spec: int,
                 surface):
        if state0.dtype != np.float64 or not state0.flags.c_contiguous:
            raise TypeError("state0 must be contiguous float64")
        self.state0 = state0
        self.fns = lib.fns
        self.ptrs = np.zeros(NPTRS, dtype=np.int64)
        self.ptrs[[P_MODEL, P_DATA, P_OFF_TIME, P_OFF_EFC_FORCE, P_OFF_TIMESTEP, P_OFF_NEFC,
                   P_OFF_EFC_TYPE, P_OFF_EFC_ID]] = (
            model._address, data._address, lib.off_time, lib.off_efc_force, lib.off_timestep,
            lib.off_nefc, lib.off_efc_type, lib.off_efc_id)
        self.ptrs[P_STATE0] = state0.ctypes.data
        self.ptrs[P_SIG] = int(spec)
        self.ptrs[P_SURF_QPOS] = max(surface.qpos, 0)
        self.ptrs[P_SURF_DOF] = max(surface.dof, 0)
        self.ptrs[P_QPOS] = data.qpos.ctypes.data
        self.ptrs[P_QVEL] = data.qvel.ctypes.data
        self.fpar = np.zeros(NFPAR)
        if surface.prescribed:
            self.fpar[:] = (1.0, surface.amplitude, surface.omega, surface.phase)
        self.scan = scanner
        self.out = np.zeros(NOUT)
        self._qpos, self._qvel, self._qacc = data.qpos, data.qvel, data.qacc
        self._scratch = np.zeros(model.nv)
        self._work = np.zeros(3)
        self._keep = (model, data)

    def step_from(self, t0: float, dt: float) -> None:
        """:func:`step_from` from the state buffer."""
        step_from(self.fns, self.ptrs, self.fpar, t0, dt)

    def scan_now(self, mode: int) -> int:
        """:func:`scan_now` (the scanner's ``HIT_*`` bits)."""
        s = self.scan
        return scan_now(self.fns, self.ptrs, mode, s.addr, s.dims, s.topo)

    def start_step(self, biped_of_eq: np.ndarray, force: np.ndarray, weight: np.ndarray,
                   due: np.ndarray) -> tuple[int, int]:
        """:func:`start_step` (``force`` written in place)."""
        s = self.scan
        return start_step(self.fns, self.ptrs, s.addr, s.dims, s.topo, biped_of_eq, force,
                          weight, due)

    def locate(self, kind: int, slot: int, j: int, t0: float, hs: float,
               s_pred: float, time_tol: float, max_iterations: int,
               finish_span: float) -> tuple[float, int]:
        """:func:`locate`: ``(s, number of re-steps)``."""
        sc, w = self.scan, self._work
        s = locate(self.fns, self.ptrs, self.fpar, sc.addr, sc.dims, sc.topo, self._qpos,
                   self._qvel, self._qacc, self._scratch, kind, slot, j, t0, hs, s_pred,
                   time_tol, max_iterations, finish_span, w)
        return s, int(w[2])

    def taylor(self, dt: float) -> None:
        """:func:`taylor` on this crowd's data (``d.time`` is left to the caller)."""
        taylor(self.fns, self.ptrs, self._qpos, self._qvel, self._qacc, self._scratch, dt)

    def __call__(self, t_stop: float, next_sample: float, h: float) -> int:
        """:func:`quiet_steps` from the current state (``Q_*``; details in ``self.out``)."""
        s = self.scan
        return quiet_steps(t_stop, next_sample, h, self.fns, self.ptrs, self.fpar, s.addr,
                           s.dims, s.topo, self.out)

"""MuJoCo's C functions that the compiled tick calls, from the library the ``mujoco``
package itself loaded.

Compiled code calls them by address: :data:`ADDRESSES` (looked up at import, one per
:data:`FUNCTIONS` entry) is handed to the compiled functions at each call, and
:func:`call` makes the C call — so the compiled code holds no address of this process
and numba can cache it on disk. The model and data go by ``MjModel._address`` /
``MjData._address``.
"""

from __future__ import annotations

import ctypes
import glob
import os
from collections import namedtuple
from typing import Any

import mujoco
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

FUNCTIONS = {
    "jac_site": ("mj_jacSite", "ppppi"),  # (m, d, jacp, jacr, site): NULL skips one
    "jac_body": ("mj_jacBody", "ppppi"),  # (m, d, jacp, jacr, body)
    "jac_geom": ("mj_jacGeom", "ppppi"),  # (m, d, jacp, jacr, geom)
    "mat_to_quat": ("mju_mat2Quat", "pp"),  # (quat, mat): unit (w, x, y, z) of a 3×3
    "mul_mat_mat": ("mju_mulMatMat", "pppiii"),  # (res, a, b, r1, c1, c2): res = a b
    "differentiate_pos": ("mj_differentiatePos", "ppdpp"),  # (m, qvel, dt, q1, q2)
    "integrate_pos": ("mj_integratePos", "pppd"),  # (m, qpos, qvel, dt): qpos ⊕= qvel dt
    "kinematics": ("mj_kinematics", "pp"),  # (m, d): poses of bodies, sites, geoms
    "com_pos": ("mj_comPos", "pp"),  # (m, d): the centres of mass and cdof (Jacobians)
    "rne": ("mj_rne", "ppip"),  # (m, d, flg_acc, result): inverse dynamics (RNE)
    "step": ("mj_step", "pp"),  # (m, d): one physics step
    "step1": ("mj_step1", "pp"),  # (m, d): the step's position and velocity stages
    "step2": ("mj_step2", "pp"),  # (m, d): the rest of the step, the controls read
    "jac": ("mj_jac", "pppppi"),  # (m, d, jacp, jacr, point, body): at a world point
    "geom_distance": ("mj_geomDistance", "ppiidp"),  # (m, d, g1, g2, distmax, fromto) → d
}
"""The functions: our name → (MuJoCo's name, argument kinds: ``p`` a pointer, ``i`` an
int, ``d`` a double; all return void but ``mj_geomDistance``, which returns a double).
Compiled code holds the indices of the entries it calls; its disk cache is stamped by
this file too (:mod:`qpik.compiled.cache`)."""

Fn: Any = namedtuple("Fn", list(FUNCTIONS))(*range(len(FUNCTIONS)))  # type: ignore[misc]
"""Each function's index in :data:`ADDRESSES` (constants in compiled code)."""


def _library() -> ctypes.CDLL:
    """The shared library beside the ``mujoco`` package (the one it loaded): the file of
    the package's own version where several are there, else the only one."""
    here = os.path.dirname(mujoco.__file__)
    version = mujoco.__version__
    for name in (f"libmujoco.so.{version}", f"libmujoco.{version}.dylib"):
        if os.path.exists(os.path.join(here, name)):
            return ctypes.CDLL(os.path.join(here, name))
    for name in ("libmujoco.so.*", "libmujoco.*.dylib", "libmujoco.dylib", "mujoco.dll"):
        found = sorted(glob.glob(os.path.join(here, name)))
        if found:
            return ctypes.CDLL(found[-1])
    raise ImportError(f"no MuJoCo shared library in {here}")


_LIB = _library()
ADDRESSES = np.array(
    [ctypes.cast(getattr(_LIB, c_name), ctypes.c_void_p).value for c_name, _ in FUNCTIONS.values()],
    dtype=np.int64,
)
"""The functions' addresses in this process, in :data:`FUNCTIONS` order."""
ADDRESSES.setflags(write=False)

_IR = {
    "p": ir.IntType(8).as_pointer(), "i": ir.IntType(32), "l": ir.IntType(64),
    "d": ir.DoubleType(),
}  # fmt: skip
_TYPES = {"p": types.int64, "i": types.int64, "l": types.int64, "d": types.float64}


_RESULTS = {"v": ir.VoidType(), "d": ir.DoubleType(), "l": ir.IntType(64)}


def _codegen(kinds: str, result: str = "v"):  # type: ignore[no-untyped-def]
    """The code of a call of the C function at ``values[0]`` with arguments of
    ``kinds`` (pointers and ints given as integers; ``l`` a 64-bit int), returning
    ``result``: void (``v``), a double (``d``) or a 64-bit int (``l``)."""

    def codegen(context, builder, signature, values):  # type: ignore[no-untyped-def]
        returned = _RESULTS[result]
        fnty = ir.FunctionType(returned, [_IR[k] for k in kinds])
        at = context.cast(builder, values[0], signature.args[0], types.int64)
        c_args = []
        for kind, value, ty in zip(kinds, values[1:], signature.args[1:]):
            value = context.cast(builder, value, ty, _TYPES[kind])
            if kind == "p":
                value = builder.inttoptr(value, _IR["p"])
            elif kind == "i":
                value = builder.trunc(value, _IR["i"])
            c_args.append(value)
        value = builder.call(builder.inttoptr(at, fnty.as_pointer()), c_args)
        return context.get_dummy_value() if result == "v" else value

    return codegen


def _call_pp(typingctx, at, a, b):  # type: ignore[no-untyped-def]
    """``f(a, b)`` for the C function at address ``at`` (pointers as integers)."""
    return types.void(at, a, b), _codegen("pp")


call_pp: Any = intrinsic(_call_pp)


def _call_ppppi(typingctx, at, a, b, c, d, e):  # type: ignore[no-untyped-def]
    """``f(a, b, c, d, e)``: four pointers and an int."""
    return types.void(at, a, b, c, d, e), _codegen("ppppi")


call_ppppi: Any = intrinsic(_call_ppppi)


def _call_pppiii(typingctx, at, a, b, c, d, e, f):  # type: ignore[no-untyped-def]
    """``f(a, b, c, d, e, f)``: three pointers and three ints."""
    return types.void(at, a, b, c, d, e, f), _codegen("pppiii")


call_pppiii: Any = intrinsic(_call_pppiii)


def _call_ppdpp(typingctx, at, a, b, c, d, e):  # type: ignore[no-untyped-def]
    """``f(a, b, c, d, e)``: two pointers, a double, two pointers."""
    return types.void(at, a, b, c, d, e), _codegen("ppdpp")


call_ppdpp: Any = intrinsic(_call_ppdpp)


def _call_pppd(typingctx, at, a, b, c, d):  # type: ignore[no-untyped-def]
    """``f(a, b, c, d)``: three pointers and a double."""
    return types.void(at, a, b, c, d), _codegen("pppd")


call_pppd: Any = intrinsic(_call_pppd)


def _call_ppip(typingctx, at, a, b, c, d):  # type: ignore[no-untyped-def]
    """``f(a, b, c, d)``: two pointers, an int and a pointer."""
    return types.void(at, a, b, c, d), _codegen("ppip")


call_ppip: Any = intrinsic(_call_ppip)


def _call_pppppi(typingctx, at, a, b, c, d, e, f):  # type: ignore[no-untyped-def]
    """``f(a, b, c, d, e, f)``: five pointers and an int."""
    return types.void(at, a, b, c, d, e, f), _codegen("pppppi")


call_pppppi: Any = intrinsic(_call_pppppi)


def _call_ppiidp(typingctx, at, a, b, c, d, e, f):  # type: ignore[no-untyped-def]
    """``f(a, b, c, d, e, f)``: two pointers, two ints, a double and a pointer; returns
    a double."""
    return types.float64(at, a, b, c, d, e, f), _codegen("ppiidp", "d")


call_ppiidp: Any = intrinsic(_call_ppiidp)


def _call_llllldl(typingctx, at, a, b, c, d, e, f, g):  # type: ignore[no-untyped-def]
    """``f(a, b, c, d, e, f, g)``: five 64-bit ints, a double and a 64-bit int; returns a
    64-bit int (a callback of this package's, as :mod:`qpik.compiled.collision_call`)."""
    return types.int64(at, a, b, c, d, e, f, g), _codegen("llllldl", "l")


call_llllldl: Any = intrinsic(_call_llllldl)

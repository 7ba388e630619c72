"""The kinematic plant's step in compiled code: ``q ← q ⊕ q̇·dt`` and the forward
kinematics the next tick reads, the same MuJoCo calls as
:meth:`qpik.Configuration.integrate_inplace` (``mj_integratePos``, ``mj_kinematics``,
``mj_comPos``) in one compiled call, so the two give the same floats."""

from __future__ import annotations

import numpy as np
from numba import njit, types

from . import cache as _cache  # noqa: F401 - numba's cache stamped by every source
from .mujoco_c import Fn, call_pp, call_pppd


@njit(cache=True)
def integrate(
    fns: np.ndarray, model: int, data: int, qpos: np.ndarray, qdot: np.ndarray, dt: float
) -> None:
    """``qpos ← qpos ⊕ qdot·dt`` on ``model``, then the kinematics of ``data`` (whose
    ``qpos`` it is); ``fns`` the C functions' addresses."""
    call_pppd(fns[Fn.integrate_pos], model, qpos.ctypes.data, qdot.ctypes.data, dt)
    call_pp(fns[Fn.kinematics], model, data)
    call_pp(fns[Fn.com_pos], model, data)


def ready() -> None:
    """Compile :func:`integrate`, or load it from numba's cache, for a writable and a
    read-only command, if this process has not yet (a plant pays it when it is made)."""
    if len(integrate.signatures) < 2:
        fns = types.Array(types.int64, 1, "C", readonly=True)
        f1, i8, f8 = types.float64[::1], types.int64, types.float64
        for qdot in (f1, types.Array(types.float64, 1, "C", readonly=True)):
            integrate.compile((fns, i8, i8, f1, qdot, f8))

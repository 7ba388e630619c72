"""A frame task's target in one compiled call: the pose checked as
:func:`qpik.pose.checked_pose` checks it (and the twist, if given, finite), then written
into the task's own buffers as :meth:`qpik.FrameTask.set_target` writes them — R_d,
p_d, the quaternion by MuJoCo's ``mju_mat2Quat`` of the written R_d, the feedforward
twist or zero — so the floats are the reference's. A target that fails a check writes
nothing: the reference then runs, and raises naming it.

A teleop loop sets a target every tick; done in Python the checks and writes cost
about as much as the compiled tick itself.
"""

from __future__ import annotations

import functools

import numpy as np
from numba import njit

from ..pose import ROTATION_TOL, rotation_defect
from . import cache as _cache  # noqa: F401 - numba's cache stamped by every source
from .mujoco_c import ADDRESSES, Fn, call_pp
from .pointers import address, int64_view, view

TABLE = ("fns", "n_fns", "R_d", "p_d", "quat_d", "velocity")
"""A task's table (int64): MuJoCo's function table and the addresses of the task's
target buffers, which it writes in place and never replaces."""
FNS, N_FNS, R_D, P_D, QUAT_D, VELOCITY = range(len(TABLE))
RESTING = np.zeros(0)
"""The twist of a resting target: none (writeable, as numba types every twist it takes:
one compiled signature)."""
_rotation_defect = njit(cache=True, nogil=True)(rotation_defect)  # the reference's source


def table(R_d: np.ndarray, p_d: np.ndarray, quat_d: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """The table of a frame task's target buffers (:data:`TABLE`; their owner keeps
    them alive)."""
    fields = dict(
        fns=int(ADDRESSES.ctypes.data), n_fns=len(ADDRESSES), R_d=address(R_d),
        p_d=address(p_d), quat_d=address(quat_d), velocity=address(velocity),
    )  # fmt: skip
    return np.array([fields[name] for name in TABLE], dtype=np.int64)


@functools.lru_cache(maxsize=1)
def ready() -> None:
    """Compile (or load) :func:`write_pose` now, on scratch buffers: not at a task's
    first target."""
    buffers = (np.zeros((3, 3)), np.zeros(3), np.zeros(4), np.zeros(6))
    write_pose(np.eye(4), RESTING, table(*buffers))


@njit(cache=True, nogil=True)
def write_pose(T: np.ndarray, V: np.ndarray, at: np.ndarray) -> int:
    """The target ``T`` (4 × 4, m) with its twist ``V`` (``[v, ω]``, m/s and rad/s; 0
    entries: resting) checked — T finite, bottom row ``0 0 0 1``, ``max |RᵀR − I| ≤``
    :data:`~qpik.pose.ROTATION_TOL`, det ≥ 0, in the reference's arithmetic; V finite —
    and written into the buffers at ``at`` (:data:`TABLE`). Returns 0 when a check
    failed (nothing was written), else 1, or 2 when the twist has an angular part."""
    for r in range(3):
        for c in range(4):
            if not np.isfinite(T[r, c]):
                return 0
    if T[3, 0] != 0.0 or T[3, 1] != 0.0 or T[3, 2] != 0.0 or T[3, 3] != 1.0:
        return 0
    a, b, c, d, e, f = T[0, 0], T[0, 1], T[0, 2], T[1, 0], T[1, 1], T[1, 2]
    g, h, i = T[2, 0], T[2, 1], T[2, 2]
    off, det = _rotation_defect(a, b, c, d, e, f, g, h, i)
    if not off <= ROTATION_TOL or det < 0.0:
        return 0
    twist = np.zeros(6)  # read before anything is written: V may share a buffer's memory
    for j in range(V.shape[0]):
        if not np.isfinite(V[j]):
            return 0
        twist[j] = V[j]
    R, p, v = view(at[R_D], 9), view(at[P_D], 3), view(at[VELOCITY], 6)
    for r in range(3):
        p[r] = T[r, 3]
        for k in range(3):
            R[3 * r + k] = T[r, k]
    fns = int64_view(at[FNS], at[N_FNS])
    call_pp(fns[Fn.mat_to_quat], at[QUAT_D], at[R_D])
    v[:] = twist
    return 2 if twist[3] != 0.0 or twist[4] != 0.0 or twist[5] != 0.0 else 1

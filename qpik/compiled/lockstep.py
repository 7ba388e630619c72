"""The lockstep tick in compiled code: :class:`qpik.BatchSolver`'s tick member by member
in one call — the member's kinematics on a scratch ``MjData``, its frame and posture
rows (each frame task's target the member's own), the box of the speed and range
limits, the damped closed form and the limit mode (clip, scale, or the box QP certified
by its KKT conditions) — the same functions as the compiled single tick, so each
member's answer is a :class:`qpik.Solver` tick's. A member whose box QP the active set
does not certify is marked for the backend chain.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..backends.base import EXACT_TOLERANCE
from . import cache as _cache  # noqa: F401 - numba's cache stamped by every source
from . import rows, solve
from .mujoco_c import Fn, call_pp

OPTIMAL, CLIPPED, SCALED, NEEDS_CHAIN = range(4)
"""A member's outcome: the closed form or the certified box QP, clipped, scaled, or a
box QP for the backend chain (the member's rows are then recomputed by the caller)."""
QP_MODE, CLIP_MODE, SCALE_MODE = range(3)
# The kernel holds no Python object and calls MuJoCo on its own data only (``nogil``):
# threads may run it at once, each on its own scratch data and members.


@njit(cache=True, nogil=True)
def lockstep(
    fns: np.ndarray, model: int, data: int, qpos: np.ndarray, Q: np.ndarray,
    frames: np.ndarray, frame_gains: np.ndarray, targets: np.ndarray, rotations: np.ndarray,
    per_member: np.ndarray, target_buffers: np.ndarray,
    postures: np.ndarray, posture_gains: np.ndarray, boxes: np.ndarray, box_gains: np.ndarray,
    box_buffers: np.ndarray, zeros: np.ndarray, A: np.ndarray, b: np.ndarray, dt: float,
    lam2: float, mode: int, qdot: np.ndarray, lower: np.ndarray, upper: np.ndarray,
    code: np.ndarray, qp: np.ndarray, monitor_rows: np.ndarray, monitored: np.ndarray,
    work: np.ndarray,
) -> None:  # fmt: skip
    """Every member's tick (module docstring). ``Q`` (N × nq) the members'
    configurations, written one by one into ``qpos`` (the scratch data's); ``frames`` /
    ``postures`` / ``boxes`` the records of :mod:`qpik.compiled.rows` (the frame records'
    targets pointing into ``target_buffers``, one row per frame task, which each member's
    ``targets[i, f]`` — position, then the (w, x, y, z) quaternion — is copied into,
    the quaternion made of ``rotations[i, f]`` (a row-major R_d) where ``per_member[f]``;
    the boxes' rows into ``box_buffers``); ``frame_gains`` rows: K, whether there is an
    angular feedforward. Out, per member: ``qdot``, its box, ``code``, whether the box
    QP was solved (``qp``) and the frame tasks' rows (``monitored``: the rows
    ``monitor_rows`` of A)."""
    n, nv = Q.shape[0], qdot.shape[1]
    nq = Q.shape[1]
    A_at, b_at = A.ctypes.data, b.ctypes.data
    diag = np.full(nv, lam2)
    x, y = np.empty(nv), np.empty(nv)
    absolute = boxes.copy()  # the box records with their buffer rows as addresses
    for k in range(boxes.shape[0]):
        if boxes[k, rows.B.kind] != 0:
            for field in (rows.B.lower, rows.B.upper):
                absolute[k, field] = box_buffers.ctypes.data + 8 * nv * boxes[k, field]
    for i in range(n):
        for j in range(nq):
            qpos[j] = Q[i, j]
        call_pp(fns[Fn.kinematics], model, data)
        call_pp(fns[Fn.com_pos], model, data)
        for f in range(frames.shape[0]):
            for j in range(3):
                target_buffers[f, j] = targets[i, f, j]
            if per_member[f]:  # the (w, x, y, z) quaternion of the member's R_d
                quat = target_buffers.ctypes.data + 8 * (7 * f + 3)
                call_pp(fns[Fn.mat_to_quat], quat, rotations[i, f].ctypes.data)
            else:
                for j in range(3, 7):
                    target_buffers[f, j] = targets[i, f, j]
            rows.frame_rows(
                fns, frames[f], frame_gains[f, 0], frame_gains[f, 1] != 0.0, model, data, nv,
                A_at, b_at,
            )  # fmt: skip
        for p in range(postures.shape[0]):
            rows.posture_rows(fns, postures[p], posture_gains[p], model, qpos.ctypes.data, nv,
                              A_at, b_at)  # fmt: skip
        for k in range(boxes.shape[0]):
            rows.write_box(absolute[k], dt, box_gains[k], qpos.ctypes.data, zeros.ctypes.data,
                           nv, nq)  # fmt: skip
        lo, hi = lower[i], upper[i]
        if boxes.shape[0]:
            rows.intersect(absolute, lo, hi, nv)
        else:
            lo[:], hi[:] = -np.inf, np.inf
        for r in range(monitor_rows.shape[0]):
            for j in range(nv):
                monitored[i, r, j] = A[monitor_rows[r], j]
        code[i], qp[i] = _command(A, b, diag, lam2, mode, lo, hi, x, y, work, qdot[i])


@njit(cache=True, nogil=True)
def _command(
    A: np.ndarray, b: np.ndarray, diag: np.ndarray, lam2: float, mode: int, lo: np.ndarray,
    hi: np.ndarray, x: np.ndarray, y: np.ndarray, work: np.ndarray, out: np.ndarray,
) -> tuple[int, bool]:  # fmt: skip
    """One member's command into ``out`` by the limit mode, and whether the box QP was
    solved: the closed form, clipped or scaled, or in "qp" mode the certified box QP
    where the closed form leaves the box (:data:`NEEDS_CHAIN` where it is uncertified)."""
    if not solve.closed_form(A, b, diag, True, lam2, x, work):
        return NEEDS_CHAIN, False
    if mode == CLIP_MODE:
        return (CLIPPED if solve.clip_into(x, lo, hi, out) else OPTIMAL), False
    if mode == SCALE_MODE:
        return (SCALED if solve.scale_into(x, lo, hi, out) else OPTIMAL), False
    if solve.inside(x, lo, hi):
        out[:] = x
        return OPTIMAL, False
    ok = solve.box_qp(A, b, diag, lo, hi, x, y, work)
    if ok and solve.kkt_residual(A, b, diag, lo, hi, y) <= EXACT_TOLERANCE:
        out[:] = y
        return OPTIMAL, True
    return NEEDS_CHAIN, True


@njit(cache=True, nogil=True)
def kinematics_floor(
    fns: np.ndarray, model: int, data: int, qpos: np.ndarray, Q: np.ndarray, kind: int,
    frame: int, jacobians: np.ndarray,
) -> None:  # fmt: skip
    """The floor of a lockstep tick: per member only MuJoCo's kinematics and the frame's
    Jacobian (``kind`` 0 site, 1 body, 2 geom) into ``jacobians`` (N × 6 × nv)."""
    nq = Q.shape[1]
    for i in range(Q.shape[0]):
        for j in range(nq):
            qpos[j] = Q[i, j]
        call_pp(fns[Fn.kinematics], model, data)
        call_pp(fns[Fn.com_pos], model, data)
        J = jacobians[i]
        rows._jacobian(fns, kind, model, data, J.ctypes.data, J[3:].ctypes.data, frame)

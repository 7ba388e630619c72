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
from ..pose import ROTATION_TOL
from . import cache as _cache  # noqa: F401 - numba's cache stamped by every source
from . import rows, solve
from .mujoco_c import Fn, call_pp
from .pointers import int64_shaped, int64_view, shaped, view

OPTIMAL, CLIPPED, SCALED, NEEDS_CHAIN = range(4)
"""A member's outcome: the closed form or the certified box QP, clipped, scaled, or a
box QP for the backend chain (the member's rows are then recomputed by the caller)."""
QP_MODE, CLIP_MODE, SCALE_MODE = range(3)
# The kernel holds no Python object and calls MuJoCo on its own data only (``nogil``):
# threads may run it at once, each on its own scratch data and members.


@njit(cache=True, nogil=True)
def member_poses(T: np.ndarray, f: int, targets: np.ndarray, rotations: np.ndarray) -> int:
    """N target poses ``T`` (N × 4 × 4) of frame task ``f`` checked as
    :func:`qpik.batch.rows.pose_targets` checks them — finite, bottom row ``0 0 0 1``,
    ``max |RᵀR − I| ≤`` :data:`~qpik.pose.ROTATION_TOL`, det > 0 — and written as the
    kernel reads them: the position into ``targets[i, f, :3]``, R row-major into
    ``rotations[i, f]``. Returns the first bad pose's index, or -1."""
    for i in range(T.shape[0]):
        M = T[i]
        total = 0.0
        for r in range(4):
            for c in range(4):
                total += M[r, c]
        if not np.isfinite(total) or M[3, 0] != 0.0 or M[3, 1] != 0.0 or M[3, 2] != 0.0:
            return i
        if M[3, 3] != 1.0:
            return i
        off = 0.0
        for a in range(3):
            for c in range(3):
                dot = M[0, a] * M[0, c] + M[1, a] * M[1, c] + M[2, a] * M[2, c]
                off = max(off, abs(dot - (1.0 if a == c else 0.0)))
        det = (M[0, 0] * (M[1, 1] * M[2, 2] - M[1, 2] * M[2, 1])
               - M[0, 1] * (M[1, 0] * M[2, 2] - M[1, 2] * M[2, 0])
               + M[0, 2] * (M[1, 0] * M[2, 1] - M[1, 1] * M[2, 0]))  # fmt: skip
        if not (off <= ROTATION_TOL and det > 0.0):
            return i
        for r in range(3):
            targets[i, f, r] = M[r, 3]
            for c in range(3):
                rotations[i, f, 3 * r + c] = M[r, c]
    return -1


@njit(cache=True, nogil=True)
def _member_targets(
    fns: np.ndarray, i: int, targets: np.ndarray, rotations: np.ndarray,
    per_member: np.ndarray, target_buffers: np.ndarray,
) -> None:  # fmt: skip
    """Member ``i``'s target of every frame task into ``target_buffers`` (position, then
    the (w, x, y, z) quaternion: given, or made of the member's ``R_d``)."""
    for f in range(target_buffers.shape[0]):
        for j in range(3):
            target_buffers[f, j] = targets[i, f, j]
        if per_member[f]:  # the (w, x, y, z) quaternion of the member's R_d
            quat = target_buffers.ctypes.data + 8 * (7 * f + 3)
            call_pp(fns[Fn.mat_to_quat], quat, rotations[i, f].ctypes.data)
        else:
            for j in range(3, 7):
                target_buffers[f, j] = targets[i, f, j]


LANE = ("fns", "n_fns", "model", "data", "nv", "qpos", "frames", "n_frames",
        "target_buffers", "own_targets", "postures", "n_postures", "posture_width", "boxes",
        "n_boxes", "box_width", "zeros", "A", "b", "m", "monitor_rows", "n_monitor", "work",
        "n_work", "scratch", "frame_gains", "posture_gains", "box_gains")  # fmt: skip
"""A lane's table (int64): MuJoCo's function table, the model and the lane's scratch
data; the addresses of its scratch ``qpos``, its records (the frame records, on the
lane's target buffers; the frame tasks' own target buffers, ``p_d`` and ``quat_d`` a
row each; the posture records; the box records, a changing box's bounds the addresses
of the lane's buffer rows), buffers and gains, with their sizes — fixed for the lane's
life, so one argument instead of a dozen arrays (each unboxed at every call)."""
L = rows.offsets("Lane", LANE)
"""The lane table's slots by name."""
OUTPUTS = ("qdot", "lower", "upper", "monitored", "code", "qp")
"""The kernel's outputs for N members, one after the other in one float array: the
commands, the boxes' lower and upper bounds (N × nv each), the frame tasks' rows of A
(N × k × nv), each member's code and whether its box QP was solved (N each, as 0.0 or
1.0) — one array, so one allocation and one argument per call. It is held as rows of
``nv`` floats (:func:`packed_rows`; one float for a model without dofs), so that the
commands are its first N rows."""


def packed_rows(n: int, nv: int, k: int) -> int:
    """The rows of ``max(nv, 1)`` floats that hold :data:`OUTPUTS` for ``n`` members
    (``k`` monitored rows): ``n (3 + k)`` rows of commands, bounds and monitored rows,
    then the ``2n`` codes and flags, the last row padded."""
    width = max(nv, 1)
    return (n * ((3 + k) * nv + 2) + width - 1) // width


@njit(cache=True, nogil=True)
def _table(t: np.ndarray, at: int, n: int, width: int) -> np.ndarray:
    """The ``n × width`` int64 table at slot ``at`` of lane table ``t``."""
    return int64_shaped(t[at], (n, width))


@njit(cache=True, nogil=True)
def _all_finite(Q: np.ndarray, first: int, stop: int) -> bool:
    """Whether rows ``first … stop`` of ``Q`` hold finite numbers only."""
    total = 0.0
    for i in range(first, stop):
        for j in range(Q.shape[1]):
            total += Q[i, j] * 0.0  # NaN for a NaN or an infinity
    return total == 0.0


@njit(cache=True, nogil=True)
def _outputs(out: np.ndarray, n: int, nv: int, k: int) -> tuple:
    """The views of :data:`OUTPUTS` in ``out`` (N members, ``k`` monitored rows)."""
    at, size = out.ctypes.data, 8 * n * nv
    c = at + (3 + k) * size
    return (
        shaped(at, (n, nv)), shaped(at + size, (n, nv)), shaped(at + 2 * size, (n, nv)),
        shaped(at + 3 * size, (n, k, nv)), view(c, n), view(c + 8 * n, n),
    )  # fmt: skip


@njit(cache=True, nogil=True)
def _target_buffers(lane: np.ndarray, own: bool) -> np.ndarray:
    """The lane's target buffers (frames × 7), holding the tasks' own targets if
    ``own``."""
    nf = lane[L.n_frames]
    buffers = shaped(lane[L.target_buffers], (nf, 7))
    if own:
        targets = _table(lane, L.own_targets, nf, 2)
        for f in range(nf):
            buffers[f, :3] = view(targets[f, 0], 3)
            buffers[f, 3:] = view(targets[f, 1], 4)
    return buffers


@njit(cache=True, nogil=True)
def lockstep(
    lane: np.ndarray, Q: np.ndarray, targets: np.ndarray, rotations: np.ndarray,
    per_member: np.ndarray, first: int, stop: int, dt: float, lam2: float, mode: int,
    out: np.ndarray,
) -> int:  # fmt: skip
    """The ticks of members ``first … stop`` (module docstring). ``Q`` (N × nq) the
    members' configurations, checked finite first, then written one by one into the
    lane's scratch ``qpos``; the lane's records those of :mod:`qpik.compiled.rows`
    (:data:`LANE`). Each member's ``targets[i, f]`` — position, then the (w, x, y, z)
    quaternion, or the quaternion made of ``rotations[i, f]`` (a row-major R_d) where
    ``per_member[f]`` — is copied into the lane's target buffers, which its frame
    records point at; with no ``targets`` (0 rows) the buffers take the tasks' own
    targets. Out: the members' rows of :data:`OUTPUTS` in ``out`` (the whole N
    members' array, :func:`packed_rows` × nv). Returns how many members need the
    backend chain, or -1 (nothing computed) where a configuration is not finite."""
    if not _all_finite(Q, first, stop):
        return -1
    n, nq = Q.shape[0], Q.shape[1]
    fns, model, data = int64_view(lane[L.fns], lane[L.n_fns]), lane[L.model], lane[L.data]
    nv, nf, m, fw = lane[L.nv], lane[L.n_frames], lane[L.m], rows.FRAME_WIDTH
    frames = _table(lane, L.frames, nf, fw)
    postures = _table(lane, L.postures, lane[L.n_postures], lane[L.posture_width])
    boxes = _table(lane, L.boxes, lane[L.n_boxes], lane[L.box_width])
    qpos, A_at, b_at = view(lane[L.qpos], nq), lane[L.A], lane[L.b]
    A, b = shaped(A_at, (m, nv)), view(b_at, m)
    gains = shaped(lane[L.frame_gains], (nf, 2))
    posture_gains, box_gains = view(lane[L.posture_gains], postures.shape[0]), view(
        lane[L.box_gains], boxes.shape[0])  # fmt: skip
    buffers = _target_buffers(lane, targets.shape[0] == 0)
    monitor_rows = int64_view(lane[L.monitor_rows], lane[L.n_monitor])
    work, zeros_at = view(lane[L.work], lane[L.n_work]), lane[L.zeros]
    scratch = view(lane[L.scratch], 3 * nv)
    diag, x, y = scratch[:nv], scratch[nv : 2 * nv], scratch[2 * nv :]
    diag[:] = lam2
    qdot, lower, upper, monitored, code, qp = _outputs(out, n, nv, monitor_rows.shape[0])
    chain = 0
    for i in range(first, stop):
        for j in range(nq):
            qpos[j] = Q[i, j]
        call_pp(fns[Fn.kinematics], model, data)
        call_pp(fns[Fn.com_pos], model, data)
        if targets.shape[0] != 0:
            _member_targets(fns, i, targets, rotations, per_member, buffers)
        for f in range(nf):
            rows.frame_rows(fns, frames[f], gains[f, 0], gains[f, 1] != 0.0, model, data, nv,
                            A_at, b_at)  # fmt: skip
        for p in range(postures.shape[0]):
            rows.posture_rows(fns, postures[p], posture_gains[p], model, lane[L.qpos], nv,
                              A_at, b_at)  # fmt: skip
        for r in range(boxes.shape[0]):
            rows.write_box(boxes[r], dt, box_gains[r], lane[L.qpos], zeros_at, nv, nq)
        lo, hi = lower[i], upper[i]
        if boxes.shape[0]:
            rows.intersect(boxes, lo, hi, nv)
        else:
            lo[:], hi[:] = -np.inf, np.inf
        for r in range(monitor_rows.shape[0]):
            for j in range(nv):
                monitored[i, r, j] = A[monitor_rows[r], j]
        outcome, solved = _command(A, b, diag, lam2, mode, lo, hi, x, y, work, qdot[i])
        code[i], qp[i] = outcome, 1.0 if solved else 0.0
        chain += outcome == NEEDS_CHAIN
    return chain


@njit(cache=True, nogil=True)
def lockstep_own(
    lane: np.ndarray, Q: np.ndarray, first: int, stop: int, dt: float, lam2: float,
    mode: int, out: np.ndarray,
) -> int:  # fmt: skip
    """:func:`lockstep` with every member on the tasks' own targets (fewer arguments to
    unbox: the common call; the empty targets are views, not allocations)."""
    nf, at = lane[L.n_frames], lane[L.target_buffers]
    return lockstep(lane, Q, shaped(at, (0, nf, 7)), shaped(at, (0, nf, 9)),
                    int64_view(lane[L.frames], 0), first, stop, dt, lam2, mode, out)  # fmt: skip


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
    ok = solve.box_qp(A, b, diag, lo, hi, x, y, work) > 0
    if ok and solve.kkt_residual(A, b, diag, lo, hi, y, work) <= EXACT_TOLERANCE:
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

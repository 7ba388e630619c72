"""The compiled rows of a tick: frame and posture tasks' ``A, b`` and the box limits'
boxes, each the same arithmetic as its reference (``FrameTask.fill``,
``PostureTask.fill``, the limits' ``compute_box``, ``handling.intersect``).

Every function reads and writes through :func:`~qpik.compiled.pointers.view`; the
records' layouts are the ``*_FIELDS`` tuples below, which :mod:`qpik.compiled.tick`
fills.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from .. import so3
from . import cache as _cache  # noqa: F401 - numba's cache stamped by every source
from .mujoco_c import Fn, call_pp, call_ppdpp, call_pppiii, call_ppppi
from .pointers import view

_rotation_error = njit(cache=True)(so3.rotation_error_xyz)
_jr_inv_entries = njit(cache=True)(so3.right_jacobian_inv_entries)

FRAME_FIELDS = (
    "kind", "id", "row0", "dim", "rotation", "direct", "rows", "pos", "mat",
    "p_d", "quat_d", "velocity", "weights", "jac", "jacr_raw", "v", "quat", "jr_inv",
)  # fmt: skip
"""A frame task's record: ints (``kind`` 0 site, 1 body, 2 geom; ``rows`` six slots
follow it, the kept rows) and addresses (the frame's pose in MjData, the task's target
buffers and weights, scratch)."""


def offsets(name: str, fields: tuple[str, ...], wide: str = "", width: int = 1):  # type: ignore[no-untyped-def]
    """Each field's index in a record (a named tuple: compiled code reads it as
    constants); the field ``wide`` takes ``width`` slots."""
    at, index = 0, list[int]()
    for field in fields:
        index.append(at)
        at += width if field == wide else 1
    return namedtuple(name, fields)(*index)  # type: ignore[misc, arg-type]


F = offsets("FrameOffsets", FRAME_FIELDS, "rows", 6)
FRAME_WIDTH = F.jr_inv + 1

POSTURE_FIELDS = ("row0", "dim", "all", "q_d", "cost", "weights", "e", "rows")
"""A posture task's record: ints, addresses, then ``rows`` (``dim`` kept dofs) last."""
P = offsets("PostureOffsets", POSTURE_FIELDS)

BOX_FIELDS = ("kind", "n", "lower", "upper", "a", "b", "dofs")
"""A box limit's record: ``kind`` 0 constant (VelocityLimit: ``lower``, ``upper`` its
box), 1 range on every dof in order, 2 range on ``n`` dofs (``a`` q_min, ``b`` q_max,
``dofs`` ``n`` dof slots then ``n`` qpos slots follow), 3 acceleration (``a`` its
limits); ``lower``/``upper`` the addresses the box is written to (kinds 1–3)."""
B = offsets("BoxOffsets", BOX_FIELDS)


@njit(cache=True)
def _jacobian(fns: np.ndarray, kind: int, m: int, d: int, jacp: int, jacr: int, fid: int) -> None:
    at = fns[Fn.jac_site] if kind == 0 else (fns[Fn.jac_body] if kind == 1 else fns[Fn.jac_geom])
    call_ppppi(at, m, d, jacp, jacr, fid)


@njit(cache=True)
def frame_rows(
    fns: np.ndarray, rec: np.ndarray, gain: float, has_omega: bool, m: int, d: int, nv: int,
    A: int, b: int,
) -> None:  # fmt: skip
    """A :class:`~qpik.FrameTask`'s rows ``W [J_p; J_r⁻¹(e_R) J_ω]`` and
    ``W [v_d + K e_p; J_l⁻¹ ω_d + K e_R]`` into ``A``, ``b`` (addresses of the
    problem's first row)."""
    row0, dim = rec[F.row0], rec[F.dim]
    rotation, direct = rec[F.rotation] != 0, rec[F.direct] != 0
    A_rows = view(A + 8 * row0 * nv, dim * nv)
    b_rows = view(b + 8 * row0, dim)
    jac, v = view(rec[F.jac], 6 * nv), view(rec[F.v], 6)
    if direct:
        jacp, jacr, target = A + 8 * row0 * nv, A + 8 * (row0 + 3) * nv, b_rows
    else:
        jacp, jacr, target = rec[F.jac], rec[F.jac] + 8 * 3 * nv, v
    raw = rec[F.jacr_raw]
    _jacobian(fns, rec[F.kind], m, d, jacp, raw if rotation else 0, rec[F.id])
    pos, pd, vel = view(rec[F.pos], 3), view(rec[F.p_d], 3), view(rec[F.velocity], 6)
    K = gain
    target[0] = K * (pd[0] - pos[0]) + vel[0]
    target[1] = K * (pd[1] - pos[1]) + vel[1]
    target[2] = K * (pd[2] - pos[2]) + vel[2]
    if rotation:
        quat, qd = view(rec[F.quat], 4), view(rec[F.quat_d], 4)
        call_pp(fns[Fn.mat_to_quat], rec[F.quat], rec[F.mat])
        ex, ey, ez = _rotation_error(
            (qd[0], qd[1], qd[2], qd[3]), (quat[0], quat[1], quat[2], quat[3])
        )
        J, entries = view(rec[F.jr_inv], 9), _jr_inv_entries(ex, ey, ez)
        for i in range(9):
            J[i] = entries[i]
        call_pppiii(fns[Fn.mul_mat_mat], jacr, rec[F.jr_inv], raw, 3, 3, nv)
        if has_omega:  # J_l⁻¹(e) ω_d = J_r⁻¹(e)ᵀ ω_d
            w0, w1, w2 = vel[3], vel[4], vel[5]
            wx = J[0] * w0 + J[3] * w1 + J[6] * w2
            wy = J[1] * w0 + J[4] * w1 + J[7] * w2
            wz = J[2] * w0 + J[5] * w1 + J[8] * w2
            target[3], target[4], target[5] = wx + K * ex, wy + K * ey, wz + K * ez
        else:
            target[3], target[4], target[5] = K * ex, K * ey, K * ez
    if not direct:
        w = view(rec[F.weights], dim)
        first = F.rows
        for i in range(dim):
            r = rec[first + i]
            for j in range(nv):
                A_rows[i * nv + j] = jac[r * nv + j] * w[i]
            b_rows[i] = v[r] * w[i]


@njit(cache=True)
def posture_rows(
    fns: np.ndarray, rec: np.ndarray, gain: float, m: int, qpos: int, nv: int, A: int, b: int
) -> None:
    """A :class:`~qpik.PostureTask`'s rows ``W I`` and ``K W (q_d ⊖ q)``."""
    row0, dim = rec[P.row0], rec[P.dim]
    e = view(rec[P.e], nv)
    call_ppdpp(fns[Fn.differentiate_pos], m, rec[P.e], 1.0, qpos, rec[P.q_d])
    cost, w = view(rec[P.cost], nv), view(rec[P.weights], dim)
    A_rows = view(A + 8 * row0 * nv, dim * nv)
    b_rows = view(b + 8 * row0, dim)
    A_rows[:] = 0.0
    first = P.rows
    for i in range(dim):
        r = rec[first + i]
        A_rows[i * nv + r] = w[i]
        b_rows[i] = (gain * cost[r]) * e[r]


@njit(cache=True)
def write_box(
    rec: np.ndarray, dt: float, gain: float, qpos: int, prev: int, nv: int, nq: int
) -> None:
    """A box limit's box of this tick (kinds 1–3; kind 0 is constant); ``qpos`` holds
    ``nq`` values, the box ``nv``."""
    kind = rec[B.kind]
    if kind == 0:
        return
    lower, upper = view(rec[B.lower], nv), view(rec[B.upper], nv)
    q = view(qpos, nq)
    if kind == 3:  # |q̇ − q̇_prev| ≤ a dt
        a, p = view(rec[B.a], nv), view(prev, nv)
        for j in range(nv):
            step = a[j] * dt
            lower[j], upper[j] = p[j] - step, p[j] + step
        return
    scale = gain / dt
    n = rec[B.n]
    q_min, q_max = view(rec[B.a], n), view(rec[B.b], n)
    if kind == 1:  # every dof limited, qpos = qvel: g q_min/dt − g q/dt
        for j in range(nv):
            sq = q[j] * scale
            lower[j], upper[j] = scale * q_min[j] - sq, scale * q_max[j] - sq
        return
    lower[:], upper[:] = -np.inf, np.inf
    first = B.dofs
    for i in range(n):
        dof, qi = rec[first + i], q[rec[first + n + i]]
        lower[dof], upper[dof] = (q_min[i] - qi) * scale, (q_max[i] - qi) * scale


@njit(cache=True)
def intersect(boxes: np.ndarray, lower: np.ndarray, upper: np.ndarray, nv: int) -> bool:
    """``handling.intersect`` of the records' boxes (priority order) into ``lower``,
    ``upper``; False when a bound is NaN or a box is crossed (then the reference
    names the limit)."""
    for k in range(boxes.shape[0]):
        lo, hi = view(boxes[k, B.lower], nv), view(boxes[k, B.upper], nv)
        for j in range(nv):
            if not (lo[j] <= hi[j] and lo[j] < np.inf and hi[j] > -np.inf):  # NaN, crossed
                return False
            if k == 0:
                lower[j], upper[j] = lo[j], hi[j]
            else:
                u = min(max(hi[j], lower[j]), upper[j])
                lower[j], upper[j] = min(max(lo[j], lower[j]), u), u
    if boxes.shape[0] == 0:
        lower[:], upper[:] = -np.inf, np.inf
    return True

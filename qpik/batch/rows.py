r"""The rows of qpik's tasks for N configurations at once (arrays over members).

The same maths as :class:`~qpik.FrameTask` and :class:`~qpik.PostureTask` (held equal
to them by ``tests/batch/test_batch.py``), written over a leading member axis:

- frame task: position rows :math:`J_p`, :math:`v_p = K(p_d - p) + v_d`; orientation
  rows :math:`J_r^{-1}(e_R) J_\omega`, :math:`v_R = J_r^{-1}(e_R)^T\omega_d + K e_R`
  with :math:`e_R = \log(R_d R^T)` from the unit quaternion of :math:`R_d R^T`
  (:math:`q_e = q_d \otimes \bar q`, the shorter way round,
  :math:`e_R = 2\,\mathrm{atan2}(\|v_e\|, w_e)\,v_e/\|v_e\|`) and
  :math:`J_r^{-1}(\phi) = (1 - c\theta^2) I + c\,\phi\phi^T + \tfrac12[\phi]_\times`,
  :math:`c = 1/\theta^2 - \cot(\theta/2)/(2\theta)` (series :math:`1/12 + \theta^2/720`
  below :math:`\theta^2 = 10^{-8}`); the kept rows, times their weights.
- posture task: rows :math:`W I`, :math:`b = K W (q_d - q)` (hinges and slides).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, cast

import numpy as np

from ..exceptions import InvalidValueError
from ..pose import ROTATION_TOL
from ..tasks import FrameTask, PostureTask

if TYPE_CHECKING:
    import mink


def quaternions(R: np.ndarray) -> np.ndarray:
    r"""Unit quaternions (N × 4, w x y z) of the rotation matrices ``R`` (N × 9 row-major,
    or N × 3 × 3): MuJoCo's ``mju_mat2Quat`` over all members at once (up to the sign,
    which :func:`rotation_error` does not see). Shepperd's method: per member the
    largest of :math:`1 + r_{00} + r_{11} + r_{22}` and :math:`1 + 2r_{ii} - \mathrm{tr}`
    is :math:`4 q_k^2` for the component it names, and the others follow from sums and
    differences of the off-diagonal entries divided by :math:`4 q_k`."""
    r = np.asarray(R, dtype=float).reshape(-1, 9).T
    m00, m01, m02, m10, m11, m12, m20, m21, m22 = r
    trace = m00 + m11 + m22
    squares = np.stack([1.0 + trace, 1.0 + 2.0 * m00 - trace, 1.0 + 2.0 * m11 - trace,
                        1.0 + 2.0 * m22 - trace])  # fmt: skip
    k = np.argmax(squares, axis=0)
    a, b, c = m21 - m12, m02 - m20, m10 - m01  # 4 w (x, y, z)
    if not k.any():  # w the largest for every member (so for rotations under 90°): its branch
        w = 0.5 * np.sqrt(squares[0])
        f = 0.25 / w
        return np.stack([w, a * f, b * f, c * f], axis=1)
    big = 0.5 * np.sqrt(np.take_along_axis(squares, k[None], 0)[0])  # q_k, the largest
    f = 0.25 / big
    d, e, g = m01 + m10, m02 + m20, m12 + m21  # 4 (xy, xz, yz)
    by_k = np.stack([
        np.stack([big, a * f, b * f, c * f]),
        np.stack([a * f, big, d * f, e * f]),
        np.stack([b * f, d * f, big, g * f]),
        np.stack([c * f, e * f, g * f, big]),
    ])  # fmt: skip
    n = len(k)
    return by_k[k, :, np.arange(n)]


def rotation_error(R_d: np.ndarray, R: np.ndarray) -> np.ndarray:
    r""":math:`e_R = \log(R_d R^T)` (N × 3, rad) of the target rotation ``R_d`` (3 × 3, or
    N × 3 × 3 per member) and the members' ``R`` (N × 3 × 3): from the unit quaternion
    :math:`(w, v)` of :math:`R_d R^T` (:func:`quaternions`), taken the shorter way round
    (:math:`w \ge 0`), :math:`e_R = 2\,\mathrm{atan2}(\|v\|, w)\,v/\|v\|` (``2 v / w``
    near zero) — ``FrameTask``'s :math:`q_d \otimes \bar q`, one conversion instead of
    two."""
    q = quaternions(np.matmul(R_d, R.transpose(0, 2, 1)))
    sign = np.where(q[:, 0] < 0.0, -1.0, 1.0)
    ew, v = q[:, 0] * sign, q[:, 1:] * sign[:, None]
    sn = np.linalg.norm(v, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.where(sn > 1e-12, 2.0 * np.arctan2(sn, ew) / sn, 2.0 / ew)
    return f[:, None] * v


def right_jacobian_inv(phi: np.ndarray) -> np.ndarray:
    """:math:`J_r^{-1}(\\phi)` (N × 3 × 3) of rotation vectors ``phi`` (N × 3, rad)."""
    theta2 = np.einsum("ij,ij->i", phi, phi)
    with np.errstate(divide="ignore", invalid="ignore"):
        theta = np.sqrt(theta2)
        c = np.where(
            theta2 < 1e-8,
            1.0 / 12.0 + theta2 / 720.0,
            1.0 / theta2 - 1.0 / (2.0 * theta * np.tan(0.5 * theta)),
        )
    x, y, z = phi.T
    M = c[:, None, None] * phi[:, :, None] * phi[:, None, :]
    M[:, [0, 1, 2], [0, 1, 2]] += (1.0 - c * theta2)[:, None]
    M[:, 0, 1] -= 0.5 * z
    M[:, 0, 2] += 0.5 * y
    M[:, 1, 0] += 0.5 * z
    M[:, 1, 2] -= 0.5 * x
    M[:, 2, 0] -= 0.5 * y
    M[:, 2, 1] += 0.5 * x
    return M


def frame_rows(
    task: FrameTask,
    p: np.ndarray,
    R: np.ndarray,
    J: np.ndarray,
    targets: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """``(A (N, k, nv), b (N, k))``: the task's weighted kept rows at every member, from
    :class:`~qpik.batch.kinematics.FrameKinematics`' ``p``, ``R`` and ``J``;
    ``targets``: per-member ``(p_d (N, 3) m, R_d (N, 3, 3))``, else the task's own."""
    K, vel = task.gain, task.target_velocity
    if targets is None:
        # The target is set before solving (the batch solver's precondition; not checked).
        p_d = cast("mink.SE3", task.target).translation()
        R_d = cast("np.ndarray", task.target_rotation)
    else:
        p_d, R_d = targets
    n, nv = len(p), J.shape[2]
    A, b = np.empty((n, 6, nv)), np.empty((n, 6))
    A[:, :3] = J[:, :3]
    b[:, :3] = K * (p_d - p) + vel[:3]
    if task.uses_rotation:
        e = rotation_error(R_d, R)
        Jr_inv = right_jacobian_inv(e)
        np.matmul(Jr_inv, J[:, 3:], out=A[:, 3:])
        b[:, 3:] = K * e
        if vel[3:].any():  # a feedforward ω: J_l⁻¹(e) ω_d = J_r⁻¹(e)ᵀ ω_d
            b[:, 3:] += np.einsum("nji,j->ni", Jr_inv, vel[3:])
    else:
        A[:, 3:], b[:, 3:] = 0.0, 0.0
    rows, w = task.kept_rows, task.weights
    if len(rows) == 6 and bool(np.all(w == 1.0)):  # every row, unit weights: as they are
        return A, b
    return A[:, rows] * w[:, None], b[:, rows] * w


def posture_rows(task: PostureTask, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(A (N, k, nv), b (N, k))`` of a posture task at the configurations ``Q``
    (hinges and slides: :math:`q_d \\ominus q = q_d - q`)."""
    rows, w = task.kept_rows, task.weights
    n, nv = len(Q), task.model.nv
    A = np.zeros((n, len(rows), nv))
    A[:, np.arange(len(rows)), rows] = w
    e = cast("np.ndarray", task.target)[None, :] - Q  # set before solving (not checked)
    return A, task.gain * w * e[:, rows]


def pose_targets(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(p_d (N, 3) m, R_d (N, 3, 3))`` of N target poses ``T`` (N × 4 × 4), checked
    all at once as :meth:`~qpik.FrameTask.set_target` checks one: finite, bottom row
    ``0 0 0 1``, a proper rotation (``RᵀR = I`` to :data:`~qpik.pose.ROTATION_TOL`,
    det = +1); a bad one is named by its index."""
    R = T[:, :3, :3]
    bad = ~np.isfinite(T).all(axis=(1, 2))
    bad |= np.any(T[:, 3] != [0.0, 0.0, 0.0, 1.0], axis=1)
    with np.errstate(invalid="ignore", over="ignore"):
        bad |= ~(_orthonormality(R) <= ROTATION_TOL) | ~(_det(R) > 0.0)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InvalidValueError(
            f"targets[{i}] must be a pose (finite, bottom row [0, 0, 0, 1], a rotation), "
            f"got {T[i].tolist()}"
        )
    return np.ascontiguousarray(T[:, :3, 3]), np.ascontiguousarray(R)


def _orthonormality(R: np.ndarray) -> np.ndarray:
    """``max |RᵀR − I|`` of N 3 × 3 matrices, each entry of RᵀR summed in the order
    :func:`~qpik.pose.checked_pose` sums it (a column's products top to bottom), so the
    verdict at the tolerance is the single check's, to the last bit."""
    u, v, w = R[:, :, 0].T, R[:, :, 1].T, R[:, :, 2].T  # the columns' entries, by row

    def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]

    entries = (dot(u, u) - 1.0, dot(v, v) - 1.0, dot(w, w) - 1.0, dot(u, v), dot(u, w), dot(v, w))
    return np.max(np.abs(np.array(entries)), axis=0)


def _det(R: np.ndarray) -> np.ndarray:
    """Determinants of N 3 × 3 matrices by the cofactor expansion along the first row
    (cheaper than ``numpy.linalg.det``'s batched LU at this size)."""
    (a, b, c), (d, e, f), (g, h, i) = R.transpose(1, 2, 0)
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)

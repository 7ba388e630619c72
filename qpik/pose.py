"""Checked poses: a target pose is a proper rigid transform, or an error.

Two versions of one check: :func:`checked_pose` (fast path, Python floats — targets
are set every tick by teleop-style loops) and :func:`checked_pose_reference` (NumPy,
the plain statement of the same conditions). A test holds them to the same verdicts.
"""

from __future__ import annotations

import math

import mink
import numpy as np

from .exceptions import InvalidValueError
from .validation import as_float_array

ROTATION_TOL = 1e-6
"""Largest entry of ``RᵀR − I`` accepted for a rotation block."""


def _matrix(T: mink.SE3 | np.ndarray, name: str) -> np.ndarray:
    if isinstance(T, mink.SE3):
        return T.as_matrix()
    M = as_float_array(T, name, "a mink.SE3 or a 4x4 array")
    if M.shape != (4, 4):
        raise InvalidValueError(f"{name} must be 4x4, got shape {M.shape}")
    return M


def rotation_defect(
    a: float, b: float, c: float, d: float, e: float, f: float, g: float, h: float, i: float
) -> tuple[float, float]:
    """``max |RᵀR − I|`` and ``det R`` of the rotation with rows ``(a b c), (d e f),
    (g h i)``, in floats — the pose checks' arithmetic, which compiled code compiles
    from this source (:mod:`qpik.compiled.pose_target`)."""
    off = max(
        abs(a * a + d * d + g * g - 1.0),
        abs(b * b + e * e + h * h - 1.0),
        abs(c * c + f * f + i * i - 1.0),
        abs(a * b + d * e + g * h),
        abs(a * c + d * f + g * i),
        abs(b * c + e * f + h * i),
    )
    return off, a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)


def checked_pose(T: mink.SE3 | np.ndarray, name: str = "T") -> tuple[list, list]:
    """Rotation rows and translation of a pose, as Python floats, after checking it.

    Raises:
        InvalidValueError: not numeric, not finite, wrong shape, bottom row not
            ``0 0 0 1``, or the rotation block is not a proper rotation (``RᵀR = I`` to
            :data:`ROTATION_TOL`, det = +1).
    """
    if type(T) is np.ndarray and T.dtype == np.float64 and T.shape == (4, 4):
        M = T  # the per-tick case, read and never written
    else:
        M = _matrix(T, name)
    rows = M.tolist()
    (a, b, c, x), (d, e, f, y), (g, h, i, z), bottom = rows
    total = a + b + c + d + e + f + g + h + i + x + y + z
    if not math.isfinite(total) and not np.isfinite(M[:3]).all():
        raise InvalidValueError(f"{name} must be finite, got {rows}")
    if bottom != [0.0, 0.0, 0.0, 1.0]:
        raise InvalidValueError(f"{name} bottom row must be [0, 0, 0, 1], got {bottom}")
    off, det = rotation_defect(a, b, c, d, e, f, g, h, i)
    if not off <= ROTATION_TOL or det < 0.0:
        raise InvalidValueError(f"{name} rotation block is not a rotation: {M[:3, :3].tolist()}")
    return [[a, b, c], [d, e, f], [g, h, i]], [x, y, z]


def checked_pose_reference(T: mink.SE3 | np.ndarray, name: str = "T") -> np.ndarray:
    """The same checks as :func:`checked_pose` in NumPy; returns the 4×4 matrix."""
    M = _matrix(T, name)
    if not np.isfinite(M[:3]).all():
        raise InvalidValueError(f"{name} must be finite, got {M.tolist()}")
    if not np.array_equal(M[3], [0.0, 0.0, 0.0, 1.0]):
        raise InvalidValueError(f"{name} bottom row must be [0, 0, 0, 1], got {M[3].tolist()}")
    R = M[:3, :3]
    if np.abs(R.T @ R - np.eye(3)).max() > ROTATION_TOL or np.linalg.det(R) < 0.0:
        raise InvalidValueError(f"{name} rotation block is not a rotation: {R.tolist()}")
    return M

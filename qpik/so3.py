"""SO(3) helpers the tasks and the compiled tick share (rotation vectors, Jacobians).

mink's ``SO3`` implements the same maps on objects; here they act on plain arrays
so that one tick allocates almost nothing. Tests check both against mink and against
finite differences.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def right_jacobian_inv(phi: np.ndarray) -> np.ndarray:
    r"""Inverse right (and, transposed, left) Jacobians of SO(3) at rotation vector ``phi`` (rad).

    .. math::

        J_r^{-1}(\phi) = I + \tfrac12[\phi]_\times + c(\theta)[\phi]_\times^2,\quad
        J_l^{-1}(\phi) = I - \tfrac12[\phi]_\times + c(\theta)[\phi]_\times^2,\\
        c(\theta) = \frac{1}{\theta^2} - \frac{\cot(\theta/2)}{2\theta},
        \quad \theta = \|\phi\|,

    with the series :math:`c = 1/12 + \theta^2/720` near zero. They satisfy
    :math:`\log(\exp(\phi)\exp(\delta)) \approx \phi + J_r^{-1}(\phi)\delta` and
    :math:`\log(\exp(\delta)\exp(\phi)) \approx \phi + J_l^{-1}(\phi)\delta`.
    """
    return right_jacobian_inv_xyz(*phi.tolist())


def right_jacobian_inv_xyz(x: float, y: float, z: float) -> np.ndarray:
    """:func:`right_jacobian_inv` of the rotation vector ``(x, y, z)`` given as floats."""
    return np.array(right_jacobian_inv_entries(x, y, z)).reshape(3, 3)


def right_jacobian_inv_entries(x: float, y: float, z: float) -> tuple[float, ...]:
    """The nine entries of :math:`J_r^{-1}(\\phi)`, row by row, as Python floats (the
    per-tick path writes them into a buffer of its own). Plain arithmetic on floats, so
    the compiled tick compiles this very function."""
    theta2 = x * x + y * y + z * z
    if theta2 < 1e-8:
        c = 1.0 / 12.0 + theta2 / 720.0
    else:
        theta = math.sqrt(theta2)
        c = 1.0 / theta2 - 1.0 / (2.0 * theta * math.tan(0.5 * theta))
    # [φ]×² = φφᵀ − θ² I, so both are (1 − cθ²) I ± ½[φ]× + c φφᵀ.
    d = 1.0 - c * theta2
    cxy, cxz, cyz = c * x * y, c * x * z, c * y * z
    hx, hy, hz = 0.5 * x, 0.5 * y, 0.5 * z
    # fmt: off
    return (
        d + c * x * x, cxy - hz, cxz + hy,
        cxy + hz, d + c * y * y, cyz - hx,
        cxz - hy, cyz + hx, d + c * z * z,
    )
    # fmt: on


def jacobians_inv(phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r"""``(J_r⁻¹(φ), J_l⁻¹(φ))``; note :math:`J_l^{-1}(\phi) = J_r^{-1}(\phi)^T`."""
    Jr_inv = right_jacobian_inv(phi)
    return Jr_inv, Jr_inv.T.copy()


def rotation_error_xyz(
    quat_d: Sequence[float], quat: Sequence[float]
) -> tuple[float, float, float]:
    r""":math:`e_R = \log(R_d R^T)` (rad) from unit quaternions ``(w, x, y, z)``, in floats.

    :math:`q_e = q_d \otimes \bar q`, taken the shorter way round (:math:`w_e \ge 0`),
    and :math:`e_R = 2\,\mathrm{atan2}(\|v_e\|, w_e)\,v_e/\|v_e\|` (``2 v_e / w_e``
    near zero). This runs every tick; tests hold it to mink's ``SO3.log``.
    """
    w, a, b, c = quat
    dw, da, db, dc = quat_d
    ew = dw * w + da * a + db * b + dc * c
    ex = -dw * a + da * w - db * c + dc * b
    ey = -dw * b + da * c + db * w - dc * a
    ez = -dw * c - da * b + db * a + dc * w
    if ew < 0.0:
        ew, ex, ey, ez = -ew, -ex, -ey, -ez
    sn = math.sqrt(ex * ex + ey * ey + ez * ez)
    f = 2.0 * math.atan2(sn, ew) / sn if sn > 1e-12 else 2.0 / ew
    return f * ex, f * ey, f * ez

r"""Closed-form inverse kinematics: the planar two-link arm.

The arm of the tutorial (``qpik.scenes.load("two_link")``): two hinges about z, link
lengths :math:`L_1, L_2` (m), forward kinematics

.. math::

    f(q) = \begin{bmatrix} L_1 \cos q_1 + L_2 \cos(q_1 + q_2) \\
                           L_1 \sin q_1 + L_2 \sin(q_1 + q_2) \end{bmatrix}.

For a target :math:`(x, y)` at distance :math:`r` from the base, the law of cosines
gives the elbow, :math:`\cos q_2 = (r^2 - L_1^2 - L_2^2) / (2 L_1 L_2)`, two values
:math:`q_2 = \pm \arccos(\cdot)` (the two elbow branches), and then the shoulder
:math:`q_1 = \operatorname{atan2}(y, x) - \operatorname{atan2}(L_2 \sin q_2,
L_1 + L_2 \cos q_2)`. The target is reachable exactly on the annulus
:math:`|L_1 - L_2| \le r \le L_1 + L_2`; on its two circles the branches coincide (one
solution: the arm stretched, :math:`q_2 = 0`, or folded, :math:`q_2 = \pi`).
"""

from __future__ import annotations

import math

from ..exceptions import InvalidValueError
from ..validation import is_real_number

BOUNDARY_TOLERANCE = 1e-12
r"""Relative amount by which :math:`|\cos q_2|` may exceed 1 and still count as on the
annulus' boundary (rounding in :math:`r^2`): such a target gets its one solution."""


def two_link_ik(x: float, y: float, L1: float, L2: float) -> list[tuple[float, float]]:
    r"""Every joint solution :math:`(q_1, q_2)` (rad, in :math:`(-\pi, \pi]`) with
    :math:`f(q) = (x, y)` (module docstring).

    Args:
        x, y: Target position in the arm's plane (m), relative to the first joint.
        L1, L2: Link lengths (m), > 0.

    Returns:
        Two solutions inside the annulus, the branch with :math:`q_2 > 0` first; one on
        its boundary (:math:`q_2 = 0` stretched, :math:`q_2 = \pi` folded; at the base
        itself, :math:`L_1 = L_2` and :math:`r = 0`, every :math:`q_1` is a solution and
        :math:`q_1 = 0` is returned); an empty list outside it (a result, not an error).

    Raises:
        InvalidValueError: a value that is not a finite real number, or a link length
            that is not > 0.
    """
    for name, value in (("x", x), ("y", y), ("L1", L1), ("L2", L2)):
        if not is_real_number(value) or not math.isfinite(float(value)):
            raise InvalidValueError(f"{name} must be a finite number (m), got {value!r}")
    x, y, L1, L2 = float(x), float(y), float(L1), float(L2)
    if not (L1 > 0.0 and L2 > 0.0):
        raise InvalidValueError(f"link lengths must be > 0 m, got L1={L1!r}, L2={L2!r}")
    c2 = (x * x + y * y - L1 * L1 - L2 * L2) / (2.0 * L1 * L2)
    if abs(c2) > 1.0 + BOUNDARY_TOLERANCE:
        return []
    c2 = min(1.0, max(-1.0, c2))
    if x == 0.0 and y == 0.0:  # folded onto the base (L1 = L2): any q1 will do
        return [(0.0, math.pi)]
    s2 = math.sqrt((1.0 - c2) * (1.0 + c2))  # ≥ 0; exact 0 on the boundary
    heading = math.atan2(y, x)
    solutions = []
    for q2 in (math.atan2(s2, c2), math.atan2(-s2, c2)) if s2 > 0.0 else (math.atan2(0.0, c2),):
        q1 = heading - math.atan2(L2 * math.sin(q2), L1 + L2 * math.cos(q2))
        solutions.append((_wrap(q1), _wrap(q2)))
    return solutions


def _wrap(angle: float) -> float:
    """``angle`` in (−π, π]."""
    wrapped = math.remainder(angle, math.tau)  # in [−π, π]
    return math.pi if wrapped == -math.pi else wrapped

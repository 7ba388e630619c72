r"""How far a command is from being the tick's answer: box violation and KKT residual.

For the box-constrained QP of a tick,

.. math::

    \min_x\ \tfrac12 x^T H x + c^T x \quad\text{s.t.}\quad l \le x \le u,
    \qquad H = A^T A + D,\ c = -A^T b,

``x`` is optimal exactly when it is in the box and the gradient
:math:`g = Hx + c = A^T(Ax - b) + Dx` vanishes on free joints, is :math:`\ge 0` at a
lower bound and :math:`\le 0` at an upper one (the multipliers' signs). All of it is
one fixed-point condition, the projected gradient:

.. math::

    r(x) = \| x - \Pi_{[l,u]}(x - g) \|_\infty = 0 .

:func:`kkt_residual` reports :math:`r` relative to the size of the problem's data,
:math:`r / \max(1, \|c\|_\infty)`, so one tolerance serves targets near and far.
Per joint, :math:`r_i = \min(|g_i|, \text{distance to the bound the gradient points
at})`: no active-set guess and no tolerance for "on a bound" is needed.
"""

from __future__ import annotations

import numpy as np

from .problem import Problem


def box_violation(problem: Problem, x: np.ndarray) -> float:
    """Largest amount by which ``x`` leaves the box (rad/s; 0 inside)."""
    return max(
        float(np.max(problem.lower - x, initial=0.0)),
        float(np.max(x - problem.upper, initial=0.0)),
    )


def gradient_at(problem: Problem, x: np.ndarray) -> np.ndarray:
    r""":math:`g = A^T(Ax - b) + Dx`, the objective's gradient at ``x`` (two products,
    no Hessian)."""
    return (problem.A @ x - problem.b) @ problem.A + problem.diag * x


def kkt_residual(problem: Problem, x: np.ndarray) -> float:
    r"""Relative projected-gradient residual :math:`\|x - \Pi(x - g)\|_\infty /
    \max(1, \|c\|_\infty)` of ``x`` (0 at the optimum; see the module docstring).

    ``x`` is taken as it is; a point outside the box is first measured by
    :func:`box_violation`. A non-finite ``x`` or problem gives ``inf``.
    """
    g = gradient_at(problem, x)
    step = np.minimum(np.maximum(x - g, problem.lower), problem.upper)
    r = float(np.max(np.abs(x - step), initial=0.0))
    scale = max(1.0, float(np.max(np.abs(problem.b @ problem.A), initial=0.0)))
    residual = r / scale
    return residual if np.isfinite(residual) else float("inf")

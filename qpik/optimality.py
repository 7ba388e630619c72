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

:func:`kkt_residual` reports :math:`r` relative to the size of the terms that make up
the gradient, :math:`r / \max(\|Hx\|_\infty, \|c\|_\infty, \epsilon)` (as OSQP scales
its dual residual): rounding in :math:`Hx` is then measured against :math:`Hx`, so a
heavily weighted task at rest passes, and a tiny problem is not excused by a floor of
1. Per joint, :math:`r_i = \min(|g_i|, \text{distance to the bound the gradient points
at})`: no active-set guess and no tolerance for "on a bound" is needed.

The residual bounds the distance to the optimum only up to the conditioning of H:
along a direction where H is nearly flat (a redundant arm's null space, weighted only
by λ²), an answer can sit :math:`\approx r \cdot \text{scale} / \lambda_{\min}(H)` away
with the objective all but equal.
"""

from __future__ import annotations

import numpy as np

from .problem import Problem

SCALE_FLOOR = 1e-12
"""ε of the relative residual (task units²/(rad/s)): below it the problem is zero."""


def box_violation(problem: Problem, x: np.ndarray) -> float:
    """Largest amount by which ``x`` leaves the box (rad/s; 0 inside, inf for NaN)."""
    worst = max(
        float(np.maximum.reduce(problem.lower - x, initial=0.0)),
        float(np.maximum.reduce(x - problem.upper, initial=0.0)),
    )
    return worst if worst == worst else float("inf")  # NaN compares unequal


def kkt_residual(problem: Problem, x: np.ndarray) -> float:
    r"""Relative projected-gradient residual of ``x`` (0 at the optimum; see the module
    docstring). ``x`` is taken as it is: measure a point outside the box with
    :func:`box_violation` first. A non-finite ``x`` or problem gives ``inf``."""
    A, b = problem.A, problem.b
    Hx = (A @ x) @ A + problem.diag * x
    c = b @ A
    np.negative(c, out=c)
    g = Hx + c
    step = np.subtract(x, g, out=g)
    np.maximum(step, problem.lower, out=step)
    np.minimum(step, problem.upper, out=step)
    np.subtract(x, step, out=step)
    r = float(np.maximum.reduce(np.abs(step, out=step), initial=0.0))
    scale = max(
        float(np.maximum.reduce(np.abs(Hx, out=Hx), initial=0.0)),
        float(np.maximum.reduce(np.abs(c, out=c), initial=0.0)),
        SCALE_FLOOR,
    )
    residual = r / scale
    return residual if np.isfinite(residual) else float("inf")

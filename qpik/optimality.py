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

With general rows (``G x ≤ h``, ``E x = f``: row limits and constraint tasks) the
multipliers are no longer read off the gradient's sign per joint. The check then
estimates them: the constraints active at ``x`` (box bounds and rows within
:data:`ACTIVE_SLACK` of their bound, each row scaled to unit norm) give the columns of
:math:`M`; :math:`\mu^\star = \arg\min_{\mu \ge 0} \| g + M \mu \|_2` (an NNLS; an
equality row enters with both signs), and the residual is the larger of the
stationarity :math:`\| g + M \mu^\star \|_\infty` and the complementarity
:math:`\max_j \mu^\star_j s_j` (:math:`s_j` the constraint's slack: a multiplier on a
constraint that is not quite active costs), relative as above. Rows with
:math:`h = +\infty` (inactive this tick) leave the box check exact. Feasibility of the
rows is :func:`row_violation`.

The residual bounds the distance to the optimum only up to the conditioning of H:
along a direction where H is nearly flat (a redundant arm's null space, weighted only
by λ²), an answer can sit :math:`\approx r \cdot \text{scale} / \lambda_{\min}(H)` away
with the objective all but equal.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import nnls

from .problem import Problem

TIGHT_SLACK = 1e-12
"""Slack (rad/s, unit rows) within which a constraint is active to rounding; also the
relative residual below which the tight estimate is taken as it is."""
ACTIVE_SLACK = 1e-6
"""Distance to its bound (rad/s, rows scaled to unit norm) within which a constraint
counts as active in the check with rows: above every backend's tolerance on the
rows, far below any slack that matters (1e-6 rad/s over a 2 ms tick is 2e-9 rad)."""

SCALE_FLOOR = 1e-12
"""The ε of the relative residual, in task units² per rad/s; below it the problem is
zero."""


def box_violation(problem: Problem, x: np.ndarray) -> float:
    """Largest amount by which ``x`` leaves the box (rad/s; 0 inside, inf for NaN)."""
    below = float(np.maximum.reduce(problem.lower - x, initial=0.0))
    above = float(np.maximum.reduce(x - problem.upper, initial=0.0))
    if below != below or above != above:  # a NaN (NaN compares unequal)
        return float("inf")
    return max(below, above)


def row_violation(problem: Problem, x: np.ndarray) -> float:
    """Largest violation of ``G x ≤ h`` and ``E x = f`` (rows scaled to unit norm:
    rad/s; 0 when met or when there are no rows, inf for a NaN on a nonzero row)."""
    worst = 0.0
    for M, rhs, equality in ((problem.G, problem.h, False), (problem.E, problem.f, True)):
        if not len(rhs):
            continue
        norms = np.linalg.norm(M, axis=1)
        gap = M @ x - rhs
        gap = np.abs(gap) if equality else np.maximum(gap, 0.0)
        on = norms != 0.0  # a row with a NaN is "on": its NaN is found
        scaled = float(np.max(gap[on] / norms[on], initial=0.0))
        # A NaN, or a zero row that cannot be met (0 ≤ h < 0, 0 = f ≠ 0).
        if scaled != scaled or np.any(gap[~on] > 0.0):
            return float("inf")
        worst = max(worst, scaled)
    return worst


def kkt_residual(problem: Problem, x: np.ndarray) -> float:
    r"""Relative projected-gradient residual of ``x`` (0 at the optimum; see the module
    docstring). ``x`` is taken as it is: measure a point outside the box with
    :func:`box_violation` first (and outside the rows with :func:`row_violation`). A
    non-finite ``x`` or problem gives ``inf``."""
    if len(problem.f) or bool(np.any(problem.h < np.inf)):  # an active row this tick
        return _kkt_residual_rows(problem, x)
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


def _kkt_residual_rows(problem: Problem, x: np.ndarray) -> float:
    """:func:`kkt_residual` with general rows: the NNLS multiplier estimate over the
    active constraints (module docstring), first over those within
    :data:`TIGHT_SLACK` of their bound (complementarity then holds to rounding); only
    if that leaves a residual, over those within :data:`ACTIVE_SLACK` with the
    complementarity term — the smaller of the two (each a valid measure)."""
    A, b = problem.A, problem.b
    Hx = (A @ x) @ A + problem.diag * x
    c = -(b @ A)
    g = Hx + c
    if not (np.isfinite(g).all() and np.isfinite(x).all()):
        return float("inf")
    scale = max(float(np.max(np.abs(Hx), initial=0.0)), float(np.max(np.abs(c), initial=0.0)))
    scale = max(scale, SCALE_FLOOR)
    normals, slacks = _constraints(problem, x)  # those within ACTIVE_SLACK
    tight = slacks <= TIGHT_SLACK
    residual = _stationarity(normals[:, tight], g) / scale
    if residual > TIGHT_SLACK and not tight.all():
        r, mu = _stationarity(normals, g, multipliers=True)
        complementarity = float(np.max(mu * np.maximum(slacks, 0.0), initial=0.0))
        residual = min(residual, max(r, complementarity) / scale)
    return residual if np.isfinite(residual) else float("inf")


def _constraints(problem: Problem, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The constraints within :data:`ACTIVE_SLACK` of their bound, as ``aᵀx ≤ β`` with
    unit normals: ``(normals as columns, slacks β − aᵀx)`` — box bounds, rows of ``G``
    (``h < inf``, G_i ≠ 0), and each row of ``E`` twice (both signs, slack 0)."""
    lower_slack, upper_slack = x - problem.lower, problem.upper - x
    lo = np.flatnonzero(lower_slack <= ACTIVE_SLACK)
    up = np.flatnonzero(upper_slack <= ACTIVE_SLACK)
    n = problem.nv
    blocks = []
    if lo.size or up.size:
        box = np.zeros((n, lo.size + up.size))
        box[lo, np.arange(lo.size)] = -1.0
        box[up, lo.size + np.arange(up.size)] = 1.0
        blocks.append(box)
    slacks = [lower_slack[lo], upper_slack[up]]
    G, h = problem.G, problem.h
    live = np.flatnonzero(h < np.inf)
    if live.size:
        Gl = G[live]
        norms = np.sqrt(np.einsum("ij,ij->i", Gl, Gl))
        slack = np.full(live.size, np.inf)
        on = norms > 0.0
        slack[on] = (h[live][on] - Gl[on] @ x) / norms[on]
        near = np.flatnonzero(slack <= ACTIVE_SLACK)
        blocks.append((Gl[near] / norms[near, None]).T)
        slacks.append(slack[near])
    E = problem.E
    if len(problem.f):
        norms = np.sqrt(np.einsum("ij,ij->i", E, E))
        on = norms > 0.0
        unit = (E[on] / norms[on, None]).T
        blocks += [unit, -unit]
        slacks += [np.zeros(unit.shape[1])] * 2
    if not blocks:
        return np.zeros((n, 0)), np.zeros(0)
    return np.hstack(blocks), np.concatenate(slacks)


def _stationarity(M: np.ndarray, g: np.ndarray, multipliers: bool = False):
    """``‖g + M μ‖∞`` at the NNLS ``μ = argmin_{μ ≥ 0} ‖g + M μ‖₂`` (and ``μ``)."""
    if M.shape[1]:
        mu, _ = nnls(M, -g)
        g = g + M @ mu
    else:
        mu = np.zeros(0)
    r = float(np.max(np.abs(g), initial=0.0))
    return (r, mu) if multipliers else r

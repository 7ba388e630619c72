r"""The check of a QP answer with general rows in compiled code: the row violation and
the KKT residual of :mod:`qpik.optimality` (the reference), the same definitions on the
same constraints — box bounds and rows within ``ACTIVE_SLACK`` of their bound, rows
scaled to unit norm, an equality row with both signs — with the multipliers estimated by
an NNLS of Lawson and Hanson (the reference calls SciPy's). Both reach the minimum of
the same NNLS, so the two residuals differ by rounding (and by the NNLS's tolerances
where that minimum is not unique).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types

from ..optimality import ACTIVE_SLACK, SCALE_FLOOR, TIGHT_SLACK
from ..problem import Problem
from . import cache as _cache  # noqa: F401 - numba's cache stamped by every source
from . import solve
from .nnls import nnls, residual


@njit(cache=True)
def row_violation(G: np.ndarray, h: np.ndarray, E: np.ndarray, f: np.ndarray,
                  x: np.ndarray) -> float:  # fmt: skip
    """Largest violation of ``G x ≤ h`` and ``E x = f``, rows scaled to unit norm
    (rad/s; 0 when met, inf for NaN on a nonzero row or a zero row that cannot be
    met)."""
    worst = 0.0
    for equality in (False, True):
        M, rhs = (E, f) if equality else (G, h)
        for i in range(rhs.shape[0]):
            norm2, gap = 0.0, -rhs[i]
            for j in range(x.shape[0]):
                norm2 += M[i, j] * M[i, j]
                gap += M[i, j] * x[j]
            if norm2 != 0.0 and gap != gap:  # a NaN in the row, in x or in its bound
                return math.inf
            gap = abs(gap) if equality else max(gap, 0.0)
            if norm2 != 0.0:
                worst = max(worst, gap / math.sqrt(norm2))
            elif gap > 0.0:  # a zero row that cannot be met (0 ≤ h < 0, 0 = f ≠ 0)
                return math.inf
    return worst


@njit(cache=True)
def _constraints(
    lower: np.ndarray, upper: np.ndarray, G: np.ndarray, h: np.ndarray, E: np.ndarray,
    x: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """The active constraints as unit normals (columns) and slacks, in the reference's
    order: lower bounds, upper bounds, rows of G, then E with + and − signs."""
    n = x.shape[0]
    cols = np.zeros((n, 2 * n + G.shape[0] + 2 * E.shape[0]))
    slacks = np.zeros(cols.shape[1])
    k = 0
    for side in (-1.0, 1.0):
        for j in range(n):
            slack = x[j] - lower[j] if side < 0.0 else upper[j] - x[j]
            if slack <= ACTIVE_SLACK:
                cols[j, k], slacks[k] = side, slack
                k += 1
    for i in range(G.shape[0]):
        if not h[i] < np.inf:
            continue
        norm2, gx = 0.0, 0.0
        for j in range(n):
            norm2 += G[i, j] * G[i, j]
            gx += G[i, j] * x[j]
        norm = math.sqrt(norm2)
        if norm > 0.0 and (h[i] - gx) / norm <= ACTIVE_SLACK:
            for j in range(n):
                cols[j, k] = G[i, j] / norm
            slacks[k] = (h[i] - gx) / norm
            k += 1
    for side in (1.0, -1.0):
        for i in range(E.shape[0]):
            norm2 = 0.0
            for j in range(n):
                norm2 += E[i, j] * E[i, j]
            if norm2 > 0.0:
                norm = math.sqrt(norm2)
                for j in range(n):
                    cols[j, k] = side * E[i, j] / norm
                k += 1
    return cols[:, :k].copy(), slacks[:k].copy()


@njit(cache=True)
def _stationarity(M: np.ndarray, g: np.ndarray) -> tuple[float, np.ndarray]:
    """``‖g + M μ‖∞`` at the NNLS ``μ = argmin_{μ ≥ 0} ‖g + M μ‖₂``, and ``μ`` (inf
    when the NNLS did not converge: the answer is then not certified)."""
    mu, converged = nnls(M, -g)
    if not converged:
        return math.inf, mu
    r = np.empty(g.shape[0])
    residual(M, mu, -g, r)  # −(g + M μ)
    worst = 0.0
    for i in range(r.shape[0]):
        worst = max(worst, abs(r[i]))
    return worst, mu


@njit(cache=True)
def _columns(M: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """The columns of ``M`` where ``keep``."""
    out = np.empty((M.shape[0], int(keep.sum())))
    k = 0
    for c in range(M.shape[1]):
        if keep[c]:
            out[:, k] = M[:, c]
            k += 1
    return out


@njit(cache=True)
def kkt_residual_rows(
    A: np.ndarray, b: np.ndarray, diag: np.ndarray, lower: np.ndarray, upper: np.ndarray,
    G: np.ndarray, h: np.ndarray, E: np.ndarray, x: np.ndarray,
) -> float:  # fmt: skip
    """The relative KKT residual of ``x`` with general rows
    (``qpik.optimality._kkt_residual_rows``): the tight estimate, and only if that
    leaves a residual the one over every active constraint with complementarity."""
    m, n = A.shape
    Ax = np.zeros(m)
    for i in range(m):
        for j in range(n):
            Ax[i] += A[i, j] * x[j]
    Hx, c = diag * x, np.zeros(n)
    for i in range(m):
        for j in range(n):
            Hx[j] += Ax[i] * A[i, j]
            c[j] -= b[i] * A[i, j]
    g = Hx + c
    for j in range(x.shape[0]):
        if not (math.isfinite(g[j]) and math.isfinite(x[j])):
            return math.inf
    scale = SCALE_FLOOR
    for j in range(x.shape[0]):
        scale = max(scale, abs(Hx[j]), abs(c[j]))
    normals, slacks = _constraints(lower, upper, G, h, E, x)
    tight = slacks <= TIGHT_SLACK
    residual = _stationarity(_columns(normals, tight), g)[0] / scale
    if residual > TIGHT_SLACK and not tight.all():
        r, mu = _stationarity(normals, g)
        complementarity = 0.0
        for k in range(mu.shape[0]):
            complementarity = max(complementarity, mu[k] * max(slacks[k], 0.0))
        residual = min(residual, max(r, complementarity) / scale)
    return residual if math.isfinite(residual) else math.inf


@njit(cache=True)
def answer_check(
    A: np.ndarray, b: np.ndarray, diag: np.ndarray, lower: np.ndarray, upper: np.ndarray,
    G: np.ndarray, h: np.ndarray, E: np.ndarray, f: np.ndarray, x: np.ndarray,
    tolerance: float, out: np.ndarray,
) -> None:  # fmt: skip
    """The checks of a finite answer ``x`` as the backend chain runs them, into ``out``:
    its box violation and row violation (rad/s), and — when both are within
    ``tolerance`` — ``x`` projected onto the box in place and its KKT residual (with
    the active rows, or of the box alone: ``qpik.optimality.kkt_residual``'s choice);
    ``inf`` where not computed."""
    out[:] = math.inf
    outside = 0.0
    for j in range(x.shape[0]):
        below, above = lower[j] - x[j], x[j] - upper[j]
        if below != below or above != above:  # a NaN bound
            return
        outside = max(outside, below, above)
    out[0] = outside
    if not outside <= tolerance:
        return
    out[1] = row_violation(G, h, E, f, x)
    if not out[1] <= tolerance:
        return
    for j in range(x.shape[0]):
        x[j] = min(max(x[j], lower[j]), upper[j])
    active = f.shape[0] > 0
    for i in range(h.shape[0]):
        active = active or h[i] < np.inf
    if active:
        out[2] = kkt_residual_rows(A, b, diag, lower, upper, G, h, E, x)
    else:
        out[2] = solve.kkt_residual(A, b, diag, lower, upper, x, np.empty(A.shape[0]))


def ready() -> None:
    """Compile :func:`answer_check`, or load it from numba's cache, if this process has
    not yet (for its one signature: float64 arrays, C-contiguous)."""
    if not answer_check.signatures:
        f1, f2 = types.float64[::1], types.float64[:, ::1]
        answer_check.compile((f2, f1, f1, f1, f1, f2, f1, f2, f1, f1, types.float64, f1))


def problem_check(problem: Problem, x: np.ndarray, tolerance: float) -> tuple[float, float, float]:
    """:func:`answer_check` of a problem's answer: ``(box violation, row violation, KKT
    residual)``, ``x`` projected onto the box where both violations are within
    ``tolerance``."""
    p, out = problem, np.empty(3)
    answer_check(p.A, p.b, p.diag, p.lower, p.upper, p.G, p.h, p.E, p.f, x, tolerance, out)
    outside, off, residual = out.tolist()
    return outside, off, residual

r"""A non-negative least-squares solver in compiled code: Lawson and Hanson's active-set
method, :math:`\min_{\mu \ge 0} \|M \mu - d\|_2`, for the multipliers of the compiled
KKT check (:mod:`qpik.compiled.optimality`). The passive set's least squares are solved
by Householder QR, which sets aside a column dependent on the others (an equality row's
two signs), and the answer is computed for ``d / ‖d‖∞`` so its tolerances scale with
``d``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import cache as _cache  # noqa: F401 - numba's cache stamped by every source

_EPS = np.finfo(np.float64).eps

DEPENDENT = 1e-12
"""A passive column whose part orthogonal to the columns before it is at most this share
of its norm counts as dependent on them (an equality row's two signs, parallel rows):
its coefficient is 0, and the others are solved without it."""


@njit(cache=True)
def _least_squares(M: np.ndarray, passive: np.ndarray, d: np.ndarray, z: np.ndarray) -> None:
    """``z`` on the passive columns: the least-squares solution of ``M_P z_P = d`` by
    Householder QR (0 elsewhere, and on a column dependent on the earlier ones:
    :data:`DEPENDENT`)."""
    m = M.shape[0]
    idx = np.flatnonzero(passive)
    k = idx.shape[0]
    R = np.empty((m, k))
    for c in range(k):
        R[:, c] = M[:, idx[c]]
    y = d.copy()
    z[:] = 0.0
    rows = np.full(k, -1)  # each independent column's pivot row
    r = 0
    for c in range(k):
        if r == m:
            break
        size = math.sqrt(np.sum(R[:, c] ** 2))  # its norm (the reflections keep it)
        norm = math.sqrt(np.sum(R[r:, c] ** 2))  # its part orthogonal to the pivots'
        if not norm > DEPENDENT * size:
            continue
        alpha = -norm if R[r, c] > 0.0 else norm
        v = R[r:, c].copy()
        v[0] -= alpha
        vv = np.sum(v * v)
        for col in range(c + 1, k):
            R[r:, col] -= (2.0 * np.sum(v * R[r:, col]) / vv) * v
        y[r:] -= (2.0 * np.sum(v * y[r:]) / vv) * v
        R[r, c], rows[c] = alpha, r
        r += 1
    for c in range(k - 1, -1, -1):
        if rows[c] < 0:
            continue
        t = y[rows[c]]
        for col in range(c + 1, k):
            if rows[col] >= 0:
                t -= R[rows[c], col] * z[idx[col]]
        z[idx[c]] = t / R[rows[c], c]


@njit(cache=True)
def nnls(M: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, bool]:
    """``argmin_{μ ≥ 0} ‖M μ − d‖₂`` by Lawson and Hanson's active-set method (a column
    whose coefficient comes out ≤ 0 as it enters is set aside until μ moves), and
    whether it converged within ``3n + 1`` steps. It solves for ``d / ‖d‖∞`` and scales
    the answer back, so its tolerances are relative to ``d`` as to ``M``."""
    m, n = M.shape
    mu, z = np.zeros(n), np.zeros(n)
    passive, aside = np.zeros(n, dtype=np.bool_), np.zeros(n, dtype=np.bool_)
    size, unit = 0.0, 0.0
    for i in range(m):
        unit = max(unit, abs(d[i]))
        for j in range(n):
            size = max(size, abs(M[i, j]))
    if unit == 0.0 or n == 0:
        return mu, True
    d = d / unit
    tol = 10.0 * max(m, n) * _EPS * max(size, 1.0)
    w, r = np.empty(n), np.empty(m)
    for _ in range(3 * n + 1):
        residual(M, mu, d, r)
        for j in range(n):
            w[j] = 0.0
            for i in range(m):
                w[j] += M[i, j] * r[i]
        best, j_best = tol, -1
        for j in range(n):
            if not passive[j] and not aside[j] and w[j] > best:
                best, j_best = w[j], j
        if j_best < 0:
            return mu * unit, True
        passive[j_best] = True
        _least_squares(M, passive, d, z)
        if z[j_best] <= 0.0:  # rounding or a dependent column: it cannot enter now
            passive[j_best], aside[j_best] = False, True
            continue
        aside[:] = False
        if not _descend(M, passive, d, mu, z, tol):
            break
    return mu * unit, False


@njit(cache=True)
def _descend(
    M: np.ndarray, passive: np.ndarray, d: np.ndarray, mu: np.ndarray, z: np.ndarray,
    tol: float,
) -> bool:  # fmt: skip
    """Lawson and Hanson's inner loop: from ``μ`` toward the passive set's
    least-squares ``z`` until every passive coefficient is positive, dropping those
    that reach 0; False if that takes more than ``3n + 1`` steps."""
    n = mu.shape[0]
    for _ in range(3 * n + 1):
        alpha = math.inf
        for j in range(n):
            if passive[j] and z[j] <= 0.0:
                gap = mu[j] - z[j]
                alpha = min(alpha, mu[j] / gap if gap > 0.0 else 0.0)
        if alpha == math.inf:
            mu[:] = z
            return True
        for j in range(n):
            mu[j] += alpha * (z[j] - mu[j])
            if passive[j] and mu[j] <= tol:
                passive[j], mu[j] = False, 0.0
        _least_squares(M, passive, d, z)
    return False


@njit(cache=True)
def residual(M: np.ndarray, mu: np.ndarray, d: np.ndarray, r: np.ndarray) -> None:
    """``r = d − M μ``."""
    for i in range(M.shape[0]):
        t = d[i]
        for j in range(M.shape[1]):
            t -= M[i, j] * mu[j]
        r[i] = t

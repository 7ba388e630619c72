"""The compiled command step: the closed form, the limit modes and the box QP.

The same problem and the same answers as the reference (``qpik.backends.closed_form``,
``qpik.limits.handling``, ``qpik.command``), computed by loops over the few joints of
an arm: a Cholesky factorisation of the smaller normal system for the closed form, and
for the box QP the active-set steps of block principal pivoting, whose answer is
accepted only when the KKT conditions certify it (otherwise the tick asks the
reference's checked backend chain).
Rounding differs from LAPACK's, so the two paths agree to about ``1e-15 κ`` relative
(κ the normal system's condition number), not bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..backends.closed_form import BLOCK_TRIES, CLAMPED_TOL, TINY_DAMPING, TINY_DIAGONAL
from ..optimality import SCALE_FLOOR
from . import cache as _cache  # noqa: F401 - numba's cache stamped by every source
from .pointers import int64_view, shaped, view

BOX_QP_PASSES = 32
"""Active sets the compiled box QP tries before it leaves the problem to the backend
chain (each pass exchanges the joints that break the KKT conditions: see
``closed_form.solve_clamped``)."""


@njit(cache=True)
def cholesky_solve(G: np.ndarray, r: np.ndarray) -> bool:
    """Solve ``G x = r`` in place (``r`` becomes ``x``; ``G`` its Cholesky factor ``L``,
    lower triangle, with ``1 / L_jj`` on the diagonal) for symmetric positive definite
    ``G``; False when it is not. Each pivot is divided into 1 once and multiplied
    after: in a system this small the chain of divisions bounds the time."""
    n = G.shape[0]
    for j in range(n):
        s = G[j, j]
        for k in range(j):
            s -= G[j, k] * G[j, k]
        if not s > 0.0:
            return False
        inv = 1.0 / math.sqrt(s)
        G[j, j] = inv
        for i in range(j + 1, n):
            t = G[i, j]
            for k in range(j):
                t -= G[i, k] * G[j, k]
            G[i, j] = t * inv
    for i in range(n):  # L y = r
        t = r[i]
        for k in range(i):
            t -= G[i, k] * r[k]
        r[i] = t * G[i, i]
    for i in range(n - 1, -1, -1):  # Lᵀ x = y
        t = r[i]
        for k in range(i + 1, n):
            t -= G[k, i] * r[k]
        r[i] = t * G[i, i]
    return True


@njit(cache=True)
def normal_matrix(A: np.ndarray, diag: np.ndarray, H: np.ndarray) -> None:
    """``H = AᵀA + diag(d)`` (nv × nv)."""
    m, n = A.shape
    for i in range(n):
        for j in range(i, n):
            s = 0.0
            for k in range(m):
                s += A[k, i] * A[k, j]
            H[i, j] = H[j, i] = s
        H[i, i] += diag[i]


@njit(cache=True)
def closed_form(
    A: np.ndarray, b: np.ndarray, diag: np.ndarray, uniform: bool, lam2: float,
    x: np.ndarray, work: np.ndarray,
) -> bool:  # fmt: skip
    """The unconstrained minimiser into ``x``: for ``D = λ² I`` from the smaller normal
    system, ``Aᵀ(AAᵀ + λ²I)⁻¹b`` or ``(AᵀA + λ²I)⁻¹Aᵀb``; for another diagonal ``D``,
    ``(AᵀA + D)⁻¹Aᵀb``. False where the reference takes the SVD (D ≤ ``TINY_DIAGONAL`` somewhere)
    or the system is not positive definite. ``work``: at least ``max(m² + m, n²)``
    floats."""
    m, n = A.shape
    if m == 0:
        x[:] = 0.0
        return True
    if uniform and not lam2 > TINY_DAMPING:
        return False
    if not uniform:
        for j in range(n):
            if not diag[j] > TINY_DIAGONAL:
                return False
    if uniform and m <= n:  # (AAᵀ + λ²I) y = b, x = Aᵀ y
        at = work.ctypes.data  # views by address: a view's reshape calls out to a helper
        G = shaped(at, (m, m))
        for i in range(m):
            for j in range(i, m):
                s = 0.0
                for k in range(n):
                    s += A[i, k] * A[j, k]
                G[i, j] = G[j, i] = s
            G[i, i] += lam2
        y = view(at + 8 * m * m, m)
        y[:] = b
        if not cholesky_solve(G, y):
            return False
        for j in range(n):
            s = 0.0
            for i in range(m):
                s += y[i] * A[i, j]
            x[j] = s
        return True
    H = shaped(work.ctypes.data, (n, n))
    normal_matrix(A, diag, H)
    for j in range(n):
        s = 0.0
        for i in range(m):
            s += b[i] * A[i, j]
        x[j] = s
    return cholesky_solve(H, x)


@njit(cache=True)
def clip_into(x: np.ndarray, lower: np.ndarray, upper: np.ndarray, y: np.ndarray) -> bool:
    """``y = min(max(x, l), u)``; whether anything changed."""
    changed = False
    for j in range(x.shape[0]):
        v = min(max(x[j], lower[j]), upper[j])
        changed |= v != x[j]
        y[j] = v
    return changed


@njit(cache=True)
def scale_into(x: np.ndarray, lower: np.ndarray, upper: np.ndarray, y: np.ndarray) -> bool:
    """``handling.scale``: the largest α ∈ [0, 1] with α x in the box, then clipped
    (joints whose box excludes 0); whether anything changed."""
    alpha = 1.0
    for j in range(x.shape[0]):
        if x[j] > upper[j] and upper[j] >= 0.0:
            alpha = min(alpha, upper[j] / x[j])
        if x[j] < lower[j] and lower[j] <= 0.0:
            alpha = min(alpha, lower[j] / x[j])
    changed = False
    for j in range(x.shape[0]):
        v = min(max(alpha * x[j], lower[j]), upper[j])
        changed |= v != x[j]
        y[j] = v
    return changed or alpha != 1.0


@njit(cache=True)
def inside(x: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> bool:
    """Whether ``l ≤ x ≤ u`` everywhere (a NaN never is)."""
    for j in range(x.shape[0]):  # noqa: SIM110 - a loop compiles to no generator
        if not (lower[j] <= x[j] <= upper[j]):
            return False
    return True


@njit(cache=True)
def box_qp(
    A: np.ndarray, b: np.ndarray, diag: np.ndarray, lower: np.ndarray, upper: np.ndarray,
    x: np.ndarray, y: np.ndarray, work: np.ndarray,
) -> int:  # fmt: skip
    """The box QP's minimiser into ``y`` from the unconstrained one ``x``, by the
    block-pivoting steps of ``closed_form.solve_clamped`` (at most :data:`BOX_QP_PASSES`
    sets); the number of the pass whose set the KKT conditions certify, 0 when none
    does. ``work``: at least ``2n² + 4n`` floats."""
    m, n = A.shape
    at = work.ctypes.data  # views by address: a view's reshape calls out to a helper
    H, K = shaped(at, (n, n)), at + 8 * n * n
    vectors = at + 16 * n * n
    c, side = view(vectors, n), view(vectors + 8 * n, n)
    r = view(vectors + 16 * n, n)
    free = int64_view(vectors + 24 * n, n)  # the free joints' indices (no allocation)
    normal_matrix(A, diag, H)
    for j in range(n):
        s = 0.0
        for i in range(m):
            s += b[i] * A[i, j]
        c[j] = -s
        side[j] = -1.0 if x[j] < lower[j] else (1.0 if x[j] > upper[j] else 0.0)
    fewest, tries = n + 1, BLOCK_TRIES
    for passes in range(1, BOX_QP_PASSES + 1):
        # y_C at the held bounds; H_FF y_F = −c_F − H_FC y_C on the free joints only.
        nf = 0
        for j in range(n):
            y[j] = lower[j] if side[j] < 0.0 else (upper[j] if side[j] > 0.0 else 0.0)
            if side[j] == 0.0:
                free[nf] = j
                nf += 1
        KF = shaped(K, (nf, nf))
        for a in range(nf):
            i = free[a]
            t = -c[i]
            for j in range(n):
                if side[j] != 0.0:
                    t -= H[i, j] * y[j]
            r[a] = t
            for e in range(nf):
                KF[a, e] = H[i, free[e]]
        if not cholesky_solve(KF, view(r.ctypes.data, nf)):
            return 0
        for a in range(nf):
            y[free[a]] = r[a]
        tol = _gradient(H, c, y, r)  # r = g = Hy + c from here on
        if tol < 0.0:
            return 0
        count, last = 0, -1
        for j in range(n):
            if _violated(side[j], y[j], r[j], lower[j], upper[j], tol):
                count, last = count + 1, j
        if count == 0:
            return passes
        newton = count < fewest
        if newton:
            fewest, tries = count, BLOCK_TRIES
        elif tries > 0:
            tries -= 1
        else:  # no progress: exchange only the last violating joint (Murty's rule)
            side[last] = _exchanged(side[last], y[last], r[last], H[last, last],
                                    lower[last], upper[last], False)  # fmt: skip
            continue
        for j in range(n):
            if _violated(side[j], y[j], r[j], lower[j], upper[j], tol):
                side[j] = _exchanged(side[j], y[j], r[j], H[j, j], lower[j], upper[j], newton)
    return 0


@njit(cache=True)
def _gradient(H: np.ndarray, c: np.ndarray, y: np.ndarray, g: np.ndarray) -> float:
    """``g = Hy + c`` into ``g``; the multipliers' tolerance ``CLAMPED_TOL ·
    max(‖Hy‖∞, ‖c‖∞)``, or -1 when ``g`` is not finite."""
    n = c.shape[0]
    big = 1e-300
    for i in range(n):
        hy = 0.0
        for j in range(n):
            hy += H[i, j] * y[j]
        big = max(big, abs(hy), abs(c[i]))
        g[i] = hy + c[i]
        if not math.isfinite(g[i]):
            return -1.0
    return CLAMPED_TOL * big


@njit(cache=True)
def _violated(side: float, y: float, g: float, lower: float, upper: float, tol: float) -> bool:
    """Whether a joint breaks the KKT conditions: free outside its box, or held with a
    multiplier ``−side·g`` of the wrong sign (beyond ``tol``)."""
    if side == 0.0:
        return not (lower <= y <= upper)
    return side * g > tol


@njit(cache=True)
def _exchanged(
    side: float, y: float, g: float, h: float, lower: float, upper: float, newton: bool
) -> float:  # fmt: skip
    """A violating joint's next side (``closed_form.solve_clamped``): a free one held at
    the bound it passed; a held one freed, or with ``newton`` held at the other bound
    when its own Newton step ``y − g/h`` passes that."""
    if side == 0.0:
        return -1.0 if y < lower else 1.0
    if newton:
        t = y - g / h
        if t > upper:
            return 1.0
        if t < lower:
            return -1.0
    return 0.0


@njit(cache=True)
def kkt_residual(
    A: np.ndarray, b: np.ndarray, diag: np.ndarray, lower: np.ndarray, upper: np.ndarray,
    x: np.ndarray, work: np.ndarray,
) -> float:  # fmt: skip
    """``qpik.optimality.kkt_residual`` of a box-only problem: the projected-gradient
    step ``‖x − clip(x − (Hx + c))‖∞`` relative to ``max(‖Hx‖∞, ‖c‖∞)``. ``work``: at
    least ``m`` floats (no allocation: threads share the allocator's counters)."""
    m, n = A.shape
    Ax = view(work.ctypes.data, m)
    for i in range(m):
        s = 0.0
        for j in range(n):
            s += A[i, j] * x[j]
        Ax[i] = s
    r, scale = 0.0, SCALE_FLOOR
    big_h, big_c = 0.0, 0.0
    for j in range(n):
        hx, c = diag[j] * x[j], 0.0
        for i in range(m):
            hx += Ax[i] * A[i, j]
            c -= b[i] * A[i, j]
        step = min(max(x[j] - (hx + c), lower[j]), upper[j])
        r = max(r, abs(x[j] - step))
        big_h, big_c = max(big_h, abs(hx)), max(big_c, abs(c))
    scale = max(big_h, big_c, SCALE_FLOOR)
    residual = r / scale
    return residual if math.isfinite(residual) else np.inf

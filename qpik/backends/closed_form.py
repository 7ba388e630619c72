r"""Closed-form solution of the unconstrained problem (no bounds).

.. math::

    \dot q^\star = \arg\min \tfrac12\|A\dot q - b\|^2 + \tfrac12 \dot q^T D \dot q

- :math:`D = \lambda^2 I` with the SVD :math:`A = U \Sigma V^T`:
  :math:`\dot q^\star = V\,\mathrm{diag}\!\big(\sigma_i/(\sigma_i^2+\lambda^2)\big)\,U^T b`.
  For λ = 0 this is the minimum-norm least-squares solution :math:`A^+ b` (singular
  values below ``max(m, n)·eps·σ_max`` are dropped, as in ``numpy.linalg.pinv``, and
  below 1.5e-154 whatever σ_max); for
  λ > 0 it equals :math:`A^T(AA^T + \lambda^2 I)^{-1} b` (damped least squares).
- :math:`D = \lambda^2 I`, λ > 0, without an SVD at hand: the same DLS solution from
  the smaller of the two normal systems, :math:`A^T(AA^T+\lambda^2 I)^{-1}b` or
  :math:`(A^TA+\lambda^2 I)^{-1}A^Tb`, formed by BLAS ``dsyrk`` and solved by Cholesky
  (LAPACK ``dposv``). For λ² ≤ 1e-10, λ = 0 included, only when the normal system is
  well conditioned (:func:`dls_tiny`); near a singularity, the SVD.
- general diagonal :math:`D \ge 0`: minimum-norm solution of
  :math:`\min \|[A; D^{1/2}]\dot q - [b; 0]\|`.
- with equality rows :math:`E \dot q = f` (constraint tasks): the KKT system
  :math:`\begin{bmatrix} H & E^T \\ E & 0 \end{bmatrix}
  \begin{bmatrix} \dot q \\ \nu \end{bmatrix} = \begin{bmatrix} -c \\ f
  \end{bmatrix}` (:func:`solve_with_equalities`).
- with the box, when its active set is the set of bounds the unconstrained minimiser
  leaves (:func:`solve_clamped`): those joints held at their bounds, the others from the
  normal equations restricted to them, and the answer certified by the KKT conditions.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from scipy.linalg.blas import dsyrk as _dsyrk
from scipy.linalg.lapack import dpocon as _dpocon
from scipy.linalg.lapack import dposv as _dposv

from ..problem import Problem
from .base import Backend, BackendResult, ResultStatus

_RTOL = np.finfo(float).eps
_ABS_FLOOR = float(np.sqrt(np.finfo(float).tiny))  # ~1.5e-154


def svd(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Thin SVD ``U, s, Vt`` of ``A``."""
    return np.linalg.svd(A, full_matrices=False)


def dls_from_svd(
    U: np.ndarray, s: np.ndarray, Vt: np.ndarray, b: np.ndarray, lam2: float
) -> np.ndarray:
    """:math:`V\\,\\mathrm{diag}(\\sigma/(\\sigma^2+\\lambda^2))\\,U^T b` (pinv for λ=0)."""
    if lam2 > 0.0:
        gain = s / (s * s + lam2)
    else:
        # numpy.linalg.pinv's relative cutoff, and an absolute floor so that a matrix of
        # subnormal numbers gives a finite (zero) answer instead of inf.
        cutoff = (max(U.shape[0], Vt.shape[1]) * _RTOL * s[0]) if s.size else 0.0
        cutoff = max(cutoff, _ABS_FLOOR)
        gain = np.zeros_like(s)
        keep = s > cutoff
        gain[keep] = 1.0 / s[keep]
    return Vt.T @ (gain * (U.T @ b))


def dls(A: np.ndarray, b: np.ndarray, lam2: float) -> np.ndarray:
    """The DLS answer (λ² > 0) from the smaller of the two normal systems."""
    m, n = A.shape
    return dls_normal(A, b, lam2) if m <= n else dls_tall(A, b, lam2)


def dls_normal(A: np.ndarray, b: np.ndarray, lam2: float) -> np.ndarray:
    r""":math:`A^T (A A^T + \lambda^2 I)^{-1} b` (λ² > 0): DLS from the rows × rows system."""
    return np.dot(_spd_solve(_gram(A, lam2, 0), b), A)


def dls_tall(A: np.ndarray, b: np.ndarray, lam2: float) -> np.ndarray:
    r""":math:`(A^T A + \lambda^2 I)^{-1} A^T b` (λ² > 0): the same DLS answer from the
    nv × nv system, the smaller one when rows > nv."""
    return _spd_solve(_gram(A, lam2, 1), np.dot(b, A))


def _gram(A: np.ndarray, lam2: float, tall: int) -> np.ndarray:
    r""":math:`AA^T + \lambda^2 I` (``tall`` 0) or :math:`A^TA + \lambda^2 I` (1), upper
    triangle, by BLAS ``dsyrk`` (alpha, a, beta, c, trans: positional, which f2py parses
    faster than keywords)."""
    return _dsyrk(1.0, A, 1.0, _scaled_identity(A.shape[tall], lam2), tall)


TINY_DAMPING = 1e-10
"""λ² at or below which the normal system alone is not trusted (:func:`dls_tiny`)."""
TINY_DIAGONAL = 1e-10
"""The least entry of a general diagonal D for which the nv × nv normal equations are
trusted (:func:`solve_unconstrained`); below it, the SVD."""
TINY_RCOND = 1e-6
"""Smallest estimated reciprocal condition number of the normal system whose Cholesky
answer :func:`dls_tiny` keeps: its relative error is then ≲ n·ε/rcond ≈ 1e-9."""


def dls_tiny(A: np.ndarray, b: np.ndarray, lam2: float) -> np.ndarray | None:
    r"""The DLS answer for :math:`0 \le \lambda^2 \le` :data:`TINY_DAMPING` (the
    pseudoinverse at 0) from the smaller normal system by Cholesky — when that system
    is well conditioned; else None (then the SVD, which near a singularity is the
    accurate way).

    The normal system :math:`G = AA^T + \lambda^2 I` (or :math:`A^TA + \lambda^2 I`)
    squares the condition number of :math:`A`, and a tiny λ no longer bounds it, so the
    answer is kept only when LAPACK's estimate (``dpocon``, from the Cholesky factor)
    says :math:`\mathrm{rcond}(G) \ge` :data:`TINY_RCOND` — :math:`\sigma_{\min}(A) /
    \sigma_{\max}(A) \gtrsim 10^{-3}`. Then no singular value is anywhere near
    ``numpy.linalg.pinv``'s cutoff (:math:`\sim 10^{-15}\sigma_{\max}`), so at λ = 0 the
    answer is :math:`A^+ b` as the SVD path gives it. ``‖G‖₁`` is bounded by
    :math:`n \max_i G_{ii}` (G is positive semidefinite), which can only lower the
    estimate: the test errs towards the SVD.
    """
    tall = int(A.shape[0] > A.shape[1])
    G = _gram(A, lam2, tall)
    r = np.dot(b, A) if tall else b
    anorm = len(G) * max(G.diagonal().tolist())
    if not anorm > 0.0:  # A = 0 (or NaN): the SVD path says what that gives
        return None
    factor, x, info = _dposv(G, r)
    if info != 0:
        return None
    rcond, info = _dpocon(factor, anorm)
    if info != 0 or not rcond >= TINY_RCOND:
        return None
    return x if tall else np.dot(x, A)


@functools.lru_cache(maxsize=16)
def _scaled_identity(n: int, lam2: float) -> np.ndarray:
    """λ² I (read-only; BLAS ``dsyrk`` copies it): cached, as λ is mostly constant."""
    out = lam2 * np.eye(n)
    out.setflags(write=False)
    return out


class ClosedFormBackend(Backend):
    """The unconstrained minimiser in closed form; the box is left to ``limit_mode``."""

    name = "closed_form"
    exact = True
    handles_bounds = False

    def solve(self, problem: Problem, x0: np.ndarray | None = None) -> BackendResult:
        return BackendResult(solve_unconstrained(problem), ResultStatus.OPTIMAL, True)


def solve_unconstrained(problem: Problem) -> np.ndarray:
    """The unconstrained minimiser (see module docstring); the box is ignored.

    Reuses ``problem.svd`` when the tick computed it, and reads ``D = λ² I`` from the
    problem's layout when it has one (no diagonal tasks).
    """
    A, b, d = problem.A, problem.b, problem.diag
    m, n = A.shape
    factors = problem.svd
    layout = problem.layout
    if layout is not None and layout.uniform_diagonal:
        lam2, uniform = problem.damping * problem.damping, True
    else:
        lam2 = float(d[0]) if n else 0.0
        uniform = bool(np.all(d == lam2))
    if uniform:
        if m == 0:
            return np.zeros(n)
        if factors is None and lam2 <= TINY_DAMPING:
            x = dls_tiny(A, b, lam2)
            if x is not None:
                return x
        if factors is not None or lam2 <= TINY_DAMPING:
            U, s, Vt = factors if factors is not None else svd(A)
            return dls_from_svd(U, s, Vt, b, lam2)
        return dls(A, b, lam2)
    if np.all(d > TINY_DIAGONAL):
        return solve_normal(problem)
    aug = np.vstack([A, np.diag(np.sqrt(d))])
    rhs = np.concatenate([b, np.zeros(n)])
    U, s, Vt = svd(aug)
    return dls_from_svd(U, s, Vt, rhs, 0.0)


def solve_normal(problem: Problem) -> np.ndarray:
    """:math:`(A^T A + D)^{-1} A^T b` from the nv × nv normal equations, for D > 1e-10
    everywhere (positive definite); ``H`` is formed in the problem's own buffer
    (:meth:`Problem.hessian`), so nothing is allocated but the answer."""
    return _spd_solve(problem.hessian(), np.dot(problem.b, problem.A))


CLAMPED_TOL = 1e-12
"""Relative tolerance of :func:`solve_clamped`'s multiplier signs (rounding only)."""
CLAMPED_PASSES = 4
"""Active sets :func:`solve_clamped` tries before it leaves the problem to a backend."""
BLOCK_TRIES = 1
"""Passes without fewer violating joints than the best pass so far on which
:func:`solve_clamped` still exchanges them all; on the next such pass it exchanges one
(Murty's rule)."""


def solve_clamped(problem: Problem, x: np.ndarray) -> np.ndarray | None:
    r"""The box QP's minimiser by a few steps of block principal pivoting from the
    bounds that the unconstrained minimiser ``x`` leaves, or None (then ask a QP
    backend). No rows; D > 1e-10.

    With the joints :math:`C` held at a bound (:math:`y_C`) and :math:`F` the rest,
    :math:`H_{FF} y_F = -c_F - H_{FC} y_C`. :math:`y` is the optimum exactly when the
    KKT conditions hold, which are checked: :math:`l_F \le y_F \le u_F`, and the gradient
    :math:`g = Hy + c` is :math:`\ge 0` on the joints held at a lower bound and
    :math:`\le 0` at an upper one (non-negative multipliers; :data:`CLAMPED_TOL`
    relative to :math:`\max(|c|, |Hy|)`). Else the next active set exchanges every
    joint that breaks them: a free joint outside the box is held at the bound it passed;
    a held joint with a negative multiplier is held at the other bound if its own Newton
    step :math:`y_i - g_i / H_{ii}` passes that bound, else freed. A pass with no fewer
    of them than the best one so far frees the held ones without the Newton step, and
    after :data:`BLOCK_TRIES` such passes the next one exchanges only the last joint that
    breaks them (Murty's rule, which cannot cycle): at most :data:`CLAMPED_PASSES` sets.
    Exchanging them all at once, and sending a joint straight across its box, is why a
    few passes suffice when a far target drives most joints to their speed limits.
    """
    # A handful of joints: index lists and floats cost less than numpy's masks.
    xs, los, his = x.tolist(), problem.lower.tolist(), problem.upper.tolist()
    sides = {i: -1 for i, v in enumerate(xs) if v < los[i]}
    sides.update({i: 1 for i, v in enumerate(xs) if v > his[i]})
    H, c = problem.hessian(), problem.gradient()
    fewest, tries = len(xs) + 1, BLOCK_TRIES
    for _ in range(CLAMPED_PASSES):
        y = _on_active_set(H, c, problem.lower, problem.upper, sides)
        ys = y.tolist()
        Hy = H @ y
        g = (Hy + c).tolist()
        if not math.isfinite(sum(g)):
            return None
        tol = CLAMPED_TOL * max(max(map(abs, Hy.tolist())), max(map(abs, c.tolist())), 1e-300)
        violated = [
            i for i, v in enumerate(ys)
            if (sides[i] * g[i] > tol if i in sides else not los[i] <= v <= his[i])
        ]  # fmt: skip
        if not violated:
            return y
        newton = len(violated) < fewest
        if newton:
            fewest, tries = len(violated), BLOCK_TRIES
        elif tries > 0:
            tries -= 1
        else:
            violated = violated[-1:]  # no progress: one exchange (Murty's rule)
        for i in violated:
            if i not in sides:
                sides[i] = -1 if ys[i] < los[i] else 1
                continue
            t = ys[i] - g[i] / float(H[i, i])  # its own Newton step
            if newton and t > his[i]:
                sides[i] = 1
            elif newton and t < los[i]:
                sides[i] = -1
            else:
                del sides[i]  # its multiplier -side·g is negative: let it go
    return None


def _on_active_set(
    H: np.ndarray, c: np.ndarray, lower: np.ndarray, upper: np.ndarray, sides: dict[int, int]
) -> np.ndarray:
    """The minimiser with joint ``i`` held at its lower (``sides[i] = -1``) or upper
    (``+1``) bound and the others free (the normal equations restricted to them)."""
    n = len(c)
    held = list(sides)
    free = [i for i in range(n) if i not in sides]
    y = np.empty(n)
    y[held] = [lower[i] if s < 0 else upper[i] for i, s in sides.items()]
    if free:
        rows = H.take(free, axis=0)
        r = rows.take(held, axis=1) @ y[held]
        r += c.take(free)
        np.negative(r, out=r)
        y[free] = _spd_solve(rows.take(free, axis=1), r)
    return y


def solve_with_equalities(problem: Problem) -> np.ndarray | None:
    """The minimiser subject to ``E q̇ = f`` alone (box and ``G`` rows ignored), from the
    KKT system (module docstring); None when that system is singular or its answer
    misses the equalities by more than 1e-9 (dependent rows, or H singular on the null
    space of E): then only a QP backend can say."""
    E, f = problem.E, problem.f
    n, p = problem.nv, len(f)
    K = np.zeros((n + p, n + p))
    K[:n, :n] = problem.hessian()
    K[:n, n:] = E.T
    K[n:, :n] = E
    rhs = np.concatenate([-problem.gradient(), f])
    try:
        x = np.linalg.solve(K, rhs)[:n]
    except np.linalg.LinAlgError:
        return None
    miss = np.abs(E @ x - f)
    if not (np.isfinite(x).all() and np.all(miss <= 1e-9 * (1.0 + np.abs(f)))):
        return None
    return x


def _spd_solve(G: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Solve ``G x = r`` for symmetric positive definite G given by its upper triangle
    (LAPACK ``dposv``, Cholesky; the strict lower triangle is not read).

    G = AAᵀ + λ²I (or AᵀA + D) with λ² > 1e-10 is positive definite; ``dposv`` is one
    thin call, several times cheaper than ``numpy.linalg.solve`` on these sizes.
    """
    _, x, info = _dposv(G, r)
    if info != 0:  # not positive definite after all (rounding): fall back to LU
        upper = np.triu(G)
        return np.linalg.solve(upper + np.triu(upper, 1).T, r)
    return x

r"""The box QP of many members at once, by a few certified steps of block principal
pivoting (the batched form of :func:`qpik.backends.closed_form.solve_clamped`).

For each member, :math:`\min \tfrac12 x^T H x - g^T x` s.t. :math:`l \le x \le u`
(:math:`H = A^T A + D` positive definite, :math:`g = A^T b`). Starting from the bounds the
unconstrained minimiser leaves, each pass solves every member's system with its held
joints fixed at their bounds — one batched solve over members of the same shape: the
held rows and columns of :math:`H` replaced by the identity, their right-hand side by
the bound — and keeps the answers that meet the KKT conditions: free joints inside the
box, and the gradient :math:`Hx - g` :math:`\ge 0` at a lower bound, :math:`\le 0` at an
upper one (:data:`~qpik.backends.closed_form.CLAMPED_TOL` relative to
:math:`\max(|Hx|, |g|)`). The others change their sets by the reference's rule — every
joint that breaks these conditions exchanged (a free joint held at the bound it passed,
a held one freed or, on a pass with fewer of them than the best pass so far, held at
the other bound its own Newton step passes), or only the last one after
:data:`~qpik.backends.closed_form.BLOCK_TRIES` passes without progress — for at most
:data:`~qpik.backends.closed_form.CLAMPED_PASSES` passes; what is left goes to the
caller (a checked QP backend, member by member).
"""

from __future__ import annotations

import numpy as np

from ..backends.closed_form import BLOCK_TRIES, CLAMPED_PASSES, CLAMPED_TOL


def solve_box_batch(
    H: np.ndarray, g: np.ndarray, lower: np.ndarray, upper: np.ndarray, x: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``(y, solved)``: the minimisers (n × nv) of the members ``solved`` (n,), from the
    unconstrained minimisers ``x``; the other rows of ``y`` are ``x``."""
    n, nv = x.shape
    y, solved = x.copy(), np.zeros(n, dtype=bool)
    lo_held, hi_held = x < lower, x > upper
    fewest, tries = np.full(n, nv + 1), np.full(n, BLOCK_TRIES)
    todo = np.arange(n)
    for _ in range(CLAMPED_PASSES):
        if not len(todo):
            break
        lo_h, hi_h = lo_held[todo], hi_held[todo]
        z = _on_active_sets(H[todo], g[todo], lower[todo], upper[todo], lo_h, hi_h)
        left_lo = ~(lo_h | hi_h) & (z < lower[todo])
        left_hi = ~(lo_h | hi_h) & (z > upper[todo])
        Hz = np.einsum("nij,nj->ni", H[todo], z)
        grad = Hz - g[todo]
        tol = CLAMPED_TOL * np.maximum(np.abs(Hz).max(axis=1), np.abs(g[todo]).max(axis=1))
        wrong = np.where(lo_h, -grad, np.where(hi_h, grad, -np.inf))  # > tol: wrong sign
        violated = left_lo | left_hi | (wrong > tol[:, None])
        count = violated.sum(axis=1)
        finite = np.isfinite(z).all(axis=1) & np.isfinite(grad).all(axis=1)
        good = finite & (count == 0)
        y[todo[good]], solved[todo[good]] = z[good], True
        # The next sets: every violating joint exchanged, or after BLOCK_TRIES passes
        # without progress only the last one (Murty's rule).
        progress = count < fewest[todo]
        one = ~progress & (tries[todo] == 0)
        fewest[todo] = np.where(progress, count, fewest[todo])
        tries[todo] = np.where(progress, BLOCK_TRIES, np.maximum(tries[todo] - 1, 0))
        last = nv - 1 - np.argmax(violated[:, ::-1], axis=1)
        violated[one] = np.arange(nv) == last[one, None]
        held = lo_h | hi_h
        with np.errstate(invalid="ignore", divide="ignore"):  # rows not exchanged
            step = z - grad / np.diagonal(H[todo], axis1=1, axis2=2)  # held: own Newton step
        across = held & progress[:, None]
        lo_held[todo] = np.where(violated, left_lo | (across & (step < lower[todo])), lo_h)
        hi_held[todo] = np.where(violated, left_hi | (across & (step > upper[todo])), hi_h)
        todo = todo[finite & ~good]
    return y, solved


def _on_active_sets(
    H: np.ndarray, g: np.ndarray, lower: np.ndarray, upper: np.ndarray, lo_h: np.ndarray,
    hi_h: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """Each member's minimiser with its joints ``lo_h`` / ``hi_h`` held at their lower /
    upper bounds: one batched solve, the held rows and columns of ``H`` replaced by the
    identity and their right-hand side by the bound."""
    held = lo_h | hi_h
    t = np.where(lo_h, lower, np.where(hi_h, upper, 0.0))
    rhs = np.where(held, t, g - np.einsum("nij,nj->ni", H, t))
    K = np.where(held[:, :, None] | held[:, None, :], 0.0, H)
    diag = np.arange(H.shape[1])
    K[:, diag, diag] = np.where(held, 1.0, K[:, diag, diag])
    z = np.linalg.solve(K, rhs[:, :, None])[:, :, 0]
    return np.where(held, t, z)

r"""The box QP of many members at once, by a few certified steps of a primal active-set
method (the batched form of :func:`qpik.backends.closed_form.solve_clamped`).

For each member, :math:`\min \tfrac12 x^T H x - g^T x` s.t. :math:`l \le x \le u`
(:math:`H = A^T A + D` positive definite, :math:`g = A^T b`). Starting from the bounds the
unconstrained minimiser leaves, each pass solves every member's system with its held
joints fixed at their bounds — one batched solve over members of the same shape: the
held rows and columns of :math:`H` replaced by the identity, their right-hand side by
the bound — and keeps the answers that meet the KKT conditions: free joints inside the
box, and the gradient :math:`Hx - g` :math:`\ge 0` at a lower bound, :math:`\le 0` at an
upper one (:data:`~qpik.backends.closed_form.CLAMPED_TOL` relative to
:math:`\max(|Hx|, |g|)`). The others change their sets — free joints that left the box
held, or else the held joint whose multiplier has the wrong sign (most) freed — for at
most :data:`~qpik.backends.closed_form.CLAMPED_PASSES` passes; what is left goes to the
caller (a checked QP backend, member by member).
"""

from __future__ import annotations

import numpy as np

from ..backends.closed_form import CLAMPED_PASSES, CLAMPED_TOL


def solve_box_batch(
    H: np.ndarray, g: np.ndarray, lower: np.ndarray, upper: np.ndarray, x: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``(y, solved)``: the minimisers (n × nv) of the members ``solved`` (n,), from the
    unconstrained minimisers ``x``; the other rows of ``y`` are ``x``."""
    n, nv = x.shape
    y, solved = x.copy(), np.zeros(n, dtype=bool)
    lo_held, hi_held = x < lower, x > upper
    todo = np.arange(n)
    diag = np.arange(nv)
    for _ in range(CLAMPED_PASSES):
        if not len(todo):
            break
        lo_h, hi_h = lo_held[todo], hi_held[todo]
        held = lo_h | hi_h
        t = np.where(lo_h, lower[todo], upper[todo]) * held
        Ht = H[todo]
        rhs = np.where(held, t, g[todo] - np.einsum("nij,nj->ni", Ht, t))
        K = np.where(held[:, :, None] | held[:, None, :], 0.0, Ht)
        K[:, diag, diag] = np.where(held, 1.0, K[:, diag, diag])
        z = np.linalg.solve(K, rhs[:, :, None])[:, :, 0]
        z = np.where(held, t, z)
        left_lo = ~held & (z < lower[todo])
        left_hi = ~held & (z > upper[todo])
        Hz = np.einsum("nij,nj->ni", Ht, z)
        grad = Hz - g[todo]
        tol = CLAMPED_TOL * np.maximum(np.abs(Hz).max(axis=1), np.abs(g[todo]).max(axis=1))
        wrong = np.where(lo_h, -grad, np.where(hi_h, grad, -np.inf))  # > tol: wrong sign
        left = left_lo | left_hi
        good = ~left.any(axis=1) & ~(wrong > tol[:, None]).any(axis=1)
        good &= np.isfinite(z).all(axis=1)
        y[todo[good]], solved[todo[good]] = z[good], True
        # The next sets: violators held; else the worst wrong multiplier freed.
        lo_held[todo] |= left_lo
        hi_held[todo] |= left_hi
        free_one = ~good & ~left.any(axis=1)
        k = np.argmax(wrong, axis=1)
        rows = todo[free_one]
        lo_held[rows, k[free_one]] = False
        hi_held[rows, k[free_one]] = False
        todo = todo[~good]
    return y, solved

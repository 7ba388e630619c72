"""The closed form and the scale mode over N members at once, and the frame tasks'
rows laid side by side: the arithmetic of a lockstep tick between the rows and the box
QP (:class:`~qpik.batch.BatchSolver`)."""

from __future__ import annotations

import numpy as np

__all__ = ["dls_by_svd", "scale_members", "side_by_side"]


def side_by_side(rows: list[np.ndarray], n: int, nv: int) -> np.ndarray:
    """The frame tasks' rows (N × k_i × nv each) as one N × Σk × nv array — the one
    task's own array when there is one (no copy)."""
    if len(rows) == 1:
        return rows[0]
    return np.concatenate(rows, axis=1) if rows else np.zeros((n, 0, nv))


def dls_by_svd(A: np.ndarray, b: np.ndarray, lam2: float) -> np.ndarray:
    r""":math:`V\,\mathrm{diag}(\sigma/(\sigma^2+\lambda^2))\,U^T b` of every member
    (λ² > 0): the closed form's answer where the normal system is ill conditioned."""
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    gain = s / (s * s + lam2)
    return np.einsum("nji,nj->ni", Vt, gain * np.einsum("nki,nk->ni", U, b))


def scale_members(x: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """:func:`~qpik.limits.handling.scale` on every member: the largest α ∈ [0, 1] with
    α x inside the box where the box holds 0, then clipped."""
    with np.errstate(divide="ignore", invalid="ignore"):
        over = (x > upper) & (upper >= 0)
        under = (x < lower) & (lower <= 0)
        r = np.where(over, upper / x, np.where(under, lower / x, np.inf))
    alpha = np.minimum(1.0, r.min(axis=1))
    return np.minimum(np.maximum(alpha[:, None] * x, lower), upper)

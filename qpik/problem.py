r"""The one problem of a tick, assembled from tasks, damping and limits.

.. math::

    \min_{\dot q}\; \tfrac12 \|A \dot q - b\|^2 + \tfrac12 \dot q^T D \dot q
    \quad \text{s.t.} \quad l \le \dot q \le u

with :math:`A = [W_1 J_1; W_2 J_2; \dots]`, :math:`b = [W_1 v_1^*; \dots]` stacked from
the tasks, :math:`D = \lambda^2 I + \sum` (damping tasks) and the box from the limits.
As a QP: :math:`H = A^T A + D`, :math:`c = -A^T b`.
"""

from __future__ import annotations

import numpy as np


class Problem:
    """Arrays of one tick's problem (reused between ticks by the solver).

    Attributes:
        A: Stacked weighted task Jacobian, ``(m, nv)``.
        b: Stacked weighted desired task velocities, ``(m,)``.
        diag: Diagonal regularisation D, ``(nv,)`` (λ² plus damping tasks).
        lower: Lower velocity bounds, ``(nv,)`` (rad/s; ``-inf`` = none).
        upper: Upper velocity bounds, ``(nv,)``.
    """

    def __init__(self, m: int, nv: int):
        self.A = np.zeros((m, nv))
        self.b = np.zeros(m)
        self.diag = np.zeros(nv)
        self.lower = np.full(nv, -np.inf)
        self.upper = np.full(nv, np.inf)
        self._H = np.empty((nv, nv))
        self._H_diag = self._H.reshape(-1)[:: nv + 1]  # a view on H's diagonal
        self._c = np.empty(nv)

    @property
    def nv(self) -> int:
        return self.A.shape[1]

    def hessian(self) -> np.ndarray:
        """:math:`H = A^T A + D` (a view on an internal buffer)."""
        np.matmul(self.A.T, self.A, out=self._H)
        self._H_diag += self.diag
        return self._H

    def gradient(self) -> np.ndarray:
        """:math:`c = -A^T b` (a view on an internal buffer)."""
        np.matmul(self.b, self.A, out=self._c)
        np.negative(self._c, out=self._c)
        return self._c

    def objective(self, qdot: np.ndarray) -> float:
        """:math:`\\tfrac12\\|A\\dot q - b\\|^2 + \\tfrac12 \\dot q^T D \\dot q`."""
        r = self.A @ qdot - self.b
        return 0.5 * float(r @ r + qdot @ (self.diag * qdot))

    def copy(self) -> Problem:
        """An independent copy (for error reports)."""
        p = Problem(*self.A.shape)
        for name in ("A", "b", "diag", "lower", "upper"):
            getattr(p, name)[...] = getattr(self, name)
        return p

    def __repr__(self) -> str:
        return f"Problem(m={self.A.shape[0]}, nv={self.nv})"

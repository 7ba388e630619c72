"""OSQP (ADMM) through its own persistent ``osqp.OSQP`` object."""

from __future__ import annotations

from typing import Any

import numpy as np
import osqp
from scipy import sparse

from ..exceptions import InvalidValueError, UnknownNameError
from ..problem import Problem
from .base import Backend, BackendResult, ResultStatus, failed, finite_box

DEFAULTS: dict[str, Any] = {
    # Tight tolerances without polishing: on qpik's problems this is both faster and
    # closer to the exact solvers than 1e-7 with polishing (measured on the benchmark's
    # QPs: 31 µs and 1e-8 rad from daqp, against 73 µs and 5e-7 rad), and polishing
    # prints to stdout whenever no bound is active.
    "eps_abs": 1e-9,
    "eps_rel": 1e-9,
    "polishing": False,
    "max_iter": 4000,
    "verbose": False,
    "warm_starting": True,
    # qpik problems are small and well conditioned; without scaling OSQP meets its
    # tolerances on the unscaled problem (with scaling, an unconstrained optimum was
    # off by ~1e-5).
    "scaling": 0,
}


# Names ``OSQP.setup``/``update_settings`` translate into OSQPSettings fields.
_TRANSLATED = ("solver_type", "cg_preconditioner")


def setting_names() -> list[str]:
    """Every setting ``osqp.OSQP().setup(..., **settings)`` accepts (osqp 1.x), read
    from osqp's own ``OSQPSettings`` type, sorted."""
    fields = osqp.OSQP().ext.OSQPSettings()
    names = {k for k in dir(fields) if not k.startswith("_") and not callable(getattr(fields, k))}
    return sorted(names | set(_TRANSLATED))


def check_settings(settings: dict[str, Any], kind: str = "osqp setting") -> None:
    """Raise unless ``settings`` can set up OSQP: names first, then values (a
    one-variable dry run, where OSQP checks each value).

    Raises:
        UnknownNameError: an unknown name; lists :func:`setting_names`.
        InvalidValueError: a value OSQP rejects.
    """
    valid = setting_names()
    for key in settings:
        if key not in valid:
            raise UnknownNameError(kind, key, valid)
    try:
        eye = sparse.identity(1, format="csc")
        osqp.OSQP().setup(P=eye, q=np.zeros(1), A=eye, l=-np.ones(1), u=np.ones(1), **settings)
    except Exception as exc:  # ValueError, TypeError, AssertionError, OSQPException
        raise InvalidValueError(
            f"osqp rejects settings {settings} (OSQP validates values at setup and prints "
            f"why): {type(exc).__name__}: {exc}"
        ) from None


class OsqpBackend(Backend):
    """Persistent OSQP workspace with a dense upper-triangular P and A = I (bounds).

    Only the numeric values change between ticks (``update(Px=..., q=..., l=...,
    u=...)``) and the last primal/dual solution warm-starts the next solve.
    Tolerances default to 1e-9 (see ``DEFAULTS``), so that answers agree with the exact
    solvers to ~1e-8; the Solver then projects onto the box.
    """

    name = "osqp"
    exact = False

    def __init__(self, **settings: Any):
        super().__init__(**{**DEFAULTS, **settings})
        check_settings(self.settings)
        self._solver: osqp.OSQP | None = None
        self._n = -1

    def reset(self) -> None:
        self._solver = None

    def _setup(self, H: np.ndarray, c: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
        n = H.shape[0]
        # Upper triangle, column by column: (row j, col i) for j <= i.
        cols, rows = np.tril_indices(n)
        self._rows, self._cols = rows, cols
        indptr = np.concatenate([[0], np.cumsum(np.arange(1, n + 1))])
        P = sparse.csc_matrix((H[rows, cols], rows, indptr), shape=(n, n))
        A = sparse.identity(n, format="csc")
        self._solver = osqp.OSQP()
        self._solver.setup(P=P, q=c, A=A, l=lo, u=hi, **self.settings)
        self._n = n

    def solve(self, problem: Problem, x0: np.ndarray) -> BackendResult:
        H, c = problem.hessian(), problem.gradient()
        if self._n != problem.nv:
            self._lo, self._hi = np.empty(problem.nv), np.empty(problem.nv)
        lo, hi = finite_box(problem, self._lo, self._hi)
        try:
            if self._solver is None or self._n != problem.nv:
                self._setup(H, c, lo, hi)
            else:
                self._solver.update(Px=H[self._rows, self._cols], q=c, l=lo, u=hi)
            res = self._solver.solve(raise_error=False)
        except Exception as exc:  # solver errors are wrapped, never leaked
            self._solver = None
            return failed(f"osqp raised {type(exc).__name__}: {exc}", False)
        status = int(res.info.status_val)
        if res.x is None:
            self._solver = None
            return failed(f"osqp status {res.info.status}", False)
        x = np.array(res.x)  # a copy: OSQP keeps its own for the warm start
        if status == 1:
            return BackendResult(x, ResultStatus.OPTIMAL, False)
        if status == 2 or (status == 7 and max(res.info.prim_res, res.info.dual_res) < 1e-5):
            return BackendResult(x, ResultStatus.INACCURATE, False, f"osqp {res.info.status}")
        # Iterations ran out before the residuals came near the tolerance.
        self._solver = None
        return failed(f"osqp status {res.info.status}", False)

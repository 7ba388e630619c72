"""Any solver known to qpsolvers, through its generic ``solve_qp`` (the fallback path)."""

from __future__ import annotations

from typing import Any

import numpy as np
import qpsolvers
from scipy import sparse

from ..problem import Problem
from .base import BIG, Backend, BackendFailure

APPROXIMATE = {"osqp", "proxqp", "clarabel", "scs", "ecos", "piqp", "hpipm", "qpalm", "highs"}


class QpsolversBackend(Backend):
    """``qpsolvers.solve_qp(H, c, lb=l, ub=u, solver=solver)``; errors are wrapped."""

    def __init__(self, solver: str, **settings: Any):
        super().__init__(**settings)
        self.solver = solver
        self.name = f"qpsolvers:{solver}"
        self.exact = solver not in APPROXIMATE

    def solve(self, problem: Problem, x0: np.ndarray) -> np.ndarray:
        lb = np.clip(problem.lower, -BIG, BIG)
        ub = np.clip(problem.upper, -BIG, BIG)
        H = problem.hessian().copy()
        if self.solver in qpsolvers.sparse_solvers and self.solver not in qpsolvers.dense_solvers:
            H = sparse.csc_matrix(H)  # what the solver takes (qpsolvers would warn)
        try:
            x = qpsolvers.solve_qp(
                H,
                problem.gradient().copy(),
                lb=lb,
                ub=ub,
                solver=self.solver,
                initvals=x0,
                **self.settings,
            )
        except Exception as exc:  # backend errors are wrapped, never leaked
            raise BackendFailure(f"{self.solver} raised {type(exc).__name__}: {exc}") from exc
        if x is None or not np.all(np.isfinite(x)):
            raise BackendFailure(f"{self.solver} found no solution")
        return x

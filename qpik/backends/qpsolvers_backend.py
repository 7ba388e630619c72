"""Any solver known to qpsolvers, through its generic ``solve_qp`` (the fallback path)."""

from __future__ import annotations

from typing import Any

import numpy as np
import qpsolvers
from scipy import sparse

from ..problem import Problem
from .base import BIG, Backend, BackendResult, ResultStatus, failed

APPROXIMATE = {"osqp", "proxqp", "clarabel", "scs", "ecos", "piqp", "hpipm", "qpalm", "highs"}


class QpsolversBackend(Backend):
    """``qpsolvers.solve_qp(H, c, lb=l, ub=u, solver=solver)``; errors are wrapped."""

    def __init__(self, solver: str, **settings: Any):
        super().__init__(**settings)
        self.solver = solver
        self.name = f"qpsolvers:{solver}"
        self.exact = solver not in APPROXIMATE

    def solve(self, problem: Problem, x0: np.ndarray) -> BackendResult:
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
            return failed(f"{self.solver} raised {type(exc).__name__}: {exc}", self.exact)
        if x is None:
            return failed(f"{self.solver} found no solution", self.exact)
        return BackendResult(x, ResultStatus.OPTIMAL, self.exact)

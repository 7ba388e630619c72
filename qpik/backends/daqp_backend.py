"""DAQP (dual active-set) through its own persistent ``daqp.Model``."""

from __future__ import annotations

from typing import Any

import daqp
import numpy as np

from ..exceptions import UnknownNameError
from ..problem import Problem
from .base import Backend, BackendFailure


class DaqpBackend(Backend):
    """Persistent DAQP workspace; bounds as simple bounds; warm start from the last
    active set (``update`` without ``sense`` keeps it). Exact (active set)."""

    name = "daqp"
    exact = True

    def __init__(self, **settings: Any):
        super().__init__(**settings)
        valid = daqp.Model().settings
        for key in settings:
            if key not in valid:
                raise UnknownNameError("daqp setting", key, valid)
        self._model: daqp.Model | None = None
        self._n = -1

    def reset(self) -> None:
        self._model = None

    def solve(self, problem: Problem, x0: np.ndarray) -> np.ndarray:
        H, f = problem.hessian(), problem.gradient()
        lo, hi = problem.lower, problem.upper  # DAQP takes ±inf as "no bound"
        n = problem.nv
        try:
            if self._model is None or self._n != n:
                self._model = daqp.Model()
                if self.settings:
                    self._model.settings = self.settings
                flag, _ = self._model.setup(H, f, np.zeros((0, n)), hi, lo)
                self._n = n
            else:
                flag = self._model.update(H=H, f=f, bupper=hi, blower=lo)
            if flag < 0:
                raise BackendFailure(f"daqp setup/update failed (exitflag {flag})")
            x, _, exitflag, _ = self._model.solve()
        except BackendFailure:
            self._model = None
            raise
        except Exception as exc:
            self._model = None
            raise BackendFailure(f"daqp raised {type(exc).__name__}: {exc}") from exc
        if exitflag <= 0 or not np.all(np.isfinite(x)):
            self._model = None
            raise BackendFailure(f"daqp exitflag {exitflag}")
        return x

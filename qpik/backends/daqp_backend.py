"""DAQP (dual active-set) through its own persistent ``daqp.Model``."""

from __future__ import annotations

from typing import Any

import daqp
import numpy as np

from ..exceptions import InvalidValueError, UnknownNameError
from ..problem import Problem
from .base import Backend, BackendResult, ResultStatus, failed

DEFAULTS: dict[str, Any] = {
    # DAQP lets an inactive bound be violated by up to primal_tol (default 1e-6): in the
    # soak an answer came back 1.6e-7 rad/s outside the box, which the 1e-9 check of an
    # exact backend refuses. 1e-10 keeps its answers inside (and exact).
    "primal_tol": 1e-10,
    # dual_tol stays at DAQP's 1e-12: an absolute 1e-14 fixed λ = 0 problems (KKT 1.6e-7
    # → 2e-15) but made DAQP stop at its iteration limit on heavily weighted tasks
    # (costs 1e4–1e5, H ~ 1e10); the chain's proximal rescue takes λ = 0 instead.
}


class DaqpBackend(Backend):
    """Persistent DAQP workspace; bounds as simple bounds; warm start from the last
    active set (``update`` without ``sense`` keeps it). Exact (active set); its
    primal tolerance is tightened (see ``DEFAULTS``)."""

    name = "daqp"
    exact = True

    def __init__(self, **settings: Any):
        super().__init__(**{**DEFAULTS, **settings})
        probe = daqp.Model()
        valid = probe.settings
        for key in settings:
            if key not in valid:
                raise UnknownNameError("daqp setting", key, valid)
        try:  # DAQP converts each value as the workspace would at setup
            probe.settings = dict(self.settings)
        except Exception as exc:
            raise InvalidValueError(
                f"daqp rejects settings {settings}: {type(exc).__name__}: {exc}"
            ) from None
        self._model: daqp.Model | None = None
        self._n = -1

    def reset(self) -> None:
        self._model = None

    def solve(self, problem: Problem, x0: np.ndarray) -> BackendResult:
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
                self._model = None
                return failed(f"daqp setup/update failed (exitflag {flag})", True)
            x, _, exitflag, _ = self._model.solve()
        except Exception as exc:  # solver errors are wrapped, never leaked
            self._model = None
            return failed(f"daqp raised {type(exc).__name__}: {exc}", True)
        if exitflag <= 0:
            self._model = None
            return failed(f"daqp exitflag {exitflag}", True)
        return BackendResult(x, ResultStatus.OPTIMAL, True)

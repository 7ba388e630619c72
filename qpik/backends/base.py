"""Backend interface: solve the box-constrained QP of one tick."""

from __future__ import annotations

import abc
from typing import Any

import numpy as np

from ..problem import Problem

BIG = 1e20
"""Stand-in for an infinite bound, for solvers that want finite numbers."""


def finite_box(problem: Problem, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The problem's box with ±inf replaced by ±BIG, written into ``lo``/``hi``."""
    np.minimum(np.maximum(problem.lower, -BIG, out=lo), BIG, out=lo)
    np.minimum(np.maximum(problem.upper, -BIG, out=hi), BIG, out=hi)
    return lo, hi


class BackendFailure(Exception):
    """Raised by a backend that did not find a finite solution (internal)."""

    def __init__(self, status: str):
        super().__init__(status)
        self.status = status


class Backend(abc.ABC):
    """One QP solver behind qpik's seam.

    Attributes:
        name: The name it is chosen by (``Solver(backend=name)``).
        exact: True for active-set/direct solvers whose answer is exact to rounding;
            False for first-order or interior-point ones (osqp, proxqp, clarabel), whose
            answer meets tolerances and is then projected onto the box by the Solver.
    """

    name: str = ""
    exact: bool = True
    inexact: bool = False
    """Set by :meth:`solve`: True when the solver stopped before its tolerance (e.g.
    OSQP's iteration limit) with residuals still small, and returned that point."""

    def __init__(self, **settings: Any):
        self.settings = dict(settings)

    @abc.abstractmethod
    def solve(self, problem: Problem, x0: np.ndarray) -> np.ndarray:
        """Minimiser of ``problem`` (warm start ``x0``); raise BackendFailure if none."""

    def reset(self) -> None:  # noqa: B027 - optional hook
        """Forget any warm-start state."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"

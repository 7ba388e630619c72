"""No backend answer is trusted: each is checked, and a failure is retried by daqp.

:class:`BackendChain` runs the chosen backend, then checks its answer: finite, inside
the box to the backend's :attr:`~qpik.backends.Backend.tolerance` (then projected onto
it exactly), on its rows ``G x ≤ h``, ``E x = f`` to the same tolerance, and optimal to
the same tolerance by the KKT residual of :mod:`qpik.optimality`. When the backend fails
— an error, an iteration limit, a precondition it cannot meet (quadprog: a positive
definite H), rows it cannot take, or a failed check — the same problem goes to an exact
active-set solver, DAQP, started cold, and its answer is checked the same way. On a
semidefinite or nearly semidefinite problem (D has zeros, λ = 0, or entries at most
``TINY_DAMPING`` of H's diagonal) two more tries follow: DAQP with proximal-point
iterations, then DAQP on the problem with a tiny regularisation μI, whose answer must
meet the original problem's optimality to the approximate tolerance ("inaccurate"). Only
then does the chain report a failure (the Solver then falls back or raises, as
configured).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from ..optimality import box_violation, kkt_residual, row_violation
from ..problem import Problem
from .base import (
    APPROXIMATE_TOLERANCE,
    EXACT_TOLERANCE,
    Backend,
    BackendResult,
    ResultStatus,
    failed,
)
from .closed_form import TINY_DAMPING
from .daqp_backend import DaqpBackend

RESCUE = "daqp"
"""The backend that retries a failed problem (exact, active set, takes zero-width
boxes)."""
RESCUE_SETTINGS = {"eps_prox": 1e-3, "dual_tol": 1e-14}
"""DAQP's proximal-point iterations, for a semidefinite H (λ = 0 on a redundant arm or
at a singularity), on which plain DAQP can fail (exit flags -1, -4). The proximal
iterations stop at about the dual tolerance, hence 1e-14 instead of DAQP's 1e-12; a
proximal weight ε = 1e-3 lets them converge on such problems (``qpik soak --scenario
stretch`` runs many) and leaves ordinary ones exact."""


REGULARISATION = 1e-9
"""μ of the last resort, relative to H's largest diagonal entry: small enough that the
answer meets the original problem's optimality to the approximate tolerance."""


class Answer(NamedTuple):
    """A checked answer of the chain.

    Attributes:
        x: The command, inside the box (rad/s), or None when every backend failed.
        status: ``OPTIMAL``, ``INACCURATE`` (the backend stopped early, the checks
            passed) or ``FAILED``.
        backend: The name of the backend whose answer ``x`` is.
        kkt_residual: Its relative KKT residual (``inf`` when failed).
        reason: Why the chosen backend's answer was not used (when rescued or failed),
            or what it said of an inaccurate answer; "" otherwise.
    """

    x: np.ndarray | None
    status: ResultStatus
    backend: str
    kkt_residual: float
    reason: str


AnswerCheck = Callable[[Problem, np.ndarray, float], tuple[float, float, float]]
"""Another implementation of the checks of an answer with rows: ``(box violation, row
violation, KKT residual)`` of a finite answer at a tolerance, the answer projected onto
the box in place when both violations are within it (as :func:`check` computes them)."""


def check(
    result: BackendResult, problem: Problem, tolerance: float, rows: AnswerCheck | None = None
) -> tuple[float, str]:
    """``(kkt_residual, why not)`` of a backend result; ``why not`` is "" when it passes.

    ``tolerance`` is the backend's; a result that says it is exact (a qpsolvers path to
    an exact solver, say) is held to the exact tolerance. A problem with rows is checked
    by ``rows`` where given (the compiled check, held equal to the reference's by
    tests).

    On success ``result.x`` is projected onto the box in place (it then meets the
    bounds exactly) and the residual is that of the projected point.
    """
    if result.exact:
        tolerance = min(tolerance, EXACT_TOLERANCE)
    x = result.x
    if result.status is ResultStatus.FAILED or x is None:
        return float("inf"), result.message or "no answer"
    if not (
        type(x) is np.ndarray
        and x.dtype == np.float64
        and x.shape == (problem.nv,)
        and x.flags.writeable
        and np.isfinite(x).all()
    ):
        return float("inf"), f"a non-finite or misshapen answer {np.asarray(x).tolist()}"
    checked = rows if rows is not None and problem.has_rows else _checks
    outside, off, residual = checked(problem, x, tolerance)
    if outside > tolerance:
        return float("inf"), f"an answer {outside:.1e} rad/s outside the box"
    if off > tolerance:
        return float("inf"), f"an answer {off:.1e} rad/s off its rows (G, E)"
    if not residual <= tolerance:
        return residual, f"KKT residual {residual:.1e} > {tolerance:.0e}"
    return residual, ""


def _checks(problem: Problem, x: np.ndarray, tolerance: float) -> tuple[float, float, float]:
    """The reference's :data:`AnswerCheck`: :mod:`qpik.optimality`'s box and row
    violations, then ``x`` projected onto the box and its KKT residual (inf where a
    violation exceeds ``tolerance``)."""
    outside, off = box_violation(problem, x), 0.0
    if outside <= tolerance and problem.has_rows:
        off = row_violation(problem, x)
    if not (outside <= tolerance and off <= tolerance):
        return outside, off, float("inf")
    np.minimum(np.maximum(x, problem.lower, out=x), problem.upper, out=x)
    return outside, off, kkt_residual(problem, x)


def remedy(problem: Problem) -> str:
    """What to change when ``H = AᵀA + D`` may be singular (D has zeros), else ""."""
    if np.all(problem.diag > 0):
        return ""
    return (
        " (with damping 0 the QP is not strictly convex when the tasks leave joints free,"
        " e.g. a redundant arm: use damping > 0, e.g. 1e-3, or add a PostureTask)"
    )


def nearly_semidefinite(problem: Problem) -> bool:
    """Whether ``H = AᵀA + D`` may be singular to working precision: D has an entry at
    or below ``TINY_DAMPING`` times H's largest diagonal entry (λ = 0, or λ² = 1e-12 on
    a redundant arm: an active set's factorisation of such an H is unreliable)."""
    floor = TINY_DAMPING * max(1.0, float(np.max(np.einsum("ij,ij->j", problem.A, problem.A))))
    return bool(np.min(problem.diag, initial=np.inf) <= floor)


class BackendChain:
    """The chosen backend, checked, with DAQP as the rescue (see the module docstring).

    Args:
        backend: The chosen backend.
        name: The name it was chosen by (reported in answers).
        rows: The check of answers with rows, where not the reference's.
    """

    def __init__(self, backend: Backend, name: str, rows: AnswerCheck | None = None):
        self.backend = backend
        self.name = name
        self._rescuers: dict[str, Backend] = {}
        self._rows = rows

    def _rescuer(self, proximal: bool = False) -> Backend:
        """A cold DAQP: plain (exact on a positive definite H), or with proximal-point
        iterations (``RESCUE_SETTINGS``, for a semidefinite H)."""
        key = "proximal" if proximal else "plain"
        if key not in self._rescuers:
            self._rescuers[key] = DaqpBackend(**(RESCUE_SETTINGS if proximal else {}))
        rescuer = self._rescuers[key]
        rescuer.reset()  # cold: the rescue depends on this problem only
        return rescuer

    def solve(self, problem: Problem, x0: np.ndarray) -> Answer:
        """A checked answer for ``problem`` (warm start ``x0``)."""
        result = self._solve(self.backend, problem, x0)
        residual, why = check(result, problem, self.backend.tolerance, self._rows)
        if not why:
            status = result.status
            reason = result.message if status is ResultStatus.INACCURATE else ""
            return Answer(result.x, status, self.name, residual, reason)
        self.backend.reset()  # nothing from a failed answer is kept for the next tick
        why = f"{self.name}: {why}{remedy(problem)}"
        semidefinite = nearly_semidefinite(problem)
        for proximal in (False, True) if semidefinite else (False,):
            rescuer = self._rescuer(proximal)
            rescued = self._solve(rescuer, problem, x0)
            residual, why_not = check(rescued, problem, rescuer.tolerance, self._rows)
            if not why_not:
                return Answer(rescued.x, ResultStatus.OPTIMAL, RESCUE, residual, why)
            why = f"{why}; {RESCUE}{' (proximal)' if proximal else ''}: {why_not}"
        if semidefinite:
            return self._regularised(problem, x0, why)
        return Answer(None, ResultStatus.FAILED, self.name, residual, why)

    def _regularised(self, problem: Problem, x0: np.ndarray, why: str) -> Answer:
        """Last resort for a semidefinite H: DAQP on the problem with D + μI, μ =
        ``REGULARISATION``·max(1, max diag H), and the answer checked against the
        *original* problem to the approximate tolerance ("inaccurate" if it passes)."""
        regularised = problem.copy()
        mu = REGULARISATION * max(1.0, float(np.max(np.diag(problem.hessian()))))
        regularised.diag += mu
        result = self._solve(self._rescuer(), regularised, x0)
        residual, why_not = check(result, problem, APPROXIMATE_TOLERANCE, self._rows)
        if not why_not:
            words = f"{why}; solved with D + {mu:.0e}·I"
            return Answer(result.x, ResultStatus.INACCURATE, RESCUE, residual, words)
        return Answer(
            None, ResultStatus.FAILED, self.name, residual, f"{why}; regularised: {why_not}"
        )

    @staticmethod
    def _solve(backend: Backend, problem: Problem, x0: np.ndarray) -> BackendResult:
        if problem.has_rows and not backend.supports_rows:
            return failed(f"{backend.name} cannot take general rows (G, E)", backend.exact)
        try:  # backends wrap their solver's errors; this catches a backend's own bugs
            result = backend.solve(problem, x0)
        except Exception as exc:
            return failed(f"{backend.name} raised {type(exc).__name__}: {exc}", backend.exact)
        if isinstance(result.x, np.ndarray) and result.x.dtype == np.float64:
            # The answer becomes the command: a copy, so no backend keeps a view of it.
            result = result._replace(x=result.x.copy())
        return result

    def reset(self) -> None:
        """Forget every warm start."""
        self.backend.reset()
        for rescuer in self._rescuers.values():
            rescuer.reset()

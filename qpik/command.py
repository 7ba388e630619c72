"""The command step of a tick: the problem becomes one command by the limit mode.

:class:`CommandStep` holds what the step keeps between ticks — the checked backend chain
(its workspace and warm start), the relaxer, and the policy of whether the next tick
tries the closed form first — and returns one :class:`Command`: the joint velocity, the
status, the backend whose answer it is, the reason and the KKT residual.
"""

from __future__ import annotations

import enum
import math
from typing import NamedTuple

import numpy as np

from . import backends as _backends
from . import compiled
from .backends import Backend
from .backends.base import ResultStatus
from .backends.chain import AnswerCheck, BackendChain
from .backends.closed_form import solve_unconstrained, solve_with_equalities
from .damping import ConstantDamping, DampingSchedule
from .exceptions import InvalidValueError, SolverError
from .limits import handling
from .problem import Problem, check_box
from .relaxation import RELAXATION, Relaxer
from .solution import Status
from .validation import all_finite

_BINDING_TOL = 1e-12
_SEPARATING = "a row excludes zero velocity (a separation): solved as the QP"
_NO_FACTOR = "no common factor meets the rows inside the box: solved as the QP"


class LimitMode(str, enum.Enum):
    """How a tick's command meets the limits' box; each value equals its string.

    - ``"qp"``: limits are constraints of the problem. The closed form is tried first
      and kept when it lies inside the box and meets every row (then it *is* the QP's
      minimiser, and the minimum-norm one); otherwise the QP backend solves the problem
      and its answer is projected onto the box, so even an approximate solver never
      exceeds a limit.
    - ``"clip"``: closed form, then each joint clipped to its bound (changes the
      Cartesian direction of the motion).
    - ``"scale"``: closed form, then one common factor so every joint fits (keeps the
      direction); joints whose box excludes 0 are clipped afterwards.

    Row limits (``G q̇ ≤ h``: :class:`~qpik.CollisionAvoidanceLimit`,
    :class:`~qpik.FrameVelocityLimit`, :class:`~qpik.MinkLimit`) are constraints of the
    QP in "qp" mode. In "clip" and "scale" mode, which act joint by joint, the clipped
    or scaled command is scaled once more by the largest common factor that meets the
    rows (:func:`~qpik.limits.handling.scale_to_rows`). A tick with a row that excludes
    ``q̇ = 0`` (a collision row demanding separation; a bound that only rounding puts
    below 0, within :data:`~qpik.limits.handling.ORIGIN_TOL`, counts as 0) is solved as
    the QP — also when the fitted command happens to meet it, so that a separation is
    one motion, not an alternation of two answers — and so is a tick whose factor would
    leave a box that excludes ``q̇ = 0``; ``reason`` says which.
    """

    QP = "qp"
    """The limits are constraints of the QP (the closed form where it fits them)."""
    CLIP = "clip"
    """The closed form clipped joint by joint."""
    SCALE = "scale"
    """The closed form scaled by one common factor."""

    def __str__(self) -> str:
        return self.value

    def __format__(self, spec: str) -> str:
        return format(self.value, spec)


class Command(NamedTuple):
    """One tick's command and how it was made.

    Attributes:
        qdot: The joint velocity (rad/s, ``nv``).
        status: How it meets the problem (:class:`~qpik.Status`).
        backend: The name of the backend whose answer it is (``"closed_form"`` for the
            closed form, clipped or scaled).
        reason: What happened, when it is not the plain optimum ("" otherwise).
        kkt_residual: The checked KKT residual of a QP answer; None without one.
    """

    qdot: np.ndarray
    status: Status
    backend: str
    reason: str = ""
    kkt_residual: float | None = None


_new = tuple.__new__


def _closed_form(x: np.ndarray) -> Command:
    """The closed form as the command (built as a plain tuple: the per-tick path)."""
    return _new(Command, (x, Status.OPTIMAL, _backends.CLOSED_FORM, "", None))


class CommandStep:
    """The problem → command step of :class:`~qpik.Solver` (its docstring tells the
    limit modes, the relaxation and the fallback).

    Args:
        backend: The QP backend (its answers go through a :class:`BackendChain`).
        name: The backend's name.
        limit_mode: ``"qp"``, ``"clip"`` or ``"scale"`` (checked by the Solver).
        fallback: None (a failure raises) or ``"clip"``.
        always_qp: In ``"qp"`` mode, call the backend even when the closed form fits.
        schedule: The damping schedule (the skip policy asks whether D > 0).
        rows: Whether the problems have rows (then, on the compiled path, the chain
            checks answers in compiled code, made ready now).
    """

    def __init__(
        self,
        backend: Backend,
        name: str,
        limit_mode: str,
        fallback: str | None,
        always_qp: bool,
        schedule: DampingSchedule,
        rows: bool = False,
    ):
        self.backend, self.name = backend, name
        self.limit_mode = LimitMode(limit_mode)
        self.fallback, self.always_qp = fallback, always_qp
        self.schedule = schedule
        self._chain = BackendChain(backend, name, _row_checks() if rows else None)
        self._relaxer: Relaxer | None = None  # made on the first infeasible tick
        self._skip_next = always_qp

    def reset(self) -> None:
        """Forget the backend's warm start and the skip policy's last decision."""
        self._chain.reset()
        self._skip_next = self.always_qp

    def __call__(
        self,
        P: Problem,
        prev: np.ndarray | None,
        held: np.ndarray | None = None,
        closed_form: np.ndarray | None = None,
    ) -> Command:
        """The command of problem ``P``; ``prev`` the previous command (the QP's warm
        start), ``held`` the primary level's command under strict priority (what a
        failed level 2 falls back to), ``closed_form`` the unconstrained closed form of
        ``P`` when the tick already has it (the wish of the row limits that use one)."""
        if self.limit_mode == "qp" and self._skip_next:
            _check_finite(P)
            return self._qp(P, None, prev, held)
        if len(P.f):  # constraint tasks: the KKT system, when it is regular
            x = solve_with_equalities(P)
            if x is None:
                _check_finite(P)
                return self._qp(P, None, prev, held)
        else:
            x = solve_unconstrained(P) if closed_form is None else closed_form
        xs = x.tolist()  # the two checks below cost less on floats than on the array
        if not (math.isfinite(sum(xs)) or all_finite(x)):  # NaN/inf in a task
            raise InvalidValueError(
                "the tasks produced a non-finite problem (check targets and costs): "
                f"closed-form qdot = {x.tolist()}"
            )
        self._skip_next = self.always_qp
        if not P.boxes and not P.has_rows:
            return _closed_form(x)
        if self.limit_mode != "qp":
            return self._clip_or_scale(P, x, prev, held)
        if handling.inside(xs, P.lower, P.upper) and (
            not len(P.h) or handling.rows_met(x, P.G, P.h, P.live)
        ):
            return _closed_form(x)
        return self._qp(P, x, prev, held)

    def _clip_or_scale(
        self, P: Problem, x: np.ndarray, prev: np.ndarray | None, held: np.ndarray | None
    ) -> Command:
        """Limit modes "clip" and "scale": the closed form made to fit the box joint by
        joint, then the rows by one common factor (or, when a row excludes the origin,
        the QP)."""
        check_box(P)
        if self.limit_mode == "clip":
            y = handling.clip(x, P.lower, P.upper)
            changed, status = not np.array_equal(x, y), Status.CLIPPED
        else:
            y, changed = handling.scale(x, P.lower, P.upper)
            status = Status.SCALED
        if P.has_rows:
            # A row that excludes q̇ = 0 beyond rounding (a separation) makes the tick the
            # QP's even where the fitted command meets it: by turns of both, it chatters.
            separating = bool(np.any(P.h < -handling.ORIGIN_TOL))
            fitted = None if separating else handling.scale_to_rows(y, P.G, P.h)
            if fitted is None or not handling.inside(fitted[0], P.lower, P.upper):
                # Or the box excludes q̇ = 0 and the factor left it: only the QP meets both.
                qp = self._qp(P, x, prev, held)
                why = _SEPARATING if separating else _NO_FACTOR
                return qp._replace(reason=why + (f"; {qp.reason}" if qp.reason else ""))
            y, scaled = fitted
            changed = changed or scaled
        return Command(y, status if changed else Status.OPTIMAL, _backends.CLOSED_FORM)

    def _qp(
        self,
        P: Problem,
        x_closed: np.ndarray | None,
        prev: np.ndarray | None,
        held: np.ndarray | None,
    ) -> Command:
        """The checked answer of the backend chain; else the relaxed problem's, or the
        fallback."""
        start = np.zeros(P.nv) if prev is None else prev
        answer = self._chain.solve(P, start)
        x = answer.x
        if x is None:  # no checked answer: no residual to report either
            self._skip_next = self.always_qp
            if not _fits(held, P):
                relaxed = self._relaxed(P, start, answer.reason)
                if relaxed is not None:
                    return relaxed
            return self._fallback(P, x_closed, answer.reason, held)
        binding = not handling.strictly_inside(x, P.lower, P.upper, _BINDING_TOL) or (
            len(P.h) > 0 and handling.on_a_row(x, P.G, P.h, P.live, _BINDING_TOL)
        )
        self._skip_next = self._skip_closed_form_next(binding, P)
        status = Status.INACCURATE if answer.status is ResultStatus.INACCURATE else Status.OPTIMAL
        return Command(x, status, answer.backend, answer.reason, answer.kkt_residual)

    def _skip_closed_form_next(self, binding: bool, P: Problem) -> bool:
        """Whether the next tick calls the QP backend directly, without trying the closed
        form first ("qp" mode only; decided after each tick).

        Yes with ``always_qp``. Otherwise yes when this tick's QP answer sits on a bound
        (``binding``) — bounds tend to keep binding for several ticks, and then the
        closed form is wasted work — but only for an exact backend with a unique
        optimum (D > 0): an approximate backend's answer is worse than a feasible closed
        form, and without damping the closed form's minimum-norm answer is the one
        wanted. Once an answer leaves every bound, the closed form is tried first again.
        """
        if self.always_qp:
            return True
        if not (binding and self.backend.exact):
            return False
        if isinstance(self.schedule, ConstantDamping) and self.schedule.lam > 0:
            return True
        return P.layout is not None and bool(np.all(P.layout.diagonal > 0))

    def _relaxed(self, P: Problem, prev: np.ndarray, reason: str) -> Command | None:
        """After a failed chain: relax ``P`` in place by :mod:`qpik.relaxation`'s policy
        and solve it; None when nothing needed to give way (the failure was the
        backend's) or the relaxed problem found no checked answer either."""
        if self._relaxer is None:
            self._relaxer = Relaxer()
        relaxation = self._relaxer.relax(P)
        if relaxation is None:
            return None
        if not relaxation:
            relaxation.undo(P)
            return None
        words = relaxation.describe(P.layout)
        answer = self._chain.solve(P, prev)
        if answer.x is None:  # the relaxed set is too thin for the backend
            point = handling.clip(relaxation.point, P.lower, P.upper)
            words += "; the tasks had no room left: the least-violating command"
            return Command(point, Status.RELAXED, RELAXATION, words)
        if answer.reason:
            words += f" ({answer.reason})"
        return Command(answer.x, Status.RELAXED, answer.backend, words, answer.kkt_residual)

    def _fallback(
        self, P: Problem, x_closed: np.ndarray | None, reason: str, held: np.ndarray | None
    ) -> Command:
        """After a failed chain: the primary level's command (strict priority) if it
        meets this tick's box and rows; else raise, or the clipped closed form ("clip"
        fallback), scaled to meet the inequality rows — or, when no factor can, zero
        velocity clipped into the box (hold still). The equality rows of constraint
        tasks are not met by a fallback."""
        check_box(P)  # a NaN box is bad input, not a solver failure
        if held is not None and _fits(held, P):
            why = f"level 2 failed ({reason}); the primary level's command"
            return Command(held.copy(), Status.FALLBACK, self.name, why)
        if self.fallback is None:
            raise SolverError(f"backend {self.name!r} failed: {reason}", reason, P.copy())
        x = solve_unconstrained(P) if x_closed is None else x_closed
        y = handling.clip(x, P.lower, P.upper)
        if P.has_rows:
            fitted = handling.scale_to_rows(y, P.G, P.h)
            if fitted is None or not handling.inside(fitted[0], P.lower, P.upper):
                hold = handling.clip(np.zeros(P.nv), P.lower, P.upper)
                return Command(
                    hold, Status.FALLBACK, _backends.CLOSED_FORM, f"{reason}; holding still"
                )
            y = fitted[0]
        return Command(y, Status.FALLBACK, _backends.CLOSED_FORM, reason)


def _row_checks() -> AnswerCheck | None:
    """The compiled check of answers with rows (:mod:`qpik.compiled.optimality`, held equal
    to the reference's) where compiled code may run, whatever path the tick takes."""
    if not compiled.enabled():
        return None
    from .compiled.optimality import problem_check, ready

    ready()  # compiled or loaded now, not at the first QP with rows
    return problem_check


def _fits(held: np.ndarray | None, P: Problem) -> bool:
    """Whether the primary level's command meets this tick's box and rows."""
    fits = held is not None and handling.inside(held, P.lower, P.upper)
    return fits and handling.rows_met(held, P.G, P.h)  # type: ignore[arg-type]


def _check_finite(P: Problem) -> None:
    if not P.is_finite():
        raise InvalidValueError("the tasks produced a non-finite problem (check targets and costs)")

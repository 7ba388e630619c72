"""The per-tick solver: a thin stateful shell around build_problem → backend → Solution.

What persists between ticks, and nothing else: the backend's workspace and warm start,
the previous command (for limits that read it), the problem's arrays (overwritten each
tick), and the policy of :meth:`Solver._skip_closed_form_next`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, cast

import mujoco
import numpy as np

from . import backends as _backends
from .backends.base import ResultStatus
from .backends.chain import BackendChain
from .backends.closed_form import solve_unconstrained, solve_with_equalities
from .configuration import Configuration
from .damping import ConstantDamping, DampingSchedule, as_schedule
from .exceptions import InvalidValueError, SolverError, UnknownNameError
from .limits import handling
from .limits.base import BoxLimit
from .limits.rows import RowLimit
from .problem import Layout, Problem, build_problem, check_box, check_lists
from .relaxation import RELAXATION, Relaxer
from .solution import Solution, Status
from .speed_scaling import SingularitySpeedScaling
from .tasks.base import DiagonalTask, Task
from .validation import all_finite, check_scalar, check_vector

LIMIT_MODES = ("qp", "clip", "scale")
FALLBACKS = (None, "clip")
CURVATURE = 1.0
"""κ when none is given: a bound on the second derivative of the watched tasks' maps
(m/rad² for a frame's position: the distance from a joint axis to the frame, which is
below 1 m on the shipped arms; rad/rad² = 1 for its orientation)."""
DEFAULT_DAMPING = 1e-3
"""λ when none is given (task units per rad/s). λ² = 1e-6 makes ``H = AᵀA + λ²I``
positive definite, so every QP backend (quadprog included) takes the problem of a
redundant arm with a position-only task, and the closed form stays bounded at a
singularity (gain ≤ 1/(2λ)); for σ ≥ 0.032 the gain σ/(σ²+λ²) is within 0.1% of 1/σ.
Pass ``damping=0`` (and ``curvature=0``) for the undamped pseudoinverse. On a redundant
arm H is still ill-conditioned (condition number ≈ 1e6): first-order backends (osqp,
clarabel) then drift in the null space from tick to tick — add a PostureTask, which also
says where that drift goes."""
_BINDING_TOL = 1e-12


def _check_options(
    tasks: list,
    limits: Sequence,
    limit_mode: str,
    fallback: str | None,
    constraints: list,
    primary: list,
    speed_scaling: object,
) -> None:
    """Raise unless the Solver's lists and options fit together (before anything is
    built)."""
    if limit_mode not in LIMIT_MODES:
        raise UnknownNameError("limit_mode", limit_mode, LIMIT_MODES)
    if fallback not in FALLBACKS:
        raise UnknownNameError("fallback", fallback, ["clip"])
    if (constraints or primary) and limit_mode != "qp":
        raise InvalidValueError(
            f"constraints and primary tasks need limit_mode 'qp' (got {limit_mode!r}): "
            "clipping or scaling would break the equalities"
        )
    check_lists(tasks, limits, [*constraints, *primary])
    if speed_scaling is None:
        return
    if not callable(getattr(speed_scaling, "factor", None)):
        raise InvalidValueError(
            f"speed_scaling must have a factor(configuration, problem, qdot) method "
            f"(e.g. qpik.SingularitySpeedScaling), got {speed_scaling!r}"
        )
    if constraints or primary:
        raise InvalidValueError(
            "speed_scaling scales the command, which would break the constraints' "
            "equalities: use it without constraints and primary tasks"
        )


def _on_a_row(x: np.ndarray, P: Problem) -> bool:
    """Whether ``x`` sits on an active inequality row (within 1e-12 relative)."""
    h = P.h
    return bool(np.any((h < np.inf) & (h - P.G @ x <= _BINDING_TOL * (1.0 + np.abs(h)))))


class Solver:
    r"""Differential IK: one constrained least-squares problem per tick.

    .. math::

        \min_{\dot q}\; \tfrac12 \sum_i \|W_i (J_i \dot q - v_i^*)\|^2
        + \tfrac12 \lambda(q)^2 \|\dot q\|^2 \quad\text{s.t.}\quad l \le \dot q \le u,
        \quad G \dot q \le h, \quad E \dot q = f

    The unconstrained minimiser has a closed form (pseudoinverse for λ = 0 — the
    minimum-norm solution —, damped least squares for λ > 0). How the box from the
    limits meets the command is ``limit_mode``:

    - ``"qp"``: limits are constraints of the problem. The closed form is tried first
      and kept when it lies inside the box (then it *is* the QP's minimiser, and the
      minimum-norm one); otherwise the QP backend solves the problem and its answer is
      projected onto the box, so even an approximate solver never exceeds a limit.
    - ``"clip"``: closed form, then each joint clipped to its bound (changes the
      Cartesian direction of the motion).
    - ``"scale"``: closed form, then one common factor so every joint fits (keeps the
      direction); joints whose box excludes 0 are clipped afterwards.

    Row limits (``G q̇ ≤ h``: :class:`~qpik.CollisionAvoidanceLimit`,
    :class:`~qpik.FrameVelocityLimit`, :class:`~qpik.MinkLimit`) are constraints of
    the QP in "qp" mode (the closed form is kept only when it meets every row too). In
    "clip" and "scale" mode, which act joint by joint, the clipped or scaled command is
    scaled once more by the largest common factor that meets the rows
    (:func:`~qpik.limits.handling.scale_to_rows`); when no factor can — a row excludes
    ``q̇ = 0`` (a collision row demanding separation), or the factor would leave a box
    that excludes it — that tick is solved as the QP, which ``reason`` says.

    Hard constraints and priorities ("qp" mode only):

    - ``constraints``: tasks met exactly, ``W J q̇ = W v*`` (``E q̇ = f``), as
      ``mink.solve_ik(constraints=...)``; the other tasks act only in what remains. When
      the constraints cannot be met within the limits they are met as closely as the
      limits permit (see below).
    - ``primary``: strict priority in two levels, by a sequence of two QPs. Level 1
      solves the ``primary`` tasks (with damping and every limit) for ``q̇₁``; level 2
      solves ``tasks`` subject to ``A₁ q̇ = A₁ q̇₁`` (the primary tasks' velocity kept as
      achieved) — the secondary tasks work only in the null space that level 1 leaves,
      and level 1 never feels them. ``q̇₁`` is feasible for level 2 (level 1 has the same
      box, rows and constraints), so level 2 fails only numerically; then ``q̇₁`` is the
      command (``reason`` says so). A level-1 status other than "optimal" (fallback,
      inaccurate) is the tick's status, with its reason.

    **The curvature term.** The tick's least squares is the Gauss–Newton model of the
    tasks' error over one tick: it leaves out the tasks' second derivative, weighted by
    what the command does not achieve. Where a task stays unmet — an unreachable target,
    a frame held back by a limit — the left-out term is what stops the discrete step
    from overshooting along a near-null direction (a stretched arm, a wrist on the
    floor or at the Cartesian speed limit otherwise flips its command between the speed
    limits every tick: the step is stable only for :math:`\lambda^2 \ge \tfrac12 \kappa
    \Delta t \|r\|`). So each tick's damping is :math:`\sqrt{\lambda^2 + \mu}` with
    :math:`\mu = \tfrac12 \kappa\,\Delta t\,\|A \dot q - b\|` of the previous tick on
    the watched rows (``singular_tasks``). It vanishes with the residual — on a first
    tick, and where the tasks are met it adds only what damping itself leaves unmet
    (about 1 % to λ = 1e-3 at the UR5e's home) — and :meth:`reset` forgets it. κ is
    ``curvature``; ``curvature=0`` gives the plain DLS and pseudoinverse answers.

    **When the limits exclude each other** (collision rows that ask a fast arm to stop
    sooner than its acceleration limit allows, a pair inside its safety distance that
    the speed limits cannot separate as fast as asked, a constraint beyond the limits)
    the QP is infeasible. The tick then relaxes the problem by the policy of
    :mod:`qpik.relaxation` — the speed and range boxes never give way; rows demanding
    separation give way first, down to "never approach"; then constraint tasks; then
    the acceleration limit — and solves the relaxed problem: status ``"relaxed"``,
    ``reason`` naming what gave way and by how much. Only a failure that is not
    infeasibility reaches ``fallback``.

    Args:
        tasks: Tasks (``qpik.tasks``).
        limits: Limits (``qpik.limits``).
        damping: λ ≥ 0 (task units per rad/s) or a :class:`~qpik.damping.DampingSchedule`;
            default :data:`DEFAULT_DAMPING`.
        backend: A name from :func:`qpik.backends.available`.
        limit_mode: One of ``"qp"``, ``"clip"``, ``"scale"``.
        backend_settings: Keyword settings passed to the backend (checked now).
        fallback: ``None`` — a backend failure (on a problem that is feasible, or
            relaxed) raises :class:`~qpik.SolverError`; ``"clip"`` — fall back to the
            clipped closed form and say so in the status.
        always_qp: In ``"qp"`` mode, call the backend even when the closed form is
            feasible (for benchmarking a backend; the answer is the same up to the
            backend's accuracy, but with λ = 0 it need not be the minimum-norm one).
        model: Optional model, to check every name at construction.
        singular_tasks: Row tasks whose singular values adaptive damping reads and the
            solution's diagnostics report; default: the tasks that can become singular
            (frame tasks), or all row tasks if there is none.
        constraints: Row tasks to be met exactly (see above).
        primary: Row tasks of the first priority level (see above).
        speed_scaling: Optional
            :class:`~qpik.speed_scaling.SingularitySpeedScaling`: the command is
            multiplied by its ``factor`` (≤ 1) after the solve (``Solution.speed_factor``).
        curvature: κ ≥ 0 of the curvature term (see above), default :data:`CURVATURE`
            (task units per rad²: m/rad² for positions).

    Use::

        sol = solver.solve(configuration, dt)
        configuration.integrate_inplace(sol.qdot, dt)
    """

    def __init__(
        self,
        tasks: Sequence[Task | DiagonalTask],
        limits: Sequence[BoxLimit | RowLimit] = (),
        damping: float | DampingSchedule = DEFAULT_DAMPING,
        backend: str = "daqp",
        limit_mode: str = "qp",
        backend_settings: Mapping[str, Any] | None = None,
        fallback: str | None = None,
        always_qp: bool = False,
        model: mujoco.MjModel | None = None,
        singular_tasks: Sequence[Task] | None = None,
        constraints: Sequence[Task] = (),
        primary: Sequence[Task] = (),
        speed_scaling: SingularitySpeedScaling | None = None,
        *,
        curvature: float = CURVATURE,
    ):
        tasks, constraints, primary = list(tasks), list(constraints), list(primary)
        self.curvature = check_scalar(curvature, "curvature")
        self._mu = 0.0  # the curvature term of the next tick (see the class docstring)
        _check_options(tasks, limits, limit_mode, fallback, constraints, primary, speed_scaling)
        self._schedule = as_schedule(damping)
        self._backend = _backends.make(backend, **dict(backend_settings or {}))
        self._chain = BackendChain(self._backend, backend)
        if not self._backend.handles_bounds and limit_mode == "qp" and limits:
            raise InvalidValueError(
                f"backend {backend!r} cannot enforce limits as constraints; use "
                "limit_mode 'clip' or 'scale', or a QP backend from "
                f"{[n for n in _backends.available() if n != _backends.CLOSED_FORM]}"
            )
        self.backend_name = backend
        self._tasks = tuple(tasks)
        self._limits = tuple(limits)
        self._constraints = tuple(constraints) + tuple(primary)
        self._first_primary = primary[0] if primary else None  # its rows of E start level 2's
        self._speed_scaling = speed_scaling
        self._held_qdot: np.ndarray | None = None
        self._level1: Solver | None = None
        if primary:
            self._level1 = Solver(
                primary,
                limits,
                damping,
                backend,
                "qp",
                backend_settings,
                fallback,
                always_qp,
                model,
                constraints=constraints,
                curvature=curvature,
            )
        self.limit_mode = limit_mode
        self.fallback = fallback
        if not isinstance(always_qp, bool):
            raise InvalidValueError(f"always_qp must be True or False, got {always_qp!r}")
        self.always_qp = always_qp
        self._singular_tasks = None if singular_tasks is None else tuple(singular_tasks)
        self._needs_prev = any(lim.uses_previous_command for lim in self._limits)
        self._qdot_prev: np.ndarray | None = None
        self._problem: Problem | None = None
        self._relaxer: Relaxer | None = None  # made on the first infeasible tick
        self._skip_next = self.always_qp
        if model is not None:
            self._bind(model)

    # -- properties ---------------------------------------------------------------
    @property
    def tasks(self) -> tuple[Task | DiagonalTask, ...]:
        """The tasks (fixed at construction: build a new Solver for other ones)."""
        return self._tasks

    @property
    def limits(self) -> tuple[BoxLimit | RowLimit, ...]:
        """The limits (fixed at construction)."""
        return self._limits

    @property
    def constraints(self) -> tuple[Task, ...]:
        """The tasks met exactly: the ``constraints``, then the ``primary`` tasks."""
        return self._constraints

    @property
    def backend(self) -> str:
        """Name of the backend."""
        return self.backend_name

    @property
    def damping(self) -> DampingSchedule:
        """The damping schedule (a :class:`~qpik.ConstantDamping` for a number)."""
        return self._schedule

    @property
    def previous_command(self) -> np.ndarray | None:
        """The command the next tick's limits read as the previous one (rad/s), or
        None (zeros) — the last one returned. Set it when the command that was carried
        out differs (a plant that failed to apply it: the one before)."""
        return self._qdot_prev

    @previous_command.setter
    def previous_command(self, value: np.ndarray | None) -> None:
        if value is not None:  # the shape is checked against the model at the next tick
            nv = np.size(value) if self._problem is None else self._problem.nv
            value = check_vector(value, nv, "previous_command")
        self._qdot_prev = value

    @property
    def problem(self) -> Problem | None:
        """The last tick's problem (its arrays are overwritten by the next tick)."""
        return self._problem

    def _bind(self, model: mujoco.MjModel) -> None:
        """Check every name and size against ``model`` (construction with a model)."""
        for t in (*self._tasks, *self._constraints):
            t.bind(model)
        # checks the lists
        Layout(model, self._tasks, self._limits, self._singular_tasks, self._constraints)

    def reset(self) -> None:
        """Forget the previous command (AccelerationLimit), backend warm starts and what
        row limits keep between ticks."""
        self._qdot_prev = None
        self._mu = 0.0
        self._chain.reset()
        self._skip_next = self.always_qp
        for limit in self._limits:
            if isinstance(limit, RowLimit):
                limit.reset()
        if self._level1 is not None:
            self._level1.reset()

    # -- the policy -----------------------------------------------------------------
    def _skip_closed_form_next(self, binding: bool) -> bool:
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
        if not (binding and self._backend.exact):
            return False
        schedule, P = self._schedule, self._problem
        if isinstance(schedule, ConstantDamping) and schedule.lam > 0:
            return True
        return P is not None and P.layout is not None and bool(np.all(P.layout.diagonal > 0))

    # -- one tick -------------------------------------------------------------------
    def solve(self, configuration: Configuration, dt: float) -> Solution:
        """Joint velocity command for this tick (see the class docstring).

        Raises:
            InvalidValueError: bad dt, a non-finite configuration or task data.
            TargetNotSetError: a task has no target.
            SolverError: the backend failed and no fallback is configured.
        """
        level1 = None
        if self._level1 is not None:  # strict priority: level 1 first, on its own
            self._level1._qdot_prev = self._qdot_prev  # the same previous command
            level1 = self._level1.solve(configuration, dt)
        P = build_problem(
            configuration,
            self._tasks,
            self._schedule,
            self._limits,
            dt,
            self._qdot_prev,
            self._singular_tasks,
            self._problem,
            self._constraints,
            self._mu,
            solve_unconstrained,
        )
        if level1 is not None:  # keep the primary tasks' velocity as level 1 achieved it
            # build_problem's P has its layout
            held = slice(cast("Layout", P.layout).constraints[self._first_primary].start, None)
            np.dot(P.E[held], level1.qdot, out=P.f[held])
        self._problem = P
        self._kkt: float | None = None
        self._held_qdot = None if level1 is None else level1.qdot
        qdot, status, used, reason = self._command(P)
        if level1 is not None and level1.status != Status.OPTIMAL and status == Status.OPTIMAL:
            status, reason = level1.status, f"primary level: {level1.reason}"
        factor = 1.0
        if self._speed_scaling is not None:
            qdot, factor = self._scale_speed(configuration, P, qdot)
            if factor < 1.0:
                reason = f"{reason}; " if reason else ""
                reason += f"speed scaled by {factor:.3g} near a singularity"
        if self._needs_prev:
            self._qdot_prev = qdot.copy()
        if self.curvature:
            self._mu = self._curvature_term(P, qdot, dt)
        return Solution(
            qdot,
            status,
            used,
            P.damping,
            P.lower.copy(),
            P.upper.copy(),
            P.boxes,
            P.A.copy(),
            P.layout,
            P.singular_values,
            reason,
            self._kkt,
            P.b.copy(),
            (P.G.copy(), P.h.copy()) if len(P.h) else None,
            factor,
        )

    def _curvature_term(self, P: Problem, qdot: np.ndarray, dt: float) -> float:
        """μ = ½ κ dt ‖r‖ for the next tick, from this tick's unmet residual
        ``r = A q̇ − b`` of the watched rows."""
        monitored = None if P.layout is None else P.layout.monitored
        A, b = (P.A, P.b) if monitored is None else (P.A[monitored], P.b[monitored])
        r = A @ qdot - b
        return 0.5 * self.curvature * dt * math.sqrt(float(r @ r))

    def _command(self, P: Problem) -> tuple[np.ndarray, Status, str, str]:
        """``(qdot, status, backend used, reason)`` by the limit mode."""
        mode = self.limit_mode
        if mode == "qp" and self._skip_next:
            self._check_finite(P)
            return self._qp(P, None)
        if len(P.f):  # constraint tasks: the KKT system, when it is regular
            x = solve_with_equalities(P)
            if x is None:
                self._check_finite(P)
                return self._qp(P, None)
        else:
            x = solve_unconstrained(P)
        xs = x.tolist()  # the two checks below cost less on floats than on the array
        if not (math.isfinite(sum(xs)) or all_finite(x)):  # NaN/inf in a task
            raise InvalidValueError(
                "the tasks produced a non-finite problem (check targets and costs): "
                f"closed-form qdot = {x.tolist()}"
            )
        self._skip_next = self.always_qp
        lo, hi = P.lower, P.upper
        if not P.boxes and not P.has_rows:
            return x, Status.OPTIMAL, _backends.CLOSED_FORM, ""
        if mode != "qp":
            return self._clip_or_scale(P, x)
        if handling.inside(xs, lo, hi) and (not len(P.h) or handling.rows_met(x, P.G, P.h, P.live)):
            return x, Status.OPTIMAL, _backends.CLOSED_FORM, ""
        return self._qp(P, x)

    @staticmethod
    def _check_finite(P: Problem) -> None:
        if not P.is_finite():
            raise InvalidValueError(
                "the tasks produced a non-finite problem (check targets and costs)"
            )

    def _clip_or_scale(self, P: Problem, x: np.ndarray) -> tuple[np.ndarray, Status, str, str]:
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
            fitted = handling.scale_to_rows(y, P.G, P.h)
            if fitted is None or not handling.inside(fitted[0], P.lower, P.upper):
                # A row excludes q̇ = 0, or the box does (a joint outside its range)
                # and the factor left it: only the QP meets both.
                qdot, qp_status, used, reason = self._qp(P, x)
                why = "no common factor meets the rows inside the box: solved as the QP"
                why += f"; {reason}" if reason else ""
                return qdot, qp_status, used, why
            y, scaled = fitted
            changed = changed or scaled
        return y, status if changed else Status.OPTIMAL, _backends.CLOSED_FORM, ""

    def _qp(self, P: Problem, x_closed: np.ndarray | None) -> tuple[np.ndarray, Status, str, str]:
        """The checked answer of the backend chain; or the fallback."""
        prev = np.zeros(P.nv) if self._qdot_prev is None else self._qdot_prev
        answer = self._chain.solve(P, prev)
        x = answer.x
        if x is None:  # no checked answer: no residual to report either
            self._skip_next = self.always_qp
            if not self._level1_fits(P):
                relaxed = self._relaxed(P, prev, answer.reason)
                if relaxed is not None:
                    return relaxed
            return self._fallback(P, x_closed, answer.reason)
        self._kkt = answer.kkt_residual
        binding = not handling.strictly_inside(x, P.lower, P.upper, _BINDING_TOL) or (
            len(P.h) > 0 and _on_a_row(x, P)
        )
        self._skip_next = self._skip_closed_form_next(binding)
        if answer.status is ResultStatus.INACCURATE:
            return x, Status.INACCURATE, answer.backend, answer.reason
        return x, Status.OPTIMAL, answer.backend, answer.reason

    def _level1_fits(self, P: Problem) -> bool:
        """Whether level 1's command (strict priority) meets this tick's box and rows."""
        held = self._held_qdot
        return (
            held is not None
            and handling.inside(held, P.lower, P.upper)
            and handling.rows_met(held, P.G, P.h)
        )

    def _relaxed(
        self, P: Problem, prev: np.ndarray, reason: str
    ) -> tuple[np.ndarray, Status, str, str] | None:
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
            return point, Status.RELAXED, RELAXATION, words
        self._kkt = answer.kkt_residual
        if answer.reason:
            words += f" ({answer.reason})"
        return answer.x, Status.RELAXED, answer.backend, words

    def _fallback(
        self, P: Problem, x_closed: np.ndarray | None, reason: str
    ) -> tuple[np.ndarray, Status, str, str]:
        """After a failed chain: level 1's command (strict priority) if it meets this
        tick's box and rows; else raise, or the clipped closed form ("clip" fallback),
        scaled to meet the inequality rows — or, when no factor can, zero velocity
        clipped into the box (hold still). The equality rows of constraint tasks are
        not met by a fallback."""
        check_box(P)  # a NaN box is bad input, not a solver failure
        held = self._held_qdot
        if held is not None and self._level1_fits(P):
            why = f"level 2 failed ({reason}); the primary level's command"
            return held.copy(), Status.FALLBACK, self.backend_name, why
        if self.fallback is None:
            message = f"backend {self.backend_name!r} failed: {reason}"
            raise SolverError(message, reason, P.copy())
        x = solve_unconstrained(P) if x_closed is None else x_closed
        y = handling.clip(x, P.lower, P.upper)
        if P.has_rows:
            fitted = handling.scale_to_rows(y, P.G, P.h)
            if fitted is None or not handling.inside(fitted[0], P.lower, P.upper):
                hold = handling.clip(np.zeros(P.nv), P.lower, P.upper)
                return hold, Status.FALLBACK, _backends.CLOSED_FORM, f"{reason}; holding still"
            y = fitted[0]
        return y, Status.FALLBACK, _backends.CLOSED_FORM, reason

    def _scale_speed(
        self, configuration: Configuration, P: Problem, qdot: np.ndarray
    ) -> tuple[np.ndarray, float]:
        """The command times the speed scaling's factor (kept inside the box; a factor
        that would break a row that excludes the origin is not applied)."""
        # Called only when there is one (solve).
        factor = cast("SingularitySpeedScaling", self._speed_scaling).factor(configuration, P, qdot)
        if isinstance(factor, bool) or not 0.0 <= factor <= 1.0:
            raise InvalidValueError(
                f"{type(self._speed_scaling).__name__}.factor returned {factor!r}, "
                "not a number in [0, 1]"
            )
        if factor == 1.0:
            return qdot, 1.0
        y = handling.clip(factor * qdot, P.lower, P.upper)
        if P.has_rows and not handling.rows_met(y, P.G, P.h):
            return qdot, 1.0
        return y, float(factor)

    def __repr__(self) -> str:
        return (
            f"Solver(tasks={self.tasks}, limits={[type(x).__name__ for x in self.limits]}, "
            f"damping={self._schedule}, backend={self.backend_name!r}, "
            f"limit_mode={self.limit_mode!r})"
        )

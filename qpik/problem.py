r"""The one problem of a tick, and :func:`build_problem`, which assembles it statelessly.

.. math::

    \min_{\dot q}\; \tfrac12 \|A \dot q - b\|^2 + \tfrac12 \dot q^T D \dot q
    \quad \text{s.t.} \quad l \le \dot q \le u,\quad G \dot q \le h,\quad E \dot q = f

with :math:`A = [W_1 J_1; W_2 J_2; \dots]`, :math:`b = [W_1 v_1^*; \dots]` stacked from
the row tasks, :math:`D = \lambda^2 I + \sum` (diagonal tasks) and the box from the
limits (:func:`qpik.limits.handling.intersect`). As a QP: :math:`H = A^T A + D`,
:math:`c = -A^T b`. The inequality rows ``G, h`` come from the row limits
(:class:`~qpik.limits.rows.RowLimit`: collision avoidance, Cartesian speed), a fixed
number per limit (inactive ones are ``0 ≤ +inf``); the equality rows ``E, f`` from the
constraint tasks, :math:`E = W J`, :math:`f = W v^*` (the task met exactly). A problem
with rows is refused by every backend that cannot take them
(``Backend.supports_rows``, checked in ``backends.chain``) rather than solved without
them, and the Solver accepts a closed form only when it meets every row.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import cast

import numpy as np

from .configuration import Configuration
from .damping import DampingSchedule, as_schedule
from .exceptions import InvalidValueError
from .layout import Layout, check_lists, check_tasks, default_singular_tasks
from .limits.base import Box, BoxLimit
from .limits.handling import intersect
from .limits.rows import RowLimit
from .problem_checks import check_previous, raise_bad_box, raise_bad_rows, rows_ok
from .tasks.base import DiagonalTask, Task
from .validation import all_finite, check_dt, short_finite

__all__ = [
    "Layout",
    "Problem",
    "build_problem",
    "check_box",
    "check_lists",
    "check_previous",
    "check_tasks",
    "default_singular_tasks",
    "new_problem",
    "write_rows",
]


class Problem:
    """Arrays of one tick's problem.

    Attributes:
        A: Stacked weighted task Jacobian, ``(m, nv)``.
        b: Stacked weighted desired task velocities, ``(m,)``.
        diag: Diagonal regularisation D, ``(nv,)`` (λ² plus diagonal tasks).
        lower, upper: The velocity box, ``(nv,)`` (rad/s; ``±inf`` = none).
        G, h: Inequality rows ``G q̇ ≤ h``, ``(k, nv)`` and ``(k,)``, from the row
            limits (``h = +inf`` on a row inactive this tick).
        live: The rows of ``G`` that may be active this tick (the others are
            inactive), or None: any of them. Row limits that say which rows they
            wrote (:meth:`~qpik.RowLimit.live_rows`) let a check of
            ``G q̇ ≤ h`` skip the rest.
        wish: The tick's wish given to the row limits that use it, when one did.
        E, f: Equality rows ``E q̇ = f``, ``(p, nv)`` and ``(p,)``, from the constraint
            tasks.
        damping: The λ of this tick.
        boxes: The limits' boxes of this tick, in priority order (a new list each
            tick; each box is a value, see ``Box``).
        singular_values: Singular values of the monitored task rows (see
            :func:`build_problem`) when the damping schedule needed them, else None.
        svd: ``(U, s, Vt)`` of the whole ``A`` when that SVD was computed (the
            monitored rows were all rows), for the closed form to reuse; else None.
        layout: The :class:`~qpik.layout.Layout` the problem was made for
            (``new_problem``), or None.
        task_views, row_views, constraint_views: Each task's ``(task, A rows, b
            rows)``, each row limit's ``(limit, G rows, h rows, first row)`` and each
            constraint task's ``(task, E rows, f rows)``: views into the arrays, made
            once by ``new_problem`` so that a tick writes in place.
        written_damping: The λ that ``D`` was last written for (None: not yet), so
            that ``D`` is rewritten only when λ changes.
    """

    def __init__(self, m: int, nv: int, k: int = 0, p: int = 0):
        self.A = np.zeros((m, nv))
        self.b = np.zeros(m)
        self.diag = np.zeros(nv)
        self.lower = np.full(nv, -np.inf)
        self.upper = np.full(nv, np.inf)
        self.G = np.zeros((k, nv))
        self.h = np.full(k, np.inf)
        self.live: list[int] | None = None
        self.wish: np.ndarray | None = None
        self.E = np.zeros((p, nv))
        self.f = np.zeros(p)
        self.damping = 0.0
        self.boxes: list[Box] = []
        self.singular_values: np.ndarray | None = None
        self.svd: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.layout: Layout | None = None
        self.task_views: list = []
        self.row_views: list = []
        self.constraint_views: list = []
        self.written_damping: float | None = None
        self._H = np.empty((nv, nv))
        self._H_diag = self._H.reshape(-1)[:: nv + 1]  # a view on H's diagonal
        self._c = np.empty(nv)

    @property
    def nv(self) -> int:
        """Number of decision variables (the model's ``nv``)."""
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

    @property
    def has_rows(self) -> bool:
        """Whether the problem has general rows (``G q̇ ≤ h`` or ``E q̇ = f``)."""
        return self.G.shape[0] > 0 or self.E.shape[0] > 0

    def is_finite(self) -> bool:
        """Whether ``A``, ``b`` and ``D`` are finite (the box may hold ±inf)."""
        return all_finite(self.A) and all_finite(self.b) and all_finite(self.diag)

    def copy(self) -> Problem:
        """An independent copy of the arrays and the tick's scalars (no layout)."""
        p = Problem(*self.A.shape, len(self.h), len(self.f))
        for name in ("A", "b", "diag", "lower", "upper", "G", "h", "E", "f"):
            getattr(p, name)[...] = getattr(self, name)
        p.damping, p.boxes = self.damping, self.boxes
        p.live = None if self.live is None else list(self.live)
        return p

    def __repr__(self) -> str:
        rows = f", k={len(self.h)}, p={len(self.f)}" if self.has_rows else ""
        return f"Problem(m={self.A.shape[0]}, nv={self.nv}{rows}, damping={self.damping:g})"


def new_problem(layout: Layout) -> Problem:
    """A zeroed problem with ``layout`` and stable views for every task's rows."""
    P = Problem(layout.m, layout.nv, layout.k, layout.p)
    P.layout = layout
    P.task_views = [(t, P.A[sl], P.b[sl]) for t, sl in layout.row_slices.items()]
    P.row_views = [(x, P.G[sl], P.h[sl], sl.start) for x, sl in layout.row_limits.items()]
    P.constraint_views = [(t, P.E[sl], P.f[sl]) for t, sl in layout.constraints.items()]
    P.written_damping = None
    return P


def build_problem(
    configuration: Configuration,
    tasks: Sequence[Task | DiagonalTask],
    damping: float | DampingSchedule,
    limits: Sequence[BoxLimit | RowLimit],
    dt: float,
    previous_command: np.ndarray | None = None,
    singular_tasks: Sequence[Task] | None = None,
    out: Problem | None = None,
    constraints: Sequence[Task] = (),
    residual_damping: float = 0.0,
    wish: Callable[[Problem], np.ndarray] | None = None,
) -> Problem:
    """Assemble the tick's problem. Stateless: reads the configuration, tasks and limits.

    Checks come first (``dt``, a finite ``q``, every task bound and with a target, the
    limits built for this model), so a failure changes nothing.

    Args:
        configuration: Current configuration.
        tasks: Row tasks and diagonal tasks (``qpik.tasks``).
        damping: λ ≥ 0 or a :class:`~qpik.damping.DampingSchedule`.
        limits: Limits (``qpik.limits``): boxes, intersected by kind, and row limits
            (``G q̇ ≤ h``).
        dt: Control period (s).
        previous_command: The last tick's command (rad/s), for limits that use it;
            ``None`` means zeros.
        singular_tasks: The row tasks whose singular values the damping schedule reads
            (and :class:`~qpik.Solution` reports); default
            :func:`~qpik.layout.default_singular_tasks`.
        out: A problem returned by an earlier call with the *same* task list, to be
            overwritten (no allocation); ignored when it does not fit.
        constraints: Row tasks to be met exactly: their rows go to ``E q̇ = f``.
        residual_damping: μ ≥ 0 added to λ² (the Solver's curvature term, see
            :class:`~qpik.Solver`): ``D = (λ² + μ) I +`` the diagonal tasks.
        wish: The tick's wish from the problem's written ``A, b, D, E, f`` (the
            Solver's closed form), given to the row limits that
            ``RowLimit.uses_wish``; None: they get the previous
            command too.

    Returns:
        The problem (``out`` when it fitted).
    """
    if type(dt) is not float or not 0.0 < dt < math.inf:
        dt = check_dt(dt)
    qpos = configuration.data.qpos
    if not short_finite(qpos):
        raise InvalidValueError(f"configuration q is not finite: {qpos.tolist()}")
    model = configuration.model
    schedule = damping if isinstance(damping, DampingSchedule) else as_schedule(damping)
    layout = None if out is None else out.layout
    if layout is None or not layout.fits(model, tasks, limits, singular_tasks, constraints):
        layout = Layout(model, tasks, limits, singular_tasks, constraints)  # checks lists
        out = new_problem(layout)
    P = cast("Problem", out)  # None only with no layout, and then new_problem(...) above
    for t in layout.tasks:
        t.prepare(configuration)
    for t in layout.given_constraints:
        t.prepare(configuration)
    if previous_command is not None:
        check_previous(previous_command, model.nv)

    # Tasks -> stacked rows of A, b.
    for t, A_rows, b_rows in P.task_views:
        t.fill(configuration, dt, A_rows, b_rows)

    # Damping -> D = λ² I + diagonal tasks.
    _write_damping(P, layout, schedule, residual_damping)

    # Limits -> one box, by the priority of their kinds.
    prev = layout.zeros if previous_command is None else previous_command
    boxes = [limit.compute_box(configuration, dt, prev) for limit in layout.limits]
    intersect(boxes, P.lower, P.upper)
    P.boxes = boxes

    # Row limits -> G q̇ ≤ h; constraint tasks -> E q̇ = f.
    if P.row_views or P.constraint_views:
        write_rows(P, configuration, dt, prev, wish)
    return P


def _write_damping(P: Problem, layout: Layout, schedule: DampingSchedule, mu: float) -> None:
    """λ from the schedule (with the watched rows' singular values when it reads them),
    raised to ``sqrt(λ² + μ)``, and ``D = λ² I +`` the diagonal tasks, rewritten only
    when λ changed."""
    if schedule.needs_singular_values:
        if layout.monitored is None:
            P.svd = np.linalg.svd(P.A, full_matrices=False)
            P.singular_values = P.svd[1]
        else:
            P.svd = None
            P.singular_values = np.linalg.svd(P.A[layout.monitored], compute_uv=False)
        lam = float(schedule(P.singular_values))
    else:
        P.svd = P.singular_values = None
        lam = float(schedule(None))
    if mu > 0.0:
        lam = math.sqrt(lam * lam + mu)
    if lam != P.written_damping:  # D changes only with λ
        np.add(layout.diagonal, lam * lam, out=P.diag)
        P.written_damping = lam
    P.damping = lam


def write_rows(
    P: Problem,
    configuration: Configuration,
    dt: float,
    prev: np.ndarray,
    wish: Callable[[Problem], np.ndarray] | None,
    written: Sequence[object] = (),
) -> None:
    """The constraint tasks' ``E, f``, then the row limits' ``G, h`` (given ``prev``, or
    the tick's wish — ``P.wish``, computed once — for a limit that uses it; the limits
    in ``written`` have written theirs already, in compiled code), then a check that no
    row limit wrote a non-finite G or a NaN / −inf h."""
    for t, E_rows, f_rows in P.constraint_views:
        t.fill(configuration, dt, E_rows, f_rows)
    wished = None
    live: list[int] | None = []
    for limit, G_rows, h_rows, start in P.row_views:
        if not any(limit is w for w in written):
            given = prev
            if limit.uses_wish and wish is not None:
                if wished is None:  # A, b, D, E and f are written
                    wished = wish(P)
                given = wished
            limit.compute_rows(configuration, dt, given, G_rows, h_rows)
        if live is not None:
            rows = limit.live_rows()
            if rows is None:
                live = None
            elif start:
                live += [start + i for i in rows]
            else:
                live += rows
    P.live, P.wish = live, wished
    # build_problem's P has its layout
    if P.row_views and not rows_ok(P.G if cast("Layout", P.layout).check_G else None, P.h):
        raise_bad_rows(P.row_views)


def check_box(problem: Problem) -> None:
    """Raise when the problem's box has a NaN bound or a lower +inf / upper −inf (a
    limit's bad box), naming the limit. The Solver calls it where a command is made
    from the box without a checked QP answer (clip, scale, fallback); a QP answer on
    such a box fails the chain's check anyway."""
    # A lower +inf or upper −inf sums to NaN with a legitimate ∓inf: the sums catch all.
    if math.isnan(sum(problem.lower.tolist())) or math.isnan(sum(problem.upper.tolist())):
        limits = problem.layout.limits if problem.layout is not None else ()
        raise_bad_box(problem.boxes, limits)

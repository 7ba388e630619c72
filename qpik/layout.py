"""The layout of a tick's problem: what stays fixed from tick to tick for one task list
and one limit list — where each task's rows sit in ``A``, each row limit's in ``G`` and
each constraint task's in ``E``, the diagonal tasks' sum, the limits in priority order,
the watched rows — and the checks of those lists."""

from __future__ import annotations

from collections.abc import Sequence
from typing import cast

import mujoco
import numpy as np

from .exceptions import InvalidValueError
from .limits.base import BoxLimit
from .limits.handling import by_priority
from .limits.rows import RowLimit
from .tasks.base import DiagonalTask, Task, layout_epoch


class Layout:
    """What stays fixed from tick to tick for one task list and one limit list: where
    each task's rows sit, the diagonal tasks' sum, the limits in priority order, where
    each row limit's and constraint task's rows sit.

    Attributes:
        row_slices: Each row task's rows of ``A``, ``{task: slice}``, in order.
        diagonal: Sum of the diagonal tasks' D (``nv``).
        uniform_diagonal: No diagonal task: ``D = λ² I``.
        limits: The box limits in priority order (:func:`~qpik.limits.handling.by_priority`).
        row_limits: The row limits, ``{limit: slice of G}``, in the order given.
        constraints: The constraint tasks, ``{task: slice of E}``.
        row_names: A label per row of ``G`` (from each row limit's ``row_names``).
        monitored: Row indices of the tasks whose singularity the damping schedule
            and the diagnostics watch; ``None`` when they are all rows.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        tasks: Sequence[Task | DiagonalTask],
        limits: Sequence[BoxLimit | RowLimit] = (),
        singular_tasks: Sequence[Task] | None = None,
        constraints: Sequence[Task] = (),
    ):
        check_lists(tasks, limits, constraints)
        for limit in limits:
            limit.bind(model)
        nv = model.nv
        self.model = model
        self.tasks, self.given_limits = tuple(tasks), tuple(limits)
        self.given_constraints = tuple(constraints)
        self.given_singular = None if singular_tasks is None else tuple(singular_tasks)
        self.limits = by_priority([x for x in limits if isinstance(x, BoxLimit)])
        self.zeros = np.zeros(nv)
        self.zeros.setflags(write=False)
        self.nv = nv
        self.epoch = layout_epoch()
        self.row_slices = _stack([t for t in tasks if isinstance(t, Task)], lambda t: t.dim)
        self.m = sum(t.dim for t in self.row_slices)
        self.row_limits = _stack(
            [x for x in limits if isinstance(x, RowLimit)], lambda x: x.num_rows(model)
        )
        self.k = sum(sl.stop - sl.start for sl in self.row_limits.values())
        self.row_names = tuple(_row_labels(self.row_limits))
        self.check_G = not all(x.finite_rows for x in self.row_limits)
        self.constraints = _stack(list(constraints), lambda t: t.dim)
        self.p = sum(t.dim for t in self.constraints)
        self.diagonal = np.zeros(nv)
        for t in tasks:
            if isinstance(t, DiagonalTask):
                self.diagonal += t.diagonal(nv)
        self.uniform_diagonal = not np.any(self.diagonal)
        self._watch(tasks, singular_tasks)

    def _watch(self, tasks: Sequence, singular_tasks: Sequence[Task] | None) -> None:
        """The monitored rows: those of ``singular_tasks`` (default: the frame tasks)."""
        slices = self.row_slices
        watched = default_singular_tasks(tasks) if singular_tasks is None else singular_tasks
        for t in watched:
            if t not in slices:
                raise InvalidValueError(f"singular_tasks: {t!r} is not one of the row tasks")
        self.singular_tasks = tuple(watched)
        rows = [i for t in watched for i in range(slices[t].start, slices[t].stop)]
        if singular_tasks is not None and not rows:
            raise InvalidValueError(
                f"singular_tasks {list(singular_tasks)} have no rows to watch (give tasks "
                "with nonzero costs, or None for the frame tasks)"
            )
        self.monitored = None if rows == list(range(self.m)) else np.array(rows, dtype=int)

    def fits(
        self,
        model: mujoco.MjModel,
        tasks: Sequence,
        limits: Sequence,
        singular_tasks: Sequence | None,
        constraints: Sequence = (),
    ) -> bool:
        """Whether this layout still describes these arguments: the same model, the
        same tasks, limits and constraints in the same order, and no task's row count
        changed since.

        A Solver passes the very tuples the layout keeps (one identity test each); a
        list from elsewhere is compared item by item, so one changed in place between
        calls is noticed."""
        return (
            model is self.model
            and (tasks is self.tasks or tuple(tasks) == self.tasks)
            and (limits is self.given_limits or tuple(limits) == self.given_limits)
            and (
                constraints is self.given_constraints
                or tuple(constraints) == self.given_constraints
            )
            and (
                singular_tasks is self.given_singular
                or (singular_tasks is not None and tuple(singular_tasks) == self.given_singular)
            )
            and self.epoch == layout_epoch()
        )


def _stack(items: Sequence, count) -> dict:
    """``{item: slice}`` of consecutive rows, ``count(item)`` rows each."""
    row, slices = 0, {}
    for item in items:
        n = int(count(item))
        slices[item] = slice(row, row + n)
        row += n
    return slices


def _row_labels(row_limits: dict) -> list[str]:
    """Every row limit's labels in row order (checked: one per row)."""
    labels = []
    for limit, sl in row_limits.items():
        names = [str(n) for n in limit.row_names()]
        if len(names) != sl.stop - sl.start:
            raise InvalidValueError(
                f"{type(limit).__name__}.row_names() gave {len(names)} labels for "
                f"{sl.stop - sl.start} rows"
            )
        labels += names
    return labels


def check_lists(
    tasks: Sequence[object], limits: Sequence[object], constraints: Sequence[object] = ()
) -> None:
    """Raise unless ``tasks`` and ``constraints`` are qpik tasks (none twice, names
    unique), every constraint is a row task with an error to meet, and every limit is
    a qpik box or row limit, none twice (its rows have one place in the problem)."""
    check_tasks([*tasks, *constraints])
    for t in constraints:
        if not isinstance(t, Task) or getattr(t, "objective_only", False):
            raise InvalidValueError(
                f"constraints and primary tasks must be row tasks with an error to meet, got {t!r}"
            )
    for limit in limits:
        if not isinstance(limit, BoxLimit | RowLimit):
            raise InvalidValueError(
                f"not a qpik limit: {limit!r} (wrap mink limits in qpik.MinkLimit)"
            )
    if len({id(x) for x in limits}) != len(limits):
        twice = next(x for i, x in enumerate(limits) if any(x is y for y in limits[:i]))
        raise InvalidValueError(f"the same limit object appears twice in the limit list: {twice!r}")


def check_tasks(tasks: Sequence[object]) -> None:
    """Raise unless every item is a qpik task, none appears twice, and no two tasks
    share a name."""
    for t in tasks:
        if not isinstance(t, Task | DiagonalTask):
            raise InvalidValueError(f"not a qpik task: {t!r} (wrap mink tasks in MinkTask)")
    if len({id(t) for t in tasks}) != len(tasks):
        raise InvalidValueError("the same task object appears twice in the task list")
    names = [t.name for t in cast("Sequence[Task | DiagonalTask]", tasks) if t.name is not None]
    if len(names) != len(set(names)):
        repeated = sorted({n for n in names if names.count(n) > 1})
        raise InvalidValueError(f"task names must be unique; repeated: {repeated}")


def default_singular_tasks(tasks: Sequence[Task | DiagonalTask]) -> list[Task]:
    """The tasks whose Jacobian can become singular: those with ``can_be_singular``
    (frame tasks, mink tasks), or every row task if none has it."""
    rows = [t for t in tasks if isinstance(t, Task)]
    return [t for t in rows if t.can_be_singular] or rows

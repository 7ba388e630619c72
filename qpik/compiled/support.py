"""Which Solvers the compiled tick carries (no numba needed to ask)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, cast

import numpy as np

from ..backends.closed_form import TINY_DAMPING
from ..damping import ConstantDamping, DampingSchedule
from ..limits.acceleration_limit import AccelerationLimit
from ..limits.configuration_limit import ConfigurationLimit
from ..limits.rows import RowLimit
from ..limits.velocity_limit import VelocityLimit
from ..tasks.damping_task import DampingTask
from ..tasks.frame_task import FrameTask
from ..tasks.posture_task import PostureTask
from . import disabled_reason

if TYPE_CHECKING:
    from ..command import CommandStep
    from .tick import CompiledTick

TASKS = (FrameTask, PostureTask, DampingTask)
"""The task types the compiled tick computes (exactly these: a subclass may change them)."""
LIMITS = (VelocityLimit, ConfigurationLimit, AccelerationLimit)
"""The box limit types the compiled tick computes. Row limits of every type are carried:
the collision limits' rows in compiled code when they come before every other row
limit, and the other limits' rows (all of them, if a collision limit follows another
row limit) written by each limit (:meth:`~qpik.limits.rows.RowLimit.compute_rows`)
after the kernel; with other row limits, the reference's command step solves the tick
from the kernel's closed form."""


def unsupported(
    tasks: Sequence[object],
    limits: Sequence[object],
    schedule: DampingSchedule,
    constraints: Sequence[object],
    has_priority: bool,
    has_speed_scaling: bool,
    always_qp: bool,
) -> str | None:
    """What keeps a Solver with these parts on the reference path, or None."""
    for t in tasks:
        if type(t) not in TASKS:
            return f"task type {type(t).__name__} (compiled: {[c.__name__ for c in TASKS]})"
    for x in limits:
        if not isinstance(x, RowLimit) and type(x) not in LIMITS:
            return f"limit type {type(x).__name__} (compiled: {[c.__name__ for c in LIMITS]})"
    if constraints or has_priority:
        return "constraint tasks or strict priority"
    if has_speed_scaling:
        return "speed scaling"
    if always_qp:
        return "always_qp (a backend answer every tick)"
    if type(schedule) is not ConstantDamping:
        return f"damping schedule {type(schedule).__name__} (compiled: constant damping)"
    lam2 = schedule.lam * schedule.lam
    diagonal = lam2 + sum((t.diagonal(t.nv) for t in tasks if isinstance(t, DampingTask)), 0.0)
    if not np.all(diagonal > TINY_DAMPING):
        return f"damping λ² = {lam2:g} ≤ {TINY_DAMPING:g} on some joint (the closed form by SVD)"
    return None


def choose(
    tasks: tuple,
    limits: tuple,
    schedule: DampingSchedule,
    constraints: tuple,
    priority: object | None,
    speed_scaling: object | None,
    singular_tasks: tuple | None,
    step: CommandStep,
) -> tuple[CompiledTick | None, str]:
    """The compiled tick for a Solver of these parts and its path, ``"compiled"``, or
    None and ``"reference: <why>"`` when the compiled tick cannot carry them."""
    why = disabled_reason() or unsupported(
        tasks, limits, schedule, constraints, priority is not None, speed_scaling is not None,
        step.always_qp,
    )  # fmt: skip
    if why is not None:
        return None, f"reference: {why}"
    from .tick import CompiledTick  # numba's import, only when used

    return CompiledTick(
        tasks, limits, singular_tasks, step, cast(ConstantDamping, schedule)
    ), "compiled"

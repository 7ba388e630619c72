"""Following a path of target poses with a kinematic loop, many ticks in one call.

:func:`follow_path` runs, for each target ``T_k`` of a path (K × 4 × 4, m) and its
optional twist ``V_k`` (the feedforward), one tick of a kinematic loop:
``task.set_target(T_k, velocity=V_k)``, then :meth:`~qpik.Solver.solve_and_integrate`
— the Solver's command for the period ``dt`` and the step ``q ← q ⊕ q̇·dt`` of the
configuration. The answers are that loop's, float for float, tick for tick. On the
compiled path the ticks the compiled code settles run as spans of one compiled call
each, with no Python between them (no :class:`~qpik.Solution` is made for them); a
tick it does not settle (a QP for the backends, row limits other than collision
avoidance, the reference's own) runs as a whole tick, and the next span starts after
it. Use it
where the targets are known ahead: converting a Cartesian path into a joint one,
simulating a controller offline.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import mink
import numpy as np

from .batch.rows import pose_targets
from .command import LimitMode
from .configuration import Configuration
from .exceptions import InvalidValueError
from .solution import Status
from .solver import Solver
from .tasks.frame_task import FrameTask
from .validation import as_float_array, check_dt


@dataclass
class PathResult:
    """The ticks of :func:`follow_path`, a row per target.

    Attributes:
        q: (K × nq) the configuration after each tick's step (rad, m).
        qdot: (K × nv) each tick's command (rad/s).
        status: Each tick's :class:`~qpik.Status`, as its :class:`~qpik.Solution` says.
        compiled: (K,) whether the tick ran in a compiled span (else as a whole tick).
    """

    q: np.ndarray
    qdot: np.ndarray
    status: list[Status]
    compiled: np.ndarray


def follow_path(
    solver: Solver, configuration: Configuration, task: FrameTask, targets: object,
    dt: float, velocities: object = None,
) -> PathResult:  # fmt: skip
    """One tick of a kinematic loop per target of ``targets``:
    ``task.set_target(T_k, velocity=V_k)``, then ``solver.solve_and_integrate(
    configuration, dt)``. The answers and the state left (the configuration, the
    Solver's previous command and curvature term, the task's target) are that loop's,
    float for float; on the compiled path the ticks the compiled code settles run in
    spans of one compiled call each (module docstring).

    Args:
        solver: The Solver.
        configuration: The configuration the loop steps (its ``q`` moves).
        task: One of the Solver's frame tasks (or of its constraints or primary tasks):
            it gets each target in turn, and keeps the last.
        targets: K ≥ 1 poses: a K × 4 × 4 array (m) or a sequence of 4 × 4 arrays or
            ``mink.SE3``, all checked first, as ``set_target`` checks one.
        dt: The period of each tick (s).
        velocities: The targets' twists, K × 6 rows ``[v, ω]`` in the world frame (m/s,
            rad/s), the tasks' feedforward; None: resting targets.

    Raises:
        InvalidValueError: bad arguments, named, before any tick; then what the ticks
            raise (the ticks before the failing one stay taken).
    """
    if not isinstance(solver, Solver):
        raise InvalidValueError(f"solver must be a qpik.Solver, got {solver!r}")
    if not isinstance(configuration, Configuration):
        raise InvalidValueError(
            f"configuration must be a qpik.Configuration, got {configuration!r}"
        )
    own = (*solver.tasks, *solver.constraints)
    if not isinstance(task, FrameTask) or not any(t is task for t in own):
        raise InvalidValueError(f"task must be one of the Solver's frame tasks, got {task!r}")
    dt = check_dt(dt)
    if isinstance(targets, list | tuple):
        targets = [t.as_matrix() if isinstance(t, mink.SE3) else t for t in targets]
    T = as_float_array(targets, "targets", "K x 4 x 4 poses (m)")
    if T.ndim != 3 or T.shape[1:] != (4, 4) or not len(T):
        raise InvalidValueError(f"targets must be K x 4 x 4 poses (m), got shape {T.shape}")
    p, R = pose_targets(T)
    K, model = len(T), configuration.model
    V = _twists(velocities, K)
    out = (np.empty((K, model.nv)), np.empty((K, model.nq)), np.zeros(K, dtype=np.int64))
    qdot, q, codes = out
    status: list[Status | None] = [None] * K
    compiled = np.zeros(K, dtype=bool)
    spans = (p, R.reshape(K, 9), np.empty((0, 6)) if V is None else V)
    k = 0
    while k < K:
        task.set_target(T[k], None if V is None else V[k])  # tick k's, as the loop sets it
        j = solver._path_span(configuration, task, spans, k, dt, out)
        compiled[k:j] = True
        if j == K:
            break
        if j > k:
            task.set_target(T[j], None if V is None else V[j])  # tick j whole
        sol = solver.solve_and_integrate(configuration, dt)
        qdot[j], q[j], status[j] = sol.qdot, configuration.data.qpos, sol.status
        del sol  # none kept: the Solver need not copy it out before its next tick
        k = j + 1
    if compiled.any():  # the kernel's codes: the closed form, clipped or scaled, the box QP
        from .compiled.kernel import CHANGED

        changed = Status.CLIPPED if solver.limit_mode is LimitMode.CLIP else Status.SCALED
        for i in np.flatnonzero(compiled).tolist():
            status[i] = changed if codes[i] == CHANGED else Status.OPTIMAL
    if compiled[-1]:  # the task's own record of its target: the last one
        task.set_target(T[-1], None if V is None else V[-1])
    return PathResult(q, qdot, cast(list[Status], status), compiled)


def _twists(velocities: object, K: int) -> np.ndarray | None:
    """The K × 6 twists ``[v, ω]`` (m/s, rad/s), checked finite; None stays None."""
    if velocities is None:
        return None
    V = as_float_array(velocities, "velocities", "K x 6 twists [v, ω] (m/s, rad/s)")
    if V.shape != (K, 6):
        raise InvalidValueError(
            f"velocities must be K x 6 twists [v, ω] (m/s, rad/s) for the {K} targets, "
            f"got shape {V.shape}"
        )
    if not np.isfinite(V).all():
        i = int(np.flatnonzero(~np.isfinite(V).all(axis=1))[0])
        raise InvalidValueError(f"velocities[{i}] must be finite, got {V[i].tolist()}")
    return np.ascontiguousarray(V)

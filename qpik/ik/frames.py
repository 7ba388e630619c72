r"""Whole-configuration IK for several frames at once: a humanoid's feet where they
stand and a hand at its target, or both hands of a two-arm robot.

:func:`solve_ik_frames` is :func:`qpik.solve_ik`'s search with one FrameTask per frame,
their rows stacked in one damped Gauss–Newton step inside the joint ranges (the plain
iteration, :class:`~qpik.ik.iteration.SolverIteration`, which takes any joint types —
a floating base included); the Levenberg–Marquardt damping, the stall rule and the
restarts are :class:`~qpik.ik.IKTuning`'s, applied to the stacked error. An attempt
succeeds when *every* frame is within both tolerances; the result's errors are the
worst frame's. Restarts draw the joints that move one of the frames and keep the
others at the start (:func:`~qpik.ik.joints.held_qpos`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import reduce
from typing import Any

import mujoco
import numpy as np

from ..configuration import Configuration
from ..exceptions import InvalidValueError
from ..tasks import FrameTask
from ..validation import check_model
from .arguments import check_search, start_and_reference, target_pose
from .attempt import IKResult, Search
from .iteration import SolverIteration
from .joints import held_qpos
from .search import run_attempts, workspace
from .tuning import IKTuning


class _FramesSearch(Search):
    """:class:`~qpik.ik.attempt.Search` over several frames: the errors are the worst
    frame's, the weighted error the stacked one's norm."""

    def __init__(self, iteration, tasks, position_only, tolerances, collisions, tuning):
        super().__init__(iteration, tasks[0], position_only[0], tolerances, collisions, tuning)
        self._compiled = None  # the compiled attempt is the one-frame search's
        self._spans = []
        start = 0
        for task, only in zip(tasks, position_only):
            self._spans.append((start, task.weights, only))
            start += task.dim

    def errors(self, weighted: np.ndarray) -> tuple[float, float, float]:
        ep = er = 0.0
        for start, weights, only in self._spans:
            e = weighted[start : start + len(weights)] / weights
            ep = max(ep, math.sqrt(float(e[:3] @ e[:3])))
            if not only:
                er = max(er, math.sqrt(float(e[3:] @ e[3:])))
        return ep, er, math.sqrt(float(weighted @ weighted))


def solve_ik_frames(
    model: mujoco.MjModel,
    targets: Mapping[Any, object],
    *,
    q0: np.ndarray | None = None,
    posture: np.ndarray | None = None,
    position_tolerance: float = 1e-4,
    orientation_tolerance: float = 1e-3,
    max_iterations: int = 100,
    restarts: int = 50,
    seed: int = 0,
    check_collisions: bool = False,
    tuning: IKTuning | None = None,
) -> IKResult:
    """A configuration putting every frame of ``targets`` at its target (module
    docstring).

    Args:
        model: The model (any joints, a floating base included).
        targets: ``{frame: target}``: a frame is a site name or a ``(name, type)`` pair
            (type ``"site"``, ``"body"`` or ``"geom"``); a target a 4×4 pose or a
            ``mink.SE3`` (m), or a 3-vector (m) for the position only.
        q0, posture: As for :func:`qpik.solve_ik` (the first attempt's start; the
            configuration restarts keep the other joints at and solutions are near).
        position_tolerance, orientation_tolerance: Per frame, m and rad.
        max_iterations, restarts, seed, check_collisions, tuning: As for
            :func:`qpik.solve_ik`.

    Returns:
        An :class:`~qpik.IKResult` whose errors are the worst frame's.

    Raises:
        InvalidValueError, InvalidFrameError: bad input, named (an unreachable target
            is a result with ``success=False``, not an error).
    """
    check_model(model, "solve_ik_frames")
    if not isinstance(targets, Mapping) or not targets:
        raise InvalidValueError(
            f"targets must be a non-empty mapping {{frame: target}}, got {targets!r}"
        )
    tolerances, budget, tuning = check_search(
        (position_tolerance, orientation_tolerance),
        (max_iterations, restarts, seed, 1),
        check_collisions,
        tuning,
    )
    frames = [_frame(key) for key in targets]
    tasks, position_only = [], []
    for (name, kind), target in zip(frames, targets.values()):
        T, only = target_pose(target)
        task = FrameTask(name, kind, orientation_cost=0.0 if only else 1.0, gain=1.0, model=model)
        task.set_target(T)
        tasks.append(task)
        position_only.append(only)
    ws = workspace(model)
    start, reference = start_and_reference(model, q0, posture, None, ws.ranges)
    iteration = SolverIteration(Configuration(model), tasks, tuning.range_gain)
    search = _FramesSearch(iteration, tasks, position_only, tolerances, check_collisions, tuning)
    held = reduce(np.intersect1d, [held_qpos(model, name, kind) for name, kind in frames])
    return run_attempts(search, ws, start, reference, held, *budget)


def _frame(key: object) -> tuple[str, str]:
    """``(name, type)`` of a ``targets`` key: a site name or a ``(name, type)`` pair."""
    if isinstance(key, str):
        return key, "site"
    if isinstance(key, tuple) and len(key) == 2 and all(isinstance(k, str) for k in key):
        return key[0], key[1]
    raise InvalidValueError(
        f"a frame of targets is a site name or a (name, type) pair, got {key!r}"
    )

"""Strict priority in two levels (``Solver(primary=...)``): the primary tasks first, on
their own, then the other tasks in what they leave.

Level 1 is a Solver of the primary tasks with every limit and the same constraints;
:class:`StrictPriority` runs it each tick, writes the level-2 equality rows that keep
the primary tasks' velocity as level 1 achieved it, and carries level 1's status into
the tick's when level 2 was plainly optimal.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol, cast

import numpy as np

from .command import Command
from .configuration import Configuration
from .problem import Layout, Problem
from .solution import Solution, Status
from .tasks.base import Task


class _Level(Protocol):
    """What a level needs of a Solver."""

    previous_command: np.ndarray | None

    @property
    def problem(self) -> Problem | None: ...

    def solve(self, configuration: Configuration, dt: float) -> Solution: ...

    def reset(self) -> None: ...


class StrictPriority:
    """Level 1 of a two-level solve.

    Args:
        level1: The Solver of the primary tasks (same limits, constraints, backend).
        first_primary: The first primary task: level 2's rows of ``E`` from its rows on
            are the primary tasks' (``Layout.constraints``).
        own_wish: Level 2's wish when level 1 computed none.
    """

    def __init__(
        self,
        level1: _Level,
        first_primary: Task,
        own_wish: Callable[[Problem], np.ndarray],
    ):
        self.level1 = level1
        self._first = first_primary
        self._own_wish = own_wish

    def solve(self, configuration: Configuration, dt: float, prev: np.ndarray | None) -> Solution:
        """Level 1's tick, from the same previous command as level 2's."""
        self.level1.previous_command = prev
        return self.level1.solve(configuration, dt)

    def wish(self, P: Problem) -> np.ndarray:
        """Level 2's wish: level 1's, so that the row limits that lay their rows around
        it write the same rows in both levels (and level 1's command meets level 2's)."""
        problem = self.level1.problem
        if problem is not None and problem.wish is not None:
            return problem.wish
        return self._own_wish(P)

    def hold(self, P: Problem, level1: Solution) -> None:
        """Set level 2's primary rows to ``E q̇ = E q̇₁`` (the velocity level 1 achieved)."""
        held = slice(cast("Layout", P.layout).constraints[self._first].start, None)
        np.dot(P.E[held], level1.qdot, out=P.f[held])

    @staticmethod
    def merge(command: Command, level1: Solution) -> Command:
        """The tick's command: level 2's, with level 1's status and reason when level 1
        was not optimal (fallback, inaccurate) and level 2 was."""
        if level1.status != Status.OPTIMAL and command.status == Status.OPTIMAL:
            return command._replace(status=level1.status, reason=f"primary level: {level1.reason}")
        return command

    def reset(self) -> None:
        self.level1.reset()

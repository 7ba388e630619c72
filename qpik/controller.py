"""The tick loop: solve → apply to a plant → telemetry.

A :class:`Controller` owns a solver, the configuration it reads, a control period and
a :class:`Plant` that turns each command into motion. :class:`KinematicPlant`
integrates ``q ← q ⊕ qdot·dt`` (a perfect inner servo); a plant that steps MuJoCo
physics with a joint servo plugs in at the same seam.

Use::

    ctrl = qpik.Controller(solver, configuration, dt=0.002)
    for k in range(1000):
        task.set_target(T_world_target(k * ctrl.dt))
        sol = ctrl.step()

or ``ctrl.run(1000, before_tick=set_targets)`` with listeners for telemetry.
"""

from __future__ import annotations

import abc
from collections.abc import Callable, Mapping
from typing import NamedTuple

import numpy as np

from .configuration import Configuration
from .exceptions import InvalidValueError
from .kinematic_step import KinematicStep
from .solution import Solution
from .solver import Solver
from .tasks.base import DiagonalTask, Task
from .validation import check_dt

MAX_DT = 1.0
"""The longest control period a Controller takes, in s. A velocity command held for
more than a second is not feedback, and an unbounded one overflows the integration."""


class Plant(abc.ABC):
    """What a command acts on. After :meth:`apply`, ``configuration`` holds the new
    joint positions (and their forward kinematics)."""

    @abc.abstractmethod
    def apply(self, configuration: Configuration, qdot: np.ndarray, dt: float) -> None:
        """Carry out the joint velocity command ``qdot`` (rad/s) for ``dt`` seconds."""

    def reset(self, configuration: Configuration) -> None:  # noqa: B027 - optional hook
        """Bring the plant's own state (if any) to ``configuration``."""


class KinematicPlant(Plant):
    """``q ← q ⊕ qdot·dt`` (``mj_integratePos``), then forward kinematics: the
    :class:`~qpik.kinematic_step.KinematicStep`, compiled on the compiled path. A
    :class:`Controller` with this plant (the class itself) asks its Solver for the tick
    and the step in one call (:meth:`~qpik.Solver.solve_and_integrate`): the same
    floats, without the round trips between them."""

    def __init__(self) -> None:
        self._step = KinematicStep()

    def apply(self, configuration: Configuration, qdot: np.ndarray, dt: float) -> None:
        self._step(configuration, qdot, dt)


class Tick(NamedTuple):
    """One tick as listeners see it.

    Attributes:
        index: Tick number k (0 for the first tick of the controller).
        time: t = k·dt at the start of the tick (s).
        q: Joint positions at the start of the tick (a copy; rad, m).
        solution: The tick's :class:`~qpik.Solution` (``qdot`` was then applied).
        configuration: The configuration after the tick (live, not a copy).
    """

    index: int  # type: ignore[assignment]  # a public field: shadows tuple.index, by design
    time: float
    q: np.ndarray
    solution: Solution
    configuration: Configuration


class Controller:
    """A solver, a configuration, a period and a plant, stepped tick by tick.

    Args:
        solver: The per-tick solver.
        configuration: The configuration the solver reads and the plant updates.
        dt: Control period (s), at most :data:`~qpik.controller.MAX_DT`.
        plant: Default :class:`KinematicPlant`.
        tasks: Tasks by name, for scripts (default: the solver's named tasks).
    """

    def __init__(
        self,
        solver: Solver,
        configuration: Configuration,
        dt: float,
        plant: Plant | None = None,
        tasks: Mapping[str, Task | DiagonalTask] | None = None,
    ):
        self.solver = solver
        self.configuration = configuration
        self.dt = check_dt(dt)
        if self.dt > MAX_DT:
            raise InvalidValueError(f"dt must be <= {MAX_DT:g} s for a controller, got {dt!r}")
        self.plant = KinematicPlant() if plant is None else plant
        if tasks is None:
            tasks = {t.name: t for t in solver.tasks if t.name is not None}
        self.tasks = dict(tasks)
        self.listeners: list[Callable[[Tick], object]] = []
        self.ticks = 0

    @property
    def model(self):
        """The MuJoCo model."""
        return self.configuration.model

    @property
    def time(self) -> float:
        """Time of the next tick, t = k·dt (s)."""
        return self.ticks * self.dt

    def step(self) -> Solution:
        """One tick: solve, apply the command to the plant, tell the listeners."""
        if self.listeners:
            return self._step_and_tell()
        sol = self._solve_and_apply()
        self.ticks += 1
        return sol

    def _solve_and_apply(self) -> Solution:
        """Solve, then apply; if the plant fails, the solver's previous command goes
        back to the last one carried out (a limit on the change of command reads it)."""
        if self._one_call():  # which restores the previous command itself
            return self.solver.solve_and_integrate(self.configuration, self.dt)
        before = self.solver.previous_command
        sol = self.solver.solve(self.configuration, self.dt)
        try:
            self.plant.apply(self.configuration, sol.qdot, self.dt)
        except BaseException:
            self.solver.previous_command = before
            raise
        return sol

    def _one_call(self) -> bool:
        """Whether the tick and the plant's step run as one call: the KinematicPlant
        itself with its own ``apply``, and the Solver's own ``solve`` (not one a
        subclass or the instance replaced, which the tick must call)."""
        solver, plant = self.solver, self.plant
        return (
            type(plant) is KinematicPlant
            and "apply" not in vars(plant)
            and type(solver).solve is Solver.solve
            and "solve" not in vars(solver)
        )

    def _step_and_tell(self) -> Solution:
        q = self.configuration.data.qpos.copy()
        sol = self._solve_and_apply()
        tick = Tick(self.ticks, self.ticks * self.dt, q, sol, self.configuration)
        self.ticks += 1  # the tick happened, whatever a listener does with it
        for listener in self.listeners:
            listener(tick)
        return sol

    def run(
        self,
        ticks: int,
        before_tick: Callable[[Controller], None] | None = None,
    ) -> Solution | None:
        """``ticks`` ticks; ``before_tick(controller)`` runs before each (set targets
        there, reading ``controller.time``). Returns the last solution."""
        if isinstance(ticks, bool) or not isinstance(ticks, int | np.integer) or ticks < 0:
            raise InvalidValueError(f"ticks must be a whole number >= 0, got {ticks!r}")
        sol = None
        for _ in range(int(ticks)):
            sol = None  # not kept through the next tick: it need not copy its arrays
            if before_tick is not None:
                before_tick(self)
            sol = self.step()
        return sol

    def reset(self, q: np.ndarray | None = None) -> None:
        """Back to tick 0: optionally set ``q``, reset the plant and the solver's state."""
        if q is not None:
            self.configuration.update(q)
        self.plant.reset(self.configuration)
        self.solver.reset()
        self.ticks = 0

    def __repr__(self) -> str:
        return (
            f"Controller(dt={self.dt}, plant={type(self.plant).__name__}, solver={self.solver!r})"
        )


class Recorder:
    """A listener that keeps per-tick arrays: time, q before the tick, qdot, λ, status.

    Add ``fields`` ``{name: function(tick) -> array or number}`` for more (e.g. a frame
    position); :meth:`arrays` stacks everything.
    """

    def __init__(self, fields: Mapping[str, Callable[[Tick], object]] | None = None):
        self.fields = dict(fields or {})
        self._rows: dict[str, list] = {
            k: [] for k in ("t", "q", "qdot", "damping", "status", *self.fields)
        }

    def __call__(self, tick: Tick) -> None:
        rows = self._rows
        rows["t"].append(tick.time)
        rows["q"].append(tick.q)
        rows["qdot"].append(tick.solution.qdot)
        rows["damping"].append(tick.solution.damping)
        rows["status"].append(tick.solution.status.value)
        for name, fn in self.fields.items():
            rows[name].append(fn(tick))

    def __len__(self) -> int:
        return len(self._rows["t"])

    def arrays(self) -> dict[str, np.ndarray]:
        """Each field stacked over the ticks recorded (first axis: tick)."""
        return {k: np.array(v) for k, v in self._rows.items()}


__all__ = ["Controller", "KinematicPlant", "Plant", "Recorder", "Tick"]

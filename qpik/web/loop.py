"""The controller thread: one :class:`~qpik.Controller` ticked at its own rate.

Everything the page changes goes through this object, under one lock, between ticks:
a new target (applied at the start of the next tick), new settings (a new controller
built from the description first, then swapped in with the arm's joint positions and
the target carried over), reset to home. A tick whose solve fails (a
:class:`~qpik.SolverError`, a non-finite problem) applies no command — the arm holds
still — and leaves its message in :attr:`ControllerLoop.fault` until a tick succeeds.
"""

from __future__ import annotations

import logging
import threading
import time
import traceback
from collections.abc import Mapping
from math import nan
from typing import Any, NamedTuple, cast

import mink
import mujoco
import numpy as np

from ..controller import Controller
from ..controller_file import load_controller
from ..exceptions import InvalidValueError, QpikError
from ..pose import checked_pose
from ..solution import Solution
from ..solver import Solver
from ..tasks import FrameTask
from .settings import Settings, describe, read_settings, tool_name

log = logging.getLogger(__name__)

BEHIND_S = 0.1
"""When the thread falls this far behind its schedule (s), it starts a new schedule
instead of running the missed ticks back to back."""


class Snapshot(NamedTuple):
    """The loop's state at one instant, for the display (copies).

    Attributes:
        q: Joint positions (rad, m).
        solution: The last successful tick's solution, or None.
        fault: Why the last tick applied no command ("" when it did).
        ticks: Ticks attempted so far (failed ones included).
        tick_us: Duration of the last tick's solve and integration (µs).
        position_error: ‖p_target − p_tool‖ (m).
        orientation_error: Angle of R_toolᵀ R_target (rad); NaN for a position-only
            tool task.
    """

    q: np.ndarray
    solution: Solution | None
    fault: str
    ticks: int
    tick_us: float
    position_error: float
    orientation_error: float


PHYSICS_DT = 0.0005
"""s: the physics step of ``dynamics=True`` (2 kHz under a 500 Hz controller)."""


class ControllerLoop:
    """A controller built from ``description`` (the mapping of a TOML controller
    file, see :mod:`qpik.controller_file`), ticked by :meth:`tick` or by a thread.

    Args:
        description: The controller description; its first FrameTask is the tool the
            target drives.
        model: Use this model instead of loading the description's ``scene``.
        dynamics: Run the arm in MuJoCo physics under the joint servo
            (:class:`~qpik.PhysicsPlant`, default gains, g(q) compensated,
            physics at ``PHYSICS_DT``) instead of integrating q̇; the plant and
            its state are kept across rebuilds.

    Raises:
        ConfigError: the description is wrong (the message names the key).
    """

    def __init__(
        self,
        description: Mapping[str, Any],
        model: mujoco.MjModel | None = None,
        dynamics: bool = False,
    ):
        self._description = dict(description)
        self.tool_name = tool_name(description)
        self._settings = read_settings(description)
        self._controller = load_controller(describe(description, self._settings), model=model)
        self._plant = _physics_plant(self._controller) if dynamics else None
        if self._plant is not None:
            self._controller.plant = self._plant
        if not isinstance(self._controller.tasks.get(self.tool_name), FrameTask):
            raise InvalidValueError(f"task {self.tool_name!r} is not a FrameTask")
        self._home = self._controller.configuration.q.copy()
        self._lock = threading.Lock()
        self._pending: np.ndarray | None = None
        self._last: Solution | None = None
        self._fault = ""
        self._ticks = 0
        self._tick_us = 0.0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # -- what the page reads ------------------------------------------------------
    @property
    def model(self) -> mujoco.MjModel:
        """The MuJoCo model."""
        return self._controller.model

    @property
    def controller(self) -> Controller:
        """The running controller (replaced by :meth:`apply`)."""
        return self._controller

    @property
    def solver(self) -> Solver:
        """The running controller's solver."""
        return self._controller.solver

    @property
    def settings(self) -> Settings:
        """The settings the running controller was built with."""
        return self._settings

    @property
    def dt(self) -> float:
        """The control period in s; the thread ticks at 1/dt Hz."""
        return self._controller.dt

    @property
    def fault(self) -> str:
        """Why the last tick applied no command, or ""."""
        return self._fault

    @property
    def ticks(self) -> int:
        """Ticks attempted so far."""
        return self._ticks

    @property
    def home(self) -> np.ndarray:
        """Joint positions of the start configuration (rad, m)."""
        return self._home.copy()

    def tool_pose(self, q: np.ndarray | None = None) -> np.ndarray:
        """``T_world_tool`` (4×4, m) now, or at joint positions ``q``."""
        with self._lock:
            tool = self._tool()
            cfg = self._controller.configuration
            if q is None:
                return cfg.get_transform_frame_to_world(
                    tool.frame_name, tool.frame_type
                ).as_matrix()
            saved = cfg.q.copy()
            cfg.update(q)
            try:
                return cfg.get_transform_frame_to_world(
                    tool.frame_name, tool.frame_type
                ).as_matrix()
            finally:
                cfg.update(saved)

    def target_pose(self) -> np.ndarray:
        """``T_world_target`` (4×4, m): the pending target, else the tool task's."""
        with self._lock:
            if self._pending is not None:
                return self._pending.copy()
            return cast(mink.SE3, self._tool().target).as_matrix()

    def snapshot(self) -> Snapshot:
        """Copies of the state, and the tool's errors (m, rad)."""
        with self._lock:
            tool = self._tool()
            cfg = self._controller.configuration
            T_world_tool = cfg.get_transform_frame_to_world(tool.frame_name, tool.frame_type)
            T_world_target = cast(mink.SE3, tool.target)  # set by load_controller
            if self._last is not None:  # read by the page's thread: its own arrays
                self._last.detach()
            return Snapshot(
                cfg.q.copy(),
                self._last,
                self._fault,
                self._ticks,
                self._tick_us,
                float(np.linalg.norm(T_world_target.translation() - T_world_tool.translation())),
                _angle(T_world_tool, T_world_target) if np.any(tool.orientation_cost) else nan,
            )

    # -- what the page changes ----------------------------------------------------
    def set_target(self, T_world_target: np.ndarray) -> None:
        """The tool's target pose (4×4, m), used from the next tick on.

        Raises:
            InvalidValueError: not a finite rigid transform.
        """
        R, p = checked_pose(T_world_target, "T_world_target")
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, p
        with self._lock:
            self._pending = T

    def apply(self, settings: Settings) -> None:
        """Run with ``settings`` from the next tick on: a new controller from the
        description, the arm's joint positions and target carried over.

        Raises:
            ConfigError: a value the description refuses; nothing changes then.
        """
        controller = load_controller(describe(self._description, settings), model=self.model)
        with self._lock:
            controller.configuration.update(self._controller.configuration.q)
            tool = cast(FrameTask, controller.tasks[self.tool_name])  # as the description's
            tool.set_target(cast(mink.SE3, self._tool().target))
            if self._plant is None:
                controller.reset()
            else:  # the same simulated arm, its state as it is
                controller.plant = self._plant
                controller.solver.reset()
            self._controller = controller
            self._settings = settings

    def reset_home(self) -> None:
        """Arm and target back to the start configuration; the solver's state cleared."""
        with self._lock:
            self._controller.reset(self._home)
            tool = self._tool()
            tool.set_target_from_configuration(self._controller.configuration)
            self._pending = None
            self._last, self._fault = None, ""

    # -- one tick, and the thread ---------------------------------------------------
    def tick(self) -> Solution | None:
        """One control tick (the pending target first). Returns its solution, or None
        when the solve failed and the arm held still (see :attr:`fault`)."""
        with self._lock:
            if self._pending is not None:
                self._tool().set_target(self._pending)
                self._pending = None
            start = time.perf_counter()
            try:
                sol = self._controller.step()
            except QpikError as exc:
                sol, self._fault = None, f"{type(exc).__name__}: {exc}"
            else:
                self._last, self._fault = sol, ""
            self._tick_us = (time.perf_counter() - start) * 1e6
            self._ticks += 1
            return sol

    def start(self) -> None:
        """Tick in a background thread at 1/dt Hz until :meth:`stop`."""
        if self._thread is not None:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="qpik-controller", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        """Stop the thread (waits at most ``timeout`` s for the tick in progress)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
            self._thread = None

    @property
    def running(self) -> bool:
        """Whether the thread is ticking."""
        return self._thread is not None and self._thread.is_alive()

    def _run(self) -> None:
        period = self.dt
        due = time.perf_counter()
        while not self._stop.is_set():
            try:
                self.tick()
            except Exception:  # a bug must not kill teleop silently: show it, log it, hold still
                fault = "internal error: " + traceback.format_exc(limit=3)
                with self._lock:
                    new, self._fault = fault != self._fault, fault
                if new:  # once per distinct failure, not at the control rate
                    log.error("the teleop controller's tick failed: %s", fault)
            due += period
            delay = due - time.perf_counter()
            if delay > 0.0:
                self._stop.wait(delay)
            elif delay < -BEHIND_S:
                due = time.perf_counter()

    def _tool(self) -> FrameTask:
        return cast(FrameTask, self._controller.tasks[self.tool_name])  # checked in __init__


def _physics_plant(controller: Controller):
    """A physics plant for ``controller``'s arm: a copy of its model stepped at
    ``PHYSICS_DT`` (the control period must be a whole multiple of it)."""
    import copy

    from ..servo import JointServo, PhysicsPlant

    model = copy.deepcopy(controller.model)
    model.opt.timestep = PHYSICS_DT
    plant = PhysicsPlant(JointServo(model))
    plant.steps_per_period(controller.dt)  # a dt that is no multiple raises here
    plant.reset(controller.configuration)
    return plant


def _angle(T_world_a: mink.SE3, T_world_b: mink.SE3) -> float:
    """Angle of the rotation between two poses' orientations (rad)."""
    return float(np.linalg.norm((T_world_a.rotation().inverse() @ T_world_b.rotation()).log()))

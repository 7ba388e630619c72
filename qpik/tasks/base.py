"""Task interface: every task adds ``½‖W (J qdot − v*)‖²`` to the one problem."""

from __future__ import annotations

import abc

import mujoco
import numpy as np

from ..configuration import Configuration
from ..validation import check_scalar

_epoch = [0]


def layout_epoch() -> int:
    """A counter that moves whenever any task changes its number of rows."""
    return _epoch[0]


def layout_changed() -> None:
    """Tell every problem layout that a task's row count changed (rebuild on next use)."""
    _epoch[0] += 1


class Task(abc.ABC):
    r"""A weighted least-squares objective on the joint velocity.

    A task with error :math:`e(q)` (dimension :attr:`dim`), Jacobian
    :math:`J(q) = -\partial e/\partial q` (so that :math:`\dot e = \dot x_d - J\dot q`
    for a target moving at :math:`\dot x_d`), gain :math:`K` (1/s) and weights
    :math:`W = \mathrm{diag}(w)` contributes

    .. math::  \tfrac12 \| W (J \dot q - v^*) \|^2, \qquad v^* = \dot x_d + K e(q),

    so that, when it is met exactly, the error obeys :math:`\dot e = -K e`.

    A new task writes :meth:`compute_error`, :meth:`compute_jacobian` and
    :attr:`weights` (and :meth:`compute_feedforward` if its target moves); the default
    :meth:`fill` stacks them. Rows with zero weight are dropped by the tasks that have
    them, so a position-only frame task has exactly the three translational rows.

    Args:
        gain: K ≥ 0 in 1/s (every qpik task defaults to 1 /s).
        name: Optional name (diagnostics per task, controllers built from files).
    """

    dim: int = 0
    """Number of rows this task contributes."""
    can_be_singular: bool = False
    """Whether the task's Jacobian can lose rank as the arm moves (frame tasks can; a
    posture task, J = I, cannot). Adaptive damping and the singularity diagnostics
    watch these tasks by default."""

    def __init__(self, gain: float = 1.0, name: str | None = None):
        self._gain = check_scalar(gain, "gain")
        self.name = None if name is None else str(name)

    @property
    def gain(self) -> float:
        """K in 1/s (settable; checked)."""
        return self._gain

    @gain.setter
    def gain(self, value: float) -> None:
        self._gain = check_scalar(value, "gain")

    @property
    @abc.abstractmethod
    def weights(self) -> np.ndarray:
        """Per-row weights w of the kept rows (``dim``), W = diag(w)."""

    def bind(self, model: mujoco.MjModel) -> None:  # noqa: B027 - optional hook
        """Resolve names against ``model``; raise a QpikError if one is unknown."""

    def prepare(self, configuration: Configuration) -> None:
        """Called before every solve, before any state changes: bind and check."""
        self.bind(configuration.model)

    @abc.abstractmethod
    def compute_error(self, configuration: Configuration) -> np.ndarray:
        """Task error :math:`e(q)` (kept rows only)."""

    @abc.abstractmethod
    def compute_jacobian(self, configuration: Configuration) -> np.ndarray:
        r"""Task Jacobian :math:`J = -\partial e / \partial q` (kept rows, ``dim×nv``)."""

    def compute_feedforward(self, configuration: Configuration) -> np.ndarray | None:
        r"""Feedforward :math:`\dot x_d` in task coordinates (kept rows), or None (a
        resting target)."""
        return None

    def fill(self, configuration: Configuration, dt: float, A: np.ndarray, b: np.ndarray) -> None:
        r"""Write :math:`W J` into ``A`` (``dim×nv``) and :math:`W v^*` into ``b``.

        This is the reference version; tasks that run every tick may override it with
        a fast path that a test holds equal to this one.
        """
        w = self.weights
        np.multiply(self.compute_jacobian(configuration), w[:, None], out=A)
        v = self._gain * self.compute_error(configuration)
        ff = self.compute_feedforward(configuration)
        if ff is not None:
            v = v + ff
        np.multiply(v, w, out=b)

    def _label(self) -> str:
        return self.name or type(self).__name__


class DiagonalTask(abc.ABC):
    r"""A task whose whole contribution is a diagonal term :math:`\tfrac12 \dot q^T D \dot q`.

    Such terms are kept apart from the stacked rows so that the singularity
    diagnostics (σ_min, manipulability) describe the task Jacobians alone.
    """

    dim: int = 0
    name: str | None = None

    def bind(self, model: mujoco.MjModel) -> None:  # noqa: B027 - optional hook
        """Check that the task was built for a model of the same size."""

    def prepare(self, configuration: Configuration) -> None:
        """Called before every solve, before any state changes."""
        self.bind(configuration.model)

    @abc.abstractmethod
    def diagonal(self, nv: int) -> np.ndarray:
        """The diagonal :math:`D` (``nv``), in (task units)² per (rad/s)²."""

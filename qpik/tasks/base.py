"""Task interface: every task adds ``½‖W (J qdot − v*)‖²`` to the one problem."""

from __future__ import annotations

import abc

import mujoco
import numpy as np

from ..configuration import Configuration


class Task(abc.ABC):
    r"""A weighted least-squares objective on the joint velocity.

    A task with error :math:`e(q)` (dimension :attr:`dim`), Jacobian
    :math:`J(q) = -\partial e/\partial q` (so that :math:`\dot e = \dot x_d - J\dot q`
    for a target moving at :math:`\dot x_d`), gain :math:`K` (1/s) and weights
    :math:`W = \mathrm{diag}(w)` contributes

    .. math::  \tfrac12 \| W (J \dot q - v^*) \|^2, \qquad v^* = \dot x_d + K e(q),

    so that, when it is met exactly, the error obeys :math:`\dot e = -K e`.
    Subclasses write :math:`W J` and :math:`W v^*` into rows of the stacked problem
    (:meth:`fill`); rows with zero weight are dropped, so a position-only frame task
    has exactly the three rows of the translational Jacobian.
    """

    dim: int = 0
    """Number of rows this task contributes."""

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

    @abc.abstractmethod
    def fill(self, configuration: Configuration, dt: float, A: np.ndarray, b: np.ndarray) -> None:
        """Write :math:`W J` into ``A`` (``dim×nv``) and :math:`W v^*` into ``b``."""


class DiagonalTask(abc.ABC):
    r"""A task whose whole contribution is a diagonal term :math:`\tfrac12 \dot q^T D \dot q`.

    Such terms are kept apart from the stacked rows so that the singularity
    diagnostics (σ_min, manipulability) describe the task Jacobian alone.
    """

    dim: int = 0

    def bind(self, model: mujoco.MjModel) -> None:  # noqa: B027 - optional hook
        """Check that the task was built for a model of the same size."""

    def prepare(self, configuration: Configuration) -> None:
        """Called before every solve, before any state changes."""
        self.bind(configuration.model)

    @abc.abstractmethod
    def diagonal(self, nv: int) -> np.ndarray:
        """The diagonal :math:`D` (``nv``), in (task units)² per (rad/s)²."""

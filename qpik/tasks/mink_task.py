"""Use any mink task (ComTask, RelativeFrameTask, ...) inside a qpik Solver."""

from __future__ import annotations

import mink
import numpy as np

from ..configuration import Configuration
from ..exceptions import InvalidValueError, QpikError
from .base import Task


class MinkTask(Task):
    r"""Adapter from mink's displacement form to qpik's velocity form.

    A mink task with error :math:`e_m(q)`, Jacobian :math:`J_m = \partial e_m/\partial q`
    and cost :math:`w` enters as qpik's error :math:`e = -e_m`, Jacobian
    :math:`J = J_m`, weights :math:`w`: the rows :math:`w (J_m \dot q + K e_m)` with
    qpik's gain K in 1/s — like every qpik task, **K defaults to 1 /s**, and mink's own
    ``task.gain`` is not used. mink asks for :math:`J_m \Delta q = -\alpha e_m` with
    :math:`\Delta q = \dot q\,dt`, so ``gain = task.gain / dt`` reproduces
    ``mink.solve_ik`` exactly (mink's ``damping`` is qpik's λ²; mink's
    Levenberg–Marquardt term ``lm_damping`` is not carried over).

    Args:
        task: A ``mink.Task`` (anything with ``compute_error``/``compute_jacobian``
            and ``cost``).
        gain: K ≥ 0 in 1/s.
        name: Optional task name.
        can_be_singular: Whether adaptive damping and the diagnostics watch it; default
            True except for mink's ``PostureTask`` and ``DampingTask`` (J = I).
    """

    def __init__(
        self,
        task: mink.Task,
        gain: float = 1.0,
        name: str | None = None,
        can_be_singular: bool | None = None,
    ):
        if not (hasattr(task, "compute_error") and hasattr(task, "compute_jacobian")):
            raise InvalidValueError(
                f"MinkTask needs a mink.Task with compute_error/compute_jacobian, got {task!r}"
            )
        super().__init__(gain, name)
        self.task = task
        if can_be_singular is None:
            can_be_singular = not isinstance(task, mink.PostureTask | mink.DampingTask)
        if not isinstance(can_be_singular, bool):
            raise InvalidValueError(
                f"can_be_singular must be True, False or None, got {can_be_singular!r}"
            )
        self.can_be_singular = can_be_singular
        cost = np.atleast_1d(np.asarray(task.cost, dtype=float))
        self.dim = len(cost)
        self._cost = cost

    @property
    def weights(self) -> np.ndarray:
        """The mink task's ``cost`` per row."""
        return self._cost.copy()

    def _call(self, method: str, configuration: Configuration) -> np.ndarray:
        try:
            return np.asarray(getattr(self.task, method)(configuration), dtype=float)
        except mink.exceptions.MinkError as exc:
            raise QpikError(f"mink task {type(self.task).__name__} failed: {exc}") from exc

    def compute_error(self, configuration: Configuration) -> np.ndarray:
        return -self._call("compute_error", configuration)

    def compute_jacobian(self, configuration: Configuration) -> np.ndarray:
        return self._call("compute_jacobian", configuration)

    def __repr__(self) -> str:
        return f"MinkTask({self.task!r}, gain={self.gain})"

"""Use any mink task (ComTask, RelativeFrameTask, ...) inside a qpik Solver."""

from __future__ import annotations

import mink
import numpy as np

from ..configuration import Configuration
from ..exceptions import InvalidValueError, QpikError
from ..validation import check_scalar
from .base import Task


class MinkTask(Task):
    r"""Adapter from mink's displacement form to qpik's velocity form.

    A mink task with error :math:`e_m(q)`, Jacobian :math:`J_m = \partial e_m/\partial q`,
    cost :math:`w` and gain :math:`\alpha` asks for :math:`J_m \Delta q = -\alpha e_m`
    with :math:`\Delta q = \dot q\,dt`. In velocity form this is
    :math:`J_m \dot q = v^* = -K e_m` with :math:`K = \alpha/dt` (1/s) by default, so
    a qpik solve with adapted tasks reproduces ``mink.solve_ik`` exactly (mink's
    ``damping`` is qpik's λ²). Pass ``gain`` (1/s) to set K directly. mink's
    Levenberg–Marquardt term (``lm_damping``) is not carried over.

    In qpik's sign convention the error is :math:`e = -e_m` and :math:`J = J_m`.

    Args:
        task: A ``mink.Task`` (anything with ``compute_error``/``compute_jacobian``).
        gain: K in 1/s, or None for mink's ``task.gain / dt``.
    """

    def __init__(self, task: mink.Task, gain: float | None = None):
        if not (hasattr(task, "compute_error") and hasattr(task, "compute_jacobian")):
            raise InvalidValueError(
                f"MinkTask needs a mink.Task with compute_error/compute_jacobian, got {task!r}"
            )
        self.task = task
        self.gain = None if gain is None else check_scalar(gain, "gain")
        cost = np.atleast_1d(np.asarray(task.cost, dtype=float))
        self.dim = len(cost)
        self._cost = cost

    def compute_error(self, configuration: Configuration) -> np.ndarray:
        return -np.asarray(self.task.compute_error(configuration), dtype=float)

    def compute_jacobian(self, configuration: Configuration) -> np.ndarray:
        return np.asarray(self.task.compute_jacobian(configuration), dtype=float)

    def fill(self, configuration: Configuration, dt: float, A: np.ndarray, b: np.ndarray) -> None:
        gain = self.task.gain / dt if self.gain is None else self.gain
        try:
            J = self.task.compute_jacobian(configuration)
            e = self.task.compute_error(configuration)
        except mink.exceptions.MinkError as exc:
            raise QpikError(f"mink task {type(self.task).__name__} failed: {exc}") from exc
        np.multiply(J, self._cost[:, None], out=A)
        np.multiply(e, -gain * self._cost, out=b)

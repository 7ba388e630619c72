"""Joint-velocity damping as an explicit task."""

from __future__ import annotations

import mujoco
import numpy as np

from ..exceptions import InvalidValueError
from ..validation import check_costs
from .base import DiagonalTask


class DampingTask(DiagonalTask):
    r"""The damping term :math:`\tfrac12 \|\mathrm{diag}(\lambda)\,\dot q\|^2`.

    With one scalar ``cost`` = λ this is exactly the :math:`\tfrac12\lambda^2\|\dot q\|^2`
    of damped least squares (the same as ``Solver(damping=λ)``); a vector damps each
    degree of freedom by its own amount.

    Args:
        model: MuJoCo model.
        cost: λ, scalar or ``nv``-vector ≥ 0 (task units per rad/s; m/rad for a
            position task in metres).
        name: Optional task name.
    """

    def __init__(self, model: mujoco.MjModel, cost: float | np.ndarray, name: str | None = None):
        self.name = None if name is None else str(name)
        self.nv = model.nv
        self.cost = check_costs(cost, model.nv, "cost")
        self.cost.setflags(write=False)  # the problem's D is laid out from it
        self._diag = self.cost**2

    def bind(self, model: mujoco.MjModel) -> None:
        if model.nv != self.nv:
            raise InvalidValueError(
                f"DampingTask was built for nv={self.nv}, the model has nv={model.nv}"
            )

    def diagonal(self, nv: int) -> np.ndarray:
        return self._diag

    def __repr__(self) -> str:
        name = f", name={self.name!r}" if self.name else ""
        return f"DampingTask(cost={self.cost.tolist()}{name})"

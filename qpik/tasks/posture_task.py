"""Joint-space pull toward a preferred posture."""

from __future__ import annotations

import mujoco
import numpy as np

from ..configuration import Configuration, free_dofs
from ..exceptions import InvalidValueError, TargetNotSetError
from ..validation import check_costs, check_vector
from .base import Task


class PostureTask(Task):
    r"""Pull the configuration toward a target posture :math:`q_d`.

    Error :math:`e = q_d \ominus q` (rad; ``mj_differentiatePos``, so that
    :math:`q \oplus e = q_d`), Jacobian :math:`J = I`, :math:`v^* = K e`:
    the term :math:`\tfrac12\|W(\dot q - K e)\|^2`. With a small cost it resolves the
    redundancy of a 7-DoF arm (the null space of the frame task) and keeps the problem
    strictly convex.

    A floating base (a free joint: its six degrees of freedom) is left out by default,
    as mink's PostureTask leaves it: a posture describes the joints, and pulling the
    base back to where it started would fight the tasks that move it (a humanoid's feet,
    a mobile base's target). Its costs are then 0 and it has no rows.

    Args:
        model: MuJoCo model.
        cost: Weight per degree of freedom, scalar or ``nv``-vector ≥ 0 (1/rad).
        gain: Proportional gain K ≥ 0 (1/s).
        name: Optional task name.
        include_free_joints: Keep the free joints' degrees of freedom (their costs as
            given) instead of leaving them out.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        cost: float | np.ndarray,
        gain: float = 1.0,
        name: str | None = None,
        include_free_joints: bool = False,
    ):
        super().__init__(gain, name)
        if not isinstance(include_free_joints, bool):
            raise InvalidValueError(
                f"include_free_joints must be True or False, got {include_free_joints!r}"
            )
        self.model = model
        self.include_free_joints = include_free_joints
        self.cost = check_costs(cost, model.nv, "cost").copy()
        if not include_free_joints:
            self.cost[free_dofs(model)] = 0.0
        self.cost.setflags(write=False)  # the rows are laid out from it: fixed
        self._rows = np.flatnonzero(self.cost > 0)
        self._rows.setflags(write=False)  # read through kept_rows
        self.dim = len(self._rows)
        self._weights = self.cost[self._rows]
        self._all = self.dim == model.nv
        self._q_d: np.ndarray | None = None
        self._e = np.zeros(model.nv)
        self._A_written: np.ndarray | None = None
        self._gain_of_weights: float | None = None

    @property
    def weights(self) -> np.ndarray:
        """Weights of the kept rows (the nonzero costs)."""
        return self._weights.copy()

    @property
    def kept_rows(self) -> np.ndarray:
        """The degrees of freedom whose rows are kept (nonzero cost), ascending
        (read-only)."""
        return self._rows

    def bind(self, model: mujoco.MjModel) -> None:
        if model is not self.model and (model.nq, model.nv) != (self.model.nq, self.model.nv):
            raise InvalidValueError(
                f"PostureTask was built for a model with nq={self.model.nq}, "
                f"nv={self.model.nv}; got nq={model.nq}, nv={model.nv}"
            )

    def set_target(self, q: np.ndarray) -> None:
        """Set the preferred posture ``q`` (rad, shape ``nq``). It is written into the
        task's own array (after the first call): whoever reads the target by address,
        as the compiled tick does, reads the new one."""
        q_d = check_vector(q, self.model.nq, "q")
        if self._q_d is None:
            self._q_d = q_d
        else:
            self._q_d[...] = q_d

    def set_target_from_configuration(self, configuration: Configuration) -> None:
        """Prefer the current posture."""
        self.set_target(configuration.q)

    @property
    def has_target(self) -> bool:
        """Whether :meth:`set_target` was called."""
        return self._q_d is not None

    @property
    def target(self) -> np.ndarray | None:
        """Preferred posture (copy), or None."""
        return None if self._q_d is None else self._q_d.copy()

    def prepare(self, configuration: Configuration) -> None:
        self.bind(configuration.model)
        if self._q_d is None:
            raise TargetNotSetError("PostureTask: call set_target(q) before solving")

    def _error(self, configuration: Configuration) -> np.ndarray:
        mujoco.mj_differentiatePos(
            configuration.model, self._e, 1.0, configuration.data.qpos, self._q_d
        )
        return self._e

    def compute_error(self, configuration: Configuration) -> np.ndarray:
        self.prepare(configuration)
        return self._error(configuration)[self._rows].copy()

    def compute_jacobian(self, configuration: Configuration) -> np.ndarray:
        self.prepare(configuration)
        return np.eye(configuration.model.nv)[self._rows]

    def fill(self, configuration: Configuration, dt: float, A: np.ndarray, b: np.ndarray) -> None:
        """Fast path of :meth:`Task.fill` (held equal to it by a test): the rows W·I are
        constant, so they are written once per problem."""
        e = self._error(configuration)
        if A is not self._A_written:
            A[:] = 0.0
            A[np.arange(self.dim), self._rows] = self._weights
            self._A_written = A
        if self._gain != self._gain_of_weights:  # K·w, recomputed when K changes
            self._gain_weights = self._gain * self.cost
            self._gain_of_weights = self._gain
        if self._all:
            np.multiply(e, self._gain_weights, out=b)
        else:
            b[:] = self._gain_weights[self._rows] * e[self._rows]

    def __repr__(self) -> str:
        name = f", name={self.name!r}" if self.name else ""
        free = ", include_free_joints=True" if self.include_free_joints else ""
        return f"PostureTask(cost={self.cost.tolist()}, gain={self.gain}{free}{name})"

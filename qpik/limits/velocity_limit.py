"""Joint speed limit."""

from __future__ import annotations

import mujoco
import numpy as np

from .. import scenes
from ..configuration import Configuration
from .base import Box, BoxKind, Limit, check_model, per_dof


class VelocityLimit(Limit):
    r"""Box :math:`|\dot q_i| \le \dot q_{\max,i}` (rad/s for hinges, m/s for slides).

    Args:
        model: MuJoCo model.
        limits: ``None`` for the scene's speed limits (the model's custom numeric
            ``velocity_limits``, see :func:`qpik.scenes.velocity_limits`); a scalar
            for all joints; an ``nv`` array; or a dict ``{joint_name: limit}`` (joints
            not named are unlimited).
    """

    kind = BoxKind.VELOCITY

    def __init__(self, model: mujoco.MjModel, limits: object = None):
        self.nv = model.nv
        if limits is None:
            limits = scenes.velocity_limits(model)
        self.limits = per_dof(model, limits, "velocity limits")
        lower, upper = -self.limits, self.limits.copy()
        for bound in (lower, upper):  # one constant box, returned every tick
            bound.setflags(write=False)
        self._box = Box(lower, upper, BoxKind.VELOCITY)

    def bind(self, model: mujoco.MjModel) -> None:
        check_model(self, self.nv, model)

    def compute_box(self, configuration: Configuration, dt: float, qdot_prev: np.ndarray) -> Box:
        return self._box

"""Joint speed limit."""

from __future__ import annotations

import mujoco
import numpy as np

from .. import scenes
from ..configuration import Configuration
from .base import Box, BoxKind, BoxLimit, check_model, per_dof


class VelocityLimit(BoxLimit):
    r"""Box :math:`|\dot q_i| \le \dot q_{\max,i}` (rad/s for hinges, m/s for slides).

    Args:
        model: MuJoCo model.
        limits: ``None`` for the model's own speed limits (its custom numeric
            ``velocity_limits``, else its velocity actuators' ``ctrlrange`` if they
            drive every degree of freedom, see :func:`qpik.scenes.velocity_limits`);
            a scalar for all joints; an ``nv`` array; or a dict ``{joint_name: limit}``
            (one value for all of a ball/free joint's degrees of freedom; joints not
            named are unlimited).

    Raises:
        InvalidValueError: ``limits`` is ``None`` and the model states no speed limits
            (the message shows the MJCF ``<custom>`` element to add), or the limits
            are not positive.
    """

    kind = BoxKind.VELOCITY

    def __init__(self, model: mujoco.MjModel, limits: object = None):
        self.nv = model.nv
        if limits is None:
            limits = scenes.velocity_limits(model)
        self._limits = per_dof(model, limits, "velocity limits")
        self._limits.setflags(write=False)  # the box is built from it once
        lower, upper = -self._limits, self._limits.copy()
        for bound in (lower, upper):  # one constant box, returned every tick
            bound.setflags(write=False)
        self._box = Box(lower, upper, BoxKind.VELOCITY)

    @property
    def limits(self) -> np.ndarray:
        """The speed limits q̇_max per degree of freedom (rad/s, m/s). Read-only, since
        the box is built from them once; make a new VelocityLimit for others."""
        return self._limits

    def bind(self, model: mujoco.MjModel) -> None:
        check_model(self, self.nv, model)

    def compute_box(self, configuration: Configuration, dt: float, qdot_prev: np.ndarray) -> Box:
        return self._box

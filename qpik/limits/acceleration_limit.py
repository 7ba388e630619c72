"""Joint acceleration limit."""

from __future__ import annotations

import mujoco
import numpy as np

from ..configuration import Configuration
from .base import Box, BoxKind, BoxLimit, check_model, per_dof


class AccelerationLimit(BoxLimit):
    r"""Box :math:`|\dot q_i - \dot q_{\mathrm{prev},i}| \le a_{\max,i}\,dt`.

    :math:`\dot q_{\mathrm{prev}}` is the solver's previous command (zeros after
    construction or :meth:`qpik.Solver.reset`). Its kind has the lowest priority: when
    it conflicts with the speed or range limits, those win.

    Args:
        model: MuJoCo model.
        limits: a_max in rad/s² (m/s² for slides): scalar, ``nv`` array or dict by
            joint name.
    """

    kind = BoxKind.ACCELERATION
    uses_previous_command = True

    def __init__(self, model: mujoco.MjModel, limits: object):
        self.nv = model.nv
        self.limits = per_dof(model, limits, "acceleration limits")
        self.limits.setflags(write=False)  # set at construction, like every limit's

    def bind(self, model: mujoco.MjModel) -> None:
        check_model(self, self.nv, model)

    def compute_box(self, configuration: Configuration, dt: float, qdot_prev: np.ndarray) -> Box:
        step = self.limits * dt
        return Box(qdot_prev - step, qdot_prev + step, BoxKind.ACCELERATION)

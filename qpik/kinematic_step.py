"""The kinematic step ``q ← q ⊕ q̇·dt`` with the forward kinematics the next tick reads.

:meth:`~qpik.Configuration.integrate_inplace` is the reference (``mj_integratePos``,
``mj_kinematics``, ``mj_comPos``); on the compiled path (:mod:`qpik.compiled`, chosen
when the step is made) the same three MuJoCo calls run as one compiled call after the
same checks, so the two give the same floats. A model with equality constraints (whose
kinematics also builds them) and an argument that needs converting take the reference.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from . import compiled
from .configuration import Configuration, plain_step


class KinematicStep:
    """``step(configuration, qdot, dt)``: ``q ← q ⊕ qdot·dt`` (qdot in rad/s, dt in s),
    then the forward kinematics (see the module docstring)."""

    def __init__(self) -> None:
        self._integrate: Callable[..., None] | None = None
        if compiled.enabled():
            from .compiled.integrate import integrate, ready
            from .compiled.mujoco_c import ADDRESSES

            ready()
            self._integrate, self._fns = integrate, ADDRESSES

    @property
    def compiled(self) -> bool:
        """Whether the compiled call carries the plain steps."""
        return self._integrate is not None

    def __call__(self, configuration: Configuration, qdot: np.ndarray, dt: float) -> None:
        model, data = configuration.model, configuration.data
        if self._integrate is None or model.neq or not plain_step(qdot, dt, model.nv):
            configuration.integrate_inplace(qdot, dt)
        else:
            self._integrate(self._fns, model._address, data._address, data.qpos, qdot, dt)


__all__ = ["KinematicStep"]

r"""The gravity torque :math:`g(q)`, from MuJoCo's inverse dynamics.

The joint-space dynamics of an arm are

.. math::

    M(q)\,\ddot q + C(q, \dot q)\,\dot q + g(q) = \tau,

and at zero velocity and zero acceleration only the gravity term is left:
:math:`g(q) = \mathrm{RNE}(q, \dot q = 0, \ddot q = 0)` (N·m, N), which is what
``mj_rne`` computes with ``flg_acc = 0`` on a scratch ``MjData`` whose velocity is zero
(MuJoCo's Newton–Euler recursion; no hand-written dynamics). Joint damping, springs,
contacts and limits are not part of it, and neither is MuJoCo's passive body
``gravcomp``.
"""

from __future__ import annotations

import mujoco
import numpy as np


class GravityTorque:
    """:math:`g(q)` of one model, evaluated on its own scratch data.

    Args:
        model: The model whose masses the compensation believes in (it may differ from
            the simulated one, e.g. lack a payload: an imperfect compensation).
    """

    def __init__(self, model: mujoco.MjModel):
        self.model = model
        self._data = mujoco.MjData(model)  # qvel = 0 for good: only gravity remains
        self._out = np.zeros(model.nv)

    def __call__(self, q: np.ndarray) -> np.ndarray:
        """:math:`g(q)`, shape ``(nv,)`` (N·m, N); the array is reused by the next call."""
        m, d = self.model, self._data
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_rne(m, d, 0, self._out)
        return self._out

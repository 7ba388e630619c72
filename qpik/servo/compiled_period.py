"""The control period of :class:`~qpik.servo.PhysicsPlant` on the compiled path: the
servo's law and the physics steps in one compiled call (:mod:`qpik.compiled.servo`),
the same floats as the plant's Python loop, which stays the reference."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import mujoco

    from .joint_servo import JointServo


class CompiledPeriod:
    """The compiled period of a plant's servo (its motors drive their joints directly).

    Args:
        servo: The servo; its gains, bounds and gravity model are read once (they are
            fixed for a servo's life).
    """

    def __init__(self, servo: JointServo):
        from ..compiled import servo as kernel
        from ..compiled.mujoco_c import ADDRESSES

        self._kernel, self._fns = kernel, ADDRESSES
        self._servo, self._model = servo, servo.model
        nv = servo.model.nv
        motors = servo.motors
        self._gains = np.array([servo.kp, servo.kd, motors.lower, motors.upper], dtype=float)
        self._gravity = servo.gravity
        self._scalars = np.zeros(2)
        self._ints = np.zeros(2, dtype=np.int64)
        self._out = np.zeros((3, nv))

    def run(
        self, data: mujoco.MjData, q_d: np.ndarray, qdot_d: np.ndarray, steps: int, h: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """``steps`` physics steps (of ``h`` s) of ``data`` under the servo, ``q_d`` advancing in
        place, the servo's last torques set as the plant's own loop sets them. Returns
        which joints saturated at any step and the last step's torque (N·m)."""
        servo, gravity, k = self._servo, self._gravity, self._kernel
        self._scalars[k.S_SCALE], self._scalars[k.S_H] = servo.gravity_scale, h
        ints = self._ints
        ints[k.I_STEPS], ints[k.I_GRAVITY] = steps, servo.gravity_compensation
        out = self._out
        out[2] = 0.0
        g_data = gravity._data
        k.run_period(
            self._fns, self._model._address, data._address, gravity.model._address,
            g_data._address, data.qpos, data.qvel, data.ctrl, g_data.qpos, self._gains, q_d,
            qdot_d, self._scalars, ints, out,
        )  # fmt: skip
        servo._tau, servo._out = out[0].tolist(), out[1].tolist()
        return out[2] != 0.0, out[1].copy()

"""The control period of :class:`~qpik.servo.PhysicsPlant` on the compiled path: the
servo's law and the physics steps in one compiled call (:mod:`qpik.compiled.servo`),
the same floats as the plant's Python loop, which stays the reference."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import mujoco
import numpy as np

if TYPE_CHECKING:
    from ..configuration import Configuration
    from .actuated import ActuatorServo
    from .joint_servo import JointServo


_RK4 = int(mujoco.mjtIntegrator.mjINT_RK4)
BAD_REFERENCE = -2
"""The compiled periods' code where the servo's reference ``q_d`` or ``q̇_d`` is not finite
(nothing was stepped): :data:`qpik.compiled.servo.BAD_REFERENCE`, which is numba's side
of this module (tests hold the two equal)."""


class CompiledPeriod:
    """The compiled period of a plant's servo (its motors drive their joints directly):
    the law, the physics steps, the period's checks and the configuration's kinematics
    in one call (:func:`qpik.compiled.servo.run_period`).

    Args:
        servo: The servo; its gains, bounds and gravity model are read once (they are
            fixed for a servo's life), the model's integrator at every period.
        resets: The warnings after which MuJoCo resets the state (their ``mjtWarning``
            numbers), in the order the kernel's code counts them.

    Raises:
        ValueError: this MuJoCo lays out the warning statistics otherwise than the
            kernel reads them (the plant then runs the reference).
    """

    def __init__(self, servo: JointServo, resets: Sequence[int]):
        from ..compiled import servo as kernel
        from ..compiled.mujoco_c import ADDRESSES
        from ..compiled.pointers import address, any_address

        self._kernel, self._servo, model = kernel, servo, servo.model
        _check_layout(model, kernel, resets)
        motors, gravity = servo.motors, servo.gravity
        self._gains = np.array([servo.kp, servo.kd, motors.lower, motors.upper], dtype=float)
        self._out = np.zeros((3, model.nv))
        # One stage 1 for the step and g(q) where it gives mj_step's floats (see run).
        self._shared_model = gravity.model is model
        self._opt = model.opt  # a view of the model's options: read at every period
        g = gravity._data
        J, t = kernel.J, np.zeros(len(kernel.JOINT_TABLE), dtype=np.int64)
        t[J.reset_0 : J.reset_0 + 3] = resets
        t[J.fns], t[J.n_fns] = any_address(ADDRESSES), len(ADDRESSES)
        t[J.model], t[J.g_model], t[J.g_data] = model._address, gravity.model._address, g._address
        t[J.g_qpos], t[J.g_cinert], t[J.g_cdof] = (
            address(g.qpos),
            address(g.cinert),
            address(g.cdof),
        )
        t[J.gains], t[J.out] = address(self._gains), address(self._out)
        t[J.nv], t[J.nbody] = model.nv, model.nbody
        self._table = t
        self._keep = (ADDRESSES, gravity, g)
        self._bound: tuple[object, object] | None = None  # (data, configuration data)

    def run(
        self, data: mujoco.MjData, configuration: Configuration, q_d: np.ndarray,
        qdot_d: np.ndarray, steps: int, h: float, saturation: bool = True,
    ) -> tuple[int, np.ndarray | None, np.ndarray]:  # fmt: skip
        """``steps`` physics steps (of ``h`` s) of ``data`` under the servo, ``q_d``
        advancing in place, the servo's last torques set as the plant's own loop sets
        them. Returns the kernel's code (as :meth:`CompiledActuatedPeriod.run`), which
        joints saturated at any step (None unless ``saturation`` asks) and the rows
        whose second is the last step's torque (N·m; rows this object overwrites at its
        next run)."""
        bound = self._bound
        if bound is None or bound[0] is not data or bound[1] is not configuration.data:
            self._bind(data, configuration)
        servo = self._servo
        # MuJoCo's split of the step gives mj_step's floats but for RK4 (not split) and
        # callbacks of stage 1 (control, passive forces, sensors), which would run
        # before the law writes ctrl instead of after it.
        split = (
            self._shared_model
            and self._opt.integrator != _RK4
            and mujoco.get_mjcb_control() is None
            and mujoco.get_mjcb_passive() is None
            and mujoco.get_mjcb_sensor() is None
        )
        code = self._kernel.run_period(
            self._table, q_d, qdot_d, steps, servo.gravity_compensation is True,
            float(servo.gravity_scale), h, split,
        )  # fmt: skip
        out = self._out
        servo.hold_last(out)
        return code, (out[2] != 0.0) if saturation else None, out

    def _bind(self, data: mujoco.MjData, configuration: Configuration) -> None:
        """The table's addresses of ``data``'s and the configuration's arrays (they
        live as long as their MjData, which the binding keeps)."""
        from ..compiled.pointers import address

        J, t, cfg = self._kernel.J, self._table, configuration.data
        t[J.qpos], t[J.qvel], t[J.ctrl] = address(data.qpos), address(data.qvel), address(data.ctrl)
        t[J.cinert], t[J.cdof] = address(data.cinert), address(data.cdof)
        t[J.data], t[J.cfg_qpos] = data._address, address(cfg.qpos)
        t[J.cfg_model], t[J.cfg_data] = configuration.model._address, cfg._address
        t[J.warnings] = data.warning.lastinfo.__array_interface__["data"][0]
        self._bound = (data, cfg)


def _check_layout(model: mujoco.MjModel, kernel: object, resets: Sequence[int]) -> None:
    """Refuse a MuJoCo whose warning statistics the kernels read otherwise (ValueError)."""
    if len(resets) != 3:
        raise ValueError(f"three reset warnings are counted, got {list(resets)}")
    counters = mujoco.MjData(model).warning.number
    if counters.strides[0] != 4 * kernel.WARNING_STRIDE:  # type: ignore[attr-defined]
        raise ValueError("MuJoCo's warning statistics have another layout than the kernel's")


class CompiledActuatedPeriod:
    """The compiled period of a plant whose servo is an
    :class:`~qpik.servo.ActuatorServo` with motor i on dof i: the writes, the physics
    steps, the read-back and the configuration's kinematics in one call
    (:func:`qpik.compiled.servo.run_actuated`), the same floats as
    :meth:`ActuatorServo.run <qpik.servo.ActuatorServo.run>` and
    ``Configuration.update``.

    Raises:
        ValueError: this MuJoCo lays out the actuators' bias or the warning statistics
            otherwise than the kernel reads them (the plant then runs the reference).

    Args:
        servo: The servo; its model's and gains' addresses are read once.
        resets: The warnings after which MuJoCo resets the state (their ``mjtWarning``
            numbers), in the order the kernel's code counts them.
    """

    def __init__(self, servo: ActuatorServo, resets: Sequence[int]):
        from ..compiled import servo as kernel
        from ..compiled.mujoco_c import ADDRESSES

        self._kernel, self._fns = kernel, ADDRESSES
        self._model = servo.model
        self._kd = np.ascontiguousarray(servo.kd)
        self._out = np.zeros((2, servo.model.nv))
        self._table = np.zeros(kernel.TABLE_SIZE, dtype=np.int64)
        self._bound: tuple[object, object] | None = None  # (data, configuration data)
        if servo.model.actuator_biasprm.shape[1] != kernel.BIAS_STRIDE:
            raise ValueError("MuJoCo's actuator bias has another length than the kernel's")
        _check_layout(servo.model, kernel, resets)
        self._table[kernel.T_RESETS : kernel.T_RESETS + 3] = resets

    def run(
        self, data: mujoco.MjData, configuration: Configuration, q_d: np.ndarray,
        qdot_d: np.ndarray, steps: int,
    ) -> tuple[int, np.ndarray, np.ndarray]:  # fmt: skip
        """``steps`` physics steps; ``q_d`` advances in place. Returns the kernel's code
        (0: done, ``configuration`` at the measured ``q``; 1 + r: MuJoCo raised the r-th
        of ``resets`` and reset the state; -1: the state is not finite), which joints
        the last step clamped and its torque (N·m)."""
        bound = self._bound
        if bound is None or bound[0] is not data or bound[1] is not configuration.data:
            self._bind(data, configuration.data)
        k, out = self._kernel, self._out
        code = k.run_actuated(
            self._fns, self._model._address, data._address, configuration.model._address,
            configuration.data._address, self._table, self._kd, q_d, qdot_d, steps, out,
        )  # fmt: skip
        return int(code), out[1] != 0.0, out[0].copy()

    def _bind(self, data: mujoco.MjData, cfg_data: mujoco.MjData) -> None:
        """The table of addresses of ``data``'s and the configuration's arrays (they
        live as long as their MjData, which the binding keeps)."""
        from ..compiled.pointers import address

        k, t = self._kernel, self._table
        t[k.T_ACT], t[k.T_CTRL] = address(data.act), address(data.ctrl)
        t[k.T_BIAS] = address(self._model.actuator_biasprm)
        t[k.T_QPOS], t[k.T_QVEL] = address(data.qpos), address(data.qvel)
        t[k.T_QFRC], t[k.T_FORCE] = address(data.qfrc_actuator), address(data.actuator_force)
        t[k.T_GRAVCOMP], t[k.T_CFG_QPOS] = address(data.qfrc_gravcomp), address(cfg_data.qpos)
        t[k.T_WARNINGS] = data.warning.lastinfo.__array_interface__["data"][0]
        self._bound = (data, cfg_data)

r"""Joint-space PD with gravity compensation, through the arm's torque motors.

.. math::

    \tau = \operatorname{sat}\!\big(K_p (q_d - q) + K_d (\dot q_d - \dot q)
           + s\, \hat g(q)\big)

with :math:`K_p, K_d` diagonal (N·m/rad, N·m·s/rad), :math:`\hat g(q)` the gravity
torque of the servo's model (:mod:`qpik.servo.gravity`), :math:`s` the
``gravity_scale`` (1: exact compensation; 0.8: the compensation believes in 80% of the
weight) and :math:`\operatorname{sat}` the clip into each motor's torque range
(:mod:`qpik.servo.motors`). For a position target :math:`\dot q_d = 0`. The torque goes
into ``data.ctrl`` through the motors, so MuJoCo's torque limits apply to all of it,
compensation included — unlike MuJoCo's passive ``gravcomp``, which is added to the
passive forces and bypasses the actuators.

At rest at :math:`q_d` the law leaves :math:`K_p (q_d - q) = g(q) - s\,\hat g(q)`: no
error with exact compensation, and without it (``gravity_compensation=False``) a sag
:math:`q_d - q \approx K_p^{-1} g(q_d)` that shrinks as :math:`1/K_p`.

Fast path, fenced: :meth:`JointServo.compute` runs at the physics rate (2 kHz), so it
works on Python floats (for six or seven joints a list comprehension costs a fraction
of NumPy's per-call overhead); :func:`pd_gravity_reference` is the same law in plain
NumPy, and ``tests/servo/test_servo.py`` holds the two equal.
"""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np

from ..exceptions import InvalidValueError
from ..validation import check_scalar, check_vector
from .gains import servo_gains
from .gravity import GravityTorque
from .motors import JointMotors


class JointServo:
    r"""PD with gravity compensation (module docstring), one torque per joint.

    Args:
        model: The simulated model: one torque motor per joint (hinges and slides).
        kp: Stiffness :math:`K_p` ≥ 0 (N·m/rad; N/m for slides), a scalar or one per
            joint. Default: :func:`~qpik.servo.default_gains` (critically damped
            at ω = 20 rad/s about the home keyframe).
        kd: Damping :math:`K_d` ≥ 0 (N·m·s/rad), a scalar or one per joint. Default:
            critical damping for ``kp`` (:math:`2\sqrt{K_p M_{ii}}`) when ``kp`` is
            given, else the default gains' own.
        gravity_compensation: Add :math:`s\,\hat g(q)`.
        gravity_scale: :math:`s` ≥ 0, the compensation's share of the weight it
            believes in (an approximate model).
        dynamics_model: The model :math:`\hat g` is computed from (default ``model``):
            e.g. the arm without the payload the simulated one carries. Same ``nq``.

    Attributes:
        kp, kd: The gains per joint, ``(nv,)``, read-only (make a new servo to change
            them).
        motors: Which actuator drives which joint, and the torque bounds.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        kp: Any = None,
        kd: Any = None,
        gravity_compensation: bool = True,
        gravity_scale: float = 1.0,
        dynamics_model: mujoco.MjModel | None = None,
    ):
        self.model = model
        self.motors = JointMotors(model)
        self.kp, self.kd = servo_gains(model, kp, kd)
        if not isinstance(gravity_compensation, bool):
            raise InvalidValueError(
                f"gravity_compensation must be True or False, got {gravity_compensation!r}"
            )
        self.gravity_compensation = gravity_compensation
        self.gravity_scale = check_scalar(gravity_scale, "gravity_scale")
        self.gravity = GravityTorque(_dynamics_model(model, dynamics_model))
        for gains in (self.kp, self.kd):
            gains.setflags(write=False)
        # The per-step law reads floats (module docstring, "Fast path").
        self._kp, self._kd = self.kp.tolist(), self.kd.tolist()
        self._lower, self._upper = self.motors.lower.tolist(), self.motors.upper.tolist()
        self._zero = [0.0] * model.nv
        self._tau: list[float] = list(self._zero)  # the last call's, before the clip
        self._out: list[float] = list(self._zero)  # ... and after it
        self._rows: np.ndarray | None = None  # or a compiled period's, read on demand

    def compute(
        self, data: mujoco.MjData, q_d: np.ndarray, qdot_d: np.ndarray | None = None
    ) -> np.ndarray:
        """τ (N·m, ``(nv,)``, a new array), already clipped into the motors' ranges, for
        the state ``data.qpos, data.qvel`` and the reference ``q_d`` (rad),
        ``qdot_d`` (rad/s; default 0). ``τ_i / gear_i`` is what goes into the motor's
        ``data.ctrl`` (:meth:`apply` writes it; gear 1 in the shipped scenes)."""
        nv = self.model.nv
        qd = _finite_floats(q_d, nv, "q_d")
        vd = self._zero if qdot_d is None else _finite_floats(qdot_d, nv, "qdot_d")
        return np.array(self.law(data, qd, vd))

    def law(self, data: mujoco.MjData, qd: list[float], vd: list[float]) -> list[float]:
        """:meth:`compute` on Python floats, inputs already checked (the physics loop's
        inner call: :class:`~qpik.PhysicsPlant` checks its reference once per
        control period): τ per joint, clipped, as a list."""
        if self.gravity_compensation:
            g = self.gravity(data.qpos).tolist()
            if self.gravity_scale != 1.0:
                g = [self.gravity_scale * x for x in g]
        else:
            g = self._zero
        tau = [
            kp * (a - q) + kd * (b - v) + gi
            for kp, kd, a, q, b, v, gi in zip(
                self._kp, self._kd, qd, data.qpos.tolist(), vd, data.qvel.tolist(), g
            )
        ]
        bounds = zip(tau, self._lower, self._upper)
        out = [lo if t < lo else hi if t > hi else t for t, lo, hi in bounds]
        self._tau, self._out, self._rows = tau, out, None
        return out

    def hold_last(self, rows: np.ndarray) -> None:
        """Take a compiled physics period's last law as this servo's last: ``rows``
        (2 × nv, N·m) the torque before and after the clip, read when asked for (the
        period writes them at every step; copying them out each period would cost more
        than the reads)."""
        self._rows = rows

    def _last(self) -> tuple[list[float], list[float]]:
        """The last law's torques before and after the clip."""
        if self._rows is not None:
            self._tau, self._out = self._rows[0].tolist(), self._rows[1].tolist()
            self._rows = None
        return self._tau, self._out

    @property
    def saturated(self) -> np.ndarray:
        """Per joint, whether the last :meth:`compute` clipped the torque."""
        tau, out = self._last()
        return np.array([a != b for a, b in zip(tau, out)], dtype=bool)

    @property
    def any_saturated(self) -> bool:
        """Whether the last :meth:`compute` clipped any joint's torque."""
        tau, out = self._last()
        return tau != out

    @property
    def tau_unsaturated(self) -> np.ndarray:
        """The last :meth:`compute`'s torque before the clip (N·m), ``(nv,)``."""
        return np.array(self._last()[0])

    def apply(
        self, data: mujoco.MjData, q_d: np.ndarray, qdot_d: np.ndarray | None = None
    ) -> np.ndarray:
        """:meth:`compute`, then write it into ``data.ctrl``; returns τ (N·m)."""
        tau = self.compute(data, q_d, qdot_d)
        self.motors.write(data, tau)
        return tau

    def __repr__(self) -> str:
        return (
            f"JointServo(kp={self.kp.tolist()}, kd={self.kd.tolist()}, "
            f"gravity_compensation={self.gravity_compensation}, "
            f"gravity_scale={self.gravity_scale})"
        )


def _dynamics_model(model: mujoco.MjModel, other: mujoco.MjModel | None) -> mujoco.MjModel:
    if other is None:
        return model
    if not isinstance(other, mujoco.MjModel) or (other.nq, other.nv) != (model.nq, model.nv):
        raise InvalidValueError(
            f"dynamics_model must be a mujoco.MjModel of the same arm (nq={model.nq}, "
            f"nv={model.nv}), got {other!r}"
        )
    return other


def _finite_floats(value: Any, size: int, name: str) -> list[float]:
    """``value`` as a list of ``size`` finite floats: one sum checks a float array of
    the right shape (a NaN or inf makes it non-finite), anything else goes through
    :func:`~qpik.validation.check_vector`."""
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (size,):
        floats = value.tolist()
        if math.isfinite(sum(floats)):
            return floats
    return check_vector(value, size, name).tolist()


def pd_gravity_reference(
    servo: JointServo, data: mujoco.MjData, q_d: np.ndarray, qdot_d: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The law of :meth:`JointServo.compute` in plain NumPy (its fenced reference):
    ``(τ, saturated)``, τ = clip(Kp (q_d − q) + Kd (q̇_d − q̇) + s ĝ(q), lower, upper)."""
    qdot_d = np.zeros(servo.model.nv) if qdot_d is None else np.asarray(qdot_d, dtype=float)
    tau = servo.kp * (q_d - data.qpos) + servo.kd * (qdot_d - data.qvel)
    if servo.gravity_compensation:
        tau = tau + servo.gravity_scale * servo.gravity(data.qpos)
    out = np.clip(tau, servo.motors.lower, servo.motors.upper)
    return out, out != tau

"""``qpik compare --dynamics``: the comparison's controllers run through the joint servo
in MuJoCo physics instead of the kinematic plant.

Each controller's command q̇ (the same solvers, the same target) becomes the servo's
reference — q̇_d held for the control period and integrated into q_d — and the arm is
simulated at ``Scenario.physics_dt`` under :class:`~qpik.servo.JointServo`'s default
gains with g(q) compensated, torques clipped to the motors' limits
(:class:`~qpik.servo.PhysicsPlant`). The solver closes its task loop on the *measured*
q. Besides the comparison's table: the share of ticks on which some motor saturated,
and the largest joint tracking error |q_d − q| (rad).
"""

from __future__ import annotations

import copy

import numpy as np

from ..servo import JointServo, PhysicsPlant, ServoTick


class ServoLog:
    """A plant listener: per control tick, whether a motor saturated and the largest
    tracking error |q_d − q| (rad)."""

    def __init__(self) -> None:
        self.saturated: list[bool] = []
        self.tracking: list[float] = []

    def __call__(self, tick: ServoTick) -> None:
        self.saturated.append(bool(tick.saturated.any()))
        self.tracking.append(float(np.max(np.abs(tick.q_d - tick.q))))

    def metrics(self) -> dict[str, float]:
        return {
            "torque_saturated_fraction": float(np.mean(self.saturated)),
            "max_tracking_error_rad": float(np.max(self.tracking)),
        }


def physics_plant(model, physics_dt: float) -> tuple[PhysicsPlant, ServoLog]:
    """A physics plant of a copy of ``model`` stepped at ``physics_dt`` (s), and its log."""
    sim = copy.deepcopy(model)
    sim.opt.timestep = physics_dt
    plant = PhysicsPlant(JointServo(sim))
    log = ServoLog()
    plant.listeners.append(log)
    return plant, log

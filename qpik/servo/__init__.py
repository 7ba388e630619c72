r"""The joint servo in MuJoCo physics: PD with gravity compensation, and qpik's
controllers run through it.

The tutorial's controllers assume a low-level joint servo that tracks the commanded
position or velocity. This package is that servo on a simulated arm:

    gains.py        Kp, Kd checked; a default critically damped on any arm
    gravity.py      g(q) from MuJoCo's inverse dynamics (mj_rne at q̇ = q̈ = 0)
    motors.py       the torque motor of each joint and its torque range
    joint_servo.py  τ = sat(Kp (q_d − q) + Kd (q̇_d − q̇) + s·g(q)) → data.ctrl
    actuated.py     ActuatorServo: the same law inside MuJoCo (PD actuators, gravcomp)
    plant.py        PhysicsPlant: the Controller's plant; physics at its own rate
    plant_checks.py the plant's input checks and MuJoCo's reset warnings
    compiled_period.py  the plant's control period in compiled code (the same floats)
    telemetry.py    ServoRecorder: every control tick as arrays
    loop.py         run_position (batch IK + PD), run_velocity (differential IK)

>>> import qpik, qpik.servo
>>> model = qpik.scenes.load("two_link_vertical")
>>> servo = qpik.servo.JointServo(model)              # default gains, g(q) compensated
>>> plant = qpik.servo.PhysicsPlant(servo)
>>> cfg = qpik.Configuration.from_keyframe(model, "home")
>>> q_d = cfg.q + 0.05                                # rad, from rest at home
>>> out = qpik.servo.run_position(plant, cfg, q_d, ticks=750, dt=0.002)  # 1.5 s
>>> bool(abs(out["q"][-1] - q_d).max() < 1e-4)       # holds the pose
True
"""

from .actuated import ActuatorServo
from .gains import (
    DEFAULT_BANDWIDTH,
    DEFAULT_DAMPING_RATIO,
    check_gains,
    critical_damping,
    default_gains,
    joint_inertia,
    largest_stable_step,
    mass_matrix,
)
from .gravity import GravityTorque
from .joint_servo import JointServo, pd_gravity_reference
from .loop import run_position, run_velocity
from .motors import JointMotors
from .plant import PhysicsPlant, ServoTick
from .telemetry import ServoRecorder

__all__ = [
    "DEFAULT_BANDWIDTH",
    "DEFAULT_DAMPING_RATIO",
    "ActuatorServo",
    "GravityTorque",
    "JointMotors",
    "JointServo",
    "PhysicsPlant",
    "ServoRecorder",
    "ServoTick",
    "check_gains",
    "critical_damping",
    "default_gains",
    "joint_inertia",
    "largest_stable_step",
    "mass_matrix",
    "pd_gravity_reference",
    "run_position",
    "run_velocity",
]

"""qpik — QP-based differential inverse kinematics for robot arms (MuJoCo + mink).

One tick::

    import qpik
    model = qpik.scenes.load("ur5e")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask("attachment_site", orientation_cost=0.0, gain=2.0)
    task.set_target(T_world_target)
    solver = qpik.Solver([task], [qpik.VelocityLimit(model)], damping=0.05)
    sol = solver.solve(cfg, dt=0.002)
    cfg.integrate_inplace(sol.qdot, 0.002)
"""

__version__ = "0.1.0"

from . import backends, damping, limits, scenes, tasks
from .config import Controller, load_controller
from .configuration import Configuration, frame_id
from .damping import (
    ConstantDamping,
    DampingSchedule,
    ManipulabilityDamping,
    SingularValueDamping,
)
from .exceptions import (
    ConfigError,
    InvalidFrameError,
    InvalidJointError,
    InvalidValueError,
    QpikError,
    SolverError,
    TargetNotSetError,
    UnknownBackendError,
    UnknownNameError,
    UnknownSceneError,
)
from .limits import AccelerationLimit, ConfigurationLimit, Limit, VelocityLimit
from .problem import Problem
from .solver import LIMIT_MODES, Solution, Solver
from .tasks import DampingTask, FrameTask, MinkTask, PostureTask, Task

__all__ = [
    "LIMIT_MODES",
    "AccelerationLimit",
    "ConfigError",
    "Configuration",
    "ConfigurationLimit",
    "ConstantDamping",
    "Controller",
    "DampingSchedule",
    "DampingTask",
    "FrameTask",
    "InvalidFrameError",
    "InvalidJointError",
    "InvalidValueError",
    "Limit",
    "ManipulabilityDamping",
    "MinkTask",
    "PostureTask",
    "Problem",
    "QpikError",
    "SingularValueDamping",
    "Solution",
    "Solver",
    "SolverError",
    "TargetNotSetError",
    "Task",
    "UnknownBackendError",
    "UnknownNameError",
    "UnknownSceneError",
    "VelocityLimit",
    "__version__",
    "backends",
    "damping",
    "frame_id",
    "limits",
    "load_controller",
    "scenes",
    "tasks",
]

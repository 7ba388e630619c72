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

import warnings

from . import (
    backends,
    batch,
    damping,
    ik,
    limits,
    sampling,
    scenes,
    servo,
    tasks,
    urdf,
    workspace,
)
from .batch import BatchSolver
from .command import LimitMode
from .configuration import Configuration, frame_id
from .controller import Controller, KinematicPlant, Plant, Recorder, Tick
from .controller_file import load_controller, load_solver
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
    SimulationError,
    SolverError,
    TargetNotSetError,
    UnknownBackendError,
    UnknownNameError,
    UnknownSceneError,
)
from .ik import IKResult, IKTuning, solve_ik, solve_ik_all, solve_ik_batch, solve_ik_frames
from .limits import (
    AccelerationLimit,
    Box,
    BoxKind,
    BoxLimit,
    CollisionAvoidanceLimit,
    ConfigurationLimit,
    FrameVelocityLimit,
    MinkLimit,
    RowLimit,
    SupportPolygonLimit,
    VelocityLimit,
)
from .path import PathResult, follow_path
from .problem import Problem, build_problem
from .servo import PhysicsPlant
from .solution import Solution, Status
from .solver import LIMIT_MODES, Solver
from .speed_scaling import SingularitySpeedScaling
from .tasks import (
    ComTask,
    DampingTask,
    FrameTask,
    MinkTask,
    PostureTask,
    RelativeFrameTask,
    Task,
)

__all__ = [
    "LIMIT_MODES",
    "AccelerationLimit",
    "BatchSolver",
    "Box",
    "BoxKind",
    "BoxLimit",
    "CollisionAvoidanceLimit",
    "ComTask",
    "ConfigError",
    "Configuration",
    "ConfigurationLimit",
    "ConstantDamping",
    "Controller",
    "DampingSchedule",
    "DampingTask",
    "FrameTask",
    "FrameVelocityLimit",
    "IKResult",
    "IKTuning",
    "InvalidFrameError",
    "InvalidJointError",
    "InvalidValueError",
    "KinematicPlant",
    "LimitMode",
    "ManipulabilityDamping",
    "MinkLimit",
    "MinkTask",
    "PathResult",
    "PhysicsPlant",
    "Plant",
    "PostureTask",
    "Problem",
    "QpikError",
    "Recorder",
    "RelativeFrameTask",
    "RowLimit",
    "SimulationError",
    "SingularValueDamping",
    "SingularitySpeedScaling",
    "Solution",
    "Solver",
    "SolverError",
    "Status",
    "SupportPolygonLimit",
    "TargetNotSetError",
    "Task",
    "Tick",
    "UnknownBackendError",
    "UnknownNameError",
    "UnknownSceneError",
    "VelocityLimit",
    "__version__",
    "backends",
    "batch",
    "build_problem",
    "damping",
    "follow_path",
    "frame_id",
    "ik",
    "limits",
    "load_controller",
    "load_solver",
    "sampling",
    "scenes",
    "servo",
    "solve_ik",
    "solve_ik_all",
    "solve_ik_batch",
    "solve_ik_frames",
    "tasks",
    "urdf",
    "workspace",
]

_LAZY = ("reachability", "telemetry", "video")
"""Subpackages made reachable as ``qpik.<name>`` on first use (importing them costs
time that ``import qpik`` does not need to spend: Ray, imageio)."""


_DEPRECATED = {"Limit": "qpik.BoxLimit", "analytic": "qpik.ik.two_link_ik"}
"""Former names, still reachable (with a DeprecationWarning): what replaces each."""


def __getattr__(name: str):
    import importlib

    if name in _LAZY:
        return importlib.import_module(f".{name}", __name__)
    if name == "Limit":
        warnings.warn(
            "qpik.Limit is deprecated: it is qpik.BoxLimit (mink's Limit is a row limit, "
            "qpik.RowLimit)",
            DeprecationWarning,
            stacklevel=2,
        )
        return BoxLimit
    if name == "analytic":
        warnings.warn(
            "qpik.analytic is deprecated: use qpik.ik.two_link_ik", DeprecationWarning, stacklevel=2
        )
        with warnings.catch_warnings():  # the module's own warning, for a direct import
            warnings.simplefilter("ignore", DeprecationWarning)
            return importlib.import_module(".analytic", __name__)
    raise AttributeError(f"module 'qpik' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY) | set(_DEPRECATED))

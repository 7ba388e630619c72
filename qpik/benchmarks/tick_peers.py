"""The single tick's fastest peers in ``qpik bench``: PlaCo, and qpik's own reference.

- ``placo``: PlaCo's ``KinematicsSolver`` (C++, on Pinocchio; the ``bench`` extra) on
  the URDF that :func:`qpik.urdf.to_urdf` writes of the scene's arm, its floating base
  masked: a soft frame task (position and orientation weight 1) on the tool frame, the
  joint ranges (PlaCo's default) and the speed limits of
  :func:`qpik.scenes.velocity_limits` (``enable_velocity_limits``, ``solver.dt`` = the
  bench's dt) as hard constraints on Δq, a regularisation λ² ‖Δq‖² with the bench's λ²
  and, on the Panda, a soft joints task toward the home keyframe (weight 1e-2). One
  tick = ``solve(True)`` (the QP, Δq applied to the robot's state) and
  ``update_kinematics()``, what a PlaCo loop runs. PlaCo's frame task asks for the whole
  error in one Δq (it has no gain), so its path differs from mink's and qpik's
  (α = 0.5 per tick); the speed limits bind on the jumps all the same.
- ``qpik (NumPy)``: the same qpik Solver with the compiled path off
  (:data:`qpik.compiled.PURE_ENV`), the reference the compiled tick is held equal to.

The collide cases have no PlaCo side: PlaCo's collision constraint reads collision
meshes from the URDF, and the exported chain carries none.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable, Iterator

import numpy as np

from .. import scenes
from ..configuration import Configuration
from ..urdf import chain_joints, to_urdf

PLACO_POSTURE_WEIGHT = 1e-2
"""The weight of PlaCo's joints task toward the Panda's home keyframe."""


def placo_missing() -> str | None:
    """Why PlaCo cannot run here (not installed), or None."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            import placo  # noqa: F401
    except ImportError:
        return "placo is not installed (extra 'bench')"
    return None


@contextlib.contextmanager
def reference_path() -> Iterator[None]:
    """Solvers made inside run the NumPy reference (``QPIK_PURE=1`` while inside)."""
    from ..compiled import PURE_ENV

    before = os.environ.get(PURE_ENV)
    os.environ[PURE_ENV] = "1"
    try:
        yield
    finally:
        if before is None:
            del os.environ[PURE_ENV]
        else:
            os.environ[PURE_ENV] = before


class PlacoSide:
    """PlaCo running the bench's scenario (module docstring); ``times``, ``q`` and ``v``
    as :class:`~qpik.benchmarks.cases.Side` records them (µs; rad, rad/s in MuJoCo's
    joint order)."""

    def __init__(
        self,
        case: str,
        ticks: int,
        lam2: float,
        dt: float,
        target: Callable[[np.ndarray, np.ndarray, float, str], np.ndarray],
    ):
        with warnings.catch_warnings():  # its collision library warns of its own rename
            warnings.simplefilter("ignore", DeprecationWarning)
            import placo

        scene, _, self.kind = case.partition("-")
        self.impl, self.scene, self.dt, self._target = "placo", scene, dt, target
        self.model = model = scenes.load(scene)
        facts = scenes.facts(scene)
        cfg = Configuration.from_keyframe(model, facts.home_keyframe)
        self.frame = facts.tool_frame
        with tempfile.TemporaryDirectory() as folder:
            path = os.path.join(folder, f"{scene}.urdf")
            with open(path, "w") as f:
                f.write(to_urdf(model, facts.tool_frame, facts.tool_frame_type))
            self.robot = robot = placo.RobotWrapper(path)
        joints = chain_joints(model, facts.tool_frame, facts.tool_frame_type)
        self._names = list(robot.joint_names())
        self._qpos = [int(model.jnt_qposadr[j]) for j in joints]
        vmax = scenes.velocity_limits(model)
        for name, j, a in zip(self._names, joints, self._qpos):
            robot.set_joint(name, float(cfg.q[a]))
            robot.set_velocity_limit(name, float(vmax[model.jnt_dofadr[j]]))
        self.solver = solver = placo.KinematicsSolver(robot)
        solver.mask_fbase(True)
        solver.enable_velocity_limits(True)
        solver.dt = dt
        solver.add_regularization_task(lam2)
        robot.update_kinematics()
        self.T0 = np.array(robot.get_T_world_frame(self.frame))
        self.task = solver.add_frame_task(self.frame, self.T0)
        self.task.configure("tool", "soft", 1.0, 1.0)
        if scene == "panda":
            posture = solver.add_joints_task()
            posture.set_joints({n: float(cfg.q[a]) for n, a in zip(self._names, self._qpos)})
            posture.configure("posture", "soft", PLACO_POSTURE_WEIGHT)
        self.times = np.empty(ticks)
        self.q = np.empty((ticks, model.nq))
        self.v = np.empty((ticks, model.nv))
        self.failures = 0

    def tick(self, k: int, record_problem: bool = False) -> None:
        """Tick ``k``: the target at ``k·dt`` on PlaCo's start pose, then the timed
        solve (``record_problem``: no problem to record)."""
        self.task.T_world_frame = self._target(self.T0[:3, 3], self.T0[:3, :3], k * self.dt,
                                               self.kind)  # fmt: skip
        robot, solver = self.robot, self.solver
        t0 = time.perf_counter_ns()
        try:
            dq = solver.solve(True)
            robot.update_kinematics()
        except RuntimeError:  # PlaCo's QP found no solution: hold still
            self.failures += 1
            dq = np.zeros(robot.model.nv)
        t1 = time.perf_counter_ns()
        self.times[k] = (t1 - t0) * 1e-3
        q = [robot.get_joint(n) for n in self._names]
        self.q[k, self._qpos] = q
        self.v[k] = np.asarray(dq)[6:] / self.dt  # the floating base's 6 first


def compile_times() -> tuple[float, float]:
    """Seconds to make a first compiled Solver in a fresh process: with an empty numba
    cache (the first use after an install: the kernel compiles) and with the cache
    filled (every later process: it loads)."""
    code = (
        "import time, qpik; m = qpik.scenes.load('ur5e'); t = time.perf_counter(); "
        "s = qpik.Solver([qpik.FrameTask('attachment_site')], [qpik.VelocityLimit(m)]); "
        "assert s.path == 'compiled', s.path; print(time.perf_counter() - t)"
    )
    env = {k: v for k, v in os.environ.items() if k != "QPIK_PURE"}

    def run(cache: str) -> float:
        out = subprocess.run(
            [sys.executable, "-c", code],
            env={**env, "NUMBA_CACHE_DIR": cache},
            capture_output=True,
            text=True,
            check=True,
        )
        return float(out.stdout.strip().splitlines()[-1])

    with tempfile.TemporaryDirectory() as cache:
        return run(cache), run(cache)

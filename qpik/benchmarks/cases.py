"""The scenario of ``qpik bench`` (see :mod:`qpik.benchmarks.cli`): the target's
path, and one implementation (mink, qpik, qpik*, qpik on its NumPy reference, PlaCo)
running it tick by tick, timed.

The ``-collide`` cases add a collision-avoidance limit on the same ``COLLISION_PAIRS``
(10 geom pairs: five links against the floor, the wrist against the base, the shoulder
and the upper arm) to both sides — mink's ``CollisionAvoidanceLimit`` and qpik's, with
the same constructor arguments — and lower the circle to ``COLLISION_HEIGHT`` above the
floor, so that the floor rows bind while the tool circles.
"""

from __future__ import annotations

import gc
import time
from typing import TYPE_CHECKING, Any, cast

import mink
import numpy as np

from .. import backends, scenes
from ..configuration import Configuration
from ..controller import Controller
from ..limits import BoxLimit, ConfigurationLimit, RowLimit, VelocityLimit
from ..limits.collision_avoidance_limit import CollisionAvoidanceLimit
from ..solution import Solution
from ..solver import Solver
from ..tasks import FrameTask, PostureTask, Task
from .replay import REFERENCE, qpsolvers_name
from .tick_peers import PlacoSide, placo_missing, reference_path

if TYPE_CHECKING:
    from ..problem import Problem

CASES = ["ur5e", "panda", "ur5e-reach", "panda-reach", "ur5e-collide"]
DT = 0.002
ALPHA = 0.5
LAMBDA2 = 1e-4
REFERENCE_IMPL = "qpik (NumPy)"
"""The side that runs qpik's Solver on the NumPy reference (the compiled path off)."""
BLOCK = 20
"""Ticks one side runs before the next takes over (each keeps its caches warm)."""
COLLISION_PAIRS = {
    "ur5e": [
        *((["floor"], [g]) for g in ("elbow", "forearm", "wrist_1", "wrist_2", "wrist_3")),
        *(([a], [b]) for a in ("wrist_2", "wrist_3") for b in ("base", "shoulder")),
        (["wrist_3"], ["upper_arm"]),
    ]
}
"""Ten geom pairs per scene for the ``-collide`` cases."""
COLLISION_SETTINGS: dict[str, Any] = {
    "gain": 0.85,
    "minimum_distance_from_collisions": 0.05,
    "collision_detection_distance": 0.15,
}
"""The same on both sides (mink's meaning: ``gain`` is the fraction of the gap closed
per tick)."""
COLLISION_HEIGHT = 0.12
"""Height of the circle's centre above the floor in the ``-collide`` cases (m)."""


def rescued(sol: Solution, backend: str) -> bool:
    """daqp's answer was used because ``backend``'s failed its checks (for daqp itself,
    a cold daqp's: then only ``reason`` tells)."""
    if sol.backend in backends.OWN:
        return False
    return sol.backend != backend or (bool(sol.reason) and sol.status == "optimal")


def moving_target(center: np.ndarray, R: np.ndarray, t: float, kind: str = "") -> np.ndarray:
    """The scenario's target pose at time ``t`` (s), orientation ``R``: a circle about
    ``center`` with 3 cm jumps (lowered toward the floor for ``collide``), or a point
    0.7 m ahead, out of reach (``reach``)."""
    T = np.eye(4)
    T[:3, :3] = R
    if kind == "reach":  # 0.7 m ahead: out of reach, the arm stretches into its ranges
        T[:3, 3] = center + np.array([0.7, 0.0, -0.1])
        return T
    if kind == "collide":  # the circle lowered toward the floor
        center = np.array([center[0], center[1], COLLISION_HEIGHT])
    w = np.pi  # rad/s: one turn in 2 s
    step = 0.03 if int(t / 0.5) % 2 else 0.0  # teleop-like 3 cm jumps: limits bind
    T[:3, 3] = center + np.array([0.1 * (np.cos(w * t) - 1.0), 0.1 * np.sin(w * t), step])
    return T


def limits_violation(model, q_hist: np.ndarray, v_hist: np.ndarray) -> tuple[float, float]:
    """The worst excess of a run (ticks × nq, ticks × nv) over the joint ranges (rad) and
    the speed limits (rad/s)."""
    lo, hi = model.jnt_range[:, 0], model.jnt_range[:, 1]
    vmax = scenes.velocity_limits(model)
    dq = max(float(np.max(lo - q_hist)), float(np.max(q_hist - hi)), 0.0)
    dv = max(float(np.max(np.abs(v_hist) - vmax)), 0.0)
    return dq, dv


class Side:
    """One implementation running the scenario: its configuration, tick, records."""

    task: mink.FrameTask | FrameTask  # mink's or qpik's, by impl

    def __init__(self, case: str, impl: str, backend: str, ticks: int):
        scene, _, self.kind = case.partition("-")
        self.model = model = scenes.load(scene)
        facts = scenes.facts(scene)
        self.cfg = Configuration.from_keyframe(model, facts.home_keyframe)
        q_home = model.key_qpos[model.key(facts.home_keyframe).id]
        frame = (facts.tool_frame, facts.tool_frame_type)
        T0 = self.cfg.get_transform_frame_to_world(*frame)
        self.center, self.R = T0.translation(), T0.rotation().as_matrix()
        self.impl, self.scene, self.backend = impl, scene, backend
        self.times = np.empty(ticks)
        self.q = np.empty((ticks, model.nq))
        self.v = np.empty((ticks, model.nv))
        self.qp_ticks = 0
        self.failures = 0  # mink: NoSolutionFound
        self.rescued = 0  # qpik: daqp rescued a failed answer of the backend
        self.kkt_max = 0.0  # qpik: worst checked KKT residual of the QP ticks
        posture = q_home if scene == "panda" else None
        if impl == "mink":
            self._init_mink(frame, posture)
        elif impl == REFERENCE_IMPL:
            with reference_path():
                self._init_qpik(frame, posture)
        else:
            self._init_qpik(frame, posture)

    def _init_mink(self, frame: tuple[str, str], posture: np.ndarray | None) -> None:
        model = self.model
        self.task = mink.FrameTask(*frame, position_cost=1.0, orientation_cost=1.0, gain=ALPHA)
        self.tasks: list[mink.Task] = [self.task]
        if posture is not None:
            task = mink.PostureTask(model, cost=1e-2)
            task.set_target(posture)
            self.tasks.append(task)
        names = [model.joint(j).name for j in range(model.njnt)]
        vmax = scenes.velocity_limits(model)
        self.limits = [
            mink.ConfigurationLimit(model),
            mink.VelocityLimit(model, dict(zip(names, vmax))),
        ]
        if self.kind == "collide":
            pairs = COLLISION_PAIRS[self.scene]
            self.limits.append(mink.CollisionAvoidanceLimit(model, pairs, **COLLISION_SETTINGS))
        self.mink_solver = qpsolvers_name(self.backend)
        self.mink_options: dict[str, Any] = {"verbose": False} if self.mink_solver == "osqp" else {}

    def _init_qpik(self, frame: tuple[str, str], posture: np.ndarray | None) -> None:
        model = self.model
        self.task = FrameTask(
            *frame, position_cost=1.0, orientation_cost=1.0, gain=ALPHA / DT, model=model
        )
        tasks: list[Task] = [self.task]
        if posture is not None:
            task = PostureTask(model, cost=1e-2, gain=ALPHA / DT)
            task.set_target(posture)
            tasks.append(task)
        limits: list[BoxLimit | RowLimit] = [ConfigurationLimit(model), VelocityLimit(model)]
        if self.kind == "collide":
            pairs = COLLISION_PAIRS[self.scene]
            limits.append(CollisionAvoidanceLimit(model, pairs, **COLLISION_SETTINGS))
        self.solver = Solver(
            tasks,
            limits,
            damping=np.sqrt(LAMBDA2),
            backend=self.backend,
            always_qp=self.impl == "qpik*",
            curvature=0.0,  # mink's problem, term for term: the trajectories are compared
        )
        self.controller = Controller(self.solver, self.cfg, DT)  # no listeners
        self.problems: list = []

    def tick(self, k: int, record_problem: bool = False) -> None:
        T = moving_target(self.center, self.R, k * DT, self.kind)
        cfg = self.cfg
        if self.impl == "mink":
            self.task.set_target(mink.SE3.from_matrix(T))
            t0 = time.perf_counter_ns()
            try:
                v = mink.solve_ik(
                    cfg,
                    self.tasks,
                    DT,
                    self.mink_solver,
                    damping=LAMBDA2,
                    limits=self.limits,
                    **self.mink_options,
                )
            except mink.exceptions.NoSolutionFound:
                self.failures += 1  # a mink user would have to stop or hold here
                v = np.zeros(self.model.nv)
            cfg.integrate_inplace(v, DT)
            t1 = time.perf_counter_ns()
        else:
            cast(FrameTask, self.task).set_target(T)  # qpik's (before the timed region)
            t0 = time.perf_counter_ns()
            sol = self.controller.step()  # solve + integrate_inplace
            t1 = time.perf_counter_ns()
            v = sol.qdot
            self._record(sol, record_problem)
        self.times[k] = (t1 - t0) * 1e-3
        self.q[k] = cfg.data.qpos
        self.v[k] = v

    def _record(self, sol: Solution, record_problem: bool) -> None:
        """What a qpik tick says of its QP (outside the timed region)."""
        if sol.backend != backends.CLOSED_FORM:
            self.qp_ticks += 1
        if sol.kkt_residual is not None:
            self.kkt_max = max(self.kkt_max, sol.kkt_residual)
        self.rescued += rescued(sol, self.backend)
        if record_problem:
            self.problems.append(cast("Problem", self.solver.problem).copy())  # after a tick


def run_case(case: str, backend: str, ticks: int, peers: bool = False) -> dict:
    """Run ``case`` ("ur5e", "panda", or "<scene>-reach") on every implementation; with
    ``peers``, also on qpik's NumPy reference and on PlaCo (where it is installed and the
    case has no collision rows)."""
    impls = ["mink", "qpik", "qpik*"] + ([REFERENCE_IMPL] if peers else [])
    sides: dict[str, Any] = {impl: Side(case, impl, backend, ticks) for impl in impls}
    if peers and placo_missing() is None and "collide" not in case:
        sides["placo"] = PlacoSide(case, ticks, LAMBDA2, DT, moving_target)
    order = list(sides.values())
    gc.collect()
    gc.disable()  # for every side alike: no collector pauses inside a timed tick
    try:
        for start in range(0, ticks, BLOCK):
            turn = order if (start // BLOCK) % 2 == 0 else order[::-1]
            for side in turn:
                record = side.impl == "qpik" and backend == REFERENCE
                for k in range(start, min(start + BLOCK, ticks)):
                    side.tick(k, record_problem=record)
    finally:
        gc.enable()
    return {"case": case, "backend": backend, "sides": sides}

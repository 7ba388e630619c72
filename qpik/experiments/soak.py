"""``qpik soak``: long seeded runs that try to make a limit give way, a NaN appear, an
exception escape, or an answer called optimal fail its check.

Scenario per case (deterministic for a seed): the scene's tool follows a pose target
that jumps every 0.2 s to a random point of a 1.2 m box in front of the arm (random
orientation within ±0.6 rad of the start, random linear feedforward velocity up to
0.3 m/s between jumps); the Panda also keeps a light posture task. Limits: the scene's
speed limits, its joint ranges (``ConfigurationLimit``) and an acceleration limit of
``ACCEL`` rad/s². dt = 2 ms, λ = 0.01. Every tick is checked:

- **range**: each limited joint stays inside its range (≤ ``TOL`` outside);
- **speed**: |q̇| ≤ the speed limit + ``TOL``;
- **acceleration**: |q̇ − q̇_prev| ≤ a·dt + ``TOL``, except on joints where the
  acceleration box does not meet the speed and range boxes — there those win by the
  priority rule, and the command must sit on their nearest edge;
- **finite**: no NaN or inf in q̇;
- **optimal means checked**: on every QP tick, the answer's KKT residual is within the
  tolerance of the backend that produced it (``Solution.kkt_residual``);
- **no exception** escapes ``Controller.step``.

The checks themselves are :mod:`qpik.experiments.soak_checks`; this module is the
scenario (its targets, the controller, the bounds above) and the run that feeds it.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
from mink import SO3

from .. import backends, scenes
from ..backends.chain import RESCUE, RESCUE_SETTINGS
from ..configuration import Configuration
from ..controller import Controller
from ..limits import AccelerationLimit, ConfigurationLimit, VelocityLimit
from ..solver import Solver
from ..tasks import FrameTask, PostureTask
from . import soak_edges
from .soak_checks import EDGE_FAILURES, Report, TickChecks, verify  # noqa: F401 - importable here

DT = 0.002
"""Control period (s)."""
ACCEL = 30.0
"""Acceleration limit of every joint (rad/s²)."""
JUMP_S = 0.2
"""Seconds between target jumps."""
BOX_M = 1.2
"""Edge of the cube the targets jump in (m)."""
TOL = 1e-9
"""Largest limit excess counted as rounding (rad, rad/s)."""
MODES = ("qp", "clip", "scale")
SCENARIOS = ("jumps", "stretch", *soak_edges.SCENARIOS)
"""``jumps``: the scenario above. ``stretch``: the same with targets in a cube three
times as large (mostly out of reach: the arm stretches into its ranges), no posture
task and no damping (λ = 0, no curvature term) — singular H on the redundant Panda,
where quadprog fails and daqp rescues, and the range and acceleration limits bind. ``collide`` and
``collide-accel``: the edges of the constraint set — collisions, a Cartesian speed
limit, starts in penetration, without and with the acceleration limit
(:mod:`qpik.experiments.soak_edges`)."""
VERIFY_EVERY = 10
"""Every this many QP ticks, the tick's problem is solved again by a cold daqp and the
command's relative objective gap to that optimum must be within the tolerance of the
backend that produced the command (an independent check of "optimal")."""


class _Targets:
    """Seeded random pose targets with a linear feedforward between jumps."""

    def __init__(self, rng: np.random.Generator, T0: np.ndarray, box_m: float = BOX_M):
        self.rng, self.T0, self.box_m = rng, T0, box_m
        self.center = T0[:3, 3] + np.array([0.1, 0.0, 0.0])

    def jump(self) -> None:
        rng = self.rng
        self.p = self.center + rng.uniform(-self.box_m / 2, self.box_m / 2, 3)
        self.v = rng.uniform(-1.0, 1.0, 3) * 0.3 / np.sqrt(3.0)
        axis = rng.normal(size=3)
        angle = rng.uniform(-0.6, 0.6)
        R = SO3.exp(angle * axis / np.linalg.norm(axis)).as_matrix()
        self.R = R @ self.T0[:3, :3]
        self.t0: float | None = None

    def pose(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        if self.t0 is None:
            self.t0 = t
        T = np.eye(4)
        T[:3, :3] = self.R
        T[:3, 3] = self.p + self.v * (t - self.t0)
        return T, np.r_[self.v, 0.0, 0.0, 0.0]


def make_controller(
    scene: str, backend: str, mode: str, scenario: str = "jumps"
) -> tuple[Controller, FrameTask]:
    """The soak's controller for one case (see :data:`SCENARIOS`)."""
    if scenario in soak_edges.SCENARIOS:
        return soak_edges.make_controller(scene, backend, mode, scenario, DT, ACCEL)
    model = scenes.load(scene)
    facts = scenes.facts(scene)
    cfg = Configuration.from_keyframe(model, facts.home_keyframe)
    tool = FrameTask(facts.tool_frame, facts.tool_frame_type, orientation_cost=0.3, gain=10.0)
    tasks: list = [tool]
    if model.nv > 6 and scenario == "jumps":
        posture = PostureTask(model, 1e-2, gain=1.0)
        posture.set_target_from_configuration(cfg)
        tasks.append(posture)
    limits = [VelocityLimit(model), ConfigurationLimit(model), AccelerationLimit(model, ACCEL)]
    if scenario == "jumps":
        solver = Solver(tasks, limits, damping=0.01, backend=backend, limit_mode=mode)
    else:  # λ = 0 on every tick: no curvature term either
        solver = Solver(tasks, limits, damping=0.0, curvature=0.0, backend=backend, limit_mode=mode)
    return Controller(solver, cfg, DT), tool


def run_case(
    scene: str,
    backend: str,
    mode: str,
    ticks: int,
    seed: int = 0,
    progress: Callable[[int], None] | None = None,
    scenario: str = "jumps",
) -> Report:
    """Soak one (scene, backend, limit mode) for ``ticks`` ticks; see the module docs."""
    ctrl, tool = make_controller(scene, backend, mode, scenario)
    checks = TickChecks(ctrl, TOL, ACCEL)  # the scenario's bounds, read as the run starts
    report = Report(scene, backend, mode, scenario=scenario)
    rng = np.random.default_rng(seed)
    jump, follow = _target_driver(ctrl, tool, scenario, rng)
    edges = soak_edges.EdgeChecks(ctrl, tool) if scenario in soak_edges.SCENARIOS else None
    reference = backends.make(RESCUE, **RESCUE_SETTINGS)  # takes a semidefinite H
    jump_every = round(JUMP_S / DT)
    prev = np.zeros(ctrl.model.nv)
    start = time.perf_counter()
    for k in range(ticks):
        jumped = k % jump_every == 0
        if jumped and jump(k // jump_every):  # a new start: nothing carries over
            prev = np.zeros(ctrl.model.nv)
            if edges is not None:
                edges.restart()
        follow()
        if edges is not None:
            edges.before_tick()
        try:
            sol = ctrl.step()
        except Exception as exc:  # counted, reported, and the run goes on
            report.exceptions += 1
            report.note(f"{type(exc).__name__}: {exc}")
            ctrl.solver.reset()
            prev = np.zeros(ctrl.model.nv)
        else:
            checks.check(report, sol, prev)
            if edges is not None:
                words = edges.tick(sol, jumped, checks.row_tolerance(sol))
                if words:
                    report.note(words)
            if sol.kkt_residual is not None and report.qp_ticks % VERIFY_EVERY == 0:
                verify(report, ctrl, sol, reference)
            prev = sol.qdot
        report.ticks += 1
        if progress is not None and (k + 1) % 1000 == 0:
            progress(1000)
    if progress is not None:
        progress(ticks % 1000)
    if edges is not None:
        report.counts.update(edges.counts)
        report.worst_cartesian = edges.worst["cartesian"]
    report.seconds = time.perf_counter() - start
    return report


def _target_driver(
    ctrl: Controller, tool: FrameTask, scenario: str, rng: np.random.Generator
) -> tuple[Callable[[int], bool], Callable[[], None]]:
    """``(jump, follow)`` of the scenario's target: ``jump(n)`` at the n-th jump (True
    when it also put the arm somewhere new, the solver reset), ``follow()`` every tick."""
    T0 = tool_pose(ctrl, tool)
    if scenario in soak_edges.SCENARIOS:
        targets = soak_edges.EdgeTargets(rng, ctrl.model, ctrl.configuration.q)

        def jump_edges(n: int) -> bool:
            T = T0.copy()
            T[:3, 3] = targets.next_target()
            tool.set_target(T)
            if n == 0 or n % soak_edges.PENETRATE_EVERY:
                return False
            ctrl.configuration.update(targets.penetrating_start())
            ctrl.solver.reset()
            return True

        return jump_edges, lambda: None
    moving = _Targets(rng, T0, BOX_M if scenario == "jumps" else 3.0 * BOX_M)

    def jump_free(n: int) -> bool:
        moving.jump()
        return False

    def follow() -> None:  # the target moves with its feedforward
        tool.set_target(*moving.pose(ctrl.time))

    return jump_free, follow


def tool_pose(ctrl: Controller, tool: FrameTask) -> np.ndarray:
    """The tool frame's pose at the controller's configuration (4×4)."""
    T = ctrl.configuration.get_transform_frame_to_world(tool.frame_name, tool.frame_type)
    return T.as_matrix()

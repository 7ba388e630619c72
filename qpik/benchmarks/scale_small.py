"""``qpik bench scale``'s small-N lines: what one :class:`~qpik.batch.BatchSolver` call
costs against the ``Solver.solve`` calls it replaces, where a fleet is a few robots.

Members as the lockstep table's "near targets" case (each 2 cm and ≤ 3° from its own
target, UR5e, pose task + ConfigurationLimit + VelocityLimit, λ = 0.01). For N = 1, 4,
16 and 64: one ``BatchSolver.solve`` with per-member targets against N ×
(``set_target`` + ``Solver.solve``) on configurations whose kinematics are already
computed. For one member on the task's own target, ``BatchSolver.solve`` against one
``Solver.solve`` — which starts from the configuration's kinematics, where the batch
call computes them from q — and against ``Configuration.update`` + ``Solver.solve``,
the same work. Every side reads its ``qdot``; medians of :data:`BLOCKS` blocks of
:data:`CALLS` calls, the sides taking turns.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import mink
import numpy as np

from .. import scenes
from ..batch import BatchSolver
from ..configuration import Configuration
from ..limits import ConfigurationLimit, VelocityLimit
from ..sampling import random_configuration, random_quaternion
from ..solver import Solver
from ..tasks import FrameTask
from .report import Report

SIZES = (1, 4, 16, 64)
"""The fleet sizes timed."""
BLOCKS, CALLS = 15, 200
"""Blocks a side (the median is printed) and calls per block."""


def near_target(model: object, site: str, q: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A target pose (4 × 4) 2 cm and ≤ 3° from the site's pose at ``q``: a teleop tick's."""
    T = Configuration(model, q).get_transform_frame_to_world(site, "site")
    dT = mink.SE3.from_rotation_and_translation(
        mink.SO3(random_quaternion(rng, max_angle=0.05)), rng.uniform(-0.02, 0.02, 3)
    )
    return (T @ dT).as_matrix()


def _median_us(sides: dict[str, Callable[[], object]], calls: int) -> dict[str, float]:
    """µs per call of each side: the median of :data:`BLOCKS` blocks, taking turns."""
    times: dict[str, list[float]] = {name: [] for name in sides}
    for _ in range(BLOCKS):
        for name, run in sides.items():
            t0 = time.perf_counter()
            for _ in range(calls):
                run()
            times[name].append((time.perf_counter() - t0) / calls)
    return {name: 1e6 * float(np.median(v)) for name, v in times.items()}


def small_fleets(report: Report | None = None) -> None:
    """Print the small-N table and the one-member line (module docstring)."""
    model = scenes.load("ur5e")
    site = scenes.facts("ur5e").tool_frame
    task = FrameTask(site, gain=2.0, model=model)
    limits = [ConfigurationLimit(model), VelocityLimit(model)]
    rng = np.random.default_rng(3)
    Q = np.array([random_configuration(model, rng, shrink=0.8) for _ in range(max(SIZES))])
    targets = np.array([near_target(model, site, q, rng) for q in Q])
    task.set_target(targets[0])
    batch = BatchSolver(model, [task], limits, damping=0.01)
    solver = Solver([task], limits, damping=0.01, curvature=0.0)  # as BatchSolver: no κ term
    cfgs = [Configuration(model, q) for q in Q]
    print("small fleets, ur5e, near targets, µs per call: one BatchSolver.solve with "
          "per-member targets against N x (set_target + Solver.solve)")  # fmt: skip
    print(f"{'N':>4}{'BatchSolver':>13}{'N x Solver.solve':>18}{'ratio':>8}")
    table = report.table(
        "Small fleets, ur5e, near targets: µs per call (medians; every side reads qdot)",
        ("N", "BatchSolver", "N × Solver.solve", "ratio"),
    ) if report is not None else None  # fmt: skip
    for n in SIZES:
        Qn, Tn, pairs = Q[:n], targets[:n], list(zip(cfgs[:n], targets[:n]))

        def loop(pairs: list = pairs) -> None:
            for cfg, T in pairs:
                task.set_target(T)
                solver.solve(cfg, 0.002).qdot  # noqa: B018 - read, as a caller does

        def lockstep(Qn: np.ndarray = Qn, Tn: np.ndarray = Tn) -> object:
            return batch.solve(Qn, 0.002, Tn).qdot

        us = _median_us({"batch": lockstep, "loop": loop}, max(CALLS // n, 10))
        ratio = us["batch"] / us["loop"]
        print(f"{n:>4}{us['batch']:>13.2f}{us['loop']:>18.2f}{ratio:>8.2f}")
        if table is not None:
            table.add(str(n), f"{us['batch']:.2f}", f"{us['loop']:.2f}", f"{ratio:.2f}")
    one_member(batch, solver, task, targets[0], cfgs[0], report)


def one_member(
    batch: BatchSolver, solver: Solver, task: FrameTask, T: np.ndarray, cfg: Configuration,
    report: Report | None,
) -> None:  # fmt: skip
    """Print the one-member line: the task's own target (module docstring)."""
    task.set_target(T)
    Q, q = cfg.q[None, :].copy(), cfg.q.copy()

    def update_and_solve() -> object:
        cfg.update(q)
        return solver.solve(cfg, 0.002).qdot

    us = _median_us(
        {
            "batch": lambda: batch.solve(Q, 0.002).qdot,
            "solve": lambda: solver.solve(cfg, 0.002).qdot,
            "update": update_and_solve,
        },
        CALLS,
    )
    line = (
        f"one member, its task's own target: BatchSolver.solve {us['batch']:.2f} µs, "
        f"Solver.solve {us['solve']:.2f} µs ({us['batch'] / us['solve']:.2f}x), "
        f"Configuration.update + Solver.solve {us['update']:.2f} µs "
        f"({us['batch'] / us['update']:.2f}x)"
    )
    print(line)
    if report is not None:
        report.note(f"Small fleets, {line}.")

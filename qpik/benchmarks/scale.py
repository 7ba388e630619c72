"""``qpik bench scale``: throughput of many robots and many poses, against the one-at-a-
time path timed in the same process.

- **Lockstep ticks**: N UR5e configurations, pose task + ConfigurationLimit +
  VelocityLimit, λ = 0.01, in two cases: each member 2 cm and ≤ 3° from its own target
  (a fleet's teleop tick; drawn within the middle 80 % of the ranges), and members spread
  over a third of the ranges about home with one far target (the speed limits bind on
  most). One :class:`~qpik.batch.BatchSolver` call on the compiled path, one on its NumPy
  reference, N ``Solver.solve`` calls, and the floor — MuJoCo's kinematics and the
  tool's Jacobian alone, on the compiled path's lanes — in µs per robot-tick (medians
  over ``--repeats`` blocks of :data:`LOCKSTEP_BLOCK` ticks a side).
- **Tiny damping**: the closed form of N UR5e tick problems at λ² = 1e-12 and 1e-4, and
  the SVD on the same problems (the factorisation a solver without a checked Cholesky
  needs at λ² this small).
- **Batch IK**: the IK bench's random reachable poses from random starts
  (:func:`qpik.benchmarks.targets.poses`): :func:`qpik.solve_ik_batch` on all of them
  (on the compiled path and on its NumPy reference) against a loop of
  :func:`qpik.solve_ik` and a loop of TRAC-IK (when ``pytracik`` is installed), ms per
  pose; success judged by MuJoCo's FK as in the IK bench.
- **Reachability map**: the same small UR5e map with the local engine on 1 and 2
  workers and with Ray (a local instance with 2 CPUs, when ``ray`` is installed),
  seconds per map, and whether the maps are identical.

Timings are figures only. The checks, printed last (``check <figure> = 0: ok`` or
``: FAILED (<count>, <where>)``; ``--check`` exits with status 1 when one fails): no
batch-IK success that MuJoCo's FK refutes, and no engine's map that differs from the
local engine's on one worker. ``--markdown FILE`` also writes the tables, the lines and
the checks as Markdown (:class:`qpik.benchmarks.report.Report`).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from .. import scenes
from ..backends.closed_form import dls_from_svd, solve_unconstrained, svd
from ..batch import BatchSolver
from ..configuration import Configuration
from ..ik import solve_ik, solve_ik_batch
from ..limits import ConfigurationLimit, VelocityLimit
from ..problem import Problem, build_problem
from ..sampling import random_configuration
from ..solver import Solver
from ..tasks import FrameTask
from ..terminal import count
from . import ik_peers as peers
from .checks import Checks
from .ik_judge import ORIENTATION_TOL, POSITION_TOL, Judge
from .report import Report, Table, add_markdown_argument, finish, run_environment
from .scale_maps import MAP, has_ray, reachability, time_maps  # noqa: F401 - MAP: importable here
from .scale_small import near_target, small_fleets
from .targets import poses
from .tick_peers import reference_path

LOCKSTEP_BLOCK = 5
"""Ticks each side runs in a row before the other takes over (as the tick bench's
blocks): a batch tick right after N ``Solver.solve`` calls would start with cold
caches, which a fleet ticking alone does not."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robots", type=count(1), default=4096, help="lockstep members (default 4096)")
    p.add_argument("--poses", type=count(1), default=2000, help="batch IK poses per arm")
    p.add_argument("--repeats", type=count(1), default=5, help="lockstep repeats (median)")
    p.add_argument(
        "--check",
        action="store_true",
        help="exit 1 if a batch-IK success fails MuJoCo's FK or an engine's reachability "
        "map differs from the local engine's on one worker; timings are never checked",
    )
    add_markdown_argument(p)


def main(args: argparse.Namespace) -> int:
    print(f"qpik bench scale: {run_environment(['ray', 'pytracik'])}")
    report = Report(
        "qpik bench scale",
        add_arguments,
        args,
        peers={"tracik": peers.unavailable("tracik") is None, "ray": has_ray()},
    )
    checks = Checks()
    timed = time_maps()  # printed last; measured before the lockstep's MjData (time_maps)
    lockstep(args.robots, args.repeats, report)
    small_fleets(report)
    tiny_damping(args.robots, args.repeats, report)
    table = report.table(
        "Batch IK: ms per pose; each ratio: that column's time over solve_ik_batch's",
        (
            "scene",
            "poses",
            "solve_ik_batch ms",
            "solved %",
            "NumPy reference ms",
            "NumPy / batch",
            "solve_ik loop ms",
            "loop / batch",
            "TRAC-IK loop ms",
            "TRAC-IK / batch",
        ),
    )
    for scene in ("ur5e", "panda"):
        batch_ik(scene, args.poses, checks, table)
    reachability(checks, report, timed)
    print()
    checks.print()
    finish(report, checks, args.markdown)
    return checks.status(args)


def lockstep(n: int, repeats: int, report: Report | None = None) -> None:
    """Print the lockstep table (module docstring)."""
    print(
        f"lockstep, ur5e, N={n}, µs per robot-tick: BatchSolver on the compiled path "
        "and on its NumPy reference, Solver.solve per member, and the floor — MuJoCo's "
        "kinematics and the tool's Jacobian alone, on the same lanes"
    )
    print(f"{'case':<16}{'compiled':>10}{'NumPy':>9}{'Solver.solve':>14}{'floor':>8}"
          f"{'compiled/floor':>16}")  # fmt: skip
    table = Table(
        f"Lockstep ticks, ur5e, N = {n}: µs per robot-tick (the median of {repeats} blocks "
        f"× {LOCKSTEP_BLOCK} ticks a side)",
        ("case", "compiled", "NumPy", "Solver.solve", "floor", "compiled/floor"),
    )
    if report is not None:
        report.add(table)
    for case in ("near targets", "limits binding"):
        us = _lockstep_case(n, repeats, case)
        c, floor = us["compiled"], us["floor"]
        print(
            f"{case:<16}{c:>10.2f}{us['NumPy']:>9.2f}{us['Solver.solve']:>14.2f}"
            f"{floor:>8.2f}{c / floor:>16.2f}"
        )
        table.add(
            case,
            f"{c:.2f}",
            f"{us['NumPy']:.2f}",
            f"{us['Solver.solve']:.2f}",
            f"{floor:.2f}",
            f"{c / floor:.2f}",
        )


def _lockstep_case(n: int, repeats: int, case: str) -> dict[str, float]:
    """µs per robot-tick of each side on one case: members in the middle 80 % of the
    ranges each 2 cm and ≤ 3° from its target (``"near targets"``), or spread over a
    third of the ranges about home with one target 0.4 m off (``"limits binding"``:
    the speed limits bind on most members)."""
    model = scenes.load("ur5e")
    site = scenes.facts("ur5e").tool_frame
    task = FrameTask(site, gain=2.0 if case == "near targets" else 50.0, model=model)
    task.set_target(np.eye(4))
    limits = [ConfigurationLimit(model), VelocityLimit(model)]
    rng = np.random.default_rng(0)
    if case == "near targets":
        Q = np.array([random_configuration(model, rng, shrink=0.8) for _ in range(n)])
        targets = np.array([near_target(model, site, q, rng) for q in Q])
    else:
        lo, hi = model.jnt_range.T
        home = model.key_qpos[0]
        Q = np.clip(home + rng.uniform(-1, 1, (n, model.nq)) * (hi - lo) / 6, lo, hi)
        T = Configuration(model, home).get_transform_frame_to_world(site, "site").as_matrix()
        T[:3, 3] += [0.3, 0.2, -0.2]
        targets = np.tile(T, (n, 1, 1))
    batch = BatchSolver(model, [task], limits, damping=0.01)
    with reference_path():
        numpy_batch = BatchSolver(model, [task], limits, damping=0.01)
    solver = Solver([task], limits, damping=0.01, curvature=0.0)  # as BatchSolver: no κ term
    cfgs = [Configuration(model, q) for q in Q]
    lockstep = batch._compiled

    def solver_loop() -> None:
        for cfg, T in zip(cfgs, targets):
            task.set_target(T)
            solver.solve(cfg, 0.002)

    sides = {
        "compiled": lambda: batch.solve(Q, 0.002, targets),
        "NumPy": lambda: numpy_batch.solve(Q, 0.002, targets),
        "Solver.solve": solver_loop,
        "floor": (lambda: lockstep.floor(Q, task)) if lockstep is not None else None,
    }
    times: dict[str, list[float]] = {k: [] for k, f in sides.items() if f is not None}
    for _ in range(repeats):  # each side LOCKSTEP_BLOCK ticks in a row: warm, as a fleet runs
        for name in times:
            run = sides[name]
            assert run is not None
            for _ in range(LOCKSTEP_BLOCK):
                t0 = time.perf_counter()
                run()
                times[name].append(time.perf_counter() - t0)
    us = {k: 1e6 * float(np.median(v)) / n for k, v in times.items()}
    us.setdefault("floor", float("nan"))
    return us


def tiny_damping(n: int, repeats: int, report: Report | None = None) -> None:
    """Print the tiny-damping line: the closed form of N UR5e tick problems (random
    configurations, targets near the tool) at λ² = 1e-12 (mink's default) against
    λ² = 1e-4, and the SVD path on the same problems — the factorisation that a solver
    without a checked Cholesky falls back on at λ² this small."""
    model = scenes.load("ur5e")
    site = scenes.facts("ur5e").tool_frame
    task = FrameTask(site, gain=2.0, model=model)
    rng = np.random.default_rng(1)
    problems: dict[float, list[Problem]] = {1e-12: [], 1e-4: []}
    for _ in range(n):
        cfg = Configuration(model, random_configuration(model, rng, shrink=0.8))
        task.set_target(near_target(model, site, cfg.q, rng))
        for lam2, kept in problems.items():
            kept.append(build_problem(cfg, [task], float(np.sqrt(lam2)), [], 0.002))
    us = {}
    for lam2, kept in problems.items():
        runs = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            for P in kept:
                solve_unconstrained(P)
            runs.append(time.perf_counter() - t0)
        us[lam2] = 1e6 * np.median(runs) / n
    t0 = time.perf_counter()
    for P in problems[1e-12]:
        dls_from_svd(*svd(P.A), P.b, 1e-12)
    svd_us = 1e6 * (time.perf_counter() - t0) / n
    line = (
        f"tiny damping, ur5e, {n} tick problems: closed form at λ² = 1e-12 "
        f"{us[1e-12]:.1f} µs, at λ² = 1e-4 {us[1e-4]:.1f} µs "
        f"({us[1e-12] / us[1e-4]:.2f}x); by the SVD {svd_us:.1f} µs "
        f"({svd_us / us[1e-4]:.2f}x)"
    )
    print(line)
    if report is not None:
        report.note(f"Tiny damping, ur5e, {n} tick problems (µs per problem): "
                    f"{line.split(': ', 1)[1]}.")  # fmt: skip


def batch_ik(scene: str, n: int, checks: Checks, table: Table | None = None) -> None:
    """Print the batch-IK line of ``scene``; hold its check (no success refuted by
    MuJoCo's FK)."""
    model, site = scenes.load(scene), scenes.facts(scene).tool_frame
    P = poses(scene, n, 0)
    T, Q0 = np.array([p[0] for p in P]), np.array([p[1] for p in P])
    solve_ik_batch(model, site, T[:2], q0=Q0[:2])  # first calls (a compile, a load) untimed
    solve_ik(model, site, T[0], q0=Q0[0])
    t0 = time.perf_counter()
    r = solve_ik_batch(model, site, T, q0=Q0)
    t_batch = time.perf_counter() - t0
    with reference_path():
        t0 = time.perf_counter()
        solve_ik_batch(model, site, T, q0=Q0)
        t_numpy = time.perf_counter() - t0
    judge = Judge(model, site)
    ok = np.array([judge(q, t)[0] for q, t in zip(r.q, T)])
    m = min(n, 300)  # the one-at-a-time loops on a prefix (they are slower)
    t0 = time.perf_counter()
    for i in range(m):
        solve_ik(model, site, T[i], q0=Q0[i], seed=i)
    t_loop = (time.perf_counter() - t0) / m
    line = (
        f"batch IK, {scene}, {n} poses: solve_ik_batch {1e3 * t_batch / n:.3f} ms a pose, "
        f"{100 * ok.mean():.1f}% solved (on its NumPy reference {1e3 * t_numpy / n:.3f} ms, "
        f"{t_numpy / t_batch:.1f}x); solve_ik loop {1e3 * t_loop:.3f} ms "
        f"({t_loop * n / t_batch:.1f}x)"
    )
    tracik = ("-", "-")
    if peers.unavailable("tracik") is None:
        solver = peers.make("tracik", model, site, peers.Tolerances(POSITION_TOL, ORIENTATION_TOL))
        t0 = time.perf_counter()
        for i in range(m):
            solver.solve(T[i], Q0[i], i)
        t_tracik = (time.perf_counter() - t0) / m
        x = t_tracik * n / t_batch
        line += f"; TRAC-IK {1e3 * t_tracik:.3f} ms ({x:.1f}x)"
        tracik = (f"{1e3 * t_tracik:.3f}", f"{x:.1f}x")
    print(line)
    if table is not None:
        table.add(
            scene,
            n,
            f"{1e3 * t_batch / n:.3f}",
            f"{100 * ok.mean():.1f}",
            f"{1e3 * t_numpy / n:.3f}",
            f"{t_numpy / t_batch:.1f}x",
            f"{1e3 * t_loop:.3f}",
            f"{t_loop * n / t_batch:.1f}x",
            *tracik,
        )
    wrong = int(np.sum(r.success & ~ok))
    checks.hold(f"batch-IK successes refuted by MuJoCo's FK on {scene}", wrong, "=", 0,
                where=scene, fmt=".0f")  # fmt: skip

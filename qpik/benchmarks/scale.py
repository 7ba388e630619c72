"""``qpik bench scale``: throughput of many robots and many poses, against the one-at-a-
time path measured in the same run.

- **Lockstep ticks**: N UR5e configurations, pose task + ConfigurationLimit +
  VelocityLimit, λ = 0.01, in two cases: each member 2 cm and ≤ 3° from its own target
  (a fleet's teleop tick; drawn within the middle 80 % of the ranges), and members spread
  over a third of the ranges about home with one far target (the speed limits bind on
  most). One :class:`~qpik.batch.BatchSolver` call on the compiled path, one on its NumPy
  reference, N ``Solver.solve`` calls, and the floor — MuJoCo's kinematics and the
  tool's Jacobian alone, on the compiled path's lanes — in µs per robot-tick (medians
  over ``--repeats`` blocks of :data:`LOCKSTEP_BLOCK` ticks a side).
- **Tiny damping**: the closed form of N UR5e tick problems at λ² = 1e-12 and 1e-4, and
  the SVD on the same problems (what λ² ≤ 1e-10 cost before the checked Cholesky).
- **Batch IK**: the IK bench's random reachable poses from random starts
  (:func:`qpik.benchmarks.targets.poses`): :func:`qpik.solve_ik_batch` on all of them
  (on the compiled path and on its NumPy reference) against a loop of
  :func:`qpik.solve_ik` and a loop of TRAC-IK (when ``pytracik`` is installed), ms per
  pose; success judged by MuJoCo's FK as in the IK bench.
- **Reachability map**: the same small UR5e map with the local engine on 1 and 2
  workers and with Ray (a local instance with 2 CPUs, when ``ray`` is installed),
  seconds per map, and whether the maps are identical.

Timings are figures only; ``--check`` fails only when a map differs between engines or
batch IK claims a success MuJoCo's FK refutes.
"""

from __future__ import annotations

import argparse
import logging
import multiprocessing
import shutil
import tempfile
import time
from pathlib import Path

import mink
import numpy as np

from .. import scenes
from ..backends.closed_form import dls_from_svd, solve_unconstrained, svd
from ..batch import BatchSolver, solve_ik_batch
from ..configuration import Configuration
from ..ik import solve_ik
from ..limits import ConfigurationLimit, VelocityLimit
from ..problem import Problem, build_problem
from ..reachability import engines, job
from ..sampling import random_configuration, random_quaternion
from ..solver import Solver
from ..tasks import FrameTask
from . import ik_peers as peers
from .cli import run_environment
from .ik import ORIENTATION_TOL, POSITION_TOL, Judge
from .targets import poses
from .tick_peers import reference_path

LOCKSTEP_TARGET_US = 1.5
"""µs per robot-tick at N = 4096: the lockstep target (or :data:`LOCKSTEP_FLOOR_RATIO`
times the floor, whichever is lower)."""
LOCKSTEP_FLOOR_RATIO = 1.5
"""The lockstep target as a multiple of MuJoCo's kinematics and Jacobian alone."""
LOCKSTEP_BLOCK = 5
"""Ticks each side runs in a row before the other takes over (as the tick bench's
blocks): one batch tick right after N ``Solver.solve`` calls ran cold, 10-20% slower."""
MAP = job.Job("ur5e", resolution=0.1, orientations=8, chunk=512, restarts=8)
"""The reachability map timed."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robots", type=int, default=4096, help="lockstep members (default 4096)")
    p.add_argument("--poses", type=int, default=2000, help="batch IK poses per arm")
    p.add_argument("--repeats", type=int, default=5, help="lockstep repeats (median)")
    p.add_argument("--check", action="store_true", help="exit 1 on a wrong answer")


def main(args: argparse.Namespace) -> int:
    print(f"qpik bench scale: {run_environment(['ray', 'pytracik'])}")
    lockstep(args.robots, args.repeats)
    tiny_damping(args.robots, args.repeats)
    failures = []
    for scene in ("ur5e", "panda"):
        failures += batch_ik(scene, args.poses)
    failures += reachability()
    if failures:
        print("FAILED: " + "; ".join(failures))
        return 1 if args.check else 0
    print("checked: batch IK's successes hold by MuJoCo's FK; the maps agree across engines")
    return 0


def lockstep(n: int, repeats: int) -> None:
    """Print the lockstep table (module docstring)."""
    print(
        f"lockstep, ur5e, N={n}, µs per robot-tick: BatchSolver on the compiled path "
        "and on its NumPy reference, Solver.solve per member, and the floor — MuJoCo's "
        "kinematics and the tool's Jacobian alone, on the same lanes"
    )
    print(f"{'case':<16}{'compiled':>10}{'NumPy':>9}{'Solver.solve':>14}{'floor':>8}"
          f"{'compiled/floor':>16}{'target':>9}")  # fmt: skip
    for case in ("near targets", "limits binding"):
        us = _lockstep_case(n, repeats, case)
        c, floor = us["compiled"], us["floor"]
        target = min(LOCKSTEP_TARGET_US, LOCKSTEP_FLOOR_RATIO * floor)
        print(
            f"{case:<16}{c:>10.2f}{us['NumPy']:>9.2f}{us['Solver.solve']:>14.2f}"
            f"{floor:>8.2f}{c / floor:>16.2f}{'met' if c <= target else 'not met':>9}"
        )
    print(
        f"target: compiled <= {LOCKSTEP_TARGET_US:g} µs or <= {LOCKSTEP_FLOOR_RATIO:g}x "
        "the floor, whichever is lower"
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
        targets = np.array([_near(model, site, q, rng) for q in Q])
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


def tiny_damping(n: int, repeats: int) -> None:
    """Print the tiny-damping line: the closed form of N UR5e tick problems (random
    configurations, targets near the tool) at λ² = 1e-12 (mink's default) against
    λ² = 1e-4, and the SVD path on the same problems — what λ² ≤ 1e-10 cost before
    the checked Cholesky."""
    model = scenes.load("ur5e")
    site = scenes.facts("ur5e").tool_frame
    task = FrameTask(site, gain=2.0, model=model)
    rng = np.random.default_rng(1)
    problems: dict[float, list[Problem]] = {1e-12: [], 1e-4: []}
    for _ in range(n):
        cfg = Configuration(model, random_configuration(model, rng, shrink=0.8))
        task.set_target(_near(model, site, cfg.q, rng))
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
    print(
        f"tiny damping, ur5e, {n} tick problems: closed form at λ² = 1e-12 "
        f"{us[1e-12]:.1f} µs, at λ² = 1e-4 {us[1e-4]:.1f} µs "
        f"({us[1e-12] / us[1e-4]:.2f}x); by the SVD {svd_us:.1f} µs "
        f"({svd_us / us[1e-4]:.2f}x)"
    )


def _near(model, site, q, rng) -> np.ndarray:
    T = Configuration(model, q).get_transform_frame_to_world(site, "site")
    dT = mink.SE3.from_rotation_and_translation(
        mink.SO3(random_quaternion(rng, max_angle=0.05)), rng.uniform(-0.02, 0.02, 3)
    )
    return (T @ dT).as_matrix()


def batch_ik(scene: str, n: int) -> list[str]:
    """Print the batch-IK line of ``scene``; the failures ``--check`` counts."""
    model, site = scenes.load(scene), scenes.facts(scene).tool_frame
    P = poses(scene, n, 0)
    T, Q0 = np.array([p[0] for p in P]), np.array([p[1] for p in P])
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
    if peers.unavailable("tracik") is None:
        tracik = peers.make("tracik", model, site, peers.Tolerances(POSITION_TOL, ORIENTATION_TOL))
        t0 = time.perf_counter()
        for i in range(m):
            tracik.solve(T[i], Q0[i], i)
        t_tracik = (time.perf_counter() - t0) / m
        x = t_tracik * n / t_batch
        line += f"; TRAC-IK {1e3 * t_tracik:.3f} ms ({x:.1f}x; target >= 5x: "
        line += f"{'met' if x >= 5 else 'not met'})"
    print(line)
    wrong = int(np.sum(r.success & ~ok))
    return [f"{scene}: {wrong} batch-IK successes refuted by FK"] if wrong else []


def reachability() -> list[str]:
    """Print the reachability lines; a failure when the engines' maps differ.

    Timed from the job's start to its merged map. A local Ray instance is started
    before the clock (as a cluster is up before its jobs) and its start printed apart.
    Beside the engines, the bound this machine sets: two independent processes, each
    solving every other chunk with no engine at all — what two workers can do here."""
    names = [("local", 1), ("local", 2)]
    try:
        import ray  # noqa: F401

        names.append(("ray", 2))
    except ImportError:
        pass
    runs, maps, ray_start = {}, {}, None
    for engine, workers in names:
        seconds, maps[(engine, workers)], started = _timed_map(engine, workers)
        runs[(engine, workers)], ray_start = seconds, started or ray_start
    ref = maps[("local", 1)]
    same = all(np.array_equal(m["q"], ref["q"]) for m in maps.values())
    parts = [f"{e} x{w} {runs[(e, w)]:.1f} s" for e, w in names]
    speedup = runs[("local", 1)] / runs[("local", 2)]
    line = f"reachability map ({len(ref['centres'])} voxels x {MAP.orientations}): "
    line += ", ".join(parts) + f"; 1 -> 2 workers {speedup:.2f}x (target >= 1.8x)"
    if ("ray", 2) in runs:
        line += f"; ray / local x2 {runs[('ray', 2)] / runs[('local', 2)]:.2f} (target <= 1.2;"
        line += f" the local Ray instance's start, {ray_start:.1f} s, not counted)"
    print(line + f"; maps identical: {same}")
    bound = _two_processes()
    print(
        f"  this machine's bound: two independent processes solving half the chunks each "
        f"take {bound:.1f} s ({runs[('local', 1)] / bound:.2f}x one worker; the local "
        f"engine's x2 run is {runs[('local', 2)] / bound:.2f}x that)"
    )
    return [] if same else ["the engines' maps differ"]


def _timed_map(engine: str, workers: int) -> tuple[float, dict, float | None]:
    """``(seconds, map, seconds to start a local Ray instance or None)`` of :data:`MAP`
    on ``engine`` with ``workers``, in a scratch directory."""
    out = Path(tempfile.mkdtemp(prefix="qpik-map-"))
    ray_start = None
    try:
        if engine == "ray":
            import ray

            t0 = time.perf_counter()
            ray.init(
                num_cpus=workers,
                include_dashboard=False,
                log_to_driver=False,
                logging_level=logging.ERROR,
            )
            ray_start = time.perf_counter() - t0
        t0 = time.perf_counter()
        todo = job.prepare(out, MAP)
        engines.run(engine, MAP, out, todo, workers)
        merged = job.merge(out, MAP)
        return time.perf_counter() - t0, merged, ray_start
    finally:
        if engine == "ray":
            ray.shutdown()
        shutil.rmtree(out, ignore_errors=True)


def _half(parity: int) -> None:
    poses = job.JobPoses(MAP)
    for index in range(parity, poses.chunks, 2):
        poses.solve(index)


def _two_processes() -> float:
    """Seconds for two processes started together (``spawn``ed, as the local engine's
    workers), each solving every other chunk of :data:`MAP`, nothing written: the most
    two workers get from this machine."""
    context = multiprocessing.get_context("spawn")  # as the local engine's workers
    t0 = time.perf_counter()
    procs = [context.Process(target=_half, args=(k,)) for k in (0, 1)]
    for p in procs:
        p.start()
    for p in procs:
        p.join()
    seconds = time.perf_counter() - t0
    if any(p.exitcode != 0 for p in procs):
        raise RuntimeError(f"a bound process failed (exit codes {[p.exitcode for p in procs]})")
    return seconds

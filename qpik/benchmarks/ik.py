"""``qpik bench ik``: whole-configuration IK of qpik against its peers, timed in one run.

Poses (seeded, the same for every solver; :func:`qpik.benchmarks.targets.poses`): per
scene, ``--poses`` N configurations ``q_target`` drawn by
:func:`qpik.sampling.random_configuration` (uniform in the ranges) and the tool site's
pose at each by MuJoCo's FK — reachable by construction — each with a start ``q_start``
drawn the same way and a restart seed; every solver gets the same target, start and
seed. Solvers (:mod:`qpik.benchmarks.ik_peers`): ``qpik`` (:func:`qpik.solve_ik`, its
defaults) and the peers of ``--peers``: ``numpy`` (the same search on qpik's NumPy
reference), ``mink`` (a plain mink loop with qpik's damping law and iteration budget),
``tracik`` (TRAC-IK through ``pytracik``), ``rtb`` (the Robotics Toolbox's C++
``ik_LM``, Chan's damping), ``placo`` (PlaCo's kinematics solver iterated to the pose);
the last three read the URDF of :func:`qpik.urdf.to_urdf` and are skipped, with the
reason on one line, when their package is not installed (``pip install 'qpik[bench]'``).

Timing: one solve is the adapter's ``solve`` call, measured with ``time.perf_counter``
with the garbage collector off; the solvers take turns in blocks of :data:`BLOCK` poses
(the order rotated every block), so machine noise hits all alike while each runs with
its caches warm. Figures over all N solves, failures
included: the median and 95th percentile in ms, the median iteration count (``–``:
TRAC-IK does not report it), the median over the solves of time / iterations in µs
(each solve's set-up included), and the ratio of
qpik's median to each solver's (< 1: qpik faster).

Success, for every solver alike, is judged by the bench and not taken from the solver
(:mod:`qpik.benchmarks.ik_judge`): the returned ``q`` is inside the joint ranges
(exactly) and MuJoCo's FK of it puts the site within :data:`POSITION_TOL` m and
:data:`ORIENTATION_TOL` rad of the target (``‖p_d − p‖``, ``‖log(R_d Rᵀ)‖``).
Reported: the success rate, the worst position / orientation errors among the
successes, and ``claimed, wrong``: answers the solver called a success that fail this
judgement.

The checks, printed after the tables (``check <figure> ≤ <bound>: ok`` or ``: FAILED
(<worst>, <where>)``; ``--check`` exits with status 1 when a correctness check fails,
``--check-speed`` when a speed check does): on every scene, no qpik answer that claimed
success fails the judgement (outside the ranges or beyond the tolerances), and qpik's
success rate is at least :data:`SUCCESS_CHECK`; the speed checks, qpik's median solve
at most :data:`MEDIAN_BOUND_MS` and its 95th percentile at most :data:`P95_BOUND_MS`.
``--markdown FILE`` also writes the tables, the branch count and
the checks as Markdown (:class:`qpik.benchmarks.report.Report`).
"""

from __future__ import annotations

import argparse
import gc
import time

import numpy as np

from .. import scenes
from ..terminal import count, progress_bar
from . import ik_peers as peers
from .branches import branch_lines
from .checks import Checks, add_speed_check_argument
from .ik_batch import batch_table
from .ik_judge import ORIENTATION_TOL, POSITION_TOL, Judge, Runs
from .report import PEER_DISTS, Report, Table, add_markdown_argument, finish, run_environment
from .targets import poses

SUCCESS_CHECK = 0.999
"""The least success rate of qpik that ``--check`` accepts on a scene."""
NAMES = {
    "qpik": "qpik",
    "numpy": "qpik (NumPy)",
    "mink": "mink loop",
    "tracik": "TRAC-IK",
    "rtb": "RTB ik_LM",
    "placo": "PlaCo loop",
}
MEDIAN_BOUND_MS = 1.0
"""The speed checks of ``--check-speed``: qpik's median and 95th-percentile solve (ms)
on each scene."""
P95_BOUND_MS = 3.0


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--poses", type=count(1), default=300, help="random poses per scene (default 300)"
    )
    p.add_argument(
        "--scenes", nargs="+", default=["ur5e", "panda"], choices=scenes.names(), help="scenes"
    )
    p.add_argument(
        "--seed", type=count(0), default=0, help="seed of the poses, starts and restarts"
    )
    p.add_argument(
        "--peers",
        nargs="*",
        default=list(peers.PEERS),
        choices=peers.PEERS,
        help="peers to run beside qpik (default: all; those not installed are skipped)",
    )
    p.add_argument(
        "--branches",
        type=count(0),
        default=50,
        metavar="N",
        help="also count solve_ik_all's branches on N UR5e poses against a 10x search "
        "(default 50, ~1 min; 0: skip)",
    )
    p.add_argument(
        "--check",
        action="store_true",
        help=f"exit 1 if a qpik answer claimed success but misses {POSITION_TOL:g} m / "
        f"{ORIENTATION_TOL:g} rad by MuJoCo's FK or lies outside the ranges (solve_ik or "
        f"solve_ik_batch), or qpik solves fewer than {100 * SUCCESS_CHECK:g} %% of the poses",
    )
    add_speed_check_argument(p)
    add_markdown_argument(p)


def main(args: argparse.Namespace) -> int:
    asked = list(dict.fromkeys(args.peers))
    names = ["qpik", *_available(asked)]
    report = Report(
        "qpik bench ik",
        add_arguments,
        args,
        peers={p: p in names for p in asked if p in PEER_DISTS},
    )
    for name in asked:
        if name not in names:
            report.note(f"Peer {name} skipped: {peers.unavailable(name)}.")
    checks = Checks()
    _print_header(args.poses, args.seed, names)
    report.note(
        f"{args.poses} poses per scene, seed {args.seed}; success: MuJoCo's FK within "
        f"{POSITION_TOL:g} m / {ORIENTATION_TOL:g} rad of the target, inside the ranges."
    )
    bar = progress_bar(args.poses * len(args.scenes), "pose", "qpik bench ik")
    for scene in args.scenes:
        runs = run_scene(scene, names, args.poses, args.seed, bar.update)
        print()
        _print_table(scene, runs, report)
        hold_checks(scene, runs["qpik"], checks)
        print()
        batch_table(scene, poses(scene, args.poses, args.seed),
                    {n: NAMES[n] for n in names}, report, checks)  # fmt: skip
    bar.close()
    if args.branches:
        print()
        lines = branch_lines(args.branches, args.seed)
        print("\n".join(lines))
        report.note("Solution branches: " + " ".join(line + "." for line in lines))
    print()
    checks.print()
    finish(report, checks, args.markdown)
    return checks.status(args)


def _available(names: list[str]) -> list[str]:
    """The peers of ``names`` that can run; one line per skipped one."""
    out = []
    for name in names:
        reason = peers.unavailable(name)
        if reason is None:
            out.append(name)
        else:
            print(f"peer {name} skipped: {reason}")
    return out


BLOCK = 20
"""Poses a solver runs in a row before the next takes over (the order rotated every
block): each keeps its caches warm, as in the tick bench, and as a solver that runs
alone would; taking turns pose by pose would make every solve resume after another
solver's run (TRAC-IK's two threads among them) and time the cache misses."""


def run_scene(scene: str, names: list[str], n: int, seed: int, tick=None) -> dict[str, Runs]:
    """Every solver of ``names`` on the poses of ``scene``, taking turns block by block
    (:data:`BLOCK`); the answers are judged after each block, outside the timed runs."""
    model, site = scenes.load(scene), scenes.facts(scene).tool_frame
    tol = peers.Tolerances(POSITION_TOL, ORIENTATION_TOL)
    solvers = [peers.make(name, model, site, tol) for name in names]
    judge = Judge(model, site)
    runs = {name: Runs() for name in names}
    cases = poses(scene, n, seed)
    for b, start in enumerate(range(0, n, BLOCK)):
        block = cases[start : start + BLOCK]
        k = b % len(solvers)
        for solver in solvers[k:] + solvers[:k]:
            timed = [_timed(solver, T, q_start, pose_seed) for T, q_start, pose_seed in block]
            for (t, answer), (T, _, _) in zip(timed, block):
                runs[solver.name].add(t, answer, *judge(answer.q, T))
        if tick is not None:
            tick(len(block))
    return runs


def _timed(solver: peers.Solver, T: np.ndarray, q: np.ndarray, seed: int):
    """(s, answer) of one solve, the garbage collector off."""
    gc.disable()
    try:
        t0 = time.perf_counter()
        answer = solver.solve(T, q.copy(), seed)
        return time.perf_counter() - t0, answer
    finally:
        gc.enable()


_HEAD = (
    f"{'solver':<13}{'success %':>10}{'median ms':>11}{'p95 ms':>9}{'med iters':>11}"
    f"{'µs/iter':>9}{'worst pos m':>13}{'worst ori rad':>15}{'claimed, wrong':>16}"
    f"{'qpik/row median':>17}"
)


def _print_header(n: int, seed: int, names: list[str]) -> None:
    dists = {
        "mink": "mink",
        "tracik": "pytracik",
        "rtb": "roboticstoolbox-python",
        "placo": "placo",
    }
    print(
        f"qpik bench ik: {run_environment(['qpik', *(dists[k] for k in names if k in dists)])}"
        f"; {n} poses per scene, seed {seed}, success: MuJoCo FK within {POSITION_TOL:g} m "
        f"/ {ORIENTATION_TOL:g} rad, inside the ranges"
    )


_COLUMNS = (
    "solver",
    "success %",
    "median ms",
    "p95 ms",
    "med iters",
    "µs/iter",
    "worst pos m",
    "worst ori rad",
    "claimed, wrong",
    "qpik/row median",
)


def _print_table(scene: str, runs: dict[str, Runs], report: Report | None = None) -> None:
    print(f"{scene}:")
    print(_HEAD)
    print("-" * len(_HEAD))
    table = Table(scene, _COLUMNS)
    if report is not None:
        report.add(table)
    q_med = runs["qpik"].ms()[0]
    for name, r in runs.items():
        med, p95 = r.ms()
        its = np.asarray(r.iterations)
        reported = its.min() >= 0
        per_it = 1e6 * np.asarray(r.times_s)[its > 0] / its[its > 0]
        ok = np.asarray(r.errors)[np.asarray(r.ok)]
        worst = ok.max(axis=0) if len(ok) else (float("nan"),) * 2
        cells = (
            f"{100 * r.success():.1f}",
            f"{med:.3f}",
            f"{p95:.3f}",
            _num(np.median(its), reported, ".0f"),
            _num(np.median(per_it) if len(per_it) else 0.0, reported, ".1f"),
            f"{worst[0]:.1e}",
            f"{worst[1]:.1e}",
            f"{r.claimed_wrong():d}",
            f"{q_med / med:.2f}",
        )
        widths = (10, 11, 9, 11, 9, 13, 15, 16, 17)
        print(f"{NAMES[name]:<13}" + "".join(f"{c:>{w}}" for c, w in zip(cells, widths)))
        table.add(NAMES[name], *cells)


def _num(value: float, reported: bool, fmt: str) -> str:
    return format(value, fmt) if reported else "–"


def hold_checks(scene: str, q: Runs, checks: Checks) -> None:
    """Hold the checks on qpik's runs of ``scene`` (module docstring)."""
    wrong = [i for i, (c, o) in enumerate(zip(q.claimed, q.ok)) if c and not o]
    where = scene
    if wrong:
        ep, er = q.errors[wrong[0]]
        where = f"{scene}, first: pose {wrong[0]}, {ep:.1e} m / {er:.1e} rad"
    checks.hold(
        f"qpik's claimed successes that fail MuJoCo's FK or the ranges on {scene}",
        len(wrong),
        "=",
        0,
        where=where,
        fmt=".0f",
    )
    checks.hold(
        f"qpik's success rate on {scene}",
        100 * q.success(),
        "≥",
        100 * SUCCESS_CHECK,
        unit="%",
        fmt=".1f",
    )
    med, p95 = q.ms()
    checks.hold(f"qpik's median solve on {scene}", med, "≤", MEDIAN_BOUND_MS, unit="ms",
                fmt=".3f", speed=True)  # fmt: skip
    checks.hold(f"qpik's 95th-percentile solve on {scene}", p95, "≤", P95_BOUND_MS,
                unit="ms", fmt=".3f", speed=True)  # fmt: skip

"""``qpik bench ik``'s batch table: :func:`qpik.solve_ik_batch` on the scene's poses,
beside the one-pose-at-a-time loops of the fastest solvers, in throughput.

Each of :data:`ROUNDS` rounds times one ``solve_ik_batch`` call over all N poses (their
targets, starts as ``q0``; its own restart seeds) and, right after it, each loop over
the same N poses one solve at a time, the garbage collector off; a row's figure is the
median over the rounds of its mean time a pose, and its ratio that time over the
batch's (> 1: the batch is faster). The batch runs its members on every usable CPU
(its lanes in threads), the loops one solve at a time. Success is judged as for the
per-pose table (:class:`~qpik.benchmarks.ik_judge.Judge`) and printed beside each row.
The checks: no batch answer that claims success fails the judgement; the speed check,
the fastest C++ peer's loop at least :data:`THROUGHPUT_BOUND` times the batch's time a
pose.
"""

from __future__ import annotations

import functools
import gc
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from .. import scenes
from ..ik import solve_ik_batch
from . import ik_peers as peers
from .checks import Checks
from .ik_judge import ORIENTATION_TOL, POSITION_TOL, Judge
from .report import Report, Table

ROUNDS = 3
"""Rounds of the batch and the loops, taking turns."""
THROUGHPUT_BOUND = 3.0
"""The speed check: the fastest C++ peer's mean time a pose over the batch's."""
LOOPS = ("qpik", "tracik", "rtb", "placo")
"""The loops timed beside the batch, those of them that run (``qpik``: solve_ik)."""
C_PEERS = ("tracik", "rtb")
"""The C++ peers the speed check compares with (PlaCo's loop iterates in Python)."""
COLUMNS = ("solver", "success %", "ms a pose", "÷ batch")


def _timed(fn: Callable[[], Any]) -> tuple[float, Any]:
    """``(s, fn())``, the garbage collector off."""
    gc.disable()
    try:
        t0 = time.perf_counter()
        value = fn()
        return time.perf_counter() - t0, value
    finally:
        gc.enable()


def _loop(solver: peers.Solver, cases: list) -> list[peers.Answer]:
    """``solver``'s answers to ``cases``, one solve at a time."""
    return [solver.solve(T, q.copy(), seed) for T, q, seed in cases]


def batch_table(
    scene: str, cases: list, labels: dict[str, str], report: Report | None, checks: Checks
) -> None:
    """Print (and report) the batch table of ``scene`` on ``cases`` (the per-pose
    table's poses), beside it the loops of ``labels`` (solver name → row label) that
    :data:`LOOPS` holds; hold its checks."""
    model, facts = scenes.load(scene), scenes.facts(scene)
    site, frame_type = facts.tool_frame, facts.tool_frame_type
    tol = peers.Tolerances(POSITION_TOL, ORIENTATION_TOL)
    loops = {n: peers.make(n, model, site, tol) for n in LOOPS if n in labels}
    T = np.array([c[0] for c in cases])
    Q = np.array([c[1] for c in cases])
    solve_ik_batch(model, site, T[:2], frame_type, q0=Q[:2])  # its first call, outside the rounds
    times: dict[str, list[float]] = {"batch": [], **{n: [] for n in loops}}
    answers: dict[str, list] = {n: [] for n in loops}
    for _ in range(ROUNDS):
        t, result = _timed(lambda: solve_ik_batch(model, site, T, frame_type, q0=Q))
        times["batch"].append(t)
        for name, solver in loops.items():
            t, answers[name] = _timed(functools.partial(_loop, solver, cases))
            times[name].append(t)
    judge = Judge(model, site)
    n = len(cases)
    per_pose = {k: 1e3 * float(np.median(v)) / n for k, v in times.items()}
    ok = {"batch": [judge(q, t)[0] for q, t in zip(result.q, T)]}
    for name in loops:
        ok[name] = [judge(a.q, t)[0] for a, t in zip(answers[name], T)]
    _print(scene, n, per_pose, ok, labels, report)
    wrong = int(np.sum(np.asarray(result.success) & ~np.asarray(ok["batch"])))
    checks.hold(f"solve_ik_batch's claimed successes that fail MuJoCo's FK on {scene}",
                wrong, "=", 0, fmt=".0f")  # fmt: skip
    fastest = [per_pose[c] for c in C_PEERS if c in per_pose]
    if fastest:
        checks.hold(
            f"the fastest C++ peer's time a pose ÷ solve_ik_batch's on {scene}",
            min(fastest) / per_pose["batch"], "≥", THROUGHPUT_BOUND, fmt=".2f", speed=True,
        )  # fmt: skip


def _loop_label(label: str) -> str:
    """A loop's row label: ``qpik`` is solve_ik's loop; a label naming a loop stays."""
    if label == "qpik":
        return "solve_ik loop"
    return label if label.endswith(" loop") else f"{label} loop"


def _print(
    scene: str, n: int, per_pose: dict, ok: dict, labels: dict[str, str], report: Report | None
) -> None:
    caption = f"{scene}: solve_ik_batch on the {n} poses, beside one-at-a-time loops"
    print(caption)
    table = Table(caption, COLUMNS)
    batch = per_pose["batch"]
    for name, ms in per_pose.items():
        label = "solve_ik_batch" if name == "batch" else _loop_label(labels[name])
        cells = (f"{100 * np.mean(ok[name]):.1f}", f"{ms:.4f}", f"{ms / batch:.2f}")
        print(f"  {label:<20}" + "".join(f"{c:>12}" for c in cells))
        table.add(label, *cells)
    if report is not None:
        report.add(table)

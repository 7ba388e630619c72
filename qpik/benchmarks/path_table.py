"""``qpik bench``'s path table: each daqp case's whole run of targets as one
:func:`qpik.follow_path` call (:func:`path_times`), beside
the per-call ticks of the same run — qpik's ``Controller.step`` and PlaCo's tick.

Per case: the per-call medians (µs, from the case's interleaved run), the path's µs per
tick (the median over rounds of the whole call over the ticks: its set-up, the plan's
first tick and the targets' checks included), the path's time over qpik's and over
PlaCo's per-call tick, how many of the path's ticks ran in compiled spans (not the
first, which makes the plan; none with collision rows: each of their ticks runs whole),
and the largest distance between the path's trajectory and the per-call loop's. The
check: that distance is 0 — the same ticks, float for float.
"""

from __future__ import annotations

import gc
import time
from typing import cast

import numpy as np

from ..path import follow_path
from ..tasks import FrameTask
from .cases import DT, Side, moving_target
from .checks import Checks
from .report import Report, Table

PATH_ROUNDS = 3
"""The rounds :func:`path_times` takes the median of."""


def path_times(case: str, ticks: int) -> tuple[float, np.ndarray, int]:
    """``(µs per tick, q, spans)`` of ``case``'s run as one :func:`qpik.follow_path` call
    on the daqp qpik side (the median over :data:`PATH_ROUNDS` rounds of the whole call
    over the ticks, each round on a fresh Solver from the start; the garbage collector
    off); ``q`` the configurations after each tick (ticks × nq) of the last round,
    ``spans`` how many of its ticks ran in compiled spans."""
    times, q, spans = [], np.empty(0), 0
    for _ in range(PATH_ROUNDS):
        side = Side(case, "qpik", "daqp", ticks)
        T = np.array([moving_target(side.center, side.R, k * DT, side.kind) for k in range(ticks)])
        gc.collect()
        gc.disable()
        try:
            t0 = time.perf_counter()
            r = follow_path(side.solver, side.cfg, cast(FrameTask, side.task), T, DT)
            times.append(time.perf_counter() - t0)
        finally:
            gc.enable()
        q, spans = r.q, int(r.compiled.sum())
    return 1e6 * float(np.median(times)) / ticks, q, spans


PATH_CHECK = "|q_path − q_per-call| of follow_path over each case's run"
COLUMNS = ("case", "qpik per call", "PlaCo per call", "qpik path", "path / per call",
           "path / PlaCo", "in spans", "Δq path vs per call")  # fmt: skip


def path_table(peers: dict[str, dict], checks: Checks, report: Report | None = None) -> None:
    """Print (and report) the path table of the daqp cases' sides ``peers``; hold its
    check."""
    if not peers:
        return
    caption = "A case's whole run as one follow_path call (daqp): µs per tick"
    print(f"\n{caption}:")
    widths = (15, 16, 11, 17, 14, 12, 21)
    print(f"{COLUMNS[0]:<14}" + "".join(f"{c:>{w}}" for c, w in zip(COLUMNS[1:], widths)))
    table = Table(caption, COLUMNS)
    if report is not None:
        report.add(table)
    for case, sides in peers.items():
        per_call = sides["qpik"]
        us, q, spans = path_times(case, len(per_call.times))
        dev = float(np.abs(q - per_call.q).max())
        checks.hold(PATH_CHECK, dev, "=", 0.0, unit="rad", where=case, fmt=".1e")
        mine = float(np.median(per_call.times))
        placo = float(np.median(sides["placo"].times)) if "placo" in sides else None
        cells = (
            f"{mine:.1f}", "-" if placo is None else f"{placo:.1f}", f"{us:.1f}",
            f"{us / mine:.2f}", "-" if placo is None else f"{us / placo:.2f}",
            f"{spans}/{len(q)}", f"{dev:.1e}",
        )  # fmt: skip
        print(f"{case:<14}" + "".join(f"{c:>{w}}" for c, w in zip(cells, widths)))
        table.add(case, *cells)

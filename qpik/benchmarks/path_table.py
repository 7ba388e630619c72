"""``qpik bench``'s path table: each daqp case's whole run of targets as one
:func:`qpik.follow_path` call, beside the per-call ticks — qpik's ``Controller.step``
and PlaCo's tick — timed in the same rounds (:func:`path_times`), so a ratio compares
moments of one machine load.

Per case, in µs per tick, each the mean over the run (a path's call has only its total):
the per-call loops' and the path's (its set-up, the plan's first tick and the targets'
checks included); the path's time over qpik's and over PlaCo's per-call tick; how many
of the path's ticks ran in compiled spans (not the first, which makes the plan; none
with collision rows: each of their ticks runs whole); and the largest distance between
the path's trajectory and the per-call loop's of the same round. The check: that
distance is 0 — the same ticks, float for float.
"""

from __future__ import annotations

import gc
import time
from typing import cast

import numpy as np

from ..path import follow_path
from ..tasks import FrameTask
from .cases import DT, LAMBDA2, Side, moving_target
from .checks import Checks
from .report import Report, Table
from .tick_peers import PlacoSide

PATH_ROUNDS = 3
"""The rounds :func:`path_times` takes the medians of."""


def path_times(case: str, ticks: int, placo: bool) -> dict:
    """``case``'s run timed in :data:`PATH_ROUNDS` rounds, each in turn on fresh sides
    from the start: one :func:`qpik.follow_path` call over the ticks on the daqp qpik
    side, the same qpik side's per-call loop (``Controller.step``), and PlaCo's (with
    ``placo``); the garbage collector off. Returns ``{"path", "per call", "placo"}``
    (µs per tick: the medians over the rounds of each one's mean tick — the path's
    whole call over the ticks, the loops' ticks summed over the ticks), and of the last
    round ``q`` and ``per call q`` (the configurations after each tick, ticks × nq) and
    ``spans`` (how many of the path's ticks ran in compiled spans)."""
    times: dict[str, list[float]] = {"path": [], "per call": [], "placo": []}
    out: dict = {}
    for _ in range(PATH_ROUNDS):
        side = Side(case, "qpik", "daqp", ticks)
        T = np.array([moving_target(side.center, side.R, k * DT, side.kind) for k in range(ticks)])
        loop = Side(case, "qpik", "daqp", ticks)
        others = [loop] + ([PlacoSide(case, ticks, LAMBDA2, DT, moving_target)] if placo else [])
        gc.collect()
        gc.disable()
        try:
            t0 = time.perf_counter()
            r = follow_path(side.solver, side.cfg, cast(FrameTask, side.task), T, DT)
            times["path"].append(1e6 * (time.perf_counter() - t0) / ticks)
            for other in others:
                for k in range(ticks):
                    other.tick(k)
        finally:
            gc.enable()
        times["per call"].append(float(np.mean(loop.times)))
        if placo:
            times["placo"].append(float(np.mean(others[1].times)))
        out.update(q=r.q, spans=int(r.compiled.sum()))
        out["per call q"] = loop.q
    out.update({k: float(np.median(v)) if v else None for k, v in times.items()})
    return out


PATH_CHECK = "|q_path − q_per-call| of follow_path over each case's run"
COLUMNS = ("case", "qpik per call", "PlaCo per call", "qpik path", "path / per call",
           "path / PlaCo", "in spans", "Δq path vs per call")  # fmt: skip


def path_table(peers: dict[str, dict], checks: Checks, report: Report | None = None) -> None:
    """Print (and report) the path table of the daqp cases' sides ``peers``; hold its
    check."""
    if not peers:
        return
    caption = "A case's whole run as one follow_path call (daqp): mean µs per tick"
    print(f"\n{caption}:")
    widths = (15, 16, 11, 17, 14, 12, 21)
    print(f"{COLUMNS[0]:<14}" + "".join(f"{c:>{w}}" for c, w in zip(COLUMNS[1:], widths)))
    table = Table(caption, COLUMNS)
    if report is not None:
        report.add(table)
    for case, sides in peers.items():
        t = path_times(case, len(sides["qpik"].times), "placo" in sides)
        q = t["q"]
        dev = float(np.abs(q - t["per call q"]).max())
        checks.hold(PATH_CHECK, dev, "=", 0.0, unit="rad", where=case, fmt=".1e")
        us, mine, placo = t["path"], t["per call"], t["placo"]
        cells = (
            f"{mine:.1f}", "-" if placo is None else f"{placo:.1f}", f"{us:.1f}",
            f"{us / mine:.2f}", "-" if placo is None else f"{us / placo:.2f}",
            f"{t['spans']}/{len(q)}", f"{dev:.1e}",
        )  # fmt: skip
        print(f"{case:<14}" + "".join(f"{c:>{w}}" for c, w in zip(cells, widths)))
        table.add(case, *cells)

"""The reachability-map part of ``qpik bench scale``: the same small UR5e map
(:data:`MAP`) timed on the local engine with 1 and 2 workers and on Ray (a local
instance with 2 CPUs, when ``ray`` is installed), against the bound this machine sets
(two independent processes, each solving every other chunk), and the check that every
engine's map is the local engine's on one worker.
"""

from __future__ import annotations

import logging
import multiprocessing
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from ..reachability import engines, job
from .checks import Checks
from .report import Report

MAP = job.Job("ur5e", resolution=0.1, orientations=8, chunk=512, restarts=8)
"""The reachability map timed."""


def has_ray() -> bool:
    """Whether ``ray`` is importable here (the Ray engine's run is skipped otherwise)."""
    try:
        import ray  # noqa: F401
    except ImportError:
        return False
    return True


def time_maps() -> dict:
    """Time :data:`MAP` on each engine (the local one on 1 and 2 workers, Ray on 2 when
    it is installed) and the bound this machine sets; what :func:`reachability` prints.

    Timed from the job's start to its merged map. A local Ray instance is started
    before the clock (as a cluster is up before its jobs) and its start printed apart.
    The bound: two independent processes, each solving every other chunk with no engine
    at all — what two workers can do here. :func:`qpik.benchmarks.scale.main` runs this
    first: every engine starts processes, and a process that has made thousands of
    ``MjData`` (the lockstep case, 13.6 MB of arena each for the UR5e) keeps that address
    space reserved after they are freed, which the kernel's overcommit check can then
    refuse to fork."""
    names = [("local", 1), ("local", 2)]
    if has_ray():
        names.append(("ray", 2))
    runs, maps, ray_start = {}, {}, None
    for engine, workers in names:
        seconds, maps[(engine, workers)], started = _timed_map(engine, workers)
        runs[(engine, workers)], ray_start = seconds, started or ray_start
    return {"names": names, "runs": runs, "maps": maps, "ray_start": ray_start,
            "bound": _two_processes()}  # fmt: skip


def reachability(checks: Checks, report: Report | None = None, timed: dict | None = None) -> None:
    """Print the reachability lines of :func:`time_maps` (``timed``, measured now when
    None); hold the check that every engine's map is the local engine's on one worker."""
    t = timed if timed is not None else time_maps()
    names, runs, maps, ray_start = t["names"], t["runs"], t["maps"], t["ray_start"]
    ref = maps[("local", 1)]
    differ = [f"{e} x{w}" for (e, w), m in maps.items() if not np.array_equal(m["q"], ref["q"])]
    same = not differ
    parts = [f"{e} x{w} {runs[(e, w)]:.1f} s" for e, w in names]
    speedup = runs[("local", 1)] / runs[("local", 2)]
    line = f"reachability map ({len(ref['centres'])} voxels x {MAP.orientations}): "
    line += ", ".join(parts) + f"; 1 -> 2 workers {speedup:.2f}x"
    if ("ray", 2) in runs:
        line += f"; ray / local x2 {runs[('ray', 2)] / runs[('local', 2)]:.2f} (the local"
        line += f" Ray instance's start, {ray_start:.1f} s, not counted)"
    print(line + f"; maps identical: {same}")
    bound = t["bound"]
    bound_line = (
        f"this machine's bound: two independent processes solving half the chunks each "
        f"take {bound:.1f} s ({runs[('local', 1)] / bound:.2f}x one worker; the local "
        f"engine's x2 run is {runs[('local', 2)] / bound:.2f}x that)"
    )
    print("  " + bound_line)
    if report is not None:
        report.note(f"{line[0].upper()}{line[1:]}; maps identical: {same}. "
                    f"{bound_line[0].upper()}{bound_line[1:]}.")  # fmt: skip
    checks.hold("reachability maps that differ from the local engine's on one worker",
                len(differ), "=", 0, where=", ".join(differ), fmt=".0f")  # fmt: skip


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

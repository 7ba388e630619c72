"""Where a map's chunks are solved: this machine's cores, or a Ray cluster.

Both engines hand out chunk numbers and write each result as it arrives
(:func:`~qpik.reachability.store.write_chunk`, in the driver only: a chunk is written
once, whole). A worker builds the job's poses once and keeps its model and solver for
every chunk it is given.

- ``local`` (the default): a pool of ``workers`` processes (``spawn``ed: each builds
  its own MuJoCo model), all of this machine's cores by default; ``workers = 1`` runs
  in this process. A worker that dies (killed, out of memory) breaks the pool: a new
  pool takes the chunks not yet written, up to :data:`POOL_RESTARTS` times. A worker
  exits by itself within :data:`ORPHAN_CHECK_S` once the driver is gone.
- ``ray``: one actor per worker on the cluster at ``address`` (``None``: a Ray instance
  started on this machine with ``workers`` CPUs), each a long-lived process holding its
  poses. Actors restart and their pending chunk is retried when a worker dies
  (``max_restarts`` / ``max_task_retries`` unbounded), so a killed worker costs time,
  not chunks. An ``address`` is probed first (a TCP connection, 2 s): one that does not
  answer is a clear error, not a hang.
"""

from __future__ import annotations

import logging
import os
import socket
import threading
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict
from multiprocessing import get_context
from pathlib import Path

from ..exceptions import InvalidValueError, QpikError, UnknownNameError
from .job import Job, JobPoses
from .store import write_chunk

ENGINES = ("local", "ray")
POOL_RESTARTS = 3
"""New pools the local engine starts after a worker died, before it gives up."""
ORPHAN_CHECK_S = 0.5
"""How often a local worker checks that its driver still runs (s)."""
_WORKER: JobPoses | None = None
log = logging.getLogger(__name__)


class WorkerDiedError(QpikError, RuntimeError):
    """Local workers kept dying: the chunks written stay, a rerun resumes the job."""


def default_workers() -> int | None:
    """The cores this process may use (None when ``os.cpu_count`` cannot tell)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()


def run(
    engine: str,
    job: Job,
    out: Path,
    todo: list[int],
    workers: int | None = None,
    address: str | None = None,
    tick: Callable[[], object] = lambda: None,
) -> None:
    """Solve the chunks ``todo`` of ``job`` into ``out`` with ``engine``; ``tick`` is
    called after each chunk written (a progress bar's step)."""
    if engine not in ENGINES:
        raise UnknownNameError("engine", engine, ENGINES)
    workers = checked_workers(workers)
    if engine == "local":
        _run_local(job, out, todo, workers, tick)
    else:
        _run_ray(job, out, todo, workers, address, tick)


def checked_workers(workers: object) -> int:
    """``workers`` as a checked count (None: this machine's cores, 1 when unknown)."""
    if workers is None:
        workers = default_workers() or 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InvalidValueError(f"workers must be an integer >= 1, got {workers!r}")
    return workers


def _init_worker(description: dict, driver: int) -> None:
    global _WORKER
    threading.Thread(target=_exit_without, args=(driver,), daemon=True).start()
    _WORKER = JobPoses(Job(**description))


def _exit_without(driver: int) -> None:
    """End this worker once process ``driver`` is no longer its parent (it died)."""
    while os.getppid() == driver:
        time.sleep(ORPHAN_CHECK_S)
    os._exit(1)


def _solve_chunk(index: int) -> tuple[int, dict]:
    assert _WORKER is not None
    return index, _WORKER.solve(index)


def _run_local(job: Job, out: Path, todo: list[int], workers: int, tick) -> None:
    description = asdict(job)
    if workers == 1 or len(todo) <= 1:
        poses = JobPoses(job)
        for index in todo:
            write_chunk(out, index, poses.solve(index), description)
            tick()
        return
    left = list(todo)
    for restart in range(POOL_RESTARTS + 1):
        try:
            _pool(description, out, left, workers, tick)
            return
        except BrokenProcessPool:
            if restart < POOL_RESTARTS:
                log.warning(
                    "a worker died; %d chunks go to a new pool (restart %d of %d)",
                    len(left), restart + 1, POOL_RESTARTS,
                )  # fmt: skip
    raise WorkerDiedError(
        f"local workers died {POOL_RESTARTS + 1} times; {len(left)} chunks are not solved "
        f"(those written in {out} are kept: run the same command again to resume)"
    )


def _pool(description: dict, out: Path, left: list[int], workers: int, tick) -> None:
    """Solve the chunks ``left`` in a new pool, removing each from ``left`` once written."""
    with ProcessPoolExecutor(
        workers,
        mp_context=get_context("spawn"),
        initializer=_init_worker,
        initargs=(description, os.getpid()),
    ) as pool:
        futures = [pool.submit(_solve_chunk, i) for i in left]
        try:
            for future in as_completed(futures):
                index, result = future.result()
                write_chunk(out, index, result, description)
                left.remove(index)
                tick()
        except BaseException:  # an error, Ctrl-C: the chunks not started are not solved
            pool.shutdown(wait=False, cancel_futures=True)
            raise


class _RayWorker:
    """A Ray actor's state: the job's poses, built once."""

    def __init__(self, description: dict):
        self.poses = JobPoses(Job(**description))

    def solve(self, index: int) -> tuple[int, dict]:
        return index, self.poses.solve(index)

    def pid(self) -> int:
        return os.getpid()


def _run_ray(job: Job, out: Path, todo: list[int], workers: int, address, tick) -> None:
    import ray

    if address is not None:
        probe(address)
    started = not ray.is_initialized()
    if started:
        kwargs = {"num_cpus": workers} if address is None else {"address": address}
        ray.init(
            include_dashboard=False, log_to_driver=False, logging_level=logging.ERROR, **kwargs
        )
    try:
        actors = ray_actors(job, workers)
        queue, running = list(todo), {}
        for actor in actors:
            if queue:
                running[actor.solve.remote(queue.pop(0))] = actor
        while running:
            (ref,), _ = ray.wait(list(running), num_returns=1)
            actor = running.pop(ref)
            index, result = ray.get(ref)
            write_chunk(out, index, result, asdict(job))
            tick()
            if queue:
                running[actor.solve.remote(queue.pop(0))] = actor
    finally:
        if started:
            ray.shutdown()


def ray_actors(job: Job, workers: int) -> list:
    """``workers`` restartable actors holding ``job``'s poses (one CPU each)."""
    import ray

    remote = ray.remote(num_cpus=1, max_restarts=-1, max_task_retries=-1)(_RayWorker)
    return [remote.remote(asdict(job)) for _ in range(workers)]


def probe(address: str, timeout: float = 2.0) -> None:
    """Refuse a Ray ``address`` (``host:port``) that does not accept a connection."""
    host, _, port = address.rpartition(":")
    host = host.removeprefix("ray://") or "127.0.0.1"
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            return
    except (OSError, ValueError) as exc:
        raise InvalidValueError(
            f"no Ray cluster answers at --address {address!r} ({type(exc).__name__}: {exc}); "
            "give the head node's host:port, or leave --address out for a local instance"
        ) from None

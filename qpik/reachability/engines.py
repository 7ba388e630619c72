"""Where a map's chunks are solved: this machine's cores, or a Ray cluster.

Both engines hand out chunk numbers and write each result as it arrives
(:func:`~qpik.reachability.job.write_chunk`, in the driver only: a chunk is written
once, whole). A worker builds the job's poses once and keeps its model and solver for
every chunk it is given.

- ``local`` (the default): a pool of ``workers`` processes (``spawn``ed: each builds
  its own MuJoCo model), all of this machine's cores by default; ``workers = 1`` runs
  in this process.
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
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict
from multiprocessing import get_context
from pathlib import Path

from ..exceptions import InvalidValueError, UnknownNameError
from .job import Job, JobPoses, write_chunk

ENGINES = ("local", "ray")
_WORKER: JobPoses | None = None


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
    workers = default_workers() if workers is None else workers
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InvalidValueError(f"workers must be an integer >= 1, got {workers!r}")
    if engine == "local":
        _run_local(job, out, todo, workers, tick)
    else:
        _run_ray(job, out, todo, workers, address, tick)


def _init_worker(description: dict) -> None:
    global _WORKER
    _WORKER = JobPoses(Job(**description))


def _solve_chunk(index: int) -> tuple[int, dict]:
    assert _WORKER is not None
    return index, _WORKER.solve(index)


def _run_local(job: Job, out: Path, todo: list[int], workers: int, tick) -> None:
    if workers == 1 or len(todo) <= 1:
        poses = JobPoses(job)
        for index in todo:
            write_chunk(out, index, poses.solve(index))
            tick()
        return
    with ProcessPoolExecutor(
        workers, mp_context=get_context("spawn"), initializer=_init_worker, initargs=(asdict(job),)
    ) as pool:
        for future in as_completed([pool.submit(_solve_chunk, i) for i in todo]):
            index, result = future.result()
            write_chunk(out, index, result)
            tick()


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
            write_chunk(out, index, result)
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

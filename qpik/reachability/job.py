"""A reachability map as a job of chunks: what each chunk solves, where it is stored,
and how the chunks become the map.

The poses (:mod:`qpik.reachability.grid`) are cut into chunks of ``chunk`` poses, in
order. A chunk is solved by :func:`qpik.solve_ik_batch` from the scene's home keyframe
with ``restarts`` restarts (:class:`Job`; a map trades the last fraction of a percent
of hard poses for time: unreachable ones cost every attempt), seeded by the chunk's
number; poses farther from the first joint than :data:`REACH_MARGIN` times the sampled
reach are not solved (unreachable: ``success`` False, errors ``inf``). A chunk is a
pure function of the job's description and the chunk number, so any engine, any worker
and any retry gives the same answer. Each solved chunk is written to
``DIR/chunks/chunk_NNNNNN.npz`` (to a temporary name, then renamed: a chunk file is
whole or absent), and a job restarted with the same ``DIR`` skips the chunks already
there (the description is stored in ``DIR/job.json`` and must match). :func:`merge`
gathers the chunks into ``DIR/reachability.npz``: per voxel the fraction of
orientations reached and the best manipulability of its solutions, and per pose its
voxel, orientation, success, errors, manipulability and joint solution.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np

from .. import scenes
from ..batch import solve_ik_batch
from ..batch.kinematics import FrameKinematics
from ..exceptions import InvalidValueError
from . import grid

REACH_MARGIN = 1.05
"""Poses beyond this times the sampled reach are not solved (plainly out of reach)."""


@dataclass(frozen=True)
class Job:
    """What a map asks (SI units); equal descriptions give equal maps."""

    scene: str = "ur5e"
    resolution: float = 0.05
    orientations: int = 32
    chunk: int = 2048
    seed: int = 0
    position_tolerance: float = 1e-4
    orientation_tolerance: float = 1e-3
    restarts: int = 8

    def check(self) -> Job:
        scenes.path(self.scene)  # an unknown scene raises, naming the shipped ones
        if not (isinstance(self.chunk, int) and self.chunk >= 1):
            raise InvalidValueError(f"chunk must be an integer >= 1, got {self.chunk!r}")
        grid.orientations(self.orientations)
        if not 0.0 < self.resolution < np.inf:
            raise InvalidValueError(f"resolution must be > 0 m, got {self.resolution!r}")
        return self


class JobPoses:
    """A job's poses, built once per process (a worker keeps it between chunks)."""

    def __init__(self, job: Job):
        self.job = job.check()
        self.model = scenes.load(job.scene)
        self.frame = scenes.facts(job.scene).tool_frame
        self.centres, anchor, reach = grid.voxel_centres(
            self.model, self.frame, job.resolution, job.seed
        )
        self.near = np.linalg.norm(self.centres - anchor, axis=1) <= REACH_MARGIN * reach
        self.rotations = grid.orientations(job.orientations)
        self.poses = grid.poses(self.centres, self.rotations)
        self.kinematics = FrameKinematics(self.model, self.frame)

    @property
    def chunks(self) -> int:
        return -(-len(self.poses) // self.job.chunk)

    def solve(self, index: int) -> dict[str, np.ndarray]:
        """Chunk ``index``'s results (module docstring)."""
        lo = index * self.job.chunk
        pose = np.arange(lo, min(lo + self.job.chunk, len(self.poses)))
        n, nq = len(pose), self.model.nq
        out = {
            "pose": pose,
            "success": np.zeros(n, dtype=bool),
            "q": np.tile(self.model.qpos0, (n, 1)),
            "position_error": np.full(n, np.inf),
            "orientation_error": np.full(n, np.inf),
            "manipulability": np.full(n, np.nan),
        }
        near = np.flatnonzero(self.near[pose // self.job.orientations])
        if not len(near):
            return out
        r = solve_ik_batch(
            self.model,
            self.frame,
            self.poses[pose[near]],
            position_tolerance=self.job.position_tolerance,
            orientation_tolerance=self.job.orientation_tolerance,
            restarts=self.job.restarts,
            seed=self.job.seed * 1_000_003 + index,
        )
        _, _, J = self.kinematics.compute(r.q)
        w = np.prod(np.linalg.svd(J, compute_uv=False), axis=1)
        out["success"][near], out["q"][near] = r.success, r.q.reshape(-1, nq)
        out["position_error"][near] = r.position_error
        out["orientation_error"][near] = r.orientation_error
        out["manipulability"][near] = np.where(r.success, w, np.nan)
        return out


def prepare(out: Path, job: Job) -> list[int]:
    """Make ``out`` for ``job`` and return the chunks still to solve (a restart with the
    same ``out`` skips those written). A different job in ``out`` is refused."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "chunks").mkdir(exist_ok=True)
    meta = out / "job.json"
    description = asdict(job)
    if meta.exists():
        old = json.loads(meta.read_text())
        if old != description:
            raise InvalidValueError(
                f"{out} holds another map ({old}); use a new --out for {description}"
            )
    else:
        meta.write_text(json.dumps(description, indent=2))
    total = JobPoses(job).chunks
    return [i for i in range(total) if not chunk_path(out, i).exists()]


def chunk_path(out: Path, index: int) -> Path:
    return out / "chunks" / f"chunk_{index:06d}.npz"


def write_chunk(out: Path, index: int, result: dict[str, np.ndarray]) -> None:
    """Write chunk ``index`` whole or not at all (temporary file, then rename)."""
    tmp = out / "chunks" / f".chunk_{index:06d}.{os.getpid()}.npz"
    np.savez(tmp, **cast("dict[str, Any]", result))  # the arrays, not savez's allow_pickle
    os.replace(tmp, chunk_path(out, index))


def merge(out: Path, job: Job) -> dict[str, np.ndarray]:
    """Gather every chunk of ``out`` into ``out/reachability.npz`` (module docstring)."""
    problem = JobPoses(job)
    parts = [dict(np.load(chunk_path(out, i))) for i in range(problem.chunks)]
    per_pose = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    n = job.orientations
    if not np.array_equal(per_pose["pose"], np.arange(len(problem.poses))):
        raise InvalidValueError(f"{out}: the chunks do not cover every pose once")
    success = per_pose["success"].reshape(-1, n)
    w = per_pose["manipulability"].reshape(-1, n)
    maps = {
        "centres": problem.centres,
        "reachability": success.mean(axis=1),
        "best_manipulability": _best(success, w),
        "voxel": per_pose["pose"] // n,
        "orientation": per_pose["pose"] % n,
        "rotations": problem.rotations,
        **{k: v for k, v in per_pose.items() if k != "pose"},
    }
    np.savez(out / "reachability.npz", **maps)
    return maps


def _best(success: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Per voxel, the largest manipulability among its solved orientations (NaN: none)."""
    best = np.where(success, w, -1.0).max(axis=1)
    return np.where(best >= 0.0, best, np.nan)

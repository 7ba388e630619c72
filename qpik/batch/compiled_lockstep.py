""":class:`~qpik.BatchSolver`'s tick on the compiled path: every member's tick in one
compiled call (:mod:`qpik.compiled.lockstep`), the batched NumPy code staying the
reference. The tables are built once per solver and stay valid while its tasks' arrays
are the same objects (watched as the single tick watches them).

The members are independent, so with many of them they are split among *lanes* — each
its own scratch ``MjData``, tables and buffers — run by threads at once (the kernel
holds no Python object: it runs without the GIL): one lane per usable CPU, from
:data:`THREAD_MEMBERS` members per lane on; fewer run on one lane, where the threads'
hand-over would cost more than it saves.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import mujoco
import numpy as np

from ..limits.base import Box
from ..tasks import FrameTask, PostureTask

THREAD_MEMBERS = 256
"""Members per lane from which the lanes run in threads."""


def usable_cpus() -> int:
    """The CPUs this process may run on."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


class _Lane:
    """One scratch ``MjData`` with its tables and buffers (see the module docstring)."""

    def __init__(self, solver: Any, frames: list, postures: list):
        from ..compiled import rows
        from ..compiled.records import box_records, frame_record, posture_records

        model = solver.model
        nv = model.nv
        self.data = mujoco.MjData(model)
        row0, starts = 0, {}
        for t in solver.tasks:
            starts[id(t)] = row0
            row0 += t.dim
        self.keep: list = []
        self.target_buffers = np.zeros((len(frames), 7))
        records = []
        for f, t in enumerate(frames):
            rec = frame_record(t, starts[id(t)], self.data, nv, self.keep)
            rec[rows.F.p_d] = self.target_buffers[f, :3].ctypes.data
            rec[rows.F.quat_d] = self.target_buffers[f, 3:].ctypes.data
            records.append(rec)
        self.frames = np.array(records, dtype=np.int64).reshape(len(records), rows.FRAME_WIDTH)
        self.postures = posture_records(postures, [starts[id(t)] for t in postures], nv, self.keep)
        self.boxes, dynamic = box_records(solver.limits, nv, self.keep)
        self.box_buffers = np.empty((max(2 * sum(not isinstance(d, Box) for d in dynamic), 1), nv))
        self.zeros = np.zeros(nv)
        self.A, self.b = np.zeros((row0, nv)), np.zeros(row0)
        n = max(nv, row0)
        self.work = np.zeros(4 * n * n + 4 * n)
        # The frame tasks' rows of A, in their order: what BatchSolution monitors.
        self.monitor_rows = np.array(
            [starts[id(t)] + r for t in frames for r in range(t.dim)], dtype=np.int64
        )


class CompiledLockstep:
    """The compiled tick of one :class:`~qpik.BatchSolver` (its model, tasks in order,
    limits in priority order; λ and the limit mode read at each call).

    Args:
        solver: The batch solver.
        lanes: How many lanes (default: one per usable CPU).
    """

    def __init__(self, solver: Any, lanes: int | None = None):
        from ..compiled import lockstep as kernel
        from ..compiled.kernel import ready
        from ..compiled.mujoco_c import ADDRESSES

        ready()
        self._kernel, self._fns, self._solver = kernel, ADDRESSES, solver
        for t in solver.tasks:
            t.bind(solver.model)  # (a frame task may have per-member targets only)
        self._frames = [t for t in solver.tasks if type(t) is FrameTask]
        self._postures = [t for t in solver.tasks if type(t) is PostureTask]
        count = usable_cpus() if lanes is None else lanes
        self._lanes = [_Lane(solver, self._frames, self._postures) for _ in range(count)]
        self._gains_of: tuple | None = None
        self._gain_arrays: tuple[np.ndarray, np.ndarray] = (np.zeros((0, 2)), np.zeros(0))
        self._pool: ThreadPoolExecutor | None = None
        self._box_gains = np.array([getattr(x, "gain", 0.0) for x in solver.limits])
        self._watched = [
            (t, name, getattr(t, name))
            for t in self._frames
            for name in ("_weights", "_rows", "_rows_slice", "_velocity")
        ] + [(t, name, getattr(t, name)) for t in self._postures for name in ("_q_d", "cost")]

    def stale(self) -> bool:
        """Whether a task's array the tables hold was replaced (then make a new one)."""
        return any(getattr(o, n) is not v for o, n, v in self._watched)

    def solve(
        self, Q: np.ndarray, dt: float, targets: dict
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(qdot, code, lower, upper, qp, monitored)`` of every member (the kernel's
        outputs; ``targets`` the checked per-member poses by frame task id)."""
        solver = self._solver
        n, nv = len(Q), solver.model.nv
        Q = np.ascontiguousarray(Q, dtype=float)
        T, rotations, per_member = self._member_targets(targets, n)
        qdot, lower, upper = np.empty((3, n, nv))  # one block: three fresh arrays
        out = (
            qdot, np.zeros(n, dtype=np.int64), lower, upper, np.zeros(n, dtype=bool),
            np.empty((n, len(self._lanes[0].monitor_rows), nv)),
        )  # fmt: skip
        gains, posture_gains = self._gains()
        k = self._kernel
        mode = {"qp": k.QP_MODE, "clip": k.CLIP_MODE, "scale": k.SCALE_MODE}[solver.limit_mode]
        lam2 = solver.damping**2

        def run(lane: _Lane, a: int, b: int) -> None:
            data = lane.data
            qdot, code, lower, upper, qp, monitored = (x[a:b] for x in out)
            k.lockstep(
                self._fns, solver.model._address, data._address, data.qpos, Q[a:b],
                lane.frames, gains, T[a:b], rotations[a:b], per_member, lane.target_buffers,
                lane.postures,
                posture_gains, lane.boxes, self._box_gains, lane.box_buffers, lane.zeros,
                lane.A, lane.b, dt, lam2, mode, qdot, lower, upper, code, qp,
                lane.monitor_rows, monitored, lane.work,
            )  # fmt: skip

        self._on_lanes(run, n)
        return out

    def floor(self, Q: np.ndarray, frame: FrameTask) -> None:
        """MuJoCo's kinematics and ``frame``'s Jacobian for every member, on the same
        lanes and threads as :meth:`solve` (:func:`qpik.compiled.lockstep.kinematics_floor`):
        what a lockstep tick cannot go below."""
        k, model = self._kernel, self._solver.model
        Q = np.ascontiguousarray(Q, dtype=float)
        n = len(Q)
        J = np.empty((n, 6, model.nv))
        kind = {"site": 0, "body": 1, "geom": 2}[frame.frame_type]

        def run(lane: _Lane, a: int, b: int) -> None:
            d = lane.data
            k.kinematics_floor(
                self._fns, model._address, d._address, d.qpos, Q[a:b], kind, frame._fid, J[a:b]
            )

        self._on_lanes(run, n)

    def _on_lanes(self, run: Any, n: int) -> None:
        """``run(lane, a, b)`` over the members ``0 … n`` split among the lanes (in
        threads from :data:`THREAD_MEMBERS` members a lane on)."""
        lanes = min(len(self._lanes), max(1, n // THREAD_MEMBERS))
        if lanes == 1:
            run(self._lanes[0], 0, n)
            return
        if self._pool is None:
            self._pool = ThreadPoolExecutor(len(self._lanes), "qpik-lockstep")
        cuts = np.linspace(0, n, lanes + 1).astype(int).tolist()
        jobs = [
            self._pool.submit(run, lane, a, b)
            for lane, a, b in zip(self._lanes, cuts[:-1], cuts[1:])
        ]
        for job in jobs:
            job.result()

    def _gains(self) -> tuple[np.ndarray, np.ndarray]:
        """The frame tasks' ``[K, whether an angular feedforward]`` rows and the posture
        tasks' K, read this tick (the gains are settable), the arrays made again only
        when one changed."""
        now = (
            tuple((t._gain, getattr(t, "_has_omega", False)) for t in self._frames),
            tuple(t._gain for t in self._postures),
        )
        if now != self._gains_of:
            frames = np.array(now[0], dtype=float).reshape(len(self._frames), 2)
            self._gain_arrays = (frames, np.array(now[1], dtype=float))
            self._gains_of = now
        return self._gain_arrays

    def _member_targets(self, targets: dict, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every member's target of every frame task: ``(T, R, per_member)`` — T
        (n × frames × 7) the position, then (a task's own target) its quaternion; R
        (n × frames × 9) the per-member rotations, whose quaternion the kernel makes
        with ``mju_mat2Quat`` as ``FrameTask.set_target`` does; per_member (frames,)."""
        nf = len(self._frames)
        T, R = np.empty((n, nf, 7)), np.empty((n, nf if targets else 0, 9))
        per_member = np.zeros(nf, dtype=np.int64)
        for f, t in enumerate(self._frames):
            given = targets.get(id(t))
            if given is None:  # the task's own target for every member
                T[:, f, :3], T[:, f, 3:] = t._p_d, t._quat_d
                continue
            p_d, R_d = given
            T[:, f, :3] = p_d
            R[:, f] = R_d.reshape(n, 9)
            per_member[f] = 1
        return T, R, per_member

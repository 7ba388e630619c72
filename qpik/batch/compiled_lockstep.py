""":class:`~qpik.BatchSolver`'s tick on the compiled path: every member's tick in one
compiled call (:mod:`qpik.compiled.lockstep`), the batched NumPy code staying the
reference. The tables are built once per solver and stay valid while the arrays they
hold are the same objects: the tasks' and limits' arrays their setters replace are
watched (:meth:`CompiledLockstep.current`); the target buffers a task writes in place
are not.

The members are independent, so with many of them they are split among *lanes* — each
its own scratch ``MjData``, tables and buffers — run by threads at once (the kernel
holds no Python object: it runs without the GIL): one lane per usable CPU, from
:data:`THREAD_MEMBERS` members per lane on; fewer run on one lane, where the threads'
hand-over would cost more than it saves.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from operator import is_
from typing import Any

import mujoco
import numpy as np

from ..limits import ConfigurationLimit, VelocityLimit
from ..limits.base import Box
from ..tasks import FrameTask, PostureTask
from .rows import pose_targets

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
        self.own_targets = np.array(  # each frame task's own target buffers (watched)
            [[t._p_d.ctypes.data, t._quat_d.ctypes.data] for t in frames], dtype=np.int64
        ).reshape(len(frames), 2)
        self.postures = posture_records(postures, [starts[id(t)] for t in postures], nv, self.keep)
        self.boxes, dynamic = box_records(solver.limits, nv, self.keep)
        self.box_buffers = np.empty((max(2 * sum(not isinstance(d, Box) for d in dynamic), 1), nv))
        for rec in self.boxes:  # a changing box's bounds: rows of the lane's buffer
            if rec[rows.B.kind] != 0:
                for field in (rows.B.lower, rows.B.upper):
                    rec[field] = self.box_buffers[rec[field]].ctypes.data
        self.zeros, self.scratch = np.zeros(nv), np.zeros(3 * nv)
        self.A, self.b = np.zeros((row0, nv)), np.zeros(row0)
        n = max(nv, row0)
        self.work = np.zeros(4 * n * n + 4 * n)
        # The frame tasks' rows of A, in their order: what BatchSolution monitors.
        self.monitor_rows = np.array(
            [starts[id(t)] + r for t in frames for r in range(t.dim)], dtype=np.int64
        )
        self.keep += [self.frames, self.postures, self.boxes, self.data, frames]

    def table(self, gains: tuple[np.ndarray, np.ndarray], box_gains: np.ndarray) -> np.ndarray:
        """The lane's table for the kernel (:data:`qpik.compiled.lockstep.LANE`), with the
        solver's gain arrays (which live as long as the solver's compiled lockstep)."""
        from ..compiled.lockstep import LANE
        from ..compiled.mujoco_c import ADDRESSES
        from ..compiled.pointers import any_address as at

        model = self.data.model
        fields = dict(
            fns=at(ADDRESSES), n_fns=len(ADDRESSES), model=model._address,
            data=self.data._address, nv=model.nv, qpos=at(self.data.qpos), frames=at(self.frames),
            n_frames=len(self.frames), target_buffers=at(self.target_buffers),
            own_targets=at(self.own_targets), postures=at(self.postures),
            n_postures=self.postures.shape[0], posture_width=self.postures.shape[1],
            boxes=at(self.boxes), n_boxes=self.boxes.shape[0], box_width=self.boxes.shape[1],
            zeros=at(self.zeros), A=at(self.A), b=at(self.b), m=len(self.b),
            monitor_rows=at(self.monitor_rows), n_monitor=len(self.monitor_rows),
            work=at(self.work), n_work=len(self.work), scratch=at(self.scratch),
            frame_gains=at(gains[0]), posture_gains=at(gains[1]), box_gains=at(box_gains),
        )  # fmt: skip
        return np.array([fields[name] for name in LANE], dtype=np.int64)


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
        self._gain_arrays = (np.zeros((len(self._frames), 2)), np.zeros(len(self._postures)))
        self._pool: ThreadPoolExecutor | None = None
        self._box_gains = np.zeros(len(solver.limits))
        self._tables = [lane.table(self._gain_arrays, self._box_gains) for lane in self._lanes]
        # A frame task's weights, which its cost setters replace with its kept rows;
        # its target buffers are its own, written in place by set_target.
        frame_arrays = ("_weights",)
        range_arrays = ("_q_min", "_q_max", "dof_indices", "qpos_indices", "_dense")
        watched = (  # every attribute a table holds an array (or value) of, that is replaced
            [(t, name) for t in self._frames for name in frame_arrays]
            + [(t, name) for t in self._postures for name in ("_q_d", "cost", "_weights", "_rows")]
            + [(x, "_box") for x in solver.limits if type(x) is VelocityLimit]
            + [(x, name) for x in solver.limits if type(x) is ConfigurationLimit
               for name in range_arrays]
        )  # fmt: skip
        self._owners = tuple(o for o, _ in watched)
        self._names = tuple(n for _, n in watched)
        self._values = tuple(map(getattr, self._owners, self._names))
        frame_gains, posture_gains = self._gain_arrays
        gains = (  # (owner, name, the array and index the kernel reads it at)
            [(t, "_gain", frame_gains, (f, 0)) for f, t in enumerate(self._frames)]
            + [(t, "_has_omega", frame_gains, (f, 1)) for f, t in enumerate(self._frames)]
            + [(t, "_gain", posture_gains, p) for p, t in enumerate(self._postures)]
            + [(x, "gain", self._box_gains, k) for k, x in enumerate(solver.limits)
               if hasattr(x, "gain")]
        )  # fmt: skip
        self._gain_owners = tuple(g[0] for g in gains)
        self._gain_names = tuple(g[1] for g in gains)
        self._gain_slots = tuple(g[2:] for g in gains)
        self._gain_values: tuple = ()  # none read yet: the first check writes them all
        nf = len(self._frames)
        self._no_targets = (np.empty((0, nf, 7)), np.empty((0, nf, 9)), np.zeros(nf, np.int64))
        self._frame_index = {id(t): f for f, t in enumerate(self._frames)}
        self._modes = {"qp": kernel.QP_MODE, "clip": kernel.CLIP_MODE, "scale": kernel.SCALE_MODE}
        self.monitored_rows = len(self._lanes[0].monitor_rows)
        """The frame tasks' rows of A each member's answer holds (k)."""
        nv = solver.model.nv
        self._row = max(nv, 1)  # the outputs' row width (packed_rows)
        self._member_floats = (3 + self.monitored_rows) * nv + 2  # as packed_rows counts
        self.current()  # the gains written now

    def current(self) -> bool:
        """Whether the tables still describe the solver's tasks — no task's array they
        hold was replaced (else make a new one) — and if so, the settable gains (a
        task's K, a frame task's angular-feedforward flag, a range limit's gain) read
        into the arrays the tables point at when one changed: one pass a tick."""
        if not all(map(is_, map(getattr, self._owners, self._names), self._values)):
            return False
        gains = tuple(map(getattr, self._gain_owners, self._gain_names))
        if gains != self._gain_values:
            for value, (array, at) in zip(gains, self._gain_slots):
                array[at] = value
            self._gain_values = gains
        return True

    def solve(
        self, Q: np.ndarray, dt: float, targets: tuple[np.ndarray, np.ndarray, np.ndarray]
    ) -> tuple[np.ndarray, int]:
        """Every member's outputs, packed (:data:`qpik.compiled.lockstep.OUTPUTS`, rows
        of nv floats: :func:`~qpik.compiled.lockstep.packed_rows`), and
        how many members need the backend chain — or -1 where a configuration is not
        finite (then the outputs are not an answer); ``targets`` the members' targets
        from :meth:`targets`. ``Q`` that numba would take as another type (not aligned,
        not writeable, not C-contiguous) is copied first: no new compile at a call."""
        solver, kernel = self._solver, self._kernel
        n = len(Q)
        if not Q.flags.carray:  # C-contiguous, aligned and writeable
            Q = np.array(Q, order="C")
        row = self._row  # packed_rows(n, nv, k) rows
        out = np.empty(((n * self._member_floats + row - 1) // row, row))
        T, rotations, per_member = targets
        mode, lam2 = self._modes[solver.limit_mode], solver.damping**2
        tables, own = self._tables, targets is self._no_targets
        if n < 2 * THREAD_MEMBERS or len(tables) == 1:  # one lane: no thread
            if own:
                return out, kernel.lockstep_own(tables[0], Q, 0, n, dt, lam2, mode, out)
            return out, kernel.lockstep(tables[0], Q, T, rotations, per_member, 0, n, dt, lam2,
                                        mode, out)  # fmt: skip

        if own:  # one copy of the tasks' targets for every lane: one target a tick
            T, rotations, per_member = self._own_targets(n)

        def run(lane: int, a: int, b: int) -> int:
            return kernel.lockstep(tables[lane], Q, T, rotations, per_member, a, b, dt, lam2,
                                   mode, out)  # fmt: skip

        counts = self._on_lanes(run, n)
        return out, -1 if min(counts) < 0 else sum(counts)

    def floor(self, Q: np.ndarray, frame: FrameTask) -> None:
        """MuJoCo's kinematics and ``frame``'s Jacobian for every member, on the same
        lanes and threads as :meth:`solve` (:func:`qpik.compiled.lockstep.kinematics_floor`):
        what a lockstep tick cannot go below."""
        k, model = self._kernel, self._solver.model
        Q = np.ascontiguousarray(Q, dtype=float)
        n = len(Q)
        J = np.empty((n, 6, model.nv))
        kind = {"site": 0, "body": 1, "geom": 2}[frame.frame_type]

        def run(lane: int, a: int, b: int) -> None:
            d = self._lanes[lane].data
            k.kinematics_floor(
                self._fns, model._address, d._address, d.qpos, Q[a:b], kind, frame._fid, J[a:b]
            )

        self._on_lanes(run, n)

    def _lane_count(self, n: int) -> int:
        """How many lanes ``n`` members run on."""
        return min(len(self._lanes), max(1, n // THREAD_MEMBERS))

    def _on_lanes(self, run: Any, n: int) -> list:
        """``run(lane, a, b)`` over the members ``0 … n`` split among the lanes (``lane``
        its index; in threads from :data:`THREAD_MEMBERS` members a lane on): the
        lanes' results."""
        lanes = self._lane_count(n)
        if lanes == 1:
            return [run(0, 0, n)]
        if self._pool is None:
            self._pool = ThreadPoolExecutor(len(self._lanes), "qpik-lockstep")
        cuts = np.linspace(0, n, lanes + 1).astype(int).tolist()
        jobs = [
            self._pool.submit(run, lane, a, b)
            for lane, a, b in zip(range(lanes), cuts[:-1], cuts[1:])
        ]
        return [job.result() for job in jobs]

    def _own_targets(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The tasks' own targets as every member's (:meth:`targets`' form), copied now."""
        nf = len(self._frames)
        T = np.empty((n, nf, 7))
        for f, t in enumerate(self._frames):
            T[:, f, :3], T[:, f, 3:] = t._p_d, t._quat_d
        return T, np.empty((n, nf, 9)), np.zeros(nf, np.int64)

    def targets(self, targets: dict, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every member's target of every frame task, for :meth:`solve`: ``(T, R,
        per_member)`` — T (n × frames × 7) the position, then (a task's own target) its
        quaternion; R (n × frames × 9) the per-member rotations, whose quaternion the
        kernel makes with ``mju_mat2Quat`` as ``FrameTask.set_target`` does; per_member
        (frames,); with no per-member targets, empty T and R (the tasks' own are read).
        ``targets``: each frame task's N × 4 × 4 poses by task id, checked here in their
        order (:func:`qpik.compiled.lockstep.member_poses`, as
        :func:`~qpik.batch.rows.pose_targets` checks them, which names a bad one)."""
        if not targets:
            return self._no_targets
        nf = len(self._frames)
        T, R = np.empty((n, nf, 7)), np.empty((n, nf, 9))
        per_member = np.zeros(nf, dtype=np.int64)
        for key, given in targets.items():
            f = self._frame_index[key]
            if self._kernel.member_poses(given, f, T, R) >= 0:
                p_d, R_d = pose_targets(given)  # raises, naming the bad pose
                T[:, f, :3], R[:, f] = p_d, R_d.reshape(n, 9)  # (a pose at the tolerance)
            per_member[f] = 1
        for f, t in enumerate(self._frames):
            if not per_member[f]:  # the task's own target for every member
                T[:, f, :3], T[:, f, 3:] = t._p_d, t._quat_d
        return T, R, per_member

""":class:`~qpik.BatchSolver`'s tick on the compiled path: every member's tick in one
compiled call (:mod:`qpik.compiled.lockstep`), the batched NumPy code staying the
reference. The tables are built once per solver and stay valid while its tasks' and
limits' arrays are the same objects (watched as the single tick watches them)."""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from ..limits.base import Box
from ..tasks import FrameTask, PostureTask


class CompiledLockstep:
    """The compiled tick of one :class:`~qpik.BatchSolver` (its model, tasks in order,
    limits in priority order, λ and limit mode).

    Args:
        solver: The batch solver.
    """

    def __init__(self, solver: Any):
        from ..compiled import lockstep as kernel
        from ..compiled import rows
        from ..compiled.mujoco_c import ADDRESSES
        from ..compiled.tick import box_records, frame_record, posture_records, ready

        ready()
        self._kernel, self._fns, self._solver = kernel, ADDRESSES, solver
        model = solver.model
        self._data = mujoco.MjData(model)
        nv = model.nv
        tasks = solver.tasks
        self._frames = [t for t in tasks if type(t) is FrameTask]
        self._postures = [t for t in tasks if type(t) is PostureTask]
        row0, starts = 0, {}
        for t in tasks:
            starts[id(t)] = row0
            row0 += t.dim
        self._m = row0
        self._keep: list = []
        for t in tasks:
            t.bind(model)  # (a frame task may have per-member targets only)
        self._target_buffers = np.zeros((len(self._frames), 7))
        records = []
        for f, t in enumerate(self._frames):
            rec = frame_record(t, starts[id(t)], self._data, nv, self._keep)
            rec[rows.F.p_d] = self._target_buffers[f, :3].ctypes.data
            rec[rows.F.quat_d] = self._target_buffers[f, 3:].ctypes.data
            records.append(rec)
        self._frame_table = np.array(records, dtype=np.int64).reshape(
            len(records), rows.FRAME_WIDTH
        )
        self._posture_table = posture_records(
            self._postures, [starts[id(t)] for t in self._postures], nv, self._keep
        )
        self._box_table, dynamic = box_records(solver.limits, nv, self._keep)
        self._n_dynamic = 2 * sum(1 for d in dynamic if not isinstance(d, Box))
        self._box_gains = np.array([getattr(x, "gain", 0.0) for x in solver.limits])
        self._zeros = np.zeros(nv)
        self._A, self._b = np.zeros((self._m, nv)), np.zeros(self._m)
        n = max(nv, self._m)
        self._work = np.zeros(4 * n * n + 4 * n)
        # The frame tasks' rows of A, in their order: what BatchSolution monitors.
        self._monitor_rows = np.array(
            [starts[id(t)] + r for t in self._frames for r in range(t.dim)], dtype=np.int64
        )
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
        k, solver = self._kernel, self._solver
        n, nv = len(Q), self._solver.model.nv
        T = np.empty((len(self._frames), n, 7))
        for f, t in enumerate(self._frames):
            given = targets.get(id(t))
            if given is None:  # the task's own target for every member
                T[f, :, :3], T[f, :, 3:] = t._p_d, t._quat_d
            else:
                p_d, R_d = given
                T[f, :, :3] = p_d
                quat = np.empty(4)
                for i in range(n):
                    mujoco.mju_mat2Quat(quat, R_d[i].reshape(-1))
                    T[f, i, 3:] = quat
        gains = np.array(
            [[t._gain, getattr(t, "_has_omega", False)] for t in self._frames], dtype=float
        )  # (no feedforward before a target is set)
        posture_gains = np.array([t._gain for t in self._postures], dtype=float)
        qdot = np.empty((n, nv))
        lower, upper = np.empty((n, nv)), np.empty((n, nv))
        code, qp = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=bool)
        monitored = np.empty((n, len(self._monitor_rows), nv))
        mode = {"qp": k.QP_MODE, "clip": k.CLIP_MODE, "scale": k.SCALE_MODE}[solver.limit_mode]
        data = self._data
        k.lockstep(
            self._fns, solver.model._address, data._address, data.qpos,
            np.ascontiguousarray(Q, dtype=float), self._frame_table,
            gains.reshape(len(self._frames), 2), T, self._target_buffers, self._posture_table,
            posture_gains, self._box_table, self._box_gains,
            np.empty((max(self._n_dynamic, 1), nv)), self._zeros, self._A, self._b, dt,
            solver.damping**2, mode, qdot, lower, upper, code, qp, self._monitor_rows, monitored,
            self._work,
        )  # fmt: skip
        return qdot, code, lower, upper, qp, monitored

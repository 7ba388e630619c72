""":func:`qpik.solve_ik_batch` on the compiled path: each member's search of
:mod:`qpik.ik.batch` — its attempts and its restarts, drawn from its keyed stream as the
batched reference draws them — in compiled code (:mod:`qpik.compiled.ik_batch`), the
members of a lane one after the other in one call. A member's search depends on its own
target, start and index only, so the members give the batch's answers in any lane;
should any attempt need the reference, the whole batch runs there."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from typing import Any

import mujoco
import numpy as np

from ..batch.compiled_lockstep import usable_cpus
from ..sampling import stream_keys
from ..tasks import FrameTask

THREAD_MEMBERS = 64
"""Members per lane from which the lanes run in threads (a member's search is tens of
microseconds at least: fewer are not worth a thread's hand-over)."""


class _Lane:
    """One lane of the compiled members of a batched search (its model, frame and
    tuning): a data, task, problem and buffers of its own.

    Args:
        search: The batched search (``qpik.ik.batch``) whose members run here: its
            model, frame, tolerances, budget, tuning, ranges, wrap and sampler are read.
        data: The lane's ``MjData`` (default: a new one).
    """

    def __init__(self, search: Any, data: mujoco.MjData | None = None):
        from ..compiled import ik, ik_batch
        from ..compiled.kernel import ready
        from ..compiled.mujoco_c import ADDRESSES
        from ..compiled.pointers import address
        from ..compiled.records import frame_record
        from ..problem import Problem

        ready()
        self._kernel, self._fns, self._search = ik_batch, ADDRESSES, search
        model = search.model
        frame_name, frame_type = search.kinematics.frame
        self._data = mujoco.MjData(model) if data is None else data
        self.task = FrameTask(
            frame_name, frame_type, orientation_cost=0.0 if search.position_only else 1.0,
            gain=1.0, model=model,
        )  # fmt: skip
        self.task.set_target(np.eye(4))
        nv, dim = model.nv, self.task.dim
        self._P = Problem(dim, nv)
        self._keep: list = [self._P]
        self._record = np.array(
            frame_record(self.task, 0, self._data, nv, self._keep), dtype=np.int64
        )
        wrap = search.wrap
        self._wrap_idx = np.array(wrap._idx, dtype=np.int64)
        self._wrap_centre = np.array(wrap._centre, dtype=float)
        self._bounds = np.array([search.lo, search.hi], dtype=float)
        tuning, k, b = search.tuning, ik, ik_batch
        self._scalars = s = np.zeros(b.SCALARS)
        s[k.S_TOL_P], s[k.S_TOL_R] = search.tol_p, search.tol_r
        s[k.S_KEEP], s[k.S_GAIN] = 1.0 - tuning.stall_decrease, tuning.range_gain
        s[k.S_LM_WEIGHT], s[k.S_BASE2] = tuning.lm_weight, tuning.base_damping**2
        s[b.S_SPREAD_FIRST], s[b.S_SPREAD_GROWTH] = tuning.restart_spread
        self._ints = i = np.zeros(b.INTS, dtype=np.int64)
        i[k.I_MAX], i[k.I_WINDOW] = k.capped(search.max_iterations), tuning.stall_window
        i[k.I_POSITION_ONLY], i[k.I_UNIT] = search.position_only, dim  # I_UNIT: the rows
        i[k.I_CLIPPED] = k.capped(tuning.clipped_attempts)
        i[k.I_A], i[k.I_B] = address(self._P.A), address(self._P.b)
        self._mat = np.zeros(9)
        i[b.I_RESTARTS], i[b.I_MAT] = k.capped(search.restarts), address(self._mat)
        i[b.I_P_D], i[b.I_QUAT_D] = address(self.task._p_d), address(self.task._quat_d)
        adr, mid, half, limited = search.sampler.intervals()
        self._sampler = (  # (the batch's models have hinges and slides only: nq of each)
            np.array([model.qpos0, mid, half], dtype=float), np.array(adr, dtype=np.int64),
            np.array(limited, dtype=bool), np.array(search.held, dtype=np.int64),
        )  # fmt: skip
        self._start = np.zeros(model.nq)
        self._history = np.zeros(tuning.stall_window + 1)
        self._best = np.zeros(model.nq)
        self._scratch = np.zeros((5, nv))
        n = max(nv, dim)
        self._work = np.zeros(4 * n * n + 4 * n)
        self._out = np.zeros(3)

    def run(self, a: int, b: int, batch: tuple, out: tuple) -> bool:
        """The searches of members ``a … b − 1`` (:func:`qpik.compiled.ik_batch.run`);
        ``batch`` is ``(stream states, p_d, R_d (N × 9), Q)``, ``out`` ``(best q, errors,
        counts)``. False when one needs the reference."""
        ok = self._kernel.run(
            self._fns, self._search.model._address, self._data._address,
            self._record, self._data.qpos, self._scalars, self._ints, self._bounds,
            self._wrap_idx, self._wrap_centre, self._history, self._best, self._scratch,
            self._work, self._out, self._start, *self._sampler, a, b, *batch, *out,
        )  # fmt: skip
        return bool(ok)


class CompiledBatch:
    """The compiled members of one batched search, split among lanes (each its own
    :class:`_Lane`) that threads run at once from :data:`THREAD_MEMBERS` members a lane
    on — the attempts run without the GIL; a member's answer does not depend on its lane.

    Args:
        search: As :class:`_Lane`'s.
        lanes: How many lanes (default: one per usable CPU).
    """

    def __init__(self, search: Any, lanes: int | None = None):
        self._search = search
        self._lanes = [_Lane(search, search.scratch)]
        self._count = usable_cpus() if lanes is None else lanes

    def run(self, Q: np.ndarray, p_d: np.ndarray, R_d: np.ndarray, seed: int) -> tuple | None:
        """Every member's search (as the batched search's ``run``): ``(success, q,
        position error, orientation error, iterations, restarts)``, one entry per member;
        None when an attempt needs the reference."""
        from ..compiled import ik_batch as k

        n, nq = Q.shape
        batch = (
            stream_keys(seed, np.arange(n)), p_d, np.ascontiguousarray(R_d).reshape(n, 9),
            np.ascontiguousarray(Q),
        )  # fmt: skip
        out = (np.empty((n, nq)), np.zeros((n, 2)), np.zeros((n, 3), dtype=np.int64))
        lanes = min(self._count, max(1, n // THREAD_MEMBERS))
        while len(self._lanes) < lanes:
            self._lanes.append(_Lane(self._search))
        if lanes == 1:
            ok = self._lanes[0].run(0, n, batch, out)
        else:
            cuts = np.linspace(0, n, lanes + 1).astype(int).tolist()
            with ThreadPoolExecutor(lanes, "qpik-batch-ik") as pool:
                jobs = [
                    pool.submit(lane.run, a, b, batch, out)
                    for lane, a, b in zip(self._lanes, cuts[:-1], cuts[1:])
                ]
                ok = all([job.result() for job in jobs])
        if not ok:
            return None
        best_q, errors, counts = out
        q = self._search.wrap.nearest_rows(best_q, Q)
        return (
            counts[:, k.C_SUCCESS] != 0, q, errors[:, k.R_EP].copy(), errors[:, k.R_ER].copy(),
            counts[:, k.C_ITERATIONS].astype(int), counts[:, k.C_ATTEMPTS].astype(int),
        )  # fmt: skip

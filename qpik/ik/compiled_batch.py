""":func:`qpik.solve_ik_batch` on the compiled path: each member's search of
:mod:`qpik.ik.batch`, its attempts in compiled code (:func:`qpik.compiled.ik.member_attempt`)
and its restarts drawn here by the member's own generator, as the batched reference
draws them. A member's search depends on its own target, start and index only, so the
members run one after the other and give the batch's answers; should any attempt need
the reference, the whole batch runs there."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

from ..batch.compiled_lockstep import usable_cpus
from ..configuration import Configuration
from ..tasks import FrameTask

THREAD_MEMBERS = 64
"""Members per lane from which the lanes run in threads (a member's search is tens of
microseconds at least: fewer are not worth a thread's hand-over)."""


class _Lane:
    """One lane of the compiled members of a batched search (its model, frame and
    tuning): a configuration, task, problem and buffers of its own.

    Args:
        search: The batched search (``qpik.ik.batch``) whose members run here: its
            model, frame, tolerances, budget, tuning, ranges, wrap and sampler are read.
    """

    def __init__(self, search: Any):
        from ..compiled import ik as kernel
        from ..compiled.kernel import ready
        from ..compiled.mujoco_c import ADDRESSES
        from ..compiled.pointers import address
        from ..compiled.records import frame_record
        from ..problem import Problem

        ready()
        self._kernel, self._fns, self._search = kernel, ADDRESSES, search
        model = search.model
        frame_name, frame_type = search.kinematics.frame
        self._cfg = Configuration(model)
        self.task = FrameTask(
            frame_name, frame_type, orientation_cost=0.0 if search.position_only else 1.0,
            gain=1.0, model=model,
        )  # fmt: skip
        self.task.set_target(np.eye(4))
        self.task.prepare(self._cfg)
        nv, dim = model.nv, self.task.dim
        self._P = Problem(dim, nv)
        self._keep: list = [self._P]
        self._record = np.array(
            frame_record(self.task, 0, self._cfg.data, nv, self._keep), dtype=np.int64
        )
        wrap = search.wrap
        self._wrap_idx = np.array(wrap._idx, dtype=np.int64)
        self._wrap_centre = np.array(wrap._centre, dtype=float)
        self._bounds = np.array([search.lo, search.hi], dtype=float)
        tuning = search.tuning
        k = kernel
        self._scalars = np.zeros(10)
        s = self._scalars
        s[k.S_TOL_P], s[k.S_TOL_R] = search.tol_p, search.tol_r
        s[k.S_KEEP], s[k.S_GAIN] = 1.0 - tuning.stall_decrease, tuning.range_gain
        s[k.S_LM_WEIGHT], s[k.S_BASE2] = tuning.lm_weight, tuning.base_damping**2
        self._ints = np.zeros(9, dtype=np.int64)
        i = self._ints
        i[k.I_MAX], i[k.I_WINDOW] = search.max_iterations, tuning.stall_window
        i[k.I_POSITION_ONLY], i[k.I_UNIT] = search.position_only, dim  # I_UNIT: the rows
        i[k.I_CLIPPED] = tuning.clipped_attempts
        i[k.I_A], i[k.I_B] = address(self._P.A), address(self._P.b)
        self._history = np.zeros(tuning.stall_window + 1)
        self._best = np.zeros(model.nq)
        self._scratch = np.zeros((5, nv))
        n = max(nv, dim)
        self._work = np.zeros(4 * n * n + 4 * n)
        self._out = np.zeros(3)

    def members(
        self, a: int, b: int, Q: np.ndarray, p_d: np.ndarray, R_d: np.ndarray, seed: int,
        out: tuple,
    ) -> bool:  # fmt: skip
        """The searches of members ``a … b − 1`` into ``out`` (success, best q, position
        and orientation errors, iterations, restarts); False when an attempt needs the
        reference."""
        search, k = self._search, self._kernel
        success, best_q, ep, er, iterations, attempts = out
        T = np.eye(4)
        s, ints, data = self._scalars, self._ints, self._cfg.data
        m_at, d_at = search.model._address, data._address
        for member in range(a, b):
            T[:3, :3], T[:3, 3] = R_d[member], p_d[member]
            self.task.set_target(T)
            start = Q[member]
            best = self._best
            best[:] = start
            search.wrap.central_rows(best[None])  # the batch's first best: the wrapped start
            s[k.S_BEST_EW], s[k.S_BEST_EP], s[k.S_BEST_ER] = np.inf, np.inf, 0.0
            rng = None
            for attempt in range(search.restarts + 1):
                if attempt:
                    if rng is None:
                        rng = np.random.default_rng([seed, member])
                    start = search.sampler.draw(rng, search.tuning.spread(attempt))
                    start[search.held] = Q[member][search.held]
                ints[k.I_ATTEMPT] = attempt
                code = k.member_attempt(
                    self._fns, m_at, d_at, self._record, data.qpos,
                    np.ascontiguousarray(start, dtype=float), s, ints, self._bounds,
                    self._wrap_idx, self._wrap_centre, self._history, best, self._scratch,
                    self._work, self._out,
                )  # fmt: skip
                if code == k.NEEDS_REFERENCE:
                    return False
                iterations[member] += int(self._out[2])
                attempts[member] = attempt
                if code == k.CONVERGED:
                    success[member] = True
                    break
            best_q[member] = best
            ep[member], er[member] = s[k.S_BEST_EP], s[k.S_BEST_ER]
        return True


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
        self._lanes = [_Lane(search)]
        self._count = usable_cpus() if lanes is None else lanes

    def run(self, Q: np.ndarray, p_d: np.ndarray, R_d: np.ndarray, seed: int) -> tuple | None:
        """Every member's search (as the batched search's ``run``): ``(success, q,
        position error, orientation error, iterations, restarts)``, one entry per member;
        None when an attempt needs the reference."""
        n, nq = Q.shape
        out = (
            np.zeros(n, dtype=bool), np.empty((n, nq)), np.empty(n), np.empty(n),
            np.zeros(n, dtype=int), np.zeros(n, dtype=int),
        )  # fmt: skip
        lanes = min(self._count, max(1, n // THREAD_MEMBERS))
        while len(self._lanes) < lanes:
            self._lanes.append(_Lane(self._search))
        if lanes == 1:
            ok = self._lanes[0].members(0, n, Q, p_d, R_d, seed, out)
        else:
            cuts = np.linspace(0, n, lanes + 1).astype(int).tolist()
            with ThreadPoolExecutor(lanes, "qpik-batch-ik") as pool:
                jobs = [
                    pool.submit(lane.members, a, b, Q, p_d, R_d, seed, out)
                    for lane, a, b in zip(self._lanes, cuts[:-1], cuts[1:])
                ]
                ok = all([job.result() for job in jobs])
        if not ok:
            return None
        success, best_q, ep, er, iterations, attempts = out
        q = self._search.wrap.nearest_rows(best_q, Q)
        return success, q, ep, er, iterations, attempts

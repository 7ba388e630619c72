"""The search's attempt on the compiled path: the loop of
:meth:`~qpik.ik.attempt.Search.attempt` over :class:`~qpik.ik.iteration.FastIteration`'s
steps in one compiled call (:mod:`qpik.compiled.ik`). The Python loop stays the
reference; an attempt the compiled code hands back runs there."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .iteration import FastIteration
    from .tuning import IKTuning


class CompiledAttempt:
    """The compiled attempt of one :class:`~qpik.ik.iteration.FastIteration` (its task,
    problem, ranges and windows read once; the iteration lives as long).

    Args:
        iteration: The fast iteration (its task bound, its target set before each run).
    """

    def __init__(self, iteration: FastIteration):
        from ..compiled import ik as kernel
        from ..compiled.kernel import ready
        from ..compiled.mujoco_c import ADDRESSES
        from ..compiled.pointers import address, any_address
        from ..compiled.records import frame_record

        ready()  # the tick's kernel shares this one's compiled pieces
        self._kernel, self._fns = kernel, ADDRESSES
        cfg = iteration.configuration
        self._model, self._data = cfg.model, cfg.data
        task, P = iteration._task, iteration._P
        nv = cfg.model.nv
        self._keep: list = [task, P]
        self._record = np.array(frame_record(task, 0, cfg.data, nv, self._keep), dtype=np.int64)
        lo, hi = np.array(iteration._lo_f), np.array(iteration._hi_f)
        self._bounds = np.array([lo, hi, iteration._glo, iteration._ghi], dtype=float)
        windows = iteration._windows
        self._wrap_idx = np.array([i for i, _ in windows], dtype=np.int64)
        self._wrap_centre = np.array([c for _, c in windows], dtype=float)
        self._weights = np.ascontiguousarray(task._weights, dtype=float)
        self._gain = iteration._gain  # the bounds' g
        self._scalars = np.zeros(6)
        self._ints = np.zeros(7, dtype=np.int64)
        self._ints[kernel.I_A], self._ints[kernel.I_B] = address(P.A), address(P.b)
        self._best = np.zeros(nv)
        self._scratch = np.zeros((5, nv))
        n = max(nv, task.dim)
        self._work = np.zeros(4 * n * n + 4 * n)
        self._history = np.zeros(0)
        self._out = np.zeros(3)
        self._settings: tuple = ()  # what the scalars and ints were last written for
        self._keep += [self._model, self._data, self._fns]
        at = {
            "fns": any_address(self._fns), "n_fns": len(self._fns), "model": cfg.model._address,
            "data": cfg.data._address, "record": any_address(self._record),
            "qpos": address(cfg.data.qpos), "nv": nv, "scalars": address(self._scalars),
            "ints": any_address(self._ints), "bounds": address(self._bounds),
            "wrap_idx": any_address(self._wrap_idx), "wrap_centre": address(self._wrap_centre),
            "n_wrap": len(self._wrap_idx), "weights": address(self._weights),
            "dim": len(self._weights), "history": 0, "n_history": 0,
            "best": address(self._best), "scratch": address(self._scratch),
            "work": address(self._work), "n_work": len(self._work), "out": address(self._out),
        }  # fmt: skip
        self._head = np.array([at[name] for name in kernel.ATTEMPT_HEAD], dtype=np.int64)

    def run(
        self,
        q: np.ndarray,
        max_iterations: int,
        exact: bool,
        tolerances: tuple[float, float],
        position_only: bool,
        unit_weights: bool,
        tuning: IKTuning,
    ) -> tuple[int, np.ndarray, float, float, int]:
        """One attempt from ``q``: ``(outcome, q, position error, orientation error,
        steps)`` — the outcome one of :mod:`qpik.compiled.ik`'s (``q`` the converged
        iterate or the best one; on ``NEEDS_REFERENCE`` the rest is meaningless)."""
        k = self._kernel
        settings = (max_iterations, exact, tolerances, position_only, unit_weights, tuning)
        if settings != self._settings:  # a search's attempts share all but ``exact``
            self._write(settings)
        code = k.attempt_at(self._head, np.ascontiguousarray(q, dtype=float))
        out = self._out
        q_out = self._data.qpos.copy() if code == k.CONVERGED else self._best.copy()
        return code, q_out, float(out[0]), float(out[1]), int(out[2])

    def _write(self, settings: tuple) -> None:
        """The kernel's scalars and ints for ``settings`` (:meth:`run`'s arguments but
        ``q``), and a history long enough for its iterations."""
        max_iterations, exact, tolerances, position_only, unit_weights, tuning = settings
        k, s, ints = self._kernel, self._scalars, self._ints
        s[k.S_TOL_P], s[k.S_TOL_R] = tolerances
        s[k.S_LM_WEIGHT], s[k.S_BASE] = tuning.lm_weight, tuning.base_damping
        s[k.S_KEEP], s[k.S_GAIN] = 1.0 - tuning.stall_decrease, self._gain
        ints[k.I_MAX], ints[k.I_WINDOW] = max_iterations, tuning.stall_window
        ints[k.I_EXACT] = exact
        ints[k.I_POSITION_ONLY], ints[k.I_UNIT] = position_only, unit_weights
        if len(self._history) < max_iterations + 1:
            self._history = np.zeros(max_iterations + 1)
            self._head[k.AH.history] = self._history.ctypes.data
            self._head[k.AH.n_history] = len(self._history)
        self._settings = settings

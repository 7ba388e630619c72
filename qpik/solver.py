"""The per-tick solver: tasks + damping + limits → one problem → ``qdot``."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from . import backends as _backends
from .backends.base import BackendFailure
from .backends.closed_form import solve_unconstrained, svd
from .configuration import Configuration
from .damping import ConstantDamping, DampingSchedule, as_schedule
from .exceptions import InvalidValueError, SolverError, UnknownNameError
from .limits.base import Limit
from .problem import Problem
from .tasks.base import DiagonalTask, Task
from .validation import check_dt

LIMIT_MODES = ("qp", "clip", "scale")
FALLBACKS = (None, "clip")
_AT_LIMIT_RTOL = 1e-9
_maximum, _minimum = np.maximum, np.minimum
_add_reduce = np.add.reduce  # ndarray.sum() adds a Python wrapper per call


class Solution:
    """Result of one tick.

    Attributes:
        qdot: Joint velocity command (rad/s; m/s for slides), shape ``(nv,)``.
        status: ``"optimal"`` (the problem's minimiser, bounds met), ``"clipped"`` /
            ``"scaled"`` (limit modes "clip"/"scale" changed the unconstrained
            answer), ``"inaccurate"`` (an approximate backend stopped at its iteration
            limit with small residuals; bounds still met exactly), or
            ``"fallback: <reason>"`` (the backend failed and the configured fallback
            produced ``qdot``).
        backend: Name of what produced ``qdot``: ``"closed_form"`` or a QP backend.
        damping: The λ used this tick.
        lower, upper: The tick's velocity box (rad/s).
    Singular-value diagnostics of the stacked weighted task Jacobian ``A`` —
    :attr:`singular_values`, :attr:`sigma_min`, :attr:`manipulability` — reuse the SVD
    of the tick when it had one (adaptive damping) and are computed on first access
    otherwise, so they cost nothing on the fast path.
    """

    __slots__ = (
        "_A",
        "_s",
        "_vel_hi",
        "_vel_lo",
        "backend",
        "damping",
        "lower",
        "qdot",
        "status",
        "upper",
    )

    def __init__(self, qdot, status, backend, damping, lower, upper, vel_lo, vel_hi, A, s):
        self.qdot = qdot
        self.status = status
        self.backend = backend
        self.damping = damping
        self.lower = lower
        self.upper = upper
        self._vel_lo = vel_lo
        self._vel_hi = vel_hi
        self._A = A
        self._s = s

    def _on(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        tol = _AT_LIMIT_RTOL * (1.0 + np.abs(self.qdot))
        return (self.qdot - lo <= tol) | (hi - self.qdot <= tol)

    @property
    def at_velocity_limit(self) -> np.ndarray:
        """Mask of joints whose command sits on a speed limit (to 1e-9 relative)."""
        if self._vel_lo is None:
            return np.zeros(len(self.qdot), dtype=bool)
        return self._on(self._vel_lo, self._vel_hi)

    @property
    def active_bounds(self) -> np.ndarray:
        """Mask of joints whose command sits on any bound of the tick's box."""
        return self._on(self.lower, self.upper)

    @property
    def singular_values(self) -> np.ndarray:
        """Singular values of the stacked weighted task Jacobian, descending."""
        if self._s is None:
            self._s = np.linalg.svd(self._A, compute_uv=False)
        return self._s

    @property
    def sigma_min(self) -> float:
        """Smallest singular value σ_min of the task Jacobian (0 if rank-deficient)."""
        s = self.singular_values
        return float(s[-1]) if s.size else float("nan")

    @property
    def manipulability(self) -> float:
        """Yoshikawa's manipulability ``w = Π σ_i = sqrt(det(A Aᵀ))`` (rows ≤ nv)."""
        s = self.singular_values
        return float(np.prod(s)) if s.size else float("nan")

    @property
    def task_jacobian(self) -> np.ndarray:
        """The stacked weighted task Jacobian ``A`` of this tick (a copy)."""
        return self._A.copy()

    def __repr__(self) -> str:
        return (
            f"Solution(status={self.status!r}, backend={self.backend!r}, "
            f"damping={self.damping:g}, qdot={np.array2string(self.qdot, precision=4)})"
        )


class Solver:
    r"""Differential IK: one constrained least-squares problem per tick.

    .. math::

        \min_{\dot q}\; \tfrac12 \sum_i \|W_i (J_i \dot q - v_i^*)\|^2
        + \tfrac12 \lambda(q)^2 \|\dot q\|^2 \quad\text{s.t.}\quad l \le \dot q \le u

    The unconstrained minimiser has a closed form (pseudoinverse for λ = 0 — the
    minimum-norm solution —, damped least squares for λ > 0). How the box from the
    limits meets the command is ``limit_mode``:

    - ``"qp"``: limits are constraints of the problem. The closed form is tried first
      and kept when it lies inside the box (then it *is* the QP's minimiser, and the
      minimum-norm one); otherwise the QP backend solves the problem and its answer is
      projected onto the box, so even an approximate solver never exceeds a limit.
      While bounds keep binding, an exact backend (daqp, quadprog) with a unique
      optimum (λ > 0) is called directly on the next tick, skipping the closed form.
    - ``"clip"``: closed form, then each joint clipped to its bound (changes the
      Cartesian direction of the motion).
    - ``"scale"``: closed form, then one common factor so every joint fits (keeps the
      direction); joints whose box excludes 0 are clipped afterwards.

    Args:
        tasks: Tasks (``qpik.tasks``).
        limits: Limits (``qpik.limits``).
        damping: λ ≥ 0 (task units per rad/s) or a :class:`~qpik.damping.DampingSchedule`.
        backend: A name from :func:`qpik.backends.available`.
        limit_mode: One of ``"qp"``, ``"clip"``, ``"scale"``.
        backend_settings: Keyword settings passed to the backend.
        fallback: ``None`` — a backend failure raises :class:`~qpik.SolverError`;
            ``"clip"`` — fall back to the clipped closed form and say so in the status.
        always_qp: In ``"qp"`` mode, call the backend even when the closed form is
            feasible (for benchmarking a backend; the answer is the same up to the
            backend's accuracy, but with λ = 0 it need not be the minimum-norm one).
        model: Optional model, to check every name at construction.

    Use::

        sol = solver.solve(configuration, dt)
        configuration.integrate_inplace(sol.qdot, dt)
    """

    def __init__(
        self,
        tasks: Sequence[Task | DiagonalTask],
        limits: Sequence[Limit] = (),
        damping: float | DampingSchedule = 0.0,
        backend: str = "daqp",
        limit_mode: str = "qp",
        backend_settings: Mapping[str, Any] | None = None,
        fallback: str | None = None,
        always_qp: bool = False,
        model: mujoco.MjModel | None = None,
    ):
        tasks = list(tasks)
        for t in tasks:
            if not isinstance(t, Task | DiagonalTask):
                raise InvalidValueError(f"not a qpik task: {t!r} (wrap mink tasks in MinkTask)")
        for lim in limits:
            if not isinstance(lim, Limit):
                raise InvalidValueError(f"not a qpik limit: {lim!r}")
        if limit_mode not in LIMIT_MODES:
            raise UnknownNameError("limit_mode", limit_mode, LIMIT_MODES)
        if fallback not in FALLBACKS:
            raise UnknownNameError("fallback", fallback, ["clip"])
        self._schedule = as_schedule(damping)
        self._backend = _backends.make(backend, **dict(backend_settings or {}))
        self.backend_name = backend
        if self._backend is None and limit_mode == "qp" and limits:
            raise InvalidValueError(
                "backend 'closed_form' cannot enforce limits as constraints; use "
                f"limit_mode 'clip' or 'scale', or a QP backend from {_backends.available()}"
            )
        self.tasks = tasks
        self.limits = sorted(limits, key=lambda lim: lim.priority)
        self.limit_mode = limit_mode
        self.fallback = fallback
        self.always_qp = bool(always_qp)
        self._row_tasks = [t for t in tasks if isinstance(t, Task)]
        self._diag_tasks = [t for t in tasks if isinstance(t, DiagonalTask)]
        self._model: mujoco.MjModel | None = None
        if model is not None:
            self._bind(model)

    # -- properties ---------------------------------------------------------------
    @property
    def backend(self) -> str:
        """Name of the QP backend (``"closed_form"`` if none)."""
        return self.backend_name

    @property
    def damping(self) -> DampingSchedule:
        """The damping schedule (a :class:`~qpik.ConstantDamping` for a number)."""
        return self._schedule

    @property
    def problem(self) -> Problem | None:
        """The last tick's problem (arrays reused between ticks)."""
        return self._problem if self._model is not None else None

    @classmethod
    def from_config(cls, config: str | Path | Mapping[str, Any], model=None) -> Solver:
        """Build a solver from a TOML file or a mapping (see :mod:`qpik.config`)."""
        from .config import load_controller

        return load_controller(config, model=model).solver

    # -- set-up -------------------------------------------------------------------
    def _bind(self, model: mujoco.MjModel) -> None:
        for t in self.tasks:
            t.bind(model)
        for lim in self.limits:
            lim.bind(model)
        nv = model.nv
        row = 0
        slices = []
        for t in self._row_tasks:
            slices.append(slice(row, row + t.dim))
            row += t.dim
        self._problem = P = Problem(row, nv)
        # Stable views: tasks may cache them (and write straight into the problem).
        self._views = [(P.A[sl], P.b[sl]) for sl in slices]
        self._qdot_prev = np.zeros(nv)
        self._needs_prev = any(lim.uses_previous_command for lim in self.limits)
        self._diag_extra = np.zeros(nv)
        for t in self._diag_tasks:
            self._diag_extra += t.diagonal(nv)
        self._diag_uniform = not self._diag_tasks
        self._lam_cached = None
        # Skipping the closed form is only safe for an exact backend with a unique
        # optimum (D > 0); otherwise the closed form's minimum-norm answer is wanted.
        self._qp_direct_ok = bool(
            self._backend is not None
            and self._backend.exact
            and (
                (isinstance(self._schedule, ConstantDamping) and self._schedule.lam > 0)
                or bool(np.all(self._diag_extra > 0))
            )
        )
        self._qp_last = False
        self._model = model

    def reset(self) -> None:
        """Forget the previous command (AccelerationLimit) and backend warm starts."""
        if self._model is not None:
            self._qdot_prev[:] = 0.0
        if self._backend is not None:
            self._backend.reset()
        self._qp_last = False

    # -- one tick -------------------------------------------------------------------
    def solve(self, configuration: Configuration, dt: float) -> Solution:
        """Joint velocity command for this tick (see the class docstring).

        Raises:
            InvalidValueError: bad dt or a non-finite configuration.
            TargetNotSetError: a task has no target.
            SolverError: the backend failed and no fallback is configured.
        """
        if type(dt) is not float or not 0.0 < dt < math.inf:
            dt = check_dt(dt)
        model = configuration.model
        if model is not self._model:
            self._bind(model)
        qpos = configuration.data.qpos
        if not math.isfinite(_add_reduce(qpos)):
            raise InvalidValueError(f"configuration q is not finite: {qpos.tolist()}")
        for t in self.tasks:
            t.prepare(configuration)
        P = self._problem

        # Tasks -> stacked rows of A, b.
        for t, (A_rows, b_rows) in zip(self._row_tasks, self._views):
            t.fill(configuration, dt, A_rows, b_rows)

        # Damping -> diagonal D = λ² + damping tasks.
        schedule = self._schedule
        if schedule.needs_singular_values:
            factors = svd(P.A)
            lam = float(schedule(factors[1]))
        else:
            factors, lam = None, float(schedule(None))
        if lam != self._lam_cached:
            np.add(self._diag_extra, lam * lam, out=P.diag)
            self._lam_cached = lam

        # Limits -> box (each box clipped into the ones before it: priority wins).
        lo, hi = P.lower, P.upper
        vel_lo = vel_hi = None
        limits = self.limits
        if limits:
            prev = self._qdot_prev
            src_lo, src_hi = limits[0].compute_bounds(configuration, dt, prev)
            if limits[0].priority == 0:
                vel_lo, vel_hi = src_lo, src_hi
                if vel_lo.flags.writeable:  # a constant box (VelocityLimit) is shared as is
                    vel_lo, vel_hi = vel_lo.copy(), vel_hi.copy()
            for lim in limits[1:]:
                l_i, u_i = lim.compute_bounds(configuration, dt, prev)
                # hi ← clip(u_i, src_lo, src_hi), then lo ← clip(l_i, src_lo, hi): the
                # same as clipping both into the old box (l_i ≤ u_i), safe when src_* are
                # lo/hi themselves; raw ufuncs, as np.clip's wrapper costs more here.
                _maximum(_minimum(u_i, src_hi, out=hi), src_lo, out=hi)
                _minimum(_maximum(l_i, src_lo, out=lo), hi, out=lo)
                src_lo, src_hi = lo, hi
                if lim.priority == 0:
                    vel_lo, vel_hi = lo.copy(), hi.copy()
            if src_lo is not lo:
                np.copyto(lo, src_lo)
                np.copyto(hi, src_hi)

        # Solve.
        status, used = "optimal", _backends.CLOSED_FORM
        direct_qp = (
            self.limit_mode == "qp"
            and self._backend is not None
            and (self.always_qp or (self._qp_last and self._qp_direct_ok))
        )
        if direct_qp:  # the backend alone decides; skip the closed form
            if not (math.isfinite(_add_reduce(P.A.ravel())) and math.isfinite(_add_reduce(P.b))):
                raise InvalidValueError(
                    "the tasks produced a non-finite problem (check targets and costs)"
                )
            qdot = None
        else:
            qdot = solve_unconstrained(P, factors, lam * lam if self._diag_uniform else None)
        if qdot is not None and not math.isfinite(_add_reduce(qdot)):  # NaN/inf in a task
            raise InvalidValueError(
                "the tasks produced a non-finite problem (check targets and costs): "
                f"closed-form qdot = {qdot.tolist()}"
            )
        if limits or direct_qp:
            mode = self.limit_mode
            if mode == "clip":
                clipped = _minimum(_maximum(qdot, lo), hi)
                if not np.array_equal(clipped, qdot):
                    status = "clipped"
                qdot = clipped
            elif mode == "scale":
                qdot, status = _scale_into(qdot, lo, hi)
            elif direct_qp or not _inside(qdot, lo, hi):
                if self._backend is None:
                    qdot = np.clip(qdot, lo, hi)
                    status = "clipped"
                else:
                    try:
                        qdot = self._backend.solve(P, self._qdot_prev)
                        used = self.backend_name
                        if self._backend.inexact:
                            status = "inaccurate"
                    except BackendFailure as exc:
                        if qdot is None:
                            qdot = solve_unconstrained(P, factors)
                        if self.fallback is None:
                            raise SolverError(
                                f"backend {self.backend_name!r} failed: {exc.status}",
                                exc.status,
                                P.copy(),
                            ) from None
                        status = f"fallback: {exc.status}"
                    # Exact bounds whatever the backend (a projection onto the box).
                    _minimum(_maximum(qdot, lo, out=qdot), hi, out=qdot)

        if used == self.backend_name and self._qp_direct_ok:
            # While bounds bind, go straight to the (exact) backend next tick; once the
            # answer leaves every bound, the closed form is tried first again.
            self._qp_last = not _strictly_inside(qdot, lo, hi)
        else:
            self._qp_last = False
        if self._needs_prev:
            self._qdot_prev[:] = qdot
        return Solution(
            qdot,
            status,
            used,
            lam,
            lo.copy(),
            hi.copy(),
            vel_lo,
            vel_hi,
            P.A.copy(),
            None if factors is None else factors[1],
        )

    def __repr__(self) -> str:
        return (
            f"Solver(tasks={self.tasks}, limits={[type(x).__name__ for x in self.limits]}, "
            f"damping={self._schedule}, backend={self.backend_name!r}, "
            f"limit_mode={self.limit_mode!r})"
        )


def _inside(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    # On a handful of joints, plain floats beat two numpy reductions.
    return all(a <= v <= b for v, a, b in zip(x.tolist(), lo.tolist(), hi.tolist()))


def _strictly_inside(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    tol = 1e-12
    return all(a + tol < v < b - tol for v, a, b in zip(x.tolist(), lo.tolist(), hi.tolist()))


def _scale_into(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, str]:
    """One factor α ∈ [0, 1] so that α·x fits the box (joints whose box excludes 0
    are clipped afterwards)."""
    alpha = 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        over = (x > hi) & (hi >= 0)
        under = (x < lo) & (lo <= 0)
        if over.any():
            alpha = min(alpha, float(np.min(hi[over] / x[over])))
        if under.any():
            alpha = min(alpha, float(np.min(lo[under] / x[under])))
    y = np.clip(alpha * x, lo, hi)
    return y, ("optimal" if alpha == 1.0 and np.array_equal(y, x) else "scaled")

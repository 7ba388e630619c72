"""What one tick returns: the command, how it was found, and diagnostics on demand."""

from __future__ import annotations

import enum
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from .configuration import dof_name
from .limits.base import Box, BoxKind

if TYPE_CHECKING:
    from .problem import Layout, Problem

AT_LIMIT_RTOL = 1e-9
"""A joint is "at" a bound when within this much of it, relative to ``1 + |qdot|``."""


class Status(str, enum.Enum):
    """How the command of a tick was found; each value equals its string."""

    OPTIMAL = "optimal"
    """The problem's minimiser, bounds met, checked (finite, in the box, KKT residual
    within the backend's tolerance)."""
    CLIPPED = "clipped"
    """Limit mode "clip" changed the unconstrained answer."""
    SCALED = "scaled"
    """Limit mode "scale" changed the unconstrained answer."""
    INACCURATE = "inaccurate"
    """An approximate backend stopped at its iteration limit with small residuals;
    bounds still met exactly."""
    RELAXED = "relaxed"
    """The limits could not all be met; some gave way by the policy of
    :mod:`qpik.relaxation` (rows demanding separation, then constraint tasks, then the
    acceleration limit), and the command is the checked QP answer of the relaxed
    problem; ``Solution.reason`` names what gave way and by how much."""
    FALLBACK = "fallback"
    """The backend failed and the configured fallback produced the command
    (``Solution.reason`` says why)."""

    def __str__(self) -> str:
        return self.value


class Solution:
    """Result of one tick.

    Attributes:
        qdot: Joint velocity command (rad/s; m/s for slides), shape ``(nv,)``.
        status: A :class:`Status` (compares equal to its string, e.g. ``"optimal"``).
        reason: Why the chosen backend's answer was not used (rescued by daqp, or the
            fallback), or what it said of an inaccurate answer; "" otherwise.
        backend: Name of what produced ``qdot``: ``"closed_form"``, the chosen QP
            backend, or ``"daqp"`` when it rescued a failed answer.
        kkt_residual: The checked relative KKT residual of a QP answer
            (:func:`qpik.optimality.kkt_residual`), None on ticks without a QP (the
            closed form inside the box is the exact minimiser by construction).
        damping: The λ used this tick (the schedule's, raised by the Solver's curvature
            term: ``sqrt(λ² + μ)``).
        lower, upper: The tick's velocity box (rad/s).
        speed_factor: The factor of ``Solver(speed_scaling=...)`` applied to the
            command (1.0 when none, or none was needed).

    What binds: :attr:`active_constraints` names every bound and row the command sits
    on (``"VelocityLimit: elbow_joint upper"``, ``"collision: wrist_3–floor"``);
    :meth:`task_residuals` says how far each task is from its desired velocity.

    Singular-value diagnostics — :attr:`singular_values`, :attr:`sigma_min`,
    :attr:`manipulability` — describe the *monitored* tasks (by default the frame
    tasks, the ones that can become singular; see ``Solver(singular_tasks=...)``);
    :meth:`task_singular_values` gives them per task. They reuse the tick's SVD when
    adaptive damping needed one and are computed on first access otherwise, so they
    cost nothing on the fast path.
    """

    __slots__ = (
        "_A",
        "__weakref__",
        "_b",
        "_boxes",
        "_layout",
        "_live",
        "_lower",
        "_rows",
        "_s",
        "_upper",
        "backend",
        "damping",
        "kkt_residual",
        "qdot",
        "reason",
        "speed_factor",
        "status",
    )

    def __init__(
        self,
        qdot: np.ndarray,
        status: Status,
        backend: str,
        damping: float,
        lower: np.ndarray,
        upper: np.ndarray,
        boxes: Sequence[Box],
        A: np.ndarray,
        layout: Layout | None = None,
        singular_values: np.ndarray | None = None,
        reason: str = "",
        kkt_residual: float | None = None,
        b: np.ndarray | None = None,
        rows: tuple[np.ndarray, np.ndarray] | None = None,
        speed_factor: float = 1.0,
    ):
        self.qdot = qdot
        self.status = status
        self.reason = reason
        self.backend = backend
        self.damping = damping
        self._lower = lower
        self._upper = upper
        self._live = False  # whether the arrays are still a problem's (from_problem)
        self._boxes = boxes
        self._A = A
        self._layout = layout
        self._s = singular_values
        self.kkt_residual = kkt_residual
        self._b = b
        self._rows = rows
        self.speed_factor = speed_factor

    @classmethod
    def from_problem(
        cls,
        P: Problem,
        qdot: np.ndarray,
        status: Status,
        backend: str,
        reason: str = "",
        kkt_residual: float | None = None,
        speed_factor: float = 1.0,
    ) -> Solution:
        """The solution of a tick whose problem was ``P``, its boxes, layout and
        singular values kept. It reads ``P``'s arrays until it owns copies of them:
        at its first read of one, or when :meth:`detach` is called — which whoever
        overwrites ``P`` next calls first (the Solver, before its next tick). Copying
        only what is read keeps the per-tick path free of copies nobody uses. A
        solution handed to another thread is detached first, on the thread that
        ticks."""
        rows = (P.G, P.h) if len(P.h) else None
        # By position: every tick makes one, and keywords cost more.
        sol = cls(
            qdot, status, backend, P.damping, P.lower, P.upper, P.boxes, P.A, P.layout,
            P.singular_values, reason, kkt_residual, P.b, rows, speed_factor,
        )  # fmt: skip
        sol._live = True
        return sol

    def detach(self) -> None:
        """Own copies of the problem's arrays this solution still reads (a no-op once
        it does): call it before the problem is overwritten."""
        if self._live:
            self._live = False
            self._A, self._lower, self._upper = (
                self._A.copy(),
                self._lower.copy(),
                self._upper.copy(),
            )
            if self._b is not None:
                self._b = self._b.copy()
            if self._rows is not None:
                self._rows = (self._rows[0].copy(), self._rows[1].copy())

    def __copy__(self) -> Solution:
        """A shallow copy that reads only its own tick's arrays (both own them)."""
        self.detach()
        new = object.__new__(Solution)
        for name in Solution.__slots__:
            if name != "__weakref__":
                setattr(new, name, getattr(self, name))
        return new

    @property
    def lower(self) -> np.ndarray:
        """The lower bounds of the tick's velocity box (rad/s)."""
        if self._live:
            self.detach()
        return self._lower

    @property
    def upper(self) -> np.ndarray:
        """The upper bounds of the tick's velocity box (rad/s)."""
        if self._live:
            self.detach()
        return self._upper

    def _on(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        tol = AT_LIMIT_RTOL * (1.0 + np.abs(self.qdot))
        return (self.qdot - lo <= tol) | (hi - self.qdot <= tol)

    @property
    def at_velocity_limit(self) -> np.ndarray:
        """Mask of joints whose command sits on a speed limit (to 1e-9 relative)."""
        mask = np.zeros(len(self.qdot), dtype=bool)
        for box in self._boxes:
            if box.kind is BoxKind.VELOCITY:
                mask |= self._on(box.lower, box.upper)
        return mask

    @property
    def active_bounds(self) -> np.ndarray:
        """Mask of joints whose command sits on any bound of the tick's box."""
        return self._on(self.lower, self.upper)

    @property
    def boxes(self) -> Sequence[Box]:
        """The limits' boxes of this tick (before intersection)."""
        return self._boxes

    @property
    def singular_values(self) -> np.ndarray:
        """Singular values of the monitored tasks' stacked weighted Jacobian, descending."""
        if self._s is None:
            monitored = None if self._layout is None else self._layout.monitored
            block = self._A if monitored is None else self._A[monitored]
            self._s = np.linalg.svd(block, compute_uv=False)
        return self._s

    @property
    def sigma_min(self) -> float:
        """Smallest singular value σ_min of the monitored Jacobian (0 if rank-deficient)."""
        s = self.singular_values
        return float(s[-1]) if s.size else float("nan")

    @property
    def manipulability(self) -> float:
        """Yoshikawa's manipulability ``w = Π σ_i = sqrt(det(J Jᵀ))`` (rows ≤ nv) of the
        monitored Jacobian."""
        s = self.singular_values
        return float(np.prod(s)) if s.size else float("nan")

    def task_singular_values(self) -> dict[str, np.ndarray]:
        """Singular values of each row task's weighted Jacobian, by task name (the
        task's ``name``, else its class name and position)."""
        if self._layout is None:
            return {"tasks": self.singular_values}
        out = {}
        for i, (task, rows) in enumerate(self._layout.row_slices.items()):
            key = task.name or f"{type(task).__name__}[{i}]"
            out[key] = np.linalg.svd(self._A[rows], compute_uv=False)
        return out

    @property
    def active_constraints(self) -> list[str]:
        """What the command sits on, to 1e-9 relative; each box bound as
        ``"<limit>: <joint> lower|upper"`` (the bound of the limit whose box made it,
        in priority order), each inequality row as its row limit's label. The
        constraint tasks' equalities are always met and are not listed."""
        out: list[str] = []
        layout = self._layout
        if layout is None:
            return out
        q = self.qdot
        tol = AT_LIMIT_RTOL * (1.0 + np.abs(q))
        for box, limit in zip(self._boxes, layout.limits):
            label = getattr(limit, "name", "") or type(limit).__name__
            for side, bound in (("lower", box.lower), ("upper", box.upper)):
                for i in np.flatnonzero(np.abs(q - bound) <= tol):
                    out.append(f"{label}: {dof_name(layout.model, int(i))} {side}")
        if self._rows is not None:
            G, h = self._rows
            slack = h - G @ q
            names = layout.row_names
            on = np.isfinite(slack) & (slack <= AT_LIMIT_RTOL * (1.0 + np.abs(slack)))
            for i in np.flatnonzero(on):
                out.append(names[i])
        return out

    def task_residuals(self) -> dict[str, float]:
        """‖W (J q̇ − v*)‖ per row task of the objective (task velocity units: m/s,
        rad/s), by task name (as :meth:`task_singular_values`): 0 for a task met exactly
        this tick. Constraint and primary tasks are not listed: they are met exactly
        (rows ``E q̇ = f``)."""
        if self._layout is None or self._b is None:
            return {}
        r = self._A @ self.qdot - self._b
        out = {}
        for i, (task, rows) in enumerate(self._layout.row_slices.items()):
            out[task.name or f"{type(task).__name__}[{i}]"] = float(np.linalg.norm(r[rows]))
        return out

    @property
    def task_jacobian(self) -> np.ndarray:
        """The stacked weighted task Jacobian ``A`` of this tick (a copy)."""
        return self._A.copy()

    def __repr__(self) -> str:
        reason = f", reason={self.reason!r}" if self.reason else ""
        return (
            f"Solution(status={self.status.value!r}{reason}, backend={self.backend!r}, "
            f"damping={self.damping:g}, qdot={np.array2string(self.qdot, precision=4)})"
        )

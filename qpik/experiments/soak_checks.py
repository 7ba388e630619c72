"""The checks of every soak tick (the list in :mod:`qpik.experiments.soak`'s docstring):
how far the command and the new configuration go past each limit, whether an answer
called optimal meets the tolerance of the backend that produced it (its KKT residual
on every QP tick, and at intervals its objective against a cold daqp's optimum), and
:class:`Report`, what one soak case saw.

The bounds come from the soak's scenario (its ``TOL`` and ``ACCEL``), handed to
:class:`TickChecks` once per case, so that the scenario stays the one place that sets
them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, cast

import numpy as np

from .. import backends, scenes
from ..backends import Backend
from ..backends.base import APPROXIMATE_TOLERANCE, EXACT_TOLERANCE
from ..controller import Controller
from ..limits import BoxKind
from ..relaxation import RELAXATION
from ..solution import Solution, Status

if TYPE_CHECKING:
    from ..problem import Problem

EDGE_FAILURES = ("approach", "entering", "cartesian", "chatter")
"""What the collide scenarios count as a failure (:mod:`~qpik.experiments.soak_edges`)."""


@dataclass
class Report:
    """What one soak case saw; ``ok`` when nothing went wrong."""

    scene: str
    backend: str
    mode: str
    ticks: int = 0
    qp_ticks: int = 0
    rescued: int = 0
    fallbacks: int = 0
    inaccurate: int = 0
    exceptions: int = 0
    non_finite: int = 0
    worst_range: float = 0.0
    worst_speed: float = 0.0
    worst_accel: float = 0.0
    kkt_failures: int = 0
    worst_kkt: float = 0.0
    verified: int = 0
    worst_gap: float = 0.0
    yields: int = 0
    range_ticks: int = 0
    relaxed: int = 0
    worst_cartesian: float = 0.0
    scenario: str = "jumps"
    first_problem: str = ""
    seconds: float = 0.0
    counts: dict[str, int] = field(default_factory=dict)

    @property
    def violations(self) -> int:
        """Ticks with a limit exceeded beyond the soak's ``TOL`` (range, speed or
        acceleration)."""
        return self.counts.get("violations", 0)

    @property
    def ok(self) -> bool:
        return not (
            self.exceptions
            or self.non_finite
            or self.violations
            or self.kkt_failures
            or any(self.counts.get(k, 0) for k in ("gap_failures", *EDGE_FAILURES))
        )

    def note(self, what: str) -> None:
        if not self.first_problem:
            self.first_problem = f"tick {self.ticks}: {what}"


def accel_excess(sol: Solution, prev: np.ndarray, dt: float, accel: float) -> tuple[float, int]:
    """``(excess, yields)``: the largest |q̇ − q̇_prev| beyond ``accel``·dt (``accel`` in
    rad/s², ``dt`` in s) on joints where that acceleration range meets the speed and
    range boxes, and the number of joints where it does not — there those win by the
    priority rule, and the command must sit on their edge nearest to it (a miss counts
    as excess)."""
    if not any(box.kind is BoxKind.ACCELERATION for box in sol.boxes):
        return 0.0, 0
    lo, hi = np.full(len(prev), -np.inf), np.full(len(prev), np.inf)
    for box in sol.boxes:
        if box.kind is not BoxKind.ACCELERATION:
            lo, hi = np.maximum(lo, box.lower), np.minimum(hi, box.upper)
    step = accel * dt
    a_lo, a_hi = prev - step, prev + step
    meets = (a_lo <= hi) & (a_hi >= lo)
    if meets.all():  # the common case
        return float(np.maximum.reduce(np.abs(sol.qdot - prev) - step)), 0
    excess = np.where(meets, np.abs(sol.qdot - prev) - step, 0.0)
    edge = np.where(a_hi < lo, lo, hi)  # the nearest edge of the winning box
    missed = np.where(meets, 0.0, np.abs(sol.qdot - edge))
    return float(max(np.max(excess, initial=0.0), np.max(missed, initial=0.0))), int(
        np.count_nonzero(~meets)
    )


class TickChecks:
    """The checks of one soak case's ticks on ``ctrl``: ``tol`` is the largest limit
    excess counted as rounding (rad, rad/s), ``accel`` every joint's acceleration limit
    (rad/s²); the speed limits are the scene's (:func:`qpik.scenes.velocity_limits`)."""

    def __init__(self, ctrl: Controller, tol: float, accel: float) -> None:
        self.ctrl, self.tol, self.accel = ctrl, tol, accel
        self.speed = scenes.velocity_limits(ctrl.model)

    def excess(self, sol: Solution, accel: float) -> dict[str, float]:
        """How far the tick's command and the new q go past each limit (0 within);
        ``accel`` is the acceleration excess, worked out by :func:`accel_excess`."""
        ctrl = self.ctrl
        model, q = ctrl.model, ctrl.configuration.q
        limited = model.jnt_limited.astype(bool)
        lo, hi = model.jnt_range[limited, 0], model.jnt_range[limited, 1]
        qpos = q[model.jnt_qposadr[limited]]
        most = np.maximum.reduce
        return {
            "range": float(max(most(lo - qpos, initial=0.0), most(qpos - hi, initial=0.0))),
            "speed": float(most(np.abs(sol.qdot) - self.speed, initial=0.0)),
            "accel": accel,
        }

    def check(self, report: Report, sol: Solution, prev: np.ndarray) -> None:
        """Check the tick that answered ``sol`` after the command ``prev`` (rad/s), and
        count what it saw into ``report``."""
        tol = self.tol
        if not np.isfinite(sol.qdot).all():
            report.non_finite += 1
            report.note(f"non-finite qdot {sol.qdot.tolist()}")
            return
        accel, yields = accel_excess(sol, prev, self.ctrl.dt, self.accel)
        if sol.status is Status.RELAXED:  # the policy of qpik.relaxation, said in the reason
            report.relaxed += 1
            if "acceleration limit" in sol.reason:
                accel = 0.0
        excess = self.excess(sol, accel)
        report.worst_range = max(report.worst_range, excess["range"])
        report.worst_speed = max(report.worst_speed, excess["speed"])
        report.worst_accel = max(report.worst_accel, excess["accel"])
        over = [f"{name} limit exceeded by {v:.1e}" for name, v in excess.items() if v > tol]
        if over:
            report.counts["violations"] = report.counts.get("violations", 0) + 1
            report.note("; ".join(over))
        if sol.kkt_residual is not None:
            report.qp_ticks += 1
            report.worst_kkt = max(report.worst_kkt, sol.kkt_residual)
            if not sol.kkt_residual <= tolerance(sol):
                report.kkt_failures += 1
                report.note(f"{sol.backend} answer with KKT residual {sol.kkt_residual:.1e}")
        report.yields += yields
        position = [b for b in sol.boxes if b.kind is BoxKind.POSITION]
        if position and np.any(np.abs(sol.qdot - position[0].upper) <= tol) | np.any(
            np.abs(sol.qdot - position[0].lower) <= tol
        ):
            report.range_ticks += 1
        report.rescued += sol.backend != report.backend and sol.backend not in backends.OWN
        report.fallbacks += sol.status is Status.FALLBACK
        report.inaccurate += sol.status is Status.INACCURATE

    def row_tolerance(self, sol: Solution) -> float:
        """How far (relative) a row may be exceeded: ``tol`` for an exact backend's
        answer, an approximate one's stated tolerance (rows, unlike boxes, cannot be
        projected onto exactly)."""
        if sol.backend == RELAXATION:  # the relaxation's own least-violating point
            return self.tol
        stated = tolerance(sol)
        return self.tol if stated <= EXACT_TOLERANCE else stated


_TOLERANCE: dict[str, float] = {}
"""Each backend's stated tolerance, asked for once."""


def tolerance(sol: Solution) -> float:
    """The stated tolerance of the answer: its backend's, or the approximate one for an
    "inaccurate" answer (stopped early, or the chain's regularised last resort)."""
    if sol.status is Status.INACCURATE:
        return APPROXIMATE_TOLERANCE
    if sol.backend == backends.BOX_QP:
        return EXACT_TOLERANCE
    if sol.backend not in _TOLERANCE:
        _TOLERANCE[sol.backend] = backends.make(sol.backend).tolerance
    return _TOLERANCE[sol.backend]


def verify(report: Report, ctrl: Controller, sol: Solution, reference: Backend) -> None:
    """Solve the tick's problem again with a cold ``reference`` (the soak's daqp); the
    command's objective must be within its backend's tolerance (relative) of that
    optimum (independent of the chain's check)."""
    P = cast("Problem", ctrl.solver.problem).copy()  # the tick just solved it
    reference.reset()
    x = reference.solve(P, np.zeros(P.nv)).x
    if x is None:  # the reference itself failed (a cold start on a degenerate QP): counted
        report.counts["unverified"] = report.counts.get("unverified", 0) + 1
        return
    x = np.clip(x, P.lower, P.upper)
    f_opt = P.objective(x)
    gap = (P.objective(sol.qdot) - f_opt) / max(1.0, abs(f_opt))
    report.verified += 1
    report.worst_gap = max(report.worst_gap, gap)
    if not gap <= tolerance(sol):
        report.counts["gap_failures"] = report.counts.get("gap_failures", 0) + 1
        report.note(f"objective {gap:.1e} above a cold daqp's optimum")

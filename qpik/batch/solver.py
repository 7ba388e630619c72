r"""One model, N configurations in lockstep: every member's tick of :class:`~qpik.Solver`,
solved together.

Per tick: MuJoCo's kinematics and the frame's Jacobian for each member
(:mod:`qpik.batch.kinematics`, a plain loop of three MuJoCo calls), then for all members
at once the tasks' rows (:mod:`qpik.batch.rows`), the limits' box
(:mod:`qpik.batch.boxes`) and the damped least-squares minimiser from the stacked
normal equations,

.. math::

    (A_i^T A_i + \lambda^2 I)\,\dot q_i = A_i^T b_i \qquad \text{for every member } i

(NumPy's batched solve; for λ² ≤ 1e-10, where that system's condition number
σ_max²/λ² is not bounded near a singularity, the members' SVDs, as the closed form
does), and then the limits as ``Solver`` meets them: ``"clip"`` and
``"scale"`` (:func:`~qpik.limits.handling.clip` / :func:`~qpik.limits.handling.scale`
per member, vectorised), or ``"qp"``: the closed form where it is inside the box, and
for the members where it is not the box QP's answer — by the batched, KKT-certified
active set of :mod:`qpik.batch.box_qp`, else the same checked QP backend chain as
``Solver`` on that member's problem (the QP's optimum is unique: the answers agree).
Every member's answer equals a separate ``Solver.solve`` on it, of a Solver without the
curvature term (``curvature=0``: each call here is one tick of independent members, with
no previous tick's residual to carry), to :math:`\max(10^{-9}, 10^{-15}\kappa)` relative,
where :math:`\kappa = (\sigma_{max}^2 + \lambda^2)/(\sigma_{min}^2 + \lambda^2)` is the
condition number of the member's :math:`A^T A + \lambda^2 I` (the two compute the rows
apart, and rounding moves the answer by κ times it). One exception: a member whose box
QP a backend solved, with κ > 1e6 (a tiny λ at a singularity), is the same optimum to
the backend's tolerance — the objectives agree to 1e-8 — but its command may differ
along the directions the objective barely sees (at λ ≤ 1e-6 on a singularity, by up to
the speed limits). ``tests/batch/test_batch.py`` holds both.

Scope: frame tasks (pose or position-only) and posture tasks; ConfigurationLimit and
VelocityLimit; constant damping λ > 0; arms of hinges and slides. Anything else is
refused with the reason (use :class:`~qpik.Solver` per configuration).

On the compiled path (:attr:`BatchSolver.path`; :mod:`qpik.batch.compiled_lockstep`)
the members' ticks run one after the other in one compiled call, each the single
compiled tick's arithmetic (the smaller normal system, the certified box QP); the NumPy
code above is its reference, and runs a call where a member's box QP needs the backend
chain.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from .. import backends, compiled
from ..backends.base import ResultStatus
from ..backends.chain import BackendChain
from ..backends.closed_form import TINY_DAMPING
from ..configuration import has_scalar_joints
from ..damping import ConstantDamping
from ..exceptions import InvalidValueError, TargetNotSetError, UnknownNameError
from ..limits import VelocityLimit
from ..problem import Problem
from ..solution import Status
from ..solver import LIMIT_MODES
from ..tasks import FrameTask, PostureTask
from ..validation import (
    as_float_array,
    check_dt,
    check_model,
)
from . import boxes
from .box_qp import solve_box_batch
from .compiled_lockstep import CompiledLockstep
from .inputs import check_configurations, check_tasks
from .kinematics import FrameKinematics
from .members import dls_by_svd, scale_members, side_by_side
from .rows import frame_rows, pose_targets, posture_rows
from .solution import BatchSolution


class BatchSolver:
    """:class:`~qpik.Solver`'s tick for N configurations of one model (module docstring).

    Args:
        model: The model (hinges and slides only).
        tasks: FrameTasks and PostureTasks, targets set before solving.
        limits: ConfigurationLimits and VelocityLimits.
        damping: Constant λ > 0 (a float or a ConstantDamping).
        limit_mode: ``"qp"``, ``"clip"`` or ``"scale"``.
        backend: The QP backend's name (``"qp"`` mode), as for ``Solver``.

    Raises:
        InvalidValueError, UnknownNameError: what the batch path does not take, named.

    Attributes:
        path: ``"compiled"`` or ``"reference: <why>"`` (as :attr:`qpik.Solver.path`).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        tasks: Sequence[object],
        limits: Sequence[object] = (),
        damping: float | ConstantDamping = 1e-3,
        limit_mode: str = "qp",
        backend: str = "daqp",
    ):
        check_model(model, "BatchSolver")
        if not has_scalar_joints(model):
            raise InvalidValueError("batch solving needs an arm of hinges and slides only")
        if limit_mode not in LIMIT_MODES:
            raise UnknownNameError("limit_mode", limit_mode, LIMIT_MODES)
        self.model, self.limit_mode = model, limit_mode
        self.tasks = check_tasks(tasks)
        self._frame_tasks = [t for t in self.tasks if isinstance(t, FrameTask)]
        self.limits = boxes.check_limits(limits)
        lam = damping.lam if isinstance(damping, ConstantDamping) else damping
        if isinstance(lam, bool) or not isinstance(lam, int | float) or not 0.0 < lam < np.inf:
            raise InvalidValueError(f"batch damping must be a constant λ > 0, got {damping!r}")
        self.damping = float(lam)
        self._kinematics = {
            t.frame_name: FrameKinematics(model, t.frame_name, t.frame_type)
            for t in self.tasks
            if isinstance(t, FrameTask)
        }
        self._chain = BackendChain(backends.make(backend), backend)
        speed = [lim.limits for lim in self.limits if isinstance(lim, VelocityLimit)]
        self._speed_limits = np.min(speed, axis=0) if speed else None
        self._compiled: CompiledLockstep | None = None
        self._targets_set: list | None = None  # the task list whose every target is set
        self.path = self._choose_path()

    def _choose_path(self) -> str:
        """``"compiled"`` when the compiled lockstep carries this solver's parts (exactly
        frame and posture tasks, speed and range limits, λ² above the normal system's
        threshold), else ``"reference: <why>"``: the batched NumPy code."""
        why = compiled.disabled_reason()
        if why is None and not all(type(t) in (FrameTask, PostureTask) for t in self.tasks):
            why = "a task of a type derived from the lockstep ones"
        if why is None and not all(type(x) in boxes.SUPPORTED for x in self.limits):
            why = "a limit of a type derived from the lockstep ones"
        if why is None and not self.damping**2 > TINY_DAMPING:
            why = f"damping λ² = {self.damping**2:g} ≤ {TINY_DAMPING:g} (the members' SVDs)"
        if why is not None:
            return f"reference: {why}"
        self._compiled = CompiledLockstep(self)
        return "compiled"

    def solve(self, Q: np.ndarray, dt: float, targets: object = None) -> BatchSolution:
        """The tick's commands at the configurations ``Q`` (N × nq, rad) for a period
        ``dt`` (s). ``targets``: per-member target poses (N × 4 × 4, m) of the frame
        task (or ``{task: poses}`` with several), else every member uses the task's own
        target; feedforward, gain and costs are the task's."""
        if type(dt) is not float or not 0.0 < dt < math.inf:
            dt = check_dt(dt)
        # Without per-member targets the compiled kernel checks that Q is finite first.
        Q = check_configurations(Q, self.model, targets is not None or self._compiled is None)
        member_targets = {} if targets is None else self._targets(targets, len(Q))
        if self._compiled is not None:
            done = self._compiled_solve(Q, dt, member_targets)
            if done is not None:
                return done
        member_targets = {k: pose_targets(T) for k, T in member_targets.items()}
        A, b = self._rows(Q, member_targets)
        nv = self.model.nv
        H = np.matmul(A.transpose(0, 2, 1), A)
        H[:, np.arange(nv), np.arange(nv)] += self.damping**2
        g = np.einsum("nki,nk->ni", A, b)
        if self.damping**2 > TINY_DAMPING:
            x = np.linalg.solve(H, g[:, :, None])[:, :, 0]
        else:  # the normal system's κ is σ_max²/λ² near a singularity: as Solver, the SVD
            x = dls_by_svd(A, b, self.damping**2)
        lower, upper = boxes.box(self.limits, Q, dt, nv)
        qdot, status, qp = self._meet_box(x, lower, upper, A, b, (H, g))
        rows = [r for r, t in zip(self._last_rows, self.tasks) if isinstance(t, FrameTask)]
        frames = side_by_side(rows, len(Q), nv)
        return BatchSolution(qdot, status, lower, upper, qp, frames, self._speed_limits)

    def _compiled_solve(self, Q: np.ndarray, dt: float, targets: dict) -> BatchSolution | None:
        """The tick by the compiled lockstep (:mod:`qpik.batch.compiled_lockstep`); None
        when a member's box QP needs the backend chain (then the NumPy code runs)."""
        lockstep: CompiledLockstep = self._compiled  # type: ignore[assignment]
        if not lockstep.current():
            lockstep = self._compiled = CompiledLockstep(self)
        member_targets = lockstep.targets(targets, len(Q))  # the poses first, as the reference
        self._check_targets(targets, Q)
        out, chain = lockstep.solve(Q, dt, member_targets)
        if chain < 0:  # a configuration is not finite: raised naming it, as the reference
            check_configurations(Q, self.model)
        if chain:
            return None
        shape = (len(Q), self.model.nv, lockstep.monitored_rows)
        return BatchSolution.packed(out, shape, _STATUS_ARRAY, self._speed_limits)

    def _check_targets(self, targets: dict, Q: np.ndarray | None = None) -> None:
        """Raises TargetNotSetError for a task with no target and no per-member ones —
        after the error of a ``Q`` not yet checked finite, if given (the reference's order).
        A task's target, once set, stays set: once every task has one, nothing is read."""
        if self._targets_set is self.tasks:
            return
        every = True
        for t in self.tasks:
            if not t.has_target:
                every = False
                if id(t) not in targets:
                    if Q is not None:
                        check_configurations(Q, self.model)
                    raise TargetNotSetError(
                        f"{t!r} has no target: call its set_target(...) (or, for a frame "
                        "task, pass per-member targets to solve)"
                    )
        if every:
            self._targets_set = self.tasks

    def _targets(self, targets: object, n: int) -> dict:
        """``{id(frame task): poses (N × 4 × 4)}`` of the per-member targets, their
        shapes checked (the poses themselves by :func:`~qpik.batch.rows.pose_targets`, or
        on the compiled path as it checks them)."""
        frames = self._frame_tasks
        T = targets  # the common call first: one frame task's poses, as the kernel takes them
        if (
            type(T) is np.ndarray
            and len(frames) == 1
            and T.shape == (n, 4, 4)
            and T.dtype == np.float64
            and T.flags.carray
        ):
            return {id(frames[0]): T}
        if not isinstance(targets, dict):
            if len(frames) != 1:
                raise InvalidValueError(
                    "with several frame tasks, give targets as {task: poses (N x 4 x 4)}"
                )
            targets = {frames[0]: targets}
        out = {}
        for task, T in targets.items():
            if not any(task is f for f in frames):
                raise InvalidValueError(f"targets for {task!r}, not a frame task of this solver")
            T = as_float_array(T, "targets", f"{n} x 4 x 4 poses (m)", copy=False)
            if T.shape != (n, 4, 4):
                raise InvalidValueError(
                    f"targets of {task.frame_name!r} must be {n} x 4 x 4 poses, got {T.shape}"
                )
            out[id(task)] = T if T.flags.carray else np.array(T, order="C")  # numba's type
        return out

    def _rows(self, Q: np.ndarray, targets: dict) -> tuple[np.ndarray, np.ndarray]:
        """The stacked rows of every task (N × m × nv, N × m).

        Raises:
            TargetNotSetError: a task has no target (and no per-member targets).
        """
        self._check_targets(targets)
        kin = {name: k.compute(Q) for name, k in self._kinematics.items()}
        parts = [
            frame_rows(t, *kin[t.frame_name], targets.get(id(t)))
            if isinstance(t, FrameTask)
            else posture_rows(t, Q)
            for t in self.tasks
        ]
        self._last_rows = [p[0] for p in parts]
        if len(parts) == 1:  # one task: its rows are the problem's (no copy)
            return parts[0]
        return np.concatenate(self._last_rows, axis=1), np.concatenate(
            [p[1] for p in parts], axis=1
        )

    def _meet_box(self, x, lower, upper, A, b, normal) -> tuple[np.ndarray, ...]:
        """The closed forms ``x`` made to meet each member's box by the limit mode
        (``normal``: the members' ``(H, g)``, for the batched active set)."""
        inside = np.all((lower <= x) & (x <= upper), axis=1)
        status = np.full(len(x), Status.OPTIMAL, dtype=object)
        qp = np.zeros(len(x), dtype=bool)
        if self.limit_mode != "qp":
            clip = self.limit_mode == "clip"
            y = np.minimum(np.maximum(x, lower), upper) if clip else scale_members(x, lower, upper)
            status[np.any(y != x, axis=1)] = Status.CLIPPED if clip else Status.SCALED
            return y, status, qp
        y, out = x.copy(), np.flatnonzero(~inside)
        qp[out] = True
        H, g = normal
        z, solved = solve_box_batch(H[out], g[out], lower[out], upper[out], x[out])
        y[out[solved]] = z[solved]
        for i in out[~solved]:
            y[i], status[i] = self._qp(A[i], b[i], lower[i], upper[i], x[i])
        return y, status, qp

    def _qp(self, A, b, lower, upper, x) -> tuple[np.ndarray, Status]:
        """One member's box QP through the checked backend chain (as ``Solver``)."""
        P = Problem(*A.shape)
        P.A[:], P.b[:], P.lower[:], P.upper[:] = A, b, lower, upper
        P.diag[:], P.damping = self.damping**2, self.damping
        self._chain.reset()  # members are independent: no warm start across them
        answer = self._chain.solve(P, np.zeros(len(x)))  # Solver's start: no previous
        if answer.x is None:
            return np.minimum(np.maximum(0.0, lower), upper), Status.FALLBACK
        if answer.status is ResultStatus.INACCURATE:
            return answer.x, Status.INACCURATE
        return answer.x, Status.OPTIMAL


NEEDS_CHAIN = 3
"""The compiled lockstep's code of a member whose box QP needs the backend chain."""
_STATUS = (Status.OPTIMAL, Status.CLIPPED, Status.SCALED)
_STATUS_ARRAY = np.array(_STATUS, dtype=object)  # indexed by the kernel's codes
"""The statuses of its other codes (:mod:`qpik.compiled.lockstep`), by code."""

r"""Batch IK for many targets at once: :func:`qpik.solve_ik`'s iteration, vectorised.

Every target's search is :func:`qpik.solve_ik`'s (:mod:`qpik.ik.search`), with the same
:class:`~qpik.ik.IKTuning`: the FrameTask's rows with gain 1, Levenberg–Marquardt
damping :math:`\lambda^2 = c\|We\|^2 + \lambda_0^2`, the ConfigurationLimit's box at
the tuning's range gain (every iterate inside the ranges:
the step clipped into it on a member's first attempts, the box QP's exact step after),
wrapping hinges kept within π of their centre, the same stall rule, restarts from the
middle of the ranges first, the same termination bound. The members iterate in
lockstep — kinematics per member (:mod:`qpik.batch.kinematics`), the rows and the
damped step for all of them at once, the exact step's box QP only for the members
whose step leaves the box (:mod:`qpik.batch.box_qp`'s batched active set, else the
checked DAQP chain member by member) — and a member
leaves the batch when it converges or runs out of attempts. A member's restarts are
drawn from its keyed stream (:func:`qpik.sampling.keyed_uniform`, keyed by
``(seed, index)``): a member's search depends on its own target, start and index only
(not on the other members), and the same arguments give the same answers.

Not offered here: collision checks (use :func:`qpik.solve_ik` with
``check_collisions=True`` on the results that need it) and the ``candidates`` choice.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from .. import backends, compiled
from ..backends.chain import BackendChain
from ..batch.box_qp import solve_box_batch
from ..batch.kinematics import FrameKinematics
from ..batch.rows import frame_rows, pose_targets
from ..configuration import home_qpos
from ..exceptions import InvalidValueError
from ..limits import handling
from ..problem import Problem
from ..sampling import keyed_uniform, stream_keys
from ..tasks import FrameTask
from ..validation import as_float_array, check_members_finite, check_model, check_scalar
from .arguments import check_frame_name, count
from .compiled_batch import CompiledBatch
from .joints import has_scalar_joints, ranges
from .search import workspace
from .tuning import IKTuning, check_tuning


@dataclass
class BatchIKResult:
    """:class:`~qpik.IKResult`'s fields, one entry per target.

    Attributes:
        success: (N,) both errors within the tolerances.
        q: (N × nq) the solutions, or the closest configurations found; inside the
            ranges.
        position_error: (N,) m. orientation_error: (N,) rad (0 for position targets).
        iterations: (N,) over all attempts. restarts: (N,) attempts after the first.
    """

    success: np.ndarray
    q: np.ndarray
    position_error: np.ndarray
    orientation_error: np.ndarray
    iterations: np.ndarray
    restarts: np.ndarray


def solve_ik_batch(
    model: mujoco.MjModel,
    frame_name: str,
    targets: object,
    frame_type: str = "site",
    *,
    q0: np.ndarray | None = None,
    position_tolerance: float = 1e-4,
    orientation_tolerance: float = 1e-3,
    max_iterations: int = 100,
    restarts: int = 50,
    seed: int = 0,
    tuning: IKTuning | None = None,
) -> BatchIKResult:
    """Configurations putting the frame at each of ``targets`` (module docstring).

    Args:
        model: The model (hinges and slides).
        frame_name, frame_type: The frame.
        targets: N poses (N × 4 × 4, m) or N positions (N × 3, m; position only).
        q0: Start (``nq``, for all, or N × nq), clipped into the ranges; default the
            ``home`` keyframe (else ``qpos0``).
        position_tolerance: As for :func:`qpik.solve_ik`; so are ``orientation_tolerance``,
            ``max_iterations``, ``restarts`` and ``tuning``.
        seed: The key of the members' restart streams with their indices (an integer
            ≥ 0, taken modulo 2⁶⁴).

    Raises:
        InvalidValueError, InvalidFrameError: bad input, named (never for a target
            out of reach: that member ends with ``success=False``).
    """
    check_frame_name(frame_name, "solve_ik_batch")
    check_model(model, "solve_ik_batch")
    if not has_scalar_joints(model):
        raise InvalidValueError("batch IK needs an arm of hinges and slides only")
    tol = (
        check_scalar(position_tolerance, "position_tolerance", strict=True),
        check_scalar(orientation_tolerance, "orientation_tolerance", strict=True),
    )
    budget = (count(max_iterations, "max_iterations", 1), count(restarts, "restarts", 0))
    tuning = check_tuning(tuning)
    (p_d, R_d), position_only = _targets(targets)
    search = _BatchSearch(model, frame_name, frame_type, position_only, tol, budget, tuning)
    starts, seed = _starts(model, q0, len(p_d)), count(seed, "seed", 0)
    if compiled.enabled():  # the members' attempts in compiled code (qpik.ik.compiled_batch)
        done = CompiledBatch(search).run(starts, p_d, R_d, seed)
        if done is not None:
            return BatchIKResult(*done)
    return search.run(starts, p_d, R_d, seed)


def _targets(targets: object) -> tuple[tuple[np.ndarray, np.ndarray], bool]:
    T = as_float_array(targets, "targets", "N x 4 x 4 poses or N x 3 positions (m)", copy=False)
    if T.ndim == 2 and T.shape[1] == 3 and len(T):
        check_members_finite(T, "targets", "m")
        return (np.ascontiguousarray(T), np.tile(np.eye(3), (len(T), 1, 1))), True
    if T.ndim == 3 and T.shape[1:] == (4, 4) and len(T):
        return pose_targets(T), False
    raise InvalidValueError(
        f"targets must be N x 4 x 4 poses or N x 3 positions (m), got shape {T.shape}"
    )


def _starts(model: mujoco.MjModel, q0: object, n: int) -> np.ndarray:
    lo, hi = ranges(model)
    if q0 is None:
        q0 = home_qpos(model)
    what = f"{model.nq} or {n} x {model.nq} finite numbers (rad)"
    Q = as_float_array(q0, "q0", what, copy=False)
    if Q.shape == (model.nq,):
        Q = np.tile(Q, (n, 1))
    if Q.shape != (n, model.nq):
        raise InvalidValueError(f"q0 must be {what}, got shape {Q.shape}")
    check_members_finite(Q, "q0", "rad")
    return np.minimum(np.maximum(Q, lo), hi)


class _BatchSearch:
    """The members' state and one lockstep iteration (module docstring)."""

    kinematics: FrameKinematics

    def __init__(self, model, frame_name, frame_type, position_only, tol, budget, tuning):
        self.model, self.tuning = model, tuning
        self.kinematics = FrameKinematics(model, frame_name, frame_type)
        self.task = FrameTask(
            frame_name, frame_type, orientation_cost=0.0 if position_only else 1.0, gain=1.0
        )
        self.task.set_target(np.eye(4))  # the members' own targets are passed per call
        self.position_only = position_only
        self.tol_p, self.tol_r = tol
        self.max_iterations, self.restarts = budget
        ws = workspace(model)  # this thread's (solve_ik's): made once per model
        self.lo, self.hi = ws.ranges
        self.wrap, self.sampler = ws.wrap, ws.sampler
        self.held = ws.held(frame_name, frame_type)  # restarts keep them
        self.scratch = ws.cfg.data  # a data for the compiled members of this thread
        self.chain = BackendChain(backends.make("daqp"), "daqp")

    def run(self, Q, p_d, R_d, seed) -> BatchIKResult:
        n = len(Q)
        self.start = Q
        self.Q, self.p_d, self.R_d, self.seed = Q.copy(), p_d, R_d, seed
        self.wrap.central_rows(self.Q)
        self.history = np.full((n, self.tuning.stall_window + 1), np.inf)
        self.step_no = np.zeros(n, dtype=int)  # iterations of the current attempt
        self.attempt = np.zeros(n, dtype=int)
        self.iterations = np.zeros(n, dtype=int)
        self.best = (np.full(n, np.inf), self.Q.copy(), np.full(n, np.inf), np.zeros(n))
        self.done = np.zeros(n, dtype=bool)
        self.success = np.zeros(n, dtype=bool)
        self.streams = stream_keys(seed, np.arange(n))
        active = np.arange(n)
        while len(active):
            active = self._iterate(active)
        _, q, ep, er = self.best
        # The wrapping joints at the angle nearest the start's (as solve_ik does).
        q = self.wrap.nearest_rows(q, self.start)
        return BatchIKResult(self.success, q, ep, er, self.iterations, self.attempt)

    def _iterate(self, act: np.ndarray) -> np.ndarray:
        """One iteration of the members ``act``; returns those still searching."""
        A, b = frame_rows(
            self.task, *self.kinematics.compute(self.Q[act]), (self.p_d[act], self.R_d[act])
        )
        ep = np.linalg.norm(b[:, :3], axis=1)
        er = np.zeros(len(act)) if self.position_only else np.linalg.norm(b[:, 3:], axis=1)
        ew = np.hypot(ep, er)
        self._keep_best(act, ew, ep, er)
        converged = (ep <= self.tol_p) & (er <= self.tol_r)
        self.success[act[converged]] = True
        hist = self.history[act]
        hist[:, :-1], hist[:, -1] = hist[:, 1:], ew
        self.history[act] = hist
        stalled = (self.step_no[act] >= self.tuning.stall_window) & (
            ew > (1.0 - self.tuning.stall_decrease) * hist[:, 0]
        )
        ended = ~converged & (stalled | (self.step_no[act] >= self.max_iterations))
        self._restart_or_stop(act[ended])
        stepping = ~converged & ~ended
        self._step(act[stepping], A[stepping], b[stepping], ew[stepping])
        return act[stepping | (ended & ~self.done[act])]

    def _keep_best(self, act, ew, ep, er) -> None:
        """Each member's least-error iterate (over its attempts: the closest found,
        within the tolerances first — as :func:`qpik.solve_ik` reports a failure)."""
        best_ew, best_q, best_ep, best_er = self.best
        ratio = np.maximum(ep / self.tol_p, er / self.tol_r)
        old = np.maximum(best_ep[act] / self.tol_p, best_er[act] / self.tol_r)
        better = ratio < old
        idx = act[better]
        best_ew[idx], best_q[idx] = ew[better], self.Q[idx]
        best_ep[idx], best_er[idx] = ep[better], er[better]

    def _restart_or_stop(self, ended: np.ndarray) -> None:
        """The members ``ended`` stop when out of attempts, else restart: each from a
        random configuration drawn from its keyed stream, restart ``a`` taking the
        stream's draws ``(a − 1)·n … a·n − 1`` (``n`` joints)."""
        left = self.attempt[ended] < self.restarts
        self.done[ended[~left]] = True
        again = ended[left]
        if not len(again):
            return
        self.attempt[again] += 1
        attempt, n = self.attempt[again], len(self.sampler.intervals()[0])  # the joints
        U = keyed_uniform(self.streams[again], (attempt - 1) * n, n)
        first, growth = self.tuning.restart_spread
        Q = self.sampler.place(U, np.minimum(1.0, first + (attempt - 1) * growth))
        Q[:, self.held] = self.start[again][:, self.held]
        self.wrap.central_rows(Q)
        self.Q[again] = Q
        self.history[again] = np.inf
        self.step_no[again] = 0

    def _step(self, idx: np.ndarray, A: np.ndarray, b: np.ndarray, ew: np.ndarray) -> None:
        """The damped Gauss–Newton step of the members ``idx``, kept in the box as
        ``solve_ik`` keeps it: clipped on a member's first ``clipped_attempts``
        attempts, the box QP's exact step after."""
        if not len(idx):
            return
        nv = self.model.nv
        t = self.tuning
        lam2 = t.lm_weight * ew * ew + t.base_damping**2
        H = np.matmul(A.transpose(0, 2, 1), A)
        H[:, np.arange(nv), np.arange(nv)] += lam2[:, None]
        g = np.einsum("nki,nk->ni", A, b)
        x = np.linalg.solve(H, g[:, :, None])[:, :, 0]
        Q = self.Q[idx]
        lower, upper = t.range_gain * (self.lo - Q), t.range_gain * (self.hi - Q)
        outside = ~np.all((lower <= x) & (x <= upper), axis=1)
        exact = np.flatnonzero(outside & (self.attempt[idx] >= t.clipped_attempts))
        if len(exact):
            y, solved = solve_box_batch(H[exact], g[exact], lower[exact], upper[exact], x[exact])
            x[exact] = y
            for k in exact[~solved]:
                x[k] = self._box_qp(A[k], b[k], lam2[k], lower[k], upper[k], x[k])
        x = np.minimum(np.maximum(x, lower), upper)  # the clip; the QP's answers are inside
        Q = np.minimum(np.maximum(Q + x, self.lo), self.hi)
        self.wrap.central_rows(Q)
        self.Q[idx] = Q
        self.step_no[idx] += 1
        self.iterations[idx] += 1

    def _box_qp(self, A, b, lam2, lower, upper, x) -> np.ndarray:
        """One member's box QP that the batched active set left: the checked DAQP
        chain (clipped should it fail)."""
        P = Problem(*A.shape)
        P.A[:], P.b[:], P.lower[:], P.upper[:] = A, b, lower, upper
        P.diag[:], P.damping = lam2, float(np.sqrt(lam2))
        self.chain.reset()
        y = self.chain.solve(P, x).x
        return handling.clip(x, lower, upper) if y is None else y

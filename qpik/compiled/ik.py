"""One attempt of the whole-configuration search in compiled code: the loop of
:meth:`qpik.ik.attempt.Search.attempt` over the steps of
:class:`qpik.ik.iteration.FastIteration` — the frame task's rows at gain 1, the errors,
the stall rule, the error-adaptive damping, the closed form clipped into the range box
or (the exact step) the box QP's answer, ``q + Δq`` kept in the ranges with the wrapping
hinges in their windows, and MuJoCo's kinematics — in one call, the same arithmetic in
the same order. An exact step whose box QP the compiled active set does not certify
hands the attempt back to the reference (it is run again there, from its start).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..backends.base import EXACT_TOLERANCE
from . import cache as _cache  # noqa: F401 - numba's cache stamped by every source
from . import rows, solve
from .mujoco_c import Fn, call_pp
from .pointers import int64_view, shaped, view

CONVERGED, FAILED, NEEDS_REFERENCE = range(3)
"""The attempt's outcomes: both errors within their tolerances (``q`` the iterate), the
iterations ran out or the error stalled (``best`` the iterate of least weighted error),
or the reference must run it."""

# The attempt's floats and ints (``scalars``, ``ints``) by index.
S_TOL_P, S_TOL_R, S_LM_WEIGHT, S_BASE, S_KEEP, S_GAIN = range(6)
I_MAX, I_WINDOW, I_EXACT, I_POSITION_ONLY, I_UNIT, I_A, I_B = range(7)
TWO_PI = 2.0 * math.pi
COUNT_CAP = 2**62
"""Counts (iterations, attempts) above it are held as it in the int64 tables: a search
that long never ends, so the answers are the same."""


def capped(count: int) -> int:
    """``count`` as the tables hold it (:data:`COUNT_CAP`)."""
    return min(int(count), COUNT_CAP)


@njit(cache=True)
def ieee_remainder(x: float, y: float) -> float:
    """``math.remainder(x, y)`` for ``y > 0``: ``x − n y`` with ``n`` the integer nearest
    ``x / y`` (ties to even), exact: ``fmod`` is exact, and the one correction subtracts
    ``y`` from a remainder within a factor 2 of it."""
    r = np.fmod(x, y)
    half = 0.5 * y
    if abs(r) > half or (abs(r) == half and round((x - r) / y) % 2 != 0):
        r -= math.copysign(y, r)
    return r


@njit(cache=True)
def _central(qpos: np.ndarray, idx: np.ndarray, centre: np.ndarray) -> None:
    """:meth:`qpik.ik.joints.Wrap.central` in place."""
    for k in range(idx.shape[0]):
        c = centre[k]
        w = qpos[idx[k]] - c
        w += math.pi
        w = np.remainder(w, TWO_PI)
        w += c - math.pi
        qpos[idx[k]] = w


@njit(cache=True)
def _errors(b: np.ndarray, weights: np.ndarray, unit: bool, position_only: bool):  # type: ignore[no-untyped-def]
    """:meth:`qpik.ik.attempt.Search.errors`: (position m, orientation rad, weighted)."""
    if unit:
        p2 = b[0] * b[0] + b[1] * b[1] + b[2] * b[2]
        r2 = 0.0 if position_only else b[3] * b[3] + b[4] * b[4] + b[5] * b[5]
        return math.sqrt(p2), math.sqrt(r2), math.sqrt(p2 + r2)
    sp, sr, sw = 0.0, 0.0, 0.0
    for i in range(b.shape[0]):
        u = b[i] / weights[i]
        if i < 3:
            sp += u * u
        else:
            sr += u * u
        sw += b[i] * b[i]
    return math.sqrt(sp), 0.0 if position_only else math.sqrt(sr), math.sqrt(sw)


@njit(cache=True)
def attempt(
    fns: np.ndarray, model: int, data: int, record: np.ndarray, qpos: np.ndarray,
    start: np.ndarray, scalars: np.ndarray, ints: np.ndarray, bounds: np.ndarray,
    wrap_idx: np.ndarray, wrap_centre: np.ndarray, weights: np.ndarray, history: np.ndarray,
    best: np.ndarray, scratch: np.ndarray, work: np.ndarray, out: np.ndarray,
) -> int:  # fmt: skip
    """One attempt from ``start`` on ``data`` (whose ``qpos`` the array is). ``bounds``
    rows: q_min, q_max, g·q_min, g·q_max; ``scratch`` rows: x, the clipped step, the
    box's lower and upper bound, D; ``out`` gets (position error, orientation error,
    steps taken). Returns :data:`CONVERGED`, :data:`FAILED` or :data:`NEEDS_REFERENCE`."""
    nv, dim = qpos.shape[0], weights.shape[0]
    tol_p, tol_r, keep, g = scalars[S_TOL_P], scalars[S_TOL_R], scalars[S_KEEP], scalars[S_GAIN]
    c, base = scalars[S_LM_WEIGHT], scalars[S_BASE]
    max_iterations, window = ints[I_MAX], ints[I_WINDOW]
    exact, position_only, unit = ints[I_EXACT] != 0, ints[I_POSITION_ONLY] != 0, ints[I_UNIT] != 0
    A_at, b_at = ints[I_A], ints[I_B]
    A, b = shaped(A_at, (dim, nv)), view(b_at, dim)
    lo, hi, glo, ghi = bounds[0], bounds[1], bounds[2], bounds[3]
    x, xs, lower, upper, diag = scratch[0], scratch[1], scratch[2], scratch[3], scratch[4]
    for i in range(nv):  # the restart: q, the wrapping joints in their windows, FK
        qpos[i] = start[i]
    _central(qpos, wrap_idx, wrap_centre)
    call_pp(fns[Fn.kinematics], model, data)
    call_pp(fns[Fn.com_pos], model, data)
    best_ew, best_ep, best_er = math.inf, 0.0, 0.0
    best[:] = start
    for step in range(max_iterations + 1):  # ``step`` steps taken so far
        rows.frame_rows(fns, record, 1.0, False, model, data, nv, A_at, b_at)
        ep, er, ew = _errors(b, weights, unit, position_only)
        if ep <= tol_p and er <= tol_r:
            out[0], out[1], out[2] = ep, er, step
            return CONVERGED
        if ew < best_ew:
            best_ew, best_ep, best_er = ew, ep, er
            best[:] = qpos
        history[step] = ew
        stalled = step + 1 > window and ew > keep * history[step - window]
        if step == max_iterations or stalled:
            out[0], out[1], out[2] = best_ep, best_er, step
            return FAILED
        lam = math.sqrt(c * ew * ew + base * base)
        lam2 = lam * lam
        if not solve.closed_form(A, b, diag, True, lam2, x, work):
            return NEEDS_REFERENCE
        changed = False
        for i in range(nv):
            v = qpos[i]
            xs[i] = min(max(x[i], glo[i] - g * v), ghi[i] - g * v)
            changed = changed or xs[i] != x[i]
        if exact and changed:  # the closed form left the box: the box QP's step
            for i in range(nv):
                gq = qpos[i] * g
                lower[i], upper[i], diag[i] = glo[i] - gq, ghi[i] - gq, lam2
            if solve.box_qp(A, b, diag, lower, upper, x, xs, work) == 0:
                return NEEDS_REFERENCE
            if not solve.kkt_residual(A, b, diag, lower, upper, xs, work) <= EXACT_TOLERANCE:
                return NEEDS_REFERENCE
        for i in range(nv):  # q + Δq inside the ranges, the wrapping hinges in windows
            qpos[i] = min(max(qpos[i] + xs[i], lo[i]), hi[i])
        for k in range(wrap_idx.shape[0]):
            i, cw = wrap_idx[k], wrap_centre[k]
            if not (cw - math.pi <= qpos[i] < cw + math.pi):
                qpos[i] = cw + ieee_remainder(qpos[i] - cw, TWO_PI)
        call_pp(fns[Fn.kinematics], model, data)
        call_pp(fns[Fn.com_pos], model, data)
    return FAILED  # not reached: the loop returns on its last step


ATTEMPT_HEAD = (
    "fns", "n_fns", "model", "data", "record", "qpos", "nv", "scalars", "ints", "bounds",
    "wrap_idx", "wrap_centre", "n_wrap", "weights", "dim", "history", "n_history", "best",
    "scratch", "work", "n_work", "out",
)  # fmt: skip
"""The table of :func:`attempt_at` (int64): the addresses of :func:`attempt`'s arrays,
which live as long as the compiled attempt that made them, and their sizes — one
argument instead of sixteen (each unboxed at every call)."""
AH = rows.offsets("AttemptHead", ATTEMPT_HEAD)
"""The attempt table's slots by name."""


@njit(cache=True)
def attempt_at(head: np.ndarray, start: np.ndarray) -> int:
    """:func:`attempt` on the arrays of the table ``head`` (:data:`ATTEMPT_HEAD`)."""
    nv, dim, n_wrap = head[AH.nv], head[AH.dim], head[AH.n_wrap]
    return attempt(
        int64_view(head[AH.fns], head[AH.n_fns]), head[AH.model], head[AH.data],
        int64_view(head[AH.record], rows.FRAME_WIDTH), view(head[AH.qpos], nv), start,
        view(head[AH.scalars], 6), int64_view(head[AH.ints], 7),
        shaped(head[AH.bounds], (4, nv)), int64_view(head[AH.wrap_idx], n_wrap),
        view(head[AH.wrap_centre], n_wrap), view(head[AH.weights], dim),
        view(head[AH.history], head[AH.n_history]), view(head[AH.best], nv),
        shaped(head[AH.scratch], (5, nv)), view(head[AH.work], head[AH.n_work]),
        view(head[AH.out], 3),
    )  # fmt: skip


# The batched search's member attempt: its floats and ints beyond the attempt's.
S_BASE2, S_BEST_EW, S_BEST_EP, S_BEST_ER = 6, 7, 8, 9
I_ATTEMPT, I_CLIPPED = 7, 8


@njit(cache=True)
def central_rows(qpos: np.ndarray, idx: np.ndarray, centre: np.ndarray) -> None:
    """:meth:`qpik.ik.joints.Wrap.central_rows` on one configuration, in place."""
    for k in range(idx.shape[0]):
        c = centre[k]
        qpos[idx[k]] = c + np.remainder(qpos[idx[k]] - c + math.pi, TWO_PI) - math.pi


@njit(cache=True, nogil=True)
def _normal_step(
    A: np.ndarray, b: np.ndarray, lam2: float, diag: np.ndarray, work: np.ndarray, x: np.ndarray
) -> bool:
    """``x = (AᵀA + λ² I)⁻¹ Aᵀ b`` by the normal equations' Cholesky factor (as the
    batch's solve), ``diag`` set to λ²; False when the factorisation fails."""
    nv, dim = A.shape[1], A.shape[0]
    for i in range(nv):
        diag[i] = lam2
    H = shaped(work.ctypes.data, (nv, nv))
    solve.normal_matrix(A, diag, H)
    for j in range(nv):
        s = 0.0
        for r in range(dim):
            s += A[r, j] * b[r]
        x[j] = s
    return solve.cholesky_solve(H, x)


@njit(cache=True, nogil=True)
def member_attempt(
    fns: np.ndarray, model: int, data: int, record: np.ndarray, qpos: np.ndarray,
    start: np.ndarray, scalars: np.ndarray, ints: np.ndarray, bounds: np.ndarray,
    wrap_idx: np.ndarray, wrap_centre: np.ndarray, history: np.ndarray, best: np.ndarray,
    scratch: np.ndarray, work: np.ndarray, out: np.ndarray,
) -> int:  # fmt: skip
    """One attempt of one member of :func:`qpik.solve_ik_batch`'s search
    (:mod:`qpik.ik.batch`, its arithmetic member by member): from ``start``, wrapped as
    the batch wraps; the best iterate over the member's attempts, by the ratio of its
    errors to the tolerances, kept in ``best`` and ``scalars[S_BEST_*]`` across calls;
    ``out`` gets the steps taken. ``bounds`` rows: q_min, q_max. Returns
    :data:`CONVERGED`, :data:`FAILED` (the attempt ended) or :data:`NEEDS_REFERENCE`."""
    nv, dim = qpos.shape[0], ints[I_UNIT]  # (the batch reads no weights: gain 1, unit)
    tol_p, tol_r, keep, g = scalars[S_TOL_P], scalars[S_TOL_R], scalars[S_KEEP], scalars[S_GAIN]
    c, base2 = scalars[S_LM_WEIGHT], scalars[S_BASE2]
    max_iterations, window = ints[I_MAX], ints[I_WINDOW]
    position_only = ints[I_POSITION_ONLY] != 0
    exact = ints[I_ATTEMPT] >= ints[I_CLIPPED]
    A_at, b_at = ints[I_A], ints[I_B]
    A, b = shaped(A_at, (dim, nv)), view(b_at, dim)
    lo, hi = bounds[0], bounds[1]
    x, y, lower, upper, diag = scratch[0], scratch[1], scratch[2], scratch[3], scratch[4]
    for i in range(nv):
        qpos[i] = start[i]
    central_rows(qpos, wrap_idx, wrap_centre)
    history[:] = math.inf
    step = 0
    while True:
        call_pp(fns[Fn.kinematics], model, data)
        call_pp(fns[Fn.com_pos], model, data)
        rows.frame_rows(fns, record, 1.0, False, model, data, nv, A_at, b_at)
        ep = math.sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2])
        er = 0.0 if position_only else math.sqrt(b[3] * b[3] + b[4] * b[4] + b[5] * b[5])
        ew = np.hypot(ep, er)
        ratio = max(ep / tol_p, er / tol_r)
        old = max(scalars[S_BEST_EP] / tol_p, scalars[S_BEST_ER] / tol_r)
        if ratio < old:
            scalars[S_BEST_EW], scalars[S_BEST_EP], scalars[S_BEST_ER] = ew, ep, er
            best[:] = qpos
        out[2] = step
        if ep <= tol_p and er <= tol_r:
            return CONVERGED
        w = history.shape[0]
        for k in range(w - 1):
            history[k] = history[k + 1]
        history[w - 1] = ew
        if (step >= window and ew > keep * history[0]) or step >= max_iterations:
            return FAILED
        if not _normal_step(A, b, c * ew * ew + base2, diag, work[: nv * nv], x):
            return NEEDS_REFERENCE
        outside = False
        for i in range(nv):
            lower[i], upper[i] = g * (lo[i] - qpos[i]), g * (hi[i] - qpos[i])
            outside = outside or not (lower[i] <= x[i] <= upper[i])
        if outside and exact:  # the box QP's step
            if solve.box_qp(A, b, diag, lower, upper, x, y, work[nv * nv :]) == 0:
                return NEEDS_REFERENCE
            if not solve.kkt_residual(A, b, diag, lower, upper, y, work) <= EXACT_TOLERANCE:
                return NEEDS_REFERENCE
            x[:] = y
        for i in range(nv):
            d = min(max(x[i], lower[i]), upper[i])
            qpos[i] = min(max(qpos[i] + d, lo[i]), hi[i])
        central_rows(qpos, wrap_idx, wrap_centre)
        step += 1

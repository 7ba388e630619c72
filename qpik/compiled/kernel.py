"""The compiled tick's kernel: one call writes the tick's rows, damping and box into the
reference's arrays, and makes the command by the limit mode.

Its inputs are int64 tables of addresses (:data:`HEAD`, and the records of
:mod:`qpik.compiled.records`), one float vector of the gains (from ``S_GAINS``), three
arrays and the tick's dt, λ², κ and step request;
:class:`~qpik.compiled.tick.CompiledTick` plans and fills them. The kernel returns one
of the outcome codes below.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types

from ..backends.base import EXACT_TOLERANCE
from . import cache as _cache  # noqa: F401 - numba's cache stamped by every source
from . import collision, rows, solve
from .mujoco_c import Fn, call_llllldl, call_pp, call_pppd
from .pointers import int64_shaped, int64_view, shaped, view

HEAD = ("nv", "nq", "m", "mode", "uniform", "box_qp", "rows", "can_step", "qpos", "A", "b",
        "diag", "lower", "upper", "layout_diag", "monitor", "x", "work", "work_n", "fns",
        "n_fns", "model", "data", "frames", "n_frames", "postures", "n_postures",
        "posture_width", "boxes", "n_boxes", "box_width", "s", "n_s", "out", "collisions",
        "n_collisions", "collide", "G", "h", "n_G", "live", "skip", "skip_binding")  # fmt: skip
"""The kernel's header (int64): sizes (nv, nq, the rows m), the limit mode (0 QP, 1 clip,
2 scale), flags (a uniform D = λ²I, the box QP allowed, the row limits — 0 none, 1 rows
of their own, 2 collision limits only, whose rows the kernel writes, 3 collision limits
whose rows the kernel writes beside others that write their own — the model stepped
by the kinematic step: no equality constraints), then the addresses of the
problem's arrays and of the plan's buffers (``work_n``: the work's size), of MuJoCo's
functions (:data:`~qpik.compiled.mujoco_c.ADDRESSES`), model and data, of the records'
tables with their sizes, and of the per-tick floats and the outputs; the collision
limits' records (:mod:`qpik.compiled.collision`) and the address of the callback that
writes their rows (:mod:`qpik.compiled.collision_call`), the problem's rows ``G, h``
(``n_G`` of them) and its live rows, and the command step's skip policy (whether this
tick's QP is solved without trying the closed form first, and the policy after a
binding answer). One table instead of a dozen arguments: numba unboxes every array
argument at every call."""
H = rows.offsets("Head", HEAD)
"""The header's slots by name."""

S_GAINS = 0
"""The first slot of the kernel's per-tick floats ``s``: per frame task its gain K (1/s)
and whether it has an angular feedforward, per posture task its gain, and per box limit
(in priority order) its gain (0 for the speed and acceleration boxes)."""

CLOSED, CHANGED, UNCHANGED, BOXED, NEEDS_QP, NEEDS_REFERENCE, ROWS, ROWS_QP, ROWS_STEP = range(9)
"""The kernel's outcomes: the closed form (inside the box and the rows, or no box), clipped
or scaled (changed or not), the certified box QP, a QP for the backend chain, the
reference's tick, the row limits' turn (then the reference's command step), and for
collision rows the kernel wrote with some of them live: a QP for the backend chain, or
the reference's command step (limit modes clip and scale)."""
_GO_ON = -1


def ready() -> None:
    """Compile the kernel, or load it from numba's cache, if this process has not yet:
    a Solver on the compiled path pays it when it is made, so its first tick costs what
    every later one does."""
    if not kernel.signatures:
        i1, f1, f2 = types.int64[::1], types.float64[::1], types.float64[:, ::1]
        f8 = types.float64
        kernel.compile((i1, f1, f2, f1, f8, f8, f8, types.boolean))


@njit(cache=True)
def _task_rows(
    fns: np.ndarray, model: int, data: int, head: np.ndarray, frames: np.ndarray,
    postures: np.ndarray, s: np.ndarray,
) -> int:  # fmt: skip
    """The frame and posture tasks' rows of ``A, b``; returns the next slot of ``s``."""
    nv, A_at, b_at = head[H.nv], head[H.A], head[H.b]
    i = S_GAINS
    for f in range(frames.shape[0]):
        rows.frame_rows(fns, frames[f], s[i], s[i + 1] != 0.0, model, data, nv, A_at, b_at)
        i += 2
    for p in range(postures.shape[0]):
        rows.posture_rows(fns, postures[p], s[i], model, head[H.qpos], nv, A_at, b_at)
        i += 1
    return i


@njit(cache=True)
def _box(
    head: np.ndarray, boxes: np.ndarray, s: np.ndarray, i: int, prev: np.ndarray,
    buffer: np.ndarray, dt: float,
) -> bool:  # fmt: skip
    """The box limits' boxes (their gains from slot ``i`` of ``s``) intersected into
    the problem's ``lower, upper``; False where the reference decides."""
    nv = head[H.nv]
    absolute = boxes.copy()  # the buffer rows of the per-tick boxes, as addresses
    for k in range(boxes.shape[0]):
        if boxes[k, rows.B.kind] != 0:
            for field in (rows.B.lower, rows.B.upper):
                absolute[k, field] = buffer.ctypes.data + 8 * nv * boxes[k, field]
        rows.write_box(absolute[k], dt, s[i], head[H.qpos], prev.ctypes.data, nv,
                       head[H.nq])  # fmt: skip
        i += 1
    return rows.intersect(absolute, view(head[H.lower], nv), view(head[H.upper], nv), nv)


@njit(cache=True)
def _residual_term(A: np.ndarray, b: np.ndarray, monitor: np.ndarray, qdot: np.ndarray,
                   curvature: float, dt: float) -> float:  # fmt: skip
    """μ = ½ κ dt ‖A q̇ − b‖ over the monitored rows (:mod:`qpik.curvature`)."""
    rr = 0.0
    for r in range(A.shape[0]):
        if monitor[r] != 0.0:
            t = -b[r]
            for j in range(A.shape[1]):
                t += A[r, j] * qdot[j]
            rr += t * t
    return 0.5 * curvature * dt * math.sqrt(rr)


@njit(cache=True)
def _table(head: np.ndarray, at: int, n: int, width: int) -> np.ndarray:
    """The ``n × width`` int64 table whose address is in slot ``at`` of ``head``."""
    return int64_shaped(head[at], (n, width))


@njit(cache=True)
def _kinematic_step(fns: np.ndarray, head: np.ndarray, qdot: np.ndarray, dt: float) -> None:
    """``q ← q ⊕ q̇·dt``, then the kinematics the next tick reads: the calls of
    :func:`qpik.compiled.integrate.integrate`, so the two give the same floats."""
    model, data = head[H.model], head[H.data]
    call_pppd(fns[Fn.integrate_pos], model, head[H.qpos], qdot.ctypes.data, dt)
    call_pp(fns[Fn.kinematics], model, data)
    call_pp(fns[Fn.com_pos], model, data)


@njit(cache=True)
def _write_collision_rows(head: np.ndarray, dt: float) -> int:
    """The collision limits' rows, their live rows in the problem's numbering into the
    head's live rows (and their count into ``out[3]``); how many are live, or -1 where
    a limit's rows are not the reference's to give (the reference then runs)."""
    nv, model, data = head[H.nv], head[H.model], head[H.data]
    records = _table(head, H.collisions, head[H.n_collisions], collision.LIMIT_WIDTH)
    n_rows = 0
    for r in range(records.shape[0]):
        n_rows += records[r, collision.L.n_rows]
    live = int64_view(head[H.live], max(n_rows, 1))
    n_live = 0
    for r in range(records.shape[0]):
        rec = records[r]
        count = call_llllldl(head[H.collide], head[H.fns], head[H.n_fns], model, data,
                             rec.ctypes.data, dt, nv)  # fmt: skip
        if count < 0:
            return -1
        own = int64_view(rec[collision.L.live], rec[collision.L.n_rows])
        for i in range(count):
            live[n_live + i] = rec[collision.L.start] + own[i]
        n_live += count
    view(head[H.out], 4)[3] = n_live
    return n_live


@njit(cache=True)
def _collision_rows(
    fns: np.ndarray, head: np.ndarray, x: np.ndarray, lower: np.ndarray, upper: np.ndarray,
    dt: float,
) -> int:  # fmt: skip
    """The collision limits' rows (and the problem's live rows), then what the reference's
    command step does with them: ``_GO_ON`` when none is live (the tick is then the box's
    alone, decided as without rows: the closed form first, whatever the skip policy),
    the closed form when it meets the box and the live rows (and the skip policy does
    not send the tick to the QP), else the QP or the reference's step."""
    nv = head[H.nv]
    n_live = _write_collision_rows(head, dt)
    if n_live < 0:
        return NEEDS_REFERENCE
    live = int64_view(head[H.live], max(n_live, 1))
    if n_live == 0:
        return _GO_ON
    if head[H.mode] != 0:
        return ROWS_STEP
    if head[H.skip] != 0 or not solve.inside(x, lower, upper):
        return ROWS_QP
    G = view(head[H.G], head[H.n_G] * nv)
    h = view(head[H.h], head[H.n_G])
    # Σ g_ij x_j in order, as handling.rows_met sums them (from Python 3.12 its sum()
    # compensates: at a row's bound to the last bit the two may then choose differently,
    # the closed form or the QP, whose answer is that point to its tolerance).
    for i in range(n_live):
        row, total = live[i], 0.0
        for j in range(nv):
            total += G[row * nv + j] * x[j]
        if not total <= h[row]:
            return ROWS_QP
    return CLOSED


@njit(cache=True)
def kernel(
    head: np.ndarray, prev: np.ndarray, buffer: np.ndarray, qdot: np.ndarray, dt: float,
    lam2: float, curvature: float, step: bool,
) -> int:  # fmt: skip
    """The tick of ``dt`` s at damping λ² = ``lam2`` and curvature κ: rows, damping,
    box, closed form, limit mode, box QP, curvature term, and — when ``step`` asks and
    the model allows — the kinematic step with the settled command. ``out``
    (``head``) gets the box QP's KKT residual, the next tick's μ, whether the step
    was taken and the number of live collision rows."""
    nv, m, mode = head[H.nv], head[H.m], head[H.mode]
    fns = int64_view(head[H.fns], head[H.n_fns])
    model, data = head[H.model], head[H.data]
    frames = _table(head, H.frames, head[H.n_frames], rows.FRAME_WIDTH)
    postures = _table(head, H.postures, head[H.n_postures], head[H.posture_width])
    boxes = _table(head, H.boxes, head[H.n_boxes], head[H.box_width])
    s, out = view(head[H.s], head[H.n_s]), view(head[H.out], 3)
    out[2] = 0.0
    qpos = view(head[H.qpos], head[H.nq])
    for j in range(qpos.shape[0]):
        if not math.isfinite(qpos[j]):
            return NEEDS_REFERENCE  # before anything is written: the reference names it
    i = _task_rows(fns, model, data, head, frames, postures, s)
    A, b = shaped(head[H.A], (m, nv)), view(head[H.b], m)
    diag, base = view(head[H.diag], nv), view(head[H.layout_diag], nv)
    for j in range(nv):
        diag[j] = base[j] + lam2
    if not _box(head, boxes, s, i, prev, buffer, dt):
        return NEEDS_REFERENCE
    lower, upper = view(head[H.lower], nv), view(head[H.upper], nv)
    x, work = view(head[H.x], nv), view(head[H.work], head[H.work_n])
    if not solve.closed_form(A, b, diag, head[H.uniform] != 0, lam2, x, work):
        return NEEDS_REFERENCE
    for j in range(nv):
        if not math.isfinite(x[j]):
            return NEEDS_REFERENCE  # the reference names the bad task data
    code = _GO_ON
    if head[H.rows] == 1:
        return ROWS
    if head[H.rows] == 3:  # the collision rows here, the other row limits' after
        return ROWS if _write_collision_rows(head, dt) >= 0 else NEEDS_REFERENCE
    if head[H.rows] == 2:
        code = _collision_rows(fns, head, x, lower, upper, dt)
        if code != CLOSED and code != _GO_ON:
            return code
    if code == CLOSED or boxes.shape[0] == 0:
        code = CLOSED
        qdot[:] = x
    elif mode == 1:
        code = CHANGED if solve.clip_into(x, lower, upper, qdot) else UNCHANGED
    elif mode == 2:
        code = CHANGED if solve.scale_into(x, lower, upper, qdot) else UNCHANGED
    elif solve.inside(x, lower, upper):
        code = CLOSED
        qdot[:] = x
    elif head[H.box_qp] != 0 and solve.box_qp(A, b, diag, lower, upper, x, qdot, work) > 0:
        out[0] = solve.kkt_residual(A, b, diag, lower, upper, qdot, work)
        if not out[0] <= EXACT_TOLERANCE:
            return NEEDS_QP
        code = BOXED
    else:
        return NEEDS_QP
    head[H.skip] = head[H.skip_binding] if code == BOXED else 0  # the policy next tick
    out[1] = _residual_term(A, b, view(head[H.monitor], m), qdot, curvature, dt)
    if step and head[H.can_step] != 0:
        _kinematic_step(fns, head, qdot, dt)
        out[2] = 1.0
    return code

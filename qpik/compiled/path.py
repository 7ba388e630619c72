"""A span of ticks of a path (:func:`qpik.follow_path`) in one compiled call: per tick,
the frame task's target written into its own buffers (the position, the quaternion by
MuJoCo's ``mju_mat2Quat`` of the rotation, and the twist if given, as
:meth:`~qpik.FrameTask.set_target` writes them), the damping with the curvature term,
the kernel's tick with the kinematic step, the next tick's previous command and μ — what
:meth:`qpik.Solver.solve_and_integrate` does with the same kernel, so the floats are
those of the per-call loop. The span stops before a tick the kernel does not settle (a
QP for the backends, row limits, the reference), which the caller then runs as a whole
tick.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import cache as _cache  # noqa: F401 - numba's cache stamped by every source
from .kernel import BOXED, CHANGED, CLOSED, UNCHANGED, H, kernel
from .mujoco_c import Fn, call_pp
from .pointers import int64_view, view

# The span's scalars (``state``): in, λ₀ (its constant damping), κ, dt; in and out, μ;
# out, λ of the last tick taken.
P_LAM0, P_CURVATURE, P_DT, P_MU, P_LAM = range(5)


@njit(cache=True)
def span(
    head: np.ndarray, prev: np.ndarray, needs_prev: bool, buffer: np.ndarray,
    p: np.ndarray, R: np.ndarray, V: np.ndarray, first: int, targets: np.ndarray,
    state: np.ndarray, qdots: np.ndarray, qs: np.ndarray, codes: np.ndarray,
) -> int:  # fmt: skip
    """Ticks ``first`` … of the path whose targets are ``p`` (K × 3) and ``R`` (K × 9),
    with the twists ``V`` (K × 6, ``[v, ω]``; 0 rows: resting targets), the frame
    task's buffers at ``targets`` (the addresses of its position, quaternion, a 9-float
    scratch, its twist and its angular-feedforward flag among the kernel's floats);
    tick k's command into ``qdots[k]``, the configuration after its step into
    ``qs[k]``, its kernel code into ``codes[k]``. ``prev``: the previous command
    (overwritten by each tick's when ``needs_prev``). Returns the first tick not taken
    (K when all were)."""
    fns = int64_view(head[H.fns], head[H.n_fns])
    qpos = view(head[H.qpos], head[H.nq])
    p_d, mat = view(targets[0], 3), view(targets[2], 9)
    twist, omega = view(targets[3], 6), view(targets[4], 1)
    moving = V.shape[0] != 0
    lam0, curvature, dt = state[P_LAM0], state[P_CURVATURE], state[P_DT]
    out = view(head[H.out], 3)
    qdot = np.empty(prev.shape[0])
    for k in range(first, p.shape[0]):
        p_d[:] = p[k]
        mat[:] = R[k]
        call_pp(fns[Fn.mat_to_quat], targets[1], targets[2])
        if moving:  # as set_target(T, velocity=V[k]) writes it
            twist[:] = V[k]
            omega[0] = 1.0 if V[k, 3] != 0.0 or V[k, 4] != 0.0 or V[k, 5] != 0.0 else 0.0
        mu, lam = state[P_MU], lam0
        if mu > 0.0:
            lam = math.sqrt(lam * lam + mu)
        code = kernel(head, prev, buffer, qdot, dt, lam * lam, curvature, True)
        if code not in (CLOSED, CHANGED, UNCHANGED, BOXED) or out[2] == 0.0:
            return k  # not settled, or not stepped: the caller's whole tick
        qdots[k] = qdot
        qs[k] = qpos
        codes[k] = code
        if needs_prev:
            prev[:] = qdot
        if curvature != 0.0:
            state[P_MU] = out[1]
        state[P_LAM] = lam
    return p.shape[0]

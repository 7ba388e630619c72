"""The members of :func:`qpik.solve_ik_batch` in one compiled call per lane: for each
member its target written into the lane's frame task (as
:meth:`~qpik.FrameTask.set_target` writes it), its attempts
(:func:`qpik.compiled.ik.member_attempt`) and its restarts, each from a configuration
drawn from the member's keyed stream (:func:`qpik.compiled.draws.draw`) with the joints
off the frame's chain held at the start — the arithmetic of :mod:`qpik.ik.batch`'s
search, member by member, with no Python between the attempts.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import cache as _cache  # noqa: F401 - numba's cache stamped by every source
from . import ik
from .draws import draw
from .mujoco_c import Fn, call_pp
from .pointers import view

# The lane's floats and ints beyond the member attempt's (``qpik.compiled.ik``).
S_SPREAD_FIRST, S_SPREAD_GROWTH = 10, 11
I_RESTARTS, I_P_D, I_QUAT_D, I_MAT = 9, 10, 11, 12
SCALARS, INTS = 12, 13
"""The lengths of a lane's ``scalars`` and ``ints``."""

# The members' results: ``errors`` columns and ``counts`` columns.
R_EP, R_ER = range(2)
C_ITERATIONS, C_ATTEMPTS, C_SUCCESS = range(3)


@njit(cache=True, nogil=True)
def _set_target(fns: np.ndarray, ints: np.ndarray, p: np.ndarray, R: np.ndarray) -> None:
    """The lane's frame task's target ← (``p``, ``R`` as 9 row-major entries): its
    position, and its quaternion by MuJoCo's ``mju_mat2Quat`` of the rotation."""
    p_d, mat = view(ints[I_P_D], 3), view(ints[I_MAT], 9)
    p_d[:] = p
    mat[:] = R
    call_pp(fns[Fn.mat_to_quat], ints[I_QUAT_D], ints[I_MAT])


@njit(cache=True, nogil=True)
def run(
    fns: np.ndarray, model: int, data: int, record: np.ndarray, qpos: np.ndarray,
    scalars: np.ndarray, ints: np.ndarray, bounds: np.ndarray, wrap_idx: np.ndarray,
    wrap_centre: np.ndarray, history: np.ndarray, best: np.ndarray, scratch: np.ndarray,
    work: np.ndarray, out: np.ndarray, start: np.ndarray, sampler: np.ndarray,
    adr: np.ndarray, limited: np.ndarray, held: np.ndarray, a: int, b: int,
    states: np.ndarray, p_d: np.ndarray, R_d: np.ndarray, Q: np.ndarray, best_q: np.ndarray,
    errors: np.ndarray, counts: np.ndarray,
) -> bool:  # fmt: skip
    """The searches of the members ``a … b − 1`` of the batch's rows ``p_d``, ``R_d``
    (N × 9), ``Q``, member ``m``'s restarts drawn from the stream at ``states[m]``.
    ``sampler`` rows: qpos0, the hinges' and slides' centres and half-widths (at
    ``adr``; ``limited``); ``held``: the qpos entries a restart keeps. Each member's best
    iterate goes to ``best_q``, its errors to ``errors``, its counts to ``counts``;
    returns False as soon as one needs the reference."""
    restarts, n = ints[I_RESTARTS], adr.shape[0]
    first, growth = scalars[S_SPREAD_FIRST], scalars[S_SPREAD_GROWTH]
    for m in range(a, b):
        _set_target(fns, ints, p_d[m], R_d[m])
        best[:] = Q[m]
        ik.central_rows(best, wrap_idx, wrap_centre)
        scalars[ik.S_BEST_EW], scalars[ik.S_BEST_EP] = math.inf, math.inf
        scalars[ik.S_BEST_ER] = 0.0
        for attempt in range(restarts + 1):
            if attempt == 0:
                start[:] = Q[m]
            else:
                shrink = min(1.0, first + (attempt - 1) * growth)
                draw(start, states[m], (attempt - 1) * n, sampler[0], adr, sampler[1],
                     sampler[2], limited, shrink)  # fmt: skip
                for i in held:
                    start[i] = Q[m, i]
            ints[ik.I_ATTEMPT] = attempt
            code = ik.member_attempt(
                fns, model, data, record, qpos, start, scalars, ints, bounds, wrap_idx,
                wrap_centre, history, best, scratch, work, out,
            )  # fmt: skip
            if code == ik.NEEDS_REFERENCE:
                return False
            counts[m, C_ITERATIONS] += int(out[2])
            counts[m, C_ATTEMPTS] = attempt
            if code == ik.CONVERGED:
                counts[m, C_SUCCESS] = 1
                break
        best_q[m] = best
        errors[m, R_EP], errors[m, R_ER] = scalars[ik.S_BEST_EP], scalars[ik.S_BEST_ER]
    return True

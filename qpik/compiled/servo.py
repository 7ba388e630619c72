"""The joint servo's control period in compiled code: before each of the period's
physics steps, the law of :meth:`qpik.servo.JointServo.law` — PD plus the gravity torque
of ``mj_rne`` on the servo's scratch data, clipped into the motors' ranges — then
``mj_step``; the reference advancing by ``q̇_d·h`` per step. The same operations in the
same order as the reference loop of :class:`qpik.servo.PhysicsPlant`, for motors that
drive their joint directly (``ctrl = τ``), so the two give the same floats."""

from __future__ import annotations

import numpy as np
from numba import njit

from . import cache as _cache  # noqa: F401 - numba's cache stamped by every source
from .mujoco_c import Fn, call_pp, call_ppip

# The period's floats (``scalars``) and ints (``ints``) by index.
S_SCALE, S_H = 0, 1
I_STEPS, I_GRAVITY = 0, 1


@njit(cache=True)
def run_period(
    fns: np.ndarray, model: int, data: int, g_model: int, g_data: int,
    qpos: np.ndarray, qvel: np.ndarray, ctrl: np.ndarray, g_qpos: np.ndarray,
    gains: np.ndarray, qd: np.ndarray, vd: np.ndarray, scalars: np.ndarray,
    ints: np.ndarray, out: np.ndarray,
) -> None:  # fmt: skip
    """``ints[I_STEPS]`` physics steps of ``model``/``data`` (whose ``qpos``, ``qvel``,
    ``ctrl`` the arrays are) under the servo. ``gains`` rows: Kp, Kd, τ lower, τ upper;
    ``g_model``/``g_data`` the gravity model and its scratch data (``g_qpos`` its
    ``qpos``, velocity zero); ``qd`` advances in place. ``out`` rows: the last step's τ
    before the clip, after it (= ctrl), and 1.0 where any step clipped."""
    nv = qvel.shape[0]
    steps, gravity = ints[I_STEPS], ints[I_GRAVITY] != 0
    moving = False
    for i in range(nv):
        moving = moving or vd[i] != 0.0
    scale, h = scalars[S_SCALE], scalars[S_H]
    g = np.zeros(nv)
    for _ in range(steps):
        if gravity:
            g_qpos[:] = qpos
            call_pp(fns[Fn.kinematics], g_model, g_data)
            call_pp(fns[Fn.com_pos], g_model, g_data)
            call_ppip(fns[Fn.rne], g_model, g_data, 0, g.ctypes.data)
            if scale != 1.0:
                for i in range(nv):
                    g[i] = scale * g[i]
        for i in range(nv):
            tau = gains[0, i] * (qd[i] - qpos[i]) + gains[1, i] * (vd[i] - qvel[i]) + g[i]
            lo, hi = gains[2, i], gains[3, i]
            clipped = lo if tau < lo else (hi if tau > hi else tau)
            out[0, i], out[1, i] = tau, clipped
            if clipped != tau:
                out[2, i] = 1.0
            ctrl[i] = clipped
        call_pp(fns[Fn.step], model, data)
        if moving:
            for i in range(nv):
                qd[i] = qd[i] + h * vd[i]

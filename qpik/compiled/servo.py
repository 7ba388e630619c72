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
from .pointers import int32_view, view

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


# The actuated period's table (``table``), by index: the addresses of the simulated
# data's arrays, of the model's actuator bias parameters (nu × 10), of the
# configuration's qpos and of the data's warning statistics, then the three warnings
# after which MuJoCo resets the state.
T_ACT, T_CTRL, T_BIAS, T_QPOS, T_QVEL, T_QFRC, T_FORCE, T_GRAVCOMP, T_CFG_QPOS = range(9)
T_WARNINGS, T_RESETS = 9, 10
TABLE_SIZE = 13
BIAS_STRIDE = 10  # mjNBIAS: biasprm's row length
WARNING_STRIDE = 2  # mjWarningStat: (lastinfo, number), two ints


@njit(cache=True)
def run_actuated(
    fns: np.ndarray, model: int, data: int, cfg_model: int, cfg_data: int,
    table: np.ndarray, kd: np.ndarray, qd: np.ndarray, vd: np.ndarray, steps: int,
    out: np.ndarray,
) -> int:  # fmt: skip
    """One control period of an arm whose motors are MuJoCo PD actuators
    (:class:`qpik.servo.ActuatorServo`, motor i on dof i): the activations set to ``qd``
    (rad), the controls to ``vd`` (rad/s), each bias's constant term to ``kd·vd``, then
    ``steps`` ``mj_step`` calls; ``qd`` read back from the activations. ``out`` rows:
    the last step's joint torque (N·m) and 1.0 where it differs from the actuator's
    force plus the gravity compensation (the clamp bit). If the state is finite, the
    configuration's data is put at the measured ``qpos`` and its kinematics and centres
    of mass computed, and ``qd`` advanced. Returns 0; or 1 + r where MuJoCo raised the
    r-th of the reset warnings in the period (it reset the state); or -1 where the state
    is not finite (``qd`` then unchanged)."""
    nv = qd.shape[0]
    top = max(table[T_RESETS], table[T_RESETS + 1], table[T_RESETS + 2])
    counts = int32_view(table[T_WARNINGS], (top + 1) * WARNING_STRIDE)
    before = np.empty(3, dtype=np.int64)
    for r in range(3):
        before[r] = counts[table[T_RESETS + r] * WARNING_STRIDE + 1]
    act, ctrl = view(table[T_ACT], nv), view(table[T_CTRL], nv)
    bias = view(table[T_BIAS], nv * BIAS_STRIDE)
    for i in range(nv):
        act[i], ctrl[i] = qd[i], vd[i]
        bias[i * BIAS_STRIDE] = kd[i] * vd[i]
    for _ in range(steps):
        call_pp(fns[Fn.step], model, data)
    qfrc, force = view(table[T_QFRC], nv), view(table[T_FORCE], nv)
    gravcomp = view(table[T_GRAVCOMP], nv)
    for i in range(nv):
        out[0, i] = qfrc[i]
        out[1, i] = 1.0 if qfrc[i] != force[i] + gravcomp[i] else 0.0
    for r in range(3):
        if counts[table[T_RESETS + r] * WARNING_STRIDE + 1] != before[r]:
            return 1 + r
    qpos, qvel = view(table[T_QPOS], nv), view(table[T_QVEL], nv)
    for i in range(nv):  # every entry finite, as the reference's short_finite decides
        if not (np.isfinite(qpos[i]) and np.isfinite(qvel[i])):
            return -1
    for i in range(nv):  # the reference advances only with a period that went well
        qd[i] = act[i]
    cfg_qpos = view(table[T_CFG_QPOS], nv)
    cfg_qpos[:] = qpos
    call_pp(fns[Fn.kinematics], cfg_model, cfg_data)
    call_pp(fns[Fn.com_pos], cfg_model, cfg_data)
    return 0

"""The joint servo's control period in compiled code: before each of the period's
physics steps, the law of :meth:`qpik.servo.JointServo.law` — PD plus the gravity torque
of ``mj_rne`` on the servo's scratch data, clipped into the motors' ranges — then
``mj_step``; the reference advancing by ``q̇_d·h`` per step; then the period's checks
and the configuration at the measured ``q``. The same operations in the same order as
the reference loop of :class:`qpik.servo.PhysicsPlant`, for motors that drive their
joint directly (``ctrl = τ``), so the two give the same floats. Where the gravity model
is the simulated one, each step is MuJoCo's ``mj_step1``, the law, ``mj_step2`` — the
floats of ``mj_step`` — and g(q) reads stage 1's centres of mass instead of computing
the same kinematics again on the scratch data."""

from __future__ import annotations

import numpy as np
from numba import njit

from . import cache as _cache  # noqa: F401 - numba's cache stamped by every source
from .mujoco_c import Fn, call_pp, call_ppip
from .pointers import int32_view, int64_view, shaped, view
from .rows import offsets

MAX_VALUE = 1e10
"""MuJoCo's ``mjMAXVAL``: ``mj_checkPos`` / ``mj_checkVel`` reset a state with an entry
beyond it (or NaN)."""
BAD_REFERENCE = -2
"""A period's code where the servo's reference ``q_d`` or ``q̇_d`` is not finite (nothing
was stepped: the plant names the bad vector)."""


@njit(cache=True)
def _finite_pair(qd: np.ndarray, vd: np.ndarray) -> bool:
    """Whether every entry of ``qd`` and ``vd`` is finite."""
    for i in range(qd.shape[0]):  # noqa: SIM110 - a loop: numba compiles no generator
        if not (np.isfinite(qd[i]) and np.isfinite(vd[i])):
            return False
    return True


JOINT_TABLE = ("qpos", "qvel", "ctrl", "cinert", "cdof", "g_qpos", "g_cinert", "g_cdof",
               "cfg_qpos", "warnings", "reset_0", "reset_1", "reset_2", "fns", "n_fns",
               "model", "data", "g_model", "g_data", "cfg_model", "cfg_data", "gains",
               "out", "nv", "nbody")  # fmt: skip
"""The joint period's table (int64), by slot: the addresses of the simulated data's
``qpos``, ``qvel``, ``ctrl``, ``cinert`` and ``cdof``, of the gravity data's ``qpos``,
``cinert`` and ``cdof``, of the configuration's ``qpos`` and of the data's warning
statistics; the three warnings after which MuJoCo resets the state; the addresses of
MuJoCo's functions (and their number), of the models and data (simulated, gravity,
configuration), of the gains (4 × nv: Kp, Kd, τ lower, τ upper) and of the outputs
(3 × nv); then nv and the number of bodies. One table instead of
fourteen arguments: numba unboxes every array argument at every call."""
J = offsets("JointTable", JOINT_TABLE)
"""The joint period's table's slots by name."""


@njit(cache=True)
def _sound(qpos: np.ndarray, qvel: np.ndarray) -> bool:
    """Whether MuJoCo's ``mj_checkPos`` and ``mj_checkVel`` pass the state: every entry
    a number of magnitude ≤ :data:`MAX_VALUE`, so stage 1 resets nothing."""
    for i in range(qpos.shape[0]):
        if not (abs(qpos[i]) <= MAX_VALUE and abs(qvel[i]) <= MAX_VALUE):
            return False
    return True


@njit(cache=True)
def _gravity(
    fns: np.ndarray, table: np.ndarray, nv: int, scale: float, g: np.ndarray, shared: bool
) -> None:
    """g(q) into ``g``: ``mj_rne`` at zero velocity on the gravity data, whose centres
    of mass and ``cdof`` are copied from the simulated data's stage 1 (``shared``: the
    same model, so the same floats as its own kinematics) or computed from its ``qpos``
    set to the simulated one."""
    g_model, g_data = table[J.g_model], table[J.g_data]
    if shared:
        n_inert = 10 * table[J.nbody]
        view(table[J.g_cinert], n_inert)[:] = view(table[J.cinert], n_inert)
        view(table[J.g_cdof], 6 * nv)[:] = view(table[J.cdof], 6 * nv)
    else:
        view(table[J.g_qpos], nv)[:] = view(table[J.qpos], nv)
        call_pp(fns[Fn.kinematics], g_model, g_data)
        call_pp(fns[Fn.com_pos], g_model, g_data)
    call_ppip(fns[Fn.rne], g_model, g_data, 0, g.ctypes.data)
    if scale != 1.0:
        for i in range(nv):
            g[i] = scale * g[i]


@njit(cache=True)
def run_period(
    table: np.ndarray, qd: np.ndarray, vd: np.ndarray, steps: int, gravity: bool,
    scale: float, h: float, split: bool,
) -> int:  # fmt: skip
    """``steps`` physics steps of ``h`` s of the simulated model and data under the servo
    (:data:`JOINT_TABLE`; the gravity data's velocity is zero), its gravity torque
    compensated (``gravity``) with ``scale``. Each step: with ``split`` (the caller
    says when it gives ``mj_step``'s floats: the gravity model is the simulated one, no
    RK4, no control callback) and a sound state, ``mj_step1``, the law, ``mj_step2``
    (g(q) then reads the stage-1 centres of mass); else the law and ``mj_step`` (which
    may reset a state that is not sound, after the law read it, as the reference).
    ``out`` rows: the last step's τ before the clip, after it (= ctrl), and 1.0 where
    any step clipped.
    Returns, as :func:`run_actuated`: 0 (``qd`` advanced by ``vd·h`` per step, the
    configuration's data at the measured ``qpos`` with its kinematics), 1 + r where
    MuJoCo raised the r-th reset warning, -1 where the state is not finite (``qd``
    then unchanged), :data:`BAD_REFERENCE` before any step where ``qd`` or ``vd`` is
    not."""
    nv = table[J.nv]
    if not _finite_pair(qd, vd):
        return BAD_REFERENCE
    fns = int64_view(table[J.fns], table[J.n_fns])
    model, data = table[J.model], table[J.data]
    gains = shaped(table[J.gains], (4, nv))
    out = shaped(table[J.out], (3, nv))
    top = max(table[J.reset_0], table[J.reset_1], table[J.reset_2])
    counts = int32_view(table[J.warnings], (top + 1) * WARNING_STRIDE)
    before = np.empty(3, dtype=np.int64)
    for r in range(3):
        before[r] = counts[table[J.reset_0 + r] * WARNING_STRIDE + 1]
    for i in range(nv):
        out[2, i] = 0.0
    qpos, qvel, ctrl = view(table[J.qpos], nv), view(table[J.qvel], nv), view(table[J.ctrl], nv)
    moving = False
    for i in range(nv):
        moving = moving or vd[i] != 0.0
    g, ref = np.zeros(nv), qd.copy()
    for _ in range(steps):
        shared = split and _sound(qpos, qvel)
        if shared:
            call_pp(fns[Fn.step1], model, data)
        if gravity:
            _gravity(fns, table, nv, scale, g, shared)
        for i in range(nv):
            tau = gains[0, i] * (ref[i] - qpos[i]) + gains[1, i] * (vd[i] - qvel[i]) + g[i]
            lo, hi = gains[2, i], gains[3, i]
            clipped = lo if tau < lo else (hi if tau > hi else tau)
            out[0, i], out[1, i] = tau, clipped
            if clipped != tau:
                out[2, i] = 1.0
            ctrl[i] = clipped
        call_pp(fns[Fn.step2 if shared else Fn.step], model, data)
        if moving:
            for i in range(nv):
                ref[i] = ref[i] + h * vd[i]
    for r in range(3):
        if counts[table[J.reset_0 + r] * WARNING_STRIDE + 1] != before[r]:
            return 1 + r
    for i in range(nv):  # every entry finite, as the reference's short_finite decides
        if not (np.isfinite(qpos[i]) and np.isfinite(qvel[i])):
            return -1
    qd[:] = ref
    view(table[J.cfg_qpos], nv)[:] = qpos
    call_pp(fns[Fn.kinematics], table[J.cfg_model], table[J.cfg_data])
    call_pp(fns[Fn.com_pos], table[J.cfg_model], table[J.cfg_data])
    return 0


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
    is not finite (``qd`` then unchanged); :data:`BAD_REFERENCE` before any step where
    ``qd`` or ``vd`` is not finite."""
    nv = qd.shape[0]
    if not _finite_pair(qd, vd):
        return BAD_REFERENCE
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

"""What :class:`~qpik.servo.PhysicsPlant` checks: its inputs — the physics step against
the servo's damping, the simulation's data, the controller's configuration, the
reference vectors of each control period — and the MuJoCo warnings after which MuJoCo
resets the state silently during a period, with the errors that name them.

The per-period checks run on the control loop's path, so each tries the cheap test
first (a float sum, :func:`~qpik.validation.short_finite`; one read of MuJoCo's warning
counters) and settles the rare doubtful case in full.
"""

from __future__ import annotations

from typing import cast

import mujoco
import numpy as np

from ..configuration import Configuration
from ..exceptions import InvalidValueError, SimulationError
from ..validation import check_vector, short_finite
from .actuated import ActuatorServo
from .gains import largest_stable_step
from .joint_servo import JointServo

RESET_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
)
"""MuJoCo's warnings after which it resets the state (``mj_checkPos``, ``mj_checkVel``,
``mj_checkAcc``)."""


def reset_counts(data: mujoco.MjData, counters: np.ndarray | None) -> list[int]:
    """How often each of the :data:`RESET_WARNINGS` was raised so far: one read of
    ``counters``, a live view of MuJoCo's warning counters (:func:`warning_counters`),
    else the warnings' structs read one by one."""
    if counters is None:
        return [data.warning[w].number for w in RESET_WARNINGS]
    numbers = counters.tolist()
    return [numbers[w] for w in RESET_WARNINGS]


def warning_counters(data: mujoco.MjData) -> np.ndarray | None:
    """The live view of ``data``'s warning counters, or ``None`` on bindings without one
    (read once: making the view costs more than reading it)."""
    try:
        counters = data.warning.number
    except AttributeError:
        return None
    return counters if isinstance(counters, np.ndarray) and counters.base is not None else None


def checked_vector(value: object, size: int, name: str) -> np.ndarray:
    """``value`` as a new float array of ``size`` finite numbers: a float array of the
    right shape is checked by :func:`~qpik.validation.short_finite`, anything else goes
    through :func:`~qpik.validation.check_vector`."""
    fast = type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (size,)
    if fast and short_finite(cast(np.ndarray, value)):
        return cast(np.ndarray, value).copy()
    return np.array(check_vector(value, size, name), dtype=float)


def plain_pair(q_d: np.ndarray, qdot_d: object, size: int) -> bool:
    """Whether ``q_d`` and ``qdot_d`` are both float arrays of ``size`` numbers (their
    finiteness is checked next: by the compiled period, or :func:`finite_pair`)."""
    return (
        type(qdot_d) is np.ndarray
        and qdot_d.dtype == np.float64
        and qdot_d.shape == (size,)
        and q_d.shape == (size,)
        and q_d.dtype == np.float64
    )


def finite_pair(q_d: np.ndarray, qdot_d: np.ndarray) -> bool:
    """Whether two float arrays are finite (:func:`~qpik.validation.short_finite` on
    each); ``False`` sends them through :func:`checked_vector` one by one."""
    return short_finite(q_d) and short_finite(qdot_d)


def check_data(model: mujoco.MjModel, data: object) -> mujoco.MjData:
    """``data``, if it is an ``MjData`` of ``model``'s sizes (an ActuatorServo simulates
    its own model, with one activation per motor: the arm's data does not fit it)."""
    sizes = ("qpos", model.nq), ("qvel", model.nv), ("act", model.na), ("ctrl", model.nu)
    if not isinstance(data, mujoco.MjData) or any(
        getattr(data, name).size != n for name, n in sizes
    ):
        raise InvalidValueError(
            "data must be a mujoco.MjData of the servo's model (servo.model: nq="
            f"{model.nq}, nv={model.nv}, na={model.na}, nu={model.nu}), got {data!r}; "
            "make it with mujoco.MjData(servo.model)"
        )
    return data


def check_configuration(model: mujoco.MjModel, configuration: Configuration) -> None:
    """Refuse a configuration of another model (its joints are not the plant's)."""
    if (configuration.model.nq, configuration.model.nv) != (model.nq, model.nv):
        raise InvalidValueError(
            f"the configuration's model (nq={configuration.model.nq}, "
            f"nv={configuration.model.nv}) is not the plant's (nq={model.nq}, nv={model.nv})"
        )


def check_step(model: mujoco.MjModel, servo: JointServo | ActuatorServo) -> None:
    """Refuse a physics step ``model.opt.timestep`` at or above the largest one the
    servo's damping ``kd`` keeps stable (:func:`~qpik.servo.largest_stable_step`, at the
    home keyframe)."""
    h, h_max = float(model.opt.timestep), largest_stable_step(model, servo.kd)
    if h >= h_max:
        raise InvalidValueError(
            f"physics step {h} s (model.opt.timestep) is too long for kd={servo.kd.tolist()}:"
            f" the explicit damping diverges above {h_max:.3g} s (at the home keyframe); "
            "lower model.opt.timestep or kd"
        )


def name_bad_reference(q_d: np.ndarray, qdot_d: np.ndarray, size: int) -> None:
    """Raise :func:`checked_vector`'s error for the one of the servo's reference ``q_d``,
    ``qdot_d`` (float arrays of ``size``) that is not finite."""
    checked_vector(q_d, size, "q_d")
    checked_vector(qdot_d, size, "qdot_d")
    raise AssertionError("a reference that is not finite passed the checks")


def reset_error(
    data: mujoco.MjData, warning: mujoco.mjtWarning, t0: float, steps: int, h: float
) -> SimulationError:
    """The error of a control period from ``t0`` s (``steps`` physics steps of ``h`` s)
    in which MuJoCo raised ``warning`` and reset the state."""
    return SimulationError(
        f"MuJoCo reset the simulation ({warning.name} at DOF "
        f"{data.warning[warning].lastinfo}) in the control period from t = {t0:.6g}"
        f" s ({steps} physics steps of {h} s): the state diverged or was "
        "not finite; lower the gains or the physics step, or check the initial state",
        t0,
    )


def divergence_error(data: mujoco.MjData, t0: float, h: float) -> SimulationError:
    """The error of a control period from ``t0`` s after which the state is not finite."""
    return SimulationError(
        f"the simulation diverged in the control period from t = {t0:.6g} s "
        f"(q = {data.qpos.tolist()}): lower the gains or the physics step {h} s",
        t0,
    )

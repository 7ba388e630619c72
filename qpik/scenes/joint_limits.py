"""Joint speed and torque limits, read from where a MuJoCo model keeps them.

- **Speed** (rad/s for hinges, m/s for slides): MuJoCo has no joint speed field, so
  qpik's scenes carry it as the custom numeric ``velocity_limits`` (``nv`` values, in
  degree-of-freedom order). A model without it falls back to its *velocity
  actuators*: an actuator ``<velocity joint="j" kv="..." ctrlrange="-c c"/>`` drives
  joint j toward ``ctrl / gear``, so it can never command more than
  ``min(-c_lo, c_hi) / |gear|``. That is a limit the model itself states, so it is used
  — but only when *every* degree of freedom has one (a partial answer would leave
  joints unlimited without saying so); otherwise :func:`velocity_limits` raises an
  error that shows the XML to add.
- **Torque** (N·m for hinges, N for slides): each joint's ``actuatorfrcrange`` (the
  MJCF's own bound on the total actuator force at a joint), ``inf`` where unlimited.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..configuration import JOINT_DOFS, SCALAR_JOINTS
from ..exceptions import InvalidValueError
from .custom import VELOCITY_LIMITS_NUMERIC
from .files import load


def _model(model_or_name: mujoco.MjModel | str) -> mujoco.MjModel:
    return load(model_or_name) if isinstance(model_or_name, str) else model_or_name


def dof_names(model: mujoco.MjModel) -> list[str]:
    """A name per degree of freedom, in tangent-space order: the joint's name for a
    hinge/slide, ``name[i]`` for the i-th of a ball's 3 or a free joint's 6."""
    out: list[str] = []
    for j in range(model.njnt):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint {j}"
        width = JOINT_DOFS[int(model.jnt_type[j])]
        out.extend([name] if width == 1 else [f"{name}[{i}]" for i in range(width)])
    return out


def velocity_limits(model_or_name: mujoco.MjModel | str) -> np.ndarray:
    """Joint speed limits in rad/s (m/s for slides), shape ``(nv,)``.

    From the custom numeric ``velocity_limits`` if the model has one, else from its
    velocity actuators when they cover every degree of freedom (module docstring).

    Raises:
        UnknownSceneError: unknown scene name.
        InvalidValueError: the numeric is malformed, or the model has neither it nor a
            velocity actuator on every degree of freedom; the message shows the
            ``<custom>`` element to add and how to pass limits explicitly instead.
    """
    model = _model(model_or_name)
    nid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, VELOCITY_LIMITS_NUMERIC)
    if nid >= 0:
        return _numeric_limits(model, nid)
    from_actuators = actuator_velocity_limits(model)
    if np.all(np.isfinite(from_actuators)):
        return from_actuators
    raise InvalidValueError(_missing_message(model, from_actuators))


def _numeric_limits(model: mujoco.MjModel, nid: int) -> np.ndarray:
    adr, size = model.numeric_adr[nid], model.numeric_size[nid]
    limits = np.array(model.numeric_data[adr : adr + size], dtype=float)
    if limits.shape != (model.nv,) or not np.all(np.isfinite(limits) & (limits > 0)):
        raise InvalidValueError(
            f"numeric {VELOCITY_LIMITS_NUMERIC!r} must hold nv={model.nv} positive "
            f"finite values (one per degree of freedom: {dof_names(model)}), got "
            f"{limits.tolist()}"
        )
    return limits


def _is_velocity_actuator(model: mujoco.MjModel, a: int) -> bool:
    """Whether actuator ``a`` is MuJoCo's ``<velocity>``: force = kv (ctrl − gear·q̇),
    i.e. fixed gain kv > 0, affine bias (0, 0, −kv), no activation dynamics."""
    kv = model.actuator_gainprm[a, 0]
    bias = model.actuator_biasprm[a, :3]
    return (
        int(model.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT)
        and int(model.actuator_dyntype[a]) == int(mujoco.mjtDyn.mjDYN_NONE)
        and int(model.actuator_gaintype[a]) == int(mujoco.mjtGain.mjGAIN_FIXED)
        and int(model.actuator_biastype[a]) == int(mujoco.mjtBias.mjBIAS_AFFINE)
        and kv > 0
        and bias[0] == 0.0
        and bias[1] == 0.0
        and bias[2] == -kv
    )


def actuator_velocity_limits(model: mujoco.MjModel) -> np.ndarray:
    r"""Speed limits that a model's velocity actuators imply, shape ``(nv,)``.

    A velocity actuator on hinge/slide joint j with a limited ``ctrlrange``
    :math:`[c_{lo}, c_{hi}]` (:math:`c_{lo} < 0 < c_{hi}`) and gear g commands
    :math:`\dot q_j = c / g`, so :math:`|\dot q_j| \le \min(-c_{lo}, c_{hi}) / |g|`
    (the smallest over several such actuators). ``inf`` for a degree of freedom
    without one.
    """
    out = np.full(model.nv, np.inf)
    for a in range(model.nu):
        if not (_is_velocity_actuator(model, a) and model.actuator_ctrllimited[a]):
            continue
        j = int(model.actuator_trnid[a, 0])
        lo, hi = model.actuator_ctrlrange[a]
        gear = abs(float(model.actuator_gear[a, 0]))
        if int(model.jnt_type[j]) not in SCALAR_JOINTS or not lo < 0.0 < hi or gear == 0.0:
            continue
        dof = int(model.jnt_dofadr[j])
        out[dof] = min(out[dof], min(-lo, hi) / gear)
    return out


def _missing_message(model: mujoco.MjModel, from_actuators: np.ndarray) -> str:
    dofs = dof_names(model)
    missing = [n for n, v in zip(dofs, from_actuators) if not np.isfinite(v)]
    joints = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]
    by_name = ", ".join(f"{n!r}: 1.0" for n in joints[:2] if n)
    data = " ".join(["1.0"] * model.nv)
    return (
        f"model has no joint speed limits (MuJoCo has no joint speed field): no custom "
        f"numeric {VELOCITY_LIMITS_NUMERIC!r}, and no velocity actuator with a ctrlrange "
        f"on {missing if len(missing) < model.nv else 'any degree of freedom'}. From a "
        "URDF (qpik.scenes.load), give every moving joint its <limit velocity=...>; in an "
        f"MJCF, add inside <mujoco> nv={model.nv} values in the order {dofs} (replace "
        "each 1.0 by that limit: rad/s for hinges and rotations, m/s for slides and "
        "translations):\n"
        f'  <custom>\n    <numeric name="{VELOCITY_LIMITS_NUMERIC}" data="{data}"/>\n'
        "  </custom>\n"
        f"or pass the limits explicitly: VelocityLimit(model, limits=<{model.nv} values, "
        f"or one for all>) or by joint name, VelocityLimit(model, {{{by_name}, ...}})"
    )


def torque_limits(model_or_name: mujoco.MjModel | str) -> np.ndarray:
    r"""Joint torque limits in N·m (N for slides), shape ``(nv,)``: each joint's
    ``actuatorfrcrange`` :math:`[\tau_{lo}, \tau_{hi}]` as :math:`\min(-\tau_{lo},
    \tau_{hi})` (the symmetric bound inside it), repeated over a ball/free joint's
    degrees of freedom; ``inf`` where the joint has none.

    Raises:
        UnknownSceneError: unknown scene name.
    """
    model = _model(model_or_name)
    out = np.full(model.nv, np.inf)
    for j in range(model.njnt):
        if model.jnt_actfrclimited[j]:
            lo, hi = model.jnt_actfrcrange[j]
            adr, width = int(model.jnt_dofadr[j]), JOINT_DOFS[int(model.jnt_type[j])]
            out[adr : adr + width] = min(-lo, hi)
    return out

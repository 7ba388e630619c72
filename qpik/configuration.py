"""Robot configuration: mink's ``Configuration`` with qpik's input checks.

qpik has no kinematics engine of its own. :class:`Configuration` *is* a
``mink.Configuration`` (forward kinematics with ``mj_kinematics`` + ``mj_comPos``,
MuJoCo Jacobians, ``q ← q ⊕ v·dt`` with ``mj_integratePos``); the thin subclass only
rejects bad input (NaN/inf, wrong shapes, ``dt ≤ 0``, unknown keyframes) with a
:class:`~qpik.QpikError` *before* any state changes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mink
import mujoco
import numpy as np
from mink.constants import FRAME_TO_COUNT_ATTR, FRAME_TO_ENUM

from .exceptions import InvalidFrameError, InvalidJointError, InvalidValueError, UnknownNameError
from .validation import check_dt, check_vector

FRAME_TYPES = ("body", "site", "geom")
SCALAR_JOINTS = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
"""The joint types with one coordinate (``nq = nv = 1``): hinges and slides."""
JOINT_DOFS = {
    int(mujoco.mjtJoint.mjJNT_FREE): 6,
    int(mujoco.mjtJoint.mjJNT_BALL): 3,
    int(mujoco.mjtJoint.mjJNT_SLIDE): 1,
    int(mujoco.mjtJoint.mjJNT_HINGE): 1,
}
"""A joint type's number of velocity coordinates (its columns of ``nv``)."""
JOINT_QPOS = {
    int(mujoco.mjtJoint.mjJNT_FREE): 7,
    int(mujoco.mjtJoint.mjJNT_BALL): 4,
    int(mujoco.mjtJoint.mjJNT_SLIDE): 1,
    int(mujoco.mjtJoint.mjJNT_HINGE): 1,
}
"""A joint type's number of position coordinates (its entries of ``qpos``: a free
joint's position and unit quaternion, a ball's quaternion)."""


def _names(model: mujoco.MjModel, obj: mujoco.mjtObj, count: int) -> list[str]:
    names = (mujoco.mj_id2name(model, obj, i) for i in range(count))
    return [n for n in names if n]


def has_scalar_joints(model: mujoco.MjModel) -> bool:
    """Whether every joint is a hinge or a slide (then ``nq == nv`` and ``q ⊕ Δq = q + Δq``):
    the models the fast paths and the lockstep code take."""
    return all(int(t) in SCALAR_JOINTS for t in model.jnt_type) and model.nq == model.nv


def free_dofs(model: mujoco.MjModel) -> np.ndarray:
    """The degrees of freedom of the model's free joints (six each: the floating base's
    linear then angular velocity), ascending."""
    free = np.flatnonzero(model.jnt_type == int(mujoco.mjtJoint.mjJNT_FREE))
    if free.size == 0:
        return np.zeros(0, dtype=int)
    return np.concatenate([np.arange(a, a + 6) for a in model.jnt_dofadr[free]])


def home_qpos(model: mujoco.MjModel) -> np.ndarray:
    """The model's ``home`` keyframe's ``qpos``, else its ``qpos0`` (a view, not a
    copy): the configuration a search or a servo starts from when given none."""
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
    return model.key_qpos[key] if key >= 0 else model.qpos0


def frame_id(model: mujoco.MjModel, frame_name: str, frame_type: str) -> int:
    """Id of frame ``frame_name`` of type ``frame_type`` ("body", "site" or "geom").

    Raises:
        UnknownNameError: ``frame_type`` is not a frame type.
        InvalidFrameError: no such frame; the message lists the valid names and, when
            a frame of another type has that name, says so.
    """
    if frame_type not in FRAME_TYPES:
        raise UnknownNameError("frame type", frame_type, FRAME_TYPES)
    obj = FRAME_TO_ENUM[frame_type]
    fid = mujoco.mj_name2id(model, obj, frame_name)
    if fid < 0:
        count = getattr(model, FRAME_TO_COUNT_ATTR[frame_type])
        others = [
            kind
            for kind in FRAME_TYPES
            if kind != frame_type and mujoco.mj_name2id(model, FRAME_TO_ENUM[kind], frame_name) >= 0
        ]
        err = InvalidFrameError(frame_type, frame_name, _names(model, obj, count))
        if others:
            kinds = " and ".join(others)
            hint = f"; there is a {kinds} of that name: use frame_type={others[0]!r}"
            err.args = (err.args[0] + hint,)
        raise err
    return fid


def body_id(model: mujoco.MjModel, body: object) -> int:
    """The id of ``body``, a name or an id, other than the world's (0).

    Raises:
        InvalidFrameError: no body of that name (the names listed).
        InvalidValueError: an id out of range, or neither a name nor an id.
    """
    if isinstance(body, str):
        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
        if bid < 0:
            names = (
                mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, i) for i in range(1, model.nbody)
            )
            raise InvalidFrameError("body", body, [n for n in names if n])
        return bid
    if (
        isinstance(body, bool)
        or not isinstance(body, (int, np.integer))
        or not 0 < body < model.nbody
    ):
        raise InvalidValueError(
            f"body must be a body name or an id in 1..{model.nbody - 1}, got {body!r}"
        )
    return int(body)


def frame_body(model: mujoco.MjModel, frame_name: str, frame_type: str) -> int:
    """The id of the body a frame moves with (itself for a body frame).

    Raises:
        UnknownNameError, InvalidFrameError: as :func:`frame_id`.
    """
    fid = frame_id(model, frame_name, frame_type)
    if frame_type == "body":
        return fid
    return int(model.site_bodyid[fid] if frame_type == "site" else model.geom_bodyid[fid])


def dof_name(model: mujoco.MjModel, dof: int) -> str:
    """The joint of degree of freedom ``dof``, with the index inside it for a ball or
    free joint (``"root[3]"``); ``"joint <id>"`` for an unnamed joint."""
    joint = int(model.dof_jntid[dof])
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, joint) or f"joint {joint}"
    if int(model.jnt_type[joint]) in SCALAR_JOINTS:
        return name
    return f"{name}[{dof - int(model.jnt_dofadr[joint])}]"


def joint_dof_spans(model: mujoco.MjModel, joint_names: Sequence[str]) -> list[tuple[int, int]]:
    """``(dofadr, number of dofs)`` of each named joint: 1 for hinge/slide, 3 for a ball,
    6 for a free joint.

    Raises:
        InvalidJointError: a name is not a joint of the model (valid names listed).
    """
    valid = _names(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt)
    spans = []
    for name in joint_names:
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            raise InvalidJointError("joint", name, valid)
        spans.append((int(model.jnt_dofadr[jid]), JOINT_DOFS[int(model.jnt_type[jid])]))
    return spans


def joint_dof_indices(model: mujoco.MjModel, joint_names: Sequence[str]) -> list[int]:
    """Tangent-space index (``dofadr``) of each named scalar (hinge/slide) joint.

    Raises:
        InvalidJointError: a name is not a joint of the model (valid names listed), or
            names a free/ball joint (several degrees of freedom).
    """
    dofs = []
    for name, (dof, width) in zip(joint_names, joint_dof_spans(model, joint_names)):
        if width != 1:
            valid = _names(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt)
            scalar = [n for n in valid if int(model.jnt_type[model.joint(n).id]) in SCALAR_JOINTS]
            raise InvalidJointError("scalar (hinge/slide) joint", name, scalar)
        dofs.append(dof)
    return dofs


def plain_step(velocity: object, dt: object, nv: int) -> bool:
    """Whether ``velocity`` and ``dt`` need no conversion or closer check: a finite
    C-contiguous float64 vector of ``nv`` and a float dt in (0, ∞) — the per-tick call's
    fast test (a NaN or inf anywhere makes the sum non-finite)."""
    return (
        type(velocity) is np.ndarray
        and velocity.dtype == np.float64
        and velocity.shape == (nv,)
        and velocity.flags.c_contiguous
        and math.isfinite(sum(velocity.tolist()))
        and type(dt) is float
        and 0.0 < dt < math.inf
    )


class Configuration(mink.Configuration):
    """A MuJoCo model and data with forward kinematics kept up to date (mink's).

    Args:
        model: MuJoCo model.
        q: Initial configuration (``nq``); ``None`` uses ``model.qpos0``.
    """

    def __init__(self, model: mujoco.MjModel, q: np.ndarray | None = None):
        if q is not None:
            q = check_vector(q, model.nq, "q")
        super().__init__(model, q)

    @classmethod
    def from_keyframe(cls, model: mujoco.MjModel, key_name: str) -> Configuration:
        """A configuration at keyframe ``key_name`` (e.g. ``"home"``)."""
        cfg = cls(model)
        cfg.update_from_keyframe(key_name)
        return cfg

    def update(self, q: np.ndarray | None = None) -> None:
        """Set ``q`` (rad, m; shape ``nq``) if given, then run forward kinematics."""
        if q is not None:
            q = check_vector(q, self.model.nq, "q")
        super().update(q)

    def update_from_keyframe(self, key_name: str) -> None:
        """Set ``q`` from a keyframe of the model, by name."""
        kid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_KEY, key_name)
        if kid < 0:
            raise UnknownNameError(
                "keyframe", key_name, _names(self.model, mujoco.mjtObj.mjOBJ_KEY, self.model.nkey)
            )
        super().update(self.model.key_qpos[kid].copy())

    def integrate_inplace(self, velocity: np.ndarray, dt: float) -> None:
        """``q ← q ⊕ velocity·dt`` (velocity in rad/s, m/s; dt in s), then FK."""
        if not plain_step(velocity, dt, self.model.nv):
            velocity = check_vector(velocity, self.model.nv, "velocity")
            dt = check_dt(dt)
        mujoco.mj_integratePos(self.model, self.data.qpos, velocity, dt)
        mink.Configuration.update(self)  # FK as mink does it (q already set)

    def integrate(self, velocity: np.ndarray, dt: float) -> np.ndarray:
        """The configuration ``q ⊕ velocity·dt``, without changing this one."""
        velocity = check_vector(velocity, self.model.nv, "velocity")
        check_dt(dt)
        return super().integrate(velocity, dt)

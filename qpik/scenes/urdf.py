"""A robot of one's own from a URDF file: MuJoCo compiles it, and qpik adds what MuJoCo's
URDF reader leaves out.

MuJoCo reads a URDF's links, joints, inertials and collision geometry, and each
joint's ``<limit effort>`` as its ``actuatorfrcrange``, but drops ``<limit velocity>``.
:func:`from_urdf` reads the file's joint limits itself and writes

- the speed limits as the model's custom numeric ``velocity_limits`` (rad/s, m/s for
  prismatic joints; what :func:`qpik.scenes.velocity_limits` reads), when every degree
  of freedom has one (a URDF ``velocity`` of 0 or none means "not given": many tools
  write 0 for "no limit");
- the torque limits as each joint's ``actuatorfrcrange`` where ``effort`` > 0, and no
  limit where it is 0 or missing (MuJoCo would read 0 as "cannot move").

Links attached by fixed joints stay bodies of their own (MuJoCo's importer would fuse
them into their parent), so a tool frame that a URDF names by a fixed link — ``tool0``,
``flange`` — is a body frame of the model.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np

from ..configuration import JOINT_DOFS
from ..exceptions import InvalidValueError
from .custom import VELOCITY_LIMITS_NUMERIC

NO_LIMIT = 1e20
"""A URDF ``velocity`` or ``effort`` at or above this is no limit (what exporters, qpik's
:func:`qpik.urdf.to_urdf` included, write where a limit is required but none is known)."""


def joint_limits(path: str | os.PathLike[str]) -> dict[str, tuple[float, float]]:
    """Each moving joint's ``(velocity, effort)`` from the URDF's ``<limit>`` (0 where
    the file gives none, or :data:`NO_LIMIT` and above), by joint name.

    Raises:
        InvalidValueError: the file is not a URDF (no ``<robot>``) or a limit is not a
            number.
    """
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise InvalidValueError(f"{path} is not a readable URDF: {exc}") from None
    if root.tag != "robot":
        raise InvalidValueError(f"{path} is not a URDF: its root is <{root.tag}>, not <robot>")
    out: dict[str, tuple[float, float]] = {}
    for joint in root.findall("joint"):  # <robot>'s own (a <transmission> names one too)
        if joint.get("type") == "fixed":
            continue
        limit = joint.find("limit")
        values = []
        for key in ("velocity", "effort"):
            text = "0" if limit is None else limit.get(key, "0")
            try:
                values.append(float(text))
            except ValueError:
                raise InvalidValueError(
                    f"{path}: joint {joint.get('name')!r} has <limit {key}={text!r}>, not a number"
                ) from None
        velocity, effort = (0.0 if v >= NO_LIMIT else v for v in values)
        out[str(joint.get("name"))] = (velocity, effort)
    return out


def from_urdf(
    path: str | os.PathLike[str], meshdir: str | os.PathLike[str] | None = None
) -> mujoco.MjModel:
    """The model of the URDF at ``path`` with its speed and torque limits (module
    docstring); ``meshdir``: where its mesh files are, if not where the file says (a
    relative path starts at the working directory).

    Raises:
        InvalidValueError: the file is not a URDF, or MuJoCo cannot compile it (its
            words, e.g. a mesh it cannot find: pass ``meshdir``).
    """
    path = Path(path)
    limits = joint_limits(path)
    try:
        spec = mujoco.MjSpec.from_file(str(path))
        spec.compiler.fusestatic = False
        if meshdir is not None:
            spec.compiler.meshdir = str(Path(meshdir).expanduser().resolve())
        model = spec.compile()
    except ValueError as exc:
        about_files = any(w in str(exc).lower() for w in ("mesh", "file", "stl", "obj"))
        hint = " (meshes elsewhere: pass meshdir)" if meshdir is None and about_files else ""
        raise InvalidValueError(f"MuJoCo cannot load {path}{hint}: {exc}") from None
    changed = False
    speeds = _speeds(model, limits)
    if speeds is not None:
        spec.add_numeric(name=VELOCITY_LIMITS_NUMERIC, data=speeds.tolist())
        changed = True
    for joint in spec.joints:
        velocity_effort = limits.get(joint.name)
        if velocity_effort is not None and velocity_effort[1] <= 0.0:
            joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE
            changed = True
    return spec.compile() if changed else model


def _speeds(model: mujoco.MjModel, limits: dict[str, tuple[float, float]]) -> np.ndarray | None:
    """The speed limit of every degree of freedom (rad/s, m/s), or None when one has
    none."""
    out: list[float] = []
    for j in range(model.njnt):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or ""
        velocity = limits.get(name, (0.0, 0.0))[0]
        if velocity <= 0.0 or not np.isfinite(velocity):
            return None
        out.extend([velocity] * JOINT_DOFS[int(model.jnt_type[j])])
    return np.array(out) if len(out) == model.nv else None

"""Robot scenes that ship with qpik (MJCF with primitive geoms, written for qpik).

Every scene has a floor, a light, a mocap body ``target`` (for viewers; it adds no
degree of freedom) and a keyframe ``home``. Each scene carries its joint speed limits
in rad/s as the MJCF custom numeric ``velocity_limits`` (one value per degree of
freedom), read with :func:`velocity_limits`.

>>> import qpik
>>> model = qpik.scenes.load("ur5e")
>>> qpik.scenes.velocity_limits(model)  # rad/s
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import mujoco
import numpy as np

from ..exceptions import InvalidValueError, UnknownSceneError

VELOCITY_LIMITS_NUMERIC = "velocity_limits"
"""Name of the MJCF ``<custom><numeric>`` holding joint speed limits (rad/s, nv)."""


def names() -> list[str]:
    """Names of the scenes that ship with qpik, sorted."""
    root = resources.files(__name__)
    return sorted(p.name[:-4] for p in root.iterdir() if p.name.endswith(".xml"))


def path(name: str) -> Path:
    """Path of the installed MJCF file of scene ``name``."""
    valid = names()
    if name not in valid:
        raise UnknownSceneError("scene", name, valid)
    return Path(str(resources.files(__name__).joinpath(f"{name}.xml")))


def load(name: str) -> mujoco.MjModel:
    """Load scene ``name`` as a fresh ``mujoco.MjModel``.

    Raises:
        UnknownSceneError: ``name`` is not one of :func:`names`.
    """
    return mujoco.MjModel.from_xml_path(str(path(name)))


def velocity_limits(model_or_name: mujoco.MjModel | str) -> np.ndarray:
    """Joint speed limits in rad/s, shape ``(nv,)``, of a scene or a model.

    A model built elsewhere can carry them too: add
    ``<custom><numeric name="velocity_limits" data="..."/></custom>`` with ``nv``
    positive values.

    Raises:
        UnknownSceneError: unknown scene name.
        InvalidValueError: the model has no such numeric, or it is malformed.
    """
    model = load(model_or_name) if isinstance(model_or_name, str) else model_or_name
    nid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, VELOCITY_LIMITS_NUMERIC)
    if nid < 0:
        raise InvalidValueError(
            f"model has no custom numeric {VELOCITY_LIMITS_NUMERIC!r}; pass the speed "
            "limits explicitly (rad/s, one per degree of freedom)"
        )
    adr, size = model.numeric_adr[nid], model.numeric_size[nid]
    limits = np.array(model.numeric_data[adr : adr + size], dtype=float)
    if limits.shape != (model.nv,) or not np.all(np.isfinite(limits) & (limits > 0)):
        raise InvalidValueError(
            f"numeric {VELOCITY_LIMITS_NUMERIC!r} must hold nv={model.nv} positive "
            f"finite values, got {limits.tolist()}"
        )
    return limits

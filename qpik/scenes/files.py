"""The MJCF files of the scenes that ship with qpik: names, paths, loading."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import mujoco

from ..exceptions import UnknownSceneError

_PACKAGE = "qpik.scenes"


def names() -> list[str]:
    """Names of the scenes that ship with qpik, sorted."""
    root = resources.files(_PACKAGE)
    return sorted(p.name[:-4] for p in root.iterdir() if p.name.endswith(".xml"))


def path(name: str) -> Path:
    """Path of the installed MJCF file of scene ``name``.

    Raises:
        UnknownSceneError: ``name`` is not one of :func:`names`.
    """
    valid = names()
    if name not in valid:
        raise UnknownSceneError("scene", name, valid)
    return Path(str(resources.files(_PACKAGE).joinpath(f"{name}.xml")))


def load(name: str) -> mujoco.MjModel:
    """Load scene ``name`` as a fresh ``mujoco.MjModel``.

    Raises:
        UnknownSceneError: ``name`` is not one of :func:`names`.
    """
    return mujoco.MjModel.from_xml_path(str(path(name)))

"""The "go out of reach" target: ``margin`` outside the workspace, as the comparison.

Straight out from the shoulder through the tool's home position: the workspace's
support point p* in that direction d (:func:`qpik.workspace.support_point`, started
at home), and the target p* + margin·d — exactly ``margin`` from every reachable
point (see :mod:`qpik.experiments.compare`).
"""

from __future__ import annotations

import mujoco
import numpy as np

from .. import scenes
from ..configuration import Configuration
from ..exceptions import InvalidValueError, QpikError
from ..workspace import support_point

MARGIN = 0.05
"""Distance of the target outside the workspace (m)."""


def shoulder_point(model: mujoco.MjModel, q: np.ndarray) -> np.ndarray:
    """World position (m) at ``q`` of the shoulder joint's anchor: the scene's
    ``shoulder_joint`` for a shipped scene, else the first joint's."""
    try:
        joint = model.joint(scenes.facts(model).shoulder_joint).id
    except QpikError:
        joint = 0
    cfg = Configuration(model)
    cfg.update(q)
    return cfg.data.xanchor[joint].copy()


def out_of_reach(
    model: mujoco.MjModel, site: str, q_home: np.ndarray, margin: float = MARGIN
) -> np.ndarray:
    """A target position (m) ``margin`` outside the reachable workspace of ``site``.

    Raises:
        InvalidValueError: the tool is not a site, or sits on the shoulder axis.
    """
    if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site) < 0:
        raise InvalidValueError(f"'go out of reach' needs the tool to be a site, got {site!r}")
    cfg = Configuration(model)
    cfg.update(q_home)
    x_home = cfg.get_transform_frame_to_world(site, "site").translation()
    d = x_home - shoulder_point(model, q_home)
    _, p_star = support_point(model, site, d, q_home)
    return p_star + margin * d / np.linalg.norm(d)

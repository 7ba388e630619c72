"""The IK benches' targets (``qpik bench ik``, its ``--branches`` count, and ``qpik
bench scale``'s batch IK): seeded random reachable poses of a scene's tool site.

Each pose is MuJoCo's FK of a configuration drawn by
:func:`qpik.sampling.random_configuration` (uniform in the ranges) — reachable by
construction — with a start drawn the same way and a restart seed, all from one seeded
generator: the same seed gives every solver the same targets, starts and seeds.
"""

from __future__ import annotations

import mujoco
import numpy as np

from .. import scenes
from ..sampling import random_configuration


def poses(scene: str, n: int, seed: int) -> list[tuple[np.ndarray, np.ndarray, int]]:
    """N ``(T target 4×4, q_start, restart seed)`` of ``scene`` (module docstring)."""
    model, site = scenes.load(scene), scenes.facts(scene).tool_frame
    data, sid = mujoco.MjData(model), site_id(model, site)
    rng, out = np.random.default_rng(seed), []
    for _ in range(n):
        data.qpos[:] = random_configuration(model, rng)
        mujoco.mj_kinematics(model, data)
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = data.site_xmat[sid].reshape(3, 3), data.site_xpos[sid]
        out.append((T, random_configuration(model, rng), int(rng.integers(2**31))))
    return out


def site_id(model: mujoco.MjModel, site: str) -> int:
    """MuJoCo's id of the site named ``site``."""
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)

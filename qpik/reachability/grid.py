r"""The poses a reachability map asks about: voxel centres × tool orientations.

- **Voxels**: a grid of spacing ``resolution`` (m) over the box that holds the frame's
  reachable positions — the tool positions of :data:`BOUND_SAMPLES` random
  configurations within the ranges (seeded), padded by one voxel — so the grid covers
  the workspace around the base and little else. The same samples give the reach: the
  largest distance of the tool from the first joint's anchor, which
  :mod:`qpik.reachability.job` uses to skip voxels plainly out of reach.
- **Orientations**: ``n`` tool orientations whose z axes are spread evenly over the
  sphere (a Fibonacci lattice: direction :math:`k` at height :math:`z_k = 1 - (2k+1)/n`
  and azimuth :math:`k\,\pi(3 - \sqrt 5)`), each the shortest rotation taking the world
  z axis to that direction; the roll about the axis is not sampled.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ..configuration import frame_id
from ..exceptions import InvalidValueError
from ..sampling import ConfigurationSampler

BOUND_SAMPLES = 4000
"""Random configurations whose tool positions bound the grid."""


def voxel_centres(model: mujoco.MjModel, frame: str, resolution: float, seed: int = 0):
    """``(centres (V × 3) m, anchor (3,) m, reach m)``: voxel centres covering the frame's
    reachable positions, the first joint's anchor, and the sampled reach from it."""
    if not (isinstance(resolution, int | float) and 0.0 < resolution < math.inf):
        raise InvalidValueError(f"resolution must be a length > 0 m, got {resolution!r}")
    fid = frame_id(model, frame, "site")
    data, sampler = mujoco.MjData(model), ConfigurationSampler(model)
    rng = np.random.default_rng(seed)
    points = np.empty((BOUND_SAMPLES, 3))
    for i in range(BOUND_SAMPLES):
        data.qpos[:] = sampler.draw(rng)
        mujoco.mj_kinematics(model, data)
        points[i] = data.site_xpos[fid]
    anchor = data.xanchor[0].copy()  # the first joint's, fixed to the base
    reach = float(np.linalg.norm(points - anchor, axis=1).max())
    lo, hi = points.min(axis=0) - resolution, points.max(axis=0) + resolution
    axes = [np.arange(a + resolution / 2, b, resolution) for a, b in zip(lo, hi)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return grid, anchor, reach


def orientations(n: int) -> np.ndarray:
    """(n × 3 × 3) rotations whose z axes spread evenly over the sphere (module docstring)."""
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise InvalidValueError(f"orientations must be an integer >= 1, got {n!r}")
    k = np.arange(n)
    z = 1.0 - (2.0 * k + 1.0) / n
    phi = k * math.pi * (3.0 - math.sqrt(5.0))
    r = np.sqrt(1.0 - z * z)
    dirs = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    return np.array([_rotation_to(d) for d in dirs])


def _rotation_to(d: np.ndarray) -> np.ndarray:
    """The shortest rotation taking the world z axis to the unit vector ``d``."""
    quat = np.empty(4)
    mujoco.mju_quatZ2Vec(quat, d)
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, quat)
    return R.reshape(3, 3)


def poses(centres: np.ndarray, rotations: np.ndarray) -> np.ndarray:
    """(V·n × 4 × 4) every voxel centre with every orientation, voxel-major: pose
    ``v·n + k`` is voxel ``v`` with orientation ``k``."""
    V, n = len(centres), len(rotations)
    T = np.zeros((V, n, 4, 4))
    T[:, :, :3, :3] = rotations[None]
    T[:, :, :3, 3] = centres[:, None]
    T[:, :, 3, 3] = 1.0
    return T.reshape(V * n, 4, 4)

r"""The flat pairs of the collision limit: a plane and a capsule, cylinder or box.

The signed distance of such a pair is the minimum of several smooth distances, one per
support point :math:`s_i` of the geom, each :math:`\hat z^\top (s_i - o)` (m) for the
plane's unit normal :math:`\hat z` and origin :math:`o`: a capsule's two end caps at
their lowest point, a cylinder's two rims at three fixed angles each, a box's eight
corners. This module holds that geometry and where the points' rows go; the rows
themselves are written by :class:`~qpik.limits.CollisionAvoidanceLimit`, because they
share the gradient and the bound of the pair's own row.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from .collision_pairs import PairRecord

SUPPORT_BAND = 0.005
"""A flat pair writes its support rows when it is within this much (m) of its safety
distance (farther out its row cannot bind: closing the gap at the damper's rate would
take speeds no arm has), and only for points at most this much farther from the plane
than the deepest one (a point higher than that cannot become the deepest within a tick
at the joints' speeds, ω·r·dt ≈ 1 mm; the next tick looks again)."""

_CAPSULE, _CYLINDER, _BOX = (
    int(mujoco.mjtGeom.mjGEOM_CAPSULE),
    int(mujoco.mjtGeom.mjGEOM_CYLINDER),
    int(mujoco.mjtGeom.mjGEOM_BOX),
)
_SUPPORT_COUNTS = {_CAPSULE: 2, _CYLINDER: 6, _BOX: 8}

MAX_SUPPORT_POINTS = max(_SUPPORT_COUNTS.values())
"""The most support points a geom has against a plane (a box's eight corners): the rows
of a buffer that :func:`support_points` fills for any flat pair."""


def support_count(geom_type: np.ndarray, pair: PairRecord) -> int:
    """How many support points the pair's geom has against its plane (0: not a flat
    pair — no plane, or a smooth or general geom), by the model's ``geom_type``."""
    if pair.plane < 0:
        return 0
    geom = pair.geom2 if pair.plane == pair.geom1 else pair.geom1
    return _SUPPORT_COUNTS.get(int(geom_type[geom]), 0)


def support_rows(
    model: mujoco.MjModel, pairs: Sequence[PairRecord], first: int
) -> tuple[dict[int, int], int]:
    """Where the support rows of the flat pairs among ``pairs`` go, from row ``first`` on
    and in pair order, as many per pair as its geom has support points: ``{pair index:
    its first support row}`` and the row after the last one."""
    flat: dict[int, int] = {}
    row = first
    for k, pair in enumerate(pairs):
        count = support_count(model.geom_type, pair)
        if count:
            flat[k] = row
            row += count
    return flat, row


def support_points(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    geom: int,
    z: tuple[float, float, float],
    out: np.ndarray,
) -> int:
    """Write the support points of ``geom`` against a plane of normal ``z`` (world, m)
    into ``out`` (``MAX_SUPPORT_POINTS`` × 3) and return how many: a capsule's two end
    caps at their lowest point, a cylinder's two rims at three fixed angles each (0°,
    120°, 240° about its axis), a box's eight corners."""
    kind = int(model.geom_type[geom])
    size = model.geom_size[geom]
    x = data.geom_xpos[geom]
    R = data.geom_xmat[geom].reshape(3, 3)  # columns: the geom's axes
    if kind == _CAPSULE:
        r, half = float(size[0]), float(size[1])
        out[0] = x + half * R[:, 2]
        out[1] = x - half * R[:, 2]
        out[:2] -= r * np.asarray(z)
        return 2
    if kind == _CYLINDER:
        r, half = float(size[0]), float(size[1])
        rim = r * (R[:, :2] @ RIM_DIRECTIONS)  # 3 × 3: one column per angle
        out[0:3] = (x + half * R[:, 2]) + rim.T
        out[3:6] = (x - half * R[:, 2]) + rim.T
        return 6
    out[:] = x + (BOX_CORNERS * size) @ R.T
    return 8


RIM_DIRECTIONS = np.array(
    [
        [np.cos(a) for a in (0.0, 2 * np.pi / 3, 4 * np.pi / 3)],
        [np.sin(a) for a in (0.0, 2 * np.pi / 3, 4 * np.pi / 3)],
    ]
)
"""A cylinder's rim directions in its own x–y plane (2 × 3: cos and sin of 0°, 120°,
240°), in the order of the support points."""
BOX_CORNERS = np.array(
    [[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float
)
"""A box's corners in units of its half-sizes, in the order of the support points."""
RIM_DIRECTIONS.setflags(write=False)
BOX_CORNERS.setflags(write=False)

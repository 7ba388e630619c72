r"""The polytope inscribed in the unit ball that a Cartesian speed limit
(:class:`~qpik.FrameVelocityLimit`) bounds a velocity by: unit row normals :math:`n_k`
laid around a direction :math:`d` — :math:`d` itself, then the rings of :data:`RINGS` —
and bounds :math:`c_k \le 1` such that every vertex of :math:`\{v : n_k^\top v \le
c_k\}` lies on or inside the ball (:func:`inscribed_bounds`).

The normals are fixed in the basis ``(d, e1, e2)`` (:data:`LOCAL_DIRECTIONS`) and the
bounds do not depend on :math:`d`, so that a tick turns the polytope toward its
direction with one 62×3 by 3×3 product and never recomputes its bounds.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from scipy.spatial import HalfspaceIntersection

RINGS = (
    (1.5, 6, 0.0),
    (6.0, 6, 0.5),
    (16.0, 9, 0.0),
    (28.0, 12, 0.5),
    (50.0, 8, 0.0),
    (85.0, 9, 0.5),
    (120.0, 7, 0.0),
    (155.0, 4, 0.5),
)
"""The rings around the direction of motion: ``(tilt from d in degrees, count, azimuth
offset in steps)``."""


def _local_directions() -> np.ndarray:
    """The unit row normals in the basis ``(d, e1, e2)``: ``d``, then the rings."""
    rows = [(1.0, 0.0, 0.0)]
    for tilt_deg, count, offset in RINGS:
        tilt = math.radians(tilt_deg)
        for i in range(count):
            azimuth = 2.0 * math.pi * (i + offset) / count
            c, s = math.cos(tilt), math.sin(tilt)
            rows.append((c, s * math.cos(azimuth), s * math.sin(azimuth)))
    return np.array(rows)


LOCAL_DIRECTIONS = _local_directions()
"""The row normals in the basis ``(d, e1, e2)`` of the direction of motion, ``(62, 3)``."""
LOCAL_DIRECTIONS.setflags(write=False)
ROWS_PER_BOUND = len(LOCAL_DIRECTIONS)
"""Rows per bounded quantity (linear or angular): 62."""


def polytope_vertices(normals: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """The vertices of the polytope ``normals @ v ≤ bounds`` (bounds > 0: it holds the
    origin), by Qhull's half-space intersection."""
    halfspaces = np.hstack([normals, -np.asarray(bounds, dtype=float)[:, None]])
    return HalfspaceIntersection(halfspaces, np.zeros(3)).intersections


CAP_TILT = 16.0
"""Rows tilted at most this much (degrees) from d form the cap, whose bounds are one
number: tangent planes of one sphere, so that near d the polytope is curved like the
ball and an answer slides toward the wish instead of sticking to d."""


@functools.cache
def inscribed_bounds() -> np.ndarray:
    r"""The bounds :math:`c_k \le 1` of :data:`LOCAL_DIRECTIONS` for which the polytope
    :math:`n_k^\top v \le c_k` is inscribed in the unit ball: its farthest vertex at
    radius 1 (to rounding).

    Start from the tangent planes (:math:`c_k = 1`); while a vertex lies outside the
    ball, divide each row's bound by the square root of the largest radius among its
    vertices — the cap's rows (:data:`CAP_TILT`) all by their largest, so that they stay
    tangent to one sphere; finally scale all bounds by one factor, so the farthest vertex
    is on the ball. Computed once, on first use (tens of milliseconds)."""
    N = LOCAL_DIRECTIONS
    cap = N[:, 0] >= math.cos(math.radians(CAP_TILT)) - 1e-12
    c = np.ones(len(N))
    for _ in range(200):
        V = polytope_vertices(N, c)
        radius = np.linalg.norm(V, axis=1)
        if radius.max() <= 1.0 + 1e-12:
            break
        on = np.abs(V @ N.T - c) <= 1e-9 * c  # (vertex, row): the vertex lies on the row
        worst = np.array([radius[on[:, k]].max(initial=1.0) for k in range(len(N))])
        worst[cap] = worst[cap].max()
        c /= np.sqrt(np.maximum(worst, 1.0))
    c /= max(1.0, float(np.linalg.norm(polytope_vertices(N, c), axis=1).max()))
    c.setflags(write=False)
    return c


def reach(bounds: np.ndarray, normals: np.ndarray, u: np.ndarray) -> np.ndarray:
    """How far the polytope ``normals @ v ≤ bounds`` reaches along each unit row of
    ``u``: :math:`\\min_k c_k / (n_k^\\top u)` over the rows facing ``u``."""
    P = u @ normals.T
    with np.errstate(divide="ignore"):
        return np.min(np.where(P > 0.0, bounds / P, np.inf), axis=1)


AT_REST = (0.0, 0.0, 1.0)
"""The direction the polytope is laid around when the motion gives none (world +z):
any unit direction is safe, since the polytope is inscribed."""


def orthonormal_basis(d: tuple[float, float, float]) -> tuple[tuple[float, ...], ...]:
    """An orthonormal basis ``(d, e1, e2)`` from the unit vector ``d`` (Duff et al.,
    *Building an orthonormal basis, revisited*, JCGT 2017: no division by a small
    number for any ``d``)."""
    x, y, z = d
    sign = math.copysign(1.0, z)
    a = -1.0 / (sign + z)
    b = x * y * a
    e1 = (1.0 + sign * x * x * a, sign * b, -sign * x)
    e2 = (b, sign + y * y * a, -y)
    return d, e1, e2


def polytope_directions(direction: np.ndarray | None) -> np.ndarray:
    """The unit row normals of one bounded quantity, ``(62, 3)``, laid around
    ``direction`` (world +z when it is None or zero); the rows' bounds are
    :func:`inscribed_bounds` times the limit.

    The reference for :meth:`qpik.FrameVelocityLimit.compute_rows`, whose rows of one
    quantity are ``polytope_directions(J q̇*) @ J`` for the tick's wish q̇*.
    """
    d = np.zeros(3) if direction is None else np.asarray(direction, dtype=float)
    norm = float(np.linalg.norm(d))
    unit = AT_REST if norm == 0.0 else tuple((d / norm).tolist())
    return LOCAL_DIRECTIONS @ np.array(orthonormal_basis(unit))  # type: ignore[arg-type]


def direction_labels() -> list[str]:
    """The per-row part of the row names of one bounded quantity, one per row normal of
    :data:`LOCAL_DIRECTIONS`: ``"motion"``, then ``"motion, <tilt>° ring <i>/<count>"``."""
    texts = ["motion"]
    for tilt, count, _ in RINGS:
        texts += [f"motion, {tilt:g}° ring {i + 1}/{count}" for i in range(count)]
    return texts

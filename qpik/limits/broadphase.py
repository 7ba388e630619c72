"""The collision limit's broad phase: which geom pairs may be within the detection
distance this tick, from bounding spheres and planes alone, before MuJoCo's narrow phase
(``mj_geomDistance``) measures them.

A pair of bounded geoms (``geom_rbound > 0``: a sphere of that radius about
``geom_xpos`` holds the geom) is out of reach when the centres are more than
``r1 + r2 + d_i`` apart; a plane and a bounded geom when the geom's centre is more than
``r + d_i`` above the plane (a plane is infinite in MuJoCo's collisions). Anything else
(an unbounded geom: a height field, two planes) is always tested. The tests run on plain
floats: for tens of pairs, cheaper than NumPy calls.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from .collision_pairs import PairRecord


class BroadPhase:
    """The pairs sorted for the broad phase, and this tick's candidates.

    Args:
        rbound: The model's ``geom_rbound`` (m).
        pairs: The limit's pair records, in row order.
        reach: The detection distance d_i (m).
    """

    def __init__(self, rbound: np.ndarray, pairs: Sequence[PairRecord], reach: float):
        self.planes = sorted({pair.plane for pair in pairs if pair.plane >= 0})
        """The planes among the pairs' geoms (ids, ascending)."""
        self._sphere_tests: list[tuple[int, int, int, float]] = []
        by_plane: dict[int, list[tuple[int, int, float]]] = {}
        self._always: list[int] = []
        for k, pair in enumerate(pairs):
            r1, r2 = float(rbound[pair.geom1]), float(rbound[pair.geom2])
            if r1 > 0.0 and r2 > 0.0:
                # reach·|reach| so that a negative reach (d_i < -(r1 + r2)) never passes
                r = r1 + r2 + reach
                self._sphere_tests.append((k, 3 * pair.geom1, 3 * pair.geom2, r * abs(r)))
            elif pair.plane >= 0 and (r1 > 0.0 or r2 > 0.0):
                other = pair.geom2 if pair.plane == pair.geom1 else pair.geom1
                by_plane.setdefault(pair.plane, []).append((k, 3 * other, max(r1, r2) + reach))
            else:
                self._always.append(k)
        self._plane_tests = [(plane, 3 * plane, tests) for plane, tests in by_plane.items()]
        self._viewed: mujoco.MjData | None = None
        self._view_arrays: tuple[np.ndarray, list[np.ndarray]] = (np.empty(0), [])

    def plane_normals(self, data: mujoco.MjData) -> dict[int, tuple[float, float, float]]:
        """This tick's normal (the z axis) of every plane in the pairs, by geom id."""
        normals = {}
        for plane, xmat in zip(self.planes, self._views(data)[1]):
            z = xmat.tolist()  # row-major: the z axis is entries 2, 5, 8
            normals[plane] = (z[2], z[5], z[8])
        return normals

    def candidates(
        self, data: mujoco.MjData, plane_normals: dict[int, tuple[float, float, float]]
    ) -> list[int]:
        """Indices of the pairs that may be closer than d_i this tick."""
        x = self._views(data)[0].tolist()  # geom g's centre is x[3g : 3g + 3]
        near = list(self._always)
        for k, a, b, reach2 in self._sphere_tests:
            dx, dy, dz = x[a] - x[b], x[a + 1] - x[b + 1], x[a + 2] - x[b + 2]
            if dx * dx + dy * dy + dz * dz <= reach2:
                near.append(k)
        for plane, o, tests in self._plane_tests:
            nx, ny, nz = plane_normals[plane]
            ox, oy, oz = x[o], x[o + 1], x[o + 2]
            for k, b, reach in tests:
                if nx * (x[b] - ox) + ny * (x[b + 1] - oy) + nz * (x[b + 2] - oz) <= reach:
                    near.append(k)
        return near

    def tests(self) -> list[tuple[int, int, int, int, float]]:
        """The tests of :meth:`candidates`, in its order, as ``(pair, kind, a, b,
        reach)``: kind 0 always a candidate; 1 the bounding spheres of geoms ``a`` and
        ``b``, ``reach`` the square of ``r1 + r2 + d_i`` (negative when that is); 2 geom
        ``b``'s centre above plane ``a``, ``reach`` = ``r + d_i`` (m)."""
        tests = [(k, 0, -1, -1, 0.0) for k in self._always]
        tests += [(k, 1, a // 3, b // 3, r2) for k, a, b, r2 in self._sphere_tests]
        for plane, _, plane_tests in self._plane_tests:
            tests += [(k, 2, plane, b // 3, reach) for k, b, reach in plane_tests]
        return tests

    def _views(self, data: mujoco.MjData) -> tuple[np.ndarray, list[np.ndarray]]:
        """Views of ``data`` read every tick: ``geom_xpos`` flat, each plane's
        ``geom_xmat`` row (made once per MjData: a tick reads them as floats)."""
        if self._viewed is not data:
            self._viewed = data
            self._view_arrays = (
                data.geom_xpos.reshape(-1),
                [data.geom_xmat[p] for p in self.planes],
            )
        return self._view_arrays

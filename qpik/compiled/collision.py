r"""The collision limit's rows in compiled code: the rows of
:meth:`~qpik.CollisionAvoidanceLimit.compute_rows` — the broad phase, MuJoCo's
``mj_geomDistance`` and ``mj_jac``, the normals, the damper rows and a flat pair's
support rows, each the same arithmetic as the reference's — written into the same
arrays: the problem's rows and the limit's distances, witness normals and live rows.

A limit is one int64 record (:data:`LIMIT_FIELDS`) of sizes and addresses: its rows in
the problem, its pairs (:data:`PAIR_FIELDS`, one int64 row each), the broad phase's
tests in the reference's order (:data:`TEST_FIELDS`, with one float each, the reach),
its settings (:data:`SETTINGS`, floats), its state and scratch, the data's geom poses
and the model's geom sizes. :func:`limit_record` builds it; the compiled tick calls
:func:`limit_rows` for each collision limit of its Solver.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numba import njit

from ..limits.broadphase import BroadPhase
from ..limits.collision_avoidance_limit import NORMAL_MIN_DISTANCE, SAME_POINT
from ..limits.flat_pairs import BOX_CORNERS, RIM_DIRECTIONS, SUPPORT_BAND, support_count
from . import cache as _cache  # noqa: F401 - numba's cache stamped by every source
from .mujoco_c import Fn, call_ppiidp, call_pppppi
from .pointers import address, any_address, int64_shaped, int64_view, shaped, view
from .rows import offsets

PAIR_FIELDS = ("g1", "g2", "body1", "body2", "moves1", "moves2", "plane", "sign", "geom",
               "kind", "count", "first")  # fmt: skip
"""A pair's record: its geoms and bodies, whether a joint moves each, its plane (−1:
none) and the sign of the plane's z axis in its normal, and for a flat pair the geom
with the support points, its MuJoCo type, their count (0: not a flat pair) and the row
of the first of them."""
Q = offsets("PairOffsets", PAIR_FIELDS)
PAIR_WIDTH = len(PAIR_FIELDS)

TEST_FIELDS = ("pair", "kind", "a", "b")
"""A broad-phase test (:meth:`~qpik.limits.broadphase.BroadPhase.tests`): its pair,
kind (0 always, 1 two bounding spheres, 2 a bounding sphere and a plane) and geoms."""
T = offsets("TestOffsets", TEST_FIELDS)
TEST_WIDTH = len(TEST_FIELDS)

SETTINGS = ("distmax", "d_s", "gain", "cap", "relaxation", "band", "same_point", "normal_min")
"""A limit's floats: d_i, d_s (m), γ, −v_sep (m/s), r (m/s), and the reference's
constants: the support band, the distance (m) at which a support point is the witness
point, the distance below which the previous normal is used."""
S = offsets("SettingOffsets", SETTINGS)

LIMIT_FIELDS = ("n_rows", "n_pairs", "n_tests", "ngeom", "start", "G", "h", "pairs", "tests",
                "reach", "settings", "distances", "normals", "live", "count", "fromto",
                "jac", "support", "xpos", "xmat", "size", "rim", "corners")  # fmt: skip
"""A limit's record: sizes, its first row in the problem, then addresses (its rows ``G``
(n_rows × nv) and ``h``, its
tables, its distances, normals (n_pairs × 4), live rows and their count, scratch:
the witness points, two Jacobians, the support points; ``geom_xpos``, ``geom_xmat``,
``geom_size``, the rim directions and box corners)."""
L = offsets("LimitOffsets", LIMIT_FIELDS)
LIMIT_WIDTH = len(LIMIT_FIELDS)

_CAPSULE = int(mujoco.mjtGeom.mjGEOM_CAPSULE)
_CYLINDER = int(mujoco.mjtGeom.mjGEOM_CYLINDER)


# -- the record ---------------------------------------------------------------------------


def limit_record(
    limit: object, model: mujoco.MjModel, data: mujoco.MjData, G: np.ndarray, h: np.ndarray,
    keep: list, start: int = 0,
) -> np.ndarray:  # fmt: skip
    """The record of a :class:`~qpik.CollisionAvoidanceLimit` on ``data``, its rows into
    ``G``, ``h`` (views into the problem, from its row ``start``); everything it points
    into is appended to ``keep``."""
    lim = limit  # its state arrays and settings, read as the reference reads them
    pairs = np.zeros((len(lim._pairs), PAIR_WIDTH), dtype=np.int64)  # type: ignore[attr-defined]
    for k, p in enumerate(lim._pairs):  # type: ignore[attr-defined]
        geom = p.geom2 if p.plane == p.geom1 else p.geom1
        count = support_count(lim._geom_type, p)  # type: ignore[attr-defined]
        kind = int(lim._geom_type[geom])  # type: ignore[attr-defined]  # its rows' layout
        values = (p.geom1, p.geom2, p.body1, p.body2, int(p.moves1), int(p.moves2), p.plane,
                  int(p.plane_sign), geom, kind, count,
                  lim._flat.get(k, -1))  # type: ignore[attr-defined]  # fmt: skip
        pairs[k] = values
    broadphase: BroadPhase = lim._broadphase  # type: ignore[attr-defined]
    if lim.broadphase:  # type: ignore[attr-defined]
        listed = broadphase.tests()
    else:
        listed = [(k, 0, -1, -1, 0.0) for k in range(len(pairs))]
    tests = np.array([t[:4] for t in listed], dtype=np.int64).reshape(-1, TEST_WIDTH)
    reach = np.array([t[4] for t in listed], dtype=np.float64)
    settings = np.array([
        lim.collision_detection_distance, lim.minimum_distance_from_collisions,  # type: ignore[attr-defined]
        lim.gain, -lim.max_separation_speed, lim.bound_relaxation,  # type: ignore[attr-defined]
        SUPPORT_BAND, SAME_POINT, NORMAL_MIN_DISTANCE,
    ])  # fmt: skip
    scratch = (np.zeros(6), np.zeros(6 * model.nv), np.zeros(24))
    rim, corners = np.ascontiguousarray(RIM_DIRECTIONS), np.ascontiguousarray(BOX_CORNERS)
    state = (lim._distances, lim._normals, lim._live_rows, lim._live_count)  # type: ignore[attr-defined]
    arrays = (pairs, tests, reach, settings, *scratch, rim, corners, G, h, model, data, *state)
    keep += arrays
    fields = dict(
        n_rows=len(h), n_pairs=len(pairs), n_tests=len(tests), ngeom=model.ngeom, start=start,
        G=address(G), h=address(h), pairs=any_address(pairs), tests=any_address(tests),
        reach=address(reach), settings=address(settings),
        distances=address(lim._distances), normals=address(lim._normals),  # type: ignore[attr-defined]
        live=any_address(lim._live_rows), count=any_address(lim._live_count),  # type: ignore[attr-defined]
        fromto=address(scratch[0]), jac=address(scratch[1]), support=address(scratch[2]),
        xpos=address(data.geom_xpos), xmat=address(data.geom_xmat),
        size=address(model.geom_size), rim=address(rim), corners=address(corners),
    )  # fmt: skip
    return np.array([fields[name] for name in LIMIT_FIELDS], dtype=np.int64)


def rebind(record: np.ndarray, data: mujoco.MjData) -> None:
    """The record on another ``MjData`` of the same model (its geom poses)."""
    record[L.xpos] = address(data.geom_xpos)
    record[L.xmat] = address(data.geom_xmat)


# -- the rows -----------------------------------------------------------------------------


@njit(cache=True)
def limit_rows(fns: np.ndarray, model: int, data: int, rec: np.ndarray, dt: float, nv: int) -> int:
    """Write one collision limit's rows for a tick of ``dt`` s, its distances, normals
    and live rows (the reference's order); returns how many rows are live, or −1 when
    a bound is NaN or −inf (the reference then names the limit)."""
    n_rows, n_pairs, n_tests = rec[L.n_rows], rec[L.n_pairs], rec[L.n_tests]
    G, h = view(rec[L.G], n_rows * nv), view(rec[L.h], n_rows)
    G[:] = 0.0
    h[:] = np.inf
    pairs = int64_shaped(rec[L.pairs], (n_pairs, PAIR_WIDTH))
    tests = int64_shaped(rec[L.tests], (n_tests, TEST_WIDTH))
    reach, st = view(rec[L.reach], n_tests), view(rec[L.settings], len(SETTINGS))
    distances = view(rec[L.distances], n_pairs)
    distances[:] = np.inf
    live = int64_view(rec[L.live], n_rows)
    xpos, xmat = view(rec[L.xpos], 3 * rec[L.ngeom]), view(rec[L.xmat], 9 * rec[L.ngeom])
    fromto = view(rec[L.fromto], 6)
    distmax, d_s, rate = st[S.distmax], st[S.d_s], st[S.gain] / dt
    n_live = 0
    for t in range(n_tests):
        if not _near(tests[t], reach[t], xpos, xmat):
            continue
        k = tests[t, T.pair]
        p = pairs[k]
        d = call_ppiidp(fns[Fn.geom_distance], model, data, p[Q.g1], p[Q.g2], distmax,
                        rec[L.fromto])  # fmt: skip
        if d >= distmax:
            continue
        distances[k] = d
        plane = p[Q.plane]
        if plane >= 0:  # the plane's normal, exact at any depth
            sign, z = float(p[Q.sign]), 9 * plane  # its geom_xmat row: z is 2, 5, 8
            n0, n1, n2 = sign * xmat[z + 2], sign * xmat[z + 5], sign * xmat[z + 8]
        else:
            n0, n1, n2 = _witness_normal(rec, k, d, fromto, xpos, p, st[S.normal_min])
        _gradient(fns, model, data, rec, p, rec[L.fromto], rec[L.fromto] + 24, n0, n1, n2,
                  rec[L.G] + 8 * k * nv, nv)  # fmt: skip
        h[k] = _bound(rate, d, st)
        live[n_live] = k
        n_live += 1
        if p[Q.count] > 0 and d - d_s <= st[S.band]:
            n_live = _support_rows(fns, model, data, rec, p, d, (n0, n1, n2), rate, st, nv, n_live)
    int64_view(rec[L.count], 1)[0] = n_live
    for r in range(n_rows):
        if not h[r] > -np.inf:  # NaN or −inf
            return -1
    return n_live


@njit(cache=True, inline="always")
def _bound(rate: float, d: float, st: np.ndarray) -> float:
    """``max(γ (d − d_s)/dt, −v_sep) + r`` (m/s)."""
    bound = rate * (d - st[S.d_s])
    return (bound if bound >= st[S.cap] else st[S.cap]) + st[S.relaxation]


@njit(cache=True)
def _near(test: np.ndarray, reach: float, xpos: np.ndarray, xmat: np.ndarray) -> bool:
    """Whether a broad-phase test lets its pair through (``BroadPhase.candidates``)."""
    kind, a, b = test[T.kind], 3 * test[T.a], 3 * test[T.b]
    if kind == 0:
        return True
    if kind == 1:
        dx, dy, dz = xpos[a] - xpos[b], xpos[a + 1] - xpos[b + 1], xpos[a + 2] - xpos[b + 2]
        return dx * dx + dy * dy + dz * dz <= reach
    z = 3 * a  # the plane's geom_xmat row: its z axis is entries 2, 5, 8
    nx, ny, nz = xmat[z + 2], xmat[z + 5], xmat[z + 8]
    ox, oy, oz = xpos[a], xpos[a + 1], xpos[a + 2]
    return nx * (xpos[b] - ox) + ny * (xpos[b + 1] - oy) + nz * (xpos[b + 2] - oz) <= reach


@njit(cache=True)
def _witness_normal(
    rec: np.ndarray, k: int, d: float, f: np.ndarray, xpos: np.ndarray, p: np.ndarray,
    normal_min: float,
) -> tuple[float, float, float]:  # fmt: skip
    """Pair ``k``'s unit normal from the witness points ``f`` (``_witness_normal`` of
    the reference): ``(p2 − p1)/d``; the pair's last one within ``normal_min`` of
    contact, or, on a first tick, the direction between the geoms' centres."""
    normals = view(rec[L.normals] + 32 * k, 4)
    if abs(d) >= normal_min:
        inv = 1.0 / d
        n0, n1, n2 = (f[3] - f[0]) * inv, (f[4] - f[1]) * inv, (f[5] - f[2]) * inv
        normals[0], normals[1], normals[2], normals[3] = 1.0, n0, n1, n2
        return n0, n1, n2
    if normals[0] != 0.0:
        return normals[1], normals[2], normals[3]
    a, b = 3 * p[Q.g1], 3 * p[Q.g2]
    g0, g1, g2 = xpos[b] - xpos[a], xpos[b + 1] - xpos[a + 1], xpos[b + 2] - xpos[a + 2]
    length = math.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
    if length == 0.0:
        return 0.0, 0.0, 1.0
    return g0 / length, g1 / length, g2 / length


@njit(cache=True)
def _gradient(
    fns: np.ndarray, model: int, data: int, rec: np.ndarray, p: np.ndarray, p1: int,
    p2: int, n0: float, n1: float, n2: float, row_at: int, nv: int,
) -> None:  # fmt: skip
    """``row = n̂ᵀ (J1 − J2)`` at the points ``p1`` (on geom 1) and ``p2`` (on geom 2),
    addresses of 3 floats (``_write_gradient`` of the reference)."""
    jac1, jac2 = rec[L.jac], rec[L.jac] + 24 * nv
    at = fns[Fn.jac]
    J1, J2 = view(jac1, 3 * nv), view(jac2, 3 * nv)
    if p[Q.moves1] != 0:
        call_pppppi(at, model, data, jac1, 0, p1, p[Q.body1])
        J = J1
        if p[Q.moves2] != 0:
            call_pppppi(at, model, data, jac2, 0, p2, p[Q.body2])
            for i in range(3 * nv):
                J1[i] -= J2[i]
    else:
        call_pppppi(at, model, data, jac2, 0, p2, p[Q.body2])
        J = J2
        n0, n1, n2 = -n0, -n1, -n2
    row = view(row_at, nv)
    for j in range(nv):
        row[j] = n0 * J[j] + n1 * J[nv + j] + n2 * J[2 * nv + j]


@njit(cache=True)
def _support_points(rec: np.ndarray, p: np.ndarray, z: tuple, out: np.ndarray) -> int:
    """The flat pair's support points into ``out`` (8 × 3), as ``support_points``
    computes them; returns their count."""
    geom, kind = p[Q.geom], p[Q.kind]
    size = view(rec[L.size] + 24 * geom, 3)
    x, R = view(rec[L.xpos] + 24 * geom, 3), view(rec[L.xmat] + 72 * geom, 9)
    if kind in (_CAPSULE, _CYLINDER):
        r, half = size[0], size[1]
        for i in range(3):
            up, down = x[i] + half * R[3 * i + 2], x[i] - half * R[3 * i + 2]
            if kind == _CAPSULE:
                out[0, i], out[1, i] = up - r * z[i], down - r * z[i]
                continue
            rim = view(rec[L.rim], 6)
            for a in range(3):
                w = r * (R[3 * i] * rim[a] + R[3 * i + 1] * rim[3 + a])
                out[a, i], out[3 + a, i] = up + w, down + w
        return 2 if kind == _CAPSULE else 6
    corners = view(rec[L.corners], 24)
    for c in range(8):
        s0, s1 = corners[3 * c] * size[0], corners[3 * c + 1] * size[1]
        s2 = corners[3 * c + 2] * size[2]
        for i in range(3):
            out[c, i] = x[i] + (s0 * R[3 * i] + s1 * R[3 * i + 1] + s2 * R[3 * i + 2])
    return 8


@njit(cache=True)
def _support_rows(
    fns: np.ndarray, model: int, data: int, rec: np.ndarray, p: np.ndarray, d: float,
    n: tuple, rate: float, st: np.ndarray, nv: int, n_live: int,
) -> int:  # fmt: skip
    """A flat pair's support rows (``_support_rows`` of the reference): a row per point
    within the band of the deepest, closer than d_i, not the witness point; returns
    the new count of live rows."""
    plane = p[Q.plane]
    plane_first = plane == p[Q.g1]
    xpos, xmat = view(rec[L.xpos], 3 * rec[L.ngeom]), view(rec[L.xmat], 9 * rec[L.ngeom])
    z = (xmat[9 * plane + 2], xmat[9 * plane + 5], xmat[9 * plane + 8])
    support = shaped(rec[L.support], (8, 3))
    count = _support_points(rec, p, z, support)
    fromto = view(rec[L.fromto], 6)
    w = 3 if plane_first else 0  # the witness point on the geom
    o0, o1, o2 = xpos[3 * plane], xpos[3 * plane + 1], xpos[3 * plane + 2]
    h, live = view(rec[L.h], rec[L.n_rows]), int64_view(rec[L.live], rec[L.n_rows])
    pts = np.empty(6)  # p1, p2 of a support row
    same2 = st[S.same_point] * st[S.same_point]
    for i in range(count):
        s0, s1, s2 = support[i, 0], support[i, 1], support[i, 2]
        dp = z[0] * (s0 - o0) + z[1] * (s1 - o1)
        dp += z[2] * (s2 - o2)
        e0, e1, e2 = s0 - fromto[w], s1 - fromto[w + 1], s2 - fromto[w + 2]
        if dp >= st[S.distmax] or dp - d > st[S.band] or not e0 * e0 + e1 * e1 + e2 * e2 > same2:
            continue
        foot, point = (0, 3) if plane_first else (3, 0)
        pts[point], pts[point + 1], pts[point + 2] = s0, s1, s2
        pts[foot], pts[foot + 1], pts[foot + 2] = s0 - dp * z[0], s1 - dp * z[1], s2 - dp * z[2]
        row = p[Q.first] + i
        at = pts.ctypes.data
        _gradient(fns, model, data, rec, p, at, at + 24, n[0], n[1], n[2],
                  rec[L.G] + 8 * row * nv, nv)  # fmt: skip
        h[row] = _bound(rate, dp, st)
        live[n_live] = row
        n_live += 1
    return n_live

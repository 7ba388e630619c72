r"""Collision avoidance: one velocity-damper row per geom pair, :math:`-\dot d \le h`.

For a pair of geoms at signed distance :math:`d(q)` (m; negative when they penetrate)
the row keeps :math:`d` from falling below a safety distance :math:`d_s` once it is
closer than the detection distance :math:`d_i`. Its gradient comes from MuJoCo: the
witness points :math:`p_1, p_2` of ``mj_geomDistance``, their Jacobians ``mj_jac``, and
the unit normal :math:`\hat n` along which :math:`d` grows — the subtle part, because the
witness points cross when the geoms penetrate (see :class:`CollisionAvoidanceLimit`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from ..configuration import Configuration
from ..exceptions import InvalidValueError
from ..validation import check_scalar, is_real_number
from .base import check_model
from .collision_pairs import GeomPairs, _build_pairs, _geom_name, _pair_record, collision_pairs
from .rows import RowLimit, write_inactive

__all__ = ["CollisionAvoidanceLimit", "collision_pairs"]
# Below this |d| (m) the witness points (p2 - p1 = d·n) are too close to give a normal
# to 1e-6; the pair's previous normal is used instead.
_NORMAL_MIN_DISTANCE = 1e-10


# -- the limit ----------------------------------------------------------------------------


class CollisionAvoidanceLimit(RowLimit):
    r"""Keep geom pairs at least ``minimum_distance_from_collisions`` apart.

    For each pair closer than the detection distance :math:`d_i` this tick, one row

    .. math::

        -\dot d(\dot q) \le \gamma\,\frac{d - d_s}{\Delta t} + r,
        \qquad \dot d(\dot q) = \hat n^\top (J_2 - J_1)\,\dot q,

    (m/s) with :math:`d` the signed distance of ``mj_geomDistance`` (m), :math:`d_s`
    = ``minimum_distance_from_collisions``, :math:`\gamma` = ``gain``, :math:`r` =
    ``bound_relaxation`` and :math:`J_1, J_2` the translational Jacobians (``mj_jac``)
    of the witness points :math:`p_1` (on geom 1) and :math:`p_2` (on geom 2). It is the
    velocity damper :math:`\dot d \ge -\xi\,(d - d_s)/(d_i - d_s)` of Faverjon and
    Tournassoud with :math:`\xi = \gamma\,(d_i - d_s)/\Delta t`: at most the fraction
    :math:`\gamma` of the remaining gap :math:`d - d_s` is closed per tick, so
    :math:`d - d_s` shrinks geometrically and :math:`d` stops at :math:`d_s`.
    A pair at :math:`d \ge d_i` writes an inactive row (zeros, :math:`h = +\infty`).

    **The normal.** :math:`\hat n` is the direction in which :math:`d` grows when geom 2
    moves away from geom 1, so the row is the true derivative of :math:`d(q)` on both
    sides of contact. MuJoCo writes the witness points as :math:`p_{1,2} = c \mp
    \tfrac12 d\,\hat n` about a contact point :math:`c`: when the geoms penetrate
    (:math:`d < 0`) they cross, and :math:`p_2 - p_1` points *against* :math:`\hat n`.
    The limit therefore takes :math:`\hat n = (p_2 - p_1)/d`, which has the right sign
    for either sign of :math:`d`; for a plane, :math:`\hat n` is the plane's normal
    (its z axis, negated when the plane is geom 2), exact at any depth. Within
    :math:`|d| < 10^{-10}` m, where :math:`p_1 \approx p_2`, the pair's previous normal
    is used (the direction between the geoms' centres on a first tick).
    ``tests/limits/test_collision.py`` checks the row against finite differences of
    ``mj_geomDistance``, separated and penetrating.

    **Inside the safety distance.** For :math:`d < d_s` the same formula gives a
    negative bound, a demanded separation speed :math:`\gamma (d_s - d)/\Delta t`: a
    pair that starts in penetration is pushed out, not merely kept from going deeper
    (mink's limit writes :math:`h = r` there, which holds a penetration but never
    undoes one), and :math:`d_s` attracts from both sides. The demand is capped at
    ``max_separation_speed`` :math:`v_{\mathrm{sep}}`, so that a deep penetration asks
    for a speed the joints can give (10 mm deep, with the defaults and a 2 ms tick, would
    otherwise ask for 6.4 m/s) and the QP stays feasible beside speed limits:

    .. math::

        h = \max\!\left(\gamma\,\frac{d - d_s}{\Delta t},\ -v_{\mathrm{sep}}\right) + r.

    **Flat contacts.** Where a flat face or a straight edge meets the other geom (a
    cylinder lying on the floor, a box face, a capsule parallel to a plane), :math:`d`
    is the minimum of several smooth distances and one row holds the deepest point
    only: within a tick the QP can lower another point of the face, at up to what the
    joint speeds allow. The next tick that point is the deepest and the row pushes it
    back, so the pair stays near :math:`d_s` — if the push-out may be faster than the
    sinking. A UR5e wrist pressed onto the floor (task gains 5 to 100 /s) ratcheted
    55 mm into it with :math:`v_{\mathrm{sep}} = 0.1` m/s and stayed within 0.9 mm of
    :math:`d_s` from 0.25 m/s on; the default is twice that.

    **Units.** Bounds are speeds (m/s) on :math:`\dot q`. ``mink.solve_ik`` solves for
    :math:`\Delta q = \dot q\,\Delta t` with the same :math:`h`, so the same arguments
    there allow an approach :math:`1/\Delta t` times faster than written here.

    Args:
        model: MuJoCo model.
        geom_pairs: Pairs of geom groups ``(group_a, group_b)``; a group is a sequence of
            geom names or ids (a bare name or id is a group of one). Every geom of
            ``group_a`` is paired with every geom of ``group_b``; a pair is dropped when
            the two geoms are on the same body (or bodies welded together), on parent
            and child bodies, on bodies excluded by ``<contact><exclude>``, on bodies no
            joint moves (two mocap bodies: a zero row could not separate them), or fail
            MuJoCo's contype/conaffinity test (mink's rules, and the ``<exclude>``
            mink does not read); ``(a, b)`` and ``(b, a)`` count once.
            :func:`collision_pairs` lists every pair of a model that can collide.
        gain: :math:`\gamma \in (0, 1]`, the fraction of the gap :math:`d - d_s` that
            may close per tick.
        minimum_distance_from_collisions: :math:`d_s` (m; negative allows that much
            penetration).
        collision_detection_distance: :math:`d_i \ge d_s` (m): rows are active below it
            (also ``mj_geomDistance``'s ``distmax``).
        bound_relaxation: :math:`r` (m/s), added to every active bound.
        broadphase: Skip ``mj_geomDistance`` for pairs whose bounding spheres (for a
            plane: the other geom's bounding sphere and the plane's half-space) are
            farther apart than :math:`d_i`; the rows are the same either way.
        max_separation_speed: :math:`v_{\mathrm{sep}} > 0` (m/s; ``math.inf`` for no
            cap), the fastest separation demanded from a pair inside :math:`d_s`.
            Keep it above the speed at which a link can sink at a flat contact in one
            tick (see above), below what the joints can give.
        name: Label of the limit; rows are named ``"<name>: <geom>–<geom>"``.

    Attributes:
        geom_id_pairs: The pairs, ``(geom1, geom2)`` ids, one per row.
        distances: The signed distance of each pair at the last tick (m), ``+inf`` for
            a pair at :math:`d_i` or beyond (inactive); overwritten every tick.

    Raises:
        InvalidFrameError: a geom name is not in the model (the valid names listed).
        InvalidValueError: a bad number, a bad geom id, or no pair left after filtering.
    """

    finite_rows = True  # unit normals times MuJoCo Jacobians

    def __init__(
        self,
        model: mujoco.MjModel,
        geom_pairs: GeomPairs,
        gain: float = 0.85,
        minimum_distance_from_collisions: float = 0.005,
        collision_detection_distance: float = 0.01,
        bound_relaxation: float = 0.0,
        broadphase: bool = True,
        *,
        max_separation_speed: float = 0.5,
        name: str = "collision",
    ):
        self.gain = _check_gain(gain)
        self.minimum_distance_from_collisions = check_scalar(
            minimum_distance_from_collisions, "minimum_distance_from_collisions", minimum=-math.inf
        )
        self.collision_detection_distance = check_scalar(
            collision_detection_distance, "collision_detection_distance", minimum=-math.inf
        )
        if self.collision_detection_distance < self.minimum_distance_from_collisions:
            raise InvalidValueError(
                f"collision_detection_distance ({collision_detection_distance!r} m) must be "
                f">= minimum_distance_from_collisions ({minimum_distance_from_collisions!r} m)"
            )
        self.bound_relaxation = check_scalar(
            bound_relaxation, "bound_relaxation", minimum=-math.inf
        )
        self.max_separation_speed = _check_speed(max_separation_speed)
        if not isinstance(broadphase, bool | np.bool_):
            raise InvalidValueError(f"broadphase must be True or False, got {broadphase!r}")
        self.broadphase = bool(broadphase)
        if not isinstance(name, str):
            raise InvalidValueError(f"name must be a string, got {name!r}")
        self.name = name

        self._nv = model.nv
        self._ngeom = model.ngeom
        self.geom_id_pairs = _build_pairs(model, geom_pairs)
        self._pairs = [_pair_record(model, g1, g2) for g1, g2 in self.geom_id_pairs]
        self._planes = sorted({pair.plane for pair in self._pairs if pair.plane >= 0})
        self._viewed: mujoco.MjData | None = None
        self._view_arrays: tuple[np.ndarray, list[np.ndarray]] = (np.empty(0), [])
        self._names = [
            f"{name}: {_geom_name(model, g1)}–{_geom_name(model, g2)}"
            for g1, g2 in self.geom_id_pairs
        ]
        n = len(self._pairs)
        self.distances = np.full(n, np.inf)
        # Per-tick buffers: the witness points, one Jacobian per geom, each pair's normal.
        self._fromto = np.zeros(6)
        self._p1, self._p2 = self._fromto[:3], self._fromto[3:]
        self._jac1 = np.zeros((3, model.nv))
        self._jac2 = np.zeros((3, model.nv))
        self._normal = np.zeros(3)
        self._last_normals: list[tuple[float, float, float] | None] = [None] * n
        self._init_broadphase(model)

    # -- RowLimit ----------------------------------------------------------------------

    def bind(self, model: mujoco.MjModel) -> None:
        """Refuse a model of another size (degrees of freedom or geoms)."""
        check_model(self, self._nv, model)  # type: ignore[arg-type]
        if model.ngeom != self._ngeom:
            raise InvalidValueError(
                f"{type(self).__name__} was built for ngeom={self._ngeom}, "
                f"the model has ngeom={model.ngeom}"
            )

    def reset(self) -> None:
        """Forget the pairs' last normals (used only while two geoms touch, |d| < 1e-10
        m) and distances."""
        self._last_normals = [None] * len(self._pairs)
        self.distances.fill(np.inf)

    def num_rows(self, model: mujoco.MjModel) -> int:
        """One row per geom pair."""
        return len(self._pairs)

    def row_names(self) -> list[str]:
        """``"<name>: <geom1>–<geom2>"`` per pair (``geom<id>`` for an unnamed geom)."""
        return list(self._names)

    def compute_rows(
        self,
        configuration: Configuration,
        dt: float,
        qdot_prev: np.ndarray,
        G: np.ndarray,
        h: np.ndarray,
    ) -> None:
        """Write one row per pair: the damper row if :math:`d < d_i`, else inactive."""
        model, data = configuration.model, configuration.data
        write_inactive(G, h)
        distances = self.distances
        distances.fill(np.inf)
        distmax = self.collision_detection_distance
        d_s = self.minimum_distance_from_collisions
        rate = self.gain / dt  # 1/s
        cap = -self.max_separation_speed
        relaxation = self.bound_relaxation
        fromto, p1, p2 = self._fromto, self._p1, self._p2
        jac1, jac2, normal = self._jac1, self._jac2, self._normal
        pairs = self._pairs
        plane_normals = self._plane_normals(data)
        for k in self._candidates(data, plane_normals):
            g1, g2, body1, body2, moves1, moves2, plane, plane_sign = pairs[k]
            d = mujoco.mj_geomDistance(model, data, g1, g2, distmax, fromto)
            if d >= distmax:
                continue
            distances[k] = d
            # n̂: the direction, from geom 1 to geom 2, in which d grows.
            if plane >= 0:  # the plane's normal, exact at any depth
                nx, ny, nz = plane_normals[plane]
                n0, n1, n2 = plane_sign * nx, plane_sign * ny, plane_sign * nz
            else:
                n0, n1, n2 = self._witness_normal(k, d, data, g1, g2)
            # G_k = -ḋ/q̇ = n̂ᵀ (J1 - J2); a body that no joint moves has J = 0.
            if moves1:
                mujoco.mj_jac(model, data, jac1, None, p1, body1)
                jac = jac1
                if moves2:
                    mujoco.mj_jac(model, data, jac2, None, p2, body2)
                    jac1 -= jac2
            else:  # geom 2 moves (a pair that no joint moves is never made)
                mujoco.mj_jac(model, data, jac2, None, p2, body2)
                jac = jac2
                n0, n1, n2 = -n0, -n1, -n2
            normal[0], normal[1], normal[2] = n0, n1, n2
            np.dot(normal, jac, out=G[k])
            bound = rate * (d - d_s)
            h[k] = (bound if bound >= cap else cap) + relaxation

    # -- the normal ----------------------------------------------------------------------

    def _plane_normals(self, data: mujoco.MjData) -> dict[int, tuple[float, float, float]]:
        """This tick's normal (the z axis) of every plane in the pairs, by geom id."""
        normals = {}
        for plane, xmat in zip(self._planes, self._views(data)[1]):
            z = xmat.tolist()  # row-major: the z axis is entries 2, 5, 8
            normals[plane] = (z[2], z[5], z[8])
        return normals

    def _views(self, data: mujoco.MjData) -> tuple[np.ndarray, list[np.ndarray]]:
        """Views of ``data`` read every tick: ``geom_xpos`` flat, each plane's
        ``geom_xmat`` row (made once per MjData: a tick reads them as floats)."""
        if self._viewed is not data:
            self._viewed = data
            self._view_arrays = (
                data.geom_xpos.reshape(-1),
                [data.geom_xmat[p] for p in self._planes],
            )
        return self._view_arrays

    def _witness_normal(
        self, k: int, d: float, data: mujoco.MjData, g1: int, g2: int
    ) -> tuple[float, float, float]:
        """Pair ``k``'s unit normal n̂ (two geoms without a plane) from this tick's
        witness points in ``self._fromto``."""
        if abs(d) >= _NORMAL_MIN_DISTANCE:
            # p2 - p1 = d·n̂ on both sides of contact: divide by d, not by |p2 - p1|.
            f = self._fromto.tolist()
            inv = 1.0 / d
            n = ((f[3] - f[0]) * inv, (f[4] - f[1]) * inv, (f[5] - f[2]) * inv)
            self._last_normals[k] = n
            return n
        last = self._last_normals[k]
        if last is not None:
            return last
        # First tick, touching: the direction between the centres (for convex geoms it
        # makes an acute angle with the true normal).
        a, b = data.geom_xpos[g1].tolist(), data.geom_xpos[g2].tolist()
        gap = (b[0] - a[0], b[1] - a[1], b[2] - a[2])
        length = math.sqrt(gap[0] ** 2 + gap[1] ** 2 + gap[2] ** 2)
        if length == 0.0:
            return 0.0, 0.0, 1.0
        return gap[0] / length, gap[1] / length, gap[2] / length

    # -- broadphase ----------------------------------------------------------------------

    def _init_broadphase(self, model: mujoco.MjModel) -> None:
        """Sort the pairs for the broadphase: sphere–sphere, plane–sphere, always tested.

        A pair of bounded geoms (``geom_rbound > 0``: a sphere of that radius about
        ``geom_xpos`` holds the geom) is out of reach when the centres are more than
        ``r1 + r2 + d_i`` apart; a plane and a bounded geom when the geom's centre is
        more than ``r + d_i`` above the plane (a plane is infinite in MuJoCo's
        collisions). Anything else (an unbounded geom: a height field, two planes) is
        always tested.
        """
        rbound = model.geom_rbound
        reach = self.collision_detection_distance
        self._sphere_tests: list[tuple[int, int, int, float]] = []
        by_plane: dict[int, list[tuple[int, int, float]]] = {}
        self._always: list[int] = []
        for k, pair in enumerate(self._pairs):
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

    def _candidates(
        self, data: mujoco.MjData, plane_normals: dict[int, tuple[float, float, float]]
    ) -> Sequence[int]:
        """Indices of the pairs that may be closer than d_i (all of them without the
        broadphase). Plain floats: for tens of pairs, cheaper than NumPy calls."""
        if not self.broadphase:
            return range(len(self._pairs))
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


# -- construction helpers -------------------------------------------------------------------


def _check_gain(gain: object) -> float:
    if not is_real_number(gain) or not 0.0 < float(gain) <= 1.0:  # type: ignore[arg-type]
        raise InvalidValueError(f"gain must be a number in (0, 1], got {gain!r}")
    return float(gain)  # type: ignore[arg-type]


def _check_speed(speed: object) -> float:
    if not is_real_number(speed) or not float(speed) > 0.0:  # type: ignore[arg-type]
        raise InvalidValueError(
            f"max_separation_speed must be a number > 0 m/s (inf: no cap), got {speed!r}"
        )
    return float(speed)  # type: ignore[arg-type]

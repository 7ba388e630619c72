r"""Collision avoidance: one velocity-damper row per geom pair, :math:`-\dot d \le h`.

For a pair of geoms at signed distance :math:`d(q)` (m; negative when they penetrate)
the row keeps :math:`d` from falling below a safety distance :math:`d_s` once it is
closer than the detection distance :math:`d_i`. Its gradient comes from MuJoCo: the
witness points :math:`p_1, p_2` of ``mj_geomDistance``, their Jacobians ``mj_jac``, and
the unit normal :math:`\hat n` along which :math:`d` grows — the subtle part, because the
witness points cross when the geoms penetrate (see :class:`CollisionAvoidanceLimit`).
The rows of a pair stay in one module — the damper row, its normal, and the
support-point rows of a flat pair (one geom resting on a plane) — because they share
one gradient, one bound and the per-tick state of the pair. The pairs' records are
:mod:`.collision_pairs`, the broad phase :mod:`.broadphase`, the support points of a
flat pair's geom :mod:`.flat_pairs`.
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
from .broadphase import BroadPhase
from .collision_pairs import (
    GeomPairs,
    PairRecord,
    collision_pairs,
    geom_name,
    pair_record,
    resolve_geom_pairs,
)
from .flat_pairs import (
    MAX_SUPPORT_POINTS,
    SUPPORT_BAND,
    support_count,
    support_points,
    support_rows,
)
from .rows import RowLimit, write_inactive

__all__ = ["CollisionAvoidanceLimit", "collision_pairs"]
NORMAL_MIN_DISTANCE = 1e-10
"""Below this |d| (m) the witness points (p2 − p1 = d·n̂) are too close to give a
normal to 1e-6; the pair's previous normal is used instead."""
SAME_POINT = 1e-3
"""A support point this close (m) to the witness point is the pair's own row."""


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
    sinking: with too low a cap :math:`v_{\mathrm{sep}}` a link pressed onto the floor
    ratchets into it tick by tick. The default 0.5 m/s keeps a wrist that a position
    task pulls under the floor within 1 mm of :math:`d_s`
    (``tests/limits/test_collision.py``).

    A pair of a plane and a capsule, cylinder or box (a **flat pair**) therefore has
    **support rows** besides its own: one per support point of the geom — a capsule's
    two end caps at their lowest point, a cylinder's two rims at three fixed angles
    each, a box's eight corners — with the same damper on the point's own distance to
    the plane. The distance is the minimum over these smooth pieces (a cylinder's rim
    between its samples is the pair's own row), so every support row holds whenever the
    pair does: exact, never stricter. With them the QP sees every side of the face at
    once and can no longer rock it from one point onto another each tick (a disk on
    its rim, a box between corners): a wrist held against the floor by a position task
    otherwise flips its command between the speed limits on every tick. The rows are
    written while the pair is within ``SUPPORT_BAND`` of d_s, for the points within
    ``SUPPORT_BAND`` of the deepest, other than the witness point itself.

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
            :func:`~qpik.limits.collision_pairs` lists every pair of a model that can collide.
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
        geom_id_pairs: The pairs, ``(geom1, geom2)`` ids, in the order of the first
            rows (one per pair).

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
        self.minimum_distance_from_collisions, self._d_i = _check_distances(
            minimum_distance_from_collisions, collision_detection_distance
        )
        self.bound_relaxation = check_scalar(
            bound_relaxation, "bound_relaxation", minimum=-math.inf
        )
        self.max_separation_speed = _check_speed(max_separation_speed)
        self.broadphase = _check_flag(broadphase)
        self.name = _check_name(name)

        self._nv = model.nv
        self._ngeom = model.ngeom
        self._geom_type = model.geom_type.copy()  # the rows' layout depends on them
        self._geom_type.setflags(write=False)
        self.geom_id_pairs = resolve_geom_pairs(model, geom_pairs)
        self._pairs = [pair_record(model, g1, g2) for g1, g2 in self.geom_id_pairs]
        self._names = _row_names(model, name, self.geom_id_pairs, self._pairs)
        n = len(self._pairs)
        self._distances = np.full(n, np.inf)
        # Flat pairs (a plane and a capsule, cylinder or box): their support rows
        # follow the n first rows, as many per pair as its geom has support points.
        self._flat, self._num_rows = support_rows(model, self._pairs, n)
        # The state kept between ticks, in arrays that the compiled rows write too: the
        # rows written on the last tick (the first _live_count[0] of _live_rows), and
        # per pair its last witness normal, [1, nx, ny, nz] (or [0, ...]: none yet).
        self._live_rows = np.zeros(self._num_rows, dtype=np.int64)
        self._live_count = np.zeros(1, dtype=np.int64)
        self._normals = np.zeros((n, 4))
        # Per-tick buffers: the witness points, one Jacobian per geom, each pair's normal.
        self._fromto = np.zeros(6)
        self._p1, self._p2 = self._fromto[:3], self._fromto[3:]
        self._jac1 = np.zeros((3, model.nv))
        self._jac2 = np.zeros((3, model.nv))
        self._normal = np.zeros(3)
        self._support = np.zeros((MAX_SUPPORT_POINTS, 3))
        self._second_pts = (np.zeros(3), np.zeros(3))  # a support row's p1, p2 (world)
        self._dt = 1.0
        self._rbound = model.geom_rbound.copy()
        self._broadphase = BroadPhase(self._rbound, self._pairs, self._d_i)
        self._all_pairs = range(len(self._pairs))

    @property
    def distances(self) -> np.ndarray:
        """The signed distance of each pair at the last tick (m), ``+inf`` for a pair at
        :math:`d_i` or beyond (inactive), in the order of ``geom_id_pairs``.

        One array, overwritten at every tick (the compiled tick writes into it too).
        """
        return self._distances

    @property
    def collision_detection_distance(self) -> float:
        """The detection distance d_i (m), below which a pair's row is active.

        Set it to a number at least ``minimum_distance_from_collisions``: the broad
        phase is made again for the new reach.
        """
        return self._d_i

    @collision_detection_distance.setter
    def collision_detection_distance(self, value: float) -> None:
        _, self._d_i = _check_distances(self.minimum_distance_from_collisions, value)
        self._broadphase = BroadPhase(self._rbound, self._pairs, self._d_i)

    # -- RowLimit ----------------------------------------------------------------------

    def bind(self, model: mujoco.MjModel) -> None:
        """Refuse a model of another size (degrees of freedom or geoms) or with other
        geom types (a flat pair's support rows are laid out by them)."""
        check_model(self, self._nv, model)  # type: ignore[arg-type]
        if model.ngeom != self._ngeom:
            raise InvalidValueError(
                f"{type(self).__name__} was built for ngeom={self._ngeom}, "
                f"the model has ngeom={model.ngeom}"
            )
        if not np.array_equal(model.geom_type, self._geom_type):
            g = int(np.flatnonzero(model.geom_type != self._geom_type)[0])
            built, given = (_type_name(t[g]) for t in (self._geom_type, model.geom_type))
            raise InvalidValueError(
                f"{type(self).__name__} was built for a model whose geom "
                f"{geom_name(model, g)} is a {built}; in this model it is a {given}"
            )

    def reset(self) -> None:
        """Forget the pairs' last normals (used only while two geoms touch, ``|d| < 1e-10``
        m) and distances."""
        self._normals.fill(0.0)
        self.distances.fill(np.inf)
        self._live_count[0] = 0

    def num_rows(self, model: mujoco.MjModel) -> int:
        """One row per geom pair, then the flat pairs' support rows."""
        return self._num_rows

    def live_rows(self) -> list[int]:
        """The rows the last tick wrote: the pairs within the detection distance and
        their support rows (the others are inactive)."""
        return self._live_rows[: self._live_count[0]].tolist()

    def row_names(self) -> list[str]:
        """``"<name>: <geom1>–<geom2>"`` per pair (``geom<id>`` for an unnamed geom),
        then ``"… (point i)"`` per support row of a flat pair."""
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
        live: list[int] = []
        distances = self.distances
        distances.fill(np.inf)
        distmax = self.collision_detection_distance
        d_s = self.minimum_distance_from_collisions
        rate = self.gain / dt  # 1/s
        cap = -self.max_separation_speed
        relaxation = self.bound_relaxation
        fromto, p1, p2 = self._fromto, self._p1, self._p2
        pairs = self._pairs
        broadphase = self._broadphase
        plane_normals = broadphase.plane_normals(data)
        self._dt = dt
        candidates = (
            broadphase.candidates(data, plane_normals) if self.broadphase else self._all_pairs
        )
        for k in candidates:
            g1, g2, _, _, _, _, plane, plane_sign = pairs[k]
            d = mujoco.mj_geomDistance(model, data, g1, g2, distmax, fromto)
            if d >= distmax:
                continue
            distances[k] = d
            # n̂: the direction, from geom 1 to geom 2, in which d grows.
            if plane >= 0:  # the plane's normal, exact at any depth
                z = plane_normals[plane]
                n = (plane_sign * z[0], plane_sign * z[1], plane_sign * z[2])
            else:
                n = self._witness_normal(k, d, data, g1, g2)
            self._write_gradient(model, data, pairs[k], p1, p2, n, G[k])
            bound = rate * (d - d_s)
            h[k] = (bound if bound >= cap else cap) + relaxation
            live.append(k)
            if k in self._flat and d - d_s <= SUPPORT_BAND:
                self._support_rows(k, model, data, z, n, d, G, h, live)
        self._live_rows[: len(live)] = live
        self._live_count[0] = len(live)

    def _write_gradient(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        pair: PairRecord,
        p1: np.ndarray,
        p2: np.ndarray,
        n: tuple[float, float, float],
        row: np.ndarray,
    ) -> None:
        """``row = -ḋ/q̇ = n̂ᵀ (J1 - J2)``: the translational Jacobians at ``p1`` (on geom 1)
        and ``p2`` (on geom 2); a body that no joint moves has J = 0."""
        jac1, jac2, normal = self._jac1, self._jac2, self._normal
        n0, n1, n2 = n
        if pair.moves1:
            mujoco.mj_jac(model, data, jac1, None, p1, pair.body1)
            jac = jac1
            if pair.moves2:
                mujoco.mj_jac(model, data, jac2, None, p2, pair.body2)
                jac1 -= jac2
        else:  # geom 2 moves (a pair that no joint moves is never made)
            mujoco.mj_jac(model, data, jac2, None, p2, pair.body2)
            jac = jac2
            n0, n1, n2 = -n0, -n1, -n2
        normal[0], normal[1], normal[2] = n0, n1, n2
        np.dot(normal, jac, out=row)

    # -- the support points of a flat pair -----------------------------------------------

    def _support_rows(
        self,
        k: int,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        z: tuple[float, float, float],
        n: tuple[float, float, float],
        d: float,
        G: np.ndarray,
        h: np.ndarray,
        live: list[int],
    ) -> None:
        """Flat pair ``k``'s support-point rows (see the class docstring): one per point
        of the geom within ``SUPPORT_BAND`` of the deepest one, closer than d_i and not
        the witness point itself (appended to ``live``); the others stay inactive."""
        pair = self._pairs[k]
        plane_first = pair.plane == pair.geom1
        geom = pair.geom2 if plane_first else pair.geom1
        witness = self._p2 if plane_first else self._p1
        points = self._support[: support_points(model, data, geom, z, self._support)]
        plane_at = data.geom_xpos[pair.plane].tolist()
        distmax = self.collision_detection_distance
        d_s, rate = self.minimum_distance_from_collisions, self.gain / self._dt
        cap, relaxation = -self.max_separation_speed, self.bound_relaxation
        foot, point = self._second_pts if plane_first else self._second_pts[::-1]
        first = self._flat[k]
        for i, p in enumerate(points.tolist()):
            dp = z[0] * (p[0] - plane_at[0]) + z[1] * (p[1] - plane_at[1])
            dp += z[2] * (p[2] - plane_at[2])
            if dp >= distmax or dp - d > SUPPORT_BAND or not _farther(p, witness, SAME_POINT):
                continue
            point[0], point[1], point[2] = p
            foot[0], foot[1], foot[2] = p[0] - dp * z[0], p[1] - dp * z[1], p[2] - dp * z[2]
            p1, p2 = self._second_pts
            self._write_gradient(model, data, pair, p1, p2, n, G[first + i])
            bound = rate * (dp - d_s)
            h[first + i] = (bound if bound >= cap else cap) + relaxation
            live.append(first + i)

    # -- the normal ----------------------------------------------------------------------

    def _witness_normal(
        self, k: int, d: float, data: mujoco.MjData, g1: int, g2: int
    ) -> tuple[float, float, float]:
        """Pair ``k``'s unit normal n̂ (two geoms without a plane) from this tick's
        witness points in ``self._fromto``."""
        if abs(d) >= NORMAL_MIN_DISTANCE:
            # p2 - p1 = d·n̂ on both sides of contact: divide by d, not by |p2 - p1|.
            f = self._fromto.tolist()
            inv = 1.0 / d
            n = ((f[3] - f[0]) * inv, (f[4] - f[1]) * inv, (f[5] - f[2]) * inv)
            self._normals[k] = (1.0, *n)
            return n
        known, *last = self._normals[k].tolist()
        if known:
            return last[0], last[1], last[2]
        # First tick, touching: the direction between the centres (for convex geoms it
        # makes an acute angle with the true normal).
        a, b = data.geom_xpos[g1].tolist(), data.geom_xpos[g2].tolist()
        gap = (b[0] - a[0], b[1] - a[1], b[2] - a[2])
        length = math.sqrt(gap[0] ** 2 + gap[1] ** 2 + gap[2] ** 2)
        if length == 0.0:
            return 0.0, 0.0, 1.0
        return gap[0] / length, gap[1] / length, gap[2] / length


def _type_name(geom_type: int) -> str:
    """A MuJoCo geom type's name ("capsule" for ``mjGEOM_CAPSULE``)."""
    return mujoco.mjtGeom(int(geom_type)).name.removeprefix("mjGEOM_").lower()


def _farther(a: Sequence[float], b: np.ndarray, distance: float) -> bool:
    """Whether points ``a`` and ``b`` are more than ``distance`` apart."""
    dx, dy, dz = a[0] - float(b[0]), a[1] - float(b[1]), a[2] - float(b[2])
    return dx * dx + dy * dy + dz * dz > distance * distance


# -- construction helpers -------------------------------------------------------------------


def _row_names(
    model: mujoco.MjModel,
    name: str,
    geom_id_pairs: Sequence[tuple[int, int]],
    pairs: Sequence[PairRecord],
) -> list[str]:
    """``"<name>: <geom1>–<geom2>"`` per pair, then ``"… (point i)"`` per support row of
    a flat pair, in row order."""
    names = [f"{name}: {geom_name(model, g1)}–{geom_name(model, g2)}" for g1, g2 in geom_id_pairs]
    names += [
        f"{name}: {geom_name(model, g1)}–{geom_name(model, g2)} (point {i + 1})"
        for (g1, g2), pair in zip(geom_id_pairs, pairs)
        for i in range(support_count(model.geom_type, pair))
    ]
    return names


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


def _check_distances(d_s: object, d_i: object) -> tuple[float, float]:
    """``minimum_distance_from_collisions`` and ``collision_detection_distance`` (m),
    checked: numbers, ``d_i >= d_s``."""
    minimum = check_scalar(d_s, "minimum_distance_from_collisions", minimum=-math.inf)
    detection = check_scalar(d_i, "collision_detection_distance", minimum=-math.inf)
    if detection < minimum:
        raise InvalidValueError(
            f"collision_detection_distance ({d_i!r} m) must be "
            f">= minimum_distance_from_collisions ({d_s!r} m)"
        )
    return minimum, detection


def _check_flag(broadphase: object) -> bool:
    if not isinstance(broadphase, bool | np.bool_):
        raise InvalidValueError(f"broadphase must be True or False, got {broadphase!r}")
    return bool(broadphase)


def _check_name(name: object) -> str:
    if not isinstance(name, str):
        raise InvalidValueError(f"name must be a string, got {name!r}")
    return name

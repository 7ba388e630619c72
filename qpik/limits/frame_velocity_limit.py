r"""Cartesian speed limit on a frame: linear and angular speed bounds as linear rows.

A norm bound is not linear, so the ball :math:`\|v\| \le v_{\max}` is replaced by a
polytope that contains it: rows :math:`n_k^\top J_v \dot q \le v_{\max}` over unit
directions :math:`n_k`. Each row is a half-space that contains the ball, so the rows
never forbid a speed below :math:`v_{\max}`; how far they let the speed *exceed* it
depends on the directions (:func:`polytope_directions`):

- **26 fixed directions** — the 13 axes of a cube (3 through its faces, 6 through its
  edges, 4 through its vertices), both signs. The largest speed they allow, in any
  direction, is :math:`v_{\max}/\cos\theta` with the covering angle
  :math:`\theta = 27.57°` (:data:`COVERING_ANGLE`): the polytope's farthest vertices are
  the 48 sign and axis permutations of :math:`v_{\max}\,(1,\ \sqrt2 - 1,\ \sqrt3 - \sqrt2)`,
  at :math:`v_{\max}\sqrt{9 - 2\sqrt2 - 2\sqrt6} = 1.1281\,v_{\max}`
  (:data:`MAX_OVERSHOOT`: 12.8 % over).
- **34 directions around the current motion** :math:`d = J_v \dot q_{\mathrm{prev}} /
  \|J_v \dot q_{\mathrm{prev}}\|` (the direction in which the previous command moves
  the frame now): :math:`d` itself, so that motion along :math:`d` is bounded at exactly
  :math:`v_{\max}`, and four rings of directions tilted from :math:`d` (see below). From
  rest (:math:`\|J_v \dot q_{\mathrm{prev}}\| \le 10^{-6} v_{\max}`) these rows are
  inactive and only the fixed polytope bounds the speed, by at most
  :math:`v_{\max}/\cos\theta`.

**Why rings, not a single row along d.** The rows sit in a least-squares QP: the answer
is (in task space, up to damping) the point of the polytope nearest the task's wish
:math:`v^* = s\,u` (speed :math:`s`, unit direction :math:`u`). With the single row
:math:`d^\top v \le v_{\max}` near :math:`d`, that point keeps the whole tangential part
of :math:`v^*`: for :math:`u` at a small angle :math:`\alpha` from :math:`d` the
answer's direction lies at :math:`\arctan(s \sin\alpha / v_{\max}) \approx
(s/v_{\max})\,\alpha` from :math:`d`, i.e. :math:`(s/v_{\max} - 1)\,\alpha` past
:math:`u` on the other side. That is the next tick's :math:`d`: the direction error
shrinks only when the wish exceeds the limit by less than 2×; beyond, it grows until
the fixed polytope catches it (errors of 20° and 12 % over the speed at 4×). The rings
give the polytope curvature around :math:`d` — a piecewise-linear model of the sphere —
so that, for a wish up to a few times the limit, the answer settles on the small
central facet (the row :math:`d` active, the ring at 1.5° around it), whose points are
at most :math:`0.87°` (:data:`CENTRAL_FACET_ANGLE`) from :math:`d` and at most
:math:`1.00011\,v_{\max}` long; there it slides toward the wish tick by tick.

The rings (:data:`CAP_RINGS`): 6 directions at 1.5°, 6 at 6°, 9 at 16° and 12 at 28°
from :math:`d`, every other ring turned by half a step. Measured on the task-space
projection (random :math:`u`, 8+ ticks after a jump from rest;
tests/limits/test_frame_velocity_limit.py runs the same claim through the Solver): for a
wish up to 4× the limit the speed stays within 0.02 % of :math:`v_{\max}` and the
direction within 0.7° of :math:`u`; for any larger wish within 0.15 % and 3°. Through
the Solver (UR5e and Panda, a 1 m/s wish under a 0.25 m/s limit): the first tick from
rest reaches up to :math:`1.128\,v_{\max}`, up to 18° off the wish; the second is within
0.7 %; from the fifth on, within 0.01 % and 0.6°. Whatever the wish, the 26 fixed rows
bound the speed by :math:`v_{\max}/\cos\theta`. That makes 60 rows per bounded quantity
(:data:`ROWS_PER_BOUND`).

The angular rows are the same construction on :math:`\omega = J_\omega \dot q` with
:math:`\omega_{\max}`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from ..configuration import FRAME_TYPES, Configuration, frame_id
from ..exceptions import InvalidValueError, UnknownNameError
from ..tasks.frame_task import _JAC_FUNC
from ..validation import check_scalar
from .rows import RowLimit


def _cube_axes() -> list[tuple[int, int, int]]:
    """The 13 axes of a cube as integer vectors: faces, edges, vertices."""
    faces = [(1, 0, 0), (0, 1, 0), (0, 0, 1)]
    edges = [(1, 1, 0), (1, -1, 0), (1, 0, 1), (1, 0, -1), (0, 1, 1), (0, 1, -1)]
    vertices = [(1, 1, 1), (1, 1, -1), (1, -1, 1), (1, -1, -1)]
    return faces + edges + vertices


def _axis_label(axis: Sequence[int]) -> str:
    """``(1, -1, 0)`` -> ``"+x-y"``."""
    return "".join(("+" if c > 0 else "-") + xyz for c, xyz in zip(axis, "xyz") if c)


_AXES = _cube_axes() + [tuple(-c for c in a) for a in _cube_axes()]
FIXED_DIRECTIONS = np.array([np.array(a) / np.linalg.norm(a) for a in _AXES])
"""The 26 fixed unit directions ``(26, 3)``: the cube's 13 axes, then their negatives."""
FIXED_DIRECTIONS.setflags(write=False)

MAX_OVERSHOOT = math.sqrt(9.0 - 2.0 * math.sqrt(2.0) - 2.0 * math.sqrt(6.0))
"""1/cos θ = 1.1281: the largest speed the fixed rows allow, in units of the limit."""
COVERING_ANGLE = math.acos(1.0 / MAX_OVERSHOOT)
"""θ = 27.57° (in rad): every unit vector is within θ of one of the fixed directions."""

CAP_RINGS = ((1.5, 6, 0.0), (6.0, 6, 0.5), (16.0, 9, 0.0), (28.0, 12, 0.5))
"""The rings around the direction of motion: ``(tilt from d in degrees, count, azimuth
offset in steps)``."""


def _cap_local() -> np.ndarray:
    """The cap's directions in the basis ``(d, e1, e2)``: ``d``, then the rings."""
    rows = [(1.0, 0.0, 0.0)]
    for tilt_deg, count, offset in CAP_RINGS:
        tilt = math.radians(tilt_deg)
        for i in range(count):
            azimuth = 2.0 * math.pi * (i + offset) / count
            c, s = math.cos(tilt), math.sin(tilt)
            rows.append((c, s * math.cos(azimuth), s * math.sin(azimuth)))
    return np.array(rows)


_CAP_LOCAL = _cap_local()
_CAP_LOCAL.setflags(write=False)
NUM_FIXED, NUM_CAP = len(FIXED_DIRECTIONS), len(_CAP_LOCAL)
ROWS_PER_BOUND = NUM_FIXED + NUM_CAP
"""Rows per bounded quantity (linear or angular): 26 fixed + 34 around the motion."""

_first_tilt, _first_count = math.radians(CAP_RINGS[0][0]), CAP_RINGS[0][1]
CENTRAL_FACET_ANGLE = math.atan(math.tan(_first_tilt / 2) / math.cos(math.pi / _first_count))
"""0.87° (in rad): the angular radius of the central facet (the row along ``d``, cut by
the first ring); a speed on it is at most ``v_max / cos`` of it (1.00011 v_max)."""

# Below this fraction of the limit the previous command carries no direction: the rows
# around it are written inactive. (Any unit d would still be safe — every row contains
# the ball — the threshold only keeps a round-off direction from being used.)
_REST_FRACTION = 1e-6


def _basis(d: tuple[float, float, float]) -> tuple[tuple[float, ...], ...]:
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
    """The unit row normals of one bounded quantity: the 26 fixed directions, then (if
    ``direction`` is given and nonzero) the 34 around it, ``(26 or 60, 3)``.

    The reference for :meth:`FrameVelocityLimit.compute_rows`, whose rows of one
    quantity are ``polytope_directions(J q̇_prev) @ J`` (the cap rows zero when at rest).
    """
    if direction is None:
        return FIXED_DIRECTIONS.copy()
    d = np.asarray(direction, dtype=float)
    norm = float(np.linalg.norm(d))
    if norm == 0.0:
        return FIXED_DIRECTIONS.copy()
    B = np.array(_basis(tuple((d / norm).tolist())))
    return np.vstack([FIXED_DIRECTIONS, _CAP_LOCAL @ B])


class FrameVelocityLimit(RowLimit):
    r"""Bound a frame's linear and/or angular speed: :math:`\|J_v \dot q\| \le v_{\max}`,
    :math:`\|J_\omega \dot q\| \le \omega_{\max}`, as linear rows (module docstring).

    :math:`J_v, J_\omega` are MuJoCo's Jacobians of the frame (``mj_jacSite``,
    ``mj_jacBody``, ``mj_jacGeom``): :math:`v` is the velocity of the frame's origin in
    the world frame (m/s), :math:`\omega` its angular velocity in world coordinates
    (rad/s). (mink's ``Configuration.get_frame_jacobian`` gives the body-frame twist
    instead, whose norms are the same but whose directions turn with the frame.)

    For each bounded quantity (:math:`x = v` or :math:`\omega`, bound :math:`x_{\max}`,
    Jacobian :math:`J_x`) the rows are

    .. math::

        n_k^\top J_x \dot q \le x_{\max}, \quad k = 1 \dots 26, \qquad
        m_j^\top J_x \dot q \le x_{\max}, \quad j = 1 \dots 34,

    with :math:`n_k` the fixed directions (:data:`FIXED_DIRECTIONS`) and :math:`m_j` the
    directions around :math:`d = J_x \dot q_{\mathrm{prev}}/\|J_x \dot q_{\mathrm{prev}}\|`
    (:func:`polytope_directions`), inactive (zeros, :math:`+\infty`) from rest. Any
    command meeting them has :math:`\|J_x \dot q\| \le 1.1281\,x_{\max}`
    (:data:`MAX_OVERSHOOT`), exactly :math:`x_{\max}` along :math:`d`.

    Args:
        frame_name: Name of the frame in the model.
        frame_type: "site", "body" or "geom" (as :class:`qpik.FrameTask`).
        max_linear: :math:`v_{\max} > 0` (m/s), or None for no linear bound.
        max_angular: :math:`\omega_{\max} > 0` (rad/s), or None for no angular bound.
        name: Label; rows are named ``"<name> linear (+x)"`` and so on. Default
            ``"frame speed: <frame_name>"``.
        model: Optional model, to check the frame name at construction.

    Raises:
        InvalidValueError: a bound is not a finite number > 0, or both are None.
        UnknownNameError: ``frame_type`` is not a frame type.
        InvalidFrameError: no such frame in ``model`` (the valid names listed).
    """

    uses_previous_command = True

    finite_rows = True  # unit normals times MuJoCo Jacobians

    def __init__(
        self,
        frame_name: str,
        frame_type: str = "site",
        max_linear: float | None = None,
        max_angular: float | None = None,
        name: str | None = None,
        model: mujoco.MjModel | None = None,
    ):
        if not isinstance(frame_name, str):
            raise InvalidValueError(f"frame_name must be a string, got {frame_name!r}")
        if frame_type not in FRAME_TYPES:
            raise UnknownNameError("frame type", frame_type, FRAME_TYPES)
        if max_linear is None and max_angular is None:
            raise InvalidValueError(
                "FrameVelocityLimit needs max_linear (m/s) or max_angular (rad/s); both are None"
            )
        if name is not None and not isinstance(name, str):
            raise InvalidValueError(f"name must be a string, got {name!r}")
        self.frame_name, self.frame_type = frame_name, frame_type
        self._max_linear = None if max_linear is None else _bound(max_linear, "max_linear")
        self._max_angular = None if max_angular is None else _bound(max_angular, "max_angular")
        self.name = f"frame speed: {frame_name}" if name is None else name
        # (quantity, bound, index into the 6-row Jacobian), in row order.
        self._bounds = [
            (label, bound, rows)
            for label, bound, rows in (
                ("linear", self._max_linear, slice(0, 3)),
                ("angular", self._max_angular, slice(3, 6)),
            )
            if bound is not None
        ]
        self._names = [
            f"{self.name} {label} ({text})" for label, _, _ in self._bounds for text in _row_texts()
        ]
        # Each quantity's row normals (fixed, then the cap, rewritten every tick): one
        # product N @ J writes all its rows.
        self._normals = [np.vstack([FIXED_DIRECTIONS, _CAP_LOCAL]) for _ in self._bounds]
        self._model: mujoco.MjModel | None = None
        self._fid = -1
        if model is not None:
            self.bind(model)

    @property
    def max_linear(self) -> float | None:
        """:math:`v_{\\max}` in m/s, or None (fixed at construction: it sets the rows)."""
        return self._max_linear

    @property
    def max_angular(self) -> float | None:
        """:math:`\\omega_{\\max}` in rad/s, or None (fixed at construction)."""
        return self._max_angular

    # -- RowLimit ----------------------------------------------------------------------

    def bind(self, model: mujoco.MjModel) -> None:
        """Resolve the frame in ``model`` (raises InvalidFrameError listing names)."""
        if self._model is model:
            return
        self._fid = frame_id(model, self.frame_name, self.frame_type)
        self._jac = np.zeros((6, model.nv))
        self._jacp = self._jac[:3] if self._max_linear is not None else None
        self._jacr = self._jac[3:] if self._max_angular is not None else None
        self._jac_func = _JAC_FUNC[self.frame_type]
        self._model = model

    def num_rows(self, model: mujoco.MjModel) -> int:
        """60 rows per bounded quantity (26 fixed, 34 around the motion): 60 or 120."""
        return ROWS_PER_BOUND * len(self._bounds)

    def row_names(self) -> list[str]:
        """``"<name> linear (+x)"``, ..., ``"<name> linear (motion)"``,
        ``"<name> linear (motion, 1.5° ring 1/6)"``, ..., then the angular rows."""
        return list(self._names)

    def compute_rows(
        self,
        configuration: Configuration,
        dt: float,
        qdot_prev: np.ndarray,
        G: np.ndarray,
        h: np.ndarray,
    ) -> None:
        """Write the rows of each bounded quantity: the 26 fixed ones, then the 34
        around the motion of ``qdot_prev`` (inactive from rest)."""
        model = configuration.model
        if model is not self._model:
            self.bind(model)
        self._jac_func(model, configuration.data, self._jacp, self._jacr, self._fid)
        row = 0
        for (_, bound, rows), N in zip(self._bounds, self._normals):
            J = self._jac[rows]
            part = slice(row, row + ROWS_PER_BOUND)
            vx, vy, vz = (J @ qdot_prev).tolist()
            speed = math.sqrt(vx * vx + vy * vy + vz * vz)
            if speed > _REST_FRACTION * bound:  # the caller checked qdot_prev finite
                B = np.array(_basis((vx / speed, vy / speed, vz / speed)))
                np.matmul(_CAP_LOCAL, B, out=N[NUM_FIXED:])
                h[part] = bound
            else:  # zero normals: the cap's rows are zeros, with h = +inf
                N[NUM_FIXED:] = 0.0
                h[row : row + NUM_FIXED] = bound
                h[row + NUM_FIXED : part.stop] = np.inf
            np.matmul(N, J, out=G[part])
            row += ROWS_PER_BOUND

    def __repr__(self) -> str:
        return (
            f"FrameVelocityLimit({self.frame_name!r}, {self.frame_type!r}, "
            f"max_linear={self._max_linear}, max_angular={self._max_angular})"
        )


def _bound(value: object, name: str) -> float:
    """A finite speed > 0 (a real number: no bool, no string, no NaN)."""
    return check_scalar(value, name, strict=True)


def _row_texts() -> list[str]:
    """The per-row part of the labels of one bounded quantity."""
    texts = [_axis_label(a) for a in _AXES]
    texts.append("motion")
    for tilt, count, _ in CAP_RINGS:
        texts += [f"motion, {tilt:g}° ring {i + 1}/{count}" for i in range(count)]
    return texts

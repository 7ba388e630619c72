r"""Cartesian speed limit on a frame: linear and angular speed bounds as linear rows.

A norm bound is not linear, so the ball :math:`\|v\| \le v_{\max}` is replaced by a
polytope *inside* it: rows :math:`n_k^\top J_v \dot q \le c_k\,v_{\max}` over unit
directions :math:`n_k`, with bounds :math:`c_k \le 1` chosen so that every vertex of the
polytope lies on or inside the unit ball (:func:`inscribed_bounds`). A command that
meets the rows therefore never moves the frame faster than :math:`v_{\max}` — in any
direction, on any tick, to rounding and the QP backend's accuracy on rows.

**The directions** are laid out around :math:`d = J_v \dot q^* / \|J_v \dot q^*\|`,
the direction in which the tick's *wish* :math:`\dot q^*` moves the frame — the tasks'
unconstrained damped least-squares command, which the Solver computes before the QP
(``RowLimit.uses_wish``; world +z when the wish barely moves
the frame, :math:`\|J_v \dot q^*\| \le 10^{-6} v_{\max}`): :math:`d` itself, then rings
of directions tilted from :math:`d` (:data:`RINGS`) — fine near :math:`d`, coarse far
from it, every other ring turned by half a step — down to the opposite side. The
polytope reaches

- at least :math:`0.993\,v_{\max}` within 16° of :math:`d` — the cap
  (:data:`CAP_TILT`), whose rows are tangent to one sphere of that radius, so that an
  answer near :math:`d` lies where it would on the ball itself,
- at least :math:`0.97\,v_{\max}` within 28°,
- at least :math:`0.885\,v_{\max}` in any direction (the nearest facet plane) — what
  an answer that other limits turn far from the wish (a tool sliding along a surface
  it was sent into) can get.

**Why the wish, not the previous motion.** The wish is known before solving and does
not depend on the answer, so the polytope cannot chase its own answers: laid around the
previous tick's motion instead, the answer of a tick, pushed off the cap by another
limit, becomes the next tick's :math:`d`, and with a wish far beyond the limit the two
can alternate between two directions tick after tick (a joint's command flipping sign).
Around the wish, the first tick after a jump already moves along it at 0.993 of the
limit.

**Why rings, not a single row along d.** The answer is the point of the polytope
nearest the task's wish in the tasks' metric, which is not the task-space one: with
damping, a second task or another limit it lies off :math:`d`. The rings give the
polytope the ball's curvature around :math:`d` — a piecewise-linear model of the
sphere — so that an answer a few degrees off :math:`d` still reaches 0.993 of the
limit, where a single flat row along :math:`d` would let it run along the row's plane.

The angular rows are the same construction on :math:`\omega = J_\omega \dot q` with
:math:`\omega_{\max}`. The polytope itself — its directions, its bounds, how far it
reaches — is :mod:`qpik.limits.speed_polytope`.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from mink.constants import FRAME_TO_JAC_FUNC

from ..configuration import FRAME_TYPES, Configuration, frame_id
from ..exceptions import InvalidValueError, UnknownNameError
from ..validation import check_scalar
from .rows import RowLimit
from .speed_polytope import (  # noqa: F401 - the polytope's names, importable here
    AT_REST,
    CAP_TILT,
    LOCAL_DIRECTIONS,
    RINGS,
    ROWS_PER_BOUND,
    direction_labels,
    inscribed_bounds,
    orthonormal_basis,
    polytope_directions,
    polytope_vertices,
    reach,
)

# Below this fraction of the limit the wish carries no direction: the polytope is laid
# around world +z (AT_REST). (Any unit d is safe — the polytope is inscribed —
# the threshold only keeps a round-off direction from being used.)
_REST_FRACTION = 1e-6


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

        m_k^\top J_x \dot q \le c_k\,x_{\max}, \quad k = 1 \dots 62,

    with :math:`m_k` the directions around :math:`d = J_x \dot q^*/\|J_x \dot q^*\|`,
    the motion of the tick's wish :math:`\dot q^*` (``polytope_directions``) and :math:`c_k` the
    inscribed bounds (``inscribed_bounds``). Any command meeting them has
    :math:`\|J_x \dot q\| \le x_{\max}`; near :math:`d` it may reach
    :math:`0.993\,x_{\max}`.

    Args:
        frame_name: Name of the frame in the model.
        frame_type: "site", "body" or "geom" (as :class:`qpik.FrameTask`).
        max_linear: :math:`v_{\max} > 0` (m/s), or None for no linear bound.
        max_angular: :math:`\omega_{\max} > 0` (rad/s), or None for no angular bound.
        name: Label; rows are named ``"<name> linear (motion)"`` and so on. Default
            ``"frame speed: <frame_name>"``.
        model: Optional model, to check the frame name at construction.

    Raises:
        InvalidValueError: a bound is not a finite number > 0, or both are None.
        UnknownNameError: ``frame_type`` is not a frame type.
        InvalidFrameError: no such frame in ``model`` (the valid names listed).
    """

    uses_wish = True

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
            f"{self.name} {label} ({text})"
            for label, _, _ in self._bounds
            for text in direction_labels()
        ]
        # Each quantity's row normals (rewritten every tick): one product N @ J writes
        # all its rows; their bounds are fixed.
        self._normals = [np.zeros((ROWS_PER_BOUND, 3)) for _ in self._bounds]
        self._h = [bound * inscribed_bounds() for _, bound, _ in self._bounds]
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
        self._jac_func = FRAME_TO_JAC_FUNC[self.frame_type]
        self._model = model

    def num_rows(self, model: mujoco.MjModel) -> int:
        """62 rows per bounded quantity: 62 or 124."""
        return ROWS_PER_BOUND * len(self._bounds)

    def row_names(self) -> list[str]:
        """``"<name> linear (motion)"``, ``"<name> linear (motion, 1.5° ring 1/6)"``,
        ..., then the angular rows."""
        return list(self._names)

    def compute_rows(
        self,
        configuration: Configuration,
        dt: float,
        qdot_prev: np.ndarray,
        G: np.ndarray,
        h: np.ndarray,
    ) -> None:
        """Write the rows of each bounded quantity, laid around the frame's motion
        under ``qdot_prev`` — the tick's wish, given by the Solver (around world +z when
        it barely moves the frame)."""
        model = configuration.model
        if model is not self._model:
            self.bind(model)
        self._jac_func(model, configuration.data, self._jacp, self._jacr, self._fid)
        row = 0
        for (_, bound, rows), N, bounds in zip(self._bounds, self._normals, self._h):
            J = self._jac[rows]
            part = slice(row, row + ROWS_PER_BOUND)
            vx, vy, vz = (J @ qdot_prev).tolist()
            speed = math.sqrt(vx * vx + vy * vy + vz * vz)
            # A non-finite wish (a task's NaN, refused by the Solver) gives no direction.
            moving = _REST_FRACTION * bound < speed < math.inf
            d = (vx / speed, vy / speed, vz / speed) if moving else AT_REST
            np.matmul(LOCAL_DIRECTIONS, np.array(orthonormal_basis(d)), out=N)
            np.matmul(N, J, out=G[part])
            h[part] = bounds
            row += ROWS_PER_BOUND

    def __repr__(self) -> str:
        return (
            f"FrameVelocityLimit({self.frame_name!r}, {self.frame_type!r}, "
            f"max_linear={self._max_linear}, max_angular={self._max_angular})"
        )


def _bound(value: object, name: str) -> float:
    """A finite speed > 0 (a real number: no bool, no string, no NaN)."""
    return check_scalar(value, name, strict=True)

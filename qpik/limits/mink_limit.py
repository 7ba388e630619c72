r"""Use any mink limit (speed, joint range, collision avoidance, your own) as rows
:math:`G \dot q \le h` of a qpik problem.

mink's QP variable is the displacement :math:`\Delta q = \dot q\,dt` (``mink.solve_ik``
solves for it and returns :math:`\Delta q / dt`), and a mink limit's
``Constraint(G, h)`` means :math:`G \Delta q \le h`. Dividing by :math:`dt > 0`:

.. math::  G \dot q \le h / dt,

so ``mink.VelocityLimit``'s :math:`h = v_{\max}\,dt` becomes exactly
:math:`|\dot q_i| \le v_{\max,i}`, and ``mink.ConfigurationLimit``'s
:math:`h = g\,(q_{\max} \ominus q)` becomes :math:`\dot q_i \le g\,(q_{\max} - q_i)/dt`,
the box of :class:`qpik.limits.ConfigurationLimit`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import cast

import mink
import mujoco
import numpy as np

from ..configuration import Configuration, dof_name
from ..exceptions import InvalidValueError, QpikError
from .collision_pairs import geom_name
from .rows import RowLimit, write_inactive

_ACCEPTED = (
    "a mink limit: mink.VelocityLimit, mink.ConfigurationLimit, "
    "mink.CollisionAvoidanceLimit, mink.FreeJointVelocityLimit or a subclass of "
    "mink.Limit (anything with compute_qp_inequalities(configuration, dt))"
)
_MISSING = object()


class MinkLimit(RowLimit):
    r"""A mink limit as qpik rows :math:`G \dot q \le h/dt` (see the module docstring).

    The number of rows is fixed when the limit is bound to a model: the mink limit is
    evaluated once at the model's ``qpos0``. A tick on which mink answers ``G = None``
    (an inactive limit, e.g. a ``ConfigurationLimit`` without limited joints) writes
    every row inactive; a row with :math:`h = +\infty` (a collision pair out of range)
    is written as zeros with :math:`h = +\infty`.

    ``mink.CollisionAvoidanceLimit`` states its bound as
    :math:`h = g\,(d - d_{\min})/dt + r` (mink's formula, with one :math:`1/dt` already
    inside); the rows carry it over exactly, so in qpik's units the approach speed is
    bounded by :math:`g\,(d - d_{\min})/dt^2 + r/dt`, as in ``mink.solve_ik``.

    Args:
        limit: The mink limit.
        name: Label in diagnostics; default ``"mink <class name>"``.

    Raises:
        InvalidValueError: ``limit`` is not a mink limit (the message says what is
            accepted); later, a tick's rows are not finite or change shape.
        QpikError: mink raised (its message is kept).
    """

    finite_rows = True  # checks mink's G itself

    def __init__(self, limit: mink.Limit, name: str | None = None):
        if not callable(getattr(limit, "compute_qp_inequalities", None)):
            hint = ""
            if hasattr(limit, "compute_box"):
                hint = " (a qpik limit goes into the limits list as it is, unwrapped)"
            raise InvalidValueError(f"MinkLimit takes {_ACCEPTED}; got {limit!r}{hint}")
        self.limit = limit
        self.name = f"mink {type(limit).__name__}" if name is None else str(name)
        self._model: mujoco.MjModel | None = None
        self._rows = 0
        self._names: list[str] = []

    # -- binding: the fixed row count ---------------------------------------------------

    def bind(self, model: mujoco.MjModel) -> None:
        """Count the rows (mink's answer at ``model.qpos0``) and name them."""
        if model is self._model:
            return
        own = getattr(self.limit, "model", None)
        if isinstance(own, mujoco.MjModel) and own.nv != model.nv:
            raise InvalidValueError(
                f"{self.name} was built for a model with nv={own.nv}, this one has nv={model.nv}"
            )
        G, h = self._evaluate(mink.Configuration(model), 1.0)
        rows = 0 if G is None else self._checked_shape(G, cast("np.ndarray", h), model.nv, None)
        self._model, self._rows = model, rows
        self._names = self._make_names(model, rows)

    def num_rows(self, model: mujoco.MjModel) -> int:
        self.bind(model)
        return self._rows

    def row_names(self) -> Sequence[str]:
        if self._model is None:
            raise QpikError(f"{self.name}: row names are known once bound to a model (bind)")
        return list(self._names)

    # -- every tick ---------------------------------------------------------------------

    def compute_rows(
        self,
        configuration: Configuration,
        dt: float,
        qdot_prev: np.ndarray,
        G: np.ndarray,
        h: np.ndarray,
    ) -> None:
        if configuration.model is not self._model:
            self.bind(configuration.model)
        G_m, h_m = self._evaluate(configuration, dt)
        if G_m is None:
            write_inactive(G, h)
            return
        h_m = cast("np.ndarray", h_m)  # None only together with G_m (_evaluate)
        self._checked_shape(G_m, h_m, configuration.model.nv, self._rows)
        if not np.isfinite(G_m).all():
            raise InvalidValueError(f"{self.name} returned a non-finite G: {G_m.tolist()}")
        if np.isnan(h_m).any() or np.isneginf(h_m).any():
            # NaN compares false with everything; -inf is a row no q̇ satisfies.
            raise InvalidValueError(f"{self.name} returned h with NaN or -inf: {h_m.tolist()}")
        np.copyto(G, G_m)
        np.divide(h_m, dt, out=h)  # G Δq ≤ h with Δq = q̇·dt
        off = np.isposinf(h_m)
        if off.any():
            G[off] = 0.0

    # -- helpers ------------------------------------------------------------------------

    def _evaluate(
        self, configuration: mink.Configuration, dt: float
    ) -> tuple[np.ndarray, np.ndarray] | tuple[None, None]:
        try:
            constraint = self.limit.compute_qp_inequalities(configuration, dt)
        except mink.MinkError as exc:
            raise QpikError(f"{self.name} failed: {exc}") from exc
        G, h = getattr(constraint, "G", _MISSING), getattr(constraint, "h", _MISSING)
        if G is None and h is None:
            return None, None
        if G is None or h is None or G is _MISSING or h is _MISSING:
            raise InvalidValueError(
                f"{self.name} must return mink.Constraint(G, h) with both or neither "
                f"None, got {constraint!r}"
            )
        try:
            return np.asarray(G, dtype=float), np.asarray(h, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidValueError(f"{self.name} returned non-numeric G or h: {exc}") from exc

    def _checked_shape(self, G: np.ndarray, h: np.ndarray, nv: int, rows: int | None) -> int:
        """The row count of ``(G, h)``; raise unless ``G`` is ``rows × nv`` and ``h`` has
        ``rows`` entries (any count when ``rows`` is None)."""
        n = h.shape[0] if h.ndim == 1 else -1
        if G.shape != (n, nv) or (rows is not None and n != rows):
            expected = "k × nv" if rows is None else f"{rows} × {nv}"
            raise InvalidValueError(
                f"{self.name} returned G of shape {G.shape} and h of shape {h.shape}; "
                f"expected G {expected} (nv = {nv}) and h of matching length. The row "
                "count is fixed when the limit is bound (mink's answer at qpos0)"
            )
        return n

    def _make_names(self, model: mujoco.MjModel, rows: int) -> list[str]:
        details = _row_details(self.limit, model, rows)
        if details is None:
            return [f"{self.name}[{i}]" for i in range(rows)]
        return [f"{self.name}[{i}]: {d}" for i, d in enumerate(details)]

    def __repr__(self) -> str:
        return f"MinkLimit({self.limit!r}, name={self.name!r})"


def _row_details(limit: object, model: mujoco.MjModel, rows: int) -> list[str] | None:
    """What each row of mink's known limits bounds, from their public attributes; None
    when the limit is another kind or its rows are not laid out as expected."""
    details: list[str] | None = None
    if isinstance(limit, mink.VelocityLimit | mink.ConfigurationLimit):
        dofs = [dof_name(model, int(i)) for i in limit.indices]
        details = [f"{d} upper" for d in dofs] + [f"{d} lower" for d in dofs]
        if isinstance(limit, mink.ConfigurationLimit):
            details += [  # mink adds one row per limited ball joint, in joint order
                f"{model.joint(j).name or f'joint {j}'} ball angle"
                for j in range(model.njnt)
                if int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_BALL)
                and model.jnt_limited[j]
            ]
    elif isinstance(limit, mink.CollisionAvoidanceLimit):
        details = [f"{geom_name(model, a)}–{geom_name(model, b)}" for a, b in limit.geom_id_pairs]
    elif isinstance(limit, mink.FreeJointVelocityLimit):
        body = model.body(limit.base_body_id).name
        parts = [("linear", limit.linear_max), ("angular", limit.angular_max)]
        kept = [f"{body} {kind} {axis}" for kind, m in parts if m is not None for axis in "xyz"]
        details = [f"{k} upper" for k in kept] + [f"{k} lower" for k in kept]
    if details is None or len(details) != rows:
        return None
    return details

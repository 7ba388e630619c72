"""Joint position limit."""

from __future__ import annotations

import mujoco
import numpy as np

from ..configuration import SCALAR_JOINTS, Configuration
from ..exceptions import InvalidValueError
from ..validation import as_float_array, check_scalar
from .base import Box, BoxKind, BoxLimit, check_model


class ConfigurationLimit(BoxLimit):
    r"""Keep every limited hinge/slide joint inside its range at the next tick.

    For joint :math:`i` with range :math:`[q_{\min}, q_{\max}]` shrunk by ``margin``:

    .. math::

        g\,\frac{q_{\min} + m - q_i}{dt} \;\le\; \dot q_i \;\le\;
        g\,\frac{q_{\max} - m - q_i}{dt},

    so that :math:`q_i + \dot q_i\,dt` stays inside (for :math:`0 < g \le 1`) and the
    approach slows down geometrically near a bound. From *outside* the range the box
    lies on the side that brings the joint back; with a :class:`VelocityLimit` (its
    kind wins conflicts) the return happens at no more than the speed limit.
    Free and ball joints and joints without ``limited`` are left alone.

    Args:
        model: MuJoCo model.
        gain: g in (0, 1]: the fraction of the remaining distance one tick may use.
        margin: m ≥ 0, rad (hinges) or m (slides) kept clear of each bound.
    """

    kind = BoxKind.POSITION

    def __init__(self, model: mujoco.MjModel, gain: float = 0.95, margin: float = 0.0):
        self.gain = gain  # checked by its setter; read every tick
        self._margin = check_scalar(margin, "margin")
        self.nv = model.nv
        joints = [
            j
            for j in range(model.njnt)
            if model.jnt_limited[j] and int(model.jnt_type[j]) in SCALAR_JOINTS
        ]
        self.dof_indices = np.array([model.jnt_dofadr[j] for j in joints], dtype=int)
        self.qpos_indices = np.array([model.jnt_qposadr[j] for j in joints], dtype=int)
        rng = model.jnt_range[joints].reshape(-1, 2)
        self.q_min = rng[:, 0] + self._margin
        self.q_max = rng[:, 1] - self._margin
        if np.any(self.q_min > self.q_max):
            bad = [model.joint(j).name for j, ok in zip(joints, self.q_min <= self.q_max) if not ok]
            raise InvalidValueError(f"margin {margin} leaves no range for joints {bad}")
        self._q = np.empty(len(joints))
        self._sq = np.empty(model.nq)
        self._scale: float | None = None  # the g/dt, q_min and q_max of _smin, _smax
        self._of: np.ndarray | None = None
        self._of_max: np.ndarray | None = None
        # Every degree of freedom limited, in order, with qpos = qvel layout: no indexing.
        self._dense = (
            len(joints) == model.nv == model.nq
            and np.array_equal(self.dof_indices, np.arange(model.nv))
            and np.array_equal(self.qpos_indices, np.arange(model.nq))
        )

    @property
    def q_min(self) -> np.ndarray:
        """The lower bounds of the limited joints in ``dof_indices`` order, rad or m, the
        margin added; read-only, and settable to a new array (checked and copied)."""
        return self._q_min

    @q_min.setter
    def q_min(self, value: np.ndarray) -> None:
        self._q_min = self._bound(value, "q_min")

    @property
    def q_max(self) -> np.ndarray:
        """The upper bounds (as :attr:`q_min`, the margin subtracted)."""
        return self._q_max

    @q_max.setter
    def q_max(self, value: np.ndarray) -> None:
        self._q_max = self._bound(value, "q_max")

    def _bound(self, value: np.ndarray, name: str) -> np.ndarray:
        """A read-only float copy of bounds ``value``, one finite number per limited
        joint: changed only by setting a new one, which the next tick reads."""
        bound = as_float_array(value, name)
        n = len(self.dof_indices)
        if bound.shape != (n,) or not np.isfinite(bound).all():
            raise InvalidValueError(
                f"{name} must be {n} finite numbers, got {np.asarray(value).tolist()}"
            )
        bound.setflags(write=False)
        return bound

    @property
    def gain(self) -> float:
        """The gain g, in (0, 1]; settable (checked and kept as a float), read by the
        next tick."""
        return self._gain

    @gain.setter
    def gain(self, value: float) -> None:
        gain = check_scalar(value, "gain", strict=True)
        if gain > 1.0:
            raise InvalidValueError(f"gain must be in (0, 1], got {gain}")
        self._gain = gain

    @property
    def margin(self) -> float:
        """m, the clearance kept from each bound (fixed at construction)."""
        return self._margin

    def bind(self, model: mujoco.MjModel) -> None:
        check_model(self, self.nv, model)

    def compute_box(self, configuration: Configuration, dt: float, qdot_prev: np.ndarray) -> Box:
        scale = self._gain / dt  # the private fields: no property call per tick
        if self._dense:  # fast path: every dof limited, qpos = qvel layout, no indexing
            q_min, q_max = self._q_min, self._q_max
            if scale != self._scale or self._of is not q_min or self._of_max is not q_max:
                # g·q_min/dt, g·q_max/dt: once per dt (and per bound arrays set)
                self._scale, self._of, self._of_max = scale, q_min, q_max
                self._smin, self._smax = scale * q_min, scale * q_max
            sq = np.multiply(configuration.data.qpos, scale, out=self._sq)
            return Box(self._smin - sq, self._smax - sq, BoxKind.POSITION)
        return self._plain_box(configuration, scale)

    def _plain_box(self, configuration: Configuration, scale: float) -> Box:
        """The reference version of :meth:`compute_box` (any joint layout)."""
        lower, upper = np.full(self.nv, -np.inf), np.full(self.nv, np.inf)
        q = np.take(configuration.data.qpos, self.qpos_indices, out=self._q)
        lower[self.dof_indices] = (self._q_min - q) * scale
        upper[self.dof_indices] = (self._q_max - q) * scale
        return Box(lower, upper, BoxKind.POSITION)

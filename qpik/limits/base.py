"""Limit interface: every limit is a box on the joint velocity for this tick."""

from __future__ import annotations

import abc

import mujoco
import numpy as np

from ..configuration import Configuration, joint_dof_indices
from ..exceptions import InvalidValueError
from ..validation import as_float_array


class Limit(abc.ABC):
    r"""A per-tick box :math:`l(q) \le \dot q \le u(q)` (rad/s, m/s; ``±inf`` = none).

    When boxes conflict (their intersection is empty, e.g. a joint that starts
    outside its range and may come back no faster than its speed limit), the one with
    the lower :attr:`priority` wins: each box is clipped into the intersection of the
    boxes before it. Order: velocity (0), configuration (1), acceleration (2).
    """

    priority: int = 10
    uses_previous_command: bool = False
    """Whether :meth:`compute_bounds` reads ``qdot_prev`` (the solver then keeps it)."""

    @abc.abstractmethod
    def compute_bounds(
        self, configuration: Configuration, dt: float, qdot_prev: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds (``nv`` each) for this tick.

        The arrays may be the limit's own buffers (the solver reads, never writes, them
        and copies what it keeps).

        Args:
            configuration: Current configuration.
            dt: Control period (s).
            qdot_prev: The command of the previous tick (rad/s; zeros at start).
        """

    def bind(self, model: mujoco.MjModel) -> None:  # noqa: B027 - optional hook
        """Check that the limit was built for a model of this size."""


def check_model(limit: Limit, nv: int, model: mujoco.MjModel) -> None:
    """Raise if ``limit`` (built for ``nv`` degrees of freedom) meets another model."""
    if model.nv != nv:
        raise InvalidValueError(
            f"{type(limit).__name__} was built for nv={nv}, the model has nv={model.nv}"
        )


def per_dof(
    model: mujoco.MjModel, values: object, name: str, default: float = np.inf
) -> np.ndarray:
    """Per-DoF positive limits from a scalar, an ``nv`` array or a ``{joint: value}`` dict."""
    if isinstance(values, dict):
        out = np.full(model.nv, default)
        dofs = joint_dof_indices(model, list(values))
        for dof, (joint, v) in zip(dofs, values.items()):
            try:
                out[dof] = float(v)
            except (TypeError, ValueError):
                raise InvalidValueError(f"{name}[{joint!r}] must be a number, got {v!r}") from None
    else:
        out = as_float_array(values, name)
        if out.ndim == 0:
            out = np.full(model.nv, float(out))
        if out.shape != (model.nv,):
            raise InvalidValueError(
                f"{name} must be a scalar, a dict by joint name or shape ({model.nv},), "
                f"got shape {out.shape}"
            )
    if np.any(np.isnan(out)) or np.any(out <= 0) or np.any(np.isneginf(out)):
        raise InvalidValueError(f"{name} must be > 0 (inf = unlimited), got {out.tolist()}")
    return out

r"""The limits' boxes for N configurations at once, intersected as the Solver does.

- :class:`~qpik.VelocityLimit`: :math:`-\dot q_{\max} \le \dot q \le \dot q_{\max}`,
  the same for every member;
- :class:`~qpik.ConfigurationLimit`: :math:`g (q_{\min} - q)/\Delta t \le \dot q \le
  g (q_{\max} - q)/\Delta t` on its joints;

then :func:`qpik.limits.handling.intersect`'s priority rule over a leading member
axis: the boxes in :class:`~qpik.limits.BoxKind` order, each clipped into the
intersection of those before it (never empty).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import cast

import numpy as np

from ..exceptions import InvalidValueError
from ..limits import ConfigurationLimit, VelocityLimit, handling
from ..registry import LIMITS, lockstep_names, lockstep_types

SUPPORTED = lockstep_types(LIMITS)
"""The limit types the lockstep code takes (:data:`qpik.registry.LIMITS`); each has its
branch in :func:`box`."""


def check_limits(limits: Sequence[object]) -> list[ConfigurationLimit | VelocityLimit]:
    """The limits in priority order; anything but :data:`SUPPORTED` is refused."""
    for limit in limits:
        if not isinstance(limit, SUPPORTED):
            raise InvalidValueError(
                f"batch solving takes {lockstep_names(LIMITS)}, got {limit!r}; "
                "use qpik.Solver per configuration for the others"
            )
    return handling.by_priority(list(cast("Sequence[ConfigurationLimit | VelocityLimit]", limits)))


def box(
    limits: Sequence[ConfigurationLimit | VelocityLimit], Q: np.ndarray, dt: float, nv: int
) -> tuple[np.ndarray, np.ndarray]:
    """``(lower, upper)`` (N × nv, rad/s) of ``limits`` (in priority order) at the
    configurations ``Q`` (N × nq; hinges and slides)."""
    n = len(Q)
    lower, upper = np.full((n, nv), -np.inf), np.full((n, nv), np.inf)
    first = True
    for limit in limits:
        lo, hi = _one(limit, Q, dt, nv)
        if first:
            lower[:], upper[:] = lo, hi
            first = False
            continue
        np.maximum(np.minimum(hi, upper, out=upper), lower, out=upper)
        np.minimum(np.maximum(lo, lower, out=lower), upper, out=lower)
    return lower, upper


def _one(
    limit: ConfigurationLimit | VelocityLimit, Q: np.ndarray, dt: float, nv: int
) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(limit, VelocityLimit):
        return -limit.limits, limit.limits
    scale = limit.gain / dt
    lo, hi = np.full((len(Q), nv), -np.inf), np.full((len(Q), nv), np.inf)
    q = Q[:, limit.qpos_indices]
    lo[:, limit.dof_indices] = (limit.q_min - q) * scale
    hi[:, limit.dof_indices] = (limit.q_max - q) * scale
    return lo, hi

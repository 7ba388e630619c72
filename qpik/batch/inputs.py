"""The checks of :class:`~qpik.batch.BatchSolver`'s inputs: its tasks, and the members'
configurations at every tick (a float array of the right shape passes in a few
attribute tests and one sum)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from ..exceptions import InvalidValueError
from ..registry import TASKS, lockstep_names, lockstep_types
from ..validation import as_float_array, check_members_finite, short_finite


def check_tasks(tasks: Sequence[object]) -> list:
    """The tasks as a list, each of a type the lockstep takes (at least one)."""
    tasks = list(tasks)
    if not tasks:
        raise InvalidValueError("batch solving needs at least one task")
    for t in tasks:
        if not isinstance(t, lockstep_types(TASKS)):
            raise InvalidValueError(
                f"batch solving takes {lockstep_names(TASKS)}, got {t!r}; "
                "use qpik.Solver per configuration for the others"
            )
    return tasks


_FLOAT64 = np.dtype(np.float64)
"""The native float64 dtype (one object: ``is`` tells it at once)."""


def check_configurations(Q: object, model: mujoco.MjModel, finite: bool = True) -> np.ndarray:
    """``Q`` as an N × nq float array, checked finite if ``finite`` (else by the caller)."""
    if (  # a float array of the right shape: one sum checks it (NaN or inf shows)
        type(Q) is np.ndarray
        and Q.dtype is _FLOAT64
        and Q.ndim == 2
        and Q.shape[1] == model.nq
        and len(Q)
        and (not finite or (short_finite(Q) if Q.size <= 64 else math.isfinite(float(Q.sum()))))
    ):  # (a few members: floats beat NumPy's reduction)
        return Q
    what = f"an N x {model.nq} array of finite numbers (rad)"
    Q = as_float_array(Q, "configurations", what, copy=False)
    if Q.ndim != 2 or Q.shape[1] != model.nq:
        raise InvalidValueError(f"configurations must be {what}, got shape {Q.shape}")
    if finite:
        check_members_finite(Q, "configurations", "rad")
    return Q

"""Argument checks shared by every module: fail early, name the bad value."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .exceptions import InvalidValueError


def check_dt(dt: Any) -> float:
    """A finite, positive time step in seconds."""
    try:
        value = float(dt)
    except (TypeError, ValueError):
        raise InvalidValueError(f"dt must be a number of seconds, got {dt!r}") from None
    if not math.isfinite(value) or value <= 0.0:
        raise InvalidValueError(f"dt must be finite and > 0 s, got {dt!r}")
    return value


def check_scalar(value: Any, name: str, *, minimum: float = 0.0, strict: bool = False) -> float:
    """A finite number ``>= minimum`` (``> minimum`` if ``strict``)."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InvalidValueError(f"{name} must be a number, got {value!r}") from None
    bad = x <= minimum if strict else x < minimum
    if not math.isfinite(x) or bad:
        op = ">" if strict else ">="
        raise InvalidValueError(f"{name} must be finite and {op} {minimum}, got {value!r}")
    return x


def as_float_array(value: Any, name: str) -> np.ndarray:
    """``value`` as a fresh float array, or an InvalidValueError naming ``name``."""
    try:
        return np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidValueError(f"{name} must be numeric, got {value!r}") from None


def check_vector(value: Any, size: int, name: str) -> np.ndarray:
    """A finite float vector of shape ``(size,)`` (a fresh copy)."""
    arr = as_float_array(value, name)
    if arr.shape != (size,):
        raise InvalidValueError(f"{name} must have shape ({size},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def check_costs(value: Any, size: int, name: str) -> np.ndarray:
    """Non-negative finite costs: a scalar (broadcast) or a vector of ``size``."""
    arr = as_float_array(value, name)
    if arr.ndim == 0:
        arr = np.full(size, float(arr))
    if arr.shape != (size,):
        raise InvalidValueError(
            f"{name} must be a scalar or have shape ({size},), got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise InvalidValueError(f"{name} must be finite and >= 0, got {arr.tolist()}")
    return arr

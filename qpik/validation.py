"""Argument checks shared by every module: fail early, name the bad value."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .exceptions import InvalidValueError


def all_finite(x: np.ndarray) -> bool:
    """Whether every entry of the float array ``x`` is finite (no NaN, no ±inf).

    Fast path: a finite sum proves every entry finite (one NaN or inf makes the sum
    NaN or inf) and costs one reduction; only a non-finite sum, which may also be an
    overflow of large finite entries (``[1e308, 1e308]``), is settled entry by entry.
    Per-tick call sites on short vectors use :func:`short_finite`: a Python sum over a
    handful of floats costs less than a NumPy reduction, and overflows to inf without a
    warning.
    """
    return math.isfinite(np.add.reduce(x, axis=None)) or bool(np.isfinite(x).all())


def short_finite(x: np.ndarray) -> bool:
    """:func:`all_finite` for the per-tick checks of short float arrays (a joint vector,
    a few rows): the first test in Python floats, cheaper there than a NumPy reduction."""
    return math.isfinite(sum((x if x.ndim == 1 else x.ravel()).tolist())) or all_finite(x)


def is_real_number(value: Any) -> bool:
    """Whether ``value`` is a real number: int, float or a NumPy real scalar (or a 0-d
    array of one); not a bool, a string or anything else ``float()`` would convert."""
    if isinstance(value, bool | np.bool_):
        return False
    if isinstance(value, int | float | np.integer | np.floating):
        return True
    return isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "fiu"


def check_dt(dt: Any) -> float:
    """A finite, positive time step in seconds (a real number: no bool, no string)."""
    if not is_real_number(dt):
        raise InvalidValueError(f"dt must be a number of seconds, got {dt!r}")
    value = float(dt)
    if not math.isfinite(value) or value <= 0.0:
        raise InvalidValueError(f"dt must be finite and > 0 s, got {dt!r}")
    return value


def check_scalar(value: Any, name: str, *, minimum: float = 0.0, strict: bool = False) -> float:
    """A finite real number ``>= minimum`` (``> minimum`` if ``strict``)."""
    plain = type(value) is float and math.isfinite(value)  # the common case, decided here
    if plain and (value > minimum if strict else value >= minimum):
        return value
    if not is_real_number(value):
        raise InvalidValueError(f"{name} must be a number, got {value!r}")
    x = float(value)
    bad = x <= minimum if strict else x < minimum
    if not math.isfinite(x) or bad:
        op = ">" if strict else ">="
        raise InvalidValueError(f"{name} must be finite and {op} {minimum}, got {value!r}")
    return x


def as_float_array(
    value: Any, name: str, what: str = "numeric", *, copy: bool = True
) -> np.ndarray:
    """``value`` as a float array (a fresh one, or with ``copy=False`` a float64 array
    itself), or an InvalidValueError naming ``name``.

    Only numbers convert: strings, bools, objects and complex numbers are refused
    (``np.array(..., dtype=float)`` alone would turn ``"0.5"`` or ``True`` into a
    number).
    """
    if isinstance(value, np.ndarray) and value.dtype.kind in "fiu":
        if not copy and value.dtype == np.float64:
            return value
        return np.array(value, dtype=float)
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):
        raise InvalidValueError(f"{name} must be {what}, got {value!r}") from None
    # A list mixing bools with numbers converts to float silently: look inside.
    mixed = not isinstance(value, np.ndarray) and raw.size < 10_000
    if raw.dtype.kind not in "fiu" or (mixed and _holds_a_non_number(value)):
        raise InvalidValueError(f"{name} must be {what}, got {value!r}")
    return np.array(raw, dtype=float)


def _holds_a_non_number(value: Any) -> bool:
    """Whether a nested list/tuple holds anything but real numbers (bools included)."""
    if isinstance(value, list | tuple):
        return any(_holds_a_non_number(v) for v in value)
    if isinstance(value, np.ndarray):
        return value.dtype.kind not in "fiu"
    return not is_real_number(value)


def check_members_finite(arr: np.ndarray, name: str, unit: str) -> None:
    """Refuse a float array ``arr`` (N × ...) with a non-finite entry, naming the first
    member that has one (``name[i]``) and its values."""
    if all_finite(arr):
        return
    bad = ~np.isfinite(arr.reshape(len(arr), -1)).all(axis=1)
    i = int(np.flatnonzero(bad)[0])
    raise InvalidValueError(f"{name}[{i}] must be finite numbers ({unit}), got {arr[i].tolist()}")


def check_model(model: Any, who: str) -> None:
    """Refuse anything but a ``mujoco.MjModel`` (a scene name, a path: load it first)."""
    import mujoco

    if not isinstance(model, mujoco.MjModel):
        raise InvalidValueError(
            f"{who} needs a mujoco.MjModel, got {model!r} "
            "(qpik.scenes.load(name) or mujoco.MjModel.from_xml_path(path) makes one)"
        )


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

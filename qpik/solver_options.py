"""The Solver's options: the checks of how they fit together, and the former positional
signature (after ``tasks, limits``), deprecated: it still works, with a warning."""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from . import backends
from .backends import Backend
from .backends.closed_form import solve_unconstrained, solve_with_equalities
from .command import LimitMode
from .exceptions import InvalidValueError, UnknownNameError
from .layout import check_lists
from .problem import Problem

LIMIT_MODES = tuple(mode.value for mode in LimitMode)
FALLBACKS = (None, "clip")


def check_options(
    tasks: list,
    limits: Sequence,
    limit_mode: str,
    fallback: str | None,
    constraints: list,
    primary: list,
    speed_scaling: object,
) -> None:
    """Raise unless the Solver's lists and options fit together (before anything is
    built)."""
    if limit_mode not in LIMIT_MODES:
        raise UnknownNameError("limit_mode", limit_mode, LIMIT_MODES)
    if fallback not in FALLBACKS:
        raise UnknownNameError("fallback", fallback, ["clip"])
    if (constraints or primary) and limit_mode != "qp":
        raise InvalidValueError(
            f"constraints and primary tasks need limit_mode 'qp' (got {limit_mode!r}): "
            "clipping or scaling would break the equalities"
        )
    check_lists(tasks, limits, [*constraints, *primary])
    if speed_scaling is None:
        return
    if not callable(getattr(speed_scaling, "factor", None)):
        raise InvalidValueError(
            f"speed_scaling must have a factor(configuration, problem, qdot) method "
            f"(e.g. qpik.SingularitySpeedScaling), got {speed_scaling!r}"
        )
    if constraints or primary:
        raise InvalidValueError(
            "speed_scaling scales the command, which would break the constraints' "
            "equalities: use it without constraints and primary tasks"
        )


def check_flag(value: object, name: str) -> bool:
    """``value`` if it is True or False, else an :class:`~qpik.InvalidValueError`."""
    if not isinstance(value, bool):
        raise InvalidValueError(f"{name} must be True or False, got {value!r}")
    return value


def make_backend(
    name: str,
    settings: Mapping[str, Any] | None,
    limit_mode: str,
    limits: Sequence,
) -> Backend:
    """The backend ``name`` with its settings (both checked now), refused when it cannot
    hold the limits that "qp" mode makes its constraints."""
    backend = backends.make(name, **dict(settings or {}))
    if not backend.handles_bounds and limit_mode == "qp" and limits:
        raise InvalidValueError(
            f"backend {name!r} cannot enforce limits as constraints; use "
            "limit_mode 'clip' or 'scale', or a QP backend from "
            f"{[n for n in backends.available() if n != backends.CLOSED_FORM]}"
        )
    return backend


OPTION_ORDER = (
    "damping",
    "backend",
    "limit_mode",
    "backend_settings",
    "fallback",
    "always_qp",
    "model",
    "singular_tasks",
    "constraints",
    "primary",
    "speed_scaling",
)
"""The options' former positional order (after ``tasks, limits``)."""


def closed_form_wish(P: Problem) -> np.ndarray:
    """The tick's wish for the row limits that use it: the closed form of ``P`` — the
    one meeting the constraint tasks when their KKT system is regular, else the
    unconstrained one."""
    if len(P.f):
        x = solve_with_equalities(P)
        if x is not None:
            return x
    return solve_unconstrained(P)


def positional_options(
    values: tuple, given: Mapping[str, Any], defaults: Mapping[str, Any]
) -> list[Any]:
    """The options given by position (the former signature, deprecated: it warns),
    merged with those given by name; every option in ``OPTION_ORDER``."""
    if len(values) > len(OPTION_ORDER):
        raise TypeError(
            f"Solver takes tasks and limits by position and {len(OPTION_ORDER)} more "
            f"options at most; got {2 + len(values)} positional arguments"
        )
    names = OPTION_ORDER[: len(values)]
    twice = [n for n in names if given[n] is not defaults[n]]
    if twice:
        raise TypeError(f"Solver got {', '.join(twice)} both by position and by name")
    warnings.warn(
        f"Solver options by position are deprecated; pass them by name: {', '.join(names)}",
        DeprecationWarning,
        stacklevel=3,
    )
    merged = {name: given[name] for name in OPTION_ORDER}
    merged.update(zip(names, values))
    return [merged[name] for name in OPTION_ORDER]

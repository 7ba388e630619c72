"""What the page reports of a tick: σ_min, manipulability, joints on their limits,
the tool's error, the tick time — and a short history for the live plot."""

from __future__ import annotations

import collections
import math
from typing import NamedTuple

import mujoco
import numpy as np

from ..limits import BoxKind
from ..scenes import dof_names
from ..solution import Solution
from .loop import Snapshot

AT_LIMIT_RTOL = 1e-9
"""A command within this (relative) of a bound sits on it (as ``Solution``)."""
HISTORY_S = 10.0
"""Length of the live plot (s)."""


class Readout(NamedTuple):
    """One display frame's numbers (NaN where there is no successful tick yet).

    Attributes:
        sigma_min: Smallest singular value of the watched tasks' weighted Jacobian.
        manipulability: w = Π σ_i of the same Jacobian.
        damping: The tick's λ.
        at_speed_limit: Names of the joints whose command sits on a speed limit.
        at_position_limit: Names of the joints whose command sits on a position-limit
            bound (the range would be left at the next tick otherwise).
        position_error: Tool position error (m).
        orientation_error: Tool orientation error (rad).
        tick_us: Duration of the last tick (µs).
        speed_ratio: max_i |q̇_i| / speed limit_i (1 = a joint at its limit).
        status: The solution's status and reason, or the fault.
        fault: Why the arm holds still, or "".
    """

    sigma_min: float
    manipulability: float
    damping: float
    at_speed_limit: tuple[str, ...]
    at_position_limit: tuple[str, ...]
    position_error: float
    orientation_error: float
    tick_us: float
    speed_ratio: float
    status: str
    fault: str


def _on_bound(qdot: np.ndarray, kind: BoxKind, sol: Solution) -> np.ndarray:
    mask = np.zeros(len(qdot), dtype=bool)
    tol = AT_LIMIT_RTOL * (1.0 + np.abs(qdot))
    for box in sol.boxes:
        if box.kind is kind:
            mask |= (qdot - box.lower <= tol) | (box.upper - qdot <= tol)
    return mask


def speed_ratio(sol: Solution) -> float:
    """max_i |q̇_i| / v_max,i over the joints with a finite speed limit (NaN if none)."""
    ratio = math.nan
    for box in sol.boxes:
        if box.kind is BoxKind.VELOCITY:
            limit = np.maximum(np.abs(box.lower), np.abs(box.upper))
            finite = np.isfinite(limit) & (limit > 0)
            if finite.any():
                r = float(np.max(np.abs(sol.qdot[finite]) / limit[finite]))
                ratio = r if math.isnan(ratio) else max(ratio, r)
    return ratio


def readout(model: mujoco.MjModel, snap: Snapshot) -> Readout:
    """The numbers of ``snap`` (the last successful solution's, while a fault holds
    the arm)."""
    sol = snap.solution
    if sol is None:
        nan = math.nan
        return Readout(
            nan,
            nan,
            nan,
            (),
            (),
            snap.position_error,
            snap.orientation_error,
            snap.tick_us,
            nan,
            snap.fault or "no tick yet",
            snap.fault,
        )
    names = dof_names(model)
    speed = sol.at_velocity_limit
    position = _on_bound(sol.qdot, BoxKind.POSITION, sol)
    status = sol.status.value + (f" ({sol.reason})" if sol.reason else "")
    return Readout(
        sol.sigma_min,
        sol.manipulability,
        float(sol.damping),
        tuple(n for n, on in zip(names, speed) if on),
        tuple(n for n, on in zip(names, position) if on),
        snap.position_error,
        snap.orientation_error,
        snap.tick_us,
        speed_ratio(sol),
        snap.fault or status,
        snap.fault,
    )


class History:
    """The last :data:`HISTORY_S` seconds of (time, error, speed ratio), for the plot.

    Args:
        rate_hz: How often :meth:`add` is called (samples per second).
    """

    def __init__(self, rate_hz: float):
        n = max(2, int(HISTORY_S * rate_hz))
        self._t: collections.deque[float] = collections.deque(maxlen=n)
        self._error: collections.deque[float] = collections.deque(maxlen=n)
        self._ratio: collections.deque[float] = collections.deque(maxlen=n)

    def add(self, t: float, error_m: float, ratio: float) -> None:
        """One sample: time (s), position error (m), max |q̇|/limit."""
        self._t.append(t)
        self._error.append(error_m)
        self._ratio.append(ratio)

    def __len__(self) -> int:
        return len(self._t)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(time relative to the newest sample (s), error (mm), ratio)."""
        t = np.array(self._t)
        if t.size:
            t = t - t[-1]
        return t, 1e3 * np.array(self._error), np.array(self._ratio)

r"""How limit boxes become one box, and how a command is made to fit it.

- :func:`intersect` — boxes of several limits into one, by an explicit priority rule:
  boxes are taken in the order of their :class:`~qpik.BoxKind` (velocity,
  position, acceleration; see :func:`by_priority`) and each is clipped into the
  intersection of those before it. Where two boxes do not overlap, the earlier kind
  wins and the later one pulls the bound to the nearest edge (a joint outside its
  range returns at no more than its speed limit; an acceleration limit never pushes a
  command past a speed limit).
- :func:`clip` — per-joint clipping (limit mode ``"clip"``: changes the Cartesian
  direction of the motion).
- :func:`scale` — one common factor α ∈ [0, 1] for all joints (limit mode
  ``"scale"``: keeps the direction).
- :func:`scale_to_rows` — the rows ``G q̇ ≤ h`` of row limits, which no per-joint
  operation can express, met in "clip" and "scale" mode by one more common factor
  (possible when ``q̇ = 0`` meets them; otherwise the Solver solves the QP).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from operator import attrgetter, le, mul
from typing import TypeVar

import numpy as np

from .base import Box, BoxLimit

_by_kind = attrgetter("kind")
_LimitT = TypeVar("_LimitT", bound=BoxLimit)


def by_priority(limits: Sequence[_LimitT]) -> list[_LimitT]:
    """``limits`` in the order their boxes win conflicts (by :class:`~qpik.BoxKind`, stable)."""
    return sorted(limits, key=_by_kind)


def intersect(boxes: Sequence[Box], lower: np.ndarray, upper: np.ndarray) -> None:
    r"""Write the priority intersection of ``boxes`` into ``lower`` and ``upper``.

    ``boxes`` come in priority order (the boxes of :func:`by_priority`'s limits):
    :math:`[l, u] \leftarrow [l_1, u_1]`, then for each
    next box :math:`u \leftarrow \mathrm{clip}(u_i, l, u)`,
    :math:`l \leftarrow \mathrm{clip}(l_i, l, u)` (the new u): the result lies inside
    every earlier box and is never empty (:math:`l \le u`). No boxes: ``±inf``.
    """
    if not boxes:
        lower.fill(-np.inf)
        upper.fill(np.inf)
        return
    src_lo, src_hi = boxes[0].lower, boxes[0].upper
    for box in boxes[1:]:
        # clip(a, l, u) = min(max(a, l), u) into lower/upper (the max into a temporary,
        # so safe when src_* are lower/upper themselves); l <= u holds throughout.
        np.minimum(np.maximum(box.upper, src_lo), src_hi, out=upper)
        np.minimum(np.maximum(box.lower, src_lo), upper, out=lower)
        src_lo, src_hi = lower, upper
    if src_lo is not lower:  # a single box
        np.copyto(lower, src_lo)
        np.copyto(upper, src_hi)


def clip(x: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """``x`` clipped joint by joint into the box (a new array)."""
    return np.minimum(np.maximum(x, lower), upper)


def scale(x: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, bool]:
    r"""The largest :math:`\alpha \in [0, 1]` with :math:`\alpha x` in the box, applied.

    Joints whose box excludes 0 (α cannot help them) are clipped afterwards.

    Returns:
        ``(α x clipped, changed)`` — ``changed`` is False when ``x`` already fitted.
    """
    alpha = 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        over = (x > upper) & (upper >= 0)
        under = (x < lower) & (lower <= 0)
        if over.any():
            alpha = min(alpha, float(np.min(upper[over] / x[over])))
        if under.any():
            alpha = min(alpha, float(np.min(lower[under] / x[under])))
    y = np.clip(alpha * x, lower, upper)
    return y, not (alpha == 1.0 and np.array_equal(y, x))


def inside(x: np.ndarray | list[float], lower: np.ndarray, upper: np.ndarray) -> bool:
    """Whether ``lower ≤ x ≤ upper`` everywhere (``x`` an array or a list of floats; a
    NaN is never inside)."""
    # On a handful of joints, plain floats beat two numpy reductions.
    xs = x.tolist() if isinstance(x, np.ndarray) else x
    return all(map(le, lower.tolist(), xs)) and all(map(le, xs, upper.tolist()))


def strictly_inside(x: np.ndarray, lower: np.ndarray, upper: np.ndarray, tol: float) -> bool:
    """Whether every entry of ``x`` is more than ``tol`` away from both bounds."""
    return all(a + tol < v < b - tol for v, a, b in zip(x.tolist(), lower.tolist(), upper.tolist()))


SCALE_MARGIN = 1e-12
"""The relative amount :func:`scale_to_rows` lowers a factor that rounding left over a
row: far below any tolerance a limit is read with, far above the rounding of a row."""
ORIGIN_TOL = 1e-10
"""How far below 0 a row's bound ``h`` (m/s or rad/s) may be and still count as met by
``q̇ = 0`` (read as 0 by :func:`scale_to_rows`): a pair resting at its safety distance
has ``h = γ (d − d_s)/dt = 0`` up to the rounding of its distance, some 1e-14 m/s,
which must not decide between the fitted command and the QP. A separation demanded in
earnest is far larger: 1e-9 m inside d_s asks for 4e-7 m/s at the defaults."""


def rows_met(
    x: np.ndarray, G: np.ndarray, h: np.ndarray, live: Sequence[int] | None = None
) -> bool:
    """Whether ``G x ≤ h`` on every row (exactly; a NaN never meets a row), or on the
    rows ``live`` only when the others are known to be inactive (``0 ≤ +inf``)."""
    # On a few rows, plain floats beat a numpy reduction (as in ``inside``).
    if live is None:
        return all(map(le, (G @ x).tolist(), h.tolist()))
    xs = x.tolist()
    return all(sum(map(mul, G[i].tolist(), xs)) <= h[i] for i in live)


def on_a_row(
    x: np.ndarray, G: np.ndarray, h: np.ndarray, live: Sequence[int] | None, tol: float
) -> bool:
    """Whether ``x`` sits on an active row of ``G x ≤ h`` (``h − g·x ≤ tol (1 + |h|)``);
    over the rows ``live`` only, on plain floats, when the others are known inactive."""
    if live is None:
        return bool(np.any((h < np.inf) & (h - G @ x <= tol * (1.0 + np.abs(h)))))
    xs = x.tolist()
    for i in live:
        bound = float(h[i])
        if bound == math.inf:  # listed, but written inactive
            continue
        if bound - sum(map(mul, G[i].tolist(), xs)) <= tol * (1.0 + abs(bound)):
            return True
    return False


def scale_to_rows(x: np.ndarray, G: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, bool] | None:
    r"""The largest :math:`\beta \in [0, 1]` with :math:`G (\beta x) \le h`, applied.

    Every row :math:`g_i^T x > h_i` needs :math:`\beta \le h_i / g_i^T x`, which works
    when :math:`h_i \ge 0` (the origin meets the row; a bound within
    :data:`ORIGIN_TOL` below 0 is read as 0). Where rounding leaves the binding
    row of :math:`G (\beta x)` a few ulps over :math:`h_i`, β is lowered by a relative
    :data:`SCALE_MARGIN` once, so a command that a factor meets is scaled whatever the
    last bits of the rows. Returns ``(β x, changed)``, or None when no β does (a row
    excludes the origin, e.g. a collision row that demands separation: only the QP can
    find a command then).
    """
    h = np.where((h < 0.0) & (h >= -ORIGIN_TOL), 0.0, h)  # 0 but for rounding
    Gx = G @ x
    over = Gx > h
    if not over.any():
        return x, False
    if np.any(h[over] < 0.0):
        return None
    beta = float(np.min(h[over] / Gx[over]))
    y = beta * x
    if rows_met(y, G, h):
        return y, True
    y = (beta * (1.0 - SCALE_MARGIN)) * x
    return (y, True) if rows_met(y, G, h) else None

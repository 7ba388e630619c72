"""The checks of a tick's arrays that name what is wrong: the previous command, the row
limits' rows and the limits' boxes.

Each has a fast first test on Python floats (a finite sum settles most inputs) and a
plain NumPy test behind it that decides, and names the limit that wrote bad numbers.
They are apart from :mod:`qpik.problem` because the compiled tick runs them on the
problem it writes, too.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .exceptions import InvalidValueError
from .limits.base import Box, BoxLimit
from .validation import all_finite, short_finite

__all__ = ["check_previous", "raise_bad_box", "raise_bad_rows", "rows_ok"]


def check_previous(previous_command: object, nv: int) -> None:
    """The previous command: a finite float vector of shape ``(nv,)``."""
    p = previous_command
    if not (type(p) is np.ndarray and p.dtype == np.float64 and p.shape == (nv,)):
        raise InvalidValueError(
            f"previous_command must be a float array of shape ({nv},), got {p!r}"
        )
    if not short_finite(p):
        raise InvalidValueError(f"previous_command must be finite, got {p.tolist()}")


def rows_ok(G: np.ndarray | None, h: np.ndarray) -> bool:
    """Whether ``G`` is finite (None: not checked, every row limit has ``finite_rows``)
    and ``h`` has no NaN or −inf (+inf marks an inactive row).

    Fast path on floats: a finite sum settles G (else :func:`all_finite` decides, as an
    overflow of finite entries is no error); the sum of ``h`` is NaN for a NaN (or +inf
    with −inf) and −inf for a −inf alone."""
    if G is not None and not short_finite(G):
        return False
    total = sum(h.tolist())
    if total == total and total != -math.inf:
        return True
    return bool(np.all(h > -np.inf))  # a NaN fails the comparison


def raise_bad_rows(row_views: Sequence[tuple]) -> None:
    """Name the row limit that wrote a non-finite G or a NaN / −inf h (``row_views``:
    a problem's ``(limit, G rows, h rows, first row)``)."""
    for limit, G_rows, h_rows, _ in row_views:
        if not (all_finite(G_rows) and bool(np.all(h_rows > -np.inf))):
            raise InvalidValueError(
                f"{type(limit).__name__} wrote non-finite rows: G {G_rows.tolist()}, "
                f"h {h_rows.tolist()}"
            )


def raise_bad_box(boxes: Sequence[Box], limits: Sequence[BoxLimit]) -> None:
    """Name the limit whose box has a NaN or crossed bounds (``boxes[i]`` is
    ``limits[i]``'s), else say that the intersection is bad."""
    for box, limit in zip(boxes, limits):
        if np.isnan(box.lower).any() or np.isnan(box.upper).any() or np.any(box.lower > box.upper):
            raise InvalidValueError(
                f"{type(limit).__name__} returned a box with NaN or crossed bounds: "
                f"lower {box.lower.tolist()}, upper {box.upper.tolist()}"
            )
    raise InvalidValueError("the limits' boxes give a NaN or infinite-wrong-way bound")

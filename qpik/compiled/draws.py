"""Restart configurations in compiled code: :func:`qpik.sampling.keyed_uniform`'s
numbers, drawn one by one, placed as :meth:`qpik.sampling.ConfigurationSampler.place`
places them — the same words, the same floats.

Every constant and product here is a 64-bit unsigned word (numba would take a signed
literal mixed with an unsigned word to a float).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..sampling import MIX_FACTORS, MIX_SHIFTS, STREAM_STEP
from . import cache as _cache  # noqa: F401 - numba's cache stamped by every source

_STEP = np.uint64(STREAM_STEP)
_S1, _S2, _S3 = (np.uint64(s) for s in MIX_SHIFTS)
_A, _B = (np.uint64(f) for f in MIX_FACTORS)
_HIGH = np.uint64(11)
_ONE = np.uint64(1)


@njit(cache=True, nogil=True, inline="always")
def mix64(z: np.uint64) -> np.uint64:
    """:func:`qpik.sampling.mix64` of one word."""
    z = (z ^ (z >> _S1)) * _A
    z = (z ^ (z >> _S2)) * _B
    return z ^ (z >> _S3)


@njit(cache=True, nogil=True, inline="always")
def uniform(state: np.uint64, j: int) -> float:
    """Draw ``j`` of the keyed stream whose first state is ``state``, in [−1, 1)."""
    z = mix64(state + (np.uint64(j) + _ONE) * _STEP)
    return float(z >> _HIGH) * 2.0**-52 - 1.0


@njit(cache=True, nogil=True)
def draw(
    q: np.ndarray, state: np.uint64, first: int, qpos0: np.ndarray, adr: np.ndarray,
    mid: np.ndarray, half: np.ndarray, limited: np.ndarray, shrink: float,
) -> None:  # fmt: skip
    """``q`` ← ``qpos0`` with hinge or slide ``k`` at ``mid[k] + h·u``, ``u`` draw
    ``first + k`` of the stream at ``state`` and ``h = shrink·half[k]`` where
    ``limited[k]`` (``half[k]`` elsewhere)."""
    q[:] = qpos0
    for k in range(adr.shape[0]):
        h = shrink * half[k] if limited[k] else half[k]
        q[adr[k]] = mid[k] + h * uniform(state, first + k)

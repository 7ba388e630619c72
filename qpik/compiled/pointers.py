"""Arrays and MuJoCo structs handed to compiled code by address.

Numba unboxes every NumPy array argument of a call; the tick reads a dozen arrays that
live as long as the plan that uses them (MuJoCo's ``MjData`` buffers and the problem's
arrays never move), so the plan passes their addresses as one integer table — one
argument instead of a dozen — and the compiled code views them with :func:`view`.
Whoever builds such a table keeps the arrays alive beside it, and builds it again when
one of them is replaced.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import carray, njit, types
from numba.extending import intrinsic

from . import cache as _cache  # noqa: F401 - numba's cache stamped by every source


def _as_float_pointer(typingctx, address):  # type: ignore[no-untyped-def]
    """An int64 address as a ``double*`` (compiled code only)."""

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.float64)))

    return types.CPointer(types.float64)(address), codegen


_float_pointer: Any = intrinsic(_as_float_pointer)


@njit(cache=True, inline="always")
def view(address: int, n: int) -> np.ndarray:
    """The ``n`` float64 values at ``address`` as a 1-D array (compiled code only)."""
    return carray(_float_pointer(address), (n,))


def _as_int32_pointer(typingctx, address):  # type: ignore[no-untyped-def]
    """An int64 address as an ``int*`` (compiled code only)."""

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.int32)))

    return types.CPointer(types.int32)(address), codegen


_int32_pointer: Any = intrinsic(_as_int32_pointer)


@njit(cache=True, inline="always")
def int32_view(address: int, n: int) -> np.ndarray:
    """The ``n`` int32 values at ``address`` as a 1-D array (compiled code only)."""
    return carray(_int32_pointer(address), (n,))


def _as_int64_pointer(typingctx, address):  # type: ignore[no-untyped-def]
    """An int64 address as an ``int64*`` (compiled code only)."""

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.int64)))

    return types.CPointer(types.int64)(address), codegen


_int64_pointer: Any = intrinsic(_as_int64_pointer)


@njit(cache=True, inline="always")
def int64_view(address: int, n: int) -> np.ndarray:
    """The ``n`` int64 values at ``address`` as a 1-D array (compiled code only)."""
    return carray(_int64_pointer(address), (n,))


def any_address(array: np.ndarray) -> int:
    """The address of a C-contiguous array's first element (any dtype)."""
    if not array.flags.c_contiguous:
        raise ValueError("a C-contiguous array is needed")
    return int(array.ctypes.data)


def address(array: np.ndarray) -> int:
    """The address of a C-contiguous float64 array's first element."""
    if array.dtype != np.float64 or not array.flags.c_contiguous:
        raise ValueError("a C-contiguous float64 array is needed")
    return int(array.ctypes.data)


@njit(cache=True, inline="always")
def shaped(address: int, shape: tuple) -> np.ndarray:
    """The float64 values at ``address`` as a C-ordered array of ``shape`` (compiled code
    only; cheaper than a view's ``reshape``, which calls out to a helper)."""
    return carray(_float_pointer(address), shape)


@njit(cache=True, inline="always")
def int64_shaped(address: int, shape: tuple) -> np.ndarray:
    """The int64 values at ``address`` as a C-ordered array of ``shape`` (compiled code
    only)."""
    return carray(_int64_pointer(address), shape)

"""The collision rows as a C callback of the kernel: :func:`qpik.compiled.collision.limit_rows`
behind a numba ``cfunc``, whose address a plan with collision limits hands the kernel.

Called by address, the rows are compiled (or loaded from numba's cache) when the first
Solver with collision limits is planned — this module is imported then — and not with
the kernel, whose first compile every Solver on the compiled path waits for.
"""

from __future__ import annotations

from numba import cfunc, types

from . import cache as _cache  # noqa: F401 - numba's cache stamped by every source
from .collision import LIMIT_WIDTH, limit_rows
from .pointers import int64_view

_SIGNATURE = types.int64(
    types.int64, types.int64, types.int64, types.int64, types.int64, types.float64, types.int64
)


@cfunc(_SIGNATURE, cache=True, nogil=True)
def _rows(fns: int, n_fns: int, model: int, data: int, record: int, dt: float, nv: int) -> int:
    """:func:`~qpik.compiled.collision.limit_rows` of the record at address ``record``,
    MuJoCo's functions' addresses at ``fns`` (``n_fns`` of them)."""
    rec = int64_view(record, LIMIT_WIDTH)
    return limit_rows(int64_view(fns, n_fns), model, data, rec, dt, nv)


ADDRESS: int = int(_rows.address)  # type: ignore[arg-type]
"""The callback's address in this process (``kernel``'s header slot ``collide``)."""

"""Backends by name: a closed form, persistent native QP solvers, and qpsolvers.

Names:

- ``"closed_form"`` — the SVD/Cholesky solution of the unconstrained problem (no QP
  solver; bounds are then met by ``limit_mode`` "clip" or "scale").
- ``"daqp"``, ``"osqp"``, ``"proxqp"`` — persistent workspaces through each solver's own
  Python API, warm-started between ticks.
- ``"qpsolvers:<name>"`` — any solver qpsolvers finds installed (``quadprog``,
  ``clarabel``, also ``daqp``/``osqp``/``proxqp`` through the generic path). A plain
  name that has no native backend (e.g. ``"quadprog"``) goes through qpsolvers too.

Whatever the backend, the Solver checks its answers and retries failures with DAQP
(``qpik.backends.chain``).
"""

from __future__ import annotations

import importlib
import importlib.util
from typing import Any

import qpsolvers

from ..exceptions import UnknownBackendError, UnknownNameError
from .base import Backend, BackendResult, ResultStatus
from .closed_form import ClosedFormBackend
from .qpsolvers_backend import QpsolversBackend

CLOSED_FORM = "closed_form"

_NATIVE = {
    "daqp": ("daqp", "qpik.backends.daqp_backend", "DaqpBackend"),
    "osqp": ("osqp", "qpik.backends.osqp_backend", "OsqpBackend"),
    "proxqp": ("proxsuite", "qpik.backends.proxqp_backend", "ProxqpBackend"),
}


def _native_available() -> list[str]:
    return [n for n, (mod, _, _) in _NATIVE.items() if importlib.util.find_spec(mod)]


def available() -> list[str]:
    """Every backend name that works on this machine.

    All of them give bit-identical results for the same inputs, in one process and
    across processes, except ProxQP (``"proxqp"``, ``"qpsolvers:proxqp"``), whose
    answers move at the 1e-14 level from run to run (``Backend.repeatable``).
    """
    qps = list(qpsolvers.available_solvers)
    native = _native_available()
    plain = [s for s in qps if s not in native]
    return [CLOSED_FORM, *native, *plain, *(f"qpsolvers:{s}" for s in qps)]


def make(name: str, **settings: Any) -> Backend:
    """The backend called ``name``, with its settings checked.

    Raises:
        UnknownBackendError: unknown or not installed; lists the available names.
    """
    if not isinstance(name, str) or name not in available():
        raise UnknownBackendError("backend", name, available())
    if name == CLOSED_FORM:
        if settings:
            raise UnknownNameError("closed_form setting", next(iter(settings)), [])
        return ClosedFormBackend()
    if name in _NATIVE:
        _, module, cls = _NATIVE[name]
        return getattr(importlib.import_module(module), cls)(**settings)
    solver = name.split(":", 1)[1] if name.startswith("qpsolvers:") else name
    return QpsolversBackend(solver, **settings)


__all__ = [
    "CLOSED_FORM",
    "Backend",
    "BackendResult",
    "ClosedFormBackend",
    "ResultStatus",
    "available",
    "make",
]

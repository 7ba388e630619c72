"""One lockstep tick's answers for N members: :class:`BatchSolution`, with
:class:`~qpik.Solution`'s diagnostics as arrays."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..solution import AT_LIMIT_RTOL

__all__ = ["BatchSolution", "on_bound"]


@dataclass
class BatchSolution:
    """One lockstep tick's answers, one row per member; :class:`~qpik.Solution`'s
    diagnostics as arrays (the properties, computed when first read).

    Attributes:
        qdot: Joint velocity commands (N × nv, rad/s).
        status: Per member, the :class:`~qpik.Status` ``Solver.solve`` would report
            (OPTIMAL, CLIPPED, SCALED, INACCURATE), or FALLBACK where no checked QP
            answer came back: then ``qdot`` is 0 clipped into the box (hold still).
        lower, upper: The box of each member (N × nv, rad/s).
        qp: Per member, whether the box QP was solved (the closed form left the box).
    """

    qdot: np.ndarray
    status: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    qp: np.ndarray
    monitored: np.ndarray
    """The frame tasks' weighted rows (N × k × nv), the Jacobian σ_min is taken of."""
    speed_limits: np.ndarray | None = None
    """The VelocityLimit box's half-width (nv,), when there is one."""

    @classmethod
    def packed(
        cls,
        out: np.ndarray,
        shape: tuple[int, int, int],
        statuses: np.ndarray,
        speed_limits: np.ndarray | None,
    ) -> BatchSolution:
        """The answers the compiled lockstep packed into one array ``out``
        (``qpik.compiled.lockstep.OUTPUTS``, rows of nv floats) for ``shape`` = (N
        members, nv, k monitored rows); ``statuses`` the Status of each kernel code.
        ``qdot`` is a view of ``out``'s first N rows (which it keeps alive); each other
        field is made from ``out`` when first read — a view, or for ``status`` and
        ``qp`` an array of their own — since a tick's caller often reads only ``qdot``."""
        self = cls.__new__(cls)
        n, nv, k = shape
        self.__dict__["_packed"] = (out, n, nv, k, statuses)
        self.qdot = out[:n] if nv else out[:n, :0]  # read by all
        self.speed_limits = speed_limits
        return self

    def __getattr__(self, name: str) -> object:
        """A field of a packed answer (:meth:`packed`), its view made now and kept."""
        packed = self.__dict__.get("_packed")
        if packed is None or name not in _PACKED:
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        rows, n, nv, k, statuses = packed
        out = rows.reshape(-1)
        a, c = n * nv, (3 + k) * n * nv  # a field's size; the codes' start
        if name == "lower":
            value = out[a : 2 * a].reshape(n, nv)
        elif name == "upper":
            value = out[2 * a : 3 * a].reshape(n, nv)
        elif name == "monitored":
            value = out[3 * a : c].reshape(n, k, nv)
        elif name == "status":
            value = statuses[out[c : c + n].astype(np.intp)]
        else:
            value = out[c + n : c + 2 * n] != 0.0
        self.__dict__[name] = value
        return value

    @property
    def singular_values(self) -> np.ndarray:
        """(N × k) singular values of each member's monitored Jacobian, descending."""
        if not self.monitored.shape[1]:
            return np.full((len(self.qdot), 1), np.nan)
        return np.linalg.svd(self.monitored, compute_uv=False)

    @property
    def sigma_min(self) -> np.ndarray:
        """(N,) each member's smallest singular value σ_min."""
        return self.singular_values[:, -1]

    @property
    def manipulability(self) -> np.ndarray:
        """(N,) Yoshikawa's manipulability Π σ_i of each member's monitored Jacobian."""
        return np.prod(self.singular_values, axis=1)

    @property
    def active_bounds(self) -> np.ndarray:
        """(N × nv) joints whose command sits on a bound of its box (to 1e-9 relative)."""
        return on_bound(self.qdot, self.lower, self.upper)

    @property
    def at_velocity_limit(self) -> np.ndarray:
        """(N × nv) joints whose command sits on a speed limit (to 1e-9 relative)."""
        if self.speed_limits is None:
            return np.zeros(self.qdot.shape, dtype=bool)
        return on_bound(self.qdot, -self.speed_limits, self.speed_limits)


_PACKED = ("status", "lower", "upper", "qp", "monitored")
"""The fields of a packed answer made when first read (:meth:`BatchSolution.packed`)."""


def on_bound(qdot: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(N × nv) whether each command sits on a bound of ``[lo, hi]`` (to 1e-9 relative),
    as :class:`~qpik.Solution` tests it."""
    tol = AT_LIMIT_RTOL * (1.0 + np.abs(qdot))
    return (qdot - lo <= tol) | (hi - qdot <= tol)

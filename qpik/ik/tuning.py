r"""The tuning of the whole-configuration search: one frozen object, read by
:func:`~qpik.solve_ik` (and so :func:`~qpik.solve_ik_all`) and
:func:`~qpik.solve_ik_batch` alike, so the single and the batched search take the same
steps, stall by the same rule and restart from the same spreads.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from ..exceptions import InvalidValueError
from ..validation import is_real_number


@dataclass(frozen=True)
class IKTuning:
    r"""How the search steps, stalls and restarts (the defaults suit the shipped arms;
    ``qpik bench ik`` times the search with them).

    Attributes:
        lm_weight: c of the error-adaptive damping
            :math:`\lambda^2 = c\,\|W e\|^2 + \lambda_0^2` (Levenberg–Marquardt style):
            large far from the target (short, safe steps), vanishing near it (fast final
            convergence). Chan & Lawrence's c = ½ takes short steps and is slower.
        base_damping: λ₀ (task units per rad): keeps a step bounded at a singularity
            even at zero error; above 1e-5, so that λ² stays above the closed form's
            tiny-damping threshold, where the fast step's normal equations are accurate.
        stall_window: Iterations over which the weighted error must fall by
            ``stall_decrease`` (else the attempt has stalled and the search restarts).
        stall_decrease: The fraction by which the weighted error must fall over
            ``stall_window`` iterations.
        range_gain: The ConfigurationLimit's gain per iteration: a step uses at most
            this fraction of the room left to a joint's range.
        restart_spread: ``(s₁, Δs)``: restart k draws each joint from the middle
            ``min(1, s₁ + (k − 1) Δs)`` of its range — the first restarts away from the
            limits, where an attempt fails less often, later ones from the whole range.
        clipped_attempts: Attempts whose steps are clipped into the range box; the later
            ones take the box QP's exact step. A clipped step costs less than an exact
            one where the ranges bind (no QP to solve); the exact step has the larger
            basins near the limits.
    """

    lm_weight: float = 0.02
    base_damping: float = 1e-4
    stall_window: int = 3
    stall_decrease: float = 0.05
    range_gain: float = 0.95
    restart_spread: tuple[float, float] = (0.4, 0.2)
    clipped_attempts: int = 10

    def __post_init__(self) -> None:
        _real(self, "lm_weight", lambda v: v > 0.0, "> 0")
        _real(self, "base_damping", lambda v: v > 1e-5, "> 1e-5")
        _real(self, "stall_decrease", lambda v: 0.0 < v < 1.0, "in (0, 1)")
        _real(self, "range_gain", lambda v: 0.0 < v <= 1.0, "in (0, 1]")
        for name, least in (("stall_window", 1), ("clipped_attempts", 0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise InvalidValueError(f"{name} must be an integer >= {least}, got {value!r}")
        spread = self.restart_spread
        if (
            not isinstance(spread, tuple)
            or len(spread) != 2
            or not all(is_real_number(v) and math.isfinite(v) for v in spread)
            or not 0.0 < spread[0] <= 1.0
            or spread[1] < 0.0
        ):
            raise InvalidValueError(
                f"restart_spread must be (s1, ds) with 0 < s1 <= 1 and ds >= 0, got {spread!r}"
            )
        object.__setattr__(self, "restart_spread", (float(spread[0]), float(spread[1])))

    def spread(self, attempt: int) -> float:
        """The share of each range that restart ``attempt`` (≥ 1) draws from."""
        first, growth = self.restart_spread
        return min(1.0, first + (attempt - 1) * growth)

    def damping(self, weighted_error: float) -> float:
        r""":math:`\lambda = \sqrt{c\,\|W e\|^2 + \lambda_0^2}` for the weighted error
        :math:`\|W e\|`."""
        c, base = self.lm_weight, self.base_damping
        return math.sqrt(c * weighted_error * weighted_error + base * base)


def _real(tuning: IKTuning, name: str, ok, words: str) -> None:
    """Check setting ``name`` and keep it as a float (a 0-d array given could be changed
    in place later: the tuning is a value)."""
    value = getattr(tuning, name)
    if not (is_real_number(value) and math.isfinite(value) and ok(value)):
        raise InvalidValueError(f"{name} must be a finite number {words}, got {value!r}")
    object.__setattr__(tuning, name, float(value))


DEFAULT_TUNING = IKTuning()
"""The tuning the searches use when given none."""

TUNING_FIELDS = tuple(f.name for f in fields(IKTuning))
"""The names of :class:`IKTuning`'s settings."""


def check_tuning(tuning: object) -> IKTuning:
    """``tuning`` if it is an :class:`IKTuning` (None: the default), else refused."""
    if tuning is None:
        return DEFAULT_TUNING
    if not isinstance(tuning, IKTuning):
        raise InvalidValueError(
            f"tuning must be a qpik.ik.IKTuning (settings {list(TUNING_FIELDS)}), got {tuning!r}"
        )
    return tuning

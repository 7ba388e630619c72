r"""Damping schedules: the λ of the term ½λ²‖qdot‖², constant or adaptive.

Let :math:`\sigma_1 \ge \dots \ge \sigma_r` (``r = min(rows, nv)``) be the singular
values of the weighted Jacobian :math:`A` of the watched tasks — by default the tasks
that can become singular (frame tasks), not a posture task stacked under them; see
``Solver(singular_tasks=...)`` —, :math:`\sigma_{\min} = \sigma_r`
and Yoshikawa's manipulability :math:`w = \prod_i \sigma_i = \sqrt{\det(A A^T)}`
(for ``rows ≤ nv``). Per singular direction the closed-form solution has gain
:math:`\sigma/(\sigma^2 + \lambda^2)` instead of :math:`1/\sigma`; its peak,
:math:`1/(2\lambda)` at :math:`\sigma = \lambda`, bounds the joint speed per unit of
task velocity.

- :class:`ConstantDamping` — λ fixed (λ = 0 is the pseudoinverse).
- :class:`ManipulabilityDamping` — Nakamura & Hanafusa (1986), *Inverse kinematic
  solutions with singularity robustness for robot manipulator control*:
  :math:`\lambda^2 = \lambda_{\max}^2 (1 - (w/w_0)^2)` for :math:`w < w_0`, else 0.
- :class:`SingularValueDamping` — Maciejewski & Klein (1988), *Numerical filtering for
  the operation of robotic manipulators through kinematically singular
  configurations*, as written by Chiaverini (1997):
  :math:`\lambda^2 = \lambda_{\max}^2 (1 - (\sigma_{\min}/\varepsilon)^2)` for
  :math:`\sigma_{\min} < \varepsilon`, else 0.
"""

from __future__ import annotations

import abc

import numpy as np

from .exceptions import InvalidValueError
from .validation import check_scalar

DEFAULT_DAMPING = 1e-3
"""λ when none is given (task units per rad/s). λ² = 1e-6 makes ``H = AᵀA + λ²I``
positive definite, so every QP backend (quadprog included) takes the problem of a
redundant arm with a position-only task, and the closed form stays bounded at a
singularity (gain ≤ 1/(2λ)); for σ ≥ 0.032 the gain σ/(σ²+λ²) is within 0.1% of 1/σ.
Pass ``damping=0`` (and ``curvature=0``) for the undamped pseudoinverse. On a redundant
arm H is still ill-conditioned (condition number ≈ 1e6): first-order backends (osqp,
clarabel) then drift in the null space from tick to tick — add a PostureTask, which also
says where that drift goes."""


class DampingSchedule(abc.ABC):
    """Maps the singular values of the task Jacobian to a damping λ ≥ 0."""

    needs_singular_values: bool = True
    """Whether the schedule's call reads the singular values (forces an SVD per tick)."""

    @abc.abstractmethod
    def __call__(self, singular_values: np.ndarray | None) -> float:
        """λ for this tick (task units per rad/s; m/rad for a position task in m)."""


class ConstantDamping(DampingSchedule):
    """λ fixed. λ = 0: undamped pseudoinverse; λ > 0: damped least squares."""

    needs_singular_values = False

    def __init__(self, lam: float = 0.0):
        self.lam = check_scalar(lam, "damping λ")

    def __call__(self, singular_values: np.ndarray | None) -> float:
        return self.lam

    def __repr__(self) -> str:
        return f"ConstantDamping({self.lam})"


class ManipulabilityDamping(DampingSchedule):
    r"""λ² = λ_max² (1 − (w/w₀)²) when w < w₀, else 0 (Nakamura & Hanafusa 1986).

    Args:
        lambda_max: λ at the singularity (w = 0).
        w0: Manipulability below which damping starts (units of Π σ_i).
    """

    def __init__(self, lambda_max: float, w0: float):
        self.lambda_max = check_scalar(lambda_max, "lambda_max")
        self.w0 = check_scalar(w0, "w0", strict=True)

    def __call__(self, singular_values: np.ndarray | None) -> float:
        if singular_values is None:
            raise InvalidValueError("ManipulabilityDamping needs the singular values")
        w = float(np.prod(singular_values))
        if w >= self.w0:
            return 0.0
        return self.lambda_max * float(np.sqrt(1.0 - (w / self.w0) ** 2))

    def __repr__(self) -> str:
        return f"ManipulabilityDamping(lambda_max={self.lambda_max}, w0={self.w0})"


class SingularValueDamping(DampingSchedule):
    r"""λ² = λ_max² (1 − (σ_min/ε)²) when σ_min < ε, else 0 (Maciejewski & Klein 1988).

    Args:
        lambda_max: λ at the singularity (σ_min = 0).
        epsilon: Size of the singular region in σ_min (task units per rad).
    """

    def __init__(self, lambda_max: float, epsilon: float):
        self.lambda_max = check_scalar(lambda_max, "lambda_max")
        self.epsilon = check_scalar(epsilon, "epsilon", strict=True)

    def __call__(self, singular_values: np.ndarray | None) -> float:
        if singular_values is None:
            raise InvalidValueError("SingularValueDamping needs the singular values")
        s_min = float(singular_values.min()) if singular_values.size else 0.0
        if s_min >= self.epsilon:
            return 0.0
        return self.lambda_max * float(np.sqrt(1.0 - (s_min / self.epsilon) ** 2))

    def __repr__(self) -> str:
        return f"SingularValueDamping(lambda_max={self.lambda_max}, epsilon={self.epsilon})"


def as_schedule(damping: float | DampingSchedule) -> DampingSchedule:
    """A schedule from a number (constant λ) or a schedule."""
    if isinstance(damping, DampingSchedule):
        return damping
    if isinstance(damping, bool):
        raise InvalidValueError(f"damping must be a number or a DampingSchedule, got {damping!r}")
    return ConstantDamping(damping)

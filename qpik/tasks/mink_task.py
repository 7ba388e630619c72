"""Use any mink task (ComTask, RelativeFrameTask, KineticEnergyRegularizationTask, ...)
inside a qpik Solver."""

from __future__ import annotations

from typing import Any, cast

import mink
import mujoco
import numpy as np

from ..configuration import Configuration
from ..exceptions import InvalidValueError, QpikError
from ..validation import check_scalar
from .base import Task

_ACCEPTED = (
    "a mink task: a mink.Task (compute_error, compute_jacobian and cost, e.g. "
    "mink.FrameTask) or a mink.tasks.BaseTask that is only a QP objective "
    "(compute_qp_objective, e.g. mink.KineticEnergyRegularizationTask)"
)


class MinkTask(Task):
    r"""Adapter from mink's displacement form to qpik's velocity form.

    mink's QP variable is the displacement :math:`\Delta q = \dot q\,dt`. Dividing
    mink's whole objective by :math:`dt^2` (which leaves its minimiser unchanged) gives
    qpik's form in :math:`\dot q`; a mink task enters in one of two ways.

    **Error tasks** (a ``mink.Task``: ``compute_error``, ``compute_jacobian``,
    ``cost``). A mink task with error :math:`e_m(q)`, Jacobian
    :math:`J_m = \partial e_m/\partial q` and cost :math:`w` enters as qpik's error
    :math:`e = -e_m`, Jacobian :math:`J = J_m` (qpik's :math:`J = -\partial e/\partial q`),
    weights :math:`w`: the rows :math:`w (J_m \dot q + K e_m)` with qpik's gain K in
    1/s — like every qpik task, **K defaults to 1 /s**, and mink's own ``task.gain``
    (α, a dimensionless fraction of the error per tick) is not used. mink asks for
    :math:`J_m \Delta q = -\alpha e_m`, so ``gain = task.gain / dt`` reproduces
    ``mink.solve_ik`` exactly (mink's ``damping`` is qpik's λ²; mink's
    Levenberg–Marquardt term ``lm_damping`` is not carried over).

    **Objective-only tasks** (no error: a ``mink.tasks.BaseTask`` whose
    ``compute_qp_objective`` gives :math:`(H, c)` of
    :math:`\tfrac12 \Delta q^T H \Delta q + c^T \Delta q`, e.g.
    ``mink.KineticEnergyRegularizationTask``). Divided by :math:`dt^2` this is
    :math:`\tfrac12 \dot q^T H \dot q + (c/dt)^T \dot q`, written each tick as ``nv``
    rows :math:`\tfrac12\|A\dot q - b\|^2` (up to a constant) with

    .. math::  A^T A = H, \qquad -A^T b = c / dt,

    from the eigendecomposition :math:`H = V \Lambda V^T`:
    :math:`A = \Lambda^{1/2} V^T` and :math:`b = -\Lambda^{-1/2} V^T c / dt` on the
    eigenvalues above :math:`n_v\,\varepsilon\,\lambda_{\max}` (zero rows for the
    others). :math:`H` must be symmetric positive semidefinite and :math:`c` must lie in
    its range (else the objective is unbounded below): otherwise the tick is refused.
    Such a task has **no gain** (mink uses its objective as it is; ``gain`` stays 0 and
    cannot be set) and no error; it needs ``model`` (its ``nv`` rows). It keeps its
    mink-side state: ``KineticEnergyRegularizationTask`` needs ``task.set_dt(dt)``
    first, as in mink, and its :math:`H = \text{cost}\,M(q)/dt^2` then weighs
    :math:`\tfrac12\,(\text{cost}/dt^2)\,\dot q^T M \dot q` against the other tasks.

    Args:
        task: A mink task (see above).
        gain: K ≥ 0 in 1/s for an error task (default 1 /s); must be left out for an
            objective-only task.
        name: Optional task name.
        can_be_singular: Whether adaptive damping and the diagnostics watch it; default
            True except for mink's ``PostureTask`` and ``DampingTask`` (J = I) and the
            objective-only tasks (regularisers).
        model: MuJoCo model; required for an objective-only task (checked at bind for
            any task).

    Raises:
        InvalidValueError: ``task`` is not a mink task (the message says what is
            accepted), or an objective-only task is given a gain or no model.
    """

    def __init__(
        self,
        task: mink.Task | mink.tasks.BaseTask,
        gain: float | None = None,
        name: str | None = None,
        can_be_singular: bool | None = None,
        model: mujoco.MjModel | None = None,
    ):
        has_rows = hasattr(task, "compute_error") and hasattr(task, "compute_jacobian")
        has_objective = callable(getattr(task, "compute_qp_objective", None))
        if not (has_rows or has_objective):
            raise InvalidValueError(f"MinkTask takes {_ACCEPTED}; got {task!r}")
        self.task = task
        self.objective_only = not has_rows
        self.nv = None if model is None else model.nv
        kind = type(task).__name__
        if self.objective_only:
            if gain is not None:
                raise InvalidValueError(
                    f"mink {kind} is only a QP objective (no error to feed back): "
                    "MinkTask takes no gain for it"
                )
            if model is None:
                raise InvalidValueError(
                    f"MinkTask(mink {kind}) needs model=...: an objective-only task writes nv rows"
                )
            super().__init__(0.0, name)
            self.dim = model.nv
            self._cost = np.ones(model.nv)
        else:
            super().__init__(1.0 if gain is None else gain, name)
            cost = np.atleast_1d(np.asarray(cast("mink.Task", task).cost, dtype=float))
            self.dim = len(cost)
            self._cost = cost
        if can_be_singular is None:
            can_be_singular = not (
                self.objective_only or isinstance(task, mink.PostureTask | mink.DampingTask)
            )
        if not isinstance(can_be_singular, bool):
            raise InvalidValueError(
                f"can_be_singular must be True, False or None, got {can_be_singular!r}"
            )
        self.can_be_singular = can_be_singular

    @property
    def gain(self) -> float:
        """K in 1/s (settable; checked); 0 for an objective-only task (no gain)."""
        return self._gain

    @gain.setter
    def gain(self, value: float) -> None:
        if self.objective_only:
            raise InvalidValueError(
                f"mink {type(self.task).__name__} is only a QP objective: it has no gain"
            )
        self._gain = check_scalar(value, "gain")

    @property
    def weights(self) -> np.ndarray:
        """The mink task's ``cost`` per row (ones for an objective-only task: its rows
        :math:`A` already hold the weights)."""
        return self._cost.copy()

    def bind(self, model: mujoco.MjModel) -> None:
        if self.nv is not None and model.nv != self.nv:
            raise InvalidValueError(
                f"MinkTask was built for nv={self.nv}, the model has nv={model.nv}"
            )

    def _call(self, method: str, configuration: Configuration) -> Any:
        try:
            return getattr(self.task, method)(configuration)
        except mink.MinkError as exc:
            hint = ""
            if isinstance(exc, mink.IntegrationTimestepNotSet):
                hint = " (call task.set_dt(dt) with the control period, as mink requires)"
            raise QpikError(f"mink task {type(self.task).__name__} failed: {exc}{hint}") from exc

    def _rows(self, method: str, configuration: Configuration, shape: tuple) -> np.ndarray:
        if self.objective_only:
            raise QpikError(
                f"mink {type(self.task).__name__} is only a QP objective: it has no "
                f"{method.removeprefix('compute_')}"
            )
        value = np.asarray(self._call(method, configuration), dtype=float)
        if value.shape != shape:
            raise InvalidValueError(
                f"mink task {type(self.task).__name__}.{method} returned shape "
                f"{value.shape}, expected {shape} (MinkTask's rows are fixed by the "
                "task's cost at construction)"
            )
        return value

    def compute_error(self, configuration: Configuration) -> np.ndarray:
        return -self._rows("compute_error", configuration, (self.dim,))

    def compute_jacobian(self, configuration: Configuration) -> np.ndarray:
        return self._rows("compute_jacobian", configuration, (self.dim, configuration.model.nv))

    def compute_objective(self, configuration: Configuration) -> tuple[np.ndarray, np.ndarray]:
        r"""mink's :math:`(H, c)` in Δq (objective-only tasks), checked for shape and
        finiteness."""
        objective = self._call("compute_qp_objective", configuration)
        label = f"mink task {type(self.task).__name__}"
        nv = configuration.model.nv
        try:
            H, c = (np.asarray(x, dtype=float) for x in objective)
        except (TypeError, ValueError) as exc:
            raise InvalidValueError(f"{label} returned no objective (H, c): {exc}") from exc
        if H.shape != (nv, nv) or c.shape != (nv,):
            raise InvalidValueError(
                f"{label} returned H of shape {H.shape} and c of shape {c.shape}; "
                f"expected ({nv}, {nv}) and ({nv},)"
            )
        if not (np.isfinite(H).all() and np.isfinite(c).all()):
            raise InvalidValueError(f"{label} returned a non-finite objective H, c")
        return H, c

    def fill(self, configuration: Configuration, dt: float, A: np.ndarray, b: np.ndarray) -> None:
        if not self.objective_only:
            super().fill(configuration, dt, A, b)
            return
        H, c = self.compute_objective(configuration)
        objective_rows(H, c, dt, A, b, f"mink task {type(self.task).__name__}")

    def __repr__(self) -> str:
        if self.objective_only:
            return f"MinkTask({self.task!r})"
        return f"MinkTask({self.task!r}, gain={self.gain})"


def objective_rows(
    H: np.ndarray, c: np.ndarray, dt: float, A: np.ndarray, b: np.ndarray, label: str
) -> None:
    r"""Write ``A`` (``nv×nv``) and ``b`` with :math:`A^TA = H` and
    :math:`-A^Tb = c/dt`: the objective :math:`\tfrac12\Delta q^TH\Delta q + c^T\Delta q` of
    :math:`\Delta q = \dot q\,dt`, divided by :math:`dt^2`, as rows in :math:`\dot q`.

    Raises:
        InvalidValueError: ``H`` is not symmetric positive semidefinite, or ``c`` has a
            part outside the range of ``H`` (the objective has no minimum).
    """
    nv = H.shape[0]
    size = float(np.abs(H).max()) if nv else 0.0
    if float(np.abs(H - H.T).max(initial=0.0)) > 1e-9 * size:
        raise InvalidValueError(f"{label}: H is not symmetric")
    eigenvalues, V = np.linalg.eigh(0.5 * (H + H.T))
    top = float(eigenvalues.max(initial=0.0))
    if eigenvalues.size and eigenvalues.min() < -1e-9 * top:
        raise InvalidValueError(
            f"{label}: H is not positive semidefinite (eigenvalue {eigenvalues.min():.3g})"
        )
    kept = eigenvalues > nv * np.finfo(float).eps * top
    Vc = V.T @ c
    # c must lie in range(H); a part outside it is a linear cost with no curvature.
    outside = float(np.linalg.norm(Vc[~kept]))
    if outside > 1e-8 * float(np.linalg.norm(c)):
        raise InvalidValueError(
            f"{label}: c has a part outside the range of H (norm {outside:.3g}): the "
            "objective has no minimum"
        )
    root = np.sqrt(eigenvalues[kept])
    A.fill(0.0)
    b.fill(0.0)
    A[: root.size] = root[:, None] * V[:, kept].T
    b[: root.size] = -Vc[kept] / (root * dt)

r"""Speed scaling near singularities: slow the command down as the watched task Jacobian
loses rank, but only while the command drives it toward the singularity.

In the spirit of MoveIt Servo's singularity handling: a damped solve stays bounded at a
singularity, but the arm may still rush into one. :class:`SingularitySpeedScaling`
gives a factor :math:`f \in [0, 1]` by which the Solver multiplies the command after
the solve (``Solver(speed_scaling=...)``, reported as ``Solution.speed_factor``):

.. math::

    f = \begin{cases}
        1 & \sigma_{\min} \ge \sigma_{\mathrm{slow}}
            \ \text{or the command moves away from the singularity,} \\
        \mathrm{clip}\!\left(\dfrac{\sigma_{\min} - \sigma_{\mathrm{stop}}}
            {\sigma_{\mathrm{slow}} - \sigma_{\mathrm{stop}}},\ 0,\ 1\right)
            & \text{otherwise,}
    \end{cases}

with :math:`\sigma_{\min}` the smallest singular value of the problem's watched rows
(``Layout.monitored``: the frame tasks by default, weighted as in the problem), in the
task's units per rad (m/rad for a position task in m). "Toward" means that
:math:`\sigma_{\min}` is smaller at the configuration advanced a small step along the
command, :math:`q \oplus \delta\,\dot q/\|\dot q\|` (:math:`\delta = 10^{-3}` rad by
default), than at :math:`q`. Moving away is never slowed, so an arm stopped at
:math:`\sigma_{\mathrm{stop}}` can always leave.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from .configuration import Configuration
from .exceptions import InvalidValueError
from .limits import handling
from .problem import Layout, Problem
from .validation import check_scalar


class SingularitySpeedScaling:
    r"""Scale the command by :math:`f \in [0, 1]` as :math:`\sigma_{\min}` falls from
    ``slowdown`` to ``stop`` while moving toward the singularity (module docstring).

    The defaults suit a position-only frame task of unit cost on a UR5e-sized arm: on
    the UR5e's ``attachment_site`` :math:`\sigma_{\min}` is 0.30 m/rad at ``home``, above
    0.057 m/rad in 95 % of random configurations (median 0.17), and falls roughly as
    :math:`0.2\,|q_{\mathrm{elbow}}|` m/rad as the arm straightens (elbow → 0 with the
    wrist in line): slowing starts near an elbow angle of 0.25 rad and stops near 0.05 rad.
    For a pose task the orientation rows (rad/rad) take part too; scale the thresholds
    with the task's costs.

    Only when :math:`\sigma_{\min} <` ``slowdown`` is there extra work: one forward
    kinematics on a private scratch configuration, the watched tasks' rows there
    (their ``fill``, into private buffers) and one SVD. The user's configuration is not
    touched, and the factor depends only on its arguments.

    Args:
        slowdown: :math:`\sigma_{\mathrm{slow}} > 0`, where slowing starts (units of the
            watched rows' singular values: m/rad for a position task).
        stop: :math:`0 < \sigma_{\mathrm{stop}} <` ``slowdown``, where the command toward
            the singularity stops.
        step: :math:`\delta > 0`, the length of the probing step along
            :math:`\dot q/\|\dot q\|` (rad for hinges; keep it well below the distance
            between the thresholds, in joint space).

    Raises:
        InvalidValueError: a threshold or the step is not a finite number > 0, or
            ``stop >= slowdown``.
    """

    def __init__(self, slowdown: float = 0.05, stop: float = 0.01, step: float = 1e-3):
        self.slowdown = check_scalar(slowdown, "slowdown", strict=True)
        self.stop = check_scalar(stop, "stop", strict=True)
        if not self.stop < self.slowdown:
            raise InvalidValueError(
                f"stop must be below slowdown (0 < stop < slowdown), got stop={stop!r}, "
                f"slowdown={slowdown!r}"
            )
        self.step = check_scalar(step, "step", strict=True)
        self._scratch: Configuration | None = None
        self._rows: tuple | None = None  # (layout, A, b, [(task, A rows, b rows)])

    def ramp(self, sigma_min: float) -> float:
        """The factor toward the singularity: 1 at ``slowdown`` and above, linear down
        to 0 at ``stop``, 0 below."""
        f = (sigma_min - self.stop) / (self.slowdown - self.stop)
        return min(1.0, max(0.0, f))

    @staticmethod
    def sigma_min(problem: Problem) -> float:
        r""":math:`\sigma_{\min}` of the problem's watched rows: from
        ``problem.singular_values`` when the damping schedule computed them, else from
        ``problem.A`` (``inf`` when no row is watched)."""
        s = problem.singular_values
        if s is None:
            monitored = problem.layout.monitored if problem.layout is not None else None
            A = problem.A if monitored is None else problem.A[monitored]
            if A.shape[0] == 0:
                return math.inf
            s = np.linalg.svd(A, compute_uv=False)
        return float(s.min()) if s.size else math.inf

    def factor(self, configuration: Configuration, problem: Problem, qdot: np.ndarray) -> float:
        """The factor for command ``qdot`` (rad/s) of ``problem``, built at
        ``configuration`` this tick.

        Raises:
            InvalidValueError: ``problem`` has no layout (not from ``build_problem``),
                was built for another model, or ``qdot`` is not a finite ``nv`` vector.
        """
        layout = problem.layout
        if layout is None:
            raise InvalidValueError(
                "SingularitySpeedScaling needs the problem of this tick (from build_problem, "
                "with its layout), not a copy"
            )
        if configuration.model is not layout.model:
            raise InvalidValueError(
                "the problem was built for another model than the configuration's"
            )
        nv = layout.nv
        if not (type(qdot) is np.ndarray and qdot.shape == (nv,) and qdot.dtype.kind == "f"):
            raise InvalidValueError(f"qdot must be a float array of shape ({nv},), got {qdot!r}")
        sigma = self.sigma_min(problem)
        if sigma >= self.slowdown:  # the common case: no extra kinematics
            return 1.0
        values = qdot.tolist()
        speed = math.sqrt(sum(v * v for v in values))
        if not math.isfinite(speed):
            raise InvalidValueError(f"qdot must be finite, got {values}")
        if speed == 0.0:
            return 1.0
        if self._sigma_min_ahead(configuration, layout, qdot / speed) >= sigma:
            return 1.0  # moving away (or along a level set): never slowed
        return self.ramp(sigma)

    def _sigma_min_ahead(
        self, configuration: Configuration, layout: Layout, direction: np.ndarray
    ) -> float:
        r""":math:`\sigma_{\min}` of the watched rows at :math:`q \oplus \delta\,u`, on
        the scratch configuration (the watched tasks' rows are filled there; ``A`` does
        not depend on ``dt``, which the tasks are given as 1 s)."""
        model = configuration.model
        scratch = self._scratch
        if scratch is None or scratch.model is not model:
            scratch = self._scratch = Configuration(model)
        qpos = scratch.data.qpos
        qpos[:] = configuration.data.qpos
        mujoco.mj_integratePos(model, qpos, direction, self.step)
        scratch.update()
        if self._rows is None or self._rows[0] is not layout:
            dims = [
                layout.row_slices[t].stop - layout.row_slices[t].start
                for t in layout.singular_tasks
            ]
            A, b = np.zeros((sum(dims), model.nv)), np.zeros(sum(dims))
            starts = np.cumsum([0, *dims])
            views = [
                (t, A[s : s + n], b[s : s + n])
                for t, s, n in zip(layout.singular_tasks, starts.tolist(), dims)
            ]
            self._rows = (layout, A, b, views)
        _, A, _, views = self._rows
        if A.shape[0] == 0:
            return math.inf
        for task, A_rows, b_rows in views:
            task.fill(scratch, 1.0, A_rows, b_rows)
        return float(np.linalg.svd(A, compute_uv=False).min())

    def __repr__(self) -> str:
        return (
            f"SingularitySpeedScaling(slowdown={self.slowdown}, stop={self.stop}, step={self.step})"
        )


def scaled_command(
    scaling: SingularitySpeedScaling, configuration: Configuration, P: Problem, qdot: np.ndarray
) -> tuple[np.ndarray, float]:
    """The command ``qdot`` (rad/s) times ``scaling``'s factor and the factor applied,
    kept inside ``P``'s box; a factor that would break a row excluding the origin is
    not applied (factor 1), because the unscaled command is the one that meets it.

    Raises:
        InvalidValueError: the factor is not a number in [0, 1].
    """
    factor = scaling.factor(configuration, P, qdot)
    if isinstance(factor, bool) or not 0.0 <= factor <= 1.0:
        raise InvalidValueError(
            f"{type(scaling).__name__}.factor returned {factor!r}, not a number in [0, 1]"
        )
    if factor == 1.0:
        return qdot, 1.0
    y = handling.clip(factor * qdot, P.lower, P.upper)
    if P.has_rows and not handling.rows_met(y, P.G, P.h):
        return qdot, 1.0
    return y, float(factor)

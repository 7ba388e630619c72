r"""One iteration of batch IK (:func:`qpik.solve_ik`): the damped Gauss–Newton step of a
:class:`~qpik.FrameTask` with gain 1 and step :math:`\Delta t = 1`, kept inside the ranges.

At the iterate :math:`q_k`, with the task rows :math:`J` and :math:`b = W e(q_k)` (gain 1,
a resting target: the weighted error), and the :class:`~qpik.ConfigurationLimit`'s box
:math:`g\,(q_{\min} - q_k) \le \Delta q \le g\,(q_{\max} - q_k)` with gain :math:`g` =
``RANGE_GAIN``, two steps:

.. math::

    \text{clipped: } \Delta q_k = \mathrm{clip}_{\text{box}}\big((J^T J + \lambda^2 I)^{-1}
    J^T b\big), \qquad
    \text{exact: } \Delta q_k = \arg\min_{\text{box}} \tfrac12 \|J \Delta q - b\|^2 +
    \tfrac12 \lambda^2 \|\Delta q\|^2,

and :math:`q_{k+1} = q_k \oplus \Delta q_k` — the Solver's ``limit_mode="clip"`` and
``"qp"``. The clipped step costs about half the exact one where the ranges bind (on the
Panda, most steps); the exact one has the larger basins near the limits.
:func:`qpik.solve_ik` takes clipped steps on its first attempts and exact ones after
(:data:`qpik.ik.CLIPPED_ATTEMPTS`). Two implementations of each step, held equal by a
test:

- :class:`SolverIteration`, the plain one: qpik's :class:`~qpik.Solver` (FrameTask +
  ConfigurationLimit, the damping set per iteration), any joint types;
- :class:`FastIteration`, the fast path for models whose joints are all hinges and
  slides (``q`` a plain vector, :math:`\oplus` = +): the same :class:`~qpik.FrameTask`
  rows written into one :class:`~qpik.problem.Problem`, the Solver's closed form,
  clipped on floats or — for the exact step, when it leaves the box — the box QP's
  answer (the clamped closed form when its KKT conditions hold, else the checked DAQP
  backend, :class:`~qpik.backends.chain.BackendChain`), and MuJoCo's kinematics called
  directly — no per-tick layers.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from . import backends
from .backends.chain import BackendChain
from .backends.closed_form import dls, solve_clamped
from .configuration import Configuration
from .damping import DampingSchedule
from .exceptions import InvalidValueError
from .limits import ConfigurationLimit, handling
from .problem import Problem
from .solver import Solver
from .tasks import FrameTask

RANGE_GAIN = 0.95
"""The ConfigurationLimit's gain per iteration: a step uses at most 95% of the room left."""
_SCALAR = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))


def has_scalar_joints(model: mujoco.MjModel) -> bool:
    """Whether every joint is a hinge or a slide (then ``nq == nv`` and ``q ⊕ Δq = q + Δq``):
    the models :class:`FastIteration` takes."""
    return all(int(t) in _SCALAR for t in model.jnt_type) and model.nq == model.nv


def ranges(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """``(q_min, q_max)`` over ``qpos`` (rad, m): the limited hinges' and slides' ranges,
    ``∓inf`` elsewhere (ball and free joints' entries included)."""
    limit = ConfigurationLimit(model, gain=RANGE_GAIN)
    lo, hi = np.full(model.nq, -np.inf), np.full(model.nq, np.inf)
    lo[limit.qpos_indices], hi[limit.qpos_indices] = limit.q_min, limit.q_max
    return lo, hi


class Wrap:
    r"""The hinges whose range spans at least 2π (or that are unlimited): an angle and
    the same angle ± 2π are one pose, so these joints can be kept in the window
    :math:`c \pm \pi` around their range's centre :math:`c`, which their range contains
    — then a step meets their range only when it exceeds π.

    Attributes:
        mask: Over ``qpos``, the wrapping hinges.
    """

    def __init__(self, model: mujoco.MjModel):
        self.mask = np.zeros(model.nq, dtype=bool)
        centre = np.zeros(model.nq)
        for j in range(model.njnt):
            if int(model.jnt_type[j]) != int(mujoco.mjtJoint.mjJNT_HINGE):
                continue
            lo, hi = model.jnt_range[j]
            a = model.jnt_qposadr[j]
            if not model.jnt_limited[j]:
                self.mask[a] = True
            elif hi - lo >= 2.0 * math.pi - 1e-9:
                self.mask[a], centre[a] = True, 0.5 * (lo + hi)
        self._idx = np.flatnonzero(self.mask)
        self._centre = centre[self._idx]
        self._lo, self._hi = ranges(model)

    def __bool__(self) -> bool:
        return bool(self.mask.any())

    @property
    def windows(self) -> list[tuple[int, float]]:
        """``(qpos index, centre c)`` of each wrapping hinge (rad)."""
        return list(zip(self._idx.tolist(), self._centre.tolist()))

    def central(self, q: np.ndarray) -> None:
        """Move the wrapping joints of ``q`` (in place) into their windows ``c ± π``."""
        i, c = self._idx, self._centre
        w = q[i] - c
        w += math.pi
        np.remainder(w, 2.0 * math.pi, out=w)
        w += c - math.pi
        q[i] = w

    def central_rows(self, Q: np.ndarray) -> None:
        """:meth:`central` on every row of ``Q`` (N × nq), in place."""
        i, c = self._idx, self._centre
        Q[:, i] = c + np.remainder(Q[:, i] - c + math.pi, 2.0 * math.pi) - math.pi

    def nearest(self, q: np.ndarray, reference: np.ndarray) -> np.ndarray:
        """``q`` with each wrapping joint at its angle ± 2πk nearest ``reference``'s
        (inside ``reference ± π``), moved by 2π back into the range where that left it."""
        return self.nearest_rows(q[None], reference[None])[0]

    def nearest_rows(self, Q: np.ndarray, references: np.ndarray) -> np.ndarray:
        """:meth:`nearest` on every row of ``Q`` (N × nq) against the same row of
        ``references`` (a new array)."""
        Q, m = Q.copy(), self.mask
        r = references[:, m]
        w = r + np.remainder(Q[:, m] - r + math.pi, 2.0 * math.pi) - math.pi
        lo, hi = self._lo[m], self._hi[m]
        w = np.where(w < lo, w + 2.0 * math.pi, np.where(w > hi, w - 2.0 * math.pi, w))
        Q[:, m] = w
        return Q

    def distance(self, a: np.ndarray, b: np.ndarray) -> float:
        """Largest joint difference ``|a − b|`` (rad, m), modulo 2π on the wrapping joints."""
        d = a - b
        d[self.mask] = np.remainder(d[self.mask] + math.pi, 2.0 * math.pi) - math.pi
        return float(np.max(np.abs(d), initial=0.0))


class _SetDamping(DampingSchedule):
    """λ as the iteration sets it (the error-adaptive rule of :mod:`qpik.ik`)."""

    needs_singular_values = False

    def __init__(self) -> None:
        self.lam = 0.0

    def __call__(self, singular_values: np.ndarray | None) -> float:
        return self.lam


class SolverIteration:
    """The plain iteration: qpik's Solver with the FrameTask and a ConfigurationLimit.

    Args:
        configuration: The iterate (changed in place).
        task: The FrameTask, gain 1, target set.
    """

    def __init__(self, configuration: Configuration, task: FrameTask):
        self.configuration = configuration
        self._damping = _SetDamping()
        limit = ConfigurationLimit(configuration.model, gain=RANGE_GAIN)
        self._solvers = {
            exact: Solver([task], [limit], damping=self._damping, limit_mode=mode)
            for exact, mode in ((False, "clip"), (True, "qp"))
        }
        self._task, self._weights = task, task.weights
        self._wrap = Wrap(configuration.model)

    def restart(self, q: np.ndarray) -> None:
        """A new attempt from ``q`` (``nq``, inside the ranges): warm starts forgotten,
        the wrapping joints moved into their windows, FK."""
        for solver in self._solvers.values():
            solver.reset()
        q = np.array(q, dtype=float)
        if self._wrap:
            self._wrap.central(q)
        self.configuration.update(q)

    def error(self) -> np.ndarray:
        """The weighted error ``b = W e`` at the current iterate (kept rows)."""
        return self._task.compute_error(self.configuration) * self._weights

    def step(self, lam: float, exact: bool = False) -> None:
        """``q ← q ⊕ Δq``, the step with damping ``lam`` at the current iterate — clipped
        into the box, or with ``exact`` the box QP's — the wrapping joints moved into
        their windows (:class:`Wrap`), then FK."""
        self._damping.lam = lam
        cfg = self.configuration
        qdot = self._solvers[exact].solve(cfg, 1.0).qdot
        cfg.integrate_inplace(qdot, 1.0)
        if self._wrap:
            q = cfg.q.copy()
            self._wrap.central(q)
            cfg.update(q)


class FastIteration:
    """The fast path of :class:`SolverIteration` (hinges and slides only; module docstring).

    Args:
        configuration: The iterate (changed in place); its model has scalar joints only.
        task: The FrameTask, gain 1, target set (its rows are the problem's).
    """

    def __init__(self, configuration: Configuration, task: FrameTask):
        model = configuration.model
        if not has_scalar_joints(model):
            raise InvalidValueError("FastIteration needs a model with hinges and slides only")
        self.configuration = configuration
        self._task = task
        task.prepare(configuration)
        self._P = Problem(task.dim, model.nv)
        lo, hi = ranges(model)
        wrap = Wrap(model)
        self._wrap = wrap if wrap else None
        self._glo, self._ghi = RANGE_GAIN * lo, RANGE_GAIN * hi
        self._gq = np.empty(model.nq)
        self._chain = BackendChain(backends.make("daqp"), "daqp")  # the exact step's QP
        # The bounds as floats, for the per-step clip.
        self._glo_f, self._ghi_f = self._glo.tolist(), self._ghi.tolist()
        self._lo_f, self._hi_f = lo.tolist(), hi.tolist()
        self._windows = wrap.windows

    def restart(self, q: np.ndarray) -> None:
        """As :meth:`SolverIteration.restart`."""
        self._chain.reset()
        cfg = self.configuration
        cfg.data.qpos[:] = q
        self._kinematics()

    def error(self) -> np.ndarray:
        """As :meth:`SolverIteration.error` (a view on the problem's ``b``, valid until
        the next step); the task's rows ``J`` are written with it."""
        P = self._P
        self._task.fill(self.configuration, 1.0, P.A, P.b)
        return P.b

    def step(self, lam: float, exact: bool = False) -> None:
        """As :meth:`SolverIteration.step`, from the rows of the last :meth:`error`: the
        closed form, clipped into the box or, with ``exact``, when it leaves the box the
        box QP's answer — by :func:`~qpik.backends.closed_form.solve_clamped` when the
        closed form's violators are its active set (KKT-certified), else the checked
        DAQP (clipped should DAQP and its rescue both fail); ``q ← q + Δq`` (kept inside
        the ranges against rounding), then the kinematics."""
        P = self._P
        # The Solver's closed form (λ ≥ BASE_DAMPING: λ² ≥ 1e-8, never "tiny"): the
        # smaller normal system — rows × rows for a pose task on 6 or more joints,
        # κ(A)², not the redundant arm's κ of AᵀA + λ²I.
        x = dls(P.A, P.b, lam * lam)
        q = self.configuration.data.qpos
        qs, g = q.tolist(), RANGE_GAIN  # a handful of joints: floats
        # The box g (q_min − q) ≤ Δq ≤ g (q_max − q) of the ConfigurationLimit at dt = 1.
        xs = [
            min(max(d, lo - g * v), hi - g * v)
            for v, d, lo, hi in zip(qs, x.tolist(), self._glo_f, self._ghi_f)
        ]
        if exact and xs != x.tolist():  # the closed form left the box: the QP's step
            xs = self._box_qp(x, q, lam).tolist()
        q[:] = self._next(qs, xs)
        cfg = self.configuration
        mujoco.mj_kinematics(cfg.model, cfg.data)
        mujoco.mj_comPos(cfg.model, cfg.data)

    def _box_qp(self, x: np.ndarray, q: np.ndarray, lam: float) -> np.ndarray:
        """The box QP's answer when the closed form ``x`` leaves the box (see
        :meth:`step`)."""
        P = self._P
        P.damping = lam
        P.diag.fill(lam * lam)
        gq = np.multiply(q, RANGE_GAIN, out=self._gq)
        np.subtract(self._glo, gq, out=P.lower)
        np.subtract(self._ghi, gq, out=P.upper)
        y = solve_clamped(P, x)
        if y is None:
            answer = self._chain.solve(P, x)
            y = answer.x if answer.x is not None else handling.clip(x, P.lower, P.upper)
        return y

    def _next(self, qs: list[float], xs: list[float]) -> list[float]:
        """``q + Δq`` kept inside the ranges (against rounding), the wrapping joints
        moved into their windows (:meth:`Wrap.central`, here in floats)."""
        q = [min(max(v + d, a), b) for v, d, a, b in zip(qs, xs, self._lo_f, self._hi_f)]
        for i, c in self._windows:
            if not c - math.pi <= q[i] < c + math.pi:
                q[i] = c + math.remainder(q[i] - c, 2.0 * math.pi)
        return q

    def _kinematics(self) -> None:
        """The wrapping joints into their windows, then MuJoCo's kinematics as mink's
        ``update`` runs them (frame poses and the Jacobians' inputs)."""
        cfg = self.configuration
        if self._wrap is not None:
            self._wrap.central(cfg.data.qpos)
        mujoco.mj_kinematics(cfg.model, cfg.data)
        mujoco.mj_comPos(cfg.model, cfg.data)


def make_iteration(configuration: Configuration, task: FrameTask, fast: bool = True):
    """The fast iteration where the model allows it (and ``fast``), else the plain one."""
    if fast and has_scalar_joints(configuration.model) and configuration.model.neq == 0:
        return FastIteration(configuration, task)
    return SolverIteration(configuration, task)


def lm_damping(weighted_error: float, weight: float, base: float) -> float:
    r""":math:`\lambda = \sqrt{c\,\|W e\|^2 + \lambda_0^2}` (c = ``weight``, λ₀ = ``base``)."""
    return math.sqrt(weight * weighted_error * weighted_error + base * base)

r"""Batch IK: a whole configuration :math:`q` with :math:`f(q) = x_d`, for planning.

:func:`solve_ik` iterates qpik's own tick — a :class:`~qpik.FrameTask` with gain
1 (so that :math:`v^* = e`, a full Gauss–Newton step), the
:class:`~qpik.ConfigurationLimit` and a :class:`~qpik.Solver` — with an *iteration step*
:math:`\Delta t = 1` instead of a control period:

.. math::

    q_{k+1} = q_k \oplus \dot q_k, \qquad
    \dot q_k = \arg\min \tfrac12 \|W (J \dot q - e(q_k))\|^2 + \tfrac12 \lambda_k^2
    \|\dot q\|^2 \quad \text{s.t. } q_k \oplus \dot q_k \text{ inside the ranges}.

The damping adapts to the error, Levenberg–Marquardt style (as in Chan & Lawrence's
and Sugihara's methods): :math:`\lambda_k^2 = c\,\|W e(q_{k-1})\|^2 + \lambda_0^2`
(:data:`LM_WEIGHT`; the error of the iterate before, as each solve evaluates the error
at its own iterate; :math:`q_{-1} = q_0`), large far from the target (short, safe steps)
and vanishing near it (fast final convergence).
Every iterate stays inside the joint ranges (the ConfigurationLimit at gain 0.95 lets
a step use 95% of the room left).

**Termination rule.** An attempt stops when both errors are within their tolerances
(success), after ``max_iterations`` iterations, or when it stalls: the weighted error
fell by less than 1% over :data:`STALL_WINDOW` iterations. A failed attempt restarts
from a configuration drawn uniformly within the ranges (``numpy`` generator seeded by
``seed``), at most ``restarts`` times. So a call runs at most
``(restarts + 1) · max_iterations`` iterations — bounded, whatever the target — and
the same arguments give the same answer. Unreachable targets end with
``success=False`` and the closest configuration found.

**Which solution.** The first attempt starts at ``q0`` (else the given configuration's
``q``, else ``posture``, else the model's ``home`` keyframe, else ``qpos0``); each step
is the damped minimum-norm one, so the iteration ends on the solution branch it reaches
from there — for a start near the posture, normally the nearest one. A ``q0`` outside
the ranges (a real robot's reading) is first clipped into them.

**Collisions** (``check_collisions=True``): a converged configuration is tested with
MuJoCo's collision detection on the pairs of :func:`~qpik.limits.collision_pairs`
(links against links, not adjacent, and against the floor); one with a penetrating
contact counts as a failure and the search restarts. When no attempt is free, the
result names the colliding geom pairs.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field, replace

import mink
import mujoco
import numpy as np

from .configuration import Configuration
from .damping import DampingSchedule
from .exceptions import InvalidValueError
from .limits import ConfigurationLimit
from .limits.collision_pairs import _geom_name, collision_pairs
from .sampling import random_configuration
from .solver import Solver
from .tasks import FrameTask
from .validation import as_float_array, check_scalar

STALL_WINDOW = 5
"""Iterations over which the weighted error must fall by 1% (else the attempt stalls;
5 gave the Panda a p95 of 6.8 ms against 9.9 ms with 8, on 200 random poses)."""
LM_WEIGHT = 0.02
r"""c of the damping :math:`\lambda^2 = c\,\|W e\|^2 + \lambda_0^2`. On 200 random
reachable poses per arm (all solved for every c from 0.005 to 2): c = 0.02 gave UR5e
median 0.82 ms / p95 4.4 ms and Panda 0.94 / 5.0 ms; Chan & Lawrence's ½ gave 1.12 / 8.1
and 0.96 / 6.6 ms (short steps far from the target)."""
BASE_DAMPING = 1e-4
"""λ₀ of the error-adaptive damping (task units per rad): keeps a step bounded at a
singularity even at zero error."""
RANGE_GAIN = 0.95
"""The ConfigurationLimit's gain per iteration: a step uses at most 95% of the room left."""
_SCRATCH = threading.local()
"""Per thread, the last few models' scratch configurations (an MjData costs ~0.5 ms to
make, a whole solve ~1 ms): ``_SCRATCH.cache = {id(model): (model, Configuration)}``."""
_SCRATCH_SIZE = 4


def _scratch(model: mujoco.MjModel, q: np.ndarray) -> Configuration:
    """This thread's scratch configuration of ``model``, set to ``q`` (the caller's own
    configuration is never used)."""
    cache = getattr(_SCRATCH, "cache", None)
    if cache is None:
        cache = _SCRATCH.cache = {}
    entry = cache.get(id(model))
    if entry is None or entry[0] is not model:
        if len(cache) >= _SCRATCH_SIZE:
            cache.pop(next(iter(cache)))
        entry = cache[id(model)] = (model, Configuration(model))
    cfg = entry[1]
    cfg.update(q)
    return cfg


@dataclass(frozen=True)
class IKResult:
    """What :func:`solve_ik` found.

    Attributes:
        success: Both errors within the tolerances (and, with collision checks, no
            penetrating contact).
        q: The configuration (``nq``), inside the joint ranges: the solution, or the
            closest one found.
        position_error: ``‖p_d − p(q)‖`` (m).
        orientation_error: ``‖log(R_d R(q)ᵀ)‖`` (rad); 0 for a position-only target.
        iterations: Iterations over all attempts.
        restarts: Attempts after the first.
        collisions: The penetrating geom pairs of ``q`` (``"a–b"``), when checked.
    """

    success: bool
    q: np.ndarray
    position_error: float
    orientation_error: float
    iterations: int
    restarts: int
    collisions: tuple[str, ...] = field(default=())


class _ErrorDamping(DampingSchedule):
    """λ set by the iteration from the error (module docstring)."""

    needs_singular_values = False

    def __init__(self) -> None:
        self.lam = BASE_DAMPING

    def __call__(self, singular_values: np.ndarray | None) -> float:
        return self.lam


def solve_ik(
    model_or_configuration: mujoco.MjModel | Configuration,
    frame_name: str,
    target: object,
    frame_type: str = "site",
    *,
    q0: np.ndarray | None = None,
    posture: np.ndarray | None = None,
    position_tolerance: float = 1e-4,
    orientation_tolerance: float = 1e-3,
    max_iterations: int = 100,
    restarts: int = 20,
    seed: int = 0,
    check_collisions: bool = False,
) -> IKResult:
    """A configuration that puts frame ``frame_name`` at ``target`` (module docstring).

    Args:
        model_or_configuration: The model, or a configuration whose ``q`` is the start
            (it is not changed).
        frame_name, frame_type: The frame ("site", "body" or "geom").
        target: A 4×4 pose ``T_world_frame`` (m), a ``mink.SE3``, or a 3-vector
            (position only, m).
        q0: Start configuration (``nq``), clipped into the ranges.
        posture: Preferred configuration (``nq``): the start when neither ``q0`` nor a
            configuration is given.
        position_tolerance: m, > 0.
        orientation_tolerance: rad, > 0 (unused for a position-only target).
        max_iterations: Per attempt, ≥ 1.
        restarts: Attempts from random configurations after the first, ≥ 0.
        seed: Seed of the restarts' random configurations.
        check_collisions: Refuse configurations with penetrating contacts.

    Raises:
        InvalidValueError, InvalidFrameError, UnknownNameError: bad input (the message
            names it); never for a target that cannot be reached.
    """
    if isinstance(model_or_configuration, Configuration):
        model, start = model_or_configuration.model, model_or_configuration.q.copy()
    elif isinstance(model_or_configuration, mujoco.MjModel):
        model, start = model_or_configuration, None
    else:
        raise InvalidValueError(
            f"solve_ik needs a mujoco.MjModel or a qpik.Configuration, got "
            f"{model_or_configuration!r}"
        )
    tol_p = check_scalar(position_tolerance, "position_tolerance", strict=True)
    tol_r = check_scalar(orientation_tolerance, "orientation_tolerance", strict=True)
    max_iterations = _count(max_iterations, "max_iterations", 1)
    restarts = _count(restarts, "restarts", 0)
    seed = _count(seed, "seed", 0)
    if not isinstance(check_collisions, bool):
        raise InvalidValueError(f"check_collisions must be True or False, got {check_collisions!r}")
    task, position_only = _frame_task(model, frame_name, frame_type, target)
    start = _start(model, q0, posture, start)
    damping = _ErrorDamping()
    solver = Solver([task], [ConfigurationLimit(model, gain=RANGE_GAIN)], damping=damping)
    cfg = _scratch(model, start)
    search = _Search(cfg, task, solver, damping, position_only, (tol_p, tol_r), check_collisions)
    rng = np.random.default_rng(seed)
    best: IKResult | None = None
    for attempt in range(restarts + 1):
        if attempt:
            cfg.update(random_configuration(model, rng))
        result = search.attempt(max_iterations)
        if result.success:
            return replace(result, iterations=search.iterations, restarts=attempt)
        if best is None or search.key(result) < search.key(best):
            best = result
    assert best is not None
    return replace(best, iterations=search.iterations, restarts=restarts)


class _Search:
    """One attempt's iteration, and how results compare."""

    def __init__(self, cfg, task, solver, damping, position_only, tolerances, collisions):
        self.cfg, self.task, self.solver, self.damping = cfg, task, solver, damping
        self.position_only = position_only
        self.tol_p, self.tol_r = tolerances
        self.pairs = collision_pairs(cfg.model) if collisions else None
        self.iterations = 0
        self._data = mujoco.MjData(cfg.model) if collisions else None

    def errors(self, weighted: np.ndarray) -> tuple[float, float, float]:
        """(position error m, orientation error rad, weighted error) from the weighted
        task error ``W e`` (with gain 1 and a resting target, the problem's ``b``)."""
        e = weighted / self.task.weights
        ep = float(np.linalg.norm(e[:3]))
        er = 0.0 if self.position_only else float(np.linalg.norm(e[3:]))
        return ep, er, float(np.linalg.norm(weighted))

    def attempt(self, max_iterations: int) -> IKResult:
        """Iterate from the configuration's ``q``. Each solve at an iterate also gives
        its error (the task's rows ``b = W e``), so the damping of a step is set from
        the error of the iterate before it (for the first step, the start's)."""
        cfg, history = self.cfg, []
        self.solver.reset()
        ew = float(np.linalg.norm(self.task.compute_error(cfg) * self.task.weights))
        for step in range(max_iterations + 1):
            self.damping.lam = math.sqrt(LM_WEIGHT * ew * ew + BASE_DAMPING * BASE_DAMPING)
            sol = self.solver.solve(cfg, 1.0)
            ep, er, ew = self.errors(self.solver.problem.b)  # at this iterate
            if ep <= self.tol_p and er <= self.tol_r:
                return self._result(ep, er, converged=True)
            history.append(ew)
            stalled = len(history) > STALL_WINDOW and ew > 0.99 * history[-1 - STALL_WINDOW]
            if step == max_iterations or stalled:
                return self._result(ep, er, converged=False)
            cfg.integrate_inplace(sol.qdot, 1.0)
            self.iterations += 1
        raise AssertionError("unreachable")  # the loop returns on its last step

    def _result(self, ep: float, er: float, converged: bool) -> IKResult:
        """The attempt's result (``iterations`` and ``restarts`` are filled in by
        :func:`solve_ik`)."""
        q = self.cfg.q.copy()
        hits = self._collisions(q) if (converged and self.pairs is not None) else ()
        return IKResult(converged and not hits, q, ep, er, 0, 0, hits)

    def _collisions(self, q: np.ndarray) -> tuple[str, ...]:
        """The penetrating pairs of ``q`` among the model's collision pairs."""
        model, data = self.cfg.model, self._data
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_collision(model, data)
        allowed = {frozenset(p) for p in self.pairs}
        hits = []
        for c in data.contact[: data.ncon]:
            pair = (int(c.geom1), int(c.geom2))
            if c.dist < 0.0 and frozenset(pair) in allowed:
                hits.append(f"{_geom_name(model, pair[0])}–{_geom_name(model, pair[1])}")
        return tuple(dict.fromkeys(hits))

    def key(self, r: IKResult) -> tuple[bool, bool, float]:
        """Sort key of failed attempts, best first: within the tolerances (colliding,
        then), collision-free, then the error relative to the tolerances."""
        ratio = max(r.position_error / self.tol_p, r.orientation_error / self.tol_r)
        return (ratio > 1.0, bool(r.collisions), ratio)


def _frame_task(model, frame_name, frame_type, target) -> tuple[FrameTask, bool]:
    """The FrameTask toward ``target`` (gain 1), and whether it is position only."""
    if isinstance(target, mink.SE3):
        T, position_only = target.as_matrix(), False
    else:
        T = as_float_array(target, "target")
        if T.shape == (3,):
            p, T = T, np.eye(4)
            T[:3, 3] = p
            position_only = True
        elif T.shape == (4, 4):
            position_only = False
        else:
            raise InvalidValueError(
                f"target must be a 4x4 pose, a mink.SE3 or a 3-vector (m), got shape {T.shape}"
            )
    task = FrameTask(
        frame_name,
        frame_type,
        orientation_cost=0.0 if position_only else 1.0,
        gain=1.0,
        model=model,
    )
    task.set_target(T)  # checks it: finite, a rotation
    return task, position_only


def _start(model, q0, posture, start) -> np.ndarray:
    """The first attempt's configuration, clipped into the limited joints' ranges."""
    for name, value in (("q0", q0), ("posture", posture)):
        if value is not None:
            q = as_float_array(value, name)
            if q.shape != (model.nq,) or not np.isfinite(q).all():
                shown = np.asarray(value).tolist()
                raise InvalidValueError(
                    f"{name} must be {model.nq} finite numbers (nq), got {shown}"
                )
    q = q0 if q0 is not None else start if start is not None else posture
    if q is None:
        key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
        q = model.key_qpos[key] if key >= 0 else model.qpos0
    q = np.array(q, dtype=float)
    limit = ConfigurationLimit(model, gain=RANGE_GAIN)
    idx = limit.qpos_indices
    q[idx] = np.clip(
        q[idx],
        model.jnt_range[model.dof_jntid[limit.dof_indices], 0],
        model.jnt_range[model.dof_jntid[limit.dof_indices], 1],
    )
    return q


def _count(value: object, name: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise InvalidValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)

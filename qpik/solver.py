"""The per-tick solver: a thin stateful shell around build_problem → backend → Solution.

What persists between ticks, and nothing else: the command step's backend workspace,
warm start and skip policy (:mod:`qpik.command`), the previous command (for limits
that read it), the curvature term, the problem's arrays (overwritten each tick) and,
with strict priority, the primary level (:mod:`qpik.priority`). The tick's parts live
in their own modules (the problem, the command step, priority, the curvature term,
speed scaling, the compiled tick); the Solver stays one module because it is the one
public class that wires them, and a third of it is its manual, the class docstring.
"""

from __future__ import annotations

import inspect
import warnings
import weakref
from collections.abc import Mapping, Sequence
from typing import Any

import mujoco
import numpy as np

from .command import Command, CommandStep, LimitMode
from .compiled import support as compiled_support
from .configuration import Configuration
from .curvature import CURVATURE as CURVATURE  # re-exported: the Solver's default κ
from .curvature import curvature_term
from .damping import DEFAULT_DAMPING as DEFAULT_DAMPING  # re-exported: the default λ
from .damping import DampingSchedule, as_schedule
from .exceptions import UnknownNameError
from .kinematic_step import KinematicStep
from .limits.base import BoxLimit
from .limits.rows import RowLimit
from .priority import StrictPriority
from .problem import Layout, Problem, build_problem
from .solution import Solution
from .solver_options import FALLBACKS as FALLBACKS  # re-exported: the options' names
from .solver_options import LIMIT_MODES as LIMIT_MODES
from .solver_options import (
    OPTION_ORDER,
    check_flag,
    check_options,
    closed_form_wish,
    make_backend,
    positional_options,
)
from .speed_scaling import SingularitySpeedScaling, scaled_command
from .tasks.base import DiagonalTask, Task
from .tasks.frame_task import FrameTask
from .validation import check_scalar, check_vector, short_finite


class Solver:
    r"""Differential IK: one constrained least-squares problem per tick.

    .. math::

        \min_{\dot q}\; \tfrac12 \sum_i \|W_i (J_i \dot q - v_i^*)\|^2
        + \tfrac12 \lambda(q)^2 \|\dot q\|^2 \quad\text{s.t.}\quad l \le \dot q \le u,
        \quad G \dot q \le h, \quad E \dot q = f

    The unconstrained minimiser has a closed form (pseudoinverse for λ = 0 — the
    minimum-norm solution —, damped least squares for λ > 0). ``limit_mode``
    (:class:`~qpik.LimitMode`) says how the command meets the limits: ``"qp"`` holds
    them as constraints of the QP (the closed form where it fits), ``"clip"`` and
    ``"scale"`` clip or scale the closed form joint by joint or as a whole.

    Hard constraints and priorities ("qp" mode only): ``constraints`` are tasks met
    exactly, ``W J q̇ = W v*`` (``E q̇ = f``), as ``mink.solve_ik(constraints=...)``;
    the other tasks act only in what remains. ``primary`` is strict priority in two
    levels (``qpik.priority``): level 1 solves the primary tasks (with damping and
    every limit) for ``q̇₁``, level 2 solves ``tasks`` subject to ``A₁ q̇ = A₁ q̇₁``, in
    the null space level 1 leaves; should level 2 fail numerically, ``q̇₁`` is the
    command, and a level-1 status other than "optimal" is the tick's.

    **The curvature term** (:mod:`qpik.curvature`): each tick's damping is
    :math:`\sqrt{\lambda^2 + \mu}`, with :math:`\mu = \tfrac12 \kappa\,\Delta t\,
    \|A \dot q - b\|` of the previous tick on the watched rows — the second-order term
    the Gauss–Newton model leaves out, which keeps an unmet task from flipping its
    command between the speed limits. κ is ``curvature``; ``curvature=0`` gives the
    plain DLS and pseudoinverse answers; :meth:`reset` forgets μ.

    **When the limits exclude each other** (collision rows that ask a fast arm to stop
    sooner than its acceleration limit allows, a constraint beyond the limits) the QP is
    infeasible, and the tick relaxes it by the policy of :mod:`qpik.relaxation` — the
    speed and range boxes never give way; rows demanding separation first, then
    constraint tasks, then the acceleration limit: status ``"relaxed"``, ``reason``
    naming what gave way and by how much. Only a failure that is not infeasibility
    reaches ``fallback``.

    **Compiled or reference.** The common tick runs in compiled code
    (:mod:`qpik.compiled`): the same problem and command as the NumPy reference, to the
    rounding of reordered sums, with daqp's box QP answered by an exact active set
    certified by its KKT conditions (backend ``"box_qp"``). :attr:`path` says which
    carries the ticks; ``QPIK_PURE=1`` in the environment runs the reference everywhere.

    Args:
        tasks: Tasks (``qpik.tasks``).
        limits: Limits (``qpik.limits``).
        damping: λ ≥ 0 (task units per rad/s) or a :class:`~qpik.damping.DampingSchedule`;
            default :data:`~qpik.damping.DEFAULT_DAMPING`.
        backend: A name from :func:`qpik.backends.available`.
        limit_mode: One of ``"qp"``, ``"clip"``, ``"scale"``.
        backend_settings: Keyword settings passed to the backend (checked now).
        fallback: ``None`` — a backend failure (on a problem that is feasible, or
            relaxed) raises :class:`~qpik.SolverError`; ``"clip"`` — fall back to the
            clipped closed form and say so in the status.
        always_qp: In ``"qp"`` mode, call the backend even when the closed form is
            feasible (for benchmarking a backend; the answer is the same up to the
            backend's accuracy, but with λ = 0 it need not be the minimum-norm one).
        model: Optional model, to check every name at construction.
        singular_tasks: Row tasks whose singular values adaptive damping reads and the
            solution's diagnostics report; default: the tasks that can become singular
            (frame tasks), or all row tasks if there is none.
        constraints: Row tasks to be met exactly (see above).
        primary: Row tasks of the first priority level (see above).
        speed_scaling: Optional
            :class:`~qpik.speed_scaling.SingularitySpeedScaling`: the command is
            multiplied by its ``factor`` (≤ 1) after the solve (``Solution.speed_factor``).
        curvature: κ ≥ 0 of the curvature term (see above), default
            :data:`~qpik.curvature.CURVATURE` (task units per rad²: m/rad² for positions).

    Use::

        sol = solver.solve(configuration, dt)
        configuration.integrate_inplace(sol.qdot, dt)
    """

    def __init__(
        self,
        tasks: Sequence[Task | DiagonalTask],
        limits: Sequence[BoxLimit | RowLimit] = (),
        *positional: Any,
        damping: float | DampingSchedule = DEFAULT_DAMPING,
        backend: str = "daqp",
        limit_mode: str = "qp",
        backend_settings: Mapping[str, Any] | None = None,
        fallback: str | None = None,
        always_qp: bool = False,
        model: mujoco.MjModel | None = None,
        singular_tasks: Sequence[Task] | None = None,
        constraints: Sequence[Task] = (),
        primary: Sequence[Task] = (),
        speed_scaling: SingularitySpeedScaling | None = None,
        curvature: float = CURVATURE,
    ):
        if positional:  # the options by position: the former signature, deprecated (warns)
            given = positional_options(positional, locals(), _DEFAULTS)
            damping, backend, limit_mode, backend_settings, fallback = given[:5]
            always_qp, model, singular_tasks, constraints, primary, speed_scaling = given[5:]
        tasks, constraints, primary = list(tasks), list(constraints), list(primary)
        self.curvature = check_scalar(curvature, "curvature")
        self._mu = 0.0  # the curvature term of the next tick (see the class docstring)
        check_options(tasks, limits, limit_mode, fallback, constraints, primary, speed_scaling)
        check_flag(always_qp, "always_qp")
        self._schedule = as_schedule(damping)
        qp_backend = make_backend(backend, backend_settings, limit_mode, limits)
        self._backend = backend
        rows = bool(constraints or primary) or any(isinstance(x, RowLimit) for x in limits)
        self._step = CommandStep(
            qp_backend, backend, LimitMode(limit_mode), fallback, always_qp, self._schedule,
            rows=rows,
        )  # fmt: skip
        self._tasks = tuple(tasks)
        self._limits = tuple(limits)
        self._constraints = tuple(constraints) + tuple(primary)
        self._speed_scaling = speed_scaling
        self._priority: StrictPriority | None = None
        if primary:
            level1 = Solver(
                primary, limits, damping=damping, backend=backend,
                backend_settings=backend_settings, fallback=fallback, always_qp=always_qp,
                model=model, constraints=constraints, curvature=curvature,
            )  # fmt: skip
            self._priority = StrictPriority(level1, primary[0], closed_form_wish)
        self._singular_tasks = None if singular_tasks is None else tuple(singular_tasks)
        self._needs_prev = any(lim.uses_previous_command for lim in self._limits)
        self._qdot_prev: np.ndarray | None = None
        self._handed: weakref.ref[Solution] | None = None  # the last Solution handed out
        self._kinematic_step: KinematicStep | None = None
        self._problem: Problem | None = None
        self._choose_path()
        if model is not None:
            self._bind(model)

    # -- properties ---------------------------------------------------------------
    @property
    def tasks(self) -> tuple[Task | DiagonalTask, ...]:
        """The tasks, fixed at construction (build a new Solver for other ones)."""
        return self._tasks

    @property
    def limits(self) -> tuple[BoxLimit | RowLimit, ...]:
        """The limits (fixed at construction)."""
        return self._limits

    @property
    def constraints(self) -> tuple[Task, ...]:
        """The tasks met exactly, the ``constraints`` then the ``primary`` tasks."""
        return self._constraints

    @property
    def backend(self) -> str:
        """Name of the backend."""
        return self._backend

    @property
    def backend_name(self) -> str:
        """Deprecated alias of :attr:`backend`, its former name (it warns)."""
        warnings.warn("Solver.backend_name is Solver.backend", DeprecationWarning, stacklevel=2)
        return self._backend

    @property
    def limit_mode(self) -> LimitMode:
        """How the command meets the limits (settable; checked, used from the next tick)."""
        return self._step.limit_mode

    @limit_mode.setter
    def limit_mode(self, value: str) -> None:
        check_options(
            list(self._tasks), self._limits, value, self.fallback,
            list(self._constraints), [], self._speed_scaling,
        )  # fmt: skip
        self._step.limit_mode = LimitMode(value)
        self._choose_path()

    @property
    def fallback(self) -> str | None:
        """What a backend failure gives (settable; None or ``"clip"``)."""
        return self._step.fallback

    @fallback.setter
    def fallback(self, value: str | None) -> None:
        if value not in FALLBACKS:
            raise UnknownNameError("fallback", value, ["clip"])
        self._step.fallback = value

    @property
    def always_qp(self) -> bool:
        """Whether "qp" mode calls the backend even when the closed form fits (settable)."""
        return self._step.always_qp

    @always_qp.setter
    def always_qp(self, value: bool) -> None:
        self._step.always_qp = check_flag(value, "always_qp")
        self._choose_path()

    @property
    def damping(self) -> DampingSchedule:
        """The damping schedule (a :class:`~qpik.ConstantDamping` for a number)."""
        return self._schedule

    @property
    def previous_command(self) -> np.ndarray | None:
        """The command the next tick's limits read as the previous one (rad/s), or
        None (zeros) — the last one returned. Set it when the command that was carried
        out differs (a plant that failed to apply it: the one before)."""
        return self._qdot_prev

    @previous_command.setter
    def previous_command(self, value: np.ndarray | None) -> None:
        if value is None:
            self._qdot_prev = None
            return
        nv = np.size(value) if self._problem is None else self._problem.nv
        fast = type(value) is np.ndarray and value.shape == (nv,) and value.dtype == np.float64
        if fast and short_finite(value):  # the per-tick case (a level of strict priority)
            self._qdot_prev = value.copy()
            return
        # the shape is checked against the model at the next tick
        self._qdot_prev = check_vector(value, nv, "previous_command")

    @property
    def path(self) -> str:
        """Which code carries the ticks, ``"compiled"`` (:mod:`qpik.compiled`) or
        ``"reference: <why>"`` (the NumPy reference, and what keeps it there)."""
        return self._path

    def _choose_path(self) -> None:
        """The compiled tick when it carries this Solver's parts, else the reference."""
        self._compiled, self._path = compiled_support.choose(
            self._tasks, self._limits, self._schedule, self._constraints, self._priority,
            self._speed_scaling, self._singular_tasks, self._step,
        )  # fmt: skip

    @property
    def problem(self) -> Problem | None:
        """The last tick's problem (its arrays are overwritten by the next tick)."""
        return self._problem

    def _bind(self, model: mujoco.MjModel) -> None:
        """Check every name and size against ``model`` (construction with a model)."""
        for t in (*self._tasks, *self._constraints):
            t.bind(model)
        # checks the lists
        Layout(model, self._tasks, self._limits, self._singular_tasks, self._constraints)

    def reset(self) -> None:
        """Forget the previous command (AccelerationLimit), backend warm starts and what
        row limits keep between ticks."""
        self._qdot_prev = None
        self._mu = 0.0
        self._step.reset()
        for limit in self._limits:
            if isinstance(limit, RowLimit):
                limit.reset()
        if self._priority is not None:
            self._priority.reset()

    # -- one tick -------------------------------------------------------------------
    def solve(self, configuration: Configuration, dt: float) -> Solution:
        """Joint velocity command for this tick (see the class docstring).

        Raises:
            InvalidValueError: bad dt, a non-finite configuration or task data.
            TargetNotSetError: a task has no target.
            SolverError: the backend failed and no fallback is configured.
        """
        return self._solve(configuration, dt, False)[0]

    def solve_and_integrate(self, configuration: Configuration, dt: float) -> Solution:
        """:meth:`solve`, then the kinematic step ``q ← q ⊕ q̇·dt`` on ``configuration``
        with its forward kinematics (:class:`~qpik.kinematic_step.KinematicStep`, what a
        :class:`~qpik.KinematicPlant` does): one tick of a kinematic loop. On the
        compiled path the step runs inside the tick's compiled call when the compiled
        code settled the command; the floats are those of ``solve`` then
        ``integrate_inplace``. If the step fails, the previous command goes back to the
        one before this tick (as a :class:`~qpik.Controller` does when its plant fails).

        Raises:
            As :meth:`solve`, and whatever the step raises.
        """
        before = self._qdot_prev
        sol, stepped = self._solve(configuration, dt, True)
        if not stepped:
            if self._kinematic_step is None:
                self._kinematic_step = KinematicStep()
            try:
                self._kinematic_step(configuration, sol.qdot, dt)
            except BaseException:
                self.previous_command = before
                raise
        return sol

    def _solve(self, configuration: Configuration, dt: float, step: bool) -> tuple[Solution, bool]:
        """The tick's solution, and whether the compiled tick also took the kinematic
        step (asked by ``step``)."""
        handed = self._handed
        if handed is not None and (last := handed()) is not None:
            last.detach()  # before this tick overwrites the arrays it reads
        mu, stepped = None, False
        done = None
        if self._compiled is not None:
            done = self._compiled.tick(
                configuration, dt, self._qdot_prev, self._mu, self.curvature, step
            )
        if done is not None:
            P, command, mu, stepped = done
            self._problem = P
        else:
            P, command = self._reference_tick(configuration, dt)
        factor = 1.0
        if self._speed_scaling is not None:
            qdot, factor = scaled_command(self._speed_scaling, configuration, P, command.qdot)
            if factor < 1.0:
                reason = f"{command.reason}; " if command.reason else ""
                reason += f"speed scaled by {factor:.3g} near a singularity"
                command = command._replace(qdot=qdot, reason=reason)
        if self._needs_prev:
            self._qdot_prev = command.qdot.copy()
        if self.curvature:
            self._mu = curvature_term(P, command.qdot, dt, self.curvature) if mu is None else mu
        sol = Solution.from_problem(P, *command, factor)
        self._handed = weakref.ref(sol)
        return sol, stepped

    def _path_span(
        self, configuration: Configuration, task: FrameTask, targets: tuple, first: int,
        dt: float, out: tuple[np.ndarray, np.ndarray, np.ndarray],
    ) -> int:  # fmt: skip
        """Ticks ``first`` … of a path (:func:`qpik.path.follow_path`) in one compiled call
        (:meth:`~qpik.compiled.tick.CompiledTick.run_path`), this Solver's previous
        command and μ carried as its ticks carry them; returns the first tick not taken
        (``first`` off the compiled path, or with speed scaling)."""
        if self._compiled is None or self._speed_scaling is not None:
            return first
        handed = self._handed
        if handed is not None and (last := handed()) is not None:
            last.detach()  # before the span overwrites the arrays it reads
        k, prev, mu = self._compiled.run_path(
            configuration, task, targets, first, dt, self._qdot_prev, self._mu,
            self.curvature, self._needs_prev, out,
        )  # fmt: skip
        if k > first:
            if self._needs_prev:
                self._qdot_prev = prev
            if self.curvature:
                self._mu = mu
        return k

    def _reference_tick(self, configuration: Configuration, dt: float) -> tuple[Problem, Command]:
        """The tick's problem and command by the NumPy reference."""
        priority, level1 = self._priority, None
        if priority is not None:  # strict priority: level 1 first, on its own
            level1 = priority.solve(configuration, dt, self._qdot_prev)
        P = build_problem(
            configuration,
            self._tasks,
            self._schedule,
            self._limits,
            dt,
            self._qdot_prev,
            self._singular_tasks,
            self._problem,
            self._constraints,
            self._mu,
            closed_form_wish if priority is None else priority.wish,
        )
        self._problem = P
        if priority is None or level1 is None:  # the wish, if any, is P's closed form
            return P, self._step(P, self._qdot_prev, None, P.wish)
        # keep the primary tasks' velocity as level 1 achieved it
        priority.hold(P, level1)
        return P, priority.merge(self._step(P, self._qdot_prev, level1.qdot), level1)

    def __repr__(self) -> str:
        return (
            f"Solver(tasks={self.tasks}, limits={[type(x).__name__ for x in self.limits]}, "
            f"damping={self._schedule}, backend={self._backend!r}, "
            f"limit_mode={self.limit_mode.value!r})"
        )


_DEFAULTS = {
    name: p.default
    for name, p in inspect.signature(Solver.__init__).parameters.items()
    if name in OPTION_ORDER
}
"""The options' defaults, to tell an option given by position from one given by name."""

"""The compiled tick: one numba call builds the tick's problem and its command.

:class:`CompiledTick` carries a Solver's ticks when every task, limit and option is of
the common case (:func:`~qpik.compiled.support.unsupported` names what is not): frame,
posture and damping tasks; constant damping; the speed, range and acceleration boxes;
the closed form, the three limit modes and the box QP. When every row limit is a
:class:`~qpik.CollisionAvoidanceLimit`, the kernel writes their rows too
(:mod:`qpik.compiled.collision`) and settles the ticks the closed form or, with no row
live, the box QP answers; the others go to the backend chain (in the limit modes clip
and scale, to the reference's command step). Other row limits (the
Cartesian speed limit, any :class:`~qpik.limits.rows.RowLimit`) write their own rows
after the kernel — which has written the collision limits' among them — and the
reference's command step solves that tick from the kernel's closed form (their QP goes
through the backends). It writes the very arrays of the
reference's :class:`~qpik.problem.Problem` (so the :class:`~qpik.Solution` is the same
object), and hands a tick back to the reference where the compiled code would differ
from it: a closed form the reference takes by SVD, a box QP the compiled active set does
not certify (then the reference's checked backend chain solves it), and every input the
reference rejects (it raises its own error). The per-tick input checks run first, as in
:func:`~qpik.problem.build_problem`: dt, then the configuration's ``q`` (in the kernel,
before it writes anything), the tasks' binding and targets (when the plan is made: a
steady plan's tasks are bound and have targets, which they never lose), the previous
command.

The plan, the tick and a path's spans (:meth:`CompiledTick.run_path`) are one module:
all three read the one plan and leave the problem and the command step as the
reference's tick leaves them.
"""

from __future__ import annotations

import math
from typing import cast

import numpy as np

from ..backends import BOX_QP, CLOSED_FORM
from ..command import Command, CommandStep, LimitMode
from ..configuration import Configuration
from ..damping import ConstantDamping
from ..exceptions import InvalidValueError
from ..layout import Layout
from ..limits.acceleration_limit import AccelerationLimit
from ..limits.base import Box
from ..limits.collision_avoidance_limit import CollisionAvoidanceLimit
from ..limits.velocity_limit import VelocityLimit
from ..problem import Problem, check_previous, new_problem, write_rows
from ..solution import Status
from ..tasks.base import layout_epoch
from ..tasks.frame_task import FrameTask
from ..tasks.posture_task import PostureTask
from ..validation import check_dt, short_finite
from . import cache as _cache  # noqa: F401 - numba's cache stamped by every source
from . import collision, path, pose_target, rows
from .kernel import (
    BOXED,
    CHANGED,
    CLOSED,
    HEAD,
    NEEDS_QP,
    NEEDS_REFERENCE,
    ROWS,
    ROWS_QP,
    ROWS_STEP,
    S_GAINS,
    UNCHANGED,
    H,
    kernel,
    ready,
)  # fmt: skip
from .mujoco_c import ADDRESSES
from .pointers import address, any_address
from .records import POSE, box_records, frame_record, posture_records


class CompiledTick:
    """A Solver's ticks in compiled code (see the module docstring).

    Args:
        tasks, limits, singular_tasks: The Solver's.
        step: The Solver's command step (its limit mode, backend and chain).
        schedule: The Solver's constant damping (its λ is read at every tick).
    """

    def __init__(
        self,
        tasks: tuple,
        limits: tuple,
        singular_tasks: tuple | None,
        step: CommandStep,
        schedule: ConstantDamping,
    ):
        self._tasks, self._limits, self._singular = tasks, limits, singular_tasks
        self._step, self._schedule = step, schedule
        ready()
        self._frames = [t for t in tasks if type(t) is FrameTask]
        self._postures = [t for t in tasks if type(t) is PostureTask]
        pose_target.ready()
        for t in self._frames:  # their 4 × 4 targets set by compiled code from now on
            buffers = (t._R_d, t._p_d, t._quat_d, t._velocity)
            t.use_compiled(pose_target.write_pose, pose_target.table(*buffers), pose_target.RESTING)
        self._P: Problem | None = None
        self._model: object = None  # the plan's model, data and limit mode
        self._data: object = None
        self._mode: object = None
        self._watched: list[list] = []  # [owner, name, value, slot]: see _stale
        self._omega_entries: list[list] = []  # the frame tasks' _has_omega entries
        self._keep: list = []  # every object whose memory a table points into
        self._frame_table = np.zeros((0, rows.FRAME_WIDTH), dtype=np.int64)
        self._collision_table = np.zeros((0, collision.LIMIT_WIDTH), dtype=np.int64)
        self._collision_limits: list = []
        self._collide_at = 0  # the collision rows' callback (collision_call.ADDRESS)
        self._head = np.zeros(len(HEAD), dtype=np.int64)
        self._mat = np.zeros(9)  # a path's rotation, turned into its quaternion

    # -- the plan: what the kernel reads, by address ----------------------------------
    def _stale(self, configuration: Configuration) -> bool:
        """Whether the tables no longer describe the tick: a new model or limit mode, a
        task's new row count (the layout's epoch), or an attribute whose array (or
        value) a table holds was replaced — a frame task's weights (and with them its
        kept rows) or model, a posture task's target, a limit's bounds or indices. Then
        they are built again (new data only moves the addresses into it:
        :meth:`_rebind`). A gain (a task's K, a frame task's angular-feedforward flag,
        a range limit's gain) is watched the same way, and a new one is written into the
        kernel's floats at its slot instead: one pass over the attributes for both. Not
        watched: the numbers read at every tick (λ, κ, dt) and the buffers a task writes
        in place (a frame task's target). The replaced arrays stay alive in
        :attr:`_watched` until then."""
        if configuration.model is not self._model or self._step.limit_mode is not self._mode:
            return True
        if self._layout.epoch != layout_epoch():
            return True  # a task's row count changed
        scalars = self._scalars
        for entry in self._watched:
            owner, name, value, slot = entry
            new = getattr(owner, name)
            if new is not value:
                if slot < 0:
                    return True
                scalars[slot] = entry[2] = new
        return False

    def _rebind(self, data: object) -> None:
        """The tables on another ``MjData`` of the same model (one Solver stepping many
        configurations): the frames' pose addresses and ``qpos``, nothing else."""
        for t, rec in zip(self._frames, self._frame_table):
            pos_attr, mat_attr = POSE[t.frame_type]
            rec[rows.F.pos] = address(getattr(data, pos_attr)[t._fid])
            rec[rows.F.mat] = address(getattr(data, mat_attr)[t._fid])
        for record in self._collision_table:
            collision.rebind(record, data)  # type: ignore[arg-type]
        self._head[H.qpos] = address(data.qpos)  # type: ignore[attr-defined]
        self._head[H.data] = data._address  # type: ignore[attr-defined]
        self._keep.append(data)
        if len(self._keep) > _KEEP_DATA:  # the tables read only this data from now on
            self._keep = [x for x in self._keep if type(x) is not type(data)] + [data]
        self._data = data

    def _watch(self, owner: object, *names: str, slot: int = -1) -> None:
        """Watch ``owner``'s attributes ``names`` (see :meth:`_stale`); with a ``slot``
        (≥ 0), one gain written there now and whenever it changes."""
        for name in names:
            value = getattr(owner, name)
            self._watched.append([owner, name, value, slot])
            if slot >= 0:
                self._scalars[slot] = value

    def _plan(self, configuration: Configuration) -> None:
        model, data = configuration.model, configuration.data
        P = self._P
        if P is None or not cast_layout(P).fits(model, self._tasks, self._limits, self._singular):
            P = new_problem(Layout(model, self._tasks, self._limits, self._singular))
        layout = cast_layout(P)
        nv, m = model.nv, layout.m
        self._keep = [P, data, model]
        self._x, self._work = np.empty(nv), np.empty(4 * max(nv, m) ** 2 + 4 * max(nv, m))
        monitor = np.zeros(m)
        monitor[slice(None) if layout.monitored is None else layout.monitored] = 1.0
        self._keep += [self._x, self._work, monitor, layout.diagonal]
        self._frame_table = np.array(
            [
                frame_record(t, layout.row_slices[t].start, data, nv, self._keep)
                for t in self._frames
            ],
            dtype=np.int64,
        ).reshape(-1, rows.FRAME_WIDTH)
        row0s = [layout.row_slices[t].start for t in self._postures]
        self._posture_table = posture_records(self._postures, row0s, nv, self._keep)
        self._box_table, dynamic = box_records(layout.limits, nv, self._keep)
        self._constant_boxes = [d if isinstance(d, Box) else None for d in dynamic]
        rows_of = [i for i, d in enumerate(dynamic) if not isinstance(d, Box)]
        self._dynamic = [(i, 2 * k, dynamic[i]) for k, i in enumerate(rows_of)]
        self._n_dynamic = 2 * len(rows_of)
        mode = {LimitMode.QP: 0, LimitMode.CLIP: 1, LimitMode.SCALE: 2}[self._step.limit_mode]
        self._out = np.zeros(4)
        self._collision_table = self._collision_records(P, model, data)
        n = len(self._frames) * 2 + len(self._postures) + len(layout.limits)
        self._scalars = np.zeros(S_GAINS + n)
        tables = (self._frame_table, self._posture_table, self._box_table)
        self._keep += [*tables, self._out, self._scalars, ADDRESSES]
        head = dict(
            nv=nv, nq=model.nq, m=m, mode=mode, uniform=int(layout.uniform_diagonal),
            box_qp=int(self._step.name == "daqp"),
            rows=_row_flag(len(P.row_views), len(self._collision_table)),
            can_step=int(model.neq == 0), qpos=address(data.qpos),
            A=address(P.A), b=address(P.b), diag=address(P.diag), lower=address(P.lower),
            upper=address(P.upper), layout_diag=address(layout.diagonal),
            monitor=address(monitor), x=address(self._x), work=address(self._work),
            work_n=len(self._work), fns=any_address(ADDRESSES), n_fns=len(ADDRESSES),
            model=model._address, data=data._address,
            frames=any_address(self._frame_table), n_frames=len(self._frame_table),
            postures=any_address(self._posture_table),
            n_postures=len(self._posture_table),
            posture_width=self._posture_table.shape[1],
            boxes=any_address(self._box_table), n_boxes=len(self._box_table),
            box_width=self._box_table.shape[1], s=address(self._scalars),
            n_s=len(self._scalars), out=address(self._out),
            collisions=any_address(self._collision_table),
            n_collisions=len(self._collision_table), collide=self._collide_at,
            G=address(P.G), h=address(P.h),
            n_G=len(P.h), live=any_address(self._live), skip=0, skip_binding=0,
        )  # fmt: skip
        self._head = np.array([head[name] for name in HEAD], dtype=np.int64)
        self._zeros = np.zeros(nv)  # writable, as every previous command: one signature
        self._watch_plan(layout)
        self._model, self._data, self._mode = model, data, self._step.limit_mode
        self._P, self._layout, self._nv = P, layout, nv

    def _collision_records(self, P: Problem, model: object, data: object) -> np.ndarray:
        """The collision limits' records (:mod:`qpik.compiled.collision`: the kernel
        writes their rows) when they come before every other row limit — so a later
        limit that raises finds their state as the reference's order leaves it — else
        none; and the buffer of the problem's live rows."""
        collides = [type(limit) is CollisionAvoidanceLimit for limit, *_ in P.row_views]
        views = [v for v, c in zip(P.row_views, collides) if c]
        self._live = np.zeros(max(len(P.h), 1), dtype=np.int64)
        self._keep.append(self._live)
        self._collision_limits = [limit for limit, *_ in views]
        if not views or collides != sorted(collides, reverse=True):
            self._collision_limits = []
            return np.zeros((0, collision.LIMIT_WIDTH), dtype=np.int64)
        from . import collision_call  # the rows' callback: compiled or loaded now

        self._collide_at = collision_call.ADDRESS
        return np.array(
            [collision.limit_record(lim, model, data, G, h, self._keep, start)
             for lim, G, h, start in views],
            dtype=np.int64,
        )  # fmt: skip

    def _watch_plan(self, layout: Layout) -> None:
        """Watch the attributes whose arrays the plan's records point into, and the
        gains (their slots in the kernel's floats: see ``S_GAINS``)."""
        self._watched, self._omega_entries = [], []
        slot = S_GAINS
        for t in self._frames:
            # Its model (bound elsewhere since, its frame id is another model's) and its
            # weights, which the cost setters replace with the kept rows and the rotation
            # flag; its target buffers are its own, written in place by set_target.
            self._watch(t, "_model", "_weights")
            self._watch(t, "_gain", slot=slot)
            self._watch(t, "_has_omega", slot=slot + 1)
            self._omega_entries.append(self._watched[-1])
            slot += 2
        for posture in self._postures:
            self._watch(posture, "_q_d", "cost", "_weights", "_rows")
            self._watch(posture, "_gain", slot=slot)
            slot += 1
        for limit in layout.limits:
            if type(limit) is VelocityLimit:
                self._watch(limit, "_box")
            elif type(limit) is AccelerationLimit:
                self._watch(limit, "limits")
            else:
                self._watch(limit, "_q_min", "_q_max", "dof_indices", "qpos_indices", "_dense")
                self._watch(limit, "_gain", slot=slot)
            slot += 1
        for limit in self._collision_limits:
            # The settings a record holds (a new detection distance makes a new broad phase).
            self._watch(limit, "gain", "minimum_distance_from_collisions", "_broadphase",
                        "bound_relaxation", "max_separation_speed", "broadphase")  # fmt: skip

    # -- one tick ---------------------------------------------------------------------
    def tick(
        self,
        configuration: Configuration,
        dt: float,
        previous: np.ndarray | None,
        mu: float,
        curvature: float,
        step: bool = False,
    ) -> tuple[Problem, Command, float | None, bool] | None:
        """The tick's problem, its command, the next tick's curvature term μ (None: the
        caller computes it) for the Solver's curvature κ, and whether the kinematic step
        ``q ← q ⊕ q̇·dt`` was taken (asked by ``step``; taken in the same compiled call
        when the compiled code settled the command and the model has no equality
        constraints); None when this tick needs the reference."""
        if type(dt) is not float or not 0.0 < dt < math.inf:
            dt = check_dt(dt)
        P = self._P
        if P is None or self._stale(configuration):
            _check_q(configuration)  # the reference's order: q, then the tasks
            for t in self._tasks:  # on a steady plan they are bound and have targets
                t.prepare(configuration)
            self._plan(configuration)
            P = cast(Problem, self._P)
        elif configuration.data is not self._data:
            self._rebind(configuration.data)
        if previous is not None:
            try:
                check_previous(previous, P.nv)
            except InvalidValueError:
                _check_q(configuration)  # the reference names a bad q first
                raise
        lam = self._schedule.lam
        if mu > 0.0:
            lam = math.sqrt(lam * lam + mu)
        nv, head, collides = self._nv, self._head, len(self._collision_limits)
        buffer = np.empty((self._n_dynamic, nv))
        qdot = np.empty(nv)
        if collides:
            head[H.skip] = self._step._skip_next
        # Floats, the one signature compiled: λ and κ may be given as ints or float32.
        code = kernel(
            head, self._zeros if previous is None else previous, buffer, qdot, dt,
            float(lam * lam), float(curvature), step,
        )  # fmt: skip
        if code == NEEDS_REFERENCE:  # it rewrites the problem (D too: it may be unwritten)
            P.written_damping = None
            return None
        P.damping, P.written_damping = lam, lam
        P.svd = P.singular_values = None
        P.boxes = self._boxes(buffer)
        if collides and self._head[H.rows] == 2:
            self._live_rows(P)
        if code == ROWS:  # the row limits' own rows, then the reference's command step
            x = self._x.copy()
            zeros = cast_layout(P).zeros
            write_rows(P, configuration, dt, zeros if previous is None else previous,
                       lambda _: x, self._collision_limits)  # fmt: skip
            return P, self._step(P, previous, None, x), None, False
        if code == ROWS_STEP:  # collision rows written, some live: clip or scale
            return P, self._step(P, previous, None, self._x.copy()), None, False
        if code == ROWS_QP:  # ... in "qp" mode, and the closed form does not meet them
            x = None if self._step._skip_next else self._x.copy()  # as the step passes it
            return P, self._step._qp(P, x, previous, None), None, False
        if code == NEEDS_QP:
            return P, self._step._qp(P, self._x.copy(), previous, None), None, False
        # The skip policy as the reference's command step leaves it (CommandStep._qp):
        # the closed form first next tick, or — after a binding QP answer — not.
        command_step = self._step
        command_step._skip_next = code == BOXED and command_step._skip_closed_form_next(True, P)
        kkt, mu, stepped, _ = self._out.tolist()
        return P, self._command(code, qdot, kkt), mu, stepped != 0.0

    def run_path(
        self, configuration: Configuration, task: FrameTask, targets: tuple, first: int,
        dt: float, previous: np.ndarray | None, mu: float, curvature: float,
        needs_prev: bool, out: tuple[np.ndarray, np.ndarray, np.ndarray],
    ) -> tuple[int, np.ndarray | None, float]:  # fmt: skip
        """Ticks ``first`` … of a path (:mod:`qpik.compiled.path`): ``task``'s targets
        ``(p (K × 3), R (K × 9), V (K × 6 or 0 × 6))``; ``out``: the commands,
        configurations and kernel codes, a row per tick. Returns the first tick not
        taken (``first`` itself when the plan must be made or rebound first — a whole
        tick does that — or when row limits write their rows at every tick, or the model
        is not stepped in compiled code), and the previous command and μ after the last
        tick taken. ``dt`` is checked."""
        P = self._P
        if (
            P is None or not any(t is task for t in self._frames)
            or configuration.data is not self._data or self._head[H.can_step] == 0
            or self._head[H.rows] in (1, 3) or self._stale(configuration)
        ):  # fmt: skip
            return first, previous, mu  # (rows of their own: every tick is a whole one)
        if previous is not None:
            try:
                check_previous(previous, P.nv)
            except InvalidValueError:  # the whole tick names it (after a bad q)
                return first, previous, mu
        buffer = np.empty((self._n_dynamic, P.nv))
        prev = self._zeros.copy() if previous is None else previous.copy()
        state = np.array([self._schedule.lam, curvature, dt, mu, 0.0])
        f = next(i for i, t in enumerate(self._frames) if t is task)
        at = np.array([
            address(task._p_d), address(task._quat_d), address(self._mat),
            address(task._velocity), address(self._scalars) + 8 * (S_GAINS + 2 * f + 1),
        ])  # fmt: skip
        p, R, V = targets
        step = self._step
        if self._collision_limits:  # the skip policy, which the span's kernel carries on
            self._head[H.skip] = step._skip_next
            self._head[H.skip_binding] = step._skip_closed_form_next(True, P)
        k = path.span(self._head, prev, needs_prev, buffer, p, R, V, first, at, state, *out)
        # The span wrote the task's angular-feedforward flag into its slot: the watched
        # value is now the flag held there (bools are singletons), as if read then.
        self._omega_entries[f][2] = bool(self._scalars[S_GAINS + 2 * f + 1] != 0.0)
        if k == first:  # nothing taken: the tick that stopped it is the caller's
            return first, previous, mu
        lam = float(state[path.P_LAM])
        P.damping, P.written_damping = lam, lam
        P.svd = P.singular_values = None
        P.boxes = self._boxes(buffer)
        if self._collision_limits:
            self._live_rows(P)
        step._skip_next = out[2][k - 1] == BOXED and step._skip_closed_form_next(True, P)
        return k, (prev if needs_prev else previous), float(state[path.P_MU])

    def _live_rows(self, P: Problem) -> None:
        """The problem's live rows as the collision rows of the kernel left them (and no
        wish: no collision limit reads one)."""
        n = int(self._out[3])
        P.live, P.wish = (self._live[:n].tolist() if n else []), None

    def _boxes(self, buffer: np.ndarray) -> list[Box]:
        """The limits' boxes of this tick: the constant ones, and views on the rows of
        this tick's ``buffer`` the kernel wrote (built as plain tuples: every tick)."""
        boxes = self._constant_boxes.copy()  # its Nones replaced now (no cast: every tick)
        for i, k, limit in self._dynamic:
            boxes[i] = _new(Box, (buffer[k], buffer[k + 1], limit))
        return boxes  # type: ignore[return-value]

    def _command(self, code: int, qdot: np.ndarray, kkt: float) -> Command:
        """The command of a kernel outcome the compiled code settled, built as a plain
        tuple (the per-tick path; as ``command._closed_form``)."""
        if code in (CLOSED, UNCHANGED):
            return _new(Command, (qdot, Status.OPTIMAL, CLOSED_FORM, "", None))
        if code == CHANGED:
            clip = self._step.limit_mode is LimitMode.CLIP
            status = Status.CLIPPED if clip else Status.SCALED
            return _new(Command, (qdot, status, CLOSED_FORM, "", None))
        return _new(Command, (qdot, Status.OPTIMAL, BOX_QP, "", kkt))


def _row_flag(row_limits: int, collision_limits: int) -> int:
    """The header's row flag (:data:`~qpik.compiled.kernel.HEAD`): no row limit; rows
    of their own only; collision limits only; collision limits beside others."""
    if row_limits == 0:
        return 0
    if collision_limits == 0:
        return 1
    return 2 if collision_limits == row_limits else 3


_new = tuple.__new__
_KEEP_DATA = 64
"""Objects the plan keeps before it drops the data it no longer reads (:meth:`_rebind`)."""


def _check_q(configuration: Configuration) -> None:
    """Raise the reference's error if the configuration's ``q`` is not finite."""
    qpos = configuration.data.qpos
    if not short_finite(qpos):
        raise InvalidValueError(f"configuration q is not finite: {qpos.tolist()}")


def cast_layout(P: Problem) -> Layout:
    """The layout of a problem made by :func:`~qpik.problem.new_problem`."""
    return P.layout  # type: ignore[return-value]

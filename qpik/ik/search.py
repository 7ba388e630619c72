r"""Batch IK: a whole configuration :math:`q` with :math:`f(q) = x_d`, for planning.

:func:`solve_ik` iterates qpik's own tick — a :class:`~qpik.FrameTask` with gain
1 (so that :math:`v^* = e`, a full Gauss–Newton step), the
:class:`~qpik.ConfigurationLimit` and the damped least-squares problem — with an
*iteration step* :math:`\Delta t = 1` instead of a control period
(:mod:`qpik.ik.iteration`: the plain version through :class:`~qpik.Solver`, and its
fast path for arms of hinges and slides):

.. math::

    q_{k+1} = q_k \oplus \Delta q_k, \qquad
    \Delta q_k = \mathrm{clip}_{\text{box}}\Big(\arg\min \tfrac12 \|W (J \Delta q -
    e(q_k))\|^2 + \tfrac12 \lambda_k^2 \|\Delta q\|^2\Big),

the damped least-squares step clipped joint by joint into the ConfigurationLimit's box
(the Solver's ``limit_mode="clip"``) on the first ``clipped_attempts`` attempts, and
the box QP's exact step (``"qp"``) on the later ones (:mod:`qpik.ik.iteration`): the
clipped step is cheaper, the exact one more robust near the limits. The settings named
below are those of :class:`~qpik.IKTuning` (the ``tuning`` argument).

The damping adapts to the error, Levenberg–Marquardt style (as in Chan & Lawrence's
and Sugihara's methods): :math:`\lambda_k^2 = c\,\|W e(q_k)\|^2 + \lambda_0^2`
(``lm_weight``, ``base_damping``), large far from the target (short, safe steps)
and vanishing near it (fast final convergence). Every iterate stays inside the joint
ranges (the ConfigurationLimit at gain 0.95 lets a step use 95% of the room left).
Hinges whose range spans 2π or more are kept within π of their range's centre
(:class:`~qpik.ik.joints.Wrap`: the same pose), so the iteration never sticks at
such a limit, and fewer attempts fail on arms with such joints (the UR5e).

**Termination rule.** An attempt stops when both errors are within their tolerances
(success), after ``max_iterations`` iterations, or when it stalls: the weighted error
fell by less than 5% over the last 3 iterations (``stall_decrease``,
``stall_window``). A failed attempt restarts
from a random configuration within the ranges (``numpy`` generator seeded by ``seed``;
the first restarts from the middle of the ranges, ``restart_spread``), at most
``restarts`` times. So a call runs at most ``(restarts + 1) · max_iterations``
iterations — bounded, whatever the target — and the same arguments give the same
answer. Unreachable targets end with ``success=False`` and the closest configuration
found (both errors within their tolerances first, then the smaller error relative to
its tolerance).

**Which solution.** The first attempt starts at ``q0`` (else the given configuration's
``q``, else ``posture``, else the model's ``home`` keyframe, else ``qpos0``); each step
is the damped minimum-norm one, so the iteration ends on the solution branch it reaches
from there — for a start at the posture, normally the nearest one. With
``candidates = n > 1`` the search goes on (restarts) until ``n`` successes and returns
the one nearest the posture (largest joint difference, modulo 2π on wrapping hinges) —
TRAC-IK's "Distance" mode to the default's "Speed". The wrapping hinges of the answer
take the angle (± 2πk, inside the range) nearest the posture's. A ``q0`` or
``posture`` outside the ranges (a real robot's reading) is first clipped into them.
For every branch, :func:`~qpik.solve_ik_all`.

**Collisions** (``check_collisions=True``): a converged configuration is tested with
MuJoCo's collision detection on the pairs of :func:`~qpik.limits.collision_pairs`
(links against links, not adjacent, and against the floor); one with a penetrating
contact counts as a failure and the search restarts. When no attempt is free, the
result names the colliding geom pairs.
"""

from __future__ import annotations

import threading

import mink
import mujoco
import numpy as np

from ..configuration import Configuration
from ..exceptions import InvalidValueError
from ..sampling import ConfigurationSampler
from ..tasks import FrameTask
from .arguments import (  # noqa: F401 - count: importable here, as the searches import it
    check_frame_name,
    check_search,
    count,
    start_and_reference,
    target_pose,
)
from .attempt import IKResult, Search
from .iteration import make_iteration
from .joints import Wrap, held_qpos, ranges
from .tuning import IKTuning

_SCRATCH = threading.local()
"""Per thread, the last few models' workspaces (making an MjData costs more than a whole
solve): ``_SCRATCH.cache = {id(model): _Workspace}``."""
_SCRATCH_SIZE = 4


class _Workspace:
    """One model's scratch configuration (the caller's is never used) and, per frame
    and kind of target, its FrameTask and iteration, made once per thread."""

    def __init__(self, model: mujoco.MjModel):
        self.model = model
        self.cfg = Configuration(model)
        self.ranges = ranges(model)
        self.wrap = Wrap(model)
        self.sampler = ConfigurationSampler(model)
        self._iterations: dict[tuple[str, str, bool, float], tuple[FrameTask, object]] = {}
        self._held: dict[tuple[str, str], np.ndarray] = {}

    def held(self, frame_name: str, frame_type: str) -> np.ndarray:
        """:func:`~qpik.ik.joints.held_qpos` of the frame, worked out once."""
        key = (frame_name, frame_type)
        if key not in self._held:
            self._held[key] = held_qpos(self.model, frame_name, frame_type)
        return self._held[key]

    def iteration(
        self, frame_name: str, frame_type: str, T: np.ndarray, position_only: bool, gain: float
    ):
        """``(task, iteration)`` of this frame, kind of target and range gain, the task's
        target set to ``T`` (checked; an unknown frame raises as FrameTask does)."""
        key = (frame_name, frame_type, position_only, gain)
        entry = self._iterations.get(key)
        if entry is None:
            task = FrameTask(
                frame_name,
                frame_type,
                orientation_cost=0.0 if position_only else 1.0,
                gain=1.0,
                model=self.model,
            )
            task.set_target(T)
            iteration = make_iteration(self.cfg, task, range_gain=gain)
            entry = self._iterations[key] = (task, iteration)
        else:
            entry[0].set_target(T)
        return entry


def workspace(model: mujoco.MjModel) -> _Workspace:
    """This thread's workspace of ``model``."""
    cache = getattr(_SCRATCH, "cache", None)
    if cache is None:
        cache = _SCRATCH.cache = {}
    ws = cache.get(id(model))
    if ws is None or ws.model is not model:
        if len(cache) >= _SCRATCH_SIZE:
            cache.pop(next(iter(cache)))
        ws = cache[id(model)] = _Workspace(model)
    return ws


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
    restarts: int = 50,
    seed: int = 0,
    check_collisions: bool = False,
    candidates: int = 1,
    tuning: IKTuning | None = None,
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
        restarts: Attempts from random configurations after the first, ≥ 0. The
            default 50 costs time only on targets that are hard or out of reach (an
            attempt there stalls within about ten iterations), and leaves room for a
            pose whose basin from random starts is small.
        seed: Seed of the restarts' random configurations.
        check_collisions: Refuse configurations with penetrating contacts.
        candidates: Successes to collect (within the attempts) before returning the one
            nearest the posture; 1 returns the first (fastest), more trade time for a
            nearer branch (module docstring, "Which solution").
        tuning: How the search steps, stalls and restarts (:class:`~qpik.IKTuning`;
            None: the default).

    Raises:
        InvalidValueError, InvalidFrameError, UnknownNameError: bad input (the message
            names it); never for a target that cannot be reached.
    """
    check_frame_name(frame_name, "solve_ik")
    model, current = _model_and_start(model_or_configuration)
    tolerances, budget, tuning = check_search(
        (position_tolerance, orientation_tolerance),
        (max_iterations, restarts, seed, candidates),
        check_collisions,
        tuning,
    )
    T, position_only = target_pose(target)
    ws = workspace(model)
    task, iteration = ws.iteration(frame_name, frame_type, T, position_only, tuning.range_gain)
    start, reference = start_and_reference(model, q0, posture, current, ws.ranges)
    search = Search(iteration, task, position_only, tolerances, check_collisions, tuning)
    held = ws.held(frame_name, frame_type)
    return run_attempts(search, ws, start, reference, held, *budget)


def _model_and_start(obj: object) -> tuple[mujoco.MjModel, np.ndarray | None]:
    """``(model, its configuration's q or None)`` of solve_ik's first argument."""
    if isinstance(obj, mink.Configuration):  # qpik's or mink's own
        return obj.model, obj.q.copy()
    if isinstance(obj, mujoco.MjModel):
        return obj, None
    raise InvalidValueError(
        f"solve_ik needs a mujoco.MjModel or a qpik.Configuration (or mink's), got {obj!r}"
    )


def run_attempts(
    search: Search,
    ws: _Workspace,
    start: np.ndarray,
    reference: np.ndarray,
    held: np.ndarray,
    max_iterations: int,
    restarts: int,
    seed: int,
    candidates: int,
) -> IKResult:
    """The first attempt from ``start``, then restarts until ``candidates`` successes
    or the budget runs out (module docstring, "Termination rule", "Which solution"); a
    restart draws the joints that move the frame and keeps the ``held`` entries of
    ``qpos`` at the start's."""
    best: IKResult | None = None
    found: list[IKResult] = []
    tuning = search.tuning
    for attempt in range(restarts + 1):
        if attempt == 1:
            rng = np.random.default_rng(seed)  # made only when a restart needs it
        if attempt == 0:
            q = start
        else:
            q = ws.sampler.draw(rng, tuning.spread(attempt))
            q[held] = start[held]
        exact = attempt >= tuning.clipped_attempts
        result = search.attempt(q, max_iterations, exact=exact)
        if result.success:
            found.append(result)
            if len(found) == candidates:
                break
        elif best is None or search.key(result) < search.key(best):
            best = result
    if found:  # the nearest success, its wrapping joints' angles nearest the posture's
        if len(found) > 1:
            best = min(found, key=lambda r: ws.wrap.distance(r.q, reference))
        else:
            best = found[0]
        q = ws.wrap.nearest_one(best.q, reference)
    else:
        assert best is not None
        q = best.q
    return IKResult(
        best.success, q, best.position_error, best.orientation_error, search.iterations,
        attempt, best.collisions,
    )  # fmt: skip

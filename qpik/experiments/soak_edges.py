"""The soak at the edges of the constraint set: collisions, a Cartesian speed limit and
starts in penetration (scenarios ``collide`` and ``collide-accel`` of ``qpik soak``).

The tool follows a position target (K = 20 /s, orientation weighted 0.3) that jumps
every 0.2 s, by turns, to the centre of one of the arm's own links at home, to a point
under the floor, or to a random point of the workspace; every fourth jump also puts the
arm in a random configuration whose deepest pair is 5–40 mm in penetration (the solver
reset, as a new start). Limits: the scene's speed limits and joint ranges, a
:class:`~qpik.CollisionAvoidanceLimit` on every pair of
:func:`~qpik.limits.collision_pairs`, a :class:`~qpik.FrameVelocityLimit` of
``CARTESIAN`` m/s on the tool, and for ``collide-accel`` the soak's acceleration limit.
λ = 0.01. Besides the soak's own checks, every tick:

- **no approach inside d_s**: a pair closer than its safety distance gets no closer
  (``APPROACH_TOL`` per tick for the linearisation);
- **no entering**: a pair at or beyond d_s comes no closer than d_s − ``ENTER_TOL``;
- **Cartesian speed**: ‖J_v q̇‖ of the tool ≤ ``CARTESIAN`` (to the soak's ``TOL``,
  relative; to its stated tolerance for an approximate backend's answer, osqp's, which
  meets rows only to that);
- **no chatter**: no joint's command flips sign on ``CHATTER_RUN`` ticks in a row at
  more than 10 % of its speed limit each time — a sustained alternation, as a row
  rocking a face between its edges makes (a reversal or a one-tick blip, as when the
  tasks take over from a relaxed separation, is motion; the tick of a jump or a new
  start is not counted).
"""

from __future__ import annotations

import mujoco
import numpy as np

from .. import scenes
from ..configuration import Configuration
from ..controller import Controller
from ..limits import (
    AccelerationLimit,
    CollisionAvoidanceLimit,
    ConfigurationLimit,
    FrameVelocityLimit,
    VelocityLimit,
)
from ..limits.collision_pairs import collision_pairs
from ..solution import Solution
from ..solver import Solver
from ..tasks import FrameTask

SCENARIOS = ("collide", "collide-accel")
CARTESIAN = 0.5
"""The tool's Cartesian speed limit (m/s)."""
APPROACH_TOL = 2e-5
"""How much closer (m) a pair inside its safety distance may come in one tick: the rows
hold ḋ ≥ 0 to first order; the rest is the tick's curvature."""
ENTER_TOL = 1e-3
"""How far below the safety distance (m) a pair from outside may come (a flat face's
other points sink within a tick before their own rows push them back)."""
CHATTER = 0.1
"""A sign flip counts as chatter when both commands exceed this fraction of the speed
limit."""
CHATTER_RUN = 3
"""Consecutive sign flips of one joint that make chatter."""
PENETRATE_EVERY = 4
"""Every this many jumps, the arm starts again in penetration."""


def make_controller(
    scene: str, backend: str, mode: str, scenario: str, dt: float, accel: float
) -> tuple[Controller, FrameTask]:
    """The controller of a collide scenario (see the module docstring)."""
    model = scenes.load(scene)
    facts = scenes.facts(scene)
    cfg = Configuration.from_keyframe(model, facts.home_keyframe)
    tool = FrameTask(facts.tool_frame, facts.tool_frame_type, orientation_cost=0.3, gain=20.0)
    limits: list = [
        VelocityLimit(model),
        ConfigurationLimit(model),
        CollisionAvoidanceLimit(model, collision_pairs(model)),
        FrameVelocityLimit(facts.tool_frame, facts.tool_frame_type, max_linear=CARTESIAN),
    ]
    if scenario == "collide-accel":
        limits.append(AccelerationLimit(model, accel))
    solver = Solver([tool], limits, damping=0.01, backend=backend, limit_mode=mode)
    return Controller(solver, cfg, dt), tool


class EdgeTargets:
    """Seeded targets at the edges: inside the arm, under the floor, anywhere; and
    starts in penetration."""

    def __init__(self, rng: np.random.Generator, model: mujoco.MjModel, home: np.ndarray):
        self.rng, self.model = rng, model
        data = mujoco.MjData(model)
        data.qpos[:] = home
        mujoco.mj_kinematics(model, data)
        self.own = [
            data.geom_xpos[g].copy()
            for g in range(model.ngeom)
            if model.geom_contype[g] and model.body_parentid[model.geom_bodyid[g]] != 0
        ]
        self.pairs = collision_pairs(model)
        self.jumps = 0

    def next_target(self) -> np.ndarray:
        """The next target (m): by turns inside the arm, under the floor, anywhere."""
        kind, rng = self.jumps % 3, self.rng
        self.jumps += 1
        if kind == 0 and self.own:
            return self.own[int(rng.integers(len(self.own)))]
        if kind == 1:
            return rng.uniform([-0.5, -0.5, -0.3], [0.5, 0.5, -0.05])
        return rng.uniform([-0.6, -0.6, 0.0], [0.6, 0.6, 0.8])

    def penetrating_start(self) -> np.ndarray:
        """A random configuration whose deepest pair is 5–40 mm in penetration."""
        model, data = self.model, mujoco.MjData(self.model)
        lo, hi = model.jnt_range[:, 0], model.jnt_range[:, 1]
        while True:
            data.qpos[:] = self.rng.uniform(lo, hi)
            mujoco.mj_kinematics(model, data)
            if -0.04 <= distances(model, data, self.pairs).min() <= -0.005:
                return data.qpos.copy()


def distances(model: mujoco.MjModel, data: mujoco.MjData, pairs: list) -> np.ndarray:
    """Every pair's signed distance (m; up to 1 m)."""
    return np.array([mujoco.mj_geomDistance(model, data, a, b, 1.0, None) for a, b in pairs])


class EdgeChecks:
    """The per-tick checks of the collide scenarios, and their counts."""

    def __init__(self, ctrl: Controller, tool: FrameTask):
        model = ctrl.model
        self.model, self.ctrl = model, ctrl
        self.pairs = collision_pairs(model)
        self.d_s = next(
            lim.minimum_distance_from_collisions
            for lim in ctrl.solver.limits
            if isinstance(lim, CollisionAvoidanceLimit)
        )
        self.site = model.site(tool.frame_name).id
        self.jac = np.zeros((3, model.nv))
        self.speed = scenes.velocity_limits(model)
        self.before = distances(model, ctrl.configuration.data, self.pairs)
        self.prev: np.ndarray | None = None
        self._fast_prev = np.zeros(model.nv, dtype=bool)
        self._run = np.zeros(model.nv, dtype=int)  # consecutive sign flips per joint
        self.counts = {"approach": 0, "entering": 0, "cartesian": 0, "chatter": 0}
        self.worst = {"cartesian": 0.0, "approach": 0.0, "closest": np.inf}

    def restart(self) -> None:
        """A new start (the arm was put elsewhere): forget the last tick."""
        self.before = distances(self.model, self.ctrl.configuration.data, self.pairs)
        self.prev = None
        self._run[:] = 0

    def tick(self, sol: Solution, jumped: bool, tol: float) -> str:
        """Check the tick just applied; what went wrong, in words ("" when nothing)."""
        model, data = self.model, self.ctrl.configuration.data
        after = distances(model, data, self.pairs)
        inside = self.before < self.d_s - 1e-4
        worse = np.where(inside, self.before - after, 0.0).max(initial=0.0)
        entered = (~inside) & (after < self.d_s - ENTER_TOL)
        self.worst["approach"] = max(self.worst["approach"], float(worse))
        self.worst["closest"] = min(self.worst["closest"], float(after[~inside].min(initial=1.0)))
        problems = []
        if worse > APPROACH_TOL:
            self.counts["approach"] += 1
            problems.append(f"a pair inside d_s came {worse:.1e} m closer")
        if entered.any():
            self.counts["entering"] += 1
            problems.append(f"a pair entered to {after[entered].min():.4f} m")
        self.before = after
        # The tool's speed with the configuration the command was solved at: the
        # solver's own Jacobian of the tick (the rows are linear in q̇).
        problems += self._cartesian(sol, tol)
        fast = np.abs(sol.qdot) > CHATTER * self.speed
        if self.prev is not None and not jumped:
            flips = (np.sign(sol.qdot) != np.sign(self.prev)) & fast & self._fast_prev
            self._run = np.where(flips, self._run + 1, 0)
            if np.any(self._run >= CHATTER_RUN):
                self.counts["chatter"] += 1
                problems.append(
                    f"chatter on dof {np.flatnonzero(self._run >= CHATTER_RUN).tolist()}"
                )
        else:
            self._run[:] = 0
        self.prev, self._fast_prev = sol.qdot.copy(), fast
        return "; ".join(problems)

    def before_tick(self) -> None:
        """Read the tool's Jacobian at the configuration the next command is solved at."""
        mujoco.mj_jacSite(self.model, self.ctrl.configuration.data, self.jac, None, self.site)

    def _cartesian(self, sol: Solution, tol: float) -> list[str]:
        ratio = float(np.linalg.norm(self.jac @ sol.qdot)) / CARTESIAN - 1.0
        self.worst["cartesian"] = max(self.worst["cartesian"], ratio)
        if ratio > tol:
            self.counts["cartesian"] += 1
            return [f"tool at {1 + ratio:.9f} of its Cartesian speed limit"]
        return []

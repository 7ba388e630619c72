r"""The solvers ``qpik bench ik`` times, one small adapter each, with one signature.

``make(name, model, site, ...)`` builds a solver whose ``solve(T, q_start, seed)`` takes
a target pose ``T`` (4×4, world frame, m) and a start ``q_start`` (``nq``, inside the
ranges) and returns an :class:`Answer`: the configuration the solver handed back (or
``None`` when it hands back none), its iteration count (-1 where the solver does not say)
and whether it *claimed* success. The bench judges every answer itself by MuJoCo's FK
(:func:`pose_errors`), never by the claim. Building (a URDF parse, a solver's set-up)
is outside the timed call. The adapters stay in one module: they answer through one
interface (:class:`Answer`, :class:`Tolerances`), the mink and PlaCo loops share one
restart budget and the constants copied from qpik's defaults, and :func:`make` and
:func:`unavailable` read one table of them all.

- ``qpik``: :func:`qpik.solve_ik` with its defaults (100 iterations per attempt, 50
  random restarts seeded by ``seed``, stall detection).
- ``numpy``: the same :func:`qpik.solve_ik` on its NumPy reference (the compiled path
  off while it solves).
- ``placo``: PlaCo's ``KinematicsSolver`` (C++, on Pinocchio) on
  :func:`qpik.urdf.to_urdf`'s URDF, its floating base masked: a soft frame task
  (position and orientation weight 1), the joint ranges as hard constraints (PlaCo's
  default), a regularisation :data:`PLACO_REGULARIZATION` ‖Δq‖², ``solve(True)`` and
  ``update_kinematics()`` per iteration until PlaCo's own FK meets the tolerances —
  PlaCo's frame task asks for the whole error in one step and it has no adaptive
  damping; budget and restarts as the mink loop's (below).
- ``mink``: a plain mink loop, what a mink user writes: ``mink.FrameTask`` (position
  and orientation cost 1, gain 1 — a full Gauss–Newton step) and
  ``mink.ConfigurationLimit`` (gain :data:`RANGE_GAIN`), ``mink.solve_ik(...,
  dt=1, solver="daqp")``, ``integrate_inplace``, until MuJoCo's FK meets the tolerances.
  The damping is qpik's law so that the two iterate alike and the comparison is one of
  implementations: mink's ``lm_damping`` = :data:`LM_WEIGHT` (mink adds
  ``lm_damping·‖W e‖²`` to the Hessian's diagonal) and ``damping`` = λ₀² =
  :data:`BASE_DAMPING`² (qpik's values, copied: the constants of a peer do not follow
  qpik's tuning). Budget as qpik's defaults — :data:`MAX_ITERATIONS` per attempt,
  :data:`RESTARTS` restarts, each from a configuration uniform in the ranges
  (``qpik.sampling.random_configuration``, seeded by ``seed``) — but no stall rule and
  no smarter restarts: an attempt that does not converge runs to the cap.
- ``tracik``: TRAC-IK through ``pytracik`` on :func:`qpik.urdf.to_urdf`'s URDF (its
  limits, rounded inward to float32 by :func:`float32_limits_inside`; ``pytracik``'s
  limit setter is not called), solve type ``Speed`` (return the first solution; TRAC-IK
  runs its KDL and its SQP solver in two threads, so on a loaded two-core machine its
  wall-clock figures and its timeouts suffer most), timeout
  :data:`TRACIK_TIMEOUT_S` (TRAC-IK's default) and ε = :data:`TRACIK_EPS`: TRAC-IK
  accepts when each of the 6 components of the pose error is within ε, so ε·√3 ≤ 1e-4 m
  keeps its acceptance inside the bench's position tolerance while giving it the most room.
- ``rtb``: the Robotics Toolbox's C++ ``ik_LM`` with ``method="chan"`` (Chan &
  Lawrence's damping ``λ E I``, its default ``k`` = 1) on the ETS of the robot read from
  the same URDF, ``joint_limits=True`` (it rejects answers outside the limits and
  searches again), its own defaults for the search (``ilimit`` 30 iterations per
  search, ``slimit`` 100 searches from random configurations, drawn by its C++ code and
  not seeded by the bench) and ``tol`` =
  :data:`RTB_TOL`: it stops at ``E = ½‖e‖² < tol`` (e: position and angle-axis error),
  so ``tol`` = ½ (1e-4)² guarantees the bench's 1e-4 m — its default 1e-6 allows 1.4 mm.
"""

from __future__ import annotations

import io
import math
import xml.etree.ElementTree as ET
from collections.abc import Callable
from typing import NamedTuple, Protocol, cast

import mink
import mujoco
import numpy as np

from ..exceptions import InvalidValueError
from ..ik import solve_ik
from ..sampling import random_configuration
from ..urdf import ROOT_LINK, chain_joints, to_urdf
from .tick_peers import reference_path

LM_WEIGHT = 0.02
"""mink's ``lm_damping``: c of λ² = c‖W e‖² + λ₀², qpik's value (``qpik.IKTuning.lm_weight``)."""
BASE_DAMPING = 1e-4
"""λ₀ (task units per rad), qpik's value (``qpik.IKTuning.base_damping``); mink's ``damping``
is λ₀²."""
RANGE_GAIN = 0.95
"""The ConfigurationLimit's gain, qpik's value (and mink's default)."""
MAX_ITERATIONS = 100
"""Iterations per attempt of the mink loop (``qpik.solve_ik``'s default)."""
RESTARTS = 50
"""Random restarts of the mink loop (``qpik.solve_ik``'s default)."""
TRACIK_TIMEOUT_S = 0.005
"""TRAC-IK's time budget per solve (s): its default."""
TRACIK_EPS = 5e-5
"""TRAC-IK's per-component tolerance (m, rad): √3·5e-5 = 8.7e-5 m ≤ 1e-4 m."""
RTB_TOL = 0.5 * 1e-4**2
"""``ik_LM``'s tolerance on ``½‖e‖²`` (m², rad²): ‖e‖ < 1e-4."""
PEERS = ("numpy", "mink", "tracik", "rtb", "placo")
"""The peers, in the order of the table (after qpik); ``numpy`` is qpik itself on its
NumPy reference."""
PLACO_REGULARIZATION = BASE_DAMPING**2
"""The weight of PlaCo's ‖Δq‖² regularisation in its IK loop: qpik's λ₀²."""


class Answer(NamedTuple):
    """What a solver handed back: ``q`` (``nq``) or ``None``, its iteration count (-1:
    not reported) and whether it claimed success."""

    q: np.ndarray | None
    iterations: int
    claimed: bool


class Solver(Protocol):
    name: str

    def solve(self, T: np.ndarray, q_start: np.ndarray, seed: int) -> Answer: ...


class Tolerances(NamedTuple):
    position: float
    """m"""
    orientation: float
    """rad"""


def pose_errors(data: mujoco.MjData, site: int, T: np.ndarray) -> tuple[float, float]:
    r"""``(‖p_d − p‖ in m, ‖log(R_d Rᵀ)‖ in rad)`` of site ``site`` at ``data``'s
    kinematics; the angle as :math:`\operatorname{atan2}(\|\operatorname{vee}(E - E^T)\|/2,
    (\operatorname{tr} E - 1)/2)` with :math:`E = R_d R^T`, accurate at 0 and π alike."""
    R = data.site_xmat[site].reshape(3, 3)
    E = T[:3, :3] @ R.T
    sin = 0.5 * math.hypot(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1])
    cos = 0.5 * (E[0, 0] + E[1, 1] + E[2, 2] - 1.0)
    return float(np.linalg.norm(T[:3, 3] - data.site_xpos[site])), math.atan2(sin, cos)


class QpikSolver:
    """:func:`qpik.solve_ik` with its defaults."""

    name = "qpik"

    def __init__(self, model: mujoco.MjModel, site: str, tol: Tolerances) -> None:
        self.model, self.site, self.tol = model, site, tol

    def solve(self, T: np.ndarray, q_start: np.ndarray, seed: int) -> Answer:
        r = solve_ik(
            self.model,
            self.site,
            T,
            q0=q_start,
            seed=seed,
            position_tolerance=self.tol.position,
            orientation_tolerance=self.tol.orientation,
        )
        return Answer(r.q, r.iterations, r.success)


class QpikReference(QpikSolver):
    """:func:`qpik.solve_ik` on its NumPy reference (the compiled path off while it
    solves): the row the compiled search is measured against."""

    name = "numpy"

    def solve(self, T: np.ndarray, q_start: np.ndarray, seed: int) -> Answer:
        with reference_path():
            return super().solve(T, q_start, seed)


class PlacoLoop:
    """PlaCo's KinematicsSolver iterated to the pose (module docstring)."""

    name = "placo"

    def __init__(self, model: mujoco.MjModel, site: str, tol: Tolerances) -> None:
        import tempfile
        import warnings

        with warnings.catch_warnings():  # its collision library warns of its own rename
            warnings.simplefilter("ignore", DeprecationWarning)
            import placo

        self.model, self.tol = model, tol
        with tempfile.TemporaryDirectory() as folder:
            path = f"{folder}/robot.urdf"
            with open(path, "w") as f:
                f.write(to_urdf(model, site))
            self.robot = placo.RobotWrapper(path)
        self._names = list(self.robot.joint_names())  # the chain's joints: MuJoCo's order
        self.solver = placo.KinematicsSolver(self.robot)
        self.solver.mask_fbase(True)
        self.solver.add_regularization_task(PLACO_REGULARIZATION)
        self.task = self.solver.add_frame_task(site, np.eye(4))
        self.task.configure("tool", "soft", 1.0, 1.0)
        self.site, self._site = site, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)

    def solve(self, T: np.ndarray, q_start: np.ndarray, seed: int) -> Answer:
        self.task.T_world_frame = T
        done, iterations = _restarting(self.model, q_start, seed, lambda q: self._attempt(q, T))
        return Answer(self._q(), iterations, done)

    def _q(self) -> np.ndarray:
        return np.array([self.robot.get_joint(n) for n in self._names])

    def _attempt(self, q: np.ndarray, T: np.ndarray) -> tuple[bool, int]:
        """Iterate from ``q``: (converged by PlaCo's own FK, iterations)."""
        robot = self.robot
        for name, value in zip(self._names, q.tolist()):
            robot.set_joint(name, value)
        robot.update_kinematics()
        for step in range(MAX_ITERATIONS + 1):
            ep, er = _pose_errors(np.asarray(robot.get_T_world_frame(self.site)), T)
            if ep <= self.tol.position and er <= self.tol.orientation:
                return True, step
            if step == MAX_ITERATIONS:
                break
            self.solver.solve(True)
            robot.update_kinematics()
        return False, MAX_ITERATIONS


def _restarting(
    model: mujoco.MjModel,
    q_start: np.ndarray,
    seed: int,
    attempt: Callable[[np.ndarray], tuple[bool, int]],
) -> tuple[bool, int]:
    """The loops' budget: ``attempt(q)`` from ``q_start``, then from up to
    :data:`RESTARTS` configurations uniform in the ranges drawn with ``seed``, until one
    converges: ``(converged, iterations over all attempts)``."""
    rng, q, iterations = np.random.default_rng(seed), q_start, 0
    for k in range(RESTARTS + 1):
        if k:
            q = random_configuration(model, rng)
        done, steps = attempt(q)
        iterations += steps
        if done:
            return True, iterations
    return False, iterations


def _pose_errors(X: np.ndarray, T: np.ndarray) -> tuple[float, float]:
    """``(‖p_d − p‖, angle of R_d Rᵀ)`` of a pose ``X`` against the target ``T``."""
    E = T[:3, :3] @ X[:3, :3].T
    sin = 0.5 * math.hypot(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1])
    cos = 0.5 * (E[0, 0] + E[1, 1] + E[2, 2] - 1.0)
    return float(np.linalg.norm(T[:3, 3] - X[:3, 3])), math.atan2(sin, cos)


class MinkLoop:
    """The plain mink loop (module docstring)."""

    name = "mink"

    def __init__(self, model: mujoco.MjModel, site: str, tol: Tolerances) -> None:
        self.model, self.tol = model, tol
        self.site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)
        self.configuration = mink.Configuration(model)
        self.task = mink.FrameTask(
            site, "site", position_cost=1.0, orientation_cost=1.0, lm_damping=LM_WEIGHT
        )
        self.limits = [mink.ConfigurationLimit(model, gain=RANGE_GAIN)]

    def solve(self, T: np.ndarray, q_start: np.ndarray, seed: int) -> Answer:
        self.task.set_target(mink.SE3.from_matrix(T))
        done, iterations = _restarting(self.model, q_start, seed, lambda q: self._attempt(q, T))
        return Answer(self.configuration.q.copy(), iterations, done)

    def _attempt(self, q: np.ndarray, T: np.ndarray) -> tuple[bool, int]:
        """Iterate from ``q``: (converged, iterations)."""
        cfg = self.configuration
        cfg.update(q)
        for step in range(MAX_ITERATIONS + 1):
            ep, er = pose_errors(cfg.data, self.site, T)
            if ep <= self.tol.position and er <= self.tol.orientation:
                return True, step
            if step == MAX_ITERATIONS:
                break
            v = mink.solve_ik(
                cfg, [self.task], 1.0, "daqp", damping=BASE_DAMPING**2, limits=self.limits
            )
            cfg.integrate_inplace(v, 1.0)
        return False, MAX_ITERATIONS


class TracIK:
    """TRAC-IK via ``pytracik`` (module docstring)."""

    name = "tracik"

    def __init__(
        self,
        model: mujoco.MjModel,
        site: str,
        tol: Tolerances,
        timeout_s: float = TRACIK_TIMEOUT_S,
    ) -> None:
        import pytracik

        self._ik = pytracik.ik
        self._solver = pytracik.TRAC_IK(
            ROOT_LINK,
            site,
            float32_limits_inside(to_urdf(model, site)),
            timeout_s,
            TRACIK_EPS,
            pytracik.SolveType.Speed,
        )
        self._quat = np.empty(4)

    def solve(self, T: np.ndarray, q_start: np.ndarray, seed: int) -> Answer:
        w, x, y, z = _quaternion(T, self._quat)
        r = self._ik(self._solver, q_start, T[0, 3], T[1, 3], T[2, 3], x, y, z, w)
        found = r[0] >= 0  # TRAC-IK's return code: < 0 when it found nothing
        return Answer(np.array(r[1:]) if found else None, -1, bool(found))


class RtbLM:
    """The Robotics Toolbox's C++ ``ik_LM``, Chan's damping (module docstring)."""

    name = "rtb"

    def __init__(self, model: mujoco.MjModel, site: str, tol: Tolerances) -> None:
        import roboticstoolbox as rtb
        from roboticstoolbox.models.URDF.URDFRobot import URDF_file

        links, name, _ = URDF_file(io.StringIO(to_urdf(model, site)))
        self._ets = rtb.Robot(links, name=name).ets(end=site)

    def solve(self, T: np.ndarray, q_start: np.ndarray, seed: int) -> Answer:
        sol = self._ets.ik_LM(T, q0=q_start, tol=RTB_TOL, joint_limits=True, method="chan")
        return Answer(np.asarray(sol.q, dtype=float), int(sol.iterations), bool(sol.success))


def float32_limits_inside(urdf: str) -> str:
    """``urdf`` with each joint limit replaced by the nearest float32 inside the range.

    ``pytracik`` holds the limits as float32 (``get_joint_lower_bounds`` of -2.8973 gives
    -2.8973000049591064): left as written, half of the Panda's limits widen by up to
    half a float32 step (5e-9 rad here) and TRAC-IK's answers at a limit fall outside
    MuJoCo's range. Limits that float32 represents keep its answers inside, at most one
    float32 step (2.4e-7 rad for |q| < 4) from the URDF's."""
    robot = ET.fromstring(urdf)
    for limit in robot.iter("limit"):
        for key, toward in (("lower", np.inf), ("upper", -np.inf)):
            if key in limit.attrib:
                exact = float(cast(str, limit.get(key)))  # key in limit.attrib
                f = np.float32(exact)
                if (float(f) < exact) if key == "lower" else (float(f) > exact):
                    f = np.nextafter(f, np.float32(toward))  # (compared as float64)
                limit.set(key, repr(float(f)))
    return ET.tostring(robot, encoding="unicode")


def _quaternion(T: np.ndarray, out: np.ndarray) -> np.ndarray:
    """The unit quaternion (w, x, y, z) of ``T``'s rotation, written into ``out``."""
    mujoco.mju_mat2Quat(out, np.ascontiguousarray(T[:3, :3]).ravel())
    return out


_MAKERS: dict[str, tuple[str | None, Callable[..., Solver]]] = {
    "qpik": (None, QpikSolver),
    "numpy": (None, QpikReference),
    "mink": (None, MinkLoop),
    "tracik": ("pytracik", TracIK),
    "rtb": ("roboticstoolbox", RtbLM),
    "placo": ("placo", PlacoLoop),
}


def unavailable(name: str) -> str | None:
    """Why peer ``name`` cannot run here (its package missing), else ``None``."""
    module = _MAKERS[name][0]
    if module is None:
        return None
    try:
        __import__(module)
    except Exception as exc:  # an import that fails for any reason: skip the peer
        return f"{module} not importable ({type(exc).__name__}: {exc}); pip install 'qpik[bench]'"
    return None


def make(
    name: str,
    model: mujoco.MjModel,
    site: str,
    tol: Tolerances,
    tracik_timeout_s: float = TRACIK_TIMEOUT_S,
) -> Solver:
    """Solver ``name`` ("qpik" or one of :data:`PEERS`) for ``model``'s site ``site``;
    ``tracik_timeout_s`` is TRAC-IK's wall-clock budget per solve (s), the only budget
    in seconds among the solvers (the others count iterations).

    The URDF peers need the chain from the world to the site to hold every joint of the
    model (their joint vector is then MuJoCo's ``qpos``)."""
    whole = model.nq == model.njnt and chain_joints(model, site) == list(range(model.njnt))
    if _MAKERS[name][0] is not None and not whole:
        raise InvalidValueError(
            f"{name}: the chain to {site!r} is not the model's every joint, one qpos each"
        )
    if name == "tracik":
        return TracIK(model, site, tol, tracik_timeout_s)
    return _MAKERS[name][1](model, site, tol)

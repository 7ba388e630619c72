"""Shared helpers of the test suite: the scenes, their tool frames, seeded draws of
configurations, poses and tasks, skip marks for optional backends, and the KKT residual
of a box QP. Imported as ``helpers`` (``tests/`` is on the path, see pyproject.toml)."""

from pathlib import Path

import numpy as np
import pytest

import qpik
from qpik import backends
from qpik.sampling import random_configuration

ROOT = Path(__file__).resolve().parent.parent
"""The repository: its README, docs and examples (tests read them; the package is the
installed one)."""
EXAMPLES = ROOT / "examples"

SCENES = ("two_link", "ur5e", "panda")
ARMS = ("two_link", "two_link_vertical", "ur5e", "panda")
"""The shipped scenes that are one arm fixed to the world (hinges only, no floating base)."""
WHOLE_BODY = ("humanoid", "mobile_ur5e", "bimanual")
"""The shipped scenes beyond one fixed arm: a floating base, a planar base, two arms."""
SITE = {name: qpik.scenes.facts(name).tool_frame for name in SCENES}


def random_q(model, rng, shrink=0.9):
    """A random configuration (nq,) inside the ranges shrunk to ``shrink`` of their width
    (for the shipped scenes, the same draw as ``mid + half·rng.uniform(-1, 1, nq)``)."""
    return random_configuration(model, rng, shrink)


def position_task_at_random(name, models, rng, gain=1.5):
    """A random configuration of scene ``name`` (:func:`random_q`) and a position-only
    FrameTask on its tool site with gain ``gain`` (1/s), its target 0.2 m (normal) away
    (in the plane for the two-link arm): ``(cfg, task)``."""
    model = models[name]
    cfg = qpik.Configuration(model, random_q(model, rng))
    site = SITE[name]
    task = qpik.FrameTask(site, orientation_cost=0.0, gain=gain, model=model)
    p = cfg.get_transform_frame_to_world(site, "site").translation()
    target = p + rng.normal(scale=0.2, size=3)
    if name == "two_link":
        target[2] = 0.0
    task.set_target(pose_matrix(target))
    return cfg, task


def pose_matrix(p, R=None):
    T = np.eye(4)
    T[:3, 3] = p
    if R is not None:
        T[:3, :3] = R
    return T


def random_rotation(rng):
    """A uniformly random rotation (mink.SO3) drawn from ``rng`` (deterministic)."""
    import mink

    q = rng.normal(size=4)
    return mink.SO3(wxyz=q / np.linalg.norm(q))


def random_pose(rng, scale=1.0):
    """A random mink.SE3: uniform rotation, normal translation (m)."""
    import mink

    return mink.SE3.from_rotation_and_translation(random_rotation(rng), scale * rng.normal(size=3))


def needs(*names):
    """Skip marks for the backends of ``names`` not in ``qpik.backends.available()``."""
    have = backends.available()
    return [pytest.mark.skip(reason=f"{n} not installed") for n in names if n not in have]


def installed(names, fast=None):
    """``names`` as parameters, those not installed skipped (so the ids stay the same
    on every machine and a missing optional solver shows as a skip); with ``fast``, those
    not in it are also marked ``slow`` (as :func:`slow_but`)."""
    slow = fast is not None
    return [
        pytest.param(n, marks=[*needs(n), *([pytest.mark.slow] if slow and n not in fast else [])])
        for n in names
    ]


def slow_but(names, fast):
    """``names`` as parameters, each one not in ``fast`` marked ``slow``: the fast suite
    runs the representatives in ``fast``, the slow suite the rest (the ids unchanged).
    A tuple is the values of several parameters."""
    return [
        pytest.param(
            *(n if isinstance(n, tuple) else (n,)), marks=() if n in fast else pytest.mark.slow
        )
        for n in names
    ]


def kkt_residual(problem, x, tol=1e-9):
    r"""Largest violation of the optimality conditions of
    :math:`\min \tfrac12 x^T H x + c^T x,\ l \le x \le u` at ``x``: the box itself, the
    gradient :math:`g = Hx + c` on free joints (zero), and its sign on bound joints
    (:math:`g \ge 0` at a lower bound, :math:`g \le 0` at an upper one). A joint is on
    a bound within ``tol·(1 + |x|)``."""
    H, c = problem.hessian().copy(), problem.gradient().copy()
    g = H @ x + c
    lo, hi = problem.lower, problem.upper
    near = tol * (1.0 + np.abs(x))
    at_lo, at_hi = x - lo <= near, hi - x <= near
    free = ~(at_lo | at_hi)
    return max(
        np.max(lo - x, initial=0.0),
        np.max(x - hi, initial=0.0),
        np.max(np.abs(g[free]), initial=0.0),
        np.max(-g[at_lo & ~at_hi], initial=0.0),
        np.max(g[at_hi & ~at_lo], initial=0.0),
    )


# A free joint (nq = 7, nv = 6), a limited hinge (±0.5 rad) and an unlimited hinge.
FLOATING = """
<mujoco>
  <compiler angle="radian"/>
  <custom><numeric name="velocity_limits" data="1 1 1 1 1 1 2 2"/></custom>
  <worldbody>
    <body name="base">
      <freejoint name="root"/>
      <geom size="0.1" mass="1"/>
      <body name="l1" pos="0 0 0.1">
        <joint name="j1" type="hinge" axis="0 1 0" range="-0.5 0.5" limited="true"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.5" size="0.03"/>
        <body name="l2" pos="0 0 0.5">
          <joint name="j2" type="hinge" axis="0 1 0"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.4" size="0.03"/>
          <site name="tip" pos="0 0 0.4"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def finite_difference_jacobian(task, cfg, h=1e-6):
    """The task's Jacobian by central differences of ``-compute_error`` (h in rad)."""
    q0 = cfg.q.copy()
    cols = []
    for i in range(cfg.model.nv):
        dq = np.zeros(cfg.model.nv)
        dq[i] = h
        cfg.update(cfg.integrate(dq, 1.0))
        e_plus = task.compute_error(cfg)
        cfg.update(q0)
        cfg.update(cfg.integrate(-dq, 1.0))
        e_minus = task.compute_error(cfg)
        cfg.update(q0)
        cols.append(-(e_plus - e_minus) / (2 * h))
    return np.array(cols).T


def use_path(monkeypatch, pure):
    """Solvers, plants and searches made next run the NumPy reference (``pure``) or the
    compiled path (``QPIK_PURE`` set or removed for the test)."""
    if pure:
        monkeypatch.setenv("QPIK_PURE", "1")
    else:
        monkeypatch.delenv("QPIK_PURE", raising=False)


def far_target_problems(seed, count, nv):
    """Box QPs of a far target at speed limits ±π rad/s: rows of a random Jacobian, a
    desired velocity 50 times its size, λ² = 1e-4 — the unconstrained answer leaves the
    box on most joints, many on the side opposite to the answer's."""
    from qpik.problem import Problem

    rng = np.random.default_rng(seed)
    problems = []
    for _ in range(count):
        P = Problem(6, nv)
        P.A[:] = rng.normal(size=(6, nv))
        P.b[:] = rng.normal(size=6) * 50.0
        P.diag[:] = 1e-4
        P.lower[:], P.upper[:] = -np.pi, np.pi
        problems.append(P)
    return problems

"""Lockstep solving (qpik.batch): every member equals a separate Solver.solve."""

import mink
import numpy as np
import pytest
from conftest import SITE

import qpik
from qpik.batch import BatchSolver
from qpik.sampling import random_configuration


def _setup(model, scene, position_only=False, posture=False):
    rng = np.random.default_rng(5)
    task = qpik.FrameTask(
        SITE[scene], gain=1.0, orientation_cost=0.0 if position_only else 0.5, model=model
    )
    T = np.eye(4)
    T[:3, :3] = (
        qpik.Configuration(model, random_configuration(model, rng))
        .get_transform_frame_to_world(SITE[scene], "site")
        .rotation()
        .as_matrix()
    )
    T[:3, 3] = [0.45, -0.2, 0.35]
    task.set_target(T, velocity=np.array([0.1, 0.0, -0.05, 0.2, 0.0, 0.1]))
    tasks = [task]
    if posture:
        p = qpik.PostureTask(model, cost=0.05, gain=2.0)
        p.set_target(model.key("home").qpos)
        tasks.append(p)
    limits = [qpik.ConfigurationLimit(model), qpik.VelocityLimit(model)]
    return tasks, limits


def _configurations(model, n, rng):
    """Random configurations, a third of them within 1e-3 rad of a range limit (so the
    ConfigurationLimit binds there; the far, fast target makes the speed limits bind)."""
    Q = np.array([random_configuration(model, rng) for _ in range(n)])
    lo, hi = model.jnt_range.T
    for i in range(0, n, 3):
        j = rng.integers(model.nq)
        Q[i, j] = (lo[j] + 1e-3) if rng.random() < 0.5 else (hi[j] - 1e-3)
    return Q


@pytest.mark.parametrize("mode", ["qp", "clip", "scale"])
@pytest.mark.parametrize(
    ("scene", "position_only", "posture"),
    [("ur5e", False, False), ("ur5e", True, False), ("panda", False, True)],
)
def test_every_member_equals_a_separate_solver(models, scene, position_only, posture, mode):
    model = models[scene]
    tasks, limits = _setup(model, scene, position_only, posture)
    rng = np.random.default_rng(9)
    Q = _configurations(model, 40, rng)
    dt = 0.002
    batch = BatchSolver(model, tasks, limits, damping=0.03, limit_mode=mode).solve(Q, dt)
    solver = qpik.Solver(tasks, limits, damping=0.03, limit_mode=mode)
    for i, q in enumerate(Q):
        solver.reset()
        sol = solver.solve(qpik.Configuration(model, q), dt)
        np.testing.assert_allclose(batch.qdot[i], sol.qdot, atol=1e-9, rtol=0)
        assert batch.status[i] == sol.status
        np.testing.assert_allclose(batch.lower[i], sol.lower, atol=1e-12, rtol=1e-12)
        np.testing.assert_allclose(batch.upper[i], sol.upper, atol=1e-12, rtol=1e-12)
    if mode == "qp":
        assert 0 < batch.qp.sum() < len(Q)  # some members needed the QP, some did not
    else:
        assert {str(s) for s in batch.status} == {
            "optimal",
            mode + "ped" if mode == "clip" else "scaled",
        }


def test_rows_equal_the_tasks_rows_near_and_far_from_the_target(models):
    """The vectorised frame rows (rotation error, J_r⁻¹) equal FrameTask's, at angles
    from 0 to near π."""
    from qpik.batch.kinematics import FrameKinematics
    from qpik.batch.rows import frame_rows

    model, site = models["panda"], SITE["panda"]
    rng = np.random.default_rng(3)
    Q = np.array([random_configuration(model, rng) for _ in range(30)])
    task = qpik.FrameTask(site, gain=3.0, position_cost=[1.0, 2.0, 0.5], model=model)
    cfg = qpik.Configuration(model, Q[0])
    task.set_target_from_configuration(cfg)  # member 0: zero error
    A, b = frame_rows(task, *FrameKinematics(model, site).compute(Q))
    for i, q in enumerate(Q):
        cfg.update(q)
        A_ref, b_ref = np.zeros((task.dim, model.nv)), np.zeros(task.dim)
        task.fill(cfg, 0.002, A_ref, b_ref)
        np.testing.assert_allclose(A[i], A_ref, atol=1e-12)
        np.testing.assert_allclose(b[i], b_ref, atol=1e-12)


def test_bad_input_is_refused(models):
    model = models["ur5e"]
    tasks, limits = _setup(model, "ur5e")
    with pytest.raises(qpik.InvalidValueError, match="ConfigurationLimit and VelocityLimit"):
        BatchSolver(model, tasks, [qpik.AccelerationLimit(model, 10.0)])
    with pytest.raises(qpik.InvalidValueError, match="FrameTask and PostureTask"):
        BatchSolver(model, [qpik.DampingTask(model, 0.1)], limits)
    with pytest.raises(qpik.InvalidValueError, match="constant λ > 0"):
        BatchSolver(model, tasks, limits, damping=0.0)
    with pytest.raises(qpik.UnknownNameError, match="limit_mode"):
        BatchSolver(model, tasks, limits, limit_mode="squash")
    solver = BatchSolver(model, tasks, limits, damping=0.01)
    with pytest.raises(qpik.InvalidValueError, match="N x 6"):
        solver.solve(np.zeros((3, 5)), 0.002)
    with pytest.raises(qpik.InvalidValueError, match="finite"):
        solver.solve(np.full((2, 6), np.nan), 0.002)
    with pytest.raises(qpik.InvalidValueError):
        solver.solve(np.zeros((2, 6)), 0.0)


def test_per_member_targets_equal_a_solver_with_that_target(models):
    """Each member tracking its own target (1–3 cm and a few degrees from its tool),
    as a fleet in lockstep would; and a bad pose among them is refused by index."""
    model, site = models["ur5e"], SITE["ur5e"]
    tasks, limits = _setup(model, "ur5e")
    rng = np.random.default_rng(13)
    Q = np.array([random_configuration(model, rng, shrink=0.8) for _ in range(30)])
    targets = []
    for q in Q:
        T = qpik.Configuration(model, q).get_transform_frame_to_world(site, "site")
        step = qpik.sampling.random_quaternion(rng, max_angle=0.05)
        dT = mink.SE3.from_rotation_and_translation(mink.SO3(step), rng.uniform(-0.03, 0.03, 3))
        targets.append((T @ dT).as_matrix())
    targets = np.array(targets)
    batch = BatchSolver(model, tasks, limits, damping=0.03).solve(Q, 0.002, targets)
    solver = qpik.Solver(tasks, limits, damping=0.03)
    for i, q in enumerate(Q):
        tasks[0].set_target(targets[i], velocity=tasks[0].target_velocity)
        solver.reset()
        sol = solver.solve(qpik.Configuration(model, q), 0.002)
        np.testing.assert_allclose(batch.qdot[i], sol.qdot, atol=1e-9, rtol=0)
    bad = targets.copy()
    bad[4, :3, :3] *= 2.0
    with pytest.raises(qpik.InvalidValueError, match=r"targets\[4\]"):
        BatchSolver(model, tasks, limits, damping=0.03).solve(Q, 0.002, bad)
    with pytest.raises(qpik.InvalidValueError, match="30 x 4 x 4"):
        BatchSolver(model, tasks, limits, damping=0.03).solve(Q, 0.002, targets[:3])

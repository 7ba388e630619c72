"""Lockstep solving (qpik.batch): every member equals a separate Solver.solve."""

import mink
import numpy as np
import pytest

import qpik
from qpik.batch import BatchSolver
from qpik.sampling import random_configuration

from helpers import SITE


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
        assert batch.sigma_min[i] == pytest.approx(sol.sigma_min, rel=1e-9, abs=1e-12)
        assert batch.manipulability[i] == pytest.approx(sol.manipulability, rel=1e-9, abs=1e-15)
        assert batch.at_velocity_limit[i].tolist() == sol.at_velocity_limit.tolist()
        assert batch.active_bounds[i].tolist() == sol.active_bounds.tolist()
    if mode == "qp":
        assert 0 < batch.qp.sum() < len(Q)  # some members needed the QP, some did not
    else:
        assert {str(s) for s in batch.status} == {
            "optimal",
            mode + "ped" if mode == "clip" else "scaled",
        }


@pytest.mark.parametrize("mode", ["qp", "clip", "scale"])
def test_members_near_singularities_agree_with_the_solver_as_documented(models, mode):
    """The module docstring's tolerance: commands equal to max(1e-9, 1e-15 κ(H)) times
    max(1, |q̇|∞), with κ(H) = (σ_max² + λ²)/(σ_min² + λ²); a QP answer where
    κ(H) > 1e6 may differ along what H barely sees, but is the same optimum: objectives
    equal to 1e-8, both in the box."""
    model = models["ur5e"]
    task = qpik.FrameTask(SITE["ur5e"], gain=2.0, model=model)
    home = qpik.Configuration.from_keyframe(model, "home")
    T = home.get_transform_frame_to_world(SITE["ur5e"], "site").as_matrix()
    T[:3, 3] += [0.3, 0.2, -0.2]  # m: far enough that the speed limits bind
    task.set_target(T)
    rng = np.random.default_rng(6)
    lo, hi = model.jnt_range.T
    Q = rng.uniform(0.8 * lo, 0.8 * hi, size=(40, model.nq))
    Q[:, 4] = np.concatenate(  # wrist 2 at, next to and away from the wrist singularity
        [np.zeros(10), rng.normal(scale=1e-7, size=10), rng.normal(scale=1e-3, size=10),
         rng.normal(scale=0.5, size=10)]
    )  # fmt: skip
    ill = 0
    for lam in (1e-7, 1e-6, 1e-4, 1e-2):  # λ² ≤ 1e-10: the SVD path, as the closed form
        limits = [qpik.ConfigurationLimit(model), qpik.VelocityLimit(model)]
        batcher = BatchSolver(model, [task], limits, damping=lam, limit_mode=mode)
        batch = batcher.solve(Q, 0.002)
        solver = qpik.Solver([task], limits, damping=lam, curvature=0.0, limit_mode=mode)
        for i, q in enumerate(Q):
            qdot = solver.solve(qpik.Configuration(model, q), 0.002).qdot
            A, b = solver.problem.A, solver.problem.b  # the member's rows, as the batch's
            s = np.linalg.svd(A, compute_uv=False)
            kappa = (s[0] ** 2 + lam**2) / (s[-1] ** 2 + lam**2)
            x = batch.qdot[i]
            scale = max(1.0, np.abs(qdot).max())
            if np.abs(x - qdot).max() <= max(1e-9, 1e-15 * kappa) * scale:
                continue
            assert mode == "qp" and kappa > 1e6, (lam, i, x, qdot, kappa)
            ill += 1

            fx, fq = (_objective(A, b, lam, v) for v in (x, qdot))
            assert abs(fx - fq) <= 1e-8 * (1.0 + fq), (lam, i, fx, fq)
            assert np.all((batch.lower[i] <= x) & (x <= batch.upper[i]))
    if mode == "qp":  # the case the rule is for happened
        assert ill > 0


def _objective(A, b, lam, v):
    """The tick's cost ½‖A v − b‖² + ½ λ² ‖v‖² (the QP's objective)."""
    return 0.5 * np.sum((A @ v - b) ** 2) + 0.5 * lam**2 * v @ v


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


def _poses(model, site, n, seed):
    import mujoco

    rng = np.random.default_rng(seed)
    data, sid = mujoco.MjData(model), model.site(site).id
    T, Q0 = [], []
    for _ in range(n):
        data.qpos[:] = random_configuration(model, rng)
        mujoco.mj_kinematics(model, data)
        t = np.eye(4)
        t[:3, :3], t[:3, 3] = data.site_xmat[sid].reshape(3, 3), data.site_xpos[sid]
        T.append(t)
        Q0.append(random_configuration(model, rng))
    return np.array(T), np.array(Q0)


@pytest.mark.parametrize("scene", ["ur5e", "panda"])
def test_batch_ik_solves_every_reachable_pose_within_the_ranges(models, scene):
    """solve_ik_batch on 60 random reachable poses from random starts: every one solved,
    judged by MuJoCo's FK; inside the ranges; the same seed, the same answers; a member's
    answer does not depend on the other members."""
    import mujoco

    from qpik.ik import solve_ik_batch

    model, site = models[scene], SITE[scene]
    T, Q0 = _poses(model, site, 60, 4)
    r = solve_ik_batch(model, site, T, q0=Q0, seed=2)
    assert r.success.all() and r.q.shape == (60, model.nq)
    lo, hi = model.jnt_range.T
    assert np.all((lo <= r.q) & (r.q <= hi))
    data, sid = mujoco.MjData(model), model.site(site).id
    for i in range(60):
        data.qpos[:] = r.q[i]
        mujoco.mj_kinematics(model, data)
        err = np.linalg.norm(data.site_xpos[sid] - T[i, :3, 3])
        assert err <= 1e-4 and abs(err - r.position_error[i]) <= 1e-12
        R = mink.SO3.from_matrix(T[i, :3, :3] @ data.site_xmat[sid].reshape(3, 3).T)
        assert np.linalg.norm(R.log()) <= 1e-3
    again = solve_ik_batch(model, site, T, q0=Q0, seed=2)
    np.testing.assert_array_equal(again.q, r.q)
    alone = solve_ik_batch(model, site, T[:7], q0=Q0[:7], seed=2)  # fewer members
    np.testing.assert_array_equal(alone.q, r.q[:7])
    assert (r.iterations >= 1).all() and (r.restarts >= 0).all()


def test_batch_ik_position_targets_and_one_out_of_reach(models):
    from qpik.ik import solve_ik_batch

    model, site = models["ur5e"], SITE["ur5e"]
    T, _ = _poses(model, site, 5, 8)
    P = T[:, :3, 3].copy()
    P[2] = [3.0, 0.0, 0.5]  # out of reach
    r = solve_ik_batch(model, site, P, max_iterations=50, restarts=6)
    assert r.success.tolist() == [True, True, False, True, True]
    assert (r.orientation_error == 0.0).all()
    assert r.iterations[2] <= 7 * 50 and r.restarts[2] == 6
    assert 3.0 - 1.1 < r.position_error[2] < 3.0  # the closest found: the arm stretched


def test_a_task_without_a_target_is_named(models):
    model = models["ur5e"]
    for task in (qpik.FrameTask("attachment_site", model=model), qpik.PostureTask(model, 0.1)):
        with pytest.raises(qpik.TargetNotSetError, match="has no target"):
            BatchSolver(model, [task]).solve(np.zeros((2, 6)), 0.002)
    frame = qpik.FrameTask("attachment_site", model=model)  # per-member targets suffice
    targets = np.tile(np.eye(4), (2, 1, 1))
    targets[:, :3, 3] = [0.3, 0.2, 0.4]
    assert BatchSolver(model, [frame]).solve(np.zeros((2, 6)), 0.002, targets).qdot.shape == (2, 6)


def test_batch_ik_bad_input(models):
    from qpik.ik import solve_ik_batch

    model, site = models["ur5e"], SITE["ur5e"]
    for bad, match in [
        (np.zeros((3, 2)), "N x 4 x 4 poses or N x 3"),
        (np.full((2, 3), np.nan), "finite"),
        (np.tile(np.eye(4) * 2.0, (2, 1, 1)), r"targets\[0\]"),
    ]:
        with pytest.raises(qpik.InvalidValueError, match=match):
            solve_ik_batch(model, site, bad)
    with pytest.raises(qpik.InvalidValueError, match="q0"):
        solve_ik_batch(model, site, np.zeros((2, 3)), q0=np.zeros((3, 6)))
    with pytest.raises(qpik.InvalidValueError, match="position_tolerance"):
        solve_ik_batch(model, site, np.zeros((2, 3)), position_tolerance=0.0)
    with pytest.raises(qpik.InvalidFrameError):
        solve_ik_batch(model, "nope", np.zeros((2, 3)))


def test_the_batched_active_set_gives_the_box_qp_answer_where_it_answers():
    """solve_box_batch on 400 random box problems: every member it solves equals DAQP's
    answer (to 1e-9) and meets the KKT conditions; it solves most of them."""
    from qpik.backends import make
    from qpik.batch.box_qp import solve_box_batch
    from qpik.optimality import kkt_residual
    from qpik.problem import Problem

    rng = np.random.default_rng(6)
    n, nv = 400, 7
    A = rng.normal(size=(n, 6, nv)) * rng.uniform(0.05, 1.0, size=(n, 1, nv))
    b = rng.normal(size=(n, 6)) * rng.uniform(0.1, 2.0, size=(n, 1))
    lam2 = rng.choice([1e-8, 1e-4, 0.05], size=n)
    H = np.matmul(A.transpose(0, 2, 1), A) + lam2[:, None, None] * np.eye(nv)
    g = np.einsum("nki,nk->ni", A, b)
    x = np.linalg.solve(H, g[:, :, None])[:, :, 0]
    lower, upper = -rng.uniform(0.05, 1.0, (n, nv)), rng.uniform(0.05, 1.0, (n, nv))
    y, solved = solve_box_batch(H, g, lower, upper, x)
    daqp = make("daqp")
    for i in np.flatnonzero(solved):
        P = Problem(6, nv)
        P.A[:], P.b[:], P.diag[:], P.lower[:], P.upper[:] = A[i], b[i], lam2[i], lower[i], upper[i]
        daqp.reset()
        np.testing.assert_allclose(y[i], daqp.solve(P, x[i]).x, atol=1e-9)
        assert kkt_residual(P, y[i]) <= 1e-10
    assert solved.mean() > 0.6


def test_quaternions_are_mujocos_up_to_the_sign_and_the_rotation_error_minks():
    import mujoco

    from qpik.batch.rows import quaternions, rotation_error

    rng = np.random.default_rng(17)
    Rs = []
    for _ in range(500):
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, qpik.sampling.random_quaternion(rng))
        Rs.append(R)
    for axis in np.eye(3):  # each branch of Shepperd's method, near π and near 0
        for angle in (np.pi, np.pi - 1e-9, 1e-12, 0.0):
            R = np.zeros(9)
            mujoco.mju_quat2Mat(R, np.r_[np.cos(angle / 2), np.sin(angle / 2) * axis])
            Rs.append(R)
    Rs = np.array(Rs)
    q = quaternions(Rs)
    ref = np.empty((len(Rs), 4))
    for qi, R in zip(ref, Rs):
        mujoco.mju_mat2Quat(qi, R)
    sign = np.sign(np.sum(q * ref, axis=1))
    np.testing.assert_allclose(q, sign[:, None] * ref, atol=1e-15)
    small = np.abs(ref[:, 0]) > 0.75  # rotations under ~80°: w the largest, the one branch
    np.testing.assert_allclose(np.abs(quaternions(Rs[small])), np.abs(ref[small]), atol=1e-15)
    # log(R_d Rᵀ) against mink's SO3.log, per member and with one shared target.
    M = Rs.reshape(-1, 3, 3)
    R_d = M[rng.permutation(len(M))]
    expected = [
        (mink.SO3.from_matrix(a) @ mink.SO3.from_matrix(b).inverse()).log() for a, b in zip(R_d, M)
    ]
    np.testing.assert_allclose(rotation_error(R_d, M), expected, atol=1e-9)
    shared = [(mink.SO3.from_matrix(M[0]) @ mink.SO3.from_matrix(b).inverse()).log() for b in M]
    np.testing.assert_allclose(rotation_error(M[0], M), shared, atol=1e-9)

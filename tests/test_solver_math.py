"""The special cases of the one problem, to ~1e-8, at random configurations."""

import mink
import numpy as np
import pytest
from conftest import SCENES, SITE, pose_matrix, random_pose, random_q, random_rotation

import qpik
from qpik import _so3


def setup(name, models, rng, gain=1.5):
    model = models[name]
    cfg = qpik.Configuration(model, random_q(model, rng))
    site = SITE[name]
    task = qpik.FrameTask(site, orientation_cost=0.0, gain=gain, model=model)
    p = cfg.get_transform_frame_to_world(site, "site").translation()
    target = p + rng.normal(scale=0.2, size=3)
    if name == "two_link":
        target[2] = 0.0
    task.set_target(pose_matrix(target))
    jacp = np.zeros((3, model.nv))
    import mujoco

    mujoco.mj_jacSite(model, cfg.data, jacp, None, model.site(site).id)
    v_star = gain * (target - p)
    if name == "two_link":  # planar: the z row is identically zero
        jacp, v_star = jacp[:2], v_star[:2]
    return cfg, task, jacp, v_star


@pytest.mark.parametrize("name", SCENES)
def test_undamped_is_min_norm_pseudoinverse(name, models):
    rng = np.random.default_rng(10)
    for _ in range(25):
        cfg, task, J, v = setup(name, models, rng)
        sol = qpik.Solver([task], damping=0.0).solve(cfg, 0.01)
        np.testing.assert_allclose(sol.qdot, np.linalg.pinv(J) @ v, atol=1e-8, rtol=0)
        if name == "two_link":  # square, nonsingular away from q2 = 0, π
            np.testing.assert_allclose(sol.qdot, np.linalg.solve(J, v), atol=1e-8)


@pytest.mark.parametrize("name", SCENES)
@pytest.mark.parametrize("lam", [1e-3, 0.05, 0.5])
def test_damped_is_dls(name, lam, models):
    rng = np.random.default_rng(11)
    for _ in range(15):
        cfg, task, J, v = setup(name, models, rng)
        sol = qpik.Solver([task], damping=lam).solve(cfg, 0.01)
        dls = J.T @ np.linalg.solve(J @ J.T + lam**2 * np.eye(len(J)), v)
        np.testing.assert_allclose(sol.qdot, dls, atol=1e-8, rtol=0)
        # Per singular direction the gain is σ/(σ²+λ²).
        U, s, Vt = np.linalg.svd(J, full_matrices=False)
        np.testing.assert_allclose(Vt @ sol.qdot, s / (s**2 + lam**2) * (U.T @ v), atol=1e-8)
        # Same through an explicit DampingTask.
        sol2 = qpik.Solver([task, qpik.DampingTask(cfg.model, lam)], damping=0.0).solve(cfg, 0.01)
        np.testing.assert_allclose(sol2.qdot, dls, atol=1e-8)


def test_damping_task_vector_matches_weighted_formula(models):
    rng = np.random.default_rng(12)
    cfg, task, J, v = setup("panda", models, rng)
    d = rng.uniform(0.01, 0.3, 7)
    sol = qpik.Solver([task, qpik.DampingTask(cfg.model, d)], damping=0.0).solve(cfg, 0.01)
    ref = np.linalg.solve(J.T @ J + np.diag(d**2), J.T @ v)
    np.testing.assert_allclose(sol.qdot, ref, atol=1e-8)


EXACT = ["daqp", "quadprog", "qpsolvers:daqp"]
APPROX = ["osqp", "proxqp", "clarabel", "qpsolvers:osqp", "qpsolvers:proxqp"]


@pytest.mark.parametrize("backend", EXACT + APPROX)
@pytest.mark.parametrize("name", SCENES)
def test_backends_match_closed_form_without_active_limit(backend, name, models):
    rng = np.random.default_rng(13)
    # Approximate solvers agree to their tolerance; qpsolvers' generic path is given
    # tight settings (its defaults are looser).
    tol = 1e-8 if backend in EXACT else 1e-5
    settings = {
        "qpsolvers:osqp": {"eps_abs": 1e-9, "eps_rel": 1e-9},
        "qpsolvers:proxqp": {"eps_abs": 1e-10},
    }.get(backend, {})
    model = models[name]
    for _ in range(8):
        cfg, task, _J, _v = setup(name, models, rng)
        limits = [qpik.VelocityLimit(model, 1e3), qpik.ConfigurationLimit(model, margin=0.0)]
        ref = qpik.Solver([task], damping=0.05, backend="closed_form", limit_mode="clip").solve(
            cfg, 0.01
        )
        sol = qpik.Solver(
            [task], limits, damping=0.05, backend=backend, backend_settings=settings, always_qp=True
        ).solve(cfg, 0.01)
        assert sol.backend == backend and not sol.active_bounds.any()
        np.testing.assert_allclose(sol.qdot, ref.qdot, atol=tol, rtol=0)


def finite_difference_jacobian(task, cfg, h=1e-6):
    q0 = cfg.q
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


@pytest.mark.parametrize("name", SCENES)
def test_task_jacobians_match_finite_differences(name, models):
    model, rng = models[name], np.random.default_rng(14)
    for _ in range(10):
        cfg = qpik.Configuration(model, random_q(model, rng))
        frame = qpik.FrameTask(SITE[name], position_cost=[1, 2, 3], orientation_cost=0.5)
        R = random_rotation(rng).as_matrix()  # large orientation errors too
        frame.set_target(pose_matrix(rng.normal(size=3), R))
        posture = qpik.PostureTask(model, cost=0.3)
        posture.set_target(random_q(model, rng))
        mtask = mink.FrameTask(SITE[name], "site", position_cost=1.0, orientation_cost=1.0)
        mtask.set_target(random_pose(rng))
        adapted = qpik.MinkTask(mtask)
        for task in (frame, posture, adapted):
            J = task.compute_jacobian(cfg)
            J_fd = finite_difference_jacobian(task, cfg)
            np.testing.assert_allclose(J, J_fd, atol=2e-6, err_msg=repr(task))


def test_so3_inverse_jacobians_match_mink():
    rng = np.random.default_rng(15)
    for _ in range(50):
        phi = rng.normal(size=3) * rng.uniform(0, 1)
        phi *= rng.uniform(0, 3.0) / max(np.linalg.norm(phi), 1e-12)
        Jr_inv, Jl_inv = _so3.jacobians_inv(phi)
        np.testing.assert_allclose(Jl_inv, mink.SO3.ljacinv(phi), atol=1e-10)
        np.testing.assert_allclose(Jr_inv, mink.SO3.ljacinv(-phi), atol=1e-10)
    Jr, _Jl = _so3.jacobians_inv(np.array([1e-9, 0, 0]))
    np.testing.assert_allclose(Jr, np.eye(3), atol=1e-8)


def test_orientation_error_is_world_log():
    model = qpik.scenes.load("ur5e")
    rng = np.random.default_rng(16)
    cfg = qpik.Configuration(model, random_q(model, rng))
    task = qpik.FrameTask("attachment_site")
    R_d = random_rotation(rng)
    task.set_target(mink.SE3.from_rotation_and_translation(R_d, np.zeros(3)))
    T = cfg.get_transform_frame_to_world("attachment_site", "site")
    e = task.compute_error(cfg)
    np.testing.assert_allclose(e[:3], -T.translation(), atol=1e-12)
    np.testing.assert_allclose(e[3:], (R_d @ T.rotation().inverse()).log(), atol=1e-9)


def test_mink_task_reproduces_mink_solve_ik():
    model = qpik.scenes.load("panda")
    rng = np.random.default_rng(17)
    dt, lam2 = 0.01, 1e-3
    for _ in range(10):
        cfg = qpik.Configuration(model, random_q(model, rng))
        mt = mink.FrameTask("tcp", "site", position_cost=1.0, orientation_cost=0.5)
        mt.set_target(random_pose(rng, 0.5))
        mp = mink.PostureTask(model, cost=0.1)
        mp.set_target(random_q(model, rng))
        ref = mink.solve_ik(cfg, [mt, mp], dt, "daqp", damping=lam2, limits=[])
        tasks = [qpik.MinkTask(mt, gain=mt.gain / dt), qpik.MinkTask(mp, gain=mp.gain / dt)]
        sol = qpik.Solver(tasks, damping=np.sqrt(lam2))
        np.testing.assert_allclose(sol.solve(cfg, dt).qdot, ref, atol=1e-8)


def test_posture_task_keeps_redundant_arm_well_posed():
    model = qpik.scenes.load("panda")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    frame = qpik.FrameTask("tcp")
    frame.set_target_from_configuration(cfg)
    posture = qpik.PostureTask(model, cost=1e-2)
    posture.set_target(model.key_qpos[0])
    sol = qpik.Solver([frame, posture], damping=0.0).solve(cfg, 0.01)
    assert sol.sigma_min > 0 and np.all(np.abs(sol.qdot) < 1e-12)
    # The null-space pull: a posture offset moves the joints, not the tool.
    posture.set_target(model.key_qpos[0] + 0.1)
    sol = qpik.Solver([frame, posture], damping=0.0).solve(cfg, 0.01)
    assert np.abs(sol.qdot).max() > 1e-4
    J = frame.compute_jacobian(cfg)
    # The tool moves far less than under the posture pull alone (qdot = K·0.1 each).
    assert np.linalg.norm(J @ sol.qdot) < 1e-3 * np.linalg.norm(J @ np.full(7, 0.1))


def test_adaptive_schedules():
    s = np.array([0.5, 0.2, 0.01])
    w = float(np.prod(s))
    md = qpik.ManipulabilityDamping(0.1, w0=2 * w)
    assert md(s) == pytest.approx(0.1 * np.sqrt(1 - 0.25))
    assert qpik.ManipulabilityDamping(0.1, w0=w / 2)(s) == 0.0
    sd = qpik.SingularValueDamping(0.1, epsilon=0.02)
    assert sd(s) == pytest.approx(0.1 * np.sqrt(1 - 0.25))
    assert qpik.SingularValueDamping(0.1, epsilon=0.01)(s) == 0.0
    # Inside a solve the schedule sees the task Jacobian's singular values.
    model = qpik.scenes.load("two_link")
    cfg = qpik.Configuration(model, [0.3, 0.02])  # nearly stretched
    task = qpik.FrameTask("tip", orientation_cost=0.0)
    task.set_target(pose_matrix([2.0, 0.0, 0.0]))
    sol = qpik.Solver([task], damping=qpik.SingularValueDamping(0.1, 0.5)).solve(cfg, 0.01)
    expected = 0.1 * np.sqrt(1 - (sol.sigma_min / 0.5) ** 2)
    assert sol.damping == pytest.approx(expected)
    assert sol.manipulability == pytest.approx(np.prod(sol.singular_values))

"""Tasks: errors, Jacobians and feedforward against mink and finite differences; each
fast path against the reference ``Task.fill``; costs, gains, names; bad input."""

import mink
import mujoco
import numpy as np
import pytest

import qpik
from qpik import so3
from qpik.tasks.base import Task

from helpers import (
    SCENES,
    SITE,
    finite_difference_jacobian,
    pose_matrix,
    random_pose,
    random_q,
    random_rotation,
)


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
        Jr_inv, Jl_inv = so3.jacobians_inv(phi)
        np.testing.assert_allclose(Jl_inv, mink.SO3.ljacinv(phi), atol=1e-10)
        np.testing.assert_allclose(Jr_inv, mink.SO3.ljacinv(-phi), atol=1e-10)
        entries = so3.right_jacobian_inv_entries(*phi)
        np.testing.assert_array_equal(np.reshape(entries, (3, 3)), Jr_inv)
    Jr, _Jl = so3.jacobians_inv(np.array([1e-9, 0, 0]))
    np.testing.assert_allclose(Jr, np.eye(3), atol=1e-8)


def test_rotation_error_in_floats_is_mink_log():
    """The per-tick quaternion formula equals mink's log(R_d Rᵀ), up to angles near π."""
    rng = np.random.default_rng(18)
    quat, quat_d = np.empty(4), np.empty(4)
    angles = [*rng.uniform(0, 3.1, 40), 1e-14, 1e-7, np.pi - 1e-6]
    for angle in angles:
        R = random_rotation(rng)
        axis = rng.normal(size=3)
        delta = mink.SO3.exp(angle * axis / np.linalg.norm(axis))
        R_d = delta @ R
        mujoco.mju_mat2Quat(quat, R.as_matrix().reshape(-1))
        mujoco.mju_mat2Quat(quat_d, R_d.as_matrix().reshape(-1))
        e = so3.rotation_error_xyz(quat_d.tolist(), quat.tolist())
        np.testing.assert_allclose(e, (R_d @ R.inverse()).log(), atol=2e-8)
        assert np.linalg.norm(e) == pytest.approx(angle, abs=2e-8)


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


# -- fast paths against the reference Task.fill ----------------------------------------

FRAME_VARIANTS = [
    {"position_cost": 1.0, "orientation_cost": 1.0},  # rows written straight into A
    {"position_cost": 1.0, "orientation_cost": 0.0},  # position only, straight into A
    {"position_cost": [1.0, 2.0, 3.0], "orientation_cost": 0.5},  # weighted
    {"position_cost": [1.0, 0.0, 1.0], "orientation_cost": [0.0, 2.0, 0.0]},  # gaps
    {"position_cost": 0.0, "orientation_cost": 1.0},  # orientation only
]


def reference_fill(task, cfg, dt):
    A, b = np.empty((task.dim, cfg.model.nv)), np.empty(task.dim)
    Task.fill(task, cfg, dt, A, b)
    return A, b


def fast_fill(task, cfg, dt):
    A, b = np.full((task.dim, cfg.model.nv), np.nan), np.full(task.dim, np.nan)
    task.prepare(cfg)  # as build_problem does before any fill
    task.fill(cfg, dt, A, b)
    return A, b


@pytest.mark.parametrize("variant", FRAME_VARIANTS)
@pytest.mark.parametrize("name", SCENES)
def test_frame_task_fast_fill_equals_reference(name, variant, models):
    model, rng = models[name], np.random.default_rng(30)
    task = qpik.FrameTask(SITE[name], gain=3.0, **variant)
    for k in range(6):
        cfg = qpik.Configuration(model, random_q(model, rng))
        T = pose_matrix(rng.normal(size=3), random_rotation(rng).as_matrix())
        velocity = None if k % 2 else rng.normal(size=6)  # feedforward, ω included
        task.set_target(T, velocity)
        A_fast, b_fast = fast_fill(task, cfg, 0.01)
        A_ref, b_ref = reference_fill(task, cfg, 0.01)
        np.testing.assert_allclose(A_fast, A_ref, atol=1e-12)
        np.testing.assert_allclose(b_fast, b_ref, atol=1e-10)
        # The reference is W·J and W·(K e + ẋ_d) by definition.
        w = task.weights
        np.testing.assert_allclose(A_ref, w[:, None] * task.compute_jacobian(cfg), atol=1e-14)
        v = task.gain * task.compute_error(cfg) + task.compute_feedforward(cfg)
        np.testing.assert_allclose(b_ref, w * v, atol=1e-14)


@pytest.mark.parametrize("cost", [0.3, [0.1, 0.0, 0.2, 0.3, 0.0, 0.5]])
def test_posture_task_fast_fill_equals_reference(cost, models):
    model, rng = models["ur5e"], np.random.default_rng(31)
    task = qpik.PostureTask(model, cost, gain=2.0)
    A = np.full((task.dim, model.nv), np.nan)
    b = np.full(task.dim, np.nan)
    for gain in (2.0, 5.0):  # a gain change reaches the cached K·w
        task.gain = gain
        cfg = qpik.Configuration(model, random_q(model, rng))
        task.set_target(random_q(model, rng))
        task.prepare(cfg)
        task.fill(cfg, 0.01, A, b)  # same buffers twice: rows W·I written once
        A_ref, b_ref = reference_fill(task, cfg, 0.01)
        np.testing.assert_allclose(A, A_ref, atol=1e-15)
        np.testing.assert_allclose(b, b_ref, atol=1e-14)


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
        # K = α/dt turns mink's displacement form into qpik's velocity form.
        tasks = [qpik.MinkTask(mt, gain=mt.gain / dt), qpik.MinkTask(mp, gain=mp.gain / dt)]
        sol = qpik.Solver(tasks, damping=np.sqrt(lam2))
        np.testing.assert_allclose(sol.solve(cfg, dt).qdot, ref, atol=1e-8)


def test_every_task_gain_defaults_to_one_per_second(models):
    model = models["ur5e"]
    mt = mink.FrameTask("attachment_site", "site", position_cost=1.0, orientation_cost=1.0)
    tasks = [qpik.FrameTask("attachment_site"), qpik.PostureTask(model, 1.0), qpik.MinkTask(mt)]
    assert [t.gain for t in tasks] == [1.0, 1.0, 1.0]


# -- costs, gains, names ------------------------------------------------------------------


def test_frame_costs_can_change_and_rows_follow(models):
    """mink-style cost setters; zero costs drop rows and the solver lays out again."""
    model = models["ur5e"]
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask("attachment_site", position_cost=1.0, orientation_cost=0.0, gain=2.0)
    T = cfg.get_transform_frame_to_world("attachment_site", "site").as_matrix()
    T[:3, 3] += [0.05, 0.0, 0.0]
    task.set_target(pose_matrix(T[:3, 3]))  # a rotated target: orientation error too
    solver = qpik.Solver([task], damping=1e-3, curvature=0.0)  # each tick as a fresh one
    assert solver.solve(cfg, 0.01).task_jacobian.shape == (3, 6)
    task.set_orientation_cost(0.5)
    assert task.dim == 6 and solver.solve(cfg, 0.01).task_jacobian.shape == (6, 6)
    task.set_position_cost([2.0, 2.0, 2.0])  # same rows, other weights
    sol = solver.solve(cfg, 0.01)
    np.testing.assert_allclose(sol.task_jacobian[:3], 2.0 * task.compute_jacobian(cfg)[:3])
    fresh = qpik.FrameTask("attachment_site", position_cost=2.0, orientation_cost=0.5, gain=2.0)
    fresh.set_target(task.target)
    expected = qpik.Solver([fresh], damping=1e-3, curvature=0.0).solve(cfg, 0.01).qdot
    np.testing.assert_allclose(sol.qdot, expected, atol=1e-12)
    with pytest.raises(qpik.InvalidValueError):
        task.set_orientation_cost(-1.0)
    assert task.dim == 6 and task.orientation_cost.tolist() == [0.5] * 3
    with pytest.raises(ValueError):
        task.position_cost[0] = 5.0  # read-only: change costs through the setters


def test_gains_are_checked_and_used_at_the_next_solve():
    model = qpik.scenes.load("panda")
    task = qpik.FrameTask("tcp", gain=2.0)
    task.gain = 3.0
    assert task.gain == 3.0
    for bad in (-1.0, np.nan, "3"):
        with pytest.raises(qpik.InvalidValueError):
            task.gain = bad
    assert task.gain == 3.0
    posture = qpik.PostureTask(model, 0.1, gain=1.0)
    posture.set_target(model.key_qpos[0] + 0.1)
    cfg = qpik.Configuration.from_keyframe(model, "home")
    posture.gain = 2.0
    sol = qpik.Solver([posture], damping=0.0).solve(cfg, 0.01)
    np.testing.assert_allclose(sol.qdot, 0.2, atol=1e-9)


def test_frame_not_found_says_which_other_frame_type_has_the_name(models):
    model = models["panda"]
    body = model.body(model.nbody - 1).name
    hint = r"there is a body.* of that name: use frame_type='body'"
    with pytest.raises(qpik.InvalidFrameError, match=hint):
        qpik.FrameTask(body, "site", model=model)
    with pytest.raises(qpik.InvalidFrameError, match="valid choices") as err:
        qpik.FrameTask("no_such_frame", model=model)
    assert "of that name" not in str(err.value)


# -- bad input -------------------------------------------------------------------------


def test_bad_targets_raise_and_change_nothing(ur5e):
    model, _cfg, task = ur5e
    before = task.target.as_matrix()
    bad = pose_matrix([np.nan, 0, 0])
    for T, vel in [
        (bad, None),
        (np.eye(3), None),
        (pose_matrix([0, 0, 0], 2 * np.eye(3)), None),
        (np.eye(4), [0, 0, np.inf, 0, 0, 0]),
        (np.eye(4), [0, 0, 0]),
        (np.eye(4).astype(str), None),  # strings are not numbers
        (np.eye(4), ["0"] * 6),
        (np.eye(4).astype(bool), None),
        (np.eye(4), ([0, 0], [0, 0, 0])),  # a pair of 3-vectors
        (np.eye(4), ([0, 0, 0], [0, np.nan, 0])),
        (np.eye(4), np.zeros((3, 2))),
    ]:
        with pytest.raises(qpik.InvalidValueError):
            task.set_target(T, vel)
    np.testing.assert_array_equal(task.target.as_matrix(), before)
    posture = qpik.PostureTask(model, 1.0)
    with pytest.raises(qpik.InvalidValueError, match="shape"):
        posture.set_target(np.zeros(5))
    with pytest.raises(qpik.InvalidValueError, match="finite"):
        posture.set_target(np.full(6, np.nan))


def test_the_feedforward_is_the_pair_v_omega_or_one_6_vector(models):
    """``set_target(T, velocity=(v, ω))`` with v in m/s and ω in rad/s is the same
    target as the 6-vector ``[v, ω]`` (and as a 2×3 array); its rows carry it."""
    model = models["ur5e"]
    cfg = qpik.Configuration(model, random_q(model, np.random.default_rng(5)))
    T = pose_matrix([0.4, 0.1, 0.5])
    v, omega = np.array([0.1, -0.2, 0.05]), np.array([0.0, 0.3, -0.1])
    rows = []
    for velocity in ((v, omega), (list(v), list(omega)), np.stack([v, omega]), np.r_[v, omega]):
        task = qpik.FrameTask(SITE["ur5e"], gain=2.0, model=model)
        task.set_target(T, velocity=velocity)
        np.testing.assert_array_equal(task.target_velocity, np.r_[v, omega])
        rows.append(fast_fill(task, cfg, 0.01)[1])
    for b in rows[1:]:
        np.testing.assert_array_equal(b, rows[0])
    resting = qpik.FrameTask(SITE["ur5e"], gain=2.0, model=model)
    resting.set_target(T)
    assert not np.allclose(fast_fill(resting, cfg, 0.01)[1], rows[0])  # the feedforward counts
    with pytest.raises(qpik.InvalidValueError, match=r"pair \(v, ω\) of 3-vectors"):
        resting.set_target(T, velocity=np.zeros(5))


@pytest.mark.parametrize(
    "kwargs",
    [
        {"position_cost": -1.0},
        {"orientation_cost": [1, -1, 1]},
        {"gain": -2.0},
        {"gain": np.nan},
        {"position_cost": [1, 2]},
        {"position_cost": "1.0"},
    ],
)
def test_bad_costs_and_gains(kwargs):
    with pytest.raises(qpik.InvalidValueError):
        qpik.FrameTask("attachment_site", **kwargs)

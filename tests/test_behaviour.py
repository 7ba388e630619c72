"""Closed-loop behaviour: straight lines, feedforward, limits that hold, bad input."""

import mink
import numpy as np
import pytest
from conftest import SCENES, SITE, pose_matrix, random_rotation

import qpik


def test_ideal_closed_loop_follows_straight_line():
    """Tutorial: xdot = K(x_d − x) moves the two-link tip along the straight line."""
    model = qpik.scenes.load("two_link")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    x0 = cfg.data.site_xpos[0].copy()
    target = np.array([0.3, 1.2, 0.0])
    task = qpik.FrameTask("tip", orientation_cost=0.0, gain=2.0)
    task.set_target(pose_matrix(target))
    solver = qpik.Solver([task], damping=0.0)
    u = (target - x0) / np.linalg.norm(target - x0)
    dt, worst = 1e-3, 0.0
    for k in range(4000):
        r = cfg.data.site_xpos[0] - x0
        worst = max(worst, np.linalg.norm(r - (r @ u) * u))
        cfg.integrate_inplace(solver.solve(cfg, dt).qdot, dt)
        if k == 999:  # exponential approach: e(t) = e(0) exp(-K t)
            err1 = np.linalg.norm(target - cfg.data.site_xpos[0])
            assert err1 == pytest.approx(np.linalg.norm(target - x0) * np.exp(-2.0), rel=2e-3)
    assert worst < 1e-3 * np.linalg.norm(target - x0)  # Euler error only (O(dt))
    assert np.linalg.norm(target - cfg.data.site_xpos[0]) < 1e-3


def track_circle(feedforward: bool, gain=5.0) -> float:
    model = qpik.scenes.load("ur5e")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask("attachment_site", orientation_cost=0.0, gain=gain)
    solver = qpik.Solver([task], [qpik.VelocityLimit(model)], damping=1e-3)
    c = cfg.data.site_xpos[0].copy() - [0.1, 0, 0]
    r, w, dt = 0.1, 2.0, 0.002
    errors = []
    for k in range(3000):
        t = k * dt
        p = c + r * np.array([np.cos(w * t), np.sin(w * t), 0.0])
        v = r * w * np.array([-np.sin(w * t), np.cos(w * t), 0.0])
        task.set_target(pose_matrix(p), np.r_[v, 0, 0, 0] if feedforward else None)
        cfg.integrate_inplace(solver.solve(cfg, dt).qdot, dt)
        if t > 2.0:  # after the transient
            p_next = c + r * np.array([np.cos(w * (t + dt)), np.sin(w * (t + dt)), 0.0])
            errors.append(np.linalg.norm(p_next - cfg.data.site_xpos[0]))
    return float(np.mean(errors))


def test_feedforward_removes_tracking_lag():
    lag_fb = track_circle(False)
    lag_ff = track_circle(True)
    # Feedback alone lags by ≈ r·w/K = 4 cm; with the target velocity the residual
    # comes from the first-order integration only (measured: 0.075 mm, ~500× smaller).
    assert lag_fb == pytest.approx(0.1 * 2.0 / np.hypot(5.0, 2.0), rel=0.05)
    assert lag_ff < lag_fb / 100


def test_feedforward_orientation():
    """A target spinning at ω about world z is tracked with no lag given ω."""
    model = qpik.scenes.load("ur5e")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask("attachment_site", gain=5.0)
    solver = qpik.Solver([task], damping=1e-4)
    T0 = cfg.get_transform_frame_to_world("attachment_site", "site")
    w, dt = 0.5, 0.002
    lag = {}
    for ff in (False, True):
        cfg.update_from_keyframe("home")
        for k in range(1500):
            Rz = mink.SO3.from_z_radians(w * k * dt)
            T = mink.SE3.from_rotation_and_translation(Rz @ T0.rotation(), T0.translation())
            task.set_target(T, np.r_[0, 0, 0, 0, 0, w] if ff else None)
            cfg.integrate_inplace(solver.solve(cfg, dt).qdot, dt)
        Rz = mink.SO3.from_z_radians(w * 1500 * dt)
        R = cfg.get_transform_frame_to_world("attachment_site", "site").rotation()
        lag[ff] = np.linalg.norm((Rz @ T0.rotation() @ R.inverse()).log())
    assert lag[False] == pytest.approx(w / 5.0, rel=0.05)
    assert lag[True] < lag[False] / 50


@pytest.mark.parametrize("name", SCENES)
@pytest.mark.parametrize(
    ("mode", "backend"),
    [
        ("qp", "daqp"),
        ("qp", "osqp"),
        ("qp", "proxqp"),
        ("qp", "quadprog"),
        ("clip", "daqp"),
        ("scale", "daqp"),
    ],
)
def test_limits_hold_over_long_random_runs(name, mode, backend):
    model = qpik.scenes.load(name)
    rng = np.random.default_rng(20)
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask(
        SITE[name], orientation_cost=0.0 if name == "two_link" else 0.3, gain=20.0
    )
    vel = qpik.VelocityLimit(model)
    limits = [vel, qpik.ConfigurationLimit(model, gain=0.95)]
    solver = qpik.Solver([task], limits, damping=0.01, backend=backend, limit_mode=mode)
    dt, worst_q, worst_v = 0.01, 0.0, 0.0
    lo, hi = model.jnt_range.T
    for k in range(600):
        if k % 40 == 0:  # targets anywhere, reachable or not: limits get hit
            T = pose_matrix(rng.uniform(-1.2, 1.2, 3), random_rotation(rng).as_matrix())
            if name == "two_link":
                T = pose_matrix(np.r_[rng.uniform(-2.2, 2.2, 2), 0.0])
            task.set_target(T)
        sol = solver.solve(cfg, dt)
        assert np.all(np.isfinite(sol.qdot)) and sol.status in (
            "optimal",
            "inaccurate",
            "clipped",
            "scaled",
        )
        worst_v = max(worst_v, np.max(np.abs(sol.qdot) - vel.limits))
        cfg.integrate_inplace(sol.qdot, dt)
        worst_q = max(worst_q, np.max(lo - cfg.q), np.max(cfg.q - hi))
    assert worst_q <= 1e-9 and worst_v <= 1e-9


def test_configuration_limit_brings_joint_back_at_speed_limit():
    model = qpik.scenes.load("panda")
    q = model.key_qpos[0].copy()
    q[3] = 0.3  # joint4 range is [-3.0718, -0.0698]: 0.37 rad outside
    cfg = qpik.Configuration(model, q)
    posture = qpik.PostureTask(model, 1.0)
    posture.set_target(q)  # the task wants to stay outside
    vel = qpik.VelocityLimit(model)
    solver = qpik.Solver([posture], [qpik.ConfigurationLimit(model), vel])
    dt = 0.01
    sol = solver.solve(cfg, dt)
    assert sol.qdot[3] == pytest.approx(-vel.limits[3])  # back, at the speed limit
    for _ in range(100):
        sol = solver.solve(cfg, dt)
        assert abs(sol.qdot[3]) <= vel.limits[3] + 1e-12
        cfg.integrate_inplace(sol.qdot, dt)
    assert -3.0718 <= cfg.q[3] <= -0.0698


def test_acceleration_limit_bounds_the_change_of_command():
    model = qpik.scenes.load("ur5e")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask("attachment_site", orientation_cost=0.0, gain=10.0)
    task.set_target(pose_matrix([0.3, 0.3, 0.3]))
    acc = qpik.AccelerationLimit(
        model, {"shoulder_pan_joint": 5.0, "elbow_joint": 5.0, "wrist_1_joint": 5.0}
    )
    acc_all = qpik.AccelerationLimit(model, 8.0)
    solver = qpik.Solver([task], [qpik.VelocityLimit(model), acc, acc_all], damping=0.01)
    dt, prev = 0.01, np.zeros(6)
    a = np.minimum(np.where(np.isinf(acc.limits), np.inf, acc.limits), 8.0)
    for _ in range(200):
        sol = solver.solve(cfg, dt)
        assert np.all(np.abs(sol.qdot - prev) <= a * dt + 1e-9)
        prev = sol.qdot
        cfg.integrate_inplace(sol.qdot, dt)
    solver.reset()


def test_scale_keeps_direction_clip_does_not():
    model = qpik.scenes.load("ur5e")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask("attachment_site", orientation_cost=0.0, gain=50.0)
    task.set_target(pose_matrix([0.2, 0.5, 0.6]))
    free = qpik.Solver([task], damping=0.0, backend="closed_form").solve(cfg, 0.01).qdot
    lim = [qpik.VelocityLimit(model, 0.5)]
    scaled = qpik.Solver([task], lim, limit_mode="scale", damping=0.0).solve(cfg, 0.01)
    clipped = qpik.Solver([task], lim, limit_mode="clip", damping=0.0).solve(cfg, 0.01)
    assert scaled.status == "scaled" and clipped.status == "clipped"
    alpha = np.max(np.abs(scaled.qdot)) / np.max(np.abs(free))
    np.testing.assert_allclose(scaled.qdot, alpha * free, atol=1e-12)
    assert (
        np.linalg.norm(clipped.qdot / np.linalg.norm(clipped.qdot) - free / np.linalg.norm(free))
        > 1e-2
    )
    assert np.abs(scaled.qdot).max() == pytest.approx(0.5)


# -- bad input -------------------------------------------------------------------------


@pytest.fixture
def ur5e():
    model = qpik.scenes.load("ur5e")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask("attachment_site", model=model)
    task.set_target_from_configuration(cfg)
    return model, cfg, task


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
    ]:
        with pytest.raises(qpik.InvalidValueError):
            task.set_target(T, vel)
    np.testing.assert_array_equal(task.target.as_matrix(), before)
    posture = qpik.PostureTask(model, 1.0)
    with pytest.raises(qpik.InvalidValueError, match="shape"):
        posture.set_target(np.zeros(5))
    with pytest.raises(qpik.InvalidValueError, match="finite"):
        posture.set_target(np.full(6, np.nan))


@pytest.mark.parametrize(
    "kwargs",
    [
        {"position_cost": -1.0},
        {"orientation_cost": [1, -1, 1]},
        {"gain": -2.0},
        {"gain": np.nan},
        {"position_cost": [1, 2]},
    ],
)
def test_bad_costs_and_gains(kwargs):
    with pytest.raises(qpik.InvalidValueError):
        qpik.FrameTask("attachment_site", **kwargs)


def test_bad_names_list_valid_choices(ur5e):
    model, cfg, task = ur5e
    with pytest.raises(qpik.InvalidFrameError, match="attachment_site"):
        qpik.FrameTask("tool0", model=model)
    late = qpik.FrameTask("tool0")
    late.set_target(np.eye(4))
    with pytest.raises(qpik.InvalidFrameError):
        qpik.Solver([late]).solve(cfg, 0.01)
    with pytest.raises(qpik.UnknownNameError, match="site"):
        qpik.FrameTask("attachment_site", frame_type="camera")
    with pytest.raises(qpik.InvalidJointError, match="elbow_joint"):
        qpik.VelocityLimit(model, {"elbow": 1.0})
    with pytest.raises(qpik.UnknownBackendError, match="daqp"):
        qpik.Solver([task], backend="gurobi")
    with pytest.raises(qpik.UnknownNameError, match="clip"):
        qpik.Solver([task], limit_mode="saturate")
    with pytest.raises(qpik.UnknownNameError, match="home"):
        cfg.update_from_keyframe("ready")


def test_bad_dt_q_and_velocity(ur5e):
    model, cfg, task = ur5e
    solver = qpik.Solver([task], [qpik.VelocityLimit(model)])
    q0 = cfg.q
    for dt in (0.0, -0.01, np.nan, np.inf, "fast"):
        with pytest.raises(qpik.InvalidValueError, match="dt"):
            solver.solve(cfg, dt)
        with pytest.raises(qpik.InvalidValueError):
            cfg.integrate_inplace(np.zeros(6), dt)
    with pytest.raises(qpik.InvalidValueError):
        cfg.integrate_inplace(np.full(6, np.nan), 0.01)
    with pytest.raises(qpik.InvalidValueError, match="shape"):
        cfg.integrate_inplace(np.zeros(7), 0.01)
    with pytest.raises(qpik.InvalidValueError):
        cfg.update(np.full(6, np.inf))
    with pytest.raises(qpik.InvalidValueError):
        qpik.Configuration(model, np.zeros(3))
    np.testing.assert_array_equal(cfg.q, q0)
    cfg.data.qpos[0] = np.nan  # state corrupted behind qpik's back
    with pytest.raises(qpik.InvalidValueError, match="not finite"):
        solver.solve(cfg, 0.01)


def test_bad_limits_and_damping():
    model = qpik.scenes.load("ur5e")
    for bad in (-1.0, 0.0, [1, 2], np.nan):
        with pytest.raises(qpik.InvalidValueError):
            qpik.VelocityLimit(model, bad)
    with pytest.raises(qpik.InvalidValueError):
        qpik.ConfigurationLimit(model, gain=1.5)
    with pytest.raises(qpik.InvalidValueError):
        qpik.ConfigurationLimit(model, margin=-0.1)
    with pytest.raises(qpik.InvalidValueError):
        qpik.AccelerationLimit(model, -3.0)
    task = qpik.FrameTask("attachment_site")
    for bad in (-0.1, np.nan, "x"):
        with pytest.raises(qpik.InvalidValueError):
            qpik.Solver([task], damping=bad)
    with pytest.raises(qpik.InvalidValueError, match="clip"):
        qpik.Solver([task], [qpik.VelocityLimit(model)], backend="closed_form")


def test_target_not_set(ur5e):
    model, cfg, _ = ur5e
    with pytest.raises(qpik.TargetNotSetError):
        qpik.Solver([qpik.FrameTask("attachment_site")]).solve(cfg, 0.01)
    with pytest.raises(qpik.TargetNotSetError):
        qpik.Solver([qpik.PostureTask(model, 1.0)]).solve(cfg, 0.01)


def test_backend_failure_raises_or_falls_back(ur5e):
    model, cfg, task = ur5e
    task.set_target(pose_matrix([1.5, 0, 0]))  # far: the box binds, the QP is needed
    lim = [qpik.VelocityLimit(model, 0.1)]
    broken = {"max_iter": 1, "polishing": False}
    solver = qpik.Solver([task], lim, backend="osqp", backend_settings=broken)
    with pytest.raises(qpik.SolverError) as err:
        solver.solve(cfg, 0.01)
    assert "osqp" in str(err.value) and err.value.problem is not None
    safe = qpik.Solver([task], lim, backend="osqp", backend_settings=broken, fallback="clip")
    sol = safe.solve(cfg, 0.01)
    assert sol.status.startswith("fallback") and np.all(np.isfinite(sol.qdot))
    assert np.all(np.abs(sol.qdot) <= 0.1 + 1e-12)


def test_gains_are_checked_and_costs_fixed():
    model = qpik.scenes.load("panda")
    task = qpik.FrameTask("tcp", gain=2.0)
    task.gain = 3.0
    assert task.gain == 3.0
    with pytest.raises(qpik.InvalidValueError):
        task.gain = -1.0
    assert task.gain == 3.0
    with pytest.raises(ValueError):
        task.position_cost[0] = 5.0  # fixed: the rows were laid out from it
    posture = qpik.PostureTask(model, 0.1, gain=1.0)
    posture.set_target(model.key_qpos[0] + 0.1)
    cfg = qpik.Configuration.from_keyframe(model, "home")
    posture.gain = 2.0  # used at the next solve
    sol = qpik.Solver([posture], damping=0.0).solve(cfg, 0.01)
    np.testing.assert_allclose(sol.qdot, 0.2, atol=1e-9)


def test_edge_problems_without_rows():
    model = qpik.scenes.load("ur5e")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    for tasks in ([], [qpik.DampingTask(model, 0.1)]):
        for damping in (0.0, 0.1):
            sol = qpik.Solver(tasks, [qpik.VelocityLimit(model)], damping=damping).solve(cfg, 0.01)
            np.testing.assert_array_equal(sol.qdot, np.zeros(6))
            assert np.isnan(sol.sigma_min)


FLOATING = """
<mujoco>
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


def test_floating_base_and_unlimited_joints():
    """Free joint (nq ≠ nv), a limited and an unlimited hinge: limits index correctly."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(FLOATING)
    cfg = qpik.Configuration(model)
    task = qpik.FrameTask("tip", orientation_cost=0.0, gain=5.0, model=model)
    task.set_target(pose_matrix([0.6, 0.0, 0.4]))
    posture = qpik.PostureTask(model, 1e-3)
    posture.set_target(cfg.q)
    lim = qpik.ConfigurationLimit(model)
    np.testing.assert_array_equal(lim.dof_indices, [6])  # only j1
    solver = qpik.Solver([task, posture], [qpik.VelocityLimit(model), lim], damping=1e-2)
    for _ in range(500):
        sol = solver.solve(cfg, 0.01)
        assert np.all(np.abs(sol.qdot) <= qpik.scenes.velocity_limits(model) + 1e-12)
        cfg.integrate_inplace(sol.qdot, 0.01)
        assert -0.5 - 1e-9 <= cfg.q[7] <= 0.5 + 1e-9  # j1's qpos address is 7
    assert np.linalg.norm(task.compute_error(cfg)) < 1e-3
    np.testing.assert_allclose(np.linalg.norm(cfg.q[3:7]), 1.0, atol=1e-12)  # unit quat

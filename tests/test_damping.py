"""Damping schedules: the formulas, and which Jacobian they read (the tasks that can
become singular, not a posture task stacked under them)."""

import numpy as np
import pytest

import qpik

from helpers import EXAMPLES, pose_matrix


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


def panda_tool_and_posture():
    model = qpik.scenes.load("panda")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    tool = qpik.FrameTask("tcp", orientation_cost=0.5, gain=10.0, name="tool")
    tool.set_target_from_configuration(cfg)
    posture = qpik.PostureTask(model, 0.01, name="posture")
    posture.set_target_from_configuration(cfg)
    return model, cfg, tool, posture


def test_schedule_reads_the_frame_task_not_the_posture_rows():
    """examples/configs/panda_osqp.toml: the tool alone gives w = 0.011 > w0 = 0.01, so
    no damping; the stacked Jacobian (posture rows of 0.01 included) would give 1e-4."""
    _model, cfg, tool, posture = panda_tool_and_posture()
    schedule = qpik.ManipulabilityDamping(0.05, w0=0.01)
    sol = qpik.Solver([tool, posture], damping=schedule).solve(cfg, 0.002)
    J_tool = tool.compute_jacobian(cfg) * tool.weights[:, None]
    s_tool = np.linalg.svd(J_tool, compute_uv=False)
    np.testing.assert_allclose(sol.singular_values, s_tool, rtol=1e-12)
    assert sol.manipulability == pytest.approx(np.prod(s_tool)) and sol.manipulability > 0.01
    assert sol.damping == 0.0
    stacked = np.linalg.svd(sol.task_jacobian, compute_uv=False)
    assert np.prod(stacked) < 0.01  # what the old behaviour read: λ at λ_max every tick
    per_task = sol.task_singular_values()
    assert set(per_task) == {"tool", "posture"}
    np.testing.assert_allclose(per_task["tool"], s_tool, rtol=1e-12)
    np.testing.assert_allclose(per_task["posture"], 0.01, rtol=1e-12)
    # The config file says the same.
    ctrl = qpik.load_controller(EXAMPLES / "configs" / "panda_osqp.toml")
    # (The curvature term adds √(½ κ Δt ‖r‖) for the tool's unmet residual: ~1e-19.)
    assert max(ctrl.step().damping for _ in range(50)) <= 1e-9


def test_singular_tasks_are_selectable():
    _model, cfg, tool, posture = panda_tool_and_posture()
    schedule = qpik.SingularValueDamping(0.05, epsilon=0.02)
    watching_posture = qpik.Solver([tool, posture], damping=schedule, singular_tasks=[posture])
    sol = watching_posture.solve(cfg, 0.002)
    np.testing.assert_allclose(sol.singular_values, 0.01, rtol=1e-12)
    assert sol.damping == pytest.approx(0.05 * np.sqrt(1 - 0.25))
    default = qpik.Solver([tool, posture], damping=schedule).solve(cfg, 0.002)
    assert default.damping == 0.0 and default.sigma_min > 0.02
    with pytest.raises(qpik.InvalidValueError, match="singular_tasks"):
        qpik.Solver([tool], singular_tasks=[posture]).solve(cfg, 0.002)


def test_without_frame_tasks_every_row_task_is_watched():
    model, cfg, _tool, posture = panda_tool_and_posture()
    sol = qpik.Solver([posture, qpik.DampingTask(model, 0.5)], damping=0.0).solve(cfg, 0.01)
    np.testing.assert_allclose(sol.singular_values, 0.01, rtol=1e-12)  # D is not a row


def test_constant_damping_rejects_non_numbers():
    for bad in (True, "0.1", -0.1, np.nan):
        with pytest.raises(qpik.InvalidValueError):
            qpik.Solver([], damping=bad)

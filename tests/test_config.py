"""Controllers from TOML files and mappings."""

from pathlib import Path

import numpy as np
import pytest

import qpik

EXAMPLES = Path(__file__).parent.parent / "examples" / "configs"

MINIMAL = """
scene = "ur5e"
backend = "daqp"
damping = 0.01

[[tasks]]
type = "FrameTask"
frame_name = "attachment_site"
frame_type = "site"
position_cost = 1.0
orientation_cost = 1.0
"""


def test_minimal_file_works_as_it_stands(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(MINIMAL)
    solver = qpik.load_solver(path)
    assert solver.backend == "daqp"
    assert solver.damping.lam == 0.01
    ctrl = qpik.load_controller(path)
    q0 = ctrl.configuration.q
    np.testing.assert_allclose(q0, ctrl.model.key_qpos[0])  # starts at "home"
    sol = ctrl.step()  # target = current pose: nothing moves
    assert np.abs(sol.qdot).max() < 1e-12
    kinds = {type(lim).__name__ for lim in ctrl.solver.limits}
    assert kinds == {"ConfigurationLimit", "VelocityLimit"}  # safe default


@pytest.mark.parametrize("backend", ["osqp", "proxqp", "quadprog"])
def test_backend_switch_is_one_line(tmp_path, backend):
    path = tmp_path / "c.toml"
    path.write_text(MINIMAL.replace('backend = "daqp"', f'backend = "{backend}"'))
    assert qpik.load_solver(path).backend == backend


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.toml")), ids=lambda p: p.name)
def test_shipped_configs_build_and_track(path):
    ctrl = qpik.load_controller(path)
    tool = ctrl.tasks["tool"]
    T = tool.target.as_matrix()
    T[:3, 3] += [0.05, -0.05, 0.05]
    tool.set_target(T)
    for _ in range(1500):
        sol = ctrl.step()
    assert sol.status == "optimal"
    err = tool.compute_error(ctrl.configuration)
    assert np.linalg.norm(err[:3]) < 1e-3


def test_mapping_with_schedules_and_limits():
    ctrl = qpik.load_controller(
        {
            "scene": "panda",
            "damping": {"type": "sigma", "lambda_max": 0.05, "epsilon": 0.02},
            "limit_mode": "scale",
            "tasks": [
                {"type": "FrameTask", "frame_name": "tcp", "orientation_cost": [1, 1, 0]},
                {"type": "PostureTask", "cost": 0.01, "target": [0, 0, 0, -1.5, 0, 1.5, 0]},
                {"type": "DampingTask", "cost": 0.001},
            ],
            "limits": [
                {"type": "VelocityLimit", "limits": {"joint1": 1.0, "joint7": 2.0}},
                {"type": "AccelerationLimit", "limits": 10.0},
            ],
        }
    )
    assert isinstance(ctrl.solver.damping, qpik.SingularValueDamping)
    assert ctrl.solver.limit_mode == "scale"
    vel = ctrl.solver.limits[0]
    assert vel.limits[0] == 1.0 and vel.limits[6] == 2.0 and np.isinf(vel.limits[1])
    ctrl.step()


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"backnd": "daqp"}, "backnd"),
        ({"damping": "lots"}, "damping"),
        ({"dt": -1.0}, "dt"),
        ({"dt": True}, "dt"),
        ({"backend": "gurobi"}, "daqp"),
        ({"scene": "ur10"}, "ur5e"),
        ({"limit_mode": "saturate"}, "clip"),
        ({"tasks": [{"type": "FrameTask", "frame_name": "tool0"}]}, "attachment_site"),
        ({"tasks": [{"type": "FrameTask", "frame_nam": "x"}]}, "frame_nam"),
        ({"tasks": [{"type": "FrameTask", "frame_name": "attachment_site", "gain": "1"}]}, "gain"),
        ({"tasks": [{"type": "FrameTask", "frame_name": "attachment_site", "gain": -1}]}, "gain"),
        ({"tasks": [{"type": "Frame"}]}, "FrameTask"),
        ({"tasks": [{"type": "PostureTask"}]}, "cost"),
        ({"tasks": [{"type": "PostureTask", "cost": 1, "target": "ready"}]}, "home"),
        ({"limits": [{"type": "VelocityLimit", "limits": {"elbow": 1.0}}]}, "elbow_joint"),
        ({"limits": [{"type": "AccelerationLimit"}]}, "limits"),
        ({"limits": [{"type": "SpeedLimit"}]}, "VelocityLimit"),
        ({"damping": {"type": "adaptive"}}, "manipulability"),
        ({"damping": {"type": "sigma", "lambda_max": 0.1, "eps": 0.1}}, "eps"),
        ({"backend": "osqp", "backend_settings": {"not_a_setting": 1}}, "backend"),
    ],
)
def test_bad_config_names_the_key(change, match):
    base = {
        "scene": "ur5e",
        "tasks": [{"type": "FrameTask", "frame_name": "attachment_site"}],
    }
    base.update(change)
    with pytest.raises(qpik.ConfigError, match=match):
        qpik.load_controller(base)


def test_bad_files(tmp_path):
    with pytest.raises(qpik.ConfigError, match="not found"):
        qpik.load_controller(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("scene = ")
    with pytest.raises(qpik.ConfigError, match="TOML"):
        qpik.load_controller(bad)

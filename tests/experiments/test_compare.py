"""The tutorial's claims, reproduced by `qpik compare` on the UR5e and two-link arm."""

import json
import subprocess
import sys

import numpy as np
import pytest

import qpik
from qpik.configuration import Configuration
from qpik.experiments import compare, plots
from qpik.workspace import support_point


@pytest.fixture(scope="module", params=["ur5e", "two_link"])
def outside(request):
    sc = compare.Scenario(scene=request.param).prepare()
    return sc, compare.run(sc)


def test_default_target_is_margin_outside(outside):
    sc, _ = outside
    assert np.linalg.norm(sc.target - sc.support) == pytest.approx(0.05, abs=1e-12)
    assert sc.direction @ (sc.target - sc.support) == pytest.approx(0.05)


def test_two_link_support_point_is_full_reach():
    sc = compare.Scenario(scene="two_link").prepare()
    assert np.linalg.norm(sc.support) == pytest.approx(1.8, abs=1e-9)
    assert np.linalg.norm(sc.target) == pytest.approx(1.85, abs=1e-9)
    _q, p = support_point(sc.model, "tip", [0, 1, 0], sc.q_start)
    assert p[1] == pytest.approx(1.8, abs=1e-12)  # the support value is exact...
    np.testing.assert_allclose(p, [0, 1.8, 0], atol=1e-6)  # ...the flat top less so


def test_pinv_clip_saturates_and_deviates(outside):
    sc, res = outside
    m = compare.metrics(res["pinv-clip"], sc)
    assert m["first_saturation_s"] is not None and m["saturated_fraction"] > 0.3
    # Saturation starts where the arm gets close to the singularity.
    k = round(m["first_saturation_s"] / sc.dt)
    assert res["pinv-clip"].sigma_min[k] < 0.05
    assert m["max_line_deviation_m"] > 0.02
    assert m["final_joint_speed_rad_s"] > 1.0  # never settles


def test_dls_never_saturates_and_settles_at_workspace_distance(outside):
    sc, res = outside
    m = compare.metrics(res["dls-clip"], sc)
    assert m["first_saturation_s"] is None
    assert np.abs(res["dls-clip"].qdot).max() < 0.9 * sc.speed_limits.min()
    assert m["final_joint_speed_rad_s"] < 5e-3
    assert m["final_error_m"] == pytest.approx(sc.margin, abs=1e-4)


def test_pinv_scale_stays_on_the_line(outside):
    sc, res = outside
    m = compare.metrics(res["pinv-scale"], sc)
    assert m["saturated_fraction"] > 0.3  # it does hit the limit...
    assert m["max_line_deviation_m"] < 2e-3  # ...but keeps the direction
    assert (
        compare.metrics(res["pinv-clip"], sc)["max_line_deviation_m"]
        > 10 * m["max_line_deviation_m"]
    )


def test_qp_equals_dls_while_no_limit_is_active(outside):
    _sc, res = outside
    qp, dls = res["qp"], res["dls-clip"]
    assert not qp.at_limit.any() and not dls.at_limit.any()
    np.testing.assert_allclose(qp.qdot, dls.qdot, atol=1e-8, rtol=0)
    np.testing.assert_allclose(qp.q, dls.q, atol=1e-8, rtol=0)


def test_adaptive_damping_is_off_far_from_singularity(outside):
    sc, res = outside
    tr = res["dls-adaptive"]
    far = tr.manipulability >= sc.w0
    assert far[0] and np.all(tr.damping[far] == 0.0)
    np.testing.assert_allclose(tr.qdot[:5], res["pinv-clip"].qdot[:5], atol=1e-10)
    assert tr.damping.max() > 0.5 * sc.damping
    m = compare.metrics(tr, sc)
    assert m["final_error_m"] == pytest.approx(sc.margin, abs=1e-3)


@pytest.mark.parametrize("scene", ["ur5e", "two_link"])
def test_inside_workspace_everyone_converges(scene):
    sc = compare.Scenario(scene=scene).prepare()
    inside = compare.Scenario(
        scene=scene, duration=6.0, target=sc.x_start + 0.6 * (sc.support - sc.x_start)
    )
    res = compare.run(inside.prepare())
    for name, tr in res.items():
        m = compare.metrics(tr, inside)
        assert m["final_error_m"] < 1e-4 and m["first_saturation_s"] is None, name


@pytest.mark.slow
def test_cli_writes_data_metrics_and_plots(tmp_path):
    out = tmp_path / "cmp"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "qpik.cli",
            "compare",
            "--scene",
            "two_link",
            "--duration",
            "1.0",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "pinv-clip" in proc.stdout and "err. mm" in proc.stdout
    data = np.load(out / "dls-clip.npz")
    n = len(data["t"])
    assert data["q"].shape == (n, 2) and data["qdot"].shape == (n, 2)
    assert data["x"].shape == (n, 3) and data["sigma_min"].shape == (n,)
    assert data["manipulability"].shape == (n,)
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics["controllers"]) == set(compare.CONTROLLERS)
    keys = {
        "saturated_fraction",
        "first_saturation_s",
        "max_line_deviation_m",
        "final_error_m",
        "final_joint_speed_rad_s",
        "path_length_m",
        "max_joint_acceleration_rad_s2",
    }
    assert keys <= set(metrics["controllers"]["qp"])
    for png in ("path.png", "joint_speeds.png", "sigma_min.png", "comparison.png"):
        assert (out / png).stat().st_size > 10_000


def test_cli_bad_input_is_an_error_message(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "qpik.cli", "compare", "--scene", "ur10", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and "ur5e" in proc.stderr and "Traceback" not in proc.stderr


def test_redundant_panda_runs_the_same_comparison():
    sc = compare.Scenario(scene="panda", duration=2.0).prepare()
    res = compare.run(sc, ["pinv-clip", "dls-clip", "qp"])
    assert compare.metrics(res["pinv-clip"], sc)["first_saturation_s"] is not None
    dls = compare.metrics(res["dls-clip"], sc)
    assert dls["first_saturation_s"] is None
    assert dls["final_error_m"] == pytest.approx(sc.margin, abs=1e-3)
    np.testing.assert_allclose(res["qp"].qdot, res["dls-clip"].qdot, atol=1e-8)


def test_defaults_come_from_the_scene_facts():
    for scene in ("ur5e", "panda", "two_link"):
        sc = compare.Scenario(scene=scene, duration=0.01).prepare()
        facts = qpik.scenes.facts(scene)
        assert (sc.frame, sc.start) == (facts.tool_frame, facts.home_keyframe)
        np.testing.assert_array_equal(sc.speed_limits, facts.velocity_limits)


def test_controller_run_records_the_state_before_each_command():
    """run_controller (a qpik.Controller + Recorder) equals the plain solve-and-integrate
    loop: row k holds q and x before tick k, and the command of tick k."""
    sc = compare.Scenario(scene="two_link", duration=0.2).prepare()
    tr = compare.run_controller("pinv-clip", sc)
    solver, _ = compare.make_solver("pinv-clip", sc)
    cfg = Configuration(sc.model, sc.q_start)
    sid = sc.model.site(sc.frame).id
    for k in range(len(tr.t)):
        np.testing.assert_array_equal(tr.q[k], cfg.data.qpos)
        np.testing.assert_array_equal(tr.x[k], cfg.data.site_xpos[sid])
        sol = solver.solve(cfg, sc.dt)
        np.testing.assert_array_equal(tr.qdot[k], sol.qdot)
        assert tr.damping[k] == sol.damping and tr.sigma_min[k] == sol.sigma_min
        cfg.integrate_inplace(sol.qdot, sc.dt)
    np.testing.assert_array_equal(tr.x_final, cfg.data.site_xpos[sid])
    assert len(tr.t) == 100 and tr.t[-1] == pytest.approx(99 * sc.dt)


def test_plot_plane_is_orthonormal_and_contains_the_line(outside):
    sc, res = outside
    e1, e2 = plots.plane_axes(res, sc)
    np.testing.assert_allclose([e1 @ e1, e2 @ e2, e1 @ e2], [1.0, 1.0, 0.0], atol=1e-12)
    line = (sc.target - sc.x_start) / np.linalg.norm(sc.target - sc.x_start)
    np.testing.assert_allclose(e1, line, atol=1e-12)
    arc = plots.boundary_arc(sc, e1, e2, n=5, half_angle=0.3)
    assert arc.shape == (5, 3)
    # Point i is the support point in its direction d_i (within the plot plane's tilt
    # of the target direction): no other arc point reaches further along d_i.
    b1 = sc.direction - (sc.direction @ e2) * e2
    b1 /= np.linalg.norm(b1)
    d = np.array([np.cos(a) * b1 + np.sin(a) * e2 for a in np.linspace(-0.3, 0.3, 5)])
    reach = d @ arc.T  # reach[i, j] = d_i · p_j
    assert np.all(np.diag(reach)[:, None] >= reach - 1e-9)

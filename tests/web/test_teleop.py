"""The teleop page, server side (no browser): the gizmo drives the tool, the GUI's
handles rebuild the solver, bad values are refused while the controller keeps
running, a failing solve holds the arm still, and everything shuts down.

Every wait is bounded; no test asserts on time.
"""

from __future__ import annotations

import argparse
import socket
import threading
import time

import numpy as np
import pytest

viser = pytest.importorskip("viser", reason="the teleop page needs viser (pip install viser)")

import qpik  # noqa: E402
from qpik.experiments.compare import Scenario  # noqa: E402
from qpik.web import cli  # noqa: E402
from qpik.web.app import TeleopApp  # noqa: E402
from qpik.web.settings import file_description, scene_description  # noqa: E402

WAIT_S = 20.0  # bound of every wait on a thread (never reached when things work)


def wait_until(predicate, timeout: float = WAIT_S) -> bool:
    """Poll ``predicate`` until true or ``timeout`` s passed; returns its last value."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.01)
    return bool(predicate())


@pytest.fixture
def make_app():
    """``make_app(description)``: a TeleopApp on a free loopback port, threads not
    started; every app made is stopped at teardown."""
    apps = []

    def make(description, **kwargs):
        app = TeleopApp(description, host="127.0.0.1", port=0, **kwargs)
        apps.append(app)
        return app

    yield make
    for app in apps:
        app.stop(timeout=5.0)


@pytest.fixture
def ur5e_app(make_app):
    return make_app(scene_description("ur5e"))


def run_until_reached(app: TeleopApp, max_ticks: int, tol_m: float, tol_rad: float) -> int:
    """Tick until the tool's errors are within the tolerances; the ticks it took."""
    for k in range(1, max_ticks + 1):
        assert app.loop.tick() is not None, app.loop.fault
        snap = app.loop.snapshot()
        if snap.position_error < tol_m and not snap.orientation_error >= tol_rad:  # NaN: no rows
            return k
    return max_ticks + 1


OFFSETS = {"ur5e": (0.05, -0.08, 0.06), "panda": (-0.06, 0.08, -0.05), "two_link": (0.1, 0.1, 0.0)}


@pytest.mark.parametrize("scene", sorted(OFFSETS))
def test_gizmo_moved_through_viser_drives_the_tool_to_the_target(make_app, scene):
    app = make_app(scene_description(scene))
    T_home = app.loop.tool_pose()
    target = T_home[:3, 3] + np.array(OFFSETS[scene])
    wxyz = app.gizmo.wxyz.copy()
    if scene != "two_link":  # position only on the planar arm
        turn = np.array([np.cos(0.1), np.sin(0.1), 0.0, 0.0])  # 0.2 rad about world x
        wxyz = _quat_mul(turn, wxyz)
    app.gizmo.position = target  # viser's Python API, as a drag would set it
    app.gizmo.wxyz = wxyz
    app.refresh()  # the display frame hands the gizmo's pose to the controller
    np.testing.assert_allclose(app.loop.target_pose()[:3, 3], target)
    ticks = run_until_reached(app, max_ticks=1500, tol_m=1e-3, tol_rad=1e-3)  # 3 s at 500 Hz
    assert ticks <= 1500, app.loop.snapshot()
    np.testing.assert_allclose(app.loop.tool_pose()[:3, 3], target, atol=1e-3)
    app.refresh()  # the drawn robot follows: its body frames at the controller's q
    cfg = qpik.Configuration(app.loop.model, app.loop.snapshot().q)
    for body, (position, _) in app.drawing.body_poses().items():
        np.testing.assert_allclose(position, cfg.data.xpos[body], atol=1e-9)


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def test_gui_handles_change_the_solver(ur5e_app):
    app, inputs = ur5e_app, ur5e_app.panel.inputs
    inputs["limit_mode"].value = "clip"  # the closed form needs clip or scale
    for name in qpik.backends.available():
        inputs["backend"].value = name
        assert app.loop.solver.backend == name, app.panel.message.content
        assert app.loop.tick() is not None, app.loop.fault
    inputs["backend"].value = "daqp"
    for mode in qpik.LIMIT_MODES:
        inputs["limit_mode"].value = mode
        assert app.loop.solver.limit_mode == mode
    inputs["damping"].value = 0.123
    assert isinstance(app.loop.solver.damping, qpik.ConstantDamping)
    assert app.loop.solver.damping.lam == pytest.approx(0.123)
    inputs["threshold"].value = 0.02
    inputs["schedule"].value = "manipulability"
    schedule = app.loop.solver.damping
    assert isinstance(schedule, qpik.ManipulabilityDamping)
    assert (schedule.lambda_max, schedule.w0) == pytest.approx((0.123, 0.02))
    inputs["gain"].value = 4.0
    inputs["position_cost"].value = 2.0
    inputs["orientation_cost"].value = 0.0
    tool = app.loop.controller.tasks[app.loop.tool_name]
    assert tool.gain == 4.0
    np.testing.assert_array_equal(tool.position_cost, [2.0, 2.0, 2.0])
    np.testing.assert_array_equal(tool.orientation_cost, [0.0, 0.0, 0.0])
    assert app.panel.message.content == ""


def test_a_rebuilt_solver_keeps_the_arm_and_the_target(ur5e_app):
    app = ur5e_app
    T = app.loop.tool_pose()
    T[:3, 3] += [0.05, 0.0, 0.0]
    app.move_target(T)
    for _ in range(50):
        app.loop.tick()
    q = app.loop.snapshot().q
    app.panel.inputs["backend"].value = "osqp"
    np.testing.assert_array_equal(app.loop.snapshot().q, q)
    np.testing.assert_allclose(app.loop.target_pose(), T, atol=1e-12)


@pytest.mark.parametrize(
    ("name", "bad", "said"),
    [
        ("gain", -1.0, "gain"),
        ("position_cost", -0.5, "position_cost"),
        ("orientation_cost", float("nan"), "orientation_cost"),
        ("backend", "closed_form", "cannot enforce limits"),  # in "qp" mode
        ("backend", "no-such-solver", "valid choices"),
    ],
)
def test_a_bad_value_is_refused_while_the_controller_keeps_running(ur5e_app, name, bad, said):
    app = ur5e_app
    solver, good = app.loop.solver, getattr(app.loop.settings, name)
    app.loop.start()
    assert app.panel.change(name, bad) is False
    assert said in app.panel.message.content
    assert "rejected" in app.panel.message.content
    assert app.loop.solver is solver  # untouched
    assert app.panel.inputs[name].value == good  # the input shows the running value
    ticks = app.loop.ticks
    assert wait_until(lambda: app.loop.ticks >= ticks + 50), "the controller stopped ticking"
    assert app.loop.fault == ""


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), "abc", True])
def test_a_bad_threshold_is_refused_under_every_schedule(ur5e_app, bad):
    """A constant λ does not read the threshold, but a switch to an adaptive schedule
    would: it is checked like every other field, whatever the schedule."""
    app = ur5e_app
    assert isinstance(app.loop.solver.damping, qpik.ConstantDamping)
    good = app.loop.settings.threshold
    assert app.panel.change("threshold", bad) is False
    assert "damping.threshold" in app.panel.message.content
    assert app.loop.settings.threshold == good
    app.panel.inputs["schedule"].value = "manipulability"  # the running threshold: fine
    assert isinstance(app.loop.solver.damping, qpik.ManipulabilityDamping)


def test_a_bug_in_the_controller_thread_shows_on_the_page_and_is_logged(
    ur5e_app, monkeypatch, caplog
):
    app = ur5e_app

    def broken():
        raise ZeroDivisionError("a bug (injected by the test)")

    monkeypatch.setattr(app.loop._controller, "step", broken)
    with caplog.at_level("ERROR", logger="qpik.web.loop"):
        app.loop.start()
        assert wait_until(lambda: app.loop.fault.startswith("internal error"))
        assert wait_until(lambda: any("injected" in r.getMessage() for r in caplog.records))
        time.sleep(0.1)  # ~50 more failing ticks at 500 Hz
        assert app.loop.running  # the thread lives on
    assert "injected by the test" in app.loop.fault
    logged = [r for r in caplog.records if "injected by the test" in r.getMessage()]
    assert len(logged) == 1  # once, not at the control rate
    app.refresh(text=True)
    assert "injected by the test" in app.panel.readouts.content


def test_a_failing_solve_holds_the_arm_still_and_shows_on_the_page(ur5e_app, monkeypatch):
    app = ur5e_app
    T = app.loop.tool_pose()
    T[:3, 3] += [0.05, 0.0, 0.0]
    app.move_target(T)
    app.loop.tick()
    q = app.loop.snapshot().q

    def fail(configuration, dt):
        raise qpik.SolverError("daqp failed (injected by the test)")

    monkeypatch.setattr(app.loop.solver, "solve", fail)
    for _ in range(5):
        assert app.loop.tick() is None
    np.testing.assert_array_equal(app.loop.snapshot().q, q)  # held still
    app.refresh(text=True)
    assert "holding still" in app.panel.readouts.content
    assert "injected by the test" in app.panel.readouts.content
    monkeypatch.undo()
    assert app.loop.tick() is not None
    assert app.loop.fault == ""
    assert np.any(app.loop.snapshot().q != q)


def test_out_of_reach_is_the_comparisons_target_and_reset_goes_home(ur5e_app):
    app = ur5e_app
    app.panel.reach_button.value = True  # a click through viser's Python API
    expected = Scenario(scene="ur5e").prepare().target
    np.testing.assert_allclose(app.loop.target_pose()[:3, 3], expected, atol=1e-12)
    np.testing.assert_allclose(app.gizmo.position, expected, atol=1e-12)
    for _ in range(200):
        app.loop.tick()
    app.panel.reset_button.value = True
    np.testing.assert_array_equal(app.loop.snapshot().q, app.loop.home)
    home = app.loop.tool_pose(app.loop.home)
    np.testing.assert_allclose(app.gizmo.position, home[:3, 3], atol=1e-12)
    assert app.loop.snapshot().position_error < 1e-12


def test_readouts_report_limits_and_the_singularity(make_app):
    description = scene_description("ur5e")
    description["tasks"][0]["orientation_cost"] = 0.0  # the comparison's position task
    app = make_app(description)
    app.go_out_of_reach()
    for _ in range(1500):
        app.loop.tick()
    app.refresh(text=True)
    text = app.panel.readouts.content
    assert "σ_min" in text and "tick" in text and "µs" in text
    snap = app.loop.snapshot()
    assert snap.solution.sigma_min < 1e-2  # stretched out: near the singularity
    assert snap.position_error == pytest.approx(0.05, abs=5e-3)  # 5 cm out of reach
    t, error_mm, ratio = app.history.arrays()
    assert len(t) == len(error_mm) == len(ratio) >= 1


def test_a_controller_file_is_served_with_its_settings(make_app, tmp_path):
    path = tmp_path / "arm.toml"
    path.write_text(
        'scene = "panda"\nbackend = "osqp"\nlimit_mode = "scale"\n'
        '[damping]\ntype = "manipulability"\nlambda_max = 0.08\nw0 = 0.003\n'
        '[[tasks]]\ntype = "FrameTask"\nname = "hand"\nframe_name = "tcp"\ngain = 5.0\n'
        '[[tasks]]\ntype = "PostureTask"\ncost = 0.01\n'
    )
    description, model = file_description(path)
    app = make_app(description, model=model)
    s = app.loop.settings
    assert (s.backend, s.limit_mode, s.schedule, s.damping, s.threshold, s.gain) == (
        "osqp",
        "scale",
        "manipulability",
        0.08,
        0.003,
        5.0,
    )
    assert app.loop.tool_name == "hand"
    assert app.panel.inputs["backend"].value == "osqp"
    assert app.loop.tick() is not None
    with pytest.raises(qpik.ConfigError, match="tasks"):
        make_app({"scene": "ur5e", "tasks": [{"type": "PostureTask", "cost": 1.0}]})


def test_start_and_stop_shut_everything_down(ur5e_app):
    app = ur5e_app
    port = app.server.get_port()
    before = {t.name for t in threading.enumerate()}
    app.start()
    assert wait_until(lambda: app.loop.ticks > 20 and len(app.history) > 2)
    app.stop(timeout=5.0)
    assert not app.loop.running
    names = {t.name for t in threading.enumerate()} - before
    assert not {"qpik-controller", "qpik-display"} & names
    with socket.socket() as s:  # the port is free again
        s.settimeout(2.0)
        assert s.connect_ex(("127.0.0.1", port)) != 0


def test_cli_options():
    parser = argparse.ArgumentParser()
    cli.add_arguments(parser)
    args = parser.parse_args([])
    assert (args.scene, args.config, args.host, args.port) == (None, None, "127.0.0.1", 8080)
    args = parser.parse_args(["--scene", "panda", "--port", "0"])
    assert (args.scene, args.port) == ("panda", 0)
    for bad in (
        ["--port", "70000"],
        ["--scene", "nope"],
        ["--scene", "ur5e", "--config", "a.toml"],
    ):
        with pytest.raises(SystemExit):
            parser.parse_args(bad)


@pytest.mark.parametrize(
    ("host", "exposed"),
    [("127.0.0.1", False), ("127.0.1.1", False), ("::1", False), ("localhost", False),
     ("0.0.0.0", True), ("::", True), ("192.168.1.7", True), ("robot.lab", True)],
)  # fmt: skip
def test_binding_beyond_loopback_warns_loudly_and_takes_a_token(host, exposed):
    warning = cli.exposure_warning(host)
    assert (warning is not None) == exposed
    if exposed:
        assert "WARNING" in warning and host in warning and "no authentication" in warning
        assert "access token" in cli.exposure_warning(host, token=True)
    # Beyond loopback a token is made unless refused; --token alone makes one anywhere.
    made = cli.choose_token(host, None, False)
    assert (made is not None) == exposed
    assert len(cli.choose_token(host, "", False)) >= 20
    assert cli.choose_token(host, "s3cret", False) == "s3cret"
    assert cli.choose_token(host, None, True) is None
    with pytest.raises(qpik.InvalidValueError, match="exclude"):
        cli.choose_token(host, "s3cret", True)


class _Event:
    """What a viser callback reads of an event: the tab and the handle."""

    def __init__(self, client_id, target=None):
        self.client_id, self.target = client_id, target


def _send(handle, value, client_id):
    """A tab's change of ``handle``: the value lands, then the callbacks run (viser)."""
    handle._impl.value = value
    for callback in list(handle._impl.update_cb):
        callback(_Event(client_id, handle))


def test_with_a_token_only_tabs_that_gave_it_change_anything(make_app):
    """A locked tab's input is put back and changes nothing, its gizmo drag is undone,
    its buttons do nothing; once it presents the token (and not a wrong one), it
    drives. The page's own code is never locked out."""
    app = make_app(scene_description("ur5e"), token="s3cret")
    lam = app.loop.solver.damping.lam
    slider = app.panel.inputs["damping"]
    _send(slider, 0.2, client_id=7)
    assert app.loop.solver.damping.lam == lam and slider.value == pytest.approx(lam)
    target = app.loop.target_pose().copy()
    app.gizmo.position = target[:3, 3] + 0.1  # the drag lands, then its callbacks run
    for callback in list(app.gizmo._impl_aux.update_cb):
        callback(_Event(7))
    np.testing.assert_allclose(app.loop.target_pose(), target)
    np.testing.assert_allclose(app.gizmo.position, target[:3, 3])
    app.refresh()  # a display frame does not take the locked drag either
    np.testing.assert_allclose(app.loop.target_pose(), target)
    assert not app.access.present(7, "wrong") and not app.access.present(7, None)
    _send(slider, 0.2, client_id=7)
    assert app.loop.solver.damping.lam == lam
    assert app.access.present(7, "s3cret")
    _send(slider, 0.2, client_id=7)
    assert app.loop.solver.damping.lam == pytest.approx(0.2)
    _send(slider, 0.3, client_id=8)  # another tab is still locked
    assert app.loop.solver.damping.lam == pytest.approx(0.2)
    app.panel.inputs["damping"].value = 0.05  # the page's own code
    assert app.loop.solver.damping.lam == pytest.approx(0.05)
    with pytest.raises(qpik.InvalidValueError, match="token"):
        make_app(scene_description("ur5e"), token="")


def test_dynamics_runs_the_arm_in_physics_under_the_servo(make_app):
    """--dynamics: the same page over MuJoCo physics (the joint servo, 2 kHz): the tool
    still reaches a moved target (within 2 mm, the servo's lag), physics time runs with
    the ticks, and a rebuilt solver keeps the simulated arm's state."""
    from qpik.servo import PhysicsPlant

    app = make_app(scene_description("ur5e"), dynamics=True)
    loop = app.loop
    assert isinstance(loop.controller.plant, PhysicsPlant)
    T = loop.target_pose()
    T[:3, 3] += (0.05, -0.04, 0.03)
    loop.set_target(T)
    ticks = run_until_reached(app, 1500, 2e-3, 2e-2)
    assert ticks <= 1500
    plant = loop.controller.plant
    assert plant.data.time == pytest.approx(ticks * loop.dt, rel=1e-9)
    t, q = plant.data.time, plant.data.qpos.copy()
    app.panel.inputs["gain"].value = 5.0  # a rebuild through the GUI handle
    assert loop.controller.tasks[loop.tool_name].gain == 5.0
    assert loop.controller.plant is plant and plant.data.time == t
    np.testing.assert_array_equal(loop.snapshot().q, q)
    loop.reset_home()
    assert plant.data.time == 0.0 and np.allclose(plant.data.qpos, loop.home)

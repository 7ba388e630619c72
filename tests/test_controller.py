"""The tick loop: closed-loop behaviour (the tutorial's claims), plants, listeners."""

import mink
import numpy as np
import pytest

import qpik

from helpers import pose_matrix


def make_controller(scene, site, dt, gain, damping=0.0, limits=(), orientation_cost=0.0):
    model = qpik.scenes.load(scene)
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask(site, orientation_cost=orientation_cost, gain=gain, name="tool")
    task.set_target_from_configuration(cfg)
    solver = qpik.Solver([task], [lim(model) for lim in limits], damping=damping)
    return qpik.Controller(solver, cfg, dt), task


def test_ideal_closed_loop_follows_straight_line():
    """Tutorial: xdot = K(x_d − x) moves the two-link tip along the straight line."""
    ctrl, task = make_controller("two_link", "tip", 1e-3, gain=2.0)
    x0 = ctrl.configuration.data.site_xpos[0].copy()
    target = np.array([0.3, 1.2, 0.0])
    task.set_target(pose_matrix(target))
    u = (target - x0) / np.linalg.norm(target - x0)
    tip = qpik.Recorder({"x": lambda tick: tick.configuration.data.site_xpos[0].copy()})
    ctrl.listeners.append(tip)
    ctrl.run(1000)
    err1 = np.linalg.norm(target - ctrl.configuration.data.site_xpos[0])
    # Exponential approach: e(t) = e(0) exp(−K t), here at t = 1 s.
    assert err1 == pytest.approx(np.linalg.norm(target - x0) * np.exp(-2.0), rel=2e-3)
    ctrl.run(3000)
    r = tip.arrays()["x"] - x0
    worst = np.linalg.norm(r - np.outer(r @ u, u), axis=1).max()
    assert worst < 1e-3 * np.linalg.norm(target - x0)  # Euler error only (O(dt))
    assert np.linalg.norm(target - ctrl.configuration.data.site_xpos[0]) < 1e-3
    assert ctrl.ticks == 4000 and ctrl.time == pytest.approx(4.0)


def track_circle(feedforward: bool, gain=5.0) -> float:
    ctrl, task = make_controller(
        "ur5e", "attachment_site", 0.002, gain, damping=1e-3, limits=[qpik.VelocityLimit]
    )
    c = ctrl.configuration.data.site_xpos[0].copy() - [0.1, 0, 0]
    r, w = 0.1, 2.0

    def circle(t):
        return c + r * np.array([np.cos(w * t), np.sin(w * t), 0.0])

    def set_target(ctrl):
        t = ctrl.time
        v = r * w * np.array([-np.sin(w * t), np.cos(w * t), 0.0])
        task.set_target(pose_matrix(circle(t)), np.r_[v, 0, 0, 0] if feedforward else None)

    errors = []

    def lag(tick):
        if tick.time > 2.0:  # after the transient
            p_next = circle(tick.time + ctrl.dt)
            errors.append(np.linalg.norm(p_next - tick.configuration.data.site_xpos[0]))

    ctrl.listeners.append(lag)
    ctrl.run(3000, before_tick=set_target)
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
    ctrl, task = make_controller(
        "ur5e", "attachment_site", 0.002, gain=5.0, damping=1e-4, orientation_cost=1.0
    )
    T0 = ctrl.configuration.get_transform_frame_to_world("attachment_site", "site")
    w = 0.5
    lag = {}
    for ff in (False, True):
        ctrl.reset(ctrl.model.key_qpos[0])

        def spin(ctrl, ff=ff):
            Rz = mink.SO3.from_z_radians(w * ctrl.time)
            T = mink.SE3.from_rotation_and_translation(Rz @ T0.rotation(), T0.translation())
            task.set_target(T, np.r_[0, 0, 0, 0, 0, w] if ff else None)

        ctrl.run(1500, before_tick=spin)
        Rz = mink.SO3.from_z_radians(w * 1500 * ctrl.dt)
        R = ctrl.configuration.get_transform_frame_to_world("attachment_site", "site")
        lag[ff] = np.linalg.norm((Rz @ T0.rotation() @ R.rotation().inverse()).log())
    assert lag[False] == pytest.approx(w / 5.0, rel=0.05)
    assert lag[True] < lag[False] / 50


class HalfSpeedPlant(qpik.Plant):
    """A plant that carries out half of each command (a sluggish inner loop)."""

    def __init__(self):
        self.resets = 0

    def apply(self, configuration, qdot, dt):
        configuration.integrate_inplace(0.5 * qdot, dt)

    def reset(self, configuration):
        self.resets += 1


def test_plant_is_a_seam_and_listeners_see_each_tick():
    ctrl, task = make_controller("two_link", "tip", 0.01, gain=1.0)
    task.set_target(pose_matrix([0.5, 1.2, 0.0]))
    kinematic = qpik.Controller(
        ctrl.solver, qpik.Configuration.from_keyframe(ctrl.model, "home"), 0.01
    )
    plant = HalfSpeedPlant()
    slow = qpik.Controller(ctrl.solver, ctrl.configuration, 0.01, plant=plant)
    ticks = []
    slow.listeners.append(ticks.append)
    q0 = slow.configuration.q.copy()
    sol_slow = slow.step()
    sol_fast = kinematic.step()
    np.testing.assert_array_equal(sol_slow.qdot, sol_fast.qdot)  # same first command
    np.testing.assert_allclose(slow.configuration.q - q0, 0.5 * (kinematic.configuration.q - q0))
    (tick,) = ticks
    assert tick.index == 0 and tick.time == 0.0 and tick.solution is sol_slow
    np.testing.assert_array_equal(tick.q, q0)  # the state before the tick, a copy
    assert tick.configuration is slow.configuration
    slow.reset(q0)
    assert plant.resets == 1 and slow.ticks == 0
    np.testing.assert_array_equal(slow.configuration.q, q0)


def test_recorder_and_run():
    ctrl, task = make_controller("ur5e", "attachment_site", 0.005, gain=2.0, damping=0.01)
    rec = qpik.Recorder({"sigma_min": lambda tick: tick.solution.sigma_min})
    ctrl.listeners.append(rec)
    seen = []
    last = ctrl.run(7, before_tick=lambda c: seen.append(c.time))
    arrays = rec.arrays()
    assert len(rec) == 7 and seen == pytest.approx(np.arange(7) * 0.005)
    np.testing.assert_allclose(arrays["t"], np.arange(7) * 0.005)
    assert arrays["q"].shape == (7, 6) and arrays["qdot"].shape == (7, 6)
    assert arrays["status"].tolist() == ["optimal"] * 7 and np.all(arrays["damping"] == 0.01)
    np.testing.assert_array_equal(arrays["qdot"][-1], last.qdot)
    assert np.all(arrays["sigma_min"] > 0)
    assert ctrl.tasks == {"tool": task}
    assert ctrl.run(0) is None
    for bad in (-1, 2.5, True, "3"):
        with pytest.raises(qpik.InvalidValueError, match="ticks"):
            ctrl.run(bad)
    with pytest.raises(qpik.InvalidValueError, match="dt"):
        qpik.Controller(ctrl.solver, ctrl.configuration, 0.0)


class FailingPlant(qpik.Plant):
    """Carries out the first command, then fails (a servo that faults)."""

    def __init__(self):
        self.calls = 0

    def apply(self, configuration, qdot, dt):
        self.calls += 1
        if self.calls > 1:
            raise RuntimeError("servo fault")
        configuration.integrate_inplace(qdot, dt)


def test_a_failing_plant_or_listener_leaves_consistent_state():
    model = qpik.scenes.load("ur5e")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask("attachment_site", orientation_cost=0.0, gain=5.0)
    task.set_target(pose_matrix(cfg.data.site_xpos[0] + [0.2, 0.0, 0.0]))
    limits = [qpik.VelocityLimit(model), qpik.AccelerationLimit(model, 10.0)]
    ctrl = qpik.Controller(qpik.Solver([task], limits), cfg, 0.01, plant=FailingPlant())
    first = ctrl.step()
    np.testing.assert_array_equal(ctrl.solver.previous_command, first.qdot)
    q = cfg.q.copy()
    with pytest.raises(RuntimeError, match="servo fault"):
        ctrl.step()
    # Not carried out: the acceleration box of the next tick is still around `first`.
    np.testing.assert_array_equal(ctrl.solver.previous_command, first.qdot)
    np.testing.assert_array_equal(cfg.q, q)
    assert ctrl.ticks == 1
    # A listener that raises comes after the tick is counted.
    ctrl.plant = qpik.KinematicPlant()
    ctrl.listeners.append(lambda tick: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        ctrl.step()
    assert ctrl.ticks == 2 and not np.array_equal(cfg.q, q)

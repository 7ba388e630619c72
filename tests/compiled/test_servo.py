"""The joint servo's compiled control period gives the reference loop's floats."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import qpik
from qpik.servo import ActuatorServo, JointServo, PhysicsPlant

pytestmark = pytest.mark.skipif(not qpik.compiled.enabled(), reason="the compiled path is off")


def _run(scene, servo_options, monkeypatch, pure, ticks=60):
    model = qpik.scenes.load(scene)
    model.opt.timestep = 0.0005
    facts = qpik.scenes.facts(scene)
    cfg = qpik.Configuration.from_keyframe(model, facts.home_keyframe)
    task = qpik.FrameTask(facts.tool_frame, facts.tool_frame_type, gain=40.0)
    T = cfg.get_transform_frame_to_world(facts.tool_frame, facts.tool_frame_type).as_matrix()
    T[:3, 3] += [0.15, -0.1, -0.1]
    task.set_target(T)
    monkeypatch.setenv("QPIK_PURE", "1")  # the same commands on both sides: the plant differs
    solver = qpik.Solver([task], [qpik.VelocityLimit(model), qpik.ConfigurationLimit(model)])
    if not pure:
        monkeypatch.delenv("QPIK_PURE")
    plant = PhysicsPlant(JointServo(model, **servo_options))
    assert (plant._compiled is None) is pure
    ctrl = qpik.Controller(solver, cfg, 0.002, plant=plant)
    ticks_seen = []
    plant.listeners.append(ticks_seen.append)
    for _ in range(ticks):
        ctrl.step()
    d = plant.data
    final = (d.time, d.qpos.copy(), d.qvel.copy(), d.ctrl.copy(), plant.tau.copy())
    sat = np.array([t.saturated for t in ticks_seen])
    held = plant.track(cfg, plant.q_d.copy(), None, 0.002)  # position mode too
    return final, sat, plant.servo.tau_unsaturated, held.q


@pytest.mark.parametrize("scene", ["ur5e", "panda"])
@pytest.mark.parametrize(
    "options",
    [{}, {"gravity_scale": 0.8}, {"gravity_compensation": False}, {"kp": 3000.0}],
    ids=["default", "scaled-gravity", "no-gravity", "stiff"],
)
def test_the_compiled_period_is_the_reference_to_the_bit(scene, options, monkeypatch):
    fast = _run(scene, options, monkeypatch, pure=False)
    ref = _run(scene, options, monkeypatch, pure=True)
    (ft, *farrays), fsat, ftau, fq = fast
    (rt, *rarrays), rsat, rtau, rq = ref
    assert ft == rt
    for a, b in zip(farrays, rarrays):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(fsat, rsat)
    np.testing.assert_array_equal(ftau, rtau)
    np.testing.assert_array_equal(fq, rq)
    if "kp" in options:
        assert fsat.any()  # the stiff servo hits the torque bounds


def _run_actuated(scene, options, monkeypatch, pure, ticks=60):
    """The same differential IK through an ActuatorServo's plant, compiled or not."""
    if pure:
        monkeypatch.setenv("QPIK_PURE", "1")
    servo = ActuatorServo(scene, **options)
    servo.model.opt.timestep = 0.0005
    plant = PhysicsPlant(servo)
    assert (plant._actuated is None) is pure
    monkeypatch.setenv("QPIK_PURE", "1")  # the same commands on both sides
    model = servo.model
    facts = qpik.scenes.facts(scene)
    cfg = qpik.Configuration.from_keyframe(model, facts.home_keyframe)
    task = qpik.FrameTask(facts.tool_frame, facts.tool_frame_type, gain=40.0)
    T = cfg.get_transform_frame_to_world(facts.tool_frame, facts.tool_frame_type).as_matrix()
    T[:3, 3] += [0.15, -0.1, -0.1]
    task.set_target(T)
    solver = qpik.Solver([task], [qpik.VelocityLimit(model), qpik.ConfigurationLimit(model)])
    ctrl = qpik.Controller(solver, cfg, 0.002, plant=plant)
    seen = []
    plant.listeners.append(seen.append)
    for _ in range(ticks):
        ctrl.step()
    held = plant.track(cfg, plant.q_d.copy(), None, 0.002)
    d = plant.data
    return (
        d.time, d.qpos.copy(), d.qvel.copy(), d.act.copy(), plant.tau.copy(),
        np.array([t.saturated for t in seen]), cfg.data.xpos.copy(), held.q,
    )  # fmt: skip


@pytest.mark.parametrize("scene", ["ur5e", "panda"])
@pytest.mark.parametrize(
    "options",
    [{}, {"kp": 3000.0}, {"gravity_compensation": False}],
    ids=["default", "stiff", "no-gravity"],
)
def test_the_actuated_period_is_its_reference_to_the_bit(scene, options, monkeypatch):
    fast = _run_actuated(scene, options, monkeypatch, pure=False)
    ref = _run_actuated(scene, options, monkeypatch, pure=True)
    assert fast[0] == ref[0]
    for a, b in zip(fast[1:], ref[1:]):
        np.testing.assert_array_equal(a, b)
    if "kp" in options:
        assert fast[5].any()  # the stiff servo hits the torque bounds


DIVERGING = """<mujoco><option timestep="0.0005"/><worldbody><body>
<joint name="j" type="hinge" axis="0 1 0"/><geom type="capsule" size="0.02"
fromto="0 0 0 0.5 0 0" mass="1"/></body></worldbody>
<actuator><motor joint="j"/></actuator></mujoco>"""


def test_a_reset_inside_the_actuated_kernel_is_named():

    servo = ActuatorServo(mujoco.MjSpec.from_string(DIVERGING), kp=1e9, kd=0.0)
    plant = PhysicsPlant(servo)
    assert plant._actuated is not None
    cfg = qpik.Configuration(servo.model, np.zeros(1))
    with pytest.raises(qpik.SimulationError, match=r"mjWARN_BADQACC.*from t = 0 s"):
        qpik.servo.run_position(plant, cfg, np.array([1.0]), 100, 0.002)


@pytest.mark.parametrize("actuated", [False, True], ids=["joint", "actuated"])
@pytest.mark.parametrize("bad", ["q_d", "qdot_d"])
def test_a_reference_that_is_not_finite_is_named_and_nothing_moves(actuated, bad):
    from qpik.compiled import servo as kernel
    from qpik.servo import compiled_period

    assert compiled_period.BAD_REFERENCE == kernel.BAD_REFERENCE
    servo = ActuatorServo("ur5e") if actuated else JointServo(qpik.scenes.load("ur5e"))
    plant = PhysicsPlant(servo)
    assert (plant._actuated if actuated else plant._compiled) is not None
    cfg = qpik.Configuration.from_keyframe(servo.model, "home")
    plant.reset(cfg)
    state = (plant.data.time, plant.data.qpos.copy(), plant.q_d.copy(), cfg.q.copy())
    qdot = np.zeros(6)
    if bad == "q_d":
        plant.q_d[2] = np.nan  # the plant's own reference, written from outside
    else:
        qdot[4] = np.inf
    with pytest.raises(qpik.InvalidValueError, match=bad):
        plant.apply(cfg, qdot, 0.002)
    assert plant.data.time == state[0]
    np.testing.assert_array_equal(plant.data.qpos, state[1])
    np.testing.assert_array_equal(cfg.q, state[3])


def _servo_run(pure, monkeypatch, change, periods=120):
    """A JointServo plant's run under ``change(model, plant)`` after it is made."""
    if pure:
        monkeypatch.setenv("QPIK_PURE", "1")
    else:
        monkeypatch.delenv("QPIK_PURE", raising=False)
    model = qpik.scenes.load("ur5e")
    model.opt.timestep = 0.0005
    cfg = qpik.Configuration.from_keyframe(model, "home")
    plant = PhysicsPlant(JointServo(model))
    assert (plant._compiled is None) is pure
    error = ""
    rng = np.random.default_rng(0)
    try:
        change(model, plant, cfg)
        for _ in range(periods):
            plant.apply(cfg, rng.uniform(-0.5, 0.5, model.nv), 0.002)
    except qpik.SimulationError as exc:
        error = str(exc)
    finally:
        mujoco.set_mjcb_control(None)
        mujoco.set_mjcb_passive(None)
    d = plant.data
    return error, d.time, d.qpos.copy(), d.qvel.copy(), d.ctrl.copy(), plant.q_d.copy(), cfg.q


def _rk4_after(model, plant, cfg):
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4


def _control_callback(model, plant, cfg):
    def motor_off(m, d):
        d.ctrl[0] = 0.0

    mujoco.set_mjcb_control(motor_off)


def _passive_callback(model, plant, cfg):
    def reads_ctrl(m, d):
        d.qfrc_passive[:] -= 0.01 * d.ctrl * d.qvel  # stage 1 reading the law's ctrl

    mujoco.set_mjcb_passive(reads_ctrl)


def _reset_in_the_period(model, plant, cfg):
    plant.apply(cfg, np.full(model.nv, 0.3), 0.002)
    plant.data.qvel[0] = 1e11  # mj_checkVel resets the state in the next step


@pytest.mark.parametrize(
    "change", [_rk4_after, _control_callback, _passive_callback, _reset_in_the_period]
)
def test_the_split_step_stands_back_where_it_would_differ(change, monkeypatch):
    """RK4 set after the plant was made, a control or passive-force callback, a state
    MuJoCo resets: the compiled period gives the reference's floats (and error) in
    each."""
    fast = _servo_run(False, monkeypatch, change)
    ref = _servo_run(True, monkeypatch, change)
    assert fast[0] == ref[0]
    if change is _reset_in_the_period:
        assert "mjWARN_BADQVEL" in fast[0]
    assert fast[1] == ref[1]
    for a, b in zip(fast[2:], ref[2:]):
        np.testing.assert_array_equal(a, b)


def test_the_last_torques_read_after_each_period_are_that_periods(monkeypatch):
    model = qpik.scenes.load("ur5e")
    model.opt.timestep = 0.0005
    cfgs, plants = [], []
    for pure in (False, True):
        if pure:
            monkeypatch.setenv("QPIK_PURE", "1")
        plant = PhysicsPlant(JointServo(model, kp=3000.0))  # stiff: some torques clip
        assert (plant._compiled is None) is pure
        cfgs.append(qpik.Configuration.from_keyframe(model, "home"))
        plants.append(plant)
    qdot = np.array([3.0, -2.5, 2.5, 0.0, 1.5, 0.0])
    first = None
    clipped = False
    for k in range(12):
        for cfg, plant in zip(cfgs, plants):
            plant.apply(cfg, qdot * (-1.0) ** (k // 4), 0.002)
        fast, ref = plants
        np.testing.assert_array_equal(fast.tau, ref.tau)
        np.testing.assert_array_equal(fast.servo.saturated, ref.servo.saturated)
        np.testing.assert_array_equal(fast.servo.tau_unsaturated, ref.servo.tau_unsaturated)
        assert fast.servo.any_saturated == ref.servo.any_saturated
        clipped |= ref.servo.any_saturated
        if first is None:
            first, kept = fast.tau, fast.tau.copy()
        assert fast.tau is fast.tau  # one copy per period, read as often as asked
    np.testing.assert_array_equal(first, kept)  # a period's torque is not the next one's buffer
    assert clipped

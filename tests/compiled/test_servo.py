"""The joint servo's compiled control period gives the reference loop's floats."""

from __future__ import annotations

import numpy as np
import pytest

import qpik
from qpik.servo import JointServo, PhysicsPlant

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

"""The compiled kinematic step gives the reference's floats, checks the same."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import qpik
from qpik.kinematic_step import KinematicStep

pytestmark = pytest.mark.skipif(not qpik.compiled.enabled(), reason="the compiled path is off")

_FK = ("qpos", "xpos", "xmat", "xquat", "site_xpos", "site_xmat", "geom_xpos", "cdof",
       "subtree_com", "cinert")  # fmt: skip

_CHAIN = """
<mujoco><worldbody><body><joint name="a" axis="0 0 1"/><geom size="0.1"/>
  <body pos="0.3 0 0"><joint name="b" axis="0 0 1"/><geom size="0.1"/></body></body>
</worldbody><equality><joint joint1="a" joint2="b"/></equality></mujoco>
"""


@pytest.mark.parametrize("scene", ["ur5e", "panda", "two_link"])
def test_the_compiled_step_is_the_reference_to_the_bit(scene):
    model = qpik.scenes.load(scene)
    fast, ref = (qpik.Configuration(model) for _ in range(2))
    step = KinematicStep()
    assert step.compiled
    rng = np.random.default_rng(3)
    for _ in range(50):
        qdot = rng.uniform(-2.0, 2.0, model.nv)
        step(fast, qdot, 0.002)
        ref.integrate_inplace(qdot, 0.002)
        for name in _FK:
            np.testing.assert_array_equal(getattr(fast.data, name), getattr(ref.data, name))


def test_bad_commands_are_refused_as_by_the_reference_and_change_nothing():
    model = qpik.scenes.load("ur5e")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    q = cfg.q.copy()
    step = KinematicStep()
    for qdot, dt in [(np.full(6, np.nan), 0.002), (np.zeros(5), 0.002), (np.zeros(6), -1.0)]:
        with pytest.raises(qpik.InvalidValueError):
            step(cfg, qdot, dt)
    np.testing.assert_array_equal(cfg.q, q)
    step(cfg, [0.1] * 6, 1)  # converted and checked on the reference path
    np.testing.assert_allclose(cfg.q, q + 0.1)
    strided = np.zeros(12)[::2]
    step(cfg, strided, 0.01)  # not contiguous: the reference too
    np.testing.assert_allclose(cfg.q, q + 0.1)


def test_equality_constraints_take_the_reference_which_builds_them():
    model = mujoco.MjModel.from_xml_string(_CHAIN)
    fast, ref = qpik.Configuration(model), qpik.Configuration(model)
    KinematicStep()(fast, np.array([0.3, -0.2]), 0.01)
    ref.integrate_inplace(np.array([0.3, -0.2]), 0.01)
    assert fast.data.nefc == ref.data.nefc > 0
    np.testing.assert_array_equal(fast.data.efc_J, ref.data.efc_J)


def test_pure_makes_a_reference_step(monkeypatch):
    monkeypatch.setenv("QPIK_PURE", "1")
    assert not KinematicStep().compiled

"""qpik.workspace.support_point: the workspace's support point in a direction."""

import mujoco
import numpy as np
import pytest

import qpik
from qpik.sampling import random_configuration
from qpik.workspace import support_point


def test_two_link_support_point_is_full_reach_in_every_direction(models):
    model = models["two_link"]
    L1, L2 = qpik.scenes.facts("two_link").link_lengths
    shoulder = np.zeros(3)  # joint1's anchor is the world origin
    for angle in np.linspace(-3.0, 3.0, 7):
        d = np.array([np.cos(angle), np.sin(angle), 0.0])
        # A local ascent: start it on the right side of the joint-1 limit at ±π.
        q, p = support_point(model, "tip", d, [angle - 0.5, 1.2])
        assert d @ (p - shoulder) == pytest.approx(L1 + L2, abs=1e-9)
        assert np.linalg.norm(p - shoulder) == pytest.approx(L1 + L2, abs=1e-9)
        assert np.all(np.abs(q) <= np.pi)


def test_from_home_ascent_reaches_the_front_directions(models):
    model = models["two_link"]
    for angle in np.linspace(-2.0, 2.0, 5):
        d = np.array([np.cos(angle), np.sin(angle), 0.0])
        _q, p = support_point(model, "tip", d, model.key_qpos[0])
        assert d @ p == pytest.approx(1.8, abs=1e-9)


def test_out_of_plane_direction_supports_at_the_projection(models):
    """d = (1, 0, 1)/√2 on the planar arm: max dᵀx over the disc is at (L1+L2, 0, 0)."""
    model = models["two_link"]
    _q, p = support_point(model, "tip", [1.0, 0.0, 1.0], model.key_qpos[0])
    np.testing.assert_allclose(p, [1.8, 0.0, 0.0], atol=1e-6)


@pytest.mark.parametrize("scene", ["ur5e", "panda"])
def test_no_sampled_configuration_reaches_beyond(models, scene):
    model = models[scene]
    site = qpik.scenes.facts(scene).tool_frame
    d = np.array([1.0, 0.0, 0.5]) / np.sqrt(1.25)
    q_star, p_star = support_point(model, site, d, model.key_qpos[0])
    lo, hi = model.jnt_range.T
    assert np.all((q_star >= lo) & (q_star <= hi))
    data, rng = mujoco.MjData(model), np.random.default_rng(0)
    for _ in range(500):
        data.qpos[:] = random_configuration(model, rng)
        mujoco.mj_kinematics(model, data)
        assert d @ data.site_xpos[model.site(site).id] <= d @ p_star + 1e-12


def test_bad_input(models):
    model = models["two_link"]
    with pytest.raises(qpik.InvalidValueError, match="direction"):
        support_point(model, "tip", [0.0, 0.0, 0.0], model.key_qpos[0])
    with pytest.raises(qpik.InvalidFrameError, match="tip"):
        support_point(model, "tool", [1.0, 0.0, 0.0], model.key_qpos[0])
    floating = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><freejoint name='base'/><geom size='.1'/>"
        "<site name='s'/></body></worldbody></mujoco>"
    )
    with pytest.raises(qpik.InvalidValueError, match="base"):
        support_point(floating, "s", [1.0, 0.0, 0.0], floating.qpos0)

"""The shipped scenes follow the published kinematics."""

import json
import os
import subprocess
import sys

import mujoco
import numpy as np
import pytest
from conftest import SCENES, random_q

import qpik

L1, L2 = 1.0, 0.8


def fk(model, q, site):
    data = mujoco.MjData(model)
    data.qpos[:] = q
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    sid = model.site(site).id
    T = np.eye(4)
    T[:3, :3] = data.site_xmat[sid].reshape(3, 3)
    T[:3, 3] = data.site_xpos[sid]
    jacp = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jacp, None, sid)
    return T, jacp


def dh_standard(q, d, a, alpha):
    T = np.eye(4)
    for th, di, ai, al in zip(q, d, a, alpha):
        c, s, ca, sa = np.cos(th), np.sin(th), np.cos(al), np.sin(al)
        T = T @ np.array(
            [
                [c, -s * ca, s * sa, ai * c],
                [s, c * ca, -c * sa, ai * s],
                [0, sa, ca, di],
                [0, 0, 0, 1],
            ]
        )
    return T


def dh_modified(q, d, a, alpha):
    """Craig's (modified) DH: T = Rx(α) Tx(a) Rz(θ) Tz(d)."""
    T = np.eye(4)
    for th, di, ai, al in zip(q, d, a, alpha):
        c, s, ca, sa = np.cos(th), np.sin(th), np.cos(al), np.sin(al)
        T = T @ np.array(
            [
                [c, -s, 0, ai],
                [s * ca, c * ca, -sa, -di * sa],
                [s * sa, c * sa, ca, di * ca],
                [0, 0, 0, 1],
            ]
        )
    return T


def test_names_and_sizes(models):
    assert qpik.scenes.names() == sorted(SCENES)
    assert [models[n].nq for n in ("two_link", "ur5e", "panda")] == [2, 6, 7]
    for model in models.values():
        assert model.nmocap == 1 and model.body("target").mocapid[0] == 0
        assert model.nq == model.njnt  # the mocap target adds no degree of freedom
        assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home") == 0
        assert model.nlight >= 1 and model.geom("floor").type[0] == mujoco.mjtGeom.mjGEOM_PLANE


def test_unknown_scene_lists_valid_names():
    with pytest.raises(qpik.UnknownSceneError) as err:
        qpik.scenes.load("ur10")
    assert isinstance(err.value, qpik.QpikError)
    for name in SCENES:
        assert name in str(err.value)


def test_velocity_limits():
    np.testing.assert_array_equal(qpik.scenes.velocity_limits("two_link"), [np.pi] * 2)
    np.testing.assert_array_equal(qpik.scenes.velocity_limits("ur5e"), [np.pi] * 6)
    np.testing.assert_array_equal(qpik.scenes.velocity_limits("panda"), [2.175] * 4 + [2.61] * 3)
    bare = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><joint/><geom size='.1'/></body></worldbody></mujoco>"
    )
    with pytest.raises(qpik.InvalidValueError, match="velocity_limits"):
        qpik.scenes.velocity_limits(bare)


def test_two_link_fk_and_jacobian_closed_form(models):
    model, rng = models["two_link"], np.random.default_rng(0)
    for _ in range(200):
        q1, q2 = rng.uniform(-np.pi, np.pi, 2)
        T, J = fk(model, [q1, q2], "tip")
        f = [L1 * np.cos(q1) + L2 * np.cos(q1 + q2), L1 * np.sin(q1) + L2 * np.sin(q1 + q2), 0]
        J_ref = np.array(
            [
                [-L1 * np.sin(q1) - L2 * np.sin(q1 + q2), -L2 * np.sin(q1 + q2)],
                [L1 * np.cos(q1) + L2 * np.cos(q1 + q2), L2 * np.cos(q1 + q2)],
                [0, 0],
            ]
        )
        np.testing.assert_allclose(T[:3, 3], f, atol=1e-12)
        np.testing.assert_allclose(J, J_ref, atol=1e-12)
    np.testing.assert_allclose(model.jnt_range, [[-np.pi, np.pi]] * 2)


# UR5e standard DH: alpha, and published d/a (m). Menagerie rounds the offsets.
UR_ALPHA = [np.pi / 2, 0, 0, np.pi / 2, -np.pi / 2, 0]
UR_PUBLISHED = ([0.1625, 0, 0, 0.1333, 0.0997, 0.0996], [0, -0.425, -0.3922, 0, 0, 0])
UR_MENAGERIE = ([0.163, 0, 0, 0.138 - 0.131 + 0.127, 0.1, 0.1], [0, -0.425, -0.392, 0, 0, 0])
R_WORLD_DH0 = np.array([[0.0, 1, 0], [-1, 0, 0], [0, 0, 1]])  # Rz(-90°)


def test_ur5e_matches_dh(models):
    model, rng = models["ur5e"], np.random.default_rng(1)
    T0, _ = fk(model, np.zeros(6), "attachment_site")
    R_tool = (R_WORLD_DH0 @ dh_standard(np.zeros(6), *UR_MENAGERIE, UR_ALPHA)[:3, :3]).T @ T0[
        :3, :3
    ]
    worst = 0.0
    for _ in range(100):
        q = rng.uniform(-2 * np.pi, 2 * np.pi, 6)
        T, _ = fk(model, q, "attachment_site")
        # Same structure, Menagerie's rounded offsets: exact.
        T_dh = dh_standard(q, *UR_MENAGERIE, UR_ALPHA)
        np.testing.assert_allclose(T[:3, 3], R_WORLD_DH0 @ T_dh[:3, 3], atol=1e-9)
        np.testing.assert_allclose(T[:3, :3], R_WORLD_DH0 @ T_dh[:3, :3] @ R_tool, atol=1e-9)
        # Published offsets: Menagerie's rounding moves the flange by at most ~2 mm.
        T_pub = dh_standard(q, *UR_PUBLISHED, UR_ALPHA)
        worst = max(worst, np.linalg.norm(T[:3, 3] - R_WORLD_DH0 @ T_pub[:3, 3]))
    assert worst < 3e-3


PANDA_D = [0.333, 0, 0.316, 0, 0.384, 0, 0, 0.107]
PANDA_A = [0, 0, 0, 0.0825, -0.0825, 0, 0.088, 0]
PANDA_ALPHA = [0, -np.pi / 2, np.pi / 2, np.pi / 2, -np.pi / 2, np.pi / 2, np.pi / 2, 0]


def test_panda_matches_craig_dh(models):
    model, rng = models["panda"], np.random.default_rng(2)
    c, s = np.cos(-np.pi / 4), np.sin(-np.pi / 4)
    T_flange_hand = np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
    T_hand_tcp = np.eye(4)
    T_hand_tcp[2, 3] = 0.1034
    for _ in range(100):
        q = random_q(model, rng, 1.0)
        T_flange = dh_modified(np.append(q, 0.0), PANDA_D, PANDA_A, PANDA_ALPHA)
        T_att, _ = fk(model, q, "attachment_site")
        T_tcp, _ = fk(model, q, "tcp")
        for T, T_ref in (
            (T_att, T_flange @ T_flange_hand),
            (T_tcp, T_flange @ T_flange_hand @ T_hand_tcp),
        ):
            np.testing.assert_allclose(T[:3, 3], T_ref[:3, 3], atol=1e-9)
            # The hand quaternion is published to 7 digits: rotations agree to ~1e-7.
            np.testing.assert_allclose(T[:3, :3], T_ref[:3, :3], atol=1e-6)
    lo, hi = model.jnt_range.T
    np.testing.assert_allclose(lo, [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
    np.testing.assert_allclose(hi, [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])


def test_scenes_load_from_installed_package(tmp_path):
    """From a directory outside the source tree, the installed qpik has its scenes."""
    code = (
        "import json, qpik, mujoco;"
        "print(json.dumps({'file': qpik.__file__, "
        "'nq': [qpik.scenes.load(n).nq for n in qpik.scenes.names()]}))"
    )
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    out = subprocess.run(
        [sys.executable, "-c", code],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    info = json.loads(out.stdout)
    assert info["nq"] == [7, 2, 6]  # panda, two_link, ur5e
    assert str(tmp_path) not in info["file"]

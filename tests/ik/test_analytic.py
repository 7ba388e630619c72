"""Closed-form IK of the planar two-link arm against its forward kinematics and the
two_link scene's MuJoCo kinematics."""

import math

import mujoco
import numpy as np
import pytest

import qpik
from qpik.ik import two_link_ik

L1, L2 = qpik.scenes.facts("two_link").link_lengths


def fk(q1, q2, l1=L1, l2=L2):
    return (
        l1 * math.cos(q1) + l2 * math.cos(q1 + q2),
        l1 * math.sin(q1) + l2 * math.sin(q1 + q2),
    )


def test_both_branches_inside_the_annulus_meet_fk():
    rng = np.random.default_rng(0)
    for _ in range(2000):
        l1, l2 = rng.uniform(0.1, 2.0, 2)
        q = rng.uniform(-math.pi, math.pi, 2)
        x, y = fk(*q, l1, l2)
        solutions = two_link_ik(x, y, l1, l2)
        r = math.hypot(x, y)
        if abs(l1 - l2) + 1e-6 < r < l1 + l2 - 1e-6:
            assert len(solutions) == 2
            assert solutions[0][1] > 0 > solutions[1][1]  # the q2 > 0 branch first
        for q1, q2 in solutions:
            assert -math.pi < q1 <= math.pi and -math.pi < q2 <= math.pi
            np.testing.assert_allclose(fk(q1, q2, l1, l2), (x, y), atol=1e-12)
        # The configuration it came from is one of them (angles mod 2π).
        assert any(
            abs(math.remainder(q1 - q[0], math.tau)) < 1e-6
            and abs(math.remainder(q2 - q[1], math.tau)) < 1e-6
            for q1, q2 in solutions
        )


def test_the_boundary_has_one_solution_and_outside_none():
    stretched = two_link_ik(L1 + L2, 0.0, L1, L2)
    assert stretched == [(0.0, 0.0)]
    ((q1, q2),) = two_link_ik(0.0, L1 - L2, L1, L2)  # folded, on the inner circle
    assert q2 == math.pi
    np.testing.assert_allclose(fk(q1, q2), (0.0, L1 - L2), atol=1e-12)
    # Rounding in r² on the outer circle still counts as on it.
    x, y = fk(0.7, 0.0)
    assert len(two_link_ik(x, y, L1, L2)) == 1
    for r in (L1 + L2 + 1e-9, L1 + L2 + 0.5, L1 - L2 - 1e-9, 0.0):
        assert two_link_ik(r, 0.0, L1, L2) == []
    assert two_link_ik(0.0, 0.0, 1.0, 1.0) == [(0.0, math.pi)]  # any q1: q1 = 0


def test_solutions_reach_the_target_in_the_two_link_scene():
    model = qpik.scenes.load("two_link")
    data = mujoco.MjData(model)
    tip = model.site(qpik.scenes.facts("two_link").tool_frame).id
    rng = np.random.default_rng(1)
    for _ in range(200):
        r, phi = rng.uniform(abs(L1 - L2), L1 + L2), rng.uniform(-math.pi, math.pi)
        x, y = r * math.cos(phi), r * math.sin(phi)
        for q in two_link_ik(x, y, L1, L2):
            lo, hi = model.jnt_range.T
            assert np.all(lo <= q) and np.all(q <= hi)  # the scene's ranges are [−π, π]
            data.qpos[:] = q
            mujoco.mj_kinematics(model, data)
            np.testing.assert_allclose(data.site_xpos[tip], (x, y, 0.0), atol=1e-12)


@pytest.mark.parametrize(
    "args",
    [
        (np.nan, 0.0, 1.0, 1.0),
        (0.0, np.inf, 1.0, 1.0),
        ("1", 0.0, 1.0, 1.0),
        (True, 0.0, 1.0, 1.0),
        (1.0, 0.0, 0.0, 1.0),
        (1.0, 0.0, 1.0, -0.5),
        (1.0, 0.0, None, 1.0),
    ],
)
def test_bad_input_is_refused(args):
    with pytest.raises(qpik.InvalidValueError):
        two_link_ik(*args)

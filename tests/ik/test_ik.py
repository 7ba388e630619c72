"""Batch IK (qpik.solve_ik): reachable poses solved within the tolerances and the
ranges, the termination rule, collisions, and the two-link closed form."""

import math

import mink
import mujoco
import numpy as np
import pytest

import qpik
from qpik.ik import IKResult, solve_ik, two_link_ik
from qpik.sampling import random_configuration

from helpers import SITE


def pose_of(model, q, site):
    data = mujoco.MjData(model)
    data.qpos[:] = q
    mujoco.mj_kinematics(model, data)
    T = np.eye(4)
    sid = model.site(site).id
    T[:3, :3] = data.site_xmat[sid].reshape(3, 3)
    T[:3, 3] = data.site_xpos[sid]
    return T


def check(model, site, T, r, tol_p=1e-4, tol_r=1e-3, position_only=False):
    """MuJoCo's FK of ``r.q`` meets the tolerances, inside the ranges."""
    lo, hi = model.jnt_range.T
    assert np.all(lo <= r.q) and np.all(r.q <= hi)
    F = pose_of(model, r.q, site)
    assert np.linalg.norm(F[:3, 3] - T[:3, 3]) <= tol_p
    assert math.isclose(np.linalg.norm(F[:3, 3] - T[:3, 3]), r.position_error, abs_tol=1e-12)
    if not position_only:
        R = mink.SO3.from_matrix(T[:3, :3] @ F[:3, :3].T)
        assert np.linalg.norm(R.log()) <= tol_r


@pytest.mark.parametrize("scene", ["ur5e", "panda"])
def test_random_reachable_poses(models, scene):
    """FK of random configurations within the ranges: every one solved (measured:
    100/100 on both arms, median ~2 ms, 12–15 iterations)."""
    model, site = models[scene], SITE[scene]
    rng = np.random.default_rng(11)
    for i in range(40):
        T = pose_of(model, random_configuration(model, rng), site)
        r = solve_ik(model, site, T, seed=i)
        assert r.success, (i, r)
        check(model, site, T, r)


def test_position_only_and_mink_targets(models):
    model, site = models["ur5e"], SITE["ur5e"]
    T = pose_of(model, random_configuration(model, np.random.default_rng(2)), site)
    r = solve_ik(model, site, T[:3, 3])
    assert r.success and r.orientation_error == 0.0
    check(model, site, T, r, position_only=True)
    r = solve_ik(
        model, site, mink.SE3.from_matrix(T), position_tolerance=1e-8, orientation_tolerance=1e-8
    )
    assert r.success
    check(model, site, T, r, tol_p=1e-8, tol_r=1e-8)


def test_unreachable_is_a_result_within_bounded_iterations(models):
    model, site = models["ur5e"], SITE["ur5e"]
    r = solve_ik(model, site, np.array([3.0, 0.0, 0.5]), max_iterations=50, restarts=4)
    assert isinstance(r, IKResult) and not r.success
    assert r.iterations <= 5 * 50 and r.restarts == 4
    assert 3.0 - 1.1 < r.position_error < 3.0  # the closest found: the arm stretched
    lo, hi = model.jnt_range.T
    assert np.all(lo <= r.q) and np.all(r.q <= hi)


def test_same_seed_same_answer_and_the_start_is_untouched(models):
    model, site = models["panda"], SITE["panda"]
    T = pose_of(model, random_configuration(model, np.random.default_rng(3)), site)
    cfg = qpik.Configuration.from_keyframe(model, "home")
    q_before = cfg.q.copy()
    a, b = solve_ik(cfg, site, T, seed=5), solve_ik(cfg, site, T, seed=5)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(cfg.q, q_before)


def test_q0_outside_the_ranges_is_clipped(models):
    model, site = models["panda"], SITE["panda"]
    q0 = model.key("home").qpos.copy()
    q0[3] = 0.2  # joint 4's range is [-3.07, -0.07]
    T = pose_of(model, model.key("home").qpos, site)
    r = solve_ik(model, site, T, q0=q0)
    assert r.success
    check(model, site, T, r)


def test_two_link_matches_the_closed_form(models):
    model = models["two_link"]
    L1, L2 = qpik.scenes.facts("two_link").link_lengths
    rng = np.random.default_rng(4)
    for _ in range(30):
        r_, phi = rng.uniform(0.3, 1.7), rng.uniform(-math.pi, math.pi)
        x, y = r_ * math.cos(phi), r_ * math.sin(phi)
        r = solve_ik(model, "tip", np.array([x, y, 0.0]), position_tolerance=1e-10)
        assert r.success
        branches = two_link_ik(x, y, L1, L2)
        assert min(np.abs(np.array(b) - r.q).max() for b in branches) < 1e-8


def test_collisions_are_searched_around_and_reported(models):
    """A reachable pose whose every solution puts the tool into the floor is reported
    with the colliding pairs; a free pose comes back free."""
    model, site = models["ur5e"], SITE["ur5e"]
    home = pose_of(model, model.key("home").qpos, site)
    r = solve_ik(model, site, home, check_collisions=True)
    assert r.success and r.collisions == ()
    low = home[:3, 3].copy()
    low[2] = -0.05  # 5 cm under the floor, within reach
    r = solve_ik(model, site, low, check_collisions=True, restarts=3)
    assert not r.success and any("floor" in pair for pair in r.collisions)
    assert r.position_error <= 1e-4  # kinematically solved, but colliding


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"target": np.full(3, np.nan)}, "finite"),
        ({"target": np.ones(5)}, "shape"),
        ({"frame_name": "nope"}, "nope"),
        ({"position_tolerance": 0.0}, "position_tolerance"),
        ({"orientation_tolerance": -1.0}, "orientation_tolerance"),
        ({"posture": np.zeros(3)}, "posture"),
        ({"q0": np.full(6, np.inf)}, "q0"),
        ({"max_iterations": 0}, "max_iterations"),
        ({"restarts": True}, "restarts"),
        ({"check_collisions": 1}, "check_collisions"),
        ({"candidates": 0}, "candidates"),
    ],
)
def test_bad_input(models, kwargs, match):
    args = {"frame_name": SITE["ur5e"], "target": np.array([0.3, 0.2, 0.4]), **kwargs}
    with pytest.raises(qpik.QpikError, match=match):
        solve_ik(models["ur5e"], args.pop("frame_name"), args.pop("target"), **args)
    with pytest.raises(qpik.InvalidValueError):
        solve_ik("ur5e", SITE["ur5e"], np.zeros(3))


def test_all_branches_are_distinct_solutions_sorted_by_distance(models):
    from qpik.ik import solve_ik_all
    from qpik.ik.joints import Wrap

    model, site = models["ur5e"], SITE["ur5e"]
    wrap = Wrap(model)
    assert wrap.mask.all()  # ±2π, the elbow ±π: every angle of each joint in range
    home = model.key("home").qpos
    rng = np.random.default_rng(3)
    counts = []
    for i in range(3):
        T = pose_of(model, random_configuration(model, rng), site)
        branches = solve_ik_all(model, site, T, seed=i)
        counts.append(len(branches))
        for r in branches:
            assert r.success
            check(model, site, T, r)
        for a in range(len(branches)):
            for b in range(a):
                assert wrap.distance(branches[a].q, branches[b].q) > 0.05
        d = [wrap.distance(r.q, home) for r in branches]
        assert d == sorted(d)
    assert counts == [8, 8, 8]
    (r,) = solve_ik_all(model, site, np.array([3.0, 0.0, 0.5]), attempts=4)
    assert not r.success and r.position_error > 1.0


@pytest.mark.parametrize("exact", [False, True])
@pytest.mark.parametrize("scene", ["ur5e", "panda"])
def test_the_fast_iteration_takes_the_plain_iterations_step(models, scene, exact):
    """From the same iterate and damping, FastIteration's step equals SolverIteration's
    (qpik's Solver: FrameTask + ConfigurationLimit, limit_mode "clip", or "qp" for the
    exact step) to 1e-9 rad — with the box binding on some (random far targets, small
    damping) and not on others."""
    from qpik.ik.iteration import FastIteration, SolverIteration

    model, site = models[scene], SITE[scene]
    rng = np.random.default_rng(8)
    binding = 0
    for i in range(40):
        T = pose_of(model, random_configuration(model, rng), site)
        q = random_configuration(model, rng)
        lam = [1e-4, 0.05, 0.5][i % 3]
        ends = []
        for kind in (SolverIteration, FastIteration):
            task = qpik.FrameTask(site, gain=1.0, model=model)
            task.set_target(T)
            it = kind(qpik.Configuration(model), task)
            it.restart(q)
            e = it.error().copy()
            it.step(lam, exact)
            ends.append((e, it.configuration.q.copy()))
        np.testing.assert_allclose(ends[0][0], ends[1][0], atol=1e-12)
        np.testing.assert_allclose(ends[0][1], ends[1][1], atol=1e-9)
        lo, hi = model.jnt_range.T
        binding += bool(np.any(np.isclose(ends[1][1], lo + 0.05 * (q - lo), atol=1e-9)))
        binding += bool(np.any(np.isclose(ends[1][1], hi - 0.05 * (hi - q), atol=1e-9)))
    assert binding >= 5  # the clip (or the QP) was exercised


def test_wrapping_joints_keep_one_pose_and_come_back_near_the_posture(models):
    """Angles ± 2π on the wrapping hinges are the same pose; the iteration keeps them in
    c ± π, and an answer takes the representative nearest the posture, in range."""
    from qpik.ik.joints import Wrap

    model, site = models["ur5e"], SITE["ur5e"]
    wrap = Wrap(model)
    q = model.key("home").qpos.copy()
    shifted = q + 2 * math.pi * np.array([1, 0, 0, 1, 0, -1])  # still inside ±2π
    np.testing.assert_allclose(pose_of(model, shifted, site), pose_of(model, q, site), atol=1e-12)
    c = shifted.copy()
    wrap.central(c)
    np.testing.assert_allclose(c, q, atol=1e-12)
    assert wrap.distance(shifted, q) < 1e-12
    near = wrap.nearest(q, shifted)  # the posture's representatives, within the range
    np.testing.assert_allclose(near, shifted, atol=1e-12)
    posture = q.copy()
    posture[0] = 1.9 * math.pi  # near the top of the ±2π range
    T = pose_of(model, q, site)
    r = solve_ik(model, site, T, posture=posture)
    assert r.success and r.q[0] > math.pi  # base angle taken as q₀ + 2π, nearer 1.9π
    check(model, site, T, r)


def test_nearest_in_floats_is_nearest_in_numpy_to_the_bit(models):
    from qpik.ik.joints import Wrap

    model = models["ur5e"]
    wrap, rng = Wrap(model), np.random.default_rng(8)
    lo, hi = model.jnt_range.T
    for _ in range(500):
        q, r = rng.uniform(lo, hi), rng.uniform(2 * lo, 2 * hi)
        np.testing.assert_array_equal(wrap.nearest_one(q, r), wrap.nearest(q, r))


def test_candidates_trade_time_for_the_branch_nearest_the_posture(models):
    """With candidates > 1 the answer is the nearest of several successes to the posture:
    never farther than the first success, and the search costs more iterations."""
    from qpik.ik.joints import Wrap

    model, site = models["ur5e"], SITE["ur5e"]
    wrap, home = Wrap(model), model.key("home").qpos
    rng = np.random.default_rng(12)
    nearer = 0
    for i in range(10):
        T = pose_of(model, random_configuration(model, rng), site)
        far = random_configuration(model, rng)
        one = solve_ik(model, site, T, q0=far, posture=home, seed=i)
        four = solve_ik(model, site, T, q0=far, posture=home, seed=i, candidates=4)
        assert one.success and four.success
        check(model, site, T, four)
        d1, d4 = wrap.distance(one.q, home), wrap.distance(four.q, home)
        assert d4 <= d1 + 1e-9 and four.iterations >= one.iterations
        nearer += d4 < d1 - 1e-3
    assert nearer >= 3


@pytest.mark.parametrize("scene", ["ur5e", "panda"])
def test_every_iterate_is_inside_the_ranges(models, scene, monkeypatch, reference):
    """Not only the answer: each step of every attempt lands inside the joint ranges
    (on the reference loop, whose steps the compiled attempt takes to the rounding)."""
    from qpik.ik.iteration import FastIteration

    model, site = models[scene], SITE[scene]
    lo, hi = model.jnt_range.T
    seen, kinds = [], set()
    step = FastIteration.step

    def checked_step(self, lam, exact=False):
        step(self, lam, exact)
        q = self.configuration.data.qpos
        seen.append(bool(np.all((lo <= q) & (q <= hi))))
        kinds.add(exact)

    monkeypatch.setattr(FastIteration, "step", checked_step)
    tuning = qpik.IKTuning(clipped_attempts=1)  # exact steps from the 1st restart
    rng = np.random.default_rng(21)
    for i in range(30):
        T = pose_of(model, random_configuration(model, rng), site)
        solve_ik(model, site, T, q0=random_configuration(model, rng), seed=i, tuning=tuning)
    assert len(seen) > 200 and all(seen)
    assert kinds == {False, True}  # clipped steps, and the exact ones of later attempts

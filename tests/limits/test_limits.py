"""Limits (``qpik.limits``): one set of invariants every limit meets, the handling of
boxes (priority intersection, clip, scale), and limits that hold in closed loop."""

import functools
import itertools

import mujoco
import numpy as np
import pytest

import qpik
from qpik.limits import Box, BoxKind, handling

from helpers import FLOATING, SITE, needs, pose_matrix, random_q, random_rotation

ALL_SCENES = ("two_link", "ur5e", "panda", "floating")
OTHER_NV = {"two_link": "ur5e", "ur5e": "panda", "panda": "two_link", "floating": "panda"}


@functools.cache
def load(name):
    return (
        mujoco.MjModel.from_xml_string(FLOATING) if name == "floating" else qpik.scenes.load(name)
    )


def joint_names(model):
    return [model.joint(j).name for j in range(model.njnt)]


def by_name(model):
    """A dict naming the first and the last joint (the free joint on ``floating``)."""
    names = joint_names(model)
    return {names[0]: 0.7, names[-1]: 1.3}


LIMITS = {
    "velocity-scalar": lambda m: qpik.VelocityLimit(m, 1.5),
    "velocity-array": lambda m: qpik.VelocityLimit(m, np.linspace(0.5, 2.0, m.nv)),
    "velocity-dict": lambda m: qpik.VelocityLimit(m, by_name(m)),
    "velocity-scene": lambda m: qpik.VelocityLimit(m),
    "configuration-default": lambda m: qpik.ConfigurationLimit(m),
    "configuration-gain-margin": lambda m: qpik.ConfigurationLimit(m, gain=0.5, margin=0.05),
    "acceleration-scalar": lambda m: qpik.AccelerationLimit(m, 4.0),
    "acceleration-dict": lambda m: qpik.AccelerationLimit(m, by_name(m)),
}
CASES = [pytest.param(s, k, id=f"{s}-{k}") for s in ALL_SCENES for k in LIMITS]


def states(model, rng, count, outside=False):
    """``count`` pairs (q, qdot_prev): q inside the ranges (``outside``: limited joints
    up to 0.3 beyond them), qdot_prev in [-2, 2]."""
    for _ in range(count):
        q = random_q(model, rng, shrink=0.8)
        if outside:
            for j in range(model.njnt):
                if model.jnt_limited[j] and model.jnt_type[j] == int(mujoco.mjtJoint.mjJNT_HINGE):
                    lo, hi = model.jnt_range[j]
                    q[model.jnt_qposadr[j]] = rng.uniform(lo - 0.3, hi + 0.3)
        yield q, rng.uniform(-2.0, 2.0, model.nv)


def commands_in(box, rng, count=20):
    """The box's corners and ``count`` random commands inside it (±inf sides capped
    10 beyond the other side, or ±10)."""
    lo, hi = box.lower, box.upper
    lo_f = np.where(np.isfinite(lo), lo, np.where(np.isfinite(hi), hi, 0.0) - 10.0)
    hi_f = np.where(np.isfinite(hi), hi, np.where(np.isfinite(lo), lo, 0.0) + 10.0)
    yield lo_f.copy()
    yield hi_f.copy()
    for _ in range(count):
        yield lo_f + rng.uniform(0.0, 1.0, len(lo)) * (hi_f - lo_f)


# -- the shared invariants -------------------------------------------------------------


@pytest.mark.parametrize(("scene", "kind"), CASES)
def test_box_is_well_formed(scene, kind):
    model = load(scene)
    limit = LIMITS[kind](model)
    limit.bind(model)  # built for this model: accepted
    cfg = qpik.Configuration(model)
    rng = np.random.default_rng(30)
    for dt in (0.002, 0.01):
        for q, prev in states(model, rng, 10, outside=True):
            cfg.update(q)
            box = limit.compute_box(cfg, dt, prev)
            assert isinstance(box, Box) and box.kind is limit.kind
            assert box.lower.shape == box.upper.shape == (model.nv,)
            assert not np.isnan(box.lower).any() and not np.isnan(box.upper).any()
            assert np.all(box.lower <= box.upper)


@pytest.mark.parametrize(("scene", "kind"), CASES)
def test_box_is_a_value(scene, kind):
    """A box received earlier is not changed by later calls, and writing into a
    received box (where its arrays allow it) does not change later boxes."""
    model = load(scene)
    limit = LIMITS[kind](model)
    cfg = qpik.Configuration(model)
    rng = np.random.default_rng(31)
    (q1, prev1), (q2, prev2) = states(model, rng, 2)
    cfg.update(q1)
    first = limit.compute_box(cfg, 0.01, prev1)
    kept = (first.lower.copy(), first.upper.copy())
    cfg.update(q2)
    second = limit.compute_box(cfg, 0.02, prev2)
    np.testing.assert_array_equal(first.lower, kept[0])
    np.testing.assert_array_equal(first.upper, kept[1])
    if limit.kind is not BoxKind.VELOCITY:  # these depend on q / qdot_prev / dt
        assert not np.array_equal(second.lower, kept[0])
    reference = (second.lower.copy(), second.upper.copy())
    for array in (second.lower, second.upper):
        if array.flags.writeable:
            array[:] = np.nan
    again = limit.compute_box(cfg, 0.02, prev2)
    np.testing.assert_array_equal(again.lower, reference[0])
    np.testing.assert_array_equal(again.upper, reference[1])


@pytest.mark.parametrize(("scene", "kind"), CASES)
def test_limit_rejects_a_model_of_another_size(scene, kind):
    limit = LIMITS[kind](load(scene))
    other = load(OTHER_NV[scene])
    with pytest.raises(qpik.InvalidValueError, match=f"nv={other.nv}"):
        limit.bind(other)
    with pytest.raises(qpik.InvalidValueError, match="built for"):
        qpik.build_problem(qpik.Configuration(other), [], 0.0, [limit], 0.01)


def promise_violation(limit, cfg, prev, qdot, dt):
    """How far a command inside the box breaks the limit's promise (≤ 0: kept)."""
    if limit.kind is BoxKind.VELOCITY:
        return np.max(np.abs(qdot) - limit.limits)
    if limit.kind is BoxKind.ACCELERATION:
        return np.max(np.abs(qdot - prev) - limit.limits * dt)
    q_next = cfg.integrate(qdot, dt)[limit.qpos_indices]
    return max(np.max(limit.q_min - q_next, initial=0), np.max(q_next - limit.q_max, initial=0))


@pytest.mark.parametrize(("scene", "kind"), CASES)
def test_every_command_inside_the_box_keeps_the_promise(scene, kind):
    """|qdot| ≤ vmax; |qdot − prev| ≤ a·dt; from inside the (margin-shrunk) range, the
    position after one tick stays inside it — also from exactly on a bound."""
    model = load(scene)
    limit = LIMITS[kind](model)
    cfg = qpik.Configuration(model)
    rng = np.random.default_rng(32)
    for i, (q, prev) in enumerate(states(model, rng, 8)):
        if limit.kind is BoxKind.POSITION and len(limit.qpos_indices):
            j = i % len(limit.qpos_indices)  # one joint on a bound of its shrunk range
            q[limit.qpos_indices[j]] = (limit.q_min if i % 2 else limit.q_max)[j]
        cfg.update(q)
        for dt in (0.002, 0.01):
            box = limit.compute_box(cfg, dt, prev)
            for qdot in commands_in(box, rng):
                assert promise_violation(limit, cfg, prev, qdot, dt) <= 1e-12


@pytest.mark.parametrize("scene", ALL_SCENES)
def test_each_limit_writes_only_the_dofs_it_limits(scene):
    model = load(scene)
    cfg = qpik.Configuration(model, random_q(model, np.random.default_rng(33)))
    named = qpik.VelocityLimit(model, by_name(model)).compute_box(cfg, 0.01, np.zeros(model.nv))
    spans = qpik.configuration.joint_dof_spans(model, list(by_name(model)))
    expected = np.full(model.nv, np.inf)
    for (start, width), v in zip(spans, by_name(model).values()):
        expected[start : start + width] = v
    np.testing.assert_array_equal(named.upper, expected)
    np.testing.assert_array_equal(named.lower, -expected)
    conf = qpik.ConfigurationLimit(model)
    box = conf.compute_box(cfg, 0.01, np.zeros(model.nv))
    free = np.setdiff1d(np.arange(model.nv), conf.dof_indices)
    assert np.all(np.isneginf(box.lower[free])) and np.all(np.isposinf(box.upper[free]))
    assert np.all(np.isfinite(box.lower[conf.dof_indices]))


@pytest.mark.parametrize("scene", ("two_link", "ur5e", "panda"))
def test_configuration_fast_path_equals_reference(scene):
    model = load(scene)
    limit = qpik.ConfigurationLimit(model, gain=0.7, margin=0.02)
    assert limit._dense  # the shipped arms take the fast path
    cfg = qpik.Configuration(model)
    rng = np.random.default_rng(34)
    for q, prev in states(model, rng, 10, outside=True):
        cfg.update(q)
        for dt in (0.002, 0.01, 0.002):  # dt changes: the cached g/dt products follow
            fast = limit.compute_box(cfg, dt, prev)
            plain = limit._plain_box(cfg, limit.gain / dt)
            np.testing.assert_allclose(fast.lower, plain.lower, rtol=1e-13, atol=1e-12)
            np.testing.assert_allclose(fast.upper, plain.upper, rtol=1e-13, atol=1e-12)


@pytest.mark.parametrize("bad", [0.0, 1.5, float("nan"), True, "0.5", np.array([0.5, 0.6])])
def test_a_configuration_gain_set_later_is_checked_as_at_construction(bad):
    limit = qpik.ConfigurationLimit(qpik.scenes.load("ur5e"), gain=0.7)
    with pytest.raises(qpik.InvalidValueError, match="gain"):
        limit.gain = bad
    assert limit.gain == 0.7
    limit.gain = np.float32(0.25)  # any real number in (0, 1], kept as a float
    assert type(limit.gain) is float and limit.gain == 0.25


def test_new_range_arrays_are_read_by_the_next_box(monkeypatch):
    """Bounds set as new arrays (a narrower range) are read by the next tick on both
    paths: the fast path's scaled bounds are made again, the compiled plan again."""
    from helpers import use_path

    boxes = []
    for pure in (False, True):
        use_path(monkeypatch, pure)
        model = load("ur5e")
        cfg = qpik.Configuration.from_keyframe(model, "home")
        limit = qpik.ConfigurationLimit(model, gain=0.5)
        task = qpik.FrameTask("attachment_site", gain=10.0)
        task.set_target_from_configuration(cfg)
        solver = qpik.Solver([task], [limit])
        solver.solve(cfg, 0.01)
        limit.q_min, limit.q_max = cfg.q - 0.01, cfg.q + 0.02
        solver.solve(cfg, 0.01)
        boxes.append((solver.problem.lower.copy(), solver.problem.upper.copy()))
        np.testing.assert_allclose(boxes[-1][0], -0.5, rtol=0, atol=1e-12)
        np.testing.assert_allclose(boxes[-1][1], 1.0, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(boxes[0][0], boxes[1][0])


def test_range_bounds_are_copied_read_only_and_checked():
    model = load("ur5e")
    limit = qpik.ConfigurationLimit(model)
    mine = np.full(model.nv, -1.0)
    limit.q_min = mine
    mine[:] = -3.0  # the limit holds its own copy
    np.testing.assert_array_equal(limit.q_min, -1.0)
    with pytest.raises(ValueError, match="read-only"):
        limit.q_max[0] = 0.0
    for bad in (np.zeros(model.nv + 1), np.full(model.nv, np.nan), "low"):
        with pytest.raises(qpik.InvalidValueError, match="q_min"):
            limit.q_min = bad
    np.testing.assert_array_equal(limit.q_min, -1.0)


def test_velocity_limit_by_name_accepts_a_free_joint():
    model = load("floating")
    lim = qpik.VelocityLimit(model, {"root": 3.0, "j1": 1.0})
    np.testing.assert_array_equal(lim.limits, [3, 3, 3, 3, 3, 3, 1, np.inf])
    with pytest.raises(qpik.InvalidJointError, match="root"):
        qpik.VelocityLimit(model, {"base": 1.0})  # a body, not a joint: valid names listed


# -- handling: priority, intersection, clip, scale -------------------------------------


def box(lo, hi, kind):
    return Box(np.asarray(lo, float), np.asarray(hi, float), kind)


def out(n):
    return np.full(n, 7.0), np.full(n, -7.0)  # garbage: intersect must overwrite it


def test_intersect_velocity_wins_over_a_position_box_outside_it():
    vel = box([-1, -1], [1, 1], BoxKind.VELOCITY)
    above = box([2, -5], [3, -4], BoxKind.POSITION)  # joint 0 above, joint 1 below
    lo, hi = out(2)
    handling.intersect([vel, above], lo, hi)
    np.testing.assert_array_equal(lo, [1, -1])  # the nearest edge of the speed box
    np.testing.assert_array_equal(hi, [1, -1])
    acc = box([-9, -9], [9, 0.5], BoxKind.ACCELERATION)
    handling.intersect([vel, acc], lo, hi)  # acceleration never widens the speed box
    np.testing.assert_array_equal(lo, [-1, -1])
    np.testing.assert_array_equal(hi, [1, 0.5])


def test_intersect_single_box_and_no_box():
    b = box([-1, 0], [2, 3], BoxKind.POSITION)
    lo, hi = out(2)
    handling.intersect([b], lo, hi)
    np.testing.assert_array_equal(lo, b.lower)
    np.testing.assert_array_equal(hi, b.upper)
    lo[:] = 99.0  # a copy: the box is untouched
    np.testing.assert_array_equal(b.lower, [-1, 0])
    handling.intersect([], lo, hi)
    assert np.all(np.isneginf(lo)) and np.all(np.isposinf(hi))


def test_intersect_priority_rule_on_random_boxes():
    rng = np.random.default_rng(35)
    n = 5
    for _ in range(300):
        boxes = []
        for kind in sorted(rng.choice(list(BoxKind), size=rng.integers(1, 5))):
            a, b = rng.normal(scale=2.0, size=(2, n))
            lower, upper = np.minimum(a, b), np.maximum(a, b)
            lower[rng.random(n) < 0.2] = -np.inf
            upper[rng.random(n) < 0.2] = np.inf
            boxes.append(Box(lower, upper, BoxKind(kind)))
        lo, hi = out(n)
        handling.intersect(boxes, lo, hi)
        assert np.all(lo <= hi)
        # Inside every prefix's result, hence inside the highest-priority box.
        for k in range(1, len(boxes) + 1):
            plo, phi = out(n)
            handling.intersect(boxes[:k], plo, phi)
            assert np.all(plo <= lo) and np.all(hi <= phi)
        assert np.all(boxes[0].lower <= lo) and np.all(hi <= boxes[0].upper)
        # Where the boxes overlap, the result is their plain intersection.
        plain_lo = np.max([b.lower for b in boxes], axis=0)
        plain_hi = np.min([b.upper for b in boxes], axis=0)
        overlap = plain_lo <= plain_hi
        np.testing.assert_array_equal(lo[overlap], plain_lo[overlap])
        np.testing.assert_array_equal(hi[overlap], plain_hi[overlap])


def test_by_priority_orders_by_kind_and_is_stable():
    model = load("ur5e")
    limits = [
        qpik.AccelerationLimit(model, 1.0),
        qpik.VelocityLimit(model, 1.0),
        qpik.ConfigurationLimit(model),
        qpik.VelocityLimit(model, 2.0),
        qpik.AccelerationLimit(model, 2.0),
    ]
    for order in itertools.permutations(limits):
        ranked = handling.by_priority(order)
        assert [lim.kind for lim in ranked] == sorted(lim.kind for lim in limits)
        for kind in BoxKind:  # equal kinds keep the order given
            assert [x for x in ranked if x.kind is kind] == [x for x in order if x.kind is kind]
    assert [k.name for k in sorted(BoxKind)] == ["VELOCITY", "POSITION", "ACCELERATION"]


def random_box(rng, n, zero_inside):
    a, b = rng.normal(size=(2, n))
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    if zero_inside:
        lo, hi = np.minimum(lo, 0.0), np.maximum(hi, 0.0)
    return lo, hi


def test_clip_properties():
    rng = np.random.default_rng(36)
    for _ in range(200):
        lo, hi = random_box(rng, 6, zero_inside=False)
        x = rng.normal(scale=2.0, size=6)
        y = handling.clip(x, lo, hi)
        assert handling.inside(y, lo, hi)
        np.testing.assert_array_equal(y, np.clip(x, lo, hi))
        fits = (lo <= x) & (x <= hi)
        np.testing.assert_array_equal(y[fits], x[fits])  # joints inside are untouched
        np.testing.assert_array_equal(handling.clip(y, lo, hi), y)
        assert handling.inside(x, lo, hi) == bool(fits.all())


def test_scale_keeps_the_direction_when_zero_is_inside():
    rng = np.random.default_rng(37)
    for _ in range(300):
        lo, hi = random_box(rng, 6, zero_inside=True)
        x = rng.normal(scale=2.0, size=6)
        y, changed = handling.scale(x, lo, hi)
        assert handling.inside(y, lo, hi)
        alpha = np.max(np.abs(y)) / np.max(np.abs(x))
        np.testing.assert_allclose(y, alpha * x, rtol=0, atol=1e-12)
        assert 0.0 <= alpha <= 1.0
        if handling.inside(x, lo, hi):
            assert not changed
            np.testing.assert_array_equal(y, x)
        else:  # the largest α: some joint ends on its bound
            assert changed and alpha < 1.0
            assert np.any(np.isclose(y, lo, rtol=0, atol=1e-12) | np.isclose(y, hi, atol=1e-12))


def test_scale_clips_joints_whose_box_excludes_zero():
    lo, hi = np.array([-1.0, 0.5]), np.array([1.0, 2.0])  # joint 1 must move up
    y, changed = handling.scale(np.array([4.0, 0.0]), lo, hi)
    assert changed and handling.inside(y, lo, hi)
    np.testing.assert_array_equal(y, [1.0, 0.5])
    rng = np.random.default_rng(38)
    for _ in range(200):
        lo, hi = random_box(rng, 6, zero_inside=False)
        y, changed = handling.scale(rng.normal(scale=2.0, size=6), lo, hi)
        assert handling.inside(y, lo, hi)


# -- closed loop -----------------------------------------------------------------------


@pytest.mark.parametrize("name", ("two_link", "ur5e", "panda"))
@pytest.mark.parametrize(
    ("mode", "backend"),
    [
        ("qp", "daqp"),
        ("qp", "osqp"),
        ("qp", "proxqp"),
        pytest.param("qp", "quadprog", marks=needs("quadprog")),
        ("clip", "daqp"),
        ("scale", "daqp"),
    ],
)
def test_limits_hold_over_long_random_runs(name, mode, backend):
    model = qpik.scenes.load(name)
    rng = np.random.default_rng(20)
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask(
        SITE[name], orientation_cost=0.0 if name == "two_link" else 0.3, gain=20.0
    )
    vel = qpik.VelocityLimit(model)
    limits = [vel, qpik.ConfigurationLimit(model, gain=0.95)]
    solver = qpik.Solver([task], limits, damping=0.01, backend=backend, limit_mode=mode)
    dt, worst_q, worst_v = 0.01, 0.0, 0.0
    lo, hi = model.jnt_range.T
    for k in range(600):
        if k % 40 == 0:  # targets anywhere, reachable or not: limits get hit
            T = pose_matrix(rng.uniform(-1.2, 1.2, 3), random_rotation(rng).as_matrix())
            if name == "two_link":
                T = pose_matrix(np.r_[rng.uniform(-2.2, 2.2, 2), 0.0])
            task.set_target(T)
        sol = solver.solve(cfg, dt)
        assert np.all(np.isfinite(sol.qdot)) and sol.status in (
            "optimal",
            "inaccurate",
            "clipped",
            "scaled",
        )
        worst_v = max(worst_v, np.max(np.abs(sol.qdot) - vel.limits))
        cfg.integrate_inplace(sol.qdot, dt)
        worst_q = max(worst_q, np.max(lo - cfg.q), np.max(cfg.q - hi))
    assert worst_q <= 1e-9 and worst_v <= 1e-9


def test_configuration_limit_brings_joint_back_at_speed_limit():
    model = qpik.scenes.load("panda")
    q = model.key_qpos[0].copy()
    q[3] = 0.3  # joint4 range is [-3.0718, -0.0698]: 0.37 rad outside
    cfg = qpik.Configuration(model, q)
    posture = qpik.PostureTask(model, 1.0)
    posture.set_target(q)  # the task wants to stay outside
    vel = qpik.VelocityLimit(model)
    solver = qpik.Solver([posture], [qpik.ConfigurationLimit(model), vel])
    dt = 0.01
    sol = solver.solve(cfg, dt)
    assert sol.qdot[3] == pytest.approx(-vel.limits[3])  # back, at the speed limit
    assert sol.at_velocity_limit[3]
    for _ in range(100):
        sol = solver.solve(cfg, dt)
        assert abs(sol.qdot[3]) <= vel.limits[3] + 1e-12
        cfg.integrate_inplace(sol.qdot, dt)
    assert -3.0718 <= cfg.q[3] <= -0.0698


def test_acceleration_limit_bounds_the_change_of_command():
    model = qpik.scenes.load("ur5e")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask("attachment_site", orientation_cost=0.0, gain=10.0)
    task.set_target(pose_matrix([0.3, 0.3, 0.3]))
    acc = qpik.AccelerationLimit(
        model, {"shoulder_pan_joint": 5.0, "elbow_joint": 5.0, "wrist_1_joint": 5.0}
    )
    acc_all = qpik.AccelerationLimit(model, 8.0)
    solver = qpik.Solver([task], [qpik.VelocityLimit(model), acc, acc_all], damping=0.01)
    dt, prev = 0.01, np.zeros(6)
    a = np.minimum(np.where(np.isinf(acc.limits), np.inf, acc.limits), 8.0)
    bound = False
    for _ in range(200):
        sol = solver.solve(cfg, dt)
        assert np.all(np.abs(sol.qdot - prev) <= a * dt + 1e-9)
        bound |= bool(np.any(np.abs(sol.qdot - prev) >= a * dt - 1e-9))
        prev = sol.qdot
        cfg.integrate_inplace(sol.qdot, dt)
    assert bound  # the limit was reached, so the check above was not vacuous
    # After reset the previous command is zero again: the first step is ≤ a·dt from 0.
    solver.reset()
    sol = solver.solve(cfg, dt)
    assert np.all(np.abs(sol.qdot) <= a * dt + 1e-9)


def test_intersect_writes_into_its_own_bounds_safely():
    """With three boxes the second clip reads the bounds it writes (``lower``/``upper``
    are the running intersection): the answer equals the rule on fresh arrays."""
    from qpik.limits import handling
    from qpik.limits.base import Box, BoxKind

    rng = np.random.default_rng(0)
    for _ in range(50):
        boxes = []
        for _ in range(3):
            lo = rng.normal(size=7) - 1.0
            boxes.append(Box(lo, lo + rng.uniform(0.0, 2.0, size=7), BoxKind.VELOCITY))
        lower, upper = np.empty(7), np.empty(7)
        handling.intersect(boxes, lower, upper)
        lo, hi = boxes[0].lower.copy(), boxes[0].upper.copy()
        for box in boxes[1:]:
            hi_new = np.minimum(np.maximum(box.upper, lo), hi)
            lo = np.minimum(np.maximum(box.lower, lo), hi_new)
            hi = hi_new
        np.testing.assert_array_equal(lower, lo)
        np.testing.assert_array_equal(upper, hi)
        assert np.all(lower <= upper)


def test_velocity_limits_are_read_only():
    """The speed box is built once from the limits: they cannot be changed after (in
    place or by a new array), so no path reads other numbers than another."""
    model = qpik.scenes.load("ur5e")
    limit = qpik.VelocityLimit(model, 0.5)
    with pytest.raises(AttributeError):
        limit.limits = np.full(model.nv, 2.0)
    with pytest.raises(ValueError, match="read-only"):
        limit.limits[0] = 2.0
    np.testing.assert_array_equal(limit.limits, np.full(model.nv, 0.5))

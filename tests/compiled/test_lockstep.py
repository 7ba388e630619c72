"""BatchSolver's compiled lockstep against its batched NumPy reference: every member's
command, status, box and monitored rows; the reference by name where it stops."""

from __future__ import annotations

import numpy as np
import pytest

import qpik

from helpers import use_path

pytestmark = pytest.mark.skipif(not qpik.compiled.enabled(), reason="the compiled path is off")


def _far_task(model):
    """A UR5e tool task, its target 0.4 m from home: the speed limits bind."""
    task = qpik.FrameTask("attachment_site", gain=40.0)
    cfg = qpik.Configuration.from_keyframe(model, "home")
    T = cfg.get_transform_frame_to_world("attachment_site", "site").as_matrix()
    T[:3, 3] += [0.3, 0.2, -0.2]
    task.set_target(T)
    return task


def _members(model, n, spread, seed=0):
    home = qpik.configuration.home_qpos(model)
    rng = np.random.default_rng(seed)
    lo, hi = model.jnt_range.T
    return np.clip(home + spread * rng.uniform(-1, 1, (n, model.nq)) * (hi - lo) / 2, lo, hi)


def _solve(scene, monkeypatch, pure, mode="qp", spread=0.3, per_member=False, position=False):
    use_path(monkeypatch, pure)
    model = qpik.scenes.load(scene)
    facts = qpik.scenes.facts(scene)
    cfg = qpik.Configuration.from_keyframe(model, facts.home_keyframe)
    frame = (facts.tool_frame, facts.tool_frame_type)
    task = qpik.FrameTask(*frame, gain=40.0, orientation_cost=0.0 if position else [1, 0.5, 1])
    T = cfg.get_transform_frame_to_world(*frame).as_matrix()
    T[:3, 3] += [0.3, 0.2, -0.2]  # far: the speed limits bind
    task.set_target(T, velocity=np.array([0.0, 0.1, 0.0, 0.0, 0.0, 0.2]))
    posture = qpik.PostureTask(model, cost=1e-2, gain=10.0)
    posture.set_target(qpik.configuration.home_qpos(model))
    limits = [qpik.ConfigurationLimit(model, gain=0.5), qpik.VelocityLimit(model)]
    solver = qpik.BatchSolver(model, [posture, task], limits, damping=0.02, limit_mode=mode)
    assert (solver.path == "compiled") is not pure, solver.path
    Q = _members(model, 40, spread)
    targets = None
    if per_member:
        targets = np.tile(T, (len(Q), 1, 1))
        targets[:, :3, 3] += np.random.default_rng(1).uniform(-0.1, 0.1, (len(Q), 3))
    return solver.solve(Q, 0.002, targets)


def _assert_same(fast, ref):
    scale = 1.0 + np.abs(ref.qdot).max()
    np.testing.assert_allclose(fast.qdot, ref.qdot, rtol=0, atol=1e-9 * scale)
    np.testing.assert_array_equal(fast.status, ref.status)
    np.testing.assert_array_equal(fast.qp, ref.qp)
    np.testing.assert_allclose(fast.lower, ref.lower, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.upper, ref.upper, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.monitored, ref.monitored, rtol=0, atol=1e-12)


@pytest.mark.parametrize("scene", ["ur5e", "panda"])
@pytest.mark.parametrize("mode", ["qp", "clip", "scale"])
@pytest.mark.parametrize("spread", [0.02, 0.3], ids=["near-home", "spread"])
def test_the_compiled_lockstep_follows_the_reference(scene, mode, spread, monkeypatch):
    fast = _solve(scene, monkeypatch, False, mode, spread)
    ref = _solve(scene, monkeypatch, True, mode, spread)
    _assert_same(fast, ref)
    if mode == "qp":
        assert fast.qp.any()  # the box QP ran


@pytest.mark.parametrize("position", [False, True], ids=["pose", "position"])
def test_per_member_targets(position, monkeypatch):
    fast = _solve("panda", monkeypatch, False, per_member=True, position=position)
    ref = _solve("panda", monkeypatch, True, per_member=True, position=position)
    _assert_same(fast, ref)


def test_what_the_compiled_lockstep_does_not_carry_is_named(monkeypatch):
    monkeypatch.delenv("QPIK_PURE", raising=False)
    model = qpik.scenes.load("ur5e")
    task = qpik.FrameTask("attachment_site")

    class Derived(qpik.VelocityLimit):
        pass

    assert "derived" in qpik.BatchSolver(model, [task], [Derived(model)]).path
    assert "SVD" in qpik.BatchSolver(model, [task], damping=1e-6).path
    monkeypatch.setenv("QPIK_PURE", "1")
    assert qpik.BatchSolver(model, [task]).path.startswith("reference: QPIK_PURE")


def test_a_replaced_posture_target_is_read(monkeypatch):
    monkeypatch.delenv("QPIK_PURE", raising=False)
    model = qpik.scenes.load("panda")
    posture = qpik.PostureTask(model, cost=1.0, gain=10.0)
    posture.set_target(qpik.configuration.home_qpos(model))
    solver = qpik.BatchSolver(model, [posture])
    Q = _members(model, 5, 0.2)
    first = solver.solve(Q, 0.002).qdot
    posture.set_target(qpik.configuration.home_qpos(model) + 0.1)
    second = solver.solve(Q, 0.002).qdot
    monkeypatch.setenv("QPIK_PURE", "1")
    ref = qpik.BatchSolver(model, [posture]).solve(Q, 0.002).qdot
    assert not np.allclose(first, second)
    np.testing.assert_allclose(second, ref, rtol=0, atol=1e-12)


def _two_frames(monkeypatch, pure, n=24):
    use_path(monkeypatch, pure)
    model = qpik.scenes.load("panda")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    tool = qpik.FrameTask("tcp", gain=30.0)
    elbow_body = model.body(model.nbody - 4).name
    elbow = qpik.FrameTask(elbow_body, "body", orientation_cost=0.0, position_cost=0.3)
    elbow.set_target_from_configuration(cfg)
    Q = _members(model, n, 0.2, seed=5)
    T = np.tile(cfg.get_transform_frame_to_world("tcp", "site").as_matrix(), (n, 1, 1))
    T[:, :3, 3] += np.random.default_rng(2).uniform(-0.15, 0.15, (n, 3))
    solver = qpik.BatchSolver(model, [elbow, tool], [qpik.VelocityLimit(model)], damping=0.03)
    return solver.solve(Q, 0.002, {tool: T})


def test_two_frame_tasks_one_with_per_member_targets(monkeypatch):
    _assert_same(_two_frames(monkeypatch, False), _two_frames(monkeypatch, True))


def test_lanes_in_threads_give_the_one_lane_answers(monkeypatch):
    from qpik.batch import compiled_lockstep

    monkeypatch.delenv("QPIK_PURE", raising=False)
    model = qpik.scenes.load("ur5e")
    task = _far_task(model)
    solver = qpik.BatchSolver(
        model, [task], [qpik.VelocityLimit(model), qpik.ConfigurationLimit(model)]
    )
    Q = _members(model, 3 * compiled_lockstep.THREAD_MEMBERS, 0.3)
    results = []
    for lanes in (1, 3):
        solver._compiled = compiled_lockstep.CompiledLockstep(solver, lanes=lanes)
        results.append(solver.solve(Q, 0.002))
    np.testing.assert_array_equal(results[0].qdot, results[1].qdot)
    np.testing.assert_array_equal(results[0].status, results[1].status)
    np.testing.assert_array_equal(results[0].lower, results[1].lower)


def test_a_gain_set_between_ticks_is_the_next_ticks(monkeypatch):
    """The compiled lockstep reads the tasks' gains each tick: a changed gain gives the
    command a BatchSolver made with that gain gives."""
    model = qpik.scenes.load("ur5e")
    rng = np.random.default_rng(5)
    Q = np.array([qpik.sampling.random_configuration(model, rng, 0.3) for _ in range(3)])
    task = qpik.FrameTask("attachment_site", gain=2.0)
    task.set_target_from_configuration(qpik.Configuration(model, Q[0] + 0.05))
    posture = qpik.PostureTask(model, cost=0.01, gain=1.0)
    posture.set_target(Q[1])
    batch = qpik.BatchSolver(model, [task, posture], damping=0.01)
    batch.solve(Q, 0.002)
    task.gain, posture.gain = 7.0, 3.0
    again = batch.solve(Q, 0.002).qdot
    fresh = qpik.BatchSolver(model, [task, posture], damping=0.01).solve(Q, 0.002).qdot
    np.testing.assert_array_equal(again, fresh)


def test_the_tasks_own_target_set_between_ticks_is_read(monkeypatch):
    """Without per-member targets the lockstep reads the frame task's own target where
    it lives: a target set between two ticks is the second tick's."""
    monkeypatch.delenv("QPIK_PURE", raising=False)
    model = qpik.scenes.load("ur5e")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask("attachment_site", gain=40.0)
    T = cfg.get_transform_frame_to_world("attachment_site", "site").as_matrix()
    task.set_target(T)
    solver = qpik.BatchSolver(model, [task], [qpik.VelocityLimit(model)], damping=0.02)
    Q = _members(model, 4, 0.1)
    first = solver.solve(Q, 0.002).qdot
    T[:3, 3] += [0.05, -0.02, 0.03]
    task.set_target(T)
    second = solver.solve(Q, 0.002).qdot
    monkeypatch.setenv("QPIK_PURE", "1")
    ref = qpik.BatchSolver(model, [task], [qpik.VelocityLimit(model)], damping=0.02)
    assert not np.allclose(first, second)
    np.testing.assert_allclose(second, ref.solve(Q, 0.002).qdot, rtol=0, atol=1e-12)


def _poses(n, rng):
    import mujoco

    T = np.tile(np.eye(4), (n, 1, 1))
    for M in T:
        quat, R = rng.normal(size=4), np.empty(9)
        mujoco.mju_quat2Mat(R, quat / np.linalg.norm(quat))
        M[:3, :3], M[:3, 3] = R.reshape(3, 3), rng.uniform(-1, 1, 3)
    return T


def test_the_compiled_pose_check_is_the_references(monkeypatch):
    """``member_poses`` flags the pose ``pose_targets`` names first — a NaN, a bottom
    row off ``0 0 0 1``, a reflection, a rotation off by more than the tolerance — and
    writes the good ones as the kernel reads them; the BatchSolver's error is the
    reference's, word for word."""
    from qpik.batch.rows import pose_targets
    from qpik.compiled.lockstep import member_poses

    rng = np.random.default_rng(4)
    spoil = [
        lambda M: M.__setitem__((0, 3), np.nan),
        lambda M: M.__setitem__((3, 2), 1e-9),
        lambda M: M.__setitem__((3, 3), 1.0 + 1e-12),
        lambda M: M.__setitem__((slice(None, 3), 0), -M[:3, 0]),  # a reflection
        lambda M: M.__setitem__((0, 0), M[0, 0] + 1e-5),  # RᵀR off by ~2e-5
        lambda M: M.__setitem__((1, 1), M[1, 1] + 1e-8),  # within ROTATION_TOL: good
    ]
    for k, bad in enumerate(spoil):
        T = _poses(9, rng)
        bad(T[5])
        targets, rotations = np.zeros((9, 2, 7)), np.zeros((9, 2, 9))
        found = member_poses(T, 1, targets, rotations)
        try:
            pose_targets(T)
            expected = -1
        except qpik.InvalidValueError as e:
            expected = int(str(e).split("[")[1].split("]")[0])
        assert found == expected, k
        if found < 0:
            p_d, R_d = pose_targets(T)
            np.testing.assert_array_equal(targets[:, 1, :3], p_d)
            np.testing.assert_array_equal(rotations[:, 1], R_d.reshape(9, 9))
    model = qpik.scenes.load("ur5e")
    task = qpik.FrameTask("attachment_site")
    T = _poses(3, rng)
    T[2, 3, 0] = 0.5
    messages = []
    for pure in (False, True):
        use_path(monkeypatch, pure)
        solver = qpik.BatchSolver(model, [task])
        with pytest.raises(qpik.InvalidValueError) as e:
            solver.solve(_members(model, 3, 0.1), 0.002, T)
        messages.append(str(e.value))
    assert messages[0] == messages[1] and "targets[2]" in messages[0]


def test_a_limit_gain_set_between_ticks_is_the_next_ticks(monkeypatch):
    """The range limit's gain is read each tick, as the tasks' are."""
    monkeypatch.delenv("QPIK_PURE", raising=False)
    model = qpik.scenes.load("ur5e")
    task = qpik.FrameTask("attachment_site", gain=50.0)
    cfg = qpik.Configuration.from_keyframe(model, "home")
    T = cfg.get_transform_frame_to_world("attachment_site", "site").as_matrix()
    T[:3, 3] += [0.3, 0.2, -0.2]
    task.set_target(T)
    limit = qpik.ConfigurationLimit(model, gain=0.9)
    Q = _members(model, 6, 0.95, seed=3)  # near the ranges: the range boxes bind
    batch = qpik.BatchSolver(model, [task], [limit], damping=0.01)
    first = batch.solve(Q, 0.002).qdot
    limit.gain = 0.05
    again = batch.solve(Q, 0.002).qdot
    fresh = qpik.BatchSolver(model, [task], [limit], damping=0.01).solve(Q, 0.002).qdot
    assert not np.array_equal(first, again)
    np.testing.assert_array_equal(again, fresh)


@pytest.mark.parametrize("pure", [False, True], ids=["compiled", "reference"])
def test_a_bad_pose_is_named_before_a_missing_target(pure, monkeypatch):
    """Both paths check the per-member poses before they ask for the other tasks'
    targets: the same first error."""
    use_path(monkeypatch, pure)
    model = qpik.scenes.load("ur5e")
    task, posture = qpik.FrameTask("attachment_site"), qpik.PostureTask(model, cost=1e-3)
    T = _poses(3, np.random.default_rng(0))
    T[1, 0, 0] = 2.0
    solver = qpik.BatchSolver(model, [task, posture])
    with pytest.raises(qpik.InvalidValueError, match=r"targets\[1\]"):
        solver.solve(_members(model, 3, 0.1), 0.002, T)


@pytest.mark.parametrize("pure", [False, True], ids=["compiled", "reference"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_configuration_is_named_before_a_missing_target(pure, bad, monkeypatch):
    """The compiled kernel checks the configurations first (without per-member
    targets): a NaN or an infinity is named as the reference names it, before a task
    without a target, in one lane and in threads."""
    from qpik.batch import compiled_lockstep

    use_path(monkeypatch, pure)
    model = qpik.scenes.load("ur5e")
    task, posture = qpik.FrameTask("attachment_site"), qpik.PostureTask(model, cost=1e-3)
    for n in (3, 3 * compiled_lockstep.THREAD_MEMBERS):
        Q = _members(model, n, 0.1)
        Q[n - 2, 4] = bad  # in the last lane's members
        with pytest.raises(qpik.InvalidValueError, match="finite"):
            qpik.BatchSolver(model, [task, posture]).solve(Q, 0.002)
        task.set_target(np.eye(4))
        posture.set_target(qpik.configuration.home_qpos(model))
        with pytest.raises(qpik.InvalidValueError, match="finite"):
            qpik.BatchSolver(model, [task, posture]).solve(Q, 0.002)
        task, posture = qpik.FrameTask("attachment_site"), qpik.PostureTask(model, cost=1e-3)


def test_a_packed_answer_reads_as_an_answer(monkeypatch):
    """The compiled path's answer (one array, its fields views made when first read)
    has the reference answer's fields, types and shapes, each read twice the same
    object; an unknown attribute is an AttributeError."""
    fast = _solve("panda", monkeypatch, False)
    ref = _solve("panda", monkeypatch, True)
    for name in ("qdot", "status", "lower", "upper", "qp", "monitored"):
        a, b = getattr(fast, name), getattr(ref, name)
        assert a is getattr(fast, name)
        assert (a.shape, a.dtype, a.flags.c_contiguous) == (b.shape, b.dtype, True), name
    assert all(isinstance(s, qpik.Status) for s in fast.status)
    np.testing.assert_allclose(fast.sigma_min, ref.sigma_min, rtol=1e-9)
    np.testing.assert_array_equal(fast.active_bounds, ref.active_bounds)
    np.testing.assert_array_equal(fast.at_velocity_limit, ref.at_velocity_limit)
    assert "BatchSolution(qdot=array(" in repr(fast)
    with pytest.raises(AttributeError, match="kappa"):
        _ = fast.kappa


@pytest.mark.parametrize("n", [1, 2, 3, 5, 7])
def test_every_field_of_a_few_members_packed_answer_is_the_references(n, monkeypatch):
    """For a few members (the codes' rows padded or not) each field read from the
    packed rows is the reference's, and the rows are those packed_rows counts."""
    from qpik.compiled import lockstep

    model = qpik.scenes.load("panda")
    task = _far_task(model)
    limits = [qpik.ConfigurationLimit(model), qpik.VelocityLimit(model)]
    solvers = []
    for pure in (False, True):
        use_path(monkeypatch, pure)
        solvers.append(qpik.BatchSolver(model, [task], limits, damping=0.02))
    Q = _members(model, n, 0.3)
    fast, ref = (s.solve(Q, 0.002) for s in solvers)
    for name in ("qdot", "lower", "upper", "monitored"):
        np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), atol=1e-9)
    np.testing.assert_array_equal(fast.status, ref.status)
    np.testing.assert_array_equal(fast.qp, ref.qp)
    assert fast.qp.any()  # the box QP's flag read from its row
    compiled = solvers[0]._compiled
    out, _ = compiled.solve(Q, 0.002, compiled.targets({}, n))
    assert out.shape == (lockstep.packed_rows(n, model.nv, compiled.monitored_rows), model.nv)


def test_configurations_in_any_memory_order_give_the_same_answer(monkeypatch):
    monkeypatch.delenv("QPIK_PURE", raising=False)
    model = qpik.scenes.load("ur5e")
    task = qpik.FrameTask("attachment_site", gain=40.0)
    task.set_target(np.eye(4))
    solver = qpik.BatchSolver(model, [task], [qpik.VelocityLimit(model)])
    Q = _members(model, 9, 0.3)
    a = solver.solve(Q, 0.002)
    for other in (np.asfortranarray(Q), np.repeat(Q, 2, axis=0)[::2]):
        assert not other.flags.c_contiguous
        np.testing.assert_array_equal(solver.solve(other, 0.002).qdot, a.qdot)


def test_a_task_without_a_target_stops_the_tick_before_the_kernel(monkeypatch):
    """A posture task with no target has no target buffer the kernel could read: the
    error is raised before the compiled call (after a bad q's, as the reference)."""
    from qpik.batch import compiled_lockstep

    monkeypatch.delenv("QPIK_PURE", raising=False)
    calls = []
    original = compiled_lockstep.CompiledLockstep.solve
    monkeypatch.setattr(
        compiled_lockstep.CompiledLockstep, "solve", lambda *a: calls.append(1) or original(*a)
    )
    model = qpik.scenes.load("ur5e")
    task = qpik.FrameTask("attachment_site")
    task.set_target(np.eye(4))
    solver = qpik.BatchSolver(model, [task, qpik.PostureTask(model, cost=1e-2)])
    Q = _members(model, 4, 0.1)
    with pytest.raises(qpik.TargetNotSetError):
        solver.solve(Q, 0.002)
    Q[2, 1] = np.nan
    with pytest.raises(qpik.InvalidValueError, match="finite"):
        solver.solve(Q, 0.002)
    assert calls == []


@pytest.mark.parametrize("pure", [False, True])
def test_a_target_given_per_member_only_is_needed_at_every_call(pure, monkeypatch):
    """A frame task without a target of its own solves with per-member targets, and a
    call without them still raises; once the task has its own, it needs none."""
    use_path(monkeypatch, pure)
    model = qpik.scenes.load("ur5e")
    task = qpik.FrameTask("attachment_site")
    solver = qpik.BatchSolver(model, [task])
    Q = _members(model, 3, 0.1)
    T = np.tile(np.eye(4), (3, 1, 1))
    for _ in range(2):
        assert solver.solve(Q, 0.002, T).qdot.shape == (3, model.nv)
        with pytest.raises(qpik.TargetNotSetError):
            solver.solve(Q, 0.002)
    task.set_target(np.eye(4))
    np.testing.assert_array_equal(solver.solve(Q, 0.002).qdot, solver.solve(Q, 0.002, T).qdot)


def test_replaced_limit_bounds_are_read(monkeypatch):
    """A range limit's bounds replaced through its setters (the old arrays freed): the
    next compiled tick reads the new ones, as a new BatchSolver does."""
    import gc

    monkeypatch.delenv("QPIK_PURE", raising=False)
    model = qpik.scenes.load("ur5e")
    task = _far_task(model)
    Q = _members(model, 5, 0.2)
    ranges, speed = qpik.ConfigurationLimit(model, gain=0.5), qpik.VelocityLimit(model)
    batch = qpik.BatchSolver(model, [task], [ranges, speed], damping=0.01)
    batch.solve(Q, 0.002)
    ranges.q_max = Q.max(axis=0) + 1e-3
    ranges.q_min = Q.min(axis=0) - 1e-3
    gc.collect()
    _ = [np.full(6, 1e6) for _ in range(2000)]  # the freed arrays' memory, written over
    again = batch.solve(Q, 0.002)
    fresh = qpik.BatchSolver(model, [task], [ranges, speed], damping=0.01).solve(Q, 0.002)
    np.testing.assert_array_equal(again.upper, fresh.upper)
    np.testing.assert_array_equal(again.qdot, fresh.qdot)


def test_read_only_inputs_are_taken_without_a_new_compile(monkeypatch):
    from qpik.compiled import lockstep, pose_target

    monkeypatch.delenv("QPIK_PURE", raising=False)
    model = qpik.scenes.load("ur5e")
    task = qpik.FrameTask("attachment_site", gain=40.0)
    task.set_target(np.eye(4))
    qpik.Solver([task], [qpik.VelocityLimit(model)])  # set_target compiled from now on
    batch = qpik.BatchSolver(model, [task], [qpik.VelocityLimit(model)])
    Q = _members(model, 5, 0.2)
    T = np.tile(np.eye(4), (5, 1, 1))
    T[:, :3, 3] = 0.3
    first = (batch.solve(Q, 0.002).qdot, batch.solve(Q, 0.002, T).qdot)
    kernels = (lockstep.lockstep, lockstep.lockstep_own, lockstep.member_poses,
               pose_target.write_pose)  # fmt: skip
    signatures = [len(f.signatures) for f in kernels]
    for a in (Q, T, T[0]):
        a.setflags(write=False)
    task.set_target(T[0])
    np.testing.assert_array_equal(task._p_d, [0.3, 0.3, 0.3])
    np.testing.assert_array_equal(batch.solve(Q, 0.002, T).qdot, first[1])
    task.set_target(np.eye(4))
    np.testing.assert_array_equal(batch.solve(Q, 0.002).qdot, first[0])
    assert signatures == [len(f.signatures) for f in kernels]

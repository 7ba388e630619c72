"""qpik.follow_path: the per-call kinematic loop's ticks, float for float, on both paths;
its inputs checked before any tick; the Solver's state after it as after that loop."""

from __future__ import annotations

import numpy as np
import pytest

import qpik
from qpik.benchmarks.cases import COLLISION_PAIRS, COLLISION_SETTINGS, moving_target

from helpers import use_path

DT = 0.002


def _setup(scene, kind="", extra=(), task_gain=50.0, posture=False, **options):
    model = qpik.scenes.load(scene)
    facts = qpik.scenes.facts(scene)
    cfg = qpik.Configuration.from_keyframe(model, facts.home_keyframe)
    frame = (facts.tool_frame, facts.tool_frame_type)
    task = qpik.FrameTask(*frame, gain=task_gain, model=model)
    tasks = [task]
    if posture:
        p = qpik.PostureTask(model, cost=1e-2, gain=10.0)
        p.set_target(cfg.q)
        tasks.append(p)
    limits = [qpik.ConfigurationLimit(model), qpik.VelocityLimit(model)]
    for make in extra:
        limits.append(make(model))
    solver = qpik.Solver(tasks, limits, **options)
    T0 = cfg.get_transform_frame_to_world(*frame).as_matrix()
    return cfg, task, solver, T0


def _targets(T0, n, kind=""):
    return np.array([moving_target(T0[:3, 3], T0[:3, :3], k * DT, kind) for k in range(n)])


def _per_call(cfg, task, solver, targets):
    q, qdot, status = [], [], []
    for T in targets:
        task.set_target(T)
        sol = solver.solve_and_integrate(cfg, DT)
        q.append(cfg.q.copy())
        qdot.append(sol.qdot.copy())
        status.append(sol.status)
    return np.array(q), np.array(qdot), status


def _accel(model):
    return qpik.AccelerationLimit(model, np.full(model.nv, 40.0))


def _collide(model):
    return qpik.CollisionAvoidanceLimit(model, COLLISION_PAIRS["ur5e"], **COLLISION_SETTINGS)


CASES = {
    "ur5e": dict(scene="ur5e"),
    "panda-posture": dict(scene="panda", posture=True),
    "acceleration": dict(scene="ur5e", extra=(_accel,)),
    "no-curvature": dict(scene="ur5e", curvature=0.0),
    "clip": dict(scene="panda", limit_mode="clip"),
    "scale": dict(scene="ur5e", limit_mode="scale"),
    "reach": dict(scene="panda", kind="reach"),
    "collide": dict(scene="ur5e", kind="collide", extra=(_collide,)),
}


@pytest.mark.parametrize("pure", [False, True], ids=["compiled", "reference"])
@pytest.mark.parametrize("name", list(CASES))
def test_the_path_is_the_per_call_loop_float_for_float(name, pure, monkeypatch):
    use_path(monkeypatch, pure)
    case = dict(CASES[name])
    scene, kind = case.pop("scene"), case.pop("kind", "")
    n = 700  # the jumps at 0.5 s: the speed limits bind, the box QP solves some ticks
    runs = []
    for _ in range(2):
        cfg, task, solver, T0 = _setup(scene, **case)
        runs.append((cfg, task, solver, _targets(T0, n, kind)))
    cfg, task, solver, targets = runs[0]
    q, qdot, status = _per_call(cfg, task, solver, targets)
    cfg2, task2, solver2, _ = runs[1]
    r = qpik.follow_path(solver2, cfg2, task2, targets, DT)
    np.testing.assert_array_equal(r.q, q)
    np.testing.assert_array_equal(r.qdot, qdot)
    assert r.status == status
    assert r.q.shape == (n, cfg.model.nq) and r.compiled.shape == (n,)
    if pure:
        assert not r.compiled.any()
    elif name == "collide":  # spans, and whole ticks where the rows need the QP
        assert r.compiled.mean() > 0.8 and not r.compiled[1:].all()
    else:
        assert r.compiled[1:].all()
    if name in ("clip", "scale"):
        assert set(status) - {qpik.Status.OPTIMAL}  # the box bound: clipped or scaled
    if name in ("reach", "ur5e"):  # the speed box binds (the box QP's ticks, in spans too)
        vmax = qpik.scenes.velocity_limits(cfg.model)
        assert np.isclose(np.abs(r.qdot), vmax, rtol=0, atol=1e-12).any()
    # Afterwards the two Solvers tick alike: previous command, μ, the QP skip policy.
    np.testing.assert_array_equal(task2.target.as_matrix(), task.target.as_matrix())
    more = _targets(np.eye(4) @ targets[-1], 30, kind)
    a, b = _per_call(cfg, task, solver, more), _per_call(cfg2, task2, solver2, more)
    for x, y in zip(a[:2], b[:2]):
        np.testing.assert_array_equal(x, y)
    if solver.previous_command is not None:
        np.testing.assert_array_equal(solver.previous_command, solver2.previous_command)


def test_the_compiled_path_follows_the_reference(monkeypatch):
    out = []
    for pure in (False, True):
        use_path(monkeypatch, pure)
        cfg, task, solver, T0 = _setup("panda", posture=True)
        out.append(qpik.follow_path(solver, cfg, task, _targets(T0, 600), DT))
    np.testing.assert_allclose(out[0].q, out[1].q, rtol=0, atol=1e-9)
    assert out[0].status == out[1].status


def test_a_path_across_configurations_and_a_replaced_weight(monkeypatch):
    use_path(monkeypatch, False)
    cfg, task, solver, T0 = _setup("ur5e")
    targets = _targets(T0, 200)
    first = qpik.follow_path(solver, cfg, task, targets[:100], DT)
    other = qpik.Configuration(cfg.model, cfg.q)  # another MjData: the plan is rebound
    task.set_position_cost(2.0)  # a replaced weight: the plan is made again
    second = qpik.follow_path(solver, other, task, targets[100:], DT)
    cfg_r, task_r, solver_r, _ = _setup("ur5e")
    q1, _, _ = _per_call(cfg_r, task_r, solver_r, targets[:100])
    other_r = qpik.Configuration(cfg_r.model, cfg_r.q)
    task_r.set_position_cost(2.0)
    q2, _, _ = _per_call(other_r, task_r, solver_r, targets[100:])
    np.testing.assert_array_equal(first.q, q1)
    np.testing.assert_array_equal(second.q, q2)
    assert not second.compiled[0] and second.compiled[1:].all()  # the first re-plans


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (dict(solver="no"), "solver must be a qpik.Solver"),
        (dict(configuration=None), "configuration must be a qpik.Configuration"),
        (dict(task="other"), "task must be one of the Solver's frame tasks"),
        (dict(targets=np.eye(4)), r"targets must be K x 4 x 4 poses \(m\), got shape \(4, 4\)"),
        (dict(targets=np.zeros((0, 4, 4))), "targets must be K x 4 x 4 poses"),
        (dict(targets="bad"), "targets"),
        (dict(bad_pose=3), r"targets\[3\] must be a pose"),
        (dict(dt=0.0), "dt"),
    ],
)
def test_bad_input_is_named_before_any_tick(change, message):
    cfg, task, solver, T0 = _setup("ur5e")
    targets = _targets(T0, 6)
    args = dict(solver=solver, configuration=cfg, task=task, targets=targets, dt=DT)
    if "bad_pose" in change:
        targets[change.pop("bad_pose"), 0, 0] = np.nan
    if change.get("task") == "other":
        change["task"] = qpik.FrameTask("attachment_site", model=cfg.model)
    args.update(change)
    q = cfg.q.copy()
    with pytest.raises(qpik.InvalidValueError, match=message):
        qpik.follow_path(**args)
    np.testing.assert_array_equal(cfg.q, q)
    assert solver.problem is None  # no tick ran


def _pair(scene="ur5e", **options):
    """Two identical set-ups: (cfg, task, solver, T0) each."""
    return _setup(scene, **options), _setup(scene, **options)


def test_a_warm_solver_and_a_twist_set_before_the_path(monkeypatch):
    use_path(monkeypatch, False)
    (cfg, task, solver, T0), (cfg2, task2, solver2, _) = _pair()
    targets = _targets(T0, 150)
    for c, t, s in ((cfg, task, solver), (cfg2, task2, solver2)):  # warm, then a moving target
        t.set_target(T0, velocity=([0.05, 0.0, 0.0], [0.0, 0.0, 0.4]))
        for _ in range(5):
            s.solve_and_integrate(c, DT)
    q, qdot, _ = _per_call(cfg, task, solver, targets)
    r = qpik.follow_path(solver2, cfg2, task2, targets, DT)
    assert r.compiled.all()  # the warm plan: from the first tick on
    np.testing.assert_array_equal(r.q, q)
    np.testing.assert_array_equal(r.qdot, qdot)


def test_spans_stop_at_a_backend_tick_and_resume(monkeypatch):
    use_path(monkeypatch, False)
    (cfg, task, solver, T0), (cfg2, task2, solver2, _) = _pair(backend="osqp")
    targets = _targets(T0, 700)  # the jumps: a QP for osqp (a whole tick), spans between
    q, qdot, status = _per_call(cfg, task, solver, targets)
    r = qpik.follow_path(solver2, cfg2, task2, targets, DT)
    np.testing.assert_array_equal(r.q, q)
    np.testing.assert_array_equal(r.qdot, qdot)
    assert r.status == status
    whole = np.flatnonzero(~r.compiled[1:]) + 1
    assert len(whole) and r.compiled[whole[-1] + 1 :].any() and r.compiled[1 : whole[0]].all()


def test_targets_as_a_list_of_se3_and_a_primary_task(monkeypatch):
    import mink

    use_path(monkeypatch, False)
    cfg, task, solver, T0 = _setup("ur5e")
    targets = _targets(T0, 40)
    a = qpik.follow_path(solver, cfg, task, [mink.SE3.from_matrix(T) for T in targets], DT)
    cfg2, task2, solver2, _ = _setup("ur5e")
    b = qpik.follow_path(solver2, cfg2, task2, list(targets), DT)
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-12)  # SE3 rounds its rotation
    model = cfg.model
    runs = []
    for _ in range(2):
        c = qpik.Configuration.from_keyframe(model, "home")
        t = qpik.FrameTask("attachment_site", position_cost=1.0, orientation_cost=0.0,
                           gain=50.0, model=model)  # fmt: skip
        posture = qpik.PostureTask(model, cost=1e-2)
        posture.set_target(c.q)
        runs.append((c, t, qpik.Solver([posture], [qpik.VelocityLimit(model)], primary=[t])))
    (c, t, s), (c2, t2, s2) = runs
    q, _, _ = _per_call(c, t, s, targets)
    r = qpik.follow_path(s2, c2, t2, targets, DT)
    np.testing.assert_array_equal(r.q, q)


def test_targets_with_their_twists(monkeypatch):
    use_path(monkeypatch, False)
    (cfg, task, solver, T0), (cfg2, task2, solver2, _) = _pair(task_gain=10.0)
    n = 400
    t = np.arange(n) * DT
    targets = np.tile(T0, (n, 1, 1))
    targets[:, 0, 3] += 0.1 * (np.cos(np.pi * t) - 1.0)
    targets[:, 1, 3] += 0.1 * np.sin(np.pi * t)
    V = np.zeros((n, 6))
    V[:, 0], V[:, 1] = -0.1 * np.pi * np.sin(np.pi * t), 0.1 * np.pi * np.cos(np.pi * t)
    V[100:200, 5] = 0.2  # an angular feedforward on some ticks only
    q = []
    for T, v in zip(targets, V):
        task.set_target(T, velocity=v)
        solver.solve_and_integrate(cfg, DT)
        q.append(cfg.q.copy())
    r = qpik.follow_path(solver2, cfg2, task2, targets, DT, velocities=V)
    assert r.compiled[1:].all()
    np.testing.assert_array_equal(r.q, np.array(q))
    with pytest.raises(
        qpik.InvalidValueError, match=r"velocities must be K x 6 .* got shape \(3, 6\)"
    ):
        qpik.follow_path(solver2, cfg2, task2, targets, DT, velocities=V[:3])
    V[7, 2] = np.inf
    with pytest.raises(qpik.InvalidValueError, match=r"velocities\[7\] must be finite"):
        qpik.follow_path(solver2, cfg2, task2, targets, DT, velocities=V)


@pytest.mark.parametrize("last", ["with", "without"])
def test_the_feedforward_after_a_path_is_the_one_set_next(last, monkeypatch):
    """A path whose twists start with an angular part and end with or without one, then
    a twist with an angular part set and ticks per call: the rows are those of the
    loop written out (the flag the span left behind is the one the next tick reads)."""
    use_path(monkeypatch, False)
    (cfg, task, solver, T0), (cfg2, task2, solver2, _) = _pair()
    w = np.array([0.0, 0.0, 0.0, 0.3, -0.2, 0.1])
    V = np.zeros((5, 6))
    V[0] = w
    V[-1] = w if last == "with" else 0.0
    targets = np.tile(T0, (5, 1, 1))
    for c, t, s in ((cfg, task, solver), (cfg2, task2, solver2)):
        t.set_target(T0, velocity=w)  # the flag set, read by a tick before the path
        s.solve_and_integrate(c, DT)
    for T, v in zip(targets, V):
        task.set_target(T, velocity=v)
        solver.solve_and_integrate(cfg, DT)
    r = qpik.follow_path(solver2, cfg2, task2, targets, DT, velocities=V)
    assert r.compiled[1:].all()
    T1 = T0.copy()
    T1[:3, 3] += [0.01, 0.0, 0.0]
    for twist in (w, np.zeros(6), w):
        for c, t, s in ((cfg, task, solver), (cfg2, task2, solver2)):
            t.set_target(T1, velocity=twist)
            s.solve_and_integrate(c, DT)
        np.testing.assert_array_equal(solver2.problem.b, solver.problem.b)
        np.testing.assert_array_equal(cfg2.q, cfg.q)


def test_twists_to_the_second_of_two_frame_tasks(monkeypatch):
    use_path(monkeypatch, False)
    model = qpik.scenes.load("panda")
    runs = []
    for _ in range(2):
        cfg = qpik.Configuration.from_keyframe(model, "home")
        posture = qpik.PostureTask(model, cost=1e-2)
        posture.set_target(cfg.q)
        elbow = qpik.FrameTask("link4", "body", position_cost=0.1, orientation_cost=0.1,
                               gain=5.0, model=model)  # fmt: skip
        elbow.set_target_from_configuration(cfg)
        elbow.set_target(elbow.target.as_matrix(), velocity=[0, 0, 0, 0.0, 0.0, 0.3])
        hand = qpik.FrameTask("attachment_site", gain=10.0, model=model)
        limits = [qpik.ConfigurationLimit(model), qpik.VelocityLimit(model)]
        runs.append((cfg, hand, qpik.Solver([posture, elbow, hand], limits, damping=0.01)))
    (cfg, hand, solver), (cfg2, hand2, solver2) = runs
    T0 = cfg.get_transform_frame_to_world("attachment_site", "site").as_matrix()
    targets = _targets(T0, 300)
    V = np.zeros((300, 6))
    V[:, 3:] = 0.4 * np.sin(np.arange(300)[:, None] * 0.05 + np.arange(3))  # ω varies
    V[150:170, 3:] = 0.0  # and stops: the flag off, then on again (the elbow's stays on)
    q, qdot, status = [], [], []
    for T, v in zip(targets, V):
        hand.set_target(T, velocity=v)
        sol = solver.solve_and_integrate(cfg, DT)
        q.append(cfg.q.copy())
        qdot.append(sol.qdot.copy())
        status.append(sol.status)
    r = qpik.follow_path(solver2, cfg2, hand2, targets, DT, velocities=V)
    assert r.compiled[1:].all()
    np.testing.assert_array_equal(r.q, np.array(q))
    np.testing.assert_array_equal(r.qdot, np.array(qdot))
    assert r.status == status
    np.testing.assert_array_equal(hand2.target_velocity, hand.target_velocity)

"""The compiled tick against the NumPy reference: the same problems, the same commands
and trajectories, the same errors, and the reference where the compiled code stops."""

from __future__ import annotations

import itertools

import mujoco
import numpy as np
import pytest

import qpik
from qpik.benchmarks.cases import COLLISION_PAIRS, COLLISION_SETTINGS, moving_target

from helpers import use_path

pytestmark = pytest.mark.skipif(not qpik.compiled.enabled(), reason="the compiled path is off")

DT = 0.002


def _frame(name: str) -> tuple[str, str]:
    facts = qpik.scenes.facts(name)
    return facts.tool_frame, facts.tool_frame_type


def _setups():
    """(scene, make(model) -> (tasks, limits, options)) of the common case's variety."""

    def pose(model, name):
        return (
            [qpik.FrameTask(*_frame(name), gain=50.0)],
            [
                qpik.ConfigurationLimit(model),
                qpik.VelocityLimit(model),
            ],
            {},
        )

    def posture_accel(model, name):
        posture = qpik.PostureTask(model, cost=1e-2, gain=20.0)
        posture.set_target(qpik.configuration.home_qpos(model).copy())
        task = qpik.FrameTask(*_frame(name), orientation_cost=0.3, gain=40.0)
        limits = [qpik.VelocityLimit(model), qpik.AccelerationLimit(model, 40.0)]
        return [task, posture], [qpik.ConfigurationLimit(model, gain=0.5, margin=0.05), *limits], {}

    def position_only_weighted(model, name):
        task = qpik.FrameTask(
            *_frame(name), position_cost=[1.0, 2.0, 0.5], orientation_cost=0.0, gain=30.0
        )
        return (
            [task, qpik.DampingTask(model, 0.02)],
            [qpik.VelocityLimit(model, 0.5)],
            {"damping": 0.0},
        )

    def clip(model, name):
        tasks, limits, _ = pose(model, name)
        return tasks, limits, {"limit_mode": "clip"}

    def scale(model, name):
        tasks, limits, _ = posture_accel(model, name)
        return tasks, limits, {"limit_mode": "scale", "damping": 0.05}

    def body_frame_two_tasks(model, name):
        body = model.body(model.nbody - 1).name
        first = qpik.FrameTask(
            body, "body", position_cost=1.0, orientation_cost=[0.0, 1.0, 1.0], gain=20.0
        )
        second = qpik.FrameTask(*_frame(name), orientation_cost=0.0, gain=10.0)
        return [first, second], [qpik.VelocityLimit(model, 0.8), qpik.ConfigurationLimit(model)], {}

    def cartesian_speed(model, name):  # a row limit that reads the tick's wish
        speed = qpik.FrameVelocityLimit(*_frame(name), max_linear=0.05, max_angular=0.3)
        return [qpik.FrameTask(*_frame(name), gain=50.0)], [qpik.VelocityLimit(model), speed], {}

    def collide(model, name):  # the circle lowered toward the floor: the rows bind
        pairs = COLLISION_PAIRS[name]
        limit = qpik.CollisionAvoidanceLimit(model, pairs, **COLLISION_SETTINGS)
        tasks, limits, _ = pose(model, name)
        return tasks, [*limits, limit], {"target": "collide"}

    def collide_clip(model, name):  # rows in the limit modes that act joint by joint
        tasks, limits, options = collide(model, name)
        return tasks, limits, {**options, "limit_mode": "clip"}

    def collide_two_limits(model, name):  # two collision limits: the second's rows after
        pairs = COLLISION_PAIRS[name]
        settings = {**COLLISION_SETTINGS, "max_separation_speed": 0.2}
        first = qpik.CollisionAvoidanceLimit(model, pairs[:5], **COLLISION_SETTINGS)
        second = qpik.CollisionAvoidanceLimit(model, pairs[5:], broadphase=False, **settings)
        tasks, limits, _ = pose(model, name)
        return tasks, [first, *limits, second], {"target": "collide"}

    def collide_and_speed(model, name):  # a row limit of another type: rows of their own
        tasks, limits, options = collide(model, name)
        speed = qpik.FrameVelocityLimit(*_frame(name), max_linear=1.0)  # the floor reached
        return tasks, [*limits, speed], options

    def speed_then_collide(model, name):  # a collision limit after another row limit
        tasks, limits, options = collide_and_speed(model, name)
        return tasks, [*limits[:-2], limits[-1], limits[-2]], options

    def collide_and_speed_scale(model, name):  # the same, scaled joint by joint
        tasks, limits, options = collide_and_speed(model, name)
        return tasks, limits, {**options, "limit_mode": "scale"}

    makers = (pose, posture_accel, position_only_weighted, clip, scale, body_frame_two_tasks)
    setups = [(scene, make) for scene in ("ur5e", "panda") for make in (*makers, cartesian_speed)]
    collisions = (collide, collide_clip, collide_two_limits, collide_and_speed,
                  collide_and_speed_scale, speed_then_collide)  # fmt: skip
    return [*setups, *(("ur5e", make) for make in collisions)]


def _run(scene, make, monkeypatch, pure: bool, ticks: int = 300, along=None):
    """Each tick's solution, problem arrays, configuration and rows; the Solver steps its
    own configuration, or — ``along`` — solves at the given configurations, tick by
    tick."""
    use_path(monkeypatch, pure)
    model = qpik.scenes.load(scene)
    cfg = qpik.Configuration.from_keyframe(model, qpik.scenes.facts(scene).home_keyframe)
    tasks, limits, options = make(model, scene)
    kind = options.pop("target", "")
    frames = [t for t in tasks if isinstance(t, qpik.FrameTask)]
    for t in frames:
        t.set_target_from_configuration(cfg)
    starts = [t.target.as_matrix() for t in frames]
    solver = qpik.Solver(tasks, limits, **options)
    assert (solver.path == "compiled") is not pure, solver.path
    out = []
    for k in range(ticks):
        for t, T0 in zip(frames, starts):
            T = moving_target(T0[:3, 3], T0[:3, :3], k * DT, kind)
            t.set_target(T, velocity=np.r_[0.0, 0.05, 0.0, 0.0, 0.0, 0.1] if k % 7 else None)
        if along is not None:
            cfg.update(along[k])
        sol = solver.solve(cfg, DT)
        P = solver.problem
        live = sum(len(x.live_rows()) for x in limits if type(x) is qpik.CollisionAvoidanceLimit)
        rows = (P.G.copy(), P.h.copy(), None if P.live is None else sorted(P.live), live)
        out.append(
            (sol, P.A.copy(), P.b.copy(), P.lower.copy(), P.upper.copy(), cfg.q.copy(), rows)
        )
        cfg.integrate_inplace(sol.qdot, DT)
    return out


@pytest.mark.parametrize(("scene", "make"), _setups(), ids=lambda x: getattr(x, "__name__", x))
def test_the_compiled_tick_follows_the_reference(scene, make, monkeypatch):
    """The compiled Solver's trajectory and every tick's problem and command against the
    reference's. Where collision rows hold the arm against the floor the reference
    solves at the compiled run's configurations instead: there the closed loop grows a
    difference of rounding by about 1.5 a tick (whole trajectories part by ~1e-7 rad
    after 200 ticks on some MuJoCo builds), which is the loop's, not the tick's."""
    fast = _run(scene, make, monkeypatch, pure=False)
    along = [q for *_, q, _ in fast] if "collide" in make.__name__ else None
    ref = _run(scene, make, monkeypatch, pure=True, along=along)
    statuses, backends = set(), set()
    for (s, A, b, lo, hi, q, rows), (r, rA, rb, rlo, rhi, rq, r_rows) in zip(fast, ref):
        np.testing.assert_allclose(q, rq, rtol=0, atol=1e-9)  # the trajectories
        np.testing.assert_allclose(rows[0], r_rows[0], rtol=0, atol=1e-9)  # G, h, live
        np.testing.assert_allclose(rows[1], r_rows[1], rtol=1e-9, atol=1e-9)
        assert rows[2:] == r_rows[2:]  # the problem's live rows, the collision limits' own
        np.testing.assert_allclose(A, rA, rtol=0, atol=1e-12)
        np.testing.assert_allclose(b, rb, rtol=0, atol=1e-9 * (1 + np.abs(rb).max()))
        np.testing.assert_allclose(lo, rlo, rtol=0, atol=1e-9)
        np.testing.assert_allclose(hi, rhi, rtol=0, atol=1e-9)
        scale = 1.0 + np.abs(r.qdot).max()
        np.testing.assert_allclose(s.qdot, r.qdot, rtol=0, atol=1e-9 * scale)
        assert s.status == r.status
        # λ carries the curvature term ½κ dt ‖Aq̇ − b‖, a small residual of rounded sums
        assert s.damping == pytest.approx(r.damping, rel=1e-9, abs=1e-15)
        assert [box.kind for box in s.boxes] == [box.kind for box in r.boxes]
        statuses.add(str(s.status))
        backends.add(s.backend)
    assert statuses  # the runs made commands; which statuses depends on the case
    if make.__name__ in ("collide", "cartesian_speed", "collide_two_limits"):  # QP ticks
        assert "daqp" in backends, backends
    if make.__name__.startswith(("collide", "speed_then")):  # the collision rows bind
        assert any(rows[3] for *_, rows in fast), "no live collision row"


def test_beside_other_row_limits_the_kernel_writes_the_collision_rows(monkeypatch):
    """A Cartesian speed limit beside a collision limit writes its own rows at every
    tick; the collision limit's rows are the kernel's (its Python rows never run on a
    steady plan)."""
    monkeypatch.delenv("QPIK_PURE", raising=False)
    model = qpik.scenes.load("ur5e")
    calls = {"collision": 0, "speed": 0}
    for cls, key in (
        (qpik.CollisionAvoidanceLimit, "collision"),
        (qpik.FrameVelocityLimit, "speed"),
    ):
        original = cls.compute_rows

        def counted(self, *args, original=original, key=key):
            calls[key] += 1
            return original(self, *args)

        monkeypatch.setattr(cls, "compute_rows", counted)
    collision = qpik.CollisionAvoidanceLimit(model, COLLISION_PAIRS["ur5e"], **COLLISION_SETTINGS)
    speed = qpik.FrameVelocityLimit(*_frame("ur5e"), max_linear=1.0)
    task = qpik.FrameTask(*_frame("ur5e"), gain=50.0)
    solver = qpik.Solver([task], [qpik.VelocityLimit(model), collision, speed])
    cfg = qpik.Configuration.from_keyframe(model, "home")
    T0 = cfg.get_transform_frame_to_world(*_frame("ur5e")).as_matrix()
    live = 0
    for k in range(200):
        task.set_target(moving_target(T0[:3, 3], T0[:3, :3], k * DT, "collide"))
        solver.solve_and_integrate(cfg, DT)
        live += len(collision.live_rows())
    assert calls == {"collision": 0, "speed": 200}
    assert live, "no live collision row"


def test_binding_limits_are_met_by_the_certified_box_qp(monkeypatch):
    """A far target at low speed limits: the box binds, the compiled box QP answers,
    with its KKT residual, and its command is daqp's."""
    monkeypatch.delenv("QPIK_PURE", raising=False)
    model = qpik.scenes.load("panda")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask("tcp", gain=50.0)
    T = cfg.get_transform_frame_to_world("tcp", "site").as_matrix()
    T[:3, 3] += [0.2, -0.3, -0.2]
    task.set_target(T)
    solver = qpik.Solver([task], [qpik.VelocityLimit(model, 0.3)], damping=1e-2)
    sol = solver.solve(cfg, DT)
    assert sol.backend == "box_qp" and sol.status == "optimal" and sol.active_bounds.any()
    assert sol.kkt_residual is not None and sol.kkt_residual < 1e-12
    daqp = qpik.backends.make("daqp").solve(solver.problem.copy(), np.zeros(model.nv)).x
    np.testing.assert_allclose(sol.qdot, daqp, rtol=0, atol=1e-10)


def test_the_compiled_box_qp_certifies_a_far_targets_answers():
    """The compiled box QP (up to BOX_QP_PASSES sets) certifies every far-target box
    QP: its answer is DAQP's, and it takes the reference's passes — within
    CLAMPED_PASSES exactly where the reference answers, with its answer — two or
    three on average."""
    from qpik.backends import make
    from qpik.backends.closed_form import CLAMPED_PASSES, solve_clamped, solve_unconstrained
    from qpik.compiled import solve

    from helpers import far_target_problems

    daqp, counts = make("daqp"), []
    for P in far_target_problems(7, 200, 7):
        x = solve_unconstrained(P)
        y, work = np.empty(P.nv), np.empty(2 * P.nv**2 + 4 * P.nv)
        passes = solve.box_qp(P.A, P.b, P.diag, P.lower, P.upper, x, y, work)
        assert passes > 0
        assert solve.kkt_residual(P.A, P.b, P.diag, P.lower, P.upper, y, work) <= 1e-12
        daqp.reset()
        np.testing.assert_allclose(y, daqp.solve(P, x).x, rtol=0, atol=1e-9)
        reference = solve_clamped(P, x)
        assert (reference is not None) == (passes <= CLAMPED_PASSES)
        if reference is not None:
            np.testing.assert_allclose(y, reference, rtol=0, atol=1e-12)
        counts.append(passes)
    assert np.mean(counts) <= 3.0  # measured: 2.71


class _SubclassedLimit(qpik.VelocityLimit):
    """A box limit of a type the kernel does not know (a subclass may change the box)."""


def _mink_posture(model):
    import mink

    task = mink.PostureTask(model, cost=1e-2)
    task.set_target(qpik.configuration.home_qpos(model))
    return qpik.MinkTask(task)


@pytest.mark.parametrize(
    ("change", "why"),
    [
        (lambda m: {"tasks": [_mink_posture(m)]}, "task type MinkTask"),
        (lambda m: {"limits": [_SubclassedLimit(m)]}, "limit type _SubclassedLimit"),
        (lambda m: {"damping": qpik.ManipulabilityDamping(0.05, 1e-3)}, "damping schedule"),
        (lambda m: {"damping": 0.0}, "closed form by SVD"),
        (lambda m: {"always_qp": True}, "always_qp"),
    ],
)
def test_what_the_compiled_tick_does_not_carry_runs_the_reference_by_name(change, why, monkeypatch):
    monkeypatch.delenv("QPIK_PURE", raising=False)
    model = qpik.scenes.load("ur5e")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask("attachment_site")
    task.set_target_from_configuration(cfg)
    parts = {"tasks": [task], "limits": [qpik.VelocityLimit(model)]}
    options = change(model)
    tasks, limits = options.pop("tasks", parts["tasks"]), options.pop("limits", parts["limits"])
    if isinstance(tasks[0], qpik.MinkTask):
        tasks = [task, *tasks]
    solver = qpik.Solver(tasks, limits, **options)
    assert solver.path.startswith("reference: ") and why in solver.path
    assert np.isfinite(solver.solve(cfg, DT).qdot).all()


def test_pure_runs_the_reference_and_a_setter_switches_the_path(monkeypatch):
    model = qpik.scenes.load("ur5e")
    task = qpik.FrameTask("attachment_site")
    monkeypatch.setenv("QPIK_PURE", "1")
    assert qpik.Solver([task]).path == "reference: QPIK_PURE=1 asks for the reference"
    monkeypatch.setenv("QPIK_PURE", "0")
    solver = qpik.Solver([task], [qpik.VelocityLimit(model)])
    assert solver.path == "compiled"
    solver.always_qp = True
    assert solver.path.startswith("reference: always_qp")
    solver.always_qp = False
    solver.limit_mode = "clip"
    assert solver.path == "compiled"
    cfg = qpik.Configuration.from_keyframe(model, "home")
    T = cfg.get_transform_frame_to_world("attachment_site", "site").as_matrix()
    T[:3, 3] += [0.3, 0.0, 0.0]
    task.set_target(T)
    task.gain = 500.0
    assert solver.solve(cfg, DT).status == "clipped"


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")  # the overflow
def test_bad_input_fails_as_on_the_reference_and_changes_nothing(monkeypatch):
    monkeypatch.delenv("QPIK_PURE", raising=False)
    model = qpik.scenes.load("ur5e")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask("attachment_site")
    solver = qpik.Solver([task], [qpik.VelocityLimit(model), qpik.AccelerationLimit(model, 10.0)])
    with pytest.raises(qpik.TargetNotSetError):
        solver.solve(cfg, DT)
    T = cfg.get_transform_frame_to_world("attachment_site", "site").as_matrix()
    T[:3, 3] += [0.05, -0.05, 0.05]
    task.set_target(T)
    twin = qpik.Solver([task], [qpik.VelocityLimit(model), qpik.AccelerationLimit(model, 10.0)])
    expected = twin.solve(cfg, DT).qdot
    q = cfg.q.copy()
    for dt in (0.0, -1.0, float("nan")):
        with pytest.raises(qpik.InvalidValueError):
            solver.solve(cfg, dt)
    with pytest.raises(qpik.InvalidValueError, match="previous_command"):
        solver.previous_command = np.full(model.nv, np.nan)
    np.testing.assert_array_equal(cfg.q, q)  # nothing moved, nothing remembered:
    np.testing.assert_array_equal(solver.solve(cfg, DT).qdot, expected)  # as a fresh one
    assert solver.path == "compiled"
    solver.reset()  # the closed form first (not the QP a binding tick would call next)
    task.gain = 1e308  # the rows overflow: the reference names the non-finite problem
    T = cfg.get_transform_frame_to_world("attachment_site", "site").as_matrix()
    T[:3, 3] += 0.5
    task.set_target(T)
    with pytest.raises(qpik.InvalidValueError, match="non-finite"):
        solver.solve(cfg, DT)
    cfg.data.qpos[0] = np.nan
    with pytest.raises(qpik.InvalidValueError, match="not finite"):
        solver.solve(cfg, DT)


def test_a_new_cost_or_posture_target_is_read_on_the_next_tick(monkeypatch):
    """The compiled tick's tables follow the tasks: weights, kept rows and the posture
    target are read again when they change, as the reference reads them each tick."""
    results = {}
    for pure in (False, True):
        if pure:
            monkeypatch.setenv("QPIK_PURE", "1")
        model = qpik.scenes.load("panda")
        cfg = qpik.Configuration.from_keyframe(model, "home")
        task = qpik.FrameTask("tcp", gain=20.0)
        posture = qpik.PostureTask(model, cost=0.1)
        posture.set_target(cfg.q)
        T = cfg.get_transform_frame_to_world("tcp", "site").as_matrix()
        T[:3, 3] += [0.05, 0.05, -0.05]
        task.set_target(T)
        solver = qpik.Solver([task, posture], [qpik.VelocityLimit(model)])
        out = [solver.solve(cfg, DT).qdot]
        task.set_orientation_cost(0.0)  # fewer rows
        out.append(solver.solve(cfg, DT).qdot)
        task.set_position_cost([1.0, 3.0, 1.0])  # new weights, the same rows
        out.append(solver.solve(cfg, DT).qdot)
        q = cfg.q.copy()
        q[0] += 0.3
        posture.set_target(q)
        out.append(solver.solve(cfg, DT).qdot)
        results[pure] = out
    for fast, ref in zip(results[False], results[True]):
        np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-12)
    assert not np.allclose(results[False][2], results[False][1])


def _counted_plans(monkeypatch) -> list:
    """On the compiled path, a list that grows by one at each plan the tick makes."""
    monkeypatch.delenv("QPIK_PURE", raising=False)
    from qpik.compiled import tick

    plans: list = []
    original = tick.CompiledTick._plan
    monkeypatch.setattr(
        tick.CompiledTick, "_plan", lambda self, c: plans.append(1) or original(self, c)
    )
    return plans


def test_every_gain_set_between_ticks_is_read_by_the_next_tick(monkeypatch):
    """A frame task's and a posture task's K, a range limit's gain and an angular
    feedforward given or dropped: each set between two ticks of a steady plan is in the
    next tick's rows and box, as in the reference's, and no new plan is made."""
    plans = _counted_plans(monkeypatch)
    model = qpik.scenes.load("panda")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    cfg.data.qpos[3] = model.jnt_range[3, 0] + 0.001  # its range box is the tighter one
    cfg.update()
    task, posture = qpik.FrameTask("tcp", gain=20.0), qpik.PostureTask(model, cost=0.1)
    posture.set_target(cfg.q + 0.2)
    T = cfg.get_transform_frame_to_world("tcp", "site").as_matrix()
    T[:3, 3] += [0.03, -0.02, 0.02]
    task.set_target(T)
    ranges = qpik.ConfigurationLimit(model, gain=0.9)
    solver = qpik.Solver([task, posture], [qpik.VelocityLimit(model), ranges])
    reference = qpik.Solver([task, posture], [qpik.VelocityLimit(model), ranges])
    reference._compiled = None  # the reference's tick, on the same parts
    twist = np.array([0.0, 0.0, 0.0, 0.3, -0.2, 0.1])
    changes = [
        lambda: None,
        lambda: setattr(task, "gain", 5.0),
        lambda: setattr(posture, "gain", 3.0),
        lambda: setattr(ranges, "gain", 0.2),
        lambda: task.set_target(T, velocity=twist),
        lambda: task.set_target(T),
    ]
    seen = []
    for change in changes:
        change()
        solver.solve(cfg, DT)
        P = solver.problem.copy()
        reference.solve(cfg, DT)
        R = reference.problem
        for name in ("A", "b", "lower", "upper"):
            np.testing.assert_allclose(getattr(P, name), getattr(R, name), rtol=0, atol=1e-12)
        seen.append((P.b.copy(), P.lower.copy()))
    assert len(plans) == 1
    for (b0, lo0), (b1, lo1) in itertools.pairwise(seen):
        assert not (np.array_equal(b0, b1) and np.array_equal(lo0, lo1))  # each one shows


def test_a_body_of_a_new_mjdata_is_read(monkeypatch):
    """Another MjData of the same model (another Configuration) re-plans the addresses."""
    monkeypatch.delenv("QPIK_PURE", raising=False)
    model = qpik.scenes.load("ur5e")
    a = qpik.Configuration.from_keyframe(model, "home")
    b = qpik.Configuration(model, a.q + 0.1)
    task = qpik.FrameTask("attachment_site")
    task.set_target_from_configuration(a)
    solver = qpik.Solver([task])
    assert np.abs(solver.solve(a, DT).qdot).max() < 1e-9
    moved = solver.solve(b, DT).qdot
    ref = np.zeros(model.nv)
    mujoco.mj_differentiatePos(model, ref, 1.0, b.q, a.q)
    assert np.abs(moved).max() > 0.05 and np.dot(moved, ref) > 0.0


def test_the_tables_are_built_once_for_a_steady_solver(monkeypatch):
    """Targets (a pose's, a posture's) and gains change every tick without a new plan
    (the tables hold the addresses of the tasks' own target buffers)."""
    plans = _counted_plans(monkeypatch)
    model = qpik.scenes.load("panda")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task, posture = qpik.FrameTask("tcp"), qpik.PostureTask(model, cost=1e-2)
    task.set_target_from_configuration(cfg)
    posture.set_target_from_configuration(cfg)
    solver = qpik.Solver(
        [task, posture], [qpik.VelocityLimit(model), qpik.ConfigurationLimit(model)]
    )
    T0 = task.target.as_matrix()
    q0 = cfg.q.copy()
    for k in range(50):
        task.set_target(moving_target(T0[:3, 3], T0[:3, :3], k * DT, ""))
        task.gain = 1.0 + k
        posture.set_target(q0 + 0.001 * k)  # written into the task's own array
        cfg.integrate_inplace(solver.solve(cfg, DT).qdot, DT)
    assert len(plans) == 1


_FREE_BALL = """<mujoco><worldbody><body name="base"><freejoint/><geom size=".05" mass="1"/>
<body name="l1"><joint name="j1" axis="0 0 1" range="-1 1" limited="true"/>
<geom type="capsule" fromto="0 0 0 .3 0 0" size=".02"/>
<body name="l2" pos=".3 0 0"><joint name="j2" type="ball"/>
<geom type="capsule" fromto="0 0 0 .3 0 0" size=".02"/>
<body name="l3" pos=".3 0 0"><joint name="j3" axis="0 1 0" range="-0.5 0.5" limited="true"/>
<geom type="capsule" fromto="0 0 0 .2 0 0" size=".02"/><site name="tip" pos=".2 0 0"/>
</body></body></body></body></worldbody></mujoco>"""


def _scripted(monkeypatch, pure: bool, ticks: int = 200) -> np.ndarray:
    """A Panda run whose parts change between ticks as a script may change them."""
    use_path(monkeypatch, pure)
    model = qpik.scenes.load("panda")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask("tcp", gain=30.0)
    T = cfg.get_transform_frame_to_world("tcp", "site").as_matrix()
    T[:3, 3] += [0.1, -0.1, -0.05]
    task.set_target(T)
    posture = qpik.PostureTask(model, cost=0.05, gain=10.0)
    posture.set_target(cfg.q)
    accel = qpik.AccelerationLimit(model, 30.0)
    solver = qpik.Solver(
        [task, posture], [qpik.VelocityLimit(model), qpik.ConfigurationLimit(model), accel],
        damping=0.05, curvature=2.0,
    )  # fmt: skip
    assert (solver.path == "compiled") is not pure
    q = []
    for k in range(ticks):
        if k == 40:
            accel.limits = np.full(model.nv, 5.0)  # a new array: the box reads it
        if k == 70:
            solver.damping.lam = 0.2
            solver.curvature = 20.0
        if k == 100:
            task.set_orientation_cost(0.0)  # new kept rows
            posture.set_target(cfg.q + 0.05)
        if k == 130:
            solver.damping.lam = 0.0  # the reference's SVD, on both paths
        if k == 160:
            task.gain, posture.gain = 5.0, 40.0
        cfg.integrate_inplace(solver.solve(cfg, DT).qdot, DT)
        q.append(cfg.q.copy())
    return np.array(q)


def test_changes_between_ticks_are_read_as_the_reference_reads_them(monkeypatch):
    """Replaced limit arrays, λ, κ, kept rows, targets and gains set between ticks: the
    compiled tick sees each as the reference does."""
    fast, ref = _scripted(monkeypatch, False), _scripted(monkeypatch, True)
    np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-9)


def _collision_solver(model, pure: bool, monkeypatch):
    """A UR5e tool Solver with the collide bench's collision limit, on either path."""
    use_path(monkeypatch, pure)
    task = qpik.FrameTask(*_frame("ur5e"), gain=40.0)
    limit = qpik.CollisionAvoidanceLimit(model, COLLISION_PAIRS["ur5e"], **COLLISION_SETTINGS)
    solver = qpik.Solver([task], [qpik.VelocityLimit(model), limit])
    assert (solver.path == "compiled") is not pure
    return solver, task, limit


def test_collision_settings_set_between_ticks_are_read_by_the_next_tick(monkeypatch):
    """A tool pulled toward the floor; the collision limit's settings change between
    ticks, and the Solver steps a second configuration now and then. At every tick the
    compiled and the reference Solver solve the same configuration (stepped by the
    compiled command): the same rows, live rows and commands. (A trajectory compared as
    a whole would also carry the loop's own sensitivity where the rows hold the arm
    against the floor, which grows a difference of rounding by about 1.5 a tick.)"""
    model = qpik.scenes.load("ur5e")
    (fast, task, limit), (ref, ref_task, ref_limit) = (
        _collision_solver(model, pure, monkeypatch) for pure in (False, True)
    )
    cfg = qpik.Configuration.from_keyframe(model, "home")
    other = qpik.Configuration.from_keyframe(model, "home")
    T = cfg.get_transform_frame_to_world(*_frame("ur5e")).as_matrix()
    T[2, 3] = 0.02  # below the safety distance: the floor rows bind
    task.set_target(T)
    ref_task.set_target(T)
    backends = set()
    for k in range(240):
        for lim in (limit, ref_limit):
            if k == 60:
                lim.gain, lim.max_separation_speed = 0.3, 0.1
            if k == 100:
                lim.collision_detection_distance = 0.25
                lim.bound_relaxation = 0.01
            if k == 140:
                lim.minimum_distance_from_collisions, lim.broadphase = 0.08, False
        at = [cfg] if k % 50 != 7 else [other, cfg]
        for c in at:
            s, r = fast.solve(c, DT), ref.solve(c, DT)
            np.testing.assert_allclose(s.qdot, r.qdot, rtol=0, atol=1e-9)
            P, R = fast.problem, ref.problem
            np.testing.assert_allclose(P.G, R.G, rtol=0, atol=1e-9)
            np.testing.assert_allclose(P.h, R.h, rtol=1e-9, atol=1e-9)
            assert sorted(P.live) == sorted(R.live)
            backends.add(s.backend)
            c.integrate_inplace(s.qdot, DT)
    assert "daqp" in backends  # the rows bound


def test_free_and_ball_joints_index_qpos_by_its_own_length(monkeypatch):
    """A range box on a model whose qpos is longer than its velocity (nq 13, nv 11)."""
    import mujoco

    runs = []
    for pure in (False, True):
        use_path(monkeypatch, pure)
        model = mujoco.MjModel.from_xml_string(_FREE_BALL)
        cfg = qpik.Configuration(model)
        task = qpik.FrameTask("tip", gain=20.0)
        T = cfg.get_transform_frame_to_world("tip", "site").as_matrix()
        T[:3, 3] += [0.05, 0.1, 0.1]
        task.set_target(T)
        limit = qpik.ConfigurationLimit(model, gain=0.9)
        solver = qpik.Solver([task], [limit, qpik.VelocityLimit(model, 2.0)], damping=0.05)
        assert not limit._dense and (solver.path == "compiled") is not pure
        q = []
        for _ in range(60):
            cfg.integrate_inplace(solver.solve(cfg, DT).qdot, DT)
            q.append(cfg.q.copy())
        runs.append(np.array(q))
    np.testing.assert_allclose(runs[0], runs[1], rtol=0, atol=1e-9)


def test_one_solver_stepping_many_configurations(monkeypatch):
    """The tables follow a new MjData of the same model (a fleet stepped by one Solver):
    each configuration's trajectory is the reference's."""
    runs = []
    for pure in (False, True):
        use_path(monkeypatch, pure)
        model = qpik.scenes.load("panda")
        cfgs = [qpik.Configuration.from_keyframe(model, "home") for _ in range(3)]
        for i, cfg in enumerate(cfgs):
            cfg.update(cfg.q + 0.05 * i)
        task = qpik.FrameTask("tcp", gain=30.0)
        posture = qpik.PostureTask(model, cost=0.05)
        posture.set_target(cfgs[0].q)
        solver = qpik.Solver(
            [task, posture], [qpik.VelocityLimit(model), qpik.ConfigurationLimit(model)]
        )
        out = []
        for k in range(90):
            cfg = cfgs[k % 3]
            T = cfg.get_transform_frame_to_world("tcp", "site").as_matrix()
            T[:3, 3] += [0.01, 0.0, -0.01]
            task.set_target(T)
            cfg.integrate_inplace(solver.solve(cfg, DT).qdot, DT)
            out.append(cfg.q.copy())
        runs.append(np.array(out))
    np.testing.assert_allclose(runs[0], runs[1], rtol=0, atol=1e-9)


_ONE_BODY = """<mujoco><worldbody>
<body name="wrist_3_link"><joint type="hinge"/><geom size=".1" mass="1"/></body>
</worldbody></mujoco>"""


def _bound_elsewhere(monkeypatch, pure: bool, bind_other: bool) -> list[np.ndarray]:
    """Ticks of a body task that, at tick 10, is evaluated on another model (which binds
    it there) while the loop moves to a new MjData of its own model."""
    use_path(monkeypatch, pure)
    other = qpik.Configuration(mujoco.MjModel.from_xml_string(_ONE_BODY))
    model = qpik.scenes.load("ur5e")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask("wrist_3_link", "body", gain=60.0)
    task.set_target_from_configuration(cfg)
    solver = qpik.Solver([task], [qpik.ConfigurationLimit(model), qpik.VelocityLimit(model, 0.4)])
    T = task.target.as_matrix()
    T[0, 3] += 0.05
    out = []
    for k in range(30):
        task.set_target(T)
        if k == 10:
            if bind_other:
                task.compute_error(other)
            data = mujoco.MjData(model)
            data.qpos[:] = cfg.data.qpos
            mujoco.mj_forward(model, data)
            cfg.data = data
        out.append(solver.solve_and_integrate(cfg, DT).qdot)
    return out


def test_a_task_bound_to_another_model_between_ticks_is_bound_back(monkeypatch):
    fast = _bound_elsewhere(monkeypatch, False, True)
    for ref in (
        _bound_elsewhere(monkeypatch, True, True),
        _bound_elsewhere(monkeypatch, False, False),
    ):
        for a, b in zip(fast, ref):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


def test_a_bad_q_on_a_steady_plan_leaves_the_problem_to_the_reference(monkeypatch):
    """The kernel refuses q before it writes D; the problem then says so, and a later
    reference tick on it (always_qp) writes D for its own λ."""
    use_path(monkeypatch, False)
    model = qpik.scenes.load("ur5e")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask(*_frame("ur5e"), gain=60.0)
    task.set_target_from_configuration(cfg)
    solver = qpik.Solver([task], [qpik.VelocityLimit(model, 0.4)])
    T0 = task.target.as_matrix()
    for k in range(20):
        T = T0.copy()
        T[0, 3] += 0.2 * np.sin(0.05 * k)
        task.set_target(T)
        solver.solve_and_integrate(cfg, DT)
    q = cfg.q.copy()
    cfg.data.qpos[0] = np.nan
    with pytest.raises(qpik.InvalidValueError, match="configuration q is not finite"):
        solver.solve(cfg, DT)
    cfg.update(q)
    solver.always_qp = True
    sol = solver.solve(cfg, DT)
    P = solver.problem
    np.testing.assert_array_equal(P.diag, P.layout.diagonal + sol.damping**2)


def test_a_damping_or_curvature_of_another_number_type_compiles_nothing(monkeypatch):
    """λ and κ given as an int or a float32 reach the kernel as floats: its one
    compiled signature serves them (no compile inside a tick)."""
    use_path(monkeypatch, False)
    from qpik.compiled.kernel import kernel

    model = qpik.scenes.load("ur5e")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask(*_frame("ur5e"), gain=10.0)
    task.set_target_from_configuration(cfg)
    solver = qpik.Solver([task], [qpik.VelocityLimit(model)], curvature=0.0)
    solver.solve(cfg, DT)
    signatures = list(kernel.signatures)
    for lam, curvature in ((1, 0), (np.float32(0.1), np.float32(2.0)), (np.int64(1), 3)):
        solver.damping.lam, solver.curvature = lam, curvature
        solver.solve(cfg, DT)
        solver.solve(cfg, DT)
    assert list(kernel.signatures) == signatures


class _Flaky(qpik.limits.rows.RowLimit):
    """A row limit with one unbinding row, that raises while ``fail`` is set."""

    fail = False

    def num_rows(self, model):
        return 1

    def row_names(self):
        return ["flaky"]

    def compute_rows(self, configuration, dt, qdot_prev, G, h):
        if self.fail:
            raise qpik.InvalidValueError("flaky failed")
        G[:], h[:] = 0.0, np.inf


def _fail_once(model, flaky_first, monkeypatch, pure):
    """Ticks toward the floor with a flaky row limit that raises once, on a tick with
    live collision rows: the collision limit's and the problem's state right after the
    raise, and the commands of the ticks after it."""
    use_path(monkeypatch, pure)
    task, flaky = qpik.FrameTask(*_frame("ur5e"), gain=50.0), _Flaky()
    collision = qpik.CollisionAvoidanceLimit(model, COLLISION_PAIRS["ur5e"], **COLLISION_SETTINGS)
    rows = [flaky, collision] if flaky_first else [collision, flaky]
    solver = qpik.Solver([task], [qpik.VelocityLimit(model), *rows])
    cfg = qpik.Configuration.from_keyframe(model, "home")
    T = cfg.get_transform_frame_to_world(*_frame("ur5e")).as_matrix()
    T[2, 3] = 0.02  # toward the floor: the collision rows bind
    task.set_target(T)
    for _ in range(300):
        solver.solve_and_integrate(cfg, DT)
    assert collision.live_rows()
    cfg.integrate_inplace(np.full(model.nv, 0.01), DT)  # this tick's distances are new
    flaky.fail = True
    with pytest.raises(qpik.InvalidValueError, match="flaky failed"):
        solver.solve(cfg, DT)
    flaky.fail = False
    state = (collision.distances.copy(), list(collision.live_rows()), solver.problem.live)
    return state, [solver.solve_and_integrate(cfg, DT).qdot.copy() for _ in range(20)]


@pytest.mark.parametrize("flaky_first", [False, True], ids=["collision-first", "flaky-first"])
def test_a_row_limit_that_raises_leaves_the_state_the_reference_leaves(flaky_first, monkeypatch):
    """Both paths raise the limit's error and leave the collision limit's distances and
    live rows and the problem's live rows alike (the kernel writes collision rows only
    when no other row limit comes first); the ticks after are the same again."""
    model = qpik.scenes.load("ur5e")
    fast, fast_ticks = _fail_once(model, flaky_first, monkeypatch, pure=False)
    ref, ref_ticks = _fail_once(model, flaky_first, monkeypatch, pure=True)
    np.testing.assert_allclose(fast[0], ref[0], rtol=0, atol=1e-12)
    assert fast[1:] == ref[1:]
    np.testing.assert_allclose(fast_ticks, ref_ticks, rtol=0, atol=1e-9)

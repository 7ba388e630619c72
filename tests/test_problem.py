"""build_problem: stateless, the same problem the solver solves, reusable buffers."""

import numpy as np
import pytest

import qpik
from qpik.problem import Layout, build_problem
from qpik.validation import all_finite, short_finite

from helpers import SITE, pose_matrix, random_q


def tool_and_posture(model, rng, cfg):
    tool = qpik.FrameTask(SITE["panda"], position_cost=[1.0, 2.0, 1.0], gain=4.0)
    tool.set_target(pose_matrix(rng.normal(scale=0.5, size=3)))
    posture = qpik.PostureTask(model, 0.05, gain=2.0)
    posture.set_target(random_q(model, rng))
    return [tool, posture, qpik.DampingTask(model, 0.02)]


def test_build_problem_is_what_the_solver_solves(models):
    model, rng = models["panda"], np.random.default_rng(40)
    cfg = qpik.Configuration(model, random_q(model, rng))
    tasks = tool_and_posture(model, rng, cfg)
    limits = [qpik.VelocityLimit(model), qpik.ConfigurationLimit(model)]
    solver = qpik.Solver(tasks, limits, damping=0.03)
    solver.solve(cfg, 0.01)
    P = build_problem(cfg, tasks, 0.03, limits, 0.01)
    S = solver.problem
    for name in ("A", "b", "diag", "lower", "upper"):
        np.testing.assert_array_equal(getattr(P, name), getattr(S, name), err_msg=name)
    assert P.damping == 0.03 and P.G.shape == (0, 7) and P.E.shape == (0, 7)
    # Stacked from the tasks: A = [W J], b = [W v*], D = λ² + damping task.
    tool, posture, _damping = tasks
    np.testing.assert_allclose(P.A[:6], tool.weights[:, None] * tool.compute_jacobian(cfg))
    np.testing.assert_allclose(P.A[6:], 0.05 * np.eye(7))
    np.testing.assert_allclose(P.b[6:], 0.05 * 2.0 * posture.compute_error(cfg))
    np.testing.assert_allclose(P.diag, 0.03**2 + 0.02**2)
    # The box is the priority intersection of the limits' boxes.
    lo = np.maximum(P.boxes[0].lower, P.boxes[1].lower)
    np.testing.assert_allclose(P.lower, np.minimum(lo, P.upper))
    assert [b.kind for b in P.boxes] == [qpik.BoxKind.VELOCITY, qpik.BoxKind.POSITION]


def test_build_problem_changes_no_state_and_reuses_out(models):
    model, rng = models["panda"], np.random.default_rng(41)
    cfg = qpik.Configuration(model, random_q(model, rng))
    q0 = cfg.q.copy()
    tasks = tool_and_posture(model, rng, cfg)
    limits = [qpik.AccelerationLimit(model, 5.0), qpik.VelocityLimit(model)]
    prev = rng.normal(size=7)
    P1 = build_problem(cfg, tasks, 0.01, limits, 0.01, prev)
    P2 = build_problem(cfg, tasks, 0.01, limits, 0.01, prev, out=P1)
    assert P2 is P1  # same lists, same model: written in place
    P3 = build_problem(cfg, tasks, 0.01, limits, 0.01, prev)
    np.testing.assert_array_equal(P3.A, P1.A)
    np.testing.assert_array_equal(P3.lower, P1.lower)
    np.testing.assert_array_equal(cfg.q, q0)
    # The acceleration box sits around the previous command, inside the speed box.
    accel = next(b for b in P1.boxes if b.kind is qpik.BoxKind.ACCELERATION)
    np.testing.assert_allclose(accel.lower, prev - 5.0 * 0.01)
    assert P1.boxes[0].kind is qpik.BoxKind.VELOCITY  # priority order, not given order
    other = build_problem(cfg, tasks[:1], 0.01, limits, 0.01, out=P1)
    assert other is not P1 and other.A.shape == (6, 7)


def test_a_changed_row_count_lays_the_problem_out_again(models):
    model = models["ur5e"]
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask(SITE["ur5e"], orientation_cost=0.0)
    task.set_target_from_configuration(cfg)
    tasks = [task]
    P = build_problem(cfg, tasks, 0.0, [], 0.01)
    task.set_orientation_cost(1.0)
    Q = build_problem(cfg, tasks, 0.0, [], 0.01, out=P)
    assert Q is not P and Q.A.shape == (6, 6)


def test_bad_input_fails_before_anything_is_written(models):
    model = models["ur5e"]
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask(SITE["ur5e"])
    task.set_target_from_configuration(cfg)
    tasks, limits = [task], [qpik.VelocityLimit(model), qpik.AccelerationLimit(model, 5.0)]
    P = build_problem(cfg, tasks, 0.01, limits, 0.01)
    sentinel = {name: np.full_like(getattr(P, name), np.nan) for name in ("A", "b", "lower")}
    for name, value in sentinel.items():
        getattr(P, name)[...] = value  # any write by a failed call would show
    cases = [{"dt": dt} for dt in (0.0, -1.0, np.inf, "0.002", True, None)] + [
        {"previous_command": prev}
        for prev in (np.zeros(5), np.full(6, np.nan), [0.0] * 6, np.zeros(6, dtype=int))
    ]
    for case in cases:
        args = {"dt": 0.01, "previous_command": None, **case}
        with pytest.raises(qpik.InvalidValueError):
            build_problem(cfg, tasks, 0.01, limits, args["dt"], args["previous_command"], out=P)
    for bad_tasks, bad_limits, match in [
        ([object()], limits, "not a qpik task"),
        ([task, task], limits, "twice"),
        (tasks, [object()], "not a qpik limit"),
        (tasks, [*limits, limits[0]], "limit object appears twice"),
        (tasks, [qpik.VelocityLimit(models["panda"])], "nv=7"),
    ]:
        with pytest.raises(qpik.InvalidValueError, match=match):
            build_problem(cfg, bad_tasks, 0.01, bad_limits, 0.01, out=P)
    for name, value in sentinel.items():
        np.testing.assert_array_equal(getattr(P, name), value, err_msg=name)


def test_lists_changed_in_place_are_noticed(models):
    """The layout cache compares the tasks and limits, not only the list objects."""
    model = models["ur5e"]
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask(SITE["ur5e"], gain=50.0)
    task.set_target(pose_matrix(cfg.data.site_xpos[0] + [0.3, 0.0, 0.0]))
    tasks, limits = [task], []
    P = build_problem(cfg, tasks, 0.01, limits, 0.01)
    assert np.all(np.isinf(P.upper))
    limits.append(qpik.VelocityLimit(model, 0.1))
    posture = qpik.PostureTask(model, 0.1)
    posture.set_target_from_configuration(cfg)
    tasks.append(posture)
    Q = build_problem(cfg, tasks, 0.01, limits, 0.01, out=P)
    np.testing.assert_array_equal(Q.upper, 0.1)
    assert Q.A.shape == (12, 6) and Q is not P
    # A Solver's lists cannot change: build a new one for other tasks or limits.
    solver = qpik.Solver(tasks, limits)
    assert solver.tasks == (task, posture) and isinstance(solver.limits, tuple)
    with pytest.raises(AttributeError):
        solver.limits.append(qpik.VelocityLimit(model, 0.2))


def test_general_rows_are_honoured_or_refused_never_ignored(models):
    model = models["ur5e"]
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask(SITE["ur5e"])
    task.set_target(pose_matrix(cfg.data.site_xpos[0] + [0.1, 0.0, 0.0]))
    P = build_problem(cfg, [task], 0.01, [qpik.VelocityLimit(model)], 0.01)
    assert not P.has_rows
    P.G, P.h = np.eye(6)[:1], np.array([-0.1])  # q̇₀ ≤ −0.1
    assert P.has_rows
    for name in ("daqp", "osqp", "proxqp", "qpsolvers:daqp"):
        chain = qpik.backends.chain.BackendChain(qpik.backends.make(name), name)
        answer = chain.solve(P, np.zeros(6))
        assert answer.backend == name and answer.x[0] <= -0.1 + 1e-8
    # A backend that cannot take rows is refused, and daqp answers instead.
    closed = qpik.backends.make("closed_form")
    closed.handles_bounds = True  # as a QP backend without rows would be
    answer = qpik.backends.chain.BackendChain(closed, "closed_form").solve(P, np.zeros(6))
    assert answer.backend == "daqp" and "cannot take general rows" in answer.reason
    assert answer.x[0] <= -0.1 + 1e-12


def test_layout_of_tasks(models):
    model = models["panda"]
    tool = qpik.FrameTask("tcp", orientation_cost=0.0, name="tool")
    posture = qpik.PostureTask(model, [0.1, 0, 0, 0, 0, 0, 0.2], name="posture")
    layout = Layout(model, [tool, qpik.DampingTask(model, 0.1), posture])
    assert layout.m == 5 and layout.row_slices[posture] == slice(3, 5)
    assert layout.singular_tasks == (tool,) and layout.monitored.tolist() == [0, 1, 2]
    np.testing.assert_allclose(layout.diagonal, 0.01)
    with pytest.raises(qpik.InvalidValueError, match="unique"):
        Layout(model, [tool, qpik.FrameTask("tcp", name="tool")])


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
def test_all_finite_has_the_right_meaning():
    """A finite sum is the fast proof; an overflowing sum of finite numbers is finite."""
    for finite in (all_finite, short_finite):  # the reference and the per-tick twin
        assert finite(np.array([1e308, 1e308]))
        assert finite(np.full((3, 3), -1e308))
        assert not finite(np.array([1.0, np.nan]))
        assert not finite(np.array([np.inf, -np.inf]))
        assert not finite(np.array([[0.0, 0.0], [np.inf, 1.0]]))
        assert finite(np.zeros(0))
    model = qpik.scenes.load("two_link")
    cfg = qpik.Configuration(model)
    task = qpik.PostureTask(model, 1.0)
    task.set_target(np.zeros(2))
    cfg.data.qpos[:] = [1e308, 1e308]  # finite, if absurd: not refused as non-finite
    build_problem(cfg, [task], 0.0, [], 0.01)
    cfg.data.qpos[0] = np.nan
    with pytest.raises(qpik.InvalidValueError, match="not finite"):
        build_problem(cfg, [task], 0.0, [], 0.01)


@pytest.mark.parametrize("n", [2, 6, 7])
def test_the_clamped_closed_form_is_the_box_qp_answer_whenever_it_answers(n):
    """solve_clamped returns only the box QP's minimiser (equal to DAQP's to 1e-9, KKT
    residual at rounding), and answers most of them (here, many bounds binding at
    once: 93–100%)."""
    from qpik.backends import make
    from qpik.backends.closed_form import solve_clamped, solve_unconstrained
    from qpik.optimality import kkt_residual
    from qpik.problem import Problem

    rng = np.random.default_rng(n)
    daqp = make("daqp")
    answered = refused = 0
    for _ in range(300):
        P = Problem(6, n)
        P.A[:] = rng.normal(size=(6, n)) * rng.uniform(0.01, 1.0, size=n)
        P.b[:] = rng.normal(size=6) * rng.uniform(0.1, 3.0)
        P.diag[:] = rng.choice([1e-8, 1e-4, 0.1])
        P.lower[:] = -rng.uniform(0.0, 1.0, size=n)
        P.upper[:] = rng.uniform(0.0, 1.0, size=n)
        x = solve_unconstrained(P)
        if np.all((P.lower <= x) & (x <= P.upper)):
            continue
        y = solve_clamped(P, x)
        if y is None:
            refused += 1
            continue
        answered += 1
        daqp.reset()
        ref = daqp.solve(P, x).x
        np.testing.assert_allclose(y, ref, atol=1e-9)
        assert np.all(P.lower <= y) and np.all(y <= P.upper)
        assert kkt_residual(P, y) <= 1e-12
    assert answered >= 0.85 * (answered + refused)  # measured: 93-100% (51-100% one joint a pass)


@pytest.mark.parametrize("nv", [6, 7])
def test_a_far_target_across_the_boxes_is_solved_in_a_few_passes(nv):
    """A far target sends most joints to their speed limits, many to the bound opposite
    the unconstrained answer's: block pivoting with the Newton step finds the box QP's
    answer within CLAMPED_PASSES sets on almost all of them (one joint exchanged a pass
    would on about a third), equal to DAQP's; the batched form answers the same
    members with the same answers."""
    from qpik.backends import make
    from qpik.backends.closed_form import solve_clamped, solve_unconstrained
    from qpik.batch.box_qp import solve_box_batch

    from helpers import far_target_problems

    problems = far_target_problems(nv, 200, nv)
    daqp = make("daqp")
    xs = np.array([solve_unconstrained(P) for P in problems])
    ys = [solve_clamped(P, x) for P, x in zip(problems, xs)]
    for P, x, y in zip(problems, xs, ys):
        if y is not None:
            daqp.reset()
            np.testing.assert_allclose(y, daqp.solve(P, x).x, atol=1e-9)
    answered = np.array([y is not None for y in ys])
    assert answered.mean() >= 0.9  # measured: 0.96-0.97 (0.31-0.33 one joint a pass)
    H = np.array([P.A.T @ P.A + np.diag(P.diag) for P in problems])
    g = np.array([P.b @ P.A for P in problems])
    lower, upper = np.array([P.lower for P in problems]), np.array([P.upper for P in problems])
    batch, solved = solve_box_batch(H, g, lower, upper, xs)
    np.testing.assert_array_equal(solved, answered)
    np.testing.assert_allclose(batch[solved], np.array([y for y in ys if y is not None]),
                               rtol=0, atol=1e-12)  # fmt: skip

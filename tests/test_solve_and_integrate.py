"""One tick and the kinematic step in one call (``Solver.solve_and_integrate``, what a
Controller with a KinematicPlant runs): the floats of ``solve`` then
``integrate_inplace`` on both paths and in every outcome of the compiled tick (the step
inside the compiled call, or after the reference's command step); a failed step gives
the previous command back; a Solution keeps its tick's arrays after the next tick."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import qpik
from qpik.benchmarks.cases import COLLISION_PAIRS, COLLISION_SETTINGS, moving_target

from helpers import use_path

DT = 0.002


def _solver(model, case: str) -> qpik.Solver:
    """A Solver of the case: the box QP binding, clip, scale, the acceleration limit
    (reads the previous command), collision rows (the QP's ticks: the reference's command
    step)."""
    facts = qpik.scenes.facts("ur5e" if model.nv == 6 else "panda")
    task = qpik.FrameTask(facts.tool_frame, facts.tool_frame_type, gain=60.0)
    speeds = None if case == "collide" else 0.4  # the scene's: the arm reaches the floor
    limits: list = [qpik.ConfigurationLimit(model), qpik.VelocityLimit(model, speeds)]
    options: dict = {}
    if case in ("clip", "scale"):
        options["limit_mode"] = case
    if case == "accel":
        limits.append(qpik.AccelerationLimit(model, 30.0))
    if case == "collide":
        limits.append(
            qpik.CollisionAvoidanceLimit(model, COLLISION_PAIRS["ur5e"], **COLLISION_SETTINGS)
        )
    return qpik.Solver([task], limits, **options)


def _run(scene: str, case: str, fused: bool, ticks: int = 250):
    model = qpik.scenes.load(scene)
    cfg = qpik.Configuration.from_keyframe(model, qpik.scenes.facts(scene).home_keyframe)
    solver = _solver(model, case)
    task = solver.tasks[0]
    task.set_target_from_configuration(cfg)
    T0 = task.target.as_matrix()
    out = []
    for k in range(ticks):
        task.set_target(moving_target(T0[:3, 3], T0[:3, :3], k * DT, case))
        if fused:
            sol = solver.solve_and_integrate(cfg, DT)
        else:
            sol = solver.solve(cfg, DT)
            cfg.integrate_inplace(sol.qdot, DT)
        out.append((sol.qdot, str(sol.status), sol.backend, cfg.q.copy(), cfg.data.xpos.copy()))
    return solver, out


CASES = [("ur5e", "qp"), ("ur5e", "clip"), ("panda", "scale"), ("panda", "accel"),
         ("ur5e", "collide")]  # fmt: skip


@pytest.mark.parametrize("pure", [False, True], ids=["compiled", "reference"])
@pytest.mark.parametrize(("scene", "case"), CASES)
def test_the_step_in_the_tick_is_solve_then_integrate_to_the_bit(scene, case, pure, monkeypatch):
    use_path(monkeypatch, pure)
    solver, fused = _run(scene, case, fused=True)
    assert (solver.path == "compiled") is (not pure and qpik.compiled.enabled())
    _, plain = _run(scene, case, fused=False)
    statuses = set()
    for (qdot, status, backend, q, xpos), (rqdot, rstatus, rbackend, rq, rxpos) in zip(
        fused, plain
    ):
        np.testing.assert_array_equal(qdot, rqdot)
        np.testing.assert_array_equal(q, rq)
        np.testing.assert_array_equal(xpos, rxpos)  # the kinematics the next tick reads
        assert (status, backend) == (rstatus, rbackend)
        statuses.add((status, backend))
    if case == "collide":  # the rows bind: the QP's ticks step after the command step
        assert any(b == "daqp" for _, b in statuses), statuses
    elif case in ("clip", "scale"):
        assert (case + "ped" if case == "clip" else "scaled", "closed_form") in statuses
    elif case == "qp":  # the speed limits bind: box QP ticks
        assert any(b != "closed_form" for _, b in statuses), statuses


@pytest.mark.parametrize("pure", [False, True], ids=["compiled", "reference"])
def test_a_controller_with_the_kinematic_plant_runs_the_same_ticks(pure, monkeypatch):
    """The Controller asks for the tick and the step in one call only with the
    KinematicPlant itself; a subclass's apply runs as written, and both agree."""
    use_path(monkeypatch, pure)

    class Counting(qpik.KinematicPlant):
        calls = 0

        def apply(self, configuration, qdot, dt):
            Counting.calls += 1
            super().apply(configuration, qdot, dt)

    runs = []
    for plant in (None, Counting()):
        model = qpik.scenes.load("ur5e")
        cfg = qpik.Configuration.from_keyframe(model, "home")
        solver = _solver(model, "qp")
        solver.tasks[0].set_target_from_configuration(cfg)
        T0 = solver.tasks[0].target.as_matrix()
        ctrl = qpik.Controller(solver, cfg, DT, plant=plant)
        qs = []
        for k in range(100):
            solver.tasks[0].set_target(moving_target(T0[:3, 3], T0[:3, :3], k * DT))
            ctrl.step()
            qs.append(cfg.q.copy())
        runs.append(np.array(qs))
    assert Counting.calls == 100
    np.testing.assert_array_equal(runs[0], runs[1])


_COUPLED = """
<mujoco><worldbody><body><joint name="a" axis="0 0 1" range="-2 2"/><geom size="0.1"/>
  <body pos="0.3 0 0"><joint name="b" axis="0 0 1" range="-2 2"/><geom size="0.1"/>
  <site name="tip" pos="0.3 0 0"/></body></body>
</worldbody><equality><joint joint1="a" joint2="b"/></equality></mujoco>
"""


class _Failing(qpik.Configuration):
    """A configuration whose step fails (as a plant's might)."""

    def integrate_inplace(self, velocity, dt):
        raise RuntimeError("the step failed")


@pytest.mark.parametrize("pure", [False, True], ids=["compiled", "reference"])
def test_a_failed_step_gives_the_previous_command_back(pure, monkeypatch):
    """A model with equality constraints steps by ``integrate_inplace`` (its kinematics
    builds them); when that fails the previous command is the one before the tick."""
    use_path(monkeypatch, pure)
    model = mujoco.MjModel.from_xml_string(_COUPLED)
    task = qpik.FrameTask("tip", orientation_cost=0.0, gain=10.0)
    solver = qpik.Solver(
        [task], [qpik.VelocityLimit(model, 1.0), qpik.AccelerationLimit(model, 5.0)]
    )
    good = qpik.Configuration(model, np.array([0.3, -0.2]))
    task.set_target(np.eye(4) + np.array([[0, 0, 0, 0.1], [0, 0, 0, 0.3], [0] * 4, [0] * 4]))
    first = solver.solve_and_integrate(good, 0.01)
    np.testing.assert_array_equal(solver.previous_command, first.qdot)
    failing = _Failing(model, good.q)
    with pytest.raises(RuntimeError, match="the step failed"):
        solver.solve_and_integrate(failing, 0.01)
    np.testing.assert_array_equal(solver.previous_command, first.qdot)


@pytest.mark.parametrize("pure", [False, True], ids=["compiled", "reference"])
def test_a_solution_keeps_its_ticks_arrays_after_the_next_tick(pure, monkeypatch):
    use_path(monkeypatch, pure)
    model = qpik.scenes.load("ur5e")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    solver = _solver(model, "accel")  # the box follows the previous command
    task = solver.tasks[0]
    task.set_target_from_configuration(cfg)
    T = task.target.as_matrix()
    T[:3, 3] += [0.1, 0.0, 0.05]
    task.set_target(T)
    first = solver.solve(cfg, DT)
    P = solver.problem
    seen = (P.A.copy(), P.b.copy(), P.lower.copy(), P.upper.copy())
    residuals, active = first.task_residuals(), first.active_constraints
    lower_read = solver.solve_and_integrate(cfg, DT).lower  # read, then the tick is gone
    lower_then = lower_read.copy()
    for _ in range(20):  # the problem's arrays are overwritten tick after tick
        second = solver.solve_and_integrate(cfg, DT)
    assert not np.array_equal(solver.problem.lower, seen[2])
    assert not np.array_equal(solver.problem.A, seen[0])
    np.testing.assert_array_equal(first.task_jacobian, seen[0])
    np.testing.assert_array_equal(first.lower, seen[2])
    np.testing.assert_array_equal(first.upper, seen[3])
    assert first.task_residuals() == residuals
    assert first.active_constraints == active
    np.testing.assert_array_equal(lower_read, lower_then)
    r = seen[0] @ first.qdot - seen[1]
    assert first.task_residuals()[next(iter(residuals))] == pytest.approx(np.linalg.norm(r))
    np.testing.assert_array_equal(second.lower, solver.problem.lower)


def test_a_controller_calls_a_solve_that_was_replaced(monkeypatch):
    """A Solver subclass's or instance's own ``solve`` is what the Controller calls."""
    model = qpik.scenes.load("ur5e")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    solver = _solver(model, "qp")
    solver.tasks[0].set_target_from_configuration(cfg)
    calls = []
    solve = solver.solve
    monkeypatch.setattr(solver, "solve", lambda c, dt: calls.append(dt) or solve(c, dt))
    qpik.Controller(solver, cfg, DT).step()

    class Logged(qpik.Solver):
        def solve(self, configuration, dt):
            calls.append(-dt)
            return super().solve(configuration, dt)

    logged = Logged(solver.tasks, solver.limits)
    qpik.Controller(logged, cfg, DT).step()
    assert calls == [DT, -DT]


def test_a_copy_of_a_solution_keeps_its_tick(monkeypatch):
    import copy

    model = qpik.scenes.load("ur5e")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    solver = _solver(model, "accel")
    task = solver.tasks[0]
    task.set_target_from_configuration(cfg)
    T0 = task.target.as_matrix()
    sol = solver.solve_and_integrate(cfg, DT)
    kept = copy.copy(sol)
    lower, A = sol.lower.copy(), sol.task_jacobian
    for k in range(20):
        task.set_target(moving_target(T0[:3, 3], T0[:3, :3], (k + 1) * DT, "jump"))
        solver.solve_and_integrate(cfg, DT)
    np.testing.assert_array_equal(kept.lower, lower)
    np.testing.assert_array_equal(kept.task_jacobian, A)


def test_a_plant_whose_apply_was_replaced_is_called():
    model = qpik.scenes.load("ur5e")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    solver = _solver(model, "qp")
    solver.tasks[0].set_target_from_configuration(cfg)
    plant = qpik.KinematicPlant()
    calls = []
    apply = plant.apply
    plant.apply = lambda c, qdot, dt: calls.append(dt) or apply(c, qdot, dt)
    qpik.Controller(solver, cfg, DT, plant=plant).run(5)
    assert calls == [DT] * 5

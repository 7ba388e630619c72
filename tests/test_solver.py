"""The Solver (``qpik.Solver``): the special cases of the one problem, limit modes and
statuses, the "skip the closed form while bounds bind" policy, the defaults a new user
meets, and bad input."""

import math

import mujoco
import numpy as np
import pytest

import qpik
from qpik import command as command_module
from qpik.limits import BoxKind
from qpik.solver import DEFAULT_DAMPING

from helpers import (
    FLOATING,
    SCENES,
    SITE,
    installed,
    kkt_residual,
    pose_matrix,
    position_task_at_random,
)


def setup(name, models, rng, gain=1.5):
    """``position_task_at_random`` plus its Jacobian J_p and v* = K (x_d − x)."""
    cfg, task = position_task_at_random(name, models, rng, gain)
    model, site = models[name], SITE[name]
    p = cfg.get_transform_frame_to_world(site, "site").translation()
    target = task.target.translation()
    jacp = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, cfg.data, jacp, None, model.site(site).id)
    v_star = gain * (target - p)
    if name == "two_link":  # planar: the z row is identically zero
        jacp, v_star = jacp[:2], v_star[:2]
    return cfg, task, jacp, v_star


def far_panda_task(model):
    """Panda at home, a position-only task far away: a 0.2 rad/s box binds."""
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask("tcp", orientation_cost=0.0, gain=50.0)
    task.set_target(pose_matrix([0.8, 0.3, 0.2]))
    return cfg, task


@pytest.fixture
def count_closed_form(monkeypatch):
    """Counts the command step's calls of the closed form (of the reference path, which
    the Solvers made under this fixture take)."""
    monkeypatch.setenv("QPIK_PURE", "1")
    calls = []
    original = command_module.solve_unconstrained

    def counted(P):
        calls.append(1)
        return original(P)

    monkeypatch.setattr(command_module, "solve_unconstrained", counted)
    return calls


# -- the special cases of the one problem (from test_solver_math.py) -------------------


@pytest.mark.parametrize("name", SCENES)
def test_undamped_is_min_norm_pseudoinverse(name, models):
    rng = np.random.default_rng(10)
    for _ in range(25):
        cfg, task, J, v = setup(name, models, rng)
        sol = qpik.Solver([task], damping=0.0).solve(cfg, 0.01)
        np.testing.assert_allclose(sol.qdot, np.linalg.pinv(J) @ v, atol=1e-8, rtol=0)
        if name == "two_link":  # square, nonsingular away from q2 = 0, π
            np.testing.assert_allclose(sol.qdot, np.linalg.solve(J, v), atol=1e-8)


@pytest.mark.parametrize("name", SCENES)
@pytest.mark.parametrize("lam", [1e-3, 0.05, 0.5])
def test_damped_is_dls(name, lam, models):
    rng = np.random.default_rng(11)
    for _ in range(15):
        cfg, task, J, v = setup(name, models, rng)
        sol = qpik.Solver([task], damping=lam).solve(cfg, 0.01)
        dls = J.T @ np.linalg.solve(J @ J.T + lam**2 * np.eye(len(J)), v)
        np.testing.assert_allclose(sol.qdot, dls, atol=1e-8, rtol=0)
        # Per singular direction the gain is σ/(σ²+λ²).
        U, s, Vt = np.linalg.svd(J, full_matrices=False)
        np.testing.assert_allclose(Vt @ sol.qdot, s / (s**2 + lam**2) * (U.T @ v), atol=1e-8)
        # Same through an explicit DampingTask.
        sol2 = qpik.Solver([task, qpik.DampingTask(cfg.model, lam)], damping=0.0).solve(cfg, 0.01)
        np.testing.assert_allclose(sol2.qdot, dls, atol=1e-8)


def _with_singular_values(rng, m, n, smallest):
    """A random m×n matrix whose smallest singular value is ``smallest`` × the largest."""
    U, _, Vt = np.linalg.svd(rng.normal(size=(m, n)), full_matrices=False)
    s = np.geomspace(1.0, smallest, min(m, n))
    return (U * s) @ Vt


@pytest.mark.parametrize("shape", [(6, 6), (6, 7), (3, 6), (9, 7), (2, 2)])
def test_tiny_damping_by_cholesky_equals_the_svd_or_declines(shape):
    from qpik.backends import closed_form

    rng = np.random.default_rng(14)
    for smallest in (1.0, 0.3, 1e-2, 1e-3, 1e-5, 1e-8):
        for _ in range(10):
            A, b = _with_singular_values(rng, *shape, smallest), rng.normal(size=shape[0])
            for lam2 in (0.0, 1e-12, 1e-10):
                x = closed_form.dls_tiny(A, b, lam2)
                ref = closed_form.dls_from_svd(*closed_form.svd(A), b, lam2)
                if smallest >= 1e-2:  # well conditioned: always by Cholesky
                    assert x is not None
                if smallest <= 1e-5:  # near a singularity: always the SVD's
                    assert x is None
                if x is not None:
                    np.testing.assert_allclose(x, ref, rtol=0, atol=1e-9 * np.abs(ref).max())
    for bad in (np.zeros(shape), np.full(shape, np.nan)):
        assert closed_form.dls_tiny(bad, np.ones(shape[0]), 0.0) is None


def test_tiny_damping_ticks_skip_the_svd_away_from_singularities(models, monkeypatch):
    from qpik.backends import closed_form

    calls = []
    real = closed_form.svd
    monkeypatch.setattr(closed_form, "svd", lambda A: calls.append(1) or real(A))
    model = models["ur5e"]
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask(SITE["ur5e"], model=model)
    T = cfg.get_transform_frame_to_world(SITE["ur5e"], "site").as_matrix()
    T[:3, 3] += [0.02, -0.01, 0.03]
    task.set_target(T)
    J = task.compute_jacobian(cfg)
    v = task.gain * task.compute_error(cfg)
    for lam in (0.0, 1e-6):  # λ² = 0 and mink's default 1e-12
        sol = qpik.Solver([task], damping=lam).solve(cfg, 0.01)
        dls = J.T @ np.linalg.solve(J @ J.T + lam**2 * np.eye(6), v)
        np.testing.assert_allclose(sol.qdot, dls, atol=1e-9, rtol=0)
    assert not calls
    # At a wrist singularity (joints 4-6 aligned: wrist 2 at 0) the SVD takes over.
    q = model.key_qpos[model.key("home").id].copy()
    q[4] = 0.0
    cfg.update(q)
    sol = qpik.Solver([task], damping=0.0).solve(cfg, 0.01)
    assert calls and np.all(np.isfinite(sol.qdot))
    J = task.compute_jacobian(cfg)
    pinv = np.linalg.pinv(J) @ (task.gain * task.compute_error(cfg))
    np.testing.assert_allclose(sol.qdot, pinv, atol=1e-6)


def test_damping_task_vector_matches_weighted_formula(models):
    rng = np.random.default_rng(12)
    cfg, task, J, v = setup("panda", models, rng)
    d = rng.uniform(0.01, 0.3, 7)
    sol = qpik.Solver([task, qpik.DampingTask(cfg.model, d)], damping=0.0).solve(cfg, 0.01)
    ref = np.linalg.solve(J.T @ J + np.diag(d**2), J.T @ v)
    np.testing.assert_allclose(sol.qdot, ref, atol=1e-8)


def test_posture_task_keeps_redundant_arm_well_posed():
    model = qpik.scenes.load("panda")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    frame = qpik.FrameTask("tcp")
    frame.set_target_from_configuration(cfg)
    posture = qpik.PostureTask(model, cost=1e-2)
    posture.set_target(model.key_qpos[0])
    sol = qpik.Solver([frame, posture], damping=0.0).solve(cfg, 0.01)
    assert sol.sigma_min > 0 and np.all(np.abs(sol.qdot) < 1e-12)
    # The null-space pull: a posture offset moves the joints, not the tool.
    posture.set_target(model.key_qpos[0] + 0.1)
    sol = qpik.Solver([frame, posture], damping=0.0).solve(cfg, 0.01)
    assert np.abs(sol.qdot).max() > 1e-4
    J = frame.compute_jacobian(cfg)
    # The tool moves far less than under the posture pull alone (qdot = K·0.1 each).
    assert np.linalg.norm(J @ sol.qdot) < 1e-3 * np.linalg.norm(J @ np.full(7, 0.1))


# -- limit modes and statuses ----------------------------------------------------------


def test_status_values_equal_the_old_strings():
    for status, word in [
        (qpik.Status.OPTIMAL, "optimal"),
        (qpik.Status.CLIPPED, "clipped"),
        (qpik.Status.SCALED, "scaled"),
        (qpik.Status.INACCURATE, "inaccurate"),
        (qpik.Status.FALLBACK, "fallback"),
    ]:
        assert status == word and str(status) == word and f"{status}" == word
        assert qpik.Status(word) is status
    assert qpik.Status.OPTIMAL != "clipped"


@pytest.mark.parametrize(
    ("mode", "backend", "settings", "status", "used"),
    [
        ("qp", "daqp", {}, "optimal", "box_qp"),  # the compiled tick's certified box QP
        ("qp", "osqp", {}, "optimal", "osqp"),  # another backend: that backend's answer
        ("clip", "daqp", {}, "clipped", "closed_form"),
        ("scale", "daqp", {}, "scaled", "closed_form"),
        ("clip", "closed_form", {}, "clipped", "closed_form"),
        ("qp", "liar", {}, "optimal", "daqp"),  # a backend that fails, daqp rescues
    ],
)
def test_limit_modes_give_their_status(mode, backend, settings, status, used, failing):
    if used == "box_qp" and not qpik.compiled.enabled():
        used = "daqp"  # the reference's own backend answers
    model = qpik.scenes.load("panda")
    cfg, task = far_panda_task(model)
    lim = [qpik.VelocityLimit(model, 0.2)]
    solver = qpik.Solver(
        [task], lim, backend=backend, limit_mode=mode, backend_settings=settings, fallback="clip"
    )
    sol = solver.solve(cfg, 0.01)
    assert sol.status == status and isinstance(sol.status, qpik.Status)
    assert sol.backend == used
    assert np.all(np.abs(sol.qdot) <= 0.2 + 1e-12) and sol.active_bounds.any()
    if used == "daqp" != backend:  # rescued: the reason says what went wrong
        assert sol.reason.startswith("liar: boom") and sol.reason in repr(sol)
    else:
        assert sol.reason == ""
    # Without a binding bound every mode returns the closed form, "optimal" (after a
    # reset: in "qp" mode the binding tick would send the next one to the backend).
    task.set_target_from_configuration(cfg)
    solver.reset()
    calm = solver.solve(cfg, 0.01)
    assert calm.status == "optimal" and calm.backend == "closed_form" and calm.reason == ""


def test_scale_keeps_direction_clip_does_not():
    model = qpik.scenes.load("ur5e")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask("attachment_site", orientation_cost=0.0, gain=50.0)
    task.set_target(pose_matrix([0.2, 0.5, 0.6]))
    free = qpik.Solver([task], damping=0.0, backend="closed_form").solve(cfg, 0.01).qdot
    lim = [qpik.VelocityLimit(model, 0.5)]
    scaled = qpik.Solver([task], lim, limit_mode="scale", damping=0.0).solve(cfg, 0.01)
    clipped = qpik.Solver([task], lim, limit_mode="clip", damping=0.0).solve(cfg, 0.01)
    assert scaled.status == "scaled" and clipped.status == "clipped"
    alpha = np.max(np.abs(scaled.qdot)) / np.max(np.abs(free))
    np.testing.assert_allclose(scaled.qdot, alpha * free, atol=1e-12)
    assert (
        np.linalg.norm(clipped.qdot / np.linalg.norm(clipped.qdot) - free / np.linalg.norm(free))
        > 1e-2
    )
    assert np.abs(scaled.qdot).max() == pytest.approx(0.5)


# -- the policy: skip the closed form while bounds bind --------------------------------


@pytest.mark.parametrize(
    ("backend", "lam", "damping_task", "skips"),
    [
        ("daqp", 1e-2, False, True),
        ("daqp", DEFAULT_DAMPING, False, True),
        ("daqp", 0.0, True, True),  # D > 0 from a DampingTask: a unique optimum
        ("daqp", 0.0, False, False),  # λ = 0: the min-norm closed form is wanted
        ("osqp", 1e-2, False, False),  # approximate: a feasible closed form is better
    ],
)
def test_bounds_binding_skip_the_closed_form_next_tick(
    backend, lam, damping_task, skips, count_closed_form
):
    model = qpik.scenes.load("panda")
    cfg, task = far_panda_task(model)
    tasks = [task, qpik.DampingTask(model, 0.05)] if damping_task else [task]
    solver = qpik.Solver(tasks, [qpik.VelocityLimit(model, 0.2)], damping=lam, backend=backend)
    first = solver.solve(cfg, 0.01)
    assert first.backend == backend and first.active_bounds.any()  # bounds bind
    assert len(count_closed_form) == 1
    task.set_target_from_configuration(cfg)  # now the closed form (≈ 0) fits the box
    second = solver.solve(cfg, 0.01)
    assert second.backend == (backend if skips else "closed_form")
    assert len(count_closed_form) == (1 if skips else 2)
    assert not second.active_bounds.any() and np.abs(second.qdot).max() < 1e-9
    third = solver.solve(cfg, 0.01)  # the answer left the bounds: closed form first again
    assert third.backend == "closed_form"


def run(solver, name, ticks=150):
    model = qpik.scenes.load(name)
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = solver.tasks[0]
    rng = np.random.default_rng(41)
    out, used = [], []
    for k in range(ticks):
        if k % 10 == 0:  # far targets (bounds bind) alternate with the current pose
            T = cfg.get_transform_frame_to_world(SITE[name], "site").as_matrix()
            if k % 20:
                T[:3, 3] += rng.normal(scale=0.5, size=3)
            task.set_target(T)
        sol = solver.solve(cfg, 0.01)
        out.append(sol.qdot.copy())
        used.append(sol.backend)
        cfg.integrate_inplace(sol.qdot, 0.01)
    return np.array(out), used


@pytest.mark.parametrize("name", ("ur5e", "panda"))
def test_trajectories_with_and_without_the_policy_agree(name, monkeypatch, count_closed_form):
    def make():
        model = qpik.scenes.load(name)
        task = qpik.FrameTask(SITE[name], orientation_cost=0.3, gain=5.0)
        limits = [qpik.VelocityLimit(model, 0.4), qpik.ConfigurationLimit(model)]
        return qpik.Solver([task], limits, damping=1e-2)

    with_policy, used = run(make(), name)
    tried_with = len(count_closed_form)
    defeated = make()
    monkeypatch.setattr(defeated._step, "_skip_closed_form_next", lambda binding, P: False)
    without, used_without = run(defeated, name)
    tried_without = len(count_closed_form) - tried_with
    np.testing.assert_allclose(with_policy, without, atol=1e-9, rtol=0)
    # Both paths were exercised, and the policy sent ticks to daqp that the closed form
    # would have answered: fewer closed-form solves, the same trajectory.
    assert tried_without == 150 and tried_with < 150
    assert 0 < used_without.count("daqp") < used.count("daqp") < 150


def test_always_qp_calls_the_backend_every_tick(count_closed_form):
    model = qpik.scenes.load("panda")
    cfg, task = far_panda_task(model)
    task.set_target_from_configuration(cfg)
    solver = qpik.Solver([task], [qpik.VelocityLimit(model)], always_qp=True, damping=0.0)
    for _ in range(3):
        assert solver.solve(cfg, 0.01).backend == "daqp"
    assert count_closed_form == []


# -- what a new user hit (issue #8, item 7) --------------------------------------------


def test_default_damping():
    task = qpik.FrameTask("tcp")
    solver = qpik.Solver([task])
    assert DEFAULT_DAMPING == 1e-3
    assert isinstance(solver.damping, qpik.ConstantDamping)
    assert solver.damping.lam == DEFAULT_DAMPING


@pytest.mark.parametrize("backend", installed(["daqp", "quadprog", "qpsolvers:quadprog"]))
def test_default_damping_solves_redundant_arm_with_position_only_task(backend):
    model = qpik.scenes.load("panda")
    cfg, task = far_panda_task(model)
    lim = [qpik.VelocityLimit(model, 0.2)]
    solver = qpik.Solver([task], lim, backend=backend)
    sol = solver.solve(cfg, 0.01)
    # daqp's problem, a box QP, is solved by the compiled tick's own when that runs
    own = "box_qp" if backend == "daqp" and solver.path == "compiled" else backend
    assert sol.status == "optimal" and sol.backend == own
    assert sol.damping == DEFAULT_DAMPING and sol.active_bounds.any()
    ref = qpik.Solver([task], lim, backend="daqp").solve(cfg, 0.01)
    np.testing.assert_allclose(sol.qdot, ref.qdot, atol=1e-9, rtol=0)
    P = qpik.build_problem(cfg, [task], DEFAULT_DAMPING, lim, 0.01)
    assert kkt_residual(P, sol.qdot) <= 1e-9 * (1.0 + np.abs(P.gradient()).max())


@pytest.mark.parametrize("backend", installed(["quadprog", "qpsolvers:quadprog"]))
def test_undamped_quadprog_failure_names_the_remedy(backend):
    """quadprog needs H positive definite: without damping on a redundant arm it fails,
    daqp solves the same problem, and the reason names the remedy."""
    model = qpik.scenes.load("panda")
    cfg, task = far_panda_task(model)
    lim = [qpik.VelocityLimit(model, 0.2)]
    sol = qpik.Solver([task], lim, damping=0.0, backend=backend).solve(cfg, 0.01)
    assert sol.status == "optimal" and sol.backend == "daqp"
    assert "not positive definite" in sol.reason
    assert "damping > 0" in sol.reason and "PostureTask" in sol.reason
    assert sol.kkt_residual <= 1e-9
    # Each remedy works with quadprog itself.
    sol = qpik.Solver([task], lim, backend=backend).solve(cfg, 0.01)
    assert sol.status == "optimal" and sol.backend == backend and not sol.reason
    posture = qpik.PostureTask(model, 1e-2)
    posture.set_target_from_configuration(cfg)
    sol = qpik.Solver([task, posture], lim, damping=0.0, backend=backend).solve(cfg, 0.01)
    assert sol.status == "optimal" and sol.backend == backend


def test_tasks_with_the_same_name_are_rejected():
    model = qpik.scenes.load("panda")
    a = qpik.FrameTask("tcp", name="tool")
    b = qpik.PostureTask(model, 1e-2, name="tool")
    with pytest.raises(qpik.InvalidValueError, match=r"unique.*'tool'"):
        qpik.Solver([a, b])
    with pytest.raises(qpik.InvalidValueError, match="unique"):
        qpik.Solver([a, qpik.DampingTask(model, 0.1, name="tool")])
    c = qpik.PostureTask(model, 1e-2, name="posture")
    assert qpik.Solver([a, c]).tasks == (a, c)
    assert len(qpik.Solver([qpik.FrameTask("tcp"), qpik.FrameTask("tcp")]).tasks) == 2  # unnamed


def test_solution_masks_and_boxes():
    model = qpik.scenes.load("panda")
    q = model.key_qpos[0].copy()
    q[3] = 0.3  # joint4 0.37 rad above its range: returns at its speed limit
    conf = qpik.ConfigurationLimit(model)
    q[5] = conf.q_max[5] - 1e-4  # joint6 just inside its upper bound
    cfg = qpik.Configuration(model, q)
    posture = qpik.PostureTask(model, 1.0)
    target = q.copy()
    target[5] += 0.5  # the task pushes joint6 past its bound
    posture.set_target(target)
    vel = qpik.VelocityLimit(model)
    solver = qpik.Solver([posture], [conf, vel])  # given out of priority order
    sol = solver.solve(cfg, 0.01)
    assert [b.kind for b in sol.boxes] == [BoxKind.VELOCITY, BoxKind.POSITION]
    assert sol.qdot[3] == pytest.approx(-vel.limits[3])
    assert sol.qdot[5] == pytest.approx(0.95 * 1e-4 / 0.01)  # g·(q_max − q)/dt, slow
    assert sol.at_velocity_limit[3] and not sol.at_velocity_limit[5]
    assert sol.active_bounds[3] and sol.active_bounds[5]
    assert sol.at_velocity_limit.sum() == 1 and sol.active_bounds.sum() == 2
    np.testing.assert_array_equal(sol.active_bounds & ~sol.at_velocity_limit, np.eye(7)[5] > 0)
    # The boxes and the box of a solution are values: the next tick does not change them.
    kept = [(b.lower.copy(), b.upper.copy()) for b in sol.boxes]
    lower, upper = sol.lower.copy(), sol.upper.copy()
    cfg.integrate_inplace(sol.qdot, 0.01)
    later = solver.solve(cfg, 0.01)
    assert not np.array_equal(later.upper, upper)  # the position box moved
    assert not np.array_equal(later.boxes[1].lower, kept[1][0])
    np.testing.assert_array_equal(sol.lower, lower)
    np.testing.assert_array_equal(sol.upper, upper)
    for b, (lo, hi) in zip(sol.boxes, kept):
        np.testing.assert_array_equal(b.lower, lo)
        np.testing.assert_array_equal(b.upper, hi)
    unlimited = qpik.Solver([posture]).solve(cfg, 0.01)
    assert unlimited.boxes == [] or unlimited.boxes == ()
    assert not unlimited.at_velocity_limit.any() and not unlimited.active_bounds.any()


# -- bad input (from test_behaviour.py) ------------------------------------------------


def test_bad_names_list_valid_choices(ur5e):
    model, cfg, task = ur5e
    with pytest.raises(qpik.InvalidFrameError, match="attachment_site"):
        qpik.FrameTask("tool0", model=model)
    late = qpik.FrameTask("tool0")
    late.set_target(np.eye(4))
    with pytest.raises(qpik.InvalidFrameError):
        qpik.Solver([late]).solve(cfg, 0.01)
    with pytest.raises(qpik.UnknownNameError, match="site"):
        qpik.FrameTask("attachment_site", frame_type="camera")
    with pytest.raises(qpik.InvalidJointError, match="elbow_joint"):
        qpik.VelocityLimit(model, {"elbow": 1.0})
    with pytest.raises(qpik.UnknownBackendError, match="daqp"):
        qpik.Solver([task], backend="gurobi")
    with pytest.raises(qpik.UnknownNameError, match="clip"):
        qpik.Solver([task], limit_mode="saturate")
    with pytest.raises(qpik.UnknownNameError, match="clip"):
        qpik.Solver([task], fallback="clamp")
    with pytest.raises(qpik.UnknownNameError, match="home"):
        cfg.update_from_keyframe("ready")


def test_bad_dt_q_and_velocity(ur5e):
    model, cfg, task = ur5e
    solver = qpik.Solver([task], [qpik.VelocityLimit(model)])
    q0 = cfg.q
    for dt in (0.0, -0.01, np.nan, np.inf, "fast"):
        with pytest.raises(qpik.InvalidValueError, match="dt"):
            solver.solve(cfg, dt)
        with pytest.raises(qpik.InvalidValueError):
            cfg.integrate_inplace(np.zeros(6), dt)
    with pytest.raises(qpik.InvalidValueError):
        cfg.integrate_inplace(np.full(6, np.nan), 0.01)
    with pytest.raises(qpik.InvalidValueError, match="shape"):
        cfg.integrate_inplace(np.zeros(7), 0.01)
    with pytest.raises(qpik.InvalidValueError):
        cfg.update(np.full(6, np.inf))
    with pytest.raises(qpik.InvalidValueError):
        qpik.Configuration(model, np.zeros(3))
    np.testing.assert_array_equal(cfg.q, q0)
    cfg.data.qpos[0] = np.nan  # state corrupted behind qpik's back
    with pytest.raises(qpik.InvalidValueError, match="not finite"):
        solver.solve(cfg, 0.01)


def test_bad_limits_and_damping():
    model = qpik.scenes.load("ur5e")
    for bad in (-1.0, 0.0, [1, 2], np.nan):
        with pytest.raises(qpik.InvalidValueError):
            qpik.VelocityLimit(model, bad)
    with pytest.raises(qpik.InvalidValueError):
        qpik.ConfigurationLimit(model, gain=1.5)
    with pytest.raises(qpik.InvalidValueError):
        qpik.ConfigurationLimit(model, margin=-0.1)
    with pytest.raises(qpik.InvalidValueError):
        qpik.AccelerationLimit(model, -3.0)
    task = qpik.FrameTask("attachment_site")
    for bad in (-0.1, np.nan, "x"):
        with pytest.raises(qpik.InvalidValueError):
            qpik.Solver([task], damping=bad)
    with pytest.raises(qpik.InvalidValueError, match="clip"):
        qpik.Solver([task], [qpik.VelocityLimit(model)], backend="closed_form")
    with pytest.raises(qpik.InvalidValueError, match="not a qpik limit"):
        qpik.Solver([task], [object()])


def test_target_not_set(ur5e):
    model, cfg, _ = ur5e
    with pytest.raises(qpik.TargetNotSetError):
        qpik.Solver([qpik.FrameTask("attachment_site")]).solve(cfg, 0.01)
    with pytest.raises(qpik.TargetNotSetError):
        qpik.Solver([qpik.PostureTask(model, 1.0)]).solve(cfg, 0.01)


class Failing(qpik.backends.Backend):
    """A backend that never finds an answer (fault injection)."""

    name = "liar"

    def solve(self, problem, x0):
        return qpik.backends.BackendResult(None, qpik.backends.ResultStatus.FAILED, True, "boom")


@pytest.fixture
def failing(monkeypatch):
    """``backend="liar"`` makes a backend that always fails (fault injection)."""
    real = qpik.backends.make
    monkeypatch.setattr(
        qpik.backends, "make", lambda name, **kw: Failing() if name == "liar" else real(name, **kw)
    )


def test_backend_failure_is_rescued_then_raises_or_falls_back(ur5e, failing, monkeypatch):
    model, cfg, task = ur5e
    task.set_target(pose_matrix([1.5, 0, 0]))  # far: the box binds, the QP is needed
    lim = [qpik.VelocityLimit(model, 0.1)]
    sol = qpik.Solver([task], lim, backend="liar").solve(cfg, 0.01)
    assert sol.status == "optimal" and sol.backend == "daqp" and "liar: boom" in sol.reason
    # When the rescue fails too, the configured policy decides.
    monkeypatch.setattr(
        qpik.backends.chain.BackendChain, "_rescuer", lambda self, proximal=False: Failing()
    )
    solver = qpik.Solver([task], lim, backend="liar")
    with pytest.raises(qpik.SolverError) as err:
        solver.solve(cfg, 0.01)
    assert "liar: boom" in str(err.value) and "daqp: boom" in str(err.value)
    assert err.value.problem is not None
    sol = qpik.Solver([task], lim, backend="liar", fallback="clip").solve(cfg, 0.01)
    assert np.all(np.isfinite(sol.qdot)) and np.all(np.abs(sol.qdot) <= 0.1 + 1e-12)
    assert sol.status == "fallback" and sol.backend == "closed_form" and "boom" in sol.reason
    assert sol.kkt_residual is None  # no checked QP answer behind this command


def test_edge_problems_without_rows():
    model = qpik.scenes.load("ur5e")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    for tasks in ([], [qpik.DampingTask(model, 0.1)]):
        for damping in (0.0, 0.1):
            sol = qpik.Solver(tasks, [qpik.VelocityLimit(model)], damping=damping).solve(cfg, 0.01)
            np.testing.assert_array_equal(sol.qdot, np.zeros(6))
            assert np.isnan(sol.sigma_min)


def test_floating_base_and_unlimited_joints():
    """Free joint (nq ≠ nv), a limited and an unlimited hinge: limits index correctly."""
    model = mujoco.MjModel.from_xml_string(FLOATING)
    cfg = qpik.Configuration(model)
    task = qpik.FrameTask("tip", orientation_cost=0.0, gain=5.0, model=model)
    task.set_target(pose_matrix([0.6, 0.0, 0.4]))
    posture = qpik.PostureTask(model, 1e-3)
    posture.set_target(cfg.q)
    lim = qpik.ConfigurationLimit(model)
    np.testing.assert_array_equal(lim.dof_indices, [6])  # only j1
    np.testing.assert_array_equal(lim.qpos_indices, [7])
    np.testing.assert_allclose(model.jnt_range[1], [-0.5, 0.5])  # radians
    solver = qpik.Solver([task, posture], [qpik.VelocityLimit(model), lim], damping=1e-2)
    for _ in range(500):
        sol = solver.solve(cfg, 0.01)
        assert np.all(np.abs(sol.qdot) <= qpik.scenes.velocity_limits(model) + 1e-12)
        cfg.integrate_inplace(sol.qdot, 0.01)
        assert -0.5 - 1e-9 <= cfg.q[7] <= 0.5 + 1e-9  # j1's qpos address is 7
    assert np.linalg.norm(task.compute_error(cfg)) < 1e-3
    np.testing.assert_allclose(np.linalg.norm(cfg.q[3:7]), 1.0, atol=1e-12)  # unit quat


def test_curvature_term_damps_an_unmet_task_and_nothing_else(ur5e):
    """The curvature term: the first tick (no previous residual) equals plain DLS; with
    the task held back by the speed limits the next tick's λ is √(λ² + ½ κ Δt ‖r‖) of
    the previous residual; a met task adds next to nothing; reset forgets it; κ is
    checked."""
    model, cfg, task = ur5e
    p = cfg.data.site(task.frame_name).xpos.copy()
    task.set_target(pose_matrix(p + np.array([0.5, 0.0, 0.0])))
    lam, dt = 1e-3, 0.002
    slow = [qpik.VelocityLimit(model, 0.05)]  # the task cannot be met
    solver = qpik.Solver([task], slow, damping=lam)
    plain = qpik.Solver([task], slow, damping=lam, curvature=0.0)
    first = solver.solve(cfg, dt)
    np.testing.assert_array_equal(first.qdot, plain.solve(cfg, dt).qdot)
    r = first.task_jacobian @ first.qdot - first._b  # the watched rows' unmet residual
    second = solver.solve(cfg, dt)
    assert second.damping == pytest.approx(math.sqrt(lam**2 + 0.5 * dt * np.linalg.norm(r)))
    assert second.damping > 10 * lam
    solver.reset()
    assert solver.solve(cfg, dt).damping == lam
    met = qpik.Solver([task], damping=lam)  # no limit: only what damping leaves unmet
    met.solve(cfg, dt)
    assert lam < met.solve(cfg, dt).damping < 1.02 * lam
    with pytest.raises(qpik.InvalidValueError, match="curvature"):
        qpik.Solver([task], curvature=-1.0)
    with pytest.raises(qpik.InvalidValueError, match="curvature"):
        qpik.Solver([task], curvature="1")


# -- the seams -------------------------------------------------------------------------


def test_options_are_keywords_and_the_former_positions_still_work_with_a_warning():
    model = qpik.scenes.load("ur5e")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask(SITE["ur5e"], gain=2.0)
    T = cfg.get_transform_frame_to_world(SITE["ur5e"], "site").as_matrix()
    T[:3, 3] += [0.05, 0.0, 0.0]
    task.set_target(T)
    limits = [qpik.VelocityLimit(model)]
    named = qpik.Solver([task], limits, damping=0.02, backend="daqp", limit_mode="clip")
    with pytest.warns(DeprecationWarning, match="damping, backend, limit_mode"):
        positional = qpik.Solver([task], limits, 0.02, "daqp", "clip")
    assert positional.limit_mode is qpik.LimitMode.CLIP == "clip" and positional.backend == "daqp"
    np.testing.assert_array_equal(positional.solve(cfg, 0.01).qdot, named.solve(cfg, 0.01).qdot)
    with pytest.raises(TypeError, match="got 14 positional"):
        qpik.Solver([task], limits, *([None] * 12))
    with pytest.raises(TypeError, match="damping both by position and by name"):
        qpik.Solver([task], limits, 0.02, damping=0.5)
    named.limit_mode = "scale"  # the options stay settable, and take effect
    assert named.limit_mode is qpik.LimitMode.SCALE and named.solve(cfg, 0.01).status in (
        "scaled",
        "optimal",
    )
    with pytest.raises(qpik.UnknownNameError, match="limit_mode"):
        named.limit_mode = "bogus"
    with pytest.raises(qpik.UnknownNameError, match="fallback"):
        named.fallback = "hold"
    assert f"{named.limit_mode}" == "scale" == str(named.limit_mode)
    with pytest.warns(DeprecationWarning, match="backend_name"):
        assert named.backend_name == "daqp"
    assert repr(named).endswith("limit_mode='scale')")
    assert list(qpik.LimitMode) == ["qp", "clip", "scale"] and qpik.LIMIT_MODES == (
        "qp",
        "clip",
        "scale",
    )


def test_the_command_step_gives_one_named_result_and_the_solution_is_made_from_the_problem(
    reference,
):
    from qpik.command import Command

    model = qpik.scenes.load("panda")
    cfg, task = far_panda_task(model)
    solver = qpik.Solver([task], [qpik.VelocityLimit(model, 0.2)], damping=1e-2)
    sol = solver.solve(cfg, 0.01)
    P = solver.problem
    command = Command(sol.qdot, sol.status, sol.backend, sol.reason, sol.kkt_residual)
    again = qpik.Solution.from_problem(P, *command)
    assert command.backend == "daqp" and command.kkt_residual is not None
    np.testing.assert_array_equal(again.lower, sol.lower)
    assert again.active_constraints == sol.active_constraints and again.lower is not P.lower

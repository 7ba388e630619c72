"""General rows in the one problem: G q̇ ≤ h (row limits), E q̇ = f (constraint tasks),
strict priorities, and what the clip/scale modes do with rows."""

import numpy as np
import pytest

import qpik
from qpik import backends
from qpik.backends import chain
from qpik.backends.chain import BackendChain, check
from qpik.backends.closed_form import solve_with_equalities
from qpik.limits import handling
from qpik.limits.rows import RowLimit, write_inactive
from qpik.optimality import kkt_residual, row_violation
from qpik.problem import Problem

from helpers import SITE

QP_BACKENDS = [n for n in backends.available() if n != backends.CLOSED_FORM]


def random_problem(rng, n=6, m=4, k=3, p=2, inactive=True):
    P = Problem(m, n, k, p)
    P.A[:] = rng.normal(size=(m, n))
    P.b[:] = 3 * rng.normal(size=m)
    P.diag[:] = 1e-3
    P.lower[:], P.upper[:] = -1.0, 1.0
    P.G[:] = rng.normal(size=(k, n))
    P.h[:] = rng.uniform(0.0, 0.5, k)
    if inactive and k > 1:
        P.G[1], P.h[1] = 0.0, np.inf
    P.E[:] = rng.normal(size=(p, n))
    P.f[:] = 0.1 * rng.normal(size=p)
    return P


@pytest.mark.parametrize("name", QP_BACKENDS)
def test_every_backend_meets_rows_and_agrees_with_daqp(name):
    rng = np.random.default_rng(3)
    backend, reference = backends.make(name), backends.make("daqp")
    for _ in range(40):
        P = random_problem(rng)
        x_ref = reference.solve(P, np.zeros(6)).x
        result = backend.solve(P, np.zeros(6))
        _, why = check(result, P, backend.tolerance)
        assert not why, why
        assert row_violation(P, result.x) <= backend.tolerance
        # The objective is strictly convex: one minimiser.
        np.testing.assert_allclose(result.x, x_ref, atol=1e-5)


def test_zero_width_box_with_rows_through_qpsolvers():
    """qpsolvers' path eliminates fixed joints: their columns move to h and f."""
    rng = np.random.default_rng(4)
    for _ in range(20):
        P = random_problem(rng)
        P.lower[2] = P.upper[2] = 0.3
        z = np.clip(rng.normal(size=6), -0.2, 0.2)
        z[2] = 0.3  # a feasible point: the problem has a solution
        P.f[:] = P.E @ z
        P.h[:] = np.maximum(P.h, P.G @ z)
        x_ref = backends.make("daqp").solve(P, np.zeros(6)).x
        for name in ("qpsolvers:daqp", "qpsolvers:quadprog"):
            if name == "qpsolvers:quadprog" and "quadprog" not in backends.available():
                continue
            x = backends.make(name).solve(P, np.zeros(6)).x
            assert x is not None and x[2] == 0.3
            np.testing.assert_allclose(x, x_ref, atol=1e-7)


def test_the_check_with_rows_is_not_vacuous():
    """The NNLS residual is ~0 at the optimum and large off it; a point that breaks a
    row or an equality is refused."""
    rng = np.random.default_rng(5)
    for _ in range(30):
        P = random_problem(rng)
        x = backends.make("daqp").solve(P, np.zeros(6)).x
        assert kkt_residual(P, x) < 1e-10 and row_violation(P, x) < 1e-10
        # Along the equalities' null space, off the optimum: feasible, not optimal.
        N = np.linalg.svd(P.E)[2][2:].T
        y = x + 1e-3 * N @ rng.normal(size=4)
        if row_violation(P, y) == 0 and handling.inside(y, P.lower, P.upper):
            assert kkt_residual(P, y) > 1e-6
        step = P.E[0] * ((x > P.lower + 1e-3) & (x < P.upper - 1e-3))  # stays in the box
        if step @ P.E[0] > 1e-3:
            off = backends.base.BackendResult(
                x + 1e-3 * step, backends.base.ResultStatus.OPTIMAL, True
            )
            assert "off its rows" in check(off, P, 1e-8)[1]


def test_closed_form_with_equalities_is_the_kkt_solution():
    rng = np.random.default_rng(6)
    P = random_problem(rng, k=0)
    x = solve_with_equalities(P)
    np.testing.assert_allclose(P.E @ x, P.f, atol=1e-12)
    # Stationary: H x + c lies in the row space of E.
    g = P.hessian() @ x + P.gradient()
    nu = np.linalg.lstsq(P.E.T, -g, rcond=None)[0]
    np.testing.assert_allclose(P.E.T @ nu + g, 0.0, atol=1e-10)
    # Dependent equality rows: no closed form (the QP decides).
    P.E[1] = P.E[0]
    P.f[1] = P.f[0] + 1.0
    assert solve_with_equalities(P) is None


def test_scale_to_rows_survives_rounding_on_the_binding_row():
    """β = h / (g x) puts this row 1.4e-17 over h by rounding: the factor is lowered by
    a relative 1e-12 and the command is scaled, not handed to the QP."""
    G = np.array([[1.4934311452207607, -1.2590655321041202, 1.5139237747390626,
                   1.3458754237823045, 0.7813114007004275, 0.2644556303293035]])  # fmt: skip
    x = np.array([-0.3139228145364278, 1.4580206835369587, 1.9602583164499647,
                  1.801634869866125, 1.31510376473437, 0.357380410658956])  # fmt: skip
    h = np.array([0.12083186322821715])
    beta = h[0] / (G @ x)[0]
    assert (G @ (beta * x))[0] > h[0]  # the plain factor misses by rounding
    y, changed = handling.scale_to_rows(x, G, h)
    assert changed and (G @ y)[0] <= h[0]
    np.testing.assert_allclose(y, beta * x, rtol=1e-11)


def test_scale_to_rows():
    G, h = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]), np.array([0.5, 2.0, np.inf])
    y, changed = handling.scale_to_rows(np.array([1.0, 1.0]), G, h)
    np.testing.assert_allclose(y, [0.5, 0.5])
    assert changed
    assert handling.scale_to_rows(np.array([0.1, 0.1]), G, h)[1] is False
    # A row that excludes the origin cannot be met by a factor.
    assert handling.scale_to_rows(np.array([1.0, 0.0]), G, np.array([-0.1, 1.0, 1.0])) is None


class _Plane(RowLimit):
    """Test row limit: ``n·q̇ ≤ h`` (one row) and one always-inactive row."""

    name = "plane"

    def __init__(self, n, h):
        self.n, self.h = np.asarray(n, float), float(h)

    def num_rows(self, model):
        return 2

    def compute_rows(self, configuration, dt, qdot_prev, G, h):
        write_inactive(G, h)
        G[0], h[0] = self.n, self.h

    def row_names(self):
        return ["plane: test", "plane: never"]


def _reach(model, scene, offset):
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask(SITE[scene], orientation_cost=0.0, gain=5.0, name="tool")
    p = cfg.get_transform_frame_to_world(SITE[scene], "site").translation()
    T = np.eye(4)
    T[:3, 3] = p + offset
    task.set_target(T)
    return cfg, task


def test_a_row_limit_in_every_mode(models):
    """Each mode meets the row; "scale" keeps the direction; "qp" is the best
    feasible command (the smallest task residual of the three)."""
    model = models["ur5e"]
    cfg, task = _reach(model, "ur5e", [0.05, 0.02, -0.05])  # no speed limit binds
    free = qpik.Solver([task], [qpik.VelocityLimit(model)]).solve(cfg, 0.01)
    row = np.zeros(6)
    row[1] = np.sign(free.qdot[1])  # q̇₁ limited to half of what it wants
    bound = 0.5 * abs(free.qdot[1])
    limits = [qpik.VelocityLimit(model), _Plane(row, bound)]
    sols = {m: qpik.Solver([task], limits, limit_mode=m).solve(cfg, 0.01) for m in qpik.LIMIT_MODES}
    for sol in sols.values():
        assert row @ sol.qdot <= bound + 1e-9
        assert sol.active_constraints == ["plane: test"]
    np.testing.assert_allclose(sols["scale"].qdot, 0.5 * free.qdot, rtol=1e-9)
    assert sols["scale"].status == "scaled" and sols["clip"].status == "clipped"
    residual = {m: sol.task_residuals()["tool"] for m, sol in sols.items()}
    assert residual["qp"] < min(residual["clip"], residual["scale"])
    assert sols["qp"].kkt_residual < 1e-8 and sols["qp"].backend == "daqp"


def test_clip_and_scale_solve_the_qp_when_a_row_excludes_the_origin(models):
    model = models["ur5e"]
    cfg, task = _reach(model, "ur5e", [0.2, 0.1, -0.2])
    row = np.zeros(6)
    row[0] = 1.0  # q̇₀ ≤ −0.2 (the closed form has q̇₀ = +0.93): q̇ = 0 breaks it too
    for mode in ("clip", "scale"):
        sol = qpik.Solver([task], [_Plane(row, -0.2)], limit_mode=mode).solve(cfg, 0.01)
        assert sol.qdot[0] <= -0.2 + 1e-9
        assert "solved as the QP" in sol.reason and sol.backend == "daqp"


def test_clip_and_scale_solve_the_qp_while_a_row_demands_a_separation(models):
    """A row that excludes q̇ = 0 makes the tick the QP's even where the fitted command
    meets it (here the closed form, q̇₀ = +0.93, meets q̇₀ ≥ 0.2): the answer is the QP's
    minimiser, the closed form itself, and a separation is never taken by turns of the
    two limit-mode answers."""
    model = models["ur5e"]
    cfg, task = _reach(model, "ur5e", [0.2, 0.1, -0.2])
    row = np.zeros(6)
    row[0] = -1.0  # q̇₀ ≥ 0.2
    closed = qpik.Solver([task], []).solve(cfg, 0.01).qdot
    assert closed[0] > 0.2
    for mode in ("clip", "scale"):
        sol = qpik.Solver([task], [_Plane(row, -0.2)], limit_mode=mode).solve(cfg, 0.01)
        assert sol.backend == "daqp" and "a separation" in sol.reason
        np.testing.assert_allclose(sol.qdot, closed, rtol=0, atol=1e-9)


def test_fallback_with_rows_holds_still_when_nothing_else_is_safe(models, monkeypatch):
    """Two rows that exclude each other are relaxed (``qpik.relaxation``); only when no
    backend answers at all does the configured policy decide: raise, or hold still."""
    model = models["ur5e"]
    cfg, task = _reach(model, "ur5e", [0.2, 0.1, -0.2])
    a, b = np.zeros(6), np.zeros(6)
    a[0], b[0] = 1.0, -1.0  # q̇₀ ≤ −0.3 and q̇₀ ≥ 0.3: infeasible
    limits = [_Plane(a, -0.3), _Plane(b, -0.3)]
    sol = qpik.Solver([task], limits).solve(cfg, 0.01)
    assert sol.status == "relaxed" and sol.qdot[0] == pytest.approx(0.0, abs=1e-9)
    monkeypatch.setattr(
        BackendChain,
        "solve",
        lambda self, P, x0: chain.Answer(None, "failed", "daqp", np.inf, "boom"),
    )
    with pytest.raises(qpik.SolverError):
        qpik.Solver([task], limits).solve(cfg, 0.01)
    sol = qpik.Solver([task], limits, fallback="clip").solve(cfg, 0.01)
    assert sol.status == "fallback" and "holding still" in sol.reason
    np.testing.assert_array_equal(sol.qdot, 0.0)


def test_bad_rows_are_refused_naming_the_limit(models):
    model = models["ur5e"]
    cfg, task = _reach(model, "ur5e", [0.1, 0.0, 0.0])
    for h in (np.nan, -np.inf):
        with pytest.raises(qpik.InvalidValueError, match="_Plane wrote non-finite rows"):
            qpik.Solver([task], [_Plane(np.ones(6), h)]).solve(cfg, 0.01)

    class Miscounted(_Plane):
        def row_names(self):
            return ["one"]

    with pytest.raises(qpik.InvalidValueError, match="1 labels for 2 rows"):
        qpik.Solver([task], [Miscounted(np.ones(6), 1.0)]).solve(cfg, 0.01)
    with pytest.raises(qpik.InvalidValueError, match="MinkLimit"):
        qpik.Solver([task], [object()])


def _panda_hold(constraint_mode, backend="daqp", dt=0.002, seconds=5.0, gain=50.0):
    """The Panda's tool pose held (FrameTask, gain 1/s) while a posture task pulls
    toward a target partly outside the null space: (worst tool drift m, final q, the
    posture target, final solution)."""
    model = qpik.scenes.load("panda")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    cfg.update(cfg.q + np.array([0.2, 0.3, 0.5, 0.3, 0.4, -0.2, 0.1]))  # generic: no aligned axes
    site = SITE["panda"]
    tool = qpik.FrameTask(site, gain=gain, name="tool")
    tool.set_target_from_configuration(cfg)
    p0 = cfg.get_transform_frame_to_world(site, "site").translation()
    q_d = cfg.q + np.array([0.6, 0.3, 0.0, 0.4, 0.0, -0.3, 0.0])
    posture = qpik.PostureTask(model, 0.05, gain=2.0, name="posture")
    posture.set_target(q_d)
    limits = [qpik.VelocityLimit(model), qpik.ConfigurationLimit(model)]
    if constraint_mode == "weighted":
        solver = qpik.Solver([tool, posture], limits, backend=backend)
    else:
        solver = qpik.Solver([posture], limits, backend=backend, **{constraint_mode: [tool]})
    worst = 0.0
    for _ in range(round(seconds / dt)):
        sol = solver.solve(cfg, dt)
        cfg.integrate_inplace(sol.qdot, dt)
        p = cfg.get_transform_frame_to_world(site, "site").translation()
        worst = max(worst, float(np.linalg.norm(p - p0)))
    return worst, cfg, q_d, sol


@pytest.mark.parametrize("backend", ["daqp", "osqp", "proxqp"])
@pytest.mark.parametrize("kind", ["constraints", "primary"])
def test_a_held_tool_pose_stays_while_the_posture_uses_the_null_space(kind, backend):
    """Issue #8, item 4: as a constraint (or the primary level) the tool stays within
    1e-6 m — what is left is the first-order integration's drift, O(dt·|q̇|²/K) — and
    the posture converges as far as the null space allows; as a weighted task with the
    same gains the tool drifts by half a millimetre (2.6 mm at gain 10)."""
    worst, cfg, q_d, sol = _panda_hold(kind, backend)
    assert worst < 1e-6
    start = np.linalg.norm([0.6, 0.3, 0.0, 0.4, 0.0, -0.3, 0.0])
    assert np.linalg.norm(q_d - cfg.q) < start - 0.05  # it moved
    # Converged: what is left of the posture error is orthogonal to the null space.
    J = np.vstack([cfg.get_frame_jacobian(SITE["panda"], "site")])
    null = np.linalg.svd(J)[2][-1]
    assert abs(null @ (q_d - cfg.q)) < 1e-3
    assert "tool" not in sol.task_residuals() and sol.status == "optimal"


def test_the_same_pose_as_a_weighted_task_drifts():
    worst, *_ = _panda_hold("weighted")
    assert worst > 1e-4


def test_primary_level_is_feasible_when_constraints_are_not(models):
    """A target far away: as a hard constraint the tool's v* = K e exceeds the speed
    limits (infeasible: the constraint is relaxed to the best the limits allow, and the
    tick says so); as the primary level it is the best feasible motion, and the
    secondary task keeps out of its way."""
    model = models["panda"]
    cfg = qpik.Configuration.from_keyframe(model, "home")
    tool = qpik.FrameTask(SITE["panda"], orientation_cost=0.0, gain=50.0, name="tool")
    p = cfg.get_transform_frame_to_world(SITE["panda"], "site").translation()
    T = np.eye(4)
    T[:3, 3] = p + np.array([0.3, 0.2, -0.2])
    tool.set_target(T)
    posture = qpik.PostureTask(model, 0.1, name="posture")
    posture.set_target(cfg.q + 0.3)
    limits = [qpik.VelocityLimit(model)]
    hard = qpik.Solver([posture], limits, constraints=[tool]).solve(cfg, 0.01)
    assert hard.status == "relaxed" and "constraints tool (by " in hard.reason
    level1 = qpik.Solver([tool], limits).solve(cfg, 0.01)
    # Relaxed, the constraint is met as closely as the limits permit: level 1's motion.
    np.testing.assert_allclose(
        level1.task_jacobian @ hard.qdot, level1.task_jacobian @ level1.qdot, atol=1e-6
    )
    sol = qpik.Solver([posture], limits, primary=[tool]).solve(cfg, 0.01)
    J = level1.task_jacobian
    np.testing.assert_allclose(J @ sol.qdot, J @ level1.qdot, atol=1e-9)
    assert np.any(sol.at_velocity_limit) and sol.status == "optimal" and not sol.reason


def test_constraints_refuse_clip_and_scale_and_speed_scaling(models):
    model = models["ur5e"]
    task = qpik.FrameTask(SITE["ur5e"])
    posture = qpik.PostureTask(model, 0.1)
    with pytest.raises(qpik.InvalidValueError, match="limit_mode 'qp'"):
        qpik.Solver([posture], limit_mode="clip", constraints=[task])
    with pytest.raises(qpik.InvalidValueError, match="row tasks"):
        qpik.Solver([task], constraints=[qpik.DampingTask(model, 0.1)])
    with pytest.raises(qpik.InvalidValueError, match="same task"):
        qpik.Solver([task], constraints=[task])


@pytest.mark.parametrize("name", QP_BACKENDS)
def test_constraints_through_every_backend(models, name):
    """One tick with a constraint task on each backend equals daqp's (and meets it)."""
    model = models["ur5e"]
    cfg, task = _reach(model, "ur5e", [0.01, 0.0, 0.0])  # 0.05 m/s: feasible
    posture = qpik.PostureTask(model, 0.1)
    posture.set_target(cfg.q + 0.5)
    limits = [qpik.VelocityLimit(model, 0.3)]
    ref = qpik.Solver([posture], limits, constraints=[task]).solve(cfg, 0.01)
    sol = qpik.Solver([posture], limits, backend=name, constraints=[task], always_qp=True).solve(
        cfg, 0.01
    )
    np.testing.assert_allclose(sol.qdot, ref.qdot, atol=1e-5)
    assert ref.active_constraints and sol.backend == name  # a bound binds; no rescue


def test_chain_rescues_a_backend_without_rows():
    P = random_problem(np.random.default_rng(8))
    closed = backends.make("closed_form")
    answer = BackendChain(closed, "closed_form").solve(P, np.zeros(6))
    assert answer.backend == "daqp" and row_violation(P, answer.x) < 1e-10


def test_fast_row_checks_equal_the_plain_ones():
    """``problem_checks.rows_ok`` and ``handling.rows_met`` run on floats; the plain NumPy
    versions decide the same on NaN, ±inf and overflowing entries."""
    from qpik.problem_checks import rows_ok

    rng = np.random.default_rng(9)
    specials = [np.nan, np.inf, -np.inf, 1e308, -1e308]
    for _ in range(400):
        G, h, x = rng.normal(size=(4, 3)), rng.normal(size=4), rng.normal(size=3)
        for M in (G, h):
            if rng.random() < 0.5:
                M.flat[rng.integers(M.size)] = specials[rng.integers(len(specials))]
        plain_ok = bool(np.isfinite(G).all() and np.all(h > -np.inf))
        assert rows_ok(G, h) == plain_ok
        if np.isfinite(G).all():
            assert handling.rows_met(x, G, h) == bool(np.all(G @ x <= h))


def test_a_point_on_a_live_row_is_found_as_on_every_row():
    """``handling.on_a_row`` over the live rows (floats) and over every row (NumPy) agree
    when the other rows are inactive, at points on, just inside and outside a row."""
    rng = np.random.default_rng(11)
    found = 0
    for _ in range(300):
        G, h, x = rng.normal(size=(6, 4)), rng.normal(size=6), rng.normal(size=4)
        live = sorted(rng.choice(6, size=rng.integers(0, 4), replace=False).tolist())
        dead = [i for i in range(6) if i not in live]
        G[dead], h[dead] = 0.0, np.inf
        if live and rng.random() < 0.5:  # on a row, to rounding or just inside it
            i = live[0]
            h[i] = float(G[i] @ x) + rng.choice([0.0, 1e-13, 1e-9])
        on = handling.on_a_row(x, G, h, live, 1e-12)
        assert on == handling.on_a_row(x, G, h, None, 1e-12)
        assert on == handling.on_a_row(x, G, h, live + dead, 1e-12)  # inactive ones listed
        found += on
    assert 0 < found < 300


class _Push(qpik.BoxLimit):
    """Test box: joint 0 must move at ≥ 0.1 rad/s (as from outside its range)."""

    kind = qpik.BoxKind.POSITION

    def compute_box(self, configuration, dt, qdot_prev):
        lo, hi = np.full(configuration.model.nv, -np.inf), np.full(configuration.model.nv, np.inf)
        lo[0] = 0.1
        return qpik.Box(lo, hi, self.kind)


def test_clip_and_scale_never_leave_a_box_that_excludes_the_origin(models):
    """The rows' common factor would pull joint 0 below its lower bound 0.1: the QP
    answers instead (review finding)."""
    model = models["ur5e"]
    cfg, task = _reach(model, "ur5e", [0.3, 0.3, 0.0])
    for mode in ("clip", "scale"):
        sol = qpik.Solver([task], [_Push(), _Plane(np.ones(6), 0.05)], limit_mode=mode).solve(
            cfg, 0.01
        )
        assert handling.inside(sol.qdot, sol.lower, sol.upper)
        assert sol.qdot.sum() <= 0.05 + 1e-9 and "solved as the QP" in sol.reason


def test_primary_levels_share_the_previous_command(models):
    """Setting ``previous_command`` reaches level 1 too: with an acceleration limit the
    next command stays within a·dt of it (review finding)."""
    model = models["panda"]
    cfg, tool = _reach(model, "panda", [0.1, 0.0, 0.0])
    posture = qpik.PostureTask(model, 1e-2)
    posture.set_target(cfg.q)
    solver = qpik.Solver([posture], [qpik.AccelerationLimit(model, 1.0)], primary=[tool])
    for _ in range(5):
        solver.solve(cfg, 0.01)
    solver.previous_command = np.zeros(model.nv)  # the plant did not move
    sol = solver.solve(cfg, 0.01)
    assert np.abs(sol.qdot).max() <= 0.01 + 1e-12 and sol.status == "optimal"


def test_primary_rows_follow_a_constraint_that_changes_its_row_count(models):
    model = models["panda"]
    cfg = qpik.Configuration.from_keyframe(model, "home")
    hold = qpik.FrameTask("tcp", model=model, name="hold")
    hold.set_target_from_configuration(cfg)
    elbow = qpik.FrameTask("link4", "body", model=model, orientation_cost=0.0, gain=50.0)
    T = cfg.get_transform_frame_to_world("link4", "body").as_matrix()
    T[:3, 3] += [0.0, 0.05, 0.0]
    elbow.set_target(T)
    posture = qpik.PostureTask(model, 1e-2)
    posture.set_target(cfg.q)
    limits = [qpik.VelocityLimit(model, 0.5)]
    solver = qpik.Solver([posture], limits, constraints=[hold], primary=[elbow])
    hold.set_orientation_cost(0.0)  # 6 rows → 3: the primary rows move up in E
    sol = solver.solve(cfg, 0.01)
    P = solver.problem
    level1 = qpik.Solver([elbow], limits, constraints=[hold]).solve(cfg, 0.01).qdot
    np.testing.assert_allclose(P.E[3:] @ sol.qdot, P.E[3:] @ level1, atol=1e-9)
    assert sol.status == "optimal" and not sol.reason


@pytest.mark.parametrize("row", ["inactive", "active"])
def test_the_check_with_rows_catches_a_point_just_short_of_its_bound(row):
    """0.9e-6 rad/s short of a binding bound is not optimal to 1e-8, whether the rows
    are inactive this tick (the exact box check) or active (the NNLS check, where the
    complementarity term catches it)."""
    P = Problem(2, 2, 1, 0)
    P.A[:] = np.eye(2)
    P.b[:] = [5.0, 0.3]
    P.diag[:] = 1e-6
    P.lower[:], P.upper[:] = -1.0, 1.0
    if row == "active":  # x₁ ≤ 0.3: binding at the optimum (1, 0.3)
        P.G[0], P.h[0] = [0.0, 1.0], 0.3
    x = backends.make("daqp").solve(P, np.zeros(2)).x
    assert kkt_residual(P, x) < 1e-12
    y = x.copy()
    y[0] -= 9e-7
    assert kkt_residual(P, y) > 1e-8

"""Infeasible ticks (``qpik.relaxation``): which constraint gives way, in what order and
by how much — on small problems whose answer is known, and on the arms where the limits
exclude each other: collision rows with an acceleration limit, a start inside the
safety distance, starts in penetration."""

import functools

import mujoco
import numpy as np
import pytest

import qpik
from qpik import backends
from qpik.limits.collision_avoidance_limit import CollisionAvoidanceLimit, collision_pairs
from qpik.limits.rows import RowLimit, write_inactive
from qpik.relaxation import ROOM, Relaxer

from helpers import SITE, pose_matrix, slow_but

DT = 0.002
D_S = 0.005  # the collision limit's default safety distance (m)
QP_BACKENDS = [n for n in backends.available() if n != backends.CLOSED_FORM]
SOLVERS = [n for n in QP_BACKENDS if not n.startswith("qpsolvers:")]  # one path per solver


class Plane(RowLimit):
    """Fixed rows ``G q̇ ≤ h``."""

    def __init__(self, G, h, name="plane"):
        self.G, self.h, self.name = np.atleast_2d(G), np.atleast_1d(h), name

    def num_rows(self, model):
        return len(self.h)

    def compute_rows(self, configuration, dt, qdot_prev, G, h):
        write_inactive(G, h)
        G[:], h[:] = self.G, self.h

    def row_names(self):
        return [f"{self.name}[{i}]" for i in range(len(self.h))]


@functools.cache
def load(scene):
    return qpik.scenes.load(scene)


def unit(i, nv=6, value=1.0):
    row = np.zeros(nv)
    row[i] = value
    return row


def reaching(scene="ur5e", offset=(0.2, 0.1, -0.2)):
    model = load(scene)
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask(SITE[scene], orientation_cost=0.0, gain=5.0, model=model)
    p = cfg.data.site(SITE[scene]).xpos
    task.set_target(pose_matrix(p + np.array(offset)))
    return model, cfg, task


# -- the policy on problems whose answer is known ------------------------------------------


def test_rows_that_allow_approach_never_give_way():
    """q̇₀ ≤ −0.5 (a pair inside d_s asking for separation) against q̇₀ ≥ −0.2 (a pair
    that may approach at 0.2): the second row holds, the first gives up 0.3 of its
    demand — the least — and the reason names it."""
    _model, cfg, task = reaching()
    limit = Plane([unit(0), unit(0, value=-1.0)], [-0.5, 0.2])
    sol = qpik.Solver([task], [limit]).solve(cfg, 0.01)
    assert sol.status == "relaxed" and sol.backend == "daqp"
    assert -0.2 - 1e-9 <= sol.qdot[0] <= -0.2 + ROOM * 0.3 + 1e-9  # the second row holds
    assert "rows plane[0] (by 0.3)" in sol.reason and "plane[1]" not in sol.reason
    assert sol.kkt_residual <= 1e-8  # the relaxed problem's answer, checked


def test_separation_is_never_relaxed_into_approach():
    """Two rows that both demand separation along opposite directions of one joint:
    each gives way to ``ḋ ≥ 0`` (q̇₀ = 0) and no further, although the task pulls."""
    _model, cfg, task = reaching()
    limit = Plane([unit(0), unit(0, value=-1.0)], [-0.3, -0.1])
    sol = qpik.Solver([task], [limit]).solve(cfg, 0.01)
    assert sol.status == "relaxed" and sol.qdot[0] == pytest.approx(0.0, abs=1e-12)
    assert "plane[0] (by 0.3)" in sol.reason and "plane[1] (by 0.1)" in sol.reason


def test_rows_give_way_only_to_what_the_speed_limits_allow():
    """A row that demands q̇₀ ≥ 2 rad/s of a joint limited to 1 rad/s gives way by the
    least, 1 rad/s (and ``ROOM`` of that), and the task takes the rest."""
    model, cfg, task = reaching()
    limits = [qpik.VelocityLimit(model, 1.0), Plane(unit(0, value=-1.0), -2.0)]
    sol = qpik.Solver([task], limits).solve(cfg, 0.01)
    assert sol.status == "relaxed" and "plane[0] (by 1)" in sol.reason
    assert 1.0 - ROOM - 1e-12 <= sol.qdot[0] <= 1.0
    assert np.all(np.abs(sol.qdot) <= 1.0 + 1e-12)


def test_the_acceleration_limit_gives_way_to_a_row_by_the_least():
    """Moving at +1 rad/s, a row demands q̇₀ ≤ −0.5 at once; the acceleration limit
    (5 rad/s², 0.05 rad/s per 10 ms tick) gives way on joint 0 only, by 1.45 rad/s;
    the other joints keep it."""
    model, cfg, task = reaching()
    accel = qpik.AccelerationLimit(model, 5.0)
    limits = [qpik.VelocityLimit(model), accel, Plane(unit(0), -0.5)]
    solver = qpik.Solver([task], limits)
    solver.previous_command = unit(0)
    sol = solver.solve(cfg, 0.01)
    assert sol.status == "relaxed"
    assert sol.qdot[0] == pytest.approx(-0.5, abs=1e-9)
    assert "the acceleration limit on shoulder_pan_joint (by 1.45 rad/s)" in sol.reason
    assert "rows" not in sol.reason  # the row itself was met
    change = np.abs(sol.qdot - unit(0))
    assert np.all(change[1:] <= 0.05 + 1e-12)
    assert sol.lower[0] <= sol.qdot[0] <= sol.upper[0]  # the tick's box is the relaxed one


def test_a_feasible_problem_is_not_relaxed():
    """Nothing to relax (a failure would be the backend's): the problem is left as it
    was and the configured policy acts."""
    model, cfg, task = reaching()
    limits = [qpik.VelocityLimit(model, 0.1), qpik.AccelerationLimit(model, 5.0)]
    solver = qpik.Solver([task], limits)
    solver.solve(cfg, 0.01)  # the boxes bind: a QP tick
    P = solver.problem
    before = [P.lower.copy(), P.upper.copy()]
    relaxation = Relaxer().relax(P)
    assert relaxation is not None and not relaxation
    np.testing.assert_array_equal(P.lower, before[0])
    np.testing.assert_array_equal(P.upper, before[1])


def test_relaxation_leaves_the_problem_as_it_was_when_the_tasks_fail(monkeypatch):
    """When even the relaxed problem finds no backend answer, the command is the last
    stage's least-violating one (it meets every relaxed constraint), and says so."""
    model, cfg, task = reaching()
    limits = [qpik.VelocityLimit(model, 1.0), Plane(unit(0, value=-1.0), -2.0)]
    solver = qpik.Solver([task], limits)
    real = backends.chain.BackendChain.solve
    calls = []

    def fail_the_main_chain(self, P, x0):
        if self is solver._step._chain:
            calls.append(P)
            return backends.chain.Answer(None, "failed", "daqp", np.inf, "boom")
        return real(self, P, x0)

    monkeypatch.setattr(backends.chain.BackendChain, "solve", fail_the_main_chain)
    sol = solver.solve(cfg, 0.01)
    assert len(calls) == 2  # the problem, then the relaxed one
    assert sol.status == "relaxed" and sol.backend == "relaxation"
    assert "no room left" in sol.reason
    assert sol.qdot[0] == pytest.approx(1.0, abs=1e-9)
    assert np.all(np.abs(sol.qdot) <= 1.0 + 1e-12)


def test_constraint_tasks_give_way_after_the_rows():
    """A constraint task whose motion crosses a row: the row holds, and the constraint
    is met as closely as the row and the boxes permit — its task velocity is the best
    the limits allow (that of the task alone, undamped, under the same limits)."""
    model, cfg, task = reaching()
    free = qpik.Solver([task], [qpik.VelocityLimit(model)]).solve(cfg, 0.01)
    row = unit(0, value=np.sign(free.qdot[0]))  # forbids the sign joint 0 wants
    limits = [qpik.VelocityLimit(model), Plane(row, 0.0)]
    posture = qpik.PostureTask(model, 0.1)
    posture.set_target(cfg.q)
    sol = qpik.Solver([posture], limits, constraints=[task]).solve(cfg, 0.01)
    assert sol.status == "relaxed" and "constraints FrameTask[0] (by " in sol.reason
    assert row @ sol.qdot <= 1e-12
    best = qpik.Solver([task], limits, damping=0.0).solve(cfg, 0.01)
    J = best.task_jacobian
    np.testing.assert_allclose(J @ sol.qdot, J @ best.qdot, atol=1e-6)


# -- on the arms ---------------------------------------------------------------------------


def distances(model, data, pairs):
    return np.array([mujoco.mj_geomDistance(model, data, a, b, 10.0, None) for a, b in pairs])


def waypoints(model, rng, n):
    """Targets (m): the arm's own geoms at home, points under the floor, random ones."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_kinematics(model, data)
    own = [data.geom_xpos[g] for g in range(model.ngeom) if model.geom_contype[g] and g != 0]
    under = rng.uniform([-0.5, -0.5, -0.3], [0.5, 0.5, -0.05], size=(3, 3))
    free = rng.uniform([-0.6, -0.6, 0.0], [0.6, 0.6, 0.8], size=(n - len(own) - 3, 3))
    return np.vstack([own, under, free])[rng.permutation(n)]


CASES = [
    (scene, backend, mode)
    for scene in ("ur5e", "panda")
    for backend in SOLVERS
    for mode in ("qp", "clip", "scale")
]


@pytest.mark.parametrize(
    ("scene", "backend", "mode"),
    slow_but(CASES, fast=[("ur5e", "daqp", "qp"), ("panda", "daqp", "clip")]),
)
def test_fast_motion_into_collisions_with_an_acceleration_limit(scene, backend, mode):
    """The tool chases targets inside the arm and under the floor (K = 20 /s) with every
    collision pair and a 20 rad/s² acceleration limit: no tick raises; where the rows
    and the acceleration box exclude each other the acceleration limit gives way (and
    only it); no pair comes closer than d_s − 1 mm; the speed and range limits hold."""
    ticks = 2000
    model = load(scene)
    pairs = collision_pairs(model)
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask(SITE[scene], orientation_cost=0.0, gain=20.0, model=model)
    points = waypoints(model, np.random.default_rng(7), ticks // 100)
    speed = qpik.scenes.velocity_limits(model)
    limits = [
        qpik.VelocityLimit(model),
        qpik.ConfigurationLimit(model),
        qpik.AccelerationLimit(model, 20.0),
        CollisionAvoidanceLimit(model, pairs),
    ]
    solver = qpik.Solver([task], limits, backend=backend, limit_mode=mode)
    relaxed, closest = 0, np.inf
    for t in range(ticks):
        if t % 100 == 0:
            task.set_target(pose_matrix(points[t // 100]))
        sol = solver.solve(cfg, DT)
        if sol.status == "relaxed":
            relaxed += 1
            assert "the acceleration limit on" in sol.reason and "rows collision" not in sol.reason
        assert np.all(np.abs(sol.qdot) <= speed * (1 + 1e-9)), t
        cfg.integrate_inplace(sol.qdot, DT)
        closest = min(closest, distances(model, cfg.data, pairs).min())
    assert relaxed > 0  # the case was met
    assert closest >= D_S - 1e-3


def test_a_start_inside_the_safety_distance_separates_as_fast_as_the_limits_permit():
    """The Panda at "home" with every pair and d_s = 20 mm: link5–link7 are 16.1 mm apart
    and the speed limits cannot give the demanded separation. Every tick is relaxed on
    that row only, the pair's distance never shrinks, and it grows."""
    model = load("panda")
    pairs = collision_pairs(model)
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask(SITE["panda"], model=model)
    task.set_target_from_configuration(cfg)
    limit = CollisionAvoidanceLimit(
        model, pairs, minimum_distance_from_collisions=0.02, collision_detection_distance=0.05
    )
    solver = qpik.Solver([task], [qpik.VelocityLimit(model), qpik.ConfigurationLimit(model), limit])
    k = next(i for i, name in enumerate(limit.row_names()) if "link5–link7" in name)
    d = [distances(model, cfg.data, pairs)[k]]
    assert d[0] == pytest.approx(0.0161, abs=1e-4)
    for _ in range(100):
        sol = solver.solve(cfg, DT)
        assert sol.status == "relaxed" and "rows collision: link5–link7 (by " in sol.reason
        assert np.linalg.norm(sol.qdot) > 0.1  # moving
        cfg.integrate_inplace(sol.qdot, DT)
        d.append(distances(model, cfg.data, pairs)[k])
    assert np.all(np.diff(d) >= -1e-7)
    assert d[-1] > d[0] + 1e-3


def penetrating_starts(scene, n, seed=3):
    """``n`` random configurations whose deepest pair is 5–40 mm in penetration."""
    model = load(scene)
    pairs = collision_pairs(model)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        data.qpos[:] = rng.uniform(model.jnt_range[:, 0], model.jnt_range[:, 1])
        mujoco.mj_kinematics(model, data)
        if -0.04 <= distances(model, data, pairs).min() <= -0.005:
            out.append(data.qpos.copy())
    return out


@pytest.mark.parametrize("backend", slow_but(SOLVERS, fast=["daqp"]))
@pytest.mark.parametrize("scene", ["ur5e", "panda"])
def test_starts_in_penetration_come_out(scene, backend):
    """Random starts 5–40 mm in penetration, the tool task holding its pose: no tick
    raises; every penetrating pair's distance never shrinks while it is inside d_s;
    every pair ends within 1 mm of d_s or beyond."""
    model = load(scene)
    pairs = collision_pairs(model)
    speed = qpik.scenes.velocity_limits(model)
    for q in penetrating_starts(scene, 12 if backend == "daqp" else 4):
        cfg = qpik.Configuration(model, q)
        task = qpik.FrameTask(SITE[scene], model=model)
        task.set_target_from_configuration(cfg)
        limits = [
            qpik.VelocityLimit(model),
            qpik.ConfigurationLimit(model),
            CollisionAvoidanceLimit(model, pairs),
        ]
        solver = qpik.Solver([task], limits, backend=backend)
        d = distances(model, cfg.data, pairs)
        for _ in range(300):
            sol = solver.solve(cfg, DT)
            assert np.all(np.abs(sol.qdot) <= speed * (1 + 1e-9))
            cfg.integrate_inplace(sol.qdot, DT)
            new = distances(model, cfg.data, pairs)
            inside = d < D_S - 1e-4
            assert np.all(new[inside] >= d[inside] - 2e-5), (new - d)[inside].min()
            d = new
        assert d.min() >= D_S - 1e-3, d.min()

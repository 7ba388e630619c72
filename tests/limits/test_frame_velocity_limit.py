"""Cartesian speed limits (``FrameVelocityLimit``) and singularity speed scaling
(``SingularitySpeedScaling``): the rows against finite differences, the polytope's
overshoot bound, the rows around the motion, the factor along a path into the UR5e's
straight-arm singularity; then both through the Solver."""

import functools
import itertools
import math
import warnings

import mink
import mujoco
import numpy as np
import pytest

import qpik
from qpik import backends
from qpik.exceptions import InvalidFrameError, InvalidValueError, UnknownNameError
from qpik.limits.frame_velocity_limit import (
    CAP_TILT,
    LOCAL_DIRECTIONS,
    RINGS,
    ROWS_PER_BOUND,
    FrameVelocityLimit,
    inscribed_bounds,
    polytope_directions,
    polytope_vertices,
    reach,
)
from qpik.problem import build_problem
from qpik.speed_scaling import SingularitySpeedScaling

from helpers import pose_matrix, random_q

# A frame of each type on a distal link of each arm.
FRAMES = {
    "ur5e": {"site": "attachment_site", "body": "wrist_3_link", "geom": "wrist_2"},
    "panda": {"site": "tcp", "body": "hand", "geom": "link4"},
}
FRAME_CASES = [(s, t) for s in FRAMES for t in ("site", "body", "geom")]
_POS = {"site": "site_xpos", "body": "xpos", "geom": "geom_xpos"}
_MAT = {"site": "site_xmat", "body": "xmat", "geom": "geom_xmat"}
_OBJ = {"site": mujoco.mjtObj.mjOBJ_SITE, "body": mujoco.mjtObj.mjOBJ_BODY}
_OBJ["geom"] = mujoco.mjtObj.mjOBJ_GEOM


@functools.cache
def load(name):
    return qpik.scenes.load(name)


def frame_pose(model, q, frame_type, fid):
    """Position (m) and rotation of a frame at configuration ``q`` (a fresh MjData)."""
    data = mujoco.MjData(model)
    data.qpos[:] = q
    mujoco.mj_kinematics(model, data)
    p = getattr(data, _POS[frame_type])[fid].copy()
    R = getattr(data, _MAT[frame_type])[fid].reshape(3, 3).copy()
    return p, R


def fd_twist(model, q, qdot, frame_type, fid, eps=1e-6):
    """The frame's world linear velocity and world angular velocity for ``qdot``, by
    central differences of the pose along ``q ⊕ ±eps·qdot`` (the rotation through the
    SO(3) log of the relative rotation: R(+) R(−)ᵀ = exp(2 eps [ω]×))."""
    poses = []
    for sign in (1.0, -1.0):
        qs = q.copy()
        mujoco.mj_integratePos(model, qs, qdot, sign * eps)
        poses.append(frame_pose(model, qs, frame_type, fid))
    (p1, R1), (p2, R2) = poses
    v = (p1 - p2) / (2 * eps)
    w = (mink.SO3.from_matrix(R1) @ mink.SO3.from_matrix(R2).inverse()).log() / (2 * eps)
    return v, w


def jacobians(model, cfg, frame_type, fid):
    """MuJoCo's world-aligned (J_v, J_ω) of the frame."""
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    func = {"site": mujoco.mj_jacSite, "body": mujoco.mj_jacBody, "geom": mujoco.mj_jacGeom}
    func[frame_type](model, cfg.data, jacp, jacr, fid)
    return jacp, jacr


def rows_of(limit, cfg, qdot_prev, dt=0.01):
    n = limit.num_rows(cfg.model)
    G, h = np.full((n, cfg.model.nv), np.nan), np.full(n, np.nan)
    limit.compute_rows(cfg, dt, qdot_prev, G, h)
    return G, h


def radial(N, u):
    """How far the polytope ``N x ≤ 1`` reaches along each unit row of ``u``: 1/max N u."""
    return 1.0 / np.max(u @ N.T, axis=1)


def unit_vectors(rng, count):
    u = rng.normal(size=(count, 3))
    return u / np.linalg.norm(u, axis=1, keepdims=True)


# -- the polytope -------------------------------------------------------------------------


def test_directions_are_unit_rings_around_d():
    """62 unit normals in the basis (d, e1, e2): d, then each ring at its tilt."""
    N = LOCAL_DIRECTIONS
    assert N.shape == (ROWS_PER_BOUND, 3) == (62, 3)
    np.testing.assert_allclose(np.linalg.norm(N, axis=1), 1.0, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(N[0], [1.0, 0.0, 0.0])
    tilts = np.degrees(np.arccos(np.clip(N[1:, 0], -1, 1)))
    expected = [t for t, count, _ in RINGS for _ in range(count)]
    np.testing.assert_allclose(tilts, expected, atol=1e-9)
    assert len({tuple(np.round(n, 12)) for n in N}) == 62


def test_the_polytope_is_inscribed_in_the_ball():
    """Every vertex of ``N v ≤ c`` (Qhull, and by brute force over triples of rows) is
    on or inside the unit ball, and the farthest is on it: no velocity that meets the
    rows is faster than the limit."""
    N, c = LOCAL_DIRECTIONS, inscribed_bounds()
    assert np.all((c > 0) & (c <= 1))
    radius = np.linalg.norm(polytope_vertices(N, c), axis=1)
    assert radius.max() == pytest.approx(1.0, abs=1e-14) and radius.max() <= 1.0 + 1e-15
    best = 0.0
    for rows in itertools.combinations(range(len(N)), 3):
        M = N[list(rows)]
        if abs(np.linalg.det(M)) < 1e-9:
            continue
        x = np.linalg.solve(M, c[list(rows)])
        if np.all(N @ x <= c + 1e-12):
            best = max(best, float(np.linalg.norm(x)))
    assert best <= 1.0 + 1e-12
    # The cap's rows are tangent to one sphere; its radius and the nearest facet.
    cap = N[:, 0] >= math.cos(math.radians(CAP_TILT)) - 1e-12
    assert np.ptp(c[cap]) == 0.0 and c[cap][0] == pytest.approx(0.9932, abs=1e-4)
    assert c.min() == pytest.approx(0.8853, abs=1e-4)


def test_reach_along_the_motion_and_everywhere():
    """The polytope reaches ≥ 0.993 of the limit within 16° of d, ≥ 0.97 within 28°,
    ≥ 0.885 anywhere, and never beyond 1 — checked on random velocities too."""
    rng = np.random.default_rng(1)
    c = inscribed_bounds()
    for _ in range(5):
        d = rng.normal(size=3)
        N = polytope_directions(d)
        d /= np.linalg.norm(d)
        u = unit_vectors(rng, 20_000)
        r = reach(c, N, u)
        tilt = np.degrees(np.arccos(np.clip(u @ d, -1, 1)))
        assert r.max() <= 1.0 + 1e-12
        assert r[tilt <= 16].min() >= 0.993 and r[tilt <= 28].min() >= 0.97
        assert r.min() >= 0.885
        assert reach(c, N, d[None])[0] == pytest.approx(c[0], rel=1e-12)
        v = u * 1.3 * rng.uniform(0, 1, (len(u), 1)) ** (1 / 3)  # the literal claim
        inside = v[np.all(v @ N.T <= c, axis=1)]
        assert len(inside) > 1000 and np.linalg.norm(inside, axis=1).max() <= 1.0 + 1e-12
    np.testing.assert_allclose(polytope_directions(None)[0], [0.0, 0.0, 1.0])  # from rest


def _project(N, bounds, target):
    """The point of ``N v ≤ bounds`` nearest ``target`` (a 3-variable QP)."""
    quadprog = pytest.importorskip("quadprog")
    return quadprog.solve_qp(np.eye(3), target, -N.T, -bounds)[0]


# -- the rows -------------------------------------------------------------------------------


@pytest.mark.parametrize(("scene", "frame_type"), FRAME_CASES)
def test_rows_match_finite_differences(scene, frame_type):
    """Each row's n_kᵀ J q̇ equals n_kᵀ of the finite-difference twist of the frame:
    linear rows from the position, angular rows from the SO(3) log; the directions
    around the motion from the finite-difference twist of q̇_prev."""
    model = load(scene)
    name = FRAMES[scene][frame_type]
    fid = mujoco.mj_name2id(model, _OBJ[frame_type], name)
    limit = FrameVelocityLimit(name, frame_type, max_linear=0.3, max_angular=1.2, model=model)
    rng = np.random.default_rng(4)
    for _ in range(5):
        q = random_q(model, rng)
        cfg = qpik.Configuration(model, q)
        qdot, qdot_prev = rng.uniform(-1, 1, model.nv), rng.uniform(-1, 1, model.nv)
        G, h = rows_of(limit, cfg, qdot_prev)
        assert G.shape == (2 * ROWS_PER_BOUND, model.nv)
        v, w = fd_twist(model, q, qdot, frame_type, fid)
        v_prev, w_prev = fd_twist(model, q, qdot_prev, frame_type, fid)
        lin, ang = G[:ROWS_PER_BOUND], G[ROWS_PER_BOUND:]
        np.testing.assert_allclose(lin @ qdot, polytope_directions(v_prev) @ v, atol=1e-6)
        np.testing.assert_allclose(ang @ qdot, polytope_directions(w_prev) @ w, atol=1e-6)
        np.testing.assert_array_equal(h[:ROWS_PER_BOUND], 0.3 * inscribed_bounds())
        np.testing.assert_array_equal(h[ROWS_PER_BOUND:], 1.2 * inscribed_bounds())
        # And exactly the reference: polytope_directions(J q̇_prev) @ J (MuJoCo's J).
        Jv, Jw = jacobians(model, cfg, frame_type, fid)
        np.testing.assert_allclose(lin, polytope_directions(Jv @ qdot_prev) @ Jv, atol=1e-12)
        np.testing.assert_allclose(ang, polytope_directions(Jw @ qdot_prev) @ Jw, atol=1e-12)


@pytest.mark.parametrize("scene", list(FRAMES))
def test_the_rows_bound_the_speed_in_the_direction_of_motion(scene):
    """q̇_prev scaled to the polytope's reach along d = J q̇_prev/‖J q̇_prev‖ meets every
    row with the one along d active; 1e-6 faster breaks it; the speed there is c₀ v_max."""
    model = load(scene)
    site = FRAMES[scene]["site"]
    v_max = 0.25
    limit = FrameVelocityLimit(site, max_linear=v_max, model=model)
    c0 = inscribed_bounds()[0]
    rng = np.random.default_rng(5)
    for _ in range(10):
        cfg = qpik.Configuration(model, random_q(model, rng))
        qdot_prev = rng.uniform(-1, 1, model.nv)
        G, h = rows_of(limit, cfg, qdot_prev)
        Jv, _ = jacobians(model, cfg, "site", model.site(site).id)
        speed = float(np.linalg.norm(Jv @ qdot_prev))
        assert G[0] @ qdot_prev == pytest.approx(speed, rel=1e-12)
        assert limit.row_names()[0] == f"frame speed: {site} linear (motion)"
        at_limit = qdot_prev * (c0 * v_max / speed)
        slack = h - G @ at_limit
        assert slack.min() >= -1e-12 and abs(slack[0]) <= 1e-12
        assert (G @ (at_limit * (1 + 1e-6)))[0] > h[0]


def test_a_still_wish_lays_the_rows_around_world_z(ur5e):
    """A wish moving the frame at less than 1e-6 of the limit carries no direction: the
    rows are laid around world +z; above, around its motion. Every row is active either
    way; a non-finite wish gives no direction either."""
    model, cfg, _ = ur5e
    v_max = 0.25
    limit = FrameVelocityLimit("attachment_site", max_linear=v_max, max_angular=1.0, model=model)
    Jv, _Jw = jacobians(model, cfg, "site", model.site("attachment_site").id)
    G, h = rows_of(limit, cfg, np.zeros(model.nv))
    assert np.all(np.isfinite(h)) and np.all(np.linalg.norm(G, axis=1) > 0)
    np.testing.assert_allclose(G[:62], polytope_directions(None) @ Jv, atol=1e-15)
    qdot = np.linalg.pinv(Jv) @ np.array([1.0, 0.0, 0.0])  # the frame at 1 m/s along x
    for speed, along_x in ((0.5e-6 * v_max, False), (2e-6 * v_max, True)):
        G, _ = rows_of(limit, cfg, qdot * speed)
        d = np.array([1.0, 0.0, 0.0]) if along_x else np.array([0.0, 0.0, 1.0])
        np.testing.assert_allclose(G[0], d @ Jv, atol=1e-9)
    with np.errstate(invalid="ignore"):
        G, _ = rows_of(limit, cfg, np.full(model.nv, np.inf))
    np.testing.assert_allclose(G[:62], polytope_directions(None) @ Jv, atol=1e-15)


def test_row_names_and_counts(ur5e):
    model, cfg, _ = ur5e
    both = FrameVelocityLimit("attachment_site", max_linear=0.2, max_angular=1.0, model=model)
    assert both.num_rows(model) == 124 == len(both.row_names())
    names = both.row_names()
    assert names[0] == "frame speed: attachment_site linear (motion)"
    assert names[1] == "frame speed: attachment_site linear (motion, 1.5° ring 1/6)"
    assert names[61] == "frame speed: attachment_site linear (motion, 155° ring 4/4)"
    assert names[62] == "frame speed: attachment_site angular (motion)"
    assert len(set(names)) == 124
    angular = FrameVelocityLimit("attachment_site", max_angular=1.0, name="wrist")
    assert angular.num_rows(model) == 62
    assert angular.row_names()[0] == "wrist angular (motion)"
    assert angular.max_linear is None and angular.max_angular == 1.0
    assert angular.uses_wish and not angular.uses_previous_command
    # Bound lazily on the first tick (no model at construction).
    _, h = rows_of(angular, cfg, np.ones(model.nv))
    assert np.all(np.isfinite(h))


@pytest.mark.parametrize(
    "value", [True, "0.5", float("nan"), float("inf"), 0.0, -0.1, [0.1], np.array([0.1, 0.2])]
)
@pytest.mark.parametrize("which", ["max_linear", "max_angular"])
def test_bad_bounds_are_refused_by_name(value, which):
    with pytest.raises(InvalidValueError, match=which) as err:
        FrameVelocityLimit("attachment_site", **{which: value})
    assert repr(value)[:10] in str(err.value)


def test_bad_frames_and_names(ur5e):
    model = ur5e[0]
    with pytest.raises(InvalidValueError, match=r"max_linear.*max_angular"):
        FrameVelocityLimit("attachment_site")
    with pytest.raises(UnknownNameError, match="frame type 'link'"):
        FrameVelocityLimit("attachment_site", "link", max_linear=0.1)
    with pytest.raises(InvalidFrameError, match="attachment_site") as err:
        FrameVelocityLimit("tool", max_linear=0.1, model=model)
    assert "attachment_site" in err.value.valid
    with pytest.raises(InvalidFrameError, match="use frame_type='site'"):
        FrameVelocityLimit("attachment_site", "body", max_linear=0.1, model=model)
    with pytest.raises(InvalidValueError, match="frame_name"):
        FrameVelocityLimit(3, max_linear=0.1)
    with pytest.raises(InvalidValueError, match="name"):
        FrameVelocityLimit("attachment_site", max_linear=0.1, name=7)
    # An unknown frame given without a model fails when the limit meets one.
    late = FrameVelocityLimit("tool", max_linear=0.1)
    with pytest.raises(InvalidFrameError):
        late.bind(model)


# -- singularity speed scaling -----------------------------------------------------------------

SITE = "attachment_site"
ELBOW = 2  # the UR5e's elbow_joint (qpos and dof index)


def straight_arm_path(elbows):
    """UR5e configurations from ``home`` with the wrist in line (wrist_2 = 0) and the
    elbow at each angle of ``elbows``: at elbow 0 the arm is straight and a position
    task loses rank 2 (σ_min ≈ 0.2·|elbow| m/rad)."""
    q = load("ur5e").key_qpos[0].copy()
    q[4] = 0.0
    for e in elbows:
        q = q.copy()
        q[ELBOW] = e
        yield q


def position_problem(q, damping=1e-3):
    model = load("ur5e")
    cfg = qpik.Configuration(model, q)
    task = qpik.FrameTask(SITE, orientation_cost=0.0, model=model)
    task.set_target_from_configuration(cfg)
    return cfg, task, build_problem(cfg, [task], damping, [], 0.01)


def elbow_command(sign):
    """A command that only moves the elbow: ``-1`` straightens it (toward), ``+1`` bends."""
    qdot = np.zeros(6)
    qdot[ELBOW] = 0.7 * sign
    return qdot


def test_sigma_values_on_the_ur5e():
    """The numbers behind the defaults (see the class docstring)."""
    _, _, P = position_problem(load("ur5e").key_qpos[0])
    assert SingularitySpeedScaling.sigma_min(P) == pytest.approx(0.302, abs=1e-3)
    sigmas = [SingularitySpeedScaling.sigma_min(position_problem(q)[2]) for q in
              straight_arm_path([0.5, 0.25, 0.1, 0.05, 0.01, 0.001])]  # fmt: skip
    np.testing.assert_allclose(
        sigmas, [0.0965, 0.049, 0.0196, 0.0098, 0.00196, 0.000196], rtol=0.03
    )


def test_factor_is_one_far_from_singularities():
    scaling = SingularitySpeedScaling()
    rng = np.random.default_rng(6)
    cfg, _, P = position_problem(load("ur5e").key_qpos[0])
    for _ in range(20):
        assert scaling.factor(cfg, P, rng.uniform(-2, 2, 6)) == 1.0
    assert scaling.factor(cfg, P, np.zeros(6)) == 1.0


@pytest.mark.parametrize("damping", [1e-3, qpik.SingularValueDamping(0.05, 0.04)])
def test_factor_falls_as_the_elbow_straightens(damping):
    """Along the path into the straight-arm singularity σ_min falls to 0; the factor
    for a command that straightens the elbow follows the ramp — 1 above slowdown,
    (σ − stop)/(slowdown − stop) between, 0 below stop — while the command that bends
    it is never slowed. The same with the damping schedule's singular values (adaptive
    damping) as without them (the factor's own SVD)."""
    scaling = SingularitySpeedScaling(slowdown=0.05, stop=0.01)
    elbows = np.linspace(0.5, 0.002, 60)
    sigmas, toward, away = [], [], []
    for q in straight_arm_path(elbows):
        cfg, _, P = position_problem(q, damping)
        assert (P.singular_values is None) == (damping == 1e-3)
        sigma = scaling.sigma_min(P)
        sigmas.append(sigma)
        toward.append(scaling.factor(cfg, P, elbow_command(-1)))
        away.append(scaling.factor(cfg, P, elbow_command(+1)))
        assert toward[-1] == pytest.approx(scaling.ramp(sigma), abs=1e-15)
    sigmas, toward = np.array(sigmas), np.array(toward)
    assert np.all(np.diff(sigmas) < 0) and sigmas[-1] < 1e-3
    assert np.all(np.diff(toward) <= 0)
    assert toward[0] == 1.0 and toward[-1] == 0.0
    between = (sigmas > 0.01) & (sigmas < 0.05)
    assert between.sum() >= 10 and np.all((toward[between] > 0) & (toward[between] < 1))
    np.testing.assert_allclose(toward[between], (sigmas[between] - 0.01) / 0.04, atol=1e-12)
    assert np.all(toward[sigmas <= 0.01] == 0.0)
    assert all(f == 1.0 for f in away)


def test_factor_is_stateless_and_leaves_the_configuration_alone():
    scaling = SingularitySpeedScaling()
    (q_near,) = straight_arm_path([0.1])
    (q_far,) = straight_arm_path([0.02])
    cfg, task, P = position_problem(q_near)
    qpos, site = cfg.data.qpos.copy(), cfg.data.site_xpos.copy()
    A, b = P.A.copy(), P.b.copy()
    first = scaling.factor(cfg, P, elbow_command(-1))
    cfg2, _, P2 = position_problem(q_far)
    assert scaling.factor(cfg2, P2, elbow_command(-1)) == 0.0  # other inputs in between
    assert scaling.factor(cfg, P, elbow_command(-1)) == first == scaling.ramp(scaling.sigma_min(P))
    assert 0.0 < first < 1.0
    np.testing.assert_array_equal(cfg.data.qpos, qpos)
    np.testing.assert_array_equal(cfg.data.site_xpos, site)
    np.testing.assert_array_equal(P.A, A)
    np.testing.assert_array_equal(P.b, b)
    # The task still fills the same rows at the user's configuration afterwards.
    P_again = build_problem(cfg, [task], 1e-3, [], 0.01)
    np.testing.assert_array_equal(P_again.A, A)
    np.testing.assert_array_equal(P_again.b, b)


def test_scaling_bad_inputs():
    for kwargs in (
        {"slowdown": True},
        {"slowdown": "0.05"},
        {"stop": float("nan")},
        {"stop": 0.0},
        {"slowdown": -0.05},
        {"step": 0.0},
    ):
        with pytest.raises(InvalidValueError, match=next(iter(kwargs))):
            SingularitySpeedScaling(**kwargs)
    with pytest.raises(InvalidValueError, match="stop must be below slowdown"):
        SingularitySpeedScaling(slowdown=0.01, stop=0.01)
    with pytest.raises(InvalidValueError, match="stop must be below slowdown"):
        SingularitySpeedScaling(slowdown=0.01, stop=0.05)
    scaling = SingularitySpeedScaling()
    (q,) = straight_arm_path([0.1])
    cfg, _, P = position_problem(q)
    with pytest.raises(InvalidValueError, match="layout"):
        scaling.factor(cfg, P.copy(), elbow_command(-1))
    with pytest.raises(InvalidValueError, match="shape"):
        scaling.factor(cfg, P, np.zeros(5))
    with pytest.raises(InvalidValueError, match="finite"):
        scaling.factor(cfg, P, np.full(6, np.nan))
    with pytest.raises(InvalidValueError, match="another model"):
        scaling.factor(qpik.Configuration(load("panda")), P, elbow_command(-1))


# -- through the Solver ------------------------------------------------------------------------

QP_BACKENDS = [n for n in backends.available() if n != backends.CLOSED_FORM]
# Directions of the 0.3 m jump from home (not along a fixed direction's axis, where the
# fixed polytope alone is exact).
JUMPS = [np.array([0.62, -0.78, 0.13]), np.array([-0.75, -0.6, -0.28])]
V_MAX = 0.25  # m/s
WISH = 1.0  # m/s: the task's gain is 1.0/0.3 /s on a 0.3 m jump


def jump_run(scene, backend, direction, dt=0.01, ticks=100):
    """A position task on the tool site whose target jumps 0.3 m from home (so it first
    asks for 1 m/s), under FrameVelocityLimit(0.25 m/s) and the joint speed limits:
    per tick (the frame's speed J q̇, the wished speed K‖e‖, the angle in degrees
    between J q̇ and the error e = p_d − p)."""
    model = load(scene)
    facts = qpik.scenes.facts(scene)
    site = facts.tool_frame
    cfg = qpik.Configuration.from_keyframe(model, facts.home_keyframe)
    sid = model.site(site).id
    u = direction / np.linalg.norm(direction)
    p_d = cfg.data.site_xpos[sid] + 0.3 * u
    task = qpik.FrameTask(site, orientation_cost=0.0, gain=WISH / 0.3, model=model)
    task.set_target(pose_matrix(p_d))
    limit = FrameVelocityLimit(site, max_linear=V_MAX, model=model)
    solver = qpik.Solver([task], [qpik.VelocityLimit(model), limit], backend=backend)
    Jv = np.zeros((3, model.nv))
    out = []
    for _ in range(ticks):
        sol = solver.solve(cfg, dt)
        mujoco.mj_jacSite(model, cfg.data, Jv, None, sid)
        v, e = Jv @ sol.qdot, p_d - cfg.data.site_xpos[sid]
        speed = float(np.linalg.norm(v))
        cos = float(v @ e) / (speed * float(np.linalg.norm(e)))
        out.append(
            (speed, task.gain * float(np.linalg.norm(e)), math.degrees(math.acos(min(1, cos))))
        )
        cfg.integrate_inplace(sol.qdot, dt)
    return np.array(out)


CASES = [
    pytest.param(
        scene,
        name,
        jump,
        id=f"{scene}-{name}-jump{jump}",
    )
    for scene in ("ur5e", "panda")
    for name in QP_BACKENDS
    for jump in ((0, 1) if name in ("daqp", "osqp") else (0,))
]


@pytest.mark.parametrize(("scene", "backend", "jump"), CASES)
def test_jump_runs_at_the_set_speed_along_the_target_direction(scene, backend, jump):
    """Speed never above v_max (to 1e-9 relative, from the very first tick, from rest),
    at least 0.993 v_max and along the target direction to within 1° on every tick
    while the task asks for more than 1.02 v_max, the first included: the rows are laid
    around the wish, which here points at the target."""
    run = jump_run(scene, backend, JUMPS[jump])
    speed, wish, angle = run.T
    assert speed.max() <= V_MAX * (1 + 1e-9)
    busy = wish > 1.02 * V_MAX
    assert busy.sum() >= 85 and busy[0]
    assert speed[busy].min() >= 0.993 * V_MAX
    assert angle[busy].max() <= 1.0


def test_angular_jump_runs_at_the_set_speed():
    """The angular rows through the Solver: a pose task whose target turns 1 rad (first
    asking for 4 rad/s) under ``max_angular=1`` rad/s: ‖ω‖ at least 0.99 of the limit
    from the third tick while the task asks for more, never above it."""
    model = load("ur5e")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    sid = model.site(SITE).id
    task = qpik.FrameTask(SITE, gain=4.0, model=model)
    T = cfg.get_transform_frame_to_world(SITE, "site")
    turn = mink.SO3.exp(np.array([0.3, -0.8, 0.52]) / np.linalg.norm([0.3, -0.8, 0.52]))
    task.set_target(mink.SE3.from_rotation_and_translation(turn @ T.rotation(), T.translation()))
    limit = FrameVelocityLimit(SITE, max_angular=1.0, model=model)
    solver = qpik.Solver([task], [qpik.VelocityLimit(model), limit])
    Jw = np.zeros((3, model.nv))
    speeds, wishes = [], []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for _ in range(60):
            wishes.append(4.0 * float(np.linalg.norm(task.compute_error(cfg)[3:])))
            sol = solver.solve(cfg, 0.01)
            mujoco.mj_jacSite(model, cfg.data, None, Jw, sid)
            speeds.append(float(np.linalg.norm(Jw @ sol.qdot)))
            cfg.integrate_inplace(sol.qdot, 0.01)
    speeds, wishes = np.array(speeds), np.array(wishes)
    assert speeds.max() <= 1.0 + 1e-9
    busy = (np.arange(60) >= 2) & (wishes > 1.02)
    assert busy.sum() >= 40
    assert speeds[busy].min() >= 0.99


def test_solver_stops_before_the_singularity_and_leaves_it():
    """``Solver(speed_scaling=...)``: a target above the straight arm's reach pulls the
    UR5e into its elbow singularity; the factor slows the approach, σ_min stays above
    ``stop`` (less one tick's motion), and a target back down is followed at full speed."""
    model = load("ur5e")
    (q,) = straight_arm_path([0.6])
    cfg = qpik.Configuration(model, q)
    sid = model.site(SITE).id
    start = cfg.data.site_xpos[sid].copy()
    task = qpik.FrameTask(SITE, orientation_cost=0.0, gain=2.0, model=model)
    task.set_target(pose_matrix([start[0], start[1], 1.3]))  # beyond the reach (1.08 m)
    scaling = SingularitySpeedScaling(slowdown=0.05, stop=0.01)
    # Without the curvature term: the speed scaling alone slows the approach.
    solver = qpik.Solver([task], [qpik.VelocityLimit(model)], speed_scaling=scaling, curvature=0.0)
    Jv = np.zeros((3, model.nv))

    def sigma():
        mujoco.mj_jacSite(model, cfg.data, Jv, None, sid)
        return float(np.linalg.svd(Jv, compute_uv=False).min())

    sigmas, factors = [], []
    for _ in range(200):
        sol = solver.solve(cfg, 0.01)
        factors.append(sol.speed_factor)
        cfg.integrate_inplace(sol.qdot, 0.01)
        sigmas.append(sigma())
    assert min(sigmas) >= 0.01 * 0.99
    assert min(factors) < 0.05 and sigmas[-1] < 0.0105  # it did get there, slowly
    task.set_target(pose_matrix(start))
    factors = []
    for _ in range(30):
        sol = solver.solve(cfg, 0.01)
        factors.append(sol.speed_factor)
        cfg.integrate_inplace(sol.qdot, 0.01)
    assert all(f == 1.0 for f in factors) and sigma() > 0.05


@pytest.mark.parametrize("how", ["primary", "constraints"])
def test_with_strict_priority_or_constraints_the_speed_limit_stays_a_limit_not_a_conflict(how):
    """A frame task as the primary level (or as a constraint) under a Cartesian speed limit
    on the same frame, a posture task beside it. Primary: both levels lay their rows
    around the same wish, so level 1's command meets level 2's rows and no tick is
    relaxed. Constraint: asking 1.2 m/s of a 0.25 m/s frame, it gives way (relaxed, by
    the policy), its rows laid around the wish that meets it. Either way the frame runs
    at 0.993 of the limit, never above it."""
    model = load("ur5e")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask(SITE, orientation_cost=0.0, gain=4.0, model=model)
    T = cfg.get_transform_frame_to_world(SITE, "site").as_matrix()
    T[:3, 3] += [0.25, 0.1, -0.15]  # m: the task first asks for ~1.2 m/s
    task.set_target(T)
    posture = qpik.PostureTask(model, cost=1e-2)
    posture.set_target(cfg.q)
    limits = [qpik.VelocityLimit(model), FrameVelocityLimit(SITE, max_linear=V_MAX, model=model)]
    solver = qpik.Solver([posture], limits, **{how: [task]})
    sid, Jv = model.site(SITE).id, np.zeros((3, model.nv))
    speeds, statuses = [], set()
    for _ in range(40):
        sol = solver.solve(cfg, 0.01)
        assert how == "primary" or "constraints FrameTask" in sol.reason, sol.reason
        mujoco.mj_jacSite(model, cfg.data, Jv, None, sid)
        speeds.append(float(np.linalg.norm(Jv @ sol.qdot)))
        statuses.add(str(sol.status))
        cfg.integrate_inplace(sol.qdot, 0.01)
    assert statuses == ({"optimal"} if how == "primary" else {"relaxed"})
    assert max(speeds) <= V_MAX * (1 + 1e-9) and min(speeds[:10]) >= 0.99 * V_MAX

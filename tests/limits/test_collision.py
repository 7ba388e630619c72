"""Collision avoidance (``qpik.limits.collision_avoidance_limit``): the scenes' collision
geometry, which geom pairs can collide, the limit's checks, its rows against finite
differences of ``mj_geomDistance`` (separated and penetrating), and, through the
Solver, a tool that stops at the safety distance on every QP backend."""

import functools
import math

import mink
import mujoco
import numpy as np
import pytest

import qpik
from qpik.limits.collision_avoidance_limit import CollisionAvoidanceLimit, collision_pairs
from qpik.limits.flat_pairs import support_points

from helpers import pose_matrix, random_q, slow_but

SCENES = ("ur5e", "panda", "two_link")
DT = 0.002
D_S = 0.005  # the default minimum_distance_from_collisions (m)
D_I = 0.01  # the default collision_detection_distance (m)
UR5E_LINKS = ["upper_arm", "elbow", "forearm", "wrist_1", "wrist_2", "wrist_3"]


@functools.cache
def load(name):
    return qpik.scenes.load(name)


def geom_id(model, name):
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)


def names_of(model, pairs):
    return {frozenset((model.geom(a).name, model.geom(b).name)) for a, b in pairs}


def distance(model, data, g1, g2, distmax=10.0):
    return mujoco.mj_geomDistance(model, data, g1, g2, distmax, None)


def all_distances(model, data, pairs):
    return np.array([distance(model, data, a, b) for a, b in pairs])


def rows(limit, cfg, dt=DT):
    """``(G, h)`` of one tick, written into arrays that held garbage."""
    n, nv = limit.num_rows(cfg.model), cfg.model.nv
    G, h = np.full((n, nv), 7.0), np.full(n, -7.0)
    limit.compute_rows(cfg, dt, np.zeros(nv), G, h)
    return G, h


# -- the scenes ---------------------------------------------------------------------------


@pytest.mark.parametrize("scene", SCENES)
def test_home_keyframe_is_collision_free(scene):
    """MuJoCo finds no contact at "home" (adjacent bodies excluded by its filter and the
    scenes' <exclude>), and every pair that can collide is apart."""
    model = load(scene)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(qpik.scenes.facts(scene).home_keyframe).id)
    mujoco.mj_forward(model, data)
    assert data.ncon == 0, [
        (model.geom(c.geom[0]).name, model.geom(c.geom[1]).name) for c in data.contact
    ]
    assert all_distances(model, data, collision_pairs(model)).min() > 0.01


@pytest.mark.parametrize("scene", SCENES)
def test_links_and_floor_collide_and_the_target_marker_does_not(scene):
    model = load(scene)
    colliding = {model.geom(g).name for g in range(model.ngeom) if model.geom_contype[g]}
    assert "floor" in colliding and "target" not in colliding
    assert model.geom_conaffinity[geom_id(model, "target")] == 0
    moving = {
        model.geom(g).name for g in range(model.ngeom) if model.body_weldid[model.geom_bodyid[g]]
    } - {"target"}
    assert moving <= colliding


@pytest.mark.parametrize("scene", SCENES)
def test_mujoco_contacts_are_among_the_collision_pairs(scene):
    """At random configurations every contact MuJoCo reports is a pair of
    ``collision_pairs``: the two filters agree (world-fixed parents included)."""
    model = load(scene)
    data = mujoco.MjData(model)
    pairs = {tuple(sorted(p)) for p in collision_pairs(model)}
    rng = np.random.default_rng(0)
    seen = 0
    for _ in range(300):
        data.qpos[:] = random_q(model, rng, shrink=1.0)
        mujoco.mj_forward(model, data)
        for c in data.contact[: data.ncon]:
            assert tuple(sorted(c.geom)) in pairs
            seen += 1
    assert seen > 0 or scene == "two_link"


# -- collision_pairs ------------------------------------------------------------------------


@pytest.mark.parametrize("scene", SCENES)
def test_collision_pairs_meet_the_filter(scene):
    model = load(scene)
    pairs = collision_pairs(model)
    assert pairs == sorted(pairs) and all(a < b for a, b in pairs)
    excluded = set(model.exclude_signature.tolist())
    for a, b in pairs:
        ba, bb = model.geom_bodyid[a], model.geom_bodyid[b]
        wa, wb = model.body_weldid[ba], model.body_weldid[bb]
        assert wa != wb
        assert model.body_weldid[model.body_parentid[wa]] != wb
        assert model.body_weldid[model.body_parentid[wb]] != wa
        assert (min(ba, bb) << 16) + max(ba, bb) not in excluded
        assert model.geom_contype[a] & model.geom_conaffinity[b]


def test_collision_pairs_of_each_scene():
    ur5e, panda, two_link = load("ur5e"), load("panda"), load("two_link")
    got = names_of(ur5e, collision_pairs(ur5e))
    assert len(got) == 25
    assert {frozenset(("floor", link)) for link in UR5E_LINKS} <= got
    for absent in [("floor", "shoulder"), ("base", "shoulder"), ("upper_arm", "forearm")]:
        assert frozenset(absent) not in got  # adjacent to the world / parent and child
    assert not any("target" in pair for pair in got)

    got = names_of(panda, collision_pairs(panda))
    assert len(got) == 53
    assert frozenset(("floor", "hand")) in got and frozenset(("link1", "link5")) in got
    assert frozenset(("link2", "link4")) not in got  # <exclude>: they always overlap
    assert frozenset(("floor", "link0")) not in got  # both fixed to the world
    assert frozenset(("link7", "hand")) not in got  # welded (link8 has no joint)

    assert names_of(two_link, collision_pairs(two_link)) == {frozenset(("floor", "link2"))}


# -- construction -----------------------------------------------------------------------------


def test_pairs_from_groups_names_and_ids():
    model = load("ur5e")
    floor, wrist_3 = geom_id(model, "floor"), geom_id(model, "wrist_3")
    limit = CollisionAvoidanceLimit(model, [(["floor"], UR5E_LINKS)])
    assert limit.geom_id_pairs == [(floor, geom_id(model, g)) for g in UR5E_LINKS]
    # One row per pair, then the support rows: two per capsule, six per cylinder.
    assert limit.num_rows(model) == 6 + 2 + 6 + 2 + 3 * 6 and len(limit.distances) == 6
    assert limit.row_names()[5] == "collision: floor–wrist_3"
    assert limit.row_names()[-1] == "collision: floor–wrist_3 (point 6)"
    # ids, bare names, (b, a) duplicates and overlapping groups count once
    same = CollisionAvoidanceLimit(
        model, [([floor], UR5E_LINKS), ("wrist_3", "floor"), (UR5E_LINKS[-2:], [floor])]
    )
    assert same.geom_id_pairs == limit.geom_id_pairs
    named = CollisionAvoidanceLimit(model, [(floor, wrist_3)], name="floor")
    points = [f"floor: floor–wrist_3 (point {i})" for i in range(1, 7)]
    assert named.row_names() == ["floor: floor–wrist_3", *points]


def test_self_collision_group_drops_same_and_adjacent_bodies():
    model = load("ur5e")
    arm = [model.geom(g).name for g in range(model.ngeom) if g not in (0, geom_id(model, "target"))]
    limit = CollisionAvoidanceLimit(model, [(arm, arm)])
    assert names_of(model, limit.geom_id_pairs) == names_of(
        model, [p for p in collision_pairs(model) if 0 not in p]
    )


def test_pairs_are_those_of_mink():
    """A mink user's line ports as is (positional arguments included) and pairs the same
    geoms (the scenes' <exclude> pairs are not in these groups)."""
    model = load("ur5e")
    groups = [(["floor", "base"], UR5E_LINKS), (["shoulder"], ["wrist_2", "wrist_3"])]
    args = (0.5, 0.01, 0.02, 0.001, False)
    ours = CollisionAvoidanceLimit(model, groups, *args)
    theirs = mink.CollisionAvoidanceLimit(model, groups, *args)
    assert {tuple(sorted(p)) for p in ours.geom_id_pairs} == set(theirs.geom_id_pairs)
    assert (ours.gain, ours.minimum_distance_from_collisions) == (0.5, 0.01)
    assert (ours.collision_detection_distance, ours.bound_relaxation) == (0.02, 0.001)
    assert ours.broadphase is False


def test_unnamed_geoms_are_labelled_by_id():
    model = mujoco.MjModel.from_xml_string(
        """<mujoco><worldbody><geom type="plane" size="1 1 0.1"/>
        <body pos="0 0 1"><joint axis="0 0 1"/><inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
        <body><joint type="slide" axis="0 0 1"/><geom type="sphere" size="0.1"/>
        </body></body></worldbody></mujoco>"""
    )
    assert CollisionAvoidanceLimit(model, [([0], [1])]).row_names() == ["collision: geom0–geom1"]


def test_unknown_geom_names_the_valid_ones():
    model = load("ur5e")
    with pytest.raises(qpik.InvalidFrameError, match="wrist_9") as err:
        CollisionAvoidanceLimit(model, [(["floor"], ["wrist_9"])])
    assert "wrist_3" in str(err.value) and "floor" in str(err.value)
    with pytest.raises(qpik.InvalidFrameError, match="site"):  # a site of that name
        CollisionAvoidanceLimit(model, [(["floor"], ["attachment_site"])])


@pytest.mark.parametrize(
    "pairs",
    [
        [(["floor"], [-1])],
        [(["floor"], [99])],
        [(["floor"], [1.5])],
        [(["floor"], [True])],
        [(["floor"], [None])],
        [("floor",)],
        [("floor", "wrist_3", "base")],
        "floor",
        None,
        [(["floor"], 3.5)],
    ],
)
def test_malformed_pairs_are_refused(pairs):
    with pytest.raises(qpik.InvalidValueError, match="geom"):
        CollisionAvoidanceLimit(load("ur5e"), pairs)


def test_no_pair_left_is_refused_with_the_reasons():
    model = load("ur5e")
    with pytest.raises(qpik.InvalidValueError, match="empty"):
        CollisionAvoidanceLimit(model, [])
    with pytest.raises(qpik.InvalidValueError, match="parent and child"):
        CollisionAvoidanceLimit(model, [(["upper_arm"], ["forearm", "elbow"])])
    with pytest.raises(qpik.InvalidValueError, match="same body"):
        CollisionAvoidanceLimit(model, [(["forearm"], ["elbow"])])
    with pytest.raises(qpik.InvalidValueError, match="contype"):
        CollisionAvoidanceLimit(model, [(["target"], ["wrist_3"])])
    panda = load("panda")
    with pytest.raises(qpik.InvalidValueError, match="exclude"):
        CollisionAvoidanceLimit(panda, [(["link2"], ["link4"])])


def test_pairs_no_joint_moves_are_dropped():
    """Two mocap bodies: MuJoCo would let them collide, but their rows would be zero."""
    model = mujoco.MjModel.from_xml_string(
        """<mujoco><worldbody>
        <body name="m1" mocap="true"><geom name="a" type="sphere" size="0.1"/></body>
        <body name="m2" mocap="true"><geom name="b" type="sphere" size="0.1"/></body>
        <body name="arm"><joint axis="0 0 1"/>
        <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/><body name="link"><joint axis="0 1 0"/>
        <geom name="c" type="capsule" fromto="0 0 0 1 0 0" size="0.05"/></body></body>
        </worldbody></mujoco>"""
    )
    assert names_of(model, collision_pairs(model)) == {frozenset("ac"), frozenset("bc")}
    with pytest.raises(qpik.InvalidValueError, match="no joint moves"):
        CollisionAvoidanceLimit(model, [(["a"], ["b"])])
    assert len(CollisionAvoidanceLimit(model, [(["a", "b"], ["a", "b", "c"])]).geom_id_pairs) == 2


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("gain", 0.0),
        ("gain", 1.5),
        ("gain", math.nan),
        ("gain", True),
        ("gain", "0.5"),
        ("minimum_distance_from_collisions", math.nan),
        ("minimum_distance_from_collisions", math.inf),
        ("minimum_distance_from_collisions", -math.inf),
        ("minimum_distance_from_collisions", "0.01"),
        ("minimum_distance_from_collisions", False),
        ("collision_detection_distance", 0.001),  # below the minimum distance 0.005
        ("collision_detection_distance", math.nan),
        ("collision_detection_distance", [0.01]),
        ("bound_relaxation", math.nan),
        ("bound_relaxation", -math.inf),
        ("bound_relaxation", None),
        ("max_separation_speed", 0.0),
        ("max_separation_speed", -1.0),
        ("max_separation_speed", math.nan),
        ("broadphase", "yes"),
        ("name", 3),
    ],
)
def test_bad_numbers_are_refused_by_name(key, value):
    with pytest.raises(qpik.InvalidValueError, match=key):
        CollisionAvoidanceLimit(load("ur5e"), [(["floor"], ["wrist_3"])], **{key: value})


def test_bind_refuses_another_model():
    model = load("ur5e")
    limit = CollisionAvoidanceLimit(model, [(["floor"], ["wrist_3"])])
    limit.bind(model)
    limit.bind(qpik.scenes.load("ur5e"))  # another copy of the same scene is fine
    with pytest.raises(qpik.InvalidValueError, match="nv=6"):
        limit.bind(load("panda"))
    other = qpik.scenes.load("ur5e")  # the same sizes, a geom of another type
    other.geom_type[geom_id(other, "wrist_3")] = mujoco.mjtGeom.mjGEOM_SPHERE
    with pytest.raises(qpik.InvalidValueError, match="wrist_3 is a cylinder; in this model"):
        limit.bind(other)


# -- the rows -----------------------------------------------------------------------------------

# (scene, geom a, geom b): every pair of geom types the scenes hold. MuJoCo answers a pair
# with a cylinder (plane aside) by its iterative convex solver, the others in closed form.
# The solver's witness points converge more slowly than its distance: with
# ``opt.ccd_tolerance`` tightened to 1e-12 the row matches to a few 1e-5 (1e-3 at the
# default 1e-6; closer still at 1e-15), hence rtol 1e-4 there and 1e-6 elsewhere — a sign
# error would be off by 200 %.
FD_PAIRS = [
    ("ur5e", "floor", "forearm"),  # plane–capsule
    ("ur5e", "floor", "wrist_3"),  # plane–cylinder
    ("panda", "floor", "hand"),  # plane–box
    ("panda", "link1", "link5"),  # capsule–capsule
    ("panda", "link5", "hand"),  # capsule–box
    ("ur5e", "upper_arm", "wrist_2"),  # capsule–cylinder (convex solver)
    ("ur5e", "shoulder", "wrist_3"),  # cylinder–cylinder (convex solver)
    ("panda", "link0", "hand"),  # cylinder–box (convex solver)
]
# Signed-distance ranges (m). Penetration stays shallower than the thinnest geom's
# half-width: a capsule whose axis enters a box gets an approximate contact from MuJoCo.
STATES = {"separated": (0.002, 0.05), "penetrating": (-0.02, -0.001), "deep": (-0.3, -0.05)}


@functools.cache
def tight_model(scene):
    model = qpik.scenes.load(scene)
    model.opt.ccd_tolerance = 1e-12
    model.opt.ccd_iterations = 1000
    return model


def configuration_at(model, g1, g2, lo, hi, seed):
    """A seeded random configuration with ``lo < d(g1, g2) < hi``."""
    rng = np.random.default_rng(seed)
    data = mujoco.MjData(model)
    for _ in range(50_000):
        q = random_q(model, rng, shrink=1.0)
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        if lo < distance(model, data, g1, g2) < hi:
            return q
    raise AssertionError(f"no configuration with {lo} < d < {hi}")


# Deep penetration (5 to 30 cm) for the plane pairs only: MuJoCo's depth is exact there.
FD_CASES = [
    (*pair, state) for pair in FD_PAIRS for state in STATES if state != "deep" or pair[1] == "floor"
]


@pytest.mark.parametrize(("scene", "a", "b", "state"), FD_CASES)
def test_rows_are_the_derivative_of_the_signed_distance(scene, a, b, state):
    r"""``G q̇ = -ḋ``: the row against the central difference
    :math:`(d(q \oplus \varepsilon\dot q) - d(q \ominus \varepsilon\dot q))/2\varepsilon`
    of ``mj_geomDistance``, with the geoms in both orders (the plane as geom 1 and 2)."""
    plane = a == "floor"
    cylinder = int(mujoco.mjtGeom.mjGEOM_CYLINDER)
    types = {int(load(scene).geom_type[geom_id(load(scene), g)]) for g in (a, b)}
    convex = not plane and cylinder in types
    model = tight_model(scene)
    ga, gb = geom_id(model, a), geom_id(model, b)
    seed = sum(map(ord, scene + a + b + state))
    q = configuration_at(model, ga, gb, *STATES[state], seed)
    eps, rtol, atol = (1e-4, 1e-4, 1e-9) if convex else (1e-5, 1e-6, 1e-9)
    rng = np.random.default_rng(seed)
    cfg = qpik.Configuration(model)
    for g1, g2 in [(ga, gb), (gb, ga)]:
        limit = CollisionAvoidanceLimit(
            model,
            [([g1], [g2])],
            minimum_distance_from_collisions=-1.0,
            collision_detection_distance=1.0,
        )
        for _ in range(3):
            cfg.update(q)
            G, _ = rows(limit, cfg)
            assert limit.distances[0] == pytest.approx(distance(model, cfg.data, g1, g2, 1.0))
            qdot = rng.normal(size=model.nv)
            cfg.update(cfg.integrate(qdot, eps))
            up = distance(model, cfg.data, g1, g2, 1.0)
            cfg.update(q)
            cfg.update(cfg.integrate(-qdot, eps))
            down = distance(model, cfg.data, g1, g2, 1.0)
            ddot = (up - down) / (2 * eps)
            assert -(G[0] @ qdot) == pytest.approx(ddot, rel=rtol, abs=atol)


def slide_model():
    """A capsule (radius 0.05) lying on a vertical slide above the floor, d = z - 0.05. The
    slide hangs from a hinge about z (at 0: it moves nothing), so that the capsule's body
    is not a child of the world, adjacent to the floor."""
    return mujoco.MjModel.from_xml_string(
        """<mujoco><worldbody><geom name="floor" type="plane" size="1 1 0.1"/>
        <body name="carrier"><joint name="yaw" axis="0 0 1"/>
        <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
        <body name="b"><joint name="z" type="slide" axis="0 0 1"/>
        <geom name="g" type="capsule" size="0.05 0.1" euler="0 90 0"/>
        </body></body></worldbody></mujoco>"""
    )


@pytest.mark.parametrize("plane_first", [True, False])
@pytest.mark.parametrize("d", [0.3, 0.0099, 0.008, D_S, 0.003, 0.0, -0.002, -0.05])
def test_bounds_follow_the_damper_formula(d, plane_first):
    """The capsule of :func:`slide_model`: d = z - 0.05 exactly and ḋ = ż, so the row is
    (0, -1) in either order of the pair and the bound max(γ (d - d_s)/dt, -v_sep) + r."""
    model = slide_model()
    pair = (["floor"], ["g"]) if plane_first else (["g"], ["floor"])
    gain, relaxation, cap, dt = 0.6, 0.001, 0.8, 0.004
    limit = CollisionAvoidanceLimit(
        model,
        [pair],
        gain=gain,
        bound_relaxation=relaxation,
        max_separation_speed=cap,
    )
    cfg = qpik.Configuration(model, np.array([0.0, 0.05 + d]))
    G, h = rows(limit, cfg, dt)
    if d >= D_I:
        assert G[0].tolist() == [0.0, 0.0] and h[0] == np.inf and limit.distances[0] == np.inf
        return
    assert limit.distances[0] == pytest.approx(d, abs=1e-12)
    assert G[0] == pytest.approx([0.0, -1.0], abs=1e-12)  # -ḋ = -ż: the floor is below
    assert h[0] == pytest.approx(max(gain * (d - D_S) / dt, -cap) + relaxation, abs=1e-9)


def test_penetrating_rows_demand_separation():
    """Inside d_s the bound is negative: q̇ = 0 violates the row, moving apart meets it."""
    model = slide_model()
    limit = CollisionAvoidanceLimit(model, [(["floor"], ["g"])])
    cfg = qpik.Configuration(model, np.array([0.0, 0.05 - 0.01]))  # 10 mm deep
    G, h = rows(limit, cfg)
    assert h[0] == pytest.approx(-0.5)  # capped at max_separation_speed
    assert G[0] @ np.array([0.0, 0.6]) <= h[0] < G[0] @ np.zeros(2)


def test_rows_beyond_the_detection_distance_are_inactive():
    model = load("ur5e")
    pairs = collision_pairs(model)
    cfg = qpik.Configuration.from_keyframe(model, "home")
    for broadphase in (True, False):
        limit = CollisionAvoidanceLimit(model, pairs, broadphase=broadphase)
        G, h = rows(limit, cfg)
        assert not G.any() and np.all(h == np.inf) and np.all(limit.distances == np.inf)
    # with a detection distance between the pairs' distances: exactly the near ones active
    d = all_distances(model, cfg.data, pairs)
    limit = CollisionAvoidanceLimit(model, pairs, collision_detection_distance=0.1)
    G, h = rows(limit, cfg)
    near, n = d < 0.1, len(pairs)
    assert 0 < near.sum() < n
    assert np.array_equal(np.isfinite(h[:n]), near) and np.array_equal(G[:n].any(axis=1), near)
    # a support row is active only for a near flat pair
    support = limit._flat
    for k, first in support.items():
        if not near[k]:
            assert np.all(h[first : first + 2] == np.inf)
    assert limit.distances[near] == pytest.approx(d[near]) and np.all(
        limit.distances[~near] == np.inf
    )


@pytest.mark.parametrize("scene", SCENES)
def test_broadphase_changes_nothing(scene):
    """The rows with and without the broadphase are identical, at seeded configurations
    with many pairs near or in contact (a detection distance of 10 cm)."""
    model = load(scene)
    pairs = collision_pairs(model)
    fast = CollisionAvoidanceLimit(model, pairs, collision_detection_distance=0.1)
    plain = CollisionAvoidanceLimit(
        model, pairs, collision_detection_distance=0.1, broadphase=False
    )
    rng = np.random.default_rng(1)
    cfg = qpik.Configuration(model)
    active = 0
    for _ in range(100):
        cfg.update(random_q(model, rng, shrink=1.0))
        (G1, h1), (G2, h2) = rows(fast, cfg), rows(plain, cfg)
        assert np.array_equal(G1, G2) and np.array_equal(h1, h2)
        assert np.array_equal(fast.distances, plain.distances)
        active += int(np.isfinite(h1).sum())
    assert active > 0


@pytest.mark.parametrize("scene", SCENES)
def test_live_rows_are_the_rows_written_active(scene):
    """``live_rows()`` lists exactly the rows with a finite bound (the pairs within the
    detection distance and their support rows; the rest are 0·q̇ ≤ inf), so a check of
    G q̇ ≤ h over them alone is the check over every row."""
    from qpik.limits.handling import rows_met

    model = load(scene)
    limit = CollisionAvoidanceLimit(model, collision_pairs(model), collision_detection_distance=0.1)
    rng = np.random.default_rng(2)
    cfg = qpik.Configuration(model)
    supported = 0
    for _ in range(100):
        cfg.update(random_q(model, rng, shrink=1.0))
        G, h = rows(limit, cfg)
        live = limit.live_rows()
        assert sorted(live) == np.flatnonzero(h < np.inf).tolist()
        assert not G[h == np.inf].any()
        supported += sum(i >= len(limit.geom_id_pairs) for i in live)
        for _ in range(5):
            x = rng.normal(scale=2.0, size=model.nv)
            assert rows_met(x, G, h, live) == rows_met(x, G, h)
    assert supported > 0 or scene == "two_link"


def test_the_distances_are_one_array_that_every_tick_writes():
    model = load("ur5e")
    limit = CollisionAvoidanceLimit(model, collision_pairs(model), collision_detection_distance=1.0)
    distances = limit.distances
    rows(limit, qpik.Configuration.from_keyframe(model, "home"))
    assert limit.distances is distances and np.isfinite(distances).any()
    with pytest.raises(AttributeError):
        limit.distances = np.zeros(len(distances))


def test_rows_are_written_into_views_and_overwrite_them():
    model = load("ur5e")
    limit = CollisionAvoidanceLimit(
        model, [(["floor"], UR5E_LINKS)], collision_detection_distance=1.0
    )
    cfg = qpik.Configuration.from_keyframe(model, "home")
    G_ref, h_ref = rows(limit, cfg)
    n = limit.num_rows(model)
    big_G, big_h = np.full((n + 4, model.nv), 3.0), np.full(n + 4, 3.0)
    limit.compute_rows(cfg, DT, np.zeros(model.nv), big_G[2 : n + 2], big_h[2 : n + 2])
    assert np.array_equal(big_G[2 : n + 2], G_ref) and np.array_equal(big_h[2 : n + 2], h_ref)
    assert np.all(big_G[:2] == 3.0) and np.all(big_h[n + 2 :] == 3.0)


def test_one_limit_serves_several_configurations():
    """The limit reads each tick's configuration (it keeps views of the last MjData it
    saw): alternating two configurations gives each one's own rows."""
    model = load("ur5e")
    pairs = collision_pairs(model)
    shared = CollisionAvoidanceLimit(model, pairs, collision_detection_distance=0.1)
    rng = np.random.default_rng(2)
    configs = [qpik.Configuration(model, random_q(model, rng, shrink=1.0)) for _ in range(2)]
    for cfg in configs + configs:
        own = CollisionAvoidanceLimit(model, pairs, collision_detection_distance=0.1)
        (G1, h1), (G2, h2) = rows(shared, cfg), rows(own, cfg)
        assert np.array_equal(G1, G2) and np.array_equal(h1, h2)
        assert np.isfinite(h1).any()


def two_spheres():
    """Sphere 1 on a slide along y, sphere 2 on a slide along x (each hangs from the world,
    neither from the other): d = |x2 - x1| - 0.5."""
    return mujoco.MjModel.from_xml_string(
        """<mujoco><worldbody>
        <body><joint type="slide" axis="0 1 0"/><geom name="s1" type="sphere" size="0.25"/></body>
        <body><joint type="slide" axis="1 0 0"/><geom name="s2" type="sphere" size="0.25"/></body>
        </worldbody></mujoco>"""
    )


def test_touching_geoms_keep_a_normal():
    """At d = 0 the witness points coincide and give no direction: the first tick uses the
    direction between the centres, later ticks the pair's previous normal (both +x here,
    so the row is -ḋ = (0, -1))."""
    model = two_spheres()
    limit = CollisionAvoidanceLimit(model, [(["s1"], ["s2"])])
    cfg = qpik.Configuration(model, np.array([0.0, 0.5]))  # touching: d = 0 exactly
    G, h = rows(limit, cfg)
    assert limit.distances[0] == 0.0
    assert G[0] == pytest.approx([0.0, -1.0]) and h[0] < 0
    fresh = CollisionAvoidanceLimit(model, [(["s1"], ["s2"])])
    cfg.update(np.array([0.0, 0.48]))
    rows(fresh, cfg)  # penetrating: the normal from the witness points, remembered
    cfg.update(np.array([0.0, 0.5]))
    G, _ = rows(fresh, cfg)
    assert G[0] == pytest.approx([0.0, -1.0])


# -- through the Solver -------------------------------------------------------------------------

QP_BACKENDS = [b for b in qpik.backends.available() if b != "closed_form"]


def collision_solver(model, task, limit, backend):
    limits = [qpik.VelocityLimit(model), qpik.ConfigurationLimit(model), limit]
    return qpik.Solver([task], limits, backend=backend, limit_mode="qp")


def drive(model, cfg, solver, ticks, pairs, every=None):
    """Run ``ticks`` ticks; the closest pair's distance after each (m), checking every
    command is finite (``every(t)`` may move the target first)."""
    closest = np.empty(ticks)
    for t in range(ticks):
        if every is not None:
            every(t)
        sol = solver.solve(cfg, DT)
        assert np.all(np.isfinite(sol.qdot)), (t, sol.qdot)
        cfg.integrate_inplace(sol.qdot, DT)
        closest[t] = all_distances(model, cfg.data, pairs).min()
    return closest


# Targets the tool cannot reach: 0.2 m under the floor, and inside the shoulder link.
OBSTACLES = {"floor": None, "shoulder": (0.0, 0.07, 0.163)}


@pytest.mark.parametrize("obstacle", OBSTACLES)
@pytest.mark.parametrize("backend", slow_but(QP_BACKENDS, fast=["daqp"]))
def test_tool_stops_at_the_safety_distance(backend, obstacle):
    """A position task (K = 20 /s) pulls the UR5e tool into the floor or into the
    shoulder: the closest pair settles at d_s ± 1 mm and never comes closer than that."""
    model = load("ur5e")
    pairs = collision_pairs(model)
    cfg = qpik.Configuration.from_keyframe(model, "home")
    tool = qpik.scenes.facts("ur5e").tool_frame
    task = qpik.FrameTask(tool, orientation_cost=0.0, gain=20.0, model=model)
    target = OBSTACLES[obstacle]
    if target is None:
        x, y, _ = cfg.data.site(tool).xpos
        target = (x + 0.1, y, -0.2)
    task.set_target(pose_matrix(np.array(target)))
    solver = collision_solver(model, task, CollisionAvoidanceLimit(model, pairs), backend)
    closest = drive(model, cfg, solver, 1000, pairs)
    assert closest.min() >= D_S - 1e-3
    assert np.all(np.abs(closest[-100:] - D_S) <= 1e-3), closest[-100:]


@functools.cache
def penetrating_start():
    """A UR5e configuration with wrist_3 about 20 mm into the floor, reached by driving
    the tool down without the collision limit."""
    model = load("ur5e")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask("attachment_site", orientation_cost=0.0, gain=5.0, model=model)
    x, y, _ = cfg.data.site("attachment_site").xpos
    task.set_target(pose_matrix(np.array([x, y, -0.1])))
    solver = qpik.Solver([task], [qpik.VelocityLimit(model)])
    floor, wrist_3 = geom_id(model, "floor"), geom_id(model, "wrist_3")
    while distance(model, cfg.data, floor, wrist_3) > -0.02:
        cfg.integrate_inplace(solver.solve(cfg, DT).qdot, DT)
    return cfg.q.copy(), task


@pytest.mark.parametrize("backend", QP_BACKENDS)
def test_a_penetrating_start_is_pushed_out(backend):
    """Starting 20 mm inside the floor, with the task still pulling down, the wrist comes
    out at up to max_separation_speed (0.5 m/s: 1 mm per tick) — never further in — and
    then stays at d_s."""
    model = load("ur5e")
    pairs = collision_pairs(model)
    q, task = penetrating_start()
    cfg = qpik.Configuration(model, q)
    start = all_distances(model, cfg.data, pairs).min()
    assert start < -0.019
    solver = collision_solver(model, task, CollisionAvoidanceLimit(model, pairs), backend)
    closest = drive(model, cfg, solver, 300, pairs)
    out = int(np.argmax(closest >= D_S - 1e-3))
    assert np.all(np.diff(np.concatenate([[start], closest[: out + 1]])) > 0)
    assert out <= 40  # 25 mm at 1 mm per tick, and a few ticks to settle
    assert np.all(np.abs(closest[out:] - D_S) <= 1e-3)


def waypoints(model, rng, n):
    """``n`` targets (m), shuffled: the centres of the arm's own geoms at home, three
    points under the floor, and random points of the workspace."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_kinematics(model, data)
    own = [data.geom_xpos[g] for g in range(model.ngeom) if model.geom_contype[g] and g != 0]
    under = rng.uniform([-0.5, -0.5, -0.3], [0.5, 0.5, -0.05], size=(3, 3))
    free = rng.uniform([-0.6, -0.6, 0.0], [0.6, 0.6, 0.8], size=(n - len(own) - 3, 3))
    points = np.vstack([own, under, free])
    return points[rng.permutation(n)]


SOAK_TICKS = {"daqp": 20000}
"""Ticks of the obstacle soak per backend in the test suite: issue #8's 2e4 for daqp,
2e3 for the others (all backends ran 2e4 ticks on both arms once, outside CI: see the
closing note of #8)."""


@pytest.mark.slow
@pytest.mark.parametrize("scene", ["ur5e", "panda"])
@pytest.mark.parametrize("backend", QP_BACKENDS)
def test_soak_through_obstacles_never_penetrates(backend, scene):
    """A seeded run with every collision pair of the scene (``SOAK_TICKS``, 2 ms
    ticks): the target jumps every 0.2 s between points inside the arm's own links,
    under the floor and elsewhere, the tool chasing it (K = 20 /s). No pair ever
    penetrates more than 0.1 mm, no command is NaN."""
    ticks = SOAK_TICKS.get(backend, 2000)
    model = load(scene)
    pairs = collision_pairs(model)
    cfg = qpik.Configuration.from_keyframe(model, "home")
    tool = qpik.scenes.facts(scene).tool_frame
    task = qpik.FrameTask(tool, orientation_cost=0.0, gain=20.0, model=model)
    points = waypoints(model, np.random.default_rng(7), max(20, ticks // 100))

    def move_target(t):
        if t % 100 == 0:
            task.set_target(pose_matrix(points[t // 100]))

    solver = collision_solver(model, task, CollisionAvoidanceLimit(model, pairs), backend)
    closest = drive(model, cfg, solver, ticks, pairs, every=move_target)
    assert closest.min() >= -1e-4, (closest.min(), int(np.argmin(closest)))
    assert (closest < D_I).sum() > ticks // 20  # the obstacles were met


def test_solver_reset_forgets_the_limits_memory():
    """``Solver.reset`` reaches the row limits: the pairs' last normals and distances."""
    model = load("ur5e")
    limit = CollisionAvoidanceLimit(model, collision_pairs(model))
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask(qpik.scenes.facts("ur5e").tool_frame, model=model)
    task.set_target_from_configuration(cfg)
    solver = qpik.Solver([task], [limit])
    limit._normals[0] = (1.0, 0.0, 0.0, 1.0)
    limit.distances[0] = 0.1
    solver.reset()
    assert not limit._normals.any() and np.isinf(limit.distances).all()


# -- flat contacts: support rows -------------------------------------------------------------

TILTED = """
<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <body name="holder" pos="0 0 0.05">
      <inertial pos="0 0 0" mass="1" diaginertia="1e-3 1e-3 1e-3"/>
      <joint name="z" type="slide" axis="0 0 1"/>
      <body name="tilted">
        <joint name="tilt_x" axis="1 0 0"/>
        <joint name="tilt_y" axis="0 1 0"/>
        <geom name="{kind}" type="{kind}" size="{size}" euler="{euler}"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""
FLAT_GEOMS = {  # lying flat: size, orientation, support points, those on the floor side
    "cylinder": ("0.04 0.02", "0 0 0", 6, 3),
    "capsule": ("0.02 0.05", "0 90 0", 2, 2),
    "box": ("0.05 0.03 0.02", "0 0 0", 8, 4),
}


def tilted_model(kind):
    size, euler, _, _ = FLAT_GEOMS[kind]
    return mujoco.MjModel.from_xml_string(TILTED.format(kind=kind, size=size, euler=euler))


def support_distances(limit, cfg, dt=DT):
    """Each row's distance (m) from its bound: ``h = γ (d − d_s) / dt`` (not capped)."""
    G, h = rows(limit, cfg, dt)
    return G, (
        h - limit.bound_relaxation
    ) * dt / limit.gain + limit.minimum_distance_from_collisions


@pytest.mark.parametrize("kind", FLAT_GEOMS)
def test_support_rows_are_exact_derivatives_and_never_stricter(kind):
    """A geom lying almost flat near a plane: one row per support point (capsule 2,
    cylinder 6, box 8) besides the pair's own. Each support row is the derivative of its
    point's distance to the plane (finite differences; the pair's own row to MuJoCo's
    accuracy), and no point is closer than the pair's distance: every support row holds
    whenever the pair does."""
    model = tilted_model(kind)
    _, _, count, low = FLAT_GEOMS[kind]
    limit = CollisionAvoidanceLimit(
        model, [("floor", kind)], collision_detection_distance=0.2, max_separation_speed=math.inf
    )
    assert limit.num_rows(model) == 1 + count
    rng = np.random.default_rng(4)
    eps = 1e-7
    for _ in range(10):
        q = np.array([rng.uniform(-0.025, -0.02), *rng.uniform(-1e-3, 1e-3, 2)])
        cfg = qpik.Configuration(model, q)
        G, d = support_distances(limit, cfg)
        active = np.isfinite(d)
        # flat: the points on the floor side are in the band (one may be the witness)
        assert active[0] and active[1:].sum() >= low - 1
        assert np.all(d[active] >= d[0] - 1e-12)
        for j in range(model.nv):
            step = np.zeros(model.nv)
            step[j] = eps
            _, d_plus = support_distances(limit, qpik.Configuration(model, q + step))
            _, d_minus = support_distances(limit, qpik.Configuration(model, q - step))
            both = active & np.isfinite(d_plus) & np.isfinite(d_minus)
            with np.errstate(invalid="ignore"):  # inf − inf off the active rows
                fd = (d_plus - d_minus) / (2 * eps)
            points = both.copy()
            points[0] = False  # the support rows: exact
            np.testing.assert_allclose(-G[points, j], fd[points], atol=1e-6)
            # The pair's own row is as exact as MuJoCo's witness points: to rounding for a
            # box or a capsule, to its convex solver's tolerance for a cylinder.
            own = 1e-6 if kind != "cylinder" else 5e-5
            np.testing.assert_allclose(-G[0, j], fd[0], atol=own)
    # The deepest support point is the pair's witness: for a box its corner (exact),
    # for a capsule its lower cap; for a cylinder a rim point at most r(1 − cos 60°) above.
    for q in ([-0.02, 0.01, -0.02], [-0.01, 0.3, 0.2]):
        cfg = qpik.Configuration(model, np.array(q))
        rows(limit, cfg)
        points = np.zeros((8, 3))
        n = support_points(model, cfg.data, 1, (0.0, 0.0, 1.0), points)
        deepest = points[:n, 2].min()
        if kind == "cylinder":
            assert limit.distances[0] <= deepest <= limit.distances[0] + 0.5 * 0.04 + 1e-12
        else:
            assert deepest == pytest.approx(limit.distances[0], abs=1e-9)


def test_support_rows_outside_the_band_or_range_are_inactive():
    """Tilted far from flat, only the deepest points are within ``SUPPORT_BAND``; beyond
    the detection distance the pair writes nothing."""
    from qpik.limits.collision_avoidance_limit import SUPPORT_BAND

    model = tilted_model("cylinder")
    limit = CollisionAvoidanceLimit(
        model, [("floor", "cylinder")], collision_detection_distance=0.2
    )
    cfg = qpik.Configuration(model, np.array([0.0, 0.6, 0.0]))  # tilted by 0.6 rad
    _, d = support_distances(limit, cfg)
    assert np.all(d[1:][np.isfinite(d[1:])] - d[0] <= SUPPORT_BAND)
    assert np.isfinite(d[1:]).sum() < 6
    far = qpik.Configuration(model, np.array([0.5, 0.0, 0.0]))
    G, h = rows(limit, far)
    assert not G.any() and np.all(h == np.inf)


@pytest.mark.parametrize("damping", [1e-3, 0.01, 0.05])
@pytest.mark.parametrize("scene", ["ur5e", "panda"])
def test_a_wrist_pressed_onto_the_floor_settles(scene, damping):
    """A position-only task pulls the tool 0.2 m under the floor: the wrist lands on a
    flat face and stops. From 0.2 s after the first contact no joint's command flips
    sign between ticks at more than 10 % of its speed limit on both sides, and the
    command dies out."""
    model = load(scene)
    pairs = collision_pairs(model)
    cfg = qpik.Configuration.from_keyframe(model, "home")
    tool = qpik.scenes.facts(scene).tool_frame
    task = qpik.FrameTask(tool, orientation_cost=0.0, model=model)
    x, y, _ = cfg.data.site(tool).xpos
    task.set_target(pose_matrix(np.array([x + 0.1, y, -0.2])))
    limit = CollisionAvoidanceLimit(model, pairs)
    solver = qpik.Solver(
        [task], [qpik.VelocityLimit(model), qpik.ConfigurationLimit(model), limit], damping=damping
    )
    speed = qpik.scenes.velocity_limits(model)
    commands, contact = [], None
    for t in range(1500):
        sol = solver.solve(cfg, DT)
        commands.append(sol.qdot.copy())
        cfg.integrate_inplace(sol.qdot, DT)
        if contact is None and np.isfinite(limit.distances).any():
            contact = t
    assert contact is not None and contact < 1000
    q = np.array(commands[contact + 100 :])  # 0.2 s after the first contact
    fast = np.abs(q) > 0.1 * speed
    flips = (np.sign(q[1:]) != np.sign(q[:-1])) & fast[1:] & fast[:-1]
    assert not flips.any(), np.argwhere(flips)[:5]
    assert np.abs(q[-50:]).max() < 0.05 * speed.min()
    assert all_distances(model, cfg.data, pairs).min() >= D_S - 1e-3

"""The collision limit's compiled rows against its reference (``compute_rows``): the same
rows, bounds, distances, live rows and remembered normals, tick after tick, separated,
in contact and penetrating, with and without the broad phase, for the flat pairs' support
rows and for touching geoms."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import qpik
from qpik.limits.collision_avoidance_limit import CollisionAvoidanceLimit, collision_pairs

from helpers import random_q

pytestmark = pytest.mark.skipif(not qpik.compiled.enabled(), reason="the compiled path is off")

DT = 0.002


def reference_rows(limit, cfg, dt=DT):
    n, nv = limit.num_rows(cfg.model), cfg.model.nv
    G, h = np.full((n, nv), 7.0), np.full(n, -7.0)
    limit.compute_rows(cfg, dt, np.zeros(nv), G, h)
    return G, h


def compiled_rows(limit, cfg, dt=DT):
    """The compiled rows of one tick, into arrays that held garbage, and the live count
    the compiled function returned."""
    from qpik.compiled import collision
    from qpik.compiled.mujoco_c import ADDRESSES

    model, data = cfg.model, cfg.data
    n, nv = limit.num_rows(model), model.nv
    G, h = np.full((n, nv), 7.0), np.full(n, -7.0)
    keep: list = []
    record = collision.limit_record(limit, model, data, G, h, keep)
    count = collision.limit_rows(ADDRESSES, model._address, data._address, record, dt, nv)
    return G, h, count


def assert_same_tick(ref, fast, cfg, dt=DT):
    """Both limits' rows and state after one tick at ``cfg``."""
    G1, h1 = reference_rows(ref, cfg, dt)
    G2, h2, count = compiled_rows(fast, cfg, dt)
    np.testing.assert_allclose(G2, G1, rtol=0, atol=1e-12)
    np.testing.assert_allclose(h2, h1, rtol=1e-13, atol=0)
    assert np.array_equal(np.isinf(h1), np.isinf(h2))
    assert np.array_equal(fast.distances, ref.distances)
    assert fast.live_rows() == ref.live_rows() and count == len(ref.live_rows())
    np.testing.assert_allclose(fast._normals, ref._normals, rtol=0, atol=1e-15)
    return len(ref.live_rows())


def pair_of_limits(model, pairs, **settings):
    return (
        CollisionAvoidanceLimit(model, pairs, **settings),
        CollisionAvoidanceLimit(model, pairs, **settings),
    )


@pytest.mark.parametrize("broadphase", [True, False])
@pytest.mark.parametrize("scene", ["ur5e", "panda", "two_link"])
def test_compiled_rows_are_the_references_at_random_configurations(scene, broadphase):
    """Every pair of each scene, a detection distance of 10 cm so that many are near or
    in contact, 60 seeded configurations in a row (the normals carry over)."""
    model = qpik.scenes.load(scene)
    ref, fast = pair_of_limits(
        model, collision_pairs(model), collision_detection_distance=0.1, broadphase=broadphase,
        bound_relaxation=0.01, max_separation_speed=0.3,
    )  # fmt: skip
    rng = np.random.default_rng(3)
    cfg = qpik.Configuration(model)
    live = 0
    for _ in range(60):
        cfg.update(random_q(model, rng, shrink=1.0))
        live += assert_same_tick(ref, fast, cfg)
    assert live >= 20  # rows written: the pairs near or in contact at many ticks


FLAT = """
<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1" euler="{floor}"/>
    <body name="holder" pos="0 0 0.05">
      <inertial pos="0 0 0" mass="1" diaginertia="1e-3 1e-3 1e-3"/>
      <joint name="z" type="slide" axis="0 0 1"/>
      <body name="tilted">
        <joint name="tilt_x" axis="1 0 0"/>
        <joint name="tilt_y" axis="0 1 0"/>
        <geom name="cylinder" type="cylinder" size="0.04 0.02"/>
        <geom name="capsule" type="capsule" size="0.02 0.05" euler="0 90 0" pos="0.2 0 0"/>
        <geom name="box" type="box" size="0.05 0.03 0.02" pos="-0.2 0 0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.mark.parametrize("plane_first", [True, False])
@pytest.mark.parametrize("floor", ["0 0 0", "4 -3 0"])
def test_compiled_support_rows_are_the_references(floor, plane_first):
    """A capsule, a cylinder and a box lying almost flat on a plane (level or tilted),
    the plane as geom 1 or 2: the pairs' rows and every support row."""
    model = mujoco.MjModel.from_xml_string(FLAT.format(floor=floor))
    groups = (["floor"], ["cylinder", "capsule", "box"])
    ref, fast = pair_of_limits(
        model, [groups if plane_first else groups[::-1]], collision_detection_distance=0.2,
        minimum_distance_from_collisions=0.01,
    )  # fmt: skip
    assert ref.num_rows(model) == 3 + 6 + 2 + 8
    rng = np.random.default_rng(5)
    cfg = qpik.Configuration(model)
    supported = 0
    for _ in range(40):
        cfg.update(np.array([rng.uniform(-0.04, -0.01), *rng.uniform(-0.05, 0.05, 2)]))
        assert_same_tick(ref, fast, cfg)
        supported += sum(i >= 3 for i in ref.live_rows())
    assert supported > 40


def test_compiled_rows_keep_the_normal_of_touching_geoms():
    """At d = 0: the direction between the centres on a first tick, the remembered
    normal after a tick that had one."""
    model = mujoco.MjModel.from_xml_string(
        """<mujoco><worldbody>
        <body><joint type="slide" axis="0 1 0"/><geom name="s1" type="sphere" size="0.25"/></body>
        <body><joint type="slide" axis="1 0 0"/><geom name="s2" type="sphere" size="0.25"/></body>
        </worldbody></mujoco>"""
    )
    ref, fast = pair_of_limits(model, [(["s1"], ["s2"])])
    cfg = qpik.Configuration(model)
    for q in ([0.0, 0.5], [0.0, 0.48], [0.0, 0.5], [0.3, 0.4]):
        cfg.update(np.array(q))
        assert assert_same_tick(ref, fast, cfg) == 1
    assert fast._normals[0, 0] == 1.0


def test_compiled_rows_follow_new_settings():
    """A record is made from the limit's settings: a new gain, cap and detection
    distance give the reference's rows with those."""
    model = qpik.scenes.load("ur5e")
    ref, fast = pair_of_limits(model, collision_pairs(model))
    cfg = qpik.Configuration(model, random_q(model, np.random.default_rng(0), shrink=1.0))
    for limit in (ref, fast):
        limit.gain, limit.max_separation_speed = 0.5, math.inf
        limit.collision_detection_distance = 0.3
    assert assert_same_tick(ref, fast, cfg, dt=0.01) > 0

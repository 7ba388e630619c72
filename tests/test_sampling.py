"""qpik.sampling: random configurations inside the ranges, any joint type, seeded."""

import mujoco
import numpy as np
import pytest

import qpik
from qpik.sampling import random_configuration, random_quaternion

from helpers import SCENES

# nq = 1+1+1+1+4+4+7 = 19, nv = 1+1+1+1+3+3+6 = 16
MIXED = """
<mujoco>
  <compiler angle="radian" autolimits="true"/>
  <worldbody>
    <body name="base" pos="0.5 -0.2 1.0">
      <freejoint name="free"/>
      <geom size="0.1"/>
      <body>
        <joint name="hinge_lim" type="hinge" range="-0.5 1.5"/>
        <geom size="0.1"/>
        <body>
          <joint name="hinge_free" type="hinge"/>
          <geom size="0.1"/>
          <body>
            <joint name="slide_lim" type="slide" range="0.1 0.3"/>
            <geom size="0.1"/>
            <body>
              <joint name="slide_free" type="slide"/>
              <geom size="0.1"/>
              <body>
                <joint name="ball" type="ball"/>
                <geom size="0.1"/>
                <body>
                  <joint name="ball_lim" type="ball" range="0 0.4"/>
                  <geom size="0.1"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.fixture(scope="module")
def mixed():
    return mujoco.MjModel.from_xml_string(MIXED)


def qpos(model, joint, q):
    j = model.joint(joint)
    width = {0: 7, 1: 4}.get(int(j.type[0]), 1)
    return q[j.qposadr[0] : j.qposadr[0] + width]


@pytest.mark.parametrize("shrink", [1.0, 0.5])
def test_shipped_scenes_within_shrunk_ranges(models, shrink):
    rng = np.random.default_rng(0)
    for name in SCENES:
        model = models[name]
        lo, hi = model.jnt_range.T
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo) * shrink
        qs = np.array([random_configuration(model, rng, shrink) for _ in range(300)])
        assert qs.shape == (300, model.nq)
        assert np.all(qs >= mid - half) and np.all(qs <= mid + half)
        # Uniform: the draws fill the interval (no corner of it left out).
        assert np.all(qs.min(axis=0) < mid - 0.8 * half)
        assert np.all(qs.max(axis=0) > mid + 0.8 * half)


def test_same_stream_as_the_former_test_helper(models):
    """For hinge-only models the draw is mid + half·uniform(-1, 1, nq): seeds keep their q."""
    for model in models.values():
        lo, hi = model.jnt_range.T
        expected = 0.5 * (lo + hi) + 0.45 * (hi - lo) * np.random.default_rng(7).uniform(
            -1, 1, model.nq
        )
        q = random_configuration(model, np.random.default_rng(7), 0.9)
        np.testing.assert_array_equal(q, expected)


def test_mixed_joint_types_nq_differs_from_nv(mixed):
    model = mixed
    assert (model.nq, model.nv) == (19, 16)
    rng = np.random.default_rng(1)
    qs = np.array([random_configuration(model, rng, shrink=0.5) for _ in range(500)])
    assert qs.shape == (500, 19)
    pick = {name: np.array([qpos(model, name, q) for q in qs]) for name in _JOINTS}
    assert np.all(np.abs(pick["hinge_lim"] - 0.5) <= 0.5)  # range [-0.5, 1.5] halved
    assert np.all(np.abs(pick["slide_lim"] - 0.2) <= 0.05)
    assert np.all(np.abs(pick["hinge_free"]) <= np.pi) and pick["hinge_free"].max() > 2.5
    assert np.all(np.abs(pick["slide_free"]) <= 1.0)  # qpos0 = 0, half-width 1 m
    free = pick["free"]
    assert np.all(np.abs(free[:, :3] - [0.5, -0.2, 1.0]) <= 1.0)  # box around qpos0
    for quats in (free[:, 3:], pick["ball"], pick["ball_lim"]):
        np.testing.assert_allclose(np.linalg.norm(quats, axis=1), 1.0, atol=1e-12)
    angle = 2 * np.arccos(np.clip(np.abs(pick["ball_lim"][:, 0]), 0, 1))
    assert np.all(angle <= 0.5 * 0.4 + 1e-12) and angle.max() > 0.15
    qpik.Configuration(model, qs[0])  # a valid configuration for the model


_JOINTS = ("free", "hinge_lim", "hinge_free", "slide_lim", "slide_free", "ball", "ball_lim")


def test_quaternions_are_uniform_on_the_sphere():
    rng = np.random.default_rng(2)
    quats = np.array([random_quaternion(rng) for _ in range(8000)])
    np.testing.assert_allclose(np.linalg.norm(quats, axis=1), 1.0, atol=1e-12)
    # Uniform on S^3: every component has mean 0 and second moment 1/4.
    np.testing.assert_allclose(quats.mean(axis=0), 0.0, atol=0.03)
    np.testing.assert_allclose((quats**2).mean(axis=0), 0.25, atol=0.02)


def test_deterministic_with_a_seed(mixed):
    a = random_configuration(mixed, np.random.default_rng(42))
    b = random_configuration(mixed, np.random.default_rng(42))
    c = random_configuration(mixed, np.random.default_rng(43))
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    np.testing.assert_array_equal(random_configuration(mixed, 42), a)  # int seed


@pytest.mark.parametrize("bad", [{"shrink": 0.0}, {"shrink": 1.5}, {"half_width": -1.0}])
def test_bad_arguments_raise(mixed, bad):
    with pytest.raises(qpik.InvalidValueError):
        random_configuration(mixed, np.random.default_rng(0), **bad)
    with pytest.raises(qpik.InvalidValueError, match="Generator"):
        random_configuration(mixed, "seed")


@pytest.mark.parametrize("shrink", [1.0, 0.4])
def test_the_sampler_draws_what_random_configuration_draws(mixed, models, shrink):
    from qpik.sampling import ConfigurationSampler

    for model in (mixed, models["panda"], models["ur5e"]):
        sampler = ConfigurationSampler(model)
        a, b = np.random.default_rng(9), np.random.default_rng(9)
        for _ in range(20):
            np.testing.assert_array_equal(
                sampler.draw(a, shrink), random_configuration(model, b, shrink)
            )


@pytest.mark.parametrize("shrink", [1.0, 0.4])
def test_an_arms_draw_is_the_masked_draw_float_for_float(mixed, models, shrink):
    """On an arm (every qpos entry a limited hinge or slide) the sampler skips the copy
    of qpos0 and the masks: the same floats as the general path's."""
    from qpik.sampling import ConfigurationSampler

    assert not ConfigurationSampler(mixed)._dense  # ball and free joints: the masks
    for name in ("panda", "ur5e"):
        fast, general = ConfigurationSampler(models[name]), ConfigurationSampler(models[name])
        assert fast._dense
        general._dense = False
        a, b = np.random.default_rng(3), np.random.default_rng(3)
        for _ in range(20):
            np.testing.assert_array_equal(fast.draw(a, shrink), general.draw(b, shrink))


def _splitmix64(state: int, count: int) -> list[int]:
    """SplitMix64 written from its published definition on Python ints (the test's
    own statement of the generator the keyed streams index)."""
    out, mask = [], 2**64 - 1
    for _ in range(count):
        state = (state + 0x9E3779B97F4A7C15) & mask
        z = state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & mask
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & mask
        out.append(z ^ (z >> 31))
    return out


def test_a_keyed_stream_is_splitmix64_indexed():
    from qpik.sampling import keyed_uniform, stream_keys

    seed, keys = 12345, np.array([0, 1, 7, 2**40])
    states = stream_keys(seed, keys)
    (start,) = _splitmix64(seed, 1)  # mix64(seed + step)
    step, mask = 0x9E3779B97F4A7C15, 2**64 - 1
    for key, state in zip(keys.tolist(), states.tolist()):  # mix64(start + (key + 1)·step)
        assert state == _splitmix64((start + key * step) & mask, 1)[0]
    U = keyed_uniform(states, np.array([0, 3, 10, 0]), 5)
    for row, state, first in zip(U, states.tolist(), [0, 3, 10, 0]):
        words = _splitmix64(state, first + 5)[first:]
        assert row.tolist() == [(w >> 11) * 2.0**-52 - 1.0 for w in words]
    assert stream_keys(seed + 2**64, keys).tolist() == states.tolist()  # seed modulo 2^64


def test_keyed_streams_are_uniform_and_unrelated():
    from qpik.sampling import keyed_uniform, stream_keys

    n = 40000
    U = keyed_uniform(stream_keys(3, np.arange(n)), np.zeros(n, dtype=int), 6)
    assert U.min() >= -1.0 and U.max() < 1.0
    assert abs(U.mean()) < 0.01 and abs(U.var() - 1 / 3) < 0.01
    C = np.corrcoef(U.T)  # the draws of one stream, and neighbouring keys' first draws
    assert np.abs(C - np.eye(6)).max() < 0.02
    assert abs(np.corrcoef(U[:-1, 0], U[1:, 0])[0, 1]) < 0.02
    hist, _ = np.histogram(U[:, 0], bins=20, range=(-1, 1))
    assert np.abs(hist / (n / 20) - 1).max() < 0.1
    other = keyed_uniform(stream_keys(4, np.arange(n)), np.zeros(n, dtype=int), 1)
    assert abs(np.corrcoef(U[:, 0], other[:, 0])[0, 1]) < 0.02  # another seed


@pytest.mark.parametrize("shrink", [1.0, 0.3])
def test_place_puts_the_joints_where_draw_would(mixed, models, shrink):
    from qpik.sampling import ConfigurationSampler

    for model in (models["panda"], models["ur5e"], mixed):
        sampler = ConfigurationSampler(model)
        adr, mid, half, limited = sampler.intervals()
        U = np.random.default_rng(2).uniform(-1, 1, (4, len(adr)))
        Q = sampler.place(U, np.full(4, shrink))
        h = np.where(limited, shrink * half, half)
        np.testing.assert_array_equal(Q[:, adr], mid + h * U)
        others = np.setdiff1d(np.arange(model.nq), adr)
        np.testing.assert_array_equal(Q[:, others], np.tile(model.qpos0[others], (4, 1)))
        scalar = model.jnt_type >= int(mujoco.mjtJoint.mjJNT_SLIDE)  # slides and hinges
        ranged = scalar & model.jnt_limited.astype(bool)
        lo, hi = model.jnt_range[ranged].T
        inside = Q[:, model.jnt_qposadr[ranged]]
        assert ranged.any() and ((lo <= inside) & (inside <= hi)).all()

"""solve_ik_batch's compiled members against the batched reference: the same attempts,
steps and answers (to the rounding of a reordered sum)."""

from __future__ import annotations

import numpy as np
import pytest

import qpik
from qpik.ik import compiled_batch

from helpers import use_path

pytestmark = pytest.mark.skipif(not qpik.compiled.enabled(), reason="the compiled path is off")


def _case(scene, n, seed=0):
    model = qpik.scenes.load(scene)
    facts = qpik.scenes.facts(scene)
    cfg = qpik.Configuration(model)
    rng = np.random.default_rng(seed)
    lo, hi = model.jnt_range.T
    poses = []
    for _ in range(n):
        cfg.update(rng.uniform(lo, hi))
        poses.append(cfg.get_transform_frame_to_world(facts.tool_frame, facts.tool_frame_type))
    T = np.array([p.as_matrix() for p in poses])
    return model, facts, T, rng.uniform(lo, hi, (n, model.nq))


def _both(model, facts, targets, q0, monkeypatch, **options):
    out = []
    for pure in (False, True):
        use_path(monkeypatch, pure)
        out.append(
            qpik.solve_ik_batch(
                model, facts.tool_frame, targets, facts.tool_frame_type, q0=q0, **options
            )
        )
    return out


def _assert_same(fast, ref):
    np.testing.assert_array_equal(fast.success, ref.success)
    np.testing.assert_array_equal(fast.iterations, ref.iterations)
    np.testing.assert_array_equal(fast.restarts, ref.restarts)
    np.testing.assert_allclose(fast.q, ref.q, rtol=0, atol=1e-8)
    np.testing.assert_allclose(fast.position_error, ref.position_error, rtol=1e-5, atol=1e-12)
    np.testing.assert_allclose(fast.orientation_error, ref.orientation_error, rtol=1e-5, atol=1e-12)


@pytest.mark.parametrize("scene", ["ur5e", "panda"])
@pytest.mark.parametrize(
    "options",
    [{}, {"tuning": qpik.IKTuning(clipped_attempts=0)}, {"max_iterations": 8, "restarts": 2}],
    ids=["default", "exact-steps", "short-budget"],
)
def test_the_compiled_members_take_the_batch_steps(scene, options, monkeypatch):
    model, facts, T, q0 = _case(scene, 30)
    fast, ref = _both(model, facts, T, q0, monkeypatch, **options)
    _assert_same(fast, ref)
    assert fast.success.any()
    if "restarts" in options:
        assert not fast.success.all()


def test_position_targets_and_one_start_for_all(monkeypatch):
    model, facts, T, _ = _case("ur5e", 12, seed=3)
    points = np.vstack([T[:, :3, 3], [[2.0, 0.0, 0.5]]])  # the last out of reach
    fast, ref = _both(model, facts, points, None, monkeypatch, restarts=4)
    _assert_same(fast, ref)
    assert fast.success[:-1].all() and not fast.success[-1]


def test_a_batch_handed_back_runs_on_the_reference(monkeypatch):
    model, facts, T, q0 = _case("panda", 6, seed=1)
    _, ref = _both(model, facts, T, q0, monkeypatch)
    calls = []

    def handed_back(self, *args):
        calls.append(1)

    monkeypatch.setattr(compiled_batch.CompiledBatch, "run", handed_back)
    fast, _ = _both(model, facts, T, q0, monkeypatch)
    assert calls
    _assert_same(fast, ref)


def test_lanes_in_threads_give_the_one_lane_answers(monkeypatch):
    model, facts, T, q0 = _case("panda", 24, seed=6)
    use_path(monkeypatch, pure=False)
    monkeypatch.setattr(compiled_batch, "THREAD_MEMBERS", 4)  # threads from 8 members on
    answers = []
    for lanes in (1, 3):
        monkeypatch.setattr(compiled_batch, "usable_cpus", lambda lanes=lanes: lanes)
        answers.append(
            qpik.solve_ik_batch(model, facts.tool_frame, T, facts.tool_frame_type, q0=q0)
        )
    for field in ("success", "q", "iterations", "restarts", "position_error"):
        np.testing.assert_array_equal(getattr(answers[0], field), getattr(answers[1], field))


@pytest.mark.parametrize("scene", ["ur5e", "panda"])
def test_the_compiled_draw_is_the_reference_restart_bit_for_bit(scene):
    from qpik.compiled.draws import draw
    from qpik.sampling import ConfigurationSampler, keyed_uniform, stream_keys

    model = qpik.scenes.load(scene)
    sampler = ConfigurationSampler(model)
    adr, mid, half, limited = sampler.intervals()
    n = len(adr)
    states = stream_keys(5, np.arange(30))
    q = np.empty(model.nq)
    for attempt, shrink in ((1, 0.25), (2, 0.5), (7, 1.0)):
        U = keyed_uniform(states, np.full(30, (attempt - 1) * n), n)
        Q = sampler.place(U, np.full(30, shrink))
        for m in range(30):
            draw(q, states[m], (attempt - 1) * n, model.qpos0, adr.astype(np.int64), mid,
                 half, limited, shrink)  # fmt: skip
            assert q.tobytes() == Q[m].tobytes()


def test_held_joints_and_threaded_lanes_take_the_batch_steps(monkeypatch):
    model, facts, T, q0 = _case("bimanual", 130, seed=4)  # the other arm's joints held
    monkeypatch.setattr(compiled_batch, "usable_cpus", lambda: 2)  # two lanes of 65
    fast, ref = _both(model, facts, T, q0, monkeypatch, max_iterations=30, restarts=3)
    _assert_same(fast, ref)
    assert (fast.restarts > 0).any() and fast.success.any()
    held = qpik.ik.joints.held_qpos(model, facts.tool_frame, facts.tool_frame_type)
    assert len(held) and np.array_equal(fast.q[:, held], q0[:, held])


def test_counts_beyond_int64_and_any_integer_seed(monkeypatch):
    model, facts, T, q0 = _case("ur5e", 4, seed=2)
    options = dict(max_iterations=15, restarts=2**63, seed=np.int64(7))
    fast, ref = _both(model, facts, T[:2], q0[:2], monkeypatch, **options)
    _assert_same(fast, ref)
    assert fast.success.all()
    again, _ = _both(model, facts, T[:2], q0[:2], monkeypatch, max_iterations=15, seed=7 + 2**64)
    np.testing.assert_array_equal(again.q, fast.q)  # the seed is taken modulo 2**64

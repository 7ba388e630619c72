"""The search's compiled attempt against the Python loop: the same attempts, steps and
answers (to the rounding of a reordered sum), and the loop where it hands back."""

from __future__ import annotations

import math

import numpy as np
import pytest

import qpik
from qpik.compiled.ik import ieee_remainder
from qpik.ik import attempt as attempt_module

from helpers import use_path

pytestmark = pytest.mark.skipif(not qpik.compiled.enabled(), reason="the compiled path is off")


def _targets(scene, n, seed=0):
    model = qpik.scenes.load(scene)
    facts = qpik.scenes.facts(scene)
    cfg = qpik.Configuration(model)
    rng = np.random.default_rng(seed)
    lo, hi = model.jnt_range[:, 0], model.jnt_range[:, 1]
    out = []
    for _ in range(n):
        cfg.update(rng.uniform(lo, hi))
        out.append(cfg.get_transform_frame_to_world(facts.tool_frame, facts.tool_frame_type))
    return model, facts, [T.as_matrix() for T in out]


def _solve_all(model, facts, targets, monkeypatch, pure, **options):
    use_path(monkeypatch, pure)
    frame = (facts.tool_frame, facts.tool_frame_type)
    return [
        qpik.solve_ik(model, frame[0], T, frame[1], seed=i, **options)
        for i, T in enumerate(targets)
    ]


def _assert_same(fast, ref, model):
    lo, hi = model.jnt_range.T
    for a, b in zip(fast, ref):
        assert np.all((lo <= a.q) & (a.q <= hi))
        assert (a.success, a.iterations, a.restarts) == (b.success, b.iterations, b.restarts)
        np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-9)
        assert a.position_error == pytest.approx(b.position_error, rel=1e-6, abs=1e-12)
        assert a.orientation_error == pytest.approx(b.orientation_error, rel=1e-6, abs=1e-12)


@pytest.mark.parametrize("scene", ["ur5e", "panda"])
@pytest.mark.parametrize(
    "options",
    [
        {},
        {"tuning": qpik.IKTuning(clipped_attempts=0)},  # every step the box QP's
        {"max_iterations": 8, "restarts": 3},  # attempts that run out and fail
    ],
    ids=["default", "exact-steps", "short-budget"],
)
def test_the_compiled_attempt_takes_the_reference_steps(scene, options, monkeypatch):
    model, facts, targets = _targets(scene, 40)
    fast = _solve_all(model, facts, targets, monkeypatch, pure=False, **options)
    ref = _solve_all(model, facts, targets, monkeypatch, pure=True, **options)
    _assert_same(fast, ref, model)
    assert any(r.success for r in fast)
    if "restarts" in options:
        assert not all(r.success for r in fast)


def test_settings_that_change_between_searches_are_each_searchs_own(monkeypatch):
    """One model, searches alternating their budget, tolerances, tuning and target kind:
    each is the reference's (the compiled attempt writes its settings only when they
    change, and a longer budget gets a longer history)."""
    model, facts, targets = _targets("ur5e", 6, seed=7)
    frame = (facts.tool_frame, facts.tool_frame_type)
    settings = [
        {"max_iterations": 8, "restarts": 2},
        {"max_iterations": 150, "position_tolerance": 1e-6},
        {"max_iterations": 8, "restarts": 2},
        {"tuning": qpik.IKTuning(clipped_attempts=0, lm_weight=0.5)},
        {"orientation_tolerance": 1e-2},
        {},
    ]
    results = {}
    for pure in (False, True):
        use_path(monkeypatch, pure)
        results[pure] = [
            qpik.solve_ik(model, frame[0], T[:3, 3] if k == 4 else T, frame[1], seed=k, **opts)
            for k, (T, opts) in enumerate(zip(targets, settings))
        ]
    _assert_same(results[False], results[True], model)


def test_position_only_and_unreachable_targets(monkeypatch):
    model, facts, targets = _targets("ur5e", 20, seed=4)
    points = [T[:3, 3] for T in targets] + [np.array([2.0, 0.0, 0.5])]  # the last: too far
    fast = _solve_all(model, facts, points, monkeypatch, pure=False, restarts=5)
    ref = _solve_all(model, facts, points, monkeypatch, pure=True, restarts=5)
    _assert_same(fast, ref, model)
    assert not fast[-1].success and all(r.success for r in fast[:-1])


def test_an_attempt_handed_back_runs_on_the_reference(monkeypatch):
    model, facts, targets = _targets("panda", 5, seed=2)
    ref = _solve_all(model, facts, targets, monkeypatch, pure=True)
    calls = []

    def handed_back(self, q, *args):
        calls.append(1)
        return attempt_module.NEEDS_REFERENCE, q, 0.0, 0.0, 0

    monkeypatch.setattr(attempt_module.CompiledAttempt, "run", handed_back)
    fast = _solve_all(model, facts, targets, monkeypatch, pure=False)
    assert calls
    _assert_same(fast, ref, model)


def test_pure_searches_without_the_compiled_attempt(monkeypatch):
    monkeypatch.setenv("QPIK_PURE", "1")
    model, facts, targets = _targets("ur5e", 1)
    monkeypatch.setattr(attempt_module.CompiledAttempt, "run", None)  # would fail if called
    assert qpik.solve_ik(model, facts.tool_frame, targets[0], facts.tool_frame_type).success


def test_the_remainder_is_ieee_to_the_bit():
    rng = np.random.default_rng(5)
    y = 2.0 * math.pi
    xs = [*rng.uniform(-40.0, 40.0, 20000), *(k * math.pi for k in range(-9, 10)), -0.0]
    for x in xs:
        assert ieee_remainder(x, y) == math.remainder(x, y), x

"""The search's tuning (qpik.ik.IKTuning): checked by name, and read alike by the single
and the batched search."""

import dataclasses

import numpy as np
import pytest

import qpik
from qpik.ik import DEFAULT_TUNING, IKTuning, solve_ik, solve_ik_batch
from qpik.sampling import random_configuration

from helpers import SITE


def test_defaults_and_the_derived_rules():
    t = IKTuning()
    assert t == DEFAULT_TUNING
    assert (t.lm_weight, t.base_damping, t.stall_window, t.stall_decrease) == (0.02, 1e-4, 3, 0.05)
    assert (t.range_gain, t.restart_spread, t.clipped_attempts) == (0.95, (0.4, 0.2), 10)
    assert [t.spread(k) for k in (1, 2, 3, 4, 9)] == pytest.approx([0.4, 0.6, 0.8, 1.0, 1.0])
    assert t.damping(0.0) == pytest.approx(1e-4)
    assert t.damping(2.0) == pytest.approx(np.sqrt(0.02 * 4.0 + 1e-8), rel=1e-15)
    with pytest.raises(dataclasses.FrozenInstanceError):
        t.lm_weight = 1.0  # type: ignore[misc]


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("lm_weight", 0.0),
        ("lm_weight", float("nan")),
        ("base_damping", 1e-6),
        ("base_damping", True),
        ("stall_window", 0),
        ("stall_window", 2.0),
        ("stall_decrease", 1.0),
        ("range_gain", 1.5),
        ("restart_spread", (0.0, 0.1)),
        ("restart_spread", [0.4, 0.2]),
        ("restart_spread", (0.4, -0.1)),
        ("clipped_attempts", -1),
        ("clipped_attempts", True),
    ],
)
def test_bad_settings_are_refused_by_name(name, value):
    with pytest.raises(qpik.InvalidValueError, match=name):
        IKTuning(**{name: value})


def test_numbers_given_as_arrays_are_kept_as_floats(models):
    """A tuning is a value: 0-d arrays become floats (a later change in place to the
    array given is no change to the tuning), and the search takes it (its key hashes)."""
    gain = np.array(0.9)
    t = IKTuning(lm_weight=np.array(0.02), range_gain=gain, restart_spread=(np.array(0.4), 0.2))
    gain[()] = 0.1
    assert (t.lm_weight, t.range_gain, t.restart_spread) == (0.02, 0.9, (0.4, 0.2))
    assert all(type(v) is float for v in (t.lm_weight, t.range_gain, *t.restart_spread))
    assert t == IKTuning(range_gain=0.9)
    assert solve_ik(models["ur5e"], SITE["ur5e"], np.array([0.3, 0.2, 0.4]), tuning=t).success


def test_the_searches_refuse_anything_but_a_tuning(models):
    model, site = models["ur5e"], SITE["ur5e"]
    for call in (
        lambda t: solve_ik(model, site, np.array([0.3, 0.2, 0.4]), tuning=t),
        lambda t: solve_ik_batch(model, site, np.array([[0.3, 0.2, 0.4]]), tuning=t),
        lambda t: qpik.solve_ik_all(model, site, np.array([0.3, 0.2, 0.4]), tuning=t),
    ):
        with pytest.raises(qpik.InvalidValueError, match="IKTuning"):
            call({"lm_weight": 0.1})


def test_a_tuning_reaches_the_single_and_the_batched_search_alike(models):
    """One attempt (no restarts) from the same starts under a tuning that stalls early
    and damps more: the single and the batched search take as many iterations and
    succeed on the same targets — and the tuning changed the search."""
    model, site = models["ur5e"], SITE["ur5e"]
    rng = np.random.default_rng(3)
    cfg = qpik.Configuration(model)
    targets, starts = [], []
    for _ in range(12):
        cfg.update(random_configuration(model, rng))
        targets.append(cfg.get_transform_frame_to_world(site, "site").as_matrix())
        starts.append(random_configuration(model, rng))
    T, Q0 = np.array(targets), np.array(starts)
    tuning = IKTuning(lm_weight=0.1, stall_window=2, stall_decrease=0.2)
    for t in (DEFAULT_TUNING, tuning):
        batch = solve_ik_batch(model, site, T, q0=Q0, restarts=0, tuning=t)
        single = [solve_ik(model, site, T[i], q0=Q0[i], restarts=0, tuning=t) for i in range(12)]
        assert batch.iterations.tolist() == [r.iterations for r in single]
        assert batch.success.tolist() == [r.success for r in single]
    default = solve_ik_batch(model, site, T, q0=Q0, restarts=0)
    assert default.iterations.tolist() != batch.iterations.tolist()

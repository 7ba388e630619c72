"""Pose checks: the float fast path and the NumPy reference give the same verdicts."""

import mink
import numpy as np
import pytest

import qpik
from qpik.pose import ROTATION_TOL, checked_pose, checked_pose_reference

from helpers import pose_matrix, random_rotation


def candidates(rng):
    """Valid poses and every kind of invalid one, some right at the tolerance."""
    for _ in range(30):
        R = random_rotation(rng).as_matrix()
        p = rng.normal(size=3)
        yield pose_matrix(p, R)
        yield pose_matrix(p, R + rng.uniform(-3, 3) * ROTATION_TOL * rng.normal(size=(3, 3)))
        yield pose_matrix(p, -R)  # det = −1: a reflection
        bad = pose_matrix(p, R)
        bad[rng.integers(0, 4), rng.integers(0, 4)] = rng.choice([np.nan, np.inf, -np.inf])
        yield bad
        row = pose_matrix(p, R)
        row[3, rng.integers(0, 4)] += 1e-9
        yield row
    yield pose_matrix([1e308, 1e308, 1e308])  # finite, if huge
    yield mink.SE3.from_rotation_and_translation(random_rotation(rng), np.ones(3))
    yield np.eye(4).tolist()
    yield np.eye(4, dtype=np.float32)


def verdict(check, T):
    try:
        out = check(T, "T")
    except qpik.InvalidValueError as exc:
        return "invalid", str(exc).split(":")[0]
    return "ok", out


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
def test_fast_and_reference_pose_checks_agree():
    rng = np.random.default_rng(50)
    count = {"ok": 0, "invalid": 0}
    for T in candidates(rng):
        fast, ref = verdict(checked_pose, T), verdict(checked_pose_reference, T)
        assert fast[0] == ref[0], T
        count[fast[0]] += 1
        if fast[0] == "ok":
            R, p = fast[1]
            np.testing.assert_array_equal(np.array(R), ref[1][:3, :3])
            np.testing.assert_array_equal(np.array(p), ref[1][:3, 3])
        else:
            assert fast[1] == ref[1]  # the same message
    assert count["ok"] > 30 and count["invalid"] > 60


@pytest.mark.parametrize(
    "T",
    [np.eye(4).astype(str), np.eye(4).astype(bool), np.eye(4).astype(complex), [[1, 2]], "eye"],
)
def test_non_numeric_poses_are_refused(T):
    for check in (checked_pose, checked_pose_reference):
        with pytest.raises(qpik.InvalidValueError):
            check(T, "T")


def _at_the_tolerance(rng, n):
    """Scaled rotations ``(1 + s) R`` whose ``(RᵀR)_ii − 1 = 2s + s²`` straddles
    ROTATION_TOL within ~1e-15."""
    s = (np.sqrt(1.0 + ROTATION_TOL) - 1.0) * (1.0 + rng.uniform(-1e-9, 1e-9, n))
    return np.array(
        [pose_matrix(rng.normal(size=3), (1.0 + x) * random_rotation(rng).as_matrix()) for x in s]
    )


def test_the_batched_check_is_the_single_one_at_the_tolerance():
    from qpik.batch.rows import pose_targets

    T = _at_the_tolerance(np.random.default_rng(7), 3000)
    single = np.array([verdict(checked_pose, t)[0] == "ok" for t in T])
    assert 0.2 < single.mean() < 0.8  # both sides of the tolerance are drawn
    good = T[single]
    pose_targets(good)  # all at once (NumPy's batched arithmetic), none refused
    for i in np.flatnonzero(~single).tolist():  # each bad one refused among good ones
        with pytest.raises(qpik.InvalidValueError, match=r"targets\[5\]"):
            pose_targets(np.concatenate([good[:5], T[i : i + 1], good[5:300]]))

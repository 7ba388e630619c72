"""A frame task's compiled ``set_target`` (given by a compiled Solver) against the
reference's: the same floats in the same buffers, the same errors with nothing written,
the reference for what it does not take, and the same ticks after it."""

from __future__ import annotations

import mink
import mujoco
import numpy as np
import pytest

import qpik

from helpers import use_path

pytestmark = pytest.mark.skipif(not qpik.compiled.enabled(), reason="the compiled path is off")

BUFFERS = ("_R_d", "_p_d", "_quat_d", "_velocity")
SITE = "attachment_site"


def _pair(model):
    """A task of a compiled Solver (its set_target compiled) and a reference task."""
    fast, ref = qpik.FrameTask(SITE, gain=20.0), qpik.FrameTask(SITE, gain=20.0)
    qpik.Solver([fast], [qpik.VelocityLimit(model)])
    assert fast._write_pose is not None and ref._write_pose is None
    return fast, ref


def _pose(rng, angle_noise=0.0):
    quat, R = rng.normal(size=4), np.empty(9)
    mujoco.mju_quat2Mat(R, quat / np.linalg.norm(quat))
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R.reshape(3, 3) + angle_noise, rng.uniform(-1, 1, 3)
    return T


def _state(task):
    lists = None if task._p_d_list is None else (task._p_d_list, task._quat_d_list)
    return [getattr(task, n).copy() for n in BUFFERS] + [
        task._has_omega, task._has_target, task._vel_list, lists
    ]  # fmt: skip


def _assert_same_buffers(fast, ref):
    for name in BUFFERS:
        np.testing.assert_array_equal(getattr(fast, name), getattr(ref, name), err_msg=name)
    assert (fast._has_omega, fast._has_target) == (ref._has_omega, ref._has_target)
    if fast._p_d_list is not None:  # (else made from the buffers when the rows read them)
        assert fast._vel_list == ref._vel_list


def test_the_compiled_target_is_the_references_float_for_float():
    model = qpik.scenes.load("ur5e")
    fast, ref = _pair(model)
    rng = np.random.default_rng(0)
    ref.set_target(_pose(rng), velocity=np.array([0.1, 0, 0, 0, 0, 0.3]))
    fast.set_target(ref.target.as_matrix(), velocity=np.array([0.1, 0, 0, 0, 0, 0.3]))
    cfg = qpik.Configuration.from_keyframe(model, "home")
    twists = [None, rng.normal(size=6), np.r_[rng.normal(size=3), 0.0, 0.0, -0.0]]
    for k in range(300):
        T = _pose(rng, 1e-8 * (k % 3))  # within the rotation tolerance too
        V = twists[k % 3]
        fast.set_target(T, velocity=V)
        ref.set_target(T, velocity=V)
        assert fast._p_d_list is None  # written by the compiled call
        _assert_same_buffers(fast, ref)
        if k % 10 == 0:  # the reference rows read the floats made from the buffers
            problems = [
                qpik.problem.build_problem(cfg, [task], 0.01, [], 0.002) for task in (fast, ref)
            ]
            np.testing.assert_array_equal(problems[0].A, problems[1].A)
            np.testing.assert_array_equal(problems[0].b, problems[1].b)
            lists = ("_p_d_list", "_quat_d_list", "_vel_list")
            assert [getattr(fast, n) for n in lists] == [getattr(ref, n) for n in lists]


SPOILS = {
    "nan": lambda M: M.__setitem__((0, 3), np.nan),
    "inf": lambda M: M.__setitem__((2, 1), -np.inf),
    "bottom": lambda M: M.__setitem__((3, 2), 1e-9),
    "bottom-nan": lambda M: M.__setitem__((3, 3), np.nan),
    "reflection": lambda M: M.__setitem__((slice(None, 3), 0), -M[:3, 0]),
    "off-rotation": lambda M: M.__setitem__((0, 0), M[0, 0] + 1e-5),
    "nan-twist": "twist",
}


@pytest.mark.parametrize("spoil", list(SPOILS))
def test_a_bad_pose_raises_the_references_error_and_writes_nothing(spoil):
    model = qpik.scenes.load("ur5e")
    fast, ref = _pair(model)
    rng = np.random.default_rng(1)
    T0 = _pose(rng)
    fast.set_target(T0)
    ref.set_target(T0)
    before = _state(fast)
    T, V = _pose(rng), np.array([0.1, 0.0, 0.0, 0.0, 0.2, 0.0])
    if spoil == "nan-twist":
        V[4] = np.nan
    else:
        SPOILS[spoil](T)
    errors = []
    for task in (fast, ref):
        with pytest.raises(qpik.InvalidValueError) as e:
            task.set_target(T, velocity=V)
        errors.append(str(e.value))
    assert errors[0] == errors[1]
    after = _state(fast)
    for a, b in zip(before[:4], after[:4]):
        np.testing.assert_array_equal(a, b)
    assert before[4:] == after[4:]


def test_what_the_compiled_call_does_not_take_is_set_by_the_reference():
    """A twist as a pair (v, ω) or a 2 × 3 array, a mink.SE3, a float32, a
    non-contiguous or a wrongly shaped pose go to the reference, with its floats (and
    its errors)."""
    model = qpik.scenes.load("ur5e")
    fast, ref = _pair(model)
    rng = np.random.default_rng(2)
    T = _pose(rng)
    others = [
        (T, {"velocity": (np.array([0.0, 0.1, 0.0]), np.array([0.2, 0.0, 0.0]))}),
        (T, {"velocity": np.array([[0.0, 0.1, 0.0], [0.0, 0.0, 0.3]])}),
        (T, {"velocity": np.array([0.0, 0.1, 0.0, 0.2, 0.0, 0.0], dtype=np.float32)}),
        (mink.SE3.from_matrix(T), {}),
        (T.astype(np.float32), {}),
        (np.asfortranarray(T), {}),
        (np.repeat(T, 2, axis=1)[:, ::2], {}),
    ]
    for given, kw in others:
        fast.set_target(given, **kw)
        ref.set_target(given, **kw)
        assert fast._p_d_list is not None  # set by the reference
        _assert_same_buffers(fast, ref)
    for task in (fast, ref):
        with pytest.raises(qpik.InvalidValueError, match="4"):
            task.set_target(T[:3])


def test_ticks_after_compiled_targets_are_the_references(monkeypatch):
    """A circle of targets set every tick: the compiled Solver's commands equal the
    reference Solver's (its own set_target in Python) to 1e-12 rad/s."""
    model = qpik.scenes.load("ur5e")
    runs = []
    for pure in (False, True):
        use_path(monkeypatch, pure)
        task = qpik.FrameTask(SITE, gain=40.0)
        limits = [qpik.ConfigurationLimit(model), qpik.VelocityLimit(model)]
        solver = qpik.Solver([task], limits, damping=0.01)
        assert (task._write_pose is None) is pure
        cfg = qpik.Configuration.from_keyframe(model, "home")
        T0 = cfg.get_transform_frame_to_world(SITE, "site").as_matrix()
        qdots = []
        for k in range(300):
            T = T0.copy()
            T[:3, 3] += 0.1 * np.array([np.cos(k / 30) - 1, np.sin(k / 30), 0.0])
            task.set_target(T)
            qdots.append(solver.solve_and_integrate(cfg, 0.002).qdot.copy())
        runs.append(np.array(qdots))
    np.testing.assert_allclose(runs[0], runs[1], rtol=0, atol=1e-12)


def test_a_copy_or_a_pickle_sets_its_own_target():
    """A deep copy's (or an unpickled task's) buffers are its own: its set_target (the
    reference's, until a compiled Solver takes it) leaves the original's target as it
    was."""
    import copy
    import pickle

    model = qpik.scenes.load("ur5e")
    fast, _ = _pair(model)
    rng = np.random.default_rng(3)
    T0 = _pose(rng)
    fast.set_target(T0)
    for other in (copy.deepcopy(fast), pickle.loads(pickle.dumps(fast))):
        assert other._write_pose is None
        other.set_target(_pose(rng))
        np.testing.assert_array_equal(fast._p_d, T0[:3, 3])
        assert not np.array_equal(other._p_d, fast._p_d)


def test_a_twist_of_no_entries_is_refused_and_one_on_a_buffer_is_read_first():
    """A 0-length velocity is the reference's error, not a resting target; a twist
    whose memory is the task's own rotation buffer is read before the new rotation is
    written there, as the reference copies it first."""
    model = qpik.scenes.load("ur5e")
    fast, ref = _pair(model)
    T = np.eye(4)
    T[:3, 3] = 0.3
    errors = []
    for task in (fast, ref):
        with pytest.raises(qpik.InvalidValueError) as e:
            task.set_target(T, velocity=np.zeros(0))
        errors.append(str(e.value))
        assert not task.has_target
    assert errors[0] == errors[1]
    T2 = np.eye(4)
    T2[:3, :3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    for task in (fast, ref):
        task.set_target(np.eye(4))
        V = task._R_d.reshape(-1)[:6]  # the old rotation's entries, in the task's buffer
        task.set_target(T2, velocity=V)
    assert fast._p_d_list is None  # the compiled call took it
    _assert_same_buffers(fast, ref)
    np.testing.assert_array_equal(fast._velocity, [1.0, 0.0, 0.0, 0.0, 1.0, 0.0])

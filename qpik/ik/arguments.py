"""The arguments of the IK searches, checked (:func:`qpik.solve_ik` and the searches
built on it: :func:`qpik.solve_ik_all`, :func:`qpik.solve_ik_frames`,
:func:`qpik.solve_ik_batch`): the frame's name, the tolerances, the budget and the
tuning, the target, and the start and reference configurations.

Each check raises :class:`~qpik.InvalidValueError` naming the argument, so that every
search refuses a bad input with the same words.
"""

from __future__ import annotations

import mink
import mujoco
import numpy as np

from ..configuration import home_qpos
from ..exceptions import InvalidValueError
from ..validation import as_float_array, check_scalar, short_finite
from .joints import ranges
from .tuning import IKTuning, check_tuning


def check_search(
    tolerances: tuple[object, object],
    budget: tuple[object, object, object, object],
    check_collisions: object,
    tuning: IKTuning | None,
) -> tuple[tuple[float, float], tuple[int, int, int, int], IKTuning]:
    """The search's checked settings: ``(position, orientation)`` tolerances (m, rad,
    > 0), the budget ``(max_iterations ≥ 1, restarts ≥ 0, seed ≥ 0, candidates ≥ 1)``,
    and the tuning; a bad one raises, naming it."""
    checked = (
        check_scalar(tolerances[0], "position_tolerance", strict=True),
        check_scalar(tolerances[1], "orientation_tolerance", strict=True),
    )
    counts = (
        count(budget[0], "max_iterations", 1),
        count(budget[1], "restarts", 0),
        count(budget[2], "seed", 0),
        count(budget[3], "candidates", 1),
    )
    if not isinstance(check_collisions, bool):
        raise InvalidValueError(f"check_collisions must be True or False, got {check_collisions!r}")
    return checked, counts, check_tuning(tuning)


def check_frame_name(frame_name: object, caller: str) -> None:
    """Refuse a ``frame_name`` that is not a string — saying what to call instead when
    the call looks like mink's ``solve_ik(configuration, tasks, dt, ...)``, one control
    tick, which is :meth:`qpik.Solver.solve` here."""
    if isinstance(frame_name, str):
        return
    raise InvalidValueError(
        f"{caller}: frame_name must be the name of a frame, got {frame_name!r}. qpik.{caller} "
        "is whole-configuration IK (a configuration that puts the frame at a target, for "
        "planning); for one control tick, as mink.solve_ik(configuration, tasks, dt, ...) "
        "computes, use qpik.Solver(tasks, limits).solve(configuration, dt)"
    )


def target_pose(target: object) -> tuple[np.ndarray, bool]:
    """``(T, position_only)``: the target as a 4×4 pose (identity rotation for a
    3-vector); FrameTask's ``set_target`` checks it (finite, a rotation)."""
    if isinstance(target, mink.SE3):
        return target.as_matrix(), False
    T = as_float_array(target, "target")
    if T.shape == (3,):
        p, T = T, np.eye(4)
        T[:3, 3] = p
        return T, True
    if T.shape == (4, 4):
        return T, False
    raise InvalidValueError(
        f"target must be a 4x4 pose, a mink.SE3 or a 3-vector (m), got shape {T.shape}"
    )


def start_and_reference(
    model: mujoco.MjModel,
    q0: np.ndarray | None,
    posture: np.ndarray | None,
    start: np.ndarray | None,
    bounds: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """``(start, reference)``: the first attempt's configuration (``q0``, else the
    configuration's ``start``, else ``posture``, else the ``home`` keyframe, else
    ``qpos0``) and the one solutions are chosen near (``posture``, else the start), both
    clipped into the limited joints' ranges (``bounds``:
    :func:`~qpik.ik.joints.ranges` of the model, if at hand)."""
    for name, value in (("q0", q0), ("posture", posture)):
        if value is not None:
            plain = type(value) is np.ndarray and value.dtype == np.float64  # checked as is
            q = value if plain else as_float_array(value, name)
            if q.shape != (model.nq,) or not short_finite(q):
                shown = np.asarray(value).tolist()
                raise InvalidValueError(
                    f"{name} must be {model.nq} finite numbers (nq), got {shown}"
                )
    given = q0 if q0 is not None else start if start is not None else posture
    if given is None:
        given = home_qpos(model)
    lo, hi = ranges(model) if bounds is None else bounds
    first = np.minimum(np.maximum(np.asarray(given, dtype=float), lo), hi)
    return first, first if posture is None else np.minimum(np.maximum(posture, lo), hi)


def count(value: object, name: str, minimum: int) -> int:
    """``value`` as an int if it is an integer ≥ ``minimum`` (a bool is not), else
    refused by name."""
    if type(value) is int and value >= minimum:
        return value  # the common case (a bool's type is bool)
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise InvalidValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)

"""All solution branches of a batch-IK target (:func:`solve_ik_all`), from many seeded
starts of :func:`qpik.solve_ik`."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from .ik import IKResult, _count, _start, solve_ik
from .sampling import random_configuration
from .validation import check_scalar


def solve_ik_all(
    model: mujoco.MjModel,
    frame_name: str,
    target: object,
    frame_type: str = "site",
    *,
    posture: np.ndarray | None = None,
    attempts: int = 64,
    distinct: float = 0.05,
    seed: int = 0,
    **options: object,
) -> list[IKResult]:
    """The distinct solution branches of ``target``, nearest to ``posture`` first.

    Runs :func:`solve_ik` from ``attempts`` configurations drawn within the ranges
    (seeded; no restarts each, ``options`` passed on: tolerances, ``max_iterations``,
    ``check_collisions``) and keeps the successes that differ from every kept one by more
    than ``distinct`` rad on some joint — differences taken modulo 2π on joints whose
    range spans more than 2π (the same pose of the joint). Sorted by that distance to
    ``posture`` (default: the model's ``home`` keyframe, else ``qpos0``). Bounded:
    ``attempts · max_iterations`` iterations at most. ``distinct`` (rad) must exceed how
    far two answers of one branch can lie apart within the tolerances (near a
    singularity, ~tolerance/σ): 1e-3 split branches there, 0.05 did not.

    Measured on 20 random reachable UR5e poses: 8 branches on 12 (64 attempts, ~80 ms)
    and on 15 (200 attempts); three poses gave 4 and one 6 either way — fewer branches
    inside the ranges, or a search that misses them (not settled yet).

    Returns:
        The branches; when none succeeds, a list of one: the closest failure
        (``success=False``), as :func:`solve_ik` would return it.
    """
    attempts = _count(attempts, "attempts", 1)
    distinct = check_scalar(distinct, "distinct", strict=True)
    reference = _start(model, None, posture, None)
    wraps = _wrapping_joints(model)
    rng = np.random.default_rng(_count(seed, "seed", 0))
    found: list[IKResult] = []
    closest: IKResult | None = None
    for i in range(attempts):
        start = reference if i == 0 else random_configuration(model, rng)
        r = solve_ik(model, frame_name, target, frame_type, q0=start, restarts=0, **options)
        if not r.success:
            if closest is None or r.position_error < closest.position_error:
                closest = r
            continue
        if all(_joint_distance(r.q, other.q, wraps) > distinct for other in found):
            found.append(r)
    if not found:
        assert closest is not None
        return [closest]
    return sorted(found, key=lambda r: _joint_distance(r.q, reference, wraps))


def _wrapping_joints(model: mujoco.MjModel) -> np.ndarray:
    """Mask over ``qpos`` of the hinges whose range spans more than 2π (or that are
    unlimited): their angles are compared modulo 2π."""
    mask = np.zeros(model.nq, dtype=bool)
    for j in range(model.njnt):
        if int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_HINGE):
            lo, hi = model.jnt_range[j]
            if not model.jnt_limited[j] or hi - lo > 2.0 * math.pi:
                mask[model.jnt_qposadr[j]] = True
    return mask


def _joint_distance(a: np.ndarray, b: np.ndarray, wraps: np.ndarray) -> float:
    """Largest joint difference (rad/m), modulo 2π on the wrapping hinges."""
    d = a - b
    d[wraps] = np.remainder(d[wraps] + math.pi, 2.0 * math.pi) - math.pi
    return float(np.max(np.abs(d), initial=0.0))

"""All solution branches of a batch-IK target (:func:`solve_ik_all`), from many seeded
starts of :func:`qpik.solve_ik`."""

from __future__ import annotations

import mujoco
import numpy as np

from .ik import IKResult, _count, _start, solve_ik
from .ik_iteration import Wrap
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
    _, reference = _start(model, None, posture, None)
    wrap = Wrap(model)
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
        if all(wrap.distance(r.q, other.q) > distinct for other in found):
            found.append(r)
    if not found:
        assert closest is not None
        return [closest]
    return sorted(found, key=lambda r: wrap.distance(r.q, reference))

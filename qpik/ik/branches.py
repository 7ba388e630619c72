"""All solution branches of a batch-IK target (:func:`solve_ik_all`), from many seeded
starts of :func:`qpik.solve_ik`."""

from __future__ import annotations

import inspect
from typing import Any

import mujoco
import numpy as np

from ..exceptions import InvalidValueError, UnknownNameError
from ..sampling import random_configuration
from ..validation import check_model, check_scalar
from .arguments import check_frame_name, count, start_and_reference
from .joints import Wrap, held_qpos
from .search import IKResult, solve_ik

ATTEMPTS = 128
"""Default starts of :func:`solve_ik_all` (see its docstring for what they find)."""
_OWN = {"q0": "posture", "restarts": "attempts"}
""":func:`solve_ik`'s arguments that :func:`solve_ik_all` sets itself, and its own
argument that plays the part."""


def solve_ik_all(
    model: mujoco.MjModel,
    frame_name: str,
    target: object,
    frame_type: str = "site",
    *,
    posture: np.ndarray | None = None,
    attempts: int = ATTEMPTS,
    distinct: float = 0.05,
    seed: int = 0,
    **options: Any,
) -> list[IKResult]:
    """The distinct solution branches of ``target``, nearest to ``posture`` first.

    Runs :func:`solve_ik` from ``attempts`` configurations drawn within the ranges
    (seeded; no restarts each, ``options`` passed on: tolerances, ``max_iterations``,
    ``check_collisions``) and keeps the successes that differ from every kept one by more
    than ``distinct`` rad on some joint — differences taken modulo 2π on joints whose
    range spans 2π or more (the same pose of the joint). Sorted by that distance to
    ``posture`` (default: the model's ``home`` keyframe, else ``qpos0``). Bounded:
    ``attempts · max_iterations`` iterations at most. ``distinct`` (rad) must exceed how
    far two answers of one branch can lie apart within the tolerances (near a
    singularity, ~tolerance/σ), and stay below the distance between two branches: the
    default 0.05 rad does both on the shipped arms, where 1e-3 would split one branch
    near a singularity into several.

    The default ``attempts`` finds every branch of most reachable poses of a six-joint
    arm (up to 8); a pose near the workspace's limits has fewer. ``qpik bench ik
    --branches N`` counts the branches found on N random UR5e poses against a search
    with ten times the attempts.

    Returns:
        The branches; when none succeeds, a list of one: the closest failure
        (``success=False``), as :func:`solve_ik` would return it.
    """
    check_model(model, "solve_ik_all")
    _check_options(options)
    attempts = count(attempts, "attempts", 1)
    distinct = check_scalar(distinct, "distinct", strict=True)
    _, reference = start_and_reference(model, None, posture, None)
    wrap = Wrap(model)
    check_frame_name(frame_name, "solve_ik_all")
    held = held_qpos(model, frame_name, frame_type)  # at the posture in every start
    rng = np.random.default_rng(count(seed, "seed", 0))
    found: list[IKResult] = []
    closest: IKResult | None = None
    for i in range(attempts):
        start = reference if i == 0 else random_configuration(model, rng)
        start[held] = reference[held]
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


def _check_options(options: dict[str, Any]) -> None:
    """Refuse an option :func:`solve_ik` does not take, or one that each attempt sets
    itself (the start, the restarts), naming what to use instead."""
    for name in options:
        if name in _OWN:
            raise InvalidValueError(
                f"solve_ik_all sets {name!r} for each attempt; use {_OWN[name]!r} instead"
            )
    params = inspect.signature(solve_ik).parameters
    passed_on = {n for n, p in params.items() if p.kind is p.KEYWORD_ONLY}
    valid = sorted(passed_on - set(_OWN) - {"posture", "seed"})  # those two are ours
    for name in options:
        if name not in valid:
            raise UnknownNameError("solve_ik_all option", name, valid)

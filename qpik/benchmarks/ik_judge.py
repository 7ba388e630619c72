"""How the IK benches judge an answer and keep a solver's record (``qpik bench ik`` and
the batch IK of ``qpik bench scale``).

Success, for every solver alike, is judged here and not taken from the solver
(:class:`Judge`): the returned ``q`` is inside the joint ranges (exactly) and MuJoCo's
FK of it puts the site within :data:`POSITION_TOL` m and :data:`ORIENTATION_TOL` rad of
the target (``‖p_d − p‖``, ``‖log(R_d Rᵀ)‖``). :class:`Runs` keeps one solver's solves
on one scene: the times, the iteration counts, the judgement and the solver's own claim,
so that an answer claimed a success but refuted by MuJoCo is counted.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from . import ik_peers as peers
from .targets import site_id

POSITION_TOL = 1e-4
"""m: the tolerance every solver is judged by (``qpik.solve_ik``'s default)."""
ORIENTATION_TOL = 1e-3
"""rad: the same for the orientation."""


@dataclass
class Runs:
    """One solver's N solves on one scene."""

    times_s: list[float] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)
    ok: list[bool] = field(default_factory=list)
    claimed: list[bool] = field(default_factory=list)
    errors: list[tuple[float, float]] = field(default_factory=list)
    """(position m, orientation rad) of each answer; NaN when none came back."""

    def add(self, t: float, answer: peers.Answer, ok: bool, errors: tuple[float, float]) -> None:
        self.times_s.append(t)
        self.iterations.append(answer.iterations)
        self.ok.append(ok)
        self.claimed.append(answer.claimed)
        self.errors.append(errors)

    def success(self) -> float:
        return float(np.mean(self.ok))

    def ms(self) -> tuple[float, float]:
        """(median, p95) of the solve times, ms."""
        t = 1e3 * np.asarray(self.times_s)
        return float(np.median(t)), float(np.percentile(t, 95))

    def claimed_wrong(self) -> int:
        return sum(c and not o for c, o in zip(self.claimed, self.ok))


class Judge:
    """Success by MuJoCo's FK and the ranges (module docstring)."""

    def __init__(self, model: mujoco.MjModel, site: str) -> None:
        self.model, self.data, self.site = model, mujoco.MjData(model), site_id(model, site)
        limited = model.jnt_limited.astype(bool)
        self.adr = model.jnt_qposadr[limited]
        self.lo, self.hi = model.jnt_range[limited].T

    def __call__(self, q: np.ndarray | None, T: np.ndarray) -> tuple[bool, tuple[float, float]]:
        """(success, (position error m, orientation error rad))."""
        nan = (float("nan"), float("nan"))
        if q is None or np.shape(q) != (self.model.nq,) or not np.isfinite(q).all():
            return False, nan
        self.data.qpos[:] = q
        mujoco.mj_kinematics(self.model, self.data)
        ep, er = peers.pose_errors(self.data, self.site, T)
        inside = bool(np.all((self.lo <= q[self.adr]) & (q[self.adr] <= self.hi)))
        return inside and ep <= POSITION_TOL and er <= ORIENTATION_TOL, (ep, er)

"""One attempt of :func:`qpik.solve_ik`'s search, and what a search returns.

An attempt iterates from one start (:mod:`qpik.ik.iteration`'s step, the damping set
from the error each step) until both errors are within their tolerances, the weighted
error stalls (the :class:`~qpik.ik.IKTuning`'s stall rule) or the iterations run out;
a converged configuration is then checked for collisions when asked.
:mod:`qpik.ik.search` chooses the starts and the attempts' order (restarts,
candidates).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from .. import compiled
from ..limits.collision_pairs import collision_pairs, geom_name
from .compiled_attempt import CompiledAttempt
from .iteration import FastIteration
from .tuning import DEFAULT_TUNING, IKTuning

CONVERGED, NEEDS_REFERENCE = 0, 2
"""The compiled attempt's outcomes read here (:mod:`qpik.compiled.ik`; 1 is a failure)."""


def compiled_attempt(iteration: object) -> CompiledAttempt | None:
    """The compiled attempt of a :class:`~qpik.ik.iteration.FastIteration` on the
    compiled path (made once per iteration), else None: the Python loop."""
    if not (isinstance(iteration, FastIteration) and compiled.enabled()):
        return None
    made = iteration.compiled
    if made is None:
        made = iteration.compiled = CompiledAttempt(iteration)
    return made


@dataclass(frozen=True)
class IKResult:
    """What :func:`qpik.solve_ik` found.

    Attributes:
        success: Both errors within the tolerances (and, with collision checks, no
            penetrating contact).
        q: The configuration (``nq``), inside the joint ranges: the solution, or the
            closest one found.
        position_error: ``‖p_d − p(q)‖`` (m).
        orientation_error: ``‖log(R_d R(q)ᵀ)‖`` (rad); 0 for a position-only target.
        iterations: Iterations over all attempts.
        restarts: Attempts after the first.
        collisions: The penetrating geom pairs of ``q`` (``"a–b"``), when checked.
    """

    success: bool
    q: np.ndarray
    position_error: float
    orientation_error: float
    iterations: int
    restarts: int
    collisions: tuple[str, ...] = field(default=())


class Search:
    """One attempt's iteration, and how results compare."""

    def __init__(
        self, iteration, task, position_only, tolerances, collisions, tuning=DEFAULT_TUNING
    ):
        self.iteration, self.cfg = iteration, iteration.configuration
        self.tuning: IKTuning = tuning
        self.weights = task.weights
        self.unit_weights = all(w == 1.0 for w in self.weights.tolist())
        self.position_only = position_only
        self.tol_p, self.tol_r = tolerances
        self.pairs = collision_pairs(self.cfg.model) if collisions else None
        self.iterations = 0
        self._data = mujoco.MjData(self.cfg.model) if collisions else None
        self._compiled = compiled_attempt(iteration)

    def errors(self, weighted: np.ndarray) -> tuple[float, float, float]:
        """(position error m, orientation error rad, weighted error) from the weighted
        task error ``W e`` (with gain 1 and a resting target, the problem's ``b``)."""
        e = weighted.tolist()  # floats: a handful of entries
        if self.unit_weights:
            p2 = e[0] * e[0] + e[1] * e[1] + e[2] * e[2]
            r2 = 0.0 if self.position_only else e[3] * e[3] + e[4] * e[4] + e[5] * e[5]
            return math.sqrt(p2), math.sqrt(r2), math.sqrt(p2 + r2)
        u = (weighted / self.weights).tolist()
        ep = math.sqrt(sum(v * v for v in u[:3]))
        er = 0.0 if self.position_only else math.sqrt(sum(v * v for v in u[3:]))
        return ep, er, math.sqrt(sum(v * v for v in e))

    def attempt(self, q: np.ndarray, max_iterations: int, exact: bool = False) -> IKResult:
        """Iterate from ``q`` with clipped steps (``exact``: the box QP's); the damping
        of each step is set from the error at its iterate. A failed attempt reports its
        iterate of least weighted error (far from the target, undamped Gauss–Newton
        steps need not decrease it)."""
        tuning = self.tuning
        if self._compiled is not None:
            code, q_out, ep, er, steps = self._compiled.run(
                q, max_iterations, exact, (self.tol_p, self.tol_r), self.position_only,
                self.unit_weights, tuning,
            )  # fmt: skip
            if code != NEEDS_REFERENCE:
                self.iterations += steps
                return self._result(q_out, ep, er, converged=code == CONVERGED)
        window, keep = tuning.stall_window, 1.0 - tuning.stall_decrease
        iteration, history = self.iteration, []
        iteration.restart(q)
        best = (math.inf, q, 0.0, 0.0)  # the attempt's lowest weighted error: (ew, q, ep, er)
        for step in range(max_iterations + 1):
            ep, er, ew = self.errors(iteration.error())
            if ep <= self.tol_p and er <= self.tol_r:
                return self._result(self.cfg.q.copy(), ep, er, converged=True)
            if ew < best[0]:
                best = (ew, self.cfg.data.qpos.copy(), ep, er)
            history.append(ew)
            stalled = len(history) > window and ew > keep * history[-1 - window]
            if step == max_iterations or stalled:
                return self._result(best[1], best[2], best[3], converged=False)
            iteration.step(tuning.damping(ew), exact)
            self.iterations += 1
        raise AssertionError("unreachable")  # the loop returns on its last step

    def _result(self, q: np.ndarray, ep: float, er: float, converged: bool) -> IKResult:
        """The attempt's result: ``q`` and its errors (``iterations`` and ``restarts``
        are filled in by :func:`solve_ik`)."""
        hits = self._collisions(q) if (converged and self.pairs is not None) else ()
        return IKResult(converged and not hits, q, ep, er, 0, 0, hits)

    def _collisions(self, q: np.ndarray) -> tuple[str, ...]:
        """The penetrating pairs of ``q`` among the model's collision pairs."""
        model, data = self.cfg.model, self._data
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_collision(model, data)
        allowed = {frozenset(p) for p in self.pairs}
        hits = []
        for c in data.contact[: data.ncon]:
            pair = (int(c.geom1), int(c.geom2))
            if c.dist < 0.0 and frozenset(pair) in allowed:
                hits.append(f"{geom_name(model, pair[0])}–{geom_name(model, pair[1])}")
        return tuple(dict.fromkeys(hits))

    def key(self, r: IKResult) -> tuple[bool, bool, float]:
        """Sort key of failed attempts, best first: within the tolerances (colliding,
        then), collision-free, then the error relative to the tolerances."""
        ratio = max(r.position_error / self.tol_p, r.orientation_error / self.tol_r)
        return (ratio > 1.0, bool(r.collisions), ratio)

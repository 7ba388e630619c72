r"""The curvature term: the damping a tick adds for what its tasks leave unmet.

The tick's least squares is the Gauss–Newton model of the tasks' error over one tick:
it leaves out the tasks' second derivative, weighted by what the command does not
achieve. Where a task stays unmet — an unreachable target, a frame held back by a
limit — the left-out term is what stops the discrete step from overshooting along a
near-null direction (a stretched arm, a wrist on the floor or at the Cartesian speed
limit otherwise flips its command between the speed limits every tick: the step is
stable only for :math:`\lambda^2 \ge \tfrac12 \kappa \Delta t \|r\|`). So each tick's
damping is :math:`\sqrt{\lambda^2 + \mu}` with

.. math::

    \mu = \tfrac12\,\kappa\,\Delta t\,\|A \dot q - b\|

of the previous tick on the watched rows (``Solver(singular_tasks=...)``). It vanishes
with the residual — on a first tick, and where the tasks are met it adds only what
damping itself leaves unmet (about 1 % to λ = 1e-3 at the UR5e's home) — and
:meth:`qpik.Solver.reset` forgets it. κ is ``Solver(curvature=...)``; ``curvature=0``
gives the plain DLS and pseudoinverse answers.
"""

from __future__ import annotations

import math

import numpy as np

from .problem import Problem

CURVATURE = 1.0
"""The κ used when none is given, a bound on the second derivative of the watched tasks'
maps (m/rad² for a frame's position: the distance from a joint axis to the frame, which
is below 1 m on the shipped arms; rad/rad² = 1 for its orientation)."""


def curvature_term(P: Problem, qdot: np.ndarray, dt: float, curvature: float) -> float:
    """μ = ½ κ dt ‖r‖ for the next tick, from this tick's unmet residual
    ``r = A q̇ − b`` of the watched rows (κ = ``curvature``, dt in s)."""
    monitored = None if P.layout is None else P.layout.monitored
    A, b = (P.A, P.b) if monitored is None else (P.A[monitored], P.b[monitored])
    r = A @ qdot - b
    return 0.5 * curvature * dt * math.sqrt(float(r @ r))

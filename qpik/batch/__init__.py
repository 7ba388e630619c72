"""Many configurations of one model at once (issue "scale"): lockstep ticks.

>>> solver = qpik.batch.BatchSolver(model, [task], [qpik.ConfigurationLimit(model),
...                                  qpik.VelocityLimit(model)], damping=1e-2)
>>> sol = solver.solve(Q, dt=0.002)  # Q: N × nq; sol.qdot: N × nv

    kinematics.py  MuJoCo's pose and Jacobian of a frame, per member, stacked
    rows.py        the frame and posture tasks' rows over all members
    boxes.py       the limits' boxes over all members, intersected as Solver does
    solver.py      BatchSolver: DLS batched, clip / scale / QP per member
    ik.py          solve_ik_batch: batch IK for many targets in lockstep
"""

from .ik import BatchIKResult, solve_ik_batch
from .solver import BatchSolution, BatchSolver

__all__ = ["BatchIKResult", "BatchSolution", "BatchSolver", "solve_ik_batch"]

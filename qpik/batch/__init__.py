"""Many configurations of one model at once: lockstep ticks.

>>> solver = qpik.batch.BatchSolver(model, [task], [qpik.ConfigurationLimit(model),
...                                  qpik.VelocityLimit(model)], damping=1e-2)
>>> sol = solver.solve(Q, dt=0.002)  # Q: N × nq; sol.qdot: N × nv

    kinematics.py  MuJoCo's pose and Jacobian of a frame, per member, stacked
    rows.py        the frame and posture tasks' rows over all members
    boxes.py       the limits' boxes over all members, intersected as Solver does
    box_qp.py      the box QP of many members: a batched, KKT-certified active set
    members.py     the closed form by SVD and the scale mode over all members
    solution.py    BatchSolution: the answers and diagnostics, one row per member
    compiled_lockstep.py  the members' ticks in one compiled call
    solver.py      BatchSolver: DLS batched, clip / scale / QP per member

Batch IK for many targets (:func:`qpik.solve_ik_batch`) is the whole-configuration
search's (:mod:`qpik.ik.batch`), built on these; ``qpik.batch.solve_ik_batch`` and
``qpik.batch.BatchIKResult`` are deprecated aliases of ``qpik.solve_ik_batch`` and
``qpik.BatchIKResult``.
"""

from typing import Any

from .solver import BatchSolution, BatchSolver

__all__ = ["BatchSolution", "BatchSolver"]

_MOVED = {"solve_ik_batch", "BatchIKResult"}


def __getattr__(name: str) -> Any:
    """The aliases of the batched search (resolved on use: :mod:`qpik.ik` is the layer
    above this one)."""
    if name in _MOVED:
        import warnings

        from .. import ik

        warnings.warn(
            f"qpik.batch.{name} is deprecated: use qpik.{name}", DeprecationWarning, stacklevel=2
        )
        return getattr(ik, name)
    raise AttributeError(f"module 'qpik.batch' has no attribute {name!r}")

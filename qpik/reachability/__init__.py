"""Reachability maps: which tool poses around the base an arm can reach, on this
machine or a Ray cluster (``qpik reachability``).

    grid.py     the poses: voxel centres over the reachable box × tool orientations
    job.py      the job as chunks solved by qpik.solve_ik_batch, resumed, merged
    store.py    the chunk files (each with a digest, checked before use) and the lock
    engines.py  where chunks are solved: a local process pool, or Ray actors
    plots.py    slice plots of the map
    cli.py      the command
"""

from .engines import ENGINES, run
from .job import Job, JobPoses, merge, prepare

__all__ = ["ENGINES", "Job", "JobPoses", "merge", "prepare", "run"]

"""Whole-configuration IK, for planning: a configuration q with f(q) = x_d.

search.py     solve_ik: one target, restarts and candidates (the public entry)
arguments.py  the searches' argument checks: the frame, the target pose, the start
attempt.py    one attempt from one start, and the IKResult it returns
iteration.py  one damped Gauss–Newton step inside the ranges (plain and fast path)
joints.py     the joint ranges, scalar-joint models, the hinges that wrap
tuning.py     IKTuning: how the searches step, stall and restart (one object)
branches.py   solve_ik_all: every solution branch of a target
frames.py     solve_ik_frames: several frames' targets at once (feet and a hand)
batch.py      solve_ik_batch: many targets in lockstep, the same search vectorised
two_link.py   the planar two-link arm in closed form (both branches)
"""

from .batch import BatchIKResult, solve_ik_batch
from .branches import solve_ik_all
from .frames import solve_ik_frames
from .search import IKResult, solve_ik
from .tuning import DEFAULT_TUNING, IKTuning
from .two_link import two_link_ik

_FORMER = {
    "LM_WEIGHT": "lm_weight",
    "BASE_DAMPING": "base_damping",
    "STALL_WINDOW": "stall_window",
    "STALL_DECREASE": "stall_decrease",
    "RANGE_GAIN": "range_gain",
    "RESTART_SPREAD": "restart_spread",
    "CLIPPED_ATTEMPTS": "clipped_attempts",
}
"""The search's former module constants, now :class:`IKTuning`'s settings."""


def __getattr__(name: str) -> object:
    """The former constants, deprecated (each warns): the default tuning's values (set
    a :class:`IKTuning` as ``tuning=`` to change them)."""
    if name in _FORMER:
        import warnings

        warnings.warn(
            f"qpik.ik.{name} is qpik.IKTuning().{_FORMER[name]}; pass tuning= to change it",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(DEFAULT_TUNING, _FORMER[name])
    raise AttributeError(f"module 'qpik.ik' has no attribute {name!r}")


__all__ = [
    "DEFAULT_TUNING",
    "BatchIKResult",
    "IKResult",
    "IKTuning",
    "solve_ik",
    "solve_ik_all",
    "solve_ik_batch",
    "solve_ik_frames",
    "two_link_ik",
]

"""Limits: per-tick boxes on the joint velocity (``Limit``), rows ``G q̇ ≤ h`` (``RowLimit``),
and how boxes are combined (``handling``)."""

from .acceleration_limit import AccelerationLimit
from .base import Box, BoxKind, Limit
from .collision_avoidance_limit import CollisionAvoidanceLimit
from .collision_pairs import collision_pairs
from .configuration_limit import ConfigurationLimit
from .frame_velocity_limit import FrameVelocityLimit
from .mink_limit import MinkLimit
from .rows import RowLimit
from .velocity_limit import VelocityLimit

__all__ = [
    "AccelerationLimit",
    "Box",
    "BoxKind",
    "CollisionAvoidanceLimit",
    "ConfigurationLimit",
    "FrameVelocityLimit",
    "Limit",
    "MinkLimit",
    "RowLimit",
    "VelocityLimit",
    "collision_pairs",
]

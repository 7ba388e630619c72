"""Limits: per-tick boxes on the joint velocity, and how they are combined (``handling``)."""

from .acceleration_limit import AccelerationLimit
from .base import Box, BoxKind, Limit
from .configuration_limit import ConfigurationLimit
from .velocity_limit import VelocityLimit

__all__ = ["AccelerationLimit", "Box", "BoxKind", "ConfigurationLimit", "Limit", "VelocityLimit"]

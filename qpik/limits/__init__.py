"""Limits: per-tick boxes on the joint velocity."""

from .acceleration_limit import AccelerationLimit
from .base import Limit
from .configuration_limit import ConfigurationLimit
from .velocity_limit import VelocityLimit

__all__ = ["AccelerationLimit", "ConfigurationLimit", "Limit", "VelocityLimit"]

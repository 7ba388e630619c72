"""Alias of :mod:`qpik.ik.two_link` (the planar two-link arm in closed form), kept for
one release: import ``qpik.ik.two_link_ik`` instead."""

from .ik.two_link import BOUNDARY_TOLERANCE, two_link_ik

__all__ = ["BOUNDARY_TOLERANCE", "two_link_ik"]

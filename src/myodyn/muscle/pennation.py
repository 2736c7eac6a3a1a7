"""Pennation at constant fiber width (Zajac 1989; OpenSim MuscleFixedWidthPennationModel).

The fiber of length l_M keeps the width h = l_opt sin(alpha_0) of its optimal configuration;
its projection on the tendon line is x = l_M cos(alpha) = sqrt(l_M^2 - h^2). Lengths in m.
"""
from __future__ import annotations

from .. import _ops as op


def fiber_width(optimal_fiber_length, pennation_angle_at_optimal):
    """h = l_opt sin(alpha_0), m."""
    return optimal_fiber_length * op.sin(pennation_angle_at_optimal)


def projected_fiber_length(fiber_length, width):
    """x = l_M cos(alpha) = sqrt(l_M^2 - h^2), m."""
    return op.sqrt(fiber_length ** 2 - width ** 2)


def fiber_length_from_projection(projection, width):
    """l_M = sqrt(x^2 + h^2), m."""
    return op.sqrt(projection ** 2 + width ** 2)


def cos_pennation(fiber_length, width):
    """cos(alpha) = sqrt(1 - (h / l_M)^2)."""
    return op.sqrt(1.0 - (width / fiber_length) ** 2)

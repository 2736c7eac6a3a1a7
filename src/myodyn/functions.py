"""Scalar functions of one variable used by model descriptions (OpenSim's Function types):
moving path points, custom joints. Each evaluates on floats, arrays and CasADi symbols."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _ops as op
from .errors import ModelError


@dataclass(frozen=True)
class Constant:
    value: float

    def __call__(self, x):
        return self.value + 0.0 * x


@dataclass(frozen=True)
class Linear:
    """slope x + intercept (OpenSim LinearFunction, coefficients 'slope intercept')."""

    slope: float
    intercept: float = 0.0

    def __call__(self, x):
        return self.slope * x + self.intercept


@dataclass(frozen=True)
class PiecewiseLinearFunction:
    """Linear interpolation through (x, y); straight-line continuation of the end segments
    (OpenSim's PiecewiseLinearFunction extrapolates with the first and last slopes)."""

    x: tuple
    y: tuple

    def __post_init__(self):
        x, y = np.asarray(self.x, float), np.asarray(self.y, float)
        if x.size < 2 or x.size != y.size or np.any(np.diff(x) <= 0):
            raise ModelError(f"piecewise linear function: need >= 2 points with strictly increasing x, got x={self.x}")
        object.__setattr__(self, "x", tuple(x))
        object.__setattr__(self, "y", tuple(y))

    def __call__(self, v):
        x, y = self.x, self.y
        slopes = [(y[i + 1] - y[i]) / (x[i + 1] - x[i]) for i in range(len(x) - 1)]
        out = y[0] + slopes[0] * (v - x[0])
        for i in range(1, len(x) - 1):
            out = op.where(v >= x[i], y[i] + slopes[i] * (v - x[i]), out)
        return out

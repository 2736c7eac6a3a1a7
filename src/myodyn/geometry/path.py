"""Muscle paths: ordered points fixed on bodies (origin, via points, insertion).

``length`` is a pure function of the generalised coordinates q; the lengthening speed
v_MT = (dl_MT/dq) q' and the moment arms r(q) = -dl_MT/dq come from its exact derivative
(the system compiles it with CasADi's automatic differentiation).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import _ops as op
from ..errors import ModelError


@dataclass(frozen=True)
class PathPoint:
    """A point fixed in a body's frame. ``location``: (3,) m, in the frame of ``body``."""

    name: str
    body: str
    location: tuple

    def __post_init__(self):
        loc = tuple(float(v) for v in np.asarray(self.location, dtype=float).ravel())
        if len(loc) != 3:
            raise ModelError(f"path point {self.name}: location must have 3 components (m), got {self.location}")
        object.__setattr__(self, "location", loc)


@dataclass(frozen=True)
class Path:
    """A straight-line path through two or more points."""

    points: tuple

    def __post_init__(self):
        object.__setattr__(self, "points", tuple(self.points))
        if len(self.points) < 2:
            raise ModelError(f"path needs at least an origin and an insertion, got {len(self.points)} point(s)")

    def bodies(self) -> set[str]:
        return {p.body for p in self.points}

    def length(self, skeleton, q):
        """l_MT(q): sum of the distances between consecutive points in ground, m."""
        positions = [skeleton.point_in_ground(p.body, p.location, q) for p in self.points]
        total = 0.0
        for a, b in zip(positions[:-1], positions[1:]):
            total = total + op.sqrt(sum((bi - ai) ** 2 for ai, bi in zip(a, b)))
        return total

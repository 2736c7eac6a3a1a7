"""Muscle paths: ordered points on bodies (origin, via points, insertion).

Points are fixed in their body (:class:`PathPoint`), present only while a coordinate is in a
range (:class:`ConditionalPathPoint`, OpenSim's via points that switch on and off), or move
in their body as functions of a coordinate (:class:`MovingPathPoint`).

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


    def position(self, skeleton, q):
        return skeleton.point_in_ground(self.body, self.location, q)

    def active(self, skeleton, q):
        return None


@dataclass(frozen=True)
class ConditionalPathPoint(PathPoint):
    """A fixed point that is part of the path only while ``coordinate`` is in ``range`` (rad)."""

    coordinate: str = ""
    range: tuple = (0.0, 0.0)

    def active(self, skeleton, q):
        v = q[skeleton.coordinate_index(self.coordinate)]
        return (v >= self.range[0]) * (v <= self.range[1])


@dataclass(frozen=True)
class MovingPathPoint(PathPoint):
    """A point whose body-frame coordinates are functions of coordinates:
    ``functions`` (3,) of callables (or None: use ``location``), ``coordinates`` (3,) names."""

    functions: tuple = (None, None, None)
    coordinates: tuple = ("", "", "")
    clamp_to: tuple = (None, None, None)      # (min, max) per axis: evaluate at the coordinate limited to it

    def position(self, skeleton, q):
        loc = []
        for k, (f, c, rng) in enumerate(zip(self.functions, self.coordinates, self.clamp_to)):
            if f is None:
                loc.append(self.location[k])
                continue
            v = q[skeleton.coordinate_index(c)]
            if rng is not None:     # at the range ends the slope is the function's (as OpenSim's)
                v = op.where(v < rng[0], rng[0], op.where(v > rng[1], rng[1], v))
            loc.append(f(v))
        return skeleton.point_in_ground(self.body, loc, q)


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
        """l_MT(q): sum of the distances between consecutive active points in ground, m."""
        last = self.points[0].position(skeleton, q)
        total = 0.0
        for p in self.points[1:]:
            pos = p.position(skeleton, q)
            seg = op.sqrt(sum((b - a) ** 2 for a, b in zip(last, pos)))
            on = p.active(skeleton, q)
            if on is None:
                total, last = total + seg, pos
            else:   # a conditional point: when off, the path goes straight from the last active point
                total = total + op.where(on, seg, 0.0)
                last = tuple(op.where(on, b, a) for a, b in zip(last, pos))
        return total

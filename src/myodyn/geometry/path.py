"""Muscle paths: ordered points on bodies (origin, via points, insertion).

Points are fixed in their body (:class:`PathPoint`), present only while a coordinate is in a
range (:class:`ConditionalPathPoint`, OpenSim's via points that switch on and off), or move
in their body as functions of a coordinate (:class:`MovingPathPoint`).

A path may wrap over cylinders (:class:`~myodyn.geometry.wrap.WrapCylinder`) and ellipsoids
(:class:`~myodyn.geometry.wrap_ellipsoid.WrapEllipsoid`), OpenSim's PathWrap: see :class:`Path`
for how the wrapped segment is chosen, and :mod:`~myodyn.geometry.wrap_passes` for paths with
several PathWraps (OpenSim iterates them against each other).

``length`` is a pure function of the generalised coordinates q; the lengthening speed
v_MT = (dl_MT/dq) q' and the moment arms r(q) = -dl_MT/dq come from its exact derivative
(the system compiles it with CasADi's automatic differentiation).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import _ops as op
from .. import validate
from ..errors import ModelError
from .wrap import MANDATORY, WRAPPED, WrapCylinder
from .wrap_ellipsoid import WrapEllipsoid

_NO_CHANGE_YET = 1e300     # OpenSim's initial min_length_change (Infinity), finite for generated C


@dataclass(frozen=True)
class PathPoint:
    """A point fixed in a body's frame. ``location``: (3,) m, in the frame of ``body``."""

    name: str
    body: str
    location: tuple

    def __post_init__(self):
        object.__setattr__(self, "location", validate.finite_vector(self.location, f"path point {self.name}",
                                                                    "location", 3, "m"))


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
    """A path through two or more points, straight between them except where it wraps.

    ``points``: the path points in order. ``wraps``: (WrapCylinder or WrapEllipsoid, (first, last)) pairs, the
    range being path-point numbers counted from 1 as in OpenSim's PathWrap ``range``; a value
    below 1 means the first (last) point, so (-1, -1) is the whole path.

    Wrapping follows OpenSim 4.6's ``GeometryPath::applyWrapObjects``: every segment between
    consecutive active points of the range is tried; the first one whose straight line meets
    the cylinder (``mandatoryWrap``) wraps; otherwise, of the segments the quadrant rule wraps
    (``wrapped``), the one whose length grows least. With several PathWraps OpenSim iterates
    the wraps against each other over its current path (:mod:`myodyn.geometry.wrap_passes`).

    ``inactive_wraps``: the positions (from 0) in OpenSim's PathWrapSet of PathWraps over wrap
    objects that are not active: OpenSim skips them, but counts them for its several-wrap rules
    (two or more PathWraps: up to 8 passes, cylinders adjust their tangent points).
    """

    points: tuple
    wraps: tuple = ()
    inactive_wraps: tuple = ()

    def __post_init__(self):
        object.__setattr__(self, "points", tuple(self.points))
        if len(self.points) < 2:
            raise ModelError(f"path needs at least an origin and an insertion, got {len(self.points)} point(s)")
        n = len(self.points)
        wraps = []
        for item in self.wraps:
            try:
                cyl, rng = item
                first, last = (int(v) for v in rng)
                if any(float(v) != int(v) for v in rng):
                    raise ValueError
            except (TypeError, ValueError):
                raise ModelError(f"path wraps must be (WrapCylinder or WrapEllipsoid, (first, last)) with integer point numbers, "
                                 f"got {item!r}") from None
            if not isinstance(cyl, (WrapCylinder, WrapEllipsoid)):
                raise ModelError(f"path wrap {item!r}: only WrapCylinder and WrapEllipsoid objects are supported")
            lo, hi = (first if first >= 1 else 1), (last if last >= 1 else n)
            if not (1 <= lo <= n and 1 <= hi <= n and lo <= hi):
                raise ModelError(f"wrap over {cyl.name}: range ({first}, {last}) must be point numbers 1..{n} "
                                 f"(first <= last; -1 = the first/last point)")
            wraps.append((cyl, (first, last)))
        object.__setattr__(self, "wraps", tuple(wraps))
        inactive = tuple(int(i) for i in self.inactive_wraps)
        if len(set(inactive)) != len(inactive) or any(not 0 <= i < len(wraps) + len(inactive) for i in inactive):
            raise ModelError(f"path inactive_wraps {self.inactive_wraps!r}: distinct positions "
                             f"0..{len(wraps) + len(inactive) - 1} in the PathWrapSet expected")
        object.__setattr__(self, "inactive_wraps", inactive)

    @property
    def wrap_set_size(self):
        """The number of PathWraps in OpenSim's PathWrapSet (inactive wrap objects included)."""
        return len(self.wraps) + len(self.inactive_wraps)

    def wrap_layout(self):
        """The path's shape for :mod:`~myodyn.geometry.wrap_passes` (points, conditional points, wraps with
        0-based ranges, whether OpenSim's first two PathWraps are this path's first two wraps)."""
        from .wrap_passes import _Layout
        conditional = [isinstance(p, ConditionalPathPoint) for p in self.points]
        return _Layout(len(self.points), conditional, [(c, self._range(r)) for c, r in self.wraps],
                       0 not in self.inactive_wraps and 1 not in self.inactive_wraps, [p.body for p in self.points])

    def _range(self, rng):
        """A wrap range as 0-based point indices (first, last)."""
        first, last = rng
        return (first - 1 if first >= 1 else 0), (last - 1 if last >= 1 else len(self.points) - 1)

    def bodies(self) -> set[str]:
        return {p.body for p in self.points} | {c.body for c, _ in self.wraps}

    def _segments(self, skeleton, q):
        """The straight path: (total length, segments, point activities); a segment is (index j of
        its end point, start (3,), end (3,), end active (None: always), index of its start, length)."""
        positions = [p.position(skeleton, q) for p in self.points]
        actives = [p.active(skeleton, q) for p in self.points]
        last, last_index = positions[0], 0
        total = 0.0
        segments = []
        for j in range(1, len(self.points)):
            pos, on = positions[j], actives[j]
            seg = op.sqrt(sum((b - a) ** 2 for a, b in zip(last, pos)))
            segments.append((j, last, pos, on, last_index, seg))
            if on is None:
                total, last, last_index = total + seg, pos, j
            else:   # a conditional point: when off, the path goes straight from the last active point
                total = total + op.where(on, seg, 0.0)
                last = tuple(op.where(on, b, a) for a, b in zip(last, pos))
                last_index = op.where(on, j, last_index)
        return total, segments, actives

    def length(self, skeleton, q, tangent_q=None, hold=None):
        """l_MT(q), m: the distances between consecutive active points in ground, with the
        wrapped segments (see the class docstring) replaced by their wrapped lengths.

        ``tangent_q``: when given, the wraps (which segment, the tangent points r1, r2 and the
        surface path between them) are computed at ``tangent_q`` and r1, r2 held fixed in the
        wrap object's body; the value at q = tangent_q is the same, and its derivative in q is
        OpenSim's moment arm (``GeometryPath::computeMomentArm``: unit tension along the
        current path) and lengthening speed. ``hold``: with ``tangent_q``, a function applied to each
        wrap's result (a CylinderWrap or EllipsoidWrap; on a path with several wraps, the tuple of
        OpenSim's passes' final state) before use (see ``system._path_jacobian``)."""
        if self.wrap_set_size > 1:
            from .wrap_passes import several_wraps_length
            return several_wraps_length(self, skeleton, q, tangent_q, hold=hold)
        total, segments, actives = self._segments(skeleton, q)
        frozen = tangent_q is not None
        segments_t = self._segments(skeleton, tangent_q)[1] if frozen else segments
        applied = None         # OpenSim stops wrapping at a wrap whose range has no active point
        for cyl, rng in self.wraps:
            lo, hi = self._range(rng)
            frame_t = cyl.frame(skeleton, tangent_q if frozen else q)
            frame = cyl.frame(skeleton, q) if frozen else frame_t
            change, found, best = 0.0, 0.0, None
            for (j, a_t, b_t, on, start, straight_t), (_, a, b, _, _, straight) in zip(segments_t, segments):
                if not lo < j <= hi:
                    continue
                w = cyl.wrap(skeleton, tangent_q if frozen else q, a_t, b_t, frame_t)
                if frozen and hold is not None:
                    w = hold(w)
                present = 1.0 if on is None else on
                if not isinstance(start, (int, float)) or start < lo:
                    present = present * (start >= lo)
                delta_t = w.wrapped - straight_t             # OpenSim's calcPathLengthChange
                if frozen:
                    r1, r2 = cyl.to_ground(frame, w.r1), cyl.to_ground(frame, w.r2)
                    delta = _distance(a, r1) + w.arc + _distance(r2, b) - straight
                else:
                    delta = delta_t
                mandatory = present * (w.status == MANDATORY)
                better = present * (w.status == WRAPPED) * (delta_t < best) if best is not None else \
                    present * (w.status == WRAPPED)
                take = (1 - found) * op.fmax(mandatory * 1.0, better * 1.0)
                change = op.where(take > 0.5, delta, change)
                best = op.where((1 - found) * better > 0.5, delta_t, best if best is not None else _NO_CHANGE_YET)
                found = op.fmax(found, mandatory * 1.0)
            any_active = 0.0
            for k in range(lo, hi + 1):
                any_active = op.fmax(any_active, 1.0 if actives[k] is None else actives[k] * 1.0)
            applied = any_active if applied is None else applied * any_active
            total = total + op.where(applied > 0.5, change, 0.0)
        return total


def _distance(a, b):
    return op.sqrt(sum((y - x) ** 2 for x, y in zip(a, b)))

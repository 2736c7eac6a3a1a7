"""Wrapping of muscle paths over cylinders, as OpenSim 4.6's ``WrapCylinder`` (Peter Loan's SIMM algorithm).

A path segment P1 -> P2 that meets the cylinder is replaced by the straight tangent segment
P1 -> r1, a helix on the surface r1 -> r2 and the straight tangent segment r2 -> P2:

    l = |P1 - r1| + sqrt((R theta)^2 + (z_r2 - z_r1)^2) + |r2 - P2|,

in the cylinder's frame (axis z, centred on the origin, radius R, length L), theta the angle
from r1 to r2 about the axis. When P1 and P2 lie in one plane normal to the axis, r1 and r2 are
the exact tangent points and the path is the geodesic: l = sqrt(d1^2 - R^2) + R theta
+ sqrt(d2^2 - R^2), d_i the distance of P_i from the axis. When they do not, OpenSim slides the
tangent points along the axis onto the plane through P1, P2 and an "apex" point on the surface
(WrapCylinder::wrapLine); for a path with one wrap object and no visualizer it stops there (no
tangency iterations), and so does :func:`wrap_cylinder`: the helix is OpenSim's, not the
geodesic.

OpenSim's rules, reproduced step by step (``WrapCylinder.cpp`` and ``WrapObject.cpp``, 4.6):

* ``insideRadius``: P1 or P2 closer than R to the (infinite) axis: no wrap, straight line.
* the muscle line "intersects" the cylinder when the closest point of the infinite line P1 P2
  to the axis lies strictly between P1 and P2 and closer than R to it (the axis is infinite
  here too). Quadrant ``all``: wrap (``mandatoryWrap``) iff it intersects; of the four tangent
  point pairs the one with the largest cosine between the radial vectors (the shorter way) is
  used.
* quadrant ``x``, ``-x``, ``y``, ``-y`` (``z``, ``-z``): only that half of the cylinder is active
  (sign(v) = +1 for v >= 0, -1 otherwise). If P1 or P2 is on the active side: intersecting ->
  ``mandatoryWrap``; else P1, P2 on different sides and the line's closest point to the axis on
  the inactive side -> ``wrapped``; else no wrap. If both points are on the inactive side the
  path always wraps (``wrapped``), around the active side. The tangent points are picked by
  which of them lie on the active side (see the table in :func:`wrap_cylinder`), and the wrap
  goes the long way round (2 pi - theta) when (r1 - p11 + r2 - p22) . (r1 - P1 + r2 - P2) < 0.
* no wrap when both tangent points lie beyond the cylinder's ends (|z| > L/2).

Everything is evaluated branch-free (``op.where``), so the same code runs on floats and CasADi
symbols and the moment arms are the exact derivative of this length. OpenSim computes moment
arms from the forces along the wrapped path (``GeometryPath::produceForces``); the two agree
where the tangent points are exact (planar wrapping) and differ where OpenSim's axial sliding is
not tangent.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .. import _ops as op
from ..errors import ModelError
from ..rotation import body_fixed_xyz, rotation_matrix  # noqa: F401  (re-exported)

# OpenSim's quadrant names (WrapObject::extendFinalizeFromProperties) -> (axis index, sign);
# sign 0 means unconstrained
QUADRANTS = {"all": (None, 0), "x": (0, 1), "-x": (0, -1), "y": (1, 1), "-y": (1, -1), "z": (2, 1), "-z": (2, -1)}
_QUADRANT_SPELLINGS = {
    **{s: "x" for s in ("x", "+x", "X", "+X")}, **{s: "-x" for s in ("-x", "-X")},
    **{s: "y" for s in ("y", "+y", "Y", "+Y")}, **{s: "-y" for s in ("-y", "-Y")},
    **{s: "z" for s in ("z", "+z", "Z", "+Z")}, **{s: "-z" for s in ("-z", "-Z")},
    **{s: "all" for s in ("all", "ALL", "All", "Unassigned")}}

# constants of OpenSim's wrapping code
_EPS = float(np.finfo(float).eps)      # SimTK::Eps: WrapMath::NormalizeOrZero
_ROUNDOFF = 2e-13                      # SimmMacros ROUNDOFF_ERROR: WrapMath::IntersectLines (parallel lines)
_LINE_EPSILON = 1e-5                   # WrapMath::IntersectLineSegPlane
NO_WRAP, WRAPPED, MANDATORY = 0, 1, 2  # OpenSim's WrapAction codes (noWrap/insideRadius, wrapped, mandatoryWrap)


class WrapFrame:
    """The frame of a wrap object fixed in ``body`` at ``translation`` (3,) m with body-fixed x-y-z
    angles ``rotation`` (3,) rad (OpenSim's ``xyz_body_rotation``): shared by every wrap object."""

    @property
    def matrix(self):
        """Rotation (3, 3) from the wrap object's frame to the body frame (columns: its axes)."""
        return rotation_matrix(self.rotation)

    def frame(self, skeleton, q):
        """The wrap object's frame in ground: (origin (3,), axes ((3,), (3,), (3,))), m."""
        origin = skeleton.point_in_ground(self.body, self.translation, q)
        m = self.matrix
        axes = []
        for k in range(3):
            tip = skeleton.point_in_ground(self.body, tuple(self.translation[i] + m[i][k] for i in range(3)), q)
            axes.append(tuple(t - o for t, o in zip(tip, origin)))
        return tuple(origin), tuple(axes)

    def to_local(self, frame, point):
        """A ground point (3,) in the wrap object's frame (3,), given ``frame`` from :meth:`frame`."""
        origin, axes = frame
        d = [p - o for p, o in zip(point, origin)]
        return tuple(_dot(d, a) for a in axes)

    def to_ground(self, frame, point):
        """A point (3,) of the wrap object's frame in ground (3,), given ``frame`` from :meth:`frame`."""
        origin, axes = frame
        return tuple(origin[i] + point[0] * axes[0][i] + point[1] * axes[1][i] + point[2] * axes[2][i]
                     for i in range(3))


@dataclass(frozen=True)
class WrapCylinder(WrapFrame):
    """A cylinder fixed in ``body`` that muscle paths wrap over (OpenSim's ``WrapCylinder``).

    ``translation`` (3,) m: the cylinder's centre in the body frame; ``rotation`` (3,) rad:
    body-fixed x-y-z angles of its frame in the body frame (OpenSim's ``xyz_body_rotation``); the
    axis is the cylinder frame's z. ``radius`` > 0 m; ``length`` > 0 m (tangent points beyond
    both ends do not wrap); ``quadrant``: the active half, ``all`` (default), ``x``, ``-x``,
    ``y``, ``-y``, ``z``, ``-z`` of the cylinder frame (OpenSim's spellings ``+x``, ``X`` ...
    are accepted).
    """

    name: str
    body: str
    translation: tuple = (0.0, 0.0, 0.0)
    rotation: tuple = (0.0, 0.0, 0.0)
    radius: float = 1.0
    length: float = 1.0
    quadrant: str = "all"

    def __post_init__(self):
        for field in ("translation", "rotation"):
            raw = getattr(self, field)
            try:
                v = tuple(float(x) for x in np.asarray(raw, dtype=float).ravel())
            except (TypeError, ValueError):
                v = ()
            if len(v) != 3 or not all(math.isfinite(x) for x in v):
                raise ModelError(f"wrap cylinder {self.name}: {field} must be 3 finite numbers, got {raw}")
            object.__setattr__(self, field, v)
        for field in ("radius", "length"):
            v = getattr(self, field)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ModelError(f"wrap cylinder {self.name}: {field} must be > 0 m, got {v}")
            object.__setattr__(self, field, float(v))
        q = _QUADRANT_SPELLINGS.get(str(self.quadrant).strip())
        if q is None:
            raise ModelError(f"wrap cylinder {self.name}: quadrant must be one of all, x, -x, y, -y, z, -z "
                             f"(or +x, X ...), got {self.quadrant!r}")
        object.__setattr__(self, "quadrant", q)

    def wrap(self, skeleton, q, p1, p2, frame=None, single_wrap=True):
        """OpenSim's wrap of the segment p1 -> p2 (ground points (3,)): a :class:`CylinderWrap`.
        ``single_wrap`` False: on a path with several PathWraps (see :func:`wrap_cylinder`)."""
        frame = self.frame(skeleton, q) if frame is None else frame
        return wrap_cylinder(self.to_local(frame, p1), self.to_local(frame, p2), self.radius, self.length,
                             self.quadrant, single_wrap=single_wrap)

    def inside(self, p):
        """OpenSim's insideRadius test for a point p (3,) in the cylinder frame: closer than R to the axis."""
        return p[0] * p[0] + p[1] * p[1] < self.radius * self.radius

    def is_axis_along_ground_z(self):
        """True when the axis stays parallel to ground z on a planar skeleton (bodies rotate about z)."""
        return abs(abs(self.matrix[2][2]) - 1.0) < 1e-12


class CylinderWrap(NamedTuple):
    """The wrap of one segment (the fields are floats or CasADi expressions).

    ``length``: the segment's length, m (the wrapped length when ``status`` is WRAPPED or
    MANDATORY, else the straight length); ``straight``: |P2 - P1|, m; ``wrapped``: the length
    had it wrapped, m; ``status``: NO_WRAP 0, WRAPPED 1, MANDATORY 2 (OpenSim's codes);
    ``r1``, ``r2``: the tangent points (3,) in the cylinder frame; ``theta``: the angle about the
    axis from r1 to r2, rad (2 pi - theta for a long wrap); ``arc``: the length of the helix
    from r1 to r2, m."""

    length: object
    straight: object
    wrapped: object
    status: object
    r1: tuple
    r2: tuple
    theta: object
    arc: object


# -- small vector helpers (tuples of floats or CasADi scalars) ------------------------------------
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def _scale(s, a):
    return (s * a[0], s * a[1], s * a[2])


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _norm(a):
    return op.sqrt(_dot(a, a))


def _unit(a):
    """WrapMath::NormalizeOrZero: a / |a|, or 0 when |a| < SimTK::Eps; and |a|."""
    mag = _norm(a)
    ok = mag >= _EPS
    inv = op.where(ok, 1.0 / op.where(ok, mag, 1.0), 0.0)
    return _scale(inv, a), mag


def _where(c, a, b):
    if isinstance(c, bool):           # a condition known when the model is built
        return a if c else b
    return op.where(c, a, b)


def _pick(c, a, b):
    return tuple(_where(c, x, y) for x, y in zip(a, b))


def _and(*cs):
    out = cs[0]
    for c in cs[1:]:
        out = out * c
    return out


def _or(a, b):
    return op.fmax(a * 1.0, b * 1.0) > 0.5


def _not(a):
    return (a * 1.0) < 0.5


def _det3(r0, r1, r2):
    return _dot(r0, _cross(r1, r2))


def wrap_cylinder(p1, p2, radius, length, quadrant="all", single_wrap=True):
    """OpenSim 4.6's ``WrapCylinder::wrapLine`` (one wrap object, no visualizer) for P1 -> P2.

    ``single_wrap`` False: the segment of a path with several PathWraps, where OpenSim then slides
    the tangent points along the axis until the helix is tangent to the straight segments
    (:func:`adjust_tangent_points`, ``WrapCylinder::_make_spiral_path``).

    ``p1``, ``p2``: (3,) in the cylinder frame (axis z through the origin), m; ``radius``,
    ``length`` m; ``quadrant`` as :class:`WrapCylinder`. Returns a :class:`CylinderWrap`.

    Tangent points: from P_i (distance d_i from the axis, unit radial direction u_i) the two
    candidates are r_ia/b = p_ii + (R^2/d_i) u_i +- (R sqrt(d_i^2 - R^2)/d_i) (z x u_i), p_ii the
    foot of P_i on the axis. Quadrant ``all``: the pair (r1, r2) with the largest cosine between
    r1 - p11 and r2 - p22 (ties: OpenSim's order aa, ab, ba, bb with strict comparisons).
    Constrained (A = "on the active side"):

    ==================================  =========== =======================================
    r1a, r1b on the active side          r2a active  pair (r1, r2)
    ==================================  =========== =======================================
    both                                 yes / no    (r1b, r2a) / (r1a, r2b)
    only r1a                             any         (r1a, r2b)
    only r1b                             any         (r1b, r2a)
    neither                              yes         (r1b, r2a); else r2b active: (r1a, r2b);
                                                     else by the angles a(r1a, r2b) > a(r1b, r2a)
    ==================================  =========== =======================================
    """
    if single_wrap is False and op.is_symbolic(*p1, *p2):       # one call node (its restarts are Functions)
        out = _several_function(float(radius), float(length), _QUADRANT_SPELLINGS.get(quadrant, quadrant))(
            op.vcat(tuple(p1) + tuple(p2)))
        o = [out[i] for i in range(13)]
        return CylinderWrap(o[0], o[1], o[2], o[3], tuple(o[4:7]), tuple(o[7:10]), o[10], o[11])
    axis, sign = QUADRANTS[_QUADRANT_SPELLINGS[quadrant]] if quadrant in _QUADRANT_SPELLINGS else QUADRANTS[quadrant]
    R = float(radius)
    R2 = R * R
    half = 0.5 * float(length)
    P1, P2 = tuple(p1), tuple(p2)
    dn = (0.0, 0.0, 1.0)

    # -- abort when a point is inside the (infinite) cylinder ------------------------------------
    rho1_sq = P1[0] * P1[0] + P1[1] * P1[1]
    rho2_sq = P2[0] * P2[0] + P2[1] * P2[1]
    inside = _or(rho1_sq < R2, rho2_sq < R2)

    # -- closest points of the muscle line and the axis (WrapMath::IntersectLines) ---------------
    d12 = _sub(P2, P1)
    vec1, mag1 = _unit(d12)
    cross = _cross(vec1, dn)
    denom = _dot(cross, cross)
    parallel = denom <= _ROUNDOFF
    den = op.where(parallel, 1.0, denom)
    w = _sub((0.0, 0.0, -half), P1)
    t_axis = _det3(w, vec1, cross) / den
    s_line = op.where(parallel, 0.0, _det3(w, dn, cross) / den)
    near00 = (0.0, 0.0, -half + t_axis)
    near12 = _add(P1, _scale(s_line, vec1))
    t12 = s_line / op.where(mag1 > 0, mag1, 1.0)
    gap = _sub(near12, near00)
    hits = _and(_not(parallel), _dot(gap, gap) < R2, t12 > 0.0, t12 < 1.0)

    # -- the four tangent point candidates ----------------------------------------------------
    def candidates(P, rho_sq):
        rho = op.sqrt(op.fmax(rho_sq, R2))             # outside the cylinder where it matters
        u = (P[0] / rho, P[1] / rho, 0.0)
        k = R2 / rho
        h = op.sqrt(op.fmax(R2 - k * k, 0.0))
        pp = (k * u[0], k * u[1], P[2])
        side = (-u[1], u[0], 0.0)                      # dn x u
        return rho, _add(pp, _scale(h, side)), _sub(pp, _scale(h, side))

    rho1, r1a, r1b = candidates(P1, rho1_sq)
    rho2, r2a, r2b = candidates(P2, rho2_sq)
    p11, p22 = (0.0, 0.0, P1[2]), (0.0, 0.0, P2[2])
    m1a, m1b, m2a, m2b = (_sub(r1a, p11), _sub(r1b, p11), _sub(r2a, p22), _sub(r2b, p22))

    if sign == 0:
        status = op.where(hits, MANDATORY, NO_WRAP)
        dot1, dot2, dot3, dot4 = _dot(m1a, m2a), _dot(m1a, m2b), _dot(m1b, m2a), _dot(m1b, m2b)
        c1 = _and(dot1 > dot2, dot1 > dot3, dot1 > dot4)
        c2 = _and(dot2 > dot3, dot2 > dot4)
        c3 = dot3 > dot4
        first_a = _or(c1, c2)
        second_a = _or(c1, _and(_not(c2), c3))
        r1, r2 = _pick(first_a, r1a, r1b), _pick(second_a, r2a, r2b)
        far_side, long_wrap = False, False
    else:
        def active(v):                                 # DSIGN(v) == sign, DSIGN(v) = v >= 0 ? 1 : -1
            return v >= 0.0 if sign > 0 else v < 0.0

        on1, on2 = active(P1[axis]), active(P2[axis])
        differ = _or(_and(P1[axis] >= 0.0, P2[axis] < 0.0), _and(P1[axis] < 0.0, P2[axis] >= 0.0))
        status_seen = op.where(hits, MANDATORY,
                               op.where(_and(differ, _not(active(near12[axis]))), WRAPPED, NO_WRAP))
        status = op.where(_or(on1, on2), status_seen, WRAPPED)
        # alpha = angle(r1a - p11, r2b - p22) > beta = angle(r1b - p11, r2a - p22), all radii R
        alpha_gt_beta = _dot(m1a, m2b) < _dot(m1b, m2a)
        A1, B1, A2, B2 = active(r1a[axis]), active(r1b[axis]), active(r2a[axis]), active(r2b[axis])
        # True: (r1a, r2b); False: (r1b, r2a)
        neither = op.where(A2, 0.0, op.where(B2, 1.0, alpha_gt_beta))
        pair_ab = op.where(_and(A1, B1), _not(A2), op.where(A1, 1.0, op.where(B1, 0.0, neither)))
        none_active = _and(_not(A1), _not(B1), _not(A2), _not(B2))
        far_side = op.where(none_active, 1.0, op.where(pair_ab, alpha_gt_beta, _not(alpha_gt_beta)))
        r1, r2 = _pick(pair_ab, r1a, r1b), _pick(pair_ab, r2b, r2a)
        sum_musc = _add(_sub(r1, P1), _sub(r2, P2))
        sum_r = _add(_sub(r1, p11), _sub(r2, p22))
        long_wrap = _dot(sum_r, sum_musc) < 0.0

    # -- apex of the wrap and the plane through P1, P2, apex ---------------------------------------
    t = rho1 / (rho1 + rho2)
    mpt = _add(P1, _scale(t, d12))
    axispt = (0.0, 0.0, mpt[2])
    l1, _ = _unit(_sub(P1, axispt))
    l2, _ = _unit(_sub(P2, axispt))
    normal, _ = _unit(_cross(l1, l2))
    vert1, _ = _unit(_cross(dn, normal))
    apex1 = _add(axispt, _scale(R, vert1))
    apex2 = _sub(axispt, _scale(R, vert1))
    g1, g2 = _sub(mpt, apex1), _sub(mpt, apex2)
    closer1 = _dot(g1, g1) < _dot(g2, g2)
    apex = _pick(_where(far_side, _not(closer1), closer1), apex1, apex2)
    uu, _ = _unit(_sub(P1, apex))
    vv, _ = _unit(_sub(P2, apex))
    plane, _ = _unit(_cross(uu, vv))
    d_plane = -_dot(P1, plane)

    # -- slide r1 and r2 along the axis onto that plane (OpenSim's acceptance test) --------------
    # GetClosestPointOnLineToPoint(r_p, p11, p22, ...): the "line" direction is p22 itself
    # (0 when |p22| < Eps), so the foot is (0, 0, z of r_p) or p11
    along = op.fmax(P2[2], -P2[2]) >= _EPS

    def slide(r, accept):
        lo = _sub(r, _scale(10.0, dn))
        dotprod = 20.0 * plane[2]
        ok = op.fmax(dotprod, -dotprod) >= _LINE_EPSILON
        tt = (-d_plane - _dot(plane, lo)) / op.where(ok, dotprod, 1.0)
        ok = _and(ok, tt >= -_LINE_EPSILON, tt <= 1.0 + _LINE_EPSILON)
        rp = (r[0], r[1], lo[2] + 20.0 * tt)
        foot_z = op.where(along, rp[2], P1[2])
        return _pick(_and(ok, accept(foot_z)), rp, r)

    z1, z2 = P1[2], P2[2]
    r1 = slide(r1, lambda fz: (fz - z2) ** 2 < (z1 - z2) ** 2)
    r2 = slide(r2, lambda fz: (fz - z1) ** 2 < (z2 - z1) ** 2)

    beyond = _and(_or(r1[2] < -half, r1[2] > half), _or(r2[2] < -half, r2[2] > half))
    status = op.where(_or(inside, beyond), NO_WRAP, status)

    # -- the helix from r1 to r2 (WrapCylinder::_make_spiral_path) ------------------------------
    if not single_wrap:            # False, or None: inside _several_function
        r1, r2 = adjust_tangent_points(P1, P2, r1, r2, R, long_wrap)
    theta, axial, arc = _helix(r1, r2, R, long_wrap)
    wrapped = _norm(_sub(r1, P1)) + arc + _norm(_sub(P2, r2))
    straight = mag1
    return CylinderWrap(op.where(status > 0, wrapped, straight), straight, wrapped, status, r1, r2, theta, arc)


# -- the helix and, on paths with several wraps, its tangency (WrapCylinder::_make_spiral_path) ----
_SPIRAL_SEGMENT = 0.002                 # m: OpenSim samples the helix every 2 mm (numWrapSegments)
_TANGENCY = 0.1 * math.pi / 180.0       # TANGENCY_THRESHOLD, rad (0.1 deg; OpenSim's comment says 1 deg)
_MAX_ADJUSTMENTS = 100                  # MAX_ITERATIONS: restarts of the spiral
# in CasADi, blocks of adjustments skipped once the tangent points are frozen
_ADJUST_BLOCKS = (2, 2, 4, 8, 16, 32, 36)
assert sum(_ADJUST_BLOCKS) == _MAX_ADJUSTMENTS


def _helix(r1, r2, R, long_wrap):
    """theta (rad, 2 pi - theta for a long wrap), the axial distance (m) and the helix length (m) r1 -> r2."""
    theta = op.atan2(r1[0] * r2[1] - r1[1] * r2[0], r1[0] * r2[0] + r1[1] * r2[1])
    theta = _where(long_wrap, 2.0 * math.pi - theta, theta)
    axial = r2[2] - r1[2]
    return theta, axial, op.sqrt((R * theta) ** 2 + axial * axial)


def _acos(x):
    import casadi as ca
    return ca.acos(x) if op.is_symbolic(x) else np.arccos(x)


def _spiral_point(r1, angle, rise):
    """r1 rotated by ``angle`` (rad) about the axis and moved ``rise`` (m) along it."""
    c, s = op.cos(angle), op.sin(angle)
    return (c * r1[0] - s * r1[1], s * r1[0] + c * r1[1], r1[2] + rise)


def _adjust(pt, r, w):
    """WrapCylinder::_adjust_tangent_point: (moved, r'). When the angles of pt -> r and of r -> w to the
    axis differ by more than 0.1 deg, r moves along the axis 1.5 times the way to where the line pt -> w
    crosses the axial line through r (WrapMath::IntersectLines; parallel lines: r stays)."""
    pr, _ = _unit(_sub(r, pt))
    rw, _ = _unit(_sub(w, r))
    moved = op.fmax(_acos(pr[2]) - _acos(rw[2]), _acos(rw[2]) - _acos(pr[2])) > _TANGENCY
    # GetClosestPointOnLineToPoint(pt, r, dn) and (w, r, dn): the feet on the axial line through r
    v1, mag = _unit(_sub(pt, r))
    p1a = (r[0], r[1], r[2] + v1[2] * mag)
    v1, mag = _unit(_sub(w, r))
    w1a = (r[0], r[1], r[2] + v1[2] * mag)
    vec1, _ = _unit(_sub(w, pt))
    vec2, _ = _unit(_sub(w1a, p1a))
    cross = _cross(vec1, vec2)
    denom = _dot(cross, cross)
    crossing = denom > _ROUNDOFF
    t = _det3(_sub(p1a, pt), vec1, cross) / op.where(crossing, denom, 1.0)
    hit = _add(p1a, _scale(t, vec2))
    moved = _and(moved, crossing)
    return moved, _pick(moved, _add(r, _scale(1.5, _sub(hit, r))), r)


def _adjust_step(state, params):
    """One restart of OpenSim's spiral: state (done, restarts, r1 (3), r2 (3)), params (P1 (3), P2 (3), R, long)."""
    done, count = state[0], state[1]
    r1, r2 = tuple(state[2:5]), tuple(state[5:8])
    P1, P2, R, long_wrap = tuple(params[0:3]), tuple(params[3:6]), params[6], params[7]
    theta, axial, arc = _helix(r1, r2, R, long_wrap > 0.5)
    n = op.fmax(op.floor(arc / _SPIRAL_SEGMENT), 1.0)
    sense = op.where(long_wrap > 0.5, -1.0, 1.0)
    t = 1.0 / n
    moved1, r1n = _adjust(P1, r1, _spiral_point(r1, sense * t * theta, t * axial))
    t2 = 1.0 - t                                           # OpenSim's CalcSpiralWrapPoint(1 - t) sees the new r1
    moved2, r2n = _adjust(P2, r2, _spiral_point(r1n, sense * t2 * theta, t2 * axial))
    go = _and(_not(done), n >= 2.0, count < _MAX_ADJUSTMENTS, _or(moved1, moved2))
    r1 = _pick(go, r1n, r1)
    r2 = _pick(go, r2n, r2)
    return (_or(done, _not(go)), count + op.where(go, 1.0, 0.0)) + r1 + r2


def adjust_tangent_points(p1, p2, r1, r2, radius, long_wrap=False):
    """The tangent points r1, r2 (3,) of P1 -> P2 (cylinder frame, m) after OpenSim's tangency restarts on a
    path with several wraps (``WrapCylinder::_make_spiral_path`` with ``singleWrap`` false).

    With the helix r1 -> r2 sampled in N = max(floor(l / 2 mm), 1) segments (l its length), when N >= 2
    the straight segment P1 -> r1 is compared with the helix's first chord r1 -> w1 (w1 at 1/N of the way)
    and P2 -> r2 with the chord r2 -> w_{N-1} (at 1 - 1/N, computed from the new r1): a point whose two
    angles to the axis differ by more than 0.1 deg moves along the axis (:func:`_adjust`), and the spiral
    restarts, at most 100 times. Fixed count: 100 restarts, frozen once OpenSim's loop has stopped."""
    from .wrap_ellipsoid import _loop              # (wrap_ellipsoid imports this module)
    state = (False, 0.0) + tuple(r1) + tuple(r2)
    params = tuple(p1) + tuple(p2) + (float(radius), _where(long_wrap, 1.0, 0.0))
    out = _loop(_adjust_step, state, params, _ADJUST_BLOCKS, "cylinder_tangency")
    return tuple(out[2:5]), tuple(out[5:8])


@functools.lru_cache(maxsize=None)
def _several_function(radius, length, quadrant):
    """:func:`wrap_cylinder` with ``single_wrap`` False as a never-inlined casadi.Function (P1, P2) (6,) ->
    (length, straight, wrapped, status, r1 (3), r2 (3), theta, arc, 0) (13,)."""
    import casadi as ca
    P = ca.SX.sym("P", 6)
    w = wrap_cylinder(tuple(P[i] for i in range(3)), tuple(P[i] for i in range(3, 6)), radius, length, quadrant,
                      single_wrap=None)
    out = ca.vertcat(w.length, w.straight, w.wrapped, w.status, *w.r1, *w.r2, w.theta, w.arc, 0.0)
    return ca.Function("cylinder_wrap_several", [P], [out], {"never_inline": True})

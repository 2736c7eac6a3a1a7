"""Path wrapping over cylinders (OpenSim 4.6's WrapCylinder): closed forms, OpenSim's rules, agreement.

(a) The pure function ``wrap_cylinder`` against closed forms: the geodesic in a plane normal to the
axis, OpenSim's helix for points at different heights, the quadrant rule, the aborts (a point
inside, the line missing, the tangent points beyond the ends), continuity at the wrap's onset and
float / CasADi agreement.

(b) Variants of elbow1dof_Thelen2003Muscle.osim with WrapCylinders (tests/reference/osim/wrap_*,
written by tests/reference/make_wrap_variants.py with OpenSim 4.6 in its own process; these tests
need no OpenSim): Muscle.getLength and computeMomentArm at -5..155 deg every 5 deg, and 1 s forward
simulations. Tolerances: lengths and moment arms 1e-9 m (the issue asked for 1e-9 and 1e-7 m; myodyn
reaches 1e-14), forward elbow angle 0.01 deg and tendon force 0.1% of max isometric force.
Disagreements with OpenSim are strict xfails with the numbers in the reason (KNOWN).
"""
import functools
import math
import re
from pathlib import Path

import casadi as ca
import numpy as np
import pandas as pd
import pytest

import myodyn

from conftest import opensim_available
from myodyn import ModelError
from myodyn.geometry import Path as MusclePath
from myodyn.geometry import PathPoint, WrapCylinder, wrap_cylinder
from myodyn.geometry.wrap import MANDATORY, NO_WRAP, WRAPPED, body_fixed_xyz, rotation_matrix

REF = Path(__file__).parent / "reference" / "osim"
R = 0.02
TOL_LENGTH = 1e-9            # m
TOL_ARM = 1e-9               # m
TOL_ANGLE_DEG = 0.01
TOL_FORCE = 0.001            # of max isometric force
RANGE = (0.0, 2.6179938779914944)


# -- closed forms ------------------------------------------------------------------------------------
def polar(p):
    return math.hypot(p[0], p[1]), math.atan2(p[1], p[0])


def planar_wrap(p1, p2, radius, way):
    """Length of the path P1 -> circle -> P2 in a plane normal to the axis, going ``way`` ('ccw' or
    'cw' seen from +z): sqrt(d1^2 - R^2) + sqrt(d2^2 - R^2) + R theta."""
    (d1, f1), (d2, f2) = polar(p1), polar(p2)
    b1, b2 = math.acos(radius / d1), math.acos(radius / d2)
    theta = ((f2 - b2) - (f1 + b1)) if way == "ccw" else ((f1 - b1) - (f2 + b2))
    theta %= 2 * math.pi
    return math.sqrt(d1 * d1 - radius * radius) + math.sqrt(d2 * d2 - radius * radius) + radius * theta


def _float(w):
    return float(w.length), int(w.status)


# -- (a) closed forms --------------------------------------------------------------------------------
@pytest.mark.parametrize("p1, p2", [
    ((-0.1, 0.005, 0.0), (0.1, 0.005, 0.0)),         # the line just above the axis: over the top
    ((-0.1, -0.004, 0.0), (0.07, 0.002, 0.0)),       # below: underneath
    ((-0.05, 0.03, 0.0), (0.04, -0.035, 0.0)),
    ((0.03, -0.2, 0.0), (-0.01, 0.09, 0.0)),
])
@pytest.mark.parametrize("z", [0.0, 0.3])
def test_geodesic_in_a_plane_normal_to_the_axis(p1, p2, z):
    """Quadrant all: tangent segments and the shorter arc, R theta (the geodesic), at any height."""
    a, b = (p1[0], p1[1], z), (p2[0], p2[1], z)
    length, status = _float(wrap_cylinder(a, b, R, 1.0, "all"))
    ccw, cw = planar_wrap(p1, p2, R, "ccw"), planar_wrap(p1, p2, R, "cw")
    assert status == MANDATORY
    assert length == pytest.approx(min(ccw, cw), abs=1e-15)
    assert abs(ccw - cw) > 1e-4          # the two ways differ: the choice is tested


def test_helix_for_points_at_different_heights_is_opensims():
    """P1 = (-a, c, -h), P2 = (a, c, h): OpenSim's apex is (0, -R, 0) (closest to the mid-point of the
    line), the plane through P1, P2 and the apex is h x = a z, and the tangent points of the plane
    problem slide onto it: z_r = (h/a) x_r. The helix from r1 to r2 has length sqrt((R theta)^2 + dz^2).
    It is close to, and never shorter than, the geodesic sqrt((a1 + R theta + a2)^2 + (2h)^2)."""
    a, c, h = 0.1, -0.005, 0.03
    p1, p2 = (-a, c, -h), (a, c, h)
    w = wrap_cylinder(p1, p2, R, 1.0, "all")
    (d1, f1), (d2, f2) = polar(p1), polar(p2)
    b1, b2 = math.acos(R / d1), math.acos(R / d2)
    t1, t2 = f1 + b1, f2 - b2                                 # underneath, counter-clockwise
    r1 = (R * math.cos(t1), R * math.sin(t1), h / a * R * math.cos(t1))
    r2 = (R * math.cos(t2), R * math.sin(t2), h / a * R * math.cos(t2))
    theta = (t2 - t1) % (2 * math.pi)
    helix = math.hypot(R * theta, r2[2] - r1[2])
    expected = math.dist(p1, r1) + helix + math.dist(r2, p2)
    assert int(w.status) == MANDATORY
    np.testing.assert_allclose([float(v) for v in w.r1], r1, atol=1e-15)
    np.testing.assert_allclose([float(v) for v in w.r2], r2, atol=1e-15)
    assert float(w.arc) == pytest.approx(helix, abs=1e-15)
    assert float(w.length) == pytest.approx(expected, abs=1e-15)
    a1, a2 = math.sqrt(d1 * d1 - R * R), math.sqrt(d2 * d2 - R * R)
    geodesic = math.hypot(a1 + R * theta + a2, 2 * h)
    assert geodesic < float(w.length) < geodesic + 1e-4


def test_on_several_wrap_paths_the_helix_is_made_tangent():
    """With several PathWraps OpenSim restarts the spiral until the straight segments P1 -> r1 and r2 -> P2 meet
    the helix's first and last 2 mm chords at angles to the axis within 0.1 deg (_adjust_tangent_point):
    the helical path of the test above then lies within 2.2e-9 m of the geodesic (1.3e-8 m without)."""
    from myodyn.geometry.wrap import _helix, _spiral_point, _unit
    a, c, h = 0.1, -0.005, 0.03
    p1, p2 = (-a, c, -h), (a, c, h)
    single = wrap_cylinder(p1, p2, R, 1.0, "all")
    several = wrap_cylinder(p1, p2, R, 1.0, "all", single_wrap=False)
    d1, d2 = math.hypot(p1[0], p1[1]), math.hypot(p2[0], p2[1])
    geodesic = math.hypot(math.sqrt(d1 * d1 - R * R) + R * float(several.theta) + math.sqrt(d2 * d2 - R * R), 2 * h)
    assert geodesic <= float(several.length) < float(single.length)
    assert float(several.length) - geodesic < 5e-9 and float(single.length) - geodesic > 1e-8
    r1, r2 = tuple(map(float, several.r1)), tuple(map(float, several.r2))
    theta, axial, arc = (float(v) for v in _helix(r1, r2, R, False))
    n = max(math.floor(arc / 0.002), 1)
    assert n >= 2
    for p, r, t in ((p1, r1, 1.0 / n), (p2, r2, 1.0 - 1.0 / n)):
        w = _spiral_point(r1, t * theta, t * axial)
        pr, rw = _unit(tuple(x - y for x, y in zip(r, p)))[0], _unit(tuple(x - y for x, y in zip(w, r)))[0]
        assert abs(math.acos(pr[2]) - math.acos(rw[2])) <= math.radians(0.1)
    assert float(several.r1[2]) != pytest.approx(float(single.r1[2]), abs=1e-6)     # the points did move


def test_tangent_points_beyond_both_ends_do_not_wrap():
    p1, p2 = (-0.1, -0.005, -0.03), (0.1, -0.005, 0.03)
    z_r = 0.3 * R * 0.1505          # |z| of the slid tangent points (test above): 0.0009 m
    wrapped = wrap_cylinder(p1, p2, R, 2 * z_r + 1e-4, "all")
    short = wrap_cylinder(p1, p2, R, 2 * z_r - 1e-4, "all")
    assert int(wrapped.status) == MANDATORY
    assert int(short.status) == NO_WRAP and float(short.length) == pytest.approx(math.dist(p1, p2), abs=1e-16)


@pytest.mark.parametrize("p1, p2, why", [
    ((-0.1, 0.03, 0.0), (0.1, 0.025, 0.0), "the line passes 2.5 cm from the axis"),
    ((-0.1, 0.005, 0.0), (0.01, 0.005, 0.0), "P2 lies inside the radius"),
    ((0.05, -0.1, 0.0), (0.05, 0.1, 0.0), "the line passes beside it (x = 5 cm)"),
    ((-0.1, 0.0, 0.0), (-0.05, 0.0, 0.0), "the closest point of the line is beyond P2"),
    ((0.05, 0.0, -0.1), (0.05, 0.0, 0.1), "the line is parallel to the axis"),
])
def test_straight_line_when_it_does_not_meet_the_cylinder(p1, p2, why):
    length, status = _float(wrap_cylinder(p1, p2, R, 1.0, "all"))
    assert status == NO_WRAP, why
    assert length == pytest.approx(math.dist(p1, p2), abs=1e-16), why


# OpenSim's quadrant rule (WrapCylinder::wrapLine), the line y = 0.005 through the cylinder:
#   y:  P1, P2 active (y >= 0), the line meets it: mandatory; only r1b (98.8 deg) active: over the top
#   -y: both points inactive: wrapped; only r1a (255.4 deg) active: underneath
#   x:  P2 active, meets it: mandatory; r1a, r1b inactive, r2a (81.2 deg) active: (r1b, r2a), the top
#   -x: P1 active, meets it: mandatory; r1a, r1b active, r2a not: (r1a, r2b), underneath
QUADRANT_THROUGH = {"all": (MANDATORY, "cw"), "y": (MANDATORY, "cw"), "-y": (WRAPPED, "ccw"),
                    "x": (MANDATORY, "cw"), "-x": (MANDATORY, "ccw")}


@pytest.mark.parametrize("quadrant", sorted(QUADRANT_THROUGH))
def test_quadrant_rule_when_the_line_meets_the_cylinder(quadrant):
    p1, p2 = (-0.1, 0.005, 0.0), (0.1, 0.005, 0.0)
    status, way = QUADRANT_THROUGH[quadrant]
    length, got = _float(wrap_cylinder(p1, p2, R, 1.0, quadrant))
    assert got == status
    assert length == pytest.approx(planar_wrap(p1, p2, R, way), abs=1e-15)


# the line from (-0.1, 0.045) to (0.1, 0.055) misses the cylinder; its closest point to the axis is at
# x = -2.5 mm, y = 5 cm:
#   y:  both points active, same side: no wrap          -y: both inactive: wrapped, underneath
#   x:  P2 active, sides differ, closest point inactive (x < 0): wrapped, the pair (r1b, r2a) and
#       (r1 - p11 + r2 - p22) . (r1 - P1 + r2 - P2) < 0: the long way round (2 pi - theta)
#   -x: P1 active, sides differ, closest point active: no wrap
def test_quadrant_rule_when_the_line_misses_the_cylinder():
    p1, p2 = (-0.1, 0.045, 0.0), (0.1, 0.055, 0.0)
    straight = math.dist(p1, p2)
    assert _float(wrap_cylinder(p1, p2, R, 1.0, "all")) == (pytest.approx(straight, abs=1e-16), NO_WRAP)
    assert _float(wrap_cylinder(p1, p2, R, 1.0, "y")) == (pytest.approx(straight, abs=1e-16), NO_WRAP)
    assert _float(wrap_cylinder(p1, p2, R, 1.0, "-x")) == (pytest.approx(straight, abs=1e-16), NO_WRAP)
    assert _float(wrap_cylinder(p1, p2, R, 1.0, "-y")) == (pytest.approx(planar_wrap(p1, p2, R, "ccw"), abs=1e-15),
                                                           WRAPPED)
    w = wrap_cylinder(p1, p2, R, 1.0, "x")
    (d1, f1), (d2, f2) = polar(p1), polar(p2)
    r1, r2 = f1 - math.acos(R / d1), f2 + math.acos(R / d2)       # r1b, r2a
    assert int(w.status) == WRAPPED
    assert float(w.theta) == pytest.approx(2 * math.pi - (r2 - r1), abs=1e-14)
    np.testing.assert_allclose([float(w.r1[0]), float(w.r1[1])], [R * math.cos(r1), R * math.sin(r1)], atol=1e-16)


def test_quadrant_spellings_are_opensims():
    for spelling, canonical in (("+x", "x"), ("X", "x"), ("-Y", "-y"), ("ALL", "all"), ("Unassigned", "all")):
        assert WrapCylinder("c", "ground", radius=R, quadrant=spelling).quadrant == canonical
    with pytest.raises(ModelError, match=r"wrap cylinder c: quadrant must be one of all, x, -x"):
        WrapCylinder("c", "ground", radius=R, quadrant="up")
    with pytest.raises(ModelError, match=r"wrap cylinder c: radius must be > 0 m, got -0.01"):
        WrapCylinder("c", "ground", radius=-0.01)
    with pytest.raises(ModelError, match=r"wrap cylinder c: translation must be 3 finite numbers"):
        WrapCylinder("c", "ground", translation=(0.0, 1.0), radius=R)


def _symbolic(quadrant, length=1.0):
    x = ca.SX.sym("x", 6)
    w = wrap_cylinder((x[0], x[1], x[2]), (x[3], x[4], x[5]), R, length, quadrant)
    return ca.Function("wrap", [x], [w.length, w.status, ca.jacobian(w.length, x)])


@pytest.mark.parametrize("quadrant", ["all", "x", "-x", "y", "-y"])
def test_float_and_casadi_agree(quadrant):
    f = _symbolic(quadrant, length=0.08)
    rng = np.random.default_rng(7)
    statuses = set()
    for _ in range(300):
        p = rng.uniform(-0.08, 0.08, 6) * (1, 1, 0.5, 1, 1, 0.5)
        w = wrap_cylinder(p[:3], p[3:], R, 0.08, quadrant)
        length, status, _ = f(p)
        statuses.add(int(w.status))
        assert int(status) == int(w.status)
        assert float(length) == pytest.approx(float(w.length), rel=1e-14)    # evaluation order only
    assert statuses == ({NO_WRAP, WRAPPED, MANDATORY} if quadrant != "all" else {NO_WRAP, MANDATORY})


@pytest.mark.parametrize("quadrant", ["all", "-y"])
def test_length_and_its_derivative_are_continuous_at_the_onset(quadrant):
    """The line P1(s) -> P2(s) = (-0.1, s) -> (0.08, s - 0.01) touches the cylinder at s = s*; its
    straight length does not depend on s. The wrapped length equals the straight one at s* and so
    does its derivative (0): both grow smoothly from there (the extra length ~ (s - s*)^2)."""
    s = ca.SX.sym("s")
    w = wrap_cylinder((-0.1, s, 0.0), (0.08, s - 0.01, 0.0), R, 1.0, quadrant)
    f = ca.Function("f", [s], [w.length, ca.jacobian(w.length, s), w.status])
    lo, hi = -0.05, -0.005                                   # wraps at hi (through), not at lo (below)
    assert int(f(lo)[2]) == NO_WRAP and int(f(hi)[2]) == MANDATORY
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if int(f(mid)[2]) == NO_WRAP else (lo, mid)
    (l0, d0, _), (l1, d1, _) = f(lo), f(hi)
    assert abs(float(l1) - float(l0)) < 1e-15
    assert abs(float(d1) - float(d0)) < 1e-12
    for eps in (1e-4, 1e-6):
        (la, da, _), (lb, db, _) = f(lo - eps), f(hi + eps)
        assert float(la) == pytest.approx(float(l0), abs=1e-15) and abs(float(da)) < 1e-15
        assert 0 < float(lb) - float(l1) < 20 * eps * eps and 0 < float(db) < 30 * eps


def test_rotation_matrix_round_trip():
    for angles in ((0.3, -0.2, 0.5), (1.3753, -0.2946, 2.43596), (0.0, 0.0, -1.0)):
        m = rotation_matrix(angles)
        assert np.allclose(body_fixed_xyz(m), angles, atol=1e-12)
        assert np.allclose(np.array(m) @ np.array(m).T, np.eye(3), atol=1e-15)
    # SimTK's body-fixed XYZ: R = Rx(a) Ry(b) Rz(c)
    a, b, c = 0.3, -0.2, 0.5
    rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    ry = np.array([[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]])
    rz = np.array([[math.cos(c), -math.sin(c), 0], [math.sin(c), math.cos(c), 0], [0, 0, 1]])
    assert np.allclose(rotation_matrix((a, b, c)), rx @ ry @ rz, atol=1e-15)


# -- paths -------------------------------------------------------------------------------------------
def _points(*xy):
    return tuple(PathPoint(f"p{i}", "ground", (x, y, 0.0)) for i, (x, y) in enumerate(xy))


def test_path_validates_its_wraps():
    cyl = WrapCylinder("cyl", "ground", radius=R)
    pts = _points((-0.1, 0.0), (0.0, 0.05), (0.1, 0.0))
    with pytest.raises(ModelError, match=r"range \(1, 4\) must be point numbers 1..3"):
        MusclePath(pts, ((cyl, (1, 4)),))
    with pytest.raises(ModelError, match=r"wraps must be \(WrapCylinder or WrapEllipsoid, \(first, last\)\)"):
        MusclePath(pts, ((cyl, (1.5, 2)),))
    with pytest.raises(ModelError, match=r"inactive_wraps \(0, 0\): distinct positions 0..2 in the PathWrapSet"):
        MusclePath(pts, ((cyl, (1, 2)),), inactive_wraps=(0, 0))
    with pytest.raises(ModelError, match=r"inactive_wraps \(2,\): distinct positions 0..1"):
        MusclePath(pts, ((cyl, (1, 2)),), inactive_wraps=(2,))
    shared = MusclePath(pts, ((cyl, (-1, -1)), (WrapCylinder("other", "ground", radius=R), (2, 3))))
    assert shared.bodies() == {"ground"} and shared.wrap_set_size == 2
    assert MusclePath(pts, ((cyl, (1, 2)),), inactive_wraps=(0,)).wrap_set_size == 2


class _Ground:
    """A skeleton with nothing but ground (the points do not move)."""

    def point_in_ground(self, body, location, q):
        return tuple(location)


def test_path_picks_the_segment_like_opensim():
    """Range -1 -1 over two segments: the first that meets the cylinder wraps; without one, of the
    segments the quadrant rule wraps, the one whose length grows least."""
    through = _points((-0.1, 0.005), (0.1, 0.005), (0.2, 0.3))               # segment 1 meets it
    cyl = WrapCylinder("cyl", "ground", radius=R)
    got = float(MusclePath(through, ((cyl, (-1, -1)),)).length(_Ground(), []))
    assert got == pytest.approx(planar_wrap((-0.1, 0.005), (0.1, 0.005), R, "cw") + math.dist((0.1, 0.005), (0.2, 0.3)),
                                abs=1e-15)
    # quadrant -y and all points above: both segments wrap underneath; the second grows less
    pts = _points((-0.1, 0.02), (0.0, 0.03), (0.1, 0.021))
    cyl = WrapCylinder("cyl", "ground", radius=0.01, quadrant="-y")
    d = [planar_wrap(a, b, 0.01, "ccw") - math.dist(a, b) for a, b in (((-0.1, 0.02), (0.0, 0.03)),
                                                                        ((0.0, 0.03), (0.1, 0.021)))]
    straight = math.dist((-0.1, 0.02), (0.0, 0.03)) + math.dist((0.0, 0.03), (0.1, 0.021))
    assert float(MusclePath(pts, ((cyl, (-1, -1)),)).length(_Ground(), [])) == pytest.approx(straight + min(d), abs=1e-15)
    assert float(MusclePath(pts, ((cyl, (1, 2)),)).length(_Ground(), [])) == pytest.approx(straight + d[0], abs=1e-15)


# -- (b) OpenSim's answers -----------------------------------------------------------------------------
VARIANTS = ["ground_all", "ground_neg_y", "ground_neg_x", "ground_x", "ground_y", "forearm", "helix", "tilted",
            "via_neg_y", "via_y", "via_range", "conditional", "moving", "two", "ellipsoid", "shared", "cyl_ellipsoid",
            "helix_two", "via_shared", "conditional_stop", "swap"]
SEVERAL = ["two", "shared", "cyl_ellipsoid", "helix_two", "via_shared", "swap"]      # paths with several PathWraps
MUSCLES = ["flexor", "extensor"]
FORWARD = ["ground_neg_x", "forearm"]
# the variants' wrapping muscles and how many path points OpenSim's current path has without wrapping
WRAPPING = {"ground_all": {"extensor": 2}, "ground_neg_y": {"extensor": 2}, "ground_neg_x": {"extensor": 2},
            "ground_x": {"extensor": 2}, "ground_y": {"extensor": 2, "flexor": 2},
            "forearm": {"extensor": 2, "flexor": 2}, "helix": {"extensor": 2}, "tilted": {"extensor": 2},
            "via_neg_y": {"extensor": 3}, "via_y": {"extensor": 3}, "via_range": {"extensor": 3},
            "conditional": {"extensor": 2}, "moving": {"extensor": 2}, "two": {"extensor": 3},
            "ellipsoid": {"extensor": 2}, "shared": {"extensor": 2}, "cyl_ellipsoid": {"extensor": 2},
            "helix_two": {"extensor": 2}, "via_shared": {"extensor": 3}, "conditional_stop": {"extensor": 2},
            "swap": {"extensor": 3}}
KNOWN = {}     # (variant, test) -> reason with numbers; none so far


def _mark(variant, kind):
    reason = KNOWN.get((variant, kind))
    return [pytest.mark.xfail(strict=True, reason=reason)] if reason else []


def _params(kind, variants=VARIANTS, muscles=MUSCLES):
    return [pytest.param(v, m, marks=_mark(v, kind), id=f"{v}-{m}") for v in variants for m in muscles]


@functools.lru_cache(maxsize=None)
def _load(variant):
    return myodyn.load(REF / f"wrap_{variant}.osim")


@functools.lru_cache(maxsize=None)
def _lengths(variant):
    return pd.read_csv(REF / f"wrap_{variant}.lengths.csv")


def _at(variant, muscle, angles):
    model = _load(variant)
    f = model.system.muscle_functions[muscle]
    p = model.parameter_values
    return (np.array([float(f.length([q], p)) for q in angles]),
            np.array([float(f.moment_arms([q], p)[0]) for q in angles]))


def test_references_exercise_the_wrapping():
    """Each wrapping muscle wraps over part of its sweep (or all of it, by the quadrant rule); the forward
    simulations cross the onset of wrapping."""
    for variant, muscles in WRAPPING.items():
        ref = _lengths(variant)
        for m, base in muscles.items():
            n = ref[f"/forceset/{m}|path_points"]
            assert (n > base).any(), (variant, m)
    for variant in ("ground_all", "ground_neg_y", "ground_neg_x", "forearm", "helix", "tilted", "via_neg_y",
                    "conditional", "moving"):
        n = _lengths(variant)[[f"/forceset/{m}|path_points" for m in WRAPPING[variant]]].to_numpy()
        assert len(np.unique(n)) > 1 or variant == "forearm", variant
    for variant in FORWARD:
        fw = pd.read_csv(REF / f"wrap_{variant}.forward.csv")
        assert len(fw) == 101 and np.degrees(np.ptp(fw["/jointset/elbow/elbow_flexion/value"])) > 40
    assert pd.read_csv(REF / "wrap_ground_neg_x.forward.csv")["/forceset/extensor|path_points"].nunique() == 2


def test_several_wrap_references_wrap_in_series():
    """In each several-wrap variant two wraps are on OpenSim's current path at once over part of the sweep
    (4 more points than without wrapping), where they iterate against each other."""
    for variant in SEVERAL:
        base = WRAPPING[variant]["extensor"]
        n = _lengths(variant)["/forceset/extensor|path_points"]
        assert (n == base + 4).any(), variant
        assert _load(variant).muscles[[m.name for m in _load(variant).muscles].index("extensor")].path.wrap_set_size > 1


def test_a_range_without_active_points_stops_the_wrapping():
    """conditional_stop: the second PathWrap's range is the ConditionalPathPoint alone; while it is off
    (elbow_flexion > 1.6 rad) OpenSim returns from applyWrapObjects before the third wrap (upper_cyl),
    which would wrap there: without the second PathWrap the path would be 0.13 to 0.44 mm longer."""
    import dataclasses
    ref = _lengths("conditional_stop")
    off = ref[(ref["elbow_flexion"] > 1.62) & (ref["elbow_flexion"] < 2.1)]
    assert (off["/forceset/extensor|path_points"] == 2).all() and len(off) == 6
    model = _load("conditional_stop")
    mus = [m for m in model.muscles if m.name == "extensor"][0]
    without = dataclasses.replace(mus.path, wraps=(mus.path.wraps[0], mus.path.wraps[2]))
    for q, l_ref in zip(off["elbow_flexion"], off["/forceset/extensor|length"]):
        assert float(mus.path.length(model.skeleton, [q])) == pytest.approx(l_ref, abs=1e-15)
        assert float(without.length(model.skeleton, [q])) > l_ref + 1e-4


def test_opensims_order_swap_is_reproduced():
    """swap: at 0 deg the first PathWrap does not wrap its last segment (noWrap) and the second's last segment
    has the insertion inside it (insideRadius), so OpenSim swaps the two for the later passes. Its length
    0.694609 m is the swapped order's; without the swap (the same wraps as PathWrapSet entries 1 and 2 behind
    an inactive entry 0: no swap) the path would be 0.634 m."""
    import dataclasses
    ref = _lengths("swap")
    row = ref[ref["elbow_flexion"] == 0.0].iloc[0]
    model = _load("swap")
    mus = [m for m in model.muscles if m.name == "extensor"][0]
    assert float(mus.path.length(model.skeleton, [0.0])) == pytest.approx(row["/forceset/extensor|length"], abs=1e-15)
    unswapped = dataclasses.replace(mus.path, inactive_wraps=(0,))
    assert float(unswapped.length(model.skeleton, [0.0])) == pytest.approx(0.63412654, abs=1e-6)


@pytest.mark.parametrize("variant, muscle", _params("lengths"))
def test_lengths_match_opensim(variant, muscle):
    ref = _lengths(variant)
    lengths, _ = _at(variant, muscle, ref["elbow_flexion"])
    err = np.abs(lengths - ref[f"/forceset/{muscle}|length"].to_numpy())
    assert err.max() <= TOL_LENGTH, f"{variant} {muscle}: length differs by up to {err.max():.3g} m"


@pytest.mark.parametrize("variant, muscle", _params("moment_arms"))
def test_moment_arms_match_opensim(variant, muscle):
    """Against computeMomentArm; outside the coordinate's range a MovingPathPoint stops moving and
    OpenSim's computeMomentArm keeps the function's slope, so there (moving variant) against OpenSim's
    central difference of its lengths, as in test_osim_import."""
    ref = _lengths(variant)
    _, arms = _at(variant, muscle, ref["elbow_flexion"])
    col = ref[f"/forceset/{muscle}|moment_arm_elbow_flexion"].to_numpy()
    tol = np.full(len(ref), TOL_ARM)
    if variant == "moving":
        outside = ((ref["elbow_flexion"] < RANGE[0]) | (ref["elbow_flexion"] > RANGE[1])).to_numpy()
        col = np.where(outside, ref[f"/forceset/{muscle}|fd_moment_arm_elbow_flexion"], col)
        tol[outside] = 1e-7                                  # the central difference's own accuracy
    err = np.abs(arms - col)
    assert (err <= tol).all(), f"{variant} {muscle}: moment arm differs by up to {err.max():.3g} m"


@pytest.mark.parametrize("variant", ["ground_x", "helix", "tilted"])
def test_where_opensims_moment_arm_is_not_minus_dl_dq_myodyn_reproduces_both(variant):
    """OpenSim's moment arm holds the tangent points fixed in the wrap object's body (unit tension along
    the current path). It is -dl/dq only where the wrapped length is stationary in the tangent points:
    not in a long wrap going clockwise (OpenSim's 2 pi - theta with theta signed, ground_x) nor where the
    tangent points were slid along the axis (helix, tilted). myodyn's lengths follow OpenSim's length
    and its moment arms OpenSim's computeMomentArm."""
    ref = _lengths(variant)
    ref = ref[(ref["elbow_flexion"] > 0.05) & (ref["elbow_flexion"] < 2.55)]
    m = "extensor"
    gap = np.abs(ref[f"/forceset/{m}|moment_arm_elbow_flexion"] - ref[f"/forceset/{m}|fd_moment_arm_elbow_flexion"])
    assert gap.max() > 1e-6                                   # OpenSim's two disagree here
    model = _load(variant)
    f, p, h = model.system.muscle_functions[m], model.parameter_values, 1e-6
    fd = np.array([-(float(f.length([q + h], p)) - float(f.length([q - h], p))) / (2 * h) for q in ref["elbow_flexion"]])
    assert np.abs(fd - ref[f"/forceset/{m}|fd_moment_arm_elbow_flexion"]).max() < 1e-8


@pytest.mark.parametrize("variant", ["ground_neg_x", "forearm", "ground_all", "two"])
def test_moment_arm_is_minus_dl_dq_where_the_wrap_is_a_geodesic(variant):
    model = _load(variant)
    for m in model.muscle_names:
        f, p, h = model.system.muscle_functions[m], model.parameter_values, 1e-6
        for q in np.radians(np.arange(2.5, 150, 5.0)):
            fd = -(float(f.length([q + h], p)) - float(f.length([q - h], p))) / (2 * h)
            assert float(f.moment_arms([q], p)[0]) == pytest.approx(fd, abs=1e-8), (m, math.degrees(q))


def _transition(variant, muscle, lo, hi):
    """The angle (rad) in [lo, hi] where the wrap's status changes, by bisection, and the status function."""
    model = _load(variant)
    mus = {m.name: m for m in model.muscles}[muscle]
    cyl, _ = mus.path.wraps[0]
    sk = model.skeleton

    def status(q):
        a, b = (pt.position(sk, [q]) for pt in (mus.path.points[0], mus.path.points[-1]))
        return int(cyl.wrap(sk, [q], a, b).status)

    s_lo = status(lo)
    assert status(hi) != s_lo
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if status(mid) == s_lo else (lo, mid)
    return lo, hi, status


@pytest.mark.parametrize("variant, lo, hi, before, after", [
    ("ground_neg_x", 75, 85, NO_WRAP, MANDATORY),        # the line touches the cylinder
    ("forearm", 80, 95, WRAPPED, MANDATORY),             # the quadrant rule's wrap becomes a met one
])
def test_model_length_and_moment_arm_are_continuous_across_transitions(variant, lo, hi, before, after):
    a, b, status = _transition(variant, "extensor", math.radians(lo), math.radians(hi))
    assert (status(a), status(b)) == (before, after)
    model = _load(variant)
    f, p = model.system.muscle_functions["extensor"], model.parameter_values
    assert abs(float(f.length([b], p)) - float(f.length([a], p))) < 1e-14
    assert abs(float(f.moment_arms([b], p)[0]) - float(f.moment_arms([a], p)[0])) < 1e-6


@pytest.mark.parametrize("variant", [pytest.param(v, marks=_mark(v, "forward")) for v in FORWARD])
def test_forward_simulation_matches_opensim(variant):
    ref = pd.read_csv(REF / f"wrap_{variant}.forward.csv")
    model = _load(variant)
    r = myodyn.simulate(model, {"flexor": 0.2, "extensor": 0.1}, t_end=1.0, initial={"elbow_flexion": math.radians(60)},
                        output_dt=0.01, rtol=1e-9, atol=1e-9)
    q = "/jointset/elbow/elbow_flexion/value"
    np.testing.assert_allclose(r.time, ref["time"], atol=1e-9)
    q_err = np.degrees(np.max(np.abs(r[q] - ref[q])))
    assert q_err <= TOL_ANGLE_DEG, f"elbow angle differs by {q_err:.3g} deg"
    for m in model.muscles:
        col = f"/forceset/{m.name}|tendon_force"
        f_err = np.max(np.abs(r[col] - ref[col]))
        assert f_err <= TOL_FORCE * m.max_isometric_force, f"{m.name} tendon force differs by {f_err:.3g} N"


# -- import ------------------------------------------------------------------------------------------
def test_imported_wrap_objects():
    model = _load("forearm")
    wraps = {m.name: m.path.wraps for m in model.muscles}
    (ext, rng), = wraps["extensor"]
    assert (ext.name, ext.body, ext.radius, ext.length, ext.quadrant, rng) == ("forearm_cyl", "forearm", 0.015, 0.1, "x",
                                                                            (-1, -1))
    assert ext.translation == (-0.015, -0.008, 0.0) and ext.rotation == (0.0, 0.0, 0.4)
    (geom, _), = wraps["flexor"]          # in forearm_geom: translation (0.14, 0, 0), rotated -90 deg about z
    assert geom.body == "forearm"
    np.testing.assert_allclose(geom.translation, (0.14 - 0.13, 0.01, 0.0), atol=1e-15)
    np.testing.assert_allclose(rotation_matrix(geom.rotation), rotation_matrix((0.0, 0.0, -math.pi / 2)), atol=1e-15)
    two = {m.name: m.path.wraps for m in _load("two").muscles}["extensor"]
    assert [(c.name, r) for c, r in two] == [("upper_cyl", (1, 2)), ("elbow_cyl", (2, 3))]    # off_cyl inactive
    tilted, = [c for c, _ in {m.name: m.path.wraps for m in _load("tilted").muscles}["extensor"]]
    assert tilted.body == "ground" and tilted.rotation == pytest.approx((0.35, -0.25, 0.6), abs=1e-15)


INVALID = [   # variant, element, its name, what is wrong, the muscle (the other one is supported)
    ("invalid_sphere", "WrapSphere", "elbow_sphere", "(PathWrap 'extensor_wrap'): wrap object type not supported",
     "extensor"),
    ("invalid_torus", "WrapTorus", "elbow_torus", "(PathWrap 'flexor_wrap'): wrap object type not supported", "flexor"),
]


def _line_of(path, tag, name):
    start = f'<{tag} name="{name}"' if name and tag != "GeometryPath" else f"<{tag}"
    lines = [i for i, text in enumerate(path.read_text().splitlines(), 1) if text.strip().startswith(start)]
    if tag == "GeometryPath":          # the muscle's path: (flexor, extensor)[index]
        return lines[name]
    assert len(lines) == 1, (path.name, start, lines)
    return lines[0]


@pytest.mark.parametrize("variant, tag, name, what, muscle", INVALID, ids=[c[0] for c in INVALID])
def test_unsupported_wrapping_names_the_muscle_the_element_and_its_line(variant, tag, name, what, muscle):
    """The error lists the muscle (the other one is supported), its path's line, the unsupported
    element and its line, and what is wrong; skip_unsupported loads the other muscle."""
    path = REF / f"wrap_{variant}.osim"
    other = {"flexor": "extensor", "extensor": "flexor"}[muscle]
    gp = _line_of(path, "GeometryPath", ["flexor", "extensor"].index(muscle))
    element = (rf"line {_line_of(path, tag, name)}: {tag} '{name}' " if name else "")
    expected = (rf"{re.escape(str(path))}: 1 of 2 muscles have paths myodyn cannot reproduce:\n  {muscle}: line {gp}: "
                rf"GeometryPath 'path': {element}{re.escape(what)}")
    with pytest.raises(ModelError, match=expected) as info:
        myodyn.load(path)
    assert f"the other muscles ({other}) are supported" in str(info.value)
    model = myodyn.load(path, skip_unsupported=True)
    assert model.muscle_names == [other] and list(model.omitted) == [muscle]


def test_unsupported_wrap_object_message_names_the_path_wrap():
    with pytest.raises(ModelError, match=r"WrapSphere 'elbow_sphere' \(PathWrap 'extensor_wrap'\): wrap object type "
                                         r"not supported: myodyn wraps paths over WrapCylinder"):
        myodyn.load(REF / "wrap_invalid_sphere.osim")


@pytest.mark.skipif(not opensim_available(), reason="OpenSim 4.6 not installed (pip install opensim==4.6)")
def test_stored_wrap_references_are_what_opensim_computes(tmp_path):
    """Regenerate the wrap variants with OpenSim (in its own process) and compare with the stored files."""
    import subprocess
    import sys
    base = Path(__file__).resolve().parents[2] / "shared" / "models" / "elbow1dof_Thelen2003Muscle.osim"
    if not base.exists():
        pytest.skip(f"{base} not found (../shared/models beside the repository)")
    run = subprocess.run([sys.executable, str(REF.parent / "make_wrap_variants.py"), "--out", str(tmp_path)],
                         capture_output=True, text=True, cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    stored = sorted(REF.glob("wrap_*"))
    assert len(stored) == len(list(tmp_path.glob("wrap_*"))) == 2 * len(VARIANTS) + len(FORWARD) + len(INVALID)
    for p in stored:
        if p.suffix == ".osim":
            assert (tmp_path / p.name).read_text() == p.read_text(), p.name
        else:
            new, old = pd.read_csv(tmp_path / p.name), pd.read_csv(p)
            assert list(new.columns) == list(old.columns)
            np.testing.assert_allclose(new.to_numpy(), old.to_numpy(), rtol=1e-7, atol=1e-9, err_msg=p.name)

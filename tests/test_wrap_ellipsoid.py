"""Path wrapping over ellipsoids (OpenSim 4.6's WrapEllipsoid, method hybrid): agreement, closed forms, CasADi.

(a) Against OpenSim 4.6 (tests/reference/ellipsoid/, written by tests/reference/make_ellipsoid_variants.py
with OpenSim in its own process; these tests need no OpenSim): 14 small models, one body on a pin joint
about z, a two-point path over an ellipsoid in ground or on the body (quadrants all, x, -y, +y, z; planar
and 3D points; spheres; rotated and translated ellipsoids, arm26's two ellipsoids' shapes and
orientations; far-side wraps; a point inside), 177 or 241 poses each; and arm26.osim's BIClong and
TRIlong over its ellipsoids BIClonghh and TRIlonghh. Tolerance 1e-12 m on the length,
the tangent points, the surface path and the moment arm (GeometryPath.computeMomentArm: the tangent
points frozen in the ellipsoid's body; it is not -dl/dq over an ellipsoid): myodyn repeats OpenSim's iterations (same stopping rules, same
loop caps), so only rounding separates the two (measured <= 3e-16 m). That is far tighter than
OpenSim's own accuracy: its tangent-point search stops at a sum of squared residuals of 1e-8 (about
1e-7 m here) and its surface path is a polyline of 1 mm segments.

(b) Closed forms: the sphere's great-circle geodesic (OpenSim's polyline and tangent tolerance
accounted for), continuity at a tangential wrap onset, the straight line when the segment misses, a
point inside.

(c) CasADi SX: the same function builds on symbols (closest-point and tangent-point routines as
casadi.Function call nodes) and gives the float numbers; its derivative matches central differences.
"""
import functools
import json
import math
from pathlib import Path

import casadi as ca
import numpy as np
import pandas as pd
import pytest

from conftest import opensim_available
from myodyn import ModelError
from myodyn.geometry.wrap import rotation_matrix
from myodyn.geometry.wrap_ellipsoid import (MANDATORY, NO_WRAP, WrapEllipsoid, ellipsoid_wrap_details,
                                            wrap_ellipsoid)
from myodyn.skeleton import Body, Coordinate, PinJoint, Skeleton

REF = Path(__file__).parent / "reference" / "ellipsoid"
META = json.loads((REF / "variants.json").read_text())
VARIANTS = list(META)
TOL = 1e-12                 # m: rounding only (see the module docstring)

pytestmark = pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")


# -- the reference models in myodyn: one body on a pin joint about ground z ---------------------------
SKELETON = Skeleton((Body("arm", 1.0),), (PinJoint("pin", "ground", "arm", Coordinate("q", 0.0, (-7.0, 7.0))),),
                    (0.0, 0.0, 0.0))


def ellipsoid(name):
    s = META[name]
    return WrapEllipsoid(name, s["frame"], s["translation"], s["rotation"], s["dimensions"], s["quadrant"])


def points(name, q):
    """Ground positions (3,) of the path's origin and insertion at q."""
    s = META[name]
    return (SKELETON.point_in_ground("ground", s["origin"], [q]), SKELETON.point_in_ground("arm", s["insertion"], [q]))


@functools.lru_cache(maxsize=None)
def reference(name):
    return pd.read_csv(REF / f"{name}.csv")


def details(name, q):
    obj = ellipsoid(name)
    frame = obj.frame(SKELETON, [q])
    p1, p2 = (obj.to_local(frame, p) for p in points(name, q))
    return obj, frame, ellipsoid_wrap_details(p1, p2, obj.dimensions, obj.quadrant)


@functools.lru_cache(maxsize=None)
def sweep(name):
    """Per reference pose: length, status, r1, r2 (ground), arc, segments, far side, Frans weight, converged, capped."""
    rows = []
    for q in reference(name)["q"]:
        obj, frame, d = details(name, q)
        w = d["wrap"]
        rows.append(dict(length=float(w.length), status=int(w.status), arc=float(w.arc),
                         r1=np.array(obj.to_ground(frame, tuple(float(x) for x in w.r1))),
                         r2=np.array(obj.to_ground(frame, tuple(float(x) for x in w.r2))),
                         segments=int(d["segments"]), far=bool(d["far_side"]), frans=float(d["frans_weight"]),
                         converged=bool(d["converged"]), capped=bool(d["capped"])))
    return rows


# -- (a) OpenSim ---------------------------------------------------------------------------------------
def test_references_exercise_the_algorithm():
    """Every variant but 'inside' wraps at some poses and not at others; together they take every branch:
    Frans, fan and blended c1, quadrant flips with near and far-side paths, 1 to 59 polyline segments."""
    wrapped = {n: (reference(n)["path_points"] > 2).to_numpy() for n in VARIANTS}
    for n, w in wrapped.items():
        assert (w.any() and not w.all()) or n == "inside", n
    assert not wrapped["inside"].any()
    rows = [r for n in VARIANTS for r, w in zip(sweep(n), wrapped[n]) if w]
    frans = np.array([r["frans"] for r in rows])
    assert (frans == 1).sum() > 100 and (frans == 0).sum() > 50 and ((frans > 0) & (frans < 1)).sum() > 50
    assert sum(r["far"] for r in rows) >= 20
    assert sum(r["far"] for r, w in zip(sweep("far_y"), wrapped["far_y"]) if w) >= 20
    segs = [r["segments"] for r in rows]
    assert min(segs) == 1 and max(segs) > 50


@pytest.mark.parametrize("name", VARIANTS)
def test_lengths_and_tangent_points_match_opensim(name):
    ref = reference(name)
    got = sweep(name)
    wrapped = (ref["path_points"] > 2).to_numpy()
    status = np.array([r["status"] for r in got])
    assert (status == np.where(wrapped, MANDATORY, NO_WRAP)).all(), name
    err = np.abs(np.array([r["length"] for r in got]) - ref["length"].to_numpy())
    assert err.max() <= TOL, f"{name}: length differs by up to {err.max():.3g} m"
    if not wrapped.any():
        return
    for key in ("r1", "r2"):
        ours = np.array([r[key] for r, w in zip(got, wrapped) if w])
        theirs = ref.loc[wrapped, [f"{key}_x", f"{key}_y", f"{key}_z"]].to_numpy()
        assert np.abs(ours - theirs).max() <= TOL, (name, key)
    arc = np.array([r["arc"] for r, w in zip(got, wrapped) if w])
    assert np.abs(arc - ref.loc[wrapped, "arc"].to_numpy()).max() <= TOL, name


@pytest.mark.parametrize("name", VARIANTS)
def test_every_iteration_met_opensims_tolerance_within_our_loop_caps(name):
    """OpenSim's closest-point Newton iterations converged (|f| < 1e-9) and its tangent-point search reached
    a sum of squares <= 1e-8 at every wrapped pose, and no fixed loop cap of ours stopped a loop that
    OpenSim would have continued: so the fixed counts reproduce OpenSim's iterations exactly here."""
    wrapped = (reference(name)["path_points"] > 2).to_numpy()
    for r, w in zip(sweep(name), wrapped):
        if w:
            assert r["converged"] and not r["capped"], name


def _frozen_moment_arm(name, q):
    """OpenSim's computeMomentArm for the path: unit tension along the current path, the tangent points fixed
    in the ellipsoid's body (r1 -> r2 is internal to it), so r = -d/dq (|P1 - r1| + |r2 - P2|) with r1, r2
    frozen in that body; d/dq of a point fixed in the arm is z x p."""
    obj, frame, d = details(name, q)
    w = d["wrap"]
    ez = np.array([0.0, 0.0, 1.0])
    p1, p2 = (np.array(p, dtype=float) for p in points(name, q))
    dp2 = np.cross(ez, p2)
    if int(w.status) == NO_WRAP:
        return -(p2 - p1) @ dp2 / np.linalg.norm(p2 - p1)
    r1, r2 = (np.array(obj.to_ground(frame, tuple(float(x) for x in r))) for r in (w.r1, w.r2))
    moving = META[name]["frame"] == "arm"
    dr1, dr2 = (np.cross(ez, r) if moving else 0 * r for r in (r1, r2))
    return -((p1 - r1) @ (-dr1) / np.linalg.norm(p1 - r1) + (r2 - p2) @ (dr2 - dp2) / np.linalg.norm(r2 - p2))


@pytest.mark.parametrize("name", VARIANTS)
def test_moment_arms_with_frozen_tangent_points_match_opensim(name):
    ref = reference(name)
    arms = np.array([_frozen_moment_arm(name, q) for q in ref["q"]])
    err = np.abs(arms - ref["moment_arm"].to_numpy())
    assert err.max() <= TOL, f"{name}: moment arm differs by up to {err.max():.3g} m"


def test_opensims_moment_arm_is_not_minus_dl_dq_over_an_ellipsoid():
    """The hybrid method's wrapping plane (through c1) is a heuristic, not the geodesic's: the length is not
    stationary in it, and c1 moves fast where the fan decides it, so OpenSim's length is rough (tri_z: up
    by 1.3 mm from -11 to -10 deg, down by 2.2 mm to -9 deg) while its computeMomentArm (frozen tangent
    points) stays near -0.027 .. 0.009 m. -dl/dq (CasADi) differs from it by up to 0.5 m there; a model
    that follows OpenSim's dynamics needs the frozen-tangent moment arm (as for WrapCylinder)."""
    ref = reference("tri_z")
    q = ca.SX.sym("q")
    obj = ellipsoid("tri_z")
    w = obj.wrap(SKELETON, [q], *points("tri_z", q))
    dl = ca.Function("dl", [q], [ca.jacobian(w.length, q)])
    wrapped = (ref["path_points"] > 2).to_numpy()
    gap = np.array([abs(-float(dl(qq)) - ma) for qq, ma in zip(ref["q"][wrapped], ref["moment_arm"][wrapped])])
    assert np.median(gap) > 1e-4 and gap.max() > 0.1


def test_opensims_length_jumps_where_the_polyline_gains_a_segment():
    """OpenSim's surface path has N = floor(chord / 1 mm) segments: the length jumps (by 6e-8 to 1e-7 m here)
    where N changes, and myodyn jumps with it (all_fine: 0.25 deg steps)."""
    ref, got = reference("all_fine"), sweep("all_fine")
    segs = np.array([r["segments"] for r in got])
    wrapped = (ref["path_points"] > 2).to_numpy()
    change = np.nonzero(wrapped[1:] & wrapped[:-1] & (segs[1:] != segs[:-1]))[0]
    assert len(change) >= 5
    lengths = np.array([r["length"] for r in got])
    np.testing.assert_allclose(lengths, ref["length"], rtol=0, atol=TOL)


@pytest.mark.parametrize("muscle, dims, quadrant", [("BIClong", (0.025, 0.02, 0.02), "-y"),
                                                     ("TRIlong", (0.035, 0.02, 0.02), "z")])
def test_arm26_ellipsoids_match_opensim(muscle, dims, quadrant):
    """arm26.osim's own ellipsoids with its muscles' path points (TRIlong's two cylinders switched off, so the
    ellipsoid is its only wrap), over r_shoulder_elev -90..180 deg and r_elbow_flex 0..130 deg: the segment's
    ends in the ellipsoid frame as OpenSim places them, our wrap against OpenSim's tangent points and arc."""
    ref = pd.read_csv(REF / f"arm26_{muscle}.csv")
    assert ref["wrapped"].sum() > 80
    for _, row in ref.iterrows():
        p1, p2 = (row[[f"{k}_x", f"{k}_y", f"{k}_z"]].to_numpy(float) for k in ("p1", "p2"))
        d = ellipsoid_wrap_details(p1, p2, dims, quadrant)
        w = d["wrap"]
        assert int(w.status) == (MANDATORY if row["wrapped"] else NO_WRAP)
        if row["wrapped"]:
            for key in ("r1", "r2"):
                ours = np.array([float(x) for x in getattr(w, key)])
                assert np.abs(ours - row[[f"{key}_x", f"{key}_y", f"{key}_z"]].to_numpy(float)).max() <= TOL
            assert abs(float(w.arc) - row["arc"]) <= TOL
            assert d["converged"] and not d["capped"]


# -- (b) closed forms -------------------------------------------------------------------------------------
def _plane_points(rng, R):
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    e1 = np.cross(n, [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    d1, d2 = rng.uniform(1.25 * R, 6 * R, 2)
    f1 = rng.uniform(0, 2 * math.pi)
    f2 = f1 + math.pi + rng.uniform(-0.6, 0.6)
    return d1 * (math.cos(f1) * e1 + math.sin(f1) * e2), d2 * (math.cos(f2) * e1 + math.sin(f2) * e2)


def test_sphere_wrap_is_the_great_circle_geodesic_up_to_opensims_polyline():
    """For a sphere the wrapping plane holds the centre, so the path is the great circle through P1 and P2:
    l* = sqrt(d1^2 - R^2) + sqrt(d2^2 - R^2) + R theta, theta = angle(P1, P2) - acos(R/d1) - acos(R/d2).
    OpenSim's surface path is the chord polygon of N equal angles, short by R theta^3 / (24 N^2) (+ higher
    order); what remains is its tangent-point tolerance (a sum of squares <= 1e-8 of scaled residuals:
    the tangent points lie up to ~1e-7 m off the sphere here). Bound: 1e-7 m."""
    R = 0.02
    rng = np.random.default_rng(7)
    n_wrapped = 0
    for _ in range(60):
        p1, p2 = _plane_points(rng, R)
        d = ellipsoid_wrap_details(p1, p2, (R, R, R), "all")
        w = d["wrap"]
        if int(w.status) == NO_WRAP:
            continue
        n_wrapped += 1
        d1, d2 = np.linalg.norm(p1), np.linalg.norm(p2)
        theta = math.acos(p1 @ p2 / (d1 * d2)) - math.acos(R / d1) - math.acos(R / d2)
        exact = math.sqrt(d1 * d1 - R * R) + math.sqrt(d2 * d2 - R * R) + R * theta
        n = int(d["segments"])
        polygon_gap = R * theta - 2 * n * R * math.sin(theta / (2 * n)) if n > 1 or R * theta > 0.001 else 0.0
        assert float(w.length) == pytest.approx(exact - polygon_gap, abs=1e-7)
        assert float(w.theta) == pytest.approx(theta, abs=1e-4)
        for r in (w.r1, w.r2):
            assert abs(np.linalg.norm([float(x) for x in r]) - R) < 1e-6
    assert n_wrapped > 30


@pytest.mark.parametrize("name, lo, hi", [("planar_all", -36, -35), ("all", -35, -34), ("all", 12, 13),
                                          ("neg_y", -28, -27), ("sphere", -29, -28), ("tri_z", -40, -39),
                                          ("x", -54, -53)])
def test_length_is_continuous_at_a_tangential_onset(name, lo, hi):
    """Where the segment starts to cross the ellipsoid on its active side the wrap starts at the touching point:
    the wrapped length minus the straight one grows like the square of the distance from the onset
    (1e-2 rad: ~2e-6 m, 1e-7 rad: < 1e-12 m). (Where a quadrant sends the wrap round the other side, OpenSim's
    length jumps at the onset instead: far_y near -16.4 deg by 4.8 cm; the reference sweeps hold it.)"""
    lo, hi = math.radians(lo), math.radians(hi)

    def status(q):
        return int(details(name, q)[2]["wrap"].status)

    s_lo = status(lo)
    assert status(hi) != s_lo
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if status(mid) == s_lo else (lo, mid)
    inside, step = (hi, 1.0) if s_lo == NO_WRAP else (lo, -1.0)
    for delta, bound in ((1e-7, 1e-12), (1e-5, 1e-9), (1e-2, 1e-5)):
        w = details(name, inside + step * delta)[2]["wrap"]
        assert int(w.status) == MANDATORY
        assert 0 <= float(w.length) - float(w.straight) < bound, (delta, float(w.length) - float(w.straight))


def test_jump_at_a_quadrant_onset_is_opensims():
    ref = reference("far_y")
    k = int(np.nonzero((ref["q_deg"] == -17).to_numpy())[0][0])
    before, after = ref.iloc[k], ref.iloc[k + 1]
    assert (before["path_points"], after["path_points"]) == (2, 4)
    got = sweep("far_y")
    assert got[k + 1]["length"] - got[k]["length"] == pytest.approx(after["length"] - before["length"], abs=TOL)
    assert after["length"] - before["length"] > 0.04


def test_straight_line_when_the_segment_misses_or_a_point_is_inside():
    a = (0.03, 0.02, 0.025)
    cases = [((-0.1, 0.03, 0.0), (0.1, 0.03, 0.0)),        # the line passes above
             ((-0.1, 0.0, 0.0), (-0.05, 0.001, 0.0)),      # the line crosses, the segment stops short of it
             ((-0.1, 0.01, 0.0), (0.01, 0.0, 0.001)),      # P2 inside
             ((0.06, 0.02, 0.01), (0.09, 0.03, 0.015))]    # P1, P2 in the same direction from the centre
    for p1, p2 in cases:
        for quadrant in ("all", "-y", "z"):
            w = wrap_ellipsoid(p1, p2, a, quadrant)
            assert int(w.status) == NO_WRAP
            assert float(w.length) == float(w.straight) == pytest.approx(math.dist(p1, p2), abs=1e-16)


def test_wrapped_path_is_longer_than_the_straight_line_and_tangent_points_are_on_the_surface():
    a = np.array((0.03, 0.02, 0.025))
    for name in ("all", "z", "rotated_arm", "far_y"):
        wrapped = (reference(name)["path_points"] > 2).to_numpy()
        for q in reference(name)["q"][wrapped]:
            obj, frame, d = details(name, q)
            w = d["wrap"]
            assert float(w.length) > float(w.straight)
            for r in (w.r1, w.r2):
                e = np.sum((np.array([float(x) for x in r]) / np.array(obj.dimensions)) ** 2) - 1
                assert abs(e) < 1e-3       # OpenSim's tolerance: residuals ~1e-4


# -- (c) CasADi ---------------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=None)
def symbolic(name):
    q = ca.SX.sym("q")
    obj = ellipsoid(name)
    p1, p2 = points(name, q)
    w = obj.wrap(SKELETON, [q], p1, p2)
    return ca.Function(name, [q], [w.length, w.status, ca.jacobian(w.length, q), w.arc])


@pytest.mark.parametrize("name", ["planar_all", "far_y", "rotated_arm", "bic_neg_y"])
def test_casadi_sx_gives_the_float_numbers(name):
    f = symbolic(name)
    ref = reference(name)
    got = sweep(name)
    wrapped = np.nonzero((ref["path_points"] > 2).to_numpy())[0]
    for k in list(wrapped[::3]) + [0, len(ref) - 1]:
        length, status, _, arc = (float(v) for v in f(ref["q"][k]))
        assert int(status) == got[k]["status"]
        assert length == pytest.approx(got[k]["length"], abs=1e-15)
        assert arc == pytest.approx(got[k]["arc"], abs=1e-15)


@pytest.mark.parametrize("s1, r1r2, within_12, converged", [
    ((1.5, 0.9, -0.6), (-2.5, -1.1, 1.4), True, True),           # the C fast path: 12 iterations suffice
    ((0.3, 1.2, -0.9), (0.4, -2.2, 1.5), False, True),           # a sample needs 13-64: the fan again
    ((46.20783245774073, 21.04236140722452, -36.7800914311228),  # some never converge: flagged
     (-48.71420419457956, -22.662585769671058, 31.596457929291997), False, False)])
def test_casadi_fan_gives_the_float_fan_whatever_its_newton_iterations(s1, r1r2, within_12, converged):
    """The fan in CasADi runs its closest points' Newton 12 times unconditionally and does the whole fan again
    with OpenSim's 64 when a sample needs more: the same blade sum and flag as on numbers (the sums differ
    in order: measured 3e-16 relative). A fan without the second pass fails the third case (its flag)."""
    import importlib
    we = importlib.import_module("myodyn.geometry.wrap_ellipsoid")   # (the package exports a function of that name)
    A, sums = (1.4, 0.8, 0.8), (0.04, 0.055, 0.055)             # arm26's TRIlonghh, scaled
    tt = np.arange(1, 299) / 300
    samples = tuple(s1[i] + tt * r1r2[i] for i in range(3))
    assert bool(np.all(we._closest_general(A, *samples, blocks=(12,))[3])) == within_12
    got = np.array(we._blades_function(A, sums)(s1, r1r2)).ravel()
    blade_sum, ok = we._blades(A, sums, tt, s1, r1r2)
    assert bool(ok) == converged and (got[3] > 0.5) == converged
    np.testing.assert_allclose(got[:3], np.array(blade_sum, dtype=float), rtol=2e-15, atol=0)


@pytest.mark.parametrize("name", ["planar_all", "far_y", "rotated_arm"])
def test_casadi_derivative_matches_central_differences(name):
    """dl/dq from CasADi (through the call nodes) against (l(q + h) - l(q - h)) / 2h, h = 1e-6, at the wrapped
    reference poses. OpenSim's length is piecewise smooth: it jumps where the polyline gains a segment,
    where the far side is chosen, and (by up to ~1e-12 m) where an iteration stops one step earlier or
    later. A pose is used when no jump lies within q +- h: same segment count and side at q +- h, and
    central differences with h and h/2 agree to 1e-8 (a jump inside would change one of them by
    jump/2h >= 1e-8 for a 1e-14 m jump)."""
    f = symbolic(name)
    ref = reference(name)
    h = 1e-6

    def central(q, h):
        return (float(f(q + h)[0]) - float(f(q - h)[0])) / (2 * h)

    checked = skipped = 0
    for q in ref["q"][(ref["path_points"] > 2).to_numpy()][::2]:
        lo, hi = details(name, q - h)[2], details(name, q + h)[2]
        fd, fd2 = central(q, h), central(q, h / 2)
        if (int(lo["segments"]), bool(lo["far_side"])) != (int(hi["segments"]), bool(hi["far_side"])) \
                or abs(fd - fd2) > 1e-8:
            skipped += 1
            continue
        assert float(f(q)[2]) == pytest.approx(fd, abs=1e-8), math.degrees(q)
        checked += 1
    assert checked >= 10 and skipped <= checked / 4, (checked, skipped)


# -- validation -----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("kw, match", [
    (dict(dimensions=(0.03, 0.0, 0.02)),
     r"wrap ellipsoid hh: dimensions must be 3 numbers > 0 m, got \(0.03, 0.0, 0.02\)"),
    (dict(dimensions=(0.03, 0.02)), r"wrap ellipsoid hh: dimensions must be 3 numbers > 0 m"),
    (dict(translation=(0.0, math.nan, 0.0)), r"wrap ellipsoid hh: translation must be 3 finite numbers"),
    (dict(rotation="abc"), r"wrap ellipsoid hh: rotation must be 3 finite numbers"),
    (dict(quadrant="w"), r"wrap ellipsoid hh: quadrant must be one of all, x, -x, y, -y, z, -z .*got 'w'"),
])
def test_bad_parameters_are_rejected(kw, match):
    with pytest.raises(ModelError, match=match):
        WrapEllipsoid("hh", "ground", **kw)


def test_quadrant_spellings_and_pure_function_checks():
    assert WrapEllipsoid("e", "ground", quadrant="+Y").quadrant == "y"
    assert WrapEllipsoid("e", "ground", quadrant="-Z").quadrant == "-z"
    with pytest.raises(ModelError, match=r"semi_axes must be 3 numbers > 0 m"):
        wrap_ellipsoid((1, 0, 0), (-1, 0, 0), (0.1, -0.1, 0.1))
    with pytest.raises(ModelError, match=r"quadrant must be one of"):
        wrap_ellipsoid((1, 0, 0), (-1, 0, 0), (0.1, 0.1, 0.1), "north")


def test_frame_round_trip():
    obj = ellipsoid("rotated_arm")
    frame = obj.frame(SKELETON, [0.7])
    p = (0.01, -0.02, 0.03)
    np.testing.assert_allclose(obj.to_ground(frame, obj.to_local(frame, p)), p, atol=1e-17)
    np.testing.assert_allclose(np.array(frame[1]).T, np.array(rotation_matrix((0, 0, 0.7))) @ obj.matrix, atol=1e-15)


@pytest.mark.skipif(not opensim_available(), reason="OpenSim 4.6 not installed (pip install opensim==4.6)")
def test_stored_references_are_what_opensim_computes(tmp_path):
    """Regenerate the sweeps with OpenSim (in its own process) and compare with the stored files."""
    import subprocess
    import sys
    run = subprocess.run([sys.executable, str(REF.parent / "make_ellipsoid_variants.py"), "--out", str(tmp_path)],
                         capture_output=True, text=True, cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert (tmp_path / "variants.json").read_text() == (REF / "variants.json").read_text()
    names = VARIANTS + [f"arm26_{m}" for m in ("BIClong", "TRIlong")]
    for name in names:
        new, old = pd.read_csv(tmp_path / f"{name}.csv"), pd.read_csv(REF / f"{name}.csv")
        assert list(new.columns) == list(old.columns)
        np.testing.assert_allclose(new.to_numpy(), old.to_numpy(), rtol=0, atol=1e-15, equal_nan=True, err_msg=name)

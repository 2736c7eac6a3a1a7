""".osim import: variant models against OpenSim 4.6's answers, and the importer's error messages.

References: tests/reference/osim/, written by tests/reference/make_osim_variants.py (OpenSim in its own
process; these tests need no OpenSim). For every valid variant NAME: NAME.osim,
NAME.lengths.csv (Muscle.getLength and computeMomentArm at 14 elbow angles, -5..155 deg; the
coordinate's range is 0..150 deg) and NAME.forward.csv (1 s, accuracy 1e-9, every 10 ms, constant
excitations flexor 0.2 / extensor 0.1, from 60 deg at rest, activation = excitation, muscles
equilibrated); coordinates.csv and muscles.csv: the properties OpenSim holds after loading.
invalid_*.osim: models OpenSim loads but myodyn does not support; the ModelError must name the
element's type, its name and its line.

Tolerances, 3-10x the largest differences measured over the variants (2026-12-18): lengths and moment arms
1e-15 m (measured 1.1e-16 and 2.1e-17 m; outside the coordinate's range, against OpenSim's central
difference of its lengths, 1e-10 m, measured 2.1e-11 m); forward simulation (rtol 1e-9) elbow angle
1.5e-5 deg, tendon force 2.5e-6 of the muscle's max isometric force (measured 2.2e-6 deg and 4.2e-7 with
the compiled Rosenbrock integrator, 4.1e-6 deg and 6.7e-7 with CVODES). Disagreements with OpenSim are strict xfails with the
numbers in the reason (see KNOWN).
"""
import functools
import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import myodyn
from myodyn import ModelError

REF = Path(__file__).parent / "reference" / "osim"
MODELS = myodyn.models.DIR
VARIANTS = ["conditional", "moving", "moving_pwl", "weld_offsets", "customjoint", "customjoint_legacy", "spring",
            "locked", "coordinate_defaults", "muscle_defaults", "tilted_frames", "customjoint_axis"]
MUSCLES = ["flexor", "extensor"]
EXCITATION = {"flexor": 0.2, "extensor": 0.1}
Q = "/jointset/elbow/elbow_flexion/value"
RANGE = (0.0, 2.6179938779914944)       # elbow_flexion's range in the variants' files (0..150 deg)
TOL_LENGTH = 1e-15                       # m, lengths and moment arms (measured 1.1e-16 m)
TOL_FD_MOMENT_ARM = 1e-10                # m, against OpenSim's central difference (measured 2.1e-11 m)
TOL_ANGLE_DEG = 1.5e-5                   # measured 4.1e-6 deg (CVODES), 2.2e-6 deg (Rosenbrock)
TOL_FORCE = 2.5e-6                       # of max isometric force (measured 6.7e-7, 4.2e-7)

_CUSTOMJOINT = (
    "customjoint.osim, CustomJoint 'elbow' as OpenSim 4.6 writes it (TransformAxis 'rotation1' holds "
    "<LinearFunction name=\"function\"><coefficients>1 0</coefficients> directly): myodyn raises ModelError "
    "'line 49: TransformAxis 'rotation1': only a rotation about z equal to its coordinate (LinearFunction 1 0) is "
    "supported'. osim.py check_custom_joint reads the function from a <function> child, which only the older "
    "layout has (customjoint_legacy.osim, same joint wrapped in <function>, loads and matches OpenSim to 1e-16 m); "
    "OpenSim 4.6 loads both and gives identical lengths.")
_CLAMP = (
    "OpenSim's MovingPathPoint evaluates its location functions at the coordinate clamped to its range "
    "(0..150 deg here, clamped=false); myodyn does not clamp. ")
# (variant, test) -> reason: strict xfails, each a disagreement with OpenSim (or a missing error)
KNOWN = {}   # all the disagreements found so far are fixed; add one here, with numbers, when one appears


def _mark(variant, kind, raises=None):
    reason = KNOWN.get((variant, kind))
    if reason is None:
        return []
    return [pytest.mark.xfail(strict=True, reason=reason, raises=raises)]


def _params(kind, variants=VARIANTS, muscles=None):
    out = []
    for v in variants:
        raises = ModelError if v == "customjoint" else None    # it does not load
        for m in (muscles or [None]):
            args = (v,) if m is None else (v, m)
            out.append(pytest.param(*args, marks=_mark(v, kind, raises), id="-".join(args)))
    return out


@functools.lru_cache(maxsize=None)
def _load(variant):
    return myodyn.load(REF / f"{variant}.osim")


def _lengths(variant):
    return pd.read_csv(REF / f"{variant}.lengths.csv")


def _myodyn_at(variant, muscle, angles):
    model = _load(variant)
    f = model.system.muscle_functions[muscle]
    p = model.parameter_values
    lengths = np.array([float(f.length([q], p)) for q in angles])
    arms = np.array([float(f.moment_arms([q], p)[0]) for q in angles])
    return lengths, arms


def _in_range(ref):
    q = ref["elbow_flexion"]
    return ref[(q >= RANGE[0] - 1e-12) & (q <= RANGE[1] + 1e-12)]


# angles that are exactly an end knot of a MovingPathPoint's SimmSpline (tested on their own)
SPLINE_END_KNOTS = {("moving", "extensor"): [0.0]}


# -- references: sanity --------------------------------------------------------------------------
def test_references_exercise_the_features():
    cond = _lengths("conditional").set_index("elbow_flexion")["/forceset/flexor|length"]
    # the via point switches on between 0.59 and 0.61 rad and off between 1.59 and 1.61 rad
    assert cond[0.61] - cond[0.59] > 0.05 and cond[1.59] - cond[1.61] > 0.04
    assert np.ptp(pd.read_csv(REF / "locked.forward.csv")[Q]) < 1e-12
    base = _lengths("spring")
    for variant, muscle in (("moving", "extensor"), ("moving_pwl", "flexor"), ("weld_offsets", "flexor")):
        d = _lengths(variant)[f"/forceset/{muscle}|length"] - base[f"/forceset/{muscle}|length"]
        assert np.max(np.abs(d)) > 1e-3, variant
    for variant in VARIANTS:
        fw = pd.read_csv(REF / f"{variant}.forward.csv")
        assert len(fw) == 101 and fw["time"].iloc[-1] == pytest.approx(1.0)
        assert fw[Q].iloc[0] == pytest.approx(math.radians(60), abs=1e-9)


@pytest.mark.parametrize("variant", VARIANTS)
def test_reference_moment_arms_are_minus_dl_dq(variant):
    """OpenSim's computeMomentArm equals the central difference of its getLength (h = 1e-6 rad)
    strictly inside the coordinate's range (the ends are kinks: see the outside-range tests)."""
    ref = _lengths(variant)
    inside = ref[(ref["elbow_flexion"] > RANGE[0] + 1e-3) & (ref["elbow_flexion"] < RANGE[1] - 1e-3)]
    for m in MUSCLES:
        np.testing.assert_allclose(inside[f"/forceset/{m}|moment_arm_elbow_flexion"],
                                   inside[f"/forceset/{m}|fd_moment_arm_elbow_flexion"], atol=1e-9, rtol=0)


# -- lengths and moment arms -------------------------------------------------------------------------
@pytest.mark.parametrize("variant, muscle", _params("lengths", muscles=MUSCLES))
def test_lengths_match_opensim(variant, muscle):
    ref = _in_range(_lengths(variant))
    lengths, _ = _myodyn_at(variant, muscle, ref["elbow_flexion"])
    err = np.abs(lengths - ref[f"/forceset/{muscle}|length"].to_numpy())
    assert err.max() <= TOL_LENGTH, f"{variant} {muscle}: length differs by up to {err.max():.3g} m"


@pytest.mark.parametrize("variant, muscle", _params("moment_arms", muscles=MUSCLES))
def test_moment_arms_match_opensim(variant, muscle):
    ref = _in_range(_lengths(variant))
    knots = SPLINE_END_KNOTS.get((variant, muscle), [])
    ref = ref[~ref["elbow_flexion"].isin(knots)]
    _, arms = _myodyn_at(variant, muscle, ref["elbow_flexion"])
    err = np.abs(arms - ref[f"/forceset/{muscle}|moment_arm_elbow_flexion"].to_numpy())
    assert err.max() <= TOL_LENGTH, f"{variant} {muscle}: moment arm differs by up to {err.max():.3g} m"


@pytest.mark.parametrize("variant, muscle", [
    pytest.param(v, m, marks=_mark(v, "spline_end_knot"), id=f"{v}-{m}") for (v, m) in SPLINE_END_KNOTS])
def test_moment_arm_at_spline_end_knot_matches_opensim(variant, muscle):
    ref = _lengths(variant)
    ref = ref[ref["elbow_flexion"].isin(SPLINE_END_KNOTS[(variant, muscle)])]
    assert len(ref)
    lengths, arms = _myodyn_at(variant, muscle, ref["elbow_flexion"])
    assert np.max(np.abs(lengths - ref[f"/forceset/{muscle}|length"].to_numpy())) <= TOL_LENGTH
    err = np.abs(arms - ref[f"/forceset/{muscle}|moment_arm_elbow_flexion"].to_numpy())
    assert err.max() <= TOL_LENGTH, f"moment arm differs by {err.max():.3g} m"


@pytest.mark.parametrize("variant", _params("outside_range"))
def test_outside_coordinate_range_matches_opensim(variant):
    """-5 and 155 deg: outside elbow_flexion's range 0..150 deg (clamped false, so reachable).

    OpenSim evaluates a MovingPathPoint's functions at the coordinate limited to its range, so the
    point stops moving there; myodyn does the same and its moment arm is -dl/dq of that length.
    OpenSim's computeMomentArm there still uses the function's slope (it is not -dl/dq of its own
    getLength), so the moment arms are compared with OpenSim's central difference of its lengths."""
    ref = _lengths(variant)
    ref = ref[(ref["elbow_flexion"] < RANGE[0]) | (ref["elbow_flexion"] > RANGE[1])]
    assert len(ref) == 2
    for m in MUSCLES:
        lengths, arms = _myodyn_at(variant, m, ref["elbow_flexion"])
        dl = np.abs(lengths - ref[f"/forceset/{m}|length"].to_numpy()).max()
        dr = np.abs(arms - ref[f"/forceset/{m}|fd_moment_arm_elbow_flexion"].to_numpy()).max()
        assert dl <= TOL_LENGTH and dr <= TOL_FD_MOMENT_ARM, \
            f"{m}: length differs by {dl:.3g} m, moment arm by {dr:.3g} m"


# -- forward simulation --------------------------------------------------------------------------
@pytest.mark.parametrize("variant", _params("forward"))
def test_forward_simulation_matches_opensim(variant):
    ref = pd.read_csv(REF / f"{variant}.forward.csv")
    model = _load(variant)
    r = myodyn.simulate(model, EXCITATION, t_end=1.0, initial={"elbow_flexion": math.radians(60)},
                        output_dt=0.01, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(r.time, ref["time"], atol=1e-9)
    q_err = np.degrees(np.max(np.abs(r[Q] - ref[Q])))
    assert q_err <= TOL_ANGLE_DEG, f"elbow angle differs by {q_err:.3g} deg"
    for m in model.muscles:
        col = f"/forceset/{m.name}|tendon_force"
        f_err = np.max(np.abs(r[col] - ref[col]))
        assert f_err <= TOL_FORCE * m.max_isometric_force, f"{m.name} tendon force differs by {f_err:.3g} N"


def test_forward_references_move():
    """The trajectories are not trivial: the elbow moves (except when locked)."""
    for variant in ("conditional", "moving_pwl", "weld_offsets", "customjoint", "spring"):
        assert np.degrees(np.ptp(pd.read_csv(REF / f"{variant}.forward.csv")[Q])) > 20, variant
    # the conditional variant crosses the via point's upper edge (1.6 rad) during the simulation
    q = pd.read_csv(REF / "conditional.forward.csv")[Q]
    assert q.min() < 1.6 < q.max()


# -- imported properties ---------------------------------------------------------------------------
@pytest.mark.parametrize("variant", _params("coordinate"))
def test_coordinate_properties_match_opensim(variant):
    ref = pd.read_csv(REF / "coordinates.csv")
    row = ref[ref["variant"] == variant].iloc[0]
    c = {c.name: c for c in _load(variant).skeleton.coordinates}[row["coordinate"]]
    assert c.default_value == pytest.approx(row["default_value"], abs=1e-15)
    assert tuple(c.range) == pytest.approx((row["range_min"], row["range_max"]), abs=1e-15)
    assert bool(c.clamped) == bool(row["clamped"])
    assert bool(c.locked) == bool(row["locked"])


@pytest.mark.parametrize("variant", _params("muscles"))
def test_muscle_properties_match_opensim(variant):
    ref = pd.read_csv(REF / "muscles.csv")
    muscles = {m.name: m for m in _load(variant).muscles}
    for _, row in ref[ref["variant"] == variant].iterrows():
        m = muscles[row["muscle"]]
        for key in ("max_isometric_force", "optimal_fiber_length", "tendon_slack_length",
                    "pennation_angle_at_optimal", "max_contraction_velocity"):
            assert getattr(m, key) == pytest.approx(row[key], rel=1e-15), (m.name, key)
        for key in ("activation_time_constant", "deactivation_time_constant", "minimum_activation"):
            assert getattr(m.activation, key) == pytest.approx(row[key], rel=1e-15), (m.name, key)


def test_variant_structure():
    """What the importer builds from the variants (beyond the numbers)."""
    from myodyn.forces import SpringGeneralizedForce
    from myodyn.geometry import ConditionalPathPoint, MovingPathPoint

    via = _load("conditional").muscles[0].path.points[1]
    assert isinstance(via, ConditionalPathPoint)
    assert (via.name, via.body, via.coordinate, tuple(via.range)) == ("flexor_via", "forearm", "elbow_flexion", (0.6, 1.6))
    ins = {m.name: m for m in _load("moving").muscles}["extensor"].path.points[-1]
    assert isinstance(ins, MovingPathPoint) and ins.coordinates == ("elbow_flexion",) * 3
    weld = _load("weld_offsets")
    assert [b.name for b in weld.skeleton.bodies] == ["forearm"]           # base is welded into ground
    assert {p.body for m in weld.muscles for p in m.path.points} == {"ground", "forearm"}
    spring = [f for f in _load("spring").passive_forces if isinstance(f, SpringGeneralizedForce)]
    assert [(f.name, f.coordinate, f.stiffness, f.rest_length, f.viscosity) for f in spring] == \
        [("elbow_spring", "elbow_flexion", 3.0, 1.2, 0.1)]


# -- unsupported elements -----------------------------------------------------------------------------
INVALID = [
    ("invalid_expression_force", "ExpressionBasedCoordinateForce", "elbow_expr"),
    ("invalid_ball_joint", "BallJoint", "elbow"),
    ("invalid_customjoint_translation", "TransformAxis", "translation1"),
    ("invalid_polynomial_function", "PolynomialFunction", None),
]


def _line_of(path, tag, name):
    start = f'<{tag} name="{name}"' if name else f"<{tag}>"
    lines = [i for i, text in enumerate(path.read_text().splitlines(), 1) if text.strip().startswith(start)]
    assert len(lines) == 1, (path.name, start, lines)
    return lines[0]


@pytest.mark.parametrize("variant, tag, name", [
    pytest.param(*case, marks=_mark(case[0], "error"), id=case[0]) for case in INVALID])
def test_unsupported_element_names_type_name_and_line(variant, tag, name):
    path = REF / f"{variant}.osim"
    line = _line_of(path, tag, name)
    expected = rf"{re.escape(path.name)}: line {line}: {tag}" + (rf" '{name}'" if name else "") + ":"
    with pytest.raises(ModelError, match=expected):
        myodyn.load(path)


# -- the shared elbow models -------------------------------------------------------------------------
SHARED = ["Thelen2003Muscle", "DeGrooteFregly2016Muscle", "RigidTendonMuscle", "Millard2012EquilibriumMuscle"]


def _shared(cls):
    path = MODELS / f"elbow1dof_{cls}.osim"
    return path, myodyn.load(path)


@pytest.mark.parametrize("cls", SHARED)
def test_shared_models_load_with_the_files_parameters(cls):
    path, model = _shared(cls)
    forces = ET.parse(path).getroot().find("Model/ForceSet/objects")
    file_muscles = [el for el in forces if el.tag == cls]
    assert model.muscle_names == [el.get("name") for el in file_muscles]
    for el, m in zip(file_muscles, model.muscles):
        for key in ("max_isometric_force", "optimal_fiber_length", "tendon_slack_length",
                    "pennation_angle_at_optimal", "max_contraction_velocity"):
            assert getattr(m, key) == float(el.findtext(key)), (m.name, key)
        for key in ("activation_time_constant", "deactivation_time_constant"):
            if cls == "RigidTendonMuscle":       # no activation dynamics: excitation is activation
                assert not getattr(m.activation, "parameters", ())
            else:
                assert getattr(m.activation, key) == float(el.findtext(key)), (m.name, key)
    c = model.skeleton.coordinates[0]
    assert (c.name, tuple(c.range), c.clamped, c.locked) == ("elbow_flexion", (0.0, 2.6179938779914944), False, False)


def test_coordinate_limit_force_converts_per_degree_to_si():
    _, model = _shared("Thelen2003Muscle")
    (limit,) = [f for f in model.passive_forces if f.name == "elbow_limit"]
    assert limit.coordinate == "elbow_flexion"
    assert limit.upper_stiffness == pytest.approx(286.4788975654116, rel=1e-15)     # 5 N m/deg
    assert limit.lower_stiffness == pytest.approx(286.4788975654116, rel=1e-15)
    assert limit.upper_limit == pytest.approx(math.radians(140), rel=1e-15)
    assert limit.lower_limit == pytest.approx(math.radians(5), rel=1e-15)
    assert limit.transition == pytest.approx(math.radians(5), rel=1e-15)
    assert limit.damping == pytest.approx(0.05 * 180 / math.pi, rel=1e-15)          # 0.05 N m s/deg


def test_a_chain_of_joints_loads():
    """invalid_chain.osim (a wrist joint on the forearm) was outside the one-segment subset; chains
    of pin joints are supported now: it loads with both coordinates, parents first."""
    model = _load("invalid_chain")
    assert model.coordinate_names == ["elbow_flexion", "wrist_flexion"]
    assert [j.parent for j in model.skeleton.joints] == ["ground", "forearm"]


def _arm26_path():
    p = myodyn.models.DIR / "arm26.osim"
    return p


def test_arm26_loads_all_six_muscles():
    """OpenSim's Arm26 loads whole: TRIlong's three PathWraps (a cylinder, an ellipsoid and a cylinder over
    the whole path, iterated against each other as OpenSim does) included."""
    model = myodyn.load(_arm26_path())
    assert model.muscle_names == ["TRIlong", "TRIlat", "TRImed", "BIClong", "BICshort", "BRA"]
    assert not model.omitted
    path = {m.name: m.path for m in model.muscles}["TRIlong"]
    assert [(type(c).__name__, c.name, c.body, c.quadrant, r) for c, r in path.wraps] == [
        ("WrapCylinder", "TRI", "r_humerus", "all", (-1, -1)),
        ("WrapEllipsoid", "TRIlonghh", "r_humerus", "z", (-1, -1)),
        ("WrapCylinder", "TRIlongglen", "ground", "x", (-1, -1))]       # base is welded to ground
    assert path.wrap_set_size == 3 and path.inactive_wraps == ()
    model = myodyn.load(_arm26_path(), skip_unsupported=True)      # nothing to skip
    assert len(model.muscle_names) == 6 and not model.omitted
    (wrap, rng), = {m.name: m.path.wraps for m in model.muscles}["BIClong"]
    assert (type(wrap).__name__, wrap.name, wrap.quadrant, rng) == ("WrapEllipsoid", "BIClonghh", "-y", (2, 3))
    assert wrap.dimensions == pytest.approx((0.025, 0.02, 0.02))
    axes = {j.name: j.axis for j in model.skeleton.joints}          # the tilted axes, normalised
    assert axes["r_shoulder"] == pytest.approx((-0.05889802, 0.0023, 0.99826136), abs=1e-8)
    assert axes["r_elbow"] == pytest.approx((0.04940001, 0.03660001, 0.99810825), abs=1e-8)
    assert not model.skeleton.is_planar

#!/usr/bin/env python3
"""Variants of elbow1dof_Thelen2003Muscle.osim whose muscles wrap over WrapCylinders, and OpenSim 4.6's answers.

    /work/venv/bin/python tests/reference/make_wrap_variants.py [--base MODEL.osim] [--out DIR]

Imports opensim, numpy, pandas and xml only (never myodyn or casadi: the opensim wheel's bundled
CasADi cannot share a process with the casadi wheel, see docs/opensim-formulas.md section 6); the
XML helpers come from make_osim_variants.py.

Writes into tests/reference/osim/ (default), for each valid variant NAME (the w_* functions):

* wrap_NAME.osim: the base model (display elements removed) with WrapCylinders in the
  WrapObjectSet of Ground, the forearm or a forearm PhysicalOffsetFrame, used through PathWraps;
* wrap_NAME.lengths.csv: per muscle at ANGLES (0..150 deg every 5 deg, and -5, 155 deg outside the
  coordinate's range): Muscle.getLength, Muscle.computeMomentArm, the central difference
  -dl/dq (h = 1e-6 rad) and the number of points of GeometryPath.getCurrentPath (2 more per
  wrap that wraps);
* wrap_NAME.forward.csv for the variants in FORWARD: 1 s forward simulation (Manager, integrator
  accuracy 1e-9, reported every 10 ms), constant excitations EXCITATION through a
  PrescribedController, from elbow_flexion 60 deg at rest, activation = excitation,
  equilibrateMuscles: angle, speed, tendon forces and current path sizes;

and wrap_invalid_*.osim: models OpenSim loads but myodyn refuses (INVALID lists the element the
error must name). Every file is loaded by OpenSim (initSystem) and checked to contain the wrap
objects and path wraps intended. OpenSim runs without a visualizer, as in a script: with one wrap
object on a path and no visualizer WrapCylinder does not iterate its tangent points.
"""
import argparse
import math
import sys
from pathlib import Path

import opensim as osim
import pandas as pd

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from make_osim_variants import (BASE, COORD, DT, EXCITATION, Q0, T_END, ACCURACY, base_model, el,  # noqa: E402
                                force, model_el, moving_point, points, replace, write)

ANGLES = [math.radians(a) for a in [-5] + list(range(0, 151, 5)) + [155]]
FORWARD = ("ground_neg_x", "forearm")


# -- XML helpers ---------------------------------------------------------------------------------
def cylinder(name, translation=(0.0, 0.0, 0.0), rotation=(0.0, 0.0, 0.0), radius=0.02, length=0.1,
             quadrant="all", active=None):
    values = dict(xyz_body_rotation=rotation, translation=translation, quadrant=quadrant, radius=repr(radius),
                  length=repr(length))
    if active is not None:
        values = dict(active=active, **values)
    return el("WrapCylinder", name, **values)


def add_wrap_objects(owner, *objects):
    """Append a WrapObjectSet to a Ground, Body or PhysicalOffsetFrame element."""
    owner.append(el("WrapObjectSet", "wrapobjectset", children=[el("objects", children=list(objects))]))


def ground(root):
    return model_el(root).find("Ground")


def forearm(root):
    return model_el(root).find("BodySet/objects/Body[@name='forearm']")


def path_wraps(root, muscle, *wraps):
    """wraps: (PathWrap name, wrap object, range (2,)) in order."""
    gp = force(root, muscle).find("GeometryPath")
    gp.append(el("PathWrapSet", children=[el("objects", children=[
        el("PathWrap", n, wrap_object=obj, method="hybrid", range=" ".join(str(int(v)) for v in rng))
        for n, obj, rng in wraps])]))


def set_location(root, muscle, index, location):
    points(root, muscle)[index].find("location").text = " ".join(repr(float(v)) for v in location)


def via(name, frame, location):
    return el("PathPoint", name, socket_parent_frame=frame, location=location)


# -- valid variants ------------------------------------------------------------------------------
# The extensor runs from (-0.28, -0.02) in ground to (-0.03, -0.01) on the forearm; a cylinder of
# radius 0.02 m at the elbow centre meets its straight line from about 100 deg of flexion on.
def w_ground_all(root):
    """A ground cylinder at the elbow centre, axis z, R 0.02 m, quadrant all; the extensor wraps."""
    add_wrap_objects(ground(root), cylinder("elbow_cyl"))
    path_wraps(root, "extensor", ("extensor_wrap", "elbow_cyl", (-1, -1)))
    return {"extensor": ["WrapCylinder"]}


def w_ground_neg_y(root):
    """Quadrant -y (the extensor's side): wraps where the line meets the cylinder, the -y way round."""
    add_wrap_objects(ground(root), cylinder("elbow_cyl", quadrant="-y"))
    path_wraps(root, "extensor", ("extensor_wrap", "elbow_cyl", (-1, -1)))
    return {"extensor": ["WrapCylinder"]}


def w_ground_x(root):
    """Quadrant x: both extensor points on the inactive side (x < 0) up to ~72 deg, so the path wraps the
    long way round the +x side there; beyond, the quadrant rule (sides differ, closest point inactive)."""
    add_wrap_objects(ground(root), cylinder("elbow_cyl", quadrant="x", radius=0.015))
    path_wraps(root, "extensor", ("extensor_wrap", "elbow_cyl", (-1, -1)))
    return {"extensor": ["WrapCylinder"]}


def w_ground_y(root):
    """Quadrant +y for the extensor (both points always at y < 0: always wrapped, round the +y side), and an
    offset, rotated ground cylinder for the flexor (quadrant -x)."""
    add_wrap_objects(ground(root), cylinder("elbow_cyl", quadrant="+y", radius=0.012),
                     cylinder("flexor_cyl", translation=(0.004, 0.006, 0.0), rotation=(0.0, 0.0, 0.7), radius=0.016,
                              quadrant="-x"))
    path_wraps(root, "extensor", ("extensor_wrap", "elbow_cyl", (-1, -1)))
    path_wraps(root, "flexor", ("flexor_wrap", "flexor_cyl", (-1, -1)))
    return {"extensor": ["WrapCylinder"], "flexor": ["WrapCylinder"]}


def w_ground_neg_x(root):
    """A ground cylinder below the elbow centre (0, -0.016), R 0.015 m, quadrant -x: the extensor's line
    meets it from about 81 deg on (a tangent onset: length and moment arm continuous)."""
    add_wrap_objects(ground(root), cylinder("elbow_cyl", translation=(0.0, -0.016, 0.0), radius=0.015, quadrant="-x"))
    path_wraps(root, "extensor", ("extensor_wrap", "elbow_cyl", (-1, -1)))
    return {"extensor": ["WrapCylinder"]}


def w_forearm(root):
    """A forearm cylinder behind the elbow (-0.015, -0.008), R 0.015 m, its frame rotated 0.4 rad about z
    (the quadrant turns with the forearm), quadrant x: the extensor wraps by the quadrant rule below about
    88 deg and meets it above; and a cylinder in the forearm's PhysicalOffsetFrame forearm_geom (rotated
    -90 deg) for the flexor, quadrant all, met below about 20 deg."""
    add_wrap_objects(forearm(root), cylinder("forearm_cyl", translation=(-0.015, -0.008, 0.0), rotation=(0.0, 0.0, 0.4),
                                             radius=0.015, quadrant="x"))
    frame = forearm(root).find("components/PhysicalOffsetFrame[@name='forearm_geom']")
    add_wrap_objects(frame, cylinder("geom_cyl", translation=(-0.01, -0.13, 0.0), radius=0.008, quadrant="all"))
    path_wraps(root, "extensor", ("extensor_wrap", "forearm_cyl", (-1, -1)))
    path_wraps(root, "flexor", ("flexor_wrap", "geom_cyl", (-1, -1)))
    return {"extensor": ["WrapCylinder"], "flexor": ["WrapCylinder"]}


def w_helix(root):
    """Path points at different z (extensor origin z 0.015, insertion z -0.01) over a ground cylinder at
    z 0.004: a helical wrap, OpenSim's tangent points slid onto the plane through the points and the apex."""
    add_wrap_objects(ground(root), cylinder("elbow_cyl", translation=(0.0, 0.0, 0.004)))
    set_location(root, "extensor", 0, (-0.28, -0.02, 0.015))
    set_location(root, "extensor", 1, (-0.03, -0.01, -0.01))
    path_wraps(root, "extensor", ("extensor_wrap", "elbow_cyl", (-1, -1)))
    return {"extensor": ["WrapCylinder"]}


def w_tilted(root):
    """A ground cylinder in a general orientation (xyz_body_rotation 0.35 -0.25 0.6), quadrant -y."""
    add_wrap_objects(ground(root), cylinder("elbow_cyl", translation=(0.002, -0.001, 0.003), rotation=(0.35, -0.25, 0.6),
                                            radius=0.018, length=0.2, quadrant="-y"))
    path_wraps(root, "extensor", ("extensor_wrap", "elbow_cyl", (-1, -1)))
    return {"extensor": ["WrapCylinder"]}


def w_via_neg_y(root):
    """A ground via point in the extensor (3 points), range -1 -1: only the second segment meets the cylinder."""
    points(root, "extensor").insert(1, via("extensor_via", "/ground", (-0.06, -0.034, 0.0)))
    add_wrap_objects(ground(root), cylinder("elbow_cyl", quadrant="-y"))
    path_wraps(root, "extensor", ("extensor_wrap", "elbow_cyl", (-1, -1)))
    return {"extensor": ["WrapCylinder"]}


def w_via_y(root):
    """The 3-point extensor with quadrant +y: both segments have both points on the inactive side, so both
    are 'wrapped' and OpenSim keeps the one whose length grows least."""
    points(root, "extensor").insert(1, via("extensor_via", "/ground", (-0.06, -0.034, 0.0)))
    add_wrap_objects(ground(root), cylinder("elbow_cyl", quadrant="y", radius=0.01))
    path_wraps(root, "extensor", ("extensor_wrap", "elbow_cyl", (-1, -1)))
    return {"extensor": ["WrapCylinder"]}


def w_via_range(root):
    """The 3-point extensor, quadrant +y, the PathWrap's range 1 2: only the first segment may wrap."""
    points(root, "extensor").insert(1, via("extensor_via", "/ground", (-0.06, -0.034, 0.0)))
    add_wrap_objects(ground(root), cylinder("elbow_cyl", quadrant="y", radius=0.01))
    path_wraps(root, "extensor", ("extensor_wrap", "elbow_cyl", (1, 2)))
    return {"extensor": ["WrapCylinder"]}


def w_conditional(root):
    """A ConditionalPathPoint on the forearm in the extensor, active for elbow_flexion in [0.6, 1.6] rad,
    and the cylinder (quadrant all) over the whole path."""
    points(root, "extensor").insert(1, el("ConditionalPathPoint", "extensor_via", socket_parent_frame="/bodyset/forearm",
                                          location=(-0.05, -0.03, 0.0), socket_coordinate=COORD, range=(0.6, 1.6)))
    add_wrap_objects(ground(root), cylinder("elbow_cyl", quadrant="all"))
    path_wraps(root, "extensor", ("extensor_wrap", "elbow_cyl", (-1, -1)))
    return {"extensor": ["WrapCylinder"]}


def w_moving(root):
    """The extensor's insertion a MovingPathPoint (x LinearFunction, y SimmSpline of elbow_flexion, z 0) over
    the ground cylinder, quadrant -y."""
    pts = points(root, "extensor")
    replace(pts, pts.find("PathPoint[@name='extensor_p2']"), moving_point(
        "extensor_p2", el("LinearFunction", coefficients=(0.004, -0.034)),
        el("SimmSpline", x=(0.0, 0.5, 1.0, 1.5, 2.0, 2.7), y=(-0.01, -0.012, -0.015, -0.016, -0.014, -0.011)),
        el("Constant", value="0")))
    add_wrap_objects(ground(root), cylinder("elbow_cyl", quadrant="-y"))
    path_wraps(root, "extensor", ("extensor_wrap", "elbow_cyl", (-1, -1)))
    return {"extensor": ["WrapCylinder"]}


def w_two(root):
    """Two cylinders on the 3-point extensor with ranges that share no segment: 1 2 (a ground cylinder under
    the first segment, quadrant +y) and 2 3 (at the elbow, quadrant -y); a third PathWrap whose cylinder is
    inactive (active false) is skipped."""
    points(root, "extensor").insert(1, via("extensor_via", "/ground", (-0.06, -0.034, 0.0)))
    add_wrap_objects(ground(root), cylinder("upper_cyl", translation=(-0.17, -0.021, 0.0), radius=0.008, quadrant="+y"),
                     cylinder("elbow_cyl", quadrant="-y"), cylinder("off_cyl", radius=0.05, active="false"))
    path_wraps(root, "extensor", ("upper_wrap", "upper_cyl", (1, 2)), ("elbow_wrap", "elbow_cyl", (2, 3)),
               ("off_wrap", "off_cyl", (-1, -1)))
    return {"extensor": ["WrapCylinder", "WrapCylinder", "WrapCylinder"]}


def w_ellipsoid(root):
    """The extensor over an ellipsoid on the forearm (semi-axes 0.02 0.03 0.04 m, quadrant -y; method
    hybrid), the whole path."""
    add_wrap_objects(forearm(root), el("WrapEllipsoid", "elbow_ellipsoid", xyz_body_rotation=(0.0, 0.0, 0.0),
                                       translation=(0.0, 0.0, 0.0), quadrant="-y", dimensions=(0.02, 0.03, 0.04)))
    path_wraps(root, "extensor", ("extensor_wrap", "elbow_ellipsoid", (-1, -1)))
    return {"extensor": ["WrapEllipsoid"]}


# -- several wraps over the same segments (OpenSim iterates them against each other) ------------------
def w_shared(root):
    """Two ground cylinders over the extensor's only segment: elbow_cyl (quadrant -y) and second_cyl (R 0.01 m
    at (-0.1, -0.02), quadrant all, met by the line): each wraps a segment that ends at the other's tangent
    point."""
    add_wrap_objects(ground(root), cylinder("elbow_cyl", quadrant="-y"), cylinder("second_cyl", radius=0.01,
                                                                                   translation=(-0.1, -0.02, 0.0)))
    path_wraps(root, "extensor", ("extensor_wrap", "elbow_cyl", (-1, -1)), ("second_wrap", "second_cyl", (-1, -1)))
    return {"extensor": ["WrapCylinder", "WrapCylinder"]}


def w_cyl_ellipsoid(root):
    """A ground cylinder under the extensor's upper part (R 8 mm at (-0.15, -0.03), quadrant +y: it wraps once
    the line dips below it) and an ellipsoid at the elbow on the forearm (semi-axes 0.018 0.024 0.03 m,
    quadrant -y), both over the whole path, in that order."""
    add_wrap_objects(ground(root), cylinder("upper_cyl", translation=(-0.15, -0.03, 0.0), radius=0.008, quadrant="+y"))
    add_wrap_objects(forearm(root), el("WrapEllipsoid", "elbow_ellipsoid", xyz_body_rotation=(0.0, 0.0, 0.3),
                                       translation=(0.0, 0.0, 0.0), quadrant="all", dimensions=(0.024, 0.034, 0.03)))
    path_wraps(root, "extensor", ("upper_wrap", "upper_cyl", (-1, -1)), ("elbow_wrap", "elbow_ellipsoid", (-1, -1)))
    return {"extensor": ["WrapCylinder", "WrapEllipsoid"]}


def w_helix_two(root):
    """The helix variant's extensor (points at z 0.015 and -0.01) over the elbow cylinder (axis z, quadrant all)
    and a tilted ground cylinder above its upper part (xyz_body_rotation 0.3 0.2 0, R 0.01 m, quadrant +y):
    helical wraps, where on a path with several wraps OpenSim slides the tangent points until the helix is
    tangent to the straight segments."""
    add_wrap_objects(ground(root), cylinder("elbow_cyl", translation=(0.0, 0.0, 0.004)),
                     cylinder("upper_cyl", translation=(-0.15, -0.03, 0.005), rotation=(0.3, 0.2, 0.0), radius=0.01,
                              quadrant="+y"))
    set_location(root, "extensor", 0, (-0.28, -0.02, 0.015))
    set_location(root, "extensor", 1, (-0.03, -0.01, -0.01))
    path_wraps(root, "extensor", ("elbow_wrap", "elbow_cyl", (-1, -1)), ("upper_wrap", "upper_cyl", (-1, -1)))
    return {"extensor": ["WrapCylinder", "WrapCylinder"]}


def w_via_shared(root):
    """The 3-point extensor (a ground via point) with a forearm ellipsoid (quadrant -y) and the elbow cylinder
    (quadrant -y, R 0.012 m) over the whole path, and a third PathWrap over an inactive cylinder."""
    points(root, "extensor").insert(1, via("extensor_via", "/ground", (-0.06, -0.022, 0.0)))
    add_wrap_objects(forearm(root), el("WrapEllipsoid", "elbow_ellipsoid", xyz_body_rotation=(0.0, 0.0, 0.0),
                                       translation=(0.0, 0.0, 0.0), quadrant="-y", dimensions=(0.025, 0.03, 0.03)))
    add_wrap_objects(ground(root), cylinder("elbow_cyl", translation=(-0.1, -0.018, 0.0), radius=0.008, quadrant="-y"),
                     cylinder("off_cyl", radius=0.05, active="false"))
    path_wraps(root, "extensor", ("off_wrap", "off_cyl", (-1, -1)), ("ellipsoid_wrap", "elbow_ellipsoid", (-1, -1)),
               ("cylinder_wrap", "elbow_cyl", (-1, -1)))
    return {"extensor": ["WrapCylinder", "WrapEllipsoid", "WrapCylinder"]}


def w_conditional_stop(root):
    """The extensor through a ConditionalPathPoint on the forearm (active for elbow_flexion in [0.6, 1.6] rad)
    with three PathWraps: the elbow cylinder (-1 -1), a cylinder with range 2 2 (the conditional point alone)
    and a ground cylinder under the upper part (-1 -1, quadrant +y). While the conditional point is off the
    second range has no active point and OpenSim stops wrapping there (applyWrapObjects returns): the third
    wrap is then never tried."""
    points(root, "extensor").insert(1, el("ConditionalPathPoint", "extensor_via", socket_parent_frame="/bodyset/forearm",
                                          location=(-0.05, -0.03, 0.0), socket_coordinate=COORD, range=(0.6, 1.6)))
    add_wrap_objects(ground(root), cylinder("elbow_cyl", quadrant="all"),
                     cylinder("via_cyl", translation=(0.0, -0.3, 0.0), radius=0.01),
                     cylinder("upper_cyl", translation=(-0.15, -0.024, 0.0), radius=0.008, quadrant="+y"))
    path_wraps(root, "extensor", ("elbow_wrap", "elbow_cyl", (-1, -1)), ("via_wrap", "via_cyl", (2, 2)),
               ("upper_wrap", "upper_cyl", (-1, -1)))
    return {"extensor": ["WrapCylinder", "WrapCylinder", "WrapCylinder"]}


def w_swap(root):
    """OpenSim's order swap: a ground via point (-0.172, -0.052), a first cylinder (R 29.3 mm, quadrant -x,
    range 1 2) and a second one containing the insertion near 0 deg (R 18.3 mm at (-0.0241, -0.0066),
    quadrant y, range -1 -1). At 0 deg the first wrap's only segment does not wrap in the first pass
    (noWrap) and the second's last segment has a point inside it (insideRadius): the two swap places for
    the later passes, which changes the path (long wraps; 0.695 m against 0.634 m without the swap)."""
    points(root, "extensor").insert(1, via("extensor_via", "/ground", (-0.172, -0.052, 0.0)))
    add_wrap_objects(ground(root), cylinder("first_cyl", translation=(-0.039, 0.0029, 0.0), radius=0.0293, quadrant="-x"),
                     cylinder("second_cyl", translation=(-0.0241, -0.0066, 0.0), radius=0.0183, quadrant="y"))
    path_wraps(root, "extensor", ("first_wrap", "first_cyl", (1, 2)), ("second_wrap", "second_cyl", (-1, -1)))
    return {"extensor": ["WrapCylinder", "WrapCylinder"]}


VALID = {"ground_all": w_ground_all, "ground_neg_y": w_ground_neg_y, "ground_neg_x": w_ground_neg_x, "ground_x": w_ground_x, "ground_y": w_ground_y,
         "forearm": w_forearm, "helix": w_helix, "tilted": w_tilted, "via_neg_y": w_via_neg_y, "via_y": w_via_y,
         "via_range": w_via_range, "conditional": w_conditional, "moving": w_moving, "two": w_two,
         "ellipsoid": w_ellipsoid, "shared": w_shared, "cyl_ellipsoid": w_cyl_ellipsoid, "helix_two": w_helix_two,
         "via_shared": w_via_shared, "conditional_stop": w_conditional_stop,
         "swap": w_swap}


# -- invalid variants (OpenSim loads them; myodyn must refuse them, naming the element) ----------------
def i_sphere(root):
    add_wrap_objects(ground(root), el("WrapSphere", "elbow_sphere", xyz_body_rotation=(0.0, 0.0, 0.0),
                                      translation=(0.0, 0.0, 0.0), quadrant="all", radius="0.02"))
    path_wraps(root, "extensor", ("extensor_wrap", "elbow_sphere", (-1, -1)))
    return ("WrapSphere", "elbow_sphere")


def i_torus(root):
    add_wrap_objects(ground(root), el("WrapTorus", "elbow_torus", xyz_body_rotation=(0.0, 0.0, 0.0),
                                      translation=(0.0, 0.0, 0.0), quadrant="all", inner_radius="0.01",
                                      outer_radius="0.05"))
    path_wraps(root, "flexor", ("flexor_wrap", "elbow_torus", (-1, -1)))
    return ("WrapTorus", "elbow_torus")


INVALID = {"invalid_sphere": i_sphere, "invalid_torus": i_torus}


# -- OpenSim -------------------------------------------------------------------------------------
def check_loaded(path, expect):
    model = osim.Model(str(path))
    model.initSystem()
    for muscle in ("flexor", "extensor"):
        pws = model.getMuscles().get(muscle).getGeometryPath().getWrapSet()
        got = [pws.get(i).getWrapObject().getConcreteClassName() for i in range(pws.getSize())]
        assert got == expect.get(muscle, []), (path.name, muscle, got)


def _path_size(model, s, name):
    return osim.GeometryPath.safeDownCast(model.getMuscles().get(name).getGeometryPath()).getCurrentPath(s).getSize()


def lengths(path):
    model = osim.Model(str(path))
    s = model.initSystem()
    c = model.getCoordinateSet().get("elbow_flexion")
    muscles = model.getMuscles()
    names = [muscles.get(i).getName() for i in range(muscles.getSize())]

    def length(m, q):
        c.setValue(s, q)
        model.realizePosition(s)
        return muscles.get(m).getLength(s)

    rows, h = [], 1e-6
    for q in ANGLES:
        r = {"elbow_flexion": q}
        for n in names:
            r[f"/forceset/{n}|length"] = length(n, q)
            r[f"/forceset/{n}|moment_arm_elbow_flexion"] = muscles.get(n).computeMomentArm(s, c)
            r[f"/forceset/{n}|path_points"] = _path_size(model, s, n)
            r[f"/forceset/{n}|fd_moment_arm_elbow_flexion"] = -(length(n, q + h) - length(n, q - h)) / (2 * h)
        rows.append(r)
    return pd.DataFrame(rows)


def forward(path):
    model = osim.Model(str(path))
    muscles = model.updMuscles()
    ctrl = osim.PrescribedController()
    for i in range(muscles.getSize()):
        ctrl.addActuator(muscles.get(i))
    for n, u in EXCITATION.items():
        ctrl.prescribeControlForActuator(n, osim.Constant(u))
    model.addController(ctrl)
    s = model.initSystem()
    c = model.getCoordinateSet().get("elbow_flexion")
    c.setValue(s, Q0)
    for n, u in EXCITATION.items():
        muscles.get(n).setActivation(s, u)
    model.equilibrateMuscles(s)
    path_q = "/jointset/elbow/elbow_flexion"

    def row(st):
        model.realizeDynamics(st)
        r = {"time": round(st.getTime(), 9), f"{path_q}/value": c.getValue(st), f"{path_q}/speed": c.getSpeedValue(st)}
        for n in EXCITATION:
            r[f"/forceset/{n}|tendon_force"] = model.getMuscles().get(n).getTendonForce(st)
            r[f"/forceset/{n}|path_points"] = _path_size(model, st, n)
        return r

    mgr = osim.Manager(model)
    mgr.setIntegratorAccuracy(ACCURACY)
    mgr.initialize(s)
    rows = [row(s)]
    for k in range(1, int(round(T_END / DT)) + 1):
        rows.append(row(mgr.integrate(k * DT)))
    return pd.DataFrame(rows)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--base", default=str(BASE))
    ap.add_argument("--out", default=str(HERE / "osim"))
    ap.add_argument("--only", nargs="*", help="variant names to write (default: all)")
    a = ap.parse_args(argv)
    osim.Logger.setLevelString("error")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    for name, make in VALID.items():
        if a.only and name not in a.only:
            continue
        root = base_model(a.base)
        model_el(root).set("name", f"elbow1dof_wrap_{name}")
        expect = make(root)
        path = out / f"wrap_{name}.osim"
        write(root, path)
        check_loaded(path, expect)
        lengths(path).to_csv(out / f"wrap_{name}.lengths.csv", index=False, float_format="%.17g")
        if name in FORWARD:
            forward(path).to_csv(out / f"wrap_{name}.forward.csv", index=False, float_format="%.15g")
        print(f"{path.name}: written")
    for name, make in INVALID.items():
        if a.only and name not in a.only:
            continue
        root = base_model(a.base)
        model_el(root).set("name", f"elbow1dof_wrap_{name}")
        tag, el_name = make(root)
        path = out / f"wrap_{name}.osim"
        write(root, path)
        osim.Model(str(path)).initSystem()
        print(f"{path.name}: OpenSim loads it; myodyn must name {tag} {el_name or ''}")


if __name__ == "__main__":
    main()

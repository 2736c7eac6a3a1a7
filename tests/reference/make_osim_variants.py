#!/usr/bin/env python3
"""Variants of elbow1dof_Thelen2003Muscle.osim that exercise the .osim importer, and OpenSim 4.6's answers.

    /work/venv/bin/python tests/reference/make_osim_variants.py [--base MODEL.osim] [--out DIR]

Imports opensim, numpy, pandas and xml only (never myodyn or casadi: the opensim wheel's bundled
CasADi cannot share a process with the casadi wheel, see docs/opensim-formulas.md section 6).

Writes into tests/reference/osim/ (default):

* NAME.osim, valid variants (the base model with comments and display-only elements removed):
  conditional, moving, moving_pwl, weld_offsets, customjoint, customjoint_legacy, spring, locked
  (see the v_* functions);
* NAME.lengths.csv: per muscle, musculotendon length (Muscle.getLength), moment arm
  (Muscle.computeMomentArm) and, as a check of the latter, the central difference -dl/dq
  (h = 1e-6 rad) at ANGLES (0..150 deg, both sides of the conditional point's range edges, and
  -5 and 155 deg, outside the coordinate's range);
  the coordinate is unlocked in the state for this sweep (locked variant);
* NAME.forward.csv: 1 s forward simulation (Manager, integrator accuracy 1e-9, reported every
  10 ms), constant excitations EXCITATION through a PrescribedController, from elbow_flexion
  60 deg at rest, activation = excitation, equilibrateMuscles: angle, speed and tendon forces;
* coordinates.csv, muscles.csv: per valid variant, the coordinate's and the muscles' properties as
  OpenSim holds them after loading (defaults filled in);
* invalid_*.osim: models OpenSim loads but myodyn does not support (INVALID below lists the
  element myodyn's error must name); tests/test_osim_import.py checks the messages.

Every file is loaded by OpenSim (initSystem) and checked to contain the intended components.
"""
import argparse
import copy
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import opensim as osim
import pandas as pd

HERE = Path(__file__).resolve().parent
BASE = HERE.parents[1] / "src" / "myodyn" / "models" / "elbow1dof_Thelen2003Muscle.osim"
COORD = "/jointset/elbow/elbow_flexion"
EXCITATION = {"flexor": 0.2, "extensor": 0.1}
Q0 = math.radians(60.0)
T_END, DT, ACCURACY = 1.0, 0.01, 1e-9
# conditional via point active for elbow_flexion in [0.6, 1.6] rad (34.4 .. 91.7 deg)
# (the coordinate's range is 0..150 deg; -5 and 155 deg lie outside it, where OpenSim's MovingPathPoint
# evaluates its functions at the coordinate clamped to the range)
ANGLES = [math.radians(-5), 0.0, math.radians(15), math.radians(30), 0.59, 0.61, math.radians(50),
          math.radians(70), 1.59, 1.61, math.radians(110), math.radians(130), math.radians(150), math.radians(155)]
DISPLAY = ("FrameGeometry", "attached_geometry", "Appearance", "groups")


# -- XML helpers ---------------------------------------------------------------------------------
def el(tag, name=None, children=(), **values):
    """<tag name=...> with one <key>value</key> child per keyword (in order) and then ``children``."""
    e = ET.Element(tag, {"name": name} if name else {})
    for k, v in values.items():
        ET.SubElement(e, k).text = v if isinstance(v, str) else " ".join(repr(float(x)) for x in v)
    e.extend(children)
    return e


def wrap(tag, child):
    e = ET.Element(tag)
    e.append(child)
    return e


def base_model(path):
    tree = ET.parse(path)            # comments are dropped by the default parser
    root = tree.getroot()
    for parent in list(root.iter()):
        for c in list(parent):
            if c.tag in DISPLAY:
                parent.remove(c)
    return root


def model_el(root):
    return root.find("Model")


def force(root, name):
    return model_el(root).find(f"ForceSet/objects/*[@name='{name}']")


def points(root, muscle):
    return force(root, muscle).find("GeometryPath/PathPointSet/objects")


def joint(root, name="elbow"):
    return model_el(root).find(f"JointSet/objects/*[@name='{name}']")


def frame(root, name, joint_name="elbow"):
    return joint(root, joint_name).find(f"frames/PhysicalOffsetFrame[@name='{name}']")


def offset_frame(name, parent, translation, orientation):
    return el("PhysicalOffsetFrame", name, socket_parent=parent, translation=translation, orientation=orientation)


def coordinate_el(name, default="0", range_="0 2.6179938779914944", locked="false"):
    return el("Coordinate", name, default_value=default, default_speed_value="0", range=range_,
              clamped="false", locked=locked)


def replace(parent, old, new):
    i = list(parent).index(old)
    parent.remove(old)
    parent.insert(i, new)


def body_el(name, mass, mass_center, inertia):
    return el("Body", name, mass=repr(mass), mass_center=mass_center, inertia=inertia)


def write(root, path):
    for e in root.iter():
        if e.text is not None and not e.text.strip():
            e.text = None
        e.tail = None
    ET.indent(root, "  ")
    path.write_text('<?xml version="1.0" encoding="UTF-8" ?>\n' + ET.tostring(root, encoding="unicode") + "\n")


# -- valid variants ------------------------------------------------------------------------------
def v_conditional(root):
    """(a) a via point on the forearm in the flexor's path, active for elbow_flexion in [0.6, 1.6] rad."""
    pts = points(root, "flexor")
    pts.insert(1, el("ConditionalPathPoint", "flexor_via", socket_parent_frame="/bodyset/forearm",
                     location=(0.1, 0.035, 0.0), socket_coordinate=COORD, range=(0.6, 1.6)))
    return {"flexor": ["PathPoint", "ConditionalPathPoint", "PathPoint"]}


def moving_point(name, x_fn, y_fn, z_fn):
    e = el("MovingPathPoint", name, socket_parent_frame="/bodyset/forearm", socket_x_coordinate=COORD,
           socket_y_coordinate=COORD, socket_z_coordinate=COORD)
    for axis, fn in zip("xyz", (x_fn, y_fn, z_fn)):
        e.append(wrap(f"{axis}_location", fn))
    return e


def v_moving(root):
    """(b) extensor insertion a MovingPathPoint: x LinearFunction, y SimmSpline, z Constant of elbow_flexion."""
    pts = points(root, "extensor")
    old = pts.find("PathPoint[@name='extensor_p2']")
    replace(pts, old, moving_point(
        "extensor_p2",
        el("LinearFunction", coefficients=(0.012, -0.04)),
        el("SimmSpline", x=(0.0, 0.5, 1.0, 1.5, 2.0, 2.7), y=(-0.01, -0.013, -0.018, -0.02, -0.019, -0.014)),
        el("Constant", value="0.002")))
    return {"extensor": ["PathPoint", "MovingPathPoint"]}


def v_moving_pwl(root):
    """(b') the flexor insertion a MovingPathPoint with a PiecewiseLinearFunction y (extrapolated outside
    its knots 0.3..2.3 rad), a Constant x, and z a LinearFunction."""
    pts = points(root, "flexor")
    old = pts.find("PathPoint[@name='flexor_p2']")
    replace(pts, old, moving_point(
        "flexor_p2",
        el("Constant", value="0.045"),
        el("PiecewiseLinearFunction", x=(0.3, 1.0, 1.8, 2.3), y=(0.006, 0.01, 0.016, 0.012)),
        el("LinearFunction", coefficients=(0.001, -0.001))))
    return {"flexor": ["PathPoint", "MovingPathPoint"]}


def v_weld_offsets(root):
    """(c) a 'base' body welded to ground (both weld frames offset), the elbow's parent frame an offset frame
    on base, its child frame an offset frame on the forearm, muscle origins on base (the extensor's through
    a PhysicalOffsetFrame that base owns)."""
    m = model_el(root)
    base = body_el("base", 2.0, (-0.15, 0.0, 0.0), (0.01, 0.01, 0.01, 0.0, 0.0, 0.0))
    base.insert(0, wrap("components", offset_frame("upperarm_frame", "..", (-0.1, 0.01, 0.0), (0.0, 0.0, 0.12))))
    m.find("BodySet/objects").insert(0, base)
    weld = el("WeldJoint", "base_weld", socket_parent_frame="ground_offset", socket_child_frame="base_offset",
              children=[wrap("frames", offset_frame("ground_offset", "/ground", (0.05, 0.1, 0.0), (0.0, 0.0, 0.3)))])
    weld.find("frames").append(offset_frame("base_offset", "/bodyset/base", (0.02, -0.01, 0.0), (0.0, 0.0, 0.1)))
    m.find("JointSet/objects").insert(0, weld)
    pin = joint(root)
    replace(pin.find("frames"), frame(root, "ground_offset"),
            offset_frame("base_offset", "/bodyset/base", (0.01, -0.02, 0.0), (0.0, 0.0, -0.2)))
    pin.find("socket_parent_frame").text = "base_offset"
    replace(pin.find("frames"), frame(root, "forearm_offset"),
            offset_frame("forearm_offset", "/bodyset/forearm", (-0.01, 0.005, 0.0), (0.0, 0.0, 0.15)))
    for muscle, frame_path in (("flexor", "/bodyset/base"), ("extensor", "/bodyset/base/upperarm_frame")):
        p1 = points(root, muscle)[0]
        p1.find("socket_parent_frame").text = frame_path
    points(root, "extensor")[0].find("location").text = "-0.18 -0.03 0"
    return {"flexor": ["PathPoint", "PathPoint"], "extensor": ["PathPoint", "PathPoint"], "joints": ["WeldJoint", "PinJoint"]}


def custom_joint(root, axes, legacy=False):
    pin = joint(root)
    cj = el("CustomJoint", "elbow")
    for tag in ("socket_parent_frame", "socket_child_frame", "coordinates", "frames"):
        cj.append(copy.deepcopy(pin.find(tag)))
    st = ET.SubElement(cj, "SpatialTransform")
    for name, coords, axis, fn in axes:
        if legacy:                   # <function><LinearFunction>..</LinearFunction></function>
            del fn.attrib["name"]
            fn = wrap("function", fn)
        st.append(el("TransformAxis", name, coordinates=coords, axis=axis, children=[fn]))
    replace(model_el(root).find("JointSet/objects"), pin, cj)


def constant(value=0.0):
    return el("Constant", "function", value=repr(float(value)))


def identity():
    return el("LinearFunction", "function", coefficients=(1.0, 0.0))


def standard_axes(rotation1=("elbow_flexion", (0.0, 0.0, 1.0), None), translation1=0.0):
    coords, axis, fn = rotation1
    return [("rotation1", coords, axis, fn or identity()),
            ("rotation2", "", (0.0, 0.0, 1.0) if axis[2] == 0 else (1.0, 0.0, 0.0), constant()),
            ("rotation3", "", (0.0, 1.0, 0.0), constant()),
            ("translation1", "", (1.0, 0.0, 0.0), constant(translation1)),
            ("translation2", "", (0.0, 1.0, 0.0), constant()),
            ("translation3", "", (0.0, 0.0, 1.0), constant())]


def v_customjoint(root):
    """(d) the PinJoint as a CustomJoint: rotation1 about z = elbow_flexion (LinearFunction 1 0), the other
    axes Constant 0; written as OpenSim 4.6 prints it (<LinearFunction name="function"> in TransformAxis)."""
    custom_joint(root, standard_axes())
    return {"joints": ["CustomJoint"]}


def v_customjoint_legacy(root):
    """(d') the same CustomJoint with each TransformAxis function wrapped in <function> (the older layout,
    which OpenSim 4.6 reads too)."""
    custom_joint(root, standard_axes(), legacy=True)
    return {"joints": ["CustomJoint"]}


def v_spring(root):
    """(e) a SpringGeneralizedForce on elbow_flexion."""
    model_el(root).find("ForceSet/objects").append(
        el("SpringGeneralizedForce", "elbow_spring", coordinate="elbow_flexion", stiffness="3",
           rest_length="1.2", viscosity="0.1"))
    return {"forces": ["Thelen2003Muscle", "Thelen2003Muscle", "CoordinateLimitForce", "SpringGeneralizedForce"]}


def v_locked(root):
    """(f) elbow_flexion locked at its default value, 60 deg."""
    c = joint(root).find("coordinates/Coordinate")
    c.find("default_value").text = repr(Q0)
    c.find("locked").text = "true"
    return {"locked": True}


def v_coordinate_defaults(root):
    """elbow_flexion with only <default_value>: range, clamped, locked and default speed take OpenSim's
    defaults (recorded in coordinates.csv)."""
    c = joint(root).find("coordinates/Coordinate")
    for tag in ("default_speed_value", "range", "clamped", "locked"):
        c.remove(c.find(tag))
    return {}


def v_muscle_defaults(root):
    """the extensor without activation/deactivation time constants, max contraction velocity and pennation
    angle: OpenSim's Thelen2003Muscle defaults apply (recorded in muscles.csv)."""
    ext = force(root, "extensor")
    for tag in ("activation_time_constant", "deactivation_time_constant", "max_contraction_velocity",
                "pennation_angle_at_optimal"):
        ext.remove(ext.find(tag))
    return {}


def v_tilted_frames(root):
    """(g) the joint frames turned out of the x-y plane (ground_offset 0.2 -0.1 0.05 rad, forearm_offset
    0 0.3 0.1 rad, body-fixed x-y-z): the elbow axis leans away from ground z, so the segment swings in 3D
    and gravity's moment arm changes."""
    frame(root, "ground_offset").find("orientation").text = "0.2 -0.1 0.05"
    frame(root, "forearm_offset").find("orientation").text = "0 0.3 0.1"
    return {}


def v_customjoint_axis(root):
    """(h) a CustomJoint whose one rotation turns about an oblique axis (0.3, -0.2, 0.93) (OpenSim normalises
    it; the Arm26 shoulder and elbow are joints like this)."""
    custom_joint(root, standard_axes(rotation1=("elbow_flexion", (0.3, -0.2, 0.93), None)))
    return {"joints": ["CustomJoint"]}


VALID = {"conditional": v_conditional, "moving": v_moving, "moving_pwl": v_moving_pwl,
         "weld_offsets": v_weld_offsets, "customjoint": v_customjoint,
         "customjoint_legacy": v_customjoint_legacy, "spring": v_spring, "locked": v_locked,
         "coordinate_defaults": v_coordinate_defaults, "muscle_defaults": v_muscle_defaults,
         "tilted_frames": v_tilted_frames, "customjoint_axis": v_customjoint_axis}


# -- invalid variants (OpenSim loads them; myodyn must refuse them, naming the element) ----------------
def i_expression_force(root):
    model_el(root).find("ForceSet/objects").append(
        el("ExpressionBasedCoordinateForce", "elbow_expr", coordinate="elbow_flexion", expression="-0.5*q-0.01*qdot"))
    return ("ExpressionBasedCoordinateForce", "elbow_expr")


def i_ball_joint(root):
    pin = joint(root)
    bj = el("BallJoint", "elbow")
    for tag in ("socket_parent_frame", "socket_child_frame"):
        bj.append(copy.deepcopy(pin.find(tag)))
    bj.append(el("coordinates", children=[coordinate_el("elbow_rx", range_="-1 1"), coordinate_el("elbow_ry", range_="-1 1"),
                                          coordinate_el("elbow_flexion")]))
    bj.append(copy.deepcopy(pin.find("frames")))
    replace(model_el(root).find("JointSet/objects"), pin, bj)
    return ("BallJoint", "elbow")


def i_customjoint_translation(root):
    custom_joint(root, standard_axes(translation1=0.05))
    return ("TransformAxis", "translation1")


def i_polynomial_function(root):
    pts = points(root, "extensor")
    old = pts.find("PathPoint[@name='extensor_p2']")
    replace(pts, old, moving_point("extensor_p2", el("PolynomialFunction", coefficients=(0.001, 0.01, -0.035)),
                                   el("Constant", value="-0.01"), el("Constant", value="0")))
    return ("PolynomialFunction", None)


def i_chain(root):
    m = model_el(root)
    m.find("BodySet/objects").append(body_el("hand", 0.4, (0.05, 0.0, 0.0), (0.001, 0.001, 0.001, 0.0, 0.0, 0.0)))
    wrist = el("PinJoint", "wrist", socket_parent_frame="forearm_end", socket_child_frame="hand_offset",
               children=[el("coordinates", children=[coordinate_el("wrist_flexion", range_="-1 1")]),
                         el("frames", children=[
                             offset_frame("forearm_end", "/bodyset/forearm", (0.28, 0.0, 0.0), (0.0, 0.0, 0.0)),
                             offset_frame("hand_offset", "/bodyset/hand", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))])])
    m.find("JointSet/objects").append(wrist)
    return ("PinJoint", "wrist")


INVALID = {"invalid_expression_force": i_expression_force, "invalid_ball_joint": i_ball_joint,
           "invalid_customjoint_translation": i_customjoint_translation,
           "invalid_polynomial_function": i_polynomial_function, "invalid_chain": i_chain}


# -- OpenSim -------------------------------------------------------------------------------------
def check_loaded(path, expect):
    """Load with OpenSim and check the intended components are there (a typo would be dropped silently)."""
    model = osim.Model(str(path))
    s = model.initSystem()
    for muscle in ("flexor", "extensor"):
        if muscle in expect:
            pps = model.getMuscles().get(muscle).getGeometryPath().getPathPointSet()
            got = [pps.get(i).getConcreteClassName() for i in range(pps.getSize())]
            assert got == expect[muscle], (path.name, muscle, got)
    if "joints" in expect:
        js = model.getJointSet()
        got = [js.get(i).getConcreteClassName() for i in range(js.getSize())]
        assert got == expect["joints"], (path.name, got)
    if "forces" in expect:
        fs = model.getForceSet()
        got = [fs.get(i).getConcreteClassName() for i in range(fs.getSize())]
        assert got == expect["forces"], (path.name, got)
    c = model.getCoordinateSet().get("elbow_flexion")
    assert c.getLocked(s) == expect.get("locked", False), path.name
    return model


def properties(path, variant):
    """(coordinate rows, muscle rows) of the properties as OpenSim holds them after loading the file."""
    model = osim.Model(str(path))
    s = model.initSystem()
    cs = model.getCoordinateSet()
    coords = [dict(variant=variant, coordinate=c.getName(), default_value=c.getDefaultValue(),
                   range_min=c.getRangeMin(), range_max=c.getRangeMax(), clamped=c.getDefaultClamped(),
                   locked=c.getDefaultLocked()) for c in (cs.get(i) for i in range(cs.getSize()))]
    muscles = []
    ms = model.getMuscles()
    for i in range(ms.getSize()):
        m = osim.Thelen2003Muscle.safeDownCast(ms.get(i))
        muscles.append(dict(variant=variant, muscle=m.getName(), max_isometric_force=m.getMaxIsometricForce(),
                            optimal_fiber_length=m.getOptimalFiberLength(),
                            tendon_slack_length=m.getTendonSlackLength(),
                            pennation_angle_at_optimal=m.getPennationAngleAtOptimalFiberLength(),
                            max_contraction_velocity=m.getMaxContractionVelocity(),
                            activation_time_constant=m.getActivationTimeConstant(),
                            deactivation_time_constant=m.getDeactivationTimeConstant(),
                            minimum_activation=m.getMinimumActivation()))
    return coords, muscles


def lengths(path):
    model = osim.Model(str(path))
    s = model.initSystem()
    c = model.getCoordinateSet().get("elbow_flexion")
    c.setLocked(s, False)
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
    c.setValue(s, Q0)              # a locked coordinate keeps its default value (60 deg)
    assert abs(c.getValue(s) - Q0) < 1e-12
    for n, u in EXCITATION.items():
        muscles.get(n).setActivation(s, u)
    model.equilibrateMuscles(s)
    path_q = f"/jointset/{c.getJoint().getName()}/elbow_flexion"

    def row(st):
        model.realizeDynamics(st)
        r = {"time": round(st.getTime(), 9), f"{path_q}/value": c.getValue(st), f"{path_q}/speed": c.getSpeedValue(st)}
        for n in EXCITATION:
            r[f"/forceset/{n}|tendon_force"] = model.getMuscles().get(n).getTendonForce(st)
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
    a = ap.parse_args(argv)
    osim.Logger.setLevelString("error")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    coord_rows, muscle_rows = [], []
    for name, make in VALID.items():
        root = base_model(a.base)
        model_el(root).set("name", f"elbow1dof_{name}")
        expect = make(root)
        path = out / f"{name}.osim"
        write(root, path)
        check_loaded(path, expect)
        c, m = properties(path, name)
        coord_rows += c
        muscle_rows += m
        lengths(path).to_csv(out / f"{name}.lengths.csv", index=False, float_format="%.17g")
        forward(path).to_csv(out / f"{name}.forward.csv", index=False, float_format="%.15g")
        print(f"{path.name}: lengths and forward simulation written")
    pd.DataFrame(coord_rows).to_csv(out / "coordinates.csv", index=False, float_format="%.17g")
    pd.DataFrame(muscle_rows).to_csv(out / "muscles.csv", index=False, float_format="%.17g")
    for name, make in INVALID.items():
        root = base_model(a.base)
        model_el(root).set("name", f"elbow1dof_{name}")
        tag, el_name = make(root)
        path = out / f"{name}.osim"
        write(root, path)
        osim.Model(str(path)).initSystem()
        print(f"{path.name}: OpenSim loads it; myodyn must name {tag} {el_name or ''}")


if __name__ == "__main__":
    main()

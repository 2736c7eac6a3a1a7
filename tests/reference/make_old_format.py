#!/usr/bin/env python3
"""Our models re-expressed in older OpenSim file layouts, and OpenSim 4.6's geometry on them.

    python tests/reference/make_old_format.py    (writes tests/reference/osim_legacy/*.osim and *_pose_grid.csv;
                                                 imports OpenSim 4.6 for the grids)

A downgrade writer of our own: it reads a 4.x file from ../shared/models and writes the same model
as an OpenSim 2.x (``Version="20302"``) or 3.0 (``"30000"``) document: ground a Body in the BodySet
(holding Ground's WrapObjectSet), each joint inside its child body (``<Joint><PinJoint>`` ...) with
``parent_body``, ``location_in_parent``, ``orientation_in_parent``, ``location``, ``orientation`` and a
CoordinateSet, CustomJoint TransformAxes with ``<function><LinearFunction>`` / ``<Constant>``, path
points on ``<body>``, ``isDisabled`` for ``appliesForce``, inertia as ``inertia_xx`` ... ``inertia_yz``;
2.x Thelen2003Muscles also get that era's ``Vmax``, ``Vmax0`` and ``damping`` (which OpenSim 4.6
ignores); ConditionalPathPoints name their coordinate, MovingPathPoints have ``XAttachment`` (2.x)
or ``x_location`` (3.0) functions and ``x_coordinate``. Joint frames must be offset frames on a body
(or the body itself) and path points must be on bodies.

Then OpenSim 4.6 loads each written file (upgrading it on load); what it makes of the muscles',
coordinates' and bodies' properties is stored (*_properties.json), and its musculotendon lengths and
moment arms over a grid of poses: 7 values across each coordinate's range (all
combinations; 25 for a model with one coordinate). Besides ../shared/models, the import tests' own
4.x variants (tests/reference/osim) are written too: conditional and moving path points, wraps,
tilted joint frames, welds, a spring. arm26 is CC BY 3.0 (OpenSim Development Team; Holzbaur et al. 2005), its credits
element is kept in the written files.
"""
from __future__ import annotations

import copy
import itertools
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
MODELS = HERE.parents[2] / "shared" / "models"
OUT = HERE / "osim_legacy"
# (model file stem, document version)
WRITTEN = [("elbow1dof_Thelen2003Muscle", 20302), ("elbow1dof_Thelen2003Muscle", 30000),
           ("elbow1dof_RigidTendonMuscle", 30000), ("elbow1dof_Millard2012EquilibriumMuscle", 30000),
           ("arm2dof_Thelen2003Muscle", 20302), ("arm2dof_Thelen2003Muscle", 30000),
           ("arm2dof_RigidTendonMuscle", 30000), ("arm26", 20302), ("arm26", 30000)]
# the import tests' own 4.x variants (tests/reference/osim, made by make_osim_variants.py from the
# elbow): conditional and moving path points, wraps, tilted joint frames, welds, a spring
VARIANTS = [("conditional", 20302), ("moving", 20302), ("moving_pwl", 30000), ("wrap_conditional", 30000),
            ("tilted_frames", 30000), ("spring", 30000),
            ("customjoint_axis", 20302)]
KEPT_MODEL = ("credits", "publications", "length_units", "force_units", "gravity")
INERTIA = ("inertia_xx", "inertia_yy", "inertia_zz", "inertia_xy", "inertia_xz", "inertia_yz")


def sub(parent, tag, text=None, **attrib):
    el = ET.SubElement(parent, tag, attrib)
    if text is not None:
        el.text = text
    return el


def objects_of(el):
    objs = None if el is None else el.find("objects")
    return [] if objs is None else list(objs)


def body_of_frame(ref):
    """'/ground' -> 'ground', '/bodyset/X' -> 'X' (other frame paths are not written)."""
    parts = [p for p in ref.strip().split("/") if p]
    if parts == ["ground"]:
        return "ground"
    if len(parts) == 2 and parts[0] == "bodyset":
        return parts[1]
    raise ValueError(f"frame {ref!r}: only /ground and /bodyset/BODY are written in the old layout")


def joint_side(joint, side):
    """(body name, location (str), orientation (str)) of a 4.x joint's parent or child frame."""
    ref = joint.findtext(f"socket_{side}_frame").strip()
    for f in objects_or_children(joint.find("frames")):
        if f.get("name") == ref:
            return body_of_frame(f.findtext("socket_parent")), f.findtext("translation", "0 0 0").strip(), \
                f.findtext("orientation", "0 0 0").strip()
    return body_of_frame(ref), "0 0 0", "0 0 0"


def objects_or_children(el):
    return [] if el is None else list(el)


def downgrade(src: Path, version: int) -> ET.ElementTree:
    """A 4.x model file as an OpenSim ``version`` (20302 or 30000) document."""
    root = ET.parse(src).getroot()
    model = root.find("Model")
    doc = ET.Element("OpenSimDocument", {"Version": str(version)})
    out = sub(doc, "Model", name=model.get("name"))
    for tag in KEPT_MODEL:
        if model.find(tag) is not None:
            out.append(copy.deepcopy(model.find(tag)))
    joints = {joint_side(j, "child")[0]: j for j in objects_of(model.find("JointSet"))}
    bodyset = sub(sub(out, "BodySet"), "objects")
    ground = sub(bodyset, "Body", name="ground")
    sub(ground, "mass", "0")
    sub(ground, "mass_center", "0 0 0")
    for tag in INERTIA:
        sub(ground, tag, "0")
    sub(ground, "Joint")
    wrap_set(ground, model.find("Ground"))
    for b in objects_of(model.find("BodySet")):
        body = sub(bodyset, "Body", name=b.get("name"))
        sub(body, "mass", b.findtext("mass").strip())
        sub(body, "mass_center", b.findtext("mass_center", "0 0 0").strip())
        for tag, v in zip(INERTIA, b.findtext("inertia", "0 0 0 0 0 0").split()):
            sub(body, tag, v)
        holder = sub(body, "Joint")
        if b.get("name") in joints:
            old_joint(holder, joints[b.get("name")])
        wrap_set(body, b)
    forces = sub(sub(out, "ForceSet"), "objects")
    for f in objects_of(model.find("ForceSet")):
        forces.append(old_force(f, version))
    ET.indent(doc, "\t")
    return ET.ElementTree(doc)


def wrap_set(body, src):
    ws = None if src is None else src.find("WrapObjectSet")
    out = sub(sub(body, "WrapObjectSet"), "objects")
    for w in objects_of(ws):
        out.append(copy.deepcopy(w))


def old_joint(holder, j):
    joint = sub(holder, j.tag, name=j.get("name"))
    parent, loc_p, ori_p = joint_side(j, "parent")
    child, loc_c, ori_c = joint_side(j, "child")
    sub(joint, "parent_body", parent)
    sub(joint, "location_in_parent", loc_p)
    sub(joint, "orientation_in_parent", ori_p)
    sub(joint, "location", loc_c)
    sub(joint, "orientation", ori_c)
    coords = sub(sub(joint, "CoordinateSet"), "objects")
    for c in objects_or_children(j.find("coordinates")):
        cc = sub(coords, "Coordinate", name=c.get("name"))
        sub(cc, "motion_type", "rotational")
        for tag in ("default_value", "default_speed_value", "range", "clamped", "locked"):
            if c.find(tag) is not None:
                sub(cc, tag, c.findtext(tag).strip())
    sub(joint, "reverse", "false")
    st = j.find("SpatialTransform")
    if st is not None:
        spatial = sub(joint, "SpatialTransform")
        for ax in st:
            axis = sub(spatial, "TransformAxis", name=ax.get("name"))
            sub(axis, "coordinates", (ax.findtext("coordinates") or "").strip())
            sub(axis, "axis", ax.findtext("axis").strip())
            fn = next(c for c in ax if c.tag not in ("coordinates", "axis"))
            wrapped = sub(sub(axis, "function"), fn.tag)
            for child in fn:
                wrapped.append(copy.deepcopy(child))


def old_force(f, version):
    force = ET.Element(f.tag, name=f.get("name"))
    applies = (f.findtext("appliesForce") or "true").strip().lower()
    sub(force, "isDisabled", "false" if applies == "true" else "true")
    for child in f:
        if child.tag in ("appliesForce", "Appearance"):
            continue
        if child.tag == "GeometryPath":
            force.append(old_path(child, version))
        else:
            force.append(copy.deepcopy(child))
    if f.tag == "Thelen2003Muscle" and version < 30000:       # 2.x properties OpenSim 4.6 no longer has
        sub(force, "Vmax", "10")
        sub(force, "Vmax0", "5")
        sub(force, "damping", "0.05")
    return force


def old_path(gp, version):
    path = ET.Element("GeometryPath")
    points = sub(sub(path, "PathPointSet"), "objects")
    for p in objects_of(gp.find("PathPointSet")):
        if p.tag not in ("PathPoint", "ConditionalPathPoint", "MovingPathPoint"):
            raise ValueError(f"{p.tag}: not written in the old layout")
        point = sub(points, p.tag, name=p.get("name"))
        if p.find("location") is not None:
            sub(point, "location", p.findtext("location").strip())
        sub(point, "body", body_of_frame(p.findtext("socket_parent_frame")))
        if p.tag == "ConditionalPathPoint":          # the coordinate by name, as 2.x/3.0 wrote it
            sub(point, "coordinate", p.findtext("socket_coordinate").strip().split("/")[-1])
            sub(point, "range", p.findtext("range").strip())
        if p.tag == "MovingPathPoint":               # XAttachment (2.x) / x_location (3.0) and x_coordinate
            for axis in "xyz":
                fn = p.find(f"{axis}_location")
                if fn is None or not len(fn):
                    continue
                tag = f"{axis.upper()}Attachment" if version < 30000 else f"{axis}_location"
                holder = sub(point, tag)
                holder.append(copy.deepcopy(fn[0]))
                holder[0].attrib.pop("name", None)
                coord = (p.findtext(f"socket_{axis}_coordinate") or "").strip().split("/")[-1]
                if coord:
                    sub(point, f"{axis}_coordinate", coord)
    wraps = sub(sub(path, "PathWrapSet"), "objects")
    for w in objects_of(gp.find("PathWrapSet")):
        pw = sub(wraps, "PathWrap")
        for tag in ("wrap_object", "method", "range"):
            if w.find(tag) is not None:
                sub(pw, tag, w.findtext(tag).strip())
    return path


# ------------------------------------------------------------------------------------------------
def pose_grid(path, out, n=None):
    """OpenSim 4.6's getLength and computeMomentArm for every muscle and coordinate, n**n_q poses
    (n: 7 for two coordinates, 25 for one)."""
    import opensim as osim
    model = osim.Model(str(path))
    state = model.initSystem()
    coords = [model.getCoordinateSet().get(i) for i in range(model.getCoordinateSet().getSize())]
    muscles = [model.getMuscles().get(i) for i in range(model.getMuscles().getSize())]
    header = [c.getName() for c in coords]
    for m in muscles:
        header += [f"/forceset/{m.getName()}|length"] + [f"/forceset/{m.getName()}|moment_arm_{c.getName()}" for c in coords]
    rows = []
    n = n or (25 if len(coords) == 1 else 7)
    for pose in itertools.product(*[np.linspace(c.getRangeMin(), c.getRangeMax(), n) for c in coords]):
        for k, (c, v) in enumerate(zip(coords, pose)):
            c.setValue(state, v, k == len(coords) - 1)
        model.realizePosition(state)
        row = list(pose)
        for m in muscles:
            row += [m.getLength(state)] + [m.computeMomentArm(state, c) for c in coords]
        rows.append(row)
    np.savetxt(out, np.array(rows), delimiter=",", header=",".join(header), comments="", fmt="%.15g")
    print(f"wrote {out} ({len(rows)} poses, {len(muscles)} muscles)")


def properties(path, out):
    """What OpenSim 4.6 makes of a file's muscles, coordinates and bodies (after its upgrade), as JSON."""
    import json
    import opensim as osim
    model = osim.Model(str(path))
    model.initSystem()
    info = {"muscles": {}, "coordinates": {}, "bodies": {}}
    for i in range(model.getMuscles().getSize()):
        m = model.getMuscles().get(i)
        d = {"class": m.getConcreteClassName(), "applies_force": m.get_appliesForce(),
             "max_isometric_force": m.getMaxIsometricForce(), "optimal_fiber_length": m.getOptimalFiberLength(),
             "tendon_slack_length": m.getTendonSlackLength(),
             "pennation_angle_at_optimal": m.getPennationAngleAtOptimalFiberLength(),
             "max_contraction_velocity": m.getMaxContractionVelocity()}
        t = osim.Thelen2003Muscle.safeDownCast(m)
        if t is not None:
            d.update(activation_time_constant=t.get_activation_time_constant(),
                     deactivation_time_constant=t.get_deactivation_time_constant(),
                     minimum_activation=t.get_minimum_activation(), FmaxTendonStrain=t.get_FmaxTendonStrain(),
                     FmaxMuscleStrain=t.get_FmaxMuscleStrain(), KshapeActive=t.get_KshapeActive(),
                     KshapePassive=t.get_KshapePassive(), Af=t.get_Af(), Flen=t.get_Flen())
        info["muscles"][m.getName()] = d
    for i in range(model.getCoordinateSet().getSize()):
        c = model.getCoordinateSet().get(i)
        info["coordinates"][c.getName()] = {"range": [c.getRangeMin(), c.getRangeMax()], "default_value": c.getDefaultValue(),
                                            "clamped": c.getDefaultClamped(), "locked": c.getDefaultLocked()}
    for i in range(model.getBodySet().getSize()):
        b = model.getBodySet().get(i)
        inertia = b.getInertia()
        mom, prod = inertia.getMoments(), inertia.getProducts()
        info["bodies"][b.getName()] = {"mass": b.getMass(), "mass_center": [b.getMassCenter().get(k) for k in range(3)],
                                       "inertia": [mom.get(k) for k in range(3)] + [prod.get(k) for k in range(3)]}
    Path(out).write_text(json.dumps(info, indent=1))


def main(argv):
    OUT.mkdir(exist_ok=True)
    for folder, stem, version in [(MODELS, s, v) for s, v in WRITTEN] + [(HERE / "osim", s, v) for s, v in VARIANTS]:
        dest = OUT / f"{stem}_v{version}.osim"
        downgrade(folder / f"{stem}.osim", version).write(dest, encoding="UTF-8", xml_declaration=True)
        print(f"wrote {dest}")
        if "--no-grid" not in argv:
            import opensim as osim
            osim.Logger.setLevelString("error")
            pose_grid(dest, OUT / f"{stem}_v{version}_pose_grid.csv")
            properties(dest, OUT / f"{stem}_v{version}_properties.json")


if __name__ == "__main__":
    main(sys.argv[1:])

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
ignores). Joint frames must be offset frames on a body (or the body itself) and path points must
be on bodies (true of every model in ../shared/models).

Then OpenSim 4.6 loads each written file (upgrading it on load) and its musculotendon lengths and
moment arms are stored over a grid of poses: 7 values across each coordinate's range (all
combinations). arm26 is CC BY 3.0 (OpenSim Development Team; Holzbaur et al. 2005), its credits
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
            force.append(old_path(child))
        else:
            force.append(copy.deepcopy(child))
    if f.tag == "Thelen2003Muscle" and version < 30000:       # 2.x properties OpenSim 4.6 no longer has
        sub(force, "Vmax", "10")
        sub(force, "Vmax0", "5")
        sub(force, "damping", "0.05")
    return force


def old_path(gp):
    path = ET.Element("GeometryPath")
    points = sub(sub(path, "PathPointSet"), "objects")
    for p in objects_of(gp.find("PathPointSet")):
        if p.tag != "PathPoint":
            raise ValueError(f"{p.tag}: only PathPoint is written")
        point = sub(points, "PathPoint", name=p.get("name"))
        sub(point, "location", p.findtext("location").strip())
        sub(point, "body", body_of_frame(p.findtext("socket_parent_frame")))
    wraps = sub(sub(path, "PathWrapSet"), "objects")
    for w in objects_of(gp.find("PathWrapSet")):
        pw = sub(wraps, "PathWrap")
        for tag in ("wrap_object", "method", "range"):
            if w.find(tag) is not None:
                sub(pw, tag, w.findtext(tag).strip())
    return path


# ------------------------------------------------------------------------------------------------
def pose_grid(path, out, n=7):
    """OpenSim 4.6's getLength and computeMomentArm for every muscle and coordinate, n**n_q poses."""
    import opensim as osim
    model = osim.Model(str(path))
    state = model.initSystem()
    coords = [model.getCoordinateSet().get(i) for i in range(model.getCoordinateSet().getSize())]
    muscles = [model.getMuscles().get(i) for i in range(model.getMuscles().getSize())]
    header = [c.getName() for c in coords]
    for m in muscles:
        header += [f"/forceset/{m.getName()}|length"] + [f"/forceset/{m.getName()}|moment_arm_{c.getName()}" for c in coords]
    rows = []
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


def main(argv):
    OUT.mkdir(exist_ok=True)
    for stem, version in WRITTEN:
        dest = OUT / f"{stem}_v{version}.osim"
        downgrade(MODELS / f"{stem}.osim", version).write(dest, encoding="UTF-8", xml_declaration=True)
        print(f"wrote {dest}")
        if "--no-grid" not in argv:
            import opensim as osim
            osim.Logger.setLevelString("error")
            pose_grid(dest, OUT / f"{stem}_v{version}_pose_grid.csv")


if __name__ == "__main__":
    main(sys.argv[1:])

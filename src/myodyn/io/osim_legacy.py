"""Older OpenSim model files (``OpenSimDocument Version`` 10901 ... 3xxxx) upgraded to the 4.x layout.

OpenSim 4.6 reads an old file by rewriting its XML on load (each class's ``updateFromXMLNode``,
gated on the document version) and then reading it as a 4.x file. :func:`upgrade` does the same
rewrites on the element tree, in place, so that :mod:`myodyn.io.osim` reads the result exactly
as it reads a 4.x file. The rules, with the OpenSim 4.6 source they follow (details in
docs/opensim-formulas.md, section 12):

- renamed types (``RegisterTypes_osimSimulation.cpp``): MusclePoint -> PathPoint, MuscleViaPoint
  -> ConditionalPathPoint, MovingMusclePoint -> MovingPathPoint, MusclePointSet -> PathPointSet,
  MuscleWrap(Set) -> PathWrap(Set), ActuatorSet -> ForceSet; NaturalCubicSpline -> SimmSpline; in the
  ForceSet (``RegisterTypes_osimActuators.cpp``) GeneralizedForce -> CoordinateActuator, Force ->
  PointActuator, Torque -> TorqueActuator, Schutte1993Muscle/Delp1990Muscle -> ..._Deprecated;
- Model (< 30501, ``Model.cpp``): the Body named ``ground`` becomes ``<Ground>`` (keeping its
  WrapObjectSet); each body's ``<Joint><XJoint>`` moves into a new JointSet, its
  ``parent_body`` becoming the parent frame and the body the child frame;
- Body (< 30500, ``Body.cpp``): ``inertia_xx`` ... ``inertia_yz`` -> ``<inertia>`` (missing
  entries 1, 1, 1, 0, 0, 0);
- Joint (``Joint.cpp``): ``location``/``orientation`` are the child side (< 30500);
  ``location_in_parent``/``orientation_in_parent`` and those become PhysicalOffsetFrames
  ``PARENT_offset`` and ``CHILD_offset`` (< 30505); the CoordinateSet becomes ``<coordinates>``
  (< 30507); ``reverse`` true swaps parent and child (< 30514; refused here: myodyn's joint tree
  runs from ground outwards);
- path points (< 30505, ``AbstractPathPoint.cpp``, ``ConditionalPathPoint.cpp``,
  ``MovingPathPoint.cpp``): ``<body>`` -> ``socket_parent_frame``; ``coordinate`` ->
  ``socket_coordinate``; ``x_coordinate`` ... -> ``socket_x_coordinate`` ...; ``XAttachment`` ...
  -> ``x_location`` ... (< 30000); a MovingPathPoint's ``location`` (it was a PathPoint in 3.x) is
  dropped: 4.6 has no such property, an axis without a function is Constant 0; one without an
  ``x_coordinate`` ... is refused (4.6 cannot connect the socket it makes for it);
- Muscle (<= 20301, ``Muscle.cpp``): a MusclePointSet/MuscleWrapSet outside a GeometryPath moves
  into one; ``pennation_angle`` -> ``pennation_angle_at_optimal``;
- Force (< 30509, ``Force.cpp``): ``isDisabled`` -> ``appliesForce`` (negated).

Properties a class no longer has are ignored by OpenSim 4.6 and so here (Thelen2003Muscle's
``Vmax``, ``Vmax0``, ``damping`` of the 2.x files, ``muscle_model``, display properties). A 4.6
refusal is reproduced: Thelen2003Muscle with ``minimum_activation`` below 0.01 (the 3.0 arm26 of
OpenSim's Analyze tests writes 0). Versions before 10901 (TransformAxisSet, DynamicsEngine) and
the 3.x Millard2012EquilibriumMuscle's activation/pennation sub-objects are ModelErrors.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET

from ..errors import ModelError

LATEST = 40000            # files at or above this are read as they are (4.x layout)
OLDEST = 10901
RENAMED = {"MusclePoint": "PathPoint", "MuscleViaPoint": "ConditionalPathPoint",
           "MovingMusclePoint": "MovingPathPoint", "MusclePointSet": "PathPointSet", "MuscleWrap": "PathWrap",
           "MuscleWrapSet": "PathWrapSet", "ActuatorSet": "ForceSet", "NaturalCubicSpline": "SimmSpline",
           "natCubicSpline": "SimmSpline"}
# actuator types renamed in RegisterTypes_osimActuators.cpp (applied to the ForceSet's objects only)
RENAMED_FORCES = {"GeneralizedForce": "CoordinateActuator", "Force": "PointActuator", "Torque": "TorqueActuator",
                  "Schutte1993Muscle": "Schutte1993Muscle_Deprecated", "Delp1990Muscle": "Delp1990Muscle_Deprecated"}
JOINTS = ("CustomJoint", "PinJoint", "WeldJoint", "BallJoint", "FreeJoint", "EllipsoidJoint", "SliderJoint",
          "UniversalJoint", "GimbalJoint", "PlanarJoint")
POINTS = ("PathPoint", "ConditionalPathPoint", "MovingPathPoint")
INERTIA = ("inertia_xx", "inertia_yy", "inertia_zz", "inertia_xy", "inertia_xz", "inertia_yz")
# Sets of an old Model that carry nothing myodyn models (display, probes) besides those osim.py ignores
DROPPED = ("VisibleObject", "DynamicsEngine")


def document_version(root) -> int | None:
    """The ``Version`` attribute of an ``<OpenSimDocument>`` as an int, None when absent."""
    raw = root.get("Version")
    try:
        return int(raw) if raw is not None else None
    except ValueError:
        return None


class _Upgrade:
    def __init__(self, root, lines, source, version):
        self.root, self.lines, self.source, self.version = root, lines, source, version

    def where(self, el):
        name = el.get("name")
        return f"{self.source}: line {self.lines.get(id(el), '?')}: {el.tag}" + (f" '{name}'" if name else "")

    def fail(self, el, message):
        raise ModelError(f"{self.where(el)}: {message} (OpenSimDocument Version {self.version})")

    def new(self, tag, like, text=None, attrib=None):
        """A new element, its source line that of ``like``."""
        el = ET.Element(tag, attrib or {})
        if text is not None:
            el.text = text
        self.lines[id(el)] = self.lines.get(id(like), "?")
        return el

    @staticmethod
    def value(el, tag):
        child = el.find(tag)
        return None if child is None or child.text is None else child.text.strip()

    def rename_child(self, el, old, new):
        child = el.find(old)
        if child is not None and el.find(new) is None:
            child.tag = new

    # -----------------------------------------------------------------------------------------------
    def run(self, model):
        for el in model.iter():                       # Object::renameType
            if el.tag in RENAMED:
                el.tag = RENAMED[el.tag]
        if model.find("DynamicsEngine") is not None:
            self.fail(model.find("DynamicsEngine"), "a DynamicsEngine (OpenSim 1.x layout) is not supported")
        bodyset = model.find("BodySet")
        bodies = [] if bodyset is None or bodyset.find("objects") is None else list(bodyset.find("objects"))
        for b in bodies:
            self.body(b)
        if self.version < 30501:
            self.move_joints(model, bodyset, bodies)
        for j in (model.find("JointSet/objects") if model.find("JointSet/objects") is not None else []):
            self.joint(j)
        for f in (model.find("ForceSet/objects") if model.find("ForceSet/objects") is not None else []):
            f.tag = RENAMED_FORCES.get(f.tag, f.tag)
            self.force(f)

    def body(self, b):
        for v in b.findall("VisibleObject"):
            b.remove(v)
        if self.version < 30500 and b.get("name") != "ground":
            values = [1.0, 1.0, 1.0, 0.0, 0.0, 0.0]        # Body::updateFromXMLNode's defaults
            for i, tag in enumerate(INERTIA):
                el = b.find(tag)
                if el is not None:
                    try:
                        values[i] = float(el.text)
                    except (TypeError, ValueError):
                        self.fail(b, f"<{tag}> must be a number, got {el.text!r}")
                    b.remove(el)
            if b.find("inertia") is None:
                b.append(self.new("inertia", b, " ".join(repr(v) for v in values)))

    def move_joints(self, model, bodyset, bodies):
        """Model::updateFromXMLNode (< 30501): ground Body -> Ground; joints out of the bodies."""
        objects = bodyset.find("objects")
        ground = next((b for b in bodies if b.get("name") == "ground"), None)
        if ground is not None:
            g = self.new("Ground", ground, attrib={"name": "ground"})
            ws = ground.find("WrapObjectSet")
            if ws is not None:
                g.append(ws)
            objects.remove(ground)
            model.insert(list(model).index(bodyset), g)
        jointset = self.new("JointSet", bodyset)
        jobjects = self.new("objects", bodyset)
        jointset.append(jobjects)
        model.insert(list(model).index(bodyset) + 1, jointset)
        for b in list(objects):
            holder = b.find("Joint")
            if holder is None:
                continue
            concrete = list(holder)
            if len(concrete) > 1:
                self.fail(holder, f"a <Joint> holds {len(concrete)} joints; one is allowed")
            if concrete:
                j = concrete[0]
                if j.tag not in JOINTS:
                    self.fail(j, f"not a joint type ({', '.join(JOINTS)})")
                parent = self.value(j, "parent_body") or "ground"
                pb = j.find("parent_body")
                if pb is not None:
                    j.remove(pb)
                j.append(self.new("socket_parent_frame", j, parent))
                j.append(self.new("socket_child_frame", j, b.get("name")))
                jobjects.append(j)
            b.remove(holder)

    @staticmethod
    def frame_path(name):
        return "/ground" if name == "ground" else f"/bodyset/{name}"

    def joint(self, j):
        """Joint::updateFromXMLNode: offset frames, coordinates list, reverse."""
        if self.version < 30500:
            self.rename_child(j, "location", "location_in_child")
            self.rename_child(j, "orientation", "orientation_in_child")
        if self.version < 30505 and j.find("frames") is None:
            frames = self.new("frames", j)
            for side in ("parent", "child"):
                socket = j.find(f"socket_{side}_frame")
                name = socket.text.strip()
                loc = self.value(j, f"location_in_{side}") or "0 0 0"
                ori = self.value(j, f"orientation_in_{side}") or "0 0 0"
                f = self.new("PhysicalOffsetFrame", j, attrib={"name": f"{name}_offset"})
                for tag, text in (("socket_parent", self.frame_path(name)), ("translation", loc), ("orientation", ori)):
                    f.append(self.new(tag, j, text))
                frames.append(f)
                socket.text = f"{name}_offset"
                for tag in (f"location_in_{side}", f"orientation_in_{side}"):
                    if j.find(tag) is not None:
                        j.remove(j.find(tag))
            j.append(frames)
        if self.version < 30507:
            cs = j.find("CoordinateSet")
            if cs is not None:
                coords = self.new("coordinates", cs)
                for c in (cs.find("objects") if cs.find("objects") is not None else []):
                    coords.append(c)
                j.remove(cs)
                j.append(coords)
        if self.version < 30514:
            rev = j.find("reverse")
            if rev is not None:
                if (rev.text or "").strip().lower() == "true":
                    self.fail(j, "<reverse>true</reverse> (OpenSim swaps parent and child) is not supported: "
                                 "myodyn's joints run from ground outwards")
                j.remove(rev)

    def force(self, f):
        if self.version < 30509:
            dis = f.find("isDisabled")
            if dis is not None:
                raw = (dis.text or "").strip().lower()
                if raw not in ("true", "false"):
                    self.fail(f, f"<isDisabled> must be true or false, got {dis.text!r}")
                dis.tag, dis.text = "appliesForce", "false" if raw == "true" else "true"
        if f.find("GeometryPath") is None and (f.find("PathPointSet") is not None or f.find("PathWrapSet") is not None):
            gp = self.new("GeometryPath", f)           # Muscle::updateFromXMLNode (<= 20301)
            for tag in ("PathPointSet", "PathWrapSet"):
                el = f.find(tag)
                if el is not None:
                    f.remove(el)
                    gp.append(el)
            f.append(gp)
        if self.version <= 20301:
            self.rename_child(f, "pennation_angle", "pennation_angle_at_optimal")
        if f.tag == "Thelen2003Muscle":
            raw = self.value(f, "minimum_activation")
            try:
                amin = 0.01 if raw is None else float(raw)
            except ValueError:
                self.fail(f, f"<minimum_activation> must be a number, got {raw!r}")
            if amin < 0.01:
                self.fail(f, f"minimum_activation {amin:g} is below 0.01; OpenSim 4.6 refuses this file too "
                             f"(Thelen2003Muscle: 'Minimum activation cannot be less than 0.01')")
        if f.tag == "Millard2012EquilibriumMuscle":
            for tag in ("MuscleFirstOrderActivationDynamicModel", "MuscleFixedWidthPennationModel"):
                if f.find(tag) is not None:
                    self.fail(f.find(tag), "the 3.x Millard2012EquilibriumMuscle sub-object is not supported "
                                           "(write its settings as the 4.x muscle properties)")
        gp = f.find("GeometryPath")
        if gp is not None:
            gp.set("name", "path")                     # Force::updateFromXMLNode (< 40500)
            n = 0
            for pw in (gp.find("PathWrapSet/objects") if gp.find("PathWrapSet/objects") is not None else []):
                if not pw.get("name"):                 # unnamed PathWraps: OpenSim's names for the duplicates
                    pw.set("name", "pathwrap" if n == 0 else f"pathwrap_{n - 1}")
                    n += 1
            for p in (gp.find("PathPointSet/objects") if gp.find("PathPointSet/objects") is not None else []):
                self.path_point(p)

    def path_point(self, p):
        if self.version >= 30505:
            return
        body = p.find("body")
        if body is not None:
            body.tag = "socket_parent_frame"
            body.text = self.frame_path((body.text or "").strip())
        if p.tag == "ConditionalPathPoint":
            self.rename_child(p, "coordinate", "socket_coordinate")
        if p.tag == "MovingPathPoint":
            loc = p.find("location")       # a 3.x MovingPathPoint was a PathPoint; 4.6 has no location for it
            if loc is not None:
                p.remove(loc)
            for axis in "xyz":
                if self.version < 30000:
                    self.rename_child(p, f"{axis.upper()}Attachment", f"{axis}_location")
                if not self.value(p, f"{axis}_coordinate"):
                    self.fail(p, f"no <{axis}_coordinate>: OpenSim 4.6 cannot connect the upgraded point's "
                                 f"{axis}_coordinate socket and refuses the file")
                self.rename_child(p, f"{axis}_coordinate", f"socket_{axis}_coordinate")


def upgrade(root, lines, source) -> int | None:
    """Rewrite an older ``<OpenSimDocument>`` tree (version < 40000) into the 4.x layout, in place.

    ``lines``: the importer's map id(element) -> source line (new elements get the line of the
    element they come from). Returns the document version (None when the file has none; a 4.x
    file is left as it is)."""
    version = document_version(root)
    if version is None or version >= LATEST:
        return version
    if version < OLDEST:
        raise ModelError(f"{source}: OpenSimDocument Version {version} is older than myodyn reads "
                         f"({OLDEST} and later; open it in OpenSim 4.6 and save it to upgrade it)")
    model = root.find("Model")
    if model is not None:
        _Upgrade(root, lines, source, version).run(model)
    return version

"""Import OpenSim 4.x model files (.osim) into myodyn's own model; OpenSim is not used.

Supported subset (anything else is a ModelError naming the element, its name and its line):
Ground; Body (mass, mass_center, inertia); PinJoint, CustomJoint with a single rotation about
any axis (LinearFunction 1 0), WeldJoint to ground (the body becomes part of ground), with
PhysicalOffsetFrames in any orientation; Coordinate (default_value, range, clamped, locked);
gravity; GeometryPath with PathPoint, ConditionalPathPoint and MovingPathPoint, and PathWraps over
WrapCylinders and WrapEllipsoids (method hybrid; in the WrapObjectSet of Ground, a Body or a Body's
PhysicalOffsetFrame; several PathWraps on a path are iterated against each other as OpenSim does,
see myodyn.geometry.wrap_passes; a path using another wrap object is an UnsupportedPath error:
``skip_unsupported`` leaves that muscle out);
CoordinateLimitForce and SpringGeneralizedForce; muscles Thelen2003Muscle,
Millard2012EquilibriumMuscle, DeGrooteFregly2016Muscle and RigidTendonMuscle, each with
OpenSim 4.6's defaults for the properties the file leaves out (see docs/opensim-formulas.md).
Units: OpenSim's SI; CoordinateLimitForce's per-degree properties are converted to radians.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import ModelError
from ..forces import CoordinateLimitForce, SpringGeneralizedForce
from ..functions import Constant, Linear, PiecewiseLinearFunction
from ..geometry import ConditionalPathPoint, MovingPathPoint, PathPoint, WrapCylinder, WrapEllipsoid
from ..geometry import Path as MusclePath
from ..rotation import body_fixed_xyz, rotation_matrix
from ..muscle.activation import FirstOrderActivation, NoActivationDynamics, SmoothActivation
from ..muscle.curves import DeGroote2016Curves, Thelen2003Curves
from ..muscle.musculotendon import FiberLength, Muscle, RigidTendon, TendonForce
from ..names import name_problem
from ..skeleton import Body, Coordinate, PinJoint, Skeleton

WRAP_OBJECTS = ("WrapCylinder", "WrapEllipsoid", "WrapSphere", "WrapTorus", "WrapDoubleCylinderObst",
                "WrapCylinderObst", "WrapSphereObst")
WRAP_METHODS = {"hybrid", "Hybrid", "HYBRID", "midpoint", "Midpoint", "MIDPOINT", "axial", "Axial", "AXIAL",
                "Unassigned"}      # PathWrap methods (OpenSim 4.6; cylinders ignore them)
_INACTIVE = object()           # a wrap object with <active>false</active>
MUSCLES = ("Thelen2003Muscle", "Millard2012EquilibriumMuscle", "DeGrooteFregly2016Muscle", "RigidTendonMuscle")
# Muscle base-class defaults (OpenSim 4.6)
MUSCLE_DEFAULTS = dict(max_isometric_force=1000.0, optimal_fiber_length=0.1, tendon_slack_length=0.2,
                       pennation_angle_at_optimal=0.0, max_contraction_velocity=10.0)
# Sets whose content does not change the dynamics (markers, probes, display)
IGNORED_SETS = {"MarkerSet", "ProbeSet", "ContactGeometrySet", "credits", "publications", "length_units",
                "force_units", "defaults", "Ground", "gravity", "BodySet", "JointSet", "ForceSet",
                "ControllerSet", "ConstraintSet", "ComponentSet", "assembly_accuracy", "Appearance"}


def _parse(path):
    """The element tree and a map id(element) -> source line (:func:`myodyn.io.safe_read.parse_xml`:
    no DOCTYPE or entities, at most ``MAX_MODEL_BYTES``)."""
    from .safe_read import MAX_MODEL_BYTES, parse_xml
    return parse_xml(path, "model file", ModelError, MAX_MODEL_BYTES, lines=True)


_I3 = np.eye(3)


class UnsupportedPath(ModelError):
    """A muscle path uses geometry myodyn does not reproduce (the muscle can be left out)."""


class _Importer:
    def __init__(self, path, skip_unsupported=False):
        self.path = Path(path)
        self.source = str(path)
        self.skip_unsupported = skip_unsupported
        self.lines = {}

    # -- reading helpers -------------------------------------------------------------------------
    def where(self, el):
        name = el.get("name")
        return f"{self.source}: line {self.lines.get(id(el), '?')}: {el.tag}" + (f" '{name}'" if name else "")

    def fail(self, el, message):
        raise ModelError(f"{self.where(el)}: {message}")

    def name(self, el, default=None):
        """The ``name`` attribute of ``el``, checked as a component's name (:func:`myodyn.names.name_problem`)."""
        name = el.get("name") or default
        problem = name_problem(name) if name is not None else "missing name attribute"
        if problem:
            self.fail(el, problem)
        return name

    def text(self, el, tag, default=None):
        child = el.find(tag)
        if child is None or child.text is None or not child.text.strip():
            if default is None:
                self.fail(el, f"missing <{tag}>")
            return default
        return child.text.strip()

    def number(self, el, tag, default=None):
        raw = self.text(el, tag, None if default is None else str(default))
        try:
            v = float(raw)
        except ValueError:
            self.fail(el, f"<{tag}> must be a number, got {raw!r}")
        if not math.isfinite(v):
            self.fail(el, f"<{tag}> must be finite, got {raw!r}")
        return v

    def numbers(self, el, tag, n, default=None):
        raw = self.text(el, tag, None if default is None else " ".join(map(str, default)))
        try:
            v = [float(x) for x in raw.split()]
        except ValueError:
            self.fail(el, f"<{tag}> must be {n} numbers, got {raw!r}")
        if len(v) != n:
            self.fail(el, f"<{tag}> must be {n} numbers, got {raw!r}")
        if not all(math.isfinite(x) for x in v):
            self.fail(el, f"<{tag}> must be {n} finite numbers, got {raw!r}")
        return tuple(v)

    def flag(self, el, tag, default=False):
        raw = self.text(el, tag, "true" if default else "false").lower()
        if raw not in ("true", "false"):
            self.fail(el, f"<{tag}> must be true or false, got {raw!r}")
        return raw == "true"

    def objects(self, set_el):
        if set_el is None:
            return []
        objs = set_el.find("objects")
        return [] if objs is None else list(objs)

    # -- frames ----------------------------------------------------------------------------------
    def frame_offset(self, frame_el):
        """(translation (3,), rotation (3, 3)) of a PhysicalOffsetFrame in its parent frame
        (``orientation``: body-fixed x-y-z angles)."""
        t = self.numbers(frame_el, "translation", 3, (0, 0, 0))
        return t, np.array(rotation_matrix(self.numbers(frame_el, "orientation", 3, (0, 0, 0))))

    def resolve(self, ref, context_el, local_frames=None):
        """A frame reference -> (body or 'ground', translation (3,), rotation (3, 3)) of the frame in that body."""
        ref = ref.strip()
        if local_frames and ref in local_frames:
            return local_frames[ref]
        parts = [p for p in ref.split("/") if p]
        if ref in ("/ground", "ground") or parts == ["ground"]:
            return self.ground_fixed.get("ground", ("ground", (0.0, 0.0, 0.0), _I3))
        if len(parts) >= 2 and parts[0] == "bodyset":
            body = parts[1]
            if body not in self.body_els:
                self.fail(context_el, f"frame '{ref}': no body '{body}' in the model")
            base = self.ground_fixed.get(body, (body, (0.0, 0.0, 0.0), _I3))
            if len(parts) == 2:
                return base
            frame = self.body_frames.get((body, parts[2]))
            if frame is None:
                self.fail(context_el, f"frame '{ref}': body '{body}' has no frame '{parts[2]}'")
            return self.compose(base, frame)
        if ref in self.body_els:          # OpenSim 3 style: a bare body name
            return self.ground_fixed.get(ref, (ref, (0.0, 0.0, 0.0), _I3))
        self.fail(context_el, f"frame '{ref}' not understood (expected /ground, /bodyset/BODY or a joint frame)")

    @staticmethod
    def compose(base, offset):
        """Frame ``offset`` (t, R) given in frame ``base`` (body, t, R) -> in the body."""
        body, tb, rb = base
        to, ro = offset
        return body, tuple(np.asarray(tb) + rb @ np.asarray(to)), rb @ ro

    def point_in(self, frame, location):
        """A point given in a frame (body, t, R) -> (body, location in the body frame)."""
        body, t, R = frame
        return body, tuple(float(v) for v in np.asarray(t) + R @ np.asarray(location, dtype=float))

    # -- model -----------------------------------------------------------------------------------
    def load(self):
        from ..model import Model

        root, self.lines = _parse(self.path)
        if root.tag == "OpenSimDocument":       # an older file: rewritten to the 4.x layout first, as OpenSim does
            from .osim_legacy import upgrade
            self.version = upgrade(root, self.lines, self.source)
        model_el = root.find("Model") if root.tag == "OpenSimDocument" else None
        if model_el is None:
            raise ModelError(f"{self.source}: not an OpenSim model file (no <OpenSimDocument><Model>)")
        for child in model_el:
            if child.tag not in IGNORED_SETS:
                self.fail(child, "element not supported by myodyn's .osim import")
            if child.tag in ("ControllerSet", "ConstraintSet", "ComponentSet"):
                for o in self.objects(child):
                    self.fail(o, f"{child.tag} entries are not supported (myodyn takes excitations as inputs)")
        gravity = self.numbers(model_el, "gravity", 3, (0, -9.80665, 0))

        self.body_els = {self.name(b): b for b in self.objects(model_el.find("BodySet"))}
        for b in self.body_els.values():
            if b.tag != "Body":
                self.fail(b, "only Body is supported in the BodySet")
        self.body_frames = {}
        for name, b in self.body_els.items():
            comps = b.find("components")
            for f in ([] if comps is None else list(comps)):
                if f.tag == "PhysicalOffsetFrame":
                    self.body_frames[(name, f.get("name"))] = self.frame_offset(f)
        self.ground_fixed = {}
        joints = self.joints(self.objects(model_el.find("JointSet")))
        moving = [j.child for j in joints]
        bodies = []
        for name in moving:
            b = self.body_els[name]
            bodies.append(self.build(b, Body, name=self.name(b), mass=self.number(b, "mass"),
                                     mass_center=self.numbers(b, "mass_center", 3, (0, 0, 0)),
                                     inertia=self.numbers(b, "inertia", 6, (0, 0, 0, 0, 0, 0))))
        unattached = set(self.body_els) - set(moving) - set(self.ground_fixed)
        if unattached:
            self.fail(self.body_els[sorted(unattached)[0]], "body is not connected to ground by a joint")
        skeleton = self.build(model_el, Skeleton, bodies=tuple(bodies), joints=tuple(joints), gravity=gravity)
        self.coordinates = {c.name: c for c in skeleton.coordinates}
        self.wrap_objects = self.collect_wrap_objects(model_el)

        muscles, passive, unsupported = [], [], {}
        for f in self.objects(model_el.find("ForceSet")):
            if not self.flag(f, "appliesForce", True):
                continue
            if f.tag in MUSCLES:
                try:
                    muscles.append(self.muscle(f))
                except UnsupportedPath as e:
                    unsupported[f.get("name")] = str(e)
            elif f.tag == "CoordinateLimitForce":
                passive.append(self.limit_force(f))
            elif f.tag == "SpringGeneralizedForce":
                passive.append(self.spring(f))
            else:
                self.fail(f, f"force type not supported; myodyn imports {', '.join(MUSCLES)}, "
                             f"CoordinateLimitForce and SpringGeneralizedForce")
        if unsupported and not self.skip_unsupported:
            raise UnsupportedPath(
                f"{self.source}: {len(unsupported)} of {len(unsupported) + len(muscles)} muscles have paths myodyn "
                f"cannot reproduce:\n" + "\n".join(f"  {name}: {why.removeprefix(self.source + ': ')}"
                                               for name, why in unsupported.items())
                + f"\nthe other muscles ({', '.join(m.name for m in muscles) or 'none'}) are supported; load with "
                  f"myodyn.load(path, skip_unsupported=True) (command line: --skip-unsupported) to leave these out")
        return self.build(model_el, Model, name=self.name(model_el, self.path.stem), skeleton=skeleton,
                          muscles=tuple(muscles), passive_forces=tuple(passive), source=self.source,
                          omitted=unsupported)

    def build(self, el, fn, **kwargs):
        try:
            return fn(**kwargs)
        except ModelError as e:
            self.fail(el, str(e))

    def joints(self, joint_els):
        joints, placed = [], set()
        pending = list(joint_els)
        for _ in range(len(pending) + 1):        # welds and pins in any order, parents first
            rest = []
            for j in pending:
                frames = {}
                fr = j.find("frames")
                for f in ([] if fr is None else list(fr)):
                    if f.tag != "PhysicalOffsetFrame":
                        self.fail(f, "only PhysicalOffsetFrame joint frames are supported")
                    frames[f.get("name")] = (f, self.text(f, "socket_parent"))
                parent_ref, child_ref = self.text(j, "socket_parent_frame"), self.text(j, "socket_child_frame")
                parent_body = self._frame_body(frames, parent_ref, j)
                if parent_body != "ground" and parent_body not in self.ground_fixed and parent_body not in placed:
                    rest.append(j)
                    continue
                local = {n: self.compose(self.resolve(p, f), self.frame_offset(f)) for n, (f, p) in frames.items()}
                pf = self.resolve(parent_ref, j, local)
                cf = self.resolve(child_ref, j, local)
                child = self._frame_body(frames, child_ref, j)
                if cf[0] != child:
                    self.fail(j, "child frame must belong to the child body")
                if j.tag == "WeldJoint":
                    # child body fixed in ground: T_ground_child = T_pf * inverse(T_cf)
                    if pf[0] != "ground":
                        self.fail(j, f"a WeldJoint to the moving body '{pf[0]}' is not supported (welds to ground "
                                     f"only; merge the bodies)")
                    R = pf[2] @ cf[2].T
                    self.ground_fixed[child] = (pf[0], tuple(np.asarray(pf[1]) - R @ np.asarray(cf[1])), R)
                    continue
                coord, axis = self.pin_coordinate(j)
                placed.add(child)
                joints.append(self.build(j, PinJoint, name=self.name(j), parent=pf[0], child=child,
                                         coordinate=coord, location_in_parent=pf[1], location_in_child=cf[1],
                                         orientation_in_parent=body_fixed_xyz(pf[2]),
                                         orientation_in_child=body_fixed_xyz(cf[2]), axis=axis))
            if not rest:
                return joints
            if len(rest) == len(pending):
                break
            pending = rest
        j = pending[0]
        self.fail(j, "joint does not connect to ground through the other joints (a loop or a missing parent)")

    def _frame_body(self, frames, ref, j):
        """The body (or "ground") a joint's frame reference ``ref`` is fixed to, following the joint's own
        frames (``frames``: name -> (element, socket_parent)); a chain of them that comes back on itself
        is an error naming the frames."""
        chain = []
        while ref in frames:
            if ref in chain:
                self.fail(j, f"joint frames refer to each other in a loop: {' -> '.join(chain + [ref])} (each "
                             f"frame's <socket_parent> must lead to a body or ground)")
            chain.append(ref)
            ref = frames[ref][1]
        parts = [p for p in ref.split("/") if p]
        if parts and parts[0] == "ground":
            return "ground"
        if len(parts) >= 2 and parts[0] == "bodyset":
            return parts[1]
        if ref in self.body_els:
            return ref
        self.fail(j, f"frame '{ref}' not understood")

    def pin_coordinate(self, j):
        """The joint's Coordinate and its rotation axis (3,) in the joint frames."""
        coords = self.objects(j.find("coordinates")) if j.find("coordinates") is not None else []
        coords = [c for c in (j.find("coordinates") or [])] if not coords else coords
        axis = (0.0, 0.0, 1.0)
        if j.tag == "PinJoint":
            if len(coords) != 1:
                self.fail(j, f"a PinJoint needs exactly one Coordinate, got {len(coords)}")
        elif j.tag == "CustomJoint":
            if len(coords) != 1:
                self.fail(j, f"only CustomJoints with one Coordinate (a rotation about one axis) are supported; it has "
                             f"{len(coords)}")
            axis = self.custom_joint_axis(j)
        else:
            self.fail(j, "joint type not supported; myodyn imports PinJoint, CustomJoint (one rotation about one axis) "
                         "and WeldJoint")
        c = coords[0]
        if c.tag != "Coordinate":
            self.fail(c, "expected a Coordinate")
        mt = self.text(c, "motion_type", "rotational")
        if mt != "rotational":
            self.fail(c, f"motion_type {mt} not supported (rotational only)")
        # OpenSim 4.6 Coordinate defaults: range [-10, 10], clamped false
        coord = self.build(c, Coordinate, name=self.name(c), default_value=self.number(c, "default_value", 0.0),
                           range=self.numbers(c, "range", 2, (-10.0, 10.0)),
                           clamped=self.flag(c, "clamped", False), locked=self.flag(c, "locked", False))
        return coord, axis

    def custom_joint_axis(self, j):
        """The axis of a CustomJoint's one rotational TransformAxis driven by its coordinate
        (LinearFunction 1 0); every other TransformAxis must be Constant 0."""
        st = j.find("SpatialTransform")
        if st is None:
            self.fail(j, "CustomJoint without SpatialTransform")
        used = []
        for ax in st:
            coords = (ax.findtext("coordinates") or "").split()
            axis = self.numbers(ax, "axis", 3, (0, 0, 1))
            fn = ax.find("function")                    # OpenSim 3 layout: <function><LinearFunction>
            if fn is not None and len(fn):
                fn_el = fn[0]
            else:                                      # OpenSim 4 layout: <LinearFunction name="function">
                fn_el = next((c for c in ax if c.tag not in ("coordinates", "axis")), None)
            if coords:
                used.append((ax, axis))
                if not ax.get("name", "").startswith("rotation"):
                    self.fail(ax, "a coordinate drives a translation: myodyn's joints rotate (only a rotation "
                                  "TransformAxis equal to its coordinate, LinearFunction 1 0, is supported)")
                coef = self.numbers(fn_el, "coefficients", 2, (1, 0)) if fn_el is not None and fn_el.tag == "LinearFunction" else None
                if coef is None or not np.allclose(coef, (1, 0)):
                    self.fail(ax, "only a rotation equal to its coordinate (LinearFunction 1 0) is supported")
                if not np.linalg.norm(axis) > 0:
                    self.fail(ax, f"<axis> must be a non-zero vector, got {axis}")
            elif fn_el is not None:
                value = self.number(fn_el, "value", 0.0) if fn_el.tag == "Constant" else None
                if value is None or abs(value) > 1e-15:
                    self.fail(ax, "a transform axis without coordinate must be Constant 0")
        if len(used) != 1:
            self.fail(j, f"CustomJoint must move one rotation; it uses {len(used)} axes")
        return used[0][1]

    # -- wrap objects --------------------------------------------------------------------------------
    def collect_wrap_objects(self, model_el):
        """name -> (element, WrapCylinder, _INACTIVE or None) over the WrapObjectSets of Ground, the bodies and
        the bodies' PhysicalOffsetFrames (OpenSim looks a PathWrap's wrap_object up in all frames)."""
        owners = []
        ground = model_el.find("Ground")
        if ground is not None:
            owners.append((ground, "/ground"))
        for name, b in self.body_els.items():
            owners.append((b, f"/bodyset/{name}"))
            comps = b.find("components")
            for f in ([] if comps is None else list(comps)):
                if f.tag == "PhysicalOffsetFrame":
                    owners.append((f, f"/bodyset/{name}/{f.get('name')}"))
        found = {}
        for owner, ref in owners:
            for w in self.objects(owner.find("WrapObjectSet")):
                name = w.get("name")
                if name in found:
                    self.fail(w, f"a second wrap object named '{name}' (the first is at "
                                 f"line {self.lines.get(id(found[name][0]), '?')})")
                cyl = (self.wrap_cylinder(w, self.resolve(ref, w)) if w.tag == "WrapCylinder" else
                       self.wrap_ellipsoid(w, self.resolve(ref, w)) if w.tag == "WrapEllipsoid" else None)
                found[name] = (w, cyl)
        return found

    def placed(self, w, frame):
        """A wrap object's translation and xyz_body_rotation composed with the frame it is given in."""
        t = self.numbers(w, "translation", 3, (0, 0, 0))
        rot = self.numbers(w, "xyz_body_rotation", 3, (0, 0, 0))
        body, tf, R = frame
        if not np.array_equal(R, _I3) or any(tf):
            t = tuple(float(v) for v in np.asarray(tf) + R @ np.asarray(t))
            if not np.array_equal(R, _I3):
                rot = body_fixed_xyz(R @ np.array(rotation_matrix(rot)))
        return body, t, rot

    def wrap_ellipsoid(self, w, frame):
        """A WrapEllipsoid element in its frame -> WrapEllipsoid in the body (or _INACTIVE)."""
        body, t, rot = self.placed(w, frame)
        if not self.flag(w, "active", True):
            return _INACTIVE
        return self.build(w, WrapEllipsoid, name=self.name(w), body=body, translation=t, rotation=rot,
                          dimensions=self.numbers(w, "dimensions", 3, (0.05, 0.05, 0.05)),
                          quadrant=self.text(w, "quadrant", "Unassigned"))

    def wrap_cylinder(self, w, frame):
        """A WrapCylinder element in its frame (body, translation (3,), R) -> WrapCylinder in the body."""
        body, t, rot = self.placed(w, frame)
        if not self.flag(w, "active", True):
            return _INACTIVE
        return self.build(w, WrapCylinder, name=self.name(w), body=body, translation=t, rotation=rot,
                          radius=self.number(w, "radius", 1.0), length=self.number(w, "length", 1.0),
                          quadrant=self.text(w, "quadrant", "Unassigned"))

    def path_wraps(self, gp, points):
        """The GeometryPath's PathWrapSet -> (((WrapCylinder or WrapEllipsoid, range), ...) for the active
        wrap objects, positions in the set of the PathWraps over inactive ones)."""
        wraps, pws, n_points = [], self.objects(gp.find("PathWrapSet")), len(points)
        problems, inactive = [], []
        for position, pw in enumerate(pws):
            if pw.tag != "PathWrap":
                self.fail(pw, "only PathWrap entries are supported in a PathWrapSet")
            target = self.text(pw, "wrap_object")
            method = self.text(pw, "method", "hybrid")
            if method not in WRAP_METHODS:
                self.fail(pw, f"<method> must be hybrid, midpoint or axial, got {method!r}")
            raw = self.numbers(pw, "range", 2, (-1, -1))
            if any(v != int(v) for v in raw):
                self.fail(pw, f"<range> must be two integers (path point numbers from 1; -1 = first/last), got {raw}")
            first, last = int(raw[0]), int(raw[1])
            lo, hi = (first if first >= 1 else 1), (last if last >= 1 else n_points)
            if not (1 <= lo <= hi <= n_points):
                self.fail(pw, f"<range> {first} {last} must be point numbers 1..{n_points} with first <= last "
                              f"(-1 = the first/last point)")
            if target not in self.wrap_objects:
                self.fail(pw, f"wrap object '{target}' not found in the WrapObjectSets of Ground, the bodies and "
                              f"their frames")
            w, cyl = self.wrap_objects[target]
            if w.tag == "WrapEllipsoid" and method != "hybrid" and cyl is not _INACTIVE:
                problems.append(f"PathWrap '{pw.get('name')}': method {method} over WrapEllipsoid '{target}' is not "
                                f"supported (hybrid only; OpenSim's midpoint and axial methods reuse the previous "
                                f"wrap's tangent points, so their length depends on the path's history)")
                continue
            if w.tag not in ("WrapCylinder", "WrapEllipsoid"):
                kind = "wrap object type" if w.tag in WRAP_OBJECTS else "element"
                problems.append(f"line {self.lines.get(id(w), '?')}: {w.tag} '{target}' (PathWrap '{pw.get('name')}'): "
                                f"{kind} not supported: myodyn wraps paths over WrapCylinder and WrapEllipsoid")
                continue
            if cyl is _INACTIVE:            # OpenSim skips wrap objects with active = false (but counts them)
                inactive.append(position)
                continue
            wraps.append((cyl, (first, last)))
        if problems:
            raise UnsupportedPath(f"{self.where(gp)}: " + "; ".join(problems))
        return tuple(wraps), tuple(inactive)

    # -- paths -----------------------------------------------------------------------------------
    def muscle_path(self, muscle_el):
        gp = muscle_el.find("GeometryPath")
        if gp is None:
            self.fail(muscle_el, "muscle without <GeometryPath>")
        points = []
        for p in self.objects(gp.find("PathPointSet")):
            frame = self.resolve(self.text(p, "socket_parent_frame"), p)
            if p.tag == "PathPoint":
                body, loc = self.point_in(frame, self.numbers(p, "location", 3))
                points.append(PathPoint(p.get("name"), body, loc))
            elif p.tag == "ConditionalPathPoint":
                body, loc = self.point_in(frame, self.numbers(p, "location", 3))
                coord = self.text(p, "socket_coordinate").split("/")[-1]
                self.known_coordinate(p, coord)
                points.append(ConditionalPathPoint(p.get("name"), body, loc, coordinate=coord,
                                                   range=self.numbers(p, "range", 2)))
            elif p.tag == "MovingPathPoint":
                if not np.array_equal(frame[2], _I3) or any(frame[1]):
                    self.fail(p, "a MovingPathPoint must be given in a body frame, not an offset frame")
                fns, coords = [], []
                for axis in "xyz":
                    el = p.find(f"{axis}_location")
                    fns.append(None if el is None or not len(el) else self.function(el[0]))
                    c = (p.findtext(f"socket_{axis}_coordinate") or "").split("/")[-1]
                    if fns[-1] is not None:
                        self.known_coordinate(p, c)
                    coords.append(c)
                loc = self.numbers(p, "location", 3, (0, 0, 0))
                # OpenSim evaluates the functions at the coordinate limited to its range
                ranges = tuple(self.coordinates[c].range if c in self.coordinates else None for c in coords)
                points.append(MovingPathPoint(p.get("name"), frame[0], loc, functions=tuple(fns),
                                              coordinates=tuple(coords), clamp_to=ranges))
            else:
                self.fail(p, "path point type not supported (PathPoint, ConditionalPathPoint, MovingPathPoint)")
        if len(points) < 2:
            self.fail(gp, f"a path needs at least 2 points, got {len(points)}")
        wraps, inactive = self.path_wraps(gp, points)
        return MusclePath(points=tuple(points), wraps=wraps, inactive_wraps=inactive)

    def known_coordinate(self, el, name):
        if name not in self.coordinates:
            self.fail(el, f"unknown coordinate '{name}'; coordinates are {', '.join(self.coordinates)}")

    def function(self, el):
        if el.tag == "Constant":
            return Constant(self.number(el, "value"))
        if el.tag == "LinearFunction":
            a, b = self.numbers(el, "coefficients", 2)
            return Linear(a, b)
        if el.tag in ("PiecewiseLinearFunction", "SimmSpline"):
            x = tuple(float(v) for v in self.text(el, "x").split())
            y = tuple(float(v) for v in self.text(el, "y").split())
            if el.tag == "PiecewiseLinearFunction":
                return self.build(el, PiecewiseLinearFunction, x=x, y=y)
            from ..muscle.curves.simm_spline import SimmSpline
            return self.build(el, SimmSpline, x=x, y=y)
        self.fail(el, "function type not supported (Constant, LinearFunction, PiecewiseLinearFunction, SimmSpline)")

    # -- forces ----------------------------------------------------------------------------------
    def coordinate_of(self, el):
        name = self.text(el, "coordinate")
        self.known_coordinate(el, name)
        return name

    def limit_force(self, el):
        deg = math.pi / 180.0     # CoordinateLimitForce takes degrees for rotational coordinates
        return self.build(el, CoordinateLimitForce, name=self.name(el), coordinate=self.coordinate_of(el),
                          upper_stiffness=self.number(el, "upper_stiffness", 1.0) / deg,
                          upper_limit=self.number(el, "upper_limit", 0.0) * deg,
                          lower_stiffness=self.number(el, "lower_stiffness", 1.0) / deg,
                          lower_limit=self.number(el, "lower_limit", 0.0) * deg,
                          damping=self.number(el, "damping", 0.001) / deg,
                          transition=self.number(el, "transition", 0.1) * deg)

    def spring(self, el):
        return self.build(el, SpringGeneralizedForce, name=self.name(el), coordinate=self.coordinate_of(el),
                          stiffness=self.number(el, "stiffness", 0.0), rest_length=self.number(el, "rest_length", 0.0),
                          viscosity=self.number(el, "viscosity", 0.0))

    def muscle(self, el):
        kind = el.tag
        params = {k: self.number(el, k, v) for k, v in MUSCLE_DEFAULTS.items()}
        if self.flag(el, "ignore_tendon_compliance", False) and kind not in ("DeGrooteFregly2016Muscle", "RigidTendonMuscle"):
            self.fail(el, f"ignore_tendon_compliance is not supported for {kind}")
        if kind == "Thelen2003Muscle":
            if self.flag(el, "ignore_activation_dynamics", False):
                self.fail(el, "ignore_activation_dynamics is not supported for Thelen2003Muscle (OpenSim throws too)")
            if abs(self.number(el, "fv_linear_extrap_threshold", 0.95) - 0.95) > 1e-12:
                self.fail(el, "fv_linear_extrap_threshold other than 0.95 is not supported")
            curves = self.build(el, Thelen2003Curves, kshape_active=self.number(el, "KshapeActive", 0.45),
                                kshape_passive=self.number(el, "KshapePassive", 5.0),
                                fmax_muscle_strain=self.number(el, "FmaxMuscleStrain", 0.6),
                                fmax_tendon_strain=self.number(el, "FmaxTendonStrain", 0.04),
                                af=self.number(el, "Af", 0.25), flen=self.number(el, "Flen", 1.4))
            activation = self.build(el, FirstOrderActivation,
                                    activation_time_constant=self.number(el, "activation_time_constant", 0.015),
                                    deactivation_time_constant=self.number(el, "deactivation_time_constant", 0.050),
                                    minimum_activation=self.number(el, "minimum_activation", 0.01))
            formulation = FiberLength()
        elif kind == "DeGrooteFregly2016Muscle":
            for tag, default, what in (("fiber_damping", 0.0, "fiber_damping other than 0"),
                                       ("active_force_width_scale", 1.0, "active_force_width_scale other than 1")):
                if abs(self.number(el, tag, default) - default) > 1e-15:
                    self.fail(el, f"{what} is not supported yet")
            if self.flag(el, "ignore_passive_fiber_force", False):
                self.fail(el, "ignore_passive_fiber_force is not supported yet")
            mode = self.text(el, "tendon_compliance_dynamics_mode", "explicit")
            if mode != "explicit":
                self.fail(el, f"tendon_compliance_dynamics_mode '{mode}' is not supported (explicit only; implicit is Moco's)")
            curves = self.build(el, DeGroote2016Curves,
                                passive_fiber_strain_at_one_norm_force=self.number(el, "passive_fiber_strain_at_one_norm_force", 0.6),
                                tendon_strain_at_one_norm_force=self.number(el, "tendon_strain_at_one_norm_force", 0.049))
            if self.flag(el, "ignore_activation_dynamics", False):
                activation = NoActivationDynamics()
            else:
                activation = self.build(el, SmoothActivation,
                                        activation_time_constant=self.number(el, "activation_time_constant", 0.015),
                                        deactivation_time_constant=self.number(el, "deactivation_time_constant", 0.060),
                                        smoothing=self.number(el, "activation_dynamics_smoothing", 0.1))
            formulation = RigidTendon() if self.flag(el, "ignore_tendon_compliance", False) else TendonForce()
        elif kind == "RigidTendonMuscle":
            from ..muscle.curves.rigid_tendon_simm import SimmSplineCurves
            from ..muscle.curves.simm_spline import SimmSpline
            spl = {}
            for tag in ("active_force_length_curve", "passive_force_length_curve", "force_velocity_curve"):
                c = el.find(tag)
                if c is not None and len(c):
                    f = self.function(c[0])
                    if not isinstance(f, SimmSpline):
                        self.fail(c[0], f"{tag}: only SimmSpline curves are supported")
                    spl[tag] = f
            curves = self.build(el, SimmSplineCurves, **spl)
            activation, formulation = NoActivationDynamics(), RigidTendon(path_speed_as_fiber_velocity=True)
        elif kind == "Millard2012EquilibriumMuscle":
            return self.millard(el, params)
        return self.build(el, Muscle, name=self.name(el), path=self.muscle_path(el), curves=curves,
                          formulation=formulation, activation=activation, **params)

    def millard(self, el, params):
        """Millard2012EquilibriumMuscle: quintic Bezier curves, first-order activation, damped fiber."""
        from ..muscle.curves.millard2012 import Millard2012Curves

        curve_props = {
            "ActiveForceLengthCurve": {"min_norm_active_fiber_length": "min_norm_active_fiber_length",
                                       "transition_norm_fiber_length": "transition_norm_fiber_length",
                                       "max_norm_active_fiber_length": "max_norm_active_fiber_length",
                                       "shallow_ascending_slope": "shallow_ascending_slope",
                                       "minimum_value": "active_minimum_value"},
            "ForceVelocityCurve": {k: k for k in ("concentric_slope_at_vmax", "concentric_slope_near_vmax",
                                                  "isometric_slope", "eccentric_slope_at_vmax",
                                                  "eccentric_slope_near_vmax", "max_eccentric_velocity_force_multiplier",
                                                  "concentric_curviness", "eccentric_curviness")},
            "FiberForceLengthCurve": {"strain_at_zero_force": "passive_strain_at_zero_force",
                                      "strain_at_one_norm_force": "passive_strain_at_one_norm_force",
                                      "stiffness_at_low_force": "passive_stiffness_at_low_force",
                                      "stiffness_at_one_norm_force": "passive_stiffness_at_one_norm_force",
                                      "curviness": "passive_curviness"},
            "TendonForceLengthCurve": {"strain_at_one_norm_force": "tendon_strain_at_one_norm_force",
                                       "stiffness_at_one_norm_force": "tendon_stiffness_at_one_norm_force",
                                       "norm_force_at_toe_end": "tendon_norm_force_at_toe_end",
                                       "curviness": "tendon_curviness"},
        }
        values = {"active_minimum_value": 0.1}        # the ActiveForceLengthCurve class default
        for tag, props in curve_props.items():
            c = el.find(tag)
            if c is None:
                continue
            for child in c:
                if child.tag in props:
                    if child.text and child.text.strip():
                        values[props[child.tag]] = self.number(c, child.tag)
                elif child.tag not in ("FunctionSet",):
                    self.fail(c, f"property <{child.tag}> not understood")
        damping = self.number(el, "fiber_damping", 0.1)
        damped = damping >= 0.001        # OpenSim: below 0.001 the undamped (classic Hill) model is used
        if damped:   # OpenSim's damped model drops the active floor and the end slopes of f_V
            values["active_minimum_value"] = 0.0
            values["concentric_slope_at_vmax"] = 0.0
            values["eccentric_slope_at_vmax"] = 0.0
        curves = self.build(el, Millard2012Curves, **values)
        if not damped:
            curves = curves.opensim_undamped()
        a0 = params["pennation_angle_at_optimal"]
        alpha_max = self.number(el, "maximum_pennation_angle", math.acos(0.1))
        l_min = max(curves.min_norm_active_fiber_length, math.sin(a0) / math.sin(alpha_max) if a0 > 0 else 0.0)
        if self.flag(el, "ignore_tendon_compliance", False):
            self.fail(el, "ignore_tendon_compliance is not supported for Millard2012EquilibriumMuscle yet")
        if self.flag(el, "ignore_activation_dynamics", False):
            activation = NoActivationDynamics()
        else:
            activation = self.build(el, FirstOrderActivation,
                                    activation_time_constant=self.number(el, "activation_time_constant", 0.010),
                                    deactivation_time_constant=self.number(el, "deactivation_time_constant", 0.040),
                                    minimum_activation=self.number(el, "minimum_activation", 0.01),
                                    limit_initial=True)
        formulation = self.build(el, FiberLength, fiber_damping=damping if damped else 0.0,
                                 minimum_normalized_fiber_length=l_min)
        return self.build(el, Muscle, name=self.name(el), path=self.muscle_path(el), curves=curves,
                          formulation=formulation, activation=activation, **params)


def load_osim(path, skip_unsupported=False):
    """Read an OpenSim .osim file into a :class:`myodyn.model.Model` (no OpenSim needed).

    A muscle whose path myodyn cannot reproduce (a wrap object type it lacks, an ellipsoid wrap
    method other than hybrid) is an :class:`UnsupportedPath` error listing every such muscle
    and why; with ``skip_unsupported=True`` those muscles are left out and listed in
    ``model.omitted`` {name: reason}."""
    return _Importer(path, skip_unsupported).load()

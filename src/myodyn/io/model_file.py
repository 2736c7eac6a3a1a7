"""Model files (YAML): a human-readable description of a one-segment model in SI units.

Angles may be written in degrees (``30 deg``); per-angle quantities too (``5 /deg``, i.e.
per degree, for stiffness and damping). See ``myodyn/models/elbow.yaml`` for the format.
Every error names the file and the field path, e.g. ``elbow.yaml: muscles.flexor.path[1].body``.
"""
from __future__ import annotations

import math
import re
from pathlib import Path

from ..errors import ModelError
from ..forces import CoordinateLimitForce, SpringGeneralizedForce
from ..geometry import Path as MusclePath
from ..geometry import PathPoint
from ..muscle.activation import ACTIVATION_MODELS
from ..muscle.curves import CURVE_SETS
from ..muscle.musculotendon import FORMULATIONS, Muscle
from ..skeleton import Body, Coordinate, PinJoint, Skeleton
from ..names import name_problem
from .yaml_doc import read_yaml

_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


class _Reader:
    def __init__(self, source):
        self.source = source

    def fail(self, where, message):
        raise ModelError(f"{self.source}: {where}: {message}")

    def mapping(self, value, where, allowed=None, required=()):
        if not isinstance(value, dict):
            self.fail(where, f"expected a mapping, got {type(value).__name__}")
        if allowed is not None:
            unknown = sorted(set(value) - set(allowed))
            if unknown:
                self.fail(where, f"unknown field(s) {unknown}; allowed: {sorted(allowed)}")
        missing = [k for k in required if k not in value]
        if missing:
            self.fail(where, f"missing required field(s) {missing}")
        return value

    def number(self, value, where, kind="plain"):
        """kind: 'plain' (SI number), 'angle' (rad or 'X deg'), 'per_angle' (per rad or 'X /deg')."""
        if isinstance(value, bool):
            self.fail(where, f"expected a number, got {value!r}")
        if isinstance(value, (int, float)):
            v = float(value)
        elif isinstance(value, str):
            m = re.fullmatch(rf"\s*({_NUM})\s*(.*?)\s*", value)
            if not m:
                self.fail(where, f"expected a number (SI) or a number with a unit, got {value!r}")
            v, unit = float(m.group(1)), m.group(2).replace(" ", "")
            if unit in ("", "rad") or (kind == "per_angle" and unit.endswith("/rad")):
                pass
            elif kind == "angle" and unit in ("deg", "degree", "degrees"):
                v = math.radians(v)
            elif kind == "per_angle" and (unit.endswith("/deg") or unit.endswith("/(deg/s)")):
                v = v * 180.0 / math.pi
            else:
                allowed = {"plain": "a plain SI number", "angle": "rad or deg",
                           "per_angle": "per rad or per deg (e.g. '5 N*m/deg')"}[kind]
                self.fail(where, f"unit '{m.group(2)}' not understood; allowed: {allowed}")
        else:
            self.fail(where, f"expected a number, got {type(value).__name__}")
        if not math.isfinite(v):
            self.fail(where, f"must be finite, got {value!r}")
        return v

    def name(self, value, where):
        """``value`` checked as a component's name (:func:`myodyn.names.name_problem`)."""
        problem = name_problem(value)
        if problem:
            self.fail(where, problem)
        return value

    def word(self, value, where, allowed, what):
        """``value`` as one of ``allowed`` (``what``: "body", "curve set" ...): a text."""
        if not isinstance(value, str) or value not in allowed:
            self.fail(where, f"unknown {what} {value!r}; allowed: {sorted(allowed)}")
        return value

    def vector(self, value, where, n=3):
        if not isinstance(value, (list, tuple)) or len(value) != n:
            self.fail(where, f"expected a list of {n} numbers, got {value!r}")
        return tuple(self.number(v, f"{where}[{i}]") for i, v in enumerate(value))

    def build(self, where, fn, *args, **kwargs):
        """Call a constructor and prefix its ModelError with the file and field."""
        try:
            return fn(*args, **kwargs)
        except ModelError as e:
            self.fail(where, str(e))


def _muscle(r, name, spec, defaults, bodies):
    where = f"muscles.{name}"
    r.name(name, where)
    fields = {"max_isometric_force", "optimal_fiber_length", "tendon_slack_length", "max_contraction_velocity",
              "pennation_angle_at_optimal", "path", "curves", "formulation", "activation"}
    spec = {**defaults, **r.mapping(spec, where, fields, ("max_isometric_force", "optimal_fiber_length",
                                                         "tendon_slack_length", "path"))}
    points = spec["path"]
    if not isinstance(points, list) or len(points) < 2:
        r.fail(f"{where}.path", "expected a list of at least 2 points (origin ... insertion)")
    pts = []
    for i, pt in enumerate(points):
        w = f"{where}.path[{i}]"
        pt = r.mapping(pt, w, {"name", "body", "location"}, ("body", "location"))
        r.word(pt["body"], f"{w}.body", bodies, "body")
        pts.append(PathPoint(r.name(pt.get("name", f"{name}-P{i + 1}"), f"{w}.name"), pt["body"], r.vector(pt["location"], f"{w}.location")))

    curves = spec.get("curves", "thelen2003")
    curves = {"set": curves} if isinstance(curves, str) else dict(r.mapping(curves, f"{where}.curves"))
    set_name = r.word(curves.pop("set", "thelen2003"), f"{where}.curves.set", CURVE_SETS, "curve set")
    cls = CURVE_SETS[set_name]
    allowed = set(cls.__dataclass_fields__)
    r.mapping(curves, f"{where}.curves", allowed)
    curve_set = r.build(f"{where}.curves", cls, **{k: r.number(v, f"{where}.curves.{k}") for k, v in curves.items()})

    form = r.word(spec.get("formulation", "fiber_length"), f"{where}.formulation", FORMULATIONS, "formulation")

    act = spec.get("activation", {"model": "first_order"})
    act = {"model": act} if isinstance(act, str) else dict(r.mapping(act, f"{where}.activation"))
    model_name = r.word(act.pop("model", "first_order"), f"{where}.activation.model", ACTIVATION_MODELS,
                        "activation model")
    acls = ACTIVATION_MODELS[model_name]
    r.mapping(act, f"{where}.activation", set(acls.__dataclass_fields__))
    activation = r.build(f"{where}.activation", acls, **{k: r.number(v, f"{where}.activation.{k}") for k, v in act.items()})

    return r.build(where, Muscle, name=name, path=MusclePath(tuple(pts)),
                   max_isometric_force=r.number(spec["max_isometric_force"], f"{where}.max_isometric_force"),
                   optimal_fiber_length=r.number(spec["optimal_fiber_length"], f"{where}.optimal_fiber_length"),
                   tendon_slack_length=r.number(spec["tendon_slack_length"], f"{where}.tendon_slack_length"),
                   max_contraction_velocity=r.number(spec.get("max_contraction_velocity", 10.0),
                                                     f"{where}.max_contraction_velocity"),
                   pennation_angle_at_optimal=r.number(spec.get("pennation_angle_at_optimal", 0.0),
                                                       f"{where}.pennation_angle_at_optimal", "angle"),
                   curves=curve_set, formulation=FORMULATIONS[form](), activation=activation)


def _passive(r, name, spec):
    where = f"passive_forces.{name}"
    r.name(name, where)
    spec = r.mapping(spec, where)
    kind = spec.get("type")
    if kind == "coordinate_limit":
        r.mapping(spec, where, {"type", "coordinate", "upper_stiffness", "upper_limit", "lower_stiffness",
                                "lower_limit", "damping", "transition"},
                  ("coordinate", "upper_stiffness", "upper_limit", "lower_stiffness", "lower_limit", "damping", "transition"))
        kinds = dict(upper_stiffness="per_angle", lower_stiffness="per_angle", damping="per_angle",
                     upper_limit="angle", lower_limit="angle", transition="angle")
        return r.build(where, CoordinateLimitForce, name=name, coordinate=r.name(spec["coordinate"], f"{where}.coordinate"),
                       **{k: r.number(spec[k], f"{where}.{k}", kd) for k, kd in kinds.items()})
    if kind == "spring":
        r.mapping(spec, where, {"type", "coordinate", "stiffness", "rest_length", "viscosity"}, ("coordinate",))
        kinds = dict(stiffness="per_angle", rest_length="angle", viscosity="per_angle")
        return r.build(where, SpringGeneralizedForce, name=name, coordinate=r.name(spec["coordinate"], f"{where}.coordinate"),
                       **{k: r.number(spec[k], f"{where}.{k}", kd) for k, kd in kinds.items() if k in spec})
    r.fail(f"{where}.type", f"unknown passive force type {kind!r}; allowed: ['coordinate_limit', 'spring']")


def load_model_file(path):
    """Read a YAML model file into a :class:`myodyn.model.Model`."""
    from ..model import Model

    path = Path(path)
    doc = read_yaml(path, "model file", ModelError)
    r = _Reader(path.name if path.parent.name == "models" and path.parent.parent.name == "myodyn" else str(path))
    doc = r.mapping(doc, "top level", {"name", "description", "gravity", "bodies", "joints", "muscle_defaults",
                                       "muscles", "passive_forces"}, ("bodies", "joints", "muscles"))
    bodies = []
    for name, spec in r.mapping(doc["bodies"], "bodies").items():
        w = f"bodies.{name}"
        r.name(name, w)
        spec = r.mapping(spec, w, {"mass", "mass_center", "inertia"}, ("mass",))
        bodies.append(r.build(w, Body, name=name, mass=r.number(spec["mass"], f"{w}.mass"),
                              mass_center=r.vector(spec.get("mass_center", [0, 0, 0]), f"{w}.mass_center"),
                              inertia=r.vector(spec.get("inertia", [0] * 6), f"{w}.inertia", 6)))
    joints = []
    for name, spec in r.mapping(doc["joints"], "joints").items():
        w = f"joints.{name}"
        r.name(name, w)
        spec = r.mapping(spec, w, {"type", "parent", "child", "coordinate", "location_in_parent", "location_in_child",
                                   "orientation_in_parent", "orientation_in_child"}, ("parent", "child", "coordinate"))
        if spec.get("type", "pin") != "pin":
            r.fail(f"{w}.type", f"unknown joint type {spec['type']!r}; allowed: ['pin']")
        c = r.mapping(spec["coordinate"], f"{w}.coordinate", {"name", "default_value", "range"}, ("name",))
        rng = c.get("range", ["-180 deg", "180 deg"])
        if not isinstance(rng, list) or len(rng) != 2:
            r.fail(f"{w}.coordinate.range", f"expected [min, max], got {rng!r}")
        coord = r.build(f"{w}.coordinate", Coordinate, name=r.name(c["name"], f"{w}.coordinate.name"),
                        default_value=r.number(c.get("default_value", 0.0), f"{w}.coordinate.default_value", "angle"),
                        range=tuple(r.number(v, f"{w}.coordinate.range[{i}]", "angle") for i, v in enumerate(rng)))
        joints.append(r.build(w, PinJoint, name=name, parent=r.name(spec["parent"], f"{w}.parent"),
                              child=r.name(spec["child"], f"{w}.child"), coordinate=coord,
                              location_in_parent=r.vector(spec.get("location_in_parent", [0, 0, 0]), f"{w}.location_in_parent"),
                              location_in_child=r.vector(spec.get("location_in_child", [0, 0, 0]), f"{w}.location_in_child"),
                              orientation_in_parent=r.number(spec.get("orientation_in_parent", 0.0),
                                                             f"{w}.orientation_in_parent", "angle"),
                              orientation_in_child=r.number(spec.get("orientation_in_child", 0.0),
                                                            f"{w}.orientation_in_child", "angle")))
    gravity = r.vector(doc.get("gravity", [0.0, -9.81, 0.0]), "gravity")
    skeleton = r.build("joints", Skeleton, bodies=tuple(bodies), joints=tuple(joints), gravity=gravity)
    body_names = {"ground"} | {b.name for b in bodies}
    defaults = r.mapping(doc.get("muscle_defaults", {}) or {}, "muscle_defaults",
                         {"curves", "formulation", "activation", "max_contraction_velocity", "pennation_angle_at_optimal"})
    muscles = [_muscle(r, name, spec, defaults, body_names) for name, spec in r.mapping(doc["muscles"], "muscles").items()]
    passive = [_passive(r, name, spec) for name, spec in r.mapping(doc.get("passive_forces", {}) or {}, "passive_forces").items()]
    return r.build("model", Model, name=r.name(str(doc.get("name", path.stem)), "name"), skeleton=skeleton, muscles=tuple(muscles),
                   passive_forces=tuple(passive), source=r.source)

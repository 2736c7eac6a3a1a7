"""Rigid bodies on pin joints rotating about the ground z axis (planar, sagittal plane x-y).

One segment (equation 5 of the course):
    I theta'' = M_p(theta, theta') + M_g(theta) + sum_i r_i(theta) F_i + M_ext(t),
with I the moment of inertia about the joint axis (parallel-axis theorem) and
M_g = (r_com x m g)_z, r_com the joint-to-centre-of-mass vector in ground.
Chains of several pin joints are the next step (a mass matrix M(q)); this module keeps the
interface of one: ``mass_matrix``, ``bias`` and ``gravity`` of the generalised coordinates.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import _ops as op
from ..errors import ModelError


def _vec3(owner, name, value):
    v = tuple(float(x) for x in np.asarray(value, dtype=float).ravel())
    if len(v) != 3:
        raise ModelError(f"{owner}: {name} must have 3 components, got {value}")
    return v


@dataclass(frozen=True)
class Body:
    """A rigid body. ``mass`` kg; ``mass_center`` (3,) m in the body frame; ``inertia``
    (Ixx, Iyy, Izz, Ixy, Ixz, Iyz) kg m^2 about the centre of mass, in the body frame."""

    name: str
    mass: float
    mass_center: tuple = (0.0, 0.0, 0.0)
    inertia: tuple = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def __post_init__(self):
        if not (isinstance(self.mass, (int, float)) and self.mass > 0):
            raise ModelError(f"body {self.name}: mass must be > 0 kg, got {self.mass}")
        object.__setattr__(self, "mass_center", _vec3(f"body {self.name}", "mass_center", self.mass_center))
        inertia = tuple(float(x) for x in np.asarray(self.inertia, dtype=float).ravel())
        if len(inertia) != 6:
            raise ModelError(f"body {self.name}: inertia must be (Ixx, Iyy, Izz, Ixy, Ixz, Iyz), got {self.inertia}")
        if min(inertia[:3]) < 0:
            raise ModelError(f"body {self.name}: principal moments of inertia must be >= 0 kg m^2, got {inertia[:3]}")
        object.__setattr__(self, "inertia", inertia)


@dataclass(frozen=True)
class Coordinate:
    """A joint angle. Values in rad; ``range`` (min, max) rad. ``locked``: held at its value
    (no acceleration). ``clamped``: initial values must lie in ``range`` (OpenSim's flag; like
    OpenSim, forward dynamics does not enforce it: joint limits are forces)."""

    name: str
    default_value: float = 0.0
    range: tuple = (-math.pi, math.pi)
    clamped: bool = False
    locked: bool = False

    def __post_init__(self):
        lo, hi = (float(x) for x in self.range)
        if not lo < hi:
            raise ModelError(f"coordinate {self.name}: range must be (min, max) with min < max, got {self.range}")
        object.__setattr__(self, "range", (lo, hi))


@dataclass(frozen=True)
class PinJoint:
    """Rotation of ``child`` relative to ``parent`` about z by the coordinate's angle.

    The joint centre is ``location_in_parent`` (3,) m in the parent frame and
    ``location_in_child`` (3,) m in the child frame; ``orientation_in_parent`` and
    ``orientation_in_child`` rotate the joint frames about z (rad).
    """

    name: str
    parent: str
    child: str
    coordinate: Coordinate
    location_in_parent: tuple = (0.0, 0.0, 0.0)
    location_in_child: tuple = (0.0, 0.0, 0.0)
    orientation_in_parent: float = 0.0
    orientation_in_child: float = 0.0

    def __post_init__(self):
        for name in ("location_in_parent", "location_in_child"):
            object.__setattr__(self, name, _vec3(f"joint {self.name}", name, getattr(self, name)))


def _rotate(angle, x, y):
    c, s = op.cos(angle), op.sin(angle)
    return c * x - s * y, s * x + c * y


@dataclass(frozen=True)
class Skeleton:
    """Bodies connected to ``ground`` by pin joints; gravity (3,) m/s^2 in ground."""

    bodies: tuple
    joints: tuple
    gravity: tuple = (0.0, -9.81, 0.0)
    _body_index: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "bodies", tuple(self.bodies))
        object.__setattr__(self, "joints", tuple(self.joints))
        object.__setattr__(self, "gravity", _vec3("model", "gravity", self.gravity))
        names = [b.name for b in self.bodies]
        if "ground" in names or len(set(names)) != len(names):
            raise ModelError(f"body names must be unique and not 'ground', got {names}")
        if len(self.joints) != 1 or len(self.bodies) != 1:
            raise ModelError(
                f"this version simulates one segment on one pin joint; the model has {len(self.bodies)} "
                f"bodies and {len(self.joints)} joints (planar chains are planned)")
        j = self.joints[0]
        if j.parent != "ground" or j.child != self.bodies[0].name:
            raise ModelError(f"joint {j.name}: must connect parent 'ground' to child '{self.bodies[0].name}', "
                             f"got {j.parent} -> {j.child}")
        object.__setattr__(self, "_body_index", {b.name: i for i, b in enumerate(self.bodies)})

    @property
    def coordinates(self) -> tuple:
        return tuple(j.coordinate for j in self.joints)

    def coordinate_paths(self) -> list[str]:
        """OpenSim paths of the coordinates, e.g. /jointset/elbow/elbow_flexion."""
        return [f"/jointset/{j.name}/{j.coordinate.name}" for j in self.joints]

    def coordinate_index(self, name: str) -> int:
        names = [c.name for c in self.coordinates]
        if name not in names:
            raise ModelError(f"unknown coordinate '{name}'; coordinates are {', '.join(names)}")
        return names.index(name)

    def point_in_ground(self, body, location, q):
        """Position (3,) in ground, m, of a point fixed in ``body`` at ``location`` (body frame)."""
        if body == "ground":
            return tuple(location)
        if body not in self._body_index:
            raise ModelError(f"unknown body '{body}'; bodies are ground, {', '.join(self._body_index)}")
        j = self.joints[0]
        # point relative to the joint centre, in the child's joint frame
        x, y = _rotate(-j.orientation_in_child, location[0] - j.location_in_child[0],
                       location[1] - j.location_in_child[1])
        x, y = _rotate(q[0] + j.orientation_in_parent, x, y)
        return (j.location_in_parent[0] + x, j.location_in_parent[1] + y, location[2])

    def joint_inertia(self):
        """I about the joint axis, kg m^2: I_zz,com + m |c - joint|^2 (parallel-axis theorem)."""
        b, j = self.bodies[0], self.joints[0]
        dx = b.mass_center[0] - j.location_in_child[0]
        dy = b.mass_center[1] - j.location_in_child[1]
        return b.inertia[2] + b.mass * (dx * dx + dy * dy)

    def mass_matrix(self, q):
        """M(q), (1, 1) kg m^2, as nested lists."""
        return [[self.joint_inertia()]]

    def bias(self, q, qd):
        """Coriolis and centrifugal generalised forces c(q, q'), N m: none for one segment."""
        return [0.0]

    def gravity_moment(self, q):
        """M_g(q) = (r_com x m g)_z, N m (r_com from the joint centre to the centre of mass)."""
        b = self.bodies[0]
        com = self.point_in_ground(b.name, b.mass_center, q)
        centre = self.joints[0].location_in_parent
        rx, ry = com[0] - centre[0], com[1] - centre[1]
        gx, gy = self.gravity[0], self.gravity[1]
        return [b.mass * (rx * gy - ry * gx)]

    def equation(self):
        b, j = self.bodies[0], self.joints[0]
        c = j.coordinate.name
        text = (f"I {c}'' = M_p({c}, {c}') + M_g({c}) + sum_i r_i({c}) F_i + M_ext(t),  I = {self.joint_inertia():.6g} kg m^2, "
                f"M_g = (r_com x m g)_z, m = {b.mass:g} kg")
        latex = (r"I\,\ddot\theta = M_p(\theta,\dot\theta) + M_g(\theta) + \sum_i r_i(\theta) F_i + M_{ext}(t),"
                 r"\quad I = %.6g\ \mathrm{kg\,m^2},\ m = %g\ \mathrm{kg}" % (self.joint_inertia(), b.mass))
        return text, latex

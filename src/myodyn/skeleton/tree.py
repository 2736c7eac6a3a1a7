"""Rigid bodies on pin joints in a tree rooted at ground: kinematics and equations of motion.

One segment (equation 5 of the course):
    I theta'' = M_p(theta, theta') + M_g(theta) + sum_i r_i(theta) F_i + M_ext(t),
with I the moment of inertia about the joint axis (parallel-axis theorem) and
M_g = (r_com x m g) . n, r_com the joint-to-centre-of-mass vector in ground, n the axis.
Chains and trees (the course's two connected bodies, OpenSim's arm26):
    M(q) q'' + c(q, q') = g(q) + tau_passive + R(q)^T F + tau_ext.
Each joint turns its child about a unit axis fixed in the joint frames (OpenSim's PinJoint: z;
a CustomJoint with one rotation: any axis), so the skeleton is three-dimensional; planar
skeletons (every axis along ground z) also print M(q) in closed form.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import _ops as op
from .. import rotation as rot
from .. import validate
from ..errors import ModelError


def _vec3(owner, name, value, unit="m"):
    return validate.finite_vector(value, owner, name, 3, unit)


@dataclass(frozen=True)
class Body:
    """A rigid body. ``mass`` kg; ``mass_center`` (3,) m in the body frame; ``inertia``
    (Ixx, Iyy, Izz, Ixy, Ixz, Iyz) kg m^2 about the centre of mass, in the body frame."""

    name: str
    mass: float
    mass_center: tuple = (0.0, 0.0, 0.0)
    inertia: tuple = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def __post_init__(self):
        owner = f"body {self.name}"
        object.__setattr__(self, "mass", validate.check("mass", self.mass, owner))
        object.__setattr__(self, "mass_center", _vec3(owner, "mass_center", self.mass_center))
        object.__setattr__(self, "inertia", validate.inertia(self.inertia, owner))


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
        lo, hi = validate.finite_vector(self.range, f"coordinate {self.name}", "range", 2, "rad")
        validate.check("value", self.default_value, f"coordinate {self.name}: default_value")
        if not lo < hi:
            raise ModelError(f"coordinate {self.name}: range must be (min, max) with min < max, got {self.range}")
        object.__setattr__(self, "range", (lo, hi))


def _orientation(owner, name, value):
    """A frame orientation: a number (rad about z) or body-fixed x-y-z angles (3,) rad."""
    if isinstance(value, (int, float)):
        return _vec3(owner, name, (0.0, 0.0, value), "rad")
    return _vec3(owner, name, value, "rad")


@dataclass(frozen=True)
class PinJoint:
    """Rotation of ``child`` relative to ``parent`` by the coordinate's angle about ``axis``.

    The joint frame is at ``location_in_parent`` (3,) m in the parent body with orientation
    ``orientation_in_parent`` (body-fixed x-y-z angles (3,) rad, or one angle about z), and at
    ``location_in_child`` / ``orientation_in_child`` in the child body. ``axis`` (3,): the unit
    rotation axis in the joint frame (OpenSim's PinJoint: z, the default; a CustomJoint's one
    rotational TransformAxis: its axis); it is normalised.
    """

    name: str
    parent: str
    child: str
    coordinate: Coordinate
    location_in_parent: tuple = (0.0, 0.0, 0.0)
    location_in_child: tuple = (0.0, 0.0, 0.0)
    orientation_in_parent: tuple = (0.0, 0.0, 0.0)
    orientation_in_child: tuple = (0.0, 0.0, 0.0)
    axis: tuple = (0.0, 0.0, 1.0)

    def __post_init__(self):
        owner = f"joint {self.name}"
        for name in ("location_in_parent", "location_in_child"):
            object.__setattr__(self, name, _vec3(owner, name, getattr(self, name)))
        for name in ("orientation_in_parent", "orientation_in_child"):
            object.__setattr__(self, name, _orientation(owner, name, getattr(self, name)))
        axis = _vec3(owner, "axis", self.axis)
        norm = math.sqrt(sum(v * v for v in axis))
        if not norm > 1e-12:
            raise ModelError(f"{owner}: axis must be a non-zero vector (3,), got {self.axis}")
        axis = tuple(v / norm for v in axis)
        for k in range(3):           # an axis along x, y or z exactly (keeps the equations sparse)
            if abs(abs(axis[k]) - 1.0) < 1e-15:
                axis = tuple(float(math.copysign(1.0, axis[k])) if i == k else 0.0 for i in range(3))
        object.__setattr__(self, "axis", axis)

    @property
    def is_planar(self):
        """True when the joint turns its child about the parent's z axis."""
        return (self.axis == (0.0, 0.0, 1.0) and self.orientation_in_parent[:2] == (0.0, 0.0)
                and self.orientation_in_child[:2] == (0.0, 0.0))


class _Kinematics:
    """Poses, velocities and velocity-product accelerations of every body at one (q, q')."""

    def __init__(self, skeleton, q, qd=None):
        self.R, self.p, self.axis, self.centre = {"ground": rot.IDENTITY}, {"ground": (0.0, 0.0, 0.0)}, [], []
        self.w, self.alpha, self.acc = {"ground": (0.0,) * 3}, {"ground": (0.0,) * 3}, {"ground": (0.0,) * 3}
        for i, j in enumerate(skeleton.joints):
            Rp, pp = self.R[j.parent], self.p[j.parent]
            R_frame = rot.matmul(Rp, rot.rotation_matrix(j.orientation_in_parent))
            n = rot.apply(R_frame, j.axis)                          # the axis in ground
            o = rot.add(pp, rot.apply(Rp, j.location_in_parent))    # the joint centre in ground
            R_child = rot.matmul(rot.matmul(R_frame, rot.about_axis(j.axis, q[i])),
                                 rot.transpose(rot.rotation_matrix(j.orientation_in_child)))
            self.R[j.child] = R_child
            self.p[j.child] = rot.sub(o, rot.apply(R_child, j.location_in_child))
            self.axis.append(n)
            self.centre.append(o)
            if qd is None:
                continue
            wp, ap = self.w[j.parent], self.alpha[j.parent]
            w = rot.add(wp, rot.scale(qd[i], n))
            self.w[j.child] = w
            self.alpha[j.child] = rot.add(ap, rot.cross(wp, rot.scale(qd[i], n)))   # n turns with the parent
            acc_o = self.point_acceleration(j.parent, o)
            self.acc[j.child] = self.point_acceleration(j.child, self.p[j.child], origin_acc=acc_o, origin=o)

    def point(self, body, location):
        return rot.add(self.p[body], rot.apply(self.R[body], location))

    def point_acceleration(self, body, point, origin_acc=None, origin=None):
        """Acceleration (3,) at q'' = 0 of a ground point fixed in ``body`` (rigid-body formula
        a = a_O + alpha x r + w x (w x r) about the body's origin, or about ``origin``)."""
        a0 = self.acc[body] if origin_acc is None else origin_acc
        r = rot.sub(point, self.p[body] if origin is None else origin)
        w = self.w[body]
        return rot.add(a0, rot.add(rot.cross(self.alpha[body], r), rot.cross(w, rot.cross(w, r))))


@dataclass(frozen=True)
class Skeleton:
    """Bodies connected by pin joints into a tree rooted at ``ground``; gravity (3,) m/s^2.

    Kinematics by rotation matrices: a child's orientation R_c = R_p R(o_p) R(n, q) R(o_c)^T and
    origin p_c = p_p + R_p l_p - R_c l_c (o, l: the joint frame's orientation and location in
    parent and child, n the axis). Dynamics (Newton-Euler projected on the joint axes, which is
    Lagrange's equation): with J_v, J_w the centre-of-mass and angular Jacobians of body B
    (column i for each joint above B: n_i x (c_B - o_i) and n_i), I_B = R_B I R_B^T its inertia
    in ground, and a_B, alpha_B, w_B its accelerations at q'' = 0 and angular velocity,
        M(q) = sum_B m_B J_v^T J_v + J_w^T I_B J_w,
        c(q, q') = sum_B m_B J_v^T a_B + J_w^T (I_B alpha_B + w_B x I_B w_B),
        g(q) = sum_B m_B J_v^T g_vec,                          M q'' = tau + g - c.
    """

    bodies: tuple
    joints: tuple
    gravity: tuple = (0.0, -9.81, 0.0)
    _body_index: dict = field(init=False, repr=False, compare=False)
    _chain: dict = field(init=False, repr=False, compare=False)
    _memo: list = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "bodies", tuple(self.bodies))
        object.__setattr__(self, "gravity", _vec3("model", "gravity", self.gravity, "m/s^2"))
        names = [b.name for b in self.bodies]
        if "ground" in names or len(set(names)) != len(names):
            raise ModelError(f"body names must be unique and not 'ground', got {names}")
        joints = list(self.joints)
        children = [j.child for j in joints]
        for j in joints:
            if j.child not in names:
                raise ModelError(f"joint {j.name}: child '{j.child}' is not a body; bodies are {names}")
            if j.parent != "ground" and j.parent not in names:
                raise ModelError(f"joint {j.name}: parent '{j.parent}' is not ground or a body")
        dup = {c for c in children if children.count(c) > 1}
        if dup:
            raise ModelError(f"bodies {sorted(dup)} have more than one parent joint (closed loops are not supported)")
        missing = set(names) - set(children)
        if missing:
            raise ModelError(f"bodies {sorted(missing)} have no joint to a parent")
        # order joints parents first (a tree rooted at ground)
        ordered, placed = [], {"ground"}
        while joints:
            ready = [j for j in joints if j.parent in placed]
            if not ready:
                raise ModelError(f"joints {[j.name for j in joints]} do not connect to ground (a loop?)")
            for j in ready:
                ordered.append(j)
                placed.add(j.child)
                joints.remove(j)
        object.__setattr__(self, "joints", tuple(ordered))
        coords = [j.coordinate.name for j in ordered]
        if len(set(coords)) != len(coords):
            raise ModelError(f"coordinate names must be unique, got {coords}")
        object.__setattr__(self, "_body_index", {b.name: i for i, b in enumerate(self.bodies)})
        # per body: the joint indices above it (root first) and its own joint
        chain = {}
        for i, j in enumerate(ordered):
            above = (chain[j.parent][0] if j.parent != "ground" else ()) + (i,)
            chain[j.child] = (above, i)
        object.__setattr__(self, "_chain", chain)
        object.__setattr__(self, "_memo", [None, None])
        planar = self.is_planar
        for b in self.bodies:
            why = validate.inertia_triangle(b.inertia, f"body {b.name}")
            if why and not planar:        # the moments about x and y enter a 3-D skeleton's dynamics
                raise ModelError(why)
            if why:                       # a planar skeleton's dynamics use Izz only: results are unaffected
                validate.warn(f"{why} (this planar model uses only Izz, so its motion is unaffected)")

    @property
    def coordinates(self) -> tuple:
        return tuple(j.coordinate for j in self.joints)

    @property
    def is_planar(self) -> bool:
        """True when every joint turns about ground z (the sagittal-plane models of the course)."""
        return all(j.is_planar for j in self.joints)

    def coordinate_paths(self) -> list[str]:
        """OpenSim paths of the coordinates, e.g. /jointset/elbow/elbow_flexion."""
        return [f"/jointset/{j.name}/{j.coordinate.name}" for j in self.joints]

    def coordinate_index(self, name: str) -> int:
        names = [c.name for c in self.coordinates]
        if name not in names:
            raise ModelError(f"unknown coordinate '{name}'; coordinates are {', '.join(names)}")
        return names.index(name)

    # -- kinematics -----------------------------------------------------------------------------
    def _kinematics(self, q, qd=None):
        """The body poses at q (and velocities at q'), reused while called with the same values
        (the same objects: a model's paths share one symbolic pose per body)."""
        key = (tuple(map(id, q)), None if qd is None else tuple(map(id, qd)))
        memo = self._memo
        if memo[0] is not None and memo[0][0] == key:
            return memo[1]
        kin = _Kinematics(self, q, qd)
        memo[0], memo[1] = (key, tuple(q), None if qd is None else tuple(qd)), kin   # values kept alive: ids stay theirs
        return kin

    def point_in_ground(self, body, location, q):
        """Position (3,) in ground, m, of a point fixed in ``body`` at ``location`` (body frame)."""
        if body == "ground":
            return tuple(location)
        if body not in self._body_index:
            raise ModelError(f"unknown body '{body}'; bodies are ground, {', '.join(self._body_index)}")
        return self._kinematics(q).point(body, location)

    def _body_terms(self, kin, body):
        """Centre of mass (3,), its Jacobian columns {joint: (3,)}, inertia about it in ground (3, 3)."""
        b = self.bodies[self._body_index[body]]
        c = kin.point(body, b.mass_center)
        Jv = {i: rot.cross(kin.axis[i], rot.sub(c, kin.centre[i])) for i in self._chain[body][0]}
        Ixx, Iyy, Izz, Ixy, Ixz, Iyz = b.inertia
        R = kin.R[body]
        I_g = rot.matmul(rot.matmul(R, ((Ixx, Ixy, Ixz), (Ixy, Iyy, Iyz), (Ixz, Iyz, Izz))), rot.transpose(R))
        return b, c, Jv, I_g

    # -- dynamics -------------------------------------------------------------------------------
    def mass_matrix(self, q):
        """M(q), (n_q, n_q) kg m^2, as nested lists."""
        n = len(self.joints)
        kin = self._kinematics(q)
        M = [[0.0] * n for _ in range(n)]
        for body in self._body_index:
            b, _, Jv, I_g = self._body_terms(kin, body)
            for r in Jv:
                for c in Jv:
                    if c < r:
                        continue
                    v = b.mass * rot.dot(Jv[r], Jv[c]) + rot.dot(kin.axis[r], rot.apply(I_g, kin.axis[c]))
                    M[r][c] = M[r][c] + v
        for r in range(n):
            for c in range(r):
                M[r][c] = M[c][r]
        return M

    def bias(self, q, qd):
        """Coriolis and centrifugal generalised forces c(q, q'), (n_q,) N m."""
        n = len(self.joints)
        kin = self._kinematics(q, qd)
        out = [0.0] * n
        for body in self._body_index:
            b, c, Jv, I_g = self._body_terms(kin, body)
            a_c = kin.point_acceleration(body, c)
            w = kin.w[body]
            torque = rot.add(rot.apply(I_g, kin.alpha[body]), rot.cross(w, rot.apply(I_g, w)))
            for r in Jv:
                out[r] = out[r] + b.mass * rot.dot(Jv[r], a_c) + rot.dot(kin.axis[r], torque)
        return out

    def gravity_moment(self, q):
        """Generalised gravity forces g(q) = sum_B m_B J_B^T g, (n_q,) N m."""
        n = len(self.joints)
        kin = self._kinematics(q)
        out = [0.0] * n
        for body in self._body_index:
            b, _, Jv, _ = self._body_terms(kin, body)
            for r in Jv:
                out[r] = out[r] + b.mass * rot.dot(Jv[r], self.gravity)
        return out

    # -- closed forms for printing (planar skeletons) ----------------------------------------------
    def _terms(self, body, location):
        """Planar: p = const + sum_k R(theta_k) w_k: list of (body_k, w_k (2,)) and the constant (2,)."""
        terms, x = [], (location[0], location[1])
        b = body
        while b != "ground":
            _, i = self._chain[b]
            j = self.joints[i]
            terms.append((b, (x[0] - j.location_in_child[0], x[1] - j.location_in_child[1])))
            x = (j.location_in_parent[0], j.location_in_parent[1])
            b = j.parent
        return terms, (x[0], x[1])

    def mass_matrix_terms(self):
        """Planar skeletons: M(q) in closed form: for each entry (r, c), a constant and a list of (A, angle) meaning
        A cos(angle), angle a dict {coordinate index: +-1} plus a constant phase (the course's
        two-link form: M_11 = a + 2 b cos(q2 + phase) ...)."""
        import math as _m
        if not self.is_planar:
            raise ModelError("the closed-form mass matrix exists for planar skeletons (every joint about ground z)")
        n = len(self.joints)
        const = [[0.0] * n for _ in range(n)]
        waves = [[{} for _ in range(n)] for _ in range(n)]

        def angle_of(body):
            lin, phase = {}, 0.0
            for i in self._chain[body][0]:
                lin[i] = lin.get(i, 0) + 1
                j = self.joints[i]
                phase += j.orientation_in_parent[2] - j.orientation_in_child[2]
            return lin, phase

        for b in self.bodies:
            terms, _ = self._terms(b.name, b.mass_center)
            above = self._chain[b.name][0]
            for r in above:
                for c in above:
                    const[r][c] += b.inertia[2]
            for bk, wk in terms:
                for bl, wl in terms:
                    lk, pk = angle_of(bk)
                    ll, pl = angle_of(bl)
                    # (R'(θk) wk) . (R'(θl) wl) = |wk||wl| cos(θk - θl + atan2(wk) - atan2(wl))
                    amp = b.mass * _m.hypot(*wk) * _m.hypot(*wl)
                    if amp == 0.0:
                        continue
                    diff = {i: lk.get(i, 0) - ll.get(i, 0) for i in set(lk) | set(ll)}
                    diff = {i: v for i, v in diff.items() if v}
                    phase = pk - pl + _m.atan2(wk[1], wk[0]) - _m.atan2(wl[1], wl[0])
                    key = None
                    if diff:
                        lin = tuple(sorted(diff.items()))
                        if lin[0][1] < 0:        # cos is even: first coefficient positive
                            lin, phase = tuple((i, -v) for i, v in lin), -phase
                        key = (lin, round(phase, 12))
                    for r in self._chain[bk][0]:
                        for c in self._chain[bl][0]:
                            if key is None:
                                const[r][c] += amp * _m.cos(phase)
                            else:
                                waves[r][c][key] = waves[r][c].get(key, 0.0) + amp
        return const, waves

    def _equation_text(self, latex=False):
        names = [c.name for c in self.coordinates]
        const, waves = self.mass_matrix_terms()
        n = len(names)

        def angle(key):
            lin, phase = key
            parts = []
            for i, v in lin:
                sym = (r"q_{%d}" % (i + 1)) if latex else f"q{i + 1}"
                parts.append(("+ " if v > 0 else "- ") + (sym if abs(v) == 1 else f"{abs(v)} {sym}"))
            text = " ".join(parts).lstrip("+ ")
            if abs(phase) > 1e-12:
                text += f" {'+' if phase > 0 else '-'} {abs(phase):.4g}"
            return text

        rows = []
        for r in range(n):
            for c in range(r, n):
                expr = f"{const[r][c]:.5g}"
                for key, amp in sorted(waves[r][c].items()):
                    if abs(amp) > 1e-15:
                        expr += (f" + {amp:.5g} \\cos({angle(key)})" if latex else f" + {amp:.5g} cos({angle(key)})")
                rows.append(((r"M_{%d%d}" % (r + 1, c + 1)) if latex else f"M{r + 1}{c + 1}", expr))
        legend = ", ".join(f"q{i + 1} = {nm}" for i, nm in enumerate(names))
        return rows, legend

    def joint_inertia(self):
        """For one segment: I about the joint axis, kg m^2 (parallel-axis theorem)."""
        return self.mass_matrix([0.0] * len(self.joints))[0][0] if len(self.joints) == 1 else None

    def equation(self):
        names = [c.name for c in self.coordinates]
        if len(names) == 1:
            b, c = self.bodies[0], names[0]
            text = (f"I {c}'' = M_p({c}, {c}') + M_g({c}) + sum_i r_i({c}) F_i + M_ext(t),  I = {self.joint_inertia():.6g} "
                    f"kg m^2, M_g = (r_com x m g) . n, m = {b.mass:g} kg")
            latex = (r"I\,\ddot\theta = M_p(\theta,\dot\theta) + M_g(\theta) + \sum_i r_i(\theta) F_i + M_{ext}(t),"
                     r"\quad I = %.6g\ \mathrm{kg\,m^2},\ m = %g\ \mathrm{kg}" % (self.joint_inertia(), b.mass))
            return text, latex
        if not self.is_planar:
            q0 = [c.default_value for c in self.coordinates]
            M0 = np.array(self.mass_matrix(q0), dtype=float)
            legend = ", ".join(f"q{i + 1} = {nm}" for i, nm in enumerate(names))
            rows = "; ".join(" ".join(f"{v:.5g}" for v in row) for row in M0)
            text = (f"M(q) q'' + c(q, q') = g(q) + tau_passive + R(q)^T F + tau_ext  ({legend}; Newton-Euler on the "
                    f"joint axes {', '.join(f'{j.name} ({j.axis[0]:.4g}, {j.axis[1]:.4g}, {j.axis[2]:.4g})' for j in self.joints)}, "
                    f"from the bodies {', '.join(f'{b.name} {b.mass:g} kg' for b in self.bodies)}):\n"
                    f"    M(q0) = [{rows}] kg m^2 at the default pose (the joint axes are not all parallel, so M(q) "
                    f"has no short closed form)\n"
                    f"    c(q, q') = dM/dt q' - 1/2 d(q'^T M q')/dq (Coriolis, centrifugal);  g(q) = sum_B m_B J_B(q)^T g")
            latex = (r"M(q)\ddot q + c(q,\dot q) = g(q) + \tau_p + R(q)^T F + \tau_{ext},\quad M(q_0) = "
                     r"\begin{bmatrix}" + r" \\ ".join(" & ".join(f"{v:.5g}" for v in row) for row in M0)
                     + r"\end{bmatrix}\ \mathrm{kg\,m^2}")
            return text, latex
        rows, legend = self._equation_text()
        text = (f"M(q) q'' + c(q, q') = g(q) + tau_passive + R(q)^T F + tau_ext  ({legend}; Lagrange, from the bodies "
                f"{', '.join(f'{b.name} {b.mass:g} kg' for b in self.bodies)}), kg m^2:\n    "
                + "\n    ".join(f"{k} = {v}" for k, v in rows)
                + "\n    c(q, q') = dM/dt q' - 1/2 d(q'^T M q')/dq (Coriolis, centrifugal);  g(q) = sum_B m_B J_B(q)^T g")
        lrows, _ = self._equation_text(latex=True)
        latex = (r"M(q)\ddot q + c(q,\dot q) = g(q) + \tau_p + R(q)^T F + \tau_{ext},\quad "
                 + r",\ ".join(f"{k} = {v}" for k, v in lrows))
        return text, latex

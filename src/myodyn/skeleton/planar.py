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
    """Bodies connected by pin joints about z into a tree rooted at ``ground``; gravity (3,) m/s^2.

    Kinematics: a point r on body B is p = c + sum_k R(theta_k) w_k over the bodies k on the path
    from ground to B (theta_k the body's angle, a sum of coordinates plus frame offsets; w_k fixed
    vectors), so d p/d q_j = sum_{k below joint j} R'(theta_k) w_k and the velocity-product
    acceleration is -sum_k R(theta_k) w_k theta_k'^2. Dynamics (Lagrange, planar):
        M(q) = sum_B m_B J_B^T J_B + I_zz,B j_B^T j_B,   c(q, q') = sum_B m_B J_B^T a_B(q, q'),
        g(q) = sum_B m_B J_B^T g_vec,                     M q'' = tau + g - c,
    with J_B the centre-of-mass Jacobian and j_B the 0/1 row of the joints above B.
    """

    bodies: tuple
    joints: tuple
    gravity: tuple = (0.0, -9.81, 0.0)
    _body_index: dict = field(init=False, repr=False, compare=False)
    _chain: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "bodies", tuple(self.bodies))
        object.__setattr__(self, "gravity", _vec3("model", "gravity", self.gravity))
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
        # per body: its parent joint index and the chain of (joint indices above, offset angle)
        chain = {}
        for i, j in enumerate(ordered):
            above = (chain[j.parent][0] if j.parent != "ground" else ()) + (i,)
            chain[j.child] = (above, i)
        object.__setattr__(self, "_chain", chain)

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

    # -- kinematics -----------------------------------------------------------------------------
    def _angle(self, body, q):
        """Absolute angle of ``body`` (rad) and the joints above it."""
        above, _ = self._chain[body]
        theta = 0.0
        for i in above:
            j = self.joints[i]
            theta = theta + j.orientation_in_parent + q[i] - j.orientation_in_child
        return theta

    def _terms(self, body, location):
        """p = const + sum_k R(theta_k) w_k: list of (body_k, w_k (2,)) and the constant (3,)."""
        terms, x = [], (location[0], location[1])
        b = body
        while b != "ground":
            _, i = self._chain[b]
            j = self.joints[i]
            terms.append((b, (x[0] - j.location_in_child[0], x[1] - j.location_in_child[1])))
            x = (j.location_in_parent[0], j.location_in_parent[1])
            b = j.parent
        return terms, (x[0], x[1])

    def point_in_ground(self, body, location, q):
        """Position (3,) in ground, m, of a point fixed in ``body`` at ``location`` (body frame)."""
        if body == "ground":
            return tuple(location)
        if body not in self._body_index:
            raise ModelError(f"unknown body '{body}'; bodies are ground, {', '.join(self._body_index)}")
        terms, const = self._terms(body, location)
        px, py = const
        for b, w in terms:
            x, y = _rotate(self._angle(b, q), w[0], w[1])
            px, py = px + x, py + y
        return (px, py, location[2])

    def _jacobian(self, body, location, q):
        """d p / d q (2 x n_q) of a body point, as nested lists."""
        n = len(self.joints)
        jac = [[0.0] * n, [0.0] * n]
        terms, _ = self._terms(body, location)
        for b, w in terms:
            x, y = _rotate(self._angle(b, q), w[0], w[1])     # R w; R' w = (-y, x)
            for i in self._chain[b][0]:
                jac[0][i] = jac[0][i] - y
                jac[1][i] = jac[1][i] + x
        return jac

    def _velocity_product(self, body, location, q, qd):
        """Acceleration (2,) of a body point at q'' = 0: -sum_k R(theta_k) w_k theta_k'^2."""
        ax, ay = 0.0, 0.0
        terms, _ = self._terms(body, location)
        for b, w in terms:
            x, y = _rotate(self._angle(b, q), w[0], w[1])
            omega = 0.0
            for i in self._chain[b][0]:
                omega = omega + qd[i]
            ax, ay = ax - x * omega * omega, ay - y * omega * omega
        return ax, ay

    # -- dynamics -------------------------------------------------------------------------------
    def mass_matrix(self, q):
        """M(q), (n_q, n_q) kg m^2, as nested lists."""
        n = len(self.joints)
        M = [[0.0] * n for _ in range(n)]
        for b in self.bodies:
            J = self._jacobian(b.name, b.mass_center, q)
            above = self._chain[b.name][0]
            for r in range(n):
                for c in range(n):
                    M[r][c] = M[r][c] + b.mass * (J[0][r] * J[0][c] + J[1][r] * J[1][c])
            for r in above:
                for c in above:
                    M[r][c] = M[r][c] + b.inertia[2]
        return M

    def bias(self, q, qd):
        """Coriolis and centrifugal generalised forces c(q, q'), (n_q,) N m."""
        n = len(self.joints)
        out = [0.0] * n
        for b in self.bodies:
            J = self._jacobian(b.name, b.mass_center, q)
            ax, ay = self._velocity_product(b.name, b.mass_center, q, qd)
            for r in range(n):
                out[r] = out[r] + b.mass * (J[0][r] * ax + J[1][r] * ay)
        return out

    def gravity_moment(self, q):
        """Generalised gravity forces g(q) = sum_B m_B J_B^T g, (n_q,) N m."""
        n = len(self.joints)
        out = [0.0] * n
        gx, gy = self.gravity[0], self.gravity[1]
        for b in self.bodies:
            J = self._jacobian(b.name, b.mass_center, q)
            for r in range(n):
                out[r] = out[r] + b.mass * (J[0][r] * gx + J[1][r] * gy)
        return out

    def mass_matrix_terms(self):
        """M(q) in closed form: for each entry (r, c), a constant and a list of (A, angle) meaning
        A cos(angle), angle a dict {coordinate index: +-1} plus a constant phase (the course's
        two-link form: M_11 = a + 2 b cos(q2 + phase) ...)."""
        import math as _m
        n = len(self.joints)
        const = [[0.0] * n for _ in range(n)]
        waves = [[{} for _ in range(n)] for _ in range(n)]

        def angle_of(body):
            lin, phase = {}, 0.0
            for i in self._chain[body][0]:
                lin[i] = lin.get(i, 0) + 1
                j = self.joints[i]
                phase += j.orientation_in_parent - j.orientation_in_child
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
                    for r in self._chain[bk][0]:
                        for c in self._chain[bl][0]:
                            if not diff:
                                const[r][c] += amp * _m.cos(phase)
                            else:
                                lin = tuple(sorted(diff.items()))
                                if lin[0][1] < 0:        # cos is even: first coefficient positive
                                    lin, phase = tuple((i, -v) for i, v in lin), -phase
                                key = (lin, round(phase, 12))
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
                    f"kg m^2, M_g = (r_com x m g)_z, m = {b.mass:g} kg")
            latex = (r"I\,\ddot\theta = M_p(\theta,\dot\theta) + M_g(\theta) + \sum_i r_i(\theta) F_i + M_{ext}(t),"
                     r"\quad I = %.6g\ \mathrm{kg\,m^2},\ m = %g\ \mathrm{kg}" % (self.joint_inertia(), b.mass))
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

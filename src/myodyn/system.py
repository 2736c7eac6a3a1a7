"""Compile a Model into one first-order system x' = f(t, x, u, p) with named outputs.

Layout of the flat vectors (see ``Model.states``, ``Model.inputs``, ``Model.parameters``):

* x (n_x,): q (n_q) rad, q' (n_q) rad/s, then per muscle its states (activation first);
* u (n_u,): excitations (n_muscles, 0..1), then external moments per coordinate (N m);
* p (n_p,): muscle parameters (SI), so what-ifs need no recompilation.

Built once with CasADi SX from the physics functions; ``rhs``, ``jacobian`` and
``outputs`` are compiled ``casadi.Function``s that solvers call (or embed) directly.

``held`` (None without ellipsoid wraps): (``rhs_held`` (t, x, u, p, h) -> x', ``held_values`` x -> h),
the dynamics with the results of the paths' ellipsoid wraps (and, on paths with several wraps,
OpenSim's passes) as an input h: rhs_held(t, x, u, p, held_values(x)) is rhs(t, x, u, p) (to rounding),
and its Jacobian in x at fixed h is the compiled Rosenbrock's iteration matrix. That leaves out the
tangent points' sliding along the surface (a few per cent of the muscle-length entries), so the
derivative of OpenSim's iterative wrap is never generated: on arm26 (5 muscles, BIClong's ellipsoid)
the exact Jacobian cost ~10 ms per evaluation in C (~0.5 ms held) and 3x the C code. The price is the
Rosenbrock method's order (its coefficients assume the exact Jacobian): on that model under constant
excitations 0.5 at rtol 1e-6, 3147 steps held against 1330 exact (the same end state to 6e-6 rad); the
integration still converges to OpenSim's trajectory (six muscles: 5.6e-4 deg at rtol 1e-6). Forward
differences of the ellipsoid results in q (step 1e-4 rad) added to the held Jacobian were tried: 1415
steps on that model, but at wrap onsets and polyline steps they are spiky, and on arm26's "bursts" case
the error grew to 0.05 deg (the embedded error estimate assumes the Jacobian too): not used.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from . import validate

#: Per-muscle outputs, as ``/forceset/NAME|KEY`` (units in the comment)
MUSCLE_OUTPUTS = (
    "tendon_force",                # N
    "fiber_length",                # m
    "normalized_fiber_length",     # -
    "fiber_velocity",              # m/s
    "normalized_fiber_velocity",   # -
    "pennation_angle",             # rad
    "tendon_length",               # m
    "length",                      # musculotendon length, m
    "lengthening_speed",           # m/s
    "active_force_length_multiplier",
    "passive_force_multiplier",
    "force_velocity_multiplier",
    "activation",                  # the activation the muscle uses
)
#: fiber projections at which ``residual_grid`` evaluates the equilibrium residual (a sign-change scan)
EQUILIBRIUM_GRID = 61
#: Newton steps that refine the bracketed equilibrium (checked; bisection takes over if they fail)
NEWTON_STEPS = 6
COORDINATE_OUTPUTS = ("muscle_moment", "passive_moment", "gravity_moment", "external_moment", "acceleration")


def _path_jacobian(path, skeleton, q, l_MT):
    """dl_MT/dq (1, n_q): the exact derivative of the length, except that wrap tangent points are
    held fixed in their wrap object's body, as OpenSim's moment arms (the two agree wherever
    OpenSim's wrapped length is stationary in its tangent points).

    The wraps' results at the tangent pose enter the derivative as symbols, substituted afterwards:
    CasADi's AD would otherwise differentiate an ellipsoid's wrap call (a call node) with zero seeds,
    evaluating and generating its whole derivative for nothing."""
    if not getattr(path, "wraps", ()):
        return ca.jacobian(l_MT, q)
    q_t = ca.SX.sym("q_tangent", q.numel())
    symbols, values = [], []

    def hold(w):
        return _held_symbols(w, symbols, values)

    frozen = path.length(skeleton, [q[i] for i in range(q.numel())], tangent_q=[q_t[i] for i in range(q.numel())],
                         hold=hold)
    dl = ca.jacobian(frozen, q)
    if symbols:
        dl = ca.substitute([dl], symbols, [ca.SX(v) for v in values])[0]
    return ca.substitute(dl, q_t, q)


def _held_symbols(value, symbols, values):
    """``value`` (a wrap's result, a NamedTuple of numbers and 3-tuples, or a flat tuple) with every entry
    replaced by a new SX symbol; appends the symbols and their values to ``symbols`` and ``values``."""
    out = []
    for v in value:
        n = len(v) if isinstance(v, tuple) else 1
        sym = ca.SX.sym(f"held{len(symbols)}", n)
        symbols.append(sym)
        values.append(ca.vertcat(*v) if isinstance(v, tuple) else v)
        out.append(tuple(sym[i] for i in range(n)) if isinstance(v, tuple) else sym)
    return type(value)(*out) if hasattr(value, "_fields") else tuple(out)


def _has_ellipsoid(path):
    from .geometry import WrapEllipsoid
    return any(isinstance(w, WrapEllipsoid) for w, _ in getattr(path, "wraps", ()))


def _held_path(path, skeleton, q):
    """The path's length and dl_MT/dq (as :func:`_path_jacobian`) with its ellipsoid wraps' results (on a
    path with several wraps: OpenSim's passes' final state) as symbols h: (length, dl_dq (1, n_q), h,
    h's values at q). Differentiated in q with h fixed, they give the Jacobian of the dynamics without
    the derivative of OpenSim's iterative ellipsoid wrap (the tangent points' motion along the surface;
    a single cylinder's wrap is differentiated exactly)."""
    from .geometry.wrap import CylinderWrap
    q_t = ca.SX.sym("q_tangent", q.numel())
    symbols, values = [], []

    def hold(w):
        if isinstance(w, CylinderWrap):
            return w
        return _held_symbols(w, symbols, values)

    qs, qts = [q[i] for i in range(q.numel())], [q_t[i] for i in range(q.numel())]
    frozen = path.length(skeleton, qs, tangent_q=qts, hold=hold)
    dl = ca.jacobian(frozen, q)
    h, hv = ca.vertcat(*symbols), ca.vertcat(*values)
    length, dl, hv = ca.substitute([frozen, dl, hv], [q_t], [q])
    return length, dl, h, hv


#: poses sampled for :func:`_warn_never_taut`: this many per coordinate over its range, on a full grid
#: when it has at most POSE_GRID_LIMIT poses, else one coordinate at a time (the others at their defaults); with the
#: range ends in every grid. CPU of the check (5 points): elbow 1 ms, arm2dof 2 ms, arm26 (ellipsoid wraps, 25 poses)
#: about 80 ms of its 2.3 s System build (9 points: 242 ms)
POSE_POINTS = 5
POSE_GRID_LIMIT = 2000


def _warn_never_taut(model, functions):
    """Warn (:class:`~myodyn.validate.MyodynWarning`) about each muscle whose tendon slack length is
    longer than its whole musculotendon path at every pose sampled over the coordinates' ranges: its
    tendon is always slack (l_T <= l_MT < l_T_slack), so it never produces force (an elastic tendon's
    force is 0 below slack; a rigid tendon leaves the fiber no length)."""
    sk = model.skeleton
    axes = [np.linspace(c.range[0], c.range[1], POSE_POINTS) for c in sk.coordinates]
    default = np.array([c.default_value for c in sk.coordinates], dtype=float)
    if POSE_POINTS ** len(axes) <= POSE_GRID_LIMIT:
        Q = np.array(np.meshgrid(*axes, indexing="ij")).reshape(len(axes), -1)
    else:
        Q = np.hstack([np.where(np.arange(len(axes))[:, None] == j, a[None, :], default[:, None])
                       for j, a in enumerate(axes)])
    Q = np.hstack([Q, default[:, None]])
    p = model.parameter_values
    for m in model.muscles:
        lengths = np.asarray(functions[m.name].length.map(Q.shape[1])(Q, p)).ravel()
        slack = m.tendon_slack_length
        if np.all(np.isfinite(lengths)) and lengths.max() < slack:
            span = ", ".join(f"{c.name} {np.degrees(c.range[0]):.4g}..{np.degrees(c.range[1]):.4g} deg"
                             for c in sk.coordinates)
            validate.warn(f"{model.source}: muscle {m.name}: tendon_slack_length {slack:.6g} m is longer than its "
                          f"whole path (l_MT {lengths.min():.6g}..{lengths.max():.6g} m over {span}): the tendon is "
                          f"always slack and the muscle can never produce force")


@dataclass
class MuscleFunctions:
    """Per-muscle compiled helpers for initialisation (static equilibrium)."""

    length: ca.Function             # (q, p) -> l_MT
    moment_arms: ca.Function        # (q, p) -> r (n_q,) = -dl_MT/dq, m
    speed: ca.Function              # (q, qd, p) -> v_MT
    residual: ca.Function           # (x_proj, a, l_MT, v_MT, p) -> normalised force imbalance
    state_from_projection: ca.Function  # (x_proj, l_MT, p) -> muscle states after activation
    residual_grid: ca.Function      # residual mapped over a row of x_proj values (see simulate)
    newton: ca.Function             # (x_guess, a, l_MT, v_MT, p) -> (x after NEWTON_STEPS, its residual)
    newton_step: ca.Function        # (x, a, l_MT, v_MT, p) -> x - residual / (d residual / dx): one step of newton


class System:
    """The compiled system of a :class:`myodyn.model.Model`."""

    def __init__(self, model):
        from .muscle.musculotendon import equilibrium_residual

        self.model = model
        sk = model.skeleton
        nq = len(sk.coordinates)
        self.n_q = nq
        self.n_x, self.n_u, self.n_p = len(model.states), len(model.inputs), len(model.parameters)

        t = ca.SX.sym("t")
        x = ca.SX.sym("x", self.n_x)
        u = ca.SX.sym("u", self.n_u)
        p = ca.SX.sym("p", self.n_p)
        q, qd = x[:nq], x[nq:2 * nq]
        q_list = [q[i] for i in range(nq)]

        outputs, names = [], []
        tau_muscle = [0.0] * nq
        xdot_muscles = []
        self.muscle_functions = {}
        geometry_symbols, geometry_values, geometry_held, held_symbols, held_values = [], [], [], [], []
        i_x, i_p = 2 * nq, 0
        for k, m0 in enumerate(model.muscles):
            keys = m0.parameters + tuple(getattr(m0.activation, "parameters", ()))
            m = m0.with_values(**{key: p[i_p + j] for j, key in enumerate(keys)})
            i_p += len(keys)
            s = [x[i_x + j] for j in range(len(m.states))]
            i_x += len(m.states)

            l_MT = m.path.length(sk, q_list)
            dl_dq = _path_jacobian(m.path, sk, q, l_MT)
            l_geom, dl_geom = l_MT, dl_dq
            if _has_ellipsoid(m.path):
                # the dynamics see symbols for this path's length and its derivative (substituted below),
                # so that a Jacobian can also be formed with the ellipsoid wraps' results held fixed
                l_sym, dl_sym = ca.SX.sym(f"{m.name}_l_MT"), ca.SX.sym(f"{m.name}_dl_dq", 1, nq)
                held_l, held_dl, h_sym, h_val = _held_path(m.path, sk, q)
                geometry_symbols += [l_sym, dl_sym]
                geometry_values += [l_MT, dl_dq]
                geometry_held += [held_l, held_dl]
                held_symbols.append(h_sym)
                held_values.append(h_val)
                l_MT, dl_dq = l_sym, dl_sym
            v_MT = ca.mtimes(dl_dq, qd)
            a, info, ds = m.compute(u[k], s, l_MT, v_MT)
            xdot_muscles += list(ds)
            F = info.tendon_force
            moment_arms = [-dl_dq[j] for j in range(nq)]
            for j in range(nq):
                tau_muscle[j] = tau_muscle[j] + moment_arms[j] * F

            values = dict(tendon_force=F, fiber_length=info.fiber_length,
                          normalized_fiber_length=info.normalized_fiber_length,
                          fiber_velocity=info.fiber_velocity, normalized_fiber_velocity=info.normalized_fiber_velocity,
                          pennation_angle=ca.acos(ca.fmin(info.cos_pennation, 1.0)), tendon_length=info.tendon_length,
                          length=l_MT, lengthening_speed=v_MT,
                          active_force_length_multiplier=info.active_force_length,
                          passive_force_multiplier=info.passive_force_length,
                          force_velocity_multiplier=info.force_velocity, activation=a)
            for key in MUSCLE_OUTPUTS:
                outputs.append(values[key])
                names.append(f"/forceset/{m.name}|{key}")
            for c, r in zip(model.coordinate_names, moment_arms):
                outputs.append(r)
                names.append(f"/forceset/{m.name}|moment_arm_{c}")

            # initialisation helpers (CasADi's spelling of the muscle's name: myodyn.names)
            from .names import casadi_name
            xp, a_s, l_s, v_s = ca.SX.sym("x_proj"), ca.SX.sym("a"), ca.SX.sym("l_MT"), ca.SX.sym("v_MT")
            has_state = bool(m.formulation.states)
            r_expr = equilibrium_residual(m, a_s, l_s, v_s, xp) if has_state else ca.SX(0.0)
            residual = ca.Function(casadi_name(f"{m.name}_residual"), [xp, a_s, l_s, v_s, p], [r_expr])
            step = ca.Function(casadi_name(f"{m.name}_newton_step"), [xp, a_s, l_s, v_s, p],
                               [xp - r_expr / ca.jacobian(r_expr, xp) if has_state else xp])
            xn = xp
            for _ in range(NEWTON_STEPS):
                xn = step(xn, a_s, l_s, v_s, p)
            newton = ca.Function(casadi_name(f"{m.name}_newton"), [xp, a_s, l_s, v_s, p], [xn, residual(xn, a_s, l_s, v_s, p)])
            self.muscle_functions[m.name] = MuscleFunctions(
                length=ca.Function(casadi_name(f"{m.name}_length"), [q, p], [l_geom]),
                moment_arms=ca.Function(casadi_name(f"{m.name}_moment_arms"), [q, p], [-dl_geom.T]),
                speed=ca.Function(casadi_name(f"{m.name}_speed"), [q, qd, p], [ca.mtimes(dl_geom, qd)]),
                residual=residual,
                residual_grid=residual.map(EQUILIBRIUM_GRID),
                newton=newton,
                newton_step=step,
                state_from_projection=ca.Function(
                    casadi_name(f"{m.name}_state"), [xp, l_s, p],
                    [ca.vertcat(*m.formulation.state_from_projection(m, l_s, xp)) if has_state else ca.SX(0, 1)]),
            )

        # skeletal dynamics: M(q) q'' = tau - c(q, q')
        tau_passive = [0.0] * nq
        for f in model.passive_forces:
            j = model.coordinate_names.index(f.coordinate)
            tau_passive[j] = tau_passive[j] + f.moment(q[j], qd[j])
        tau_gravity = sk.gravity_moment(q_list)
        tau_ext = [u[model.n_excitations + j] for j in range(nq)]
        bias = sk.bias(q_list, [qd[j] for j in range(nq)])
        tau = ca.vertcat(*[tau_muscle[j] + tau_passive[j] + tau_gravity[j] + tau_ext[j] - bias[j] for j in range(nq)])
        M = ca.SX(np.zeros((nq, nq)))
        for r_, row in enumerate(sk.mass_matrix(q_list)):
            for c_, v in enumerate(row):
                M[r_, c_] = v
        # locked coordinates are welds: solve the free rows only (the lock takes up the rest)
        free = [j for j, c in enumerate(sk.coordinates) if not c.locked]
        qdd_free = ca.SX(0, 1)
        if free:
            M_ff, tau_f = M[free, free], tau[free]
            qdd_free = ca.solve(M_ff, tau_f) if len(free) > 1 else tau_f / M_ff[0, 0]
        qdd = ca.vertcat(*[qdd_free[free.index(j)] if j in free else 0.0 for j in range(nq)])
        qd_dot = ca.vertcat(*[qd[j] if j in free else 0.0 for j in range(nq)])

        for j, cpath in enumerate(sk.coordinate_paths()):
            for key, v in zip(COORDINATE_OUTPUTS, (tau_muscle[j], tau_passive[j], tau_gravity[j], tau_ext[j], qdd[j])):
                outputs.append(v)
                names.append(f"{cpath}|{key}")

        xdot = ca.vertcat(qd_dot, qdd, *xdot_muscles)
        outputs = ca.vertcat(*outputs)
        self.held = None
        #: whether a muscle path wraps over an object: its length is then only piecewise smooth in q (tangent
        #: points appear and vanish) and jumps at some poses (arm26's TRIlong, see myodyn.tolerances), which an
        #: explicit method's error estimate misses (myodyn.simulate.compiled_method)
        self.wrapped = any(getattr(m.path, "wraps", ()) for m in model.muscles)
        if geometry_symbols:
            open_xdot = xdot
            xdot, outputs = ca.substitute([xdot, outputs], geometry_symbols, geometry_values)
            h = ca.vertcat(*held_symbols)
            held_xdot = ca.substitute([open_xdot], geometry_symbols, geometry_held)[0]
            self.held = (ca.Function("rhs_held", [t, x, u, p, h], [held_xdot], ["t", "x", "u", "p", "h"], ["xdot"]),
                         ca.Function("held_values", [x], [ca.vertcat(*held_values)], ["x"], ["h"]))
        _warn_never_taut(model, self.muscle_functions)
        self.t, self.x, self.u, self.p, self.xdot = t, x, u, p, xdot
        self.rhs = ca.Function("rhs", [t, x, u, p], [xdot], ["t", "x", "u", "p"], ["xdot"])
        self.jacobian = ca.Function("jac_x", [t, x, u, p], [ca.jacobian(xdot, x)], ["t", "x", "u", "p"], ["df_dx"])
        self.output_names = tuple(names)
        self.outputs = ca.Function("outputs", [t, x, u, p], [outputs], ["t", "x", "u", "p"], ["y"])

    # -- inverse problems (built on first use) ------------------------------------------------
    def _symbolic_muscles(self, p):
        """The model's muscles with their parameters replaced by entries of the symbol p."""
        out, i_p = [], 0
        for m0 in self.model.muscles:
            keys = m0.parameters + tuple(getattr(m0.activation, "parameters", ()))
            out.append(m0.with_values(**{key: p[i_p + j] for j, key in enumerate(keys)}))
            i_p += len(keys)
        return out

    def state_scales(self, p) -> np.ndarray:
        """Typical magnitude (n_x,) of each state, the units optimisers scale by: 1 for coordinates,
        speeds, activations and normalised forces, the formulation's scale for the other muscle states
        (l_M_opt from the parameter vector ``p`` for fiber lengths, m)."""
        model = self.model
        out = np.ones(self.n_x)
        for m in model.muscles:
            if not m.formulation.states:
                continue
            l_opt = float(p[model.parameters.index(f"/forceset/{m.name}/optimal_fiber_length")])
            for name, scale in zip(m.formulation.states, m.formulation.state_scales(l_opt)):
                out[model.states.names.index(f"/forceset/{m.name}/{name}")] = scale
        return out

    @cached_property
    def inverse_dynamics(self) -> ca.Function:
        """``(q, qd, qdd, tau_ext, p) -> (moment, inertial, gravity, passive, external)``, each (n_q,) N m.

        The generalised force the muscles must supply, from the equations of motion
        M(q) q'' + c(q, q') = g(q) + tau_passive(q, q') + tau_ext + tau_muscle:

            moment = inertial - gravity - passive - external,  inertial = M(q) q'' + c(q, q'),

        gravity = g(q) and passive = the passive joint moments, with the signs of the forward
        outputs ``|gravity_moment`` and ``|passive_moment`` (a moment that helps positive q is > 0).
        This is what OpenSim's InverseDynamicsTool reports with ``forces_to_exclude = Muscles``.
        Inputs: q (n_q,) rad, qd rad/s, qdd rad/s^2, tau_ext N m, p (n_p,).
        """
        model, sk, nq = self.model, self.model.skeleton, self.n_q
        q, qd, qdd = ca.SX.sym("q", nq), ca.SX.sym("qd", nq), ca.SX.sym("qdd", nq)
        tau_ext, p = ca.SX.sym("tau_ext", nq), ca.SX.sym("p", self.n_p)
        q_list, qd_list = [q[i] for i in range(nq)], [qd[i] for i in range(nq)]
        M = sk.mass_matrix(q_list)
        bias = sk.bias(q_list, qd_list)
        inertial = [sum((M[r][c] * qdd[c] for c in range(nq)), bias[r]) for r in range(nq)]
        passive = [0.0] * nq
        for f in model.passive_forces:
            j = model.coordinate_names.index(f.coordinate)
            passive[j] = passive[j] + f.moment(q[j], qd[j])
        gravity = sk.gravity_moment(q_list)
        moment = [inertial[j] - gravity[j] - passive[j] - tau_ext[j] for j in range(nq)]
        parts = [ca.vertcat(*v) for v in (moment, inertial, gravity, passive)] + [tau_ext]
        return ca.Function("inverse_dynamics", [q, qd, qdd, tau_ext, p], parts,
                           ["q", "qd", "qdd", "tau_ext", "p"],
                           ["moment", "inertial_moment", "gravity_moment", "passive_moment", "external_moment"])

    @cached_property
    def rigid_tendon_forces(self) -> ca.Function:
        """``(q, qd, p) -> (R, F_active, F_passive)``: what static optimization needs per instant.

        R (n_q, n_muscles) moment arms -dl_MT/dq, m. With the tendon taken as rigid (l_T = l_T_slack,
        fiber velocity v_MT cos(alpha); the muscle's own rigid-tendon formulation if it has one),
        F_active (n_muscles,) N is the active fiber force along the tendon at full activation,
        F_M0 f_L f_V cos(alpha) (f_V of the Thelen 2003 curves with the maximum velocity at a = 1),
        and F_passive = F_M0 f_PE cos(alpha). A muscle's force at activation a is then
        a F_active + F_passive, linear in a (OpenSim's StaticOptimizationTarget: a times
        ``calcInextensibleTendonActiveFiberForce(s, 1)``; it leaves F_passive out).
        """
        from .muscle.musculotendon import RigidTendon

        sk, nq = self.model.skeleton, self.n_q
        q, qd, p = ca.SX.sym("q", nq), ca.SX.sym("qd", nq), ca.SX.sym("p", self.n_p)
        q_list = [q[i] for i in range(nq)]
        arms, active, passive = [], [], []
        for m in self._symbolic_muscles(p):
            l_MT = m.path.length(sk, q_list)
            dl_dq = _path_jacobian(m.path, sk, q, l_MT)
            v_MT = ca.mtimes(dl_dq, qd)
            rigid = m.formulation if isinstance(m.formulation, RigidTendon) else RigidTendon()
            info = rigid.compute(m, 1.0, l_MT, v_MT)
            f_pas = m.max_isometric_force * info.passive_force_length * info.cos_pennation
            arms.append(-dl_dq.T)
            active.append(info.tendon_force - f_pas)
            passive.append(f_pas)
        R = ca.horzcat(*arms) if arms else ca.SX(nq, 0)
        return ca.Function("rigid_tendon_forces", [q, qd, p],
                           [R, ca.vertcat(*active) if active else ca.SX(0, 1),
                            ca.vertcat(*passive) if passive else ca.SX(0, 1)],
                           ["q", "qd", "p"], ["moment_arms", "active_force", "passive_force"])

    def __repr__(self):
        return f"System({self.model.name}: n_x={self.n_x}, n_u={self.n_u}, n_p={self.n_p})"

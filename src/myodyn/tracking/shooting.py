"""Direct single shooting of the tracking problem with exact gradients (the course's fmincon route).

Excitations are piecewise linear between ``problem.nodes`` equally spaced nodes on [t0, t1]. The
model's own state equations (``System.rhs``, explicit muscles) are integrated by the classical
fixed-step RK4 (step ``STEP`` s), written symbolically with CasADi (``mapaccum`` of one step), so
the objective's and the constraints' derivatives are exact derivatives of the discrete integration
(automatic differentiation, not finite differences). The step is below the stability limit of RK4
(|h lambda| < 2.78) for the stiffest tendon dynamics of the elbow models (lambda ~ -5700/s at
activation 0.01).

Decision vector::

    w = vec E (n_m, n_nodes)

the nodal excitations, column-major (all muscles at node 0, then node 1, ...). The initial
coordinates and speeds are the problem's fixed values (shooting needs them fixed), the initial
activation is e(t0) and the elastic-tendon states are in static equilibrium with it, computed
inside the NLP (a tabulated start refined by Newton steps, differentiated exactly): out of
equilibrium the explicit muscle at low activation has rates of 1e13/s, which no line search survives.

Objective: the tracking integral by the trapezoidal rule on the RK4 grid plus the effort integral of
the piecewise-linear excitations, exact per interval: h/3 (e_k^2 + e_k e_k+1 + e_k+1^2), and the
excitation-rate term w_r (e_k+1 - e_k)^2 / h when the problem has one.
Constraints g, in order: final conditions (= value), then
the states the problem bounds explicitly (field ``state_bounds``) and the tendon force caps at every
node (inequalities). The default coordinate range and speed bounds are not imposed (each row costs
a sweep through the integration; collocation imposes them everywhere).

Solvers: ``"slsqp"`` (scipy's SLSQP, sequential quadratic programming: the fmincon analog) and
``"ipopt"`` (CasADi nlpsol, exact gradients and Jacobians, limited-memory Hessian with
``LBFGS_HISTORY`` pairs).
"""
from __future__ import annotations

import math
import time as _time
from pathlib import Path

import casadi as ca
import numpy as np

from .. import progress as _progress
from ..errors import InputError
from ..initial import equilibrium
from .result import finish

#: RK4 step, s
STEP = 2.5e-4
#: IPOPT's quasi-Newton memory (the exact Hessian through thousands of RK4 steps costs ~30 s per
#: iteration; IPOPT's default memory of 6 crawls on this ill-conditioned objective)
LBFGS_HISTORY = 50
#: excitations at which the initial equilibrium is tabulated (then refined by Newton steps)
EQUILIBRIUM_GRID = 25
#: output interval of the solution table, s (a divisor of the node spacing is used)
OUTPUT_DT = 0.01


def rk4_step(model, h):
    """``(x, e_a, e_b, e_c, p) -> x_next``: one classical RK4 step of length h (s) of the model's
    rhs with excitations e_a, e_b, e_c (n_m,) at the step's start, middle and end."""
    sys_ = model.system
    nq = sys_.n_q
    x = ca.SX.sym("x", sys_.n_x)
    ea, eb, ec = (ca.SX.sym(n, len(model.muscles)) for n in ("e_a", "e_b", "e_c"))
    p = ca.SX.sym("p", sys_.n_p)
    z = ca.SX.zeros(nq)
    f = lambda xx, e: sys_.rhs(0.0, xx, ca.vertcat(e, z), p)      # noqa: E731  (autonomous model)
    k1 = f(x, ea)
    k2 = f(x + h / 2 * k1, eb)
    k3 = f(x + h / 2 * k2, eb)
    k4 = f(x + h * k3, ec)
    return ca.Function("rk4_step", [x, ea, eb, ec, p], [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])


class ShootingProblem:
    """The single-shooting NLP of a resolved tracking problem: ``J(w)``, ``g(w)``, their derivatives,
    bounds, and the trajectory of a decision vector (see the module docstring for the layout).
    ``jit``: compile the objective and constraint functions to machine code when a C compiler exists."""

    def __init__(self, resolved, step=STEP, jit=True):
        pr, model = resolved.problem, resolved.model
        sys_ = model.system
        self.resolved, self.model = resolved, model
        nq, n_x, n_m = sys_.n_q, sys_.n_x, len(model.muscles)
        t0, t1 = resolved.span
        n_nodes = pr.nodes
        n_int = n_nodes - 1
        per = max(1, int(math.ceil((t1 - t0) / n_int / step)))          # RK4 steps per node interval
        K = per * n_int
        h = (t1 - t0) / K
        self.t_nodes = np.linspace(t0, t1, n_nodes)
        self.t_grid = np.linspace(t0, t1, K + 1)
        self.per, self.h = per, h
        fixed = np.isfinite(resolved.x0_fixed[:2 * nq])
        if not fixed.all():
            raise InputError(f"{pr.source}: single shooting needs the initial coordinates and speeds fixed "
                             f"(fields 'initial.coordinates' and 'initial.speeds'); use collocation for a free start")
        act = resolved.activation_rows()
        self.act = act
        elastic = [(k, model.states.names.index(f"/forceset/{m.name}/{m.formulation.states[0]}"))
                   for k, m in enumerate(model.muscles) if m.formulation.states]
        self.elastic = elastic
        self.n_w = n_m * n_nodes
        w = ca.MX.sym("w", self.n_w)
        E = ca.reshape(w, n_m, n_nodes)
        p = ca.DM(resolved.p)
        if pr.initial_activation != "excitation" or not pr.initial_equilibrium:
            raise InputError(f"{pr.source}: single shooting supports the default initial state only (fields "
                             f"'initial.activation' = excitation, 'initial.equilibrium' = true)")
        # x0: fixed q, q'; activation = e(t0); elastic-tendon states at static equilibrium with e(t0)
        x_fixed = resolved.x0_fixed[:2 * nq]
        s0 = (_initial_equilibrium(model, x_fixed, resolved.p, *pr.excitation_bounds)(E[:, 0]) if elastic
              else ca.MX(0, 1))
        x0_parts = [ca.DM(x_fixed)]
        i_s = 0
        for k, m in enumerate(model.muscles):
            if m.activation.states:
                x0_parts.append(E[k, 0])
            if m.formulation.states:
                x0_parts.append(s0[i_s])
                i_s += 1
        x0 = ca.vertcat(*x0_parts)
        # excitations at the RK4 sub-points: linear interpolation matrices (n_nodes, K)
        tau = (np.arange(K) * h)
        Ba, Bb, Bc = (self._interp(t0 + tau + off) for off in (0.0, h / 2, h))
        step_f = rk4_step(model, h).mapaccum("rk4", K)
        Xs = step_f(x0, ca.mtimes(E, ca.DM(Ba)), ca.mtimes(E, ca.DM(Bb)), ca.mtimes(E, ca.DM(Bc)), p)   # (n_x, K)
        Xall = ca.horzcat(x0, Xs)                                                                   # (n_x, K+1)
        q_hat = resolved.q_hat(self.t_grid)
        wt = np.full(K + 1, h)
        wt[[0, -1]] = h / 2
        # the integrals, with masks (1 = counted) on the RK4 grid points and on the node intervals: the
        # derivative-free methods grow the horizon over them (:mod:`.derivative_free`)
        mt, me = ca.MX.sym("track_mask", K + 1), ca.MX.sym("effort_mask", n_int)
        track = 0
        for c, jq in enumerate(resolved.tracked):
            track = track + resolved.weights[c] * ca.dot(ca.DM(wt) * mt, ((Xall[jq, :] - ca.DM(q_hat[:, c]).T) ** 2).T)
        dt_n = np.diff(self.t_nodes)
        if pr.effort_of == "excitation":
            ea, eb = E[:, :-1], E[:, 1:]
            effort = pr.effort_weight * ca.sum1(ca.mtimes(ea ** 2 + ea * eb + eb ** 2, ca.DM(dt_n / 3) * me))
        else:
            a_row = dict(act)
            A = ca.vertcat(*[Xall[a_row[k], :] if k in a_row else ca.mtimes(E[k, :], ca.DM(self._interp(self.t_grid)))
                             for k in range(n_m)])
            effort = pr.effort_weight * ca.sum1(ca.mtimes(A ** 2, ca.DM(wt) * mt))
        # excitation rate (linear between nodes): w_r sum (e_b - e_a)^2 / dt per interval
        rate = resolved.rate_weight * ca.sum1(ca.mtimes((E[:, 1:] - E[:, :-1]) ** 2, ca.DM(1.0 / dt_n) * me))
        self.masked = ca.Function("shooting_masked_objective", [w, mt, me], [track + effort + rate])
        self.track_mask, self.effort_mask = mt, me
        track, effort, rate = (ca.substitute(v, ca.vertcat(mt, me), ca.DM.ones(K + 1 + n_int)) for v in (track, effort, rate))
        J = track + effort + rate
        # constraints
        g, lbg, ubg = [], [], []

        def add(expr, lo, hi):
            g.append(expr)
            lbg.append(np.broadcast_to(lo, (expr.numel(),)).astype(float))
            ubg.append(np.broadcast_to(hi, (expr.numel(),)).astype(float))

        for s, v in resolved.final.items():
            add(Xall[s, -1], v, v)
        node_cols = np.arange(0, K + 1, per)
        Xn = Xall[:, node_cols[1:].tolist()]
        for key in pr.state_bounds:                # state bounds the problem states (at the nodes)
            j = model.states.index(key)
            add(ca.vec(Xn[j, :]), resolved.lo[j], resolved.hi[j])
        if resolved.caps:
            U = ca.vertcat(E[:, 1:], ca.DM.zeros(nq, n_int))
            Y = sys_.outputs.map(n_int)(ca.DM(self.t_nodes[1:]).T, Xn, U, p)
            for k, cap in resolved.caps.items():
                row = sys_.output_names.index(f"/forceset/{model.muscle_names[k]}|tendon_force")
                add(ca.vec(Y[row, :]) / cap, -np.inf, 1.0)
        self.g_expr = ca.vertcat(*g) if g else ca.MX(0, 1)
        self.lbg = np.concatenate(lbg) if lbg else np.zeros(0)
        self.ubg = np.concatenate(ubg) if ubg else np.zeros(0)
        self.w, self.J_expr = w, J
        self.jit = _jit_options() if jit else {}
        if self.jit:
            report, t_jit = _progress.current(), _time.perf_counter()
            report("compiling the shooting objective and constraints with CasADi's jit (gcc -O1; ~3 s on the "
                   "reference problem, for every solve: not cached); the run waits for it")
        self.f = ca.Function("shooting_objective", [w], [J, ca.gradient(J, w)], self.jit)
        self.terms = ca.Function("shooting_terms", [w], [track, effort, rate])
        self.gf = ca.Function("shooting_constraints", [w], [self.g_expr, ca.jacobian(self.g_expr, w)], self.jit)
        if self.jit:
            report(f"compiled the shooting functions in {_progress.duration(_time.perf_counter() - t_jit)}")
        self.traj = ca.Function("shooting_trajectory", [w], [Xall])
        e_lo, e_hi = pr.excitation_bounds
        self.lbw = np.full(n_m * n_nodes, e_lo)
        self.ubw = np.full(n_m * n_nodes, e_hi)
        self.n_m, self.n_nodes = n_m, n_nodes

    def _interp(self, t):
        """(n_nodes, len(t)) matrix B with e(t) = E B for piecewise-linear E at the nodes."""
        tn = self.t_nodes
        B = np.zeros((tn.size, np.size(t)))
        for i, ti in enumerate(np.atleast_1d(t)):
            k = min(max(int(np.searchsorted(tn, ti, side="right")) - 1, 0), tn.size - 2)
            a = (ti - tn[k]) / (tn[k + 1] - tn[k])
            B[k, i], B[k + 1, i] = 1.0 - a, a
        return B

    def guess(self, e0=0.1):
        """w0: constant excitations e0."""
        return np.full(self.n_w, min(max(e0, self.lbw[0]), self.ubw[0]))

    def objective(self, w):
        J, grad = self.f(w)
        return float(J), np.array(grad).ravel()

    def constraints(self, w):
        g, jac = self.gf(w)
        return np.array(g).ravel(), np.array(jac)

    def violation(self, w):
        g = self.constraints(w)[0]
        v = np.maximum(self.lbg - g, g - self.ubg)
        vb = np.maximum(self.lbw - w, w - self.ubw)
        return max(float(np.max(v, initial=0.0)), float(np.max(vb, initial=0.0)))

    def trajectory(self, w):
        """(time (n_out,), X (n_x, n_out), E (n_m, n_out)) on the output grid (OUTPUT_DT or finer)."""
        X = np.array(self.traj(w))
        stride = max(1, int(round(OUTPUT_DT / self.h)))
        while self.per % stride:
            stride -= 1
        cols = np.arange(0, self.t_grid.size, stride)
        E = np.reshape(w[:self.n_m * self.n_nodes], (self.n_m, self.n_nodes), order="F")
        t = self.t_grid[cols]
        return t, X[:, cols], E @ self._interp(t)


def _jit_options():
    """CasADi options that compile a function to machine code with the C compiler (6x faster
    objective and gradient on the reference problem, ~3 s to build), or {} without a compiler."""
    from ..native import compiler
    cc = compiler()
    if cc is None:
        return {}
    import tempfile
    # CasADi writes the C source and the library into the temporary folder and removes them when the
    # function is destroyed
    return {"jit": True, "compiler": "shell", "jit_name": "myodyn_shooting", "jit_temp_suffix": True,
            "jit_options": {"compiler": cc, "flags": ["-O1"], "verbose": False,
                            "directory": tempfile.gettempdir() + "/"}}


def _initial_equilibrium(model, x_fixed, p, e_lo, e_hi):
    """``e (n_m,) -> s (n_s,)``: the elastic-tendon muscle states in static equilibrium (as
    :func:`myodyn.initial_state`) at the fixed coordinates and speeds x_fixed (2 n_q,), activation =
    excitation e: a linear interpolant of equilibria solved on a grid of excitations in [e_lo, e_hi],
    refined by the system's Newton steps on the equilibrium residual (``MuscleFunctions.newton``),
    all symbolic: exact derivatives, compilable."""
    from .collocation import projection
    sys_ = model.system
    nq = sys_.n_q
    q, qd = x_fixed[:nq], x_fixed[nq:2 * nq]
    e = ca.SX.sym("e", len(model.muscles))
    grid = np.linspace(e_lo, e_hi, EQUILIBRIUM_GRID)
    out = []
    for k, m in enumerate(model.muscles):
        if not m.formulation.states:
            continue
        f = sys_.muscle_functions[m.name]
        l_MT, v_MT = float(f.length(q, p)), float(f.speed(q, qd, p))
        proj = []
        for eg in grid:
            a = float(m.activation.effective(eg)) if m.activation.states else float(eg)
            proj.append(float(projection(m, equilibrium(model, m, a, q, qd, p)[0], l_MT)))
        start = ca.interpolant(f"{m.name}_equilibrium_guess", "linear", [grid], proj)(e[k])
        a = m.activation.effective(e[k]) if m.activation.states else e[k]
        x_eq = f.newton(start, a, l_MT, v_MT, p)[0]
        out.append(f.state_from_projection(x_eq, l_MT, p))
    return ca.Function("initial_equilibrium", [e], [ca.vertcat(*out)])


def solve_shooting(resolved, progress=None, replay=True, solver="ipopt", step=STEP, guess=None):
    """Solve by single shooting with ``solver`` = ``"ipopt"`` or ``"slsqp"``; a :class:`TrackingResult`.
    ``progress`` (:mod:`myodyn.progress`): a line every ``progress.EVERY`` iterations (at most one per 5 s) and one at the end
    ("shooting stage 1 of 1": objective, constraint violation, iterations, time)."""
    if solver not in ("ipopt", "slsqp"):
        raise InputError(f"shooting: solver must be 'ipopt' or 'slsqp', got {solver!r}")
    with _progress.using(progress) as report:
        return _solve_shooting(resolved, report, replay, solver, step, guess)


def _solve_shooting(resolved, report, replay, solver, step, guess):
    wall0 = _time.perf_counter()
    pr = resolved.problem
    sp = ShootingProblem(resolved, step=step)
    w0 = np.clip(sp.guess() if guess is None else np.asarray(guess, dtype=float), sp.lbw, sp.ubw)
    report(f"single shooting ({solver}): {sp.n_w} variables, {sp.lbg.size} constraints, {pr.nodes} excitation "
           f"nodes, RK4 step {sp.h * 1e3:.3g} ms")
    if solver == "ipopt":
        nlp = {"x": sp.w, "f": sp.J_expr, "g": sp.g_expr}
        monitor, cb = _progress.ipopt_monitor("shooting", sp.n_w, int(sp.lbg.size))
        if cb is not None:
            cb.bounds = (sp.lbg, sp.ubg)
        opts = {"print_time": False, **monitor, "ipopt": {"tol": pr.tol, "max_iter": pr.max_iter,
                                               "print_level": _progress.ipopt_print_level(),
                                               "sb": "yes", "hessian_approximation": "limited-memory",
                                               "limited_memory_max_history": LBFGS_HISTORY,
                                               "mu_strategy": "adaptive"}}
        S = ca.nlpsol("tracking_shooting", "ipopt", nlp, opts)
        sol = S(x0=w0, lbx=sp.lbw, ubx=sp.ubw, lbg=sp.lbg, ubg=sp.ubg)
        st = S.stats()
        w = np.array(sol["x"]).ravel()
        success, status, iters = bool(st.get("success", False)), st.get("return_status", "?"), st.get("iter_count", -1)
    else:
        from scipy.optimize import Bounds, minimize
        cons = []
        g_eq = np.isclose(sp.lbg, sp.ubg)
        if g_eq.any():
            cons.append({"type": "eq", "fun": lambda w: sp.constraints(w)[0][g_eq] - sp.lbg[g_eq],
                         "jac": lambda w: sp.constraints(w)[1][g_eq]})
        lo_f, hi_f = ~g_eq & np.isfinite(sp.lbg), ~g_eq & np.isfinite(sp.ubg)
        if lo_f.any():
            cons.append({"type": "ineq", "fun": lambda w: sp.constraints(w)[0][lo_f] - sp.lbg[lo_f],
                         "jac": lambda w: sp.constraints(w)[1][lo_f]})
        if hi_f.any():
            cons.append({"type": "ineq", "fun": lambda w: sp.ubg[hi_f] - sp.constraints(w)[0][hi_f],
                         "jac": lambda w: -sp.constraints(w)[1][hi_f]})
        count, last = [0], [_time.perf_counter()]

        def callback(w):
            count[0] += 1
            if report.enabled and (report.verbose or (count[0] % _progress.EVERY == 0
                                                      and _time.perf_counter() - last[0] >= _progress.MIN_INTERVAL)):
                last[0] = _time.perf_counter()
                report(f"  shooting iteration {count[0]}: objective {sp.objective(w)[0]:.6g}, constraint violation "
                       f"{sp.violation(w):.3g}")

        res = minimize(sp.objective, w0, jac=True, method="SLSQP", bounds=Bounds(sp.lbw, sp.ubw), constraints=cons,
                       callback=callback, options={"maxiter": pr.max_iter, "ftol": pr.tol * 1e-3})
        w = np.clip(res.x, sp.lbw, sp.ubw)
        success, status, iters = bool(res.success), f"SLSQP: {res.message}", int(res.nit)
    wall = _time.perf_counter() - wall0
    tr, ef, rt = (float(v) for v in sp.terms(w))
    violation = sp.violation(w)
    report(f"shooting stage 1 of 1 ({solver}): objective {tr + ef:.6g}, constraint violation {violation:.3g}, "
           f"{iters} iterations ({status}), {wall:.2f} s")
    t, X, E = sp.trajectory(w)
    notes = [f"single shooting ({solver}; {pr.nodes} piecewise-linear excitation nodes, RK4 step {sp.h * 1e3:.3g} ms, "
             f"exact gradients by automatic differentiation)"]
    result = finish(resolved, f"shooting ({solver})", t, X, E, success, status, iters, tr + ef,
                    {"tracking": tr, "effort": ef, "rate": rt}, violation, wall, notes, do_replay=replay,
                    extra={"nodes": pr.nodes, "rk4_step_s": sp.h, "n_variables": sp.n_w})
    result.decision = w
    return result

"""Dynamic muscle distribution: excitations over the whole motion by direct collocation.

The motion fixes q(t), q'(t) and q''(t); what remains free are the muscles' own states
(activation, and fiber length or normalised tendon force for an elastic tendon) and their
excitations e(t). On the motion's time nodes t_k, with x_k = (q_k, q'_k, s_k), u_k = (e_k,
tau_ext,k + f_opt r_k) and f the model's own compiled state equations (``System.rhs``, the
same function forward simulation integrates), minimise

    J = sum_k w_k (sum_i e_ik^2 + sum_j r_jk^2)            (trapezoidal weights w_k, s)

subject to, for every interval and node,

    s_k+1 - s_k = h_k / 2 (f_s(x_k, u_k) + f_s(x_k+1, u_k+1))   (trapezoidal collocation),
    f_q''(x_k, u_k) = q''_k                                     (the motion's accelerations),

bounds a_min <= e, a <= 1 and physiological bounds on the fiber states; r_j are optional
reserve actuators (optimal force f_opt N m) on the free coordinates. This is De Groote et
al. (2016, Ann Biomed Eng 44:2922) "muscle redundancy" solved on the model's explicit
dynamics; CasADi gives IPOPT exact sparse derivatives. The initial muscle state is free. The
guess is static optimisation's activations with the muscles in static equilibrium.

Because f is the forward model, the solution is dynamically consistent up to the collocation
error: a forward simulation of the excitations (linear between nodes) from the solution's
initial state replays the motion; the report gives that replay error.

First-order activation on otherwise smooth curves (Millard 2012) goes through a continuation: the
u > a switch blended at b = 10, 100, 1e3, 1e4 (:mod:`myodyn.continuation`), one NLP in scaled
variables with b a parameter, each stage warm-started; the replay runs on the exact model.
"""
from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .. import progress as _progress
from ..continuation import SMOOTHING_STAGES, WARM_START, has_kinks, smoothed
from ..errors import InputError, ModelError, SolverError
from ..initial import initial_state
from ..results import SolverReport
from ..simulate import simulate


#: upper bound of the normalised tendon-force state in the collocation
MAX_TENDON_FORCE = 5.0
#: optimal force (N m) of the helper reserves of the first of the two solves without user reserves
HOMOTOPY_RESERVE = 1.0
#: IPOPT iterations of the first attempt (from the guess, helper reserves at 0) before the continuation
FIRST_ATTEMPT_ITERATIONS = 300
#: rescalings of the static guess towards the moment with elastic tendons in equilibrium
GUESS_SECANT_STEPS = 3


@dataclass
class DynamicOptimization:
    """Dynamic distribution strategy for :func:`myodyn.inverse` (``method="dynamic"``).

    ``reserves``: None, an optimal force N m for a reserve on every free coordinate, or
    {coordinate: optimal force}. ``tol``: IPOPT tolerance. ``replay``: simulate the excitations
    forward and report the largest coordinate error (deg). ``max_iter``: IPOPT iterations.
    ``verbose``: IPOPT's own output (as ``myodyn.inverse(..., progress="verbose")``); progress lines
    per stage follow :mod:`myodyn.progress`.
    """

    reserves: object = None
    tol: float = 1e-8
    max_iter: int = 3000
    replay: bool = True
    verbose: bool = False

    name = "dynamic"

    def __post_init__(self):
        from .static import StaticOptimization
        StaticOptimization(reserves=self.reserves)          # same validation of reserves
        if not (isinstance(self.tol, (int, float)) and self.tol > 0):
            raise InputError(f"dynamic optimization: tol must be > 0, got {self.tol!r}")
        if not (isinstance(self.max_iter, int) and self.max_iter > 0):
            raise InputError(f"dynamic optimization: max_iter must be a positive integer, got {self.max_iter!r}")

    def reserve_forces(self, model) -> dict:
        from .static import StaticOptimization
        return StaticOptimization(reserves=self.reserves).reserve_forces(model)

    def solve(self, model, motion, p, parts):
        """Columns {name: (n_t,) array}, a :class:`SolverReport` and extras (reserve use, replay)."""
        return solve_dynamic(self, model, motion, p, parts)


def _state_bounds(model, p):
    """Lower and upper bounds (n_s,) on the muscle states in the model's order: activation in
    [minimum activation, 1], the others from their formulation (l_M_opt from ``p``)."""
    lo, hi = [], []
    for m in model.muscles:
        if m.activation.states:
            lo.append(float(getattr(m.activation, "minimum_activation", 0.0)))
            hi.append(1.0)
        if m.formulation.states:
            l_opt = p[model.parameters.index(f"/forceset/{m.name}/optimal_fiber_length")]
            for a, b in m.formulation.state_bounds(m, l_opt, MAX_TENDON_FORCE):
                lo.append(a)
                hi.append(b)
    return np.array(lo), np.array(hi)


#: sharpness of the blended activation switch in each stage of the continuation (b = 1e5 did not converge on
#: the Millard elbow; the replay on the exact model shows that 1e4 is sharp enough there: 0.025 deg)
STAGES = SMOOTHING_STAGES[:4]


def _continuation(model):
    """Whether the distribution goes through the blended kinks (:mod:`myodyn.continuation`), in scaled
    variables: for first-order activation on otherwise smooth curves (Millard 2012: IPOPT stalled on the
    exact problem, 3400 iterations; through the blend it converges in ~400). Not for Thelen 2003's curves:
    the exact problem converges (984 iterations on the test motion) and through the blend it took
    5000-10000 (with or without its force-velocity kink blended, scaled or not; measured)."""
    return has_kinks(model) and not any(hasattr(m.curves, "fv_smoothing") for m in model.muscles)


def _node_functions(model, kinks=False):
    """The collocation's model functions, all muscles; b, the last input, the sharpness of the
    muscles' blended kinks when ``kinks`` (:mod:`myodyn.continuation`), unused otherwise.

    ``node``: (y, e, v, l_MT, v_MT, p, b) -> (y', residuals, F) at a node: y the muscle states in
    the model's order (activation first per muscle), e the excitations (used by the muscles
    without activation dynamics, whose activation it is), v the normalised fiber velocities of
    the elastic-tendon muscles (the implicit controls), l_MT, v_MT the path lengths and speeds
    the motion imposes; F the tendon forces (N). ``rate``: (a, e, p, b) -> a' of the muscles with
    activation dynamics. Also the rows of y that are activations."""
    n_p = len(model.parameters)
    p, b = ca.SX.sym("p", n_p), ca.SX.sym("b")
    ys, es, vs, ls, ws = [], [], [], [], []
    ydot, res, force = [], [], []
    a_syms, e_syms, rates, act_rows = [], [], [], []
    i_p = 0
    for m0 in model.muscles:
        keys = m0.parameters + tuple(getattr(m0.activation, "parameters", ()))
        m = m0.with_values(**{key: p[i_p + j] for j, key in enumerate(keys)})
        m = smoothed(m, b) if kinks else m
        i_p += len(keys)
        e, l_MT, v_MT = ca.SX.sym(f"e_{m.name}"), ca.SX.sym(f"l_{m.name}"), ca.SX.sym(f"w_{m.name}")
        es.append(e), ls.append(l_MT), ws.append(v_MT)
        if m.activation.states:
            a_state = ca.SX.sym(f"a_{m.name}")
            act_rows.append(len(ys))
            ys.append(a_state)
            ydot.append(ca.SX(0.0))                       # activation rows: see ``rate``
            a = m.activation.effective(a_state)
            a_i, e_i = ca.SX.sym(f"ai_{m.name}"), ca.SX.sym(f"ei_{m.name}")
            a_syms.append(a_i), e_syms.append(e_i)
            rates.append(m.activation.rate(a_i, e_i))
        else:
            a = e
        if m.formulation.states:
            x = ca.SX.sym(f"x_{m.name}")
            v = ca.SX.sym(f"v_{m.name}")
            ys.append(x), vs.append(v)
            (dx,), imbalance, F_T_tilde = m.formulation.implicit(m, a, l_MT, v_MT, (x,), v)
            ydot.append(dx)
            res.append(imbalance)
            force.append(F_T_tilde * m.max_isometric_force)
        else:
            force.append(m.formulation.compute(m, a, l_MT, v_MT).tendon_force)
    cat = lambda items: ca.vertcat(*items) if items else ca.SX(0, 1)     # noqa: E731
    node = ca.Function("collocation_node", [cat(ys), cat(es), cat(vs), cat(ls), cat(ws), p, b],
                       [cat(ydot), cat(res), cat(force)], ["y", "e", "v", "l_MT", "v_MT", "p", "b"], ["ydot", "res", "F"])
    rate = ca.Function("activation_rate", [cat(a_syms), cat(e_syms), p, b], [cat(rates)], ["a", "e", "p", "b"],
                       ["adot"])
    return node, rate, act_rows


def _guess(model, motion, p, static_cols, tau):
    """States (n_s, n_t), excitations (n_m, n_t) and normalised fiber velocities (n_v, n_t):
    static optimisation's activations, scaled per node (a few secant steps on one factor) so that
    the muscles in static equilibrium with their elastic tendons supply the moment ``tau``
    (n_q, n_t); the fiber velocities the explicit dynamics give there."""

    sys_ = model.system
    nq, n_t = sys_.n_q, motion.time.size
    names = model.muscle_names
    E = np.array([static_cols[f"/forceset/{m}/activation"] for m in names]).reshape(len(names), n_t)
    a_min = np.array([float(getattr(m.activation, "minimum_activation", 0.0)) for m in model.muscles])[:, None]
    paths = model.skeleton.coordinate_paths()
    moment_rows = [sys_.output_names.index(f"{cp}|muscle_moment") for cp in paths]
    outputs = sys_.outputs.map(n_t)

    def equilibrium(Ek):
        X = np.zeros((sys_.n_x, n_t))
        for k in range(n_t):
            init = {f"{cp}/value": motion.q[k, j] for j, cp in enumerate(paths)}
            init.update({f"{cp}/speed": motion.qd[k, j] for j, cp in enumerate(paths)})
            X[:, k] = initial_state(model, init, excitation0=Ek[:, k], parameters=p)
        U = np.vstack([Ek, np.zeros((nq, n_t))])
        return X, np.array(outputs(motion.time[None, :], X, U, p))

    def mismatch(Y):
        return np.sum((Y[moment_rows] - tau) ** 2, axis=0)

    X, Y = equilibrium(E)
    if any(m.formulation.states for m in model.muscles):
        c_prev, err_prev = np.ones(n_t), mismatch(Y)
        c = np.full(n_t, 1.1)
        for _ in range(GUESS_SECANT_STEPS):
            E_c = np.clip(E * c, a_min, 1.0)
            X_c, Y_c = equilibrium(E_c)
            err = mismatch(Y_c)
            better = err < err_prev
            X[:, better], Y[:, better], E_best = X_c[:, better], Y_c[:, better], None
            E[:, better] = E_c[:, better]
            # secant on the moment of the flexion-dominant direction: rescale by the ratio of moments
            m_c = np.sum(Y_c[moment_rows] * tau, axis=0)
            target = np.sum(tau * tau, axis=0)
            with np.errstate(divide="ignore", invalid="ignore"):
                step = np.where(np.abs(m_c) > 1e-12, target / m_c, 1.0)
            c_prev, err_prev = c, np.minimum(err, err_prev)
            c = np.clip(c * np.where(np.isfinite(step), step, 1.0), 0.2, 5.0)
    V = np.array([Y[sys_.output_names.index(f"/forceset/{m.name}|normalized_fiber_velocity")]
                  for m in model.muscles if m.formulation.states]).reshape(-1, n_t)
    return X[2 * nq:], E, V


def solve_dynamic(strategy, model, motion, p, parts):
    from .static import StaticOptimization, solve_static

    sys_ = model.system
    nq, n_t, n_m = sys_.n_q, motion.time.size, len(model.muscles)
    n_s = sys_.n_x - 2 * nq
    n_v = sum(1 for m in model.muscles if m.formulation.states)
    if n_m == 0:
        raise InputError(f"{model.source}: dynamic optimization needs muscles; model {model.name} has none")
    if n_t < 3:
        raise InputError(f"dynamic optimization needs at least 3 time nodes, the motion has {n_t}")
    free = [j for j, c in enumerate(model.skeleton.coordinates) if not c.locked]
    reserves = strategy.reserve_forces(model)
    # without reserves asked for, weak helper reserves (held at 0) are there for a continuation when
    # the solve from the guess fails: solve with them, then without them from that solution
    homotopy = not reserves
    solve_reserves = reserves or {model.coordinate_names[j]: HOMOTOPY_RESERVE for j in free}
    n_r = len(solve_reserves)
    wall0 = _time.perf_counter()

    static_cols, static_report, _ = solve_static(StaticOptimization(reserves=strategy.reserves or 1e3), model,
                                                 motion, p, parts)
    S0, E0, V0 = _guess(model, motion, p, static_cols, np.asarray(parts["moment"]).T)

    t = motion.time
    h = np.diff(t)
    w = np.zeros(n_t)
    w[:-1] += h / 2
    w[1:] += h / 2
    Q, QD = motion.q.T, motion.qd.T                                  # (n_q, n_t)
    funcs = [sys_.muscle_functions[name] for name in model.muscle_names]
    L = np.vstack([np.array(f.length.map(n_t)(Q, p)) for f in funcs])              # (n_m, n_t)
    W = np.vstack([np.array(f.speed.map(n_t)(Q, QD, p)) for f in funcs])           # (n_m, n_t)
    R = np.stack([np.array(f.moment_arms.map(n_t)(Q, p)) for f in funcs], axis=1)   # (n_q, n_m, n_t)
    tau = np.asarray(parts["moment"]).T                                             # (n_q, n_t)

    kinks = _continuation(model)
    node, rate, act_rows = _node_functions(model, kinks)
    act = [i for i, m in enumerate(model.muscles) if m.activation.states]     # excitation held per interval
    fiber_rows = [i for i in range(n_s) if i not in act_rows]
    # the NLP's units: fiber lengths by l_M_opt (a ~0.1 m fiber moves the moment by ~1e4 N m per m); only on
    # the continuation's path: the exact Thelen elbow converged unscaled and stalled scaled (measured)
    s_scale = sys_.state_scales(p)[2 * nq:] if kinks else np.ones(n_s)
    n_z = (n_s + n_m + n_v + n_r) * n_t
    z_scale = np.concatenate([np.tile(s_scale, n_t), np.ones((n_m + n_v + n_r) * n_t)])
    wz, b = ca.MX.sym("w", n_z), ca.MX.sym("b")
    z = ca.DM(z_scale) * wz
    sizes = np.cumsum([0, n_s * n_t, n_m * n_t, n_v * n_t, n_r * n_t])
    S, E, V, Rr = (ca.reshape(z[int(sizes[i]):int(sizes[i + 1])], n, n_t) for i, n in enumerate((n_s, n_m, n_v, n_r)))
    Ydot, Res, F = node.map(n_t)(S, E, V, ca.DM(L), ca.DM(W), ca.DM(p), b)
    half = ca.DM(h).T / 2
    parts_g = []
    if fiber_rows:                                  # trapezoidal rule on the fiber states
        Sf, Yf = S[fiber_rows, :], Ydot[fiber_rows, :]
        parts_g.append(ca.vec((Sf[:, 1:] - Sf[:, :-1] - (Yf[:, :-1] + Yf[:, 1:]) * ca.repmat(half, len(fiber_rows), 1))
                              / s_scale[fiber_rows]))
    if act:                                         # ... and on activation, with the interval's excitation
        A, Ea = S[act_rows, :], E[act, :]
        r0 = rate.map(n_t - 1)(A[:, :-1], Ea[:, :-1], ca.DM(p), b)
        r1 = rate.map(n_t - 1)(A[:, 1:], Ea[:, :-1], ca.DM(p), b)
        parts_g.append(ca.vec(A[:, 1:] - A[:, :-1] - (r0 + r1) * ca.repmat(half, len(act), 1)))
        parts_g.append(ca.vec(Ea[:, -1] - Ea[:, -2]))         # the last node shows the last interval's value
    moments = []
    for j in free:                                                  # sum_i r_ij F_i + reserve = tau_j
        row = ca.sum1(ca.DM(R[j]) * F)
        if model.coordinate_names[j] in solve_reserves:
            k = list(solve_reserves).index(model.coordinate_names[j])
            row = row + solve_reserves[model.coordinate_names[j]] * Rr[k, :]
        moments.append(row - ca.DM(tau[j]).T)
    scale = max(1.0, float(np.max(np.abs(tau[free]))) if tau.size else 1.0)
    g = ca.vertcat(*parts_g, ca.vec(Res), *[ca.vec(mm) / scale for mm in moments])
    held = np.zeros(n_t)
    held[:-1] = h
    weights = np.array([held if i in act else w for i in range(n_m)])
    J = ca.sum2(ca.sum1(ca.DM(weights) * E ** 2)) + (ca.mtimes(ca.sum1(Rr ** 2), ca.DM(w)) if n_r else 0)
    report = _progress.current()
    ipopt = {"tol": strategy.tol, "max_iter": strategy.max_iter,
             "print_level": 5 if strategy.verbose else _progress.ipopt_print_level(),
             "sb": "yes", "mu_strategy": "adaptive",
             # curves that are C1 but not C2 (Millard's Bezier pieces) can stall the dual residual once the
             # problem is feasible and the objective settled: accept that, feasible to 1e-6 (reported as such)
             "acceptable_tol": 1e-2, "acceptable_iter": 10, "acceptable_constr_viol_tol": 1e-6,
             "acceptable_obj_change_tol": 1e-9}
    nlp = {"x": wz, "p": b, "f": J, "g": g}
    if kinks:          # many iterations over the stages: expand to SX once
        f_sx = ca.Function("dynamic_nlp", [wz, b], [J, g]).expand()
        w_sx, b_sx = ca.SX.sym("w", n_z), ca.SX.sym("b")
        J_sx, g_sx = f_sx(w_sx, b_sx)
        nlp = {"x": w_sx, "p": b_sx, "f": J_sx, "g": g_sx}

    monitor, cb = _progress.ipopt_monitor("dynamic optimization", n_z, int(g.numel()), 1)
    if cb is not None:
        cb.bounds = (0.0, 0.0)

    def make(name, **extra):
        return ca.nlpsol(name, "ipopt", nlp, {"print_time": False, **monitor, "ipopt": {**ipopt, **extra}})

    solver = make("dynamic_distribution")
    first = make("dynamic_distribution_first", max_iter=min(strategy.max_iter, FIRST_ATTEMPT_ITERATIONS)) \
        if not reserves else solver
    warm_solver = make("dynamic_distribution_warm", **WARM_START) if kinks else None

    s_lo, s_hi = _state_bounds(model, p)
    a_min = np.array([float(getattr(m.activation, "minimum_activation", 0.0)) for m in model.muscles])
    lbz = np.concatenate([np.tile(s_lo, n_t), np.tile(a_min, n_t), -1.0 * np.ones(n_v * n_t), -np.inf * np.ones(n_r * n_t)])
    ubz = np.concatenate([np.tile(s_hi, n_t), np.ones(n_m * n_t), 1.0 * np.ones(n_v * n_t), np.inf * np.ones(n_r * n_t)])
    z0 = np.concatenate([S0.ravel(order="F"), E0.ravel(order="F"), V0.ravel(order="F"), np.zeros(n_r * n_t)])
    z0 = np.clip(z0, lbz, ubz)
    if homotopy:                                  # the helper reserves are held at 0 ...
        lbz[sizes[3]:], ubz[sizes[3]:] = 0.0, 0.0

    stages = STAGES if kinks else (0.0,)
    report(f"dynamic optimization: {n_z} variables, {g.numel()} constraints on {n_t} nodes; "
           + (f"{len(stages)} stages through blended muscle kinks" if kinks else "one solve") + "; solving with IPOPT")

    def run(slv, x0, b_val, warm=None, what=""):
        start = {} if warm is None else {"lam_x0": warm[0], "lam_g0": warm[1]}
        if cb is not None:
            cb.restart()
        t_solve = _time.perf_counter()
        out = slv(x0=x0 / z_scale, p=b_val, lbx=lbz / z_scale, ubx=ubz / z_scale, lbg=0, ubg=0, **start)
        st = slv.stats()
        gv = np.array(out["g"]).ravel()
        k = stages.index(b_val) + 1
        report(f"dynamic optimization stage {k} of {len(stages)}" + (f" ({what})" if what else "")
               + f": objective {float(out['f']):.6g}, constraint violation {float(np.max(np.abs(gv), initial=0.0)):.3g}, "
               f"{st.get('iter_count', -1)} iterations ({st.get('return_status', '?')}), "
               f"{_time.perf_counter() - t_solve:.1f} s")
        return out, st

    def label(b_val, what=""):
        return ", ".join(x for x in (f"kinks blended at b = {b_val:g}" if kinks else "", what) if x)

    sol, stats = run(first, z0, stages[0], what=label(stages[0], "from the static-optimization guess"
                                                     + (", helper reserves at 0" if homotopy else "")))
    iterations, solves = int(stats.get("iter_count", -1)), 1
    if homotopy and not stats.get("success", False):
        # ... unless that fails: then first with them, and again without them from there
        lbz[sizes[3]:], ubz[sizes[3]:] = -np.inf, np.inf
        sol, st = run(solver, z0, stages[0], what=label(stages[0], f"again, with {HOMOTOPY_RESERVE:g} N m helper reserves"))
        iterations += int(st.get("iter_count", -1))
        lbz[sizes[3]:], ubz[sizes[3]:] = 0.0, 0.0
        z1 = np.array(sol["x"]).ravel() * z_scale
        z1[sizes[3]:] = 0.0
        sol, stats = run(solver, z1, stages[0], what=label(stages[0], "without the helper reserves, from there"))
        iterations, solves = iterations + int(stats.get("iter_count", -1)), 3
    stage_notes = [f"b = {stages[0]:g}: {stats.get('return_status', '?')}"]
    for b_val in stages[1:]:                      # the continuation, each stage warm from the last
        sol, stats = run(warm_solver, np.array(sol["x"]).ravel() * z_scale, b_val,
                         (np.array(sol["lam_x"]).ravel(), np.array(sol["lam_g"]).ravel()), label(b_val))
        iterations += int(stats.get("iter_count", -1))
        stage_notes.append(f"b = {b_val:g}: {stats.get('return_status', '?')} ({stats.get('iter_count', -1)} iterations)")
    sol = dict(sol, x=np.array(sol["x"]).ravel() * z_scale)
    zs = np.asarray(sol["x"]).ravel()
    S_opt, E_opt, V_opt, R_opt = (zs[sizes[i]:sizes[i + 1]].reshape((n, n_t), order="F")
                                  for i, n in enumerate((n_s, n_m, n_v, n_r)))
    E_opt = np.clip(E_opt, a_min[:, None], 1.0)      # IPOPT may step 1e-8 past a bound (bound_relax_factor)
    g_val = np.array(sol["g"]).ravel()
    violation = float(np.max(np.abs(g_val))) if g_val.size else 0.0
    solve_wall = _time.perf_counter() - wall0

    forces = np.array(node.map(n_t)(S_opt, E_opt, V_opt, L, W, p, stages[-1])[2]).reshape(n_m, n_t)
    cols = {}
    paths = model.skeleton.coordinate_paths()
    ext = np.asarray(parts["external_moment"]).T.copy()              # (n_q, n_t) for the replay
    for j, cp in enumerate(paths):
        cols[f"{cp}|muscle_moment"] = np.einsum("mt,mt->t", R[j], forces)
        c = model.coordinate_names[j]
        if c in reserves:
            k = list(reserves).index(c)
            cols[f"{cp}|reserve_moment"] = R_opt[k] * reserves[c]
            ext[j] += R_opt[k] * reserves[c]
    state_names = model.states.names[2 * nq:]
    for i, m in enumerate(model.muscle_names):
        cols[f"/forceset/{m}"] = E_opt[i]
        for si, sn in enumerate(state_names):
            if sn.startswith(f"/forceset/{m}/"):
                cols[sn] = S_opt[si]
        if f"/forceset/{m}/activation" not in cols:               # no activation dynamics
            cols[f"/forceset/{m}/activation"] = E_opt[i]
        cols[f"/forceset/{m}|tendon_force"] = forces[i]
    reserve_use = {c: float(np.max(np.abs(cols[f"{paths[model.coordinate_names.index(c)]}|reserve_moment"])))
                   for c in reserves}

    success = bool(stats.get("success", False))
    msg = [f"direct collocation (trapezoidal, implicit muscle dynamics) on {n_t} nodes, minimising the integral "
           f"of sum e^2" + (" + sum r^2 (reserves)" if reserves else ""),
           f"IPOPT: {stats.get('return_status', '?')} after {iterations} iterations"
           + (f" (3 solves: failed from the guess; with {HOMOTOPY_RESERVE:g} N m helper reserves; without them from "
              f"there)" if solves == 3 else ""),
           f"max constraint violation {violation:.3g}"]
    if kinks:
        msg.insert(2, "continuation through blended muscle kinks (" + "; ".join(stage_notes) + "), replayed on the "
                      "exact model")
    extra = {"reserve_use": reserve_use, "failed_times": ()}
    stats_out = {"iterations": iterations, "objective": float(sol["f"]),
                 "max_constraint_violation": violation, "static_guess_success": bool(static_report.success),
                 **{f"max_reserve_moment_{c}": v for c, v in reserve_use.items()}}
    if reserves:
        used = {c: v for c, v in reserve_use.items() if v > 1e-3}
        msg.append("reserves used: " + (", ".join(f"{c} up to {v:.3g} N m" for c, v in used.items()) if used
                                        else "none above 1e-3 N m"))
    if strategy.replay:
        try:
            err = replay_error(model, motion, p, E_opt, S_opt, ext, held=act)
        except (SolverError, ModelError) as e:
            err = math.inf
            msg.append(f"forward replay of the excitations failed: {e}")
        else:
            msg.append(f"forward replay of the excitations (held over each interval; no feedback) stays within "
                       f"{err:.3g} deg of the motion")
        stats_out["replay_max_error_deg"] = err
        extra["replay_max_error_deg"] = err
    report = SolverReport(success=success, message="; ".join(msg), method="dynamic-optimization (collocation, ipopt)",
                          wall_time=solve_wall, stats=stats_out)
    return cols, report, extra


def replay_error(model, motion, p, E, S, ext, held=()):
    """Largest |q_forward - q_motion| (deg) of a forward simulation from the motion's first state
    and the muscle states S[:, 0], with excitations E (n_m, n_t) held over each interval for the
    muscles in ``held`` (indices) and linear between nodes for the others, and external moments
    ext (n_q, n_t) linear between nodes."""
    from ..inputs import PiecewiseConstant, PiecewiseLinear

    t = motion.time - motion.time[0]                  # simulate starts at t = 0
    nq = model.system.n_q
    names = model.states.names
    initial = {names[j]: motion.q[0, j] for j in range(nq)}
    initial.update({names[nq + j]: motion.qd[0, j] for j in range(nq)})
    initial.update({n: S[i, 0] for i, n in enumerate(names[2 * nq:])})
    exc = {m: (PiecewiseConstant(tuple(t), tuple(np.clip(E[i, :-1], 0.0, 1.0))) if i in held
               else PiecewiseLinear(tuple(t), tuple(np.clip(E[i], 0.0, 1.0))))
           for i, m in enumerate(model.muscle_names)}
    external = {c: PiecewiseLinear(tuple(t), tuple(ext[j])) for j, c in enumerate(model.coordinate_names)
                if np.any(ext[j] != 0.0)}
    r = simulate(model, exc, t_end=float(t[-1]), initial=initial, output_dt=float(np.min(np.diff(t))) / 4,
                 external=external or None, parameters=_named(model, p), rtol=1e-9, atol=1e-10)
    err = 0.0
    for j in range(nq):
        q_sim = np.interp(t, r.time, r[names[j]])
        err = max(err, float(np.max(np.abs(q_sim - motion.q[:, j]))))
    return math.degrees(err)


def _named(model, p):
    return {name: float(v) for name, v in zip(model.parameters.names, p)}

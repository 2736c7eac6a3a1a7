"""Direct collocation of the tracking problem on CasADi + IPOPT (exact sparse derivatives).

Full state x = (q, q', muscle states), implicit in both the skeleton and the muscles (De Groote
et al. 2016, Ann Biomed Eng 44:2922): at every collocation point the accelerations q'' and the
normalised fiber velocities v~ of the elastic-tendon muscles are decision variables, and

    ID(q, q', q'') - sum_i r_i(q) F_i = 0          (inverse dynamics, ``System.inverse_dynamics``)
    F_T~ - (a f_L f_V(v~) + f_PE) cos(alpha) = 0  (force balance, ``formulation.implicit``)

are path equalities; the state derivatives x' = (q', q'', a'(a, e), s'(v~)) enter the defects. No
inverse force-velocity curve is evaluated, so the NLP stays smooth.

Schemes on N mesh intervals of width h (t_k = t0 + k h):

* ``hermite-simpson`` (separated form, Moco's default): 2N + 1 points (mesh points and midpoints,
  every variable at each), defects per interval x_m - (x_k + x_k+1)/2 - h/8 (f_k - f_k+1) = 0 and
  x_k+1 - x_k - h/6 (f_k + 4 f_m + f_k+1) = 0; integrals by Simpson's rule. The midpoint excitations
  are the mean of their interval's ends (as Moco): excitations are then linear over each interval,
  which the forward replay reproduces exactly. Left free, they exploit the within-interval freedom
  the scheme does not resolve (measured on the reference problem: replay error 16 deg instead of 0.12);
* ``trapezoidal``: N + 1 points, x_k+1 - x_k - h/2 (f_k + f_k+1) = 0; the excitation e_k of a muscle
  with activation dynamics is held over interval k (both ends' activation rates use it; e_N = e_N-1),
  which keeps node-to-node ringing out; integrals of held excitations h e_k^2, the rest trapezoidal.

Decision vector (column-major blocks over the n_t points)::

    z = [ vec X (n_x, n_t) | vec E (n_m, n_t) | vec V (n_v, n_t) | vec A (n_q, n_t) ]

X states in ``model.states`` order, E excitations, V normalised fiber velocities (elastic-tendon
muscles, in muscle order), A accelerations q''. Constraints g, in order: defects (n_x per interval,
twice for Hermite-Simpson), path equalities at every point (n_v force balances, then one inverse
dynamics row per free coordinate), initial activation = excitation, initial static equilibrium
(tendon velocity 0: ``equilibrium_residual``), trapezoidal holds or Hermite-Simpson midpoint
excitation means, then tendon force caps
F_i(t) <= cap_i at every point (inequalities). Bounds hold the initial and final conditions.
IPOPT works on w = z / z_scale with defects and inverse-dynamics rows divided by their scales
(:func:`scales`); results and reports are in SI units, the constraint violation in the NLP's units.

Objective: the problem's tracking and effort integrals (Simpson's rule for Hermite-Simpson) and its
excitation-rate term, sum over intervals of w_r (e_k+1 - e_k)^2 / h.

Models with kinks (Thelen/Winters activation's u > a switch, Thelen 2003's force-velocity slope jump)
are solved by continuation through blended kinks (:func:`solve_collocation`, SMOOTHING_STAGES).
"""
from __future__ import annotations

import time as _time
from pathlib import Path

import casadi as ca
import numpy as np

from .. import progress as _progress
from ..continuation import SMOOTHING_STAGES, WARM_START, has_kinks, smoothed
from ..errors import InputError, SolverError
from ..initial import initial_state
from .result import finish

#: Hermite-Simpson: constrain the midpoint excitations to the mean of their interval's ends
INTERPOLATE_MIDPOINT_CONTROLS = True
#: expand the MX graph to SX before IPOPT: faster iterations, but a 1 s longer set-up on the reference problem
EXPAND = False


def projection(m, s, l_MT):
    """The fiber's projection on the tendon line (m) from an elastic-tendon muscle's state s (a
    normalised tendon force, or a fiber length m) at musculotendon length l_MT (m)."""
    from ..muscle import pennation
    from ..muscle.musculotendon import TendonForce
    if isinstance(m.formulation, TendonForce):
        return l_MT - m.curves.tendon_force_length_inverse(s) * m.tendon_slack_length
    return pennation.projected_fiber_length(s, pennation.fiber_width(m.optimal_fiber_length, m.pennation_angle_at_optimal))


def node_function(model, kinks=False):
    """``(x, e_rate, e, v, qdd, p, b) -> (xdot, res, F, eq)`` at one collocation point.

    x (n_x,), e_rate (n_m,) the excitations the activation rates use, e (n_m,) those that are the
    activation of muscles without activation dynamics, v (n_v,) normalised fiber velocities, qdd
    (n_q,) rad/s^2; xdot (n_x,); res (n_v + n_free,) force balances and inverse dynamics rows (N m);
    F (n_m,) tendon forces N; eq (n_v,) static-equilibrium residuals (tendon velocity 0). ``kinks``:
    the muscles' kinks blended at sharpness b (:func:`smoothed`; b unused otherwise)."""
    from ..muscle.musculotendon import equilibrium_residual

    sys_, sk = model.system, model.skeleton
    nq, n_x, n_m = sys_.n_q, sys_.n_x, len(model.muscles)
    x = ca.SX.sym("x", n_x)
    e_rate, e = ca.SX.sym("e_rate", n_m), ca.SX.sym("e", n_m)
    n_v = sum(1 for m in model.muscles if m.formulation.states)
    v, qdd, p = ca.SX.sym("v", n_v), ca.SX.sym("qdd", nq), ca.SX.sym("p", sys_.n_p)
    b = ca.SX.sym("b")
    q, qd = x[:nq], x[nq:2 * nq]
    xdot = [qd, qdd]
    res, eq, forces = [], [], []
    tau = ca.SX.zeros(nq)
    i_x, i_v = 2 * nq, 0
    for k, m in enumerate(sys_._symbolic_muscles(p)):
        m = smoothed(m, b) if kinks else m
        f = sys_.muscle_functions[m.name]
        l_MT, v_MT, r = f.length(q, p), f.speed(q, qd, p), f.moment_arms(q, p)
        if m.activation.states:
            a_state = x[i_x]
            a = m.activation.effective(a_state)
            xdot.append(m.activation.rate(a_state, e_rate[k]))
            i_x += 1
        else:
            a = e[k]
        if m.formulation.states:
            s = x[i_x]
            (ds,), imbalance, F_T_tilde = m.formulation.implicit(m, a, l_MT, v_MT, (s,), v[i_v])
            xdot.append(ds)
            res.append(imbalance)
            F = F_T_tilde * m.max_isometric_force
            eq.append(equilibrium_residual(m, a, l_MT, v_MT, projection(m, s, l_MT)))
            i_x += 1
            i_v += 1
        else:
            F = m.formulation.compute(m, a, l_MT, v_MT).tendon_force
        forces.append(F)
        tau = tau + r * F
    moment = sys_.inverse_dynamics(q, qd, qdd, ca.SX.zeros(nq), p)[0]
    free = [j for j, c in enumerate(sk.coordinates) if not c.locked]
    res += [moment[j] - tau[j] for j in free]
    cat = lambda items: ca.vertcat(*items) if items else ca.SX(0, 1)      # noqa: E731
    return ca.Function("tracking_node", [x, e_rate, e, v, qdd, p, b], [cat(xdot), cat(res), cat(forces), cat(eq)],
                       ["x", "e_rate", "e", "v", "qdd", "p", "b"], ["xdot", "res", "F", "eq"])


def scales(resolved):
    """(x_scale (n_x,), moment_scale (n_free,)): the NLP's units. States are divided by their typical
    magnitude (1 for angles, speeds, activations and normalised forces, l_M_opt for fiber lengths), their
    defects likewise; each inverse-dynamics row by the coordinate's muscle moment scale sum_i F_M0,i |r_i|
    at the initial pose (N m). In SI units a fiber-length state (~0.1 m) moves a joint moment by
    ~10^4 N m per m and IPOPT stalls (measured on the Thelen and Millard elbows)."""
    model, p = resolved.model, resolved.p
    nq = model.system.n_q
    q0 = np.array([c.default_value for c in model.skeleton.coordinates])
    q0[resolved.tracked] = resolved.q_hat(np.array([resolved.span[0]]))[0]
    q0 = np.where(np.isfinite(resolved.x0_fixed[:nq]), resolved.x0_fixed[:nq], q0)
    moment = np.zeros(nq)
    for m in model.muscles:
        r = np.array(model.system.muscle_functions[m.name].moment_arms(q0, p)).ravel()
        moment += float(p[model.parameters.index(f"/forceset/{m.name}/max_isometric_force")]) * np.abs(r)
    free = [j for j, c in enumerate(model.skeleton.coordinates) if not c.locked]
    return model.system.state_scales(p), np.maximum(moment[free], 1.0)


def _fiber_velocities(resolved, times, X, E):
    """The explicit model's normalised fiber velocities (n_v, n_t), within [-1, 1], at states X and
    excitations E on the points ``times``: the guess of the implicit model's velocity controls."""
    sys_ = resolved.model.system
    n_t = times.size
    U = np.vstack([E, np.zeros((sys_.n_q, n_t))])
    Y = np.array(sys_.outputs.map(n_t)(times[None, :], X, U, resolved.p))
    V = np.array([Y[sys_.output_names.index(f"/forceset/{m.name}|normalized_fiber_velocity")]
                  for m in resolved.model.muscles if m.formulation.states]).reshape(-1, n_t)
    return np.clip(V, -1.0, 1.0)


def _guess(resolved, times, E0=0.1):
    """(X, E, V, A) on the points: the target's coordinates and their finite-difference speeds and
    accelerations, excitation = activation = E0, muscles in static equilibrium, v~ of the explicit model."""

    model = resolved.model
    sys_ = model.system
    nq, n_t, n_m = sys_.n_q, times.size, len(model.muscles)
    Q = np.array([c.default_value for c in model.skeleton.coordinates])[:, None].repeat(n_t, axis=1)
    q_hat = resolved.q_hat(times)
    for i, j in enumerate(resolved.tracked):
        Q[j] = q_hat[:, i]
    Q = np.clip(Q, resolved.lo[:nq, None], resolved.hi[:nq, None])
    QD = np.gradient(Q, times, axis=1)
    A = np.gradient(QD, times, axis=1)
    E = np.full((n_m, n_t), min(max(E0, resolved.problem.excitation_bounds[0]), resolved.problem.excitation_bounds[1]))
    X = np.zeros((sys_.n_x, n_t))
    names = model.states.names
    for k in range(n_t):
        init = {names[j]: Q[j, k] for j in range(nq)}
        init.update({names[nq + j]: QD[j, k] for j in range(nq)})
        X[:, k] = initial_state(model, init, excitation0=E[:, k], parameters=resolved.p)
    return X, E, _fiber_velocities(resolved, times, X, E), A


def guess_from_table(resolved, path, times):
    """(X, E, V, A) on the points from a myodyn result table ``path`` (.csv or .sto with every state
    column and the excitations ``/forceset/M``, e.g. a dynamic inverse's solution): each column linear
    in time between its rows (held beyond them), V the explicit model's fiber velocities there, A the
    finite-difference accelerations of the speeds. The closed-loop check of an open-loop unstable
    inverse solution: tracking its motion from its excitations."""
    from ..io.excitations import _read_table

    model = resolved.model
    sys_ = model.system
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: guess table not found")
    names, data = _read_table(path)
    if not names or names[0].lower() != "time" or data.shape[0] < 2:
        raise InputError(f"{path}: a guess table needs a first column 'time' and at least 2 rows (a myodyn result)")
    col = {n: j for j, n in enumerate(names)}
    wanted = list(model.states.names) + [f"/forceset/{m}" for m in model.muscle_names]
    missing = [n for n in wanted if n not in col]
    if missing:
        raise InputError(f"{path}: a guess table needs every state and excitation column of model {model.name}; "
                         f"missing {', '.join(missing[:4])}{' ...' if len(missing) > 4 else ''}")
    t = data[:, 0]
    at = lambda n: np.interp(times, t, data[:, col[n]])       # noqa: E731
    X = np.array([at(n) for n in model.states.names])
    lo_e, hi_e = resolved.problem.excitation_bounds
    E = np.clip(np.array([at(f"/forceset/{m}") for m in model.muscle_names]).reshape(-1, times.size), lo_e, hi_e)
    nq = sys_.n_q
    A = np.gradient(X[nq:2 * nq], times, axis=1)
    return X, E, _fiber_velocities(resolved, times, X, E), A


def solve_collocation(resolved, progress=None, replay=True, guess=None, ipopt_options=None):
    """Solve by direct collocation; returns a :class:`TrackingResult` (see the module docstring).

    On a model with kinks (Thelen/Winters activation, Thelen 2003 force-velocity) a continuation
    (with a ``guess``, only its last stage): one NLP with the kinks' sharpness b a parameter, solved
    for each b of SMOOTHING_STAGES from the last stage's solution; the solution is the last stage's
    (the switch blended where |u - a| < 1e-5), and its forward replay runs on the exact model. IPOPT
    stalls on the exact model, from a cold start and from the last stage's solution alike (measured:
    1000 iterations without convergence on the Thelen and Millard elbows). Its many iterations make
    the expanded (SX) NLP pay for its longer set-up there. The report counts every stage's iterations
    and the whole wall time.

    ``progress`` (:mod:`myodyn.progress`): a line per stage ("stage k of N") with its objective,
    constraint violation (NLP units), iterations and time, and one every ``progress.EVERY`` iterations (at most one per 5 s)."""
    with _progress.using(progress) as report:
        wall0 = _time.perf_counter()
        if replay:
            _load_compiled(resolved.model)
        kinks = has_kinks(resolved.model)
        nlp = _NLP(resolved, kinks, ipopt_options)
        table = isinstance(guess, (str, Path))            # a result table: every stage, from it
        if table:
            guess = guess_from_table(resolved, guess, nlp.times)
        if not kinks:
            sol = nlp.solve(guess)
            report(_stage_line(1, 1, sol))
            return nlp.result(sol, replay, wall0)
        stages_b = SMOOTHING_STAGES if guess is None or table else SMOOTHING_STAGES[-1:]
        iterations, stages, warm = 0, [], None
        for k, b in enumerate(stages_b):
            sol = nlp.solve(guess, b, warm)
            report(_stage_line(k + 1, len(stages_b), sol, f"kinks blended at b = {b:g}"))
            iterations += sol["iterations"]
            stages.append(f"b = {b:g}: {sol['status']} ({sol['iterations']} iterations)")
            guess, warm = sol["decision"], sol["multipliers"]
        r = nlp.result(sol, replay, wall0, iterations, "continuation through blended kinks: " + "; ".join(stages[:-1]))
        r.stats["continuation"] = stages
        return r


def _load_compiled(model):
    """The model's compiled Rosenbrock library, which the replay builds (or loads from the disk cache)
    anyway, built first: its compiled equilibrium then gives each of the guess's 2N + 1 initial
    states in one C call (the scalar root finder otherwise: 0.08 s of the reference problem's 0.28 s)."""
    from ..compiled import compiled_rosenbrock
    from ..simulate import Rosenbrock, default_integrator
    if isinstance(default_integrator(), Rosenbrock):
        try:
            compiled_rosenbrock(model.system)
        except SolverError:
            pass                      # the replay says why (and falls back to CVODES)


def _stage_line(k, n, sol, what=""):
    """``collocation stage k of n (what): objective, constraint violation, iterations (status), time``."""
    return (f"collocation stage {k} of {n}{f' ({what})' if what else ''}: objective {sol['objective']:.6g}, "
            f"constraint violation {sol['violation']:.3g}, {sol['iterations']} iterations ({sol['status']}), "
            f"{sol['solve_time']:.2f} s")


class _NLP:
    """The collocation NLP of one problem, built once (``b``, the kinks' sharpness, a parameter) and
    solved by :meth:`solve` for any b and start."""

    def __init__(self, resolved, kinks, ipopt_options):
        t_build = _time.perf_counter()
        self.resolved, self.kinks = resolved, kinks
        pr, model = resolved.problem, resolved.model
        sys_ = model.system
        nq, n_x, n_m = sys_.n_q, sys_.n_x, len(model.muscles)
        n_v = sum(1 for m in model.muscles if m.formulation.states)
        N = pr.mesh
        t0, t1 = resolved.span
        h = (t1 - t0) / N
        hs = pr.scheme == "hermite-simpson"
        n_t = 2 * N + 1 if hs else N + 1
        times = np.linspace(t0, t1, n_t)
        p = ca.DM(resolved.p)

        # decision variables in the NLP's units (see ``scales``): z = z_scale * w, IPOPT works on w
        x_scale, m_scale = scales(resolved)
        n_z = (n_x + n_m + n_v + nq) * n_t
        z_scale = np.concatenate([np.tile(x_scale, n_t), np.ones((n_m + n_v + nq) * n_t)])
        w_sym = ca.MX.sym("w", n_z)
        b_sym = ca.MX.sym("b")
        z = ca.DM(z_scale) * w_sym
        sizes = np.cumsum([0, n_x * n_t, n_m * n_t, n_v * n_t, nq * n_t])
        X, E, V, A = (ca.reshape(z[int(sizes[k]):int(sizes[k + 1])], n, n_t) for k, n in enumerate((n_x, n_m, n_v, nq)))
        node = node_function(model, kinks)
        act = resolved.activation_rows()
        act_m = [k for k, _ in act]
        if hs:
            F_all, R_all, T_all, EQ = node.map(n_t)(X, E, E, V, A, p, b_sym)
            i, mid, j = slice(0, n_t - 2, 2), slice(1, n_t - 1, 2), slice(2, n_t, 2)
            defects = [ca.vec((X[:, mid] - (X[:, i] + X[:, j]) / 2 - h / 8 * (F_all[:, i] - F_all[:, j])) / x_scale),
                       ca.vec((X[:, j] - X[:, i] - h / 6 * (F_all[:, i] + 4 * F_all[:, mid] + F_all[:, j])) / x_scale)]
            w = np.zeros(n_t)
            w[0:-2:2] += h / 6
            w[1:-1:2] += 4 * h / 6
            w[2::2] += h / 6
            w_effort = np.tile(w, (n_m, 1))
            holds = []
        else:
            # held excitations: the activation rates at both ends of interval k use e_k
            e_held = ca.horzcat(E[:, :-1], E[:, -2])
            F0, R_all, T_all, EQ = node.map(n_t)(X, e_held, E, V, A, p, b_sym)
            F1 = node.map(N)(X[:, 1:], E[:, :-1], E[:, 1:], V[:, 1:], A[:, 1:], p, b_sym)[0]
            defects = [ca.vec((X[:, 1:] - X[:, :-1] - h / 2 * (F0[:, :-1] + F1)) / x_scale)]
            w = np.full(n_t, h)
            w[[0, -1]] = h / 2
            w_effort = np.tile(w, (n_m, 1))
            for k in act_m:
                w_effort[k] = h
                w_effort[k, -1] = 0.0
            holds = [E[act_m, -1] - E[act_m, -2]] if act_m else []
        q_hat = resolved.q_hat(times)                                         # (n_t, n_c)
        track = 0
        for c, jq in enumerate(resolved.tracked):
            track = track + resolved.weights[c] * ca.dot(ca.DM(w), ((X[jq, :] - ca.DM(q_hat[:, c]).T) ** 2).T)
        if pr.effort_of == "excitation":
            effort_var = E
        else:                        # activation: the state where there is one, else the excitation
            a_row = dict(act)
            effort_var = ca.vertcat(*[X[a_row[k], :] if k in a_row else E[k, :] for k in range(n_m)])
        effort = pr.effort_weight * ca.sum2(ca.sum1(ca.DM(w_effort) * effort_var ** 2))
        # excitation rate: linear between mesh points (Hermite-Simpson), or the held steps (trapezoidal), over h
        E_mesh = E[:, 0::2] if hs else E[:, :-1] if act_m else E
        rate = resolved.rate_weight * ca.sum2(ca.sum1((E_mesh[:, 1:] - E_mesh[:, :-1]) ** 2)) / h
        J = track + effort + rate

        g, lbg, ubg = [], [], []

        def add(expr, lo=0.0, hi=0.0):
            g.append(expr)
            lbg.append(np.full(expr.numel(), lo))
            ubg.append(np.full(expr.numel(), hi))

        for d in defects:
            add(d)
        add(ca.vec(R_all / np.concatenate([np.ones(n_v), m_scale])))
        if pr.initial_activation == "excitation" and act:
            add(ca.vertcat(*[X[s, 0] - E[k, 0] for k, s in act]))
        if pr.initial_equilibrium and n_v:
            add(EQ[:, 0])
        for hd in holds:
            add(hd)
        if hs and INTERPOLATE_MIDPOINT_CONTROLS:          # e_m = (e_k + e_k+1)/2 (Moco's default)
            add(ca.vec(E[:, 1:-1:2] - (E[:, 0:-2:2] + E[:, 2::2]) / 2))
        for k, cap in resolved.caps.items():
            add(ca.vec(T_all[k, :]) / cap, -np.inf, 1.0)
        gg = ca.vertcat(*g)

        # bounds: states over all points, initial and final conditions at the ends
        xlo = np.tile(resolved.lo[:, None], (1, n_t))
        xhi = np.tile(resolved.hi[:, None], (1, n_t))
        fixed = np.isfinite(resolved.x0_fixed)
        xlo[fixed, 0] = xhi[fixed, 0] = resolved.x0_fixed[fixed]
        for s_, v in resolved.final.items():
            xlo[s_, -1] = xhi[s_, -1] = v
        e_lo, e_hi = pr.excitation_bounds
        self.lbz = np.concatenate([xlo.ravel(order="F"), np.full(n_m * n_t, e_lo), np.full(n_v * n_t, -1.0),
                                   np.full(nq * n_t, -np.inf)])
        self.ubz = np.concatenate([xhi.ravel(order="F"), np.full(n_m * n_t, e_hi), np.full(n_v * n_t, 1.0),
                                   np.full(nq * n_t, np.inf)])
        ipopt = {"tol": pr.tol, "constr_viol_tol": pr.tol, "max_iter": pr.max_iter, "mu_strategy": "adaptive",
                 "print_level": _progress.ipopt_print_level(), "sb": "yes"}
        self.lbg, self.ubg = np.concatenate(lbg), np.concatenate(ubg)
        monitor, self.monitor = _progress.ipopt_monitor("collocation", n_z, int(gg.numel()), 1)
        if self.monitor is not None:
            self.monitor.bounds = (self.lbg, self.ubg)
        if kinks:          # expanded once to SX; a cold solver for the first stage, a warm one for the rest
            f = ca.Function("collocation_nlp", [w_sym, b_sym], [J, gg]).expand()
            w_sx, b_sx = ca.SX.sym("w", n_z), ca.SX.sym("b")
            J_sx, g_sx = f(w_sx, b_sx)
            nlp = {"x": w_sx, "p": b_sx, "f": J_sx, "g": g_sx}
            self.solver = ca.nlpsol("tracking_collocation", "ipopt", nlp, {
                "print_time": False, **monitor, "ipopt": {**ipopt, **(ipopt_options or {})}})
            self.warm_solver = ca.nlpsol("tracking_collocation_warm", "ipopt", nlp, {
                "print_time": False, **monitor, "ipopt": {**ipopt, **WARM_START, **(ipopt_options or {})}})
        else:
            self.solver = ca.nlpsol("tracking_collocation", "ipopt", {"x": w_sym, "p": b_sym, "f": J, "g": gg}, {
                "expand": EXPAND, "print_time": False, **monitor, "ipopt": {**ipopt, **(ipopt_options or {})}})
        self.terms = ca.Function("terms", [w_sym, b_sym], [track, effort, rate])
        self.z_scale, self.sizes, self.times, self.hs, self.act_m = z_scale, sizes, times, hs, act_m
        self.dims = (n_x, n_m, n_v, nq, n_t, N)
        self.n_constraints = int(gg.numel())
        self.setup = _time.perf_counter() - t_build
        _progress.current()(f"direct collocation ({pr.scheme}, {N} intervals): {n_z} variables, {gg.numel()} "
                            f"constraints; set up in {self.setup:.2f} s; solving with IPOPT")

    def solve(self, guess=None, b=0.0, warm=None):
        """One IPOPT solve from ``guess`` (X, E, V, A) or the default guess, the kinks at sharpness b;
        ``warm``: a previous solve's multipliers (lam_x, lam_g)."""
        n_x, n_m, n_v, nq, n_t, _ = self.dims
        Xg, Eg, Vg, Ag = guess if guess is not None else _guess(self.resolved, self.times)
        z0 = np.clip(np.concatenate([Xg.ravel(order="F"), Eg.ravel(order="F"), Vg.ravel(order="F"),
                                     Ag.ravel(order="F")]), self.lbz, self.ubz)
        ts = _time.perf_counter()
        if self.monitor is not None:
            self.monitor.restart()
        solver, start = (self.solver, {}) if warm is None else (self.warm_solver, {"lam_x0": warm[0], "lam_g0": warm[1]})
        sol = solver(x0=z0 / self.z_scale, p=b, lbx=self.lbz / self.z_scale, ubx=self.ubz / self.z_scale,
                     lbg=self.lbg, ubg=self.ubg, **start)
        st = solver.stats()
        ws = np.array(sol["x"]).ravel()
        zs = ws * self.z_scale
        sz = self.sizes
        Xs, Es, Vs, As = (zs[sz[k]:sz[k + 1]].reshape((n, n_t), order="F") for k, n in enumerate((n_x, n_m, n_v, nq)))
        e_lo, e_hi = self.resolved.problem.excitation_bounds
        Es = np.clip(Es, e_lo, e_hi)                 # IPOPT may step 1e-8 past a bound (bound_relax_factor)
        gv = np.array(sol["g"]).ravel()
        viol = max(float(np.max(np.maximum(self.lbg - gv, gv - self.ubg), initial=0.0)),
                   float(np.max(np.maximum(self.lbz - zs, zs - self.ubz), initial=0.0)))
        tr, ef, rt = (float(v) for v in self.terms(ws, b))
        return {"decision": (Xs, Es, Vs, As), "status": st.get("return_status", "?"), "success": bool(st.get("success")),
                "iterations": int(st.get("iter_count", -1)), "objective": float(sol["f"]), "violation": viol,
                "terms": {"tracking": tr, "effort": ef, "rate": rt}, "b": b, "solve_time": _time.perf_counter() - ts,
                "multipliers": (np.array(sol["lam_x"]).ravel(), np.array(sol["lam_g"]).ravel())}

    def result(self, sol, replay, wall0, iterations=None, note=None):
        """The :class:`TrackingResult` of solution ``sol`` (``iterations`` of all stages, ``note`` on them)."""
        pr = self.resolved.problem
        n_x, n_m, n_v, nq, n_t, N = self.dims
        notes = [f"direct collocation ({pr.scheme}, {N} mesh intervals, implicit skeleton and muscles), IPOPT"]
        if note:
            notes.append(note)
        if sol["b"]:
            notes.append(f"muscle kinks blended at sharpness {sol['b']:g}" + ("; replayed on the exact model" if replay else ""))
        extra = {"scheme": pr.scheme, "mesh": N, "n_variables": int(self.z_scale.size),
                 "n_constraints": self.n_constraints, "setup_time_s": self.setup, "solve_time_s": sol["solve_time"],
                 "smoothing": sol["b"], "final_stage_iterations": sol["iterations"]}
        Xs, Es, Vs, As = sol["decision"]
        result = finish(self.resolved, f"collocation ({pr.scheme}, ipopt)", self.times, Xs, Es, sol["success"],
                        sol["status"], sol["iterations"] if iterations is None else iterations, sol["objective"],
                        sol["terms"], sol["violation"], _time.perf_counter() - wall0, notes,
                        hold=not self.hs and bool(self.act_m) and len(self.act_m) == n_m, do_replay=replay, extra=extra)
        result.decision = sol["decision"]          # the solution's decision blocks (a warm start: ``guess=``)
        return result

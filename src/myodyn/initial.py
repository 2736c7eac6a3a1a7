"""Initial states: coordinates at their defaults unless given, speeds 0, activation =
excitation(0), muscle states from static equilibrium (as OpenSim's ``equilibrateMuscles``),
for one parameter vector (:func:`initial_state`) or many (:func:`initial_states`); the
equilibrium of one muscle (:func:`equilibrium`) and its helpers over many columns.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

from . import validate
from .cache import system_cache
from .errors import InputError, ModelError, SolverError
from .muscle.musculotendon import MIN_PROJECTION, equilibrium_residual
from .native import compiled_functions
from .system import EQUILIBRIUM_GRID, NEWTON_STEPS


def initial_state(model, initial=None, excitation0=None, parameters=None):
    """x0 (n_x,): coordinates at their defaults unless given, speeds 0, activation = excitation(0),
    muscle states from static equilibrium (as OpenSim's ``equilibrateMuscles``) unless given.

    ``initial``: {name: value}, names a state path or a short form (``elbow_flexion``,
    ``elbow_flexion/speed``, ``flexor/activation``), values SI (rad, rad/s, m).
    """
    sys = model.system
    p = model.parameter_vector(parameters) if not isinstance(parameters, np.ndarray) else parameters
    x0 = np.zeros(sys.n_x)
    nq = sys.n_q
    for j, c in enumerate(model.skeleton.coordinates):
        x0[j] = c.default_value
    given = set()
    for i, v in given_states(model, initial).items():
        x0[i] = v
        given.add(i)
    for j, c in enumerate(model.skeleton.coordinates):
        if c.locked and x0[nq + j] != 0.0:
            raise InputError(f"{model.source}: {c.name} is locked; its initial speed must be 0, got {x0[nq + j]:g} rad/s")
        if c.clamped and j in given and not c.range[0] <= x0[j] <= c.range[1]:
            raise InputError(f"{model.source}: initial value of {c.name}, {math.degrees(x0[j]):.4g} deg, is outside its "
                             f"clamped range [{math.degrees(c.range[0]):.4g}, {math.degrees(c.range[1]):.4g}] deg")
    u0 = np.zeros(len(model.muscles)) if excitation0 is None else np.asarray(excitation0, dtype=float)
    i = 2 * nq
    for k, m in enumerate(model.muscles):
        if m.activation.states and i not in given:
            x0[i] = m.activation.initial(float(u0[k]))
        i += len(m.states)
    solved = _compiled_equilibria(sys, x0, u0, p)
    i = 2 * nq
    q, qd = x0[:nq], x0[nq:2 * nq]
    for k, m in enumerate(model.muscles):
        n_act = len(m.activation.states)
        j = i + n_act
        n_s = len(m.formulation.states)
        if n_s and j not in given:
            a = float(m.activation.effective(x0[i])) if n_act else float(u0[k])
            if solved is not None and solved[1][k]:
                x0[j:j + n_s] = solved[0][j:j + n_s]
            elif solved is not None and solved[2][k, 0]:     # a clean scan, Newton left its bracket: brentq there
                lo, hi, l_MT, v_MT = solved[2][k, 1:]
                x0[j:j + n_s] = bracketed_equilibrium(sys.muscle_functions[m.name], a, l_MT, v_MT, ca.DM(p), lo, hi)
            else:                 # no compiled library, or its scan was not clean: the scalar path (or its error)
                x0[j:j + n_s] = equilibrium(model, m, a, q, qd, p)
        i += len(m.states)
    return x0


def check_start(model, x0, u0):
    """An :class:`InputError` when an elastic-tendon muscle without fiber damping starts at activation 0:
    its explicit fiber velocity inverts the force-velocity curve at (F_T~/cos(alpha) - f_PE) / (a f_L),
    a division by zero (De Groote 2016's explicit form, Thelen 2003 eq. 6), so no integrator can take a
    first step (myodyn's Rosenbrock: "step size fell below 1e-14 s"; OpenSim 4.6 on the same DeGroote
    model: "Unable to advance time past 0"). ``x0`` (n_x,), ``u0`` (n_m,) excitations at t = 0."""
    i = 2 * len(model.skeleton.coordinates)
    for k, m in enumerate(model.muscles):
        n_act = len(m.activation.states)
        a = float(m.activation.effective(x0[i])) if n_act else float(u0[k])
        divides = m.formulation.kind == "tendon_force" or (m.formulation.kind == "fiber_length"
                                                          and not m.formulation.fiber_damping > 0)
        if divides and not a > 0:
            given = f"initial activation {x0[i]:g}" if n_act else f"excitation {u0[k]:g} at t = 0 (no activation dynamics)"
            hint = (f"give an excitation > 0 at t = 0 (e.g. 0.01) or initial={{'{m.name}/activation': 0.01}}" if n_act
                    else "give an excitation > 0 at t = 0 (e.g. 0.01)")
            raise InputError(f"{model.source}: muscle {m.name} starts at activation 0 ({given}): its "
                             f"{m.formulation.kind} dynamics divide by the activation, so the integration cannot "
                             f"start (OpenSim stops the same way); {hint}")
        i += len(m.states)


def given_states(model, initial, source="initial value of") -> dict:
    """{state index: value (SI)} of the given initial values ``initial`` ({name: value}), each checked
    by its quantity's rule (:mod:`myodyn.validate`: activations in [0, 1], fiber lengths > 0 m,
    normalised tendon forces >= 0, angles and speeds finite; an :class:`InputError` naming the
    state, the rule and the value). A coordinate value outside the coordinate's range warns
    (:class:`~myodyn.validate.MyodynWarning`; an error for a clamped coordinate, see :func:`initial_state`)."""
    out = {}
    nq = len(model.skeleton.coordinates)
    for key, value in (initial or {}).items():
        i = model.states.index(key, "state")
        where = f"{source} {key}"
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise InputError(f"{where}: expected a number (SI units), got {value!r}") from None
        path = model.states.names[i]
        v = validate.check(path.rsplit("/", 1)[-1], v, where, InputError)
        if i < nq:
            c = model.skeleton.coordinates[i]
            lo, hi = c.range
            if not c.clamped and not lo <= v <= hi:
                validate.warn(f"{model.source}: {where}: {math.degrees(v):.6g} deg is outside the range of {c.name}, "
                              f"[{math.degrees(lo):.6g}, {math.degrees(hi):.6g}] deg")
        out[i] = v
    return out


def _muscle_equilibrium_functions(m0, shared):
    """(residual, Newton step, state from projection) of muscle ``m0`` over its own parameters pm (its
    ``parameters`` then its activation's, as :class:`~myodyn.system.System` orders them): the
    expressions of ``System.muscle_functions`` with p's entries renamed, so the same numbers; muscles
    of the same kind (the same expressions) share one set through ``shared`` (their code once)."""
    keys = m0.parameters + tuple(getattr(m0.activation, "parameters", ()))
    pm = ca.SX.sym("pm", len(keys))
    m = m0.with_values(**{key: pm[j] for j, key in enumerate(keys)})
    xp, a, l_MT, v_MT = ca.SX.sym("x_proj"), ca.SX.sym("a"), ca.SX.sym("l_MT"), ca.SX.sym("v_MT")
    r = equilibrium_residual(m, a, l_MT, v_MT, xp)
    fns = (ca.Function("equilibrium_residual", [xp, a, l_MT, v_MT, pm], [r]),
           ca.Function("equilibrium_newton_step", [xp, a, l_MT, v_MT, pm], [xp - r / ca.jacobian(r, xp)]),
           ca.Function("state_from_projection", [xp, l_MT, pm],
                       [ca.vertcat(*m.formulation.state_from_projection(m, l_MT, xp))]))
    return shared.setdefault(tuple(f.serialize() for f in fns), fns)


def _compiled_equilibria(sys, x0, u0, p):
    """(x (n_x,), ok (n_m,) bool, scan (n_m, 5)) from :func:`equilibrium_function` in the system's
    compiled library when it is built (``myodyn.compiled.compiled_rosenbrock``; this never builds it),
    else in CasADi's virtual machine when the library is made but not built
    (``myodyn.compiled.rosenbrock_library``: a first call while it builds in the background; the same
    numbers, 3.4 ms for the Millard arm2dof), else None."""
    cache = system_cache(sys)
    native = cache.get("rosenbrock")
    fn = native.functions.get("equilibrium") if native is not None else None
    library = cache.get("rosenbrock_library")
    vm = library.once.get("equilibrium") if fn is None and library is not None else None
    if fn is None and vm is None:
        return None
    # the musculotendon lengths and speeds from the compiled outputs (the same expressions): the path code
    # stays in the model's units (for wrapped paths it is most of the code)
    rows = cache.get("equilibrium-paths")
    if rows is None:
        rows = cache["equilibrium-paths"] = np.array(
            [[sys.output_names.index(f"/forceset/{m.name}|{k}") for m in sys.model.muscles]
             for k in ("length", "lengthening_speed")], dtype=int)
    u = np.zeros(sys.n_u)
    u[:u0.size] = u0
    if fn is None:
        y = np.asarray(sys.outputs(0.0, x0, u, p)).ravel()
        x, ok, scan = (np.asarray(v) for v in vm(x0, u0, p, y[rows[0]], y[rows[1]]))
    else:
        y = native.functions["outputs"](0.0, x0, u, p)[0].ravel()
        x, ok, scan = fn(x0, u0, p, y[rows[0]], y[rows[1]])
    return x.ravel(), ok.ravel() > 0.5, scan.reshape(5, -1, order="F").T


def equilibrium_function(model):
    """``(x (n_x,), e (n_m,), p (n_p,), l_MT (n_m,), v_MT (n_m,)) -> (x_eq (n_x,), ok (n_m,), scan (5 n_m,))``:
    :func:`equilibrium` for every muscle with muscle states at once, as one CasADi function for compiled
    code: x with each such muscle's states replaced by their static equilibrium at the activations of
    x (excitation e for a muscle without an activation state) and the musculotendon lengths l_MT (m)
    and lengthening speeds v_MT (m/s) of x's pose (the system's outputs), and ok = 1 where the scan found a sign
    change with finite residuals and the Newton steps from its secant guess stayed in the bracket with
    |residual| < 1e-12; scan, per muscle: [1 if the scan found that bracket else 0, its ends (m), l_MT (m),
    v_MT (m/s)], so that where only Newton failed ``brentq`` runs in the bracket (as :func:`equilibrium`
    does) and where the scan failed the scalar :func:`equilibrium` decides (or raises its error).
    The same operations as :func:`equilibrium` (the grid as ``numpy.linspace``, the last sign change,
    the secant guess, the system's NEWTON_STEPS Newton steps), so the same numbers. None without such muscles."""
    sys = model.system
    nq, n_grid = sys.n_q, EQUILIBRIUM_GRID
    n_m = len(model.muscles)
    x, e, p = ca.MX.sym("x", sys.n_x), ca.MX.sym("e", n_m), ca.MX.sym("p", sys.n_p)
    lengths, speeds = ca.MX.sym("l_MT", n_m), ca.MX.sym("v_MT", n_m)
    parts, ok, scan, i, i_p = [x[:2 * nq]], [], [], 2 * nq, 0
    k_inner = ca.DM(np.arange(n_grid - 1, dtype=float))
    shared = {}
    for k, m in enumerate(model.muscles):
        n_act, n_s = len(m.activation.states), len(m.formulation.states)
        n_par = len(m.parameters) + len(getattr(m.activation, "parameters", ()))
        pm = p[i_p:i_p + n_par]                               # the muscle's parameters, as System lays them out
        i_p += n_par
        j = i + n_act
        parts.append(x[i:j])
        if not n_s:
            ok.append(ca.MX(1.0))
            scan.append(ca.MX.zeros(5, 1))
            i += len(m.states)
            continue
        residual, step, state = _muscle_equilibrium_functions(m, shared)
        a = m.activation.effective(x[i]) if n_act else e[k]
        l_MT, v_MT = lengths[k], speeds[k]
        lo = MIN_PROJECTION * p[model.parameters.index(f"/forceset/{m.name}/optimal_fiber_length")]
        hi = l_MT
        grid = ca.vertcat(k_inner * ((hi - lo) / (n_grid - 1)) + lo, hi)          # numpy.linspace(lo, hi, n_grid)
        r = residual.map(n_grid)(grid.T, a, l_MT, v_MT, pm).T                    # (n_grid, 1)
        change = ca.sign(r[:-1]) * ca.sign(r[1:]) <= 0
        last = ca.mmax(change * (k_inner + 1)) - 1                                # the last sign change, -1: none
        pick = k_inner == last
        g_lo, g_hi = ca.dot(pick, grid[:-1]), ca.dot(pick, grid[1:])
        r_lo, r_hi = ca.dot(pick, r[:-1]), ca.dot(pick, r[1:])
        x_new = g_lo + (g_hi - g_lo) * r_lo / (r_lo - r_hi)                       # the secant guess
        for _ in range(NEWTON_STEPS):                     # the steps of MuscleFunctions.newton, as calls
            x_new = step(x_new, a, l_MT, v_MT, pm)
        r_new = residual(x_new, a, l_MT, v_MT, pm)
        finite = ca.sum1(r - r == 0) == n_grid
        bracket = (hi > lo) * finite * (last >= 0) * (r_lo * r_hi < 0)
        ok.append(bracket * (g_lo <= x_new) * (x_new <= g_hi) * (ca.fabs(r_new) < 1e-12))
        scan.append(ca.vertcat(bracket, g_lo, g_hi, l_MT, v_MT))
        parts += [state(x_new, l_MT, pm), x[j + n_s:i + len(m.states)]]
        i += len(m.states)
    if all(not m.formulation.states for m in model.muscles):
        return None
    return ca.Function("equilibria", [x, e, p, lengths, speeds], [ca.vertcat(*parts), ca.vertcat(*ok), ca.vertcat(*scan)],
                       ["x", "e", "p", "l_MT", "v_MT"], ["x_eq", "ok", "scan"])


def equilibrium(model, m, a, q, qd, p):
    """Muscle states at static equilibrium: solve tendon force = fiber force along the tendon."""
    f = model.system.muscle_functions[m.name]
    # p as a CasADi DM once: numpy -> DM conversion was half the cost of each of the ~20 calls
    p_dm = ca.DM(p)
    l_MT = float(f.length(q, p_dm))
    v_MT = float(f.speed(q, qd, p_dm))
    l_opt = p[model.parameters.index(f"/forceset/{m.name}/optimal_fiber_length")]   # as overridden, if so
    lo, hi = MIN_PROJECTION * l_opt, l_MT
    pose = ", ".join(f"{c}={math.degrees(v):.1f} deg" for c, v in zip(model.coordinate_names, q))
    where = f"{model.source}: muscle {m.name} at {pose} (l_MT = {l_MT:.4f} m, activation {a:.3g})"
    if not hi > lo:
        raise ModelError(f"{where}: no muscle equilibrium, the musculotendon is shorter than the minimum fiber length")
    grid = np.linspace(lo, hi, EQUILIBRIUM_GRID)
    r = f.residual_grid(grid, a, l_MT, v_MT, p_dm).full().ravel()
    sign = np.nonzero(np.sign(r[:-1]) * np.sign(r[1:]) <= 0)[0]
    if not np.all(np.isfinite(r)) or sign.size == 0:
        raise ModelError(f"{where}: no muscle equilibrium exists (tendon force never balances fiber force; "
                         f"tendon_slack_length {p[model.parameters.index(f'/forceset/{m.name}/tendon_slack_length')]:.6g} m, "
                         f"optimal_fiber_length {l_opt:.6g} m). Choose another pose or muscle parameters.")
    k = int(sign[-1])  # the longest-tendon root: the fiber on its physiological branch
    lo, hi = grid[k], grid[k + 1]
    if r[k] * r[k + 1] >= 0:
        x_eq = grid[k + (r[k] != 0)]
    else:
        guess = lo + (hi - lo) * r[k] / (r[k] - r[k + 1])
        x_new, r_new = (float(v) for v in f.newton(guess, a, l_MT, v_MT, p_dm))
        if lo <= x_new <= hi and abs(r_new) < 1e-12:
            x_eq = x_new
        else:                  # Newton left the bracket: bisection-safe root finding
            return bracketed_equilibrium(f, a, l_MT, v_MT, p_dm, lo, hi)
    return np.array(f.state_from_projection(x_eq, l_MT, p_dm)).ravel()


def bracketed_equilibrium(f, a, l_MT, v_MT, p_dm, lo, hi):
    """Muscle states (:class:`~myodyn.system.MuscleFunctions` ``f``) at the root of the equilibrium
    residual in the bracket [lo, hi] (m, opposite signs at its ends) by ``brentq`` to 1e-14: where
    Newton's steps from the secant guess leave the bracket."""
    from scipy.optimize import brentq   # here: importing scipy.optimize takes 0.4-0.8 s, rarely needed
    x_eq = brentq(lambda x: float(f.residual(x, a, l_MT, v_MT, p_dm)), lo, hi, xtol=1e-14, rtol=1e-14)
    return np.array(f.state_from_projection(x_eq, l_MT, p_dm)).ravel()


def initial_states(model, initial=None, excitation0=None, parameters=None):
    """x0 for many parameter vectors at once: ``parameters`` (n_case, n_p) -> X0 (n_case, n_x).

    The same rule as :func:`initial_state` (coordinates and given states shared by all cases,
    muscle states from static equilibrium per case), with the equilibrium's sign-change scan and
    Newton refinement evaluated for all cases in one mapped CasADi call. A case whose scan or
    Newton step is not clean is solved by :func:`initial_state` itself (so its error, e.g. no
    equilibrium, is raised there); returns (X0, errors) with errors {case index: message}.
    """
    P = np.atleast_2d(np.asarray(parameters, dtype=float))
    n_case = P.shape[0]
    sys = model.system
    # shared part (coordinates, speeds, given states, activations): the first case's rule
    nq = sys.n_q
    base = np.zeros(sys.n_x)
    for j, c in enumerate(model.skeleton.coordinates):
        base[j] = c.default_value
    given = set()
    for i, v in given_states(model, initial).items():
        base[i] = v
        given.add(i)
    X0 = np.tile(base, (n_case, 1))
    u0 = np.zeros(len(model.muscles)) if excitation0 is None else np.asarray(excitation0, dtype=float)
    q, qd = base[:nq], base[nq:2 * nq]
    slow = set()
    i = 2 * nq
    for k, m in enumerate(model.muscles):
        n_act = len(m.activation.states)
        if n_act and i not in given:
            X0[:, i] = u0[k]
        a = float(m.activation.effective(X0[0, i])) if n_act else float(u0[k])
        j = i + n_act
        if m.formulation.states and j not in given:
            f = equilibrium_functions(sys, m.name)
            l_MT = f["length"](q, P.T)[0].ravel()
            v_MT = f["speed"](q, qd, P.T)[0].ravel()
            l_opt = P[:, model.parameters.index(f"/forceset/{m.name}/optimal_fiber_length")]
            lo, hi = MIN_PROJECTION * l_opt, l_MT
            ok = hi > lo
            grid = np.linspace(lo, np.where(ok, hi, lo + 1.0), EQUILIBRIUM_GRID)      # (grid, case)
            r = f["residual"](grid.T.reshape(1, -1), a, np.repeat(l_MT, EQUILIBRIUM_GRID),
                              np.repeat(v_MT, EQUILIBRIUM_GRID), np.repeat(P, EQUILIBRIUM_GRID, axis=0).T)[0]
            r = r.reshape(n_case, EQUILIBRIUM_GRID)
            change = np.sign(r[:, :-1]) * np.sign(r[:, 1:]) <= 0
            ok &= np.all(np.isfinite(r), axis=1) & change.any(axis=1)
            kk = EQUILIBRIUM_GRID - 2 - np.argmax(change[:, ::-1], axis=1)          # the last sign change
            rows = np.arange(n_case)
            g_lo, g_hi = grid[kk, rows], grid[kk + 1, rows]
            r_lo, r_hi = r[rows, kk], r[rows, kk + 1]
            strict = r_lo * r_hi < 0
            with np.errstate(divide="ignore", invalid="ignore"):
                guess = np.where(strict, g_lo + (g_hi - g_lo) * r_lo / (r_lo - r_hi), g_lo)
            x_new, r_new = (v.ravel() for v in f["newton"](guess, a, l_MT, v_MT, P.T))
            newton_ok = (g_lo <= x_new) & (x_new <= g_hi) & (np.abs(r_new) < 1e-12)
            x_eq = np.where(strict, x_new, np.where(r_lo != 0, g_hi, g_lo))
            redo = np.nonzero(strict & ~newton_ok & ok)[0]
            if redo.size:            # Newton left the bracket: a bracketing root finder, all cases at once
                x_b, conv = bracketed_roots(f["residual"], a, l_MT[redo], v_MT[redo], P[redo], g_lo[redo],
                                             g_hi[redo], r_lo[redo], r_hi[redo])
                x_eq[redo] = x_b
                ok[redo[~conv]] = False
            states = f["state_from_projection"](x_eq, l_MT, P.T)[0].T                 # (case, n_states)
            X0[:, j:j + len(m.formulation.states)] = states
            slow |= set(np.nonzero(~ok)[0].tolist())
        i += len(m.states)
    errors = {}
    for c in sorted(slow):               # the scalar path: bisection fallback, or the error it raises
        try:
            X0[c] = initial_state(model, initial, u0, P[c])
        except (ModelError, InputError) as e:
            X0[c] = np.nan
            errors[c] = str(e)
    return X0, errors


def equilibrium_functions(sys, muscle):
    """The muscle's equilibrium helpers evaluated over many columns: compiled C where a compiler
    exists (:func:`myodyn.native.compiled_functions`, ~50x faster), else CasADi maps. Each takes
    inputs of shape (rows, n_col) or (rows,) and returns a list of (rows, n_col) arrays."""
    cache = system_cache(sys)
    key = ("equilibrium", muscle)
    if key not in cache:
        f = sys.muscle_functions[muscle]
        fns = {k: getattr(f, k) for k in ("length", "speed", "residual", "newton", "state_from_projection")}
        try:
            cache[key] = compiled_functions(fns)
        except SolverError:
            def mapped(fn):
                def call(*args):
                    n = max(np.atleast_2d(np.asarray(a, dtype=float)).shape[1] if np.ndim(a) == 2 else
                            (np.size(a) if fn.numel_in(k) == 1 else 1) for k, a in enumerate(args))
                    return [np.asarray(o) for o in fn.map(n)(*args)]
                return call
            cache[key] = {k: mapped(fn) for k, fn in fns.items()}
    return cache[key]


def bracketed_roots(residual, a, l_MT, v_MT, P, lo, hi, r_lo, r_hi, xtol=1e-14, max_iter=200):
    """Roots of the equilibrium residual in [lo, hi] (opposite signs at the ends), one per case,
    by the Illinois variant of regula falsi with a bisection step whenever it stalls; converged
    when the bracket is below ``xtol`` (m, as the scalar path's ``brentq``) or a residual is 0.
    Returns (x (n,), converged (n,) bool)."""
    n = lo.size
    lo, hi, r_lo, r_hi = lo.copy(), hi.copy(), r_lo.copy(), r_hi.copy()
    x = 0.5 * (lo + hi)
    done = np.zeros(n, dtype=bool)
    side = np.zeros(n, dtype=int)
    for it in range(max_iter):
        act = np.nonzero(~done)[0]
        if act.size == 0:
            break
        with np.errstate(divide="ignore", invalid="ignore"):
            xs = (lo * r_hi - hi * r_lo) / (r_hi - r_lo)
        bis = ~np.isfinite(xs) | (xs <= lo) | (xs >= hi) | (it % 8 == 7)
        # only the unfinished cases move: a case's root never depends on which others share the call
        x = np.where(done, x, np.where(bis, 0.5 * (lo + hi), xs))
        r = residual(x[act], a, l_MT[act], v_MT[act], P[act].T)[0].ravel()
        r_all = np.zeros(n)
        r_all[act] = r
        left = np.zeros(n, dtype=bool)
        left[act] = np.sign(r) == np.sign(r_lo[act])      # the root is to the right of x
        right = np.zeros(n, dtype=bool)
        right[act] = ~left[act]
        # Illinois: halve the kept end's residual when the same end is kept twice
        r_hi = np.where(left & (side == 1), 0.5 * r_hi, r_hi)
        r_lo = np.where(right & (side == -1), 0.5 * r_lo, r_lo)
        lo, r_lo = np.where(left, x, lo), np.where(left, r_all, r_lo)
        hi, r_hi = np.where(right, x, hi), np.where(right, r_all, r_hi)
        side = np.where(left, 1, np.where(right, -1, side))
        zero = np.zeros(n, dtype=bool)
        zero[act] = r == 0
        done |= zero | (hi - lo <= xtol) | ~np.isfinite(x)
    finite = np.isfinite(x)
    return x, done & finite

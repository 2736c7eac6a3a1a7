"""Dynamic muscle distribution: excitations over the whole motion by direct collocation.

The motion fixes q(t), q'(t) and q''(t); what remains free are the muscles' own states s
(activation, and fiber length or normalised tendon force for an elastic tendon) and their
excitations e(t), linear between the nodes t_k of a mesh of the motion's own samples (its rule in
:mod:`myodyn.inverse.mesh`: the motion's content and the muscles' time constants, not the sampling
rate). With f the model's own state equations for the muscles (implicit in the fiber velocity v, De
Groote et al. 2016), on every interval [t_k, t_k+1] of length h_k with midpoint m, minimise

    J = sum_k h_k / 6 (|e_k|^2 + 4 |e_m|^2 + |e_k+1|^2)      (+ the same of the reserves r),  e_m = (e_k + e_k+1) / 2

(the exact integral of |e|^2 for e linear) subject to Hermite-Simpson collocation of the muscle states

    s_m = (s_k + s_k+1) / 2 + h_k / 8 (f_k - f_k+1),    s_k+1 - s_k = h_k / 6 (f_k + 4 f_m + f_k+1),

the force imbalance of the implicit fiber dynamics at nodes and midpoints, the muscles' moment
sum_i r_i(q) F_i (+ reserve) equal to the inverse-dynamics moment at the nodes, bounds a_min <= e,
a <= 1 and physiological bounds on the fiber states. Reserves r_j are optional ideal actuators
(optimal force N m) on the free coordinates. Matching at the midpoints too would leave two muscles on
one coordinate no choice (two excitations per interval against two moments). Tried and not kept
(2026-12-25): the moments by Simpson's rule over each interval, h_k/6 (d_k + 4 d_m + d_k+1) = 0 with d
the moment mismatch (the skeleton's own Hermite-Simpson velocity defect): De Groote's open-loop unstable
reversal then replays to 0.005 deg instead of 2.7, but the mismatch between matched points alternates
from node to node (0.013 N m; 0.08 N m at a free last node) and IPOPT turned infeasible or stalled on
three round trips the node rule solves (tests/test_inverse_dynamic.py, tests/test_progress.py).

The initial state is natural by default: activation = excitation at the first time and the muscles
in static equilibrium there (the fiber taking the whole path velocity), the same equations as
:func:`myodyn.initial.initial_state`, so the state ``myodyn simulate`` starts from for the motion's
first pose and speed. ``initial_state="free"`` leaves it to the optimiser (which then "stores"
activation to spend later: the report says so).

The solution is reported on the motion's own time points: excitations linear between nodes (exact),
states by the collocation's cubic (Hermite, through the nodes with their slopes f). Its replay is a
user's: :func:`myodyn.simulate` of that excitation table from the solution's first row, at the
default tolerances, without feedback; the report gives its largest angle error, fails when it
exceeds ``replay_tolerance``, and names the open-loop instability (the linearised system's largest
growth rate along the motion) when there is one, with the closed-loop check to run (tracking the
motion from this solution).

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
from ..continuation import SMOOTHING_STAGES, WARM_START, auto_rate_weight, has_kinks, smoothed
from ..errors import InputError, ModelError, SolverError
from ..cache import system_cache
from ..initial import equilibrium_function, initial_state
from ..muscle import pennation
from ..muscle.musculotendon import equilibrium_residual
from ..results import SolverReport
from ..simulate import simulate
from .dynamics import inverse_dynamics
from .mesh import mesh_nodes


#: upper bound of the normalised tendon-force state in the collocation
MAX_TENDON_FORCE = 5.0
#: optimal force (N m) of the helper reserves of the first of the two solves without user reserves
HOMOTOPY_RESERVE = 1.0
#: IPOPT iterations of the first attempt (from the guess, helper reserves at 0) before the continuation
FIRST_ATTEMPT_ITERATIONS = 300
#: rescalings of the static guess towards the moment with elastic tendons in equilibrium
GUESS_SECANT_STEPS = 3
#: the replay error (deg) above which the solution is reported as failed, unless set otherwise
REPLAY_TOLERANCE = 1.0
#: initial-state modes
INITIAL_STATES = ("natural", "free")
#: the least excitation (and activation) of an elastic-tendon muscle whose own minimum is 0 (De Groote's):
#: its explicit fiber velocity divides by the activation (the inverse force-velocity curve of
#: (F_T/cos(alpha) - F_PE) / (a f_L)), so a forward replay stalls where the activation reaches 0 (measured:
#: step size below 1e-14 s at t = 0.25 s on the De Groote elbow); OpenSim's usual min_control
SINGULAR_FLOOR = 0.01


def least_excitation(m) -> float:
    """The lower bound of muscle m's excitation and activation in the dynamic distribution."""
    a_min = float(getattr(m.activation, "minimum_activation", 0.0))
    return max(a_min, SINGULAR_FLOOR) if m.formulation.states and a_min <= 0.0 else a_min


@dataclass
class DynamicOptimization:
    """Dynamic distribution strategy for :func:`myodyn.inverse` (``method="dynamic"``).

    ``reserves``: None, an optimal force N m for a reserve on every free coordinate, or
    {coordinate: optimal force}. ``tol``: IPOPT tolerance. ``replay``: simulate the excitations
    forward and report the largest coordinate error (deg); above ``replay_tolerance`` (deg) the
    solution is reported as failed. ``max_iter``: IPOPT iterations. ``mesh_interval`` (s): the
    collocation's node spacing (None: the rule of :mod:`myodyn.inverse.mesh`). ``initial_state``:
    "natural" (activation = excitation, muscles in equilibrium at the first time) or "free".
    ``rate_weight`` (s): w of the term w int sum (de/dt)^2 dt added to the effort; "auto":
    :func:`myodyn.continuation.auto_rate_weight` (1e-4 s with first-order activation, whose exact
    optimum chatters; 0 for De Groote's).
    ``verbose``: IPOPT's own output (as ``myodyn.inverse(..., progress="verbose")``); progress lines
    per stage follow :mod:`myodyn.progress`.
    """

    reserves: object = None
    tol: float = 1e-8
    max_iter: int = 3000
    replay: bool = True
    verbose: bool = False
    mesh_interval: float | None = None
    initial_state: str = "natural"
    replay_tolerance: float = REPLAY_TOLERANCE
    rate_weight: object = "auto"

    name = "dynamic"

    def __post_init__(self):
        from .static import StaticOptimization
        StaticOptimization(reserves=self.reserves)          # same validation of reserves
        if not (isinstance(self.tol, (int, float)) and self.tol > 0):
            raise InputError(f"dynamic optimization: tol must be > 0, got {self.tol!r}")
        if not (isinstance(self.max_iter, int) and self.max_iter > 0):
            raise InputError(f"dynamic optimization: max_iter must be a positive integer, got {self.max_iter!r}")
        if self.initial_state not in INITIAL_STATES:
            raise InputError(f"dynamic optimization: initial_state must be one of {', '.join(INITIAL_STATES)}, got "
                             f"{self.initial_state!r}")
        if not (isinstance(self.replay_tolerance, (int, float)) and self.replay_tolerance > 0):
            raise InputError(f"dynamic optimization: replay_tolerance must be > 0 deg, got {self.replay_tolerance!r}")
        if not (self.rate_weight == "auto" or (isinstance(self.rate_weight, (int, float))
                                                and math.isfinite(self.rate_weight) and self.rate_weight >= 0)):
            raise InputError(f"dynamic optimization: rate_weight must be 'auto' or a number >= 0 (s), got "
                             f"{self.rate_weight!r}")
        if self.mesh_interval is not None and not (isinstance(self.mesh_interval, (int, float))
                                                   and math.isfinite(self.mesh_interval) and self.mesh_interval > 0):
            raise InputError(f"dynamic optimization: mesh_interval must be a positive number of seconds, got "
                             f"{self.mesh_interval!r}")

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
            lo.append(least_excitation(m))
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
    for m in model.system._symbolic_muscles(p):
        m = smoothed(m, b) if kinks else m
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


def _guess(model, motion, p, static_cols, tau, L, W):
    """States (n_s, n_t), excitations (n_m, n_t) and normalised fiber velocities (n_v, n_t):
    static optimisation's activations, scaled per node (a few secant steps on one factor) so that
    the muscles in static equilibrium with their elastic tendons supply the moment ``tau``
    (n_q, n_t); the fiber velocities the explicit dynamics give there. ``L``, ``W`` (n_m, n_t): the
    musculotendon lengths (m) and lengthening speeds (m/s) of the motion."""

    sys_ = model.system
    nq, n_t = sys_.n_q, motion.time.size
    names = model.muscle_names
    E = np.array([static_cols[f"/forceset/{m}/activation"] for m in names]).reshape(len(names), n_t)
    a_min = np.array([least_excitation(m) for m in model.muscles])[:, None]
    paths = model.skeleton.coordinate_paths()
    moment_rows = [sys_.output_names.index(f"{cp}|muscle_moment") for cp in paths]
    outputs = sys_.outputs.map(n_t)
    cache = system_cache(sys_)
    if "equilibrium-function" not in cache:
        cache["equilibrium-function"] = equilibrium_function(model)
    equilibria = cache["equilibrium-function"]
    act_rows = []
    i = 2 * nq
    for k, m in enumerate(model.muscles):
        if m.activation.states:
            act_rows.append((i, k))
        i += len(m.states)

    def equilibrium(Ek):
        """The states in static equilibrium at every node (the fiber taking the path's speed) by one mapped
        call of the compiled rule of :func:`myodyn.initial.initial_state`; that function itself where it
        was not clean."""
        X = np.zeros((sys_.n_x, n_t))
        X[:nq], X[nq:2 * nq] = motion.q.T, motion.qd.T
        for i, k in act_rows:
            X[i] = Ek[k]
        if equilibria is not None:
            X_eq, ok, _ = (np.array(v) for v in equilibria.map(n_t)(X, Ek, p, L, W))
            X = X_eq
            # where the compiled Newton steps did not converge (near Thelen's force-velocity kink at the motion's
            # speeds: most nodes), the exact rule: a guess from Newton's unconverged iterate took IPOPT 3000+
            # iterations where the exact equilibria took 67-150 (Thelen elbow, 10-20 ms meshes)
            redo = np.nonzero(~np.all(ok > 0.5, axis=0))[0]
        else:
            redo = np.arange(0)
        for k in redo:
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


def _initial_function(model):
    """(y0, e0, x_proj, l_MT, v_MT, p) -> residuals of the natural initial state, zero when every
    activation equals its excitation and every elastic muscle is in the static equilibrium of
    :func:`myodyn.initial.initial_state` (the exact muscle: no blended kinks) at fiber projection
    x_proj (m): (a - e for each muscle with activation dynamics, then per elastic muscle its
    equilibrium residual and s - s(x_proj))."""
    n_p = len(model.parameters)
    p = ca.SX.sym("p", n_p)
    ys, es, xs, ls, ws, res = [], [], [], [], [], []
    for m in model.system._symbolic_muscles(p):
        e, l_MT, v_MT = ca.SX.sym(f"e_{m.name}"), ca.SX.sym(f"l_{m.name}"), ca.SX.sym(f"w_{m.name}")
        es.append(e), ls.append(l_MT), ws.append(v_MT)
        if m.activation.states:
            a_state = ca.SX.sym(f"a_{m.name}")
            ys.append(a_state)
            res.append(a_state - e)
            a = m.activation.effective(a_state)
        else:
            a = e
        if m.formulation.states:
            x = ca.SX.sym(f"x_{m.name}")
            xp = ca.SX.sym(f"xp_{m.name}")
            ys.append(x), xs.append(xp)
            res.append(equilibrium_residual(m, a, l_MT, v_MT, xp))
            (s_eq,) = m.formulation.state_from_projection(m, l_MT, xp)
            res.append(x - s_eq)
    cat = lambda items: ca.vertcat(*items) if items else ca.SX(0, 1)     # noqa: E731
    return ca.Function("natural_initial_state", [cat(ys), cat(es), cat(xs), cat(ls), cat(ws), p], [cat(res)],
                       ["y0", "e0", "x_proj", "l_MT", "v_MT", "p"], ["residual"])


def _interleave(nodes, mids):
    """Columns node 0, mid 0, node 1, ... from (n, N+1) and (n, N) arrays."""
    out = np.empty((nodes.shape[0], nodes.shape[1] + mids.shape[1]))
    out[:, 0::2], out[:, 1::2] = nodes, mids
    return out


def _motion_and_moments(model, motion, p, parts, times):
    """The motion at ``times`` (s) and its inverse dynamics there: the external moments linear
    between the motion's samples (as they were given on them)."""
    mot = motion.at(times)
    ext = np.column_stack([np.interp(times, motion.time, parts["external_moment"][:, j])
                           for j in range(motion.q.shape[1])])
    return mot, inverse_dynamics(model, mot, p, ext)


def solve_dynamic(strategy, model, motion, p, parts):
    """The dynamic distribution (module docstring): columns, report, extras (reserve use, replay error)."""
    from .static import StaticOptimization, solve_static

    sys_ = model.system
    nq, n_m = sys_.n_q, len(model.muscles)
    n_s = sys_.n_x - 2 * nq
    n_v = sum(1 for m in model.muscles if m.formulation.states)
    if n_m == 0:
        raise InputError(f"{model.source}: dynamic optimization needs muscles; model {model.name} has none")
    if motion.time.size < 3:
        raise InputError(f"dynamic optimization needs at least 3 time nodes, the motion has {motion.time.size}")
    free = [j for j, c in enumerate(model.skeleton.coordinates) if not c.locked]
    reserves = strategy.reserve_forces(model)
    # without reserves asked for, weak helper reserves (held at 0) are there for a continuation when
    # the solve from the guess fails: solve with them, then without them from that solution
    homotopy = not reserves
    solve_reserves = reserves or {model.coordinate_names[j]: HOMOTOPY_RESERVE for j in free}
    n_r = len(solve_reserves)
    natural = strategy.initial_state == "natural"
    wall0 = _time.perf_counter()
    report = _progress.current()

    nodes, mesh_text = mesh_nodes(model, motion, strategy.mesh_interval)
    t_n = motion.time[nodes]
    h = np.diff(t_n)
    N = h.size
    t_all = _interleave(t_n[None, :], (0.5 * (t_n[:-1] + t_n[1:]))[None, :]).ravel()   # node, mid, node, ...
    n_a = t_all.size
    mot, parts_all = _motion_and_moments(model, motion, p, parts, t_all)
    tau = np.asarray(parts_all["moment"]).T                                           # (n_q, n_a)

    static_cols, static_report, _ = solve_static(StaticOptimization(reserves=strategy.reserves or 1e3), model,
                                                 mot, p, parts_all)

    Q, QD = mot.q.T, mot.qd.T                                                        # (n_q, n_a)
    funcs = [sys_.muscle_functions[name] for name in model.muscle_names]
    L = np.vstack([np.array(f.length.map(n_a)(Q, p)) for f in funcs])              # (n_m, n_a)
    W = np.vstack([np.array(f.speed.map(n_a)(Q, QD, p)) for f in funcs])           # (n_m, n_a)
    R = np.stack([np.array(f.moment_arms.map(n_a)(Q, p)) for f in funcs], axis=1)   # (n_q, n_m, n_a)
    S0, E0, V0 = _guess(model, mot, p, static_cols, tau, L, W)

    kinks = _continuation(model)
    node, rate, act_rows = _node_functions(model, kinks)
    act = [i for i, m in enumerate(model.muscles) if m.activation.states]
    fiber_rows = [i for i in range(n_s) if i not in act_rows]
    # the NLP's units: fiber lengths by l_M_opt (a ~0.1 m fiber moves the moment by ~1e4 N m per m); only on
    # the continuation's path: the exact Thelen elbow converged unscaled and stalled scaled (measured)
    s_scale = sys_.state_scales(p)[2 * nq:] if kinks else np.ones(n_s)
    n_x0 = n_v if natural else 0
    # variables: the muscle states, excitations and reserves at the nodes, fiber velocities at nodes and
    # midpoints, the initial fiber projections (natural initial state); the midpoint states are the
    # collocation's cubic there (compressed Hermite-Simpson: no variables, no bounds of their own). The moments
    # are matched at the nodes (module docstring)
    shapes = ((n_s, N + 1), (n_m, N + 1), (n_v, n_a), (n_r, N + 1))
    sizes = np.cumsum([0] + [n * c for n, c in shapes] + [n_x0])
    n_z = int(sizes[-1])
    l_opt = np.array([p[model.parameters.index(f"/forceset/{m.name}/optimal_fiber_length")]
                      for m in model.muscles if m.formulation.states])
    z_scale = np.concatenate([np.tile(s_scale, N + 1), np.ones((n_m + n_r) * (N + 1) + n_v * n_a), l_opt[:n_x0]])
    wz, b = ca.MX.sym("w", n_z), ca.MX.sym("b")
    z = ca.DM(z_scale) * wz
    Sk, E, V, Rr = (ca.reshape(z[int(sizes[i]):int(sizes[i + 1])], n, c) for i, (n, c) in enumerate(shapes))
    XP0 = z[int(sizes[4]):int(sizes[5])]
    Em = (E[:, :-1] + E[:, 1:]) / 2
    on_nodes, on_mids = slice(0, n_a, 2), slice(1, n_a, 2)

    def derivatives(S_, E_, V_, cols, n):
        Y_, Res_, F_ = node.map(n)(S_, E_, V_, ca.DM(L[:, cols]), ca.DM(W[:, cols]), ca.DM(p), b)
        if act:
            rates = rate.map(n)(S_[act_rows, :], E_[act, :], ca.DM(p), b)
            Y_ = ca.vertcat(*[rates[act_rows.index(i), :] if i in act_rows else Y_[i, :] for i in range(n_s)])
        return Y_, Res_, F_

    Dk, Res_k, F_k = derivatives(Sk, E, V[:, on_nodes], on_nodes, N + 1)
    H = ca.repmat(ca.DM(h).T, n_s, 1)
    Sm = (Sk[:, :-1] + Sk[:, 1:]) / 2 + H / 8 * (Dk[:, :-1] - Dk[:, 1:])
    Dm, Res_m, _ = derivatives(Sm, Em, V[:, on_mids], on_mids, N)
    inv_scale = ca.repmat(ca.DM(1.0 / s_scale), 1, N)
    g_parts = [ca.vec((Sk[:, 1:] - Sk[:, :-1] - H / 6 * (Dk[:, :-1] + 4 * Dm + Dk[:, 1:])) * inv_scale),
               ca.vec(Res_k), ca.vec(Res_m)]
    moments = []
    for j in free:                                                  # sum_i r_ij F_i + reserve = tau_j
        row = ca.sum1(ca.DM(R[j][:, on_nodes]) * F_k)
        if model.coordinate_names[j] in solve_reserves:
            k = list(solve_reserves).index(model.coordinate_names[j])
            row = row + solve_reserves[model.coordinate_names[j]] * Rr[k, :]
        moments.append(row - ca.DM(tau[j][on_nodes]).T)
    scale = max(1.0, float(np.max(np.abs(tau[free]))) if tau.size else 1.0)
    g_parts += [ca.vec(mm) / scale for mm in moments]
    if natural:
        g_parts.append(_initial_function(model)(Sk[:, 0], E[:, 0], XP0, ca.DM(L[:, 0]), ca.DM(W[:, 0]), ca.DM(p)))
    g = ca.vertcat(*g_parts)
    def integral_of_squares(X):       # exact for X linear on each interval: h/3 (x_k^2 + x_k x_k+1 + x_k+1^2)
        Hx = ca.repmat(ca.DM(h / 3).T, X.shape[0], 1)
        return ca.sum1(ca.sum2(Hx * (X[:, :-1] ** 2 + X[:, :-1] * X[:, 1:] + X[:, 1:] ** 2)))

    w_rate = auto_rate_weight(model) if strategy.rate_weight == "auto" else float(strategy.rate_weight)
    J = integral_of_squares(E) + (integral_of_squares(Rr) if n_r else 0)
    if w_rate:                        # w int (de/dt)^2 dt, e linear on each interval
        J = J + w_rate * ca.sum1(ca.sum2((E[:, 1:] - E[:, :-1]) ** 2 * ca.repmat(ca.DM(1.0 / h).T, n_m, 1)))
    ipopt = {"tol": strategy.tol, "max_iter": strategy.max_iter,
             "print_level": 5 if strategy.verbose else _progress.ipopt_print_level(),
             "sb": "yes", "mu_strategy": "adaptive",
             # curves that are C1 but not C2 (Millard's Bezier pieces) can stall the dual residual once the
             # problem is feasible and the objective settled: accept that, feasible to 1e-6 (reported as such)
             "acceptable_tol": 1e-2, "acceptable_iter": 10, "acceptable_constr_viol_tol": 1e-6,
             "acceptable_obj_change_tol": 1e-9}
    nlp = {"x": wz, "p": b, "f": J, "g": g}
    if kinks:          # many iterations over the stages: expand to SX once (without: MX, 4x cheaper to build)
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
    a_min = np.array([least_excitation(m) for m in model.muscles])
    xp_lo = np.array([1e-3 * lo for lo in l_opt[:n_x0]])
    lbz = np.concatenate([np.tile(s_lo, N + 1), np.tile(a_min, N + 1), -np.ones(n_v * n_a),
                          -np.inf * np.ones(n_r * (N + 1)), xp_lo])
    ubz = np.concatenate([np.tile(s_hi, N + 1), np.ones(n_m * (N + 1)), np.ones(n_v * n_a),
                          np.inf * np.ones(n_r * (N + 1)), np.full(n_x0, np.inf)])
    XP_guess = _projections(model, p, S0[:, 0], L[:, 0])[:n_x0]
    z0 = np.concatenate([S0[:, on_nodes].ravel(order="F"), E0[:, on_nodes].ravel(order="F"), V0.ravel(order="F"),
                         np.zeros(n_r * (N + 1)), XP_guess])
    z0 = np.clip(z0, lbz, ubz)
    if homotopy:                                  # the helper reserves are held at 0 ...
        lbz[sizes[3]:sizes[4]], ubz[sizes[3]:sizes[4]] = 0.0, 0.0

    stages = STAGES if kinks else (0.0,)
    report(f"dynamic optimization: {n_z} variables, {g.numel()} constraints; {mesh_text}; Hermite-Simpson; "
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
        lbz[sizes[3]:sizes[4]], ubz[sizes[3]:sizes[4]] = -np.inf, np.inf
        sol, st = run(solver, z0, stages[0], what=label(stages[0], f"again, with {HOMOTOPY_RESERVE:g} N m helper reserves"))
        iterations += int(st.get("iter_count", -1))
        lbz[sizes[3]:sizes[4]], ubz[sizes[3]:sizes[4]] = 0.0, 0.0
        z1 = np.array(sol["x"]).ravel() * z_scale
        z1[sizes[3]:sizes[4]] = 0.0
        sol, stats = run(solver, z1, stages[0], what=label(stages[0], "without the helper reserves, from there"))
        iterations, solves = iterations + int(stats.get("iter_count", -1)), 3
    stage_notes = [f"b = {stages[0]:g}: {stats.get('return_status', '?')}"]
    for b_val in stages[1:]:                      # the continuation, each stage warm from the last
        sol, stats = run(warm_solver, np.array(sol["x"]).ravel() * z_scale, b_val,
                         (np.array(sol["lam_x"]).ravel(), np.array(sol["lam_g"]).ravel()), label(b_val))
        iterations += int(stats.get("iter_count", -1))
        stage_notes.append(f"b = {b_val:g}: {stats.get('return_status', '?')} ({stats.get('iter_count', -1)} iterations)")
    zs = np.array(sol["x"]).ravel() * z_scale
    S_opt, E_opt, V_opt, R_opt = (zs[int(sizes[i]):int(sizes[i + 1])].reshape((n, c), order="F")
                                  for i, (n, c) in enumerate(shapes))
    E_opt = np.clip(E_opt, a_min[:, None], 1.0)      # IPOPT may step 1e-8 past a bound (bound_relax_factor)
    g_val = np.array(sol["g"]).ravel()
    violation = float(np.max(np.abs(g_val))) if g_val.size else 0.0
    solve_wall = _time.perf_counter() - wall0
    success = bool(stats.get("success", False))

    # -- the solution on the motion's own time points
    T = motion.time
    D_opt = np.array(node.map(N + 1)(S_opt, E_opt, V_opt[:, on_nodes], L[:, on_nodes], W[:, on_nodes], p,
                                     stages[-1])[0])
    if act:
        D_opt[act_rows] = np.array(rate.map(N + 1)(S_opt[act_rows], E_opt[act], p, stages[-1]))
    from scipy.interpolate import CubicHermiteSpline
    spline = CubicHermiteSpline(t_n, S_opt, D_opt, axis=1) if n_s else None
    S_T = spline(T) if n_s else np.zeros((0, T.size))
    E_T = np.vstack([np.interp(T, t_n, E_opt[i]) for i in range(n_m)])
    if kinks:
        E_T, polish = _exact_excitations(model, p, E_T, S_T, spline(T, 1), act, act_rows)
    V_T = np.array([np.interp(T, t_all, V_opt[i]) for i in range(n_v)]).reshape(n_v, T.size)
    R_T = np.array([np.interp(T, t_n, R_opt[i]) for i in range(n_r)]).reshape(n_r, T.size)
    funcs_T = [(np.array(f.length.map(T.size)(motion.q.T, p)), np.array(f.speed.map(T.size)(motion.q.T, motion.qd.T, p)),
                np.array(f.moment_arms.map(T.size)(motion.q.T, p))) for f in funcs]
    L_T = np.vstack([x[0] for x in funcs_T])
    W_T = np.vstack([x[1] for x in funcs_T])
    R_arm = np.stack([x[2] for x in funcs_T], axis=1)                                # (n_q, n_m, n_t)
    forces = np.array(node.map(T.size)(S_T, E_T, V_T, L_T, W_T, p, stages[-1])[2]).reshape(n_m, T.size)
    cols = {}
    paths = model.skeleton.coordinate_paths()
    ext = np.asarray(parts["external_moment"]).T.copy()              # (n_q, n_t) for the replay
    for j, cp in enumerate(paths):
        cols[f"{cp}|muscle_moment"] = np.einsum("mt,mt->t", R_arm[j], forces)
        c = model.coordinate_names[j]
        if c in reserves:
            k = list(reserves).index(c)
            cols[f"{cp}|reserve_moment"] = R_T[k] * reserves[c]
            ext[j] += R_T[k] * reserves[c]
    state_names = model.states.names[2 * nq:]
    for i, m in enumerate(model.muscle_names):
        cols[f"/forceset/{m}"] = E_T[i]
        for si, sn in enumerate(state_names):
            if sn.startswith(f"/forceset/{m}/"):
                cols[sn] = S_T[si]
        if f"/forceset/{m}/activation" not in cols:               # no activation dynamics
            cols[f"/forceset/{m}/activation"] = E_T[i]
        cols[f"/forceset/{m}|tendon_force"] = forces[i]
    reserve_use = {c: float(np.max(np.abs(cols[f"{paths[model.coordinate_names.index(c)]}|reserve_moment"])))
                   for c in reserves}

    # -- the initial state against the one simulate starts from
    x0 = np.concatenate([motion.q[0], motion.qd[0], S_T[:, 0]])
    init_msg = "initial state free (the optimiser's choice, not the state a simulation starts from)"
    init_diff = math.nan
    if natural:
        given = {model.states.names[j]: motion.q[0, j] for j in range(nq)}
        given.update({model.states.names[nq + j]: motion.qd[0, j] for j in range(nq)})
        x_sim = initial_state(model, given, excitation0=E_T[:, 0], parameters=p)
        scale_x = np.concatenate([np.ones(2 * nq), sys_.state_scales(p)[2 * nq:]])
        init_diff = float(np.max(np.abs(x_sim - x0) / scale_x)) if n_s else 0.0
        init_msg = (f"natural initial state (activation = excitation, muscles in equilibrium at t = {T[0]:g} s; "
                    f"{init_diff:.2g} from the state myodyn simulate starts from, relative to each state's scale)")

    msg = [f"direct collocation (Hermite-Simpson, implicit muscle dynamics, excitations linear between nodes), {mesh_text}, "
           f"minimising the integral of sum e^2" + (" + sum r^2 (reserves)" if reserves else "")
           + (f" + {w_rate:g} s x sum (de/dt)^2" if w_rate else ""),
           f"IPOPT: {stats.get('return_status', '?')} after {iterations} iterations"
           + (f" (3 solves: failed from the guess; with {HOMOTOPY_RESERVE:g} N m helper reserves; without them from "
              f"there)" if solves == 3 else ""),
           f"max constraint violation {violation:.3g}", init_msg]
    if kinks:
        msg.insert(2, "continuation through blended muscle kinks (" + "; ".join(stage_notes) + "), replayed on the "
                      "exact model; excitations of first-order activation from the exact activation dynamics along "
                      f"the solution's activations (the blend had them off by up to {polish:.2g})")
    extra = {"reserve_use": reserve_use, "failed_times": ()}
    stats_out = {"iterations": iterations, "rate_weight": w_rate, "objective": float(sol["f"]), "mesh_nodes": int(nodes.size),
                 "mesh_interval": float(np.max(h)), "max_constraint_violation": violation,
                 "static_guess_success": bool(static_report.success), "initial_state": strategy.initial_state,
                 "initial_state_difference": init_diff, **{f"max_reserve_moment_{c}": v for c, v in reserve_use.items()}}
    if reserves:
        used = {c: v for c, v in reserve_use.items() if v > 1e-3}
        msg.append("reserves used: " + (", ".join(f"{c} up to {v:.3g} N m" for c, v in used.items()) if used
                                        else "none above 1e-3 N m"))
    if strategy.replay:
        try:
            err, at = replay_error(model, motion, p, E_T, x0, ext)
        except (SolverError, ModelError) as e:
            err, at = math.inf, math.nan
            msg.append(f"replay of the excitations (myodyn simulate of the written table from its first row) "
                       f"failed: {e}")
        else:
            msg.append(f"replay of the excitations (myodyn simulate of the written table from its first row, default "
                       f"tolerances, no feedback): within {err:.3g} deg of the motion"
                       + (f" (largest at t = {at:g} s)" if err > 0 else ""))
        stats_out["replay_max_error_deg"] = err
        extra["replay_max_error_deg"] = err
        if not err <= strategy.replay_tolerance:
            growth, t_g = open_loop_growth(model, motion, p, S_T, E_T, ext)
            msg.append(f"the replay misses the motion by more than the replay tolerance {strategy.replay_tolerance:g} deg"
                       + (f"; the motion is open-loop unstable (growth rate up to {growth:.3g} 1/s, at t = {t_g:g} s: "
                          f"errors grow e-fold every {1e3 / growth:.3g} ms), so an open-loop replay drifts; "
                          f"myodyn track with this motion as its target and this solution as its --guess "
                          f"finds excitations for the whole forward model (a closed-loop check)"
                          if growth > 0 else "; the linearised motion is open-loop stable: the excitations are not "
                          "accurate enough (a finer mesh_interval may help)"))
            stats_out["open_loop_growth_rate"] = growth
            success = False
    report = SolverReport(success=success, message="; ".join(msg), method="dynamic-optimization (collocation, ipopt)",
                          wall_time=solve_wall, stats=stats_out)
    return cols, report, extra


def _exact_excitations(model, p, E, S, S_dot, act, act_rows):
    """Excitations (n_m, n_t) and the largest change (excitation units): for each muscle with the
    exact first-order switch, the excitation whose exact activation dynamics give the solution's own
    activation rate at each time point (:meth:`FirstOrderActivation.excitation` of the collocation's
    cubic a and a'), within the bounds. The continuation solves with the switch blended at b = 1e4:
    its excitations sit ~1/b off inside the blend, which an open-loop unstable replay on the exact
    model amplifies (measured: Millard elbow flexion, activations 3e-5..8e-5 off, replay 1.28 deg;
    from these excitations 0.0006 deg). ``S``, ``S_dot`` (n_s, n_t): states and their rates."""
    E = E.copy()
    change = 0.0
    muscles = model.system._symbolic_muscles(p)                   # with the parameters p (numbers)
    for k, row in zip(act, act_rows):
        m = muscles[k]
        if not hasattr(m.activation, "excitation"):               # De Groote's smooth activation: exact already
            continue
        exact = np.clip(m.activation.excitation(S[row], S_dot[row]), least_excitation(m), 1.0)
        change = max(change, float(np.max(np.abs(exact - E[k]))))
        E[k] = exact
    return E, change


def _projections(model, p, s0, l_MT):
    """Fiber projections (m) of the elastic muscles' states s0 (n_s,) at path lengths l_MT (n_m,): the
    guess of the natural initial state's x_proj."""
    out, i = [], 0
    for k, m in enumerate(model.muscles):
        i += len(m.activation.states)
        if m.formulation.states:
            x = float(s0[i])
            if m.formulation.kind == "tendon_force":
                l_T = float(m.curves.tendon_force_length_inverse(max(x, 1e-6))) * \
                    p[model.parameters.index(f"/forceset/{m.name}/tendon_slack_length")]
                out.append(float(l_MT[k]) - l_T)
            else:
                l_opt = p[model.parameters.index(f"/forceset/{m.name}/optimal_fiber_length")]
                alpha0 = p[model.parameters.index(f"/forceset/{m.name}/pennation_angle_at_optimal")]
                out.append(max(float(pennation.projected_fiber_length(x, pennation.fiber_width(l_opt, alpha0))),
                               1e-3 * l_opt))
            i += len(m.formulation.states)
    return np.array(out)


def replay_error(model, motion, p, E, x0, ext):
    """(largest |q_forward - q_motion| deg, the time s where it is) of a user's replay: a forward
    simulation (:func:`myodyn.simulate`, default tolerances) of the excitation table E (n_m, n_t) on the
    motion's time points (linear between them, as a CSV is read), from the state x0 (n_x,) of the
    solution's first row, with external moments ext (n_q, n_t) linear between the points; the motion's
    times shifted to start at 0 (simulate starts there)."""
    from ..inputs import PiecewiseLinear

    t = motion.time - motion.time[0]
    nq = model.system.n_q
    names = model.states.names
    table = {"time": t, **{m: np.clip(E[i], 0.0, 1.0) for i, m in enumerate(model.muscle_names)}}
    external = {c: PiecewiseLinear(tuple(t), tuple(ext[j])) for j, c in enumerate(model.coordinate_names)
                if np.any(ext[j] != 0.0)}
    r = simulate(model, table, t_end=float(t[-1]), initial=dict(zip(names, x0)), output_dt=float(np.min(np.diff(t))),
                 external=external or None, parameters=_named(model, p))
    err = np.zeros(t.size)
    for j in range(nq):
        err = np.maximum(err, np.abs(np.interp(t, r.time, r[names[j]]) - motion.q[:, j]))
    k = int(np.argmax(err))
    return math.degrees(float(err[k])), float(motion.time[k])


#: samples along the motion at which the open-loop growth rate is evaluated
GROWTH_SAMPLES = 60


def open_loop_growth(model, motion, p, S, E, ext):
    """(largest real part of the eigenvalues of df/dx along the solution, 1/s; the time s where it is):
    > 0 where the open-loop system amplifies a perturbation (a replay without feedback drifts)."""
    sys_ = model.system
    T = motion.time
    ks = np.unique(np.linspace(0, T.size - 1, min(GROWTH_SAMPLES, T.size)).astype(int))
    X = np.vstack([motion.q.T, motion.qd.T, S])[:, ks]
    U = np.zeros((sys_.n_u, ks.size))
    U[:E.shape[0]] = E[:, ks]
    U[E.shape[0]:E.shape[0] + ext.shape[0]] = ext[:, ks]
    Jm = np.array(sys_.jacobian.map(ks.size)(T[ks][None, :] - T[0], X, U, p))
    n = sys_.n_x
    growth = np.array([float(np.max(np.linalg.eigvals(Jm[:, i * n:(i + 1) * n]).real))
                       if np.all(np.isfinite(Jm[:, i * n:(i + 1) * n])) else -np.inf for i in range(ks.size)])
    i = int(np.argmax(growth))
    return float(growth[i]), float(T[ks[i]])


def _named(model, p):
    return {name: float(v) for name, v in zip(model.parameters.names, p)}

"""Forward dynamics: excitations in, motion out.

Integration runs inside compiled CasADi code: CVODES (adaptive BDF or Adams, error-controlled
by ``rtol``/``atol``, stiff-capable) or a fixed-step classical Runge-Kutta (RK4, the course's
method) unrolled with ``mapaccum``. Inputs enter as piecewise segment coefficients
(:mod:`myodyn.inputs`), so no Python runs per step.
"""
from __future__ import annotations

import math
import os
import time as _time
from collections import OrderedDict
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .errors import InputError, ModelError, SolverError
from .inputs import N_COEF, Schedule, as_signal, segment_value
from .results import Result, SolverReport


@dataclass(frozen=True)
class Adaptive:
    """CVODES with error control. ``method``: "bdf" (stiff, default) or "adams".

    ``jit=True`` compiles the system's functions to machine code with the C compiler on the
    PATH (CasADi's "shell" compiler, gcc or cc) the first time an integrator is built, about
    0.5 s; integration is then about 1.5x faster.
    """

    rtol: float = 1e-6
    atol: float = 1e-8
    method: str = "bdf"
    max_steps: int = 100_000
    jit: bool = False

    def __post_init__(self):
        if not (0 < self.rtol < 1 and self.atol > 0):
            raise InputError(f"adaptive integrator: need 0 < rtol < 1 and atol > 0, got rtol={self.rtol}, atol={self.atol}")
        if self.method not in ("bdf", "adams"):
            raise InputError(f"adaptive integrator: method must be 'bdf' or 'adams', got {self.method!r}")

    @property
    def name(self):
        return f"cvodes-{self.method}"


@dataclass(frozen=True)
class RK4:
    """Classical fourth-order Runge-Kutta with a fixed ``step`` (s). ``compiled``: run the loop in
    the compiled C library (None: when a C compiler exists) or in CasADi's ``mapaccum``."""

    step: float = 1e-4
    compiled: bool | None = None

    def __post_init__(self):
        if not self.step > 0:
            raise InputError(f"RK4: step must be > 0 s, got {self.step}")

    @property
    def name(self):
        return "rk4"


@dataclass(frozen=True)
class Rosenbrock:
    """Adaptive fourth-order Rosenbrock method (Shampine 1982 coefficients, embedded order 3),
    L-stable enough for the stiff tendon dynamics, run entirely in C: the model is generated as
    C code and compiled once with the system's C compiler (cached on disk). Error control on
    max_i |err_i| / (atol + rtol |x_i|). Steps end on input jumps; kinks are left to the error
    control; outputs between steps are cubic Hermite interpolants (error of the method's order).
    """

    rtol: float = 1e-6
    atol: float = 1e-8
    max_step: float = math.inf       # s
    initial_step: float = 1e-4       # s
    max_steps: int = 10_000_000

    def __post_init__(self):
        if not (0 < self.rtol < 1 and self.atol > 0):
            raise InputError(f"Rosenbrock: need 0 < rtol < 1 and atol > 0, got rtol={self.rtol}, atol={self.atol}")
        if not self.max_step > 0:
            raise InputError(f"Rosenbrock: max_step must be > 0 s, got {self.max_step}")

    @property
    def name(self):
        return "rosenbrock4"


# ------------------------------------------------------------------------------------------------
def _input_signals(model, excitations, external, source=None):
    """One signal per model input, in ``model.inputs`` order; names checked."""
    excitations = {} if excitations is None else excitations
    if not isinstance(excitations, dict):
        raise InputError("excitations: expected a dict {muscle: signal or number}, a CSV/.sto path "
                         "(see myodyn.io.read_excitations), a pandas DataFrame or {'time': t, muscle: values}, "
                         f"got {type(excitations).__name__}")
    signals, missing = [], []
    given = {}
    for key, value in excitations.items():
        name = key[len("/forceset/"):] if str(key).startswith("/forceset/") else str(key)
        if name in model.omitted:         # left out at load (skip_unsupported): its input goes nowhere
            continue
        if name not in model.muscle_names:
            raise InputError(f"{source or 'excitations'}: unknown muscle '{key}'; the model's muscles are "
                             f"{', '.join(model.muscle_names)}")
        if isinstance(value, (list, tuple, np.ndarray)):
            raise InputError(f"{source or 'excitations'}: '{key}' is an array of samples: a dict of arrays needs a "
                             f"'time' entry, {{'time': t, '{key}': values}} (s)")
        given[name] = value
    for m in model.muscle_names:
        if m in given:
            signals.append(as_signal(given[m], f"excitation of {m}"))
        else:
            signals.append(as_signal(0.0))
            missing.append(m)
    ext = {} if external is None else dict(external)
    for key in ext:
        if key not in model.coordinate_names:
            raise InputError(f"external moments: unknown coordinate '{key}'; known: {', '.join(model.coordinate_names)}")
    for c in model.coordinate_names:
        signals.append(as_signal(ext.get(c, 0.0), f"external moment on {c}"))
    return signals, missing


def _check_times(t_end, output_dt):
    if not (isinstance(t_end, (int, float)) and math.isfinite(t_end) and t_end > 0):
        raise InputError(f"t_end must be a positive number of seconds, got {t_end!r}")
    if not (isinstance(output_dt, (int, float)) and 0 < output_dt <= t_end):
        raise InputError(f"output_dt must be in (0, t_end = {t_end}] s, got {output_dt!r}")


def _schedule(model, excitations, external, t_end):
    """The inputs' Schedule on [0, t_end] from excitations (dict, signals or a file path) and external
    moments, checked; its source (file) and the muscles that got no excitation."""
    source = getattr(excitations, "source", None)
    if isinstance(excitations, (str, bytes)) or hasattr(excitations, "__fspath__"):
        from .io.excitations import read_excitations
        excitations = read_excitations(excitations, model)
        source = excitations.source
    else:
        from .io.excitations import excitations_from_data, is_table
        if is_table(excitations):           # a DataFrame or {"time": t, muscle: values}
            excitations = excitations_from_data(excitations, model)
            source = excitations.source
    signals, missing = _input_signals(model, getattr(excitations, "signals", excitations), external, source)
    _check_excitation_bounds(model, signals, t_end)
    return Schedule.build(signals, t_end), source, missing


def _check_excitation_bounds(model, signals, t_end):
    for name, s in zip(model.muscle_names, signals):
        lo, hi = s.range_on(0.0, t_end)
        if lo < -1e-12 or hi > 1.0 + 1e-12:
            raise InputError(f"excitation of {name} must stay in [0, 1]; it reaches [{lo:.4g}, {hi:.4g}] on "
                             f"[0, {t_end:g}] s")


def _output_times(t_end, output_dt):
    n = int(round(t_end / output_dt))
    if abs(n * output_dt - t_end) > 1e-9 * max(1.0, t_end):
        times = np.append(np.arange(n + 1) * output_dt, t_end)
        times = times[times <= t_end + 1e-12]
        return np.unique(times)
    return np.linspace(0.0, t_end, n + 1)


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
    for key, value in (initial or {}).items():
        i = model.states.index(key, "state")
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise InputError(f"initial value of {key}: expected a number (SI units), got {value!r}") from None
        if not math.isfinite(v):
            raise InputError(f"initial value of {key}: must be finite, got {v}")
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
    q, qd = x0[:nq], x0[nq:2 * nq]
    for k, m in enumerate(model.muscles):
        n_act = len(m.activation.states)
        if n_act and i not in given:
            x0[i] = u0[k]
        a = float(m.activation.effective(x0[i])) if n_act else float(u0[k])
        j = i + n_act
        if m.formulation.states and j not in given:
            x0[j:j + len(m.formulation.states)] = _equilibrium(model, m, a, q, qd, p)
        i += len(m.states)
    return x0


def _equilibrium(model, m, a, q, qd, p):
    """Muscle states at static equilibrium: solve tendon force = fiber force along the tendon."""
    from scipy.optimize import brentq

    from .muscle.musculotendon import MIN_PROJECTION
    from .system import EQUILIBRIUM_GRID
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
            res = lambda x: float(f.residual(x, a, l_MT, v_MT, p_dm))
            x_eq = brentq(res, lo, hi, xtol=1e-14, rtol=1e-14)
    return np.array(f.state_from_projection(x_eq, l_MT, p_dm)).ravel()


# ------------------------------------------------------------------------------------------------
def _input_function(sys):
    """u(t) from segment coefficients: coef (n_u*5 + 1,) = [c per input..., t_start]."""
    t = ca.SX.sym("t")
    c = ca.SX.sym("c", sys.n_u * N_COEF + 1)
    u = ca.vertcat(*[segment_value([c[i * N_COEF + k] for k in range(N_COEF)], t - c[-1]) for i in range(sys.n_u)])
    return t, c, u


def _cache(sys):
    if not hasattr(sys, "_integrators"):
        sys._integrators = OrderedDict()
    return sys._integrators


def _remember(cache, key, value, size=16):
    cache[key] = value
    while len(cache) > size:
        cache.popitem(last=False)
    return value


def _adaptive(sys, strategy, grid, schedule, x0, p):
    key = ("cvodes", strategy, grid.size, float(grid[0]), float(grid[-1]), hash(grid.tobytes()))
    cache = _cache(sys)
    F = cache.get(key)
    if F is None:
        t, c, u = _input_function(sys)
        x = ca.SX.sym("x", sys.n_x)
        p_s = ca.SX.sym("p", sys.n_p)
        ode = sys.rhs(t, x, u, p_s)
        dae = {"t": t, "x": x, "u": c, "p": p_s, "ode": ode}
        opts = {"reltol": strategy.rtol, "abstol": strategy.atol, "linear_multistep_method": strategy.method,
                "max_num_steps": strategy.max_steps, "print_stats": False}
        if strategy.jit:
            opts.update(jit=True, compiler="shell", jit_options={"flags": ["-O2"], "verbose": False})
        try:
            if strategy.jit:       # CasADi writes its jit sources into the working directory: use a scratch one
                import tempfile
                here = os.getcwd()
                os.chdir(tempfile.mkdtemp(prefix="myodyn-jit-"))   # CasADi removes its files when done
                try:
                    F = ca.integrator("forward", "cvodes", dae, float(grid[0]), grid[1:], opts)
                finally:
                    os.chdir(here)
            else:
                F = ca.integrator("forward", "cvodes", dae, float(grid[0]), grid[1:], opts)
            _remember(cache, key, F)
        except RuntimeError as e:
            if strategy.jit:
                raise SolverError(f"jit=True needs a working C compiler (gcc or cc) on the PATH: "
                                  f"{str(e).splitlines()[-1]}") from None
            raise
    k = schedule.interval_of(grid[:-1])
    coef = np.hstack([schedule.coef[k].reshape(k.size, -1), schedule.breaks[k][:, None]]).T
    try:
        out = F(x0=x0, p=p, u=coef)
    except RuntimeError as e:
        raise SolverError(f"CVODES failed: {str(e).splitlines()[-1]}") from None
    X = np.hstack([x0[:, None], out["xf"].full()])
    return X, F.stats()


def _compiled_rosenbrock(sys):
    """The system's compiled Rosenbrock driver, built (code generation + C compiler) on first use."""
    from . import native as _native
    cache = _cache(sys)
    native = cache.get("rosenbrock")
    if native is None:
        t, c, u = _input_function(sys)
        x = ca.SX.sym("x", sys.n_x)
        p_s = ca.SX.sym("p", sys.n_p)
        rhs = ca.Function("rhs_c", [t, x, c, p_s], [sys.rhs(t, x, u, p_s)])
        held = None
        if sys.held is not None:
            rhs_held, values = sys.held
            h = ca.SX.sym("h", rhs_held.size1_in(4))
            held = (ca.Function("rhs_held_c", [t, x, c, p_s, h], [rhs_held(t, x, u, p_s, h)]), values)
        # with ellipsoid wraps (held results) the outputs too: CasADi's virtual machine takes ~10 ms per sample
        native = cache["rosenbrock"] = _native.CompiledRosenbrock(rhs, sys.n_x, c.shape[0], held,
                                                                  sys.outputs if held is not None else None)
    return native


def _segments(schedule, t_end):
    """Segment boundaries (n_seg + 1,) and coefficients (n_seg, n_u*5 + 1) for the C drivers."""
    seg_t = np.append(schedule.breaks, t_end)
    return seg_t, np.hstack([schedule.coef.reshape(schedule.breaks.size, -1), schedule.breaks[:, None]])


def _rosenbrock(sys, strategy, t_end, times, schedule, x0, p):
    native = _compiled_rosenbrock(sys)
    seg_t, seg_c = _segments(schedule, t_end)
    stops = np.append(schedule.jumps(), t_end)
    return native.integrate(x0, p, seg_t, seg_c, stops, times, strategy.rtol, strategy.atol,
                            h0=strategy.initial_step, max_step=strategy.max_step, max_steps=strategy.max_steps)


def _rk4(sys, strategy, t_end, schedule, x0, p):
    n = int(round(t_end / strategy.step))
    if n < 1 or abs(n * strategy.step - t_end) > 1e-9 * max(1.0, t_end):
        raise InputError(f"RK4: t_end ({t_end} s) must be a whole number of steps ({strategy.step} s)")
    key = ("rk4", n)
    cache = _cache(sys)
    F = cache.get(key)
    if F is None:
        x = ca.SX.sym("x", sys.n_x)
        h = ca.SX.sym("h")
        t0 = ca.SX.sym("t0")
        u1, u2, u3 = (ca.SX.sym(f"u{i}", sys.n_u) for i in range(3))
        p_s = ca.SX.sym("p", sys.n_p)
        k1 = sys.rhs(t0, x, u1, p_s)
        k2 = sys.rhs(t0 + h / 2, x + h / 2 * k1, u2, p_s)
        k3 = sys.rhs(t0 + h / 2, x + h / 2 * k2, u2, p_s)
        k4 = sys.rhs(t0 + h, x + h * k3, u3, p_s)
        step = ca.Function("rk4_step", [x, ca.vertcat(t0, u1, u2, u3), h, p_s],
                           [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
        F = _remember(cache, key, step.mapaccum("rk4", n, [0], [0]))
    h = strategy.step
    ts = np.arange(n) * h
    # a step sees the inputs of its own interval: left limits at its later stage times
    U = np.vstack([ts[None, :], schedule(ts), schedule(ts + h / 2, left=True), schedule(ts + h, left=True)])
    X = F(x0, U, h, p).full()
    return np.hstack([x0[:, None], X]), {"steps": n}


def default_integrator(rtol=1e-6, atol=1e-8):
    """The compiled :class:`Rosenbrock` where a C compiler is found (the fastest), else CVODES
    (:class:`Adaptive`); the environment variable ``MYODYN_INTEGRATOR=cvodes`` forces CVODES."""
    from .native import compiler
    if os.environ.get("MYODYN_INTEGRATOR", "").lower() != "cvodes" and compiler() is not None:
        return Rosenbrock(rtol=rtol, atol=atol)
    return Adaptive(rtol=rtol, atol=atol)


def _with_note(result, note):
    from dataclasses import replace
    result.report = replace(result.report, message=f"{result.report.message}; {note}")
    return result


def simulate(model, excitations=None, t_end=1.0, initial=None, output_dt=0.001, *, integrator=None,
             rtol=None, atol=None, external=None, parameters=None, initial_states=None, progress=None) -> Result:
    """Integrate the model from an initial state under excitations.

    ``excitations``: {muscle name or /forceset/NAME: number or signal} (missing muscles get 0),
    a file path (CSV, .sto), a pandas DataFrame (a ``time`` column or a time index, one column per
    muscle), a dict of arrays with a time vector ({"time": t, "flexor": values, ...}), or the result
    of :func:`myodyn.io.read_excitations`; samples are interpolated linearly, held past the ends. ``initial``: see :func:`initial_state`.
    ``integrator``: :class:`Rosenbrock` (default where a C compiler exists), :class:`Adaptive`
    (CVODES; the default otherwise) or :class:`RK4`; ``rtol``/``atol`` set the default's tolerances.
    ``external``: {coordinate: signal} external moments, N m. ``parameters``: {name: value}
    overrides of the parameter vector (no recompilation). ``initial_states``: an OpenSim states
    file (.sto) or :func:`myodyn.io.states.read_initial_states`' result, its row at t = 0 used as
    ForwardTool uses it; ``initial`` entries override it; the report says where each state came
    from. ``progress`` (:mod:`myodyn.progress`; default: lines on stderr): a line when the model's C
    code compiles (the first run of a model: its size and the expected time) and when it is done.
    Returns a :class:`Result` sampled every ``output_dt`` s on [0, t_end].
    """
    from . import progress as _progress
    with _progress.using(progress):
        return _simulate(model, excitations, t_end, initial, output_dt, integrator, rtol, atol, external, parameters,
                         initial_states)


def _simulate(model, excitations, t_end, initial, output_dt, integrator, rtol, atol, external, parameters,
              initial_states):
    _check_times(t_end, output_dt)
    states_note = None
    if initial_states is not None:             # an OpenSim states file: given states as given, the rest by rule
        from .io.states import InitialStates, provenance, read_initial_states
        states = initial_states if isinstance(initial_states, InitialStates) else read_initial_states(initial_states, model)
        states_note = provenance(model, states, initial)
        initial = {**states.values, **(initial or {})}
    defaulted = integrator is None
    if defaulted:
        integrator = default_integrator(1e-6 if rtol is None else rtol, 1e-8 if atol is None else atol)
    elif rtol is not None or atol is not None:
        raise InputError("give rtol/atol either in the integrator object or as arguments, not both")
    sys = model.system
    schedule, source, missing = _schedule(model, excitations, external, t_end)
    p = model.parameter_vector(parameters)
    u0 = schedule(0.0)[: model.n_excitations, 0]
    x0 = initial_state(model, initial, u0, p)
    times = _output_times(t_end, output_dt)

    if isinstance(integrator, Rosenbrock) or (isinstance(integrator, RK4) and integrator.compiled):
        try:                          # compile before the clock starts (the report times integration)
            _compiled_rosenbrock(sys)
        except SolverError:
            pass                      # reported below, where the fallback is decided
    wall0 = _time.perf_counter()
    if isinstance(integrator, Adaptive):
        # CVODES restarts at every jump of an input (a step, a pulse edge); kinks it resolves itself
        edges = np.concatenate([[0.0], schedule.jumps(), [t_end]])
        X = np.zeros((sys.n_x, times.size))
        stats, x_start = {}, x0
        for a, b in zip(edges[:-1], edges[1:]):
            inside = (times >= a) & (times <= b)
            grid = np.unique(np.concatenate([[a, b], times[inside], schedule.breaks[(schedule.breaks > a) & (schedule.breaks < b)]]))
            Xp, st = _adaptive(sys, integrator, grid, schedule, x_start, p)
            X[:, inside] = Xp[:, np.searchsorted(grid, times[inside])]
            x_start = Xp[:, -1]
            for k, v in dict(st).items():
                if isinstance(v, (int, float)) and k.startswith("n"):
                    stats[k] = stats.get(k, 0) + v
        stats["restarts"] = edges.size - 2
    elif isinstance(integrator, Rosenbrock):
        try:
            X, stats = _rosenbrock(sys, integrator, t_end, times, schedule, x0, p)
        except SolverError as e:
            if not defaulted or "compil" not in str(e):
                raise
            # the default could not be built here (no working compiler): CVODES instead, and say so
            fallback = Adaptive(rtol=integrator.rtol, atol=integrator.atol)
            result = _with_note(simulate(model, excitations, t_end, initial, output_dt, integrator=fallback,
                                         external=external, parameters=parameters),
                                f"compiled Rosenbrock unavailable ({str(e)[:120]}); used CVODES")
            return _with_note(result, states_note) if states_note else result
    elif isinstance(integrator, RK4):
        n = int(round(t_end / integrator.step))
        if n < 1 or abs(n * integrator.step - t_end) > 1e-9 * max(1.0, t_end):
            raise InputError(f"RK4: t_end ({t_end} s) must be a whole number of steps ({integrator.step} s)")
        idx = np.round(times / integrator.step).astype(int)
        if np.any(np.abs(idx * integrator.step - times) > 1e-9):
            raise InputError(f"RK4: output_dt ({output_dt} s) must be a multiple of the step ({integrator.step} s)")
        from .native import compiler
        native = integrator.compiled if integrator.compiled is not None else compiler() is not None
        if native:
            seg_t, seg_c = _segments(schedule, t_end)
            X, stats = _compiled_rosenbrock(sys).rk4(x0, p, seg_t, seg_c, times, integrator.step)
        else:
            X, stats = _rk4(sys, integrator, t_end, schedule, x0, p)
            X = X[:, idx]
    else:
        raise InputError(f"integrator must be myodyn.Adaptive(...), myodyn.Rosenbrock(...) or myodyn.RK4(...), "
                         f"got {integrator!r}")
    wall = _time.perf_counter() - wall0

    U = schedule(times)
    key = ("outputs", times.size)
    cache = _cache(sys)
    native = cache.get("rosenbrock")
    native_out = native is not None and native.outputs is not None
    if native_out:
        outputs = native.outputs
    else:
        outputs = cache.get(key) or _remember(cache, key, sys.outputs.map(times.size))
    ok = bool(np.all(np.isfinite(X)))
    messages = [f"no excitation given for {', '.join(missing)}: held at 0"] if missing else []
    if not ok:
        messages.append("non-finite values in the solution")
    report = SolverReport(success=ok, method=integrator.name, wall_time=wall,
                          message="; ".join(messages) or "integrated to t_end",
                          stats={k: v for k, v in dict(stats).items() if isinstance(v, (int, float, bool, str))})
    names = list(model.states.names) + list(model.inputs.names) + list(sys.output_names)
    data = lambda: np.vstack([X, U, np.asarray(outputs(times, X, U, p)[0] if native_out else  # noqa: E731
                                               outputs(times, X, U, p).full())]).T       # (evaluated on first use)
    result = Result(times, names, data, report, model=model, source=source)
    if states_note:
        result = _with_note(result, states_note)
    return result


# ------------------------------------------------------------------------------------------------
def initial_states(model, initial=None, excitation0=None, parameters=None):
    """x0 for many parameter vectors at once: ``parameters`` (n_case, n_p) -> X0 (n_case, n_x).

    The same rule as :func:`initial_state` (coordinates and given states shared by all cases,
    muscle states from static equilibrium per case), with the equilibrium's sign-change scan and
    Newton refinement evaluated for all cases in one mapped CasADi call. A case whose scan or
    Newton step is not clean is solved by :func:`initial_state` itself (so its error, e.g. no
    equilibrium, is raised there); returns (X0, errors) with errors {case index: message}.
    """
    from .muscle.musculotendon import MIN_PROJECTION
    from .system import EQUILIBRIUM_GRID
    P = np.atleast_2d(np.asarray(parameters, dtype=float))
    n_case = P.shape[0]
    sys = model.system
    # shared part (coordinates, speeds, given states, activations): the first case's rule
    nq = sys.n_q
    base = np.zeros(sys.n_x)
    for j, c in enumerate(model.skeleton.coordinates):
        base[j] = c.default_value
    given = set()
    for key, value in (initial or {}).items():
        i = model.states.index(key, "state")
        base[i] = float(value)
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
            f = _equilibrium_functions(sys, m.name)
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
                x_b, conv = _bracketed_roots(f["residual"], a, l_MT[redo], v_MT[redo], P[redo], g_lo[redo],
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


def _equilibrium_functions(sys, muscle):
    """The muscle's equilibrium helpers evaluated over many columns: compiled C where a compiler
    exists (:func:`myodyn.native.compiled_functions`, ~50x faster), else CasADi maps. Each takes
    inputs of shape (rows, n_col) or (rows,) and returns a list of (rows, n_col) arrays."""
    cache = _cache(sys)
    key = ("equilibrium", muscle)
    if key not in cache:
        f = sys.muscle_functions[muscle]
        fns = {k: getattr(f, k) for k in ("length", "speed", "residual", "newton", "state_from_projection")}
        try:
            from .native import compiled_functions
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


def _bracketed_roots(residual, a, l_MT, v_MT, P, lo, hi, r_lo, r_hi, xtol=1e-14, max_iter=200):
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


@dataclass
class BatchResult:
    """States of many simulations on one time grid.

    ``time`` (n_t,) s; ``states`` (n_case, n_t, n_x) in ``names`` order (the model's states);
    ``status`` (n_case,) "ok" or the reason the case failed; ``stats`` (n_case, 5): steps,
    rejected steps, f evaluations, jacobians, the last time reached (s); ``wall_time`` s.
    """

    time: np.ndarray
    names: tuple
    states: np.ndarray
    status: list
    stats: np.ndarray
    wall_time: float

    def column(self, name, model=None):
        """(n_case, n_t) of one state, by full or short name (with ``model``)."""
        key = model.states.aliases.get(name, name) if model is not None else name
        return self.states[:, :, self.names.index(key)]


def simulate_batch(model, excitations=None, t_end=1.0, initial=None, output_dt=0.001, *, parameters=None,
                   integrator=None, threads=1, external=None) -> BatchResult:
    """Many forward simulations of one model under the same excitations, one C call.

    ``parameters``: (n_case, n_p) parameter vectors, or a list of {name: value} overrides.
    Initial states per case as :func:`simulate` (equilibrium for each parameter vector,
    :func:`initial_states`). ``integrator``: a :class:`Rosenbrock` (default, tolerances as
    :func:`simulate`'s default); ``threads``: how many threads share the cases. Each case gives
    the same states as ``simulate(model, ..., parameters=...)`` with the same integrator.
    """
    integrator = Rosenbrock() if integrator is None else integrator
    if not isinstance(integrator, Rosenbrock):
        raise InputError(f"simulate_batch runs the compiled Rosenbrock integrator only, got {integrator!r}")
    _check_times(t_end, output_dt)
    if parameters is None:
        P = model.parameter_values[None, :]
    elif isinstance(parameters, (list, tuple)) and (not parameters or isinstance(parameters[0], dict)):
        P = np.array([model.parameter_vector(d) for d in parameters]).reshape(-1, len(model.parameters))
    else:
        P = np.atleast_2d(np.asarray(parameters, dtype=float))
    if P.shape[1] != len(model.parameters):
        raise InputError(f"parameters: expected (n_case, {len(model.parameters)}) values, got {P.shape}")
    sys = model.system
    schedule, source, _ = _schedule(model, excitations, external, t_end)
    u0 = schedule(0.0)[: model.n_excitations, 0]
    X0, errors = initial_states(model, initial, u0, P)
    times = _output_times(t_end, output_dt)
    native = _compiled_rosenbrock(sys)
    seg_t, seg_c = _segments(schedule, t_end)
    stops = np.append(schedule.jumps(), t_end)
    good = np.array([c not in errors for c in range(P.shape[0])], dtype=bool)
    states = np.full((P.shape[0], times.size, sys.n_x), np.nan)
    stats = np.zeros((P.shape[0], 5))
    code = np.zeros(P.shape[0], dtype=int)
    wall0 = _time.perf_counter()
    if good.any():
        Xg, code_g, stats_g = native.integrate_batch(X0[good], P[good], seg_t, seg_c, stops, times, integrator.rtol,
                                                     integrator.atol, h0=integrator.initial_step,
                                                     max_step=integrator.max_step, max_steps=integrator.max_steps,
                                                     threads=threads)
        states[good], code[good], stats[good] = Xg, code_g, stats_g
    wall = _time.perf_counter() - wall0
    from .native import STATUS_MESSAGES
    status = []
    for c in range(P.shape[0]):
        if c in errors:
            status.append(errors[c])
        elif code[c]:
            status.append(f"Rosenbrock integration stopped at t = {stats[c, 4]:.6g} s: "
                          f"{STATUS_MESSAGES.get(int(code[c]), int(code[c]))}")
        elif not np.all(np.isfinite(states[c])):
            status.append("non-finite values in the solution")
        else:
            status.append("ok")
    return BatchResult(times, tuple(model.states.names), states, status, stats, wall)

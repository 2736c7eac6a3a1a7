"""Forward dynamics: excitations in, motion out.

Integration runs inside compiled CasADi code: CVODES (adaptive BDF or Adams, error-controlled
by ``rtol``/``atol``, stiff-capable) or a fixed-step classical Runge-Kutta (RK4, the course's
method) unrolled with ``mapaccum``. Inputs enter as piecewise segment coefficients
(:mod:`myodyn.inputs`), so no Python runs per step.
"""
from __future__ import annotations

import math
import os
import tempfile
import time as _time
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from . import progress as _progress
from . import validate
from .cache import remember, system_cache
from .compiled import (compiled_rosenbrock, compiled_rosenbrock_if_built, evaluate_outputs, input_function,
                       rosenbrock_built)
from .errors import InputError, SolverError
from .initial import check_start, initial_state, initial_states
from .io.states import InitialStates, provenance, read_initial_states
from .native import METHODS, STATS_LEN, STATUS_MESSAGES, compiler, method_ran
from .results import Result, SolverReport
from .schedule import check_times, input_schedule, output_times, segments
from .tolerances import DEFAULT_ATOL, DEFAULT_RTOL


@dataclass(frozen=True)
class Adaptive:
    """CVODES with error control. ``method``: "bdf" (stiff, default) or "adams".

    ``jit=True`` compiles the system's functions to machine code with the C compiler on the
    PATH (CasADi's "shell" compiler, gcc or cc) the first time an integrator is built, about
    0.5 s; integration is then about 1.5x faster.
    """

    rtol: float = DEFAULT_RTOL
    atol: float = DEFAULT_ATOL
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


#: Rosenbrock(build=...): compile the model's library now, or in the background (CVODES meanwhile)
BUILDS = ("wait", "background")
#: CVODES stands in for the compiled Rosenbrock while its library builds at this factor times its rtol and atol:
#: its error (WRMS norm, BDF) is then 0.2-3.5x the Rosenbrock's (max norm) at rtol 1e-6, atol 1e-8 and 0.25-1x at
#: 1e-4, 1e-6 (max angle error against a Rosenbrock at 1e-11, 1 s of constant excitations, elbow Millard and
#: Thelen, arm2dof Millard, rigid tendon and DeGroote); at the same tolerances it was 10-70x less accurate
CVODES_TOLERANCE = 0.01
#: CVODES stands in only for models whose right-hand side takes at most this long (CPU s, the Python call included)
#: in CasADi's virtual machine: measured 0.36-0.53 ms for the elbow and arm2dof models (CVODES' first call there
#: 0.4-1.1 s), 11.5 ms for arm26 with its ellipsoid wraps (CVODES 60 s for 0.2 s of motion, the compiler 21-60 s)
STAND_IN_RHS_LIMIT = 3e-3


@dataclass(frozen=True)
class Rosenbrock:
    """The compiled integrators. Adaptive fourth-order Rosenbrock method (Shampine 1982 coefficients, embedded order 3),
    L-stable enough for the stiff tendon dynamics, run entirely in C: the model is generated as
    C code and compiled once with the system's C compiler (cached on disk). Error control on
    max_i |err_i| / (atol + rtol |x_i|). Steps end on input jumps; kinks are left to the error
    control; outputs between steps are cubic Hermite interpolants (error of the method's order).

    ``method``: ``"auto"`` (default): the explicit Dormand-Prince 5(4) method in the same library
    (:mod:`myodyn.native`, ``explicit.c``: six evaluations of f per step, no Jacobian, no LU; steps also end
    on the inputs' segment boundaries; 0.3 times the tolerances, its error estimate seeing less of a kink),
    handing over to the Rosenbrock method for the rest of the integration where it finds the problem stiff
    (its steps held by its stability: Hairer's test); ``"rosenbrock"``: the Rosenbrock method throughout;
    ``"dopri5"``: the explicit method only (a SolverError where it finds the problem stiff). The report's
    ``method`` says which ran: ``dopri5``, ``rosenbrock4`` or ``dopri5+rosenbrock4`` (stats
    ``switched_at``, s). Measured at the default tolerances (2 s, the excitation files of
    benchmarks/vs_opensim.py): the rigid-tendon models and the elbow1dof models stay explicit (the rigid
    tendons' integration 2-4x cheaper), the arm2dof models with muscle states mostly hand over within the
    first 0.5 s. Below rtol :data:`EXPLICIT_MIN_RTOL` and on a model whose muscle paths wrap, ``"auto"`` is
    the Rosenbrock method throughout (:func:`compiled_method`).

    ``build``: what a call does when the model's library is not compiled yet: ``"wait"`` (compile it
    now, the call waits) or ``"background"`` (compile it in a background process and integrate this
    call with CVODES, :class:`Adaptive` at :data:`CVODES_TOLERANCE` times ``rtol`` and ``atol``; the
    report says so; later calls use the library once it is built). The default integrator
    (:func:`default_integrator`) builds in the background.
    """

    rtol: float = DEFAULT_RTOL
    atol: float = DEFAULT_ATOL
    max_step: float = math.inf       # s
    initial_step: float = 1e-4       # s
    max_steps: int = 10_000_000
    build: str = "wait"
    method: str = "auto"

    def __post_init__(self):
        if not (0 < self.rtol < 1 and self.atol > 0):
            raise InputError(f"Rosenbrock: need 0 < rtol < 1 and atol > 0, got rtol={self.rtol}, atol={self.atol}")
        if self.method not in METHODS:
            raise InputError(f"Rosenbrock: method must be one of {', '.join(map(repr, METHODS))}, got {self.method!r}")
        if not self.max_step > 0:
            raise InputError(f"Rosenbrock: max_step must be > 0 s, got {self.max_step}")
        if self.build not in BUILDS:
            raise InputError(f"Rosenbrock: build must be one of {', '.join(map(repr, BUILDS))}, got {self.build!r}")

    @property
    def name(self):
        return "rosenbrock4"


def integrate_cvodes(sys, strategy, t_end, times, schedule, x0, p):
    """States (n_x, n_t) at ``times`` and summed CVODES stats: ``sys`` (any object with ``rhs(t, x, u, p)``,
    n_x, n_u, n_p) integrated by the :class:`Adaptive` ``strategy`` from x0 at t = 0 to ``t_end`` under the
    input ``schedule``. CVODES restarts at every jump of an input (a step, a pulse edge); kinks it resolves
    itself."""
    edges = np.concatenate([[0.0], schedule.jumps(), [t_end]])
    X = np.zeros((sys.n_x, times.size))
    stats, x_start = {}, x0
    for a, b in zip(edges[:-1], edges[1:]):
        inside = (times >= a) & (times <= b)
        grid = np.unique(np.concatenate([[a, b], times[inside], schedule.breaks[(schedule.breaks > a) & (schedule.breaks < b)]]))
        Xp, st = _cvodes_piece(sys, strategy, grid, schedule, x_start, p)
        X[:, inside] = Xp[:, np.searchsorted(grid, times[inside])]
        x_start = Xp[:, -1]
        for k, v in dict(st).items():
            if isinstance(v, (int, float)) and k.startswith("n"):
                stats[k] = stats.get(k, 0) + v
    stats["restarts"] = edges.size - 2
    return X, stats


def _cvodes_piece(sys, strategy, grid, schedule, x0, p):
    """States (n_x, grid.size) on ``grid`` (no input jump inside) by one built CVODES integrator (cached)."""
    key = ("cvodes", strategy, grid.size, float(grid[0]), float(grid[-1]), hash(grid.tobytes()))
    cache = system_cache(sys)
    F = cache.get(key)
    if F is None:
        t, c, u = input_function(sys)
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
                here = os.getcwd()
                os.chdir(tempfile.mkdtemp(prefix="myodyn-jit-"))   # CasADi removes its files when done
                try:
                    F = ca.integrator("forward", "cvodes", dae, float(grid[0]), grid[1:], opts)
                finally:
                    os.chdir(here)
            else:
                F = ca.integrator("forward", "cvodes", dae, float(grid[0]), grid[1:], opts)
            remember(cache, key, F)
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


#: Rosenbrock(method="auto") runs the explicit method from this rtol up (the defaults and up to 10x tighter); below,
#: the Rosenbrock method throughout, whose error follows the tolerance more closely where f has kinks in the state:
#: at rtol = atol = 1e-10 on the Thelen elbow (1 s, steps.csv) 1.4e-9 from a tight reference, the explicit
#: method (at its 0.3 x the tolerances) 3.7e-8
EXPLICIT_MIN_RTOL = 1e-7


def compiled_method(sys, strategy) -> str:
    """The compiled driver's method (:data:`myodyn.native.METHODS`) for the :class:`Rosenbrock` ``strategy`` on
    ``sys``: its ``method``, except that ``"auto"`` is the Rosenbrock method throughout below
    :data:`EXPLICIT_MIN_RTOL` and on a system whose muscle paths wrap (``sys.wrapped``): there the explicit
    method's error estimate misses the jumps of the wrapped lengths (measured on arm26 at the default
    tolerances, 1 s: 1.56 deg from OpenSim's accuracy-1e-8 answer in the co-contraction case and 0.088 deg in
    the steps case, against 2.4e-4 and 3.2e-4 deg with the Rosenbrock method)."""
    if strategy.method == "auto" and (getattr(sys, "wrapped", False) or strategy.rtol < EXPLICIT_MIN_RTOL):
        return "rosenbrock"
    return strategy.method


def _rosenbrock(sys, strategy, t_end, times, schedule, x0, p):
    native = compiled_rosenbrock(sys)
    seg_t, seg_c = segments(schedule, t_end)
    stops = np.append(schedule.jumps(), t_end)
    return native.integrate(x0, p, seg_t, seg_c, stops, times, strategy.rtol, strategy.atol,
                            h0=strategy.initial_step, max_step=strategy.max_step, max_steps=strategy.max_steps,
                            method=compiled_method(sys, strategy))


def _rk4(sys, strategy, t_end, schedule, x0, p):
    n = int(round(t_end / strategy.step))
    if n < 1 or abs(n * strategy.step - t_end) > 1e-9 * max(1.0, t_end):
        raise InputError(f"RK4: t_end ({t_end} s) must be a whole number of steps ({strategy.step} s)")
    key = ("rk4", n)
    cache = system_cache(sys)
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
        F = remember(cache, key, step.mapaccum("rk4", n, [0], [0]))
    h = strategy.step
    ts = np.arange(n) * h
    # a step sees the inputs of its own interval: left limits at its later stage times
    U = np.vstack([ts[None, :], schedule(ts), schedule(ts + h / 2, left=True), schedule(ts + h, left=True)])
    X = F(x0, U, h, p).full()
    return np.hstack([x0[:, None], X]), {"steps": n}


#: a result is flagged failed when an activation exceeds 1 + ACTIVATION_SLACK (activation dynamics keep it at
#: most 1 under excitations in [0, 1]: beyond, an integrator has gone unstable; below a_min a first-order
#: activation state may fall on, as OpenSim's does, while the muscle uses a_min), a
#: normalised tendon force falls below -ACTIVATION_SLACK, a fiber length is not > 0 m, or a coordinate goes more
#: than COORDINATE_SLACK rad (a full turn) beyond its range (RK4 past its stability limit on the elbow at
#: h = 0.05 s: 2e12 deg; on the Millard arm2dof at h = 0.01 s, "ok" before, fiber lengths down to -3.9 m)
ACTIVATION_SLACK = 0.01
COORDINATE_SLACK = 2 * math.pi


def state_violations(model, times, X) -> list[str]:
    """What is wrong with the states X (n_x, n_t) at ``times`` (s): non-finite values, or states
    outside their physical bounds (see :data:`ACTIVATION_SLACK`), each with the first time it
    happens and the worst value; [] when nothing is."""
    out = []
    names = model.states.names
    bad = ~np.isfinite(X)
    if bad.any():
        i, k = np.argwhere(bad)[np.argmin(np.argwhere(bad)[:, 1])]
        out.append(f"non-finite values in the solution (first {names[i]} at t = {times[k]:.6g} s)")
    nq = len(model.skeleton.coordinates)
    with np.errstate(invalid="ignore"):
        for i, name in enumerate(names):
            x = X[i]
            kind = name.rsplit("/", 1)[-1]
            if i < nq:
                lo, hi = model.skeleton.coordinates[i].range
                wrong, what = (x < lo - COORDINATE_SLACK) | (x > hi + COORDINATE_SLACK), \
                    f"more than a full turn outside its range [{math.degrees(lo):.4g}, {math.degrees(hi):.4g}] deg"
                scale = 180.0 / math.pi
            elif kind == "activation":     # below a_min a first-order state may fall on (OpenSim's rule), not above 1
                wrong, what, scale = x > 1 + ACTIVATION_SLACK, "above 1", 1.0
            elif kind == "fiber_length":
                wrong, what, scale = x <= 0, "not > 0 m", 1.0
            elif kind == "normalized_tendon_force":
                wrong, what, scale = x < -ACTIVATION_SLACK, "negative", 1.0
            else:
                continue
            if wrong.any():
                k = int(np.argmax(wrong))
                worst = x[wrong][np.argmax(np.abs(x[wrong]))]
                unit = " deg" if i < nq else ""
                out.append(f"{name} {what} from t = {times[k]:.6g} s (reaching {worst * scale:.6g}{unit})")
    if len(out) > 3:
        out = out[:3] + [f"and {len(out) - 3} more states"]
    return out + ["the result is not to be trusted"] if out else []


def _derived(sys, times, X, schedule, p, out):
    """The inputs and outputs columns of a result, the schedule's values and the outputs, written into ``out``
    (n_t, n_u + n_y), a view of the result's table (no intermediate copies: for 2001 samples of arm2dof's
    112 columns, the stacking and transposing took twice as long as the compiled outputs themselves)."""
    U = schedule(times)
    out[:, :sys.n_u] = U.T
    evaluate_outputs(sys, times, X, U, p, out=out[:, sys.n_u:])


def default_integrator(rtol=DEFAULT_RTOL, atol=DEFAULT_ATOL):
    """The compiled :class:`Rosenbrock` where a C compiler is found (the fastest), built in the background
    on a model's first call (CVODES integrates meanwhile), else CVODES (:class:`Adaptive`). Environment:
    ``MYODYN_INTEGRATOR=cvodes`` forces CVODES; ``MYODYN_COMPILE=wait`` makes a first call wait for the
    compiler instead (``background``, the default, as said)."""
    if os.environ.get("MYODYN_INTEGRATOR", "").lower() != "cvodes" and compiler() is not None:
        build = os.environ.get("MYODYN_COMPILE", "background").strip().lower()
        if build not in BUILDS:
            raise InputError(f"MYODYN_COMPILE must be one of {', '.join(BUILDS)}, got {build!r}")
        return Rosenbrock(rtol=rtol, atol=atol, build=build)
    return Adaptive(rtol=rtol, atol=atol)


def _vm_rhs_seconds(sys):
    """CPU seconds of one right-hand side evaluation in CasADi's virtual machine, the Python call included
    (the median of 3, after one more; measured once per system, at zero states and inputs and the model's
    parameters: the virtual machine runs every instruction whatever the values)."""
    cache = system_cache(sys)
    if "vm_rhs_seconds" not in cache:
        args = [ca.DM(0.0), ca.DM.zeros(sys.n_x), ca.DM.zeros(sys.n_u), ca.DM(sys.model.parameter_values)]
        sys.rhs(*args)
        times = []
        for _ in range(3):
            t0 = _time.process_time()
            sys.rhs(*args)
            times.append(_time.process_time() - t0)
        cache["vm_rhs_seconds"] = sorted(times)[1]
    return cache["vm_rhs_seconds"]


def _stand_in(sys, integrator, defaulted):
    """(integrator, note): the :class:`Rosenbrock` ``integrator`` itself when its compiled library is built
    (or is built now: ``build="wait"``, or a model whose right-hand side takes over :data:`STAND_IN_RHS_LIMIT`
    in CasADi's virtual machine), else CVODES at :data:`CVODES_TOLERANCE` times its tolerances with a note
    for the report: while the library builds in the background, or when it cannot be built and the
    Rosenbrock was not asked for explicitly (the default, or ``build="background"``)."""
    fallback = Adaptive(rtol=integrator.rtol * CVODES_TOLERANCE, atol=integrator.atol * CVODES_TOLERANCE)
    tolerances = f"rtol {fallback.rtol:g}, atol {fallback.atol:g}"
    may_fall_back = defaulted or integrator.build == "background"
    try:
        if integrator.build == "background" and not rosenbrock_built(sys):
            seconds = _vm_rhs_seconds(sys)
            if seconds > STAND_IN_RHS_LIMIT:
                _progress.current()(f"one right-hand side takes {seconds * 1e3:.1f} ms in CasADi's virtual machine: "
                                    f"CVODES would take longer than the compiler, which runs now")
                integrator = replace(integrator, build="wait")
        if integrator.build == "background":
            native, why = compiled_rosenbrock_if_built(sys)
            if native is None:
                return fallback, f"{why} ({fallback.name}, {tolerances})"
        else:
            compiled_rosenbrock(sys)  # compile before the clock starts (the report times integration)
    except SolverError as e:
        if not may_fall_back or "compil" not in str(e):
            raise
        # the library cannot be built here (no working compiler): CVODES instead, and say so
        return fallback, f"compiled Rosenbrock unavailable ({str(e)[:120]}); used CVODES ({tolerances})"
    return integrator, None


def _with_note(result, note):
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
    with _progress.using(progress):
        return _simulate(model, excitations, t_end, initial, output_dt, integrator, rtol, atol, external, parameters,
                         initial_states)


def _simulate(model, excitations, t_end, initial, output_dt, integrator, rtol, atol, external, parameters,
              initial_states):
    check_times(t_end, output_dt)
    states_note = None
    if initial_states is not None:             # an OpenSim states file: given states as given, the rest by rule
        states = initial_states if isinstance(initial_states, InitialStates) else read_initial_states(initial_states, model)
        states_note = provenance(model, states, initial)
        initial = {**states.values, **(initial or {})}
    defaulted = integrator is None
    if defaulted:
        integrator = default_integrator(DEFAULT_RTOL if rtol is None else rtol, DEFAULT_ATOL if atol is None else atol)
    elif rtol is not None or atol is not None:
        raise InputError("give rtol/atol either in the integrator object or as arguments, not both")
    sys = model.system
    schedule, source, missing = input_schedule(model, excitations, external, t_end)
    p = model.parameter_vector(parameters)
    # compile before the clock starts (the report times integration; the library also solves the initial
    # equilibrium), or stand CVODES in for the Rosenbrock while it compiles in the background
    stand_in_note = None
    if isinstance(integrator, Rosenbrock):
        integrator, stand_in_note = _stand_in(sys, integrator, defaulted)
    elif isinstance(integrator, RK4) and integrator.compiled:
        compiled_rosenbrock(sys)
    u0 = schedule(0.0)[: model.n_excitations, 0]
    x0 = initial_state(model, initial, u0, p)
    check_start(model, x0, u0)
    times = output_times(t_end, output_dt)
    wall0 = _time.perf_counter()
    if isinstance(integrator, Adaptive):
        X, stats = integrate_cvodes(sys, integrator, t_end, times, schedule, x0, p)
    elif isinstance(integrator, Rosenbrock):
        X, stats = _rosenbrock(sys, integrator, t_end, times, schedule, x0, p)
    elif isinstance(integrator, RK4):
        n = int(round(t_end / integrator.step))
        if n < 1 or abs(n * integrator.step - t_end) > 1e-9 * max(1.0, t_end):
            raise InputError(f"RK4: t_end ({t_end} s) must be a whole number of steps ({integrator.step} s)")
        idx = np.round(times / integrator.step).astype(int)
        if np.any(np.abs(idx * integrator.step - times) > 1e-9):
            raise InputError(f"RK4: output_dt ({output_dt} s) must be a multiple of the step ({integrator.step} s)")
        native = integrator.compiled if integrator.compiled is not None else compiler() is not None
        if native:
            seg_t, seg_c = segments(schedule, t_end)
            X, stats = compiled_rosenbrock(sys).rk4(x0, p, seg_t, seg_c, times, integrator.step)
        else:
            X, stats = _rk4(sys, integrator, t_end, schedule, x0, p)
            X = X[:, idx]
    else:
        raise InputError(f"integrator must be myodyn.Adaptive(...), myodyn.Rosenbrock(...) or myodyn.RK4(...), "
                         f"got {integrator!r}")
    wall = _time.perf_counter() - wall0

    violations = state_violations(model, times, X)
    ok = not violations
    messages = [f"no excitation given for {', '.join(missing)}: held at 0"] if missing else []
    if violations and isinstance(integrator, RK4):
        violations[-1] += f" (RK4 step {integrator.step:g} s: try a smaller step, or an adaptive integrator)"
    messages += violations
    report = SolverReport(success=ok, method=stats.get("integrator", integrator.name), wall_time=wall,
                          message="; ".join(messages) or "integrated to t_end",
                          stats={k: v for k, v in dict(stats).items() if isinstance(v, (int, float, bool, str))})
    names = list(model.states.names) + list(model.inputs.names) + list(sys.output_names)
    # the inputs and outputs are evaluated when first read (reading a state does not evaluate them)
    result = Result(times, names, X.T, report, model=model, source=source, derived=lambda out: _derived(sys, times, X, schedule, p, out))
    for note in (stand_in_note, states_note):
        if note:
            result = _with_note(result, note)
    return result


@dataclass
class BatchResult:
    """States of many simulations on one time grid.

    ``time`` (n_t,) s; ``states`` (n_case, n_t, n_x) in ``names`` order (the model's states);
    ``status`` (n_case,) "ok" or the reason the case failed; ``stats`` (n_case, 7): steps,
    rejected steps, f evaluations, jacobians, the last time reached (s), explicit (Dormand-Prince) steps,
    the time the Rosenbrock method took over (s; -1: never); ``wall_time`` s.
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
    check_times(t_end, output_dt)
    if parameters is None:
        P = model.parameter_values[None, :]
    elif isinstance(parameters, (list, tuple)) and (not parameters or isinstance(parameters[0], dict)):
        P = np.array([model.parameter_vector(d) for d in parameters]).reshape(-1, len(model.parameters))
    else:
        P = np.atleast_2d(np.asarray(parameters, dtype=float))
    if P.ndim != 2 or P.shape[1] != len(model.parameters):
        raise InputError(f"parameters: expected (n_case, {len(model.parameters)}) values, got {P.shape}")
    for j, name in enumerate(model.parameters.names):     # each column by its quantity's rule (myodyn.validate)
        bad = np.nonzero(~validate.rule(name).allows(P[:, j]))[0]
        if bad.size:
            model.check_parameter(name, P[bad[0], j], f"parameters[{int(bad[0])}, {j}] ({name})")
    sys = model.system
    schedule, source, _ = input_schedule(model, excitations, external, t_end)
    u0 = schedule(0.0)[: model.n_excitations, 0]
    X0, errors = initial_states(model, initial, u0, P)
    check_start(model, X0[0], u0)
    times = output_times(t_end, output_dt)
    native = compiled_rosenbrock(sys)
    seg_t, seg_c = segments(schedule, t_end)
    stops = np.append(schedule.jumps(), t_end)
    good = np.array([c not in errors for c in range(P.shape[0])], dtype=bool)
    states = np.full((P.shape[0], times.size, sys.n_x), np.nan)
    stats = np.zeros((P.shape[0], STATS_LEN))
    code = np.zeros(P.shape[0], dtype=int)
    wall0 = _time.perf_counter()
    if good.any():
        Xg, code_g, stats_g = native.integrate_batch(X0[good], P[good], seg_t, seg_c, stops, times, integrator.rtol,
                                                     integrator.atol, h0=integrator.initial_step,
                                                     max_step=integrator.max_step, max_steps=integrator.max_steps,
                                                     threads=threads, method=compiled_method(sys, integrator))
        states[good], code[good], stats[good] = Xg, code_g, stats_g
    wall = _time.perf_counter() - wall0
    status = []
    for c in range(P.shape[0]):
        if c in errors:
            status.append(errors[c])
        elif code[c]:
            status.append(f"{method_ran(stats[c])} integration stopped at t = {stats[c, 4]:.6g} s: "
                          f"{STATUS_MESSAGES.get(int(code[c]), int(code[c]))}")
        else:
            status.append("; ".join(state_violations(model, times, states[c].T)) or "ok")
    return BatchResult(times, tuple(model.states.names), states, status, stats, wall)

"""What a system compiles once: the input function u(t) from segment coefficients that every
integrator evaluates inside compiled code (:func:`input_function`), and the compiled Rosenbrock
library (:func:`compiled_rosenbrock`, :mod:`myodyn.native`) with the functions it also holds (the
outputs, :func:`evaluate_outputs`; the initial muscle equilibrium, :mod:`myodyn.initial`). Kept in
the system's cache (:mod:`myodyn.cache`).
"""
from __future__ import annotations

import casadi as ca

from . import native as _native
from . import progress as _progress
from .cache import remember, system_cache
from .initial import equilibrium_function
from .inputs import N_COEF, segment_value


def input_function(sys):
    """u(t) from segment coefficients: coef (n_u*5 + 1,) = [c per input..., t_start]."""
    t = ca.SX.sym("t")
    c = ca.SX.sym("c", sys.n_u * N_COEF + 1)
    u = ca.vertcat(*[segment_value([c[i * N_COEF + k] for k in range(N_COEF)], t - c[-1]) for i in range(sys.n_u)])
    return t, c, u


def rosenbrock_library(sys) -> _native.Library:
    """The system's compiled Rosenbrock library (:class:`myodyn.native.Library`: its functions, cache key and
    file, built or not), made once per system; raises SolverError without a C compiler."""
    cache = system_cache(sys)
    library = cache.get("rosenbrock_library")
    if library is None:
        t, c, u = input_function(sys)
        x = ca.SX.sym("x", sys.n_x)
        p_s = ca.SX.sym("p", sys.n_p)
        rhs = ca.Function("rhs_c", [t, x, c, p_s], [sys.rhs(t, x, u, p_s)])
        held = None
        if sys.held is not None:
            rhs_held, values = sys.held
            h = ca.SX.sym("h", rhs_held.size1_in(4))
            held = (ca.Function("rhs_held_c", [t, x, c, p_s, h], [rhs_held(t, x, u, p_s, h)]), values)
        # the outputs compiled with the model: CasADi's virtual machine takes ~20 us per sample without
        # wraps (45 ms for 2001 samples of the Millard elbow), ~10 ms per sample with ellipsoid wraps
        # and the initial muscle equilibrium (myodyn.initial): ~20 CasADi calls per muscle otherwise
        eq = equilibrium_function(sys.model)
        library = cache["rosenbrock_library"] = _native.Library(rhs, sys.n_x, c.shape[0], held,
                                                                {"outputs": sys.outputs},
                                                                {"equilibrium": eq} if eq is not None else None)
    return library


def compiled_rosenbrock(sys):
    """The system's compiled Rosenbrock driver, built (code generation + C compiler) on first use; waits for a
    build of the same library in progress (a background build, in this process or another)."""
    cache = system_cache(sys)
    native = cache.get("rosenbrock")
    if native is None:
        library = rosenbrock_library(sys)
        native = cache["rosenbrock"] = _native.CompiledRosenbrock(library.rhs, library.n_x, library.n_c, library.held,
                                                                  library.functions, library.once, library=library)
    return native


def rosenbrock_built(sys) -> bool:
    """Whether the system's compiled Rosenbrock library is loaded or in the cache (no build is started)."""
    return system_cache(sys).get("rosenbrock") is not None or rosenbrock_library(sys).ready()


def compiled_rosenbrock_if_built(sys):
    """(driver, None) when the system's compiled Rosenbrock library is built (loaded on first use), else
    (None, why): a background build is started unless one is running (here or in another process) or an
    earlier build failed; ``why`` says which, for the caller's report (it integrates with CVODES meanwhile).
    Raises SolverError without a C compiler."""
    cache = system_cache(sys)
    if cache.get("rosenbrock") is not None:
        return cache["rosenbrock"], None
    library = rosenbrock_library(sys)
    if library.ready():
        native = compiled_rosenbrock(sys)
        build = _native.build.running_build(library)
        if build is not None and not build.announced_done:
            build.announced_done = True
            took = library.stats()
            _progress.current()(f"using the compiled library built in the background (code generation "
                                f"{took.get('codegen_s', float('nan')):.1f} s, compiler {took.get('compile_s', float('nan')):.1f} s)")
        return native, None
    error = library.error()
    if error is not None:
        return None, (f"CVODES: the compiled Rosenbrock library failed to build ({error.strip()[-200:]}; "
                      f"{library.folder / 'build.error'}: delete it to retry)")
    later = "; later calls use it once built"
    build = _native.build.running_build(library)
    if build is not None and build.running():
        return None, "CVODES while the compiled library builds in the background" + later
    if library.building():
        return None, "CVODES while the compiled library builds in the background (in another process)" + later
    build = library.start()
    _progress.current()(f"compiling the model for the Rosenbrock integrator in the background (pid {build.proc.pid}); "
                        f"this call integrates with CVODES meanwhile, later calls use the compiled library once it is "
                        f"built (cached in {library.folder})")
    return None, "CVODES while the compiled library builds in the background" + later


def evaluate_outputs(sys, times, X, U, p, out=None):
    """The system's outputs y (n_y, n_t) at times (n_t,) s, states X (n_x, n_t), inputs U (n_u, n_t) and
    parameters p (n_p,): one call of the compiled library when it is built (``compiled_rosenbrock``),
    else CasADi's map over the samples (its virtual machine, ~20 us per sample, cached per n_t). ``out``: an
    (n_t, n_y) float view with contiguous rows (e.g. columns of a result's table) to write them into; the
    return value is then its transpose."""
    native = system_cache(sys).get("rosenbrock")
    if native is not None:
        return native.functions["outputs"](times, X, U, p, out=None if out is None else [out])[0]
    key = ("outputs", times.size)
    cache = system_cache(sys)
    mapped = cache.get(key) or remember(cache, key, sys.outputs.map(times.size))
    y = mapped(times, X, U, p).full()
    if out is not None:
        out[...] = y.T
        return out.T
    return y

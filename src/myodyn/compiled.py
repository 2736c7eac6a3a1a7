"""What a system compiles once: the input function u(t) from segment coefficients that every
integrator evaluates inside compiled code (:func:`input_function`), and the compiled Rosenbrock
library (:func:`compiled_rosenbrock`, :mod:`myodyn.native`) with the functions it also holds (the
outputs, :func:`evaluate_outputs`; the initial muscle equilibrium, :mod:`myodyn.initial`). Kept in
the system's cache (:mod:`myodyn.cache`; ``system_cache`` and ``remember`` are re-exported here).
"""
from __future__ import annotations

import casadi as ca

from . import native as _native
from .cache import remember, system_cache
from .initial import equilibrium_function
from .inputs import N_COEF, segment_value


def input_function(sys):
    """u(t) from segment coefficients: coef (n_u*5 + 1,) = [c per input..., t_start]."""
    t = ca.SX.sym("t")
    c = ca.SX.sym("c", sys.n_u * N_COEF + 1)
    u = ca.vertcat(*[segment_value([c[i * N_COEF + k] for k in range(N_COEF)], t - c[-1]) for i in range(sys.n_u)])
    return t, c, u


def compiled_rosenbrock(sys):
    """The system's compiled Rosenbrock driver, built (code generation + C compiler) on first use."""
    cache = system_cache(sys)
    native = cache.get("rosenbrock")
    if native is None:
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
        native = cache["rosenbrock"] = _native.CompiledRosenbrock(rhs, sys.n_x, c.shape[0], held,
                                                                  {"outputs": sys.outputs},
                                                                  {"equilibrium": eq} if eq is not None else None)
    return native


def evaluate_outputs(sys, times, X, U, p):
    """The system's outputs y (n_y, n_t) at times (n_t,) s, states X (n_x, n_t), inputs U (n_u, n_t) and
    parameters p (n_p,): one call of the compiled library when it is built (``compiled_rosenbrock``),
    else CasADi's map over the samples (its virtual machine, ~20 us per sample, cached per n_t)."""
    native = system_cache(sys).get("rosenbrock")
    if native is not None:
        return native.functions["outputs"](times, X, U, p)[0]
    key = ("outputs", times.size)
    cache = system_cache(sys)
    mapped = cache.get(key) or remember(cache, key, sys.outputs.map(times.size))
    return mapped(times, X, U, p).full()

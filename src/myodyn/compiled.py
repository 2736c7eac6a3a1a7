"""What a system builds once and keeps: the per-system cache of integrators and compiled
functions (:func:`system_cache`, :func:`remember`), the input function u(t) from segment
coefficients that every integrator evaluates inside compiled code (:func:`input_function`), and
the compiled Rosenbrock library (:func:`compiled_rosenbrock`, :mod:`myodyn.native`).
"""
from __future__ import annotations

from collections import OrderedDict

import casadi as ca

from . import native as _native
from .inputs import N_COEF, segment_value


def input_function(sys):
    """u(t) from segment coefficients: coef (n_u*5 + 1,) = [c per input..., t_start]."""
    t = ca.SX.sym("t")
    c = ca.SX.sym("c", sys.n_u * N_COEF + 1)
    u = ca.vertcat(*[segment_value([c[i * N_COEF + k] for k in range(N_COEF)], t - c[-1]) for i in range(sys.n_u)])
    return t, c, u


def system_cache(sys):
    """The system's cache {key: built integrator or function} (an OrderedDict kept on the system)."""
    if not hasattr(sys, "_integrators"):
        sys._integrators = OrderedDict()
    return sys._integrators


def remember(cache, key, value, size=16):
    """Store ``value`` under ``key``, dropping the oldest entries past ``size``; returns ``value``."""
    cache[key] = value
    while len(cache) > size:
        cache.popitem(last=False)
    return value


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
        # with ellipsoid wraps (held results) the outputs too: CasADi's virtual machine takes ~10 ms per sample
        native = cache["rosenbrock"] = _native.CompiledRosenbrock(rhs, sys.n_x, c.shape[0], held,
                                                                  sys.outputs if held is not None else None)
    return native

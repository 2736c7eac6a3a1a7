"""Elementary math that works on floats, numpy arrays and CasADi symbols alike.

Physics functions call these instead of ``numpy`` or ``casadi`` directly, so one
implementation of each equation serves simulation, optimisation and plotting.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

_CASADI = (ca.SX, ca.MX, ca.DM)


def is_symbolic(*xs) -> bool:
    """True when any argument is a CasADi value (SX, MX or DM)."""
    return any(isinstance(x, _CASADI) for x in xs)


def _unary(np_f, ca_f):
    def f(x):
        return ca_f(x) if is_symbolic(x) else np_f(x)

    f.__name__ = np_f.__name__
    return f


exp = _unary(np.exp, ca.exp)
log = _unary(np.log, ca.log)
sqrt = _unary(np.sqrt, ca.sqrt)
sin = _unary(np.sin, ca.sin)
cos = _unary(np.cos, ca.cos)
tanh = _unary(np.tanh, ca.tanh)
sinh = _unary(np.sinh, ca.sinh)
asinh = _unary(np.arcsinh, ca.asinh)
asin = _unary(np.arcsin, ca.asin)
floor = _unary(np.floor, ca.floor)


def where(condition, if_true, if_false):
    """Elementwise ``condition ? if_true : if_false`` (CasADi ``if_else`` or ``numpy.where``)."""
    if is_symbolic(condition, if_true, if_false):
        return ca.if_else(condition, if_true, if_false)
    return np.where(condition, if_true, if_false)


def atan2(y, x):
    """The angle of (x, y), rad, in (-pi, pi]."""
    return ca.atan2(y, x) if is_symbolic(y, x) else np.arctan2(y, x)


def fmax(a, b):
    return ca.fmax(a, b) if is_symbolic(a, b) else np.fmax(a, b)


def fmin(a, b):
    return ca.fmin(a, b) if is_symbolic(a, b) else np.fmin(a, b)


def vcat(items):
    """Stack scalars into a column: CasADi ``vertcat`` for symbols, a numpy array otherwise."""
    items = list(items)
    if is_symbolic(*items):
        return ca.vertcat(*items)
    return np.array([np.asarray(i, dtype=float) for i in items], dtype=float)

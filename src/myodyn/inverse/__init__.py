"""Inverse problems: the motion is given, find what caused it.

:func:`inverse` is the single entry point: motion in (file, function or :class:`Motion`), then
inverse dynamics (net moments split by source), then a muscle distribution method:

* ``"static"`` / :class:`StaticOptimization` -- per instant, least activation effort;
* ``"dynamic"`` / :class:`DynamicOptimization` -- activation dynamics and tendon compliance over
  the whole motion, by direct collocation (De Groote 2016), excitations that replay the motion;
* ``None`` -- inverse dynamics only.

A distribution strategy is a small frozen object with a ``name`` and
``solve(model, motion, p, parts) -> (columns, report, extra)``: ``motion`` a :class:`Motion`,
``p`` (n_p,) the parameter vector, ``parts`` {key in :data:`PARTS`: (n_t, n_q) N m} the inverse
dynamics; ``columns`` {output name: (n_t,) array} (``/forceset/NAME`` excitation,
``/forceset/NAME/activation``, ``/forceset/NAME|tendon_force``, ``/jointset/J/C|muscle_moment``,
``|reserve_moment``), ``report`` a :class:`myodyn.SolverReport`, ``extra`` {"reserve_use":
{coordinate: N m}, "failed_times": s} (either may be absent).

>>> import math, myodyn
>>> model = myodyn.load("elbow")
>>> r = myodyn.inverse(model, lambda t: 1.0 + 0.5 * t, times=[0.0, 0.5, 1.0], method=None)
>>> round(float(r["/jointset/elbow/elbow_flexion|moment"][0]), 4)   # gravity only: 1.5*9.81*0.16*cos(1)
1.2721
"""
from __future__ import annotations

import time as _time

import numpy as np

from ..errors import InputError
from ..results import Result, SolverReport
from .dynamics import PARTS, external_moments, inverse_dynamics
from .motion import Butterworth, Interpolate, Motion, SmoothingSpline, as_motion, motion_from_function, read_motion
from .dynamic import DynamicOptimization
from .static import StaticOptimization

#: distribution methods by name: a class whose instances have ``name`` and ``solve``
METHODS = {"static": StaticOptimization, "dynamic": DynamicOptimization}


class InverseResult(Result):
    """Result of :func:`inverse`: the motion used, the inverse-dynamics moments and the muscle
    distribution as named columns (see :func:`inverse`), ``report``, ``reserve_use``
    {coordinate: max |reserve moment| N m}, ``failed_times`` (s) where the distribution has no
    solution; ``plot(path)`` draws moments by source and activations."""

    def __init__(self, *args, reserve_use=None, failed_times=(), motion=None, **kw):
        super().__init__(*args, **kw)
        self.reserve_use = dict(reserve_use or {})
        self.failed_times = np.asarray(failed_times, dtype=float)
        self.motion = motion

    def plot(self, path=None, title=None):
        from ..plot import plot_inverse
        return plot_inverse(self, path=path, title=title)


def _strategy(method):
    if method is None or hasattr(method, "solve"):
        return method
    if isinstance(method, str) and method in METHODS:
        return METHODS[method]()
    raise InputError(f"method must be one of {', '.join(sorted(set(METHODS) | {'dynamic'}))}, None (inverse dynamics "
                     f"only) or a strategy object such as myodyn.StaticOptimization(...), got {method!r}")


def inverse(model, motion, method="static", *, times=None, smoothing=Butterworth(), in_degrees=None,
            external=None, parameters=None, progress=None) -> InverseResult:
    """Inverse dynamics and muscle distribution over a given motion.

    ``motion``: a ``.mot``/``.sto``/``.csv`` path (read with ``smoothing`` and ``in_degrees``, see
    :func:`myodyn.inverse.read_motion`), a :class:`Motion`, or a function q(t) (rad) sampled at
    ``times`` (s). ``method``: "static", "dynamic", a strategy object, or None (inverse dynamics
    only). ``external``: {coordinate: number or signal} external moments, N m. ``parameters``:
    overrides of the model's parameters (as :func:`myodyn.simulate`). ``progress``
    (:mod:`myodyn.progress`; default: lines on stderr): the dynamic method's line per stage
    ("dynamic optimization stage k of N": objective, constraint violation, iterations) and every
    ``myodyn.progress.EVERY`` IPOPT iterations (at most one per 5 s); ``"verbose"`` adds IPOPT's output, ``False`` nothing.

    Columns: ``time``; per coordinate ``/jointset/J/C/value`` (rad), ``/speed``, ``|acceleration``
    (the smoothed motion), ``|moment`` (N m: M q'' + c - g - passive - external, the net moment
    the muscles must supply; OpenSim's inverse dynamics with muscles excluded) and its parts
    ``|inertial_moment`` (M q'' + c), ``|gravity_moment`` (g), ``|passive_moment``,
    ``|external_moment``; with a distribution method ``|muscle_moment`` (what the muscles supply)
    and ``|reserve_moment`` where a reserve acts; per muscle ``/forceset/NAME`` (excitation),
    ``/forceset/NAME/activation``, ``/forceset/NAME|tendon_force`` (N) and the active and passive
    fiber forces.
    """
    from .. import progress as _progress
    with _progress.using(progress):
        return _inverse(model, motion, _strategy(method), times, smoothing, in_degrees, external, parameters)


def _inverse(model, motion, strategy, times, smoothing, in_degrees, external, parameters):
    wall0 = _time.perf_counter()
    mot = as_motion(motion, model, times=times, smoothing=smoothing, in_degrees=in_degrees)
    p = model.parameter_vector(parameters)
    tau_ext = external_moments(model, external, mot.time)
    parts = inverse_dynamics(model, mot, p, tau_ext)
    cols = {}
    for j, cp in enumerate(model.skeleton.coordinate_paths()):
        cols[f"{cp}/value"] = mot.q[:, j]
        cols[f"{cp}/speed"] = mot.qd[:, j]
        cols[f"{cp}|acceleration"] = mot.qdd[:, j]
        for key in PARTS:
            cols[f"{cp}|{key}"] = parts[key][:, j]
    notes = [f"motion {mot.source}: {mot.method}"] + list(mot.notes)
    reserve_use, failed = {}, ()
    if strategy is None:
        report = SolverReport(True, "; ".join(["inverse dynamics"] + notes), "inverse-dynamics",
                              _time.perf_counter() - wall0)
    else:
        dist, sub, extra = strategy.solve(model, mot, p, parts)
        cols.update(dist)
        reserve_use, failed = extra.get("reserve_use", {}), extra.get("failed_times", ())
        report = SolverReport(sub.success, "; ".join([sub.message] + notes), sub.method,
                              _time.perf_counter() - wall0, dict(sub.stats, distribution_wall_time=sub.wall_time))
    names = list(cols)
    values = np.column_stack([cols[n] for n in names]) if names else np.zeros((mot.time.size, 0))
    return InverseResult(mot.time, names, values, report, model=model, source=mot.source,
                         reserve_use=reserve_use, failed_times=failed, motion=mot)


__all__ = ["inverse", "InverseResult", "Motion", "read_motion", "motion_from_function", "as_motion", "Butterworth",
           "SmoothingSpline", "Interpolate", "StaticOptimization", "DynamicOptimization", "METHODS", "PARTS"]

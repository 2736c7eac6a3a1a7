"""Tracking: find the excitations that make a model follow a desired motion (issue 6).

>>> import math, myodyn
>>> from myodyn.tracking import REPORT_KEYS, TrackingProblem, minimum_jerk, track
>>> problem = TrackingProblem(target=minimum_jerk("elbow_flexion", math.radians(30), math.radians(90)), mesh=10, max_iter=30)
>>> r = track(myodyn.load("elbow"), problem)        # direct collocation, Hermite-Simpson
>>> set(REPORT_KEYS) <= set(r.stats)                # converged, iterations, objective, errors, wall time
True

Methods (``method=``): ``"collocation"`` (:mod:`.collocation`), ``"shooting"`` (:mod:`.shooting`,
``solver="ipopt"`` or ``"slsqp"``), ``"pattern"`` and ``"cmaes"`` (:mod:`.derivative_free`).
"""
from __future__ import annotations

from .problem import Target, TrackingProblem, load_problem, minimum_jerk, read_target
from .result import REPORT_KEYS, TrackingResult

METHODS = ("collocation", "shooting", "pattern", "cmaes")


def track(model, problem, method="collocation", *, progress=None, replay=True, **options) -> TrackingResult:
    """Solve ``problem`` (a :class:`TrackingProblem`) on ``model`` by ``method`` (see :data:`METHODS`).

    ``progress`` (:mod:`myodyn.progress`; default: progress lines on stderr): one line per stage
    ("collocation stage k of N": objective, constraint violation, iterations) and every
    ``myodyn.progress.EVERY`` iterations (at most one per 5 s); ``"verbose"`` adds IPOPT's own output, ``False`` prints
    nothing, a callable receives the lines. ``replay``: simulate the solution's
    excitations forward from its initial state and report the error (``replay_rms_error_deg``).
    ``options`` go to the method (shooting: ``solver``; derivative-free: ``max_evaluations``, ``seed``).
    Collocation and shooting reports hold the solver settings used, ``stats["tol"]`` and ``stats["max_iter"]``."""
    from .. import progress as _progress
    with _progress.using(progress):
        return _track(model, problem, method, replay, options)


def _track(model, problem, method, replay, options):
    from ..errors import InputError

    if isinstance(problem, Target):
        problem = TrackingProblem(target=problem)
    if not isinstance(problem, TrackingProblem):
        raise InputError(f"track: problem must be a TrackingProblem or a Target, got {type(problem).__name__}")
    resolved = problem.resolve(model)
    if method in ("collocation", "shooting"):
        if method == "collocation":
            from .collocation import solve_collocation as solve
        else:
            from .shooting import solve_shooting as solve
        result = solve(resolved, replay=replay, **options)
        result.stats.update(tol=problem.tol, max_iter=problem.max_iter)     # the solver settings used
        return _flag_unreachable(result, resolved)
    if method in ("pattern", "cmaes"):
        from .derivative_free import solve_derivative_free
        return _flag_unreachable(solve_derivative_free(resolved, method, replay=replay, **options), resolved)
    raise InputError(f"track: method must be one of {', '.join(METHODS)}, got {method!r}")


def _flag_unreachable(result, resolved):
    """A result whose target leaves the coordinates' bounds (``resolved.unreachable``) is not a
    tracking of it, however well the solver converged: the report says so and is flagged failed."""
    from dataclasses import replace
    if resolved.unreachable:
        report = result.report
        result.report = replace(report, success=False, message="; ".join(resolved.unreachable + (report.message,)),
                                stats={**report.stats, "target_outside_bounds": True})
        result.table.report = result.report
    return result


__all__ = ["track", "TrackingProblem", "Target", "TrackingResult", "load_problem", "read_target", "minimum_jerk",
           "METHODS", "REPORT_KEYS"]

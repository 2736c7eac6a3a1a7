"""Derivative-free search for the tracking problem: pattern search and CMA-ES (the course's patternsearch).

Same decision vector, objective and forward model as single shooting (:mod:`.shooting`: nodal
excitations, piecewise linear, RK4 of the model's equations, initial equilibrium inside), searched
without derivatives, for objectives that are not smooth.

Constraints: the excitation bounds are the search box (both methods keep every point inside it);
the other constraints (final conditions, state bounds, tendon force caps) enter as an exact L1
penalty, J + PENALTY * sum_i max(0, g_lo,i - g_i, g_i - g_hi,i), with g in SI units (rad, rad/s) and
force caps normalised by the cap. An evaluation whose integration is not finite costs ``BAD``.

* ``pattern``: generalised pattern search with the positive basis 2n (MATLAB's GPSPositiveBasis2N):
  poll w +- delta e_i (clipped to the box) as one batch, move to the best improving point and double
  delta, otherwise halve delta; stop when delta < ``mesh_tol`` or after ``max_evaluations``.
* ``cmaes``: the ``cma`` package's CMA-ES (Hansen), box bounds by its boundary handling, initial
  step 0.3 of the box, stop at ``tolfun`` or ``max_evaluations``.
"""
from __future__ import annotations

import time as _time

import casadi as ca
import numpy as np

from ..errors import InputError
from .result import finish
from .shooting import ShootingProblem

PENALTY = 10.0
BAD = 1e6


class PenaltyObjective:
    """Batched penalised objective of a :class:`ShootingProblem`: ``values(W)`` for W (n_w, n_batch)."""

    def __init__(self, sp):
        self.sp = sp
        g = sp.g_expr
        viol = ca.MX(0)
        if g.numel():
            lo, hi = ca.DM(sp.lbg), ca.DM(sp.ubg)
            fin_lo = ca.DM(np.where(np.isfinite(sp.lbg), sp.lbg, -1e300))
            fin_hi = ca.DM(np.where(np.isfinite(sp.ubg), sp.ubg, 1e300))
            viol = ca.sum1(ca.fmax(0, fin_lo - g) + ca.fmax(0, g - fin_hi))
            del lo, hi
        self.f = ca.Function("penalised", [sp.w], [sp.J_expr + PENALTY * viol, sp.J_expr, viol], sp.jit)
        self.maps = {}
        self.evaluations = 0

    def values(self, W):
        W = np.atleast_2d(np.asarray(W, dtype=float))
        n = W.shape[1]
        if n not in self.maps:
            self.maps[n] = self.f.map(n)
        out = np.array(self.maps[n](W)[0]).ravel()
        self.evaluations += n
        return np.where(np.isfinite(out), out, BAD)


def pattern_search(obj, w0, lo, hi, delta0=0.25, mesh_tol=1e-4, max_evaluations=20000, progress=False):
    """Generalised pattern search (2n positive basis, complete poll, box by clipping) from w0.
    Returns (w, value, polls, message, converged). ``delta`` is relative to the box width."""
    w = np.clip(np.asarray(w0, dtype=float), lo, hi)
    fw = float(obj.values(w[:, None])[0])
    width = hi - lo
    delta, polls, n = delta0, 0, w.size
    while delta >= mesh_tol and obj.evaluations < max_evaluations:
        steps = np.hstack([np.diag(delta * width), -np.diag(delta * width)])
        trial = np.clip(w[:, None] + steps, lo[:, None], hi[:, None])
        moved = np.any(trial != w[:, None], axis=0)
        if not moved.any():
            delta /= 2
            continue
        trial = trial[:, moved]
        f = obj.values(trial)
        polls += 1
        k = int(np.argmin(f))
        if f[k] < fw:
            w, fw = trial[:, k], float(f[k])
            delta = min(2 * delta, 1.0)
        else:
            delta /= 2
        if progress and polls % 25 == 0:
            print(f"  pattern search poll {polls:5d}: objective {fw:.6g}, mesh size {delta:.3g}, "
                  f"{obj.evaluations} evaluations", flush=True)
    converged = delta < mesh_tol
    msg = (f"mesh size below {mesh_tol:g}" if converged else f"evaluation budget {max_evaluations} spent "
           f"(mesh size {delta:.3g})")
    del n
    return w, fw, polls, msg, converged


def cma_search(obj, w0, lo, hi, sigma0=0.3, tolfun=1e-11, max_evaluations=20000, seed=1, progress=False):
    """CMA-ES (``cma`` package) in coordinates scaled to the box [0, 1]^n. Returns (w, value,
    iterations, message, converged)."""
    try:
        import cma
    except ImportError:
        raise InputError("method 'cmaes' needs the cma package: pip install 'myodyn[search]' (or pip install cma)") from None
    width = hi - lo
    x0 = (np.clip(w0, lo, hi) - lo) / width
    es = cma.CMAEvolutionStrategy(x0, sigma0, {"bounds": [0.0, 1.0], "seed": seed, "maxfevals": max_evaluations,
                                               "tolfun": tolfun, "tolx": 1e-8, "verbose": -9})
    while not es.stop():
        X = es.ask()
        f = obj.values(np.array([lo + width * x for x in X]).T)
        es.tell(X, list(f))
        if progress and es.countiter % 50 == 0:
            print(f"  CMA-ES generation {es.countiter:5d}: best {es.result.fbest:.6g}, sigma {es.sigma:.3g}, "
                  f"{obj.evaluations} evaluations", flush=True)
    stop = es.stop()
    converged = any(k in stop for k in ("tolfun", "tolx", "tolfunhist", "tolstagnation"))
    return lo + width * np.asarray(es.result.xbest), float(es.result.fbest), es.countiter, \
        "stopped on " + ", ".join(f"{k}" for k in stop), converged


def solve_derivative_free(resolved, method, progress=False, replay=True, max_evaluations=20000, seed=1, guess=None):
    """Solve by ``method`` = ``"pattern"`` or ``"cmaes"``; a :class:`TrackingResult`."""
    wall0 = _time.perf_counter()
    pr = resolved.problem
    sp = ShootingProblem(resolved)
    obj = PenaltyObjective(sp)
    w0 = sp.guess() if guess is None else np.asarray(guess, dtype=float)
    if progress:
        print(f"{method}: {sp.n_w} variables ({pr.nodes} excitation nodes per muscle), penalty {PENALTY:g} on "
              f"{sp.lbg.size} constraints, up to {max_evaluations} evaluations", flush=True)
    if method == "pattern":
        w, fw, iters, msg, ok = pattern_search(obj, w0, sp.lbw, sp.ubw, max_evaluations=max_evaluations,
                                               progress=progress)
        label = "pattern search (GPS 2n, complete poll)"
    elif method == "cmaes":
        w, fw, iters, msg, ok = cma_search(obj, w0, sp.lbw, sp.ubw, max_evaluations=max_evaluations, seed=seed,
                                           progress=progress)
        label = "CMA-ES"
    else:
        raise InputError(f"derivative-free method must be 'pattern' or 'cmaes', got {method!r}")
    violation = sp.violation(w)
    ok = ok and violation < 1e-6
    wall = _time.perf_counter() - wall0
    tr, ef = (float(v) for v in sp.terms(w))
    t, X, E = sp.trajectory(w)
    notes = [f"{label}; {sp.n_w} variables, constraints by an L1 penalty ({PENALTY:g}); {obj.evaluations} "
             f"objective evaluations; {msg}"]
    result = finish(resolved, method, t, X, E, ok, msg, iters, tr + ef, {"tracking": tr, "effort": ef}, violation,
                    wall, notes, do_replay=replay, extra={"evaluations": obj.evaluations, "nodes": pr.nodes})
    result.decision = w
    return result

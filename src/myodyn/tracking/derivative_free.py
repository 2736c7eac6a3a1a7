"""Derivative-free search for the tracking problem: pattern search and CMA-ES (the course's patternsearch).

Same decision vector, objective and forward model as single shooting (:mod:`.shooting`: nodal
excitations, piecewise linear, RK4 of the model's equations, initial equilibrium inside), searched
without derivatives, for objectives that are not smooth.

Constraints: the excitation bounds are the search box (both methods keep every point inside it);
the other constraints (final conditions, state bounds, tendon force caps) enter as an exact L1
penalty, J + PENALTY * sum_i max(0, g_lo,i - g_i, g_i - g_hi,i), with g in SI units (rad, rad/s) and
force caps normalised by the cap. An evaluation whose integration is not finite costs ``BAD``.

* ``pattern``: pattern search with the positive basis 2n (MATLAB's GPSPositiveBasis2N): poll
  w +- delta e_i (clipped to the box) as one batch, move to the best improving point and double
  delta, otherwise halve delta, with Hooke-Jeeves pattern moves (extrapolate a success, poll there);
  stop when delta < ``mesh_tol`` or after ``max_evaluations``. Without the pattern moves the search
  crawls along the objective's narrow valleys (an unstable plant couples every node to the later
  ones): 0.7 deg RMS after 6000 evaluations on an 8-variable reachable target.
* ``cmaes``: the ``cma`` package's CMA-ES (Hansen), box bounds by its boundary handling, initial
  step 0.3 of the box, stop at ``tolfun`` or ``max_evaluations``.

Horizon continuation (both): the open-loop elbow is unstable (eigenvalue ~ +3/s), so every trial
of a search over the whole horizon from a constant guess sees the arm fall or fly, and the
objective is flat there. The search therefore grows the horizon node by node: stage k searches the
excitations of nodes 0..k (the later ones hold node k's) on the integrals up to t_k, coarsely
(``STAGE_MESH_TOL``, ``STAGE_EVALUATIONS`` per variable), and the last stage searches all nodes on
the whole problem with the penalty to the full tolerance.
"""
from __future__ import annotations

import time as _time

import casadi as ca
import numpy as np

from .. import progress as _progress
from ..errors import InputError
from .result import finish
from .shooting import ShootingProblem

PENALTY = 10.0
BAD = 1e6
MAX_EVALUATIONS = 40000
#: horizon stages before the last: evaluations per search variable, and the pattern's final mesh size
STAGE_EVALUATIONS = 40
STAGE_MESH_TOL = 1e-2


class PenaltyObjective:
    """Batched penalised objective of a :class:`ShootingProblem` on a horizon.

    ``values(W)`` for W (n_w, n_batch) of the full problem; :meth:`set_horizon` (k) counts the
    integrals up to node k only and leaves the penalty out unless k is the last node (the final
    conditions belong to the full horizon)."""

    def __init__(self, sp):
        self.sp = sp
        g = sp.g_expr
        viol = ca.MX(0)
        if g.numel():
            fin_lo = ca.DM(np.where(np.isfinite(sp.lbg), sp.lbg, -1e300))
            fin_hi = ca.DM(np.where(np.isfinite(sp.ubg), sp.ubg, 1e300))
            viol = ca.sum1(ca.fmax(0, fin_lo - g) + ca.fmax(0, g - fin_hi))
        on = ca.MX.sym("penalty_on")
        J = sp.masked(sp.w, sp.track_mask, sp.effort_mask)
        self.f = ca.Function("penalised", [sp.w, sp.track_mask, sp.effort_mask, on], [J + on * PENALTY * viol], sp.jit)
        self.maps = {}
        self.evaluations = 0
        self.set_horizon(sp.n_nodes - 1)

    def set_horizon(self, k):
        sp = self.sp
        self.k = k
        self.mt = (sp.t_grid <= sp.t_nodes[k] + 1e-12).astype(float)
        self.me = (np.arange(sp.n_nodes - 1) < k).astype(float)
        self.on = 1.0 if k == sp.n_nodes - 1 else 0.0

    def values(self, W):
        W = np.atleast_2d(np.asarray(W, dtype=float))
        n = W.shape[1]
        if n not in self.maps:
            self.maps[n] = self.f.map(n)
        out = np.array(self.maps[n](W, self.mt, self.me, self.on)).ravel()
        self.evaluations += n
        return np.where(np.isfinite(out), out, BAD)


class Stage:
    """The search over nodes 0..k of a horizon stage: a sub-vector v (n_m (k+1),) expands to the full
    w with the later nodes holding node k's excitations."""

    def __init__(self, obj, k):
        self.obj, self.k = obj, k
        sp = obj.sp
        n_m = sp.n_m
        idx = np.minimum(np.arange(sp.n_nodes), k)
        self.P = np.zeros((sp.n_w, n_m * (k + 1)))
        for node, src in enumerate(idx):
            for i in range(n_m):
                self.P[node * n_m + i, src * n_m + i] = 1.0
        self.lo, self.hi = sp.lbw[:n_m * (k + 1)], sp.ubw[:n_m * (k + 1)]
        self.evaluations = 0

    def values(self, V):
        self.obj.set_horizon(self.k)
        V = np.atleast_2d(np.asarray(V, dtype=float))
        if V.shape[0] != self.P.shape[1]:
            V = V.T
        return self.obj.values(self.P @ V)

    @property
    def evaluations_total(self):
        return self.obj.evaluations


def pattern_search(obj, w0, lo, hi, delta0=0.25, mesh_tol=1e-4, max_evaluations=20000, progress=None):
    """Pattern search from w0 in the box [lo, hi]: a complete poll of the 2n positive basis (step
    ``delta`` times the box width, clipped to the box) around the base point, with Hooke-Jeeves
    pattern moves (after a success, the next poll is centred at the extrapolated point
    b + (b - b_previous) and accepted if it beats b). Success doubles delta, failure halves it.
    Returns (w, value, polls, message, converged). ``progress``: a :class:`myodyn.progress.Reporter`
    for a line every 25 polls, or None."""
    base = np.clip(np.asarray(w0, dtype=float), lo, hi)
    f_base = float(obj.values(base[:, None])[0])
    width = hi - lo
    delta, polls, previous = delta0, 0, None

    def poll(centre):
        steps = np.hstack([np.diag(delta * width), -np.diag(delta * width)])
        trial = np.clip(centre[:, None] + steps, lo[:, None], hi[:, None])
        trial = trial[:, np.any(trial != centre[:, None], axis=0)]
        if trial.shape[1] == 0:
            return centre, np.inf
        f = obj.values(trial)
        k = int(np.argmin(f))
        return trial[:, k], float(f[k])

    while delta >= mesh_tol and _count(obj) < max_evaluations:
        polls += 1
        if previous is not None:                     # pattern move: poll around the extrapolated point
            centre = np.clip(2 * base - previous, lo, hi)
            w, f = poll(centre)
            f_c = float(obj.values(centre[:, None])[0])
            if f_c < f:
                w, f = centre, f_c
            if f < f_base:
                previous, base, f_base = base, w, f
                continue
        w, f = poll(base)
        if f < f_base:
            previous, base, f_base = base, w, f
            delta = min(2 * delta, 1.0)
        else:
            previous = None
            delta /= 2
        if progress is not None and polls % 25 == 0:
            progress(f"  pattern search poll {polls}: penalised objective {f_base:.6g}, mesh size {delta:.3g}, "
                     f"{_count(obj)} evaluations")
    converged = delta < mesh_tol
    msg = (f"mesh size below {mesh_tol:g}" if converged else f"evaluation budget {max_evaluations} spent "
           f"(mesh size {delta:.3g})")
    return base, f_base, polls, msg, converged


def _count(obj):
    return obj.obj.evaluations if isinstance(obj, Stage) else obj.evaluations


def cma_search(obj, w0, lo, hi, sigma0=0.3, tolfun=1e-11, max_evaluations=20000, seed=1, progress=None):
    """CMA-ES (``cma`` package) in coordinates scaled to the box [0, 1]^n. Returns (w, value,
    iterations, message, converged). ``progress``: a reporter for a line every 50 generations, or None."""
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
        if progress is not None and es.countiter % 50 == 0:
            progress(f"  CMA-ES generation {es.countiter}: best penalised objective {es.result.fbest:.6g}, "
                     f"sigma {es.sigma:.3g}, {_count(obj)} evaluations")
    stop = es.stop()
    converged = any(k in stop for k in ("tolfun", "tolx", "tolfunhist", "tolstagnation"))
    return lo + width * np.asarray(es.result.xbest), float(es.result.fbest), es.countiter, \
        "stopped on " + ", ".join(f"{k}" for k in stop), converged


def solve_derivative_free(resolved, method, progress=None, replay=True, max_evaluations=MAX_EVALUATIONS, seed=1,
                          guess=None, continuation=True):
    """Solve by ``method`` = ``"pattern"`` or ``"cmaes"``; a :class:`TrackingResult`. ``progress``
    (:mod:`myodyn.progress`): a line per stage of the horizon continuation ("stage k of N": penalised
    objective, evaluations; the last stage also the constraint violation) and every 25 polls / 50
    generations of the last stage."""
    with _progress.using(progress) as report:
        return _solve_derivative_free(resolved, method, report, replay, max_evaluations, seed, guess, continuation)


def _solve_derivative_free(resolved, method, report, replay, max_evaluations, seed, guess, continuation):
    wall0 = _time.perf_counter()
    pr = resolved.problem
    sp = ShootingProblem(resolved)
    obj = PenaltyObjective(sp)
    w0 = sp.guess() if guess is None else np.asarray(guess, dtype=float)
    report(f"{method}: {sp.n_w} variables ({pr.nodes} excitation nodes per muscle), penalty {PENALTY:g} on "
           f"{sp.lbg.size} constraints, up to {max_evaluations} evaluations")
    if method not in ("pattern", "cmaes"):
        raise InputError(f"derivative-free method must be 'pattern' or 'cmaes', got {method!r}")
    label = "pattern search (2n basis, complete poll, Hooke-Jeeves moves)" if method == "pattern" else "CMA-ES"
    # horizon continuation: the open-loop motion is unstable, so a search over the whole horizon from a
    # constant guess sees the arm fall or fly in every trial; grow the horizon node by node instead
    w, iters = w0.copy(), 0
    stages = list(range(1, sp.n_nodes)) if continuation else [sp.n_nodes - 1]
    inner = report if report.enabled else None
    for n_stage, k in enumerate(stages):
        stage = Stage(obj, k)
        last = k == sp.n_nodes - 1
        budget = max_evaluations if last else obj.evaluations + STAGE_EVALUATIONS * stage.P.shape[1]
        v0 = w[:stage.P.shape[1]]
        if method == "pattern":
            v, fw, it, msg, ok = pattern_search(stage, v0, stage.lo, stage.hi, delta0=0.1 if k > 1 else 0.25,
                                                mesh_tol=1e-4 if last else STAGE_MESH_TOL,
                                                max_evaluations=min(budget, max_evaluations), progress=inner if last else None)
        else:
            v, fw, it, msg, ok = cma_search(stage, v0, stage.lo, stage.hi, sigma0=0.3 if k == 1 else 0.03,
                                            tolfun=1e-11 if last else 1e-8,
                                            max_evaluations=min(budget, max_evaluations) - obj.evaluations,
                                            seed=seed, progress=inner if last else None)
        w = stage.P @ v
        iters += it
        report(f"{method} stage {n_stage + 1} of {len(stages)} (horizon {sp.t_nodes[k]:.3g} s): penalised objective "
               f"{fw:.6g}" + (f", constraint violation {sp.violation(w):.3g}" if last else "")
               + f", {obj.evaluations} evaluations in all, {_time.perf_counter() - wall0:.1f} s")
        if obj.evaluations >= max_evaluations and not last:
            msg, ok = f"evaluation budget {max_evaluations} spent at horizon {sp.t_nodes[k]:.3g} s", False
            break
    violation = sp.violation(w)
    ok = ok and violation < 1e-6
    wall = _time.perf_counter() - wall0
    tr, ef, rt = (float(v) for v in sp.terms(w))
    t, X, E = sp.trajectory(w)
    notes = [f"{label}; {sp.n_w} variables, constraints by an L1 penalty ({PENALTY:g}); {obj.evaluations} "
             f"objective evaluations; {msg}"]
    result = finish(resolved, method, t, X, E, ok, msg, iters, tr + ef + rt, {"tracking": tr, "effort": ef, "rate": rt}, violation,
                    wall, notes, do_replay=replay, extra={"evaluations": obj.evaluations, "nodes": pr.nodes})
    result.decision = w
    return result

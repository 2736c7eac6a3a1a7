"""Static optimization: at each instant, the muscle activations that supply the inverse-dynamics
moments at least effort (Crowninshield and Brand 1981; OpenSim's StaticOptimization).

Problem at one instant (sizes: n_m muscles, n_r reserves, n_c free coordinates):

    minimise    sum_i a_i^p + sum_j |x_j|^p
    subject to  sum_i R_ji (a_i F_active,i + F_passive,i) + x_j F_opt,j = tau_j   (each free coordinate j)
                a_min,i <= a_i <= 1

Decision vector per instant: [a_1 .. a_n_m, x_1 .. x_n_r] (activations, then reserve controls).
The muscle force is linear in a (see :attr:`myodyn.system.System.rigid_tendon_forces`): rigid
tendon, active fiber force along the tendon at full activation times a, plus the passive fiber
force (OpenSim leaves the passive force out: ``passive_fiber_force=False`` reproduces it).
a_min is the muscle's minimum activation (OpenSim's min_control: 0.01 for Thelen2003 and
Millard2012 muscles, 0 otherwise). A reserve j is an ideal moment actuator x_j F_opt,j on a
coordinate (OpenSim's CoordinateActuator reserve), x_j unbounded.

All instants are solved together as one block-diagonal NLP by IPOPT with exact derivatives
(CasADi); the blocks do not interact, so this is the per-instant solution. If IPOPT fails (some
instant infeasible: muscles too weak and no reserves), each instant is solved on its own,
warm-started from the previous one, and the report names the instants that failed.

The excitation reported equals the activation: static optimization has no activation dynamics
(OpenSim's SO writes its activations as the controls too).
"""
from __future__ import annotations

import time as _time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import InputError
from ..results import SolverReport


@dataclass(frozen=True)
class StaticOptimization:
    """Static optimization strategy for :func:`myodyn.inverse`.

    ``exponent`` p >= 1 of the activation criterion (2: sum of squared activations).
    ``reserves``: None, a number (optimal force, N m, of a reserve on every free coordinate) or
    {coordinate: optimal force}. ``passive_fiber_force``: include F_M0 f_PE cos(alpha) in the
    muscle force (True) or leave it out as OpenSim does (False). ``tol``: IPOPT tolerance.
    """

    exponent: float = 2.0
    reserves: object = None
    passive_fiber_force: bool = True
    tol: float = 1e-10
    max_iter: int = 1000

    name = "static"

    def __post_init__(self):
        if not (isinstance(self.exponent, (int, float)) and self.exponent >= 1):
            raise InputError(f"static optimization: exponent must be a number >= 1, got {self.exponent!r}")
        if not self.tol > 0:
            raise InputError(f"static optimization: tol must be > 0, got {self.tol!r}")
        r = self.reserves
        if r is not None and not isinstance(r, dict):
            if not (isinstance(r, (int, float)) and r > 0):
                raise InputError(f"static optimization: reserves must be None, an optimal force > 0 (N m) or "
                                 f"{{coordinate: optimal force}}, got {r!r}")
        if isinstance(r, dict):
            for k, v in r.items():
                if not (isinstance(v, (int, float)) and v > 0):
                    raise InputError(f"static optimization: reserve on {k}: optimal force must be > 0 N m, got {v!r}")

    def reserve_forces(self, model) -> dict:
        """{coordinate: optimal force N m} of the reserves, free coordinates only."""
        free = [c.name for c in model.skeleton.coordinates if not c.locked]
        if self.reserves is None:
            return {}
        if isinstance(self.reserves, dict):
            unknown = set(self.reserves) - set(free)
            if unknown:
                raise InputError(f"static optimization: reserves on unknown or locked coordinate(s) {sorted(unknown)}; "
                                 f"free coordinates: {', '.join(free)}")
            return {c: float(self.reserves[c]) for c in free if c in self.reserves}
        return {c: float(self.reserves) for c in free}

    def solve(self, model, motion, p, parts):
        """Columns {name: (n_t,) array} and a :class:`SolverReport`; see the module docstring."""
        return solve_static(self, model, motion, p, parts)


def _instant_functions(n_m, n_r, n_c, exponent):
    """Objective f(x) and constraint g(x, G, b) = G x - b of one instant, as CasADi Functions."""
    x = ca.SX.sym("x", n_m + n_r)
    G = ca.SX.sym("G", n_c, n_m + n_r)
    b = ca.SX.sym("b", n_c)
    a, r = x[:n_m], x[n_m:]
    if exponent == 2:
        f = ca.sumsqr(x)
    else:
        f = ca.sum1(a ** exponent) + (ca.sum1(ca.fabs(r) ** exponent) if n_r else 0)
    return ca.Function("effort", [x], [f]), ca.Function("balance", [x, G, b], [ca.mtimes(G, x) - b])


def _ipopt_options(strategy, linear_quadratic):
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": strategy.tol,
            "ipopt.constr_viol_tol": 1e-9,
            "ipopt.max_iter": strategy.max_iter, "ipopt.mu_strategy": "adaptive"}
    if linear_quadratic:
        opts.update({"ipopt.hessian_constant": "yes", "ipopt.jac_c_constant": "yes", "ipopt.jac_d_constant": "yes"})
    return opts


def _solver(model, strategy, n_m, n_r, n_c, n_t):
    """The NLP of n_t instants (n_t = 1: one instant), cached on the model's system."""
    cache = model.system.__dict__.setdefault("_static_solvers", {})
    key = (n_m, n_r, n_c, n_t, float(strategy.exponent), strategy.tol, strategy.max_iter)
    if key not in cache:
        f, g = _instant_functions(n_m, n_r, n_c, strategy.exponent)
        n_v = n_m + n_r
        X = ca.MX.sym("X", n_v, n_t)
        G = ca.MX.sym("G", n_c, n_v * n_t)
        B = ca.MX.sym("B", n_c, n_t)
        obj = ca.sum2(f.map(n_t)(X))
        con = ca.vec(g.map(n_t)(X, G, B))
        nlp = {"x": ca.vec(X), "p": ca.vertcat(ca.vec(G), ca.vec(B)), "f": obj, "g": con}
        cache[key] = ca.nlpsol("static_optimization", "ipopt", nlp,
                               _ipopt_options(strategy, strategy.exponent == 2))
    return cache[key]


def solve_static(strategy, model, motion, p, parts):
    sys_ = model.system
    n_t = motion.time.size
    names, coords = model.muscle_names, model.skeleton.coordinates
    free = [j for j, c in enumerate(coords) if not c.locked]
    reserves = strategy.reserve_forces(model)
    r_idx = [model.coordinate_names.index(c) for c in reserves]
    n_m, n_r, n_c = len(names), len(reserves), len(free)
    if n_m + n_r == 0:
        raise InputError(f"{model.source}: static optimization needs muscles or reserves; model {model.name} has "
                         f"neither (give reserves=...)")
    wall0 = _time.perf_counter()
    F = sys_.rigid_tendon_forces.map(n_t)
    R, A, P = F(motion.q.T, motion.qd.T, p)
    R = np.array(R).reshape(len(coords), n_t, n_m) if n_m else np.zeros((len(coords), n_t, 0))
    R = np.transpose(R, (1, 0, 2))                               # (n_t, n_q, n_m)
    A = np.array(A).T.reshape(n_t, n_m)                          # (n_t, n_m) N at a = 1
    P = np.array(P).T.reshape(n_t, n_m) if strategy.passive_fiber_force else np.zeros((n_t, n_m))
    tau = parts["moment"]                                        # (n_t, n_q)
    # G x = b per instant, rows the free coordinates
    G = np.zeros((n_t, n_c, n_m + n_r))
    G[:, :, :n_m] = R[:, free, :] * A[:, None, :]
    for k, (c, f_opt) in enumerate(reserves.items()):
        G[:, free.index(model.coordinate_names.index(c)), n_m + k] = f_opt
    b = tau[:, free] - np.einsum("tqm,tm->tq", R[:, free, :], P)
    a_min = np.array([float(getattr(m.activation, "minimum_activation", 0.0)) for m in model.muscles])
    lbx = np.concatenate([a_min, -np.inf * np.ones(n_r)])
    ubx = np.concatenate([np.ones(n_m), np.inf * np.ones(n_r)])

    def params(Gs, bs):
        # vec(G) of the (n_c, n_v*n) matrix [G_0 G_1 ...] (column-major), then vec(B) of (n_c, n)
        return np.concatenate([np.concatenate([g.ravel(order="F") for g in Gs]), np.asarray(bs).T.ravel(order="F")])

    solver = _solver(model, strategy, n_m, n_r, n_c, n_t)
    x0 = np.tile(np.concatenate([np.maximum(a_min, 0.1), np.zeros(n_r)]), n_t)
    sol = solver(x0=x0, p=params(G, b), lbx=np.tile(lbx, n_t), ubx=np.tile(ubx, n_t), lbg=0, ubg=0)
    stats = solver.stats()
    X = np.array(sol["x"]).reshape(n_t, n_m + n_r)
    iterations = int(stats.get("iter_count", -1))
    failed = []
    joint_ok = bool(stats.get("success", False))
    if not joint_ok:            # find which instants cannot be solved: each alone, warm-started
        one = _solver(model, strategy, n_m, n_r, n_c, 1)
        guess = x0[: n_m + n_r]
        for k in range(n_t):
            s = one(x0=guess, p=params([G[k]], b[k][None, :]), lbx=lbx, ubx=ubx, lbg=0, ubg=0)
            X[k] = np.array(s["x"]).ravel()
            if one.stats().get("success", False):
                guess = X[k]
            else:
                failed.append(k)
    wall = _time.perf_counter() - wall0

    act, ctrl = X[:, :n_m], X[:, n_m:]
    force = act * A + P                                          # (n_t, n_m) N
    muscle_moment = np.einsum("tqm,tm->tq", R, force)            # (n_t, n_q)
    reserve_moment = np.zeros_like(muscle_moment)
    for k, (j, f_opt) in enumerate(zip(r_idx, reserves.values())):
        reserve_moment[:, j] = ctrl[:, k] * f_opt
    violation = np.abs(muscle_moment + reserve_moment - tau)[:, free]
    max_violation = float(violation.max()) if violation.size else 0.0

    cols = {}
    paths = model.skeleton.coordinate_paths()
    for j, cp in enumerate(paths):
        cols[f"{cp}|muscle_moment"] = muscle_moment[:, j]
        if model.coordinate_names[j] in reserves:
            cols[f"{cp}|reserve_moment"] = reserve_moment[:, j]
    for i, m in enumerate(names):
        cols[f"/forceset/{m}"] = act[:, i]
        cols[f"/forceset/{m}/activation"] = act[:, i]
        cols[f"/forceset/{m}|tendon_force"] = force[:, i]
        cols[f"/forceset/{m}|active_fiber_force"] = act[:, i] * A[:, i]
        cols[f"/forceset/{m}|passive_fiber_force"] = P[:, i]

    reserve_use = {c: float(np.max(np.abs(reserve_moment[:, model.coordinate_names.index(c)]))) for c in reserves}
    msg = [f"{n_t} instants, criterion sum a^{strategy.exponent:g}"]
    msg.append("muscle force with" + ("" if strategy.passive_fiber_force else "out") + " passive fiber force")
    if failed:
        ts = motion.time[failed]
        msg.append(f"no solution at {len(failed)} instant(s), t = {', '.join(f'{t:g}' for t in ts[:8])}"
                   f"{' ...' if len(failed) > 8 else ''} s (muscles too weak? add reserves)")
    if reserves:
        used = {c: v for c, v in reserve_use.items() if v > 1e-3}
        msg.append("reserves used: " + (", ".join(f"{c} up to {v:.3g} N m" for c, v in used.items()) if used
                                        else "none above 1e-3 N m"))
    msg.append("excitation = activation (no activation dynamics in static optimization)")
    ok = not failed and max_violation < 1e-6 * max(1.0, float(np.max(np.abs(tau))) if tau.size else 1.0)
    report = SolverReport(success=ok, message="; ".join(msg), method="static-optimization (ipopt)", wall_time=wall,
                          stats={"iterations": iterations, "joint_solve": joint_ok, "failed_instants": len(failed),
                                 "max_constraint_violation": max_violation, "objective": float(sol["f"]),
                                 **{f"max_reserve_moment_{c}": v for c, v in reserve_use.items()}})
    return cols, report, {"reserve_use": reserve_use, "failed_times": motion.time[failed]}

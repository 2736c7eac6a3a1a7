"""Sensitivity of the outcomes to the varied parameters.

* Local: central finite differences at the baseline, d outcome / d parameter (outcome units per
  SI unit of the parameter) and the elasticity (p / y) dy/dp (the % change of the outcome per %
  change of the parameter), for every task: relative step 1e-3 of the parameter (1 ms for the
  excitation delay, forward only since a delay is >= 0). Parameters that need a rebuilt model
  (passive-force fields) are left out unless asked for (each would compile the model twice).
  For forward simulations the same derivatives also come exactly from the compiled model
  (:func:`exact_local_sensitivities`: forward sensitivities dx/dp integrated with the states,
  the initial equilibrium differentiated implicitly, each outcome differentiated through its
  definition); the report gives both.
* Global (Monte Carlo studies): the first-order variance-based index S_i = Var(E[Y | X_i]) / Var(Y)
  of each sampled parameter, estimated from the sample itself (no extra runs) by sorting on X_i
  and splitting into M equal-count bins (M about sqrt(n), 4 to 50): Var of the bin means minus
  the mean within-bin variance over the bin size (the bias of a finite bin), divided by Var(Y),
  clipped to [0, 1]. The S_i of independent inputs sum to at most 1; the rest is interaction.
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd

from ..initial import initial_state
from ..inputs import Schedule
from ..schedule import input_signals, output_times
from ..simulate import Adaptive, integrate_cvodes
from .spec import DELAY, Case, ParameterSpace


def first_order_index(x, y, bins=None) -> float:
    """Estimate S = Var(E[y|x]) / Var(y) from samples (x, y) (n,) by equal-count binning on x."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    good = np.isfinite(x) & np.isfinite(y)
    x, y = x[good], y[good]
    n = x.size
    if n < 8:
        return math.nan
    var = np.var(y, ddof=1)
    if not var > 0:
        return math.nan
    m = bins or int(min(50, max(4, round(math.sqrt(n)))))
    order = np.argsort(x, kind="stable")
    groups = np.array_split(y[order], m)
    means = np.array([g.mean() for g in groups])
    sizes = np.array([g.size for g in groups], dtype=float)
    within = np.array([g.var(ddof=1) if g.size > 1 else 0.0 for g in groups])
    between = np.sum(sizes * (means - y.mean()) ** 2) / (n - 1)
    corrected = between - (m - 1) * np.mean(within) / (n - 1)   # E[between] ~ V_1 + (m - 1) s_w^2 / (n - 1)
    return float(np.clip(corrected / var, 0.0, 1.0))


def global_indices(study, table) -> pd.DataFrame:
    """First-order indices of the sampled parameters on every outcome (Monte Carlo cases only)."""
    sample = table[(table["group"] == "sample") & (table["status"] == "ok")]
    rows = []
    columns = [c for o in study.outcomes for c in o.columns]
    for p in study.variations.sampled:
        for col in columns:
            rows.append({"parameter": p, "outcome": col, "first_order_index": first_order_index(sample[p], sample[col]),
                         "n": int(len(sample))})
    return pd.DataFrame(rows, columns=["parameter", "outcome", "first_order_index", "n"])


def local_sensitivities(study, include_structural=False, rel_step=1e-3) -> pd.DataFrame:
    """Finite-difference sensitivities at the baseline for every varied parameter (see the module)."""
    from .execute import run_cases
    space = ParameterSpace(study.model)
    params = [p for p in study.varied if include_structural or space.kind[p] != "structural"]
    cases, steps = [Case("fd-baseline", "sensitivity", {})], {}
    for k, p in enumerate(params):
        v0 = space.default[p]
        if p == DELAY:
            h, pair = 1e-3, (v0, v0 + 1e-3)
        else:
            h = rel_step * (abs(v0) if v0 != 0 else 1.0)
            pair = (v0 - h, v0 + h)
        steps[p] = pair
        cases += [Case(f"fd-{k}-lo", "sensitivity", {p: pair[0]}), Case(f"fd-{k}-hi", "sensitivity", {p: pair[1]})]
    recs = {r["case"]: r for r in run_cases(study, cases)}
    base = recs["fd-baseline"]
    columns = [c for o in study.outcomes for c in o.columns]
    rows = []
    for k, p in enumerate(params):
        lo, hi = recs[f"fd-{k}-lo"], recs[f"fd-{k}-hi"]
        (a, b), v0 = steps[p], space.default[p]
        for col in columns:
            y0 = base["outcomes"].get(col, math.nan)
            if lo["status"] != "ok" or hi["status"] != "ok":
                d = math.nan
            else:
                d = (hi["outcomes"].get(col, math.nan) - lo["outcomes"].get(col, math.nan)) / (b - a)
            el = d * v0 / y0 if (v0 != 0 and y0 not in (0, None) and math.isfinite(y0)) else math.nan
            rows.append({"parameter": p, "outcome": col, "baseline_value": y0, "derivative": d, "elasticity": el,
                         "step": b - a})
    return pd.DataFrame(rows, columns=["parameter", "outcome", "baseline_value", "derivative", "elasticity", "step"])


# -- exact local sensitivities of forward simulations --------------------------------------------
class _Augmented:
    """The system with its forward sensitivities: z = [x; vec(S)], S = dx/dp (n_x, n_p), and
    S' = df/dx S + df/dp, in the shape :func:`myodyn.simulate.integrate_cvodes` integrates."""

    def __init__(self, sys):
        import casadi as ca
        self.n_u, self.n_p, n_x = sys.n_u, sys.n_p, sys.n_x
        self.n_x = n_x * (1 + sys.n_p)
        t, z, u, p = ca.SX.sym("t"), ca.SX.sym("z", self.n_x), ca.SX.sym("u", sys.n_u), ca.SX.sym("p", sys.n_p)
        x, S = z[:n_x], ca.reshape(z[n_x:], n_x, sys.n_p)
        f = sys.rhs(t, x, u, p)
        dS = ca.mtimes(ca.jacobian(f, x), S) + ca.jacobian(f, p)
        self.rhs = ca.Function("rhs_sens", [t, z, u, p], [ca.vertcat(f, ca.vec(dS))])


def exact_local_sensitivities(study) -> pd.DataFrame:
    """d outcome / d parameter at the baseline from the model's exact derivatives: forward
    sensitivities S = dx/dp integrated with the states (CVODES, the study's tolerances), the
    initial equilibrium differentiated implicitly, each outcome differentiated through its
    definition on the output grid (at the peak's sample, at the crossing, under the integral).
    Where the peak moves from one output sample to the next at the baseline the outcome has two
    one-sided derivatives; this gives the one at the baseline's peak sample, a central difference
    their mean. Simulate tasks, system parameters (not the delay); columns as
    :func:`local_sensitivities`."""
    import casadi as ca

    from .execute import _task

    model, task = study.model, _task(study)
    if study.task_kind != "simulate":
        raise ValueError("exact sensitivities are for simulate tasks")
    sys = model.system
    p = model.parameter_values
    signals, _ = input_signals(model, task.signals, None)
    schedule = Schedule.build(signals, task.t_end)
    u0 = schedule(0.0)[:, 0]
    given = {model.states.index(k) for k in task.initial}
    x0 = initial_state(model, task.initial, u0[: model.n_excitations], p)
    # dx0/dp by implicit differentiation of the equilibrium (f_S = 0 at rest)
    nq = sys.n_q
    if np.any(x0[nq:2 * nq] != 0):
        raise ValueError("exact sensitivities need the model at rest at t = 0")
    idx, i = [], 2 * nq
    for m in model.muscles:
        j = i + len(m.activation.states)
        idx += [k for k in range(j, j + len(m.formulation.states)) if k not in given]
        i += len(m.states)
    D = np.zeros((sys.n_x, sys.n_p))
    if idx:
        x, ps = ca.SX.sym("x", sys.n_x), ca.SX.sym("p", sys.n_p)
        f = sys.rhs(0.0, x, u0, ps)
        Jx, Jp = (np.array(ca.Function("j", [x, ps], [ca.jacobian(f, v)])(x0, p)) for v in (x, ps))
        D[idx] = -np.linalg.solve(Jx[np.ix_(idx, idx)], Jp[idx])
    aug = _Augmented(sys)
    times = output_times(task.t_end, task.output_dt)
    strategy = Adaptive(rtol=task.rtol, atol=task.atol)
    Z, _ = integrate_cvodes(aug, strategy, task.t_end, times, schedule, np.concatenate([x0, D.ravel(order="F")]), p)
    n_x, n_p = sys.n_x, sys.n_p
    X = Z[:n_x]                                              # (n_x, n_t)
    S = Z[n_x:].reshape(n_x, n_p, times.size, order="F")     # (n_x, n_p, n_t)
    U = schedule(times)
    # outputs and their derivatives: dy/dp = dy/dx S + dy/dp
    t_s, x_s, u_s, p_s = ca.SX.sym("t"), ca.SX.sym("x", n_x), ca.SX.sym("u", sys.n_u), ca.SX.sym("p", n_p)
    y = sys.outputs(t_s, x_s, u_s, p_s)
    yf = ca.Function("y", [t_s, x_s, u_s, p_s], [y, ca.jacobian(y, x_s), ca.jacobian(y, p_s)])
    names = list(sys.output_names)

    def series(name):
        """value (n_t,) and d/dp (n_p, n_t) of a state or output."""
        if name in model.states.names:
            k = model.states.names.index(name)
            return X[k], S[k]
        k = names.index(name)
        vals, ders = np.zeros(times.size), np.zeros((n_p, times.size))
        for i_t, tt in enumerate(times):
            yv, yx, yp = yf(tt, X[:, i_t], U[:, i_t], p)
            yv, yx, yp = np.array(yv).ravel(), np.array(yx), np.array(yp)
            vals[i_t] = yv[k]
            ders[:, i_t] = yx[k] @ S[:, :, i_t] + yp[k]
        return vals, ders

    cache = {}

    def get(name):
        if name not in cache:
            cache[name] = series(name)
        return cache[name]

    deg = 180.0 / math.pi
    out = {}                                                 # column -> (value, d/dp (n_p,))
    for o in study.outcomes:
        cp = o.coordinate_path
        if o.kind in ("peak_angle", "min_angle", "final_angle", "range_of_motion", "time_to_target"):
            q, dq = get(cp + "/value")
            if o.kind == "final_angle":
                out[o.columns[0]] = (deg * q[-1], deg * dq[:, -1])
            elif o.kind in ("peak_angle", "min_angle"):
                k = int(np.argmax(q) if o.kind == "peak_angle" else np.argmin(q))
                out[o.columns[0]] = (deg * q[k], deg * dq[:, k])
            elif o.kind == "range_of_motion":
                a, b = int(np.argmax(q)), int(np.argmin(q))
                out[o.columns[0]] = (deg * (q[a] - q[b]), deg * (dq[:, a] - dq[:, b]))
            else:
                d = q - o.target
                hit = np.nonzero(np.sign(d[1:]) != np.sign(d[0]))[0]
                if hit.size == 0 or d[0] == 0:
                    out[o.columns[0]] = (math.nan, np.full(n_p, math.nan))
                else:
                    i = int(hit[0])
                    h = times[i + 1] - times[i]
                    den = d[i] - d[i + 1]
                    out[o.columns[0]] = (times[i] + h * d[i] / den, h * (d[i] * dq[:, i + 1] - d[i + 1] * dq[:, i]) / den ** 2)
        elif o.kind == "peak_speed":
            w, dw = get(cp + "/speed")
            k = int(np.argmax(np.abs(w)))
            out[o.columns[0]] = (deg * abs(w[k]), deg * np.sign(w[k]) * dw[:, k])
        elif o.kind in ("peak_tendon_force", "peak_activation"):
            key = "|tendon_force" if o.kind == "peak_tendon_force" else "/activation"
            for c, m in zip(o.columns, o.muscles):
                v, dv = get(f"/forceset/{m}{key}")
                k = int(np.argmax(v))
                out[c] = (v[k], dv[:, k])
        elif o.kind == "effort":
            acc, dacc = np.zeros(times.size), np.zeros((n_p, times.size))
            for m in o.muscles:
                a, da = get(f"/forceset/{m}/activation")
                acc, dacc = acc + a ** 2, dacc + 2 * a * da
            out["effort"] = (float(np.trapezoid(acc, times)), np.trapezoid(dacc, times, axis=1))
        else:                                                # rms_vs_baseline (not differentiable at 0), report
            for c in o.columns:
                out[c] = (math.nan, np.full(n_p, math.nan))
    rows = []
    space = ParameterSpace(model)
    for path in study.varied:
        if space.kind[path] != "system":
            continue
        j = model.parameters.names.index(path)
        v0 = p[j]
        for col, (y0, dy) in out.items():
            d = float(dy[j])
            rows.append({"parameter": path, "outcome": col, "baseline_value": y0, "derivative": d,
                         "elasticity": d * v0 / y0 if (y0 and math.isfinite(y0)) else math.nan})
    return pd.DataFrame(rows, columns=["parameter", "outcome", "baseline_value", "derivative", "elasticity"])

"""Sensitivity of the outcomes to the varied parameters.

* Local: central finite differences at the baseline, d outcome / d parameter (outcome units per
  SI unit of the parameter) and the elasticity (p / y) dy/dp (the % change of the outcome per %
  change of the parameter). The outcomes are peaks, crossing times and integrals of an adaptive
  integration in compiled C, which has no forward sensitivities, so finite differences are used
  for every task: relative step 1e-3 of the parameter (1 ms for the excitation delay, forward
  only since a delay is >= 0). Parameters that need a rebuilt model (passive-force fields) are
  left out unless asked for (each would compile the model twice).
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

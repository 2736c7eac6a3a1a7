"""The study's report: sensitivity tables, a figure per outcome, the scenarios' trajectories
over the baseline, and a one-page Markdown summary written for a clinician.

Files in the output folder: ``sensitivity_local.csv``, ``sensitivity_global.csv`` (Monte Carlo
studies), ``fig_OUTCOME.png`` (the outcome against each varied parameter: grid lines, sample
points, scenarios marked and named, the baseline as a star), ``fig_scenarios.png`` (the first
coordinate's angle and the tendon forces over time, each named scenario over the baseline) and
``summary.md``.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import MyodynError
from ..plot import MANY, draw_joint_limits, fit_title
from .execute import read_trajectory
from .spec import DELAY, ParameterSpace

_ANGLE_PARAMS = ("upper_limit", "lower_limit", "transition", "pennation_angle_at_optimal")


def _display(path, value):
    """A parameter value in the units people read (deg for angles, ms for the delay)."""
    if path == DELAY:
        return value * 1e3, "ms"
    if path.rsplit("/", 1)[-1] in _ANGLE_PARAMS:
        return np.degrees(value), "deg"              # a number or an array of them
    unit = {"max_isometric_force": "N", "optimal_fiber_length": "m", "tendon_slack_length": "m",
            "activation_time_constant": "s", "deactivation_time_constant": "s"}.get(path.rsplit("/", 1)[-1], "")
    return value, unit


def _label(path):
    if path == DELAY:
        return "excitation delay"
    parts = path.strip("/").split("/")
    return f"{parts[-2]} {parts[-1].replace('_', ' ')}" if len(parts) >= 2 else path


def _fmt(v, digits=4):
    return "n/a" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{digits}g}"


def outcome_figures(study, table, out):
    """One figure per outcome column: the outcome against each varied parameter."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    out = Path(out)
    files = []
    ok = table[table["status"] == "ok"]
    params = list(study.varied)
    base = ok[ok["case"] == "baseline"]
    grid, sample = ok[ok["group"] == "grid"], ok[ok["group"] == "sample"]
    scenarios = [c for c in study.cases if c.group == "scenario"]
    for o in study.outcomes:
        for col in o.columns:
            n = max(1, len(params))
            # one y axis for the panels (the same outcome): its tick labels once; margins fixed in inches (the
            # constrained layout's measuring pass over every text was half of a figure's time, 0.2 s)
            width, height = 4.2 * n, 3.6
            fig, axes = plt.subplots(1, n, figsize=(width, height), squeeze=False, sharey=True)
            fig.subplots_adjust(left=0.9 / width, right=1 - 0.2 / width, bottom=0.62 / height, top=1 - 0.5 / height,
                                wspace=0.1)
            for ax, p in zip(axes[0], params or [None]):
                if p is None:
                    ax.text(0.5, 0.5, "no parameter varied", ha="center", transform=ax.transAxes)
                    continue
                xs = lambda df: _display(p, df[p].to_numpy(dtype=float))[0]     # noqa: E731
                g = grid.sort_values(p)
                if len(g) and g[p].nunique() > 1:
                    ax.plot(xs(g), g[col], "o-", ms=4, color="tab:blue", label="grid")
                s = sample
                if len(s) and p in study.variations.sampled:
                    ax.plot(xs(s), s[col], ".", ms=4, alpha=0.5, color="tab:green", label="sample")
                changed = {c.id for c in scenarios if p in c.values}
                sc = ok[(ok["group"] == "scenario") & ok["case"].isin(changed)]
                for _, r in sc.iterrows():
                    x = _display(p, r[p])[0]
                    ax.plot([x], [r[col]], "s", color="tab:red", ms=6)
                    ax.annotate(r["case"], (x, r[col]), textcoords="offset points", xytext=(4, 4), fontsize=7)
                if len(base):
                    ax.plot(xs(base), base[col], "*", color="k", ms=12, label="baseline")
                unit = _display(p, 1.0)[1]
                ax.set_xlabel(f"{_label(p)}" + (f" ({unit})" if unit else ""))
                if ax is axes[0][0]:
                    ax.set_ylabel(f"{col}" + (f" ({o.unit})" if o.unit and o.unit != "-" else ""))
                ax.grid(alpha=0.3)
            if axes[0][0].get_legend_handles_labels()[1]:
                axes[0][0].legend(fontsize=7)
            fit_title(fig, f"{study.name}: {o.describe(col)}", fontsize=10)
            f = out / f"fig_{col.replace('/', '_').replace('|', '_')}.png"
            fig.savefig(f, dpi=110, pil_kwargs={"compress_level": 1})   # zlib's fastest: 4x less encoding time
            plt.close(fig)
            files.append(f.name)
    return files


def scenario_figure(study, table, out):
    """The first coordinate's angle and each muscle's tendon force over time: baseline and the
    named scenarios (from the kept trajectories)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    model = study.model
    cases = ["baseline"] + [c.id for c in study.cases if c.group == "scenario"]
    data = {c: read_trajectory(out, c) for c in cases}
    data = {c: d for c, d in data.items() if d is not None}
    if not data:
        return None
    coord = model.skeleton.coordinate_paths()[0] + "/value"
    forces = [f"/forceset/{m}|tendon_force" for m in model.muscle_names]
    panels = [coord] + [f for f in forces if any(f in d.columns for d in data.values())]
    fig, axes = plt.subplots(len(panels), 1, figsize=(7, 2.4 * len(panels) + 0.5), sharex=True, squeeze=False,
                             layout="constrained")
    colors = {c: "k" if c == "baseline" else f"C{k % 10}" for k, c in enumerate(cases)}   # one colour per case
    for ax, col in zip(axes[:, 0], panels):
        for c, d in data.items():
            if col not in d.columns:
                continue
            y = np.degrees(d[col]) if col == coord else d[col]
            ax.plot(d["time"], y, "-", color=colors[c], lw=2.2 if c == "baseline" else 1.4, label=c)
        ax.set_ylabel(f"{model.coordinate_names[0]} (deg)" if col == coord else
                      f"{col.split('/')[2].split('|')[0]} tendon force (N)")
        ax.grid(alpha=0.3)
    draw_joint_limits(axes[0, 0], model, model.coordinate_names[0])         # the baseline model's limits
    if len(data) > MANY:                     # many cases: the legend outside the data
        axes[0, 0].legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    else:
        axes[0, 0].legend(fontsize=8)
    axes[-1, 0].set_xlabel("time (s)")
    fit_title(fig, f"{study.name}: scenarios over the baseline", fontsize=10)
    f = Path(out) / "fig_scenarios.png"
    fig.savefig(f, dpi=110)
    plt.close(fig)
    return f.name


def write_report(study, table, out, progress=False, local=True):
    """Sensitivities, figures and ``summary.md`` into ``out``; returns the summary's path."""
    from .sensitivity import global_indices, local_sensitivities
    out = Path(out)
    # finite differences rerun the task 2 k + 1 times: by default not for optimizations (minutes each)
    local = local and bool(study.options.get("local_sensitivity", study.task_kind != "track"))
    if local and study.varied and progress:
        import sys
        print(f"local sensitivities: {2 * len(study.varied) + 1} more runs at the baseline", file=sys.stderr)
    loc = local_sensitivities(study) if (local and study.varied) else None
    if loc is not None and study.task_kind == "simulate":
        from .sensitivity import exact_local_sensitivities
        try:                   # the model's exact derivatives beside the finite differences
            ex = exact_local_sensitivities(study)
            loc = loc.merge(ex[["parameter", "outcome", "derivative", "elasticity"]], on=["parameter", "outcome"],
                            how="left", suffixes=("", "_exact"))
        except (ValueError, RuntimeError, MyodynError):
            pass
    if loc is not None:
        loc.to_csv(out / "sensitivity_local.csv", index=False)
    glob = global_indices(study, table) if study.variations.sampled else None
    if glob is not None:
        glob.to_csv(out / "sensitivity_global.csv", index=False)
    figs = outcome_figures(study, table, out)
    scen = scenario_figure(study, table, out)
    text = summary(study, table, loc, glob, figs, scen)
    (out / "summary.md").write_text(text)
    return out / "summary.md"


def summary(study, table, loc, glob, figs, scen_fig) -> str:
    """The one-page Markdown summary."""
    model = study.model
    space = ParameterSpace(model)
    n, ok = len(table), int((table["status"] == "ok").sum())
    cols = [(o, c) for o in study.outcomes for c in o.columns]
    task = {"simulate": "a forward simulation under the same muscle excitations",
            "inverse": "an inverse analysis of the same motion (which muscle forces produce it)",
            "track": "a tracking optimization (which excitations reproduce the motion)"}[study.task_kind]
    lines = [f"# Study: {study.name}", "",
             f"Model **{model.name}** ({', '.join(model.muscle_names)}; coordinate{'s' if len(model.coordinate_names) > 1 else ''} "
             f"{', '.join(model.coordinate_names)}). Every case is {task}; only the parameters listed change. "
             f"{n} cases, {ok} completed, {n - ok} failed.", ""]
    base = table[table["case"] == "baseline"]
    b = base.iloc[0] if len(base) else None
    if b is not None and b["status"] == "ok":
        lines += ["## Baseline (the unchanged model)", ""]
        for o, c in cols:
            unit = f" {o.unit}" if o.unit not in ("", "-") else ""
            lines.append(f"- {o.describe(c)}: **{_fmt(b[c])}{unit}**")
        lines.append("")
    scen = table[table["group"] == "scenario"]
    if len(scen) and b is not None and b["status"] == "ok":
        lines += ["## In short", ""]
        for _, r in scen.iterrows():
            case = next(c for c in study.cases if c.id == r["case"])
            change = "; ".join(_change_text(p, v, space.default[p]) for p, v in case.values.items())
            if r["status"] != "ok":
                lines.append(f"- **{r['case']}** ({change}): the simulation failed ({r['status'][:120]}).")
                continue
            said = []
            for o, c in cols[:3]:
                unit = f" {o.unit}" if o.unit not in ("", "-") else ""
                if not (math.isfinite(r[c]) and math.isfinite(b[c])):
                    said.append(f"the {o.describe(c)} is {_fmt(r[c])}{unit} (baseline {_fmt(b[c])}{unit})")
                    continue
                if _fmt(r[c]) == _fmt(b[c]):
                    said.append(f"the {o.describe(c)} stays at {_fmt(b[c])}{unit}")
                    continue
                verb = "rises" if r[c] > b[c] else "falls"
                said.append(f"the {o.describe(c)} {verb} from {_fmt(b[c])} to {_fmt(r[c])}{unit}")
            lines.append(f"- **{r['case']}** ({change}): " + "; ".join(said) + ".")
        lines.append("")
    if len(scen):
        lines += ["## What-if scenarios", "", "| scenario | change | " + " | ".join(c for _, c in cols) + " |",
                  "|---|---|" + "---|" * len(cols)]
        for _, r in scen.iterrows():
            case = next(c for c in study.cases if c.id == r["case"])
            change = "; ".join(_change_text(p, v, space.default[p]) for p, v in case.values.items())
            if r["status"] != "ok":
                lines.append(f"| {r['case']} | {change} | failed: {r['status']} |" + " |" * (len(cols) - 1))
                continue
            cells = []
            for o, c in cols:
                d = r[c] - b[c] if b is not None and b["status"] == "ok" else math.nan
                cells.append(f"{_fmt(r[c])} ({'+' if d >= 0 else ''}{_fmt(d, 3)})" if math.isfinite(d) else _fmt(r[c]))
            lines.append(f"| {r['case']} | {change} | " + " | ".join(cells) + " |")
        lines += ["", "In brackets: the change from the baseline, in the outcome's units "
                  "(" + ", ".join(f"{c} {o.unit}" for o, c in cols if o.unit and o.unit != "-") + ").", ""]
    for group, title in (("grid", "Parameter sweep"), ("sample", "Random sample (Monte Carlo)")):
        g = table[(table["group"] == group) & (table["status"] == "ok")]
        if not len(g):
            continue
        lines += [f"## {title}: {len(g)} cases", ""]
        for o, c in cols:
            v = g[c].dropna()
            if len(v):
                unit = f" {o.unit}" if o.unit not in ("", "-") else ""
                lines.append(f"- {o.describe(c)}: from {_fmt(v.min())} to {_fmt(v.max())}{unit}"
                             + (f" (median {_fmt(v.median())})" if group == "sample" else ""))
        lines.append("")
    if glob is not None and len(glob):
        lines += ["## Which parameter matters most (share of the outcome's spread it explains alone)", ""]
        for _, c in cols:
            gi = glob[glob["outcome"] == c].dropna(subset=["first_order_index"])
            if len(gi):
                top = gi.sort_values("first_order_index", ascending=False).iloc[0]
                lines.append(f"- {c}: {_label(top['parameter'])} explains {100 * top['first_order_index']:.0f} % "
                             f"(first-order index, {int(top['n'])} samples)")
        lines.append("")
    if loc is not None and len(loc):
        lines += ["## Local sensitivity at the baseline (% change of the outcome per % change of the parameter)", "",
                  "| parameter | " + " | ".join(c for _, c in cols) + " |", "|---|" + "---|" * len(cols)]
        for p in loc["parameter"].unique():
            sub = loc[loc["parameter"] == p].set_index("outcome")
            cells = []
            for _, c in cols:
                if c not in sub.index:
                    cells.append("n/a")
                elif p == DELAY:        # a delay has no relative change from 0: per ms
                    d = sub.loc[c, "derivative"] * 1e-3
                    cells.append(f"{_fmt(d, 3)} per ms" if math.isfinite(d) else "n/a")
                else:
                    el = sub.loc[c, "elasticity_exact"] if "elasticity_exact" in sub.columns else math.nan
                    cells.append(_fmt(el if math.isfinite(el) else sub.loc[c, "elasticity"], 3))
            lines.append(f"| {_label(p)} | " + " | ".join(cells) + " |")
        lines.append("")
    failed = table[table["status"] != "ok"]
    if len(failed):
        lines += ["## Failed cases", ""]
        for _, r in failed.head(10).iterrows():
            lines.append(f"- {r['case']}: {r['status']}")
        if len(failed) > 10:
            lines.append(f"- ... and {len(failed) - 10} more (see results.csv)")
        lines.append("")
    lines += ["## Files", "", "- `results.csv`, `results.parquet`: one row per case (parameters in SI units: N, m, s, rad)"]
    if scen_fig is not None:
        lines.append(f"- `{scen_fig}`: the scenarios' movement over the baseline")
    lines += [f"- `{f}`" for f in figs]
    if loc is not None:
        lines.append("- `sensitivity_local.csv`: derivatives and elasticities at the baseline (finite differences, and "
                     "from the model's exact derivatives where the task allows: `*_exact`)")
    if glob is not None:
        lines.append("- `sensitivity_global.csv`: first-order variance-based indices")
    lines.append("")
    return "\n".join(lines)


def _change_text(path, value, default):
    v, unit = _display(path, value)
    d0, _ = _display(path, default)
    rel = f" ({100 * (value / default - 1):+.0f} %)" if default not in (0, 0.0) else ""
    return f"{_label(path)} {_fmt(d0)} -> {_fmt(v)} {unit}{rel}".replace("  ", " ")

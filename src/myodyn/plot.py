"""Figures of results: joint angles (with the joints' limits), activations and excitations, tendon
forces, moment arms; the pieces every figure of myodyn shares.

Rules every figure keeps: one colour per muscle in every panel (:func:`muscle_colors`), the
coordinate's range and its CoordinateLimitForce limits drawn on angle panels
(:func:`draw_joint_limits`), with more than :data:`MANY` muscles one legend outside the data
(:func:`muscle_legend`), and titles wrapped to the figure's width (:func:`fit_title`) under a
constrained layout, so no text is cut. Lines carry a ``gid``: ``muscle:NAME`` for a muscle's line,
``limit:FORCE:lower|upper`` and ``range:COORDINATE:lower|upper`` for the limit lines.
"""
from __future__ import annotations

import math
import textwrap

#: above this many muscles the legend goes outside the axes (one for the figure)
MANY = 3


def muscle_colors(names) -> dict:
    """{muscle: colour}, fixed for one figure: tab10 in the model's order (tab20 beyond 10 muscles)."""
    from matplotlib import colormaps
    names = list(names)
    cmap = colormaps["tab10" if len(names) <= 10 else "tab20"]
    return {n: cmap(i % cmap.N) for i, n in enumerate(names)}


def _limits(model, coordinate):
    """[(gid prefix, label, (lower, upper) rad, line style)] of a coordinate: its range, and the
    limits of every CoordinateLimitForce on it (where its spring starts)."""
    from .forces import CoordinateLimitForce
    c = next(c for c in model.skeleton.coordinates if c.name == coordinate)
    out = [(f"range:{c.name}", "range", c.range, ":")]
    for f in model.passive_forces:
        if isinstance(f, CoordinateLimitForce) and f.coordinate == c.name:
            out.append((f"limit:{f.name}", f"{f.name} springs at", (f.lower_limit, f.upper_limit), "--"))
    return out


def draw_joint_limits(ax, model, coordinate, color="0.35"):
    """The coordinate's range (dotted) and its limit forces' limits (dashed, the zones beyond them
    shaded) as horizontal lines in degrees on ``ax``, each pair labelled with its values. A line far
    outside the plotted data (more than the data's span beyond it) is left out so it does not squash
    the curves, and its label says "(... off plot)". Returns {gid: value deg} of the lines drawn."""
    ys = [y for line in ax.get_lines() for y in line.get_ydata()]
    lo, hi = (min(ys), max(ys)) if ys else (-10.0, 10.0)
    reach = max(hi - lo, 20.0)
    drawn, zones = {}, []
    for prefix, name, pair, style in _limits(model, coordinate):
        values = [math.degrees(v) for v in pair]
        inside = [lo - reach <= v <= hi + reach for v in values]
        label = (f"{name} [{values[0]:.4g}, {values[1]:.4g}] deg" if prefix.startswith("range:")
                 else f"{name} {values[0]:.4g}, {values[1]:.4g} deg")
        off = [f"{v:.4g}" for v, ok in zip(values, inside) if not ok]
        if off:
            label += f" ({' and '.join(off)} off plot)"
        first = True
        for side, v, ok in zip(("lower", "upper"), values, inside):
            if ok:
                line = ax.axhline(v, color=color, ls=style, lw=1.0, label=label if first else None)
                line.set_gid(f"{prefix}:{side}")
                drawn[f"{prefix}:{side}"] = v
                first = False
        if first:
            ax.plot([], [], color=color, ls=style, lw=1.0, label=label)
        if prefix.startswith("limit:"):
            zones.append((prefix, values, inside))
    rng = [drawn.get(f"range:{coordinate}:lower"), drawn.get(f"range:{coordinate}:upper")]
    for prefix, values, inside in zones:           # shade from the spring's start to the range's end
        for k, (v, ok) in enumerate(zip(values, inside)):
            if ok:
                edge = rng[k] if rng[k] is not None else (v - reach if k == 0 else v + reach)
                ax.axhspan(min(v, edge), max(v, edge), color="tab:red", alpha=0.07, lw=0)
    ax.set_ylim(min([lo, *drawn.values()]) - 0.04 * reach, max([hi, *drawn.values()]) + 0.04 * reach)
    return drawn


def fit_title(fig, text, fontsize=12):
    """``fig.suptitle`` wrapped to the figure's width (no title is cut at the sides)."""
    width_pt = fig.get_figwidth() * 72.0
    chars = max(20, int(width_pt / (0.6 * fontsize)) - 4)
    return fig.suptitle(textwrap.fill(text, chars), fontsize=fontsize)


def muscle_legend(fig, axes, colors, styles=()):
    """The muscles' legend: inside each axis (best place) for up to :data:`MANY` muscles, else one
    legend right of the first of ``axes``, outside the data (the colours are the same in every panel).
    ``styles``: [(linestyle, label)] explaining line styles (e.g. activation solid, excitation dashed)."""
    from matplotlib.lines import Line2D
    handles = [Line2D([], [], color=c, lw=2, label=m) for m, c in colors.items()]
    handles += [Line2D([], [], color="k", ls=ls, lw=1.2, label=lab) for ls, lab in styles]
    if len(colors) <= MANY:
        for ax in axes:
            ax.legend(handles=handles, loc="best", fontsize="small")
        return None
    return axes[0].legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small",
                          title="muscles")


def angle_legend(ax, outside):
    """An angle panel's legend: inside (best place), or right of the axes when the figure has a
    column of legends there anyway (many muscles)."""
    if outside:
        return ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    return ax.legend(loc="best", fontsize="small")


def _tag(line, muscle):
    line.set_gid(f"muscle:{muscle}")
    return line


def plot_result(result, path=None, title=None):
    import matplotlib
    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    model = result.model
    t = result.time
    coords = model.coordinate_names
    per_coord = len(coords) <= 3
    n_angle = len(coords) if per_coord else 1
    many = len(model.muscles) > MANY
    fig, axes = plt.subplots(n_angle + 3, 1, figsize=(8 + (2 if many else 0), 2.5 * (n_angle + 3) + 0.6),
                             sharex=True, layout="constrained")
    colors = muscle_colors(model.muscle_names)
    for k, c in enumerate(coords):
        ax = axes[k if per_coord else 0]
        ax.plot(t, [math.degrees(v) for v in result[c]], "k", ls="-" if per_coord else ("-", "--", ":", "-.")[k % 4],
                lw=1.8, label="_" + c if per_coord else c)            # one coordinate per panel: its y label names it
        if per_coord:
            draw_joint_limits(ax, model, c)
            ax.set_ylabel(f"{c} (deg)")
            angle_legend(ax, many)
    if not per_coord:
        axes[0].set_ylabel("angle (deg)")
        angle_legend(axes[0], many)
    muscle_axes = axes[n_angle:]
    ax = muscle_axes[0]
    for m in model.muscles:
        _tag(ax.plot(t, result[f"/forceset/{m.name}|activation"], color=colors[m.name])[0], m.name)
        _tag(ax.plot(t, result[f"/forceset/{m.name}"], "--", color=colors[m.name], alpha=0.7)[0], m.name)
    ax.set_ylabel("activation, excitation")
    ax.set_ylim(-0.05, 1.05)
    ax = muscle_axes[1]
    for m in model.muscles:
        _tag(ax.plot(t, result[f"/forceset/{m.name}|tendon_force"], color=colors[m.name])[0], m.name)
    ax.set_ylabel("tendon force (N)")
    ax = muscle_axes[2]
    styles = ("-", "--", ":", "-.")
    for m in model.muscles:
        for k, c in enumerate(coords):
            r = result[f"/forceset/{m.name}|moment_arm_{c}"]
            if not r.any():                  # the muscle does not cross this joint
                continue
            _tag(ax.plot(t, 100 * r, styles[k % 4], color=colors[m.name])[0], m.name)
    ax.set_ylabel("moment arm (cm)")
    ax.set_xlabel("time (s)")
    line_styles = [("-", "activation"), ("--", "excitation")]
    if len(coords) > 1:
        line_styles += [(styles[k % 4], f"moment arm about {c}") for k, c in enumerate(coords)]
    if many:
        muscle_legend(fig, muscle_axes, colors, line_styles)
    else:
        muscle_legend(fig, muscle_axes[1:], colors)
        muscle_legend(fig, muscle_axes[:1], colors, line_styles[:2])
    fit_title(fig, title or f"{model.name}: forward simulation ({result.report.method})")
    if path is not None:
        fig.savefig(path, dpi=120)
        plt.close(fig)
    return fig


def plot_inverse(result, path=None, title=None):
    """Inverse result: per coordinate the moment the muscles must supply and its parts by source
    (inertial, gravity, passive, external; muscles and reserves where distributed), then the
    activations per muscle."""
    import matplotlib
    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    model = result.model
    t = result.time
    paths = model.skeleton.coordinate_paths()
    muscles = [m for m in model.muscle_names if f"/forceset/{m}/activation" in result]
    many = len(muscles) > MANY
    n = len(paths) + (1 if muscles else 0)
    fig, axes = plt.subplots(n, 1, figsize=(8 + (2 if many else 0), 3.2 * n + 0.6), sharex=True,
                             layout="constrained", squeeze=False)
    # sources in black and greys, told apart by line style: colours mean muscles only
    styles = (("moment", "k", "-", "net (muscles must supply)"),
              ("inertial_moment", "0.35", "--", "inertial M q'' + c"), ("gravity_moment", "0.35", "-.", "gravity"),
              ("passive_moment", "0.6", "--", "passive"),
              ("external_moment", "0.6", "-.", "external"), ("muscle_moment", "0.6", "-", "muscles (distributed)"),
              ("reserve_moment", "k", ":", "reserve"))
    sources = {}                             # one legend of the sources for every moment panel
    for ax, c, cp in zip(axes[:, 0], model.coordinate_names, paths):
        for key, color, ls, label in styles:
            name = f"{cp}|{key}"
            if name in result and (key in ("moment", "inertial_moment", "gravity_moment") or result[name].any()):
                lw = {"moment": 2.2, "muscle_moment": 4.0}.get(key, 1.4)
                sources[label] = ax.plot(t, result[name], ls, color=color, label=label, lw=lw,
                                         zorder=1.5 if key == "muscle_moment" else 2)[0]
        ax.set_ylabel(f"{c} moment (N m)")
    handles = [h for lab, h in sorted(sources.items(), key=lambda kv: [s[3] for s in styles].index(kv[0]))]
    if len(paths) > 1 or many:
        axes[0, 0].legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small",
                          title="moments")
    else:
        axes[0, 0].legend(handles=handles, loc="best", fontsize="small", ncol=2)
    if muscles:
        ax = axes[-1, 0]
        colors = muscle_colors(model.muscle_names)
        for m in muscles:
            _tag(ax.plot(t, result[f"/forceset/{m}/activation"], color=colors[m])[0], m)
        ax.set_ylabel("activation")
        ax.set_ylim(-0.05, 1.05)
        muscle_legend(fig, [ax], {m: colors[m] for m in muscles})
    axes[-1, 0].set_xlabel("time (s)")
    fit_title(fig, title or f"{model.name}: inverse ({result.report.method})")
    if path is not None:
        fig.savefig(path, dpi=120)
        plt.close(fig)
    return fig

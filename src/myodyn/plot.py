"""Figures of results: joint angles, activations and excitations, tendon forces, moment arms."""
from __future__ import annotations

import math


def plot_result(result, path=None, title=None):
    import matplotlib
    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    model = result.model
    t = result.time
    fig, axes = plt.subplots(4, 1, figsize=(8, 10 if len(model.muscles) <= 2 else 12), sharex=True,
                             constrained_layout=True)
    ax = axes[0]
    for c in model.coordinate_names:
        ax.plot(t, [math.degrees(v) for v in result[c]], label=c)
    ax.set_ylabel("angle (deg)")
    ax.legend(loc="best")
    ax = axes[1]
    for m in model.muscles:
        line, = ax.plot(t, result[f"/forceset/{m.name}|activation"], label=f"{m.name} activation")
        ax.plot(t, result[f"/forceset/{m.name}"], "--", color=line.get_color(), alpha=0.6, label=f"{m.name} excitation")
    ax.set_ylabel("activation, excitation")
    ax.set_ylim(-0.05, 1.05)
    ax.legend(loc="best", fontsize="small", ncol=2 if len(model.muscles) > 2 else 1)
    ax = axes[2]
    for m in model.muscles:
        ax.plot(t, result[f"/forceset/{m.name}|tendon_force"], label=m.name)
    ax.set_ylabel("tendon force (N)")
    ax.legend(loc="best")
    ax = axes[3]
    several = len(model.coordinate_names) > 1
    for m in model.muscles:
        for c in model.coordinate_names:
            r = result[f"/forceset/{m.name}|moment_arm_{c}"]
            if not r.any():                  # the muscle does not cross this joint
                continue
            ax.plot(t, 100 * r, label=f"{m.name} about {c}" if several else m.name)
    ax.set_ylabel("moment arm (cm)")
    ax.set_xlabel("time (s)")
    ax.legend(loc="best", fontsize="small", ncol=2 if several else 1)
    fig.suptitle(title or f"{model.name}: forward simulation ({result.report.method})")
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
    n = len(paths) + (1 if muscles else 0)
    fig, axes = plt.subplots(n, 1, figsize=(8, 3.2 * n), sharex=True, constrained_layout=True, squeeze=False)
    styles = (("moment", "k", "-", "net (muscles must supply)"), ("inertial_moment", "C0", "--", "inertial M q'' + c"),
              ("gravity_moment", "C1", "--", "gravity"), ("passive_moment", "C2", "--", "passive"),
              ("external_moment", "C4", "--", "external"), ("muscle_moment", "C3", ":", "muscles (distributed)"),
              ("reserve_moment", "C5", ":", "reserve"))
    for ax, c, cp in zip(axes[:, 0], model.coordinate_names, paths):
        for key, color, ls, label in styles:
            name = f"{cp}|{key}"
            if name in result and (key in ("moment", "inertial_moment", "gravity_moment") or result[name].any()):
                ax.plot(t, result[name], ls, color=color, label=label, lw=2 if key == "moment" else 1.2)
        ax.set_ylabel(f"{c} moment (N m)")
        ax.legend(loc="best", fontsize="small", ncol=2)
    if muscles:
        ax = axes[-1, 0]
        for m in muscles:
            ax.plot(t, result[f"/forceset/{m}/activation"], label=m)
        ax.set_ylabel("activation")
        ax.set_ylim(-0.05, 1.05)
        ax.legend(loc="best", fontsize="small", ncol=2 if len(muscles) > 3 else 1)
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle(title or f"{model.name}: inverse ({result.report.method})")
    if path is not None:
        fig.savefig(path, dpi=120)
        plt.close(fig)
    return fig

"""Figures (issue 13, item 5): joint limits on angle panels, one colour per muscle in every panel,
legends outside the data with many muscles, no text outside the figure (checked by the renderer)."""
import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.colors import to_rgba  # noqa: E402
from matplotlib.text import Text  # noqa: E402

import myodyn  # noqa: E402
from myodyn.forces import CoordinateLimitForce  # noqa: E402


@pytest.fixture(scope="module")
def elbow_run():
    model = myodyn.load("elbow")
    exc = {"flexor": myodyn.PulseTrain(start=0.2, width=0.3, period=1.0, amplitude=0.39, baseline=0.01),
           "extensor": 0.01}
    return myodyn.simulate(model, exc, t_end=0.8, initial={"elbow_flexion": math.radians(30)}, output_dt=0.005)


@pytest.fixture(scope="module")
def arm2_run():
    model = myodyn.load("arm2")
    exc = {m: myodyn.Step(time=0.1, before=0.01, after=0.1 + 0.05 * i) for i, m in enumerate(model.muscle_names)}
    return myodyn.simulate(model, exc, t_end=0.4, initial={"elbow_flexion": 0.5}, output_dt=0.005)


def texts_outside(fig):
    """What is drawn outside the figure: the figure's tight box (every axis with the ticks it draws,
    labels, legends, titles) against its own box, and each title, label and legend on its own, as
    the renderer places them (pixels)."""
    fig.canvas.draw()
    renderer, box = fig.canvas.get_renderer(), fig.bbox
    items = [fig._suptitle] + [t for ax in fig.axes for t in (ax.title, ax.xaxis.label, ax.yaxis.label)]
    items += [lg for lg in [*fig.legends, *(ax.get_legend() for ax in fig.axes)] if lg is not None]
    out = []
    for t in items:
        if t is None or not t.get_visible() or (isinstance(t, Text) and not t.get_text().strip()):
            continue
        e = t.get_window_extent(renderer)
        if e.x0 < box.x0 - 1 or e.x1 > box.x1 + 1 or e.y0 < box.y0 - 1 or e.y1 > box.y1 + 1:
            out.append(t.get_text() if isinstance(t, Text) else repr(t))
    tight = fig.get_tightbbox(renderer).transformed(fig.dpi_scale_trans)
    if tight.x0 < box.x0 - 1 or tight.x1 > box.x1 + 1 or tight.y0 < box.y0 - 1 or tight.y1 > box.y1 + 1:
        out.append(f"drawn extent {tight} beyond the figure {box}")
    return out


def muscle_lines(fig):
    """{muscle: {colour}} over every muscle line (gid ``muscle:NAME``) of every panel, and the
    number of panels holding muscle lines."""
    colours, panels = {}, 0
    for ax in fig.axes:
        lines = [ln for ln in ax.get_lines() if (ln.get_gid() or "").startswith("muscle:")]
        panels += bool(lines)
        for ln in lines:
            colours.setdefault(ln.get_gid()[7:], set()).add(to_rgba(ln.get_color())[:3])
    return colours, panels


def limit_lines(ax):
    return {ln.get_gid(): ln.get_ydata()[0] for ln in ax.get_lines()
            if (ln.get_gid() or "").startswith(("limit:", "range:"))}


def test_angle_panel_draws_range_and_limit_force(elbow_run):
    fig = elbow_run.plot()
    model = elbow_run.model
    (force,) = [f for f in model.passive_forces if isinstance(f, CoordinateLimitForce)]
    c = model.skeleton.coordinates[0]
    got = limit_lines(fig.axes[0])
    assert got == pytest.approx({"range:elbow_flexion:lower": math.degrees(c.range[0]),
                                 "range:elbow_flexion:upper": math.degrees(c.range[1]),
                                 f"limit:{force.name}:lower": math.degrees(force.lower_limit),
                                 f"limit:{force.name}:upper": math.degrees(force.upper_limit)}, rel=1e-12)
    lo, hi = fig.axes[0].get_ylim()
    assert lo < math.degrees(c.range[0]) and hi > math.degrees(c.range[1])      # the lines are in view
    for ax in fig.axes[1:]:
        assert not limit_lines(ax)
    plt.close(fig)


def test_six_muscles_one_colour_each_in_every_panel_and_legend_outside(arm2_run):
    fig = arm2_run.plot()
    colours, panels = muscle_lines(fig)
    assert panels == 3 and set(colours) == set(arm2_run.model.muscle_names)
    assert all(len(c) == 1 for c in colours.values()), colours
    assert len({next(iter(c)) for c in colours.values()}) == 6                  # six different colours
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    legends = [ax.get_legend() for ax in fig.axes
               if ax.get_legend() and ax.get_legend().get_title().get_text() == "muscles"]
    assert len(legends) == 1
    box = legends[0].get_window_extent(r)
    for ax in fig.axes:                                   # outside every panel's data area
        assert not box.overlaps(ax.get_window_extent(r)), ax.get_ylabel()
    for k, c in enumerate(arm2_run.model.coordinate_names):                   # one angle panel per coordinate
        ax = fig.axes[k]
        assert ax.get_ylabel() == f"{c} (deg)"
        (force,) = [f for f in arm2_run.model.passive_forces if f.coordinate == c]
        drawn, lo, hi = limit_lines(ax), *ax.get_ylim()
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        coord = next(x for x in arm2_run.model.skeleton.coordinates if x.name == c)
        for gid, value in ((f"range:{c}:lower", coord.range[0]), (f"range:{c}:upper", coord.range[1]),
                           (f"limit:{force.name}:lower", force.lower_limit),
                           (f"limit:{force.name}:upper", force.upper_limit)):
            if gid in drawn:                                   # a line in view, or named as off the plot
                assert lo <= drawn[gid] <= hi and drawn[gid] == pytest.approx(math.degrees(value), rel=1e-12)
            else:
                name, v = "range" if gid.startswith("range:") else gid.split(":")[1], f"{math.degrees(value):.4g}"
                assert any(lab.startswith(name) and lab.endswith("off plot)") and v in lab.rsplit("(", 1)[1]
                           for lab in labels), (gid, labels)
        assert f"limit:{force.name}:lower" in drawn                                # -20 / 5 deg: near the data
    assert not texts_outside(fig)
    plt.close(fig)


def test_demo_figure_text_inside(elbow_run):
    fig = elbow_run.plot(title="elbow: " + "a long title that would run past both edges of the figure " * 3)
    assert not texts_outside(fig)
    plt.close(fig)


def test_renderer_check_catches_a_cut_title():
    """The check above can fail: an unwrapped long suptitle leaves the figure."""
    fig = plt.figure(figsize=(4, 3))
    fig.suptitle("x" * 200)
    assert texts_outside(fig)
    plt.close(fig)


def test_inverse_figures(arm2_run, elbow):
    r = myodyn.inverse(elbow, lambda t: 0.8 + 0.5 * np.sin(2 * np.pi * t), times=np.linspace(0, 1, 51),
                       method=myodyn.StaticOptimization(reserves=1.0))
    fig = r.plot()
    assert not texts_outside(fig)
    moment_colours = {to_rgba(ln.get_color())[:3] for ln in fig.axes[0].get_lines()}
    colours, _ = muscle_lines(fig)
    assert not moment_colours & {next(iter(c)) for c in colours.values()}      # colours mean muscles only
    plt.close(fig)
    motion = {c: arm2_run[c] for c in arm2_run.model.coordinate_names}
    r = myodyn.inverse(arm2_run.model, lambda t: np.array([np.interp(t, arm2_run.time, motion[c]) for c in motion]),
                       times=arm2_run.time[::4])
    fig = r.plot()
    colours, panels = muscle_lines(fig)
    assert panels == 1 and len(colours) == 6 and all(len(c) == 1 for c in colours.values())
    assert not texts_outside(fig)
    plt.close(fig)


def test_tracking_figure(elbow):
    from myodyn.tracking import TrackingProblem, minimum_jerk, track
    target = minimum_jerk("elbow_flexion", math.radians(30), math.radians(90), 0.0, 0.5)
    r = track(elbow, TrackingProblem(target=target, mesh=8, max_iter=30))
    fig = r.plot()
    assert "tracking by collocation" in fig._suptitle.get_text()
    assert not texts_outside(fig)
    assert len(limit_lines(fig.axes[0])) == 4
    colours, panels = muscle_lines(fig)
    assert panels == 3 and all(len(c) == 1 for c in colours.values())
    angle_colours = {to_rgba(ln.get_color())[:3] for ln in fig.axes[0].get_lines()}
    assert not angle_colours & {next(iter(c)) for c in colours.values()}
    plt.close(fig)


def test_study_figures(tmp_path, monkeypatch):
    """Every figure a study writes, checked by the renderer as it is saved: no text outside; the
    scenario figure's angle panel carries the joint limits, one colour per case in every panel."""
    import matplotlib.figure

    from myodyn.study import run, study_from_dict

    seen = {}
    save = matplotlib.figure.Figure.savefig

    def checked_save(fig, path, *a, **kw):
        seen[str(path).rsplit("/", 1)[-1]] = (texts_outside(fig), limit_lines(fig.axes[0]),
                                              [{ln.get_label(): to_rgba(ln.get_color()) for ln in ax.get_lines()
                                                if not (ln.get_gid() or "").startswith(("limit:", "range:"))}
                                               for ax in fig.axes])
        return save(fig, path, *a, **kw)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", checked_save)
    task = {"simulate": {"t_end": 0.3, "initial": {"elbow_flexion": "30deg"},
                         "excitations": {"flexor": 0.4, "extensor": 0.01}}}
    scenarios = {f"weak_{k}": f"flexor.max_isometric_force *= {k / 10}" for k in (2, 4, 6, 8)}
    study = study_from_dict({"model": "elbow", "task": task,
                             "vary": {"scenarios": scenarios, "grid": {"flexor/max_isometric_force": {"scale": [0.5, 1.0]}}},
                             "outcomes": ["peak_angle", "peak_tendon_force"]}, source="figures")
    run(study, tmp_path / "out", workers=1, progress=False)
    assert {"fig_scenarios.png", "fig_peak_angle.png", "fig_peak_tendon_force.flexor.png"} <= set(seen)
    for name, (outside, _, _) in seen.items():
        assert not outside, (name, outside)
    _, limits, panels = seen["fig_scenarios.png"]
    assert len(limits) == 4
    cases = ["baseline"] + [f"weak_{k}" for k in (2, 4, 6, 8)]
    for lines in panels:                       # the same case has the same colour in every panel
        assert {c: lines[c] for c in cases} == {c: panels[0][c] for c in cases}
    assert len({panels[0][c] for c in cases}) == len(cases)

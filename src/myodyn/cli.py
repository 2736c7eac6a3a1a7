"""Command line: ``myodyn simulate | inverse | track | run | study | demo | equations | inspect | models``.

    myodyn simulate MODEL --excitations EXC.csv|EXC.sto|CONTROLS.xml --t-end T [--init elbow_flexion=30deg]...
                    [--initial-states STATES.sto]
                    [--dt 0.001] [--rtol R] [--atol A] [--integrator auto|rosenbrock|dopri5|bdf|adams|rk4] [--step H]
                    [--out OUT.csv|OUT.sto] [--plot OUT.png] [--verbose|--quiet]
    myodyn inverse MODEL --motion MOTION.mot|.sto|.csv [--method static|dynamic|id] [--in-degrees]
                   [--filter butterworth|spline|none] [--cutoff 6] [--exponent 2] [--reserves N_m]
                   [--out OUT.csv|OUT.sto] [--plot OUT.png] [--verbose|--quiet]
    myodyn track MODEL --target TARGET.csv|.sto [--problem PROBLEM.yaml]
                 [--method collocation|shooting|pattern|cmaes] [--mesh 50] [--scheme hermite-simpson|trapezoidal]
                 [--tol 1e-6] [--max-iter 1000] [--out SOL.csv|SOL.sto] [--report REPORT.json] [--plot OUT.png]
                 [--verbose|--quiet]
    myodyn demo [--out-dir DIR] [--verbose|--quiet]
    myodyn --version
    myodyn study STUDY.yaml --out DIR [--workers N] [--scheduler tcp://HOST:8786] [--trajectories] [--quiet]
    myodyn run SETUP.xml [--dt 0.001] [--skip-unsupported] [--verbose|--quiet]
                   (OpenSim ForwardTool, InverseDynamicsTool, AnalyzeTool + StaticOptimization setups)
    myodyn equations MODEL [--latex]
    myodyn inspect MODEL [--points 11]
    myodyn models [--copy DIR [NAME...] [--force]]

Progress (``myodyn.progress``): lines on stderr by default (a model compiling, each solver stage),
``--verbose`` adds the solvers' own output (stdout), ``--quiet`` leaves only the results' summary.
Doubtful values (:class:`myodyn.validate.MyodynWarning`) print ``myodyn: warning: ...``; ``--strict``
(anywhere on the line) makes them errors. Outputs are checked before any work (:mod:`myodyn.outputs`).
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from .errors import InputError, MyodynError
from .quantities import argparse_type as _q
from .tolerances import DEFAULT_ATOL, DEFAULT_RTOL


def _parse_init(items, model):
    """``NAME=VALUE``, VALUE with its unit as the state's kind asks (:mod:`myodyn.quantities`):
    angles ``30deg`` or ``0.52rad``, speeds ``deg/s`` or ``rad/s``, fiber lengths ``m``/``cm``/``mm``,
    activations and normalised tendon forces plain numbers."""
    from .quantities import parse, state_kind
    out = {}
    for item in items:
        if "=" not in item:
            raise InputError(f"--init {item!r}: expected NAME=VALUE, e.g. elbow_flexion=30deg")
        name, value = (s.strip() for s in item.split("=", 1))
        try:
            kind = state_kind(model, name)
        except InputError as e:
            raise InputError(f"--init {item}: {e}") from None
        out[name] = parse(value, kind, f"--init {item}")
    return out


def _check_outputs(a, default_out, report=False):
    """--out (or its default), --plot (and --report) checked before any work (:mod:`myodyn.outputs`)."""
    from .outputs import check_output
    check_output(a.out or default_out, "table", "--out")
    if getattr(a, "plot", None):
        check_output(a.plot, "figure", "--plot")
    if report and a.report:
        check_output(a.report, "report", "--report")


def _cmd_simulate(a):
    import myodyn
    from .io.excitations import read_excitations

    model = _load(a)
    _check_outputs(a, f"{model.name}_simulation.csv")
    exc = read_excitations(a.excitations, model) if a.excitations else None
    initial = _parse_init(a.init, model)
    if a.integrator == "auto":
        from .simulate import default_integrator
        integrator = default_integrator(a.rtol, a.atol)
    elif a.integrator == "rk4":
        integrator = myodyn.RK4(step=a.step)
    elif a.integrator in ("rosenbrock", "dopri5"):         # the compiled library's methods, one of them throughout
        integrator = myodyn.Rosenbrock(rtol=a.rtol, atol=a.atol, method=a.integrator)
    else:
        integrator = myodyn.Adaptive(rtol=a.rtol, atol=a.atol, method=a.integrator, jit=a.jit)
    result = myodyn.simulate(model, exc, t_end=a.t_end, initial=initial, output_dt=a.dt, integrator=integrator,
                             initial_states=a.initial_states)
    return _finish(a, result, f"{model.name}_simulation.csv", f"{model.name}: simulated {a.t_end:g} s")


def _result_path(a, default_out, success):
    """Where :func:`_finish` writes a result: --out (else ``default_out``), as NAME.failed.EXT if it failed."""
    out = Path(a.out) if a.out else Path(default_out)
    return out if success else out.with_name(f"{out.stem}.failed{out.suffix}")


def _finish(a, result, default_out, summary):
    """Write the result (--out, else ``default_out``) and its figure (--plot); 0 if it succeeded. A failed
    result is kept, but not under the name asked for: beside it as NAME.failed.EXT (exit status 1)."""
    from .outputs import write_or_keep
    out = _result_path(a, default_out, result.success)
    print(f"{summary}; {result.report}")
    write_or_keep(result.write, out, "result table")
    print(f"wrote {out} ({len(result.time)} rows, {len(result.names) + 1} columns)")
    if a.plot:
        write_or_keep(result.plot, a.plot, "figure")
        print(f"wrote {a.plot}")
    return 0 if result.success else 1


def _cmd_demo(a):
    import numpy as np

    import myodyn
    from .io.excitations import read_excitations

    from .outputs import check_folder
    out = check_folder(a.out_dir, "--out-dir")
    out.mkdir(parents=True, exist_ok=True)
    model = myodyn.load("elbow")
    t = np.round(np.arange(0, 1.5001, 0.01), 10)
    flexor = myodyn.PulseTrain(start=0.2, width=0.3, period=1.0, amplitude=0.39, baseline=0.01)(t)
    extensor = myodyn.PulseTrain(start=0.9, width=0.2, period=1.0, amplitude=0.29, baseline=0.01)(t)
    exc_path = out / "excitations.csv"
    with open(exc_path, "w") as f:
        f.write("time,flexor,extensor\n")
        for row in zip(t, flexor, extensor):
            f.write(",".join(f"{v:.6g}" for v in row) + "\n")
    result = myodyn.simulate(model, read_excitations(exc_path, model), t_end=1.5,
                             initial={"elbow_flexion": math.radians(30.0)}, output_dt=0.001)
    csv_path, png_path = out / "elbow_demo.csv", out / "elbow_demo.png"
    result.write(csv_path)
    result.plot(png_path, title="elbow: flexor burst 0.2-0.5 s, extensor burst 0.9-1.1 s")
    q = np.degrees(result["elbow_flexion"])
    print(f"elbow demo: flexor burst 0.2-0.5 s, extensor burst 0.9-1.1 s, start at 30 deg")
    print(f"  elbow flexion: min {q.min():.1f} deg, max {q.max():.1f} deg (at {result.time[q.argmax()]:.3f} s), "
          f"final {q[-1]:.1f} deg")
    print(f"  peak flexor tendon force {result['flexor|tendon_force'].max():.0f} N")
    print(f"  {result.report}")
    print(f"wrote {exc_path}, {csv_path}, {png_path} in folder {out.resolve()}")
    print(f"same run from the command line: myodyn simulate elbow --excitations {exc_path} --t-end 1.5 "
          f"--init elbow_flexion=30deg --out {csv_path} --plot {png_path}")
    return 0


def _load(a):
    """The command's model; muscles left out with --skip-unsupported are reported on stderr."""
    import myodyn
    model = myodyn.load(a.model, skip_unsupported=getattr(a, "skip_unsupported", False))
    for name, why in model.omitted.items():
        print(f"myodyn: left out muscle {name}: {why}", file=sys.stderr)
    return model


def _parse_reserves(items):
    """``--reserves 1`` (every free coordinate, N m) or ``--reserves elbow_flexion=10`` (repeatable);
    values in N m, or with the unit (``10N*m``)."""
    from .quantities import parse
    if not items:
        return None
    if len(items) == 1 and "=" not in items[0]:
        return parse(items[0], "moment", "--reserves")
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep:
            raise InputError(f"--reserves {item!r}: with several reserves each is COORDINATE=OPTIMAL_FORCE (N m)")
        out[name.strip()] = parse(value, "moment", f"--reserves {item}")
    return out


def _cmd_inverse(a):
    import myodyn
    from .inverse import Butterworth, Interpolate, SmoothingSpline

    model = _load(a)
    _check_outputs(a, f"{model.name}_inverse.csv")
    if a.filter == "none":
        smoothing = Interpolate()
    elif a.filter == "spline":
        smoothing = SmoothingSpline(lam=a.spline_lambda)
    else:
        smoothing = Butterworth(cutoff=a.cutoff)
    if a.method == "static":
        method = myodyn.StaticOptimization(exponent=a.exponent, reserves=_parse_reserves(a.reserves),
                                           passive_fiber_force=not a.no_passive_fiber_force)
    elif a.method == "id":
        method = None
    else:
        from .inverse.dynamic import REPLAY_TOLERANCE
        tolerance = REPLAY_TOLERANCE if a.replay_tolerance is None else math.degrees(a.replay_tolerance)   # deg
        method = myodyn.DynamicOptimization(reserves=_parse_reserves(a.reserves), mesh_interval=a.mesh_interval,
                                            initial_state=a.initial_state, replay_tolerance=tolerance)
    in_degrees = True if a.in_degrees else (False if a.in_radians else None)
    result = myodyn.inverse(model, a.motion, method=method, smoothing=smoothing, in_degrees=in_degrees)
    code = _finish(a, result, f"{model.name}_inverse.csv",
                   f"{model.name}: inverse over {result.time[0]:g}..{result.time[-1]:g} s")
    if a.method == "dynamic" and code == 0:
        out = a.out or f"{model.name}_inverse.csv"
        print(f"replay: myodyn simulate {a.model} --excitations {out} --initial-states {out} --t-end "
              f"{result.time[-1] - result.time[0]:g}" + (f" (the motion starts at t = {result.time[0]:g} s; simulate "
                                                         "starts at 0)" if result.time[0] != 0 else ""))
    if a.method == "dynamic" and "open_loop_growth_rate" in result.report.stats:
        out = _result_path(a, f"{model.name}_inverse.csv", result.success)
        print(f"closed-loop check (tracking the motion from these excitations): myodyn track {a.model} --target "
              f"{a.motion} --guess {out} --mesh {max(10, round((result.time[-1] - result.time[0]) / 0.01))}")
    return code


def _cmd_track(a):
    from dataclasses import replace

    from .tracking import TrackingProblem, load_problem, read_target, track

    from .outputs import write_or_keep

    model = _load(a)
    _check_outputs(a, f"{model.name}_tracking.csv", report=True)
    target = read_target(a.target) if a.target else None
    problem = load_problem(a.problem, target=target) if a.problem else TrackingProblem(target=target)
    changes = {k: v for k, v in (("mesh", a.mesh), ("scheme", a.scheme), ("tol", a.tol), ("max_iter", a.max_iter))
               if v is not None}
    if a.method in ("pattern", "cmaes") and {"tol", "max_iter"} & set(changes):
        raise InputError(f"--tol and --max-iter set the IPOPT/SLSQP solvers of collocation and shooting; --method "
                         f"{a.method} stops on its mesh size or evaluation budget instead")
    if a.tol is not None and not 0 < a.tol < 1:
        raise InputError(f"--tol {a.tol:g}: the solver tolerance must be a number in (0, 1), e.g. 1e-6")
    if a.max_iter is not None and a.max_iter < 1:
        raise InputError(f"--max-iter {a.max_iter}: the iteration cap must be an integer >= 1, e.g. 1000")
    problem = replace(problem, **changes) if changes else problem
    options = {"solver": a.solver} if a.method == "shooting" and a.solver else {}
    if a.guess:
        if a.method != "collocation":
            raise InputError(f"--guess {a.guess}: an initial guess from a table is for --method collocation")
        options["guess"] = a.guess
    r = track(model, problem, method=a.method, **options)
    if a.method in ("collocation", "shooting"):
        origin = {k: "command line" if k in changes else ("problem file" if a.problem else "default")
                  for k in ("tol", "max_iter")}
        print(f"solver settings: tol {problem.tol:g} ({origin['tol']}), max_iter {problem.max_iter} "
              f"({origin['max_iter']})")
    print(f"{model.name}: {r.report}")
    out = Path(a.out) if a.out else Path(f"{model.name}_tracking.csv")
    write_or_keep(r.write, out, "solution table")
    nq = len(model.coordinate_names)
    init = " ".join(f"--init {c}={math.degrees(r.states[j, 0]):.6g}deg" for j, c in enumerate(model.coordinate_names))
    init += "".join(f" --init {c}/speed={math.degrees(r.states[nq + j, 0]):.6g}deg/s"
                    for j, c in enumerate(model.coordinate_names) if r.states[nq + j, 0] != 0.0)
    print(f"wrote {out} ({r.time.size} rows; replay: myodyn simulate {a.model} --excitations {out} "
          f"--t-end {r.time[-1] - r.time[0]:g} {init})")
    if a.report:
        write_or_keep(r.write_report, a.report, "report")
        print(f"wrote {a.report}")
    if a.plot:
        write_or_keep(r.plot, a.plot, "figure")
        print(f"wrote {a.plot}")
    return 0 if r.success else 1


def _cmd_equations(a):
    import myodyn
    print(_load(a).equations(latex=a.latex))
    return 0


def _cmd_inspect(a):
    import numpy as np

    import myodyn
    from .limits import MAX_INSPECT_POINTS, check_count

    if a.points < 1:                   # checked before the model is built
        raise InputError(f"inspect --points: at least 1 pose per coordinate, got {a.points}")
    check_count("poses per coordinate", a.points, MAX_INSPECT_POINTS, "inspect --points")
    model = _load(a)
    sk, sys_, p = model.skeleton, model.system, model.parameter_values
    print(f"{model!r}\nsource: {model.source}\ngravity: {' '.join(f'{g:g}' for g in sk.gravity)} m/s^2")
    print("\nbodies:")
    for b in sk.bodies:
        print(f"  {b.name}: mass {b.mass:g} kg, centre of mass {b.mass_center} m, inertia {b.inertia} kg m^2")
    print("coordinates:")
    for j, c in zip(sk.joints, sk.coordinates):
        flags = ", ".join(f for f, on in (("clamped", c.clamped), ("locked", c.locked)) if on) or "free"
        print(f"  {c.name} (joint {j.name}, {j.parent} -> {j.child}): default {math.degrees(c.default_value):g} deg, "
              f"range [{math.degrees(c.range[0]):g}, {math.degrees(c.range[1]):g}] deg, {flags}")
    print("muscles:")
    for m in model.muscles:
        print(f"  {m.name}: F_M0 {m.max_isometric_force:g} N, l_M_opt {m.optimal_fiber_length:g} m, "
              f"l_T_slack {m.tendon_slack_length:g} m, v_max {m.max_contraction_velocity:g} l_opt/s, "
              f"pennation {math.degrees(m.pennation_angle_at_optimal):g} deg; curves {m.curves.name}, "
              f"{m.formulation.kind}, activation {m.activation.kind}; {len(m.path.points)} path points")
    for f in model.passive_forces:
        print(f"passive: {f.name} on {f.coordinate}: {f.equation()[0]}")
    for name in model.omitted:
        print(f"left out (--skip-unsupported): {name}")
    for j, c in enumerate(sk.coordinates):
        grid = np.linspace(c.range[0], c.range[1], a.points)
        print(f"\nover {c.name} (others at their defaults): musculotendon length l_MT (m) and moment arm r (cm)")
        print(f"  {'deg':>7}" + "".join(f"  {m.name[:10]:>10} l_MT {'r':>6}" for m in model.muscles))
        for v in grid:
            x = np.array([cc.default_value for cc in sk.coordinates])
            x[j] = v
            row = f"  {math.degrees(v):7.1f}"
            for m in model.muscles:
                f = sys_.muscle_functions[m.name]
                r = float(f.moment_arms(x, p)[j])
                row += f"  {float(f.length(x, p)):15.5f} {100 * r:6.3f}"
            print(row)
    return 0


def _cmd_study(a):
    from .outputs import check_folder
    from .study import read_study, run
    from .study.execute import check_execution
    check_execution(a.workers, a.scheduler)
    check_folder(a.out, "--out")
    study = read_study(a.study)
    table = run(study, a.out, workers=a.workers, scheduler=a.scheduler, trajectories=a.trajectories,
                progress=_progress(a) is not False, report=not a.no_report)
    failed = int((table["status"] != "ok").sum())
    print(f"{study.name}: {len(table)} cases ({failed} failed); wrote {Path(a.out) / 'results.csv'}"
          + ("" if a.no_report else f" and {Path(a.out) / 'summary.md'}"))
    return 0


def _cmd_run(a):
    from .tools import run_setup
    run = run_setup(a.setup, skip_unsupported=a.skip_unsupported, output_dt=a.dt)
    print(run.summary())
    return 0 if run.success else 1


def _cmd_models(a):
    from . import models
    if a.copy is None:
        if a.names or a.force:
            raise InputError("models: names and --force go with --copy DIR")
        for name in a.names or models.names():
            print(models.describe(name))
        return 0
    written = models.copy(a.copy, a.names, force=a.force)
    print(f"wrote {len(written)} files into {a.copy}: {', '.join(p.name for p in written)}")
    return 0


def _tolerance(option, below=None):
    """argparse ``type=``: a finite number > 0 (and < ``below``)."""
    def convert(text):
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not (math.isfinite(v) and v > 0 and (below is None or v < below)):
            rule = f"in (0, {below:g})" if below is not None else "> 0"
            raise argparse.ArgumentTypeError(f"{option} must be a number {rule}, e.g. 1e-6; got {text}")
        return v
    convert.__name__ = "tolerance"
    return convert


def _workers(text):
    """argparse ``type=``: an integer >= 1."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"--workers must be an integer >= 1 (1: in this process), got {v}")
    return v


def _join_negative_numbers(argv):
    """``--rtol -1e-6`` as ``--rtol=-1e-6``: argparse takes a value like -1e-6 (an exponent) for an option
    and fails with "expected one argument"; joined, the option's own check names the rule."""
    import re
    out, i = [], 0
    while i < len(argv):
        item = argv[i]
        if (item.startswith("--") and "=" not in item and i + 1 < len(argv)
                and re.fullmatch(r"-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?|-inf|-nan", argv[i + 1])):
            out.append(f"{item}={argv[i + 1]}")
            i += 2
            continue
        out.append(item)
        i += 1
    return out


def _show_warning(message, category, filename, lineno, file=None, line=None):
    """Warnings as ``myodyn: warning: ...`` lines on stderr (no source line)."""
    print(f"myodyn: warning: {message}", file=sys.stderr if file is None else file)


def _progress_flags(parser, what="progress lines"):
    """``--verbose`` / ``--quiet`` (see :mod:`myodyn.progress`): the run's ``progress=`` setting."""
    g = parser.add_mutually_exclusive_group()
    g.add_argument("--verbose", action="store_true", help=f"{what} and the solvers' own output (IPOPT's banner and "
                                                          f"iteration table, on stdout)")
    g.add_argument("--quiet", action="store_true", help=f"no {what} (default: {what} on stderr: compiling a model, "
                                                        f"each solver stage); the results' summary stays")


def _progress(a):
    """The ``progress=`` value of the command's flags: True (default), "verbose" or False (--quiet)."""
    return False if getattr(a, "quiet", False) else ("verbose" if getattr(a, "verbose", False) else True)


def _described(add_parser):
    """``add_parser`` that also makes the one-line ``help`` the subcommand's description."""
    def add(name, **kw):
        kw.setdefault("description", kw.get("help"))
        return add_parser(name, **kw)
    return add


def build_parser():
    from . import __version__
    ap = argparse.ArgumentParser(prog="myodyn", description="Neuro-musculoskeletal modeling and simulation. "
                                 "Quantities carry units where a bare number would be ambiguous (30deg, 0.52rad).")
    ap.add_argument("--version", action="version", version=f"myodyn {__version__}")
    ap.add_argument("--strict", action="store_true", help="doubtful values are errors, not warnings: an initial "
                    "angle or default_value outside the coordinate's range, a muscle that can never produce force "
                    "(may also come after the command)")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    sub.add_parser = _described(sub.add_parser)
    s = sub.add_parser("simulate", help="forward dynamics: excitations in, motion out")
    s.add_argument("model", help="a shipped model by name (`myodyn models` lists them: elbow, arm26, "
                                 "elbow1dof_Thelen2003Muscle, ...), a model file (.yaml) or an OpenSim .osim file")
    s.add_argument("--excitations", help="CSV (time + one column per muscle), .sto, or an OpenSim ControlSet .xml; "
                                         "muscles not given get 0 (default: all 0)")
    s.add_argument("--t-end", type=_q("time", "--t-end"), required=True, help="end time, s (or 500ms)")
    s.add_argument("--init", action="append", default=[], metavar="NAME=VALUE",
                   help="initial value of a state, with its unit (repeatable): angles 30deg or 0.52rad, speeds "
                        "deg/s or rad/s (elbow_flexion/speed=10deg/s), fiber lengths m, cm or mm; activations "
                        "and normalized_tendon_force plain numbers (flexor/activation=0.2); default: the model's "
                        "default pose at rest")
    s.add_argument("--initial-states", metavar="FILE.sto",
                   help="OpenSim states file: its row at t = 0 (or the closest earlier) gives the initial states it "
                        "has (4.x or pre-4.0 labels); --init overrides; the rest by the usual rule (default: "
                        "coordinates at their defaults, speeds 0, activation = excitation, muscles in equilibrium)")
    s.add_argument("--dt", type=_q("time", "--dt"), default=0.001, help="output interval, s (default %(default)s)")
    s.add_argument("--rtol", type=_tolerance("--rtol", 1.0), default=DEFAULT_RTOL,
                   help="relative tolerance, dimensionless (adaptive integrators; default %(default)s)")
    s.add_argument("--atol", type=_tolerance("--atol"), default=DEFAULT_ATOL,
                   help="absolute tolerance, in each state's SI unit (adaptive integrators; default %(default)s)")
    s.add_argument("--integrator", choices=["auto", "rosenbrock", "dopri5", "bdf", "adams", "rk4"], default="auto",
                   help="auto (default): the compiled library if a C compiler is found (Dormand-Prince 5(4), handing "
                        "over to its 4th-order Rosenbrock method where the problem is stiff), else CVODES BDF; "
                        "rosenbrock or dopri5 (one of the compiled methods throughout); bdf or adams (CVODES); "
                        "rk4 (fixed step)")
    s.add_argument("--step", type=_q("time", "--step"), default=1e-4, help="RK4 step, s (default %(default)s)")
    s.add_argument("--jit", action="store_true", help="with bdf/adams: compile the CVODES functions to machine code (needs gcc or cc)")
    s.add_argument("--out", help="output table, .csv or .sto (default MODEL_simulation.csv)")
    s.add_argument("--plot", help="figure file, e.g. out.png (default: no figure)")
    s.set_defaults(func=_cmd_simulate)
    skip = dict(action="store_true", help=".osim: leave out the muscles whose paths myodyn cannot reproduce "
                                          "(each is named, with the reason, on stderr)")
    s.add_argument("--skip-unsupported", **skip)
    _progress_flags(s)
    d = sub.add_parser("demo", help="the elbow through a flexor burst: CSV and figure")
    d.add_argument("--out-dir", default="myodyn-demo", help="folder for the outputs (default ./%(default)s)")
    _progress_flags(d)
    d.set_defaults(func=_cmd_demo)
    v = sub.add_parser("inverse", help="inverse dynamics and static optimization: motion in, moments and activations out")
    v.add_argument("model", help="built-in model name, .yaml or .osim file")
    v.add_argument("--motion", required=True, help="joint angles: .mot/.sto (inDegrees header) or .csv (time + one "
                                                   "column per coordinate; radians unless '# inDegrees=yes')")
    v.add_argument("--method", choices=["static", "dynamic", "id"], default="static",
                   help="static (default): static optimization; dynamic: excitations by direct collocation with activation "
                        "and tendon dynamics (replayed forward, error reported); id: inverse dynamics only")
    unit = v.add_mutually_exclusive_group()
    unit.add_argument("--in-degrees", action="store_true", help="the motion's angles are in degrees (overrides the file)")
    unit.add_argument("--in-radians", action="store_true", help="the motion's angles are in radians (overrides the file)")
    v.add_argument("--filter", choices=["butterworth", "spline", "none"], default="butterworth",
                   help="smoothing before differentiation: zero-lag Butterworth low-pass (default %(default)s), "
                        "cubic smoothing spline, or none (interpolating quintic spline)")
    v.add_argument("--cutoff", type=_q("frequency", "--cutoff"), default=6.0,
                   help="Butterworth cut-off, Hz (default %(default)s, as OpenSim's tools)")
    v.add_argument("--spline-lambda", type=float, default=None,
                   help="smoothing spline penalty, s^3 times the data's unit squared (default: by GCV)")
    v.add_argument("--exponent", type=float, default=2.0,
                   help="static optimization: minimise sum a^p, p dimensionless (default %(default)s)")
    v.add_argument("--reserves", action="append", default=[], metavar="N_m|COORD=N_m",
                   help="reserve actuators: one optimal force (N m, or 10N*m) for every coordinate, or COORD=N_m "
                        "(repeatable; default none)")
    v.add_argument("--no-passive-fiber-force", action="store_true",
                   help="leave the passive fiber force out of the muscle force, as OpenSim's StaticOptimization")
    v.add_argument("--mesh-interval", type=_q("time", "--mesh-interval"), default=None,
                   help="dynamic: collocation node spacing, s or ms (default: from the motion's content and the muscles' "
                        "activation time constant, at most 20 ms; nodes on the motion's samples)")
    v.add_argument("--initial-state", choices=["natural", "free"], default="natural",
                   help="dynamic: natural (default): activation = excitation and muscles in equilibrium at the first "
                        "time, the state myodyn simulate starts from; free: left to the optimiser")
    v.add_argument("--replay-tolerance", type=_q("angle", "--replay-tolerance"), default=None,
                   help="dynamic: the largest angle error of the excitations' forward replay accepted as success, "
                        "with a unit (default 1deg)")
    v.add_argument("--out", help="output table, .csv or .sto (default MODEL_inverse.csv)")
    v.add_argument("--plot", help="figure file: moments by source and activations (default: no figure)")
    v.add_argument("--skip-unsupported", **skip)
    _progress_flags(v)
    v.set_defaults(func=_cmd_inverse)
    k = sub.add_parser("track", help="tracking: find the excitations that make the model follow a desired motion")
    k.add_argument("model", help="built-in model name, .yaml or .osim file")
    k.add_argument("--target", help="desired motion: CSV or .sto, a 'time' column and /jointset/J/C/value columns (rad); "
                                    "required unless the problem file names one (default: the problem file's)")
    k.add_argument("--problem", help="YAML problem file (weights, bounds, initial/final conditions, force caps, solver; "
                                     "docs/problem-file.md); "
                                     "default: the reference problem (effort 0.01 sum e^2, e in [0.01, 1], Hermite-Simpson; "
                                     "with first-order activation also 1e-4 int (de/dt)^2, effort.rate_weight)")
    k.add_argument("--method", choices=["collocation", "shooting", "pattern", "cmaes"], default="collocation",
                   help="collocation (default, IPOPT), shooting (single shooting, exact gradients), pattern (pattern "
                        "search) or cmaes (CMA-ES)")
    k.add_argument("--solver", choices=["ipopt", "slsqp"], help="shooting: IPOPT (default) or scipy SLSQP")
    k.add_argument("--mesh", type=int, help="collocation mesh intervals (default 50, or the problem file's)")
    k.add_argument("--scheme", choices=["hermite-simpson", "trapezoidal"],
                   help="collocation scheme (default hermite-simpson, or the problem file's)")
    k.add_argument("--tol", type=float, help="solver tolerance, dimensionless (IPOPT tol and constr_viol_tol; SLSQP "
                                             "ftol = tol/1000); overrides the problem file's solver.tol (default 1e-6)")
    k.add_argument("--max-iter", type=int, help="solver iteration cap; overrides the problem file's solver.max_iter "
                                                "(default 1000)")
    k.add_argument("--guess", help="collocation: initial guess from a myodyn result table with every state and "
                                   "excitation column (e.g. myodyn inverse --method dynamic's solution: the "
                                   "closed-loop check of its excitations); default: the target's pose, "
                                   "excitations 0.1, muscles in equilibrium")
    k.add_argument("--out", help="solution table, .csv or .sto (default MODEL_tracking.csv)")
    k.add_argument("--report", help="report as JSON (converged, iterations, objective, errors, wall time; default: "
                                    "none, the report is printed)")
    k.add_argument("--plot", help="figure: desired vs achieved angle, excitations, activations, forces (default: no "
                                  "figure)")
    _progress_flags(k)
    k.add_argument("--skip-unsupported", **skip)
    k.set_defaults(func=_cmd_track)
    st = sub.add_parser("study", help="what-ifs, sweeps and Monte Carlo samples over model parameters, with a report")
    st.add_argument("study", help="study file (YAML): model, task, vary, outcomes (docs/study-file.md)")
    st.add_argument("--out", required=True, help="output folder: results.csv/.parquet, journal, figures, summary.md; "
                                                 "running again resumes a killed study")
    st.add_argument("--workers", type=_workers, help="local workers (default: the CPU count): threads sharing the compiled "
                                                "integration of forward simulations, worker processes for other tasks")
    st.add_argument("--scheduler", help="Dask scheduler address, e.g. tcp://HOST:8786 (pip install 'myodyn[dask]'; "
                                        "default: local workers)")
    st.add_argument("--trajectories", action="store_true",
                    help="keep every case's trajectory in OUT/trajectories (Parquet dataset)")
    st.add_argument("--no-report", action="store_true", help="tables only: no sensitivities, figures or summary")
    st.add_argument("--quiet", action="store_true", help="no progress bar and no compile messages (default: both on "
                                                         "stderr)")
    st.set_defaults(func=_cmd_study)
    r = sub.add_parser("run", help="run an OpenSim tool setup file (ForwardTool, InverseDynamicsTool, AnalyzeTool with "
                                   "StaticOptimization); results under OpenSim's file names in its results directory")
    r.add_argument("setup", help="the setup .xml; its files are relative to its folder, as OpenSim reads them")
    r.add_argument("--dt", type=float, default=0.001, help="ForwardTool: output interval, s (default 0.001)")
    r.add_argument("--skip-unsupported", **skip)
    _progress_flags(r)
    r.set_defaults(func=_cmd_run)
    e = sub.add_parser("equations", help="print the model's state equations")
    e.add_argument("model", help="built-in model name, .yaml or .osim file")
    e.add_argument("--latex", action="store_true", help="LaTeX instead of plain text")
    e.add_argument("--skip-unsupported", **skip)
    e.set_defaults(func=_cmd_equations)
    i = sub.add_parser("inspect", help="bodies, coordinates, muscles and a table of lengths and moment arms")
    i.add_argument("model", help="built-in model name, .yaml or .osim file")
    i.add_argument("--points", type=int, default=11, help="poses in the table per coordinate (default %(default)s)")
    i.add_argument("--skip-unsupported", **skip)
    i.set_defaults(func=_cmd_inspect)
    m = sub.add_parser("models", help="list the shipped models (name, kind, coordinates, muscles), or copy them out")
    m.add_argument("names", nargs="*", metavar="NAME", help="with --copy: only these models (default: all)")
    m.add_argument("--copy", metavar="DIR", help="write the model files (and their licence notes) into DIR for editing (default: none, list them)")
    m.add_argument("--force", action="store_true", help="with --copy: overwrite existing files (default: an error naming them)")
    m.set_defaults(func=_cmd_models)
    return ap


def main(argv=None):
    import warnings

    from .progress import using
    from .validate import MyodynWarning
    argv = _join_negative_numbers(list(sys.argv[1:] if argv is None else argv))
    strict = "--strict" in argv
    a = build_parser().parse_args([x for x in argv if x != "--strict"])
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
            warnings.simplefilter("error" if strict else "default", MyodynWarning)
            with using(_progress(a)):
                return a.func(a)
    except MyodynWarning as e:
        print(f"myodyn: error (--strict): {e}", file=sys.stderr)
        return 2
    except MyodynError as e:
        print(f"myodyn: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

"""The issue's reference tracking problem, myodyn against OpenSim 4.6 Moco, side by side in one run.

    python benchmarks/track_vs_moco.py [--repeats 3] [--methods collocation,shooting,pattern,cmaes]
                                       [--models DeGrooteFregly2016Muscle,...] [--moco-all]
                                       [--out benchmarks/results/track_vs_moco.txt]

Problem (issue 6): elbow1dof_*.osim, t in [0, 1] s, theta_hat = 30 deg + 60 deg (10 t^3 - 15 t^4 + 6 t^5),
J = int (q - theta_hat)^2 dt + 0.01 int sum e^2 dt, e in [0.01, 1], q(0) = 30 deg, q'(0) = 0, initial
activation = excitation and muscle equilibrium, Hermite-Simpson with 50 mesh intervals, tolerance 1e-6.
Moco: ../shared/tools/moco_elbow_track.py in its own process (OpenSim's bundled CasADi cannot share one
with ours), at the issue's tolerance 1e-6 and, for DeGroote, converged to 1e-9 to show the problem's
optimum (at 1e-6 Moco stops 3.4e-4, relative, above it; ratios are against the 1e-6 run); the wall time of MocoStudy.solve() (its problem set-up included). myodyn: ``myodyn.track``
wall time from the loaded model (NLP construction, guess and solve; the model's compile excluded, as
Moco's model loading): collocation the median of REPEATS runs after one warm-up, the slower methods
one run; "myodyn track (whole command)": ``myodyn track MODEL --target target.csv --out sol.csv`` in a
fresh process, as a user runs it (imports, model, NLP, IPOPT, replay, writing; the target the
minimum-jerk curve every 10 ms in a CSV file), the median of REPEATS runs (their compile of the objective to machine code, ~5 s, included). Shooting, pattern search
and CMA-ES use 21 (shooting) and 11 (derivative-free) piecewise-linear excitation nodes. Errors: RMS and max of
q - theta_hat over the solution's points (mesh points and midpoints for Hermite-Simpson, as Moco's
script); replay: ``myodyn.simulate`` of the solution's excitations from its initial state, RMS of
q_simulated - q_solution. Moco's own solution is replayed the same way. On the Thelen and Millard files the
default problem adds the excitation-rate term (``rate_weight: auto``); a row without it shows why (its optimum
chatters and does not replay).
"""
import argparse
import json
import math
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import myodyn
from _timing import load_note, time_later_calls
from myodyn.tracking import TrackingProblem, minimum_jerk, track
from myodyn.tracking.result import replay

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "src" / "myodyn" / "models"   # the shipped models
TOOL = ROOT.parent / "shared" / "tools" / "moco_elbow_track.py"
CLASSES = ("DeGrooteFregly2016Muscle", "Thelen2003Muscle", "Millard2012EquilibriumMuscle")


def moco(model_file, tol="1e-6"):
    with tempfile.TemporaryDirectory() as tmp:
        sto = Path(tmp) / "moco.sto"
        run = subprocess.run([sys.executable, str(TOOL), str(model_file), "--mesh", "50", "--tol", tol,
                              "--out", str(sto)], capture_output=True, text=True, cwd=tmp)
        if run.returncode != 0:
            lines = run.stderr.strip().splitlines() or ["Moco failed"]
            raise RuntimeError(next((ln for ln in reversed(lines) if "Error" in ln), lines[-1]).strip())
        info = json.loads(run.stdout.strip().splitlines()[-1])
        from myodyn.io.sto import read_sto
        _, names, data = read_sto(sto)
    return info, names, data


def moco_replay(model, problem, names, data):
    res = problem.resolve(model)
    t = data[:, names.index("time")]
    X = np.array([data[:, names.index(n)] for n in model.states.names])
    E = np.array([data[:, names.index(f"/forceset/{m}")] for m in model.muscle_names])
    return replay(res, t, X, E)[1]


def run_myodyn(model, problem, method, repeats, **options):
    """(result with replay, wall s, (min, max) s or None): collocation the median of ``repeats`` runs after a
    warm-up, with their range; the slower methods (and failing solves) one run."""
    r = track(model, problem, method=method, **options)
    if method != "collocation" or repeats < 1 or not r.success:
        return r, r.stats["wall_time_s"], None
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        track(model, problem, method=method, replay=False, **options)
        walls.append(time.perf_counter() - t0)
    return r, statistics.median(walls), (min(walls), max(walls))


def whole_command(model_file, target, repeats):
    """(walls, report) of ``myodyn track MODEL --target target.csv --out SOL.csv --report R.json --quiet``
    as a user runs it, a fresh process each time (imports, model, NLP, IPOPT, replay, writing): the
    target the minimum-jerk curve sampled every 10 ms in a CSV file."""
    with tempfile.TemporaryDirectory() as tmp:
        t = np.linspace(target.t_start, target.t_end, 101)
        csv = Path(tmp) / "target.csv"
        col = "/jointset/elbow/elbow_flexion/value"
        csv.write_text(f"time,{col}\n" + "".join(f"{a:.6g},{b:.12g}\n" for a, b in zip(t, target(t)[:, 0])))
        walls = []
        for _ in range(max(1, repeats)):
            t0 = time.perf_counter()
            run = subprocess.run([sys.executable, "-m", "myodyn.cli", "track", str(model_file), "--target", str(csv),
                                  "--out", str(Path(tmp) / "sol.csv"), "--report", str(Path(tmp) / "r.json"),
                                  "--quiet"], capture_output=True, text=True, cwd=tmp)
            walls.append(time.perf_counter() - t0)
            if run.returncode != 0:
                raise RuntimeError(run.stderr.strip()[-500:])
        return walls, json.loads((Path(tmp) / "r.json").read_text())


def row(label, s, wall, ratio=None, span=None):
    rr = s.get("replay_rms_error_deg", math.nan)
    return (f"{label:<44} {'yes' if s['converged'] else 'NO ':<4} {s['iterations']:>6} {s['objective']:>11.5g} "
            f"{s['rms_error_deg']:>8.4f} {s['max_error_deg']:>8.4f} {rr:>9.4f} {wall:>9.3f}"
            + ("" if not ratio else f"  {ratio:.1f}x faster" if ratio >= 1 else f"  {1 / ratio:.1f}x slower")
            + ("" if span is None else f"  (wall {span[0]:.3f}-{span[1]:.3f} s)"))


def main(argv=None):
    time_later_calls()
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--methods", default="collocation,shooting,pattern,cmaes")
    ap.add_argument("--models", default=",".join(CLASSES))
    ap.add_argument("--moco-all", action="store_true", help="run Moco on the Thelen and Millard files too")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "track_vs_moco.txt"))
    a = ap.parse_args(argv)
    methods = a.methods.split(",")
    target = minimum_jerk("elbow_flexion", math.radians(30), math.radians(90), 0.0, 1.0)
    problem = TrackingProblem(target=target)
    cmd = "python benchmarks/track_vs_moco.py " + " ".join(argv if argv is not None else sys.argv[1:])
    head = (f"{'solver':<44} {'conv':<4} {'iter':>6} {'objective':>11} {'RMS deg':>8} {'max deg':>8} "
            f"{'replay deg':>9} {'wall s':>9}  than Moco")
    lines = [f"myodyn {myodyn.__version__} vs OpenSim 4.6 Moco (MocoCasADiSolver): the reference elbow tracking "
             f"problem (issue 6); myodyn collocation wall times median of {a.repeats} (min-max), the other methods "
             f"and Moco one run each; {load_note()}", f"reproduce: {cmd.strip()}", ""]

    def out(text=""):
        print(text, flush=True)
        lines.append(text)

    for cls in a.models.split(","):
        f = MODELS / f"elbow1dof_{cls}.osim"
        model = myodyn.load(f)
        out(f"== {f.name}")
        out(head)
        moco_wall = None
        runs = []
        if cls == "DeGrooteFregly2016Muscle" or a.moco_all:
            runs = ["1e-6"] + (["1e-9"] if cls == "DeGrooteFregly2016Muscle" else [])
        else:
            out("Moco: not run here (issue 6: its CasADi solver does not converge on this muscle class; --moco-all runs it)")
        for tol in runs:
            try:
                info, names, data = moco(f, tol)
            except (RuntimeError, ValueError) as e:
                out(f"Moco (tol {tol}): failed ({e})")
                continue
            err = np.degrees(data[:, names.index("/jointset/elbow/elbow_flexion/value")]
                             - target(data[:, names.index("time")])[:, 0])
            s = {"converged": info["success"], "iterations": info["iterations"], "objective": info["objective"],
                 "rms_error_deg": info["rms_error_deg"], "max_error_deg": float(np.max(np.abs(err))),
                 "replay_rms_error_deg": moco_replay(model, problem, names, data)}
            out(row(f"Moco (HS 50, tol {tol}, {info['status']})", s, info["wall_s"]))
            moco_wall = moco_wall or info["wall_s"]          # ratios against Moco at the tolerance
        variants = []
        if "collocation" in methods:
            variants += [("myodyn collocation Hermite-Simpson 50", problem, "collocation", {}),
                         ("myodyn collocation trapezoidal 50", TrackingProblem(target=target, scheme="trapezoidal"),
                          "collocation", {})]
            if cls != "DeGrooteFregly2016Muscle":        # the objective without the default rate term
                variants += [("myodyn collocation HS 50, rate_weight 0", TrackingProblem(target=target, rate_weight=0),
                              "collocation", {})]
        if "shooting" in methods and cls == "DeGrooteFregly2016Muscle":
            variants += [("myodyn single shooting, IPOPT", problem, "shooting", {"solver": "ipopt"}),
                         ("myodyn single shooting, SLSQP", problem, "shooting", {"solver": "slsqp"})]
        coarse = TrackingProblem(target=target, nodes=11)
        if "pattern" in methods and cls == "DeGrooteFregly2016Muscle":
            variants += [("myodyn pattern search (11 nodes)", coarse, "pattern", {})]
        if "cmaes" in methods and cls == "DeGrooteFregly2016Muscle":
            variants += [("myodyn CMA-ES (11 nodes)", coarse, "cmaes", {})]
        if "collocation" in methods:          # the whole command as a user runs it (Hermite-Simpson 50, the default)
            try:
                walls, rep = whole_command(f, target, a.repeats)
                s_ = {"converged": rep.get("converged", rep.get("success", False)),
                      "iterations": rep.get("iterations", -1), "objective": rep.get("objective", math.nan),
                      "rms_error_deg": rep.get("rms_error_deg", math.nan), "max_error_deg": rep.get("max_error_deg", math.nan),
                      "replay_rms_error_deg": rep.get("replay_rms_error_deg", math.nan)}
                wall = statistics.median(walls)
                out(row("myodyn track (whole command, CSV target)", s_, wall, moco_wall / wall if moco_wall else None,
                        (min(walls), max(walls))))
            except (RuntimeError, ValueError, KeyError) as e:
                out(f"{'myodyn track (whole command, CSV target)':<44} error: {e}")
        for label, prob, method, opts in variants:
            try:
                r, wall, span = run_myodyn(model, prob, method, a.repeats, **opts)
            except Exception as e:                       # a failed variant is reported, the rest still run
                out(f"{label:<44} error: {e}")
                continue
            out(row(label, r.stats, wall, moco_wall / wall if moco_wall else None, span))
        out()
    Path(a.out).write_text("\n".join(lines) + "\n")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()

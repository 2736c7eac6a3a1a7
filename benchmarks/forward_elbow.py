"""Forward-simulation speed of the built-in elbow: simulated seconds per wall-clock second.

    python benchmarks/forward_elbow.py [--repeats 20] [--out benchmarks/results/forward_elbow.txt]

Case: 1 s of the elbow from 30 deg at rest, flexor excitation stepping 0.01 -> 0.5 at 0.1 s,
extensor 0.01, output every 1 ms. Timed: the second and later calls of ``myodyn.simulate``
(compilation excluded; input checks, equilibrium and integration included; the derived
outputs, which a Result computes on first use, timed separately): the median of the repeats with
their range (min-max), and the machine's load average.
Accuracy: max elbow-angle error against a reference at rtol = atol = 1e-11.
If OpenSim (``pip install opensim==4.6``) is importable in a separate process, the same case on
src/myodyn/models/elbow1dof_Thelen2003Muscle.osim (the model the built-in elbow reproduces)
is timed with OpenSim's Manager.integrate at accuracy 1e-5 (its ForwardTool default),
model loading and equilibration excluded, and the ratio is printed.
"""
import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

import myodyn
from _timing import fmt, load_note, spread, write_results, time_later_calls

T_END, STEP_T, LOW, HIGH = 1.0, 0.1, 0.01, 0.5
# the step as samples (a 1 us ramp), so that OpenSim replays exactly the same file
SAMPLES = "time,flexor,extensor\n0,{lo},{lo}\n{t0},{lo},{lo}\n{t1},{hi},{lo}\n{end},{hi},{lo}\n".format(
    lo=LOW, hi=HIGH, t0=STEP_T - 1e-6, t1=STEP_T, end=T_END)
INIT = {"elbow_flexion": math.radians(30.0)}
OSIM = Path(__file__).resolve().parents[1] / "src" / "myodyn" / "models" / "elbow1dof_Thelen2003Muscle.osim"


def time_myodyn(model, exc, repeats, **kw):
    myodyn.simulate(model, exc, t_end=T_END, initial=INIT, **kw)         # compile and warm up
    walls, integ, full = [], [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = myodyn.simulate(model, exc, t_end=T_END, initial=INIT, **kw)
        walls.append(time.perf_counter() - t0)
        r.values                                  # the derived outputs (forces, moment arms, ...)
        full.append(time.perf_counter() - t0)
        integ.append(r.report.wall_time)
    return r, walls, statistics.median(integ), statistics.median(full)


def time_opensim(exc_csv, accuracy=1e-5):
    """Run ../shared/tools/osim_forward.py (beside the repository) in its own process (OpenSim bundles a CasADi build that
    cannot share a process with the casadi wheel myodyn uses). Returns (wall s, table) or None."""
    import subprocess
    import tempfile

    import pandas as pd
    tool = Path(__file__).resolve().parents[2] / "shared" / "tools" / "osim_forward.py"     # ../shared/tools
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "osim.csv"
        cmd = [sys.executable, str(tool), str(OSIM), "--excitations", str(exc_csv), "--t-end", str(T_END),
               "--init", "elbow_flexion=30deg", "--accuracy", str(accuracy), "--dt", "0.001", "--out", str(out)]
        run = subprocess.run(cmd, capture_output=True, text=True)
        if run.returncode != 0 or "integrated" not in run.stdout:
            return None, run.stderr.strip().splitlines()[-1:] or ["no output"]
        ms = float(run.stdout.split(" in ")[1].split(" ms")[0])
        return ms / 1e3, pd.read_csv(out)


def main(argv=None):
    time_later_calls()
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "forward_elbow.txt"))
    a = ap.parse_args(argv)
    import tempfile
    from myodyn.io import read_excitations
    model = myodyn.load("elbow")
    tmp = tempfile.TemporaryDirectory()
    exc_csv = Path(tmp.name) / "step.csv"
    exc_csv.write_text(SAMPLES)
    exc = read_excitations(exc_csv, model)
    ref = myodyn.simulate(model, exc, t_end=T_END, initial=INIT, integrator=myodyn.Adaptive(rtol=1e-11, atol=1e-11))
    lines = [f"myodyn {myodyn.__version__}, python {sys.version.split()[0]}, case: elbow, 1 s, flexor step "
             f"{LOW}->{HIGH} at {STEP_T} s, output every 1 ms, median of {a.repeats} (min-max); {load_note()}"]
    cases = [("cvodes-bdf rtol 1e-6", dict(integrator=myodyn.Adaptive(rtol=1e-6, atol=1e-8))),
             ("rosenbrock rtol 1e-6", dict(integrator=myodyn.Rosenbrock(rtol=1e-6, atol=1e-8))),
             ("cvodes-bdf rtol 1e-4", dict(integrator=myodyn.Adaptive(rtol=1e-4, atol=1e-6))),
             ("rk4 step 1e-4", dict(integrator=myodyn.RK4(step=1e-4)))]
    best = None
    for label, kw in cases:
        r, walls, integ, full = time_myodyn(model, exc, a.repeats, **kw)
        wall = spread(walls)[1]
        err = math.degrees(np.max(np.abs(r["elbow_flexion"] - ref["elbow_flexion"])))
        lines.append(f"  myodyn {label:22s}: {T_END / wall:8.1f} simulated s per wall s (simulate call "
                     f"{fmt(walls, 1e3, 'ms')}, of it integration {integ * 1e3:6.2f} ms; with all derived outputs "
                     f"{full * 1e3:6.2f} ms), max angle error {err:.2e} deg")
        if label.startswith("rosenbrock rtol 1e-6"):
            best = (wall, err, walls)
    walls, table = [], None
    for _ in range(max(3, a.repeats // 4)):
        wall, table = time_opensim(exc_csv)
        if wall is None:
            break
        walls.append(wall)
    if walls:
        osim_wall = statistics.median(walls)
        q = table["/jointset/elbow/elbow_flexion/value"].to_numpy()
        err = math.degrees(np.max(np.abs(q - np.interp(table["time"], ref.time, ref["elbow_flexion"]))))
        lines.append(f"  OpenSim Manager.integrate accuracy 1e-5: {T_END / osim_wall:8.1f} simulated s per wall s "
                     f"({fmt(walls, 1e3, 'ms')}, integration alone), max angle error vs myodyn's reference {err:.2e} deg")
        lines.append(f"  ratio: myodyn (Rosenbrock rtol 1e-6, whole simulate call) is {osim_wall / best[0]:.1f}x "
                     f"faster than OpenSim's integration alone (medians of this run; over the repeats "
                     f"{min(walls) / max(best[2]):.0f}-{max(walls) / min(best[2]):.0f}x)")
    else:
        lines.append(f"  OpenSim not run ({' '.join(table)}); pip install opensim==4.6 for the side-by-side figure")
    write_results(lines, a.out)


if __name__ == "__main__":
    main()

"""Inverse dynamics and static optimization, myodyn against OpenSim 4.6, same .osim files and motion.

    python benchmarks/inverse_vs_opensim.py [--repeats 5] [--out benchmarks/results/inverse_vs_opensim.txt]

Motions: tests/reference/inverse/*.mot (201 samples over 2 s, see make_inverse_references.py).
OpenSim: InverseDynamicsTool.run() and AnalyzeTool.run() + StaticOptimization, each the median of
REPEATS runs, model loading and file writing included (_opensim_inverse.py, its own process).
myodyn: ``myodyn.inverse`` from the .mot file (interpolating quintic spline, no filter, as
OpenSim's unfiltered GCV splines), second and later calls (the compiled functions and the IPOPT
problem are built on the first call, reported apart), method None (ID) and static
(``passive_fiber_force=False``, OpenSim's muscle force). Agreement: max difference from the stored
OpenSim references on t in [0.05, 1.95] s. Needs ``pip install opensim==4.6``.
"""
import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

import myodyn
from _timing import load_note, spread, time_later_calls
from myodyn.inverse import Interpolate

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "src" / "myodyn" / "models"   # the shipped models
INV = ROOT / "tests" / "reference" / "inverse"
MOTIONS = {"elbow1dof": "elbow_motion.mot", "arm2dof": "arm_motion.mot"}
CLASSES = ("Thelen2003Muscle", "DeGrooteFregly2016Muscle", "Millard2012EquilibriumMuscle", "RigidTendonMuscle")


def opensim_times(model, mot, repeats):
    run = subprocess.run([sys.executable, str(Path(__file__).parent / "_opensim_inverse.py"), str(model), str(mot),
                          str(repeats)], capture_output=True, text=True)
    if run.returncode != 0:
        raise RuntimeError(run.stderr.strip().splitlines()[-1] if run.stderr.strip() else "OpenSim run failed")
    return json.loads(run.stdout.strip().splitlines()[-1])


def timed(fn, repeats):
    t0 = time.perf_counter()
    first = fn()
    cold = time.perf_counter() - t0
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        walls.append(time.perf_counter() - t0)
    return first, cold, walls


def main(argv=None):
    time_later_calls()
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "inverse_vs_opensim.txt"))
    a = ap.parse_args(argv)
    lines = [f"myodyn {myodyn.__version__} vs OpenSim 4.6: inverse dynamics (ID) and static optimization (SO), "
             f"201 instants over 2 s; wall times median of {a.repeats} with their range (min-max); {load_note()}",
             f"{'model':44} {'task':3} {'OpenSim s':>10} {'(min-max)':>13} {'myodyn s':>9} {'(min-max)':>15} "
             f"{'ratio':>6} {'1st call s':>10}  agreement"]
    for family, mot_name in MOTIONS.items():
        mot = INV / mot_name
        for cls in CLASSES:
            path = MODELS / f"{family}_{cls}.osim"
            model = myodyn.load(path)
            osim_t = opensim_times(path, mot, a.repeats)
            t_in = None
            for task in ("ID", "SO"):
                if task == "ID":
                    if cls != CLASSES[0]:
                        continue
                    ref = pd.read_csv(INV / f"ID__{family}.csv")
                    fn = lambda: myodyn.inverse(model, mot, method=None, smoothing=Interpolate())  # noqa: E731
                else:
                    ref = pd.read_csv(INV / f"SO__{family}_{cls}.csv")
                    so = myodyn.StaticOptimization(passive_fiber_force=False)
                    fn = lambda: myodyn.inverse(model, mot, method=so, smoothing=Interpolate())  # noqa: E731
                r, cold, mwalls = timed(fn, a.repeats)
                warm = spread(mwalls)[1]
                t_in = (ref["time"] >= 0.05 - 1e-9) & (ref["time"] <= 1.95 + 1e-9)
                if task == "ID":
                    err = max(np.max(np.abs(r[f"{c}|moment"] - ref[f"{c}|moment"])[t_in])
                              for c in model.skeleton.coordinate_paths())
                    agree = f"moment {err:.2g} N m"
                else:
                    err = max(np.max(np.abs(r[f"/forceset/{m}/activation"] - ref[f"/forceset/{m}/activation"])[t_in])
                              for m in model.muscle_names)
                    agree = f"activation {err:.2g}"
                key = "id_s" if task == "ID" else "so_s"
                o, (olo, _, ohi), (mlo, _, mhi) = osim_t[key], spread(osim_t[key + "_walls"]), spread(mwalls)
                lines.append(f"{path.stem:44} {task:3} {o:10.3f} ({olo:5.3f}-{ohi:5.3f}) {warm:9.4f} "
                             f"({mlo:6.4f}-{mhi:6.4f}) {o / warm:6.0f} {cold:10.3f}  {agree}")
                print(lines[-1], flush=True)
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text("\n".join(lines) + "\n")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()

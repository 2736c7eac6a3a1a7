"""Forward simulation, myodyn against OpenSim 4.6, on the same .osim files and excitations.

    python benchmarks/vs_opensim.py [--models elbow1dof|arm2dof] [--repeats 10]
                                    [--out benchmarks/results/vs_opensim.txt]

For each model: OpenSim's Manager.integrate at accuracy 1e-5 (ForwardTool's default), one call
over the whole 2 s, model loading and equilibration excluded (in its own process:
_opensim_run.py); myodyn's ``simulate`` second and later calls (compilation excluded; input
checks, initial equilibrium and integration included; output every 10 ms). Both trajectories
are checked against OpenSim's accuracy-1e-8 reference in tests/reference/opensim (max elbow
angle error). myodyn runs at the loosest (rtol, atol) in TOLERANCES whose error is no larger than
OpenSim's, for each integrator variant (the compiled Rosenbrock; CVODES BDF or Adams, with or
without jit); the ratio
is OpenSim's median wall time over myodyn's. Needs ``pip install opensim==4.6``.
"""
import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

import myodyn
from _timing import load_note, spread, write_results
from myodyn.io import read_excitations

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "src" / "myodyn" / "models"   # the shipped models
REF = ROOT / "tests" / "reference"
# (rtol, atol) tried from the loosest; the first whose error is within OpenSim's is reported
TOLERANCES = [(r, a) for r in (1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 3e-7, 1e-7) for a in (r, r * 1e-2)]
T_END = 2.0
# per model family: excitation case, initial angles (deg), output grid (s) of the stored reference
FAMILIES = {"elbow1dof": ("bursts", {"elbow_flexion": 30.0}, 0.01),
            "arm2dof": ("arm_bursts", {"shoulder_elevation": 10.0, "elbow_flexion": 30.0}, 0.02)}


def opensim_run(model, exc_csv, repeats, init, grid):
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "traj.csv"
        cmd = [sys.executable, str(Path(__file__).parent / "_opensim_run.py"), str(model), str(exc_csv), str(T_END),
               ";".join(f"{k}={v}" for k, v in init.items()), "1e-5", str(repeats), str(grid), str(out)]
        run = subprocess.run(cmd, capture_output=True, text=True)
        if run.returncode != 0:
            raise RuntimeError(run.stderr.strip().splitlines()[-1] if run.stderr.strip() else "OpenSim run failed")
        return json.loads(run.stdout.strip().splitlines()[-1])["walls"], pd.read_csv(out)


def myodyn_run(model, exc, integrator, repeats, init, grid):
    kw = dict(t_end=T_END, initial={k: math.radians(v) for k, v in init.items()}, output_dt=grid, integrator=integrator)
    r = myodyn.simulate(model, exc, **kw)
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = myodyn.simulate(model, exc, **kw)
        walls.append(time.perf_counter() - t0)
    return walls, r


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--models", default="", help="model family prefix: elbow1dof, arm2dof (default both)")
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument("--variants", default="rosenbrock,bdf,bdf+jit",
                    help="myodyn integrators to try: rosenbrock (compiled), bdf, adams (CVODES, each optionally +jit)")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "vs_opensim.txt"))
    a = ap.parse_args(argv)
    a.variants = [(v.split("+")[0], v.endswith("+jit")) for v in a.variants.split(",")]
    lines = [f"myodyn {myodyn.__version__} vs OpenSim 4.6: {T_END:g} s forward simulation (excitations "
             f"tests/reference/excitations/CASE.csv); errors: max joint-angle error vs OpenSim at accuracy 1e-8; "
             f"times: medians of {a.repeats} (min-max); ratio: OpenSim's median over myodyn's, both of this run; "
             f"{load_note()}"]
    for path in sorted(MODELS.glob("*.osim")):
        family = next((f for f in FAMILIES if path.stem.startswith(f) and f.startswith(a.models)), None)
        if family is None:
            continue
        case, init, grid = FAMILIES[family]
        exc_csv = REF / "excitations" / f"{case}.csv"
        ref_file = REF / "opensim" / f"{path.stem}__{case}.csv"
        if not ref_file.exists():
            continue
        ref = pd.read_csv(ref_file)
        qcols = [c for c in ref.columns if c.endswith("/value")]
        try:
            o_walls, o_traj = opensim_run(path, exc_csv, a.repeats, init, grid)
            o_lo, o_wall, o_hi = spread(o_walls)
        except RuntimeError as e:
            lines.append(f"  {path.stem}: OpenSim not run ({e})")
            continue
        o_err = max(math.degrees(np.max(np.abs(np.interp(ref["time"], o_traj["time"], o_traj[c]) - ref[c])))
                    for c in qcols)
        try:
            model = myodyn.load(path)
        except (myodyn.ModelError, ImportError) as e:
            lines.append(f"  {path.stem}: myodyn cannot load it: {e}")
            continue
        exc = read_excitations(exc_csv, model)
        line = f"  {path.stem:40s} OpenSim {o_wall * 1e3:7.1f} ms ({o_lo * 1e3:.0f}-{o_hi * 1e3:.0f}) (err {o_err:.1e} deg)"
        for method, jit in a.variants:
            chosen = None
            for rtol, atol in TOLERANCES:
                integ = (myodyn.Rosenbrock(rtol=rtol, atol=atol) if method == "rosenbrock"
                         else myodyn.Adaptive(rtol=rtol, atol=atol, method=method, jit=jit))
                _, r = myodyn_run(model, exc, integ, 1, init, grid)
                err = max(math.degrees(np.max(np.abs(r[c] - ref[c]))) for c in qcols)
                if err <= o_err:
                    walls, r = myodyn_run(model, exc, integ, a.repeats, init, grid)
                    chosen = (rtol, atol, walls, err)
                    break
            label = method + ("+jit" if jit else "")
            if chosen is None:
                line += f" | {label}: not within OpenSim's error at rtol >= {TOLERANCES[-1][0]}"
                continue
            rtol, atol, walls, err = chosen
            lo, wall, hi = spread(walls)
            line += (f" | {label} rtol {rtol:.0e} atol {atol:.0e}: {wall * 1e3:5.1f} ms ({lo * 1e3:.1f}-{hi * 1e3:.1f}) "
                     f"(err {err:.1e} deg) {o_wall / wall:4.1f}x")
        lines.append(line)
    write_results(lines, a.out)


if __name__ == "__main__":
    main()

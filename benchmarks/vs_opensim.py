"""Forward simulation, myodyn against OpenSim 4.6, on the same .osim files and excitations.

    python benchmarks/vs_opensim.py [--models elbow1dof] [--case bursts] [--repeats 10]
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
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

import myodyn
from myodyn.io import read_excitations

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT.parent / "shared" / "models"
REF = ROOT / "tests" / "reference"
# (rtol, atol) tried from the loosest; the first whose error is within OpenSim's is reported
TOLERANCES = [(r, a) for r in (1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 3e-7, 1e-7) for a in (r, r * 1e-2)]
T_END, INIT_DEG, GRID = 2.0, 30.0, 0.01
Q = "/jointset/elbow/elbow_flexion/value"


def opensim_run(model, exc_csv, repeats):
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "traj.csv"
        cmd = [sys.executable, str(Path(__file__).parent / "_opensim_run.py"), str(model), str(exc_csv), str(T_END),
               str(INIT_DEG), "1e-5", str(repeats), str(GRID), str(out)]
        run = subprocess.run(cmd, capture_output=True, text=True)
        if run.returncode != 0:
            raise RuntimeError(run.stderr.strip().splitlines()[-1] if run.stderr.strip() else "OpenSim run failed")
        return json.loads(run.stdout.strip().splitlines()[-1])["wall_s"], pd.read_csv(out)


def myodyn_run(model, exc, integrator, repeats):
    kw = dict(t_end=T_END, initial={"elbow_flexion": math.radians(INIT_DEG)}, output_dt=GRID, integrator=integrator)
    r = myodyn.simulate(model, exc, **kw)
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = myodyn.simulate(model, exc, **kw)
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls), r


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--models", default="elbow1dof")
    ap.add_argument("--case", default="bursts")
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument("--variants", default="rosenbrock,bdf,bdf+jit",
                    help="myodyn integrators to try: rosenbrock (compiled), bdf, adams (CVODES, each optionally +jit)")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "vs_opensim.txt"))
    a = ap.parse_args(argv)
    a.variants = [(v.split("+")[0], v.endswith("+jit")) for v in a.variants.split(",")]
    exc_csv = REF / "excitations" / f"{a.case}.csv"
    lines = [f"myodyn {myodyn.__version__} vs OpenSim 4.6: {T_END:g} s forward simulation, excitations "
             f"tests/reference/excitations/{a.case}.csv, start {INIT_DEG:g} deg; errors: max elbow angle vs "
             f"OpenSim at accuracy 1e-8; times: medians of {a.repeats}"]
    for path in sorted(MODELS.glob(f"{a.models}*.osim")):
        ref_file = REF / "opensim" / f"{path.stem}__{a.case}.csv"
        if not ref_file.exists():
            continue
        ref = pd.read_csv(ref_file)
        try:
            o_wall, o_traj = opensim_run(path, exc_csv, a.repeats)
        except RuntimeError as e:
            lines.append(f"  {path.stem}: OpenSim not run ({e})")
            continue
        o_err = math.degrees(np.max(np.abs(np.interp(ref["time"], o_traj["time"], o_traj["q"]) - ref[Q])))
        try:
            model = myodyn.load(path)
        except (myodyn.ModelError, ImportError) as e:
            lines.append(f"  {path.stem}: myodyn cannot load it: {e}")
            continue
        exc = read_excitations(exc_csv, model)
        line = f"  {path.stem:40s} OpenSim {o_wall * 1e3:7.1f} ms (err {o_err:.1e} deg)"
        for method, jit in a.variants:
            chosen = None
            for rtol, atol in TOLERANCES:
                integ = (myodyn.Rosenbrock(rtol=rtol, atol=atol) if method == "rosenbrock"
                         else myodyn.Adaptive(rtol=rtol, atol=atol, method=method, jit=jit))
                wall, r = myodyn_run(model, exc, integ, 1)
                err = math.degrees(np.max(np.abs(r[Q] - ref[Q])))
                if err <= o_err:
                    wall, r = myodyn_run(model, exc, integ, a.repeats)
                    chosen = (rtol, atol, wall, err)
                    break
            label = method + ("+jit" if jit else "")
            if chosen is None:
                line += f" | {label}: not within OpenSim's error at rtol >= {TOLERANCES[-1][0]}"
                continue
            rtol, atol, wall, err = chosen
            line += (f" | {label} rtol {rtol:.0e} atol {atol:.0e}: {wall * 1e3:5.1f} ms (err {err:.1e} deg) "
                     f"{o_wall / wall:4.1f}x")
        lines.append(line)
    text = "\n".join(lines)
    print(text)
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(text + "\n")


if __name__ == "__main__":
    main()

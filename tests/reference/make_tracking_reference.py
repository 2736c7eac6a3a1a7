#!/usr/bin/env python3
"""Moco's solution of the reference elbow tracking problem, stored for tests/test_tracking.py.

    python tests/reference/make_tracking_reference.py

Runs ../shared/tools/moco_elbow_track.py (OpenSim 4.6 Moco, in its own process: OpenSim's bundled
CasADi cannot share a process with ours) on elbow1dof_DeGrooteFregly2016Muscle.osim with 50
Hermite-Simpson intervals, twice: at the issue's tolerance 1e-6 (tests/reference/tracking/moco_elbow_dgf.csv
and .json) and converged to 1e-9 (moco_elbow_dgf_tol1e-9.csv and .json). Each CSV holds time, the elbow
angle and speed, activations, normalised tendon forces and excitations (101 rows); each JSON Moco's
status, iterations, objective, RMS error and wall time. At 1e-6 Moco stops 3.4e-4 (relative) above the
problem's optimum, with a 5 % lower RMS error than at the optimum; at 1e-9 it reaches the optimum that
myodyn's collocation finds at 1e-6 (the test compares both).
"""
import json
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
MODEL = ROOT / "src" / "myodyn" / "models" / "elbow1dof_DeGrooteFregly2016Muscle.osim"
TOOL = ROOT.parent / "shared" / "tools" / "moco_elbow_track.py"


def main():
    sys.path.insert(0, str(ROOT / "src"))
    from myodyn.io.sto import read_sto

    out = HERE / "tracking"
    out.mkdir(exist_ok=True)
    for tol, stem in (("1e-6", "moco_elbow_dgf"), ("1e-9", "moco_elbow_dgf_tol1e-9")):
        write(out, stem, tol, read_sto)


def write(out, stem, tol, read_sto):
    import numpy as np
    with tempfile.TemporaryDirectory() as tmp:
        sto = Path(tmp) / "moco.sto"
        run = subprocess.run([sys.executable, str(TOOL), str(MODEL), "--mesh", "50", "--tol", tol, "--out", str(sto)],
                             capture_output=True, text=True, check=True, cwd=tmp)
        info = json.loads(run.stdout.strip().splitlines()[-1])
        _, names, data = read_sto(sto)
    keep = ["time", "/jointset/elbow/elbow_flexion/value", "/jointset/elbow/elbow_flexion/speed",
            "/forceset/flexor/activation", "/forceset/flexor/normalized_tendon_force",
            "/forceset/extensor/activation", "/forceset/extensor/normalized_tendon_force",
            "/forceset/flexor", "/forceset/extensor"]
    table = np.column_stack([data[:, names.index(k)] for k in keep])
    np.savetxt(out / f"{stem}.csv", table, delimiter=",", header=",".join(keep), comments="", fmt="%.12g")
    (out / f"{stem}.json").write_text(json.dumps(info, indent=2) + "\n")
    print(f"wrote {out / (stem + '.csv')} ({table.shape[0]} rows); Moco: {info}")


if __name__ == "__main__":
    main()

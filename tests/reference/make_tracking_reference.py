#!/usr/bin/env python3
"""Moco's solution of the reference elbow tracking problem, stored for tests/test_tracking.py.

    python tests/reference/make_tracking_reference.py

Runs ../shared/tools/moco_elbow_track.py (OpenSim 4.6 Moco, in its own process: OpenSim's bundled
CasADi cannot share a process with ours) on elbow1dof_DeGrooteFregly2016Muscle.osim with 50
Hermite-Simpson intervals and tolerance 1e-6, and writes tests/reference/tracking/moco_elbow_dgf.csv
(time, the elbow angle and speed, activations, normalised tendon forces, excitations; 101 rows)
and moco_elbow_dgf.json (Moco's status, iterations, objective, RMS error, wall time).
"""
import json
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
MODEL = ROOT.parent / "shared" / "models" / "elbow1dof_DeGrooteFregly2016Muscle.osim"
TOOL = ROOT.parent / "shared" / "tools" / "moco_elbow_track.py"


def main():
    import numpy as np
    sys.path.insert(0, str(ROOT / "src"))
    from myodyn.io.sto import read_sto

    out = HERE / "tracking"
    out.mkdir(exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        sto = Path(tmp) / "moco.sto"
        run = subprocess.run([sys.executable, str(TOOL), str(MODEL), "--mesh", "50", "--tol", "1e-6", "--out", str(sto)],
                             capture_output=True, text=True, check=True, cwd=tmp)
        info = json.loads(run.stdout.strip().splitlines()[-1])
        _, names, data = read_sto(sto)
    keep = ["time", "/jointset/elbow/elbow_flexion/value", "/jointset/elbow/elbow_flexion/speed",
            "/forceset/flexor/activation", "/forceset/flexor/normalized_tendon_force",
            "/forceset/extensor/activation", "/forceset/extensor/normalized_tendon_force",
            "/forceset/flexor", "/forceset/extensor"]
    table = np.column_stack([data[:, names.index(k)] for k in keep])
    np.savetxt(out / "moco_elbow_dgf.csv", table, delimiter=",", header=",".join(keep), comments="", fmt="%.12g")
    (out / "moco_elbow_dgf.json").write_text(json.dumps(info, indent=2) + "\n")
    print(f"wrote {out / 'moco_elbow_dgf.csv'} ({table.shape[0]} rows); Moco: {info}")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""OpenSim's own error at its default accuracy, per model and excitation case (issue 14).

    python tests/reference/make_opensim_accuracy.py [--out tests/reference/opensim/accuracy_1e-5.csv]

Needs ``pip install opensim==4.6``. For every elbow1dof_*/arm2dof_* model and every excitation case
that has a stored accuracy-1e-8 reference (opensim/MODEL__CASE.csv, made by make_references.py),
runs the same simulation at accuracy 1e-5 (``Manager.integrate``'s default; ForwardTool's too) with
../shared/tools/osim_forward.py and writes the largest joint-angle difference from the 1e-8
reference on its output grid, per coordinate, in degrees. The tests hold myodyn's default
tolerances to these figures: a default at least as accurate as OpenSim's own, case by case.
"""
import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from make_references import MODELS, SHARED, T_END

HERE = Path(__file__).resolve().parent
INIT = {"elbow1dof": ["elbow_flexion=30deg"], "arm2dof": ["shoulder_elevation=10deg", "elbow_flexion=30deg"]}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=str(HERE / "opensim" / "accuracy_1e-5.csv"))
    a = ap.parse_args(argv)
    rows = []
    for ref_path in sorted((HERE / "opensim").glob("*__*.csv")):
        model, case = ref_path.stem.split("__")
        family = model.split("_")[0]
        if family not in INIT:
            continue
        ref = pd.read_csv(ref_path)
        dt = f"{ref['time'][1] - ref['time'][0]:.6g}"
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "run.csv"
            cmd = [sys.executable, str(SHARED / "tools" / "osim_forward.py"), str(MODELS / f"{model}.osim"),
                   "--excitations", str(HERE / "excitations" / f"{case}.csv"), "--t-end", str(T_END),
                   "--accuracy", "1e-5", "--dt", dt, "--out", str(out)]
            for item in INIT[family]:
                cmd += ["--init", item]
            run = subprocess.run(cmd, capture_output=True, text=True)
            if run.returncode != 0:
                sys.exit(f"{model} {case}: OpenSim failed:\n{run.stderr}")
            got = pd.read_csv(out)
        for c in (c for c in ref.columns if c.endswith("/value")):
            err = float(np.degrees(np.max(np.abs(got[c].to_numpy() - ref[c].to_numpy()))))
            rows.append({"model": model, "case": case, "coordinate": c, "max_error_deg": err})
            print(f"{model:40s} {case:18s} {c:45s} {err:.3g} deg")
    pd.DataFrame(rows).to_csv(a.out, index=False, float_format="%.4g")


if __name__ == "__main__":
    main()

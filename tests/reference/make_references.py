#!/usr/bin/env python3
"""Regenerate OpenSim 4.6 reference trajectories for the agreement tests.

    python tests/reference/make_references.py [--out tests/reference/opensim] [--only MODEL_SUBSTRING]

Needs ``pip install opensim==4.6``. Runs ../shared/tools/osim_forward.py (OpenSim in its own
process: its bundled CasADi cannot share a process with the casadi wheel) for every
elbow1dof_*.osim model and every excitation case below, at integrator accuracy 1e-8, from
elbow_flexion = 30 deg at rest, activation = excitation(0), muscles equilibrated; output every
10 ms over 2 s. Writes excitations/CASE.csv and opensim/MODEL__CASE.csv.
"""
import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SHARED = HERE.parents[2] / "shared"
T_END = 2.0


def _smooth_pulse(t, start, end, level, base, edge=0.01):
    up = np.clip((t - start) / edge, 0, 1)
    down = np.clip((end - t) / edge, 0, 1)
    return base + (level - base) * np.minimum(up, down)


def cases():
    """Excitation histories (time, flexor, extensor) that reach both joint-limit zones."""
    t = np.round(np.arange(0.0, T_END + 1e-9, 0.005), 6)
    return {
        # flexor burst drives the elbow into the upper limit zone, extensor burst into the lower one
        "bursts": (t, _smooth_pulse(t, 0.2, 0.55, 0.6, 0.02), _smooth_pulse(t, 1.0, 1.35, 0.7, 0.02)),
        # co-contraction oscillating between the muscles
        "sines": (t, 0.3 + 0.25 * np.sin(2 * np.pi * 1.5 * t), 0.25 + 0.2 * np.sin(2 * np.pi * 1.5 * t + np.pi)),
        # a slow flexor ramp up and down against a constant extensor, then a step of the extensor
        "ramps": (t, np.interp(t, [0, 0.8, 1.4, 2.0], [0.01, 0.5, 0.05, 0.05]),
                  np.where(t < 1.5, 0.05, 0.6)),
    }


def write_excitations(folder):
    folder.mkdir(parents=True, exist_ok=True)
    paths = {}
    for name, (t, f, e) in cases().items():
        p = folder / f"{name}.csv"
        with open(p, "w") as fh:
            fh.write("time,flexor,extensor\n")
            for row in zip(t, f, e):
                fh.write(",".join(f"{v:.6g}" for v in row) + "\n")
        paths[name] = p
    return paths


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=str(HERE / "opensim"))
    ap.add_argument("--only", default="")
    ap.add_argument("--excitations-out", default=str(HERE / "excitations"))
    a = ap.parse_args(argv)
    exc = write_excitations(Path(a.excitations_out))
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    for model in sorted((SHARED / "models").glob("elbow1dof_*.osim")):
        if a.only not in model.name:
            continue
        for case, path in exc.items():
            target = out / f"{model.stem}__{case}.csv"
            cmd = [sys.executable, str(SHARED / "tools" / "osim_forward.py"), str(model), "--excitations", str(path),
                   "--t-end", str(T_END), "--init", "elbow_flexion=30deg", "--accuracy", "1e-8", "--dt", "0.01",
                   "--out", str(target)]
            run = subprocess.run(cmd, capture_output=True, text=True)
            if run.returncode != 0:
                sys.exit(f"{model.name} {case}: OpenSim failed:\n{run.stderr}")
            import pandas as pd
            pd.read_csv(target).to_csv(target, index=False, float_format="%.9g")   # keep the files small
            print(f"{target.name}: {run.stdout.strip()}")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""OpenSim 4.6 forward references for arm26 with every muscle myodyn loads (tests and benchmark).

    python tests/reference/make_arm26_references.py [--out tests/reference/arm26] [--muscles six|five]
                                                    [--cases steps,bursts,sines,cocontraction]

Needs ``pip install opensim==4.6``. Writes four excitation histories of our own (1 s, every 5 ms,
one column per arm26 muscle) to OUT/exc_CASE.csv, and for each the OpenSim trajectory (../shared/
tools/osim_forward.py: OpenSim in its own process, integrator accuracy 1e-8, output every 10 ms,
from r_shoulder_elev = 10 deg, r_elbow_flex = 30 deg at rest, activation = excitation(0), muscles
equilibrated) to OUT/arm26_MUSCLES__CASE.csv, MUSCLES = ``six`` (all; the stored references) or
``five`` (TRIlong switched off: appliesForce false, for a build that cannot load it). The cases keep the elbow inside
its range (0 .. 130 deg): stronger drives take the 5-muscle arm past 180 deg, where OpenSim's
states become NaN.
"""
import argparse
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SHARED = HERE.parents[2] / "shared"
MODEL = HERE.parents[1] / "src" / "myodyn" / "models" / "arm26.osim"   # the shipped copy
T_END = 1.0
MUSCLES = ("TRIlong", "TRIlat", "TRImed", "BIClong", "BICshort", "BRA")
FLEXORS, EXTENSORS = ("BIClong", "BICshort", "BRA"), ("TRIlong", "TRIlat", "TRImed")
INIT = ("r_shoulder_elev=10deg", "r_elbow_flex=30deg")


def _pulse(t, start, end, level, base, edge=0.01):
    up = np.clip((t - start) / edge, 0, 1)
    down = np.clip((end - t) / edge, 0, 1)
    return base + (level - base) * np.minimum(up, down)


def cases():
    """{case: (t, {muscle: excitation})}: steps, bursts, sines and co-contraction."""
    t = np.round(np.arange(0.0, T_END + 1e-9, 0.005), 6)
    steps_f = np.where((t >= 0.2) & (t < 0.5), 0.1, 0.02)
    steps_e = np.where(t >= 0.5, 0.15, 0.02)
    burst_f = _pulse(t, 0.1, 0.2, 0.15, 0.02) + _pulse(t, 0.6, 0.7, 0.13, 0.0)
    burst_e = _pulse(t, 0.35, 0.45, 0.2, 0.02)
    sin_f, sin_e = 0.1 + 0.06 * np.sin(2 * np.pi * 2 * t), 0.1 + 0.06 * np.sin(2 * np.pi * 2 * t + np.pi)
    co = np.interp(t, [0, 0.3, 0.7, 1.0], [0.05, 0.3, 0.3, 0.1])
    out = {}
    for name, f, e in (("steps", steps_f, steps_e), ("bursts", burst_f, burst_e), ("sines", sin_f, sin_e),
                       ("cocontraction", co, 0.9 * co)):
        out[name] = (t, {m: (f if m in FLEXORS else e) for m in MUSCLES})
    return out


def write_excitations(folder):
    folder.mkdir(parents=True, exist_ok=True)
    paths = {}
    for name, (t, cols) in cases().items():
        p = folder / f"exc_{name}.csv"
        with open(p, "w") as fh:
            fh.write("time," + ",".join(MUSCLES) + "\n")
            for i in range(t.size):
                fh.write(",".join(f"{v:.6g}" for v in [t[i]] + [cols[m][i] for m in MUSCLES]) + "\n")
        paths[name] = p
    return paths


def model_with(off=()):
    """A temporary copy of arm26.osim with the muscles ``off`` switched off (appliesForce false)."""
    tree = ET.parse(MODEL)
    for m in tree.getroot().find("Model/ForceSet/objects"):
        if m.get("name") in off:
            m.find("appliesForce").text = "false"
    path = Path(tempfile.mkdtemp()) / "arm26.osim"
    tree.write(path)
    return path


def run(model, exc, out, accuracy=1e-8, dt=0.01, drop=()):
    """One OpenSim forward run (osim_forward.py) written to ``out`` with 8 significant digits."""
    import pandas as pd
    cmd = [sys.executable, str(SHARED / "tools" / "osim_forward.py"), str(model), "--excitations", str(exc),
           "--t-end", str(T_END), "--accuracy", str(accuracy), "--dt", str(dt), "--out", str(out)]
    for item in INIT:
        cmd += ["--init", item]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        sys.exit(f"{model} {exc}: OpenSim failed:\n{res.stderr}")
    table = pd.read_csv(out)
    cols = [c for c in table.columns if c.endswith("|normalized_fiber_length") or c.endswith("|fiber_length")
            or any(c.startswith(f"/forceset/{m}") for m in drop)]
    table.drop(columns=cols).to_csv(out, index=False, float_format="%.8g")
    return res.stdout.strip()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=str(HERE / "arm26"))
    ap.add_argument("--muscles", default="six", choices=["five", "six"])
    ap.add_argument("--cases", default=",".join(cases()))
    a = ap.parse_args(argv)
    out = Path(a.out)
    exc = write_excitations(out)
    off = ("TRIlong",) if a.muscles == "five" else ()
    model = model_with(off)
    for case, path in exc.items():
        if case not in a.cases.split(","):
            continue
        target = out / f"arm26_{a.muscles}__{case}.csv"
        print(f"{target.name}: {run(model, path, target, drop=off)}")


if __name__ == "__main__":
    main()

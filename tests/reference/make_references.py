#!/usr/bin/env python3
"""Regenerate OpenSim 4.6 reference trajectories for the agreement tests.

    python tests/reference/make_references.py [--out tests/reference/opensim] [--only MODEL_SUBSTRING]

Needs ``pip install opensim==4.6``. Runs ../shared/tools/osim_forward.py (OpenSim in its own
process: its bundled CasADi cannot share a process with the casadi wheel) for every
elbow1dof_*.osim model and every excitation case below (and every arm2dof_*.osim model and the
arm cases), at integrator accuracy 1e-8, from elbow_flexion = 30 deg (and shoulder_elevation =
10 deg) at rest, activation = excitation(0), muscles equilibrated; output every 10 ms (20 ms for
the arm) over 2 s, 8 significant digits.
Writes excitations/CASE.csv and opensim/MODEL__CASE.csv.
arm26: OpenSim's Arm26 with the two muscles myodyn cannot reproduce yet (TRIlong, BIClong: wraps
over ellipsoids) switched off (appliesForce false), from r_shoulder_elev = 10 deg and
r_elbow_flex = 30 deg: opensim/arm26_four_muscles__CASE.csv.
"""
import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SHARED = HERE.parents[2] / "shared"   # ../shared/tools: the OpenSim runner
MODELS = HERE.parents[1] / "src" / "myodyn" / "models"   # the shipped models
T_END = 2.0


def _smooth_pulse(t, start, end, level, base, edge=0.01):
    up = np.clip((t - start) / edge, 0, 1)
    down = np.clip((end - t) / edge, 0, 1)
    return base + (level - base) * np.minimum(up, down)


def _step(t, times, levels):
    """Steps between levels at the given times, each edge one 5 ms sample long (as a file holds them)."""
    return np.asarray(levels, dtype=float)[np.searchsorted(np.asarray(times), t, side="right")]


def _emg_envelope(t, seed, bursts, base=0.03, cutoff=8.0):
    """A processed-EMG-like envelope: full-wave rectified white noise modulated by bursts
    [(start, end, level)], low-passed (2nd-order Butterworth, ``cutoff`` Hz, zero phase) and kept in
    [0, 1]: the sample-to-sample wiggle of a real envelope, not a smooth function."""
    from scipy.signal import butter, filtfilt
    rng = np.random.default_rng(seed)
    fs = 1000.0
    tt = np.arange(0.0, T_END + 1e-9, 1 / fs)
    drive = base + sum(_smooth_pulse(tt, a, b, lev, 0.0, edge=0.05) for a, b, lev in bursts)
    raw = np.abs(rng.standard_normal(tt.size)) * drive * np.sqrt(np.pi / 2)   # mean |N(0,1)| = sqrt(2/pi)
    b, a = butter(2, cutoff / (fs / 2))
    env = filtfilt(b, a, raw)
    return np.clip(np.interp(t, tt, env), 0.0, 1.0)


def cases():
    """Excitation histories (time, flexor, extensor) that reach both joint-limit zones; steps, EMG-like
    envelopes and co-contraction for the speed-at-defaults benchmark (issue 14)."""
    t = np.round(np.arange(0.0, T_END + 1e-9, 0.005), 6)
    return {
        # flexor burst drives the elbow into the upper limit zone, extensor burst into the lower one
        "bursts": (t, _smooth_pulse(t, 0.2, 0.55, 0.6, 0.02), _smooth_pulse(t, 1.0, 1.35, 0.7, 0.02)),
        # co-contraction oscillating between the muscles
        "sines": (t, 0.3 + 0.25 * np.sin(2 * np.pi * 1.5 * t), 0.25 + 0.2 * np.sin(2 * np.pi * 1.5 * t + np.pi)),
        # a slow flexor ramp up and down against a constant extensor, then a step of the extensor
        "ramps": (t, np.interp(t, [0, 0.8, 1.4, 2.0], [0.01, 0.5, 0.05, 0.05]),
                  np.where(t < 1.5, 0.05, 0.6)),
        # steps of either muscle (each edge one sample), flexing, holding, extending
        "steps": (t, _step(t, [0.3, 0.9, 1.6], [0.02, 0.5, 0.15, 0.02]), _step(t, [0.6, 1.2, 1.6], [0.03, 0.25, 0.6, 0.1])),
        # EMG-like envelopes: a flexor burst, then an extensor burst, with the other muscle's noise floor
        "emg": (t, _emg_envelope(t, 1, [(0.2, 0.7, 0.45), (1.5, 1.8, 0.2)]),
                _emg_envelope(t, 2, [(0.9, 1.3, 0.5)])),
        # co-contraction: both muscles rise together, the flexor slightly ahead, then relax
        "cocontraction": (t, np.interp(t, [0, 0.3, 0.6, 1.4, 1.7, 2.0], [0.05, 0.05, 0.7, 0.7, 0.1, 0.1]),
                          np.interp(t, [0, 0.4, 0.7, 1.2, 1.6, 2.0], [0.05, 0.05, 0.65, 0.8, 0.1, 0.1])),
    }


ARM_MUSCLES = ("TRIlong", "TRIlat", "TRImed", "BIClong", "BICshort", "BRA")


def arm_cases():
    """Excitation histories for the six arm2dof muscles (flexors BIC*, BRA; extensors TRI*)."""
    t = np.round(np.arange(0.0, T_END + 1e-9, 0.005), 6)
    flex = _smooth_pulse(t, 0.2, 0.6, 0.5, 0.02)
    ext = _smooth_pulse(t, 1.0, 1.4, 0.6, 0.02)
    s1, s2 = 0.25 + 0.2 * np.sin(2 * np.pi * 1.2 * t), 0.25 + 0.2 * np.sin(2 * np.pi * 1.2 * t + np.pi)
    ramp = np.interp(t, [0, 0.8, 1.4, 2.0], [0.02, 0.45, 0.05, 0.05])
    steps_f, steps_e = _step(t, [0.3, 0.9, 1.6], [0.02, 0.45, 0.15, 0.02]), _step(t, [0.6, 1.2, 1.6], [0.03, 0.2, 0.55, 0.1])
    emg_f = _emg_envelope(t, 3, [(0.2, 0.7, 0.4), (1.5, 1.8, 0.2)])
    emg_e = _emg_envelope(t, 4, [(0.9, 1.3, 0.45)])
    co_f = np.interp(t, [0, 0.3, 0.6, 1.4, 1.7, 2.0], [0.05, 0.05, 0.6, 0.6, 0.1, 0.1])
    co_e = np.interp(t, [0, 0.4, 0.7, 1.2, 1.6, 2.0], [0.05, 0.05, 0.55, 0.7, 0.1, 0.1])
    return {
        "arm_steps": (t, {"TRIlong": steps_e, "TRIlat": steps_e, "TRImed": steps_e, "BIClong": steps_f,
                          "BICshort": steps_f, "BRA": steps_f}),
        "arm_emg": (t, {"TRIlong": emg_e, "TRIlat": 0.8 * emg_e, "TRImed": emg_e, "BIClong": emg_f,
                        "BICshort": 0.9 * emg_f, "BRA": emg_f}),
        "arm_cocontraction": (t, {"TRIlong": co_e, "TRIlat": co_e, "TRImed": co_e, "BIClong": co_f, "BICshort": co_f,
                                  "BRA": co_f}),
        "arm_bursts": (t, {"TRIlong": ext, "TRIlat": ext, "TRImed": ext, "BIClong": flex, "BICshort": flex, "BRA": flex}),
        "arm_sines": (t, {"TRIlong": s2, "TRIlat": s2, "TRImed": 0.5 * s2, "BIClong": s1, "BICshort": s1, "BRA": 0.5 * s1}),
        "arm_ramps": (t, {"TRIlong": 0.05 + 0 * t, "TRIlat": 0.05 + 0 * t, "TRImed": np.where(t < 1.5, 0.05, 0.5),
                          "BIClong": ramp, "BICshort": ramp, "BRA": 0.02 + 0 * t}),
    }


def write_arm_excitations(folder):
    folder.mkdir(parents=True, exist_ok=True)
    paths = {}
    for name, (t, cols) in arm_cases().items():
        p = folder / f"{name}.csv"
        with open(p, "w") as fh:
            fh.write("time," + ",".join(ARM_MUSCLES) + "\n")
            for i in range(t.size):
                fh.write(",".join(f"{v:.6g}" for v in [t[i]] + [cols[m][i] for m in ARM_MUSCLES]) + "\n")
        paths[name] = p
    return paths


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


ARM26_OFF = ("TRIlong", "BIClong")


def arm26_four_muscles(folder):
    """A temporary copy of arm26.osim with TRIlong and BIClong switched off (appliesForce false)."""
    import tempfile
    import xml.etree.ElementTree as ET
    tree = ET.parse(MODELS / "arm26.osim")
    for m in tree.getroot().find("Model/ForceSet/objects"):
        if m.get("name") in ARM26_OFF:
            m.find("appliesForce").text = "false"
    path = Path(tempfile.mkdtemp()) / "arm26_four_muscles.osim"
    tree.write(path)
    return path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=str(HERE / "opensim"))
    ap.add_argument("--only", default="")
    ap.add_argument("--cases", default="", help="comma-separated case names (default: all)")
    ap.add_argument("--excitations-out", default=str(HERE / "excitations"))
    a = ap.parse_args(argv)
    exc = write_excitations(Path(a.excitations_out))
    arm_exc = write_arm_excitations(Path(a.excitations_out))
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = [(m, exc, ["elbow_flexion=30deg"]) for m in sorted((MODELS).glob("elbow1dof_*.osim"))]
    jobs += [(m, arm_exc, ["shoulder_elevation=10deg", "elbow_flexion=30deg"])
             for m in sorted((MODELS).glob("arm2dof_*.osim"))]
    jobs += [(arm26_four_muscles(out), {k: v for k, v in arm_exc.items() if k in ("arm_bursts", "arm_sines")},
              ["r_shoulder_elev=10deg", "r_elbow_flex=30deg"])]
    for model, cases_, init in jobs:
        if a.only not in model.name:
            continue
        for case, path in cases_.items():
            if a.cases and case not in a.cases.split(","):
                continue
            target = out / f"{model.stem}__{case}.csv"
            dt = "0.01" if model.name.startswith("elbow1dof") else "0.02"      # keep the arm files small
            if model.name.startswith("arm26"):
                target = out / f"arm26_four_muscles__{case}.csv"
            cmd = [sys.executable, str(SHARED / "tools" / "osim_forward.py"), str(model), "--excitations", str(path),
                   "--t-end", str(T_END), "--accuracy", "1e-8", "--dt", dt, "--out", str(target)]
            for item in init:
                cmd += ["--init", item]
            run = subprocess.run(cmd, capture_output=True, text=True)
            if run.returncode != 0:
                sys.exit(f"{model.name} {case}: OpenSim failed:\n{run.stderr}")
            import pandas as pd
            # keep the files small: 8 digits; no normalized fiber length (it is fiber_length / l_opt),
            # and for the arm no fiber lengths at all (the tests compare angles, activations, forces, arms)
            table = pd.read_csv(target)
            drop = [c for c in table.columns if c.endswith("|normalized_fiber_length")
                    or (model.name.startswith("arm2") and c.endswith("|fiber_length"))
                    or (model.name.startswith("arm26") and any(c.startswith(f"/forceset/{m}") for m in ARM26_OFF))]
            table.drop(columns=drop).to_csv(target, index=False, float_format="%.8g")
            print(f"{target.name}: {run.stdout.strip()}")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""OpenSim 4.6 references for inverse dynamics and static optimization (tests/test_inverse.py).

    python tests/reference/make_inverse_references.py [--out tests/reference/inverse]

Needs ``pip install opensim==4.6``; OpenSim is imported only inside ``main`` (its bundled CasADi
cannot share a process with the casadi wheel), so the tests may import ``motions`` from here.

Motions (smooth, analytic, written as .mot in degrees every 10 ms over 2 s, 12 digits):
* ``elbow_motion.mot``: elbow_flexion = 72.5 - 69.5 cos(pi t) deg (3..142 deg: into both
  joint-limit zones, 5 and 140 deg, at the ends);
* ``arm_motion.mot``: shoulder_elevation = 30 + 25 sin(pi t) deg,
  elbow_flexion = 70 + 50 sin(1.5 pi t + 0.5) deg.
OpenSim runs, with no low-pass filter (``lowpass_cutoff_frequency_for_coordinates = -1``; the
tools fit quintic GCV splines to the coordinates and differentiate them):
* InverseDynamicsTool, forces_to_exclude = Muscles (the CoordinateLimitForces stay in):
  ``ID__FAMILY.csv`` with ``time, /jointset/J/C|moment`` (N m) for elbow1dof and arm2dof;
* AnalyzeTool + StaticOptimization (activation exponent 2, use_muscle_physiology true, model
  force set, convergence 1e-8): ``SO__MODEL.csv`` with ``time, /forceset/M/activation,
  /forceset/M|tendon_force`` (the actuation a F_opt) for the four muscle classes of both families.
* the same two on ``elbow_noisy_motion.mot`` (the elbow motion plus 0.3 deg of 17-43 Hz sines)
  with ``lowpass_cutoff_frequency_for_coordinates = 6`` (Hz): ``ID6__elbow1dof.csv`` and
  ``SO6__elbow1dof_Thelen2003Muscle.csv``.
8 significant digits.
"""
import argparse
import math
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
MODELS = HERE.parents[1] / "src" / "myodyn" / "models"   # the shipped models
CLASSES = ("Thelen2003Muscle", "DeGrooteFregly2016Muscle", "Millard2012EquilibriumMuscle", "RigidTendonMuscle")
TIMES = np.round(np.arange(0.0, 2.0 + 1e-9, 0.01), 6)


def elbow_motion(t):
    """{coordinate: (q, q', q'')} in rad, rad/s, rad/s^2 at times t (s)."""
    A, m, w = math.radians(69.5), math.radians(72.5), math.pi
    return {"elbow_flexion": (m - A * np.cos(w * t), A * w * np.sin(w * t), A * w * w * np.cos(w * t))}


def arm_motion(t):
    a1, m1, w1 = math.radians(25.0), math.radians(30.0), math.pi
    a2, m2, w2 = math.radians(50.0), math.radians(70.0), 1.5 * math.pi
    s2 = w2 * t + 0.5
    return {"shoulder_elevation": (m1 + a1 * np.sin(w1 * t), a1 * w1 * np.cos(w1 * t), -a1 * w1 * w1 * np.sin(w1 * t)),
            "elbow_flexion": (m2 + a2 * np.sin(s2), a2 * w2 * np.cos(s2), -a2 * w2 * w2 * np.sin(s2))}


def noisy_elbow_motion(t):
    """The elbow motion plus 0.3 deg of deterministic "noise" (sines at 17, 29 and 43 Hz), for the
    6 Hz low-pass comparison (derivatives: those of the smooth part only)."""
    (q, qd, qdd), = elbow_motion(t).values()
    noise = math.radians(0.1) * (np.sin(2 * np.pi * 17 * t) + np.sin(2 * np.pi * 29 * t + 1.0)
                                 + np.sin(2 * np.pi * 43 * t + 2.0))
    return {"elbow_flexion": (q + noise, qd, qdd)}


def motions():
    """{family: (motion function, .mot file name)}."""
    return {"elbow1dof": (elbow_motion, "elbow_motion.mot"), "arm2dof": (arm_motion, "arm_motion.mot")}


def write_mot(path, fn):
    cols = fn(TIMES)
    names = list(cols)
    with open(path, "w") as f:
        f.write(f"{path.stem}\nversion=1\nnRows={TIMES.size}\nnColumns={len(names) + 1}\ninDegrees=yes\nendheader\n")
        f.write("time\t" + "\t".join(names) + "\n")
        for i, t in enumerate(TIMES):
            f.write(f"{t:.6f}\t" + "\t".join(f"{math.degrees(cols[n][0][i]):.12g}" for n in names) + "\n")


def _read_sto(path):
    import pandas as pd
    lines = Path(path).read_text().splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.strip().lower() == "endheader") + 1
    names = lines[start].split("\t")
    data = np.array([[float(x) for x in ln.split()] for ln in lines[start + 1:] if ln.strip()])
    return pd.DataFrame(data, columns=[n.strip() for n in names])


def run_id(osim, model_path, mot, work, cutoff=-1.0):
    model = osim.Model(str(model_path))
    tool = osim.InverseDynamicsTool()
    tool.setModel(model)
    tool.setCoordinatesFileName(str(mot))
    tool.setLowpassCutoffFrequency(cutoff)
    excluded = osim.ArrayStr()
    excluded.append("Muscles")
    tool.setExcludedForces(excluded)
    tool.setStartTime(float(TIMES[0]))
    tool.setEndTime(float(TIMES[-1]))
    tool.setResultsDir(str(work))
    tool.setOutputGenForceFileName("id.sto")
    tool.run()
    table = _read_sto(Path(work) / "id.sto")
    cs = model.getCoordinateSet()
    out = {"time": table["time"]}
    for i in range(cs.getSize()):
        c = cs.get(i)
        out[f"/jointset/{c.getJoint().getName()}/{c.getName()}|moment"] = table[f"{c.getName()}_moment"]
    return out


def run_so(osim, model_path, mot, work, cutoff=-1.0):
    model = osim.Model(str(model_path))
    model.initSystem()
    tool = osim.AnalyzeTool()
    tool.setModel(model)
    tool.setName("so")
    tool.setCoordinatesFileName(str(mot))
    tool.setLowpassCutoffFrequency(cutoff)
    tool.setInitialTime(float(TIMES[0]))
    tool.setFinalTime(float(TIMES[-1]))
    tool.setResultsDir(str(work))
    so = osim.StaticOptimization()
    so.setStartTime(float(TIMES[0]))
    so.setEndTime(float(TIMES[-1]))
    so.setUseModelForceSet(True)
    so.setActivationExponent(2.0)
    so.setUseMusclePhysiology(True)
    so.setConvergenceCriterion(1e-8)
    model.addAnalysis(so)
    state = model.initSystem()
    tool.loadStatesFromFile(state)
    tool.run()
    act = _read_sto(Path(work) / "so_StaticOptimization_activation.sto")
    force = _read_sto(Path(work) / "so_StaticOptimization_force.sto")
    ms = model.getMuscles()
    out = {"time": act["time"]}
    for i in range(ms.getSize()):
        n = ms.get(i).getName()
        out[f"/forceset/{n}/activation"] = act[n]
        out[f"/forceset/{n}|tendon_force"] = force[n]
    return out


def main(argv=None):
    import opensim as osim
    import pandas as pd

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=str(HERE / "inverse"))
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    osim.Logger.removeFileSink()           # no opensim.log in the working directory
    osim.Logger.setLevelString("error")
    for family, (fn, mot_name) in motions().items():
        mot = out / mot_name
        write_mot(mot, fn)
        with tempfile.TemporaryDirectory() as work:
            table = run_id(osim, MODELS / f"{family}_Thelen2003Muscle.osim", mot, work)
        pd.DataFrame(table).to_csv(out / f"ID__{family}.csv", index=False, float_format="%.8g")
        for cls in CLASSES:
            with tempfile.TemporaryDirectory() as work:
                table = run_so(osim, MODELS / f"{family}_{cls}.osim", mot, work)
            pd.DataFrame(table).to_csv(out / f"SO__{family}_{cls}.csv", index=False, float_format="%.8g")
            print(f"{family}_{cls}: done")
    # the 6 Hz low-pass filter of both tools, on a noisy elbow motion
    mot = out / "elbow_noisy_motion.mot"
    write_mot(mot, noisy_elbow_motion)
    model = MODELS / "elbow1dof_Thelen2003Muscle.osim"
    with tempfile.TemporaryDirectory() as work:
        table = run_id(osim, model, mot, work, cutoff=6.0)
    pd.DataFrame(table).to_csv(out / "ID6__elbow1dof.csv", index=False, float_format="%.8g")
    with tempfile.TemporaryDirectory() as work:
        table = run_so(osim, model, mot, work, cutoff=6.0)
    pd.DataFrame(table).to_csv(out / "SO6__elbow1dof_Thelen2003Muscle.csv", index=False, float_format="%.8g")
    print("elbow1dof noisy, 6 Hz: done")


if __name__ == "__main__":
    main()

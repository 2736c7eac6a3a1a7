"""Forward-simulation speed of the built-in elbow: simulated seconds per wall-clock second.

    python benchmarks/forward_elbow.py [--repeats 20] [--out benchmarks/results/forward_elbow.txt]

Case: 1 s of the elbow from 30 deg at rest, flexor excitation stepping 0.01 -> 0.5 at 0.1 s,
extensor 0.01, output every 1 ms. Timed: the second and later calls of ``myodyn.simulate``
(compilation excluded; equilibrium, integration and outputs included), median of the repeats.
Accuracy: max elbow-angle error against a reference at rtol = atol = 1e-11.
If OpenSim (``pip install opensim``) is importable, the same case on
../shared/models/elbow1dof_Thelen2003Muscle.osim (the model the built-in elbow reproduces)
is timed with OpenSim's Manager.integrate at accuracy 1e-5 (its ForwardTool default),
model loading and equilibration excluded, and the ratio is printed.
"""
import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

import myodyn

T_END, STEP_T, LOW, HIGH = 1.0, 0.1, 0.01, 0.5
EXC = {"flexor": myodyn.Step(STEP_T, LOW, HIGH), "extensor": LOW}
INIT = {"elbow_flexion": math.radians(30.0)}
OSIM = Path(__file__).resolve().parents[2] / "shared" / "models" / "elbow1dof_Thelen2003Muscle.osim"


def time_myodyn(model, repeats, **kw):
    myodyn.simulate(model, EXC, t_end=T_END, initial=INIT, **kw)         # compile and warm up
    walls, integ = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = myodyn.simulate(model, EXC, t_end=T_END, initial=INIT, **kw)
        walls.append(time.perf_counter() - t0)
        integ.append(r.report.wall_time)
    return r, statistics.median(walls), statistics.median(integ)


def time_opensim(repeats, accuracy=1e-5):
    import opensim as osim
    osim.Logger.setLevelString("error")
    walls, q = [], None
    for _ in range(repeats):
        model = osim.Model(str(OSIM))
        ctrl = osim.PrescribedController()
        muscles = model.updMuscles()
        for i in range(muscles.getSize()):
            ctrl.addActuator(muscles.get(i))
        f = osim.PiecewiseLinearFunction()   # the same step, as OpenSim's tools replay samples
        for t, u in ((0.0, LOW), (STEP_T - 1e-9, LOW), (STEP_T, HIGH), (T_END, HIGH)):
            f.addPoint(t, u)
        ctrl.prescribeControlForActuator("flexor", f)
        ctrl.prescribeControlForActuator("extensor", osim.Constant(LOW))
        model.addController(ctrl)
        state = model.initSystem()
        model.getCoordinateSet().get("elbow_flexion").setValue(state, INIT["elbow_flexion"])
        for name, a in (("flexor", LOW), ("extensor", LOW)):
            model.getMuscles().get(name).setActivation(state, a)
        model.equilibrateMuscles(state)
        mgr = osim.Manager(model)
        mgr.setIntegratorAccuracy(accuracy)
        mgr.initialize(state)
        t0 = time.perf_counter()
        s = mgr.integrate(T_END)
        walls.append(time.perf_counter() - t0)
        q = model.getCoordinateSet().get("elbow_flexion").getValue(s)
    return statistics.median(walls), q


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "forward_elbow.txt"))
    a = ap.parse_args(argv)
    model = myodyn.load("elbow")
    ref = myodyn.simulate(model, EXC, t_end=T_END, initial=INIT, rtol=1e-11, atol=1e-11)
    lines = [f"myodyn {myodyn.__version__}, python {sys.version.split()[0]}, case: elbow, 1 s, flexor step "
             f"{LOW}->{HIGH} at {STEP_T} s, output every 1 ms, median of {a.repeats}"]
    cases = [("cvodes-bdf rtol 1e-6", dict(rtol=1e-6, atol=1e-8)),
             ("cvodes-bdf rtol 1e-4", dict(rtol=1e-4, atol=1e-6)),
             ("rk4 step 1e-4", dict(integrator=myodyn.RK4(step=1e-4)))]
    best = None
    for label, kw in cases:
        r, wall, integ = time_myodyn(model, a.repeats, **kw)
        err = math.degrees(np.max(np.abs(r["elbow_flexion"] - ref["elbow_flexion"])))
        lines.append(f"  myodyn {label:22s}: {T_END / wall:8.1f} simulated s per wall s (whole simulate call "
                     f"{wall * 1e3:6.2f} ms; integration alone {integ * 1e3:6.2f} ms), max angle error {err:.2e} deg")
        if label.startswith("cvodes-bdf rtol 1e-6"):
            best = (wall, err)
    try:
        osim_wall, q_end = time_opensim(max(3, a.repeats // 4))
        err = abs(math.degrees(q_end - ref["elbow_flexion"][-1]))
        lines.append(f"  OpenSim Manager.integrate accuracy 1e-5: {T_END / osim_wall:8.1f} simulated s per wall s "
                     f"({osim_wall * 1e3:.2f} ms), final angle error {err:.2e} deg")
        lines.append(f"  ratio: myodyn (rtol 1e-6, whole call) is {osim_wall / best[0]:.1f}x faster than OpenSim")
    except ImportError:
        lines.append("  OpenSim not installed: no side-by-side figure (pip install opensim==4.6)")
    text = "\n".join(lines)
    print(text)
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(text + "\n")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""OpenSim side of the benchmarks (imports OpenSim only; run it in its own process).

    python _opensim_run.py MODEL.osim EXC.csv T_END "COORD=DEG;COORD=DEG" ACCURACY REPEATS GRID_DT OUT.csv

Times ``Manager.integrate(T_END)`` in one call (model loading, initSystem and
equilibrateMuscles excluded; the median of REPEATS fresh runs), then integrates once more
reporting every GRID_DT s (not timed) and writes the coordinate trajectories to OUT.csv (columns
/jointset/J/C/value). Prints JSON.
"""
import json
import math
import statistics
import sys
import time

import numpy as np
import opensim as osim


def prepared(model_path, exc_path, init):
    exc = np.genfromtxt(exc_path, delimiter=",", names=True)
    model = osim.Model(model_path)
    ctrl = osim.PrescribedController()
    muscles = model.updMuscles()
    names = [muscles.get(i).getName() for i in range(muscles.getSize())]
    for i in range(muscles.getSize()):
        ctrl.addActuator(muscles.get(i))
    for n in names:
        f = osim.PiecewiseLinearFunction()
        for t, u in zip(exc["time"], exc[n]):
            f.addPoint(float(t), float(u))
        ctrl.prescribeControlForActuator(n, f)
    model.addController(ctrl)
    state = model.initSystem()
    for name, deg in init.items():
        model.getCoordinateSet().get(name).setValue(state, math.radians(deg))
    for i in range(muscles.getSize()):
        m = model.getMuscles().get(i)
        if m.getConcreteClassName() != "RigidTendonMuscle":
            m.setActivation(state, float(exc[m.getName()][0]))
    model.equilibrateMuscles(state)
    return model, state


def main():
    model_path, exc_path, t_end, init, accuracy, repeats, grid_dt, out = sys.argv[1:9]
    init = {k: float(v) for k, v in (item.split("=") for item in init.split(";"))}
    t_end, accuracy, repeats, grid_dt = float(t_end), float(accuracy), int(repeats), float(grid_dt)
    osim.Logger.setLevelString("error")
    walls = []
    for _ in range(repeats):
        model, state = prepared(model_path, exc_path, init)
        mgr = osim.Manager(model)
        mgr.setIntegratorAccuracy(accuracy)
        mgr.initialize(state)
        t0 = time.perf_counter()
        mgr.integrate(t_end)
        walls.append(time.perf_counter() - t0)
    model, state = prepared(model_path, exc_path, init)
    mgr = osim.Manager(model)
    mgr.setIntegratorAccuracy(accuracy)
    mgr.initialize(state)
    cs = model.getCoordinateSet()
    coords = [cs.get(i) for i in range(cs.getSize())]
    names = [f"/jointset/{c.getJoint().getName()}/{c.getName()}/value" for c in coords]
    rows = [[0.0] + [c.getValue(state) for c in coords]]
    n = int(round(t_end / grid_dt))
    for k in range(1, n + 1):
        s = mgr.integrate(k * grid_dt)
        rows.append([s.getTime()] + [c.getValue(s) for c in coords])
    np.savetxt(out, np.array(rows), delimiter=",", header=",".join(["time"] + names), comments="")
    print(json.dumps({"wall_s": statistics.median(walls), "walls": walls}))


if __name__ == "__main__":
    main()

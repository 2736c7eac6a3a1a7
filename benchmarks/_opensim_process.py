#!/usr/bin/env python3
"""A whole OpenSim forward run as a user scripts it (imports OpenSim only; timed as a process).

    python _opensim_process.py MODEL.osim EXC.csv T_END "COORD=DEG;COORD=DEG" ACCURACY OUT.sto

Loads the model, replays EXC.csv (time + one column per muscle, linear interpolation) through a
PrescribedController, sets the coordinates, activation = excitation(0), equilibrates the muscles,
runs ``Manager.integrate(T_END)`` once at ACCURACY and writes the states table to OUT.sto.
"""
import sys

from _opensim_run import prepared

import opensim as osim


def main():
    model_path, exc_path, t_end, init, accuracy, out = sys.argv[1:7]
    init = {k: float(v) for k, v in (item.split("=") for item in init.split(";"))}
    osim.Logger.setLevelString("error")
    model, state = prepared(model_path, exc_path, init)
    mgr = osim.Manager(model)
    mgr.setIntegratorAccuracy(float(accuracy))
    mgr.initialize(state)
    mgr.integrate(float(t_end))
    osim.STOFileAdapter.write(mgr.getStatesTable(), out)


if __name__ == "__main__":
    main()

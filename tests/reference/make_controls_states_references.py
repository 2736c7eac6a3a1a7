#!/usr/bin/env python3
"""OpenSim 4.6 references for ControlSet excitations and initial-states files.

    python tests/reference/make_controls_states_references.py    (imports OpenSim; writes tests/reference/controls/)

1. ControlSets written by OpenSim itself (opensim.ControlSet of ControlLinear, ``print``):
   ``linear.xml`` (flexor.excitation: linear, extrapolated; extensor: linear, held past the ends)
   and ``steps.xml`` (flexor: steps; extensor.excitation: steps), and OpenSim's
   ``ControlLinear.getControlValue`` at many times, node times and just beside them included:
   ``getControlValue.csv`` (columns FILE|CONTROL).
2. ForwardTool runs (OpenSim's ControlSetController playing the ControlSet) of
   elbow1dof_Thelen2003Muscle over [0, 1] s at integrator accuracy 1e-8 from an initial-states
   file (elbow 30 deg at rest, activations 0.05, solve_for_equilibrium_for_auxiliary_states true):
   ``forward_linear.csv``, ``forward_steps.csv`` (every integrator step OpenSim stored, radians).
3. States files written by OpenSim: a Manager run of elbow1dof_Thelen2003Muscle and
   elbow1dof_DeGrooteFregly2016Muscle from t = -0.2 s under constant excitations, states collected
   in a StatesTrajectory at uneven times (-0.2 ... 0 ... 0.05 s) and written as a TimeSeriesTable
   (4.x labels: ``/jointset/elbow/elbow_flexion/value``, ``/forceset/flexor/fiber_length``):
   ``states_CLASS.sto``; and the same rows under the pre-4.0 labels (``elbow_flexion``,
   ``elbow_flexion_u``, ``flexor.activation``, ``flexor.fiber_length``) written by an OpenSim
   Storage: ``states_old_labels_Thelen2003Muscle.sto``. ForwardTool from each (row at t = 0,
   solve_for_equilibrium_for_auxiliary_states false: muscle states as given) under linear.xml:
   ``forward_from_states_CLASS.csv`` and ``forward_from_old_labels_Thelen2003Muscle.csv``.
"""
from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np
import opensim as osim

HERE = Path(__file__).resolve().parent
MODELS = HERE.parents[2] / "shared" / "models"
OUT = HERE / "controls"
CONTROLS = {
    "linear": [("flexor.excitation", False, True, [0.0, 0.1, 0.25, 0.4, 0.6, 0.8], [0.05, 0.4, 0.6, 0.1, 0.3, 0.2]),
               ("extensor", False, False, [0.05, 0.3, 0.5, 0.9], [0.05, 0.3, 0.5, 0.1])],
    "steps": [("flexor", True, True, [0.0, 0.1, 0.25, 0.4, 0.6, 0.8], [0.05, 0.4, 0.6, 0.1, 0.3, 0.2]),
              ("extensor.excitation", True, False, [0.05, 0.3, 0.5, 0.9], [0.05, 0.3, 0.5, 0.1])],
}
STATE_TIMES = [-0.2, -0.15, -0.1037, -0.05, -0.0123, 0.0, 0.02, 0.05]


def write_controls():
    paths = {}
    for name, controls in CONTROLS.items():
        cs = osim.ControlSet()
        cs.setName(name)
        for cname, steps, extrapolate, times, values in controls:
            c = osim.ControlLinear()
            c.setName(cname)
            c.setUseSteps(steps)
            c.setExtrapolate(extrapolate)
            for t, v in zip(times, values):
                c.setControlValue(t, v)
            cs.cloneAndAppend(c)
        paths[name] = OUT / f"{name}.xml"
        cs.printToXML(str(paths[name]))
    return paths


def control_values(paths):
    times = set(np.round(np.linspace(-0.2, 1.2, 141), 12))
    for controls in CONTROLS.values():
        for *_, ts, _ in controls:
            for t in ts:
                times |= {t, t - 1e-9, t + 1e-9}
    times = np.array(sorted(times))
    cols, header = [times], ["time"]
    for name, path in paths.items():
        cs = osim.ControlSet(str(path))       # read back: what OpenSim reads from its own file
        for i in range(cs.getSize()):
            c = osim.ControlLinear.safeDownCast(cs.get(i))
            cols.append([c.getControlValue(float(t)) for t in times])
            header.append(f"{name}|{c.getName()}")
    np.savetxt(OUT / "getControlValue.csv", np.column_stack(cols), delimiter=",", header=",".join(header),
               comments="", fmt="%.17g")


def forward(model_file, controls, states, solve, out, name="run"):
    """ForwardTool over [0, 1] s; its states file (every stored integrator step) -> out (CSV)."""
    results = Path(tempfile.mkdtemp())
    tool = osim.ForwardTool()
    tool.setName(name)
    tool.setModelFilename(str(model_file))
    tool.setControlsFileName(str(controls))
    tool.setStatesFileName(str(states))
    tool.setInitialTime(0.0)
    tool.setFinalTime(1.0)
    tool.setSolveForEquilibrium(solve)
    tool.setErrorTolerance(1e-8)
    tool.setMaxDT(1.0)
    tool.setResultsDir(str(results))
    setup = results / "setup.xml"
    tool.printToXML(str(setup))
    tool = osim.ForwardTool(str(setup))
    if not tool.run():
        raise SystemExit(f"ForwardTool failed on {model_file} / {controls}")
    table = osim.TimeSeriesTable(str(results / f"{name}_states.sto"))
    labels = list(table.getColumnLabels())
    t = np.array(table.getIndependentColumn())
    data = table.getMatrix().to_numpy()
    keep = slice(None) if t.size <= 400 else np.unique(np.r_[np.linspace(0, t.size - 1, 400).astype(int)])
    np.savetxt(out, np.column_stack([t, data])[keep], delimiter=",", header=",".join(["time"] + labels),
               comments="", fmt="%.12g")
    print(f"wrote {out} ({t.size} steps stored by OpenSim)")


def initial_file(model_file, path):
    """A one-row states file (4.x labels): elbow 30 deg at rest, activations 0.05."""
    model = osim.Model(str(model_file))
    model.initSystem()
    sv = model.getStateVariableNames()
    names = [sv.get(i) for i in range(sv.getSize())]
    values = {n: 0.0 for n in names}
    values["/jointset/elbow/elbow_flexion/value"] = math.radians(30)
    for n in names:
        if n.endswith("/activation"):
            values[n] = 0.05
    table = osim.TimeSeriesTable()
    table.setColumnLabels(names)
    table.appendRow(0.0, osim.RowVector([values[n] for n in names]))
    table.addTableMetaDataString("inDegrees", "no")
    osim.STOFileAdapter.write(table, str(path))


def states_file(cls, path):
    """OpenSim's own states at STATE_TIMES from a Manager run starting at -0.2 s (StatesTrajectory)."""
    model = osim.Model(str(MODELS / f"elbow1dof_{cls}.osim"))
    ctrl = osim.PrescribedController()
    levels = {"flexor": 0.35, "extensor": 0.1}
    for i in range(model.getMuscles().getSize()):
        m = model.getMuscles().get(i)
        ctrl.addActuator(m)
        ctrl.prescribeControlForActuator(m.getName(), osim.Constant(levels[m.getName()]))
    model.addController(ctrl)
    state = model.initSystem()
    state.setTime(STATE_TIMES[0])
    model.getCoordinateSet().get("elbow_flexion").setValue(state, math.radians(40))
    for i in range(model.getMuscles().getSize()):
        model.getMuscles().get(i).setActivation(state, 0.05)
    model.equilibrateMuscles(state)
    mgr = osim.Manager(model)
    mgr.setIntegratorAccuracy(1e-10)
    mgr.initialize(state)
    traj = osim.StatesTrajectory()
    traj.append(state)
    for t in STATE_TIMES[1:]:
        traj.append(mgr.integrate(t))
    table = traj.exportToTable(model)
    table.addTableMetaDataString("inDegrees", "no")
    osim.STOFileAdapter.write(table, str(path))
    print(f"wrote {path} ({table.getNumRows()} rows: {list(table.getColumnLabels())})")
    return table


def old_label(label):
    """A 4.x state path under the pre-4.0 Storage label OpenSim still matches (TableUtilities)."""
    parts = label.strip("/").split("/")
    if label.endswith("/value"):
        return parts[-2]
    if label.endswith("/speed"):
        return parts[-2] + "_u"
    return f"{parts[-2]}.{parts[-1]}"


def old_labels_file(table, path):
    sto = osim.Storage()
    labels = osim.ArrayStr()
    labels.append("time")
    for c in table.getColumnLabels():
        labels.append(old_label(c))
    sto.setColumnLabels(labels)
    t = np.array(table.getIndependentColumn())
    data = table.getMatrix().to_numpy()
    for k in range(t.size):
        v = osim.Vector(data.shape[1], 0.0)
        for j in range(data.shape[1]):
            v.set(j, float(data[k, j]))
        sto.append(float(t[k]), v)
    sto.setName("old_labels")
    sto.setInDegrees(False)
    sto.printToFile(str(path), "w")
    print(f"wrote {path}")


def main():
    osim.Logger.setLevelString("error")
    OUT.mkdir(exist_ok=True)
    paths = write_controls()
    control_values(paths)
    thelen = MODELS / "elbow1dof_Thelen2003Muscle.osim"
    init = Path(tempfile.mkdtemp()) / "init.sto"
    initial_file(thelen, init)
    for name, p in paths.items():
        forward(thelen, p, init, True, OUT / f"forward_{name}.csv")
    for cls in ("Thelen2003Muscle", "DeGrooteFregly2016Muscle"):
        sp = OUT / f"states_{cls}.sto"
        table = states_file(cls, sp)
        forward(MODELS / f"elbow1dof_{cls}.osim", paths["linear"], sp, False, OUT / f"forward_from_states_{cls}.csv")
        if cls == "Thelen2003Muscle":
            op = OUT / f"states_old_labels_{cls}.sto"
            old_labels_file(table, op)
            forward(MODELS / f"elbow1dof_{cls}.osim", paths["linear"], op, False,
                    OUT / f"forward_from_old_labels_{cls}.csv")


if __name__ == "__main__":
    main()

"""OpenSim tool setups run through myodyn's solvers (``myodyn run SETUP.xml``).

:func:`run_setup` reads a setup (:func:`myodyn.io.setup.read_setup`), loads its model, runs the
matching solver through the public API and writes the results under OpenSim's file names and
column labels, in Storage's layout (:func:`myodyn.io.sto.write_storage`), so that a pipeline
that reads OpenSim's outputs reads these:

* ForwardTool -> :func:`myodyn.simulate`: ``NAME_states.sto`` (every state by its 4.x path, rad),
  ``NAME_states_degrees.mot`` (coordinates and speeds in degrees, SIMM header) and
  ``NAME_controls.sto`` (the excitations, one column per muscle);
* InverseDynamicsTool -> :func:`myodyn.inverse` with ``method=None``: ``output_gen_force_file``
  with ``COORDINATE_moment`` columns (N m) at the motion's times in ``time_range``;
* AnalyzeTool + StaticOptimization -> :func:`myodyn.inverse` with
  :class:`myodyn.StaticOptimization` (the passive fiber force left out, as OpenSim):
  ``NAME_StaticOptimization_activation.sto``, ``NAME_StaticOptimization_force.sto`` (N) and
  ``NAME_StaticOptimization_controls.xml`` (the activations as a ControlSet), at the motion's
  times in [initial_time, final_time].

Times as OpenSim picks them: a tool's start and end are the last sample of the motion at or
before each (``Storage::findIndex``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .errors import InputError
from .io.setup import ToolSetup, read_setup
from .io.sto import write_storage
from .simulate import Adaptive, Rosenbrock, default_integrator

#: AbstractTool's defaults (OpenSim 4.6), used when a setup leaves the element out
DEFAULTS = {"initial_time": 0.0, "final_time": 1.0, "integrator_error_tolerance": 1e-5, "output_precision": 8,
            "maximum_number_of_integrator_steps": 20000, "maximum_integrator_step_size": 1.0,
            "solve_for_equilibrium_for_auxiliary_states": False, "lowpass_cutoff_frequency": -1.0}


@dataclass
class ToolRun:
    """What :func:`run_setup` did: the ``setup``, the solver's ``result``, the ``files`` written
    and ``notes`` (settings accepted that change nothing, differences from OpenSim's run)."""

    setup: ToolSetup
    result: object
    files: list
    notes: list

    @property
    def success(self) -> bool:
        return bool(self.result.success)

    def summary(self) -> str:
        lines = [f"{self.setup.file}: {self.setup.kind.replace('_', ' ')} '{self.setup.name}' on "
                 f"{self.setup.model_file.name}; {self.result.report}"]
        lines += [f"note: {n}" for n in self.notes]
        lines += [f"wrote {f}" for f in self.files]
        return "\n".join(lines)


def _get(setup, key):
    return setup.settings.get(key, DEFAULTS.get(key))


def _load(setup, skip_unsupported):
    import myodyn
    return myodyn.load(setup.model_file, skip_unsupported=skip_unsupported)


def _rows(times, t0, t1):
    """Indices of the rows OpenSim's tools use between t0 and t1 (Storage::findIndex: the last row
    at or before each time, the first row if none)."""
    i0 = max(int(np.searchsorted(times, t0, side="right")) - 1, 0)
    i1 = max(int(np.searchsorted(times, t1, side="right")) - 1, 0)
    return np.arange(i0, i1 + 1)


def run_setup(path, skip_unsupported=False, output_dt=0.001) -> ToolRun:
    """Run an OpenSim tool setup file and write its outputs into its results directory.

    ``skip_unsupported``: load the model leaving out the muscles myodyn cannot reproduce (named in
    the notes). ``output_dt`` (s): ForwardTool's rows (OpenSim writes one per integrator step;
    myodyn every ``output_dt``, the integrator's error control is the same either way).
    """
    setup = read_setup(path)
    from .outputs import check_folder
    check_folder(setup.results_directory, f"{path}: <results_directory>")       # before any work
    model = _load(setup, skip_unsupported)
    notes = list(setup.notes)
    if model.omitted:
        notes.append(f"left out of the model (skip_unsupported): {', '.join(model.omitted)}")
    setup.results_directory.mkdir(parents=True, exist_ok=True)
    run = {"forward": _forward, "inverse_dynamics": _inverse_dynamics, "static_optimization": _static_optimization}
    return run[setup.kind](setup, model, notes, output_dt)


# -- ForwardTool ---------------------------------------------------------------------------------
def _opensim_state_order(model):
    """The model's state names in OpenSim's order: per coordinate its value then its speed, then
    the muscles' states in the model's order."""
    names = list(model.states.names)
    order = []
    for cp in model.skeleton.coordinate_paths():
        order += [names.index(f"{cp}/value"), names.index(f"{cp}/speed")]
    order += [i for i in range(len(names)) if i not in order]
    return [names[i] for i in order]


def _forward(setup, model, notes, output_dt):
    import myodyn
    ti, tf = _get(setup, "initial_time"), _get(setup, "final_time")
    tol = _get(setup, "integrator_error_tolerance")
    integrator = default_integrator(tol, tol)
    if isinstance(integrator, Rosenbrock):
        # the tool's maximum step is the Rosenbrock's: compiled now, not stood in for by CVODES meanwhile
        integrator = replace(integrator, max_step=_get(setup, "maximum_integrator_step_size"),
                             max_steps=_get(setup, "maximum_number_of_integrator_steps"), build="wait")
    else:
        integrator = Adaptive(rtol=tol, atol=tol, max_steps=_get(setup, "maximum_number_of_integrator_steps"))
        notes.append(f"CVODES (BDF): no C compiler for the compiled Rosenbrock here; "
                     f"maximum_integrator_step_size is not imposed on it")
    if "minimum_integrator_step_size" in setup.settings:
        notes.append(f"minimum_integrator_step_size {setup.settings['minimum_integrator_step_size']:g} s: a floor "
                     f"myodyn's error control does not need")
    kw = {}
    states = setup.settings.get("states_file")
    equilibrate = _get(setup, "solve_for_equilibrium_for_auxiliary_states")
    if states is not None:
        from .io.states import read_initial_states
        init = read_initial_states(states, model, time=ti)
        if init.time != ti:                    # OpenSim starts at the row's time, no interpolation
            notes.append(f"initial_time {ti:g} s moved to {init.time:g} s, the states file's row at or before it "
                         f"(as ForwardTool)")
            ti = init.time
        if equilibrate:                        # ForwardTool sets every state, then equilibrateMuscles
            muscle_states = {n for m in model.muscles for n in model.states.names
                             if n.startswith(f"/forceset/{m.name}/") and not n.endswith("/activation")}
            init = replace(init, values={k: v for k, v in init.values.items() if k not in muscle_states})
        kw["initial_states"] = init
    else:                                       # OpenSim: the muscles' default_activation (and fiber length)
        notes.append("no states_file: activations start at the excitations' first values (OpenSim: each muscle's "
                     "default_activation, 0.05 for Thelen2003Muscle)"
                     + ("" if equilibrate else "; solve_for_equilibrium_for_auxiliary_states false: OpenSim starts "
                        "the fiber lengths at their defaults, myodyn at static equilibrium"))
    controls = setup.settings.get("controls_file")
    excitations = None
    if controls is not None:
        from .io.excitations import read_excitations
        excitations = read_excitations(controls, model)
        if ti != 0.0:                          # simulate starts at 0: the controls move with the start
            from .study.tasks import Delayed
            excitations = {m: Delayed(sig, -ti) for m, sig in excitations.signals.items()}
    result = myodyn.simulate(model, excitations, t_end=tf - ti, output_dt=min(output_dt, tf - ti),
                             integrator=integrator, **kw)
    time = result.time + ti
    labels = _opensim_state_order(model)
    X = np.column_stack([result[n] for n in labels])
    prec = _get(setup, "output_precision")
    out = setup.results_directory
    files = [write_storage(out / f"{setup.name}_states.sto", setup.name, labels, time, X, prec)]
    deg = X.copy()
    for j, n in enumerate(labels):
        if n.startswith("/jointset/") and (n.endswith("/value") or n.endswith("/speed")):
            deg[:, j] = np.degrees(X[:, j])
    files.append(write_storage(out / f"{setup.name}_states_degrees.mot", setup.name, labels, time, deg, prec,
                               in_degrees=True, simm=True))
    U = np.column_stack([result[f"/forceset/{m}"] for m in model.muscle_names])
    files.append(write_storage(out / f"{setup.name}_controls.sto", "controls", list(model.muscle_names), time, U,
                               prec))
    return ToolRun(setup, result, files, notes)


# -- InverseDynamicsTool ---------------------------------------------------------------------------
def _smoothing(setup):
    from .inverse import Butterworth, Interpolate
    cutoff = _get(setup, "lowpass_cutoff_frequency")
    return Butterworth(cutoff=cutoff) if cutoff >= 0 else Interpolate()


def _excluded(setup, model):
    """Which of the model's forces the ID setup's forces_to_exclude removes (OpenSim's keywords
    ALL, ACTUATORS, MUSCLES in any case, or names); myodyn's inverse dynamics needs every muscle
    removed, and the passive forces all kept or all removed. Returns True when they are removed."""
    words = setup.settings.get("forces_to_exclude", ())
    muscles = set(model.muscle_names) | set(model.omitted)
    passive = {f.name for f in model.passive_forces}
    out = set()
    for w in words:
        if w.upper() == "ALL":
            out |= muscles | passive
        elif w.upper() in ("MUSCLES", "ACTUATORS"):
            out |= muscles
        elif w in muscles | passive:
            out.add(w)
        else:
            raise InputError(f"{setup.file}: <forces_to_exclude> {w!r}: not a force of {setup.model_file.name} "
                             f"(forces: {', '.join(sorted(muscles | passive))}; or All, Actuators, Muscles)")
    if not muscles <= out:
        raise InputError(f"{setup.file}: <forces_to_exclude> {' '.join(words)!r}: myodyn's inverse dynamics needs the "
                         f"muscles excluded (Muscles), as in OpenSim's usual setup; still applied: "
                         f"{', '.join(sorted(muscles - out))}")
    some = out & passive
    if some and some != passive:
        raise InputError(f"{setup.file}: <forces_to_exclude>: excluding some passive forces ({', '.join(sorted(some))}) "
                         f"but not others ({', '.join(sorted(passive - some))}) is not supported")
    return bool(some)


def _inverse_dynamics(setup, model, notes, output_dt):
    import myodyn
    passive_out = _excluded(setup, model)
    if "coordinates_in_degrees" in setup.settings:
        notes.append("coordinates_in_degrees: not read by OpenSim 4.6 either; the coordinates file's header decides")
    result = myodyn.inverse(model, setup.settings["coordinates_file"], method=None, smoothing=_smoothing(setup))
    rows = _rows(result.time, _get(setup, "initial_time") if "initial_time" in setup.settings else -math.inf,
                 _get(setup, "final_time") if "final_time" in setup.settings else math.inf)
    labels, cols = [], []
    for c, cp in zip(model.skeleton.coordinates, model.skeleton.coordinate_paths()):
        labels.append(f"{c.name}_moment")
        m = result[f"{cp}|moment"]
        if passive_out:                       # the passive forces excluded too: they no longer help
            m = m + result[f"{cp}|passive_moment"]
        cols.append(m[rows])
    name = setup.settings.get("output_gen_force_file") or "inverse_dynamics.sto"
    path = setup.results_directory / name
    files = [write_storage(path, "Inverse Dynamics Generalized Forces", labels, result.time[rows],
                           np.column_stack(cols), 8)]
    return ToolRun(setup, result, files, notes)


# -- AnalyzeTool + StaticOptimization ----------------------------------------------------------------
SO_DESCRIPTION = "This file contains static optimization results.\n\n"
FORCE_DESCRIPTION = ("\nThis file contains the forces exerted on a model during a simulation.\n\n"
                     "A force is a generalized force, meaning that it can be either a force (N) or a torque (Nm).\n\n"
                     "Units are S.I. units (second, meters, Newtons, ...)\n"
                     "If the header above contains a line with 'inDegrees', this indicates whether rotational values "
                     "are in degrees (yes) or radians (no).\n\n")


def _static_optimization(setup, model, notes, output_dt):
    import myodyn
    ti, tf = _get(setup, "initial_time"), _get(setup, "final_time")
    a0, a1 = setup.settings.get("analysis_start_time", -math.inf), setup.settings.get("analysis_end_time", math.inf)
    if a0 > ti or a1 < tf:
        raise InputError(f"{setup.file}: StaticOptimization's start_time/end_time [{a0:g}, {a1:g}] s must cover the "
                         f"tool's [{ti:g}, {tf:g}] s (a narrower analysis window is not supported)")
    so = myodyn.StaticOptimization(exponent=setup.settings.get("activation_exponent", 2.0), passive_fiber_force=False,
                                   **({"max_iter": setup.settings["optimizer_max_iterations"]}
                                      if "optimizer_max_iterations" in setup.settings else {}))
    if model.passive_forces:
        notes.append(f"the force file has the muscles' columns only (OpenSim's also lists "
                     f"{', '.join(f.name for f in model.passive_forces)})")
    result = myodyn.inverse(model, setup.settings["coordinates_file"], method=so, smoothing=_smoothing(setup))
    rows = _rows(result.time, ti, tf)
    time = result.time[rows]
    muscles = list(model.muscle_names)
    A = np.column_stack([result[f"/forceset/{m}/activation"][rows] for m in muscles])
    F = np.column_stack([result[f"/forceset/{m}|tendon_force"][rows] for m in muscles])
    prec = _get(setup, "output_precision")
    base = f"{setup.name}_{setup.settings['analysis_name']}"
    out = setup.results_directory
    files = [write_storage(out / f"{base}_activation.sto", "Static Optimization", muscles, time, A, prec,
                         description=SO_DESCRIPTION),
             write_storage(out / f"{base}_force.sto", "ModelForces", muscles, time, F, prec,
                           description=FORCE_DESCRIPTION)]
    files.append(_write_control_set(out / f"{base}_controls.xml", muscles, time, A))
    failed = getattr(result, "failed_times", np.zeros(0))
    if np.size(failed):
        notes.append(f"no solution at {np.size(failed)} instant(s), from t = {float(np.min(failed)):g} s")
    return ToolRun(setup, result, files, notes)


def _write_control_set(path, names, time, values):
    """The activations as an OpenSim ControlSet (ControlLinear, linear between nodes), as
    StaticOptimization writes them for a later forward run."""
    lines = ['<?xml version="1.0" encoding="UTF-8" ?>', '<OpenSimDocument Version="40600">',
             '\t<ControlSet name="Control Set">', "\t\t<objects>"]
    for j, n in enumerate(names):
        lines += [f'\t\t\t<ControlLinear name="{n}">', "\t\t\t\t<is_model_control>true</is_model_control>",
                  "\t\t\t\t<extrapolate>true</extrapolate>", "\t\t\t\t<default_min>0.02</default_min>",
                  "\t\t\t\t<default_max>1</default_max>", "\t\t\t\t<filter_on>false</filter_on>",
                  "\t\t\t\t<use_steps>false</use_steps>", "\t\t\t\t<x_nodes>"]
        for t, v in zip(time, values[:, j]):
            lines += ["\t\t\t\t\t<ControlLinearNode>", f"\t\t\t\t\t\t<t>{float(t)!r}</t>", f"\t\t\t\t\t\t<value>{float(v)!r}</value>",
                      "\t\t\t\t\t</ControlLinearNode>"]
        lines += ["\t\t\t\t</x_nodes>", "\t\t\t\t<min_nodes />", "\t\t\t\t<max_nodes />", "\t\t\t\t<kp>100</kp>",
                  "\t\t\t\t<kv>20</kv>", "\t\t\t</ControlLinear>"]
    lines += ["\t\t</objects>", "\t\t<groups />", "\t</ControlSet>", "</OpenSimDocument>"]
    Path(path).write_text("\n".join(lines) + "\n")
    return Path(path)

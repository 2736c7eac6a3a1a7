"""OpenSim tool setup files (``myodyn run SETUP.xml``): ForwardTool, InverseDynamicsTool and
AnalyzeTool with a StaticOptimization analysis, read into a :class:`ToolSetup`.

The properties and their meaning are OpenSim 4.6's (``OpenSim/Tools/ForwardTool.cpp``,
``InverseDynamicsTool.cpp``, ``AnalyzeTool.cpp``, ``AbstractTool.cpp``,
``OpenSim/Analyses/StaticOptimization.cpp``). File names are resolved against the setup file's
folder, as OpenSim does (it changes to that folder while it runs). Every element of the tool is
either understood or refused: a setting myodyn does not reproduce (external loads, force-set
files, analyses other than StaticOptimization, ...) is an :class:`InputError` naming the file,
the element and its value; nothing is skipped silently. Settings that change nothing in
myodyn's computation are accepted and listed in ``ToolSetup.notes`` (e.g. a minimum step size).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import InputError

#: the tool elements myodyn runs, by their kind in :class:`ToolSetup`
TOOLS = {"ForwardTool": "forward", "InverseDynamicsTool": "inverse_dynamics", "AnalyzeTool": "analyze"}


@dataclass(frozen=True)
class ToolSetup:
    """A setup file, read and checked.

    ``kind``: "forward", "inverse_dynamics" or "static_optimization"; ``name``: the tool's name
    (the prefix of its output files); ``file``: the setup file; ``model_file``,
    ``results_directory``: resolved paths; ``settings``: the tool's values, SI units (keys as the
    XML elements: ``initial_time``, ``final_time``, ``controls_file``, ``states_file``,
    ``coordinates_file``, ``lowpass_cutoff_frequency``, ``integrator_error_tolerance``,
    ``output_precision``, ``activation_exponent``, ``forces_to_exclude``, ...); ``notes``: accepted
    settings that do not change myodyn's computation, said in the run's report.
    """

    kind: str
    name: str
    file: Path
    model_file: Path
    results_directory: Path
    settings: dict = field(default_factory=dict)
    notes: tuple = ()


class _Reader:
    def __init__(self, path, tool):
        self.path, self.tool, self.base = path, tool, path.parent

    def where(self, tag, parent=None):
        return f"{self.path}: <{self.tool}>{'' if parent is None else f'<{parent}>'}<{tag}>"

    def text(self, el):
        return (el.text or "").strip()

    def float(self, el, parent=None):
        try:
            v = float(self.text(el))
        except ValueError:
            raise InputError(f"{self.where(el.tag, parent)} {self.text(el)!r}: expected a number") from None
        if not math.isfinite(v):
            raise InputError(f"{self.where(el.tag, parent)} {self.text(el)!r}: must be finite")
        return v

    def int(self, el, parent=None):
        try:
            return int(self.text(el))
        except ValueError:
            raise InputError(f"{self.where(el.tag, parent)} {self.text(el)!r}: expected a whole number") from None

    def bool(self, el, parent=None):
        v = self.text(el).lower()
        if v not in ("true", "false"):
            raise InputError(f"{self.where(el.tag, parent)} {self.text(el)!r}: expected true or false")
        return v == "true"

    def file(self, el, parent=None, must_exist=True):
        """A path relative to the setup file's folder; None when empty (or OpenSim's "Unassigned")."""
        v = self.text(el)
        if not v or v == "Unassigned":
            return None
        p = Path(v)
        p = p if p.is_absolute() else self.base / p
        if must_exist and not p.exists():
            raise InputError(f"{self.where(el.tag, parent)} {v!r}: no such file ({p})")
        return p

    def refuse(self, el, why, parent=None):
        members = _objects(el) or _children(el)
        value = self.text(el) if not members else ", ".join(f"<{m.tag} name={m.get('name')!r}>" for m in members)
        raise InputError(f"{self.where(el.tag, parent)} {value!r}: {why}")

    def only(self, el, allowed, why, parent=None, convert=None):
        """Accept ``el`` only when its value (converted) is one of ``allowed``."""
        v = (convert or (lambda e, p: self.text(e)))(el, parent)
        if v not in allowed:
            self.refuse(el, why, parent)
        return v


def _children(el):
    return [c for c in el if isinstance(c.tag, str)]


def _objects(el):
    """The members of an OpenSim Set element (``<objects>``), or [] when empty."""
    objs = el.find("objects")
    return [] if objs is None else _children(objs)


# -- common AbstractTool properties ------------------------------------------------------------
def _common(r, el, s, notes):
    """Properties shared by ForwardTool and AnalyzeTool (OpenSim's AbstractTool). True if handled."""
    tag = el.tag
    if tag == "model_file":
        s["model_file"] = r.file(el)
    elif tag == "replace_force_set":
        r.only(el, (False,), "replacing the model's force set is not supported (myodyn uses the model's own forces)",
               convert=r.bool)
    elif tag == "force_set_files":
        if r.text(el):
            r.refuse(el, "force-set files (extra actuators such as reserves) are not supported; leave it empty")
    elif tag == "results_directory":
        s["results_directory"] = r.text(el) or "."
    elif tag == "output_precision":
        s["output_precision"] = r.int(el)
        if not 1 <= s["output_precision"] <= 30:
            r.refuse(el, "must be between 1 and 30 digits")
    elif tag in ("initial_time", "final_time"):
        s[tag] = r.float(el)
    elif tag == "solve_for_equilibrium_for_auxiliary_states":
        s[tag] = r.bool(el)
    elif tag == "maximum_number_of_integrator_steps":
        s[tag] = r.int(el)
    elif tag == "maximum_integrator_step_size":
        s[tag] = r.float(el)
    elif tag == "minimum_integrator_step_size":
        s[tag] = r.float(el)
    elif tag == "integrator_error_tolerance":
        s[tag] = r.float(el)
        if not 0 < s[tag] < 1:
            r.refuse(el, "must be in (0, 1)")
    elif tag == "fine_tolerance":
        notes.append(f"<fine_tolerance> {r.text(el)}: not used (OpenSim 4.6 does not use it either)")
    elif tag == "external_loads_file":
        if r.text(el):
            r.refuse(el, "external loads are not supported by myodyn run; leave it empty")
    elif tag in ("external_loads_model_kinematics_file",):
        if r.text(el):
            r.refuse(el, "external loads are not supported by myodyn run; leave it empty")
    elif tag == "lowpass_cutoff_frequency_for_load_kinematics":
        if r.float(el) >= 0:
            r.refuse(el, "external loads are not supported by myodyn run (set -1)")
    else:
        return False
    return True


def _controller_set(r, el, s):
    """ForwardTool's ControllerSet: nothing, or one enabled ControlSetController with a controls file."""
    ctrls = _objects(el)
    if not ctrls:
        return
    if len(ctrls) > 1 or ctrls[0].tag != "ControlSetController":
        raise InputError(f"{r.where('ControllerSet')}: only one ControlSetController is supported, got "
                         f"{', '.join(c.tag + ' ' + repr(c.get('name')) for c in ctrls)}")
    c = ctrls[0]
    for sub in _children(c):
        where = "ControllerSet><ControlSetController"
        if sub.tag == "controls_file":
            s["controls_file"] = r.file(sub, where)
        elif sub.tag == "actuator_list":
            if r.text(sub) not in ("", "ALL"):
                r.refuse(sub, "a controller of some actuators only is not supported; leave it empty or ALL "
                              "(every muscle, missing controls held at 0)", where)
        elif sub.tag in ("isDisabled", "enabled"):
            disabled = r.bool(sub, where) == (sub.tag == "isDisabled")
            if disabled:
                r.refuse(sub, "a disabled controller is not supported (the muscles would get no excitation)", where)
        else:
            r.refuse(sub, "not supported in a ControlSetController (supported: controls_file, actuator_list, "
                          "isDisabled/enabled)", where)


def _static_optimization(r, el, s, notes):
    analyses = _objects(el)
    if len(analyses) != 1 or analyses[0].tag != "StaticOptimization":
        names = ", ".join(a.tag for a in analyses) or "none"
        hint = ("; for inverse dynamics write an InverseDynamicsTool setup (coordinates_file, "
                "lowpass_cutoff_frequency_for_coordinates, time_range, forces_to_exclude Muscles)"
                if any(a.tag == "InverseDynamics" for a in analyses) else "")
        raise InputError(f"{r.where('AnalysisSet')}: myodyn runs an AnalyzeTool with exactly one StaticOptimization "
                         f"analysis; this one has {names}{hint}")
    so = analyses[0]
    where = "AnalysisSet><StaticOptimization"
    s["analysis_name"] = so.get("name") or "StaticOptimization"
    s.setdefault("activation_exponent", 2.0)
    for sub in _children(so):
        tag = sub.tag
        if tag == "on":
            r.only(sub, (True,), "the analysis is off: nothing to run", where, convert=r.bool)
        elif tag in ("start_time", "end_time"):
            s[f"analysis_{tag}"] = r.float(sub, where)
        elif tag == "step_interval":
            r.only(sub, (1,), "only every time of the motion (step_interval 1) is supported", where, convert=r.int)
        elif tag == "in_degrees":
            r.bool(sub, where)        # activations and forces carry no angles
        elif tag == "use_model_force_set":
            r.only(sub, (True,), "only the model's own force set (its muscles) is supported", where, convert=r.bool)
        elif tag == "activation_exponent":
            s["activation_exponent"] = r.float(sub, where)
            if s["activation_exponent"] < 1:
                r.refuse(sub, "must be >= 1", where)
        elif tag == "use_muscle_physiology":
            r.only(sub, (True,), "use_muscle_physiology false (force = activation x max isometric force) is not "
                                 "supported; myodyn's static optimization uses the force-length-velocity curves", where,
                   convert=r.bool)
        elif tag == "optimizer_convergence_criterion":
            v = r.float(sub, where)
            notes.append(f"optimizer_convergence_criterion {v:g}: myodyn's IPOPT solve converges to 1e-10")
        elif tag == "optimizer_max_iterations":
            s["optimizer_max_iterations"] = r.int(sub, where)
        elif tag == "optimizer_algorithm":
            notes.append(f"optimizer_algorithm {r.text(sub)}: myodyn uses IPOPT with exact derivatives")
        else:
            r.refuse(sub, "not supported in StaticOptimization (supported: on, start_time, end_time, step_interval, "
                          "in_degrees, use_model_force_set, activation_exponent, use_muscle_physiology, "
                          "optimizer_convergence_criterion, optimizer_max_iterations)", where)


def read_setup(path) -> ToolSetup:
    """Read an OpenSim tool setup file (any OpenSimDocument version OpenSim 4.6 reads for these tools)."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: setup file not found")
    from .safe_read import MAX_SETUP_BYTES, parse_xml
    root = parse_xml(path, "setup file", InputError, MAX_SETUP_BYTES)
    tools = [c for c in _children(root) if c.tag in TOOLS] if root.tag == "OpenSimDocument" else \
        ([root] if root.tag in TOOLS else [])
    if len(tools) != 1:
        found = ", ".join(c.tag for c in _children(root)) or root.tag
        raise InputError(f"{path}: expected one of {', '.join(TOOLS)} in the OpenSimDocument, found {found}; "
                         f"myodyn run supports those three tools")
    el = tools[0]
    r = _Reader(path, el.tag)
    kind = TOOLS[el.tag]
    s, notes = {}, []
    handler = {"forward": _forward, "inverse_dynamics": _inverse_dynamics, "analyze": _analyze}[kind]
    for sub in _children(el):
        handler(r, sub, s, notes)
    if kind == "analyze":
        if "analysis_name" not in s:
            raise InputError(f"{path}: <AnalyzeTool> has no AnalysisSet with a StaticOptimization; myodyn runs "
                             f"AnalyzeTool for static optimization only")
        kind = "static_optimization"
    if s.get("model_file") is None:
        raise InputError(f"{path}: <{el.tag}><model_file> is empty; name the .osim model (relative to the setup file)")
    if kind in ("inverse_dynamics", "static_optimization") and s.get("coordinates_file") is None:
        raise InputError(f"{path}: <{el.tag}><coordinates_file> is empty; name the motion (.mot/.sto)")
    t0, t1 = s.get("initial_time"), s.get("final_time")
    if t0 is not None and t1 is not None and not t1 > t0:
        raise InputError(f"{path}: <{el.tag}>: final_time ({t1:g} s) must be after initial_time ({t0:g} s)")
    results = Path(s.pop("results_directory", "."))
    results = results if results.is_absolute() else path.parent / results
    return ToolSetup(kind, el.get("name") or path.stem, path, s.pop("model_file"), results, s, tuple(notes))


def _forward(r, el, s, notes):
    if _common(r, el, s, notes):
        return
    tag = el.tag
    if tag == "AnalysisSet":
        if _objects(el):
            r.refuse(el, "analyses during a forward run are not supported (myodyn writes the states and controls); "
                         "leave the AnalysisSet empty")
    elif tag == "ControllerSet":
        _controller_set(r, el, s)
    elif tag == "states_file":
        s["states_file"] = r.file(el)
    elif tag == "use_specified_dt":
        r.only(el, (False,), "replaying the states file's time steps is not supported", convert=r.bool)
    elif tag == "output_model_file":
        if r.text(el):
            r.refuse(el, "writing the model is not supported; leave it empty")
    elif tag in ("print_results", "print_result_files"):
        r.only(el, (True,), "myodyn run always writes the results", convert=r.bool)
    elif tag == "controls_file":              # pre-4.0 setups name it on the tool itself
        s["controls_file"] = r.file(el)
    elif tag == "lowpass_cutoff_frequency_for_load_kinematics":
        if r.float(el) >= 0:
            r.refuse(el, "external loads are not supported (set -1)")
    else:
        r.refuse(el, "not a ForwardTool setting myodyn supports (model_file, results_directory, output_precision, "
                     "initial_time, final_time, solve_for_equilibrium_for_auxiliary_states, integrator settings, "
                     "ControllerSet with a ControlSetController, states_file)")


def _analyze(r, el, s, notes):
    if _common(r, el, s, notes):
        return
    tag = el.tag
    if tag == "AnalysisSet":
        _static_optimization(r, el, s, notes)
    elif tag == "ControllerSet":
        if _objects(el):
            r.refuse(el, "controllers are not used by static optimization; leave the ControllerSet empty")
    elif tag == "states_file":
        if r.text(el):
            r.refuse(el, "a states file is not supported for static optimization; give the motion as "
                         "coordinates_file (.mot/.sto)")
    elif tag == "speeds_file":
        if r.text(el):
            r.refuse(el, "a speeds file is not supported; the speeds come from differentiating the coordinates")
    elif tag == "coordinates_file":
        s["coordinates_file"] = r.file(el)
    elif tag == "lowpass_cutoff_frequency_for_coordinates":
        s["lowpass_cutoff_frequency"] = r.float(el)
    elif tag == "controls_file":
        if r.text(el):
            r.refuse(el, "controls are not used by static optimization; leave it empty")
    else:
        r.refuse(el, "not an AnalyzeTool setting myodyn supports (model_file, results_directory, output_precision, "
                     "initial_time, final_time, AnalysisSet with one StaticOptimization, coordinates_file, "
                     "lowpass_cutoff_frequency_for_coordinates)")


def _inverse_dynamics(r, el, s, notes):
    tag = el.tag
    if tag == "model_file":
        s["model_file"] = r.file(el)
    elif tag == "results_directory":
        s["results_directory"] = r.text(el) or "."
    elif tag == "external_loads_file":
        if r.text(el):
            r.refuse(el, "external loads are not supported by myodyn run; leave it empty")
    elif tag == "coordinates_file":
        s["coordinates_file"] = r.file(el)
    elif tag == "lowpass_cutoff_frequency_for_coordinates":
        s["lowpass_cutoff_frequency"] = r.float(el)
    elif tag == "time_range":
        parts = r.text(el).split()
        try:
            t0, t1 = (float(x) for x in parts)
        except ValueError:
            r.refuse(el, "expected two times, 'START END' (s)")
        s["initial_time"], s["final_time"] = t0, t1
    elif tag == "forces_to_exclude":
        s["forces_to_exclude"] = tuple(r.text(el).split())
    elif tag == "output_gen_force_file":
        # OpenSim writes it into the results directory whatever folder the name carries
        s["output_gen_force_file"] = Path(r.text(el)).name if r.text(el) else None
    elif tag == "joints_to_report_body_forces":
        if r.text(el):
            r.refuse(el, "equivalent body forces at joints are not supported; leave it empty")
    elif tag == "output_body_forces_file":
        pass                                   # written only with joints_to_report_body_forces (refused above)
    elif tag == "coordinates_in_degrees":
        s["coordinates_in_degrees"] = r.bool(el)
    else:
        r.refuse(el, "not an InverseDynamicsTool setting myodyn supports (model_file, results_directory, "
                     "coordinates_file, lowpass_cutoff_frequency_for_coordinates, time_range, forces_to_exclude, "
                     "output_gen_force_file)")

#!/usr/bin/env python3
"""OpenSim 4.6 references for ``myodyn run`` on arm26 (tests/test_tools.py).

    python tests/reference/make_arm26_tool_references.py [--out tests/reference/arm26_tools]

Needs ``pip install opensim==4.6``; OpenSim runs only inside ``main`` (its bundled CasADi cannot
share a process with the casadi wheel), so the tests import ``write_motion`` and ``setup_xml`` from
here and run the very setups OpenSim ran.

Written into ``--out``:
* ``arm26_motion.mot``: a motion as OpenSim users have them (degrees, 120 Hz, 1 s, 8 decimals):
  r_shoulder_elev = 25 + 15 sin(2.5 pi t) deg, r_elbow_flex = 70 + 35 sin(2.5 pi t + 1) deg (fast
  enough that every muscle, TRIlong included, has work to do), plus 0.2 deg of 25-47 Hz sines
  (for the 6 Hz low-pass);
* ``arm26_noTRIlong.osim``: the shipped arm26.osim (src/myodyn/models) with the TRIlong muscle removed (the
  same skeleton, quick to load: for the inverse-dynamics and file-layout tests; its static
  optimization has no solution where the shoulder needs extending, TRIlong being its only extensor);
* for MODEL in arm26 (all six muscles, the shipped model) and arm26_noTRIlong, the outputs of
  OpenSim's InverseDynamicsTool (``forces_to_exclude`` Muscles, 6 Hz) and AnalyzeTool with
  StaticOptimization (exponent 2, use_muscle_physiology, 6 Hz, 0..1 s) run on ``setup_xml``'s
  setups, exactly as written by OpenSim: ``MODEL/id.sto``, ``MODEL/so_StaticOptimization_activation.sto``
  and ``MODEL/so_StaticOptimization_force.sto``;
* ``arm2_controls.sto`` (:func:`arm2_controls`) and ``arm2dof_forward/arm2_states.sto``: OpenSim's
  ForwardTool on arm2dof_Thelen2003Muscle.osim from those controls (``setup_xml("forward")``),
  its rows thinned to the first at or after each 10 ms (OpenSim writes every integrator step).
"""
import argparse
import math
import shutil
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
MODELS = HERE.parents[1] / "src" / "myodyn" / "models"   # the shipped models
RATE = 120.0          # Hz
DURATION = 1.0        # s


def arm26_motion(t):
    """{coordinate: angle in degrees} at times t (s)."""
    w = 2 * np.pi * 1.5
    noise = 0.1 * (np.sin(2 * np.pi * 25 * t + 0.3) + np.sin(2 * np.pi * 47 * t + 1.1))
    return {"r_shoulder_elev": 5.0 + 15.0 * np.sin(w * t / 1.5) + noise, "r_elbow_flex": 60.0 + 40.0 * np.sin(w * t + 1.0) - noise}


def write_motion(path):
    """The motion as a .mot file (inDegrees=yes, 8 decimals, OpenSim's Storage layout)."""
    t = np.round(np.arange(0.0, DURATION + 1e-9, 1.0 / RATE), 8)
    cols = arm26_motion(t)
    with open(path, "w") as f:
        f.write(f"arm26_motion\nversion=1\nnRows={t.size}\nnColumns={len(cols) + 1}\ninDegrees=yes\nendheader\n")
        f.write("time\t" + "\t".join(cols) + "\n")
        for i, ti in enumerate(t):
            f.write("\t".join(f"{v:16.8f}" for v in [ti] + [c[i] for c in cols.values()]) + "\n")
    return Path(path)


def arm2_controls(t):
    """{muscle: excitation} for the forward case (arm2dof): bursts on a 0.05 floor, so that the
    excitation at t = 0 equals the muscles' default activation in OpenSim 4.6 (0.05), where
    OpenSim starts a forward run that has no states file."""
    def burst(t0, t1, amp):
        return amp * np.clip(np.sin(np.pi * (t - t0) / (t1 - t0)), 0.0, None) * ((t >= t0) & (t <= t1))
    return {"TRIlong": 0.05 + burst(0.5, 0.8, 0.4), "TRIlat": 0.05 + burst(0.55, 0.85, 0.3),
            "TRImed": 0.05 + burst(0.55, 0.85, 0.3), "BIClong": 0.05 + burst(0.1, 0.4, 0.5),
            "BICshort": 0.05 + burst(0.1, 0.45, 0.4), "BRA": 0.05 + burst(0.05, 0.35, 0.6)}


def write_controls(path):
    """The forward case's controls as an OpenSim .sto (one column per muscle, every 5 ms)."""
    t = np.round(np.arange(0.0, 1.0 + 1e-9, 0.005), 6)
    cols = arm2_controls(t)
    with open(path, "w") as f:
        f.write(f"controls\nversion=1\nnRows={t.size}\nnColumns={len(cols) + 1}\ninDegrees=no\nendheader\n")
        f.write("time\t" + "\t".join(cols) + "\n")
        for i, ti in enumerate(t):
            f.write("\t".join(f"{v:.10g}" for v in [ti] + [c[i] for c in cols.values()]) + "\n")
    return Path(path)


def setup_xml(kind, model, motion, results, name="arm26"):
    """The text of an OpenSim setup file: ``kind`` "id" (InverseDynamicsTool, output ``id.sto``),
    "so" (AnalyzeTool + StaticOptimization, tool name ``so``) or "forward" (ForwardTool ``name``,
    ``motion`` then its ControlSetController's controls file, equilibrium muscle states, accuracy
    1e-8), with ``model``, ``motion`` and ``results`` paths as given (absolute or relative to
    the setup file)."""
    if kind == "forward":
        return f"""<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
  <ForwardTool name="{name}">
    <model_file>{model}</model_file>
    <replace_force_set>false</replace_force_set>
    <force_set_files />
    <results_directory>{results}</results_directory>
    <output_precision>10</output_precision>
    <initial_time>0</initial_time>
    <final_time>1</final_time>
    <solve_for_equilibrium_for_auxiliary_states>true</solve_for_equilibrium_for_auxiliary_states>
    <maximum_number_of_integrator_steps>200000</maximum_number_of_integrator_steps>
    <maximum_integrator_step_size>1</maximum_integrator_step_size>
    <minimum_integrator_step_size>1e-08</minimum_integrator_step_size>
    <integrator_error_tolerance>1e-08</integrator_error_tolerance>
    <AnalysisSet name="Analyses">
      <objects />
      <groups />
    </AnalysisSet>
    <ControllerSet name="Controllers">
      <objects>
        <ControlSetController name="ControlSetController">
          <actuator_list />
          <enabled>true</enabled>
          <controls_file>{motion}</controls_file>
        </ControlSetController>
      </objects>
      <groups />
    </ControllerSet>
    <external_loads_file />
    <states_file />
    <use_specified_dt>false</use_specified_dt>
  </ForwardTool>
</OpenSimDocument>
"""
    if kind == "id":
        return f"""<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
  <InverseDynamicsTool name="{name}">
    <results_directory>{results}</results_directory>
    <model_file>{model}</model_file>
    <time_range> 0 1</time_range>
    <forces_to_exclude> Muscles</forces_to_exclude>
    <external_loads_file />
    <coordinates_file>{motion}</coordinates_file>
    <lowpass_cutoff_frequency_for_coordinates>6</lowpass_cutoff_frequency_for_coordinates>
    <output_gen_force_file>id.sto</output_gen_force_file>
    <joints_to_report_body_forces />
    <output_body_forces_file>Unassigned</output_body_forces_file>
  </InverseDynamicsTool>
</OpenSimDocument>
"""
    return f"""<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
  <AnalyzeTool name="so">
    <model_file>{model}</model_file>
    <replace_force_set>false</replace_force_set>
    <force_set_files />
    <results_directory>{results}</results_directory>
    <output_precision>12</output_precision>
    <initial_time>0</initial_time>
    <final_time>1</final_time>
    <solve_for_equilibrium_for_auxiliary_states>false</solve_for_equilibrium_for_auxiliary_states>
    <maximum_number_of_integrator_steps>20000</maximum_number_of_integrator_steps>
    <maximum_integrator_step_size>1</maximum_integrator_step_size>
    <minimum_integrator_step_size>1e-08</minimum_integrator_step_size>
    <integrator_error_tolerance>1.0000000000000001e-05</integrator_error_tolerance>
    <AnalysisSet name="Analyses">
      <objects>
        <StaticOptimization name="StaticOptimization">
          <on>true</on>
          <start_time>0</start_time>
          <end_time>1</end_time>
          <step_interval>1</step_interval>
          <in_degrees>true</in_degrees>
          <use_model_force_set>true</use_model_force_set>
          <activation_exponent>2</activation_exponent>
          <use_muscle_physiology>true</use_muscle_physiology>
          <optimizer_convergence_criterion>1e-08</optimizer_convergence_criterion>
          <optimizer_max_iterations>100</optimizer_max_iterations>
        </StaticOptimization>
      </objects>
      <groups />
    </AnalysisSet>
    <ControllerSet name="Controllers">
      <objects />
      <groups />
    </ControllerSet>
    <external_loads_file />
    <states_file />
    <coordinates_file>{motion}</coordinates_file>
    <speeds_file />
    <lowpass_cutoff_frequency_for_coordinates>6</lowpass_cutoff_frequency_for_coordinates>
  </AnalyzeTool>
</OpenSimDocument>
"""


def write_without_trilong(src, dst):
    """``src`` .osim with the Thelen2003Muscle TRIlong removed (text surgery on our shared file)."""
    text = Path(src).read_text()
    start = text.index('<Thelen2003Muscle name="TRIlong">')
    end = text.index("</Thelen2003Muscle>", start) + len("</Thelen2003Muscle>")
    line_start = text.rfind("\n", 0, start) + 1
    Path(dst).write_text(text[:line_start] + text[end:].lstrip(" \t").lstrip("\n"))
    return Path(dst)


def _thin(src, dst, every):
    """Copy OpenSim's Storage ``src`` keeping its header and the first row at or after each
    multiple of ``every`` s (OpenSim writes one row per integrator step: thousands)."""
    lines = Path(src).read_text().splitlines()
    k = next(i for i, ln in enumerate(lines) if ln.strip() == "endheader") + 1
    rows = lines[k + 1:]
    times = np.array([float(r.split()[0]) for r in rows])
    keep = sorted({int(np.searchsorted(times, t - 1e-12)) for t in np.arange(0.0, times[-1] + 1e-9, every)} |
                  {len(rows) - 1})
    head = [f"nRows={len(keep)}" if ln.startswith("nRows=") else ln for ln in lines[:k + 1]]
    Path(dst).write_text("\n".join(head + [rows[i] for i in keep]) + "\n")


def main(argv=None):
    import opensim as osim

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=str(HERE / "arm26_tools"))
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    osim.Logger.removeFileSink()
    osim.Logger.setLevelString("error")
    mot = write_motion(out / "arm26_motion.mot")
    models = {"arm26": MODELS / "arm26.osim",
              "arm26_noTRIlong": write_without_trilong(MODELS / "arm26.osim", out / "arm26_noTRIlong.osim")}
    for label, model in models.items():
        dest = out / label
        dest.mkdir(exist_ok=True)
        with tempfile.TemporaryDirectory() as work:
            work = Path(work)
            for kind, tool in (("id", osim.InverseDynamicsTool), ("so", osim.AnalyzeTool)):
                setup = work / f"{kind}.xml"
                setup.write_text(setup_xml(kind, model, mot, work / "Results"))
                tool(str(setup)).run()
            for f in ("id.sto", "so_StaticOptimization_activation.sto", "so_StaticOptimization_force.sto"):
                shutil.copy(work / "Results" / f, dest / f)
        print(f"{label}: done")
    # ForwardTool on arm2dof (Thelen2003, no ellipsoid: myodyn's compiled integrator) from controls
    controls = write_controls(out / "arm2_controls.sto")
    dest = out / "arm2dof_forward"
    dest.mkdir(exist_ok=True)
    with tempfile.TemporaryDirectory() as work:
        work = Path(work)
        setup = work / "forward.xml"
        setup.write_text(setup_xml("forward", MODELS / "arm2dof_Thelen2003Muscle.osim", controls,
                                   work / "Results", name="arm2"))
        osim.ForwardTool(str(setup)).run()
        _thin(work / "Results" / "arm2_states.sto", dest / "arm2_states.sto", 0.01)
    print("arm2dof forward: done")


if __name__ == "__main__":
    main()

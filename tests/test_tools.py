"""``myodyn run SETUP.xml``: OpenSim's ForwardTool, InverseDynamicsTool and AnalyzeTool +
StaticOptimization setups, against OpenSim 4.6 on the same setups (stored by
tests/reference/make_arm26_tool_references.py), their files read back as OpenSim's Storage
reads them, and every unsupported setting refused by name (issue 12, items 4 and 5)."""
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

import myodyn
from myodyn.cli import main as cli_main
from myodyn.io.setup import read_setup
from myodyn.io.sto import read_sto
from myodyn.tools import run_setup

from conftest import opensim_available

HERE = Path(__file__).resolve().parent
REF = HERE / "reference" / "arm26_tools"
SHARED = myodyn.models.DIR   # the shipped models
sys.path.insert(0, str(HERE / "reference"))
from make_arm26_tool_references import setup_xml  # noqa: E402


def _table(path):
    _, names, data = read_sto(path)
    return {n: data[:, i] for i, n in enumerate(names)}


def _setup(tmp_path, kind, model, motion=REF / "arm26_motion.mot", name="arm26"):
    p = tmp_path / f"{kind}.xml"
    p.write_text(setup_xml(kind, model, motion, "Results", name=name))
    return p


def _compare(ours, ref, columns):
    """max |ours - ref| per column at OpenSim's times (ours by cubic interpolation in time)."""
    out = {}
    for c in columns:
        out[c] = float(np.max(np.abs(CubicSpline(ours["time"], ours[c])(ref["time"]) - ref[c])))
    return out


def _trilong_loads():
    try:
        myodyn.load(SHARED / "arm26.osim")
        return True
    except myodyn.ModelError:
        return False


# -- inverse dynamics ----------------------------------------------------------------------------------
def test_inverse_dynamics_setup_matches_opensim(tmp_path):
    # ID needs no muscle (all excluded): arm26 without TRIlong (fast to load), the same skeleton
    run = run_setup(_setup(tmp_path, "id", REF / "arm26_noTRIlong.osim"))
    assert run.success and run.files == [tmp_path / "Results" / "id.sto"]
    ours, ref = _table(tmp_path / "Results" / "id.sto"), _table(REF / "arm26_noTRIlong" / "id.sto")
    assert list(ours) == list(ref) == ["time", "r_shoulder_elev_moment", "r_elbow_flex_moment"]
    assert ours["time"].size == ref["time"].size == 121
    # OpenSim's rows sit 2e-7 s early (its padding for the filter shifts the time column)
    assert np.max(np.abs(ours["time"] - ref["time"])) < 1e-6
    err = _compare(ours, ref, ["r_shoulder_elev_moment", "r_elbow_flex_moment"])
    assert max(err.values()) < 1e-2, err       # issue: 1e-2 N m; measured 2.5e-3 (the last row, filter ends)
    assert np.max(np.abs(ref["r_shoulder_elev_moment"])) > 5.0     # a motion that loads the joints


# -- static optimization ---------------------------------------------------------------------------------
def _so_check(tmp_path, label, model, act_tol, force_tol, skip=False):
    run = run_setup(_setup(tmp_path, "so", model), skip_unsupported=skip)
    assert run.success, run.summary()
    res = tmp_path / "Results"
    assert sorted(p.name for p in res.iterdir()) == ["so_StaticOptimization_activation.sto",
                                                    "so_StaticOptimization_controls.xml",
                                                    "so_StaticOptimization_force.sto"]
    for kind, tol in (("activation", act_tol), ("force", force_tol)):
        ours = _table(res / f"so_StaticOptimization_{kind}.sto")
        ref = _table(REF / label / f"so_StaticOptimization_{kind}.sto")
        assert list(ours) == list(ref)
        err = _compare(ours, ref, list(ref)[1:])
        assert max(err.values()) < tol, (kind, err)
    return run


@pytest.mark.skipif(not _trilong_loads(), reason="TRIlong's multi-wrap path is not reproduced in this build")
def test_static_optimization_setup_matches_opensim(tmp_path):
    # all six muscles (every one active at some time, TRIlong to 0.12, BIClong to 0.94):
    # activations within 5.3e-4 of OpenSim's (issue: 0.025), forces within 0.4 N (of up to 486 N)
    _so_check(tmp_path, "arm26", SHARED / "arm26.osim", act_tol=2e-3, force_tol=1.5)


def test_static_optimization_writes_opensim_layout(tmp_path):
    # (without TRIlong, the only shoulder extensor, some instants of this motion have no solution:
    # the files are written all the same, and the run's notes say where)
    run = run_setup(_setup(tmp_path, "so", REF / "arm26_noTRIlong.osim"))
    act = (tmp_path / "Results" / "so_StaticOptimization_activation.sto").read_text().splitlines()
    ref = (REF / "arm26_noTRIlong" / "so_StaticOptimization_activation.sto").read_text().splitlines()
    k = ref.index("endheader")
    assert act[:k + 2] == ref[:k + 2]            # the header and labels, line for line
    assert len(act[k + 2].split("\t")[1]) == len(ref[k + 2].split("\t")[1]) == 20   # output_precision 12
    frc = (tmp_path / "Results" / "so_StaticOptimization_force.sto").read_text().splitlines()
    fref = (REF / "arm26_noTRIlong" / "so_StaticOptimization_force.sto").read_text().splitlines()
    assert frc[:fref.index("endheader") + 2] == fref[:fref.index("endheader") + 2]
    # the ControlSet: one ControlLinear per muscle, its nodes the activations at the rows' times
    import xml.etree.ElementTree as ET
    root = ET.parse(tmp_path / "Results" / "so_StaticOptimization_controls.xml").getroot()
    controls = root.find("ControlSet/objects").findall("ControlLinear")
    A = _table(tmp_path / "Results" / "so_StaticOptimization_activation.sto")
    assert [c.get("name") for c in controls] == list(A)[1:]
    nodes = controls[2].find("x_nodes").findall("ControlLinearNode")
    assert np.allclose([float(n.find("t").text) for n in nodes], A["time"], atol=1e-12)
    assert np.allclose([float(n.find("value").text) for n in nodes], A["BIClong"], atol=1e-11)
    assert run.setup.kind == "static_optimization"


# -- forward ---------------------------------------------------------------------------------------------
def test_forward_setup_matches_opensim(tmp_path):
    ctrl = REF / "arm2_controls.sto"
    run = run_setup(_setup(tmp_path, "forward", SHARED / "arm2dof_Thelen2003Muscle.osim", ctrl, name="arm2"))
    assert run.success
    res = tmp_path / "Results"
    assert sorted(p.name for p in res.iterdir()) == ["arm2_controls.sto", "arm2_states.sto", "arm2_states_degrees.mot"]
    ours, ref = _table(res / "arm2_states.sto"), _table(REF / "arm2dof_forward" / "arm2_states.sto")
    assert list(ours) == list(ref)                # OpenSim's state order: value, speed per coordinate; muscles
    err = _compare(ours, ref, list(ref)[1:])
    angles = max(err[c] for c in ref if c.endswith("/value"))
    assert angles < 1e-4, err                     # rad; measured 2.8e-5 (0.0016 deg; issue: 0.5 deg)
    first_last = max(abs(ours[c][i] - ref[c][j]) for c in list(ref)[1:] for i, j in ((0, 0), (-1, -1)))
    assert first_last < 5e-3                      # OpenSim's testForward tolerance on every state
    deg = _table(res / "arm2_states_degrees.mot")
    c = "/jointset/elbow/elbow_flexion/value"
    assert np.allclose(deg[c], np.degrees(ours[c]), atol=1e-6)
    assert np.allclose(deg["/forceset/BRA/activation"], ours["/forceset/BRA/activation"])
    u = _table(res / "arm2_controls.sto")
    assert list(u)[1:] == ["TRIlong", "TRIlat", "TRImed", "BIClong", "BICshort", "BRA"]
    c_ref = _table(ctrl)
    assert np.allclose(u["BRA"], np.interp(u["time"], c_ref["time"], c_ref["BRA"]), atol=1e-9)


def test_forward_setup_from_a_states_file_mid_run(tmp_path):
    """Restart OpenSim's arm2dof run from its own states file at 0.5 s (the row at or before it, so
    the start moves to that row, as ForwardTool): the states as given (no equilibrium), the controls
    from that time on; the rest of OpenSim's run is reproduced."""
    ref = _table(REF / "arm2dof_forward" / "arm2_states.sto")
    text = setup_xml("forward", SHARED / "arm2dof_Thelen2003Muscle.osim", REF / "arm2_controls.sto", "Results",
                     name="arm2")
    text = (text.replace("<initial_time>0</initial_time>", "<initial_time>0.5</initial_time>")
            .replace("<states_file />", f"<states_file>{REF / 'arm2dof_forward' / 'arm2_states.sto'}</states_file>")
            .replace("<solve_for_equilibrium_for_auxiliary_states>true", "<solve_for_equilibrium_for_auxiliary_states>false"))
    p = tmp_path / "restart.xml"
    p.write_text(text)
    run = run_setup(p)
    t0 = ref["time"][np.searchsorted(ref["time"], 0.5, side="right") - 1]
    assert t0 < 0.5 and any(f"moved to {t0:g} s" in n for n in run.notes)
    ours = _table(tmp_path / "Results" / "arm2_states.sto")
    assert ours["time"][0] == pytest.approx(t0, abs=1e-12) and ours["time"][-1] == pytest.approx(1.0)
    for c in list(ref)[1:]:
        assert ours[c][0] == pytest.approx(np.interp(t0, ref["time"], ref[c]), abs=1e-9)   # the file's row, as given
    later = {"time": ref["time"][ref["time"] >= t0], **{c: ref[c][ref["time"] >= t0] for c in list(ref)[1:]}}
    err = _compare(ours, later, [c for c in ref if c.endswith("/value")])
    assert max(err.values()) < 5e-7, err          # rad; measured 9.4e-8 (the full run: 2.8e-5, its start)
    u, c_ref = _table(tmp_path / "Results" / "arm2_controls.sto"), _table(REF / "arm2_controls.sto")
    assert np.allclose(u["BRA"], np.interp(u["time"], c_ref["time"], c_ref["BRA"]), atol=1e-9)


@pytest.mark.skipif(not opensim_available(), reason="needs OpenSim 4.6 (pip install opensim)")
def test_opensim_reads_our_files(tmp_path):
    run_setup(_setup(tmp_path, "forward", SHARED / "arm2dof_Thelen2003Muscle.osim", REF / "arm2_controls.sto",
                     name="arm2"), output_dt=0.01)
    run_setup(_setup(tmp_path, "id", REF / "arm26_noTRIlong.osim"))
    res = tmp_path / "Results"
    code = ("import sys, opensim as osim\n"
            "osim.Logger.setLevelString('error')\n"
            "for f in sys.argv[1:]:\n"
            "    s = osim.Storage(f)\n"
            "    print(s.getSize(), s.getColumnLabels().getSize(), s.isInDegrees(), s.getLastTime())\n")
    files = [res / "arm2_states.sto", res / "arm2_states_degrees.mot", res / "arm2_controls.sto", res / "id.sto"]
    out = subprocess.run([sys.executable, "-c", code, *map(str, files)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    rows = [ln.split() for ln in out.stdout.strip().splitlines() if not ln.startswith("[")]
    assert rows[0] == ["101", "17", "False", "1.0"] and rows[1] == ["101", "17", "True", "1.0"]
    assert rows[2] == ["101", "7", "False", "1.0"] and rows[3] == ["121", "3", "False", "1.0"]


def test_cli_run(tmp_path, capsys):
    setup = _setup(tmp_path, "id", REF / "arm26_noTRIlong.osim")
    assert cli_main(["run", str(setup)]) == 0
    out = capsys.readouterr().out
    assert "inverse dynamics 'arm26'" in out and f"wrote {tmp_path / 'Results' / 'id.sto'}" in out


# -- the setup file --------------------------------------------------------------------------------------
def test_setup_paths_are_relative_to_the_setup_file(tmp_path):
    sub = tmp_path / "study"
    sub.mkdir()
    (sub / "m.mot").write_text((REF / "arm26_motion.mot").read_text())
    (sub / "setup.xml").write_text(setup_xml("id", "../model.osim", "m.mot", "out"))
    (tmp_path / "model.osim").write_text((REF / "arm26_noTRIlong.osim").read_text())
    s = read_setup(sub / "setup.xml")
    assert s.kind == "inverse_dynamics" and s.model_file == sub / "../model.osim"
    assert s.settings["coordinates_file"] == sub / "m.mot" and s.results_directory == sub / "out"
    assert s.settings["forces_to_exclude"] == ("Muscles",) and s.settings["lowpass_cutoff_frequency"] == 6.0
    so = read_setup(_setup(tmp_path, "so", REF / "arm26_noTRIlong.osim"))
    assert so.kind == "static_optimization" and so.settings["activation_exponent"] == 2.0
    assert so.settings["output_precision"] == 12 and (so.settings["initial_time"], so.settings["final_time"]) == (0, 1)


BAD = [
    ("so", "<use_muscle_physiology>true", "<use_muscle_physiology>false",
     r"<use_muscle_physiology> 'false': use_muscle_physiology false .* is not supported"),
    ("so", "<use_model_force_set>true", "<use_model_force_set>false", r"<use_model_force_set> 'false': only the model's"),
    ("so", "<states_file />", "<states_file>x.sto</states_file>", r"<AnalyzeTool><states_file> 'x.sto': a states file"),
    ("so", "<force_set_files />", "<force_set_files>reserves.xml</force_set_files>",
     r"<force_set_files> 'reserves.xml': force-set files"),
    ("so", "<external_loads_file />", "<external_loads_file>grf.xml</external_loads_file>",
     r"<external_loads_file> 'grf.xml': external loads are not supported"),
    ("so", '<StaticOptimization name="StaticOptimization">', '<MuscleAnalysis name="m"><on>true</on></MuscleAnalysis>'
     '<StaticOptimization name="StaticOptimization">', "exactly one StaticOptimization analysis; this one has "
     "MuscleAnalysis, StaticOptimization"),
    ("so", "<step_interval>1", "<step_interval>2", r"<step_interval> '2': only every time"),
    ("so", "<activation_exponent>2", "<activation_exponent>0.5", r"<activation_exponent> '0.5': must be >= 1"),
    ("so", "<output_precision>12", "<output_precision>twelve", r"<output_precision> 'twelve': expected a whole number"),
    ("so", "<speeds_file />", "<speeds_file /><frobnicate>1</frobnicate>",
     r"<AnalyzeTool><frobnicate> '1': not an AnalyzeTool setting"),
    ("id", "<joints_to_report_body_forces />", "<joints_to_report_body_forces>r_elbow</joints_to_report_body_forces>",
     r"<joints_to_report_body_forces> 'r_elbow': equivalent body forces"),
    ("id", "<time_range> 0 1", "<time_range> 0", r"<time_range> '0': expected two times"),
    ("forward", "<use_specified_dt>false", "<use_specified_dt>true", r"<use_specified_dt> 'true': replaying"),
    ("forward", "<enabled>true", "<enabled>false", r"<enabled> 'false': a disabled controller"),
    ("forward", "<actuator_list />", "<actuator_list>BRA</actuator_list>", r"<actuator_list> 'BRA': a controller of some"),
    ("forward", "<AnalysisSet name=\"Analyses\">\n      <objects />",
     "<AnalysisSet name=\"Analyses\">\n      <objects><Kinematics name=\"k\"/></objects>",
     r"<AnalysisSet> \"<Kinematics name='k'>\": analyses during a forward run"),
]


@pytest.mark.parametrize("kind, old, new, match", BAD, ids=[b[3][:40] for b in BAD])
def test_unsupported_settings_are_named(tmp_path, kind, old, new, match):
    text = setup_xml(kind, REF / "arm26_noTRIlong.osim",
                     REF / ("arm2_controls.sto" if kind == "forward" else "arm26_motion.mot"), "Results")
    assert old in text
    p = tmp_path / "bad.xml"
    p.write_text(text.replace(old, new, 1))
    with pytest.raises(myodyn.InputError, match=match) as e:
        read_setup(p)
    assert str(p) in str(e.value)


def test_bad_files_and_forces_are_named(tmp_path):
    p = tmp_path / "s.xml"
    p.write_text(setup_xml("id", REF / "arm26_noTRIlong.osim", "missing.mot", "Results"))
    with pytest.raises(myodyn.InputError, match=r"<coordinates_file> '.*missing.mot': no such file"):
        read_setup(p)
    p.write_text(setup_xml("id", REF / "arm26_noTRIlong.osim", REF / "arm26_motion.mot", "Results")
                 .replace("<forces_to_exclude> Muscles", "<forces_to_exclude> BRA"))
    with pytest.raises(myodyn.InputError, match=r"needs the muscles excluded .*still applied: BIClong, BICshort, TRIlat"):
        run_setup(p)
    p.write_text('<?xml version="1.0"?><OpenSimDocument Version="40000"><CMCTool name="x"/></OpenSimDocument>')
    with pytest.raises(myodyn.InputError, match="expected one of ForwardTool, InverseDynamicsTool, AnalyzeTool.*CMCTool"):
        read_setup(p)


def test_mot_without_version_is_in_degrees_as_opensim_reads_it(tmp_path):
    """Storage: a .mot with no version line (SIMM's format, as OpenSim's arm26_InverseKinematics.mot)
    is in degrees; with version=1 and no inDegrees line, radians."""
    from myodyn.inverse import read_motion
    model = myodyn.load(REF / "arm26_noTRIlong.osim")
    t = np.arange(0, 0.2001, 1 / 120)
    rows = "".join(f"{ti:.8f}\t10.0\t{40 + 100 * ti:.8f}\n" for ti in t)
    simm = tmp_path / "simm.mot"
    simm.write_text(f"ik\nnRows={t.size}\nnColumns=3\nendheader\ntime\tr_shoulder_elev\tr_elbow_flex\n" + rows)
    m = read_motion(simm, model, smoothing=None)
    assert np.allclose(m.q[:, 1], np.radians(40 + 100 * t)) and "degrees" in m.notes[0]
    v1 = tmp_path / "v1.mot"
    v1.write_text(f"ik\nversion=1\nnRows={t.size}\nnColumns=3\nendheader\ntime\tr_shoulder_elev\tr_elbow_flex\n" + rows)
    with pytest.raises(myodyn.InputError, match="look like degrees"):
        read_motion(v1, model, smoothing=None)

"""OpenSim inputs users already have: ControlSet .xml excitations and states .sto initial states.

References (tests/reference/controls/, made by tests/reference/make_controls_states_references.py
with OpenSim 4.6): ControlSets OpenSim wrote, its getControlValue on them, ForwardTool runs of
elbow1dof (ControlSetController playing the ControlSet; from initial-states files, accuracy 1e-8),
states files OpenSim wrote (4.x labels from a StatesTrajectory, pre-4.0 labels from a Storage).
ForwardTool stores its integrator's own steps; myodyn's output (every 0.1 ms) is interpolated
linearly onto them (interpolation error below 1e-6 rad, 1e-5 in activation just after a step).
"""
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import myodyn
from myodyn.errors import InputError
from myodyn.io import read_excitations
from myodyn.io.controls import ControlLinear, read_controls
from myodyn.io.states import read_initial_states

REF = Path(__file__).parent / "reference" / "controls"
MODELS = myodyn.models.DIR
Q = "/jointset/elbow/elbow_flexion/value"
_models = {}


def _model(cls="Thelen2003Muscle"):
    p = MODELS / f"elbow1dof_{cls}.osim"
    if cls not in _models:
        _models[cls] = myodyn.load(p)
    return _models[cls]


def _max_diff(r, ref, column):
    return float(np.max(np.abs(np.interp(ref["time"], r.time, r[column]) - ref[column])))


# -- ControlSet --------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["linear", "steps"])
def test_control_values_are_opensims_getControlValue(name):
    """Every control, 161 times from -0.2 to 1.2 s: the nodes, 1 ns either side of each, before the
    first and after the last (extrapolated or held), steps on (t_k, t_k+1]: equal to the last bit
    (measured max difference 0; 1e-15 allows for a different rounding of the interpolation)."""
    ref = pd.read_csv(REF / "getControlValue.csv")
    signals = read_controls(REF / f"{name}.xml").signals
    assert set(signals) == {"flexor", "extensor"}
    for col in [c for c in ref.columns if c.startswith(f"{name}|")]:
        muscle = col.split("|")[1].removesuffix(".excitation")
        np.testing.assert_allclose(signals[muscle](ref["time"].to_numpy()), ref[col], rtol=0, atol=1e-15, err_msg=col)


@pytest.mark.parametrize("name", ["linear", "steps"])
def test_segments_reproduce_the_control_between_nodes(name):
    """What the integrators see (segment coefficients) is getControlValue at every time except a
    step's own node time, where the segments take the next value (right-continuous)."""
    ref = pd.read_csv(REF / "getControlValue.csv")
    signals = read_controls(REF / f"{name}.xml").signals
    for muscle, sig in signals.items():
        t = ref["time"].to_numpy()
        seg = myodyn.inputs.Signal.__call__(sig, t)
        exact = sig(t)
        at_node = np.isin(t, sig.times) if sig.use_steps else np.zeros(t.size, bool)
        np.testing.assert_allclose(seg[~at_node], exact[~at_node], rtol=0, atol=1e-15)
        if sig.use_steps:
            k = np.searchsorted(sig.times, t[at_node])
            np.testing.assert_array_equal(seg[at_node], np.array(sig.values)[np.minimum(k + 1, len(sig.values) - 1)])


@pytest.mark.parametrize("name", ["linear", "steps"])
def test_forward_from_a_controlset_matches_opensims_forward_tool(name):
    """elbow1dof Thelen from 30 deg at rest, activations 0.05, fibers in equilibrium, 1 s under the
    ControlSet: measured max differences 5.4e-5 deg (angle), 7.3e-6 (activation, after a step),
    1.6e-7 m (fiber length); the agreement tests allow 0.05 deg and 1e-4, these a few times the
    measured figures."""
    model = _model()
    ref = pd.read_csv(REF / f"forward_{name}.csv")
    init = {"elbow_flexion": math.radians(30), "flexor/activation": 0.05, "extensor/activation": 0.05}
    r = myodyn.simulate(model, REF / f"{name}.xml", t_end=1.0, initial=init, output_dt=0.0001, rtol=1e-10, atol=1e-10)
    assert r.source == str(REF / f"{name}.xml")
    assert np.degrees(_max_diff(r, ref, Q)) < 2e-4
    assert np.degrees(np.ptp(ref[Q])) > 20
    for m in ("flexor", "extensor"):
        assert _max_diff(r, ref, f"/forceset/{m}/activation") < 3e-5
        assert _max_diff(r, ref, f"/forceset/{m}/fiber_length") < 5e-7


def test_controlset_runs_from_the_command_line(tmp_path):
    out = tmp_path / "run.csv"
    _model()
    subprocess.run([sys.executable, "-m", "myodyn.cli", "simulate", str(MODELS / "elbow1dof_Thelen2003Muscle.osim"),
                    "--excitations", str(REF / "steps.xml"), "--t-end", "0.5", "--dt", "0.01",
                    "--initial-states", str(REF / "states_old_labels_Thelen2003Muscle.sto"), "--out", str(out)],
                   check=True, capture_output=True, env={**os.environ, "PYTHONPATH": str(Path(myodyn.__file__).parents[1])})
    table = pd.read_csv(out)
    # excitations in the written result are the steps: 0.4 on (0, 0.1], 0.6 on (0.1, 0.25]
    assert table.loc[table.time == 0.05, "/forceset/flexor"].item() == pytest.approx(0.4)
    assert table.loc[table.time == 0.2, "/forceset/flexor"].item() == pytest.approx(0.6)
    assert table[Q].iloc[0] == pytest.approx(0.96665937)


def test_controlset_names_and_errors(tmp_path):
    model = _model()
    text = (REF / "linear.xml").read_text()
    bad = tmp_path / "bad.xml"
    bad.write_text(text.replace('name="extensor"', 'name="deltoid"'))
    with pytest.raises(InputError, match=r"bad.xml: control 'deltoid' is not a muscle of model"):
        read_excitations(bad, model)
    bad.write_text(text.replace("<t>0.25</t>", "<t>0.05</t>"))
    with pytest.raises(InputError, match=r"ControlLinear 'flexor.excitation': node time must increase strictly; node 3"):
        read_excitations(bad, model)
    bad.write_text(text.replace("ControlLinear", "ControlLinearish"))
    with pytest.raises(InputError, match="control type not supported"):
        read_excitations(bad, model)
    with pytest.raises(InputError, match="excitation of flexor must stay in"):      # extrapolated past 1
        myodyn.simulate(model, ControlLinearFile(ControlLinear((0.0, 1.0), (0.5, 0.9))), t_end=2.0)


class ControlLinearFile:
    """A stand-in for an ExcitationFile holding one flexor control."""

    def __init__(self, sig):
        self.signals, self.source = {"flexor": sig}, "test"


# -- initial states ----------------------------------------------------------------------------------
@pytest.mark.parametrize("cls,file", [("Thelen2003Muscle", "states_Thelen2003Muscle.sto"),
                                      ("DeGrooteFregly2016Muscle", "states_DeGrooteFregly2016Muscle.sto"),
                                      ("Thelen2003Muscle", "states_old_labels_Thelen2003Muscle.sto")])
def test_initial_states_file_matches_initial_dict_and_opensim(cls, file):
    """The row at t = 0 (rows from -0.2 to 0.05 s) gives every state as written; the simulation is
    the same as with ``initial=`` those values, and matches ForwardTool started from the same file
    (solve_for_equilibrium_for_auxiliary_states false). Measured: 5.2e-5 deg, activation 5.5e-7,
    fiber length 9e-9 m, normalized tendon force 1.4e-6."""
    model = _model(cls)
    states = read_initial_states(REF / file, model)
    assert states.time == 0.0 and set(states.values) == set(model.states.names) and not states.ignored
    raw = pd.read_csv(REF / file, sep="\t", skiprows=lambda i: i < _header_lines(REF / file))
    row = raw[raw.time == 0.0].iloc[0]
    assert states.values[Q] == row[states.columns[Q]]
    x_file = myodyn.simulate(model, REF / "linear.xml", t_end=1.0, output_dt=0.0001, initial_states=REF / file,
                             rtol=1e-10, atol=1e-10)
    x_dict = myodyn.simulate(model, REF / "linear.xml", t_end=1.0, output_dt=0.0001, initial=states.values,
                             rtol=1e-10, atol=1e-10)
    np.testing.assert_array_equal(x_file.values[:, :len(model.states.names)], x_dict.values[:, :len(model.states.names)])
    assert f"initial states from {REF / file} (row t = 0 s)" in x_file.report.message
    stem = "old_labels_" if "old" in file else "states_"
    ref = pd.read_csv(REF / f"forward_from_{stem}{cls}.csv")
    assert np.degrees(_max_diff(x_file, ref, Q)) < 2e-4
    for name in model.states.names[2:]:
        tol = {"fiber_length": 5e-8, "activation": 2e-6, "normalized_tendon_force": 5e-6}[name.rsplit("/", 1)[1]]
        assert _max_diff(x_file, ref, name) < tol, name


def _header_lines(path):
    lines = path.read_text().splitlines()
    return next(i for i, ln in enumerate(lines) if ln.strip().lower() == "endheader") + 1


def test_initial_states_partly_given_report_says_which(tmp_path):
    """Coordinates and activations from the file, fibers from equilibrium; degrees honoured."""
    model = _model()
    p = tmp_path / "partial.sto"
    p.write_text("partial\nversion=1\nnRows=2\nnColumns=4\ninDegrees=yes\nendheader\n"
                 "time\telbow_flexion\telbow_flexion_u\tflexor.activation\n-0.1\t10\t0\t0.3\n0\t45\t90\t0.2\n")
    states = read_initial_states(p, model)
    assert states.values == pytest.approx({Q: math.radians(45), "/jointset/elbow/elbow_flexion/speed": math.pi / 2,
                                           "/forceset/flexor/activation": 0.2})
    r = myodyn.simulate(model, {"flexor": 0.2, "extensor": 0.05}, t_end=0.05, initial_states=p,
                        initial={"extensor/activation": 0.07})
    x0 = myodyn.simulate(model, {"flexor": 0.2, "extensor": 0.05}, t_end=0.05,
                         initial={**states.values, "extensor/activation": 0.07})
    np.testing.assert_array_equal(r.values[0], x0.values[0])
    msg = r.report.message
    assert "(row t = 0 s): /jointset/elbow/elbow_flexion/value, /jointset/elbow/elbow_flexion/speed, " \
           "/forceset/flexor/activation" in msg
    assert "from initial=: /forceset/extensor/activation" in msg
    assert "equilibrium: /forceset/flexor/fiber_length, /forceset/extensor/fiber_length" in msg


def test_initial_states_errors(tmp_path):
    model = _model()
    p = tmp_path / "s.sto"
    p.write_text("s\nversion=1\ninDegrees=no\nendheader\ntime\telbow_flexion\tdeltoid.activation\n0\t0.5\t0.1\n")
    with pytest.raises(InputError, match=r"s.sto: column\(s\) 'deltoid.activation' are no state of model"):
        read_initial_states(p, model)
    p.write_text("s\nversion=1\ninDegrees=no\nendheader\ntime\telbow_flexion\n0.1\t0.5\n")
    with pytest.raises(InputError, match=r"the first row is at t = 0.1 s, after the start time 0 s"):
        read_initial_states(p, model)


def test_states_of_components_left_out_are_ignored_and_named(tmp_path):
    """arm26 without TRIlong (skip_unsupported): its columns are named in the report, not an error.
    TRIlong loads since several wraps on one path are supported, so this copy wraps it over a WrapSphere."""
    text = (MODELS / "arm26.osim").read_text()
    i = text.index('<WrapEllipsoid name="TRIlonghh">')
    j = text.index("</WrapEllipsoid>", i)
    p = tmp_path / "arm26_sphere.osim"
    p.write_text(text[:i] + f"<WrapSphere name=\"TRIlonghh\"><radius>0.02</radius></WrapSphere>"
                 + text[j + len("</WrapEllipsoid>"):])
    model = myodyn.load(p, skip_unsupported=True)
    assert set(model.omitted) == {"TRIlong"} and "WrapSphere 'TRIlonghh'" in model.omitted["TRIlong"]
    s = tmp_path / "arm.sto"
    names = ["r_shoulder_elev", "r_elbow_flex", "r_shoulder_elev_u", "r_elbow_flex_u", "TRIlong.activation",
             "TRIlong.fiber_length", "BRA.activation"]
    s.write_text("s\nversion=1\ninDegrees=no\nendheader\ntime\t" + "\t".join(names) + "\n0\t0\t0.5\t0\t0\t0.01\t0.134\t0.02\n")
    states = read_initial_states(s, model)
    assert states.ignored == ("TRIlong.activation", "TRIlong.fiber_length")
    from myodyn.io.states import provenance
    assert "ignored (components not in the model: TRIlong): TRIlong.activation, TRIlong.fiber_length" in \
        provenance(model, states, None)


CORE = os.environ.get("MYODYN_OPENSIM_CORE")


@pytest.mark.skipif(not CORE, reason="MYODYN_OPENSIM_CORE (an export of opensim-core's files) is not set")
def test_opensims_own_arm26_forward_inputs_read():
    """OpenSim's Forward test inputs: arm26 (2.x layout), its ControlSet and its pre-4.0 initial states."""
    res = Path(CORE) / "Applications/Forward/tests/resources"
    if not (res / "arm26_InitialStates.sto").exists():
        pytest.skip("Forward test resources not in MYODYN_OPENSIM_CORE")
    model = myodyn.load(res / "arm26.osim", skip_unsupported=True)
    exc = read_excitations(res / "arm26_StaticOptimization_controls.xml", model)
    assert set(exc.signals) == set(model.muscle_names)
    states = read_initial_states(res / "arm26_InitialStates.sto", model)
    assert set(states.values) == set(model.states.names)
    assert states.values["/forceset/BRA/fiber_length"] == 0.0858


def test_states_of_a_switched_off_muscle_are_ignored_and_named(tmp_path):
    """A muscle with appliesForce false is not in myodyn's model; OpenSim still writes its states."""
    src = (MODELS / "elbow1dof_Thelen2003Muscle.osim").read_text()
    assert "<appliesForce>" not in src.split('<Thelen2003Muscle name="extensor">')[1].split("</Thelen2003Muscle>")[0]
    osim = tmp_path / "off.osim"
    osim.write_text(src.replace('<Thelen2003Muscle name="extensor">',
                                '<Thelen2003Muscle name="extensor"><appliesForce>false</appliesForce>'))
    model = myodyn.load(osim)
    assert model.muscle_names == ["flexor"]
    states = read_initial_states(REF / "states_Thelen2003Muscle.sto", model)
    assert states.ignored == ("/forceset/extensor/activation", "/forceset/extensor/fiber_length")
    from myodyn.io.states import provenance
    assert "ignored (components not in the model: extensor): /forceset/extensor/activation" in \
        provenance(model, states, None)

"""Agreement with OpenSim 4.6 on the same .osim files (stored reference trajectories).

References: tests/reference/opensim/MODEL__CASE.csv, made by tests/reference/make_references.py
(OpenSim 4.6, integrator accuracy 1e-8, elbow_flexion 30 deg at rest, activation = excitation(0),
muscles equilibrated). The issue asks for elbow angle 0.5 deg over 2 s, activation 1e-3, tendon
force 1% of max isometric force, moment arm 1e-4 m. TOL holds each family to 3-4 times the largest
difference measured over its classes and cases with either integrator a test may run (compiled
Rosenbrock, or CVODES without a C compiler), both at rtol = atol = 1e-8 (2026-12-18):

    family      angle deg             activation        tendon force / F0    moment arm m
    elbow1dof   1.45e-3 / 1.63e-3     5.7e-7 / 5.7e-7   2.8e-5 / 2.0e-5      8.2e-7 / 1.2e-6
    arm2dof     1.34e-5 / 1.66e-4     5.4e-8 / 3.8e-7   4.4e-6 / 5.3e-6      9.2e-9 / 1.1e-7
    arm26 (4)   6.9e-5  / 1.9e-4      1.0e-7 / 2.0e-7   1.24e-5 / 2.1e-5     1.04e-7 / 3.0e-7
    (Rosenbrock / CVODES; elbow1dof's largest angle difference is the RigidTendon elbow's, the others
    stay below 1.4e-4 deg with Rosenbrock; the built-in arm2: 9.2e-6 / 2.6e-5 deg)
"""
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import myodyn

from conftest import opensim_available, opensim_runner_missing
from myodyn.io import read_excitations

REF = Path(__file__).parent / "reference"
MODELS = myodyn.models.DIR
CLASSES = ["Thelen2003Muscle", "DeGrooteFregly2016Muscle", "Millard2012EquilibriumMuscle", "RigidTendonMuscle"]
CASES = ["bursts", "sines", "ramps", "steps", "emg", "cocontraction"]
Q = "/jointset/elbow/elbow_flexion/value"


def _model_path(cls):
    p = MODELS / f"elbow1dof_{cls}.osim"
    return p


_models = {}
ARM_CASES = ["arm_bursts", "arm_sines", "arm_ramps", "arm_steps", "arm_emg", "arm_cocontraction"]
ARM_INIT = {"shoulder_elevation": math.radians(10), "elbow_flexion": math.radians(30)}
# family: (angle deg, activation, tendon force / F0, moment arm m), 3-4x the measured maxima above
TOL = {"elbow1dof": (5e-3, 2e-6, 1e-4, 4e-6),
       "arm2dof": (5e-4, 1.5e-6, 2e-5, 4e-7),
       "arm26": (6e-4, 8e-7, 8e-5, 1e-6)}
TOL_BUILTIN_ARM2_DEG = 1e-4


def _simulate(cls, case, family="elbow1dof"):
    key = (family, cls)
    if key not in _models:
        p = MODELS / f"{family}_{cls}.osim"
        _models[key] = myodyn.load(p)
    model = _models[key]
    exc = read_excitations(REF / "excitations" / f"{case}.csv", model)
    init = ARM_INIT if family == "arm2dof" else {"elbow_flexion": math.radians(30)}
    return model, myodyn.simulate(model, exc, t_end=2.0, initial=init, output_dt=0.02 if family == "arm2dof" else 0.01,
                                  rtol=1e-8, atol=1e-8)


def _reported_activation(muscle, state):
    """The activation OpenSim's Muscle::getActivation reports: limited to [a_min, 1] (Thelen2003Muscle limits
    what it reports and uses, not its state: an excitation below a_min at the start shows the difference)."""
    return np.clip(state, getattr(muscle.activation, "minimum_activation", 0.0), 1.0)


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("cls", CLASSES)
def test_trajectory_matches_opensim(cls, case):
    ref = pd.read_csv(REF / "opensim" / f"elbow1dof_{cls}__{case}.csv")
    model, r = _simulate(cls, case)
    np.testing.assert_allclose(r.time, ref["time"], atol=1e-9)
    tol_q, tol_a, tol_f, tol_r = TOL["elbow1dof"]
    q_err = np.degrees(np.max(np.abs(r[Q] - ref[Q])))
    assert q_err < tol_q, f"elbow angle differs by {q_err:.3g} deg"
    # the case reaches into both joint-limit zones (5 and 140 deg) or at least moves a lot (co-contraction
    # stiffens the joint: 29 deg)
    assert np.degrees(np.ptp(ref[Q])) > (25 if case == "cocontraction" else 40)
    for m in model.muscles:
        p = f"/forceset/{m.name}"
        if f"{p}/activation" in ref:
            a_err = np.max(np.abs(_reported_activation(m, r[f"{p}/activation"]) - ref[f"{p}/activation"]))
            assert a_err < tol_a, f"{m.name} activation differs by {a_err:.3g}"
        f_err = np.max(np.abs(r[f"{p}|tendon_force"] - ref[f"{p}|tendon_force"]))
        assert f_err < tol_f * m.max_isometric_force, f"{m.name} tendon force differs by {f_err:.3g} N"
        r_err = np.max(np.abs(r[f"{p}|moment_arm_elbow_flexion"] - ref[f"{p}|moment_arm_elbow_flexion"]))
        assert r_err < tol_r, f"{m.name} moment arm differs by {r_err:.3g} m"


@pytest.mark.parametrize("case", ARM_CASES)
@pytest.mark.parametrize("cls", CLASSES)
def test_two_joint_arm_matches_opensim(cls, case):
    """arm2dof: shoulder and elbow, mono- and biarticular muscles (TOL: 3-4x the measured differences)."""
    ref = pd.read_csv(REF / "opensim" / f"arm2dof_{cls}__{case}.csv")
    model, r = _simulate(cls, case, "arm2dof")
    np.testing.assert_allclose(r.time, ref["time"], atol=1e-9)
    tol_q, tol_a, tol_f, tol_r = TOL["arm2dof"]
    for c in ("/jointset/shoulder/shoulder_elevation/value", "/jointset/elbow/elbow_flexion/value"):
        err = np.degrees(np.max(np.abs(r[c] - ref[c])))
        assert err < tol_q, f"{c} differs by {err:.3g} deg"
        assert np.degrees(np.ptp(ref[c])) > 30
    for m in model.muscles:
        p = f"/forceset/{m.name}"
        if f"{p}/activation" in ref:
            a_err = np.max(np.abs(_reported_activation(m, r[f"{p}/activation"]) - ref[f"{p}/activation"]))
            assert a_err < tol_a, f"{m.name} activation differs by {a_err:.3g}"
        f_err = np.max(np.abs(r[f"{p}|tendon_force"] - ref[f"{p}|tendon_force"]))
        assert f_err < tol_f * m.max_isometric_force, f"{m.name} tendon force differs by {f_err:.3g} N"
        for c in model.coordinate_names:
            r_err = np.max(np.abs(r[f"{p}|moment_arm_{c}"] - ref[f"{p}|moment_arm_{c}"]))
            assert r_err < tol_r, f"{m.name} moment arm about {c} differs by {r_err:.3g} m"


def test_arm_lengths_and_moment_arms_over_a_pose_grid():
    """OpenSim's getLength and computeMomentArm for every arm2dof muscle and coordinate, 49 poses.
    Measured: lengths <= 6.4e-13 m, moment arms <= 6.2e-13 m (held to 2e-12 m)."""
    grid = pd.read_csv(REF / "opensim" / "arm2dof_pose_grid.csv")
    p = MODELS / "arm2dof_Thelen2003Muscle.osim"
    model = myodyn.load(p)
    f, par = model.system.muscle_functions, model.parameter_values
    names = model.coordinate_names
    for _, row in grid.iterrows():
        q = [row[c] for c in names]
        for m in model.muscles:
            assert float(f[m.name].length(q, par)) == pytest.approx(row[f"/forceset/{m.name}|length"], abs=2e-12)
            arms = np.array(f[m.name].moment_arms(q, par)).ravel()
            for j, c in enumerate(names):
                assert arms[j] == pytest.approx(row[f"/forceset/{m.name}|moment_arm_{c}"], abs=2e-12), (m.name, c, q)


# -- Arm26: OpenSim's own arm (3D joint axes, wraps over cylinders) ---------------------------------
ARM26_SUPPORTED = ["TRIlong", "TRIlat", "TRImed", "BIClong", "BICshort", "BRA"]
ARM26_FORWARD = ["TRIlat", "TRImed", "BICshort", "BRA"]      # BIClong (ellipsoid) is slow in forward dynamics


def _arm26():
    p = MODELS / "arm26.osim"
    if "arm26" not in _models:
        _models["arm26"] = myodyn.load(p)
    return _models["arm26"]


def test_arm26_lengths_and_moment_arms_over_a_pose_grid():
    """All six arm26 muscles: OpenSim's getLength and computeMomentArm, 49 poses (tilted shoulder and
    elbow axes; TRIlat, TRImed and BRA wrap over the cylinder TRI, BIClong over the ellipsoid BIClonghh,
    TRIlong over TRI, the ellipsoid TRIlonghh and the cylinder TRIlongglen, iterated against each other).
    Measured: lengths <= 6.5e-13 m, moment arms <= 9.9e-14 m, the 12 digits of the stored file (the issue
    asks for 1e-6 m)."""
    grid = pd.read_csv(REF / "opensim" / "arm26_pose_grid.csv")
    model = _arm26()
    assert model.muscle_names == ARM26_SUPPORTED
    f, par, names = model.system.muscle_functions, model.parameter_values, model.coordinate_names
    for _, row in grid.iterrows():
        q = [row[c] for c in names]
        for m in ARM26_SUPPORTED:
            assert float(f[m].length(q, par)) == pytest.approx(row[f"/forceset/{m}|length"], abs=2e-12), (m, q)
            arms = np.array(f[m].moment_arms(q, par)).ravel()
            for j, c in enumerate(names):
                assert arms[j] == pytest.approx(row[f"/forceset/{m}|moment_arm_{c}"], abs=5e-13), (m, c, q)


def test_arm26_trilong_over_a_fine_pose_grid():
    """TRIlong, whose three wraps OpenSim iterates against each other (GeometryPath::applyWrapObjects), on
    171 poses over both coordinates' ranges (shoulder every 15 deg): none, one, two and all three wraps on
    OpenSim's current path. Length and both moment arms (OpenSim's computeMomentArm) within 5e-15 m; measured
    1.2e-15 m (lengths) and 1.3e-15 m (moment arms); the issue asks for 1e-6 m. (A different discrete step on
    another libm, a tangent-point restart at 0.1 deg or the 0.5 mm pass test, would move the length by far
    more than any tolerance short of the issue's: it is a failure worth seeing.)"""
    grid = pd.read_csv(REF / "opensim" / "arm26_TRIlong_grid.csv")
    assert sorted(grid["/forceset/TRIlong|path_points"].unique()) == [5, 7, 9, 11]
    model = _arm26()
    f, par, names = model.system.muscle_functions["TRIlong"], model.parameter_values, model.coordinate_names
    q = grid[names].to_numpy()
    lengths = np.array([float(f.length(row, par)) for row in q])
    arms = np.array([np.array(f.moment_arms(row, par)).ravel() for row in q])
    err_l = np.abs(lengths - grid["/forceset/TRIlong|length"].to_numpy())
    err_r = np.abs(arms - grid[[f"/forceset/TRIlong|moment_arm_{c}" for c in names]].to_numpy())
    assert err_l.max() <= 5e-15, f"length differs by up to {err_l.max():.3g} m"
    assert err_r.max() <= 5e-15, f"moment arm differs by up to {err_r.max():.3g} m"


def test_arm26_trilong_floats_and_casadi_agree():
    """The passes run on floats (numpy) and in CasADi (a Function per pass, Switches) to the same numbers:
    poses with none, one, two and three wraps on the path (measured: equal to the last bit)."""
    model = _arm26()
    path = {m.name: m.path for m in model.muscles}["TRIlong"]
    f, par = model.system.muscle_functions["TRIlong"], model.parameter_values
    for q in ([-1.2, 0.2], [-1.2, 2.0], [1.6, 0.4], [1.6, 2.0], [2.4, 1.9]):
        assert float(path.length(model.skeleton, q)) == pytest.approx(float(f.length(q, par)), abs=1e-15), q


def test_arm26_trilong_over_its_ellipsoid_alone_is_still_a_several_wrap_path():
    """TRIlong with its two cylinders inactive (tests/reference/ellipsoid/arm26_TRIlong.csv, OpenSim 4.6):
    OpenSim still counts three PathWraps (passes; the ellipsoid is the same as alone). Path.inactive_wraps
    keeps that count; the length agrees to 1e-15 m (measured 1.7e-16 m)."""
    import dataclasses
    ref = pd.read_csv(REF / "ellipsoid" / "arm26_TRIlong.csv")
    model = _arm26()
    path = {m.name: m.path for m in model.muscles}["TRIlong"]
    alone = dataclasses.replace(path, wraps=(path.wraps[1],), inactive_wraps=(0, 2))
    assert alone.wrap_set_size == 3
    got = np.array([float(alone.length(model.skeleton, [a, b])) for a, b in zip(ref["shoulder"], ref["elbow"])])
    err = np.abs(got - ref["length"].to_numpy())
    assert err.max() <= 1e-15, f"length differs by up to {err.max():.3g} m"


@pytest.mark.parametrize("case", ["arm_bursts", "arm_sines"])
def test_arm26_forward_matches_opensim(case):
    """arm26 with four muscles (OpenSim's reference has TRIlong and BIClong switched off; BIClong's
    ellipsoid wrap costs ~10 ms per evaluation in CasADi's VM, too slow for a test of forward
    dynamics): both joints, activations, tendon forces and moment arms over 2 s, held to TOL["arm26"] (3-4x the
    differences measured, module docstring)."""
    import dataclasses
    ref = pd.read_csv(REF / "opensim" / f"arm26_four_muscles__{case}.csv")
    full = _arm26()
    if "arm26_forward" not in _models:
        _models["arm26_forward"] = dataclasses.replace(
            full, muscles=tuple(m for m in full.muscles if m.name in ARM26_FORWARD),
            omitted={**full.omitted, "BIClong": "left out of this test", "TRIlong": "left out of this test"})
    model = _models["arm26_forward"]
    exc = read_excitations(REF / "excitations" / f"{case}.csv", model)       # TRIlong, BIClong columns ignored
    r = myodyn.simulate(model, exc, t_end=2.0, initial={"r_shoulder_elev": math.radians(10),
                                                         "r_elbow_flex": math.radians(30)},
                        output_dt=0.02, rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(r.time, ref["time"], atol=1e-9)
    tol_q, tol_a, tol_f, tol_r = TOL["arm26"]
    for c in ("/jointset/r_shoulder/r_shoulder_elev/value", "/jointset/r_elbow/r_elbow_flex/value"):
        err = np.degrees(np.max(np.abs(r[c] - ref[c])))
        assert err < tol_q, f"{c} differs by {err:.3g} deg"
        assert np.degrees(np.ptp(ref[c])) > 20
    for m in model.muscles:
        p = f"/forceset/{m.name}"
        a_err = np.max(np.abs(r[f"{p}/activation"] - ref[f"{p}/activation"]))
        assert a_err < tol_a, f"{m.name} activation differs by {a_err:.3g}"
        f_err = np.max(np.abs(r[f"{p}|tendon_force"] - ref[f"{p}|tendon_force"]))
        assert f_err < tol_f * m.max_isometric_force, f"{m.name} tendon force differs by {f_err:.3g} N"
        for c in model.coordinate_names:
            r_err = np.max(np.abs(r[f"{p}|moment_arm_{c}"] - ref[f"{p}|moment_arm_{c}"]))
            assert r_err < tol_r, f"{m.name} moment arm about {c} differs by {r_err:.3g} m"


def test_builtin_arm2_is_arm2dof():
    """The built-in arm2 (YAML) is the arm2dof Thelen model: the same motion as OpenSim's."""
    ref = pd.read_csv(REF / "opensim" / "arm2dof_Thelen2003Muscle__arm_bursts.csv")
    model = myodyn.load("arm2")
    exc = read_excitations(REF / "excitations" / "arm_bursts.csv", model)
    r = myodyn.simulate(model, exc, t_end=2.0, initial=ARM_INIT, output_dt=0.02, rtol=1e-8, atol=1e-8)
    for c in ("/jointset/shoulder/shoulder_elevation/value", "/jointset/elbow/elbow_flexion/value"):
        assert np.degrees(np.max(np.abs(r[c] - ref[c]))) < TOL_BUILTIN_ARM2_DEG       # measured 9.2e-6 / 2.6e-5 deg


def test_references_reach_both_limit_zones():
    q = np.degrees(pd.read_csv(REF / "opensim" / "elbow1dof_Thelen2003Muscle__bursts.csv")[Q])
    assert q.max() > 140 and q.min() < 5



@pytest.mark.skipif(bool(opensim_runner_missing()), reason=opensim_runner_missing() or "runs")
def test_stored_references_are_what_opensim_computes(tmp_path):
    """Regenerate the references with OpenSim (in its own process) and compare with the stored ones."""
    import subprocess
    import sys
    run = subprocess.run([sys.executable, str(REF / "make_references.py"), "--out", str(tmp_path),
                          "--excitations-out", str(tmp_path / "excitations")], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    stored = sorted((REF / "opensim").glob("*__*.csv"))
    assert len(stored) == len(CLASSES) * (len(CASES) + len(ARM_CASES)) + 2       # + arm26 (two cases)
    for case in CASES + ARM_CASES:
        assert (tmp_path / "excitations" / f"{case}.csv").read_text() == (REF / "excitations" / f"{case}.csv").read_text()
    for p in stored:
        new, old = pd.read_csv(tmp_path / p.name), pd.read_csv(p)
        assert list(new.columns) == list(old.columns)
        np.testing.assert_allclose(new.to_numpy(), old.to_numpy(), rtol=1e-7, atol=1e-9, err_msg=p.name)


@pytest.mark.skipif(not opensim_available(), reason="OpenSim 4.6 not installed (pip install opensim==4.6)")
def test_stored_pose_grids_are_what_opensim_computes(tmp_path):
    """Regenerate the pose grids (arm2dof, arm26, arm26 TRIlong) with OpenSim in its own process."""
    import subprocess
    import sys
    run = subprocess.run([sys.executable, str(REF / "make_pose_grid.py"), "--out", str(tmp_path)], capture_output=True,
                         text=True)
    assert run.returncode == 0, run.stderr
    for name in ("arm2dof_pose_grid.csv", "arm26_pose_grid.csv", "arm26_TRIlong_grid.csv"):
        new, old = pd.read_csv(tmp_path / name), pd.read_csv(REF / "opensim" / name)
        assert list(new.columns) == list(old.columns)
        np.testing.assert_allclose(new.to_numpy(), old.to_numpy(), rtol=1e-12, atol=1e-15, err_msg=name)


@pytest.mark.parametrize("family", ["elbow1dof", "arm2dof"])
@pytest.mark.parametrize("cls", CLASSES)
def test_defaults_within_opensims_own_error(family, cls):
    """At its default tolerances, from the excitation file as a user gives it, myodyn's joint angles are at
    least as close to OpenSim's accuracy-1e-8 reference as OpenSim's own default (accuracy 1e-5) is, case by
    case (tests/reference/make_opensim_accuracy.py measured those; the closest case is at 0.37 of OpenSim's with
    the default Rosenbrock(method="auto"), at 0.55 with the Rosenbrock method throughout)."""
    accuracy = pd.read_csv(REF / "opensim" / "accuracy_1e-5.csv").groupby(["model", "case"]).max_error_deg.max()
    name = f"{family}_{cls}"
    model = _models.get((family, cls)) or _models.setdefault((family, cls), myodyn.load(MODELS / f"{name}.osim"))
    init = ARM_INIT if family == "arm2dof" else {"elbow_flexion": math.radians(30)}
    for case in (ARM_CASES if family == "arm2dof" else CASES):
        ref = pd.read_csv(REF / "opensim" / f"{name}__{case}.csv")
        r = myodyn.simulate(model, REF / "excitations" / f"{case}.csv", t_end=2.0, initial=init, progress=False)
        idx = np.searchsorted(r.time, ref["time"].to_numpy() - 1e-9)
        err = max(np.degrees(np.max(np.abs(r[c][idx] - ref[c]))) for c in ref.columns if c.endswith("/value"))
        assert err <= accuracy[(name, case)], f"{case}: {err:.3g} deg, OpenSim's own {accuracy[(name, case)]:.3g} deg"

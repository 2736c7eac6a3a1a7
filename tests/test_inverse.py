"""Inverse dynamics and static optimization (issue 5 parts 1-3, 5).

References: tests/reference/inverse/, made by tests/reference/make_inverse_references.py
(OpenSim 4.6 InverseDynamicsTool with Muscles excluded, and StaticOptimization, on the analytic
motions defined there, no low-pass filter). OpenSim differentiates the coordinates through
quintic GCV splines whose ends are free, so its moments differ from the exact ones in the first
and last 50 ms (up to 0.05 N m on the arm at the very ends); agreement is checked on
t in [0.05, 1.95] s, where the issue's "same smooth motion" holds.
"""
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import myodyn
from conftest import muscle, opensim_available, skeleton
from myodyn.forces import CoordinateLimitForce
from myodyn.inverse import Interpolate, Motion, SmoothingSpline
from myodyn.model import Model
from myodyn.muscle import DeGroote2016Curves, NoActivationDynamics, RigidTendon

REF = Path(__file__).parent / "reference"
INV = REF / "inverse"
MODELS = myodyn.models.DIR
CLASSES = ["Thelen2003Muscle", "DeGrooteFregly2016Muscle", "Millard2012EquilibriumMuscle", "RigidTendonMuscle"]
FAMILIES = ["elbow1dof", "arm2dof"]
Q = "/jointset/elbow/elbow_flexion"

sys.path.insert(0, str(REF))
import make_inverse_references as refs  # noqa: E402  (imports OpenSim only inside its main)

_models = {}


def _model(family, cls):
    p = MODELS / f"{family}_{cls}.osim"
    if p not in _models:
        _models[p] = myodyn.load(p)
    return _models[p]


def _function(family):
    fn = refs.motions()[family][0]
    return lambda t: [v[0] for v in fn(t).values()]


def _interior(t):
    return (t >= 0.05 - 1e-9) & (t <= 1.95 + 1e-9)


# -- agreement with OpenSim ----------------------------------------------------------------------
ID_TOL = {"elbow1dof": 3e-6, "arm2dof": 5e-4}                     # N m (measured 7.7e-7, 1.52e-4)
# static optimization, (activation, tendon force / F0): 2-5x the largest measured (2026-12-18), which are
# elbow1dof 2.2e-6, 1.7e-6 (DeGroote); arm2dof Thelen and RigidTendon 2.4e-5, 1.3e-5; arm2dof DeGroote
# and Millard 2.1e-3, 1.3e-3 (OpenSim's along-fiber DeGroote force and Millard's pennation call)
SO_TOL = {"elbow1dof": (1e-5, 5e-6), "arm2dof": (1e-4, 5e-5),
          ("arm2dof", "DeGrooteFregly2016Muscle"): (5e-3, 4e-3), ("arm2dof", "Millard2012EquilibriumMuscle"): (5e-3, 4e-3)}
@pytest.mark.parametrize("family", FAMILIES)
def test_inverse_dynamics_matches_opensim(family):
    """|moment| = OpenSim's InverseDynamicsTool (Muscles excluded, limit forces in), from the exact motion
    function and from the stored .mot file (interpolating quintic spline). Measured: 7.7e-7 N m on the
    elbow, 1.52e-4 N m on the arm (both inputs); held to ID_TOL, 3-4x that."""
    model = _model(family, "Thelen2003Muscle")
    ref = pd.read_csv(INV / f"ID__{family}.csv")
    t = ref["time"].to_numpy()
    inside = _interior(t)
    from_function = myodyn.inverse(model, _function(family), times=t, method=None)
    from_file = myodyn.inverse(model, INV / refs.motions()[family][1], method=None, smoothing=Interpolate())
    for r in (from_function, from_file):
        np.testing.assert_allclose(r.time, t, atol=1e-12)
        for cp in model.skeleton.coordinate_paths():
            err = np.max(np.abs(r[f"{cp}|moment"] - ref[f"{cp}|moment"])[inside])
            assert err < ID_TOL[family], f"{family} {cp}: inverse dynamics differs from OpenSim by {err:.3g} N m"
    if family == "elbow1dof":       # the motion enters both limit zones: the passive part matters
        passive = from_function[f"{Q}|passive_moment"]
        assert passive.max() > 2.0 and passive.min() < -2.0


@pytest.mark.parametrize("cls", CLASSES)
@pytest.mark.parametrize("family", FAMILIES)
def test_static_optimization_matches_opensim(family, cls):
    """Activations and forces against OpenSim's StaticOptimization within SO_TOL (issue: activations 0.02;
    measured <= 0.0021 and 0.0013 F0, on the arm's DeGroote and Millard muscles). Like OpenSim: no passive
    fiber force, a >= min_control."""
    model = _model(family, cls)
    ref = pd.read_csv(INV / f"SO__{family}_{cls}.csv")
    t = ref["time"].to_numpy()
    r = myodyn.inverse(model, _function(family), times=t,
                       method=myodyn.StaticOptimization(passive_fiber_force=False))
    assert r.success, r.report
    inside = _interior(t)
    tol_a, tol_f = SO_TOL.get((family, cls), SO_TOL[family])
    for m in model.muscles:
        a_err = np.max(np.abs(r[f"/forceset/{m.name}/activation"] - ref[f"/forceset/{m.name}/activation"])[inside])
        assert a_err < tol_a, f"{cls} {m.name}: activation differs from OpenSim by {a_err:.3g}"
        f_err = np.max(np.abs(r[f"/forceset/{m.name}|tendon_force"] - ref[f"/forceset/{m.name}|tendon_force"])[inside])
        assert f_err < tol_f * m.max_isometric_force, f"{cls} {m.name}: force differs by {f_err:.3g} N"
        np.testing.assert_array_equal(r[f"/forceset/{m.name}"], r[f"/forceset/{m.name}/activation"])
    # the muscles supply the inverse-dynamics moment
    for cp in model.skeleton.coordinate_paths():
        np.testing.assert_allclose(r[f"{cp}|muscle_moment"], r[f"{cp}|moment"], atol=1e-6)


def test_default_low_pass_is_opensims():
    """On a noisy motion, the default smoothing (zero-lag Butterworth, 6 Hz, order 3) gives OpenSim's
    ID and SO with lowpass_cutoff_frequency_for_coordinates = 6: moments within 2e-5 N m (measured 6.3e-6),
    activations within 1e-5 (measured 2.0e-6) inside (0.004 N m / 5e-4 at the first and last samples, where
    the two filters start differently); the noise itself would move the moment by far more."""
    model = _model("elbow1dof", "Thelen2003Muscle")
    ref_id = pd.read_csv(INV / "ID6__elbow1dof.csv")
    ref_so = pd.read_csv(INV / "SO6__elbow1dof_Thelen2003Muscle.csv")
    mot = INV / "elbow_noisy_motion.mot"
    r = myodyn.inverse(model, mot, method=myodyn.StaticOptimization(passive_fiber_force=False))
    assert "Butterworth low-pass, 6 Hz, order 3" in r.report.message
    inside = _interior(r.time)
    err = np.max(np.abs(r[f"{Q}|moment"] - ref_id[f"{Q}|moment"])[inside])
    assert err < 2e-5, f"filtered inverse dynamics differs from OpenSim's by {err:.3g} N m"
    for m in model.muscle_names:
        a_err = np.max(np.abs(r[f"/forceset/{m}/activation"] - ref_so[f"/forceset/{m}/activation"])[inside])
        assert a_err < 1e-5, f"{m}: activation differs from OpenSim's by {a_err:.3g}"
    raw = myodyn.inverse(model, mot, method=None, smoothing=Interpolate())
    assert np.max(np.abs(raw[f"{Q}|moment"] - ref_id[f"{Q}|moment"])[inside]) > 1.0


@pytest.mark.skipif(not opensim_available(), reason="OpenSim 4.6 not installed (pip install opensim==4.6)")
def test_stored_inverse_references_are_what_opensim_computes(tmp_path):
    """Regenerate the references with OpenSim (in its own process) and compare with the stored ones."""
    for family in FAMILIES:
        _model(family, "Thelen2003Muscle")
    run = subprocess.run([sys.executable, str(REF / "make_inverse_references.py"), "--out", str(tmp_path)],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    stored = sorted(INV.glob("*.csv")) + sorted(INV.glob("*.mot"))
    assert len(stored) == (2 + 2 * len(CLASSES) + 2) + 3          # ID, SO, the 6 Hz pair; three motions
    for p in stored:
        if p.suffix == ".mot":
            assert (tmp_path / p.name).read_text() == p.read_text()
            continue
        new, old = pd.read_csv(tmp_path / p.name), pd.read_csv(p)
        assert list(new.columns) == list(old.columns)
        np.testing.assert_allclose(new.to_numpy(), old.to_numpy(), rtol=1e-6, atol=1e-7, err_msg=p.name)


# -- round trips ----------------------------------------------------------------------------------
def _motion_of(result, model):
    """The exact motion of a forward result: q, q' and q'' (its |acceleration outputs)."""
    paths = model.skeleton.coordinate_paths()
    q = np.column_stack([result[p + "/value"] for p in paths])
    qd = np.column_stack([result[p + "/speed"] for p in paths])
    qdd = np.column_stack([result[p + "|acceleration"] for p in paths])
    return Motion(result.time, q, qd, qdd, tuple(model.coordinate_names), "forward result")


def test_round_trip_recovers_the_muscle_moment(tmp_path, elbow):
    """Forward from known excitations and an external moment, then inverse dynamics on that motion:
    |moment| is the forward |muscle_moment| (same equations, exact q'' from |acceleration), here
    into the upper joint-limit zone; and from the sampled angles alone (a .sto file, quintic spline,
    1 ms grid) to the differentiation error, on a motion that stays out of the stiff limit zones
    (there q'' changes within a few ms and a 1 ms spline misses it by 0.003 N m)."""
    ext = {"elbow_flexion": myodyn.Sine(offset=0.0, amplitude=0.5, frequency=2.0)}
    for flexor, extensor, sampled in ((myodyn.Sine(0.3, 0.2, 1.5), myodyn.Ramp(0.2, 0.8, 0.05, 0.3), False),
                                      (myodyn.Sine(0.15, 0.1, 1.5), myodyn.Ramp(0.2, 0.8, 0.05, 0.15), True)):
        fwd = myodyn.simulate(elbow, {"flexor": flexor, "extensor": extensor}, t_end=1.0,
                              initial={"elbow_flexion": 0.8}, output_dt=0.001, external=ext, rtol=1e-10, atol=1e-10)
        assert np.ptp(fwd[f"{Q}|muscle_moment"]) > 2.0
        r = myodyn.inverse(elbow, _motion_of(fwd, elbow), method=None, external=ext)
        np.testing.assert_allclose(r[f"{Q}|moment"], fwd[f"{Q}|muscle_moment"], atol=1e-9)
        for key in ("external_moment", "passive_moment", "gravity_moment"):
            np.testing.assert_allclose(r[f"{Q}|{key}"], fwd[f"{Q}|{key}"], atol=1e-12)
        if not sampled:
            assert np.max(np.abs(fwd[f"{Q}|passive_moment"])) > 1.0          # reached a limit zone
            continue
        from myodyn.io.sto import write_sto
        path = write_sto(tmp_path / "angles.sto", fwd.time, [Q + "/value"], fwd[Q + "/value"][:, None])
        r2 = myodyn.inverse(elbow, path, method=None, smoothing=Interpolate(), external=ext)
        inside = (fwd.time > 0.01) & (fwd.time < 0.99)
        err = np.max(np.abs(r2[f"{Q}|moment"] - fwd[f"{Q}|muscle_moment"])[inside])
        assert err < 1e-3, f"moment from sampled angles differs by {err:.3g} N m"   # 2e-4: .sto keeps 10 digits


def test_round_trip_on_a_chain():
    """arm2 (shoulder and elbow, biarticular muscles): the coupled M(q) q'' + c(q, q') inverse gives back
    each coordinate's forward |muscle_moment|."""
    arm = myodyn.load("arm2")
    exc = {m: myodyn.Sine(0.2, 0.1, 1.0 + 0.2 * k) for k, m in enumerate(arm.muscle_names)}
    fwd = myodyn.simulate(arm, exc, t_end=0.5, initial={"shoulder_elevation": 0.3, "elbow_flexion": 1.0},
                          output_dt=0.005, rtol=1e-10, atol=1e-10)
    r = myodyn.inverse(arm, _motion_of(fwd, arm), method=None)
    for cp in arm.skeleton.coordinate_paths():
        assert np.ptp(fwd[f"{cp}|acceleration"]) > 1.0
        np.testing.assert_allclose(r[f"{cp}|moment"], fwd[f"{cp}|muscle_moment"], atol=1e-8)


def _one_muscle_model():
    """One flexor (rigid tendon, activation = excitation, De Groote curves) on the forearm, with limits."""
    m = muscle("flexor", formulation=RigidTendon(), activation=NoActivationDynamics(), curves=DeGroote2016Curves())
    k, c = math.degrees(5.0), math.degrees(0.05)        # 5 N m/deg and 0.05 N m s/deg in per-radian units
    limit = CoordinateLimitForce("limit", "elbow_flexion", k, math.radians(140), k, math.radians(5), c, math.radians(5))
    return Model("one_muscle", skeleton(), (m,), (limit,))


def test_single_muscle_distribution_is_the_activation_that_moved_it():
    """One muscle on one joint: the distribution has one solution, the activation that produced the
    moment (the model's own force: rigid tendon, passive fiber force included)."""
    model = _one_muscle_model()
    exc = {"flexor": myodyn.Sine(amplitude=0.03, frequency=1.0, offset=0.12)}
    fwd = myodyn.simulate(model, exc, t_end=1.0, initial={"elbow_flexion": 1.0}, output_dt=0.005, rtol=1e-10,
                          atol=1e-10)
    q = fwd["elbow_flexion"]
    assert np.ptp(q) > 0.2 and np.max(np.abs(fwd["elbow_flexion/speed"])) > 0.5   # moves: f_V matters
    r = myodyn.inverse(model, _motion_of(fwd, model), method="static")
    assert r.success, r.report
    np.testing.assert_allclose(r["/forceset/flexor/activation"], fwd["/forceset/flexor"], atol=1e-7)
    np.testing.assert_allclose(r["/forceset/flexor|tendon_force"], fwd["/forceset/flexor|tendon_force"], rtol=1e-6)


def test_reserves_are_used_only_when_the_muscles_cannot_supply_the_moment(elbow):
    """Strong muscles: reserves (optimal force 0.1 N m) stay below 1e-3 N m. A flexor weakened to
    40 N: it saturates at a = 1, the reserve supplies the rest, and the report says so."""
    t = np.linspace(0.0, 1.0, 101)
    motion = lambda s: 1.2 + 0.6 * np.sin(2 * np.pi * s)          # noqa: E731
    so = myodyn.StaticOptimization(reserves=0.1)
    strong = myodyn.inverse(elbow, motion, times=t, method=so)
    assert strong.success
    assert strong.reserve_use["elbow_flexion"] < 1e-3
    assert np.max(np.abs(strong[f"{Q}|reserve_moment"])) < 1e-3
    assert "reserves used: none" in strong.report.message
    weak = myodyn.inverse(elbow, motion, times=t, method=so, parameters={"flexor/max_isometric_force": 40.0})
    assert weak.success, weak.report
    reserve = weak[f"{Q}|reserve_moment"]
    assert weak.reserve_use["elbow_flexion"] > 0.5
    used = reserve > 0.01
    assert used.any() and not used.all()
    np.testing.assert_allclose(weak["/forceset/flexor/activation"][used], 1.0, atol=1e-4)
    np.testing.assert_allclose((weak[f"{Q}|muscle_moment"] + reserve)[used], weak[f"{Q}|moment"][used], atol=1e-6)
    assert "reserves used: elbow_flexion up to" in weak.report.message
    assert weak.report.stats["max_reserve_moment_elbow_flexion"] == pytest.approx(weak.reserve_use["elbow_flexion"])
    # without reserves the weak model has no solution there, and the report names the instants
    none = myodyn.inverse(elbow, motion, times=t, method="static", parameters={"flexor/max_isometric_force": 40.0})
    assert not none.success
    assert none.report.stats["failed_instants"] == none.failed_times.size > 0
    assert set(t[used]) <= set(none.failed_times)        # where the reserve had to act, muscles alone fail
    assert "no solution at" in none.report.message and "add reserves" in none.report.message


def test_exponent_changes_the_sharing():
    """arm2 (six muscles): p = 3 shares the effort differently from p = 2 and supplies the same moments."""
    arm = myodyn.load("arm2")
    t = np.linspace(0.0, 1.0, 41)
    motion = lambda s: [0.5 + 0.3 * np.sin(2 * np.pi * s), 1.2 + 0.4 * np.cos(2 * np.pi * s)]    # noqa: E731
    r2 = myodyn.inverse(arm, motion, times=t)
    r3 = myodyn.inverse(arm, motion, times=t, method=myodyn.StaticOptimization(exponent=3))
    for r in (r2, r3):
        assert r.success, r.report
        for cp in arm.skeleton.coordinate_paths():
            np.testing.assert_allclose(r[f"{cp}|muscle_moment"], r[f"{cp}|moment"], atol=1e-6)
    a2 = np.column_stack([r2[f"/forceset/{m}/activation"] for m in arm.muscle_names])
    a3 = np.column_stack([r3[f"/forceset/{m}/activation"] for m in arm.muscle_names])
    assert np.max(np.abs(a2 - a3)) > 1e-3


# -- motion input ---------------------------------------------------------------------------------
def test_motion_files_csv_and_mot_agree_and_units(tmp_path, elbow):
    t = np.round(np.arange(0.0, 1.0 + 1e-9, 0.01), 6)
    q = np.radians(60 + 30 * np.sin(2 * np.pi * t))
    (tmp_path / "rad.csv").write_text("time,elbow_flexion\n" + "".join(f"{a},{b:.12g}\n" for a, b in zip(t, q)))
    (tmp_path / "deg.csv").write_text("# inDegrees=yes\ntime,/jointset/elbow/elbow_flexion/value\n"
                                      + "".join(f"{a},{b:.12g}\n" for a, b in zip(t, np.degrees(q))))
    from myodyn.io.sto import write_sto
    write_sto(tmp_path / "deg.mot", t, ["elbow_flexion"], np.degrees(q)[:, None], in_degrees=True)
    rs = [myodyn.read_motion(tmp_path / n, elbow, smoothing=Interpolate()) for n in ("rad.csv", "deg.csv", "deg.mot")]
    for r in rs[1:]:
        np.testing.assert_allclose(r.q, rs[0].q, atol=1e-9)         # .mot: 10 significant digits
        np.testing.assert_allclose(r.qdd, rs[0].qdd, atol=1e-3)
    # the flag overrides the file: a radian file read as degrees is a different motion
    as_deg = myodyn.read_motion(tmp_path / "rad.csv", elbow, smoothing=Interpolate(), in_degrees=True)
    np.testing.assert_allclose(as_deg.q[:, 0], np.radians(q))


def test_butterworth_keeps_slow_motion_and_removes_noise(elbow):
    """6 Hz zero-lag low-pass of a 1 Hz motion with 0.2 deg noise: accelerations within 5% of the
    true amplitude in the interior (raw spline differentiation is off by far more)."""
    rng = np.random.default_rng(1)
    t = np.arange(0.0, 2.0 + 1e-9, 0.005)
    A, w = math.radians(40), 2 * np.pi
    q = 1.2 + A * np.sin(w * t)
    noisy = q + np.radians(0.2) * rng.standard_normal(t.size)
    from myodyn.inverse.motion import Butterworth
    smooth_q, _, smooth_qdd = Butterworth().derivatives(t, noisy[:, None])
    raw_qdd = Interpolate().derivatives(t, noisy[:, None])[2]
    inside = (t > 0.25) & (t < 1.75)
    true_qdd = -A * w * w * np.sin(w * t)
    assert np.max(np.abs(smooth_qdd[:, 0] - true_qdd)[inside]) < 0.05 * A * w * w
    assert np.max(np.abs(raw_qdd[:, 0] - true_qdd)[inside]) > 10 * A * w * w
    assert np.max(np.abs(smooth_q[:, 0] - q)[inside]) < math.radians(0.2)
    s = SmoothingSpline().derivatives(t, noisy[:, None])
    assert np.max(np.abs(s[0][:, 0] - q)[inside]) < math.radians(0.2)


@pytest.mark.parametrize("text, message", [
    ("time,shoulder\n0,1\n0.1,1\n0.2,1\n", r"no column for coordinate 'elbow_flexion'.*columns are time, shoulder"),
    ("time,elbow_flexion\n0,1\n0.2,1\n0.1,1\n", r"'time' must increase strictly; t = 0.1 s"),
    ("time,elbow_flexion\n0,1\n0.1,nan\n0.2,1\n", r"column 'elbow_flexion', t = 0.1 s: not a finite number"),
    ("time,elbow_flexion\n0,1\n0.1,3\n0.2,1\n", r"column 'elbow_flexion', t = 0.1 s: elbow_flexion = 171.887 deg is "
                                                r"outside its range \[0, 150\] deg"),
    ("time,elbow_flexion\n0,30\n0.1,40\n0.2,50\n", r"outside its range \[0, 150\] deg \(the values look like degrees"),
    ("time,elbow_flexion\n0,1\n0.1,1,2\n", r"row 3: 3 values for 2 columns"),
    ("# inDegrees=maybe\ntime,elbow_flexion\n0,1\n", r"inDegrees must be yes or no"),
])
def test_bad_motion_files_are_named(tmp_path, elbow, text, message):
    p = tmp_path / "motion.csv"
    p.write_text(text)
    with pytest.raises(myodyn.InputError, match=message) as e:
        myodyn.inverse(elbow, p, method=None, smoothing=None)
    assert "motion.csv" in str(e.value)


def test_bad_inverse_arguments(tmp_path, elbow):
    with pytest.raises(myodyn.InputError, match="not found"):
        myodyn.inverse(elbow, tmp_path / "none.mot")
    (tmp_path / "m.txt").write_text("x")
    with pytest.raises(myodyn.InputError, match=r"unknown motion file type '.txt'"):
        myodyn.inverse(elbow, tmp_path / "m.txt")
    with pytest.raises(myodyn.InputError, match="dynamic optimization needs at least 3 time nodes, the motion has 2"):
        myodyn.inverse(elbow, lambda t: 1.0, times=[0, 1], method="dynamic")
    with pytest.raises(myodyn.InputError, match="method must be one of"):
        myodyn.inverse(elbow, lambda t: 1.0, times=[0, 1], method="magic")
    with pytest.raises(myodyn.InputError, match="needs times="):
        myodyn.inverse(elbow, lambda t: 1.0)
    with pytest.raises(myodyn.InputError, match="exponent must be a number >= 1"):
        myodyn.StaticOptimization(exponent=0.5)
    with pytest.raises(myodyn.InputError, match="reserves on unknown or locked coordinate"):
        myodyn.inverse(elbow, lambda t: 1.0, times=[0, 1], method=myodyn.StaticOptimization(reserves={"knee": 1.0}))
    (tmp_path / "uneven.csv").write_text("time,elbow_flexion\n" + "".join(f"{t},{1 + 0.1 * t}\n" for t in
                                                                          [0, 0.1, 0.15, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8]))
    with pytest.raises(myodyn.InputError, match="uniformly sampled time"):
        myodyn.inverse(elbow, tmp_path / "uneven.csv")
    with pytest.raises(myodyn.InputError, match=r"elbow_flexion = 200 deg is outside"):
        myodyn.inverse(elbow, lambda t: math.radians(200), times=[0, 1])


# -- interfaces -----------------------------------------------------------------------------------
def test_cli_and_result_outputs(tmp_path):
    from myodyn.cli import main
    mot = INV / "elbow_motion.mot"
    model = str(MODELS / "elbow1dof_Thelen2003Muscle.osim")
    out, png = tmp_path / "inv.csv", tmp_path / "inv.png"
    assert main(["inverse", model, "--motion", str(mot), "--out", str(out), "--plot", str(png),
                 "--reserves", "1"]) == 0
    df = pd.read_csv(out)
    for key in ("moment", "inertial_moment", "gravity_moment", "passive_moment", "external_moment", "muscle_moment",
                "reserve_moment"):
        assert f"{Q}|{key}" in df.columns
    for m in ("flexor", "extensor"):
        for col in (f"/forceset/{m}", f"/forceset/{m}/activation", f"/forceset/{m}|tendon_force"):
            assert col in df.columns
    assert df["time"].iloc[-1] == pytest.approx(2.0)
    assert png.stat().st_size > 10_000
    assert main(["inverse", model, "--motion", str(mot), "--method", "dynamic", "--reserves", "-1"]) == 2   # bad input
    assert main(["inverse", model, "--motion", str(mot), "--method", "id", "--filter", "none",
                 "--out", str(tmp_path / "id.sto")]) == 0
    from myodyn.io.sto import read_sto
    _, names, data = read_sto(tmp_path / "id.sto")
    assert f"{Q}|moment" in names and "/forceset/flexor/activation" not in names
    ref = pd.read_csv(INV / "ID__elbow1dof.csv")
    inside = _interior(data[:, 0])
    assert np.max(np.abs(data[:, names.index(f"{Q}|moment")] - ref[f"{Q}|moment"])[inside]) < 1e-3


def test_result_api(tmp_path, elbow):
    r = myodyn.inverse(elbow, lambda t: 1.0 + 0.3 * t, times=np.linspace(0, 1, 21))
    df = r.to_dataframe()
    assert list(df.columns[:2]) == ["time", f"{Q}/value"]
    assert r.write(tmp_path / "r.csv").exists() and r.write(tmp_path / "r.sto").exists()
    fig = r.plot(tmp_path / "r.png")
    assert fig is not None and (tmp_path / "r.png").exists()
    assert "excitation = activation" in r.report.message
    assert r["elbow_flexion"][0] == pytest.approx(1.0)


def test_inverse_module_doctest():
    import doctest
    import importlib
    failed, attempted = doctest.testmod(importlib.import_module("myodyn.inverse"), verbose=False)
    assert attempted >= 3 and failed == 0

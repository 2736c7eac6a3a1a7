"""Issue 15: excitations from motion that replay it, at any sampling rate and from a natural start.

The motions are tests/reference/motions.py's (exact minimum-jerk formulas written as OpenSim .mot
files at 60 Hz, 120 Hz with times to 6 decimals, and 1 kHz). A replay is a user's: the written
excitation table simulated from the solution's first row, default tolerances, no feedback.

Measured (2026-12-25, default mesh rule: 5 ms nodes on the motion's samples where the sampling
allows; moments matched by Simpson's rule over each interval), largest replay errors at 1 kHz:
De Groote elbow_flexion 0.012 deg, the open-loop unstable elbow_reversal 0.005 deg (120 Hz: 0.13 deg;
with moments matched at the nodes these were 0.25, 2.7 and 7.4 deg); RigidTendon below 1e-3 deg. The
Millard elbow is open-loop unstable (growth rate 5.1 1/s) and its flexion replays to 1.28 deg, which the
report names as a failure with the growth rate (test below). Open (issue 15 stays open): Millard within
1 deg, and Thelen's convergence (it fails on elbow_flexion at 1 kHz after 6300 iterations, 290 s; it
converged at 120 Hz in 3389; a knife edge, strict xfail below).
"""
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import myodyn
from myodyn.cli import main
from myodyn.inverse.mesh import mesh_nodes
from myodyn.inverse.motion import Interpolate, Motion, read_motion

sys.path.insert(0, str(Path(__file__).resolve().parent / "reference"))
import motions  # noqa: E402

CP = "/jointset/elbow/elbow_flexion"


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    return motions.write_all(tmp_path_factory.mktemp("motions"))


def _elbow(name):
    return myodyn.load(f"elbow1dof_{name}")


def _user_replay(model, result):
    """Largest angle error (deg) of the written excitations simulated from the first row, as a user does."""
    t = result.time
    table = {"time": t - t[0], **{m: result[f"/forceset/{m}"] for m in model.muscle_names}}
    initial = {n: result[n][0] for n in model.states.names}
    r = myodyn.simulate(model, table, t_end=float(t[-1] - t[0]), initial=initial, output_dt=float(np.min(np.diff(t))))
    nq = len(model.coordinate_names)
    return max(math.degrees(np.max(np.abs(np.interp(t - t[0], r.time, r[n]) - result[n])))
               for n in model.states.names[:nq])


# -- the motion: rounded times, the spline between samples, the mesh -----------------------------
def test_times_rounded_by_the_file_are_one_sampling_and_a_gap_is_an_error(files, tmp_path):
    model = _elbow("DeGrooteFregly2016Muscle")
    m120 = read_motion(files[("elbow_flexion", 120)], model)        # 0.008333, 0.016667, ...: was refused
    assert m120.time.size == 181
    exact = motions.evaluate("elbow_flexion", motions.sample_times(120), degrees=False)["elbow_flexion"][0]
    assert np.max(np.abs(m120.q[:, 0] - exact)) < math.radians(0.2)     # the 6 Hz filter's own change (measured 0.07 deg)
    lines = files[("elbow_flexion", 120)].read_text().splitlines()
    start = lines.index("endheader") + 2
    gap = tmp_path / "gap.mot"
    gap.write_text("\n".join(lines[:start + 50] + lines[start + 51:]).replace("nRows=181", "nRows=180") + "\n")
    with pytest.raises(myodyn.InputError, match=r"gap\.mot: the Butterworth filter needs uniformly sampled time; the "
                                                r"step from t = 0\.408333 to 0\.425 s"):
        read_motion(gap, model)


def test_motion_between_samples_is_its_spline():
    from scipy.interpolate import make_interp_spline
    t = np.linspace(0.0, 1.0, 41)
    q = (0.5 + 0.6 * np.sin(3 * t))[:, None]
    mot = Motion(t, *Interpolate().derivatives(t, q), ("elbow_flexion",))
    s = make_interp_spline(t, q, k=5, axis=0)
    tm = np.linspace(0.0, 1.0, 333)
    at = mot.at(tm)
    # measured: 4e-16 rad, 5e-14 rad/s, 2e-11 rad/s^2 (the quintic through the samples' q, q', q'')
    np.testing.assert_allclose(at.q, s(tm), atol=1e-12)
    np.testing.assert_allclose(at.qd, s.derivative(1)(tm), atol=1e-9)
    np.testing.assert_allclose(at.qdd, s.derivative(2)(tm), atol=1e-6)
    with pytest.raises(myodyn.InputError, match="outside the motion's 0..1 s"):
        mot.at([1.2])


def test_mesh_comes_from_the_motion_and_the_muscles_not_the_sampling_rate(files):
    model = _elbow("DeGrooteFregly2016Muscle")
    for rate, step in ((1000, 0.005), (120, 1 / 120), (60, 1 / 60)):
        mot = read_motion(files[("elbow_flexion", rate)], model)
        nodes, text = mesh_nodes(model, mot)
        h = np.diff(mot.time[nodes])
        assert nodes[0] == 0 and nodes[-1] == mot.time.size - 1
        assert np.all(np.abs(h - step) < 1e-5 + 0.5 / rate), (rate, h.min(), h.max())   # 5 ms or one sample
        assert "a third of the activation time constant 15 ms" in text
    nodes, text = mesh_nodes(model, read_motion(files[("elbow_flexion", 1000)], model), mesh_interval=0.02)
    assert nodes.size == 76 and "mesh_interval given" in text
    with pytest.raises(myodyn.InputError, match="mesh_interval must be a positive number of seconds"):
        myodyn.DynamicOptimization(mesh_interval=-0.01)


# -- the solution: natural start, replay, sampling rates ------------------------------------------
def test_natural_initial_state_is_the_one_simulate_starts_from_and_the_cli_replay_holds(files, tmp_path, capsys):
    path = files[("elbow_flexion", 120)]
    out = tmp_path / "dyn.sto"
    model_file = str(myodyn.models.DIR / "elbow1dof_DeGrooteFregly2016Muscle.osim")
    assert main(["inverse", model_file, "--motion", str(path), "--method", "dynamic", "--out", str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert f"replay: myodyn simulate {model_file} --excitations {out} --initial-states {out} --t-end 1.5" in printed
    assert "natural initial state" in printed
    model = _elbow("DeGrooteFregly2016Muscle")
    from myodyn.io.sto import read_sto
    _, names, data = read_sto(out)
    row = dict(zip(names, data[0]))
    x0 = myodyn.initial.initial_state(model, {"elbow_flexion": row[f"{CP}/value"], "elbow_flexion/speed": row[f"{CP}/speed"]},
                                      excitation0=[row["/forceset/flexor"], row["/forceset/extensor"]])
    for k, n in enumerate(model.states.names):      # measured: 1e-10 (the file's 10 digits)
        assert abs(row[n] - x0[k]) < 1e-8 * max(1.0, abs(x0[k])), n
    # the user's replay, as printed: the written table as excitations and as initial states
    rep = tmp_path / "replay.csv"
    assert main(["simulate", model_file, "--excitations", str(out), "--initial-states", str(out), "--t-end", "1.5",
                 "--dt", "0.001", "--out", str(rep), "--quiet"]) == 0
    sim = pd.read_csv(rep)
    err = np.degrees(np.max(np.abs(np.interp(data[:, 0], sim["time"], sim[f"{CP}/value"]) - data[:, names.index(f"{CP}/value")])))
    assert err < 1.0                                 # measured 0.68 deg (8.3 ms nodes: one per sample)


def test_free_initial_state_is_said(files):
    model = _elbow("DeGrooteFregly2016Muscle")
    r = myodyn.inverse(model, files[("elbow_flexion", 60)], method=myodyn.DynamicOptimization(initial_state="free", replay=False),
                       progress=False)
    assert "initial state free (the optimiser's choice" in r.report.message
    assert r.report.stats["initial_state"] == "free"


def test_sampling_rates_give_the_same_excitations(files):
    model = _elbow("DeGrooteFregly2016Muscle")
    sols = {rate: myodyn.inverse(model, files[("elbow_flexion", rate)], method="dynamic", progress=False)
            for rate in (60, 120, 1000)}
    t = sols[60].time
    for rate, r in sols.items():
        assert r.report.success, (rate, r.report.message)     # replays: 0.085, 0.012, 0.0005 deg (measured)
        assert r.time.size == {60: 91, 120: 181, 1000: 1501}[rate]          # on the motion's own time points
    for m in model.muscle_names:
        e = {rate: np.interp(t, r.time, r[f"/forceset/{m}"]) for rate, r in sols.items()}
        # measured max difference after the first sample: 1 kHz vs 120 Hz 0.0034 (flexor), vs 60 Hz 0.0053,
        # 120 Hz vs 60 Hz 0.0064; extensor below 1e-7 (excitations peaking at 0.12 and 0.045)
        for a, b in ((1000, 120), (1000, 60), (120, 60)):
            assert np.max(np.abs(e[a][1:] - e[b][1:])) < 0.015, (m, a, b)
        # at t = 0 the 1 kHz solution (5 ms nodes) starts higher (flexor 0.143 against 0.097, extensor 0.045
        # against 0.010): the natural start has no force rate (a = e, fibers in equilibrium) while the
        # minimum-jerk motion starts with a jerk, and the first interval takes it up
        assert np.max(np.abs(e[1000][0] - e[60][0])) < 0.06, m


@pytest.mark.parametrize("family,muscle,motion,limit", [
    ("elbow1dof", "DeGrooteFregly2016Muscle", "elbow_flexion", 1.0),
    ("elbow1dof", "DeGrooteFregly2016Muscle", "elbow_reversal", 1.0),
    ("elbow1dof", "RigidTendonMuscle", "elbow_flexion", 1.0),
    ("elbow1dof", "RigidTendonMuscle", "elbow_reversal", 1.0),
    ("arm2dof", "DeGrooteFregly2016Muscle", "arm_reach", 2.0),
])
def test_replay_holds(files, family, muscle, motion, limit):
    model = myodyn.load(f"{family}_{muscle}")
    r = myodyn.inverse(model, files[(motion, 1000)], method="dynamic", progress=False)
    assert r.report.success, r.report.message
    err = r.report.stats["replay_max_error_deg"]
    assert err < limit
    assert abs(_user_replay(model, r) - err) < 0.05 * limit     # the report's replay is the user's
    for m in model.muscle_names:
        e = r[f"/forceset/{m}"]
        assert np.all((e >= -1e-9) & (e <= 1 + 1e-9))
        # natural start: activation = excitation at the first time
        if f"/forceset/{m}/activation" in r.names:
            assert abs(r[f"/forceset/{m}/activation"][0] - e[0]) < 1e-8


def test_an_unstable_reversal_replays_at_120_hz(files):
    """The De Groote elbow is open-loop unstable on the reversal (growth 7.2 1/s); at 120 Hz (8.3 ms nodes) it
    replays to 0.13 deg (measured; 7.4 deg with the moments matched at the nodes only)."""
    model = _elbow("DeGrooteFregly2016Muscle")
    r = myodyn.inverse(model, files[("elbow_reversal", 120)], method="dynamic", progress=False)
    assert r.report.success, r.report.message
    assert r.report.stats["replay_max_error_deg"] < 0.4


@pytest.mark.parametrize("muscle,motion,rate", [("Millard2012EquilibriumMuscle", "elbow_flexion", 1000)])
def test_an_unstable_replay_is_reported_failed_with_its_growth_rate(files, muscle, motion, rate):
    """Where the elbow is open-loop unstable the replay can drift past 1 deg (measured: Millard flexion at
    1 kHz 1.28 deg, growth 5.1 1/s): reported as failed."""
    model = _elbow(muscle)
    r = myodyn.inverse(model, files[(motion, rate)], method="dynamic", progress=False)
    assert not r.report.success
    assert r.report.stats["replay_max_error_deg"] > 1.0
    assert r.report.stats["open_loop_growth_rate"] > 1.0
    assert "the motion is open-loop unstable (growth rate up to" in r.report.message
    assert "myodyn track with this motion as its target" in r.report.message


@pytest.mark.xfail(strict=True, reason="issue 15 item 4 open: the Thelen elbow does not converge on this motion at "
                                      "the default 5 ms mesh (6300 IPOPT iterations; it did at 120 Hz, 8.3 ms, in 3389)")
def test_thelen_replay_holds(files):
    """No knife edge, not yet: IPOPT stalls at constraint violations of 1e-5..1e-4 with short steps (Thelen's
    exact activation switch at u = a and force-velocity kink at v = 0); blending them (b = 100..1e4, or the
    force-velocity kink alone at 300 or 1e3) either failed at the sharpest stage or replayed 1-20 deg off."""
    model = _elbow("Thelen2003Muscle")
    r = myodyn.inverse(model, files[("elbow_flexion", 1000)], method="dynamic", progress=False)
    assert r.report.success, r.report.message
    assert r.report.stats["replay_max_error_deg"] < 1.0


def test_a_failed_solve_is_reported_and_not_written_as_a_success(files, tmp_path, capsys):
    out = tmp_path / "dyn.csv"
    model_file = str(myodyn.models.DIR / "elbow1dof_DeGrooteFregly2016Muscle.osim")
    code = main(["inverse", model_file, "--motion", str(files[("elbow_flexion", 60)]), "--method", "dynamic",
                 "--replay-tolerance", "0.000001deg", "--out", str(out), "--quiet"])
    assert code == 1
    assert not out.exists() and (tmp_path / "dyn.failed.csv").exists()
    assert "FAILED" in capsys.readouterr().out

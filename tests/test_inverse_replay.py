"""Issue 15: excitations from motion that replay it, at any sampling rate and from a natural start.

The motions are tests/reference/motions.py's (exact minimum-jerk formulas written as OpenSim .mot
files at 60 Hz, 120 Hz with times to 6 decimals, and 1 kHz). A replay is a user's: the written
excitation table simulated from the solution's first row, default tolerances, no feedback.

Measured (2026-12-25, default mesh rule: 5 ms nodes on the motion's samples where the sampling
allows), largest replay errors: elbow_flexion at 1 kHz, De Groote 0.25 deg, Thelen 0.27 deg, Millard
0.51 deg (2.7 before its excitations came from the exact activation dynamics along the solution: the
continuation's blend at b = 1e4 left them ~1e-4 off); at 120 Hz (8.3 ms nodes) De Groote 0.68 deg;
arm_reach (arm2dof De Groote) 0.0076 deg. The De Groote and Millard elbows are open-loop unstable at low
activation (growth rates 4.9-7.2 1/s): De Groote's 30 -> 100 -> 50 deg reversal replays to 2.7 deg at
1 kHz and 7.4 deg at 120 Hz, Millard's to 2.9 deg, which the report names as a failure with the growth
rate (test below). Open (issue 15 stays open): those replays within 1 deg (Millard at 120 Hz: 16 deg),
and Thelen's convergence on every mesh (it converges at 5 ms, not at 12 or 20 ms on elbow_flexion; not
on elbow_reversal at 5 ms).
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
        assert r.report.success or rate == 60, (rate, r.report.message)
        assert r.time.size == {60: 91, 120: 181, 1000: 1501}[rate]          # on the motion's own time points
    for m in model.muscle_names:
        e = {rate: np.interp(t, r.time, r[f"/forceset/{m}"]) for rate, r in sols.items()}
        # measured max difference: 1 kHz vs 120 Hz 0.014 (flexor) and 0.0081 (extensor), vs 60 Hz 0.0081 and
        # 0.0026 (excitations peaking at 0.12 and 0.022)
        assert np.max(np.abs(e[1000] - e[120])) < 0.03, m
        assert np.max(np.abs(e[1000] - e[60])) < 0.02, m


@pytest.mark.parametrize("family,muscle,motion,limit", [
    ("elbow1dof", "DeGrooteFregly2016Muscle", "elbow_flexion", 1.0),
    ("elbow1dof", "Thelen2003Muscle", "elbow_flexion", 1.0),
    ("elbow1dof", "Millard2012EquilibriumMuscle", "elbow_flexion", 1.0),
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


@pytest.mark.parametrize("muscle,motion,rate", [("DeGrooteFregly2016Muscle", "elbow_reversal", 120),
                                                ("Millard2012EquilibriumMuscle", "elbow_reversal", 1000)])
def test_an_unstable_replay_is_reported_failed_with_its_growth_rate(files, muscle, motion, rate):
    """Where the elbow is open-loop unstable the replay drifts past 1 deg (measured: De Groote reversal at
    120 Hz 7.4 deg, growth 7.2 1/s; Millard reversal at 1 kHz 2.9 deg, growth 5.0 1/s): reported as failed."""
    model = _elbow(muscle)
    r = myodyn.inverse(model, files[(motion, rate)], method="dynamic", progress=False)
    assert not r.report.success
    assert r.report.stats["replay_max_error_deg"] > 1.0
    assert r.report.stats["open_loop_growth_rate"] > 1.0
    assert "the motion is open-loop unstable (growth rate up to" in r.report.message
    assert "myodyn track with this motion as its target" in r.report.message


@pytest.mark.xfail(strict=True, reason="issue 15 item 4 open: on this motion the Thelen elbow converges at the default "
                                      "5 ms mesh (224 iterations) but not at 12 or 20 ms (3000+ iterations)")
def test_thelen_converges_on_neighbouring_meshes(files):
    """No knife edge, not yet: a 15 ms mesh took 3758 IPOPT iterations where 16.7 ms took 109 on a motion
    starting at rest 0.1 s later; the excitation-rate term fixed that one, not this one at 12 ms."""
    model = _elbow("Thelen2003Muscle")
    r = myodyn.inverse(model, files[("elbow_flexion", 1000)], method=myodyn.DynamicOptimization(mesh_interval=0.012),
                       progress=False)
    assert r.report.success, r.report.message


def test_a_failed_solve_is_reported_and_not_written_as_a_success(files, tmp_path, capsys):
    out = tmp_path / "dyn.csv"
    model_file = str(myodyn.models.DIR / "elbow1dof_DeGrooteFregly2016Muscle.osim")
    code = main(["inverse", model_file, "--motion", str(files[("elbow_flexion", 60)]), "--method", "dynamic",
                 "--replay-tolerance", "0.000001deg", "--out", str(out), "--quiet"])
    assert code == 1
    assert not out.exists() and (tmp_path / "dyn.failed.csv").exists()
    assert "FAILED" in capsys.readouterr().out


def test_an_unstable_replay_offers_a_closed_loop_check_that_holds(files, tmp_path, capsys):
    """Where the open-loop replay drifts (De Groote reversal at 120 Hz: 7.4 deg), the CLI prints the closed-loop
    check: tracking the motion from the found excitations (``myodyn track --guess``). Measured: 12 IPOPT
    iterations (14 from tracking's own guess), tracking error max 0.31 deg, its replay 0.04 deg from it."""
    import json
    import shlex

    model_file = str(myodyn.models.DIR / "elbow1dof_DeGrooteFregly2016Muscle.osim")
    out = tmp_path / "dyn.csv"
    code = main(["inverse", model_file, "--motion", str(files[("elbow_reversal", 120)]), "--method", "dynamic",
                 "--out", str(out), "--quiet"])
    assert code == 1
    line = [s for s in capsys.readouterr().out.splitlines() if s.startswith("closed-loop check")]
    assert len(line) == 1
    args = shlex.split(line[0].split(": myodyn ", 1)[1])
    assert args[:2] == ["track", model_file] and f"--guess {tmp_path / 'dyn.failed.csv'}" in line[0]
    report = tmp_path / "track.json"
    assert main(args + ["--out", str(tmp_path / "track.csv"), "--report", str(report), "--quiet"]) == 0
    stats = json.loads(report.read_text())
    flat = {**stats, **stats.get("stats", {})}
    assert flat["max_error_deg"] < 1.0 and flat["replay_max_error_deg"] < 0.2


def test_a_guess_table_without_the_states_is_refused(files, tmp_path):
    from myodyn.errors import InputError
    from myodyn.tracking import TrackingProblem, read_target

    model = _elbow("DeGrooteFregly2016Muscle")
    bad = tmp_path / "exc.csv"
    bad.write_text("time,flexor,extensor\n0,0.1,0.1\n1.5,0.2,0.1\n")
    problem = TrackingProblem(target=read_target(files[("elbow_flexion", 60)]), mesh=20)
    with pytest.raises(InputError, match=r"exc\.csv: a guess table needs every state and excitation column .*missing "
                                         r"/jointset/elbow/elbow_flexion/value"):
        myodyn.track(model, problem, guess=str(bad), progress=False)

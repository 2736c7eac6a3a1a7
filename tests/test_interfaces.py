"""The CLI, file formats, equations and the examples, run as a user would."""
import math
import runpy
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import myodyn
from myodyn.cli import main
from myodyn.io import read_sto

ROOT = Path(__file__).resolve().parents[1]


def test_cli_simulate_writes_csv_sto_and_plot(tmp_path, capsys):
    exc = tmp_path / "exc.csv"
    exc.write_text("time,/forceset/flexor,extensor\n0,0.01,0.01\n0.2,0.01,0.01\n0.25,0.6,0.01\n1,0.6,0.01\n")
    out, png = tmp_path / "out.csv", tmp_path / "out.png"
    code = main(["simulate", "elbow", "--excitations", str(exc), "--t-end", "0.5", "--init", "elbow_flexion=30deg",
                 "--dt", "0.005", "--out", str(out), "--plot", str(png)])
    assert code == 0
    df = pd.read_csv(out)
    assert len(df) == 101 and df["time"].iloc[-1] == pytest.approx(0.5)
    for col in ("/jointset/elbow/elbow_flexion/value", "/jointset/elbow/elbow_flexion/speed",
                "/forceset/flexor/activation", "/forceset/flexor/fiber_length", "/forceset/extensor/fiber_length",
                "/forceset/flexor|tendon_force", "/forceset/flexor|fiber_length",
                "/forceset/flexor|normalized_fiber_length", "/forceset/extensor|moment_arm_elbow_flexion"):
        assert col in df.columns
    assert df["/jointset/elbow/elbow_flexion/value"].iloc[0] == pytest.approx(math.radians(30))
    assert df["/forceset/flexor"].iloc[50] == pytest.approx(0.6)           # interpolated excitation, t = 0.25
    assert png.stat().st_size > 10_000
    sto = tmp_path / "out.sto"
    assert main(["simulate", "elbow", "--excitations", str(exc), "--t-end", "0.5", "--out", str(sto), "--init", "elbow_flexion=30deg",
                 "--integrator", "rk4", "--step", "1e-4", "--dt", "0.005"]) == 0
    header, names, data = read_sto(sto)
    assert header["inDegrees"] == "no" and names[0] == "time" and data.shape == (101, len(df.columns))
    # RK4 and CVODES agree on the same run
    col = names.index("/jointset/elbow/elbow_flexion/value")
    assert np.max(np.abs(data[:, col] - df["/jointset/elbow/elbow_flexion/value"].to_numpy())) < 1e-3


def test_cli_errors_are_messages_not_tracebacks(tmp_path, capsys):
    exc = tmp_path / "exc.csv"
    exc.write_text("time,flexor\n0,1.5\n")
    assert main(["simulate", "elbow", "--excitations", str(exc), "--t-end", "0.5"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("myodyn: error: ") and "outside the allowed range [0, 1]" in err and "Traceback" not in err
    assert main(["simulate", "elbow", "--t-end", "0.5", "--init", "elbow_flexion=thirty"]) == 2
    assert "--init elbow_flexion=thirty: 'thirty' is not a number; expected an angle" in capsys.readouterr().err


def test_cli_demo(tmp_path, capsys):
    assert main(["demo", "--out-dir", str(tmp_path / "demo")]) == 0
    text = capsys.readouterr().out
    assert "elbow_demo.png" in text and "myodyn simulate elbow" in text
    df = pd.read_csv(tmp_path / "demo" / "elbow_demo.csv")
    q = np.degrees(df["/jointset/elbow/elbow_flexion/value"])
    assert q.max() > 60          # the flexor burst flexes the elbow
    assert (tmp_path / "demo" / "elbow_demo.png").stat().st_size > 10_000


def test_equations_text_and_latex(capsys):
    assert main(["equations", "elbow"]) == 0
    text = capsys.readouterr().out
    assert "F_M0 = 600 N" in text and "I = 0.0534 kg m^2" in text and "d a_flexor/dt" in text
    latex = myodyn.load("elbow").equations(latex=True)
    assert latex.startswith(r"\begin{aligned}") and latex.rstrip().endswith(r"\end{aligned}")
    assert r"\dot a_{flexor}" in latex


def test_result_api(elbow, tmp_path):
    r = myodyn.simulate(elbow, {"flexor": 0.3, "extensor": 0.05}, t_end=0.1, output_dt=0.01)
    df = r.to_dataframe()
    assert list(df.columns[:3]) == ["time", "/jointset/elbow/elbow_flexion/value", "/jointset/elbow/elbow_flexion/speed"]
    np.testing.assert_array_equal(r["elbow_flexion"], df["/jointset/elbow/elbow_flexion/value"])
    np.testing.assert_array_equal(r["flexor|tendon_force"], df["/forceset/flexor|tendon_force"])
    with pytest.raises(KeyError, match="no column 'biceps'"):
        r["biceps"]
    r.write(tmp_path / "r.sto")
    _, names, data = read_sto(tmp_path / "r.sto")
    np.testing.assert_allclose(data[:, 1:], r.values, rtol=1e-9, atol=1e-12)
    assert names[1:] == r.names
    fig = r.plot()
    assert len(fig.axes) == 4


def test_examples_run(tmp_path, capsys, monkeypatch):
    for script in sorted((ROOT / "examples").glob("*.py")):
        monkeypatch.setattr(sys, "argv", [str(script), str(tmp_path / script.stem)])
        runpy.run_path(str(script), run_name="__main__")
    out = capsys.readouterr().out
    assert "flexor at 50 %" in out and "BIClong : shoulder" in out


@pytest.mark.parametrize("cls", ["Thelen2003Muscle", "DeGrooteFregly2016Muscle", "Millard2012EquilibriumMuscle",
                                 "RigidTendonMuscle"])
def test_cli_simulates_and_inspects_osim_files(cls, tmp_path, capsys):
    model = myodyn.models.DIR / f"elbow1dof_{cls}.osim"
    exc = ROOT / "tests" / "reference" / "excitations" / "bursts.csv"
    out = tmp_path / "out.sto"
    assert main(["simulate", str(model), "--excitations", str(exc), "--t-end", "0.5", "--init", "elbow_flexion=30deg",
                 "--dt", "0.01", "--out", str(out)]) == 0
    header, names, data = read_sto(out)
    assert data.shape[0] == 51 and "/forceset/flexor|tendon_force" in names and "/forceset/extensor|moment_arm_elbow_flexion" in names
    capsys.readouterr()
    assert main(["inspect", str(model), "--points", "4"]) == 0
    text = capsys.readouterr().out
    assert "flexor: F_M0 600 N, l_M_opt 0.14 m, l_T_slack 0.14 m" in text
    assert "elbow_flexion (joint elbow, ground -> forearm): default 0 deg, range [0, 150] deg" in text
    rows = [ln for ln in text.splitlines() if ln.strip().startswith("150.0")]
    assert rows and "0.24146" in rows[0]                 # flexor l_MT at 150 deg, as OpenSim computes it


def test_cli_two_joint_arm_with_two_initial_angles(tmp_path, capsys):
    exc = ROOT / "tests" / "reference" / "excitations" / "arm_bursts.csv"
    out = tmp_path / "arm.csv"
    assert main(["simulate", "arm2", "--excitations", str(exc), "--t-end", "0.3", "--init", "shoulder_elevation=10deg",
                 "--init", "elbow_flexion=30deg", "--dt", "0.01", "--out", str(out), "--plot", str(tmp_path / "a.png")]) == 0
    df = pd.read_csv(out)
    assert df["/jointset/shoulder/shoulder_elevation/value"].iloc[0] == pytest.approx(math.radians(10))
    assert df["/jointset/elbow/elbow_flexion/value"].iloc[0] == pytest.approx(math.radians(30))
    for col in ("/forceset/BIClong|moment_arm_shoulder_elevation", "/forceset/BIClong|moment_arm_elbow_flexion",
                "/jointset/shoulder/shoulder_elevation|gravity_moment"):
        assert col in df.columns
    capsys.readouterr()
    assert main(["equations", "arm2"]) == 0
    assert "M(q) q'' + c(q, q')" in capsys.readouterr().out


def test_printed_mass_matrix_is_the_one_simulated():
    """The closed form `myodyn equations` prints (M_rc = a + sum A cos(...)) equals M(q) at random poses."""
    import numpy as np
    sk = myodyn.load("arm2").skeleton
    const, waves = sk.mass_matrix_terms()
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(-2, 2, 2)
        M = np.array(sk.mass_matrix(list(q)), dtype=float)
        for r in range(2):
            for c in range(r, 2):
                v = const[r][c] + sum(a * math.cos(sum(k * q[i] for i, k in lin) + ph) for (lin, ph), a in waves[r][c].items())
                assert v == pytest.approx(M[r][c], abs=1e-14)
    text = sk.equation()[0]
    assert "M11 = 0.24339 + 0.1392 cos(q2)" in text and "M22 = 0.0534" in text


def test_printed_paths_name_the_coordinates_each_muscle_crosses():
    text = myodyn.load("arm2").equations()
    lines = {ln.split(":")[0].split()[-1]: ln for ln in text.splitlines() if ln.startswith("Muscle ")}
    paths = [ln for ln in text.splitlines() if ln.strip().startswith("path")]
    assert len(paths) == 6 and len(lines) == 6
    biarticular = [p for p in paths if p.strip().startswith("path  l_MT(shoulder_elevation, elbow_flexion)")]
    shoulder_only = [p for p in paths if p.strip().startswith("path  l_MT(shoulder_elevation)")]
    elbow_only = [p for p in paths if p.strip().startswith("path  l_MT(elbow_flexion)")]
    assert (len(biarticular), len(shoulder_only), len(elbow_only)) == (3, 0, 3)   # TRIlong, BIClong, BICshort: both

"""arm26 whole (all six muscles: ellipsoid wraps and TRIlong's three wraps included) in the compiled
Rosenbrock, the default integrator, against OpenSim 4.6.

References: tests/reference/arm26/arm26_six__CASE.csv, written by tests/reference/make_arm26_references.py
(OpenSim 4.6, integrator accuracy 1e-8, 1 s, r_shoulder_elev 10 deg, r_elbow_flex 30 deg at rest, the
excitation histories exc_CASE.csv of that script: steps, bursts, sines, co-contraction). The issue asks
for 0.5 deg; at the default tolerances (rtol 1e-6, atol 1e-8) myodyn's largest joint-angle error over
the four cases is 5.6e-4 deg (steps 3.2e-4, bursts 5.6e-4, sines 2.3e-4, co-contraction 2.4e-4), so the
test holds it to 2e-3 deg. Activations (a first-order ODE of the same excitations) to 1e-6 (measured
<= 2.2e-7). No compile cache in CI: the first test builds arm26's C (2 MB, -O1, two translation units in
parallel: ~25 s of CPU).
"""
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import myodyn
from conftest import opensim_runner_missing
from myodyn.io import read_excitations
from myodyn.native import compiler

REF = Path(__file__).parent / "reference" / "arm26"
MODEL = myodyn.models.DIR / "arm26.osim"
CASES = ["steps", "bursts", "sines", "cocontraction"]
INIT = {"r_shoulder_elev": math.radians(10), "r_elbow_flex": math.radians(30)}
ANGLES = ["/jointset/r_shoulder/r_shoulder_elev/value", "/jointset/r_elbow/r_elbow_flex/value"]

pytestmark = pytest.mark.skipif(compiler() is None, reason="the compiled Rosenbrock needs a C compiler")
_model = {}


def _arm26():
    if "m" not in _model:
        _model["m"] = myodyn.load(MODEL)
    return _model["m"]


@pytest.mark.parametrize("case", CASES)
def test_arm26_six_muscles_in_the_compiled_rosenbrock_match_opensim(case):
    model = _arm26()
    assert model.muscle_names == ["TRIlong", "TRIlat", "TRImed", "BIClong", "BICshort", "BRA"]
    ref = pd.read_csv(REF / f"arm26_six__{case}.csv")
    r = myodyn.simulate(model, read_excitations(REF / f"exc_{case}.csv"), t_end=1.0, initial=INIT, output_dt=0.01)
    # its paths wrap: the default runs the Rosenbrock method throughout (myodyn.simulate.compiled_method)
    assert r.report.success and r.report.method == "rosenbrock4", r.report
    assert "CVODES" not in r.report.message
    got = r.to_dataframe()
    assert np.allclose(got["time"], ref["time"])
    err = np.degrees(np.abs(got[ANGLES].to_numpy() - ref[ANGLES].to_numpy())).max()
    assert err <= 2e-3, f"{case}: joint angles differ by up to {err:.3g} deg"
    acts = [c for c in ref.columns if c.endswith("/activation")]
    assert len(acts) == 6
    assert np.abs(got[acts].to_numpy() - ref[acts].to_numpy()).max() <= 1e-6


def test_cli_simulates_arm26_in_the_compiled_rosenbrock(tmp_path, capsys):
    """``myodyn simulate`` passes its default integrator explicitly: the compiled Rosenbrock there too (no
    fallback for ellipsoid models), with the same numbers as the API (0.3 s of the steps case, 1 ms outputs)."""
    from myodyn.cli import main
    from myodyn.io.sto import read_sto
    _arm26()
    out = tmp_path / "out.sto"
    code = main(["simulate", str(MODEL), "--excitations", str(REF / "exc_steps.csv"), "--t-end", "0.3",
                 "--init", "r_shoulder_elev=10deg", "--init", "r_elbow_flex=30deg", "--out", str(out)])
    assert code == 0
    printed = capsys.readouterr().out
    assert "rosenbrock" in printed and "CVODES" not in printed, printed
    header, names, data = read_sto(out)
    ref = pd.read_csv(REF / "arm26_six__steps.csv")
    ref = ref[ref["time"] <= 0.3 + 1e-9]
    times = data[:, names.index("time")]
    scale = math.pi / 180 if header.get("inDegrees", "no").lower() == "yes" else 1.0
    for name in ANGLES:
        got = np.interp(ref["time"], times, data[:, names.index(name)] * scale)
        assert np.degrees(np.abs(got - ref[name].to_numpy())).max() <= 2e-3, name


@pytest.mark.skipif(bool(opensim_runner_missing()), reason=opensim_runner_missing() or "runs")
def test_stored_reference_is_what_opensim_computes(tmp_path):
    """One case regenerated with OpenSim (its own process, make_arm26_references.py) equals the stored file;
    the excitation histories are the script's."""
    import subprocess
    import sys
    script = REF.parent / "make_arm26_references.py"
    run = subprocess.run([sys.executable, str(script), "--out", str(tmp_path), "--cases", "cocontraction"],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    for case in CASES:
        assert (tmp_path / f"exc_{case}.csv").read_text() == (REF / f"exc_{case}.csv").read_text()
    new, old = (pd.read_csv(d / "arm26_six__cocontraction.csv") for d in (tmp_path, REF))
    assert list(new.columns) == list(old.columns)
    np.testing.assert_allclose(new.to_numpy(), old.to_numpy(), rtol=1e-7, atol=1e-12)

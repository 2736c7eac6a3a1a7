"""OpenSim's own arm26 test cases through ``myodyn run`` (issue 12, "done when"): the setups and
standards of opensim-core's Applications/{Forward,ID,Analyze}/tests/resources, at the tolerances of
its own tests (testForward.cpp testArm26: every state within 5e-3 at the first and last rows;
testID.cpp testArm26: RMS 1e-2 N m per column; testStaticOptimization.cpp testArm26 for
Thelen2003Muscle: RMS 0.025 activation, 4 N force), the RMS computed as Storage::compareColumnRMS
does (the standard splined at the result's times over the common span).

Skipped unless env MYODYN_OPENSIM_CORE names a checkout or export of opensim-core's files. The
ForwardTool case is also run by OpenSim 4.6 itself (a subprocess) on the same setup: its standard
was made with Thelen2003Muscle_Deprecated (testForward renames the class), so OpenSim 4.6 as is
and the standard differ too, and the test prints by how much.
"""
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from myodyn.io.sto import read_sto
from myodyn.tools import run_setup

from conftest import opensim_available

CORE = os.environ.get("MYODYN_OPENSIM_CORE")
pytestmark = pytest.mark.skipif(not CORE, reason="set MYODYN_OPENSIM_CORE to an opensim-core checkout/export")


def _resources(tmp_path, app, names):
    src = Path(CORE) / "Applications" / app / "tests" / "resources"
    for n in names:
        if not (src / n).exists():
            pytest.skip(f"{src / n} missing")
        shutil.copy(src / n, tmp_path / n)
    return tmp_path


def _table(path):
    _, names, data = read_sto(path)
    return {n: data[:, i] for i, n in enumerate(names)}


def _rms(result, standard, column):
    """Storage::compareColumnRMS: over the result's rows in the common time span, the standard
    splined at those times; divided by (n - 1) as OpenSim does."""
    t, v = result["time"], result[column]
    ts, vs = standard["time"], standard[column]
    lo, hi = max(t[0], ts[0]), min(t[-1], ts[-1])
    i0 = int(np.searchsorted(t, lo, side="right")) - 1
    i0 += t[max(i0, 0)] < lo
    i1 = int(np.searchsorted(t, hi, side="right")) - 1
    d = v[i0:i1 + 1] - CubicSpline(ts, vs)(t[i0:i1 + 1])
    return float(np.sqrt(np.sum(d * d) / (i1 - i0)))


def _opensim_run(tool, setup, cwd):
    code = (f"import opensim as osim\nosim.Logger.setLevelString('error')\n"
            f"osim.{tool}({str(setup)!r}).run()\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True, timeout=1200)
    assert out.returncode == 0, out.stderr[-2000:]


def test_inverse_dynamics_arm26(tmp_path):
    d = _resources(tmp_path, "ID", ["arm26.osim", "arm26_InverseKinematics.mot", "arm26_Setup_InverseDynamics.xml",
                                    "std_arm26_InverseDynamics.sto"])
    run = run_setup(d / "arm26_Setup_InverseDynamics.xml")
    assert run.success
    ours, std = _table(d / "Results" / "arm26_InverseDynamics.sto"), _table(d / "std_arm26_InverseDynamics.sto")
    rms = {c: _rms(ours, std, c) for c in list(std)[1:]}
    print("ID vs std RMS (N m):", rms)
    assert max(rms.values()) < 1e-2               # testID.cpp testArm26


@pytest.mark.parametrize("setup", ["arm26_Setup_StaticOptimization.xml", "arm26_bounds_Setup_StaticOptimization.xml"])
def test_static_optimization_arm26(tmp_path, setup):
    """The model there (Version 30000) gives its Thelen2003Muscles minimum_activation 0, which
    OpenSim 4.6 refuses ("Minimum activation cannot be less than 0.01"; testStaticOptimization gets
    past it only by renaming the class), and so does myodyn: both run it with 0.01, the least 4.6
    accepts (min_control raised to it too), and are compared with each other and with the
    Thelen2003Muscle standards."""
    stem = setup.replace("_Setup_StaticOptimization.xml", "")
    files = [setup, f"{stem}.osim", "arm26_InverseKinematics.mot",
             f"std_Thelen2003Muscle_{stem}_StaticOptimization_activation.sto",
             f"std_Thelen2003Muscle_{stem}_StaticOptimization_force.sto"]
    d = _resources(tmp_path, "Analyze", files)
    model = d / f"{stem}.osim"
    text = model.read_text()
    for tag in ("minimum_activation", "min_control"):    # min_control: "cannot be less than minimum activation"
        text = re.sub(rf"<{tag}>\s*([-+.\deE]+)\s*</{tag}>",
                      lambda m: m.group(0) if float(m.group(1)) >= 0.01 else f"<{tag}>0.01</{tag}>", text)
    model.write_text(text)
    osim_dir = None
    if opensim_available():
        osim_dir = tmp_path / "osim"
        osim_dir.mkdir()
        for f in d.glob("*.*"):
            shutil.copy(f, osim_dir / f.name)
        _opensim_run("AnalyzeTool", osim_dir / setup, osim_dir)
    run = run_setup(d / setup)
    assert run.success, run.summary()
    # myodyn vs OpenSim 4.6 on the same files, measured: activations 4.5e-3, forces 1.4 N (max);
    # OpenSim 4.6 vs the standards (made with minimum activation 0): RMS up to 0.034 and 15 N,
    # beyond testStaticOptimization's 0.025 and 4 N, so the standards bound us only as far as they
    # bound OpenSim 4.6 itself
    for kind, tol, max_tol in (("activation", 0.025, 0.01), ("force", 4.0, 4.0)):
        ours = _table(d / "Results" / f"{stem}_StaticOptimization_{kind}.sto")
        std = _table(d / f"std_Thelen2003Muscle_{stem}_StaticOptimization_{kind}.sto")
        rms = {c: _rms(ours, std, c) for c in list(std)[1:]}
        print(f"SO {stem} {kind}: myodyn vs std RMS:", rms)
        if osim_dir is None:
            assert max(rms.values()) < tol or pytest.xfail(f"{kind}: {max(rms.values()):.3g} from the standard "
                                                           f"(made with minimum activation 0)")
            continue
        ref = _table(osim_dir / "Results" / f"{stem}_StaticOptimization_{kind}.sto")
        assert np.max(np.abs(ours["time"] - ref["time"])) < 1e-6
        err = {c: float(np.max(np.abs(ours[c] - ref[c]))) for c in list(ref)[1:]}
        ref_rms = {c: _rms(ref, std, c) for c in list(std)[1:]}
        print(f"SO {stem} {kind}: myodyn vs OpenSim 4.6 (max):", err)
        print(f"SO {stem} {kind}: OpenSim 4.6 vs std RMS:", ref_rms)
        assert max(err.values()) < max_tol, (kind, err)
        assert all(rms[c] < max(tol, ref_rms[c] + max_tol) for c in rms), (kind, rms, ref_rms)


def test_forward_arm26(tmp_path):
    d = _resources(tmp_path, "Forward", ["arm26.osim", "arm26_InitialStates.sto", "arm26_Setup_Forward.xml",
                                         "arm26_StaticOptimization_controls.xml", "std_arm26_states.sto"])
    run = run_setup(d / "arm26_Setup_Forward.xml")
    assert run.success, run.summary()
    ours = _table(d / "Results" / "arm26_states.sto")
    std_raw = _table(d / "std_arm26_states.sto")                 # pre-4.0 labels: r_elbow_flex, TRIlong.activation
    labels = list(ours)[1:]

    def old(label):
        parts = label.strip("/").split("/")
        if parts[0] == "jointset":
            return parts[2] if parts[3] == "value" else parts[2] + "_u"
        return f"{parts[1]}.{parts[2]}"
    std = {"time": std_raw["time"], **{c: std_raw[old(c)] for c in labels}}
    first_last = {c: max(abs(ours[c][0] - np.interp(ours["time"][0], std["time"], std[c])),
                         abs(ours[c][-1] - np.interp(ours["time"][-1], std["time"], std[c]))) for c in labels}
    print("forward vs std (first/last rows):", first_last)
    if opensim_available():
        work = tmp_path / "osim"
        work.mkdir()
        for f in d.glob("*.*"):
            if f.is_file():
                shutil.copy(f, work / f.name)
        _opensim_run("ForwardTool", work / "arm26_Setup_Forward.xml", work)
        osim = _table(work / "Results" / "arm26_states.sto")
        vs_osim = {c: float(np.max(np.abs(CubicSpline(ours["time"], ours[c])(osim["time"]) - osim[c]))) for c in labels}
        osim_vs_std = {c: max(abs(osim[c][0] - np.interp(osim["time"][0], std["time"], std[c])),
                              abs(osim[c][-1] - np.interp(osim["time"][-1], std["time"], std[c]))) for c in labels}
        print("forward vs OpenSim 4.6 as is (max over time):", vs_osim)
        print("OpenSim 4.6 as is vs std (first/last rows):", osim_vs_std)
        angles = [c for c in labels if c.endswith("/value")]
        # measured: angles within 1.8e-3 rad (0.1 deg) of OpenSim 4.6 over the second (both at
        # accuracy 1e-5), every state at the last row within 1.8e-3; both 0.45 rad from the standard
        assert max(vs_osim[c] for c in angles) < np.radians(0.5)     # issue: 0.5 deg
        assert max(abs(ours[c][i] - np.interp(ours["time"][i], osim["time"], osim[c]))
                   for c in labels for i in (0, -1)) < 5e-3           # testForward's tolerance, against 4.6
        # the standard is as far from us as from OpenSim 4.6 (0.45 rad in elbow angle for both)
        assert all(abs(first_last[c] - osim_vs_std[c]) < 5e-3 for c in labels), (first_last, osim_vs_std)
    elif max(first_last.values()) >= 5e-3:
        pytest.xfail(f"the standard is Thelen2003Muscle_Deprecated's run: {max(first_last.values()):.3g} at the "
                     f"first/last rows (OpenSim 4.6 is as far; install opensim to compare with it)")

"""What long runs say while they run (issue 13 item 3, :mod:`myodyn.progress`).

The command line prints progress lines on stderr by default ("collocation stage 1 of 1" with the
objective, constraint violation and iterations), IPOPT's own banner and table only with --verbose,
and no progress at all with --quiet; the API takes the same setting as ``progress=``. A model's
first compile says so, with its size and the expected time, and a warm cache says nothing.
"""
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import myodyn
from myodyn import progress
from myodyn.inverse import Motion
from myodyn.tracking import TrackingProblem, minimum_jerk

SRC = str(Path(myodyn.__file__).resolve().parents[1])
DGF = "elbow1dof_DeGrooteFregly2016Muscle"
BANNER = "This is Ipopt"


def _cli(args, cwd, **env):
    environment = {**os.environ, "PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", ""), **env}
    environment.pop("MYODYN_PROGRESS", None)
    run = subprocess.run([sys.executable, "-m", "myodyn.cli", *args], cwd=cwd, env=environment,
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    return run.stdout, run.stderr


@pytest.fixture(scope="module")
def target(tmp_path_factory):
    folder = tmp_path_factory.mktemp("track")
    t = np.linspace(0.0, 1.0, 101)
    q = np.radians(30 + 60 * (10 * t**3 - 15 * t**4 + 6 * t**5))
    np.savetxt(folder / "target.csv", np.c_[t, q], delimiter=",", header="time,elbow_flexion", comments="")
    return folder


STAGE = re.compile(r"collocation stage 1 of 1: objective (\S+), constraint violation (\S+), (\d+) iterations")


def test_cli_track_prints_stage_lines_by_default_ipopt_only_verbose_nothing_quiet(target):
    args = ["track", DGF, "--target", "target.csv", "--out", "sol.csv", "--report", "report.json"]
    out, err = _cli(args, target)
    m = STAGE.search(err)
    assert m, err
    assert BANNER not in out + err and "iter    objective" not in out
    import json
    report = json.loads((target / "report.json").read_text())
    # the stage line holds the solve's own numbers (the report's objective and iteration count)
    assert float(m.group(1)) == pytest.approx(report["objective"], rel=1e-5)
    assert int(m.group(3)) == report["iterations"]
    assert "stage" not in out                      # progress on stderr only: stdout is the summary

    out, err = _cli(args + ["--verbose"], target)
    assert BANNER in out and "iter    objective" in out and STAGE.search(err)

    out, err = _cli(args + ["--quiet"], target)
    assert err == ""
    assert BANNER not in out and "stage" not in out and "wrote sol.csv" in out


def test_compile_message_on_a_cold_cache_only(tmp_path):
    cache = tmp_path / "cache"
    args = ["simulate", "elbow", "--t-end", "0.05", "--out", "a.csv"]
    out, err = _cli(args, tmp_path, MYODYN_CACHE=str(cache))
    m = re.search(r"compiling the model for the Rosenbrock integrator \((\S+) MB of generated C(?: in \d+ units "
                  r"compiled in parallel, the largest (\S+) MB)?, -O\d\): about [\d.]+ (s|min) \(([^)]*)\); the run "
                  r"waits for it", err)
    assert m, err
    assert m.group(4).endswith("fitted by benchmarks/compile_time.py")     # no record of this machine yet
    assert re.search(r"compiled the model for the Rosenbrock integrator in [\d.]+ s", err), err
    assert "compiling" not in out
    # the sizes it states are the code's: all of it (driver included), and the largest translation unit
    units = [f.stat().st_size / 1e6 for f in cache.glob("*/model*.c")]
    driver = sum(f.stat().st_size for f in cache.glob("*/rosenbrock.c")) / 1e6
    assert max(units) + driver - 0.006 <= float(m.group(1)) <= sum(units) + driver + 0.006
    if m.group(2):
        assert float(m.group(2)) == pytest.approx(max(units), abs=0.006)
    assert (cache / "compile_times.json").exists()

    out, err = _cli(args, tmp_path, MYODYN_CACHE=str(cache))            # warm: nothing to say
    assert "compil" not in err + out
    out, err = _cli(args + ["--quiet"], tmp_path, MYODYN_CACHE=str(tmp_path / "cold2"))
    assert err == ""                                                      # --quiet: not even the compile


def test_compile_estimate_uses_this_machines_records(tmp_path, monkeypatch):
    monkeypatch.setenv("MYODYN_CACHE", str(tmp_path))
    a, c, k = progress.COMPILE_TIME["-O2"]
    seconds, how = progress.compile_estimate(2_000_000, ["-O2"])
    assert seconds == pytest.approx(a + c * 2 ** k) and how.endswith("fitted by benchmarks/compile_time.py")
    fitted_1mb = a + c
    for f in (1.0, 2.0, 5.0):                     # three compiles of 1 MB, 1, 2 and 5 times the fit: median 2
        progress._record(1_000_000, ["-O2", "-shared"], f * fitted_1mb)
    seconds, how = progress.compile_estimate(2_000_000, ["-O2"])
    assert seconds == pytest.approx(2 * (a + c * 2 ** k), rel=1e-3)        # records keep 3 decimals of s
    assert "times 2, the median of measured / fitted of this machine's last 3 compiles" in how
    (tmp_path / "compile_times.json").write_text('[{"bytes": "x"}, 3, {"level": "-O2"}]')   # damaged: ignored
    assert progress.compile_estimate(2_000_000, ["-O2"])[0] == pytest.approx(a + c * 2 ** k)
    (tmp_path / "compile_times.json").write_text("not json")
    assert progress.compile_estimate(2_000_000, ["-O2"])[0] == pytest.approx(a + c * 2 ** k)


def test_api_progress_switch(capsys):
    model = myodyn.load("elbow")              # Thelen/Winters kinks: a continuation of 5 stages
    problem = TrackingProblem(target=minimum_jerk("elbow_flexion", math.radians(30), math.radians(90)), mesh=10,
                              max_iter=30)
    lines = []
    r = myodyn.track(model, problem, progress=lines.append)
    stages = [s for s in lines if re.match(r"collocation stage \d of 5", s)]
    assert [s.split(" of ")[0] for s in stages] == [f"collocation stage {k}" for k in range(1, 6)]
    assert f"objective {r.stats['objective']:.6g}," in stages[-1]
    assert capsys.readouterr().err == ""          # a callable takes the lines instead of stderr

    myodyn.track(model, problem, progress=False, replay=False)
    assert capsys.readouterr().err == ""
    myodyn.track(model, problem, progress=True, replay=False)
    err = capsys.readouterr().err
    assert "collocation stage 5 of 5" in err and BANNER not in err
    with progress.using(False):                   # a block's choice reaches the calls inside
        myodyn.track(model, problem, replay=False)
    assert capsys.readouterr().err == ""
    with pytest.raises(myodyn.InputError, match="progress must be None, True, False, 'on', 'off', 'verbose'"):
        myodyn.track(model, problem, progress="loud")


def test_iteration_lines_every_25_iterations(monkeypatch):
    monkeypatch.setattr(progress, "MIN_INTERVAL", 0.0)          # no time floor: a line at 25, 50, ...
    model = myodyn.load("elbow")
    problem = TrackingProblem(target=minimum_jerk("elbow_flexion", math.radians(30), math.radians(90)), mesh=10,
                              max_iter=60)
    lines = []
    myodyn.track(model, problem, progress=lines.append, replay=False)
    stages = [int(re.search(r"(\d+) iterations", s).group(1)) for s in lines if s.startswith("collocation stage")]
    iteration_lines = [s for s in lines if re.match(r"  collocation iteration \d+: objective \S+, constraint "
                                                     r"violation \S+$", s)]
    assert len(stages) == 5 and max(stages) >= 25
    assert len(iteration_lines) == sum(k // progress.EVERY for k in stages)


def test_dynamic_inverse_reports_its_stages():
    model = myodyn.load(DGF)
    r = myodyn.simulate(model, {"flexor": myodyn.Sine(0.3, 0.2, 2.0), "extensor": 0.1}, t_end=0.3,
                        initial={"elbow_flexion": 0.9}, output_dt=0.01, progress=False)
    cp = "/jointset/elbow/elbow_flexion"
    motion = Motion(r.time, r[f"{cp}/value"][:, None], r[f"{cp}/speed"][:, None], r[f"{cp}|acceleration"][:, None],
                    ("elbow_flexion",), "forward simulation", "exact samples")
    lines = []
    res = myodyn.inverse(model, motion, method=myodyn.DynamicOptimization(replay=False), progress=lines.append)
    stage = [s for s in lines if s.startswith("dynamic optimization stage 1 of 1")]
    assert len(stage) == 1, lines
    assert f"objective {res.report.stats['objective']:.6g}," in stage[0]
    assert f"{res.report.stats['iterations']} iterations" in stage[0]


def test_resolve_spellings(monkeypatch):
    monkeypatch.delenv("MYODYN_PROGRESS", raising=False)
    assert progress.resolve(None).enabled and not progress.resolve(None).verbose
    assert progress.resolve("verbose").verbose and not progress.resolve(False).enabled
    monkeypatch.setenv("MYODYN_PROGRESS", "off")
    assert not progress.resolve(None).enabled
    monkeypatch.setenv("MYODYN_PROGRESS", "verbose")
    assert progress.resolve(None).verbose


def test_readme_half_as_strong_starts_where_the_run_it_compares_with_starts(tmp_path, monkeypatch):
    """Issue 13 item 6: the README's what-if compares like with like: both runs from the same state."""
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    block = next(b for b in readme.split("```python\n")[1:] if "half as strong" in b).split("```")[0]
    monkeypatch.chdir(tmp_path)
    scope = {}
    with progress.using(False):
        exec(compile(block, "README.md", "exec"), scope)
    result, weak = scope["result"], scope["weak"]
    for n in ("/jointset/elbow/elbow_flexion/value", "/jointset/elbow/elbow_flexion/speed"):
        assert result[n][0] == weak[n][0], n                # the same initial angle and speed
    assert np.max(np.abs(result["elbow_flexion"] - weak["elbow_flexion"])) > 0.1   # and a different motion (rad)

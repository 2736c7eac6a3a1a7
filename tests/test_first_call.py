"""The first call of a model on an empty compile cache (issue 14 item 3): the default integrator
integrates with CVODES while the compiled Rosenbrock library builds in a background process, the
report says so, later calls (in the process or a later one) use the library; the library's cache key
needs no code generation and changes with the functions and the generating code.

Speed is measured by benchmarks/first_call.py, not asserted here.
"""
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import myodyn
from myodyn.compiled import rosenbrock_library
from myodyn.errors import SolverError
from myodyn.native import build, compiler

pytestmark = pytest.mark.skipif(compiler() is None, reason="the compiled Rosenbrock needs a C compiler")

SRC = str(Path(myodyn.__file__).resolve().parents[1])
MODEL = "elbow1dof_DeGrooteFregly2016Muscle"      # the smallest library: ~1 s of compiling
#: what the compiled library's report says it ran (Rosenbrock(method="auto"): see myodyn.native.method_ran)
COMPILED = ("dopri5", "rosenbrock4", "dopri5+rosenbrock4")
EXC = {"flexor": myodyn.Step(0.2, 0.02, 0.6), "extensor": myodyn.Sine(0.2, 0.1, 2.0)}
BUILD_TIMEOUT = 300                               # s: a loaded machine; the build takes ~1-3 s


@pytest.fixture
def cold(tmp_path, monkeypatch):
    """An empty compile cache and the default first-call behaviour (the suite sets MYODYN_COMPILE=wait)."""
    monkeypatch.setenv("MYODYN_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("MYODYN_COMPILE", "background")
    return tmp_path / "cache"


def _child(code, cache, **env):
    """Run ``code`` in a fresh Python process on ``cache``; its stdout and stderr."""
    environment = {**os.environ, "PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", ""),
                   "MYODYN_CACHE": str(cache), "MYODYN_COMPILE": "background", **env}
    environment.pop("MYODYN_PROGRESS", None)
    run = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=environment, capture_output=True,
                         text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    return run.stdout, run.stderr


def test_first_call_runs_cvodes_while_the_library_builds_then_the_library(cold):
    model = myodyn.load(MODEL)
    lines = []
    first = myodyn.simulate(model, EXC, t_end=1.0, progress=lines.append)
    assert first.report.method == "cvodes-bdf"
    assert "CVODES while the compiled library builds in the background" in first.report.message
    assert "rtol 1e-08, atol 1e-10" in first.report.message       # 0.01 x the default's 1e-6, 1e-8
    assert "later calls use it once built" in first.report.message
    assert any("in the background" in s and "integrates with CVODES meanwhile" in s for s in lines), lines

    library = rosenbrock_library(model.system)
    background = build.running_build(library)
    assert background is not None and background.wait(timeout=BUILD_TIMEOUT), library.error()
    assert library.ready()
    stats = library.stats()
    assert stats["compiler_peak_kb"] > 1000 and stats["units"] >= 1 and stats["compile_s"] > 0
    lines.clear()
    second = myodyn.simulate(model, EXC, t_end=1.0, progress=lines.append)
    assert second.report.method in COMPILED
    assert "CVODES" not in second.report.message
    assert any(s.startswith("using the compiled library built in the background") for s in lines), lines
    # the two integrators agree within their tolerances: 9.7e-7 rad measured here (CVODES at 1e-8, 1e-10 is
    # 7.6e-7 rad from a Rosenbrock at 1e-11, 1e-13, the Rosenbrock at 1e-6, 1e-8 2.1e-7 rad)
    for c in model.coordinate_names:
        assert np.max(np.abs(first[c] - second[c])) < 3e-6
    # the same initial state: the library's equilibrium function, in CasADi's VM first, then compiled
    n_x = model.system.n_x
    np.testing.assert_allclose(first.values[0, :n_x], second.values[0, :n_x], rtol=1e-12, atol=1e-15)
    # the background process is gone and reaped; its job file, objects and temporary library too
    assert background.proc.wait(timeout=60) == 0
    assert not list(library.folder.glob("job.*")) and not list(library.folder.glob("*.o"))
    assert sorted(p.name for p in library.folder.glob("*.so")) == ["model.so"]


def test_a_later_process_uses_the_library_and_an_early_exit_leaves_the_build_running(cold):
    """The first process exits right after its call, mid-build: the build finishes on its own (a note on
    stderr says so); a later process finds the library by its key (no code generation) and uses it."""
    code = f"""
        import myodyn
        model = myodyn.load({MODEL!r})
        r = myodyn.simulate(model, {{"flexor": 0.3, "extensor": 0.05}}, t_end=0.2)
        print(r.report.method)
    """
    out, err = _child(code, cold)
    assert out.split() == ["cvodes-bdf"]
    assert "still building in the background" in err, err
    library = rosenbrock_library(myodyn.load(MODEL).system)   # the same key in this process
    import time
    deadline = time.monotonic() + BUILD_TIMEOUT
    while not library.ready() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert library.ready(), library.error()
    out, err = _child(code, cold)
    assert len(out.split()) == 1 and out.split()[0] in COMPILED
    assert "compil" not in err                       # nothing built, nothing said


def test_two_processes_starting_the_same_build_make_one_library(cold):
    code = f"""
        import myodyn
        from myodyn.compiled import rosenbrock_library
        from myodyn.native import build
        model = myodyn.load({MODEL!r})
        r = myodyn.simulate(model, {{"flexor": 0.3, "extensor": 0.05}}, t_end=0.2, progress=False)
        library = rosenbrock_library(model.system)
        own = build.running_build(library)
        print(r.report.method, own is not None and own.wait(timeout={BUILD_TIMEOUT}))
    """
    procs = [subprocess.Popen([sys.executable, "-c", textwrap.dedent(code)], stdout=subprocess.PIPE, text=True,
                              env={**os.environ, "PYTHONPATH": SRC, "MYODYN_CACHE": str(cold),
                                   "MYODYN_COMPILE": "background"}) for _ in range(2)]
    outs = [p.communicate(timeout=600)[0].split() for p in procs]
    assert all(p.returncode == 0 for p in procs)
    # each integrated with CVODES; the one whose build ran (the other's saw the lock, or the library) waited for it
    assert [o[0] for o in outs] == ["cvodes-bdf", "cvodes-bdf"], outs
    folders = [f for f in cold.iterdir() if f.is_dir()]
    assert len(folders) == 1
    assert sorted(p.name for p in folders[0].glob("*.so")) == ["model.so"]
    assert json.loads((folders[0] / "build.json").read_text())["compiler_peak_kb"] > 0
    assert not list(folders[0].glob("*.o")) and not list(folders[0].glob("job.*"))


def test_a_failed_background_build_is_reported_and_not_retried(cold, monkeypatch, tmp_path):
    """A compiler that fails (a script standing in for cc): the first call says CVODES while building, the next
    says the build failed (its message and the file to delete to retry); asked for explicitly, an error."""
    fake = tmp_path / "bin" / "cc"
    fake.parent.mkdir()
    fake.write_text("#!/bin/sh\necho 'fake-cc: cannot compile' >&2\nexit 1\n")
    fake.chmod(0o755)
    monkeypatch.setenv("CC", str(fake))
    model = myodyn.load(MODEL)
    first = myodyn.simulate(model, {"flexor": 0.3, "extensor": 0.05}, t_end=0.2, progress=False)
    assert first.report.method == "cvodes-bdf" and "builds in the background" in first.report.message
    library = rosenbrock_library(model.system)
    assert library.cc == str(fake)
    assert not build.running_build(library).wait(timeout=BUILD_TIMEOUT)
    assert "fake-cc: cannot compile" in library.error()
    second = myodyn.simulate(model, {"flexor": 0.3, "extensor": 0.05}, t_end=0.2, progress=False)
    assert second.report.method == "cvodes-bdf"
    assert "failed to build" in second.report.message and "fake-cc: cannot compile" in second.report.message
    assert "build.error: delete it to retry" in second.report.message and "later calls" not in second.report.message
    with pytest.raises(SolverError, match="fake-cc: cannot compile"):
        myodyn.simulate(model, {"flexor": 0.3, "extensor": 0.05}, t_end=0.2, integrator=myodyn.Rosenbrock())


def test_cache_key_follows_the_functions_and_the_generating_code(cold, monkeypatch):
    thelen, dgf = myodyn.load("elbow1dof_Thelen2003Muscle"), myodyn.load(MODEL)
    a, b, again = (rosenbrock_library(m.system) for m in (thelen, dgf, myodyn.load(MODEL)))
    assert a.key != b.key and b.key == again.key
    # a changed model (a path point moved in the file: built into the functions) gets a new key; a changed
    # parameter value (an input of the library) does not
    text = (myodyn.models.DIR / f"{MODEL}.osim").read_text()
    point = "<location>-0.28000000000000003 0.02 0</location>"
    assert point in text
    moved = cold.parent / "moved.osim"
    moved.write_text(text.replace(point, "<location>-0.27 0.02 0</location>", 1))
    assert rosenbrock_library(myodyn.load(str(moved)).system).key != b.key
    force = "<max_isometric_force>"
    stronger = cold.parent / "stronger.osim"
    head, tail = text.split(force, 1)
    stronger.write_text(head + force + "1234.5" + tail[tail.index("<"):])
    assert myodyn.load(str(stronger)).parameter_values[0] == 1234.5
    assert rosenbrock_library(myodyn.load(str(stronger)).system).key == b.key
    # and so does a change in the code that generates the library (here: a stand-in for an edited codegen.py)
    monkeypatch.setattr(build, "generator_hash", lambda: "edited")
    assert build.key(b.blobs, b.n_x, b.n_c, b.cc) != b.key


def test_cli_first_run_says_cvodes_while_the_library_builds(cold, tmp_path):
    """``myodyn simulate`` as a user runs it on a new machine: the summary names CVODES and why, stderr says the
    build runs in the background (and, at exit, that it goes on)."""
    # (Thelen: the DeGroote muscles stop CVODES and the Rosenbrock alike at zero activation, which no excitation gives)
    run = subprocess.run([sys.executable, "-m", "myodyn.cli", "simulate", "elbow1dof_Thelen2003Muscle", "--t-end", "0.2", "--out", "a.csv"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=600,
                         env={**os.environ, "PYTHONPATH": SRC, "MYODYN_CACHE": str(cold), "MYODYN_COMPILE": "background"})
    assert run.returncode == 0, run.stderr
    assert "cvodes-bdf: ok" in run.stdout and "CVODES while the compiled library builds in the background" in run.stdout
    assert "compiling the model for the Rosenbrock integrator in the background" in run.stderr
    assert (tmp_path / "a.csv").exists()


def test_a_model_slow_in_the_virtual_machine_compiles_first(cold, monkeypatch):
    """Where one right-hand side in CasADi's VM takes longer than STAND_IN_RHS_LIMIT (arm26 with its ellipsoid
    wraps: 11.5 ms, CVODES 60 s for 0.2 s of motion), the first call compiles and waits (here: the limit set
    to 0 s for the small elbow)."""
    simulate_module = sys.modules["myodyn.simulate"]
    monkeypatch.setattr(simulate_module, "STAND_IN_RHS_LIMIT", 0.0)
    model = myodyn.load(MODEL)
    lines = []
    r = myodyn.simulate(model, EXC, t_end=0.2, progress=lines.append)
    assert r.report.method in COMPILED and "CVODES" not in r.report.message
    assert any("CVODES would take longer than the compiler, which runs now" in s for s in lines), lines
    assert build.running_build(rosenbrock_library(model.system)) is None

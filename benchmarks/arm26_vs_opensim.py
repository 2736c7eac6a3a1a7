"""arm26 forward simulation, myodyn's compiled Rosenbrock against OpenSim 4.6, side by side.

    python benchmarks/arm26_vs_opensim.py [--repeats 3] [--cases steps,bursts,sines,cocontraction]
                                          [--out benchmarks/results/arm26_vs_opensim.txt]

arm26.osim with every muscle myodyn loads, 1 s, the excitation histories of
tests/reference/make_arm26_references.py (tests/reference/arm26/exc_CASE.csv), from
r_shoulder_elev = 10 deg, r_elbow_flex = 30 deg. Per case:

* OpenSim: ``Manager.integrate`` at accuracy 1e-5 in one call (model loading and equilibration
  excluded; median of REPEATS; its own process: _opensim_run.py);
* myodyn warm: ``myodyn.simulate`` (compiled model cached; input checks, initial equilibrium and
  integration included; output every 10 ms), median of REPEATS, at the loosest (rtol, atol) of
  TOLERANCES whose error is no larger than OpenSim's;
* errors: max joint-angle error (both coordinates, deg) against OpenSim at accuracy 1e-8
  (tests/reference/arm26/arm26_MUSCLES__CASE.csv).

Then, once: myodyn cold, a fresh process with an empty compile cache (MYODYN_CACHE=a new folder:
import, load, build, C generation and compilation, simulation), and the whole-process comparison on
one case: ``myodyn simulate arm26.osim --excitations exc.csv --t-end 1 --init ... --out out.sto`` (a
later run: the compiled model cached) against ``python _opensim_process.py`` (import opensim, load,
equilibrate, Manager.integrate at 1e-5, write the states .sto), each the median of REPEATS process
wall times. Needs ``pip install opensim==4.6``.
"""
import argparse
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

import myodyn
from myodyn.io import read_excitations
from _timing import process_medians, write_results, time_later_calls

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "src" / "myodyn" / "models" / "arm26.osim"   # the shipped copy
REF = ROOT / "tests" / "reference" / "arm26"
HERE = Path(__file__).resolve().parent
TOLERANCES = [(r, a) for r in (1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 3e-7, 1e-7) for a in (r, r * 1e-2)]
T_END = 1.0
INIT = {"r_shoulder_elev": 10.0, "r_elbow_flex": 30.0}
ANGLES = ["/jointset/r_shoulder/r_shoulder_elev/value", "/jointset/r_elbow/r_elbow_flex/value"]


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def model_file(model):
    """arm26.osim, or a copy with the muscles myodyn does not load switched off (for OpenSim)."""
    if not model.omitted:
        return MODEL, "six"
    import xml.etree.ElementTree as ET
    tree = ET.parse(MODEL)
    for m in tree.getroot().find("Model/ForceSet/objects"):
        if m.get("name") in model.omitted:
            m.find("appliesForce").text = "false"
    path = Path(tempfile.mkdtemp()) / "arm26.osim"
    tree.write(path)
    return path, {5: "five"}.get(len(model.muscles), str(len(model.muscles)))


def angle_error(times, values, ref):
    """Max |angle - reference| over the reference's times and both coordinates, deg."""
    ours = np.column_stack([np.interp(ref["time"], times, values[:, j]) for j in range(values.shape[1])])
    return math.degrees(float(np.nanmax(np.abs(ours - ref[ANGLES].to_numpy()))))


def opensim_integrate(osim_model, exc, repeats):
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "traj.csv"
        cmd = [sys.executable, str(HERE / "_opensim_run.py"), str(osim_model), str(exc), str(T_END),
               ";".join(f"{k}={v}" for k, v in INIT.items()), "1e-5", str(repeats), "0.01", str(out)]
        run = subprocess.run(cmd, capture_output=True, text=True)
        if run.returncode != 0:
            raise RuntimeError(run.stderr.strip()[-800:])
        traj = pd.read_csv(out)
        return json.loads(run.stdout.strip().splitlines()[-1])["wall_s"], traj


def myodyn_run(model, exc, rtol, atol, repeats):
    kw = dict(t_end=T_END, initial={k: math.radians(v) for k, v in INIT.items()}, output_dt=0.01,
              integrator=myodyn.Rosenbrock(rtol=rtol, atol=atol))
    r = myodyn.simulate(model, exc, **kw)
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = myodyn.simulate(model, exc, **kw)
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls), r


def cold_run(exc, rtol, atol):
    """A new process with an empty compile cache: (process wall s, compile s, simulate s)."""
    code = ("import time; t0 = time.perf_counter(); import math, myodyn; from myodyn.io import read_excitations; "
            "from myodyn.compiled import compiled_rosenbrock; "
            f"m = myodyn.load({str(MODEL)!r}, skip_unsupported=True); t1 = time.perf_counter(); "
            "compiled_rosenbrock(m.system); t2 = time.perf_counter(); "
            f"myodyn.simulate(m, read_excitations({str(exc)!r}), t_end={T_END}, output_dt=0.01, "
            f"initial={{k: math.radians(v) for k, v in {INIT!r}.items()}}, "
            f"integrator=myodyn.Rosenbrock(rtol={rtol}, atol={atol})); "
            "print(t2 - t1, time.perf_counter() - t2)")
    with tempfile.TemporaryDirectory() as cache:
        env = _env()
        env["MYODYN_CACHE"] = cache
        t0 = time.perf_counter()
        run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
        wall = time.perf_counter() - t0
    if run.returncode != 0:
        raise RuntimeError(run.stderr.strip()[-800:])
    build, sim = (float(v) for v in run.stdout.split())
    return wall, build, sim


def process_times(osim_model, exc, repeats):
    """Whole processes on the same files: (myodyn CLI median s, OpenSim script median s)."""
    init_cli = [a for k, v in INIT.items() for a in ("--init", f"{k}={v}deg")]
    with tempfile.TemporaryDirectory() as tmp:
        exe = shutil.which("myodyn") or shutil.which("myodyn", path=str(Path(sys.executable).parent))
        cli = [exe, "simulate", str(MODEL), "--excitations", str(exc), "--t-end",
               str(T_END), *init_cli, "--out", str(Path(tmp) / "out.sto")]
        if osim_model != MODEL:
            cli.append("--skip-unsupported")
        osim_cmd = [sys.executable, str(HERE / "_opensim_process.py"), str(osim_model), str(exc), str(T_END),
                    ";".join(f"{k}={v}" for k, v in INIT.items()), "1e-5", str(Path(tmp) / "os.sto")]
        subprocess.run(cli, capture_output=True, text=True, env=_env(), check=True)       # fills the cache
        return process_medians([cli, osim_cmd], repeats, env=_env(), cwd=str(HERE))


def main(argv=None):
    time_later_calls()
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cases", default="steps,bursts,sines,cocontraction")
    ap.add_argument("--out", default=str(HERE / "results" / "arm26_vs_opensim.txt"))
    a = ap.parse_args(argv)
    model = myodyn.load(MODEL, skip_unsupported=True)
    osim_model, tag = model_file(model)
    lines = [f"myodyn {myodyn.__version__} vs OpenSim 4.6: arm26.osim, {len(model.muscles)} muscles "
             f"({', '.join(model.muscle_names)}), {T_END:g} s forward from {INIT}; errors: max joint-angle "
             f"error vs OpenSim at accuracy 1e-8 (tests/reference/arm26/arm26_{tag}__CASE.csv); times: medians "
             f"of {a.repeats}; {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f} at the start"]
    rows, worst = [], None
    for case in a.cases.split(","):
        exc_path = REF / f"exc_{case}.csv"
        ref = pd.read_csv(REF / f"arm26_{tag}__{case}.csv")
        exc = read_excitations(exc_path)
        os_wall, os_traj = opensim_integrate(osim_model, exc_path, a.repeats)
        os_err = angle_error(os_traj["time"].to_numpy(), os_traj[ANGLES].to_numpy(), ref)
        chosen = None
        for rtol, atol in TOLERANCES:
            try:
                r = myodyn.simulate(model, exc, t_end=T_END, output_dt=0.01,
                                    initial={k: math.radians(v) for k, v in INIT.items()},
                                    integrator=myodyn.Rosenbrock(rtol=rtol, atol=atol))
            except myodyn.SolverError:
                continue
            err = angle_error(r.time, r.to_dataframe()[ANGLES].to_numpy(), ref)
            if err <= os_err:
                chosen = (rtol, atol, err)
                break
        if chosen is None:
            lines.append(f"{case}: no tolerance in {TOLERANCES[-1]} reaches OpenSim's error {os_err:.2e} deg")
            continue
        rtol, atol, err = chosen
        wall, r = myodyn_run(model, exc, rtol, atol, a.repeats)
        st = r.report.stats
        ratio = os_wall / wall
        rows.append((case, ratio))
        lines.append(f"{case:14s} OpenSim {os_wall * 1e3:8.1f} ms  err {os_err:.2e} deg | myodyn warm "
                     f"{wall * 1e3:7.1f} ms  err {err:.2e} deg (rtol {rtol:g}, atol {atol:g}; {st.get('steps')} "
                     f"steps, {st.get('njacs')} Jacobians, {st.get('nfevals')} rhs) | {ratio:5.1f}x")
        if worst is None or ratio < worst[1]:
            worst = (case, ratio, rtol, atol, exc_path)
    if worst:
        case, ratio, rtol, atol, exc_path = worst
        lines.append(f"worst case: {case}, myodyn {ratio:.1f}x faster than OpenSim (Manager.integrate, accuracy 1e-5)")
        wall, build, sim = cold_run(exc_path, rtol, atol)
        lines.append(f"cold ({case}, empty compile cache, a new process): {wall:.1f} s in all (C generation + "
                     f"compilation {build:.1f} s, simulation {sim:.2f} s)")
        cli, osim_proc = process_times(osim_model, exc_path, a.repeats)
        lines.append(f"whole process ({case}): myodyn simulate (CLI defaults, cache warm) {cli:.2f} s vs OpenSim "
                     f"script (load, equilibrate, Manager.integrate 1e-5, write .sto) {osim_proc:.2f} s: "
                     f"{osim_proc / cli:.1f}x")
    write_results(lines, a.out)


if __name__ == "__main__":
    main()

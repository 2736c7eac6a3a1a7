"""Forward simulation as users run it, myodyn against OpenSim 4.6, on the same .osim files and excitation files.

    python benchmarks/vs_opensim.py [--models elbow1dof|arm2dof|MODEL] [--cases bursts,emg,...] [--repeats 5]
                                    [--no-first-call] [--out benchmarks/results/vs_opensim.txt]

For every shipped elbow1dof_*/arm2dof_* model and every excitation history in tests/reference/excitations
(bursts, sines, ramps, steps, EMG-like envelopes, co-contraction; 2 s each):
- OpenSim: ``Manager.integrate`` at accuracy 1e-5 (its default, and ForwardTool's), one call over the 2 s,
  model loading and equilibration excluded (benchmarks/_opensim_run.py, in its own process), median of
  REPEATS fresh runs; its error is the largest joint-angle difference from OpenSim's own accuracy-1e-8
  reference (tests/reference/opensim/MODEL__CASE.csv) on the reference's grid;
- myodyn at its defaults, the whole call as a user makes it: ``r = myodyn.simulate(model, "CASE.csv",
  t_end=2.0, initial=...)`` with the excitation file's path, 1 ms output, then ``r.values`` (every column:
  states, inputs, fiber and tendon forces, moment arms), second and later calls, median and slowest of REPEATS;
- myodyn at the matched tolerance: the loosest rtol of a ladder (atol = rtol / 100) whose error is within
  OpenSim's, timed the same way;
- the ratio: OpenSim's median over myodyn's median, both of this run; the worst case named at the end;
- the whole CLI process (``myodyn simulate``, cache warm) against OpenSim's whole script on the same files;
- the first call on an empty compile cache (fresh processes): benchmarks/first_call.py's lines.
Needs ``pip install opensim==4.6``.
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
from _timing import load_note, process_medians, write_results, time_later_calls

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "src" / "myodyn" / "models"   # the shipped models
REF = ROOT / "tests" / "reference"
T_END = 2.0
LADDER = [10 ** (-k / 2) for k in range(6, 15)]          # rtol 1e-3 .. 1e-7 (atol = rtol / 100)
CASES = ["bursts", "sines", "ramps", "steps", "emg", "cocontraction"]
# per model family: excitation-file prefix, initial angles (deg), the reference's output grid (s)
FAMILIES = {"elbow1dof": ("", {"elbow_flexion": 30.0}, 0.01),
            "arm2dof": ("arm_", {"shoulder_elevation": 10.0, "elbow_flexion": 30.0}, 0.02)}


def opensim_run(model, exc_csv, repeats, init, grid):
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "traj.csv"
        cmd = [sys.executable, str(Path(__file__).parent / "_opensim_run.py"), str(model), str(exc_csv), str(T_END),
               ";".join(f"{k}={v}" for k, v in init.items()), "1e-5", str(repeats), str(grid), str(out)]
        run = subprocess.run(cmd, capture_output=True, text=True)
        if run.returncode != 0:
            raise RuntimeError(run.stderr.strip().splitlines()[-1] if run.stderr.strip() else "OpenSim run failed")
        return json.loads(run.stdout.strip().splitlines()[-1])["walls"], pd.read_csv(out)


def angle_error(times, values, ref):
    """Largest joint-angle difference (deg) from the reference, on the reference's grid."""
    cols = [c for c in ref.columns if c.endswith("/value")]
    idx = np.searchsorted(times, ref["time"].to_numpy() - 1e-9)
    return max(math.degrees(np.max(np.abs(values(c)[idx] - ref[c].to_numpy()))) for c in cols)


def myodyn_call(model, exc_path, init, **kw):
    """One whole call as a user makes it; returns (wall s, result)."""
    t0 = time.perf_counter()
    r = myodyn.simulate(model, str(exc_path), t_end=T_END, initial=init, progress=False, **kw)
    r.values                                             # every output column computed
    return time.perf_counter() - t0, r


def timed(model, exc_path, init, repeats, **kw):
    myodyn_call(model, exc_path, init, **kw)             # the first call (compiles if the cache is cold)
    walls, r = [], None
    for _ in range(repeats):
        w, r = myodyn_call(model, exc_path, init, **kw)
        walls.append(w)
    return walls, r


def whole_processes(path, exc, init_deg, repeats):
    """The whole CLI process as a user runs it (cache warm: one run first) and OpenSim's whole script on the
    same files (import, load, equilibrate, Manager.integrate at 1e-5, write the states): medians, s."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    exe = shutil.which("myodyn") or shutil.which("myodyn", path=str(Path(sys.executable).parent))
    with tempfile.TemporaryDirectory() as tmp:
        cli = [exe, "simulate", str(path), "--excitations", str(exc), "--t-end", str(T_END), "--quiet",
               *[a for k, v in init_deg.items() for a in ("--init", f"{k}={v}deg")], "--out", str(Path(tmp) / "out.csv")]
        osim_cmd = [sys.executable, str(Path(__file__).parent / "_opensim_process.py"), str(path), str(exc), str(T_END),
                    ";".join(f"{k}={v}" for k, v in init_deg.items()), "1e-5", str(Path(tmp) / "os.sto")]
        subprocess.run(cli, capture_output=True, text=True, env=env, check=True)         # fills the cache
        return process_medians([cli, osim_cmd], repeats, env=env, cwd=str(Path(__file__).parent))


def first_calls(models):
    """benchmarks/first_call.py on these models (fresh processes, empty compile cache; it also writes
    benchmarks/results/first_call.txt): its lines, or why it did not run."""
    run = subprocess.run([sys.executable, str(Path(__file__).parent / "first_call.py"), *[m.stem for m in models]],
                         capture_output=True, text=True)
    if run.returncode != 0:
        return [f"first calls: not measured ({(run.stderr.strip().splitlines() or ['failed'])[-1]})"]
    return ["first call on an empty compile cache (benchmarks/first_call.py):", *run.stdout.strip().splitlines()[1:]]


def main(argv=None):
    time_later_calls()
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--models", default="", help="model name prefix: elbow1dof, arm2dof or one model (default: all)")
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--no-first-call", action="store_true", help="skip the empty-cache first calls")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "vs_opensim.txt"))
    a = ap.parse_args(argv)
    from myodyn.simulate import DEFAULT_ATOL, DEFAULT_RTOL
    lines = [f"myodyn {myodyn.__version__} vs OpenSim 4.6: {T_END:g} s forward simulations from excitation files "
             f"(tests/reference/excitations); OpenSim Manager.integrate at accuracy 1e-5; myodyn's whole simulate "
             f"call at its defaults (rtol {DEFAULT_RTOL:g}, atol {DEFAULT_ATOL:g}), 1 ms output, every column "
             f"computed; errors: largest joint-angle difference from OpenSim at accuracy 1e-8; times: median of "
             f"{a.repeats} (myodyn: median/slowest) after a first call; ratio: OpenSim's median over myodyn's; "
             f"{load_note()}",
             f"reproduce: python benchmarks/vs_opensim.py --repeats {a.repeats}", ""]
    models = [p for p in sorted(MODELS.glob("*.osim")) if p.stem.startswith(a.models or ("elbow1dof", "arm2dof"))]
    worst, within = None, []
    head = (f"{'model':38s} {'case':17s} {'OpenSim ms':>10s} {'err deg':>8s} | {'defaults ms':>14s} {'err deg':>8s} "
            f"{'steps':>5s} {'ratio':>6s} | {'matched rtol':>12s} {'ms':>6s} {'err deg':>8s} {'ratio':>6s}")
    lines.append(head)
    for path in models:
        family = next(f for f in FAMILIES if path.stem.startswith(f))
        prefix, init_deg, grid = FAMILIES[family]
        model = myodyn.load(path)
        init = {k: math.radians(v) for k, v in init_deg.items()}
        for case in a.cases.split(","):
            exc = REF / "excitations" / f"{prefix}{case}.csv"
            ref_file = REF / "opensim" / f"{path.stem}__{prefix}{case}.csv"
            if not ref_file.exists():
                continue
            ref = pd.read_csv(ref_file)
            try:
                o_walls, o_traj = opensim_run(path, exc, a.repeats, init_deg, grid)
            except RuntimeError as e:
                lines.append(f"{path.stem:38s} {prefix + case:17s} OpenSim not run ({e})")
                continue
            o_wall = statistics.median(o_walls)
            o_err = angle_error(o_traj["time"].to_numpy(), lambda c: o_traj[c].to_numpy(), ref)
            walls, r = timed(model, exc, init, a.repeats)
            err = angle_error(r.time, lambda c: r[c], ref)
            wall = statistics.median(walls)
            ratio = o_wall / wall
            within.append(err <= o_err)
            matched = "not within OpenSim's error on the ladder"
            for rtol in LADDER:
                _, rm = myodyn_call(model, exc, init, rtol=rtol, atol=rtol / 100)
                m_err = angle_error(rm.time, lambda c: rm[c], ref)
                if m_err <= o_err:
                    m_walls, _ = timed(model, exc, init, a.repeats, rtol=rtol, atol=rtol / 100)
                    m_wall = statistics.median(m_walls)
                    matched = f"{rtol:12.1e} {m_wall * 1e3:6.1f} {m_err:8.1e} {o_wall / m_wall:5.1f}x"
                    break
            line = (f"{path.stem:38s} {prefix + case:17s} {o_wall * 1e3:10.1f} {o_err:8.1e} | "
                    f"{wall * 1e3:6.2f}/{max(walls) * 1e3:7.2f} {err:8.1e}{'' if err <= o_err else '!'} "
                    f"{r.report.stats.get('steps', 0):5d} {ratio:5.1f}x | {matched}")
            lines.append(line)
            print(line, flush=True)
            if worst is None or ratio < worst[0]:
                worst = (ratio, path.stem, prefix + case, wall, o_wall)
    lines.append("")
    if worst:
        lines.append(f"worst case at the defaults: {worst[1]} {worst[2]}: myodyn {worst[3] * 1e3:.2f} ms vs OpenSim "
                     f"{worst[4] * 1e3:.1f} ms, {worst[0]:.1f}x; within OpenSim's error in {sum(within)} of "
                     f"{len(within)} cases ('!' marks the others)")
    for path in models:
        prefix, init_deg, _ = FAMILIES[next(f for f in FAMILIES if path.stem.startswith(f))]
        cli, osim_p = whole_processes(path, REF / "excitations" / f"{prefix}bursts.csv", init_deg, a.repeats)
        lines.append(f"whole process, {path.stem:38s} {prefix}bursts: myodyn simulate (CLI, cache warm, --out CSV) "
                     f"{cli:.2f} s vs OpenSim script (import, load, equilibrate, integrate, write .sto) {osim_p:.2f} s: "
                     f"{osim_p / cli:.1f}x")
    if not a.no_first_call:
        lines += first_calls(models)
    write_results(lines, a.out)


if __name__ == "__main__":
    main()

"""Studies as users run them (issue 14, item 4): 10,000 one-second elbow simulations with sampled
parameters, ``myodyn study benchmarks/studies/elbow_10000.yaml --out DIR``; target: the whole
process under 5 s on a 2-core machine.

    python benchmarks/study_batch.py [--study benchmarks/studies/elbow_10000.yaml] [--repeats 3]
                                     [--rtols 1e-6,1e-5,1e-4] [--compare-src /work/main/src]
                                     [--out benchmarks/results/study_batch.txt]

Four parts, in one run:
1. the whole command as a user types it, a fresh process each time (``myodyn study STUDY --out DIR``,
   with its report, and with ``--no-report``): median and range of ``--repeats`` runs, wall and CPU
   (the process and its children); with ``--compare-src`` the same for another source tree (e.g.
   main, the "before" column) in the same conditions;
2. where the time goes: the phases the command runs, timed one after the other in one process
   (imports in a fresh interpreter; reading the study; the cases (initial equilibria, the batched C
   integration on the workers' threads, outputs, outcomes, journal, tables), with the C integration's
   own share; the report's parts);
3. the tolerance: the batched integration alone (``simulate_batch``, 2 threads) at each of ``--rtols``
   (atol = rtol / 100, as the study's default pair), its steps per case, the accuracy of the study's
   outcomes against rtol 1e-9 on 200 cases, and the whole command at that tolerance;
4. one ``myodyn.simulate`` call per case, for scale (200 cases).
Writes ``--out`` (default benchmarks/results/study_batch.txt).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from _timing import fmt, load_note, write_results, time_later_calls

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "benchmarks" / "studies" / "elbow_10000.yaml"


def _children_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def whole_command(study, src, extra=(), repeats=3):
    """(walls, cpus) of ``myodyn study STUDY --out DIR --quiet [extra]`` in fresh processes on source tree ``src``."""
    env = dict(os.environ, PYTHONPATH=str(src))
    walls, cpus = [], []
    for _ in range(repeats):
        out = tempfile.mkdtemp(prefix="myodyn-bench-study-")
        c0, t0 = _children_cpu(), time.perf_counter()
        run = subprocess.run([sys.executable, "-m", "myodyn.cli", "study", str(study), "--out", out, "--quiet", *extra],
                             env=env, capture_output=True, text=True)
        walls.append(time.perf_counter() - t0)
        cpus.append(_children_cpu() - c0)
        shutil.rmtree(out, ignore_errors=True)
        if run.returncode != 0:
            raise RuntimeError(f"myodyn study failed ({src}): {run.stderr.strip()[-800:]}")
    return walls, cpus


PHASES = r'''
import json, os, resource, shutil, subprocess, sys, tempfile, time
def clock():
    r = [resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)]
    return time.perf_counter(), sum(x.ru_utime + x.ru_stime for x in r)
def main(path):
    rows, c = [], clock()
    def mark(name):
        nonlocal c
        c1 = clock(); rows.append((name, c1[0] - c[0], c1[1] - c[1])); c = c1
    subprocess.run([sys.executable, "-c", "import myodyn.cli, myodyn.study"], check=True)
    mark("imports (myodyn.cli, myodyn.study; a fresh interpreter)")
    import myodyn.cli
    from myodyn.study import read_study, run_study
    from myodyn.study import report as R, sensitivity as S
    import myodyn.native as N
    c_wall = [0.0]
    if hasattr(N.CompiledRosenbrock, "integrate_batch"):
        real = N.CompiledRosenbrock.integrate_batch
        def timed(self, *a, **k):
            t0 = time.perf_counter(); out = real(self, *a, **k); c_wall[0] += time.perf_counter() - t0; return out
        N.CompiledRosenbrock.integrate_batch = timed
    c = clock()
    st = read_study(path)
    mark("read the study (model, 10,000 samples, checks)")
    st.fingerprint
    mark("fingerprint (the journal's key)")
    out = tempfile.mkdtemp(prefix="myodyn-bench-phases-")
    table = run_study(st, out, progress=False)
    mark("cases: equilibria, C integration, outputs, outcomes, journal, tables")
    if c_wall[0] > 0:              # (not seen here when the cases run in worker processes)
        rows.append(("  of which the batched C integration (wall)", c_wall[0], float("nan")))
    loc = S.local_sensitivities(st)
    mark("report: local sensitivities (finite differences)")
    try:
        S.exact_local_sensitivities(st)
    except Exception:
        pass
    mark("report: exact local sensitivities")
    g = S.global_indices(st, table)
    mark("report: global indices")
    figs = R.outcome_figures(st, table, out)
    mark("report: outcome figures (matplotlib import included)")
    sc = R.scenario_figure(st, table, out)
    mark("report: scenario figure")
    R.summary(st, table, loc, g, figs, sc)
    mark("report: summary")
    shutil.rmtree(out, ignore_errors=True)
    print(json.dumps(rows))
if __name__ == "__main__":
    main(sys.argv[1])
'''


def phases(study, src):
    """[(phase, wall s, CPU s)] of the command's phases, timed in one process on source tree ``src``."""
    with tempfile.NamedTemporaryFile("w", suffix="_phases.py", delete=False) as f:
        f.write(PHASES)
    try:
        run = subprocess.run([sys.executable, f.name, str(study)], env=dict(os.environ, PYTHONPATH=str(src)),
                             capture_output=True, text=True)
    finally:
        os.unlink(f.name)
    if run.returncode != 0:
        raise RuntimeError(f"phase timing failed ({src}): {run.stderr.strip()[-800:]}")
    return json.loads(run.stdout.strip().splitlines()[-1])


def with_tolerance(study, rtol, folder):
    """A copy of the study file with the task's rtol (atol = rtol / 100)."""
    text = Path(study).read_text()
    marker = "    output_dt:"
    if marker not in text:
        raise ValueError(f"{study}: expected a '{marker}' line under task.simulate")
    p = Path(folder) / f"{Path(study).stem}_rtol{rtol:g}.yaml"
    p.write_text(text.replace(marker, f"    rtol: {rtol:g}\n    atol: {rtol * 1e-2:g}\n{marker}", 1))
    return p


def main(argv=None):
    time_later_calls()
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--study", default=str(STUDY))
    ap.add_argument("--repeats", type=int, default=3, help="runs of the whole command (median and range)")
    ap.add_argument("--rtols", default="1e-6,1e-5,1e-4")
    ap.add_argument("--compare-src", help="another source tree (e.g. main's src) measured the same way")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "study_batch.txt"))
    a = ap.parse_args(argv)
    src = ROOT / "src"
    sys.path.insert(0, str(src))
    import myodyn
    from myodyn.study import read_study
    from myodyn.simulate import simulate_batch

    study = read_study(a.study)
    model = study.model
    task = study.task_spec
    load_before = load_note()
    # warm the disk caches (compiled model and helpers): the timings are of runs, not of the compiler
    whole_command(a.study, src, ("--no-report",), repeats=1)

    trees = [("this tree", src)] + ([("compare", Path(a.compare_src))] if a.compare_src else [])
    whole = {}
    for label, tree in trees:
        whole[label] = {"report": whole_command(a.study, tree, (), a.repeats),
                        "no-report": whole_command(a.study, tree, ("--no-report",), a.repeats)}
    table = {label: phases(a.study, tree) for label, tree in trees}

    # the batch alone at each tolerance, its steps and accuracy; the whole command at that tolerance
    exc = task["excitations"]
    signals = {m: (myodyn.Step(**s["step"]) if isinstance(s, dict) else float(s)) for m, s in exc.items()}
    initial = {k: myodyn.study.spec.quantity(v, k) for k, v in task.get("initial", {}).items()}
    t_end, dt = float(task["t_end"]), float(task.get("output_dt", 0.01))
    P = np.array([model.parameter_vector(c.values) for c in study.cases])
    m = 200
    ref = simulate_batch(model, signals, t_end, initial, dt, parameters=P[:m],
                         integrator=myodyn.Rosenbrock(rtol=1e-9, atol=1e-11), threads=2)
    q_ref = np.degrees(ref.column("elbow_flexion", model))
    tol_rows = []
    tmp = tempfile.mkdtemp(prefix="myodyn-bench-tol-")
    for rtol in (float(r) for r in a.rtols.split(",")):
        integ = myodyn.Rosenbrock(rtol=rtol, atol=rtol * 1e-2)
        t0 = time.perf_counter()
        b = simulate_batch(model, signals, t_end, initial, dt, parameters=P, integrator=integ, threads=2)
        wall = time.perf_counter() - t0
        q = np.degrees(b.column("elbow_flexion", model)[:m])
        d_peak, d_final = np.abs(q.max(axis=1) - q_ref.max(axis=1)), np.abs(q[:, -1] - q_ref[:, -1])
        err_peak = f"{np.max(d_peak):.2g} ({np.median(d_peak):.1g})"
        err_final = f"{np.max(d_final):.2g} ({np.median(d_final):.1g})"
        w, c = whole_command(with_tolerance(a.study, rtol, tmp), src, (), 1)
        tol_rows.append((rtol, wall, b.wall_time, float(np.mean(b.stats[:, 0])), float(np.mean(b.stats[:, 1])),
                         err_peak, err_final, w[0], c[0]))
    shutil.rmtree(tmp, ignore_errors=True)

    integ = myodyn.Rosenbrock(rtol=float(task.get("rtol", myodyn.Rosenbrock.rtol)),
                              atol=float(task.get("atol", myodyn.Rosenbrock.atol)))
    t0 = time.perf_counter()
    for k in range(m):
        myodyn.simulate(model, signals, t_end, initial, dt, integrator=integ,
                        parameters=dict(zip(model.parameters.names, P[k])))
    per_call = (time.perf_counter() - t0) / m

    n = len(study.cases)
    cmd = f"myodyn study {Path(a.study).relative_to(ROOT) if Path(a.study).is_relative_to(ROOT) else a.study} --out DIR"
    lines = [f"# benchmarks/study_batch.py: {n} cases ({n - 1} sampled + the baseline), one-second elbow simulations",
             f"command: python benchmarks/study_batch.py {' '.join(argv if argv is not None else sys.argv[1:])}".rstrip(),
             f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python "
             f"{sys.version.split()[0]}; before the run {load_before}; after it {load_note()}",
             f"study tolerance: rtol {integ.rtol:g}, atol {integ.atol:g} (the study's default: myodyn.Rosenbrock's)", "",
             f"1. the whole command, a fresh process each run ({a.repeats} runs: median (min-max)); target < 5 s",
             f"  {'':<72}" + "".join(f"{label + ' wall':>34}{label + ' CPU':>34}" for label, _ in trees)]
    for kind in ("report", "no-report"):
        lines.append(f"  {cmd + (' --no-report' if kind == 'no-report' else ''):<72}" + "".join(
            f"{fmt(whole[label][kind][0]):>34}{fmt(whole[label][kind][1]):>34}" for label, _ in trees))
    lines += ["", "2. where the time goes (the phases one after the other in one process, s)",
              f"{'phase':<70}" + "".join(f"{label + ' wall':>16}{label + ' CPU':>16}" for label, _ in trees)]
    names = [r[0] for r in table[trees[0][0]]]
    for i, name in enumerate(names):
        cells = ""
        for label, _ in trees:
            rows = {r[0]: r for r in table[label]}
            r = rows.get(name)
            cells += (f"{r[1]:16.2f}" + (f"{r[2]:16.2f}" if r[2] == r[2] else f"{'':>16}")) if r else f"{'-':>16}{'-':>16}"
        lines.append(f"{name:<70}{cells}")
    totals = "".join(f"{sum(r[1] for r in table[label] if not r[0].startswith('  ')):16.2f}"
                     f"{sum(r[2] for r in table[label] if r[2] == r[2]):16.2f}" for label, _ in trees)
    lines.append(f"{'total':<70}{totals}")
    lines += ["", "3. tolerance (atol = rtol / 100): the batch alone on 2 threads, its accuracy on 200 cases against "
              "rtol 1e-9, and the whole command (with its report, one run) at that tolerance",
              "(errors: max (median) over the 200 cases)",
              f"{'rtol':>8} {'batch s':>9} {'C s':>8} {'steps':>7} {'rejected':>9} {'peak_angle err deg':>22} "
              f"{'final_angle err deg':>22} {'command s':>10} {'command CPU s':>14}"]
    for rtol, wall, cw, steps, rej, ep, ef, w, c in tol_rows:
        lines.append(f"{rtol:>8g} {wall:>9.2f} {cw:>8.2f} {steps:>7.0f} {rej:>9.0f} {ep:>22} {ef:>22} {w:>10.2f} "
                     f"{c:>14.2f}")
    lines += ["", f"4. one myodyn.simulate call per case (rtol {integ.rtol:g}, 200 cases): {1e3 * per_call:.2f} ms per case, "
              f"{n * per_call:.1f} s for {n}", ""]
    write_results(lines, a.out)


if __name__ == "__main__":
    main()

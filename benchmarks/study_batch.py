"""Batch speed of studies (issue 7 part 6): 10,000 one-second elbow simulations with sampled
parameters, target under 10 s on a 2-core machine.

    python benchmarks/study_batch.py [--n 10000] [--workers 2] [--rtol 1e-6] [--repeats 3]

Two timings: (1) the whole study through ``myodyn.study.run_study`` (worker start-up, initial
equilibria, batched C integration, outcomes, journal, results table), ``--repeats`` times: the
median with its range (min-max) and the machine's load average, (2) the batched
integration alone in this process (``myodyn.simulate.simulate_batch``, 1 and 2 threads), beside
the cost of the same cases one ``myodyn.simulate`` call at a time (measured on 200 of them).
Writes ``benchmarks/results/study_batch.txt``.
"""
from __future__ import annotations

import argparse
import os
import resource
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import myodyn
from _timing import fmt, load_note, spread
from myodyn.simulate import simulate_batch
from myodyn.study import study_from_dict, run_study


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=10_000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--rtol", type=float, default=1e-6)
    ap.add_argument("--repeats", type=int, default=3, help="runs of the whole study (median and range)")
    a = ap.parse_args()
    atol = a.rtol * 1e-2
    exc = {"flexor": {"step": {"time": 0.1, "before": 0.01, "after": 0.5}}, "extensor": 0.01}
    doc = {"name": "batch", "model": "elbow",
           "task": {"simulate": {"excitations": exc, "t_end": 1.0, "initial": {"elbow_flexion": "30 deg"},
                                 "output_dt": 0.01, "rtol": a.rtol, "atol": atol}},
           "vary": {"sample": {"n": a.n, "seed": 1, "params": {
               "/forceset/flexor/max_isometric_force": {"scale": {"uniform": [0.5, 1.0]}},
               "/forceset/flexor/tendon_slack_length": {"scale": {"uniform": [0.95, 1.05]}},
               "/forceset/extensor/max_isometric_force": {"scale": {"normal": {"mean": 1, "sd": 0.1, "bounds": [0.7, 1.3]}}},
           }}},
           "outcomes": ["peak_angle", "final_angle", "peak_tendon_force"]}
    study = study_from_dict(doc)
    model = study.model
    # warm the disk caches (compiled model and helpers) so the timing is of the run, not the compiler
    run_study(study_from_dict({**doc, "vary": {}}), tempfile.mkdtemp(prefix="myodyn-bench-warm-"), workers=1,
              progress=False)

    load_before = load_note()
    walls, cpus = [], []
    for _ in range(a.repeats):
        out = Path(tempfile.mkdtemp(prefix="myodyn-bench-"))
        cpu0 = [resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)]
        t0 = time.perf_counter()
        table = run_study(study, out, workers=a.workers, progress=False)
        walls.append(time.perf_counter() - t0)
        cpu1 = [resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)]
        cpus.append([(b.ru_utime + b.ru_stime) - (c.ru_utime + c.ru_stime) for b, c in zip(cpu1, cpu0)])
        ok = int((table["status"] == "ok").sum())
        shutil.rmtree(out, ignore_errors=True)
    t_study = spread(walls)[1]
    cpu = cpus[walls.index(sorted(walls)[(len(walls) - 1) // 2])]        # the CPU times of the median run

    P = np.array([model.parameter_vector(c.values) for c in study.cases])
    signals = {"flexor": myodyn.Step(0.1, 0.01, 0.5), "extensor": 0.01}
    integ = myodyn.Rosenbrock(rtol=a.rtol, atol=atol)
    times = {}
    for threads in (1, 2):
        t0 = time.perf_counter()
        b = simulate_batch(model, signals, 1.0, {"elbow_flexion": np.radians(30)}, 0.01, parameters=P,
                           integrator=integ, threads=threads)
        times[threads] = (time.perf_counter() - t0, b.wall_time)
    m = 200
    t0 = time.perf_counter()
    for k in range(m):
        myodyn.simulate(model, signals, 1.0, {"elbow_flexion": np.radians(30)}, 0.01, integrator=integ,
                        parameters=dict(zip(model.parameters.names, P[k])))
    per_call = (time.perf_counter() - t0) / m
    steps = b.stats[:, 0]
    # accuracy of the study's outcomes at this tolerance: 200 cases against rtol 1e-9
    ref = simulate_batch(model, signals, 1.0, {"elbow_flexion": np.radians(30)}, 0.01, parameters=P[:m],
                         integrator=myodyn.Rosenbrock(rtol=1e-9, atol=1e-11))
    q = ref.column("elbow_flexion", model)
    err_peak = np.max(np.abs(np.degrees(q.max(axis=1)) - table["peak_angle"].to_numpy()[:m]))
    err_final = np.max(np.abs(np.degrees(q[:, -1]) - table["final_angle"].to_numpy()[:m]))

    lines = [
        f"# benchmarks/study_batch.py: {a.n} one-second elbow simulations with sampled parameters",
        f"command: python benchmarks/study_batch.py --n {a.n} --workers {a.workers} --rtol {a.rtol:g} "
        f"--repeats {a.repeats}",
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {sys.version.split()[0]}, "
        f"before the run {load_before}; after it {load_note()}",
        f"integrator: compiled Rosenbrock, rtol {a.rtol:g}, atol {atol:g}; outputs every 0.01 s; "
        f"{np.mean(steps):.0f} steps per case on average ({np.min(steps):.0f}-{np.max(steps):.0f})",
        "",
        f"whole study (myodyn.study.run_study, {a.workers} worker processes, outcomes + journal + tables): "
        f"{fmt(walls)} for {len(study.cases)} cases ({a.n} samples + the baseline; {ok} ok), "
        f"{1e3 * t_study / a.n:.3f} ms per case (median)   <- target < 10 s",
        f"  CPU time of the runs (total): {fmt([sum(c) for c in cpus])}",
        f"  CPU time of the median run: workers {cpu[1]:.2f} s, parent {cpu[0]:.2f} s, total {sum(cpu):.2f} s "
        f"(= {sum(cpu) / a.workers:.2f} s of wall time on {a.workers} otherwise idle cores)",
        f"accuracy at this tolerance (200 cases against rtol 1e-9): peak_angle within {err_peak:.2g} deg, "
        f"final_angle within {err_final:.2g} deg",
        f"batched integration in one process, 1 thread: {times[1][0]:.2f} s "
        f"(C integration {times[1][1]:.2f} s, initial equilibria and set-up the rest)",
        f"batched integration in one process, 2 threads: {times[2][0]:.2f} s (C integration {times[2][1]:.2f} s)",
        f"one myodyn.simulate call per case (same tolerances, 200 cases): {1e3 * per_call:.2f} ms per case, "
        f"{a.n * per_call:.1f} s for {a.n}",
        "",
    ]
    text = "\n".join(lines)
    print("\n" + text)
    res = Path(__file__).parent / "results"
    res.mkdir(exist_ok=True)
    with open(res / "study_batch.txt", "a") as fh:
        fh.write(text + "\n")


if __name__ == "__main__":
    main()

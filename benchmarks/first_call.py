"""The first ``myodyn.simulate`` of a model on a new machine: a fresh process with an empty compile cache.

Per model, three fresh processes, each timed from its start:
1. cold, the default (``MYODYN_COMPILE=background``): import, load, the first call (CVODES while the
   library builds in the background), then waiting for the library and a second call (the compiled
   Rosenbrock);
2. cold, ``MYODYN_COMPILE=wait`` (the first call compiles and waits, as before);
3. warm: a later process with the cache of 1 (its first call finds the library by its key).
Reported: wall time to the returned result (the call alone and the whole process; and the process's
own CPU time to the result, which a loaded machine stretches less), which integrator ran, when the library was ready (s after the call started), the build's code generation and compile
times and the compiler's peak memory (the largest compiler process, kB, from ``build.json``). Each
simulation is 1 s of a step and a sine in the excitations, output every 1 ms.

    python benchmarks/first_call.py [MODEL ...]

Results in benchmarks/results/first_call.txt.
"""
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _timing import load_note, write_results  # noqa: E402

MODELS = ["elbow1dof_RigidTendonMuscle", "elbow1dof_DeGrooteFregly2016Muscle", "elbow1dof_Thelen2003Muscle",
          "elbow1dof_Millard2012EquilibriumMuscle", "arm2dof_RigidTendonMuscle", "arm2dof_DeGrooteFregly2016Muscle",
          "arm2dof_Thelen2003Muscle", "arm2dof_Millard2012EquilibriumMuscle"]
#: the issue's targets for the first call, s (elbow, arm2dof)
TARGET = {"elbow1dof": 3.0, "arm2dof": 5.0}

CHILD = r"""
import json, os, sys, time
t_start = float(sys.argv[2])
t0 = time.perf_counter()
import myodyn
from myodyn.compiled import rosenbrock_library
from myodyn.native import build
t_import = time.perf_counter()
model = myodyn.load(sys.argv[1])
t_load = time.perf_counter()
exc = {m: (myodyn.Step(0.2, 0.02, 0.6) if k % 2 == 0 else myodyn.Sine(0.2, 0.1, 2.0))
       for k, m in enumerate(model.muscle_names)}
r = myodyn.simulate(model, exc, t_end=1.0, progress=False)
t_call = time.perf_counter()
out = {"process_to_result": time.time() - t_start, "cpu_to_result": time.process_time(), "import": t_import - t0,
       "load": t_load - t_import,
       "call": t_call - t_load, "method": r.report.method, "message": r.report.message,
       "angle": [r[c].tolist() for c in model.coordinate_names]}
library = rosenbrock_library(model.system)
running = build.running_build(library)
if running is not None:
    out["ready"] = running.wait(timeout=600)
    out["ready_after_call_start"] = time.perf_counter() - t_load
    t1 = time.perf_counter()
    r2 = myodyn.simulate(model, exc, t_end=1.0, progress=False)
    out["second_call"] = time.perf_counter() - t1
    out["second_method"] = r2.report.method
    out["angle2"] = [r2[c].tolist() for c in model.coordinate_names]
out["build"] = library.stats()
print(json.dumps(out))
"""


def run(name, cache, mode):
    """One fresh process: its JSON summary (see CHILD) and its wall time."""
    import time
    env = {**os.environ, "MYODYN_CACHE": cache, "MYODYN_COMPILE": mode, "MYODYN_PROGRESS": "off",
           "PYTHONPATH": str(Path(__file__).resolve().parents[1] / "src") + os.pathsep + os.environ.get("PYTHONPATH", "")}
    t0 = time.time()
    proc = subprocess.run([sys.executable, "-c", CHILD, name, repr(t0)], env=env, capture_output=True, text=True,
                          timeout=1200)
    if proc.returncode != 0:
        raise RuntimeError(f"{name} ({mode}): {proc.stderr.strip()[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(names):
    import numpy as np
    lines = [f"first call of myodyn.simulate per model, fresh processes ({load_note()}); times in s, compiler peak "
             f"memory of the largest compiler process (the units compile in parallel, at most that many times it)"]
    worst = {}
    for name in names:
        cache = tempfile.mkdtemp(prefix="myodyn-first-")
        cold = run(name, cache, "background")
        warm = run(name, cache, "background")          # a later process on the cache the cold run filled
        waited = run(name, tempfile.mkdtemp(prefix="myodyn-first-wait-"), "wait")
        b = cold["build"]
        diff = max(float(np.max(np.abs(np.subtract(a, c)))) for a, c in zip(cold["angle"], cold.get("angle2", cold["angle"])))
        kind = name.split("_")[0]
        worst[kind] = max(worst.get(kind, 0.0), cold["process_to_result"])
        lines.append(
            f"{name:40s} background: call {cold['call']:5.2f} s, process to result {cold['process_to_result']:5.2f} s "
            f"(CPU {cold['cpu_to_result']:4.2f} s; target {TARGET[kind]:g}) by {cold['method']}; library ready {cold.get('ready_after_call_start', float('nan')):5.1f} s "
            f"after the call started (code generation {b.get('codegen_s', float('nan')):.2f} s, compile "
            f"{b.get('compile_s', float('nan')):.1f} s, {b.get('bytes', 0) / 1e6:.2f} MB in {b.get('units', 0)} units "
            f"{' '.join(f for f in b.get('flags', []) if f.startswith('-O'))}, compiler peak "
            f"{b.get('compiler_peak_kb', 0) / 1024:.0f} MB); second call {cold.get('second_call', float('nan')) * 1e3:.1f} ms "
            f"by {cold.get('second_method')}, max angle difference {np.degrees(diff):.1e} deg")
        lines.append(
            f"{'':40s} wait: call {waited['call']:5.2f} s, process to result {waited['process_to_result']:5.2f} s (CPU "
            f"{waited['cpu_to_result']:4.2f} s without the compiler's) by "
            f"{waited['method']} (compile {waited['build'].get('compile_s', float('nan')):.1f} s, compiler peak "
            f"{waited['build'].get('compiler_peak_kb', 0) / 1024:.0f} MB); later process: call {warm['call'] * 1e3:.0f} ms, "
            f"process to result {warm['process_to_result']:.2f} s (CPU {warm['cpu_to_result']:.2f} s) by {warm['method']}")
    lines.append("worst process to result: " + ", ".join(f"{k} {v:.2f} s (target {TARGET[k]:g} s)" for k, v in worst.items()))
    return lines


if __name__ == "__main__":
    names = sys.argv[1:] or MODELS
    write_results(main(names), Path(__file__).parent / "results" / "first_call.txt")

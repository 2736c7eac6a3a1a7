"""Timing summaries shared by the benchmarks: the median of repeated runs with its range, and the
machine's load when they were taken (a loaded machine stretches wall times, ratios measured in the
same run less so)."""
import os
import statistics
import subprocess
import time
from pathlib import Path


def spread(values):
    """(min, median, max) of repeated timings."""
    v = sorted(values)
    return v[0], statistics.median(v), v[-1]


def fmt(values, scale=1.0, unit="s", digits=2):
    """``median unit (min-max of n)``, the values multiplied by ``scale`` (1e3 for ms)."""
    lo, med, hi = spread(values)
    return f"{med * scale:.{digits}f} {unit} ({lo * scale:.{digits}f}-{hi * scale:.{digits}f} of {len(values)})"


def load_note():
    """The 1-minute load average against the core count; says so when the timings were taken under load."""
    load, cores = os.getloadavg()[0], os.cpu_count() or 1
    note = f"load average {load:.2f} on {cores} cores"
    if load > 0.5 * cores:
        note += ": timings taken under load (other processes running), wall times longer than on an idle machine"
    return note


def write_results(lines, out):
    """Print the benchmark's lines and write them to ``out`` (its folder made if needed)."""
    text = "\n".join(lines)
    print(text)
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    Path(out).write_text(text + "\n")


def process_medians(commands, repeats, env=None, cwd=None):
    """Median wall time (s) of each command run as a whole process ``repeats`` times, in turn; a failing
    command raises with the end of its stderr."""
    out = []
    for cmd in commands:
        walls = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            run = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=cwd)
            walls.append(time.perf_counter() - t0)
            if run.returncode != 0:
                raise RuntimeError(f"{' '.join(map(str, cmd))}: {run.stderr.strip()[-800:]}")
        out.append(statistics.median(walls))
    return out


def time_later_calls():
    """Make a model's first call compile and wait (``MYODYN_COMPILE=wait``, inherited by child processes):
    the benchmarks time later calls, which run on the compiled library; the first call on an empty cache
    (CVODES while the library builds in the background) is benchmarks/first_call.py's measurement."""
    os.environ.setdefault("MYODYN_COMPILE", "wait")

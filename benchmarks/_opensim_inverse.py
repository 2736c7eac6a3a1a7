#!/usr/bin/env python3
"""OpenSim side of benchmarks/inverse_vs_opensim.py (imports OpenSim only; run it in its own process).

    python _opensim_inverse.py MODEL.osim MOTION.mot REPEATS

Times InverseDynamicsTool.run() (Muscles excluded, no filter) and AnalyzeTool.run() with
StaticOptimization (exponent 2, muscle physiology, convergence 1e-8) on the motion, each the
median of REPEATS fresh runs (model loading included, as a user running the tool sees it).
Prints JSON {"id_s": ..., "so_s": ...}.
"""
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "reference"))
import make_inverse_references as refs  # noqa: E402


def main():
    import opensim as osim
    model, mot, repeats = sys.argv[1], Path(sys.argv[2]), int(sys.argv[3])
    osim.Logger.removeFileSink()           # no opensim.log in the working directory
    osim.Logger.setLevelString("error")
    out = {}
    for key, run in (("id_s", refs.run_id), ("so_s", refs.run_so)):
        walls = []
        for _ in range(repeats):
            with tempfile.TemporaryDirectory() as work:
                t0 = time.perf_counter()
                run(osim, model, mot, work)
                walls.append(time.perf_counter() - t0)
        out[key] = statistics.median(walls)
        out[key + "_walls"] = walls
    print(json.dumps(out))


if __name__ == "__main__":
    main()

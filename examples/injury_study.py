"""An injury study: a weak flexor, a contracture and a late excitation against the baseline,
a sweep of flexor strength and a Monte Carlo sample, with a report.

Run:  python examples/injury_study.py [OUT_DIR]     (or: myodyn study examples/injury_study.yaml --out DIR)

1. Read ``injury_study.yaml`` (next to this script): every parameter path is checked against the
   model before anything runs.
2. Run the 39 cases (baseline, 3 scenarios, 5 grid points, 30 samples), each journaled as it
   finishes (run it again and nothing is recomputed).
3. Print how far the elbow flexes in each scenario; the folder holds results.csv/.parquet,
   figures, sensitivities and summary.md.
"""
import sys
from pathlib import Path

from myodyn.study import read_study, run

if __name__ == "__main__":
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("injury-study")
    study = read_study(Path(__file__).with_name("injury_study.yaml"))
    table = run(study, out, workers=1, progress=False)        # workers=N: N worker processes
    t = table.set_index("case")
    for case in ["baseline", "weak_flexor", "contracture", "delay"]:
        r = t.loc[case]
        reach = "never reaches 90 deg" if r["time_to_target"] != r["time_to_target"] else \
            f"reaches 90 deg at {r['time_to_target']:.3f} s"
        print(f"{case:12s}: peak {r['peak_angle']:6.1f} deg, final {r['final_angle']:6.1f} deg, {reach}")
    print(f"wrote {out / 'summary.md'}")

"""Elbow flexion under a step of flexor excitation, and what a weaker flexor does.

Run:  python examples/elbow_flexor_step.py [OUT_DIR]

1. Load the course's built-in elbow (upper arm fixed horizontal, forearm on a pin joint,
   one flexor and one extensor, joint-limit springs, gravity).
2. Step the flexor excitation from 0.01 to 0.5 at t = 0.1 s, extensor at rest (0.01).
3. Simulate 1 s from 30 deg, then again with the flexor at half strength (a parameter change:
   the compiled model is reused, nothing recompiles).
4. Print the angles reached and save both runs as CSV and a figure.
"""
import math
import sys
from pathlib import Path

import myodyn

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("example-output")
out.mkdir(parents=True, exist_ok=True)

model = myodyn.load("elbow")
print(model)

excitations = {"flexor": myodyn.Step(time=0.1, before=0.01, after=0.5), "extensor": 0.01}
start = {"elbow_flexion": math.radians(30)}

normal = myodyn.simulate(model, excitations, t_end=1.0, initial=start)
weak = myodyn.simulate(model, excitations, t_end=1.0, initial=start,
                       parameters={"flexor/max_isometric_force": 300.0})

for label, r in (("normal flexor", normal), ("flexor at 50 %", weak)):
    q = [math.degrees(v) for v in r["elbow_flexion"]]
    print(f"{label:>15}: elbow flexion at 0.3 s {q[300]:6.1f} deg, at 1 s {q[-1]:6.1f} deg, "
          f"peak flexor force {r['flexor|tendon_force'].max():5.0f} N  [{r.report}]")

normal.write(out / "elbow_step.csv")
weak.write(out / "elbow_step_weak_flexor.sto")      # opens in OpenSim
normal.plot(out / "elbow_step.png", title="elbow: flexor step to 0.5 at 0.1 s")
print(f"wrote {out}/elbow_step.csv, elbow_step_weak_flexor.sto, elbow_step.png")

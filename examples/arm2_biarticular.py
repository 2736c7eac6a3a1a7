"""What a biarticular muscle does: the biceps long head flexes the shoulder and the elbow.

Run:  python examples/arm2_biarticular.py [OUT_DIR]

The built-in arm2 (shoulder and elbow, six muscles) starts at rest; in each of three runs one
muscle is excited (0.4 for 0.5 s, the others at 0.02): BRA crosses only the elbow, BIClong
crosses both joints, TRIlong crosses both and extends them. The printed angles are the
differences from a run with every muscle at 0.02 (gravity alone moves the arm too), after
0.4 s; a figure of the BIClong run is saved.
"""
import math
import sys
from pathlib import Path

import myodyn

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("example-output")
out.mkdir(parents=True, exist_ok=True)
model = myodyn.load("arm2")
print(model.equations().splitlines()[-4])          # M11 of the two-link mass matrix

start = {"shoulder_elevation": math.radians(10), "elbow_flexion": math.radians(60)}
rest = {m: 0.02 for m in model.muscle_names}
base = myodyn.simulate(model, rest, t_end=0.4, initial=start)
for name in ("BRA", "BIClong", "TRIlong"):
    exc = dict(rest)
    exc[name] = myodyn.PulseTrain(start=0.05, width=0.5, period=1.0, amplitude=0.38, baseline=0.02)
    r = myodyn.simulate(model, exc, t_end=0.4, initial=start)
    ds = math.degrees(r["shoulder_elevation"][-1] - base["shoulder_elevation"][-1])
    de = math.degrees(r["elbow_flexion"][-1] - base["elbow_flexion"][-1])
    print(f"{name:8s}: shoulder {ds:+6.1f} deg, elbow {de:+6.1f} deg (against the muscles at rest)")
    if name == "BIClong":
        r.plot(out / "arm2_biclong.png", title="arm2: BIClong excited")

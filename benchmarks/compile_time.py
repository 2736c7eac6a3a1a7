"""Compile time of the generated C against its size (the first-run estimate of myodyn.progress).

Each model's Rosenbrock library is built in a fresh cache folder (MYODYN_CACHE) and timed; the
ratio seconds per MB of generated C (model.c + the driver) at the flags the build uses is what
:func:`myodyn.progress.compile_estimate` assumes before this machine has recorded compiles of
its own. Results in benchmarks/results/compile_time.txt.

    python benchmarks/compile_time.py [MODEL ...] [--large]

``--large`` adds arm26 with its two ellipsoid wraps taken out (cylinders only, 7.3 MB of C; minutes).
"""
import os
import sys
import tempfile
import time
from pathlib import Path

MODELS = ["elbow1dof_RigidTendonMuscle", "elbow1dof_DeGrooteFregly2016Muscle", "elbow1dof_Thelen2003Muscle",
          "elbow1dof_Millard2012EquilibriumMuscle", "arm2dof_RigidTendonMuscle", "arm2dof_DeGrooteFregly2016Muscle",
          "arm2dof_Thelen2003Muscle", "arm2dof_Millard2012EquilibriumMuscle"]


def arm26_cylinders_only(folder):
    """arm26.osim without its WrapEllipsoid path wraps (a file in ``folder``)."""
    import re
    import myodyn
    text = (myodyn.models.DIR / "arm26.osim").read_text()
    text = re.sub(r'<PathWrap name="[^"]*">\s*<!--[^>]*-->\s*<wrap_object>(TRIlonghh|BIClonghh)</wrap_object>.*?</PathWrap>',
                  "", text, flags=re.S)
    path = Path(folder) / "arm26_cylinders_only.osim"
    path.write_text(text)
    return str(path)


def main(names):
    os.environ["MYODYN_CACHE"] = tempfile.mkdtemp(prefix="myodyn-compile-bench-")
    os.environ["MYODYN_PROGRESS"] = "off"
    import myodyn
    from myodyn import progress
    from myodyn.simulate import _compiled_rosenbrock
    rows = []
    for name in names:
        model = myodyn.load(name)
        name = Path(name).stem
        t0 = time.perf_counter()
        native = _compiled_rosenbrock(model.system)
        wall = time.perf_counter() - t0
        folder = Path(native.path).parent
        mb = sum(f.stat().st_size for f in folder.glob("*.c")) / 1e6
        rec = [r for r in progress._records() if r["bytes"] == round(mb * 1e6)]
        compile_s = rec[-1]["seconds"] if rec else wall
        rows.append((name, mb, wall, compile_s))
        print(f"{name:40s} {mb:7.2f} MB  code generation + compile {wall:6.1f} s, compiler {compile_s:6.1f} s "
              f"({compile_s / mb:5.1f} s/MB)", flush=True)
    return rows


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--large"]
    names = args or list(MODELS)
    if "--large" in sys.argv:
        names.append(arm26_cylinders_only(tempfile.mkdtemp()))
    rows = main(names)
    out = Path(__file__).parent / "results" / "compile_time.txt"
    ran = {r[0] for r in rows}
    kept = [line for line in (out.read_text().splitlines() if out.exists() else [])
            if line.split() and line.split()[0] not in ran and line.endswith(")") and " MB of C " in line]
    lines = kept + [f"{n:40s} {mb:7.2f} MB of C  compiler {s:6.1f} s  {s / mb:5.1f} s/MB  (with code generation "
                    f"{w:6.1f} s)" for n, mb, w, s in rows]
    from myodyn.progress import COMPILE_TIME
    a, c, k = COMPILE_TIME["-O2"]
    lines.append(f"gcc -O2 on this machine (2 cores shared with other jobs); rows of earlier runs kept. "
                 f"myodyn.progress.COMPILE_TIME fit: {a:g} s + {c:g} s x MB^{k:g}")
    for line in lines[:-1]:
        mb, secs = float(line.split()[1]), float(line.split()[6])
        lines[-1] += f"\n  {line.split()[0]}: measured {secs:.1f} s, fit {a + c * mb ** k:.1f} s"
    out.write_text("\n".join(lines) + "\n")
    print(lines[-1])

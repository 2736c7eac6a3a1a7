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
    from myodyn.compiled import compiled_rosenbrock
    rows = []
    for name in names:
        model = myodyn.load(name)
        name = Path(name).stem
        n_records = len(progress._records())
        t0 = time.perf_counter()
        native = compiled_rosenbrock(model.system)
        wall = time.perf_counter() - t0
        records = progress._records()
        if len(records) == n_records:
            print(f"{name}: the same code as an earlier model, skipped")
            continue
        rec = records[-1]
        folder = Path(native.path).parent
        units = sorted(folder.glob("model_*.c"))
        mb = sum(f.stat().st_size for f in units) / 1e6
        big = max(f.stat().st_size for f in units) / 1e6
        rows.append((name, mb, len(units), big, rec["level"], rec["seconds"], wall))
        print(f"{name:40s} {mb:7.2f} MB in {len(units)} units, largest {big:.2f} MB, {rec['level']}: "
              f"compiler {rec['seconds']:6.1f} s (with code generation {wall:6.1f} s)", flush=True)
    return rows


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--large"]
    names = args or list(MODELS)
    if "--large" in sys.argv:
        names.append(arm26_cylinders_only(tempfile.mkdtemp()))
    rows = main(names)
    out = Path(__file__).parent / "results" / "compile_time.txt"
    from myodyn.progress import COMPILE_TIME, _law
    lines = [f"{n:40s} {mb:6.2f} MB of C in {u} units, largest {big:5.2f} MB, {lev}: compiler {s:6.1f} s, fit "
             f"{_law(mb * 1e6, lev):6.1f} s  (with code generation {w:6.1f} s)" for n, mb, u, big, lev, s, w in rows]
    lines.append("gcc 12 on this machine (2 cores shared with other jobs); units compile in parallel, then link with "
                 "the driver. Fit (myodyn.progress.COMPILE_TIME, seconds for all the MB of C): "
                 + "; ".join(f"{lev}: {a:g} s + {c:g} s x MB^{k:g}" for lev, (a, c, k) in COMPILE_TIME.items()))
    out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))

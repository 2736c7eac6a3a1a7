"""Instructions per right-hand side, per Jacobian and per step of the compiled Rosenbrock integration,
counted by valgrind's callgrind (robust on a loaded machine, unlike timings).

One integration per model at the default tolerances, T_END = 2 s, under the sinusoid excitations of
tests/reference/excitations (sines.csv for the elbow, arm_sines.csv for arm2dof): its inputs are
written to a file, and a small C program (compiled here) loads the model's cached library and runs
``myodyn_integrate`` on them under callgrind, so no Python runs under valgrind (seconds, not minutes).
Prints per model the steps, the instructions per call of the right-hand side (model_f0) and of the
Jacobian (model_f1, which also returns f), the driver's own instructions per accepted step
(myodyn_integrate and solve: LU, substitutions, vector work) and the whole integration's. For the rigid
tendon models the SIMM splines are CasADi functions of their own, so only the total covers them.
Results in benchmarks/results/instructions.txt.

    python benchmarks/instructions.py [MODEL ...] [--method rosenbrock|dopri5|auto]

Needs valgrind and a C compiler.
"""
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

MODELS = ["elbow1dof_RigidTendonMuscle", "elbow1dof_DeGrooteFregly2016Muscle", "elbow1dof_Thelen2003Muscle",
          "elbow1dof_Millard2012EquilibriumMuscle", "arm2dof_RigidTendonMuscle", "arm2dof_DeGrooteFregly2016Muscle",
          "arm2dof_Thelen2003Muscle", "arm2dof_Millard2012EquilibriumMuscle"]
EXCITATIONS = Path(__file__).parent.parent / "tests" / "reference" / "excitations"
T_END = 2.0

HARNESS = r"""
#include <stdio.h>
#include <stdlib.h>
#include <dlfcn.h>
typedef int (*integrate_t)(int, int, int, const double*, const double*, int, const double*, const double*, int,
                           const double*, int, const double*, double*, double, double, double, double, long, double*);
int main(int argc, char** argv) {
    void* lib = dlopen(argv[1], RTLD_NOW);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 1; }
    integrate_t integrate = (integrate_t)dlsym(lib, "myodyn_integrate");
    FILE* fp = fopen(argv[2], "rb");
    fseek(fp, 0, SEEK_END); long size = ftell(fp); fseek(fp, 0, SEEK_SET);
    double* d = malloc(size);
    if (fread(d, 1, size, fp) != (size_t)size) return 1;
    fclose(fp);
    int n = d[0], nc = d[1], np = d[2], nseg = d[3], nstop = d[4], nout = d[5];
    double *x0 = d + 11, *p = x0 + n, *seg_t = p + np, *seg_c = seg_t + nseg + 1, *stops = seg_c + (size_t)nseg * nc,
           *tout = stops + nstop;
    double* xout = malloc(sizeof(double) * n * nout);
    double stats[7];
    int status = integrate(atoi(argv[3]), n, nc, x0, p, nseg, seg_t, seg_c, nstop, stops, nout, tout, xout, d[6], d[7], d[8], d[9],
                           (long)d[10], stats);
    printf("%d %.0f %.0f %.0f %.0f %.0f\n", status, stats[0], stats[1], stats[2], stats[3], stats[5]);
    return status;
}
"""


def inputs(name, folder):
    """The model's compiled library and a file with the arguments of one default integration."""
    import myodyn
    from myodyn.compiled import compiled_rosenbrock
    from myodyn.initial import initial_state
    from myodyn.io import read_excitations
    from myodyn.schedule import input_schedule, output_times, segments

    model = myodyn.load(myodyn.models.path(name))
    exc = read_excitations(EXCITATIONS / ("sines.csv" if name.startswith("elbow") else "arm_sines.csv"), model)
    schedule, _, _ = input_schedule(model, exc, None, T_END)
    p = model.parameter_values
    x0 = initial_state(model, None, schedule(0.0)[: model.n_excitations, 0], p)
    native = compiled_rosenbrock(model.system)
    seg_t, seg_c = segments(schedule, T_END)
    stops = np.array(list(schedule.jumps()) + [T_END], float)
    times = output_times(T_END, 0.001)
    rb = myodyn.Rosenbrock()
    seg_c = np.ascontiguousarray(seg_c, float)
    head = [len(x0), seg_c.shape[1], len(p), len(seg_t) - 1, len(stops), len(times),
            rb.rtol, rb.atol, min(rb.initial_step, rb.max_step), rb.max_step, rb.max_steps]
    path = Path(folder) / f"{name}.bin"
    np.concatenate([np.array(head, float), x0, p, seg_t, seg_c.ravel(), stops, times]).tofile(path)
    return native.path, path


def count(harness, lib, args, out, method):
    """(stats: status, steps, rejected, f evaluations, Jacobians, explicit steps), {function: instructions}."""
    from myodyn.native import METHODS
    run = subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", str(harness), str(lib),
                          str(args), str(METHODS[method])], capture_output=True, text=True)
    stats = [int(v) for v in run.stdout.split()]
    text = subprocess.run(["callgrind_annotate", "--inclusive=no", str(out)], capture_output=True, text=True).stdout
    found = {}
    for line in text.splitlines():
        m = re.match(r"\s*([\d,]+) .*?(PROGRAM TOTALS|model_f0|model_f1|myodyn_integrate|solve)\b", line)
        if m is None:        # the drivers are static functions of myodyn_integrate, inlined or not
            m = re.match(r"\s*([\d,]+) .*?(ros4_run|dopri5_run)\b", line)
        if m and m.group(2) not in found:
            found[m.group(2)] = int(m.group(1).replace(",", ""))
    return stats, found


def main(names, method="rosenbrock"):
    folder = Path(tempfile.mkdtemp(prefix="myodyn-instructions-"))
    (folder / "harness.c").write_text(HARNESS)
    harness = folder / "harness"
    subprocess.run(["cc", "-O2", "-o", str(harness), str(folder / "harness.c"), "-ldl"], check=True)
    lines = []
    for name in names:
        lib, args = inputs(name, folder)
        (status, steps, rejected, nf, nj, explicit), ir = count(harness, lib, args, folder / f"{name}.out", method)
        n_rhs = nf - nj
        driver = sum(ir.get(f, 0) for f in ("myodyn_integrate", "solve", "ros4_run", "dopri5_run"))
        jac = f"{ir.get('model_f1', 0) / nj / 1e3:6.2f}k" if nj else "     -"
        line = (f"{name:40s} {method:10s} {steps:5d} steps ({rejected} rejected, {explicit} explicit), {n_rhs:5d} rhs, "
                f"{nj:5d} Jacobians: rhs {ir.get('model_f0', 0) / n_rhs / 1e3:6.2f}k, Jacobian {jac}, "
                f"driver {driver / steps / 1e3:5.2f}k per step, whole integration {ir['PROGRAM TOTALS'] / 1e6:6.1f}M")
        print(line, flush=True)
        lines.append(line)
    return lines


if __name__ == "__main__":
    args = sys.argv[1:]
    method = "rosenbrock"
    if "--method" in args:
        i = args.index("--method")
        method, args = args[i + 1], args[:i] + args[i + 2:]
    lines = main(args or MODELS, method)
    out = Path(__file__).parent / "results" / "instructions.txt"
    out.write_text("\n".join(lines) + "\n(instructions counted by callgrind; 2 s at the default tolerances, "
                   "sines.csv / arm_sines.csv)\n")

"""Where a ``myodyn.simulate`` call's time goes, per phase, for every elbow1dof_* and arm2dof_* model.

The call is the one issue 14 measures: ``myodyn.simulate(model, "exc.csv", t_end=2.0)`` then its
values (``r.values``: states, inputs and outputs at 1 ms), the second call of the process (the
compiled library loaded). Each phase is timed on its own through the public functions the call
runs, in the call's order:

  read        myodyn.io.read_excitations (the CSV file to signals)
  schedule    myodyn.schedule.input_schedule (signals, bounds check, the Schedule)
  initial     myodyn.initial.initial_state (activations, muscle equilibrium)
  integrate   the compiled Rosenbrock library's integrate (states at the output times)
  outputs     ``r.values`` of a fresh result (inputs and outputs over all output times, the table)
  rest        the call with its integration replaced by the states it computes, less read, schedule
              and initial: the Result, the report, checks, the output times, the segment table
  whole       simulate + r.values, as a user calls them

Medians of ``--repeat`` calls (default 21) in ms of this thread's CPU time (``time.thread_time``:
on a shared machine wall times stretch with the load, CPU times much less), or with ``--wall`` of
wall time (``time.perf_counter``). Results in benchmarks/results/profile_call.txt.

    python benchmarks/profile_call.py [MODEL ...] [--repeat N] [--wall]
"""
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _timing import load_note, time_later_calls, write_results  # noqa: E402

MODELS = ["elbow1dof_RigidTendonMuscle", "elbow1dof_DeGrooteFregly2016Muscle", "elbow1dof_Thelen2003Muscle",
          "elbow1dof_Millard2012EquilibriumMuscle", "arm2dof_RigidTendonMuscle", "arm2dof_DeGrooteFregly2016Muscle",
          "arm2dof_Thelen2003Muscle", "arm2dof_Millard2012EquilibriumMuscle"]
EXCITATIONS = Path(__file__).parent.parent / "tests" / "reference" / "excitations"
T_END = 2.0
PHASES = ("read", "schedule", "initial", "integrate", "outputs")


CLOCK = time.thread_time


def _median_ms(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = CLOCK()
        fn()
        times.append(CLOCK() - t0)
    return 1e3 * statistics.median(times)


def profile(name, repeat=21):
    """{phase: ms} for one model (the medians of ``repeat`` calls), and the integrator's name."""
    import myodyn
    from myodyn.compiled import compiled_rosenbrock
    from myodyn.initial import initial_state
    from myodyn.simulate import compiled_method
    from myodyn.io import read_excitations
    from myodyn.schedule import input_schedule, output_times, segments

    model = myodyn.load(myodyn.models.path(name))
    path = EXCITATIONS / ("sines.csv" if name.startswith("elbow") else "arm_sines.csv")
    first = myodyn.simulate(model, path, t_end=T_END)       # the first call: compiles or loads the library
    first.values
    integrator = myodyn.simulate(model, path, t_end=T_END).report.method
    exc = read_excitations(path, model)
    schedule, _, _ = input_schedule(model, exc, None, T_END)
    p = model.parameter_values
    u0 = schedule(0.0)[: model.n_excitations, 0]
    x0 = initial_state(model, None, u0, p)
    times = output_times(T_END, 0.001)
    native = compiled_rosenbrock(model.system)
    seg_t, seg_c = segments(schedule, T_END)
    stops = list(schedule.jumps()) + [T_END]
    rb = myodyn.Rosenbrock()

    def integrate():
        native.integrate(x0, p, seg_t, seg_c, stops, times, rb.rtol, rb.atol, h0=rb.initial_step,
                         max_step=rb.max_step, max_steps=rb.max_steps, method=compiled_method(model.system, rb))

    # the call with its integration replaced by the states it computes: the call's overhead, measured
    # without the integration's own spread
    simulate_module = sys.modules["myodyn.simulate"]          # (myodyn.simulate is also the function)
    X, stats = simulate_module._rosenbrock(model.system, rb, T_END, times, schedule, x0, p)
    real = simulate_module._rosenbrock
    simulate_module._rosenbrock = lambda *args, **kw: (X, stats)
    try:
        overhead = _median_ms(lambda: myodyn.simulate(model, path, t_end=T_END), repeat)
        results = [myodyn.simulate(model, path, t_end=T_END) for _ in range(repeat)]
        row = {"outputs": _median_ms(lambda: results.pop().values, repeat)}
    finally:
        simulate_module._rosenbrock = real
    row.update({"read": _median_ms(lambda: read_excitations(path, model), repeat),
                "schedule": _median_ms(lambda: input_schedule(model, read_excitations(path, model), None, T_END),
                                       repeat),
                "initial": _median_ms(lambda: initial_state(model, None, u0, p), repeat),
                "integrate": _median_ms(integrate, repeat),
                "whole": _median_ms(lambda: myodyn.simulate(model, path, t_end=T_END).values, repeat)})
    row["schedule"] -= row["read"]        # signals read afresh, as in a call (their segment tables not yet built)
    row["rest"] = overhead - row["read"] - row["schedule"] - row["initial"]
    return row, integrator


def main(argv):
    time_later_calls()
    global CLOCK
    repeat = 21
    if "--wall" in argv:
        CLOCK = time.perf_counter
        argv = [a for a in argv if a != "--wall"]
    if "--repeat" in argv:
        i = argv.index("--repeat")
        repeat = int(argv[i + 1])
        argv = argv[:i] + argv[i + 2:]
    names = argv or MODELS
    head = f"{'model':40s} " + " ".join(f"{k:>9s}" for k in (*PHASES, "rest", "whole")) + "  integrator"
    clock = "wall time" if CLOCK is time.perf_counter else "CPU time of the calling thread"
    lines = [f"A second myodyn.simulate(model, CSV, t_end={T_END}) + r.values (1 ms output, default tolerances): "
             f"median of {repeat} calls per phase, ms of {clock}", head]
    for name in names:
        row, integrator = profile(name, repeat)
        lines.append(f"{name:40s} " + " ".join(f"{row[k]:9.3f}" for k in (*PHASES, "rest", "whole"))
                     + f"  {integrator}")
        print(lines[-1], flush=True)
    lines += ["outputs: r.values of a fresh result (the input and output columns); rest: the call without its "
              "integration less read, schedule and initial (the Result and its report, checks, the output times, the "
              "segment table); whole: simulate + r.values", load_note()]
    return lines


if __name__ == "__main__":
    write_results(main(sys.argv[1:]), Path(__file__).parent / "results" / "profile_call.txt")

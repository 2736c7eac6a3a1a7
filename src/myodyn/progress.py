"""What a long computation says while it runs: one ``progress=`` convention for every entry point.

``myodyn.simulate``, ``myodyn.inverse`` and ``myodyn.track`` take ``progress=`` (the command line:
progress lines by default, ``--verbose``, ``--quiet``):

* ``None`` (the default): what the enclosing call or :func:`using` block chose, else the process
  default, the environment variable ``MYODYN_PROGRESS`` (``on``, ``off`` or ``verbose``), else ``on``;
* ``True`` / ``"on"``: progress lines on **stderr** (never stdout, so results piped from stdout stay
  clean): a line when a model's C code starts compiling (its size and the expected time, when the call
  waits for it; that it builds in the background while CVODES integrates, on a default first call) and
  when it is done; one line per stage of a continuation or solve (objective, constraint violation, iterations,
  status, time) and, within a long stage, one every :data:`EVERY` solver iterations but at most one per
  :data:`MIN_INTERVAL` seconds;
* ``False`` / ``"off"``: nothing;
* ``"verbose"``: the lines and the solvers' own output (IPOPT's banner and iteration table, which
  IPOPT writes to stdout);
* a callable: called with each line (a ``str`` without newline) instead of printing it.

Long work in a library that says so on stderr by default is what tqdm-style tools do; a first
compile that takes 15 s, or a solve of minutes, in silence looks like a hang. Inside a
:func:`using` block every call below inherits the choice (a tracking solve's forward replay, a
study's cases: their workers run with progress off, the study draws its own bar).

The compile estimate (:func:`compile_estimate`): seconds = a + c MB^k in the size of the generated C,
with (a, c, k) of :data:`COMPILE_TIME` for the optimisation level used, fitted to the compiles timed
by ``python benchmarks/compile_time.py`` (``benchmarks/results/compile_time.txt``: 0.05 to 7.4 MB; gcc's
time per MB grows with the size of the big functions, 13 s/MB at 0.1 MB, 40 s/MB at 7.4 MB), times
this machine's factor: the median of measured / predicted over its last compiles at that level (each
compile is timed and recorded in the cache folder, ``compile_times.json``), 1 before there are any.
"""
from __future__ import annotations

import contextlib
import contextvars
import json
import os
import sys
import time

#: solver iterations between two progress lines within one stage ...
EVERY = 25
#: ... and at least this many seconds (a stage of 3000 quick iterations: a line per 5 s, not 120 lines)
MIN_INTERVAL = 5.0

#: gcc time to compile MB megabytes of generated C, a + c MB^k seconds: (a, c, k) by optimisation flag, fitted to
#: benchmarks/results/compile_time.txt (gcc 12 -O2; 0.46 MB in 7.6 s, 7.4 MB in 293 s, 0.05 MB in 0.6-1.4 s; the
#: fit predicts 15 min for the 17 MB of arm26 with its ellipsoid wraps, where 23 min were seen before gcc ran
#: out of memory). -O1 (the compiled Rosenbrock's level above native.LARGE_CODE) the same: arm26 with its
#: ellipsoid-wrap loops, 2.2 MB at -O1, took 52 s where the -O2 fit says 60 s; other levels use -O2's
COMPILE_TIME = {"-O2": (0.3, 21.0, 1.32), "-O1": (0.3, 21.0, 1.32)}
#: compile times kept per machine (the estimate takes the median rate of the last ones at the same level)
KEEP = 20

_current = contextvars.ContextVar("myodyn_progress", default=None)


class Reporter:
    """Where progress lines go: ``sink`` (a callable taking one line, or None for nothing) and whether
    the solvers print their own output (``verbose``). Call it with a line."""

    def __init__(self, sink=None, verbose=False):
        self.sink, self.verbose = sink, bool(verbose)

    @property
    def enabled(self) -> bool:
        return self.sink is not None

    def __call__(self, line: str):
        if self.sink is not None:
            self.sink(line)

    def __repr__(self):
        return f"Reporter(sink={self.sink!r}, verbose={self.verbose})"


def _stderr(line):
    print(line, file=sys.stderr, flush=True)


def _from_environment():
    value = os.environ.get("MYODYN_PROGRESS", "on").strip().lower()
    return {"0": False, "off": False, "false": False, "no": False, "quiet": False, "verbose": "verbose"}.get(value, True)


def resolve(progress=None) -> Reporter:
    """The :class:`Reporter` that ``progress`` (see the module docstring) stands for."""
    from .errors import InputError
    if progress is None:
        current = _current.get()
        if current is not None:
            return current
        progress = _from_environment()
    if isinstance(progress, Reporter):
        return progress
    if progress is False or progress == "off":
        return Reporter()
    if progress is True or progress == "on":
        return Reporter(_stderr)
    if progress == "verbose":
        return Reporter(_stderr, verbose=True)
    if callable(progress):
        return Reporter(progress)
    raise InputError(f"progress must be None, True, False, 'on', 'off', 'verbose' or a callable taking one line, "
                     f"got {progress!r}")


def current() -> Reporter:
    """The reporter in force here (see :func:`resolve` with None)."""
    return resolve(None)


@contextlib.contextmanager
def using(progress):
    """``with using(progress):`` every myodyn call inside reports as ``progress`` says (unless it is
    given its own ``progress=``). Yields the :class:`Reporter`."""
    reporter = resolve(progress)
    token = _current.set(reporter)
    try:
        yield reporter
    finally:
        _current.reset(token)


def duration(seconds: float) -> str:
    """``'0.4 s'``, ``'15 s'``, ``'3 min'``, ``'1.5 h'``."""
    if seconds < 10:
        return f"{seconds:.1f} s"
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


# -- compiling -------------------------------------------------------------------------------------
def _level(flags) -> str:
    return next((f for f in flags if f.startswith("-O")), "-O0")


def _records_path():
    from .native import cache_dir
    return cache_dir() / "compile_times.json"


def _records() -> list:
    """This machine's recorded compiles (a list of {"bytes", "level", "seconds"}), [] if none or damaged."""
    try:
        rows = json.loads(_records_path().read_text())
    except (OSError, ValueError):
        return []
    return rows if isinstance(rows, list) else []


def _record(n_bytes, flags, seconds):
    """Append one compile's size and time to this machine's records (best effort: a read-only cache
    just keeps the default rate)."""
    rows = [r for r in _records() if isinstance(r, dict)][-(KEEP - 1):]
    rows.append({"bytes": int(n_bytes), "level": _level(flags), "seconds": round(float(seconds), 3)})
    path = _records_path()
    try:
        tmp = path.with_name(f"{path.name}.{os.getpid()}")
        tmp.write_text(json.dumps(rows))
        os.replace(tmp, path)
    except OSError:
        pass


def _law(n_bytes, level):
    a, c, k = COMPILE_TIME.get(level, COMPILE_TIME["-O2"])
    return a + c * (n_bytes / 1e6) ** k


def compile_estimate(n_bytes: int, flags) -> tuple[float, str]:
    """(seconds, how the figure was made) for compiling ``n_bytes`` of generated C with ``flags``."""
    level = _level(flags)
    a, c, k = COMPILE_TIME.get(level, COMPILE_TIME["-O2"])
    how = f"{a:g} s + {c:g} s x MB^{k:g}, gcc {level} as fitted by benchmarks/compile_time.py"
    factors = sorted(r["seconds"] / _law(r["bytes"], level) for r in _records()
                     if isinstance(r, dict) and r.get("level") == level and isinstance(r.get("seconds"), (int, float))
                     and isinstance(r.get("bytes"), (int, float)) and r["bytes"] > 0)
    factor = factors[len(factors) // 2] if factors else 1.0
    if factors:
        how += (f", times {factor:.2g}, measured / fitted of this machine's last compile" if len(factors) == 1 else
                f", times {factor:.2g}, the median of measured / fitted of this machine's last {len(factors)} compiles")
    return factor * _law(n_bytes, level), how


@contextlib.contextmanager
def compiling(what: str, n_bytes: int, flags, output, alternative: str = "", largest=None, units=1):
    """Say that ``what`` (``n_bytes`` of generated C) compiles now and about how long that takes; at
    the end, how long it took, recorded for the next estimate when ``output`` (the library the
    compiler writes) exists. ``units`` translation units compiled in parallel, the largest of
    ``largest`` bytes: said, but the estimate takes the whole size (on a loaded machine the parallel
    units gained nothing: benchmarks/results/compile_time.txt). ``alternative``: what to use instead
    of waiting."""
    report = current()
    size = n_bytes
    seconds, how = compile_estimate(size, flags)
    split = (f" in {units} units compiled in parallel, the largest {largest / 1e6:.2f} MB"
             if units > 1 and largest is not None else "")
    report(f"compiling {what} ({n_bytes / 1e6:.2f} MB of generated C{split}, {_level(flags)}): about "
           f"{duration(seconds)} ({how}); the run waits for it, nothing integrates meanwhile; once per model, the "
           f"library is cached" + (f"; {alternative}" if alternative else ""))
    t0 = time.perf_counter()
    yield
    took = time.perf_counter() - t0
    if os.path.exists(output):
        _record(size, flags, took)
        report(f"compiled {what} in {duration(took)}")


# -- IPOPT -----------------------------------------------------------------------------------------
def ipopt_print_level() -> int:
    """IPOPT's ``print_level``: 5 (banner and iteration table, on stdout) when verbose, else 0."""
    return 5 if current().verbose else 0


def ipopt_monitor(label: str, n_x: int, n_g: int, n_p: int = 0, every: int = EVERY):
    """(options, monitor) for ``casadi.nlpsol(..., "ipopt", nlp, {**options, ...})``: with the reporter
    in force when the solver is built, one line every ``every`` iterations, at most one per
    :data:`MIN_INTERVAL` s (objective and largest constraint violation, in the NLP's units); ({}, None)
    when it is off. Set ``monitor.bounds =
    (lbg, ubg)`` and call ``monitor.restart()`` before each solve; keep ``monitor`` alive as long as the
    solver. IPOPT's own output: ``"print_level": ipopt_print_level()``."""
    report = current()
    if not report.enabled:
        return {}, None
    import casadi as ca
    import numpy as np

    class Monitor(ca.Callback):
        def __init__(self):
            ca.Callback.__init__(self)
            self.calls, self.bounds, self.last = 0, (-np.inf, np.inf), time.perf_counter()
            self.construct("myodyn_" + "".join(c if c.isalnum() else "_" for c in label) + "_progress", {})

        def get_n_in(self):
            return ca.nlpsol_n_out()

        def get_n_out(self):
            return 1

        def get_name_in(self, i):
            return ca.nlpsol_out(i)

        def get_name_out(self, i):
            return "ret"

        def get_sparsity_in(self, i):
            n = ca.nlpsol_out(i)
            size = {"f": 1, "x": n_x, "lam_x": n_x, "g": n_g, "lam_g": n_g, "p": n_p, "lam_p": n_p}.get(n, 0)
            return ca.Sparsity.dense(size, 1) if size else ca.Sparsity(0, 0)

        def eval(self, arg):
            self.calls += 1
            now = time.perf_counter()
            if self.calls > 1 and now - self.last >= MIN_INTERVAL:     # the first call is iteration 0, the start
                self.last = now
                g = np.asarray(arg[ca.nlpsol_out().index("g")]).ravel()
                lo, hi = self.bounds
                viol = float(np.max(np.maximum(lo - g, g - hi), initial=0.0))
                f = float(arg[ca.nlpsol_out().index("f")])
                report(f"  {label} iteration {(self.calls - 1) * every}: objective {f:.6g}, "
                       f"constraint violation {viol:.3g}")
            return [0]

        def restart(self):
            self.calls, self.last = 0, time.perf_counter()

    monitor = Monitor()
    return {"iteration_callback": monitor, "iteration_callback_step": every}, monitor

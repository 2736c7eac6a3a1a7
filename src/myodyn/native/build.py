"""Building a model's compiled Rosenbrock library once: where it lives, its cache key, and the build
itself, now (the caller waits) or in a background process (the caller integrates with CVODES
meanwhile, :mod:`myodyn.compiled`).

Cache key (:func:`key`): the CasADi functions that go into the library, serialized (a few ms; no code
generation), the text of the modules that turn them into C and compile it (this file,
:mod:`myodyn.native.codegen`, the package's ``__init__.py``, the driver ``rosenbrock.c``), CasADi's
version and the compiler's path. A library is never used for other functions or other generating
code; a change in any of those gives a new key and a new build.

A build writes the library under a temporary name and renames it into place (``os.replace``), so a
reader sees a whole library or none, whichever process built it or stopped mid-build. Builds of the
same library are serialised by an advisory lock on ``build.lock`` in its folder (``fcntl.flock``,
released by the kernel when its holder exits, however it exits): a second builder waits for it
(:meth:`Library.build`) or leaves it alone (the background builder), then finds the library built.

A background build (:meth:`Library.start`) is a separate Python process, started in its own session
(a Ctrl-C in the terminal does not stop it) with the serialized functions in a job file; it generates
the code, compiles it and exits. It is never killed: when the interpreter that started it exits first,
the build goes on to the end (seconds for the shipped elbow and arm2dof models) and the next process
finds the library in the cache; a line on stderr says so at exit (with progress on). The starting
process reaps it (a thread waiting on it) so it leaves no zombie; after an early exit the system's init
adopts and reaps it.
"""
from __future__ import annotations

import atexit
import contextlib
import functools
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from importlib import resources
from pathlib import Path

import casadi as ca

from ..errors import SolverError
from . import codegen

DRIVER = "rosenbrock.c"
#: the explicit method's driver, included into DRIVER where it says ``#include "explicit.c"`` (:func:`driver_source`)
EXPLICIT = "explicit.c"
#: the files whose text decides a library's code (part of its cache key)
GENERATOR = ("__init__.py", "codegen.py", "build.py", DRIVER, EXPLICIT)
#: the library's file name in its cache folder
LIBRARY = "model.so"
#: a background builder's scheduling priority (``os.nice`` increment): the call that waits runs first
BACKGROUND_NICE = 5
#: how long a starting background builder retries the build lock (s) before it leaves the build to its holder
#: (a status check takes the lock for microseconds)
LOCK_RETRY = 0.5

try:
    import fcntl
except ImportError:                     # no advisory locks (Windows): builds are not serialised between processes
    fcntl = None


_FOUND = {}


def compiler() -> str | None:
    """The C compiler used for compiled integrators, or None (looked up once per CC and PATH: a search
    of the PATH costs ~0.1 ms, and every default simulate asks)."""
    key = (os.environ.get("CC"), os.environ.get("PATH"))
    if key not in _FOUND:
        _FOUND[key] = next((shutil.which(n) for n in (key[0], "cc", "gcc", "clang") if n and shutil.which(n)), None)
    return _FOUND[key]


def cache_dir() -> Path:
    """The compile cache: ``MYODYN_CACHE``, else ``~/.cache/myodyn``."""
    return Path(os.environ.get("MYODYN_CACHE", Path.home() / ".cache" / "myodyn"))


def writable_folder(key: str) -> Path:
    """The cache folder for ``key``, made if needed; in the temp folder when the cache is not writable."""
    folder = cache_dir() / key
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        folder = Path(tempfile.gettempdir()) / "myodyn-cache" / key
        folder.mkdir(parents=True, exist_ok=True)
    return folder


@functools.lru_cache(maxsize=None)
def generator_hash() -> str:
    """sha1 of the texts of :data:`GENERATOR` (the code that turns CasADi functions into the library)."""
    h = hashlib.sha1()
    for name in GENERATOR:
        h.update(name.encode() + b"\0" + (resources.files("myodyn.native") / name).read_bytes() + b"\0")
    return h.hexdigest()


def driver_source() -> str:
    """The driver's C text: :data:`DRIVER` with :data:`EXPLICIT` in place of its ``#include`` (one translation
    unit: the explicit method shares the driver's static helpers)."""
    files = resources.files("myodyn.native")
    return (files / DRIVER).read_text().replace(f'#include "{EXPLICIT}"', (files / EXPLICIT).read_text(), 1)


def key(blobs: dict, n_x: int, n_c: int, cc: str) -> str:
    """The cache key of a library: ``blobs`` {role: serialized CasADi function or None} (see
    :class:`Library`), its sizes, the generating code, CasADi's version, the compiler ``cc`` and the processor
    the code is built for (:func:`myodyn.native.codegen.target_flags`)."""
    h = hashlib.sha1()
    for part in ("myodyn-rosenbrock", ca.__version__, generator_hash(), cc, str(n_x), str(n_c),
                 codegen.target_flags()[1]):
        h.update(part.encode() + b"\0")
    for role in sorted(blobs):
        h.update(role.encode() + b"\0" + (b"-" if blobs[role] is None else blobs[role].encode()) + b"\0")
    return h.hexdigest()[:20]


@contextlib.contextmanager
def locked(folder: Path, wait: bool, retry: float = 0.0):
    """The build lock of ``folder``: yields True when held (exclusively), False when another process holds
    it and ``wait`` is False (after retrying for ``retry`` s). Without ``fcntl``, True at once."""
    if fcntl is None:
        yield True
        return
    fd = os.open(folder / "build.lock", os.O_RDWR | os.O_CREAT, 0o644)
    try:
        deadline = time.monotonic() + retry
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX if wait else fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() >= deadline:
                    yield False
                    return
                time.sleep(0.01)
        yield True
    finally:
        os.close(fd)                   # releases the lock


def _units() -> int:
    """How many translation units (compiler processes) to use: the CPUs this process may run on, at most 4."""
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:
        n = os.cpu_count() or 1
    return max(1, min(4, n))


def _wait(proc) -> int:
    """Wait for ``proc`` (a Popen); its peak resident memory in kB (its own and its reaped children's: for
    gcc, the compiler proper cc1), 0 where ``os.wait4`` is missing."""
    if not hasattr(os, "wait4"):
        proc.wait()
        return 0
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    return int(usage.ru_maxrss) // 1024 if sys.platform == "darwin" else int(usage.ru_maxrss)   # bytes there


def compile_units(cc, flags, folder: Path, name: str, units, extra=()) -> tuple[Path, dict]:
    """Compile C ``units`` ([(text, flags)]) in parallel, one process each, and link them with the ``extra``
    files (compiled at ``flags``) into a library in ``folder`` under a temporary name, for the caller to
    rename into place; raises SolverError with the compiler's message on failure. Returns (its path,
    {"compiler_peak_kb": the largest compiler process's peak memory (kB), "units": n})."""
    objects, procs, logs = [], [], []
    for k, (text, unit_flags) in enumerate(units):
        src = folder / f"{name}_{k}.c"
        src.write_text(text)
        obj = folder / f"{name}_{k}.{os.getpid()}.o"
        log = folder / f"{name}_{k}.{os.getpid()}.err"
        objects.append(obj)
        logs.append(log)
        with open(log, "w") as err:        # a file, not a pipe: waiting never blocks on a full pipe
            procs.append(subprocess.Popen([cc, *[f for f in unit_flags if f != "-shared"], "-c", "-o", str(obj),
                                           str(src)], stdout=subprocess.DEVNULL, stderr=err))
    peaks = [_wait(p) for p in procs]
    failed = [log.read_text() for p, log in zip(procs, logs) if p.returncode != 0]
    tmp = folder / f"{name}.{os.getpid()}.so"
    if not failed:
        cmd = [cc, *flags, "-o", str(tmp), *map(str, objects), *map(str, extra), "-lm"]
        run = subprocess.run(cmd, capture_output=True, text=True)
        if run.returncode != 0:
            failed = [run.stderr]
    for f in (*objects, *logs):
        f.unlink(missing_ok=True)
    if failed:
        tmp.unlink(missing_ok=True)
        raise SolverError(f"compiling {name} failed ({cc} {' '.join(flags)}): {failed[0].strip()[-500:]}")
    return tmp, {"compiler_peak_kb": max(peaks), "units": len(units)}


class Library:
    """One model's compiled Rosenbrock library: the CasADi functions that go into it, its cache folder
    (by :func:`key`) and file :attr:`path`, and how to build it (:meth:`build` now, :meth:`start` in the
    background). ``rhs`` (t, x, c, p) -> x'; ``held``: (rhs_held (t, x, c, p, h) -> x', values x -> h) for the
    Jacobian with some results held fixed (``System.held``); ``functions``: {key: casadi.Function} compiled
    into the same library with a loop over columns, e.g. the outputs (t, x, u, p) -> y, and ``once`` the same
    for functions evaluated once per call, e.g. the initial equilibrium (see :func:`myodyn.native.codegen.generate`)."""

    def __init__(self, rhs: ca.Function, n_x: int, n_c: int, held=None, functions=None, once=None,
                 folder: Path | None = None, blobs: dict | None = None):
        """``folder`` and ``blobs`` (the functions serialized, as :attr:`blobs`): given by the background
        builder, which has them from its job."""
        self.cc = compiler()
        if self.cc is None:
            raise SolverError("the Rosenbrock integrator needs a C compiler (cc, gcc or clang) on the PATH; "
                              "use myodyn.Adaptive() (CVODES) instead")
        self.rhs, self.n_x, self.n_c, self.held = rhs, int(n_x), int(n_c), held
        self.functions, self.once = dict(functions or {}), dict(once or {})
        self.blobs = blobs or {"rhs": rhs.serialize(), "held_rhs": held[0].serialize() if held else None,
                               "held_values": held[1].serialize() if held else None,
                               **{f"function {k}": f.serialize() for k, f in self.functions.items()},
                               **{f"once {k}": f.serialize() for k, f in self.once.items()}}
        self.key = key(self.blobs, self.n_x, self.n_c, self.cc)
        self._folder = None if folder is None else Path(folder)

    @property
    def folder(self) -> Path:
        """The library's cache folder: ``cache_dir()`` / key as the cache is now (``MYODYN_CACHE`` may change
        within a process), made if needed; the background builder's is given."""
        return writable_folder(self.key) if self._folder is None else self._folder

    @property
    def path(self) -> Path:
        """The library file (it appears by rename, whole)."""
        return self.folder / LIBRARY

    def ready(self) -> bool:
        """Whether the library is built (a whole file: it appears by rename)."""
        return self.path.exists()

    def error(self) -> str | None:
        """The compiler's message when an earlier build of this library failed (``build.error``), else None."""
        try:
            return (self.folder / "build.error").read_text()
        except OSError:
            return None

    def building(self) -> bool:
        """Whether a process (this one's background builder or any other) holds the build lock now."""
        with locked(self.folder, wait=False) as free:
            return not free

    def stats(self) -> dict:
        """What the last build recorded (``build.json``: seconds of code generation and of compiling, bytes
        of C, units, flags, the compiler's peak memory in kB, start and end times), {} if none."""
        try:
            return json.loads((self.folder / "build.json").read_text())
        except (OSError, ValueError):
            return {}

    def build(self, report: bool = True) -> Path:
        """The library's path, built now if needed; waits for a build of it in progress elsewhere (a
        background builder). ``report``: progress lines (the compile's size and expected time)."""
        from .. import progress as _progress
        if self.ready():
            return self.path
        with locked(self.folder, wait=False) as got:
            if got:
                return self._build_locked(report)
        if report:
            _progress.current()("waiting for the model's compiled library, being built in the background "
                                f"({self.folder})")
        with locked(self.folder, wait=True):
            return self._build_locked(report)

    def _build_locked(self, report: bool) -> Path:
        """Generate, compile, link and rename into place, with the build lock held; a library built
        meanwhile is taken as it is."""
        from .. import progress as _progress
        if self.ready():
            return self.path
        started = time.time()
        t0 = time.perf_counter()
        hot, cold, single, _ = codegen.generate(self.rhs, self.n_x, self.n_c, self.held, self.functions, self.once)
        flags = codegen.flags_for(hot)
        driver = driver_source()
        # the generated functions in parallel translation units (compile time grows faster than the size), the
        # integrator's (hot) and the others (cold) apart, the driver in a unit of its own
        n = _units()
        units = [(u, flags) for u in codegen.split_units(hot, n)]
        if cold:
            units += [(u, flags) for u in codegen.split_units(cold, min(n, 1 + len(cold) // codegen.COLD_UNIT))]
        if single:
            units.append((single, [*codegen.ONCE_LEVEL, *(f for f in flags if not f.startswith(("-O", "-finline")))]))
        units.append((driver, codegen.driver_flags(flags, self.n_x)))
        code_bytes = len(hot) + len(cold) + len(single) + len(driver)
        largest = max(len(u) for u, _ in units)
        generated = time.perf_counter() - t0
        context = (_progress.compiling("the model for the Rosenbrock integrator", code_bytes, flags,
                                       self.path, "CVODES needs no compiler: integrator=myodyn.Adaptive(), "
                                       "--integrator bdf", largest=largest, units=len(units))
                   if report else contextlib.nullcontext())
        t1 = time.perf_counter()
        try:
            with context:
                tmp, info = compile_units(self.cc, flags, self.folder, "model", units)
                compiled = time.perf_counter() - t1
                (self.folder / "build.error").unlink(missing_ok=True)
                _write(self.folder / "build.json", json.dumps({
                    "codegen_s": round(generated, 3), "compile_s": round(compiled, 3),
                    "bytes": code_bytes, "cold_bytes": len(cold), "once_bytes": len(single), "units": info["units"],
                    "largest_unit_bytes": largest, "flags": flags,
                    "compiler_peak_kb": info["compiler_peak_kb"], "started": started, "finished": time.time(),
                    "pid": os.getpid()}))
                os.replace(tmp, self.path)          # last: a library in place has its build.json
        except SolverError as e:
            _write(self.folder / "build.error", str(e))
            raise
        if not report:                 # the progress context records the compile time itself
            _progress._record(code_bytes, flags, compiled)
        return self.path

    def start(self) -> "Background":
        """Build the library in a background process (see the module docstring); returns its
        :class:`Background`, the one already running in this process if there is one."""
        running = _BUILDS.get(self.path)
        if running is not None and running.running():
            return running
        job = self.folder / f"job.{os.getpid()}.{time.monotonic_ns()}.json"
        _write(job, json.dumps({"key": self.key, "folder": str(self.folder), "n_x": self.n_x, "n_c": self.n_c,
                                "cc": self.cc, "blobs": self.blobs}))
        root = str(Path(__file__).resolve().parents[2])     # the folder holding this myodyn package
        env = {**os.environ, "MYODYN_PROGRESS": "off"}
        proc = subprocess.Popen(
            [sys.executable, "-c", "import sys; sys.path.insert(0, sys.argv[1]); "
             "from myodyn.native.build import main; sys.exit(main(sys.argv[2:]))", root, str(job)],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
            start_new_session=True, close_fds=True)
        from .. import progress as _progress
        build = _BUILDS[self.path] = Background(self, proc, _progress.current())
        threading.Thread(target=proc.wait, name=f"myodyn-build-{proc.pid}", daemon=True).start()   # reaps it
        _at_exit()
        return build


class Background:
    """A background build of a :class:`Library`: ``library``, ``proc`` (its Popen), ``started``
    (perf_counter s) and the progress reporter in force when it started (for the exit note)."""

    def __init__(self, library: Library, proc, reporter):
        self.library, self.proc, self.reporter, self.started = library, proc, reporter, time.perf_counter()
        self.announced_done = False        # whether a call has said it now uses the library

    def running(self) -> bool:
        return self.proc.poll() is None

    def wait(self, timeout: float | None = None) -> bool:
        """Wait for the library (this build or one by another process) up to ``timeout`` s; True when built."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while not self.library.ready():
            if not self.running() and not self.library.building():
                return self.library.ready()
            if deadline is not None and time.monotonic() >= deadline:
                return False
            time.sleep(0.02)
        return True


#: this process's background builds by library path (the key in a cache folder)
_BUILDS: dict = {}


def running_build(library: Library) -> Background | None:
    """This process's background build of ``library`` (running or ended), None if it started none."""
    return _BUILDS.get(library.path)


@functools.lru_cache(maxsize=None)
def _at_exit():
    atexit.register(_note_running_builds)


def _note_running_builds():
    """At interpreter exit: say which background builds are still running (they finish on their own)."""
    for build in _BUILDS.values():
        if build.running():
            build.reporter(f"myodyn: the compiled library of a model is still building in the background (pid "
                           f"{build.proc.pid}, started {time.perf_counter() - build.started:.1f} s ago); it finishes "
                           f"on its own and later runs use it ({build.library.folder})")


def _write(path: Path, text: str):
    """Write ``text`` to ``path`` via a temporary name (a reader sees the old file or the new one)."""
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def main(argv) -> int:
    """The background builder: ``argv`` = [job file]. Builds the library the job describes unless another
    process holds its build lock or it is built already; 0 when built or left to another builder, 1 when
    the compiler failed (its message in ``build.error``), 2 for a job this myodyn cannot build."""
    job_path = Path(argv[0])
    try:
        job = json.loads(job_path.read_text())
        folder = Path(job["folder"])
        if BACKGROUND_NICE and hasattr(os, "nice"):
            os.nice(BACKGROUND_NICE)
        with locked(folder, wait=False, retry=LOCK_RETRY) as got:
            if not got or (folder / LIBRARY).exists():
                return 0
            blobs = job["blobs"]
            if key(blobs, job["n_x"], job["n_c"], job["cc"]) != job["key"] or compiler() != job["cc"]:
                # another myodyn (generating code) or another compiler than the starting process's
                _write(folder / "build.error", f"background build: job {job_path} (key {job['key']}, compiler "
                       f"{job['cc']}) was made by another myodyn or CasADi, or this process finds compiler {compiler()}")
                return 2
            fn = {role: None if text is None else ca.Function.deserialize(text) for role, text in blobs.items()}
            held = (fn["held_rhs"], fn["held_values"]) if fn["held_rhs"] is not None else None
            functions = {role[len("function "):]: f for role, f in fn.items() if role.startswith("function ")}
            once = {role[len("once "):]: f for role, f in fn.items() if role.startswith("once ")}
            library = Library(fn["rhs"], job["n_x"], job["n_c"], held, functions, once, folder=folder, blobs=blobs)
            try:
                library._build_locked(report=False)
            except SolverError:
                return 1
            return 0
    finally:
        job_path.unlink(missing_ok=True)

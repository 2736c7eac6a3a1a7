"""Compiled integrators: the model's functions as CasADi-generated C, with a C driver, built
once per model with the system's C compiler and cached on disk (``MYODYN_CACHE`` or
``~/.cache/myodyn``). Needs a C compiler (``cc``/``gcc``); callers fall back to CVODES without one.
Large generated code is split into translation units compiled in parallel (:func:`split_units`).
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import re
import shutil
import subprocess
from importlib import resources
from pathlib import Path

import casadi as ca
import numpy as np

from .. import progress as _progress
from ..errors import SolverError

DRIVER = "rosenbrock.c"
#: generated model code (bytes) above which the compiled integrator is built with -O1 instead of -O2
LARGE_CODE = 400_000
#: optimisation of the functions evaluated once per call (the initial equilibrium): their own unit,
#: compiled in parallel with the model's; -O1 compiles in about half the time of -O2, and the
#: equilibrium of the Millard elbow takes ~0.1 ms either way
ONCE_LEVEL = ["-O1"]


def compiler() -> str | None:
    """The C compiler used for compiled integrators, or None."""
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def cache_dir() -> Path:
    return Path(os.environ.get("MYODYN_CACHE", Path.home() / ".cache" / "myodyn"))


def _build(code: str, name: str, extra_sources=()) -> Path:
    """Compile C ``code`` (plus ``extra_sources``: [(file name, text)]) into a shared library in
    the cache folder keyed by the sources, compiler and flags; returns its path (built once)."""
    cc = compiler()
    if cc is None:
        raise SolverError("compiled functions need a C compiler (cc, gcc or clang) on the PATH")
    flags = ["-O2", "-fno-math-errno", "-shared", "-fPIC"]
    key = hashlib.sha1((code + "".join(t for _, t in extra_sources) + cc + " ".join(flags)).encode()).hexdigest()[:20]
    folder = cache_dir() / key
    lib = folder / f"{name}.so"
    if lib.exists():
        return lib
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:            # no writable cache: build in the temp folder
        import tempfile
        folder = Path(tempfile.gettempdir()) / "myodyn-cache" / key
        lib = folder / f"{name}.so"
        folder.mkdir(parents=True, exist_ok=True)
        if lib.exists():
            return lib
    (folder / f"{name}.c").write_text(code)
    for fname, text in extra_sources:
        (folder / fname).write_text(text)
    tmp = folder / f"{name}.{os.getpid()}.so"
    cmd = [cc, *flags, "-o", str(tmp), str(folder / f"{name}.c"), *(str(folder / f) for f, _ in extra_sources), "-lm"]
    with _progress.compiling(f"the model's {name}", len(code) + sum(len(t) for _, t in extra_sources), flags, tmp):
        run = subprocess.run(cmd, capture_output=True, text=True)
    if run.returncode != 0:
        raise SolverError(f"compiling {name} failed ({' '.join(cmd)}): {run.stderr.strip()[-500:]}")
    os.replace(tmp, lib)
    return lib


def _inline_fmin_fmax(code: str) -> str:
    """Generated C with CasADi's casadi_fmax / casadi_fmin as comparisons instead of calls of
    libm's fmax / fmin (which gcc does not inline without -ffinite-math-only): the same values as
    glibc's, bit for bit: the other argument when one is NaN, x when x == y (so -0 and +0 keep
    glibc's order). The Millard models' clamps make ~500 such calls per right-hand side and
    Jacobian, ~4 % of the integration time (as a static inline function gcc makes it slower)."""
    for name, op in (("fmax", ">="), ("fmin", "<=")):
        code = code.replace(f"  return {name}(x, y);", f"  return (x {op} y || y != y) ? x : y;")
    return code


_DEFINITION = re.compile(r"^/\* [^\n]*\*/\nstatic int (casadi_f\d+)\(const casadi_real\*\* arg, casadi_real\*\* res, "
                         r"casadi_int\* iw, casadi_real\* w, int mem\) \{\n", re.M)
_HELPER = re.compile(r"^(casadi_real|casadi_int|void|int) (casadi_\w+\()", re.M)
_EXPORT = re.compile(r"^CASADI_SYMBOL_EXPORT [^\n]*\{(?:[^{}]*)\}\n", re.M)
_PROTOTYPE = "int %s(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem);\n"


def split_units(code: str, n: int) -> list[str]:
    """CasADi-generated C as ``n`` translation units that compile in parallel and link into one library:
    the shared preamble (constants, helper functions made static) in each, CasADi's internal functions
    ``casadi_fN`` made external and spread over the units by size (with prototypes for all in each), the
    exported entry points in the first. The code as one unit when it has no internal functions."""
    found = list(_DEFINITION.finditer(code))
    if n < 2 or len(found) < 2:
        return [code]
    pre = _HELPER.sub(r"static \1 \2", code[:found[0].start()])
    bodies, exported, pos = [], [], found[0].start()
    for m in found:
        exported.append(code[pos:m.start()])
        end = code.index("\n}\n", m.end()) + 3
        bodies.append((m.group(1), code[m.start():end].replace("\nstatic int casadi_f", "\nint casadi_f", 1)))
        pos = end
    exported.append(code[pos:])
    head = "".join(_PROTOTYPE % name for name, _ in bodies)
    units = [[] for _ in range(n)]
    sizes = [0] * n
    units[0].append("".join(exported))
    sizes[0] += len(units[0][0])
    for name, body in sorted(bodies, key=lambda b: -len(b[1])):       # largest first, to the smallest unit
        k = sizes.index(min(sizes))
        units[k].append(body)
        sizes[k] += len(body)
    plain = _EXPORT.sub("", pre)
    return [(pre if k == 0 else plain) + head + "".join(u) for k, u in enumerate(units)]


def _compile_units(cc, flags, folder, name, units, extra=(), levels=None):
    """Compile C ``units`` (texts) in parallel, one process each, and link them with the ``extra`` files into
    folder/name.so (via a temporary name); raises SolverError with the compiler's message on failure.
    ``levels``: per unit, the optimisation flags that replace those (-O...) in ``flags``."""
    objects, procs = [], []
    for k, text in enumerate(units):
        src = folder / f"{name}_{k}.c"
        src.write_text(text)
        obj = folder / f"{name}_{k}.{os.getpid()}.o"
        objects.append(obj)
        unit_flags = [f for f in flags if f != "-shared"]
        if levels is not None:
            unit_flags = [*levels[k], *[f for f in unit_flags if not f.startswith(("-O", "-finline"))]]
        procs.append(subprocess.Popen([cc, *unit_flags, "-c", "-o", str(obj), str(src)],
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
    errors = [p.communicate()[1] for p in procs]
    failed = [e for p, e in zip(procs, errors) if p.returncode != 0]
    tmp = folder / f"{name}.{os.getpid()}.so"
    if not failed:
        cmd = [cc, *flags, "-o", str(tmp), *map(str, objects), *map(str, extra), "-lm"]
        run = subprocess.run(cmd, capture_output=True, text=True)
        if run.returncode != 0:
            failed = [run.stderr]
    for obj in objects:
        obj.unlink(missing_ok=True)
    if failed:
        raise SolverError(f"compiling {name} failed ({cc} {' '.join(flags)}): {failed[0].strip()[-500:]}")
    os.replace(tmp, folder / f"{name}.so")


def _units() -> int:
    """How many translation units (compiler processes) to use: the CPUs this process may run on, at most 4."""
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:
        n = os.cpu_count() or 1
    return max(1, min(4, n))


_MAP_LOOP = """
int %(name)s_map(long long ncol, const double** in, const long long* stride, double** out, const long long* ostride) {
    casadi_int sz_arg, sz_res, sz_iw, sz_w;
    %(name)s_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
    const double** arg = malloc(sizeof(double*) * (sz_arg + 1));
    double** res = malloc(sizeof(double*) * (sz_res + 1));
    casadi_int* iw = malloc(sizeof(casadi_int) * (sz_iw + 1));
    double* w = malloc(sizeof(double) * (sz_w + 1));
    for (long long j = 0; j < ncol; j++) {
        for (int k = 0; k < %(n_in)d; k++) arg[k] = in[k] + j * stride[k];
        for (int k = 0; k < %(n_out)d; k++) res[k] = out[k] + j * ostride[k];
        %(name)s(arg, res, iw, w, 0);
    }
    free(arg); free(res); free(iw); free(w);
    return 0;
}
"""


class MappedFunction:
    """A CasADi function compiled to C with a loop over columns: ``f(*inputs)`` with input k of
    shape (rows_k, n_col) or (rows_k,) (the same for every column) returns the outputs as
    (rows, n_col) arrays; no per-column Python or CasADi overhead."""

    def __init__(self, lib, name, f):
        self.name, self._fn = name, getattr(lib, f"{name}_map")
        self._fn.restype = ctypes.c_int
        self.rows_in = [f.numel_in(k) for k in range(f.n_in())]
        self.rows_out = [f.numel_out(k) for k in range(f.n_out())]

    def __call__(self, *inputs):
        if len(inputs) != len(self.rows_in):
            raise ValueError(f"{self.name}: expected {len(self.rows_in)} inputs, got {len(inputs)}")
        arrays, ncol = [], 1
        for k, (a, rows) in enumerate(zip(inputs, self.rows_in)):
            a = np.asarray(a, dtype=float)
            if a.ndim == 0 or (a.ndim == 1 and rows != 1) or (a.ndim == 2 and a.shape[1] == 1):
                a = a.reshape(rows, 1)
            elif a.ndim == 1:
                a = a.reshape(1, -1)
            if a.shape[0] != rows:
                raise ValueError(f"{self.name}: input {k} must have {rows} rows, got {a.shape}")
            arrays.append(np.ascontiguousarray(a.T))      # column j is contiguous
            ncol = max(ncol, a.shape[1])
        outs = [np.zeros((ncol, rows)) for rows in self.rows_out]
        dpp = ctypes.POINTER(ctypes.c_double)
        in_ptr = (dpp * len(arrays))(*[a.ctypes.data_as(dpp) for a in arrays])
        stride = (ctypes.c_longlong * len(arrays))(*[rows if a.shape[0] > 1 else 0
                                                     for a, rows in zip(arrays, self.rows_in)])
        out_ptr = (dpp * max(1, len(outs)))(*[o.ctypes.data_as(dpp) for o in outs])
        ostride = (ctypes.c_longlong * max(1, len(outs)))(*self.rows_out)
        for a in arrays:
            if a.shape[0] not in (1, ncol):
                raise ValueError(f"{self.name}: inputs have {a.shape[0]} and {ncol} columns")
        self._fn(ctypes.c_longlong(ncol), in_ptr, stride, out_ptr, ostride)
        return [o.T for o in outs]


def compiled_functions(functions: dict) -> dict:
    """CasADi functions as generated C with a column loop, compiled once (cached on disk):
    {name: casadi.Function} in, {name: :class:`MappedFunction`} out (same inputs and outputs,
    evaluated over many columns at once)."""
    renamed = {}
    for i, (k, f) in enumerate(functions.items()):
        args = f.sx_in() if f.is_a("SXFunction") else f.mx_in()
        renamed[k] = ca.Function(f"myodyn_f{i}", args, f.call(args))
    cg = ca.CodeGenerator("functions.c", {"with_header": False, "casadi_real": "double",
                                          "casadi_int": "long long int"})
    for f in renamed.values():
        cg.add(f)
    code = cg.dump() + "#include <stdlib.h>\n" + "".join(
        _MAP_LOOP % {"name": f.name(), "n_in": f.n_in(), "n_out": f.n_out()} for f in renamed.values())
    lib = ctypes.CDLL(str(_build(code, "functions")))
    return {k: MappedFunction(lib, f.name(), f) for k, f in renamed.items()}


#: reasons for a nonzero status of the C integrators
STATUS_MESSAGES = {1: "too many steps", 2: "step size fell below 1e-14 s", 3: "singular iteration matrix",
                   4: "non-finite state"}


def generate(rhs: ca.Function, n_x: int, n_c: int, held=None, functions=None):
    """The C code of a :class:`CompiledRosenbrock` library (without its driver) and the extra functions
    it holds, {key: the renamed casadi.Function}: the right-hand side ``myodyn_rhs`` and the Jacobian
    ``myodyn_jac`` (see :class:`CompiledRosenbrock`), then each of ``functions`` as ``myodyn_<key>``
    with a loop over columns (``myodyn_<key>_map``)."""
    t, x, c, p = (ca.SX.sym(n, *sh) for n, sh in (("t", (1,)), ("x", (n_x,)), ("c", (n_c,)),
                                                 ("p", (rhs.size1_in(3),))))
    f = rhs(t, x, c, p)
    # common subexpressions (e.g. a muscle's lengths shared by its curves) computed once: ~10 %
    # fewer instructions in the Millard models, the same values
    f_rhs = ca.Function("myodyn_rhs", [t, x, c, p], [ca.cse(f)])
    if held is None:
        jx, jt = ca.jacobian(f, x), ca.jacobian(f, t)
    else:
        # the Jacobian with the ellipsoid wraps' results held fixed (see System.held): (rhs_held, values)
        rhs_held, values = held
        h = ca.SX.sym("h", rhs_held.size1_in(4))
        fh = rhs_held(t, x, c, p, h)
        jx, jt = ca.substitute([ca.jacobian(fh, x), ca.jacobian(fh, t)], [h], [values(x)])
    f_jac = ca.Function("myodyn_jac", [t, x, c, p], ca.cse([ca.densify(jx), ca.densify(jt), f]))
    return _generated([f_rhs, f_jac], functions)


def _generated(fixed, functions, name="model"):
    """C code of casadi.Functions ``fixed`` (as named) and ``functions`` {key: f} (as ``myodyn_<key>``, each
    with its column loop ``myodyn_<key>_map``), and {key: the renamed function}; CasADi's own exported
    helpers are prefixed ``name``."""
    cg = ca.CodeGenerator(f"{name}.c", {"with_header": False, "casadi_real": "double", "casadi_int": "long long int"})
    for f in fixed:
        cg.add(f)
    mapped = {}
    for key, fn in (functions or {}).items():
        args = fn.sx_in() if fn.is_a("SXFunction") else fn.mx_in()
        mapped[key] = ca.Function(f"myodyn_{key}", args, ca.cse(fn.call(args)))
        cg.add(mapped[key])
    code = _inline_fmin_fmax(cg.dump())
    if mapped:
        code += "#include <stdlib.h>\n" + "".join(_MAP_LOOP % {"name": g.name(), "n_in": g.n_in(), "n_out": g.n_out()}
                                                  for g in mapped.values())
    return code, mapped


class CompiledRosenbrock:
    """Compiled drivers bound to one system: ``integrate`` (adaptive Rosenbrock) and ``rk4``."""

    def __init__(self, rhs: ca.Function, n_x: int, n_c: int, held=None, functions=None, once=None):
        """``rhs`` (t, x, c, p) -> x'; ``held``: (rhs_held, values) to form the Jacobian with some results
        held fixed (see ``System.held``); ``functions``: {key: casadi.Function} compiled into the same
        library, each evaluated over many columns in one call by ``self.functions[key]`` (a
        :class:`MappedFunction`), e.g. the outputs (t, x, u, p) -> y; ``once``: the same for functions
        evaluated once per call (the initial equilibrium), compiled as a unit of their own at ``ONCE_LEVEL``."""
        cc = compiler()
        if cc is None:
            raise SolverError("the Rosenbrock integrator needs a C compiler (cc, gcc or clang) on the PATH; "
                              "use myodyn.Adaptive() (CVODES) instead")
        code, mapped = generate(rhs, n_x, n_c, held, functions)
        side, side_mapped = _generated([], once, "once") if once else ("", {})
        side = _HELPER.sub(r"static \1 \2", side)      # its helpers private to its unit (the model's have their own)
        mapped.update(side_mapped)
        driver = (resources.files("myodyn.native") / DRIVER).read_text()
        # -O1 compiles 40 % faster but runs 20-35 % slower; the build is cached. Past LARGE_CODE bytes (arm26
        # with its wraps: 2 MB) -O1: -O2 takes twice as long (100 s vs 53 s) for the same speed there (the
        # wrap loops' calls dominate). -fno-math-errno lets sqrt be one instruction (no errno): 25 % less
        # time per step, bitwise the same results
        # With -O1, -finline-small-functions inlines CasADi's helpers (casadi_sq, casadi_fmax, casadi_copy: ~2M
        # calls per arm26 right-hand side): 14 % fewer instructions there, the same compile time, bitwise the same
        level = ["-O1", "-finline-small-functions"] if len(code) > LARGE_CODE else ["-O2"]
        flags = [*level, "-fno-math-errno", "-shared", "-fPIC"]
        key = hashlib.sha1((code + side + driver + cc + " ".join(flags + ONCE_LEVEL)).encode()).hexdigest()[:20]
        folder = cache_dir() / key
        lib = folder / "model.so"
        if not lib.exists():
            try:
                folder.mkdir(parents=True, exist_ok=True)
            except OSError:            # no writable cache: build in the temp folder
                import tempfile
                folder = Path(tempfile.gettempdir()) / "myodyn-cache" / key
                lib = folder / "model.so"
                folder.mkdir(parents=True, exist_ok=True)
            (folder / DRIVER).write_text(driver)
            # the generated functions in parallel translation units (compile time grows faster than the size)
            units = split_units(code, _units())
            levels = [level] * len(units) + ([ONCE_LEVEL] if side else [])
            with _progress.compiling("the model for the Rosenbrock integrator", len(code) + len(side) + len(driver),
                                     flags, lib, "CVODES needs no compiler: integrator=myodyn.Adaptive(), --integrator bdf",
                                     largest=max(map(len, units)), units=len(units)):
                _compile_units(cc, flags, folder, "model", units + ([side] if side else []), [folder / DRIVER], levels)
        self.lib = ctypes.CDLL(str(lib))
        fn = self.lib.myodyn_integrate
        dp = ctypes.POINTER(ctypes.c_double)
        fn.argtypes = [ctypes.c_int, ctypes.c_int, dp, dp, ctypes.c_int, dp, dp, ctypes.c_int, dp, ctypes.c_int, dp, dp,
                       ctypes.c_double, ctypes.c_double, ctypes.c_double, ctypes.c_double, ctypes.c_long, dp]
        fn.restype = ctypes.c_int
        rk = self.lib.myodyn_rk4
        rk.argtypes = [ctypes.c_int, ctypes.c_int, dp, dp, ctypes.c_int, dp, dp, ctypes.c_int, dp, dp,
                       ctypes.c_double, dp]
        rk.restype = ctypes.c_int
        bt = self.lib.myodyn_integrate_batch
        bt.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_int, dp, dp, ctypes.c_int, dp, dp,
                       ctypes.c_int, dp, ctypes.c_int, dp, dp, ctypes.c_double, ctypes.c_double, ctypes.c_double,
                       ctypes.c_double, ctypes.c_long, dp, ctypes.POINTER(ctypes.c_int)]
        bt.restype = ctypes.c_int
        self._fn, self._rk4, self._batch, self.n_x, self.n_c, self.path = fn, rk, bt, n_x, n_c, lib
        self.functions = {k: MappedFunction(self.lib, f.name(), f) for k, f in mapped.items()}
        self.outputs = self.functions.get("outputs")

    def integrate(self, x0, p, seg_t, seg_c, stops, tout, rtol, atol, h0=1e-4, max_step=np.inf, max_steps=10_000_000):
        """States at ``tout`` (n_x, n_out) and stats. Segments: boundaries (n_seg + 1,) and
        coefficients (n_seg, n_c); ``stops``: increasing times where a step must end (jumps, the end)."""
        def ptr(a):
            return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        x0 = np.ascontiguousarray(x0, dtype=float)
        p = np.ascontiguousarray(p, dtype=float)
        seg_t = np.ascontiguousarray(seg_t, dtype=float)
        seg_c = np.ascontiguousarray(seg_c, dtype=float)
        tout = np.ascontiguousarray(tout, dtype=float)
        stops = np.ascontiguousarray(stops, dtype=float)
        xout = np.full((tout.size, self.n_x), np.nan)
        stats = np.zeros(5)
        status = self._fn(self.n_x, self.n_c, ptr(x0), ptr(p), seg_t.size - 1, ptr(seg_t), ptr(seg_c), stops.size,
                          ptr(stops), tout.size, ptr(tout), ptr(xout), rtol, atol, min(h0, max_step), max_step,
                          max_steps, ptr(stats))
        messages = {1: "too many steps", 2: "step size fell below 1e-14 s", 3: "singular iteration matrix",
                    4: "non-finite state"}
        info = {"steps": int(stats[0]), "rejected": int(stats[1]), "nfevals": int(stats[2]), "njacs": int(stats[3])}
        if status:
            raise SolverError(f"Rosenbrock integration stopped at t = {stats[4]:.6g} s: {messages.get(status, status)}")
        return xout.T, info

    def integrate_batch(self, X0, P, seg_t, seg_c, stops, tout, rtol, atol, h0=1e-4, max_step=np.inf,
                        max_steps=10_000_000, threads=1):
        """Many cases of :meth:`integrate` in one C call: X0 (n_case, n_x), P (n_case, n_p), shared
        inputs, stops and output times. Returns states (n_case, n_out, n_x), status (n_case,) int
        (0 ok, else the reason in :data:`STATUS_MESSAGES`) and stats (n_case, 5): steps, rejected,
        f evaluations, jacobians, last t (s). ``threads`` > 1 splits the cases over that many threads
        (ctypes releases the GIL during the call, and the C loop keeps its work arrays per case)."""
        def ptr(a):
            return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        X0 = np.ascontiguousarray(np.atleast_2d(X0), dtype=float)
        P = np.ascontiguousarray(np.atleast_2d(P), dtype=float)
        if X0.shape[0] != P.shape[0] or X0.shape[1] != self.n_x:
            raise ValueError(f"integrate_batch: X0 must be (n_case, {self.n_x}) and P (n_case, n_p) with the same "
                             f"n_case, got {X0.shape} and {P.shape}")
        seg_t = np.ascontiguousarray(seg_t, dtype=float)
        seg_c = np.ascontiguousarray(seg_c, dtype=float)
        tout = np.ascontiguousarray(tout, dtype=float)
        stops = np.ascontiguousarray(stops, dtype=float)
        n_case, n_p = P.shape
        xout = np.full((n_case, tout.size, self.n_x), np.nan)
        stats = np.zeros((n_case, 5))
        status = np.zeros(n_case, dtype=np.intc)

        def run(a, b):
            if b <= a:
                return
            self._batch(b - a, self.n_x, self.n_c, n_p, ptr(X0[a:]), ptr(P[a:]), seg_t.size - 1, ptr(seg_t),
                        ptr(seg_c), stops.size, ptr(stops), tout.size, ptr(tout), ptr(xout[a:]), rtol, atol,
                        min(h0, max_step), max_step, max_steps, ptr(stats[a:]),
                        status[a:].ctypes.data_as(ctypes.POINTER(ctypes.c_int)))

        threads = max(1, min(int(threads), n_case))
        if threads == 1:
            run(0, n_case)
        else:
            from concurrent.futures import ThreadPoolExecutor
            # interleaved blocks balance cases of unequal cost between the threads
            edges = np.linspace(0, n_case, 8 * threads + 1).astype(int)
            with ThreadPoolExecutor(threads) as pool:
                list(pool.map(lambda ab: run(*ab), zip(edges[:-1], edges[1:])))
        return xout, status, stats

    def rk4(self, x0, p, seg_t, seg_c, tout, h):
        """Fixed-step RK4 from seg_t[0] with step h; states at ``tout`` (on the step grid)."""
        def ptr(a):
            return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        x0, p = np.ascontiguousarray(x0, dtype=float), np.ascontiguousarray(p, dtype=float)
        seg_t, seg_c = np.ascontiguousarray(seg_t, dtype=float), np.ascontiguousarray(seg_c, dtype=float)
        tout = np.ascontiguousarray(tout, dtype=float)
        xout = np.full((tout.size, self.n_x), np.nan)
        stats = np.zeros(2)
        self._rk4(self.n_x, self.n_c, ptr(x0), ptr(p), seg_t.size - 1, ptr(seg_t), ptr(seg_c), tout.size, ptr(tout),
                  ptr(xout), h, ptr(stats))
        return xout.T, {"steps": int(stats[0]), "nfevals": int(stats[1])}

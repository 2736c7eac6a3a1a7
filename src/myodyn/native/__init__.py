"""Compiled integrators: the model's functions as CasADi-generated C, with a C driver, built
once per model with the system's C compiler and cached on disk (``MYODYN_CACHE`` or
``~/.cache/myodyn``). Needs a C compiler (``cc``/``gcc``); callers fall back to CVODES without one.
Large generated code is split into translation units compiled in parallel (:func:`split_units`).
The compiled Rosenbrock library's code generation is :mod:`myodyn.native.codegen`, its cache key and
build (now or in a background process) :mod:`myodyn.native.build`.
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import subprocess
from pathlib import Path

import casadi as ca
import numpy as np

from .. import progress as _progress
from ..errors import SolverError
from .build import DRIVER, Library, cache_dir, compiler  # noqa: F401  (the package's public names)
from .codegen import LARGE_CODE, MAP_LOOP, ONCE_LEVEL, split_units  # noqa: F401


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


class MappedFunction:
    """A CasADi function compiled to C with a loop over columns: ``f(*inputs)`` with input k of
    shape (rows_k, n_col) or (rows_k,) (the same for every column) returns the outputs as
    (rows, n_col) arrays; no per-column Python or CasADi overhead."""

    def __init__(self, lib, name, f):
        self.name, self._fn = name, getattr(lib, f"{name}_map")
        self._fn.restype = ctypes.c_int
        self.rows_in = [f.numel_in(k) for k in range(f.n_in())]
        self.rows_out = [f.numel_out(k) for k in range(f.n_out())]

    def __call__(self, *inputs, out=None):
        """The outputs (rows_k, n_col) per output k; ``out``: [one (n_col, rows_k) float array view per output,
        its rows contiguous (any row stride, e.g. columns of a wider table)] to write into instead: then the
        returned arrays are their transposes (views of them)."""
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
        if out is None:
            outs = [np.zeros((ncol, rows)) for rows in self.rows_out]
        else:
            outs = list(out)
            for k, (o, rows) in enumerate(zip(outs, self.rows_out)):
                if (len(outs) != len(self.rows_out) or o.dtype != np.float64 or o.shape != (ncol, rows)
                        or (rows > 1 and o.strides[1] != 8) or o.strides[0] % 8):
                    raise ValueError(f"{self.name}: out[{k}] must be a float64 ({ncol}, {rows}) view with contiguous "
                                     f"rows, got {o.dtype} {o.shape} strides {o.strides}")
        dpp = ctypes.POINTER(ctypes.c_double)
        in_ptr = (dpp * len(arrays))(*[a.ctypes.data_as(dpp) for a in arrays])
        stride = (ctypes.c_longlong * len(arrays))(*[rows if a.shape[0] > 1 else 0
                                                     for a, rows in zip(arrays, self.rows_in)])
        out_ptr = (dpp * max(1, len(outs)))(*[o.ctypes.data_as(dpp) for o in outs])
        ostride = (ctypes.c_longlong * max(1, len(outs)))(*[o.strides[0] // 8 for o in outs])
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
        MAP_LOOP % {"name": f.name(), "n_in": f.n_in(), "n_out": f.n_out()} for f in renamed.values())
    lib = ctypes.CDLL(str(_build(code, "functions")))
    return {k: MappedFunction(lib, f.name(), f) for k, f in renamed.items()}


#: reasons for a nonzero status of the C integrators
STATUS_MESSAGES = {1: "too many steps", 2: "step size fell below 1e-14 s", 3: "singular iteration matrix",
                   4: "non-finite state", 5: "the library was built for another number of states",
                   6: "the problem is stiff (the explicit method's steps are limited by its stability)",
                   7: "unknown method"}
#: the C driver's methods (its ``method`` argument): the Rosenbrock method throughout, Dormand-Prince 5(4) only,
#: or Dormand-Prince 5(4) handing over to the Rosenbrock method where it detects stiffness
METHODS = {"rosenbrock": 0, "dopri5": 1, "auto": 2}
#: the length of the driver's stats: steps, rejected, f evaluations, Jacobians, last t (s), explicit steps,
#: the time (s) the Rosenbrock method took over (-1: never)
STATS_LEN = 7


def method_ran(stats) -> str:
    """Which method(s) an integration ran, from the driver's stats: "dopri5", "rosenbrock4" or
    "dopri5+rosenbrock4" (explicit steps first, then the Rosenbrock method from stats[6] s on)."""
    explicit, switched = stats[5] > 0, stats[6] >= 0
    return "dopri5+rosenbrock4" if explicit and switched else ("dopri5" if explicit else "rosenbrock4")


def _method(name: str) -> int:
    if name not in METHODS:
        raise ValueError(f"method must be one of {', '.join(map(repr, METHODS))}, got {name!r}")
    return METHODS[name]


class CompiledRosenbrock:
    """Compiled drivers bound to one system: ``integrate`` (adaptive Rosenbrock or Dormand-Prince, see
    :data:`METHODS`) and ``rk4``."""

    def __init__(self, rhs: ca.Function, n_x: int, n_c: int, held=None, functions=None, once=None,
                 library: Library | None = None):
        """``rhs`` (t, x, c, p) -> x'; ``held``: (rhs_held, values) to form the Jacobian with some results
        held fixed (see ``System.held``); ``functions``: {key: casadi.Function} compiled into the same
        library, each evaluated over many columns in one call by ``self.functions[key]`` (a
        :class:`MappedFunction`), e.g. the outputs (t, x, u, p) -> y; ``once``: the same for functions
        evaluated once per call (the initial equilibrium), compiled as a unit of their own at
        :data:`~myodyn.native.codegen.ONCE_LEVEL`. The library (:class:`myodyn.native.build.Library`, made
        from these unless given as ``library``) is built now if it is not in the cache (waiting for a build
        of it in progress elsewhere)."""
        library = Library(rhs, n_x, n_c, held, functions, once) if library is None else library
        lib = library.build()
        self.library = library
        self.lib = ctypes.CDLL(str(lib))
        fn = self.lib.myodyn_integrate
        dp = ctypes.POINTER(ctypes.c_double)
        fn.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int, dp, dp, ctypes.c_int, dp, dp, ctypes.c_int, dp, ctypes.c_int, dp, dp,
                       ctypes.c_double, ctypes.c_double, ctypes.c_double, ctypes.c_double, ctypes.c_long, dp]
        fn.restype = ctypes.c_int
        rk = self.lib.myodyn_rk4
        rk.argtypes = [ctypes.c_int, ctypes.c_int, dp, dp, ctypes.c_int, dp, dp, ctypes.c_int, dp, dp,
                       ctypes.c_double, dp]
        rk.restype = ctypes.c_int
        bt = self.lib.myodyn_integrate_batch
        bt.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_int, dp, dp, ctypes.c_int, dp, dp,
                       ctypes.c_int, dp, ctypes.c_int, dp, dp, ctypes.c_double, ctypes.c_double, ctypes.c_double,
                       ctypes.c_double, ctypes.c_long, dp, ctypes.POINTER(ctypes.c_int)]
        bt.restype = ctypes.c_int
        self._fn, self._rk4, self._batch, self.n_x, self.n_c, self.path = fn, rk, bt, library.n_x, library.n_c, lib
        # the library's myodyn_<key> has the inputs and outputs of the function given as functions[key]
        self.functions = {k: MappedFunction(self.lib, f"myodyn_{k}", f)
                          for k, f in {**library.functions, **library.once}.items()}
        self.outputs = self.functions.get("outputs")

    def integrate(self, x0, p, seg_t, seg_c, stops, tout, rtol, atol, h0=1e-4, max_step=np.inf, max_steps=10_000_000,
                  method="rosenbrock"):
        """States at ``tout`` (n_x, n_out) and stats. Segments: boundaries (n_seg + 1,) and
        coefficients (n_seg, n_c); ``stops``: increasing times where a step must end (jumps, the end);
        ``method``: a key of :data:`METHODS`. The stats say which method ran (``integrator``, see
        :func:`method_ran`), its explicit steps and when the Rosenbrock method took over (``switched_at``, s)."""
        def ptr(a):
            return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        x0 = np.ascontiguousarray(x0, dtype=float)
        p = np.ascontiguousarray(p, dtype=float)
        seg_t = np.ascontiguousarray(seg_t, dtype=float)
        seg_c = np.ascontiguousarray(seg_c, dtype=float)
        tout = np.ascontiguousarray(tout, dtype=float)
        stops = np.ascontiguousarray(stops, dtype=float)
        xout = np.full((tout.size, self.n_x), np.nan)
        stats = np.zeros(STATS_LEN)
        status = self._fn(_method(method), self.n_x, self.n_c, ptr(x0), ptr(p), seg_t.size - 1, ptr(seg_t), ptr(seg_c), stops.size,
                          ptr(stops), tout.size, ptr(tout), ptr(xout), rtol, atol, min(h0, max_step), max_step,
                          max_steps, ptr(stats))
        info = {"steps": int(stats[0]), "rejected": int(stats[1]), "nfevals": int(stats[2]), "njacs": int(stats[3]),
                "explicit_steps": int(stats[5]), "integrator": method_ran(stats)}
        if stats[6] >= 0 and stats[5] > 0:
            info["switched_at"] = float(stats[6])
        if status:
            raise SolverError(f"{info['integrator']} integration stopped at t = {stats[4]:.6g} s: {STATUS_MESSAGES.get(status, status)}")
        return xout.T, info

    def integrate_batch(self, X0, P, seg_t, seg_c, stops, tout, rtol, atol, h0=1e-4, max_step=np.inf,
                        max_steps=10_000_000, threads=1, method="rosenbrock"):
        """Many cases of :meth:`integrate` in one C call: X0 (n_case, n_x), P (n_case, n_p), shared
        inputs, stops and output times. Returns states (n_case, n_out, n_x), status (n_case,) int
        (0 ok, else the reason in :data:`STATUS_MESSAGES`) and stats (n_case, :data:`STATS_LEN`): steps, rejected,
        f evaluations, jacobians, last t (s), explicit steps, when the Rosenbrock method took over (s, -1 never). ``threads`` > 1 splits the cases over that many threads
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
        stats = np.zeros((n_case, STATS_LEN))
        status = np.zeros(n_case, dtype=np.intc)
        code = _method(method)

        def run(a, b):
            if b <= a:
                return
            self._batch(code, b - a, self.n_x, self.n_c, n_p, ptr(X0[a:]), ptr(P[a:]), seg_t.size - 1, ptr(seg_t),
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

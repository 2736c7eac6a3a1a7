"""Compiled integrators: the model's functions as CasADi-generated C, with a C driver, built
once per model with the system's C compiler and cached on disk (``MYODYN_CACHE`` or
``~/.cache/myodyn``). Needs a C compiler (``cc``/``gcc``); callers fall back to CVODES without one.
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
from importlib import resources
from pathlib import Path

import casadi as ca
import numpy as np

from ..errors import SolverError

DRIVER = "rosenbrock.c"


def compiler() -> str | None:
    """The C compiler used for compiled integrators, or None."""
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def cache_dir() -> Path:
    return Path(os.environ.get("MYODYN_CACHE", Path.home() / ".cache" / "myodyn"))


class CompiledRosenbrock:
    """Compiled drivers bound to one system: ``integrate`` (adaptive Rosenbrock) and ``rk4``."""

    def __init__(self, rhs: ca.Function, n_x: int, n_c: int):
        cc = compiler()
        if cc is None:
            raise SolverError("the Rosenbrock integrator needs a C compiler (cc, gcc or clang) on the PATH; "
                              "use myodyn.Adaptive() (CVODES) instead")
        t, x, c, p = (ca.SX.sym(n, *sh) for n, sh in (("t", (1,)), ("x", (n_x,)), ("c", (n_c,)),
                                                     ("p", (rhs.size1_in(3),))))
        f = rhs(t, x, c, p)
        f_rhs = ca.Function("myodyn_rhs", [t, x, c, p], [f])
        f_jac = ca.Function("myodyn_jac", [t, x, c, p], [ca.densify(ca.jacobian(f, x)), ca.densify(ca.jacobian(f, t))])
        cg = ca.CodeGenerator("model.c", {"with_header": False, "casadi_real": "double", "casadi_int": "long long int"})
        cg.add(f_rhs)
        cg.add(f_jac)
        code = cg.dump()
        driver = (resources.files("myodyn.native") / DRIVER).read_text()
        flags = ["-O2", "-shared", "-fPIC"]   # -O1 compiles 40 % faster but runs 20-35 % slower; the build is cached
        key = hashlib.sha1((code + driver + cc + " ".join(flags)).encode()).hexdigest()[:20]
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
            (folder / "model.c").write_text(code)
            (folder / DRIVER).write_text(driver)
            tmp = folder / f"model.{os.getpid()}.so"
            cmd = [cc, *flags, "-o", str(tmp), str(folder / "model.c"), str(folder / DRIVER), "-lm"]
            run = subprocess.run(cmd, capture_output=True, text=True)
            if run.returncode != 0:
                raise SolverError(f"compiling the model failed ({' '.join(cmd)}): {run.stderr.strip()[-500:]}")
            os.replace(tmp, lib)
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
        self._fn, self._rk4, self.n_x, self.n_c, self.path = fn, rk, n_x, n_c, lib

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

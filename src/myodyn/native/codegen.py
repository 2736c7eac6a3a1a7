"""The C sources of the compiled Rosenbrock library, generated from the system's CasADi functions:
the right-hand side, its Jacobian (with the function value, sharing subexpressions), optionally the
outputs with a loop over columns, split into translation units that compile in parallel
(:func:`split_units`), and the compiler flags for their size (:func:`flags_for`).

Everything that decides the library's code is in this module, :mod:`myodyn.native.build` and the
driver ``rosenbrock.c``: their text is part of the cache key (:func:`myodyn.native.build.key`).
"""
from __future__ import annotations

import functools
import re
from pathlib import Path

import casadi as ca

#: generated model code (bytes) above which the compiled integrator is built with -O1 instead of -O2
LARGE_CODE = 400_000

CODEGEN_OPTIONS = {"with_header": False, "casadi_real": "double", "casadi_int": "long long int"}

MAP_LOOP = """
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


def inline_fmin_fmax(code: str) -> str:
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
    exported entry points in the first. The code as one unit when it has no internal functions, or when
    ``n`` < 2 (then as generated: its internal functions static)."""
    found = list(_DEFINITION.finditer(code))
    if n < 2 or len(found) < 2:
        return [code]
    pre = _HELPER.sub(r"static \1 \2", code[:found[0].start()])
    bodies, exported, pos = [], [], found[0].start()
    for m in found:
        exported.append(code[pos:m.start()])
        end = code.index("\n}\n", m.end()) + 3
        bodies.append((m.group(1), code[m.start():end].replace("\nstatic int casadi_", "\nint casadi_", 1)))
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


def generate(rhs: ca.Function, n_x: int, n_c: int, held=None, functions=None, once=None):
    """The C code of a compiled Rosenbrock library (without its driver), as (hot, cold, single, mapped):
    ``hot`` the integrator's functions, ``myodyn_rhs`` (t, x, c, p) -> x' and ``myodyn_jac`` (t, x, c, p) ->
    (dense dx'/dx (n_x, n_x) column-major, dx'/dt (n_x,), x'), evaluated every step; ``cold`` ("" without
    ``functions``) each of ``functions`` as ``myodyn_<key>`` with a loop over columns (``myodyn_<key>_map``),
    evaluated once or twice per call at the hot code's flags (its size does not decide them, see
    :func:`flags_for`); ``single`` ("" without ``once``) the same for ``once``, compiled as one unit at
    :data:`ONCE_LEVEL`; ``mapped`` {key: the renamed casadi.Function} of both. CasADi prefixes each code's
    internal names with its generator's name (``model_``, ``functions_``, ``once_``), so they link together.
    ``rhs`` (t (1,), x (n_x,), c (n_c,), p (n_p,)) -> x'; ``held``: (rhs_held (t, x, c, p, h) -> x', values
    x -> h) to form the Jacobian with some results held fixed (see ``System.held``)."""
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
    hot, _ = _generated("model", [f_rhs, f_jac], {})
    cold, mapped = _generated("functions", [], functions or {})
    single, mapped_once = _generated("once", [], once or {})
    return hot, cold, single, {**mapped, **mapped_once}


def _generated(name, fixed, functions):
    """(C code, {key: renamed function}) of casadi.Functions ``fixed`` (as named) and ``functions`` {key: f}
    (as ``myodyn_<key>``, each with its column loop ``myodyn_<key>_map``), CasADi's internal names prefixed
    ``name``; ("", {}) for no functions."""
    if not fixed and not functions:
        return "", {}
    cg = ca.CodeGenerator(f"{name}.c", CODEGEN_OPTIONS)
    for f in fixed:
        cg.add(f)
    mapped = {}
    for key, fn in functions.items():
        args = fn.sx_in() if fn.is_a("SXFunction") else fn.mx_in()
        mapped[key] = ca.Function(f"myodyn_{key}", args, ca.cse(fn.call(args)))
        cg.add(mapped[key])
    code = inline_fmin_fmax(cg.dump())
    if mapped:
        code += "#include <stdlib.h>\n" + "".join(MAP_LOOP % {"name": g.name(), "n_in": g.n_in(), "n_out": g.n_out()}
                                                  for g in mapped.values())
    return code, mapped


def flags_for(code: str) -> list[str]:
    """The compiler flags for the generated ``hot`` code (see :func:`generate`; the driver is compiled with
    them too).

    -O1 compiles 40 % faster but runs 20-35 % slower; the build is cached. Past LARGE_CODE bytes (arm26
    with its wraps: 2 MB) -O1: -O2 takes twice as long (100 s vs 53 s) for the same speed there (the
    wrap loops' calls dominate). -fno-math-errno lets sqrt be one instruction (no errno): 25 % less
    time per step, bitwise the same results.
    With -O1, -finline-small-functions inlines CasADi's helpers (casadi_sq, casadi_fmax, casadi_copy: ~2M
    calls per arm26 right-hand side): 14 % fewer instructions there, the same compile time, bitwise the same.
    """
    level = ["-O1", "-finline-small-functions"] if len(code) > LARGE_CODE else ["-O2"]
    return [*level, "-fno-math-errno", *target_flags()[0], "-shared", "-fPIC"]


@functools.lru_cache(maxsize=None)
def target_flags() -> tuple[tuple[str, ...], str]:
    """The compiler flags for this machine's processor and the text that names it in the cache key: none
    (portable x86-64 code). Tried: ``-march=native -ffp-contract=off`` (bitwise the same results) runs
    11-15 % fewer instructions in the Millard models (callgrind, benchmarks/instructions.py) but took 20-25 %
    more wall time on this machine's AMD EPYC (the 10,000-case study, --no-report: 15.3 s against 12.0-12.9 s,
    four runs each), so it is left out; the cache key keeps a slot for such flags."""
    return (), ""


#: optimisation of the functions evaluated once per call (the initial equilibrium): their own unit, compiled in
#: parallel with the model's; -O1 compiles in about half the time of -O2, and the equilibrium of the Millard
#: elbow takes ~0.1 ms either way
ONCE_LEVEL = ["-O1"]
#: optimisation of the driver (rosenbrock.c, a unit of its own, ~0.3 s to compile): -O3, with the number of
#: states as a constant (MYODYN_NX, :func:`driver_flags`), unrolls lu and solve, whose loops over the elbow's
#: 6 states cost as much as its Thelen model's right-hand side and Jacobian at -O2 (callgrind: 19.6M -> 14.0M
#: instructions for 2 s of it, bitwise the same states: no reassociation without -ffast-math)
DRIVER_LEVEL = ["-O3"]
#: bytes of cold code (:func:`generate`) per translation unit: it is split into units of about this size, at most
#: as many as the hot code. It compiles at the hot code's flags: at -O1 instead of -O2 (the elbow Millard's outputs,
#: 0.07 MB) it took 12 % less compiler CPU (2.54 s against 2.90 s) and its 2001 output samples 0.7 ms more per call
#: (3.2 ms against 2.5 ms), at -O0 26 % less and 8.3 ms more: not worth it with the build in the background
COLD_UNIT = 300_000


def driver_flags(flags: list[str], n_x: int) -> list[str]:
    """The driver's flags: ``flags`` (the hot code's) at :data:`DRIVER_LEVEL`, the number of states defined."""
    return [*DRIVER_LEVEL, f"-DMYODYN_NX={int(n_x)}", *(f for f in flags if not f.startswith(("-O", "-finline")))]

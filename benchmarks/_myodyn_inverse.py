#!/usr/bin/env python3
"""myodyn side of benchmarks/inverse_vs_moco.py: one ``myodyn.inverse(..., method="dynamic")`` call, in its
own process so that the benchmark can stop it at a time limit.

    python _myodyn_inverse.py MODEL MOTION.mot OUT_DIR [--filter none|CUTOFF_HZ] [--option NAME=VALUE ...]

Loads the model and runs a 10 ms simulation first (mid-range pose, excitations 0.05) (the model's compiled library built or taken from the
cache, not timed), then times the whole ``myodyn.inverse(model, MOTION, method="dynamic", ...)`` call
(reading and smoothing the motion, inverse dynamics, the NLP, IPOPT, the report's replay): wall and
process CPU time. ``--filter none`` passes ``smoothing=Interpolate()``, a number ``Butterworth(cutoff)``.
``--option NAME=VALUE`` (VALUE read as JSON, else a string) goes to ``myodyn.inverse`` when its
signature has NAME, else to ``DynamicOptimization`` when that has a field NAME (e.g. a
``mesh_interval`` wherever the rewrite puts it); an option neither knows is an error (exit 2).
Writes OUT_DIR/result.csv (all columns) and OUT_DIR/run.json: wall_s, cpu_s, success, message,
method, stats (the report's, JSON-safe), options (where each went).
"""
import argparse
import dataclasses
import inspect
import json
import math
import os
import sys
import time
from pathlib import Path


def _json_safe(v):
    if isinstance(v, dict):
        return {str(k): _json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_json_safe(x) for x in v]
    if isinstance(v, (bool, int, str)) or v is None:
        return v
    try:
        f = float(v)
        return f if math.isfinite(f) else str(f)
    except (TypeError, ValueError):
        pass
    try:
        import numpy as np
        a = np.asarray(v, dtype=float)
        return a.tolist() if a.size <= 50 else f"<array {a.shape}>"
    except (TypeError, ValueError):
        return repr(v)


def _value(text):
    try:
        return json.loads(text)
    except ValueError:
        return text


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("model")
    ap.add_argument("motion")
    ap.add_argument("out_dir")
    ap.add_argument("--filter", default="none")
    ap.add_argument("--option", action="append", default=[], metavar="NAME=VALUE")
    a = ap.parse_args(argv)
    os.environ.setdefault("MYODYN_COMPILE", "wait")
    import myodyn
    from myodyn.inverse import Butterworth, Interpolate

    out = Path(a.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    model = myodyn.load(a.model)
    mid = {c.name: 0.5 * (c.range[0] + c.range[1]) for c in model.skeleton.coordinates}
    try:                                   # compiled library built or loaded (not timed)
        myodyn.simulate(model, {m: 0.05 for m in model.muscle_names}, t_end=0.01, initial=mid)
    except myodyn.errors.MyodynError as e:  # the library is ready even if this short run is not
        print(f"warm-up simulation: {e}", file=sys.stderr)

    call_kw, strategy_kw, where = {}, {}, {}
    sig = inspect.signature(myodyn.inverse).parameters
    fields = {f.name for f in dataclasses.fields(myodyn.DynamicOptimization)} \
        if dataclasses.is_dataclass(myodyn.DynamicOptimization) else \
        set(inspect.signature(myodyn.DynamicOptimization).parameters)
    for item in a.option:
        name, sep, text = item.partition("=")
        if not sep:
            sys.exit(f"--option {item!r}: expected NAME=VALUE")
        if name in sig:
            call_kw[name], where[name] = _value(text), "myodyn.inverse"
        elif name in fields:
            strategy_kw[name], where[name] = _value(text), "DynamicOptimization"
        else:
            print(f"option {name!r} is known neither to myodyn.inverse nor to DynamicOptimization", file=sys.stderr)
            sys.exit(2)
    if "smoothing" not in call_kw and "smoothing" in sig:
        call_kw["smoothing"] = Interpolate() if a.filter == "none" else Butterworth(cutoff=float(a.filter))
    if "progress" in sig and "progress" not in call_kw:
        call_kw["progress"] = False
    method = myodyn.DynamicOptimization(**strategy_kw) if strategy_kw else "dynamic"

    c0, t0 = time.process_time(), time.perf_counter()
    r = myodyn.inverse(model, a.motion, method=method, **call_kw)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    rep = r.report
    r.write(out / "result.csv")
    info = {"wall_s": wall, "cpu_s": cpu, "success": bool(getattr(rep, "success", r.success)),
            "message": str(getattr(rep, "message", "")), "method": str(getattr(rep, "method", "")),
            "stats": _json_safe(dict(getattr(rep, "stats", {}) or {})),
            "options": {k: f"{v!r} -> {where.get(k, 'default')}" for k, v in {**call_kw, **strategy_kw}.items()}}
    (out / "run.json").write_text(json.dumps(info, indent=1))
    print(json.dumps({k: info[k] for k in ("wall_s", "cpu_s", "success")}))


if __name__ == "__main__":
    main()

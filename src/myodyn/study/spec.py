"""The study file: a base model, a base task, variations (scenarios, grid, samples), outcomes.

A study file (YAML) reads::

    model: elbow                       # built-in name or a model file (relative to the study file)
    task:
      simulate: {excitations: exc.csv, t_end: 1.0, initial: {elbow_flexion: 30deg}}
    vary:                              # any of the three; the baseline case is always included
      scenarios:
        weak_flexor: {/forceset/flexor/max_isometric_force: {scale: 0.4}}
        contracture: "elbow_limit.upper_limit = 100 deg"
        delay: "excitation delay 0.05 s"
      grid:
        /forceset/flexor/max_isometric_force: {scale: [0.2, 0.4, 0.6, 0.8, 1.0]}
      sample:
        n: 200
        seed: 1
        params:
          /forceset/flexor/max_isometric_force: {scale: {uniform: [0.5, 1.0]}}
    outcomes: [peak_angle, final_angle, peak_tendon_force]

Parameter paths (checked against the model before anything runs): every entry of
``model.parameters`` (``/forceset/flexor/max_isometric_force``; also written
``flexor/max_isometric_force`` or ``flexor.max_isometric_force``), the numeric fields of the
passive forces (``/forceset/elbow_limit/upper_limit``, rad; these are not parameters of the
compiled system, so a case that changes one runs on a rebuilt model, compiled once per distinct
value and cached on disk) and ``excitation_delay`` (s: the excitations reach the muscles that
much later; the value before t = 0 is held).

A modifier is ``{scale: k}`` (default times k), ``{set: v}``, ``{add: v}`` or a bare value
(``set``); values may carry units (``100 deg``, ``50 ms``, ``5 N*m/deg``). Grids take lists
(``{scale: [..]}``) and form the full factorial; samples take distributions: ``{uniform: [lo,
hi]}``, ``{normal: {mean: m, sd: s, bounds: [lo, hi]}}`` (truncated to the bounds),
``{lognormal: {median: m, sigma: s}}``, ``{triangular: [lo, mode, hi]}``, ``{choice: [..]}``.
Samples are drawn with ``numpy.random.default_rng(seed)`` by inverse CDF from one (n, k)
uniform matrix, so a study file always gives the same cases.

``options: {chunk_size: N}`` sets how many cases a worker runs per call (default: about a
quarter of the cases per worker, at most 250, for forward simulations; 1 for optimizations);
``processes: true|false`` whether forward simulations on local workers run in worker processes
(default false: in the study's own process, each chunk one batched C call whose integration is
shared by the workers' count of threads; true isolates the cases as optimizations are);
``local_sensitivity: true|false`` whether the report computes finite-difference sensitivities at
the baseline (2 k + 1 more runs for k varied parameters; default true except for track tasks).
"""
from __future__ import annotations

import difflib
import hashlib
import itertools
import json
import math
import re
from collections import Counter
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from .. import validate
from ..errors import InputError
from ..limits import MAX_CASES, check_count

DELAY = "excitation_delay"
#: the fields of a study file's ``options``
OPTIONS = ("chunk_size", "local_sensitivity", "processes")
_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
#: unit -> factor to SI; angles to rad, per-angle to per rad
_UNITS = {"": 1.0, "rad": 1.0, "deg": math.pi / 180, "degree": math.pi / 180, "degrees": math.pi / 180,
          "s": 1.0, "ms": 1e-3, "m": 1.0, "mm": 1e-3, "cm": 1e-2, "N": 1.0, "kN": 1e3, "kg": 1.0, "%": 0.01,
          "rad/s": 1.0, "deg/s": math.pi / 180, "N*m": 1.0, "Nm": 1.0}


def quantity(value, where: str) -> float:
    """A number in SI from a number or a string with a unit (``100 deg``, ``50 ms``, ``5 N*m/deg``)."""
    if isinstance(value, bool) or value is None:
        raise InputError(f"{where}: expected a number, got {value!r}")
    if isinstance(value, (int, float, np.floating, np.integer)):
        v = float(value)
    elif isinstance(value, str):
        m = re.fullmatch(rf"\s*({_NUM})\s*(.*?)\s*", value)
        if not m:
            raise InputError(f"{where}: expected a number, optionally with a unit (deg, s, ms, N, m, ...), "
                             f"got {value!r}")
        v, unit = float(m.group(1)), m.group(2).replace(" ", "")
        if unit in _UNITS:
            v *= _UNITS[unit]
        elif unit.endswith("/deg") or unit.endswith("*s/deg"):
            v *= 180.0 / math.pi
        elif not unit.endswith("/rad"):
            raise InputError(f"{where}: unit '{m.group(2)}' not understood; allowed: {', '.join(k for k in _UNITS if k)}, "
                             f"'X/deg', 'X/rad'")
    else:
        raise InputError(f"{where}: expected a number, got {type(value).__name__}")
    if not math.isfinite(v):
        raise InputError(f"{where}: must be finite, got {value!r}")
    return v


# ------------------------------------------------------------------------------------------------
class ParameterSpace:
    """Every parameter path a study may vary on one model, with its default value (SI).

    ``kind[path]``: "system" (an entry of ``model.parameters``: no recompilation), "structural"
    (a passive-force field: the model is rebuilt) or "task" (``excitation_delay``).
    """

    def __init__(self, model):
        self.model = model
        self.default, self.kind, self.alias = {}, {}, {}
        for name, v in zip(model.parameters.names, model.parameter_values):
            self.default[name], self.kind[name] = float(v), "system"
        for short, full in model.parameters.aliases.items():
            self.alias[short] = full
        for f in model.passive_forces:
            for fl in fields(f):
                v = getattr(f, fl.name)
                if isinstance(v, (int, float)) and not isinstance(v, bool):
                    path = f"/forceset/{f.name}/{fl.name}"
                    self.default[path], self.kind[path] = float(v), "structural"
                    self.alias[f"{f.name}/{fl.name}"] = path
        self.default[DELAY], self.kind[DELAY] = 0.0, "task"
        self.alias["excitation delay"] = DELAY
        self.alias["delay"] = DELAY

    @property
    def names(self) -> list[str]:
        return list(self.default)

    def allows(self, path: str, values) -> np.ndarray:
        """Whether each of ``values`` (array, SI) lies in the parameter's physical range (the rule of
        its quantity in :mod:`myodyn.validate`, shared with models and ``parameters=``)."""
        return validate.rule(path).allows(values)

    def check(self, path: str, value: float, where: str):
        """Raise if ``value`` is outside the parameter's physical range (named in the message)."""
        if not self.allows(path, value):
            r = validate.rule(path)
            raise InputError(f"{where}: {path} = {value:.6g} is outside its allowed range: {r.text()}"
                             f"{' ' + r.unit if r.unit else ''} (SI units)")

    def resolve(self, path, where: str) -> str:
        """The full path of ``path`` (full, ``muscle/param`` or ``muscle.param``), or an error
        naming it and the model's nearest valid names."""
        key = str(path).strip()
        for cand in (key, key.replace(".", "/"), "/forceset/" + key.replace(".", "/").lstrip("/")):
            if cand in self.default:
                return cand
            if cand in self.alias:
                return self.alias[cand]
        valid = self.names
        near = difflib.get_close_matches(key, valid, n=3, cutoff=0.4)
        if not near:
            near = difflib.get_close_matches("/forceset/" + key.replace(".", "/").lstrip("/"), valid, n=3, cutoff=0.4)
        hint = f"nearest valid names: {', '.join(near)}" if near else f"valid names: {', '.join(valid[:8])}, ..."
        raise InputError(f"{where}: unknown parameter path '{key}' for model {self.model.name}; {hint}")


@dataclass(frozen=True)
class Modifier:
    """How a case sets one parameter from its default: ``op`` in scale / set / add, ``value`` SI."""

    op: str
    value: float

    def apply(self, default: float) -> float:
        return {"scale": default * self.value, "set": self.value, "add": default + self.value}[self.op]


_OPS = ("scale", "set", "add")


def _split_modifier(spec, where):
    """(op, raw value) from ``{scale: x}`` / ``{set: x}`` / ``{add: x}`` / a bare value."""
    if isinstance(spec, dict):
        ops = [k for k in spec if k in _OPS]
        extra = [k for k in spec if k not in _OPS]
        if len(ops) != 1 or extra:
            raise InputError(f"{where}: expected one of {{scale: ...}}, {{set: ...}}, {{add: ...}}, got {spec!r}")
        return ops[0], spec[ops[0]]
    return "set", spec


# -- distributions ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Distribution:
    """A distribution drawn by inverse CDF from u in (0, 1): ``kind`` and its ``args`` (SI)."""

    kind: str
    args: tuple

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """Values (n,) for uniform draws ``u`` (n,) in (0, 1), by the inverse CDF. The normal
        family through ``scipy.special`` (``ndtr``, ``ndtri``: the same functions ``scipy.stats``
        uses, without its 1 s import), each tail from its own side so that u near 1 keeps its
        digits: within 1e-12 (relative) of ``scipy.stats``' ``truncnorm``/``norm``/``triang``
        ``.ppf`` (tests/test_study.py)."""
        a = self.args
        u = np.asarray(u, dtype=float)
        if self.kind == "uniform":
            return a[0] + (a[1] - a[0]) * u
        if self.kind == "normal":
            mean, sd, lo, hi = a
            return mean + sd * _truncated_standard_normal(u, (lo - mean) / sd, (hi - mean) / sd)
        if self.kind == "lognormal":
            from scipy.special import ndtri
            return a[0] * np.exp(a[1] * ndtri(u))
        if self.kind == "triangular":
            lo, mode, hi = a
            c = (mode - lo) / (hi - lo)
            return lo + (hi - lo) * np.where(u < c, np.sqrt(c * u), 1 - np.sqrt((1 - c) * (1 - u)))
        if self.kind == "choice":
            return np.asarray(a)[np.minimum((u * len(a)).astype(int), len(a) - 1)]
        raise AssertionError(self.kind)


def _truncated_standard_normal(u, alpha, beta):
    """Inverse CDF of the standard normal truncated to [alpha, beta] (alpha <= 0 <= beta, as the
    study file's bounds hold the mean): Phi^-1(Phi(alpha) + u m), m = Phi(beta) - Phi(alpha),
    for u <= 1/2, and -Phi^-1(Phi(-beta) + (1 - u) m) above (the upper tail from its own side)."""
    from scipy.special import ndtr, ndtri
    mass = ndtr(beta) - ndtr(alpha)
    low = u <= 0.5
    return np.where(low, ndtri(ndtr(alpha) + u * mass), -ndtri(ndtr(-beta) + (1.0 - u) * mass))


def distribution(spec, where) -> Distribution:
    kinds = ("uniform", "normal", "lognormal", "triangular", "choice")
    if not (isinstance(spec, dict) and len(spec) == 1 and next(iter(spec)) in kinds):
        raise InputError(f"{where}: expected a distribution, one of {{uniform: [lo, hi]}}, "
                         f"{{normal: {{mean, sd, bounds: [lo, hi]}}}}, {{lognormal: {{median, sigma}}}}, "
                         f"{{triangular: [lo, mode, hi]}}, {{choice: [...]}}; got {spec!r}")
    kind, a = next(iter(spec.items()))
    w = f"{where}.{kind}"
    if kind in ("uniform", "triangular", "choice"):
        n = {"uniform": 2, "triangular": 3}.get(kind)
        if not isinstance(a, (list, tuple)) or (n and len(a) != n) or not a:
            raise InputError(f"{w}: expected a list of {n or 'one or more'} values, got {a!r}")
        v = tuple(quantity(x, f"{w}[{i}]") for i, x in enumerate(a))
        if kind == "uniform" and not v[0] < v[1]:
            raise InputError(f"{w}: need lo < hi, got {a!r}")
        if kind == "triangular" and not v[0] <= v[1] <= v[2] and v[0] < v[2]:
            raise InputError(f"{w}: need lo <= mode <= hi and lo < hi, got {a!r}")
        return Distribution(kind, v)
    if not isinstance(a, dict):
        raise InputError(f"{w}: expected a mapping, got {a!r}")
    if kind == "normal":
        unknown = set(a) - {"mean", "sd", "bounds"}
        if unknown or "mean" not in a or "sd" not in a:
            raise InputError(f"{w}: fields are mean, sd and optional bounds: [lo, hi]; got {sorted(a)}")
        mean, sd = quantity(a["mean"], f"{w}.mean"), quantity(a["sd"], f"{w}.sd")
        if not sd > 0:
            raise InputError(f"{w}.sd: must be > 0, got {a['sd']!r}")
        b = a.get("bounds")
        if b is not None and not (isinstance(b, (list, tuple)) and len(b) == 2):
            raise InputError(f"{w}.bounds: expected [lo, hi], got {b!r}")
        lo, hi = (-math.inf, math.inf) if b is None else (quantity(x, f"{w}.bounds") for x in b)
        if not lo < hi or not lo <= mean <= hi:
            raise InputError(f"{w}.bounds: need lo < hi with the mean inside, got {a.get('bounds')!r}")
        return Distribution(kind, (mean, sd, lo, hi))
    unknown = set(a) - {"median", "sigma"}
    if unknown or "median" not in a or "sigma" not in a:
        raise InputError(f"{w}: fields are median and sigma; got {sorted(a)}")
    med, sig = quantity(a["median"], f"{w}.median"), quantity(a["sigma"], f"{w}.sigma")
    if not (med > 0 and sig > 0):
        raise InputError(f"{w}: median and sigma must be > 0, got {a!r}")
    return Distribution(kind, (med, sig))


# -- cases -----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Case:
    """One run of the task: ``id`` (unique, stable), ``group`` (baseline, scenario, grid, sample),
    ``values`` {path: value (SI)} of the parameters it changes from the model's defaults."""

    id: str
    group: str
    values: dict = field(default_factory=dict)


_EXPR = re.compile(r"\s*([A-Za-z_/][\w./ ]*?)\s*(\*=|\+=|=)\s*(.+?)\s*$")


def _scenario_items(spec, where):
    """{path: (op, raw)} from a scenario's mapping or its text form
    (``flexor.max_isometric_force *= 0.4; excitation delay 0.05 s``)."""
    if isinstance(spec, dict):
        return {k: _split_modifier(v, f"{where}.{k}") for k, v in spec.items()}
    if not isinstance(spec, str):
        raise InputError(f"{where}: expected a mapping {{path: modifier}} or a text like "
                         f"'flexor.max_isometric_force *= 0.4', got {type(spec).__name__}")
    out = {}
    for part in filter(None, (p.strip() for p in spec.split(";"))):
        m = re.fullmatch(rf"\s*excitation\s+delay\s*=?\s*({_NUM}\s*\w*)\s*", part)
        if m:
            out[DELAY] = ("set", m.group(1))
            continue
        m = _EXPR.fullmatch(part)
        if not m:
            raise InputError(f"{where}: cannot read {part!r}; write 'PATH *= k', 'PATH += v', 'PATH = v' "
                             f"or 'excitation delay 0.05 s'")
        out[m.group(1)] = ({"*=": "scale", "+=": "add", "=": "set"}[m.group(2)], m.group(3))
    if not out:
        raise InputError(f"{where}: empty scenario")
    return out


def _count(value, where) -> int:
    """A number of samples: an integer >= 1, also written 1e4 or 1.0e+4 (YAML reads those as a text and a
    float)."""
    v = value
    if isinstance(v, str):
        try:
            v = float(v.replace("_", ""))
        except ValueError:
            pass
    if isinstance(v, float) and math.isfinite(v) and v == int(v):
        v = int(v)
    if not isinstance(v, int) or isinstance(v, bool) or v < 1:
        raise InputError(f"{where}: the number of samples must be an integer >= 1, got {value!r}")
    return v


@dataclass
class Variations:
    """The study's cases, built and checked against a :class:`ParameterSpace`."""

    cases: list
    varied: list            # paths varied in any case, in first-seen order
    sampled: list           # paths drawn in the Monte Carlo sample

    @staticmethod
    def build(space: ParameterSpace, vary, where: str) -> "Variations":
        vary = {} if vary is None else vary
        if not isinstance(vary, dict):
            raise InputError(f"{where}: expected a mapping with scenarios, grid and/or sample")
        unknown = set(vary) - {"scenarios", "grid", "sample"}
        if unknown:
            raise InputError(f"{where}: unknown field(s) {sorted(unknown)}; allowed: scenarios, grid, sample")
        cases = [Case("baseline", "baseline", {})]
        varied = []

        def note(path):
            if path not in varied:
                varied.append(path)

        def value(path, op, raw, w):
            v = Modifier(op, quantity(raw, w)).apply(space.default[path])
            space.check(path, v, w)
            return v

        scenarios = vary.get("scenarios") or {}
        if not isinstance(scenarios, dict):
            raise InputError(f"{where}.scenarios: expected a mapping {{name: changes}}, got {type(scenarios).__name__}")
        check_count("cases (scenarios)", 1 + len(scenarios), MAX_CASES, f"{where}.scenarios")
        for name, spec in scenarios.items():
            w = f"{where}.scenarios.{name}"
            if not re.fullmatch(r"[A-Za-z0-9_\-.]+", str(name)) or name == "baseline":
                raise InputError(f"{w}: a scenario name is letters, digits, _ - . and not 'baseline', got {name!r}")
            vals = {}
            for key, (op, raw) in _scenario_items(spec, w).items():
                path = space.resolve(key, w)
                vals[path] = value(path, op, raw, f"{w}.{key}")
                note(path)
            cases.append(Case(str(name), "scenario", vals))

        grid = vary.get("grid") or {}
        if not isinstance(grid, dict):
            raise InputError(f"{where}.grid: expected a mapping {{path: values}}, got {type(grid).__name__}")
        if grid:
            axes = []
            for key, spec in grid.items():
                w = f"{where}.grid.{key}"
                path = space.resolve(key, w)
                op, raw = _split_modifier(spec, w)
                if not isinstance(raw, (list, tuple)) or not raw:
                    raise InputError(f"{w}: a grid axis needs a list of values, e.g. {{scale: [0.5, 1.0]}}, got {raw!r}")
                check_count("values on one grid axis", len(raw), MAX_CASES, w)
                axes.append((path, [value(path, op, r, f"{w}[{i}]") for i, r in enumerate(raw)]))
                note(path)
            size = math.prod(len(v) for _, v in axes)          # checked before the product is formed
            check_count(f"cases ({len(cases)} + a grid of {' x '.join(str(len(v)) for _, v in axes)})",
                        len(cases) + size, MAX_CASES, f"{where}.grid", "a coarser grid, or a sample")
            for i, combo in enumerate(itertools.product(*(v for _, v in axes))):
                cases.append(Case(f"grid-{i:04d}", "grid", {p: v for (p, _), v in zip(axes, combo)}))

        sampled = []
        sample = vary.get("sample")
        if sample:
            w = f"{where}.sample"
            if not isinstance(sample, dict) or set(sample) - {"n", "seed", "params"} or "params" not in sample:
                raise InputError(f"{w}: fields are n, seed and params {{path: {{scale|set|add: distribution}}}}")
            n = _count(sample.get("n", 100), f"{w}.n")
            check_count(f"cases ({len(cases)} + {n:,} samples)", len(cases) + n, MAX_CASES, f"{w}.n")
            seed = sample.get("seed", 0)
            if not isinstance(seed, int) or isinstance(seed, bool):
                raise InputError(f"{w}.seed: must be an integer, got {seed!r}")
            dists = []
            for key, spec in (sample["params"] or {}).items():
                wk = f"{w}.params.{key}"
                path = space.resolve(key, wk)
                op, raw = _split_modifier(spec, wk)
                dists.append((path, op, distribution(raw, f"{wk}.{op}")))
                note(path)
                sampled.append(path)
            U = np.random.default_rng(seed).random((n, len(dists)))
            columns = {}
            for j, (path, op, d) in enumerate(dists):
                v = Modifier(op, d.ppf(U[:, j])).apply(space.default[path])     # (n,) at once
                bad = np.nonzero(~space.allows(path, v))[0]
                if bad.size:                  # the first sample out of range, as a check of each would name it
                    space.check(path, float(v[bad[0]]), f"{w}.params.{path}: sample {bad[0]} (narrow the "
                                                        f"distribution or give it bounds)")
                columns[path] = v.tolist()    # Python floats, as the cases' other values
            names = list(columns)
            cases += [Case(f"sample-{i:04d}", "sample", dict(zip(names, row)))
                      for i, row in enumerate(zip(*columns.values()))]
        counts = Counter(c.id for c in cases)              # one pass (a count per id was quadratic: 3.7 s for 10,000)
        dup = sorted(i for i, k in counts.items() if k > 1)
        if dup:
            raise InputError(f"{where}: case names must be unique, repeated: {dup}")
        return Variations(cases, varied, sampled)


# -- the study file --------------------------------------------------------------------------------
@dataclass
class Study:
    """A parsed and checked study. ``model_ref`` is what ``myodyn.load`` takes (a built-in
    name or an absolute path); ``model_text`` the model file's text (shipped to remote workers);
    ``task`` {kind: spec}; ``outcomes`` the parsed outcome list; ``cases`` all cases."""

    source: str
    name: str
    model_ref: str
    model_text: str | None
    task_kind: str
    task_spec: dict
    outcomes: list
    variations: Variations
    base_dir: str
    options: dict
    _model: object = field(default=None, repr=False, compare=False)

    @property
    def cases(self) -> list:
        return self.variations.cases

    @property
    def varied(self) -> list:
        return self.variations.varied

    @property
    def fingerprint(self) -> str:
        """A hash of everything that decides the cases' results (the journal is tied to it)."""
        if "_fingerprint" in self.__dict__:
            return self.__dict__["_fingerprint"]
        files = {}                      # the content of the files the task reads (excitations, motion, problem)
        for v in self.task_spec.values():
            p = Path(self.base_dir) / v if isinstance(v, str) else None
            if p is not None and p.is_file():
                files[v] = hashlib.sha1(p.read_bytes()).hexdigest()
        payload = json.dumps({"model": self.model_ref, "model_text": self.model_text, "task": self.task_kind,
                              "files": files,
                              "spec": self.task_spec, "outcomes": [o.column_names_key for o in self.outcomes],
                              "cases": [(c.id, sorted(c.values.items())) for c in self.cases]},
                             sort_keys=True, default=_exact_text)
        self.__dict__["_fingerprint"] = hashlib.sha1(payload.encode()).hexdigest()[:16]
        return self.__dict__["_fingerprint"]

    def light(self) -> "Study":
        """A copy for workers: the same fingerprint, no case list (cases travel with their chunk)."""
        fp = self.fingerprint
        other = Study(**{f.name: getattr(self, f.name) for f in fields(self)})
        other.variations = Variations([], list(self.varied), list(self.variations.sampled))
        other._model = None
        other.__dict__["_fingerprint"] = fp
        return other

    @property
    def model(self):
        if self._model is None:
            self._model = load_model(self.model_ref, self.model_text)
        return self._model

    def __getstate__(self):        # ship without the compiled model (workers rebuild it)
        d = dict(self.__dict__)
        d["_model"] = None
        return d


def load_model(ref, text=None):
    """``myodyn.load(ref)``; when ``ref`` is a file missing here (a remote worker) but its text was
    shipped, the text is written to a temporary file of the same name first."""
    import myodyn
    if text is not None and not Path(ref).exists():
        import tempfile
        folder = Path(tempfile.mkdtemp(prefix="myodyn-study-"))
        path = folder / Path(ref).name
        path.write_bytes(text.encode("utf-8", "surrogateescape"))     # the bytes as read
        ref = str(path)
    return myodyn.load(ref)


def read_study(path) -> Study:
    """Read and check a study file (YAML); every parameter path and outcome is checked against
    the model here, before any case runs. Errors (:class:`myodyn.InputError`) name the file and field."""
    from ..io.yaml_doc import read_yaml

    path = Path(path)
    doc = read_yaml(path, "study file", InputError)
    return study_from_dict(doc, source=str(path), base_dir=path.parent)


def study_from_dict(doc, source="<study>", base_dir=".") -> Study:
    """A :class:`Study` from the study file's content as a dict (see :func:`read_study`)."""
    import myodyn

    from .outcomes import parse_outcomes
    from .tasks import task_factory

    base_dir = Path(base_dir)
    if not isinstance(doc, dict):
        raise InputError(f"{source}: expected a mapping with model, task, vary and outcomes")
    allowed = {"name", "model", "task", "vary", "outcomes", "options"}
    unknown = set(doc) - allowed
    if unknown:
        raise InputError(f"{source}: unknown field(s) {sorted(unknown)}; allowed: {sorted(allowed)}")
    for key in ("model", "task"):
        if key not in doc:
            raise InputError(f"{source}: missing required field '{key}'")
    ref = str(doc["model"])
    text = None
    if ref not in myodyn.builtin_models():
        p = Path(ref) if Path(ref).is_absolute() else base_dir / ref
        if not p.exists() and myodyn.models.path(ref) is not None:
            p = myodyn.models.path(ref)          # a shipped file name (arm26.osim) not beside the study file
        if not p.exists():
            raise InputError(f"{source}: model: '{ref}' is neither a built-in model ({', '.join(myodyn.builtin_models())}) "
                             f"nor a file (looked for {p})")
        ref = str(p.resolve())
        from ..io.safe_read import MAX_MODEL_BYTES, read_bytes
        # the file's bytes, kept exactly (any encoding the reader accepts) for a remote worker to write back
        text = read_bytes(p, "model file", InputError, MAX_MODEL_BYTES).decode("utf-8", "surrogateescape")
    try:
        model = load_model(ref)
    except myodyn.MyodynError as e:
        raise InputError(f"{source}: model: {e}") from None
    task = doc["task"]
    if not (isinstance(task, dict) and len(task) == 1):
        raise InputError(f"{source}: task: expected one of {{simulate: ...}}, {{inverse: ...}}, {{track: ...}}, got {task!r}")
    kind, spec = next(iter(task.items()))
    spec = {} if spec is None else spec
    factory = task_factory(kind, f"{source}: task")
    space = ParameterSpace(model)
    variations = Variations.build(space, doc.get("vary"), f"{source}: vary")
    outcomes = parse_outcomes(doc.get("outcomes") or ["peak_angle", "final_angle"], model, kind, f"{source}: outcomes")
    options = doc.get("options") or {}
    if not isinstance(options, dict):
        raise InputError(f"{source}: options: expected a mapping")
    unknown = set(options) - set(OPTIONS)
    if unknown:
        raise InputError(f"{source}: options: unknown field(s) {sorted(unknown)}; allowed: {', '.join(OPTIONS)}")
    size = options.get("chunk_size")
    if size is not None and (not isinstance(size, int) or isinstance(size, bool) or size < 1):
        raise InputError(f"{source}: options.chunk_size: cases per worker call, an integer >= 1; got {size!r}")
    for flag in ("local_sensitivity", "processes"):
        if flag in options and not isinstance(options[flag], bool):
            raise InputError(f"{source}: options.{flag}: true or false, got {options[flag]!r}")
    study = Study(source, str(doc.get("name") or Path(source).stem), ref, text, kind, spec, outcomes, variations,
                  str(base_dir.resolve()), options, model)
    if DELAY in study.varied and kind != "simulate":
        raise InputError(f"{source}: vary: {DELAY} applies to simulate tasks only, not {kind}")
    factory(study)           # checks the task's fields (files exist, names known) before anything runs
    return study


def _exact_text(value):
    """JSON stand-in for a value of the task (an array, a DataFrame of excitations): its full
    content, hashed (``str`` would abbreviate a long array and let two tasks share a journal)."""
    import numpy as np
    if hasattr(value, "to_csv"):
        return "table:" + hashlib.sha1(value.to_csv().encode()).hexdigest()
    if isinstance(value, np.ndarray):
        return "array:" + hashlib.sha1(np.ascontiguousarray(value, dtype=float).tobytes()).hexdigest()
    return str(value)

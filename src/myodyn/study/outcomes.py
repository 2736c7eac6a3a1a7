"""Outcome measures: scalars per case computed from its trajectory.

A task hands each case's motion over as a :class:`Trajectory` (time and named series, OpenSim
paths); an :class:`Outcome` turns it into one or more table columns. Units in the table:
angles deg, angular speeds deg/s, times s, forces N, moments N m, effort s (the integral of the
sum of squared activations).

========================  =============================================  =========================
name (options)             value                                          columns
========================  =============================================  =========================
peak_angle (coordinate)    max q                                          peak_angle[.COORD]
min_angle (coordinate)     min q                                          min_angle[.COORD]
final_angle (coordinate)   q(t_end)                                       final_angle[.COORD]
range_of_motion            max q - min q                                  range_of_motion[.COORD]
peak_speed (coordinate)    max |q'|                                       peak_speed[.COORD]
time_to_target (angle,     first time q reaches ``angle`` (crossing it    time_to_target[.COORD]
  coordinate)              from the start value; NaN if never)
peak_tendon_force          max tendon force per muscle                    peak_tendon_force.MUSCLE
  (muscles)
peak_activation (muscles)  max activation per muscle                      peak_activation.MUSCLE
effort                     integral of sum_i a_i^2 dt (trapezoid)         effort
rms_vs_baseline            RMS over time of q - q_baseline                rms_vs_baseline[.COORD]
peak_moment (coordinate)   max |net muscle moment| (inverse tasks)        peak_moment[.COORD]
report                     the solver report's numbers (tracking:         report.KEY
                           converged, iterations, objective, ...)
========================  =============================================  =========================

Without ``coordinate`` an angle outcome is about the model's first coordinate and its column
has no suffix; ``as: NAME`` renames a single-column outcome.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError


@dataclass
class Trajectory:
    """One case's motion: ``time`` (n_t,) s and ``columns`` {OpenSim path: (n_t,) array, SI}
    (``/jointset/J/C/value`` rad, ``/speed`` rad/s, ``/forceset/M/activation``,
    ``/forceset/M|tendon_force`` N, ``/forceset/M`` excitation, ``|moment`` N m); ``report``
    {key: number} from the solver."""

    time: np.ndarray
    columns: dict
    report: dict = field(default_factory=dict)

    def to_table(self) -> dict:
        """{"time": ..., path: ...} with equal-length float arrays (for the columnar store)."""
        return {"time": np.asarray(self.time, dtype=float), **{k: np.asarray(v, dtype=float) for k, v in self.columns.items()}}


_ANGLE = ("peak_angle", "min_angle", "final_angle", "range_of_motion", "peak_speed", "time_to_target",
          "rms_vs_baseline", "peak_moment")
_MUSCLE = ("peak_tendon_force", "peak_activation")
KINDS = _ANGLE + _MUSCLE + ("effort", "report")
UNITS = {"peak_angle": "deg", "min_angle": "deg", "final_angle": "deg", "range_of_motion": "deg",
         "peak_speed": "deg/s", "time_to_target": "s", "rms_vs_baseline": "deg", "peak_moment": "N m",
         "peak_tendon_force": "N", "peak_activation": "-", "effort": "s", "report": ""}
DESCRIPTION = {"peak_angle": "highest {c} angle", "min_angle": "lowest {c} angle", "final_angle": "{c} angle at the end",
               "range_of_motion": "{c} range of motion", "peak_speed": "fastest {c} speed",
               "time_to_target": "time for {c} to reach {target}", "rms_vs_baseline": "RMS difference of {c} from the baseline",
               "peak_moment": "largest net muscle moment about {c}", "peak_tendon_force": "peak tendon force",
               "peak_activation": "peak activation", "effort": "muscle effort (integral of squared activations)",
               "report": "solver report"}


@dataclass(frozen=True)
class Outcome:
    """One requested outcome: ``kind`` (see the module table), its options, its table columns."""

    kind: str
    coordinate: str | None = None       # coordinate name
    coordinate_path: str | None = None  # /jointset/J/C
    muscles: tuple = ()
    target: float | None = None         # rad, time_to_target
    rename: str | None = None
    columns: tuple = ()
    keys: tuple = ()                    # report keys

    @property
    def column_names_key(self):
        return [self.kind, self.coordinate, list(self.muscles), self.target, list(self.columns)]

    @property
    def unit(self) -> str:
        return UNITS[self.kind]

    def describe(self, column=None) -> str:
        c = self.coordinate
        text = DESCRIPTION[self.kind].format(c=c, target=f"{math.degrees(self.target or 0):.4g} deg")
        if column and self.kind in _MUSCLE:
            text += f" of the {column.split('.', 1)[1]}"
        return text

    def needs(self) -> set:
        """Series the trajectory must hold."""
        cp = self.coordinate_path
        if self.kind in ("peak_speed",):
            return {cp + "/speed"}
        if self.kind == "peak_moment":
            return {cp + "|moment"}
        if self.kind in _ANGLE:
            return {cp + "/value"}
        if self.kind == "peak_tendon_force":
            return {f"/forceset/{m}|tendon_force" for m in self.muscles}
        if self.kind in ("peak_activation", "effort"):
            return {f"/forceset/{m}/activation" for m in self.muscles}
        return set()

    def evaluate(self, traj: Trajectory, baseline: Trajectory | None = None) -> dict:
        """{column: value} in the table's units (deg, s, N ...). The series may carry a leading
        case axis ((n_case, n_t) arrays, report values (n_case,)): the values are then (n_case,)
        arrays, one per case, the same numbers as case by case."""
        col = traj.columns
        k = self.kind
        if k == "report":
            return {c: _number(traj.report.get(key)) for c, key in zip(self.columns, self.keys)}
        if k in _MUSCLE:
            key = "|tendon_force" if k == "peak_tendon_force" else "/activation"
            return {c: _value(np.max(col[f"/forceset/{m}{key}"], axis=-1)) for c, m in zip(self.columns, self.muscles)}
        if k == "effort":
            a2 = sum(np.asarray(col[f"/forceset/{m}/activation"]) ** 2 for m in self.muscles)
            return {self.columns[0]: _value(np.trapezoid(a2, traj.time, axis=-1))}
        cp = self.coordinate_path
        if k == "peak_speed":
            return {self.columns[0]: _value(np.degrees(np.max(np.abs(col[cp + "/speed"]), axis=-1)))}
        if k == "peak_moment":
            return {self.columns[0]: _value(np.max(np.abs(col[cp + "|moment"]), axis=-1))}
        q = np.asarray(col[cp + "/value"], dtype=float)
        if k == "peak_angle":
            v = np.degrees(np.max(q, axis=-1))
        elif k == "min_angle":
            v = np.degrees(np.min(q, axis=-1))
        elif k == "final_angle":
            v = np.degrees(q[..., -1])
        elif k == "range_of_motion":
            v = np.degrees(np.max(q, axis=-1) - np.min(q, axis=-1))
        elif k == "time_to_target":
            v = _crossing_time(traj.time, q, self.target)
        elif k == "rms_vs_baseline":
            if baseline is None:
                v = np.full(q.shape[:-1], math.nan)
            else:
                qb = np.interp(traj.time, baseline.time, baseline.columns[cp + "/value"])
                v = np.degrees(np.sqrt(np.mean((q - qb) ** 2, axis=-1)))
        else:                                    # pragma: no cover
            raise AssertionError(k)
        return {self.columns[0]: _value(v)}


def _value(v):
    """A float for one case, a float array (n_case,) for many."""
    v = np.asarray(v, dtype=float)
    return float(v) if v.ndim == 0 else v


def _number(v):
    if isinstance(v, bool):
        return float(v)
    if isinstance(v, np.ndarray):
        return v.astype(float)
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def _crossing_time(t, q, target):
    """First time (s) q reaches ``target`` from its start (linear interpolation); NaN if never.
    ``q`` (n_t,) or (n_case, n_t): a float or (n_case,) times."""
    t = np.asarray(t, dtype=float)
    d = np.atleast_2d(q) - target
    start = d[:, :1]
    crossed = np.sign(d[:, 1:]) != np.sign(start)
    hit = crossed.any(axis=1)
    i = np.argmax(crossed, axis=1)                   # the first crossing of each case
    rows = np.arange(d.shape[0])
    d_i, d_j = d[rows, i], d[rows, i + 1]            # i <= n_t - 2: the interval [t_i, t_i+1] of the crossing
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(hit, t[i] + (t[i + 1] - t[i]) * d_i / (d_i - d_j), math.nan)
    out = np.where(start[:, 0] == 0, float(t[0]), out)
    return float(out[0]) if np.ndim(q) == 1 else out


def parse_outcomes(spec, model, task_kind: str, where: str) -> list:
    """Outcomes from the study file's list: names or {name: {options}}, checked against the model."""
    from .spec import quantity

    if not isinstance(spec, (list, tuple)) or not spec:
        raise InputError(f"{where}: expected a list of outcomes, e.g. [peak_angle, final_angle]; known: {', '.join(KINDS)}")
    out, seen = [], set()
    for i, item in enumerate(spec):
        w = f"{where}[{i}]"
        if isinstance(item, str):
            kind, opts = item, {}
        elif isinstance(item, dict) and len(item) == 1:
            kind, opts = next(iter(item.items()))
            opts = opts or {}
            if not isinstance(opts, dict):
                raise InputError(f"{w}: options of {kind} must be a mapping, got {opts!r}")
        else:
            raise InputError(f"{w}: expected an outcome name or {{name: {{options}}}}, got {item!r}")
        if kind not in KINDS:
            import difflib
            near = difflib.get_close_matches(str(kind), KINDS, n=3)
            raise InputError(f"{w}: unknown outcome '{kind}'" + (f"; did you mean {', '.join(near)}?" if near else "")
                             + f" Known: {', '.join(KINDS)}")
        allowed = {"coordinate", "as"} | ({"angle"} if kind == "time_to_target" else set()) \
            | ({"muscles"} if kind in _MUSCLE + ("effort",) else set()) | ({"keys"} if kind == "report" else set())
        unknown = set(opts) - allowed
        if unknown:
            raise InputError(f"{w}: {kind}: unknown option(s) {sorted(unknown)}; allowed: {sorted(allowed)}")
        if kind == "peak_speed" and task_kind not in ("simulate", "inverse", "track"):
            raise InputError(f"{w}: peak_speed needs a motion")
        if kind == "peak_moment" and task_kind != "inverse":
            raise InputError(f"{w}: peak_moment is an outcome of inverse tasks (the net muscle moment), not {task_kind}")
        coord = opts.get("coordinate")
        names = model.coordinate_names
        if coord is not None and coord not in names:
            raise InputError(f"{w}: {kind}: unknown coordinate '{coord}'; the model's coordinates are {', '.join(names)}")
        c = coord or names[0]
        cpath = model.skeleton.coordinate_paths()[names.index(c)]
        muscles = opts.get("muscles", model.muscle_names)
        muscles = [muscles] if isinstance(muscles, str) else list(muscles)
        for m in muscles:
            if m not in model.muscle_names:
                raise InputError(f"{w}: {kind}: unknown muscle '{m}'; the model's muscles are {', '.join(model.muscle_names)}")
        target = None
        if kind == "time_to_target":
            if "angle" not in opts:
                raise InputError(f"{w}: time_to_target needs angle: (e.g. {{time_to_target: {{angle: 90 deg}}}})")
            target = quantity(opts["angle"] if isinstance(opts["angle"], str) else f"{opts['angle']} deg", f"{w}.angle")
        suffix = f".{coord}" if coord else ""
        keys = ()
        if kind in _MUSCLE:
            cols = tuple(f"{kind}.{m}" for m in muscles)
        elif kind == "effort":
            cols = ("effort",)
        elif kind == "report":
            keys = tuple(opts.get("keys") or ())
            if not keys:
                raise InputError(f"{w}: report needs keys: [...] (e.g. converged, iterations, objective)")
            cols = tuple(f"report.{k}" for k in keys)
        else:
            cols = (f"{kind}{suffix}",)
        if "as" in opts:
            if len(cols) != 1:
                raise InputError(f"{w}: 'as' renames single-column outcomes; {kind} has {len(cols)} columns")
            cols = (str(opts["as"]),)
        dup = seen & set(cols)
        if dup:
            raise InputError(f"{w}: column(s) {sorted(dup)} requested twice; rename one with 'as'")
        seen |= set(cols)
        out.append(Outcome(kind, c, cpath, tuple(muscles), target, opts.get("as"), cols, keys))
    return out


def evaluate_all(outcomes, traj, baseline=None) -> dict:
    values = {}
    for o in outcomes:
        values.update(o.evaluate(traj, baseline))
    return values

"""The tracking problem: what every method (collocation, shooting, pattern search, CMA-ES) solves.

Find excitations e(t) in [e_min, e_max] on [t0, t1] minimising

    J = sum_c w_c int (q_c(t) - q_hat_c(t))^2 dt  +  w_e int sum_i e_i(t)^2 dt        (rad^2 s, s)

(the effort term on activations instead with ``effort_of="activation"``) plus, when ``rate_weight``
w_r > 0, the excitation-rate regularisation w_r int sum_i (de_i/dt)^2 dt (s^-1; excitations linear
between nodes, so de/dt is constant on each interval), subject to the model's
dynamics x' = f(t, x, u, p), bounds on the states, an initial state (coordinates from the target's
first row, speeds 0, activation = excitation, muscle static equilibrium: the defaults), optional
terminal conditions x_i(t1) = value, and optional path constraints (tendon force caps, N).
This is the course's equation 10 and Moco's elbow tracking problem (MocoStateTrackingGoal weight 1,
MocoControlGoal weight 0.01).

Defaults are the issue's reference problem. In Python::

    problem = TrackingProblem(target=minimum_jerk("elbow_flexion", 30deg, 90deg, 0, 1))

or in a YAML problem file (:func:`load_problem`; every key optional except ``target`` when the
caller gives none; angles in SI or with a ``deg`` suffix)::

    target: target.csv            # or {function: minimum_jerk, coordinate: elbow_flexion,
                                  #     start: 30deg, end: 90deg, t_start: 0, t_end: 1}
    time: [0, 1]                  # s; default the target's span
    tracking: {elbow_flexion: 1}  # weights per tracked coordinate (default 1 each)
    effort: {weight: 0.01, of: excitation, rate_weight: auto}
    excitation_bounds: [0.01, 1]
    state_bounds: {/jointset/elbow/elbow_flexion/speed: [-20, 20]}
    initial: {coordinates: target, speeds: 0, activation: excitation, equilibrium: true}
    final: {/jointset/elbow/elbow_flexion/speed: 0}
    path: {max_tendon_force: {flexor: 150}}
    solver: {scheme: hermite-simpson, mesh: 50, tol: 1e-6, max_iter: 1000, nodes: 21}
    parameters: {flexor/max_isometric_force: 300}
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from .. import validate
from ..continuation import auto_rate_weight
from ..errors import InputError

SCHEMES = ("hermite-simpson", "trapezoidal")
#: default speed bounds, rad/s (as Moco's reference script)
SPEED_BOUND = 20.0
#: default bounds on a normalised tendon force state (Moco's reference script)
TENDON_FORCE_BOUNDS = (0.0, 2.0)
#: YAML key of each TrackingProblem field (named in error messages)
YAML_KEYS = {"target": "target", "time": "time", "weights": "tracking", "effort_weight": "effort.weight",
             "effort_of": "effort.of", "rate_weight": "effort.rate_weight", "excitation_bounds": "excitation_bounds", "state_bounds": "state_bounds",
             "initial_coordinates": "initial.coordinates", "initial_speeds": "initial.speeds",
             "initial_activation": "initial.activation", "initial_equilibrium": "initial.equilibrium",
             "final": "final", "max_tendon_force": "path.max_tendon_force", "scheme": "solver.scheme",
             "mesh": "solver.mesh", "tol": "solver.tol", "max_iter": "solver.max_iter", "nodes": "solver.nodes",
             "parameters": "parameters"}


# -- targets ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Target:
    """Desired coordinate values q_hat(t), rad.

    ``coordinates``: names as the file gave them (``elbow_flexion``, ``/jointset/elbow/elbow_flexion``
    or ``.../value``); either samples ``times`` (n_t,) s and ``values`` (n_t, n_c) rad, interpolated
    by a not-a-knot cubic spline (linear below 4 samples), or ``function`` t (n,) -> (n, n_c) rad on
    [t_start, t_end].
    """

    coordinates: tuple
    times: np.ndarray | None = None
    values: np.ndarray | None = None
    function: object = None
    t_start: float = 0.0
    t_end: float = 1.0
    source: str = "target"

    def __post_init__(self):
        object.__setattr__(self, "coordinates", tuple(self.coordinates))
        if self.function is None:
            t = np.asarray(self.times, dtype=float).ravel()
            v = np.asarray(self.values, dtype=float).reshape(t.size, -1)
            if t.size < 2:
                raise InputError(f"{self.source}: a target needs at least 2 rows, got {t.size}")
            if v.shape[1] != len(self.coordinates):
                raise InputError(f"{self.source}: {v.shape[1]} value columns for {len(self.coordinates)} coordinates")
            if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
                raise InputError(f"{self.source}: target values must be finite numbers")
            bad = np.nonzero(~(np.diff(t) > 0))[0]
            if bad.size:
                raise InputError(f"{self.source}: column 'time' must increase strictly (row {int(bad[0]) + 3})")
            object.__setattr__(self, "times", t)
            object.__setattr__(self, "values", v)
            object.__setattr__(self, "t_start", float(t[0]))
            object.__setattr__(self, "t_end", float(t[-1]))
        elif not callable(self.function):
            raise InputError(f"{self.source}: function must be callable t -> q_hat(t)")
        if not self.t_end > self.t_start:
            raise InputError(f"{self.source}: the target's time span must be positive, got "
                             f"[{self.t_start}, {self.t_end}] s")

    def __call__(self, t) -> np.ndarray:
        """q_hat at times t (n,) s: (n, n_c) rad."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if self.function is not None:
            return np.asarray(self.function(t), dtype=float).reshape(t.size, len(self.coordinates))
        if self.times.size >= 4:
            return not_a_knot_spline(self.times, self.values, np.clip(t, self.t_start, self.t_end))
        return np.column_stack([np.interp(t, self.times, self.values[:, j]) for j in range(self.values.shape[1])])


def not_a_knot_spline(x, y, t):
    """The cubic spline through (x, y) with not-a-knot ends (the third derivative continuous at the
    second and the second-last knot; de Boor 1978, ch. IV), evaluated at ``t`` inside [x_0, x_-1]:
    ``x`` (n,) increasing, n >= 4, ``y`` (n, n_c), returns (len(t), n_c). The knot slopes solve a
    tridiagonal system (eliminated in order, O(n)); the same spline as
    ``scipy.interpolate.CubicSpline(x, y)`` (within 1e-13 of it, tests/test_tracking.py) without
    scipy.interpolate's 0.5 s import."""
    x, y, t = np.asarray(x, dtype=float), np.asarray(y, dtype=float), np.asarray(t, dtype=float)
    h = np.diff(x)
    d = np.diff(y, axis=0) / h[:, None]                      # the intervals' slopes
    n = x.size
    sub, diag, sup = np.zeros(n), np.zeros(n), np.zeros(n)   # row i: sub s_i-1 + diag s_i + sup s_i+1 = rhs
    rhs = np.zeros((n, y.shape[1]))
    sub[1:-1], diag[1:-1], sup[1:-1] = h[1:], 2 * (h[:-1] + h[1:]), h[:-1]
    rhs[1:-1] = 3 * (h[1:, None] * d[:-1] + h[:-1, None] * d[1:])
    diag[0], sup[0] = h[1], h[0] + h[1]
    rhs[0] = ((h[0] + 2 * sup[0]) * h[1] * d[0] + h[0] ** 2 * d[1]) / sup[0]
    sub[-1], diag[-1] = h[-1] + h[-2], h[-2]
    rhs[-1] = (h[-1] ** 2 * d[-2] + (2 * sub[-1] + h[-1]) * h[-2] * d[-1]) / sub[-1]
    for i in range(1, n):                                    # forward elimination
        m = sub[i] / diag[i - 1]
        diag[i] -= m * sup[i - 1]
        rhs[i] -= m * rhs[i - 1]
    s = np.zeros_like(rhs)
    s[-1] = rhs[-1] / diag[-1]
    for i in range(n - 2, -1, -1):                           # back substitution
        s[i] = (rhs[i] - sup[i] * s[i + 1]) / diag[i]
    k = np.clip(np.searchsorted(x, t, side="right") - 1, 0, n - 2)
    u = (t - x[k])[:, None]
    hk = h[k][:, None]
    c2 = (3 * d[k] - 2 * s[k] - s[k + 1]) / hk               # y_k + s_k u + c2 u^2 + c3 u^3 on interval k
    c3 = (s[k] + s[k + 1] - 2 * d[k]) / hk ** 2
    return y[k] + u * (s[k] + u * (c2 + u * c3))


def minimum_jerk(coordinate, start, end, t_start=0.0, t_end=1.0) -> Target:
    """q_hat = start + (end - start)(10 s^3 - 15 s^4 + 6 s^5), s = (t - t_start)/(t_end - t_start)
    (Flash & Hogan 1985); start, end rad, times s."""
    start, end, t_start, t_end = float(start), float(end), float(t_start), float(t_end)

    def q_hat(t):
        s = np.clip((t - t_start) / (t_end - t_start), 0.0, 1.0)
        return (start + (end - start) * (10 * s**3 - 15 * s**4 + 6 * s**5))[:, None]

    return Target((coordinate,), function=q_hat, t_start=t_start, t_end=t_end,
                  source=f"minimum_jerk({coordinate}, {math.degrees(start):g} deg -> {math.degrees(end):g} deg)")


def read_target(path) -> Target:
    """A target file: CSV (``time`` + one column per coordinate; lines starting with # skipped) or
    .sto/.mot (``inDegrees=yes`` converts to rad). Columns ``/jointset/J/C/value``, ``/jointset/J/C`` or
    ``C``, radians; columns of speeds (``.../speed``) are ignored."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: target file not found")
    in_degrees = False
    if path.suffix.lower() in (".sto", ".mot"):
        from ..io.sto import read_sto
        header, names, data = read_sto(path)
        in_degrees = header.get("inDegrees", "no").strip().lower() == "yes"
    else:
        from ..io.excitations import parse_csv_text
        from ..io.safe_read import read_text
        names, data = parse_csv_text(path, read_text(path, "target file", InputError), "target file",
                                     "time,/jointset/J/C/value,...")
    if "time" not in names:
        raise InputError(f"{path}: no 'time' column; columns are {names}")
    cols = [j for j, n in enumerate(names) if n != "time" and not n.endswith("/speed")]
    if not cols:
        raise InputError(f"{path}: no coordinate columns besides 'time' (expected /jointset/J/C/value)")
    values = data[:, cols]
    if in_degrees:
        values = np.radians(values)
    return Target(tuple(names[j] for j in cols), data[:, names.index("time")], values, source=str(path))


def coordinate_index(model, name, where="target") -> int:
    """Index of a coordinate named ``C``, ``/jointset/J/C`` or ``/jointset/J/C/value``."""
    paths = model.skeleton.coordinate_paths()
    for j, (c, p) in enumerate(zip(model.coordinate_names, paths)):
        if name in (c, p, p + "/value"):
            return j
    raise InputError(f"{where}: '{name}' is not a coordinate of model {model.name}; coordinates are "
                     f"{', '.join(p + '/value' for p in paths)}")


# -- the problem --------------------------------------------------------------------------------
@dataclass(frozen=True)
class TrackingProblem:
    """One tracking problem, shared by every method (fields: see the module docstring; SI units).

    ``time``: (t0, t1) s or None for the target's span. ``weights``: {coordinate: w} (missing: 1).
    ``effort_of``: ``"excitation"`` or ``"activation"``. ``state_bounds``: {state path: (lo, hi)}
    overriding the defaults (coordinate range, speeds +-20 rad/s, activation in the excitation
    bounds, normalised tendon force [0, 2]). ``initial_coordinates``: ``"target"``, ``"free"`` or
    {coordinate: rad}; ``initial_speeds``: a number (rad/s) or ``"free"``; ``initial_activation``:
    ``"excitation"`` or ``"free"``; ``final``: {state path: value}. ``max_tendon_force``:
    {muscle: N}. ``scheme``, ``mesh``: collocation; ``nodes``: excitation nodes of shooting and the
    derivative-free methods; ``tol``, ``max_iter``: solver tolerance and iteration cap.
    ``rate_weight``: weight of int sum (de/dt)^2 dt (s); ``"auto"`` is 0 for models whose muscles are
    smooth (De Groote 2016: the issue's reference problem unchanged) and RATE_WEIGHT_KINKED for models
    with Thelen/Winters first-order activation (Thelen 2003, Millard 2012 files), whose optimum
    otherwise chatters: pulses of excitation that a forward simulation does not reproduce (measured:
    replay errors of 4-13 deg on the elbows, at every mesh from 50 to 200 intervals).
    """

    target: Target | None = None
    time: tuple | None = None
    weights: dict = field(default_factory=dict)
    effort_weight: float = 0.01
    effort_of: str = "excitation"
    rate_weight: object = "auto"
    excitation_bounds: tuple = (0.01, 1.0)
    state_bounds: dict = field(default_factory=dict)
    initial_coordinates: object = "target"
    initial_speeds: object = 0.0
    initial_activation: str = "excitation"
    initial_equilibrium: bool = True
    final: dict = field(default_factory=dict)
    max_tendon_force: dict = field(default_factory=dict)
    scheme: str = "hermite-simpson"
    mesh: int = 50
    tol: float = 1e-6
    max_iter: int = 1000
    nodes: int = 21
    parameters: dict = field(default_factory=dict)
    source: str = "tracking problem"

    def _bad(self, name, rule, value):
        key = YAML_KEYS.get(name, name)
        return InputError(f"{self.source}: field '{key}' {rule}, got {value!r}")

    def __post_init__(self):
        if self.target is not None and not isinstance(self.target, Target):
            raise self._bad("target", "must be a Target (read_target, minimum_jerk or Target(...))", self.target)
        if self.time is not None:
            t = self.time
            if not (isinstance(t, (tuple, list)) and len(t) == 2 and all(_is_num(v) for v in t) and t[1] > t[0]):
                raise self._bad("time", "must be [t_start, t_end] in s with t_end > t_start", t)
            object.__setattr__(self, "time", (float(t[0]), float(t[1])))
        for name in ("weights", "state_bounds", "final", "max_tendon_force", "parameters"):
            if not isinstance(getattr(self, name), dict):
                raise self._bad(name, "must be a mapping", getattr(self, name))
        for c, w in self.weights.items():
            if not (_is_num(w) and w >= 0):
                raise self._bad("weights", f"weight of {c} must be a number >= 0", w)
        if not (_is_num(self.effort_weight) and self.effort_weight >= 0):
            raise self._bad("effort_weight", "must be a number >= 0", self.effort_weight)
        if not (self.rate_weight == "auto" or (_is_num(self.rate_weight) and self.rate_weight >= 0)):
            raise self._bad("rate_weight", "must be 'auto' or a number >= 0 (s)", self.rate_weight)
        if self.effort_of not in ("excitation", "activation"):
            raise self._bad("effort_of", "must be 'excitation' or 'activation'", self.effort_of)
        lo_hi = self.excitation_bounds
        if not (isinstance(lo_hi, (tuple, list)) and len(lo_hi) == 2 and all(_is_num(v) for v in lo_hi)
                and 0.0 <= lo_hi[0] < lo_hi[1] <= 1.0):
            raise self._bad("excitation_bounds", "must be [lo, hi] with 0 <= lo < hi <= 1", lo_hi)
        object.__setattr__(self, "excitation_bounds", (float(lo_hi[0]), float(lo_hi[1])))
        for s, b in self.state_bounds.items():
            if not (isinstance(b, (tuple, list)) and len(b) == 2 and all(_is_num(v) for v in b) and b[0] <= b[1]):
                raise self._bad("state_bounds", f"entry {s} must be [lo, hi] with lo <= hi", b)
        ic = self.initial_coordinates
        if not (ic in ("target", "free") or (isinstance(ic, dict) and all(_is_num(v) for v in ic.values()))):
            raise self._bad("initial_coordinates", "must be 'target', 'free' or {coordinate: rad}", ic)
        if not (self.initial_speeds == "free" or _is_num(self.initial_speeds)):
            raise self._bad("initial_speeds", "must be a number (rad/s) or 'free'", self.initial_speeds)
        if self.initial_activation not in ("excitation", "free"):
            raise self._bad("initial_activation", "must be 'excitation' or 'free'", self.initial_activation)
        if not isinstance(self.initial_equilibrium, bool):
            raise self._bad("initial_equilibrium", "must be true or false", self.initial_equilibrium)
        for s, v in self.final.items():
            if not _is_num(v):
                raise self._bad("final", f"value of {s} must be a number (SI)", v)
        for m, v in self.max_tendon_force.items():
            if not (_is_num(v) and v > 0):
                raise self._bad("max_tendon_force", f"cap of {m} must be a force > 0 N", v)
        if self.scheme not in SCHEMES:
            raise self._bad("scheme", f"must be one of {', '.join(SCHEMES)}", self.scheme)
        for name, lo, hi in (("mesh", 2, 2000), ("max_iter", 1, 10**6), ("nodes", 2, 500)):
            v = getattr(self, name)
            if not (isinstance(v, int) and not isinstance(v, bool) and lo <= v <= hi):
                raise self._bad(name, f"must be an integer in [{lo}, {hi}]", v)
        if not (_is_num(self.tol) and 0 < self.tol < 1):
            raise self._bad("tol", "must be a number in (0, 1)", self.tol)

    def with_target(self, target) -> "TrackingProblem":
        return replace(self, target=target)

    # -- resolution against a model (names checked, defaults filled) -----------------------------
    def span(self) -> tuple:
        if self.time is not None:
            return self.time
        if self.target is None:
            raise InputError(f"{self.source}: no target given (field 'target', or --target on the command line)")
        return (self.target.t_start, self.target.t_end)

    def resolve(self, model) -> "Resolved":
        """Check every name against ``model`` and return the numbers the methods use."""
        if self.target is None:
            raise InputError(f"{self.source}: no target given (field 'target', or --target on the command line)")
        if not model.muscles:
            raise InputError(f"{model.source}: tracking needs muscles; model {model.name} has none")
        t0, t1 = self.span()
        if self.target.function is None and (t0 < self.target.t_start - 1e-12 or t1 > self.target.t_end + 1e-12):
            raise InputError(f"{self.source}: field 'time' [{t0:g}, {t1:g}] s lies outside the target's samples "
                             f"[{self.target.t_start:g}, {self.target.t_end:g}] s ({self.target.source})")
        sys_, nq = model.system, model.system.n_q
        tracked = [coordinate_index(model, c, self.target.source) for c in self.target.coordinates]
        if len(set(tracked)) != len(tracked):
            raise InputError(f"{self.target.source}: a coordinate has two columns")
        w = np.zeros(len(tracked))
        for i, j in enumerate(tracked):
            w[i] = 1.0
        for c, v in self.weights.items():
            j = coordinate_index(model, c, f"{self.source}: field 'tracking'")
            if j not in tracked:
                raise InputError(f"{self.source}: field 'tracking' weights {c}, which the target does not have")
            w[tracked.index(j)] = float(v)
        e_lo, e_hi = self.excitation_bounds
        lo, hi = _default_state_bounds(model, e_lo, e_hi)
        for s, (a, b) in self.state_bounds.items():
            i = _state_index(model, s, f"{self.source}: field 'state_bounds'")
            lo[i], hi[i] = float(a), float(b)
        x0_fixed = np.full(sys_.n_x, np.nan)
        q_hat0 = self.target(np.array([t0]))[0]
        coords = model.skeleton.coordinates
        for j, c in enumerate(coords):
            if c.locked:
                x0_fixed[j] = c.default_value
        ic = self.initial_coordinates
        if ic == "target":
            for i, j in enumerate(tracked):
                x0_fixed[j] = q_hat0[i]
        elif isinstance(ic, dict):
            for c, v in ic.items():
                x0_fixed[coordinate_index(model, c, f"{self.source}: field 'initial.coordinates'")] = float(v)
        if self.initial_speeds != "free":
            x0_fixed[nq:2 * nq] = float(self.initial_speeds)
        for j, c in enumerate(coords):
            if c.locked:
                x0_fixed[nq + j] = 0.0
                lo[j] = hi[j] = c.default_value
                lo[nq + j] = hi[nq + j] = 0.0
        for i in np.nonzero(np.isfinite(x0_fixed))[0]:
            if not lo[i] - 1e-12 <= x0_fixed[i] <= hi[i] + 1e-12:
                raise InputError(f"{self.source}: the initial {model.states.names[i]} = {x0_fixed[i]:.6g} lies outside "
                                 f"its bounds [{lo[i]:.6g}, {hi[i]:.6g}] (field 'state_bounds' or the coordinate range)")
        final = {}
        for s, v in self.final.items():
            i = _state_index(model, s, f"{self.source}: field 'final'")
            if not lo[i] <= v <= hi[i]:
                raise InputError(f"{self.source}: field 'final': {s} = {v:g} is outside its bounds [{lo[i]:g}, {hi[i]:g}]")
            final[i] = float(v)
        caps = {}
        for m, v in self.max_tendon_force.items():
            if m not in model.muscle_names:
                raise InputError(f"{self.source}: field 'path.max_tendon_force': '{m}' is not a muscle of {model.name}; "
                                 f"muscles are {', '.join(model.muscle_names)}")
            caps[model.muscle_names.index(m)] = float(v)
        try:
            p = model.parameter_vector(self.parameters)
        except InputError as e:
            raise InputError(f"{self.source}: field 'parameters': {e}") from None
        if self.rate_weight == "auto":
            rate = auto_rate_weight(model)
        else:
            rate = float(self.rate_weight)
        unreachable = _unreachable_targets(self.target, model, (t0, t1), tracked, lo, hi)
        for note in unreachable:
            validate.warn(f"{self.target.source}: {note}")
        return Resolved(self, model, (t0, t1), tracked, w, lo, hi, x0_fixed, final, caps, p, rate, unreachable)


@dataclass(frozen=True)
class Resolved:
    """A problem checked against a model. ``tracked`` coordinate indices (n_c,), ``weights`` (n_c,),
    state bounds ``lo``/``hi`` (n_x,), ``x0_fixed`` (n_x,) with NaN where free, ``final`` {state
    index: value}, ``caps`` {muscle index: N}, ``p`` (n_p,), ``rate_weight`` (s) with "auto" resolved."""

    problem: TrackingProblem
    model: object
    span: tuple
    tracked: list
    weights: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    x0_fixed: np.ndarray
    final: dict
    caps: dict
    p: np.ndarray
    rate_weight: float = 0.0
    unreachable: tuple = ()

    def q_hat(self, t) -> np.ndarray:
        """Target at times t (n,): (n, n_c) rad."""
        return self.problem.target(t)

    def activation_rows(self):
        """[(muscle index, state index of its activation)] for the muscles with activation dynamics."""
        names, out = self.model.states.names, []
        for k, m in enumerate(self.model.muscles):
            key = f"/forceset/{m.name}/activation"
            if m.activation.states and key in names:
                out.append((k, names.index(key)))
        return out


def _state_index(model, name, where):
    try:
        return model.states.index(name, "state")
    except InputError as e:
        raise InputError(f"{where}: {e}") from None


#: target samples checked against the coordinates' bounds, besides the target's own sample times
TARGET_CHECK_POINTS = 501


def _unreachable_targets(target, model, span, tracked, lo, hi) -> tuple:
    """One note per tracked coordinate whose target leaves its bounds ``lo``/``hi`` (the coordinate's
    range, or the problem's state_bounds) within ``span``: the solver cannot follow it there, so
    its solution is not a tracking of the target (the report is flagged failed)."""
    t = np.linspace(span[0], span[1], TARGET_CHECK_POINTS)
    if target.function is None:
        t = np.union1d(t, target.times[(target.times >= span[0]) & (target.times <= span[1])])
    q = target(t)
    notes = []
    for i, j in enumerate(tracked):
        out = (q[:, i] < lo[j] - 1e-12) | (q[:, i] > hi[j] + 1e-12)
        if out.any():
            k = np.nonzero(out)[0]
            notes.append(f"the target of {model.coordinate_names[j]} leaves its bounds "
                         f"[{math.degrees(lo[j]):.4g}, {math.degrees(hi[j]):.4g}] deg over {t[k[0]]:.4g}..{t[k[-1]]:.4g} s "
                         f"(reaching {math.degrees(q[k, i][np.argmax(np.abs(q[k, i] - 0.5 * (lo[j] + hi[j])))]):.4g} deg): "
                         f"it cannot be tracked there")
    return tuple(notes)


def _default_state_bounds(model, e_lo, e_hi):
    """(lo, hi) (n_x,): coordinates in their range, speeds +-SPEED_BOUND, activations in the excitation
    bounds, the muscles' other states as their formulation bounds them (tendon force up to
    TENDON_FORCE_BOUNDS[1])."""
    nq = model.system.n_q
    lo, hi = np.full(model.system.n_x, -np.inf), np.full(model.system.n_x, np.inf)
    for j, c in enumerate(model.skeleton.coordinates):
        lo[j], hi[j] = c.range
        lo[nq + j], hi[nq + j] = -SPEED_BOUND, SPEED_BOUND
    for m in model.muscles:
        if m.activation.states:
            i = model.states.names.index(f"/forceset/{m.name}/activation")
            lo[i], hi[i] = e_lo, e_hi
        bounds = m.formulation.state_bounds(m, m.optimal_fiber_length, TENDON_FORCE_BOUNDS[1]) \
            if m.formulation.states else ()
        for s, (a, b) in zip(m.formulation.states, bounds):
            i = model.states.names.index(f"/forceset/{m.name}/{s}")
            lo[i], hi[i] = a, b
    return lo, hi


def _is_num(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


# -- YAML problem files -------------------------------------------------------------------------
_ANGLE = re.compile(r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(deg|rad|deg/s|rad/s)?\s*")


def _value(v, where, speed=None):
    """A number, or a string '30deg' / '1.2 rad/s' converted to SI. ``speed``: True for an angular
    speed (deg/s or rad/s only), False for an angle (deg or rad only), None for either."""
    if isinstance(v, str):
        m = _ANGLE.fullmatch(v)
        if not m:
            raise InputError(f"{where} must be a number, optionally with deg, rad, deg/s or rad/s, got {v!r}")
        if speed is not None and m.group(2) and m.group(2).endswith("/s") != speed:
            want = "an angular speed (deg/s or rad/s)" if speed else "an angle (deg or rad)"
            raise InputError(f"{where}: {v!r} has the unit of {'an angle' if speed else 'an angular speed'}, but this "
                             f"is {want}")
        x = float(m.group(1))
        return math.radians(x) if m.group(2) in ("deg", "deg/s") else x
    return v


def _float(v):
    """YAML 1.1 reads 1e-4 (no dot) as a string: such strings as numbers, anything else as given."""
    if isinstance(v, str):
        try:
            return float(v)
        except ValueError:
            return v
    return v


def load_problem(path, target=None) -> TrackingProblem:
    """Read a YAML problem file (see the module docstring). ``target`` (a :class:`Target`) replaces
    the file's. Errors name the file, the field and what is allowed."""
    from ..io.yaml_doc import read_yaml

    path = Path(path)
    raw = read_yaml(path, "problem file", InputError) or {}
    if not isinstance(raw, dict):
        raise InputError(f"{path}: a problem file is a mapping of fields (target, effort, solver, ...)")
    src = str(path)
    known = {"model"} | {key.split(".")[0] for key in YAML_KEYS.values()}
    unknown = set(raw) - known
    if unknown:
        raise InputError(f"{src}: unknown field(s) {', '.join(sorted(unknown))}; allowed: {', '.join(sorted(known))}")

    def sub(key, allowed):
        d = raw.get(key) or {}
        if not isinstance(d, dict):
            raise InputError(f"{src}: field '{key}' must be a mapping, got {d!r}")
        bad = set(d) - set(allowed)
        if bad:
            raise InputError(f"{src}: unknown field(s) {', '.join(f'{key}.{b}' for b in sorted(bad))}; allowed: "
                             f"{', '.join(f'{key}.{a}' for a in allowed)}")
        return d

    kw = {"source": src}
    if target is None and raw.get("target") is not None:
        kw["target"] = _target_field(raw["target"], path)
    elif target is not None:
        kw["target"] = target
    sections = {}                          # YAML_KEYS drives the rest: top-level keys, then sections
    for name, key in YAML_KEYS.items():
        if "." in key:
            sec, sub_key = key.split(".")
            sections.setdefault(sec, []).append((sub_key, name))
        elif name != "target" and key in raw:
            kw[name] = _field_value(name, raw[key], src)
    for sec, items in sections.items():
        d = sub(sec, [k for k, _ in items])
        for sub_key, name in items:
            if sub_key in d:
                kw[name] = _field_value(name, d[sub_key], src)
    return TrackingProblem(**kw)


def _field_value(name, v, src):
    """The YAML value of :class:`TrackingProblem` field ``name`` as the field takes it: numbers like 1e-4
    (strings to YAML 1.1) and angles with units ('30deg') converted; the checks are the field's own."""
    key = YAML_KEYS[name]
    where, entry = f"{src}: field '{key}'", (lambda k: f"{src}: field '{key}.{k}'")
    if name in ("effort_weight", "tol") or (name == "rate_weight" and v != "auto"):
        return _float(v)
    if name == "initial_speeds":
        return v if v == "free" else _value(v, where, speed=True)
    if name in ("state_bounds", "final", "initial_coordinates"):
        if not isinstance(v, dict):
            if name == "initial_coordinates":
                return v                                     # "target" or "free"
            shape = "{state path: [lo, hi]}" if name == "state_bounds" else "{state path: value}"
            raise InputError(f"{where} must be a mapping {shape}, got {v!r}")
        if name == "state_bounds":
            return {k: [_value(x, entry(k), str(k).endswith("speed")) for x in b] if isinstance(b, list) else b
                    for k, b in v.items()}
        return {k: _value(x, entry(k), str(k).endswith("speed")) for k, x in v.items()}
    return v


def _target_field(spec, path):
    src = f"{path}: field 'target'"
    if isinstance(spec, str):
        p = Path(spec)
        return read_target(p if p.is_absolute() else path.parent / p)
    if isinstance(spec, dict):
        if spec.get("function") != "minimum_jerk":
            raise InputError(f"{src}: 'function' must be minimum_jerk (or give a file name), got {spec.get('function')!r}")
        need = ("coordinate", "start", "end")
        missing = [k for k in need if k not in spec]
        if missing:
            raise InputError(f"{src}: minimum_jerk needs {', '.join(need)} (and optional t_start, t_end); missing "
                             f"{', '.join(missing)}")
        bad = set(spec) - {"function", "coordinate", "start", "end", "t_start", "t_end"}
        if bad:
            raise InputError(f"{src}: unknown key(s) {', '.join(sorted(bad))}")
        vals = {k: _value(spec[k], f"{src}.{k}") for k in ("start", "end", "t_start", "t_end") if k in spec}
        for k, v in vals.items():
            if not _is_num(v):
                raise InputError(f"{src}.{k} must be a number, got {v!r}")
        if not vals.get("t_end", 1.0) > vals.get("t_start", 0.0):
            raise InputError(f"{src}: t_end must be > t_start")
        return minimum_jerk(spec["coordinate"], vals["start"], vals["end"], vals.get("t_start", 0.0),
                            vals.get("t_end", 1.0))
    raise InputError(f"{src} must be a file name or {{function: minimum_jerk, ...}}, got {spec!r}")


def problem_fields():
    """Names of the :class:`TrackingProblem` fields."""
    return [f.name for f in fields(TrackingProblem)]

"""Study tasks: what one case computes, as a function of the case's parameters.

A task is an object with ``kind`` and ``run(model, cases, needs) -> list[TaskOutput]``:
``model`` the (possibly rebuilt) model the cases share, ``cases`` a list of
:class:`CaseInput` (parameter vector p (n_p,), task values such as the excitation delay),
``needs`` the series the outcomes read (OpenSim paths). Each :class:`TaskOutput` carries a
status ("ok" or the reason the case failed), the case's :class:`Trajectory` (or None) and the
solver's report numbers. A failure of one case never raises out of ``run``.

Tasks are built from the study file's ``task:`` entry by a factory registered under its key
(:func:`register_task`): ``simulate`` (forward dynamics, batched in compiled code) and
``inverse`` (:func:`myodyn.inverse`), and ``track`` (:func:`myodyn.tracking.track`). A factory
takes the :class:`Study` and checks its fields (files, names) when the study is read.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError, MyodynError
from ..cache import system_cache
from ..initial import given_states
from ..inputs import Schedule, Signal
from ..quantities import parse, state_kind
from ..schedule import check_excitation_bounds, input_signals, output_times
from ..simulate import Rosenbrock, simulate_batch
from .outcomes import Trajectory
from .spec import DELAY, quantity

_FACTORIES = {}


def register_task(kind: str, factory):
    """Make ``task: {kind: ...}`` available in study files; ``factory(study) -> task``."""
    _FACTORIES[kind] = factory


def task_factory(kind, where):
    if kind not in _FACTORIES:
        raise InputError(f"{where}: unknown task '{kind}'; known: {', '.join(sorted(_FACTORIES))}")
    return _FACTORIES[kind]


@dataclass
class CaseInput:
    """One case as a task sees it: ``id``, ``p`` (n_p,) parameter vector, ``values`` {task
    parameter: value} (``excitation_delay`` s), ``keep`` whether to return the full trajectory."""

    id: str
    p: np.ndarray
    values: dict = field(default_factory=dict)
    keep: bool = False


@dataclass
class TaskOutput:
    status: str
    trajectory: Trajectory | None = None
    report: dict = field(default_factory=dict)


@dataclass
class BatchOutput:
    """Many cases at once, from a task's ``run_batch``: ``status`` [n_case] ("ok" or the reason
    the case failed), ``trajectory`` a :class:`Trajectory` whose columns are (n_case, n_t) arrays
    (the series the outcomes need, by OpenSim path; rows of failed cases NaN), ``reports``
    [n_case] {key: number} from the solver, ``kept`` {case index: Trajectory} the full
    trajectories of the cases asked to keep them."""

    status: list
    trajectory: Trajectory
    reports: list
    kept: dict = field(default_factory=dict)

    def outputs(self) -> list:
        """One :class:`TaskOutput` per case, as ``run`` returns them."""
        out = []
        for k, status in enumerate(self.status):
            if status != "ok":
                out.append(TaskOutput(status, report=self.reports[k]))
                continue
            traj = self.kept.get(k) or Trajectory(self.trajectory.time,
                                                   {n: v[k] for n, v in self.trajectory.columns.items()})
            out.append(TaskOutput("ok", traj, self.reports[k]))
        return out


def _check_fields(spec, allowed, where, required=()):
    if not isinstance(spec, dict):
        raise InputError(f"{where}: expected a mapping, got {type(spec).__name__}")
    unknown = set(spec) - set(allowed)
    if unknown:
        raise InputError(f"{where}: unknown field(s) {sorted(unknown)}; allowed: {sorted(allowed)}")
    missing = [k for k in required if k not in spec]
    if missing:
        raise InputError(f"{where}: missing required field(s) {missing}")


def _file(study, value, where):
    p = Path(value)
    p = p if p.is_absolute() else Path(study.base_dir) / p
    if not p.exists():
        raise InputError(f"{where}: file not found: {p}")
    return p


# -- signals ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Delayed(Signal):
    """``signal`` reaching its target ``delay`` s later: u(t) = signal(t - delay), the value
    before the signal's first event held before it."""

    signal: Signal
    delay: float

    def segments(self):
        d, out = self.delay, []
        for t, (c0, c1, A, w, phi) in self.signal.segments():
            if math.isinf(t):        # referenced to t = 0: move the reference by d
                out.append((t, (c0 - c1 * d, c1, A, w, phi - w * d)))
            else:
                out.append((t + d, (c0, c1, A, w, phi)))
        return out


def _signal(spec, where):
    """A number, or {step|ramp|pulse_train|sine|piecewise_linear|constant: {fields}}."""
    import myodyn
    if isinstance(spec, (int, float)) and not isinstance(spec, bool):
        return myodyn.Constant(float(spec))
    kinds = {"constant": myodyn.Constant, "step": myodyn.Step, "ramp": myodyn.Ramp, "pulse_train": myodyn.PulseTrain,
             "sine": myodyn.Sine, "piecewise_linear": myodyn.PiecewiseLinear}
    if not (isinstance(spec, dict) and len(spec) == 1 and next(iter(spec)) in kinds):
        raise InputError(f"{where}: expected a number or one of {', '.join('{' + k + ': {...}}' for k in kinds)}, got {spec!r}")
    kind, kw = next(iter(spec.items()))
    try:
        return kinds[kind](**(kw or {}))
    except TypeError as e:
        raise InputError(f"{where}.{kind}: {e}") from None


# -- simulate --------------------------------------------------------------------------------------
def _is_table(value):
    from ..io.excitations import is_table
    return is_table(value)


class SimulateTask:
    """Forward simulation of every case under the same excitations (``excitations``: a CSV/.sto
    file, {muscle: number or signal}, {time: [...], muscle: [...]} or a pandas DataFrame), ``t_end`` s, ``initial`` {state: value, angles may say
    deg}, outputs every ``output_dt`` s (default 0.01), ``rtol``/``atol`` (default: the compiled
    integrator's, :class:`myodyn.Rosenbrock`'s defaults, today 1e-6/1e-8).

    Cases with the same excitation delay run as one batched call of the compiled Rosenbrock
    integrator (:func:`myodyn.simulate.simulate_batch`); without a C compiler, or for a model
    whose generated C would take minutes to compile (ellipsoid wraps), one :func:`myodyn.simulate`
    (CVODES) per case.
    """

    kind = "simulate"
    FIELDS = ("excitations", "t_end", "initial", "output_dt", "rtol", "atol")

    @property
    def threaded(self) -> bool:
        """Whether :meth:`run_batch` shares its work out over threads (the compiled integrator,
        with a C compiler): then a study runs its chunks in its own process."""
        from ..native import compiler
        return compiler() is not None

    def __init__(self, study):
        spec, where = study.task_spec, f"{study.source}: task.simulate"
        _check_fields(spec, self.FIELDS, where, required=("t_end",))
        model = study.model
        self.t_end = quantity(spec["t_end"], f"{where}.t_end")
        if not self.t_end > 0:
            raise InputError(f"{where}.t_end: must be > 0 s, got {spec['t_end']!r}")
        self.output_dt = quantity(spec.get("output_dt", 0.01), f"{where}.output_dt")
        if not 0 < self.output_dt <= self.t_end:
            raise InputError(f"{where}.output_dt: must be in (0, t_end] s, got {spec.get('output_dt')!r}")
        from ..limits import check_output_rows
        check_output_rows(self.t_end, self.output_dt, f"{where}.output_dt")
        self.rtol = quantity(spec.get("rtol", Rosenbrock.rtol), f"{where}.rtol")      # one default for both
        self.atol = quantity(spec.get("atol", Rosenbrock.atol), f"{where}.atol")
        if not (0 < self.rtol < 1 and self.atol > 0):
            raise InputError(f"{where}: need 0 < rtol < 1 and atol > 0, got rtol={self.rtol}, atol={self.atol}")
        self.initial = {}
        for k, v in (spec.get("initial") or {}).items():
            model.states.index(str(k), f"state in {where}.initial")
            # a number is SI; with a unit, the unit of the state's kind (an angle's is not deg/s)
            self.initial[str(k)] = (parse(v, state_kind(model, str(k)), f"{where}.initial.{k}") if isinstance(v, str)
                                    else quantity(v, f"{where}.initial.{k}"))
        given_states(model, self.initial, f"{where}.initial:")       # each value by its rule, before any work
        exc = spec.get("excitations")
        if exc is None:
            self.signals = {}
        elif isinstance(exc, str):
            from ..io.excitations import read_excitations
            path = _file(study, exc, f"{where}.excitations")       # its error names the field already
            try:
                self.signals = dict(read_excitations(path, model).signals)
            except MyodynError as e:
                raise InputError(f"{where}.excitations: {e}") from None
        elif _is_table(exc):              # a DataFrame or {time: [...], muscle: [...]}
            from ..io.excitations import excitations_from_data
            try:
                self.signals = dict(excitations_from_data(exc, model, f"{where}.excitations").signals)
            except MyodynError as e:
                raise InputError(str(e)) from None
        elif isinstance(exc, dict):
            self.signals = {}
            for m, s in exc.items():
                name = str(m)[len("/forceset/"):] if str(m).startswith("/forceset/") else str(m)
                if name not in model.muscle_names:
                    raise InputError(f"{where}.excitations: unknown muscle '{m}'; the model's muscles are "
                                     f"{', '.join(model.muscle_names)}")
                self.signals[name] = _signal(s, f"{where}.excitations.{m}")
        else:
            raise InputError(f"{where}.excitations: expected a file name, {{muscle: signal}}, {{time: [...], muscle: "
                             f"[...]}} or a DataFrame, got {exc!r}")
        sig, _ = input_signals(model, self.signals, None)
        check_excitation_bounds(model, sig, self.t_end)

    def excitations(self, delay=0.0):
        if not delay:
            return dict(self.signals)
        if delay < 0:
            raise InputError(f"excitation_delay must be >= 0 s, got {delay}")
        return {m: Delayed(s, float(delay)) for m, s in self.signals.items()}

    def run(self, model, cases, needs):
        return self.run_batch(model, cases, needs).outputs()

    def run_batch(self, model, cases, needs, threads=1) -> BatchOutput:
        """All ``cases`` as a :class:`BatchOutput`: cases with the same excitation delay in one
        batched C call whose integration shares ``threads`` threads (the study's executor runs
        a simulate study's chunks in its own process this way, no worker processes); without a C
        compiler one :func:`myodyn.simulate` (CVODES) per case."""
        from ..native import compiler
        times = output_times(self.t_end, self.output_dt)
        n = len(cases)
        status, reports, kept = [""] * n, [{} for _ in range(n)], {}
        columns = {}

        def column(name):
            if name not in columns:
                columns[name] = np.full((n, times.size), np.nan)
            return columns[name]

        groups = {}
        for i, c in enumerate(cases):
            groups.setdefault(float(c.values.get(DELAY, 0.0)), []).append(i)
        for delay, idx in groups.items():
            try:
                exc = self.excitations(delay)
            except MyodynError as e:
                for i in idx:
                    status[i] = str(e)
                continue
            if compiler() is not None:
                self._run_batch(model, [cases[i] for i in idx], exc, needs, threads, idx, status, reports, kept, column)
                continue
            for i in idx:
                status[i], reports[i], traj = self._run_one(model, cases[i], exc, needs)
                if traj is not None:
                    for name, v in traj.columns.items():
                        if name in needs:
                            column(name)[i] = v
                    if cases[i].keep:
                        kept[i] = traj
        for name in needs:           # what the outcomes read, present even if no case succeeded
            if name in model.states.names or name in model.system.output_names:
                column(name)
        return BatchOutput(status, Trajectory(times, columns), reports, kept)

    def _series(self, model, times, X, U, P, names):
        """Outputs ``names`` (OpenSim paths) for many cases: {name: (n_case, n_t)}."""
        sys = model.system
        if not names:
            return {}
        key = ("study-outputs", tuple(names))
        cache = system_cache(sys)
        fn = cache.get(key)
        if fn is None:
            import casadi as ca
            idx = [sys.output_names.index(n) for n in names]
            y = sys.outputs(sys.t, sys.x, sys.u, sys.p)
            f = ca.Function("study_outputs", [sys.t, sys.x, sys.u, sys.p], [y[idx]])
            try:
                from ..native import compiled_functions
                fn = compiled_functions({"y": f})["y"]
            except MyodynError:            # no C compiler: CasADi's map
                def fn(*a, f=f):
                    return [np.asarray(f.map(a[1].shape[1])(*a))]
            cache[key] = fn
        n_case, n_t, n_x = X.shape
        T = np.tile(times, n_case)
        Xc = X.reshape(n_case * n_t, n_x).T
        Uc = np.tile(U, (1, n_case))
        Pc = np.repeat(P, n_t, axis=0).T
        Y = np.asarray(fn(T, Xc, Uc, Pc)[0]).reshape(len(names), n_case, n_t)
        return {n: Y[k] for k, n in enumerate(names)}

    def _run_batch(self, model, cases, exc, needs, threads, idx, status, reports, kept, column):
        """One batched C call for ``cases`` (rows ``idx`` of the study's chunk): fills their
        status, reports, needed columns and kept trajectories."""
        P = np.array([c.p for c in cases])
        try:
            b = simulate_batch(model, exc, self.t_end, self.initial, self.output_dt, parameters=P,
                               integrator=_rosenbrock(self.rtol, self.atol), threads=threads)
        except MyodynError as e:
            for i in idx:
                status[i] = str(e)
            return
        signals, _ = input_signals(model, exc, None)
        U = Schedule.build(signals, self.t_end)(b.time)
        states = set(model.states.names)
        outputs = sorted(n for n in needs if n not in states and n in model.system.output_names)
        if any(c.keep for c in cases):
            outputs = sorted(set(outputs) | {f"/forceset/{m}|tendon_force" for m in model.muscle_names})
        ok = np.array([s == "ok" for s in b.status], dtype=bool)
        series = self._series(model, b.time, b.states[ok], U, P[ok], outputs) if ok.any() else {}
        rows = np.asarray(idx)[ok]
        for k, name in enumerate(b.names):
            if name in needs:
                column(name)[rows] = b.states[ok, :, k]
        for name in outputs:
            if name in needs:
                column(name)[rows] = series[name]
        inputs = list(model.inputs.names)[: model.n_excitations]
        where_ok = np.cumsum(ok) - 1                     # case j's row among the successful ones
        for j, (c, i) in enumerate(zip(cases, idx)):
            status[i], reports[i] = b.status[j], {"steps": float(b.stats[j, 0])}
            if ok[j] and c.keep:
                r = where_ok[j]
                cols = {n: b.states[j, :, k] for k, n in enumerate(b.names)}
                cols.update({n: series[n][r] for n in outputs})
                cols.update({n: U[k] for k, n in enumerate(inputs)})
                kept[i] = Trajectory(b.time, cols)

    def _run_one(self, model, case, exc, needs):
        """(status, report, trajectory or None) of one :func:`myodyn.simulate` (CVODES) call."""
        import myodyn
        try:
            r = myodyn.simulate(model, exc, self.t_end, self.initial, self.output_dt, rtol=self.rtol, atol=self.atol,
                                parameters=dict(zip(model.parameters.names, case.p)))
        except MyodynError as e:
            return str(e), {}, None
        if not r.report.success:
            return r.report.message, dict(r.report.stats), None
        names = r.names if case.keep else [n for n in r.names if n in needs]
        return "ok", dict(r.report.stats), Trajectory(r.time, {n: r[n] for n in names})


def _rosenbrock(rtol, atol):
    return Rosenbrock(rtol=rtol, atol=atol)


# -- inverse ---------------------------------------------------------------------------------------
class InverseTask:
    """Inverse dynamics and muscle distribution (:func:`myodyn.inverse`) of one motion per case:
    ``motion`` (a .mot/.sto/.csv file), ``method`` static | dynamic | id (default static),
    ``in_degrees``, ``exponent`` (static), ``reserves`` (N m)."""

    kind = "inverse"
    FIELDS = ("motion", "method", "in_degrees", "exponent", "reserves")

    def __init__(self, study):
        spec, where = study.task_spec, f"{study.source}: task.inverse"
        _check_fields(spec, self.FIELDS, where, required=("motion",))
        self.motion_path = str(_file(study, spec["motion"], f"{where}.motion"))
        from ..io.safe_read import MAX_TABLE_BYTES, read_bytes
        self.motion_text = read_bytes(self.motion_path, "motion file", InputError, MAX_TABLE_BYTES).decode(
            "utf-8", "surrogateescape")        # the bytes as read, written back as they were on a remote worker
        self.method = spec.get("method", "static")
        if self.method not in ("static", "dynamic", "id"):
            raise InputError(f"{where}.method: one of static, dynamic, id; got {self.method!r}")
        self.in_degrees = spec.get("in_degrees")
        self.exponent = spec.get("exponent", 2)
        self.reserves = spec.get("reserves")
        self._motion = None

    def _strategy(self):
        import myodyn
        if self.method == "id":
            return None
        if self.method == "static":
            kw = {"exponent": self.exponent}
            if self.reserves is not None:
                kw["reserves"] = float(self.reserves)
            return myodyn.StaticOptimization(**kw)
        return myodyn.DynamicOptimization(**({"reserves": float(self.reserves)} if self.reserves is not None else {}))

    def motion(self, model):
        if self._motion is None:
            import myodyn
            path = Path(self.motion_path)
            if not path.exists():            # a remote worker: the text was shipped with the task
                import tempfile
                path = Path(tempfile.mkdtemp(prefix="myodyn-study-")) / path.name
                path.write_bytes(self.motion_text.encode("utf-8", "surrogateescape"))
            self._motion = myodyn.read_motion(path, model, in_degrees=self.in_degrees)
        return self._motion

    def run(self, model, cases, needs):
        import myodyn
        out = []
        for c in cases:
            try:
                r = myodyn.inverse(model, self.motion(model), method=self._strategy(),
                                   parameters=dict(zip(model.parameters.names, c.p)))
            except MyodynError as e:
                out.append(TaskOutput(str(e)))
                continue
            report = {k: v for k, v in dict(r.report.stats).items() if isinstance(v, (int, float, bool))}
            status = "ok" if r.report.success else f"inverse: {r.report.message}"
            names = r.names if c.keep else [n for n in r.names if n in needs]
            out.append(TaskOutput(status, Trajectory(r.time, {n: r[n] for n in names}), report))
        return out


# -- track -----------------------------------------------------------------------------------------
class TrackTask:
    """A tracking optimization per case (:func:`myodyn.tracking.track`): ``problem`` a tracking
    problem file, ``method`` (default collocation); the case's parameters replace the problem's.
    Report numbers (converged, iterations, objective, rms_error_deg, ...) are available to the
    ``report`` outcome; a case whose optimizer did not converge is recorded as failed."""

    kind = "track"
    FIELDS = ("problem", "method")

    def __init__(self, study):
        spec, where = study.task_spec, f"{study.source}: task.track"
        _check_fields(spec, self.FIELDS, where, required=("problem",))
        self.problem_path = str(_file(study, spec["problem"], f"{where}.problem"))
        self.method = spec.get("method", "collocation")
        from .. import tracking
        if self.method not in tracking.METHODS:
            raise InputError(f"{where}.method: one of {', '.join(tracking.METHODS)}; got {self.method!r}")
        tracking.load_problem(self.problem_path)          # checked now

    def run(self, model, cases, needs):
        import dataclasses

        from .. import tracking
        base = tracking.load_problem(self.problem_path)
        out = []
        for c in cases:
            try:
                problem = dataclasses.replace(base, parameters=dict(zip(model.parameters.names, map(float, c.p))))
                r = tracking.track(model, problem, method=self.method)
            except MyodynError as e:
                out.append(TaskOutput(str(e)))
                continue
            report = {k: v for k, v in dict(r.report.stats).items() if isinstance(v, (int, float, bool))}
            t = r.table
            names = t.names if c.keep else [n for n in t.names if n in needs]
            status = "ok" if r.report.success else f"tracking did not converge: {r.report.message}"
            out.append(TaskOutput(status, Trajectory(t.time, {n: t[n] for n in names}), report))
        return out


register_task("simulate", SimulateTask)
register_task("inverse", InverseTask)
register_task("track", TrackTask)

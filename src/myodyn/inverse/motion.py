"""Motion input for the inverse problems: joint angles over time, smoothed and differentiated.

Sources:

* a ``.mot``/``.sto`` file (OpenSim Storage; ``inDegrees=yes|no`` in the header says the unit,
  ``no`` when absent);
* a CSV file: a ``time`` column (s) and one column per coordinate. Radians unless the file says
  otherwise with a comment line ``# inDegrees=yes`` before the header (the same key as OpenSim's
  header), or the caller passes ``in_degrees=True`` (CLI ``--in-degrees``), which overrides the file;
* a Python function ``q(t)`` (see :func:`motion_from_function`).

Columns are named by coordinate (``elbow_flexion``) or by OpenSim path
(``/jointset/elbow/elbow_flexion/value`` or ``/jointset/elbow/elbow_flexion``); other columns
(speeds, markers) are ignored and listed in :attr:`Motion.notes`. Locked coordinates may be left out
(they stay at their default value).

Smoothing and differentiation (strategies, passed as ``smoothing=``):

* :class:`Butterworth` (default, 6 Hz): zero-lag low-pass, a 3rd-order Butterworth run forward and
  backward over the record padded at both ends with half its length by odd reflection, as OpenSim's
  IK/ID tools (``Storage::pad`` + ``lowpassIIR``); then :class:`Interpolate` of the result;
* :class:`SmoothingSpline`: the cubic smoothing spline of ``scipy.interpolate.make_smoothing_spline``
  (penalty ``lam``; None: chosen by generalised cross-validation), differentiated exactly
  (its second derivative is piecewise linear);
* :class:`Interpolate`: no smoothing; the interpolating quintic spline (not-a-knot) through the
  samples, differentiated exactly (OpenSim's tools fit quintic GCV splines).
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError


# -- smoothing strategies ----------------------------------------------------------------------
@dataclass(frozen=True)
class Interpolate:
    """No smoothing: the interpolating quintic spline (degree ``k``) through the samples."""

    k: int = 5

    def __post_init__(self):
        if self.k not in (3, 5):
            raise InputError(f"Interpolate: spline degree k must be 3 or 5, got {self.k}")

    def describe(self):
        return f"interpolating spline of degree {self.k}, no smoothing"

    def derivatives(self, t, q, where="motion"):
        """(q, q', q'') at the sample times t (n_t,) of q (n_t, n_q)."""
        from scipy.interpolate import make_interp_spline
        if t.size < self.k + 1:
            raise InputError(f"{where}: {t.size} samples; a degree-{self.k} spline needs at least {self.k + 1}")
        s = make_interp_spline(t, q, k=self.k, axis=0)
        return s(t), s.derivative(1)(t), s.derivative(2)(t)


@dataclass(frozen=True)
class Butterworth:
    """Zero-lag low-pass (``cutoff`` Hz, ``order`` per pass, forward-backward), then :class:`Interpolate`.

    The default (6 Hz, order 3) is OpenSim's ``lowpassIIR`` as the IK/ID tools use it. The samples
    must be uniform in time (within 1e-6 of the mean step).
    """

    cutoff: float = 6.0      # Hz
    order: int = 3

    def __post_init__(self):
        if not (isinstance(self.cutoff, (int, float)) and self.cutoff > 0):
            raise InputError(f"Butterworth: cutoff must be > 0 Hz, got {self.cutoff!r}")
        if self.order not in range(1, 9):
            raise InputError(f"Butterworth: order must be 1..8, got {self.order!r}")

    def describe(self):
        return (f"zero-lag Butterworth low-pass, {self.cutoff:g} Hz, order {self.order} forward and backward, "
                f"then an interpolating quintic spline")

    def derivatives(self, t, q, where="motion"):
        from scipy.signal import butter, filtfilt
        h = uniform_step(t, where, "the Butterworth filter")
        t = t[0] + h * np.arange(t.size)         # the sampling the file's rounded times stand for
        fs = 1.0 / h
        cutoff = self.cutoff
        if cutoff >= 0.5 * fs:
            raise InputError(f"{where}: cutoff {cutoff:g} Hz must be below half the sampling rate ({0.5 * fs:g} Hz)")
        if t.size < 8:
            raise InputError(f"{where}: {t.size} samples are too few to filter (need at least 8)")
        b, a = butter(self.order, cutoff, btype="low", fs=fs)
        # as OpenSim's tools: pad by half the samples (odd reflection about each end, times too;
        # Storage::pad), filter the padded series, and fit the spline over the padded span, so that
        # the derivatives at the motion's ends come from the spline running on into the padding
        pad = min(t.size // 2, t.size - 1)
        q_ext = np.concatenate([2 * q[:1] - q[pad:0:-1], q, 2 * q[-1:] - q[-2:-pad - 2:-1]], axis=0)
        t_ext = np.concatenate([2 * t[0] - t[pad:0:-1], t, 2 * t[-1] - t[-2:-pad - 2:-1]])
        qf = filtfilt(b, a, q_ext, axis=0, padlen=0)
        qs, qd, qdd = Interpolate().derivatives(t_ext, qf, where)
        keep = slice(pad, pad + t.size)
        return qs[keep], qd[keep], qdd[keep]


@dataclass(frozen=True)
class SmoothingSpline:
    """Cubic smoothing spline (``scipy.interpolate.make_smoothing_spline``), one per coordinate.

    ``lam``: the roughness penalty (s^3 units of the data); None picks it by generalised
    cross-validation (the GCV criterion of Craven and Wahba 1979, as OpenSim's GCVSpline).
    """

    lam: float | None = None

    def __post_init__(self):
        if self.lam is not None and not self.lam >= 0:
            raise InputError(f"SmoothingSpline: lam must be >= 0 or None, got {self.lam!r}")

    def describe(self):
        return "cubic smoothing spline, " + ("lambda by GCV" if self.lam is None else f"lambda = {self.lam:g}")

    def derivatives(self, t, q, where="motion"):
        from scipy.interpolate import make_smoothing_spline
        if t.size < 5:
            raise InputError(f"{where}: {t.size} samples; a smoothing spline needs at least 5")
        out = np.zeros((3,) + q.shape)
        for j in range(q.shape[1]):
            s = make_smoothing_spline(t, q[:, j], lam=self.lam)
            out[0, :, j], out[1, :, j], out[2, :, j] = s(t), s.derivative(1)(t), s.derivative(2)(t)
        return out[0], out[1], out[2]


SMOOTHING = {"butterworth": Butterworth, "spline": SmoothingSpline, "none": Interpolate}

#: the largest difference between a time step and the mean step taken as rounding, as a fraction of the
#: step; beyond it the samples are not uniform (a missing frame differs by a whole step)
ROUNDING_FRACTION = 0.05


def time_resolution(t):
    """The unit of the last decimal the times are written to (s): the largest 10^-d, d = 0..12, of
    which every time is a whole multiple (to 1e-9 of the unit); 0 when no d fits (times computed, not
    written)."""
    for d in range(13):
        unit = 10.0 ** -d
        k = t / unit
        if np.all(np.abs(k - np.round(k)) <= 1e-9 * np.maximum(1.0, np.abs(k))):
            return unit
    return 0.0


def uniform_step(t, where, needs):
    """The sampling step h (s) of times t (n_t,) that are uniform up to the rounding of their file:
    every step within max(1e-6 h, one unit of the last decimal written, see :func:`time_resolution`)
    of h, that unit at most :data:`ROUNDING_FRACTION` of h (times written to 6 decimals at 120 Hz:
    0.008333 and 0.008334 s are one sampling). h = (t_end - t_0) / (n_t - 1). InputError otherwise,
    naming ``where`` and what ``needs`` the uniform sampling."""
    dt = np.diff(t)
    h = float((t[-1] - t[0]) / (t.size - 1))
    unit = time_resolution(t)
    allowed = max(1e-6 * h, min(unit * (1.0 + 1e-6), ROUNDING_FRACTION * h)) + 1e-12
    worst = float(np.max(np.abs(dt - h)))
    if worst > allowed:
        i = int(np.argmax(np.abs(dt - h)))
        raise InputError(f"{where}: {needs} needs uniformly sampled time; the step from t = {t[i]:.9g} to "
                         f"{t[i + 1]:.9g} s is {dt[i]:.9g} s against a mean step of {h:.9g} s (steps may differ by "
                         f"the rounding of the file's times, here {allowed:.3g} s; a missing or extra sample is a "
                         f"gap); resample, or use smoothing=SmoothingSpline() or Interpolate()")
    return h


# -- the motion --------------------------------------------------------------------------------
@dataclass(frozen=True)
class Motion:
    """Coordinates over time in the model's coordinate order: ``time`` (n_t,) s, ``q``, ``qd``,
    ``qdd`` (n_t, n_q) in rad, rad/s, rad/s^2; ``source`` (file or description), ``method`` (how
    q was smoothed and differentiated), ``notes`` (ignored columns and such)."""

    time: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    coordinates: tuple
    source: str = "<python>"
    method: str = ""
    notes: tuple = field(default=())

    def at(self, times) -> "Motion":
        """The motion at other times (s, within [time[0], time[-1]]): on each sample interval the
        quintic with the samples' q, q', q'' at both ends (C2; the same polynomial as the quintic
        spline or cubic smoothing spline it came from, whose pieces end on the samples)."""
        from scipy.interpolate import BPoly
        times = np.asarray(times, dtype=float).ravel()
        span = self.time[-1] - self.time[0]
        if times.size and (times.min() < self.time[0] - 1e-9 * span or times.max() > self.time[-1] + 1e-9 * span):
            raise InputError(f"{self.source}: times {times.min():g}..{times.max():g} s are outside the motion's "
                             f"{self.time[0]:g}..{self.time[-1]:g} s")
        times = np.clip(times, self.time[0], self.time[-1])
        n_q = self.q.shape[1]
        out = np.zeros((3, times.size, n_q))
        for j in range(n_q):
            y = np.stack([self.q[:, j], self.qd[:, j], self.qdd[:, j]], axis=1)
            poly = BPoly.from_derivatives(self.time, y, orders=5)
            out[0, :, j], out[1, :, j], out[2, :, j] = poly(times), poly.derivative(1)(times), poly.derivative(2)(times)
        return Motion(times, out[0], out[1], out[2], self.coordinates, self.source, self.method, self.notes)


def _check_time(t, where):
    if t.size < 2:
        raise InputError(f"{where}: need at least 2 time samples, got {t.size}")
    if not np.all(np.isfinite(t)):
        i = int(np.nonzero(~np.isfinite(t))[0][0])
        raise InputError(f"{where}: column 'time', row {i + 1}: not a finite number ({t[i]})")
    bad = np.nonzero(~(np.diff(t) > 0))[0]
    if bad.size:
        i = int(bad[0])
        raise InputError(f"{where}: column 'time' must increase strictly; t = {t[i + 1]:g} s (sample {i + 2}) "
                         f"does not come after t = {t[i]:g} s (sample {i + 1})")


def _check_range(model, q, t, where, columns, in_degrees):
    for j, c in enumerate(model.skeleton.coordinates):
        v = q[:, j]
        lo, hi = c.range
        tol = 1e-9 * max(1.0, hi - lo)
        out = np.nonzero((v < lo - tol) | (v > hi + tol))[0]
        if out.size:
            i = int(out[0])
            hint = ""
            if not in_degrees and np.max(np.abs(v)) > 2 * math.pi and np.all((np.radians(v) >= lo) & (np.radians(v) <= hi)):
                hint = (" (the values look like degrees: say so with a line '# inDegrees=yes' in a CSV, "
                        "inDegrees=yes in a .mot header, in_degrees=True or --in-degrees)")
            raise InputError(f"{where}: column '{columns[j]}', t = {t[i]:g} s: {c.name} = {math.degrees(v[i]):.6g} deg "
                             f"is outside its range [{math.degrees(lo):.6g}, {math.degrees(hi):.6g}] deg{hint}")


def _from_samples(model, t, q, columns, where, smoothing, in_degrees, notes=()):
    _check_time(t, where)
    for j, col in enumerate(columns):
        bad = np.nonzero(~np.isfinite(q[:, j]))[0]
        if bad.size:
            i = int(bad[0])
            raise InputError(f"{where}: column '{col}', t = {t[i]:g} s: not a finite number ({q[i, j]})")
    _check_range(model, q, t, where, columns, in_degrees)
    smoothing = _smoothing(smoothing)
    qs, qd, qdd = smoothing.derivatives(t, q, where)
    for j, c in enumerate(model.skeleton.coordinates):
        if c.locked:
            qs[:, j], qd[:, j], qdd[:, j] = q[:, j], 0.0, 0.0
    return Motion(t, qs, qd, qdd, tuple(model.coordinate_names), where, smoothing.describe(), tuple(notes))


def _smoothing(smoothing):
    if smoothing is None:
        return Interpolate()
    if isinstance(smoothing, str):
        if smoothing not in SMOOTHING:
            raise InputError(f"smoothing must be one of {', '.join(SMOOTHING)} or a strategy object, got {smoothing!r}")
        return SMOOTHING[smoothing]()
    if not hasattr(smoothing, "derivatives"):
        raise InputError(f"smoothing must be Butterworth(...), SmoothingSpline(...), Interpolate() or None, "
                         f"got {smoothing!r}")
    return smoothing


def _read_csv(path):
    from ..io.safe_read import read_text
    text = read_text(path, "motion file", InputError)
    in_degrees = None
    lines = []
    for ln in text.splitlines():
        s = ln.strip()
        if not s:
            continue
        if s.startswith("#"):
            key = s.lstrip("#").strip().replace(" ", "")
            if key.lower().startswith("indegrees="):
                value = key.split("=", 1)[1].lower()
                if value not in ("yes", "no"):
                    raise InputError(f"{path}: '{s}': inDegrees must be yes or no")
                in_degrees = value == "yes"
            continue
        lines.append(s)
    from ..io.excitations import parse_csv_lines
    names, data = parse_csv_lines(path, lines, "motion file", "time,<coordinate>,...")
    return names, data, in_degrees


def _column_for(model, j, names):
    c = model.skeleton.coordinates[j]
    path = model.skeleton.coordinate_paths()[j]
    for key in (path + "/value", path, c.name):
        if key in names:
            return names.index(key)
    return None


def read_motion(path, model, smoothing=Butterworth(), in_degrees=None) -> Motion:
    """Read a ``.mot``/``.sto``/``.csv`` motion for ``model`` and smooth and differentiate it.

    ``in_degrees``: None takes the file's word (``inDegrees`` header; a ``.mot`` with no header
    version, SIMM's format, in degrees as OpenSim reads it; radians when a file says nothing), True/False overrides it. ``smoothing``: a strategy (see the module docstring) or
    ``"butterworth"``, ``"spline"``, ``"none"``. Errors (InputError) name the file, the column and
    the time: missing coordinate, time not increasing, values not finite or outside the
    coordinate's range.
    """
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: motion file not found")
    suffix = path.suffix.lower()
    if suffix in (".mot", ".sto"):
        from ..io.sto import read_sto
        from ..io.sto import storage_in_degrees
        header, names, data = read_sto(path)
        file_degrees = storage_in_degrees(header, path)      # as OpenSim: a SIMM-era .mot is in degrees
    elif suffix == ".csv":
        names, data, file_degrees = _read_csv(path)
    else:
        raise InputError(f"{path}: unknown motion file type '{path.suffix}'; use .mot, .sto or .csv")
    degrees = in_degrees if in_degrees is not None else bool(file_degrees)
    if "time" not in names:
        raise InputError(f"{path}: no 'time' column; columns are {', '.join(names)}")
    if data.shape[0] == 0:
        raise InputError(f"{path}: no data rows")
    t = data[:, names.index("time")]
    nq = len(model.coordinate_names)
    q = np.zeros((data.shape[0], nq))
    used, columns = {names.index("time")}, []
    for j, c in enumerate(model.skeleton.coordinates):
        k = _column_for(model, j, names)
        if k is None:
            if c.locked:
                q[:, j] = c.default_value
                columns.append(f"({c.name}: locked, default)")
                continue
            raise InputError(f"{path}: no column for coordinate '{c.name}' (named '{c.name}' or "
                             f"'{model.skeleton.coordinate_paths()[j]}/value'); columns are {', '.join(names)}")
        used.add(k)
        q[:, j] = data[:, k]
        columns.append(names[k])
    if degrees:
        q = np.radians(q)
    ignored = [n for i, n in enumerate(names) if i not in used]
    notes = [f"angles read in {'degrees' if degrees else 'radians'}"]
    if ignored:
        notes.append(f"ignored columns: {', '.join(ignored)}")
    return _from_samples(model, t, q, columns, str(path), smoothing, degrees, notes)


def motion_from_function(fn, times, model) -> Motion:
    """A motion from a function ``fn(t)`` returning q (n_q,) in rad, or {coordinate: q}.

    Speeds and accelerations are exact when ``fn`` can be evaluated on a CasADi symbol
    (arithmetic and ``casadi``/``numpy`` elementary functions; automatic differentiation);
    otherwise they come from the interpolating quintic spline through the samples (and the
    motion's ``method`` says so). ``times`` (n_t,) s.
    """
    import casadi as ca

    t = np.asarray(times, dtype=float).ravel()
    where = f"motion function {getattr(fn, '__name__', repr(fn))}"
    _check_time(t, where)
    names = model.coordinate_names

    def as_vector(value, symbolic=False):
        if isinstance(value, dict):
            unknown = set(value) - set(names)
            if unknown:
                raise InputError(f"{where}: unknown coordinate(s) {sorted(unknown)}; known: {', '.join(names)}")
            out = []
            for j, c in enumerate(model.skeleton.coordinates):
                if c.name in value:
                    out.append(value[c.name])
                elif c.locked:
                    out.append(c.default_value)
                else:
                    raise InputError(f"{where}: no value for coordinate '{c.name}'")
            return ca.vertcat(*out) if symbolic else np.array([float(v) for v in out])
        if symbolic:
            v = ca.vertcat(*value) if isinstance(value, (list, tuple)) else ca.SX(value)
        else:
            v = np.asarray(value, dtype=float).ravel()
        if v.shape[0] != len(names):
            raise InputError(f"{where}: returned {v.shape[0]} values for {len(names)} coordinates ({', '.join(names)})")
        return v

    ts = ca.SX.sym("t")
    try:
        with warnings.catch_warnings():       # numpy functions on a CasADi symbol: CasADi's notice
            warnings.simplefilter("ignore", FutureWarning)
            qs = as_vector(fn(ts), symbolic=True)
        dq = ca.jacobian(qs, ts)
        F = ca.Function("motion", [ts], [qs, dq, ca.jacobian(dq, ts)])
        Q, QD, QDD = (np.array(v).T for v in F.map(t.size)(t[None, :]))
        method = "the function, derivatives by automatic differentiation (exact)"
    except InputError:
        raise
    except Exception:        # not traceable by CasADi: sample it
        Q = np.vstack([as_vector(fn(float(x))) for x in t])
        Q, QD, QDD = Interpolate().derivatives(t, Q, where)
        method = "the function sampled, derivatives of the interpolating quintic spline"
    cols = [f"{c}" for c in names]
    for j, c in enumerate(names):
        bad = np.nonzero(~np.isfinite(Q[:, j]))[0]
        if bad.size:
            raise InputError(f"{where}: {c} at t = {t[bad[0]]:g} s is not finite")
    _check_range(model, Q, t, where, cols, in_degrees=True)
    return Motion(t, Q, QD, QDD, tuple(names), where, method)


def as_motion(motion, model, times=None, smoothing=Butterworth(), in_degrees=None) -> Motion:
    """A :class:`Motion` from a file path, a Motion, or a function of time (then ``times`` is needed)."""
    if isinstance(motion, Motion):
        if tuple(motion.coordinates) != tuple(model.coordinate_names):
            raise InputError(f"{motion.source}: coordinates {list(motion.coordinates)} are not the model's "
                             f"{model.coordinate_names}")
        return motion
    if isinstance(motion, (str, bytes)) or hasattr(motion, "__fspath__"):
        return read_motion(motion, model, smoothing=smoothing, in_degrees=in_degrees)
    if callable(motion):
        if times is None:
            raise InputError("a motion given as a function needs times=..., the sample times in s")
        return motion_from_function(motion, times, model)
    raise InputError(f"motion: expected a .mot/.sto/.csv path, a Motion or a function q(t), got {type(motion).__name__}")

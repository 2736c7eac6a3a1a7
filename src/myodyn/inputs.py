"""Input signals (excitations, external moments) as functions of time.

Every signal is a sequence of segments; on the segment that starts at t_s,

    u(t) = c0 + c1 (t - t_s) + A sin(w (t - t_s) + phi)          (one formula, :func:`segment_value`)

This covers steps, ramps, pulse trains, piecewise-linear samples and sines exactly, and the
integrators evaluate it inside compiled code: CVODES restarts at every breakpoint, so
kinks and jumps are resolved, and nothing calls back into Python during integration.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import InputError

N_COEF = 5  # c0, c1, A, w, phi


def segment_value(coef, dt):
    """u = c0 + c1 dt + A sin(w dt + phi). ``coef``: (..., 5) or a sequence of 5 (numbers or symbols)."""
    c0, c1, A, w, phi = (coef[..., i] for i in range(N_COEF)) if isinstance(coef, np.ndarray) else coef
    import casadi as ca
    symbolic = isinstance(dt, (ca.SX, ca.MX)) or isinstance(c0, (ca.SX, ca.MX))
    if not symbolic and isinstance(A, np.ndarray) and not A.any():
        return c0 + c1 * dt           # no sine term anywhere (sampled signals): the same values, no sin pass
    return c0 + c1 * dt + A * (ca.sin if symbolic else np.sin)(w * dt + phi)


class Signal:
    """Base class: subclasses return ``segments()``, a list of (t_start, (c0, c1, A, w, phi)),
    t_start increasing, the first at -inf (the value before any event)."""

    def segments(self) -> list:
        raise NotImplementedError

    @property
    def table(self):
        """The segments as arrays: starts (n,) s and coefficients (n, 5), computed once."""
        cached = self.__dict__.get("_table")
        if cached is None:
            cached = self._segment_arrays()
            object.__setattr__(self, "_table", cached)
        return cached

    def _segment_arrays(self):
        """:attr:`table` from :meth:`segments` (sampled signals build it with array operations)."""
        segs = self.segments()
        return np.array([t for t, _ in segs], dtype=float), np.array([c for _, c in segs], dtype=float)

    def __call__(self, t):
        """Evaluate at times t (s), numpy."""
        t = np.asarray(t, dtype=float)
        starts, coef = self.table
        k = np.searchsorted(starts, t, side="right") - 1
        dt = np.where(np.isfinite(starts[k]), t - starts[k], t)
        return segment_value(coef[k], dt)

    def range_on(self, t0, t1):
        """(min, max) of the signal on [t0, t1], exact for these segment shapes (:func:`ranges_on`)."""
        lo, hi = ranges_on([self], t0, t1)
        return float(lo[0]), float(hi[0])


def _stacked(signals):
    """The signals' tables end to end: starts (N,) s, coefficients (N, 5), the signal of each row (N,),
    the first row of each signal (n_sig,) and their row counts (n_sig,)."""
    tables = [s.table for s in signals]
    sizes = np.array([t[0].size for t in tables], dtype=int)
    first = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(int)
    owner = np.repeat(np.arange(len(tables)), sizes)
    return (np.concatenate([t[0] for t in tables]), np.concatenate([t[1] for t in tables]).reshape(-1, N_COEF),
            owner, first, sizes)


def ranges_on(signals, t0, t1):
    """(min (n_sig,), max (n_sig,)) of each signal on [t0, t1], exact for these segment shapes, all
    signals in one pass of array operations: a segment's extremes on its part of [t0, t1] are its line's
    values at the ends, widened by the sine's amplitude."""
    starts, coef, owner, first, sizes = _stacked(signals)
    last = first + sizes - 1
    ends = np.append(starts[1:], np.inf)
    ends[last] = np.inf
    is_last = np.zeros(starts.size, dtype=bool)
    is_last[last] = True
    a, b = np.maximum(starts, t0), np.minimum(ends, t1)
    keep = (a <= b) & ~((a == b) & (ends == a) & ~is_last)
    ref = np.where(np.isfinite(starts), starts, 0.0)
    c0, c1, A = coef[:, 0], coef[:, 1], np.abs(coef[:, 2])
    with np.errstate(invalid="ignore"):              # segments outside [t0, t1] (not kept) may give inf - inf
        va, vb = c0 + c1 * (a - ref), c0 + c1 * (b - ref)
    lo = np.where(c1 == 0.0, c0 - A, np.minimum(va, vb) - A)
    hi = np.where(c1 == 0.0, c0 + A, np.maximum(va, vb) + A)
    lo = np.where(A == 0.0, np.minimum(va, vb), lo)
    hi = np.where(A == 0.0, np.maximum(va, vb), hi)
    return (np.minimum.reduceat(np.where(keep, lo, np.inf), first),
            np.maximum.reduceat(np.where(keep, hi, -np.inf), first))


def _lin(value, slope=0.0):
    return (float(value), float(slope), 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Constant(Signal):
    value: float

    def segments(self):
        return [(-math.inf, _lin(self.value))]


@dataclass(frozen=True)
class Step(Signal):
    """``before`` until ``time`` (s), then ``after``."""

    time: float
    before: float = 0.0
    after: float = 1.0

    def segments(self):
        return [(-math.inf, _lin(self.before)), (float(self.time), _lin(self.after))]


@dataclass(frozen=True)
class Ramp(Signal):
    """``before`` until ``start``, linear to ``after`` at ``end`` (s), then held."""

    start: float
    end: float
    before: float = 0.0
    after: float = 1.0

    def __post_init__(self):
        if not self.end > self.start:
            raise InputError(f"ramp: end ({self.end} s) must be after start ({self.start} s)")

    def segments(self):
        slope = (self.after - self.before) / (self.end - self.start)
        return [(-math.inf, _lin(self.before)), (float(self.start), _lin(self.before, slope)),
                (float(self.end), _lin(self.after))]


@dataclass(frozen=True)
class PulseTrain(Signal):
    """Rectangular pulses of ``amplitude`` over ``baseline``: each ``width`` s long, one every
    ``period`` s from ``start``, ``count`` of them (a single burst is ``count=1``)."""

    start: float
    width: float
    period: float
    count: int = 1
    amplitude: float = 1.0
    baseline: float = 0.0

    def __post_init__(self):
        if not 0 < self.width <= self.period:
            raise InputError(f"pulse train: need 0 < width <= period, got width {self.width} s, period {self.period} s")
        if int(self.count) < 1:
            raise InputError(f"pulse train: count must be >= 1, got {self.count}")

    def segments(self):
        segs = [(-math.inf, _lin(self.baseline))]
        for k in range(int(self.count)):
            t = self.start + k * self.period
            segs += [(float(t), _lin(self.baseline + self.amplitude))]
            if not (self.width == self.period and k + 1 < self.count):
                segs += [(float(t + self.width), _lin(self.baseline))]
        return segs


@dataclass(frozen=True)
class Sine(Signal):
    """offset + amplitude sin(2 pi frequency t + phase), frequency in Hz, phase in rad."""

    offset: float
    amplitude: float
    frequency: float
    phase: float = 0.0

    def segments(self):
        w = 2.0 * math.pi * self.frequency
        return [(-math.inf, (float(self.offset), 0.0, float(self.amplitude), w, float(self.phase)))]

    def __call__(self, t):
        return self.offset + self.amplitude * np.sin(2 * math.pi * self.frequency * np.asarray(t, float) + self.phase)


def _set_samples(signal, extra_time, count, item="sample", first=0):
    """Check and store a sampled signal's ``times`` (strictly increasing, s) and ``values`` (finite),
    ``extra_time`` more times than values (>= 1 value); errors count ``item``s from ``first``."""
    t = np.asarray(signal.times, dtype=float).ravel()
    v = np.asarray(signal.values, dtype=float).ravel()
    if v.size == 0 or t.size != v.size + extra_time:
        raise InputError(f"{signal.source}: need {count} (>= 1 value), got {t.size} times, {v.size} values")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
        raise InputError(f"{signal.source}: times and values must be finite numbers")
    bad = np.nonzero(np.diff(t) <= 0)[0]
    if bad.size:
        i = int(bad[0])
        raise InputError(f"{signal.source}: {item} time must increase strictly; {item} {i + 1 + first} "
                         f"(t = {t[i + 1]:.15g} s) does not come after {item} {i + first} (t = {t[i]:.15g} s)")
    object.__setattr__(signal, "times", tuple(t.tolist()))
    object.__setattr__(signal, "values", tuple(v.tolist()))
    object.__setattr__(signal, "_samples", (t, v))       # the same numbers as arrays, for the array operations


class SampledSignal(Signal):
    """A signal given by samples: its :attr:`table` built with array operations (``_segment_arrays``),
    ``segments()`` read from it."""

    def segments(self):
        starts, coef = self.table
        return [(float(a), tuple(c.tolist())) for a, c in zip(starts, coef)]


@dataclass(frozen=True)
class PiecewiseLinear(SampledSignal):
    """Linear interpolation between samples (times strictly increasing, s), held constant past the ends."""

    times: tuple
    values: tuple
    source: str = "piecewise-linear signal"

    def __post_init__(self):
        _set_samples(self, extra_time=0, count="as many values as times")

    def _segment_arrays(self):
        """-inf then every sample time; the value and the slope to the next sample (0 after the last)."""
        t, v = self.__dict__["_samples"]
        coef = np.zeros((t.size + 1, N_COEF))
        coef[0, 0] = v[0]
        coef[1:, 0] = v
        coef[1:-1, 1] = np.diff(v) / np.diff(t)
        return np.concatenate([[-math.inf], t]), coef

    def __call__(self, t):
        times, values = self.__dict__["_samples"]
        return np.interp(np.asarray(t, dtype=float), times, values)


@dataclass(frozen=True)
class PiecewiseConstant(SampledSignal):
    """``values[k]`` held on [times[k], times[k+1]) (a zero-order hold; times strictly
    increasing, s; one more time than values: the last time ends the last interval, after which
    the last value holds on)."""

    times: tuple
    values: tuple
    source: str = "piecewise-constant signal"

    def __post_init__(self):
        _set_samples(self, extra_time=1, count="one more time than values")

    def _segment_arrays(self):
        """-inf then every interval's start time, each with its value held."""
        t, v = self.__dict__["_samples"]
        coef = np.zeros((v.size + 1, N_COEF))
        coef[0, 0] = v[0]
        coef[1:, 0] = v
        return np.concatenate([[-math.inf], t[:v.size]]), coef


def as_signal(value, name="input") -> Signal:
    """A number becomes a :class:`Constant`; a Signal stays; a callable is rejected with advice."""
    if isinstance(value, Signal):
        return value
    if isinstance(value, (int, float, np.floating, np.integer)):
        return Constant(float(value))
    raise InputError(f"{name}: expected a number or a myodyn signal (Constant, Step, Ramp, PulseTrain, Sine, "
                     f"PiecewiseLinear), got {type(value).__name__}")


@dataclass(frozen=True)
class Schedule:
    """All inputs over [0, t_end] as intervals with constant segment coefficients.

    ``breaks`` (n_int,) s: start of each interval; ``coef`` (n_int, n_u, 5).
    """

    breaks: np.ndarray
    coef: np.ndarray

    @staticmethod
    def build(signals: list, t_end: float) -> "Schedule":
        """The intervals between every signal's segment starts inside (0, t_end), from t = 0, and on each
        the coefficients of every signal's segment in force there, re-referenced to the interval's start."""
        starts, coef, owner, _, _ = _stacked(signals)
        breaks = np.unique(np.append(starts[(starts > 0.0) & (starts < t_end)], 0.0))
        # each signal's segment in force at each break, its last start <= the break: a segment is in force
        # from the first break at or after its start on, until the signal's next segment takes over
        since = np.searchsorted(breaks, starts, side="left")
        row = np.full((breaks.size, len(signals)), -1)
        inside = since < breaks.size
        np.maximum.at(row, (since[inside], owner[inside]), np.nonzero(inside)[0])
        k = np.maximum.accumulate(row, axis=0)                            # (n_int, n_u) rows of the tables
        st, ck = starts[k], coef[k]
        shift = np.where(np.isfinite(st), breaks[:, None] - st, breaks[:, None])   # the first segment is referenced to t = 0
        out = np.stack([ck[..., 0] + ck[..., 1] * shift, ck[..., 1], ck[..., 2], ck[..., 3],
                        ck[..., 4] + ck[..., 3] * shift], axis=-1)
        return Schedule(breaks, out)

    def jumps(self, tol: float = 1e-12) -> np.ndarray:
        """Breaks where some input is discontinuous (steps, pulse edges), s."""
        if self.breaks.size < 2:
            return np.zeros(0)
        dt = np.diff(self.breaks)[:, None]
        before = segment_value(self.coef[:-1], dt)           # (n_int - 1, n_u), left limits
        after = segment_value(self.coef[1:], np.zeros_like(dt))
        return self.breaks[1:][np.any(np.abs(after - before) > tol, axis=1)]

    def interval_of(self, t, left: bool = False) -> np.ndarray:
        """Interval index of each t; ``left``: at a break, the interval that ends there."""
        side = "left" if left else "right"
        return np.clip(np.searchsorted(self.breaks, np.asarray(t, float), side=side) - 1, 0, None)

    def __call__(self, t, left: bool = False) -> np.ndarray:
        """Values (n_u, n_t) at times t (``left``: the left limits at jumps)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        k = self.interval_of(t, left)
        return segment_value(self.coef[k], (t - self.breaks[k])[:, None]).T

"""OpenSim's ``SimmSpline``: the natural-looking cubic spline of SIMM, reproduced exactly.

The algorithm is the one of OpenSim 4.6 ``OpenSim/Common/SimmSpline.cpp`` (Peter Loan), itself
the cubic spline of Forsythe, Malcolm and Moler (1977), *Computer Methods for Mathematical
Computations*, routine SPLINE. Re-implemented here from its description:

* **Interpolant.** On each interval ``[x_k, x_{k+1}]``, with ``dx = x - x_k``,
  ``f(x) = y_k + dx (b_k + dx (c_k + dx d_k))``: a C2 cubic spline through every point.
* **End conditions** (not the "natural" ones). With 4 or more points the third derivative at
  each end equals that of the cubic through the 4 end points (divided differences), so the
  spline reproduces any cubic exactly. With 3 points the second derivatives at both ends are
  fitted with c_0 = c_2 = 0 in the tridiagonal system (a single parabola-like fit). With
  2 points the spline is the straight line through them.
* **Outside ``[x_0, x_{n-1}]``** OpenSim extrapolates *linearly* with the end slopes:
  ``f(x) = y_0 + (x - x_0) b_0`` for ``x < x_0`` and ``y_{n-1} + (x - x_{n-1}) b_{n-1}``
  for ``x > x_{n-1}`` (no clamping, no warning); there the first derivative is the end slope
  and the second derivative is 0.
* **Within 2e-13 of an end point** (OpenSim's ``ROUNDOFF_ERROR``) the value is the end point's
  ``y`` exactly, the first derivative ``b`` and the second ``2 c`` of that end.
* Every interval length is replaced by ``max(1e-7, x_{k+1} - x_k)`` (``TINY_NUMBER``) in the
  fit. This class rejects closer points instead, so that the spline always interpolates.

What OpenSim itself checks: only that there are at least 2 points (otherwise it logs an error
and every evaluation returns NaN). It does not check that x increases or that x and y have the
same length; with unsorted x its binary search gives meaningless results. This class requires
2 or more points, x and y of the same length, finite values, and x strictly increasing with
steps of at least 1e-7.

Evaluation works on floats, numpy arrays and CasADi symbols: the interval is selected with
``op.where`` (nested ``if_else`` for symbols), so the expression is valid everywhere.

>>> s = SimmSpline(x=(0.0, 1.0, 2.0, 3.0), y=(0.0, 1.0, 8.0, 27.0))   # y = x^3
>>> round(float(s.value(1.5)), 12), round(float(s.derivative(1.5)), 12)
(3.375, 6.75)
>>> float(s.value(4.0)) == 27.0 + 1.0 * float(s.derivative(3.0))     # linear beyond the end
True
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from ... import _ops as op
from ...errors import ModelError

TINY_NUMBER = 1e-7         # OpenSim SimmMacros.h: smallest interval length used in the fit
ROUNDOFF_ERROR = 2e-13     # OpenSim SimmMacros.h: "equal to an end point" tolerance
#: splines with at least this many intervals evaluate through a Switch on symbols (one cubic, not all)
SWITCH_MIN_INTERVALS = 3
INVERSE_ITERATIONS = 8     # unrolled safeguarded Newton steps in SimmSpline.inverse (myodyn's choice)


def simm_spline_coefficients(x, y):
    """Coefficients ``(b, c, d)`` of OpenSim's SimmSpline through ``(x, y)``, each a tuple of
    length n: on interval k, ``f = y_k + dx (b_k + dx (c_k + dx d_k))``. ``b[n-1]`` is the slope
    at the last point and ``c[n-1]`` a third of the second derivative there; ``d[n-1] = d[n-2]``.

    Same operations in the same order as ``SimmSpline::calcCoefficients`` (OpenSim 4.6), so the
    coefficients agree to the last bit up to compiler contractions. ``x`` must be sorted with
    steps >= TINY_NUMBER (checked by :class:`SimmSpline`).
    """
    x = [float(v) for v in x]
    y = [float(v) for v in y]
    n = len(x)
    b = [0.0] * n
    c = [0.0] * n
    d = [0.0] * n
    if n == 2:
        t = max(TINY_NUMBER, x[1] - x[0])
        b[0] = b[1] = (y[1] - y[0]) / t
        return tuple(b), tuple(c), tuple(d)
    nm1, nm2 = n - 1, n - 2
    # Tridiagonal system for the second-derivative coefficients: b = diagonal,
    # d = off-diagonal (interval lengths), c = right-hand side (differences of slopes).
    d[0] = max(TINY_NUMBER, x[1] - x[0])
    c[1] = (y[1] - y[0]) / d[0]
    for i in range(1, nm1):
        d[i] = max(TINY_NUMBER, x[i + 1] - x[i])
        b[i] = 2.0 * (d[i - 1] + d[i])
        c[i + 1] = (y[i + 1] - y[i]) / d[i]
        c[i] = c[i + 1] - c[i]
    # End conditions: third derivatives at the ends from divided differences (n > 3)
    b[0] = -d[0]
    b[nm1] = -d[nm2]
    c[0] = 0.0
    c[nm1] = 0.0
    if n > 3:
        d31 = max(TINY_NUMBER, x[3] - x[1])
        d20 = max(TINY_NUMBER, x[2] - x[0])
        d1 = max(TINY_NUMBER, x[nm1] - x[n - 3])
        d2 = max(TINY_NUMBER, x[nm2] - x[n - 4])
        d30 = max(TINY_NUMBER, x[3] - x[0])
        d3 = max(TINY_NUMBER, x[nm1] - x[n - 4])
        c[0] = c[2] / d31 - c[1] / d20
        c[nm1] = c[nm2] / d1 - c[n - 3] / d2
        c[0] = c[0] * d[0] * d[0] / d30
        c[nm1] = -c[nm1] * d[nm2] * d[nm2] / d3
    # Forward elimination
    for i in range(1, n):
        t = d[i - 1] / b[i - 1]
        b[i] -= t * d[i - 1]
        c[i] -= t * c[i - 1]
    # Back substitution
    c[nm1] /= b[nm1]
    for j in range(nm1):
        i = nm2 - j
        c[i] = (c[i] - d[i] * c[i + 1]) / b[i]
    # Polynomial coefficients
    b[nm1] = (y[nm1] - y[nm2]) / d[nm2] + d[nm2] * (c[nm2] + 2.0 * c[nm1])
    for i in range(nm1):
        b[i] = (y[i + 1] - y[i]) / d[i] - d[i] * (c[i + 1] + 2.0 * c[i])
        d[i] = (c[i + 1] - c[i]) / d[i]
        c[i] *= 3.0
    c[nm1] *= 3.0
    d[nm1] = d[nm2]
    return tuple(b), tuple(c), tuple(d)


def _opensim_interval(x, t):
    """The interval index k that SimmSpline's binary search returns for x[0] < t < x[n-1]
    (n >= 3): the first k it meets with x[k] <= t <= x[k+1]."""
    i, j = 0, len(x)
    while True:
        k = (i + j) // 2
        if t < x[k]:
            j = k
        elif t > x[k + 1]:
            i = k
        else:
            return k


@dataclass(frozen=True)
class SimmSpline:
    """OpenSim's SimmSpline through the points ``(x[i], y[i])``.

    x: tuple of float, shape (n,), n >= 2, strictly increasing, steps >= 1e-7.
    y: tuple of float, shape (n,).
    b, c, d: tuple of float, shape (n,), computed at construction (see
    :func:`simm_spline_coefficients`); not compared, not passed.
    knot_left: tuple of bool, shape (n - 2,): whether OpenSim's binary search evaluates the
    interior knot x[m] (m = 1 .. n-2) with the piece on its left (m - 1) or its right (m).
    Both give the same value up to rounding (the spline is C2); following the search makes
    the results bitwise equal to OpenSim's at the knots too.

    ``value(x)`` is OpenSim's ``calcValue``, ``derivative(x, order)`` its ``calcDerivative``
    (order 1 or 2), including the linear extrapolation outside ``[x[0], x[n-1]]``.
    """

    x: tuple
    y: tuple
    b: tuple = field(init=False, repr=False, compare=False)
    c: tuple = field(init=False, repr=False, compare=False)
    d: tuple = field(init=False, repr=False, compare=False)
    knot_left: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        try:
            xs = tuple(float(v) for v in self.x)
            ys = tuple(float(v) for v in self.y)
        except (TypeError, ValueError) as exc:
            raise ModelError(f"SimmSpline: x and y must be sequences of numbers ({exc})") from None
        if len(xs) != len(ys):
            raise ModelError(f"SimmSpline: x and y must have the same length, got {len(xs)} and {len(ys)}")
        if len(xs) < 2:
            raise ModelError(f"SimmSpline: needs at least 2 points (as OpenSim), got {len(xs)}")
        bad = [v for v in xs + ys if not math.isfinite(v)]
        if bad:
            raise ModelError(f"SimmSpline: x and y must be finite, got {bad[0]}")
        for i in range(len(xs) - 1):
            if not xs[i + 1] - xs[i] >= TINY_NUMBER:
                raise ModelError(
                    f"SimmSpline: x must be strictly increasing with steps >= {TINY_NUMBER} "
                    f"(OpenSim's TINY_NUMBER), got x[{i}] = {xs[i]!r}, x[{i + 1}] = {xs[i + 1]!r}")
        object.__setattr__(self, "x", xs)
        object.__setattr__(self, "y", ys)
        b, c, d = simm_spline_coefficients(xs, ys)
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "c", c)
        object.__setattr__(self, "d", d)
        object.__setattr__(self, "knot_left",
                           tuple(_opensim_interval(xs, xs[m]) == m - 1 for m in range(1, len(xs) - 1)))

    @property
    def size(self) -> int:
        """Number of points n."""
        return len(self.x)

    def _by_interval(self, t, piece, kind="value"):
        """``piece(k, t - x[k])`` on the interval k that contains t (the first or last one
        for t outside the data range; those results are replaced by the callers).

        On CasADi symbols with 3 or more intervals: one call node that evaluates only the
        interval's cubic (a ``Switch`` on k = the number of knots at or left of t, behind a
        never-inlined function, also in generated C); the same arithmetic as the numeric path."""
        x = self.x
        n = len(x)
        if op.is_symbolic(t) and n - 1 >= SWITCH_MIN_INTERVALS:
            k = 0.0
            for j in range(1, n - 1):          # the interval index, with OpenSim's choice at a knot
                k = k + ((t > x[j]) if self.knot_left[j - 1] else (t >= x[j]))
            return self._switch(kind, piece)(k, t)
        out = piece(n - 2, t - x[n - 2])
        for k in range(n - 3, -1, -1):
            left = (t <= x[k + 1]) if self.knot_left[k] else (t < x[k + 1])
            out = op.where(left, piece(k, t - x[k]), out)
        return out

    def _switch(self, kind, piece):
        """The never-inlined Switch over the intervals' ``piece`` (built once per spline and kind)."""
        import casadi as ca

        cache = self.__dict__.setdefault("_switches", {})
        if kind not in cache:
            tag = f"simm{abs(hash((self.x, self.y))) % 10**12}_{kind}"
            s = ca.SX.sym("t")
            cases = [ca.Function(f"{tag}_{k}", [s], [piece(k, s - self.x[k])]) for k in range(len(self.x) - 1)]
            sw = ca.Function.conditional(f"{tag}_cases", cases, cases[-1])
            k_mx, t_mx = ca.MX.sym("k"), ca.MX.sym("t")
            cache[kind] = ca.Function(tag, [k_mx, t_mx], [sw(k_mx, t_mx)], {"never_inline": True})
        return cache[kind]

    def value(self, t):
        """f(t), as OpenSim's ``SimmSpline::calcValue``."""
        x, y, b, c, d = self.x, self.y, self.b, self.c, self.d
        n = len(x)
        inside = self._by_interval(t, lambda k, dx: y[k] + dx * (b[k] + dx * (c[k] + dx * d[k])))
        # Order of OpenSim's tests: outside the range first, then "equal to an end point".
        # Where those tests run, x[0] <= t <= x[n-1], so |t - x_end| is a plain difference.
        # OpenSim returns the end value there; the tangent through it has that value at the end point
        # (to within 2e-13 |b|) and keeps automatic derivatives equal to OpenSim's calcDerivative
        inside = op.where(t - x[0] <= ROUNDOFF_ERROR, y[0] + (t - x[0]) * b[0],
                          op.where(x[n - 1] - t <= ROUNDOFF_ERROR, y[n - 1] + (t - x[n - 1]) * b[n - 1], inside))
        return op.where(t < x[0], y[0] + (t - x[0]) * b[0],
                        op.where(t > x[n - 1], y[n - 1] + (t - x[n - 1]) * b[n - 1], inside))

    def derivative(self, t, order=1):
        """d f/dt (order 1) or d2 f/dt2 (order 2), as OpenSim's ``SimmSpline::calcDerivative``."""
        x, b, c, d = self.x, self.b, self.c, self.d
        n = len(x)
        if order == 1:
            inside = self._by_interval(t, lambda k, dx: b[k] + dx * (2.0 * c[k] + 3.0 * dx * d[k]), "slope")
            at_start, at_end, before, after = b[0], b[n - 1], b[0], b[n - 1]
        elif order == 2:
            inside = self._by_interval(t, lambda k, dx: 2.0 * c[k] + 6.0 * dx * d[k], "curvature")
            at_start, at_end, before, after = 2.0 * c[0], 2.0 * c[n - 1], 0.0, 0.0
        else:
            raise ModelError(f"SimmSpline: derivative order must be 1 or 2 (as OpenSim), got {order!r}")
        inside = op.where(t - x[0] <= ROUNDOFF_ERROR, at_start,
                          op.where(x[n - 1] - t <= ROUNDOFF_ERROR, at_end, inside))
        # constants in both branches would make np.where return a constant of the wrong shape
        # for array t, so add 0 * t to keep the shape (and the symbol) of the argument
        zero = 0.0 * t
        return op.where(t < x[0], before + zero, op.where(t > x[n - 1], after + zero, inside + zero))

    def __call__(self, t):
        return self.value(t)

    def increasing_from(self):
        """The smallest knot index m such that f is strictly increasing on [x[m], +inf), or None.

        Each cubic piece is checked exactly: its slope b + 2 c s + 3 d s^2 (a quadratic in
        s = x - x_k) must be > 0 at both ends of the interval and at its extremum if that lies
        inside. Beyond x[n-1] the spline is a line of slope b[n-1], which must be > 0 too.
        ``increasing_from() == 0`` means increasing on the data range and beyond x[n-1]
        (below x[0] the line has slope b[0] > 0 as well).
        """
        if not self.b[-1] > 0.0:
            return None
        m = len(self.x) - 1
        while m > 0 and self._piece_increasing(m - 1):
            m -= 1
        return None if m == len(self.x) - 1 else m

    def _piece_increasing(self, k) -> bool:
        h = self.x[k + 1] - self.x[k]
        b, c, d = self.b[k], self.c[k], self.d[k]

        def slope(s):
            return b + s * (2.0 * c + 3.0 * s * d)

        candidates = [0.0, h]
        if d != 0.0:
            s = -c / (3.0 * d)      # extremum of the quadratic slope
            if 0.0 < s < h:
                candidates.append(s)
        return all(slope(s) > 0.0 for s in candidates)

    def inverse(self, f, iterations=INVERSE_ITERATIONS):
        """The t >= x[m] with f(t) = f, where m = :meth:`increasing_from` (ModelError if None).

        - f >= y[n-1]: exact, on the linear extension, t = x[n-1] + (f - y[n-1]) / b[n-1].
        - y[m] <= f < y[n-1]: the piece k with y[k] <= f < y[k+1] is selected by ``op.where``
          and its cubic is solved by a safeguarded Newton iteration unrolled ``iterations``
          times (start: linear interpolation between the knots; a Newton step that leaves the
          current bracket is replaced by bisection), so it always converges and is an
          ordinary expression for CasADi. The default is 8; 6 already reach rounding level
          (|error| < 2e-14) on RigidTendonMuscle's force-velocity curve.
        - f < y[m]: the tangent line at x[m], t = x[m] + (f - y[m]) / f'(x[m]). If m > 0 this is
          **not** the inverse of :meth:`value` there (the spline is not monotonic below x[m]);
          it keeps the inverse continuous and increasing.
        """
        m = self.increasing_from()
        if m is None:
            raise ModelError("SimmSpline: inverse needs a spline that is strictly increasing from some "
                             f"knot on (including the extension beyond x[n-1]); x = {self.x}, y = {self.y}")
        x, y, b, c, d = self.x, self.y, self.b, self.c, self.d
        n = len(x)

        def select(values):
            """values[k] for the piece k of f (pieces m .. n-2)."""
            out = values[n - 2]
            for k in range(n - 3, m - 1, -1):
                out = op.where(f < y[k + 1], values[k], out)
            return out

        ks = range(n - 1)
        x0, y0, h, dy = (select([x[k] for k in ks]), select([y[k] for k in ks]),
                         select([x[k + 1] - x[k] for k in ks]), select([y[k + 1] - y[k] for k in ks]))
        bk, ck, dk = select(list(b[:-1])), select(list(c[:-1])), select(list(d[:-1]))
        target = f - y0
        lo, hi = 0.0 * f, h + 0.0 * f
        s = op.fmin(op.fmax(h * target / dy, 0.0), h)
        for _ in range(iterations):
            g = s * (bk + s * (ck + s * dk)) - target
            lo = op.where(g < 0.0, s, lo)
            hi = op.where(g > 0.0, s, hi)
            step = s - g / (bk + s * (2.0 * ck + 3.0 * s * dk))
            s = op.where((step >= lo) * (step <= hi), step, 0.5 * (lo + hi))
        inside = x0 + s
        slope_m = b[m]
        return op.where(f >= y[n - 1], x[n - 1] + (f - y[n - 1]) / b[n - 1],
                        op.where(f < y[m], x[m] + (f - y[m]) / slope_m, inside))

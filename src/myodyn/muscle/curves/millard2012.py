"""Millard et al. (2013) muscle and tendon curves, as OpenSim 4.6's Millard2012EquilibriumMuscle
builds them: C2-continuous chains of quintic Bezier segments ("SmoothSegmentedFunction").

Millard M, Uchida T, Seth A, Delp SL (2013) Flexing computational muscle: modeling and
simulation of musculotendon dynamics. J Biomech Eng 135:021005.

Every curve is built from its parameters exactly as OpenSim's ``SmoothSegmentedFunctionFactory``
does (same key points, same corner control points, same curviness scaling 0.1 + 0.8 c), and
continued outside its domain by the straight line OpenSim uses: ``y0 + dydx0 (x - x0)`` below
``x0`` and ``y1 + dydx1 (x - x1)`` above ``x1``, with the end values and slopes the factory
passes to the function (not re-evaluated from the Bezier).

Notation as in :mod:`myodyn.muscle.curves.thelen2003`: ``l_M_tilde`` = l_M / l_M_opt,
``v_M_tilde`` = v_M / (v_max l_M_opt) (negative when shortening, **no** activation scaling),
``l_T_tilde`` = l_T / l_T_slack, forces / F_max. Every function works on floats, numpy arrays
and CasADi symbols.

Evaluating a segment
--------------------
A segment is x(u), y(u), u in [0, 1], both quintic. For a given x the parameter u is found by
6 bisection steps on [0, 1] (bracket width 1/64), 3 Newton steps kept inside that bracket and
2 free Newton steps, all unrolled (no loops, no ``if`` on values), so the same expression is a
CasADi graph. On floats the result agrees with a converged solve to ~1e-15. Derivatives follow
the implicit-function theorem instead of the iterations: before the free steps u is rounded
down to a multiple of 2^-52 through ``floor`` (:func:`held_for_derivatives`), a constant for
CasADi's automatic differentiation, so only the two free Newton steps are differentiated. At
convergence one such step gives du/dx = 1/x'(u) (the implicit-function derivative) and the
second makes the second derivative exact too (Newton's map has zero slope at its root). The
segment is chosen by 0/1 indicators (coefficients sum_j indicator_j c_j, exact) and the
bisection moves the lower end of a dyadic bracket by arithmetic, not by ``if_else``. The only segment
whose x(u) starts with zero slope is the first one of the *inverse* tendon curve (force as a
function of u grows like u^3 at slack); there Newton is applied to u G(u)^(1/3) = (f - f0)^(1/3)
with x(u) - x(0) = u^3 G(u), which is smooth and well conditioned. One curve evaluation is
320-430 CasADi SX instructions (50 more with its derivative; before the stop-gradient the
derivative of the u solve cost as much again as the solve). Against OpenSim 4.6's own curve objects (tests/test_millard2012.py)
values agree to <= 5e-14 and slopes to <= 5e-12 (OpenSim stops its own u iteration at
|x(u) - x| <= 100 eps).

Damped fiber velocity
---------------------
The damped muscle (below) needs at every evaluation the v with k f_V(v) + beta v = target
(k = a f_L >= 0, beta > 0: the left side rises with slope >= beta, so the root is unique) and
f_V(v). Newton on v around curve evaluations nests the u solve above in every step (about
6,500 SX instructions per muscle); :meth:`QuinticBezierCurve.solve_damped` works in the Bezier
parameter instead. The residual g_j = k y_j + beta x_j - target at the joints (x_j, y_j) of the
chain rises with j: g_0 > 0 puts the root on the line below x_min and g_n < 0 on the line
above x_max (solved in closed form); otherwise the segment with g_j <= 0 < g_(j+1) is taken by
exact 0/1 indicators (each coefficient is sum_j indicator_j c_j, so one blended quintic is
solved, not one per segment), and h(u) = k y(u) + beta x(u) - target, increasing on [0, 1]
(x' > 0, y' >= 0), is solved from the chord's root h(0) / (h(0) - h(1)) by
``N_DAMPED_HALLEY`` = 5 Halley steps clamped into [0, 1] (denominator kept >= h'^2/2) and
``N_DAMPED_FREE_NEWTON`` = 1 free Newton step from the Halley result held constant for
differentiation (:func:`held_for_derivatives`), so CasADi differentiates only that step: the
implicit-function derivative at convergence, du/dtheta = -(dh/dtheta) / h'(u) for theta = k,
target (dv/dtarget = 1/(k f_V'(v) + beta)); second derivatives are not exact. Then v = x(u),
f_V = y(u). About 430 SX instructions, 530 with the first derivatives (1260 when the
derivatives went through all the Halley steps; the derivatives through the iterations of all
the u solves were 47 % of the arm2dof Millard model's Jacobian, 28,800 -> 15,400
instructions). Against a brentq root of the forward curve (tests/test_millard_damped.py):
|v - v*| <= 1e-12 max(1, |v*|) for k in [0, 1.5] and beta in [0.001, 1], also with curviness
0 or 1 and other slopes; what remains is the conditioning, eps |target| / (k f_V' + beta).
Four Halley steps suffice for the default curves, but not for curviness 0 or 1 at
beta = 0.001 (errors up to 1e-7); the fifth is the margin.

Curves and defaults
-------------------
All defaults are OpenSim 4.6 class defaults, except ``active_minimum_value``:
OpenSim's ``ActiveForceLengthCurve`` class default is 0.1, but the elbow ``.osim`` files set
0 and a damped Millard muscle forces 0, so the default here is **0** (pass 0.1 for the
stand-alone class; :meth:`Millard2012Curves.opensim_undamped` applies the undamped rules).

* active force-length: 5 segments through (0.4441, min), (1, 1), (1.8123, min); shallow
  ascending slope 0.8616 up to 0.73; curviness 1 (scaled 0.9); constant ``min`` outside
  [0.4441, 1.8123]. f_L(1) = 1.
* force-velocity: 4 segments through (-1, 0), (-0.9, ~), (0, 1), (0.9, ~), (1, 1.4) with slopes
  0 / 0.25 / 5 / 0.15 / 0 (defaults); linear outside [-1, 1] with the end slopes (0: constant
  0 and 1.4).
* force-velocity inverse, **as the muscle builds it**: a ``ForceVelocityInverseCurve`` made
  from the force-velocity parameters with both slopes at vmax replaced by half the slopes near
  vmax (0.125 and 0.075). It is the exact inverse of a force-velocity curve with *those* end
  slopes (what OpenSim's undamped model uses, see :meth:`Millard2012Curves.opensim_undamped`);
  with the default (damped) slopes 0 it is only close to the inverse of
  :meth:`Millard2012Curves.force_velocity`: f_V^-1(f_V(v)) - v reaches 0.038 (at v = 0.95;
  0.026 inside [-0.9, 0.9]) because the end slopes also move the "near vmax" points, by
  0.05 x the change of slope (0.00625 in force). The damped muscle uses it only for its
  initial guess. Linear outside f in [0, 1.4] with slopes 1/0.125 and 1/0.075.
* fiber (passive) force-length: 2 segments, 0 for l_M_tilde <= 1 + strain_at_zero_force,
  f(1.7) = 1, then linear with slope 2/0.7.
* tendon force-length: 2 segments from (1, 0) with slope 0 to the toe end (f = 2/3) then
  linear with slope 1.375/0.049, so f_T(1.049) = 1; 0 for l_T_tilde <= 1. Its inverse returns
  the slack length 1 for f_T <= 0; its stiffness is 0 at slack.

OpenSim 4.6 Millard2012EquilibriumMuscle, damped model (default, fiber_damping beta = 0.1)
--------------------------------------------------------------------------------------------
Facts read from ``Millard2012EquilibriumMuscle.cpp`` at tag 4.6 (states: activation a,
fiber_length l_M; F0 = max_isometric_force, v_max = max_contraction_velocity in l_M_opt/s).

* Damped means beta >= 0.001; a smaller value is set to 0 and the undamped ("classic Hill")
  model is used instead.
* Changes to the curves in damped mode (``extendFinalizeFromProperties``, logged, written
  into the muscle's own curve properties): active force-length ``minimum_value`` > 0 is set
  to 0; force-velocity ``concentric_slope_at_vmax`` and ``eccentric_slope_at_vmax`` > 0 are set
  to 0; ``minimum_activation`` is clamped into [0, 1] (so the default 0.01 stays). In every
  mode the muscle builds a ``ForceVelocityInverseCurve`` with end slopes 0.5 x the near-vmax
  slopes. (Undamped elastic-tendon model instead: minimum_activation >= 0.01 or it throws,
  minimum_value raised to >= 0.1, slopes at vmax raised to >= 0.5 x near slopes.)
* Minimum fiber length l_M_min = max(SignificantReal, min_norm_active_fiber_length l_M_opt,
  pennation-model minimum), the pennation minimum being h / sin(alpha_max) with
  h = l_M_opt sin(alpha_0) (0 for alpha_0 = 0). Elbow flexor: 0.4441 x 0.14 = 0.062174 m.
  The fiber length used everywhere is l_M = max(fiber_length state, l_M_min) (``setFiberLength``
  clamps too); alpha, cos(alpha) from the fixed-width pennation model; l_T = l_MT - l_M cos(alpha).
* Fiber velocity (``calcFiberVelocityInfo`` / ``calcDampedNormFiberVelocity``): with
  a = clamp(a_state, minimum_activation, 1), f_L = f_L(l_M~), f_PE = f_PE(l_M~) and
  f_SE = f_T(l_T / l_T_slack), solve for v~ = v_M / (l_M_opt v_max) (no activation scaling)
  the damped equilibrium
      err(v~) = F0 (a f_L f_V(v~) + f_PE + beta v~) cos(alpha) - F0 f_SE = 0.
  Newton: derr/dv~ = F0 (a f_L f_V'(v~) + beta) cos(alpha) (>= F0 beta cos(alpha) > 0, so the
  root is unique), v~ <- v~ - err / (derr/dv~), no line search, no bounds; at most 20
  iterations while |err| > tol, tol = max(1e-10 F0, 100 SignificantReal) in newtons (so the
  normalised residual is ~1e-10, not machine precision). Initial guess: the undamped
  multiplier f_V0 = (f_SE / max(cos alpha, 0.01) - f_PE) / (max(a, 0.01) max(f_L, 0.01)),
  v~0 = f_V^-1(f_V0) from the inverse curve above, clamped to [-1, 1]. Not converged: an
  exception is thrown ("Fiber velocity Newton method did not converge"). Result:
  v_M = v~ l_M_opt v_max = d(fiber_length)/dt; f_V = f_V(v~) at the solution; damping force
  F0 beta v~; fiber force F0 (a f_L f_V + f_PE + beta v~); tendon force = actuation = F0 f_SE.
  Then d alpha/dt = -(v_M / l_M) tan(alpha), v_T = v_MT - v_M cos(alpha) + l_M sin(alpha) d alpha/dt.
* Clamp rule (``isFiberStateClamped``, with the already clamped l_M): if l_M <= l_M_min and
  v_M <= 0, then v_M = v~ = 0, d alpha/dt = 0, fiber velocity along the tendon 0, v_T = v_MT and
  f_V = 1; in the dynamics info the fiber force and its active, elastic and damping parts, the
  fiber stiffness and the tendon stiffness are 0, while the tendon force stays F0 f_SE. The
  state derivative d(fiber_length)/dt is then 0.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from ... import _ops as op

# OpenSim / Simbody constants used by the factory and the muscle
ROOT_EPS = math.sqrt(np.finfo(float).eps)      # SimTK::SqrtEps: parallel tangents in a corner
SIGNIFICANT_REAL = np.finfo(float).eps ** 0.875  # SimTK::SignificantReal

# Unrolled solve for the Bezier parameter u (see module docstring)
N_BISECTION = 6
N_BRACKETED_NEWTON = 3
N_FREE_NEWTON = 2
_TINY = 1e-45   # lower guard of the cube-root argument in flat-start segments

# Unrolled solve of k y(x) + beta x = target (damped fiber velocity, see the module docstring)
N_DAMPED_HALLEY = 5
N_DAMPED_FREE_NEWTON = 1

# Default parameters (OpenSim 4.6 class defaults; see the module docstring for the active minimum)
MIN_NORM_ACTIVE_FIBER_LENGTH = 0.47 - 0.0259   # 0.4441
TRANSITION_NORM_FIBER_LENGTH = 0.73
MAX_NORM_ACTIVE_FIBER_LENGTH = 1.8123
SHALLOW_ASCENDING_SLOPE = 0.8616
ACTIVE_MINIMUM_VALUE = 0.0                     # OpenSim class default 0.1; damped muscle forces 0
ACTIVE_CURVINESS = 1.0                         # fixed by ActiveForceLengthCurve
CONCENTRIC_SLOPE_AT_VMAX = 0.0
CONCENTRIC_SLOPE_NEAR_VMAX = 0.25
ISOMETRIC_SLOPE = 5.0
ECCENTRIC_SLOPE_AT_VMAX = 0.0
ECCENTRIC_SLOPE_NEAR_VMAX = 0.15
MAX_ECCENTRIC_VELOCITY_FORCE_MULTIPLIER = 1.4
CONCENTRIC_CURVINESS = 0.6
ECCENTRIC_CURVINESS = 0.9
PASSIVE_STRAIN_AT_ZERO_FORCE = 0.0
PASSIVE_STRAIN_AT_ONE_NORM_FORCE = 0.7
TENDON_STRAIN_AT_ONE_NORM_FORCE = 0.049
FV_INVERSE_END_SLOPE_FRACTION = 0.5            # the muscle's inverse: slope at vmax = 0.5 x near slope


def _fail(field, rule, value):
    from ...errors import ModelError
    raise ModelError(f"millard2012 curves: {field} must be {rule}, got {value}")


# ------------------------------------------------------------------------------------------
# Quintic Bezier construction (SegmentedQuinticBezierToolkit / SmoothSegmentedFunctionFactory)
# ------------------------------------------------------------------------------------------

def scale_curviness(curviness):
    """The factory's map of a user curviness in [0, 1] to the corner parameter 0.1 + 0.8 c."""
    return 0.1 + 0.8 * curviness


def corner_control_points(x0, y0, dydx0, x1, y1, dydx1, c, name="curve"):
    """Control points ((6,), (6,)) of one quintic Bezier 'corner' from (x0, y0) with slope dydx0
    to (x1, y1) with slope dydx1; c is the *scaled* curviness.

    The two tangent lines meet at (xC, yC) (midpoint in x if the slopes differ by <= sqrt(eps));
    the inner control points are P0 + c (C - P0) (twice) and P1 + c (C - P1) (twice), so the
    curve leaves and reaches both points along the tangents with zero curvature.
    """
    if abs(dydx0 - dydx1) > ROOT_EPS:
        xc = (y1 - y0 - x1 * dydx1 + x0 * dydx0) / (dydx0 - dydx1)
    else:
        xc = (x1 + x0) / 2.0
    yc = (xc - x1) * dydx1 + y1
    # A 'C'-shaped corner: the chord must be longer than both distances to the intersection
    a = (xc - x0) ** 2 + (yc - y0) ** 2
    b = (xc - x1) ** 2 + (yc - y1) ** 2
    chord = (x1 - x0) ** 2 + (y1 - y0) ** 2
    if not (chord > a and chord > b):
        _fail(name, "parameters giving a C-shaped Bezier corner",
              f"points ({x0}, {y0}) slope {dydx0} and ({x1}, {y1}) slope {dydx1}")
    x0m, y0m = x0 + c * (xc - x0), y0 + c * (yc - y0)
    x1m, y1m = x1 + c * (xc - x1), y1 + c * (yc - y1)
    return (x0, x0m, x0m, x1m, x1m, x1), (y0, y0m, y0m, y1m, y1m, y1)


def _power_coefficients(p):
    """Bernstein control points of a quintic -> power-basis coefficients c0..c5, with c1..c5
    computed from the differences p_i - p_0 (no cancellation of the offset p_0 = c0)."""
    d = [pi - p[0] for pi in p]
    return (p[0],) + tuple(math.comb(5, k) * sum((-1) ** (k - i) * math.comb(k, i) * d[i] for i in range(1, k + 1))
                           for k in range(1, 6))


def _rise(c, u):
    """p(u) - p(0) = c1 u + ... + c5 u^5 (the offset c0 is added last, or never)."""
    r = c[5]
    for k in (4, 3, 2, 1):
        r = r * u + c[k]
    return r * u


def _poly(c, u):
    return c[0] + _rise(c, u)


def _dpoly(c, u):
    r = 5.0 * c[5]
    for k in (4, 3, 2, 1):
        r = r * u + k * c[k]
    return r


def _horner(c, u):
    """c[0] + c[1] u + ... (any degree)."""
    r = c[-1]
    for ci in reversed(c[:-1]):
        r = r * u + ci
    return r


def _d2poly(c, u):
    r = 20.0 * c[5]
    for k in (4, 3, 2):
        r = r * u + k * (k - 1) * c[k]
    return r


def _segment_onehot(x, starts):
    """0/1 indicators of the segment containing x (the last one whose start is <= x; the first
    one below all starts): s_j = (x >= start_j) falls with j, so s_j - s_(j+1) is 1 once."""
    s = [1.0 * (x >= start) for start in starts[1:]]
    if not s:
        return [1.0]
    return [1.0 - s[0]] + [s[j - 1] - s[j] for j in range(1, len(s))] + [s[-1]]


def _select(x, starts, coefficient_sets):
    """Coefficients of the segment containing x (see :func:`_segment_onehot`), each as
    sum_j indicator_j c_j: exact, and cheaper in CasADi than a chain of if_else."""
    onehot = _segment_onehot(x, starts)
    return [_pick(onehot, [c[i] for c in coefficient_sets]) for i in range(len(coefficient_sets[0]))]


def held_for_derivatives(u):
    """u in [0, 1] rounded down to a multiple of 2^-52 (so within 2.2e-16 of u): for the next
    Newton step the same starting point, for CasADi's automatic differentiation a constant
    (floor has derivative 0). A stop-gradient for SX: the free Newton steps after it carry the
    derivatives of the solution (the implicit-function theorem at convergence, see the module
    docstring), and no derivative is propagated through the iterations before it."""
    return op.floor(u * 2.0 ** 52) * 2.0 ** -52


def _newton_solve(residual, target):
    """u in [0, 1] with residual(u, target) = (value, slope), value increasing in u: bisection
    then bracketed then free Newton steps (fixed counts, see the module docstring)."""
    # bisection on dyadic brackets [lo, lo + 2^-i]: lo moves up by the half width when the
    # residual at the midpoint is negative (exact arithmetic, no if_else)
    lo = 0.0
    for i in range(1, N_BISECTION + 1):
        half = 0.5 ** i
        below = residual(lo + half, target)[0] < 0.0
        lo = lo + half * below
    hi = lo + 0.5 ** N_BISECTION
    u = lo + 0.5 ** (N_BISECTION + 1)
    for _ in range(N_BRACKETED_NEWTON):
        r, dr = residual(u, target)
        u = op.fmin(op.fmax(u - r / dr, lo), hi)
    u = held_for_derivatives(u)
    for _ in range(N_FREE_NEWTON):
        r, dr = residual(u, target)
        u = u - r / dr
    return u


def _as_output(x, y):
    if op.is_symbolic(y) or np.ndim(y) > 0 or np.ndim(x) > 0:
        return y
    return float(y)


def _combine(k, a, beta, b, t=None):
    """k a + beta b (- t) for constants a, b, leaving out zero terms and unit factors."""
    terms = [w if c == 1.0 else w * c for w, c in ((k, a), (beta, b)) if c != 0.0]
    r = terms[0] if terms else 0.0
    for term in terms[1:]:
        r = r + term
    return r if t is None else r - t


def _pick(onehot, values):
    """sum_j onehot[j] values[j] for constants values[j], exactly one indicator being 1 and the
    others 0: the chosen value exactly (0 v and 1 v are exact), zero terms left out."""
    if all(v == values[0] for v in values):
        return values[0]
    terms = [e if v == 1.0 else e * v for e, v in zip(onehot, values) if v != 0.0]
    r = terms[0]
    for term in terms[1:]:
        r = r + term
    return r


@dataclass(frozen=True)
class QuinticBezierCurve:
    """OpenSim's SmoothSegmentedFunction: quintic Bezier segments on [x_min, x_max], straight
    lines outside.

    x_points, y_points: control points, shape (n_segments, 6); segment i runs from
    x_points[i][0] to x_points[i][5] with x increasing in u. y_at_min, slope_at_min, y_at_max,
    slope_at_max: the lines used below x_min and above x_max.
    """

    x_points: tuple
    y_points: tuple
    x_min: float
    x_max: float
    y_at_min: float
    y_at_max: float
    slope_at_min: float
    slope_at_max: float

    def __post_init__(self):
        for i, seg in enumerate(self.x_points):
            step = abs(seg[5] - seg[0])
            if i > 0 and abs(seg[1] - seg[0]) <= 1e-12 * step:
                raise ValueError(f"segment {i} of the Bezier curve has dx/du = 0 at its start")
            if abs(seg[5] - seg[4]) <= 1e-12 * step:
                raise ValueError(f"segment {i} of the Bezier curve has dx/du = 0 at its end")

    # -- derived, per instance ------------------------------------------------------------
    @cached_property
    def _cx(self):
        return tuple(_power_coefficients(p) for p in self.x_points)

    @cached_property
    def _cy(self):
        return tuple(_power_coefficients(p) for p in self.y_points)

    @cached_property
    def _starts(self):
        return tuple(p[0] for p in self.x_points)

    @cached_property
    def _flat_start(self):
        """True when the first segment's x(u) leaves x_min with zero slope (x - x0 ~ u^3)."""
        seg = self.x_points[0]
        return abs(seg[1] - seg[0]) <= 1e-12 * abs(seg[5] - seg[0])

    # -- evaluation -----------------------------------------------------------------------
    def _u(self, xc):
        """(u, x-coefficients, y-coefficients) of the point of the Bezier chain at xc (in the domain)."""
        n = len(self.x_points)
        if not self._flat_start:
            cx = _select(xc, self._starts, self._cx)
            cy = _select(xc, self._starts, self._cy)
            u = _newton_solve(lambda u, t: (_rise(cx, u) - t, _dpoly(cx, u)), xc - cx[0])
            return u, cx, cy
        # First segment: x - x0 = u^3 G(u) with G quadratic and > 0; solve u G^(1/3) = (x - x0)^(1/3)
        p = self.x_points[0]
        d3, d4, d5 = p[3] - p[0], p[4] - p[0], p[5] - p[0]
        g = (10.0 * d3, -20.0 * d3 + 5.0 * d4, 10.0 * d3 - 5.0 * d4 + d5)
        t = xc - p[0]
        r = op.where(t > _TINY, t, _TINY) ** (1.0 / 3.0)

        def flat_residual(u, r):
            G = g[0] + u * (g[1] + u * g[2])
            dG = g[1] + 2.0 * g[2] * u
            G13 = G ** (1.0 / 3.0)
            return u * G13 - r, G13 + u * dG / (3.0 * G13 * G13)

        u_first = _newton_solve(flat_residual, r)
        if n == 1:
            return u_first, list(self._cx[0]), list(self._cy[0])
        # Remaining segments: target moved into them when x is in the first one
        second = self._starts[1]
        in_first = xc < second
        xr = op.where(in_first, second, xc)
        cx = _select(xr, self._starts[1:], self._cx[1:])
        cy = _select(xr, self._starts[1:], self._cy[1:])
        u_rest = _newton_solve(lambda u, t: (_rise(cx, u) - t, _dpoly(cx, u)), xr - cx[0])
        u = op.where(in_first, u_first, u_rest)
        cx = [op.where(in_first, a, b) for a, b in zip(self._cx[0], cx)]
        cy = [op.where(in_first, a, b) for a, b in zip(self._cy[0], cy)]
        return u, cx, cy

    def _clamped(self, x):
        return op.where(x < self.x_min, self.x_min, op.where(x > self.x_max, self.x_max, x))

    def _extrapolate(self, x, inside, below_value, above_value):
        return op.where(x < self.x_min, below_value, op.where(x > self.x_max, above_value, inside))

    def value(self, x):
        """y(x): the Bezier chain on [x_min, x_max], OpenSim's straight lines outside."""
        u, _, cy = self._u(self._clamped(x))
        y = self._extrapolate(x, _poly(cy, u), self.y_at_min + self.slope_at_min * (x - self.x_min),
                              self.y_at_max + self.slope_at_max * (x - self.x_max))
        return _as_output(x, y)

    def derivative(self, x):
        """dy/dx = (dy/du) / (dx/du); the end slopes outside the domain."""
        u, cx, cy = self._u(self._clamped(x))
        inside = _dpoly(cy, u) / _dpoly(cx, u)
        return _as_output(x, self._extrapolate(x, inside, self.slope_at_min + 0.0 * x,
                                               self.slope_at_max + 0.0 * x))

    def second_derivative(self, x):
        """d2y/dx2 = (y'' x' - y' x'') / x'^3 (u-derivatives); 0 outside the domain."""
        u, cx, cy = self._u(self._clamped(x))
        dx, dy = _dpoly(cx, u), _dpoly(cy, u)
        inside = (_d2poly(cy, u) * dx - dy * _d2poly(cx, u)) / dx ** 3
        return _as_output(x, self._extrapolate(x, inside, 0.0 * x, 0.0 * x))

    def solve_damped(self, k, beta, target):
        """(x, y(x)) with k y(x) + beta x = target, for k >= 0 and beta > 0, on a curve whose
        y does not decrease with x (so the left side rises with slope >= beta: one root).

        Solved in the Bezier parameter (module docstring, "Damped fiber velocity"): the residual
        g = k y + beta x - target at the segment joints picks the line below x_min, the line
        above x_max (both in closed form) or one segment, where the quintic
        h(u) = k y(u) + beta x(u) - target is solved from the chord's root by
        ``N_DAMPED_HALLEY`` Halley steps kept in [0, 1] and ``N_DAMPED_FREE_NEWTON`` free
        Newton steps. Branch-free: floats, numpy arrays and CasADi symbols.
        """
        n = len(self.x_points)
        joints_x = [p[0] for p in self.x_points] + [self.x_points[-1][5]]
        joints_y = [p[0] for p in self.y_points] + [self.y_points[-1][5]]
        g = [_combine(k, y, beta, x, target) for x, y in zip(joints_x, joints_y)]
        # One-hot segment indicators: segment j holds the root when g_j <= 0 < g_{j+1}
        s = [1.0 * (gj <= 0.0) for gj in g[1:n]]
        onehot = [1.0 - s[0]] + [s[j - 1] - s[j] for j in range(1, n - 1)] + [s[-1]] if n > 1 else [1.0]
        cx = [_pick(onehot, [c[i] for c in self._cx]) for i in range(6)]
        cy = [_pick(onehot, [c[i] for c in self._cy]) for i in range(6)]
        # h(u) = h0 + h1 u + ... + h5 u^5, h0 = h(0) <= 0 < h(1) in the segment of the root
        h = [k * cy[0] + beta * cx[0] - target] + [k * cy[i] + beta * cx[i] for i in range(1, 6)]
        dh = [h[1]] + [i * h[i] for i in range(2, 6)]
        d2h = [2.0 * h[2]] + [i * (i - 1) * h[i] for i in range(3, 6)]
        h_end = h[0] + h[1] + h[2] + h[3] + h[4] + h[5]
        u = op.fmin(op.fmax(h[0] / (h[0] - h_end), 0.0), 1.0)
        for _ in range(N_DAMPED_HALLEY):
            r, dr, d2r = _horner(h, u), _horner(dh, u), _horner(d2h, u)
            # Halley: u - r r' / (r'^2 - r r''/2), the denominator kept >= r'^2/2 (step <= 2 x Newton)
            dr2 = dr * dr
            u = op.fmin(op.fmax(u - r * dr / op.fmax(dr2 - 0.5 * r * d2r, 0.5 * dr2), 0.0), 1.0)
        u = held_for_derivatives(u)
        for _ in range(N_DAMPED_FREE_NEWTON):
            u = u - _horner(h, u) / _horner(dh, u)
        x, y = _poly(cx, u), _poly(cy, u)
        # The lines outside [x_min, x_max]: k (y_end + s (x - x_end)) + beta x = target
        below, above = g[0] > 0.0, g[n] < 0.0
        s0, s1 = self.slope_at_min, self.slope_at_max
        x_below = self.x_min - g[0] / _combine(k, s0, beta, 1.0)
        x_above = self.x_max - g[n] / _combine(k, s1, beta, 1.0)
        y_below = self.y_at_min + s0 * (x_below - self.x_min) if s0 != 0.0 else self.y_at_min
        y_above = self.y_at_max + s1 * (x_above - self.x_max) if s1 != 0.0 else self.y_at_max
        x = op.where(below, x_below, op.where(above, x_above, x))
        y = op.where(below, y_below, op.where(above, y_above, y))
        if op.is_symbolic(x, y) or np.ndim(x) > 0:
            return x, y
        return float(x), float(y)

    def inverse(self, slope_at_min=None, slope_at_max=None):
        """The same chain read as x(y) (x and y control points swapped), as OpenSim builds an
        inverse curve: lines with slopes 1/slope outside (give a slope where that is 1/0)."""
        def invert(s, given, end):
            if given is not None:
                return float(given)
            if s == 0.0:
                raise ValueError(f"the curve has slope 0 at its {end}; give the inverse's slope there")
            return 1.0 / s
        return QuinticBezierCurve(self.y_points, self.x_points, self.y_at_min, self.y_at_max, self.x_min,
                                  self.x_max, invert(self.slope_at_min, slope_at_min, "start"),
                                  invert(self.slope_at_max, slope_at_max, "end"))


def _chain(corners, x_min, x_max, y_at_min, y_at_max, slope_at_min, slope_at_max):
    return QuinticBezierCurve(tuple(c[0] for c in corners), tuple(c[1] for c in corners), x_min, x_max,
                              y_at_min, y_at_max, slope_at_min, slope_at_max)


# ------------------------------------------------------------------------------------------
# The four curve builders (SmoothSegmentedFunctionFactory, OpenSim 4.6)
# ------------------------------------------------------------------------------------------

def active_force_length_curve(min_norm_active_fiber_length=MIN_NORM_ACTIVE_FIBER_LENGTH,
                              transition_norm_fiber_length=TRANSITION_NORM_FIBER_LENGTH,
                              max_norm_active_fiber_length=MAX_NORM_ACTIVE_FIBER_LENGTH,
                              shallow_ascending_slope=SHALLOW_ASCENDING_SLOPE,
                              minimum_value=ACTIVE_MINIMUM_VALUE, curviness=ACTIVE_CURVINESS):
    """createFiberActiveForceLengthCurve(x0, x1, x2 = 1, x3, ylow, dydx, curviness).

    Key points: (x0, ylow) slope 0; (x01, y01) halfway to the transition point, slope
    1.25 (y1 - 0)/(x1 - x0); (x1s, y1s) halfway from the transition to 0.95 with the shallow
    slope; (1, 1) slope 0; (x23, 0.5) halfway between 1.05 and x3, slope -1/(x3 - 0.05 - 1.05);
    (x3, ylow) slope 0. y1 = 1 - dydx (0.95 - x1). Five corners; constant ylow outside.
    """
    x0, x1, x2, x3 = min_norm_active_fiber_length, transition_norm_fiber_length, 1.0, max_norm_active_fiber_length
    ylow, dydx = minimum_value, shallow_ascending_slope
    name = "active force-length"
    if not x0 >= 0.0:
        _fail("min_norm_active_fiber_length", ">= 0", x0)
    if not x1 > x0 + ROOT_EPS:
        _fail("transition_norm_fiber_length", f"> min_norm_active_fiber_length ({x0})", x1)
    if not x2 > x1 + ROOT_EPS:
        _fail("transition_norm_fiber_length", "< 1", x1)
    if not x3 > x2 + ROOT_EPS:
        _fail("max_norm_active_fiber_length", "> 1", x3)
    if not ylow >= 0.0:
        _fail("active_minimum_value", ">= 0", ylow)
    if not 0.0 <= dydx < (1.0 - ylow) / (x2 - x1):
        _fail("shallow_ascending_slope", f"in [0, {(1.0 - ylow) / (x2 - x1)})", dydx)
    if not 0.0 <= curviness <= 1.0:
        _fail("active curviness", "in [0, 1]", curviness)
    c = scale_curviness(curviness)
    x_delta = 0.05 * x2
    xs = x2 - x_delta
    y0 = 0.0
    y1 = 1.0 - dydx * (xs - x1)
    dydx01 = 1.25 * (y1 - y0) / (x1 - x0)
    x01, y01 = x0 + 0.5 * (x1 - x0), y0 + 0.5 * (y1 - y0)
    x1s, y1s = x1 + 0.5 * (xs - x1), y1 + 0.5 * (1.0 - y1)
    y2, y3 = 1.0, 0.0
    x23, y23 = (x2 + x_delta) + 0.5 * (x3 - (x2 + x_delta)), y2 + 0.5 * (y3 - y2)
    dydx23 = (y3 - y2) / ((x3 - x_delta) - (x2 + x_delta))
    corners = (corner_control_points(x0, ylow, 0.0, x01, y01, dydx01, c, name),
               corner_control_points(x01, y01, dydx01, x1s, y1s, dydx, c, name),
               corner_control_points(x1s, y1s, dydx, x2, y2, 0.0, c, name),
               corner_control_points(x2, y2, 0.0, x23, y23, dydx23, c, name),
               corner_control_points(x23, y23, dydx23, x3, ylow, 0.0, c, name))
    return _chain(corners, x0, x3, ylow, ylow, 0.0, 0.0)


def _force_velocity_corners(f_max_eccentric, slope_conc_vmax, slope_conc_near, slope_iso, slope_ecc_vmax,
                            slope_ecc_near, curviness_conc, curviness_ecc):
    name = "force-velocity"
    c_conc, c_ecc = scale_curviness(curviness_conc), scale_curviness(curviness_ecc)
    x_conc, y_conc = -1.0, 0.0
    x_near_conc = -0.9
    y_near_conc = y_conc + 0.5 * slope_conc_near * (x_near_conc - x_conc) + 0.5 * slope_conc_vmax * (x_near_conc - x_conc)
    x_iso, y_iso = 0.0, 1.0
    x_ecc, y_ecc = 1.0, f_max_eccentric
    x_near_ecc = 0.9
    y_near_ecc = y_ecc + 0.5 * slope_ecc_near * (x_near_ecc - x_ecc) + 0.5 * slope_ecc_vmax * (x_near_ecc - x_ecc)
    return (corner_control_points(x_conc, y_conc, slope_conc_vmax, x_near_conc, y_near_conc, slope_conc_near, c_conc, name),
            corner_control_points(x_near_conc, y_near_conc, slope_conc_near, x_iso, y_iso, slope_iso, c_conc, name),
            corner_control_points(x_iso, y_iso, slope_iso, x_near_ecc, y_near_ecc, slope_ecc_near, c_ecc, name),
            corner_control_points(x_near_ecc, y_near_ecc, slope_ecc_near, x_ecc, y_ecc, slope_ecc_vmax, c_ecc, name))


def _check_force_velocity(f_max, s_cv, s_cn, s_iso, s_ev, s_en, c_c, c_e, inverse):
    low = SIGNIFICANT_REAL if inverse else 0.0
    what = "inverse " if inverse else ""
    if not f_max > 1.0:
        _fail("max_eccentric_velocity_force_multiplier", "> 1", f_max)
    if not (s_cv > low if inverse else s_cv >= 0.0) or not s_cv < 1.0:
        _fail(f"{what}concentric_slope_at_vmax", f"in {'(' if inverse else '['}{low:g}, 1)", s_cv)
    if not (s_cv < s_cn <= 1.0) or (inverse and not s_cn < 1.0):
        _fail("concentric_slope_near_vmax", f"in ({s_cv}, 1{')' if inverse else ']'}", s_cn)
    if not s_iso > 1.0:
        _fail("isometric_slope", "> 1", s_iso)
    if not (s_ev > low if inverse else s_ev >= 0.0) or not s_ev < f_max - 1.0:
        _fail(f"{what}eccentric_slope_at_vmax", f"in {'(' if inverse else '['}{low:g}, {f_max - 1.0})", s_ev)
    if not s_ev <= s_en < f_max - 1.0:
        _fail("eccentric_slope_near_vmax", f"in [{s_ev}, {f_max - 1.0})", s_en)
    if not 0.0 <= c_c <= 1.0:
        _fail("concentric_curviness", "in [0, 1]", c_c)
    if not 0.0 <= c_e <= 1.0:
        _fail("eccentric_curviness", "in [0, 1]", c_e)


def force_velocity_curve(concentric_slope_at_vmax=CONCENTRIC_SLOPE_AT_VMAX,
                         concentric_slope_near_vmax=CONCENTRIC_SLOPE_NEAR_VMAX,
                         isometric_slope=ISOMETRIC_SLOPE,
                         eccentric_slope_at_vmax=ECCENTRIC_SLOPE_AT_VMAX,
                         eccentric_slope_near_vmax=ECCENTRIC_SLOPE_NEAR_VMAX,
                         max_eccentric_velocity_force_multiplier=MAX_ECCENTRIC_VELOCITY_FORCE_MULTIPLIER,
                         concentric_curviness=CONCENTRIC_CURVINESS, eccentric_curviness=ECCENTRIC_CURVINESS):
    """createFiberForceVelocityCurve: corners through (-1, 0), (-0.9, y_nc), (0, 1), (0.9, y_ne),
    (1, f_max) with y_nc = 0.05 (s_near + s_vmax) and y_ne = f_max - 0.05 (s_near + s_vmax)
    (the mean of the two slopes over the last 0.1); lines with the vmax slopes outside [-1, 1]."""
    args = (max_eccentric_velocity_force_multiplier, concentric_slope_at_vmax, concentric_slope_near_vmax,
            isometric_slope, eccentric_slope_at_vmax, eccentric_slope_near_vmax, concentric_curviness,
            eccentric_curviness)
    _check_force_velocity(*args, inverse=False)
    return _chain(_force_velocity_corners(*args), -1.0, 1.0, 0.0, max_eccentric_velocity_force_multiplier,
                  concentric_slope_at_vmax, eccentric_slope_at_vmax)


def force_velocity_inverse_curve(concentric_slope_at_vmax, concentric_slope_near_vmax=CONCENTRIC_SLOPE_NEAR_VMAX,
                                 isometric_slope=ISOMETRIC_SLOPE, eccentric_slope_at_vmax=None,
                                 eccentric_slope_near_vmax=ECCENTRIC_SLOPE_NEAR_VMAX,
                                 max_eccentric_velocity_force_multiplier=MAX_ECCENTRIC_VELOCITY_FORCE_MULTIPLIER,
                                 concentric_curviness=CONCENTRIC_CURVINESS, eccentric_curviness=ECCENTRIC_CURVINESS):
    """createFiberForceVelocityInverseCurve: the force-velocity corners of these parameters with
    x and y swapped; domain f in [0, f_max], lines with slopes 1/s_vmax outside. The slopes at
    vmax must be > 0 (the muscle passes 0.5 x the near slopes)."""
    args = (max_eccentric_velocity_force_multiplier, concentric_slope_at_vmax, concentric_slope_near_vmax,
            isometric_slope, eccentric_slope_at_vmax, eccentric_slope_near_vmax, concentric_curviness,
            eccentric_curviness)
    _check_force_velocity(*args, inverse=True)
    forward = _chain(_force_velocity_corners(*args), -1.0, 1.0, 0.0, max_eccentric_velocity_force_multiplier,
                     concentric_slope_at_vmax, eccentric_slope_at_vmax)
    return forward.inverse()


def fiber_force_length_curve(strain_at_zero_force=PASSIVE_STRAIN_AT_ZERO_FORCE,
                             strain_at_one_norm_force=PASSIVE_STRAIN_AT_ONE_NORM_FORCE,
                             stiffness_at_low_force=None, stiffness_at_one_norm_force=None, curviness=None):
    """createFiberForceLengthCurve(e0, e1, k_low, k_iso, curviness). The optional three are
    OpenSim's 'fitted' values when all are None: k_iso = 2/(e1 - e0), k_low = 0.2, curviness 0.75.

    Corners: (1 + e0, 0) slope 0 -> (x_low, y_low) slope k_low -> (1 + e1, 1) slope k_iso, with
    x_low = 1 + e0 + d, d = min(0.1/k_iso, 0.1 (e1 - e0)), y_low = k_low d / 2. Zero below
    1 + e0, line of slope k_iso above 1 + e1.
    """
    e0, e1 = strain_at_zero_force, strain_at_one_norm_force
    k_low, k_iso, curv = _optional_triple(
        ("passive_stiffness_at_low_force", "passive_stiffness_at_one_norm_force", "passive_curviness"),
        (stiffness_at_low_force, stiffness_at_one_norm_force, curviness), (0.2, 2.0 / (e1 - e0) if e1 != e0 else math.inf, 0.75))
    if not e1 > e0:
        _fail("passive_strain_at_one_norm_force", f"> passive_strain_at_zero_force ({e0})", e1)
    if not k_iso > 1.0 / (e1 - e0):
        _fail("passive_stiffness_at_one_norm_force", f"> 1/(e1 - e0) = {1.0 / (e1 - e0)}", k_iso)
    if not 0.0 < k_low < 1.0 / (e1 - e0):
        _fail("passive_stiffness_at_low_force", f"in (0, {1.0 / (e1 - e0)})", k_low)
    if not 0.0 <= curv <= 1.0:
        _fail("passive_curviness", "in [0, 1]", curv)
    c = scale_curviness(curv)
    x_zero, x_iso = 1.0 + e0, 1.0 + e1
    dx = min(0.1 * (1.0 / k_iso), 0.1 * (x_iso - x_zero))
    x_low = x_zero + dx
    x_foot = x_zero + 0.5 * (x_low - x_zero)
    y_low = 0.0 + k_low * (x_low - x_foot)
    name = "fiber force-length"
    corners = (corner_control_points(x_zero, 0.0, 0.0, x_low, y_low, k_low, c, name),
               corner_control_points(x_low, y_low, k_low, x_iso, 1.0, k_iso, c, name))
    return _chain(corners, x_zero, x_iso, 0.0, 1.0, 0.0, k_iso)


def tendon_force_length_curve(strain_at_one_norm_force=TENDON_STRAIN_AT_ONE_NORM_FORCE,
                              stiffness_at_one_norm_force=None, norm_force_at_toe_end=None, curviness=None):
    """createTendonForceLengthCurve(e_iso, k_iso, f_toe, curviness). The optional three are
    OpenSim's values when all are None: k_iso = 1.375/e_iso, f_toe = 2/3, curviness 0.5.

    The linear part is the line through (1 + e_iso, 1) with slope k_iso; the toe ends on it at
    f_toe, x_toe = 1 + e_iso - (1 - f_toe)/k_iso. Corners: (1, 0) slope 0 -> (x_ctrl, y_ctrl)
    -> (x_toe, f_toe) slope k_iso, where x_ctrl is halfway between x_foot = 1 + (x_toe - 1)/10
    and the line's point at f_toe/2, on the chord of slope k_mid from (x_foot, 0) to that point.
    Zero below 1, the line above x_toe.
    """
    e_iso = strain_at_one_norm_force
    if not e_iso > 0.0:
        _fail("tendon_strain_at_one_norm_force", "> 0", e_iso)
    k_iso, f_toe, curv = _optional_triple(
        ("tendon_stiffness_at_one_norm_force", "tendon_norm_force_at_toe_end", "tendon_curviness"),
        (stiffness_at_one_norm_force, norm_force_at_toe_end, curviness), (1.375 / e_iso, 2.0 / 3.0, 0.5))
    if not 0.0 < f_toe < 1.0:
        _fail("tendon_norm_force_at_toe_end", "in (0, 1)", f_toe)
    if not k_iso > 1.0 / e_iso:
        _fail("tendon_stiffness_at_one_norm_force", f"> 1/strain = {1.0 / e_iso}", k_iso)
    if not 0.0 <= curv <= 1.0:
        _fail("tendon_curviness", "in [0, 1]", curv)
    c = scale_curviness(curv)
    x0, y0 = 1.0, 0.0
    x_iso, y_iso = 1.0 + e_iso, 1.0
    y_toe = f_toe
    x_toe = (y_toe - 1.0) / k_iso + x_iso
    x_foot, y_foot = 1.0 + (x_toe - 1.0) / 10.0, 0.0
    y_toe_mid = 0.5 * y_toe
    x_toe_mid = (y_toe_mid - y_iso) / k_iso + x_iso
    k_mid = (y_toe_mid - y_foot) / (x_toe_mid - x_foot)
    x_ctrl = x_foot + 0.5 * (x_toe_mid - x_foot)
    y_ctrl = y_foot + k_mid * (x_ctrl - x_foot)
    name = "tendon force-length"
    corners = (corner_control_points(x0, y0, 0.0, x_ctrl, y_ctrl, k_mid, c, name),
               corner_control_points(x_ctrl, y_ctrl, k_mid, x_toe, y_toe, k_iso, c, name))
    return _chain(corners, x0, x_toe, y0, y_toe, 0.0, k_iso)


def _optional_triple(names, values, defaults):
    """OpenSim's rule for the optional curve properties: all given or all left empty."""
    given = [v is not None for v in values]
    if all(given):
        return tuple(float(v) for v in values)
    if not any(given):
        return defaults
    missing = [n for n, g in zip(names, given) if not g]
    _fail(", ".join(missing), f"given together with {', '.join(n for n, g in zip(names, given) if g)} "
          "(OpenSim: all or none)", None)


# ------------------------------------------------------------------------------------------
# The curve set
# ------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Millard2012Curves:
    """The Millard 2012 curve set (OpenSim 4.6 Millard2012EquilibriumMuscle curve classes).

    All parameters dimensionless; defaults are OpenSim's class defaults except
    ``active_minimum_value`` (0 here, 0.1 in OpenSim's class; a damped muscle forces 0).

    Active force-length (``ActiveForceLengthCurve``): ``min_norm_active_fiber_length`` 0.4441
    (> 0, where f_L reaches its minimum), ``transition_norm_fiber_length`` 0.73 (end of the
    shallow ascending limb, < 1), ``max_norm_active_fiber_length`` 1.8123 (> 1),
    ``shallow_ascending_slope`` 0.8616 (in [0, (1 - min)/(1 - transition))),
    ``active_minimum_value`` 0 (>= 0, f_L outside the active range).

    Force-velocity (``ForceVelocityCurve``): ``concentric_slope_at_vmax`` 0 (slope at v~ = -1),
    ``concentric_slope_near_vmax`` 0.25 (at v~ = -0.9), ``isometric_slope`` 5 (at 0, > 1),
    ``eccentric_slope_at_vmax`` 0 (at 1), ``eccentric_slope_near_vmax`` 0.15 (at 0.9),
    ``max_eccentric_velocity_force_multiplier`` 1.4 (f_V(1), > 1), ``concentric_curviness`` 0.6,
    ``eccentric_curviness`` 0.9 (in [0, 1]). The inverse uses the same values with the slopes
    at vmax replaced by 0.5 x the near slopes, as the muscle does.

    Fiber force-length (``FiberForceLengthCurve``): ``passive_strain_at_zero_force`` 0,
    ``passive_strain_at_one_norm_force`` 0.7; ``passive_stiffness_at_low_force`` (0.2),
    ``passive_stiffness_at_one_norm_force`` (2/(e1 - e0) = 2/0.7), ``passive_curviness`` (0.75):
    None = OpenSim's fitted values; give all three or none.

    Tendon force-length (``TendonForceLengthCurve``): ``tendon_strain_at_one_norm_force`` 0.049;
    ``tendon_stiffness_at_one_norm_force`` (1.375/0.049), ``tendon_norm_force_at_toe_end`` (2/3),
    ``tendon_curviness`` (0.5): None = OpenSim's values; all three or none.

    >>> c = Millard2012Curves()
    >>> round(c.active_force_length(1.0), 12), round(c.force_velocity(0.0), 12)
    (1.0, 1.0)
    >>> round(c.tendon_force_length(1.049), 12), c.tendon_force_length(1.0)
    (1.0, 0.0)
    """

    min_norm_active_fiber_length: float = MIN_NORM_ACTIVE_FIBER_LENGTH
    transition_norm_fiber_length: float = TRANSITION_NORM_FIBER_LENGTH
    max_norm_active_fiber_length: float = MAX_NORM_ACTIVE_FIBER_LENGTH
    shallow_ascending_slope: float = SHALLOW_ASCENDING_SLOPE
    active_minimum_value: float = ACTIVE_MINIMUM_VALUE
    concentric_slope_at_vmax: float = CONCENTRIC_SLOPE_AT_VMAX
    concentric_slope_near_vmax: float = CONCENTRIC_SLOPE_NEAR_VMAX
    isometric_slope: float = ISOMETRIC_SLOPE
    eccentric_slope_at_vmax: float = ECCENTRIC_SLOPE_AT_VMAX
    eccentric_slope_near_vmax: float = ECCENTRIC_SLOPE_NEAR_VMAX
    max_eccentric_velocity_force_multiplier: float = MAX_ECCENTRIC_VELOCITY_FORCE_MULTIPLIER
    concentric_curviness: float = CONCENTRIC_CURVINESS
    eccentric_curviness: float = ECCENTRIC_CURVINESS
    passive_strain_at_zero_force: float = PASSIVE_STRAIN_AT_ZERO_FORCE
    passive_strain_at_one_norm_force: float = PASSIVE_STRAIN_AT_ONE_NORM_FORCE
    passive_stiffness_at_low_force: float | None = None
    passive_stiffness_at_one_norm_force: float | None = None
    passive_curviness: float | None = None
    tendon_strain_at_one_norm_force: float = TENDON_STRAIN_AT_ONE_NORM_FORCE
    tendon_stiffness_at_one_norm_force: float | None = None
    tendon_norm_force_at_toe_end: float | None = None
    tendon_curviness: float | None = None

    name = "millard2012"

    def __post_init__(self):
        if not (self.concentric_slope_near_vmax >= ROOT_EPS and self.eccentric_slope_near_vmax >= ROOT_EPS):
            _fail("concentric_slope_near_vmax and eccentric_slope_near_vmax", f">= {ROOT_EPS:.3g} (OpenSim's muscle rule)",
                  (self.concentric_slope_near_vmax, self.eccentric_slope_near_vmax))
        # Build (and so validate) every curve now
        for curve in ("active_curve", "force_velocity_curve", "force_velocity_inverse_curve", "passive_curve",
                      "tendon_curve"):
            getattr(self, curve)

    # -- the Bezier chains (built once per instance from its own fields) -------------------
    @cached_property
    def active_curve(self) -> QuinticBezierCurve:
        return active_force_length_curve(self.min_norm_active_fiber_length, self.transition_norm_fiber_length,
                                         self.max_norm_active_fiber_length, self.shallow_ascending_slope,
                                         self.active_minimum_value)

    def _fv_args(self, slope_conc_vmax, slope_ecc_vmax):
        return (slope_conc_vmax, self.concentric_slope_near_vmax, self.isometric_slope, slope_ecc_vmax,
                self.eccentric_slope_near_vmax, self.max_eccentric_velocity_force_multiplier,
                self.concentric_curviness, self.eccentric_curviness)

    @cached_property
    def force_velocity_curve(self) -> QuinticBezierCurve:
        return force_velocity_curve(*self._fv_args(self.concentric_slope_at_vmax, self.eccentric_slope_at_vmax))

    @cached_property
    def force_velocity_inverse_curve(self) -> QuinticBezierCurve:
        """The muscle's ForceVelocityInverseCurve: end slopes 0.5 x the near-vmax slopes."""
        k = FV_INVERSE_END_SLOPE_FRACTION
        return force_velocity_inverse_curve(*self._fv_args(k * self.concentric_slope_near_vmax,
                                                           k * self.eccentric_slope_near_vmax))

    @cached_property
    def passive_curve(self) -> QuinticBezierCurve:
        return fiber_force_length_curve(self.passive_strain_at_zero_force, self.passive_strain_at_one_norm_force,
                                        self.passive_stiffness_at_low_force, self.passive_stiffness_at_one_norm_force,
                                        self.passive_curviness)

    @cached_property
    def tendon_curve(self) -> QuinticBezierCurve:
        return tendon_force_length_curve(self.tendon_strain_at_one_norm_force, self.tendon_stiffness_at_one_norm_force,
                                         self.tendon_norm_force_at_toe_end, self.tendon_curviness)

    @cached_property
    def _tendon_inverse_curve(self) -> QuinticBezierCurve:
        # slack length for f_T <= 0: the inverse's slope below 0 is taken as 0 (not 1/0)
        return self.tendon_curve.inverse(slope_at_min=0.0)

    # -- CurveSet protocol -----------------------------------------------------------------
    def active_force_length(self, l_M_tilde):
        """f_L(l_M~); = active_minimum_value outside [min, max] active length."""
        return self.active_curve.value(l_M_tilde)

    def active_force_length_derivative(self, l_M_tilde):
        return self.active_curve.derivative(l_M_tilde)

    def passive_force_length(self, l_M_tilde):
        """f_PE(l_M~); 0 up to 1 + strain_at_zero_force, f_PE(1.7) = 1, linear beyond."""
        return self.passive_curve.value(l_M_tilde)

    def passive_force_length_derivative(self, l_M_tilde):
        return self.passive_curve.derivative(l_M_tilde)

    def force_velocity(self, v_M_tilde):
        """f_V(v~); f_V(-1) = 0, f_V(0) = 1, f_V(1) = max_eccentric_velocity_force_multiplier."""
        return self.force_velocity_curve.value(v_M_tilde)

    def force_velocity_derivative(self, v_M_tilde):
        return self.force_velocity_curve.derivative(v_M_tilde)

    def force_velocity_inverse(self, f_v):
        """v~ from the muscle's ForceVelocityInverseCurve (see the module docstring: exact inverse
        only of a force-velocity curve whose slopes at vmax are 0.5 x the near slopes)."""
        return self.force_velocity_inverse_curve.value(f_v)

    def force_velocity_inverse_derivative(self, f_v):
        return self.force_velocity_inverse_curve.derivative(f_v)

    def tendon_force_length(self, l_T_tilde):
        """f_T(l_T~), l_T~ = l_T / l_T_slack; 0 when slack, f_T(1 + strain_at_one_norm_force) = 1."""
        return self.tendon_curve.value(l_T_tilde)

    def tendon_force_length_inverse(self, f_T):
        """l_T~ with f_T(l_T~) = f_T; 1 (slack length) for f_T <= 0."""
        return self._tendon_inverse_curve.value(f_T)

    def tendon_stiffness(self, l_T_tilde):
        """d f_T / d l_T~ (0 when slack, tendon_stiffness_at_one_norm_force beyond the toe)."""
        return self.tendon_curve.derivative(l_T_tilde)

    def damped_fiber_velocity(self, k, beta, target):
        """(v~, f_V(v~)) solving the damped fiber's force balance k f_V(v~) + beta v~ = target,
        k = a f_L >= 0, beta = fiber damping > 0 (target = F_T~ / cos(alpha) - f_PE).

        Solved in the Bezier parameter of the force-velocity curve
        (:meth:`QuinticBezierCurve.solve_damped`, module docstring): v~ within 1e-12 x
        max(1, |v~|) of the exact root (typically 1e-14; OpenSim's Newton stops at a normalised
        residual of ~1e-10), about 430 CasADi SX instructions. Floats, arrays, CasADi symbols.
        """
        return self.force_velocity_curve.solve_damped(k, beta, target)

    def velocity_scale(self, activation):
        """Millard 2012: the maximum contraction velocity does not depend on activation."""
        return 1.0

    # -- OpenSim's per-mode parameter rules ------------------------------------------------
    def opensim_damped(self) -> "Millard2012Curves":
        """The curves a damped OpenSim muscle uses: active minimum 0, slopes at vmax 0."""
        return replace(self, active_minimum_value=min(self.active_minimum_value, 0.0),
                       concentric_slope_at_vmax=min(self.concentric_slope_at_vmax, 0.0),
                       eccentric_slope_at_vmax=min(self.eccentric_slope_at_vmax, 0.0))

    def opensim_undamped(self) -> "Millard2012Curves":
        """The curves an undamped elastic-tendon OpenSim muscle uses: active minimum >= 0.1,
        slopes at vmax >= 0.5 x near slopes (then force_velocity_inverse is its exact inverse)."""
        k = FV_INVERSE_END_SLOPE_FRACTION
        return replace(self, active_minimum_value=max(self.active_minimum_value, 0.1),
                       concentric_slope_at_vmax=max(self.concentric_slope_at_vmax, k * self.concentric_slope_near_vmax),
                       eccentric_slope_at_vmax=max(self.eccentric_slope_at_vmax, k * self.eccentric_slope_near_vmax))

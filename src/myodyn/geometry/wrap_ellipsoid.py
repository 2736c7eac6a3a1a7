"""Wrapping of muscle paths over ellipsoids, as OpenSim 4.6's ``WrapEllipsoid`` (method ``hybrid``).

OpenSim's algorithm (Peter Loan / Frans van der Helm, ``WrapEllipsoid.cpp``) is iterative and
has many discrete steps. :func:`wrap_ellipsoid` reproduces it step by step, branch-free
(``op.where``), with every loop run to a fixed count in which an iterate freezes as soon as
OpenSim's loop would have stopped, so the same code gives OpenSim's numbers on floats and
builds in CasADi SX. All of it runs in coordinates scaled by ``factor = 3 / (a + b + c)`` (the
semi-axes ``a, b, c``; centre m = 0):

1. **Aborts** (no wrap, straight line): P1 or P2 inside, ``(x/a)^2 + (y/b)^2 + (z/c)^2 - 1 < -1e-4``;
   the unit vectors P1/|P1| and P2/|P2| almost equal, ``|u1 . u2 - 1| < 1e-4``; the line P1 P2
   misses the ellipsoid (discriminant < 0) or either intersection parameter is outside (0, 1)
   (the segment must cross the surface twice). Otherwise the wrap is ``mandatoryWrap``: the
   quadrant never turns a wrap off, it only chooses the side.
2. **c1**, a point on the surface that fixes the wrapping plane through P1, P2 and c1. Between the
   intersection points s1 (parameter l1, nearer P1) and s2: "Frans" technique: the axis k along
   which the muscle line is most parallel (largest |unit(P1 - P2)|_k, first on ties), the chord
   point sv with coordinate k = 0 (chord parameter t_k) and its closest surface point in that
   coordinate plane (a 2D point-to-ellipse problem); "fan" technique: the mean direction from 298
   chord samples s1 + (i/300)(s2 - s1) to their closest surface points, added to the chord's
   midpoint and projected on the surface. mu = that largest component, faded towards 0.7073 when
   t_k is within 0.3 of the chord's ends (to 0.7073 outside [0, 1]); mu > 0.7073: Frans; mu < 0.9:
   fan, blended linearly between 0.7073 and 0.9 and the blend projected on the surface again.
3. **Quadrant** (only when not ``all``): if c1 lies on the inactive side (sign(v) = +1 for v >= 0)
   its coordinate is mirrored; the tangent-point iterations start from the mirrored c1, but when
   the fan took part (weight w = 1 for the pure fan, 1 - blend otherwise) the plane's c1 is the
   mirrored coordinate scaled by (1 - w), projected back on the surface.
4. **Tangent points**: plane normal vs = unit((P1 - P2) x (P1 - c1)), vs4 = -vs . c1; from c1, a
   damped Gauss-Newton / Levenberg-Marquardt search on (r, d) with the residuals
   [vs . r + vs4, sum (r_i/a_i)^2 - 1, n . r + d, n . P + d], n = 2 r / a^2 (r on the surface, in
   the plane, P on r's tangent plane), OpenSim's ``calcTangentPoint`` exactly: steps of 1/16 of
   dd (J J^T + alpha diag)^-1 (-J e), dd = 1 - pcos^100 when pcos = cos(P - r, P - m) > 0.1,
   alpha = 0.01 x4 on a failed step, /8 after; then a line search that doubles the step while
   the sum of squares does not increase and undoes the last one. Stops when the sum of squares
   is <= 1e-8 (residuals ~1e-4 in scaled units: OpenSim's tangent points lie ~1e-7 m off the
   surface in our references; we reproduce them, not the exact geometry) or after 50 iterations.
   A point within |p_e| < 1e-4 of the surface is its own tangent point.
5. **Surface path**: a polyline of N = min(floor(|r1 - r2| / 1 mm), 499) segments (the chord in
   metres, whatever the model's scale) from r1 to r2, its interior points cast from a0 (the
   point where the plane crosses the coordinate axis most normal to it) along rays at equal angle
   steps phi0 / N in the plane, phi0 = angle(r1 - a0, r2 - a0); the straight chord when
   |r1 - r2| < 1 mm. The length therefore jumps (1e-7 to 1e-6 m in our references) where N
   changes, as OpenSim's does, and the polygon is shorter than the surface curve (R theta^3 / 24 N^2
   on a sphere, ~1e-6 m).
   With a quadrant, when the first or last polyline segment turns back towards P1 or P2
   ((P1 - r1) . (w1 - r1) > 0 or (P2 - r2) . (w_{N-1} - r2) > 0, N >= 2) the path goes the far
   way round: angle steps -(2 pi - phi0) / N.

The wrapped length is |P1 - r1| + arc + |r2 - P2|. Fixed loop counts: the closest-point Newton
iterations 64 (OpenSim's own cap; |f| < 1e-9 freezes), the tangent-point search 50 outer
iterations (OpenSim's cap), 6 damping increases and 24 step doublings per iteration (OpenSim
allows 1000 each; :func:`ellipsoid_wrap_details` reports whether a capped loop was still
running: never in the reference sweeps). OpenSim's hybrid method does not use the previous
wrap's result, so the length is a function of the pose; ``midpoint`` and ``axial`` (history
dependent) are not reproduced.

On numbers a segment that does not wrap returns at once and the loops stop as soon as every iterate
is frozen (the fan's 298 closest points are one numpy vector). In CasADi the whole wrap is one
never-inlined call behind a ``Switch`` on "wraps", and inside every loop is a loop in the generated C,
not unrolled code, so each piece of code (and of its derivative) exists once per ellipsoid:

* a fixed-count iteration (:func:`_loop`, :func:`_repeat`) is one step Function, blocks of calls of it
  (or, for the small closest-point Newton steps, of its expressions: twice as fast) chained behind
  Switches, so a frozen iterate leaves the loop through one Switch (a Switch per block cost ~250
  instructions each); the closest-point Newton's first 8 iterations, and the tangent point's first
  damping and doubling passes, run unconditionally (a frozen state is a fixed point);
* the fan's 298 closest points are a ``Function.map`` (a C loop) summing the blades as it goes, behind a
  Switch on "the fan is used" (Frans' technique alone needs none of them), calling findClosestPoint's
  general branch directly with 12 unconditional Newton iterations and no Switch, unless a sample has a
  coordinate within 2e-13 of 0 or needs more iterations (then the whole fan again, with a branch Switch
  per sample and the 64 iterations);
* the surface polyline (up to 499 segments) is a map over blocks of 16 segments, a block past N
  skipped; the far side's polyline is computed only where it is taken.

Generated C for arm26's BIClong (length, moment arms, rhs and Jacobian of the 5-muscle model) went
from 17 MB (the rhs alone; ~12 min with gcc -O1) to 0.27 MB (rhs) + 0.8 MB (Jacobian). In C a
wrapping segment costs ~0.05-0.2 ms, mostly the fan's closest points (~900 instructions, ~0.2 us
each; arm26's right-hand side: ~556,000 instructions, the fan ~50 % of them; 660,000 with a Switch per
closest point after 8 iterations, 1.43 million before the chained loops and -finline-small-functions);
a segment that does not wrap, the Switch only. Values are the float numbers (the loop
bodies are the same expressions; sums over the fan and the polyline are added in another order:
<= 3e-15 in scaled units). The compiled integrator's Jacobian holds the wrap's results fixed
(:func:`myodyn.system._held_path`), so the wrap's derivative is not generated there.

Agreement with OpenSim 4.6 (``tests/test_wrap_ellipsoid.py``, 14 models, 2,500 poses, arm26's
BIClong and TRIlong): length, tangent points and surface path to <= 3e-16 m.

Moment arms: OpenSim's ``computeMomentArm`` holds r1 and r2 fixed in the ellipsoid's body; that is
not -dl/dq here (the wrapping plane is a heuristic, so the length is not stationary in it, and it
moves fast where the fan sets c1: differences ~1e-5 to 1e-3 m, up to 0.5 m). Use the tangent
points frozen in the body, as for :class:`~myodyn.geometry.wrap.WrapCylinder`.

Departures (where OpenSim's arithmetic gives NaN or garbage): guarded divisions (a zero Newton
slope, the chord's parameter along an axis it does not cross) and acos of a dot product rounded
past 1; OpenSim's general 3D closest point leaves its output unset when 64 Newton iterations do
not converge, :func:`wrap_ellipsoid` keeps the last iterate (flagged in the details).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import NamedTuple

import casadi as ca
import numpy as np

from .. import _ops as op
from ..errors import ModelError
from .wrap import (MANDATORY, NO_WRAP, QUADRANTS, WRAPPED, _QUADRANT_SPELLINGS, WrapFrame, _add, _cross, _dot,
                   _scale, _sub)

__all__ = ["EllipsoidWrap", "WrapEllipsoid", "wrap_ellipsoid", "ellipsoid_wrap_details", "MANDATORY", "NO_WRAP",
           "WRAPPED"]

# constants of WrapEllipsoid.cpp / SimmMacros.h / WrapMath (OpenSim 4.6)
_EPS = float(np.finfo(float).eps)      # SimTK::Eps: WrapMath::NormalizeOrZero
_ROUNDOFF = 2e-13                      # ROUNDOFF_ERROR: EQUAL_WITHIN_ERROR(0, x) in the closest-point routines
_INSIDE = -0.0001                      # p_e < -1e-4: a point inside the ellipsoid
_COLLINEAR = 0.0001                    # |u1 . u2 - 1| < 1e-4
_ON_SURFACE = 0.0001                   # |p_e| < 1e-4: the point is its own tangent point
_TINY = 0.00000001                     # ELLIPSOID_TINY: tangent-point search tolerance on the sum of squares
_MU_BLEND_MIN = 0.7073                 # 100 % fan below
_MU_BLEND_MAX = 0.9                    # 100 % Frans above
_FAN_SAMPLES = 300                     # NUM_FAN_SAMPLES: chord samples i / 300, i = 1 .. 298
_SV_BOUNDARY_BLEND = 0.3
_SEGMENT = 0.001                       # desiredSegLength, m
_MAX_SEGMENTS = 499
_NEWTON = 64                           # closest-point Newton iterations (OpenSim's cap)
_LM_OUTER = 50                         # calcTangentPoint maxit
_LM_DAMP = (1, 1, 2, 2)                # our cap on the damping loop, 6 (OpenSim: 1000), in blocks
_LM_DOUBLE = (1, 1, 2, 4, 8, 8)        # our cap on the step-doubling loop, 24 (OpenSim: 1000), in blocks
# in CasADi, blocks of iterations skipped once the iterate is frozen (typically 5-19 Newton and 3-8
# tangent-point iterations are needed)
_NEWTON_BLOCKS = (8, 4, 4, 8, 8, 16, 16)        # the first 8 unconditionally (arm26's fan: 97 % need > 4, 27 % > 8)
_LM_BLOCKS = (2, 2, 2, 2, 2, 4, 4, 8, 8, 16)
assert sum(_NEWTON_BLOCKS) == _NEWTON and sum(_LM_BLOCKS) == _LM_OUTER
_FAN_NEWTON = 12                       # the fan's closest points in CasADi: 12 iterations, else again with 64
                                       # (arm26's "sines": 26 % of the samples need 9-12, none more)


# -- small helpers: components are floats, numpy arrays or CasADi SX (elementwise) -------------------
def _abs(x):
    return op.fmax(x, -x)


def _floor(x):
    return ca.floor(x) if op.is_symbolic(x) else np.floor(x)


def _acos(x):
    return ca.acos(x) if op.is_symbolic(x) else np.arccos(x)


def _sum(x):
    """Sum of the entries of a numpy array or a CasADi row."""
    return ca.sum2(x) if op.is_symbolic(x) else np.sum(x)


def _safe(ok, x):
    """x where ok, 1 elsewhere (a denominator or a sqrt argument that is only used where ok)."""
    return op.where(ok, x, 1.0)


def _norm(a):
    """|a|, with a finite derivative at a = 0 (where the value is 0)."""
    sq = _dot(a, a)
    ok = sq > 0.0
    return op.where(ok, op.sqrt(_safe(ok, sq)), 0.0)


def _unit(a):
    """WrapMath::NormalizeOrZero: a / |a|, or 0 when |a| < SimTK::Eps."""
    sq = _dot(a, a)
    ok = sq >= _EPS * _EPS
    inv = op.where(ok, 1.0 / op.sqrt(_safe(ok, sq)), 0.0)
    return _scale(inv, a)


def _pick(c, a, b):
    return tuple(op.where(c, x, y) for x, y in zip(a, b))


def _and(*cs):
    out = cs[0] * 1.0
    for c in cs[1:]:
        out = out * c
    return out > 0.5


def _or(*cs):
    out = cs[0] * 1.0
    for c in cs[1:]:
        out = op.fmax(out, c * 1.0)
    return out > 0.5


def _not(c):
    return (c * 1.0) < 0.5


def _all(c):
    """True when every entry of a numeric condition holds (never for symbols: loops run to the end)."""
    return (not op.is_symbolic(c)) and bool(np.all(c))


def _switch(name, cases, default):
    """``casadi.Function.conditional`` behind an MX Function that is never inlined: called on SX it stays one
    call node and evaluates only the selected case (an SX Switch would be expanded into all cases)."""
    sw = ca.Function.conditional(f"{name}_cases", cases, default)
    args = [ca.MX.sym(f"a{i}", sw.size1_in(i), sw.size2_in(i)) for i in range(sw.n_in())]
    outs = sw(*args)
    return ca.Function(name, args, [outs] if isinstance(outs, ca.MX) else list(outs), {"never_inline": True})


def _step_function(step, n_state, params, name):
    """One ``step(state, params)`` as a never-inlined ``casadi.Function`` (state, params vectors) -> state:
    called on SX it stays one call node, so its code (and its derivatives' code) is generated once."""
    xs = ca.SX.sym("s", n_state)
    ps = ca.SX.sym("p", len(params))
    ys = step(tuple(xs[i] for i in range(n_state)), tuple(ps[i] for i in range(len(params))))
    return ca.Function(f"{name}_step", [xs, ps], [ca.vertcat(*[y * 1.0 for y in ys])], {"never_inline": True})


def _loop(step, state, params, blocks, name, inline=False):
    """``state = step(state, params)`` sum(blocks) times; ``state[0]`` is the "finished" flag, and a finished
    state is a fixed point of ``step`` (OpenSim's loop has stopped: the iterate is frozen).

    On numbers the loop stops as soon as every entry is finished. On symbols one iteration is a
    never-inlined ``casadi.Function`` and each block of iterations a Function of that many calls of it
    behind a ``Switch`` that skips the block (identity) when the state is finished: the result is the
    same, only the work is OpenSim's, and the generated code holds one iteration (call this only inside
    a cached Function builder: it makes new Functions). ``inline``: the blocks hold the iterations'
    expressions instead of calls (for a small step: twice as fast, the closest-point Newton steps)."""
    if not op.is_symbolic(*state, *params):
        for _ in range(sum(blocks)):
            if _all(state[0]):
                break
            state = step(state, params)
        return state
    one = _step_function(step, len(state), params, name)
    xs, ps = ca.SX.sym("s", len(state)), ca.SX.sym("p", len(params))
    same = ca.Function(f"{name}_done", [xs, ps], [xs * 1.0])
    bodies = {}
    for size in sorted(set(blocks)):
        ys = xs
        for _ in range(size):
            if inline:
                ys = ca.vertcat(*step(tuple(ys[i] for i in range(len(state))), tuple(ps[i] for i in range(len(params)))))
            else:
                ys = one(ys, ps)
        bodies[size] = ca.Function(f"{name}_block{size}", [xs, ps], [ys])
    # the blocks as a chain of Switches "finished? the state : this block, then the next link", so a
    # finished iterate leaves through one Switch (a Switch per block, each skipped one costing ~250
    # instructions, was 3/4 of the fan's time in arm26); with ``inline`` the first block runs
    # unconditionally (a finished state is a fixed point; cheaper than its Switch)
    first = 1 if inline else 0
    xm, pm = ca.MX.sym("s", len(state)), ca.MX.sym("p", len(params))
    tail = None
    for k in range(len(blocks) - 1, first - 1, -1):
        y = bodies[blocks[k]](xm, pm)
        if tail is not None:
            y = tail(y[0], y, pm)
        run = ca.Function(f"{name}_rest{k}", [xm, pm], [y])
        tail = _switch(f"{name}_skip{k}", [run], same)
    x = ca.vertcat(*[v * 1.0 for v in state])
    pv = ca.vertcat(*params)
    if inline:
        x = bodies[blocks[0]](x, pv)
    if tail is not None:
        x = tail(x[0], x, pv)
    return tuple(x[i] for i in range(len(state)))


def _repeat(step, state, params, blocks, name):
    """``state = step(state, params)`` sum(blocks) times, ``state[0]`` the "going on" flag that ``step`` updates
    first (a state whose flag is off is a fixed point). On numbers the loop stops once the flag is off
    everywhere; on symbols every iteration is a call of one never-inlined ``casadi.Function``: the first
    block's calls always, each further block behind a chain of Switches that leaves once the flag is off
    (as :func:`_loop`; the line search's 24 passes all ran before: ~10 % of arm26's right-hand side)."""
    if not op.is_symbolic(*state, *params):
        for _ in range(sum(blocks)):
            state = step(state, params)
            if not np.any(state[0]):
                break
        return state
    one = _step_function(step, len(state), params, name)
    xm, pm = ca.MX.sym("s", len(state)), ca.MX.sym("p", len(params))
    xs, ps = ca.SX.sym("s", len(state)), ca.SX.sym("p", len(params))
    same = ca.Function(f"{name}_done", [xs, ps], [xs * 1.0])
    tail = None
    for k in range(len(blocks) - 1, 0, -1):
        y = xm
        for _ in range(blocks[k]):
            y = one(y, pm)
        if tail is not None:
            y = tail(1.0 - y[0], y, pm)
        tail = _switch(f"{name}_skip{k}", [ca.Function(f"{name}_rest{k}", [xm, pm], [y])], same)
    x = ca.vertcat(*[v * 1.0 for v in state])
    pv = ca.vertcat(*params)
    for _ in range(blocks[0]):
        x = one(x, pv)
    if tail is not None:
        x = tail(1.0 - x[0], x, pv)
    return tuple(x[i] for i in range(len(state)))


# -- closest point on the ellipse / ellipsoid (Eberly, Graphics Gems IV, as OpenSim) --------------------
def _closest_on_ellipse(a, b, u, v):
    """WrapEllipsoid::closestPointToEllipse: the point (x, y) of (x/a)^2 + (y/b)^2 = 1 closest to (u, v)
    (a, b floats; u, v elementwise), and whether its Newton iteration converged."""
    a2, b2 = a * a, b * b
    a2u2, b2v2 = a2 * (u * u), b2 * (v * v)
    near_x = _abs(u) <= _ROUNDOFF
    near_y = _abs(v) <= _ROUNDOFF
    # both near 0
    if a < b:
        xb, yb = op.where(u < 0.0, -a, a), v
    else:
        xb, yb = u, op.where(v < 0.0, -b, b)
    # u ~ 0
    top = _or(a >= b, _abs(v) >= b - a2 / b)
    y_in = b2 * v / (b2 - a2 if b2 != a2 else 1.0)
    x_in = a * op.sqrt(_abs(1.0 - (y_in / b) * (y_in / b)))
    xu, yu = op.where(top, u, x_in), op.where(top, op.where(v >= 0.0, b, -b), y_in)
    # v ~ 0
    side = _or(b >= a, _abs(u) >= a - b2 / a)
    x_in = a2 * u / (a2 - b2 if a2 != b2 else 1.0)
    y_in = b * op.sqrt(_abs(1.0 - (x_in / a) * (x_in / a)))
    xv, yv = op.where(side, op.where(u >= 0.0, a, -a), x_in), op.where(side, v, y_in)
    # general: Newton on the quartic in t from the outside (or from t = 0 inside)
    inside = (u / a) * (u / a) + (v / b) * (v / b) < 1.0
    t = op.where(inside, 0.0, max(a, b) * op.sqrt(u * u + v * v))

    def newton(state, params):
        done, t, _, _ = state
        a2u2, b2v2 = params
        P, Q = t + a2, t + b2
        P2, Q2 = P * P, Q * Q
        f = P2 * Q2 - a2u2 * Q2 - b2v2 * P2
        done = _or(done, _abs(f) < 1e-09)
        fp = 2.0 * (P * Q * (P + Q) - a2u2 * Q - b2v2 * P)
        return done, op.where(done, t, t - f / _safe(_not(done), fp)), P, Q

    done = _or(near_x, near_y)                     # those do not iterate
    done, _, P, Q = _loop(newton, (done, t, t + a2, t + b2), (a2u2, b2v2), _NEWTON_BLOCKS, "ellipse_newton",
                           inline=True)
    xg, yg = a2 * u / P, b2 * v / Q
    x = op.where(near_x, op.where(near_y, xb, xu), op.where(near_y, xv, xg))
    y = op.where(near_x, op.where(near_y, yb, yu), op.where(near_y, yv, yg))
    return x, y, done


def _closest_general(A, u, v, w, blocks=_NEWTON_BLOCKS):
    """The general branch of WrapEllipsoid::findClosestPoint (Newton on the sextic, 64 iterations; ``blocks``
    of :func:`_loop`, of another sum: that many, ``converged`` says whether they were enough)."""
    a, b, c = A
    a2, b2, c2 = a * a, b * b, c * c
    a2u2, b2v2, c2w2 = a2 * (u * u), b2 * (v * v), c2 * (w * w)
    inside = (u / a) * (u / a) + (v / b) * (v / b) + (w / c) * (w / c) < 1.0
    t = op.where(inside, 0.0, max(a, b, c) * op.sqrt(u * u + v * v + w * w))

    def newton(state, params):
        done, t, _, _, _ = state
        a2u2, b2v2, c2w2 = params
        P, Q, R = t + a2, t + b2, t + c2
        P2, Q2, R2 = P * P, Q * Q, R * R
        f = P2 * Q2 * R2 - a2u2 * Q2 * R2 - b2v2 * P2 * R2 - c2w2 * P2 * Q2
        done = _or(done, _abs(f) < 1e-09)
        PQ, PR, QR, PQR = P * Q, P * R, Q * R, P * Q * R
        fp = 2.0 * (PQR * (QR + PR + PQ) - a2u2 * QR * (Q + R) - b2v2 * PR * (P + R) - c2w2 * PQ * (P + Q))
        # a finished iterate's quotient is discarded by the where (in C (done ? t : 0) + (!done ? q : 0), 0
        # even for an infinite q), so on symbols it needs no guard: 6 operations fewer per iteration, ~3 %
        # of arm26's right-hand side; numpy evaluates it, and a zero slope there would warn
        den = fp if op.is_symbolic(fp) else _safe(_not(done), fp)
        return done, op.where(done, t, t - f / den), P, Q, R

    done = inside < 0                               # all False, elementwise
    done, _, P, Q, R = _loop(newton, (done, t, t + a2, t + b2, t + c2), (a2u2, b2v2, c2w2), blocks,
                             "ellipsoid_newton" if blocks == _NEWTON_BLOCKS else f"ellipsoid_newton{sum(blocks)}",
                             inline=True)
    return a2 * u / P, b2 * v / Q, c2 * w / R, done


def _special_axis(sums, u, v, w):
    """findClosestPoint's choice of coordinate plane: of the coordinates within 2e-13 of 0, the one whose
    ellipse has the least sum of semi-axes (the first on ties); three exclusive flags (none: general)."""
    near = [_abs(s) <= _ROUNDOFF for s in (u, v, w)]
    chosen = []
    for i in range(3):
        flag = near[i]
        for j in range(3):
            if j != i and (sums[j] < sums[i] or (sums[j] == sums[i] and j < i)):
                flag = _and(flag, _not(near[j]))
        chosen.append(flag)
    return chosen


def _closest_point(A, sums, u, v, w, axis=-1):
    """WrapEllipsoid::findClosestPoint(a, b, c, u, v, w, specialCaseAxis): (x, y, z, converged).

    ``A`` (3,) the scaled semi-axes; ``sums`` (3,) the sums of the unscaled semi-axes other than
    axis i (OpenSim picks, of the coordinates within 2e-13 of 0, the plane whose ellipse has the
    least sum); ``axis`` -1: that choice, 0/1/2: that coordinate plane."""
    a, b, c = A
    if axis == 0:
        y, z, ok = _closest_on_ellipse(b, c, v, w)
        return u, y, z, ok
    if axis == 1:
        z, x, ok = _closest_on_ellipse(c, a, w, u)
        return x, v, z, ok
    if axis == 2:
        x, y, ok = _closest_on_ellipse(a, b, u, v)
        return x, y, w, ok
    chosen = _special_axis(sums, u, v, w)
    numeric = not op.is_symbolic(u, v, w)
    special = _or(*chosen)
    if numeric and np.all(special):               # (on numbers, branches no entry takes are skipped)
        out, ok = [u * 0.0, v * 0.0, w * 0.0], special
    else:
        gx, gy, gz, ok = _closest_general(A, u, v, w)
        out = [gx, gy, gz]
    for i in (2, 1, 0):
        if numeric and not np.any(chosen[i]):
            continue
        x, y, z, oki = _closest_point(A, sums, u, v, w, i)
        out = [op.where(chosen[i], n, o) for n, o in zip((x, y, z), out)]
        ok = op.where(chosen[i], oki, ok)
    return out[0], out[1], out[2], ok


@functools.lru_cache(maxsize=None)
def _closest_function(A, sums, axis):
    """The closest point as a casadi.Function (u, v, w) -> (x, y, z, converged), a call node in SX. For
    axis -1 a Switch evaluates only the branch OpenSim takes (general or one coordinate plane)."""
    u, v, w = (ca.SX.sym(n) for n in "uvw")
    if axis >= 0:
        x, y, z, ok = _closest_point(A, sums, u, v, w, axis)
    else:
        g = _general_function(A)
        planes = [_closest_function(A, sums, i) for i in range(3)]
        switch = _switch("ellipsoid_closest_branch", planes, g)
        chosen = _special_axis(sums, u, v, w)
        index = op.where(chosen[0], 0.0, op.where(chosen[1], 1.0, op.where(chosen[2], 2.0, 3.0)))
        x, y, z, ok = switch(index, u, v, w)
    return ca.Function(f"ellipsoid_closest_{axis % 4}", [u, v, w], [x, y, z, ok * 1.0], ["u", "v", "w"],
                       ["x", "y", "z", "converged"], {"never_inline": True})


@functools.lru_cache(maxsize=None)
def _general_function(A):
    """:func:`_closest_general` as a casadi.Function (u, v, w) -> (x, y, z, converged)."""
    u, v, w = (ca.SX.sym(n) for n in "uvw")
    return ca.Function("ellipsoid_closest_general", [u, v, w], [e * 1.0 for e in _closest_general(A, u, v, w)])


def _closest(A, sums, p, axis=-1, n=None):
    """Closest surface point of p (3 components); for symbols through the cached casadi.Function
    (``n`` columns: its map)."""
    if op.is_symbolic(*p):
        f = _closest_function(A, sums, axis)
        if n is not None:
            f = f.map(n)
        x, y, z, ok = f(*p)
        return (x, y, z), ok > 0.5
    x, y, z, ok = _closest_point(A, sums, *p, axis=axis)
    return (x, y, z), ok


# -- tangent point (WrapEllipsoid::calcTangentPoint) ----------------------------------------------------
def _solve4(M, v):
    """Solve the symmetric positive definite 4 x 4 system M x = v (Gaussian elimination, no pivoting)."""
    M = [list(r) for r in M]
    v = list(v)
    for k in range(4):
        for i in range(k + 1, 4):
            f = M[i][k] / M[k][k]
            for j in range(k, 4):
                M[i][j] = M[i][j] - f * M[k][j]
            v[i] = v[i] - f * v[k]
    x = [0.0] * 4
    for i in (3, 2, 1, 0):
        s = v[i]
        for j in range(i + 1, 4):
            s = s - M[i][j] * x[j]
        x[i] = s / M[i][i]
    return x


def _tangent_point(A, pe, r, p, vs, vs4):
    """calcTangentPoint: move r (3,) in the plane vs . r + vs4 = 0 onto the surface so that the line from
    p touches the ellipsoid there. Returns (r (3,), converged, capped): ``converged`` the sum of squares
    reached 1e-8, ``capped`` one of our fixed loop caps stopped a loop OpenSim would have continued."""
    inv_a2 = tuple(1.0 / (x * x) for x in A)

    def residual(r, d, p, vs, vs4):
        nr = tuple(2.0 * r[i] * inv_a2[i] for i in range(3))
        e1 = -1.0
        for i in range(3):
            e1 = e1 + (r[i] / A[i]) * (r[i] / A[i])
        ee = (_dot(vs, r) + vs4, e1, _dot(nr, r) + d, _dot(nr, p) + d)
        return ee, ee[0] * ee[0] + ee[1] * ee[1] + ee[2] * ee[2] + ee[3] * ee[3]

    def damping(state, params):
        """One pass of calcTangentPoint's damping loop: a step of dd (J J^T + alpha diag)^-1 (-J e) / 16,
        added to the previous ones (OpenSim's), then alpha x 4; skipped once the sum of squares decreased."""
        go, r0, r1, r2, d, e0, e1, e2, e3, ssq, ssqo, alpha, vt0, vt1, vt2, vt3 = state
        r, ee, vt = (r0, r1, r2), (e0, e1, e2, e3), (vt0, vt1, vt2, vt3)
        JJ = [tuple(params[4 * i:4 * i + 4]) for i in range(4)]
        v, dd = tuple(params[16:20]), params[20]
        p, vs, vs4 = tuple(params[21:24]), tuple(params[24:27]), params[27]
        go = _and(go, ssq >= ssqo)
        M = [[JJ[i][j] if i != j else JJ[i][i] * (1.0 + alpha) for j in range(4)] for i in range(4)]
        x = _solve4(M, v)
        vt = tuple(op.where(go, dd * x[i] / 16.0, vt[i]) for i in range(4))
        r = tuple(op.where(go, r[i] + vt[i], r[i]) for i in range(3))
        d = op.where(go, d + vt[3], d)
        ee_n, ssq_n = residual(r, d, p, vs, vs4)
        ee = tuple(op.where(go, n, o) for n, o in zip(ee_n, ee))
        ssqo = op.where(go, ssq, ssqo)
        ssq = op.where(go, ssq_n, ssq)
        alpha = op.where(go, alpha * 4.0, alpha)
        return (go, *r, d, *ee, ssq, ssqo, alpha, *vt)

    def doubling(state, params):
        """One pass of calcTangentPoint's line search: double the step factor and move by it, while the sum
        of squares does not increase."""
        go, r0, r1, r2, d, e0, e1, e2, e3, ssq, ssqo, fakt = state
        r, ee = (r0, r1, r2), (e0, e1, e2, e3)
        vt, p, vs, vs4 = tuple(params[0:4]), tuple(params[4:7]), tuple(params[7:10]), params[10]
        go = _and(go, ssq <= ssqo)
        fakt = op.where(go, fakt * 2.0, fakt)
        r = tuple(op.where(go, r[i] + vt[i] * fakt, r[i]) for i in range(3))
        d = op.where(go, d + vt[3] * fakt, d)
        ee_n, ssq_n = residual(r, d, p, vs, vs4)
        ee = tuple(op.where(go, n, o) for n, o in zip(ee_n, ee))
        ssqo = op.where(go, ssq, ssqo)
        ssq = op.where(go, ssq_n, ssq)
        return (go, *r, d, *ee, ssq, ssqo, fakt)

    def outer(state, params):
        """One iteration of calcTangentPoint's outer loop (a finished state is returned unchanged)."""
        finished, r0, r1, r2, d, e0, e1, e2, e3, ssq, ssqo, alpha, capped = state
        r, ee = (r0, r1, r2), (e0, e1, e2, e3)
        p, vs, vs4 = tuple(params[0:3]), tuple(params[3:6]), params[6]
        active = _and(_not(finished), ssq > _TINY)
        J = [(vs[i], 2.0 * r[i] * inv_a2[i], 2.0 * (2.0 * r[i]) * inv_a2[i], 2.0 * p[i] * inv_a2[i]) for i in range(3)]
        J.append((0.0, 0.0, 1.0, 1.0))
        pcos = _dot(_unit(_sub(p, r)), _unit(p))
        dd = op.where(pcos > 0.1, 1.0 - op.fmax(pcos, 0.1) ** 100, 1.0)
        v = [-(J[i][0] * ee[0] + J[i][1] * ee[1] + J[i][2] * ee[2] + J[i][3] * ee[3]) for i in range(4)]
        JJ = [[J[i][0] * J[j][0] + J[i][1] * J[j][1] + J[i][2] * J[j][2] + J[i][3] * J[j][3] for j in range(4)]
              for i in range(4)]
        # damping loop: steps (accumulated, as OpenSim) until the sum of squares decreases
        # (go holds on entry: ssq >= ssqo, ssqo = ssq)
        flat_jj = tuple(JJ[i][j] for i in range(4) for j in range(4))
        damp = (active, *r, d, *ee, ssq, ssqo, alpha, 0.0, 0.0, 0.0, 0.0)
        go, *r, d, e0, e1, e2, e3, ssq, ssqo, alpha, vt0, vt1, vt2, vt3 = _repeat(
            damping, damp, (*flat_jj, *v, dd, *p, *vs, vs4), _LM_DAMP, "ellipsoid_tangent_damping")
        r, ee, vt = tuple(r), (e0, e1, e2, e3), (vt0, vt1, vt2, vt3)
        capped = _or(capped, _and(go, ssq >= ssqo))
        alpha = op.where(active, alpha / 8.0, alpha)
        # line search: double the step while the sum of squares does not increase, then undo the last
        go, *r, d, e0, e1, e2, e3, ssq, ssqo, fakt = _repeat(
            doubling, (active, *r, d, *ee, ssq, ssqo, 0.5), (*vt, *p, *vs, vs4), _LM_DOUBLE,
            "ellipsoid_tangent_doubling")
        r, ee = tuple(r), (e0, e1, e2, e3)
        capped = _or(capped, _and(go, ssq <= ssqo))
        r = tuple(op.where(active, r[i] - vt[i] * fakt, r[i]) for i in range(3))
        d = op.where(active, d - vt[3] * fakt, d)
        ee_n, ssq_n = residual(r, d, p, vs, vs4)
        ee = tuple(op.where(active, n, o) for n, o in zip(ee_n, ee))
        ssq = op.where(active, ssq_n, ssq)
        ssqo = op.where(active, ssq, ssqo)
        finished = _not(_and(active, ssq > _TINY))
        return (finished, *r, d, *ee, ssq, ssqo, alpha, capped)

    surface = _abs(pe) < _ON_SURFACE
    nr = tuple(2.0 * r[i] * inv_a2[i] for i in range(3))
    d = -_dot(nr, r)
    ee, ssq = residual(r, d, p, vs, vs4)
    finished = _or(surface, ssq <= _TINY)
    state = (finished, *r, d, *ee, ssq, ssq, 0.01 + 0.0 * ssq, surface > 1.0)
    state = _loop(outer, state, (*p, *vs, vs4), _LM_BLOCKS, "ellipsoid_tangent")
    r, ssq, capped = state[1:4], state[9], state[12]
    converged = _or(surface, ssq <= _TINY)
    return _pick(surface, p, r), converged, capped > 0.5


@functools.lru_cache(maxsize=None)
def _tangent_function(A):
    pe, vs4 = ca.SX.sym("pe"), ca.SX.sym("vs4")
    r, p, vs = ca.SX.sym("r", 3), ca.SX.sym("p", 3), ca.SX.sym("vs", 3)
    out, ok, capped = _tangent_point(A, pe, tuple(r[i] for i in range(3)), tuple(p[i] for i in range(3)),
                                     tuple(vs[i] for i in range(3)), vs4)
    return ca.Function("ellipsoid_tangent_point", [pe, r, p, vs, vs4], [ca.vertcat(*out), ok * 1.0, capped * 1.0],
                       ["pe", "r", "p", "vs", "vs4"], ["t", "converged", "capped"], {"never_inline": True})


def _tangent(A, pe, r, p, vs, vs4):
    if op.is_symbolic(pe, vs4, *r, *p, *vs):
        t, ok, capped = _tangent_function(A)(pe, ca.vertcat(*r), ca.vertcat(*p), ca.vertcat(*vs), vs4)
        return (t[0], t[1], t[2]), ok > 0.5, capped > 0.5
    return _tangent_point(A, pe, r, p, vs, vs4)


# -- surface path (WrapEllipsoid::CalcDistanceOnEllipsoid) ---------------------------------------------
def _polyline_point(A, k, dphi, ar1, vsy, a0):
    """Interior point k of OpenSim's surface polyline (scaled units): where the ray from a0 at angle
    k dphi from ar1 (towards vsy, in the wrapping plane) leaves the ellipsoid. ``k`` a number or array."""
    phi = k * dphi
    cph, sph = op.cos(phi), op.sin(phi)
    ray = tuple(cph * ar1[i] + sph * vsy[i] for i in range(3))
    f1 = tuple(ray[i] / A[i] for i in range(3))
    f2 = tuple(a0[i] / A[i] for i in range(3))
    aa = _dot(f1, f1)
    bb = 2.0 * _dot(f1, f2)
    cc = _dot(f2, f2) - 1.0
    disc = bb * bb - 4.0 * aa * cc
    mu3 = (-bb + op.sqrt(disc)) / (2.0 * aa)
    return tuple(a0[i] + mu3 * ray[i] for i in range(3))


def _polyline_point_sx(A, k, vec):
    """:func:`_polyline_point` on symbols, ``vec`` = (dphi, ar1 (3,), vsy (3,), a0 (3,))."""
    v = [vec[i] for i in range(10)]
    return _polyline_point(A, k, v[0], tuple(v[1:4]), tuple(v[4:7]), tuple(v[7:10]))


_POLYLINE_BLOCK = 16                   # segments per block of the polyline loop (blocks past N are skipped)


@functools.lru_cache(maxsize=None)
def _polyline_function(A):
    """The sum of the polyline's segments w_k -> w_{k+1}, k = 1 .. 498 (w_k = r2 for k >= N) as one
    never-inlined Function (n_seg, (dphi, ar1, vsy, a0) (10,), r2 (3,)) -> length: a C loop over blocks of
    16 segments, a block past N skipped (its segments are all unused)."""
    k0, n_seg, vec, r2 = ca.SX.sym("k0"), ca.SX.sym("n_seg"), ca.SX.sym("vec", 10), ca.SX.sym("r2", 3)
    pts = []
    for j in range(_POLYLINE_BLOCK + 1):
        k = k0 + float(j)
        s = _polyline_point_sx(A, k, vec)
        pts.append(tuple(op.where(k < n_seg, s[i], r2[i]) for i in range(3)))
    total = 0.0
    for j in range(_POLYLINE_BLOCK):
        dv = _sub(pts[j + 1], pts[j])
        sq = _dot(dv, dv)
        used = _and(k0 + float(j) < n_seg, sq > 0.0)
        total = total + op.where(used, op.sqrt(_safe(used, sq)), 0.0)
    block = ca.Function("ellipsoid_polyline_block", [k0, n_seg, vec, r2], [total])
    skipped = ca.Function("ellipsoid_polyline_none", [k0, n_seg, vec, r2], [ca.SX(0.0)])
    maybe = _switch("ellipsoid_polyline_block_if_used", [skipped], block)
    n_blocks = -(-(_MAX_SEGMENTS - 1) // _POLYLINE_BLOCK)
    starts = np.arange(n_blocks, dtype=float) * _POLYLINE_BLOCK + 1.0
    n_m, vec_m, r2_m = ca.MX.sym("n_seg"), ca.MX.sym("vec", 10), ca.MX.sym("r2", 3)
    ks = ca.DM(starts).T
    use = ks < n_m                                                     # the block has used segments
    total = ca.sum2(maybe.map(n_blocks)(use, ks, n_m, vec_m, r2_m))
    return ca.Function("ellipsoid_polyline", [n_m, vec_m, r2_m], [total], {"never_inline": True})


def _surface_path(A, factor, r1, r2, vs, vs4, far, needed=None):
    """OpenSim's polyline from r1 to r2 (scaled units): (length, N, w1, w_{N-1}, phi0). ``needed``: on
    symbols, a condition outside which the length is not used (its loop is then skipped)."""
    symbolic = op.is_symbolic(*r1, *r2, *vs, vs4)
    chord = _norm(_sub(r1, r2))
    length_m = chord / factor
    n_seg = op.fmin(_floor(length_m / _SEGMENT), float(_MAX_SEGMENTS))
    n_seg = op.fmax(n_seg, 1.0)
    # a0: where the plane crosses the coordinate axis most normal to it (first on ties)
    av = [_abs(x) for x in vs]
    is1 = av[1] > av[0]
    is2 = av[2] > op.where(is1, av[1], av[0])
    is1 = _and(is1, _not(is2))
    is0 = _and(_not(is1), _not(is2))
    den = op.where(is0, vs[0], op.where(is1, vs[1], vs[2]))
    mu = -vs4 / _safe(den != 0.0, den)
    a0 = (op.where(is0, mu, 0.0), op.where(is1, mu, 0.0), op.where(is2, mu, 0.0))
    ar1 = _unit(_sub(r1, a0))
    ar2 = _unit(_sub(r2, a0))
    phi0 = _acos(op.fmin(op.fmax(_dot(ar1, ar2), -1.0), 1.0))
    dphi = op.where(far, -(2.0 * math.pi - phi0), phi0) / n_seg
    vsz = _unit(_cross(ar1, ar2))
    vsy = _cross(vsz, ar1)
    if symbolic:
        vec = ca.vertcat(dphi, *ar1, *vsy, *a0)
        segments = _polyline_function(A)
        w1 = tuple(op.where(1.0 < n_seg, x, y) for x, y in zip(_polyline_point_sx(A, 1.0, vec), r2))
        n_used = n_seg if needed is None else op.where(needed, n_seg, 0.0)
        length = _norm(_sub(w1, r1)) + segments(n_used, vec, ca.vertcat(*r2))
        w_last = tuple(op.where(n_seg >= 2.0, x, 0.0) for x in _polyline_point_sx(A, n_seg - 1.0, vec))
        length = op.where(length_m < _SEGMENT, chord, length)
        return length, n_seg, w1, w_last, phi0, length_m
    k = np.arange(1, _MAX_SEGMENTS, dtype=float)               # interior point numbers 1 .. 498
    s = _polyline_point(A, k, dphi, ar1, vsy, a0)
    interior = k < n_seg                                      # points 1 .. N-1
    pts = tuple(op.where(interior, s[i], r2[i]) for i in range(3))
    # segments: r1 -> w1, w_k -> w_{k+1} (k = 1 .. 497), w_498 -> r2, w_k = r2 for k >= N
    nxt = tuple(np.append(pts[i][1:], r2[i]) for i in range(3))
    first = _norm(_sub((pts[0][0], pts[1][0], pts[2][0]), r1))
    dv = _sub(nxt, pts)
    sq = _dot(dv, dv)
    used = _and(k < n_seg, sq > 0.0)
    segs = op.where(used, op.sqrt(_safe(used, sq)), 0.0)
    length = first + _sum(segs)
    length = op.where(length_m < _SEGMENT, chord, length)
    w1 = (pts[0][0], pts[1][0], pts[2][0])
    last = k == n_seg - 1.0
    w_last = tuple(_sum(op.where(last, s[i], 0.0)) for i in range(3))
    return length, n_seg, w1, w_last, phi0, length_m


# -- the wrap ------------------------------------------------------------------------------------------
class EllipsoidWrap(NamedTuple):
    """The wrap of one segment over an ellipsoid (fields are floats or CasADi expressions).

    ``length``: the segment's length, m (wrapped when ``status`` is MANDATORY, else straight);
    ``straight``: |P2 - P1|, m; ``wrapped``: |P1 - r1| + arc + |r2 - P2|, m (equal to ``length``:
    the ellipsoid has no optional wrap); ``status``: NO_WRAP 0 or MANDATORY 2 (OpenSim's ellipsoid
    never returns WRAPPED 1); ``r1``, ``r2``: the tangent points (3,) in the ellipsoid frame, m;
    ``theta``: the angle the surface path turns about a0, rad (negative for a far-side wrap,
    -(2 pi - phi0)); ``arc``: the length of OpenSim's surface polyline from r1 to r2, m. Without
    a wrap: r1 = P1, r2 = P2, theta = arc = 0."""

    length: object
    straight: object
    wrapped: object
    status: object
    r1: tuple
    r2: tuple
    theta: object
    arc: object


def _setup(semi_axes, quadrant):
    """Checked constants: (dims, factor, scaled semi-axes A, plane sums, quadrant axis, sign)."""
    q = _QUADRANT_SPELLINGS.get(str(quadrant).strip())
    if q is None:
        raise ModelError(f"wrap_ellipsoid: quadrant must be one of all, x, -x, y, -y, z, -z (or +x, X ...), "
                         f"got {quadrant!r}")
    axis, sign = QUADRANTS[q]
    try:
        dims = tuple(float(x) for x in semi_axes)
    except (TypeError, ValueError):
        dims = ()
    if len(dims) != 3 or not all(math.isfinite(x) and x > 0 for x in dims):
        raise ModelError(f"wrap_ellipsoid: semi_axes must be 3 numbers > 0 m, got {semi_axes}")
    factor = 3.0 / (dims[0] + dims[1] + dims[2])
    A = tuple(x * factor for x in dims)
    sums = (dims[1] + dims[2], dims[0] + dims[2], dims[0] + dims[1])
    return dims, factor, A, sums, axis, sign


def _aborts(A, P1, P2):
    """OpenSim's checks before wrapping (scaled P1, P2): (p1e, p2e, wraps, l1, l2)."""
    p1e = (P1[0] / A[0]) ** 2 + (P1[1] / A[1]) ** 2 + (P1[2] / A[2]) ** 2 - 1.0
    p2e = (P2[0] / A[0]) ** 2 + (P2[1] / A[1]) ** 2 + (P2[2] / A[2]) ** 2 - 1.0
    inside = _or(p1e < _INSIDE, p2e < _INSIDE)
    p1p2 = _sub(P1, P2)
    ppm = _dot(_unit(P1), _unit(P2)) - 1.0
    collinear = _abs(ppm) < _COLLINEAR
    f1 = tuple(p1p2[i] / A[i] for i in range(3))
    f2 = tuple(P2[i] / A[i] for i in range(3))
    aa = _dot(f1, f1)
    bb = 2.0 * _dot(f1, f2)
    cc = _dot(f2, f2) - 1.0
    disc = bb * bb - 4.0 * aa * cc
    meets = _and(disc >= 0.0, aa > 0.0)
    sq = op.sqrt(op.where(meets, disc, 0.0))
    a2 = 2.0 * _safe(aa > 0.0, aa)
    l1 = (-bb + sq) / a2
    l2 = (-bb - sq) / a2
    crosses = _and(meets, l1 > 0.0, l1 < 1.0, l2 > 0.0, l2 < 1.0)
    wraps = _and(_not(inside), _not(collinear), crosses)
    return p1e, p2e, wraps, l1, l2


def _geometry(A, sums, factor, axis, sign, P1, P2):
    """The wrap of a segment that wraps (scaled P1, P2): (r1, r2 (scaled), theta, arc (scaled), N, far side,
    Frans weight, converged, capped)."""
    p1e, p2e, wraps, l1, l2 = _aborts(A, P1, P2)
    p1p2 = _sub(P1, P2)
    # a crossing chord for the geometry below even where the segment does not wrap (values unused)
    l1 = op.where(wraps, l1, 0.75)
    l2 = op.where(wraps, l2, 0.25)
    s1 = _add(P2, _scale(l1, p1p2))
    s2 = _add(P2, _scale(l2, p1p2))
    r1r2 = _sub(s2, s1)

    # -- c1 by the Frans and fan techniques --------------------------------------------------------
    mu = tuple(_abs(x) for x in _unit(p1p2))
    t_ax, sv_ax, c1_ax = [], [], []
    for i in range(3):
        ok = r1r2[i] != 0.0
        t = op.where(ok, -s1[i] / _safe(ok, r1r2[i]), -1.0)
        sv = _add(s1, _scale(t, r1r2))
        c1, _ = _closest(A, sums, sv, axis=i)
        t_ax.append(t)
        sv_ax.append(sv)
        c1_ax.append(c1)
    b1 = mu[1] > mu[0]
    b2 = mu[2] > op.where(b1, mu[1], mu[0])
    b1 = _and(b1, _not(b2))

    def best(vals):
        return op.where(b2, vals[2], op.where(b1, vals[1], vals[0]))

    mu_b = best(mu)
    t_b = best(t_ax)
    sv_f = tuple(best([sv_ax[k][i] for k in range(3)]) for i in range(3))
    c1_f = tuple(best([c1_ax[k][i] for k in range(3)]) for i in range(3))
    fade = op.where(_or(t_b < 0.0, t_b > 1.0), 0.0,
                    op.where(t_b < _SV_BOUNDARY_BLEND, t_b / _SV_BOUNDARY_BLEND,
                             op.where(t_b > 1.0 - _SV_BOUNDARY_BLEND, (1.0 - t_b) / _SV_BOUNDARY_BLEND, 1.0)))
    mu_b = op.where(_and(mu_b > _MU_BLEND_MIN, fade < 1.0), _MU_BLEND_MIN + fade * (mu_b - _MU_BLEND_MIN), mu_b)
    use_fan = mu_b < _MU_BLEND_MAX
    sv_mid = _add(s1, _scale(0.5, r1r2))
    c1_fan, fan_ok, ok_a = _fan(A, sums, s1, r1r2, sv_mid, use_fan)
    blend = (mu_b - _MU_BLEND_MIN) / (_MU_BLEND_MAX - _MU_BLEND_MIN)
    pure_fan = mu_b <= _MU_BLEND_MIN
    mix = _add(_scale(blend, c1_f), _scale(1.0 - blend, c1_fan))
    c1_mix, ok_b = _closest(A, sums, mix)
    c1 = _pick(use_fan, _pick(pure_fan, c1_fan, c1_mix), c1_f)
    fan_weight = op.where(use_fan, op.where(pure_fan, 1.0, 1.0 - blend), -1.0)    # -1: OpenSim's -Infinity
    converged = _and(_or(fan_ok, _not(use_fan)), op.where(use_fan, _and(ok_a, op.where(pure_fan, 1.0, ok_b)), 1.0))
    start = c1
    if sign != 0:
        flip = (c1[axis] >= 0.0) if sign < 0 else (c1[axis] < 0.0)
        mirrored = tuple(-c1[i] if i == axis else c1[i] for i in range(3))
        start = _pick(flip, mirrored, c1)
        # (the fan weight of a Frans-only c1 stays at -Infinity: OpenSim's EQUAL_WITHIN_ERROR(w, -Inf)
        # is never true, and 1 - blend would be <= 0 there anyway)
        w = op.fmin(fan_weight, 1.0)
        adjust = _and(flip, w > 0.0)
        scaled = tuple(mirrored[i] + w * (0.0 - mirrored[i]) if i == axis else mirrored[i] for i in range(3))
        c1_adj, ok_c = _closest(A, sums, scaled)
        c1 = _pick(adjust, c1_adj, start)
        converged = _and(converged, op.where(adjust, ok_c, 1.0))

    # -- the wrapping plane and the tangent points ---------------------------------------------------
    vs = _unit(_cross(p1p2, _sub(P1, c1)))
    vs4 = -_dot(vs, c1)
    r1, ok1, cap1 = _tangent(A, p1e, start, P1, vs, vs4)
    r2, ok2, cap2 = _tangent(A, p2e, start, P2, vs, vs4)
    converged = _and(converged, ok1, ok2)
    capped = _or(cap1, cap2)

    # -- the surface path, the far side when the near one turns back ---------------------------------
    arc, n_seg, w1, w_last, phi0, chord_m = _surface_path(A, factor, r1, r2, vs, vs4, False)
    theta = phi0
    far = False
    if sign != 0:
        back1 = _dot(_unit(_sub(P1, r1)), _unit(_sub(w1, r1))) > 0.0
        back2 = _dot(_unit(_sub(P2, r2)), _unit(_sub(w_last, r2))) > 0.0
        far = _and(n_seg >= 2.0, chord_m >= _SEGMENT, _or(back1, back2))
        arc_far, _, _, _, _, _ = _surface_path(A, factor, r1, r2, vs, vs4, True, needed=far)
        arc = op.where(far, arc_far, arc)
        theta = op.where(far, -(2.0 * math.pi - phi0), phi0)

    frans = op.where(use_fan, 1.0 - fan_weight, 1.0)
    return r1, r2, theta, arc, n_seg, far, frans, converged, capped


def _fan_c1(A, sums, s1, r1r2, sv_mid):
    """The fan technique's c1: the mean direction from 298 chord samples s1 + (i/300) r1r2 to their closest
    surface points, added to the chord's midpoint ``sv_mid`` and projected on the surface. Returns
    (c1 (3,), every sample's closest point converged, the projection converged)."""
    tt = np.arange(1, _FAN_SAMPLES - 1, dtype=float) / _FAN_SAMPLES
    if op.is_symbolic(*s1, *r1r2):
        out = _blades_function(A, sums)(ca.vertcat(*s1), ca.vertcat(*r1r2))
        vsum, fan_ok = _unit((out[0], out[1], out[2])), out[3] > 0.5
    else:
        blade_sum, fan_ok = _blades(A, sums, tt, s1, r1r2)
        vsum = _unit(blade_sum)
    tip = _add(sv_mid, vsum)
    c1_fan, ok_a = _closest(A, sums, tip)
    return c1_fan, fan_ok, ok_a


def _blades(A, sums, tt, s1, r1r2):
    """The fan's blades: the sum of the unit vectors from the chord samples s1 + tt r1r2 (tt numbers or a
    CasADi row) to their closest surface points, and whether every closest point converged."""
    samples = tuple(s1[i] + tt * r1r2[i] for i in range(3))
    cs, ok = _closest(A, sums, samples)
    blades = _unit(_sub(cs, samples))
    return tuple(_sum(b) for b in blades), _all_or(ok, True)


@functools.lru_cache(maxsize=None)
def _blades_function(A, sums):
    """:func:`_blades` over the 298 samples as one never-inlined Function (a C loop over the samples):
    (s1 (3,), r1r2 (3,)) -> (blade sum (3,), all converged)."""
    t, s1, r1r2 = ca.SX.sym("t"), ca.SX.sym("s1", 3), ca.SX.sym("r1r2", 3)
    samples = tuple(s1[i] + t * r1r2[i] for i in range(3))
    cs, ok = _closest(A, sums, samples)
    blade = ca.Function("ellipsoid_fan_blade", [t, s1, r1r2], [ca.vertcat(*_unit(_sub(cs, samples)), ok * 1.0)])
    # the same blade when no sample has a coordinate within 2e-13 of 0 (findClosestPoint's general branch,
    # called directly: the branch Switch per sample was ~10 % of arm26's right-hand side) and _FAN_NEWTON
    # Newton iterations suffice, run unconditionally (a converged iterate is a fixed point; the Switch
    # after the first 8 of 64 cost ~290 instructions per sample, ~13 % of the right-hand side); it also says
    # whether its sample is a special one or needs more, and then every blade is done again as above
    gx, gy, gz, g_ok = _closest_general(A, *samples, blocks=(_FAN_NEWTON,))
    special = _or(*_special_axis(sums, *samples))
    plain = ca.Function("ellipsoid_fan_blade_general", [t, s1, r1r2],
                        [ca.vertcat(*_unit(_sub((gx, gy, gz), samples)), g_ok * 1.0, special * 1.0)])
    tt = ca.DM(np.arange(1, _FAN_SAMPLES - 1, dtype=float) / _FAN_SAMPLES).T
    n = _FAN_SAMPLES - 2
    s1_m, r1r2_m, q = ca.MX.sym("s1", 3), ca.MX.sym("r1r2", 3), ca.MX.sym("q", 4)
    # maps that sum their outputs over the samples as they go (in sample order, as sum2 did: the same
    # sums bit for bit) and take s1, r1r2 once: no 3 x 298 copies of them, no 5 x 298 outputs to sum (~5 %
    # of arm26's right-hand side); the flags' sums count the converged and the special samples
    sums_p = plain.map(f"map{n}_sum_fan_blade_general", "serial", n, [1, 2], [0])(tt, s1_m, r1r2_m)
    sums_b = blade.map(f"map{n}_sum_fan_blade", "serial", n, [1, 2], [0])(tt, s1_m, r1r2_m)
    keep = ca.Function("ellipsoid_fan_blades_general", [q, s1_m, r1r2_m], [q * 1.0])
    again = ca.Function("ellipsoid_fan_blades_special", [q, s1_m, r1r2_m],
                        [ca.vertcat(sums_b[0:3], sums_b[3] > n - 0.5)])
    switch = _switch("ellipsoid_fan_blades_if_special", [keep], again)
    out = switch(ca.logic_or(sums_p[4] > 0.5, sums_p[3] < n - 0.5), ca.vertcat(sums_p[0:3], 1.0), s1_m, r1r2_m)
    return ca.Function("ellipsoid_fan_blades", [s1_m, r1r2_m], [out], {"never_inline": True})


@functools.lru_cache(maxsize=None)
def _fan_function(A, sums):
    """:func:`_fan_c1` behind a Switch on "the fan is used": (use, s1 (3,), r1r2 (3,), sv_mid (3,)) ->
    (c1 (3,), fan converged, projection converged); unused, it returns zeros and "converged"."""
    s1, r1r2, mid = ca.SX.sym("s1", 3), ca.SX.sym("r1r2", 3), ca.SX.sym("mid", 3)
    c1, ok, ok_a = _fan_c1(A, sums, tuple(s1[i] for i in range(3)), tuple(r1r2[i] for i in range(3)),
                           tuple(mid[i] for i in range(3)))
    fan = ca.Function("ellipsoid_fan", [s1, r1r2, mid], [ca.vertcat(*c1, ok * 1.0, ok_a * 1.0)])
    unused = ca.Function("ellipsoid_no_fan", [s1, r1r2, mid], [ca.DM([0.0, 0.0, 0.0, 1.0, 1.0])])
    return _switch("ellipsoid_fan_if_used", [unused], fan)


def _fan(A, sums, s1, r1r2, sv_mid, use_fan):
    """:func:`_fan_c1`, evaluated (on symbols) only where ``use_fan``."""
    if op.is_symbolic(*s1, *r1r2, *sv_mid, use_fan):
        out = _fan_function(A, sums)(use_fan * 1.0, ca.vertcat(*s1), ca.vertcat(*r1r2), ca.vertcat(*sv_mid))
        return (out[0], out[1], out[2]), out[3] > 0.5, out[4] > 0.5
    return _fan_c1(A, sums, s1, r1r2, sv_mid)


_GEOMETRY_OUT = 13


@functools.lru_cache(maxsize=None)
def _geometry_function(dims, quadrant):
    """:func:`_geometry` behind a Switch on "wraps" (a segment that does not wrap costs nothing), as one
    never-inlined call: (wraps, P1 (3,), P2 (3,)) scaled -> the 13 outputs, stacked."""
    _, factor, A, sums, axis, sign = _setup(dims, quadrant)
    P1, P2 = ca.SX.sym("P1", 3), ca.SX.sym("P2", 3)
    p1, p2 = tuple(P1[i] for i in range(3)), tuple(P2[i] for i in range(3))
    r1, r2, theta, arc, n_seg, far, frans, ok, capped = _geometry(A, sums, factor, axis, sign, p1, p2)
    out = ca.vertcat(*r1, *r2, theta, arc, n_seg, far * 1.0, frans, ok * 1.0, capped * 1.0)
    geometry = ca.Function("ellipsoid_wrap_geometry", [P1, P2], [out])
    none = ca.Function("ellipsoid_no_wrap", [P1, P2], [ca.vertcat(P1, P2, 0, 0, 0, 0, 1, 1, 0)])
    return _switch("ellipsoid_wrap", [none], geometry)


def ellipsoid_wrap_details(p1, p2, semi_axes, quadrant="all"):
    """:func:`wrap_ellipsoid` and the intermediate values, as a dict: ``wrap`` (the EllipsoidWrap),
    ``wraps``, ``segments`` N (0 without a wrap), ``far_side``, ``frans_weight`` (1 Frans, 0 fan),
    ``converged`` (every Newton and tangent-point iteration met OpenSim's tolerance) and ``capped``
    (one of our loop caps stopped a loop that OpenSim would have continued: then the result may
    differ from OpenSim's)."""
    dims, factor, A, sums, axis, sign = _setup(semi_axes, quadrant)
    P1 = tuple(x * factor for x in p1)
    P2 = tuple(x * factor for x in p2)
    _, _, wraps, _, _ = _aborts(A, P1, P2)
    p1m, p2m = tuple(p1), tuple(p2)
    straight = _norm(_sub(p2m, p1m))
    if op.is_symbolic(wraps, *P1, *P2):
        out = _geometry_function(dims, quadrant)(wraps * 1.0, ca.vertcat(*P1), ca.vertcat(*P2))
        o = [out[i] for i in range(_GEOMETRY_OUT)]
        r1, r2, theta, arc, n_seg = tuple(o[0:3]), tuple(o[3:6]), o[6], o[7], o[8]
        far, frans, converged, capped = o[9] > 0.5, o[10], o[11] > 0.5, o[12] > 0.5
    elif not bool(wraps):                                      # (on numbers: nothing else to compute)
        return _no_wrap(p1m, p2m, straight)
    else:
        r1, r2, theta, arc, n_seg, far, frans, converged, capped = _geometry(A, sums, factor, axis, sign, P1, P2)
    R1 = _pick(wraps, _scale(1.0 / factor, r1), p1m)
    R2 = _pick(wraps, _scale(1.0 / factor, r2), p2m)
    arc_m = op.where(wraps, arc / factor, 0.0)
    wrapped = op.where(wraps, _norm(_sub(p1m, R1)) + arc_m + _norm(_sub(R2, p2m)), straight)
    status = op.where(wraps, MANDATORY, NO_WRAP)
    result = EllipsoidWrap(wrapped, straight, wrapped, status, R1, R2, op.where(wraps, theta, 0.0), arc_m)
    return dict(wrap=result, segments=op.where(wraps, n_seg, 0.0), far_side=_and(wraps, far),
                frans_weight=op.where(wraps, frans, 1.0), converged=_or(_not(wraps), converged),
                capped=_and(wraps, capped), wraps=wraps)


def _no_wrap(p1, p2, straight):
    """The details of a segment that does not wrap: the straight line (r1 = P1, r2 = P2, no arc)."""
    result = EllipsoidWrap(straight, straight, straight, NO_WRAP, p1, p2, 0.0, 0.0)
    return dict(wrap=result, segments=0.0, far_side=False, frans_weight=1.0, converged=True, capped=False,
                wraps=False)


def _all_or(ok, used):
    """Every entry of ``ok`` holds, or ``used`` is false."""
    if op.is_symbolic(ok):
        allok = ca.mmin(ok * 1.0) > 0.5
    else:
        allok = bool(np.all(ok))
    return _or(allok, _not(used))


def wrap_ellipsoid(p1, p2, semi_axes, quadrant="all"):
    """OpenSim 4.6's ``WrapEllipsoid::wrapLine`` (method hybrid) for the segment P1 -> P2.

    ``p1``, ``p2``: (3,) in the ellipsoid frame (centred, axes along the semi-axes), m;
    ``semi_axes`` (3,) m, > 0 (OpenSim's ``dimensions``); ``quadrant``: ``all``, ``x``, ``-x``,
    ``y``, ``-y``, ``z``, ``-z`` (or OpenSim's spellings ``+x``, ``X`` ...). Returns an
    :class:`EllipsoidWrap`. The algorithm is in the module docstring.
    """
    return ellipsoid_wrap_details(p1, p2, semi_axes, quadrant)["wrap"]


@dataclass(frozen=True)
class WrapEllipsoid(WrapFrame):
    """An ellipsoid fixed in ``body`` that muscle paths wrap over (OpenSim's ``WrapEllipsoid``).

    ``translation`` (3,) m: its centre in the body frame; ``rotation`` (3,) rad: body-fixed x-y-z
    angles of its frame in the body frame (OpenSim's ``xyz_body_rotation``); ``dimensions`` (3,) m:
    the semi-axes along its frame's x, y, z, each > 0; ``quadrant``: the active half, ``all``,
    ``x``, ``-x``, ``y``, ``-y``, ``z``, ``-z`` of its frame (``+x``, ``X`` ... accepted).
    """

    name: str
    body: str
    translation: tuple = (0.0, 0.0, 0.0)
    rotation: tuple = (0.0, 0.0, 0.0)
    dimensions: tuple = (0.05, 0.05, 0.05)
    quadrant: str = "all"

    def __post_init__(self):
        for field, rule in (("translation", "3 finite numbers"), ("rotation", "3 finite numbers"),
                            ("dimensions", "3 numbers > 0 m")):
            raw = getattr(self, field)
            try:
                v = tuple(float(x) for x in np.asarray(raw, dtype=float).ravel())
            except (TypeError, ValueError):
                v = ()
            ok = len(v) == 3 and all(math.isfinite(x) for x in v)
            if field == "dimensions":
                ok = ok and all(x > 0 for x in v)
            if not ok:
                raise ModelError(f"wrap ellipsoid {self.name}: {field} must be {rule}, got {raw}")
            object.__setattr__(self, field, v)
        q = _QUADRANT_SPELLINGS.get(str(self.quadrant).strip())
        if q is None:
            raise ModelError(f"wrap ellipsoid {self.name}: quadrant must be one of all, x, -x, y, -y, z, -z "
                             f"(or +x, X ...), got {self.quadrant!r}")
        object.__setattr__(self, "quadrant", q)

    def wrap(self, skeleton, q, p1, p2, frame=None):
        """OpenSim's wrap of the segment p1 -> p2 (ground points (3,)): an :class:`EllipsoidWrap`."""
        frame = self.frame(skeleton, q) if frame is None else frame
        return wrap_ellipsoid(self.to_local(frame, p1), self.to_local(frame, p2), self.dimensions, self.quadrant)

"""Paths with several wraps: OpenSim 4.6's passes over the wrap objects (``GeometryPath::applyWrapObjects``).

With more than one PathWrap on a path (inactive wrap objects count), OpenSim works on the
*current path*, the active path points with each wrap's two tangent points r1, r2 inserted where
it wrapped, and makes up to 8 passes over the wraps in order. In a pass, for each wrap:

1. its own r1, r2 are taken out of the current path;
2. its range (path-point numbers from 1, -1 = first/last) is turned into the first and last
   active path points of the range (none: OpenSim stops wrapping altogether, the path stays as it
   is); every segment of the current path between those two is tried, except the surface
   segment r1 -> r2 of another wrap (both points on one wrap object). A segment's end may be
   another wrap's tangent point, at its place fixed in that wrap object's body;
3. as for a single wrap, the first segment (in path order) whose line meets the object
   (``mandatoryWrap``) wraps; else, of those the quadrant rule wraps (``wrapped``), the one whose
   length grows least (the first on ties); its r1, r2 are inserted into that segment.

Cylinders on such paths slide their tangent points until the helix is tangent to the straight
segments (:func:`~myodyn.geometry.wrap.adjust_tangent_points`); an ellipsoid's wrap is the same
as on its own. After each pass the length of the current path is computed (straight segments,
plus each wrap's surface length r1 -> r2); the passes stop when it changed by less than 0.5 mm
from the previous pass (so at least two passes), and the path is the last pass's. After the
first pass, when the wrap listed first did not wrap on its last segment tried (``noWrap``) and the
second's last segment had a point inside it (``insideRadius``), the first wrap's points are taken
out and the two swap places for the remaining passes.

Branch-free: the current path is the path points (keys 0 .. n-1) and each wrap's r1, r2 with keys
between those of the segment it was inserted into (a third and two thirds of the way), so path
order is key order and a segment's end is the present point with the next key; every segment a
wrap could take is tried in every pass and chosen by ``op.where``. On numbers the passes stop
where OpenSim's do; on CasADi symbols a pass is one Function call, and passes after OpenSim's last
are skipped behind Switches (the pattern of :mod:`myodyn.geometry.wrap_ellipsoid`). Each wrap
object is wrapped by its own routine (``wrap`` of WrapCylinder / WrapEllipsoid).

Moment arms (``GeometryPath::computeMomentArm``, ``MomentArmSolver``: unit tension along the
current path) are -dl/dq of the current path with r1, r2 held fixed in their wrap objects' bodies
and the surface lengths held constant: :func:`several_wraps_length` with ``tangent_q``.

Sources read: OpenSim 4.6 ``GeometryPath.cpp`` (applyWrapObjects, calcPathLengthChange,
calcLengthAfterPathComputation, computeMomentArm, produceForces), ``MomentArmSolver.cpp``,
``WrapObject.cpp`` (wrapPathSegment), ``WrapCylinder.cpp`` (wrapLine, _make_spiral_path,
_adjust_tangent_point), ``WrapEllipsoid.cpp``, ``PathWrap.cpp``, ``WrapMath.cpp``.
"""
from __future__ import annotations

import functools

import casadi as ca

from .. import _ops as op
from ..names import casadi_name
from .wrap import MANDATORY, WRAPPED, CylinderWrap, WrapCylinder
from .wrap_ellipsoid import EllipsoidWrap

__all__ = ["MAX_PASSES", "LENGTH_CHANGE", "several_wraps_length", "wrap_passes"]

MAX_PASSES = 8                 # applyWrapObjects: maxIterations for two or more PathWraps
LENGTH_CHANGE = 0.0005         # m: the passes stop when the length changes by less
INSIDE = -1                    # our code for OpenSim's insideRadius (the order-swap rule)
_BIG = 1e300                   # OpenSim's Infinity (min_length_change, last_length), finite for generated C
_WRAP_FIELDS = 18              # per wrap: present, key1, key2, r1 (3), r2 (3), arc, G1 (3), G2 (3), cached1, cached2
_HEAD = 3                      # state head: done, last length, stopped


# -- small helpers (floats, numpy 0-d arrays or CasADi SX) -----------------------------------------
def _static(x):
    return isinstance(x, (bool, int, float))


def _where(c, a, b):
    if isinstance(c, bool):
        return a if c else b
    return op.where(c, a, b)


def _pick(c, a, b):
    return tuple(_where(c, x, y) for x, y in zip(a, b))


def _and(*cs):
    out = True
    for c in cs:
        if c is True:
            continue
        if c is False:
            return False
        out = c if out is True else out * c
    return out if out is True else out > 0.5


def _or(a, b):
    if a is True or b is True:
        return True
    if a is False:
        return b
    if b is False:
        return a
    return op.fmax(a * 1.0, b * 1.0) > 0.5


def _not(c):
    return (not c) if isinstance(c, bool) else (c * 1.0) < 0.5


def _dist(a, b):
    return op.sqrt(sum((y - x) ** 2 for x, y in zip(a, b)))


def _all(c):
    return (not op.is_symbolic(c)) and bool(c)


# -- the structure of a path ----------------------------------------------------------------------------
class _Layout:
    """What the passes need to know of a path (hashable, so a pass Function is built once per path shape):
    ``n`` points, which are conditional, the wraps (object, (lo, hi) 0-based), whether the first two
    PathWraps of OpenSim's set are the first two wraps here (the order-swap rule), the points' bodies."""

    def __init__(self, n, conditional, wraps, swappable, bodies):
        self.n, self.conditional, self.wraps, self.swappable = n, tuple(conditional), tuple(wraps), swappable
        self.bodies = tuple(bodies)
        self.key = (n, self.conditional, self.wraps, swappable, self.bodies)

    def __hash__(self):
        return hash(self.key)

    def __eq__(self, other):
        return isinstance(other, _Layout) and self.key == other.key


def _same_object(layout, j, k):
    return layout.wraps[j][0] == layout.wraps[k][0]


def _wrap_fields(state, j):
    return state[_HEAD + _WRAP_FIELDS * j: _HEAD + _WRAP_FIELDS * (j + 1)]


class _Node:
    """A point of the current path: key (path order), present, fresh ground position (its body-frame location
    now), stale ground position (OpenSim's cached getLocationInGround), wrap index or None, which tangent
    point (1, 2 or 0), body name."""

    __slots__ = ("key", "present", "fresh", "stale", "wrap", "which", "body")

    def __init__(self, key, present, fresh, stale, wrap, which, body):
        self.key, self.present, self.fresh, self.stale = key, present, fresh, stale
        self.wrap, self.which, self.body = wrap, which, body


def _nodes(layout, points, actives, frames, state, skip=None):
    """The current path's points (wrap ``skip``'s left out): a list of :class:`_Node`."""
    nodes = [_Node(float(i), actives[i], points[i], points[i], None, 0, layout.bodies[i]) for i in range(layout.n)]
    for j, (obj, _) in enumerate(layout.wraps):
        if j == skip:
            continue
        w = _wrap_fields(state, j)
        for which, (r, g, c) in ((1, (w[3:6], w[10:13], w[16])), (2, (w[6:9], w[13:16], w[17]))):
            fresh = obj.to_ground(frames[j], tuple(r))
            nodes.append(_Node(w[which], w[0] > 0.5, fresh, _pick(c > 0.5, tuple(g), fresh), j, which, obj.body))
    return nodes


def _next(key, nodes):
    """The present node with the least key above ``key``: (its key, its index in ``nodes`` (float), found)."""
    best, index, found = _BIG, -1.0, False
    for i, nd in enumerate(nodes):
        k = nd.key
        if _static(k) and _static(key) and k <= key:
            continue
        take = _and(nd.present, k > key if not (_static(k) and _static(key)) else True,
                    (k < best) if found is not False else True)
        best = _where(take, k, best)
        index = _where(take, float(i), index)
        found = _or(found, take)
    return best, index, found


def _select(index, nodes, attr):
    """A node attribute (a tuple) of the node at ``index`` (from :func:`_next`)."""
    out = None
    for i, nd in enumerate(nodes):
        v = getattr(nd, attr)
        out = v if out is None else _pick(index == float(i), v, out)
    return out


def _is(index, nodes, test):
    """True when the node at ``index`` passes the static ``test``."""
    out = False
    for i, nd in enumerate(nodes):
        if test(nd):
            out = _or(out, index == float(i))
    return out


def _segments(layout, nodes):
    """The current path's segments: (start node, index of the next node, found, the surface segment of a wrap:
    its arc index j or None, a segment between two points of one wrap object that is not a surface segment)."""
    out = []
    for nd in nodes:
        if nd.wrap is not None and nd.which == 1:          # r1 -> r2 of the same wrap: its surface length
            out.append((nd, None, nd.present, nd.wrap, False))
            continue
        _, index, found = _next(nd.key, nodes)
        same = False
        if nd.wrap is not None:      # r2 of wrap j, then a point of another PathWrap over the same object
            same = _is(index, nodes, lambda m: m.wrap is not None and m.wrap != nd.wrap
                       and _same_object(layout, nd.wrap, m.wrap))
        out.append((nd, index, _and(nd.present, found), None, same))
    return out


def _current_length(layout, nodes, state):
    """calcLengthAfterPathComputation over the stale positions: the straight segments plus each wrap's
    surface length (two points of one wrap object in a row: the second's wrap length, 0 for an r1)."""
    total = 0.0
    for nd, index, on, arc_of, same in _segments(layout, nodes):
        if arc_of is not None:
            total = total + op.where(on, _wrap_fields(state, arc_of)[9], 0.0)
            continue
        seg = _where(same, 0.0, _dist(nd.stale, _select(index, nodes, "stale")))
        total = total + _where(on, seg, 0.0)
    return total


def _cache(state, j, which, cond, fresh):
    """OpenSim's getLocationInGround of wrap j's tangent point ``which`` where ``cond``: cached once."""
    state = list(state)
    base = _HEAD + _WRAP_FIELDS * j
    g, c = (base + 10, base + 16) if which == 1 else (base + 13, base + 17)
    new = _and(cond, _not(state[c] > 0.5))
    for i in range(3):
        state[g + i] = _where(new, fresh[i], state[g + i])
    state[c] = _where(new, 1.0, state[c])
    return tuple(state)


def _cache_node(state, index, nodes, cond):
    """Cache the node at ``index`` (a float from :func:`_next`) where ``cond``."""
    for i, nd in enumerate(nodes):
        if nd.wrap is not None:
            state = _cache(state, nd.wrap, nd.which, _and(cond, index == float(i)), nd.fresh)
    return state


def _wrap_segment(obj, frame, a, b, single_wrap):
    """The wrap object's own wrap of the ground segment a -> b and OpenSim's insideRadius test. On CasADi
    symbols one call of a never-inlined Function per wrap object (its code is generated once, not once per
    segment tried in every pass)."""
    flat = list(a) + list(b) + list(frame[0]) + [c for ax in frame[1] for c in ax]
    if not op.is_symbolic(*flat):
        return _wrap_segment_direct(obj, frame, a, b, single_wrap)
    out = _segment_function(obj, single_wrap)(op.vcat([x * 1.0 for x in flat]))
    o = [out[i] for i in range(out.numel())]
    kind = CylinderWrap if isinstance(obj, WrapCylinder) else EllipsoidWrap
    return kind(o[0], o[1], o[2], o[3], tuple(o[4:7]), tuple(o[7:10]), o[10], o[11]), o[12] > 0.5


@functools.lru_cache(maxsize=None)
def _segment_function(obj, single_wrap):
    """:func:`_wrap_segment_direct` as a never-inlined Function (a, b, frame origin, axes) (18,) -> (the wrap's
    12 fields, inside) (13,)."""
    v = ca.SX.sym("segment", 18)
    e = [v[i] for i in range(18)]
    frame = (tuple(e[6:9]), (tuple(e[9:12]), tuple(e[12:15]), tuple(e[15:18])))
    w, inside = _wrap_segment_direct(obj, frame, tuple(e[0:3]), tuple(e[3:6]), single_wrap)
    out = [w.length, w.straight, w.wrapped, w.status, *w.r1, *w.r2, w.theta, w.arc, inside]
    return ca.Function(casadi_name(f"wrap_segment_{obj.name}"), [v], [ca.vertcat(*[x * 1.0 for x in out])], {"never_inline": True})


def _wrap_segment_direct(obj, frame, a, b, single_wrap):
    la, lb = obj.to_local(frame, a), obj.to_local(frame, b)
    if isinstance(obj, WrapCylinder):
        w = obj.wrap(None, None, a, b, frame, single_wrap=single_wrap)
        inside = _or(obj.inside(la), obj.inside(lb))
    else:
        w = obj.wrap(None, None, a, b, frame)
        A = obj.dimensions
        inside = _or(sum((la[i] / A[i]) ** 2 for i in range(3)) - 1.0 < -0.0001,
                     sum((lb[i] / A[i]) ** 2 for i in range(3)) - 1.0 < -0.0001)
    return w, inside


def _wrap_step(layout, k, points, actives, frames, state, single_wrap):
    """OpenSim's treatment of wrap k in a pass: (new state, result code of its last segment tried)."""
    obj, (lo, hi) = layout.wraps[k]
    base = _HEAD + _WRAP_FIELDS * k
    live = _not(state[2] > 0.5)
    state = list(state)
    old = tuple(state[base:base + _WRAP_FIELDS])
    # 1. out of the current path
    state[base] = op.where(live, 0.0, state[base])
    state = tuple(state)
    # 2. the range's first and last active points
    any_active, k_start, k_end = False, float(hi), float(lo)
    for i in range(hi, lo - 1, -1):
        k_start = _where(actives[i], float(i), k_start)
    for i in range(lo, hi + 1):
        k_end = _where(actives[i], float(i), k_end)
        any_active = _or(any_active, actives[i])
    nodes = _nodes(layout, points, actives, frames, state, skip=k)
    # 3. every segment of the current path from k_start to k_end, wrapped by the object's own routine
    tried = []
    for nd in nodes:
        if nd.which == 1 or (nd.wrap is None and not lo <= nd.key < hi):
            continue
        key = nd.key
        static = _static(key) and _static(k_start) and _static(k_end)
        inrange = _and(live, nd.present, (k_start <= key < k_end) if static else _and(key >= k_start, key < k_end))
        if inrange is False:
            continue
        nk, index, _ = _next(key, nodes)
        if nd.wrap is not None:      # the other end on the same wrap object as this r2: OpenSim skips it
            inrange = _and(inrange, _not(_is(index, nodes, lambda m: m.wrap is not None
                                                 and _same_object(layout, nd.wrap, m.wrap))))
        end_fresh = _select(index, nodes, "fresh")
        w, inside = _wrap_segment(obj, frames[k], nd.fresh, end_fresh, single_wrap)
        tried.append((nd, key, nk, index, inrange, w, inside))
    # the first segment (path order) that meets the object
    found_m, first_m, chosen_m = False, _BIG, None
    for nd, key, nk, index, inrange, w, inside in tried:
        mand = _and(inrange, w.status == MANDATORY)
        take = _and(mand, (key < first_m) if found_m is not False else True)
        entry = (key, nk) + tuple(w.r1) + tuple(w.r2) + (w.arc,)
        chosen_m = entry if chosen_m is None else _pick(take, entry, chosen_m)
        first_m = _where(take, key, first_m)
        found_m = _or(found_m, take)
    # else, of the segments tried before it that wrap, the one whose length grows least (calcPathLengthChange
    # over OpenSim's cached ground positions of the segment's ends)
    found_w, best_key, best_delta, chosen_w = False, _BIG, _BIG, None
    last_key, last_code = -1.0, 0.0
    for nd, key, nk, index, inrange, w, inside in tried:
        before = (key < first_m) if found_m is not False else True
        wrapped = _and(inrange, w.status == WRAPPED, before)
        start = nd.stale
        end = _select(index, nodes, "stale")
        g1, g2 = obj.to_ground(frames[k], tuple(w.r1)), obj.to_ground(frames[k], tuple(w.r2))
        delta = _dist(start, g1) + w.arc + _dist(end, g2) - _dist(start, end)
        if nd.wrap is not None:
            state = _cache(state, nd.wrap, nd.which, wrapped, nd.fresh)
        state = _cache_node(state, index, nodes, wrapped)
        take = _and(wrapped, _or(delta < best_delta, _and(delta == best_delta, key < best_key))
                    if found_w is not False else True)
        entry = (key, nk) + tuple(w.r1) + tuple(w.r2) + (w.arc,)
        chosen_w = entry if chosen_w is None else _pick(take, entry, chosen_w)
        best_key = _where(take, key, best_key)
        best_delta = _where(take, delta, best_delta)
        found_w = _or(found_w, take)
        code = _where(inside, float(INSIDE), w.status * 1.0)
        later = _and(inrange, key > last_key) if not (_static(key) and _static(last_key)) else inrange
        last_code = _where(later, code, last_code)
        last_key = _where(later, key, last_key)
    result = _where(found_m, float(MANDATORY), last_code)
    state = list(state)
    if tried:
        entry = _pick(found_m, chosen_m, chosen_w)
        found = _and(live, any_active, _or(found_m, found_w))
        ks, kn = entry[0], entry[1]
        new = (1.0, ks + (kn - ks) / 3.0, ks + 2.0 * (kn - ks) / 3.0) + tuple(entry[2:9])
        for i in range(10):
            state[base + i] = _where(found, new[i], state[base] if i == 0 else old[i])
    # no active point in the range: OpenSim returns from applyWrapObjects (the path stays as it is)
    state[2] = _where(_and(live, _not(any_active)), 1.0, state[2])
    return tuple(state), result


def _pass(layout, order, points, actives, frames, state, single_wrap):
    """One pass over the wraps in ``order``: (state, the result codes in that order)."""
    results = []
    done = state[0] > 0.5
    old = state
    symbolic = op.is_symbolic(*state, *_flatten(points, actives, frames))
    for k in order:
        if symbolic:        # one Function per wrap, shared by the passes in either order
            out, code = _step_function(layout, k, single_wrap)(op.vcat([x * 1.0 for x in state]),
                                                               op.vcat(_flatten(points, actives, frames)))
            state = tuple(out[i] for i in range(out.numel()))
        else:
            state, code = _wrap_step(layout, k, points, actives, frames, state, single_wrap)
        results.append(code)
    for j in range(len(layout.wraps)):            # calcLengthAfterPathComputation asks every point's location
        w = _wrap_fields(state, j)
        obj = layout.wraps[j][0]
        for which, r in ((1, w[3:6]), (2, w[6:9])):
            state = _cache(state, j, which, w[0] > 0.5, obj.to_ground(frames[j], tuple(r)))
    length = _current_length(layout, _nodes(layout, points, actives, frames, state), state)
    converged = _or(op.fmax(length - state[1], state[1] - length) < LENGTH_CHANGE, state[2] > 0.5)
    state = (converged, _where(converged, state[1], length)) + tuple(state[2:])
    state = tuple(_where(done, a, b) for a, b in zip(old, state))       # a finished state is frozen
    return state, results


@functools.lru_cache(maxsize=None)
def _step_function(layout, k, single_wrap):
    """:func:`_wrap_step` of wrap k as a never-inlined casadi.Function (state, params) -> (state, code)."""
    ns = _HEAD + _WRAP_FIELDS * len(layout.wraps)
    npar = 4 * layout.n + 12 * len(layout.wraps)
    s, p = ca.SX.sym("state", ns), ca.SX.sym("params", npar)
    points, actives, frames = _unflatten(layout, [p[i] for i in range(npar)])
    state, code = _wrap_step(layout, k, points, actives, frames, tuple(s[i] for i in range(ns)), single_wrap)
    return ca.Function(f"wrap_step_{k}", [s, p], [ca.vertcat(*[x * 1.0 for x in state]), code * 1.0],
                       {"never_inline": True})


def _flatten(points, actives, frames):
    params = [c for p in points for c in p] + [1.0 if a is True else a * 1.0 for a in actives]
    for origin, axes in frames:
        params += list(origin) + [c for ax in axes for c in ax]
    return params


def _unflatten(layout, params):
    n = layout.n
    points = [tuple(params[3 * i:3 * i + 3]) for i in range(n)]
    actives = [params[3 * n + i] > 0.5 if layout.conditional[i] else True for i in range(n)]
    frames, at = [], 4 * n
    for _ in layout.wraps:
        f = params[at:at + 12]
        frames.append((tuple(f[0:3]), (tuple(f[3:6]), tuple(f[6:9]), tuple(f[9:12]))))
        at += 12
    return points, actives, frames


@functools.lru_cache(maxsize=None)
def _pass_function(layout, order, single_wrap):
    """:func:`_pass` as a never-inlined casadi.Function (state, params) -> (state, results)."""
    ns = _HEAD + _WRAP_FIELDS * len(layout.wraps)
    npar = 4 * layout.n + 12 * len(layout.wraps)
    s, p = ca.SX.sym("state", ns), ca.SX.sym("params", npar)
    points, actives, frames = _unflatten(layout, [p[i] for i in range(npar)])
    state, results = _pass(layout, order, points, actives, frames, tuple(s[i] for i in range(ns)), single_wrap)
    return ca.Function("wrap_pass", [s, p], [ca.vertcat(*[x * 1.0 for x in state]),
                                             ca.vertcat(*[r * 1.0 for r in results])], {"never_inline": True})


def _run_pass(layout, order, points, actives, frames, state, single_wrap):
    params = _flatten(points, actives, frames)
    if not op.is_symbolic(*params, *state):
        return _pass(layout, order, points, actives, frames, state, single_wrap)
    out, res = _pass_function(layout, order, single_wrap)(op.vcat([x * 1.0 for x in state]), op.vcat(params))
    return tuple(out[i] for i in range(out.numel())), [res[i] for i in range(res.numel())]


def wrap_passes(layout, points, actives, frames, single_wrap=False):
    """OpenSim's passes (module docstring) over a path ``layout`` with ground ``points`` (n, 3), ``actives``
    (n: True or a condition) and wrap ``frames``: the final state (head, then per wrap: present, key1,
    key2, r1 (3), r2 (3) in the wrap object's frame, arc)."""
    K = len(layout.wraps)
    state = (False, _BIG, 0.0) + (0.0,) * (_WRAP_FIELDS * K)
    normal = tuple(range(K))
    state, results = _run_pass(layout, normal, points, actives, frames, state, single_wrap)
    swapped = False
    if layout.swappable and K >= 2:
        swapped = _and(_not(state[0] > 0.5), results[0] == 0.0, results[1] == float(INSIDE))
        base = _HEAD
        state = tuple(_where(swapped, 0.0, x) if i == base else x for i, x in enumerate(state))
    swap = (1, 0) + tuple(range(2, K))
    symbolic = op.is_symbolic(*state, *_flatten(points, actives, frames))
    if not symbolic:
        for _ in range(MAX_PASSES - 1):
            if _all(state[0] > 0.5):
                break
            order = swap if (swapped is not False and bool(swapped)) else normal
            state, _ = _pass(layout, order, points, actives, frames, state, single_wrap)
        return state
    params = _flatten(points, actives, frames)
    state = tuple(x * 1.0 for x in state) + (swapped * 1.0,)
    return _symbolic_passes(layout, single_wrap, state, params)[:-1]


@functools.lru_cache(maxsize=None)
def _passes_after_first(layout, single_wrap):
    """Passes 2 .. 8 as one Function (state + swapped flag, params) -> same; a pass is one Switch: the pass in
    OpenSim's order, in the swapped order, or (done) nothing."""
    from .wrap_ellipsoid import _switch
    K = len(layout.wraps)
    ns = _HEAD + _WRAP_FIELDS * K
    npar = 4 * layout.n + 12 * K
    s, p = ca.SX.sym("state", ns + 1), ca.SX.sym("params", npar)
    cases = [_pass_function(layout, tuple(range(K)), single_wrap)]
    if layout.swappable and K >= 2:
        cases.append(_pass_function(layout, (1, 0) + tuple(range(2, K)), single_wrap))
    xs, ps = ca.SX.sym("x", ns), ca.SX.sym("ps", npar)
    same = ca.Function("wrap_pass_done", [xs, ps], [xs * 1.0, ca.DM.zeros(K, 1)])
    one_pass = _switch("wrap_pass_or_skip", cases, same)
    state, swapped = s[:ns], s[ns]
    for _ in range(MAX_PASSES - 1):
        index = op.where(state[0] > 0.5, float(len(cases)), swapped if len(cases) > 1 else 0.0)
        state, _ = one_pass(index, state, p)
    return ca.Function("wrap_passes_2_8", [s, p], [ca.vertcat(state, swapped)], {"never_inline": True})


def _symbolic_passes(layout, single_wrap, state, params):
    out = _passes_after_first(layout, single_wrap)(op.vcat(state), op.vcat(params))
    return tuple(out[i] for i in range(out.numel()))


def several_wraps_length(path, skeleton, q, tangent_q=None, hold=None):
    """l_MT(q), m, of a path with several PathWraps: OpenSim's current path after its passes.

    OpenSim measures the path (calcLengthAfterPathComputation, calcPathLengthChange, the directions of
    produceForces) with ``Point::getLocationInGround``, a cache filled the first time a point is asked for
    in a computation: a tangent point moved by a later pass keeps its ground position of then (its
    body-frame location, used by the wrap routines and for the forces, is the new one). myodyn keeps the
    same stale positions. With ``tangent_q`` the passes run at ``tangent_q``; the value is the same, and
    its derivative in q at q = tangent_q is OpenSim's moment arm: each straight segment between points on
    different bodies contributes d . (B(q) - A(q)), d the unit vector between the stale positions and
    A, B the points' fresh body-frame locations (tangent points fixed in their wrap objects' bodies)
    moved with q; the surface lengths are held constant.

    ``hold``: with ``tangent_q``, a function applied to the passes' final state (a tuple) before use
    (``system._path_jacobian`` and ``system._held_path`` hold every wrap's result this way, so CasADi never
    evaluates the passes' derivative Functions)."""
    layout = path.wrap_layout()
    at = q if tangent_q is None else tangent_q
    points = [p.position(skeleton, at) for p in path.points]
    actives = [True if a is None else a for a in (p.active(skeleton, at) for p in path.points)]
    frames = [obj.frame(skeleton, at) for obj, _ in layout.wraps]
    state = wrap_passes(layout, points, actives, frames, single_wrap=path.wrap_set_size <= 1)
    if tangent_q is not None and hold is not None:
        state = hold(tuple(state))
    nodes = _nodes(layout, points, actives, frames, state)
    length = _current_length(layout, nodes, state)
    if tangent_q is None:
        return length
    points_q = [p.position(skeleton, q) for p in path.points]
    frames_q = [obj.frame(skeleton, q) for obj, _ in layout.wraps]
    moved = _nodes(layout, points_q, actives, frames_q, state)
    for (nd, index, on, arc_of, same), nq in zip(_segments(layout, nodes), moved):
        if arc_of is not None:
            continue
        other = _is(index, nodes, lambda m: m.body != nd.body)        # produceForces: different bodies only
        d = _sub(_select(index, nodes, "stale"), nd.stale)
        dn = _dist(d, (0.0, 0.0, 0.0))
        unit = tuple(x / _where(dn > 0.0, dn, 1.0) for x in d)
        now = _sub(_select(index, moved, "fresh"), nq.fresh)
        then = _sub(_select(index, nodes, "fresh"), nd.fresh)
        change = sum(u * (a - b) for u, a, b in zip(unit, now, then))
        length = length + _where(_and(on, other, _not(same)), change, 0.0)
    return length


def _sub(a, b):
    return tuple(x - y for x, y in zip(a, b))


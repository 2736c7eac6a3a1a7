"""Damped fiber velocity of the Millard 2012 curves: k f_V(v) + beta v = target solved in the
Bezier parameter (Millard2012Curves.damped_fiber_velocity, QuinticBezierCurve.solve_damped).

The reference root is brentq (xtol 1e-15) on the forward curve, evaluated independently of
myodyn's unrolled solves: de Casteljau on the control points and brentq for u. Its own error
is the conditioning eps |target| / (k f_V' + beta) (<= 3e-13 here), so 1e-12 relative is the
bar for v (and 1e-12 for f_V).
"""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import brentq

from myodyn.muscle import musculotendon
from myodyn.muscle.curves import Millard2012Curves, millard2012

DAMPED = Millard2012Curves()
KS = [0.0, 1e-6, 0.05, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5]
BETAS = [0.01, 0.1, 1.0]
TOL = 1e-12


# ------------------------------------------------------------------------------------------
# Independent reference: forward curve by de Casteljau + brentq, root by brentq
# ------------------------------------------------------------------------------------------

def _bezier(p, u):
    q = list(p)
    for n in range(5, 0, -1):
        q = [a + u * (b - a) for a, b in zip(q[:n], q[1:n + 1])]
    return q[0]


def _forward(curve, v):
    """y(v) of the chain (and its lines outside), with x(u) = v solved by brentq."""
    if v <= curve.x_min:
        return curve.y_at_min + curve.slope_at_min * (v - curve.x_min)
    if v >= curve.x_max:
        return curve.y_at_max + curve.slope_at_max * (v - curve.x_max)
    for xp, yp in zip(curve.x_points, curve.y_points):
        if v <= xp[5]:
            u = brentq(lambda u: _bezier(xp, u) - v, 0.0, 1.0, xtol=1e-16, rtol=8.9e-16)
            return _bezier(yp, u)
    raise AssertionError("unreachable")


def _root(curve, k, beta, target):
    def g(v):
        return k * _forward(curve, v) + beta * v - target
    lo, hi = -2.0, 2.0
    while g(lo) > 0:
        lo *= 2.0
    while g(hi) < 0:
        hi *= 2.0
    return brentq(g, lo, hi, xtol=1e-15, rtol=8.9e-16)


def _velocities(curve):
    """Both lines, three points inside every segment, the joints and 1e-9 / 1e-6 beside them."""
    joints = [p[0] for p in curve.x_points] + [curve.x_points[-1][5]]
    vs = [-40.0, -3.0, -1.5, joints[0] - 1e-3, joints[-1] + 1e-3, 1.5, 3.0, 40.0]
    for a, b in zip(joints[:-1], joints[1:]):
        vs += [a + f * (b - a) for f in (0.1, 0.5, 0.9)]
    for j in joints:
        vs += [j + d for d in (-1e-6, -1e-9, 0.0, 1e-9, 1e-6)]
    return sorted(vs)


def _cases(curve, ks, betas):
    """(k, beta, target, v*, f_V(v*)) with targets from the velocities above and v* by brentq."""
    out = []
    for k in ks:
        for beta in betas:
            for v in _velocities(curve):
                target = k * _forward(curve, v) + beta * v
                root = _root(curve, k, beta, target)
                out.append((k, beta, target, root, _forward(curve, root)))
    return np.array(out)


@pytest.fixture(scope="module")
def cases():
    return _cases(DAMPED.force_velocity_curve, KS, BETAS)


def _check(v, f_V, ref, tol=TOL):
    k, beta, target, v_ref, f_ref = ref.T
    err_v = np.abs(v - v_ref) / np.maximum(1.0, np.abs(v_ref))
    err_f = np.abs(f_V - f_ref)
    i, j = np.argmax(err_v), np.argmax(err_f)
    assert err_v[i] <= tol, f"v off by {err_v[i]:.3g} at k={k[i]}, beta={beta[i]}, v*={v_ref[i]!r}"
    assert err_f[j] <= tol, f"f_V off by {err_f[j]:.3g} at k={k[j]}, beta={beta[j]}, v*={v_ref[j]!r}"


# ------------------------------------------------------------------------------------------
# Exactness
# ------------------------------------------------------------------------------------------

def test_reference_evaluator_is_the_curve():
    curve = DAMPED.force_velocity_curve
    for v in np.linspace(-1.3, 1.3, 53):
        assert abs(_forward(curve, v) - DAMPED.force_velocity(v)) <= 1e-14


def test_cases_cover_every_region(cases):
    v = cases[:, 3]
    joints = [-1.0, -0.9, 0.0, 0.9, 1.0]
    counts = np.histogram(v, bins=[-np.inf] + joints + [np.inf])[0]
    assert np.all(counts > 0), counts


def test_floats_match_brentq(cases):
    out = np.array([DAMPED.damped_fiber_velocity(k, beta, t) for k, beta, t in cases[:, :3]])
    assert all(isinstance(x, float) for x in DAMPED.damped_fiber_velocity(0.5, 0.1, 0.3))
    _check(out[:, 0], out[:, 1], cases)


def test_arrays_match_brentq_and_floats(cases):
    k, beta, t = cases[:, :3].T
    v, f_V = DAMPED.damped_fiber_velocity(k, beta, t)
    assert v.shape == f_V.shape == k.shape
    _check(v, f_V, cases)
    floats = np.array([DAMPED.damped_fiber_velocity(*c) for c in cases[::7, :3]])
    np.testing.assert_array_equal(floats[:, 0], v[::7])
    np.testing.assert_array_equal(floats[:, 1], f_V[::7])
    # broadcasting a scalar k and beta over targets
    v2, f2 = DAMPED.damped_fiber_velocity(0.5, 0.1, np.array([-0.3, 0.0, 0.6]))
    assert v2.shape == (3,)
    np.testing.assert_array_equal(v2, [DAMPED.damped_fiber_velocity(0.5, 0.1, x)[0] for x in (-0.3, 0.0, 0.6)])


def _sx_function(curves=DAMPED):
    k, beta, t = ca.SX.sym("k"), ca.SX.sym("beta"), ca.SX.sym("target")
    v, f_V = curves.damped_fiber_velocity(k, beta, t)
    return ca.Function("damped", [k, beta, t], [v, f_V])


def test_casadi_matches_floats(cases):
    F = _sx_function().map(len(cases))
    v, f_V = (np.asarray(x).ravel() for x in F(*cases[:, :3].T))
    _check(v, f_V, cases)
    floats = np.array([DAMPED.damped_fiber_velocity(*c) for c in cases[:, :3]])
    np.testing.assert_allclose(v, floats[:, 0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(f_V, floats[:, 1], rtol=0, atol=1e-15)


def test_small_damping():
    """beta = 0.001, OpenSim's smallest damped value: the worst conditioned case."""
    ref = _cases(DAMPED.force_velocity_curve, [0.0, 0.3, 1.0, 1.5], [0.001])
    v, f_V = DAMPED.damped_fiber_velocity(*ref[:, :3].T)
    _check(v, f_V, ref)


@pytest.mark.parametrize("params", [
    dict(concentric_curviness=0.0, eccentric_curviness=0.0),
    dict(concentric_curviness=1.0, eccentric_curviness=1.0),
    dict(isometric_slope=1.5, max_eccentric_velocity_force_multiplier=1.8),
    dict(isometric_slope=10.0, concentric_slope_near_vmax=0.9, eccentric_slope_near_vmax=0.35),
    "undamped",
], ids=["curviness0", "curviness1", "flat", "steep", "end_slopes"])
def test_other_curve_parameters(params):
    curves = DAMPED.opensim_undamped() if params == "undamped" else Millard2012Curves(**params)
    ref = _cases(curves.force_velocity_curve, [0.0, 0.1, 0.5, 1.0, 1.5], [0.001, 0.01, 0.1, 1.0])
    v, f_V = curves.damped_fiber_velocity(*ref[:, :3].T)
    _check(v, f_V, ref)


@pytest.mark.parametrize("params", [{}, dict(concentric_curviness=0.0, eccentric_curviness=0.0),
                                    dict(concentric_curviness=1.0, eccentric_curviness=1.0)],
                         ids=["default", "curviness0", "curviness1"])
def test_dense_grid(params):
    """Targets made from a dense grid of v (k f_V(v) + beta v, so v is the root up to the
    target's rounding): 2401 v x 31 k x 4 beta. Four Halley steps fail this (curviness 0, 1)."""
    curves = Millard2012Curves(**params)
    k, beta, v = (x.ravel() for x in np.meshgrid(np.linspace(0.0, 1.5, 31), [0.001, 0.01, 0.1, 1.0],
                                                np.linspace(-1.2, 1.2, 2401), indexing="ij"))
    f_V = curves.force_velocity(v)
    v_out, f_out = curves.damped_fiber_velocity(k, beta, k * f_V + beta * v)
    err = np.abs(v_out - v) / np.maximum(1.0, np.abs(v))
    assert err.max() <= TOL, (err.max(), k[err.argmax()], beta[err.argmax()], v[err.argmax()])
    assert np.abs(f_out - f_V).max() <= TOL


def test_residual_and_continuity_at_joints():
    """At a joint the root is the joint itself, approached from either segment."""
    curve = DAMPED.force_velocity_curve
    for k in (0.0, 0.4, 1.2):
        for beta in BETAS:
            for j in [p[0] for p in curve.x_points] + [curve.x_max]:
                t = k * DAMPED.force_velocity(j) + beta * j
                for target in (np.nextafter(t, -np.inf), t, np.nextafter(t, np.inf)):
                    v, f_V = DAMPED.damped_fiber_velocity(k, beta, target)
                    assert abs(v - j) <= 1e-13
                    assert abs(k * f_V + beta * v - target) <= 5e-15


def test_zero_activation_is_pure_damping():
    for t in (-0.5, -0.05, 0.0, 0.02, 0.5):
        v, f_V = DAMPED.damped_fiber_velocity(0.0, 0.1, t)
        assert abs(v - 10.0 * t) <= 1e-14 * max(1.0, abs(v))
        assert abs(f_V - DAMPED.force_velocity(10.0 * t)) <= 1e-13


# ------------------------------------------------------------------------------------------
# Derivatives (CasADi AD)
# ------------------------------------------------------------------------------------------

def test_casadi_derivatives():
    k, beta, t = ca.SX.sym("k"), ca.SX.sym("beta"), ca.SX.sym("target")
    v, f_V = DAMPED.damped_fiber_velocity(k, beta, t)
    J = ca.Function("J", [k, beta, t], [ca.jacobian(ca.vertcat(v, f_V), ca.vertcat(k, beta, t))])
    F = ca.Function("F", [k, beta, t], [v, f_V])
    for kk in (0.0, 0.3, 1.0, 1.5):
        for bb in BETAS:
            for vv in (-2.0, -0.97, -0.93, -0.5, -0.05, 0.04, 0.5, 0.93, 0.97, 2.0):
                tt = kk * DAMPED.force_velocity(vv) + bb * vv
                vs, fs = DAMPED.damped_fiber_velocity(kk, bb, tt)
                slope = DAMPED.force_velocity_derivative(vs)
                den = kk * slope + bb
                jac = np.asarray(J(kk, bb, tt))
                # implicit function theorem on k f_V(v) + beta v = target
                expected = np.array([[-fs / den, -vs / den, 1.0 / den],
                                     [-fs * slope / den, -vs * slope / den, slope / den]])
                np.testing.assert_allclose(jac, expected, rtol=1e-9, atol=1e-12, err_msg=f"k={kk} beta={bb} v={vv}")
                # and central differences of the float solve (target step moving v by ~1e-6)
                h = 1e-6 * den
                fd = (np.array(DAMPED.damped_fiber_velocity(kk, bb, tt + h))
                      - np.array(DAMPED.damped_fiber_velocity(kk, bb, tt - h))) / (2 * h)
                np.testing.assert_allclose(jac[:, 2], fd, rtol=1e-6, atol=1e-8)
                np.testing.assert_allclose([float(x) for x in F(kk, bb, tt)], [vs, fs], rtol=0, atol=1e-15)


# ------------------------------------------------------------------------------------------
# Size and use by the muscle
# ------------------------------------------------------------------------------------------

def test_small_expression():
    n = _sx_function().n_instructions()
    assert n < 500, n


def test_small_derivative():
    """Only the last Newton step is differentiated (the Halley steps are held constant), so
    the solve with its first derivatives stays far below AD through every step (~1260)."""
    k, beta, t = ca.SX.sym("k"), ca.SX.sym("beta"), ca.SX.sym("target")
    out = ca.vertcat(*DAMPED.damped_fiber_velocity(k, beta, t))
    n = ca.Function("J", [k, beta, t], [out, ca.jacobian(out, ca.vertcat(k, beta, t))]).n_instructions()
    assert n < 650, n


def test_held_for_derivatives_is_a_stop_gradient():
    u = ca.SX.sym("u")
    held = millard2012.held_for_derivatives(ca.sin(u) ** 2)
    assert ca.jacobian(held, u).nnz() == 0 or float(ca.Function("d", [u], [ca.jacobian(held, u)])(0.3)) == 0.0
    for x in (0.0, 1e-300, 1e-17, 0.3, 0.5, 1.0 - 2.0 ** -53, 1.0):
        h = millard2012.held_for_derivatives(x)
        assert 0.0 <= x - h < 2.0 ** -52 and h == np.floor(h * 2.0 ** 52) * 2.0 ** -52


def test_musculotendon_uses_it():
    """FiberLength with damping calls the curve set's solver: the force balance holds exactly."""
    class _Muscle:
        curves = DAMPED
        optimal_fiber_length = 0.14
        max_contraction_velocity = 10.0

    m = _Muscle()
    a, l_M, cos_a, F_T = 0.6, 0.15, 0.98, 0.5
    f_L, f_PE, f_V, v_tilde, v_M = musculotendon._damped_fiber_velocity(m, a, l_M, cos_a, F_T, 0.1, 6)
    target = F_T / cos_a - f_PE
    assert abs(a * f_L * f_V + 0.1 * v_tilde - target) <= 1e-15
    v_ref, f_ref = DAMPED.damped_fiber_velocity(a * f_L, 0.1, target)
    assert v_tilde == v_ref and f_V == f_ref
    assert v_M == v_tilde * 10.0 * 0.14

"""Constant-width pennation (Zajac 1989; OpenSim MuscleFixedWidthPennationModel).

The fiber keeps the parallelogram height h = l_opt sin(alpha_0), so sin(alpha) = h / l_M and
the projection on the tendon line is l_M cos(alpha). All identities are exact: 1e-12 relative.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from myodyn.muscle.pennation import cos_pennation, fiber_length_from_projection, fiber_width, projected_fiber_length

L_OPT = 0.14  # m
ANGLES = [0.0, math.radians(5.0), math.radians(15.0), math.radians(30.0), math.radians(60.0)]


@pytest.mark.parametrize("alpha0", ANGLES)
def test_width_is_optimal_length_times_sin_alpha0(alpha0):
    assert fiber_width(L_OPT, alpha0) == pytest.approx(L_OPT * math.sin(alpha0), rel=1e-15, abs=0.0)


@pytest.mark.parametrize("alpha0", ANGLES)
def test_at_optimal_length_the_angle_is_alpha0(alpha0):
    """cos(alpha(l_opt)) = cos(alpha_0) and the projection is l_opt cos(alpha_0)."""
    h = fiber_width(L_OPT, alpha0)
    assert cos_pennation(L_OPT, h) == pytest.approx(math.cos(alpha0), rel=1e-12)
    assert projected_fiber_length(L_OPT, h) == pytest.approx(L_OPT * math.cos(alpha0), rel=1e-12)


def test_zero_pennation_fiber_lies_along_the_tendon():
    h = fiber_width(L_OPT, 0.0)
    assert h == 0.0
    for l_M in (0.05, 0.14, 0.3):
        assert cos_pennation(l_M, h) == 1.0
        assert projected_fiber_length(l_M, h) == pytest.approx(l_M, rel=1e-15)


@pytest.mark.parametrize("alpha0", ANGLES[1:])
def test_width_is_constant_as_the_fiber_changes_length(alpha0):
    """For every fiber length: l_M sin(alpha) = h and (l_M cos(alpha))^2 + h^2 = l_M^2."""
    h = fiber_width(L_OPT, alpha0)
    l_M = np.linspace(1.05 * h, 2.0 * L_OPT, 50)
    cos_a = cos_pennation(l_M, h)
    np.testing.assert_allclose(l_M * np.sqrt(1.0 - cos_a ** 2), h, rtol=1e-9)
    np.testing.assert_allclose(projected_fiber_length(l_M, h) ** 2 + h ** 2, l_M ** 2, rtol=1e-12)
    np.testing.assert_allclose(projected_fiber_length(l_M, h), l_M * cos_a, rtol=1e-12)


@pytest.mark.parametrize("alpha0", ANGLES[1:])
def test_angle_is_opensims_asin_of_width_over_length(alpha0):
    """OpenSim: alpha = asin(h / l_M)."""
    h = fiber_width(L_OPT, alpha0)
    for l_M in (0.5 * L_OPT, L_OPT, 1.5 * L_OPT):
        if l_M > h:
            assert cos_pennation(l_M, h) == pytest.approx(math.cos(math.asin(h / l_M)), rel=1e-12)


@pytest.mark.parametrize("alpha0", ANGLES[1:])
def test_shorter_fibers_are_more_pennate(alpha0):
    h = fiber_width(L_OPT, alpha0)
    cos_a = cos_pennation(np.linspace(1.01 * h, 2.0 * L_OPT, 100), h)
    assert np.all(np.diff(cos_a) > 0.0)


@pytest.mark.parametrize("alpha0", ANGLES)
def test_projection_and_fiber_length_are_inverse(alpha0):
    h = fiber_width(L_OPT, alpha0)
    l_M = np.linspace(max(1.01 * h, 0.02), 0.3, 50)
    np.testing.assert_allclose(fiber_length_from_projection(projected_fiber_length(l_M, h), h), l_M, rtol=1e-12)
    x = np.linspace(0.01, 0.3, 50)
    np.testing.assert_allclose(projected_fiber_length(fiber_length_from_projection(x, h), h), x, rtol=1e-12)


@pytest.mark.parametrize("alpha0", ANGLES[1:])
def test_fiber_velocity_is_projected_velocity_times_cos(alpha0):
    """d(projection)/d(l_M) = 1/cos(alpha): the fiber velocity along the tendon is v_M / cos(alpha)
    (OpenSim's v_M_AT = v_M / cos(alpha)); checked by automatic differentiation."""
    h = fiber_width(L_OPT, alpha0)
    l = ca.SX.sym("l")
    d_projection = ca.Function("dx", [l], [ca.jacobian(projected_fiber_length(l, h), l)])
    for l_M in (1.1 * h, L_OPT, 1.3 * L_OPT):   # fiber lengths above the width
        assert float(d_projection(l_M)) == pytest.approx(1.0 / cos_pennation(l_M, h), rel=1e-12)


def test_pennation_functions_accept_casadi_symbols():
    h = fiber_width(L_OPT, math.radians(20.0))
    l = ca.SX.sym("l")
    f = ca.Function("p", [l], [projected_fiber_length(l, h), fiber_length_from_projection(l, h), cos_pennation(l, h)])
    for l_M in (0.1, 0.14, 0.2):
        values = [float(v) for v in f(l_M)]
        expected = [projected_fiber_length(l_M, h), fiber_length_from_projection(l_M, h), cos_pennation(l_M, h)]
        assert values == pytest.approx(expected, rel=1e-14)
    alpha = ca.SX.sym("alpha")
    width = ca.Function("h", [alpha], [fiber_width(L_OPT, alpha)])
    assert float(width(0.3)) == pytest.approx(fiber_width(L_OPT, 0.3), rel=1e-15)

"""Passive joint moments: CoordinateLimitForce (OpenSim) and SpringGeneralizedForce.

Reference moments are the OpenSim 4.6 vectors for the elbow_limit force of the elbow models
(/work/notes/opensim_formulas.md §3), printed to 10 decimals: compared at 1e-10 absolute.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from myodyn.errors import ModelError
from myodyn.forces import CoordinateLimitForce, SpringGeneralizedForce, smooth_step

PER_DEG = 180.0 / math.pi  # N m/deg -> N m/rad, N m/(deg/s) -> N m s/rad
OSIM_ABS = 1e-10


def elbow_limit(**overrides):
    """The elbow models' limit force, with OpenSim's per-degree file values converted to SI."""
    values = dict(name="elbow_limit", coordinate="elbow_flexion",
                  upper_stiffness=5.0 * PER_DEG, upper_limit=math.radians(140.0),
                  lower_stiffness=5.0 * PER_DEG, lower_limit=math.radians(5.0),
                  damping=0.05 * PER_DEG, transition=math.radians(5.0))
    values.update(overrides)
    return CoordinateLimitForce(**values)


# q (deg) -> moment (N m) at q' = 0, +1, -1 rad/s (notes §3)
ELBOW_LIMIT_VECTORS = [
    (-5.0, 50.0, 47.1352110243, 52.8647889757),
    (0.0, 25.0, 22.1352110243, 27.8647889757),
    (2.0, 10.2384, 8.28300963678, 12.1937903632),
    (2.5, 6.25, 4.81760551217, 7.68239448783),
    (3.0, 3.1744, 2.26500138757, 4.08379861243),
    (5.0, 0.0, 0.0, 0.0),
    (6.0, 0.0, 0.0, 0.0),
    (100.0, 0.0, 0.0, 0.0),
    (140.0, 0.0, 0.0, 0.0),
    (142.0, -3.1744, -4.08379861243, -2.26500138757),
    (142.5, -6.25, -7.68239448783, -4.81760551217),
    (145.0, -25.0, -27.8647889757, -22.1352110243),
    (150.0, -50.0, -52.8647889757, -47.1352110243),
]


@pytest.mark.parametrize("q_deg, m0, m_plus, m_minus", ELBOW_LIMIT_VECTORS)
def test_elbow_limit_moment_matches_opensim(q_deg, m0, m_plus, m_minus):
    force = elbow_limit()
    q = math.radians(q_deg)
    assert force.moment(q, 0.0) == pytest.approx(m0, abs=OSIM_ABS)
    assert force.moment(q, 1.0) == pytest.approx(m_plus, abs=OSIM_ABS)
    assert force.moment(q, -1.0) == pytest.approx(m_minus, abs=OSIM_ABS)


def test_fully_engaged_limit_is_a_linear_spring_and_damper():
    """Beyond limit + transition: M = -K (q - q_limit) - c q' with the full K and c."""
    force = elbow_limit()
    K, c = 5.0 * PER_DEG, 0.05 * PER_DEG
    for q_deg, limit in ((150.0, 140.0), (160.0, 140.0), (-5.0, 5.0), (-20.0, 5.0)):
        q, ql = math.radians(q_deg), math.radians(limit)
        for qd in (-2.0, 0.0, 3.0):
            assert force.moment(q, qd) == pytest.approx(-K * (q - ql) - c * qd, rel=1e-13)


def test_limit_moment_is_zero_between_limits_whatever_the_velocity():
    force = elbow_limit()
    for q in np.radians(np.linspace(5.0, 140.0, 28)):
        for qd in (-10.0, 0.0, 10.0):
            assert force.moment(q, qd) == 0.0


def test_limit_moment_restores_towards_the_range():
    """Static moment is positive below the lower limit and negative above the upper one."""
    force = elbow_limit()
    below = np.radians(np.linspace(-30.0, 4.9, 50))
    above = np.radians(np.linspace(140.1, 170.0, 50))
    assert np.all(force.moment(below, 0.0) > 0.0)
    assert np.all(force.moment(above, 0.0) < 0.0)


def test_limit_damping_opposes_velocity_in_both_zones():
    force = elbow_limit()
    for q in np.radians([2.0, 3.0, 142.0, 150.0]):
        for qd in (-1.0, 1.0):
            damping = force.moment(q, qd) - force.moment(q, 0.0)
            assert damping * qd < 0.0


def test_limit_moment_is_unit_invariant():
    """K_deg (q_deg - limit_deg) = K_rad (q_rad - limit_rad): a force built in degrees with
    per-degree constants gives the same moment at the same angle given in degrees."""
    in_degrees = CoordinateLimitForce("d", "q", 5.0, 140.0, 5.0, 5.0, 0.05, 5.0)
    in_radians = elbow_limit()
    for q_deg in (-5.0, 2.0, 3.0, 142.0, 150.0):
        # velocity in deg/s: 1 rad/s = PER_DEG deg/s
        assert in_degrees.moment(q_deg, PER_DEG) == pytest.approx(in_radians.moment(math.radians(q_deg), 1.0), rel=1e-12)


def test_different_lower_and_upper_stiffness():
    force = elbow_limit(lower_stiffness=2.0, upper_stiffness=7.0)
    q_lo, q_up = math.radians(5.0), math.radians(140.0)
    w = math.radians(5.0)
    assert force.moment(q_lo - 2 * w, 0.0) == pytest.approx(2.0 * 2 * w, rel=1e-13)
    assert force.moment(q_up + 2 * w, 0.0) == pytest.approx(-7.0 * 2 * w, rel=1e-13)


def test_limit_moment_accepts_float_array_and_casadi_symbols():
    force = elbow_limit()
    q_values = np.radians([-5.0, 2.0, 3.0, 60.0, 142.0, 150.0])
    qd_values = np.array([1.0, -1.0, 0.5, 2.0, -0.3, 0.0])
    floats = np.array([float(force.moment(q, qd)) for q, qd in zip(q_values, qd_values)])
    np.testing.assert_allclose(force.moment(q_values, qd_values), floats, rtol=1e-14, atol=1e-14)
    q, qd = ca.SX.sym("q"), ca.SX.sym("qd")
    f = ca.Function("M", [q, qd], [force.moment(q, qd)])
    for q_value, qd_value, expected in zip(q_values, qd_values, floats):
        assert float(f(q_value, qd_value)) == pytest.approx(expected, rel=1e-13, abs=1e-13)


# --------------------------------------------------------------------------------------------
# smooth_step (SimTK::Function::Step)
# --------------------------------------------------------------------------------------------

def test_smooth_step_end_values():
    assert smooth_step(-1.0, 0.0, 2.0) == 0.0
    assert smooth_step(0.0, 0.0, 2.0) == 0.0
    assert smooth_step(2.0, 0.0, 2.0) == 1.0
    assert smooth_step(5.0, 0.0, 2.0) == 1.0
    assert smooth_step(-1.0, 0.0, 2.0, 3.0, -1.0) == 3.0
    assert smooth_step(5.0, 0.0, 2.0, 3.0, -1.0) == -1.0


def test_smooth_step_interior_is_the_quintic():
    """s^3 (10 - 15 s + 6 s^2): 1/2 at the midpoint, 0.103515625 at s = 1/4."""
    assert smooth_step(1.0, 0.0, 2.0) == pytest.approx(0.5, abs=1e-15)
    assert smooth_step(0.5, 0.0, 2.0) == pytest.approx(0.103515625, abs=1e-15)
    assert smooth_step(0.5, 0.0, 2.0, 1.0, 0.0) == pytest.approx(1.0 - 0.103515625, abs=1e-15)
    # decreasing step, as used for the lower limit
    assert smooth_step(1.5, 0.0, 2.0, 1.0, 0.0) == pytest.approx(0.103515625, abs=1e-15)


def test_smooth_step_is_monotonic():
    x = np.linspace(-1.0, 3.0, 401)
    assert np.all(np.diff(smooth_step(x, 0.0, 2.0)) >= 0.0)
    assert np.all(np.diff(smooth_step(x, 0.0, 2.0, 1.0, 0.0)) <= 0.0)


@pytest.mark.parametrize("x_end", [0.0, 2.0])
def test_smooth_step_is_twice_continuously_differentiable_at_its_ends(x_end):
    """Value, slope and curvature match the constant sides at x0 and x1 (C2)."""
    x = ca.SX.sym("x")
    y = smooth_step(x, 0.0, 2.0)
    dy = ca.jacobian(y, x)
    f = ca.Function("f", [x], [y, dy, ca.jacobian(dy, x)])
    delta = 1e-6
    for side in (-delta, delta):
        y_v, dy_v, d2y_v = (float(v) for v in f(x_end + side))
        assert y_v == pytest.approx(x_end / 2.0, abs=1e-15)      # |y - end| ~ 10 s^3 = 1e-17
        assert dy_v == pytest.approx(0.0, abs=1e-10)              # ~ 15 s^2 = 4e-12
        assert d2y_v == pytest.approx(0.0, abs=1e-4)              # ~ 15 s = 8e-6


# --------------------------------------------------------------------------------------------
# SpringGeneralizedForce
# --------------------------------------------------------------------------------------------

def test_spring_moment_is_linear_spring_and_damper():
    spring = SpringGeneralizedForce("s", "elbow_flexion", stiffness=3.0, rest_length=0.5, viscosity=0.2)
    assert spring.moment(0.5, 0.0) == 0.0
    assert spring.moment(1.5, 0.0) == pytest.approx(-3.0, rel=1e-15)
    assert spring.moment(0.0, 2.0) == pytest.approx(1.5 - 0.4, rel=1e-15)


def test_spring_defaults_to_no_moment():
    spring = SpringGeneralizedForce("s", "q")
    assert spring.moment(1.0, 1.0) == 0.0


def test_spring_accepts_casadi_symbols():
    spring = SpringGeneralizedForce("s", "q", stiffness=3.0, rest_length=0.5, viscosity=0.2)
    q, qd = ca.SX.sym("q"), ca.SX.sym("qd")
    f = ca.Function("M", [q, qd], [spring.moment(q, qd)])
    assert float(f(0.0, 2.0)) == pytest.approx(spring.moment(0.0, 2.0), rel=1e-15)


# --------------------------------------------------------------------------------------------
# Bad parameters
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("field", ["upper_stiffness", "lower_stiffness", "damping"])
def test_limit_force_rejects_negative_coefficients(field):
    with pytest.raises(ModelError, match=rf"elbow_limit: {field} must be >= 0, got -1.0"):
        elbow_limit(**{field: -1.0})


@pytest.mark.parametrize("value", [0.0, -0.1])
def test_limit_force_rejects_non_positive_transition(value):
    with pytest.raises(ModelError, match=rf"elbow_limit: transition must be > 0 rad, got {value}"):
        elbow_limit(transition=value)


@pytest.mark.parametrize("lower, upper", [(1.0, 1.0), (2.0, 1.0)])
def test_limit_force_rejects_lower_limit_not_below_upper(lower, upper):
    with pytest.raises(ModelError, match=rf"elbow_limit: lower_limit \({lower}\) must be < upper_limit \({upper}\)"):
        elbow_limit(lower_limit=lower, upper_limit=upper)


@pytest.mark.parametrize("field", ["stiffness", "viscosity"])
def test_spring_rejects_negative_coefficients(field):
    with pytest.raises(ModelError, match=rf"spring: {field} must be >= 0, got -2.0"):
        SpringGeneralizedForce("spring", "q", **{field: -2.0})

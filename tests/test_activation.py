"""Activation dynamics: first-order (Thelen 2003, OpenSim MuscleFirstOrderActivationDynamicModel)
and smooth (De Groote 2016, OpenSim DeGrooteFregly2016Muscle).

Reference rates are the OpenSim 4.6 vectors in /work/notes/opensim_formulas.md §1.6 and §2.6,
printed to 10 decimals (or exactly), so they are compared at 1e-10 absolute.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.special import lambertw

from myodyn.errors import ModelError
from myodyn.muscle.activation import (ACTIVATION_MODELS, FirstOrderActivation, SmoothActivation,
                                      first_order_activation_rate, smooth_activation_rate)

OSIM_ABS = 1e-10
TAU_ACT, TAU_DEACT, A_MIN = 0.015, 0.060, 0.01

# (a, u) -> da/dt, tau_act 0.015 s, tau_deact 0.060 s, a_min 0.01 (notes §1.6)
FIRST_ORDER_VECTORS = [
    (0.2, 0.8, 50.0),
    (0.8, 0.2, -17.0),
    (0.005, 0.5, 63.430420712),      # state below a_min: a_min is used
    (0.5, 0.0, -10.4166666667),
    (0.3, 1.2, 63.1578947368),       # excitation is not clamped to [0, 1]
    (0.3, -0.2, -7.91666666667),
]

# (a, u) -> da/dt, tau_act 0.015 s, tau_deact 0.060 s, b = 0.1 (notes §2.6)
SMOOTH_VECTORS = [
    (0.2, 0.8, 30.2584901741),
    (0.8, 0.2, -20.0690582502),
    (0.005, 0.5, 36.1102586161),     # no minimum activation in De Groote's model
    (0.5, 0.0, -18.1357548701),
    (0.3, 1.2, 40.8988795125),
    (0.3, -0.2, -20.8234821648),
]


# --------------------------------------------------------------------------------------------
# OpenSim vectors
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("a, u, rate", FIRST_ORDER_VECTORS)
def test_first_order_rate_matches_opensim(a, u, rate):
    assert first_order_activation_rate(a, u, TAU_ACT, TAU_DEACT, A_MIN) == pytest.approx(rate, abs=OSIM_ABS)
    model = FirstOrderActivation(TAU_ACT, TAU_DEACT, A_MIN)
    assert model.rate(a, u) == pytest.approx(rate, abs=OSIM_ABS)


@pytest.mark.parametrize("a, u, rate", SMOOTH_VECTORS)
def test_smooth_rate_matches_opensim(a, u, rate):
    assert smooth_activation_rate(a, u, TAU_ACT, TAU_DEACT, 0.1) == pytest.approx(rate, abs=OSIM_ABS)
    model = SmoothActivation(TAU_ACT, TAU_DEACT, smoothing=0.1)
    assert model.rate(a, u) == pytest.approx(rate, abs=OSIM_ABS)


def test_smooth_rate_with_sharp_switch_matches_opensim():
    """tau_act 0.03 s, tau_deact 0.12 s, b = 10 (the value OpenSim's documentation recommends)."""
    assert smooth_activation_rate(0.2, 0.8, 0.03, 0.12, 10.0) == pytest.approx(24.9998709723, abs=OSIM_ABS)
    assert SmoothActivation(0.03, 0.12, smoothing=10.0).rate(0.2, 0.8) == pytest.approx(24.9998709723, abs=OSIM_ABS)


def test_default_time_constants_are_the_elbow_models():
    first = FirstOrderActivation()
    assert (first.activation_time_constant, first.deactivation_time_constant, first.minimum_activation) == (0.015, 0.060, 0.01)
    smooth = SmoothActivation()
    assert (smooth.activation_time_constant, smooth.deactivation_time_constant, smooth.smoothing) == (0.015, 0.060, 0.1)
    assert smooth.minimum_activation == 0.0
    assert ACTIVATION_MODELS["first_order"] is FirstOrderActivation and ACTIVATION_MODELS["smooth"] is SmoothActivation
    assert ACTIVATION_MODELS["none"].states == ()


# --------------------------------------------------------------------------------------------
# Structure of the first-order model
# --------------------------------------------------------------------------------------------

def test_first_order_time_constants_depend_on_activation():
    """tau = tau_act (0.5 + 1.5 a) when activating, tau_deact / (0.5 + 1.5 a) when deactivating."""
    a = 0.4
    assert first_order_activation_rate(a, 0.9, TAU_ACT, TAU_DEACT, A_MIN) == pytest.approx(
        0.5 / (TAU_ACT * (0.5 + 1.5 * a)), rel=1e-14)
    assert first_order_activation_rate(a, 0.1, TAU_ACT, TAU_DEACT, A_MIN) == pytest.approx(
        -0.3 * (0.5 + 1.5 * a) / TAU_DEACT, rel=1e-14)


def test_first_order_rate_is_zero_at_equilibrium():
    """u = a: no change (the switch is strict, so either branch gives 0)."""
    for a in (0.01, 0.3, 1.0):
        assert first_order_activation_rate(a, a, TAU_ACT, TAU_DEACT, A_MIN) == 0.0


def test_first_order_below_minimum_activation_state_falls_at_constant_rate():
    """Below a_min the muscle uses a_min, so with u < a_min the state keeps falling linearly
    at (u - a_min)(0.5 + 1.5 a_min)/tau_deact, as in OpenSim."""
    expected = (0.0 - A_MIN) * (0.5 + 1.5 * A_MIN) / TAU_DEACT
    for a in (0.009, 0.005, 0.0, -0.01):
        assert first_order_activation_rate(a, 0.0, TAU_ACT, TAU_DEACT, A_MIN) == pytest.approx(expected, rel=1e-14)


def test_first_order_above_one_uses_one():
    assert first_order_activation_rate(1.2, 0.5, TAU_ACT, TAU_DEACT, A_MIN) == pytest.approx(
        first_order_activation_rate(1.0, 0.5, TAU_ACT, TAU_DEACT, A_MIN), rel=1e-15)


def test_effective_activation_is_limited_to_minimum_and_one():
    model = FirstOrderActivation()
    assert model.effective(0.0) == 0.01
    assert model.effective(0.5) == 0.5
    assert model.effective(1.3) == 1.0
    assert SmoothActivation().effective(-0.1) == -0.1  # De Groote: no clamp anywhere
    assert SmoothActivation(minimum_activation=0.02).effective(0.0) == 0.02


def test_smooth_rate_approaches_first_order_for_a_sharp_switch():
    """With b -> infinity the tanh blend becomes the switch of the first-order model (no clamp)."""
    for a, u in ((0.2, 0.8), (0.8, 0.2), (0.5, 0.0), (0.3, 1.0)):
        sharp = smooth_activation_rate(a, u, TAU_ACT, TAU_DEACT, 1e4)
        assert sharp == pytest.approx(first_order_activation_rate(a, u, TAU_ACT, TAU_DEACT, 0.0), rel=1e-12)


@pytest.mark.parametrize("model", [FirstOrderActivation(), SmoothActivation()], ids=["first_order", "smooth"])
def test_rate_accepts_float_array_and_casadi_symbols(model):
    a_values = np.array([0.005, 0.2, 0.5, 0.8, 1.0])
    u_values = np.array([0.5, 0.8, 0.0, 0.2, 1.0])
    floats = np.array([float(model.rate(a, u)) for a, u in zip(a_values, u_values)])
    np.testing.assert_allclose(model.rate(a_values, u_values), floats, rtol=1e-14)
    a, u = ca.SX.sym("a"), ca.SX.sym("u")
    f = ca.Function("rate", [a, u], [model.rate(a, u)])
    for a_value, u_value, expected in zip(a_values, u_values, floats):
        assert float(f(a_value, u_value)) == pytest.approx(expected, rel=1e-13)


# --------------------------------------------------------------------------------------------
# Step responses against closed forms
# --------------------------------------------------------------------------------------------

RTOL, ATOL = 1e-10, 1e-13


def integrate(u, a0, t):
    return solve_ivp(lambda _, a: first_order_activation_rate(a, u, TAU_ACT, TAU_DEACT, A_MIN),
                     (0.0, t[-1]), [a0], t_eval=t, method="DOP853", rtol=RTOL, atol=ATOL).y[0]


def activation_time(a, a0):
    """Time for u = 1 to raise a0 to a: da/dt = (1 - a)/(tau_act (0.5 + 1.5 a)) separates into
    t = tau_act int (0.5 + 1.5 a)/(1 - a) da = tau_act [-2 ln((1 - a)/(1 - a0)) - 1.5 (a - a0)]
    (using (0.5 + 1.5 a)/(1 - a) = 2/(1 - a) - 1.5)."""
    return TAU_ACT * (-2.0 * np.log((1.0 - a) / (1.0 - a0)) - 1.5 * (a - a0))


def activation_after(t, a0):
    """The same relation solved for a: with y = 1 - a, y e^{-0.75 y} = y0 e^{-0.75 y0} e^{-t/(2 tau_act)},
    so y = -W0(-0.75 C)/0.75 (principal branch, since 0.75 y < 1)."""
    y0 = 1.0 - a0
    c = y0 * np.exp(-0.75 * y0) * np.exp(-t / (2.0 * TAU_ACT))
    return 1.0 - (-lambertw(-0.75 * c).real / 0.75)


def deactivation_after(t, a0):
    """u = 0 from a0 > a_min: da/dt = -a (0.5 + 1.5 a)/tau_deact; 1/(a (0.5 + 1.5 a)) = 2/a - 3/(1 + 3 a),
    so r = a/(0.5 + 1.5 a) decays as r0 exp(-t/(2 tau_deact)), and a = 0.5 r / (1 - 1.5 r)."""
    r = a0 / (0.5 + 1.5 * a0) * np.exp(-t / (2.0 * TAU_DEACT))
    return 0.5 * r / (1.0 - 1.5 * r)


def time_to_reach_minimum(a0):
    r0, r_min = a0 / (0.5 + 1.5 * a0), A_MIN / (0.5 + 1.5 * A_MIN)
    return 2.0 * TAU_DEACT * math.log(r0 / r_min)


def test_closed_forms_are_consistent():
    """The explicit (Lambert W) and implicit (t(a)) forms of the activation step agree."""
    t = np.linspace(0.0, 0.2, 41)
    np.testing.assert_allclose(activation_time(activation_after(t, 0.05), 0.05), t, atol=1e-13)


@pytest.mark.parametrize("a0", [0.01, 0.05, 0.3, 0.9])
def test_full_excitation_step_follows_closed_form(a0):
    """u = 1 held from a0 >= a_min. The integration error is controlled to rtol 1e-10, so the
    difference is compared with 10 (rtol |a| + atol)."""
    t = np.linspace(0.0, 0.2, 81)
    a = integrate(1.0, a0, t)
    exact = activation_after(t, a0)
    assert np.all(np.abs(a - exact) <= 10 * (RTOL * np.abs(exact) + ATOL))
    # the implicit closed form t(a) on the numerical solution (away from a = 1 where t(a) is ill-conditioned)
    near_one = 1.0 - a < 1e-4
    np.testing.assert_allclose(activation_time(a[~near_one], a0), t[~near_one], atol=1e-8)


@pytest.mark.parametrize("a0", [1.0, 0.5, 0.1])
def test_zero_excitation_step_follows_closed_form(a0):
    """u = 0 from a0, until just before a reaches a_min (where the clamp takes over)."""
    t = np.linspace(0.0, 0.95 * time_to_reach_minimum(a0), 81)
    a = integrate(0.0, a0, t)
    exact = deactivation_after(t, a0)
    assert np.all(exact > A_MIN)
    assert np.all(np.abs(a - exact) <= 10 * (RTOL * np.abs(exact) + ATOL))


def test_deactivation_below_minimum_is_linear():
    """Starting below a_min with u = 0 the state decreases linearly (the rate is that of a_min)."""
    t = np.linspace(0.0, 0.1, 11)
    a = integrate(0.0, 0.005, t)
    slope = -A_MIN * (0.5 + 1.5 * A_MIN) / TAU_DEACT
    np.testing.assert_allclose(a, 0.005 + slope * t, rtol=0.0, atol=10 * (RTOL * 0.01 + ATOL))


def test_deactivation_is_slower_than_activation():
    """tau_deact > tau_act: going 0.1 -> 0.9 at u = 1 takes less time than 0.9 -> 0.1 at u = 0."""
    rise = activation_time(0.9, 0.1)
    r = lambda a: a / (0.5 + 1.5 * a)
    fall = 2.0 * TAU_DEACT * math.log(r(0.9) / r(0.1))
    assert rise < fall


# --------------------------------------------------------------------------------------------
# Bad parameters
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("cls, owner", [(FirstOrderActivation, "first_order"), (SmoothActivation, "smooth")])
@pytest.mark.parametrize("field", ["activation_time_constant", "deactivation_time_constant"])
@pytest.mark.parametrize("value", [0.0, -0.015, float("nan")])
def test_time_constants_must_be_positive(cls, owner, field, value):
    with pytest.raises(ModelError, match=rf"{owner} activation: {field} must be > 0 s, got {value}"):
        cls(**{field: value})


@pytest.mark.parametrize("cls, owner", [(FirstOrderActivation, "first_order"), (SmoothActivation, "smooth")])
@pytest.mark.parametrize("value", [-0.01, 1.0, 1.5, float("nan")])
def test_minimum_activation_must_be_in_unit_interval(cls, owner, value):
    with pytest.raises(ModelError, match=rf"{owner} activation: minimum_activation must be in \[0, 1\), got {value}"):
        cls(minimum_activation=value)


@pytest.mark.parametrize("value", [0.0, -10.0])
def test_smoothing_must_be_positive(value):
    with pytest.raises(ModelError, match=rf"smooth activation: smoothing must be > 0, got {value}"):
        SmoothActivation(smoothing=value)


def test_first_order_switch_smoothing_blends_only_near_the_switch():
    """switch_smoothing b: the exact rule where |u - a| >= 0.01 (b >= 1e3), the mean of the two time
    constants' rates at the switch itself; b = 0 is the exact rule."""
    exact = FirstOrderActivation()
    a = np.linspace(0.02, 0.98, 25)[:, None]
    u = np.linspace(0.0, 1.0, 41)[None, :]
    far = np.broadcast_to(np.abs(u - a) >= 0.01, (25, 41))
    r_exact = exact.rate(a, u)
    for b in (1e3, 1e4, 1e5):
        r = FirstOrderActivation(switch_smoothing=b).rate(a, u)
        assert np.max(np.abs(r - r_exact)[far] / np.abs(r_exact[far])) < 1e-6
    a0, d = 0.3, 1e-9                   # b d = 1e-5: the blend is half and half
    c = 0.5 + 1.5 * a0
    mean = 0.5 * d * (1.0 / (exact.activation_time_constant * c) + c / exact.deactivation_time_constant)
    assert FirstOrderActivation(switch_smoothing=1e4).rate(a0, a0 + d) == pytest.approx(mean, rel=1e-4)
    assert FirstOrderActivation(switch_smoothing=0.0).rate(0.2, 0.7) == exact.rate(0.2, 0.7)
    with pytest.raises(ModelError, match="switch_smoothing must be >= 0"):
        FirstOrderActivation(switch_smoothing=-1.0)


def test_initial_activation_limited_as_opensim_stores_it():
    """OpenSim's Millard2012EquilibriumMuscle::setActivation limits the stored state to [a_min, 1];
    Thelen2003Muscle stores it as given (the emg agreement cases start below a_min and show both)."""
    import math

    import myodyn
    from myodyn.muscle import FirstOrderActivation
    assert FirstOrderActivation(limit_initial=True).initial(0.004) == 0.01
    assert FirstOrderActivation().initial(0.004) == 0.004
    for cls, expect in (("Millard2012EquilibriumMuscle", 0.01), ("Thelen2003Muscle", 0.004)):
        model = myodyn.load(myodyn.models.path(f"elbow1dof_{cls}"))
        x0 = myodyn.initial_state(model, {"elbow_flexion": math.radians(30)}, [0.004, 0.3])
        assert x0[model.states.index("flexor/activation", "state")] == expect


def test_first_order_excitation_inverts_the_exact_rate():
    """The excitation that gives a wanted da/dt (used to turn a blended-switch solution into the exact
    model's excitations): the exact rate at it is that da/dt, on both sides of the switch and below a_min."""
    from myodyn.muscle.activation import FirstOrderActivation, first_order_activation_rate
    act = FirstOrderActivation(activation_time_constant=0.010, deactivation_time_constant=0.040, minimum_activation=0.01)
    a = np.array([0.005, 0.01, 0.2, 0.5, 0.9, 0.3, 0.7])
    adot = np.array([0.5, -0.1, 12.0, -3.0, 1e-6, 0.0, -9.0])
    u = act.excitation(a, adot)
    back = first_order_activation_rate(a, u, 0.010, 0.040, 0.01)
    np.testing.assert_allclose(back, adot, rtol=1e-12, atol=1e-14)
    assert np.all((u > np.maximum(a, 0.01)) == (adot > 0))          # the switch side follows the sign of da/dt

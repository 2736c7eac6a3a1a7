"""Muscle and tendon curves: Thelen 2003 and De Groote 2016 (OpenSim 4.6 constants).

Reference values are the OpenSim 4.6 test vectors in /work/notes/opensim_formulas.md
(§1.5, §1.9 and §2.8), which were checked against the ``opensim==4.6`` wheel to ~1e-15.
They are printed with at least 12 significant digits, so they are compared at 1e-10 absolute.
Exact identities (key points, round trips, symbolic vs numeric) use 1e-12 or tighter.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from myodyn.errors import ModelError
from myodyn.muscle.curves import CURVE_SETS, DeGroote2016Curves, Thelen2003Curves, degroote2016, thelen2003

THELEN = Thelen2003Curves()
DEGROOTE = DeGroote2016Curves()

OSIM_ABS = 1e-10   # OpenSim vectors, printed to >= 12 significant digits
EXACT_ABS = 1e-12  # identities that hold exactly up to rounding


def approx_osim(value):
    return pytest.approx(value, abs=OSIM_ABS)


def approx_exact(value):
    return pytest.approx(value, rel=1e-12, abs=EXACT_ABS)


def casadi_function(fun):
    """A CasADi Function x -> [fun(x), d fun/dx, d2 fun/dx2], built from an SX symbol."""
    x = ca.SX.sym("x")
    y = fun(x)
    dy = ca.jacobian(y, x)
    d2y = ca.jacobian(dy, x)
    return ca.Function("f", [x], [y, dy, d2y])


def slope_ad(fun, x0):
    """Derivative of ``fun`` at ``x0`` by CasADi automatic differentiation."""
    return float(casadi_function(fun)(x0)[1])


# Thelen constants derived in the notes (§1.4, OpenSim's values for e0_T = 0.04)
THELEN_TOE_STRAIN = 0.024344621515035188
THELEN_LINEAR_STIFFNESS = 42.796793488158585
# Thelen f-v: the hyperbola is replaced by its tangent above 0.95 F_len = 1.33 (§1.5)
THELEN_FV_LINEAR_FORCE = 0.95 * 1.4
THELEN_FV_LINEAR_VELOCITY = 0.188571428571429  # = f_V^-1(1.33) from the OpenSim table


# --------------------------------------------------------------------------------------------
# Key points that define each curve
# --------------------------------------------------------------------------------------------

class TestThelenKeyPoints:
    def test_active_force_is_maximal_at_optimal_length(self):
        assert THELEN.active_force_length(1.0) == approx_exact(1.0)

    def test_active_force_is_symmetric_gaussian_of_width_gamma(self):
        """f_L(1 +- sqrt(gamma)) = exp(-1): gamma = 0.45 is the Gaussian's squared half-width."""
        half_width = math.sqrt(thelen2003.KSHAPE_ACTIVE)
        assert THELEN.active_force_length(1.0 + half_width) == approx_exact(math.exp(-1.0))
        assert THELEN.active_force_length(1.0 - half_width) == approx_exact(math.exp(-1.0))

    def test_passive_force_is_zero_at_and_below_optimal_length(self):
        """OpenSim clamps the exponential to 0 for l_M_tilde <= 1."""
        assert THELEN.passive_force_length(1.0) == 0.0
        assert THELEN.passive_force_length(0.7) == 0.0
        assert THELEN.passive_force_length(0.999999) == 0.0

    def test_passive_force_reaches_one_at_strain_e0(self):
        """f_PE(1 + e0_M) = 1, e0_M = 0.6."""
        assert THELEN.passive_force_length(1.6) == approx_exact(1.0)

    def test_tendon_force_is_zero_at_and_below_slack_length(self):
        assert THELEN.tendon_force_length(1.0) == 0.0
        assert THELEN.tendon_force_length(0.95) == 0.0

    def test_tendon_force_reaches_one_at_strain_e0T(self):
        """f_T(1 + e0_T) = 1, e0_T = 0.04."""
        assert THELEN.tendon_force_length(1.04) == approx_exact(1.0)

    def test_toe_region_ends_at_force_0_33(self):
        """The exponential toe ends at (e_toe, F_toe = 0.33), e_toe = 99 e0_T e^3 / (166 e^3 - 67)."""
        assert THELEN.tendon_force_length(1.0 + THELEN_TOE_STRAIN) == approx_exact(0.33)

    def test_toe_strain_and_linear_stiffness_match_opensim(self):
        assert thelen2003._toe_strain(0.04) == pytest.approx(THELEN_TOE_STRAIN, rel=1e-14)
        assert thelen2003._linear_stiffness(0.04) == pytest.approx(THELEN_LINEAR_STIFFNESS, rel=1e-14)

    def test_linear_region_slope_is_k_lin(self):
        slope = THELEN.tendon_force_length(1.05) - THELEN.tendon_force_length(1.04)
        assert slope / 0.01 == pytest.approx(THELEN_LINEAR_STIFFNESS, rel=1e-12)

    def test_isometric_force_velocity_is_one(self):
        assert THELEN.force_velocity(0.0) == approx_exact(1.0)
        assert THELEN.force_velocity_inverse(1.0) == approx_exact(0.0)

    def test_no_force_at_maximum_shortening_velocity(self):
        assert THELEN.force_velocity(-1.0) == approx_exact(0.0)
        assert THELEN.force_velocity_inverse(0.0) == approx_exact(-1.0)

    def test_lengthening_hyperbola_approaches_flen(self):
        """On the lengthening hyperbola F_len - f_V(v) = (F_len - 1)^2 / (F_len - 1 + k v),
        k = 2 + 2/A_f: the force rises towards the asymptote F_len = 1.4 and stays below it."""
        flen, k = thelen2003.FLEN, 2.0 + 2.0 / thelen2003.AF
        v = np.linspace(0.0, THELEN_FV_LINEAR_VELOCITY, 25)
        gap = flen - THELEN.force_velocity(v)
        np.testing.assert_allclose(gap * (flen - 1.0 + k * v), (flen - 1.0) ** 2, rtol=1e-12)
        assert np.all(gap > 0.0)
        assert np.all(np.diff(gap) < 0.0)

    def test_hyperbola_is_replaced_by_its_tangent_at_095_flen(self):
        """OpenSim's linear extrapolation starts at f_V = 0.95 F_len, so F_len itself is reached
        at a finite velocity (0.417142857142857, OpenSim) and f_V keeps rising beyond it."""
        assert THELEN.force_velocity(THELEN_FV_LINEAR_VELOCITY) == pytest.approx(THELEN_FV_LINEAR_FORCE, abs=1e-12)
        assert THELEN.force_velocity(0.417142857142857) == approx_osim(1.4)
        assert THELEN.force_velocity(1.0) > 1.4


class TestDeGrooteKeyPoints:
    def test_active_force_is_one_at_optimal_length(self):
        """OpenSim's refit of the b constants makes f_L(1) = 1 (the paper's rounded ones do not)."""
        assert DEGROOTE.active_force_length(1.0) == approx_exact(1.0)

    def test_no_force_at_maximum_shortening_velocity(self):
        assert DEGROOTE.force_velocity(-1.0) == approx_exact(0.0)
        assert DEGROOTE.force_velocity_inverse(0.0) == approx_exact(-1.0)

    def test_isometric_force_velocity_is_one(self):
        assert DEGROOTE.force_velocity(0.0) == approx_exact(1.0)
        assert DEGROOTE.force_velocity_inverse(1.0) == approx_exact(0.0)

    def test_d4_is_resolved_so_that_isometric_force_is_one_to_rounding(self):
        """OpenSim re-solves d4 = 1 - d1 asinh(d3) so that f_V(0) = 1 exactly (to rounding)."""
        assert degroote2016.D4 == pytest.approx(1.0 - degroote2016.D1 * math.asinh(degroote2016.D3), abs=4e-16)
        assert abs(DEGROOTE.force_velocity(0.0) - 1.0) <= 4 * np.finfo(float).eps

    def test_d1_is_resolved_from_the_papers_d2_d3(self):
        d2, d3 = degroote2016.D2, degroote2016.D3
        assert degroote2016.D1 == pytest.approx(1.0 / (math.asinh(d3) - math.asinh(d3 - d2)), rel=1e-15)

    def test_tendon_force_is_zero_at_slack_length(self):
        assert DEGROOTE.tendon_force_length(1.0) == approx_exact(0.0)

    def test_tendon_force_reaches_one_at_strain_0_049(self):
        assert DEGROOTE.tendon_force_length(1.049) == approx_exact(1.0)

    def test_tendon_shape_factor(self):
        """k_T = ln 6 / e_T = 36.56651978016443 for e_T = 0.049 (OpenSim)."""
        assert degroote2016.tendon_shape() == pytest.approx(36.56651978016443, rel=1e-14)

    def test_passive_force_is_zero_at_minimum_fiber_length(self):
        assert DEGROOTE.passive_force_length(0.2) == approx_exact(0.0)

    def test_passive_force_reaches_one_at_strain_e0(self):
        assert DEGROOTE.passive_force_length(1.6) == approx_exact(1.0)

    def test_passive_force_is_positive_at_optimal_length(self):
        """Unlike Thelen's, OpenSim's De Groote passive curve is not clamped: f_PE(1) > 0."""
        assert DEGROOTE.passive_force_length(1.0) == approx_osim(0.01822882382007152)

    def test_max_contraction_velocity_does_not_depend_on_activation(self):
        for a in (0.0, 0.3, 1.0):
            assert DEGROOTE.velocity_scale(a) == 1.0


class TestParametersReachTheCurves:
    """Non-default parameters move the key points where their definitions say."""

    def test_thelen_tendon_strain(self):
        curves = Thelen2003Curves(fmax_tendon_strain=0.033)
        assert curves.tendon_force_length(1.033) == approx_exact(1.0)
        toe = thelen2003._toe_strain(0.033)
        assert curves.tendon_force_length(1.0 + toe) == approx_exact(0.33)

    def test_thelen_passive_strain_and_shape(self):
        curves = Thelen2003Curves(fmax_muscle_strain=0.5, kshape_passive=4.0)
        assert curves.passive_force_length(1.5) == approx_exact(1.0)
        # half way in strain: (e^{k/2} - 1)/(e^k - 1) = 1/(e^{k/2} + 1)
        assert curves.passive_force_length(1.25) == approx_exact(1.0 / (math.exp(2.0) + 1.0))

    def test_thelen_active_width(self):
        curves = Thelen2003Curves(kshape_active=0.3)
        assert curves.active_force_length(1.0 + math.sqrt(0.3)) == approx_exact(math.exp(-1.0))

    def test_thelen_flen_and_af(self):
        curves = Thelen2003Curves(af=0.3, flen=1.8)
        assert curves.force_velocity(-1.0) == approx_exact(0.0)
        # concentric slope at isometric is 1 + 1/A_f, eccentric 2 + 2/A_f
        assert slope_ad(curves.force_velocity, -1e-9) == pytest.approx(1.0 + 1.0 / 0.3, rel=1e-7)
        assert slope_ad(curves.force_velocity, 1e-9) == pytest.approx(2.0 + 2.0 / 0.3, rel=1e-7)
        assert curves.force_velocity_inverse(0.95 * 1.8 + 0.1) > curves.force_velocity_inverse(0.95 * 1.8)

    def test_degroote_strains(self):
        curves = DeGroote2016Curves(passive_fiber_strain_at_one_norm_force=0.5, tendon_strain_at_one_norm_force=0.033)
        assert curves.passive_force_length(1.5) == approx_exact(1.0)
        assert curves.passive_force_length(0.2) == approx_exact(0.0)
        assert curves.tendon_force_length(1.033) == approx_exact(1.0)
        assert curves.tendon_force_length(1.0) == approx_exact(0.0)

    def test_registry_names(self):
        assert CURVE_SETS["thelen2003"] is Thelen2003Curves
        assert CURVE_SETS["degroote2016"] is DeGroote2016Curves
        assert THELEN.name == "thelen2003" and DEGROOTE.name == "degroote2016"


# --------------------------------------------------------------------------------------------
# OpenSim 4.6 test vectors
# --------------------------------------------------------------------------------------------

# (f_V, v_M_tilde at a = 1, v_M_tilde at a = 0.5), notes §1.5, fAL = 1
THELEN_FV_TABLE = [
    (-0.2, -2.0, -1.25),
    (0.0, -1.0, -0.625),
    (0.25, -0.375, -0.234375),
    (0.5, -0.166666666666667, -0.104166666666667),
    (1.0, 0.0, 0.0),
    (1.2, 0.04, 0.025),
    (1.33, 0.188571428571429, 0.117857142857143),
    (1.35, 0.253877551020408, 0.158673469387755),
    (1.4, 0.417142857142857, 0.260714285714285),
    (1.6, 1.07020408163265, 0.668877551020407),
]


@pytest.mark.parametrize("f_v, v_a1, v_a05", THELEN_FV_TABLE)
def test_thelen_fiber_velocity_matches_opensim_at_full_activation(f_v, v_a1, v_a05):
    """OpenSim calcdlceN at a = 1: velocity_scale(1) = 1, so v = force_velocity_inverse(f_V)."""
    assert THELEN.velocity_scale(1.0) == 1.0
    assert THELEN.force_velocity_inverse(f_v) == approx_osim(v_a1)


@pytest.mark.parametrize("f_v, v_a1, v_a05", THELEN_FV_TABLE)
def test_thelen_fiber_velocity_matches_opensim_at_half_activation(f_v, v_a1, v_a05):
    """OpenSim scales the velocity by (0.25 + 0.75 a): v(a) = velocity_scale(a) f_V^-1(f_V)."""
    assert THELEN.velocity_scale(0.5) == pytest.approx(0.625, abs=1e-15)
    assert THELEN.velocity_scale(0.5) * THELEN.force_velocity_inverse(f_v) == approx_osim(v_a05)


@pytest.mark.parametrize("l, expected", [(0.5, 0.573753420737433), (1.5, 0.573753420737433),
                                         (0.8, 0.914947228730031), (1.2, 0.914947228730031)])
def test_thelen_active_force_length_matches_opensim(l, expected):
    assert THELEN.active_force_length(l) == approx_osim(expected)


@pytest.mark.parametrize("l, expected", [(1.2, 0.0291323385009457), (1.5, 0.430762717870184), (1.6, 1.0)])
def test_thelen_passive_force_length_matches_opensim(l, expected):
    assert THELEN.passive_force_length(l) == approx_osim(expected)


@pytest.mark.parametrize("l, expected", [(1.01, 0.0420009751365171), (1.02, 0.186027557772996),
                                         (1.03, 0.572032065118415), (1.04, 1.0), (1.05, 1.42796793488159)])
def test_thelen_tendon_force_length_matches_opensim(l, expected):
    assert THELEN.tendon_force_length(l) == approx_osim(expected)


# Thelen flexor of elbow1dof_Thelen2003Muscle.osim away from equilibrium (notes §1.9):
# q = 30 deg, l_opt = l_Ts = 0.14 m; rows (a, l_M_tilde, f_V, v_M_tilde) cover all four f-v regimes.
THELEN_OFF_EQUILIBRIUM = [
    (0.5, 1.18, 2.044845779, 1.576726080482),     # eccentric line
    (0.5, 1.19, 1.128572407, 0.011842238103),     # eccentric hyperbola
    (0.5, 1.195, 0.664647649, -0.057288514291),   # concentric hyperbola
    (0.5, 1.21, 0.012422828, -0.588016423908),
    (0.5, 1.25, -0.109607826, -0.967524455359),   # slack tendon, concentric line
    (0.3, 1.30, -0.308844634, -1.208506006597),
    (0.005, 1.25, -5.480391286, -7.313503780396),  # activation used as a_min = 0.01
    (1.0, 1.02, 7.828226668, 21.407270753472),
]


def _elbow_flexor_length_30deg():
    """l_MT of the elbow flexor at 30 deg: |R(q) p - O|, O = (-0.28, 0.02), p = (0.04, 0.008)."""
    q = math.radians(30.0)
    x = math.cos(q) * 0.04 - math.sin(q) * 0.008
    y = math.sin(q) * 0.04 + math.cos(q) * 0.008
    return math.hypot(x + 0.28, y - 0.02)


@pytest.mark.parametrize("a, l_M, f_v_osim, v_osim", THELEN_OFF_EQUILIBRIUM)
def test_thelen_fiber_velocity_chain_matches_opensim(a, l_M, f_v_osim, v_osim):
    """The whole explicit fiber-velocity chain of OpenSim's Thelen2003Muscle, from curves only:
    f_V = (f_T(l_T) - f_PE(l_M)) / (a f_L(l_M)) with a limited to [0.01, 1], then
    v = velocity_scale(a) f_V^-1(f_V). f_V is printed to 9 decimals in the notes (1e-9)."""
    l_opt = l_slack = 0.14
    assert _elbow_flexor_length_30deg() == pytest.approx(0.310718266144, abs=1e-12)  # notes §4
    l_T = (_elbow_flexor_length_30deg() - l_M * l_opt) / l_slack
    a_used = min(max(a, 0.01), 1.0)
    f_v = (THELEN.tendon_force_length(l_T) - THELEN.passive_force_length(l_M)) / (a_used * THELEN.active_force_length(l_M))
    assert f_v == pytest.approx(f_v_osim, abs=1e-9)
    assert THELEN.velocity_scale(a_used) * THELEN.force_velocity_inverse(f_v) == approx_osim(v_osim)


# De Groote (notes §2.8): (l_M_tilde, f_L, f_PE)
DEGROOTE_FORCE_LENGTH_TABLE = [
    (0.2, 0.00773584584111433, 0.0),
    (0.5, 0.05411215301427433, 0.0005650149537784078),
    (0.75, 0.7781125487490526, 0.003371248457153967),
    (1.0, 1.0, 0.01822882382007152),
    (1.25, 0.6895534688862363, 0.09689210875314713),
    (1.5, 0.22614862789744, 0.5133740881686051),
    (1.8, 0.03128247128073369, 3.793914952168973),
]


@pytest.mark.parametrize("l, f_l, f_pe", DEGROOTE_FORCE_LENGTH_TABLE)
def test_degroote_force_length_matches_opensim(l, f_l, f_pe):
    assert DEGROOTE.active_force_length(l) == approx_osim(f_l)
    assert DEGROOTE.passive_force_length(l) == approx_osim(f_pe)


@pytest.mark.parametrize("v, f_v", [(-1.0, 0.0), (-0.5, 0.2340363935488039), (0.0, 0.9999999999999999),
                                    (0.5, 1.588423401249892), (1.0, 1.794342963555322)])
def test_degroote_force_velocity_matches_opensim(v, f_v):
    assert DEGROOTE.force_velocity(v) == approx_osim(f_v)


@pytest.mark.parametrize("f_v, v", [(0.0, -1.0), (0.5, -0.229177847804331), (1.0, 4.09e-17),
                                    (1.2, 0.09616582721024736), (1.5, 0.3648092086559874),
                                    (1.7, 0.7316191711813497)])
def test_degroote_force_velocity_inverse_matches_opensim(f_v, v):
    assert DEGROOTE.force_velocity_inverse(f_v) == approx_osim(v)


@pytest.mark.parametrize("l, f_t, stiffness", [
    (0.99, -0.061252994731052, 5.073495112605566),
    (1.0, 0.0, 7.313303956032887),
    (1.01, 0.08829451073530392, 10.54192692931532),
    (1.03, 0.3990307665307813, 21.90447037327488),
    (1.049, 0.9999999999999998, 43.87982373619731),
    (1.06, 1.594189296252277, 65.60725839076819),
])
def test_degroote_tendon_force_and_stiffness_match_opensim(l, f_t, stiffness):
    assert DEGROOTE.tendon_force_length(l) == approx_osim(f_t)
    assert DEGROOTE.tendon_stiffness(l) == approx_osim(stiffness)


# --------------------------------------------------------------------------------------------
# Inverse round trips
# --------------------------------------------------------------------------------------------

# f_V from below the concentric line's start (0) to above the eccentric line's start (1.33)
FV_RANGE = np.concatenate([np.linspace(-0.5, 2.0, 101), [0.0, 1.0, 0.95 * 1.4]])
V_RANGE = np.concatenate([np.linspace(-2.0, 2.0, 101), [-1.0, 0.0, THELEN_FV_LINEAR_VELOCITY]])


@pytest.mark.parametrize("curves", [THELEN, DEGROOTE], ids=["thelen2003", "degroote2016"])
def test_force_velocity_undoes_its_inverse(curves):
    """f_V(f_V^-1(f)) = f over both hyperbolas and both linear extensions."""
    np.testing.assert_allclose(curves.force_velocity(curves.force_velocity_inverse(FV_RANGE)), FV_RANGE,
                               rtol=1e-12, atol=1e-13)


@pytest.mark.parametrize("curves", [THELEN, DEGROOTE], ids=["thelen2003", "degroote2016"])
def test_force_velocity_inverse_undoes_force_velocity(curves):
    np.testing.assert_allclose(curves.force_velocity_inverse(curves.force_velocity(V_RANGE)), V_RANGE,
                               rtol=1e-12, atol=1e-13)


@pytest.mark.parametrize("curves", [THELEN, DEGROOTE], ids=["thelen2003", "degroote2016"])
def test_force_velocity_is_strictly_increasing(curves):
    """More force the faster the fiber lengthens: f_V and its inverse are monotonic."""
    assert np.all(np.diff(curves.force_velocity(np.linspace(-2.0, 2.0, 2001))) > 0.0)
    assert np.all(np.diff(curves.force_velocity_inverse(np.linspace(-0.5, 2.0, 2001))) > 0.0)


# strained tendons: toe and linear region for Thelen (strain 0 < e < 0.1)
STRAINED_LENGTHS = np.concatenate([np.linspace(1.0005, 1.1, 100), [1.0 + THELEN_TOE_STRAIN, 1.04]])


@pytest.mark.parametrize("curves", [THELEN, DEGROOTE], ids=["thelen2003", "degroote2016"])
def test_tendon_length_from_force_undoes_tendon_force(curves):
    l_back = curves.tendon_force_length_inverse(curves.tendon_force_length(STRAINED_LENGTHS))
    np.testing.assert_allclose(l_back, STRAINED_LENGTHS, rtol=1e-12, atol=0.0)


@pytest.mark.parametrize("curves", [THELEN, DEGROOTE], ids=["thelen2003", "degroote2016"])
def test_tendon_force_undoes_tendon_length_from_force(curves):
    f = np.concatenate([np.linspace(0.001, 3.0, 100), [0.33, 1.0]])
    np.testing.assert_allclose(curves.tendon_force_length(curves.tendon_force_length_inverse(f)), f,
                               rtol=1e-11, atol=1e-14)


def test_degroote_tendon_inverse_also_holds_in_compression():
    """OpenSim's De Groote tendon curve is not clamped (f_T < 0 below slack), so it stays invertible."""
    l = np.linspace(0.95, 1.0, 11)
    np.testing.assert_allclose(DEGROOTE.tendon_force_length_inverse(DEGROOTE.tendon_force_length(l)), l, rtol=1e-12)


def test_thelen_tendon_inverse_of_no_force_is_slack_length():
    for f in (0.0, -0.1):
        assert THELEN.tendon_force_length_inverse(f) == 1.0


# --------------------------------------------------------------------------------------------
# Derivatives
# --------------------------------------------------------------------------------------------

# Thelen: away from the kinks at strain 0 and e_toe; De Groote is smooth everywhere.
STIFFNESS_POINTS = {
    "thelen2003": (THELEN, [1.002, 1.01, 1.02, 1.0240, 1.0247, 1.03, 1.05, 1.1]),
    "degroote2016": (DEGROOTE, [0.95, 0.99, 1.0, 1.01, 1.03, 1.049, 1.08]),
}


@pytest.mark.parametrize("name", STIFFNESS_POINTS)
def test_tendon_stiffness_is_slope_of_tendon_force_finite_difference(name):
    """Central difference, h = 1e-6: truncation h^2 |f'''|/6 and rounding eps/h are both
    below 1e-9 of the slope for these curves, so 1e-7 relative is a safe margin."""
    curves, points = STIFFNESS_POINTS[name]
    h = 1e-6
    for l in points:
        fd = (curves.tendon_force_length(l + h) - curves.tendon_force_length(l - h)) / (2 * h)
        assert curves.tendon_stiffness(l) == pytest.approx(fd, rel=1e-7), l


@pytest.mark.parametrize("name", STIFFNESS_POINTS)
def test_tendon_stiffness_is_slope_of_tendon_force_automatic_differentiation(name):
    curves, points = STIFFNESS_POINTS[name]
    for l in points:
        assert curves.tendon_stiffness(l) == pytest.approx(slope_ad(curves.tendon_force_length, l), rel=1e-12), l


# --------------------------------------------------------------------------------------------
# Thelen piecewise curves at their breakpoints
# --------------------------------------------------------------------------------------------

DELTA = 1e-11  # one-sided evaluation distance from a breakpoint


def one_sided(fun, x0):
    """(value, slope) just left and just right of x0, values extrapolated to x0 to first order."""
    f = casadi_function(fun)
    yl, dl, _ = (float(v) for v in f(x0 - DELTA))
    yr, dr, _ = (float(v) for v in f(x0 + DELTA))
    return yl + dl * DELTA, yr - dr * DELTA, dl, dr


C1_BREAKPOINTS = {
    "tendon toe end": (THELEN.tendon_force_length, 1.0 + THELEN_TOE_STRAIN),
    "f-v inverse concentric line": (THELEN.force_velocity_inverse, 0.0),
    "f-v inverse eccentric line": (THELEN.force_velocity_inverse, THELEN_FV_LINEAR_FORCE),
    "f-v concentric line": (THELEN.force_velocity, -1.0),
    "f-v eccentric line": (THELEN.force_velocity, THELEN_FV_LINEAR_VELOCITY),
}


@pytest.mark.parametrize("name", C1_BREAKPOINTS)
def test_thelen_curve_value_and_slope_continuous_at_breakpoint(name):
    """The toe end is defined by C1 continuity; the f-v lines are the tangents of the hyperbolas.
    Slopes differ by at most 2 DELTA |f''| (<= 3e-9 relative) across the breakpoint."""
    fun, x0 = C1_BREAKPOINTS[name]
    yl, yr, dl, dr = one_sided(fun, x0)
    assert yl == pytest.approx(yr, abs=1e-12)
    assert dl == pytest.approx(dr, rel=1e-8)


def test_thelen_force_velocity_eccentric_slope_is_twice_concentric_at_isometric():
    """Thelen eq. 6-7: continuous at v = 0 with df/dv = 1 + 1/A_f = 5 below and 2 + 2/A_f = 10 above."""
    yl, yr, dl, dr = one_sided(THELEN.force_velocity, 0.0)
    assert yl == pytest.approx(1.0, abs=1e-12) and yr == pytest.approx(1.0, abs=1e-12)
    assert dl == pytest.approx(5.0, rel=1e-8)
    assert dr == pytest.approx(10.0, rel=1e-8)
    yl, yr, dl, dr = one_sided(THELEN.force_velocity_inverse, 1.0)
    assert yl == pytest.approx(0.0, abs=1e-12) and yr == pytest.approx(0.0, abs=1e-12)
    assert dl == pytest.approx(1.0 / 5.0, rel=1e-8)
    assert dr == pytest.approx(1.0 / 10.0, rel=1e-8)


def test_thelen_tendon_force_continuous_at_slack_length():
    """f_T leaves 0 at slack length with the toe's slope F_toe k_toe / ((e^3 - 1) e_toe)."""
    yl, yr, dl, dr = one_sided(THELEN.tendon_force_length, 1.0)
    assert yl == pytest.approx(0.0, abs=1e-12) and yr == pytest.approx(0.0, abs=1e-12)
    assert dl == 0.0
    assert dr == pytest.approx(0.33 * 3.0 / ((math.exp(3.0) - 1.0) * THELEN_TOE_STRAIN), rel=1e-8)


def test_thelen_passive_force_continuous_at_optimal_length():
    """f_PE leaves 0 at l = 1 with slope k_PE / (e0_M (e^k_PE - 1))."""
    yl, yr, dl, dr = one_sided(THELEN.passive_force_length, 1.0)
    assert yl == pytest.approx(0.0, abs=1e-12) and yr == pytest.approx(0.0, abs=1e-12)
    assert dl == 0.0
    assert dr == pytest.approx(5.0 / (0.6 * (math.exp(5.0) - 1.0)), rel=1e-8)


# --------------------------------------------------------------------------------------------
# Floats, numpy arrays and CasADi symbols
# --------------------------------------------------------------------------------------------

SAMPLES = {  # inputs that visit every branch of each function
    "active_force_length": [0.4, 1.0, 1.3],
    "passive_force_length": [0.5, 1.0, 1.3, 1.7],
    "force_velocity": [-1.5, -1.0, -0.5, 0.0, 0.1, 0.3, 1.0],
    "force_velocity_inverse": [-0.3, 0.0, 0.5, 1.0, 1.2, 1.33, 1.5],
    "tendon_force_length": [0.98, 1.0, 1.01, 1.03, 1.06],
    "tendon_force_length_inverse": [-0.1, 0.0, 0.1, 0.33, 0.8, 1.5],
    "tendon_stiffness": [0.98, 1.01, 1.03, 1.06],
    "velocity_scale": [0.01, 0.5, 1.0],
}
CASES = [(curves, method) for curves in (THELEN, DEGROOTE) for method in SAMPLES]
CASE_IDS = [f"{curves.name}.{method}" for curves, method in CASES]


@pytest.mark.parametrize("curves, method", CASES, ids=CASE_IDS)
def test_curve_accepts_float_array_and_casadi_symbol(curves, method):
    """One implementation serves simulation (floats, arrays) and optimisation (CasADi SX)."""
    fun = getattr(curves, method)
    xs = SAMPLES[method]
    floats = [fun(x) for x in xs]
    for y in floats:
        assert np.ndim(y) == 0 and np.isfinite(float(y))
    array = np.asarray(fun(np.array(xs)), dtype=float)
    if array.ndim == 0:  # a constant (De Groote velocity_scale) broadcasts
        array = np.full(len(xs), float(array))
    np.testing.assert_allclose(array, np.array(floats, dtype=float), rtol=1e-14, atol=1e-15)
    symbolic = ca.Function("f", [x := ca.SX.sym("x")], [fun(x)])
    for x_value, y in zip(xs, floats):
        assert float(symbolic(x_value)) == pytest.approx(float(y), rel=1e-13, abs=1e-15), x_value


# --------------------------------------------------------------------------------------------
# Bad parameters
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("field, value, rule", [
    ("kshape_active", 0.0, "> 0.0"),
    ("kshape_passive", -5.0, "> 0.0"),
    ("fmax_muscle_strain", 0.0, "> 0.0"),
    ("fmax_tendon_strain", -0.04, "> 0.0"),
    ("af", 0.0, "> 0.0"),
    ("flen", 1.0, r"> 1\.05263\d*"),
    ("flen", 1.05, r"> 1\.05263\d*"),
    ("flen", 0.5, r"> 1\.05263\d*"),
    ("af", float("nan"), "> 0.0"),
])
def test_thelen_curves_reject_bad_parameters(field, value, rule):
    with pytest.raises(ModelError, match=rf"thelen2003 curves: {field} must be {rule}, got {value}"):
        Thelen2003Curves(**{field: value})


def test_thelen_curves_reject_flen_below_linear_extrapolation_threshold():
    with pytest.raises(ModelError, match="flen"):
        Thelen2003Curves(flen=1.05)


@pytest.mark.parametrize("field", ["passive_fiber_strain_at_one_norm_force", "tendon_strain_at_one_norm_force"])
@pytest.mark.parametrize("value", [0.0, -0.049, float("nan")])
def test_degroote_curves_reject_bad_parameters(field, value):
    with pytest.raises(ModelError, match=rf"degroote2016 curves: {field} must be > 0, got {value}"):
        DeGroote2016Curves(**{field: value})


def test_thelen_force_velocity_smoothing():
    """fv_smoothing b: Thelen's curve where |v| >> 1/b, the mean of the two hyperbolas at v = 0's
    neighbourhood, smooth slope across v = 0; b = 0 is Thelen's curve, still the inverse's inverse."""
    v = np.linspace(-1.5, 1.0, 2001)
    exact = THELEN.force_velocity(v)
    assert np.allclose(Thelen2003Curves(fv_smoothing=0.0).force_velocity(v), exact, rtol=0, atol=0)
    assert np.allclose(THELEN.force_velocity_inverse(exact), v, atol=1e-12)
    k_s, k_l = 1.0 + 1.0 / thelen2003.AF, 2.0 + 2.0 / thelen2003.AF  # Thelen's slopes either side of v = 0
    for b in (1e3, 1e5):
        f = Thelen2003Curves(fv_smoothing=b).force_velocity(v)
        far = np.abs(v) > 20.0 / b
        assert np.max(np.abs(f - exact)[far]) < 1e-12
        assert np.max(np.abs(f - exact)) < (k_l - k_s) / b        # slope jump times the blend's width ~1/b
    w = ca.SX.sym("v")
    df = ca.Function("df", [w], [ca.jacobian(Thelen2003Curves(fv_smoothing=1e3).force_velocity(w), w)])
    for v0 in (-0.05, 0.05):                       # Thelen's own slope a little away from v = 0
        slope = (THELEN.force_velocity(v0 + 1e-7) - THELEN.force_velocity(v0 - 1e-7)) / 2e-7
        assert float(df(v0)) == pytest.approx(slope, rel=1e-6)
    assert float(df(0.0)) == pytest.approx(0.5 * (k_s + k_l), rel=1e-6)

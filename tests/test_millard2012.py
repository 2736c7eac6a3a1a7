"""Millard 2012 quintic Bezier curves (OpenSim 4.6 Millard2012EquilibriumMuscle).

Reference tables below were printed by ``tests/reference/millard_curves_opensim.py`` (run it
with ``/work/venv/bin/python``; it imports only opensim, never myodyn) from OpenSim 4.6's own
curve objects: the stand-alone classes with default properties, the inverse force-velocity
curve the muscle builds, and the flexor's curves of elbow1dof_Millard2012EquilibriumMuscle.osim
after ``initSystem`` (damped model).

Tolerances: OpenSim itself solves x(u) = x only to |x(u) - x| <= 100 eps = 2.2e-14, so its
values carry errors up to (max slope 28) x 2.2e-14 ~ 6e-13 and its slopes up to
|d2y/dx2| x 2.2e-14 ~ 1e-10 on the tendon curve. Hence OSIM_ABS = 1e-12 for values and
relative 1e-10 for first derivatives. Identities of our own evaluation use 1e-13 or tighter.
"""
from __future__ import annotations

import doctest
import math

import casadi as ca
import numpy as np
import pytest

from myodyn.errors import ModelError
from myodyn.muscle.curves import CURVE_SETS, Millard2012Curves, millard2012
from myodyn.muscle.curves.millard2012 import QuinticBezierCurve

OSIM_ABS = 1e-12       # OpenSim values (see the module docstring)
OSIM_SLOPE_REL = 1e-10  # OpenSim first derivatives, relative to max(1, |slope|)
EXACT = 1e-13          # our own identities

DAMPED = Millard2012Curves()                                # = the flexor's curves in OpenSim
CLASS_DEFAULT = Millard2012Curves(active_minimum_value=0.1)  # = OpenSim's stand-alone classes
UNDAMPED = DAMPED.opensim_undamped()

# ------------------------------------------------------------------------------------------
# OpenSim 4.6 tables (generated, do not edit by hand)
# ------------------------------------------------------------------------------------------
OSIM_ACTIVE_CLASS_DEFAULT = [
    (0.0, 0.1, 0.0),
    (0.3, 0.1, 0.0),
    (0.4441, 0.1, -1.3028165409788535e-15),
    (0.5, 0.11765335492808801, 1.7272178050555629),
    (0.58705, 0.40522400000000003, 3.5434067855893714),
    (0.65, 0.6261925371170568, 3.4065520108630487),
    (0.73, 0.8063052463472585, 1.0518678882725254),
    (0.84, 0.905224, 0.8616000000000007),
    (0.95, 0.9950854277615286, 0.46518131941174123),
    (1.0, 1.0, 0.0),
    (1.05, 0.996440999578492, -0.2731670425084024),
    (1.2, 0.823680970871459, -1.3874587616057144),
    (1.25, 0.7540188722592569, -1.3974371094027744),
    (1.43115, 0.4999999999999971, -1.4039028499228026),
    (1.5, 0.4033687054999136, -1.402586937692131),
    (1.7, 0.1326566444276262, -1.0678727938116754),
    (1.8123, 0.09999999999999994, -4.999445536779133e-15),
    (2.0, 0.1, 0.0),
]
OSIM_ACTIVE_MIN0 = [
    (0.0, 0.0, 0.0),
    (0.3, 0.0, 0.0),
    (0.4441, 0.0, -3.883256469482892e-15),
    (0.5, 0.09853248961876138, 3.4321403388509952),
    (0.58705, 0.40522400000000003, 3.5434067855893714),
    (0.65, 0.6261925371170568, 3.4065520108630487),
    (0.73, 0.8063052463472585, 1.0518678882725254),
    (0.84, 0.905224, 0.8616000000000007),
    (0.95, 0.9950854277615286, 0.46518131941174123),
    (1.0, 1.0, 0.0),
    (1.05, 0.996440999578492, -0.2731670425084024),
    (1.2, 0.823680970871459, -1.3874587616057144),
    (1.25, 0.7540188722592569, -1.3974371094027744),
    (1.43115, 0.4999999999999971, -1.4039028499228026),
    (1.5, 0.40334472696077894, -1.4037414321554196),
    (1.7, 0.12315699895846158, -1.3915701484303595),
    (1.8123, 0.0, 0.0),
    (2.0, 0.0, 0.0),
]
OSIM_FV_CLASS_DEFAULT = [
    (-1.5, 0.0, 0.0),
    (-1.0, 0.0, 2.7755575615628825e-16),
    (-0.95, 0.0028515625000000164, 0.12500000000000128),
    (-0.9, 0.012499999999999997, 0.2499999999999998),
    (-0.7, 0.06651872702326071, 0.31896304494874683),
    (-0.5, 0.15808560444169842, 0.6426314540218343),
    (-0.25, 0.38733295421975483, 1.2087953171774073),
    (-0.1, 0.6252142843129728, 2.2989532584779333),
    (0.0, 1.0, 5.000000000000003),
    (0.05, 1.172345715223604, 1.6892920334249197),
    (0.1, 1.225153837753858, 0.684734392201829),
    (0.25, 1.2832108099478385, 0.24844318322826184),
    (0.5, 1.3311315693144758, 0.16319551409785818),
    (0.8, 1.3774873121989104, 0.15039884225928143),
    (0.9, 1.3924999999999998, 0.15),
    (0.95, 1.3991328124999998, 0.0749999999999759),
    (1.0, 1.4, 0.0),
    (1.5, 1.4, 0.0),
]
OSIM_FV_INVERSE_MUSCLE = [
    (-0.2, -2.6, 8.0),
    (0.0, -1.0, 8.000000000000009),
    (0.005, -0.9648869153022935, 5.853507896505841),
    (0.01875, -0.9, 3.9999999999999982),
    (0.05, -0.7780282539261161, 3.6996602792578606),
    (0.1, -0.6238217264138235, 2.4625652649766168),
    (0.3, -0.33340490864679473, 1.0032729660239192),
    (0.5, -0.1690844717134244, 0.6522610674530681),
    (0.8, -0.04288022759264409, 0.2490111180601116),
    (1.0, 0.0, 0.20000000000000004),
    (1.1, 0.021967498196482544, 0.27059752511602875),
    (1.2, 0.07273845711678531, 0.9857784722800133),
    (1.3, 0.3438266783840049, 5.149339583101395),
    (1.35, 0.6434612761944651, 6.50985422248766),
    (1.38875, 0.9, 6.666666666666609),
    (1.395, 0.9431826954179667, 7.894818456199081),
    (1.4, 1.0, 13.333333333332833),
    (1.5, 2.333333333333335, 13.333333333333334),
]
OSIM_FV_UNDAMPED = [
    (-1.5, -0.0625, 0.125),
    (-1.0, 0.0, 0.12499999999999986),
    (-0.95, 0.0076757812500000185, 0.18750000000000183),
    (-0.9, 0.018749999999999996, 0.2500000000000001),
    (-0.7, 0.07271211402543236, 0.31798604288757654),
    (-0.5, 0.1637227089660051, 0.6377167407255808),
    (-0.25, 0.3911673239129734, 1.1991010516657825),
    (-0.1, 0.6269500855004968, 2.2770524995453747),
    (0.0, 1.0, 4.999999999999999),
    (0.05, 1.1706717402969025, 1.6526773283636955),
    (0.1, 1.222397407620815, 0.6724190192841645),
    (0.25, 1.2796862511522957, 0.24647537236957126),
    (0.5, 1.3274061788753553, 0.16295427854778774),
    (0.8, 1.373737532770885, 0.1503918908247329),
    (0.9, 1.38875, 0.1500000000000014),
    (0.95, 1.3958164062499994, 0.11249999999998692),
    (1.0, 1.4, 0.07500000000000281),
    (1.5, 1.4375, 0.075),
]
OSIM_PASSIVE_CLASS_DEFAULT = [
    (0.8, 0.0, 0.0),
    (1.0, 0.0, 0.0),
    (1.001, 4.922414422076817e-08, 0.0001513778453443046),
    (1.005, 8.39023274527987e-06, 0.005689624182861166),
    (1.01, 9.529054962971643e-05, 0.03386567050644026),
    (1.02, 0.000877438740108086, 0.12091012663596783),
    (1.035, 0.00349999999999997, 0.2000000000000001),
    (1.05, 0.006505492810261267, 0.20111974609460267),
    (1.1, 0.01704483509737836, 0.2273483592659682),
    (1.2, 0.04969203020562088, 0.48605870387525113),
    (1.25, 0.0804436748386255, 0.757114314411826),
    (1.3, 0.12611118348262854, 1.070514371194866),
    (1.4, 0.2628897766071385, 1.6581167677101247),
    (1.5, 0.4602615047912092, 2.3024398443553764),
    (1.6, 0.7170695270830669, 2.762089944079321),
    (1.7, 1.0, 2.857142857142859),
    (1.8, 1.285714285714286, 2.857142857142857),
    (2.0, 1.8571428571428572, 2.857142857142857),
]
OSIM_TENDON_CLASS_DEFAULT = [
    (0.98, 0.0, 0.0),
    (1.0, 5.437753723332103e-55, 2.0266482195400395e-34),
    (1.0005, 0.0001562108823510554, 0.9695327118765544),
    (1.001, 0.001265216213221277, 3.61259712263801),
    (1.0025, 0.01159072942097897, 9.065045811757672),
    (1.005, 0.03760449363141661, 11.25161365488998),
    (1.01, 0.09967827012198324, 13.8360369282014),
    (1.0144772727272726, 0.16666666666666666, 15.48205489092239),
    (1.015, 0.17476552193217526, 15.517225116343228),
    (1.02, 0.2609359826149298, 19.584008318410284),
    (1.025, 0.3657615177957237, 21.924208078975987),
    (1.03, 0.47939871234804565, 23.74160249737328),
    (1.035, 0.6074715067847551, 27.561016833987168),
    (1.037121212121212, 0.6666666666666666, 28.061224489796434),
    (1.04, 0.747448979591838, 28.06122448979592),
    (1.049, 0.9999999999999984, 28.06122448979592),
    (1.05, 1.0280612244897975, 28.06122448979592),
    (1.06, 1.3086734693877569, 28.06122448979592),
    (1.1, 2.4311224489795946, 28.06122448979592),
]
OSIM_PASSIVE_IN_USE = (0.2, 2.857142857142857, 0.75)
OSIM_TENDON_IN_USE = (28.06122448979592, 0.6666666666666666, 0.5)
OSIM_FLEXOR_SETTINGS = {'fiber_damping': 0.1, 'use_fiber_damping': True, 'minimum_activation': 0.01, 'minimum_value': 0.0, 'concentric_slope_at_vmax': 0.0, 'eccentric_slope_at_vmax': 0.0, 'minimum_fiber_length': 0.06217400000000001, 'optimal_fiber_length': 0.14}
OSIM_FLEXOR_ACTIVE = [
    (0.0, 0.0, 0.0),
    (0.3, 0.0, 0.0),
    (0.4441, 0.0, -3.883256469482892e-15),
    (0.5, 0.09853248961876138, 3.4321403388509952),
    (0.58705, 0.40522400000000003, 3.5434067855893714),
    (0.65, 0.6261925371170568, 3.4065520108630487),
    (0.73, 0.8063052463472585, 1.0518678882725254),
    (0.84, 0.905224, 0.8616000000000007),
    (0.95, 0.9950854277615286, 0.46518131941174123),
    (1.0, 1.0, 0.0),
    (1.05, 0.996440999578492, -0.2731670425084024),
    (1.2, 0.823680970871459, -1.3874587616057144),
    (1.25, 0.7540188722592569, -1.3974371094027744),
    (1.43115, 0.4999999999999971, -1.4039028499228026),
    (1.5, 0.40334472696077894, -1.4037414321554196),
    (1.7, 0.12315699895846158, -1.3915701484303595),
    (1.8123, 0.0, 0.0),
    (2.0, 0.0, 0.0),
]
OSIM_FLEXOR_FV = [
    (-1.5, 0.0, 0.0),
    (-1.0, 0.0, 2.7755575615628825e-16),
    (-0.95, 0.0028515625000000164, 0.12500000000000128),
    (-0.9, 0.012499999999999997, 0.2499999999999998),
    (-0.7, 0.06651872702326071, 0.31896304494874683),
    (-0.5, 0.15808560444169842, 0.6426314540218343),
    (-0.25, 0.38733295421975483, 1.2087953171774073),
    (-0.1, 0.6252142843129728, 2.2989532584779333),
    (0.0, 1.0, 5.000000000000003),
    (0.05, 1.172345715223604, 1.6892920334249197),
    (0.1, 1.225153837753858, 0.684734392201829),
    (0.25, 1.2832108099478385, 0.24844318322826184),
    (0.5, 1.3311315693144758, 0.16319551409785818),
    (0.8, 1.3774873121989104, 0.15039884225928143),
    (0.9, 1.3924999999999998, 0.15),
    (0.95, 1.3991328124999998, 0.0749999999999759),
    (1.0, 1.4, 0.0),
    (1.5, 1.4, 0.0),
]
OSIM_FLEXOR_PASSIVE = [
    (0.8, 0.0, 0.0),
    (1.0, 0.0, 0.0),
    (1.001, 4.922414422076817e-08, 0.0001513778453443046),
    (1.005, 8.39023274527987e-06, 0.005689624182861166),
    (1.01, 9.529054962971643e-05, 0.03386567050644026),
    (1.02, 0.000877438740108086, 0.12091012663596783),
    (1.035, 0.00349999999999997, 0.2000000000000001),
    (1.05, 0.006505492810261267, 0.20111974609460267),
    (1.1, 0.01704483509737836, 0.2273483592659682),
    (1.2, 0.04969203020562088, 0.48605870387525113),
    (1.25, 0.0804436748386255, 0.757114314411826),
    (1.3, 0.12611118348262854, 1.070514371194866),
    (1.4, 0.2628897766071385, 1.6581167677101247),
    (1.5, 0.4602615047912092, 2.3024398443553764),
    (1.6, 0.7170695270830669, 2.762089944079321),
    (1.7, 1.0, 2.857142857142859),
    (1.8, 1.285714285714286, 2.857142857142857),
    (2.0, 1.8571428571428572, 2.857142857142857),
]
OSIM_FLEXOR_TENDON = [
    (0.98, 0.0, 0.0),
    (1.0, 5.437753723332103e-55, 2.0266482195400395e-34),
    (1.0005, 0.0001562108823510554, 0.9695327118765544),
    (1.001, 0.001265216213221277, 3.61259712263801),
    (1.0025, 0.01159072942097897, 9.065045811757672),
    (1.005, 0.03760449363141661, 11.25161365488998),
    (1.01, 0.09967827012198324, 13.8360369282014),
    (1.0144772727272726, 0.16666666666666666, 15.48205489092239),
    (1.015, 0.17476552193217526, 15.517225116343228),
    (1.02, 0.2609359826149298, 19.584008318410284),
    (1.025, 0.3657615177957237, 21.924208078975987),
    (1.03, 0.47939871234804565, 23.74160249737328),
    (1.035, 0.6074715067847551, 27.561016833987168),
    (1.037121212121212, 0.6666666666666666, 28.061224489796434),
    (1.04, 0.747448979591838, 28.06122448979592),
    (1.049, 0.9999999999999984, 28.06122448979592),
    (1.05, 1.0280612244897975, 28.06122448979592),
    (1.06, 1.3086734693877569, 28.06122448979592),
    (1.1, 2.4311224489795946, 28.06122448979592),
]


def osim_value(y):
    return pytest.approx(y, abs=OSIM_ABS)


def osim_slope(dy):
    return pytest.approx(dy, abs=OSIM_SLOPE_REL * max(1.0, abs(dy)))


# Which of our functions each OpenSim table is compared with: (value, derivative)
OPENSIM_CASES = {
    "active class default (min 0.1)": (CLASS_DEFAULT.active_force_length, CLASS_DEFAULT.active_force_length_derivative,
                                       OSIM_ACTIVE_CLASS_DEFAULT),
    "active min 0": (DAMPED.active_force_length, DAMPED.active_force_length_derivative, OSIM_ACTIVE_MIN0),
    "force-velocity class default": (DAMPED.force_velocity, DAMPED.force_velocity_derivative, OSIM_FV_CLASS_DEFAULT),
    "force-velocity inverse (muscle's)": (DAMPED.force_velocity_inverse, DAMPED.force_velocity_inverse_derivative,
                                          OSIM_FV_INVERSE_MUSCLE),
    "force-velocity, undamped slopes": (UNDAMPED.force_velocity, UNDAMPED.force_velocity_derivative, OSIM_FV_UNDAMPED),
    "fiber force-length class default": (DAMPED.passive_force_length, DAMPED.passive_force_length_derivative,
                                         OSIM_PASSIVE_CLASS_DEFAULT),
    "tendon force-length class default": (DAMPED.tendon_force_length, DAMPED.tendon_stiffness, OSIM_TENDON_CLASS_DEFAULT),
    "flexor active": (DAMPED.active_force_length, DAMPED.active_force_length_derivative, OSIM_FLEXOR_ACTIVE),
    "flexor force-velocity": (DAMPED.force_velocity, DAMPED.force_velocity_derivative, OSIM_FLEXOR_FV),
    "flexor fiber force-length": (DAMPED.passive_force_length, DAMPED.passive_force_length_derivative,
                                  OSIM_FLEXOR_PASSIVE),
    "flexor tendon": (DAMPED.tendon_force_length, DAMPED.tendon_stiffness, OSIM_FLEXOR_TENDON),
}


def _all_curves(curves):
    """Every Bezier chain of a curve set, by name (the tendon inverse included)."""
    return {"active": curves.active_curve, "force_velocity": curves.force_velocity_curve,
            "force_velocity_inverse": curves.force_velocity_inverse_curve, "passive": curves.passive_curve,
            "tendon": curves.tendon_curve, "tendon_inverse": curves.tendon_curve.inverse(slope_at_min=0.0)}


def _bernstein(p, u):
    """Quintic Bezier by de Casteljau, straight from the control points (independent of the
    module's power-basis evaluation)."""
    q = list(p)
    for r in range(5, 0, -1):
        q = [(1.0 - u) * q[i] + u * q[i + 1] for i in range(r)]
    return q[0]


def _brute_force_value(curve, x):
    """y(x) by 100 bisection steps on the segment that holds x (OpenSim's calcIndex rule)."""
    if x < curve.x_min:
        return curve.y_at_min + curve.slope_at_min * (x - curve.x_min)
    if x > curve.x_max:
        return curve.y_at_max + curve.slope_at_max * (x - curve.x_max)
    i = max(k for k, seg in enumerate(curve.x_points) if x >= seg[0])
    lo, hi = 0.0, 1.0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _bernstein(curve.x_points[i], mid) < x else (lo, mid)
    return _bernstein(curve.y_points[i], 0.5 * (lo + hi))


# ------------------------------------------------------------------------------------------
# Agreement with OpenSim 4.6
# ------------------------------------------------------------------------------------------

class TestAgainstOpenSim:
    @pytest.mark.parametrize("case", sorted(OPENSIM_CASES))
    def test_values_and_slopes_match_opensim(self, case):
        value, slope, table = OPENSIM_CASES[case]
        for x, y, dy in table:
            assert value(x) == osim_value(y), f"{case}: value at {x}"
            assert slope(x) == osim_slope(dy), f"{case}: slope at {x}"

    def test_optional_properties_in_use_match_opensim(self):
        """OpenSim's fitted optional properties (k_low, k_iso, curviness) and (k_iso, f_toe, curviness)."""
        e0, e1 = millard2012.PASSIVE_STRAIN_AT_ZERO_FORCE, millard2012.PASSIVE_STRAIN_AT_ONE_NORM_FORCE
        explicit = Millard2012Curves(passive_stiffness_at_low_force=OSIM_PASSIVE_IN_USE[0],
                                     passive_stiffness_at_one_norm_force=OSIM_PASSIVE_IN_USE[1],
                                     passive_curviness=OSIM_PASSIVE_IN_USE[2],
                                     tendon_stiffness_at_one_norm_force=OSIM_TENDON_IN_USE[0],
                                     tendon_norm_force_at_toe_end=OSIM_TENDON_IN_USE[1],
                                     tendon_curviness=OSIM_TENDON_IN_USE[2])
        assert OSIM_PASSIVE_IN_USE[1] == pytest.approx(2.0 / (e1 - e0), rel=1e-15)
        assert explicit.passive_curve == DAMPED.passive_curve
        assert explicit.tendon_curve == DAMPED.tendon_curve

    def test_flexor_runs_the_damped_model_with_our_default_curve_parameters(self):
        s = OSIM_FLEXOR_SETTINGS
        assert s["use_fiber_damping"] and s["fiber_damping"] == 0.1
        assert s["minimum_value"] == DAMPED.active_minimum_value == 0.0
        assert s["concentric_slope_at_vmax"] == DAMPED.concentric_slope_at_vmax == 0.0
        assert s["eccentric_slope_at_vmax"] == DAMPED.eccentric_slope_at_vmax == 0.0
        assert s["minimum_activation"] == 0.01

    def test_minimum_fiber_length_is_min_active_length(self):
        """l_M_min = max(SignificantReal, 0.4441 l_M_opt, pennation minimum = 0 for alpha_0 = 0)."""
        s = OSIM_FLEXOR_SETTINGS
        assert s["minimum_fiber_length"] == pytest.approx(DAMPED.min_norm_active_fiber_length * s["optimal_fiber_length"],
                                                          rel=1e-15)


# ------------------------------------------------------------------------------------------
# Key points that define each curve
# ------------------------------------------------------------------------------------------

class TestKeyPoints:
    def test_active_force_length_peak_at_optimal_length(self):
        assert DAMPED.active_force_length(1.0) == pytest.approx(1.0, abs=EXACT)
        assert DAMPED.active_force_length_derivative(1.0) == pytest.approx(0.0, abs=EXACT)

    @pytest.mark.parametrize("curves", [DAMPED, CLASS_DEFAULT])
    def test_active_force_length_is_the_minimum_outside_the_active_range(self, curves):
        low = curves.active_minimum_value
        for x in (0.0, 0.3, curves.min_norm_active_fiber_length, curves.max_norm_active_fiber_length, 2.0, 3.0):
            assert curves.active_force_length(x) == pytest.approx(low, abs=EXACT)

    def test_active_shallow_slope_between_transition_and_plateau(self):
        """The factory's point (x1s, y1s) = (0.84, 1 - 0.8616 x 0.22 / 2) with the shallow slope."""
        x1s = 0.5 * (0.73 + 0.95)
        y1s = 1.0 - 0.5 * 0.8616 * (0.95 - 0.73)
        assert DAMPED.active_force_length(x1s) == pytest.approx(y1s, abs=EXACT)
        assert DAMPED.active_force_length_derivative(x1s) == pytest.approx(0.8616, abs=EXACT)

    def test_force_velocity_key_points(self):
        fv, dfv = DAMPED.force_velocity, DAMPED.force_velocity_derivative
        assert fv(-1.0) == pytest.approx(0.0, abs=EXACT)
        assert fv(0.0) == pytest.approx(1.0, abs=EXACT)
        assert fv(1.0) == pytest.approx(1.4, abs=EXACT)
        assert dfv(0.0) == pytest.approx(5.0, abs=EXACT)
        assert dfv(-0.9) == pytest.approx(0.25, abs=EXACT)
        assert dfv(0.9) == pytest.approx(0.15, abs=EXACT)
        # near-vmax points: the mean of the two slopes over the last 0.1 of velocity
        assert fv(-0.9) == pytest.approx(0.05 * (0.25 + 0.0), abs=EXACT)
        assert fv(0.9) == pytest.approx(1.4 - 0.05 * (0.15 + 0.0), abs=EXACT)

    def test_force_velocity_is_flat_beyond_vmax_with_zero_end_slopes(self):
        for v in (-3.0, -1.5, -1.0):
            assert DAMPED.force_velocity(v) == pytest.approx(0.0, abs=EXACT)
        for v in (1.0, 1.5, 3.0):
            assert DAMPED.force_velocity(v) == pytest.approx(1.4, abs=EXACT)

    def test_force_velocity_inverse_key_points_and_end_lines(self):
        inv = DAMPED.force_velocity_inverse
        assert inv(0.0) == pytest.approx(-1.0, abs=EXACT)
        assert inv(1.0) == pytest.approx(0.0, abs=EXACT)
        assert inv(1.4) == pytest.approx(1.0, abs=EXACT)
        # lines with slopes 1/(0.5 x 0.25) = 8 and 1/(0.5 x 0.15) outside [0, 1.4]
        assert inv(-0.1) == pytest.approx(-1.0 - 0.8, abs=EXACT)
        assert inv(1.5) == pytest.approx(1.0 + 0.1 / 0.075, abs=EXACT)

    def test_passive_force_length_key_points(self):
        f, df = DAMPED.passive_force_length, DAMPED.passive_force_length_derivative
        for x in (0.5, 0.9, 1.0):
            assert f(x) == 0.0
        assert f(1.7) == pytest.approx(1.0, abs=EXACT)
        assert df(1.7) == pytest.approx(2.0 / 0.7, abs=EXACT)
        assert f(2.0) == pytest.approx(1.0 + 0.3 * 2.0 / 0.7, abs=EXACT)   # linear beyond 1 + e1

    def test_tendon_force_length_key_points(self):
        f, k = DAMPED.tendon_force_length, DAMPED.tendon_stiffness
        for x in (0.9, 0.99, 1.0):
            assert f(x) == pytest.approx(0.0, abs=1e-50)
            assert k(x) == pytest.approx(0.0, abs=1e-30)
        assert f(1.049) == pytest.approx(1.0, abs=EXACT)
        k_iso = 1.375 / 0.049
        x_toe = 1.049 - (1.0 - 2.0 / 3.0) / k_iso
        assert f(x_toe) == pytest.approx(2.0 / 3.0, abs=EXACT)
        for x in (x_toe, 1.049, 1.1):
            assert k(x) == pytest.approx(k_iso, rel=1e-13)

    def test_tendon_inverse_is_slack_length_without_force(self):
        for f in (-1.0, -1e-3, 0.0):
            assert DAMPED.tendon_force_length_inverse(f) == 1.0

    def test_velocity_scale_is_one_and_name(self):
        assert DAMPED.velocity_scale(0.01) == 1.0 and DAMPED.velocity_scale(1.0) == 1.0
        assert DAMPED.name == "millard2012"
        assert CURVE_SETS["millard2012"] is Millard2012Curves


# ------------------------------------------------------------------------------------------
# Construction: C2 joints, domain ends, the unrolled solve
# ------------------------------------------------------------------------------------------

def _derivatives_at(p_x, p_y, u):
    """(y, dy/dx, d2y/dx2) of one segment at parameter u, from the Bernstein control points."""
    def d(p, order):
        q = list(p)
        for _ in range(order):
            q = [5.0 * (q[i + 1] - q[i]) if len(q) == 6 else (len(q) - 1) * (q[i + 1] - q[i]) for i in range(len(q) - 1)]
        # evaluate the remaining Bezier of degree 5 - order
        while len(q) > 1:
            q = [(1.0 - u) * q[i] + u * q[i + 1] for i in range(len(q) - 1)]
        return q[0]
    x1, y1 = d(p_x, 1), d(p_y, 1)
    x2, y2 = d(p_x, 2), d(p_y, 2)
    return d(p_y, 0), y1 / x1, (y2 * x1 - y1 * x2) / x1 ** 3


@pytest.mark.parametrize("curves", [DAMPED, CLASS_DEFAULT, UNDAMPED], ids=["damped", "class", "undamped"])
@pytest.mark.parametrize("which", ["active", "force_velocity", "force_velocity_inverse", "passive", "tendon"])
class TestConstruction:
    def test_segments_join_with_equal_value_slope_and_zero_curvature(self, curves, which):
        curve = _all_curves(curves)[which]
        for i in range(len(curve.x_points) - 1):
            xl, xr = curve.x_points[i][5], curve.x_points[i + 1][0]
            assert xl == xr
            left = _derivatives_at(curve.x_points[i], curve.y_points[i], 1.0)
            right = _derivatives_at(curve.x_points[i + 1], curve.y_points[i + 1], 0.0)
            assert left[0] == pytest.approx(right[0], abs=EXACT)
            assert left[1] == pytest.approx(right[1], abs=EXACT * max(1.0, abs(left[1])))
            assert left[2] == pytest.approx(0.0, abs=1e-9) and right[2] == pytest.approx(0.0, abs=1e-9)

    def test_ends_continue_into_the_extrapolation_lines(self, curves, which):
        curve = _all_curves(curves)[which]
        start = _derivatives_at(curve.x_points[0], curve.y_points[0], 0.0)
        end = _derivatives_at(curve.x_points[-1], curve.y_points[-1], 1.0)
        assert (curve.x_points[0][0], curve.x_points[-1][5]) == (curve.x_min, curve.x_max)
        assert start[0] == pytest.approx(curve.y_at_min, abs=EXACT)
        assert end[0] == pytest.approx(curve.y_at_max, abs=EXACT)
        assert start[1] == pytest.approx(curve.slope_at_min, abs=1e-12 * max(1.0, abs(curve.slope_at_min)))
        assert end[1] == pytest.approx(curve.slope_at_max, abs=1e-12 * max(1.0, abs(curve.slope_at_max)))
        # and the evaluated function is continuous there, in value and slope
        h = 1e-9
        for x0 in (curve.x_min, curve.x_max):
            assert curve.value(x0 - h) == pytest.approx(curve.value(x0 + h), abs=2 * h * (abs(curve.derivative(x0)) + 1e-3))

    def test_unrolled_solve_matches_brute_force_bisection(self, curves, which):
        """Fixed-count bisection + Newton against 100 bisection steps in Bernstein form."""
        curve = _all_curves(curves)[which]
        span = curve.x_max - curve.x_min
        xs = np.concatenate([np.linspace(curve.x_min - 0.1 * span, curve.x_max + 0.1 * span, 301),
                             curve.x_min + span * np.logspace(-12, -1, 23), curve.x_max - span * np.logspace(-12, -1, 23),
                             [seg[0] for seg in curve.x_points]])
        ours = curve.value(xs)
        for x, y in zip(xs, ours):
            assert y == pytest.approx(_brute_force_value(curve, x), abs=2e-14 * max(1.0, abs(curve.derivative(x))))


def test_tendon_inverse_solve_matches_brute_force_bisection():
    """The flat-start segment (force ~ u^3 at slack) is solved in cube-root form."""
    curve = _all_curves(DAMPED)["tendon_inverse"]
    fs = np.concatenate([[0.0], np.logspace(-15, 0, 61), np.linspace(0.0, 2.0, 201)])
    for f, l in zip(fs, DAMPED.tendon_force_length_inverse(fs)):
        assert l == pytest.approx(_brute_force_value(curve, f), abs=1e-15)


# ------------------------------------------------------------------------------------------
# Inverses
# ------------------------------------------------------------------------------------------

class TestInverses:
    def test_tendon_round_trips(self):
        f = np.concatenate([np.logspace(-12, 0, 49), np.linspace(0.0, 3.0, 301)])
        assert DAMPED.tendon_force_length(DAMPED.tendon_force_length_inverse(f)) == pytest.approx(f, abs=1e-14)
        l = np.linspace(1.0, 1.12, 241)
        assert DAMPED.tendon_force_length_inverse(DAMPED.tendon_force_length(l)) == pytest.approx(l, abs=1e-13)

    def test_tendon_inverse_slope_is_one_over_stiffness(self):
        """Central differences (h = 1e-6) where the inverse is smooth enough, CasADi's
        derivative down to f = 1e-10, where the slope grows like f^(-2/3)."""
        f_sym = ca.SX.sym("f")
        slope = ca.Function("s", [f_sym], [ca.jacobian(DAMPED.tendon_force_length_inverse(f_sym), f_sym)])
        for f in (1e-10, 1e-6, 0.01, 0.2, 0.5, 2.0 / 3.0, 1.0, 2.0):
            expected = 1.0 / DAMPED.tendon_stiffness(DAMPED.tendon_force_length_inverse(f))
            assert float(slope(f)) == pytest.approx(expected, rel=1e-10)
            if f >= 0.01:
                h = 1e-6
                fd = (DAMPED.tendon_force_length_inverse(f + h) - DAMPED.tendon_force_length_inverse(f - h)) / (2 * h)
                assert fd == pytest.approx(expected, rel=1e-6)

    def test_force_velocity_inverse_is_exact_for_the_undamped_slopes(self):
        """OpenSim's undamped model raises the slopes at vmax to 0.5 x near slopes, the inverse's
        end slopes: then both curves are exact inverses, the lines outside included."""
        v = np.linspace(-1.5, 1.5, 601)
        assert UNDAMPED.force_velocity_inverse(UNDAMPED.force_velocity(v)) == pytest.approx(v, abs=1e-13)
        f = np.linspace(-0.2, 1.6, 361)
        assert UNDAMPED.force_velocity(UNDAMPED.force_velocity_inverse(f)) == pytest.approx(f, abs=1e-13)

    def test_force_velocity_inverse_is_approximate_for_the_damped_slopes(self):
        """With slopes 0 at vmax (damped default) the muscle's inverse is only an initial guess:
        the near-vmax points move by 0.05 x 0.125 = 0.00625 in force."""
        v = np.linspace(-1.0, 1.0, 2001)
        err = np.abs(DAMPED.force_velocity_inverse(DAMPED.force_velocity(v)) - v)
        assert 0.03 < err.max() < 0.04
        assert DAMPED.force_velocity(-0.9) - UNDAMPED.force_velocity(-0.9) == pytest.approx(-0.00625, abs=EXACT)
        # but they agree at the isometric point
        assert DAMPED.force_velocity_inverse(1.0) == pytest.approx(0.0, abs=EXACT)


# ------------------------------------------------------------------------------------------
# Floats, arrays and CasADi symbols; derivatives
# ------------------------------------------------------------------------------------------

PROTOCOL = {
    "active_force_length": np.linspace(0.0, 2.2, 89),
    "passive_force_length": np.linspace(0.8, 2.1, 53),
    "force_velocity": np.linspace(-1.6, 1.6, 65),
    "force_velocity_inverse": np.linspace(-0.3, 1.7, 81),
    "tendon_force_length": np.linspace(0.97, 1.12, 61),
    "tendon_force_length_inverse": np.linspace(-0.2, 2.5, 55),
    "tendon_stiffness": np.linspace(0.97, 1.12, 61),
}

DERIVATIVES = {
    "active_force_length": "active_force_length_derivative",
    "passive_force_length": "passive_force_length_derivative",
    "force_velocity": "force_velocity_derivative",
    "force_velocity_inverse": "force_velocity_inverse_derivative",
    "tendon_force_length": "tendon_stiffness",
}


@pytest.mark.parametrize("method", sorted(PROTOCOL))
def test_float_array_and_symbolic_agree(method):
    fun = getattr(DAMPED, method)
    xs = PROTOCOL[method]
    floats = np.array([fun(float(x)) for x in xs])
    assert all(isinstance(fun(float(x)), float) for x in xs[:3])
    assert np.asarray(fun(xs)).shape == xs.shape
    assert fun(xs) == pytest.approx(floats, abs=1e-15)
    sym = ca.SX.sym("x")
    f = ca.Function("f", [sym], [fun(sym)])
    assert np.array(f(xs.reshape(1, -1))).ravel() == pytest.approx(floats, abs=1e-15)


@pytest.mark.parametrize("method", sorted(DERIVATIVES))
def test_derivatives_match_finite_differences_and_casadi(method):
    """Central differences (h = 1e-6, error ~ h^2 |y'''| / 6) away from joints and ends, and
    CasADi's derivative of the unrolled solve (first and second order) everywhere."""
    fun, dfun = getattr(DAMPED, method), getattr(DAMPED, DERIVATIVES[method])
    curve = {"active_force_length": DAMPED.active_curve, "passive_force_length": DAMPED.passive_curve,
             "force_velocity": DAMPED.force_velocity_curve, "force_velocity_inverse": DAMPED.force_velocity_inverse_curve,
             "tendon_force_length": DAMPED.tendon_curve}[method]
    xs = PROTOCOL[method] + 1.234e-3    # off the joints
    h = 1e-6
    fd = (fun(xs + h) - fun(xs - h)) / (2 * h)
    assert dfun(xs) == pytest.approx(fd, abs=1e-7 * max(1.0, float(np.max(np.abs(fd)))))
    sym = ca.SX.sym("x")
    y = fun(sym)
    f = ca.Function("f", [sym], [ca.jacobian(y, sym), ca.hessian(y, sym)[0]])
    for x in np.concatenate([xs, [seg[0] for seg in curve.x_points]]):
        d, dd = (float(v) for v in f(x))
        assert d == pytest.approx(dfun(x), abs=1e-12 * max(1.0, abs(dfun(x))))
        assert dd == pytest.approx(curve.second_derivative(x), abs=1e-9 * max(1.0, abs(curve.second_derivative(x))))


def test_casadi_slope_at_isometric_joint_is_exact():
    """v = 0 is a segment joint; the free final Newton steps keep CasADi's slope there at 5."""
    v = ca.SX.sym("v")
    slope = ca.Function("s", [v], [ca.jacobian(DAMPED.force_velocity(v), v)])
    assert float(slope(0.0)) == pytest.approx(5.0, abs=1e-12)


def test_tendon_stiffness_matches_finite_differences():
    l = np.linspace(0.995, 1.1, 211) + 3.1e-5
    h = 1e-7
    fd = (DAMPED.tendon_force_length(l + h) - DAMPED.tendon_force_length(l - h)) / (2 * h)
    assert DAMPED.tendon_stiffness(l) == pytest.approx(fd, abs=1e-6)


def test_symbolic_expression_stays_small():
    """The unrolled solve must stay cheap inside optimal control problems."""
    x = ca.SX.sym("x")
    for method in PROTOCOL:
        n = ca.Function("f", [x], [getattr(DAMPED, method)(x)]).n_nodes()
        assert n < 1500, (method, n)


# ------------------------------------------------------------------------------------------
# Parameters
# ------------------------------------------------------------------------------------------

class TestParameters:
    def test_opensim_mode_rules(self):
        assert CLASS_DEFAULT.opensim_damped() == DAMPED
        undamped = Millard2012Curves(active_minimum_value=0.0).opensim_undamped()
        assert (undamped.active_minimum_value, undamped.concentric_slope_at_vmax, undamped.eccentric_slope_at_vmax) == (
            0.1, 0.125, 0.075)

    def test_curve_parameters_change_the_curves(self):
        shifted = Millard2012Curves(tendon_strain_at_one_norm_force=0.033)
        assert shifted.tendon_force_length(1.033) == pytest.approx(1.0, abs=EXACT)
        assert shifted.tendon_stiffness(1.04) == pytest.approx(1.375 / 0.033, rel=1e-13)
        stiffer = Millard2012Curves(passive_strain_at_one_norm_force=0.5)
        assert stiffer.passive_force_length(1.5) == pytest.approx(1.0, abs=EXACT)

    @pytest.mark.parametrize("kwargs, match", [
        (dict(transition_norm_fiber_length=0.3), "transition_norm_fiber_length must be > min_norm"),
        (dict(max_norm_active_fiber_length=0.9), "max_norm_active_fiber_length must be > 1"),
        (dict(active_minimum_value=-0.1), "active_minimum_value must be >= 0"),
        (dict(shallow_ascending_slope=5.0), "shallow_ascending_slope must be in"),
        (dict(max_eccentric_velocity_force_multiplier=0.9), "max_eccentric_velocity_force_multiplier must be > 1"),
        (dict(isometric_slope=0.5), "isometric_slope must be > 1"),
        (dict(concentric_slope_near_vmax=0.0), "concentric_slope_near_vmax"),
        (dict(eccentric_curviness=1.5), "eccentric_curviness must be in"),
        (dict(passive_strain_at_one_norm_force=-0.1), "passive_strain_at_one_norm_force must be >"),
        (dict(passive_curviness=0.5), "given together with passive_curviness"),
        (dict(tendon_strain_at_one_norm_force=0.0), "tendon_strain_at_one_norm_force must be > 0"),
        (dict(tendon_stiffness_at_one_norm_force=10.0, tendon_norm_force_at_toe_end=0.5, tendon_curviness=0.5),
         "tendon_stiffness_at_one_norm_force must be > 1/strain"),
    ])
    def test_bad_parameters_are_rejected(self, kwargs, match):
        with pytest.raises(ModelError, match=match):
            Millard2012Curves(**kwargs)

    def test_curves_are_immutable_and_hashable(self):
        with pytest.raises(AttributeError):
            DAMPED.isometric_slope = 4.0
        assert hash(Millard2012Curves()) == hash(DAMPED) and Millard2012Curves() == DAMPED

    def test_a_bezier_chain_without_slope_cannot_be_inverted_silently(self):
        with pytest.raises(ValueError, match="slope 0"):
            DAMPED.tendon_curve.inverse()


def test_module_doctests():
    failed, attempted = doctest.testmod(millard2012, verbose=False)
    assert attempted > 0 and failed == 0

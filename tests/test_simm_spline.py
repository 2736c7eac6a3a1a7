"""SimmSpline (OpenSim's SIMM cubic spline) and the RigidTendonMuscle curve set.

Reference values come from OpenSim 4.6 itself: tests/reference/simm_spline_opensim.py
(imports opensim + numpy only; OpenSim cannot share a process with casadi) builds
opensim.SimmSpline objects from the same points, reads the three default curves of the
RigidTendonMuscles in src/myodyn/models/elbow1dof_RigidTendonMuscle.osim, and evaluates the
elbow model. Its output is pasted below unchanged. Values are printed with repr (17
significant digits); agreement is required to OSIM_ABS = 1e-10 (the reproduction is in fact
bitwise, see test_bitwise_equal_to_opensim).
"""
from __future__ import annotations

import doctest
import math

import casadi as ca
import numpy as np
import pytest

from myodyn.errors import ModelError
from myodyn.muscle.curves import rigid_tendon_simm, simm_spline
from myodyn.muscle.curves.rigid_tendon_simm import SimmSplineCurves
from myodyn.muscle.curves.simm_spline import SimmSpline

OSIM_ABS = 1e-10    # OpenSim reference values (printed with repr)
EXACT = 1e-12       # identities that hold up to rounding (relative, for values of order 1)

# ---------------------------------------------------------------------------------------------
# Output of tests/reference/simm_spline_opensim.py (OpenSim 4.6), pasted unchanged.
# SPLINES / RIGID_TENDON_CURVES rows: (x, calcValue, calcDerivative order 1, order 2)
# TEST_VECTORS_RIGID_TENDON_MUSCLE: for later use by the rigid-tendon formulation's tests
# (columns in TEST_VECTORS_COLUMNS; SI units: m, m/s, N; q in deg, qdot in rad/s). Here they
# only check the curves and the force formula stated in rigid_tendon_simm's docstring.
# ---------------------------------------------------------------------------------------------
# opensim 4.6
# rows: (x, calcValue, calcDerivative order 1, calcDerivative order 2)
SPLINES = {
    'two': {'x': (-0.5, 1.5), 'y': (2.0, -1.0), 'rows': [
        (-1.5, 3.5, -1.5, 0.0),
        (-0.51, 2.015, -1.5, 0.0),
        (-0.5000000000003, 2.00000000000045, -1.5, 0.0),
        (-0.5, 2.0, -1.5, 0.0),
        (-0.4999999999999, 2.0, -1.5, 0.0),
        (-0.4999999999997, 1.9999999999995501, -1.5, 0.0),
        (-0.2142857142857143, 1.5714285714285714, -1.5, 0.0),
        (0.0714285714285714, 1.1428571428571428, -1.5, 0.0),
        (0.3571428571428571, 0.7142857142857144, -1.5, 0.0),
        (0.5, 0.5, -1.5, 0.0),
        (0.6428571428571428, 0.2857142857142858, -1.5, 0.0),
        (0.9285714285714284, -0.14285714285714235, -1.5, 0.0),
        (1.2142857142857142, -0.5714285714285712, -1.5, 0.0),
        (1.4999999999997, -0.9999999999995501, -1.5, 0.0),
        (1.4999999999999, -1.0, -1.5, 0.0),
        (1.5, -1.0, -1.5, 0.0),
        (1.5000000000001, -1.0000000000001499, -1.5, 0.0),
        (1.5000000000003, -1.0000000000004499, -1.5, 0.0),
        (1.51, -1.0150000000000001, -1.5, 0.0),
        (2.5, -2.5, -1.5, 0.0),
    ]},
    'three': {'x': (0.0, 0.4, 1.0), 'y': (1.0, 3.0, 2.0), 'rows': [
        (-0.5, -2.833333333333334, 7.666666666666668, 0.0),
        (-0.01, 0.9233333333333333, 7.666666666666668, 0.0),
        (-3e-13, 0.9999999999977, 7.666666666666668, 0.0),
        (0.0, 1.0, 7.666666666666668, -13.333333333333336),
        (1e-13, 1.0, 7.666666666666668, -13.333333333333336),
        (3e-13, 1.0000000000023, 7.6666666666626675, -13.333333333333336),
        (0.2, 2.2666666666666666, 5.0, -13.333333333333336),
        (0.4, 3.0, 2.333333333333334, -13.333333333333336),
        (0.6000000000000001, 3.2, -0.3333333333333339, -13.333333333333334),
        (0.7, 3.1, -1.666666666666666, -13.333333333333334),
        (0.8, 2.8666666666666667, -3.0, -13.333333333333334),
        (0.9999999999997, 2.0000000000017, -5.666666666662667, -13.333333333333334),
        (0.9999999999999, 2.0, -5.666666666666668, -13.333333333333334),
        (1.0, 2.0, -5.666666666666668, -13.333333333333334),
        (1.0000000000001, 1.9999999999994338, -5.666666666666668, 0.0),
        (1.0000000000003, 1.9999999999983, -5.666666666666668, 0.0),
        (1.01, 1.9433333333333334, -5.666666666666668, 0.0),
        (1.5, -0.8333333333333339, -5.666666666666668, 0.0),
    ]},
    'four': {'x': (0.0, 1.0, 2.0, 3.0), 'y': (0.0, 1.0, 8.0, 27.0), 'rows': [
        (-1.5, 0.0, 0.0, 0.0),
        (-0.01, 0.0, 0.0, 0.0),
        (-3e-13, 0.0, 0.0, 0.0),
        (0.0, 0.0, 0.0, -0.0),
        (1e-13, 0.0, 0.0, -0.0),
        (3e-13, 2.6999999999999995e-38, 2.6999999999999997e-25, 1.8e-12),
        (0.5, 0.125, 0.75, 3.0),
        (1.0, 1.0, 3.0, 6.0),
        (1.5, 3.375, 6.75, 9.0),
        (2.0, 8.0, 12.0, 12.0),
        (2.5, 15.625, 18.75, 15.0),
        (2.9999999999997, 26.999999999991896, 26.999999999994596, 17.9999999999982),
        (2.9999999999999, 27.0, 27.0, 18.0),
        (3.0, 27.0, 27.0, 18.0),
        (3.0000000000001, 27.000000000002697, 27.0, 0.0),
        (3.0000000000003, 27.000000000008107, 27.0, 0.0),
        (3.01, 27.269999999999996, 27.0, 0.0),
        (4.5, 67.5, 27.0, 0.0),
    ]},
    'seven': {'x': (-1.0, -0.3, 0.2, 0.25, 0.9, 1.7, 3.0), 'y': (0.5, -0.2, 0.8, 0.75, 2.0, 1.1, 1.3), 'rows': [
        (-3.0, 16.894112733883205, -8.197056366941602, 0.0),
        (-1.01, 0.5819705636694161, -8.197056366941602, 0.0),
        (-1.0000000000003, 0.5000000000024589, -8.197056366941602, 0.0),
        (-1.0, 0.5, -8.197056366941602, 29.472109100352633),
        (-0.9999999999999, 0.5, -8.197056366941602, 29.472109100352633),
        (-0.9999999999997, 0.499999999997541, -8.197056366932761, 29.47210910034118),
        (-0.65, -0.8366439551238709, -0.22045454545454568, 16.108472736716266),
        (-0.3, -0.2, 3.078874548759784, 2.744836373079903),
        (-0.04999999999999999, 0.545177046221833, 2.4412709105074395, -7.84566547909866),
        (0.2, 0.7999999999999998, -0.8439581907895457, -18.436167331277222),
        (0.225, 0.775045132777184, -1.0762155935178697, -0.144424886988741),
        (0.25, 0.75, -0.8511794351389828, 18.147317557299736),
        (0.575, 1.177977616932319, 2.7039823850535503, 3.730601336192777),
        (0.9, 2.0, 1.573711433386321, -10.686114884914186),
        (1.3, 1.9321688346193286, -1.5189336301448386, -4.777110432741607),
        (2.35, 0.14866756080900034, -0.2626768346595927, 4.976721605637868),
        (2.9999999999997, 1.2999999999987322, 4.221761174519614, 8.821549191842989),
        (2.9999999999999, 1.3, 4.221761174522262, 8.821549191844763),
        (3.0, 1.3, 4.221761174522262, 8.821549191844763),
        (3.0000000000001, 1.300000000000422, 4.221761174522262, 0.0),
        (3.0000000000003, 1.3000000000012675, 4.221761174522262, 0.0),
        (3.01, 1.3422176117452218, 4.221761174522262, 0.0),
        (5.0, 9.743522349044525, 4.221761174522262, 0.0),
    ]},
}
RIGID_TENDON_CURVES = {
    'active_force_length_curve': {'x': (-5.307692, -4.307692, -1.923077, -0.884615, -0.269231, 0.230769, 0.461538, 0.52725, 0.62875, 0.71875, 0.86125, 1.045, 1.2175, 1.43875, 1.5, 1.615385, 2.0, 2.961538, 3.692308, 5.461538, 9.901902),
        'y': (0.012188, 0.021899, 0.036466, 0.052493, 0.075312, 0.114158, 0.157859, 0.226667, 0.636667, 0.856667, 0.95, 0.993333, 0.77, 0.246667, 0.193821, 0.133252, 0.072683, 0.044417, 0.036341, 0.021899, 0.007332),
        'rows': [
        (-6.307692, -0.001097228803798025, 0.013285228803798024, 0.0),
        (-5.308692000000001, 0.012174714771196197, 0.013285228803798024, 0.0),
        (-5.307692, 0.012188, 0.013285228803798024, -0.008861455401701801),
        (-5.3076919999999, 0.012188, 0.013285228803798024, -0.008861455401701801),
        (0.2, 0.11059859173261682, 0.11236941276024306, 0.21179629196240973),
        (0.35, 0.13135415359552402, 0.18132889064433005, 0.822418817438726),
        (0.5, 0.17977701783047897, 1.074235286979608, 38.648763144812676),
        (0.6499999999999999, 0.7100535984319699, 3.0825883652440713, -33.19137103248912),
        (0.8, 0.9258311377994433, 0.4783366388429757, -5.5046682845724035),
        (0.95, 0.987520799511896, 0.35241858170829027, -3.78103342440258),
        (1.0999999999999999, 0.9580517822808172, -0.9431634966448501, -11.039703211950338),
        (1.25, 0.6910982695332489, -2.563801692478736, -6.817185863579588),
        (1.4, 0.31060100286851405, -1.9710530085687619, 14.720501649045914),
        (1.5499999999999998, 0.16465777641554613, -0.5408961740450636, 1.7632635886849946),
        (1.7, 0.10471947646898755, -0.2639550006530549, 1.5809646273475129),
        (1.8499999999999999, 0.0799129053657252, -0.08679376781020104, 0.7811851438905404),
        (2.0, 0.072683, -0.029599457485892933, -0.018594339566433415),
        (9.9019019999999, 0.007332, 1.0145797320785382e-05, 0.0010098416789379042),
        (9.901902, 0.007332, 1.0145797320785382e-05, 0.0010098416789379042),
        (9.902902, 0.007332010145797321, 1.0145797320785382e-05, 0.0),
        (10.901902, 0.007342145797320785, 1.0145797320785382e-05, 0.0),
    ]},
    'passive_force_length_curve': {'x': (-5.0, 0.998, 0.999, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.601, 1.602, 5.0),
        'y': (0.0, 0.0, 0.0, 0.0, 0.035, 0.12, 0.26, 0.55, 1.17, 2.0, 2.0, 2.0, 2.0),
        'rows': [
        (-6.0, 0.00033513500363418694, -0.00033513500363418694, 0.0),
        (-5.001, 3.351350036342989e-07, -0.00033513500363418694, 0.0),
        (-5.0, 0.0, -0.00033513500363418694, 0.00011174891751723472),
        (-4.9999999999999, 0.0, -0.00033513500363418694, 0.00011174891751723472),
        (0.9, -3.2306612054232605e-05, 0.0003241836097174979, 0.00011174891751723472),
        (0.975, -7.678547494903368e-06, 0.0003325647785312904, 0.00011174891751723472),
        (1.05, 0.009490495275649737, 0.36363682125135727, 6.407603779480201),
        (1.125, 0.052519181221042155, 0.7564488382160098, 4.2961981102599225),
        (1.2, 0.12, 1.0252276455915488, 2.871236753087784),
        (1.275, 0.21472162046298737, 1.6307381490956088, 13.2757100070205),
        (1.35, 0.3819392750175515, 2.885794064769775, 18.448579985959153),
        (1.425, 0.6546650107475231, 4.606203397516017, 40.27571000702032),
        (1.5, 1.17, 9.89065364980379, 100.64296338732034),
        (1.575, 1.915457906515896, 6.2628978340037795, -197.38311847532063),
        (1.65, 2.0005849668175304, 0.0120121917380893, -0.007275706685699152),
        (1.725, 2.0014654182728333, 0.011466513736661863, -0.007275706685699152),
        (1.8, 2.0023049438780296, 0.010920835735234426, -0.007275706685699152),
        (4.9999999999999, 2.0, -0.012361425659002858, -0.007275706685699152),
        (5.0, 2.0, -0.012361425659002858, -0.007275706685699152),
        (5.001, 1.999987638574341, -0.012361425659002858, 0.0),
        (6.0, 1.9876385743409972, -0.012361425659002858, 0.0),
    ]},
    'force_velocity_curve': {'x': (-1.001, -1.0, -0.95, -0.9, -0.85, -0.8, -0.75, -0.7, -0.65, -0.6, -0.55, -0.5, -0.45, -0.4, -0.35, -0.3, -0.25, -0.2, -0.15, -0.1, -0.05, 0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95, 1.0),
        'y': (0.0, 0.0, 0.010417, 0.021739, 0.034091, 0.047619, 0.0625, 0.078947, 0.097222, 0.117647, 0.140625, 0.166667, 0.196429, 0.230769, 0.270833, 0.318182, 0.375, 0.444444, 0.53125, 0.642857, 0.791667, 1.0, 1.482014, 1.601571, 1.655791, 1.686739, 1.706751, 1.720753, 1.731099, 1.739055, 1.745365, 1.75049, 1.754736, 1.758312, 1.761364, 1.763999, 1.766298, 1.768321, 1.770115, 1.771717, 1.773155, 1.774455),
        'rows': [
        (-2.001, 0.0069270429875230456, -0.0069270429875230456, 0.0),
        (-1.2, 0.0013784815545170865, -0.0069270429875230456, 0.0),
        (-1.0019999999999998, 6.927042987522282e-06, -0.0069270429875230456, 0.0),
        (-1.001, 0.0, -0.0069270429875230456, 13.931394847111285),
        (-1.0009999999999, 0.0, -0.0069270429875230456, 13.931394847111285),
        (-1.0, 0.0, 0.006888388551491209, 13.699468230920282),
        (-0.8, 0.047619, 0.2824492127830965, 0.6079894652920175),
        (-0.6, 0.117647, 0.4325188913692078, 1.0144880357358024),
        (-0.4, 0.230769, 0.739695712843197, 2.268289467443478),
        (-0.20000000000000007, 0.4444439999999999, 1.5583894002111296, 7.83766864831169),
        (0.0, 1.0, 7.9685479281161165, 244.4466283050373),
        (0.19999999999999996, 1.686739, 0.42488865431575973, 0.21382252893755194),
        (0.3999999999999999, 1.739055, 0.14043100914155252, -0.6186576911324106),
        (0.5999999999999999, 1.758312, 0.06586711914515653, -0.20701460861533572),
        (0.7999999999999998, 1.768321, 0.038030105019277415, -0.09097638019690403),
        (0.9999999999999, 1.774455, 0.024793254593958237, -0.04480314957493755),
        (0.9999999999999998, 1.774455, 0.024793254593958237, -0.04480314957493755),
        (1.0, 1.774455, 0.024793254593958237, -0.04480314957493755),
        (1.001, 1.774479793254594, 0.024793254593958237, 0.0),
        (1.2, 1.7794136509187914, 0.024793254593958237, 0.0),
        (2.0, 1.799248254593958, 0.024793254593958237, 0.0),
    ]},
}
# OpenSim 4.6, elbow1dof_RigidTendonMuscle.osim, control 0.5 on both muscles
TEST_VECTORS_COLUMNS = ('q_deg', 'qdot', 'muscle', 'excitation', 'activation', 'l_MT', 'v_MT', 'moment_arm', 'fiber_length', 'norm_fiber_length', 'fiber_velocity', 'norm_fiber_velocity', 'f_AL', 'f_PE', 'f_V', 'cos_pennation', 'fiber_force', 'tendon_force')
TEST_VECTORS_RIGID_TENDON_MUSCLE = [
    (30.0, 0.0, 'flexor', 0.5, 0.5, 0.31071826614404313, 0.0, 0.026238294029760217, 0.17071826614404312, 1.219416186743165, 0.0, 0.0, 0.7656362159670086, 0.14061646135599562, 1.0, 1.0, 314.06074160369997, 314.06074160369997),
    (30.0, 0.0, 'extensor', 0.5, 0.5, 0.25904509849620333, 0.0, -0.02395434588165625, 0.09904509849620333, 0.8253758208016945, 0.0, 0.0, 0.936566524126683, 0.0, 1.0, 1.0, 374.6266096506732, 374.6266096506732),
    (30.0, 1.0, 'flexor', 0.5, 0.5, 0.31071826614404313, -0.026238294029760217, 0.026238294029760217, 0.17071826614404312, 1.219416186743165, -0.026238294029760217, -0.018741638592685867, 0.7656362159670086, 0.14061646135599562, 0.8875063998431378, 1.0, 288.2219893003182, 288.2219893003182),
    (30.0, 1.0, 'extensor', 0.5, 0.5, 0.25904509849620333, 0.02395434588165625, -0.02395434588165625, 0.09904509849620333, 0.8253758208016945, 0.02395434588165625, 0.01996195490138021, 0.936566524126683, 0.0, 1.1936460266359905, 1.0, 447.1715640816383, 447.1715640816383),
    (90.0, 0.0, 'flexor', 0.5, 0.5, 0.2727343029396926, 0.0, 0.04047895655590189, 0.13273430293969257, 0.9481021638549468, 0.0, 0.0, 0.986845242115872, 0.0, 1.0, 1.0, 296.0535726347616, 296.0535726347616),
    (90.0, 0.0, 'extensor', 0.5, 0.5, 0.2901723625709382, 0.0, -0.029637557222209836, 0.1301723625709382, 1.0847696880911517, 0.0, 0.0, 0.9711382833427584, 0.025777925287525115, 1.0, 1.0, 409.07765356712343, 409.07765356712343),
    (90.0, 1.0, 'flexor', 0.5, 0.5, 0.2727343029396926, -0.04047895655590189, 0.04047895655590189, 0.13273430293969257, 0.9481021638549468, -0.04047895655590189, -0.028913540397072775, 0.986845242115872, 0.0, 0.8494513860964271, 1.0, 251.48311763339748, 251.48311763339748),
    (90.0, 1.0, 'extensor', 0.5, 0.5, 0.2901723625709382, 0.029637557222209836, -0.029637557222209836, 0.1301723625709382, 1.0847696880911517, 0.029637557222209836, 0.02469796435184153, 0.9711382833427584, 0.025777925287525115, 1.2446089334272257, 1.0, 504.09729344665107, 504.09729344665107),
]
# same columns; flexor pennation_angle_at_optimal = 0.3 rad, extensor tendon_slack_length = 0.3 m
TEST_VECTORS_RIGID_TENDON_MUSCLE_VARIANTS = [
    (30.0, 1.0, 'flexor', 0.5, 0.5, 0.31071826614404313, -0.026238294029760217, 0.026238294029760217, 0.17566000503561843, 1.2547143216829886, -0.026238294029760217, -0.018741638592685867, 0.678938435574329, 0.1841795179420116, 0.8875063998431378, 0.9718675922241191, 291.2763727667184, 283.0820670725656),
    (30.0, 1.0, 'extensor', 0.5, 0.5, 0.25904509849620333, 0.02395434588165625, -0.02395434588165625, 0.0, 0.0, 0.02395434588165625, 0.01996195490138021, 0.09190565071905643, 0.0, 1.1936460266359905, 1.0, 43.881125922478745, 43.881125922478745),
]
# ---------------------------------------------------------------------------------------------

CURVES = SimmSplineCurves()
ALL_SPLINES = {**{f"points:{k}": v for k, v in SPLINES.items()},
               **{f"curve:{k}": v for k, v in RIGID_TENDON_CURVES.items()}}


def make(name):
    d = ALL_SPLINES[name]
    return SimmSpline(d["x"], d["y"])


def sx_function(fun):
    """CasADi Function t -> [fun(t), d fun/dt (automatic differentiation)] from an SX symbol."""
    t = ca.SX.sym("t")
    y = fun(t)
    return ca.Function("f", [t], [y, ca.jacobian(y, t)])


def interior_points(s, per_interval=7):
    """Points strictly inside every interval (no knots)."""
    x = np.asarray(s.x)
    u = (np.arange(per_interval) + 0.5) / per_interval
    return (x[:-1, None] + u[None, :] * np.diff(x)[:, None]).ravel()


# ---------------------------------------------------------------------------------------------
# Agreement with OpenSim
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", sorted(ALL_SPLINES))
def test_value_and_derivatives_match_opensim(name):
    s = make(name)
    rows = np.array(ALL_SPLINES[name]["rows"])
    t = rows[:, 0]
    assert np.asarray(s.value(t)) == pytest.approx(rows[:, 1], abs=OSIM_ABS)
    assert np.asarray(s.derivative(t)) == pytest.approx(rows[:, 2], abs=OSIM_ABS)
    assert np.asarray(s.derivative(t, order=2)) == pytest.approx(rows[:, 3], abs=OSIM_ABS)
    # the rows include points outside the data range on both sides and within 2e-13 of the ends
    assert t.min() < s.x[0] and t.max() > s.x[-1]


@pytest.mark.parametrize("name", sorted(ALL_SPLINES))
def test_bitwise_equal_to_opensim(name):
    """Same operations in the same order as SimmSpline.cpp, and the same interval at knots:
    the results are the very same doubles (a stronger statement than the 1e-10 above; if a
    platform's compiler fuses operations this may break while the 1e-10 test still holds)."""
    s = make(name)
    for t, v, d1, d2 in ALL_SPLINES[name]["rows"]:
        near_end = (0 < abs(t - s.x[0]) <= 2e-13) or (0 < abs(t - s.x[-1]) <= 2e-13)
        if near_end:   # myodyn's value there is the end tangent (see SimmSpline.value), off by <= 2e-13 |b|
            assert float(s.value(t)) == pytest.approx(v, abs=2e-13 * max(abs(s.b[0]), abs(s.b[-1]), 1.0)), t
            assert (float(s.derivative(t)), float(s.derivative(t, 2))) == (d1, d2), t
            continue
        assert (float(s.value(t)), float(s.derivative(t)), float(s.derivative(t, 2))) == (v, d1, d2), t


def test_default_points_are_opensims():
    """The defaults equal, point for point, the curves OpenSim reads for the elbow muscles
    (which the script checked equal to a fresh RigidTendonMuscle's)."""
    for field in ("active_force_length_curve", "passive_force_length_curve", "force_velocity_curve"):
        spline = getattr(CURVES, field)
        assert spline.x == RIGID_TENDON_CURVES[field]["x"]
        assert spline.y == RIGID_TENDON_CURVES[field]["y"]
    assert (CURVES.active_force_length_curve.size, CURVES.passive_force_length_curve.size,
            CURVES.force_velocity_curve.size) == (21, 13, 42)


# ---------------------------------------------------------------------------------------------
# Spline properties
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", sorted(ALL_SPLINES))
def test_interpolates_its_points(name):
    s = make(name)
    assert np.asarray(s.value(np.array(s.x))) == pytest.approx(np.array(s.y), rel=EXACT, abs=1e-14)
    for x, y in zip(s.x, s.y):
        assert float(s.value(x)) == pytest.approx(y, rel=EXACT, abs=1e-14)


@pytest.mark.parametrize("name", sorted(ALL_SPLINES))
def test_value_slope_and_curvature_continuous_at_knots(name):
    """Each cubic piece ends where the next starts, with the same slope and second
    derivative (C2), checked on the coefficients and through the public API one ulp away."""
    s = make(name)
    x, y, b, c, d = s.x, s.y, s.b, s.c, s.d
    for k in range(len(x) - 1):
        h = x[k + 1] - x[k]
        scale_y = 1.0 + abs(y[k + 1])
        scale_b = 1.0 + abs(b[k + 1]) + abs(c[k]) * h + abs(d[k]) * h * h
        scale_c = 1.0 + abs(c[k + 1]) + abs(d[k]) * h
        assert y[k] + h * (b[k] + h * (c[k] + h * d[k])) == pytest.approx(y[k + 1], abs=EXACT * scale_y)
        assert b[k] + h * (2 * c[k] + 3 * h * d[k]) == pytest.approx(b[k + 1], abs=EXACT * scale_b)
        assert c[k] + 3 * h * d[k] == pytest.approx(c[k + 1], abs=EXACT * scale_c)
    for xk in x[1:-1]:
        left, right = np.nextafter(xk, -np.inf), np.nextafter(xk, np.inf)
        for f in (s.value, s.derivative, lambda t: s.derivative(t, 2)):
            fl, fr, fk = float(f(left)), float(f(right)), float(f(xk))
            assert fl == pytest.approx(fk, rel=1e-10, abs=1e-10) and fr == pytest.approx(fk, rel=1e-10, abs=1e-10)


@pytest.mark.parametrize("name", sorted(ALL_SPLINES))
def test_derivatives_against_finite_differences(name):
    """Five-point central differences are exact for cubics (and quadratics), so on a piece
    they differ from the analytic derivatives by rounding only: about 3 eps S / h, where S
    bounds the terms summed when f (or f') is evaluated plus the argument's rounding |t| |f'|."""
    s = make(name)
    span = s.x[-1] - s.x[0]
    hk = np.diff(s.x)
    h = min(1e-4, 0.02 * hk.min())
    t = np.concatenate([interior_points(s), [s.x[0] - 0.3 * span, s.x[-1] + 0.3 * span]])
    t = t[[all(abs(ti - xk) > 2.5 * h for xk in s.x) for ti in t]]   # stencil within one piece

    def five_point(f):
        return (f(t - 2 * h) - 8 * f(t - h) + 8 * f(t + h) - f(t + 2 * h)) / (12 * h)

    eps = np.finfo(float).eps
    b, c, d = (np.asarray(v[:-1]) for v in (s.b, s.c, s.d))
    S0 = max(np.abs(s.y).max() + (np.abs(b) * hk + np.abs(c) * hk ** 2 + np.abs(d) * hk ** 3).max(),
             np.abs(s.y).max() + 0.3 * span * max(abs(s.b[0]), abs(s.b[-1])))
    S1 = max((np.abs(b) + 2 * np.abs(c) * hk + 3 * np.abs(d) * hk ** 2).max(), abs(s.b[-1]))
    S2 = (2 * np.abs(c) + 6 * np.abs(d) * hk).max()
    t_max = np.abs(t).max()
    err1 = np.abs(five_point(s.value) - s.derivative(t)).max()
    err2 = np.abs(five_point(s.derivative) - s.derivative(t, 2)).max()
    assert err1 <= 3 * eps * (1 + S0 + t_max * S1) / h
    assert err2 <= 3 * eps * (1 + S1 + t_max * S2) / h
    # linear beyond the ends: second derivative 0, first = end slope
    assert float(s.derivative(s.x[-1] + span, 2)) == 0.0 and float(s.derivative(s.x[0] - span)) == s.b[0]


@pytest.mark.parametrize("name", sorted(ALL_SPLINES))
def test_derivative_equals_automatic_differentiation(name):
    s = make(name)
    f = sx_function(s.value)
    g = sx_function(s.derivative)
    span = s.x[-1] - s.x[0]
    for t in list(interior_points(s, 3)) + [s.x[0] - 0.5 * span, s.x[-1] + 0.5 * span]:
        _, ad1 = f(t)
        _, ad2 = g(t)
        assert float(ad1) == pytest.approx(float(s.derivative(t)), rel=EXACT, abs=EXACT)
        assert float(ad2) == pytest.approx(float(s.derivative(t, 2)), rel=EXACT, abs=EXACT)


@pytest.mark.parametrize("name", sorted(ALL_SPLINES))
def test_float_array_and_symbolic_agree(name):
    s = make(name)
    rows = np.array(ALL_SPLINES[name]["rows"])
    t = np.concatenate([rows[:, 0], interior_points(s, 2)])
    for fun in (s.value, s.derivative, lambda u: s.derivative(u, 2)):
        arr = np.asarray(fun(t))
        assert arr.shape == t.shape
        floats = np.array([float(fun(float(ti))) for ti in t])
        sx = sx_function(fun)
        sym = np.array([float(sx(ti)[0]) for ti in t])
        mx_t = ca.MX.sym("t")
        mx = ca.Function("m", [mx_t], [fun(mx_t)])
        mxs = np.array([float(mx(ti)) for ti in t])
        np.testing.assert_array_equal(arr, floats)
        # CasADi folds constants and reorders products (6 dx d), so a few ulps may differ
        np.testing.assert_allclose(sym, floats, rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(mxs, floats, rtol=1e-14, atol=1e-14)
    # a 2-D array keeps its shape
    assert np.asarray(s.value(np.ones((2, 3)) * s.x[0])).shape == (2, 3)
    assert np.asarray(s.derivative(np.ones((2, 3)) * s.x[0])).shape == (2, 3)


def test_reproduces_a_cubic_and_a_line():
    """With >= 4 points the end conditions make the spline exact for cubics; 2 points: a line."""
    cubic = SimmSpline((-1.0, 0.0, 0.5, 2.0, 3.0), tuple(v ** 3 - 2 * v for v in (-1.0, 0.0, 0.5, 2.0, 3.0)))
    t = np.linspace(-1, 3, 41)
    assert np.asarray(cubic.value(t)) == pytest.approx(t ** 3 - 2 * t, abs=1e-12)
    assert np.asarray(cubic.derivative(t)) == pytest.approx(3 * t ** 2 - 2, abs=1e-11)
    line = SimmSpline((1.0, 3.0), (1.0, 2.0))
    assert np.asarray(line.value(np.array([0.0, 2.0, 5.0]))) == pytest.approx([0.5, 1.5, 3.0], abs=1e-15)


def test_outside_the_range_is_the_tangent_line():
    s = make("points:seven")
    for t in (-3.0, -1.5, -1.0 - 1e-9):
        assert float(s.value(t)) == pytest.approx(s.y[0] + (t - s.x[0]) * s.b[0], abs=1e-15)
        assert float(s.derivative(t)) == s.b[0]
    for t in (3.0 + 1e-9, 4.0, 10.0):
        assert float(s.value(t)) == pytest.approx(s.y[-1] + (t - s.x[-1]) * s.b[-1], abs=1e-14)
        assert float(s.derivative(t)) == s.b[-1]
    # within OpenSim's 2e-13 of an end: the end value (to 1e-13 |b|) and, at the end points, exactly
    assert float(s.value(s.x[0])) == s.y[0] and float(s.value(s.x[-1])) == s.y[-1]
    assert float(s.value(s.x[0] + 1e-13)) == pytest.approx(s.y[0], abs=2e-13 * abs(s.b[0]))
    # and automatic derivatives there equal OpenSim's calcDerivative (the end slope), not 0
    import casadi as ca
    v = ca.SX.sym("v")
    slope = ca.Function("d", [v], [ca.jacobian(s.value(v), v)])
    assert float(slope(s.x[0])) == pytest.approx(s.b[0], rel=1e-12)
    assert float(slope(s.x[-1])) == pytest.approx(s.b[-1], rel=1e-12)


def test_frozen_and_compared_by_points():
    s = SimmSpline([0, 1, 2], [0, 1, 0])
    assert s == SimmSpline((0.0, 1.0, 2.0), (0.0, 1.0, 0.0)) and isinstance(s.x, tuple)
    assert hash(s) == hash(SimmSpline((0.0, 1.0, 2.0), (0.0, 1.0, 0.0)))
    with pytest.raises(AttributeError):
        s.x = (0.0, 1.0)


@pytest.mark.parametrize("x, y, match", [
    ((0.0,), (1.0,), "at least 2 points"),
    ((), (), "at least 2 points"),
    ((0.0, 1.0, 2.0), (1.0, 2.0), "same length"),
    ((0.0, 2.0, 1.0), (1.0, 2.0, 3.0), r"strictly increasing.*x\[1\] = 2.0, x\[2\] = 1.0"),
    ((0.0, 1.0, 1.0), (1.0, 2.0, 3.0), "strictly increasing"),
    ((0.0, 1e-8, 1.0), (1.0, 2.0, 3.0), "steps >= 1e-07"),
    ((0.0, float("nan"), 1.0), (1.0, 2.0, 3.0), "finite"),
    ((0.0, 1.0), (1.0, float("inf")), "finite"),
    ((0.0, "a"), (1.0, 2.0), "sequences of numbers"),
    (None, (1.0, 2.0), "sequences of numbers"),
])
def test_bad_points_rejected(x, y, match):
    with pytest.raises(ModelError, match=match):
        SimmSpline(x, y)


def test_bad_derivative_order_rejected():
    with pytest.raises(ModelError, match="order must be 1 or 2"):
        make("points:four").derivative(0.5, order=3)


# ---------------------------------------------------------------------------------------------
# Inverse (used for the force-velocity curve)
# ---------------------------------------------------------------------------------------------

def test_monotonic_parts_of_the_default_curves():
    fv = CURVES.force_velocity_curve
    assert fv.increasing_from() == 1 and fv.x[1] == -1.0   # not on [-1.001, -1]: dips to -1.7e-6
    assert float(fv.value(-1.0005)) < 0.0 and fv.b[0] < 0.0
    assert CURVES.active_force_length_curve.increasing_from() is None
    assert CURVES.passive_force_length_curve.increasing_from() is None
    # y = x^3 + x: increasing everywhere; y = x^3 has slope 0 at x = 0, so from knot 1 on
    assert SimmSpline((0.0, 1.0, 2.0, 3.0), (0.0, 2.0, 10.0, 30.0)).increasing_from() == 0
    assert SimmSpline((0.0, 1.0, 2.0, 3.0), (0.0, 1.0, 8.0, 27.0)).increasing_from() == 1


def test_force_velocity_inverse_round_trip():
    v = np.concatenate([np.linspace(-1.0, 3.0, 4001), np.array(CURVES.force_velocity_curve.x[1:])])
    f = CURVES.force_velocity(v)
    back = np.asarray(CURVES.force_velocity_inverse(f))
    assert np.abs(back - v).max() <= 1e-13
    f2 = np.linspace(0.0, 1.9, 1901)
    assert np.asarray(CURVES.force_velocity(CURVES.force_velocity_inverse(f2))) == pytest.approx(f2, abs=1e-14)
    # key points: f_V^-1(0) = -1, f_V^-1(1) = 0, f_V^-1(f_V(1)) = 1
    assert float(CURVES.force_velocity_inverse(0.0)) == -1.0
    assert float(CURVES.force_velocity_inverse(1.0)) == 0.0
    assert float(CURVES.force_velocity_inverse(1.774455)) == 1.0


def test_force_velocity_inverse_below_zero_is_the_tangent_at_minus_one():
    fv = CURVES.force_velocity_curve
    for f in (-0.01, -0.1):
        assert float(CURVES.force_velocity_inverse(f)) == pytest.approx(-1.0 + f / fv.b[1], rel=1e-15)


def test_force_velocity_inverse_symbolic_and_its_derivative():
    inv = sx_function(CURVES.force_velocity_inverse)
    for f in (0.0, 0.05, 0.3, 0.99, 1.0, 1.2, 1.5, 1.77, 1.8, 2.5):
        v_sym, dv = inv(f)
        v = float(CURVES.force_velocity_inverse(f))
        assert float(v_sym) == pytest.approx(v, abs=1e-15)
        # d v / d f = 1 / f_V'(v), through the unrolled Newton iterations
        assert float(dv) == pytest.approx(1.0 / float(CURVES.force_velocity_curve.derivative(v)), rel=1e-9)


def test_inverse_of_a_non_monotonic_spline_rejected():
    with pytest.raises(ModelError, match="strictly increasing"):
        CURVES.active_force_length_curve.inverse(0.5)
    with pytest.raises(ModelError, match="strictly increasing"):
        SimmSplineCurves(force_velocity_curve=SimmSpline((-1.0, 0.0, 1.0), (0.0, 1.0, 0.5))).force_velocity_inverse(0.5)


# ---------------------------------------------------------------------------------------------
# The curve set
# ---------------------------------------------------------------------------------------------

def test_curve_set_key_points():
    assert CURVES.name == "simm_spline"
    assert float(CURVES.force_velocity(0.0)) == 1.0 and float(CURVES.force_velocity(-1.0)) == 0.0
    assert float(CURVES.force_velocity(1.0)) == 1.774455
    assert float(CURVES.active_force_length(1.045)) == 0.993333   # a knot near the plateau
    assert float(CURVES.active_force_length(1.0)) == pytest.approx(0.9988691980871722, abs=1e-15)
    assert float(CURVES.passive_force_length(1.0)) == 0.0 and float(CURVES.passive_force_length(1.6)) == 2.0
    assert CURVES.velocity_scale(0.3) == 1.0 and CURVES.velocity_scale(1.0) == 1.0


def test_passive_force_clamped_to_0_and_10_as_opensim():
    raw = CURVES.passive_force_length_curve
    for l in (0.0, 0.5, 0.9, 0.9995, 300.0):          # the raw spline is negative here
        assert float(raw.value(l)) < 0.0
        assert float(CURVES.passive_force_length(l)) == 0.0
    steep = SimmSplineCurves(passive_force_length_curve=SimmSpline((1.0, 2.0), (0.0, 20.0)))
    assert float(steep.passive_force_length(1.9)) == 10.0 and float(steep.passive_force_length(1.25)) == pytest.approx(5.0)
    x = ca.SX.sym("x")
    f = ca.Function("f", [x], [CURVES.passive_force_length(x)])
    for l in (0.9, 1.25, 1.55, 3.0):
        assert float(f(l)) == float(CURVES.passive_force_length(l))


def test_tendon_methods_raise():
    for method, arg in (("tendon_force_length", 1.0), ("tendon_force_length_inverse", 0.5), ("tendon_stiffness", 1.0)):
        with pytest.raises(ModelError, match="rigid tendons only"):
            getattr(CURVES, method)(arg)


def test_curve_fields_must_be_simm_splines():
    with pytest.raises(ModelError, match="force_velocity_curve must be a SimmSpline, got tuple"):
        SimmSplineCurves(force_velocity_curve=((0.0, 1.0), (0.0, 1.0)))


def test_module_doctests():
    for module in (simm_spline, rigid_tendon_simm):
        failed, attempted = doctest.testmod(module, verbose=False)
        assert attempted >= 2 and failed == 0, module.__name__


# ---------------------------------------------------------------------------------------------
# The OpenSim muscle outputs, recomputed from the curve set and the docstring's formula
# ---------------------------------------------------------------------------------------------

ELBOW_MUSCLES = {  # elbow1dof_RigidTendonMuscle.osim: F0, l_opt, l_Ts, alpha0, v_max
    "flexor": (600.0, 0.14, 0.14, 0.0, 10.0),
    "extensor": (800.0, 0.12, 0.16, 0.0, 10.0),
}
VARIANT_MUSCLES = {"flexor": (600.0, 0.14, 0.14, 0.3, 10.0), "extensor": (800.0, 0.12, 0.3, 0.0, 10.0)}


def rigid_tendon_force(curves, params, l_MT, v_MT, a):
    """RigidTendonMuscle as stated in rigid_tendon_simm's docstring (a test oracle only)."""
    F0, l_opt, l_Ts, alpha0, v_max = params
    along = max(0.0, l_MT - l_Ts)
    w = l_opt * math.sin(alpha0)
    if w > math.sqrt(np.finfo(float).eps):
        l_M = math.hypot(along, w)
        cos_a = along / l_M
    else:
        l_M, cos_a = along, 1.0
    v_tilde = v_MT / (l_opt * v_max)
    f_AL = float(curves.active_force_length(l_M / l_opt))
    f_PE = float(curves.passive_force_length(l_M / l_opt))
    f_V = float(curves.force_velocity(v_tilde))
    F_M = F0 * (a * f_AL * f_V + f_PE)
    return dict(fiber_length=l_M, norm_fiber_length=l_M / l_opt, norm_fiber_velocity=v_tilde,
                f_AL=f_AL, f_PE=f_PE, f_V=f_V, cos_pennation=cos_a, fiber_force=F_M, tendon_force=F_M * cos_a)


@pytest.mark.parametrize("table, muscles", [(TEST_VECTORS_RIGID_TENDON_MUSCLE, ELBOW_MUSCLES),
                                            (TEST_VECTORS_RIGID_TENDON_MUSCLE_VARIANTS, VARIANT_MUSCLES)])
def test_opensim_muscle_outputs_reproduced(table, muscles):
    for row in table:
        r = dict(zip(TEST_VECTORS_COLUMNS, row))
        assert r["activation"] == r["excitation"] == 0.5
        assert r["fiber_velocity"] == r["v_MT"]   # even for the pennated flexor
        got = rigid_tendon_force(CURVES, muscles[r["muscle"]], r["l_MT"], r["v_MT"], r["activation"])
        for key, value in got.items():
            assert value == pytest.approx(r[key], rel=1e-12, abs=OSIM_ABS), (r["muscle"], r["q_deg"], r["qdot"], key)


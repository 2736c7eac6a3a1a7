#!/usr/bin/env python3
"""Reference values for tests/test_simm_spline.py, computed by OpenSim 4.6 itself.

    /work/venv/bin/python tests/reference/simm_spline_opensim.py [MODEL.osim]

Imports opensim and numpy only (never myodyn or casadi: the opensim wheel's bundled CasADi
cannot share a process with the casadi wheel, see docs/opensim-formulas.md section 6).
Prints Python literals that are pasted into tests/test_simm_spline.py:

1. SPLINES: point sets of 2, 3, 4 and 7 points (the n == 2, n == 3 and n > 3 branches of
   SimmSpline::calcCoefficients), built with opensim.SimmSpline.addPoint, and
   calcValue / calcDerivative (orders 1 and 2) at ~20 abscissae each, inside, at the knots,
   within 1e-13 of the end points and outside the data range.
2. RIGID_TENDON_CURVES: the three default curves of the flexor of
   elbow1dof_RigidTendonMuscle.osim after initSystem (checked equal, point for point, to the
   defaults of a fresh opensim.RigidTendonMuscle()), with their points and the same
   evaluations.
3. TEST_VECTORS_RIGID_TENDON_MUSCLE: the elbow model at elbow_flexion 30 and 90 deg, speed 0
   and 1 rad/s, control 0.5 for both muscles (a PrescribedController with Constant 0.5, the
   control of a RigidTendonMuscle is its activation).
4. TEST_VECTORS_RIGID_TENDON_MUSCLE_VARIANTS: the same at 30 deg, 1 rad/s with a pennated
   flexor (pennation_angle_at_optimal 0.3 rad) and a slack extensor (tendon_slack_length
   0.3 m > l_MT), to pin down the pennation, velocity and l_MT < l_Ts rules.
"""
import math
import sys
from pathlib import Path

import numpy as np
import opensim as osim

MODEL = sys.argv[1] if len(sys.argv) > 1 else str(Path(__file__).resolve().parents[2] / "src" / "myodyn" / "models"
                                                   / "elbow1dof_RigidTendonMuscle.osim")

POINT_SETS = {
    "two": ((-0.5, 1.5), (2.0, -1.0)),
    "three": ((0.0, 0.4, 1.0), (1.0, 3.0, 2.0)),
    "four": ((0.0, 1.0, 2.0, 3.0), (0.0, 1.0, 8.0, 27.0)),
    "seven": ((-1.0, -0.3, 0.2, 0.25, 0.9, 1.7, 3.0), (0.5, -0.2, 0.8, 0.75, 2.0, 1.1, 1.3)),
}


def spline(xs, ys):
    s = osim.SimmSpline()
    for x, y in zip(xs, ys):
        s.addPoint(float(x), float(y))
    return s


def evaluate(s, t):
    v = osim.Vector(1, float(t))
    return (s.calcValue(v), s.calcDerivative(osim.StdVectorInt([0]), v),
            s.calcDerivative(osim.StdVectorInt([0, 0]), v))


def abscissae(xs, n_extra=20):
    """Knots' midpoints, a few knots, the ends +- 1e-13 and 3e-13, points outside."""
    xs = np.asarray(xs, float)
    lo, hi = xs[0], xs[-1]
    span = hi - lo
    mids = list(0.5 * (xs[1:] + xs[:-1]))
    pts = [lo - 0.5 * span, lo - 0.01, lo - 3e-13, lo, lo + 1e-13, lo + 3e-13,
           hi - 3e-13, hi - 1e-13, hi, hi + 1e-13, hi + 3e-13, hi + 0.01, hi + 0.5 * span]
    pts += list(xs[1:-1][:4]) + mids
    # fill up to n_extra with a uniform grid inside
    k = max(0, n_extra - len(pts))
    pts += list(np.linspace(lo, hi, k + 2)[1:-1])
    return sorted(set(float(p) for p in pts))


def table(s, ts):
    return [(t,) + evaluate(s, t) for t in ts]


def curve_points(f):
    sp = osim.SimmSpline.safeDownCast(f)
    assert sp is not None, f.getConcreteClassName()
    return tuple(sp.getX(i) for i in range(sp.getSize())), tuple(sp.getY(i) for i in range(sp.getSize()))


def print_rows(name, rows, indent="    "):
    print(f"{indent}{name!r}: [")
    for r in rows:
        print(f"{indent}    ({', '.join(repr(float(v)) for v in r)}),")
    print(f"{indent}],")


def main():
    osim.Logger.setLevelString("error")
    print(f"# opensim {osim.__version__}")
    print("# rows: (x, calcValue, calcDerivative order 1, calcDerivative order 2)")
    print("SPLINES = {")
    for name, (xs, ys) in POINT_SETS.items():
        s = spline(xs, ys)
        print(f"    {name!r}: {{'x': {xs!r}, 'y': {ys!r}, 'rows': [")
        for r in table(s, abscissae(xs)):
            print(f"        ({', '.join(repr(float(v)) for v in r)}),")
        print("    ]},")
    print("}")

    model = osim.Model(MODEL)
    model.initSystem()
    fresh = osim.RigidTendonMuscle()
    print("RIGID_TENDON_CURVES = {")
    ranges = {"active_force_length_curve": (0.2, 2.0), "passive_force_length_curve": (0.9, 1.8),
              "force_velocity_curve": (-1.2, 1.2)}
    for prop, (lo, hi) in ranges.items():
        m = osim.RigidTendonMuscle.safeDownCast(model.getMuscles().get("flexor"))
        f_model = getattr(m, "get_" + prop)()
        xs, ys = curve_points(f_model)
        assert (xs, ys) == curve_points(getattr(fresh, "get_" + prop)()), prop
        assert (xs, ys) == curve_points(getattr(
            osim.RigidTendonMuscle.safeDownCast(model.getMuscles().get("extensor")), "get_" + prop)()), prop
        # the working range, the knots' neighbourhoods and both data ends (+ outside)
        ts = list(np.linspace(lo, hi, 13)) + [xs[0] - 1.0, xs[0] - 1e-3, xs[0], xs[0] + 1e-13,
                                              xs[-1] - 1e-13, xs[-1], xs[-1] + 1e-3, xs[-1] + 1.0]
        ts = sorted(set(float(t) for t in ts))
        sp = osim.SimmSpline.safeDownCast(f_model)
        print(f"    {prop!r}: {{'x': {xs!r},\n        'y': {ys!r},\n        'rows': [")
        for r in table(sp, ts):
            print(f"        ({', '.join(repr(float(v)) for v in r)}),")
        print("    ]},")
    print("}")

    # --- the elbow model at fixed q, qdot, control 0.5 -------------------------------------
    model = osim.Model(MODEL)
    muscles = model.updMuscles()
    ctrl = osim.PrescribedController()
    for i in range(muscles.getSize()):
        ctrl.addActuator(muscles.get(i))
        ctrl.prescribeControlForActuator(muscles.get(i).getName(), osim.Constant(0.5))
    model.addController(ctrl)
    state = model.initSystem()
    coord = model.getCoordinateSet().get("elbow_flexion")
    cols = ("q_deg", "qdot", "muscle", "excitation", "activation", "l_MT", "v_MT", "moment_arm",
            "fiber_length", "norm_fiber_length", "fiber_velocity", "norm_fiber_velocity",
            "f_AL", "f_PE", "f_V", "cos_pennation", "fiber_force", "tendon_force")
    print("# OpenSim 4.6, elbow1dof_RigidTendonMuscle.osim, control 0.5 on both muscles")
    print(f"TEST_VECTORS_COLUMNS = {cols!r}")
    print("TEST_VECTORS_RIGID_TENDON_MUSCLE = [")
    for q_deg in (30.0, 90.0):
        for qdot in (0.0, 1.0):
            coord.setValue(state, math.radians(q_deg))
            coord.setSpeedValue(state, qdot)
            model.realizeAcceleration(state)
            print_muscle_rows(model, state, coord, q_deg, qdot)
    print("]")

    # --- variants: a pennated flexor (alpha0 = 0.3 rad) and a slack extensor --------------
    # (tendon_slack_length 0.3 m > l_MT), control 0.5, elbow_flexion 30 deg, 1 rad/s
    model = osim.Model(MODEL)
    muscles = model.updMuscles()
    osim.RigidTendonMuscle.safeDownCast(muscles.get("flexor")).setPennationAngleAtOptimalFiberLength(0.3)
    osim.RigidTendonMuscle.safeDownCast(muscles.get("extensor")).setTendonSlackLength(0.3)
    ctrl = osim.PrescribedController()
    for i in range(muscles.getSize()):
        ctrl.addActuator(muscles.get(i))
        ctrl.prescribeControlForActuator(muscles.get(i).getName(), osim.Constant(0.5))
    model.addController(ctrl)
    state = model.initSystem()
    coord = model.getCoordinateSet().get("elbow_flexion")
    print("# same columns; flexor pennation_angle_at_optimal = 0.3 rad, extensor tendon_slack_length = 0.3 m")
    print("TEST_VECTORS_RIGID_TENDON_MUSCLE_VARIANTS = [")
    coord.setValue(state, math.radians(30.0))
    coord.setSpeedValue(state, 1.0)
    model.realizeAcceleration(state)
    print_muscle_rows(model, state, coord, 30.0, 1.0)
    print("]")


def print_muscle_rows(model, state, coord, q_deg, qdot):
    for name in ("flexor", "extensor"):
        m = model.getMuscles().get(name)
        row = (q_deg, qdot, name, m.getExcitation(state), m.getActivation(state),
               m.getLength(state), m.getLengtheningSpeed(state), m.computeMomentArm(state, coord),
               m.getFiberLength(state), m.getNormalizedFiberLength(state),
               m.getFiberVelocity(state), m.getNormalizedFiberVelocity(state),
               m.getActiveForceLengthMultiplier(state), m.getPassiveForceMultiplier(state),
               m.getForceVelocityMultiplier(state), m.getCosPennationAngle(state),
               m.getFiberForce(state), m.getTendonForce(state))
        print("    (" + ", ".join(repr(v) if isinstance(v, str) else repr(float(v)) for v in row) + "),")


if __name__ == "__main__":
    main()

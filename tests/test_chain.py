"""Planar chains of pin joints: the skeleton's M(q), c(q, q'), g(q) against physics derived here.

Every expected value in this file is computed independently of myodyn's Jacobians: closed-form
planar kinematics of the joint definitions (location/orientation in parent and child), the
textbook two-link arm equations, the parallel-axis theorem and energy conservation.
"""
import math

import numpy as np
import pytest

import myodyn
from myodyn.model import Model
from myodyn.skeleton import Body, Coordinate, PinJoint, Skeleton

from conftest import FOREARM, skeleton as elbow_skeleton

G = 9.81
TIGHT = myodyn.Adaptive(rtol=1e-11, atol=1e-12)


def rot(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s], [s, c]])


def perp(v):
    """z x v for a planar vector (the velocity of a point at v on a body spinning at 1 rad/s)."""
    return np.array([-v[1], v[0]])


def xy(v):
    return np.asarray(v, dtype=float)[:2]


# ---------------------------------------------------------------------------------------------
# A general double pendulum with offset joint frames and off-axis centres of mass
# ---------------------------------------------------------------------------------------------
L1 = dict(mass=1.3, mass_center=(0.27, 0.035, 0.0), inertia=(0.001, 0.02, 0.021, 0, 0, 0))
L2 = dict(mass=0.9, mass_center=(0.19, -0.045, 0.0), inertia=(0.001, 0.012, 0.014, 0, 0, 0))
J1 = dict(location_in_parent=(0.0, 0.0, 0.0), location_in_child=(0.04, -0.015, 0.0),
          orientation_in_parent=0.3, orientation_in_child=-0.2)
J2 = dict(location_in_parent=(0.52, 0.012, 0.0), location_in_child=(-0.025, 0.01, 0.0),
          orientation_in_parent=0.4, orientation_in_child=0.15)


def double_pendulum(gravity=(0.0, -G, 0.0), locked2=False, q2_default=0.0):
    joints = (PinJoint("j1", "ground", "link1", Coordinate("q1", 0.0, (-50.0, 50.0)), **J1),
              PinJoint("j2", "link1", "link2", Coordinate("q2", q2_default, (-50.0, 50.0), locked=locked2), **J2))
    return Model("double_pendulum", Skeleton((Body("link1", **L1), Body("link2", **L2)), joints, gravity), ())


def dp_kinematics(q1, q2):
    """Closed-form kinematics of double_pendulum(): body angles, centres of mass (ground), and the
    vectors from each joint to the points it carries, all from the joint definitions:
    theta_child = theta_parent + orientation_in_parent + q - orientation_in_child and a point r of
    the child at p_joint + R(theta_child) (r - location_in_child)."""
    th1 = J1["orientation_in_parent"] + q1 - J1["orientation_in_child"]
    th2 = th1 + J2["orientation_in_parent"] + q2 - J2["orientation_in_child"]
    p_j1 = xy(J1["location_in_parent"])
    a1 = rot(th1) @ (xy(L1["mass_center"]) - xy(J1["location_in_child"]))     # joint 1 -> COM 1
    b1 = rot(th1) @ (xy(J2["location_in_parent"]) - xy(J1["location_in_child"]))  # joint 1 -> joint 2
    a2 = rot(th2) @ (xy(L2["mass_center"]) - xy(J2["location_in_child"]))     # joint 2 -> COM 2
    return dict(th1=th1, th2=th2, com1=p_j1 + a1, com2=p_j1 + b1 + a2, j2=p_j1 + b1, a1=a1, b1=b1, a2=a2)


def dp_energy(q1, q2, w1, w2, gravity):
    """Kinetic 0.5 sum(m v^2 + I w^2) + potential sum(-m g . p) of the closed-form double pendulum."""
    k = dp_kinematics(q1, q2)
    om1, om2 = w1, w1 + w2
    v1 = om1 * perp(k["a1"])
    v2 = om1 * perp(k["b1"]) + om2 * perp(k["a2"])
    m1, m2, I1, I2 = L1["mass"], L2["mass"], L1["inertia"][2], L2["inertia"][2]
    kin = 0.5 * (m1 * v1 @ v1 + I1 * om1 ** 2 + m2 * v2 @ v2 + I2 * om2 ** 2)
    g = xy(gravity)
    pot = -m1 * g @ k["com1"] - m2 * g @ k["com2"]
    return kin, pot


def test_double_pendulum_kinematics_match_closed_form():
    """Where the bodies are: point_in_ground of both centres of mass and of the second joint centre
    equals the closed-form composition of the joint frames (offsets and orientations included)."""
    sk = double_pendulum().skeleton
    rng = np.random.default_rng(1)
    for q1, q2 in rng.uniform(-4, 4, size=(20, 2)):
        k = dp_kinematics(q1, q2)
        np.testing.assert_allclose(sk.point_in_ground("link1", L1["mass_center"], [q1, q2])[:2], k["com1"], atol=1e-14)
        np.testing.assert_allclose(sk.point_in_ground("link2", L2["mass_center"], [q1, q2])[:2], k["com2"], atol=1e-14)
        np.testing.assert_allclose(sk.point_in_ground("link1", J2["location_in_parent"], [q1, q2])[:2], k["j2"],
                                   atol=1e-14)
        np.testing.assert_allclose(sk.point_in_ground("link2", J2["location_in_child"], [q1, q2])[:2], k["j2"],
                                   atol=1e-14)


def test_double_pendulum_conserves_energy():
    """Energy conservation: with no muscles, no damping and no external moment, the total energy
    (kinetic of translation and rotation, plus potential in a uniform gravity field, here tilted
    so both components of g act) of a chaotic double pendulum stays constant over 3 s; velocities
    come from closed-form kinematics and q', not from myodyn's Jacobians.

    The drift that remains is the integrator's: it scales with the solver tolerance (about
    3e-9 of the kinetic-energy scale at rtol 1e-11, 4e-10 at rtol 1e-12, 7e-11 at rtol 1e-13 for
    this motion, whose second link turns over several times), hence rtol 1e-12 here."""
    gravity = (1.3, -G, 0.0)
    model = double_pendulum(gravity)
    r = myodyn.simulate(model, t_end=3.0, initial={"q1": 1.9, "q2": -1.1, "q1/speed": 2.5, "q2/speed": -6.0},
                        output_dt=0.002, integrator=myodyn.Adaptive(rtol=1e-12, atol=1e-13))
    assert r.report.success
    q1, q2, w1, w2 = r["q1"], r["q2"], r["q1/speed"], r["q2/speed"]
    kin, pot = np.array([dp_energy(*s, gravity) for s in zip(q1, q2, w1, w2)]).T
    E = kin + pot
    # a genuinely large, chaotic motion: the second link turns over, kinetic/potential trade a lot
    assert np.ptp(q2) > 4 * math.pi and np.ptp(kin) > 0.5 * kin.max()
    scale = kin.max()                       # the energy that is exchanged (independent of the zero of potential)
    assert np.max(np.abs(E - E[0])) / scale < 1e-9


def test_double_pendulum_velocities_by_finite_differences():
    """The speeds myodyn integrates are the time derivatives of its positions, and the kinetic
    energy from centre-of-mass velocities by (fourth-order) central differences of point_in_ground
    agrees with the closed-form one (so the energy check above does not rest on q' alone)."""
    gravity = (0.0, -G, 0.0)
    model = double_pendulum(gravity)
    h = 1e-4
    r = myodyn.simulate(model, t_end=0.5, initial={"q1": 0.8, "q2": 1.5, "q1/speed": -1.0, "q2/speed": 3.0},
                        output_dt=h, integrator=TIGHT)
    sk = model.skeleton

    def ddt(X):
        return (-X[4:] + 8 * X[3:-1] - 8 * X[1:-3] + X[:-4]) / (12 * h)

    Q = np.column_stack([r["q1"], r["q2"]])
    W = np.column_stack([r["q1/speed"], r["q2/speed"]])
    assert np.abs(W).max() > 10.0
    np.testing.assert_allclose(ddt(Q), W[2:-2], rtol=0, atol=1e-6)
    c1 = np.array([sk.point_in_ground("link1", L1["mass_center"], q)[:2] for q in Q])
    c2 = np.array([sk.point_in_ground("link2", L2["mass_center"], q)[:2] for q in Q])
    v1, v2 = ddt(c1), ddt(c2)
    om1, om2 = ddt(Q[:, 0]), ddt(Q[:, 0] + Q[:, 1])
    kin_fd = 0.5 * (L1["mass"] * (v1 ** 2).sum(1) + L1["inertia"][2] * om1 ** 2
                    + L2["mass"] * (v2 ** 2).sum(1) + L2["inertia"][2] * om2 ** 2)
    kin = np.array([dp_energy(*Q[i], *W[i], gravity)[0] for i in range(2, len(Q) - 2)])
    np.testing.assert_allclose(kin_fd, kin, rtol=1e-6)


# ---------------------------------------------------------------------------------------------
# The textbook two-link arm
# ---------------------------------------------------------------------------------------------
ARM = dict(m1=2.1, m2=1.4, l1=0.33, lc1=0.145, lc2=0.21, I1=0.024, I2=0.017)


def textbook_arm(q, qd, g=G, m1=ARM["m1"], m2=ARM["m2"], l1=ARM["l1"], lc1=ARM["lc1"], lc2=ARM["lc2"],
                 I1=ARM["I1"], I2=ARM["I2"]):
    """Two-link planar arm, q1 from the x axis, q2 relative, gravity -g along y (Spong & Vidyasagar):
    M(q) q'' + C(q, q') q' + G(q) = tau with
        M11 = m1 lc1^2 + m2 (l1^2 + lc2^2 + 2 l1 lc2 cos q2) + I1 + I2,
        M12 = m2 (lc2^2 + l1 lc2 cos q2) + I2,   M22 = m2 lc2^2 + I2,
        h = m2 l1 lc2 sin q2,  c1 = -h q2'^2 - 2 h q1' q2',  c2 = h q1'^2,
        G1 = (m1 lc1 + m2 l1) g cos q1 + m2 lc2 g cos(q1 + q2),  G2 = m2 lc2 g cos(q1 + q2)."""
    q1, q2 = q
    w1, w2 = qd
    c2 = math.cos(q2)
    M = np.array([[m1 * lc1 ** 2 + m2 * (l1 ** 2 + lc2 ** 2 + 2 * l1 * lc2 * c2) + I1 + I2,
                   m2 * (lc2 ** 2 + l1 * lc2 * c2) + I2],
                  [m2 * (lc2 ** 2 + l1 * lc2 * c2) + I2, m2 * lc2 ** 2 + I2]])
    h = m2 * l1 * lc2 * math.sin(q2)
    c = np.array([-h * w2 ** 2 - 2 * h * w1 * w2, h * w1 ** 2])
    Gq = np.array([(m1 * lc1 + m2 * l1) * g * math.cos(q1) + m2 * lc2 * g * math.cos(q1 + q2),
                   m2 * lc2 * g * math.cos(q1 + q2)])
    return M, c, Gq


def arm_model(a1=0.0, b1=0.0, a2=0.0, b2=0.0, d1=(0.0, 0.0), d2=(0.0, 0.0), base=(0.0, 0.0)):
    """The textbook arm built as a myodyn model. Joint 1 at ``base`` with orientation_in_parent a1,
    orientation_in_child b1, location_in_child d1; joint 2 likewise (a2, b2, d2). The body frames are
    placed so the links point along R(b) x from the joint: the textbook angles are then
    q1_tb = q1 + a1 and q2_tb = q2 + a2 - b1 (returned as the offsets (a1, a2 - b1))."""
    d1, d2 = np.asarray(d1, float), np.asarray(d2, float)
    com1 = d1 + rot(b1) @ [ARM["lc1"], 0.0]
    elbow_in_1 = d1 + rot(b1) @ [ARM["l1"], 0.0]
    com2 = d2 + rot(b2) @ [ARM["lc2"], 0.0]
    bodies = (Body("upper", ARM["m1"], (*com1, 0.0), (0.001, 0.02, ARM["I1"], 0, 0, 0)),
              Body("fore", ARM["m2"], (*com2, 0.0), (0.001, 0.02, ARM["I2"], 0, 0, 0)))
    # listed child-first on purpose: the skeleton orders the tree itself
    joints = (PinJoint("elbow", "upper", "fore", Coordinate("elbow", 0.0, (-50, 50)),
                       location_in_parent=(*elbow_in_1, 0.0), location_in_child=(*d2, 0.0),
                       orientation_in_parent=a2, orientation_in_child=b2),
              PinJoint("shoulder", "ground", "upper", Coordinate("shoulder", 0.0, (-50, 50)),
                       location_in_parent=(*base, 0.0), location_in_child=(*d1, 0.0),
                       orientation_in_parent=a1, orientation_in_child=b1))
    return Model("arm", Skeleton(bodies, joints, (0.0, -G, 0.0)), ()), np.array([a1, a2 - b1])


ARM_FRAMES = {
    "textbook frames": {},
    "offset frames": dict(a1=0.35, b1=-0.6, a2=-0.25, b2=0.8, d1=(0.03, -0.02), d2=(-0.04, 0.015), base=(0.1, 0.2)),
}


@pytest.mark.parametrize("frames", ARM_FRAMES, ids=list(ARM_FRAMES))
def test_two_link_arm_matches_textbook_equations(frames):
    """Lagrange's equations of the two-link arm: myodyn's M(q), c(q, q') and g(q) = -G(q) equal the
    hand-derived closed forms at random states, and the compiled rhs gives
    q'' = M^-1 (tau_ext - c + g), with random external moments; joint frames rotated/offset only
    re-label the textbook angles."""
    model, offset = arm_model(**ARM_FRAMES[frames])
    sk = model.skeleton
    assert model.coordinate_names == ["shoulder", "elbow"]
    rhs = model.system.rhs
    rng = np.random.default_rng(7)
    for _ in range(25):
        q = rng.uniform(-math.pi, math.pi, 2)
        qd = rng.uniform(-8.0, 8.0, 2)
        tau = rng.uniform(-20.0, 20.0, 2)
        M, c, Gq = textbook_arm(q + offset, qd)
        np.testing.assert_allclose(np.array(sk.mass_matrix(list(q)), dtype=float), M, rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.array(sk.bias(list(q), list(qd)), dtype=float), c, rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.array(sk.gravity_moment(list(q)), dtype=float), -Gq, rtol=0, atol=1e-12)
        xdot = rhs(0.0, np.concatenate([q, qd]), tau, np.zeros(0)).full().ravel()
        np.testing.assert_allclose(xdot[:2], qd, rtol=0, atol=1e-15)
        qdd = np.linalg.solve(M, tau - c - Gq)
        np.testing.assert_allclose(xdot[2:], qdd, rtol=1e-12, atol=1e-12)


def test_two_link_arm_mass_matrix_properties():
    """Kinetic energy is a positive quadratic form: M(q) symmetric positive definite, and only the
    relative elbow angle matters (M independent of q1)."""
    model, _ = arm_model(**ARM_FRAMES["offset frames"])
    sk = model.skeleton
    for q1 in (-2.0, 0.0, 1.3):
        M = np.array(sk.mass_matrix([q1, 0.7]), dtype=float)
        np.testing.assert_allclose(M, M.T, atol=1e-15)
        assert np.all(np.linalg.eigvalsh(M) > 0)
        np.testing.assert_allclose(M, np.array(sk.mass_matrix([0.0, 0.7]), dtype=float), atol=1e-14)


# ---------------------------------------------------------------------------------------------
# A locked joint makes one rigid body
# ---------------------------------------------------------------------------------------------
def combined_body(q2):
    """Links 1 and 2 of double_pendulum() welded at q2, as one body in link 1's frame: mass m1 + m2,
    mass-weighted centre of mass, and inertia about it by the parallel-axis theorem."""
    rel = J2["orientation_in_parent"] + q2 - J2["orientation_in_child"]       # link 2 relative to link 1
    c1 = xy(L1["mass_center"])
    c2 = xy(J2["location_in_parent"]) + rot(rel) @ (xy(L2["mass_center"]) - xy(J2["location_in_child"]))
    m1, m2 = L1["mass"], L2["mass"]
    m = m1 + m2
    c = (m1 * c1 + m2 * c2) / m
    izz = L1["inertia"][2] + m1 * np.sum((c1 - c) ** 2) + L2["inertia"][2] + m2 * np.sum((c2 - c) ** 2)
    return Body("welded", m, (*c, 0.0), (0.001, 0.02, izz, 0, 0, 0))




def test_locked_coordinate_keeps_its_value():
    """A locked coordinate does not move: its rows of x' (q' and q'') are zero at any state."""
    chain = double_pendulum(locked2=True, q2_default=0.7)
    rng = np.random.default_rng(3)
    for _ in range(10):
        x = np.r_[rng.uniform(-3, 3), 0.7, rng.uniform(-5, 5), 0.0]
        xdot = chain.system.rhs(0.0, x, [0.0, 0.0], np.zeros(0)).full().ravel()
        assert xdot[1] == 0.0 and xdot[3] == 0.0
        assert xdot[0] == x[2]


def test_locked_joint_moves_as_one_rigid_body():
    """A locked joint welds its child to its parent: the chain with q2 locked swings exactly like a
    single rigid body with the combined mass, centre of mass and (parallel-axis) inertia, and q2
    keeps its value with zero speed."""
    q2 = 0.7
    chain = double_pendulum(locked2=True, q2_default=q2)
    single = Model("welded", Skeleton((combined_body(q2),), (PinJoint("j1", "ground", "welded",
                                                                     Coordinate("q1", 0.0, (-50, 50)), **J1),)), ())
    x0 = [1.2, q2, 2.0, 0.0]
    a_chain = chain.system.rhs(0.0, x0, [0.0, 0.0], np.zeros(0)).full().ravel()[2]
    a_single = single.system.rhs(0.0, [1.2, 2.0], [0.0], np.zeros(0)).full().ravel()[1]
    assert a_chain == pytest.approx(a_single, rel=1e-12), "initial q1'' of the locked chain vs the welded body"
    init = {"q1": -2.0, "q1/speed": 4.0}     # a large swing (2.1 rad peak to peak) that does not turn over
    rc = myodyn.simulate(chain, t_end=2.0, initial=init, output_dt=0.01, integrator=TIGHT)
    rs = myodyn.simulate(single, t_end=2.0, initial=init, output_dt=0.01, integrator=TIGHT)
    assert np.ptp(rs["q1"]) > 1.0                      # a real swing, not a few microradians
    np.testing.assert_array_equal(rc["q2"], q2)
    np.testing.assert_array_equal(rc["q2/speed"], 0.0)
    np.testing.assert_allclose(rc["q1"], rs["q1"], rtol=0, atol=1e-8)


def test_locked_root_leaves_a_compound_pendulum():
    """Locking the root joint fixes link 1: link 2 is then a compound pendulum on a fixed pivot,
    q2'' = (a x m2 g)_z / (I2 + m2 |a|^2) with a the pivot-to-COM vector (parallel-axis theorem)."""
    joints = (PinJoint("j1", "ground", "link1", Coordinate("q1", 0.4, (-50, 50), locked=True), **J1),
              PinJoint("j2", "link1", "link2", Coordinate("q2", 0.0, (-50, 50)), **J2))
    chain = Model("root_locked", Skeleton((Body("link1", **L1), Body("link2", **L2)), joints, (0.0, -G, 0.0)), ())
    m2, I2 = L2["mass"], L2["inertia"][2]
    for q2 in (-2.0, 0.3, 1.9):
        a = dp_kinematics(0.4, q2)["a2"]
        expected = (a[0] * m2 * -G) / (I2 + m2 * a @ a)
        xdot = chain.system.rhs(0.0, [0.4, q2, 0.0, 0.0], [0.0, 0.0], np.zeros(0)).full().ravel()
        assert xdot[2] == 0.0
        assert xdot[3] == pytest.approx(expected, rel=1e-12), f"q2'' at q2 = {q2}"


# ---------------------------------------------------------------------------------------------
# One segment, as before chains
# ---------------------------------------------------------------------------------------------
def test_single_segment_matches_parallel_axis_formula():
    """Regression for one segment on one pin joint: M = I_zz + m |r|^2 (parallel-axis theorem),
    g(q) = (r x m g)_z, no velocity terms, and the rhs is the compound pendulum
    q'' = (g(q) + tau) / M, for the conftest forearm and for a segment with offset joint frames."""
    m, c, izz = FOREARM["mass"], xy(FOREARM["mass_center"]), FOREARM["inertia"][2]
    offset = Skeleton((Body("seg", 2.2, (0.12, 0.05, 0.0), (0.001, 0.02, 0.031, 0, 0, 0)),),
                      (PinJoint("pin", "ground", "seg", Coordinate("q", 0.0), location_in_parent=(0.3, -0.1, 0.0),
                                location_in_child=(-0.02, 0.03, 0.0), orientation_in_parent=0.5,
                                orientation_in_child=-0.3),), (0.0, -G, 0.0))
    cases = [(elbow_skeleton(), m, c, izz, 0.0), (offset, 2.2, np.array([0.14, 0.02]), 0.031, 0.8)]
    for sk, mass, r_body, I, phase in cases:
        model = Model("seg", sk, ())
        I_joint = I + mass * r_body @ r_body
        assert sk.joint_inertia() == pytest.approx(I_joint, rel=1e-14)
        for q in np.linspace(-3.0, 3.0, 13):
            r = rot(q + phase) @ r_body
            g = mass * (r[0] * -G - r[1] * 0.0)           # (r x m g)_z with g = (0, -G)
            assert np.array(sk.mass_matrix([q]), dtype=float)[0, 0] == pytest.approx(I_joint, rel=1e-14)
            assert float(sk.gravity_moment([q])[0]) == pytest.approx(g, rel=1e-13, abs=1e-14)
            assert float(sk.bias([q], [3.0])[0]) == pytest.approx(0.0, abs=1e-14)
            xdot = model.system.rhs(0.0, [q, 3.0], [1.5], np.zeros(0)).full().ravel()
            assert xdot[1] == pytest.approx((g + 1.5) / I_joint, rel=1e-13, abs=1e-13)


# ---------------------------------------------------------------------------------------------
# Statics and external moments
# ---------------------------------------------------------------------------------------------
def hanging_angles():
    """Coordinates at which double_pendulum() hangs straight down: the vector from joint 2 to COM 2
    points along -y, and the mass-weighted vector from joint 1 to link 1's COM and to joint 2
    (where link 2's weight acts) points along -y."""
    def angle(v):
        return math.atan2(v[1], v[0])
    w2 = xy(L2["mass_center"]) - xy(J2["location_in_child"])
    th2 = -math.pi / 2 - angle(w2)
    w1 = L1["mass"] * (xy(L1["mass_center"]) - xy(J1["location_in_child"])) \
        + L2["mass"] * (xy(J2["location_in_parent"]) - xy(J1["location_in_child"]))
    th1 = -math.pi / 2 - angle(w1)
    q1 = th1 - J1["orientation_in_parent"] + J1["orientation_in_child"]
    q2 = th2 - th1 - J2["orientation_in_parent"] + J2["orientation_in_child"]
    return q1, q2


def test_hanging_chain_stays_at_rest():
    """Static equilibrium: a two-link chain hanging straight down (each COM below the joint that
    carries it) at rest has zero gravity moments and zero accelerations, and stays at rest."""
    model = double_pendulum()
    q1, q2 = hanging_angles()
    k = dp_kinematics(q1, q2)
    m1, m2 = L1["mass"], L2["mass"]
    assert k["com2"][0] == pytest.approx(k["j2"][0], abs=1e-15)                    # below joint 2
    assert (m1 * k["com1"][0] + m2 * k["com2"][0]) / (m1 + m2) == pytest.approx(0.0, abs=1e-15)   # below joint 1
    np.testing.assert_allclose(np.array(model.skeleton.gravity_moment([q1, q2]), dtype=float), 0.0, atol=1e-13)
    xdot = model.system.rhs(0.0, [q1, q2, 0.0, 0.0], [0.0, 0.0], np.zeros(0)).full().ravel()
    np.testing.assert_allclose(xdot, 0.0, atol=1e-12)
    r = myodyn.simulate(model, t_end=1.0, initial={"q1": q1, "q2": q2}, output_dt=0.01, integrator=TIGHT)
    np.testing.assert_allclose(r["q1"], q1, atol=1e-10)
    np.testing.assert_allclose(r["q2"], q2, atol=1e-10)
    np.testing.assert_allclose(r["/jointset/j1/q1|acceleration"], 0.0, atol=1e-10)
    np.testing.assert_allclose(r["/jointset/j2/q2|acceleration"], 0.0, atol=1e-10)


@pytest.mark.parametrize("coord,row", [("shoulder", 0), ("elbow", 1)])
def test_external_moment_enters_its_own_row(coord, row):
    """An external moment on one joint is a generalised force in that joint's row only: for the
    textbook arm hanging at rest (q1 = -pi/2, q2 = 0, so g = c = 0), the initial accelerations are
    M^-1 tau e_row, and the moment is reported on that coordinate alone."""
    model, _ = arm_model()
    tau = 2.5
    q0 = np.array([-math.pi / 2, 0.0])
    r = myodyn.simulate(model, t_end=0.01, initial={"shoulder": q0[0], "elbow": q0[1]}, output_dt=0.01,
                        integrator=TIGHT, external={coord: myodyn.Constant(tau)})
    M, c, Gq = textbook_arm(q0, [0.0, 0.0])
    np.testing.assert_allclose(np.r_[c, Gq], 0.0, atol=1e-15)
    expected = np.linalg.solve(M, tau * np.eye(2)[row])
    assert np.all(np.abs(expected) > 1.0)                  # M is coupled: both joints accelerate
    got = [r["/jointset/shoulder/shoulder|acceleration"][0], r["/jointset/elbow/elbow|acceleration"][0]]
    np.testing.assert_allclose(got, expected, rtol=1e-12)
    ext = [r["shoulder|external_moment"][0], r["elbow|external_moment"][0]]
    np.testing.assert_array_equal(ext, tau * np.eye(2)[row])
    np.testing.assert_array_equal([r["/jointset/shoulder/shoulder|external_moment"][0],
                                   r["/jointset/elbow/elbow|external_moment"][0]], ext)


# ---------------------------------------------------------------------------------------------
# Three dimensions: oblique joint axes, tilted joint frames, full inertia tensors
# ---------------------------------------------------------------------------------------------
B1 = dict(mass=1.1, mass_center=(0.02, -0.21, 0.015), inertia=(0.011, 0.003, 0.012, 0.0004, -0.0003, 0.0006))
B2 = dict(mass=0.8, mass_center=(-0.01, -0.17, 0.02), inertia=(0.009, 0.002, 0.008, -0.0002, 0.0001, 0.0003))
K1 = dict(location_in_parent=(0.0, 0.0, 0.0), location_in_child=(0.01, 0.02, -0.005),
          orientation_in_parent=(0.2, -0.1, 0.05), orientation_in_child=(0.0, 0.3, 0.1), axis=(0.3, -0.2, 0.93))
K2 = dict(location_in_parent=(0.006, -0.29, -0.012), location_in_child=(0.0, 0.0, 0.0),
          orientation_in_parent=(-0.15, 0.0, 0.2), orientation_in_child=(0.05, 0.05, 0.0), axis=(0.049, 0.037, 0.998))


def spatial_pendulum(gravity=(0.0, -G, 0.0)):
    joints = (PinJoint("k1", "ground", "upper", Coordinate("q1", 0.0, (-50.0, 50.0)), **K1),
              PinJoint("k2", "upper", "lower", Coordinate("q2", 0.0, (-50.0, 50.0)), **K2))
    return Model("spatial_pendulum", Skeleton((Body("upper", **B1), Body("lower", **B2)), joints, gravity), ())


def spatial_energy(q1, q2, w1, w2, gravity):
    """Kinetic and potential energy of spatial_pendulum() from scipy's rotations (body-fixed XYZ
    frames, rotation vectors about the normalised axes), independent of myodyn's kinematics."""
    from scipy.spatial.transform import Rotation as Rot

    def pose(R_parent, p_parent, J, q):
        n = np.asarray(J["axis"]) / np.linalg.norm(J["axis"])
        R_frame = R_parent * Rot.from_euler("XYZ", J["orientation_in_parent"])
        R = R_frame * Rot.from_rotvec(q * n) * Rot.from_euler("XYZ", J["orientation_in_child"]).inv()
        o = p_parent + R_parent.apply(J["location_in_parent"])
        return R, o - R.apply(J["location_in_child"]), R_frame.apply(n), o

    R1, p1, n1, o1 = pose(Rot.identity(), np.zeros(3), K1, q1)
    R2, p2, n2, o2 = pose(R1, p1, K2, q2)
    c1, c2 = p1 + R1.apply(B1["mass_center"]), p2 + R2.apply(B2["mass_center"])
    om1, om2 = n1 * w1, n1 * w1 + n2 * w2
    v1 = np.cross(om1, c1 - o1)
    v2 = np.cross(om1, o2 - o1) + np.cross(om2, c2 - o2)

    def inertia(B, R):
        xx, yy, zz, xy_, xz, yz = B["inertia"]
        m = R.as_matrix()
        return m @ np.array([[xx, xy_, xz], [xy_, yy, yz], [xz, yz, zz]]) @ m.T

    kin = 0.5 * (B1["mass"] * v1 @ v1 + om1 @ inertia(B1, R1) @ om1 + B2["mass"] * v2 @ v2 + om2 @ inertia(B2, R2) @ om2)
    g = np.asarray(gravity)
    return kin, -B1["mass"] * g @ c1 - B2["mass"] * g @ c2


def test_spatial_pendulum_conserves_energy():
    """Two bodies on oblique, non-parallel axes with tilted joint frames and products of inertia:
    the energy computed from scipy's rotations stays constant over 2 s of a large passive swing
    (M, c and g consistent in 3D; drift at the integrator's tolerance)."""
    gravity = (0.4, -G, 0.7)
    r = myodyn.simulate(spatial_pendulum(gravity), t_end=2.0,
                        initial={"q1": 1.2, "q2": -0.8, "q1/speed": 3.0, "q2/speed": -5.0},
                        output_dt=0.002, integrator=myodyn.Adaptive(rtol=1e-12, atol=1e-13))
    assert r.report.success
    kin, pot = np.array([spatial_energy(*s, gravity) for s in zip(r["q1"], r["q2"], r["q1/speed"], r["q2/speed"])]).T
    assert np.ptp(r["q2"]) > math.pi and np.ptp(kin) > 0.5 * kin.max()
    assert np.max(np.abs(kin + pot - (kin + pot)[0])) / kin.max() < 1e-9


def test_spatial_mass_matrix_is_the_kinetic_energy_hessian():
    """q'^T M(q) q' / 2 equals the kinetic energy from scipy's rotations at random states."""
    sk = spatial_pendulum().skeleton
    rng = np.random.default_rng(3)
    for q1, q2, w1, w2 in rng.uniform(-3, 3, size=(10, 4)):
        M = np.array(sk.mass_matrix([q1, q2]), dtype=float)
        w = np.array([w1, w2])
        assert 0.5 * w @ M @ w == pytest.approx(spatial_energy(q1, q2, w1, w2, (0, 0, 0))[0], rel=1e-12)
        assert np.allclose(M, M.T) and np.all(np.linalg.eigvalsh(M) > 0)


def test_planar_skeleton_equals_its_closed_form_in_3d_code():
    """The planar double pendulum through the general (3D) equations: the printed closed form
    M(q) of mass_matrix_terms equals mass_matrix at random poses."""
    sk = double_pendulum().skeleton
    assert sk.is_planar and not spatial_pendulum().skeleton.is_planar
    const, waves = sk.mass_matrix_terms()
    rng = np.random.default_rng(4)
    for q in rng.uniform(-3, 3, size=(10, 2)):
        M = np.array(sk.mass_matrix(list(q)), dtype=float)
        for r_ in range(2):
            for c in range(r_, 2):
                v = const[r_][c] + sum(amp * math.cos(sum(k * q[i] for i, k in lin) + ph)
                                       for (lin, ph), amp in waves[r_][c].items())
                assert v == pytest.approx(M[r_, c], abs=1e-13)

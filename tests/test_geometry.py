"""Path length and moment arms: exact derivatives, finite differences, OpenSim's values."""
import math

import numpy as np
import pytest

# OpenSim 4.6 (elbow1dof_*.osim, Muscle.getLength / computeMomentArm); see notes on the reference models
OPENSIM = {  # deg: (flexor l_MT, flexor r, extensor l_MT, extensor r)
    0: (0.320224920954, 0.009493327349, 0.250199920064, -0.008792968437),
    30: (0.310718266144, 0.026238294030, 0.259045098496, -0.023954345882),
    60: (0.293664035158, 0.037733324926, 0.273880469871, -0.031210032890),
    80: (0.279840169784, 0.040738140140, 0.284862081466, -0.031072484696),
    90: (0.272734302940, 0.040478956556, 0.290172362571, -0.029637557222),
    120: (0.253295411615, 0.031745227466, 0.303661837867, -0.020904235175),
    150: (0.241458400319, 0.011957682022, 0.311280640171, -0.007693199649),
}


def _moment_arm(elbow, name, q):
    sys = elbow.system
    x = np.zeros(sys.n_x)
    x[0] = q
    x[2:] = [0.1, 0.14, 0.1, 0.12]
    y = np.array(sys.outputs(0.0, x, np.zeros(sys.n_u), elbow.parameter_values)).ravel()
    return y[list(sys.output_names).index(f"/forceset/{name}|moment_arm_elbow_flexion")]


@pytest.mark.parametrize("deg", sorted(OPENSIM))
def test_length_and_moment_arm_match_opensim(elbow, deg):
    q = math.radians(deg)
    f = elbow.system.muscle_functions
    p = elbow.parameter_values
    lf, rf, le, re_ = OPENSIM[deg]
    assert float(f["flexor"].length(q, p)) == pytest.approx(lf, abs=1e-10)
    assert float(f["extensor"].length(q, p)) == pytest.approx(le, abs=1e-10)
    assert _moment_arm(elbow, "flexor", q) == pytest.approx(rf, abs=1e-9)
    assert _moment_arm(elbow, "extensor", q) == pytest.approx(re_, abs=1e-9)


@pytest.mark.parametrize("name", ["flexor", "extensor"])
def test_moment_arm_is_minus_finite_difference_of_length(elbow, name):
    f = elbow.system.muscle_functions[name]
    p = elbow.parameter_values
    h = 1e-6
    for q in np.linspace(-0.5, 2.8, 23):
        fd = -(float(f.length(q + h, p)) - float(f.length(q - h, p))) / (2 * h)
        assert _moment_arm(elbow, name, q) == pytest.approx(fd, abs=1e-8)


def test_lengthening_speed_is_dl_dq_times_speed(elbow):
    f = elbow.system.muscle_functions["flexor"]
    p = elbow.parameter_values
    q, qd = 0.7, -2.3
    assert float(f.speed(q, qd, p)) == pytest.approx(-_moment_arm(elbow, "flexor", q) * qd, rel=1e-12)


def test_flexor_moment_arm_peaks_near_80_degrees(elbow):
    q = np.radians(np.arange(0, 151, 1.0))
    r = np.array([_moment_arm(elbow, "flexor", x) for x in q])
    assert 70 <= math.degrees(q[r.argmax()]) <= 90
    assert r.max() == pytest.approx(0.0407, abs=2e-4)


def test_arm_moment_arms_are_minus_finite_differences_for_every_muscle_and_coordinate():
    import myodyn
    p = myodyn.models.DIR / "arm2dof_Thelen2003Muscle.osim"
    model = myodyn.load(p)
    f, par, h = model.system.muscle_functions, model.parameter_values, 1e-6
    rng = np.random.default_rng(1)
    for _ in range(10):
        q = np.array([rng.uniform(*c.range) for c in model.skeleton.coordinates])
        for m in model.muscles:
            arms = np.array(f[m.name].moment_arms(q, par)).ravel()
            for j in range(q.size):
                qp, qm = q.copy(), q.copy()
                qp[j] += h
                qm[j] -= h
                fd = -(float(f[m.name].length(qp, par)) - float(f[m.name].length(qm, par))) / (2 * h)
                assert arms[j] == pytest.approx(fd, abs=1e-8), (m.name, j)
    # biarticular muscles have moment arms about both joints, monoarticular about one
    arms = {m.name: np.array(f[m.name].moment_arms([0.3, 0.8], par)).ravel() for m in model.muscles}
    assert np.all(np.abs(arms["BIClong"]) > 1e-3) and np.all(np.abs(arms["TRIlong"]) > 1e-3)
    assert arms["BRA"][0] == 0.0 and abs(arms["BRA"][1]) > 1e-3

"""Forward dynamics: known-solution ODEs, convergence order, equilibrium, physical behaviour."""
import math

import numpy as np
import pytest

import myodyn
from myodyn.model import Model
from myodyn.muscle import (DeGroote2016Curves, RigidTendon, SmoothActivation, TendonForce,
                           Thelen2003Curves, FiberLength)

from myodyn.forces import CoordinateLimitForce

from conftest import muscle, pendulum, skeleton

I_JOINT = 0.015 + 1.5 * 0.16 ** 2      # kg m^2 about the elbow axis
M_G_D = 1.5 * 9.81 * 0.16              # m g d, N m


def _energy(result):
    q, w = result["elbow_flexion"], result["elbow_flexion/speed"]
    return 0.5 * I_JOINT * w ** 2 + M_G_D * np.sin(q)   # centre of mass height 0.16 sin(q)


def test_pendulum_conserves_energy():
    r = myodyn.simulate(pendulum(), t_end=3.0, initial={"elbow_flexion": 0.3}, output_dt=0.001, rtol=1e-10, atol=1e-12)
    E = _energy(r)
    assert np.ptp(E) < 1e-7 * M_G_D
    assert np.ptp(r["elbow_flexion"]) > 3.0   # it really swings through the bottom (q = -pi/2)


def test_pendulum_small_angle_period():
    """Hanging forearm (q = -90 deg), 1 deg amplitude: T = 2 pi sqrt(I / (m g d)) (1 + theta0^2/16)."""
    theta0 = math.radians(1.0)
    r = myodyn.simulate(pendulum(), t_end=3.0, initial={"elbow_flexion": -math.pi / 2 + theta0}, output_dt=1e-4,
                        rtol=1e-11, atol=1e-12)
    x = r["elbow_flexion"] + math.pi / 2
    i = np.nonzero((x[:-1] > 0) & (x[1:] <= 0))[0]           # downward zero crossings
    tc = r.time[i] + x[i] / (x[i] - x[i + 1]) * (r.time[i + 1] - r.time[i])
    period = np.mean(np.diff(tc))
    expected = 2 * math.pi * math.sqrt(I_JOINT / M_G_D) * (1 + theta0 ** 2 / 16)
    assert period == pytest.approx(expected, rel=2e-5)


def test_rk4_converges_with_fourth_order():
    """Large-amplitude pendulum and a smooth muscle model (De Groote curves, tendon-force state):
    the error against a tight CVODES solution falls as h^4."""
    smooth = Model("smooth", skeleton(), (muscle(curves=DeGroote2016Curves(), formulation=TendonForce(),
                                                 activation=SmoothActivation(smoothing=10.0)),))
    for model, exc in ((pendulum(), None), (smooth, {"flexor": myodyn.Sine(0.4, 0.3, 2.0)})):
        ref = myodyn.simulate(model, exc, t_end=0.5, initial={"elbow_flexion": 0.4}, output_dt=0.05,
                              integrator=myodyn.Adaptive(rtol=1e-13, atol=1e-14))
        # the tendon-force state is stiff: RK4 is stable only below h ~ 2 ms
        steps = [0.01, 0.005, 0.0025] if model.name == "pendulum" else [0.001, 0.0005, 0.00025]
        errors = []
        for h in steps:
            r = myodyn.simulate(model, exc, t_end=0.5, initial={"elbow_flexion": 0.4}, output_dt=0.05,
                                integrator=myodyn.RK4(step=h))
            errors.append(np.max(np.abs(r["elbow_flexion"] - ref["elbow_flexion"])))
        order = np.polyfit(np.log(steps), np.log(errors), 1)[0]
        assert 3.7 < order < 4.5, (model.name, errors, order)


def test_rigid_tendon_is_the_limit_of_a_stiffening_elastic_tendon():
    """Elastic-tendon (fiber-length state) trajectories approach the rigid-tendon one linearly in the
    tendon compliance: 10x stiffer tendon, 10x smaller difference; tiny at 1/2000 of the default."""
    exc = {"flexor": myodyn.Ramp(0.1, 0.3, 0.3, 0.6), "extensor": 0.05}
    limit = CoordinateLimitForce("limit", "elbow_flexion", 286.5, math.radians(140), 286.5, math.radians(5),
                                 2.86, math.radians(5))

    def run(form, strain):
        curves = Thelen2003Curves(fmax_tendon_strain=strain)
        mus = (muscle(curves=curves, formulation=form),
               muscle("extensor", (-0.28, -0.02, 0), (-0.03, -0.01, 0), max_isometric_force=800,
                      optimal_fiber_length=0.12, tendon_slack_length=0.16, curves=curves, formulation=form))
        return myodyn.simulate(Model(form.kind, skeleton(), mus, (limit,)), exc, t_end=0.6,
                               initial={"elbow_flexion": 0.5}, rtol=1e-10, atol=1e-11)

    rigid = run(RigidTendon(), 0.04)
    assert np.ptp(rigid["elbow_flexion"]) > 1.0          # a large motion, so the comparison means something
    diffs = []
    for strain in (2e-4, 2e-5):
        elastic = run(FiberLength(), strain)
        diffs.append(np.max(np.abs(rigid["elbow_flexion"] - elastic["elbow_flexion"])))
        assert np.max(np.abs(rigid["flexor|tendon_force"] - elastic["flexor|tendon_force"])) < 0.02 * 600
    assert diffs[1] < math.radians(0.05)
    assert 7 < diffs[0] / diffs[1] < 13


def test_flexor_flexes_and_extensor_extends(elbow):
    start = {"elbow_flexion": math.radians(60)}
    flex = myodyn.simulate(elbow, {"flexor": myodyn.Step(0.05, 0.01, 0.5), "extensor": 0.01}, t_end=0.2, initial=start)
    ext = myodyn.simulate(elbow, {"flexor": 0.01, "extensor": myodyn.Step(0.05, 0.01, 0.5)}, t_end=0.2, initial=start)
    base = myodyn.simulate(elbow, {"flexor": 0.01, "extensor": 0.01}, t_end=0.2, initial=start)
    assert flex["elbow_flexion"][-1] > base["elbow_flexion"][-1] + 0.3
    assert ext["elbow_flexion"][-1] < base["elbow_flexion"][-1] - 0.2
    assert np.all(np.diff(flex["elbow_flexion"][100:]) > 0) and np.all(np.diff(ext["elbow_flexion"][100:]) < 0)
    assert flex["flexor|tendon_force"].max() > 200


# OpenSim 4.6, elbow1dof_Thelen2003Muscle.osim after equilibrateMuscles (speed 0)
OPENSIM_EQUILIBRIUM = [  # (deg, activation, muscle, fiber length m, tendon force N)
    (30, 0.01, "flexor", 0.169334269811, 24.7029643222), (30, 0.01, "extensor", 0.098485763510, 7.4484979879),
    (30, 0.5, "flexor", 0.166794604052, 292.5347689031), (30, 0.5, "extensor", 0.094690346476, 362.3497229105),
    (30, 1.0, "flexor", 0.165269048607, 572.3442602892), (0, 0.5, "extensor", 0.085975049845, 334.5570997205),
    (90, 0.5, "flexor", 0.128793065651, 295.7583204754), (90, 0.5, "extensor", 0.125638654976, 400.6433466765),
]


@pytest.mark.parametrize("deg,a,name,l_M,F_T", OPENSIM_EQUILIBRIUM)
def test_initial_equilibrium_matches_opensim(elbow, deg, a, name, l_M, F_T):
    x0 = myodyn.initial_state(elbow, {"elbow_flexion": math.radians(deg)}, [a, a])
    assert x0[elbow.states.index(f"{name}/activation")] == a
    assert x0[elbow.states.index(f"{name}/fiber_length")] == pytest.approx(l_M, abs=1e-8)
    y = np.array(elbow.system.outputs(0, x0, [a, a, 0], elbow.parameter_values)).ravel()
    F = y[list(elbow.system.output_names).index(f"/forceset/{name}|tendon_force")]
    assert F == pytest.approx(F_T, rel=1e-6)
    rhs = np.array(elbow.system.rhs(0, x0, [a, a, 0], elbow.parameter_values)).ravel()
    assert abs(rhs[elbow.states.index(f"{name}/fiber_length")]) < 1e-7   # fiber at rest


def test_rhs_jacobian_matches_finite_differences(elbow):
    sys = elbow.system
    x = myodyn.initial_state(elbow, {"elbow_flexion": 0.8, "elbow_flexion/speed": 1.5}, [0.3, 0.2])
    x[2] = 0.35          # activation off equilibrium, so every term is active
    u, p = [0.6, 0.1, 0.2], elbow.parameter_values
    J = np.array(sys.jacobian(0, x, u, p))
    for j in range(sys.n_x):
        h = 1e-7 * max(1.0, abs(x[j]))
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        fd = (np.array(sys.rhs(0, xp, u, p)) - np.array(sys.rhs(0, xm, u, p))).ravel() / (2 * h)
        np.testing.assert_allclose(J[:, j], fd, rtol=1e-5, atol=1e-4 * np.abs(J).max())


def test_external_moment_enters_the_equation_of_motion():
    r = myodyn.simulate(pendulum(gravity=(0, 0, 0)), None, t_end=0.5, external={"elbow_flexion": myodyn.Constant(0.2)},
                        initial={"elbow_flexion": 0.0}, rtol=1e-10, atol=1e-12)
    assert r["elbow_flexion"][-1] == pytest.approx(0.5 * 0.2 / I_JOINT * 0.5 ** 2, rel=1e-8)


def test_parameters_change_without_recompiling(elbow):
    exc = {"flexor": myodyn.Step(0.05, 0.01, 0.6), "extensor": 0.01}
    system = elbow.system
    strong = myodyn.simulate(elbow, exc, t_end=0.3, initial={"elbow_flexion": 0.5})
    weak = myodyn.simulate(elbow, exc, t_end=0.3, initial={"elbow_flexion": 0.5},
                           parameters={"flexor/max_isometric_force": 300.0})
    assert elbow.system is system
    assert weak["elbow_flexion"][-1] < strong["elbow_flexion"][-1] - 0.2


def test_second_simulate_reuses_the_compiled_integrator(elbow, monkeypatch):
    import casadi

    import myodyn.native
    exc = {"flexor": myodyn.Step(0.1, 0.01, 0.4), "extensor": 0.02}
    for integrator in (myodyn.Adaptive(), myodyn.Rosenbrock()):
        if isinstance(integrator, myodyn.Rosenbrock) and myodyn.native.compiler() is None:
            continue
        myodyn.simulate(elbow, exc, t_end=0.5, initial={"elbow_flexion": 0.5}, integrator=integrator)
        built = []
        original, native = casadi.integrator, myodyn.native.CompiledRosenbrock
        monkeypatch.setattr(casadi, "integrator", lambda *a, **k: built.append(a) or original(*a, **k))
        monkeypatch.setattr(myodyn.native, "CompiledRosenbrock", lambda *a, **k: built.append(a) or native(*a, **k))
        myodyn.simulate(elbow, exc, t_end=0.7, output_dt=0.01, initial={"elbow_flexion": 0.4}, integrator=integrator) \
            if isinstance(integrator, myodyn.Rosenbrock) else \
            myodyn.simulate(elbow, exc, t_end=0.5, initial={"elbow_flexion": 0.5}, integrator=integrator)
        assert built == []
        monkeypatch.undo()


def test_output_grid_and_columns(elbow):
    r = myodyn.simulate(elbow, {"flexor": 0.2}, t_end=0.25, output_dt=0.01, initial={"elbow_flexion": 0.5})
    np.testing.assert_allclose(r.time, np.arange(26) * 0.01, atol=1e-12)
    for name in elbow.states.names:
        assert name in r.names
    for key in ("tendon_force", "fiber_length", "normalized_fiber_length", "moment_arm_elbow_flexion"):
        assert f"/forceset/flexor|{key}" in r.names and f"/forceset/extensor|{key}" in r.names
    assert "extensor" in r.report.message        # extensor not given: reported, held at 0
    np.testing.assert_allclose(r["extensor"], 0.0)


def test_piecewise_linear_excitation_is_replayed_exactly(elbow):
    sig = myodyn.PiecewiseLinear((0.0, 0.1, 0.2, 0.4), (0.0, 0.5, 0.2, 0.9))
    r = myodyn.simulate(elbow, {"flexor": sig}, t_end=0.5, output_dt=0.005, initial={"elbow_flexion": 0.5})
    np.testing.assert_allclose(r["flexor"], np.interp(r.time, sig.times, sig.values), atol=1e-12)


def test_steps_are_integrated_at_tight_tolerance(elbow):
    """A jump in excitation restarts CVODES there, so tight tolerances work and converge."""
    exc = {"flexor": myodyn.Step(0.1, 0.01, 0.5), "extensor": 0.01}
    runs = [myodyn.simulate(elbow, exc, t_end=1.0, initial={"elbow_flexion": 0.5},
                            integrator=myodyn.Adaptive(rtol=tol, atol=tol)) for tol in (1e-8, 1e-11)]
    assert runs[1].report.stats["restarts"] == 1
    assert np.max(np.abs(runs[0]["elbow_flexion"] - runs[1]["elbow_flexion"])) < 1e-5


def test_fiber_length_and_tendon_force_formulations_agree_over_a_motion():
    """Same De Groote muscles, two elastic-tendon state choices: the same trajectory."""
    exc = {"flexor": myodyn.PulseTrain(0.1, 0.2, 0.5, count=2, amplitude=0.5, baseline=0.05),
           "extensor": myodyn.Sine(0.2, 0.1, 3.0)}
    runs = []
    for form in (FiberLength(), TendonForce()):
        mus = (muscle(curves=DeGroote2016Curves(), formulation=form, activation=SmoothActivation()),
               muscle("extensor", (-0.28, -0.02, 0), (-0.03, -0.01, 0), max_isometric_force=800,
                      optimal_fiber_length=0.12, tendon_slack_length=0.16, curves=DeGroote2016Curves(),
                      formulation=form, activation=SmoothActivation()))
        runs.append(myodyn.simulate(Model(form.kind, skeleton(), mus), exc, t_end=1.0,
                                    initial={"elbow_flexion": 0.6}, rtol=1e-10, atol=1e-10))
    a, b = runs
    assert "/forceset/flexor/fiber_length" in a.names and "/forceset/flexor/normalized_tendon_force" in b.names
    assert np.ptp(a["elbow_flexion"]) > 0.5
    assert np.max(np.abs(a["elbow_flexion"] - b["elbow_flexion"])) < 1e-6
    assert np.max(np.abs(a["flexor|tendon_force"] - b["flexor|tendon_force"])) < 1e-4
    np.testing.assert_allclose(a["flexor|fiber_length"], b["flexor|fiber_length"], atol=1e-8)

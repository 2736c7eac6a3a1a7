"""The compiled driver's explicit method (Dormand-Prince 5(4), src/myodyn/native/explicit.c): its order and
its dense output's, its stiffness detection and the hand-over to the Rosenbrock method, and the same
trajectories as the Rosenbrock method on the shipped models."""
from pathlib import Path

import numpy as np
import pytest

import myodyn
from myodyn.errors import InputError, SolverError
from myodyn.model import Model
from myodyn.muscle import DeGroote2016Curves, SmoothActivation, TendonForce
from myodyn.native import compiler

from conftest import muscle, pendulum, skeleton

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler: the compiled driver is not built")


def _fixed_steps(h, output_dt, t_end=0.5):
    """The pendulum by Dormand-Prince with every step h (loose tolerance, max_step = h)."""
    r = myodyn.simulate(pendulum(), t_end=t_end, initial={"elbow_flexion": 0.4}, output_dt=output_dt,
                        integrator=myodyn.Rosenbrock(rtol=0.5, atol=0.5, max_step=h, initial_step=h, method="dopri5"))
    assert r.report.method == "dopri5" and r.report.stats["steps"] == round(t_end / h)
    return r


def _pendulum_reference(output_dt):
    return myodyn.simulate(pendulum(), t_end=0.5, initial={"elbow_flexion": 0.4}, output_dt=output_dt,
                           integrator=myodyn.Rosenbrock(rtol=1e-13, atol=1e-14, method="rosenbrock"))


def test_fifth_order_at_the_steps():
    """With every step h, the error at the step ends falls as h^5 (measured slope 5.0)."""
    ref = _pendulum_reference(0.05)["elbow_flexion"]
    steps = [0.05, 0.025, 0.0125]
    errors = [np.max(np.abs(_fixed_steps(h, h)["elbow_flexion"][:: int(round(0.05 / h))] - ref)) for h in steps]
    order = np.polyfit(np.log(steps), np.log(errors), 1)[0]
    assert 4.6 < order < 5.6, (errors, order)


def test_dense_output_between_the_steps_is_fourth_order_or_better():
    """Outputs at the middle of every step come from the continuous extension (order 4: local error h^5);
    measured slope 5.0 here, and the error at the middle of a step within 10x the one at its ends."""
    steps = [0.05, 0.025, 0.0125]
    ref = _pendulum_reference(0.00625)["elbow_flexion"]
    errors = []
    for h in steps:
        r = _fixed_steps(h, h / 2)
        stride = int(round(h / 2 / 0.00625))
        mid = np.abs(r["elbow_flexion"] - ref[::stride])[1::2]
        ends = np.abs(r["elbow_flexion"] - ref[::stride])[2::2]
        assert mid.max() < 10 * ends.max() + 1e-13
        errors.append(mid.max())
    order = np.polyfit(np.log(steps), np.log(errors), 1)[0]
    assert order > 3.8, (errors, order)


def _stiff_model():
    """One De Groote muscle with a tendon-force state: eigenvalues of its Jacobian near -1e4 1/s."""
    mus = (muscle(curves=DeGroote2016Curves(), formulation=TendonForce(), activation=SmoothActivation()),)
    return Model("stiff", skeleton(), mus)


STIFF_EXC = {"flexor": myodyn.PulseTrain(0.1, 0.2, 0.4, count=2, amplitude=0.6, baseline=0.02)}
STIFF_KW = dict(t_end=1.0, initial={"elbow_flexion": 0.5}, output_dt=0.005)


def test_stiffness_is_detected_and_the_rosenbrock_method_takes_over():
    """On a stiff model at the default tolerances the explicit method's steps are held by its stability: it
    says so after 15 of them (measured: at t = 0.022 s, 22 explicit steps), and the Rosenbrock method
    integrates the rest. Both within 2e-7 rad of a tight reference (measured 3.5e-8 and, the Rosenbrock
    method alone, 5.3e-8). At rtol 1e-7 and tighter the accuracy holds the steps: no hand-over there."""
    model = _stiff_model()
    ref = myodyn.simulate(model, STIFF_EXC, integrator=myodyn.Rosenbrock(rtol=1e-11, atol=1e-11, method="rosenbrock"),
                          **STIFF_KW)
    auto = myodyn.simulate(model, STIFF_EXC, integrator=myodyn.Rosenbrock(), **STIFF_KW)
    ros = myodyn.simulate(model, STIFF_EXC, integrator=myodyn.Rosenbrock(method="rosenbrock"), **STIFF_KW)
    stats = auto.report.stats
    assert auto.report.method == "dopri5+rosenbrock4" and ros.report.method == "rosenbrock4"
    assert 15 <= stats["explicit_steps"] < 100 and 0 < stats["switched_at"] < 0.1, stats
    assert stats["njacs"] > 0 and stats["steps"] > stats["explicit_steps"]
    for r in (auto, ros):
        assert np.max(np.abs(r["elbow_flexion"] - ref["elbow_flexion"])) < 2e-7
    with pytest.raises(SolverError, match="dopri5 integration stopped at t = .*: the problem is stiff"):
        myodyn.simulate(model, STIFF_EXC, integrator=myodyn.Rosenbrock(method="dopri5"), **STIFF_KW)


def test_unknown_method():
    with pytest.raises(InputError, match="Rosenbrock: method must be one of 'rosenbrock', 'dopri5', 'auto'"):
        myodyn.Rosenbrock(method="rk45")


@pytest.mark.parametrize("name", ["elbow1dof_RigidTendonMuscle", "elbow1dof_Millard2012EquilibriumMuscle",
                                  "elbow1dof_Thelen2003Muscle", "arm2dof_RigidTendonMuscle"])
def test_same_trajectory_as_the_rosenbrock_method(name):
    """The shipped models under excitation files with kinks every 5 ms and steps: at the defaults the
    automatic choice runs the explicit method throughout there (and below rtol 1e-7 the Rosenbrock method),
    and every state of the explicit method (scaled by its largest magnitude, at least 1)
    is the Rosenbrock method's at rtol = atol = 1e-10: measured within 1e-8 but for the Thelen elbow, 3.7e-8
    (kinks of f in the state: the explicit method's error estimate sees less of them); at the defaults
    test_opensim_agreement::test_defaults_within_opensims_own_error holds both."""
    model = myodyn.load(myodyn.models.path(name))
    exc = (Path(__file__).resolve().parent / "reference" / "excitations"
           / ("steps.csv" if name.startswith("elbow") else "arm_steps.csv"))
    kw = dict(t_end=1.0, output_dt=0.01, progress=False)
    tight = dict(rtol=1e-10, atol=1e-10)
    auto = myodyn.simulate(model, exc, integrator=myodyn.Rosenbrock(**tight, method="dopri5"), **kw)
    ros = myodyn.simulate(model, exc, integrator=myodyn.Rosenbrock(**tight), **kw)      # auto: below EXPLICIT_MIN_RTOL
    assert auto.report.method == "dopri5" and auto.report.stats["njacs"] == 0
    assert ros.report.method == "rosenbrock4"
    assert myodyn.simulate(model, exc, **kw).report.method.startswith("dopri5")     # the defaults: explicit first
    n_x = model.system.n_x
    scale = np.maximum(1.0, np.abs(ros.values[:, :n_x]).max(axis=0))
    np.testing.assert_allclose(auto.values[:, :n_x] / scale, ros.values[:, :n_x] / scale, rtol=0, atol=1e-7)


def test_auto_is_the_rosenbrock_method_where_paths_wrap():
    """A model with a wrapping path (its length jumps at some poses, which the explicit method's estimate
    misses: arm26 measured 1.56 deg off with it) runs the Rosenbrock method throughout under "auto"; an
    explicit choice stays as given."""
    from types import SimpleNamespace
    from myodyn.simulate import compiled_method
    wrapped, plain = SimpleNamespace(wrapped=True), SimpleNamespace(wrapped=False)
    assert compiled_method(wrapped, myodyn.Rosenbrock()) == "rosenbrock"
    assert compiled_method(plain, myodyn.Rosenbrock()) == "auto"
    assert compiled_method(plain, myodyn.Rosenbrock(rtol=1e-8)) == "rosenbrock"
    assert compiled_method(wrapped, myodyn.Rosenbrock(method="dopri5")) == "dopri5"
    assert myodyn.load(myodyn.models.DIR / "arm26.osim").system.wrapped
    assert not myodyn.load(myodyn.models.path("arm2dof_RigidTendonMuscle")).system.wrapped

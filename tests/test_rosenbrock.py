"""The compiled Rosenbrock integrator: order, agreement with CVODES, inputs with jumps, errors."""
import math

import numpy as np
import pytest

import myodyn
from myodyn.errors import InputError, SolverError
from myodyn.model import Model
from myodyn.muscle import DeGroote2016Curves, SmoothActivation, TendonForce
from myodyn.native import compiler

from conftest import muscle, pendulum, skeleton

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler: the Rosenbrock integrator is not built")


def _smooth_model():
    """De Groote curves, tendon-force state, tanh activation: smooth (and stiff) dynamics."""
    mus = (muscle(curves=DeGroote2016Curves(), formulation=TendonForce(), activation=SmoothActivation(smoothing=10.0)),
           muscle("extensor", (-0.28, -0.02, 0), (-0.03, -0.01, 0), max_isometric_force=800, optimal_fiber_length=0.12,
                  tendon_slack_length=0.16, curves=DeGroote2016Curves(), formulation=TendonForce(),
                  activation=SmoothActivation(smoothing=10.0)))
    return Model("smooth", skeleton(), mus)


def test_error_is_proportional_to_the_tolerance():
    model = _smooth_model()
    exc = {"flexor": myodyn.Sine(0.4, 0.3, 1.5), "extensor": myodyn.Sine(0.3, 0.2, 2.5)}
    kw = dict(t_end=1.0, initial={"elbow_flexion": 0.6}, output_dt=0.01)
    ref = myodyn.simulate(model, exc, integrator=myodyn.Rosenbrock(rtol=1e-13, atol=1e-13), **kw)
    errors = []
    for tol in (1e-5, 1e-7, 1e-9):
        r = myodyn.simulate(model, exc, integrator=myodyn.Rosenbrock(rtol=tol, atol=tol, method="rosenbrock"), **kw)
        assert r.success and r.report.method == "rosenbrock4"
        errors.append(np.max(np.abs(r["elbow_flexion"] - ref["elbow_flexion"])))
    assert errors[0] > 10 * errors[1] > 100 * errors[2], errors
    cv = myodyn.simulate(model, exc, rtol=1e-11, atol=1e-11, **kw)
    assert np.max(np.abs(cv["elbow_flexion"] - ref["elbow_flexion"])) < 1e-8


def test_matches_cvodes_on_the_elbow(elbow):
    """Steps, sines, joint limits and Thelen's kinks: every state agrees with CVODES at tight tolerance."""
    exc = {"flexor": myodyn.Step(0.1, 0.01, 0.5), "extensor": myodyn.Sine(0.2, 0.1, 2.0)}
    kw = dict(t_end=1.0, initial={"elbow_flexion": 0.6}, output_dt=0.01)
    ref = myodyn.simulate(elbow, exc, rtol=1e-12, atol=1e-12, **kw)
    r = myodyn.simulate(elbow, exc, integrator=myodyn.Rosenbrock(rtol=1e-10, atol=1e-10), **kw)
    assert np.ptp(ref["elbow_flexion"]) > 1.0
    for name in elbow.states.names:
        np.testing.assert_allclose(r[name], ref[name], rtol=0, atol=1e-7, err_msg=name)


def test_pendulum_energy_and_fourth_order_steps():
    """Energy conserved; with the step held fixed by a tight output grid the error falls as h^4."""
    r = myodyn.simulate(pendulum(), t_end=2.0, initial={"elbow_flexion": 0.3}, output_dt=0.01,
                        integrator=myodyn.Rosenbrock(rtol=1e-10, atol=1e-12, method="rosenbrock"))
    q, w = r["elbow_flexion"], r["elbow_flexion/speed"]
    E = 0.5 * (0.015 + 1.5 * 0.16 ** 2) * w ** 2 + 1.5 * 9.81 * 0.16 * np.sin(q)
    assert np.ptp(E) < 1e-7
    ref = myodyn.simulate(pendulum(), t_end=0.5, initial={"elbow_flexion": 0.4}, output_dt=0.05, rtol=1e-13, atol=1e-14)
    errors, steps = [], [0.025, 0.0125, 0.00625]
    for h in steps:   # loose tolerance and max_step = h: every step has size h, ending on the outputs
        r = myodyn.simulate(pendulum(), t_end=0.5, initial={"elbow_flexion": 0.4}, output_dt=h,
                            integrator=myodyn.Rosenbrock(rtol=0.5, atol=0.5, max_step=h, initial_step=h,
                                                         method="rosenbrock"))
        assert r.report.stats["steps"] == round(0.5 / h)
        errors.append(np.max(np.abs(r["elbow_flexion"][:: int(round(0.05 / h))] - ref["elbow_flexion"])))
    order = np.polyfit(np.log(steps), np.log(errors), 1)[0]
    assert 3.6 < order < 4.6, (errors, order)


def test_outputs_between_steps_are_interpolated_to_the_methods_accuracy(elbow):
    """A fine output grid does not force small steps; the interpolated states keep the accuracy."""
    exc = {"flexor": myodyn.Sine(0.3, 0.2, 2.0), "extensor": 0.1}
    kw = dict(t_end=1.0, initial={"elbow_flexion": 0.6})
    ref = myodyn.simulate(elbow, exc, rtol=1e-12, atol=1e-12, output_dt=0.0005, **kw)
    fine = myodyn.simulate(elbow, exc, integrator=myodyn.Rosenbrock(rtol=1e-7, atol=1e-7), output_dt=0.0005, **kw)
    coarse = myodyn.simulate(elbow, exc, integrator=myodyn.Rosenbrock(rtol=1e-7, atol=1e-7), output_dt=0.1, **kw)
    assert abs(fine.report.stats["steps"] - coarse.report.stats["steps"]) < 0.1 * coarse.report.stats["steps"]
    assert np.max(np.abs(fine["elbow_flexion"] - ref["elbow_flexion"])) < 2e-6


def test_stiff_tendon_force_model():
    """De Groote muscles with a tendon-force state (stiff): same trajectory as CVODES BDF."""
    mus = (muscle(curves=DeGroote2016Curves(), formulation=TendonForce(), activation=SmoothActivation()),)
    model = Model("stiff", skeleton(), mus)
    exc = {"flexor": myodyn.PulseTrain(0.1, 0.2, 0.4, count=2, amplitude=0.6, baseline=0.02)}
    kw = dict(t_end=1.0, initial={"elbow_flexion": 0.5}, output_dt=0.005)
    a = myodyn.simulate(model, exc, rtol=1e-10, atol=1e-10, **kw)
    b = myodyn.simulate(model, exc, integrator=myodyn.Rosenbrock(rtol=1e-8, atol=1e-8), **kw)
    assert np.max(np.abs(a["elbow_flexion"] - b["elbow_flexion"])) < 1e-6
    assert np.max(np.abs(a["flexor|tendon_force"] - b["flexor|tendon_force"])) < 1e-3


def test_bad_tolerances_and_failure_report(elbow):
    with pytest.raises(InputError, match="Rosenbrock: need 0 < rtol < 1"):
        myodyn.Rosenbrock(rtol=0.0)
    for method in ("rosenbrock", "dopri5", "auto"):
        with pytest.raises(SolverError, match="(rosenbrock4|dopri5) integration stopped at t = .* too many steps"):
            myodyn.simulate(elbow, {"flexor": 0.3}, t_end=1.0, integrator=myodyn.Rosenbrock(max_steps=10, method=method))


def test_default_falls_back_to_cvodes_when_the_model_cannot_be_compiled(elbow, monkeypatch):
    import myodyn.native

    class Broken:
        def __init__(self, *args, **kwargs):
            raise SolverError("compiling the model failed (no compiler in this test)")

    monkeypatch.setattr(myodyn.native, "CompiledRosenbrock", Broken)
    elbow.system.__dict__.get("_integrators", {}).pop("rosenbrock", None)
    r = myodyn.simulate(elbow, {"flexor": 0.2}, t_end=0.1)
    assert r.report.method == "cvodes-bdf" and "compiled Rosenbrock unavailable" in r.report.message
    with pytest.raises(SolverError, match="compiling the model failed"):      # asked for explicitly: an error
        myodyn.simulate(elbow, {"flexor": 0.2}, t_end=0.1, integrator=myodyn.Rosenbrock())


def test_compiled_rk4_equals_the_casadi_rk4(elbow):
    """The same classical RK4 (inputs of the step's own interval at every stage), in C and in
    CasADi's mapaccum: the same numbers, across a step in excitation and a sine."""
    exc = {"flexor": myodyn.Step(0.1, 0.01, 0.5), "extensor": myodyn.Sine(0.2, 0.1, 2.0)}
    kw = dict(t_end=0.5, initial={"elbow_flexion": 0.5}, output_dt=0.01)
    a = myodyn.simulate(elbow, exc, integrator=myodyn.RK4(step=2e-4, compiled=False), **kw)
    b = myodyn.simulate(elbow, exc, integrator=myodyn.RK4(step=2e-4, compiled=True), **kw)
    assert b.report.stats["steps"] == 2500
    np.testing.assert_allclose(b.values[:, :elbow.system.n_x], a.values[:, :elbow.system.n_x], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", ["elbow", "elbow1dof_Millard2012EquilibriumMuscle"])
def test_compiled_outputs_equal_the_casadi_outputs(name, elbow):
    """The outputs come from the compiled library in one call over all samples; they are CasADi's
    outputs function evaluated by its virtual machine (measured: bitwise equal; 1e-12 allowed)."""
    model = elbow if name == "elbow" else myodyn.load(myodyn.models.path(name))
    exc = {m: myodyn.Sine(0.3, 0.2, 1.0 + k) for k, m in enumerate(model.muscle_names)}
    r = myodyn.simulate(model, exc, t_end=0.5, output_dt=0.005)
    sys_ = model.system
    assert sys_.__dict__["_integrators"]["rosenbrock"].functions["outputs"] is not None
    n_xu = sys_.n_x + sys_.n_u
    X, U = r.values[:, :sys_.n_x].T, r.values[:, sys_.n_x:n_xu].T
    ref = sys_.outputs.map(r.time.size)(r.time, X, U, model.parameter_values).full().T
    np.testing.assert_allclose(r.values[:, n_xu:], ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())


def test_reading_a_state_leaves_the_outputs_unevaluated(elbow):
    r = myodyn.simulate(elbow, {"flexor": 0.3}, t_end=0.1)
    assert r["elbow_flexion"].shape == (101,) and r["flexor/activation"][0] == pytest.approx(0.3)
    assert r._derived is not None                     # not evaluated yet
    force = r["flexor|tendon_force"]
    assert r._derived is None and force.shape == (101,) and r.values.shape == (101, len(r.names))


@pytest.mark.parametrize("name", ["elbow", "elbow1dof_Millard2012EquilibriumMuscle", "arm2dof_Millard2012EquilibriumMuscle"])
def test_compiled_equilibrium_equals_the_scalar_one(name, elbow):
    """initial_state from the compiled library's equilibrium (one C call for all muscles) gives the
    states of the scalar path (CasADi calls, Newton, brentq where Newton leaves the bracket),
    over poses and activations; a muscle the compiled scan cannot settle is solved by the scalar
    path (measured: bitwise equal; 1e-12 allowed)."""
    from myodyn.cache import system_cache
    from myodyn.compiled import compiled_rosenbrock
    from myodyn.initial import _compiled_equilibria, initial_state

    model = elbow if name == "elbow" else myodyn.load(myodyn.models.path(name))
    sys_, p = model.system, model.parameter_values
    native = compiled_rosenbrock(sys_)
    rng = np.random.default_rng(1)
    cases = []
    for _ in range(12):
        init = {c: float(rng.uniform(0.1, 1.2)) for c in model.coordinate_names}
        cases.append((init, rng.uniform(0.01, 1.0, len(model.muscles))))
    compiled = [initial_state(model, init, u0, p) for init, u0 in cases]
    clean = [bool(np.all(_compiled_equilibria(sys_, x, u0, p)[1])) for x, (_, u0) in zip(compiled, cases)]
    system_cache(sys_).pop("rosenbrock")
    try:
        scalar = [initial_state(model, init, u0, p) for init, u0 in cases]
    finally:
        system_cache(sys_)["rosenbrock"] = native
    np.testing.assert_allclose(np.array(compiled), np.array(scalar), rtol=1e-12, atol=1e-15)
    assert sum(clean) >= len(cases) // 2, clean          # most cases settle in C


def test_initial_state_does_not_build_the_library(elbow):
    """With CVODES (no compiled library built), initial_state takes the scalar path."""
    from myodyn.initial import _compiled_equilibria
    m = myodyn.load("elbow")
    assert _compiled_equilibria(m.system, np.zeros(m.system.n_x), np.zeros(2), m.parameter_values) is None
    x0 = myodyn.initial_state(m, {"elbow_flexion": 0.5}, [0.2, 0.1])
    assert "_integrators" not in m.system.__dict__ or "rosenbrock" not in m.system.__dict__["_integrators"]
    assert np.all(np.isfinite(x0))


def test_compiled_outputs_written_into_a_wider_table(elbow):
    """MappedFunction(out=...) writes every column of a table's slice in place (rows of any stride) the same
    numbers it returns otherwise; a view with non-contiguous rows or the wrong shape is refused."""
    from myodyn.compiled import compiled_rosenbrock
    native = compiled_rosenbrock(elbow.system)
    r = myodyn.simulate(elbow, {"flexor": myodyn.Sine(0.3, 0.2, 1.0), "extensor": 0.1}, t_end=0.2)
    n_x, n_u = elbow.system.n_x, elbow.system.n_u
    X, U = r.values[:, :n_x].T, r.values[:, n_x:n_x + n_u].T
    fresh = native.outputs(r.time, X, U, elbow.parameter_values)[0]
    table = np.full((r.time.size, 3 + fresh.shape[0] + 2), -1.0)
    view = native.outputs(r.time, X, U, elbow.parameter_values, out=[table[:, 3:-2]])[0]
    assert np.array_equal(view, fresh) and np.array_equal(table[:, 3:-2], fresh.T)
    assert np.all(table[:, :3] == -1.0) and np.all(table[:, -2:] == -1.0)
    np.testing.assert_array_equal(r.values[:, n_x + n_u:], fresh.T)
    with pytest.raises(ValueError, match="contiguous rows"):
        native.outputs(r.time, X, U, elbow.parameter_values, out=[np.zeros((fresh.shape[0], r.time.size)).T])

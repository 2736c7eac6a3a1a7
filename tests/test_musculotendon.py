"""Musculotendon formulations: physically defined configurations and cross-formulation checks."""
import math

import casadi as ca
import numpy as np
import pytest

from myodyn.errors import ModelError
from myodyn.muscle import (DeGroote2016Curves, FiberLength, RigidTendon, SmoothActivation, TendonForce,
                           Thelen2003Curves)
from myodyn.muscle.musculotendon import equilibrium_residual

from conftest import muscle

CURVES = [Thelen2003Curves(), DeGroote2016Curves()]


@pytest.mark.parametrize("curves", CURVES, ids=lambda c: c.name)
@pytest.mark.parametrize("a", [0.01, 0.3, 1.0])
def test_rigid_tendon_isometric_force_at_optimal_length(curves, a):
    """l_MT = l_opt + l_slack, no pennation, at rest: l_M~ = 1, F = F0 (a f_L(1) + f_PE(1))."""
    m = muscle(curves=curves, formulation=RigidTendon())
    info = RigidTendon().compute(m, a, 0.14 + 0.14, 0.0)
    assert float(info.normalized_fiber_length) == pytest.approx(1.0, abs=1e-15)
    assert float(info.normalized_tendon_length) == 1.0
    expected = 600.0 * (a * float(curves.active_force_length(1.0)) + float(curves.passive_force_length(1.0)))
    assert float(info.tendon_force) == pytest.approx(expected, rel=1e-12)
    if curves.name == "thelen2003":
        assert float(info.tendon_force) == pytest.approx(600.0 * a, rel=1e-12)   # f_L(1) = 1, f_PE(1) = 0


@pytest.mark.parametrize("curves", CURVES, ids=lambda c: c.name)
@pytest.mark.parametrize("formulation", [FiberLength(), TendonForce()], ids=lambda f: f.kind)
def test_elastic_tendon_isometric_force_at_optimal_fiber_length(curves, formulation):
    """Fiber at l_opt and at rest, tendon stretched to carry exactly F0 a f_L(1) + F0 f_PE(1): the state
    derivative is zero (equilibrium) and the force is that value; tendon strain 0 gives zero force."""
    a = 0.5
    m = muscle(curves=curves, formulation=formulation)
    f_fiber = a * float(curves.active_force_length(1.0)) + float(curves.passive_force_length(1.0))
    l_T = 0.14 * float(curves.tendon_force_length_inverse(f_fiber))
    l_MT = 0.14 + l_T
    s = (0.14,) if formulation.kind == "fiber_length" else (f_fiber,)
    info = formulation.compute(m, a, l_MT, 0.0, s)
    assert float(info.normalized_fiber_length) == pytest.approx(1.0, abs=1e-12)
    assert float(info.tendon_force) == pytest.approx(600.0 * f_fiber, rel=1e-10)
    assert abs(float(info.state_derivatives[0])) < 1e-9
    assert float(equilibrium_residual(m, a, l_MT, 0.0, 0.14)) == pytest.approx(0.0, abs=1e-12)
    # zero tendon strain: no tendon force
    zero = formulation.compute(m, a, 0.14 + 0.14, 0.0, (0.14,) if formulation.kind == "fiber_length" else (0.0,))
    assert float(zero.normalized_tendon_length) == pytest.approx(1.0, abs=1e-12)
    assert float(zero.tendon_force) == pytest.approx(0.0, abs=1e-9)


def test_fiber_length_and_tendon_force_states_give_the_same_dynamics():
    """The same physical configuration in the two elastic formulations: same forces, and
    dF_T~/dt = f_T'(l_T~) v_T / l_slack with v_T = v_MT - v_M / cos(alpha)."""
    curves = DeGroote2016Curves()
    m_l = muscle(curves=curves, formulation=FiberLength(), pennation_angle_at_optimal=0.2)
    m_f = muscle(curves=curves, formulation=TendonForce(), pennation_angle_at_optimal=0.2)
    a, l_MT, v_MT, l_M = 0.4, 0.30, -0.05, 0.15
    il = FiberLength().compute(m_l, a, l_MT, v_MT, (l_M,))
    it = TendonForce().compute(m_f, a, l_MT, v_MT, (float(il.normalized_tendon_force),))
    assert float(it.fiber_length) == pytest.approx(l_M, rel=1e-10)
    assert float(it.fiber_velocity) == pytest.approx(float(il.fiber_velocity), rel=1e-9)
    v_T = v_MT - float(il.fiber_velocity) / float(il.cos_pennation)
    dF = float(curves.tendon_stiffness(float(il.normalized_tendon_length))) * v_T / 0.14
    assert float(it.state_derivatives[0]) == pytest.approx(dF, rel=1e-9)


def test_pennation_reduces_force_along_tendon():
    m = muscle(formulation=RigidTendon(), pennation_angle_at_optimal=math.radians(20))
    h = 0.14 * math.sin(math.radians(20))
    l_MT = 0.14 + math.sqrt(0.14 ** 2 - h ** 2)       # fiber exactly at l_opt
    info = RigidTendon().compute(m, 1.0, l_MT, 0.0)
    assert float(info.normalized_fiber_length) == pytest.approx(1.0, rel=1e-12)
    assert float(info.tendon_force) == pytest.approx(600.0 * math.cos(math.radians(20)), rel=1e-12)


def test_muscle_works_on_casadi_symbols():
    m = muscle(curves=DeGroote2016Curves(), formulation=TendonForce(), activation=SmoothActivation())
    a, l, v, s = (ca.SX.sym(n) for n in "alvs")
    _, info, ds = m.compute(a, [a, s], l, v)
    f = ca.Function("f", [a, l, v, s], [info.tendon_force, ds[1]])
    F, dF = f(0.5, 0.30, 0.0, 0.4)
    num = TendonForce().compute(m, 0.5, 0.30, 0.0, (0.4,))
    assert float(F) == pytest.approx(float(num.tendon_force), rel=1e-14)
    assert float(dF) == pytest.approx(float(num.state_derivatives[0]), rel=1e-12)


@pytest.mark.parametrize("field,value,match", [
    ("max_isometric_force", -1.0, "max_isometric_force must be > 0 N, got -1.0"),
    ("optimal_fiber_length", 0.0, "optimal_fiber_length must be > 0"),
    ("tendon_slack_length", -0.1, "tendon_slack_length must be > 0 m, got -0.1"),
    ("pennation_angle_at_optimal", 2.0, "pennation_angle_at_optimal must be in"),
])
def test_bad_muscle_parameters_are_rejected(field, value, match):
    with pytest.raises(ModelError, match=f"flexor: {match}"):
        muscle(**{field: value})

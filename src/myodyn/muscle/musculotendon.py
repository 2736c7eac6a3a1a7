"""Hill-type musculotendon: parameters, the three formulations, and their equilibrium.

Notation (SymPy biomechanics / De Groote 2016):

=================  ==========================================  ======
``F_M0``           max isometric force                          N
``l_M_opt``        optimal fiber length                         m
``l_T_slack``      tendon slack length                          m
``v_M_max``        max contraction velocity                     l_M_opt/s
``alpha_0``        pennation angle at optimal fiber length      rad
``l_MT, v_MT``     musculotendon length and lengthening speed   m, m/s
``l_M_tilde``      l_M / l_M_opt
``v_M_tilde``      v_M / (v_M_max l_M_opt)  (negative = shortening)
``l_T_tilde``      l_T / l_T_slack
``F_T_tilde``      tendon force / F_M0
=================  ==========================================  ======

Formulations (SymPy's ``MusculotendonFormulation``, De Groote 2016):

* :class:`RigidTendon` -- no muscle state; l_T = l_T_slack.
* :class:`FiberLength` -- elastic tendon, state l_M (m), explicit d l_M/dt from the inverse
  force-velocity curve (OpenSim Thelen2003Muscle).
* :class:`TendonForce` -- elastic tendon, state F_T_tilde, the course's
  dF/dt = f(l_MT, v_MT, a) (eq. 4; OpenSim DeGrooteFregly2016Muscle, explicit mode).

Each computes the muscle in named stages into a :class:`MuscleInfo` record.
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

from .. import _ops as op
from .. import validate
from ..errors import ModelError
from . import pennation
from .activation import FirstOrderActivation
from .curves import Thelen2003Curves

#: Projection of the fiber on the tendon line is kept above this fraction of l_M_opt, so that
#: cos(alpha) and the force-velocity inversion stay defined (OpenSim uses a minimum fiber length too).
MIN_PROJECTION = 0.01


@dataclass(frozen=True)
class MuscleInfo:
    """One muscle's lengths, velocities and forces at one instant (SI units unless ~)."""

    fiber_length: object
    normalized_fiber_length: object
    cos_pennation: object
    tendon_length: object
    normalized_tendon_length: object
    fiber_velocity: object
    normalized_fiber_velocity: object
    active_force_length: object
    passive_force_length: object
    force_velocity: object
    normalized_tendon_force: object
    tendon_force: object
    state_derivatives: tuple = field(default=())


def _muscle_forces(m, a, l_M, cos_a, v_M_tilde):
    """Fiber force along the tendon, normalised: (a f_L f_V + f_PE) cos(alpha)."""
    c = m.curves
    l_tilde = l_M / m.optimal_fiber_length
    f_L = c.active_force_length(l_tilde)
    f_PE = c.passive_force_length(l_tilde)
    f_V = c.force_velocity(v_M_tilde)
    return f_L, f_PE, f_V, (a * f_L * f_V + f_PE) * cos_a


def _velocity_unit(m, a):
    """v_M = v_M_tilde * v_M_max * l_M_opt * scale(a) (scale = 1 except Thelen 2003)."""
    return m.max_contraction_velocity * m.optimal_fiber_length * m.curves.velocity_scale(a)


def _info(m, a, l_M, cos_a, l_T, v_M, v_M_tilde, f_L, f_PE, f_V, F_T_tilde, derivatives=()):
    return MuscleInfo(l_M, l_M / m.optimal_fiber_length, cos_a, l_T, l_T / m.tendon_slack_length, v_M, v_M_tilde,
                      f_L, f_PE, f_V, F_T_tilde, F_T_tilde * m.max_isometric_force, tuple(derivatives))


def _fiber_from_projection(m, x):
    h = pennation.fiber_width(m.optimal_fiber_length, m.pennation_angle_at_optimal)
    x = op.fmax(x, MIN_PROJECTION * m.optimal_fiber_length)
    l_M = pennation.fiber_length_from_projection(x, h)
    return l_M, x / l_M


def _fiber_velocity_from_force(m, a, l_M, cos_a, F_T_tilde):
    """Explicit fiber velocity: invert f_V from the tendon force (Thelen 2003 eq. 6)."""
    c = m.curves
    l_tilde = l_M / m.optimal_fiber_length
    f_L = c.active_force_length(l_tilde)
    f_PE = c.passive_force_length(l_tilde)
    f_V = (F_T_tilde / cos_a - f_PE) / (a * f_L)
    v_M_tilde = c.force_velocity_inverse(f_V)
    return f_L, f_PE, f_V, v_M_tilde, v_M_tilde * _velocity_unit(m, a)


@dataclass(frozen=True)
class RigidTendon:
    """Inextensible tendon: l_M cos(alpha) = l_MT - l_T_slack; no muscle state.

    The fiber velocity is v_MT cos(alpha) (the derivative of l_M). OpenSim's RigidTendonMuscle
    uses the path speed v_MT itself as the fiber velocity: ``path_speed_as_fiber_velocity=True``
    reproduces that (the two differ only for pennated muscles).
    """

    path_speed_as_fiber_velocity: bool = False

    kind = "rigid_tendon"
    states = ()

    def compute(self, m, a, l_MT, v_MT, s=()):
        l_M, cos_a = _fiber_from_projection(m, l_MT - m.tendon_slack_length)
        # d/dt sqrt(x^2 + h^2) with dx/dt = v_MT
        v_M = v_MT if self.path_speed_as_fiber_velocity else v_MT * cos_a
        v_M_tilde = v_M / _velocity_unit(m, a)
        f_L, f_PE, f_V, F_T_tilde = _muscle_forces(m, a, l_M, cos_a, v_M_tilde)
        return _info(m, a, l_M, cos_a, m.tendon_slack_length, v_M, v_M_tilde, f_L, f_PE, f_V, F_T_tilde)

    def equation(self, name):
        return (f"F_{name} = F_M0 (a f_L(l_M~) f_V(v_M~) + f_PE(l_M~)) cos(alpha),  l_M cos(alpha) = l_MT - l_T_slack",
                r"F_{%s} = F_{M0}\left(a f_L(\tilde l_M) f_V(\tilde v_M) + f_{PE}(\tilde l_M)\right)\cos\alpha,"
                r"\ l_M\cos\alpha = l_{MT} - l_{T,slack}" % name)


def _damped_fiber_velocity(m, a, l_M, cos_a, F_T_tilde, damping, iterations):
    """Fiber velocity of a damped fiber (Millard et al. 2013, eq. 15): solve for v~

        a f_L f_V(v~) + f_PE + beta v~ = F_T~ / cos(alpha)

    by Newton's method from the undamped inverse, ``iterations`` steps unrolled (the left side
    rises with slope >= beta > 0, so the root is unique). Returns f_L, f_PE, f_V, v~, v_M.
    """
    import casadi as ca

    c = m.curves
    l_tilde = l_M / m.optimal_fiber_length
    f_L = c.active_force_length(l_tilde)
    f_PE = c.passive_force_length(l_tilde)
    target = F_T_tilde / cos_a - f_PE
    solver = getattr(c, "damped_fiber_velocity", None)
    if solver is not None:       # a curve set may solve  k f_V(v) + beta v = target  in its own way
        v, f_V = solver(a * f_L, damping, target)
        return f_L, f_PE, f_V, v, v * _velocity_unit(m, a)
    f_V0 = (F_T_tilde / op.fmax(cos_a, 0.01) - f_PE) / (op.fmax(a, 0.01) * op.fmax(f_L, 0.01))
    v = op.fmin(op.fmax(c.force_velocity_inverse(f_V0), -1.0), 1.0)
    w = ca.SX.sym("v")
    fv = ca.Function("fv", [w], [c.force_velocity(w), ca.jacobian(c.force_velocity(w), w)])
    for _ in range(iterations):
        f_V, df_V = fv(v)
        if not op.is_symbolic(v):
            f_V, df_V = float(f_V), float(df_V)
        v = v - (a * f_L * f_V + damping * v - target) / (a * f_L * df_V + damping)
    f_V = fv(v)[0]
    if not op.is_symbolic(v):
        f_V = float(f_V)
    return f_L, f_PE, f_V, v, v * _velocity_unit(m, a)


@dataclass(frozen=True)
class FiberLength:
    """Elastic tendon with fiber length (m) as state; d l_M/dt from the force balance.

    ``fiber_damping`` = 0: the inverse force-velocity curve (Thelen 2003, OpenSim
    Thelen2003Muscle). ``fiber_damping`` beta > 0: a damped fiber, fiber force
    F_M0 (a f_L f_V + f_PE + beta v~), solved for v~ by Newton (Millard et al. 2013, OpenSim
    Millard2012EquilibriumMuscle). ``minimum_normalized_fiber_length``: the fiber length used is
    at least this times l_M_opt, and a fiber at the minimum does not shorten further (OpenSim's
    clamp; Millard's is the active curve's lower end, 0.4441).
    """

    fiber_damping: float = 0.0
    minimum_normalized_fiber_length: float = 0.0
    newton_iterations: int = 6

    kind = "fiber_length"
    states = ("fiber_length",)

    def __post_init__(self):
        if not self.fiber_damping >= 0:
            raise ModelError(f"fiber_length formulation: fiber_damping must be >= 0, got {self.fiber_damping}")
        if not 0 <= self.minimum_normalized_fiber_length < 1:
            raise ModelError(f"fiber_length formulation: minimum_normalized_fiber_length must be in [0, 1), "
                             f"got {self.minimum_normalized_fiber_length}")

    def compute(self, m, a, l_MT, v_MT, s):
        (l_state,) = s
        l_min = self.minimum_normalized_fiber_length * m.optimal_fiber_length
        l_M = op.fmax(l_state, l_min) if self.minimum_normalized_fiber_length > 0 else l_state
        h = pennation.fiber_width(m.optimal_fiber_length, m.pennation_angle_at_optimal)
        x = op.fmax(pennation.projected_fiber_length(l_M, h), MIN_PROJECTION * m.optimal_fiber_length)
        cos_a = x / l_M
        l_T = l_MT - x
        F_T_tilde = m.curves.tendon_force_length(l_T / m.tendon_slack_length)
        if self.fiber_damping > 0:
            f_L, f_PE, f_V, v_M_tilde, v_M = _damped_fiber_velocity(m, a, l_M, cos_a, F_T_tilde, self.fiber_damping,
                                                                    self.newton_iterations)
        else:
            f_L, f_PE, f_V, v_M_tilde, v_M = _fiber_velocity_from_force(m, a, l_M, cos_a, F_T_tilde)
        if self.minimum_normalized_fiber_length > 0:
            clamped = (l_state <= l_min) * (v_M <= 0.0)
            v_M, v_M_tilde, f_V = (op.where(clamped, 0.0, v_M), op.where(clamped, 0.0, v_M_tilde),
                                   op.where(clamped, 1.0, f_V))
        return _info(m, a, l_M, cos_a, l_T, v_M, v_M_tilde, f_L, f_PE, f_V, F_T_tilde, (v_M,))

    def implicit(self, m, a, l_MT, v_MT, s, v_M_tilde):
        """Implicit form (De Groote 2016) with the normalised fiber velocity given: the state
        derivative (d l_M/dt,), the force imbalance F_T~ - fiber force along the tendon (zero on
        the explicit dynamics), and F_T~."""
        (l_M,) = s
        h = pennation.fiber_width(m.optimal_fiber_length, m.pennation_angle_at_optimal)
        x = op.fmax(pennation.projected_fiber_length(l_M, h), MIN_PROJECTION * m.optimal_fiber_length)
        cos_a = x / l_M
        F_T_tilde = m.curves.tendon_force_length((l_MT - x) / m.tendon_slack_length)
        fiber = _muscle_forces(m, a, l_M, cos_a, v_M_tilde)[3] + self.fiber_damping * v_M_tilde * cos_a
        return (v_M_tilde * _velocity_unit(m, a),), F_T_tilde - fiber, F_T_tilde

    def state_from_projection(self, m, l_MT, x):
        return (_fiber_from_projection(m, x)[0],)

    def state_scales(self, l_opt):
        """Typical magnitude of each state for optimisers' scaling: l_M_opt (m)."""
        return (l_opt,)

    def state_bounds(self, m, l_opt, max_tendon_force):
        """(lo, hi) of each state for optimisers: the fiber between its minimum and 3 l_M_opt (m)."""
        return ((max(MIN_PROJECTION, self.minimum_normalized_fiber_length) * l_opt, 3.0 * l_opt),)

    def equation(self, name):
        return (f"d l_M_{name}/dt = v_M_max l_M_opt s(a) f_V^-1( (f_T(l_T~)/cos(alpha) - f_PE(l_M~)) / (a f_L(l_M~)) ),"
                f"  l_T = l_MT - l_M cos(alpha),  F_{name} = F_M0 f_T(l_T~)",
                r"\dot l_{M,%s} = v_{M,max} l_{M,opt}\, f_V^{-1}\!\left(\frac{f_T(\tilde l_T)/\cos\alpha - "
                r"f_{PE}(\tilde l_M)}{a f_L(\tilde l_M)}\right),\ l_T = l_{MT} - l_M\cos\alpha" % name)


@dataclass(frozen=True)
class TendonForce:
    """Elastic tendon with normalised tendon force as state: the course's dF/dt = f(l_MT, v_MT, a).

    dF_T~/dt = f_T'(l_T~) (v_MT - v_M / cos(alpha)) / l_T_slack.
    """

    kind = "tendon_force"
    states = ("normalized_tendon_force",)

    def compute(self, m, a, l_MT, v_MT, s):
        (F_T_tilde,) = s
        c = m.curves
        l_T_tilde = c.tendon_force_length_inverse(F_T_tilde)
        l_T = l_T_tilde * m.tendon_slack_length
        l_M, cos_a = _fiber_from_projection(m, l_MT - l_T)
        f_L, f_PE, f_V, v_M_tilde, v_M = _fiber_velocity_from_force(m, a, l_M, cos_a, F_T_tilde)
        v_T = v_MT - v_M / cos_a
        dF = c.tendon_stiffness(l_T_tilde) * v_T / m.tendon_slack_length
        return _info(m, a, l_M, cos_a, l_T, v_M, v_M_tilde, f_L, f_PE, f_V, F_T_tilde, (dF,))

    def implicit(self, m, a, l_MT, v_MT, s, v_M_tilde):
        """Implicit form (De Groote 2016) with the normalised fiber velocity given: (dF_T~/dt,),
        the force imbalance F_T~ - fiber force along the tendon, and F_T~."""
        (F_T_tilde,) = s
        c = m.curves
        l_T_tilde = c.tendon_force_length_inverse(F_T_tilde)
        l_M, cos_a = _fiber_from_projection(m, l_MT - l_T_tilde * m.tendon_slack_length)
        v_M = v_M_tilde * _velocity_unit(m, a)
        dF = c.tendon_stiffness(l_T_tilde) * (v_MT - v_M / cos_a) / m.tendon_slack_length
        return (dF,), F_T_tilde - _muscle_forces(m, a, l_M, cos_a, v_M_tilde)[3], F_T_tilde

    def state_from_projection(self, m, l_MT, x):
        return (m.curves.tendon_force_length((l_MT - x) / m.tendon_slack_length),)

    def state_scales(self, l_opt):
        """Typical magnitude of each state for optimisers' scaling: 1 (normalised)."""
        return (1.0,)

    def state_bounds(self, m, l_opt, max_tendon_force):
        """(lo, hi) of each state for optimisers: F_T~ in [0, max_tendon_force]."""
        return ((0.0, max_tendon_force),)

    def equation(self, name):
        return (f"d F_T~_{name}/dt = f_T'(l_T~) (v_MT - v_M/cos(alpha)) / l_T_slack,  "
                f"v_M = v_M_max l_M_opt f_V^-1( (F_T~/cos(alpha) - f_PE(l_M~)) / (a f_L(l_M~)) ),  F_{name} = F_M0 F_T~",
                r"\dot{\tilde F}_{T,%s} = \frac{f_T'(\tilde l_T)}{l_{T,slack}}\left(v_{MT} - "
                r"\frac{v_M}{\cos\alpha}\right),\ v_M = v_{M,max} l_{M,opt} f_V^{-1}\!\left(\frac{\tilde F_T/\cos\alpha - "
                r"f_{PE}}{a f_L}\right)" % name)


FORMULATIONS = {"rigid_tendon": RigidTendon, "fiber_length": FiberLength, "tendon_force": TendonForce}


def equilibrium_residual(m, a, l_MT, v_MT, x):
    """Static equilibrium at fiber projection x (m): tendon force minus fiber force along the tendon,
    normalised by F_M0, with the fiber taking the whole musculotendon velocity (v_T = 0).

    Zero at the equilibrium OpenSim's ``equilibrateMuscles`` finds when v_MT = 0.
    """
    l_M, cos_a = _fiber_from_projection(m, x)
    F_T_tilde = m.curves.tendon_force_length((l_MT - x) / m.tendon_slack_length)
    v_M_tilde = v_MT * cos_a / _velocity_unit(m, a)
    return F_T_tilde - _muscle_forces(m, a, l_M, cos_a, v_M_tilde)[3]


@dataclass(frozen=True)
class Muscle:
    """A Hill-type musculotendon actuator on a path.

    Parameters are literature names in SI units; ``max_contraction_velocity`` is in
    optimal fiber lengths per second, ``pennation_angle_at_optimal`` in rad.
    """

    name: str
    path: object
    max_isometric_force: float
    optimal_fiber_length: float
    tendon_slack_length: float
    max_contraction_velocity: float = 10.0
    pennation_angle_at_optimal: float = 0.0
    curves: object = field(default_factory=Thelen2003Curves)
    formulation: object = field(default_factory=FiberLength)
    activation: object = field(default_factory=FirstOrderActivation)

    #: the fields that become entries of the parameter vector p
    parameters = ("max_isometric_force", "optimal_fiber_length", "tendon_slack_length",
                  "max_contraction_velocity", "pennation_angle_at_optimal")

    def __post_init__(self):
        for name in self.parameters:      # the rules of myodyn.validate, shared with parameters= overrides
            object.__setattr__(self, name, validate.check(name, getattr(self, name), self.name))

    @property
    def states(self) -> tuple[str, ...]:
        """State names relative to /forceset/NAME, activation first."""
        return tuple(self.activation.states) + tuple(self.formulation.states)

    def compute(self, u, s, l_MT, v_MT):
        """Muscle record and the derivative of every state in :attr:`states`, in that order."""
        n_act = len(self.activation.states)
        act_states, mt_states = s[:n_act], s[n_act:]
        if n_act:
            a = self.activation.effective(act_states[0])
            da = (self.activation.rate(act_states[0], u),)
        else:
            a, da = u, ()
        info = self.formulation.compute(self, a, l_MT, v_MT, tuple(mt_states))
        return a, info, da + info.state_derivatives

    def with_values(self, **values) -> "Muscle":
        """A copy with parameters (own or the activation model's) replaced, e.g. by symbols."""
        own = {k: v for k, v in values.items() if k in {f.name for f in fields(self)}}
        act = {k: v for k, v in values.items() if k in getattr(self.activation, "parameters", ())}
        return replace(self, activation=replace(self.activation, **act) if act else self.activation, **own)

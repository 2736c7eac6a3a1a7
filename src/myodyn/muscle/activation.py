"""Activation dynamics da/dt = f(a, u): neural excitation u in [0, 1] to muscle activation a.

Each model is a small frozen dataclass that declares its state and parameters; the
equations are pure functions below, usable on floats, arrays and CasADi symbols.
"""
from __future__ import annotations

from dataclasses import dataclass

from .. import _ops as op
from .. import validate


def first_order_activation_rate(a, u, activation_time_constant, deactivation_time_constant, minimum_activation,
                                switch_smoothing=0.0):
    """Thelen (2003) / Winters (1995) first-order activation, as OpenSim's Thelen2003Muscle.

    The activation is first limited to [a_min, 1] (the state itself is not); then
    tau = tau_act (0.5 + 1.5 a) if u > a, else tau_deact / (0.5 + 1.5 a);  da/dt = (u - a) / tau.
    As in OpenSim (MuscleFirstOrderActivationDynamicModel) the excitation is used as given, so
    under u < a_min the state keeps falling below a_min while the muscle uses a_min.
    ``switch_smoothing`` b > 0 (not OpenSim's; for optimisers' continuation) blends the two rates
    with s = 0.5 + 0.5 tanh(b (u - a)): da/dt = (u - a) (s / tau_act' + (1 - s) / tau_deact'), which
    differs from the exact rule only where |u - a| ~ 1/b (the form of De Groote 2016 eq. 1-2); b may
    be a CasADi symbol (one NLP for every stage of a continuation).
    Time constants in s; returns 1/s.
    """
    a_c = op.fmin(op.fmax(a, minimum_activation), 1.0)
    c = 0.5 + 1.5 * a_c
    if op.is_symbolic(switch_smoothing) or switch_smoothing:
        s = 0.5 + 0.5 * op.tanh(switch_smoothing * (u - a_c))
        return (u - a_c) * (s / (activation_time_constant * c) + (1.0 - s) * c / deactivation_time_constant)
    tau = op.where(u > a_c, activation_time_constant * c, deactivation_time_constant / c)
    return (u - a_c) / tau


def first_order_excitation(a, adot, activation_time_constant, deactivation_time_constant, minimum_activation):
    """The excitation u for which :func:`first_order_activation_rate` (exact switch) gives da/dt = adot
    (1/s) at activation a: the rate is increasing in u and has the sign of u - a, so
    u = a + adot tau_act (0.5 + 1.5 a) if adot > 0, else a + adot tau_deact / (0.5 + 1.5 a), with a
    limited to [a_min, 1] as there. Time constants in s."""
    a_c = op.fmin(op.fmax(a, minimum_activation), 1.0)
    c = 0.5 + 1.5 * a_c
    return a_c + adot * op.where(adot > 0, activation_time_constant * c, deactivation_time_constant / c)


def smooth_activation_rate(a, u, activation_time_constant, deactivation_time_constant, smoothing):
    """De Groote et al. (2016) eq. 1-2: the two time constants blended by a tanh switch.

    f = 0.5 tanh(b (u - a));
    da/dt = [ (f + 0.5) / (tau_act (0.5 + 1.5 a)) + (0.5 + 1.5 a)(0.5 - f) / tau_deact ] (u - a).
    b (``smoothing``) sets how sharp the switch is.
    """
    f = 0.5 * op.tanh(smoothing * (u - a))
    c = 0.5 + 1.5 * a
    return ((f + 0.5) / (activation_time_constant * c) + c * (0.5 - f) / deactivation_time_constant) * (u - a)


def _check(owner, **values):
    """Each value by its rule in :mod:`myodyn.validate` (symbols pass)."""
    for field, value in values.items():
        validate.check(field, value, owner)


@dataclass(frozen=True)
class FirstOrderActivation:
    """Thelen 2003 / Winters 1995 activation (OpenSim Thelen2003Muscle and Millard2012's model).

    Defaults are the course elbow's (0.015 / 0.060 s); OpenSim's Thelen2003Muscle defaults to
    0.015 / 0.050 s and Millard2012 to 0.010 / 0.040 s (importers set them). ``switch_smoothing``
    0 is OpenSim's exact switch; b > 0 blends it (see :func:`first_order_activation_rate`), which
    the tracking collocation uses on its way to the exact rule.
    """

    activation_time_constant: float = 0.015   # s
    deactivation_time_constant: float = 0.060  # s
    minimum_activation: float = 0.01
    switch_smoothing: float = 0.0
    # OpenSim's Millard2012EquilibriumMuscle stores an activation set on it limited to [a_min, 1]
    # (Millard2012EquilibriumMuscle::setActivation clamps it); Thelen2003Muscle stores it as given
    limit_initial: bool = False

    kind = "first_order"
    states = ("activation",)
    parameters = ("activation_time_constant", "deactivation_time_constant")

    def __post_init__(self):
        _check("first_order activation", activation_time_constant=self.activation_time_constant,
               deactivation_time_constant=self.deactivation_time_constant, minimum_activation=self.minimum_activation,
               switch_smoothing=self.switch_smoothing)

    def rate(self, a, u):
        return first_order_activation_rate(a, u, self.activation_time_constant, self.deactivation_time_constant,
                                           self.minimum_activation, self.switch_smoothing)

    def excitation(self, a, adot):
        """The excitation that gives da/dt = ``adot`` (1/s) at activation ``a`` under the exact switch:
        :func:`first_order_excitation`."""
        return first_order_excitation(a, adot, self.activation_time_constant, self.deactivation_time_constant,
                                      self.minimum_activation)

    def effective(self, a):
        """The activation the muscle uses (OpenSim limits it to [a_min, 1])."""
        return op.fmin(op.fmax(a, self.minimum_activation), 1.0)

    def initial(self, u: float) -> float:
        """The activation state a simulation starts from when it starts at excitation ``u``."""
        return min(max(u, self.minimum_activation), 1.0) if self.limit_initial else u

    def equation(self, name: str) -> tuple[str, str]:
        text = (f"d a_{name}/dt = (u - a)/tau,  tau = {self.activation_time_constant:g} (0.5 + 1.5 a) if u > a "
                f"else {self.deactivation_time_constant:g}/(0.5 + 1.5 a);  a limited to [{self.minimum_activation:g}, 1]")
        latex = (r"\dot a_{%s} = \frac{u_{%s} - a_{%s}}{\tau},\quad \tau = \begin{cases} %g\,(0.5 + 1.5 a) & u > a \\ "
                 r"%g / (0.5 + 1.5 a) & u \le a \end{cases}" % (name, name, name, self.activation_time_constant,
                                                             self.deactivation_time_constant))
        return text, latex


@dataclass(frozen=True)
class SmoothActivation:
    """De Groote 2016 activation with a tanh blend (OpenSim DeGrooteFregly2016Muscle)."""

    activation_time_constant: float = 0.015   # s
    deactivation_time_constant: float = 0.060  # s
    smoothing: float = 0.1                     # b, dimensionless (paper and OpenSim default; 10 is sharper)
    minimum_activation: float = 0.0

    kind = "smooth"
    states = ("activation",)
    parameters = ("activation_time_constant", "deactivation_time_constant")

    def __post_init__(self):
        _check("smooth activation", activation_time_constant=self.activation_time_constant,
               deactivation_time_constant=self.deactivation_time_constant, smoothing=self.smoothing,
               minimum_activation=self.minimum_activation)

    def rate(self, a, u):
        return smooth_activation_rate(a, u, self.activation_time_constant, self.deactivation_time_constant,
                                      self.smoothing)

    def effective(self, a):
        return op.fmin(op.fmax(a, self.minimum_activation), 1.0) if self.minimum_activation > 0 else a

    def initial(self, u: float) -> float:
        """The activation state a simulation starts from at excitation ``u``: ``u`` itself."""
        return u

    def equation(self, name: str) -> tuple[str, str]:
        text = (f"d a_{name}/dt = [(f + 0.5)/({self.activation_time_constant:g} (0.5 + 1.5 a)) + "
                f"(0.5 + 1.5 a)(0.5 - f)/{self.deactivation_time_constant:g}] (u - a),  f = 0.5 tanh({self.smoothing:g} (u - a))")
        latex = (r"\dot a_{%s} = \left[\frac{f + 0.5}{%g\,(0.5 + 1.5a)} + \frac{(0.5 + 1.5a)(0.5 - f)}{%g}\right](u - a),"
                 r"\ f = 0.5\tanh(%g\,(u - a))" % (name, self.activation_time_constant,
                                                  self.deactivation_time_constant, self.smoothing))
        return text, latex


@dataclass(frozen=True)
class NoActivationDynamics:
    """Activation equals excitation; no state (OpenSim RigidTendonMuscle, ignore_activation_dynamics)."""

    kind = "none"
    states = ()
    parameters = ()


ACTIVATION_MODELS = {"first_order": FirstOrderActivation, "smooth": SmoothActivation, "none": NoActivationDynamics}

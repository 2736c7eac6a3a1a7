"""The SimmSpline curves of OpenSim 4.6's RigidTendonMuscle, as a curve set.

The three curves are :class:`~myodyn.muscle.curves.simm_spline.SimmSpline` objects whose
default points are those of ``RigidTendonMuscle::constructProperties`` (opensim-core
``OpenSim/Actuators/RigidTendonMuscle.cpp``, unchanged between tag 4.6 and master; author
Ajay Seth). They are the classic SIMM / Delp (1990) curves. A ``.osim`` file may replace any
of them (``<active_force_length_curve>``, ``<passive_force_length_curve>``,
``<force_velocity_curve>``); the shipped reference models (myodyn/models) do not, so they use
these defaults.

How OpenSim 4.6 RigidTendonMuscle computes its force
----------------------------------------------------
Notation: l_MT, v_MT = path length and lengthening speed (v_MT > 0 when lengthening);
F0 = max_isometric_force; l_opt = optimal_fiber_length; l_Ts = tendon_slack_length;
alpha0 = pennation_angle_at_optimal; v_max = max_contraction_velocity (in l_opt/s, default 10).
There are **no states**: no activation dynamics and no fiber-length state.

1. Activation a = the actuator's control u (the "excitation"), used as is: it is *not*
   clamped to [0, 1] nor to [min_control, max_control] (OpenSim adds controller outputs to the
   default controls and the muscle reads the sum). ``setActivation(s, a)`` just sets the
   control.
2. Lengths. The tendon is rigid: l_T = l_Ts, l_T_tilde = 1, tendon strain 0.
   l_MT_fiber = max(0, l_MT - l_Ts) (fiber length projected on the tendon, clamped at 0).
   Width w = l_opt sin(alpha0) (computed when the model is connected).
   If w > SimTK::SqrtEps (1.49e-8): l_M = sqrt(l_MT_fiber^2 + w^2), cos(alpha) = l_MT_fiber / l_M;
   else (no pennation): l_M = l_MT_fiber, cos(alpha) = 1. alpha = acos(cos(alpha)); there is no
   maximum pennation angle. l_M_tilde = l_M / l_opt.
3. Force-length multipliers: f_AL = active_force_length_curve(l_M_tilde), **not clamped**
   (the spline is > 0 on its data range [-5.31, 9.90], down to 0.00733 at the far end, and
   extrapolates linearly beyond it; note f_AL(1) = 0.998869, its maximum is 0.999192 near
   l_M_tilde = 1.009); f_PE = clamp(passive_force_length_curve(l_M_tilde), 0, 10)
   (``SimTK::clamp(0, f, 10)``; the raw spline is slightly negative below optimal length,
   -2.8e-4 at l_M_tilde = 0, and overshoots to 2.0105 near 3.3).
   A slack muscle (l_MT < l_Ts) has l_M = 0 and still produces active force, f_AL(0) = 0.0919.
4. Velocity: the "fiber velocity" is the **path lengthening speed**, v_M = v_MT, not
   v_MT cos(alpha) (identical without pennation). Normalised fiber velocity
   v_M_tilde = v_MT / (l_opt * v_max), positive when lengthening, no activation-dependent
   v_max. f_V = force_velocity_curve(v_M_tilde), not clamped (data range [-1.001, 1];
   f_V(-1) = 0, f_V(0) = 1, f_V(1) = 1.774455; beyond the ends the spline is linear with the
   end slopes -0.0069 (below -1.001, so f_V slowly *rises* again for faster shortening) and
   +0.0248 (above 1)).
5. Forces: active fiber force F0 a f_AL f_V; passive fiber force F0 f_PE;
   fiber force F_M = F0 (a f_AL f_V + f_PE); tendon force = actuation = F_M cos(alpha);
   normalised tendon force (a f_AL f_V + f_PE) cos(alpha). The generalized force is the
   tendon force times the path's moment arm. Powers: fiber active/passive power
   -F_active v_M, -F_passive v_M, tendon power 0; all potential energies 0.
   ``computeInitialFiberEquilibrium`` does nothing.

So this curve set returns f_PE already clamped to [0, 10] (as the muscle uses it); the raw
spline is ``passive_force_length_curve.value``. f_AL and f_V are the splines' values.
The force-velocity argument here is v_M_tilde = fiber velocity / (v_max l_opt), the same
normalisation and sign as the other curve sets; for RigidTendonMuscle the fiber velocity
is v_MT (step 4).

>>> curves = SimmSplineCurves()
>>> float(curves.force_velocity(0.0)), float(curves.force_velocity(-1.0))
(1.0, 0.0)
>>> round(float(curves.force_velocity_inverse(curves.force_velocity(0.3))), 12)
0.3
"""
from __future__ import annotations

from dataclasses import dataclass

from ... import _ops as op
from ...errors import ModelError
from .simm_spline import SimmSpline

# RigidTendonMuscle::constructProperties (OpenSim 4.6), copied point for point.
ACTIVE_FORCE_LENGTH_X = (
    -5.30769200, -4.30769200, -1.92307700, -0.88461500, -0.26923100, 0.23076900, 0.46153800,
    0.52725000, 0.62875000, 0.71875000, 0.86125000, 1.04500000, 1.21750000, 1.43875000,
    1.50000000, 1.61538500, 2.00000000, 2.96153800, 3.69230800, 5.46153800, 9.90190200)
ACTIVE_FORCE_LENGTH_Y = (
    0.01218800, 0.02189900, 0.03646600, 0.05249300, 0.07531200, 0.11415800, 0.15785900,
    0.22666700, 0.63666700, 0.85666700, 0.95000000, 0.99333300, 0.77000000, 0.24666700,
    0.19382100, 0.13325200, 0.07268300, 0.04441700, 0.03634100, 0.02189900, 0.00733200)
PASSIVE_FORCE_LENGTH_X = (
    -5.00000000, 0.99800000, 0.99900000, 1.00000000, 1.10000000, 1.20000000, 1.30000000,
    1.40000000, 1.50000000, 1.60000000, 1.60100000, 1.60200000, 5.00000000)
PASSIVE_FORCE_LENGTH_Y = (
    0.00000000, 0.00000000, 0.00000000, 0.00000000, 0.03500000, 0.12000000, 0.26000000,
    0.55000000, 1.17000000, 2.00000000, 2.00000000, 2.00000000, 2.00000000)
FORCE_VELOCITY_X = (
    -1.001, -1.00, -0.95, -0.90, -0.85, -0.80, -0.75, -0.70, -0.65, -0.60, -0.55, -0.50, -0.45,
    -0.40, -0.35, -0.30, -0.25, -0.20, -0.15, -0.10, -0.05, 0.00, 0.05, 0.10, 0.15, 0.20, 0.25,
    0.30, 0.35, 0.40, 0.45, 0.50, 0.55, 0.60, 0.65, 0.70, 0.75, 0.80, 0.85, 0.90, 0.95, 1.00)
FORCE_VELOCITY_Y = (
    0.000000, 0.000000, 0.010417, 0.021739, 0.034091, 0.047619, 0.062500, 0.078947, 0.097222,
    0.117647, 0.140625, 0.166667, 0.196429, 0.230769, 0.270833, 0.318182, 0.375000, 0.444444,
    0.531250, 0.642857, 0.791667, 1.000000, 1.482014, 1.601571, 1.655791, 1.686739, 1.706751,
    1.720753, 1.731099, 1.739055, 1.745365, 1.750490, 1.754736, 1.758312, 1.761364, 1.763999,
    1.766298, 1.768321, 1.770115, 1.771717, 1.773155, 1.774455)

# RigidTendonMuscle::calcMuscleLengthInfo: SimTK::clamp(0, f_PE, 10)
PASSIVE_FORCE_MIN = 0.0
PASSIVE_FORCE_MAX = 10.0

DEFAULT_ACTIVE_FORCE_LENGTH = SimmSpline(ACTIVE_FORCE_LENGTH_X, ACTIVE_FORCE_LENGTH_Y)
DEFAULT_PASSIVE_FORCE_LENGTH = SimmSpline(PASSIVE_FORCE_LENGTH_X, PASSIVE_FORCE_LENGTH_Y)
DEFAULT_FORCE_VELOCITY = SimmSpline(FORCE_VELOCITY_X, FORCE_VELOCITY_Y)


@dataclass(frozen=True)
class SimmSplineCurves:
    """RigidTendonMuscle's curve set: three SimmSplines (defaults: OpenSim 4.6's points).

    active_force_length_curve: f_AL(l_M_tilde), dimensionless.
    passive_force_length_curve: raw f_PE(l_M_tilde); the set clamps it to [0, 10] as OpenSim.
    force_velocity_curve: f_V(v_M_tilde), v_M_tilde = fiber velocity / (v_max l_opt),
        negative when shortening.

    For rigid tendons only: the tendon methods raise :class:`~myodyn.errors.ModelError`.
    """

    active_force_length_curve: SimmSpline = DEFAULT_ACTIVE_FORCE_LENGTH
    passive_force_length_curve: SimmSpline = DEFAULT_PASSIVE_FORCE_LENGTH
    force_velocity_curve: SimmSpline = DEFAULT_FORCE_VELOCITY

    name = "simm_spline"

    def __post_init__(self):
        for field in ("active_force_length_curve", "passive_force_length_curve", "force_velocity_curve"):
            value = getattr(self, field)
            if not isinstance(value, SimmSpline):
                raise ModelError(f"simm_spline curves: {field} must be a SimmSpline, got {type(value).__name__}")

    def active_force_length(self, l_M_tilde):
        """f_AL = active_force_length_curve(l_M_tilde), not clamped (as OpenSim)."""
        return self.active_force_length_curve.value(l_M_tilde)

    def passive_force_length(self, l_M_tilde):
        """f_PE = clamp(passive_force_length_curve(l_M_tilde), 0, 10), as RigidTendonMuscle."""
        raw = self.passive_force_length_curve.value(l_M_tilde)
        return op.fmin(op.fmax(raw, PASSIVE_FORCE_MIN), PASSIVE_FORCE_MAX)

    def force_velocity(self, v_M_tilde):
        """f_V = force_velocity_curve(v_M_tilde), not clamped (as OpenSim)."""
        return self.force_velocity_curve.value(v_M_tilde)

    def force_velocity_inverse(self, f_v):
        """v_M_tilde with f_V(v_M_tilde) = f_v on the increasing part of the curve.

        The default curve is increasing from its second knot (v = -1, f_V = 0) on; between
        -1.001 and -1 it dips to -1.7e-6 and below -1.001 it rises again, so the inverse is
        taken on [-1, inf): exact linear inverse for f_v >= f_V(1) = 1.774455, a safeguarded
        Newton solve of the cubic piece in between, and the tangent line at v = -1
        (slope 0.00689) for f_v < 0. See :meth:`SimmSpline.inverse`. A rigid tendon does not
        need it; elastic-tendon formulations would.
        """
        return self.force_velocity_curve.inverse(f_v)

    def _no_tendon(self, method):
        raise ModelError(f"simm_spline curves: {method} is not defined: the simm_spline set "
                         "(OpenSim RigidTendonMuscle) is for rigid tendons only (l_T = l_Ts, no "
                         "tendon force-length curve); use a rigid-tendon formulation")

    def tendon_force_length(self, l_T_tilde):
        self._no_tendon("tendon_force_length")

    def tendon_force_length_inverse(self, f_T):
        self._no_tendon("tendon_force_length_inverse")

    def tendon_stiffness(self, l_T_tilde):
        self._no_tendon("tendon_stiffness")

    def velocity_scale(self, activation):
        """RigidTendonMuscle: maximum contraction velocity does not depend on activation."""
        return 1.0

"""Thelen (2003) muscle and tendon curves, in the form OpenSim's Thelen2003Muscle uses.

Thelen DG (2003) Adjustment of muscle mechanics model parameters to simulate dynamic
contractions in older adults. J Biomech Eng 125:70-77.

Notation (all normalised, dimensionless):
``l_M_tilde`` fiber length / optimal fiber length; ``v_M_tilde`` fiber velocity /
(v_max * optimal fiber length), negative when shortening; ``l_T_tilde`` tendon length /
tendon slack length; ``f`` force / max isometric force.

Every function works on floats, numpy arrays and CasADi symbols.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ... import _ops as op

# Thelen 2003 defaults (OpenSim Thelen2003Muscle property defaults)
KSHAPE_ACTIVE = 0.45      # gamma, width of the Gaussian active force-length curve
KSHAPE_PASSIVE = 5.0      # k_PE, exponential shape factor of the passive curve
FMAX_MUSCLE_STRAIN = 0.6  # e0_M, passive fiber strain at one normalised force
FMAX_TENDON_STRAIN = 0.04 # e0_T, tendon strain at one normalised force
AF = 0.25                 # A_f, force-velocity shape factor
FLEN = 1.4                # maximum normalised lengthening force
# Tendon toe region (Thelen 2003 eq. 5, OpenSim's constants)
K_TOE = 3.0
F_TOE = 0.33
# Linear extrapolation of the inverse force-velocity curve above this fraction of FLEN
# (the hyperbola is singular at f_v = FLEN)
FV_LINEAR_ABOVE = 0.95


def active_force_length(l_M_tilde, kshape_active=KSHAPE_ACTIVE):
    """f_L = exp(-(l - 1)^2 / gamma)  (Thelen 2003 eq. 2)."""
    return op.exp(-((l_M_tilde - 1.0) ** 2) / kshape_active)


def passive_force_length(l_M_tilde, kshape_passive=KSHAPE_PASSIVE, fmax_muscle_strain=FMAX_MUSCLE_STRAIN):
    """f_PE = (exp(k_PE (l - 1)/e0_M) - 1) / (exp(k_PE) - 1) for l > 1, else 0 (Thelen 2003 eq. 3)."""
    f = (op.exp(kshape_passive * (l_M_tilde - 1.0) / fmax_muscle_strain) - 1.0) / (math.exp(kshape_passive) - 1.0)
    return op.where(l_M_tilde > 1.0, f, 0.0)


def _toe_strain(fmax_tendon_strain):
    """Strain at the end of the exponential toe region: f and its slope continuous there."""
    e3 = math.exp(K_TOE)
    return 99.0 * fmax_tendon_strain * e3 / (166.0 * e3 - 67.0)


def _linear_stiffness(fmax_tendon_strain):
    return (1.0 - F_TOE) / (fmax_tendon_strain - _toe_strain(fmax_tendon_strain))


def tendon_force_length(l_T_tilde, fmax_tendon_strain=FMAX_TENDON_STRAIN):
    """Tendon force f_T(strain), strain = l_T_tilde - 1: 0 when slack, exponential toe up to
    strain e_toe (f = F_toe), linear above with f_T(e0_T) = 1 (Thelen 2003 eq. 5)."""
    strain = l_T_tilde - 1.0
    e_toe = _toe_strain(fmax_tendon_strain)
    k_lin = _linear_stiffness(fmax_tendon_strain)
    toe = F_TOE / (math.exp(K_TOE) - 1.0) * (op.exp(K_TOE * strain / e_toe) - 1.0)
    lin = k_lin * (strain - e_toe) + F_TOE
    return op.where(strain > e_toe, lin, op.where(strain > 0.0, toe, 0.0))


def tendon_stiffness(l_T_tilde, fmax_tendon_strain=FMAX_TENDON_STRAIN):
    """d f_T / d l_T_tilde. At zero strain the toe region's slope is used, so it is never 0."""
    strain = l_T_tilde - 1.0
    e_toe = _toe_strain(fmax_tendon_strain)
    k_lin = _linear_stiffness(fmax_tendon_strain)
    toe = F_TOE / (math.exp(K_TOE) - 1.0) * K_TOE / e_toe * op.exp(K_TOE * op.fmax(strain, 0.0) / e_toe)
    return op.where(strain > e_toe, k_lin, toe)


def tendon_force_length_inverse(f_T, fmax_tendon_strain=FMAX_TENDON_STRAIN):
    """l_T_tilde for a normalised tendon force (slack length for f_T <= 0)."""
    e_toe = _toe_strain(fmax_tendon_strain)
    k_lin = _linear_stiffness(fmax_tendon_strain)
    f_pos = op.fmax(f_T, 0.0)
    toe = e_toe / K_TOE * op.log(1.0 + f_pos * (math.exp(K_TOE) - 1.0) / F_TOE)
    lin = e_toe + (f_T - F_TOE) / k_lin
    return 1.0 + op.where(f_T > F_TOE, lin, toe)


def _fv_lengthening_k(af):
    return 2.0 + 2.0 / af


def force_velocity_inverse(f_v, af=AF, flen=FLEN):
    """Normalised fiber velocity for a force-velocity multiplier f_v (Thelen 2003 eq. 6-7).

    Shortening (f_v <= 1): v = (f_v - 1) / (1 + f_v / A_f).
    Lengthening (f_v > 1): v = (f_v - 1)(F_len - 1) / ((2 + 2/A_f)(F_len - f_v)).
    The hyperbolas are continued by straight lines (same value and slope) for f_v < 0 and
    for f_v > 0.95 F_len, where the lengthening branch is singular, as OpenSim does.
    """
    k = _fv_lengthening_k(af)
    f_hi = FV_LINEAR_ABOVE * flen
    v_hi = (f_hi - 1.0) * (flen - 1.0) / (k * (flen - f_hi))
    dv_hi = (flen - 1.0) ** 2 / (k * (flen - f_hi) ** 2)
    v0, dv0 = -1.0, 1.0 + 1.0 / af          # value and slope of the shortening branch at f_v = 0
    f_short = op.fmax(f_v, 0.0)
    shortening = (f_short - 1.0) / (1.0 + f_short / af)
    f_len = op.fmin(op.fmax(f_v, 1.0), f_hi)
    lengthening = (f_len - 1.0) * (flen - 1.0) / (k * (flen - f_len))
    return op.where(
        f_v < 0.0, v0 + dv0 * f_v,
        op.where(f_v <= 1.0, shortening,
                 op.where(f_v <= f_hi, lengthening, v_hi + dv_hi * (f_v - f_hi))))


def force_velocity(v_M_tilde, af=AF, flen=FLEN, smoothing=0.0):
    """Force-velocity multiplier f_V(v): the exact inverse of :func:`force_velocity_inverse`.

    Its slope jumps at v = 0 (1 + 1/A_f shortening, 2 + 2/A_f lengthening). ``smoothing`` b > 0
    (not OpenSim's; for optimisers' continuation) blends the two hyperbolas on [-1, v_hi] with
    w = 0.5 + 0.5 tanh(b v), each continued a little past v = 0; exact as b grows."""
    k = _fv_lengthening_k(af)
    f_hi = FV_LINEAR_ABOVE * flen
    v_hi = (f_hi - 1.0) * (flen - 1.0) / (k * (flen - f_hi))
    dv_hi = (flen - 1.0) ** 2 / (k * (flen - f_hi) ** 2)
    # past v = 0 each branch runs to half the distance to its pole (A_f shortening, -(F_len - 1)/k lengthening)
    blend = op.is_symbolic(smoothing) or smoothing != 0          # b may be a CasADi symbol
    over_s, over_l = (0.5 * af, 0.5 * (flen - 1.0) / k) if blend else (0.0, 0.0)
    v_s = op.fmin(op.fmax(v_M_tilde, -1.0), over_s)
    shortening = (1.0 + v_s) / (1.0 - v_s / af)
    v_l = op.fmin(op.fmax(v_M_tilde, -over_l), v_hi)
    lengthening = (flen - 1.0 + v_l * k * flen) / (flen - 1.0 + v_l * k)
    if blend:
        w = 0.5 + 0.5 * op.tanh(smoothing * v_M_tilde)
        middle = (1.0 - w) * shortening + w * lengthening
    else:
        middle = op.where(v_M_tilde <= 0.0, shortening, lengthening)
    return op.where(v_M_tilde < -1.0, (v_M_tilde + 1.0) / (1.0 + 1.0 / af),
                    op.where(v_M_tilde <= v_hi, middle, f_hi + (v_M_tilde - v_hi) / dv_hi))


@dataclass(frozen=True)
class Thelen2003Curves:
    """The Thelen 2003 curve set with its parameters (defaults: OpenSim Thelen2003Muscle)."""

    kshape_active: float = KSHAPE_ACTIVE
    kshape_passive: float = KSHAPE_PASSIVE
    fmax_muscle_strain: float = FMAX_MUSCLE_STRAIN
    fmax_tendon_strain: float = FMAX_TENDON_STRAIN
    af: float = AF
    flen: float = FLEN
    #: 0: Thelen's curve; b > 0 smooths the force-velocity kink at v = 0 (:func:`force_velocity`)
    fv_smoothing: float = 0.0

    name = "thelen2003"

    def __post_init__(self):
        # flen > 1/0.95: the eccentric linear extension must start above f_V = 1 (OpenSim's rule too)
        for field, lo in (("kshape_active", 0.0), ("kshape_passive", 0.0), ("fmax_muscle_strain", 0.0),
                          ("fmax_tendon_strain", 0.0), ("af", 0.0), ("flen", 1.0 / FV_LINEAR_ABOVE)):
            value = getattr(self, field)
            if not value > lo:
                from ...errors import ModelError
                raise ModelError(f"thelen2003 curves: {field} must be > {lo}, got {value}")
        if isinstance(self.fv_smoothing, (int, float)) and not self.fv_smoothing >= 0:
            from ...errors import ModelError
            raise ModelError(f"thelen2003 curves: fv_smoothing must be >= 0, got {self.fv_smoothing}")

    def active_force_length(self, l):
        return active_force_length(l, self.kshape_active)

    def passive_force_length(self, l):
        return passive_force_length(l, self.kshape_passive, self.fmax_muscle_strain)

    def force_velocity(self, v):
        return force_velocity(v, self.af, self.flen, self.fv_smoothing)

    def force_velocity_inverse(self, f_v):
        return force_velocity_inverse(f_v, self.af, self.flen)

    def tendon_force_length(self, l_T):
        return tendon_force_length(l_T, self.fmax_tendon_strain)

    def tendon_force_length_inverse(self, f_T):
        return tendon_force_length_inverse(f_T, self.fmax_tendon_strain)

    def tendon_stiffness(self, l_T):
        return tendon_stiffness(l_T, self.fmax_tendon_strain)

    def velocity_scale(self, activation):
        """Thelen 2003 eq. 6: maximum shortening velocity scales with (0.25 + 0.75 a)."""
        return 0.25 + 0.75 * activation

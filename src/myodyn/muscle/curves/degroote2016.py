"""De Groote et al. (2016) muscle and tendon curves, with OpenSim's re-solved constants.

De Groote F, Kinney AL, Rao AV, Fregly BJ (2016) Evaluation of direct collocation optimal
control problem formulations for solving the muscle redundancy problem. Ann Biomed Eng
44:2922-2936.

Two sets of numbers exist. This module uses **OpenSim's** (DeGrooteFregly2016Muscle):
the force-velocity constants are re-solved so that f_V(-1) = 0 and f_V(0) = 1 exactly, and
the tendon curve is shifted so that f_T(1) = 0 (no force at slack length); the passive curve
is shifted so that f_PE(l_min = 0.2) = 0 and f_PE(1 + e0) = 1.

Notation as in :mod:`myodyn.muscle.curves.thelen2003`. Works on floats, arrays and CasADi symbols.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ... import _ops as op

# Active force-length: sum of three Gaussians b1 exp(-0.5 (l - b2)^2 / (b3 + b4 l)^2), OpenSim's
# refit of the paper's rounded values (0.815, 1.055, 0.162, 0.063; 0.433, 0.717, -0.030, 0.200; 0.1, 1, 0.354, 0)
B11, B21, B31, B41 = 0.8150671134243542, 1.055033428970575, 0.162384573599574, 0.063303448465465
B12, B22, B32, B42 = 0.433004984392647, 0.716775413397760, -0.029947116970696, 0.200356847296188
B13, B23, B33, B43 = 0.1, 1.0, 0.353553390593274, 0.0      # b33 = 0.5 sqrt(0.5)
# Passive force-length
K_PE = 4.0
PASSIVE_FIBER_STRAIN = 0.6   # e0: strain at one normalised passive force
MIN_NORM_FIBER_LENGTH = 0.2  # passive curve is zero here
# Force-velocity (OpenSim's re-solved constants)
D2, D3 = -8.149, -0.374                      # the paper's
D1 = 1.0 / (math.asinh(D3) - math.asinh(D3 - D2))   # -0.3211346127989808: f_V(-1) = 0
D4 = 1.0 - D1 * math.asinh(D3)                      # 0.8825327733249912: f_V(0) = 1
# Tendon: f_T = c1 exp(kT (l_T - c2)) - c3
C1, C2, C3 = 0.2, 1.0, 0.2
TENDON_STRAIN_AT_ONE = 0.049


def _gaussian(l, b1, b2, b3, b4):
    return b1 * op.exp(-0.5 * (l - b2) ** 2 / (b3 + b4 * l) ** 2)


def active_force_length(l_M_tilde):
    """Sum of three Gaussians (De Groote 2016 eq. A.2), OpenSim's refitted b constants: f_L(1) = 1."""
    return (_gaussian(l_M_tilde, B11, B21, B31, B41) + _gaussian(l_M_tilde, B12, B22, B32, B42)
            + _gaussian(l_M_tilde, B13, B23, B33, B43))


def passive_force_length(l_M_tilde, strain_at_one=PASSIVE_FIBER_STRAIN):
    """f_PE = (exp(k_PE (l - 1)/e0) - offset) / (exp(k_PE) - offset), offset = exp(k_PE (0.2 - 1)/e0)."""
    offset = math.exp(K_PE * (MIN_NORM_FIBER_LENGTH - 1.0) / strain_at_one)
    return (op.exp(K_PE * (l_M_tilde - 1.0) / strain_at_one) - offset) / (math.exp(K_PE) - offset)


def force_velocity(v_M_tilde):
    """f_V = d1 log(d2 v + d3 + sqrt((d2 v + d3)^2 + 1)) + d4 = d1 asinh(d2 v + d3) + d4."""
    return D1 * op.asinh(D2 * v_M_tilde + D3) + D4


def force_velocity_inverse(f_v):
    """v = (sinh((f_v - d4)/d1) - d3) / d2, the exact inverse of :func:`force_velocity`."""
    return (op.sinh((f_v - D4) / D1) - D3) / D2


def tendon_shape(strain_at_one=TENDON_STRAIN_AT_ONE):
    """k_T such that f_T(1 + strain_at_one) = 1: k_T = ln((1 + c3)/c1) / strain_at_one."""
    return math.log((1.0 + C3) / C1) / (1.0 + strain_at_one - C2)


def tendon_force_length(l_T_tilde, strain_at_one=TENDON_STRAIN_AT_ONE):
    """f_T = c1 exp(k_T (l_T - c2)) - c3 (De Groote 2016 eq. A.1, shifted so f_T(1) = 0)."""
    return C1 * op.exp(tendon_shape(strain_at_one) * (l_T_tilde - C2)) - C3


def tendon_stiffness(l_T_tilde, strain_at_one=TENDON_STRAIN_AT_ONE):
    """d f_T / d l_T_tilde = c1 k_T exp(k_T (l_T - c2))."""
    k_T = tendon_shape(strain_at_one)
    return C1 * k_T * op.exp(k_T * (l_T_tilde - C2))


def tendon_force_length_inverse(f_T, strain_at_one=TENDON_STRAIN_AT_ONE):
    """l_T_tilde = ln((f_T + c3)/c1) / k_T + c2."""
    return op.log((f_T + C3) / C1) / tendon_shape(strain_at_one) + C2


@dataclass(frozen=True)
class DeGroote2016Curves:
    """The De Groote-Fregly 2016 curve set (OpenSim DeGrooteFregly2016Muscle constants)."""

    passive_fiber_strain_at_one_norm_force: float = PASSIVE_FIBER_STRAIN
    tendon_strain_at_one_norm_force: float = TENDON_STRAIN_AT_ONE

    name = "degroote2016"

    def __post_init__(self):
        for field in ("passive_fiber_strain_at_one_norm_force", "tendon_strain_at_one_norm_force"):
            value = getattr(self, field)
            if not value > 0.0:
                from ...errors import ModelError
                raise ModelError(f"degroote2016 curves: {field} must be > 0, got {value}")

    def active_force_length(self, l):
        return active_force_length(l)

    def passive_force_length(self, l):
        return passive_force_length(l, self.passive_fiber_strain_at_one_norm_force)

    def force_velocity(self, v):
        return force_velocity(v)

    def force_velocity_inverse(self, f_v):
        return force_velocity_inverse(f_v)

    def tendon_force_length(self, l_T):
        return tendon_force_length(l_T, self.tendon_strain_at_one_norm_force)

    def tendon_force_length_inverse(self, f_T):
        return tendon_force_length_inverse(f_T, self.tendon_strain_at_one_norm_force)

    def tendon_stiffness(self, l_T):
        return tendon_stiffness(l_T, self.tendon_strain_at_one_norm_force)

    def velocity_scale(self, activation):
        """De Groote 2016: maximum contraction velocity does not depend on activation."""
        return 1.0

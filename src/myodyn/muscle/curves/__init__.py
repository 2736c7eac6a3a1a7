"""Muscle and tendon curve sets. Each set has the same methods (see :class:`CurveSet`)."""
from __future__ import annotations

from typing import Protocol

from .degroote2016 import DeGroote2016Curves
from .millard2012 import Millard2012Curves
from .thelen2003 import Thelen2003Curves


class CurveSet(Protocol):
    """Normalised curves of one Hill-type model (arguments and results dimensionless)."""

    name: str

    def active_force_length(self, l_M_tilde): ...
    def passive_force_length(self, l_M_tilde): ...
    def force_velocity(self, v_M_tilde): ...
    def force_velocity_inverse(self, f_v): ...
    def tendon_force_length(self, l_T_tilde): ...
    def tendon_force_length_inverse(self, f_T): ...
    def tendon_stiffness(self, l_T_tilde): ...
    def velocity_scale(self, activation): ...


CURVE_SETS = {"thelen2003": Thelen2003Curves, "degroote2016": DeGroote2016Curves, "millard2012": Millard2012Curves}

__all__ = ["CurveSet", "CURVE_SETS", "Thelen2003Curves", "DeGroote2016Curves", "Millard2012Curves"]

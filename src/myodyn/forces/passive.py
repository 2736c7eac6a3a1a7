"""Passive joint moments M_p(q, q'): joint-limit springs with damping, linear springs.

All in SI: angles rad, stiffness N m/rad, damping N m s/rad, moments N m. (OpenSim's
CoordinateLimitForce file properties are per degree; the importer converts them. The
formula is unit-invariant: K_deg (q_deg - limit_deg) = K_rad (q_rad - limit_rad).)
"""
from __future__ import annotations

from dataclasses import dataclass

from .. import _ops as op
from ..errors import ModelError


def smooth_step(x, x0, x1, y0=0.0, y1=1.0):
    """y0 below x0, y1 above x1, and between them the quintic y0 + (y1 - y0) s^3 (10 - 15 s + 6 s^2),
    s = (x - x0)/(x1 - x0): C2-continuous (SimTK::Function::Step, used by CoordinateLimitForce)."""
    s = op.fmin(op.fmax((x - x0) / (x1 - x0), 0.0), 1.0)
    return y0 + (y1 - y0) * s ** 3 * (10.0 - 15.0 * s + 6.0 * s ** 2)


@dataclass(frozen=True)
class CoordinateLimitForce:
    """Joint-limit springs: stiffness rises from 0 to its full value over ``transition`` beyond
    each limit; damping acts only in the limit zones (OpenSim CoordinateLimitForce).

        k_up(q) = K_up step(q; q_up, q_up + w),  k_lo(q) = K_lo step(q; q_lo, q_lo - w)
        M = -k_up(q) (q - q_up) - k_lo(q) (q - q_lo) - c q' (step_up + step_lo)
    """

    name: str
    coordinate: str
    upper_stiffness: float   # N m/rad
    upper_limit: float       # rad
    lower_stiffness: float   # N m/rad
    lower_limit: float       # rad
    damping: float           # N m s/rad
    transition: float        # rad

    def __post_init__(self):
        for f in ("upper_stiffness", "lower_stiffness", "damping"):
            if not getattr(self, f) >= 0:
                raise ModelError(f"{self.name}: {f} must be >= 0, got {getattr(self, f)}")
        if not self.transition > 0:
            raise ModelError(f"{self.name}: transition must be > 0 rad, got {self.transition}")
        if not self.lower_limit < self.upper_limit:
            raise ModelError(f"{self.name}: lower_limit ({self.lower_limit}) must be < upper_limit ({self.upper_limit})")

    def moment(self, q, qd):
        """Generalised force on the coordinate, N m."""
        up = smooth_step(q, self.upper_limit, self.upper_limit + self.transition)
        lo = smooth_step(q, self.lower_limit - self.transition, self.lower_limit, 1.0, 0.0)
        return (-self.upper_stiffness * up * (q - self.upper_limit)
                - self.lower_stiffness * lo * (q - self.lower_limit)
                - self.damping * qd * (up + lo))

    def equation(self):
        return (f"M_p = -K_up s_up(q)(q - {self.upper_limit:.4g}) - K_lo s_lo(q)(q - {self.lower_limit:.4g}) "
                f"- c q' (s_up + s_lo),  K_up = {self.upper_stiffness:.4g}, K_lo = {self.lower_stiffness:.4g} N m/rad, "
                f"c = {self.damping:.4g} N m s/rad, quintic steps over {self.transition:.4g} rad",
                r"M_p = -K_{up} s_{up}(q)(q - q_{up}) - K_{lo} s_{lo}(q)(q - q_{lo}) - c\,\dot q\,(s_{up} + s_{lo})")


@dataclass(frozen=True)
class SpringGeneralizedForce:
    """Linear spring and damper on a coordinate: M = -k (q - q_rest) - c q' (OpenSim SpringGeneralizedForce)."""

    name: str
    coordinate: str
    stiffness: float = 0.0   # N m/rad
    rest_length: float = 0.0  # rad
    viscosity: float = 0.0   # N m s/rad

    def __post_init__(self):
        for f in ("stiffness", "viscosity"):
            if not getattr(self, f) >= 0:
                raise ModelError(f"{self.name}: {f} must be >= 0, got {getattr(self, f)}")

    def moment(self, q, qd):
        return -self.stiffness * (q - self.rest_length) - self.viscosity * qd

    def equation(self):
        return (f"M_p = -{self.stiffness:.4g} (q - {self.rest_length:.4g}) - {self.viscosity:.4g} q'",
                r"M_p = -k(q - q_0) - c\,\dot q")

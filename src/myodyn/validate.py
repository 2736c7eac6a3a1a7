"""Checks of the numbers that enter a model or a solver: one rule per quantity, shared by every
entry point (model files, .osim import, Python constructors, ``parameters=`` overrides, initial
values, study modifiers).

Each rule is an interval of allowed values in SI units (:data:`RULES`); :func:`check` raises the
caller's error class with a message naming where the value came from, the quantity, the rule and
the value ("flexor: max_isometric_force must be > 0, got -380 N"). Values that are not plain
numbers (CasADi symbols, when a model is rebuilt over symbolic parameters) are passed through.
Doubtful but usable values (an initial angle outside the coordinate's range, a muscle that can
never produce force) give a :class:`MyodynWarning`; ``warnings.simplefilter("error", MyodynWarning)``
(the command line's ``--strict``) makes them errors.
"""
from __future__ import annotations

import math
import numbers
import warnings
from dataclasses import dataclass

import numpy as np

from .errors import ModelError


class MyodynWarning(UserWarning):
    """A value myodyn accepts but doubts (outside a range, or without effect); the message says why."""


@dataclass(frozen=True)
class Rule:
    """Allowed values: ``lo`` .. ``hi`` (each end included or not), in ``unit`` (SI)."""

    lo: float = -math.inf
    hi: float = math.inf
    lo_closed: bool = True
    hi_closed: bool = False
    unit: str = ""

    def allows(self, values) -> np.ndarray:
        v = np.asarray(values, dtype=float)
        with np.errstate(invalid="ignore"):
            lo = (v >= self.lo) if self.lo_closed else (v > self.lo)
            hi = (v <= self.hi) if self.hi_closed else (v < self.hi)
        return np.isfinite(v) & lo & hi

    def text(self) -> str:
        """The rule in words: "> 0", ">= 0", "in [0, 1]", "in [0, pi/2)", "finite"."""
        if self.hi == math.inf:
            if self.lo == -math.inf:
                return "finite"
            return f"{'>=' if self.lo_closed else '>'} {self.lo:g}"
        hi = "pi/2" if self.hi == math.pi / 2 else f"{self.hi:g}"
        return f"in {'[' if self.lo_closed else '('}{self.lo:g}, {hi}{']' if self.hi_closed else ')'}"


_POS = dict(lo=0.0, lo_closed=False)
_NONNEG = dict(lo=0.0, lo_closed=True)
#: the rule of each quantity, by its name (the last element of a parameter or state path)
RULES = {
    # muscles (Zajac 1989; OpenSim's Muscle properties)
    "max_isometric_force": Rule(**_POS, unit="N"),
    "optimal_fiber_length": Rule(**_POS, unit="m"),
    "tendon_slack_length": Rule(**_POS, unit="m"),
    "max_contraction_velocity": Rule(**_POS, unit="l_M_opt/s"),
    "pennation_angle_at_optimal": Rule(0.0, math.pi / 2, True, False, "rad"),
    # activation dynamics
    "activation_time_constant": Rule(**_POS, unit="s"),
    "deactivation_time_constant": Rule(**_POS, unit="s"),
    "minimum_activation": Rule(0.0, 1.0, True, False),
    "smoothing": Rule(**_POS), "switch_smoothing": Rule(**_NONNEG),
    # passive forces (CoordinateLimitForce, SpringGeneralizedForce)
    "upper_stiffness": Rule(**_NONNEG), "lower_stiffness": Rule(**_NONNEG), "damping": Rule(**_NONNEG),
    "transition": Rule(**_POS, unit="rad"), "stiffness": Rule(**_NONNEG), "viscosity": Rule(**_NONNEG),
    # bodies
    "mass": Rule(**_POS, unit="kg"),
    # states (initial values)
    "activation": Rule(0.0, 1.0, True, True),
    "fiber_length": Rule(**_POS, unit="m"),
    "normalized_tendon_force": Rule(**_NONNEG),
    "value": Rule(unit="rad"),
    "speed": Rule(unit="rad/s"),
    # study tasks
    "excitation_delay": Rule(**_NONNEG, unit="s"),
}


def rule(name: str) -> Rule:
    """The rule of quantity ``name`` (a bare name or a path: its last element); finite if unknown."""
    return RULES.get(str(name).rsplit("/", 1)[-1], Rule())


def is_number(value) -> bool:
    """A plain real number (not a bool, not a CasADi symbol)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def check(name: str, value, where: str, error=ModelError):
    """``value`` as a float if quantity ``name`` allows it, else ``error`` naming ``where``, the
    quantity, its rule and the value. Symbols are returned unchanged."""
    if not is_number(value):
        if isinstance(value, (str, bytes)) or value is None:
            raise error(f"{where}: {name} must be a number, got {value!r}")
        return value
    r = rule(name)
    if not r.allows(value):
        unit = f" {r.unit}" if r.unit else ""
        raise error(f"{where}: {name} must be {r.text()}{unit}, got {value}")
    return float(value)


def finite_vector(values, where: str, name: str, n: int = 3, unit: str = "m", error=ModelError) -> tuple:
    """``values`` as a tuple of ``n`` finite floats, else ``error`` naming ``where`` and ``name``."""
    try:
        v = tuple(float(x) for x in np.asarray(values, dtype=float).ravel())
    except (TypeError, ValueError):
        raise error(f"{where}: {name} must be {n} numbers ({unit}), got {values!r}") from None
    if len(v) != n:
        raise error(f"{where}: {name} must have {n} components ({unit}), got {values!r}")
    if not all(math.isfinite(x) for x in v):
        raise error(f"{where}: {name} must be {n} finite numbers ({unit}), got {v}")
    return v


#: relative slack of the inertia checks (of the largest principal moment): values printed to 6-7 digits pass
INERTIA_SLACK = 1e-6


def _principal_moments(v):
    xx, yy, zz, xy, xz, yz = v
    moments = np.linalg.eigvalsh(np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]))
    return moments, INERTIA_SLACK * max(float(np.max(np.abs(moments))), 1e-300)


def inertia(values, where: str, error=ModelError) -> tuple:
    """(Ixx, Iyy, Izz, Ixy, Ixz, Iyz) kg m^2 about the centre of mass, checked: finite, the moments
    >= 0 and the matrix positive semi-definite, within :data:`INERTIA_SLACK` of the largest
    principal moment. (The triangle inequality: :func:`inertia_triangle`.)"""
    v = finite_vector(values, where, "inertia (Ixx, Iyy, Izz, Ixy, Ixz, Iyz)", 6, "kg m^2", error)
    if min(v[:3]) < 0:
        raise error(f"{where}: principal moments of inertia must be >= 0 kg m^2, got {v[:3]}")
    moments, slack = _principal_moments(v)
    if moments[0] < -slack:
        raise error(f"{where}: inertia {v} kg m^2 is not positive semi-definite (principal moments "
                    f"{', '.join(f'{m:.6g}' for m in moments)})")
    return v


def inertia_triangle(values, where: str):
    """None if the principal moments of inertia ``values`` (6,) obey the triangle inequality
    I1 + I2 >= I3 that every rigid body's do (Simbody's Inertia checks the same), within
    :data:`INERTIA_SLACK`; else the message saying how they fail it."""
    moments, slack = _principal_moments(values)
    if moments[0] + moments[1] >= moments[2] - slack:
        return None
    return (f"{where}: inertia {tuple(values)} kg m^2 violates the triangle inequality of a rigid body: principal "
            f"moments {', '.join(f'{m:.6g}' for m in moments)}, and {moments[0]:.6g} + {moments[1]:.6g} < "
            f"{moments[2]:.6g}")


def warn(message: str):
    """Issue a :class:`MyodynWarning` (attributed to the caller of myodyn)."""
    warnings.warn(message, MyodynWarning, stacklevel=3)

"""Physical quantities typed on the command line: a number with its unit, checked against the kind
of quantity the option expects, converted to SI.

Kinds (:data:`KINDS`): ``angle`` (``30deg``, ``0.52rad``: a unit is required, since a bare 30 could
be either), ``angular_speed`` (``deg/s``, ``rad/s``: required), ``length`` (``m``, ``cm``, ``mm``:
required), ``dimensionless`` (activations, normalised tendon forces: a plain number, no unit),
and options whose name fixes one unit, where a bare number is in that unit: ``time`` (s; or ``ms``),
``frequency`` (Hz), ``moment`` (N m; or ``N*m``, ``Nm``). Errors are :class:`InputError` naming the
option, the value and what is allowed.
"""
from __future__ import annotations

import math
import re

from .errors import InputError

_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


class Kind:
    """One kind of quantity: its units {spelling: factor to SI}, the unit a bare number is in
    (None: a unit is required), what it is called in errors and an example of each spelling."""

    def __init__(self, name, units, bare=None, examples=()):
        self.name, self.units, self.bare, self.examples = name, units, bare, tuple(examples)

    def allowed(self) -> str:
        """The spellings allowed, for error messages and --help."""
        if not self.units:
            return "a plain number (dimensionless, no unit)"
        units = ", ".join(sorted(set(self.units), key=list(self.units).index))
        ex = " or ".join(self.examples)
        if self.bare is None:
            return f"a number with its unit ({units}), e.g. {ex}"
        return f"a number in {self.bare} or with a unit ({units}), e.g. {ex}"


_DEG = math.pi / 180.0
KINDS = {
    "angle": Kind("an angle", {"deg": _DEG, "rad": 1.0}, None, ("30deg", "0.52rad")),
    "angular_speed": Kind("an angular speed", {"deg/s": _DEG, "rad/s": 1.0}, None, ("30deg/s", "0.52rad/s")),
    "length": Kind("a length", {"m": 1.0, "cm": 1e-2, "mm": 1e-3}, None, ("0.1m", "10cm")),
    "dimensionless": Kind("dimensionless", {}, "", ("0.5",)),
    "time": Kind("a time", {"s": 1.0, "ms": 1e-3}, "s", ("1.5", "1.5s", "500ms")),
    "frequency": Kind("a frequency", {"Hz": 1.0}, "Hz", ("6", "6Hz")),
    "moment": Kind("a moment", {"N*m": 1.0, "Nm": 1.0, "N.m": 1.0}, "N m", ("10", "10N*m")),
}
#: every unit any kind knows, to tell "wrong unit for this kind" from "no such unit"
_ALL_UNITS = {u: k for k, kind in KINDS.items() for u in kind.units}


def parse(text, kind: str, option: str) -> float:
    """``text`` (e.g. ``"30deg"``) as ``kind`` in SI. ``option`` names what is being read in
    errors (``--init elbow_flexion=30``, ``--t-end``)."""
    k = KINDS[kind]
    m = re.fullmatch(rf"\s*({_NUM})\s*(\S*?)\s*", str(text))
    if not m:
        raise InputError(f"{option}: {text!r} is not a number; expected {k.name}: {k.allowed()}")
    v, unit = float(m.group(1)), m.group(2)
    if not unit:
        if k.bare is None:
            hint = ""
            if "deg" in "".join(k.units) and "rad" in "".join(k.units):
                per = "/s" if kind == "angular_speed" else ""
                hint = (f" ({m.group(1)}deg{per} is {math.radians(v):.4g}rad{per}, {m.group(1)}rad{per} is "
                        f"{math.degrees(v):.4g}deg{per})")
            raise InputError(f"{option}: {text!r} has no unit; {k.name} needs one: {k.allowed()}{hint}")
        return v
    if unit in k.units:
        return v * k.units[unit]
    if not k.units:
        raise InputError(f"{option}: {text!r}: this value is dimensionless; give a plain number without a unit "
                         f"(e.g. {k.examples[0]})")
    other = _ALL_UNITS.get(unit)
    what = f"{unit} is the unit of {KINDS[other].name}, but this is {k.name}" if other else f"unknown unit {unit!r}"
    raise InputError(f"{option}: {text!r}: {what}; allowed: {k.allowed()}")


def state_kind(model, name: str) -> str:
    """The kind of quantity of state ``name`` (a path or short form) of ``model``: coordinates are
    angles and their speeds angular speeds (every myodyn joint turns), ``fiber_length`` a length,
    activations and normalised tendon forces dimensionless."""
    path = model.states.names[model.states.index(name, "state")]
    if path.startswith("/jointset/"):
        return "angular_speed" if path.endswith("/speed") else "angle"
    if path.endswith("/fiber_length"):
        return "length"
    return "dimensionless"


def argparse_type(kind: str, option: str):
    """An argparse ``type=`` for ``kind``: errors become argparse's (``argument --t-end: ...``)."""
    import argparse

    def convert(text):
        try:
            return parse(text, kind, option)
        except InputError as e:
            raise argparse.ArgumentTypeError(str(e).split(": ", 1)[1]) from None

    convert.__name__ = KINDS[kind].name
    return convert

"""Model: a musculoskeletal description (skeleton, muscles, passive forces) with named layouts.

The names follow OpenSim's component paths, so results open in OpenSim:
states ``/jointset/J/C/value``, ``/jointset/J/C/speed``, ``/forceset/M/activation``,
``/forceset/M/fiber_length`` or ``/forceset/M/normalized_tendon_force``; inputs
``/forceset/M`` (excitation, 0..1) and ``/jointset/J/C|external_moment`` (N m);
parameters ``/forceset/M/max_isometric_force`` and friends.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from . import validate
from .errors import InputError, ModelError


@dataclass(frozen=True)
class Layout:
    """Names of the entries of a flat vector, with short aliases for lookup."""

    names: tuple
    aliases: dict = field(default_factory=dict, compare=False)

    def __len__(self):
        return len(self.names)

    def index(self, key: str, what: str = "name") -> int:
        if key in self.names:
            return self.names.index(key)
        if key in self.aliases:
            return self.names.index(self.aliases[key])
        raise InputError(f"unknown {what} '{key}'; known: {', '.join(self.names)} "
                         f"(short forms: {', '.join(self.aliases) or 'none'})")


@dataclass(frozen=True)
class Model:
    """A compiled-on-demand musculoskeletal model.

    ``skeleton``: :class:`myodyn.skeleton.Skeleton`; ``muscles``: tuple of
    :class:`myodyn.muscle.Muscle`; ``passive_forces``: joint moments M_p(q, q');
    ``source``: the file it came from (named in error messages); ``omitted``: muscles of that
    file left out on request because myodyn cannot reproduce their paths, {name: reason}.
    """

    name: str
    skeleton: object
    muscles: tuple
    passive_forces: tuple = ()
    source: str = "<python>"
    omitted: dict = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "muscles", tuple(self.muscles))
        object.__setattr__(self, "passive_forces", tuple(self.passive_forces))
        from .names import name_problem                  # the readers' rule, for models built in Python too
        for kind, items in (("body", self.skeleton.bodies), ("coordinate", self.skeleton.coordinates),
                            ("muscle", self.muscles), ("passive force", self.passive_forces)):
            for item in items:
                problem = name_problem(item.name)
                if problem:
                    raise ModelError(f"{self.source}: {kind} {item.name!r}: {problem}")
        names = [m.name for m in self.muscles]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ModelError(f"{self.source}: muscle names must be unique, repeated: {sorted(dup)}")
        bodies = {"ground"} | {b.name for b in self.skeleton.bodies}
        for m in self.muscles:
            unknown = m.path.bodies() - bodies
            if unknown:
                raise ModelError(f"{self.source}: muscle {m.name}: path point on unknown body {sorted(unknown)}; "
                                 f"bodies are {sorted(bodies)}")
        for c in self.skeleton.coordinates:
            lo, hi = c.range
            if not lo <= c.default_value <= hi:
                validate.warn(f"{self.source}: coordinate {c.name}: default_value {math.degrees(c.default_value):.6g} deg "
                              f"is outside its range [{math.degrees(lo):.6g}, {math.degrees(hi):.6g}] deg")
        coords = self.coordinate_names
        for f in self.passive_forces:
            if f.coordinate not in coords:
                raise ModelError(f"{self.source}: {f.name}: unknown coordinate '{f.coordinate}'; known: {coords}")

    # -- names -------------------------------------------------------------------------------
    @property
    def coordinate_names(self) -> list[str]:
        return [c.name for c in self.skeleton.coordinates]

    @property
    def muscle_names(self) -> list[str]:
        return [m.name for m in self.muscles]

    @cached_property
    def states(self) -> Layout:
        paths = self.skeleton.coordinate_paths()
        names = [p + "/value" for p in paths] + [p + "/speed" for p in paths]
        aliases = {}
        for c, p in zip(self.coordinate_names, paths):
            aliases[c] = p + "/value"
            aliases[c + "/value"] = p + "/value"
            aliases[c + "/speed"] = p + "/speed"
        for m in self.muscles:
            for s in m.states:
                names.append(f"/forceset/{m.name}/{s}")
                aliases[f"{m.name}/{s}"] = f"/forceset/{m.name}/{s}"
        return Layout(tuple(names), aliases)

    @cached_property
    def inputs(self) -> Layout:
        names = [f"/forceset/{m.name}" for m in self.muscles]
        aliases = {m.name: f"/forceset/{m.name}" for m in self.muscles}
        for c, p in zip(self.coordinate_names, self.skeleton.coordinate_paths()):
            names.append(p + "|external_moment")
            aliases[c + "|external_moment"] = p + "|external_moment"
        return Layout(tuple(names), aliases)

    @property
    def n_excitations(self) -> int:
        return len(self.muscles)

    @cached_property
    def parameters(self) -> Layout:
        names, aliases = [], {}
        for m in self.muscles:
            for k in m.parameters + tuple(getattr(m.activation, "parameters", ())):
                names.append(f"/forceset/{m.name}/{k}")
                aliases[f"{m.name}/{k}"] = f"/forceset/{m.name}/{k}"
        return Layout(tuple(names), aliases)

    @cached_property
    def parameter_values(self) -> np.ndarray:
        """Default parameter vector p, (n_p,), in :attr:`parameters` order."""
        values = []
        for m in self.muscles:
            values += [float(getattr(m, k)) for k in m.parameters]
            values += [float(getattr(m.activation, k)) for k in getattr(m.activation, "parameters", ())]
        return np.array(values, dtype=float)

    def parameter_vector(self, overrides: dict | None = None, source: str = "parameters") -> np.ndarray:
        """p with some entries replaced, e.g. ``{"flexor/max_isometric_force": 300.0}``, each checked
        by its quantity's rule (:mod:`myodyn.validate`: an :class:`InputError` naming ``source``, the
        parameter, the rule and the value)."""
        p = self.parameter_values.copy()
        for key, value in (overrides or {}).items():
            i = self.parameters.index(key, "parameter")
            p[i] = self.check_parameter(self.parameters.names[i], value, f"{source}[{key!r}]")
        return p

    def check_parameter(self, path: str, value, where: str) -> float:
        """``value`` (SI) for parameter ``path`` if its rule allows it, else an :class:`InputError`."""
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise InputError(f"{where}: expected a number (SI units), got {value!r}") from None
        return validate.check(path.rsplit("/", 1)[-1], v, where, InputError)

    # -- compiled system ---------------------------------------------------------------------
    @cached_property
    def system(self):
        """The compiled state-space system (built once per model object)."""
        from .system import System
        return System(self)

    def equations(self, latex: bool = False) -> str:
        """The model's state equations (course eq. 9) as plain text or LaTeX."""
        from .equations import describe
        return describe(self, latex=latex)

    def __repr__(self):
        return (f"Model({self.name!r}: coordinates {self.coordinate_names}, muscles {self.muscle_names}, "
                f"{len(self.states)} states)")

"""Excitations from an OpenSim ControlSet ``.xml`` (ControlLinear / ControlConstant controls).

Values as OpenSim 4.6's ``ControlLinear::getControlValue`` returns them (ControlLinear.cpp), which is
what ``ControlSetController`` feeds each actuator during a forward simulation (ControlSetController.cpp:
control named ``MUSCLE``, else ``MUSCLE.excitation``; no clamping). With nodes (t_k, v_k), t strictly
increasing:

- ``use_steps`` false: linear interpolation between nodes; before the first and after the last node
  the line through the first (last) two nodes when ``extrapolate`` is true (OpenSim's default),
  else the end value held;
- ``use_steps`` true: v_{k+1} on (t_k, t_{k+1}] (the value at t_k is v_k), v_0 up to t_0 and v_last
  after the last node; ``extrapolate`` does not apply to steps;
- one node: its value at all times; ControlConstant: its ``value`` at all times.

``default_min``/``default_max``, ``min_nodes``/``max_nodes``, ``filter_on``, ``kp``/``kv`` are bounds
and gains only CMC uses (``CMC.cpp``); forward playback ignores them, and so does this reader.
Controls with ``is_model_control`` false are skipped (not a model's control). The excitation
bounds myodyn checks ([0, 1]) apply as for any excitation file.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..inputs import SampledSignal, _set_samples
from .excitations import ExcitationFile
from . import safe_read

CONTROLS = ("ControlLinear", "ControlConstant")


@dataclass(frozen=True)
class ControlLinear(SampledSignal):
    """OpenSim's ControlLinear: nodes ``times`` (s, strictly increasing) and ``values``.

    ``segments()`` reproduce the values everywhere except at a step's own node time, where the
    segments (right-continuous, as every myodyn signal) give the next value and OpenSim the node's
    own; integrators end their steps on those jumps, so the trajectory does not depend on the point.
    ``__call__`` is OpenSim's getControlValue exactly, node times included.
    """

    times: tuple
    values: tuple
    use_steps: bool = False
    extrapolate: bool = True
    source: str = "ControlLinear"

    def __post_init__(self):
        _set_samples(self, extra_time=0, count="at least one node (t, value)", item="node", first=1)

    def _segment_arrays(self):
        """Steps: each node's next value from the node on. Lines: through nodes k, k + 1 from node k
        (the first referenced to t = 0 when extrapolating, else held before the first node and after
        the last)."""
        t, v = self.__dict__["_samples"]
        n = t.size
        if n == 1:
            return np.array([-math.inf]), np.array([[v[0], 0.0, 0.0, 0.0, 0.0]])
        if self.use_steps:
            c0 = np.concatenate([v[:1], v[1:]])
            starts, c1 = np.concatenate([[-math.inf], t[:-1]]), np.zeros(n)
        else:
            slope = np.diff(v) / np.diff(t)                          # (n - 1,) the line through nodes k, k + 1
            if self.extrapolate:
                starts = np.concatenate([[-math.inf], t[1:-1]])
                c0 = np.concatenate([[v[0] - slope[0] * t[0]], v[1:-1]])
                c1 = slope
            else:
                starts = np.concatenate([[-math.inf], t])
                c0 = np.concatenate([v[:1], v[:-1], v[-1:]])
                c1 = np.concatenate([[0.0], slope, [0.0]])
        coef = np.zeros((starts.size, 5))
        coef[:, 0], coef[:, 1] = c0, c1
        return starts, coef

    def __call__(self, t):
        """getControlValue at times t (s): OpenSim's rule, exactly."""
        t = np.asarray(t, dtype=float)
        T, V = np.asarray(self.times), np.asarray(self.values)
        n = T.size
        if n == 1:
            return np.full(t.shape, V[0])
        i = np.searchsorted(T, t, side="right") - 1          # last node with T[i] <= t (-1: before the first)
        inner = np.clip(i, 0, n - 2)
        if self.use_steps:
            at_node = (i >= 0) & (i <= n - 2) & (t == T[inner])
            out = np.where(at_node, V[inner], V[np.minimum(inner + 1, n - 1)])
            return np.where(i < 0, V[0], np.where(i >= n - 1, V[-1], out))
        slope = (V[inner + 1] - V[inner]) / (T[inner + 1] - T[inner])
        out = V[inner] + slope * (t - T[inner])
        if not self.extrapolate:
            out = np.where(i < 0, V[0], np.where(i >= n - 1, V[-1], out))
        else:                     # after the last node: the line through the last two, from the second-to-last
            last = V[n - 2] + (V[n - 1] - V[n - 2]) / (T[n - 1] - T[n - 2]) * (t - T[n - 2])
            out = np.where(i >= n - 1, last, out)
        return out


def _flag(el, tag, default, where):
    raw = el.findtext(tag)
    if raw is None or not raw.strip():
        return default
    raw = raw.strip().lower()
    if raw not in ("true", "false"):
        raise InputError(f"{where}: <{tag}> must be true or false, got {raw!r}")
    return raw == "true"


def _number(el, tag, where):
    raw = el.findtext(tag)
    try:
        return float(raw)
    except (TypeError, ValueError):
        raise InputError(f"{where}: <{tag}> must be a number, got {raw!r}") from None


def read_control_signals(path) -> dict:
    """{control name: Signal} of an OpenSim ControlSet file (names as written)."""
    path = Path(path)
    root = safe_read.parse_xml(path, "ControlSet file", InputError, safe_read.MAX_TABLE_BYTES)
    cs = root if root.tag == "ControlSet" else root.find("ControlSet")
    if cs is None:
        raise InputError(f"{path}: not an OpenSim ControlSet file (no <ControlSet>)")
    objects = cs.find("objects")
    signals = {}
    for c in ([] if objects is None else list(objects)):
        name = (c.get("name") or "").strip()
        where = f"{path}: {c.tag} '{name}'"
        if c.tag not in CONTROLS:
            raise InputError(f"{where}: control type not supported ({', '.join(CONTROLS)})")
        if not name:
            raise InputError(f"{path}: a {c.tag} without a name")
        if not _flag(c, "is_model_control", True, where):
            continue
        if name in signals:
            raise InputError(f"{where}: a second control of that name")
        if c.tag == "ControlConstant":
            v = _number(c, "value", where) if c.find("value") is not None else 0.0
            signals[name] = ControlLinear((0.0,), (v,), source=where)
            continue
        nodes = c.find("x_nodes")
        times, values = [], []
        for node in ([] if nodes is None else list(nodes)):
            if node.tag != "ControlLinearNode":
                raise InputError(f"{where}: <x_nodes> holds a <{node.tag}>; expected ControlLinearNode")
            times.append(_number(node, "t", where))
            values.append(_number(node, "value", where))
        if not times:       # OpenSim returns NaN for a control without nodes
            raise InputError(f"{where}: no <x_nodes> (OpenSim's value would be NaN)")
        signals[name] = ControlLinear(tuple(times), tuple(values), use_steps=_flag(c, "use_steps", False, where),
                                      extrapolate=_flag(c, "extrapolate", True, where), source=where)
    if not signals:
        raise InputError(f"{path}: the ControlSet has no model controls")
    return signals


def read_controls(path, model=None) -> ExcitationFile:
    """An OpenSim ControlSet file as excitations: control ``MUSCLE`` or ``MUSCLE.excitation`` (the
    names ControlSetController looks up, in that order) -> that muscle's signal. With ``model``,
    every control must name one of its muscles (or one left out at load); errors name the file
    and the control."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: controls file not found")
    signals = {}
    for name, sig in read_control_signals(path).items():
        muscle = name[: -len(".excitation")] if name.endswith(".excitation") else name
        muscle = muscle[len("/forceset/"):] if muscle.startswith("/forceset/") else muscle
        if model is not None and muscle in model.omitted:
            continue
        if model is not None and muscle not in model.muscle_names:
            raise InputError(f"{path}: control '{name}' is not a muscle of model {model.name}; muscles are "
                             f"{', '.join(model.muscle_names)}")
        if muscle in signals:
            if name == muscle:     # ControlSetController prefers the bare name
                signals[muscle] = sig
            continue
        signals[muscle] = sig
    return ExcitationFile(str(path), signals)

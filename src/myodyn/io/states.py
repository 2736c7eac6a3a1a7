"""Initial states from an OpenSim states file (.sto), as OpenSim 4.6's ForwardTool takes them.

Rules (ForwardTool.cpp, Model::formStateStorage, TableUtilities::findStateLabelIndex, Storage::findIndex):

- the row used is the closest one at or before the start time (0 s), no interpolation; a file whose
  first row comes later is an InputError (ForwardTool would move its start time to that row);
- a model state ``/jointset/J/C/value`` is found under its own label, a shorter one (``J/C/value``,
  ``C/value``), or the pre-4.0 labels ``C`` (value) and ``C_u`` (speed); a muscle state
  ``/forceset/M/activation`` under ``M/activation`` or ``M.activation`` (likewise ``fiber_length``,
  ``normalized_tendon_force``);
- ``inDegrees=yes``: coordinate values and speeds are converted from degrees (OpenSim's ForwardTool
  refuses such a file; myodyn converts, its coordinates being rotational);
- muscle states given are used as given (ForwardTool with
  ``solve_for_equilibrium_for_auxiliary_states`` false); states the file lacks follow myodyn's rule
  (coordinates at their defaults, speeds 0, activation = excitation(0), muscle states from
  equilibrium);
- a column that is no state of the model is an error naming it, unless it is a state of a component
  the model left out at load (``skip_unsupported``) or a force its file switches off
  (``appliesForce`` false), which are listed in ``ignored``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from .sto import read_sto

TIME_TOL = 1e-12        # s: a row this close to the start time is at it


@dataclass(frozen=True)
class InitialStates:
    """States read from ``source``: ``values`` {state name: SI value} of the row at ``time`` (s);
    ``columns`` {state name: the file's column}; ``ignored``: columns of components not in the model."""

    source: str
    time: float
    values: dict
    columns: dict = field(default_factory=dict)
    ignored: tuple = ()
    in_degrees: bool = False


def candidate_labels(state: str) -> list:
    """The labels OpenSim 4.6 accepts for a state path, in its search order."""
    out = [state]
    short = state
    while "/" in short:
        short = short[short.find("/") + 1:]
        out.append(short)
    prefix, last = state.rsplit("/", 1)
    out.append(last)
    if last == "value":
        out.append(prefix.rsplit("/", 1)[-1])
    elif last == "speed":
        out.append(prefix.rsplit("/", 1)[-1] + "_u")
    else:
        out.append(f"{prefix.rsplit('/', 1)[-1]}.{last}")
    return out


def _component(label: str) -> str:
    """The component a states-file label belongs to (muscle or coordinate name)."""
    if label.startswith("/") or label.count("/") >= 1:
        parts = [p for p in label.split("/") if p]
        return parts[-2] if len(parts) >= 2 else parts[0]
    if "." in label:
        return label.split(".", 1)[0]
    return label[:-2] if label.endswith("_u") else label


def disabled_forces(source) -> set:
    """Names of the forces an .osim file switches off (``appliesForce`` false, ``isDisabled`` true):
    myodyn leaves them out of the model, OpenSim keeps their states. Empty for other sources."""
    from ..errors import MyodynError
    from .safe_read import MAX_MODEL_BYTES, parse_xml
    path = Path(str(source))
    if path.suffix.lower() != ".osim" or not path.exists():
        return set()
    try:
        forces = parse_xml(path, "model file", InputError, MAX_MODEL_BYTES).find("Model/ForceSet/objects")
    except MyodynError:
        return set()
    off = set()
    for f in ([] if forces is None else forces):
        applies = (f.findtext("appliesForce") or "true").strip().lower() == "true"
        disabled = (f.findtext("isDisabled") or "false").strip().lower() == "true"
        if not applies or disabled:
            off.add(f.get("name"))
    return off


def read_initial_states(path, model, time: float = 0.0) -> InitialStates:
    """The model's initial states from an OpenSim states file (.sto) or a myodyn result table (.sto or
    .csv: its outputs and excitations are left aside): the row at or just before ``time``."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: initial states file not found")
    if path.suffix.lower() == ".csv":          # a myodyn result table (radians, as myodyn writes them)
        from .excitations import _read_table
        header = {}
        names, data = _read_table(path)
    else:
        header, names, data = read_sto(path)
    if not names or names[0].lower() != "time":
        raise InputError(f"{path}: the first column must be 'time', got {names[:1]}")
    if data.shape[0] == 0:
        raise InputError(f"{path}: no data rows")
    t = data[:, 0]
    earlier = np.nonzero(t <= time + TIME_TOL)[0]
    if earlier.size == 0:
        raise InputError(f"{path}: the first row is at t = {t[0]:g} s, after the start time {time:g} s (OpenSim's "
                         f"ForwardTool would start there instead); give a row at or before {time:g} s")
    row = data[int(earlier[-1])]
    deg = header.get("inDegrees", "no").strip().lower() == "yes"
    labels = names[1:]
    index = {}
    for j, lab in enumerate(labels):
        if lab in index:
            raise InputError(f"{path}: column '{lab}' appears twice")
        index[lab] = j + 1
    values, columns, used = {}, {}, set()
    nq = len(model.coordinate_names)
    for k, state in enumerate(model.states.names):
        col = next((c for c in candidate_labels(state) if c in index), None)
        if col is None:
            continue
        v = float(row[index[col]])
        if not math.isfinite(v):
            raise InputError(f"{path}: column '{col}' at t = {row[0]:g} s is not a finite number")
        if deg and k < 2 * nq:
            v = math.radians(v)
        values[state], columns[state] = v, col
        used.add(col)
    ignored, unknown = [], []
    inputs = set(model.inputs.names) | {f"/forceset/{m}" for m in model.muscle_names}
    for lab in labels:
        if lab in used:
            continue
        if "|" in lab or lab in inputs:        # an output or an input of a myodyn result table: not a state
            continue
        (ignored if _component(lab) in model.omitted else unknown).append(lab)
    if unknown:                  # states of forces the model file switches off (OpenSim keeps their states)
        off = disabled_forces(model.source)
        ignored += [lab for lab in unknown if _component(lab) in off]
        unknown = [lab for lab in unknown if _component(lab) not in off]
    if unknown:
        raise InputError(f"{path}: column(s) {', '.join(repr(u) for u in unknown)} are no state of model {model.name}; "
                         f"its states are {', '.join(model.states.names)} (OpenSim's pre-4.0 labels COORD, COORD_u, "
                         f"MUSCLE.activation, MUSCLE.fiber_length are accepted too)")
    return InitialStates(str(path), float(row[0]), values, columns, tuple(ignored), deg)


def provenance(model, states: InitialStates | None, initial: dict | None) -> str:
    """Where each initial state came from: the file, ``initial=``, or myodyn's rule (defaults,
    excitation(0), equilibrium), as one line for a solver report."""
    given = {model.states.names[model.states.index(k, "state")] for k in (initial or {})}
    from_file = [s for s in (states.values if states else {}) if s not in given]
    nq = len(model.coordinate_names)
    rest = {"default coordinate value": [], "speed 0": [], "activation = excitation(0)": [], "equilibrium": []}
    for k, s in enumerate(model.states.names):
        if s in given or s in from_file:
            continue
        if k < nq:
            rest["default coordinate value"].append(s)
        elif k < 2 * nq:
            rest["speed 0"].append(s)
        elif s.endswith("/activation"):
            rest["activation = excitation(0)"].append(s)
        else:
            rest["equilibrium"].append(s)
    parts = []
    if states is not None:
        parts.append(f"initial states from {states.source} (row t = {states.time:g} s): {', '.join(from_file) or 'none'}")
        if states.ignored:
            parts.append(f"ignored (components not in the model: "
                         f"{', '.join(sorted({_component(c) for c in states.ignored}))}): {', '.join(states.ignored)}")
    if given:
        parts.append(f"from initial=: {', '.join(sorted(given))}")
    parts += [f"{how}: {', '.join(names)}" for how, names in rest.items() if names]
    return "; ".join(parts)

"""Excitation files: CSV (``time`` column + one column per muscle), OpenSim .sto controls, or an
OpenSim ControlSet .xml (:mod:`myodyn.io.controls`).

Columns are named by muscle (``flexor``) or by OpenSim path (``/forceset/flexor``). Samples
are replayed by linear interpolation and held constant past the ends.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..inputs import PiecewiseLinear


@dataclass(frozen=True)
class ExcitationFile:
    """Excitation signals read from ``source``: {muscle name: PiecewiseLinear}."""

    source: str
    signals: dict


def _read_table(path: Path):
    if path.suffix.lower() in (".sto", ".mot"):
        from .sto import read_sto
        _, names, data = read_sto(path)
        return names, data
    try:
        text = path.read_text()
    except OSError as e:
        raise InputError(f"{path}: cannot read excitation file ({e.strerror})") from None
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    return parse_csv_lines(path, lines, "excitation file", "time,<muscle>,...")


def parse_csv_lines(path, lines, what, header):
    """(column names, data (n_rows, n_columns)) of a CSV's non-comment, non-empty ``lines``:
    the first is the header; every row must have one number per column. Errors name ``path``,
    the row (counted as the file's data rows, header = 1) and what is wrong."""
    if not lines:
        raise InputError(f"{path}: empty {what}; expected a header '{header}'")
    names = [s.strip() for s in lines[0].split(",")]
    rows = []
    for n, line in enumerate(lines[1:], start=2):
        parts = [s.strip() for s in line.split(",")]
        if len(parts) != len(names):
            raise InputError(f"{path}: row {n}: {len(parts)} values for {len(names)} columns")
        try:
            rows.append([float(x) for x in parts])
        except ValueError:
            raise InputError(f"{path}: row {n}: not all values are numbers: {line[:60]!r}") from None
    return names, np.array(rows, dtype=float).reshape(-1, len(names))


#: the last path element of a muscle state, and what it is called in messages
_MUSCLE_STATES = {"activation": "activation", "fiber_length": "fiber length",
                  "normalized_tendon_force": "normalised tendon force"}


def _state_of_another_model(col):
    """What column ``col`` is if it names a state in myodyn's / OpenSim 4's paths (a coordinate's
    ``/jointset/J/C/value|speed``, a muscle's ``/forceset/M/activation`` ...), else ""."""
    parts = col.strip("/").split("/")
    if col.startswith("/jointset/") and len(parts) == 4 and parts[3] in ("value", "speed"):
        return f"the {'angle' if parts[3] == 'value' else 'speed'} state of coordinate {parts[2]}"
    if col.startswith("/forceset/") and len(parts) == 3 and parts[2] in _MUSCLE_STATES:
        return f"the {_MUSCLE_STATES[parts[2]]} state of muscle {parts[1]}"
    return ""


def read_excitations(path, model=None) -> ExcitationFile:
    """Read and check an excitation file; with ``model``, column names must be its muscles.

    Errors (``InputError``) name the file, the column and the row: no ``time`` column,
    unknown muscle, time not strictly increasing, values outside [0, 1] or not finite.
    """
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: excitation file not found")
    if path.suffix.lower() == ".xml":            # an OpenSim ControlSet (ControlLinear nodes)
        from .controls import read_controls
        return read_controls(path, model)
    names, data = _read_table(path)
    if "time" not in names:
        raise InputError(f"{path}: no 'time' column; columns are {names}")
    if data.shape[0] == 0:
        raise InputError(f"{path}: no data rows")
    t = data[:, names.index("time")]
    bad = np.nonzero(~(np.diff(t) > 0))[0]
    if bad.size:
        i = int(bad[0])
        raise InputError(f"{path}: column 'time' must increase strictly; row {i + 3} (t = {t[i + 1]:g} s) "
                         f"does not come after row {i + 2} (t = {t[i]:g} s)")
    signals = {}
    for j, col in enumerate(names):
        if col == "time":
            continue
        muscle = col[len("/forceset/"):] if col.startswith("/forceset/") else col
        if model is not None and muscle in model.omitted:     # left out at load (skip_unsupported)
            continue
        if model is not None and (col in model.states.names or "|" in col or col in model.inputs.names[len(model.muscles):]):
            continue          # a state or an output (a solution table written by myodyn): not an excitation
        if model is not None and muscle not in model.muscle_names:
            what = _state_of_another_model(col)
            if what:
                raise InputError(f"{path}: column '{col}' is {what}, not an excitation, and model {model.name} has no "
                                 f"such state (a result table of another model?); model {model.name}'s states are "
                                 f"{', '.join(model.states.names)} and its excitations the muscles "
                                 f"{', '.join(model.muscle_names)} (columns NAME or /forceset/NAME)")
            raise InputError(f"{path}: column '{col}' is not a muscle of model {model.name}; "
                             f"muscles are {', '.join(model.muscle_names)}")
        v = data[:, j]
        out = np.nonzero(~((v >= 0.0) & (v <= 1.0)))[0]
        if out.size:
            i = int(out[0])
            raise InputError(f"{path}: column '{col}', row {i + 2} (t = {t[i]:g} s): excitation {v[i]:g} is "
                             f"outside the allowed range [0, 1]")
        if muscle in signals:
            raise InputError(f"{path}: muscle {muscle} has two columns")
        signals[muscle] = PiecewiseLinear(tuple(t), tuple(v), source=f"{path}: column '{col}'")
    if not signals:
        raise InputError(f"{path}: no excitation columns besides 'time'")
    return ExcitationFile(str(path), signals)

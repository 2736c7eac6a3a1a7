"""Excitation tables: CSV (``time`` column + one column per muscle), OpenSim .sto controls, an
OpenSim ControlSet .xml (:mod:`myodyn.io.controls`), a pandas DataFrame or a dict of arrays with a
``time`` vector.

Columns are named by muscle (``flexor``) or by OpenSim path (``/forceset/flexor``). Samples
are replayed by linear interpolation and held constant past the ends.
"""
from __future__ import annotations

import io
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
    from . import safe_read
    text = safe_read.read_text(path, "excitation file", InputError, safe_read.MAX_TABLE_BYTES)
    return parse_csv_text(path, text, "excitation file", "time,<muscle>,...")


def _numbers(text, n_col):
    """numpy's C parser on CSV rows (n_rows, n_col), or None where it refuses them (a row of another
    length, a value that is not a number, a blank line of spaces, no rows): the caller then parses the
    rows one by one for the message. Where it accepts them, its numbers are Python's ``float``s."""
    if isinstance(text, str) and not text.strip():
        return None
    try:
        data = np.loadtxt(io.StringIO(text) if isinstance(text, str) else text, delimiter=",", comments=None,
                          ndmin=2, dtype=float)
    except ValueError:
        return None
    return data if data.shape[1] == n_col else None


def parse_csv_text(path, text, what, header):
    """:func:`parse_csv_lines` of a CSV file's ``text``, its lines starting with ``#`` and its blank
    lines left out; the rows parsed in one call of numpy's C parser when the text has no comments."""
    if "#" not in text:
        head, _, body = text.lstrip().partition("\n")
        if head.strip():
            names = [s.strip() for s in head.split(",")]
            data = _numbers(body, len(names))
            if data is not None:
                return names, data
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    return parse_csv_lines(path, lines, what, header)


def parse_csv_lines(path, lines, what, header):
    """(column names, data (n_rows, n_columns)) of a CSV's non-comment, non-empty ``lines``:
    the first is the header; every row must have one number per column. Errors name ``path``,
    the row (counted as the file's data rows, header = 1) and what is wrong."""
    if not lines:
        raise InputError(f"{path}: empty {what}; expected a header '{header}'")
    names = [s.strip() for s in lines[0].split(",")]
    data = _numbers(lines[1:], len(names)) if len(lines) > 1 else None
    if data is not None:
        return names, data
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
    return excitations_from_table(names, data, str(path), model, row_offset=2)


def excitations_from_table(names, data, source, model=None, row_offset=2, row_word="row") -> ExcitationFile:
    """Check a table of excitations and make one :class:`~myodyn.inputs.PiecewiseLinear` per muscle.

    ``names`` (n_col,) column names, one of them ``time`` (s); ``data`` (n_rows, n_col). Rows are
    reported as ``row_word`` ``i + row_offset`` (a CSV counts its header as row 1, so 2; a DataFrame
    or arrays 0). The same rules for a file, a DataFrame and a dict of arrays: a ``time`` column,
    strictly increasing; muscle columns named ``M`` or ``/forceset/M`` (with ``model``, muscles of
    it); values finite and in [0, 1]."""
    names = [str(n) for n in names]
    data = np.asarray(data, dtype=float).reshape(-1, len(names))
    if "time" not in names:
        raise InputError(f"{source}: no 'time' column; columns are {names}")
    if data.shape[0] == 0:
        raise InputError(f"{source}: no data rows")
    t = data[:, names.index("time")]
    bad = np.nonzero(~np.isfinite(t))[0]
    if bad.size:
        raise InputError(f"{source}: column 'time', {row_word} {int(bad[0]) + row_offset}: time {t[bad[0]]} is not finite")
    bad = np.nonzero(~(np.diff(t) > 0))[0]
    if bad.size:
        i = int(bad[0])
        raise InputError(f"{source}: column 'time' must increase strictly; {row_word} {i + 1 + row_offset} "
                         f"(t = {t[i + 1]:g} s) does not come after {row_word} {i + row_offset} (t = {t[i]:g} s)")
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
                raise InputError(f"{source}: column '{col}' is {what}, not an excitation, and model {model.name} has no "
                                 f"such state (a result table of another model?); model {model.name}'s states are "
                                 f"{', '.join(model.states.names)} and its excitations the muscles "
                                 f"{', '.join(model.muscle_names)} (columns NAME or /forceset/NAME)")
            raise InputError(f"{source}: column '{col}' is not a muscle of model {model.name}; "
                             f"muscles are {', '.join(model.muscle_names)}")
        v = data[:, j]
        out = np.nonzero(~((v >= 0.0) & (v <= 1.0)))[0]
        if out.size:
            i = int(out[0])
            raise InputError(f"{source}: column '{col}', {row_word} {i + row_offset} (t = {t[i]:g} s): excitation "
                             f"{v[i]:g} is outside the allowed range [0, 1]")
        if muscle in signals:
            raise InputError(f"{source}: muscle {muscle} has two columns")
        signals[muscle] = PiecewiseLinear(t, v, source=f"{source}: column '{col}'")
    if not signals:
        raise InputError(f"{source}: no excitation columns besides 'time'")
    return ExcitationFile(str(source), signals)


def is_table(value) -> bool:
    """True for what :func:`excitations_from_data` reads: a pandas DataFrame, or a dict with a
    ``time`` entry (a dict without one is {muscle: signal or number})."""
    if isinstance(value, dict):
        return "time" in value
    return hasattr(value, "columns") and hasattr(value, "index") and hasattr(value, "to_numpy")


def excitations_from_data(value, model=None, source=None) -> ExcitationFile:
    """Excitations from a pandas DataFrame or a dict of arrays, checked as a file's (see
    :func:`excitations_from_table`; errors name the column and the row, counted from 0).

    * DataFrame: a ``time`` column, or else its index is the time (s); one column per muscle;
    * dict: ``{"time": (n,) s, "flexor": (n,), "/forceset/extensor": (n,), ...}``.
    """
    if isinstance(value, dict):
        source = source or "excitations (dict of arrays)"
        names, cols = [], []
        n = None
        for k, v in value.items():
            try:
                a = np.asarray(v, dtype=float)
            except (TypeError, ValueError):
                raise InputError(f"{source}: column '{k}': expected an array of numbers, got {type(v).__name__}") from None
            if a.ndim != 1:
                raise InputError(f"{source}: column '{k}': expected a 1-D array, got shape {a.shape}")
            if n is not None and a.size != n:
                raise InputError(f"{source}: column '{k}' has {a.size} values, column '{names[0]}' {n}; all columns "
                                 f"need one value per time")
            n = a.size
            names.append(str(k))
            cols.append(a)
        return excitations_from_table(names, np.column_stack(cols) if cols else np.zeros((0, 0)), source, model,
                                      row_offset=0, row_word="sample")
    source = source or "excitations (DataFrame)"
    names = [str(c) for c in value.columns]
    if "time" not in names:                      # the index is the time
        index_name = getattr(value.index, "name", None)
        try:
            t = np.asarray(value.index, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"{source}: no 'time' column and the index ({index_name or 'unnamed'}) is not numeric "
                             f"times in s; columns are {names}") from None
        names = ["time"] + names
        cols = [t]
    else:
        cols = []
    try:
        data = value.to_numpy(dtype=float)
    except (TypeError, ValueError):
        bad = [c for c in value.columns if not np.issubdtype(np.asarray(value[c]).dtype, np.number)]
        raise InputError(f"{source}: column '{bad[0] if bad else '?'}' is not numeric") from None
    data = np.column_stack(cols + [data]) if cols else data
    return excitations_from_table(names, data, source, model, row_offset=0)

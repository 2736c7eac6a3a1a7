"""OpenSim Storage (.sto/.mot) tables: a header ending in ``endheader``, then a tab-separated table.

Header keys used: ``version=1``, ``nRows``, ``nColumns``, ``inDegrees=yes|no``. Rotational
columns of a table in degrees are converted to radians on reading only when asked (the
caller knows which columns are angles).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from . import safe_read


def _header(name, n_rows, n_labels, in_degrees):
    """The first lines of an OpenSim Storage file (version 1), up to ``inDegrees``."""
    return (f"{name}\nversion=1\nnRows={n_rows}\nnColumns={n_labels + 1}\n"
            f"inDegrees={'yes' if in_degrees else 'no'}\n")


def write_sto(path, time, names, values, name="myodyn", in_degrees=False):
    """Write a table in OpenSim's STO format (version 1), values as given."""
    path = Path(path)
    values = np.asarray(values, dtype=float)
    with open(path, "w", encoding="utf-8") as f:
        f.write(_header(name, len(time), len(names), in_degrees) + "endheader\n")
        f.write("time\t" + "\t".join(names) + "\n")
        for t, row in zip(time, values):
            f.write(f"{t:.10g}\t" + "\t".join(f"{v:.10g}" for v in row) + "\n")
    return path


def storage_in_degrees(header, path) -> bool | None:
    """Whether a table's angles are in degrees, as OpenSim's Storage decides: its ``inDegrees``
    line; without one, a ``.mot`` file with no ``version`` (or version 0, SIMM's format) is in
    degrees; otherwise None (the file does not say: radians for OpenSim)."""
    said = header.get("inDegrees")
    if said is not None:
        return said.strip().lower() in ("yes", "y")
    try:
        version = int(header.get("version", "0"))
    except ValueError:
        version = 0
    if version < 1 and Path(path).suffix.lower() == ".mot":
        return True
    return None


def write_storage(path, name, labels, time, values, precision=8, in_degrees=False, description="", simm=False):
    """Write a table as OpenSim's ``Storage::print`` does, so OpenSim's tools and GUI read it
    like their own: the name line, ``version=1``, ``nRows``, ``nColumns``, ``inDegrees``, the
    ``description`` (if any), optionally the SIMM motion header (``simm``: ``_states_degrees.mot``),
    ``endheader``, the labels (``time`` first) and rows of fixed-point numbers with ``precision``
    decimals in fields ``precision + 8`` wide, separated by tabs. ``values`` (n_rows, n_labels)."""
    path = Path(path)
    values = np.asarray(values, dtype=float).reshape(len(time), len(labels))
    width = precision + 8
    with open(path, "w", encoding="utf-8") as f:
        f.write(_header(name, len(time), len(labels), in_degrees))
        if description:
            f.write(description)
        if simm:
            f.write(f"\n# SIMM Motion File Header:\nname {name}\ndatacolumns {len(labels) + 1}\ndatarows {len(time)}\n"
                    f"otherdata 1\nrange {time[0]:.6f} {time[-1]:.6f}\n")
        f.write("endheader\n")
        f.write("time\t" + "\t".join(labels) + "\n")
        for t, row in zip(time, values):
            f.write("\t".join(f"{v:{width}.{precision}f}" for v in (t, *row)) + "\n")
    return path


def read_sto(path):
    """Read a .sto/.mot file: returns (header dict, column names, data (n_rows, n_columns))."""
    path = Path(path)
    lines = safe_read.read_text(path, "table", InputError, safe_read.MAX_TABLE_BYTES).splitlines()
    header = {}
    for i, line in enumerate(lines):
        if line.strip().lower() == "endheader":
            start = i + 1
            break
        if "=" in line:
            k, v = line.split("=", 1)
            header[k.strip()] = v.strip()
    else:
        raise InputError(f"{path}: no 'endheader' line; not an OpenSim .sto/.mot file")
    if start >= len(lines):
        raise InputError(f"{path}: no column labels after 'endheader'")
    names = lines[start].split("\t") if "\t" in lines[start] else lines[start].split()
    rows = []
    for n, line in enumerate(lines[start + 1:], start=start + 2):
        if not line.strip():
            continue
        parts = line.split("\t") if "\t" in line else line.split()
        try:
            row = [float(x) for x in parts]
        except ValueError:
            raise InputError(f"{path}: line {n}: not a row of numbers: {line[:60]!r}") from None
        if len(row) != len(names):
            raise InputError(f"{path}: line {n}: {len(row)} values for {len(names)} columns")
        rows.append(row)
    return header, [s.strip() for s in names], np.array(rows, dtype=float).reshape(-1, len(names))

"""Tables written as CSV without pandas (its import is ~0.3 s of a command's start): a header
row (quoted where a name needs it) and one row per time, numbers with 10 significant digits,
NaN as an empty field: the same text as ``DataFrame.to_csv(index=False, float_format="%.10g")``.
"""
from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np


def write_csv(path, time, names, values) -> Path:
    """Write ``time`` (n_t,) and ``values`` (n_t, n_names) under the header ``time,names...``."""
    path = Path(path)
    data = np.column_stack([np.asarray(time, dtype=float), np.asarray(values, dtype=float).reshape(len(time), -1)])
    head = io.StringIO()
    csv.writer(head, lineterminator="\n").writerow(["time", *names])
    cells = np.char.mod("%.10g", data) if data.size else np.empty(data.shape, dtype=str)
    cells[np.isnan(data)] = ""
    with open(path, "w", newline="", encoding="utf-8") as f:
        f.write(head.getvalue())
        f.write("".join(",".join(row) + "\n" for row in cells.tolist()))
    return path

"""Bounds on the work one request may ask for, checked before any of it is done.

Each limit is a stated constant; the error gives the estimate it was compared with, the limit and
where the request came from, so a typo (``n: 10000000`` for ``n: 1000``, ``output_dt: 1e-9``)
costs a message instead of memory and hours. File sizes are bounded where files are read
(:mod:`myodyn.io.safe_read`).
"""
from __future__ import annotations

import math

from .errors import InputError

#: cases in one study (baseline + scenarios + grid + sample); 10^6 cases are read in ~4 s and their
#: journal is ~150 MB
MAX_CASES = 1_000_000
#: rows of one result table (t_end / output_dt + 1): 5 * 10^6 rows are 40 MB per column, ~4 GB for the
#: ~100 columns (states and outputs) of arm26
MAX_OUTPUT_ROWS = 5_000_000
#: poses per coordinate in ``myodyn inspect``'s table (one line each)
MAX_INSPECT_POINTS = 10_000


def check_count(what: str, estimate, limit: int, where: str, hint: str = ""):
    """Raise InputError if ``estimate`` (a count, possibly a float or huge int) is above ``limit``."""
    if not estimate <= limit:
        shown = f"{estimate:,}" if isinstance(estimate, int) else f"{estimate:.3g}"
        raise InputError(f"{where}: {shown} {what}, more than the limit of {limit:,} (myodyn.limits)"
                         + (f"; {hint}" if hint else ""))


def check_output_rows(t_end: float, output_dt: float, where: str = "simulate"):
    """The rows a result sampled every ``output_dt`` s on [0, ``t_end``] s has, checked against
    :data:`MAX_OUTPUT_ROWS` (both numbers already checked positive and finite)."""
    rows = t_end / output_dt + 1
    if math.isfinite(rows) and rows <= MAX_OUTPUT_ROWS:
        return
    check_count(f"output rows (t_end {t_end:g} s / output_dt {output_dt:g} s + 1)", rows, MAX_OUTPUT_ROWS, where,
                "use a larger output_dt (the integrator's own steps do not depend on it) or a shorter t_end")

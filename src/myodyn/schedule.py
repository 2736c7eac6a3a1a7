"""From what a user gives to what the integrators read: one input signal per model input from
excitations (dict of signals or numbers, files, ControlSets, DataFrames, dicts of arrays) and
external moments (:func:`input_signals`), checked (:func:`check_excitation_bounds`), as a
:class:`~myodyn.inputs.Schedule` on [0, t_end] (:func:`input_schedule`); the segment table the C
drivers take (:func:`segments`) and the output times (:func:`output_times`, :func:`check_times`).
"""
from __future__ import annotations

import math

import numpy as np

from .errors import InputError
from .inputs import Schedule, as_signal, ranges_on
from .io.excitations import excitations_from_data, is_table, read_excitations


def input_signals(model, excitations, external, source=None):
    """One signal per model input, in ``model.inputs`` order; names checked."""
    excitations = {} if excitations is None else excitations
    if not isinstance(excitations, dict):
        raise InputError("excitations: expected a dict {muscle: signal or number}, a CSV/.sto path "
                         "(see myodyn.io.read_excitations), a pandas DataFrame or {'time': t, muscle: values}, "
                         f"got {type(excitations).__name__}")
    signals, missing = [], []
    given = {}
    for key, value in excitations.items():
        name = key[len("/forceset/"):] if str(key).startswith("/forceset/") else str(key)
        if name in model.omitted:         # left out at load (skip_unsupported): its input goes nowhere
            continue
        if name not in model.muscle_names:
            raise InputError(f"{source or 'excitations'}: unknown muscle '{key}'; the model's muscles are "
                             f"{', '.join(model.muscle_names)}")
        if isinstance(value, (list, tuple, np.ndarray)):
            raise InputError(f"{source or 'excitations'}: '{key}' is an array of samples: a dict of arrays needs a "
                             f"'time' entry, {{'time': t, '{key}': values}} (s)")
        given[name] = value
    for m in model.muscle_names:
        if m in given:
            signals.append(as_signal(given[m], f"excitation of {m}"))
        else:
            signals.append(as_signal(0.0))
            missing.append(m)
    ext = {} if external is None else dict(external)
    for key in ext:
        if key not in model.coordinate_names:
            raise InputError(f"external moments: unknown coordinate '{key}'; known: {', '.join(model.coordinate_names)}")
    for c in model.coordinate_names:
        signals.append(as_signal(ext.get(c, 0.0), f"external moment on {c}"))
    return signals, missing


def check_times(t_end, output_dt):
    """Check t_end > 0 and 0 < output_dt <= t_end (s)."""
    if not (isinstance(t_end, (int, float)) and math.isfinite(t_end) and t_end > 0):
        raise InputError(f"t_end must be a positive number of seconds, got {t_end!r}")
    if not (isinstance(output_dt, (int, float)) and 0 < output_dt <= t_end):
        raise InputError(f"output_dt must be in (0, t_end = {t_end}] s, got {output_dt!r}")
    from .limits import check_output_rows
    check_output_rows(t_end, output_dt)


def input_schedule(model, excitations, external, t_end):
    """The inputs' Schedule on [0, t_end] from excitations (dict, signals or a file path) and external
    moments, checked; its source (file) and the muscles that got no excitation."""
    source = getattr(excitations, "source", None)
    if isinstance(excitations, (str, bytes)) or hasattr(excitations, "__fspath__"):
        excitations = read_excitations(excitations, model)
        source = excitations.source
    else:
        if is_table(excitations):           # a DataFrame or {"time": t, muscle: values}
            excitations = excitations_from_data(excitations, model)
            source = excitations.source
    signals, missing = input_signals(model, getattr(excitations, "signals", excitations), external, source)
    check_excitation_bounds(model, signals, t_end)
    return Schedule.build(signals, t_end), source, missing


def check_excitation_bounds(model, signals, t_end):
    """InputError unless every muscle's excitation signal stays in [0, 1] on [0, t_end] s."""
    n = min(len(model.muscle_names), len(signals))
    if not n:
        return
    low, high = ranges_on(signals[:n], 0.0, t_end)
    bad = np.nonzero((low < -1e-12) | (high > 1.0 + 1e-12))[0]
    if bad.size:
        k = int(bad[0])
        raise InputError(f"excitation of {model.muscle_names[k]} must stay in [0, 1]; it reaches [{low[k]:.4g}, "
                         f"{high[k]:.4g}] on [0, {t_end:g}] s")


def segments(schedule, t_end):
    """Segment boundaries (n_seg + 1,) and coefficients (n_seg, n_u*5 + 1) for the C drivers."""
    seg_t = np.append(schedule.breaks, t_end)
    return seg_t, np.hstack([schedule.coef.reshape(schedule.breaks.size, -1), schedule.breaks[:, None]])


def output_times(t_end, output_dt):
    """Output times (n_t,) s: every output_dt from 0, and t_end."""
    n = int(round(t_end / output_dt))
    if abs(n * output_dt - t_end) > 1e-9 * max(1.0, t_end):
        times = np.append(np.arange(n + 1) * output_dt, t_end)
        times = times[times <= t_end + 1e-12]
        return np.unique(times)
    return np.linspace(0.0, t_end, n + 1)

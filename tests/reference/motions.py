#!/usr/bin/env python3
"""The motions of issue 15, as exact formulas and as the OpenSim ``.mot`` files users have.

    python tests/reference/motions.py OUT_DIR [--rates 60,120,1000] [--motions elbow_flexion,...]

Each motion is a chain of minimum-jerk segments (Flash & Hogan 1985) per coordinate,
``q = q0 + (q1 - q0)(10 s^3 - 15 s^4 + 6 s^5)``, ``s = (t - t0)/(t1 - t0)`` clipped to [0, 1],
held between and after its segments; every segment starts and ends at rest (q' = q'' = 0), so the
motion is twice continuously differentiable and starts at rest. Over ``DURATION`` = 1.5 s (deg, s):

* ``elbow_flexion`` (elbow1dof): elbow_flexion 30 -> 90 over [0, 1], then a hold to 1.5;
* ``elbow_reversal`` (elbow1dof): elbow_flexion 30 -> 100 over [0, 0.6], 100 -> 50 over [0.6, 1.1],
  then a hold to 1.5;
* ``arm_reach`` (arm2dof): shoulder_elevation 0 -> 45 over [0, 1], elbow_flexion 30 -> 90 over
  [0.2, 1.2], both held to 1.5.

All stay inside the models' coordinate-limit zones (elbow 5..140 deg, shoulder -20..90 deg), so the
limit forces are zero along them.

Files (:func:`write_mot`): ``{motion}_{rate}Hz.mot``, samples at ``t_i = i / rate``, i = 0..rate * 1.5
(91, 181 and 1501 rows at 60, 120 and 1000 Hz), the values evaluated at the exact ``t_i`` and written
in degrees to 8 decimals, the times to 6 decimals (0.008333, 0.016667, ... at 120 Hz: the file's
rounding, up to 5e-7 s, which is not a sampling gap), in the layout OpenSim's ``Storage`` prints
(checked against ``opensim.Storage.printToFile`` of OpenSim 4.6, which writes the same header and
right-aligned 16-character columns, but 8 decimals for time too)::

    elbow_flexion_120Hz
    version=1
    nRows=181
    nColumns=2
    inDegrees=yes
    endheader
    time	elbow_flexion
            0.000000	     30.00000000
            0.008333	     30.00034290

The formulas (:func:`evaluate`) give q, q', q'' in degrees or radians at any time, so a test can
compare what it recovers from the files at different rates with the same exact curve.
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

DURATION = 1.5                 # s
RATES = (60, 120, 1000)        # Hz
TIME_DECIMALS = 6              # s, as the issue's 120 Hz file (0.008333)
VALUE_DECIMALS = 8             # deg, as OpenSim's Storage

# motion -> (model family, {coordinate: ((t0, t1, q0, q1), ...)}), times s, angles deg
MOTIONS = {
    "elbow_flexion": ("elbow1dof", {"elbow_flexion": ((0.0, 1.0, 30.0, 90.0),)}),
    "elbow_reversal": ("elbow1dof", {"elbow_flexion": ((0.0, 0.6, 30.0, 100.0), (0.6, 1.1, 100.0, 50.0))}),
    "arm_reach": ("arm2dof", {"shoulder_elevation": ((0.0, 1.0, 0.0, 45.0),),
                              "elbow_flexion": ((0.2, 1.2, 30.0, 90.0),)}),
}


def _segments(name):
    if name not in MOTIONS:
        raise KeyError(f"motion {name!r} unknown; the motions are {', '.join(MOTIONS)}")
    return MOTIONS[name][1]


def family(name):
    """The model family a motion is written for: 'elbow1dof' or 'arm2dof' (the ``.osim`` files
    ``{family}_{muscle class}.osim`` in src/myodyn/models)."""
    _segments(name)
    return MOTIONS[name][0]


def coordinates(name):
    """The motion's coordinate names, in the order of the file's columns."""
    return tuple(_segments(name))


def evaluate(name, t, degrees=True):
    """{coordinate: (q, q', q'')} of motion ``name`` at times ``t`` (s, array (n,)), in deg, deg/s,
    deg/s^2 (``degrees=True``) or rad, rad/s, rad/s^2."""
    t = np.asarray(t, dtype=float)
    out = {}
    for coord, segs in _segments(name).items():
        q = np.full(t.shape, segs[0][2])
        qd = np.zeros(t.shape)
        qdd = np.zeros(t.shape)
        for t0, t1, q0, q1 in segs:
            T, dq = t1 - t0, q1 - q0
            s = np.clip((t - t0) / T, 0.0, 1.0)
            inside = (t > t0) & (t < t1)
            q = q + dq * (10 * s**3 - 15 * s**4 + 6 * s**5)
            qd = qd + np.where(inside, dq / T * (30 * s**2 - 60 * s**3 + 30 * s**4), 0.0)
            qdd = qdd + np.where(inside, dq / T**2 * (60 * s - 180 * s**2 + 120 * s**3), 0.0)
        scale = 1.0 if degrees else math.pi / 180.0
        out[coord] = (q * scale, qd * scale, qdd * scale)
    return out


def sample_times(rate, duration=DURATION):
    """The exact sample times i / rate, i = 0..round(rate * duration) (s)."""
    n = int(round(rate * duration))
    if abs(n - rate * duration) > 1e-9 * n or rate <= 0:
        raise ValueError(f"rate {rate!r} Hz does not divide the duration {duration} s into whole steps")
    return np.arange(n + 1) / float(rate)


def file_name(name, rate):
    return f"{name}_{int(rate)}Hz.mot"


def write_mot(name, rate, folder, time_decimals=TIME_DECIMALS):
    """Write motion ``name`` sampled at ``rate`` Hz to ``folder/{name}_{rate}Hz.mot`` (degrees, OpenSim
    Storage layout, times to ``time_decimals``); returns the path."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    t = sample_times(rate)
    values = evaluate(name, t, degrees=True)
    cols = coordinates(name)
    path = folder / file_name(name, rate)
    lines = [path.stem, "version=1", f"nRows={t.size}", f"nColumns={len(cols) + 1}", "inDegrees=yes",
             "endheader", "\t".join(("time",) + cols)]
    for i, ti in enumerate(t):
        row = [f"{ti:16.{time_decimals}f}"] + [f"{values[c][0][i]:16.{VALUE_DECIMALS}f}" for c in cols]
        lines.append("\t".join(row))
    path.write_text("\n".join(lines) + "\n")
    return path


def write_all(folder, names=None, rates=RATES):
    """Write every motion (or ``names``) at every rate into ``folder``; {(name, rate): path}."""
    names = tuple(MOTIONS) if names is None else tuple(names)
    return {(n, r): write_mot(n, r, folder) for n in names for r in rates}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", help="folder for the .mot files")
    ap.add_argument("--rates", default=",".join(map(str, RATES)), help="sampling rates, Hz, comma-separated")
    ap.add_argument("--motions", default=",".join(MOTIONS), help="motions, comma-separated")
    a = ap.parse_args(argv)
    paths = write_all(a.out, a.motions.split(","), [int(r) for r in a.rates.split(",")])
    for p in paths.values():
        print(p)


if __name__ == "__main__":
    main()

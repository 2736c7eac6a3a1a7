"""Inverse dynamics over a motion: the net moment the muscles must supply, split by source.

Evaluates the model's compiled :attr:`myodyn.system.System.inverse_dynamics` on every sample
(one mapped CasADi call).
"""
from __future__ import annotations

import numpy as np

#: the parts of the inverse dynamics, output ``/jointset/J/C|KEY`` (N m)
PARTS = ("moment", "inertial_moment", "gravity_moment", "passive_moment", "external_moment")


def external_moments(model, external, times):
    """tau_ext (n_t, n_q) N m from {coordinate: number or signal} (as :func:`myodyn.simulate`)."""
    from ..errors import InputError
    from ..inputs import as_signal

    out = np.zeros((np.size(times), len(model.coordinate_names)))
    for key, value in (external or {}).items():
        if key not in model.coordinate_names:
            raise InputError(f"external moments: unknown coordinate '{key}'; known: {', '.join(model.coordinate_names)}")
        j = model.coordinate_names.index(key)
        signal = as_signal(value, f"external moment on {key}")
        out[:, j] = signal(np.asarray(times, dtype=float))
    return out


def inverse_dynamics(model, motion, p, tau_ext):
    """{part: (n_t, n_q) array} for the parts in :data:`PARTS` (N m)."""
    f = model.system.inverse_dynamics.map(motion.time.size)
    out = f(motion.q.T, motion.qd.T, motion.qdd.T, tau_ext.T, p)
    return {k: np.array(v).T for k, v in zip(PARTS, out)}

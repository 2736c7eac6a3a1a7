"""The collocation mesh of the dynamic distribution: which of the motion's samples are its nodes.

The mesh depends on the motion's content and the muscles' speed, not on the sampling rate. The
target interval is

    h* = min(MESH_MAX, max(MESH_MIN, ACTIVATION_FRACTION tau_act), 1 / (NODES_PER_PERIOD f_99))    (s)

with tau_act the shortest activation time constant of the model's muscles (s; none without
activation dynamics) and f_99 the frequency below which 99 % of the power of the motion's
accelerations lies (Hz, from its samples). The moments are matched at the nodes, so the muscle
moment between them is the collocation's: its error, O(h^2), is what a replay without feedback
integrates, and an elbow held against gravity at low activation amplifies it (growth rates of
6-7 1/s measured on the De Groote elbow): a 30 -> 100 -> 50 deg reversal replays to 13 deg at
h = 11 ms, 2.7 deg at 5 ms, 0.52 deg at 2.5 ms; a 30 -> 90 deg flexion to 2.2 deg at 15 ms and
0.25 deg at 5 ms. A ``mesh_interval`` given by the user replaces h*
(as Moco's ``mesh_interval``). The nodes are the motion's own samples, h* / step apart rounded to a
whole number of samples (at least one), the first and the last sample included: so the excitations,
linear between nodes, are written on the motion's time points exactly, and a replay of that table
is the solution's own excitation.
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError

#: the coarsest target interval (s)
MESH_MAX = 0.02
#: h* at most this fraction of the shortest activation time constant ...
ACTIVATION_FRACTION = 1.0 / 3.0
#: ... but not below this (s): the cost grows with the nodes
MESH_MIN = 0.005
#: nodes per period of the motion's highest significant frequency
NODES_PER_PERIOD = 20


def content_frequency(motion, fraction=0.99) -> float:
    """f (Hz) below which ``fraction`` of the power of q'' (all coordinates) lies; its samples taken
    as uniform at their mean step; 0 for a motion without acceleration."""
    t = motion.time
    if t.size < 4:
        return 0.0
    a = motion.qdd - np.mean(motion.qdd, axis=0)
    power = np.sum(np.abs(np.fft.rfft(a, axis=0)) ** 2, axis=1)
    total = float(np.sum(power))
    if not total > 0:
        return 0.0
    f = np.fft.rfftfreq(t.size, d=float((t[-1] - t[0]) / (t.size - 1)))
    k = int(np.searchsorted(np.cumsum(power) / total, fraction))
    return float(f[min(k, f.size - 1)])


def target_interval(model, motion) -> tuple:
    """(h* s, the rule's terms as text) by the rule in the module docstring."""
    terms = [(MESH_MAX, f"{MESH_MAX * 1e3:g} ms at most")]
    taus = [float(m.activation.activation_time_constant) for m in model.muscles
            if m.activation.states and hasattr(m.activation, "activation_time_constant")]
    if taus:
        terms.append((max(MESH_MIN, ACTIVATION_FRACTION * min(taus)),
                      f"a third of the activation time constant {min(taus) * 1e3:g} ms, at least {MESH_MIN * 1e3:g} ms"))
    f = content_frequency(motion)
    if f > 0:
        terms.append((1.0 / (NODES_PER_PERIOD * f), f"{NODES_PER_PERIOD} nodes per period of the motion's "
                                                    f"{f:.3g} Hz content (99 % of its acceleration power)"))
    h, why = min(terms, key=lambda x: x[0])
    return h, why


def mesh_nodes(model, motion, mesh_interval=None):
    """(indices of the motion's samples that are nodes (n_nodes,), description of the rule)."""
    t = motion.time
    if mesh_interval is not None:
        if not (isinstance(mesh_interval, (int, float)) and np.isfinite(mesh_interval) and mesh_interval > 0):
            raise InputError(f"dynamic optimization: mesh_interval must be a positive number of seconds, got "
                             f"{mesh_interval!r}")
        h, why = float(mesh_interval), "mesh_interval given"
    else:
        h, why = target_interval(model, motion)
    nodes = [0]
    for i in range(1, t.size):          # the next node: the sample closest to h after the last one
        if t[i] - t[nodes[-1]] >= h - 0.5 * (t[i] - t[i - 1]) or i == t.size - 1:
            nodes.append(i)
    if len(nodes) >= 3 and t[-1] - t[nodes[-2]] < 0.5 * (t[nodes[-2]] - t[nodes[-3]]):
        nodes.pop(-2)                   # no sliver at the end: the last interval takes it
    nodes = np.array(nodes)
    steps = np.diff(t[nodes])
    text = (f"mesh of {nodes.size} nodes on the motion's samples, {steps.min() * 1e3:.3g}-{steps.max() * 1e3:.3g} ms "
            f"apart (target {h * 1e3:.3g} ms: {why})")
    return nodes, text

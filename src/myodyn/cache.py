"""The per-system cache of what solvers build once (integrators, compiled libraries, mapped
functions): an ordered dict kept on the :class:`~myodyn.system.System`, keyed by the builder."""
from __future__ import annotations

from collections import OrderedDict


def system_cache(sys):
    """The system's cache {key: built integrator or function} (an OrderedDict kept on the system)."""
    if not hasattr(sys, "_integrators"):
        sys._integrators = OrderedDict()
    return sys._integrators


def remember(cache, key, value, size=16):
    """Store ``value`` under ``key``, dropping the oldest entries past ``size``; returns ``value``."""
    cache[key] = value
    while len(cache) > size:
        cache.popitem(last=False)
    return value

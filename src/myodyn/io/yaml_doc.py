"""Reading a YAML document (model, study and tracking-problem files) with errors that name the file."""
from __future__ import annotations

from . import safe_read


def read_yaml(path, what, error):
    """The parsed document of YAML file ``path`` (``what``: "model file", "study file", ...); an
    unreadable, oversized or non-UTF-8 file, invalid YAML, a key given twice in one mapping or an
    alias bomb raises ``error`` (an exception class) naming the file (see :mod:`myodyn.io.safe_read`)."""
    limit = safe_read.MAX_MODEL_BYTES if what == "model file" else safe_read.MAX_YAML_BYTES
    return safe_read.read_yaml_file(path, what, error, limit)

"""Reading a YAML document (model, study and tracking-problem files) with errors that name the file."""
from __future__ import annotations

from .safe_read import MAX_MODEL_BYTES, MAX_YAML_BYTES, read_yaml_file


def read_yaml(path, what, error):
    """The parsed document of YAML file ``path`` (``what``: "model file", "study file", ...); an
    unreadable, oversized or non-UTF-8 file, invalid YAML, a key given twice in one mapping or an
    alias bomb raises ``error`` (an exception class) naming the file (see :mod:`myodyn.io.safe_read`)."""
    return read_yaml_file(path, what, error, MAX_MODEL_BYTES if what == "model file" else MAX_YAML_BYTES)

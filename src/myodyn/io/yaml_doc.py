"""Reading a YAML document (model, study and tracking-problem files) with errors that name the file."""
from __future__ import annotations

from pathlib import Path


def read_yaml(path, what, error):
    """The parsed document of YAML file ``path`` (``what``: "model file", "study file", ...); an
    unreadable file or invalid YAML raises ``error`` (an exception class) naming the file."""
    import yaml

    path = Path(path)
    try:
        return yaml.safe_load(path.read_text())
    except OSError as e:
        raise error(f"{path}: cannot read the {what} ({e.strerror})") from None
    except yaml.YAMLError as e:
        raise error(f"{path}: not valid YAML: {e}") from None

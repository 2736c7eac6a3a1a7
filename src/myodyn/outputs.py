"""Output files checked before any work, and results kept when writing still fails after it.

:func:`check_output` is called by the command line (and may be by scripts) before a simulation,
solve or study starts: a known format for what is written, an existing and writable folder.
:func:`write_or_keep` writes after the work; if the write fails (the disk filled, the folder went
away) the result is written beside, in a temporary file named in the error, instead of being lost.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

from .errors import InputError

#: the formats each kind of output is written in (lower-case suffixes)
FORMATS = {
    "table": (".csv", ".sto", ".mot"),
    # matplotlib's savefig formats (listed here: importing matplotlib to ask takes 0.3-0.5 s)
    "figure": (".png", ".pdf", ".svg", ".svgz", ".jpg", ".jpeg", ".eps", ".ps", ".tif", ".tiff", ".webp", ".gif",
               ".pgf", ".raw", ".rgba", ".avif"),
    "report": (".json",),
}


def check_folder(path, option: str) -> Path:
    """The output folder ``path`` (created later if missing) must not be a file, and its nearest existing
    ancestor must be a writable folder; else an :class:`InputError` naming ``option``."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError(f"{option} {path}: is a file, not a folder (nothing was run)")
    parent = path
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{option} {path}: folder {parent} is not writable (nothing was run)")
    return path


def check_output(path, kind: str, option: str) -> Path:
    """An :class:`InputError` naming ``option`` unless ``path`` ends in a format of ``kind``
    (:data:`FORMATS`) and its folder exists and is writable. Returns ``path`` as a Path."""
    path = Path(path)
    formats = FORMATS[kind]
    if path.suffix.lower() not in formats:
        raise InputError(f"{option} {path}: unknown {kind} format '{path.suffix or '(none)'}'; use "
                         f"{', '.join(formats)} (nothing was run)")
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise InputError(f"{option} {path}: folder {folder} does not exist (nothing was run)")
    if path.is_dir():
        raise InputError(f"{option} {path}: is a folder, not a file (nothing was run)")
    if not os.access(folder, os.W_OK | os.X_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise InputError(f"{option} {path}: {'the file' if path.exists() else f'folder {folder}'} is not writable "
                         f"(nothing was run)")
    return path


def write_or_keep(write, path, what: str) -> Path:
    """``write(path)``; if that fails with an OSError, ``write`` into a temporary file beside ``path``
    (or in the system's temporary folder) and raise an :class:`InputError` naming both."""
    path = Path(path)
    try:
        write(path)
        return path
    except OSError as e:
        reason = f"{type(e).__name__}: {e.strerror or e}"
    for folder in (path.parent, Path(tempfile.gettempdir())):
        try:
            fd, kept = tempfile.mkstemp(prefix=f"{path.stem}-", suffix=path.suffix, dir=folder)
            os.close(fd)
            write(Path(kept))
        except OSError:
            continue
        raise InputError(f"could not write the {what} to {path} ({reason}); it is kept in {kept}")
    raise InputError(f"could not write the {what} to {path} ({reason}), nor to a temporary file")

"""The models shipped with myodyn: myodyn model files (``.yaml``) and OpenSim example files (``.osim``).

Each loads by name (``myodyn.load("arm26")``) or by file name (``myodyn.load("arm26.osim")``, used
when no file of that name is in the working directory). ``myodyn models`` lists them, ``myodyn models
--copy DIR`` writes them out for editing. Provenance and licences: ``README.md`` and ``LICENSE-arm26``
in this folder (arm26.osim is OpenSim's Arm26 model, CC BY 3.0).
"""
from __future__ import annotations

import re
import shutil
from pathlib import Path

from ..errors import InputError

DIR = Path(__file__).resolve().parent
KINDS = {".yaml": "yaml", ".osim": "osim"}
# notices that travel with a model file when it is copied out
NOTICES = {"arm26.osim": ("LICENSE-arm26",)}
_ABOUT = {
    "elbow": "the course's elbow: upper arm fixed horizontal, forearm + hand, limits 5/140 deg",
    "arm2": "shoulder and elbow, planar, six muscles (as arm2dof_Thelen2003Muscle.osim)",
    "elbow1dof": "the elbow as an OpenSim file",
    "arm2dof": "shoulder and elbow as an OpenSim file",
    "arm26": "OpenSim's Arm26, wraps over cylinders and ellipsoids (CC BY 3.0, see LICENSE-arm26)",
}


def files() -> list[Path]:
    """The shipped model files, sorted by name."""
    return sorted(p for p in DIR.iterdir() if p.suffix in KINDS)


def names() -> list[str]:
    """The shipped models' names (file names without the extension)."""
    return [p.stem for p in files()]


def path(name) -> Path | None:
    """The shipped file for a model name (``"arm26"``) or file name (``"arm26.osim"``), else None."""
    text = str(name)
    for p in files():
        if text in (p.stem, p.name):
            return p
    return None


def _muscle_classes(p: Path, model) -> list[str]:
    """Muscle classes as written: the OpenSim element names (``.osim``), the curves (``.yaml``)."""
    if p.suffix == ".osim":
        text = p.read_text()
        tags = (re.search(rf'<(\w+)\s+name="{re.escape(m)}"', text) for m in model.muscle_names)
        return [t.group(1) if t else "?" for t in tags]
    return [f"{type(m.curves).__name__.removesuffix('Curves')} curves, {type(m.formulation).__name__}"
            for m in model.muscles]


def describe(name) -> str:
    """One line: name, kind, what it is, coordinates, muscles and their class."""
    from .. import load

    p = path(name)
    if p is None:
        raise InputError(f"{name}: not a shipped model ({', '.join(names())})")
    model = load(p)
    classes = _muscle_classes(p, model)
    kinds = ", ".join(dict.fromkeys(classes))
    about = _ABOUT.get(p.stem) or _ABOUT.get(p.stem.split("_")[0], "")
    return (f"{p.stem:<38} {KINDS[p.suffix]:<4}  {about}; coordinates {', '.join(model.coordinate_names)}; "
            f"{len(model.muscle_names)} muscles ({', '.join(model.muscle_names)}): {kinds}")


def copy(dest, which=None, force=False) -> list[Path]:
    """Write shipped model files (all, or those named in ``which``) into folder ``dest`` (made if
    needed), with the licence notices that go with them. Existing files are an error naming them
    (nothing is written) unless ``force``. Returns the paths written."""
    dest = Path(dest)
    chosen = files() if not which else []
    for name in which or ():
        p = path(name)
        if p is None:
            raise InputError(f"models --copy: {name!r} is not a shipped model; shipped: {', '.join(names())}")
        chosen.append(p)
    sources = list(dict.fromkeys(chosen + [DIR / n for p in chosen for n in NOTICES.get(p.name, ())]))
    if dest.exists() and not dest.is_dir():
        raise InputError(f"models --copy: {dest} exists and is not a folder")
    existing = [dest / p.name for p in sources if (dest / p.name).exists()]
    if existing and not force:
        raise InputError(f"models --copy: {', '.join(map(str, existing))} already exist(s); nothing written "
                         f"(--force overwrites)")
    dest.mkdir(parents=True, exist_ok=True)
    out = []
    for p in sources:
        shutil.copyfile(p, dest / p.name)
        out.append(dest / p.name)
    return out

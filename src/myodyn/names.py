"""Names of a model's components (the model, bodies, joints, coordinates, muscles, forces, wrap objects).

Two rules, two places:

* **what users see** (:func:`name_problem`, checked by the file readers): a name is text of 1 to
  ``MAX_NAME_LENGTH`` characters with none of :data:`FORBIDDEN` and no whitespace or control
  character. Those are the characters that break the formats names travel in: ``/`` separates the
  parts of a state path (``/forceset/NAME/activation``), ``|`` an output (``/forceset/NAME|tendon_force``),
  ``,`` and ``"`` a CSV header, whitespace a ``.sto`` header (split on tabs or spaces); ``\\ * +``
  are the ones OpenSim's ComponentPath refuses. Any other character is kept (``flexör``,
  ``r_bic-long``, ``TRI.lat``), so OpenSim's files load with their own names;
* **what CasADi sees** (:func:`casadi_name`): CasADi takes as a Function name only a letter followed
  by letters, digits and single underscores; other names are spelled with those characters and a
  short hash of the name (so two names never meet). The generated code is the only place these
  spellings appear; results, states and messages keep the user's names.
"""
from __future__ import annotations

import hashlib
import re
import unicodedata

MAX_NAME_LENGTH = 200
#: characters a name may not hold (besides whitespace and control characters)
FORBIDDEN = '/\\|,"*+'
ALLOWED = ("letters (any script), digits and punctuation other than / \\ | , \" * +, no spaces, "
           f"1 to {MAX_NAME_LENGTH} characters")
_CASADI = re.compile(r"[A-Za-z](?:_?[A-Za-z0-9])*_?")


def name_problem(name) -> str | None:
    """What is wrong with ``name`` as a component's name, or None when it is a valid name."""
    if not isinstance(name, str):
        return f"a name must be text, got {name!r} ({type(name).__name__}); quote it"
    if not name:
        return "the name is empty"
    if len(name) > MAX_NAME_LENGTH:
        return f"the name has {len(name)} characters, more than {MAX_NAME_LENGTH}"
    for ch in name:
        if ch in FORBIDDEN or ch.isspace() or unicodedata.category(ch)[0] == "C":
            return f"name {name!r} holds {ch!r}; allowed: {ALLOWED}"
    return None


def casadi_name(name: str) -> str:
    """``name`` as a CasADi Function name: itself when CasADi takes it, else its letters and digits
    (others as ``_``), led by ``n`` if it does not start with a letter, then ``_`` and 8 hex digits of
    its SHA-1 (deterministic, so the compiled cache's keys stay stable)."""
    if _CASADI.fullmatch(name):
        return name
    ascii_part = re.sub(r"_+", "_", re.sub(r"[^A-Za-z0-9]", "_", name)).strip("_")
    if not ascii_part[:1].isalpha():
        ascii_part = "n" + ("_" + ascii_part if ascii_part else "")
    return f"{ascii_part}_{hashlib.sha1(name.encode('utf-8')).hexdigest()[:8]}"

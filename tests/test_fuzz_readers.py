"""Fuzzing the readers (issue 16): any input must end in one of myodyn's own errors (naming the file) or
a correct result, never another exception, a hang or a wrong result read as right.

Inputs per kind: byte-level mutations of a valid file (insertions, deletions and replacements with
random bytes and with fragments that matter to the format: anchors, tags, entities, quotes, NaN,
byte-order marks, invalid UTF-8), and for YAML models and CSV tables structural ones as well (a
field replaced by any YAML value; random headers and cells). Hypothesis runs derandomized (a fixed
seed: the same inputs on every run, so CI is reproducible), with no example database; each call
has a wall-clock alarm (``HANG_SECONDS``) so a hang fails instead of stopping the suite. The whole
file runs in about 35 s (``MAX_EXAMPLES`` = 150 per kind; ``MYODYN_FUZZ_EXAMPLES=N`` for more).

``MYODYN_FUZZ_TALLY=FILE`` writes the tally (per kind: clear error, correct, traceback, hang,
silently wrong) as JSON when the module ends; ``-s`` prints it.
"""
import copy
import json
import math
import os
import signal
from collections import Counter, defaultdict

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import myodyn
from myodyn.errors import MyodynError
from myodyn.io import read_excitations, read_sto
from myodyn.io.setup import read_setup
from myodyn.limits import MAX_CASES
from myodyn.names import name_problem
from myodyn.study import read_study
from myodyn.tracking.problem import load_problem

from test_corpus_files import CONTROLS, ELBOW_OSIM, ELBOW_YAML, EXCITATIONS, SETUP, STO, STUDY

HANG_SECONDS = 10.0
MAX_EXAMPLES = int(os.environ.get("MYODYN_FUZZ_EXAMPLES", "150"))
FUZZ = settings(derandomize=True, database=None, deadline=None, max_examples=MAX_EXAMPLES, print_blob=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
TALLY = defaultdict(Counter)
PROBLEM = """target: {function: minimum_jerk, coordinate: elbow_flexion, start: 30deg, end: 90deg, t_start: 0, t_end: 1}
time: [0, 1]
tracking: {elbow_flexion: 1}
effort: {weight: 0.01, of: excitation, rate_weight: auto}
excitation_bounds: [0.01, 1]
state_bounds: {/jointset/elbow/elbow_flexion/speed: [-20, 20]}
initial: {coordinates: target, speeds: 0, activation: excitation, equilibrium: true}
final: {/jointset/elbow/elbow_flexion/speed: 0}
solver: {scheme: hermite-simpson, mesh: 50, tol: 1e-6, max_iter: 1000, nodes: 21}
parameters: {flexor/max_isometric_force: 300}
"""
# fragments that mean something to a format, inserted or substituted by the mutations
TOKENS = {
    "yaml": [b"&a ", b"*a", b"<<: *a", b"\n", b": ", b"- ", b"[", b"]", b"{", b"}", b"!!python/object:os.system ",
             b"!!binary ", b"'", b'"', b"\xff", b"\x00", b"1e309", b".nan", b"-.inf", b"-1", b"\t", b"~", b"? ",
             b"deg", b"/deg", b"flexor", b"\xef\xbb\xbf", b"\xc3\xb6", b"1_000", b"0x1F", b"2026-12-18"],
    "xml": [b"<", b">", b"</", b"/>", b"&amp;", b"&e;", b"<!DOCTYPE x>", b'<!ENTITY e "x">', b"<!--", b"-->",
            b"<![CDATA[", b"]]>", b"\xff", b"\x00", b"nan", b"inf", b"-1e308", b" ", b'name="a b"', b'name="\xc3\xb6"',
            b"<objects>", b"</objects>", b"true", b"false", b"1e999"],
    "table": [b",", b"\n", b"\t", b"nan", b"inf", b"-", b"e", b"1e999", b"#", b'"', b"\xff\xfe", b"\r", b"\x00",
              b"endheader", b"inDegrees=yes", b"time", b"flexor", b"/forceset/flexor", b"0.5", b"1e-300", b" "],
}
YAML_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-10**30, 10**30) | st.floats() | st.text(max_size=12)
    | st.sampled_from(["30 deg", "5 N*m/deg", "flexor", "ground", "forearm", "", "../x", "a b", "nan", "1e400"]),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=12)


class _Hang(Exception):
    pass


def _alarm(*_):
    raise _Hang()


def classify(kind, path, fn, check=None, valid=None):
    """Run ``fn()`` on the file ``path`` and record how it ended; anything but a MyodynError naming the
    file or a result passing ``check`` fails the example (and hypothesis shrinks it). ``valid`` True: the
    input is known to be right, so an error is wrong too."""
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, HANG_SECONDS)
    try:
        result = fn()
    except MyodynError as e:
        signal.setitimer(signal.ITIMER_REAL, 0)
        if path.name not in str(e):
            TALLY[kind]["unclear error"] += 1
            raise AssertionError(f"the error does not name the file {path.name}: {e}") from None
        if valid:
            TALLY[kind]["valid input refused"] += 1
            raise AssertionError(f"a valid input was refused: {e}") from None
        TALLY[kind]["clear error"] += 1
        return
    except _Hang:
        TALLY[kind]["hang"] += 1
        raise AssertionError(f"no answer in {HANG_SECONDS} s") from None
    except Exception:
        TALLY[kind]["traceback"] += 1
        raise
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    if check is not None:
        problem = check(result)
        if problem:
            TALLY[kind]["silently wrong"] += 1
            raise AssertionError(f"read without an error but wrong: {problem}")
    TALLY[kind]["correct"] += 1


@pytest.fixture(scope="module", autouse=True)
def tally():
    yield TALLY
    table = {k: dict(v) for k, v in sorted(TALLY.items())}
    print("\nfuzz tally:", json.dumps(table, indent=1))
    if os.environ.get("MYODYN_FUZZ_TALLY"):
        with open(os.environ["MYODYN_FUZZ_TALLY"], "w") as f:
            json.dump(table, f, indent=1)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzz")
    (d / "exc.csv").write_text(EXCITATIONS)
    (d / "m.osim").write_text(ELBOW_OSIM)
    return d


@pytest.fixture(scope="module")
def elbow():
    return myodyn.load("elbow")


def mutations(seed: bytes, tokens):
    """Bytes: ``seed`` with up to 6 edits (each: at a position, drop 0-8 bytes and insert random bytes or
    a token of the format)."""
    edit = st.tuples(st.integers(0, len(seed)), st.integers(0, 8),
                     st.binary(max_size=6) | st.sampled_from(tokens))

    def apply(edits):
        data = bytearray(seed)
        for pos, drop, insert in edits:
            pos = min(pos, len(data))
            data[pos:pos + drop] = insert
        return bytes(data)

    return st.lists(edit, min_size=1, max_size=6).map(apply)


# -- checks of a result read without an error --------------------------------------------------------------
def model_ok(m):
    names = [m.name, *(b.name for b in m.skeleton.bodies), *(j.name for j in m.skeleton.joints),
             *(c.name for c in m.skeleton.coordinates), *m.muscle_names, *(f.name for f in m.passive_forces)]
    bad = [n for n in names if name_problem(n)]
    if bad:
        return f"names {bad} passed"
    p = np.asarray(m.parameter_values, dtype=float)
    if not np.all(np.isfinite(p)):
        return f"parameters not finite: {p}"
    numbers = [*m.skeleton.gravity]
    for b in m.skeleton.bodies:
        numbers += [b.mass, *b.mass_center, *b.inertia]
    for j in m.skeleton.joints:
        numbers += [*j.location_in_parent, *j.location_in_child, *j.coordinate.range, j.coordinate.default_value]
    for mu in m.muscles:
        for pt in mu.path.points:
            numbers += [float(x) for x in getattr(pt, "location", ())]
    if not all(math.isfinite(float(x)) for x in numbers):
        return f"a number read is not finite: {numbers}"
    return None


def excitations_ok(exc):
    for name, s in exc.signals.items():
        t, v = np.asarray(s.times, dtype=float), np.asarray(s.values, dtype=float)
        if not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)):
            return f"{name}: times {t}"
        if not np.all((v >= 0) & (v <= 1)):
            return f"{name}: values {v} outside [0, 1]"
    return None


def table_ok(result):
    header, names, data = result
    if data.ndim != 2 or data.shape[1] != len(names):
        return f"{len(names)} names, data {data.shape}"
    return None


def study_ok(s):
    ids = [c.id for c in s.cases]
    if len(ids) > MAX_CASES + 0 or len(set(ids)) != len(ids):
        return f"{len(ids)} cases, {len(set(ids))} distinct"
    for c in s.cases:
        if not all(math.isfinite(v) for v in c.values.values()):
            return f"case {c.id}: {c.values}"
    return None


def _write(folder, name, data):
    p = folder / name
    p.write_bytes(data)
    return p


# -- the readers -------------------------------------------------------------------------------------------
@FUZZ
@given(data=mutations(ELBOW_YAML.encode(), TOKENS["yaml"]))
def test_model_yaml_bytes(folder, data):
    p = _write(folder, "model.yaml", data)
    classify("model YAML (bytes)", p, lambda: myodyn.load(str(p)), model_ok)


def _paths(doc, prefix=()):
    """Every path into a parsed document (tuples of keys and indices)."""
    out = [prefix]
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out += _paths(v, prefix + (i,))
    return out


ELBOW_DOC = yaml.safe_load(ELBOW_YAML)
ELBOW_PATHS = _paths(ELBOW_DOC)[1:]


@FUZZ
@given(where=st.sampled_from(ELBOW_PATHS), value=YAML_VALUES, rename=st.booleans())
def test_model_yaml_fields(folder, where, value, rename):
    """One field (or the key naming it) of the elbow model replaced by any YAML value."""
    doc = copy.deepcopy(ELBOW_DOC)
    parent = doc
    for k in where[:-1]:
        parent = parent[k]
    key = where[-1]
    if rename and isinstance(parent, dict):
        parent[value if isinstance(value, (str, int, float, bool, type(None))) else str(value)] = parent.pop(key)
    else:
        parent[key] = value
    p = _write(folder, "fields.yaml", yaml.safe_dump(doc, allow_unicode=True).encode())
    classify("model YAML (fields)", p, lambda: myodyn.load(str(p)), model_ok)


@FUZZ
@given(data=mutations(ELBOW_OSIM.encode(), TOKENS["xml"]))
def test_osim_bytes(folder, data):
    p = _write(folder, "model.osim", data)
    classify(".osim", p, lambda: myodyn.load(str(p)), model_ok)


CELLS = st.one_of(st.floats(), st.sampled_from(["", " ", "nan", "inf", "-0", "1e999", "0x10", "1,5", '"0.5"', "½"]),
                  st.floats(0, 1).map(repr), st.text(max_size=5))
HEADERS = st.sampled_from(["time", "flexor", "extensor", "/forceset/flexor", "/forceset/extensor", "time ", "",
                           "/jointset/elbow/elbow_flexion/value", "flexör", "x", '"time"'])


@FUZZ
@given(header=st.lists(HEADERS, min_size=1, max_size=4),
       rows=st.lists(st.lists(CELLS, min_size=0, max_size=5), max_size=6), sep=st.sampled_from([",", "\t"]),
       newline=st.sampled_from(["\n", "\r\n"]))
def test_csv_tables(folder, elbow, header, rows, sep, newline):
    text = newline.join(sep.join(map(str, r)) for r in [header, *rows]) + newline
    p = _write(folder, "table.csv", text.encode("utf-8", "surrogatepass"))
    classify("CSV excitations (tables)", p, lambda: read_excitations(p, elbow), excitations_ok)


@FUZZ
@given(columns=st.lists(st.sampled_from(["flexor", "extensor", "/forceset/flexor", "/forceset/extensor"]),
                        min_size=1, max_size=2, unique_by=lambda c: c.rsplit("/", 1)[-1]),
       times=st.lists(st.floats(-1e3, 1e3, allow_subnormal=False), min_size=1, max_size=8),
       values=st.lists(st.floats(-0.5, 1.5) | st.sampled_from([0.0, 1.0, math.nan, math.inf]), min_size=16, max_size=16),
       sort=st.booleans(), fmt=st.sampled_from(["{!r}", "{:.3g}", "{:.6e}", " {!r} "]))
def test_csv_numbers(folder, elbow, columns, times, values, sort, fmt):
    """Numeric tables, right or wrong: the reader's verdict against one worked out here. A table read
    without an error must give back exactly the numbers written."""
    t = sorted(set(times)) if sort else times
    cells = [[fmt.format(x) for x in [ti, *values[i * 2:i * 2 + len(columns)]]] for i, ti in enumerate(t)]
    written = np.array([[float(c) for c in row] for row in cells])
    p = _write(folder, "numbers.csv", ("time," + ",".join(columns) + "\n"
                                       + "".join(",".join(r) + "\n" for r in cells)).encode())
    v = written[:, 1:]
    valid = bool(np.all(np.diff(written[:, 0]) > 0) and np.all((v >= 0) & (v <= 1)))

    def check(exc):
        if not valid:
            return "an invalid table was read"
        for j, c in enumerate(columns):
            s = exc.signals[c.rsplit("/", 1)[-1]]
            if not (np.array_equal(s.times, written[:, 0]) and np.array_equal(s.values, v[:, j])):
                return f"column {c}: read {s.values}, written {v[:, j]}"
        return None

    classify("CSV excitations (numbers)", p, lambda: read_excitations(p, elbow), check, valid)


@FUZZ
@given(data=mutations(EXCITATIONS.encode(), TOKENS["table"]))
def test_csv_bytes(folder, elbow, data):
    p = _write(folder, "exc_m.csv", data)
    classify("CSV excitations (bytes)", p, lambda: read_excitations(p, elbow), excitations_ok)


@FUZZ
@given(data=mutations(STO.encode(), TOKENS["table"]), suffix=st.sampled_from([".sto", ".mot"]))
def test_sto_bytes(folder, elbow, data, suffix):
    p = _write(folder, "table" + suffix, data)
    classify(".sto/.mot tables", p, lambda: read_sto(p), table_ok)
    classify(".sto/.mot excitations", p, lambda: read_excitations(p, elbow), excitations_ok)


@FUZZ
@given(data=mutations(CONTROLS.encode(), TOKENS["xml"]))
def test_controlset_bytes(folder, elbow, data):
    p = _write(folder, "controls.xml", data)
    classify("ControlSet .xml", p, lambda: read_excitations(p, elbow), excitations_ok)


@FUZZ
@given(data=mutations(SETUP.encode(), TOKENS["xml"]))
def test_setup_bytes(folder, data):
    p = _write(folder, "setup.xml", data)
    classify("tool setup .xml", p, lambda: read_setup(p))


@settings(FUZZ, max_examples=max(10, MAX_EXAMPLES // 2))
@given(data=mutations(STUDY.encode(), TOKENS["yaml"]))
def test_study_bytes(folder, data):
    p = _write(folder, "study.yaml", data)
    classify("study YAML", p, lambda: read_study(p), study_ok)


@FUZZ
@given(data=mutations(PROBLEM.encode(), TOKENS["yaml"]))
def test_problem_bytes(folder, data):
    p = _write(folder, "problem.yaml", data)
    classify("problem YAML", p, lambda: load_problem(p))

"""A corpus of hostile and careless input files (issue 16), each with what it must give: a clear error
(myodyn's own class, the file named, the given fragment of the message) or a correct result.

Every reader goes through :mod:`myodyn.io.safe_read` (size, encoding, YAML and XML safety), so a case
here stands for all readers of its kind; the fuzzing suite (tests/test_fuzz_readers.py) covers the
inputs between these.
"""
import codecs
import functools
import math
import time

import numpy as np
import pytest

import myodyn
from myodyn.errors import InputError, ModelError
from myodyn.io import read_excitations, read_sto, safe_read
from myodyn.io.controls import read_controls
from myodyn.io.setup import read_setup
from myodyn.study import read_study
from myodyn.tracking.problem import load_problem

from conftest import MODELS

ELBOW_YAML = (MODELS / "elbow.yaml").read_text()
ELBOW_OSIM = (MODELS / "elbow1dof_Thelen2003Muscle.osim").read_text()
EXCITATIONS = "time,flexor,extensor\n0,0.1,0.05\n0.5,0.6,0.05\n1,0.2,0.3\n"
STO = ("excitations\nversion=1\nnRows=2\nnColumns=3\ninDegrees=no\nendheader\n"
       "time\t/forceset/flexor\t/forceset/extensor\n0\t0.1\t0.2\n1\t0.3\t0.4\n")
CONTROLS = """<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40600"><ControlSet name="c"><objects>
<ControlLinear name="flexor.excitation"><x_nodes>
<ControlLinearNode><t>0</t><value>0.1</value></ControlLinearNode>
<ControlLinearNode><t>1</t><value>0.5</value></ControlLinearNode>
</x_nodes></ControlLinear></objects></ControlSet></OpenSimDocument>
"""
SETUP = """<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40600"><ForwardTool name="f"><model_file>m.osim</model_file>
<initial_time>0</initial_time><final_time>0.1</final_time></ForwardTool></OpenSimDocument>
"""
STUDY = """model: elbow
task:
  simulate: {excitations: exc.csv, t_end: 0.2}
vary:
  sample:
    n: 20
    seed: 1
    params:
      /forceset/flexor/max_isometric_force: {scale: {uniform: [0.5, 1.0]}}
"""
FOLDER = object()           # a folder where a file is expected
DOCTYPE = '<!DOCTYPE x [<!ENTITY e "1.5">]>\n'
BILLION_LAUGHS = ('<!DOCTYPE lolz [<!ENTITY lol "lol">'
                  + "".join(f'<!ENTITY lol{i} "{("&lol%s;" % ("" if i == 1 else i - 1)) * 10}">' for i in range(1, 10))
                  + ']>\n')
EXTERNAL = '<!DOCTYPE x [<!ENTITY e SYSTEM "file:///etc/passwd">]>\n'
# 9 levels of 9 aliases: 9^9 = 387 million nodes once expanded
ALIAS_BOMB = "a: &a [lol, lol, lol, lol, lol, lol, lol, lol, lol]\n" + "".join(
    f"{c}: &{c} [{', '.join([f'*{p}'] * 9)}]\n" for p, c in zip("abcdefgh", "bcdefghi"))


def _doctype(xml, decl):
    """``xml`` with the declaration ``decl`` put before its root element."""
    head, sep, rest = xml.partition("?>\n")
    return head + sep + decl + rest


def _utf(text, codec):
    """``text`` encoded with its byte-order mark (``codec`` utf-8-sig, utf-16, utf-16-be, utf-32)."""
    if codec == "utf-16-be":
        return codecs.BOM_UTF16_BE + text.encode("utf-16-be")
    return text.encode(codec)


def load(path):
    return myodyn.load(str(path))


@functools.cache
def _elbow():
    return myodyn.load("elbow")


def excitations(path):
    return read_excitations(path, _elbow())


def study(path):
    (path.parent / "exc.csv").write_text(EXCITATIONS)
    return read_study(path)


# (id, file name, content (str: written as UTF-8; bytes: as they are), reader, error class, message fragment)
CORPUS = [
    # -- YAML model files -----------------------------------------------------------------------------------
    ("yaml-duplicate-muscle", "m.yaml", ELBOW_YAML.replace("  extensor:", "  flexor:"), load, ModelError,
     "key 'flexor' appears twice in one mapping (first at line 52)"),
    ("yaml-duplicate-field", "m.yaml", ELBOW_YAML.replace("    max_isometric_force: 800\n",
                                                        "    max_isometric_force: 800\n    max_isometric_force: 80\n"),
     load, ModelError, "key 'max_isometric_force' appears twice"),
    ("yaml-alias-bomb", "m.yaml", ALIAS_BOMB, load, ModelError, "expands to more than 1,000,000 nodes"),
    ("yaml-recursive-alias", "m.yaml", "name: &a [*a]\n", load, ModelError, "alias *a refers to a collection that contains it"),
    ("yaml-deep-nesting", "m.yaml", "name: " + "[" * 100_000 + "]" * 100_000, load, ModelError, "nested more than 100 deep"),
    ("yaml-python-tag", "m.yaml", "name: !!python/object/apply:os.system ['echo hi']\n", load, ModelError,
     "could not determine a constructor"),
    ("yaml-latin1", "m.yaml", ELBOW_YAML.replace("biceps-like", "bíceps").encode("latin-1"), load, ModelError,
     "not UTF-8 text: byte 0xED at line 52"),
    ("yaml-utf16-no-bom", "m.yaml", ELBOW_YAML.encode("utf-16-le"), load, ModelError, "NUL byte at line 1"),
    ("yaml-path-like-name", "m.yaml", ELBOW_YAML.replace("  flexor:", "  ../flexor:"), load, ModelError,
     "muscles.../flexor: name '../flexor' holds '/'"),
    ("yaml-name-with-space", "m.yaml", ELBOW_YAML.replace("  flexor:", "  'flex or':"), load, ModelError,
     "name 'flex or' holds ' '"),
    ("yaml-name-a-number", "m.yaml", ELBOW_YAML.replace("  flexor:", "  1:"), load, ModelError,
     "muscles.1: a name must be text, got 1 (int)"),
    ("yaml-empty-body-name", "m.yaml", ELBOW_YAML.replace("  forearm:\n", "  '':\n"), load, ModelError,
     "bodies.: the name is empty"),
    ("yaml-coordinate-pipe", "m.yaml", ELBOW_YAML.replace("name: elbow_flexion", "name: 'elbow|flexion'"), load,
     ModelError, "joints.elbow.coordinate.name: name 'elbow|flexion' holds '|'"),
    ("yaml-folder", "m.yaml", FOLDER, load, ModelError, "not a regular file"),
    ("yaml-empty", "m.yaml", "", load, ModelError, "expected a mapping, got NoneType"),
    # -- .osim ---------------------------------------------------------------------------------------------
    ("osim-internal-entity", "m.osim", _doctype(ELBOW_OSIM, DOCTYPE), load, ModelError,
     "line 2: a document type declaration (<!DOCTYPE x ...>) is not accepted"),
    ("osim-billion-laughs", "m.osim", _doctype(ELBOW_OSIM, BILLION_LAUGHS), load, ModelError, "<!DOCTYPE lolz"),
    ("osim-external-entity", "m.osim", _doctype(ELBOW_OSIM, EXTERNAL), load, ModelError, "no DTDs or entities"),
    ("osim-latin1-undeclared", "m.osim", ELBOW_OSIM.replace('encoding="UTF-8" ', "").replace(
        "forearm_geom", "forearm_gëom").encode("latin-1"), load, ModelError,
     "not UTF-8 and has no XML declaration naming its encoding"),
    ("osim-cyclic-frames", "m.osim", ELBOW_OSIM.replace("<socket_parent>/ground</socket_parent>",
                                                       "<socket_parent>forearm_offset</socket_parent>").replace(
        "<socket_parent>/bodyset/forearm</socket_parent>", "<socket_parent>ground_offset</socket_parent>"), load,
     ModelError, "joint frames refer to each other in a loop: ground_offset -> forearm_offset -> ground_offset"),
    ("osim-self-frame", "m.osim", ELBOW_OSIM.replace("<socket_parent>/ground</socket_parent>",
                                                    "<socket_parent>ground_offset</socket_parent>"), load, ModelError,
     "ground_offset -> ground_offset"),
    ("osim-muscle-name-space", "m.osim", ELBOW_OSIM.replace('name="flexor"', 'name="flex or"'), load, ModelError,
     "Thelen2003Muscle 'flex or': name 'flex or' holds ' '"),
    ("osim-body-name-slash", "m.osim", ELBOW_OSIM.replace('<Body name="forearm">', '<Body name="fore/arm">'), load,
     ModelError, "name 'fore/arm' holds '/'"),
    ("osim-nan-inertia", "m.osim", ELBOW_OSIM.replace("<inertia>", "<inertia>nan ", 1).replace(
        "<inertia>nan 0.0015", "<inertia>nan"), load, ModelError, "Body 'forearm': <inertia> must be 6 finite numbers"),
    ("osim-inf-gravity", "m.osim", ELBOW_OSIM.replace("<gravity>0 -9.8100000000000005 0</gravity>",
                                                     "<gravity>0 -inf 0</gravity>"), load, ModelError,
     "<gravity> must be 3 finite numbers, got '0 -inf 0'"),
    ("osim-truncated", "m.osim", ELBOW_OSIM[:len(ELBOW_OSIM) // 2], load, ModelError, "not valid XML"),
    ("osim-binary", "m.osim", bytes(range(256)) * 4, load, ModelError, "not valid XML"),
    ("osim-empty", "m.osim", "", load, ModelError, "not valid XML: no element found"),
    # -- excitation tables (CSV, .sto) ------------------------------------------------------------------------
    ("csv-latin1", "e.csv", "time,flexör\n0,0.1\n".encode("latin-1"), excitations, InputError,
     "not UTF-8 text: byte 0xF6 at line 1, column 10"),
    ("csv-utf16-no-bom", "e.csv", EXCITATIONS.encode("utf-16-le"), excitations, InputError, "NUL byte"),
    ("csv-bad-bom", "e.csv", codecs.BOM_UTF16_LE + b"\x00\xd8", excitations, InputError,
     "starts with a UTF-16-LE byte-order mark but byte"),
    ("csv-empty", "e.csv", "", excitations, InputError, "empty excitation file"),
    ("csv-ragged", "e.csv", "time,flexor\n0,0.1\n1\n", excitations, InputError, "row 3: 1 values for 2 columns"),
    ("csv-text-value", "e.csv", "time,flexor\n0,0.1\n1,lots\n", excitations, InputError, "row 3: not all values are numbers"),
    ("csv-nan", "e.csv", "time,flexor\n0,nan\n", excitations, InputError, "outside the allowed range [0, 1]"),
    ("csv-inf-time", "e.csv", "time,flexor\n0,0.1\ninf,0.2\n", excitations, InputError, "is not finite"),
    ("csv-time-backwards", "e.csv", "time,flexor\n1,0.1\n0,0.2\n", excitations, InputError, "must increase strictly"),
    ("csv-duplicate-column", "e.csv", "time,flexor,/forceset/flexor\n0,0.1,0.1\n", excitations, InputError,
     "muscle flexor has two columns"),
    ("sto-latin1", "e.sto", STO.replace("excitations", "excitatiøns").encode("latin-1"), excitations, InputError,
     "not UTF-8 text: byte 0xF8 at line 1"),
    ("sto-no-endheader", "e.sto", "version=1\ntime\tflexor\n0\t0.1\n", excitations, InputError, "no 'endheader' line"),
    ("sto-ragged", "e.sto", STO + "2\t0.5\n", excitations, InputError, "2 values for 3 columns"),
    # -- ControlSet and setup files -------------------------------------------------------------------------
    ("controls-doctype", "c.xml", _doctype(CONTROLS, EXTERNAL), excitations, InputError, "document type declaration"),
    ("controls-bad-xml", "c.xml", CONTROLS.replace("</x_nodes>", ""), excitations, InputError, "not valid XML: mismatched tag"),
    ("setup-doctype", "s.xml", _doctype(SETUP, BILLION_LAUGHS), read_setup, InputError, "document type declaration"),
    # -- study and problem files ------------------------------------------------------------------------------
    ("study-sample-1e7", "s.yaml", STUDY.replace("n: 20", "n: 1e7"), study, InputError,
     "vary.sample.n: 10,000,001 cases (1 + 10,000,000 samples), more than the limit of 1,000,000"),
    ("study-huge-grid", "s.yaml", STUDY.replace("  sample:\n    n: 20\n    seed: 1\n    params:\n", "  grid:\n").replace(
        "{scale: {uniform: [0.5, 1.0]}}", "&a {scale: [" + ", ".join(["1"] * 1000) + "]}\n"
        "      /forceset/extensor/max_isometric_force: *a\n      /forceset/flexor/optimal_fiber_length: *a"),
     study, InputError, "1,000,000,001 cases (1 + a grid of 1000 x 1000 x 1000)"),
    ("study-tiny-output-dt", "s.yaml", STUDY.replace("t_end: 0.2}", "t_end: 0.2, output_dt: 1e-9}"), study, InputError,
     "task.simulate.output_dt: 2e+08 output rows (t_end 0.2 s / output_dt 1e-09 s + 1), more than the limit of 5,000,000"),
    ("study-duplicate-scenario", "s.yaml", STUDY + "  scenarios:\n    weak: 'flexor.max_isometric_force *= 0.5'\n"
     "    weak: 'flexor.max_isometric_force *= 0.4'\n", study, InputError, "key 'weak' appears twice"),
    ("study-chunk-size-0", "s.yaml", STUDY + "options: {chunk_size: 0}\n", study, InputError,
     "options.chunk_size: cases per worker call, an integer >= 1; got 0"),
    ("study-processes-text", "s.yaml", STUDY + "options: {processes: 'yes'}\n", study, InputError,
     "options.processes: true or false, got 'yes'"),
    ("study-alias-bomb", "s.yaml", STUDY + ALIAS_BOMB, study, InputError, "expands to more than"),
    ("problem-duplicate", "p.yaml", "solver:\n  tol: 1e-6\n  tol: 1e-3\n", load_problem, InputError,
     "line 3: key 'tol' appears twice in one mapping (first at line 2)"),
    ("problem-latin1", "p.yaml", "# señal\nsolver: {tol: 1e-6}\n".encode("latin-1"), load_problem, InputError,
     "not UTF-8 text"),
]


@pytest.mark.parametrize("case", CORPUS, ids=[c[0] for c in CORPUS])
def test_hostile_file(case, tmp_path):
    name, file_name, content, reader, error, fragment = case
    path = tmp_path / file_name
    if content is FOLDER:
        path.mkdir()
    elif isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    t0 = time.process_time()
    with pytest.raises(error) as info:
        reader(path)
    assert fragment in str(info.value)
    assert str(path) in str(info.value) or path.name in str(info.value)      # the file is named
    assert time.process_time() - t0 < 5.0             # fails fast (the alias bomb took 50 s and 3 GB)


# CSV motions and tracking targets read through myodyn.io.safe_read.read_text as every other reader
@pytest.mark.parametrize("reader", ["motion", "target"])
def test_latin1_motion_and_target_csv(reader, tmp_path):
    from myodyn.tracking.problem import read_target
    p = tmp_path / "m.csv"
    p.write_bytes("# señal\ntime,elbow_flexion\n0,0.1\n1,0.2\n".encode("latin-1"))
    with pytest.raises(InputError, match="not UTF-8 text"):
        myodyn.read_motion(p, _elbow()) if reader == "motion" else read_target(p)


@pytest.mark.parametrize("codec", ["utf-8-sig", "utf-16", "utf-16-be", "utf-32"])
def test_byte_order_marks_read_as_utf8(codec, tmp_path):
    """A model file, an excitation CSV, a .sto and an .osim saved with a byte-order mark read exactly as
    the UTF-8 file does."""
    elbow = _elbow()
    for name, text in (("m.yaml", ELBOW_YAML), ("e.csv", EXCITATIONS), ("e.sto", STO)):
        (tmp_path / "plain").mkdir(exist_ok=True)
        (tmp_path / "plain" / name).write_text(text)
        (tmp_path / name).write_bytes(_utf(text, codec))
    a, b = load(tmp_path / "plain" / "m.yaml"), load(tmp_path / "m.yaml")
    assert a.parameter_values.tolist() == b.parameter_values.tolist() and a.muscle_names == b.muscle_names
    for name in ("e.csv", "e.sto"):
        x, y = read_excitations(tmp_path / "plain" / name, elbow), read_excitations(tmp_path / name, elbow)
        assert x.signals.keys() == y.signals.keys()
        for m in x.signals:
            assert np.array_equal(x.signals[m].values, y.signals[m].values)
    osim = tmp_path / "m.osim"
    osim.write_bytes(_utf(ELBOW_OSIM.replace('encoding="UTF-8"', f'encoding="{codec.removesuffix("-sig").upper()}"'), codec))
    assert load(osim).parameter_values.tolist() == load(MODELS / "elbow1dof_Thelen2003Muscle.osim").parameter_values.tolist()


def test_declared_latin1_osim_reads(tmp_path):
    """An .osim in Latin-1 that says so in its XML declaration reads with its own names."""
    p = tmp_path / "m.osim"
    p.write_bytes(ELBOW_OSIM.replace('encoding="UTF-8"', 'encoding="ISO-8859-1"').replace(
        '<Model name="elbow1dof_Thelen2003Muscle">', '<Model name="coude_éé">').encode("latin-1"))
    assert load(p).name == "coude_éé"


def test_names_casadi_refuses_are_compiled_and_kept(tmp_path):
    """Names CasADi does not take as Function names (non-ASCII, leading or double underscores, '-', '.')
    build, simulate and keep their spelling in the results; the same run as the plain names'."""
    text = ELBOW_YAML.replace("  flexor:", "  flexör:").replace("  extensor:", "  _ext__ensor-1.b:")
    p = tmp_path / "m.yaml"
    p.write_text(text)
    m = load(p)
    assert m.muscle_names == ["flexör", "_ext__ensor-1.b"]
    r = myodyn.simulate(m, {"flexör": 0.5, "_ext__ensor-1.b": 0.1}, t_end=0.1)
    ref = myodyn.simulate(myodyn.load("elbow"), {"flexor": 0.5, "extensor": 0.1}, t_end=0.1)
    assert "/forceset/flexör/activation" in r.to_dataframe().columns
    q, q_ref = r["/jointset/elbow/elbow_flexion/value"], ref["/jointset/elbow/elbow_flexion/value"]
    assert np.array_equal(np.asarray(q), np.asarray(q_ref))         # bitwise: only the names differ
    out = tmp_path / "r.sto"
    r.write(out)
    assert "/forceset/flexör/activation" in read_sto(out)[1]


def test_casadi_name_is_valid_and_distinct():
    import casadi as ca
    from myodyn.names import casadi_name
    x = ca.SX.sym("x")
    names = ["flexor", "flexör", "flexőr", "_a", "a__b", "a_", "1a", "a-b", "a.b", "ü" * 300, "x" * 300, "a_b_"]
    spelled = [casadi_name(n + "_residual") for n in names]
    assert len(set(spelled)) == len(spelled)
    for s in spelled:
        ca.Function(s, [x], [x])                           # CasADi takes every one
    assert casadi_name("flexor_residual") == "flexor_residual"   # valid names unchanged (cache keys stay)


def test_size_limits(tmp_path, monkeypatch):
    """Each kind of file is refused past its limit with the size and the limit, before it is parsed."""
    _elbow()                                           # the built-in model is read before the limits shrink
    monkeypatch.setattr(safe_read, "MAX_TABLE_BYTES", 1000)
    monkeypatch.setattr(safe_read, "MAX_MODEL_BYTES", 1000)
    monkeypatch.setattr(safe_read, "MAX_YAML_BYTES", 1000)
    big_csv = tmp_path / "e.csv"
    big_csv.write_text("time,flexor\n" + "".join(f"{i},0.1\n" for i in range(500)))
    with pytest.raises(InputError, match=r"e.csv: the excitation file is 3,\d{3} bytes; the limit is 1,000 bytes"):
        excitations(big_csv)
    sto = tmp_path / "e.sto"
    sto.write_text(STO + "".join(f"{i + 2}\t0.1\t0.1\n" for i in range(200)))
    with pytest.raises(InputError, match="the table is .* bytes; the limit is 1,000 bytes"):
        read_sto(sto)
    for name, text, reader, error in (("m.yaml", ELBOW_YAML, load, ModelError), ("m.osim", ELBOW_OSIM, load, ModelError),
                                      ("s.yaml", STUDY + "#" * 1000, study, InputError),
                                      ("c.xml", CONTROLS + "<!--" + "x" * 1000 + "-->", excitations, InputError)):
        (tmp_path / name).write_text(text)
        with pytest.raises(error, match="bytes; the limit is 1,000 bytes"):
            reader(tmp_path / name)


def test_fifo_is_refused_not_waited_on(tmp_path):
    import os
    fifo = tmp_path / "e.csv"
    os.mkfifo(fifo)
    with pytest.raises(InputError, match="not a regular file"):
        excitations(fifo)


def test_merge_keys_still_override():
    """YAML merge keys (<<: *defaults) are not duplicates: explicit keys override the merged ones."""
    doc = safe_read.load_yaml("d: &d {a: 1, b: 2}\ne: {<<: *d, b: 3}\n", "x.yaml", "file", InputError)
    assert doc["e"] == {"a": 1, "b": 3}


def test_inspect_points_limited_before_the_model_is_built(capsys):
    from myodyn.cli import main
    t0 = time.process_time()
    assert main(["inspect", "elbow", "--points", "100000000"]) != 0
    assert "inspect --points: 100,000,000 poses per coordinate, more than the limit of 10,000" in capsys.readouterr().err
    assert main(["inspect", "elbow", "--points", "0"]) != 0
    assert time.process_time() - t0 < 1.0


def test_output_rows_limited_before_integration():
    t0 = time.process_time()
    with pytest.raises(InputError, match=r"1e\+09 output rows \(t_end 1000 s / output_dt 1e-06 s \+ 1\)"):
        myodyn.simulate(myodyn.load("elbow"), None, t_end=1000.0, output_dt=1e-6)
    assert time.process_time() - t0 < 5.0


def test_million_case_study_is_read_in_seconds(tmp_path):
    """Study setup is linear: 10^6 sampled cases are read in ~3.8 s of CPU (measured 2026-12-18 on the
    shared machine; 10^5 in 0.31 s), and their fingerprint in ~3.9 s."""
    p = tmp_path / "s.yaml"
    p.write_text(STUDY.replace("n: 20", "n: 999999"))
    t0 = time.process_time()
    s = study(p)
    assert len(s.cases) == 1_000_000
    assert time.process_time() - t0 < 15.0
    assert not math.isnan(s.cases[-1].values["/forceset/flexor/max_isometric_force"])



def test_names_of_a_model_built_in_python_are_checked():
    """The readers' name rule holds for a model assembled through the Python API too."""
    import dataclasses
    elbow = _elbow()
    bad = dataclasses.replace(elbow.muscles[0], name="flex/or")
    with pytest.raises(ModelError, match=r"muscle 'flex/or': name 'flex/or' holds '/'"):
        dataclasses.replace(elbow, muscles=(bad,) + tuple(elbow.muscles[1:]))

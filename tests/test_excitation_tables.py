"""Excitations as a pandas DataFrame or a dict of arrays: the same signals and the same checks as
a CSV file (issue 12, item 4)."""
import numpy as np
import pandas as pd
import pytest

import myodyn
from myodyn.io.excitations import excitations_from_data, read_excitations
from myodyn.simulate import simulate_batch

T = np.array([0.0, 0.1, 0.2, 0.4])
FLEX = np.array([0.01, 0.5, 0.8, 0.2])
EXT = np.array([0.02, 0.02, 0.1, 0.05])


def _csv(tmp_path):
    p = tmp_path / "exc.csv"
    p.write_text("time,flexor,/forceset/extensor\n" + "".join(f"{t},{a},{b}\n" for t, a, b in zip(T, FLEX, EXT)))
    return p


def _same(a, b):
    assert set(a.signals) == set(b.signals) == {"flexor", "extensor"}
    for m in a.signals:
        assert a.signals[m].times == b.signals[m].times and a.signals[m].values == b.signals[m].values


def test_dataframe_and_dict_give_the_csv_signals(tmp_path, elbow):
    from_csv = read_excitations(_csv(tmp_path), elbow)
    _same(excitations_from_data(pd.DataFrame({"time": T, "flexor": FLEX, "/forceset/extensor": EXT}), elbow), from_csv)
    _same(excitations_from_data(pd.DataFrame({"flexor": FLEX, "extensor": EXT}, index=pd.Index(T, name="time")), elbow),
          from_csv)
    _same(excitations_from_data({"time": list(T), "flexor": FLEX, "/forceset/extensor": EXT}, elbow), from_csv)


def test_simulate_takes_a_dataframe_and_a_dict_as_it_takes_the_file(tmp_path, elbow):
    kw = dict(t_end=0.4, initial={"elbow_flexion": 0.6}, output_dt=0.01)
    ref = myodyn.simulate(elbow, _csv(tmp_path), **kw)
    df = myodyn.simulate(elbow, pd.DataFrame({"time": T, "flexor": FLEX, "extensor": EXT}), **kw)
    arr = myodyn.simulate(elbow, {"time": T, "flexor": FLEX, "extensor": EXT}, **kw)
    for r in (df, arr):     # the same inputs: bit-for-bit the same trajectory
        assert np.array_equal(r["elbow_flexion"], ref["elbow_flexion"])
        assert np.array_equal(r["/forceset/flexor"], ref["/forceset/flexor"])
    assert "DataFrame" in df.source and "dict" in arr.source
    # a muscle left out gets 0 and the report says so, as for a file
    only = myodyn.simulate(elbow, {"time": T, "flexor": FLEX}, **kw)
    assert "no excitation given for extensor" in only.report.message


def test_batch_takes_a_dataframe(elbow):
    df = pd.DataFrame({"time": T, "flexor": FLEX, "extensor": EXT})
    b = simulate_batch(elbow, df, t_end=0.4, output_dt=0.01, initial={"elbow_flexion": 0.6},
                       parameters=[{}, {"flexor/max_isometric_force": 300.0}])
    one = myodyn.simulate(elbow, df, t_end=0.4, output_dt=0.01, initial={"elbow_flexion": 0.6},
                          integrator=myodyn.Rosenbrock())
    assert b.status == ["ok", "ok"]
    assert np.allclose(b.column("elbow_flexion", elbow)[0], one["elbow_flexion"], atol=1e-12)


def test_study_task_takes_a_dict_of_arrays(tmp_path):
    from myodyn.study import run, study_from_dict
    exc = {"time": T.tolist(), "flexor": FLEX.tolist(), "extensor": EXT.tolist()}
    study = study_from_dict({"model": "elbow", "task": {"simulate": {"t_end": 0.4, "excitations": exc,
                                                                     "initial": {"elbow_flexion": 0.6}}},
                             "vary": {"scenarios": {"weak": "flexor.max_isometric_force *= 0.4"}},
                             "outcomes": ["peak_angle"]})
    table = run(study, tmp_path / "out", workers=1, progress=False, report=False).set_index("case")
    ref = myodyn.simulate(myodyn.load("elbow"), exc, t_end=0.4, initial={"elbow_flexion": 0.6}, output_dt=0.01)
    assert abs(table.loc["baseline", "peak_angle"] - np.degrees(ref["elbow_flexion"].max())) < 1e-3
    assert table.loc["weak", "peak_angle"] < table.loc["baseline", "peak_angle"]


@pytest.mark.parametrize("data, match", [
    ({"flexor": FLEX}, "a dict of arrays needs a 'time' entry"),
    ({"time": [0.0, 0.2, 0.1, 0.4], "flexor": FLEX}, r"column 'time' must increase strictly; sample 2 \(t = 0.1 s\)"),
    ({"time": T, "flexor": [0.1, 1.2, 0.1, 0.1]}, r"column 'flexor', sample 1 \(t = 0.1 s\): excitation 1.2 is outside"),
    ({"time": T, "flexor": [0.1, np.nan, 0.1, 0.1]}, r"column 'flexor', sample 1 .*excitation nan"),
    ({"time": T, "biceps": FLEX}, "column 'biceps' is not a muscle of model elbow; muscles are flexor, extensor"),
    ({"time": T, "flexor": FLEX[:3]}, "column 'flexor' has 3 values, column 'time' 4"),
    ({"time": T, "flexor": FLEX, "/forceset/flexor": FLEX}, "muscle flexor has two columns"),
])
def test_bad_dicts_are_named(elbow, data, match):
    with pytest.raises(myodyn.InputError, match=match):
        myodyn.simulate(elbow, data, t_end=0.4)


@pytest.mark.parametrize("frame, match", [
    (pd.DataFrame({"time": [0.0, 0.2, 0.1, 0.4], "flexor": FLEX}), r"'time' must increase strictly; row 2 \(t = 0.1 s\)"),
    (pd.DataFrame({"flexor": [0.1, 0.1, -0.5, 0.1]}, index=T), r"column 'flexor', row 2 \(t = 0.2 s\): excitation -0.5"),
    (pd.DataFrame({"time": T, "biceps": FLEX}), "column 'biceps' is not a muscle of model elbow"),
    (pd.DataFrame({"time": T, "flexor": ["a", "b", "c", "d"]}), "column 'flexor' is not numeric"),
    (pd.DataFrame({"flexor": FLEX}, index=["a", "b", "c", "d"]), "no 'time' column and the index .* is not numeric"),
])
def test_bad_dataframes_are_named(elbow, frame, match):
    with pytest.raises(myodyn.InputError, match=match):
        myodyn.simulate(elbow, frame, t_end=0.4)


@pytest.mark.parametrize("text", [
    "time,flexor\n0,0.1\n1,0.5\n",
    "\n\n time , flexor \r\n0, 0.1\r\n\r\n1 ,0.5\r\n",          # spaces, CRLF, blank lines
    "time,flexor\n0,0.1\n   \n1,0.5\n",                         # a line of spaces (numpy's parser refuses it)
    "# comment\ntime,flexor\n0,1e-1\n# another\n1,+.5\n",        # comments: the line-by-line parser
    "time,flexor\n0,0.1\n1,\u0665e-1\n",                         # a value only Python's float reads
])
def test_the_fast_csv_path_reads_what_the_line_parser_reads(text):
    """CSV rows go through numpy's C parser; anything it refuses goes through the line-by-line parser,
    so both paths give the same table (and the line parser's messages for bad rows)."""
    from myodyn.io.excitations import parse_csv_lines, parse_csv_text
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    names, data = parse_csv_text("f.csv", text, "excitation file", "time,<muscle>,...")
    rows = [[float(x) for x in ln.split(",")] for ln in lines[1:]]
    assert names == ["time", "flexor"] and np.array_equal(data, np.array(rows))
    assert np.array_equal(parse_csv_lines("f.csv", lines, "excitation file", "time,<muscle>,...")[1], data)

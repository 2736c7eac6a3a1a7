"""OpenSim .sto/.mot files: read what OpenSim writes, write what OpenSim reads."""
import math
import subprocess
import sys

import numpy as np
import pytest

import myodyn
from myodyn.errors import InputError
from myodyn.io import read_excitations, read_sto, write_sto

from conftest import opensim_available
from test_opensim_agreement import REF


def test_read_a_states_file_written_by_opensim():
    header, names, data = read_sto(REF / "opensim_written_states.sto")
    assert header["inDegrees"] == "no" and header["version"] == "3"
    assert names[:3] == ["time", "/jointset/elbow/elbow_flexion/value", "/jointset/elbow/elbow_flexion/speed"]
    assert data.shape == (int(header["nRows"]), int(header["nColumns"]))
    assert data[0, 3] == pytest.approx(0.05)        # default activation


def test_excitations_from_sto_equal_the_csv_ones(tmp_path, elbow):
    t = np.linspace(0, 1, 21)
    f, e = 0.3 + 0.2 * np.sin(6 * t), 0.1 + 0.05 * t
    write_sto(tmp_path / "controls.sto", t, ["/forceset/flexor", "/forceset/extensor"], np.column_stack([f, e]))
    (tmp_path / "controls.csv").write_text("time,flexor,extensor\n" + "".join(
        f"{a:.17g},{b:.17g},{c:.17g}\n" for a, b, c in zip(t, f, e)))
    runs = [myodyn.simulate(elbow, read_excitations(tmp_path / name, elbow), t_end=1.0,
                            initial={"elbow_flexion": 0.5}, output_dt=0.01, rtol=1e-10, atol=1e-10)
            for name in ("controls.sto", "controls.csv")]
    np.testing.assert_allclose(runs[0]["elbow_flexion"], runs[1]["elbow_flexion"], atol=1e-8)


def test_malformed_sto_is_reported(tmp_path):
    p = tmp_path / "bad.sto"
    p.write_text("name\nversion=1\ntime\tq\n0\t1\n")
    with pytest.raises(InputError, match=r"bad\.sto: no 'endheader' line"):
        read_sto(p)
    p.write_text("name\nendheader\ntime\tq\n0\t1\n0.1\tx\n")
    with pytest.raises(InputError, match=r"bad\.sto: line 5: not a row of numbers"):
        read_sto(p)


@pytest.mark.skipif(not opensim_available(), reason="OpenSim 4.6 not installed")
def test_opensim_reads_a_result_myodyn_writes(tmp_path, elbow):
    r = myodyn.simulate(elbow, {"flexor": 0.3, "extensor": 0.1}, t_end=0.2, output_dt=0.01,
                        initial={"elbow_flexion": math.radians(30)})
    path = r.write(tmp_path / "result.sto")
    code = ("import opensim as osim, sys; t = osim.TimeSeriesTable(sys.argv[1]); "
            "print(t.getNumRows(), t.getNumColumns(), t.getColumnLabel(0), t.getDependentColumnAtIndex(0)[20])")
    run = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    rows, cols, first, q_end = run.stdout.split()
    assert (int(rows), int(cols)) == (21, len(r.names)) and first == "/jointset/elbow/elbow_flexion/value"
    assert float(q_end) == pytest.approx(r["elbow_flexion"][-1], rel=1e-9)


def test_csv_tables_are_pandas_text_without_pandas(tmp_path):
    """Result.write(.csv) writes the text DataFrame.to_csv(index=False, float_format="%.10g") writes
    (pandas' import left out of the command line's path): 10 digits, NaN empty, names quoted if needed."""
    import pandas as pd

    from myodyn.io.csv_table import write_csv
    rng = np.random.default_rng(0)
    values = rng.normal(size=(40, 4)) * 10.0 ** rng.integers(-12, 12, (40, 4))
    values[3, 1], values[4, 2], values[5, 0] = np.nan, -0.0, np.inf
    t = np.linspace(0.0, 1.0, 40)
    names = ["/forceset/flexor|tendon_force", "/jointset/elbow/elbow_flexion/value", "with,comma", 'q"uote']
    write_csv(tmp_path / "a.csv", t, names, values)
    df = pd.DataFrame(values, columns=names)
    df.insert(0, "time", t)
    df.to_csv(tmp_path / "b.csv", index=False, float_format="%.10g")
    assert (tmp_path / "a.csv").read_text() == (tmp_path / "b.csv").read_text()

"""The issue-15 test motions (tests/reference/motions.py): the formulas and the files written from them."""
import sys
from pathlib import Path

import numpy as np
import pytest

from myodyn.io.sto import read_sto

sys.path.insert(0, str(Path(__file__).resolve().parent / "reference"))
import motions  # noqa: E402


@pytest.mark.parametrize("name", list(motions.MOTIONS))
def test_derivatives_are_those_of_q(name):
    """q' and q'' against central differences of q (step h = 1e-5 s). Measured: q' within 4e-7 deg/s;
    q'' within 0.072 deg/s^2 (peaks 260-1155 deg/s^2), the largest at segment ends, where the jerk
    jumps (the second difference there is off by ~jerk h / 3); starts and ends at rest exactly."""
    t = np.linspace(0.0, motions.DURATION, 3001)
    h = 1e-5
    for c, (q, qd, qdd) in motions.evaluate(name, t).items():
        qp, qm = motions.evaluate(name, t + h)[c][0], motions.evaluate(name, t - h)[c][0]
        np.testing.assert_allclose(qd, (qp - qm) / (2 * h), atol=2e-6, err_msg=c)
        np.testing.assert_allclose(qdd, (qp - 2 * q + qm) / h**2, atol=0.2, err_msg=c)
        assert qd[0] == 0.0 and qdd[0] == 0.0 and qd[-1] == 0.0 and qdd[-1] == 0.0


def test_end_points_and_units():
    """The issue's elbow motion: 30 deg at rest, 90 deg from 1 s on; radians are degrees * pi/180."""
    t = np.array([0.0, 0.5, 1.0, 1.25, 1.5])
    q = motions.evaluate("elbow_flexion", t)["elbow_flexion"][0]
    np.testing.assert_allclose(q, [30.0, 60.0, 90.0, 90.0, 90.0], atol=1e-12)
    r = motions.evaluate("elbow_reversal", [0.6, 1.1, 1.5], degrees=False)["elbow_flexion"][0]
    np.testing.assert_allclose(r, np.radians([100.0, 50.0, 50.0]), atol=1e-14)


@pytest.mark.parametrize("rate,rows", [(60, 91), (120, 181), (1000, 1501)])
def test_files_as_opensim_writes_them(tmp_path, rate, rows):
    for name in motions.MOTIONS:
        path = motions.write_mot(name, rate, tmp_path)
        header, names, data = read_sto(path)
        assert header["inDegrees"] == "yes" and int(header["nRows"]) == rows
        assert names == ["time", *motions.coordinates(name)]
        exact = motions.sample_times(rate)
        np.testing.assert_array_equal(data[:, 0], np.round(exact, 6))
        for j, c in enumerate(motions.coordinates(name)):
            np.testing.assert_allclose(data[:, j + 1], motions.evaluate(name, exact)[c][0], atol=5e-9)
    if rate == 120:   # the file: steps 0.008333 and 0.008334 s from the 6-decimal rounding
        assert set(np.round(np.diff(data[:, 0]), 6)) == {0.008333, 0.008334}


def test_bad_rate():
    with pytest.raises(ValueError, match="rate 7 Hz"):
        motions.sample_times(7)

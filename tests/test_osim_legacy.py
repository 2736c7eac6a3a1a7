"""Older .osim layouts (OpenSim 2.x Version 20302, 3.0 Version 30000), read as OpenSim 4.6 reads them.

Fixtures: tests/reference/osim_legacy/*.osim, our own models re-expressed in the old layouts by
tests/reference/make_old_format.py, and OpenSim 4.6's lengths and moment arms on those files (it
upgrades them on load) over a pose grid, *_pose_grid.csv. OpenSim's own old arm26 files are used
only when MYODYN_OPENSIM_CORE points at an export of opensim-core's files.
"""
import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import myodyn
from myodyn.errors import ModelError

from conftest import opensim_available

REF = Path(__file__).parent / "reference"
LEGACY = REF / "osim_legacy"
MODELS = Path(__file__).resolve().parents[2] / "shared" / "models"
FILES = sorted(p.name for p in LEGACY.glob("*.osim"))


def _grid_errors(model, grid):
    """Largest |length| and |moment arm| differences (m) from an OpenSim pose grid, and the
    muscles compared."""
    f, par, names = model.system.muscle_functions, model.parameter_values, model.coordinate_names
    e_len = e_arm = 0.0
    for _, row in grid.iterrows():
        q = [row[c] for c in names]
        for m in model.muscle_names:
            e_len = max(e_len, abs(float(f[m].length(q, par)) - row[f"/forceset/{m}|length"]))
            arms = np.array(f[m].moment_arms(q, par)).ravel()
            e_arm = max(e_arm, max(abs(arms[j] - row[f"/forceset/{m}|moment_arm_{c}"]) for j, c in enumerate(names)))
    return e_len, e_arm


def test_fixtures_cover_both_layouts_and_arm26():
    assert {"arm26_v20302.osim", "arm26_v30000.osim", "elbow1dof_Thelen2003Muscle_v20302.osim",
            "arm2dof_Thelen2003Muscle_v30000.osim"} <= set(FILES)
    text = (LEGACY / "arm26_v20302.osim").read_text()
    for old in ('Version="20302"', '<Body name="ground">', "<parent_body>", "<location_in_parent>", "<CoordinateSet>",
                "<function>", "<LinearFunction>", "<body>", "<isDisabled>", "<inertia_xx>", "<Vmax>"):
        assert old in text, old
    assert "<JointSet" not in text and "<Ground" not in text and "socket_" not in text


@pytest.mark.parametrize("name", FILES)
def test_old_layout_lengths_and_moment_arms_match_opensim(name):
    """Every muscle that loads (arm26: TRIlong waits for multi-wrap paths), every pose of the grid:
    measured max difference 6.4e-16 m (lengths) and 3.3e-16 m (moment arms); the issue asks 1e-6 m."""
    model = myodyn.load(LEGACY / name, skip_unsupported=True)
    grid = pd.read_csv(LEGACY / name.replace(".osim", "_pose_grid.csv"))
    assert set(model.muscle_names) | set(model.omitted) == {c.split("|")[0][len("/forceset/"):] for c in grid.columns
                                                             if c.endswith("|length")}
    assert len(model.muscle_names) >= 5 if name.startswith("arm26") else not model.omitted
    e_len, e_arm = _grid_errors(model, grid)
    assert e_len < 1e-13 and e_arm < 1e-13, (e_len, e_arm)      # measured 6.4e-16, 3.3e-16


@pytest.mark.parametrize("name", FILES)
def test_old_layout_loads_to_the_same_model_as_the_4x_file(name):
    stem = name.rsplit("_v", 1)[0]
    new = MODELS / f"{stem}.osim"
    if not new.exists():
        pytest.skip(f"{new} not found (../shared/models beside the repository)")
    old = myodyn.load(LEGACY / name, skip_unsupported=True)
    ref = myodyn.load(new, skip_unsupported=True)
    assert set(old.omitted) == set(ref.omitted)
    assert dataclasses.replace(old, source=ref.source, omitted=ref.omitted) == ref
    assert old.parameters.names == ref.parameters.names and np.array_equal(old.parameter_values, ref.parameter_values)


def _write(tmp_path, text, version="30000"):
    src = (LEGACY / "elbow1dof_Thelen2003Muscle_v30000.osim").read_text()
    p = tmp_path / "old.osim"
    p.write_text(text(src).replace('Version="30000"', f'Version="{version}"'))
    return p


def test_reversed_joint_is_refused(tmp_path):
    p = _write(tmp_path, lambda s: s.replace("<reverse>false</reverse>", "<reverse>true</reverse>"))
    with pytest.raises(ModelError, match=r"old.osim: line \d+: PinJoint 'elbow': <reverse>true</reverse>"):
        myodyn.load(p)


def test_too_old_a_version_is_refused(tmp_path):
    with pytest.raises(ModelError, match="Version 10600 is older than myodyn reads"):
        myodyn.load(_write(tmp_path, lambda s: s, version="10600"))


def test_thelen_minimum_activation_below_opensims_floor_is_refused(tmp_path):
    p = _write(tmp_path, lambda s: s.replace("<isDisabled>false</isDisabled>",
                                             "<isDisabled>false</isDisabled><minimum_activation>0</minimum_activation>", 1))
    with pytest.raises(ModelError, match="Thelen2003Muscle 'flexor': minimum_activation 0 is below 0.01; OpenSim 4.6 refuses"):
        myodyn.load(p)


def test_disabled_muscle_is_left_out(tmp_path):
    p = _write(tmp_path, lambda s: s.replace("<isDisabled>false</isDisabled>", "<isDisabled>true</isDisabled>", 1))
    assert myodyn.load(p).muscle_names == ["extensor"]


def test_missing_inertia_entries_take_opensims_defaults(tmp_path):
    """Body::updateFromXMLNode: inertia_xx/yy/zz default to 1, the products to 0."""
    p = _write(tmp_path, lambda s: s.replace("<inertia_xx>0.0015</inertia_xx>", ""))
    body = myodyn.load(p).skeleton.bodies[0]
    assert tuple(body.inertia) == (1.0, 0.015, 0.015, 0.0, 0.0, 0.0)


# -- OpenSim's own old-format arm26 files (opensim-core's test resources) -------------------------
CORE = os.environ.get("MYODYN_OPENSIM_CORE")
CORE_FILES = {"Applications/Forward/tests/resources/arm26.osim": 20302, "OpenSim/Tests/shared/arm26.osim": 20303,
              "Applications/ID/tests/resources/arm26.osim": 10901}


@pytest.mark.skipif(not CORE, reason="MYODYN_OPENSIM_CORE (an export of opensim-core's files) is not set")
@pytest.mark.parametrize("rel", sorted(CORE_FILES))
def test_opensims_own_old_arm26_files_match_opensim(rel, tmp_path):
    """OpenSim 4.6 computes the grid on the fly (a subprocess) on the very same file."""
    path = Path(CORE) / rel
    if not path.exists():
        pytest.skip(f"{path} not in MYODYN_OPENSIM_CORE")
    if not opensim_available():
        pytest.skip("OpenSim 4.6 not importable")
    assert f'Version="{CORE_FILES[rel]}"' in path.read_text()[:200]
    out = tmp_path / "grid.csv"
    code = (f"import sys; sys.path.insert(0, {str(REF)!r}); import opensim; opensim.Logger.setLevelString('error'); "
            f"import make_old_format as m; m.pose_grid({str(path)!r}, {str(out)!r})")
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, timeout=600)
    model = myodyn.load(path, skip_unsupported=True)
    assert len(model.muscle_names) >= 5
    e_len, e_arm = _grid_errors(model, pd.read_csv(out))
    assert e_len < 1e-13 and e_arm < 1e-13, (e_len, e_arm)      # measured 7.8e-16, 6.5e-16


@pytest.mark.skipif(not CORE, reason="MYODYN_OPENSIM_CORE (an export of opensim-core's files) is not set")
def test_opensims_analyze_arm26_is_refused_as_opensim_refuses_it():
    path = Path(CORE) / "Applications/Analyze/tests/resources/arm26.osim"
    if not path.exists():
        pytest.skip(f"{path} not in MYODYN_OPENSIM_CORE")
    with pytest.raises(ModelError, match="minimum_activation 0 is below 0.01"):
        myodyn.load(path, skip_unsupported=True)

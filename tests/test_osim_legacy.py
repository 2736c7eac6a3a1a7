"""Older .osim layouts (OpenSim 2.x Version 20302, 3.0 Version 30000), read as OpenSim 4.6 reads them.

Fixtures: tests/reference/osim_legacy/*.osim, our own models re-expressed in the old layouts by
tests/reference/make_old_format.py, and OpenSim 4.6's lengths and moment arms on those files (it
upgrades them on load) over a pose grid, *_pose_grid.csv. OpenSim's own old arm26 files are used
only when MYODYN_OPENSIM_CORE points at an export of opensim-core's files.
"""
import dataclasses
import json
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
MODELS = myodyn.models.DIR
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
    assert "<XAttachment>" in (LEGACY / "moving_v20302.osim").read_text()
    assert "<x_location>" in (LEGACY / "moving_pwl_v30000.osim").read_text()
    assert "<coordinate>elbow_flexion</coordinate>" in (LEGACY / "conditional_v20302.osim").read_text()


@pytest.mark.parametrize("name", FILES)
def test_old_layout_lengths_and_moment_arms_match_opensim(name):
    """OpenSim's reading of the muscles', coordinates' and bodies' properties (*_properties.json), and
    every muscle that loads (arm26: TRIlong waits for multi-wrap paths), every pose of the grid
    (7 x 7 for two coordinates, 25 for one): measured max difference 8.3e-16 m (lengths) and
    5.3e-16 m (moment arms); the issue asks 1e-6 m."""
    model = myodyn.load(LEGACY / name, skip_unsupported=True)
    grid = pd.read_csv(LEGACY / name.replace(".osim", "_pose_grid.csv"))
    assert set(model.muscle_names) | set(model.omitted) == {c.split("|")[0][len("/forceset/"):] for c in grid.columns
                                                             if c.endswith("|length")}
    assert len(model.muscle_names) >= 5 if name.startswith("arm26") else not model.omitted
    _assert_same_properties(model, json.loads((LEGACY / name.replace(".osim", "_properties.json")).read_text()))
    e_len, e_arm = _grid_errors(model, grid)
    assert e_len < 1e-14 and e_arm < 1e-14, (e_len, e_arm)      # measured 8.3e-16, 5.3e-16


@pytest.mark.parametrize("name", FILES)
def test_old_layout_loads_to_the_same_model_as_the_4x_file(name):
    stem = name.rsplit("_v", 1)[0]
    new = MODELS / f"{stem}.osim" if (MODELS / f"{stem}.osim").exists() else REF / "osim" / f"{stem}.osim"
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
    out, props = tmp_path / "grid.csv", tmp_path / "properties.json"
    code = (f"import sys; sys.path.insert(0, {str(REF)!r}); import opensim; opensim.Logger.setLevelString('error'); "
            f"import make_old_format as m; m.pose_grid({str(path)!r}, {str(out)!r}); "
            f"m.properties({str(path)!r}, {str(props)!r})")
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, timeout=600)
    model = myodyn.load(path, skip_unsupported=True)
    assert len(model.muscle_names) >= 5
    _assert_same_properties(model, json.loads(props.read_text()))
    e_len, e_arm = _grid_errors(model, pd.read_csv(out))
    assert e_len < 1e-14 and e_arm < 1e-14, (e_len, e_arm)      # measured 7.8e-16, 6.5e-16


def _assert_same_properties(model, info):
    """The muscles', coordinates' and bodies' properties as OpenSim 4.6 reads the old file (Vmax,
    Vmax0, damping of 2.x Thelen muscles ignored; minimum_activation 0.01 by default)."""
    values = dict(zip(model.parameters.names, model.parameter_values))
    for m in model.muscles:
        o = info["muscles"][m.name]
        for key in ("max_isometric_force", "optimal_fiber_length", "tendon_slack_length", "pennation_angle_at_optimal",
                    "max_contraction_velocity", "activation_time_constant", "deactivation_time_constant"):
            if key in o:
                assert values[f"/forceset/{m.name}/{key}"] == o[key], (m.name, key)
        if o["class"] != "Thelen2003Muscle":
            continue
        assert m.activation.minimum_activation == o["minimum_activation"]
        c = m.curves
        assert (c.fmax_tendon_strain, c.fmax_muscle_strain, c.kshape_active, c.kshape_passive, c.af, c.flen) == \
            (o["FmaxTendonStrain"], o["FmaxMuscleStrain"], o["KshapeActive"], o["KshapePassive"], o["Af"], o["Flen"])
    assert set(info["muscles"]) == set(model.muscle_names) | set(model.omitted)
    for c in model.skeleton.coordinates:
        o = info["coordinates"][c.name]
        assert (tuple(c.range), c.default_value, c.clamped, c.locked) == (tuple(o["range"]), o["default_value"],
                                                                          o["clamped"], o["locked"])
    for b in model.skeleton.bodies:
        o = info["bodies"][b.name]
        assert (b.mass, tuple(b.mass_center), tuple(b.inertia)) == (o["mass"], tuple(o["mass_center"]), tuple(o["inertia"]))


@pytest.mark.skipif(not CORE, reason="MYODYN_OPENSIM_CORE (an export of opensim-core's files) is not set")
def test_opensims_analyze_arm26_is_refused_as_opensim_refuses_it():
    path = Path(CORE) / "Applications/Analyze/tests/resources/arm26.osim"
    if not path.exists():
        pytest.skip(f"{path} not in MYODYN_OPENSIM_CORE")
    with pytest.raises(ModelError, match="minimum_activation 0 is below 0.01"):
        myodyn.load(path, skip_unsupported=True)


def test_renamed_old_types_are_read_under_their_46_names(tmp_path):
    """MusclePoint -> PathPoint and a MusclePointSet outside a GeometryPath (Muscle.cpp, <= 20301);
    GeneralizedForce -> CoordinateActuator (then refused by name, as any unsupported force)."""
    def old_points(s):
        s = s.replace("<GeometryPath>", "").replace("</GeometryPath>", "")
        s = s.replace("PathPointSet", "MusclePointSet").replace("<PathPoint ", "<MusclePoint ")
        return s.replace("</PathPoint>", "</MusclePoint>").replace("PathWrapSet", "MuscleWrapSet")
    p = _write(tmp_path, old_points, version="20301")
    ref = myodyn.load(LEGACY / "elbow1dof_Thelen2003Muscle_v30000.osim")
    assert dataclasses.replace(myodyn.load(p), source=ref.source) == ref
    p = _write(tmp_path, lambda s: s.replace("<ForceSet>\n\t\t\t<objects>", "<ForceSet>\n\t\t\t<objects><GeneralizedForce "
                                             "name='g'><coordinate>elbow_flexion</coordinate></GeneralizedForce>", 1))
    with pytest.raises(ModelError, match="CoordinateActuator 'g': force type not supported"):
        myodyn.load(p)


def test_moving_path_point_location_of_a_3x_file_is_dropped(tmp_path):
    """A 3.x MovingPathPoint carried a PathPoint's <location>; OpenSim 4.6 has no such property and
    takes an axis without a function as Constant 0 (MovingPathPoint::constructProperties)."""
    text = (LEGACY / "moving_v20302.osim").read_text()
    z = text[text.index("<ZAttachment>"):text.index("</ZAttachment>") + len("</ZAttachment>")]
    p = tmp_path / "moving_location.osim"
    p.write_text(text.replace(z, "<location>0.05 -0.02 0.03</location>"))
    model = myodyn.load(p)
    point = model.muscles[1].path.points[-1]
    assert point.functions[2] is None and point.location == (0.0, 0.0, 0.0)
    if not opensim_available():
        return
    out = tmp_path / "grid.csv"
    code = (f"import sys; sys.path.insert(0, {str(REF)!r}); import opensim; opensim.Logger.setLevelString('error'); "
            f"import make_old_format as m; m.pose_grid({str(p)!r}, {str(out)!r})")
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, timeout=600)
    e_len, e_arm = _grid_errors(model, pd.read_csv(out))
    assert e_len < 1e-14 and e_arm < 1e-14, (e_len, e_arm)


def test_moving_path_point_without_a_coordinate_is_refused_as_opensim_refuses_it(tmp_path):
    p = tmp_path / "moving_no_z.osim"
    p.write_text((LEGACY / "moving_v20302.osim").read_text().replace("<z_coordinate>elbow_flexion</z_coordinate>", ""))
    with pytest.raises(ModelError, match=r"MovingPathPoint 'extensor_p2': no <z_coordinate>: OpenSim 4.6 cannot connect"):
        myodyn.load(p)

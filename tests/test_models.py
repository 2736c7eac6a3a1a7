"""The models shipped in myodyn/models: the same files as ../shared/models, loaded by name or file name,
listed and copied out by ``myodyn models``."""
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

import myodyn
from myodyn.cli import main
from myodyn.errors import InputError, ModelError

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "models"
OSIM = [f"{family}_{cls}" for family in ("elbow1dof", "arm2dof")
        for cls in ("Thelen2003Muscle", "Millard2012EquilibriumMuscle", "DeGrooteFregly2016Muscle", "RigidTendonMuscle")]


def test_the_readme_models_are_shipped():
    assert set(myodyn.builtin_models()) == {"elbow", "arm2", "arm26", *OSIM}
    for name in OSIM + ["arm26"]:
        assert (myodyn.models.DIR / f"{name}.osim").is_file()


@pytest.mark.skipif(not SHARED.is_dir(), reason="../shared/models (the source of the shipped copies) is not beside the repository")
def test_shipped_copies_are_the_shared_files_bit_for_bit():
    shared = sorted(p.name for p in SHARED.glob("*.osim"))
    assert shared == sorted(p.name for p in myodyn.models.DIR.glob("*.osim"))
    for name in shared:
        assert (myodyn.models.DIR / name).read_bytes() == (SHARED / name).read_bytes(), name


def test_arm26_keeps_its_credits_and_ships_its_licence_note():
    root = ET.parse(myodyn.models.DIR / "arm26.osim").getroot()
    credits = root.findtext("Model/credits")
    assert "Holzbaur" in credits and "CCBY 3.0" in credits
    note = (myodyn.models.DIR / "LICENSE-arm26").read_text()
    assert "CC BY 3.0" in note and "Holzbaur" in note and "creativecommons.org/licenses/by/3.0" in note


@pytest.mark.parametrize("name", ["arm26", "elbow1dof_Thelen2003Muscle", "arm2dof_RigidTendonMuscle", "elbow"])
def test_load_by_name_and_by_file_name_is_the_shipped_file(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)                      # nothing of that name here
    p = myodyn.models.path(name)
    direct = myodyn.load(p)
    assert myodyn.load(name) == direct
    assert myodyn.load(p.name) == direct             # "arm26.osim" with no such file in the folder


def test_a_file_in_the_working_directory_wins(tmp_path, monkeypatch):
    text = (myodyn.models.DIR / "elbow1dof_Thelen2003Muscle.osim").read_text()
    assert text.count("<max_isometric_force>600</max_isometric_force>") == 1
    (tmp_path / "elbow1dof_Thelen2003Muscle.osim").write_text(
        text.replace("<max_isometric_force>600</max_isometric_force>", "<max_isometric_force>300</max_isometric_force>"))
    monkeypatch.chdir(tmp_path)
    local = myodyn.load("elbow1dof_Thelen2003Muscle.osim")
    assert local.muscles[0].max_isometric_force == 300.0
    assert myodyn.load("elbow1dof_Thelen2003Muscle").muscles[0].max_isometric_force == 600.0   # the name: shipped


def test_a_path_with_a_folder_does_not_fall_back_to_the_shipped_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ModelError, match=r"sub/arm26.osim: no such model file.*arm26"):
        myodyn.load("sub/arm26.osim")


def test_models_lists_each_model_on_one_line(capsys):
    assert main(["models"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split()[0] for ln in lines] == myodyn.builtin_models()
    for ln in lines:
        name, kind = ln.split()[:2]
        model = myodyn.load(name)
        assert kind == myodyn.models.path(name).suffix[1:]
        assert f"coordinates {', '.join(model.coordinate_names)};" in ln
        assert f"{len(model.muscle_names)} muscles ({', '.join(model.muscle_names)})" in ln
        if kind == "osim":
            tags = {el.tag for el in ET.parse(myodyn.models.path(name)).getroot().find("Model/ForceSet/objects")
                    if el.tag.endswith("Muscle")}
            assert ln.endswith(": " + ", ".join(sorted(tags))), ln
        else:
            assert ln.endswith("Thelen2003 curves, FiberLength"), ln


def test_models_copy_writes_the_files_and_never_overwrites_without_force(tmp_path, capsys):
    out = tmp_path / "mine"
    assert main(["models", "--copy", str(out)]) == 0
    shipped = [p.name for p in myodyn.models.files()] + ["LICENSE-arm26"]
    assert sorted(p.name for p in out.iterdir()) == sorted(shipped)
    for name in shipped:
        assert (out / name).read_bytes() == (myodyn.models.DIR / name).read_bytes()
    import dataclasses
    shipped_arm26 = myodyn.load("arm26")
    assert dataclasses.replace(myodyn.load(out / "arm26.osim"), source=shipped_arm26.source) == shipped_arm26
    (out / "elbow.yaml").write_text("edited")
    assert main(["models", "--copy", str(out), "elbow", "arm26"]) == 2
    err = capsys.readouterr().err
    assert re.search(r"models --copy: .*mine/elbow\.yaml, .*mine/arm26\.osim, .*mine/LICENSE-arm26 already exist",
                     err), err
    assert (out / "elbow.yaml").read_text() == "edited"                   # nothing written
    assert main(["models", "--copy", str(out), "elbow", "--force"]) == 0
    assert (out / "elbow.yaml").read_bytes() == (myodyn.models.DIR / "elbow.yaml").read_bytes()
    with pytest.raises(InputError, match="'nope' is not a shipped model; shipped: arm2, arm26"):
        myodyn.models.copy(out, ["nope"])
    assert main(["models", "elbow"]) == 2                              # names only go with --copy
    assert "names and --force go with --copy DIR" in capsys.readouterr().err


def test_cli_simulates_a_shipped_model_by_name(tmp_path):
    out = tmp_path / "out.csv"
    assert main(["simulate", "elbow1dof_RigidTendonMuscle", "--t-end", "0.05", "--init", "elbow_flexion=30deg",
                 "--dt", "0.01", "--out", str(out)]) == 0
    assert out.read_text().startswith("time,")


def test_a_study_file_names_a_shipped_model_by_file_name(tmp_path):
    from myodyn.study import study_from_dict
    study = study_from_dict({"model": "elbow1dof_Thelen2003Muscle.osim",
                             "task": {"simulate": {"t_end": 0.1, "excitations": {"flexor": 0.2}}},
                             "outcomes": ["peak_angle"]}, base_dir=tmp_path)
    assert study.model_ref == str(myodyn.models.path("elbow1dof_Thelen2003Muscle"))


def test_no_test_or_benchmark_reads_models_from_shared():
    """Every test and script uses the shipped models (conftest.MODELS / myodyn.models.DIR), so they run
    wherever myodyn is installed; only this file compares with ../shared/models. A test merged from a
    branch that still says ``parents[2] / "shared" / "models"``: replace it with ``myodyn.models.DIR``."""
    pattern = re.compile(r'''["']shared["']\s*/\s*["']models["']|shared/models/''')
    offenders = [str(p.relative_to(ROOT)) for d in ("tests", "benchmarks", "examples") for p in (ROOT / d).rglob("*.py")
                 if p.name != "test_models.py" and pattern.search(p.read_text())]
    assert not offenders

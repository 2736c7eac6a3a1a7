"""Bad input gets a typed error that names the file, the field and what is allowed."""
import math
import re

import pytest
import yaml

import myodyn
from myodyn.errors import InputError, ModelError
from myodyn.io import read_excitations


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_unknown_muscle_in_excitation_file(tmp_path, elbow):
    p = _write(tmp_path, "exc.csv", "time,flexor,biceps\n0,0.1,0.2\n1,0.1,0.2\n")
    with pytest.raises(InputError, match=r"exc\.csv: column 'biceps' is not a muscle of model elbow; muscles are flexor, extensor"):
        read_excitations(p, elbow)
    with pytest.raises(InputError, match="biceps"):
        myodyn.simulate(elbow, str(p), t_end=0.5)


def test_excitation_outside_unit_interval_in_file(tmp_path, elbow):
    p = _write(tmp_path, "exc.csv", "time,flexor\n0,0.1\n0.5,1.2\n1,0.1\n")
    with pytest.raises(InputError, match=r"exc\.csv: column 'flexor', row 3 \(t = 0\.5 s\): excitation 1\.2 is outside the allowed range \[0, 1\]"):
        read_excitations(p, elbow)


def test_excitation_signal_outside_unit_interval(elbow):
    with pytest.raises(InputError, match=r"excitation of flexor must stay in \[0, 1\]; it reaches \[0\.2, 1\.2\]"):
        myodyn.simulate(elbow, {"flexor": myodyn.Sine(0.7, 0.5, 1.0)}, t_end=1.0)
    with pytest.raises(InputError, match=r"excitation of extensor must stay in \[0, 1\]"):
        myodyn.simulate(elbow, {"extensor": -0.1}, t_end=1.0)


def test_non_increasing_time(tmp_path, elbow):
    p = _write(tmp_path, "exc.csv", "time,flexor\n0,0.1\n0.5,0.2\n0.5,0.3\n")
    with pytest.raises(InputError, match=r"exc\.csv: column 'time' must increase strictly; row 4 \(t = 0\.5 s\) does not come after row 3"):
        read_excitations(p, elbow)
    with pytest.raises(InputError, match="time must increase strictly"):
        myodyn.PiecewiseLinear((0.0, 0.2, 0.1), (0.1, 0.1, 0.1))


def test_missing_time_column_and_bad_numbers(tmp_path, elbow):
    with pytest.raises(InputError, match=r"no 'time' column"):
        read_excitations(_write(tmp_path, "a.csv", "t,flexor\n0,0.1\n"), elbow)
    with pytest.raises(InputError, match=r"b\.csv: row 3: not all values are numbers"):
        read_excitations(_write(tmp_path, "b.csv", "time,flexor\n0,0.1\n1,abc\n"), elbow)
    with pytest.raises(InputError, match="not found"):
        read_excitations(tmp_path / "missing.csv", elbow)


def _elbow_doc():
    from importlib import resources
    return yaml.safe_load((resources.files("myodyn.models") / "elbow.yaml").read_text())


@pytest.mark.parametrize("edit,match", [
    (lambda d: d["bodies"]["forearm"].update(mass=-1.5), r"bodies\.forearm: body forearm: mass must be > 0 kg, got -1\.5"),
    (lambda d: d["muscles"]["flexor"].update(optimal_fiber_length=-0.14),
     r"muscles\.flexor: flexor: optimal_fiber_length must be > 0 m, got -0\.14"),
    (lambda d: d["muscles"]["extensor"].update(tendon_slack_length=0),
     r"muscles\.extensor: extensor: tendon_slack_length must be > 0 m, got 0"),
    (lambda d: d["muscles"]["flexor"].update(max_force=3), r"muscles\.flexor: unknown field\(s\) \['max_force'\]"),
    (lambda d: d["muscles"]["flexor"]["path"][1].update(body="humerus"),
     r"muscles\.flexor\.path\[1\]\.body: unknown body 'humerus'"),
    (lambda d: d["passive_forces"]["elbow_limit"].update(transition="5 furlongs"),
     r"passive_forces\.elbow_limit\.transition: unit 'furlongs' not understood; allowed: rad or deg"),
    (lambda d: d["muscles"]["flexor"].update(curves="hill1938"), r"muscles\.flexor\.curves\.set: unknown curve set 'hill1938'"),
    (lambda d: d["muscles"]["flexor"].update(formulation="springy"), r"muscles\.flexor\.formulation: unknown formulation 'springy'; allowed"),
    (lambda d: d["muscle_defaults"]["activation"].update(activation_time_constant=-0.01),
     r"muscles\.(flexor|extensor)\.activation: first_order activation: activation_time_constant must be > 0 s, got -0\.01"),
])
def test_bad_model_file_names_file_and_field(tmp_path, edit, match):
    doc = _elbow_doc()
    edit(doc)
    p = tmp_path / "bad_elbow.yaml"
    p.write_text(yaml.safe_dump(doc))
    with pytest.raises(ModelError, match=re.escape(str(p)) + ": " + match):
        myodyn.load(p)


def test_pose_without_muscle_equilibrium(tmp_path):
    doc = _elbow_doc()
    doc["muscles"]["flexor"]["tendon_slack_length"] = 0.5      # longer than the whole musculotendon
    p = tmp_path / "slack.yaml"
    p.write_text(yaml.safe_dump(doc))
    model = myodyn.load(p)
    with pytest.raises(ModelError, match=r"slack\.yaml: muscle flexor at elbow_flexion=30\.0 deg \(l_MT = 0\.3107 m, "
                                         r"activation 0\.1\): no muscle equilibrium exists"):
        myodyn.simulate(model, {"flexor": 0.1}, t_end=0.1, initial={"elbow_flexion": math.radians(30)})


def test_unknown_names_and_bad_options(elbow):
    with pytest.raises(InputError, match="excitations: unknown muscle 'biceps'; the model's muscles are flexor, extensor"):
        myodyn.simulate(elbow, {"biceps": 0.1}, t_end=0.1)
    with pytest.raises(InputError, match="unknown state 'shoulder'"):
        myodyn.simulate(elbow, {}, t_end=0.1, initial={"shoulder": 0.1})
    with pytest.raises(InputError, match="t_end must be a positive number of seconds"):
        myodyn.simulate(elbow, {}, t_end=-1)
    with pytest.raises(InputError, match=r"output_dt must be in \(0, t_end"):
        myodyn.simulate(elbow, {}, t_end=0.1, output_dt=0)
    with pytest.raises(InputError, match="need 0 < rtol < 1"):
        myodyn.Adaptive(rtol=2.0)
    with pytest.raises(InputError, match="must be a whole number of steps"):
        myodyn.simulate(elbow, {}, t_end=0.1, integrator=myodyn.RK4(step=0.03))
    with pytest.raises(ModelError, match="no such model file, and not a built-in model"):
        myodyn.load("no_such_model")

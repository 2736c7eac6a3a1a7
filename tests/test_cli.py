"""The command line as people expect it (issue 13, items 2 and 4): units on every physical quantity,
--version, defaults and units in --help, a description per subcommand, track --tol/--max-iter."""
import argparse
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from myodyn import quantities
from myodyn.cli import _parse_init, _parse_reserves, build_parser, main
from myodyn.errors import InputError

ROOT = Path(__file__).resolve().parents[1]


# -- units ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("text, kind, si", [
    ("30deg", "angle", math.radians(30)), ("0.52rad", "angle", 0.52), ("-1e1 deg", "angle", math.radians(-10)),
    ("30deg/s", "angular_speed", math.radians(30)), ("2rad/s", "angular_speed", 2.0),
    ("10cm", "length", 0.1), ("12mm", "length", 0.012), ("0.1m", "length", 0.1),
    ("0.5", "dimensionless", 0.5), ("500ms", "time", 0.5), ("1.5", "time", 1.5), ("2s", "time", 2.0),
    ("6", "frequency", 6.0), ("6Hz", "frequency", 6.0), ("10N*m", "moment", 10.0), ("3", "moment", 3.0)])
def test_quantities_convert_to_si(text, kind, si):
    assert quantities.parse(text, kind, "--x") == pytest.approx(si, rel=1e-15)


@pytest.mark.parametrize("text, kind, needles", [
    ("30", "angle", ["--x", "'30'", "no unit", "30deg", "0.52rad", "30rad is 1719deg"]),
    ("30deg/s", "angle", ["deg/s is the unit of an angular speed", "this is an angle", "30deg or 0.52rad"]),
    ("30deg", "angular_speed", ["deg is the unit of an angle", "deg/s", "rad/s"]),
    ("1", "angular_speed", ["no unit", "30deg/s or 0.52rad/s"]),
    ("0.1", "length", ["no unit", "m, cm, mm"]),
    ("0.3deg", "dimensionless", ["dimensionless", "plain number"]),
    ("1deg", "time", ["deg is the unit of an angle", "this is a time", "s, ms"]),
    ("3x", "angle", ["unknown unit 'x'"]), ("thirty", "angle", ["not a number"]), ("inf", "time", ["not a number"])])
def test_quantities_errors_name_option_value_and_allowed(text, kind, needles):
    with pytest.raises(InputError) as e:
        quantities.parse(text, kind, "--x")
    for n in needles:
        assert n in str(e.value)


def test_init_units_by_state_kind(elbow):
    got = _parse_init(["elbow_flexion=30deg", "elbow_flexion/speed=-10deg/s", "flexor/activation=0.2",
                       "/forceset/extensor/fiber_length=9cm"], elbow)
    assert got == pytest.approx({"elbow_flexion": math.radians(30), "elbow_flexion/speed": math.radians(-10),
                                 "flexor/activation": 0.2, "/forceset/extensor/fiber_length": 0.09}, rel=1e-15)
    for item, needle in (("elbow_flexion=30", "30deg or 0.52rad"), ("elbow_flexion/speed=30deg", "deg/s"),
                         ("flexor/fiber_length=0.1", "m, cm, mm"), ("flexor/activation=20%", "dimensionless"),
                         ("wrist=3deg", "unknown state 'wrist'")):
        with pytest.raises(InputError, match=re.escape(f"--init {item}")) as e:
            _parse_init([item], elbow)
        assert needle in str(e.value)


def test_simulate_cli_reads_angle_and_speed_units(tmp_path, capsys):
    """The converted values reach the simulation: the first row holds 30 deg and -20 deg/s."""
    out = tmp_path / "o.csv"
    assert main(["simulate", "elbow", "--t-end", "20ms", "--dt", "0.01", "--init", "elbow_flexion=30deg",
                 "--init", "elbow_flexion/speed=-20deg/s", "--out", str(out)]) == 0
    rows = np.genfromtxt(out, delimiter=",", names=True)
    assert rows["time"][-1] == pytest.approx(0.02, abs=1e-12)
    # the CSV holds 10 digits
    assert rows["jointsetelbowelbow_flexionvalue"][0] == pytest.approx(math.radians(30), rel=1e-9)
    assert rows["jointsetelbowelbow_flexionspeed"][0] == pytest.approx(math.radians(-20), rel=1e-9)
    assert main(["simulate", "elbow", "--t-end", "0.1", "--init", "elbow_flexion=30", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--init elbow_flexion=30" in err and "30deg" in err and "0.52rad" in err


@pytest.mark.parametrize("argv, needle", [
    (["simulate", "elbow", "--t-end", "1deg"], "argument --t-end: '1deg': deg is the unit of an angle"),
    (["simulate", "elbow", "--t-end", "1", "--dt", "x"], "argument --dt: 'x' is not a number"),
    (["inverse", "elbow", "--motion", "m.mot", "--cutoff", "6deg"], "argument --cutoff: '6deg'")])
def test_option_units_checked_by_argparse(argv, needle, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    assert needle in capsys.readouterr().err


def test_reserves_units():
    assert _parse_reserves(["10N*m"]) == 10.0
    assert _parse_reserves(["elbow_flexion=5Nm", "shoulder=2"]) == {"elbow_flexion": 5.0, "shoulder": 2.0}
    with pytest.raises(InputError, match=r"--reserves elbow_flexion=5deg: '5deg': deg is the unit of an angle"):
        _parse_reserves(["elbow_flexion=5deg"])


# -- version, help ---------------------------------------------------------------------------------
def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    version = re.search(r'^version = "(.+)"', (ROOT / "pyproject.toml").read_text(), re.M).group(1)
    assert capsys.readouterr().out.strip() == f"myodyn {version}"


def _subparsers():
    ap = build_parser()
    sub = next(a for a in ap._actions if isinstance(a, argparse._SubParsersAction))
    return ap, sub


def test_every_subcommand_has_a_one_line_description():
    ap, sub = _subparsers()
    helps = {a.dest: a.help for a in sub._choices_actions}
    assert set(helps) == set(sub.choices)
    for name, p in sub.choices.items():
        assert helps[name] and "\n" not in helps[name], name
        assert p.description == helps[name], name
        assert helps[name] in " ".join(p.format_help().split()), name


#: options that are physical quantities, and the unit their help must name
UNITS = {("simulate", "t_end"): "s", ("simulate", "dt"): "s", ("simulate", "step"): "s", ("simulate", "init"): "deg",
         ("simulate", "rtol"): "dimensionless", ("simulate", "atol"): "SI unit", ("inverse", "cutoff"): "Hz",
         ("inverse", "reserves"): "N m", ("inverse", "exponent"): "dimensionless", ("track", "tol"): "dimensionless"}


def test_help_shows_every_default_and_unit():
    """Each subcommand's --help as printed: an option with a default shows its value; an option
    without one says what happens when it is left out; physical quantities name their unit."""
    ap, sub = _subparsers()
    checked = 0
    for name, p in sub.choices.items():
        text = " ".join(p.format_help().split())
        for a in p._actions:
            if a.option_strings == ["-h", "--help"] or not a.option_strings or a.required or a.nargs == 0:
                continue
            rendered = " ".join((a.help % {"default": a.default} if "%" in a.help else a.help).split())
            assert rendered in text, (name, a.dest)
            assert "default" in rendered, f"myodyn {name} {a.option_strings[0]}: no default in its help"
            if a.default not in (None, []):
                assert str(a.default) in rendered, f"myodyn {name} {a.option_strings[0]}: default {a.default} not shown"
            if (name, a.dest) in UNITS:
                assert UNITS[name, a.dest] in rendered, (name, a.dest)
            checked += 1
    assert checked >= 25
    assert {(n, a.dest) for n, p in sub.choices.items() for a in p._actions} >= set(UNITS)


def test_track_help_defaults_are_the_problems():
    from myodyn.tracking import TrackingProblem
    _, sub = _subparsers()
    helps = {a.dest: " ".join(a.help.split()) for a in sub.choices["track"]._actions}
    for name in ("mesh", "scheme", "tol", "max_iter"):
        shown = re.search(r"\(default ([^ ,)]+)", helps[name]).group(1)
        want = getattr(TrackingProblem, name)
        assert (shown == want) if isinstance(want, str) else (float(shown) == want), (name, shown, want)


# -- track --tol / --max-iter --------------------------------------------------------------------
def test_track_tol_and_max_iter_override_the_problem_file(tmp_path, capsys):
    t = np.linspace(0, 0.4, 21)
    (tmp_path / "t.csv").write_text("time,elbow_flexion\n" + "\n".join(f"{a:g},{0.5 + 0.5 * a:.9g}" for a in t))
    (tmp_path / "p.yaml").write_text("solver: {mesh: 8, tol: 1e-8, max_iter: 500}\n")
    rep = tmp_path / "r.json"
    code = main(["track", "elbow", "--target", str(tmp_path / "t.csv"), "--problem", str(tmp_path / "p.yaml"),
                 "--tol", "1e-3", "--max-iter", "2", "--quiet", "--out", str(tmp_path / "s.csv"), "--report", str(rep)])
    out = capsys.readouterr().out
    report = json.loads(rep.read_text())
    assert report["tol"] == 1e-3 and report["max_iter"] == 2
    # the elbow's first-order activation: a continuation of 5 NLPs, each capped at 2 iterations
    assert report["final_stage_iterations"] <= 2 and report["iterations"] <= 2 * len(report["continuation"])
    assert code == 1 and not report["converged"]
    assert "solver settings: tol 0.001 (command line), max_iter 2 (command line)" in out
    assert re.search(r"replay: myodyn simulate elbow --excitations \S+s.csv --t-end 0.4 --init elbow_flexion=28.6479deg\)",
                     out)                                  # the target's first row, 0.5 rad, in the units --init takes
    code = main(["track", "elbow", "--target", str(tmp_path / "t.csv"), "--problem", str(tmp_path / "p.yaml"),
                 "--max-iter", "1", "--quiet", "--out", str(tmp_path / "s.csv"), "--report", str(rep)])
    assert "tol 1e-08 (problem file), max_iter 1 (command line)" in capsys.readouterr().out
    assert json.loads(rep.read_text())["tol"] == 1e-8


@pytest.mark.parametrize("extra, needle", [(["--method", "pattern", "--tol", "1e-3"], "--method pattern stops on"),
                                           (["--tol", "2"], "--tol 2: the solver tolerance must be a number in (0, 1)"),
                                           (["--max-iter", "0"], "--max-iter 0: the iteration cap")])
def test_track_solver_flags_checked(tmp_path, capsys, extra, needle):
    (tmp_path / "t.csv").write_text("time,elbow_flexion\n0,0.5\n1,0.6\n")
    assert main(["track", "elbow", "--target", str(tmp_path / "t.csv"), *extra]) == 2
    assert needle in capsys.readouterr().err


# -- messages (item 6) ---------------------------------------------------------------------------
def test_result_of_another_model_as_excitations_names_its_states(tmp_path, elbow):
    """A result table of arm2 given to the elbow: its state columns are named as states, not as
    unknown muscles; a plain unknown column still says it is not a muscle."""
    import myodyn
    from myodyn.io.excitations import read_excitations

    arm2 = myodyn.load("arm2")
    r = myodyn.simulate(arm2, {"BIClong": 0.2}, t_end=0.02, output_dt=0.01)
    r.write(tmp_path / "arm2.sto")
    with pytest.raises(InputError, match=r"column '/jointset/shoulder/shoulder_elevation/value' is the angle state of "
                                         r"coordinate shoulder_elevation, not an excitation, and model elbow has no "
                                         r"such state \(a result table of another model\?\)"):
        read_excitations(tmp_path / "arm2.sto", elbow)
    for col, what in (("/forceset/TRIlong/activation", "the activation state of muscle TRIlong"),
                      ("/forceset/BRA/fiber_length", "the fiber length state of muscle BRA"),
                      ("/jointset/shoulder/shoulder_elevation/speed",
                       "the speed state of coordinate shoulder_elevation")):
        (tmp_path / "e.csv").write_text(f"time,flexor,{col}\n0,0.1,0.2\n1,0.1,0.2\n")
        with pytest.raises(InputError, match=re.escape(f"column '{col}' is {what}, not an excitation")) as e:
            read_excitations(tmp_path / "e.csv", elbow)
        assert "muscles flexor, extensor" in str(e.value) and "is not a muscle" not in str(e.value)
    (tmp_path / "e.csv").write_text("time,biceps\n0,0.1\n1,0.1\n")
    with pytest.raises(InputError, match="column 'biceps' is not a muscle of model elbow; muscles are flexor, ext"):
        read_excitations(tmp_path / "e.csv", elbow)

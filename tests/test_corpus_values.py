"""A corpus of bad values and numerical faults (issue 16, items 1-3), each with what it must give.

Every case is one bad input, tried as a careless or hostile user would, with the error type (or
warning) and the message fragment it must produce: a clear error naming the source, the field, the
value and the rule; a warning for a doubtful but usable value; a report flagged failed for a
result that is not to be trusted. None may end in a traceback, a hang or a silently "ok" result.
The kinds: ``parameters=`` overrides, initial values (API and ``--init``), command-line options,
YAML model files, .osim files, study modifiers, tracking problems, output files, numerical faults.
"""
import math
import re
import warnings

import numpy as np
import pytest
import yaml

import myodyn
from myodyn import cli
from myodyn.errors import InputError, ModelError
from myodyn.validate import MyodynWarning

ELBOW_OSIM = "elbow1dof_Millard2012EquilibriumMuscle"


@pytest.fixture(scope="module")
def elbow():
    return myodyn.load("elbow")


def _raises(error, fragment, fn, *args, **kwargs):
    with pytest.raises(error, match=re.escape(fragment)):
        fn(*args, **kwargs)


def _warns(fragment, fn, *args, **kwargs):
    with pytest.warns(MyodynWarning, match=re.escape(fragment)):
        return fn(*args, **kwargs)


def _cli(argv, capsys):
    """(exit code, stderr) of ``myodyn ARGV`` run in this process (argparse's errors exit 2)."""
    try:
        code = cli.main(argv)
    except SystemExit as e:
        code = e.code
    return code, capsys.readouterr().err


# -- parameters= overrides -------------------------------------------------------------------------
PARAMETERS = [
    ({"flexor/max_isometric_force": -380.0}, "parameters['flexor/max_isometric_force']: max_isometric_force must be > 0 N, got -380"),
    ({"flexor/max_isometric_force": 0.0}, "max_isometric_force must be > 0 N, got 0"),
    ({"flexor/optimal_fiber_length": -0.1}, "optimal_fiber_length must be > 0 m, got -0.1"),
    ({"extensor/tendon_slack_length": float("nan")}, "tendon_slack_length must be > 0 m, got nan"),
    ({"flexor/max_contraction_velocity": float("inf")}, "max_contraction_velocity must be > 0 l_M_opt/s, got inf"),
    ({"flexor/pennation_angle_at_optimal": 1.6}, "pennation_angle_at_optimal must be in [0, pi/2) rad, got 1.6"),
    ({"flexor/pennation_angle_at_optimal": -0.1}, "pennation_angle_at_optimal must be in [0, pi/2) rad, got -0.1"),
    ({"flexor/activation_time_constant": -0.01}, "activation_time_constant must be > 0 s, got -0.01"),
    ({"flexor/deactivation_time_constant": 0.0}, "deactivation_time_constant must be > 0 s, got 0"),
    ({"flexor/max_isometric_force": "strong"}, "expected a number (SI units), got 'strong'"),
    ({"flexor/max_isometric_force": None}, "expected a number (SI units), got None"),
    ({"flexor/strength": 1.0}, "unknown parameter 'flexor/strength'"),
]


@pytest.mark.parametrize("overrides, fragment", PARAMETERS)
def test_parameters_simulate(elbow, overrides, fragment):
    """Before: a negative max_isometric_force ran, "ok", with a muscle that pushes (-380 N)."""
    _raises(InputError, fragment, myodyn.simulate, elbow, {"flexor": 0.2}, t_end=0.05, parameters=overrides)


def test_parameters_other_entry_points(elbow, tmp_path):
    from myodyn.simulate import simulate_batch
    bad = {"flexor/max_isometric_force": -380.0}
    _raises(InputError, "max_isometric_force must be > 0 N, got -380", simulate_batch, elbow, t_end=0.05, parameters=[bad])
    P = np.tile(elbow.parameter_values, (3, 1))
    P[2, 1] = -0.14
    _raises(InputError, "parameters[2, 1] (/forceset/flexor/optimal_fiber_length): optimal_fiber_length must be > 0 m, "
            "got -0.14", simulate_batch, elbow, t_end=0.05, parameters=P)
    t = np.linspace(0, 1, 51)
    motion = tmp_path / "motion.csv"
    motion.write_text("time,elbow_flexion\n" + "".join(f"{a},{0.8 + 0.3 * math.sin(2 * math.pi * a)}\n" for a in t))
    _raises(InputError, "max_isometric_force must be > 0 N, got -380", myodyn.inverse, elbow, motion, parameters=bad)
    from myodyn.tracking import TrackingProblem, minimum_jerk, track
    problem = TrackingProblem(target=minimum_jerk("elbow_flexion", 0.5, 1.0, 0, 0.5), parameters=bad)
    _raises(InputError, "field 'parameters'", track, elbow, problem)


# -- initial values (API) ----------------------------------------------------------------------------
INITIAL = [
    ({"flexor/activation": -5.0}, "initial value of flexor/activation: activation must be in [0, 1], got -5"),
    ({"flexor/activation": 1.5}, "activation must be in [0, 1], got 1.5"),
    ({"flexor/fiber_length": -1.0}, "initial value of flexor/fiber_length: fiber_length must be > 0 m, got -1"),
    ({"flexor/fiber_length": 0.0}, "fiber_length must be > 0 m, got 0"),
    ({"elbow_flexion": float("nan")}, "initial value of elbow_flexion: value must be finite rad, got nan"),
    ({"elbow_flexion/speed": float("inf")}, "speed must be finite rad/s, got inf"),
    ({"elbow_flexion": "30deg"}, "expected a number (SI units), got '30deg'"),
    ({"activation": 0.5}, "unknown state 'activation'"),
]


@pytest.mark.parametrize("initial, fragment", INITIAL)
def test_initial_values(elbow, initial, fragment):
    """Before: activation -5 and fiber length -1 m ran, "ok"."""
    _raises(InputError, fragment, myodyn.simulate, elbow, t_end=0.05, initial=initial)


def test_initial_angle_outside_range_warns(elbow):
    """Before: 400 deg (the elbow's range is 0..150 deg) ran without a word."""
    r = _warns("initial value of elbow_flexion: 400 deg is outside the range of elbow_flexion, [0, 150] deg",
               myodyn.simulate, elbow, t_end=0.05, initial={"elbow_flexion": math.radians(400)})
    assert r.report.success
    with warnings.catch_warnings():
        warnings.simplefilter("error", MyodynWarning)
        _raises(MyodynWarning, "outside the range", myodyn.simulate, elbow, t_end=0.05,
                initial={"elbow_flexion": math.radians(-10)})


def test_tendon_force_state_must_be_nonnegative():
    m = myodyn.load("elbow1dof_DeGrooteFregly2016Muscle")
    _raises(InputError, "normalized_tendon_force must be >= 0, got -0.5", myodyn.simulate, m, {"flexor": 0.1},
            t_end=0.05, initial={"flexor/normalized_tendon_force": -0.5})


# -- --init on the command line ----------------------------------------------------------------------
INIT = [
    ("elbow_flexion=30deg/s", "deg/s is the unit of an angular speed, but this is an angle"),
    ("elbow_flexion=30", "has no unit; an angle needs one"),
    ("elbow_flexion/speed=30deg", "deg is the unit of an angle, but this is an angular speed"),
    ("elbow_flexion=30furlongs", "unknown unit 'furlongs'"),
    ("flexor/activation=-5", "activation must be in [0, 1], got -5"),
    ("flexor/activation=0.5deg", "this value is dimensionless"),
    ("flexor/fiber_length=-1m", "fiber_length must be > 0 m, got -1"),
    ("flexor/fiber_length=0.1", "has no unit; a length needs one"),
    ("elbow_flexion", "expected NAME=VALUE"),
    ("wrist=10deg", "unknown state 'wrist'"),
]


@pytest.mark.parametrize("item, fragment", INIT)
def test_cli_init(item, fragment, capsys, tmp_path):
    code, err = _cli(["simulate", "elbow", "--t-end", "0.05", "--init", item, "--out", str(tmp_path / "o.csv"),
                      "--quiet"], capsys)
    assert code == 2 and fragment in err and "Traceback" not in err
    assert not (tmp_path / "o.csv").exists()


def test_cli_init_outside_range_warns_or_fails_with_strict(capsys, tmp_path):
    args = ["simulate", "elbow", "--t-end", "0.05", "--init", "elbow_flexion=400deg", "--out", str(tmp_path / "o.csv"),
            "--quiet"]
    code, err = _cli(args, capsys)
    assert code == 0 and "myodyn: warning:" in err and "400 deg is outside the range of elbow_flexion" in err
    code, err = _cli(args + ["--strict"], capsys)
    assert code == 2 and "myodyn: error (--strict):" in err and "400 deg is outside the range" in err


# -- command-line options ------------------------------------------------------------------------------
OPTIONS = [
    (["simulate", "elbow", "--t-end", "0.05", "--rtol", "-1e-6"], "--rtol must be a number in (0, 1), e.g. 1e-6; got -1e-6"),
    (["simulate", "elbow", "--t-end", "0.05", "--rtol", "0"], "--rtol must be a number in (0, 1)"),
    (["simulate", "elbow", "--t-end", "0.05", "--rtol", "2"], "--rtol must be a number in (0, 1)"),
    (["simulate", "elbow", "--t-end", "0.05", "--rtol", "nan"], "--rtol must be a number in (0, 1)"),
    (["simulate", "elbow", "--t-end", "0.05", "--atol", "-1"], "--atol must be a number > 0"),
    (["simulate", "elbow", "--t-end", "0.05", "--atol", "inf"], "--atol must be a number > 0"),
    (["simulate", "elbow", "--t-end", "-1"], "t_end must be a positive number of seconds, got -1"),
    (["track", "elbow", "--tol", "-1e-6"], "--tol -1e-06: the solver tolerance must be a number in (0, 1)"),
    (["study", "s.yaml", "--out", "o", "--workers", "0"], "--workers must be an integer >= 1 (1: in this process), got 0"),
    (["study", "s.yaml", "--out", "o", "--workers", "-2"], "--workers must be an integer >= 1 (1: in this process), got -2"),
    (["study", "s.yaml", "--out", "o", "--workers", "two"], "'two' is not an integer"),
    (["study", "s.yaml", "--out", "o", "--scheduler", "localhost:8786"], "is not a Dask scheduler address"),
    (["study", "s.yaml", "--out", "o", "--scheduler", "tcp//host"], "is not a Dask scheduler address"),
]


@pytest.mark.parametrize("argv, fragment", OPTIONS)
def test_cli_options(argv, fragment, capsys, tmp_path, monkeypatch):
    """Before: --workers 0/-2 ran serially without a word; --rtol -1e-6 "expected one argument"."""
    monkeypatch.chdir(tmp_path)
    code, err = _cli(argv, capsys)
    assert code == 2 and fragment in err and "Traceback" not in err, err


def test_study_execution_arguments_checked_before_work(tmp_path):
    from myodyn.study.execute import check_execution
    for workers in (0, -2, 1.5, True, "4"):
        _raises(InputError, "workers must be an integer >= 1", check_execution, workers, None)
    _raises(InputError, "is not a Dask scheduler address", check_execution, None, "8786")
    check_execution(2, "tcp://10.0.0.1:8786")
    check_execution(None, None)


# -- YAML model files ---------------------------------------------------------------------------------
def _elbow_doc():
    from importlib import resources
    return yaml.safe_load((resources.files("myodyn.models") / "elbow.yaml").read_text())


def _forearm(d, **kw):
    d["bodies"]["forearm"].update(kw)


YAML = [
    (lambda d: _forearm(d, mass=-1.5), "bodies.forearm: body forearm: mass must be > 0 kg, got -1.5"),
    (lambda d: _forearm(d, mass=float("nan")), "bodies.forearm.mass: must be finite"),
    (lambda d: _forearm(d, inertia=[0.01, 0.01, 0.01, 0.02, 0, 0]), "is not positive semi-definite"),
    (lambda d: _forearm(d, inertia=[-0.01, 0.01, 0.01, 0, 0, 0]), "principal moments of inertia must be >= 0 kg m^2"),
    (lambda d: _forearm(d, inertia=[float("inf"), 0.01, 0.01, 0, 0, 0]), "bodies.forearm.inertia[0]: must be finite"),
    (lambda d: _forearm(d, mass_center=[0.16, float("nan"), 0]), "bodies.forearm.mass_center[1]: must be finite"),
    (lambda d: d.update(gravity=[0, float("nan"), 0]), "gravity[1]: must be finite"),
    (lambda d: d["muscles"]["flexor"]["path"][0].update(location=[float("inf"), 0, 0]),
     "muscles.flexor.path[0].location[0]: must be finite"),
    (lambda d: d["muscles"]["flexor"].update(max_isometric_force=-1), "flexor: max_isometric_force must be > 0 N, got -1"),
    (lambda d: d["muscles"]["flexor"].update(pennation_angle_at_optimal="90 deg"),
     "pennation_angle_at_optimal must be in [0, pi/2) rad, got 1.5707963"),
    (lambda d: d["muscle_defaults"]["activation"].update(minimum_activation=1.5),
     "minimum_activation must be in [0, 1), got 1.5"),
    (lambda d: d["joints"]["elbow"]["coordinate"].update(range=["0 deg", float("nan")]), "coordinate.range[1]: must be finite"),
    (lambda d: d["joints"]["elbow"]["coordinate"].update(range=["90 deg", "0 deg"]), "range must be (min, max) with min < max"),
    (lambda d: d["joints"]["elbow"].update(location_in_parent=[0, float("inf"), 0]), "location_in_parent[1]: must be finite"),
]


@pytest.mark.parametrize("edit, fragment", YAML)
def test_yaml_model_values(tmp_path, edit, fragment):
    """Before: an inertia violating the triangle inequality loaded and ran."""
    doc = _elbow_doc()
    edit(doc)
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(doc))
    with pytest.raises(ModelError, match=re.escape(str(p)) + ".*" + re.escape(fragment)):
        myodyn.load(p)


def test_inertia_triangle_inequality(tmp_path):
    """Before: an inertia violating I1 + I2 >= I3 loaded and ran without a word. In a 3-D skeleton an
    error; in a planar one (only Izz enters its dynamics) a warning."""
    from myodyn.skeleton import Body, Coordinate, PinJoint, Skeleton
    bad = dict(mass=1.0, mass_center=(0.1, 0, 0), inertia=(0.1, 0.01, 0.01, 0, 0, 0))
    joint = PinJoint("j", "ground", "b", Coordinate("q", 0.0, (-1.0, 1.0)), axis=(1.0, 0.0, 0.0))
    _raises(ModelError, "body b: inertia (0.1, 0.01, 0.01, 0.0, 0.0, 0.0) kg m^2 violates the triangle inequality of a "
            "rigid body: principal moments 0.01, 0.01, 0.1, and 0.01 + 0.01 < 0.1", Skeleton, (Body("b", **bad),), (joint,))
    doc = _elbow_doc()
    _forearm(doc, inertia=[0.1, 0.01, 0.01, 0, 0, 0])
    p = tmp_path / "tri.yaml"
    p.write_text(yaml.safe_dump(doc))
    _warns("body forearm: inertia (0.1, 0.01, 0.01, 0.0, 0.0, 0.0) kg m^2 violates the triangle inequality of a rigid "
           "body: principal moments 0.01, 0.01, 0.1, and 0.01 + 0.01 < 0.1 (this planar model uses only Izz", myodyn.load, p)
    p = _osim(tmp_path, "<inertia>0.0015 0.014999999999999999 0.014999999999999999 0 0 0</inertia>",
              "<inertia>0.1 0.01 0.01 0 0 0</inertia>")
    _warns("violates the triangle inequality of a rigid body", myodyn.load, p)


def test_yaml_default_value_outside_range_warns_at_load(tmp_path):
    """Before: a default_value of 573 deg (range 0..150 deg) loaded and ran without a word."""
    doc = _elbow_doc()
    doc["joints"]["elbow"]["coordinate"]["default_value"] = "573 deg"
    p = tmp_path / "far.yaml"
    p.write_text(yaml.safe_dump(doc))
    _warns(f"{p}: coordinate elbow_flexion: default_value 573 deg is outside its range [0, 150] deg", myodyn.load, p)


def test_slack_tendon_longer_than_path_is_named(tmp_path):
    """Before: a tendon slack length longer than the whole path gave 0 N throughout, no word."""
    doc = _elbow_doc()
    doc["muscles"]["flexor"]["tendon_slack_length"] = 0.5
    p = tmp_path / "slack.yaml"
    p.write_text(yaml.safe_dump(doc))
    model = myodyn.load(p)
    with pytest.warns(MyodynWarning, match=r"muscle flexor: tendon_slack_length 0\.5 m is longer than its whole path "
                                           r"\(l_MT 0\.24\d+\.\.0\.32\d+ m over elbow_flexion 0\.\.150 deg\).*never produce force"):
        model.system
    with warnings.catch_warnings():          # a taut muscle of the same model is not named
        warnings.simplefilter("error", MyodynWarning)
        myodyn.load("elbow").system


# -- .osim files -------------------------------------------------------------------------------------
OSIM = [
    ("<gravity>0 -9.8100000000000005 0</gravity>", "<gravity>0 nan 0</gravity>", "<gravity> must be 3 finite numbers"),
    ("<inertia>0.0015 0.014999999999999999 0.014999999999999999 0 0 0</inertia>", "<inertia>inf 0.015 0.015 0 0 0</inertia>",
     "<inertia> must be 6 finite numbers"),
    ("<location>-0.28000000000000003 0.02 0</location>", "<location>nan 0.02 0</location>", "<location> must be 3 finite numbers"),
    ("<tendon_slack_length>0.14000000000000001</tendon_slack_length>", "<tendon_slack_length>-0.5</tendon_slack_length>",
     "flexor: tendon_slack_length must be > 0 m, got -0.5"),
    ("<tendon_slack_length>0.14000000000000001</tendon_slack_length>", "<tendon_slack_length>nan</tendon_slack_length>",
     "<tendon_slack_length> must be finite"),
    ("<mass>1.5</mass>", "<mass>0</mass>", "mass must be > 0 kg, got 0"),
]


def _osim(tmp_path, old, new):
    text = myodyn.models.path(ELBOW_OSIM).read_text()
    assert old in text, old
    p = tmp_path / "bad.osim"
    p.write_text(text.replace(old, new, 1))
    return p


@pytest.mark.parametrize("old, new, fragment", OSIM)
def test_osim_values(tmp_path, old, new, fragment):
    """Before: NaN gravity or path points were found only by the integrator (CV_FIRST_RHSFUNC_ERR, or 'no
    muscle equilibrium' with l_MT = nan), an infinite inertia ran "ok"."""
    p = _osim(tmp_path, old, new)
    with pytest.raises(ModelError, match=re.escape(str(p)) + r": line \d+: .*" + re.escape(fragment)):
        myodyn.load(p)


def test_osim_default_value_outside_range_warns(tmp_path):
    p = _osim(tmp_path, "<default_value>0</default_value>", "<default_value>10</default_value>")
    _warns("coordinate elbow_flexion: default_value 572.958 deg is outside its range [0, 150] deg", myodyn.load, p)


def test_osim_slack_millard_named(tmp_path):
    p = _osim(tmp_path, "<tendon_slack_length>0.14000000000000001</tendon_slack_length>",
              "<tendon_slack_length>0.5</tendon_slack_length>")
    _warns("muscle flexor: tendon_slack_length 0.5 m is longer than its whole path", lambda: myodyn.load(p).system)


# -- study modifiers ------------------------------------------------------------------------------------
STUDY = [
    ({"scenarios": {"neg": "flexor.max_isometric_force = -10"}}, "max_isometric_force = -10 is outside its allowed range: > 0 N"),
    ({"scenarios": {"flip": "flexor.max_isometric_force *= -1"}}, "max_isometric_force = -600 is outside its allowed range"),
    ({"scenarios": {"sub": {"flexor.tendon_slack_length": {"add": -1.0}}}}, "tendon_slack_length = -0.86 is outside"),
    ({"scenarios": {"nan": {"flexor.optimal_fiber_length": {"set": float("nan")}}}}, "vary.scenarios.nan.flexor.optimal_fiber_length: must be finite, got nan"),
    ({"scenarios": {"pen": {"flexor.pennation_angle_at_optimal": {"set": "100 deg"}}}}, "pennation_angle_at_optimal = 1.74533 is outside its allowed range: in [0, pi/2) rad"),
    ({"grid": {"flexor.max_isometric_force": {"scale": [1.0, -0.5]}}}, "max_isometric_force = -300 is outside"),
    ({"scenarios": {"tau": {"flexor.activation_time_constant": {"set": 0}}}}, "activation_time_constant = 0 is outside its allowed range: > 0 s"),
    ({"scenarios": {"late": "excitation delay -0.05 s"}}, "excitation_delay = -0.05 is outside its allowed range: >= 0 s"),
]


@pytest.mark.parametrize("vary, fragment", STUDY)
def test_study_modifiers(vary, fragment):
    from myodyn.study import study_from_dict
    _raises(InputError, fragment, study_from_dict, {"model": "elbow", "task": {"simulate": {"t_end": 0.1}}, "vary": vary})


STUDY_TASK = [
    ({"flexor/activation": -5}, "task.simulate.initial: flexor/activation: activation must be in [0, 1], got -5"),
    ({"flexor/fiber_length": 0}, "fiber_length must be > 0 m, got 0"),
    ({"elbow_flexion": "30deg/s"}, "'30deg/s': deg/s is the unit of an angular speed, but this is an angle"),
    ({"elbow_flexion/speed": "30deg"}, "deg is the unit of an angle, but this is an angular speed"),
    ({"elbow_flexion": float("nan")}, "must be finite"),
]


@pytest.mark.parametrize("initial, fragment", STUDY_TASK)
def test_study_task_initial_values(initial, fragment):
    """Before: a study's initial values were read as numbers with any angle unit, and not checked."""
    from myodyn.study import study_from_dict
    _raises(InputError, fragment, study_from_dict, {"model": "elbow", "task": {"simulate": {"t_end": 0.1, "initial": initial}},
                                                    "vary": {"scenarios": {"a": "flexor.max_isometric_force *= 0.5"}}})


def test_study_task_initial_angle_outside_range_warns():
    from myodyn.study import study_from_dict
    _warns("task.simulate.initial: elbow_flexion: 400 deg is outside the range of elbow_flexion", study_from_dict,
           {"model": "elbow", "task": {"simulate": {"t_end": 0.1, "initial": {"elbow_flexion": "400deg"}}},
            "vary": {"scenarios": {"a": "flexor.max_isometric_force *= 0.5"}}})


def test_unreachable_scheduler_is_a_clear_error(tmp_path):
    pytest.importorskip("distributed")
    from myodyn.study import run, study_from_dict
    s = study_from_dict({"model": "elbow", "task": {"simulate": {"t_end": 0.05}},
                         "vary": {"scenarios": {"a": "flexor.max_isometric_force *= 0.5"}}})
    with pytest.raises(InputError, match=r"could not connect to the Dask scheduler at tcp://127\.0\.0\.1:9 within"):
        run(s, tmp_path / "out", scheduler="tcp://127.0.0.1:9", progress=False)


# -- tracking problems -----------------------------------------------------------------------------------
PROBLEMS = [
    ("tracking: {elbow_flexion: -1}\n", "field 'tracking' weight of elbow_flexion must be a number >= 0, got -1"),
    ("tracking: {elbow_flexion: .nan}\n", "weight of elbow_flexion must be a number >= 0, got nan"),
    ("effort: {weight: -0.01}\n", "field 'effort.weight' must be a number >= 0, got -0.01"),
    ("excitation_bounds: [1, 0]\n", "field 'excitation_bounds' must be [lo, hi] with 0 <= lo < hi <= 1"),
    ("excitation_bounds: [-0.5, 2]\n", "field 'excitation_bounds' must be [lo, hi] with 0 <= lo < hi <= 1"),
    ("initial: {coordinates: {elbow_flexion: 400deg}}\n", "the initial /jointset/elbow/elbow_flexion/value = 6.98132 lies outside its bounds"),
    ("initial: {speeds: 30deg}\n", "field 'initial.speeds': '30deg' has the unit of an angle, but this is an angular speed"),
    ("final: {elbow_flexion: 30deg/s}\n", "'30deg/s' has the unit of an angular speed, but this is an angle"),
    ("final: {elbow_flexion: .nan}\n", "field 'final' value of elbow_flexion must be a number (SI), got nan"),
    ("final: {elbow_flexion: 400deg}\n", "field 'final': elbow_flexion = 6.98132 is outside its bounds"),
    ("time: [1, 0]\n", "field 'time' must be [t_start, t_end] in s with t_end > t_start"),
    ("time: [0, .nan]\n", "field 'time' must be [t_start, t_end] in s with t_end > t_start, got [0, nan]"),
    ("solver: {tol: -1e-6}\n", "field 'solver.tol' must be a number in (0, 1), got -1e-06"),
    ("path: {max_tendon_force: {flexor: -1}}\n", "cap of flexor must be a force > 0 N, got -1"),
    ("state_bounds: {flexor/fiber_length: [.nan, 1]}\n", "entry flexor/fiber_length must be [lo, hi] with lo <= hi"),
    ("parameters: {flexor/max_isometric_force: -5}\n", "field 'parameters': parameters['flexor/max_isometric_force']: "
                                                      "max_isometric_force must be > 0 N, got -5"),
    ("parameters: {flexor/max_isometric_force: strong}\n", "expected a number (SI units), got 'strong'"),
]


@pytest.mark.parametrize("text, fragment", PROBLEMS)
def test_problem_file_values(elbow, tmp_path, text, fragment):
    from myodyn.tracking import load_problem, minimum_jerk
    p = tmp_path / "problem.yaml"
    p.write_text(text)
    target = minimum_jerk("elbow_flexion", 0.5, 1.0, 0, 0.5)
    with pytest.raises(InputError, match=re.escape(str(p)) + ".*" + re.escape(fragment)):
        load_problem(p, target=target).resolve(elbow)


def test_tracking_target_outside_range_fails_the_report(elbow):
    """Before: a target beyond the joint's range solved to 28 deg RMS, "ok"."""
    from myodyn.tracking import TrackingProblem, minimum_jerk, track
    problem = TrackingProblem(target=minimum_jerk("elbow_flexion", math.radians(30), math.radians(170), 0, 0.5),
                              mesh=20, max_iter=100)
    r = _warns("the target of elbow_flexion leaves its bounds [0, 150] deg over", track, elbow, problem)
    assert not r.success and r.stats["target_outside_bounds"]
    assert "reaching 170 deg): it cannot be tracked there" in r.report.message


# -- output files ------------------------------------------------------------------------------------------
OUTPUTS = [
    (["simulate", "elbow", "--t-end", "0.05", "--out", "{tmp}/missing/x.csv"], "folder {tmp}/missing does not exist (nothing was run)"),
    (["simulate", "elbow", "--t-end", "0.05", "--out", "{tmp}/x.xyz"], "unknown table format '.xyz'"),
    (["simulate", "elbow", "--t-end", "0.05", "--out", "{tmp}"], "unknown table format '(none)'"),
    (["simulate", "elbow", "--t-end", "0.05", "--out", "{tmp}/x.csv", "--plot", "{tmp}/x.foo"], "unknown figure format '.foo'"),
    (["simulate", "elbow", "--t-end", "0.05", "--out", "{tmp}/x.csv", "--plot", "{tmp}/no/x.png"], "folder {tmp}/no does not exist"),
    (["inverse", "elbow", "--motion", "m.csv", "--out", "{tmp}/none/x.csv"], "folder {tmp}/none does not exist"),
    (["track", "elbow", "--target", "t.csv", "--out", "{tmp}/x.csv", "--report", "{tmp}/r.txt"], "unknown report format '.txt'"),
    (["study", "s.yaml", "--out", "{tmp}/file.txt"], "is a file, not a folder (nothing was run)"),
    (["demo", "--out-dir", "{tmp}/file.txt"], "is a file, not a folder"),
]


@pytest.mark.parametrize("argv, fragment", OUTPUTS)
def test_outputs_checked_before_work(argv, fragment, capsys, tmp_path):
    """Before: a missing folder or an unknown plot extension was found after the run: the result was lost."""
    (tmp_path / "file.txt").write_text("")
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    code, err = _cli(argv, capsys)
    assert code == 2 and fragment.replace("{tmp}", str(tmp_path)) in err and "Traceback" not in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt"]


def test_a_failed_write_keeps_the_result(tmp_path):
    from myodyn.outputs import write_or_keep
    calls = []

    def write(path):
        calls.append(path)
        if len(calls) == 1:
            raise OSError(28, "No space left on device")
        path.write_text("kept")

    with pytest.raises(InputError, match=r"could not write the result table to .*x\.csv \(OSError: No space left on "
                                         r"device\); it is kept in (.*x-.*\.csv)") as e:
        write_or_keep(write, tmp_path / "x.csv", "result table")
    kept = re.search(r"kept in (.*)$", str(e.value)).group(1)
    assert open(kept).read() == "kept"


# -- numerical honesty -------------------------------------------------------------------------------------
def test_rk4_blow_up_is_failed_not_ok(elbow):
    """RK4 past its stability limit (h = 0.05 s on the elbow: angles of 2e12 deg, then NaN)."""
    r = myodyn.simulate(elbow, {"flexor": 0.5, "extensor": 0.5}, t_end=1.0, integrator=myodyn.RK4(step=0.05),
                        output_dt=0.05)
    assert not r.report.success
    assert "non-finite values in the solution (first" in r.report.message
    assert "RK4 step 0.05 s: try a smaller step" in r.report.message


def test_rk4_states_out_of_bounds_are_failed_not_ok():
    """Before: the Millard arm2dof at h = 0.01 s was "ok" with fiber lengths down to -3.9 m."""
    m = myodyn.load("arm2dof_Millard2012EquilibriumMuscle")
    r = myodyn.simulate(m, {k: 0.5 for k in m.muscle_names}, t_end=1.0, integrator=myodyn.RK4(step=0.01), output_dt=0.01)
    assert not r.report.success
    assert re.search(r"/forceset/\w+/fiber_length not > 0 m from t = [\d.]+ s \(reaching -[\d.]+\)", r.report.message)
    assert "the result is not to be trusted" in r.report.message
    ok = myodyn.simulate(m, {k: 0.5 for k in m.muscle_names}, t_end=0.2, integrator=myodyn.RK4(step=1e-4), output_dt=0.01)
    assert ok.report.success, ok.report


def test_batch_status_flags_states_out_of_bounds(elbow):
    from myodyn.simulate import state_violations
    times = np.array([0.0, 0.1])
    X = np.array([[0.1, 9.0], [0.0, 0.0], [0.2, 1.2], [0.14, 0.14], [0.0, 0.0], [0.12, -0.01]])
    v = state_violations(elbow, times, X)
    assert v[0].startswith("/jointset/elbow/elbow_flexion/value more than a full turn outside its range [0, 150] deg "
                           "from t = 0.1 s (reaching 515.662 deg)")
    assert "/forceset/flexor/activation above 1 from t = 0.1 s (reaching 1.2)" in v[1]
    assert "/forceset/extensor/fiber_length not > 0 m" in v[2]
    X[5, 1], X[2, 1], X[0, 1] = 0.12, -0.5, 0.2       # a first-order activation below a_min is OpenSim's rule
    assert state_violations(elbow, times, X) == []


def test_degroote_at_zero_excitation_is_a_clear_error():
    """Before: "Rosenbrock integration stopped at t = 0: step size fell below 1e-14 s" (CVODES:
    CV_FIRST_RHSFUNC_ERR): at activation 0 the explicit fiber velocity divides by a f_L = 0.
    OpenSim 4.6 on the same model stops too ("Unable to advance time past 0")."""
    m = myodyn.load("elbow1dof_DeGrooteFregly2016Muscle")
    _raises(InputError, "muscle flexor starts at activation 0 (initial activation 0): its tendon_force dynamics divide "
            "by the activation", myodyn.simulate, m, {"flexor": 0.0, "extensor": 0.2}, t_end=0.05)
    r = myodyn.simulate(m, {"flexor": 0.0, "extensor": 0.2}, t_end=0.05,
                        initial={"flexor/activation": 0.01})
    assert r.report.success


def test_tool_setup_results_directory_checked_before_work(tmp_path):
    """A ForwardTool setup whose results_directory is a file: a clear error before the model loads."""
    from myodyn.tools import run_setup
    (tmp_path / "blocked").write_text("a file, not a folder")
    setup = tmp_path / "fwd.xml"
    model = myodyn.models.DIR / "elbow1dof_Thelen2003Muscle.osim"
    setup.write_text(f'<OpenSimDocument Version="40000"><ForwardTool name="f"><model_file>{model}</model_file>'
                     '<results_directory>blocked</results_directory><initial_time>0</initial_time>'
                     '<final_time>0.1</final_time></ForwardTool></OpenSimDocument>')
    with pytest.raises(myodyn.InputError, match=r"<results_directory> .*blocked: is a file, not a folder \(nothing was run\)"):
        run_setup(setup)

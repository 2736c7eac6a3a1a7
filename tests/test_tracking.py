"""Tracking (issue 6): the problem description, direct collocation, shooting, derivative-free search, CLI.

The reference problem is Moco's elbow tracking on elbow1dof_DeGrooteFregly2016Muscle.osim; Moco's
solution is stored in tests/reference/tracking (``python tests/reference/make_tracking_reference.py``).
"""
import json
import math
from pathlib import Path

import numpy as np
import pytest

import myodyn
from myodyn.errors import InputError
from myodyn.tracking import Target, TrackingProblem, load_problem, minimum_jerk, read_target, track

ROOT = Path(__file__).resolve().parents[1]
DGF = myodyn.models.DIR / "elbow1dof_DeGrooteFregly2016Muscle.osim"
THELEN = myodyn.models.DIR / "elbow1dof_Thelen2003Muscle.osim"
MILLARD = myodyn.models.DIR / "elbow1dof_Millard2012EquilibriumMuscle.osim"
REF = ROOT / "tests" / "reference" / "tracking"
Q = "/jointset/elbow/elbow_flexion/value"
SPEED = "/jointset/elbow/elbow_flexion/speed"


@pytest.fixture(scope="module")
def dgf():
    return myodyn.load(DGF)


@pytest.fixture(scope="module")
def reference_target():
    return minimum_jerk("elbow_flexion", math.radians(30), math.radians(90), 0.0, 1.0)


@pytest.fixture(scope="module")
def known(dgf):
    """A reachable target: the forward simulation of known excitations from the problem's own initial
    state (30 deg, at rest, activation = excitation, muscles in equilibrium)."""
    exc = {"flexor": myodyn.PiecewiseLinear((0, 0.3, 0.6, 1.0), (0.1, 0.2, 0.05, 0.05)),
           "extensor": myodyn.PiecewiseLinear((0, 0.5, 1.0), (0.02, 0.05, 0.1))}
    r = myodyn.simulate(dgf, exc, t_end=1.0, initial={"elbow_flexion": math.radians(30)}, output_dt=0.005,
                        rtol=1e-10, atol=1e-12)
    return Target((Q,), r.time, r[Q][:, None], source="forward simulation"), exc


@pytest.fixture(scope="module")
def reference_solution(dgf, reference_target):
    return track(dgf, TrackingProblem(target=reference_target))


# -- direct collocation ------------------------------------------------------------------------
def test_collocation_recovers_known_excitations(dgf, known):
    """With a negligible effort weight the optimum is the simulation that made the target: tracking
    error ~0 and the excitations recovered (to the scheme's resolution of 20 ms intervals). Measured
    (2026-12-18): RMS error 1.3e-4 deg, max 8.1e-4 deg, excitations 0.026 RMS, replay 5.3e-4 deg."""
    target, exc = known
    r = track(dgf, TrackingProblem(target=target, effort_weight=1e-6))
    assert r.success, r.report
    assert r.stats["rms_error_deg"] < 5e-4 and r.stats["max_error_deg"] < 3e-3
    E_true = np.array([exc[m](r.time) for m in dgf.muscle_names])
    assert np.sqrt(np.mean((r.excitations - E_true) ** 2)) < 0.03
    # dynamically consistent: the forward replay of its excitations stays on its trajectory (this open-loop
    # motion is unstable, e^{3.7 t}: small differences grow)
    assert r.stats["replay_max_error_deg"] < 2e-3


def test_collocation_reference_problem_matches_moco(reference_solution):
    """The issue's reference problem against Moco 4.6 (same problem, 50 Hermite-Simpson intervals).

    At the issue's tolerance 1e-6 Moco stops above the optimum (objective 5.0704e-5, RMS 0.0320 deg);
    converged to 1e-9 it reaches 5.06854e-5 and RMS 0.03350 deg, the optimum myodyn reaches at 1e-6."""
    r = reference_solution
    moco = json.loads((REF / "moco_elbow_dgf.json").read_text())
    optimum = json.loads((REF / "moco_elbow_dgf_tol1e-9.json").read_text())
    ref = np.genfromtxt(REF / "moco_elbow_dgf_tol1e-9.csv", delimiter=",", names=True)
    assert r.success and r.stats["iterations"] < 100, r.report
    assert r.stats["max_constraint_violation"] < 1e-6
    # closer to the optimum than Moco at the same tolerance (measured: 2.6e-5 above it, relative, Moco 3.4e-4)
    assert r.stats["objective"] < moco["objective"]
    assert abs(r.stats["objective"] - optimum["objective"]) < 1e-4 * optimum["objective"]
    # the optimum's RMS error (measured: 0.03346 deg, Moco converged 0.03350)
    assert abs(r.stats["rms_error_deg"] - optimum["rms_error_deg"]) < 3e-3 * optimum["rms_error_deg"]
    # the same trajectory (measured: 7.5e-4 deg, activations 1.1e-4, excitations 2.2e-4)
    assert np.allclose(r.time, ref["time"], atol=1e-9)
    assert np.max(np.abs(np.degrees(r[Q] - ref["jointsetelbowelbow_flexionvalue"]))) < 3e-3
    for m in ("flexor", "extensor"):
        assert np.max(np.abs(r[f"/forceset/{m}/activation"] - ref[f"forceset{m}activation"])) < 5e-4
        assert np.max(np.abs(r[f"/forceset/{m}"] - ref[f"forceset{m}"])) < 1e-3
        assert np.max(np.abs(r[f"/forceset/{m}/normalized_tendon_force"]
                             - ref[f"forceset{m}normalized_tendon_force"])) < 5e-4
    # dynamically consistent (measured: replay max 0.117 deg, RMS 0.045 deg); Moco's own solution replays in
    # myodyn to the same 0.12 deg
    assert r.stats["replay_max_error_deg"] < 0.2 and r.stats["replay_rms_error_deg"] < 0.06


# measured RMS tracking and replay errors, deg (2026-12-18; max errors 0.082 / 0.144 deg, replay max 0.067 / 0.162)
@pytest.mark.parametrize("path, rms, replay", [(THELEN, 0.035, 0.026), (MILLARD, 0.033, 0.066)])
def test_collocation_solves_thelen_and_millard(path, rms, replay, reference_target):
    """The reference problem on the elbows Moco's CasADi solver does not solve: continuation through
    blended kinks, excitation-rate regularisation (``auto``), converged, and the excitations replayed
    forward on the exact model reproduce the trajectory (measured RMS errors in the parameters: the tracking
    error held to 1.5x, the replay, more sensitive to the solution, to 3x)."""
    model = myodyn.load(path)
    r = track(model, TrackingProblem(target=reference_target))
    assert r.success, r.report
    assert r.stats["max_constraint_violation"] < 1e-6
    assert len(r.stats["continuation"]) == 5 and r.stats["smoothing"] == 1e5
    assert 0 < r.stats["objective_rate"] < 0.1 * r.stats["objective"]
    assert r.stats["rms_error_deg"] < 1.5 * rms and r.stats["max_error_deg"] < 0.3
    assert r.stats["replay_rms_error_deg"] < 3 * replay and r.stats["replay_max_error_deg"] < 0.5
    x0 = myodyn.initial_state(model, {"elbow_flexion": math.radians(30)}, r.excitations[:, 0])
    assert np.allclose(r.states[:, 0], x0, atol=1e-6)                  # muscle equilibrium at t = 0


def test_collocation_trapezoidal(dgf, reference_target):
    """Measured: RMS error 0.026 deg, replay max 0.45 deg (held to 0.05 and 0.6)."""
    r = track(dgf, TrackingProblem(target=reference_target, scheme="trapezoidal"))
    assert r.success and r.stats["rms_error_deg"] < 0.05
    assert r.hold and r.stats["replay_max_error_deg"] < 0.6          # excitations held per interval


def test_initial_conditions_hold(reference_solution, dgf):
    r = reference_solution
    assert r[Q][0] == pytest.approx(math.radians(30), abs=1e-12) and r[SPEED][0] == 0.0
    for m in dgf.muscle_names:
        assert r[f"/forceset/{m}/activation"][0] == pytest.approx(r[f"/forceset/{m}"][0], abs=1e-7)
    x0 = myodyn.initial_state(dgf, {"elbow_flexion": math.radians(30)}, r.excitations[:, 0])
    assert np.allclose(r.states[:, 0], x0, atol=1e-6)                  # muscle equilibrium at t = 0
    assert np.all(r.excitations >= 0.01) and np.all(r.excitations <= 1.0)


def test_active_constraints_hold(dgf, reference_solution):
    """A final speed of 0 and a tendon force cap below the unconstrained peak, both active."""
    cap = 0.8 * float(np.max(reference_solution["extensor|tendon_force"]))       # the extensor's peak is late
    r = track(dgf, TrackingProblem(target=minimum_jerk("elbow_flexion", math.radians(30), math.radians(90)),
                                   final={SPEED: 0.0}, max_tendon_force={"extensor": cap}))
    assert r.success, r.report
    assert r[SPEED][-1] == 0.0
    F = r["extensor|tendon_force"]
    assert np.max(F) <= cap * (1 + 1e-6) and np.max(F) > cap * (1 - 1e-3)     # active and held
    assert r.stats["max_constraint_violation"] < 1e-6


def test_infeasible_problem_is_reported(dgf, reference_target):
    """A flexor capped at 20 N cannot hold the forearm up: IPOPT says so, the report does not claim success."""
    r = track(dgf, TrackingProblem(target=reference_target, max_tendon_force={"flexor": 20.0}, mesh=25, max_iter=150),
              replay=False)
    assert not r.success and not r.stats["converged"]
    assert r.stats["status"] != "Solve_Succeeded"


# -- problem description and files ---------------------------------------------------------------
def test_target_file_and_function_agree(tmp_path, dgf, reference_target):
    t = np.linspace(0, 1, 201)
    q = reference_target(t)[:, 0]
    (tmp_path / "t.csv").write_text("time," + Q + "\n" + "\n".join(f"{a:.12g},{b:.12g}" for a, b in zip(t, q)))
    tf = read_target(tmp_path / "t.csv")
    assert np.max(np.abs(tf(np.linspace(0, 1, 77)) - reference_target(np.linspace(0, 1, 77)))) < 1e-6
    r = TrackingProblem(target=tf).resolve(dgf)
    assert r.x0_fixed[0] == pytest.approx(math.radians(30)) and r.x0_fixed[1] == 0.0


def test_problem_file_round_trip(tmp_path, dgf):
    (tmp_path / "p.yaml").write_text(
        "target: {function: minimum_jerk, coordinate: elbow_flexion, start: 30deg, end: 80deg}\n"
        "effort: {weight: 0.02}\nfinal: {" + SPEED + ": 0}\npath: {max_tendon_force: {flexor: 150}}\n"
        "solver: {scheme: trapezoidal, mesh: 30}\n")
    p = load_problem(tmp_path / "p.yaml")
    assert p.effort_weight == 0.02 and p.scheme == "trapezoidal" and p.mesh == 30
    assert p.target(np.array([1.0]))[0, 0] == pytest.approx(math.radians(80))
    res = p.resolve(dgf)
    assert res.final == {1: 0.0} and res.caps == {0: 150.0}
    (tmp_path / "q.yaml").write_text("effort: {rate_weight: 2e-4}\n")
    assert load_problem(tmp_path / "q.yaml", target=p.target).resolve(dgf).rate_weight == 2e-4


def test_rate_weight_auto_depends_on_the_activation_model(dgf, reference_target):
    """``auto``: none for De Groote's smooth activation (the issue's reference problem unchanged),
    RATE_WEIGHT_KINKED for first-order (Thelen/Winters) activation; a number is taken as given."""
    from myodyn.continuation import RATE_WEIGHT_KINKED
    thelen = myodyn.load(THELEN)
    assert TrackingProblem(target=reference_target).resolve(dgf).rate_weight == 0.0
    assert TrackingProblem(target=reference_target).resolve(thelen).rate_weight == RATE_WEIGHT_KINKED > 0
    assert TrackingProblem(target=reference_target, rate_weight=0).resolve(thelen).rate_weight == 0.0


@pytest.mark.parametrize("text, match", [
    ("effort: {weight: -1}\n", r"p\.yaml: field 'effort\.weight' must be a number >= 0, got -1"),
    ("excitation_bounds: [0.5, 0.2]\n", r"p\.yaml: field 'excitation_bounds' must be \[lo, hi\] with 0 <= lo < hi <= 1"),
    ("solver: {mesh: 1}\n", r"p\.yaml: field 'solver\.mesh' must be an integer in \[2, 2000\], got 1"),
    ("solver: {scheme: euler}\n", r"field 'solver\.scheme' must be one of hermite-simpson, trapezoidal, got 'euler'"),
    ("solver: {meshes: 3}\n", r"unknown field\(s\) solver\.meshes; allowed: solver\.scheme"),
    ("efort: {weight: 1}\n", r"unknown field\(s\) efort; allowed:"),
    ("initial: {speeds: fast}\n", r"field 'initial\.speeds' must be a number, optionally with deg"),
    ("path: {max_tendon_force: {flexor: 0}}\n", r"field 'path\.max_tendon_force' cap of flexor must be a force > 0 N"),
    ("effort: {rate_weight: -1}\n", r"field 'effort\.rate_weight' must be 'auto' or a number >= 0 \(s\), got -1"),
])
def test_bad_problem_file(tmp_path, text, match):
    (tmp_path / "p.yaml").write_text(text)
    with pytest.raises(InputError, match=match):
        load_problem(tmp_path / "p.yaml", target=minimum_jerk("elbow_flexion", 0.5, 1.0))


def test_bad_names_against_model(tmp_path, dgf, reference_target):
    with pytest.raises(InputError, match=r"field 'path\.max_tendon_force': 'biceps' is not a muscle .*flexor, extensor"):
        TrackingProblem(target=reference_target, max_tendon_force={"biceps": 100.0}).resolve(dgf)
    with pytest.raises(InputError, match=r"field 'final': unknown state '/jointset/elbow/knee/speed'"):
        TrackingProblem(target=reference_target, final={"/jointset/elbow/knee/speed": 0.0}).resolve(dgf)
    (tmp_path / "t.csv").write_text("time,/jointset/knee/knee_angle/value\n0,0.1\n1,0.2\n")
    with pytest.raises(InputError, match=r"t\.csv: '/jointset/knee/knee_angle/value' is not a coordinate"):
        TrackingProblem(target=read_target(tmp_path / "t.csv")).resolve(dgf)
    with pytest.raises(InputError, match=r"initial .*value = 3\.49.* outside its bounds"):
        TrackingProblem(target=minimum_jerk("elbow_flexion", math.radians(200), 1.0)).resolve(dgf)


# -- command line --------------------------------------------------------------------------------
def test_cli_track_writes_solution_and_report_and_simulate_replays_it(tmp_path, reference_target):
    from myodyn.cli import main

    t = np.linspace(0, 1, 101)
    (tmp_path / "target.csv").write_text("time," + Q + "\n" + "\n".join(
        f"{a:.12g},{b:.12g}" for a, b in zip(t, reference_target(t)[:, 0])))
    sol, rep, fig = tmp_path / "sol.csv", tmp_path / "report.json", tmp_path / "sol.png"
    assert main(["track", str(DGF), "--target", str(tmp_path / "target.csv"), "--mesh", "40", "--out", str(sol),
                 "--report", str(rep), "--plot", str(fig), "--quiet"]) == 0
    report = json.loads(rep.read_text())
    for key in myodyn.tracking.REPORT_KEYS:
        assert key in report
    assert report["converged"] and report["rms_error_deg"] < 0.1 and report["replay_rms_error_deg"] < 0.1
    assert fig.stat().st_size > 10_000
    header = sol.read_text().splitlines()[0].split(",")
    assert header[0] == "time" and Q in header and "/forceset/flexor" in header
    assert "/forceset/flexor/normalized_tendon_force" in header
    out = tmp_path / "replay.csv"
    assert main(["simulate", str(DGF), "--excitations", str(sol), "--t-end", "1", "--init", "elbow_flexion=30deg",
                 "--out", str(out)]) == 0
    rows = np.genfromtxt(out, delimiter=",", names=True)
    s = np.genfromtxt(sol, delimiter=",", names=True)
    q_replay = np.interp(s["time"], rows["time"], rows["jointsetelbowelbow_flexionvalue"])
    assert np.max(np.abs(np.degrees(q_replay - s["jointsetelbowelbow_flexionvalue"]))) < 0.3


def test_cli_bad_problem_file(tmp_path, capsys):
    from myodyn.cli import main
    (tmp_path / "p.yaml").write_text("effort: {of: force}\n")
    (tmp_path / "t.csv").write_text("time," + Q + "\n0,0.5\n1,0.6\n")
    assert main(["track", str(DGF), "--target", str(tmp_path / "t.csv"), "--problem", str(tmp_path / "p.yaml")]) == 2
    assert "p.yaml: field 'effort.of' must be 'excitation' or 'activation'" in capsys.readouterr().err


# -- single shooting -----------------------------------------------------------------------------
def test_shooting_gradient_matches_finite_differences(dgf, reference_target):
    """The exact gradient (automatic differentiation through RK4 and the initial equilibrium) against
    central differences of the objective."""
    from myodyn.tracking.shooting import ShootingProblem
    target = minimum_jerk("elbow_flexion", math.radians(30), math.radians(50), 0.0, 0.4)
    sp = ShootingProblem(TrackingProblem(target=target, nodes=5, final={SPEED: 0.0}).resolve(dgf), jit=False)
    rng = np.random.default_rng(3)
    w = 0.05 + 0.1 * rng.random(sp.n_w)
    J, grad = sp.objective(w)
    g, jac = sp.constraints(w)
    eps = 1e-6
    fd = np.zeros(sp.n_w)
    fd_jac = np.zeros_like(jac)
    for i in range(sp.n_w):
        d = np.zeros(sp.n_w)
        d[i] = eps
        fd[i] = (sp.objective(w + d)[0] - sp.objective(w - d)[0]) / (2 * eps)
        fd_jac[:, i] = (sp.constraints(w + d)[0] - sp.constraints(w - d)[0]) / (2 * eps)
    assert np.max(np.abs(grad - fd)) < 1e-6 * max(1.0, np.max(np.abs(fd)))
    assert np.max(np.abs(jac - fd_jac)) < 1e-5 * max(1.0, np.max(np.abs(fd_jac)))
    assert np.max(np.abs(grad)) > 1e-3                     # not a trivially flat point


def test_shooting_slsqp_recovers_known_excitations(dgf):
    """Excitations piecewise linear on the shooting's own nodes make a target it can reach exactly."""
    t_nodes = np.linspace(0, 0.5, 6)
    exc = {"flexor": myodyn.PiecewiseLinear(tuple(t_nodes), (0.1, 0.15, 0.2, 0.15, 0.1, 0.08)),
           "extensor": myodyn.PiecewiseLinear(tuple(t_nodes), (0.02, 0.03, 0.05, 0.06, 0.05, 0.05))}
    sim = myodyn.simulate(dgf, exc, t_end=0.5, initial={"elbow_flexion": math.radians(30)}, output_dt=0.0025,
                          rtol=1e-10, atol=1e-12)
    target = Target((Q,), sim.time, sim[Q][:, None], source="forward simulation")
    r = track(dgf, TrackingProblem(target=target, nodes=6, effort_weight=1e-6), method="shooting", solver="slsqp")
    assert r.success, r.report
    assert r.stats["rms_error_deg"] < 0.02
    assert r.stats["replay_max_error_deg"] < 1e-3             # its trajectory is the model's (RK4 vs Rosenbrock)


# -- derivative-free search ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def short_known(dgf):
    """0.2 s reachable by excitations piecewise linear on 3 nodes (the search's own)."""
    t_nodes = np.linspace(0, 0.2, 3)
    exc = {"flexor": myodyn.PiecewiseLinear(tuple(t_nodes), (0.1, 0.2, 0.15)),
           "extensor": myodyn.PiecewiseLinear(tuple(t_nodes), (0.02, 0.03, 0.05))}
    sim = myodyn.simulate(dgf, exc, t_end=0.2, initial={"elbow_flexion": math.radians(30)}, output_dt=0.0025,
                          rtol=1e-10, atol=1e-12)
    return Target((Q,), sim.time, sim[Q][:, None], source="forward simulation")


@pytest.mark.parametrize("method", ["pattern", "cmaes"])
def test_derivative_free_tracks_reachable_target(dgf, short_known, method):
    if method == "cmaes":
        pytest.importorskip("cma")
    budget = 3000 if method == "pattern" else 1500
    r = track(dgf, TrackingProblem(target=short_known, nodes=3, effort_weight=1e-4), method=method,
              max_evaluations=budget)
    assert r.stats["rms_error_deg"] < 0.05, r.report
    assert "L1 penalty" in r.report.message and r.stats["evaluations"] <= budget + 100
    if method == "pattern":
        assert r.success and r.stats["status"] == "mesh size below 0.0001"
    assert r.stats["replay_max_error_deg"] < 1e-3


def test_module_doctest():
    import doctest

    import myodyn.tracking
    failed, attempted = doctest.testmod(myodyn.tracking, verbose=False)
    assert attempted >= 4 and failed == 0


def test_collocation_tracks_two_coordinates_on_the_arm():
    """arm2dof (two joints, biarticular muscles): a target made by a forward simulation of known
    excitations is reached on both coordinates, and the solution replays forward."""
    arm = myodyn.load(myodyn.models.DIR / "arm2dof_DeGrooteFregly2016Muscle.osim")
    exc = {m: 0.05 for m in arm.muscle_names}
    exc.update(BIClong=myodyn.PiecewiseLinear((0, 0.4, 0.8), (0.05, 0.3, 0.1)),
               TRIlat=myodyn.PiecewiseLinear((0, 0.5, 0.8), (0.05, 0.02, 0.15)))
    init = {"shoulder_elevation": math.radians(20), "elbow_flexion": math.radians(40)}
    sim = myodyn.simulate(arm, exc, t_end=0.8, initial=init, output_dt=0.005, rtol=1e-10, atol=1e-12)
    paths = arm.skeleton.coordinate_paths()
    target = Target(tuple(f"{p}/value" for p in paths), sim.time,
                    np.column_stack([sim[f"{p}/value"] for p in paths]), source="forward simulation")
    assert np.degrees(np.ptp(target.values, axis=0)).min() > 10            # both joints move
    r = track(arm, TrackingProblem(target=target, effort_weight=1e-6, mesh=40))
    assert r.success, r.report
    # measured: RMS 0.0055 deg, max 0.059, replay within 0.15 (six muscles on two joints: the excitations
    # themselves are not unique, so they are not compared)
    assert r.stats["rms_error_deg"] < 0.02 and r.stats["max_error_deg"] < 0.15
    assert r.stats["replay_max_error_deg"] < 0.3


def test_target_spline_is_scipys_not_a_knot_cubic():
    """A target read from samples is interpolated by the not-a-knot cubic spline (no scipy.interpolate
    import on the command line's path); the same numbers as scipy's CubicSpline (measured 1.7e-15)."""
    from scipy.interpolate import CubicSpline

    from myodyn.tracking.problem import not_a_knot_spline
    rng = np.random.default_rng(0)
    for n in (4, 5, 9, 301):
        x = np.cumsum(rng.uniform(0.5, 2.0, n))
        y = rng.normal(size=(n, 2))
        t = np.concatenate([x, np.linspace(x[0], x[-1], 500)])
        want = CubicSpline(x, y, axis=0)(t)
        assert np.max(np.abs(not_a_knot_spline(x, y, t) - want)) < 1e-13 * np.max(np.abs(want))
    # exact on a cubic (not-a-knot reproduces any cubic polynomial)
    x = np.linspace(0.0, 1.0, 11)
    cubic = lambda s: 2 * s ** 3 - s ** 2 + 0.5 * s - 1      # noqa: E731
    t = np.linspace(0.0, 1.0, 97)
    assert np.max(np.abs(not_a_knot_spline(x, cubic(x)[:, None], t)[:, 0] - cubic(t))) < 1e-14

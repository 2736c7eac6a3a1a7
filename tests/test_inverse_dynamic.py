"""Dynamic muscle distribution (issue 5 part 4): excitations over the whole motion by direct
collocation, with activation dynamics and tendon compliance, that replay the motion forward.

Round trips start from a forward simulation with known excitations (smooth ones: sines), take
its exact q, q', q'' as the motion, solve, and replay the recovered excitations with
myodyn.simulate from the solution's initial state, without feedback. The issue asks for 1 deg.
Measured maximum replay errors (trapezoidal collocation on 5 ms nodes, 2026-12-18), held to 3-4
times that in REPLAY_DEG: DeGrooteFregly2016 0.053 deg, RigidTendon 0.017 deg, Millard2012 (through
blended activation kinks) 0.025 deg, one DeGroote muscle alone 0.0075 deg; the built-in elbow
(Thelen 2003, a stiffer tendon curve whose fast mode the trapezoidal rule follows less well)
replays to 0.73 deg and is held to the issue's 1 deg.
"""
import dataclasses
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import myodyn
from myodyn.cli import main
from myodyn.inverse import Motion

MODELS = myodyn.models.DIR
# measured replay errors (deg) in the module docstring; the tolerances 3-4x them (the elbow: the 1 deg)
REPLAY_DEG = {"DeGrooteFregly2016Muscle": 0.2, "RigidTendonMuscle": 0.06, "Millard2012EquilibriumMuscle": 0.1,
              "elbow": 1.0, "single DeGroote muscle": 0.03}


def _model(name):
    if name == "elbow":
        return myodyn.load("elbow")
    p = MODELS / f"elbow1dof_{name}.osim"
    return myodyn.load(p)


def _forward(model, excitations, t_end=0.8, dt=0.005, q0=0.9):
    r = myodyn.simulate(model, excitations, t_end=t_end, initial={model.coordinate_names[0]: q0}, output_dt=dt,
                        rtol=1e-10, atol=1e-12)
    cp = model.skeleton.coordinate_paths()[0]
    motion = Motion(r.time, r[f"{cp}/value"][:, None], r[f"{cp}/speed"][:, None], r[f"{cp}|acceleration"][:, None],
                    (model.coordinate_names[0],), "forward simulation", "exact samples")
    return r, motion


def _replay(model, result):
    """A user's replay: the written excitations (linear between the motion's samples, as a CSV reads)
    simulated from the solution's first row, without feedback; the largest angle error (deg)."""
    t = result.time
    nq = model.system.n_q
    initial = {n: result[n][0] for n in model.states.names}
    table = {"time": t, **{m: result[f"/forceset/{m}"] for m in model.muscle_names}}
    r = myodyn.simulate(model, table, t_end=float(t[-1]), initial=initial, output_dt=0.001)
    return max(math.degrees(np.max(np.abs(np.interp(t, r.time, r[n]) - result[n]))) for n in model.states.names[:nq])


SINES = {"flexor": myodyn.Sine(0.3, 0.2, 2.0), "extensor": myodyn.Sine(0.25, 0.15, 1.5)}


# Millard2012 goes through the blended activation switch (IPOPT stalled on this motion's exact problem
# after 3400 iterations); its replay on the exact model: 0.025 deg (measured)
@pytest.mark.parametrize("name", ["DeGrooteFregly2016Muscle", "elbow", "RigidTendonMuscle",
                                  "Millard2012EquilibriumMuscle"])
def test_round_trip_recovers_moments_and_excitations_that_replay_the_motion(name):
    model = _model(name)
    r, motion = _forward(model, SINES)
    res = myodyn.inverse(model, motion, method="dynamic")
    rep = res.report
    assert rep.success, rep.message
    assert rep.stats["max_constraint_violation"] < 1e-6
    cp = model.skeleton.coordinate_paths()[0]
    # inverse dynamics recovers the forward muscle moment (measured 6e-15 N m: the exact samples); the
    # distribution supplies it (measured 1.4e-7 N m on RigidTendon, <= 7e-13 N m on the others)
    np.testing.assert_allclose(res[f"{cp}|moment"], r[f"{cp}|muscle_moment"], atol=1e-12)
    np.testing.assert_allclose(res[f"{cp}|muscle_moment"], res[f"{cp}|moment"], atol=5e-7)
    limit = REPLAY_DEG[name]
    assert rep.stats["replay_max_error_deg"] < limit
    assert _replay(model, res) < limit
    assert np.degrees(np.ptp(motion.q)) > 30                    # a real movement
    for m in model.muscle_names:                                  # excitations within their bounds
        e = res[f"/forceset/{m}"]
        assert np.all((e >= -1e-9) & (e <= 1 + 1e-9))


def test_single_muscle_distribution_is_the_activation_that_moved_it():
    """One muscle: the moment fixes its force at every node, so its activation is unique; the
    solution finds the forward simulation's activation and force, and its excitation replays the
    motion. (The held excitations themselves alternate by about +-0.015 around the true ones: with
    the tendon force fixed at the nodes, the trapezoidal rule leaves one alternating mode of its
    derivative, a known property of trapezoidal collocation.)"""
    base = _model("DeGrooteFregly2016Muscle")
    model = dataclasses.replace(base, muscles=base.muscles[:1])
    model.__dict__.pop("system", None)
    r, motion = _forward(model, {"flexor": myodyn.Sine(0.35, 0.15, 1.5)}, t_end=0.6, q0=1.0)
    res = myodyn.inverse(model, motion, method="dynamic")
    assert res.report.success
    # measured: activation 0.0062 (the alternating mode), tendon force 8.5e-16 F0 (fixed by the moment: rounding)
    assert np.max(np.abs(res["/forceset/flexor/activation"] - r["/forceset/flexor/activation"])) < 0.01
    f0 = model.muscles[0].max_isometric_force
    assert np.max(np.abs(res["/forceset/flexor|tendon_force"] - r["/forceset/flexor|tendon_force"])) < 1e-12 * f0
    assert _replay(model, res) < REPLAY_DEG["single DeGroote muscle"]


def test_reserves_act_only_when_the_muscles_are_too_weak():
    model = _model("DeGrooteFregly2016Muscle")
    r, motion = _forward(model, SINES, t_end=0.5)
    cp = "/jointset/elbow/elbow_flexion"
    normal = myodyn.inverse(model, motion, method=myodyn.DynamicOptimization(reserves=0.01, replay=False))
    assert normal.report.success and normal.reserve_use["elbow_flexion"] < 1e-3
    weak = {"/forceset/flexor/max_isometric_force": 30.0}
    used = myodyn.inverse(model, motion, method=myodyn.DynamicOptimization(reserves=0.01, replay=False),
                          parameters=weak)
    assert used.report.success
    assert used.reserve_use["elbow_flexion"] > 0.5                      # N m the flexor cannot give
    assert "reserves used: elbow_flexion up to" in used.report.message
    np.testing.assert_allclose(used[f"{cp}|muscle_moment"] + used[f"{cp}|reserve_moment"], used[f"{cp}|moment"],
                               atol=1e-5)
    without = myodyn.inverse(model, motion, method=myodyn.DynamicOptimization(replay=False, max_iter=200),
                             parameters=weak)
    assert not without.report.success                                   # honest: no solution without reserves


def test_cli_dynamic_writes_the_distribution(tmp_path):
    model = _model("DeGrooteFregly2016Muscle")
    r, _ = _forward(model, SINES, t_end=0.4)
    motion = tmp_path / "motion.sto"
    r.write(motion)
    out = tmp_path / "dyn.csv"
    path = str(MODELS / "elbow1dof_DeGrooteFregly2016Muscle.osim")
    assert main(["inverse", path, "--motion", str(motion), "--method", "dynamic", "--filter", "none",
                 "--out", str(out), "--plot", str(tmp_path / "dyn.png")]) == 0
    table = pd.read_csv(out)
    for col in ("/forceset/flexor", "/forceset/flexor/activation", "/forceset/flexor|tendon_force",
                "/forceset/flexor/normalized_tendon_force", "/jointset/elbow/elbow_flexion|moment"):
        assert col in table.columns
    assert (tmp_path / "dyn.png").stat().st_size > 10_000


def test_bad_input_is_named():
    model = _model("DeGrooteFregly2016Muscle")
    with pytest.raises(myodyn.InputError, match="tol must be > 0"):
        myodyn.DynamicOptimization(tol=0)
    with pytest.raises(myodyn.InputError, match="reserves"):
        myodyn.DynamicOptimization(reserves=-1)
    t = np.array([0.0, 0.1])
    short = Motion(t, np.ones((2, 1)), np.zeros((2, 1)), np.zeros((2, 1)), ("elbow_flexion",))
    with pytest.raises(myodyn.InputError, match="at least 3 time nodes"):
        myodyn.inverse(model, short, method="dynamic")

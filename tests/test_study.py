"""Studies (issue 7): checked study files, outcomes, resumable execution (a killed worker, a killed
parent), Dask on a LocalCluster, sensitivities, and the batched native integration."""
from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import myodyn
from myodyn.study import read_study, run_study, study_from_dict
from myodyn.study.sensitivity import first_order_index



def _arrow():
    pytest.importorskip("pyarrow")      # results.parquet (the study extra); the checks before running need none

EXC = {"flexor": {"step": {"time": 0.1, "before": 0.01, "after": 0.5}}, "extensor": 0.01}


def _write_study(folder: Path, n=120, chunk=1, rtol=1e-6, extra_outcomes=()):
    """A study file with scenarios, a grid and a seeded sample (n cases); its path."""
    text = f"""
model: elbow
task:
  simulate: {{excitations: exc.csv, t_end: 1.0, initial: {{elbow_flexion: 30deg}}, rtol: {rtol}, atol: {rtol * 1e-2}}}
vary:
  scenarios:
    weak_flexor: {{/forceset/flexor/max_isometric_force: {{scale: 0.4}}}}
    stiff_tendon: "flexor.tendon_slack_length *= 0.97"
    delay: "excitation delay 0.05 s"
  grid:
    /forceset/flexor/max_isometric_force: {{scale: [0.6, 0.8, 1.0]}}
  sample:
    n: {n}
    seed: 1
    params:
      /forceset/flexor/max_isometric_force: {{scale: {{uniform: [0.5, 1.0]}}}}
      /forceset/extensor/max_isometric_force: {{scale: {{normal: {{mean: 1.0, sd: 0.1, bounds: [0.7, 1.3]}}}}}}
      flexor.tendon_slack_length: {{scale: {{uniform: [0.94, 1.06]}}}}
outcomes: [peak_angle, final_angle, peak_tendon_force, effort{''.join(', ' + o for o in extra_outcomes)}]
options: {{chunk_size: {chunk}}}
"""
    t = np.round(np.arange(0, 1.0001, 0.01), 10)
    flex = np.where(t >= 0.1, 0.5, 0.01)
    pd.DataFrame({"time": t, "flexor": flex, "extensor": 0.01}).to_csv(folder / "exc.csv", index=False)
    path = folder / "study.yaml"
    path.write_text(text)
    return path


def _cli(args, **kw):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, "-m", "myodyn.cli", "study", *map(str, args)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True, **kw)


def _journal_cases(out: Path):
    p = out / "journal.jsonl"
    if not p.exists():
        return []
    cases = []
    for line in p.read_text().splitlines()[1:]:
        try:
            cases.append(json.loads(line)["case"])
        except (json.JSONDecodeError, KeyError):
            pass
    return cases


def _wait_for(out, count, proc, timeout=60):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if len(_journal_cases(out)) >= count:
            return True
        if proc.poll() is not None:
            return False
        time.sleep(0.01)
    return False


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted run (in this process, one worker) that the interrupted ones must match."""
    _arrow()
    folder = tmp_path_factory.mktemp("study_ref")
    path = _write_study(folder)
    study = read_study(path)
    study.options["chunk_size"] = 7        # other chunks than the runs it is compared with: a case's numbers are its own
    table = run_study(study, folder / "out", workers=1, progress=False)
    return path, study, table


def test_study_file_cases_and_modifiers(tmp_path):
    path = _write_study(tmp_path, n=5)
    s = read_study(path)
    ids = [c.id for c in s.cases]
    assert ids[:4] == ["baseline", "weak_flexor", "stiff_tendon", "delay"]        # the baseline always comes first
    assert len(ids) == 4 + 3 + 5
    c = {c.id: c for c in s.cases}
    assert c["weak_flexor"].values == {"/forceset/flexor/max_isometric_force": pytest.approx(240.0)}
    assert c["stiff_tendon"].values["/forceset/flexor/tendon_slack_length"] == pytest.approx(0.14 * 0.97)
    assert c["delay"].values == {"excitation_delay": pytest.approx(0.05)}
    assert [c[f"grid-{i:04d}"].values["/forceset/flexor/max_isometric_force"] for i in range(3)] == \
        pytest.approx([360.0, 480.0, 600.0])
    draws = [c[f"sample-{i:04d}"].values for i in range(5)]
    again = [x.values for x in read_study(path).cases if x.group == "sample"]
    assert draws == again                                                         # seeded: the same cases
    for d in draws:
        assert 300.0 <= d["/forceset/flexor/max_isometric_force"] <= 600.0
        assert 560.0 <= d["/forceset/extensor/max_isometric_force"] <= 1040.0     # normal, truncated to the bounds
    s2 = study_from_dict({"model": "elbow", "task": {"simulate": {"t_end": 0.5}},
                          "vary": {"scenarios": {"contracture": {"elbow_limit.upper_limit": {"set": "100 deg"}},
                                                 "weaker": {"flexor/max_isometric_force": {"add": -100}}}}})
    v = {c.id: c.values for c in s2.cases}
    assert v["contracture"] == {"/forceset/elbow_limit/upper_limit": pytest.approx(math.radians(100))}
    assert v["weaker"] == {"/forceset/flexor/max_isometric_force": pytest.approx(500.0)}


def test_bad_parameter_path_rejected_before_any_case(tmp_path):
    path = _write_study(tmp_path, n=3)
    path.write_text(path.read_text().replace("/forceset/flexor/max_isometric_force: {scale: 0.4}",
                                             "/forceset/flexr/max_isometric_forc: {scale: 0.4}"))
    with pytest.raises(myodyn.InputError, match=r"weak_flexor.*'/forceset/flexr/max_isometric_forc'.*nearest valid "
                                                r"names: /forceset/flexor/max_isometric_force"):
        read_study(path)
    proc = _cli([path, "--out", tmp_path / "out", "--workers", "1"])
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert "/forceset/flexr/max_isometric_forc" in err.decode() and "/forceset/flexor/max_isometric_force" in err.decode()
    assert not (tmp_path / "out").exists()                                     # nothing ran, nothing written
    with pytest.raises(myodyn.InputError, match="unknown outcome 'peak_angel'; did you mean peak_angle"):
        study_from_dict({"model": "elbow", "task": {"simulate": {"t_end": 0.5}}, "outcomes": ["peak_angel"]})


def test_weak_flexor_flexes_the_elbow_less(reference):
    path, _, table = reference
    t = table.set_index("case")
    assert (table["status"] == "ok").all()
    assert t.loc["weak_flexor", "peak_angle"] < t.loc["baseline", "peak_angle"] - 20.0     # deg
    assert t.loc["weak_flexor", "peak_tendon_force.flexor"] < t.loc["baseline", "peak_tendon_force.flexor"]
    # and the sweep is monotone: a stronger flexor never flexes less
    grid = table[table["group"] == "grid"].sort_values("/forceset/flexor/max_isometric_force")
    assert np.all(np.diff(grid["peak_angle"].to_numpy()) >= -1e-6)
    # the table is tidy: case, group, one column per varied path, status, outcomes (angles in degrees)
    assert list(table.columns[:2]) == ["case", "group"]
    assert {"/forceset/flexor/max_isometric_force", "excitation_delay", "status", "peak_tendon_force.extensor"} \
        <= set(table.columns)
    r = myodyn.simulate(myodyn.load("elbow"), Path(path).parent / "exc.csv", 1.0, {"elbow_flexion": math.radians(30)}, 0.01)
    assert t.loc["baseline", "peak_angle"] == pytest.approx(math.degrees(r["elbow_flexion"].max()), abs=1e-6)


def test_study_resumes_after_the_parent_is_killed(reference, tmp_path):
    path, study, ref = reference
    out = tmp_path / "out"
    proc = _cli([path, "--out", out, "--workers", "2", "--no-report", "--quiet"], cwd=tmp_path)
    reached = _wait_for(out, 15, proc)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done = _journal_cases(out)
    assert reached and 15 <= len(done) < len(study.cases), f"kill came at {len(done)} of {len(study.cases)} cases"
    proc = _cli([path, "--out", out, "--workers", "2", "--no-report", "--quiet"], cwd=tmp_path)
    proc.communicate(timeout=120)
    assert proc.returncode == 0
    cases = _journal_cases(out)
    assert sorted(cases) == sorted(c.id for c in study.cases)                   # none lost, none twice
    pd.testing.assert_frame_equal(pd.read_csv(out / "results.csv"), pd.read_csv(Path(path).parent / "out" / "results.csv"))
    pd.testing.assert_frame_equal(pd.read_parquet(out / "results.parquet"), ref)


def _children(pid):
    kids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
                ppid = int(stat.rsplit(")", 1)[1].split()[1])
                cmd = (d / "cmdline").read_bytes().decode(errors="replace")
            except (OSError, ValueError, IndexError):
                continue
            if ppid == pid:
                kids.append((int(d.name), cmd))
    return kids


def test_study_survives_a_killed_worker(reference, tmp_path):
    path, study, ref = reference
    out = tmp_path / "out"
    # forward simulations run in the study's own process (threads) unless asked for worker processes
    isolated = Path(path).parent / "study_processes.yaml"
    isolated.write_text(Path(path).read_text().replace("options: {chunk_size: 1}", "options: {chunk_size: 1, processes: true}"))
    assert read_study(isolated).options["processes"] is True
    proc = _cli([isolated, "--out", out, "--workers", "2", "--no-report", "--quiet"], cwd=tmp_path)
    assert _wait_for(out, 10, proc)
    workers = [pid for pid, cmd in _children(proc.pid) if "spawn_main" in cmd or "multiprocessing.spawn" in cmd]
    assert workers, _children(proc.pid)
    os.kill(workers[0], signal.SIGKILL)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err.decode()[-2000:]
    cases = _journal_cases(out)
    assert sorted(cases) == sorted(c.id for c in study.cases)
    pd.testing.assert_frame_equal(pd.read_parquet(out / "results.parquet"), ref)


def test_dask_local_cluster_gives_the_same_table(reference, tmp_path):
    distributed = pytest.importorskip("distributed")
    path, study, ref = reference
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        table = run_study(read_study(path), tmp_path / "out", scheduler=client, progress=False)
    pd.testing.assert_frame_equal(table, ref)


def test_batched_native_integration_matches_simulate():
    from myodyn.simulate import simulate_batch
    model = myodyn.load("elbow")
    exc = {"flexor": myodyn.Step(0.1, 0.01, 0.5),
           "extensor": myodyn.PulseTrain(start=0.5, width=0.2, period=1.0, amplitude=0.2, baseline=0.01)}
    overrides = [{}, {"flexor/max_isometric_force": 250.0}, {"flexor/tendon_slack_length": 0.135,
                                                              "extensor/optimal_fiber_length": 0.11}]
    integ = myodyn.Rosenbrock(rtol=1e-6, atol=1e-8)
    b = simulate_batch(model, exc, 1.0, {"elbow_flexion": 0.5}, 0.01, parameters=overrides, integrator=integ, threads=2)
    assert b.status == ["ok"] * 3
    for k, ov in enumerate(overrides):
        # the initial equilibria, solved for all cases at once, agree with the scalar solver to round-off
        x0 = myodyn.initial_state(model, {"elbow_flexion": 0.5}, [0.01, 0.01], model.parameter_vector(ov))
        assert np.max(np.abs(b.states[k, 0] - x0)) < 1e-13
        # from the same initial state, the batched C loop gives simulate's numbers exactly
        same = dict(zip(model.states.names, b.states[k, 0]))
        r = myodyn.simulate(model, exc, 1.0, same, 0.01, parameters=ov, integrator=integ)
        X = np.column_stack([r[n] for n in model.states.names])
        assert np.max(np.abs(b.states[k] - X)) == 0.0
        # and from simulate's own equilibrium, within the integration tolerance
        r = myodyn.simulate(model, exc, 1.0, {"elbow_flexion": 0.5}, 0.01, parameters=ov, integrator=integ)
        X = np.column_stack([r[n] for n in model.states.names])
        assert np.max(np.abs(b.states[k] - X) / (1e-6 * np.abs(X) + 1e-8)) < 100


def test_local_and_global_sensitivities(reference, tmp_path):
    from myodyn.study.sensitivity import global_indices, local_sensitivities
    _, study, table = reference
    g = global_indices(study, table).set_index(["parameter", "outcome"])
    # the flexor's strength, not the extensor's, decides the flexor's peak force
    assert g.loc[("/forceset/flexor/max_isometric_force", "peak_tendon_force.flexor"), "first_order_index"] > 0.8
    assert g.loc[("/forceset/extensor/max_isometric_force", "peak_tendon_force.flexor"), "first_order_index"] < 0.2
    loc = local_sensitivities(study).set_index(["parameter", "outcome"])
    assert loc.loc[("/forceset/flexor/max_isometric_force", "peak_tendon_force.flexor"), "derivative"] > 0
    # the estimator on a function with known indices: y = x1 + x2 / 2, x uniform: S1 = 0.8, S2 = 0.2
    rng = np.random.default_rng(3)
    x = rng.uniform(-1, 1, (3, 4000))
    y = x[0] + 0.5 * x[1]
    assert first_order_index(x[0], y) == pytest.approx(0.8, abs=0.03)
    assert first_order_index(x[1], y) == pytest.approx(0.2, abs=0.03)
    assert first_order_index(x[2], y) < 0.03


def test_report_and_trajectories(tmp_path):
    _arrow()
    from myodyn.study import read_trajectory, run
    path = _write_study(tmp_path, n=8, chunk=4, extra_outcomes=("rms_vs_baseline", "{time_to_target: {angle: 90 deg}}"))
    table = run(path, tmp_path / "out", workers=1, trajectories=True, progress=False)
    out = tmp_path / "out"
    for f in ("results.csv", "results.parquet", "summary.md", "fig_peak_angle.png", "fig_scenarios.png",
              "sensitivity_local.csv", "sensitivity_global.csv"):
        assert (out / f).exists(), f
    text = (out / "summary.md").read_text()
    assert "weak_flexor" in text and "flexor max isometric force 600 -> 240 N (-60 %)" in text
    t = table.set_index("case")
    assert t.loc["baseline", "rms_vs_baseline"] == 0.0
    assert t.loc["delay", "time_to_target"] > t.loc["baseline", "time_to_target"]    # a late excitation, a late arrival
    traj = pd.read_parquet(out / "trajectories")
    assert set(traj["case"].astype(str)) == set(table["case"])
    d = read_trajectory(out, "delay")
    assert {"time", "/jointset/elbow/elbow_flexion/value", "/forceset/flexor|tendon_force", "/forceset/flexor"} <= set(d.columns)
    assert d["/forceset/flexor"][d["time"] < 0.149].max() < 0.02 and d["/forceset/flexor"].iloc[-1] == 0.5


def test_inverse_task_weak_flexor_needs_more_activation(tmp_path):
    _arrow()
    t = np.linspace(0, 1, 101)
    pd.DataFrame({"time": t, "elbow_flexion": 0.8 + 0.5 * np.sin(2 * np.pi * t)}).to_csv(tmp_path / "motion.csv",
                                                                                        index=False)
    s = study_from_dict({"model": "elbow", "task": {"inverse": {"motion": "motion.csv", "method": "static"}},
                         "vary": {"scenarios": {"weak_flexor": "flexor.max_isometric_force *= 0.4"}},
                         "outcomes": ["peak_moment", "peak_activation", "effort"]}, base_dir=tmp_path)
    table = run_study(s, tmp_path / "out", workers=1, progress=False).set_index("case")
    assert (table["status"] == "ok").all()
    # the same motion needs the same net moment, and a weaker flexor more activation to supply it
    assert table.loc["weak_flexor", "peak_moment"] == pytest.approx(table.loc["baseline", "peak_moment"], rel=1e-9)
    assert table.loc["weak_flexor", "peak_activation.flexor"] > 2 * table.loc["baseline", "peak_activation.flexor"]
    with pytest.raises(myodyn.InputError, match="excitation_delay applies to simulate tasks only"):
        study_from_dict({"model": "elbow", "task": {"inverse": {"motion": "motion.csv"}},
                         "vary": {"scenarios": {"late": "excitation delay 0.05 s"}}}, base_dir=tmp_path)


def test_failed_cases_are_recorded_and_bad_values_rejected(tmp_path):
    _arrow()
    s = study_from_dict({"model": "elbow", "task": {"simulate": {"t_end": 0.3, "excitations": {"flexor": 0.3}}},
                         "vary": {"scenarios": {"no_equilibrium": "flexor.tendon_slack_length *= 3"},
                                  "grid": {"flexor.max_isometric_force": {"scale": [0.5, 1.0]}}},
                         "outcomes": ["peak_angle"]})
    table = run_study(s, tmp_path / "out", workers=1, progress=False).set_index("case")
    # the failing case says why (with the value it ran with); the others ran
    assert "no muscle equilibrium" in table.loc["no_equilibrium", "status"]
    assert "tendon_slack_length 0.42 m" in table.loc["no_equilibrium", "status"]
    assert np.isnan(table.loc["no_equilibrium", "peak_angle"])
    assert (table.drop("no_equilibrium")["status"] == "ok").all()
    with pytest.raises(myodyn.InputError, match=r"scenarios\.neg.*max_isometric_force = -10 is outside its allowed range"):
        study_from_dict({"model": "elbow", "task": {"simulate": {"t_end": 0.3}},
                         "vary": {"scenarios": {"neg": "flexor.max_isometric_force = -10"}}})
    with pytest.raises(myodyn.InputError, match=r"sample \d+ \(narrow the distribution or give it bounds\)"):
        study_from_dict({"model": "elbow", "task": {"simulate": {"t_end": 0.3}},
                         "vary": {"sample": {"n": 50, "params": {"flexor.max_isometric_force":
                                                                 {"add": {"normal": {"mean": 0, "sd": 400}}}}}}})


def test_exact_local_sensitivities_match_finite_differences(reference):
    from myodyn.study.sensitivity import exact_local_sensitivities, local_sensitivities
    _, study, _ = reference
    ex = exact_local_sensitivities(study).set_index(["parameter", "outcome"])
    fd = local_sensitivities(study).set_index(["parameter", "outcome"])
    for key in [("/forceset/flexor/max_isometric_force", "final_angle"),
                ("/forceset/flexor/tendon_slack_length", "final_angle"),
                ("/forceset/flexor/tendon_slack_length", "peak_angle"),
                ("/forceset/extensor/max_isometric_force", "peak_tendon_force.extensor")]:
        assert ex.loc[key, "derivative"] == pytest.approx(fd.loc[key, "derivative"], rel=0.02), key
    # (the flexor's peak force is left out: its peak moves from one output sample to the next at the
    # baseline, so it has two one-sided derivatives, 0.37 and 0.47 N/N; the central difference straddles them)


def test_track_task_weak_flexor_needs_more_activation(tmp_path):
    """A tracking study (the built-in Thelen elbow: continuation and the rate term by default): both
    cases converge and track the same motion; the weakened flexor needs more activation for it."""
    _arrow()
    (tmp_path / "problem.yaml").write_text(
        "target: {function: minimum_jerk, coordinate: elbow_flexion, start: 30deg, end: 80deg}\n"
        "solver: {mesh: 20}\n")
    s = study_from_dict({"model": "elbow", "task": {"track": {"problem": "problem.yaml"}},
                         "vary": {"scenarios": {"weak_flexor": "flexor.max_isometric_force *= 0.5"}},
                         "outcomes": ["peak_activation", {"report": {"keys": ["converged", "rms_error_deg",
                                                                               "replay_rms_error_deg"]}}]},
                        base_dir=tmp_path)
    table = run_study(s, tmp_path / "out", workers=1, progress=False).set_index("case")
    assert (table["status"] == "ok").all(), table["status"].to_dict()
    assert table["report.converged"].all()
    # measured on 20 intervals: RMS 0.043 and 0.10 deg, replay 0.31 and 0.21 deg
    assert (table["report.rms_error_deg"] < 0.3).all() and (table["report.replay_rms_error_deg"] < 0.5).all()
    ratio = table.loc["weak_flexor", "peak_activation.flexor"] / table.loc["baseline", "peak_activation.flexor"]
    assert 1.5 < ratio < 2.5                     # half the strength, about twice the activation (measured 2.1)


def test_samples_drawn_at_once_are_the_per_sample_definition():
    """The sample is drawn column by column (all n at once); each case is still default (op) ppf(u_ij)
    with u the seeded (n, k) matrix, the distributions' inverse CDFs those of scipy.stats."""
    from scipy import stats
    n, seed = 400, 7
    params = {"/forceset/flexor/max_isometric_force": {"scale": {"uniform": [0.5, 1.0]}},
              "flexor.tendon_slack_length": {"scale": {"normal": {"mean": 1.0, "sd": 0.03, "bounds": [0.9, 1.1]}}},
              "extensor/max_isometric_force": {"set": {"lognormal": {"median": 600, "sigma": 0.1}}},
              "flexor/activation_time_constant": {"set": {"triangular": [0.008, 0.01, 0.015]}},
              "extensor/optimal_fiber_length": {"add": {"normal": {"mean": 0.0, "sd": 0.002}}},
              "excitation_delay": {"set": {"choice": ["0 ms", "20 ms", "40 ms"]}}}
    s = study_from_dict({"model": "elbow", "task": {"simulate": {"t_end": 0.2}},
                         "vary": {"sample": {"n": n, "seed": seed, "params": params}}})
    model = s.model
    U = np.random.default_rng(seed).random((n, len(params)))
    d = {p: model.parameter_values[model.parameters.index(p)] for p in model.parameters.names}
    expect = {
        "/forceset/flexor/max_isometric_force": d["/forceset/flexor/max_isometric_force"] * (0.5 + 0.5 * U[:, 0]),
        "/forceset/flexor/tendon_slack_length": d["/forceset/flexor/tendon_slack_length"]
        * stats.truncnorm(-0.1 / 0.03, 0.1 / 0.03, loc=1.0, scale=0.03).ppf(U[:, 1]),
        "/forceset/extensor/max_isometric_force": 600 * np.exp(0.1 * stats.norm.ppf(U[:, 2])),
        "/forceset/flexor/activation_time_constant": stats.triang(0.002 / 0.007, loc=0.008, scale=0.007).ppf(U[:, 3]),
        "/forceset/extensor/optimal_fiber_length": d["/forceset/extensor/optimal_fiber_length"]
        + stats.norm(0.0, 0.002).ppf(U[:, 4]),
        "excitation_delay": np.array([0.0, 0.02, 0.04])[np.minimum((U[:, 5] * 3).astype(int), 2)],
    }
    cases = [c for c in s.cases if c.group == "sample"]
    assert [c.id for c in cases] == [f"sample-{i:04d}" for i in range(n)]
    for path, want in expect.items():
        got = np.array([c.values[path] for c in cases])
        # measured: at most 4e-16 relative (one rounding) from scipy.stats' own inverse CDFs
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=0)
    # the upper tail keeps its digits: u near 1 in a wide normal
    from myodyn.study.spec import Distribution
    u = 1 - np.logspace(-3, -12, 10)
    np.testing.assert_allclose(Distribution("normal", (0.0, 1.0, -8.0, 8.0)).ppf(u),
                               stats.truncnorm(-8, 8).ppf(u), rtol=1e-11)


def test_duplicate_case_names_are_caught():
    # a scenario may not take the name of a generated case (one pass over the ids finds it)
    with pytest.raises(myodyn.InputError, match=r"case names must be unique, repeated: \['sample-0002'\]"):
        study_from_dict({"model": "elbow", "task": {"simulate": {"t_end": 0.2}},
                         "vary": {"scenarios": {"sample-0002": "flexor.max_isometric_force *= 0.5"},
                                  "sample": {"n": 5, "params": {"flexor.max_isometric_force":
                                                                {"scale": {"uniform": [0.5, 1.0]}}}}}})
    with pytest.raises(myodyn.InputError, match=r"options: unknown field\(s\) \['chunk'\]"):
        study_from_dict({"model": "elbow", "task": {"simulate": {"t_end": 0.2}}, "options": {"chunk": 5}})


def test_outcomes_over_the_case_axis_are_the_per_case_values():
    """A batch of cases is evaluated in one pass over (n_case, n_t) arrays: the same numbers as
    one case at a time, a NaN for a case that never crosses the target."""
    from myodyn.study.outcomes import Trajectory, parse_outcomes
    model = myodyn.load("elbow")
    outcomes = parse_outcomes(["peak_angle", "min_angle", "final_angle", "range_of_motion", "peak_speed",
                               {"time_to_target": {"angle": "60 deg"}}, "peak_tendon_force", "peak_activation",
                               "effort", "rms_vs_baseline"], model, "simulate", "test")
    rng = np.random.default_rng(0)
    t = np.linspace(0, 1, 51)
    q = np.radians(30) + np.radians(60) * np.sin(np.pi * t)[None, :] * rng.uniform(0.2, 1.2, (6, 1))
    cols = {"/jointset/elbow/elbow_flexion/value": q, "/jointset/elbow/elbow_flexion/speed": np.gradient(q, t, axis=1)}
    for m in model.muscle_names:
        cols[f"/forceset/{m}|tendon_force"] = rng.uniform(0, 500, (6, t.size))
        cols[f"/forceset/{m}/activation"] = rng.uniform(0, 1, (6, t.size))
    base = Trajectory(t, {k: v[0] for k, v in cols.items()})
    batch = Trajectory(t, cols)
    together = {}
    for o in outcomes:
        together.update(o.evaluate(batch, base))
    for k in range(6):
        one = Trajectory(t, {n: v[k] for n, v in cols.items()})
        for o in outcomes:
            for col, v in o.evaluate(one, base).items():
                assert isinstance(v, float)
                assert together[col][k] == v or (math.isnan(v) and math.isnan(together[col][k])), (col, k)
    assert np.isnan(together["time_to_target"]).any() and not np.isnan(together["time_to_target"]).all()


def test_threads_in_the_study_process_give_the_same_table(reference, tmp_path, monkeypatch):
    """Two workers on a forward-simulation study: its chunks run here, each one batched C call on two
    threads, no worker process started; the table is the one-worker run's, number for number."""
    from myodyn.study import execute
    path, _, ref = reference
    study = read_study(path)
    study.options.pop("chunk_size")                # the threaded chunking (about ten chunks)
    assert len(execute._chunks(study, study.cases, 2, threaded=True)) == 10
    started = []
    real = execute._run_local
    monkeypatch.setattr(execute, "_run_local", lambda *a, **k: started.append(a) or real(*a, **k))
    table = run_study(study, tmp_path / "out", workers=2, progress=False)
    assert not started                             # no process pool
    pd.testing.assert_frame_equal(table, ref)

"""Excitations from motion (issue 15): myodyn's dynamic inverse against OpenSim 4.6 MocoInverse, side by side.

    python benchmarks/inverse_vs_moco.py [--models elbow1dof_DeGrooteFregly2016Muscle,...] [--rate 1000]
        [--filter none|6] [--timeout 600] [--moco-timeout 600] [--moco-tol 1e-3] [--mesh-interval 0.02]
        [--moco-activations] [--no-cli] [--no-moco] [--option NAME=VALUE ...] [--label TEXT] [--out benchmarks/results/inverse_vs_moco.txt]

Motions (tests/reference/motions.py, written as OpenSim .mot files in degrees at RATE Hz, times to 6
decimals): elbow1dof models ``elbow_flexion`` (minimum-jerk 30 -> 90 deg over [0, 1] s, hold to 1.5 s);
arm2dof models ``arm_reach`` (shoulder 0 -> 45 deg over [0, 1] s, elbow 30 -> 90 deg over [0.2, 1.2] s,
hold to 1.5 s). ``--filter``: none (default: the motions are exact and smooth; myodyn
``smoothing=Interpolate()``, Moco no TabOpLowPassFilter) or a cutoff in Hz for both (myodyn
``Butterworth(cutoff)``, Moco ``TabOpLowPassFilter(cutoff)``).

Per model:
* myodyn API: ``myodyn.inverse(model, MOTION, method="dynamic", smoothing=...)`` timed as a whole call
  (benchmarks/_myodyn_inverse.py, its own process, the compiled library built before the timing), stopped
  at ``--timeout`` s ("timeout"); ``--option NAME=VALUE`` passes options of the rewrite
  (``mesh_interval=0.02``) to whichever of ``myodyn.inverse`` / ``DynamicOptimization`` has them;
* myodyn CLI: ``myodyn inverse MODEL --motion MOTION --method dynamic --out x.csv`` (``--filter``
  as above) as a user runs it, a fresh process (imports, model, solve, writing), the same time limit;
  skipped when the API call timed out or failed;
* Moco: benchmarks/_moco_inverse.py (MocoInverse, its set-up in that file's docstring: mesh interval
  ``--mesh-interval``, tolerance ``--moco-tol``, no reserves, minimize_sum_squared_activations off so that its
  objective is myodyn's, the sum of squared excitations; ``--moco-activations`` turns it on); for Thelen2003 and Millard2012 files once on the
  file's own muscles and once with ModOpReplaceMusclesWithDeGrooteFregly2016.
Reported: wall time and status of each; myodyn's ``replay_max_error_deg`` (its report: replay from the
solution's own initial state); "user replay": ``myodyn.simulate`` of the excitations (linear between
samples) from the motion's first pose and speed, activation = excitation(0) and muscle equilibrium (the
natural start a user's replay has), max |q - motion| (deg) over the motion's samples; the same user
replay of Moco's excitations (clipped to [0, 1]: IPOPT leaves bound violations of ~1e-10; not for the
replaced-muscle runs: other muscles); max |e_moco - e_myodyn|
over Moco's time points (myodyn's excitations interpolated linearly), where both succeed.
"""
import argparse
import json
import math
import os
import shlex
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import myodyn
from _timing import load_note, time_later_calls, write_results

ROOT = Path(__file__).resolve().parents[1]
HERE = Path(__file__).resolve().parent
MODELS = ROOT / "src" / "myodyn" / "models"   # the shipped models
sys.path.insert(0, str(ROOT / "tests" / "reference"))
import motions  # noqa: E402  (the issue's motions; numpy only)

DEFAULT_MODELS = ("elbow1dof_DeGrooteFregly2016Muscle", "elbow1dof_Thelen2003Muscle",
                  "elbow1dof_Millard2012EquilibriumMuscle", "elbow1dof_RigidTendonMuscle",
                  "arm2dof_DeGrooteFregly2016Muscle")
ALL_MODELS = DEFAULT_MODELS + ("arm2dof_Thelen2003Muscle", "arm2dof_Millard2012EquilibriumMuscle",
                               "arm2dof_RigidTendonMuscle")
MOTION_OF = {"elbow1dof": "elbow_flexion", "arm2dof": "arm_reach"}


def run_limited(cmd, timeout, cwd=None):
    """(returncode or None on timeout, stdout, stderr, wall s) of ``cmd`` in its own process group, the
    group killed at ``timeout`` s."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=cwd,
                            start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout)
        return proc.returncode, out, err, time.perf_counter() - t0
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        return None, out, err, time.perf_counter() - t0


def last_line(text, default=""):
    lines = [ln for ln in (text or "").strip().splitlines() if ln.strip()]
    return lines[-1].strip() if lines else default


def read_table(path):
    """(names, data) of a CSV or .sto file written by myodyn or Moco."""
    path = Path(path)
    if path.suffix.lower() == ".csv":
        import pandas as pd
        df = pd.read_csv(path, comment="#")
        return list(df.columns), df.to_numpy(dtype=float)
    from myodyn.io.sto import read_sto
    _, names, data = read_sto(path)
    return list(names), np.asarray(data, dtype=float)


def excitations(model, names, data):
    """{"time": t, muscle: e} from a table with /forceset/NAME columns (None if any is missing)."""
    cols = {}
    for m in model.muscle_names:
        key = f"/forceset/{m}"
        if key not in names:
            return None
        cols[m] = data[:, names.index(key)]
    return {"time": data[:, names.index("time")], **cols}


def user_replay(model, exc, motion_name, t_samples, initial=None):
    """Max |q_simulated - q_motion| (deg) over the motion's samples: ``exc`` simulated from the motion's
    first pose and speed (activation = excitation(0), muscle equilibrium), ``initial`` overriding states."""
    exact = motions.evaluate(motion_name, t_samples, degrees=False)
    init = {}
    for c, (q, qd, _) in exact.items():
        init[c] = float(q[0])
        init[f"{c}/speed"] = float(qd[0])
    init.update(initial or {})
    t_end = float(t_samples[-1])
    sim = myodyn.simulate(model, exc, t_end=t_end, initial=init, output_dt=float(t_samples[1] - t_samples[0]))
    err = 0.0
    for c, (q, _, _) in exact.items():
        qs = np.interp(t_samples, sim.time, sim[c])
        err = max(err, float(np.max(np.abs(np.degrees(qs - q)))))
    return err


def moco_initial_states(model, names, data):
    """Moco's solution's muscle states at its first time, by myodyn's state names (those both have)."""
    keep = {}
    for n in model.states.names:
        if n in names and not n.startswith("/jointset/"):
            keep[n] = float(data[0, names.index(n)])
    return keep


def run_moco(model_file, mot, work, a, replace_dgf):
    sol = work / ("moco_dgf.sto" if replace_dgf else "moco.sto")
    cmd = [sys.executable, str(HERE / "_moco_inverse.py"), str(model_file), str(mot), "--mesh-interval",
           str(a.mesh_interval), "--cutoff", a.filter, "--tol", str(a.moco_tol), "--out", str(sol)]
    if replace_dgf:
        cmd.append("--replace-dgf")
    if a.moco_activations:
        cmd.append("--activations")
    rc, out, err, wall = run_limited(cmd, a.moco_timeout, cwd=work)
    if rc is None:
        return {"status": f"timeout ({a.moco_timeout:g} s)", "success": False, "wall_s": wall}, None
    try:
        info = json.loads(last_line(out))
    except ValueError:
        msg = next((ln for ln in reversed((err or "").splitlines()) if "rror" in ln), last_line(err, f"exit {rc}"))
        return {"status": f"error (exit {rc}): {msg.strip()[:160]}", "success": False, "wall_s": wall}, None
    return info, (sol if sol.exists() else None)


def run_myodyn_api(model_file, mot, work, a):
    out_dir = work / "myodyn_api"
    cmd = [sys.executable, str(HERE / "_myodyn_inverse.py"), str(model_file), str(mot), str(out_dir),
           "--filter", a.filter] + [x for o in a.option for x in ("--option", o)]
    rc, out, err, wall = run_limited(cmd, a.timeout, cwd=work)
    if rc is None:
        return {"status": f"timeout ({a.timeout:g} s)", "success": False, "wall_s": wall}, None
    run = out_dir / "run.json"
    if rc != 0 or not run.exists():
        return {"status": f"error (exit {rc}): {last_line(err, '?')[:200]}", "success": False, "wall_s": wall}, None
    info = json.loads(run.read_text())
    info["status"] = "ok" if info["success"] else f"FAILED: {info.get('message', '')[:200]}"
    return info, out_dir / "result.csv"


def run_myodyn_cli(model_file, mot, work, a):
    cmd = [sys.executable, "-m", "myodyn.cli", "inverse", str(model_file), "--motion", str(mot), "--method",
           "dynamic", "--out", str(work / "cli.csv")]
    if a.filter == "none":
        cmd += ["--filter", "none"]
    else:
        cmd += ["--cutoff", a.filter]
    cmd += a.cli_arg
    rc, out, err, wall = run_limited(cmd, a.timeout, cwd=work)
    if rc is None:
        return {"status": f"timeout ({a.timeout:g} s)", "wall_s": wall}
    status = "ok (exit 0)" if rc == 0 else f"exit {rc}: {last_line(err) or last_line(out)}"
    return {"status": status[:200], "wall_s": wall}


def fmt_s(x):
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.1f}"


def fmt_deg(x):
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.3g}"


def main(argv=None):
    time_later_calls()
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--models", default=",".join(DEFAULT_MODELS), help="comma-separated, or 'all'")
    ap.add_argument("--rate", type=int, default=1000, help="sampling rate of the motion files, Hz")
    ap.add_argument("--filter", default="none", help="none, or a low-pass cutoff in Hz for both")
    ap.add_argument("--timeout", type=float, default=600.0, help="time limit of each myodyn run, s")
    ap.add_argument("--moco-timeout", type=float, default=600.0, help="time limit of each Moco run, s")
    ap.add_argument("--moco-tol", type=float, default=1e-3, help="MocoInverse convergence and constraint tolerance")
    ap.add_argument("--mesh-interval", type=float, default=0.02, help="MocoInverse mesh interval, s")
    ap.add_argument("--moco-activations", action="store_true",
                    help="MocoInverse's set_minimize_sum_squared_activations(True) (its objective then differs from myodyn's)")
    ap.add_argument("--no-cli", action="store_true", help="skip the myodyn command-line runs")
    ap.add_argument("--no-moco", action="store_true", help="skip MocoInverse")
    ap.add_argument("--option", action="append", default=[], metavar="NAME=VALUE",
                    help="option of myodyn's dynamic inverse (see _myodyn_inverse.py), repeatable")
    ap.add_argument("--cli-arg", action="append", default=[], metavar="ARG",
                    help="extra argument of the myodyn inverse command (e.g. --cli-arg=--mesh-interval "
                         "--cli-arg=0.02), repeatable")
    ap.add_argument("--label", default="", help="a line saying what code this run measures")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "inverse_vs_moco.txt"))
    a = ap.parse_args(argv)
    names = ALL_MODELS if a.models == "all" else tuple(a.models.split(","))
    cmd = "python benchmarks/inverse_vs_moco.py " + shlex.join(argv if argv is not None else sys.argv[1:])
    git = subprocess.run(["git", "-C", str(ROOT), "log", "-1", "--format=%h %s"], capture_output=True, text=True)
    lines = [f"myodyn {myodyn.__version__} dynamic inverse vs OpenSim 4.6 MocoInverse: issue 15's motions at "
             f"{a.rate} Hz, filter {a.filter}; {load_note()}",
             f"code: {git.stdout.strip()[:100]}" + (f"; {a.label}" if a.label else ""),
             f"reproduce: {cmd.strip()}",
             f"myodyn: one call each, time limit {a.timeout:g} s, options {a.option or 'none'}; Moco: MocoInverse, "
             f"mesh interval {a.mesh_interval:g} s, tolerance {a.moco_tol:g}, no reserves, no filter"
             + (", + sum of squared activations" if a.moco_activations else "")
             if a.filter == "none" else
             f"myodyn: one call each, time limit {a.timeout:g} s, options {a.option or 'none'}; Moco: MocoInverse, "
             f"mesh interval {a.mesh_interval:g} s, tolerance {a.moco_tol:g}, no reserves, TabOpLowPassFilter({a.filter})"
             + (", + sum of squared activations" if a.moco_activations else ""),
             ""]
    table = []
    details = []

    def say(text=""):
        print(text, flush=True)
        details.append(text)

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for name in names:
            fam = name.split("_")[0]
            mname = MOTION_OF[fam]
            mot = motions.write_mot(mname, a.rate, tmp)
            t_samples = motions.sample_times(a.rate)
            model_file = MODELS / f"{name}.osim"
            model = myodyn.load(model_file)
            work = tmp / name
            work.mkdir()
            say(f"== {name} on {mot.name} ({t_samples.size} samples)")
            row = {"model": name}

            # myodyn, the API call
            info, res_path = run_myodyn_api(model_file, mot, work, a)
            st = info.get("stats", {}) or {}
            row["my_wall"], row["my_cpu"], row["my_status"] = info.get("wall_s"), info.get("cpu_s"), info["status"]
            row["my_replay"] = st.get("replay_max_error_deg", math.nan)
            row["my_iter"] = st.get("iterations", st.get("iter_count"))
            say(f"myodyn.inverse: {info['status']}; wall {fmt_s(info.get('wall_s'))} s, cpu "
                f"{fmt_s(info.get('cpu_s'))} s; stats {json.dumps(st)[:600]}")
            my_exc = None
            if res_path is not None:
                n_, d_ = read_table(res_path)
                my_exc = excitations(model, n_, d_)
                if my_exc is not None:
                    try:
                        row["my_user_replay"] = user_replay(model, my_exc, mname, t_samples)
                    except Exception as e:          # a replay that fails is reported, the rest still run
                        say(f"myodyn user replay: error {e}")
            # myodyn, the command
            if a.no_cli:
                row["cli_wall"], row["cli_status"] = None, "not run"
            elif info["status"].startswith("timeout"):
                row["cli_wall"], row["cli_status"] = None, "skipped (API call timed out)"
            elif not info.get("success"):
                row["cli_wall"], row["cli_status"] = None, "skipped (API call failed)"
            else:
                c = run_myodyn_cli(model_file, mot, work, a)
                row["cli_wall"], row["cli_status"] = c["wall_s"], c["status"]
            say(f"myodyn inverse (command): {row['cli_status']}; wall {fmt_s(row['cli_wall'])} s")

            # Moco
            variants = [False]
            if not a.no_moco and ("Thelen" in name or "Millard" in name):
                variants.append(True)
            for replace in (variants if not a.no_moco else []):
                key = "moco_dgf" if replace else "moco"
                minfo, sol = run_moco(model_file, mot, work, a, replace)
                row[f"{key}_wall"], row[f"{key}_cpu"], row[f"{key}_status"] = (minfo.get("wall_s"), minfo.get("cpu_s"),
                                                                               minfo["status"])
                say(f"MocoInverse{' (muscles replaced by DeGrooteFregly2016)' if replace else ''}: "
                    f"{json.dumps(minfo)}")
                if sol is None:
                    continue
                mn, md = read_table(sol)
                mexc = excitations(model, mn, md)
                if mexc is None:
                    continue
                for m in model.muscle_names:       # IPOPT's bounds hold to ~1e-9 (-2.7e-10 seen): back into [0, 1]
                    mexc[m] = np.clip(mexc[m], 0.0, 1.0)
                if my_exc is not None and minfo.get("success") and info.get("success"):
                    diff = max(float(np.max(np.abs(mexc[m] - np.interp(mexc["time"], my_exc["time"], my_exc[m]))))
                               for m in model.muscle_names)
                    row[f"{key}_diff"] = diff
                    say(f"  max |e_moco - e_myodyn| = {diff:.3g}")
                if not replace:
                    try:
                        row["moco_user_replay"] = user_replay(model, mexc, mname, t_samples)
                        row["moco_own_replay"] = user_replay(model, mexc, mname, t_samples,
                                                             moco_initial_states(model, mn, md))
                        say(f"  Moco's excitations replayed by myodyn: from the natural start "
                            f"{row['moco_user_replay']:.3g} deg, from Moco's initial muscle states "
                            f"{row['moco_own_replay']:.3g} deg")
                    except Exception as e:
                        say(f"  Moco replay: error {e}")
            say()
            table.append(row)

    head = (f"{'model':<40} {'myodyn s':>9} {'cpu s':>7} {'status':<24} {'replay':>7} {'user':>7} {'CLI s':>7}  "
            f"{'Moco s':>7} {'cpu s':>7} {'Moco status':<28} {'Moco user':>9} {'max de':>7}")
    out = [head]
    for r in table:
        moco_status = str(r.get("moco_status", "-"))
        out.append(f"{r['model']:<40} {fmt_s(r['my_wall']):>9} {fmt_s(r.get('my_cpu')):>7} {r['my_status'][:24]:<24} "
                   f"{fmt_deg(r.get('my_replay')):>7} {fmt_deg(r.get('my_user_replay')):>7} {fmt_s(r['cli_wall']):>7}  "
                   f"{fmt_s(r.get('moco_wall')):>7} {fmt_s(r.get('moco_cpu')):>7} {moco_status[:28]:<28} {fmt_deg(r.get('moco_user_replay')):>9} "
                   f"{fmt_deg(r.get('moco_diff')):>7}")
        if "moco_dgf_status" in r:
            out.append(f"{'  Moco, muscles -> DeGrooteFregly2016':<40} {'':>9} {'':>7} {'':<24} {'':>7} {'':>7} {'':>7}  "
                       f"{fmt_s(r.get('moco_dgf_wall')):>7} {fmt_s(r.get('moco_dgf_cpu')):>7} {str(r['moco_dgf_status'])[:28]:<28} {'':>9} "
                       f"{fmt_deg(r.get('moco_dgf_diff')):>7}")
        if not str(r["cli_status"]).startswith(("ok", "not run", "skipped")):
            out.append(f"{'  myodyn command:':<40} {r['cli_status']}")
    legend = ["", "cpu s: the process's CPU time over the same span (all its threads; less sensitive to the machine's "
              "load than wall time). myodyn s: the myodyn.inverse call (wall); status: its report; replay: its report's "
              "replay_max_error_deg (deg); user: the excitations replayed from the natural start (deg); CLI s: the "
              "myodyn inverse command (wall, whole process); Moco s: MocoInverse.solve() (wall); Moco user: Moco's "
              "excitations replayed by myodyn from the natural start (deg); max de: max |e_moco - e_myodyn|.", ""]
    write_results(lines + out + legend + details, a.out)


if __name__ == "__main__":
    main()

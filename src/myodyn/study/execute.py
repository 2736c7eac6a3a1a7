"""Running a study's cases: local worker processes or a Dask cluster, a journal that makes a
killed study resumable, a progress line.

The journal ``DIR/journal.jsonl`` holds one JSON line per finished case (its status and
outcomes), appended and forced to disk (fsync) as each chunk of cases completes, after their trajectories (if kept)
is written to ``DIR/trajectories/case=ID/part-0.parquet``. Its first line names the study's
fingerprint: a journal of a different study is refused. A restarted study reads the journal,
skips the cases it holds (a torn last line from a kill is ignored) and runs only the others, so
no case is lost or computed twice; the results table is always built from the journal.

Cases go to workers in chunks (a chunk of a forward-simulation study is one batched C call);
a worker process that dies is replaced and its cases run again (up to three times, then each
is recorded as failed with that reason).
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import sys
import time
from pathlib import Path

import numpy as np

from .. import progress as _progress
from ..errors import InputError, MyodynError
from .outcomes import Trajectory, evaluate_all
from .tasks import CaseInput, TaskOutput, task_factory

JOURNAL = "journal.jsonl"
TRAJECTORIES = "trajectories"


# -- worker side -----------------------------------------------------------------------------------
_WORKER_CACHE = {}


def _variant(study, structural: tuple):
    """The study's model with passive-force fields replaced (cached per process)."""
    key = (study.fingerprint, structural)
    model = _WORKER_CACHE.get(key)
    if model is None:
        model = study.model
        if structural:
            forces = []
            for f in model.passive_forces:
                changes = {path.rsplit("/", 1)[1]: v for path, v in structural if path.split("/")[2] == f.name}
                forces.append(dataclasses.replace(f, **changes) if changes else f)
            model = dataclasses.replace(model, passive_forces=tuple(forces))
        _WORKER_CACHE[key] = model
    return model


def _task(study):
    key = ("task", study.fingerprint)
    if key not in _WORKER_CACHE:
        _WORKER_CACHE[key] = task_factory(study.task_kind, study.source)(study)
    return _WORKER_CACHE[key]


def _needs(study):
    needs = set()
    for o in study.outcomes:
        needs |= o.needs()
    return needs


def run_cases(study, cases, keep=(), baseline=None, threads=1) -> list:
    """Run ``cases`` (a list of :class:`Case`) and return one record per case:
    {"case", "status", "outcomes": {column: value}, "wall": s, "trajectory": table or None}.
    ``keep``: ids whose trajectories are returned; ``baseline``: the baseline trajectory (for
    ``rms_vs_baseline``); ``threads``: threads a batched task's compiled integration may use.
    Never raises for a failing case."""
    task = _task(study)
    needs = _needs(study)
    kinds = _kinds(study)
    groups = {}
    for c in cases:
        structural = tuple(sorted((p, v) for p, v in c.values.items() if kinds.get(p) == "structural"))
        groups.setdefault(structural, []).append(c)
    records = {}
    for structural, group in groups.items():
        t0 = time.perf_counter()
        batch = None
        try:
            model = _variant(study, structural)
            inputs = _case_inputs(model, group, kinds, keep)
            with _progress.using(False):      # the study's bar speaks for its cases (no lines per solve)
                if hasattr(task, "run_batch"):
                    batch = task.run_batch(model, inputs, needs, threads=threads)
                else:
                    outs = task.run(model, inputs, needs)
        except MyodynError as e:
            outs = [TaskOutput(f"{type(e).__name__}: {e}") for _ in group]
        wall = (time.perf_counter() - t0) / max(1, len(group))
        if batch is not None:
            records.update(_batch_records(study, group, batch, keep, baseline, wall))
            continue
        for c, o in zip(group, outs):
            records[c.id] = _record(study, c, o, keep, baseline, wall)
    return [records[c.id] for c in cases]


def _case_inputs(model, group, kinds, keep):
    """The :class:`CaseInput` of each case: its parameter vector (the model's defaults with the
    case's system parameters set, one column at a time) and its task values."""
    P = np.tile(model.parameter_values, (len(group), 1))
    paths = {p for c in group for p in c.values if kinds.get(p) == "system"}
    for path in paths:
        j = model.parameters.index(path, "parameter")
        P[:, j] = [float(c.values.get(path, P[k, j])) for k, c in enumerate(group)]
    return [CaseInput(c.id, P[k], {p: v for p, v in c.values.items() if kinds.get(p) == "task"}, c.id in keep)
            for k, c in enumerate(group)]


def _record(study, case, o, keep, baseline, wall):
    """The record of one case from its :class:`TaskOutput` (outcomes evaluated here)."""
    values, status = {}, o.status
    if o.trajectory is not None:         # also for a failed solve (optimizer not converged): it says how far it got
        try:
            o.trajectory.report = o.report
            values = evaluate_all(study.outcomes, o.trajectory, baseline)
        except Exception as e:           # an outcome that cannot be computed fails its case only
            if status == "ok":
                status = f"outcome failed: {type(e).__name__}: {e}"
    traj = o.trajectory.to_table() if (o.trajectory is not None and case.id in keep) else None
    return {"case": case.id, "status": status, "outcomes": values, "wall": wall, "trajectory": traj}


def _batch_records(study, group, batch, keep, baseline, wall):
    """{id: record} of a :class:`BatchOutput`: the outcomes of all successful cases in one
    evaluation over the case axis (the same numbers as case by case); if that raises, case by
    case, so that only the cases whose outcome cannot be computed fail."""
    ok = [k for k, s in enumerate(batch.status) if s == "ok"]
    values = None
    if ok:
        rows = np.asarray(ok)
        reports = {key: np.array([batch.reports[k].get(key, math.nan) for k in ok], dtype=float)
                   for key in {key for k in ok for key in batch.reports[k]}}
        traj = Trajectory(batch.trajectory.time, {n: v[rows] for n, v in batch.trajectory.columns.items()}, reports)
        try:
            values = {col: np.asarray(v, dtype=float).tolist()
                      for col, v in evaluate_all(study.outcomes, traj, baseline).items()}
        except Exception:                  # noqa: BLE001 (found case by case below)
            values = None
    outs = batch.outputs() if values is None else None
    records, r = {}, 0
    for k, c in enumerate(group):
        if values is None or batch.status[k] != "ok":
            o = outs[k] if outs is not None else TaskOutput(batch.status[k], report=batch.reports[k])
            records[c.id] = _record(study, c, o, keep, baseline, wall)
            continue
        kept = batch.kept.get(k)
        records[c.id] = {"case": c.id, "status": "ok", "outcomes": {col: v[r] for col, v in values.items()},
                         "wall": wall, "trajectory": kept.to_table() if (kept is not None and c.id in keep) else None}
        r += 1
    return records


def _kinds(study):
    from .spec import ParameterSpace
    key = ("kinds", study.fingerprint)
    if key not in _WORKER_CACHE:
        _WORKER_CACHE[key] = ParameterSpace(study.model).kind
    return _WORKER_CACHE[key]


def _worker_run(study, cases, keep, baseline):
    """The function a worker process or Dask worker runs for one chunk."""
    return run_cases(study, cases, set(keep), baseline)


def _worker_pid():
    return os.getpid()


#: how often a local worker process checks that the study that started it is still running (s)
PARENT_CHECK_INTERVAL = 0.25


def _watch_parent(parent_pid: int):
    """Initializer of local worker processes: a daemon thread ends the worker (``os._exit``, even in
    the middle of a case) once its parent, the study, is gone (killed by SIGKILL or SIGTERM, or crashed):
    the parent's death makes the worker a child of another process, which ``os.getppid`` shows.
    Portable (no ``prctl``), and it sees the death within ``PARENT_CHECK_INTERVAL``. The journal holds
    every finished case, so running the study again resumes it."""
    import threading
    import time

    def watch():
        while os.getppid() == parent_pid:
            time.sleep(PARENT_CHECK_INTERVAL)
        os._exit(70)

    if os.getppid() != parent_pid:        # the parent died while this worker started
        os._exit(70)
    threading.Thread(target=watch, name="myodyn-parent-watch", daemon=True).start()


# -- journal ---------------------------------------------------------------------------------------
class Journal:
    """Append-only record of finished cases, ``DIR/journal.jsonl``."""

    def __init__(self, folder: Path, fingerprint: str):
        self.path = folder / JOURNAL
        self.records = {}
        folder.mkdir(parents=True, exist_ok=True)
        self._lock = open(folder / ".lock", "w")
        try:                              # one run per folder; the OS drops the lock if the run is killed
            import fcntl
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except ImportError:               # pragma: no cover (not POSIX)
            pass
        except OSError:
            self._lock.close()
            raise InputError(f"{folder}: another myodyn study is running in this folder; wait for it or use "
                             f"another --out") from None
        if self.path.exists():
            lines = self.path.read_text().splitlines()
            head = _loads(lines[0]) if lines else None
            if head is None or head.get("study") != fingerprint:
                raise InputError(f"{self.path}: this folder holds the journal of another study "
                                 f"(fingerprint {head.get('study') if head else '?'}, this study {fingerprint}); "
                                 f"use another --out folder or delete the journal to start again")
            for line in lines[1:]:
                rec = _loads(line)
                if rec is not None and "case" in rec and rec["case"] not in self.records:
                    self.records[rec["case"]] = rec
            self._fh = open(self.path, "a")
            if lines and not self.path.read_text().endswith("\n"):
                self._fh.write("\n")          # a torn last line (killed mid-write) stays on its own line
        else:
            folder.mkdir(parents=True, exist_ok=True)
            self._fh = open(self.path, "a")
            self._write({"study": fingerprint, "version": 1})

    def _write(self, *objs):
        """Append lines and force them to disk (one fsync for the lot: a chunk's cases finish together)."""
        self._fh.write("".join(json.dumps(o, allow_nan=True) + "\n" for o in objs))
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def add(self, records):
        """Journal finished cases (records without their trajectories); ones already there are skipped."""
        new = []
        for record in records:
            rec = {k: v for k, v in record.items() if k != "trajectory"}
            if rec["case"] not in self.records:
                self.records[rec["case"]] = rec
                new.append(rec)
        if new:
            self._write(*new)
        return new

    def close(self):
        self._fh.close()
        self._lock.close()


def _loads(line):
    try:
        return json.loads(line)
    except (json.JSONDecodeError, ValueError):
        return None


def write_trajectory(folder: Path, case_id: str, table: dict):
    """``folder/trajectories/case=ID/part-0.parquet`` (a Hive-partitioned Parquet dataset)."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    d = folder / TRAJECTORIES / f"case={case_id}"
    d.mkdir(parents=True, exist_ok=True)
    tmp = d / f".part-0.{os.getpid()}.parquet"
    pq.write_table(pa.table({k: np.asarray(v, dtype=float) for k, v in table.items()}), tmp)
    os.replace(tmp, d / "part-0.parquet")


def read_trajectory(folder, case_id):
    """A kept trajectory as a DataFrame (time and series by OpenSim path), or None."""
    import pandas as pd
    p = Path(folder) / TRAJECTORIES / f"case={case_id}" / "part-0.parquet"
    return pd.read_parquet(p) if p.exists() else None


# -- progress --------------------------------------------------------------------------------------
class Progress:
    """``[####------] 120/200 cases, 3 failed, 12 s left`` on stderr, at most 5 times a second."""

    def __init__(self, total, done=0, failed=0, enabled=True, stream=None):
        self.total, self.done, self.failed, self.start_done = total, done, failed, done
        self.enabled, self.stream = enabled, stream or sys.stderr
        self.t0 = time.perf_counter()
        self.last = 0.0
        self.show(force=True)

    def update(self, ok: bool):
        self.done += 1
        self.failed += not ok
        self.show()

    def show(self, force=False):
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self.last < 0.2 and self.done < self.total:
            return
        self.last = now
        new = self.done - self.start_done
        rate = new / (now - self.t0) if new else 0.0
        left = (self.total - self.done) / rate if rate > 0 else math.nan
        width = 30
        fill = int(width * self.done / max(1, self.total))
        eta = f"{left:.0f} s left" if math.isfinite(left) else "time left: estimating"
        self.stream.write(f"\r[{'#' * fill}{'-' * (width - fill)}] {self.done}/{self.total} cases, "
                          f"{self.failed} failed, {eta}   ")
        self.stream.flush()

    def close(self):
        if self.enabled:
            self.show(force=True)
            self.stream.write("\n")
            self.stream.flush()


# -- executors -------------------------------------------------------------------------------------
def _chunks(study, cases, workers, threaded=False):
    """Chunks of cases: many cases per chunk for batched forward simulation (one C call each),
    few for optimizations; about 4 chunks per worker process or more. ``threaded`` (the chunks
    run one after the other in this process, their integration in threads): about 10 chunks of
    at most 1000 cases (a journal write and a progress update each)."""
    if not cases:
        return []
    if threaded:
        per = max(1, min(1000, math.ceil(len(cases) / 10)))
    elif study.task_kind == "simulate":
        per = max(1, min(250, math.ceil(len(cases) / (4 * max(1, workers)))))
    else:
        per = 1
    per = int(study.options.get("chunk_size", per))
    return [cases[i:i + per] for i in range(0, len(cases), per)]


def _run_local(study, chunks, keep, baseline, workers, on_records):
    import concurrent.futures as cf
    import multiprocessing as mp
    from concurrent.futures.process import BrokenProcessPool

    if workers <= 1:
        for ch in chunks:
            on_records(run_cases(study, ch, set(keep), baseline))
        return
    ctx = mp.get_context("spawn")           # fresh interpreters: no CasADi state copied by fork
    pending = list(chunks)
    attempts = {}
    restarts = 0
    while pending:
        with cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_watch_parent,
                                    initargs=(os.getpid(),)) as pool:
            futures = {pool.submit(_worker_run, study, ch, [c.id for c in ch if c.id in keep], baseline): ch
                       for ch in pending}
            pending = []
            broken = False
            for fut in cf.as_completed(futures):
                ch = futures[fut]
                try:
                    recs = fut.result()
                except BrokenProcessPool:
                    broken = True
                    pending.append(ch)
                    continue
                except Exception as e:           # an unexpected error in a worker: the chunk's cases fail
                    recs = [{"case": c.id, "status": f"worker error: {type(e).__name__}: {e}", "outcomes": {},
                             "wall": 0.0, "trajectory": None} for c in ch]
                on_records(recs)
        if broken:
            restarts += 1
            retry = []
            for ch in pending:                  # run again one case per chunk, so one bad case cannot sink others
                for c in ch:
                    attempts[c.id] = attempts.get(c.id, 0) + 1
                    if attempts[c.id] >= 3:
                        on_records([{"case": c.id, "status": "worker process died 3 times running this case",
                                     "outcomes": {}, "wall": 0.0, "trajectory": None}])
                    else:
                        retry.append([c])
            pending = retry


#: seconds to wait for a Dask scheduler to answer
SCHEDULER_TIMEOUT = 10.0


def _run_dask(study, chunks, keep, baseline, scheduler, on_records):
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise InputError("--scheduler needs dask and distributed: pip install 'myodyn[dask]'") from None
    try:
        client = scheduler if hasattr(scheduler, "submit") else Client(scheduler, timeout=SCHEDULER_TIMEOUT)
    except (OSError, TimeoutError, ValueError, TypeError) as e:
        raise InputError(f"could not connect to the Dask scheduler at {scheduler} within {SCHEDULER_TIMEOUT:g} s "
                         f"({type(e).__name__}: {str(e).splitlines()[0] if str(e) else 'no reply'}); is it running, "
                         f"and is the address right?") from None
    try:
        study = client.scatter(study, broadcast=True)
        futures = [client.submit(_worker_run, study, ch, [c.id for c in ch if c.id in keep], baseline, pure=False)
                   for ch in chunks]
        index = {f.key: ch for f, ch in zip(futures, chunks)}
        for fut in as_completed(futures):
            ch = index[fut.key]
            try:
                recs = fut.result()
            except Exception as e:              # a lost worker or an error: record, go on
                recs = [{"case": c.id, "status": f"dask worker error: {type(e).__name__}: {e}", "outcomes": {},
                         "wall": 0.0, "trajectory": None} for c in ch]
            on_records(recs)
            fut.release()
    finally:
        if client is not scheduler:
            client.close()


def check_pyarrow():
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        raise InputError("myodyn study writes results.parquet and trajectories with pyarrow, which is not installed: "
                         "pip install 'myodyn[study]'") from None


#: a Dask scheduler address: protocol://host[:port] (distributed's protocols)
_ADDRESS = re.compile(r"(tcp|tls|inproc|ucx|ws|wss)://[A-Za-z0-9_.\-\[\]:]+?(:\d{1,5})?/?")


def check_execution(workers, scheduler):
    """An :class:`InputError` before any work for ``workers`` that is not an integer >= 1 (None: the CPU
    count) or a ``scheduler`` that is neither None, a ``distributed.Client`` nor an address
    ``tcp://HOST:PORT``."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, (int, np.integer))
                                or workers < 1):
        raise InputError(f"workers must be an integer >= 1 (1 runs the cases in this process; default: the CPU "
                         f"count), got {workers!r}")
    if scheduler is not None and not hasattr(scheduler, "submit") and not (
            isinstance(scheduler, str) and _ADDRESS.fullmatch(scheduler.strip())):
        raise InputError(f"scheduler {scheduler!r} is not a Dask scheduler address: expected PROTOCOL://HOST:PORT, "
                         f"e.g. tcp://192.168.1.10:8786 (protocols tcp, tls, inproc, ucx, ws, wss)")


def run_study(study, out, workers=None, scheduler=None, trajectories=False, progress=True):
    """Run every case of ``study`` not yet in ``out``'s journal; returns the results table
    (a DataFrame, also written to ``out/results.csv`` and ``out/results.parquet``).

    ``workers``: local worker processes (default: the CPU count; 1 runs in this process);
    ``scheduler``: a Dask scheduler address (``tcp://host:8786``) or a ``distributed.Client``,
    instead of local processes; ``trajectories``: keep every case's trajectory (the baseline's
    and the named scenarios' are always kept, for the report)."""
    check_execution(workers, scheduler)
    check_pyarrow()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    journal = Journal(out, study.fingerprint)
    try:
        keep = {c.id for c in study.cases if trajectories or c.group in ("baseline", "scenario")}
        todo = [c for c in study.cases if c.id not in journal.records]
        baseline = None
        if any(o.kind == "rms_vs_baseline" for o in study.outcomes):
            baseline = baseline_trajectory(study, out)
        failed = sum(r["status"] != "ok" for r in journal.records.values())
        bar = Progress(len(study.cases), len(journal.records), failed, enabled=progress)

        def on_records(recs):
            recs = [r for r in recs if r["case"] not in journal.records]
            for rec in recs:                     # trajectories first: a journaled case always has its file
                if rec.get("trajectory") is not None:
                    write_trajectory(out, rec["case"], rec["trajectory"])
            for rec in journal.add(recs):
                bar.update(rec["status"] == "ok")

        workers = (os.cpu_count() or 1) if workers is None else int(workers)
        # a batched task whose compiled integration runs in threads (forward simulation with a C compiler) runs
        # here: no worker processes to start, no model to rebuild in each, no records to send back
        threaded = (scheduler is None and workers > 1 and not study.options.get("processes", False)
                    and getattr(_task(study), "threaded", False))
        chunks = _chunks(study, todo, 1 if scheduler is not None else workers, threaded)
        shipped = study.light()          # what workers receive: no case list, no compiled model
        if scheduler is not None:
            _run_dask(shipped, chunks, keep, baseline, scheduler, on_records)
        elif threaded:
            for ch in chunks:
                on_records(run_cases(study, ch, keep, baseline, threads=workers))
        else:
            _run_local(shipped, chunks, keep, baseline, workers, on_records)
        bar.close()
    finally:
        journal.close()
    table = results_table(study, journal.records)
    write_table(table, out)
    return table


def baseline_trajectory(study, out=None):
    """The baseline case's trajectory (computed here; read back from ``out`` when kept there)."""
    from .outcomes import Trajectory
    if out is not None:
        df = read_trajectory(out, "baseline")
        if df is not None:
            return Trajectory(df["time"].to_numpy(), {k: df[k].to_numpy() for k in df.columns if k != "time"})
    task = _task(study)
    model = study.model
    o = task.run(model, [CaseInput("baseline", model.parameter_vector(), {}, True)], _needs(study))[0]
    if o.status != "ok":
        raise InputError(f"{study.source}: the baseline case failed ({o.status}); rms_vs_baseline needs it")
    return o.trajectory


def results_table(study, records):
    """The tidy table: one row per case in study order: ``case``, ``group``, one column per varied
    parameter path (its actual value, SI), ``status``, one column per outcome."""
    import pandas as pd
    from .spec import ParameterSpace
    space = ParameterSpace(study.model)
    columns = [c for o in study.outcomes for c in o.columns]
    cases = [c for c in study.cases if c.id in records]
    recs = [records[c.id] for c in cases]
    data = {"case": [c.id for c in cases], "group": [c.group for c in cases]}
    for p in study.varied:
        d = space.default[p]
        data[p] = np.array([c.values.get(p, d) for c in cases], dtype=float)
    data["status"] = [r["status"] for r in recs]
    for col in columns:
        data[col] = np.array([r["outcomes"].get(col, math.nan) for r in recs], dtype=float)
    return pd.DataFrame(data, columns=["case", "group", *study.varied, "status", *columns])


def write_table(table, out):
    out = Path(out)
    table.to_csv(out / "results.csv", index=False)
    table.to_parquet(out / "results.parquet", index=False)

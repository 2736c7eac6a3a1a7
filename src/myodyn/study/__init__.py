"""Studies: injury and intervention what-ifs, parameter sweeps and Monte Carlo samples over a
model's parameters, run on local worker processes or a Dask cluster, resumable, with outcome
tables, sensitivities and a report (issue 7).

>>> from myodyn.study import study_from_dict
>>> s = study_from_dict({"model": "elbow", "task": {"simulate": {"t_end": 0.2, "excitations": {"flexor": 0.5}}},
...                      "vary": {"scenarios": {"weak_flexor": "flexor.max_isometric_force *= 0.4"}}})
>>> [(c.id, c.values) for c in s.cases]
[('baseline', {}), ('weak_flexor', {'/forceset/flexor/max_isometric_force': 240.0})]

``myodyn study STUDY.yaml --out DIR`` runs one from the command line (:func:`run`), see
:mod:`myodyn.study.spec` for the file, :mod:`.outcomes` for the outcome measures,
:mod:`.tasks` for the tasks, :mod:`.execute` for the journal and executors,
:mod:`.sensitivity` and :mod:`.report`.
"""
from __future__ import annotations

from .execute import read_trajectory, results_table, run_study
from .outcomes import Outcome, Trajectory
from .spec import Case, ParameterSpace, Study, read_study, study_from_dict
from .tasks import CaseInput, TaskOutput, register_task


def run(path_or_study, out, workers=None, scheduler=None, trajectories=False, progress=True, report=True):
    """Read (if a path), run, analyse and report a study into folder ``out``; returns the results
    table. Writes ``results.csv``/``.parquet``, ``sensitivity_local.csv``,
    ``sensitivity_global.csv`` (Monte Carlo studies), figures and ``summary.md``. ``progress``: a
    progress bar on stderr (the cases' own solves print nothing); False: nothing, not even a compile."""
    from .. import progress as _progress
    study = read_study(path_or_study) if not isinstance(path_or_study, Study) else path_or_study
    with _progress.using(None if progress else False):    # progress=False: no compile messages either
        table = run_study(study, out, workers=workers, scheduler=scheduler, trajectories=trajectories,
                          progress=progress)
        if report:
            from .report import write_report
            write_report(study, table, out, progress=progress)
    return table


__all__ = ["run", "run_study", "read_study", "study_from_dict", "Study", "Case", "ParameterSpace", "Outcome",
           "Trajectory", "CaseInput", "TaskOutput", "register_task", "results_table", "read_trajectory"]

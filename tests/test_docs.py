"""The documentation's code runs: the package docstring's doctest, the README's Python block, and the
examples of the file formats in docs/ (problem-file.md, study-file.md) load through myodyn's readers."""
import doctest
import re
from pathlib import Path

import numpy as np
import pytest

import myodyn

ROOT = Path(__file__).resolve().parents[1]


def test_package_doctest():
    failed, attempted = doctest.testmod(myodyn, verbose=False)
    assert attempted >= 4 and failed == 0


def test_readme_python_block_runs(tmp_path, monkeypatch):
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks
    monkeypatch.chdir(tmp_path)
    for code in blocks:
        exec(compile(code, "README.md", "exec"), {})
    assert (tmp_path / "out.sto").exists() and (tmp_path / "out.png").exists()


def _yaml_block(doc, tmp_path):
    """The first ```yaml block of docs/DOC.md, written to a file beside nothing else."""
    blocks = re.findall(r"```yaml\n(.*?)```", (ROOT / "docs" / doc).read_text(), flags=re.S)
    assert len(blocks) == 1, doc
    path = tmp_path / doc.replace(".md", ".yaml")
    path.write_text(blocks[0])
    return path, blocks[0]


def test_problem_file_doc_example_loads_and_is_complete(tmp_path):
    """docs/problem-file.md's example: read by load_problem, every field of the format present, the
    values its comments call defaults equal TrackingProblem's defaults, units converted."""
    import math

    import yaml

    from myodyn.tracking import TrackingProblem, load_problem
    from myodyn.tracking.problem import YAML_KEYS

    path, text = _yaml_block("problem-file.md", tmp_path)
    raw = yaml.safe_load(text)
    maps = ("tracking", "state_bounds", "final", "parameters")           # mappings of names, not sections
    present = {f"{k}.{s}" for k, v in raw.items() if isinstance(v, dict) and k not in maps for s in v} | set(raw)
    assert set(YAML_KEYS.values()) <= present, set(YAML_KEYS.values()) - present
    p, default = load_problem(path), TrackingProblem()
    for name in ("effort_weight", "effort_of", "rate_weight", "excitation_bounds", "initial_coordinates",
                 "initial_speeds", "initial_activation", "initial_equilibrium", "scheme", "mesh", "tol", "max_iter",
                 "nodes"):
        assert getattr(p, name) == getattr(default, name), name
    assert p.state_bounds["/jointset/elbow/elbow_flexion/value"] == [math.radians(5), math.radians(140)]
    assert p.target(np.array([0.0, 1.0]))[:, 0] == pytest.approx([math.radians(30), math.radians(90)], rel=1e-14)
    r = p.resolve(myodyn.load("elbow"))                   # every name in it exists in the model
    assert r.caps == {0: 400.0} and r.final == {1: 0.0}


def test_study_file_doc_example_loads_and_is_complete(tmp_path):
    """docs/study-file.md's example: read by read_study, every top-level field, every simulate field,
    every outcome and every distribution of the format in it; the cases it makes counted."""
    from myodyn.study import read_study
    from myodyn.study.outcomes import KINDS
    from myodyn.study.tasks import SimulateTask

    path, text = _yaml_block("study-file.md", tmp_path)
    study = read_study(path)
    assert study.name == "elbow_what_ifs" and study.task_kind == "simulate"
    for key in ("name:", "model:", "task:", "vary:", "outcomes:", "options:", "scenarios:", "grid:", "sample:",
                "inverse:", "track:", *(f"{f}:" for f in SimulateTask.FIELDS)):
        assert key in text, key
    for word in (*KINDS, "uniform", "normal", "lognormal", "triangular", "choice", "scale", "set:", "*=", "+="):
        assert word in text, word
    groups = [c.group for c in study.cases]
    assert groups.count("scenario") == 4 and groups.count("grid") == 6 and groups.count("sample") == 20
    assert len(study.cases) == 31

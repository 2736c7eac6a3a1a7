"""The README walkthrough: every ``bash`` and ``python`` block of README.md runs as written, in order,
in one empty folder, from a wheel install in a fresh virtual environment (no ../shared, no source tree).

Blocks come from README.md itself, so they cannot drift. Rules (also stated in the README):
* ``text``, ``yaml`` and other blocks are not run (``text`` blocks show option syntax);
* a block preceded by ``<!-- walkthrough: skip: REASON -->`` is not run (the reason is required);
* a block preceded by ``<!-- walkthrough: file NAME -->`` is written to NAME in the folder;
* ``pip install ...`` lines are not run: the wheel is installed with its ``study`` extra; what follows
  ``&&`` on such a line runs (except the test command itself).

The full run (``-m walkthrough``: build a wheel, make a venv, install, run the blocks) takes about two
minutes, so the default test run deselects it and ``.ci/run`` runs it once; the block checks below run
always. Measured on 2 shared cores with an empty compile cache (MYODYN_CACHE): 126 s in all, of which
68 s wheel + venv + install (dependencies from pip's cache) and 57 s for the blocks; ``-s`` prints
the time of each block.
"""
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MARK = re.compile(r"<!--\s*walkthrough:\s*(skip|file)\s*:?\s*(.*?)\s*-->\s*$")
FENCE = re.compile(r"^```(\w*)\s*$")


def readme_blocks(text):
    """[(line, language, code, directive, argument)] for every fenced block of the README text;
    directive is None, "skip" or "file" (from the comment line just above the fence)."""
    lines, blocks, i = text.splitlines(), [], 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        j = i + 1
        while not lines[j].startswith("```"):
            j += 1
        k = i - 1
        while k >= 0 and not lines[k].strip():
            k -= 1
        mark = MARK.match(lines[k].strip()) if k >= 0 and i - k <= 2 else None
        blocks.append((i + 1, m.group(1), "\n".join(lines[i + 1:j]) + "\n",
                       mark.group(1) if mark else None, mark.group(2) if mark else None))
        i = j + 1
    return blocks


def runnable(code):
    """The block's commands without its ``pip install`` lines (the wheel and its extras are installed)."""
    lines = []
    for ln in code.splitlines():
        if ln.lstrip().startswith("pip install"):
            # `pip install X && CMD`: CMD runs (the quick start's `pip install . && myodyn demo`)
            rest = ln.split("&&", 1)[1].strip() if "&&" in ln else ""
            if rest and not rest.startswith("python -m pytest"):
                lines.append(rest)
            continue
        lines.append(ln)
    return "\n".join(lines) + "\n"


def test_readme_blocks_are_runnable_as_written():
    """No placeholders in blocks that run: option syntax ([--dt 0.001], a|b) lives in ``text`` blocks;
    every skip says why; file blocks name their file."""
    blocks = readme_blocks((ROOT / "README.md").read_text())
    run = [b for b in blocks if b[1] in ("bash", "python") and b[3] != "skip"]
    assert len(run) >= 10
    for line, lang, code, directive, arg in blocks:
        assert lang in ("bash", "python", "text", "yaml"), f"README.md:{line}: block language {lang!r}"
        if directive == "skip":
            assert len(arg) > 10, f"README.md:{line}: a skipped block says why"
        if directive == "file":
            assert re.fullmatch(r"[\w.-]+", arg), f"README.md:{line}: file name {arg!r}"
    for line, lang, code, directive, arg in run:
        if lang == "bash":
            for ln in runnable(code).splitlines():
                if ln.lstrip().startswith("#") or "<<" in ln:
                    continue
                cmd = ln.split("  #")[0]
                assert not re.search(r"\[--|\w\|\w|\bDIR\b|\bMODEL\b", cmd), f"README.md:{line}: placeholder in {ln!r}"


def _python_in(venv):
    return venv / ("Scripts" if os.name == "nt" else "bin") / "python"


@pytest.fixture(scope="module")
def wheel_venv(tmp_path_factory):
    """A wheel built from this tree (in a copy, so the tree gets no build/), installed with the study
    extra into a fresh venv without system site packages; dependencies from pip's cache or index."""
    base = tmp_path_factory.mktemp("walkthrough")
    src = base / "src-copy"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(".git", ".ci-venv", ".venv", "venv", "build", "dist",
                                                             "*.egg-info", "__pycache__", "tests", "benchmarks",
                                                             "myodyn-demo", ".pytest_cache"))
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", str(src), "-w", str(base / "dist")],
                   check=True, capture_output=True)
    (wheel,) = (base / "dist").glob("myodyn-*.whl")
    venv = base / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    subprocess.run([str(_python_in(venv)), "-m", "pip", "install", "-q", f"{wheel}[study]"], check=True,
                   capture_output=True)
    return venv, time.perf_counter() - t0


@pytest.mark.walkthrough
def test_readme_walkthrough_runs_from_a_wheel_in_an_empty_folder(wheel_venv, tmp_path):
    venv, t_install = wheel_venv
    work = tmp_path / "empty"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
    env.update(PATH=f"{_python_in(venv).parent}{os.pathsep}{env.get('PATH', '')}", MPLBACKEND="Agg",
               VIRTUAL_ENV=str(venv))
    where = subprocess.run([str(_python_in(venv)), "-c", "import myodyn; print(myodyn.__file__)"], cwd=work, env=env,
                           capture_output=True, text=True, check=True).stdout
    assert str(venv) in where and str(ROOT) not in where                       # the wheel, not this tree
    log = [f"wheel + venv + install: {t_install:.0f} s"]
    for line, lang, code, directive, arg in readme_blocks((ROOT / "README.md").read_text()):
        if directive == "file":
            (work / arg).write_text(code)
            log.append(f"README.md:{line} {lang}: written to {arg}")
            continue
        if lang not in ("bash", "python"):
            continue
        if directive == "skip":
            log.append(f"README.md:{line} {lang}: skipped ({arg})")
            continue
        t0 = time.perf_counter()
        cmd = ["bash", "-euo", "pipefail", "-c", runnable(code)] if lang == "bash" else \
              [str(_python_in(venv)), "-c", code]
        r = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True, timeout=900)
        assert r.returncode == 0, f"README.md:{line} ({lang}) failed:\n{code}\n--- stdout\n{r.stdout}\n--- stderr\n{r.stderr}"
        log.append(f"README.md:{line} {lang}: ok, {time.perf_counter() - t0:.1f} s")
    print("\n".join(log))
    for name in ("out.png", "out.sto", "inv.csv", "track.png", "sol.csv", "study-results/summary.md",
                 "my-models/arm26.osim", "my-models/LICENSE-arm26", "myodyn-demo"):
        assert (work / name).exists(), name

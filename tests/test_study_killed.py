"""A study killed while its worker processes run (SIGKILL or SIGTERM of the parent) leaves no worker
behind, and running it again resumes from its journal (issue 16: 3 workers outlived their parent)."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads processes from /proc (Linux)")

STUDY = """model: elbow
task:
  simulate: {excitations: exc.csv, t_end: 2.0}
vary:
  sample:
    n: 2000
    seed: 1
    params:
      /forceset/flexor/max_isometric_force: {scale: {uniform: [0.5, 1.0]}}
options: {processes: true, chunk_size: 1, local_sensitivity: false}
"""


def _stat(pid):
    """(state, parent pid) of process ``pid``, or None once it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return None
    fields = text[text.rindex(")") + 2:].split()
    return fields[0], int(fields[1])


def _descendants(pid):
    kids, frontier = set(), {pid}
    while frontier:
        found = set()
        for p in os.listdir("/proc"):
            if p.isdigit():
                st = _stat(int(p))
                if st and st[1] in frontier:
                    found.add(int(p))
        kids |= found
        frontier = found
    return kids


def _journal_lines(out):
    j = out / "journal.jsonl"
    return sum(1 for _ in j.open()) if j.exists() else 0


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM], ids=["SIGKILL", "SIGTERM"])
def test_killed_study_leaves_no_worker_and_resumes(sig, tmp_path):
    (tmp_path / "exc.csv").write_text("time,flexor,extensor\n0,0.1,0.1\n1,0.5,0.1\n")
    (tmp_path / "s.yaml").write_text(STUDY)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "myodyn.cli", "study", "s.yaml", "--out", str(out), "--workers", "2", "--quiet"]
    parent = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        workers = set()
        while time.monotonic() < deadline and parent.poll() is None:
            workers = _descendants(parent.pid)
            if len(workers) >= 2 and _journal_lines(out) > 3:     # workers running cases, some journaled
                break
            time.sleep(0.1)
        assert parent.poll() is None and len(workers) >= 2, "the study ended before it could be killed"
        parent.send_signal(sig)
        parent.wait(30)
        deadline = time.monotonic() + 10      # the workers check their parent every 0.25 s
        alive = workers
        while alive and time.monotonic() < deadline:
            time.sleep(0.1)
            alive = {p for p in workers if (_stat(p) or ("Z",))[0] != "Z"}
        assert not alive, f"processes left after {sig.name} of the study: {sorted(alive)}"
    finally:
        if parent.poll() is None:
            parent.kill()
        for p in workers | _descendants(parent.pid):      # a failed test leaves nothing running either
            try:
                os.kill(p, signal.SIGKILL)
            except ProcessLookupError:
                pass
    done = _journal_lines(out) - 1
    assert 0 < done < 2001
    rerun = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stderr
    assert "2001 cases (0 failed)" in rerun.stdout
    ids = []
    for line in (out / "journal.jsonl").read_text().splitlines()[1:]:
        try:
            ids.append(json.loads(line)["case"])
        except (ValueError, KeyError):
            pass                                     # a line torn by SIGKILL
    assert len(ids) == len(set(ids)) == 2001          # each case once: the first run's were not run again

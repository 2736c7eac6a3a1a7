"""The documentation's code runs: the package docstring's doctest and the README's Python block."""
import doctest
import re
from pathlib import Path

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

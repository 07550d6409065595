"""The README: its length, and its Python quick start runs and converges."""

import re
from pathlib import Path

README = (Path(__file__).resolve().parent.parent / "README.md").read_text()


def test_the_readme_reads_in_two_minutes():
    assert len(README.splitlines()) <= 150
    assert not re.search(r"\b[0-9a-f]{7,40}\b", README)  # no commit hashes


def test_the_quick_start_runs_and_converges(capsys):
    code = re.search(r"```python\n(.*?)```", README, re.S).group(1)
    exec(compile(code, "README quick start", "exec"), {})
    success, translation, rotation = capsys.readouterr().out.split()
    assert success == "True" and float(translation) < 1e-3 and float(rotation) < 0.1

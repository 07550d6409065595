"""The scripts of examples/ run, at a tiny budget, and print what they promise."""

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def run(script: str, *args: str, cwd: Path) -> str:
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / script), *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout


def test_your_controller_is_ranked_beside_the_built_in_ones(tmp_path):
    out = run("evaluate_your_controller.py", "--episodes", "2", "--max-steps", "60", cwd=tmp_path)
    rows = [line for line in out.splitlines() if line.startswith("| ")][1:]
    names = {row.split("|")[1].strip() for row in rows}
    assert names == {"my-photometric", "photometric@tuned", "smm@tuned", "pbvs (oracle)"}
    mine = next(row for row in rows if "my-photometric" in row)
    assert mine.split("|")[3].strip() == "2"  # two episodes


def test_ppo_trains_on_the_vector_env_and_joins_the_board(tmp_path):
    pytest.importorskip("stable_baselines3")
    out = run(
        "train_ppo_on_a_vector_env.py",
        *("--timesteps", "64", "--n-envs", "2", "--episodes", "1", "--out", "ppo"),
        cwd=tmp_path,
    )
    assert (tmp_path / "ppo" / "model.zip").is_file()
    assert "| sb3:ppo/model.zip | 1 | 1 |" in out
    assert "| smm@tuned | 1 | 1 |" in out


def test_table2_is_reproduced_beside_the_paper(tmp_path):
    out = run(
        "reproduce_paper_table2.py", "--controllers", "pbvs", "--max-steps", "400", cwd=tmp_path
    )
    assert "paper-table2 on FreeCamera6DoF-v0: pbvs beside the paper's SMM" in out
    assert "| pbvs | 10/10 |" in out  # the oracle converges on every start

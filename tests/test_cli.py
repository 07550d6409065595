import json
import subprocess
import sys

import pytest

import smm_gym
from smm_gym.cli import main

RUN_KEYS = {
    "env",
    "controller",
    "scenario",
    "episode",
    "seed",
    "initial_translation_error",
    "initial_rotation_error",
    "final_translation_error",
    "final_rotation_error",
    "iterations",
    "success",
    "ms_per_step",
}


def test_list_shows_every_id(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for env_id in smm_gym.ENV_IDS:
        assert env_id in out
    from smm_gym.controllers.registry import CONTROLLERS

    for name in CONTROLLERS:
        assert name in out
    assert "smm@h1" not in out and "direct:" in out and "oracle:" in out


def test_list_presets_shows_the_study_readings(capsys):
    assert main(["list", "--presets"]) == 0
    out = capsys.readouterr().out
    from smm_gym.controllers.registry import PRESETS

    for preset in PRESETS["smm"]:
        assert f"smm@{preset} " in out


def test_run_refuses_a_model_of_other_axes_before_the_first_episode(capsys):
    from smm_gym.controllers.registry import CONTROLLERS

    if "ppo-6dof" not in CONTROLLERS:
        pytest.skip("needs the rl extra")
    assert main(["run", "--env", "Planar3DoF-v0", "--controller", "ppo-6dof"]) == 2
    err = capsys.readouterr()
    assert "ppo-6dof acts on 6 twist components, the env on 3" in err.err
    assert "initial:" not in err.out  # no episode ran


def test_scenarios(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    for name in ("visp", "paper-table1", "paper-table2", "random"):
        assert name in out


def test_run_json(capsys, run_pbvs):
    code = run_pbvs("--episodes", "2", "--seed", "7", "--max-steps", "300", "--json")
    assert code == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 2
    records = [json.loads(line) for line in lines]
    for i, r in enumerate(records):
        assert RUN_KEYS <= set(r)
        assert r["episode"] == i and r["seed"] == 7 + i and r["success"] is True
    assert records[0]["initial_translation_error"] == pytest.approx(0.3 * 2**0.5)


def test_run_table(capsys):
    assert (
        main(
            [
                "run",
                "--env",
                "smm_gym/FreeCamera6DoF-v0",
                "--controller",
                "pbvs",
                "--episodes",
                "1",
                "--env-arg",
                "image_size=[32, 32]",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "initial:" in out and "final:" in out and "ms/step" in out


@pytest.mark.parametrize(
    "argv, message",
    [
        (["run", "--env", "Nope-v0", "--controller", "pbvs"], "unknown env"),
        (
            ["run", "--env", "Planar3DoF-v0", "--controller", "pbvs", "--scenario", "visp"],
            "scenario 'visp' is for FreeCamera6DoF",
        ),
        (
            ["run", "--env", "Planar3DoF-v0", "--controller", "pbvs", "--env-arg", "oops"],
            "KEY=VALUE",
        ),
        (
            ["run", "--env", "Planar3DoF-v0", "--controller", "pbvs", "--max-steps", "0"],
            "max_steps",
        ),
        (
            [
                "run",
                "--env",
                "Planar3DoF-v0",
                "--controller",
                "pbvs",
                "--env-arg",
                "desired_depth=-1",
            ],
            "desired_depth",
        ),
    ],
)
def test_errors_are_reported(capsys, argv, message):
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_console_script_is_installed():
    out = subprocess.run(
        [sys.executable, "-m", "smm_gym.cli", "list"], capture_output=True, text=True, check=True
    ).stdout
    assert "smm_gym/Planar3DoF-v0" in out

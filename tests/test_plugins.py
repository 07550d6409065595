"""Plug-ins: controllers by import path and entry point, envs by ``module:Id`` and entry point,
scenario files, through the CLI and the leaderboard, with the example package of
``tests/plugin_package`` (installed by .ci/run) and local modules; clear errors, exit code 2,
nothing written to ``--output``."""

import importlib.util
import json
import textwrap

import pytest

from smm_gym.cli import main
from smm_gym.evaluation import leaderboard, runner
from smm_gym.evaluation.leaderboard import Cell

if importlib.util.find_spec("smm_gym_example_plugin") is None:
    pytest.fail(
        "the example plug-in is not installed: pip install --no-deps -e tests/plugin_package "
        "(as .ci/run does)",
        pytrace=False,
    )

import smm_gym_example_plugin

LOCAL_CONTROLLER = """
from smm_gym.controllers.direct_servo import DirectServo
from smm_gym.controllers.laws.control_laws import make_law
from smm_gym.controllers.features.photometric import PhotometricFeature


def my_servo(gain=20.0):
    return DirectServo("my_servo", PhotometricFeature(), make_law("lm", gain))


class Broken:
    def __init__(self):
        pass
"""
LOCAL_ENVS = """
import gymnasium as gym

gym.register(
    id="MyPlanar-v0",
    entry_point="smm_gym.envs.planar_3dof:Planar3DoFEnv",
    max_episode_steps=400,
    kwargs={"texture": "astronaut"},
)
"""
STARTS = """
families = ["Planar3DoF", "MyPlanar"]
[[episodes]]
offset = { translation = [0.05, 0.0, 0.0], rotation_deg = [0.0, 0.0, 3.0] }
label = "5 cm"
"""


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    """A working directory holding a user's own modules and scenario file."""
    (tmp_path / "myctl.py").write_text(textwrap.dedent(LOCAL_CONTROLLER))
    (tmp_path / "myenvs.py").write_text(textwrap.dedent(LOCAL_ENVS))
    (tmp_path / "starts.toml").write_text(STARTS)
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    return tmp_path


def records(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_list_shows_the_installed_plugins(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "smm_gym_example/Planar3DoF-Coffee-v0" in out and "smm-gym-example-plugin 0.3.1" in out
    assert "example-servo" in out and "smm_gym_example_plugin.servo:example_servo" in out


def test_entry_point_controller_env_and_scenario_file_through_the_cli(tmp_path):
    out = tmp_path / "out.jsonl"
    argv = [
        "run",
        "--env",
        "smm_gym_example/Planar3DoF-Coffee-v0",
        "--controller",
        "example-servo",
        "--controller-arg",
        "gain=12",
        "--scenario",
        str(smm_gym_example_plugin.STARTS),
        "--output",
        str(out),
    ]
    assert main(argv) == 0
    rows = records(out)
    assert [r["label"] for r in rows] == ["7 cm, 4 deg", "episode 2"]
    assert all(r["success"] for r in rows)
    assert rows[0]["env"] == "smm_gym_example/Planar3DoF-Coffee-v0"
    assert rows[0]["scenario"] == str(smm_gym_example_plugin.STARTS)
    assert rows[0]["controller"] == "example-servo"
    assert rows[0]["plugin"] == {
        "import_path": "smm_gym_example_plugin.servo:example_servo",
        "package": "smm-gym-example-plugin",
        "version": "0.3.1",
    }
    assert rows[0]["controller_kwargs"] == {"gain": 12}


def test_import_path_controller_and_module_env_from_the_working_directory(workdir, capsys):
    out = workdir / "out.jsonl"
    argv = ["run", "--env", "myenvs:MyPlanar-v0", "--controller", "myctl:my_servo"]
    assert main([*argv, "--scenario", "starts.toml", "--output", str(out), "--workers", "2"]) == 0
    (row,) = records(out)
    assert row["controller"] == "myctl:my_servo" and row["plugin"] == {
        "import_path": "myctl:my_servo"
    }
    assert row["env"] == "myenvs:MyPlanar-v0" and row["success"]


def test_leaderboard_puts_plugins_beside_the_built_in_rows(workdir, monkeypatch):
    monkeypatch.setitem(
        leaderboard.SUITES, "quick", ((), (Cell("Planar3DoF-v0", "paper-table1", 2),))
    )
    out = workdir / "board.jsonl"
    argv = ["leaderboard", "--suite", "quick", "--controllers", "myctl:my_servo,example-servo,pgm"]
    assert main([*argv, "--dir", str(workdir / "board"), "--output", str(out)]) == 0
    table = (workdir / "board" / "leaderboard.md").read_text()
    for name in ("myctl:my_servo", "example-servo", "pgm"):
        assert f"| {name} |" in table
    controllers = {r["controller"] for r in records(out)}
    assert controllers == {"myctl:my_servo", "example-servo", "pgm"}
    assert all(("plugin" in r) == (r["controller"] != "pgm") for r in records(out))


def test_reproduce_accepts_an_import_path(workdir, capsys):
    argv = ["reproduce", "paper-table1", "--controllers", "myctl:my_servo", "--max-steps", "300"]
    assert main(argv) == 0
    assert "| myctl:my_servo | 5/5 |" in capsys.readouterr().out


BAD_RUNS = [
    ({"--controller": "nomodule:factory"}, [], "module 'nomodule' does not import"),
    ({"--controller": "myctl:missing"}, [], "module 'myctl' has no attribute 'missing'"),
    ({"--controller": "myctl:Broken"}, [], "built a Broken, not a Policy (no reset() or act())"),
    (
        {"--controller": "smm_gym_example_plugin.servo:not_a_policy"},
        [],
        "built a int, not a Policy",
    ),
    ({}, ["--controller-arg", "speed=2"], "bad parameters {'speed': 2} for controller"),
    ({"--env": "nomodule:Env-v0"}, [], "env 'nomodule:Env-v0': module 'nomodule' does not"),
    ({"--env": "myenvs:Other-v0"}, [], "unknown env 'myenvs:Other-v0'"),
    ({"--scenario": "missing.toml"}, [], "scenario file 'missing.toml' does not exist"),
    ({"--scenario": "bad.toml"}, [], "'bad.toml', episode 0, offset: translation must be 3"),
    ({"--scenario": "wide.json"}, [], "rotation_deg is a theta-u vector below 180 deg"),
    ({}, ["--ray"], "running on Ray needs the ray extra: pip install 'smm-gym[ray]'"),
]


@pytest.mark.parametrize(("options", "flags", "message"), BAD_RUNS)
def test_bad_plugins_fail_clearly_and_write_nothing(
    workdir, capsys, monkeypatch, options, flags, message
):
    (workdir / "bad.toml").write_text(
        "[[episodes]]\noffset = { translation = [0.1, 0.0], rotation_deg = [0.0, 0.0, 1.0] }\n"
    )
    episode = {"offset": {"translation": [0, 0, 0], "rotation_deg": [0, 0, 190]}}
    (workdir / "wide.json").write_text(json.dumps({"episodes": [episode]}))
    find_spec = importlib.util.find_spec
    monkeypatch.setattr(  # as without the ray extra
        runner.importlib.util,
        "find_spec",
        lambda name, *a: None if name == "ray" else find_spec(name, *a),
    )
    argv = {"--env": "Planar3DoF-v0", "--controller": "myctl:my_servo", "--scenario": "starts.toml"}
    argv.update(options)
    args = ["run", *[x for kv in argv.items() for x in kv], *flags, "--output", "out.jsonl"]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("smm-gym: error:") and message in err and "\n" not in err
    assert not (workdir / "out.jsonl").exists()

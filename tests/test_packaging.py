"""The top-level envs/, controllers/ and baselines/ folders install inside the smm_gym namespace."""

import importlib
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", ["smm_gym.envs", "smm_gym.controllers", "smm_gym.baselines"])
def test_subpackages_import_from_the_namespace(name):
    module = importlib.import_module(name)
    assert Path(module.__file__).parent.name in {"envs", "controllers", "baselines"}


def test_no_bare_top_level_modules_in_the_wheel(tmp_path):
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(tmp_path),
            str(ROOT),
        ],
        check=True,
    )
    (wheel,) = tmp_path.glob("smm_gym-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    for sub in ("envs", "controllers", "baselines"):
        assert f"smm_gym/{sub}/__init__.py" in names
    assert not [n for n in names if n.split("/")[0] in {"envs", "controllers", "baselines"}]
    assert "smm_gym/envs/planar_3dof.py" in names
    assert "smm_gym/baselines/hyperparams/ppo.toml" in names  # package data ships too
    assert "smm_gym/baselines/models/ppo_planar3dof.zip" in names


def test_core_imports_without_torch():
    code = (
        "import sys, smm_gym, smm_gym.cli, smm_gym.controllers.registry, gymnasium; "
        "gymnasium.make('smm_gym/Planar3DoF-v0').reset(seed=0); "
        "print('ok' if not {'torch', 'stable_baselines3'} & set(sys.modules) else 'torch')"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.stdout.strip() == "ok", out.stderr

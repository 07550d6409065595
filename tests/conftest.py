"""Shared fixtures: small textures and scenes made in the test, from fixed seeds; under
``CI=true`` the extras that ``.ci/run`` installs must import."""

import importlib
import os

import cv2
import numpy as np
import pytest


@pytest.fixture(scope="session")
def smooth_texture() -> np.ndarray:
    """512x512 uint8 noise blurred to 12 texels: band-limited at the test cameras' pixel scale."""
    noise = np.random.default_rng(0).standard_normal((512, 512)).astype(np.float32)
    smooth = cv2.GaussianBlur(noise, (0, 0), 12)
    smooth = (smooth - smooth.min()) / (smooth.max() - smooth.min())
    return np.round(20 + 215 * smooth).astype(np.uint8)


def assert_figure(path, min_height=200, min_width=200):
    """A PNG that decodes to a picture at least ``min_height x min_width`` px with content:
    more than 8 grey levels or colours (an empty or blank figure has one or two)."""
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    assert image is not None, f"{path} does not decode as an image"
    assert image.shape[0] >= min_height and image.shape[1] >= min_width, image.shape
    colours = np.unique(image.reshape(-1, 3), axis=0)
    assert len(colours) > 8, f"{path}: {len(colours)} colours, a blank figure"


@pytest.fixture
def check_figure():
    return assert_figure


@pytest.fixture
def run_pbvs():
    """``smm-gym run`` of the PBVS oracle on small Planar3DoF Table 1 episodes, plus extras."""
    from smm_gym.cli import main

    base = [
        "run",
        "--env",
        "Planar3DoF-v0",
        "--controller",
        "pbvs",
        "--scenario",
        "paper-table1",
        "--env-arg",
        "image_size=[32, 32]",
    ]
    return lambda *extra: main([*base, *extra])


#: Modules of the extras and the example plug-in that ``.ci/run`` installs: under ``CI=true`` a
#: missing one is an error, not the quiet skip of the tests that need it.
CI_MODULES = ("stable_baselines3", "torch", "ray", "rl_zoo3", "smm_gym_example_plugin")


def pytest_configure(config):
    if os.environ.get("CI") != "true":
        return
    missing = []
    for name in CI_MODULES:
        try:
            importlib.import_module(name)
        except Exception as exc:  # an extra that is installed but broken counts too
            missing.append(f"{name} ({type(exc).__name__}: {exc})")
    if missing:
        raise pytest.UsageError(
            "CI=true: modules that .ci/run installs do not import: " + "; ".join(missing)
        )


def _import_skip_fails(report) -> None:
    """Under ``CI=true`` a test or module skipped because a module does not import fails."""
    if (
        os.environ.get("CI") == "true"
        and report.skipped
        and "could not import" in str(report.longrepr)
    ):
        report.outcome = "failed"


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    _import_skip_fails(outcome.get_result())


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    outcome = yield
    _import_skip_fails(outcome.get_result())


@pytest.fixture
def recorded(monkeypatch):
    """The textures loaded and the reset seeds drawn while the fixture lives (training runs
    assert that all of them are of the tune split)."""
    from smm_gym.envs import textured_plane_env
    from smm_gym.envs.servo_env import ServoEnv

    textures, seeds = [], []
    load, reset = textured_plane_env.load_texture, ServoEnv.reset

    def recording_load(texture, *args, **kwargs):
        textures.append(texture)
        return load(texture, *args, **kwargs)

    def recording_reset(self, *, seed=None, options=None):
        seeds.append(seed)
        return reset(self, seed=seed, options=options)

    monkeypatch.setattr(textured_plane_env, "load_texture", recording_load)
    monkeypatch.setattr(ServoEnv, "reset", recording_reset)
    return textures, seeds

"""Shared fixtures: small textures and scenes made in the test, from fixed seeds."""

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

"""Homography servo: registration against known warps, convergence on a large motion, input."""

import cv2
import numpy as np
import pytest

from smm_gym.camera import Camera
from smm_gym.controllers.geometric.homography import HomographyServo
from smm_gym.evaluation.harness import make_env, run_episode
from smm_gym.evaluation.scenarios import get_scenario
from smm_gym.textures import load_texture

CAMERA = Camera(fx=100.0, fy=100.0, cx=49.5, cy=49.5, width=100, height=100)


def _reset(servo, desired, current):
    info = {
        "camera": CAMERA,
        "desired_depth": 0.5,
        "twist_axes": ("vx", "vy", "vz", "wx", "wy", "wz"),
    }
    servo.reset({"image": current[..., None], "desired_image": desired[..., None]}, info)


SMALL = (0.9, (6.0, -4.0))
#: at 0.4, grass's fine blades vanish and brick's courses repeat: the coarse registration
#: fails on both (docs/controllers.md); the photographs register
LARGE = (0.4, (20.0, 35.0))


@pytest.mark.parametrize(
    "texture, scale, shift",
    [(t, *SMALL) for t in ("camera", "brick", "coffee", "astronaut", "grass")]
    + [(t, *LARGE) for t in ("camera", "coffee", "astronaut", "chelsea")],
)
def test_coarse_registration_recovers_a_known_similarity(texture, scale, shift):
    """The current image is the scene seen farther away: the desired image shrunk by ``scale``
    and shifted; the registered warp maps the desired lattice onto it within 1 px of the
    current image (the shrunk image has lost detail: 0.6 px is the worst seen)."""
    scene = cv2.resize(load_texture(texture), (300, 300), interpolation=cv2.INTER_AREA)
    W = np.array(
        [
            [scale, 0, shift[0] + 50 * (1 - scale)],
            [0, scale, shift[1] + 50 * (1 - scale)],
            [0, 0, 1],
        ]
    )
    # desired: the scene's central 100 x 100; current: W applied, filled from the wider scene
    centre = np.array([[1, 0, 100], [0, 1, 100], [0, 0, 1]], float)  # desired px -> scene px
    current_to_scene = centre @ np.linalg.inv(W)
    desired = np.ascontiguousarray(scene[100:200, 100:200])
    current = cv2.warpPerspective(
        scene, current_to_scene, (100, 100), flags=cv2.INTER_AREA | cv2.WARP_INVERSE_MAP
    )
    servo = HomographyServo()
    _reset(servo, desired, current)
    grid = servo._points
    mapped = cv2.perspectiveTransform(grid[None].astype(np.float32), servo._warp)[0]
    expected = cv2.perspectiveTransform(grid[None].astype(np.float32), W.astype(np.float32))[0]
    assert np.abs(mapped - expected).max() < 1.0


def test_homography_servo_converges_on_the_pursuit():
    """From the view of the whole cluster to a close view of the bowl: 0.33-0.38 m, 10-15 deg."""
    env = make_env("UR5Pursuit-v0", 400)
    for spec in get_scenario("random").episodes(count=2):
        r = run_episode(env, HomographyServo(), spec)
        assert r.initial_translation_error > 0.3
        assert r.success and r.stop_reason == "converged", r


def test_zero_twist_when_registration_fails():
    servo = HomographyServo()
    rng = np.random.default_rng(0)
    image = rng.integers(0, 256, (100, 100), dtype=np.uint8)
    _reset(servo, image, image)
    twist = servo.act({"image": np.zeros((100, 100, 1), np.uint8)})
    assert not servo.diagnostics["registered"] and np.all(twist == 0)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"gain": 0.0}, "gain"),
        ({"grid": 1}, "grid"),
        ({"min_scale": 1.5}, "min_scale"),
        ({"scale_levels": 0}, "scale_levels"),
        ({"ecc_iterations": 2.5}, "ecc_iterations"),
        ({"ecc_epsilon": -1e-3}, "ecc_epsilon"),
        ({"ecc_blur": 4}, "odd"),
    ],
)
def test_bad_parameters(kwargs, message):
    with pytest.raises(ValueError, match=message):
        HomographyServo(**kwargs)


def test_act_before_reset_and_missing_depth():
    with pytest.raises(RuntimeError, match="reset"):
        HomographyServo().act({"image": np.zeros((100, 100, 1), np.uint8)})
    with pytest.raises(ValueError, match="desired_depth"):
        HomographyServo().reset({}, {"camera": CAMERA, "twist_axes": ("vx",)})

"""The frame-to-frame offset tracker: a drifting global offset recovered along a moving
camera's frames, on several textures and a user image file; its place in the field; bad input."""

import gymnasium as gym
import numpy as np
import pytest

from smm_gym.controllers.features.base import interior_mask, to_grey
from smm_gym.controllers.robustness.illumination import IlluminationField
from smm_gym.controllers.robustness.offset_tracker import OffsetTracker
from smm_gym.controllers.robustness.robust_weights import RobustWeights, make_normalization


def frames(texture, twist: list[float], steps: int) -> tuple[list[np.ndarray], np.ndarray]:
    """Grey frames (over the interior mask) of a camera moving at a constant ``twist``."""
    env = gym.make("smm_gym/FreeCamera6DoF-v0", texture=texture).unwrapped
    obs, info = env.reset(seed=4)
    mask = interior_mask(info["camera"], None)
    out = [to_grey(obs["image"]).astype(np.float64)[mask]]
    for _ in range(steps):
        obs, *_ = env.step(np.array(twist))
        out.append(to_grey(obs["image"]).astype(np.float64)[mask])
    return out, mask


@pytest.fixture
def user_image(tmp_path):
    import cv2
    from skimage import data

    path = tmp_path / "chelsea.png"
    cv2.imwrite(str(path), data.chelsea()[:, :, ::-1])
    return path


@pytest.mark.parametrize("texture", ["camera", "brick", "astronaut", "user-file"])
@pytest.mark.parametrize("robust", [False, True])
def test_tracker_recovers_a_drifting_offset_along_a_moving_camera(texture, robust, user_image):
    """Thirty frames of a camera translating and turning (image motion up to 2-3 px per
    frame) under an offset drifting by 0.8 grey levels per frame: the tracked offset follows
    it to a grey level (0.03-0.64 measured at the end, of 24), and the relit frames carry the first
    frame's lighting."""
    images, mask = frames(
        user_image if texture == "user-file" else texture, [0.3, -0.2, 0.15, 0.1, 0.2, 0.3], 30
    )
    tracker = OffsetTracker()
    tracker.setup(mask, images[0], np.zeros((images[0].size, 6)))
    weights = RobustWeights() if robust else None
    for t, image in enumerate(images):
        lit = np.clip(image + 0.8 * t, 0.0, 255.0)
        state = tracker.estimate(lit, images[0], weights)
        assert abs(state["photometric_bias"] - 0.8 * t) < 1.0, (t, state)
    inside = (lit > 0) & (lit < 255)
    np.testing.assert_allclose(tracker.correct(lit)[inside], image[inside], atol=1.0)


def test_tracker_is_exact_without_motion_and_leaves_the_first_frame_untouched():
    images, mask = frames("grass", [0.0] * 6, 1)
    tracker = OffsetTracker(blur=0.0)
    tracker.setup(mask, images[0], np.zeros((images[0].size, 6)))
    first = np.clip(images[0] - 3.0, 0, 255)
    assert tracker.estimate(first, images[0], None)["photometric_bias"] == 0.0
    np.testing.assert_array_equal(tracker.correct(first), first)
    shifted = np.clip(images[0] + 9.0, 0, 255)  # 12 above the first frame, up to clipping
    assert tracker.estimate(shifted, images[0], None)["photometric_bias"] == pytest.approx(12.0)
    # a new episode forgets the last one's offset
    tracker.setup(mask, images[0], np.zeros((images[0].size, 6)))
    assert tracker.estimate(shifted, images[0], None)["photometric_bias"] == 0.0


def test_track_names_build_the_tracker_alone_and_before_the_field():
    assert isinstance(make_normalization("track"), OffsetTracker)
    field = make_normalization("track+field")
    assert isinstance(field, IlluminationField) and field.far == "track"
    assert isinstance(field._far, OffsetTracker)
    assert make_normalization("affine+field").far == "affine"
    with pytest.raises(ValueError, match="unknown normalization 'tracked'"):
        make_normalization("tracked")
    with pytest.raises(ValueError, match="far must be one of 'affine', 'track', 'none'"):
        IlluminationField(far="gain")


@pytest.mark.parametrize("blur", [-1.0, float("nan"), True, "1"])
def test_tracker_rejects_bad_blur(blur):
    with pytest.raises(
        ValueError, match=f"blur must be a non-negative number \\(px\\), got {blur!r}"
    ):
        OffsetTracker(blur=blur)


def test_tracker_rejects_a_mask_it_cannot_fit_on():
    holed = np.ones((60, 60), bool)
    holed[20:30, 20:30] = False
    with pytest.raises(ValueError, match="rectangular mask wider than 16 px, got 3500 pixels"):
        OffsetTracker().setup(holed, np.zeros(3500), np.zeros((3500, 6)))
    small = np.zeros((60, 60), bool)
    small[10:22, 10:50] = True
    with pytest.raises(ValueError, match="12 x 40 box"):
        OffsetTracker().setup(small, np.zeros(480), np.zeros((480, 6)))


def test_photometric_robust_follows_the_lighting_drift_until_its_field_engages():
    """On the Lighting variant with the gain drift and the spots off, from a Table 2 start
    (0.75 m away): the offset the servo's tracker reports follows the env's bias drift since
    the first frame, to 1.5 grey levels (0.78 measured, of a 35 grey-level drift), over the
    steps before the field engages."""
    from smm_gym.controllers.registry import make_controller
    from smm_gym.evaluation.harness import make_env, reset_info
    from smm_gym.evaluation.scenarios import get_scenario

    env = make_env("FreeCamera6DoF-Lighting-v0", 60, lighting_gain=0.0, lighting_spot_amplitude=0.0)
    spec = get_scenario("paper-table2").episodes()[3]
    obs, info = env.reset(
        seed=spec.seed, options=spec.reset_options(env.unwrapped.default_desired_pose)
    )
    servo = make_controller("photometric-robust")
    servo.reset(obs, reset_info(env, info))
    (lighting,) = env.unwrapped.perturbations

    def bias(step: int) -> float:  # the env's bias at a step (grey levels)
        phase = 2 * np.pi * step / lighting._periods[1] + lighting._phases[1]
        return lighting.bias_amplitude * np.sin(phase)

    errors = []
    for step in range(40):
        twist = servo.act(obs, info)
        if servo.diagnostics["illumination_field"]:
            break
        errors.append(servo.diagnostics["photometric_bias"] - (bias(step) - bias(0)))
        obs, _, _, _, info = env.step(twist)
    drift = max(abs(bias(s) - bias(0)) for s in range(len(errors)))
    assert len(errors) >= 30 and drift > 5.0, (len(errors), drift)
    assert np.max(np.abs(errors)) < 1.5, errors  # 0.78 measured, of 35

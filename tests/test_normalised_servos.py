"""The photometric normalisation inside the servo: it reaches every pixel the feature sees (the
mixtures' border ring included) and treats clipped pixels as censored."""

import gymnasium as gym
import numpy as np
import pytest

from smm_gym.controllers.registry import make_controller
from smm_gym.controllers.robustness.illumination import IlluminationField, tent_basis
from smm_gym.controllers.robustness.normalization import censor, unclipped
from smm_gym.evaluation.harness import reset_info


def relit(image: np.ndarray, gain: float, bias: float) -> np.ndarray:
    return np.clip(np.rint(image.astype(np.float64) * gain + bias), 0, 255).astype(np.uint8)


@pytest.mark.parametrize("texture", ["camera", "brick", "astronaut"])
@pytest.mark.parametrize("controller", ["pgm-robust", "smm-robust", "photometric-robust"])
def test_a_global_lighting_change_at_the_goal_commands_no_motion(controller, texture):
    """At the desired pose under a global gain and bias (some pixels clipped), the normalised
    servo sees the desired image: the pose error its first twist implies (twist / gain) stays
    under 1 mm, where the plain servo's implies more than 2 mm under a 20 grey-level bias
    (before the fix the mixtures' 10 px border ring kept the raw lighting, and that bias alone
    moved the lighting-compensated PGM servo by 58 mm)."""
    env = gym.make("smm_gym/FreeCamera6DoF-v0", texture=texture).unwrapped
    obs, info = env.reset(seed=0, options={"start_pose": env.default_desired_pose})
    desired = obs["desired_image"]
    for gain, bias in ((1.0, -20.0), (1.0, 20.0), (1.15, 12.3), (0.85, 7.2)):
        image = relit(desired, gain, bias)
        implied = {}
        for name in (controller, controller.replace("-robust", "")):
            servo = make_controller(name)
            servo.reset(obs, reset_info(env, info))
            twist = servo.act({"image": image, "desired_image": desired})
            implied[name] = float(np.linalg.norm(twist)) / servo.law.gain
        assert implied[controller] < 1e-3, (gain, bias, implied)
        if gain == 1.0:
            assert implied[controller.replace("-robust", "")] > 2e-3, (gain, bias, implied)


def test_the_field_reaches_the_border_ring():
    """An engaged field corrects every pixel of the image: inside the fit mask as ``correct``,
    beyond it with the field extrapolated linearly from the mask's edge cells."""
    mask = interior_mask_for((40, 50), 6)
    rng = np.random.default_rng(0)
    desired_image = rng.uniform(30, 220, mask.shape)
    desired = desired_image[mask]
    field = IlluminationField(engage_correlation=-1.0, ridge=0.0, smoothness=0.0)
    field.setup(mask, desired, np.zeros((desired.size, 0)))
    cols = np.mgrid[0 : mask.shape[0], 0 : mask.shape[1]][1]
    light = 10.0 + 0.3 * cols  # a ramp across the whole image, the mask's included
    current_image = 1.1 * desired_image + light
    field.estimate(current_image[mask], desired, None)
    assert field.engaged
    corrected = field.correct_image(current_image)
    np.testing.assert_allclose(corrected[mask], field.correct(current_image[mask]))
    np.testing.assert_allclose(corrected, desired_image, atol=1e-6)


def interior_mask_for(shape: tuple[int, int], border: int) -> np.ndarray:
    mask = np.zeros(shape, bool)
    mask[border:-border, border:-border] = True
    return mask


def test_tent_basis_beyond_its_grid_extrapolates_linearly():
    grid = interior_mask_for((30, 40), 5)
    whole = np.ones(grid.shape, bool)
    basis = tent_basis(whole, 4, grid)
    np.testing.assert_allclose(basis.sum(axis=1), 1.0)
    np.testing.assert_allclose(basis[grid.ravel()], tent_basis(grid, 4))
    # a bilinear function given at the nodes is continued exactly beyond the grid's box
    rows, cols = np.nonzero(whole)
    f = lambda r, c: 3.0 - 0.4 * r + 0.7 * c + 0.02 * r * c  # noqa: E731
    r_nodes, c_nodes = np.linspace(5, 24, 4), np.linspace(5, 34, 4)
    nodes = np.array([f(r, c) for r in r_nodes for c in c_nodes])
    np.testing.assert_allclose(basis @ nodes, f(rows, cols), atol=1e-9)
    # the corner pixel (0, 0) lies beyond the corner node, on the corner cell's extension
    assert basis[0, 0] > 1.0 and basis[0, 1] < 0.0


def test_censored_pixels_by_hand():
    current = np.array([0.0, 0.0, 255.0, 255.0, 100.0])
    corrected = np.array([20.0, 20.0, 230.0, 230.0, 90.0])
    desired = np.array([10.0, 35.0, 240.0, 200.0, 80.0])
    # read 0: at most 20 -> 10 is consistent, 35 is not; read 255: at least 230 -> 240 yes,
    # 200 no; unclipped pixels keep their corrected value
    np.testing.assert_array_equal(
        censor(corrected, current, desired), [10.0, 20.0, 240.0, 230.0, 90.0]
    )
    np.testing.assert_array_equal(unclipped(current), [0, 0, 0, 0, 1])

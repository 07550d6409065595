"""The depth prior: the estimated plane's log depth ratio as one more feature, far from the goal."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import skimage

from smm_gym.controllers.depth.depth_prior import DepthPrior
from smm_gym.controllers.depth.plane_depth import PlaneDepth
from smm_gym.controllers.features.pgm import pgm
from smm_gym.controllers.features.photometric import photometric
from smm_gym.controllers.features.smm import smm, smm_preset
from smm_gym.evaluation.fingerprint import parameters_digest
from smm_gym.evaluation.harness import make_env
from smm_gym.evaluation.scenarios import get_scenario


def test_the_log_depth_rate_is_the_derivative_of_the_carried_plane():
    """``log_depth_rate`` against a finite difference of ``log_depth_ratio`` through
    ``moved`` (the plane carried by the exact rigid motion), column by column."""
    dt = 1e-6
    plane = PlaneDepth()
    plane.reset(np.zeros(1), np.zeros(1), 2.0, dt)
    q = np.array([0.12, -0.2, 0.4])
    plane.plane = q.copy()
    rate = plane.log_depth_rate()
    before = plane.log_depth_ratio()
    assert before == pytest.approx(np.log(1 / 0.4 / 2.0))
    for axis in range(6):
        plane.plane = q.copy()
        twist = np.zeros(6)
        twist[axis] = 1.0
        plane.moved(twist)
        difference = (plane.log_depth_ratio() - before) / dt
        assert difference == pytest.approx(rate[axis], rel=1e-4, abs=1e-6)


#: The mean's L at Z* (``smm`` up to b95631c), which retreats from Table 2 #1 on `coffee`
MEAN = {"interaction": "current-if-planar", "current_depth": "desired"}


def _depths(texture: str, depth_prior: bool, steps: int) -> list[float]:
    """True depth (m) on the optical axis over ``steps`` steps of ``smm`` with the mean's L
    (``MEAN``) from Table 2 #1 (0.57 m farther than Z* = 2 m, 20 deg about the optical
    axis)."""
    spec = get_scenario("paper-table2").episodes()[1]
    env = make_env("FreeCamera6DoF-v0", steps + 1, texture=texture)
    observation, info = env.reset(
        seed=spec.seed, options=spec.reset_options(env.unwrapped.default_desired_pose)
    )
    servo = smm(**MEAN, depth_prior=depth_prior)
    servo.reset(observation, info)
    depths = []
    for _ in range(steps):
        pose = env.unwrapped._pose
        depths.append(float(-pose[2, 3] / pose[2, 2]))
        observation, *_, info = env.step(servo.act(observation, info))
    return depths


def test_the_prior_stops_the_retreat_on_coffee():
    """On `coffee` the mean's servo without the prior retreats from 2.57 to 4.1 m, into a minimum
    where the saucer's rim lies on the desired view's cup rim; with it the camera takes one
    step back (the estimate knows no depth before the camera has moved), then comes forward
    and is at Z* within 1 cm after 40 steps."""
    plain, guided = _depths("coffee", False, 41), _depths("coffee", True, 41)
    assert max(plain) > 4.0 and abs(plain[40] - 2.0) > 1.0
    assert max(guided[2:]) < guided[0] and abs(guided[40] - 2.0) < 0.01


def test_the_default_is_precise_where_the_old_default_retreated():
    """The default ``smm`` (L at the mean image then at I*, at Z*, the prior on) is
    precise (1 mm, 0.1 deg) from coffee Table 2 #1 within 60 steps; the old default
    (``smm@without-depth-prior``) is past 3 m from the plane by then."""
    spec = get_scenario("paper-table2").episodes()[1]
    ends = []
    for servo in (smm(), smm_preset("without-depth-prior")):
        env = make_env("FreeCamera6DoF-v0", 61, texture="coffee")
        observation, info = env.reset(
            seed=spec.seed, options=spec.reset_options(env.unwrapped.default_desired_pose)
        )
        servo.reset(observation, info)
        for _ in range(60):
            observation, *_, info = env.step(servo.act(observation, info))
        pose = env.unwrapped._pose
        ends.append((info["translation_error"], info["rotation_error"], -pose[2, 3] / pose[2, 2]))
    (t, r, _), (_, _, depth) = ends
    assert t < 1e-3 and r < 0.1 and depth > 3.0


@pytest.mark.parametrize("texture", ["brick", "retina.png"])
def test_the_prior_brings_the_depth_closer_on_other_scenes(texture, tmp_path):
    """From the same start on other scenes (a user image file among them), the depth after
    40 steps is closer to Z* with the prior than without."""
    if texture.endswith(".png"):
        path = tmp_path / texture
        cv2.imwrite(str(path), cv2.cvtColor(skimage.data.retina(), cv2.COLOR_RGB2BGR))
        texture = str(path)
    plain, guided = _depths(texture, False, 41), _depths(texture, True, 41)
    assert abs(guided[40] - 2.0) < abs(plain[40] - 2.0)


def test_the_prior_fades_with_the_cost_and_ends_for_good():
    """Its weight is ``cost / first cost`` (the feature error's square); once it has ended (the
    adaptive law released, or a stall) it does not come back."""
    spec = get_scenario("paper-table2").episodes()[1]
    env = make_env("FreeCamera6DoF-v0", 120, texture="coffee")
    observation, info = env.reset(
        seed=spec.seed, options=spec.reset_options(env.unwrapped.default_desired_pose)
    )
    servo = smm()  # the default: L at the current image, the prior on
    servo.reset(observation, info)
    first, weights, ended, released = None, [], False, False
    for _ in range(60):
        observation, *_, info = env.step(servo.act(observation, info))
        diagnostics = servo.diagnostics
        first = diagnostics["feature_error_norm"] if first is None else first
        if "depth_prior_weight" in diagnostics:
            assert not ended
            ratio = (diagnostics["feature_error_norm"] / first) ** 2
            assert diagnostics["depth_prior_weight"] == pytest.approx(min(1.0, ratio))
            weights.append(diagnostics["depth_prior_weight"])
        ended = ended or "depth_prior_weight" not in diagnostics
        released = released or bool(diagnostics["released"])
    assert ended and released and weights[0] == 1.0 and min(weights) < 0.05


def test_the_prior_ends_on_a_stall():
    """A cost that has not dropped by 1 % in 10 iterations ends the stage: from then on the
    normal equations are the image's alone, even when the cost falls again."""
    plane = PlaneDepth()
    plane.reset(np.zeros(1), np.zeros(1), 2.0, 0.04)
    plane.plane = np.array([0.0, 0.0, 0.4])  # 2.5 m: r = log(1.25)
    prior = DepthPrior()
    prior.reset(3.0)
    H, g = np.eye(6), np.zeros(6)
    columns = list(range(6))
    costs = [1.0, 0.9] + [0.895] * 10 + [0.5]
    changed = []
    for cost in costs:
        _, g2 = prior.augment(H, g, cost, plane, columns, released=False)
        changed.append(not np.array_equal(g2, g))
    assert changed == [True] * 11 + [False] * 2
    assert np.allclose(g2, g) and prior.state() == {}
    prior.reset(3.0)
    _, g3 = prior.augment(H, g, 1.0, plane, columns, released=False)
    assert g3 == pytest.approx(9.0 * np.log(1.25) * plane.log_depth_rate())  # k = 3^2, fade 1
    with pytest.raises(ValueError, match="need stall in"):
        DepthPrior(patience=0)
    with pytest.raises(ValueError, match="weight must be a finite number >= 0, got nan"):
        prior.reset(float("nan"))


def test_configurations_without_the_prior_keep_their_digests():
    """The attribute is set on the servo only when the prior is on, so the configurations
    stored before it existed keep their digests (Planar3DoF episodes, identical with and
    without it: tests/test_plane_depth.py)."""
    assert "depth_prior" not in vars(smm(depth_prior=False))
    assert parameters_digest(smm(depth_prior=False)) != parameters_digest(smm(depth_prior=True))


def test_depth_prior_bad_input():
    with pytest.raises(ValueError, match="depth_prior must be True or False, got 'yes'"):
        smm(depth_prior="yes")
    with pytest.raises(ValueError, match="interaction='desired' never computes"):
        photometric(depth_prior=True)
    with pytest.raises(ValueError, match="interaction='desired' never computes"):
        pgm(depth_prior=True)

"""The online plane-depth estimate (``PlaneDepth``) and L at the current image at its depth."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import skimage
from scipy.spatial.transform import Rotation

from smm_gym.controllers.depth.plane_depth import PlaneDepth
from smm_gym.controllers.direct_servo import DirectServo, Interaction
from smm_gym.controllers.features.dct import DCTFeature
from smm_gym.controllers.features.pgm import pgm
from smm_gym.controllers.features.photometric import photometric
from smm_gym.controllers.features.smm import smm
from smm_gym.controllers.laws.control_laws import make_law
from smm_gym.evaluation.harness import make_env
from smm_gym.evaluation.scenarios import get_scenario
from smm_gym.geometry import se3_exp


def test_moved_carries_the_plane_as_its_points_move():
    """After a step, the carried plane holds the plane's points seen from the new frame,
    ``P' = R^T (P - t)`` by hand."""
    rng = np.random.default_rng(3)
    plane = PlaneDepth()
    plane.reset(np.zeros(1), np.zeros(1), 2.0, 0.04)
    plane.plane = np.array([0.1, -0.2, 0.45])  # q . P = 1
    on_plane = []
    for _ in range(20):
        x, y = rng.uniform(-0.5, 0.5, 2)
        depth = 1.0 / (plane.plane @ [x, y, 1.0])
        on_plane.append(depth * np.array([x, y, 1.0]))
    twist = np.array([0.3, -0.2, 0.5, 0.2, -0.4, 0.3])
    step = se3_exp(twist * 0.04)
    assert np.allclose(step[:3, :3], Rotation.from_rotvec(twist[3:] * 0.04).as_matrix())
    plane.moved(twist)
    moved = (np.asarray(on_plane) - step[:3, 3]) @ step[:3, :3]
    assert np.allclose(moved @ plane.plane, 1.0, atol=1e-12)


def test_a_step_through_the_plane_restarts_from_the_desired_depth():
    """A twist that carries the camera past the estimated plane leaves no plane in front: the
    estimate starts again from ``q*``, with no information."""
    plane = PlaneDepth()
    plane.reset(np.zeros(1), np.zeros(1), 2.0, 0.04)
    plane.plane = np.array([0.0, 0.0, 1.0])  # 1 m ahead
    plane.moved(np.array([0.0, 0.0, 30.0, 0.0, 0.0, 0.0]))  # 1.2 m forward
    assert np.array_equal(plane.plane, [0.0, 0.0, 0.5])


def test_an_estimate_behind_a_pixel_is_not_taken():
    """Data that fit a plane behind some of the feature's pixels leave the estimate as it was."""
    x = np.array([-0.4, 0.0, 0.4])
    y = np.zeros(3)
    A = np.tile([0.0, 0.0, 1.0], (3, 1))  # forward translation only
    B = np.zeros((3, 3))
    plane = PlaneDepth()
    plane.reset(x, y, 2.0, 0.04)
    features = np.zeros(3)
    plane.observe(features, A, B, None)
    twist = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    zeta = np.array([-1.0, 0.5, 2.0])  # steeply tilted: negative at the left pixel
    plane.observe(features + 0.04 * zeta, A, B, twist)
    assert np.array_equal(plane.plane, [0.0, 0.0, 0.5])


def test_observe_recovers_a_plane_from_an_exact_linear_feature():
    """Features that change exactly as ``A zeta + B`` predicts: three steps of different
    translations determine the plane, up to the prior's pull (1e-3 of the information)."""
    rng = np.random.default_rng(0)
    n = 400
    x, y = rng.uniform(-0.4, 0.4, (2, n))
    A, B = rng.normal(size=(2, n, 3))
    truth = np.array([0.15, -0.1, 0.4])
    zeta = truth @ np.vstack([x, y, np.ones(n)])
    plane = PlaneDepth()
    plane.reset(x, y, 2.0, 0.04)
    features = rng.normal(size=n)
    plane.observe(features, A, B, None)
    assert np.array_equal(plane.plane, [0.0, 0.0, 0.5])  # nothing to learn from yet
    for _ in range(3):
        twist = rng.normal(size=6)
        features = features + 0.04 * ((A @ twist[:3]) * zeta + B @ twist[3:])
        plane.observe(features, A, B, twist)
    assert np.allclose(plane.plane, truth, rtol=0.01, atol=1e-3)
    assert np.allclose(plane.inverse_depth(), zeta, rtol=0.01)
    assert plane.state()["estimated_depth"] == pytest.approx(1 / truth[2], rel=0.01)


def _camera_depth(env) -> float:
    """Depth (m) of the plane z = 0 on the camera's optical axis, from the true pose."""
    pose = env.unwrapped._pose
    return float(-pose[2, 3] / pose[2, 2])


@pytest.mark.parametrize(
    ("controller", "texture"),
    [
        (lambda: smm(interaction="current", current_depth="estimated"), "coffee"),
        (lambda: smm(current_depth="estimated"), "astronaut"),
        (lambda: smm(interaction="current", current_depth="estimated"), "retina.png"),
        (lambda: pgm(interaction="current", current_depth="estimated"), "brick"),
    ],
)
def test_the_estimated_depth_follows_the_camera(controller, texture, tmp_path):
    """From a start 0.57 m farther than Z* (2 m), while the servo moves, the estimate of the
    smooth features (SMM, PGM) stays within 5 % of the true depth on the optical axis, where
    Z* is more than 10 % off; on a user image file too."""
    if texture.endswith(".png"):
        path = tmp_path / texture
        cv2.imwrite(str(path), cv2.cvtColor(skimage.data.retina(), cv2.COLOR_RGB2BGR))
        texture = str(path)
    spec = get_scenario("paper-table2").episodes()[1]
    env = make_env("FreeCamera6DoF-v0", 40, texture=texture)
    observation, info = env.reset(
        seed=spec.seed, options=spec.reset_options(env.unwrapped.default_desired_pose)
    )
    servo = controller()
    servo.reset(observation, info)
    desired_depth = info["desired_depth"]
    errors, prior_errors = [], []
    for step in range(25):
        action = servo.act(observation, info)
        truth = _camera_depth(env)  # at the image the servo just read
        if step >= 5:
            errors.append(abs(servo.diagnostics["estimated_depth"] / truth - 1))
            prior_errors.append(abs(desired_depth / truth - 1))
        observation, *_, info = env.step(action)
    assert max(errors) < 0.05 and max(prior_errors) > 0.1


def test_the_photometric_estimate_lags_behind():
    """Raw intensities are linear over a fraction of a pixel: on the same start the
    photometric feature's estimate lags (more than 10 % off after 25 steps), where SMM's
    holds within 5 % (above): the estimate is for smooth features."""
    spec = get_scenario("paper-table2").episodes()[1]
    env = make_env("FreeCamera6DoF-v0", 40, texture="astronaut")
    observation, info = env.reset(
        seed=spec.seed, options=spec.reset_options(env.unwrapped.default_desired_pose)
    )
    servo = photometric(law="adaptive-lm", interaction="mean", current_depth="estimated")
    servo.reset(observation, info)
    for _ in range(25):
        observation, *_, info = env.step(servo.act(observation, info))
    servo.act(observation, info)
    assert abs(servo.diagnostics["estimated_depth"] / _camera_depth(env) - 1) > 0.1


def test_estimated_depth_keeps_z_star_where_the_axes_keep_the_depth():
    """On Planar3DoF the plane stays at Z*: the same episode as with Z*, with or without the
    depth prior (``DepthPrior``, off there), and neither an estimate nor a prior reported."""
    runs = []
    for current_depth, depth_prior in (("desired", False), ("estimated", False), (None, None)):
        spec = get_scenario("paper-table1").episodes()[0]
        env = make_env("Planar3DoF-v0", 30)
        observation, info = env.reset(
            seed=spec.seed, options=spec.reset_options(env.unwrapped.default_desired_pose)
        )
        servo = smm(current_depth=current_depth, depth_prior=depth_prior)  # None: the default
        servo.reset(observation, info)
        actions = [servo.act(observation, info)]
        for _ in range(29):
            observation, *_, info = env.step(actions[-1])
            actions.append(servo.act(observation, info))
        assert not {"estimated_depth", "depth_prior_weight"} & set(servo.diagnostics)
        runs.append(np.array(actions))
    assert np.array_equal(runs[0], runs[1]) and np.array_equal(runs[0], runs[2])


def test_the_estimate_takes_the_twist_the_env_reports():
    """The step info's ``executed_twist`` is the motion the estimate carries the plane by: the
    same episode as the commanded twist where they agree (FreeCamera6DoF), another one when the
    info reports a different motion; a malformed one is named."""
    spec = get_scenario("paper-table2").episodes()[1]
    runs = []
    for report in ("env", "none", "halved"):
        env = make_env("FreeCamera6DoF-v0", 20, texture="coffee")
        observation, info = env.reset(
            seed=spec.seed, options=spec.reset_options(env.unwrapped.default_desired_pose)
        )
        servo = smm(interaction="current", current_depth="estimated")
        servo.reset(observation, info)
        depths = []
        for _ in range(10):
            action = servo.act(observation, info)
            depths.append(servo.diagnostics["estimated_depth"])
            observation, *_, info = env.step(action)
            if report == "none":
                info = {k: v for k, v in info.items() if k != "executed_twist"}
            elif report == "halved":
                info = {**info, "executed_twist": 0.5 * info["executed_twist"]}
        runs.append(depths)
    assert runs[0] == runs[1] and runs[2] != runs[0]
    with pytest.raises(ValueError, match=r"info\['executed_twist'\] must be 6 finite numbers"):
        servo.act(observation, {**info, "executed_twist": [0.0, np.nan]})


def test_estimated_depth_bad_input():
    with pytest.raises(ValueError, match=r"current_depth must be one of .* got 'guess'"):
        smm(current_depth="guess")
    with pytest.raises(ValueError, match="interaction='desired' never uses"):
        photometric(current_depth="estimated")
    with pytest.raises(ValueError, match="prior_weight must be positive, got 0"):
        PlaneDepth(prior_weight=0)
    with pytest.raises(ValueError, match="dt must be a positive step"):
        PlaneDepth().reset(np.zeros(1), np.zeros(1), 2.0, 0.0)
    law = make_law("adaptive-lm", 5.0)
    servo = DirectServo(
        "dct", DCTFeature(32, None), law, Interaction("current", current_depth="estimated")
    )
    env = make_env("FreeCamera6DoF-v0", 5)
    observation, info = env.reset(seed=0)
    with pytest.raises(ValueError, match="needs a feature with one row per pixel"):
        servo.reset(observation, info)

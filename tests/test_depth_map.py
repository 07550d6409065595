"""The desired depth map: every env's reset info holds it, dense interaction matrices take it
per pixel, and on a 3-D scene it predicts the feature's motion better than one constant Z*."""

import gymnasium as gym
import numpy as np
import pytest

import smm_gym
from smm_gym.controllers.direct_servo import DirectServo
from smm_gym.controllers.features.base import dense_interaction, image_gradient
from smm_gym.controllers.features.pgm import PGMFeature
from smm_gym.controllers.registry import make_controller
from smm_gym.envs.free_camera_scene import FreeCamera6DoFSceneEnv
from smm_gym.evaluation.harness import make_env, run_episode
from smm_gym.evaluation.leaderboard import row_label
from smm_gym.evaluation.scenarios import get_scenario
from smm_gym.geometry import look_at, se3_exp


@pytest.mark.parametrize("env_id", smm_gym.ENV_IDS)
def test_every_env_gives_the_desired_depth_map(env_id):
    env = gym.make(env_id, image_size=(40, 48))
    _, info = env.reset(seed=0)
    depth_map = info["desired_depth_map"]
    assert depth_map.shape == (40, 48) and depth_map.dtype == np.float32
    seen = depth_map[depth_map > 0]
    assert seen.size > 0.5 * depth_map.size
    assert seen.min() <= info["desired_depth"] <= seen.max()


def test_a_tilted_plane_view_has_the_analytic_depth_map():
    """The plane z = 0 seen from a look-at pose: each pixel's depth is that of its ray."""
    env = gym.make("smm_gym/FreeCamera6DoF-v0", image_size=(30, 40)).unwrapped
    wTd = look_at(np.array([0.4, -0.3, -1.5]))
    env.reset(seed=0, options={"desired_pose": wTd, "start_pose": wTd})
    depth_map = env.desired_depth_map(wTd)
    c = env.camera
    for u, v in ((0, 0), (39, 29), (20, 15), (5, 25)):
        ray = wTd[:3, :3] @ np.array([(u - c.cx) / c.fx, (v - c.cy) / c.fy, 1.0])
        assert depth_map[v, u] == pytest.approx(-wTd[2, 3] / ray[2], rel=1e-6)


def test_dense_interaction_takes_a_depth_per_pixel():
    camera = gym.make("smm_gym/FreeCamera6DoF-v0", image_size=(20, 30)).unwrapped.camera
    rng = np.random.default_rng(0)
    du, dv = image_gradient(rng.uniform(0, 255, (20, 30)).astype(np.float32))
    mask = np.ones((20, 30), bool)
    constant = dense_interaction(du, dv, camera, 1.5, mask)
    np.testing.assert_allclose(
        dense_interaction(du, dv, camera, np.full((20, 30), 1.5), mask), constant
    )
    depth_map = rng.uniform(0.5, 3.0, (20, 30))
    per_pixel = dense_interaction(du, dv, camera, depth_map, mask)
    scale = (1.5 / depth_map.ravel())[:, None]
    np.testing.assert_allclose(per_pixel[:, :3], constant[:, :3] * scale)  # translation / Z
    np.testing.assert_allclose(per_pixel[:, 3:], constant[:, 3:])  # rotation: no depth
    for bad, message in (
        (np.ones((20, 29)), "must have the image's shape"),
        (np.where(mask, 0.0, 1.0), "positive and finite"),
    ):
        with pytest.raises(ValueError, match=message):
            dense_interaction(du, dv, camera, bad, mask)


def test_the_depth_map_predicts_a_3d_scenes_feature_motion_better_than_one_depth():
    """Central differences of the PGM feature (lambda 4 px) under 1 cm translations along x
    and y, against ``L v`` with the desired depth map and with the constant Z*: the map's
    prediction errs less, summed over both axes on a relief and a clutter."""
    errors = {"map": 0.0, "constant": 0.0}
    for scene in ("clutter-3", "relief-5"):
        env = FreeCamera6DoFSceneEnv(scene=scene)
        obs, info = env.reset(seed=0)
        wTd, image = info["desired_camera_pose"], obs["desired_image"]
        feature = PGMFeature(4.0, None)
        feature.setup(info["camera"])
        depths = {"map": info["desired_depth_map"].astype(float), "constant": info["desired_depth"]}
        for axis in (0, 1):
            twist = np.zeros(6)
            twist[axis] = 0.01
            ahead = feature.compute(env.render_view(wTd @ se3_exp(twist)))
            behind = feature.compute(env.render_view(wTd @ se3_exp(-twist)))
            actual = (ahead - behind) / 2
            for name, depth in depths.items():
                predicted = feature.interaction(image, depth) @ twist
                errors[name] += np.linalg.norm(actual - predicted) / np.linalg.norm(actual)
    assert errors["map"] < 0.9 * errors["constant"], errors


def test_a_servo_on_the_depth_map_runs_and_is_labelled_so():
    policy = make_controller("pgm", depth="map")
    assert policy.reads_depth_map and not make_controller("pgm").reads_depth_map
    env = make_env("smm_gym/FreeCamera6DoF-Scene-v0", 5, scene="relief-2")
    spec = get_scenario("random").episodes(seed=4, count=1)[0]
    record = run_episode(env, policy, spec, scenario="random").to_dict()
    assert record["reads_depth_map"] is True and record["iterations"] == 5
    assert row_label({"controller": "pgm", "privileged": False, "reads_depth_map": True}) == (
        "pgm (depth map)"
    )
    named = make_controller("smm@tuned/depth-map")
    assert named.name == "smm@tuned/depth-map" and named.reads_depth_map
    assert named.law.gain == make_controller("smm@tuned").law.gain  # the tuned setting kept
    plane = make_controller("smm@tuned/depth-plane")
    assert plane.current_depth == "estimated" and not plane.reads_depth_map
    with pytest.raises(ValueError, match="interaction='desired' never uses"):
        make_controller("pgm@tuned/depth-plane")  # its L is the desired image's only


def test_depth_options_that_cannot_work_are_one_line_errors():
    with pytest.raises(ValueError, match=r"depth must be one of \('constant', 'map'\)"):
        make_controller("photometric", depth="plane")
    with pytest.raises(ValueError, match="current_depth='estimated' replaces them"):
        make_controller(
            "photometric", interaction="current", current_depth="estimated", depth="map"
        )
    for name in ("homography", "ibvs", "pbvs", "homography@tuned/depth-map"):
        with pytest.raises(ValueError, match="unexpected keyword argument 'depth'"):
            make_controller(name, **({} if name.endswith("/depth-map") else {"depth": "map"}))
    servo = make_controller("photometric", depth="map")
    assert isinstance(servo, DirectServo)
    env = gym.make("smm_gym/FreeCamera6DoF-v0", image_size=(30, 30))
    obs, info = env.reset(seed=0)
    info.pop("desired_depth_map")  # an env of another suite without one
    with pytest.raises(ValueError, match="needs 'desired_depth_map' in the reset info"):
        servo.reset(obs, info)

"""UR5 envs: kinematics against the DH model, camera geometry, Jacobian, reachability, input."""

import subprocess
import sys

import cv2
import gymnasium as gym
import numpy as np
import pytest

import smm_gym
from smm_gym.envs.ur5_model import dh_forward
from smm_gym.evaluation.scenarios import get_scenario
from smm_gym.geometry import invert_pose, make_pose, se3_exp, se3_log

UR5_IDS = [i for i in smm_gym.ENV_IDS if "/UR5" in i]


@pytest.fixture(scope="module")
def env():
    e = gym.make("smm_gym/UR5Tabletop-v0")
    e.reset(seed=0)
    yield e.unwrapped
    e.close()


def test_forward_kinematics_matches_the_dh_model(env):
    rng = np.random.default_rng(1)
    base = make_pose((0.0, 0.0, env.base_height))
    site = env.model.site("flange").id
    for q in rng.uniform(-np.pi, np.pi, (10, 6)):
        env._kinematics(q)
        flange = np.eye(4)
        flange[:3, :3] = env.data.site_xmat[site].reshape(3, 3)
        flange[:3, 3] = env.data.site_xpos[site]
        np.testing.assert_allclose(flange, base @ dh_forward(q), atol=1e-12)


def test_camera_model_projects_like_mujoco_renders(env):
    """The centre of a small object projects, through the env's Camera and the camera pose,
    onto the centroid of its pixels in MuJoCo's segmentation render."""
    wTc = env._kinematics(env._q_desired)
    _, depth, _ = env._render_at(env._q_desired, with_target=True)
    renderer = env._renderer_for()
    renderer.enable_segmentation_rendering()
    renderer.update_scene(env.data, camera=env._camera_id)
    seg = renderer.render()
    renderer.disable_segmentation_rendering()
    for name in ("can_a", "box_b"):
        ids = seg[..., 0] == env.model.geom(name).id
        v, u = np.nonzero(ids)
        centre = (invert_pose(wTc) @ np.r_[env.data.geom(name).xpos, 1.0])[:3]
        projected = env.camera.project(centre[None])[0]
        assert np.hypot(u.mean() - projected[0], v.mean() - projected[1]) < 2.0  # px
        # metric depth at the object's centre pixel matches the camera-frame geometry
        assert 0.0 < depth[round(projected[1]), round(projected[0])] <= centre[2]


@pytest.mark.parametrize("env_id", UR5_IDS)
def test_culled_render_equals_mujocos_full_render(env_id):
    """Leaving out the geoms outside the view changes no pixel, along a random episode, and
    does leave geoms out (the arm behind the camera)."""
    env = gym.make(env_id)
    arm = env.unwrapped
    env.reset(seed=3)
    renderer = arm._renderer_for()
    rng = np.random.default_rng(3)
    for _ in range(15):
        env.step(rng.uniform(-0.3, 0.3, 6).astype(np.float32))
        culled = arm._render_at(arm._q)[0]
        wTc = arm._kinematics(arm._q)
        renderer.update_scene(arm.data, camera=arm._camera_id)
        full = cv2.cvtColor(renderer.render(), cv2.COLOR_RGB2GRAY)
        np.testing.assert_array_equal(culled, full)
        centres = (arm.data.geom_xpos - wTc[:3, 3]) @ wTc[:3, :3]
        assert arm.camera.spheres_outside_view(centres, arm.model.geom_rbound).sum() >= 5
    env.close()


def test_camera_jacobian_matches_finite_differences(env):
    q = np.array(env._q_desired)
    env._kinematics(q)
    J = env.camera_jacobian()
    h = 1e-6
    for k in range(6):
        dq = np.zeros(6)
        dq[k] = h
        plus, minus = env._kinematics(q + dq), env._kinematics(q - dq)
        fd = se3_log(invert_pose(minus) @ plus) / (2 * h)  # body twist of the camera
        np.testing.assert_allclose(J[:, k], fd, atol=1e-6)


def test_camera_twist_moves_the_camera_as_commanded():
    e = gym.make("smm_gym/UR5Tabletop-v0", terminate_on_success=False)
    _, info = e.reset(seed=3)
    twist = np.array([0.05, -0.03, 0.02, 0.1, -0.05, 0.2])
    _, _, _, _, after = e.step(twist)
    expected = info["camera_pose"] @ se3_exp(twist * 0.04)
    moved = se3_log(invert_pose(expected) @ after["camera_pose"])
    assert np.linalg.norm(moved[:3]) < 2e-4 and np.linalg.norm(moved[3:]) < 2e-3


def test_executed_twist_is_the_cameras_motion_not_the_command():
    """``executed_twist`` is the camera's realised motion, by hand from the poses; a twist the
    joint speed limit scales down is reported scaled."""
    e = gym.make("smm_gym/UR5Tabletop-v0", terminate_on_success=False)
    _, info = e.reset(seed=3)
    twist = np.asarray(info["velocity_limits"], dtype=np.float64)  # every axis at its limit
    _, _, _, _, after = e.step(twist)
    motion = se3_log(invert_pose(info["camera_pose"]) @ after["camera_pose"]) / 0.04
    np.testing.assert_allclose(after["executed_twist"], motion, atol=1e-12)
    assert np.abs(after["joint_velocities"]).max() == pytest.approx(np.pi)  # the speed limit
    assert np.linalg.norm(motion) < 0.9 * np.linalg.norm(twist)


@pytest.mark.parametrize("env_id", UR5_IDS)
def test_every_start_keeps_the_target_visible_and_reachable(env_id):
    e = gym.make(env_id)
    for seed in range(3):
        _, info = e.reset(seed=seed)
        assert info["visible_fraction"] >= 0.6 and info["failure"] is None
        joints = info["joint_positions"]
        assert np.all(np.abs(joints) < 2 * np.pi)
    e.close()


def test_paper_table3_starts_are_valid_in_the_table3_layout():
    """In the scenario's layout every start is reached exactly, collision-free, with over half
    of the target in view; in the default layout the arm cannot reach some of them and says
    which pose."""
    scenario = get_scenario("paper-table3")
    e = gym.make("smm_gym/UR5Tabletop-v0", **scenario.env_kwargs).unwrapped
    assert e.base_height == 1.0
    for spec in scenario.episodes():
        options = spec.reset_options(e.default_desired_pose)
        _, info = e.reset(seed=0, options=options)
        np.testing.assert_allclose(info["camera_pose"], options["start_pose"], atol=1e-6)
        assert info["failure"] is None and info["visible_fraction"] >= 0.5, spec.label
    e.close()
    default = gym.make("smm_gym/UR5Tabletop-v0").unwrapped
    with pytest.raises(ValueError, match="cannot reach the start camera pose"):
        spec = scenario.episodes()[4]
        default.reset(seed=0, options=spec.reset_options(default.default_desired_pose))
    default.close()


@pytest.mark.parametrize(
    "name", ["paper-table3-50", "content-other-objects", "content-table-low-texture"]
)
def test_robustness_scenarios_keep_every_table3_start_valid(name):
    """The image-size and image-content variants of Table 3: six valid starts each, images of
    the scenario's size, and content that differs from the default scene's."""
    scenario = get_scenario(name)
    e = gym.make("smm_gym/UR5Tabletop-v0", **scenario.env_kwargs).unwrapped
    default = gym.make("smm_gym/UR5Tabletop-v0", **get_scenario("paper-table3").env_kwargs)
    for i, spec in enumerate(scenario.episodes()):
        observation, info = e.reset(seed=0, options=spec.reset_options(e.default_desired_pose))
        assert info["failure"] is None and info["visible_fraction"] >= 0.5, spec.label
        size = scenario.env_kwargs.get("image_size", (100, 100))
        assert observation["image"].shape[:2] == tuple(size)
        if i == 0 and size == (100, 100):
            plain, _ = default.reset(seed=0, options=spec.reset_options(e.default_desired_pose))
            difference = np.abs(plain["desired_image"].astype(int) - observation["desired_image"])
            assert (difference > 20).mean() > 0.05  # a twentieth of the pixels, by 20 levels
    e.close()
    default.close()


@pytest.mark.parametrize(
    "joints, message",
    [
        (np.zeros(5), "6 finite joint angles"),
        (np.full(6, np.nan), "6 finite joint angles"),
        (np.array([7.0, 0, 0, 0, 0, 0]), "exceed the joint range"),
        (np.array([2.555, -0.76, 2.164, -2.307, -1.017, 1.125]), "collision"),  # wrist in the table
    ],
)
def test_invalid_joint_configurations(env, joints, message):
    with pytest.raises(ValueError, match=message):
        env.reset(seed=0, options={"start_joints": joints})


def test_unreachable_desired_pose(env):
    with pytest.raises(ValueError, match="cannot reach the desired camera pose"):
        env.reset(seed=0, options={"desired_pose": make_pose((3.0, 0.0, 1.0))})


def test_joint_velocity_mode():
    e = gym.make("smm_gym/UR5Tabletop-v0", action_mode="joint_velocity")
    assert e.action_space.shape == (6,) and e.action_space.high[0] == pytest.approx(np.pi)
    _, info = e.reset(seed=0)
    _, _, _, _, after = e.step(np.array([0.5, 0, 0, 0, 0, 0], np.float32))
    np.testing.assert_allclose(
        after["joint_positions"] - info["joint_positions"], [0.02, 0, 0, 0, 0, 0], atol=1e-7
    )
    with pytest.raises(ValueError, match="action_mode"):
        gym.make("smm_gym/UR5Tabletop-v0", action_mode="torque")


def test_occluder_enters_only_the_current_view():
    clean = gym.make("smm_gym/UR5Tabletop-v0", terminate_on_success=False)
    occluded = gym.make("smm_gym/UR5Tabletop-Occluded-v0", terminate_on_success=False)
    obs_c, _ = clean.reset(seed=4)
    obs_o, _ = occluded.reset(seed=4)
    np.testing.assert_array_equal(obs_c["desired_image"], obs_o["desired_image"])
    for _ in range(60):
        obs_c, *_ = clean.step(np.zeros(6))
        obs_o, *_ = occluded.step(np.zeros(6))
    changed = np.mean(obs_c["image"] != obs_o["image"])
    assert 0.02 < changed < 0.6


def test_missing_rendering_backend_is_explained():
    code = "import gymnasium as gym, smm_gym; gym.make('smm_gym/UR5Tabletop-v0').reset(seed=0)"
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env={"MUJOCO_GL": "no-such-backend", "PATH": "/usr/bin:/bin"},
    )
    assert out.returncode != 0
    assert "MUJOCO_GL" in out.stderr and "egl" in out.stderr


def test_harness_goes_on_after_a_first_start_the_arm_cannot_reach():
    """An invalid first start (the env's first reset raises) is recorded, and the next episode
    on the same env runs (Gymnasium 1.4's passive checker would fail its first step)."""
    from smm_gym.controllers.registry import make_controller
    from smm_gym.evaluation.harness import make_env, run_episode

    env = make_env("UR5Tabletop-v0", 5, image_size=(40, 48))
    specs = get_scenario("paper-table3").episodes()
    first = run_episode(env, make_controller("pbvs"), specs[2])  # start 3: out of reach
    assert first.failure.startswith("invalid_start")
    second = run_episode(env, make_controller("pbvs"), specs[0])
    assert second.failure is None and second.iterations == 5


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"base_height": 2.0}, "base_height must be in \\[0.3, 1.5\\] m .* got 2.0"),
        ({"desired_offset": (0.0, 0.0)}, "desired_offset must be 3 finite coordinates"),
        (
            {"desired_offset": (0.0, 0.0, 0.05)},
            "more than 0.1 m above it, got \\(0.0, 0.0, 0.05\\)",
        ),
        ({"desired_roll_deg": float("nan")}, "desired_roll_deg must be a finite angle"),
        ({"objects": "kitchen"}, "objects must be one of \\('default', 'other'\\)"),
        ({"table_texture": "marble"}, "unknown texture 'marble'"),
    ],
)
def test_bad_layout_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        gym.make("smm_gym/UR5Tabletop-v0", **kwargs)

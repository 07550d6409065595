"""The 3-D scene envs: geometry against projection by hand, depth maps against analytic depth,
the scene generator's split and depth spread, user scene files and their errors."""

import gymnasium as gym
import numpy as np
import pytest

from smm_gym.controllers.registry import make_controller
from smm_gym.envs.free_camera_scene import FreeCamera6DoFSceneEnv
from smm_gym.envs.mujoco_backend import mujoco
from smm_gym.envs.scene_builder import _textures, build_scene, look_at_from
from smm_gym.evaluation.harness import make_env, run_episode
from smm_gym.evaluation.parallax_starts import load as load_parallax_starts
from smm_gym.evaluation.parallax_starts import search
from smm_gym.evaluation.scenarios import get_scenario
from smm_gym.evaluation.splits import split_of_scene
from smm_gym.geometry import invert_pose, make_pose_euler

#: A user's scene: a grey table top at z = 0, a box whose top face is at z = 0.3 m, red
#: marker dots at known points, and the desired camera above, tilted.
MARKERS = ((0.25, 0.2, 0.012), (-0.3, -0.15, 0.012), (0.05, -0.3, 0.1), (-0.05, 0.05, 0.312))
BOX = ((0.0, 0.05, 0.15), (0.15, 0.12, 0.15))  # centre, half-sizes (m)
DESIRED = look_at_from(np.array([0.2, -0.25, 1.2]), (0.0, 0.0, 0.0))


def scene_xml(desired=DESIRED, markers=MARKERS, camera=True, lights=True) -> str:
    xyaxes = " ".join(f"{a:.9f}" for a in (*desired[:3, 0], *(-desired[:3, 1])))
    pos = " ".join(f"{a:.9f}" for a in desired[:3, 3])
    dots = "".join(
        f'<geom name="dot{i}" type="sphere" size="0.012" pos="{x} {y} {z}" rgba="1 0 0 1"/>'
        for i, (x, y, z) in enumerate(markers)
    )
    (bx, by, bz), (hx, hy, hz) = BOX
    return f"""<mujoco model="user_scene">
      <worldbody>
        {'<light directional="true" dir="0 0 -1" diffuse="0.8 0.8 0.8"/>' if lights else ""}
        <geom name="table" type="box" size="1 1 0.01" pos="0 0 -0.01" rgba="0.5 0.5 0.5 1"/>
        <geom name="block" type="box" size="{hx} {hy} {hz}" pos="{bx} {by} {bz}"
              rgba="0.2 0.6 0.3 1"/>
        {dots}
        {f'<camera name="desired" pos="{pos}" xyaxes="{xyaxes}"/>' if camera else ""}
      </worldbody>
    </mujoco>"""


@pytest.fixture
def scene_file(tmp_path):
    def write(name="scene", **kwargs) -> str:
        path = tmp_path / f"{name}.xml"
        path.write_text(scene_xml(**kwargs))
        return str(path)

    return write


def test_a_user_scene_file_sets_the_desired_pose(scene_file):
    env = FreeCamera6DoFSceneEnv(scene=scene_file())
    _, info = env.reset(seed=0)
    np.testing.assert_allclose(info["desired_camera_pose"], DESIRED, atol=1e-6)


def test_marked_points_project_where_mujoco_renders_them(scene_file):
    """Each dot's centre, projected with the env's Camera and the desired pose, lands within
    0.5 px of the centroid of its pixels in MuJoCo's segmentation render."""
    env = FreeCamera6DoFSceneEnv(scene=scene_file(), image_size=(400, 480))
    env.reset(seed=0)
    env._place(DESIRED)
    renderer = mujoco.Renderer(env.model, 400, 480)
    renderer.enable_segmentation_rendering()
    renderer.update_scene(env.data, camera=env._camera_id)
    segmentation = renderer.render()[..., 0]
    renderer.close()
    cTw = invert_pose(DESIRED)
    for i, point in enumerate(MARKERS):
        v, u = np.nonzero(segmentation == env.model.geom(f"dot{i}").id)
        assert len(u) > 20, point
        expected = env.camera.project((cTw @ np.r_[point, 1.0])[None, :3])[0]
        error = np.hypot(u.mean() - expected[0], v.mean() - expected[1])
        assert error < 0.5, (point, error)


def analytic_depth(env, wTc, height):
    """Depth (m along the optical axis) of every pixel's ray to the plane z = ``height``, and
    where the ray meets it (world x, y)."""
    c = env.camera
    u, v = c.pixel_grid
    rays = np.stack([(u - c.cx) / c.fx, (v - c.cy) / c.fy, np.ones_like(u)], -1) @ wTc[:3, :3].T
    t = (height - wTc[2, 3]) / rays[..., 2]
    hit = wTc[:3, 3] + t[..., None] * rays
    return t, hit[..., 0], hit[..., 1]


def test_the_depth_map_matches_the_table_and_a_box_face_to_a_millimetre(scene_file):
    env = FreeCamera6DoFSceneEnv(scene=scene_file(markers=()), image_size=(120, 160))
    _, info = env.reset(seed=0)
    depth = info["desired_depth_map"]
    (bx, by, bz), (hx, hy, hz) = BOX
    top, x, y = analytic_depth(env, DESIRED, bz + hz)  # the block's top face
    on_top = (np.abs(x - bx) < hx - 0.01) & (np.abs(y - by) < hy - 0.01)
    table, x, y = analytic_depth(env, DESIRED, 0.0)
    clear = (np.abs(x - bx) > hx + 0.25) | (np.abs(y - by) > hy + 0.25)
    clear &= (np.abs(x) < 0.95) & (np.abs(y) < 0.95)  # on the table
    assert on_top.sum() > 200 and clear.sum() > 2000
    assert np.abs(depth[on_top] - top[on_top]).max() < 1e-3
    assert np.abs(depth[clear] - table[clear]).max() < 1e-3


def test_rgbd_render_equals_mujocos_separate_colour_and_depth_renders():
    env = FreeCamera6DoFSceneEnv(scene="relief-3", channels=3, observation="rgbd")
    obs, _ = env.reset(seed=2)
    reference = mujoco.Renderer(env.model, 100, 100)
    reference.update_scene(env.data, camera=env._camera_id)  # the current pose, just drawn
    np.testing.assert_array_equal(obs["image"], reference.render())
    reference.enable_depth_rendering()
    np.testing.assert_allclose(obs["depth"][..., 0], reference.render(), atol=1e-5)
    reference.close()


@pytest.mark.parametrize("scene", ["clutter-0", "relief-0", "clutter-7", "relief-1000002"])
def test_depth_spreads_over_thirty_percent_of_the_mean_depth(scene):
    _, info = FreeCamera6DoFSceneEnv(scene=scene).reset(seed=0)
    depth = info["desired_depth_map"]
    seen = depth[depth > 0]
    assert seen.size == depth.size  # no background in a generated scene's desired view
    assert (seen.max() - seen.min()) >= 0.3 * seen.mean()


@pytest.mark.parametrize("seed, side", [(5, "tune"), (1_000_005, "test")])
def test_scene_textures_come_from_the_seeds_split(seed, side):
    textures = _textures(seed, 40, np.random.default_rng(seed))
    assert {split_of_scene(t) for t in textures} == {side}


def test_the_generated_scenes_are_deterministic_and_differ_by_seed():
    def view(scene):
        return FreeCamera6DoFSceneEnv(scene=scene).reset(seed=0)[0]["desired_image"]

    np.testing.assert_array_equal(view("clutter-11"), view("clutter-11"))
    assert np.abs(view("clutter-11").astype(int) - view("clutter-12")).mean() > 10
    kinds = {g.type for g in build_scene("clutter-11").spec.geoms}
    for kind in ("BOX", "CYLINDER", "SPHERE", "MESH"):
        assert getattr(mujoco.mjtGeom, f"mjGEOM_{kind}") in kinds


def test_the_rgbd_observation_holds_the_current_depth():
    env = gym.make("smm_gym/FreeCamera6DoF-Scene-v0", observation="rgbd", scene="relief-4")
    obs, _ = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    obs, *_ = env.step(np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.05], np.float32))
    pose = env.unwrapped.camera_pose
    np.testing.assert_array_equal(obs["depth"][..., 0], env.unwrapped.render_depth(pose))


def test_an_object_enters_the_occluded_view_in_front_of_the_scene():
    env = gym.make(
        "smm_gym/FreeCamera6DoF-Scene-Occluded-v0", observation="rgbd", terminate_on_success=False
    )
    desired_pose = env.unwrapped.default_desired_pose
    obs, _ = env.reset(seed=3, options={"start_pose": desired_pose})
    desired, start = obs["desired_image"], obs["depth"][..., 0]
    for _ in range(60):
        obs, *_ = env.step(np.zeros(6, np.float32))
    clean = env.unwrapped.render_depth(desired_pose)
    np.testing.assert_array_equal(start, clean)  # absent at first
    nearer = obs["depth"][..., 0] < clean - 0.05
    assert 0.2 < nearer.mean() < 0.4  # a real object, nearer than the scene, on a quarter
    assert np.abs(obs["image"].astype(int) - desired)[nearer].mean() > 5
    np.testing.assert_array_equal(obs["desired_image"], desired)


@pytest.mark.parametrize(
    "scene, message",
    [
        ("hills-3", "unknown scene 'hills-3': expected relief-SEED"),
        ("/no/such/scene.xml", "does not exist"),
    ],
)
def test_bad_scene_names_are_one_line_errors(scene, message):
    with pytest.raises((ValueError, FileNotFoundError), match=message) as caught:
        FreeCamera6DoFSceneEnv(scene=scene)
    assert "\n" not in str(caught.value)


def test_bad_scene_files_are_one_line_errors(scene_file, tmp_path):
    broken = tmp_path / "broken.xml"
    broken.write_text("<mujoco><worldbody><geom type='box'/></worldbody>")
    cases = [
        (str(broken), "is not a valid MJCF model"),
        (scene_file("no_camera", camera=False), "has no camera named 'desired'"),
        # looking up at the sky: nothing to see
        (
            scene_file("sky", desired=DESIRED @ make_pose_euler((0, 0, 0), (180, 0, 0))),
            "shows geometry on 0% of its pixels",
        ),
        # the desired camera inside the block
        (
            scene_file("inside", desired=look_at_from(np.array([0.0, 0.05, 0.2]), (0, 0, -1))),
            "is inside or within 0.03 m of an object",
        ),
    ]
    for path, message in cases:
        with pytest.raises(ValueError, match=message) as caught:
            FreeCamera6DoFSceneEnv(scene=path).reset(seed=0)
        assert "\n" not in str(caught.value).strip(), str(caught.value)


def test_the_parallax_starts_hide_a_fifth_and_rebuild_identically():
    stored = load_parallax_starts()
    scene, offsets = next(iter(stored["test"].items()))
    assert search(scene) == offsets  # the generator is deterministic
    env = FreeCamera6DoFSceneEnv(scene=scene)
    _, info = env.reset(seed=0)
    for offset in offsets:
        wTc = info["desired_camera_pose"] @ make_pose_euler(offset[:3], offset[3:])
        assert env.hidden_fraction(wTc) >= 0.2 and env._target(wTc) >= 0.5
    assert env.hidden_fraction(info["desired_camera_pose"]) == 0.0
    assert {split_of_scene(s) for s in stored["test"]} == {"test"}
    assert {split_of_scene(s) for s in stored["tune"]} == {"tune"}


@pytest.mark.parametrize("controller", ["ibvs", "pbvs"])
def test_the_oracles_converge_from_parallax_and_far_shell_starts(controller):
    """On the test split's first parallax set and the largest shells of a relief: every start
    ends precise (the full board runs them on every start of every scene cell)."""
    first_parallax = next(iter(load_parallax_starts()["test"]))
    for scenario, count in (
        (f"test-scene-parallax-{first_parallax}", 4),
        ("test-scene-shells-relief-1000001", 6),
    ):
        spec = get_scenario(scenario)
        episodes = spec.episodes()[-count:]  # the shells' last six: one per radius
        env = make_env("smm_gym/FreeCamera6DoF-Scene-v0", 300, **spec.env_kwargs)
        for episode in episodes:
            record = run_episode(env, make_controller(controller), episode, scenario=scenario)
            assert record.success, (scenario, episode.label, record.final_translation_error)


def test_the_cli_runs_a_users_scene_file_and_reports_a_bad_one(scene_file, tmp_path, capsys):
    from smm_gym.cli import main

    base = ["run", "--env", "FreeCamera6DoF-Scene-v0", "--controller", "pbvs", "--json"]
    args = ["--episodes", "1", "--max-steps", "300"]
    assert main([*base, "--env-arg", f"scene={scene_file()}", *args]) == 0
    assert '"success": true' in capsys.readouterr().out
    no_camera = scene_file("no_camera", camera=False)
    assert main([*base, "--env-arg", f"scene={no_camera}", *args]) == 2
    error = capsys.readouterr().err.strip()
    assert "has no camera named 'desired'" in error and "\n" not in error


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"start_translation_range": (0.1, -0.1, 0.1)}, "start_translation_range must be 3"),
        ({"observation": "depth"}, "observation must be one of"),
        ({"lens_radius": 0}, "lens_radius must be a positive distance"),
    ],
)
def test_bad_env_arguments_are_one_line_errors(kwargs, message):
    with pytest.raises(ValueError, match=message) as caught:
        FreeCamera6DoFSceneEnv(**kwargs)
    assert "\n" not in str(caught.value)

"""One battery over every textured-plane id: the native vector env equals N single envs in a
``SyncVectorEnv`` exactly, step for step, through resets, truncations and failures; it works
under Gymnasium's vector wrappers; bad input fails with a one-line error."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode

import smm_gym

PLANE_IDS = [i for i in smm_gym.ENV_IDS if "UR5" not in i and "Scene" not in i]
SMALL = {"image_size": (40, 48), "max_episode_steps": 12}


def pair(env_id, num_envs=3, autoreset_mode=AutoresetMode.NEXT_STEP, **kwargs):
    native = gym.make_vec(
        env_id, num_envs, vectorization_mode="vector_entry_point",
        autoreset_mode=autoreset_mode, **SMALL, **kwargs,
    )  # fmt: skip
    sync = gym.make_vec(
        env_id, num_envs, vectorization_mode="sync",
        vector_kwargs={"autoreset_mode": autoreset_mode}, **SMALL, **kwargs,
    )  # fmt: skip
    return native, sync


def first_difference(a, b, path="") -> str | None:
    """Where two results first differ (for the failure message), or None."""
    if isinstance(a, dict):
        for key in sorted(set(a) | set(b), key=str):
            if key not in a or key not in b:
                return f"{path}/{key}: only in one"
            found = first_difference(a[key], b[key], f"{path}/{key}")
            if found:
                return found
        return None
    if isinstance(a, tuple | list):
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            found = first_difference(x, y, f"{path}[{i}]")
            if found:
                return found
        return None
    if not data_equivalence(a, b, exact=True):
        if isinstance(a, np.ndarray) and a.dtype != object and a.shape == np.shape(b):
            where = np.argwhere(a != b)
            return f"{path}: {len(where)} entries differ, first at {where[0].tolist()}"
        return f"{path}: {a!r} != {b!r}"
    return None


def without_zoo_patch(result):
    """A sync step's result without ``info["TimeLimit.truncated"]``: importing rl_zoo3 (as the
    zoo tests do) replaces Gymnasium's ``TimeLimit`` by one that adds it at the time limit."""
    *head, infos = result
    for store in (infos, infos.get("final_info", {})):
        store.pop("TimeLimit.truncated", None)
        store.pop("_TimeLimit.truncated", None)
    return (*head, infos)


def actions(space, rng, steps):
    """Small twists, some beyond the limits (clipped), some large enough to lose the target."""
    low, high = space.low, space.high
    out = rng.uniform(low, high, (steps, *low.shape)) * 0.3
    out[::5] *= 6.0  # beyond the limits: clipped and flagged
    return out


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
@pytest.mark.parametrize("env_id", PLANE_IDS)
def test_native_vector_env_equals_sync_vector_env(env_id, mode):
    native, sync = pair(env_id, autoreset_mode=mode)
    assert native.observation_space == sync.observation_space
    assert native.action_space == sync.action_space
    assert native.metadata["autoreset_mode"] == mode
    first = native.reset(seed=11)
    assert data_equivalence(first, sync.reset(seed=11), exact=True)
    assert native.observation_space.contains(first[0])
    rng = np.random.default_rng(3)
    ended = 0
    for action in actions(native.action_space, rng, 40):
        a, b = native.step(action), without_zoo_patch(sync.step(action))
        assert data_equivalence(a, b, exact=True), first_difference(a, b)
        assert native.observation_space.contains(a[0])
        ended += int(np.sum(a[2] | a[3]))
    assert ended >= 3  # episodes ended (time limit 12, failures) and restarted
    native.close()
    sync.close()


@pytest.mark.parametrize("env_id", PLANE_IDS[:2])
def test_per_env_seeds_options_and_reset_mask(env_id):
    native, sync = pair(env_id, num_envs=2)
    desired = sync.envs[0].unwrapped.default_desired_pose
    start = desired.copy()
    start[:2, 3] += (0.05, -0.03)
    options = [{"start_pose": start}, None]
    a = native.reset(seed=[5, 9], options=options)
    # a SyncVectorEnv passes one options dict to every env: compare env by env
    single = [gym.make(env_id, **SMALL) for _ in range(2)]
    obs0, _ = single[0].reset(seed=5, options={"start_pose": start})
    obs1, _ = single[1].reset(seed=9)
    np.testing.assert_array_equal(a[0]["image"][0], obs0["image"])
    np.testing.assert_array_equal(a[0]["image"][1], obs1["image"])
    np.testing.assert_array_equal(a[1]["camera_pose"][0], start)
    mask = np.array([False, True])
    masked = native.reset(seed=[None, 9], options={"reset_mask": mask})
    assert masked[1]["_camera_pose"].tolist() == [False, True]
    np.testing.assert_array_equal(masked[0]["image"][0], obs0["image"])  # env 0 untouched
    np.testing.assert_array_equal(masked[0]["image"][1], obs1["image"])


def test_vector_wrappers_and_env_methods():
    native, _ = pair(PLANE_IDS[0], num_envs=4)
    env = gym.wrappers.vector.RecordEpisodeStatistics(native)
    env.reset(seed=0)
    returns = []
    for _ in range(30):
        _, _, _, _, info = env.step(env.action_space.sample() * 0.1)
        if "episode" in info:
            returns.extend(info["episode"]["r"][info["_episode"]].tolist())
    assert returns  # episodes of 12 steps ended and were recorded
    native.call("set_start_scale", 0.5)
    assert native.get_attr("start_scale") == (0.5,) * 4


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"num_envs": 0}, "num_envs must be a positive integer, got 0"),
        ({"num_envs": 2, "autoreset_mode": "Sometimes"}, "unknown autoreset_mode 'Sometimes'"),
    ],
)
def test_bad_construction_fails_with_a_one_line_error(kwargs, message):
    num_envs = kwargs.pop("num_envs")
    with pytest.raises(ValueError, match=message):
        gym.make_vec(PLANE_IDS[0], num_envs, vectorization_mode="vector_entry_point", **kwargs)


def test_bad_reset_and_step_input_fails_with_a_one_line_error():
    native, _ = pair(PLANE_IDS[0], num_envs=3)
    with pytest.raises(ValueError, match=r"list of 3 dicts \(one per env\), got 2"):
        native.reset(seed=0, options=[{}, {}])
    with pytest.raises(ValueError, match=r"options\[1\] must be a dict or None, got 7"):
        native.reset(seed=0, options=[{}, 7, None])
    with pytest.raises(ValueError, match="3 seeds"):
        native.reset(seed=[1, 2])
    with pytest.raises(ValueError, match="reset_mask"):
        native.reset(options={"reset_mask": np.zeros(3, bool)})
    native.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions must have shape \(3, 3\)"):
        native.step(np.zeros((2, 3)))
    bad = np.zeros((3, 3))
    bad[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"actions\[2\] must be finite"):
        native.step(bad)


def test_an_arm_id_refuses_the_vector_mode_by_name():
    with pytest.raises(gym.error.Error, match=r"UR5Tabletop-v0.*vector entry point"):
        gym.make_vec("smm_gym/UR5Tabletop-v0", 2, vectorization_mode="vector_entry_point")


@pytest.mark.parametrize(
    "kwargs",
    [{"channels": 3}, {"pixel_model": "bilinear"}, {"pixel_model": "mipmap"}],
    ids=["rgb", "bilinear", "mipmap"],
)
def test_colour_and_other_pixel_models_equal_sync_too(kwargs):
    native, sync = pair("smm_gym/FreeCamera6DoF-v0", render_mode="rgb_array", **kwargs)
    assert data_equivalence(native.reset(seed=2), sync.reset(seed=2), exact=True)
    rng = np.random.default_rng(8)
    for action in actions(native.action_space, rng, 15):
        a, b = native.step(action), without_zoo_patch(sync.step(action))
        assert data_equivalence(a, b, exact=True), first_difference(a, b)
    frames = native.render()
    assert len(frames) == 3
    for frame, expected in zip(frames, sync.render(), strict=True):
        np.testing.assert_array_equal(frame, expected)

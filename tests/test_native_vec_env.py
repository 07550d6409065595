"""The SB3 adapter over the native vector env sees what SB3's ``DummyVecEnv`` over
``make_training_env`` sees: the same observations, rewards, dones, terminal observations and
time-limit flags, step for step; curricula reach the envs through ``env_method``."""

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.env_util import make_vec_env

from smm_gym.baselines.native_vec_env import NativeVecEnv
from smm_gym.baselines.wrappers import make_training_env

KWARGS = {"image_size": (40, 48), "max_episode_steps": 9}


@pytest.mark.parametrize("env_id", ["smm_gym/Planar3DoF-v0", "smm_gym/FreeCamera6DoF-Noisy-v0"])
def test_native_vec_env_equals_dummy_vec_env(env_id):
    dummy = make_vec_env(
        make_training_env,
        n_envs=3,
        seed=4,
        env_kwargs={"env_id": env_id, "size": (24, 24), **KWARGS},
    )
    native = NativeVecEnv(env_id, 3, size=(24, 24), **KWARGS)
    native.seed(4)
    assert native.observation_space == dummy.observation_space
    assert native.action_space == dummy.action_space
    np.testing.assert_array_equal(native.reset(), dummy.reset())
    rng = np.random.default_rng(0)
    dones = 0
    for _ in range(30):
        action = rng.uniform(-1, 1, (3, *native.action_space.shape)).astype(np.float32)
        a, b = native.step(action), dummy.step(action)
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[1], b[1])
        np.testing.assert_array_equal(a[2], b[2])
        for ia, ib in zip(a[3], b[3], strict=True):
            assert ia["TimeLimit.truncated"] == ib["TimeLimit.truncated"]
            assert ia["translation_error"] == ib["translation_error"]
            if "terminal_observation" in ib:
                np.testing.assert_array_equal(
                    ia["terminal_observation"], ib["terminal_observation"]
                )
        dones += int(a[2].sum())
    assert dones >= 3
    native.env_method("set_start_scale", 0.25)
    assert native.get_attr("start_scale") == [0.25] * 3

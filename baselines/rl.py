"""RL from images only: PPO or SAC on ``ServoImages`` with a start-range curriculum.

The agent sees the current, desired and difference images (``ServoImages``, the recipe's image
size) and acts in [-1, 1] (rescaled to the training env's velocity limits, which the recipe may
set below the env's defaults: a finer action for the same exploration noise); the env pays the
default progress reward. ``StartCurriculum`` widens the start range as held-out success (within 1 cm
and 1 deg) passes the recipe's threshold. Saves ``model.zip``, ``model.json`` (recipe, seed,
steps, wall time, curriculum history, versions) and ``learning_curve.png`` in ``out_dir``.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from smm_gym.baselines.common import (
    algo_kwargs,
    learning_curve,
    load_recipe,
    policy_class,
    training_env_kwargs,
    versions,
    write_json,
)
from smm_gym.baselines.curriculum import StartCurriculum
from smm_gym.baselines.scenes import EVAL_SEED, eval_scenes, scene_metadata, training_scenes
from smm_gym.baselines.wrappers import make_training_env
from smm_gym.evaluation.harness import full_env_id


def normalize_rewards(venv, recipe: dict[str, Any]):
    """Training envs with rewards scaled by a running estimate of the return's spread (the
    recipe's ``normalize_reward``): failures cost a few hundred, steps near the goal a few
    units, and unscaled returns blew up the value loss (and, through the shared CNN, the
    policy). Observations stay images, transposed to channels-first below ``VecNormalize``:
    off-policy replay buffers store VecNormalize's original observations, which must have the
    policy's layout. Evaluation envs are never normalised."""
    from stable_baselines3.common.vec_env import VecNormalize, VecTransposeImage

    if not recipe.get("normalize_reward", False):
        return venv
    return VecNormalize(
        VecTransposeImage(venv), norm_obs=False, norm_reward=True, gamma=recipe.get("gamma", 0.99)
    )


def make_vec(
    env_id: str,
    recipe: dict[str, Any],
    n_envs: int,
    seed: int,
    subprocess: bool,
    scenes: tuple[str | None, ...] = (None,),
):
    """``n_envs`` training envs: one native vector env (``NativeVecEnv``, the envs stepped as
    one batch) where the id has one, the recipe's ``vec_env`` is ``"native"`` (the default)
    and the envs share one scene, else a DummyVecEnv; SubprocVecEnv workers that build their
    own envs with ``subprocess``. All three give the same observations and rewards. Over
    several ``scenes``, env ``i`` samples its episodes' scenes from ``scenes[i::n_envs]``."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import VecMonitor

    from smm_gym.baselines.native_vec_env import NativeVecEnv

    scenes = tuple(dict.fromkeys(scenes))  # distinct, in order
    choice = recipe.get("vec_env", "native")
    if choice not in ("native", "dummy"):
        raise ValueError(f"recipe vec_env must be 'native' or 'dummy', got {choice!r}")
    native = gym.spec(env_id).vector_entry_point is not None and choice == "native"
    if native and not subprocess and tuple(scenes) == (None,):
        kwargs = training_env_kwargs(recipe)
        venv = NativeVecEnv(env_id, n_envs, **kwargs)
        venv.seed(seed)
        return VecMonitor(venv)  # episode returns for SB3's logs, as make_vec_env's Monitor
    return vec_over_scenes(
        make_training_env,
        n_envs,
        seed,
        scenes,
        subprocess,
        env_id=env_id,
        **training_env_kwargs(recipe),
    )


def vec_over_scenes(
    make, n_envs: int, seed: int, scenes: tuple[str | None, ...], subprocess: bool, **kwargs
):
    """SB3's ``make_vec_env(make, n_envs, seed, env_kwargs=kwargs)`` (env ``i`` first reset
    with ``seed + i``, wrapped in a ``Monitor``), env ``i`` given ``scenes=scenes[i::n_envs]``
    (all of them round-robin when there are fewer scenes than envs)."""
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    def thunk(i: int):
        share = tuple(scenes[i::n_envs]) or (scenes[i % len(scenes)],)

        def build():
            env = make(**kwargs, scenes=share)
            env.action_space.seed(seed + i)
            return Monitor(env)

        return build

    if subprocess and n_envs > 1:
        venv = SubprocVecEnv([thunk(i) for i in range(n_envs)], start_method="spawn")
    else:
        venv = DummyVecEnv([thunk(i) for i in range(n_envs)])
    venv.seed(seed)  # the first reset of env i with seed + i, as make_vec_env
    return venv


def train_rl(
    algo: str,
    env_id: str,
    timesteps: int,
    seed: int = 0,
    n_envs: int | None = None,
    out_dir: str | Path = "runs",
    progress_bar: bool = True,
    subprocess: bool = False,
    overrides: dict[str, Any] | None = None,
) -> Path:
    """Train and save; returns the path of ``model.zip``."""
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.vec_env import VecTransposeImage

    env_id = full_env_id(env_id)
    recipe = {**load_recipe(algo, env_id), **(overrides or {})}
    n_envs = int(n_envs or recipe["n_envs"])
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    scenes = training_scenes(recipe, seed)
    venv = normalize_rewards(make_vec(env_id, recipe, n_envs, seed, subprocess, scenes), recipe)
    curve = eval_scenes(recipe, seed, int(recipe["eval_episodes"]))
    eval_env = VecTransposeImage(make_vec(env_id, recipe, 1, EVAL_SEED + seed, False, curve))
    model = new_model({"ppo": PPO, "sac": SAC}[algo], recipe, venv, seed, out)
    return learn_and_save(
        model,
        venv,
        eval_env,
        recipe,
        timesteps,
        out,
        {
            "algo": algo,
            "env": env_id,
            "seed": seed,
            "n_envs": n_envs,
            "velocity_limits": velocity_limits(eval_env),
            **scene_metadata(scenes, curve),
        },
        f"{algo.upper()} on {env_id}",
        progress_bar,
    )


def velocity_limits(eval_env) -> list[float]:
    """What an action of 1 meant in training: the training env's velocity limits (the recipe
    may lower the env's), for ``model.json``."""
    return eval_env.get_attr("unwrapped")[0].action_space.high.tolist()


def new_model(cls, recipe: dict[str, Any], venv, seed: int, out: Path):
    """An SB3 model of ``cls`` on the recipe's policy and arguments, logging to TensorBoard."""
    return cls(
        policy_class(recipe["policy"]),
        venv,
        seed=seed,
        verbose=0,
        device="cpu",
        tensorboard_log=str(out / "tensorboard"),
        **algo_kwargs(recipe),
    )


def learn_and_save(
    model,
    venv,
    eval_env,
    recipe: dict[str, Any],
    timesteps: int,
    out: Path,
    metadata: dict[str, Any],
    title: str,
    progress_bar: bool,
    before: list[dict[str, Any]] | None = None,
) -> Path:
    """Learn under the recipe's start-range curriculum, then save ``model.zip``,
    ``model.json`` (``metadata`` plus steps, wall time, recipe, curriculum history, versions)
    and ``learning_curve.png``; the path of ``model.zip``. ``before``: the learning curve of
    an earlier stage of the same model (a DAgger student's rounds), which this run's steps and
    wall time continue."""
    curriculum = StartCurriculum(
        eval_env,
        eval_freq=recipe["eval_freq"],
        n_eval_episodes=recipe["eval_episodes"],
        best_path=out / "best.zip" if recipe.get("keep_best") else None,
        **recipe.get("curriculum", {"scales": (1.0,)}),
    )
    start = time.perf_counter()
    model.learn(total_timesteps=timesteps, callback=curriculum, progress_bar=progress_bar)
    wall = time.perf_counter() - start
    if curriculum.best is not None:  # the recipe's keep_best: the final model kept beside it
        model.save(out / "final.zip")
        (out / "best.zip").replace(out / "model.zip")
        metadata = {**metadata, "checkpoint": curriculum.best}
    else:
        model.save(out / "model.zip")
    venv.close()
    eval_env.close()
    before = before or []
    steps0, wall0 = (before[-1]["timesteps"], before[-1]["wall_s"]) if before else (0, 0.0)
    history = before + [
        {**h, "timesteps": steps0 + h["timesteps"], "wall_s": round(wall0 + h["wall_s"], 1)}
        for h in curriculum.history
    ]
    write_json(
        out / "model.json",
        {
            **metadata,
            "timesteps": steps0 + timesteps,
            "wall_time_s": round(wall0 + wall, 1),
            "env_steps_per_s": round((steps0 + timesteps) / (wall0 + wall), 1),
            "recipe": recipe,
            "curriculum": history,
            "versions": versions(),
        },
    )
    if history:
        learning_curve(history, out / "learning_curve.png", title)
    return out / "model.zip"

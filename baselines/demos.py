"""Demonstrations of any controller as a Minari dataset (Farama's format for offline RL).

``smm-gym demos --controller C --env ID --split tune --episodes N`` runs ``C`` through the
harness (``run_episode``: its loop, time limit and stop rule) on ``N`` episodes of the split:
episode ``i`` on a scene drawn from the split (``Split.sample_scenes``, seeded) from the
split's start seed ``i``. Each step is recorded as it passes through the env:
observations (``Dict(image, desired_image)``, uint8, stored losslessly), actions (the env's
twists, m/s and rad/s), rewards, terminations, truncations (the last step of an episode the
harness stopped early counts as truncated) and the numeric infos of ``INFO_KEYS``. The
dataset's metadata holds, under ``smm_gym``, the controller and its fingerprint, the suite
version and source digest, the split, and each episode's scene and start seed.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm.auto import tqdm

import smm_gym
from smm_gym.controllers.registry import controller_fingerprint, make_controller
from smm_gym.evaluation.fingerprint import source_digest
from smm_gym.evaluation.harness import full_env_id, make_env, run_episode
from smm_gym.evaluation.scenarios import EpisodeSpec
from smm_gym.evaluation.splits import get_split

#: The info entries every servo env reports at reset and at each step, recorded per step.
INFO_KEYS = ("pose_error", "translation_error", "rotation_error", "visible_fraction", "is_success")
#: Steps of a demonstration episode at most.
MAX_STEPS = 400


class EpisodeRecorder(gym.Wrapper):
    """Keeps what passes through ``reset`` and ``step`` as one Minari ``EpisodeBuffer``."""

    def reset(self, **kwargs: Any):
        observation, info = self.env.reset(**kwargs)
        self.observations = {k: [v] for k, v in observation.items()}
        self.infos = {k: [np.asarray(info[k])] for k in INFO_KEYS}
        self.actions, self.rewards, self.terminations, self.truncations = [], [], [], []
        return observation, info

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        for k, v in observation.items():
            self.observations[k].append(v)
        for k in INFO_KEYS:
            self.infos[k].append(np.asarray(info[k]))
        self.actions.append(np.asarray(action, dtype=np.float32))
        self.rewards.append(float(reward))
        self.terminations.append(bool(terminated))
        self.truncations.append(bool(truncated))
        return observation, reward, terminated, truncated, info

    def buffer(self, episode: int, seed: int):
        """The recorded episode; ``None`` if it took no step (a start the env refused)."""
        from minari.data_collector import EpisodeBuffer

        if not self.actions:
            return None
        truncations = list(self.truncations)
        truncations[-1] = truncations[-1] or not self.terminations[-1]  # the harness stopped it
        return EpisodeBuffer(
            id=episode,
            seed=seed,
            observations={k: np.stack(v) for k, v in self.observations.items()},
            actions=np.stack(self.actions),
            rewards=self.rewards,
            terminations=self.terminations,
            truncations=truncations,
            infos={k: np.stack(v) for k, v in self.infos.items()},
        )


def import_minari():
    """The ``minari`` module, or a one-line error naming the extra that installs it."""
    try:
        import minari
    except ImportError as exc:
        raise ValueError(
            f"Minari datasets need the offline extra (pip install 'smm-gym[offline]'): {exc}"
        ) from None
    return minari


def dataset_id(controller: str, env_id: str, split: str) -> str:
    """The default id: ``smm_gym/<env>/<controller>-<split>-v0`` (Minari's syntax)."""
    env = full_env_id(env_id).split("/")[1].split("-v")[0].lower()
    name = "".join(c if c.isalnum() or c == "-" else "-" for c in controller.lower())
    return f"smm_gym/{env}/{name}-{split}-v0"


def record_demos(
    controller: str,
    env_id: str,
    split: str = "tune",
    episodes: int = 10,
    *,
    name: str | None = None,
    directory: str | Path | None = None,
    seed: int = 0,
    progress_bar: bool = True,
):
    """Record ``episodes`` of ``controller`` on ``env_id`` over the split's scenes and starts
    as the Minari dataset ``name`` (default ``dataset_id``) under ``directory`` (Minari's
    ``MINARI_DATASETS_PATH``, else its default root); the ``MinariDataset``."""
    minari = import_minari()

    if not (isinstance(episodes, int) and episodes >= 1):
        raise ValueError(f"episodes must be a whole number >= 1, got {episodes!r}")
    chosen = get_split(split)
    env_id = full_env_id(env_id)
    name = name or dataset_id(controller, env_id, split)
    if directory is not None:
        os.environ["MINARI_DATASETS_PATH"] = str(Path(directory).resolve())
    if name in minari.list_local_datasets():
        raise ValueError(f"a Minari dataset {name!r} exists already: choose another name")
    policy = make_controller(controller)
    scenes = chosen.sample_scenes(np.random.default_rng([seed, 4243]), episodes)
    buffers, kept = [], []
    for i, scene in enumerate(
        tqdm(scenes, desc=f"demos of {controller}", disable=not progress_bar)
    ):
        recorder = EpisodeRecorder(make_env(env_id, MAX_STEPS, texture=scene))
        start = chosen.start_seed(i)
        run_episode(recorder, policy, EpisodeSpec(start), record_trajectory=False)
        buffer = recorder.buffer(len(buffers), start)
        if buffer is not None:
            buffers.append(buffer)
            kept.append({"scene": scene, "start_seed": start})
    if not buffers:
        raise ValueError(f"{controller} took no step on any of the {episodes} starts")
    dataset = minari.create_dataset_from_buffers(
        name,
        buffers,
        env=env_id,
        algorithm_name=controller,
        author="smm-gym",
        author_email="https://github.com/smm-gym",
        code_permalink="https://github.com/smm-gym/smm-gym",
        eval_env=env_id,
        description=f"{controller} on {env_id}, {len(buffers)} episodes of the {split} split",
        jpeg_encoding=False,  # exact images: a learner must see what the controller saw
    )
    dataset.storage.update_metadata(
        {
            "smm_gym": {
                "controller": controller,
                "controller_fingerprint": controller_fingerprint(controller),
                "suite": smm_gym.__version__,
                "source_digest": source_digest(),
                "split": split,
                "episodes": kept,
            }
        }
    )
    return dataset

"""A student image policy taught by a classical controller with DAgger (Ross et al. 2011).

Round 0 lets the teacher (the recipe's, ``smm@lm-mean``) drive and records its actions (behaviour
cloning); every later round lets the student drive, with the teacher labelling each state the
student visits with the action it would have taken. The teacher must be memoryless (its action
a function of the images and the iteration: ``make_teacher`` refuses an adaptive law or a
schedule, whose labels would answer steps the teacher never took). The student is the policy of an
SB3 ``PPO`` object (``CnnPolicy`` on ``ServoImages``, the recipe's image size), fitted by
mean-squared error of its mean action to the teacher's action normalised by the velocity
limits, over the aggregated data; it saves, loads and fine-tunes like any SB3 model. The
teacher sees the env's full observation; the student only images. Success on the training
evaluation starts (within 1 cm and 1 deg, deterministic student; the env's own sampler from
``EVAL_SEED``, never the leaderboard's starts) after each round is the learning curve; the
recipe's ``keep_best`` keeps the weights of the last round with the best of them
(``kept_round``, counted from 0, in the metadata). Written over SB3's objects: the
``imitation`` package pins stable-baselines3 2.2 and gymnasium 0.29.
"""

from __future__ import annotations

import copy
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from smm_gym.baselines.common import (
    algo_kwargs,
    env_kwargs,
    learning_curve,
    load_recipe,
    policy_class,
    save_checkpoint,
    training_env_kwargs,
    versions,
    write_json,
)
from smm_gym.baselines.scenes import (
    EVAL_SEED,
    eval_scenes,
    scene_metadata,
    training_scenes,
    training_seed,
)
from smm_gym.baselines.wrappers import make_training_env, scene_env, servo_images
from smm_gym.evaluation.harness import full_env_id

#: info keys a privileged teacher may read (the oracles of smm_gym.controllers).
PRIVILEGED_KEYS = ("camera_pose", "desired_camera_pose", "pose_error", "landmarks")


def make_teacher(name: str, info: dict[str, Any]):
    """The teacher controller ``name``, checked against the env's reset ``info``."""
    from smm_gym.controllers.registry import make_controller

    teacher = make_controller(name)
    if getattr(teacher, "privileged", False):
        missing = [k for k in PRIVILEGED_KEYS if k not in info]
        if missing:
            raise ValueError(
                f"teacher {name!r} reads privileged state this env does not provide "
                f"(missing info keys {missing}); use an image-based teacher such as 'smm@lm-mean'"
            )
    if not getattr(teacher, "memoryless", True):
        raise ValueError(
            f"teacher {name!r} remembers its own steps (an adaptive law or a schedule): its "
            "label for a state the student drove to would answer steps it never took (an undo "
            "of one); use a memoryless reading such as 'smm@lm-mean' or 'smm@lm'"
        )
    return teacher


class Student:
    """An SB3 PPO policy fitted to teacher actions (mean-squared error on the mean action)."""

    def __init__(self, env_id: str, recipe: dict[str, Any], seed: int, learning_rate: float):
        import torch
        from stable_baselines3 import PPO
        from stable_baselines3.common.env_util import make_vec_env

        venv = make_vec_env(  # spaces only (PPO's n_envs: no batch-size warning)
            make_training_env,
            n_envs=int(recipe.get("n_envs", 1)),
            seed=seed,
            env_kwargs={
                "env_id": env_id,
                "scenes": training_scenes(recipe, seed)[:1],
                **training_env_kwargs(recipe),
            },
        )
        self.model = PPO(
            policy_class(recipe["policy"]),
            venv,
            seed=seed,
            device="cpu",
            verbose=0,
            **algo_kwargs(recipe),
        )
        self.size = tuple(recipe["image_size"])
        self.optimizer = torch.optim.Adam(self.model.policy.parameters(), lr=learning_rate)
        self._torch = torch

    def load_weights(self, run: Path, env_id: str) -> dict[str, Any]:
        """Start from the student saved in ``run`` (a ``bc`` or ``dagger`` run of ``env_id``
        with this network); what it was, for the metadata."""
        from stable_baselines3 import PPO

        if not (run / "model.zip").is_file() or not (run / "model.json").is_file():
            raise FileNotFoundError(
                f"no saved student in {str(run)!r}: expected model.zip and model.json"
            )
        saved = json.loads((run / "model.json").read_text())
        if saved.get("algo") not in ("bc", "dagger") or saved.get("env") != env_id:
            raise ValueError(
                f"{str(run)!r} holds {saved.get('algo')!r} on {saved.get('env')!r}: expected a "
                f"bc or dagger student on {env_id!r}"
            )
        weights = PPO.load(run / "model.zip", device="cpu").policy.state_dict()
        try:
            self.model.policy.load_state_dict(weights)
        except RuntimeError as exc:
            first = str(exc).splitlines()[1].strip() if "\n" in str(exc) else str(exc)
            raise ValueError(
                f"the student in {str(run)!r} has another network than the recipe's "
                f"(policy, image_size): {first}"
            ) from None
        return {"run": str(run), "algo": saved["algo"], "dataset": saved.get("dataset")}

    def image(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """The student's input: ServoImages at its size, channel-first."""
        return np.ascontiguousarray(servo_images(observation, self.size).transpose(2, 0, 1))

    def _mean(self, images: np.ndarray):
        obs = self._torch.as_tensor(images, device="cpu").float()
        return self.model.policy.get_distribution(obs).distribution.mean

    def act(self, image: np.ndarray) -> np.ndarray:
        with self._torch.no_grad():
            return np.clip(self._mean(image[None]).numpy()[0], -1.0, 1.0)

    def fit(self, images: np.ndarray, actions: np.ndarray, epochs: int, rng) -> float:
        """Epochs of minibatch MSE over the data; the last epoch's mean loss."""
        torch = self._torch
        targets = torch.as_tensor(actions, dtype=torch.float32)
        self.model.policy.set_training_mode(True)
        losses: list[float] = []
        for _ in range(epochs):
            losses = []
            for batch in np.array_split(rng.permutation(len(images)), max(len(images) // 256, 1)):
                loss = torch.nn.functional.mse_loss(self._mean(images[batch]), targets[batch])
                self.optimizer.zero_grad()
                loss.backward()
                self.optimizer.step()
                losses.append(float(loss.detach()))
        self.model.policy.set_training_mode(False)
        return float(np.mean(losses))


def rollout(env, teacher_name, student, steps, drive_with_teacher, rng, seed):
    """``steps`` labelled states: (student images, normalised teacher actions), and how the
    episodes ended (within 1 cm and 1 deg or not)."""
    images, labels, finals = [], [], []
    observation, info = env.reset(seed=seed)
    teacher = make_teacher(teacher_name, info)
    teacher.reset(observation, info)
    limits = np.asarray(info["velocity_limits"], dtype=np.float64)
    while len(images) < steps:
        image = student.image(observation)
        label = np.clip(np.asarray(teacher.act(observation, info)) / limits, -1.0, 1.0)
        images.append(image)
        labels.append(label)
        action = label if drive_with_teacher else student.act(image)
        observation, _, terminated, truncated, info = env.step(action * limits)
        if terminated or truncated:
            finals.append(
                info["failure"] is None
                and info["translation_error"] < 0.01
                and info["rotation_error"] < 1.0
            )
            observation, info = env.reset(seed=training_seed(rng))
            teacher.reset(observation, info)
    return np.stack(images), np.stack(labels).astype(np.float32), finals


def held_out_success(env_id, recipe, teacher_name, student, episodes, seed) -> float:
    """The student's rate within 1 cm and 1 deg over ``episodes`` tune-split starts (seeds from
    ``EVAL_SEED``), on the recipe's learning-curve scenes."""
    env = scene_env(env_id, eval_scenes(recipe, seed, episodes), **_teacher_env_kwargs(recipe))
    finals = []
    for k in range(episodes):
        observation, info = env.reset(seed=EVAL_SEED + seed * 1000 + k)
        limits = info["velocity_limits"]
        while True:
            action = student.act(student.image(observation)) * limits
            observation, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                finals.append(
                    info["failure"] is None
                    and info["translation_error"] < 0.01
                    and info["rotation_error"] < 1.0
                )
                break
    return float(np.mean(finals))


def _teacher_env_kwargs(recipe: dict[str, Any]) -> dict[str, Any]:
    """The env at its own image size (the teacher's), with the recipe's start ranges."""
    kwargs = env_kwargs(recipe)
    kwargs.pop("image_size")
    return kwargs


def train_dagger(
    env_id: str,
    timesteps: int,
    seed: int = 0,
    out_dir: str | Path = "runs",
    teacher: str | None = None,
    progress_bar: bool = True,
    overrides: dict[str, Any] | None = None,
    from_student: str | Path | None = None,
    init_student: str | Path | None = None,
    **_: Any,
) -> Path:
    """Train a student for ``timesteps`` labelled states over the recipe's rounds, then the
    recipe's PPO fine-tuning if any; returns the path of ``model.zip``. ``from_student``: a
    run directory whose saved student (and DAgger learning curve) the fine-tuning starts from,
    the rounds skipped. ``init_student``: a run directory of a ``bc`` (or ``dagger``) student
    whose weights the rounds start from."""
    from tqdm import tqdm

    env_id = full_env_id(env_id)
    recipe = {**load_recipe("dagger", env_id), **(overrides or {})}
    teacher = teacher or recipe["teacher"]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if from_student is not None:
        return _finetune_saved(Path(from_student), env_id, recipe, seed, out, progress_bar)
    rng = np.random.default_rng(seed)
    student = Student(env_id, recipe, seed, recipe["student_learning_rate"])
    initial = None if init_student is None else student.load_weights(Path(init_student), env_id)
    scenes = training_scenes(recipe, seed)
    env = scene_env(env_id, scenes, **_teacher_env_kwargs(recipe))
    rounds = int(recipe["rounds"])
    per_round = max(timesteps // rounds, 1)
    images = np.empty((0, 3 * env.observation_space["image"].shape[2], *student.size), np.uint8)
    labels = np.empty((0, env.action_space.shape[0]), np.float32)
    history: list[dict[str, Any]] = []
    start = time.perf_counter()
    best: tuple[float, int, dict[str, Any]] | None = None  # (success, round, weights)
    for k in tqdm(range(rounds), desc="DAgger rounds", disable=not progress_bar):
        new_images, new_labels, _ = rollout(
            env, teacher, student, per_round, k == 0, rng, seed=seed * 100_003 + k
        )
        images = np.concatenate([images, new_images])
        labels = np.concatenate([labels, new_labels])
        loss = student.fit(images, labels, int(recipe["epochs"]), rng)
        success = held_out_success(env_id, recipe, teacher, student, recipe["eval_episodes"], seed)
        save_checkpoint(student.model, out, (k + 1) * per_round, {"algo": "dagger", "env": env_id})
        history.append(
            {
                "timesteps": (k + 1) * per_round,
                "wall_s": round(time.perf_counter() - start, 1),
                "success": success,
                "loss": loss,
                "label_variance": float(labels.var(axis=0).mean()),
                "scale": 1.0,
            }
        )
        if recipe.get("keep_best") and (best is None or success >= best[0]):
            best = (success, k, copy.deepcopy(student.model.policy.state_dict()))
    title = f"DAgger ({teacher} teacher) on {env_id}"
    metadata = {"algo": "dagger", "teacher": teacher, "env": env_id, "seed": seed}
    metadata.update(scene_metadata(scenes, eval_scenes(recipe, seed, recipe["eval_episodes"])))
    if initial is not None:
        metadata["init_student"] = initial
    if best is not None:  # the recipe's keep_best: the last round of the best evaluation
        student.model.policy.load_state_dict(best[2])
        metadata["kept_round"] = best[1]
    finetune = int(recipe.get("finetune_timesteps", 0))
    if finetune > 0:
        return finetune_with_ppo(
            student.model.policy, env_id, recipe, seed, out, metadata, history, progress_bar
        )
    wall = time.perf_counter() - start
    student.model.save(out / "model.zip")
    write_json(
        out / "model.json",
        {
            **metadata,
            "timesteps": rounds * per_round,
            "wall_time_s": round(wall, 1),
            "env_steps_per_s": round(rounds * per_round / wall, 1),
            "recipe": recipe,
            "curriculum": history,
            "versions": versions(),
        },
    )
    learning_curve(history, out / "learning_curve.png", title)
    return out / "model.zip"


def _finetune_saved(
    run: Path, env_id: str, recipe: dict[str, Any], seed: int, out: Path, progress_bar: bool
) -> Path:
    """The recipe's fine-tuning from the DAgger student saved in ``run``."""
    from stable_baselines3 import PPO

    finetune = int(recipe.get("finetune_timesteps", 0))
    if finetune <= 0:
        raise ValueError(f"from_student needs a recipe with finetune_timesteps > 0, got {finetune}")
    if not (run / "model.zip").is_file() or not (run / "model.json").is_file():
        raise FileNotFoundError(
            f"no saved student in {str(run)!r}: expected model.zip and model.json"
        )
    saved = json.loads((run / "model.json").read_text())
    if saved.get("algo") != "dagger" or saved.get("env") != env_id or saved.get("seed") != seed:
        raise ValueError(
            f"{str(run)!r} holds {saved.get('algo')!r} on {saved.get('env')!r} seed "
            f"{saved.get('seed')!r}: expected a dagger student on {env_id!r} seed {seed}"
        )
    student = PPO.load(run / "model.zip", device="cpu")
    metadata = {
        "algo": "dagger",
        "teacher": saved["teacher"],
        "env": env_id,
        "seed": seed,
        "from_student": {"run": str(run), "recipe_version": saved["recipe"].get("version")},
    }
    return finetune_with_ppo(
        student.policy, env_id, recipe, seed, out, metadata, saved["curriculum"], progress_bar
    )


def finetune_with_ppo(
    student_policy,
    env_id: str,
    recipe: dict[str, Any],
    seed: int,
    out: Path,
    metadata: dict[str, Any],
    history: list[dict[str, Any]],
    progress_bar: bool,
) -> Path:
    """The recipe's ``finetune_timesteps`` of PPO from the student's weights (the recipe's PPO
    keys, the env's progress reward, the full start range, rewards normalised as ``ppo``'s):
    the student learns where its teacher fails. The value function gets a CNN of its own, a
    copy of the student's (the actor's, where the student kept two), and
    ``critic_warmup_timesteps`` of training with the actor frozen before the policy moves;
    exploration std ``exp(finetune_log_std)``. The learning curve continues the DAgger
    rounds'. No shipped recipe uses it yet (docs/baselines.md: two tries, neither beat its
    student)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecTransposeImage

    from smm_gym.baselines.rl import (
        learn_and_save,
        make_vec,
        new_model,
        normalize_rewards,
        velocity_limits,
    )

    recipe = {
        **recipe,
        "policy_kwargs": {**recipe.get("policy_kwargs", {}), "share_features_extractor": False},
    }
    scenes = training_scenes(recipe, seed)
    curve = eval_scenes(recipe, seed, int(recipe["eval_episodes"]))
    venv = normalize_rewards(
        make_vec(env_id, recipe, int(recipe["n_envs"]), seed, False, scenes), recipe
    )
    eval_env = VecTransposeImage(make_vec(env_id, recipe, 1, EVAL_SEED + seed, False, curve))
    model = new_model(PPO, recipe, venv, seed, out)
    weights = {}
    for key, value in student_policy.state_dict().items():
        if key.startswith("features_extractor."):  # a shared CNN: the actor's and the critic's
            for part in ("features_extractor.", "pi_features_extractor.", "vf_features_extractor."):
                weights[part + key.removeprefix("features_extractor.")] = value.clone()
        else:
            weights[key] = value
    model.policy.load_state_dict(weights)
    actor = [
        *model.policy.pi_features_extractor.parameters(),
        *model.policy.mlp_extractor.policy_net.parameters(),
        *model.policy.action_net.parameters(),
        model.policy.log_std,
    ]
    with torch.no_grad():
        model.policy.log_std.fill_(float(recipe.get("finetune_log_std", 0.0)))
    dagger_steps = history[-1]["timesteps"]
    warmup = int(recipe.get("critic_warmup_timesteps", 0))
    if warmup > 0:
        start = time.perf_counter()
        for parameter in actor:
            parameter.requires_grad_(False)
        model.learn(warmup, progress_bar=False)
        for parameter in actor:
            parameter.requires_grad_(True)
        last = history[-1]  # the policy has not moved: the rounds' last success stands
        history = [
            *history,
            {
                **last,
                "timesteps": last["timesteps"] + warmup,
                "wall_s": round(last["wall_s"] + time.perf_counter() - start, 1),
                "stage": "critic warm-up",
            },
        ]
    return learn_and_save(
        model,
        venv,
        eval_env,
        recipe,
        int(recipe["finetune_timesteps"]),
        out,
        {
            **metadata,
            "dagger_timesteps": dagger_steps,
            "velocity_limits": velocity_limits(eval_env),
        },
        f"DAgger ({metadata['teacher']} teacher) + PPO on {env_id}",
        progress_bar,
        before=history,
    )

"""A learned pose-regression servo (Bateux et al., ICRA 2018; Siame-se(3), Felton et al.,
ICRA 2021): a CNN (Siamese, or over the stacked pair) predicts the pose of the current camera
in the desired one from the two images, and a PBVS law drives the prediction to zero.

Training pairs are rendered by the env itself around its desired pose (clean views), on the
recipe's scenes (``smm_gym.baselines.scenes``: the default scene, or scenes drawn from the
tune split), the pairs split evenly over them, each beside its scene's desired image. Offsets
are uniform in the recipe's box scaled by a log-uniform factor in ``[scale_min, 1]`` (dense
near the goal, where precision is decided), restricted to the env's axes; the label is
``info["pose_error"]``'s ``(t, theta-u)`` on those axes, normalised by the box. The loss is L1
on the normalised labels relative to each pair's distance from the goal
(``weight_floor``). ``PoseRegressionServo`` acts with
``v = -gain R^T t``, ``w = -gain theta-u`` on the prediction (as the ``pbvs`` oracle on the
truth). Trained on one scene (Bateux's setting) the model is specific to it; trained on many
it must register any pair (Siame-se(3)'s setting).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from smm_gym.baselines.common import learning_curve, load_recipe, versions, write_json
from smm_gym.baselines.scenes import EVAL_SEED, eval_scenes, randomization, training_scenes
from smm_gym.controllers.features.base import to_grey_u8
from smm_gym.controllers.laws.control_laws import _check_gain, saturate
from smm_gym.envs.servo_env import TWIST_AXES
from smm_gym.evaluation.harness import make_env, run_episode
from smm_gym.evaluation.scenarios import EpisodeSpec
from smm_gym.geometry import look_at, make_pose, pose_error, so3_exp, so3_log

#: Floor of the relative loss's denominators (normalised units: 2 % of the box).
RELATIVE_FLOOR = 0.02
#: Scale of the difference image fed to its encoder (inputs in [-0.5, 0.5]: a grey level is
#: 1/255; differences near the goal are a few grey levels).
DIFFERENCE_GAIN = 8.0


#: Recipe keys a recipe may leave out: the env's arguments, the domain randomisation.
OPTIONAL_KEYS = ("env_kwargs", "randomize")

#: Network layouts (the recipe's ``architecture``): ``siamese`` (the shipped 0.3 models)
#: encodes each image apart; ``stacked`` encodes the pair as one image.
ARCHITECTURES = ("siamese", "stacked")


def build_net(size: int, outputs: int, architecture: str = "siamese"):
    """The regressor of ``size x size`` grey pairs to ``outputs`` labels.

    - ``siamese``: a shared strided CNN encodes each image to 256 features, a second one the
      difference ``I - I*`` (where a pose error close to the goal shows first); an MLP maps
      ``[f(I), f(I*), f(I) - f(I*), g(I - I*)]`` to the labels.
    - ``stacked``: early fusion (FlowNetSimple's): one wider CNN over ``[I, I*, I - I*]`` as
      three channels, whose first filters see both images at each place and can measure the
      local displacement whatever the texture; an MLP maps its 256 features to the labels.

    ``forward(current, desired, desired_features=None)``: labels (N, outputs) of N current
    images and one desired image or N of them; ``desired_features`` (``encode_desired``,
    computed once an episode; None for ``stacked``) spares the desired image's encoding."""
    import torch
    from torch import nn

    if architecture not in ARCHITECTURES:
        raise ValueError(
            f"unknown posereg architecture {architecture!r}: expected one of "
            f"{', '.join(ARCHITECTURES)}"
        )

    def encoder(channels: int, widths: tuple[int, ...]) -> nn.Sequential:
        layers = []
        for out in widths:
            layers += [nn.Conv2d(channels, out, 3, stride=2, padding=1), nn.ReLU()]
            channels = out
        side = (size + 15) // 16
        return nn.Sequential(*layers, nn.Flatten(), nn.Linear(channels * side**2, 256), nn.ReLU())

    class SiamesePoseNet(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.encoder, self.difference = (
                encoder(1, (16, 32, 64, 64)),
                encoder(1, (16, 32, 64, 64)),
            )
            self.head = nn.Sequential(nn.Linear(4 * 256, 256), nn.ReLU(), nn.Linear(256, outputs))

        def encode_desired(self, desired: torch.Tensor) -> torch.Tensor:
            return self.encoder(desired)

        def forward(self, current, desired, desired_features=None) -> torch.Tensor:
            b = self.encoder(desired) if desired_features is None else desired_features
            a, b = self.encoder(current), b.expand(len(current), -1)
            d = self.difference(DIFFERENCE_GAIN * (current - desired))
            return self.head(torch.cat([a, b, a - b, d], dim=1))

    class StackedPoseNet(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.encoder = encoder(3, (32, 64, 128, 128))
            self.head = nn.Sequential(nn.Linear(256, 256), nn.ReLU(), nn.Linear(256, outputs))

        def encode_desired(self, desired: torch.Tensor) -> None:
            return None

        def forward(self, current, desired, desired_features=None) -> torch.Tensor:
            desired = desired.expand(len(current), -1, -1, -1)
            pair = torch.cat([current, desired, DIFFERENCE_GAIN * (current - desired)], dim=1)
            return self.head(self.encoder(pair))

    return SiamesePoseNet() if architecture == "siamese" else StackedPoseNet()


def prepare(image: np.ndarray, size: int) -> np.ndarray:
    """A uint8 observation image as the network's input: grey, ``size x size`` (area
    resampling), in [-0.5, 0.5], shape (1, size, size)."""
    grey = cv2.resize(to_grey_u8(image), (size, size), interpolation=cv2.INTER_AREA)
    return (grey.astype(np.float32) / 255.0 - 0.5)[None]


def sample_offsets(
    rng: np.random.Generator,
    count: int,
    box: np.ndarray,
    scale_min: float,
    lookat_fraction: float = 0.0,
    depth: float = 1.0,
) -> np.ndarray:
    """``count`` offsets (t m, rotation vector rad) uniform in ``box`` (6,) times a log-uniform
    factor in ``[scale_min, 1]``; a ``lookat_fraction`` of them oriented instead to look at
    the desired view's centre ``depth`` m ahead (then rolled), the poses whose images differ
    least from the desired one (translation and tilt compensate); zero on the box's zero
    entries (the env's fixed axes)."""
    factor = np.exp(rng.uniform(np.log(scale_min), 0.0, (count, 1)))
    offsets = rng.uniform(-1.0, 1.0, (count, 6)) * box * factor
    for offset in offsets[: round(lookat_fraction * count)]:
        rotation = look_at(offset[:3], (0.0, 0.0, depth))[:3, :3] @ so3_exp((0, 0, offset[5]))
        offset[3:] = so3_log(rotation)
    return np.where(box != 0, offsets, 0.0)


def weight_floor(labels):
    """Per-sample denominators of the relative L1 loss: the label's largest normalised
    component plus ``RELATIVE_FLOOR``, so that a pair 1 % of the box from the goal weighs as
    much, relative to its own distance, as one at the box's edge (precision near the goal)."""
    return labels.abs().amax(dim=1, keepdim=True) + RELATIVE_FLOOR


#: Steps over which a randomised view's perturbation is drawn (the lighting drift's period
#: is 80-200 steps: any phase).
RANDOMIZE_STEPS = 200


def render_pairs(
    env, offsets: np.ndarray, size: int, columns: list[int], rng: np.random.Generator | None = None
):
    """Network inputs (N, 1, size, size) of the views at ``wTd @ offset`` and their labels
    (N, len(columns)): ``pose_error`` on the env's axes. With ``rng``, each view gets the env's
    perturbations (the recipe's domain randomisation), drawn afresh from ``rng``."""
    base = env.unwrapped
    wTd = base.desired_pose
    perturbations = base.perturbations if rng is not None else ()
    images, labels = [], []
    for offset in offsets:
        wTc = wTd @ make_pose(offset[:3], offset[3:])
        image = base.render_view(wTc)
        for perturbation in perturbations:
            perturbation.reset(rng, base)
            shape = image.shape
            image = perturbation.apply(image, wTc, int(rng.integers(RANDOMIZE_STEPS)))
            image = image.reshape(shape)
        images.append(prepare(image, size))
        labels.append(pose_error(wTc, wTd)[columns])
    return np.stack(images), np.array(labels, dtype=np.float32)


class PoseRegressionServo:
    """PBVS on the pose that a saved ``posereg`` network predicts from the current and the
    desired images (module doc); images only."""

    privileged = False

    def __init__(self, path: str | Path, name: str | None = None, gain: float = 2.0) -> None:
        import json

        import torch

        _check_gain(gain)
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no saved model at {str(path)!r}")
        self.metadata = json.loads(path.with_suffix(".json").read_text())
        self.size, self.axes = int(self.metadata["image_size"]), tuple(self.metadata["axes"])
        self.scale = np.asarray(self.metadata["label_scale"], dtype=np.float64)
        architecture = self.metadata.get("architecture", "siamese")
        self.net = build_net(self.size, len(self.axes), architecture)
        self.net.load_state_dict(torch.load(path, map_location="cpu", weights_only=True))
        self.net.eval()
        self.name, self.gain = name or f"posereg:{path}", float(gain)
        self.diagnostics: dict[str, Any] = {}

    def fits(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        """A one-line ValueError if the env's twist axes are not the model's."""
        if tuple(info["twist_axes"]) != self.axes:
            raise ValueError(
                f"{self.name} was trained on the axes {self.axes}, the env moves "
                f"{tuple(info['twist_axes'])}"
            )

    def reset(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        self.fits(observation, info)
        self.limits = np.asarray(info.get("velocity_limits", np.inf), dtype=np.float64)
        import torch

        self._desired = self._tensor(observation["desired_image"])
        with torch.no_grad():  # the desired image's encoding, once per episode
            self._desired_features = self.net.encode_desired(self._desired)
        self.diagnostics = {}

    def _tensor(self, image: np.ndarray):
        import torch

        return torch.from_numpy(prepare(image, self.size)[None])

    def predict(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """The predicted pose error (6,): ``(t m, theta-u rad)``, zero off the model's axes."""
        import torch

        with torch.no_grad():
            current = self._tensor(observation["image"])
            out = self.net(current, self._desired, self._desired_features)[0].numpy()
        error = np.zeros(6)
        error[[TWIST_AXES.index(a) for a in self.axes]] = out * self.scale
        return error

    def act(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
        start = time.perf_counter()
        return self.act_on_estimate(self.predict(observation), start)

    def act_on_estimate(self, error: np.ndarray, start: float | None = None) -> np.ndarray:
        """The PBVS twist on a pose error ``predict`` gave (a hand-over predicts once a step);
        ``start``: when the step's computation began (``time.perf_counter``)."""
        start = time.perf_counter() if start is None else start
        twist = -self.gain * np.concatenate([so3_exp(error[3:]).T @ error[:3], error[3:]])
        action = saturate(twist[[TWIST_AXES.index(a) for a in self.axes]], self.limits)
        self.diagnostics = {
            "feature_error_norm": float(np.linalg.norm(error)),
            "compute_ms": 1e3 * (time.perf_counter() - start),
        }
        return action


def _scene_env(env_id: str, max_steps: int, env_kwargs: dict, scene: str | None):
    """The env on ``scene`` (a texture name; ``None``: ``env_kwargs``' own)."""
    return make_env(
        env_id, max_steps, **{**env_kwargs, **({} if scene is None else {"texture": scene})}
    )


def _closed_loop_success(path: Path, envs: list) -> float:
    """Fraction of the ``envs`` (one episode each, start seeds from ``EVAL_SEED``) that the
    saved model servos to within 1 cm and 1 deg in 150 steps."""
    policy = PoseRegressionServo(path)
    results = [run_episode(env, policy, EpisodeSpec(EVAL_SEED + i)) for i, env in enumerate(envs)]
    return float(np.mean([r.success_1cm for r in results]))


def train_posereg(
    env_id: str,
    timesteps: int,
    seed: int = 0,
    out_dir: str | Path = "runs/posereg",
    progress_bar: bool = True,
    recipe_overrides: dict[str, Any] | None = None,
    **_: Any,
) -> Path:
    """Render ``timesteps`` training pairs, train the network for the recipe's epochs (or
    until its ``max_minutes``), evaluating closed-loop success after each epoch; writes
    ``model.pt`` (the weights), ``model.json`` and ``learning_curve.png`` into ``out_dir``, and
    each epoch's model into ``out_dir/checkpoints`` (``step_<pairs seen>.pt``, for the curves
    on held-out scenes that ``model_card`` draws after training). ``recipe_overrides``
    replace recipe keys (tests; recorded in the metadata's recipe)."""
    import torch
    from tqdm.auto import tqdm

    recipe = load_recipe("posereg", env_id)
    unknown = set(recipe_overrides or {}) - set(recipe) - set(OPTIONAL_KEYS)
    if unknown:
        raise ValueError(
            f"unknown posereg recipe keys {sorted(unknown)}: expected "
            f"{sorted({*recipe, *OPTIONAL_KEYS})}"
        )
    recipe.update(recipe_overrides or {})
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(seed)
    torch.set_num_threads(int(recipe.get("threads", 1)))
    rng = np.random.default_rng(seed)
    env_kwargs = {
        k: tuple(v) if isinstance(v, list) else v for k, v in recipe.get("env_kwargs", {}).items()
    }
    scenes = training_scenes(recipe, seed)
    randomize = randomization(recipe)
    train_kwargs = {**env_kwargs, **({"perturbations": randomize} if randomize else {})}
    env = _scene_env(env_id, 10, train_kwargs, scenes[0])
    _, info = env.reset(seed=seed)
    axes = tuple(info["twist_axes"])
    columns = [TWIST_AXES.index(a) for a in axes]
    box = np.zeros(6)
    box[:3] = recipe["translation_range"]
    box[3:] = np.radians(recipe["rotation_range_deg"])
    box[[i for i in range(6) if i not in columns]] = 0.0
    size = int(recipe["image_size"])
    start = time.perf_counter()
    offsets = sample_offsets(
        rng, timesteps, box, recipe["scale_min"], recipe["lookat_fraction"], info["desired_depth"]
    )
    # the pairs split evenly over the scenes, each with its own desired image
    scene_of = np.arange(timesteps) * len(scenes) // timesteps
    inputs, labels, desired_images = [], [], []
    for k, scene in enumerate(tqdm(scenes, desc="posereg scenes", disable=not progress_bar)):
        env = env if k == 0 else _scene_env(env_id, 10, train_kwargs, scene)
        env.reset(seed=seed)
        pairs, pair_labels = render_pairs(
            env, offsets[scene_of == k], size, columns, rng if randomize else None
        )
        inputs.append(pairs)
        labels.append(pair_labels)
        desired_images.append(prepare(env.unwrapped.render_view(env.unwrapped.desired_pose), size))
    render_s = time.perf_counter() - start
    desired = torch.from_numpy(np.stack(desired_images))
    pair_scene = torch.from_numpy(scene_of)
    scale = box[columns]
    x = torch.from_numpy(np.concatenate(inputs))
    y = torch.from_numpy(np.concatenate(labels) / scale.astype(np.float32))
    curve_scenes = eval_scenes(recipe, seed, int(recipe["eval_episodes"]))
    eval_envs = [_scene_env(env_id, 150, env_kwargs, scene) for scene in curve_scenes]
    architecture = recipe.get("architecture", "siamese")
    net = build_net(size, len(columns), architecture)
    optimizer = torch.optim.Adam(net.parameters(), lr=recipe["learning_rate"])
    epochs, batch = int(recipe["epochs"]), int(recipe["batch_size"])
    schedule = torch.optim.lr_scheduler.OneCycleLR(
        optimizer, recipe["learning_rate"], total_steps=epochs * ((len(x) + batch - 1) // batch)
    )
    meta = {
        "algo": "posereg",
        "env": env_id,
        "seed": seed,
        "recipe": recipe,
        "image_size": size,
        "architecture": architecture,
        "axes": list(axes),
        "label_scale": scale.tolist(),
        "env_kwargs": env_kwargs,
        "scenes": list(scenes),
        "randomize": list(randomize),
        "eval_scenes": list(curve_scenes),
        "timesteps": timesteps,
        "deployment": f"PBVS (gain 2/s) on the network's prediction; steps are the rendered "
        f"training pairs, seen once per epoch ({recipe['epochs']} epochs at most)",
        "versions": versions(),
    }
    history = []
    bar = tqdm(range(epochs), desc="posereg epochs", disable=not progress_bar)
    for epoch in bar:
        net.train()
        order = torch.from_numpy(rng.permutation(len(x)))
        losses = []
        for i in range(0, len(x), batch):
            index = order[i : i + batch]
            target = y[index]
            prediction = net(x[index], desired[pair_scene[index]])
            relative = (prediction - target).abs() / weight_floor(target)
            loss = relative.mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            schedule.step()
            losses.append(loss.item())
        net.eval()
        _save(net, meta, out)
        _checkpoint(out, (epoch + 1) * len(x))
        success = _closed_loop_success(out / "model.pt", eval_envs)
        wall = time.perf_counter() - start
        history.append(
            {
                "timesteps": (epoch + 1) * len(x),
                "wall_s": wall,
                "success": success,
                "loss": float(np.mean(losses)),
            }
        )
        bar.set_postfix(loss=history[-1]["loss"], success=success)
        write_json(out / "model.json", {**meta, "history": history})
        if wall > 60 * float(recipe["max_minutes"]):
            break
    meta.update(
        history=history,
        wall_time_s=time.perf_counter() - start,
        render_s=render_s,
        env_steps_per_s=timesteps / max(render_s, 1e-9),
    )
    _save(net, meta, out)
    learning_curve(history, out / "learning_curve.png", f"posereg on {env_id}, seed {seed}")
    return out / "model.pt"


def _checkpoint(out: Path, timesteps: int) -> None:
    """Copy the saved model (weights and metadata) to ``out/checkpoints/step_<timesteps>``."""
    import shutil

    folder = out / "checkpoints"
    folder.mkdir(exist_ok=True)
    for suffix in (".pt", ".json"):
        tmp = folder / f"step_{timesteps}{suffix}.tmp"
        shutil.copyfile(out / f"model{suffix}", tmp)
        tmp.replace(folder / f"step_{timesteps}{suffix}")


def _save(net, meta: dict[str, Any], out: Path) -> None:
    """The weights and metadata, each through a temporary sibling renamed into place."""
    import torch

    tmp = out / "model.pt.tmp"
    torch.save(net.state_dict(), tmp)
    tmp.replace(out / "model.pt")
    write_json(out / "model.json", meta)

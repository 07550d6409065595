"""A saved stable-baselines3 model as a suite Policy, so the harness evaluates it like any
controller.

Loading a model is code execution: SB3 zips hold pickled objects, so load only files you
trust. smm-gym loads only the paths you name (``smm-gym run --controller sb3:PATH``) and the
models it ships in ``baselines/models``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from smm_gym.baselines.wrappers import servo_images

MODELS = Path(__file__).resolve().parent / "models"
#: Channel counts of servo image policies: (current, desired) of 0.1 or (current, desired,
#: difference), grey or RGB.
_CHANNELS = (2, 3, 6, 9)
#: Shipped models: controller name -> (file in baselines/models, one-line description).
SHIPPED = {
    "ppo": ("ppo_planar3dof.zip", "PPO trained by smm-gym on Planar3DoF-v0 (48x48 images)"),
    "ppo-6dof": ("ppo_freecamera6dof.zip", "PPO trained by smm-gym on FreeCamera6DoF-v0 (48x48)"),
}


class SB3Policy:
    """Acts with a saved PPO or SAC model on the suite's observations.

    The observation is resized to the model's training image size and arranged as in training
    (``ServoImages``: current, desired and difference; models of smm-gym 0.1, trained on the
    current and desired images alone, are recognised by their channel count); the action in
    [-1, 1] is scaled back to the env's velocity limits.
    """

    privileged = False

    def __init__(self, path: str | Path, name: str | None = None, deterministic: bool = True):
        from stable_baselines3 import PPO, SAC

        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no saved model at {str(path)!r}")
        sidecar = (
            path.with_name("model.json") if path.name == "model.zip" else path.with_suffix(".json")
        )
        self.metadata: dict[str, Any] = json.loads(sidecar.read_text()) if sidecar.exists() else {}
        algo = self.metadata.get("algo")
        classes = {"ppo": PPO, "sac": SAC}
        candidates = [classes[algo]] if algo in classes else [PPO, SAC]
        errors = []
        for cls in candidates:
            try:
                self.model = cls.load(path, device="cpu")
                break
            except Exception as exc:  # not this algorithm's zip
                errors.append(f"{cls.__name__}: {exc}")
        else:
            raise ValueError(f"{str(path)!r} is not a PPO or SAC model ({'; '.join(errors)})")
        shape = self.model.observation_space.shape
        # SB3 stores image spaces channel-first once transposed; 2 or 6 channels: 0.1's layout
        first = shape[0] in _CHANNELS
        channels = shape[0] if first else shape[2]
        if channels not in _CHANNELS:
            raise ValueError(f"{str(path)!r} takes {shape} images, not a servo image policy")
        self._size = (shape[1], shape[2]) if first else (shape[0], shape[1])
        self._legacy = channels in (2, 6)
        self.name = name or f"sb3:{path}"  # the path itself: two model.zip files stay apart
        self.deterministic = deterministic
        self.diagnostics: dict[str, Any] = {}

    def reset(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        self.limits = np.asarray(info["velocity_limits"], dtype=np.float64)
        n = self.model.action_space.shape[0]
        if self.limits.shape != (n,):
            raise ValueError(
                f"{self.name} acts on {n} twist components, the env on "
                f"{self.limits.shape[0]} ({info.get('twist_axes')})"
            )
        self.diagnostics = {}

    def _prepare(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        images = servo_images(observation, self._size)
        if self._legacy:  # smm-gym 0.1: current and desired images only
            return images[..., : 2 * observation["image"].shape[2]]
        return images

    def act(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
        start = time.perf_counter()
        action, _ = self.model.predict(self._prepare(observation), deterministic=self.deterministic)
        self.diagnostics = {"compute_ms": 1e3 * (time.perf_counter() - start)}
        return np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0) * self.limits


def shipped(name: str, **kwargs: Any) -> SB3Policy:
    """A model that ships with the suite, by its controller name."""
    return SB3Policy(MODELS / SHIPPED[name][0], name=name, **kwargs)

"""Saved learned baselines as suite Policies, so the harness evaluates them like any controller.

``SB3Policy`` acts with a saved SB3 model on images alone (``ppo``, ``sac``, a ``dagger``
student); ``ResidualPolicy`` adds a saved residual to its base controller's twist. ``load``
picks the right one from the model's metadata (``model.json`` beside ``model.zip``, or
``NAME.json`` beside ``NAME.zip``).

Loading a model is code execution: SB3 zips hold pickled objects, so load only files you
trust. smm-gym loads only the paths you name (``smm-gym run --controller sb3:PATH``) and the
models it ships in ``baselines/models``.
"""

from __future__ import annotations

import functools
import hashlib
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
    "ppo": ("ppo_planar3dof.zip", "PPO from images on Planar3DoF-v0 (48x48, curriculum)"),
    "ppo-6dof": ("ppo_freecamera6dof.zip", "PPO from images on FreeCamera6DoF-v0 (48x48)"),
    "student-smm": (
        "student_smm_freecamera6dof.zip",
        "image policy taught by smm@lm-mean with DAgger, FreeCamera6DoF-v0 (48x48)",
    ),
    "smm-residual": (
        "smm_residual_freecamera6dof.zip",
        "smm@lm plus a PPO residual faded out near the goal, FreeCamera6DoF-v0",
    ),
    "posereg": (
        "posereg_planar3dof.pt",
        "PBVS on the pose a CNN regresses from the image pair, Planar3DoF-v0, 512 tune scenes",
    ),
    "posereg-6dof": (
        "posereg_freecamera6dof.pt",
        "PBVS on the pose a CNN regresses from the image pair, FreeCamera6DoF-v0, 512 tune scenes",
    ),
}


@functools.cache
def trained_scenes(name: str) -> tuple[str, ...]:
    """The scenes a shipped model was trained on (its metadata, read once; the env's default
    ``camera`` when it names none)."""
    meta = json.loads(_sidecar(MODELS / SHIPPED[name][0]).read_text())
    kwargs = meta.get("env_kwargs") or meta.get("recipe", {}).get("env_kwargs") or {}
    scenes = meta.get("scenes") or [kwargs.get("texture", "camera")]
    return tuple(str(s) for s in scenes)


def _sidecar(path: Path) -> Path:
    return path.with_name("model.json") if path.name == "model.zip" else path.with_suffix(".json")


def model_digest(path: str | Path) -> str:
    """Short sha256 of a saved model and its metadata: what the results store keys a learned
    controller's episodes by, so that a retrained or re-shipped model is never served the
    results of the one it replaced."""
    path = Path(path)
    digest = hashlib.sha256()
    for part in (path, _sidecar(path)):
        digest.update(part.read_bytes() if part.is_file() else b"")
    return digest.hexdigest()[:12]


def _metadata(path: Path) -> dict[str, Any]:
    sidecar = _sidecar(path)
    if not sidecar.exists():
        return {}
    try:
        return json.loads(sidecar.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{str(sidecar)!r} is not valid JSON model metadata: {exc}") from None


@functools.lru_cache(maxsize=8)
def _load_model(path: str, mtime_ns: int, size: int, algo: str | None):
    """The SB3 model saved at ``path``, loaded once per process and file version (``mtime_ns``
    and ``size`` key the cache: a replaced file is loaded again); evaluation only predicts, so
    every policy of the same file shares it."""
    from stable_baselines3 import PPO, SAC

    candidates = [SAC] if algo == "sac" else [PPO] if algo else [PPO, SAC]
    errors = []
    for cls in candidates:
        try:
            return cls.load(path, device="cpu")
        except Exception as exc:  # not this algorithm's zip, or a damaged file
            errors.append(f"{cls.__name__}: {exc}")
    raise ValueError(f"{path!r} is not a loadable PPO or SAC model ({'; '.join(errors)})")


class SB3Policy:
    """Acts with a saved PPO or SAC model on the suite's observations.

    The observation is resized to the model's training image size and arranged as in training
    (``ServoImages``: current, desired and difference; models of smm-gym 0.1, trained on the
    current and desired images alone, are recognised by their channel count); the action in
    [-1, 1] is scaled back to the velocity limits the model was trained with (``model.json``'s
    ``velocity_limits``, or the env's if it has none), never beyond the env's.
    """

    privileged = False

    def __init__(self, path: str | Path, name: str | None = None, deterministic: bool = True):
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no saved model at {str(path)!r}")
        self.metadata = _metadata(path)
        stat = path.stat()
        self.model = _load_model(
            str(path.resolve()), stat.st_mtime_ns, stat.st_size, self.metadata.get("algo")
        )
        shape = self.model.observation_space.shape
        # SB3 stores image spaces channel-first once transposed; 2 or 6 channels: 0.1's layout
        first = shape[0] in _CHANNELS
        self._channels = shape[0] if first else shape[2]
        if len(shape) != 3 or self._channels not in _CHANNELS:
            raise ValueError(f"{str(path)!r} takes {shape} observations, not servo images")
        self._size = (shape[1], shape[2]) if first else (shape[0], shape[1])
        self._legacy = self._channels in (2, 6)
        self.name = name or f"sb3:{path}"  # the path itself: two model.zip files stay apart
        self.deterministic = deterministic
        self.diagnostics: dict[str, Any] = {}

    def fits(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        """A one-line ValueError if the env's twist axes or image channels are not the
        model's (``evaluate`` asks before the first episode)."""
        n = self.model.action_space.shape[0]
        if len(info["velocity_limits"]) != n:
            raise ValueError(
                f"{self.name} acts on {n} twist components, the env on "
                f"{len(info['velocity_limits'])} ({info.get('twist_axes')})"
            )
        groups = 2 if self._legacy else 3
        channels = observation["image"].shape[2]
        if channels * groups != self._channels:
            raise ValueError(
                f"{self.name} was trained on {self._channels // groups}-channel images, the env "
                f"gives {channels}-channel images (channels=...)"
            )

    def reset(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        self.fits(observation, info)
        limits = np.asarray(info["velocity_limits"], dtype=np.float64)
        trained = self.metadata.get("velocity_limits")  # absent: the env's own limits
        self.limits = limits if trained is None else np.minimum(trained, limits)
        self.diagnostics = {}

    def _prepare(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        images = servo_images(observation, self._size)
        if self._legacy:  # smm-gym 0.1: current and desired images only
            return images[..., : 2 * observation["image"].shape[2]]
        return images

    def _predict(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        action, _ = self.model.predict(self._prepare(observation), deterministic=self.deterministic)
        return np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)

    def act(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
        start = time.perf_counter()
        action = self._predict(observation) * self.limits
        self.diagnostics = {"compute_ms": 1e3 * (time.perf_counter() - start)}
        return action


class ResidualPolicy(SB3Policy):
    """A base controller's twist plus a saved residual (``smm_gym.baselines.residual``)."""

    def __init__(self, path: str | Path, name: str | None = None, deterministic: bool = True):
        from smm_gym.controllers.registry import make_controller

        super().__init__(path, name, deterministic)
        meta = self.metadata
        missing = [k for k in ("base", "residual_scale", "residual_gate") if k not in meta]
        if missing:
            raise ValueError(f"{str(path)!r}: residual metadata lacks {missing}")
        self.base = make_controller(meta["base"])
        from smm_gym.baselines.residual import ResidualGate

        self.scale = float(meta["residual_scale"])
        # models of recipe version 2 have no dead zone
        self.gate = ResidualGate(meta["residual_gate"], meta.get("residual_dead_zone", 0.0))

    def reset(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        super().reset(observation, info)
        self.base.reset(observation, info)

    def act(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
        from smm_gym.baselines.residual import combine

        start = time.perf_counter()
        base = self.base.act(observation, info)
        action = combine(
            base, self._predict(observation), observation, self.limits, self.scale, self.gate
        )
        self.diagnostics = {
            **getattr(self.base, "diagnostics", {}),
            "compute_ms": 1e3 * (time.perf_counter() - start),
        }
        return action


def load(path: str | Path, name: str | None = None, **kwargs: Any) -> SB3Policy:
    """The policy of a saved model: a residual or a pose regressor if its metadata says so,
    else images only."""
    algo = _metadata(Path(path)).get("algo")
    if algo == "posereg":
        from smm_gym.baselines.posereg import PoseRegressionServo

        return PoseRegressionServo(path, name, **kwargs)
    if algo == "residual":
        return ResidualPolicy(path, name, **kwargs)
    return SB3Policy(path, name, **kwargs)


def shipped(name: str, **kwargs: Any) -> SB3Policy:
    """A model that ships with the suite, by its controller name."""
    return load(MODELS / SHIPPED[name][0], name=name, **kwargs)

"""A start-range curriculum for SB3: train from small start offsets, widen them as the agent
succeeds on held-out starts.

The training envs keep their own start distributions; the callback only scales them, through
the vector env (``env_method("set_start_scale", s)``), never rebuilding an env. Every
``eval_freq`` steps it runs ``n_eval_episodes`` deterministic episodes on the evaluation env at
the current scale; when the share ending within ``success_translation`` and
``success_rotation_deg`` (1 cm, 1 deg) reaches ``threshold``, the next scale of ``scales``
applies to both envs. The scale and the held-out success are logged (TensorBoard
``curriculum/scale``, ``curriculum/success``) and kept in ``history``. With ``best_path`` the
callback also saves the model at the best evaluation at the full start range (the latest of
equals; SB3's ``EvalCallback`` best model, on the evaluation env's seeds, never the
leaderboard's starts).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import VecEnv


class StartCurriculum(BaseCallback):
    """Widens the start range through ``scales`` (fractions of the env's range, the last 1)."""

    def __init__(
        self,
        eval_env: VecEnv,
        scales: Sequence[float] = (0.25, 0.5, 0.75, 1.0),
        threshold: float = 0.8,
        eval_freq: int = 10_000,
        n_eval_episodes: int = 20,
        success_translation: float = 0.01,
        success_rotation_deg: float = 1.0,
        best_path: str | Path | None = None,
        verbose: int = 0,
    ) -> None:
        super().__init__(verbose)
        scales = tuple(float(s) for s in scales)
        if not scales or any(not 0 < s <= 1 for s in scales) or list(scales) != sorted(scales):
            raise ValueError(f"scales must increase within (0, 1], got {scales!r}")
        if not 0 <= threshold <= 1:
            raise ValueError(f"threshold must be in [0, 1], got {threshold!r}")
        self.eval_env = eval_env
        self.scales, self.threshold = scales, float(threshold)
        self.eval_freq, self.n_eval_episodes = int(eval_freq), int(n_eval_episodes)
        self.success_translation = float(success_translation)
        self.success_rotation_deg = float(success_rotation_deg)
        self.level = 0
        self.history: list[dict[str, Any]] = []
        self.best_path = None if best_path is None else Path(best_path)
        #: the evaluation row of the checkpoint saved at ``best_path``
        self.best: dict[str, Any] | None = None

    @property
    def scale(self) -> float:
        return self.scales[self.level]

    def _apply(self) -> None:
        self.training_env.env_method("set_start_scale", self.scale)
        self.eval_env.env_method("set_start_scale", self.scale)

    def _on_training_start(self) -> None:
        self._start = time.perf_counter()
        self._apply()

    def held_out_success(self) -> float:
        """Share of evaluation episodes ending within the tolerances (at the current scale)."""
        finals: list[bool] = []

        def record(local: dict[str, Any], _: dict[str, Any]) -> None:
            if local["done"]:
                info = local["info"]
                finals.append(
                    info.get("failure") is None
                    and info["translation_error"] < self.success_translation
                    and info["rotation_error"] < self.success_rotation_deg
                )

        evaluate_policy(
            self.model,
            self.eval_env,
            n_eval_episodes=self.n_eval_episodes,
            deterministic=True,
            callback=record,
        )
        return float(np.mean(finals)) if finals else 0.0

    def _on_step(self) -> bool:
        if self.n_calls % max(self.eval_freq // self.training_env.num_envs, 1) != 0:
            return True
        success = self.held_out_success()
        self.history.append(
            {
                "timesteps": self.num_timesteps,
                "wall_s": round(time.perf_counter() - self._start, 1),
                "scale": self.scale,
                "success": success,
            }
        )
        self.logger.record("curriculum/scale", self.scale)
        self.logger.record("curriculum/success", success)
        self._keep_if_best(self.history[-1])
        if success >= self.threshold and self.level < len(self.scales) - 1:
            self.level += 1
            self._apply()
        return True

    def _keep_if_best(self, row: dict[str, Any]) -> None:
        """With ``best_path``: save the model whenever an evaluation at the full start range
        does at least as well as every earlier one there (the latest of equals)."""
        if self.best_path is None or row["scale"] < self.scales[-1]:
            return
        if self.best is None or row["success"] >= self.best["success"]:
            self.model.save(self.best_path)
            self.best = dict(row)

"""``smm-gym train``: one entry point for every learned baseline.

- ``ppo``, ``sac``: RL from images only (``smm_gym.baselines.rl``);
- ``dagger``: an image policy taught by a classical controller (``smm_gym.baselines.dagger``);
- ``residual``: a classical controller plus a learned residual (``smm_gym.baselines.residual``);
- ``posereg``: a CNN regressing the pose from image pairs the env renders, with PBVS on its
  prediction (``smm_gym.baselines.posereg``; ``model.pt`` instead of ``model.zip``);
- ``bc``: behaviour cloning from a Minari dataset of demonstrations (``smm_gym.baselines.bc``).

Each reads its recipe from ``baselines/hyperparams/<algo>.toml`` and writes ``model.zip``,
``model.json`` and ``learning_curve.png`` into ``out_dir``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from smm_gym.baselines.common import ALGORITHMS, load_recipe


def train(algo: str, env_id: str, timesteps: int | None = None, **kwargs: Any) -> Path:
    """Train ``algo`` on ``env_id`` for ``timesteps`` environment steps (default: the recipe's);
    the saved model."""
    if algo not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {algo!r}: expected one of {', '.join(ALGORITHMS)}")
    if timesteps is None:
        timesteps = load_recipe(algo, env_id)["timesteps"]
    if not (isinstance(timesteps, int) and timesteps > 0):
        raise ValueError(f"timesteps must be a positive integer, got {timesteps!r}")
    if algo in ("ppo", "sac"):
        from smm_gym.baselines.rl import train_rl

        return train_rl(algo, env_id, timesteps, **kwargs)
    if algo == "dagger":
        from smm_gym.baselines.dagger import train_dagger

        return train_dagger(env_id, timesteps, **kwargs)
    if algo == "posereg":
        from smm_gym.baselines.posereg import train_posereg

        return train_posereg(env_id, timesteps, **kwargs)
    if algo == "bc":
        from smm_gym.baselines.bc import train_bc

        return train_bc(env_id, timesteps, **kwargs)
    from smm_gym.baselines.residual import train_residual

    return train_residual(env_id, timesteps, **kwargs)

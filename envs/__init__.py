"""smm-gym environments (installed as ``smm_gym.envs``); importing registers every id."""

from smm_gym.envs.registration import DESCRIPTIONS, ENV_IDS

__all__ = ["DESCRIPTIONS", "ENV_IDS"]

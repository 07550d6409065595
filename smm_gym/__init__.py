"""smm-gym: a Gymnasium suite for benchmarking visual servoing controllers.

``import smm_gym`` registers every environment id (listed in ``smm_gym.ENV_IDS``).
"""

import os
from importlib.metadata import PackageNotFoundError, version

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen MuJoCo rendering, before mujoco loads

from smm_gym.envs.registration import ENV_IDS

try:
    __version__ = version("smm-gym")
except PackageNotFoundError:  # running from a source tree without an install
    __version__ = "0+unknown"

__all__ = ["ENV_IDS", "__version__"]

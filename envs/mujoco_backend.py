"""The one place MuJoCo is imported: offscreen rendering set up first, a clear error if not.

``MUJOCO_GL`` must be chosen before mujoco is first imported; smm-gym defaults it to ``egl``
(Mesa's software EGL on machines without a GPU). Import ``mujoco`` from here.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("LP_NUM_THREADS", "0")

try:
    import mujoco
except Exception as exc:  # mujoco refuses to import with an unusable MUJOCO_GL
    raise RuntimeError(
        f"MuJoCo could not load with MUJOCO_GL={os.environ.get('MUJOCO_GL')!r} ({exc}). The "
        "UR5 envs render offscreen: set MUJOCO_GL=egl (Mesa's EGL; Debian packages libegl1 and "
        "libgl1-mesa-dri) or MUJOCO_GL=osmesa (libosmesa6) before the first import of mujoco, "
        "and install the mujoco package."
    ) from exc

__all__ = ["mujoco"]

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


class RendererOwner:
    """Mixin of the MuJoCo envs (``self.model``, ``self.camera``): one offscreen renderer of
    ``renderer_class``, opened at the first render, closed by ``close``, dropped when the env
    is pickled (each copy, a subprocess worker, opens its own)."""

    renderer_class: type = mujoco.Renderer
    _renderer = None

    def _renderer_for(self):
        if self._renderer is None:
            try:
                self._renderer = self.renderer_class(
                    self.model, self.camera.height, self.camera.width
                )
            except Exception as exc:
                raise RuntimeError(
                    f"MuJoCo could not open an offscreen renderer with MUJOCO_GL="
                    f"{os.environ.get('MUJOCO_GL')!r} ({exc}). Set MUJOCO_GL=egl before the "
                    "first import of mujoco and install Mesa's EGL (Debian: libegl1 "
                    "libgl1-mesa-dri), or use MUJOCO_GL=osmesa with libosmesa6."
                ) from exc
        return self._renderer

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state


__all__ = ["RendererOwner", "mujoco"]

"""MuJoCo's offscreen renderer, reading colour and metric depth from one render pass."""

from __future__ import annotations

import numpy as np

from smm_gym.envs.mujoco_backend import mujoco


class RgbdRenderer(mujoco.Renderer):
    """``mujoco.Renderer`` plus ``render_rgbd``: the colour image and the depth map (m along
    the optical axis, 0 where nothing lies within the far clipping plane) of one render, where
    the parent class renders the scene once per image kind. It reads the parent's render
    context (``_rect``, ``_scene``, ``_mjr_context``, ``_gl_context``); a test compares it with
    the parent's own renders, so a MuJoCo release that changes them fails there."""

    def render_rgbd(self, depth: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """``(rgb (H, W, 3) uint8, depth (H, W) float32 or None if not ``depth``)`` of the
        scene last updated."""
        if self._gl_context:
            self._gl_context.make_current()
        rgb = np.empty((self._height, self._width, 3), np.uint8)
        buffer = np.empty((self._height, self._width), np.float32) if depth else None
        mujoco.mjr_render(self._rect, self._scene, self._mjr_context)
        mujoco.mjr_readPixels(rgb, buffer, self._rect, self._mjr_context)
        if self._gl_context:  # EGL and OSMesa read bottom-up
            rgb = rgb[::-1]
            buffer = None if buffer is None else buffer[::-1]
        metric = None if buffer is None else linear_depth(buffer, self._model)
        return np.ascontiguousarray(rgb), metric


def linear_depth(buffer: np.ndarray, model: mujoco.MjModel) -> np.ndarray:
    """Metric depth (m) from MuJoCo's reversed-Z depth buffer (as ``mujoco.Renderer`` converts
    it, for a perspective camera); 0 at the far plane (no surface)."""
    extent = model.stat.extent
    near = np.float32(model.vis.map.znear * extent)
    far = np.float32(model.vis.map.zfar * extent)
    c = -(far + near) / (far - near)
    d = -(np.float32(2) * far * near) / (far - near)
    c, d = np.float32(-0.5) * c - np.float32(0.5), np.float32(-0.5) * d
    z = d / (buffer.astype(np.float64) + c)
    return np.where(buffer > 0.0, z, 0.0).astype(np.float32)

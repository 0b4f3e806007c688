"""The simulated endoscope: offscreen ``mujoco.Renderer`` frames with drops and latency.

Implements :class:`app.backend.arm.Camera`. In lockstep mode ``read()`` renders the state at
the current simulation time; in real-time mode the physics thread keeps stepping and
``read()`` copies the scene under the world's lock, then renders outside it.

An OpenGL context is current in one thread only (EGL raises ``EGL_BAD_ACCESS`` otherwise), so
the renderer is created lazily by the first thread that reads, and a thread reading later gets
its own renderer.
"""

from __future__ import annotations

import collections
import threading
from collections.abc import Callable

import cv2
import mujoco
import numpy as np

from app.backend.arm import Frame
from sim.scene import NoiseSpec

cv2.setNumThreads(1)  # 2 cores: llvmpipe already uses threads (vision notes)


class SimCamera:
    """Frames of the scene camera at a fixed resolution."""

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        lock: threading.RLock,
        camera_id: int,
        resolution: tuple[int, int],
        noise: NoiseSpec,
        rng: Callable[[], np.random.Generator],
    ):
        """Args:
        model: Compiled scene.
        data: The world's data (read under ``lock``).
        lock: The world's lock (held by the physics thread while it steps).
        camera_id: Scene camera id.
        resolution: ``(width, height)`` px; at most the model's offscreen buffer.
        noise: Frame-drop rate and latency.
        rng: Returns the world's current generator (replaced on ``reset(seed)``).
        """
        w, h = resolution
        if w > model.vis.global_.offwidth or h > model.vis.global_.offheight:
            raise ValueError(
                f"resolution {resolution} exceeds the offscreen buffer "
                f"{model.vis.global_.offwidth}x{model.vis.global_.offheight}"
            )
        self._model, self._data, self._lock = model, data, lock
        self._camera_id = camera_id
        self._resolution = (int(w), int(h))
        self._noise = noise
        self._rng = rng
        self._renderers: dict[int, mujoco.Renderer] = {}
        self._option = mujoco.MjvOption()  # default groups: sites (group 4) stay hidden
        self._queue: collections.deque[Frame] = collections.deque()
        self._index = 0
        self._closed = False

    @property
    def resolution(self) -> tuple[int, int]:
        """``(width, height)`` in px."""
        return self._resolution

    def _renderer(self) -> mujoco.Renderer:
        if self._closed:
            raise RuntimeError("SimCamera is closed")
        tid = threading.get_ident()
        r = self._renderers.get(tid)
        if r is None:
            w, h = self._resolution
            try:
                r = mujoco.Renderer(self._model, height=h, width=w)
            except Exception as exc:  # an EGL/OSMesa failure is not recoverable here
                raise RuntimeError(
                    f"offscreen rendering failed ({exc}); install Mesa "
                    "(scripts/setup-system.sh rendering) or set MUJOCO_GL=osmesa"
                ) from exc
            self._renderers[tid] = r
        return r

    def render_rgb(self) -> tuple[np.ndarray, float]:
        """Render now, without drops or latency: ``((H, W, 3) uint8 RGB, sim time s)``."""
        r = self._renderer()
        with self._lock:
            r.update_scene(self._data, self._camera_id, self._option)
            stamp = float(self._data.time)
        return r.render(), stamp

    def render_segmentation(self) -> np.ndarray:
        """``(H, W) int32`` geom id per pixel (-1: background), for tests and trackers."""
        r = self._renderer()
        r.enable_segmentation_rendering()
        try:
            with self._lock:
                r.update_scene(self._data, self._camera_id, self._option)
            seg = r.render()
        finally:
            r.disable_segmentation_rendering()
        ids = seg[:, :, 0].copy()
        ids[seg[:, :, 1] != int(mujoco.mjtObj.mjOBJ_GEOM)] = -1
        return ids

    def read(self) -> Frame | None:
        """The newest frame after latency, or None (dropped, or the delay line is filling)."""
        image, stamp = self.render_rgb()
        self._queue.append(Frame(image=image, stamp_s=stamp, index=self._index))
        self._index += 1
        if len(self._queue) <= self._noise.latency_frames:
            return None
        frame = self._queue.popleft()
        if self._noise.frame_drop_rate > 0 and self._rng().random() < self._noise.frame_drop_rate:
            return None
        return frame

    def reset(self) -> None:
        """Forget queued frames (after a world reset)."""
        self._queue.clear()
        self._index = 0

    def close(self) -> None:
        """Free the renderer of the calling thread (others are freed with their context); idempotent."""
        if self._closed:
            return
        self._closed = True
        r = self._renderers.pop(threading.get_ident(), None)
        if r is not None:
            r.close()
        self._renderers.clear()

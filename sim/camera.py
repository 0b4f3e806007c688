"""The simulated endoscope: offscreen ``mujoco.Renderer`` frames with drops and latency.

Implements :class:`app.interfaces.camera.Camera`. In lockstep mode ``read()`` renders the state at
the current simulation time; in real-time mode the physics thread keeps stepping and
``read()`` copies the scene under the world's lock, then renders outside it.

An OpenGL context can be current in one thread only (EGL raises ``EGL_BAD_ACCESS`` when
another thread tries), so every OpenGL call runs on one private worker thread: any thread may
read, and ``close()`` works from any thread. The hand-off costs well under 0.1 ms per frame.
"""

from __future__ import annotations

import collections
import concurrent.futures
import threading
from collections.abc import Callable

import cv2
import mujoco
import numpy as np

from app.interfaces.camera import Frame
from sim.scene import NoiseSpec

cv2.setNumThreads(1)  # 2 cores: llvmpipe already uses threads (docs/design/vision.md)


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
        *,
        enabled: bool = True,
    ):
        """Args:
        model: Compiled scene.
        data: The world's data (read under ``lock``).
        lock: The world's lock (held by the physics thread while it steps).
        camera_id: Scene camera id.
        resolution: ``(width, height)`` px; at most the model's offscreen buffer.
        noise: Frame-drop rate and latency.
        rng: Returns the world's current generator (replaced on ``reset(seed)``).
        enabled: False: a headless world's camera; ``read()`` returns None, nothing renders.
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
        self.enabled = enabled
        """False in a headless world: no frames, no OpenGL."""
        self._gl = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="sim-gl")
        self._renderer: mujoco.Renderer | None = None
        self._gl_ident: int | None = None
        self._option = mujoco.MjvOption()  # default groups: sites (group 4) stay hidden
        self._queue: collections.deque[Frame] = collections.deque()
        self._index = 0
        self._closed = False

    @property
    def resolution(self) -> tuple[int, int]:
        """``(width, height)`` in px."""
        return self._resolution

    def _on_gl(self, fn, *args):
        """Run ``fn(renderer, *args)`` on the OpenGL thread (creating the renderer once)."""
        if self._closed:
            raise RuntimeError("SimCamera is closed")
        if not self.enabled:
            raise RuntimeError("rendering is disabled (SimWorld(render=False))")
        return self._gl.submit(self._with_renderer, fn, *args).result()

    def _with_renderer(self, fn, *args):
        self._gl_ident = threading.get_ident()
        if self._renderer is None:
            w, h = self._resolution
            try:
                self._renderer = mujoco.Renderer(self._model, height=h, width=w)
            except Exception as exc:  # an EGL/OSMesa failure is not recoverable here
                raise RuntimeError(
                    f"offscreen rendering failed ({exc}); install Mesa "
                    "(scripts/setup-system.sh rendering) or set MUJOCO_GL=osmesa"
                ) from exc
        return fn(self._renderer, *args)

    def _update(self, r: mujoco.Renderer) -> float:
        r.update_scene(self._data, self._camera_id, self._option)
        return float(self._data.time)

    def render_rgb(self) -> tuple[np.ndarray, float]:
        """Render now, without drops or latency: ``((H, W, 3) uint8 RGB, sim time s)``."""
        with self._lock:  # the scene copy needs the data at rest; rendering does not
            stamp = self._on_gl(self._update)
        return self._on_gl(lambda r: r.render()), stamp

    def render_segmentation(self) -> np.ndarray:
        """``(H, W) int32`` geom id per pixel (-1: background), for tests and trackers."""
        with self._lock:
            self._on_gl(self._update)

        def seg(r: mujoco.Renderer) -> np.ndarray:
            r.enable_segmentation_rendering()
            try:
                return r.render()
            finally:
                r.disable_segmentation_rendering()

        out = self._on_gl(seg)
        ids = out[:, :, 0].copy()
        ids[out[:, :, 1] != int(mujoco.mjtObj.mjOBJ_GEOM)] = -1
        return ids

    def read(self) -> Frame | None:
        """The newest frame after latency, or None (dropped, delay line filling, or headless)."""
        if not self.enabled:
            return None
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
        """Free the renderer and its thread; idempotent, from any thread."""
        if self._closed:
            return
        self._closed = True

        if not self.enabled:
            self._gl.shutdown(wait=True)
            return

        def free() -> None:
            if self._renderer is not None:
                self._renderer.close()
                self._renderer = None

        if threading.get_ident() == self._gl_ident:  # the garbage collector ran on the GL thread
            free()
            self._gl.shutdown(wait=False)
            return
        self._gl.submit(free).result()
        self._gl.shutdown(wait=True)

    def __del__(self) -> None:
        # a renderer freed by the garbage collector on another thread hits EGL_BAD_ACCESS
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown: nothing left to free
            pass

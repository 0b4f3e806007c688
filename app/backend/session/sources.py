"""Where the feature points come from each control step.

* :class:`TrackedSource`: a camera and a tracker (the real path, also used on the
  simulator's rendered frames).
* :class:`TruthSource`: the simulator's ground-truth projection plus the scene's pixel
  noise (the headless benchmark mode, ``--no-render``).

Both return a :class:`~app.interfaces.features.FeatureSample` of *all* markers; the engine selects the ones its
goal needs. A sample never carries a guessed point: invalid points are NaN with a status.
"""

from __future__ import annotations

import threading

import numpy as np

from app.interfaces.camera import Camera
from app.interfaces.features import FeatureSample
from app.interfaces.tracker import PointStatus, Tracker


class TrackedSource:
    """Camera frames through a tracker."""

    def __init__(self, camera: Camera, tracker: Tracker) -> None:
        self.camera = camera
        self.tracker = tracker
        self._lock = threading.Lock()

    def sample(self) -> FeatureSample | None:
        """Read the newest frame and track it (thread-safe)."""
        with self._lock:
            frame = self.camera.read()
            if frame is None:
                return None
            result = self.tracker.track(frame)
        return FeatureSample(result.points, result.status, frame.stamp_s, frame, frame.index)

    def close(self) -> None:
        """Close the camera."""
        self.camera.close()


class TruthSource:
    """Ground-truth marker pixels with the scene's pixel noise (simulation only)."""

    def __init__(self, world, rng: np.random.Generator, *, with_frames: bool = False) -> None:
        self.world = world
        self.rng = rng
        self.with_frames = with_frames
        self._index = 0

    def sample(self) -> FeatureSample | None:
        """Noisy true points of the current simulation state; out-of-frame points are invalid."""
        pts = np.array(self.world.noisy_points(self.rng), dtype=float)
        width, height = self.world.resolution
        status = []
        for u, v in pts:
            inside = np.isfinite(u) and np.isfinite(v) and 0 <= u < width and 0 <= v < height
            status.append(PointStatus.OK if inside else PointStatus.OUT_OF_FRAME)
        pts[[s is not PointStatus.OK for s in status]] = np.nan
        frame = self.world.camera.read() if self.with_frames else None
        self._index += 1
        stamp = frame.stamp_s if frame is not None else float(self.world.sim_time_s)
        return FeatureSample(pts, tuple(status), stamp, frame, self._index)

    def close(self) -> None:
        """Nothing to release (the world owns the camera)."""

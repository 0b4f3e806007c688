"""A 3-D sensor as the engine's feature source (``ddpmi run --feedback em|fbg``).

:class:`SensorSource` turns readings of a simulated EM tracker or FBG fibre
(:mod:`sim.sensors`) into :class:`app.interfaces.features.FeatureSample`: ``(M, 3)`` points in mm,
in the sensor's own frame. The controller then runs unchanged on a 3-D overlay feature.
"""

from __future__ import annotations

import numpy as np

from app.interfaces.features import FeatureSample
from app.interfaces.tracker import PointStatus


class SensorSource:
    """Feature samples from a 3-D position sensor (implements ``FeatureSource``)."""

    point_dim = 3
    """Coordinates per point (the engine builds 3-D features for this source)."""
    units = "mm"
    """Unit of the points and of the EDE."""

    def __init__(self, sensor, world, *, with_frames: bool = False) -> None:
        """Args:
        sensor: an object with ``read() -> (M, 3)`` mm, ``names`` and ``kind``
            (:class:`sim.sensors.EMTracker`, :class:`sim.sensors.FBGShapeSensor`).
        world: the :class:`sim.SimWorld` (clock, and the camera for viewers).
        with_frames: also read a camera frame for viewers (never used for control).
        """
        self.sensor = sensor
        self.world = world
        self.kind: str = sensor.kind
        self.names: tuple[str, ...] = tuple(sensor.names)
        self.with_frames = with_frames
        self._index = 0

    def sample(self) -> FeatureSample:
        """One reading; non-finite points are marked LOST (never guessed)."""
        pts = np.asarray(self.sensor.read(), dtype=float)
        ok = np.isfinite(pts).all(axis=1)
        pts[~ok] = np.nan
        status = tuple(PointStatus.OK if v else PointStatus.LOST for v in ok)
        frame = self.world.camera.read() if self.with_frames else None
        self._index += 1
        return FeatureSample(pts, status, float(self.world.sim_time_s), frame, self._index)

    def close(self) -> None:
        """Nothing to release (the world owns the camera)."""

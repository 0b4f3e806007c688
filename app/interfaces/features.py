"""The feature-source protocol: where the engine's feature points come from each step.

A camera with a tracker, the simulator's ground truth or a 3-D sensor: each yields a
:class:`FeatureSample` of *all* markers; the engine selects the ones its goal needs. A
sample never carries a guessed point: invalid points are NaN with a status.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np

from app.interfaces.camera import Frame
from app.interfaces.tracker import PointStatus


class FeatureSample(NamedTuple):
    """Feature points of one frame."""

    points: np.ndarray
    """``(M, 2)`` px (camera), or ``(M, 3)`` mm for a 3-D sensor
    (e.g. the session's sensor source); NaN rows where invalid."""
    status: tuple[PointStatus, ...]
    """Per-point status."""
    stamp_s: float
    """Capture time of the frame, s."""
    frame: Frame | None
    """The frame (None for ground truth)."""
    index: int  # type: ignore[assignment]  # a field named like tuple.index
    """Frame counter (increases by at least one per new sample)."""


class FeatureSource(Protocol):
    """Produces feature samples."""

    def sample(self) -> FeatureSample | None:
        """The newest sample, or None when there is no new frame (dropped or not yet)."""
        ...

    def close(self) -> None:
        """Release the camera (idempotent)."""
        ...

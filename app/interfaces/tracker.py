"""The feature-tracker protocol and its per-point result (pixel conventions:
:mod:`app.interfaces.camera`)."""

from __future__ import annotations

import dataclasses
import enum
from typing import Protocol, runtime_checkable

import numpy as np

from app.interfaces.camera import Frame


class PointStatus(enum.StrEnum):
    """Why a tracked point is or is not valid."""

    OK = "ok"
    LOST = "lost"
    OCCLUDED = "occluded"
    OUT_OF_FRAME = "out_of_frame"
    IMPLAUSIBLE = "implausible"
    UNINITIALISED = "uninitialised"


@dataclasses.dataclass(frozen=True)
class TrackResult:
    """Feature pixels with a validity flag per point; invalid points are never guessed."""

    points: np.ndarray
    """``(M, 2)`` float px ``(u, v)``; rows of invalid points are NaN."""
    status: tuple[PointStatus, ...]
    """One status per point."""
    stamp_s: float
    """Stamp of the frame the points were found in, s."""

    @property
    def valid(self) -> np.ndarray:
        """``(M,) bool``: True where the point was found."""
        return np.array([s is PointStatus.OK for s in self.status], dtype=bool)

    @property
    def all_valid(self) -> bool:
        """True when every point was found."""
        return all(s is PointStatus.OK for s in self.status)


@runtime_checkable
class Tracker(Protocol):
    """Finds the feature points in a frame."""

    @property
    def num_points(self) -> int:
        """``M``, the number of points tracked."""
        ...

    def track(self, frame: Frame) -> TrackResult:
        """Locate every point in ``frame``; unknown points are reported, never guessed."""
        ...

    def reset(self, points: np.ndarray | None = None) -> None:
        """Forget history; optionally (re)initialise at ``points`` ``(M, 2)`` px."""
        ...

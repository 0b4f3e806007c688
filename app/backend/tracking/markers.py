"""Coloured-marker tracker: HSV threshold, windowed centroid, per-point validity.

Each frame, every marker is looked for in a ``roi_px`` window (larger for large blobs)
around its last detection; when that window is empty (or the blob spills out of it) the whole frame
is labelled and the component nearest the last detection is taken. Gates then decide
the status, so that a doubtful detection is reported, never passed on as a position:

* ``OUT_OF_FRAME``: the blob touches the image border (cut off, biased centroid), or the
  marker vanished right after being seen at the border.
* ``OCCLUDED``: no blob although the marker was seen recently, or a blob much smaller than
  the marker's usual area (partial occlusion biases the centroid).
* ``IMPLAUSIBLE``: a jump larger than ``max_jump_px`` per frame, a blob much larger than
  usual (merged with a same-coloured object), two markers closer than
  ``min_separation_px`` (merged), or several candidates and no history to choose.
* ``LOST``: never found since :meth:`MarkerTracker.reset`, or missing for
  ``lost_after_frames`` frames (history is then forgotten and the marker reacquired).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import cv2
import numpy as np

from app.backend.tracking._frames import check_points, check_rgb
from app.backend.tracking.blobs import Blob, find_components, find_in_roi
from app.backend.tracking.color import ColorMarker
from app.interfaces.camera import Frame
from app.interfaces.tracker import PointStatus, TrackResult


@dataclasses.dataclass(frozen=True)
class MarkerTrackerConfig:
    """Windows and gates of :class:`MarkerTracker`."""

    roi_px: int = 48
    """Side of the search window around the last detection, px; for a blob larger than half of
    it, the window grows to the blob's extent plus ``roi_px / 2`` (room for motion)."""
    min_area_px: int = 3
    """Fewest mask pixels that count as a marker (stray pixels are ignored), px."""
    max_area_px: int | None = None
    """Largest blob that can be a marker, px (None: no limit); rejects big same-coloured objects."""
    max_jump_px: float = 40.0
    """Largest plausible motion per frame, px; scale it with the resolution."""
    max_reacquire_px: float = 120.0
    """Cap on the allowed jump after missed frames (``max_jump_px`` per frame since seen), px."""
    min_separation_px: float = 2.0
    """Two markers closer than this have merged: both are IMPLAUSIBLE, px."""
    min_area_fraction: float = 0.5
    """A blob smaller than this fraction of the marker's running area is partly OCCLUDED
    (a sudden partial cover biases the centroid; a slow one is followed by the running area)."""
    max_area_ratio: float = 4.0
    """A blob larger than this multiple of the running area has merged: IMPLAUSIBLE."""
    area_smoothing: float = 0.2
    """Weight of the newest area in the running (exponential) mean, in ``(0, 1]``."""
    lost_after_frames: int = 15
    """Frames without a plausible detection after which a marker is LOST and reacquired afresh."""

    def __post_init__(self) -> None:
        if self.roi_px < 4:
            raise ValueError(f"roi_px must be >= 4, got {self.roi_px}")
        if self.min_area_px < 1:
            raise ValueError(f"min_area_px must be >= 1, got {self.min_area_px}")
        if self.max_area_px is not None and self.max_area_px < self.min_area_px:
            raise ValueError("max_area_px must be >= min_area_px")
        if self.max_jump_px <= 0 or self.max_reacquire_px < self.max_jump_px:
            raise ValueError("need 0 < max_jump_px <= max_reacquire_px")
        if not 0 < self.area_smoothing <= 1:
            raise ValueError(f"area_smoothing must lie in (0, 1], got {self.area_smoothing}")
        if not 0 <= self.min_area_fraction < 1 < self.max_area_ratio:
            raise ValueError("need 0 <= min_area_fraction < 1 < max_area_ratio")
        if self.lost_after_frames < 1:
            raise ValueError(f"lost_after_frames must be >= 1, got {self.lost_after_frames}")


@dataclasses.dataclass
class _History:
    """What the tracker remembers of one marker (mutable, private)."""

    seen: tuple[float, float] | None = None
    """Last measured position (any detection, also a cut-off or partly hidden one), px."""
    at_border: bool = False
    """The last detection touched the image border."""
    missed: int = 0
    """Frames since the last detection."""
    area: float | None = None
    """Running mean area of OK detections, px."""
    extent: int = 0
    """Bounding-box side of the last detection, px."""


def _distance(blob: Blob, point: tuple[float, float]) -> float:
    return math.hypot(blob.u - point[0], blob.v - point[1])


class MarkerTracker:
    """Tracks ``M`` coloured markers; implements :class:`app.interfaces.tracker.Tracker`.

    Args:
        markers: One colour window per feature point, in feature-point order.
        config: Windows and gates.
    """

    def __init__(
        self, markers: Sequence[ColorMarker], config: MarkerTrackerConfig | None = None
    ) -> None:
        if not markers:
            raise ValueError("MarkerTracker needs at least one marker")
        cv2.setNumThreads(1)  # 2-core host: the renderer and the control loop need the other core
        self.markers = tuple(markers)
        self.config = config or MarkerTrackerConfig()
        self._history = [_History() for _ in self.markers]

    @classmethod
    def from_specs(
        cls, specs: Iterable[Any], config: MarkerTrackerConfig | None = None, **color: Any
    ) -> MarkerTracker:
        """From objects with ``name`` and ``rgb`` (``sim.SimWorld.markers``), see
        :meth:`ColorMarker.from_spec`: the specs' own ``hsv`` windows when they carry them and
        ``color`` is empty, else windows from ``rgb`` with ``color`` (``hue_tol``, ``sat_min``,
        ``val_min``)."""
        return cls([ColorMarker.from_spec(s, **color) for s in specs], config)

    @property
    def num_points(self) -> int:
        """``M``, the number of markers."""
        return len(self.markers)

    def reset(self, points: np.ndarray | None = None) -> None:
        """Forget every marker; with ``points`` ``(M, 2)`` px, search near them first (NaN: all)."""
        seeds = None if points is None else check_points(points, self.num_points)
        self._history = [_History() for _ in self.markers]
        if seeds is not None:
            for hist, (u, v) in zip(self._history, seeds, strict=True):
                if not math.isnan(u):
                    hist.seen = (float(u), float(v))

    def track(self, frame: Frame) -> TrackResult:
        """Find every marker in ``frame`` (``(H, W, 3) uint8`` RGB)."""
        rgb = check_rgb(frame)
        hsv_cache: list[np.ndarray] = []

        def full_hsv() -> np.ndarray:  # converted at most once per frame, only if needed
            if not hsv_cache:
                hsv_cache.append(cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV))
            return hsv_cache[0]

        found = [
            self._locate(rgb, full_hsv, m, h)
            for m, h in zip(self.markers, self._history, strict=True)
        ]
        status = [
            self._classify(blob, amb, h)
            for (blob, amb), h in zip(found, self._history, strict=True)
        ]
        self._demote_merged(status, [blob for blob, _ in found])

        points = np.full((self.num_points, 2), np.nan)
        for i, (blob, _) in enumerate(found):
            status[i] = self._commit(self._history[i], blob, status[i])
            if status[i] is PointStatus.OK and blob is not None:
                points[i] = (blob.u, blob.v)
        return TrackResult(points=points, status=tuple(status), stamp_s=frame.stamp_s)

    def _locate(
        self,
        rgb: np.ndarray,
        full_hsv: Callable[[], np.ndarray],
        marker: ColorMarker,
        hist: _History,
    ) -> tuple[Blob | None, bool]:
        """The marker's blob (or None) and whether the choice was ambiguous."""
        cfg = self.config
        if hist.seen is not None:
            size = max(cfg.roi_px, hist.extent + cfg.roi_px // 2)
            roi = find_in_roi(rgb, marker, hist.seen, size=size, min_area=cfg.min_area_px)
            too_big = (
                roi.blob is not None
                and cfg.max_area_px is not None
                and roi.blob.area > cfg.max_area_px
            )
            if roi.blob is not None and not roi.spilled and not too_big:
                return roi.blob, False
        blobs = find_components(
            marker.mask(full_hsv()), min_area=cfg.min_area_px, max_area=cfg.max_area_px
        )
        if not blobs:
            return None, False
        if hist.seen is None:
            return blobs[0], len(blobs) > 1
        return min(blobs, key=lambda b: _distance(b, hist.seen)), False

    def _classify(self, blob: Blob | None, ambiguous: bool, hist: _History) -> PointStatus:
        cfg = self.config
        if blob is None:
            if hist.seen is None:
                return PointStatus.LOST
            return PointStatus.OUT_OF_FRAME if hist.at_border else PointStatus.OCCLUDED
        if ambiguous:
            return PointStatus.IMPLAUSIBLE
        if blob.touches_border:
            return PointStatus.OUT_OF_FRAME
        if hist.seen is not None:
            allowed = min(cfg.max_jump_px * (1 + hist.missed), cfg.max_reacquire_px)
            if _distance(blob, hist.seen) > allowed:
                return PointStatus.IMPLAUSIBLE
        if hist.area is not None:
            if blob.area < cfg.min_area_fraction * hist.area:
                return PointStatus.OCCLUDED
            if blob.area > cfg.max_area_ratio * hist.area:
                return PointStatus.IMPLAUSIBLE
        return PointStatus.OK

    def _demote_merged(self, status: list[PointStatus], blobs: list[Blob | None]) -> None:
        """Two OK markers closer than ``min_separation_px`` are one blob: both IMPLAUSIBLE."""
        ok = [i for i, s in enumerate(status) if s is PointStatus.OK]
        merged: set[int] = set()
        for a_pos, a in enumerate(ok):
            for b in ok[a_pos + 1 :]:
                pa, pb = blobs[a], blobs[b]
                assert pa is not None and pb is not None
                if _distance(pa, (pb.u, pb.v)) < self.config.min_separation_px:
                    merged.update((a, b))
        for i in merged:
            status[i] = PointStatus.IMPLAUSIBLE

    def _commit(self, hist: _History, blob: Blob | None, status: PointStatus) -> PointStatus:
        """Update the marker's history with this frame's outcome; returns the final status.

        A marker without a plausible detection for ``lost_after_frames`` frames becomes
        LOST and its history is forgotten, so that it is reacquired from scratch.
        """
        measured = blob is not None and status in (
            PointStatus.OK,
            PointStatus.OUT_OF_FRAME,
            PointStatus.OCCLUDED,
        )
        if measured:
            assert blob is not None
            hist.seen, hist.at_border, hist.missed = (blob.u, blob.v), blob.touches_border, 0
            hist.extent = blob.extent
            if status is PointStatus.OK:
                a = self.config.area_smoothing
                hist.area = blob.area if hist.area is None else (1 - a) * hist.area + a * blob.area
            return status
        hist.missed += 1
        if status is PointStatus.LOST or hist.missed >= self.config.lost_after_frames:
            hist.seen, hist.at_border, hist.area, hist.missed, hist.extent = None, False, None, 0, 0
            return PointStatus.LOST
        return status

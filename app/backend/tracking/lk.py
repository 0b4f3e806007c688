"""Pyramidal Lucas-Kanade point tracker (the paper's method, for real video).

Points are given once (``reset(points)``, e.g. clicked by the operator) and followed from
frame to frame with OpenCV's ``calcOpticalFlowPyrLK``. A point is kept only if

* LK converged forward (``prev -> next``) and backward (``next -> prev``),
* the forward-backward error :math:`\\lVert p - \\mathrm{LK}_{b}(\\mathrm{LK}_{f}(p))\\rVert`
  is at most ``fb_max_px`` (drift and wrong matches do not come back to where they
  started),
* the mean absolute intensity difference between the two windows is at most
  ``max_error``, and
* the window still looks like the same point did ``appearance_lag_frames`` frames before:
  the normalised cross-correlation

  .. math::

      \\rho = \\frac{\\sum (a - \\bar a)(b - \\bar b)}
                 {\\sqrt{\\sum (a - \\bar a)^2 \\sum (b - \\bar b)^2}}

  of the two windows is at least ``appearance_ncc_min``. Frame to frame, an occluder's edge
  sweeping over a point drags it along (each step is small and consistent, so the
  forward-backward check passes); a few frames apart, the half-covered window no longer
  matches the one before, while a moving, rolling instrument changes its look little.

Otherwise it is LOST (or OUT_OF_FRAME when it left the image) and stays so until
:meth:`LucasKanadeTracker.reset` or a re-detection hook finds it again.
"""

from __future__ import annotations

import collections
import dataclasses
from typing import Literal, Protocol

import cv2
import numpy as np

from app.backend.tracking._frames import check_points, check_rgb
from app.interfaces.camera import Frame
from app.interfaces.tracker import PointStatus, Tracker, TrackResult

_CV_OFFSET = 0.5
"""OpenCV puts pixel centres at integer coordinates; ours are at ``i + 0.5``."""


@dataclasses.dataclass(frozen=True)
class LucasKanadeConfig:
    """Parameters of :class:`LucasKanadeTracker`."""

    win_px: int = 15
    """Side of the LK integration window at each pyramid level, px (odd)."""
    max_level: int = 2
    """Pyramid levels above the full image (0: no pyramid)."""
    iterations: int = 30
    """Most LK iterations per level."""
    epsilon_px: float = 0.01
    """LK stops when an iteration moves the point less than this, px."""
    fb_max_px: float = 0.5
    """Largest forward-backward error of a kept point, px."""
    max_error: float = 25.0
    """Largest mean absolute grey-level difference between the matched windows, ``[0, 255]``."""
    min_eigen: float = 1e-3
    """Smallest minimum eigenvalue of the window's gradient matrix (textureless -> LOST)."""
    appearance_lag_frames: int = 5
    """Frames back to the window the appearance gate compares with (0: no gate)."""
    appearance_ncc_min: float = 0.5
    """Smallest normalised cross-correlation of a kept point's window with its window
    ``appearance_lag_frames`` frames before (``ddpmi bench track``'s occlusion case; no clean,
    noisy or blurred frame of the simulated instruments falls below it: docs/cameras.md)."""
    channel: Literal["gray", "saturation"] = "gray"
    """Image LK runs on: luminance, or HSV saturation (coloured markers on grey tissue)."""

    def __post_init__(self) -> None:
        if self.win_px < 3 or self.win_px % 2 == 0:
            raise ValueError(f"win_px must be odd and >= 3, got {self.win_px}")
        if self.max_level < 0 or self.iterations < 1:
            raise ValueError("need max_level >= 0 and iterations >= 1")
        if self.fb_max_px <= 0 or self.max_error <= 0 or self.epsilon_px <= 0:
            raise ValueError("fb_max_px, max_error and epsilon_px must be > 0")
        if self.appearance_lag_frames < 0 or not -1.0 <= self.appearance_ncc_min <= 1.0:
            raise ValueError("need appearance_lag_frames >= 0 and appearance_ncc_min in [-1, 1]")
        if self.channel not in ("gray", "saturation"):
            raise ValueError(f"channel must be 'gray' or 'saturation', got {self.channel!r}")


class Redetector(Protocol):
    """Finds lost points again (e.g. a colour detector, or a template search)."""

    def __call__(self, frame: Frame, missing: np.ndarray) -> np.ndarray:
        """Positions ``(M, 2)`` px for the points flagged in ``missing`` ``(M,) bool``; NaN rows
        where a point was not found (rows not flagged are ignored)."""
        ...


class TrackerRedetector:
    """Use another :class:`~app.interfaces.tracker.Tracker` (e.g. a ``MarkerTracker``) as the hook.

    Only the points that tracker reports OK are taken.
    """

    def __init__(self, tracker: Tracker) -> None:
        self.tracker = tracker

    def __call__(self, frame: Frame, missing: np.ndarray) -> np.ndarray:
        result = self.tracker.track(frame)
        out = np.array(result.points, dtype=float, copy=True)
        out[~result.valid] = np.nan
        return out


class LucasKanadeTracker:
    """Follows ``num_points`` given points; implements :class:`app.interfaces.tracker.Tracker`.

    Args:
        num_points: ``M``.
        config: LK parameters and gates.
        redetect: Optional hook called with the frame whenever a point is not OK.
    """

    def __init__(
        self,
        num_points: int,
        config: LucasKanadeConfig | None = None,
        redetect: Redetector | None = None,
    ) -> None:
        if num_points < 1:
            raise ValueError(f"num_points must be >= 1, got {num_points}")
        cv2.setNumThreads(1)  # 2-core host: leave the other core to rendering and control
        self.config = config or LucasKanadeConfig()
        self.redetect = redetect
        self._m = num_points
        self._points = np.full((num_points, 2), np.nan)  # ours: pixel centres at i + 0.5
        self._velocity = np.zeros((num_points, 2))  # last frame-to-frame displacement, px
        self._status = [PointStatus.UNINITIALISED] * num_points
        self._prev: np.ndarray | None = None
        # (image, points) of the last frames, for the appearance gate
        self._history: collections.deque[tuple[np.ndarray, np.ndarray]] = collections.deque(
            maxlen=max(1, self.config.appearance_lag_frames)
        )

    @property
    def num_points(self) -> int:
        """``M``, the number of points."""
        return self._m

    def reset(self, points: np.ndarray | None = None) -> None:
        """Start over; ``points`` ``(M, 2)`` px are the positions in the next frame tracked.

        Rows that are NaN (or all rows, with ``points=None``) stay UNINITIALISED until a
        re-detection hook finds them.
        """
        pts = np.full((self._m, 2), np.nan) if points is None else check_points(points, self._m)
        self._points = pts
        self._velocity = np.zeros((self._m, 2))
        self._status = [
            PointStatus.UNINITIALISED if np.isnan(p[0]) else PointStatus.OK for p in pts
        ]
        self._prev = None
        self._history.clear()

    def track(self, frame: Frame) -> TrackResult:
        """Advance every tracked point from the previous frame into ``frame``."""
        image = self._channel(check_rgb(frame))
        height, width = image.shape
        if self._prev is not None and self._prev.shape != image.shape:
            raise ValueError(
                f"frame {frame.index}: size changed from {self._prev.shape[::-1]} to "
                f"{image.shape[::-1]}; reset() the tracker after a resolution change"
            )
        active = np.array([s is PointStatus.OK for s in self._status])
        if self._prev is not None and active.any():
            self._flow(self._prev, image, active)
            self._appearance_gate(image)
        # A given point outside the image is out of frame, never clamped.
        for i in np.flatnonzero([s is PointStatus.OK for s in self._status]):
            u, v = self._points[i]
            if not (0.0 <= u < width and 0.0 <= v < height):
                self._status[i] = PointStatus.OUT_OF_FRAME
        self._redetect(frame)
        self._prev = image
        points = self._points.copy()
        ok = np.array([s is PointStatus.OK for s in self._status])
        points[~ok] = np.nan
        self._points = points.copy()
        if self.config.appearance_lag_frames > 0:
            self._history.append((image, points.copy()))
        return TrackResult(points=points, status=tuple(self._status), stamp_s=frame.stamp_s)

    def _channel(self, rgb: np.ndarray) -> np.ndarray:
        if self.config.channel == "saturation":
            return np.ascontiguousarray(cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)[..., 1])
        return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)

    def _lk(self, a: np.ndarray, b: np.ndarray, pts: np.ndarray) -> tuple[np.ndarray, ...]:
        """One LK pass ``a -> b`` for ``(K, 1, 2) float32`` OpenCV-convention points."""
        cfg = self.config
        criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, cfg.iterations, cfg.epsilon_px)
        nxt, st, err = cv2.calcOpticalFlowPyrLK(
            a,
            b,
            pts,
            None,
            winSize=(cfg.win_px, cfg.win_px),
            maxLevel=cfg.max_level,
            criteria=criteria,
            minEigThreshold=cfg.min_eigen,
        )
        return nxt, st.reshape(-1).astype(bool), err.reshape(-1)

    def _flow(self, prev: np.ndarray, image: np.ndarray, active: np.ndarray) -> None:
        """Forward-backward LK for the active points; failures become LOST or OUT_OF_FRAME."""
        cfg = self.config
        idx = np.flatnonzero(active)
        p0 = (self._points[idx] - _CV_OFFSET).astype(np.float32).reshape(-1, 1, 2)
        p1, st_f, err = self._lk(prev, image, p0)
        p0_back, st_b, _ = self._lk(image, prev, p1)
        fb = np.linalg.norm((p0_back - p0).reshape(-1, 2), axis=1)
        new = p1.reshape(-1, 2).astype(float) + _CV_OFFSET
        height, width = image.shape
        for k, i in enumerate(idx):
            u, v = new[k]
            inside = np.isfinite(u) and 0.0 <= u < width and 0.0 <= v < height
            good = st_f[k] and st_b[k] and fb[k] <= cfg.fb_max_px and err[k] <= cfg.max_error
            if good and inside:
                self._velocity[i] = new[k] - self._points[i]
                self._points[i] = new[k]
                continue
            # Failing with the window reaching the edge (at the point's last position moved on
            # by its last displacement) is the point leaving the image.
            pu, pv = self._points[i] + self._velocity[i]
            at_edge = min(pu, pv, width - pu, height - pv) < cfg.win_px / 2
            leaving = (np.isfinite(u) and not inside) or at_edge
            self._status[i] = PointStatus.OUT_OF_FRAME if leaving else PointStatus.LOST
            self._points[i] = np.nan

    def _appearance_gate(self, image: np.ndarray) -> None:
        """LOST for every OK point whose window no longer correlates with its window
        ``appearance_lag_frames`` frames before (skipped until that many frames are held)."""
        cfg = self.config
        if cfg.appearance_lag_frames == 0 or len(self._history) < cfg.appearance_lag_frames:
            return
        old_image, old_points = self._history[0]  # same size: track() refuses a change
        for i, status in enumerate(self._status):
            if status is not PointStatus.OK or not np.all(np.isfinite(old_points[i])):
                continue
            then = _window(old_image, old_points[i], cfg.win_px)
            now = _window(image, self._points[i], cfg.win_px)
            if _ncc(then, now) < cfg.appearance_ncc_min:
                self._status[i] = PointStatus.LOST
                self._points[i] = np.nan

    def _redetect(self, frame: Frame) -> None:
        missing = np.array([s is not PointStatus.OK for s in self._status])
        if self.redetect is None or not missing.any():
            return
        found = np.asarray(self.redetect(frame, missing), dtype=float)
        if found.shape != (self._m, 2):
            raise ValueError(f"redetect hook returned shape {found.shape}, expected ({self._m}, 2)")
        height, width = frame.image.shape[:2]
        for i in np.flatnonzero(missing):
            u, v = found[i]
            if np.isfinite(u) and np.isfinite(v) and 0.0 <= u < width and 0.0 <= v < height:
                self._points[i] = (u, v)
                self._velocity[i] = 0.0
                self._status[i] = PointStatus.OK


def _window(image: np.ndarray, point_px: np.ndarray, side_px: int) -> np.ndarray:
    """The ``side_px``² window centred on ``point_px`` (our pixel-centre convention), float."""
    centre = (float(point_px[0]) - _CV_OFFSET, float(point_px[1]) - _CV_OFFSET)
    return cv2.getRectSubPix(image, (side_px, side_px), centre).astype(np.float64)


def _ncc(a: np.ndarray, b: np.ndarray) -> float:
    """Normalised cross-correlation of two equal windows (0 when either is uniform)."""
    a, b = a - a.mean(), b - b.mean()
    norm = float(np.sqrt((a * a).sum() * (b * b).sum()))
    return float((a * b).sum()) / norm if norm > 0.0 else 0.0

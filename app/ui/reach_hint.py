"""Where a click can go: the region the tip has shown it reaches, and a warning for a
target far outside it before anything moves.

Built from the tip positions the camera saw during the session (every new frame), as their
convex hull. A click farther than :attr:`ReachHint.margin_px` outside it, once the hull is
large enough to mean something, is held: the operator is warned and the same click again
(within :attr:`ReachHint.confirm_px` and :attr:`ReachHint.confirm_s`) sends it anyway.
"""

from __future__ import annotations

import dataclasses
import threading

import cv2
import numpy as np

#: Visited positions are kept on a grid of this size, px (a long session stays small).
CELL_PX = 2.0


@dataclasses.dataclass
class _Pending:
    u: float
    v: float
    t: float


class ReachHint:
    """Visited tip positions, their hull, and the far-click check (thread-safe)."""

    def __init__(
        self,
        resolution: tuple[int, int],
        *,
        margin_frac: float = 0.3,
        min_area_frac: float = 0.005,
        confirm_s: float = 8.0,
    ) -> None:
        width, height = resolution
        self.margin_px = margin_frac * width
        """A click this far outside the hull (px) is warned about."""
        self.min_area_px2 = min_area_frac * width * height
        """The hull means something once its area reaches this, px² (before: no hint)."""
        self.confirm_s = confirm_s
        """The same click again within this long sends it, s."""
        self.confirm_px = 0.05 * width
        """... and within this distance of the first, px."""
        self._cells: set[tuple[int, int]] = set()
        self._hull: np.ndarray | None = None
        self._pending: dict[str, _Pending] = {}
        self._lock = threading.Lock()

    def add(self, u: float, v: float) -> None:
        """A tip position the camera saw, px."""
        if not (np.isfinite(u) and np.isfinite(v)):
            return
        cell = (int(u // CELL_PX), int(v // CELL_PX))
        with self._lock:
            if cell in self._cells:
                return
            self._cells.add(cell)
            if len(self._cells) >= 3:
                pts = (np.array(list(self._cells), np.float32) + 0.5) * CELL_PX
                self._hull = cv2.convexHull(pts).reshape(-1, 2)

    def clear(self) -> None:
        """A new session: nothing seen yet."""
        with self._lock:
            self._cells.clear()
            self._hull, self._pending = None, {}

    def hull(self) -> np.ndarray | None:
        """The visited region's outline ``(K, 2)`` px once it means something, else None."""
        with self._lock:
            hull = self._hull
        if hull is None or cv2.contourArea(hull) < self.min_area_px2:
            return None
        return hull.copy()

    def holds(self, source: str) -> bool:
        """A target click of ``source`` is held, waiting for its confirmation."""
        with self._lock:
            return source in self._pending

    def outside_px(self, u: float, v: float) -> float | None:
        """How far ``(u, v)`` lies outside the region, px (0 inside; None: no region yet)."""
        hull = self.hull()
        if hull is None:
            return None
        signed = cv2.pointPolygonTest(hull.astype(np.float32), (float(u), float(v)), True)
        return max(0.0, -float(signed))

    def check(self, source: str, u: float, v: float, now: float) -> str | None:
        """None when a target click at ``(u, v)`` may be sent; else the warning to show (the
        click is held until the same click comes again)."""
        far = self.outside_px(u, v)
        with self._lock:
            pending = self._pending.pop(source, None)
            if far is None or far <= self.margin_px:
                return None
            if (
                pending is not None
                and now - pending.t <= self.confirm_s
                and np.hypot(u - pending.u, v - pending.v) <= self.confirm_px
            ):
                return None  # confirmed
            self._pending[source] = _Pending(u, v, now)
        return (
            f"({u:.0f}, {v:.0f}) is {far:.0f} px outside the region the tip has reached so far"
            f" (dashed outline): it may be unreachable. Click the same spot again within"
            f" {self.confirm_s:.0f} s to send it anyway."
        )

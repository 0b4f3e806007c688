"""The live camera image in the scene, with its overlays, refreshed by the GUI thread.

One shared scene node for every browser (the frame is JPEG-encoded once per update).
Reads only what the engine publishes: the newest feature sample (frame + points), the
goal, the waypoints and the no-go regions.
"""

from __future__ import annotations

import collections
import threading
from typing import Any

import numpy as np
import viser

from app.backend.rerun_log.geometry import circumcircle, shape_points
from app.ui.overlay import OverlayData, render_overlay
from app.ui.pixel import ImagePlane

IMAGE_NODE = "/camera/image"


def placeholder(resolution: tuple[int, int]) -> np.ndarray:
    """A dark grey frame shown until the camera delivers one."""
    width, height = resolution
    return np.full((height, width, 3), 40, dtype=np.uint8)


def tip_index(parts: Any) -> int | None:
    """Index of the tip marker in the feature sample, or None."""
    tip = parts.roles.get("tip", ())
    return int(tip[0]) if len(tip) else None


def overlay_for(engine: Any, sample: Any, trace: np.ndarray | None, draft=()) -> OverlayData:
    """Overlay data of the live view from the engine's published state."""
    parts = engine.parts
    goal, waypoints, nogo = engine.goal, list(engine.waypoints), tuple(engine.nogo)
    points = valid = circle = circle_pts = None
    if sample is not None:
        points = np.asarray(sample.points, dtype=float)
        valid = np.array([getattr(s, "value", s) == "ok" for s in sample.status], dtype=bool)
        if goal is not None and goal.role == "curvature":
            idx = list(parts.roles.get("curvature", ()))
            if len(idx) >= 3 and np.all(valid[idx]):
                circle_pts = shape_points(points[idx])
                circle = circumcircle(*circle_pts)
    target = None
    if goal is not None and goal.kind == "target":
        target = (float(goal.gamma_d[0]), float(goal.gamma_d[1]))
    wps = tuple((float(w.gamma_d[0]), float(w.gamma_d[1])) for w in waypoints if w.kind == "target")
    return OverlayData(
        points=points,
        valid=valid,
        tip_index=tip_index(parts),
        target=target,
        waypoints=wps,
        trace=trace,
        circle=circle,
        circle_points=circle_pts,
        nogo=nogo,
        draft=tuple(draft),
    )


class LiveImage:
    """Owns the image node, the trajectory trace and the operator's draft marks."""

    def __init__(self, server: viser.ViserServer, resolution: tuple[int, int], *, scale: int,
                 jpeg_quality: int, trace_points: int) -> None:  # fmt: skip
        self.server = server
        self.scale = scale
        self.jpeg_quality = jpeg_quality
        self._trace: collections.deque[tuple[float, float]] = collections.deque(maxlen=trace_points)
        self._lock = threading.Lock()
        self._draft: tuple[tuple[float, float], ...] = ()
        self._last_key: tuple | None = None
        self.frames_sent = 0
        """Images actually sent to the browsers (identical frames are not resent)."""
        self.plane = ImagePlane(resolution)
        self.handle = self._add_node(placeholder(resolution))

    def _add_node(self, image: np.ndarray) -> viser.ImageHandle:
        w, h = self.plane.render_size
        return self.server.scene.add_image(
            IMAGE_NODE, image, w, h, format="jpeg", jpeg_quality=self.jpeg_quality,
            cast_shadow=False, receive_shadow=False,
            wxyz=self.plane.wxyz, position=self.plane.position)  # fmt: skip

    def reset(self, resolution: tuple[int, int]) -> None:
        """A new session: forget the trace; rebuild the node if the resolution changed."""
        with self._lock:
            self._trace.clear()
            self._draft = ()
            self._last_key = None
        if tuple(resolution) != self.plane.resolution:
            self.plane = ImagePlane(tuple(resolution))
            self.handle.remove()
            self.handle = self._add_node(placeholder(self.plane.resolution))

    def set_draft(self, points: tuple[tuple[float, float], ...]) -> None:
        """Marks of the operator's pending clicks (a waypoint list, a no-go corner)."""
        with self._lock:
            self._draft = tuple(points)
            self._last_key = None

    def refresh(self, engine: Any) -> bool:
        """Draw and push the newest frame if anything changed; True when an image was sent."""
        sample = engine.latest_sample()
        frame = None if sample is None or sample.frame is None else sample.frame
        goal = engine.goal
        key = (
            None if sample is None else sample.index,
            None if goal is None else (goal.kind, goal.gamma_d),
            tuple(w.gamma_d for w in engine.waypoints),
            tuple(engine.nogo),
            self._draft,
        )
        if key == self._last_key:
            return False
        tip = tip_index(engine.parts)
        with self._lock:
            if sample is not None and key[0] != (self._last_key or (None,))[0] and tip is not None:
                p = np.asarray(sample.points, dtype=float)
                if tip < len(p) and np.all(np.isfinite(p[tip])):
                    self._trace.append((float(p[tip, 0]), float(p[tip, 1])))
            trace = np.asarray(self._trace, dtype=float) if self._trace else None
            draft = self._draft
            self._last_key = key
        image = frame.image if frame is not None else placeholder(self.plane.resolution)
        if image.shape[1::-1] != self.plane.resolution:
            return False  # a frame of the previous session; the next tick has the new one
        before = self.handle._data
        self.handle.image = render_overlay(image, overlay_for(engine, sample, trace, draft),
                                           scale=self.scale)  # fmt: skip
        # viser sends nothing when the JPEG bytes did not change (a still scene).
        if self.handle._data is before:
            return False
        self.frames_sent += 1
        return True

"""The live camera image in the scene, with its overlays, refreshed by the GUI thread.

One shared scene node for every browser (the frame is JPEG-encoded once per update).
Reads only what the engine publishes: the newest feature sample (frame + points), the
goal, the waypoints, the path and the no-go regions.

Each camera frame is drawn and encoded once, when it arrives. A change of the overlay alone
(a new goal, a draft mark) redraws the current frame only when no newer frame is due, i.e.
when the last one is older than :attr:`LiveImage.stale_s` (a still or lockstep camera);
with a live camera the next frame shows it.
"""

from __future__ import annotations

import collections
import dataclasses
import threading
import time
from typing import Any

import numpy as np
import viser

from app.backend.engine.snapshot import EngineSnapshot
from app.backend.goals.goal import GoalError, goal_indices
from app.backend.goals.shape_fit import fitted_arcs
from app.backend.rerun_log.geometry import circumcircle, shape_points
from app.ui.jacobian_arrows import jacobian_arrows
from app.ui.overlay import OverlayData, render_overlay
from app.ui.pixel import ImagePlane
from app.ui.reach_hint import ReachHint

IMAGE_NODE = "/camera/image"


def placeholder(resolution: tuple[int, int]) -> np.ndarray:
    """A dark grey frame shown until the camera delivers one."""
    width, height = resolution
    return np.full((height, width, 3), 40, dtype=np.uint8)


def tip_index(roles: dict[str, tuple[int, ...]]) -> int | None:
    """Index of the tip marker in the feature sample, or None."""
    tip = roles.get("tip", ())
    return int(tip[0]) if len(tip) else None


def _shape_fit(goal: Any, roles: dict, points: np.ndarray, valid: np.ndarray) -> tuple:
    """``(circle, circle_points, arcs)`` of the goal's body points (None, None, () if none)."""
    if goal is None or goal.kind not in ("curvature", "radius", "s_shape", "mixed"):
        return None, None, ()
    try:
        idx = list(goal_indices(goal, roles))
    except GoalError:
        return None, None, ()
    if goal.kind in ("curvature", "radius"):
        if len(idx) < 3 or not np.all(valid[idx]):
            return None, None, ()
        pts = shape_points(points[idx])
        return circumcircle(*pts), pts, ()
    body = np.where(valid[idx, None], points[idx], np.nan)
    arcs = tuple(np.asarray(a["points"], dtype=float) for a in fitted_arcs(goal.kind, body))
    shown = body[1:] if goal.kind == "mixed" else body  # mixed: [tip, c1, c2, c3]
    return None, shown, arcs


def _goal_target(goal: Any) -> tuple[float, float] | None:
    """The tip pixel a goal asks for (a target, a path's current point, a mixed goal's tip)."""
    if goal is None or goal.kind not in ("target", "mixed"):
        return None
    return float(goal.gamma_d[0]), float(goal.gamma_d[1])


def _arrows(snap: EngineSnapshot, points: Any, valid: Any) -> tuple:
    """Ĵ's arrows at the tip as this frame shows it (none while the tip is not tracked)."""
    tip = tip_index(snap.roles)
    if points is None or tip is None or tip >= len(points) or not valid[tip]:
        return ()
    return jacobian_arrows(snap, points[tip])


def overlay_for(
    snap: EngineSnapshot,
    sample: Any,
    trace: np.ndarray | None,
    draft=(),
    draft_path: bool = False,
    reach: np.ndarray | None = None,
) -> OverlayData:
    """Overlay data of the live view from one snapshot of the engine.

    In a 3-D sensor session (points in mm) no point is drawn: they are not pixels.
    """
    goal, waypoints, nogo = snap.goal, snap.waypoints, snap.nogo
    points = valid = circle = circle_pts = None
    arcs: tuple = ()
    if sample is not None and np.shape(sample.points)[-1] == 2:
        points = np.asarray(sample.points, dtype=float)
        valid = np.array([getattr(s, "value", s) == "ok" for s in sample.status], dtype=bool)
        circle, circle_pts, arcs = _shape_fit(goal, snap.roles, points, valid)
    path = snap.path
    route = None if path is None or path.units != "px" else np.asarray(path.points, dtype=float)
    wps = tuple((float(w.gamma_d[0]), float(w.gamma_d[1])) for w in waypoints if w.kind == "target")
    return OverlayData(
        points=points,
        valid=valid,
        tip_index=tip_index(snap.roles),
        target=_goal_target(goal),
        waypoints=wps,
        trace=None if points is None else trace,
        circle=circle,
        circle_points=circle_pts,
        arcs=arcs,
        path=route,
        nogo=nogo,
        draft=tuple(draft),
        draft_path=draft_path,
        arrows=_arrows(snap, points, valid),
        reach=None if points is None else reach,
    )


class LiveImage:
    """Owns the image node, the trajectory trace and the operator's draft marks."""

    def __init__(
        self,
        server: viser.ViserServer,
        resolution: tuple[int, int],
        *,
        scale: int,
        jpeg_quality: int,
        trace_points: int,
        stale_s: float = 0.25,
    ) -> None:
        self.server = server
        self.scale = scale
        self.jpeg_quality = jpeg_quality
        self.stale_s = stale_s
        """An overlay change redraws the current frame once it is this old, s (a newer frame
        would show the change otherwise; the camera runs at 25 Hz)."""
        self._trace: collections.deque[tuple[float, float]] = collections.deque(maxlen=trace_points)
        self._lock = threading.Lock()
        self._draft: tuple[tuple[float, float], ...] = ()
        self._draft_path = False
        self._last_index: int | None | bool = False  # False: nothing drawn yet
        self._last_overlay: tuple | None = None
        self._drawn_at = -np.inf
        self._seen: dict[int, tuple[float, float]] = {}  # last valid position per point, px
        self._seen_names: tuple[str, ...] | None = ()
        self.frames_sent = 0
        """Images actually sent to the browsers (identical frames are not resent)."""
        self.frames_encoded = 0
        """Images drawn and JPEG-encoded."""
        self.redraws = 0
        """Encodes of a camera frame that was already encoded (its overlay changed while no
        newer frame came)."""
        self.last_drawn: tuple[OverlayData, np.ndarray] | None = None
        """What was drawn last: the overlay data and the image (upscaled frame with the
        overlays, before encoding), assigned together."""
        self.plane = ImagePlane(resolution)
        self.reach = ReachHint(resolution)
        """Where the tip has been this session (the far-click warning reads it)."""
        self.handle = self._add_node(placeholder(resolution))

    def _add_node(self, image: np.ndarray) -> viser.ImageHandle:
        w, h = self.plane.render_size
        return self.server.scene.add_image(
            IMAGE_NODE,
            image,
            w,
            h,
            format="jpeg",
            jpeg_quality=self.jpeg_quality,
            cast_shadow=False,
            receive_shadow=False,
            wxyz=self.plane.wxyz,
            position=self.plane.position,
        )

    def reset(self, resolution: tuple[int, int]) -> None:
        """A new session: forget the trace; rebuild the node if the resolution changed."""
        with self._lock:
            self._trace.clear()
            self._draft, self._draft_path = (), False
            self._last_index, self._last_overlay = False, None
        self.reach = ReachHint(tuple(resolution))
        if tuple(resolution) != self.plane.resolution:
            self.plane = ImagePlane(tuple(resolution))
            self.handle.remove()
            self.handle = self._add_node(placeholder(self.plane.resolution))

    def _mark_lost(self, snap: EngineSnapshot, data: OverlayData) -> OverlayData:
        """A lost point (NaN in the sample: never guessed) is drawn as a red cross where it
        was last seen, so the operator sees which one to pick again."""
        if data.points is None or data.valid is None:
            return data
        if self._seen_names is None:  # just picked here: the picks are where they were seen
            self._seen_names = snap.marker_names
        elif snap.marker_names != self._seen_names:  # a new pick elsewhere: other points
            self._seen, self._seen_names = {}, snap.marker_names
        pts = np.array(data.points, dtype=float)
        for i, (p, ok) in enumerate(zip(pts, data.valid, strict=False)):
            if ok and np.all(np.isfinite(p)):
                self._seen[i] = (float(p[0]), float(p[1]))
            elif not ok and i in self._seen:
                pts[i] = self._seen[i]
        return dataclasses.replace(data, points=pts)

    def seed_points(self, points: tuple[tuple[float, float], ...]) -> None:
        """Points this console just picked: a point lost at once is marked where it was picked."""
        with self._lock:
            self._seen = {i: (float(u), float(v)) for i, (u, v) in enumerate(points)}
            self._seen_names = None

    def set_draft(self, points: tuple[tuple[float, float], ...], *, path: bool = False) -> None:
        """Marks of the operator's pending clicks; ``path``: joined by a line."""
        with self._lock:  # the next frame shows it (or the status tick, on a still camera)
            self._draft, self._draft_path = tuple(points), bool(path)

    @staticmethod
    def _overlay_key(snap: EngineSnapshot) -> tuple:
        goal = snap.goal
        return (
            None if goal is None else (goal.kind, goal.gamma_d),
            tuple(w.gamma_d for w in snap.waypoints),
            snap.nogo,
            id(snap.path),
        )

    def refresh(self, snap: EngineSnapshot, now: float | None = None) -> bool:
        """Draw and push the newest frame when it is new, or when only the overlay changed
        and the frame is stale (see the module docstring); True when an image was sent.

        Args:
            snap: the engine's state (its newest sample is drawn).
            now: monotonic time, s (None: now).
        """
        now = time.monotonic() if now is None else now
        sample = snap.sample
        index = None if sample is None else sample.index
        overlay = (*self._overlay_key(snap), self._draft, self._draft_path)
        new_frame = index != self._last_index
        if not new_frame and (overlay == self._last_overlay or now - self._drawn_at < self.stale_s):
            return False
        frame = None if sample is None else sample.frame
        image = frame.image if frame is not None else placeholder(self.plane.resolution)
        if image.shape[1::-1] != self.plane.resolution:
            return False  # a frame of the previous session; the next tick has the new one
        tip = tip_index(snap.roles)
        with self._lock:
            p = None if sample is None else np.asarray(sample.points, dtype=float)
            if new_frame and p is not None and p.shape[-1] == 2 and tip is not None:
                if tip < len(p) and np.all(np.isfinite(p[tip])):
                    self._trace.append((float(p[tip, 0]), float(p[tip, 1])))
                    self.reach.add(float(p[tip, 0]), float(p[tip, 1]))
            trace = np.asarray(self._trace, dtype=float) if self._trace else None
            draft, draft_path = self._draft, self._draft_path
        self.redraws += not new_frame and self._last_index is not False
        self._last_index, self._last_overlay, self._drawn_at = index, overlay, now
        data = self._mark_lost(
            snap, overlay_for(snap, sample, trace, draft, draft_path, self.reach.hull())
        )
        drawn = render_overlay(image, data, scale=self.scale)
        self.last_drawn = (data, drawn)
        before = self.handle._data
        self.handle.image = drawn
        self.frames_encoded += 1
        # viser sends nothing when the JPEG bytes did not change (a still scene).
        if self.handle._data is before:
            return False
        self.frames_sent += 1
        return True

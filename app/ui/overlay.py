"""Overlays drawn into the camera image: features, target, waypoints, trace, shape fits, path,
no-go regions.

Drawn server-side into the pixels (OpenCV, sub-pixel fixed point) so that what the
operator sees is exactly registered with what the click mapping uses. The frame is first
upscaled by an integer factor so that thin lines stay legible; coordinates stay in the
camera's pixel units ``(u, v)`` (pixel ``i`` covers ``[i, i + 1)``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import cv2
import numpy as np

from app.backend.rerun_log.geometry import Circle

_SHIFT = 4  # cv2 fixed-point bits: coordinates in 1/16 px
_ONE = 1 << _SHIFT

#: RGB colours.
TRACKED = (40, 220, 60)
LOST = (230, 40, 40)
TIP = (255, 230, 0)
TARGET = (255, 60, 200)
WAYPOINT = (255, 150, 40)
TRACE = (0, 200, 255)
CIRCLE = (120, 160, 255)
#: Fitted arcs of a shape goal, per segment (base segment first).
ARCS = (CIRCLE, (90, 230, 190))
PATH = (200, 110, 255)
NOGO = (255, 40, 40)
DRAFT = (255, 255, 255)
#: Ĵ arrows, one colour per joint (none of them a marker's).
JOINTS = ((255, 40, 40), (255, 140, 0), (255, 255, 255), (150, 60, 255), (120, 80, 40))
REACH = (235, 245, 255)


@dataclasses.dataclass(frozen=True)
class OverlayData:
    """Everything drawn over one frame (camera px)."""

    points: np.ndarray | None = None
    """Tracked features ``(M, 2)``; NaN rows are not drawn."""
    valid: np.ndarray | None = None
    """``(M,) bool``: tracked (green) or lost (red cross at the last value, if finite)."""
    tip_index: int | None = None
    """Which point is the tip (drawn larger)."""
    target: tuple[float, float] | None = None
    """Image-plane target of the tip."""
    waypoints: tuple[tuple[float, float], ...] = ()
    """Targets still to visit after :attr:`target`, in order."""
    trace: np.ndarray | None = None
    """Past tip positions ``(K, 2)``, oldest first."""
    circle: Circle | None = None
    """Fitted circle through the curvature points (shape mode)."""
    circle_points: np.ndarray | None = None
    """The body points the circle or the arcs are fitted to ``(P, 2)``."""
    arcs: tuple[np.ndarray, ...] = ()
    """Fitted arcs of an S-shape (one per segment) or mixed goal, each ``(n, 2)`` px."""
    path: np.ndarray | None = None
    """The moving target's route ``(K, 2)`` px (its current point is :attr:`target`)."""
    nogo: tuple[tuple[float, float, float, float], ...] = ()
    """No-go rectangles ``(u_min, v_min, u_max, v_max)``."""
    draft: tuple[tuple[float, float], ...] = ()
    """Operator clicks not sent yet (a waypoint list, a no-go corner, a mixed tip, a path)."""
    draft_path: bool = False
    """Join the draft marks by a line (a path being drawn)."""
    caption: str = ""
    """Text in the top-left corner (e.g. ``"REPLAY step 120"``)."""
    arrows: tuple[tuple[tuple[float, float], tuple[float, float]], ...] = ()
    """Ĵ at the tip: per joint, from the tip to where steps of that joint move it
    (:mod:`app.ui.jacobian_arrows`)."""
    reach: np.ndarray | None = None
    """Outline ``(K, 2)`` px of the region the tip has reached (:mod:`app.ui.reach_hint`)."""


def _fx(u: float, v: float, scale: int) -> tuple[int, int]:
    """Camera px (continuous) -> cv2 fixed-point index coordinates of the upscaled image."""
    return round((u * scale - 0.5) * _ONE), round((v * scale - 0.5) * _ONE)


def _finite(p: Sequence[float]) -> bool:
    return bool(np.all(np.isfinite(np.asarray(p, dtype=float))))


def _cross(img: np.ndarray, p: Sequence[float], size: float, colour, scale: int, t: int) -> None:
    u, v = float(p[0]), float(p[1])
    d = size / scale
    for a, b in (((u - d, v), (u + d, v)), ((u, v - d), (u, v + d))):
        cv2.line(img, _fx(*a, scale), _fx(*b, scale), colour, t, cv2.LINE_AA, _SHIFT)


def _x(img: np.ndarray, p: Sequence[float], size: float, colour, scale: int, t: int) -> None:
    u, v = float(p[0]), float(p[1])
    d = size / scale
    for a, b in (((u - d, v - d), (u + d, v + d)), ((u - d, v + d), (u + d, v - d))):
        cv2.line(img, _fx(*a, scale), _fx(*b, scale), colour, t, cv2.LINE_AA, _SHIFT)


def _polyline(img: np.ndarray, pts: np.ndarray, colour, scale: int, t: int) -> None:
    """An open polyline through the finite rows of ``pts`` ``(K, 2)`` camera px."""
    q = [
        _fx(u, v, scale) for u, v in np.asarray(pts, dtype=float).reshape(-1, 2) if _finite((u, v))
    ]
    if len(q) > 1:
        cv2.polylines(img, [np.array(q, np.int32)], False, colour, t, cv2.LINE_AA, _SHIFT)


def _dashed(
    img: np.ndarray, pts: np.ndarray, colour, scale: int, t: int, dash: float = 4.0
) -> None:
    """A dashed polyline through ``pts`` ``(K, 2)`` camera px (dashes ``dash`` px long)."""
    pts = np.asarray(pts, dtype=float).reshape(-1, 2)
    for a, b in zip(pts[:-1], pts[1:], strict=False):
        n = max(1, int(np.hypot(*(b - a)) // dash))
        for k in range(0, n, 2):
            p, q = a + (b - a) * k / n, a + (b - a) * min(k + 1, n) / n
            cv2.line(img, _fx(*p, scale), _fx(*q, scale), colour, t, cv2.LINE_AA, _SHIFT)


def render_overlay(frame: np.ndarray, data: OverlayData, scale: int = 2) -> np.ndarray:
    """A new ``(H*scale, W*scale, 3) uint8`` image: ``frame`` upscaled with ``data`` drawn on it.

    Args:
        frame: ``(H, W, 3) uint8`` RGB camera image.
        data: what to draw (camera px).
        scale: integer upscale factor (1 keeps the size).
    """
    if frame.ndim != 3 or frame.shape[2] != 3:
        raise ValueError(f"frame must be (H, W, 3), got {frame.shape}")
    img = np.ascontiguousarray(
        cv2.resize(frame, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
        if scale != 1
        else frame.copy()
    )
    s, t = scale, max(1, scale)
    for r in data.nogo:
        a, b = _fx(r[0], r[1], s), _fx(r[2], r[3], s)
        shade = img.copy()
        cv2.rectangle(shade, a, b, NOGO, -1, cv2.LINE_AA, _SHIFT)
        cv2.addWeighted(shade, 0.25, img, 0.75, 0, dst=img)
        cv2.rectangle(img, a, b, NOGO, t, cv2.LINE_AA, _SHIFT)
    if data.reach is not None and len(data.reach) >= 3:
        _dashed(img, np.vstack([data.reach, data.reach[:1]]), REACH, s, t)
    if data.trace is not None:
        _polyline(img, data.trace, TRACE, s, t)
    if data.path is not None and len(data.path):
        _polyline(img, data.path, PATH, s, t)
        start = np.asarray(data.path, dtype=float)[0]
        if _finite(start):
            cv2.circle(img, _fx(*start, s), 3 * s * _ONE, PATH, t, cv2.LINE_AA, _SHIFT)
    for i, arc in enumerate(data.arcs):
        _polyline(img, arc, ARCS[i % len(ARCS)], s, t + 1)
    if data.circle is not None:
        c = data.circle
        centre = _fx(float(c.center[0]), float(c.center[1]), s)
        radius = round(c.radius * s * _ONE)
        if 0 < radius < 2**28:
            cv2.circle(img, centre, radius, CIRCLE, t, cv2.LINE_AA, _SHIFT)
    if data.circle_points is not None:
        for p in np.asarray(data.circle_points, dtype=float):
            if _finite(p):
                cv2.circle(img, _fx(*p, s), 3 * s * _ONE, CIRCLE, t, cv2.LINE_AA, _SHIFT)
    chain = ([data.target] if data.target is not None else []) + list(data.waypoints)
    for i, p in enumerate(chain):
        if not _finite(p):
            continue
        colour = TARGET if i == 0 else WAYPOINT
        cv2.circle(img, _fx(*p, s), 5 * s * _ONE, colour, t, cv2.LINE_AA, _SHIFT)
        _cross(img, p, 8 * s, colour, s, t)
        if i > 0:
            cv2.putText(
                img,
                str(i),
                (round(p[0] * s) + 6 * s, round(p[1] * s) - 4 * s),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.35 * s,
                colour,
                t,
                cv2.LINE_AA,
            )
    if data.draft_path and len(data.draft) > 1:
        _polyline(img, np.asarray(data.draft, dtype=float), DRAFT, s, t)
    for i, p in enumerate(data.draft):
        # A path's vertices are dense: small marks, only its start labelled.
        _x(img, p, (3 if data.draft_path else 5) * s, DRAFT, s, t)
        if data.draft_path and i > 0:
            continue
        label = "start" if data.draft_path else f"d{i + 1}"
        cv2.putText(
            img,
            label,
            (round(p[0] * s) + 5 * s, round(p[1] * s) + 10 * s),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.3 * s,
            DRAFT,
            t,
            cv2.LINE_AA,
        )
    if data.points is not None:
        pts = np.asarray(data.points, dtype=float).reshape(-1, 2)
        valid = (
            np.ones(len(pts), bool) if data.valid is None else np.asarray(data.valid, dtype=bool)
        )
        for i, (p, ok) in enumerate(zip(pts, valid, strict=False)):
            if not _finite(p):
                continue
            if not ok:
                _x(img, p, 4 * s, LOST, s, t)
                continue
            big = i == data.tip_index
            colour = TIP if big else TRACKED
            cv2.circle(
                img, _fx(*p, s), (4 if big else 3) * s * _ONE, colour, t, cv2.LINE_AA, _SHIFT
            )
    for j, (a, b) in enumerate(data.arrows):
        if not (_finite(a) and _finite(b)):
            continue
        colour = JOINTS[j % len(JOINTS)]
        if np.hypot(b[0] - a[0], b[1] - a[1]) >= 1.0:
            cv2.arrowedLine(
                img, _fx(*a, s), _fx(*b, s), colour, t, cv2.LINE_AA, _SHIFT, tipLength=0.25
            )
        cv2.putText(
            img,
            str(j + 1),
            (round(b[0] * s) + 2 * s, round(b[1] * s) - 2 * s),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.3 * s,
            colour,
            max(1, t // 2),
            cv2.LINE_AA,
        )
    if data.caption:
        cv2.putText(
            img,
            data.caption,
            (5 * s, 12 * s),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.3 * s,
            (255, 255, 255),
            max(1, t // 2),
            cv2.LINE_AA,
        )
    return img

"""Overlays are drawn where the click mapping says the pixels are."""

from __future__ import annotations

import numpy as np
import pytest

from app.backend.rerun_log.geometry import Circle
from app.ui import overlay as ov


def _frame() -> np.ndarray:
    return np.full((240, 320, 3), 60, np.uint8)


def _near(img: np.ndarray, x: float, y: float, colour, r: int = 3) -> bool:
    """True when ``colour`` appears within ``r`` px of the (upscaled) point."""
    xi, yi = int(round(x)), int(round(y))
    patch = img[max(0, yi - r) : yi + r + 1, max(0, xi - r) : xi + r + 1].reshape(-1, 3).astype(int)
    return bool(np.any(np.all(np.abs(patch - np.asarray(colour)) < 40, axis=1)))


def test_target_waypoints_and_points_are_drawn_at_their_pixels():
    data = ov.OverlayData(
        points=np.array([[50.0, 60.0], [np.nan, np.nan], [200.0, 100.0]]),
        valid=np.array([True, False, True]),
        tip_index=2,
        target=(120.5, 80.5),
        waypoints=((30.0, 200.0),),
    )
    img = ov.render_overlay(_frame(), data, scale=2)
    assert img.shape == (480, 640, 3)
    assert _near(img, 2 * 120.5, 2 * 80.5, ov.TARGET)  # the cross through the target's centre
    assert _near(img, 2 * 30.0, 2 * 200.0, ov.WAYPOINT)
    assert _near(img, 2 * 200.0 + 8, 2 * 100.0, ov.TIP)  # the tip's ring (radius 4 px)
    assert _near(img, 2 * 50.0 + 6, 2 * 60.0, ov.TRACKED)
    assert not _near(img, 2 * 300.0, 2 * 20.0, ov.TARGET, r=10)  # nothing drawn elsewhere


def test_nogo_region_is_shaded_and_the_circle_passes_through_its_points():
    pts = np.array([[100.0, 120.0], [160.0, 60.0], [220.0, 120.0]])
    data = ov.OverlayData(
        nogo=((10.0, 10.0, 60.0, 50.0),),
        circle=Circle(np.array([160.0, 120.0]), 60.0),
        circle_points=pts,
    )
    img = ov.render_overlay(_frame(), data, scale=2).astype(int)
    inside, outside = img[40:90, 40:100], img[300:350, 500:560]
    assert inside[..., 0].mean() > outside[..., 0].mean() + 20  # red tint inside the no-go box
    for p in pts:
        assert _near(img.astype(np.uint8), 2 * p[0], 2 * p[1], ov.CIRCLE)


def test_scale_one_keeps_the_frame_and_bad_frames_are_refused():
    frame = _frame()
    out = ov.render_overlay(frame, ov.OverlayData(caption="REPLAY"), scale=1)
    assert out.shape == frame.shape and out is not frame
    with pytest.raises(ValueError, match="frame must be"):
        ov.render_overlay(np.zeros((240, 320), np.uint8), ov.OverlayData())

"""ColorMarker: HSV windows from colours, the red hue wrap, input errors."""

from __future__ import annotations

from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from app.backend.tracking.color import ColorMarker, rgb_to_hsv


def hsv_pixels(hues: list[int], s: int = 255, v: int = 200) -> np.ndarray:
    return np.array([[[h, s, v] for h in hues]], np.uint8)


def test_windows_match_the_vision_notes():
    assert rgb_to_hsv((0, 255, 0)) == (60, 255, 255)
    green = ColorMarker.from_rgb("m1", (0.0, 1.0, 0.0))  # MuJoCo-style floats
    assert (green.hue_lo, green.hue_hi, green.wraps) == (52, 68, False)
    red = ColorMarker.from_rgb("tip", (230, 0, 0))
    assert (red.hue_lo, red.hue_hi, red.wraps) == (172, 8, True)
    assert ColorMarker.from_rgb("x", (1.0, 1.0, 0.0)) == ColorMarker.from_rgb("x", (255, 255, 0))


def test_red_window_wraps_through_zero():
    red = ColorMarker.from_rgb("tip", (255, 0, 0))
    mask = red.mask(hsv_pixels([176, 179, 0, 3, 8, 9, 90, 171]))[0]
    assert list(mask > 0) == [True, True, True, True, True, False, False, False]


def test_saturation_and_value_floors_reject_tissue_and_shadow():
    red = ColorMarker.from_rgb("tip", (255, 0, 0))
    tissue = cv2.cvtColor(np.uint8([[[153, 82, 77]]]), cv2.COLOR_RGB2HSV)  # desaturated phantom
    shadow = hsv_pixels([0], s=255, v=40)
    assert not red.mask(tissue).any() and not red.mask(shadow).any()
    assert red.mask(hsv_pixels([0], s=200, v=120)).all()


def test_bad_colours_and_windows_are_refused_with_reasons():
    with pytest.raises(ValueError, match="nearly grey"):
        ColorMarker.from_rgb("g", (0.5, 0.5, 0.5))
    with pytest.raises(ValueError, match="three finite"):
        ColorMarker.from_rgb("g", (1.0, 0.0))
    with pytest.raises(ValueError, match=r"\[0, 1\] or \[0, 255\]"):
        ColorMarker.from_rgb("g", (300, 0, 0))
    with pytest.raises(ValueError, match="hue_lo"):
        ColorMarker("g", hue_lo=180, hue_hi=10)
    with pytest.raises(TypeError, match=r"\.name and \.rgb"):
        ColorMarker.from_spec(object())


def test_a_specs_own_hsv_windows_are_used_when_present():
    """Shaped like ``sim.MarkerSpec``: rgb plus its cv2.inRange windows (red wraps)."""
    windows = (((0, 150, 60), (10, 255, 255)), ((170, 150, 60), (180, 255, 255)))
    spec = SimpleNamespace(name="tip", rgb=(1.0, 0.0, 0.0), hsv=windows)
    tip = ColorMarker.from_spec(spec)
    assert (tip.hue_lo, tip.hue_hi, tip.sat_min, tip.val_min) == (170, 10, 150, 60)
    assert ColorMarker.from_spec(spec, hue_tol=5).hue_lo == 175  # explicit options: from rgb
    green = ColorMarker.from_hsv_ranges("m1", [((50, 150, 60), (70, 255, 255))])
    assert (green.hue_lo, green.hue_hi) == (50, 70)
    with pytest.raises(ValueError, match="wrap through hue 0"):
        ColorMarker.from_hsv_ranges(
            "x", [((0, 150, 60), (10, 255, 255)), ((100, 150, 60), (120, 255, 255))]
        )

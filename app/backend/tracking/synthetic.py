"""Synthetic frames with coloured bands at known centres (tests and cost figures).

The background is a smooth, low-saturation texture (tissue-like, below the trackers'
saturation floor); each band is a filled ellipse drawn with sub-pixel precision and a
brightness gradient (shading changes value, not hue). Centres are in the convention of
:mod:`app.interfaces.camera` (pixel ``i`` covers ``[i, i + 1)``); OpenCV's drawing functions
put pixel centres at integers, hence the ``-0.5`` below.
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from app.interfaces.camera import Frame

_SHIFT = 4
"""Fractional bits of OpenCV's sub-pixel drawing (1/16 px)."""

MARKER_RGB: dict[str, tuple[int, int, int]] = {
    "m1": (0, 200, 0),
    "m2": (0, 0, 230),
    "m3": (230, 230, 0),
    "tip": (230, 0, 0),
}
"""The simulator's band colours (docs/design/vision.md): green, blue, yellow, red tip."""


@dataclasses.dataclass(frozen=True)
class Band:
    """One coloured band seen side-on: a filled ellipse."""

    center: tuple[float, float]
    """``(u, v)`` px, pixel-centre convention of :mod:`app.interfaces.camera`."""
    rgb: tuple[int, int, int]
    """Colour, ``[0, 255]`` each."""
    half_length_px: float = 6.0
    """Semi-axis along the band, px."""
    half_width_px: float = 3.0
    """Semi-axis across the band, px."""
    angle_deg: float = 0.0
    """Rotation of the long axis from the image's ``u`` axis, degrees (clockwise on screen)."""


def textured_background(width: int, height: int, seed: int = 0) -> np.ndarray:
    """``(height, width, 3) uint8`` RGB: blurred noise, pinkish grey, saturation < 90."""
    rng = np.random.default_rng(seed)
    noise = rng.normal(0.0, 1.0, (height, width)).astype(np.float32)
    fine = cv2.GaussianBlur(noise, (0, 0), 1.5)
    coarse = cv2.GaussianBlur(noise, (0, 0), 6.0)
    lum = 120.0 + 60.0 * fine / (fine.std() + 1e-9) + 40.0 * coarse / (coarse.std() + 1e-9)
    lum = np.clip(lum, 30.0, 225.0)
    tint = np.array([1.0, 0.82, 0.80], np.float32)  # pale pink: hue ~ 0, low saturation
    return np.clip(lum[..., None] * tint, 0, 255).astype(np.uint8)


def draw_bands(image: np.ndarray, bands: list[Band]) -> np.ndarray:
    """A copy of ``image`` with ``bands`` drawn on it, shaded along their length."""
    out = image.copy()
    for band in bands:
        mask = np.zeros(out.shape[:2], np.uint8)
        center = tuple(int(round((c - 0.5) * (1 << _SHIFT))) for c in band.center)
        axes = (
            int(round(band.half_length_px * (1 << _SHIFT))),
            int(round(band.half_width_px * (1 << _SHIFT))),
        )
        cv2.ellipse(mask, center, axes, band.angle_deg, 0, 360, 255, -1, cv2.LINE_8, _SHIFT)
        ys, xs = np.nonzero(mask)
        if xs.size == 0:
            continue
        # Shading 0.75..1.0 across the band: value changes, hue and saturation do not.
        t = np.cos(np.deg2rad(band.angle_deg)) * (xs - band.center[0])
        t += np.sin(np.deg2rad(band.angle_deg)) * (ys - band.center[1])
        shade = 0.875 + 0.125 * np.clip(t / max(band.half_length_px, 1e-9), -1, 1)
        out[ys, xs] = np.clip(np.outer(shade, band.rgb), 0, 255).astype(np.uint8)
    return out


def marker_frame(
    width: int,
    height: int,
    bands: list[Band],
    *,
    seed: int = 0,
    stamp_s: float = 0.0,
    index: int = 0,
    background: np.ndarray | None = None,
) -> Frame:
    """A :class:`Frame` with ``bands`` on a textured background (or on ``background``)."""
    base = textured_background(width, height, seed) if background is None else background
    return Frame(image=draw_bands(base, bands), stamp_s=stamp_s, index=index)


def textured_patch(size: int, seed: int = 1) -> np.ndarray:
    """``(size, size, 3) uint8`` RGB: a high-contrast speckle texture for optical-flow tests."""
    rng = np.random.default_rng(seed)
    noise = cv2.GaussianBlur(rng.normal(0.0, 1.0, (size, size)).astype(np.float32), (0, 0), 1.2)
    lum = np.clip(128.0 + 70.0 * noise / (noise.std() + 1e-9), 0, 255)
    return np.repeat(lum[..., None], 3, axis=2).astype(np.uint8)

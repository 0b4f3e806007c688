"""A coloured marker as an HSV window, and its binary mask.

OpenCV's 8-bit HSV: hue ``H`` in ``[0, 180)`` (degrees / 2), saturation ``S`` and value
``V`` in ``[0, 255]``. A hue window ``[hue_lo, hue_hi]`` with ``hue_lo > hue_hi`` wraps
through 0 (red: ``[172, 8]`` is ``172..179 ∪ 0..8``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import cv2
import numpy as np

HUE_PERIOD = 180
"""OpenCV's 8-bit hue range is ``[0, 180)``."""


def rgb_to_hsv(rgb: Sequence[float]) -> tuple[int, int, int]:
    """OpenCV 8-bit HSV of one colour.

    Args:
        rgb: ``(r, g, b)``, either floats in ``[0, 1]`` (MuJoCo ``rgba`` style; used when
            every component is ``<= 1``) or integers in ``[0, 255]``.

    Returns:
        ``(h, s, v)`` with ``h`` in ``[0, 180)`` and ``s, v`` in ``[0, 255]``.

    Raises:
        ValueError: not three finite components in range.
    """
    values = np.asarray(rgb, dtype=float).reshape(-1)
    if values.shape != (3,) or not np.all(np.isfinite(values)):
        raise ValueError(f"colour must be three finite numbers (r, g, b), got {rgb!r}")
    if np.any(values < 0) or np.any(values > 255):
        raise ValueError(f"colour components must lie in [0, 1] or [0, 255], got {rgb!r}")
    if np.all(values <= 1.0):
        values = values * 255.0
    pixel = np.round(values).astype(np.uint8).reshape(1, 1, 3)
    h, s, v = cv2.cvtColor(pixel, cv2.COLOR_RGB2HSV)[0, 0]
    return int(h), int(s), int(v)


@dataclasses.dataclass(frozen=True)
class ColorMarker:
    """One coloured marker: the HSV window whose pixels belong to it."""

    name: str
    """Marker name (the simulator's ``MarkerSpec.name``, e.g. ``"tip"``)."""
    hue_lo: int
    """Lowest hue in the window, OpenCV units ``[0, 180)``."""
    hue_hi: int
    """Highest hue in the window, ``[0, 180)``; below ``hue_lo``: the window wraps through 0."""
    sat_min: int = 150
    """Minimum saturation, ``[0, 255]``; rejects desaturated tissue and specular highlights."""
    val_min: int = 60
    """Minimum value (brightness), ``[0, 255]``; rejects dark shadows whose hue is noise."""

    def __post_init__(self) -> None:
        for field, value in (("hue_lo", self.hue_lo), ("hue_hi", self.hue_hi)):
            if not 0 <= value < HUE_PERIOD:
                raise ValueError(f"ColorMarker {self.name!r}: {field}={value} not in [0, 180)")
        for field, value in (("sat_min", self.sat_min), ("val_min", self.val_min)):
            if not 0 <= value <= 255:
                raise ValueError(f"ColorMarker {self.name!r}: {field}={value} not in [0, 255]")

    @property
    def wraps(self) -> bool:
        """True when the hue window crosses 0 (red)."""
        return self.hue_lo > self.hue_hi

    @classmethod
    def from_rgb(
        cls,
        name: str,
        rgb: Sequence[float],
        *,
        hue_tol: int = 8,
        sat_min: int = 150,
        val_min: int = 60,
    ) -> ColorMarker:
        """The window ``hue(rgb) ± hue_tol`` for a saturated marker colour.

        Args:
            name: Marker name.
            rgb: The marker's colour, floats in ``[0, 1]`` or integers in ``[0, 255]``.
            hue_tol: Half-width of the hue window, OpenCV hue units (2 degrees each).
            sat_min: Saturation floor; lowered to 60 % of the colour's own saturation
                when the marker itself is less saturated than that.
            val_min: Value floor.

        Raises:
            ValueError: a grey colour (no hue) or a tolerance outside ``[0, 89]``.
        """
        if not 0 <= hue_tol < HUE_PERIOD // 2:
            raise ValueError(f"hue_tol must lie in [0, 89], got {hue_tol}")
        h, s, _ = rgb_to_hsv(rgb)
        if s < 64:
            raise ValueError(
                f"marker {name!r}: colour {tuple(rgb)} is nearly grey (saturation {s}/255); "
                "a colour tracker needs a saturated marker"
            )
        return cls(
            name=name,
            hue_lo=(h - hue_tol) % HUE_PERIOD,
            hue_hi=(h + hue_tol) % HUE_PERIOD,
            sat_min=min(sat_min, int(0.6 * s)),
            val_min=val_min,
        )

    @classmethod
    def from_hsv_ranges(cls, name: str, ranges: Sequence[Sequence[Sequence[int]]]) -> ColorMarker:
        """From ``cv2.inRange`` windows ``((h, s, v) lower, (h, s, v) upper)``, OR-ed.

        One window, or two that together wrap through hue 0 (``[0, hi]`` and ``[lo, 180]``).

        Raises:
            ValueError: windows that are not one hue interval.
        """
        windows = [(tuple(int(x) for x in lo), tuple(int(x) for x in hi)) for lo, hi in ranges]
        if not 1 <= len(windows) <= 2 or any(len(lo) != 3 or len(hi) != 3 for lo, hi in windows):
            raise ValueError(f"marker {name!r}: expected one or two (lower, upper) HSV triples")
        sat_min = max(lo[1] for lo, _ in windows)
        val_min = max(lo[2] for lo, _ in windows)
        if len(windows) == 1:
            ((lo, hi),) = windows
            return cls(name, lo[0], min(hi[0], HUE_PERIOD - 1), sat_min, val_min)
        low, high = sorted(windows, key=lambda w: w[0][0])
        if low[0][0] != 0 or high[1][0] < HUE_PERIOD - 1:
            raise ValueError(f"marker {name!r}: two HSV windows must wrap through hue 0")
        return cls(name, high[0][0], low[1][0], sat_min, val_min)

    @classmethod
    def from_spec(cls, spec: Any, **kwargs: Any) -> ColorMarker:
        """Build from an object with ``name`` and ``rgb`` (the simulator's ``MarkerSpec``).

        If the spec also carries its own ``cv2.inRange`` windows as ``hsv`` and no keyword
        arguments are given, those windows are used (the simulator knows its rendering);
        otherwise the window is derived from ``rgb`` by :meth:`from_rgb` with ``kwargs``.
        """
        try:
            name, rgb = spec.name, spec.rgb
        except AttributeError as exc:
            raise TypeError(f"marker spec needs .name and .rgb attributes, got {spec!r}") from exc
        ranges = getattr(spec, "hsv", None)
        if ranges and not kwargs:
            return cls.from_hsv_ranges(str(name), ranges)
        return cls.from_rgb(str(name), rgb, **kwargs)

    def mask(self, hsv: np.ndarray) -> np.ndarray:
        """Binary mask (255 inside the window) of an ``(h, w, 3) uint8`` HSV image."""
        if not self.wraps:
            lo = np.array([self.hue_lo, self.sat_min, self.val_min], np.uint8)
            hi = np.array([self.hue_hi, 255, 255], np.uint8)
            return cv2.inRange(hsv, lo, hi)
        upper = cv2.inRange(
            hsv,
            np.array([self.hue_lo, self.sat_min, self.val_min], np.uint8),
            np.array([HUE_PERIOD - 1, 255, 255], np.uint8),
        )
        lower = cv2.inRange(
            hsv,
            np.array([0, self.sat_min, self.val_min], np.uint8),
            np.array([self.hue_hi, 255, 255], np.uint8),
        )
        return cv2.bitwise_or(upper, lower)

"""Coloured marker bands on the robots: colours, roles and the HSV windows that find them.

Every band is a flat-shaded, fully saturated primary or secondary colour (rgb channels are
0 or 1, emission 1), so the rendered pixels have exactly that colour whatever the lighting:
each channel that is 0 stays 0 and each channel that is 1 saturates. That makes a colour
mask equal to the rendered band (see docs/design/vision.md).

Hues are 30 OpenCV units apart (OpenCV hue runs 0..180): red 0, yellow 30, green 60,
cyan 90, blue 120, magenta 150 (magenta is the roll stripe on the shaft, never a marker).
Phantoms in the scenes are desaturated (HSV saturation < 0.5, i.e. < 128 of 255) so they
never pass the ``S > 150`` gate of the windows below.
"""

from __future__ import annotations

import dataclasses

#: OpenCV hue (0..180) of each colour name used for bands.
HUE: dict[str, int] = {
    "red": 0,
    "yellow": 30,
    "green": 60,
    "cyan": 90,
    "blue": 120,
    "magenta": 150,
}

#: Linear rgb (0..1) of each colour name.
RGB: dict[str, tuple[float, float, float]] = {
    "red": (1.0, 0.0, 0.0),
    "yellow": (1.0, 1.0, 0.0),
    "green": (0.0, 1.0, 0.0),
    "cyan": (0.0, 1.0, 1.0),
    "blue": (0.0, 0.0, 1.0),
    "magenta": (1.0, 0.0, 1.0),
}

HUE_HALF_WIDTH = 10
"""Half width of a hue window, OpenCV hue units (neighbours are 30 apart, so windows never overlap)."""
SAT_MIN = 150
"""Minimum HSV saturation (0..255) of a marker pixel; phantoms stay below 128."""
VAL_MIN = 60
"""Minimum HSV value (0..255) of a marker pixel (rejects dark shading and background)."""

HsvRange = tuple[tuple[int, int, int], tuple[int, int, int]]
"""``(lower, upper)`` HSV bounds for ``cv2.inRange`` (OpenCV units: H 0..180, S and V 0..255)."""


def hsv_ranges(colour: str) -> tuple[HsvRange, ...]:
    """The ``cv2.inRange`` windows of ``colour``; OR them (red wraps around hue 0).

    Args:
        colour: A key of :data:`HUE`.

    Returns:
        One or two ``(lower, upper)`` HSV triples.
    """
    hue = HUE[colour]
    lo, hi = hue - HUE_HALF_WIDTH, hue + HUE_HALF_WIDTH
    if lo < 0:
        return (
            ((0, SAT_MIN, VAL_MIN), (hi, 255, 255)),
            ((180 + lo, SAT_MIN, VAL_MIN), (180, 255, 255)),
        )
    return (((lo, SAT_MIN, VAL_MIN), (hi, 255, 255)),)


@dataclasses.dataclass(frozen=True)
class MarkerSpec:
    """One coloured band on the robot's flexible section and its ground-truth point."""

    name: str
    """Marker name, e.g. ``"m1"`` or ``"tip"``; the MuJoCo site is ``marker_<name>``."""
    rgb: tuple[float, float, float]
    """Band colour, linear rgb 0..1 (fully saturated, see the module docstring)."""
    role: str
    """``"tip"`` for the distal band, ``"body"`` for the others."""
    colour: str
    """Colour name (a key of :data:`HUE`)."""
    fraction: float
    """Arc-length position of the band centre along the flexible section, 0 (base) .. 1 (tip)."""
    hsv: tuple[HsvRange, ...]
    """``cv2.inRange`` windows that select this band (OR them); see :func:`hsv_ranges`."""

    @property
    def site(self) -> str:
        """Name of the MuJoCo site on the axis at the band centre."""
        return f"marker_{self.name}"


def make_marker(name: str, colour: str, fraction: float, role: str = "body") -> MarkerSpec:
    """Build a :class:`MarkerSpec` from a colour name."""
    return MarkerSpec(
        name=name,
        rgb=RGB[colour],
        role=role,
        colour=colour,
        fraction=fraction,
        hsv=hsv_ranges(colour),
    )

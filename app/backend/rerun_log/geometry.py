r"""Overlay geometry: the circle through three image points (shape mode).

For points :math:`p_1, p_2, p_3` with :math:`a = p_2 - p_1`, :math:`b = p_3 - p_1` and
:math:`d = 2\,(a_u b_v - a_v b_u)`, the circumcentre relative to :math:`p_1` is

.. math::

    c = \frac{1}{d}\big(b_v\|a\|^2 - a_v\|b\|^2,\; a_u\|b\|^2 - b_u\|a\|^2\big),
    \qquad r = \|c\|

(radius in px; the curvature is :math:`κ = 1/r`). Collinear points (:math:`d → 0`) have no
circle.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Circle(NamedTuple):
    """A circle in the image."""

    center: np.ndarray
    """``(2,)`` px ``(u, v)``."""
    radius: float
    """px."""


def circumcircle(
    p1: np.ndarray, p2: np.ndarray, p3: np.ndarray, *, max_radius: float = 1e5
) -> Circle | None:
    """The circle through three points, or None when they are (nearly) collinear or invalid.

    Args:
        p1, p2, p3: ``(2,)`` px each.
        max_radius: radii above this (px) count as collinear.
    """
    p1, p2, p3 = (np.asarray(p, dtype=np.float64) for p in (p1, p2, p3))
    a, b = p2 - p1, p3 - p1
    d = 2.0 * (a[0] * b[1] - a[1] * b[0])
    if not np.isfinite(d) or d == 0.0:
        return None
    aa, bb = a @ a, b @ b
    c = np.array([b[1] * aa - a[1] * bb, a[0] * bb - b[0] * aa]) / d
    r = float(np.hypot(*c))
    if not np.isfinite(r) or r > max_radius:
        return None
    return Circle(p1 + c, r)


def shape_points(points: np.ndarray) -> np.ndarray:
    """The three points the curvature feature uses: all of them when ``M == 3``, else the
    first, middle and last, ``(3, 2)`` px."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(pts) < 3:
        raise ValueError(f"shape mode needs 3 points, got {len(pts)}")
    return pts if len(pts) == 3 else pts[[0, len(pts) // 2, len(pts) - 1]]


def circle_polyline(circle: Circle, segments: int = 96) -> np.ndarray:
    """A closed polyline approximating ``circle``, ``(segments + 1, 2)`` px."""
    t = np.linspace(0.0, 2.0 * np.pi, segments + 1)
    return circle.center + circle.radius * np.stack([np.cos(t), np.sin(t)], axis=1)

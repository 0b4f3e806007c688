"""Feature points the operator picks on the image: their names, roles and parsing.

Points are picked along the instrument from base to tip: the **last** is the tip (a target
goal needs 1), the first three are the curvature points (a shape goal needs 3), five make an
S-shape, and a mixed goal uses the tip and the curvature points.
"""

from __future__ import annotations

import math

import numpy as np

MAX_POINTS = 8
"""Most points an operator may pick."""


class PointsError(ValueError):
    """Malformed or out-of-image feature points."""


def point_names(n: int) -> tuple[str, ...]:
    """``("p1", ..., "pn")``; with one point it is the tip."""
    return ("tip",) if n == 1 else tuple(f"p{i + 1}" for i in range(n))


def picked_roles(n: int) -> dict[str, tuple[int, ...]]:
    """Goal roles of ``n`` points picked base to tip (see the module docstring)."""
    if n == 0:
        return {}
    roles: dict[str, tuple[int, ...]] = {"tip": (n - 1,), "all": tuple(range(n))}
    if n >= 3:
        roles["curvature"] = (0, 1, 2)
        roles["mixed"] = (n - 1, 0, 1, 2)
    if n >= 5:
        roles["s_shape"] = (0, 1, 2, 3, 4)
    return roles


def check_points(
    points: object, resolution: tuple[int, int] | None = None
) -> tuple[tuple[float, float], ...]:
    """``((u, v), ...)`` px, finite, 1..MAX_POINTS of them, inside the image when its
    ``(width, height)`` is given; raises :class:`PointsError` saying what is wrong."""
    try:
        pts = tuple((float(p[0]), float(p[1])) for p in points)  # type: ignore[attr-defined]
        if any(len(p) != 2 for p in points):  # type: ignore[attr-defined]
            raise TypeError
    except (TypeError, ValueError, IndexError):
        raise PointsError(f"feature points must be (u, v) pairs in px, got {points!r}") from None
    if not 1 <= len(pts) <= MAX_POINTS:
        raise PointsError(f"pick 1 to {MAX_POINTS} feature points, got {len(pts)}")
    for u, v in pts:
        if not (math.isfinite(u) and math.isfinite(v)):
            raise PointsError(f"feature point ({u}, {v}) is not finite")
        if resolution is not None and not (0 <= u < resolution[0] and 0 <= v < resolution[1]):
            raise PointsError(
                f"feature point ({u:g}, {v:g}) px is outside the "
                f"{resolution[0]}x{resolution[1]} image"
            )
    return pts


def parse_points(text: str) -> tuple[tuple[float, float], ...]:
    """``"u,v;u,v;..."`` px -> points (base to tip); raises :class:`PointsError`."""
    try:
        pts = [tuple(float(x) for x in item.split(",")) for item in text.split(";") if item.strip()]
    except ValueError:
        raise PointsError(f"--points must be 'u,v;u,v;...' in px, got {text!r}") from None
    if any(len(p) != 2 for p in pts):
        raise PointsError(f"--points must be 'u,v;u,v;...' in px, got {text!r}")
    return check_points(np.asarray(pts, dtype=float) if pts else [])

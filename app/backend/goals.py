"""Operator goals and the feature functions they imply.

A goal fixes three things the controller needs: which tracked markers feed Γ (their
*role*: the tip, or three body points), the feature function Γ(v), and Γd. Goals of the
same kind share one controller, so a new target keeps the learned Ĵ; a goal of another
kind (another N) starts a fresh estimate.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from app.control.features import Curvature, FeatureFunction, Overlay, RadiusOfCurvature


class GoalError(ValueError):
    """A goal that cannot be accepted (outside the image, not finite, out of range)."""


@dataclasses.dataclass(frozen=True)
class Goal:
    """One operator goal."""

    kind: str
    """``"target"`` (tip overlay), ``"curvature"`` (κ, 1/px) or ``"radius"`` (1/κ, px)."""
    gamma_d: tuple[float, ...]
    """Γd in the feature's unit."""
    role: str
    """Marker role whose points feed Γ: ``"tip"`` or ``"curvature"``."""

    @property
    def gamma_d_array(self) -> np.ndarray:
        """Γd as a float array."""
        return np.asarray(self.gamma_d, dtype=float)

    def feature(self) -> FeatureFunction:
        """A fresh feature function for this goal's kind."""
        if self.kind == "target":
            return Overlay(num_points=1)
        if self.kind == "curvature":
            return Curvature()
        if self.kind == "radius":
            return RadiusOfCurvature()
        raise GoalError(f"unknown goal kind {self.kind!r}")

    def describe(self) -> str:
        """Short human-readable text for event logs."""
        if self.kind == "target":
            return f"target ({self.gamma_d[0]:.1f}, {self.gamma_d[1]:.1f}) px"
        if self.kind == "radius":
            return f"radius of curvature {self.gamma_d[0]:.1f} px"
        return f"curvature {self.gamma_d[0]:.5f} 1/px"


def _finite(*xs: float) -> bool:
    return all(isinstance(x, int | float) and math.isfinite(x) for x in xs)


def target_goal(u: float, v: float, resolution: tuple[int, int]) -> Goal:
    """Tip overlay goal at pixel ``(u, v)``.

    Raises:
        GoalError: when the pixel is not finite or outside the ``(width, height)`` image.
    """
    width, height = resolution
    if not _finite(u, v):
        raise GoalError(f"target must be finite numbers, got ({u!r}, {v!r})")
    if not (0.0 <= u < width and 0.0 <= v < height):
        raise GoalError(
            f"target ({u:.1f}, {v:.1f}) px is outside the {width}x{height} image"
            f" (u in [0, {width}), v in [0, {height}))"
        )
    return Goal("target", (float(u), float(v)), "tip")


def waypoint_goals(points: Sequence[Sequence[float]], resolution: tuple[int, int]) -> list[Goal]:
    """A list of tip targets, each validated like :func:`target_goal`."""
    if len(points) == 0:
        raise GoalError("a waypoint list needs at least one point")
    goals = []
    for i, p in enumerate(points):
        if len(p) != 2:
            raise GoalError(f"waypoint {i} must be (u, v), got {p!r}")
        try:
            goals.append(target_goal(float(p[0]), float(p[1]), resolution))
        except GoalError as exc:
            raise GoalError(f"waypoint {i}: {exc}") from None
    return goals


#: Radii outside this range cannot be told apart from straight or from a kink in 320 px images.
RADIUS_RANGE_PX = (5.0, 5000.0)


def curvature_goal(*, radius_px: float | None = None, kappa: float | None = None) -> Goal:
    """Shape goal from a radius of curvature (px) or a curvature κ (1/px); exactly one.

    Both become a radius goal Γd = 1/κd (px), so that ε keeps its unit.

    Raises:
        GoalError: when both or neither is given, or the value is not finite or out of range.
    """
    if (radius_px is None) == (kappa is None):
        raise GoalError("give exactly one of radius_px or kappa")
    lo, hi = RADIUS_RANGE_PX
    if radius_px is not None:
        if not _finite(radius_px) or not lo <= radius_px <= hi:
            raise GoalError(f"radius_px must be a number in [{lo:g}, {hi:g}] px, got {radius_px!r}")
        return Goal("radius", (float(radius_px),), "curvature")
    assert kappa is not None
    if not _finite(kappa) or not 1.0 / hi <= kappa <= 1.0 / lo:
        raise GoalError(f"kappa must be a number in [{1 / hi:g}, {1 / lo:g}] 1/px, got {kappa!r}")
    # Controlled as the radius 1/κ, as in the paper's shape experiments: ε then stays in px.
    return Goal("radius", (1.0 / float(kappa),), "curvature")

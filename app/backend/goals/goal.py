"""Operator goals and the feature functions they imply.

A goal fixes three things the controller needs: which tracked markers feed Γ (their
*role*: the tip, or three body points), the feature function Γ(v), and Γd. Goals of the
same kind share one controller, so a new target keeps the learned Ĵ; a goal of another
kind (another N) starts a fresh estimate.

EDE per kind (the unit of ε): ``target`` ‖tip − target‖ px; ``radius`` |R − Rd| px;
``s_shape`` ‖κ − κd‖ of the two segment curvatures, 1/kpx (per 1000 px); ``mixed``
√(Δu² + Δv² + (w Δκ)²) px, the curvature weighted by w px per 1/kpx; ``position3d``
‖p − pd‖ mm in the sensor's frame. Goals with their own unit carry their own ε.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from app.control.features import Curvature, FeatureFunction, Overlay, RadiusOfCurvature
from app.control.shape_features import KPX, SShape, mixed_feature


class GoalError(ValueError):
    """A goal that cannot be accepted (outside the image, not finite, out of range)."""


@dataclasses.dataclass(frozen=True)
class Goal:
    """One operator goal."""

    kind: str
    """``"target"`` (tip overlay), ``"curvature"`` (κ, 1/px), ``"radius"`` (1/κ, px),
    ``"s_shape"`` (two signed curvatures, 1/kpx), ``"mixed"`` (tip px and κ 1/kpx) or
    ``"position3d"`` (a 3-D sensor point, mm)."""
    gamma_d: tuple[float, ...]
    """Γd in the feature's unit."""
    role: str
    """Marker role whose points feed Γ: ``"tip"``, ``"curvature"``, ``"s_shape"`` or
    ``"mixed"`` (the tip, then the curvature points; see :func:`goal_indices`)."""
    eps: float | None = None
    """Convergence threshold ε in this goal's EDE unit; None: the session's ε (px)."""
    weights: tuple[float, ...] | None = None
    """Per-component weights of the weighted step and of the EDE ‖diag(w) e‖; None: none."""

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
        if self.kind == "s_shape":
            return SShape()
        if self.kind == "mixed":
            return mixed_feature()
        if self.kind == "position3d":
            return Overlay(num_points=1, point_dim=3)
        raise GoalError(f"unknown goal kind {self.kind!r}")

    @property
    def unit(self) -> str:
        """Unit of this goal's EDE (and ε)."""
        return {"s_shape": "1/kpx", "position3d": "mm", "curvature": "1/px"}.get(self.kind, "px")

    @property
    def point_dim(self) -> int:
        """Coordinates per feature point: 3 for sensor goals, else 2 (image px)."""
        return 3 if self.kind == "position3d" else 2

    def describe(self) -> str:
        """Short human-readable text for event logs."""
        if self.kind == "target":
            return f"target ({self.gamma_d[0]:.1f}, {self.gamma_d[1]:.1f}) px"
        if self.kind == "radius":
            return f"radius of curvature {self.gamma_d[0]:.1f} px"
        if self.kind == "s_shape":
            r1, r2 = (KPX / k if k else math.inf for k in self.gamma_d)
            return f"S-shape radii ({r1:.0f}, {r2:.0f}) px"
        if self.kind == "mixed":
            u, v, k = self.gamma_d
            return f"tip ({u:.1f}, {v:.1f}) px with radius {KPX / k:.0f} px"
        if self.kind == "position3d":
            x, y, z = self.gamma_d
            return f"sensor point ({x:.2f}, {y:.2f}, {z:.2f}) mm"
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


#: Default ε of an S-shape goal, 1/kpx (see docs/goals.md, "Goals and their EDE", for how it was chosen).
S_SHAPE_EPS = 0.5
#: Default curvature weight of a mixed goal, px per 1/kpx: 1 px of tip error weighs as much
#: as 0.5 /kpx of curvature (≈ 40 px of radius at 300 px). It roughly balances the noise of
#: the two: 0.3 px on each point gives ~0.4 px on the tip but 0.2 (cm3) to 0.6 /kpx
#: (EndoWrist, short m1-m2 side) on κ; w = 10 let the κ row's noise drive the step.
MIXED_CURVATURE_WEIGHT = 2.0
#: Default ε of a 3-D sensor goal, mm (≈ 1 px of the cm3's image at its camera distance).
SENSOR_EPS_MM = 0.25
#: Sensor goals must lie within this distance of the sensor's origin, mm (its volume).
SENSOR_RANGE_MM = 2000.0


def _check_eps(eps: float | None) -> float | None:
    if eps is not None and not (_finite(eps) and eps > 0):
        raise GoalError(f"eps must be a number > 0, got {eps!r}")
    return None if eps is None else float(eps)


def _radius_kappa(radius: float, what: str) -> float:
    """κ in 1/kpx for a radius in px within RADIUS_RANGE_PX."""
    lo, hi = RADIUS_RANGE_PX
    if not _finite(radius) or not lo <= radius <= hi:
        raise GoalError(f"{what} must be a number in [{lo:g}, {hi:g}] px, got {radius!r}")
    return KPX / float(radius)


def _signed_kappa(radius: float, what: str) -> float:
    """κ in 1/kpx for a signed radius px, |R| >= RADIUS_RANGE_PX[0]; ±inf is straight (κ 0)."""
    lo = RADIUS_RANGE_PX[0]
    if not isinstance(radius, int | float) or math.isnan(radius) or abs(radius) < lo:
        raise GoalError(
            f"{what} must be a signed number with |R| >= {lo:g} px (inf: straight), got {radius!r}"
        )
    return 0.0 if math.isinf(radius) else KPX / float(radius)


def s_shape_goal(radii: Sequence[float], *, eps: float | None = None) -> Goal:
    """S-shape goal from the signed radii ``(R1, R2)`` px of the two segments.

    Same signs: a C-shape; opposite signs: an S. Positive when the segment turns clockwise
    on screen (base to tip); ``inf`` is a straight segment. Controlled as the curvatures
    KPX/R (1/kpx), smooth through straight.

    Raises:
        GoalError: not two numbers, or |R| below RADIUS_RANGE_PX[0].
    """
    if len(radii) != 2:
        raise GoalError(f"an S-shape goal needs two radii R1,R2 px, got {list(radii)!r}")
    kappas = tuple(_signed_kappa(r, f"radius R{i + 1}") for i, r in enumerate(radii))
    e = _check_eps(eps)
    return Goal("s_shape", kappas, "s_shape", eps=S_SHAPE_EPS if e is None else e)


def mixed_goal(
    u: float,
    v: float,
    radius_px: float,
    resolution: tuple[int, int],
    *,
    curvature_weight: float | None = None,
    eps: float | None = None,
) -> Goal:
    """Tip here, with this bend: tip ``(u, v)`` px and a radius of curvature px.

    Γ = [u, v, KPX κ], weights (1, 1, w); EDE √(Δu² + Δv² + (w Δκ)²) px; ε None: the
    session's ε (px).

    Raises:
        GoalError: target outside the image, radius out of range, or a bad weight.
    """
    tip = target_goal(u, v, resolution)
    kappa = _radius_kappa(radius_px, "radius_px")
    w = MIXED_CURVATURE_WEIGHT if curvature_weight is None else curvature_weight
    if not (_finite(w) and w > 0):
        raise GoalError(f"curvature_weight must be a number > 0, got {w!r}")
    return Goal(
        "mixed", (*tip.gamma_d, kappa), "mixed", eps=_check_eps(eps), weights=(1.0, 1.0, float(w))
    )


def position_goal(x: float, y: float, z: float, *, eps: float | None = None) -> Goal:
    """A 3-D sensor goal: the tip sensor at ``(x, y, z)`` mm in the sensor's own frame.

    Raises:
        GoalError: not finite, or farther than :data:`SENSOR_RANGE_MM` from the sensor origin.
    """
    if not _finite(x, y, z):
        raise GoalError(f"sensor target must be finite numbers, got ({x!r}, {y!r}, {z!r})")
    if math.sqrt(x * x + y * y + z * z) > SENSOR_RANGE_MM:
        raise GoalError(f"sensor target is beyond the sensor's {SENSOR_RANGE_MM:g} mm range")
    e = _check_eps(eps)
    return Goal(
        "position3d", (float(x), float(y), float(z)), "tip", eps=SENSOR_EPS_MM if e is None else e
    )


def goal_indices(goal: Goal, roles: dict[str, tuple[int, ...]]) -> tuple[int, ...]:
    """Indices of the points that feed ``goal``'s feature, from the session's marker roles.

    ``mixed`` reads the tip, then the three curvature points (the tip may appear twice).

    Raises:
        GoalError: the session has no points for the goal's role.
    """
    if goal.role in roles:
        return tuple(roles[goal.role])
    if goal.role == "mixed" and "tip" in roles and "curvature" in roles:
        return (*roles["tip"], *roles["curvature"])
    have = ", ".join(sorted(roles)) or "none"
    raise GoalError(f"this session has no {goal.role!r} points (roles: {have})")

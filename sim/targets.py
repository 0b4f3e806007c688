"""Goals the robot can reach in a scene, found by simulating the move there.

A sampled target is the settled tip pixel after a ramp from the current pose to a random
input inside the sampling box, so it is reachable by construction. For obstructed scenes
(``target.contact = "required"``, the default when there are obstacles) the robot must touch
an obstacle on the way, as in the paper's obstructed experiments. Every candidate also keeps
all markers inside the image (``margin_px``) and in front of the camera, and moves the tip at
least ``min_move_px``. Pixel sizes in the scene are for 320 x 240 and scale with the width.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from sim.actuation import sample_inputs
from sim.rollout import Rollout

if TYPE_CHECKING:
    from sim.world import SimWorld

RAMP_SPEED_FRACTION = 0.3
"""Candidate moves run at this fraction of the motor slew limit (slow: no tunnelling)."""
SETTLE_S = 0.5
"""Settling time after each candidate move, s."""


class TargetError(RuntimeError):
    """No goal satisfying the scene's sampler was found."""


class TargetSample(NamedTuple):
    """A sampled target and how it was reached."""

    uv: tuple[float, float]
    """Tip target, px."""
    theta: np.ndarray | None
    """Inputs ``(n,)`` whose slow move from the current pose reached it (None: fixed target)."""
    touched: bool
    """The robot touched an obstacle on the way."""


def _scale(world: SimWorld) -> float:
    return world.resolution[0] / 320.0


def _in_view(world: SimWorld, r: Rollout, margin: float) -> bool:
    p = r.points()
    w, h = world.resolution
    ok = bool(np.all(np.isfinite(p)) and np.all(r.depths() > 0))
    ok = ok and bool(world.surface_visible_in(r.data).all())  # a tracked surface point
    return bool(ok and np.all((p >= margin) & (p <= np.array([w, h]) - margin)))


def _candidate(world: SimWorld, rng: np.random.Generator) -> tuple[Rollout, bool, np.ndarray]:
    """Simulate a move to a random pose: the rollout, whether contact occurred, the pose."""
    q = sample_inputs(world.inputs, rng)
    r = Rollout(world)
    touched = [False]

    def watch() -> None:
        if not touched[0]:
            touched[0] = _touching(world, r)

    r.move(q, speed_fraction=RAMP_SPEED_FRACTION, on_step=watch)
    r.settle(SETTLE_S, on_step=watch)
    return r, touched[0], q


def _touching(world: SimWorld, r: Rollout) -> bool:
    from sim.sensing import robot_contact

    return robot_contact(world.model, r.data, world.built)


def sample_target(world: SimWorld, rng: np.random.Generator) -> tuple[float, float]:
    """A reachable tip target ``(u, v)`` px for the world's scene (see :func:`sample`)."""
    return sample(world, rng).uv


def sample(world: SimWorld, rng: np.random.Generator) -> TargetSample:
    """A reachable tip target with the inputs that reached it (see the module docstring).

    Raises:
        TargetError: No candidate passed within ``target.tries``.
    """
    spec = world.config.target
    s = _scale(world)
    if spec.mode == "fixed":
        u, v = spec.uv  # type: ignore[misc]
        return TargetSample((u * s, v * s), None, False)
    tip = world.feature_indices("tip")[0]
    start = world.true_points()[tip]
    for _ in range(spec.tries):
        r, touched, q = _candidate(world, rng)
        if spec.contact == "required" and not touched:
            continue
        if spec.contact == "avoid" and touched:
            continue
        if not _in_view(world, r, spec.margin_px * s):
            continue
        uv = r.points()[tip]
        if np.linalg.norm(uv - start) < spec.min_move_px * s:
            continue
        return TargetSample((float(uv[0]), float(uv[1])), q, touched)
    raise TargetError(
        f"{world.scene.name}/{world.robot}: no target with contact={spec.contact!r} in {spec.tries} tries"
    )


def circle_radius(p: np.ndarray) -> float:
    """Radius of the circle through three points ``(3, 2)``: ``R = abc / (4 area)`` (inf if collinear)."""
    a = np.linalg.norm(p[1] - p[0])
    b = np.linalg.norm(p[2] - p[1])
    c = np.linalg.norm(p[2] - p[0])
    cross = (p[1, 0] - p[0, 0]) * (p[2, 1] - p[0, 1]) - (p[1, 1] - p[0, 1]) * (p[2, 0] - p[0, 0])
    area = 0.5 * abs(cross)
    return float("inf") if area < 1e-12 else float(a * b * c / (4 * area))


def sample_radius(world: SimWorld, rng: np.random.Generator) -> float:
    """A radius of curvature (px) of the three curvature points that the robot reaches here.

    Raises:
        TargetError: No pose in ``target.tries`` gave a radius inside ``[min_px, max_px]``.
    """
    spec, s = world.config.radius, _scale(world)
    idx = list(world.feature_indices("curvature"))
    margin = world.config.target.margin_px * s
    for _ in range(world.config.target.tries):
        r, _, _ = _candidate(world, rng)
        if not _in_view(world, r, margin):
            continue
        radius = circle_radius(r.points()[idx])
        if spec.min_px * s <= radius <= spec.max_px * s:
            return radius
    raise TargetError(
        f"{world.scene.name}/{world.robot}: no radius in [{spec.min_px}, {spec.max_px}] px found"
    )

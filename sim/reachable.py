"""Reachable goals beyond the tip target: S-shape curvatures, tip-and-bend, sensor points.

Each sampler simulates a slow move to a random pose of the sampling box on a private copy of
the physics (:class:`sim.rollout.Rollout`), like :func:`sim.targets.sample`, and reads the goal
off the settled pose: reachable by construction. Poses must keep every marker in view
(``target.margin_px``) and move the tip by at least ``target.min_move_px``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from sim.actuation import sample_inputs
from sim.rollout import Rollout
from sim.sensing import robot_contact
from sim.targets import RAMP_SPEED_FRACTION, SETTLE_S, TargetError, circle_radius

if TYPE_CHECKING:
    from sim.world import SimWorld


class ReachedPose(NamedTuple):
    """A settled random pose and what the sensors see there."""

    theta: np.ndarray
    """The inputs ``(n,)`` whose slow move reached it."""
    points_px: np.ndarray
    """True marker pixels ``(M, 2)``."""
    rollout: Rollout
    """The settled private physics (for 3-D sensor readings)."""


def sample_pose(world: SimWorld, rng: np.random.Generator) -> ReachedPose:
    """A reachable, contact-free pose with every marker in view and the tip moved.

    Raises:
        TargetError: no candidate passed within ``target.tries``.
    """
    spec = world.config.target
    s = world.resolution[0] / 320.0
    w, h = world.resolution
    margin = spec.margin_px * s
    tip = world.feature_indices("tip")[0]
    start = world.true_points()[tip]
    for _ in range(spec.tries):
        q = sample_inputs(world.inputs, rng)
        r = Rollout(world)
        r.move(q, speed_fraction=RAMP_SPEED_FRACTION)
        r.settle(SETTLE_S)
        if robot_contact(world.model, r.data, world.built):
            continue
        p = r.points()
        inside = np.isfinite(p).all() and (r.depths() > 0).all()
        if not (inside and ((p >= margin) & (p <= np.array([w, h]) - margin)).all()):
            continue
        if np.linalg.norm(p[tip] - start) < spec.min_move_px * s:
            continue
        return ReachedPose(q, p, r)
    raise TargetError(f"{world.scene.name}/{world.robot}: no reachable pose in {spec.tries} tries")


def signed_radius(p: np.ndarray) -> float:
    """Signed radius of the circle through three points ``(3, 2)`` px (inf when straight).

    Positive when ``p0 → p1 → p2`` turns clockwise on screen (the sign of
    :class:`app.control.features.Curvature` with ``signed=True``).
    """
    a, b = p[0] - p[1], p[1] - p[2]
    cross = a[0] * b[1] - a[1] * b[0]
    radius = circle_radius(p)
    return radius if cross >= 0 else -radius


def sample_s_shape(world: SimWorld, rng: np.random.Generator) -> tuple[float, float]:
    """Signed radii ``(R1, R2)`` px of the two S-shape segments at a reachable pose.

    Raises:
        ValueError: the robot has no S-shape points.
        TargetError: no pose found.
    """
    idx = list(world.feature_indices("s_shape"))
    p = sample_pose(world, rng).points_px[idx]
    return signed_radius(p[0:3]), signed_radius(p[2:5])


def sample_mixed(world: SimWorld, rng: np.random.Generator) -> tuple[float, float, float]:
    """Tip ``(u, v)`` px and the (unsigned) radius px of the curvature points at one pose."""
    pose = sample_pose(world, rng)
    tip = world.feature_indices("tip")[0]
    idx = list(world.feature_indices("curvature"))
    u, v = pose.points_px[tip]
    return float(u), float(v), circle_radius(pose.points_px[idx])


def sample_sensor_point(world: SimWorld, sensor, rng: np.random.Generator) -> np.ndarray:
    """The sensor's noise-free reading of its last point (the tip) at a reachable pose, mm.

    Args:
        world: the simulated robot.
        sensor: an :class:`sim.sensors.EMTracker` or :class:`sim.sensors.FBGShapeSensor`.
        rng: random stream.
    """
    pose = sample_pose(world, rng)
    return sensor.true_positions(pose.rollout.data)[-1].copy()


def interior_tip(world: SimWorld, bend_scale: float = 2.0) -> tuple[float, float]:
    """The tip pixel after bending ``bend_scale`` times the home bend (roll kept), px.

    The straight pose bounds the tip's workspace in the image; a pose bent further than the
    (bent) home pose is inside it, so a small path around this point is reachable.
    """
    names = world.inputs.names
    q = np.array(
        [
            x if n == "roll" else bend_scale * x
            for n, x in zip(names, world.home_position, strict=True)
        ]
    )
    q = world.inputs.limits.clip(q)
    r = Rollout(world)
    r.move(q, speed_fraction=RAMP_SPEED_FRACTION)
    r.settle(SETTLE_S)
    u, v = r.points()[world.feature_indices("tip")[0]]
    return float(u), float(v)

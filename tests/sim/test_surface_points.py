"""Surface points: the truth a point tracker follows, pinned to the robot's bodies, and the
world's points once it tracks them (targets and oracle then mean those points)."""

from __future__ import annotations

import numpy as np
import pytest

from app.backend.session.video import SESSION_LK
from app.backend.tracking.lk import LucasKanadeTracker
from app.interfaces.camera import Frame
from sim import SimWorld, targets
from sim.rollout import Rollout

from .conftest import ready_world

ROLL = 2  # the EndoWrist's roll input (pitch, yaw, roll)


def rolled(world: SimWorld, d_roll: float) -> Rollout:
    """A private copy of the physics after a slow roll of ``d_roll`` rad from now."""
    r = Rollout(world)
    q = np.asarray(world.arm.measured_js().position, float).copy()
    q[ROLL] += d_roll
    r.move(q, speed_fraction=0.2)
    r.settle(0.3)
    return r


def test_pinned_points_project_back_to_their_pixels():
    world = SimWorld("free", robot="endowrist5", render=False, appearance="metal")
    try:
        pixels = world.true_points()
        pinned = world.pin_points(pixels)
        assert (pinned.body >= 0).all()  # every band centroid shows the instrument
        assert np.abs(world.surface_points(pinned) - pixels).max() < 1e-6
        assert world.surface_visible(pinned).all()
        # a pixel in a corner shows no robot: not pinned, NaN
        corner = world.pin_points(np.array([[1.0, 1.0]]))
        assert corner.body[0] == -1 and np.isnan(world.surface_points(corner)).all()
    finally:
        world.close()


def test_rolling_moves_the_surface_point_off_the_band_centroid_and_lk_follows_the_surface():
    world = ready_world("free", "endowrist5", appearance="metal")
    try:
        tracker = LucasKanadeTracker(len(world.markers), SESSION_LK)
        tracker.reset(world.true_points())
        pinned = world.pin_points(world.true_points())
        q = np.asarray(world.arm.setpoint_js().position, float)
        for k in range(40):  # roll +0.6 rad at 0.015 rad per frame
            q[ROLL] += 0.015
            world.arm.servo_jp(q)
            world.arm.advance(world.control_period_s)
            result = tracker.track(Frame(world.camera.render_rgb()[0], float(k), k))
        assert all(s.name == "OK" for s in result.status)
        tip = world.feature_indices("tip")[0]
        surface, band = world.surface_points(pinned)[tip], world.true_points()[tip]
        lk = result.points[tip]
        # the pinned patch turned with the roll, the band centroid did not
        assert np.linalg.norm(lk - surface) < np.linalg.norm(lk - band)
        assert np.linalg.norm(surface - band) > 1.0
    finally:
        world.close()


def test_a_world_tracking_the_surface_gives_its_points_to_rollouts_and_targets():
    world = ready_world("free", "endowrist5", render=False, appearance="metal")
    try:
        start = world.true_points()
        pinned = world.pin_points(start)
        world.track_surface(start)
        assert np.abs(world.true_points() - start).max() < 1e-6
        r = rolled(world, 0.5)
        assert np.allclose(r.points(), world.surface_points(pinned, r.data))
        sample = targets.sample(world, np.random.default_rng(3))
        r = Rollout(world)
        r.move(sample.theta, speed_fraction=targets.RAMP_SPEED_FRACTION)  # as the sampler did
        r.settle(targets.SETTLE_S)
        tip = world.feature_indices("tip")[0]
        assert np.linalg.norm(world.surface_points(pinned, r.data)[tip] - sample.uv) < 1.0
        assert world.surface_visible_in(r.data).all()
        world.track_surface(None)  # back to the band centroids
        assert np.abs(world.true_points() - start).max() < 1e-6
        with pytest.raises(ValueError, match="one per marker"):
            world.track_surface(start[:2])
    finally:
        world.close()

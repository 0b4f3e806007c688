"""The marker tracker agrees with the ground-truth projection in the free scene.

Rendered frames from the simulator (real MuJoCo, offscreen) at 320x240, ten random settled
poses per robot; detections are compared with ``world.true_points()`` (the exact projection
of each band's axis point). The remaining error is the band's visible-surface bias (see
docs/design/vision.md), which the mean over markers and poses must keep below 1 px.
"""

from __future__ import annotations

import numpy as np
import pytest

import sim
from app.backend.tracking import MarkerTracker

POSES = 10


def random_pose(home: np.ndarray, lower: np.ndarray, upper: np.ndarray, names, rng) -> np.ndarray:
    """Within 35 % of each half-range around home; roll within ±0.4 rad (no self-occlusion)."""
    half = 0.35 * (upper - lower) / 2
    for i, name in enumerate(names):
        if "roll" in name:
            half[i] = min(half[i], 0.4)
    return np.clip(home + rng.uniform(-1, 1, len(home)) * half, lower, upper)


@pytest.mark.parametrize("robot", sim.ROBOTS)
def test_marker_tracker_matches_true_projection_in_free_space(robot):
    world = sim.SimWorld(
        sim.load_scene("free"),
        robot=robot,
        seed=0,
        render=True,
        realtime=False,
        control_period_s=1 / 15,
        resolution=(320, 240),
    )
    try:
        arm = world.arm
        arm.enable()
        arm.home()
        tracker = MarkerTracker.from_specs(world.markers)
        limits = arm.joint_limits
        rng = np.random.default_rng(0)
        errors, valid = [], []
        for _ in range(POSES):
            q = random_pose(world.home_position, limits.lower, limits.upper, arm.joint_names, rng)
            assert arm.move_jp(q).wait(timeout_s=20.0), "move_jp did not finish"
            arm.advance(0.5)  # settle
            frame = None
            for _ in range(20):  # the scene may drop frames: step until one arrives
                frame = world.camera.read()
                if frame is not None:
                    break
                arm.advance(1 / 15)
            assert frame is not None, "camera gave no frame"
            tracker.reset()  # every pose is a fresh acquisition (full-frame search)
            result = tracker.track(frame)
            truth = world.true_points()
            valid.append(result.valid)
            errors.extend(np.linalg.norm(result.points[result.valid] - truth[result.valid], axis=1))
        valid = np.array(valid)
        assert valid.mean() >= 0.9, f"too few markers found: {valid.mean():.0%}"
        assert np.mean(errors) < 1.0, f"mean error {np.mean(errors):.2f} px"
    finally:
        world.close()

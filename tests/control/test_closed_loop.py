"""Closed-loop convergence to EDE <= 1 px from Ĵ(0) = ones on synthetic plants.

Plants (lockstep: the robot reaches each command before the next frame):

* a linear map from joints to one image point;
* the same map behind per-joint backlash (a dead band of 20 % of Δθmax: tendon slack);
* a planar two-segment constant-curvature arm with an insertion stage, seen through a tilted
  pinhole camera (smooth and nonlinear; joint units rad, rad, m).

Each plant gets the same seeded set of start/goal pairs (goals inside the 640 x 480 image).
The paper's configuration is known to deadlock now and then (a joint saturates at a limit
and its column is never learned; control.md measured 171/200), so it must converge on at
least 6 of 8; the probing configuration (probe Ĵ(0), re-probe on stall) on all of them.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from app.control import (
    DDPMIController,
    Overlay,
    RadiusOfCurvature,
    paper_config,
    robust_config,
)

A = np.array([[180.0, -60.0, 90.0], [40.0, 170.0, -70.0]])  # px per rad
P0 = np.array([320.0, 240.0])


class LinearPlant:
    limits = (np.full(3, -1.0), np.full(3, 1.0))
    step = (0.05, 0.05, 0.05)

    def reset(self, theta):
        pass

    def points(self, theta):
        return (P0 + A @ theta).reshape(1, 2)


class BacklashPlant(LinearPlant):
    """The output shaft follows the actuator only after the play (width w) is taken up."""

    width = 0.01

    def reset(self, theta):
        self.out = np.array(theta, float)

    def points(self, theta):
        self.out = np.clip(self.out, theta - self.width / 2, theta + self.width / 2)
        return (P0 + A @ self.out).reshape(1, 2)


def _arc(phi, length):
    """End (x, z) of a constant-curvature segment bent by phi (rad), in its own frame."""
    if abs(phi) < 1e-6:
        return length * (phi / 2 - phi**3 / 24), length * (1 - phi**2 / 6)
    return length * (1 - math.cos(phi)) / phi, length * math.sin(phi) / phi


class TwoSegmentArm:
    """θ = (bend 1, bend 2 [rad], insertion [m]); base, middle and tip points in px."""

    limits = (np.array([-1.2, -1.2, 0.0]), np.array([1.2, 1.2, 0.03]))
    step = (0.02, 0.02, 0.0005)

    def __init__(self, num_points=1, length=0.02, f=800.0, dist=0.12, tilt=0.35):
        self.num_points, self.length, self.f = num_points, length, f
        c, s = math.cos(tilt), math.sin(tilt)
        to_cam = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # world z up -> image up
        self.R = np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]]) @ to_cam
        self.t = np.array([0.0, 0.0, dist]) - self.R @ np.array([0.0, 0.0, 0.02])

    def reset(self, theta):
        pass

    def points(self, theta):
        p1, p2, d = theta
        x1, z1 = _arc(p1, self.length)
        x2, z2 = _arc(p2, self.length)
        base = np.array([0.0, 0.0, d])
        mid = base + [x1, 0.0, z1]
        c, s = math.cos(p1), math.sin(p1)
        tip = mid + [c * x2 + s * z2, 0.0, -s * x2 + c * z2]
        q = np.stack([base, mid, tip]) @ self.R.T + self.t
        px = self.f * q[:, :2] / q[:, 2:3] + np.array([320.0, 240.0])
        return px[-self.num_points :]


def cases(plant, k=8, seed=1):
    """Seeded start/goal pairs, 15 % inside the joint limits, goals inside the image."""
    rng = np.random.default_rng(seed)
    lo, hi = plant.limits
    lo, hi = lo + 0.15 * (hi - lo), hi - 0.15 * (hi - lo)
    out = []
    while len(out) < k:
        start, target = rng.uniform(lo, hi), rng.uniform(lo, hi)
        plant.reset(target)
        goal = plant.points(target).ravel()
        if (0 < goal[0::2]).all() and (goal[0::2] < 640).all() and (0 < goal[1::2]).all():
            if (goal[1::2] < 480).all():
                out.append((start, goal))
    return out


def run(ctrl, plant, start, goal, feature=None, max_steps=5000, noise=0.0, seed=0):
    """Lockstep loop until the controller has held ``converged`` for 60 calls.

    Returns (steps, true EDE at the end in px).
    """
    rng = np.random.default_rng(seed)
    theta = np.array(start, float)
    plant.reset(theta)
    ctrl.set_goal(goal)
    held, steps = 0, 0
    while steps < max_steps and held < 60:
        pts = plant.points(theta)
        out = ctrl.step(theta, pts + rng.normal(0.0, noise, pts.shape), theta_reference=theta)
        theta = theta + out.dtheta
        held = held + 1 if out.status == "converged" else 0
        steps += 1
    lo, hi = plant.limits
    assert (theta >= lo).all() and (theta <= hi).all()
    gamma = (feature or Overlay())(plant.points(theta)).gamma
    return steps, float(np.linalg.norm(gamma - goal))


PLANTS = {"linear": LinearPlant, "backlash": BacklashPlant, "two_segment_arm": TwoSegmentArm}
CONFIGS = {"paper": (paper_config, 6), "probing": (robust_config, 8)}


@pytest.mark.parametrize("config", CONFIGS)
@pytest.mark.parametrize("plant_name", PLANTS)
def test_converges_to_one_pixel(plant_name, config):
    plant = PLANTS[plant_name]()
    make_cfg, required = CONFIGS[config]
    results = []
    for start, goal in cases(plant):
        ctrl = DDPMIController(make_cfg(3, plant.step), Overlay(), 3, limits=plant.limits)
        assert np.array_equal(ctrl.jacobian, np.ones((2, 3)))  # Ĵ(0) = ones (probing's prior)
        results.append(run(ctrl, plant, start, goal))
    converged = [r for r in results if r[1] <= 1.0]
    assert len(converged) >= required, results


@pytest.mark.parametrize("config", CONFIGS)
def test_converges_with_tracking_noise(config):
    # 0.3 px of tracking noise: ε = 1.5 px as a noisy tracker needs; the true EDE within 2 px
    plant = TwoSegmentArm()
    make_cfg, required = CONFIGS[config]
    results = []
    for i, (start, goal) in enumerate(cases(plant, k=4, seed=7)):
        cfg = dataclasses.replace(make_cfg(3, plant.step), eps=1.5)
        ctrl = DDPMIController(cfg, Overlay(), 3, limits=plant.limits)
        results.append(run(ctrl, plant, start, goal, noise=0.3, seed=i))
    assert sum(r[1] <= 2.0 for r in results) >= required // 2, results


@pytest.mark.parametrize("config", CONFIGS)
@pytest.mark.parametrize("radius", [300.0, 200.0])
def test_shape_control_reaches_the_radius_of_curvature(config, radius):
    # the paper's shape experiment: Γ = 1/κ of base, middle and tip, Γd = 300 px
    plant = TwoSegmentArm(num_points=3)
    feature = RadiusOfCurvature()
    ctrl = DDPMIController(CONFIGS[config][0](3, plant.step), feature, 3, limits=plant.limits)
    steps, err = run(ctrl, plant, np.array([0.3, 0.2, 0.01]), np.array([radius]), feature)
    assert err <= 1.0 and steps < 5000

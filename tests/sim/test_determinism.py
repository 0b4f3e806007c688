"""Lockstep runs are deterministic for a seed; the seed changes the camera, not the physics."""

from __future__ import annotations

import numpy as np

from sim import SimWorld

from .conftest import random_walk


def run(seed: int, scene: str = "deformable_object", robot: str = "cm3"):
    world = SimWorld(scene, robot=robot, seed=seed, render=False)
    world.arm.enable()
    world.arm.home()
    random_walk(world, np.random.default_rng(5), steps=30)
    out = world.data.qpos.copy(), world.true_points(), world.sim_time_s
    world.reset()
    again = world.true_points()
    world.close()
    return out, again


def test_same_seed_identical_trajectory():
    (q1, p1, t1), _ = run(seed=4)
    (q2, p2, t2), _ = run(seed=4)
    assert t1 == t2 and np.array_equal(q1, q2) and np.array_equal(p1, p2)


def test_seed_perturbs_the_camera_only():
    (q1, p1, _), home1 = run(seed=4)
    (q2, p2, _), home2 = run(seed=5)
    assert np.array_equal(q1, q2)  # physics does not depend on the seed
    assert np.abs(p1 - p2).max() > 0.5  # the uncalibrated camera does
    assert np.abs(home1 - home2).max() > 0.5


def test_reset_returns_to_the_settled_home():
    world = SimWorld("free", robot="endowrist5", seed=2, render=False)
    start = world.true_points()
    world.arm.enable()
    world.arm.home()
    world.arm.move_jp(np.array([-0.8, 0.5, -0.3])).wait(20)
    assert np.abs(world.true_points() - start).max() > 5
    world.reset()
    assert world.sim_time_s == 0.0 and np.allclose(world.true_points(), start)
    assert not world.arm.operating_state().is_homed
    world.close()

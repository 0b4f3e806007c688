"""Shared fixtures for the simulator tests. Importing :mod:`sim` first sets ``MUJOCO_GL``."""

from __future__ import annotations

import numpy as np
import pytest

import sim  # noqa: F401  (before anything imports mujoco)
from sim import SimWorld


def ready_world(scene: str, robot: str, **kwargs) -> SimWorld:
    """A world whose arm is enabled and homed."""
    world = SimWorld(scene, robot=robot, **kwargs)
    world.arm.enable()
    world.arm.home()
    assert world.arm.operating_state().ready
    return world


def random_walk(world: SimWorld, rng: np.random.Generator, steps: int, scale: float = 0.6) -> None:
    """Stream ``steps`` random servo goals inside the sampling box, each within the jump tolerance."""
    arm = world.arm
    lo, hi = world.inputs.sample_lower, world.inputs.sample_upper
    goal = rng.uniform(lo, hi)
    for _ in range(steps):
        q = arm.setpoint_js().position
        if rng.random() < 0.1:
            goal = rng.uniform(lo, hi)
        step = np.clip(
            goal - q, -scale * world.inputs.jump_threshold, scale * world.inputs.jump_threshold
        )
        arm.servo_jp(q + step)
        arm.advance(world.control_period_s)


@pytest.fixture
def free_cm3():
    world = ready_world("free", "cm3", render=False)
    yield world
    world.close()

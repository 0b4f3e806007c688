"""Goal samplers give reachable goals (obstructed: with contact on the way), and a DD-PMI loop
on ground-truth points reaches sampled targets (a sanity demonstration)."""

from __future__ import annotations

import numpy as np
import pytest

from app.control import DDPMIController, Overlay, robust_config
from sim import SimWorld, targets

from .conftest import ready_world


def test_obstructed_target_is_reached_through_contact():
    world = ready_world("rigid_flat", "endowrist5", render=False)
    sample = targets.sample(world, np.random.default_rng(1))
    assert sample.touched
    w, h = world.resolution
    margin = world.config.target.margin_px
    assert margin <= sample.uv[0] <= w - margin and margin <= sample.uv[1] <= h - margin
    handle = world.arm.move_jp(sample.theta)
    touched = False
    while handle.is_busy():
        world.arm.advance(0.02)
        touched |= world.contact()
    world.arm.advance(0.5)
    touched |= world.contact()
    tip = world.true_points()[world.feature_indices("tip")[0]]
    assert touched and np.linalg.norm(tip - sample.uv) < 3.0
    world.close()


def test_free_targets_avoid_contact_and_are_seeded():
    world = SimWorld("free", robot="cm3", render=False)
    a = world.sample_target(np.random.default_rng(3))
    b = world.sample_target(np.random.default_rng(3))
    assert a == b
    start = world.true_points()[world.feature_indices("tip")[0]]
    assert np.linalg.norm(np.array(a) - start) >= world.config.target.min_move_px
    world.close()


def test_fixed_target_scales_with_the_image(tmp_path):
    from sim.scene import scene_path

    text = (
        scene_path("free")
        .read_text()
        .replace('contact = "avoid"', 'mode = "fixed"\nuv = [100.0, 80.0]')
    )
    path = tmp_path / "fixed.toml"
    path.write_text(text)
    world = SimWorld(path, robot="cm3", render=False, resolution=(640, 480))
    assert world.sample_target(np.random.default_rng(0)) == (200.0, 160.0)
    world.close()


def test_sampled_radius_is_reachable_and_in_range():
    world = SimWorld("free", robot="cm3", render=False)
    r = world.sample_radius(np.random.default_rng(2))
    assert world.config.radius.min_px <= r <= world.config.radius.max_px
    assert targets.circle_radius(np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 0.0]])) == pytest.approx(
        1.0
    )
    assert targets.circle_radius(np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]])) == float("inf")
    world.close()


STEP_MAX = {"cm3": (0.0001, 0.0001, 0.03), "endowrist5": (0.03, 0.03, 0.03)}


@pytest.mark.parametrize(
    ("scene", "robot"),
    [("free", "endowrist5"), ("rigid_flat", "endowrist5"), ("deformable_convex", "cm3")],
)
def test_ddpmi_reaches_a_sampled_target_on_ground_truth(scene, robot):
    world = ready_world(scene, robot, render=False, seed=1)
    target = np.array(world.sample_target(np.random.default_rng(3)))
    arm, tip = world.arm, list(world.feature_indices("tip"))
    lim = arm.joint_limits
    ctrl = DDPMIController(robust_config(3, STEP_MAX[robot]), Overlay(), 3, (lim.lower, lim.upper))
    ctrl.set_goal(target)
    ede, touched = np.inf, False
    for _ in range(900):
        pts = world.true_points()[tip]
        ede = float(np.linalg.norm(pts[0] - target))
        out = ctrl.step(arm.measured_js().position, pts, theta_reference=arm.setpoint_js().position)
        if out.status == "converged" and ede < 1.0:
            break
        arm.servo_jp(arm.setpoint_js().position + out.dtheta)
        arm.advance(world.control_period_s)
        touched |= world.contact()
    assert ede < 1.0 and arm.operating_state().ready
    assert touched == (scene != "free")
    world.close()

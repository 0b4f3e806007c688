"""Oracle Jacobian: FD-settle agrees with a small actual move; roll is observable at home."""

from __future__ import annotations

import numpy as np
import pytest

from sim import ActuationConfig

from .conftest import ready_world


@pytest.mark.parametrize("robot", ["endowrist5", "cm3"])
def test_oracle_predicts_a_small_move(robot):
    # cm3 without friction and slack: with them the response to a small step depends on the
    # direction of the previous motion (the oracle is then one-sided, see sim.oracle)
    act = ActuationConfig() if robot == "cm3" else None
    world = ready_world("free", robot, render=False, actuation=act)
    tip = world.feature_indices("tip")[0]
    J = world.oracle_jacobian(lambda pts: pts[tip])
    assert J.shape == (2, 3)
    assert np.linalg.norm(J[:, 2]) > 10.0, "roll must move the tip from the bent home pose"
    dtheta = np.array([1e-4, -1e-4, 0.02]) if robot == "cm3" else np.array([0.02, -0.02, 0.01])
    before = world.true_points()[tip]
    world.arm.servo_jp(world.arm.setpoint_js().position + dtheta)
    world.arm.advance(1.0)
    moved = world.true_points()[tip] - before
    assert np.linalg.norm(moved) > 1.0
    assert np.linalg.norm(J @ dtheta - moved) < 0.1 * np.linalg.norm(moved)
    world.close()


def test_oracle_leaves_the_live_world_untouched():
    world = ready_world("rigid_flat", "cm3", render=False)
    q, t, pts = world.data.qpos.copy(), world.sim_time_s, world.true_points()
    J = world.oracle_jacobian(lambda p: p.ravel(), mode="forward")
    assert J.shape == (2 * len(world.markers), 3) and np.all(np.isfinite(J))
    assert np.array_equal(world.data.qpos, q) and world.sim_time_s == t
    assert np.array_equal(world.true_points(), pts)
    with pytest.raises(ValueError, match="mode"):
        world.oracle_jacobian(lambda p: p[0], mode="sideways")
    world.close()

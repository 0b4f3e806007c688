"""The cm3's antagonistic cable pair: two discs, coupled so that the pair never both goes slack.

The coupling ``tendon_a + tendon_b >= 2 slack`` (sim/models/README.md) is an actuator fact
the arm enforces and the controllers see as ``A θ <= b``. Inside it the bending columns of
the true Jacobian are never both zero; outside it (both cables slack) the robot is dead;
the slack and the hysteresis stay in the plant.
"""

from __future__ import annotations

import numpy as np
import pytest

from sim import ActuationConfig, SimWorld
from sim.actuation import sample_inputs
from sim.rollout import Rollout

from .conftest import ready_world

SLACK = 0.00015
EPS = 5e-5  # the controllers' step bound on a tendon, m


def tip_response(world: SimWorld, q: np.ndarray, dq: np.ndarray) -> float:
    """Tip motion (px) when the settled pose ``q`` is moved by ``dq`` (plant only, no arm)."""
    tip = world.feature_indices("tip")[0]
    r = Rollout(world)
    r.move(q, speed_fraction=0.3)
    r.settle(0.5)
    before = r.points()[tip].copy()
    r.move(q + dq, speed_fraction=0.3)
    r.settle(0.5)
    return float(np.linalg.norm(r.points()[tip] - before))


def bending_columns(world: SimWorld, q: np.ndarray) -> tuple[float, float]:
    """Tip motion (px) for a pull of EPS on tendon A and on tendon B from ``q``."""
    return (
        tip_response(world, q, np.array([EPS, 0.0, 0.0])),
        tip_response(world, q, np.array([0.0, EPS, 0.0])),
    )


def test_coupling_is_the_pairs_slack_and_the_endowrist_has_none():
    cm3 = SimWorld("free", robot="cm3", render=False)
    ew = SimWorld("free", robot="endowrist5", render=False)
    lim = cm3.arm.joint_limits
    assert np.allclose(lim.A, [[-1.0, -1.0, 0.0]]) and np.allclose(lim.b, [-2 * SLACK])
    assert (lim.coupling_margin(cm3.inputs.home) >= -1e-12).all()
    assert ew.arm.joint_limits.A is None
    cm3.close()
    ew.close()


def test_the_arm_never_commands_both_cables_slack():
    world = ready_world("free", "cm3", render=False)
    arm, lim = world.arm, world.arm.joint_limits
    q = arm.setpoint_js().position
    for _ in range(12):  # pay out both cables, 0.1 mm a command
        q = q - np.array([0.0001, 0.0001, 0.0])
        arm.servo_jp(q)
        arm.advance(world.control_period_s)
        sp = arm.setpoint_js().position
        assert lim.coupling_margin(sp)[0] >= -1e-12
        assert np.isclose(sp[0] + sp[1], 2 * SLACK)
    assert arm.operating_state().ready
    world.close()


def test_bending_columns_are_never_both_dead_inside_the_coupling():
    # without friction the map is smooth enough for one-step differences
    world = SimWorld("free", robot="cm3", render=False, actuation=ActuationConfig(slack_m=SLACK))
    rng = np.random.default_rng(4)
    poses = [world.inputs.home, np.array([SLACK, SLACK, 0.3])]
    poses += [sample_inputs(world.inputs, rng) for _ in range(4)]
    for q in poses:
        a, b = bending_columns(world, q)
        assert max(a, b) > 0.1, (q, a, b)
    # outside the coupling (both cables slack) the robot is dead: what the coupling excludes
    a, b = bending_columns(world, np.array([0.0, 0.0, 0.3]))
    assert max(a, b) < 0.01
    world.close()


@pytest.mark.parametrize("hysteresis", [0.0, 0.0003])
def test_slack_is_still_there_on_the_coupling_edge(hysteresis):
    world = SimWorld(
        "free",
        robot="cm3",
        render=False,
        actuation=ActuationConfig(slack_m=SLACK, hysteresis_m=hysteresis),
    )
    home = world.inputs.home  # A loaded, B paid out on the edge: B hangs loose
    pull_a = tip_response(world, home, np.array([0.0002, 0.0, 0.0]))
    pull_b = tip_response(world, home, np.array([0.0, 0.0002, 0.0]))
    assert pull_a > 0.5 and pull_b < 0.1 * pull_a
    world.close()

"""The cm3 drive: the hysteresis loop has the configured width; slack is a dead band.

The sweeps drive the plant itself (a private rollout of the physics, no arm): the arm
keeps the cable pair out of its both-slack square (tests/sim/test_cable_pair.py), and
these tests measure the drive's slack and friction as they are.
"""

from __future__ import annotations

import numpy as np
import pytest

from sim import ActuationConfig
from sim.rollout import Rollout

from .conftest import ready_world


def tip_angle_deg(world, data=None) -> float:
    """Bend of the tip in the x-z plane (roll 0), deg; positive towards -z."""
    data = world.data if data is None else data
    x = data.site_xmat[world.model.site("tip").id].reshape(3, 3)[:, 0]
    return float(np.degrees(np.arctan2(-x[2], x[0])))


def sweep(world, amplitude: float, n: int) -> np.ndarray:
    """Quasi-static triangle of the bend input u (tendon A = u, B = -u): 0 -> +A -> -A -> +A.

    Returns ``(k, 2)`` rows (u, tip angle) of the down and the up branch.
    """
    r = Rollout(world)
    r.move(np.zeros(3), speed_fraction=0.3)
    r.settle(0.5)
    legs = [
        np.linspace(0, amplitude, n // 2),
        np.linspace(amplitude, -amplitude, n),
        np.linspace(-amplitude, amplitude, n),
    ]
    period = int(round(world.control_period_s / world.model.opt.timestep))
    rows = []
    for leg in legs:
        for u in leg:
            r.steps(period, np.array([u, -u, 0.0]))
            rows.append((u, tip_angle_deg(world, r.data)))
    rows = np.array(rows)
    return rows[n // 2 : n // 2 + n], rows[n // 2 + n :]


def input_at(branch: np.ndarray, angle: float) -> float:
    """Input at which a monotone branch crosses ``angle`` (linear interpolation)."""
    u, a = branch[:, 0], branch[:, 1]
    i = np.nonzero(np.diff(np.sign(a - angle)))[0][0]
    return float(u[i] + (angle - a[i]) / (a[i + 1] - a[i]) * (u[i + 1] - u[i]))


@pytest.mark.parametrize("width", [0.0002, 0.0004])
def test_hysteresis_loop_has_the_configured_width(width):
    world = ready_world("free", "cm3", render=False, actuation=ActuationConfig(hysteresis_m=width))
    down, up = sweep(world, 0.0015, 120)
    top = up[:, 1].max()
    measured = [input_at(up, f * top) - input_at(down, f * top) for f in (0.3, 0.6, -0.3, -0.6)]
    assert np.allclose(measured, width, rtol=0.15), measured
    world.close()


def test_no_friction_no_loop_and_slack_is_a_dead_band():
    world = ready_world("free", "cm3", render=False, actuation=ActuationConfig(slack_m=0.0003))
    down, up = sweep(world, 0.0015, 120)
    top = up[:, 1].max()
    assert abs(input_at(up, 0.5 * top) - input_at(down, 0.5 * top)) < 2e-5
    inside = np.abs(up[:, 0]) < 0.00025
    outside = np.abs(up[:, 0]) > 0.0006
    assert np.abs(up[inside, 1]).max() < 0.05 * top  # flat: neither cable is taut
    assert np.abs(up[outside, 1]).min() > 0.1 * top
    world.close()


def test_default_cm3_has_hysteresis_and_slack_endowrist_has_neither():
    cm3 = ready_world("free", "cm3", render=False)
    ew = ready_world("free", "endowrist5", render=False)
    assert cm3.actuation.hysteresis_m > 0 and cm3.actuation.slack_m > 0
    assert ew.actuation.hysteresis_m == 0 and ew.actuation.slack_m == 0
    assert cm3.model.tendon_frictionloss[0] > 0 and ew.model.tendon_frictionloss.max() == 0
    cm3.close()
    ew.close()

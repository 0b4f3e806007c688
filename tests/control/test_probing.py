"""Probing Ĵ column by column: with and without return moves, on a linear plant that lags."""

from __future__ import annotations

import numpy as np
import pytest

from app.control.probing import Prober, StallMonitor

J_TRUE = np.array([[120.0, -40.0, 15.0], [30.0, 90.0, -60.0]])
DELTAS = np.array([0.01, 0.01, 0.02])
BOX = (-np.full(3, 0.05), np.full(3, 0.05))


def _probe(return_moves: bool, settle: int, lag: float = 0.0) -> tuple[np.ndarray, int]:
    """Run a prober against θ that reaches each command with first-order lag ``lag``."""
    prober = Prober(np.ones((2, 3)), DELTAS, settle, 0.2, return_moves=return_moves)
    cmd = np.zeros(3)
    theta = np.zeros(3)
    for calls in range(1, 100):
        act = prober.step(theta.copy(), J_TRUE @ theta, *BOX)
        if act.done:
            return prober.jacobian, calls
        cmd = cmd + act.dtheta
        theta = theta + (1.0 - lag) * (cmd - theta)
    raise AssertionError("the probe never finished")


@pytest.mark.parametrize("return_moves", [True, False])
def test_a_linear_plant_is_measured_exactly(return_moves):
    J, _ = _probe(return_moves, settle=1)
    assert np.allclose(J, J_TRUE)


@pytest.mark.parametrize("return_moves", [True, False])
def test_a_lagging_robot_is_measured_from_its_measured_joints(return_moves):
    J, _ = _probe(return_moves, settle=2, lag=0.3)
    assert np.allclose(J, J_TRUE)


def test_without_return_moves_the_probe_takes_half_the_calls():
    _, with_return = _probe(True, settle=2)
    _, without = _probe(False, settle=2)
    assert without - 1 == (with_return - 1) // 2


def test_a_stall_is_flagged_above_the_noise_floor_and_not_at_it():
    rng = np.random.default_rng(0)
    stuck = StallMonitor(window=15, improvement=0.01, noise_ratio=1.0)
    fired = [stuck.update(45.0 + 0.3 * rng.standard_normal()) for _ in range(40)]
    assert any(fired)  # a steady 45 px: trapped, re-probe
    noisy = StallMonitor(window=15, improvement=0.01, noise_ratio=1.0)
    fired = [noisy.update(abs(20.0 * rng.standard_normal())) for _ in range(200)]
    assert not any(fired)  # noise around the goal: a new Ĵ cannot help
    plain = StallMonitor(window=15, improvement=0.01)  # without the check it fires on noise
    assert any(plain.update(abs(20.0 * rng.standard_normal())) for _ in range(200))

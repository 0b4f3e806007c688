"""Probing Ĵ column by column: with and without return moves, on a linear plant that lags."""

from __future__ import annotations

import numpy as np
import pytest

from app.control.probing import Prober, StallMonitor

J_TRUE = np.array([[120.0, -40.0, 15.0], [30.0, 90.0, -60.0]])
DELTAS = np.array([0.01, 0.01, 0.02])
BOX = (-np.full(3, 0.05), np.full(3, 0.05))


def _probe(
    return_moves: bool, settle: int, lag: float = 0.0, moves: int = 1, log: list | None = None
) -> tuple[np.ndarray, int]:
    """Run a prober against θ that reaches each command with first-order lag ``lag``."""
    prober = Prober(
        np.ones((2, 3)), DELTAS, settle, 0.2, return_moves=return_moves, move_calls=moves
    )
    cmd = np.zeros(3)
    theta = np.zeros(3)
    for calls in range(1, 100):
        act = prober.step(theta.copy(), J_TRUE @ theta, *BOX)
        if act.done:
            return prober.jacobian, calls
        if log is not None:
            log.append(act.dtheta.copy())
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


@pytest.mark.parametrize("return_moves", [True, False])
@pytest.mark.parametrize("settle", [0, 1])
def test_a_move_of_two_calls_is_two_step_bounds_and_measures_exactly(return_moves, settle):
    log: list = []
    J, calls = _probe(return_moves, settle=settle, moves=2, log=log)
    assert np.allclose(J, J_TRUE)
    first = np.array(log[:2])  # joint 1 moves δ on each of two calls, nothing else moves
    assert np.allclose(first, [[DELTAS[0], 0, 0]] * 2)
    _, calls_one_bound = _probe(return_moves, settle=settle + 1)
    assert calls == calls_one_bound  # as many calls as one bound with one more settle call
    assert np.abs(np.array(log)).max(axis=0) == pytest.approx(DELTAS)  # never over δ a call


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


def test_a_probe_move_lasts_at_least_one_call():
    from app.control import J0Config

    with pytest.raises(ValueError, match="probe_move_calls"):
        J0Config(mode="probe", probe_move_calls=0)

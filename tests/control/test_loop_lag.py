"""The loop's lag compensation and the drive's play (``backlash``) on a linear plant.

Deterministic lockstep loops: the plant Γ = Γ0 + A θ follows each command at once; the
controller's low-pass filter (the paper's Λ = 2 1/s at 15 Hz) is the only lag.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from app.control import DDPMIController, Overlay, paper_config

A = np.array([[180.0, -60.0], [40.0, 170.0]])  # px per rad
P0 = np.array([100.0, 100.0])
STEP = (0.01, 0.01)


def run(cfg, plant, steps=300, theta0=(0.0, 0.0), goal=(140.0, 130.0), jacobian=A):
    """Closed loop on ``plant(θ) -> tip px``; returns the EDE after every step."""
    ctrl = DDPMIController(cfg, Overlay(), 2)
    ctrl.set_jacobian(jacobian)
    ctrl.set_goal(np.array(goal))
    theta = np.array(theta0, float)
    ede = []
    for _ in range(steps):
        out = ctrl.step(theta, plant(theta).reshape(1, 2), theta_reference=theta)
        theta = theta + out.dtheta
        ede.append(float(np.linalg.norm(plant(theta) - np.array(goal))))
    return np.array(ede)


def linear(theta):
    return P0 + A @ theta


def test_lag_compensation_stops_the_overshoot_of_the_filter():
    cfg = dataclasses.replace(paper_config(2, STEP), beta=0.0)  # the true J, no learning
    lagging = run(cfg, linear)
    compensated = run(dataclasses.replace(cfg, lag_compensation=True), linear)
    first = int(np.argmax(lagging < 1.0))
    assert lagging[first:].max() > 3.0  # the filtered error lags: it runs past the goal
    k = int(np.argmax(compensated < 1.0))
    assert compensated[k:].max() < 1.0 and k <= first  # it stops at the goal
    assert compensated[-1] < 1.0


class Play:
    """A plant whose inputs reach the robot through a play of width ``w`` (backlash)."""

    def __init__(self, w: float) -> None:
        self.w, self.y = w, None

    def __call__(self, theta):
        y = theta.copy() if self.y is None else self.y
        self.y = np.clip(y, theta - self.w / 2, theta + self.w / 2)
        return P0 + A @ self.y


def test_declared_backlash_keeps_the_estimate_through_reversals():
    w = 0.02  # two steps of play at each reversal
    base = dataclasses.replace(paper_config(2, STEP), beta=0.7, lag_compensation=True)
    plain = DDPMIController(base, Overlay(), 2)
    aware = DDPMIController(dataclasses.replace(base, backlash=(w, w)), Overlay(), 2)
    for ctrl in (plain, aware):
        plant = Play(w)
        ctrl.set_jacobian(A)
        ctrl.set_goal(np.array([1e4, 1e4]))  # far: it keeps learning
        theta = np.zeros(2)
        # a back-and-forth sweep of input 0: each reversal crosses the play
        for k in range(80):
            d = np.array([STEP[0] if (k // 10) % 2 == 0 else -STEP[0], 0.0])
            ctrl.step(theta, plant(theta).reshape(1, 2), theta_reference=theta)
            theta = theta + d
    err_plain = np.linalg.norm(plain.jacobian[:, 0] - A[:, 0]) / np.linalg.norm(A[:, 0])
    err_aware = np.linalg.norm(aware.jacobian[:, 0] - A[:, 0]) / np.linalg.norm(A[:, 0])
    assert err_aware < 0.5 * err_plain, (err_aware, err_plain)


def test_taking_up_the_declared_play_moves_the_robot_on_the_first_reversing_step():
    w = 0.05  # five steps of play
    base = dataclasses.replace(paper_config(2, STEP), beta=0.0, lag_compensation=True)
    moved = {}
    for takeup in (0.0, 1.0):
        ctrl = DDPMIController(
            dataclasses.replace(base, backlash=(w, w), backlash_takeup=takeup), Overlay(), 2
        )
        ctrl.set_jacobian(A)
        plant, theta = Play(w), np.zeros(2)
        ctrl.set_goal(linear(np.array([1.0, 0.0])))  # far upwards first
        for _ in range(20):  # input 0 moves up (at the step bound): the play trails it
            theta = (
                theta + ctrl.step(theta, plant(theta).reshape(1, 2), theta_reference=theta).dtheta
            )
        assert theta[0] > 0.15
        y_before = plant(theta)
        ctrl.set_goal(linear(np.array([-0.1, 0.0])))  # reverse input 0
        out = ctrl.step(theta, plant(theta).reshape(1, 2), theta_reference=theta)
        moved[takeup] = float(np.linalg.norm(plant(theta + out.dtheta) - y_before))
    assert moved[0.0] == 0.0  # the step stays inside the play
    assert moved[1.0] > 0.5 * np.linalg.norm(A[:, 0]) * STEP[0]  # the robot moves at once

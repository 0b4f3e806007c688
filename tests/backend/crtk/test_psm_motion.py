"""The PSM's joint-level controller on a kinematic arm (no ROS): trajectories, faults, refusals."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest

from app.backend.crtk.jointmap import load_joint_map
from app.backend.crtk.simulated.kinematic_arm import KinematicArm, KinematicArmConfig
from app.backend.crtk.simulated.psm_kinematics import psm_kinematics
from app.backend.crtk.simulated.psm_motion import PsmMotion, Refused
from app.interfaces.arm import ArmState


class Clock:
    """The motion controller's time, advanced by exactly one period per tick: a loaded
    machine cannot stretch a period of the trajectory. The arm keeps the wall clock, and a
    tick lasts at least a period of it, so the arm never has less time than the trajectory
    to follow (a stall only lets it catch up)."""

    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


TICK_S = 0.005
CLOCKS: dict[int, Clock] = {}


def motion(**arm: float) -> PsmMotion:
    jm = load_joint_map("snake5mm")
    clock = Clock()
    m = PsmMotion(
        KinematicArm(KinematicArmConfig.from_joint_map(jm, **arm)),
        jm,
        psm_kinematics(jm.names(), jm.lower, jm.upper),
        clock=clock,
    )
    CLOCKS[id(m)] = clock
    m.enable()
    m.home()
    run_until(m, lambda: not m.state().is_busy)
    return m


def tick(m: PsmMotion) -> None:
    """One period of the node's loop: at least TICK_S of wall time, exactly TICK_S of the
    controller's time, then the tick."""
    time.sleep(TICK_S)
    CLOCKS[id(m)].t += TICK_S
    m.tick()


def run_until(m: PsmMotion, done, timeout_s: float = 30.0) -> None:
    """Tick until ``done()``, within ``timeout_s`` of simulated time."""
    clock = CLOCKS[id(m)]
    deadline = clock.t + timeout_s
    while not done():
        assert clock.t < deadline, m.state()
        tick(m)


def test_commands_before_homing_are_refused_with_the_dvrk_text() -> None:
    jm = load_joint_map("snake5mm")
    m = PsmMotion(KinematicArm(KinematicArmConfig.from_joint_map(jm)), jm)
    with pytest.raises(Refused, match="servo_jp, arm not ready"):
        m.servo_jp(jm.home)
    with pytest.raises(Refused, match="move_cp, arm not ready"):
        m.move_cp(np.eye(4))
    m.enable()
    with pytest.raises(Refused, match="expected 8 joints, got 3"):
        m.check_size([0.0] * 3, "servo_jp")


def test_a_slow_arm_is_never_led_into_a_tracking_fault() -> None:
    m = motion(tau_s=0.3)  # the wrist lags far behind the dVRK's 1080 deg/s trajectory
    goal = m.setpoint()
    goal[3] += 2.0  # roll
    goal[[4, 7]] += 0.3
    m.move_jp(goal)
    margin = 0.5 * np.array(KinematicArmConfig.from_joint_map(m.map).fault_threshold)
    while m.state().is_busy:
        tick(m)
        lead = np.abs(m.arm.setpoint_js().position - m.arm.measured_js().position)
        assert np.all(lead <= margin + 1e-9)
        assert m.state().state is ArmState.ENABLED
    assert np.allclose(m.setpoint(), goal, atol=1e-9)


def test_a_servo_jump_faults_like_the_pid_and_enable_recovers() -> None:
    m = motion()
    q = m.setpoint()
    q[0] += 0.6  # beyond yaw's 0.5 rad tolerance
    mask = m.servo_jp(q)
    assert mask is not None and list(mask) == [True] + [False] * 7
    assert m.state().state is ArmState.FAULT
    with pytest.raises(Refused, match="enable first"):
        m.home()
    m.enable()
    assert m.state().state is ArmState.ENABLED and not m.state().is_homed


def test_a_new_move_pre_empts_the_running_one_from_where_it_is() -> None:
    m = motion()
    start = m.setpoint()
    far = start.copy()
    far[0] += 1.0
    m.move_jp(far)
    run_until(m, lambda: m.setpoint()[0] > start[0] + 0.05)
    m.move_jp(start)
    mid = m.setpoint()[0]
    run_until(m, lambda: not m.state().is_busy)
    assert mid < start[0] + 1.0 and np.allclose(m.setpoint(), start, atol=1e-9)


def test_limits_are_narrowed_to_what_the_wrapped_arm_accepts() -> None:
    jm = load_joint_map("snake5mm")
    config = KinematicArmConfig.from_joint_map(jm)
    arm = KinematicArm(
        dataclasses.replace(config, lower=(-1.3, -1.3, -1.2), upper=(1.3, 1.3, 1.2))
    )  # the MuJoCo endowrist5's roll range
    clock = Clock()
    m = PsmMotion(arm, jm, clock=clock)
    CLOCKS[id(m)] = clock
    assert m.lower[3] == -1.2 and m.upper[3] == 1.2  # roll: the arm's, not the tool's 4.538
    assert m.upper[4] == pytest.approx(min(0.3927, 1.3 * 0.30208))
    m.enable()
    m.home()
    run_until(m, lambda: not m.state().is_busy)
    goal = m.setpoint()
    goal[3] = 3.0
    m.move_jp(goal)
    run_until(m, lambda: not m.state().is_busy)
    assert m.setpoint()[3] == pytest.approx(1.2)  # the PSM's setpoint is what the arm does

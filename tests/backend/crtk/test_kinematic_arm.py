"""The kinematic arm: the dVRK state machine and first-order tracking on a test clock."""

from __future__ import annotations

import numpy as np
import pytest

from app.backend.crtk.jointmap import load_joint_map
from app.backend.crtk.simulated.kinematic_arm import KinematicArm, KinematicArmConfig
from app.interfaces.arm import Arm, ArmFault, ArmState


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def make() -> tuple[KinematicArm, Clock]:
    clock = Clock()
    cfg = KinematicArmConfig.from_joint_map(load_joint_map("snake5mm"), home_duration_s=0.0)
    return KinematicArm(cfg, clock=clock), clock


def test_it_is_an_arm_and_refuses_motion_until_enabled_and_homed() -> None:
    arm, clock = make()
    assert isinstance(arm, Arm)
    arm.servo_jp(np.array([0.1, 0.0, 0.0]))
    clock.t += 1.0
    assert np.all(arm.setpoint_js().position == 0.0)
    assert "not ready" in arm.drain_events()[0].message
    with pytest.raises(ArmFault):
        arm.home()
    arm.enable()
    arm.home()
    assert arm.operating_state().ready


def test_first_order_tracking() -> None:
    arm, clock = make()
    arm.enable()
    arm.home()
    arm.servo_jp(np.array([0.1, 0.0, 0.0]))
    clock.t += arm.config.tau_s
    assert arm.measured_js().position[0] == pytest.approx(0.1 * (1 - np.exp(-1)))


def test_a_jump_faults_and_enable_clears_homing() -> None:
    arm, clock = make()
    arm.enable()
    arm.home()
    arm.servo_jp(np.array([0.5, 0.0, 0.0]))  # beyond the map's 0.298 tolerance on the input
    state = arm.operating_state()
    assert state.state is ArmState.FAULT
    assert "tracking error" in arm.drain_events()[-1].message
    arm.enable()
    assert arm.operating_state().state is ArmState.ENABLED and not arm.operating_state().is_homed


def test_move_jp_is_busy_until_the_goal() -> None:
    arm, clock = make()
    arm.enable()
    arm.home()
    handle = arm.move_jp(np.array([0.2, 0.0, 0.0]))
    assert handle.is_busy() and arm.operating_state().is_busy
    clock.t += 0.1
    assert arm.setpoint_js().position[0] == pytest.approx(0.1)
    clock.t += 0.2
    assert handle.wait(0.1) and not arm.operating_state().is_busy

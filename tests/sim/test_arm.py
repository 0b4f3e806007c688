"""The simulated arm: dVRK state machine, limits, jump fault, moves, lockstep and real time."""

from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.interfaces.arm import Arm, ArmState, Steppable
from app.interfaces.camera import Camera
from sim import SimWorld

from .conftest import ready_world


def test_implements_the_protocols():
    with SimWorld("free", robot="cm3") as world:
        assert isinstance(world.arm, Arm) and isinstance(world.arm, Steppable)
        assert isinstance(world.camera, Camera)
        assert world.arm.joint_names == ("tendon_a", "tendon_b", "roll")
    with SimWorld("free", robot="endowrist5", render=False) as world:
        assert world.arm.joint_names == ("wrist_pitch", "wrist_yaw", "roll")
        assert world.camera.resolution == (320, 240) and world.camera.read() is None  # headless


def test_refuses_motion_until_enabled_and_homed():
    with SimWorld("free", robot="cm3", render=False) as world:
        arm = world.arm
        start = arm.measured_js().position
        goal = start + np.array([0.0002, 0.0, 0.0])
        assert arm.operating_state().state is ArmState.DISABLED
        arm.servo_jp(goal)
        assert not arm.move_jp(goal).wait(1.0)
        arm.home()  # not enabled: rejected
        arm.advance(0.5)
        assert np.array_equal(arm.measured_js().position, start)
        assert not arm.operating_state().is_homed
        arm.enable()
        arm.servo_jp(goal)  # enabled but not homed
        arm.advance(0.5)
        assert np.array_equal(arm.measured_js().position, start)
        events = arm.drain_events()
        assert sum(e.level == "error" for e in events) == 4 and arm.drain_events() == []
        assert "not ready" in events[0].message and "homed=False" in events[-1].message
        arm.home()
        assert arm.operating_state().ready
        arm.servo_jp(goal)
        arm.advance(0.5)
        assert np.allclose(arm.measured_js().position, goal)


def test_fault_on_a_setpoint_jump_until_enable_and_home(free_cm3):
    arm = free_cm3.arm
    q = arm.setpoint_js().position
    arm.servo_jp(q + np.array([0.0004, 0.0, 0.0]))  # within the 0.5 mm tolerance
    assert arm.operating_state().ready
    arm.advance(0.2)
    held = arm.measured_js().position
    arm.servo_jp(held + np.array([0.0, 0.0, 0.5]))  # 0.5 rad roll jump > 0.3 rad
    s = arm.operating_state()
    assert s.state is ArmState.FAULT and not s.is_homed
    assert "exceeds the tracking tolerance" in arm.drain_events()[-1].message
    arm.advance(0.5)
    assert np.allclose(arm.measured_js().position, held)  # motors hold
    arm.servo_jp(held)  # ignored in FAULT
    assert arm.operating_state().state is ArmState.FAULT
    arm.enable()
    assert arm.operating_state().state is ArmState.ENABLED and not arm.operating_state().is_homed
    arm.home()
    assert arm.operating_state().ready


@pytest.fixture(scope="module")
def near_limits():
    """A homed cm3 parked half a jump tolerance inside its upper limits."""
    world = ready_world("free", "cm3", render=False)
    corner = world.arm.joint_limits.upper - 0.5 * world.inputs.jump_threshold
    assert world.arm.move_jp(corner).wait(30.0)
    yield world, corner
    world.close()


@settings(deadline=None, max_examples=30)
@given(st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3))
def test_servo_clips_to_limits_and_faults_only_on_a_jump(near_limits, frac):
    world, corner = near_limits
    arm, lim, thr = world.arm, world.arm.joint_limits, world.inputs.jump_threshold
    if not arm.operating_state().ready:
        arm.enable()
        arm.home()
        assert arm.move_jp(corner).wait(30.0)
    measured = arm.measured_js().position
    q = measured + np.array(frac) * thr  # up to 2 tolerances, often beyond the limits
    arm.servo_jp(q)
    jump = np.any(np.abs(lim.clip(q) - measured) > thr)
    assert (arm.operating_state().state is ArmState.FAULT) == jump
    arm.advance(0.1)
    for x in (arm.setpoint_js().position, arm.measured_js().position):
        assert np.all(x >= lim.lower) and np.all(x <= lim.upper)


def test_bad_input_raises_and_changes_nothing(free_cm3):
    arm = free_cm3.arm
    before = arm.setpoint_js().position
    for bad in ([0.0, 0.0], [np.nan, 0.0, 0.0], [[0.0, 0.0, 0.0]]):
        with pytest.raises(ValueError, match="3 finite values"):
            arm.servo_jp(np.array(bad))
    with pytest.raises(ValueError):
        arm.advance(-1.0)
    assert np.array_equal(arm.setpoint_js().position, before) and arm.operating_state().ready


def test_move_jp_interpolates_and_hold_stops_it(free_cm3):
    arm = free_cm3.arm
    goal = free_cm3.home_position + np.array([-0.002, 0.002, -0.5])  # far: would fault as servo
    handle = arm.move_jp(goal)
    assert handle.is_busy() and arm.operating_state().is_busy
    arm.servo_jp(goal)  # busy: ignored, no fault
    assert arm.operating_state().state is ArmState.ENABLED
    arm.advance(0.1)
    mid = arm.setpoint_js().position
    assert np.all(np.abs(mid - free_cm3.home_position) <= np.abs(goal - free_cm3.home_position))
    arm.hold()
    assert not handle.is_busy() and not handle.wait(1.0)
    assert handle.wait(0) is False
    handle = arm.move_jp(goal)
    assert handle.wait(30.0) and np.allclose(arm.measured_js().position, goal)
    arm.disable()
    assert arm.operating_state().state is ArmState.DISABLED and not arm.operating_state().is_homed


def test_measured_lags_setpoint_by_the_motor_slew_limit(free_cm3):
    arm = free_cm3.arm
    q = arm.setpoint_js().position + np.array([0.0004, 0.0, 0.0])
    arm.servo_jp(q)
    arm.advance(0.02)  # 10 mm/s for 20 ms = 0.2 mm
    moved = arm.measured_js().position - (q - np.array([0.0004, 0.0, 0.0]))
    assert moved[0] == pytest.approx(0.0002, rel=0.05)
    assert arm.measured_js().stamp_s == pytest.approx(free_cm3.sim_time_s)


def test_real_time_mode_steps_physics_in_a_thread():
    with SimWorld("free", robot="endowrist5", realtime=True, render=False) as world:
        arm = world.arm
        arm.enable()
        arm.home()  # blocks until the physics thread has completed the move
        assert arm.operating_state().ready
        t0 = world.sim_time_s
        goal = arm.setpoint_js().position + np.array([0.1, 0.0, 0.0])
        arm.servo_jp(goal)
        deadline = time.monotonic() + 10.0
        while world.sim_time_s < t0 + 0.5 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert world.sim_time_s >= t0 + 0.5
        assert np.allclose(arm.measured_js().position, goal)
    assert not world._thread.is_alive()

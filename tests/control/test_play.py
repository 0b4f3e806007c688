"""Taking up a drive's declared play (app/control/play.py): the command crosses the play so
the robot moves by the step the QP chose, within the limits and the coupling rows; a take-up
that overshoots the real play (it reverses at once) is halved until the next goal."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from app.control import DDPMIController, Overlay, paper_config
from app.control.play import TakeUpBrake, play_gap, take_up_play

W = np.array([0.3, 0.3, 0.0])
BOX = np.array([0.05, 0.05, 0.02])


def through(y, theta, w=W):
    """The play model: y <- clip(y, θ − w/2, θ + w/2)."""
    return np.clip(y, theta - w / 2, theta + w / 2)


def test_moving_on_in_one_direction_adds_nothing():
    ref = np.array([1.0, 1.0, 0.0])
    y = ref - W / 2  # the last motion was upwards: the play sits at its lower edge
    dy = np.array([0.05, 0.05, 0.01])
    assert np.array_equal(
        take_up_play(dy, play=y, theta_ref=ref, width=W, fraction=1.0, step_scale=BOX), dy
    )


def test_a_reversal_crosses_the_whole_play_and_the_robot_moves_by_the_step():
    ref = np.array([1.0, 1.0, 0.0])
    y = ref - W / 2  # moved up last
    dy = np.array([-0.05, 0.02, 0.0])
    cmd = take_up_play(dy, play=y, theta_ref=ref, width=W, fraction=1.0, step_scale=BOX)
    assert cmd == pytest.approx([-0.05 - 0.3, 0.02, 0.0])
    assert through(y, ref + cmd) - y == pytest.approx(dy)


def test_a_partial_fraction_and_a_small_step_take_up_less():
    ref, y = np.zeros(3), -W / 2
    half = take_up_play(
        np.array([-0.05, 0, 0]), play=y, theta_ref=ref, width=W, fraction=0.5, step_scale=BOX
    )
    assert half[0] == pytest.approx(-0.05 - 0.15)
    tiny = np.array([-0.001, 0.0, 0.0])  # below a quarter of the box: no jump across
    assert np.array_equal(
        take_up_play(tiny, play=y, theta_ref=ref, width=W, fraction=1.0, step_scale=BOX), tiny
    )


def test_the_take_up_stops_at_a_joint_limit():
    ref, y = np.zeros(3), -W / 2
    limits = (np.array([-0.2, -1, -1]), np.ones(3))
    cmd = take_up_play(
        np.array([-0.05, 0, 0]),
        play=y,
        theta_ref=ref,
        width=W,
        fraction=1.0,
        step_scale=BOX,
        limits=limits,
    )
    assert cmd[0] == pytest.approx(-0.2)


def test_the_take_up_keeps_the_coupling_rows():
    # tendon_a + tendon_b >= -0.1 (A θ <= b with A = [-1, -1, 0], b = 0.1), around ref = 0
    G, h = np.array([[-1.0, -1.0, 0.0]]), np.array([0.1])
    ref, y = np.zeros(3), -W / 2
    cmd = take_up_play(
        np.array([-0.05, 0, 0]),
        play=y,
        theta_ref=ref,
        width=W,
        fraction=1.0,
        step_scale=BOX,
        G=G,
        h=h,
    )
    assert G @ cmd <= h + 1e-12
    assert cmd[0] == pytest.approx(-0.1)  # shortened to the row, never below the QP's step


@given(
    st.lists(st.floats(-0.15, 0.15), min_size=3, max_size=3),
    st.lists(st.floats(-0.05, 0.05), min_size=3, max_size=3),
)
def test_with_the_whole_play_the_robot_moves_exactly_by_a_large_enough_step(offset, step):
    ref = np.zeros(3)
    y = through(ref + np.array(offset), ref)  # any play state consistent with the reference
    dy = np.array(step)
    dy[np.abs(dy) < 0.75 * BOX] = 0.0
    dy = np.clip(dy, -BOX, BOX)
    cmd = take_up_play(dy, play=y, theta_ref=ref, width=W, fraction=1.0, step_scale=BOX)
    assert through(y, ref + cmd) - y == pytest.approx(dy, abs=1e-12)
    up, down = play_gap(y, ref, W)
    assert (np.abs(cmd - dy) <= np.maximum(up, down) + 1e-12).all()


def test_a_take_up_reversed_near_the_target_halves_that_input_until_the_next_goal():
    brake, near = TakeUpBrake(3, window=10), np.ones(3, bool)
    brake.record(0, np.array([0.3, 0.3, 0.0]), near)
    brake.record(3, np.array([-0.3, 0.3, 0.0]), near)  # input 0 reverses, input 1 moves on
    assert brake.fractions(0.9) == pytest.approx([0.45, 0.9, 0.9])
    brake.record(4, np.array([0.3, 0.0, 0.0]), near)
    assert brake.fractions(0.9) == pytest.approx([0.225, 0.9, 0.9])
    brake.reset()
    assert brake.fractions(0.9) == pytest.approx([0.9, 0.9, 0.9])


def test_reversals_far_from_the_target_or_outside_the_window_keep_the_take_up():
    brake = TakeUpBrake(1, window=10)
    brake.record(0, np.array([0.3]), np.array([True]))
    brake.record(2, np.array([-0.3]), np.array([False]))  # far: the search's own reversal
    brake.record(13, np.array([0.3]), np.array([True]))  # 11 steps after the last take-up
    assert brake.fractions(0.9) == pytest.approx([0.9])
    off = TakeUpBrake(1, window=0)
    off.record(0, np.array([0.3]), np.array([True]))
    off.record(1, np.array([-0.3]), np.array([True]))
    assert off.fractions(0.9) == pytest.approx([0.9])


def _settle(window: int) -> int | None:
    """Steps to converge on a one-input plant whose real play (0.05) is a sixth of the
    declared one (0.3), 3 px from the start (None: not within 200 steps)."""
    A = np.array([[40.0], [0.0]])  # px per joint unit
    cfg = dataclasses.replace(
        paper_config(1, (0.05,)),
        filter_lambda=np.inf,
        beta=0.0,
        backlash=(0.3,),
        backlash_takeup=0.9,
        backlash_chatter_steps=window,
    )
    ctrl = DDPMIController(cfg, Overlay(), 1)
    ctrl.set_jacobian(A)
    ctrl.set_goal(np.array([3.0, 0.0]))
    theta, y = np.zeros(1), np.zeros(1)
    for k in range(200):
        y = through(y, theta, np.array([0.05]))
        out = ctrl.step(theta, (A @ y).reshape(1, 2), theta_reference=theta)
        if out.status == "converged":
            return k
        theta = theta + out.dtheta
    return None


def test_the_brake_ends_a_chatter_across_an_overrated_play():
    assert _settle(0) is None  # each take-up jumps 10 px across the target and back
    assert _settle(10) is not None


def test_the_chatter_window_is_validated():
    with pytest.raises(ValueError, match="backlash_chatter_steps"):
        dataclasses.replace(paper_config(1, (0.05,)), backlash_chatter_steps=-1)

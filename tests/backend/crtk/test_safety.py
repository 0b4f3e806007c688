"""The bridge's command filter (pure functions): steps, limits, the two step boxes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.backend.crtk.jointmap import load_joint_map
from app.backend.crtk.safety import check_finite, plan_servo, tracking_excess

JM = load_joint_map("snake5mm")
LO, HI, STEP = JM.lower, JM.upper, JM.max_step
N = len(JM.joints)

vec = st.lists(st.floats(-6.0, 6.0), min_size=N, max_size=N).map(np.array)
inside = st.lists(st.floats(0.0, 1.0), min_size=N, max_size=N).map(
    lambda f: LO + np.array(f) * (HI - LO)
)


@settings(deadline=None, max_examples=300)
@given(
    target=vec,
    setpoint=inside,
    offset=st.lists(st.floats(-1, 1), min_size=N, max_size=N),
    recent=st.booleans(),
)
def test_a_command_never_steps_beyond_max_step_nor_leaves_the_limits(
    target, setpoint, offset, recent
) -> None:
    last = setpoint + np.array(offset) * STEP if recent else None
    plan = plan_servo(target, setpoint, LO, HI, STEP, last)
    assert plan.command is not None  # the boxes overlap whenever |last - setpoint| <= max_step
    tol = 1e-12
    assert np.all(np.abs(plan.command - setpoint) <= STEP + tol)
    if last is not None:
        assert np.all(np.abs(plan.command - last) <= STEP + tol)
    assert np.all(plan.command >= LO - tol) and np.all(plan.command <= HI + tol)


@settings(deadline=None, max_examples=200)
@given(target=vec, setpoint=vec)
def test_a_setpoint_beyond_a_limit_only_moves_back(target, setpoint) -> None:
    plan = plan_servo(target, setpoint, LO, HI, STEP)
    dist = lambda q: np.maximum(LO - q, 0) + np.maximum(q - HI, 0)  # noqa: E731
    assert np.all(dist(plan.command) <= dist(setpoint) + 1e-12)
    assert np.all(np.abs(plan.command - setpoint) <= STEP + 1e-12)


def test_a_one_radian_request_is_cut_to_one_step() -> None:
    sp = JM.home.copy()
    target = JM.to_joints(np.array([2.0, -2.0, 1.0]), sp)  # wrist beyond its limits too
    plan = plan_servo(target, sp, LO, HI, STEP)
    np.testing.assert_allclose(plan.command - sp, [0, 0, 0, 0.02, 0.02, -0.02, -0.02, 0.02])
    assert (
        plan.step_clipped[3:].all() and plan.limit_clipped[4:].all() and not plan.limit_clipped[3]
    )


def test_no_overlap_of_the_step_boxes_means_hold() -> None:
    sp = JM.home.copy()
    last = sp + 3 * STEP  # the arm did not follow the previous command
    plan = plan_servo(sp, sp, LO, HI, STEP, last)
    assert plan.command is None and "lags" in plan.reason


def test_tracking_excess_uses_the_fraction_of_the_tolerance() -> None:
    tol = JM.tolerance
    measured = JM.home.copy()
    setpoint = measured.copy()
    setpoint[4] += 0.6 * tol[4]
    assert (
        tracking_excess(setpoint, measured, tol, 0.5).tolist() == [False] * 4 + [True] + [False] * 3
    )
    assert not tracking_excess(setpoint, measured, tol, 1.0).any()


@pytest.mark.parametrize("bad", [[np.nan, 0, 0], [0, np.inf, 0], [0, 0], [[0, 0, 0]]])
def test_bad_requests_raise_with_a_message(bad) -> None:
    with pytest.raises(ValueError, match="servo_jp"):
        check_finite(np.array(bad, dtype=float), 3)


@settings(deadline=None, max_examples=200)
@given(
    u=st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3),
    base=st.lists(st.floats(-1.2, 1.2), min_size=3, max_size=3),
)
def test_snake_pairs_stay_equal_through_the_filter(u, base) -> None:
    setpoint = JM.to_joints(np.array(base), JM.home)  # an arm the bridge has been driving
    plan = plan_servo(JM.to_joints(np.array(u), setpoint), setpoint, LO, HI, STEP)
    q = plan.command
    assert q[4] == q[7] and q[5] == q[6]
